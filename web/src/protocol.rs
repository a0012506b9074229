//! The messages between the page and its analysis worker. Plain JS objects with a `kind`
//! field; structured parts travel as JSON text (serde), audio and features as transferable
//! typed arrays.
//!
//! page → worker: `{kind: "load", url}` (fetch and load the model), `{kind: "analyze", name,
//! bytes: ArrayBuffer, channels}` (channels: the ear pick `L,R`, or empty for a stereo file), `{kind: "vam", class, start, end}` (VAM of the last analysed file),
//! `{kind: "live-start", rate}`, `{kind: "live-chunk", left, right, t}`, `{kind: "live-stop"}`,
//! `{kind: "backend", choice}` (`auto`, `webgpu` or `cpu`: see [`crate::gpu`]).
//! worker → page: `{kind: "ready", info}` (info = JSON [`ModelInfo`](crate::engine::ModelInfo)),
//! `{kind: "backend", name, note, pending}` (where file analysis runs now, `webgpu` or `cpu`,
//! and why; `pending` while a switch is being checked),
//! `{kind: "progress", stage, fraction}`, `{kind: "result", name, analysis, features}`
//! (analysis = JSON [`Analysis`](crate::engine::Analysis), features = `Float32Array`
//! `[8, T, 64]`), `{kind: "vam", info, map}` (info = JSON
//! [`VamInfo`](crate::engine::VamInfo), map = `Float32Array` `[T, 64]`), `{kind: "live", step,
//! frames, arrived}`, `{kind: "error", during, message}`.

use std::cell::RefCell;
use std::rc::Rc;

use wasm_bindgen::JsValue;

/// Messages to a worker, held back until its wasm runs (it would drop what arrives before
/// its handler is set): [`Outbox::started`] sends them when it says `{kind: "started"}`.
#[derive(Debug, Clone)]
pub struct Outbox {
    worker: web_sys::Worker,
    /// The held messages with their transfer lists; `None` once the worker runs.
    queue: Rc<RefCell<Option<Vec<Held>>>>,
}

/// A message and its transfer list.
type Held = (JsValue, js_sys::Array);

impl Outbox {
    pub fn new(worker: web_sys::Worker) -> Self {
        Self { worker, queue: Rc::new(RefCell::new(Some(Vec::new()))) }
    }

    /// Posts now, or holds until the worker runs.
    pub fn send(&self, msg: JsValue, transfer: js_sys::Array) -> Result<(), JsValue> {
        match self.queue.borrow_mut().as_mut() {
            Some(q) => {
                q.push((msg, transfer));
                Ok(())
            }
            None => self.worker.post_message_with_transfer(&msg, &transfer),
        }
    }

    /// The worker runs: sends what was held, and everything from now on at once.
    pub fn started(&self) {
        for (msg, transfer) in self.queue.borrow_mut().take().unwrap_or_default() {
            let _ = self.worker.post_message_with_transfer(&msg, &transfer);
        }
    }
}

/// The global scope of the dedicated worker this runs in (either analysis worker).
pub fn worker_scope() -> web_sys::DedicatedWorkerGlobalScope {
    wasm_bindgen::JsCast::unchecked_into(js_sys::global())
}

/// Posts a message from a worker to whoever started it.
pub fn post(msg: &JsValue) {
    let _ = worker_scope().post_message(msg);
}

/// Installs a worker's message handler for the worker's lifetime and tells whoever started
/// it that it runs (`{kind: "started"}`: see [`Outbox`]).
pub fn listen(on_message: wasm_bindgen::closure::Closure<dyn FnMut(web_sys::MessageEvent)>) {
    use wasm_bindgen::JsCast as _;
    worker_scope().set_onmessage(Some(on_message.as_ref().unchecked_ref()));
    on_message.forget();
    post(&object(&[("kind", "started".into())]));
}

/// Builds a JS object from key/value pairs.
pub fn object(pairs: &[(&str, JsValue)]) -> JsValue {
    let o = js_sys::Object::new();
    for (k, v) in pairs {
        let _ = js_sys::Reflect::set(&o, &JsValue::from_str(k), v);
    }
    o.into()
}

/// A string field of a message (empty when absent).
pub fn get_str(msg: &JsValue, key: &str) -> String {
    js_sys::Reflect::get(msg, &JsValue::from_str(key)).ok().and_then(|v| v.as_string()).unwrap_or_default()
}

/// Any field of a message.
pub fn get(msg: &JsValue, key: &str) -> JsValue {
    js_sys::Reflect::get(msg, &JsValue::from_str(key)).unwrap_or(JsValue::UNDEFINED)
}

/// A number field of a message (NaN when absent).
pub fn get_f64(msg: &JsValue, key: &str) -> f64 {
    get(msg, key).as_f64().unwrap_or(f64::NAN)
}

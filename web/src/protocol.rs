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

use wasm_bindgen::JsValue;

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

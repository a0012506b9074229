//! The page's side of the analysis worker: spawns `worker_loader.js` (trunk's loader shim of
//! the `worker` binary), sends it files, turns its messages into [`FromWorker`] values.
//! A worker that dies (a wasm trap, a failed script load) is reported as an error, and a
//! request that gets no answer within [`ANALYSIS_TIMEOUT_MS`] too — never a silent hang.

use std::cell::Cell;
use std::rc::Rc;

use biseld::btff::Features;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::{MessageEvent, Worker};

use crate::engine::{Analysis, ModelInfo};
use crate::protocol::{get, get_f64, get_str, object, Outbox};

/// The worker script (trunk's loader shim for the `worker` binary).
pub const WORKER_URL: &str = "./worker_loader.js";
/// Longest silence of the worker (no answer, no progress) while the page waits for the model
/// to load or a file to be analysed, before it reports the worker as stuck.
pub const ANALYSIS_TIMEOUT_MS: i32 = 180_000;

/// A message from the worker, parsed.
#[derive(Debug)]
pub enum FromWorker {
    Ready(ModelInfo),
    Progress {
        stage: String,
        fraction: f64,
    },
    Result {
        name: String,
        analysis: Analysis,
        features: Features,
    },
    Error {
        during: String,
        message: String,
    },
    /// Live results: new output frames and feature frames (frame-major `[n][8][64]`), and
    /// when (page clock, ms) the block that produced them arrived from the microphone.
    Live {
        step: crate::engine::LiveStep,
        frames: Vec<f32>,
        arrived: f64,
    },
    /// Where file analysis runs (`webgpu` or `cpu`) and why; `pending` while a switch runs.
    Backend {
        name: String,
        note: String,
        pending: bool,
    },
    /// A VAM of the last analysed file: what it is, and the map `[T, 64]`.
    Vam {
        info: crate::engine::VamInfo,
        map: Vec<f32>,
    },
}

/// Parses one worker message.
pub fn parse(msg: &JsValue) -> Option<FromWorker> {
    let bad = |m: String| Some(FromWorker::Error { during: "message".into(), message: m });
    match get_str(msg, "kind").as_str() {
        "started" => None,
        "backend" => Some(FromWorker::Backend {
            name: get_str(msg, "name"),
            note: get_str(msg, "note"),
            pending: get(msg, "pending").as_bool().unwrap_or(false),
        }),
        "ready" => match serde_json::from_str(&get_str(msg, "info")) {
            Ok(info) => Some(FromWorker::Ready(info)),
            Err(e) => bad(format!("the worker sent unreadable model information: {e}")),
        },
        "progress" => Some(FromWorker::Progress { stage: get_str(msg, "stage"), fraction: get_f64(msg, "fraction") }),
        "result" => {
            let analysis: Analysis = match serde_json::from_str(&get_str(msg, "analysis")) {
                Ok(a) => a,
                Err(e) => return bad(format!("the worker sent an unreadable result: {e}")),
            };
            let data = js_sys::Float32Array::new(&get(msg, "features")).to_vec();
            match Features::from_raw(data) {
                Some(features) => Some(FromWorker::Result { name: get_str(msg, "name"), analysis, features }),
                None => bad("the worker sent features of the wrong shape".into()),
            }
        }
        "live" => match serde_json::from_str(&get_str(msg, "step")) {
            Ok(step) => Some(FromWorker::Live {
                step,
                frames: js_sys::Float32Array::new(&get(msg, "frames")).to_vec(),
                arrived: get_f64(msg, "arrived"),
            }),
            Err(e) => bad(format!("the worker sent an unreadable live result: {e}")),
        },
        "vam" => match serde_json::from_str(&get_str(msg, "info")) {
            Ok(info) => Some(FromWorker::Vam { info, map: js_sys::Float32Array::new(&get(msg, "map")).to_vec() }),
            Err(e) => bad(format!("the worker sent an unreadable VAM: {e}")),
        },
        "error" => Some(FromWorker::Error { during: get_str(msg, "during"), message: get_str(msg, "message") }),
        other => bad(format!("unknown message from the worker: {other:?}")),
    }
}

/// The running worker and its callbacks (kept alive as long as the client).
pub struct Client {
    outbox: Outbox,
    /// Increments with every answer; a timeout fires only if no answer came since.
    pending: Rc<Cell<u64>>,
    /// When (page clock, ms) the worker last sent anything (progress included): a slow
    /// backend that keeps reporting progress is not timed out.
    heard: Rc<Cell<f64>>,
    on_msg: Rc<dyn Fn(FromWorker)>,
    _on_message: Closure<dyn FnMut(MessageEvent)>,
    _on_error: Closure<dyn FnMut(web_sys::Event)>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client").finish_non_exhaustive()
    }
}

impl Client {
    /// Starts the worker; `on_msg` receives every message (on the UI thread).
    pub fn spawn(on_msg: impl Fn(FromWorker) + 'static) -> Result<Self, String> {
        let worker = Worker::new(WORKER_URL).map_err(|e| format!("{e:?}"))?;
        let on_msg: Rc<dyn Fn(FromWorker)> = Rc::new(on_msg);
        let pending = Rc::new(Cell::new(0u64));
        let heard = Rc::new(Cell::new(crate::now_ms()));
        let (cb, p, h) = (on_msg.clone(), pending.clone(), heard.clone());
        let outbox = Outbox::new(worker.clone());
        let o = outbox.clone();
        let on_message = Closure::<dyn FnMut(MessageEvent)>::new(move |ev: MessageEvent| {
            let data = ev.data();
            if get_str(&data, "kind") == "started" {
                return o.started();
            }
            h.set(crate::now_ms());
            if let Some(m) = parse(&data) {
                // Progress, live results and backend notes answer no request of the page.
                if !matches!(m, FromWorker::Progress { .. } | FromWorker::Live { .. } | FromWorker::Backend { .. }) {
                    p.set(p.get() + 1);
                }
                cb(m);
            }
        });
        worker.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        let cb = on_msg.clone();
        let on_error = Closure::<dyn FnMut(web_sys::Event)>::new(move |ev: web_sys::Event| {
            let detail = ev
                .dyn_ref::<web_sys::ErrorEvent>()
                .map(|e| e.message())
                .filter(|m| !m.is_empty())
                .unwrap_or_else(|| "the worker script failed".into());
            cb(FromWorker::Error {
                during: "worker".into(),
                message: format!("the analysis worker stopped: {detail}. Reload the page."),
            });
        });
        worker.set_onerror(Some(on_error.as_ref().unchecked_ref()));
        Ok(Self { outbox, pending, heard, on_msg, _on_message: on_message, _on_error: on_error })
    }

    /// Reports an error if no answer arrives and the worker stays silent (no progress
    /// either) for the timeout.
    fn watch(&self, what: &'static str) {
        schedule_watch(
            self.pending.get(),
            self.pending.clone(),
            self.heard.clone(),
            self.on_msg.clone(),
            what,
            ANALYSIS_TIMEOUT_MS,
        );
    }

    /// Posts now, or queues until the worker runs.
    fn send(&self, msg: JsValue, transfer: js_sys::Array) {
        let _ = self.outbox.send(msg, transfer);
    }

    /// Asks the worker to fetch and load the model at `url`.
    pub fn load(&self, url: &str) {
        self.send(object(&[("kind", "load".into()), ("url", url.into())]), js_sys::Array::new());
        self.watch("loading the model");
    }

    /// Asks the worker to run file analysis on `choice` (`auto`, `webgpu` or `cpu`).
    pub fn backend(&self, choice: &str) {
        self.send(object(&[("kind", "backend".into()), ("choice", choice.into())]), js_sys::Array::new());
    }

    /// Starts live analysis of a `rate`-Hz stream.
    pub fn live_start(&self, rate: f64) {
        self.send(object(&[("kind", "live-start".into()), ("rate", rate.into())]), js_sys::Array::new());
    }

    /// One block of microphone samples (transferred), with its arrival time.
    pub fn live_chunk(&self, left: js_sys::Float32Array, right: js_sys::Float32Array, arrived: f64) {
        let transfer = js_sys::Array::of2(&left.buffer(), &right.buffer());
        let msg = object(&[
            ("kind", "live-chunk".into()),
            ("left", left.into()),
            ("right", right.into()),
            ("t", arrived.into()),
        ]);
        self.send(msg, transfer);
    }

    pub fn live_stop(&self) {
        self.send(object(&[("kind", "live-stop".into())]), js_sys::Array::new());
    }

    /// Asks for the VAM of `class` over output frames `start..end` of the last analysed file.
    pub fn vam(&self, class: usize, start: usize, end: usize) {
        let msg = object(&[
            ("kind", "vam".into()),
            ("class", (class as f64).into()),
            ("start", (start as f64).into()),
            ("end", (end as f64).into()),
        ]);
        self.send(msg, js_sys::Array::new());
        self.watch("explaining an event");
    }

    /// Sends a recording for analysis; `channels` is the ear-channel pick `L,R` (empty: the
    /// file must be stereo). Bytes are transferred, not copied; a File is handed over
    /// unread: the worker reads it in slices, so a long upload never sits in the page.
    pub fn analyze(&self, name: &str, input: Input, channels: &str) {
        let (payload, transfer) = match input {
            Input::Bytes(bytes) => {
                let buf = js_sys::Uint8Array::from(bytes.as_slice()).buffer();
                (("bytes", JsValue::from(buf.clone())), js_sys::Array::of1(&buf))
            }
            Input::File(file) => (("file", JsValue::from(file)), js_sys::Array::new()),
        };
        let msg = object(&[("kind", "analyze".into()), ("name", name.into()), payload, ("channels", channels.into())]);
        self.send(msg, transfer);
        self.watch("analysing a file");
    }
}

/// A recording to analyse: bytes (a demo clip) or an uploaded file, read by the worker.
#[derive(Debug)]
pub enum Input {
    Bytes(Vec<u8>),
    File(web_sys::File),
}

/// Checks after `after_ms` whether request `ticket` was answered; while the worker keeps
/// sending progress it checks again later, otherwise it reports the silence as an error.
fn schedule_watch(
    ticket: u64,
    pending: Rc<Cell<u64>>,
    heard: Rc<Cell<f64>>,
    cb: Rc<dyn Fn(FromWorker)>,
    what: &'static str,
    after_ms: i32,
) {
    let f = Closure::once_into_js(move || {
        if pending.get() != ticket {
            return;
        }
        let silent = crate::now_ms() - heard.get();
        if silent < f64::from(ANALYSIS_TIMEOUT_MS) {
            let left = (f64::from(ANALYSIS_TIMEOUT_MS) - silent).ceil() as i32;
            return schedule_watch(ticket, pending, heard, cb, what, left.max(1000));
        }
        pending.set(pending.get() + 1);
        cb(FromWorker::Error {
            during: what.into(),
            message: format!(
                "no word from the analysis worker for {} s ({what}). Reload the page and try a shorter file.",
                ANALYSIS_TIMEOUT_MS / 1000
            ),
        });
    });
    if let Some(w) = web_sys::window() {
        let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(f.unchecked_ref(), after_ms);
    }
}

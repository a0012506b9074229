//! The page's side of the analysis worker: spawns `worker_loader.js` (trunk's loader shim of
//! the `worker` binary), sends it [`ToWorker`] messages, reads its [`FromWorker`] ones
//! ([`crate::protocol`]). A worker that dies (a wasm trap, a failed script load) is reported
//! as an error, a message the page cannot read too, and a request that gets no answer within
//! [`ANALYSIS_TIMEOUT_MS`] as well — never a silent hang.

use std::cell::Cell;
use std::rc::Rc;

use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use web_sys::{MessageEvent, Worker};

use crate::backend::Backend;
use crate::protocol::{is_started, FromWorker, Input, Outbox, Stage, ToWorker};

/// The worker script (trunk's loader shim for the `worker` binary).
pub const WORKER_URL: &str = "./worker_loader.js";
/// Longest silence of the worker (no answer, no progress) while the page waits for the model
/// to load or a file to be analysed, before it reports the worker as stuck.
pub const ANALYSIS_TIMEOUT_MS: i32 = 180_000;

/// A message the page could not read, as the error it shows.
fn unreadable(why: String) -> FromWorker {
    FromWorker::error(Stage::Message, format!("the page could not read a message from the analysis worker: {why}"))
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
            if is_started(&data) {
                return o.started();
            }
            h.set(crate::now_ms());
            let m = FromWorker::decode(&data).unwrap_or_else(unreadable);
            // Progress, live results and backend notes answer no request of the page.
            if m.answers() {
                p.set(p.get() + 1);
            }
            cb(m);
        });
        worker.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        let cb = on_msg.clone();
        let on_error = Closure::<dyn FnMut(web_sys::Event)>::new(move |ev: web_sys::Event| {
            let detail = ev
                .dyn_ref::<web_sys::ErrorEvent>()
                .map(|e| e.message())
                .filter(|m| !m.is_empty())
                .unwrap_or_else(|| "the worker script failed".into());
            cb(FromWorker::error(Stage::Worker, format!("the analysis worker stopped: {detail}. Reload the page.")));
        });
        worker.set_onerror(Some(on_error.as_ref().unchecked_ref()));
        Ok(Self { outbox, pending, heard, on_msg, _on_message: on_message, _on_error: on_error })
    }

    /// Reports an error if no answer arrives and the worker stays silent (no progress
    /// either) for the timeout.
    /// `during` is what the error is about: the request, or for the model's load the worker
    /// (silent while it loads, it is stuck); `what` names the request in the message.
    fn watch(&self, during: Stage, what: &'static str) {
        let silent = Silence { ticket: self.pending.get(), during, what };
        schedule_watch(silent, self.pending.clone(), self.heard.clone(), self.on_msg.clone(), ANALYSIS_TIMEOUT_MS);
    }

    /// Posts now, or queues until the worker runs. A message that cannot be written is the
    /// error the page shows.
    fn send(&self, msg: ToWorker) {
        match msg.encode() {
            Ok((envelope, transfer)) => {
                let _ = self.outbox.send(envelope, transfer);
            }
            Err(e) => (self.on_msg)(FromWorker::error(Stage::Message, e)),
        }
    }

    /// Asks the worker to fetch and load the model at `url`, sharing file analysis among
    /// `workers` CPU workers (`None`: the worker decides).
    pub fn load(&self, url: &str, workers: Option<usize>) {
        self.send(ToWorker::Load { url: url.into(), workers });
        self.watch(Stage::Worker, "loading the model");
    }

    /// Asks the worker to run file analysis on `choice`.
    pub fn backend(&self, choice: Backend) {
        self.send(ToWorker::Backend { choice });
    }

    /// Starts live analysis of a `rate`-Hz stream.
    pub fn live_start(&self, rate: f64) {
        self.send(ToWorker::LiveStart { rate });
    }

    /// One block of microphone samples (transferred), with its arrival time.
    pub fn live_chunk(&self, left: &js_sys::Float32Array, right: &js_sys::Float32Array, arrived: f64) {
        self.send(ToWorker::LiveChunk { t: arrived, left: left.to_vec(), right: right.to_vec() });
    }

    /// One block of a remote head's samples, with its arrival time.
    pub fn live_samples(&self, left: Vec<f32>, right: Vec<f32>, arrived: f64) {
        self.send(ToWorker::LiveChunk { t: arrived, left, right });
    }

    pub fn live_stop(&self) {
        self.send(ToWorker::LiveStop);
    }

    /// Asks for the VAM of `class` over output frames `start..end` of the last analysed file.
    pub fn vam(&self, class: usize, start: usize, end: usize) {
        self.send(ToWorker::Vam { class, start, end });
        self.watch(Stage::Vam, "explaining an event");
    }

    /// Sends a recording for analysis; `channels` is the ear-channel pick `L,R` (empty: the
    /// file must be stereo). Bytes are transferred, not copied; a File is handed over
    /// unread: the worker reads it in slices, so a long upload never sits in the page.
    pub fn analyze(&self, name: &str, input: Input, channels: &str) {
        self.send(ToWorker::Analyze { name: name.into(), channels: channels.into(), input });
        self.watch(Stage::Analyze, "analysing a file");
    }
}

/// A request being watched: its ticket, what its error is about and its name.
#[derive(Debug, Clone, Copy)]
struct Silence {
    ticket: u64,
    during: Stage,
    what: &'static str,
}

/// Checks after `after_ms` whether the request was answered; while the worker keeps
/// sending progress it checks again later, otherwise it reports the silence as an error.
fn schedule_watch(
    request: Silence,
    pending: Rc<Cell<u64>>,
    heard: Rc<Cell<f64>>,
    cb: Rc<dyn Fn(FromWorker)>,
    after_ms: i32,
) {
    let f = Closure::once_into_js(move || {
        if pending.get() != request.ticket {
            return;
        }
        let silent = crate::now_ms() - heard.get();
        if silent < f64::from(ANALYSIS_TIMEOUT_MS) {
            let left = (f64::from(ANALYSIS_TIMEOUT_MS) - silent).ceil() as i32;
            return schedule_watch(request, pending, heard, cb, left.max(1000));
        }
        pending.set(pending.get() + 1);
        let what = request.what;
        cb(FromWorker::error(
            request.during,
            format!(
                "no word from the analysis worker for {} s ({what}). Reload the page and try a shorter file.",
                ANALYSIS_TIMEOUT_MS / 1000
            ),
        ));
    });
    if let Some(w) = web_sys::window() {
        let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(f.unchecked_ref(), after_ms);
    }
}

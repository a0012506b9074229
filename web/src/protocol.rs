//! The messages between the page and its analysis worker, typed both ways: [`ToWorker`]
//! (page → worker) and [`FromWorker`] (worker → page), serde enums whose `kind` names the
//! variant (kebab-case). On the wire each is an envelope, a plain JS object `{msg, …parts}`:
//! `msg` is the message as JSON text, and its binary parts (audio, features, maps) travel
//! beside it as typed arrays in the transfer list, never as JSON:
//!
//! | kind | way | JSON fields | parts |
//! |---|---|---|---|
//! | `load` | → | `url` (fetch and load the model), `workers` (CPU workers that share a file's network; absent: one per core, at most 4) | |
//! | `analyze` | → | `name`, `channels` (the ear pick `L,R`; empty: the file must be stereo) | `bytes: ArrayBuffer`, or `file: File` (handed over unread: the worker reads it in slices) |
//! | `vam` | → | `class`, `start`, `end` (the VAM of the last analysed file) | |
//! | `live-start` | → | `rate` | |
//! | `live-chunk` | → | `t` (when the block arrived, page clock, ms) | `left`, `right: Float32Array` |
//! | `live-stop` | → | | |
//! | `backend` | → | `choice` ([`Backend`]: `auto`, `webgpu` or `cpu`; see [`crate::gpu`]) | |
//! | `ready` | ← | `info` ([`ModelInfo`]), `load_ms` | |
//! | `backend` | ← | `name` (where file analysis runs now: `webgpu` or `cpu`), `note` (why), `pending` (a switch is being checked) | |
//! | `progress` | ← | `stage`, `fraction` | |
//! | `result` | ← | `name`, `analysis` ([`Analysis`]) | `features: Float32Array` `[8, T, 64]` |
//! | `vam` | ← | `info` ([`VamInfo`]) | `map: Float32Array` `[T, 64]` |
//! | `live` | ← | `step` ([`LiveStep`]), `arrived` (page clock, ms) | `frames: Float32Array` `[n][8][64]` |
//! | `error` | ← | `during` ([`Stage`]), `message` | |
//!
//! A message that cannot be read (no envelope, JSON that is no message, an unknown kind, a
//! part missing or of the wrong type) is an error, never dropped: the worker answers it with
//! an `error` during `message`, and the page shows what it could not read in its error line.
//!
//! The analysis worker and the workers it starts — the WebGPU worker (`web/gpu`, only when
//! file analysis runs on WebGPU) and the CPU helpers (its own script under another name, which
//! take shares of a file's windows) — speak the same way: [`ToGpu`] and [`FromGpu`], each
//! request with an `id` that its answer carries:
//!
//! | kind | way | JSON fields | parts |
//! |---|---|---|---|
//! | `load` | → | `id` (start burn's WebGPU device, once, and put the model on it; a CPU helper loads it on flex) | `model: ArrayBuffer` (the model file) |
//! | `infer` | → | `id`, `progress` (report progress) | `features: Float32Array` `[8, T, 64]` |
//! | `loaded` | ← | `id`, `ms` | |
//! | `progress` | ← | `id`, `fraction` (only when asked for) | |
//! | `outputs` | ← | `id` | `outputs: Float32Array` `[ceil(T/5), 36]` |
//! | `error` | ← | `id` (none when the request could not be read), `message` | |
//! | `panic` | ← | `message` (the worker's wasm panicked: it is lost) | |
//!
//! Before a worker's handler is set, messages to it are held ([`Outbox`]); it says that it
//! runs with a plain `{kind: "started"}` ([`listen`]).

use std::cell::RefCell;
use std::rc::Rc;

use biseld::features::btff::Features;
use serde::{Deserialize, Deserializer, Serialize};
use wasm_bindgen::{JsCast, JsValue};

use crate::backend::Backend;
use crate::engine::{Analysis, LiveStep, ModelInfo, VamInfo};

/// What an error is about: the request that failed, or the worker itself. The page routes
/// errors by it (a VAM's to the VAM panel, a live session's to the microphone button, and
/// while the model loads, a failed load or a lost worker to the input waiting for it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// Loading the model (`load`).
    Load,
    /// A file's analysis (`analyze`).
    Analyze,
    /// A VAM (`vam`).
    Vam,
    /// Live analysis (`live-start`, `live-chunk`).
    Live,
    /// The worker itself: it crashed (a panic), its script stopped, or it stayed silent
    /// while it loaded the model.
    Worker,
    /// A message that could not be read.
    Message,
}

/// A recording to analyse: bytes (a demo clip, the explorer's render) or an uploaded file,
/// which the worker reads itself.
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    Bytes(Vec<u8>),
    File(web_sys::Blob),
}

impl Default for Input {
    fn default() -> Self {
        Input::Bytes(Vec::new())
    }
}

/// A message from the page to the analysis worker. Fields marked `skip` are the binary
/// parts, which travel beside the JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ToWorker {
    /// Fetch and load the model at `url`; file analysis on the CPU shares its windows among
    /// `workers` workers (this one and `workers − 1` helpers; `None`: one per core, at most
    /// [`MAX_CPU_WORKERS`]).
    Load {
        url: String,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        workers: Option<usize>,
    },
    /// Analyse a recording; `channels` is the ear pick `L,R` (empty: the file must be stereo).
    Analyze {
        name: String,
        channels: String,
        #[serde(skip)]
        input: Input,
    },
    /// The VAM of `class` over output frames `start..end` of the last analysed file.
    Vam {
        class: usize,
        start: usize,
        end: usize,
    },
    /// Start live analysis of a `rate`-Hz stream.
    LiveStart {
        #[serde(deserialize_with = "number_or_nan")]
        rate: f64,
    },
    /// One block of microphone samples, and when (page clock, ms) it arrived.
    LiveChunk {
        #[serde(deserialize_with = "number_or_nan")]
        t: f64,
        #[serde(skip)]
        left: Vec<f32>,
        #[serde(skip)]
        right: Vec<f32>,
    },
    LiveStop,
    /// Run file analysis on this choice.
    Backend {
        choice: Backend,
    },
}

/// Most CPU workers a file's network is shared among when the page does not say (the
/// analysis worker and up to three helpers: each holds its own copy of the model and wasm
/// memory).
pub const MAX_CPU_WORKERS: usize = 4;

/// A message from the analysis worker to the page. Fields marked `skip` are the binary
/// parts, which travel beside the JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FromWorker {
    /// The model is loaded (in `load_ms`).
    Ready {
        info: ModelInfo,
        #[serde(default, deserialize_with = "number_or_nan")]
        load_ms: f64,
    },
    /// Where file analysis runs (`name`: [`Backend::WebGpu`] or [`Backend::Cpu`]) and why;
    /// `pending` while a switch is being checked.
    Backend {
        name: Backend,
        note: String,
        pending: bool,
    },
    Progress {
        stage: String,
        #[serde(deserialize_with = "number_or_nan")]
        fraction: f64,
    },
    /// A file's analysis and its features `[8, T, 64]`.
    Result {
        name: String,
        analysis: Analysis,
        #[serde(skip, default = "no_features")]
        features: Features,
    },
    /// A VAM of the last analysed file: what it is, and the map `[T, 64]`.
    Vam {
        info: VamInfo,
        #[serde(skip)]
        map: Vec<f32>,
    },
    /// Live results: new output frames, feature frames (frame-major `[n][8][64]`), and when
    /// (page clock, ms) the block that produced them arrived from the microphone.
    Live {
        step: LiveStep,
        #[serde(deserialize_with = "number_or_nan")]
        arrived: f64,
        #[serde(skip)]
        frames: Vec<f32>,
    },
    Error {
        during: Stage,
        message: String,
    },
}

/// A request from the analysis worker to the WebGPU worker; `id` pairs it with its answer.
/// Fields marked `skip` are the binary parts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ToGpu {
    /// Start burn's WebGPU device (once: a second init panics) and put this model file on it.
    Load {
        id: u32,
        #[serde(skip)]
        model: Vec<u8>,
    },
    /// The network on raw BTFF features `[8, T, 64]`, with progress messages if `progress`.
    Infer {
        id: u32,
        progress: bool,
        #[serde(skip)]
        features: Vec<f32>,
    },
}

/// A message from the WebGPU worker to the analysis worker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum FromGpu {
    /// The model is on the device (`ms` since the request arrived).
    Loaded {
        id: u32,
        #[serde(deserialize_with = "number_or_nan")]
        ms: f64,
    },
    Progress {
        id: u32,
        #[serde(deserialize_with = "number_or_nan")]
        fraction: f64,
    },
    /// ACCDOA outputs `[ceil(T/5), 36]`.
    Outputs {
        id: u32,
        #[serde(skip)]
        outputs: Vec<f32>,
    },
    /// The request `id` failed (no id: a request that could not be read).
    Error { id: Option<u32>, message: String },
    /// The worker's wasm panicked: it is lost, and so is every request still open.
    Panic { message: String },
}

impl FromGpu {
    /// The request it answers (none for a panic or an unreadable request).
    pub fn id(&self) -> Option<u32> {
        match self {
            FromGpu::Loaded { id, .. } | FromGpu::Progress { id, .. } | FromGpu::Outputs { id, .. } => Some(*id),
            FromGpu::Error { id, .. } => *id,
            FromGpu::Panic { .. } => None,
        }
    }
}

/// A number that may be NaN: JSON has none (serde_json writes NaN as `null`), so `null`
/// reads back as NaN, for the receiver's own checks (a microphone rate the worker refuses).
fn number_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn no_features() -> Features {
    Features::from_frames(&[])
}

impl FromWorker {
    /// An error message.
    pub fn error(during: Stage, message: impl Into<String>) -> Self {
        FromWorker::Error { during, message: message.into() }
    }

    /// Whether it answers a request of the page (progress, live results and backend notes
    /// do not).
    pub fn answers(&self) -> bool {
        !matches!(self, FromWorker::Progress { .. } | FromWorker::Live { .. } | FromWorker::Backend { .. })
    }
}

/// A message ready to post: the envelope and its transfer list.
pub type Posted = (JsValue, js_sys::Array);

/// An envelope being built: `{msg}` plus parts, and the buffers to transfer.
struct Envelope {
    object: js_sys::Object,
    transfer: js_sys::Array,
}

impl Envelope {
    fn new(msg: &impl Serialize) -> Result<Self, String> {
        let json = serde_json::to_string(msg).map_err(|e| format!("a message could not be written: {e}"))?;
        let env = Self { object: js_sys::Object::new(), transfer: js_sys::Array::new() };
        env.set("msg", &json.into());
        Ok(env)
    }

    fn set(&self, key: &str, value: &JsValue) {
        let _ = js_sys::Reflect::set(&self.object, &JsValue::from_str(key), value);
    }

    /// A `Float32Array` part, its buffer transferred.
    fn f32s(self, key: &str, values: &[f32]) -> Self {
        let array = js_sys::Float32Array::from(values);
        self.transfer.push(&array.buffer());
        self.set(key, &array.into());
        self
    }

    /// An `ArrayBuffer` part, transferred.
    fn bytes(self, key: &str, bytes: &[u8]) -> Self {
        let buf = js_sys::Uint8Array::from(bytes).buffer();
        self.transfer.push(&buf);
        self.set(key, &buf.into());
        self
    }

    /// A part that is not transferred (a File is handed over as it is).
    fn plain(self, key: &str, value: &JsValue) -> Self {
        self.set(key, value);
        self
    }

    fn posted(self) -> Posted {
        (self.object.into(), self.transfer)
    }
}

/// The message of an envelope (its `msg` JSON).
fn read_msg<T: serde::de::DeserializeOwned>(data: &JsValue) -> Result<T, String> {
    let Some(json) = get(data, "msg").as_string() else {
        let kind = get_str(data, "kind");
        let what = if kind.is_empty() { String::new() } else { format!(" (kind {kind:?})") };
        return Err(format!("a message that is no envelope{what}"));
    };
    serde_json::from_str(&json).map_err(|e| format!("an unreadable message ({e})"))
}

/// A `Float32Array` part.
fn read_f32s(data: &JsValue, key: &str) -> Result<Vec<f32>, String> {
    get(data, key)
        .dyn_into::<js_sys::Float32Array>()
        .map(|a| a.to_vec())
        .map_err(|_| format!("a message whose {key:?} is no Float32Array"))
}

/// An `ArrayBuffer` part.
fn read_bytes(data: &JsValue, key: &str) -> Result<Vec<u8>, String> {
    get(data, key)
        .dyn_into::<js_sys::ArrayBuffer>()
        .map(|b| js_sys::Uint8Array::new(&b).to_vec())
        .map_err(|_| format!("a message whose {key:?} is no ArrayBuffer"))
}

impl ToWorker {
    /// The envelope to post, its binary parts transferred.
    pub fn encode(&self) -> Result<Posted, String> {
        let env = Envelope::new(self)?;
        Ok(match self {
            ToWorker::Analyze { input: Input::Bytes(b), .. } => env.bytes("bytes", b),
            ToWorker::Analyze { input: Input::File(f), .. } => env.plain("file", f),
            ToWorker::LiveChunk { left, right, .. } => env.f32s("left", left).f32s("right", right),
            _ => env,
        }
        .posted())
    }

    /// Reads an envelope: the message and its parts. The error says what is wrong with it.
    pub fn decode(data: &JsValue) -> Result<Self, String> {
        let mut msg: Self = read_msg(data)?;
        match &mut msg {
            ToWorker::Analyze { input, .. } => {
                *input = match get(data, "file").dyn_into::<web_sys::Blob>() {
                    Ok(blob) => Input::File(blob),
                    Err(_) => Input::Bytes(read_bytes(data, "bytes")?),
                }
            }
            ToWorker::LiveChunk { left, right, .. } => {
                *left = read_f32s(data, "left")?;
                *right = read_f32s(data, "right")?;
            }
            _ => {}
        }
        Ok(msg)
    }
}

impl FromWorker {
    /// The envelope to post, its binary parts transferred.
    pub fn encode(&self) -> Result<Posted, String> {
        let env = Envelope::new(self)?;
        Ok(match self {
            FromWorker::Result { features, .. } => env.f32s("features", features.as_slice()),
            FromWorker::Vam { map, .. } => env.f32s("map", map),
            FromWorker::Live { frames, .. } => env.f32s("frames", frames),
            _ => env,
        }
        .posted())
    }

    /// Reads an envelope: the message and its parts. The error says what is wrong with it.
    pub fn decode(data: &JsValue) -> Result<Self, String> {
        let mut msg: Self = read_msg(data)?;
        match &mut msg {
            FromWorker::Result { features, .. } => {
                *features = Features::from_raw(read_f32s(data, "features")?)
                    .ok_or("features of the wrong shape (not [8, T, 64])")?;
            }
            FromWorker::Vam { map, .. } => *map = read_f32s(data, "map")?,
            FromWorker::Live { frames, .. } => *frames = read_f32s(data, "frames")?,
            _ => {}
        }
        Ok(msg)
    }
}

impl ToGpu {
    /// The envelope to post, its binary part transferred.
    pub fn encode(&self) -> Result<Posted, String> {
        let env = Envelope::new(self)?;
        Ok(match self {
            ToGpu::Load { model, .. } => env.bytes("model", model),
            ToGpu::Infer { features, .. } => env.f32s("features", features),
        }
        .posted())
    }

    /// Reads an envelope: the message and its part. The error says what is wrong with it.
    pub fn decode(data: &JsValue) -> Result<Self, String> {
        let mut msg: Self = read_msg(data)?;
        match &mut msg {
            ToGpu::Load { model, .. } => *model = read_bytes(data, "model")?,
            ToGpu::Infer { features, .. } => *features = read_f32s(data, "features")?,
        }
        Ok(msg)
    }
}

impl FromGpu {
    /// The envelope to post, its binary part transferred.
    pub fn encode(&self) -> Result<Posted, String> {
        let env = Envelope::new(self)?;
        Ok(match self {
            FromGpu::Outputs { outputs, .. } => env.f32s("outputs", outputs),
            _ => env,
        }
        .posted())
    }

    /// Reads an envelope: the message and its part. The error says what is wrong with it.
    pub fn decode(data: &JsValue) -> Result<Self, String> {
        let mut msg: Self = read_msg(data)?;
        if let FromGpu::Outputs { outputs, .. } = &mut msg {
            *outputs = read_f32s(data, "outputs")?;
        }
        Ok(msg)
    }
}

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

/// Posts a typed message from the analysis worker to the page, its parts transferred.
pub fn post_to_page(msg: &FromWorker) {
    match msg.encode() {
        Ok((envelope, transfer)) => {
            let _ = worker_scope().post_message_with_transfer(&envelope, &transfer);
        }
        // Only a value serde cannot write (none of ours): say so rather than go silent.
        Err(e) => post_error_to_page(Stage::Message, &e),
    }
}

/// Posts an error from the analysis worker to the page (an envelope written by hand, so it
/// cannot fail to be written).
pub fn post_error_to_page(during: Stage, message: &str) {
    let msg = FromWorker::error(during, message);
    let json = serde_json::to_string(&msg).unwrap_or_else(|_| {
        r#"{"kind":"error","during":"worker","message":"the worker could not write an error message"}"#.into()
    });
    post(&object(&[("msg", json.into())]));
}

/// Posts a typed message from the WebGPU worker to the analysis worker, its part transferred.
pub fn post_to_analysis_worker(msg: &FromGpu) {
    match msg.encode() {
        Ok((envelope, transfer)) => {
            let _ = worker_scope().post_message_with_transfer(&envelope, &transfer);
        }
        Err(e) => {
            // Only a value serde cannot write (none of ours): an envelope written by hand.
            let json = serde_json::json!({"kind": "error", "id": msg.id(), "message": e}).to_string();
            post(&object(&[("msg", json.into())]));
        }
    }
}

/// Installs a worker's message handler for the worker's lifetime and tells whoever started
/// it that it runs (`{kind: "started"}`: see [`Outbox`]).
pub fn listen(on_message: wasm_bindgen::closure::Closure<dyn FnMut(web_sys::MessageEvent)>) {
    worker_scope().set_onmessage(Some(on_message.as_ref().unchecked_ref()));
    on_message.forget();
    post(&object(&[("kind", "started".into())]));
}

/// Whether a message is a worker's `{kind: "started"}`.
pub fn is_started(msg: &JsValue) -> bool {
    get_str(msg, "kind") == "started"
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

#[cfg(test)]
mod tests {
    use super::*;

    fn json<T: Serialize>(m: &T) -> serde_json::Value {
        serde_json::to_value(m).expect("serializes")
    }

    #[test]
    fn messages_carry_their_kind_and_keep_binary_parts_out_of_the_json() {
        let chunk = ToWorker::LiveChunk { t: 12.5, left: vec![0.5; 4], right: vec![-0.5; 4] };
        assert_eq!(json(&chunk), serde_json::json!({"kind": "live-chunk", "t": 12.5}));
        let pick = ToWorker::Backend { choice: Backend::WebGpu };
        assert_eq!(json(&pick), serde_json::json!({"kind": "backend", "choice": "webgpu"}));
        assert_eq!(json(&ToWorker::LiveStop), serde_json::json!({"kind": "live-stop"}));
        let analyze = ToWorker::Analyze { name: "a.wav".into(), channels: "2,5".into(), input: Input::Bytes(vec![1]) };
        assert_eq!(json(&analyze), serde_json::json!({"kind": "analyze", "name": "a.wav", "channels": "2,5"}));
        let err = FromWorker::error(Stage::Vam, "no");
        assert_eq!(json(&err), serde_json::json!({"kind": "error", "during": "vam", "message": "no"}));
        let used = FromWorker::Backend { name: Backend::Cpu, note: "n".into(), pending: false };
        assert_eq!(json(&used)["name"], "cpu");
    }

    #[test]
    fn the_json_part_reads_back_and_unknown_or_malformed_messages_are_errors() {
        for m in [
            ToWorker::Load { url: "./m.biseld".into(), workers: None },
            ToWorker::Load { url: "./m.biseld".into(), workers: Some(1) },
            ToWorker::Vam { class: 3, start: 10, end: 20 },
            ToWorker::LiveStart { rate: 48000.0 },
            ToWorker::LiveStop,
            ToWorker::Backend { choice: Backend::Auto },
        ] {
            let back: ToWorker = serde_json::from_value(json(&m)).expect("reads back");
            assert_eq!(back, m);
        }
        let back: FromWorker = serde_json::from_value(json(&FromWorker::error(Stage::Worker, "x"))).expect("reads");
        assert_eq!(back, FromWorker::error(Stage::Worker, "x"));
        for bad in [
            r#"{"kind": "explode"}"#,
            r#"{"kind": "backend", "choice": "gpu"}"#,
            r#"{"kind": "vam", "class": -1, "start": 0, "end": 1}"#,
            r#"{"kind": "vam", "class": 1}"#,
            r#"{"url": "./m.biseld"}"#,
            "not json",
        ] {
            assert!(serde_json::from_str::<ToWorker>(bad).is_err(), "{bad}");
        }
        assert!(serde_json::from_str::<FromWorker>(r#"{"kind": "error", "during": "lunch", "message": ""}"#).is_err());
    }

    #[test]
    fn a_nan_number_reads_back_as_nan_for_the_receiver_to_refuse() {
        let start = serde_json::to_string(&ToWorker::LiveStart { rate: f64::NAN }).expect("writes");
        assert!(matches!(serde_json::from_str(&start), Ok(ToWorker::LiveStart { rate }) if rate.is_nan()));
        assert!(serde_json::from_str::<ToWorker>(r#"{"kind": "live-start", "rate": "fast"}"#).is_err());
    }

    #[test]
    fn only_answers_count_as_answers() {
        assert!(FromWorker::error(Stage::Analyze, "x").answers());
        assert!(!FromWorker::Progress { stage: "btff".into(), fraction: 0.5 }.answers());
    }

    #[test]
    fn the_webgpu_messages_carry_their_ids_and_read_back() {
        let infer = ToGpu::Infer { id: 7, progress: true, features: vec![0.5; 3] };
        assert_eq!(json(&infer), serde_json::json!({"kind": "infer", "id": 7, "progress": true}));
        assert_eq!(json(&ToGpu::Load { id: 1, model: vec![1, 2] }), serde_json::json!({"kind": "load", "id": 1}));
        for m in [
            FromGpu::Loaded { id: 1, ms: 250.0 },
            FromGpu::Progress { id: 2, fraction: 0.5 },
            FromGpu::Error { id: None, message: "unreadable".into() },
            FromGpu::Panic { message: "index out of bounds".into() },
        ] {
            let back: FromGpu = serde_json::from_value(json(&m)).expect("reads back");
            assert_eq!(back, m);
        }
        assert_eq!(FromGpu::Outputs { id: 4, outputs: vec![] }.id(), Some(4));
        assert_eq!(FromGpu::Error { id: Some(5), message: String::new() }.id(), Some(5));
        assert_eq!(FromGpu::Panic { message: String::new() }.id(), None);
        for bad in [r#"{"kind": "infer", "progress": true}"#, r#"{"kind": "load", "id": -1}"#, r#"{"kind": "warp"}"#] {
            assert!(serde_json::from_str::<ToGpu>(bad).is_err(), "{bad}");
        }
    }

    /// The envelope with its typed-array parts (JS objects: wasm only, under Node.js).
    #[cfg(target_arch = "wasm32")]
    #[wasm_bindgen_test::wasm_bindgen_test]
    fn envelopes_carry_their_parts_as_transferred_typed_arrays() {
        let chunk = ToWorker::LiveChunk { t: 1.0, left: vec![0.25, 0.5], right: vec![-1.0, 1.0] };
        let (env, transfer) = chunk.encode().expect("encodes");
        assert_eq!(transfer.length(), 2, "both channels' buffers are transferred");
        assert!(get(&env, "left").is_instance_of::<js_sys::Float32Array>());
        assert_eq!(ToWorker::decode(&env), Ok(chunk));
        let bytes = ToWorker::Analyze { name: "x".into(), channels: String::new(), input: Input::Bytes(vec![1, 2, 3]) };
        let (env, transfer) = bytes.encode().expect("encodes");
        assert_eq!(transfer.length(), 1);
        assert_eq!(ToWorker::decode(&env), Ok(bytes));
        let features = Features::from_raw(vec![0.5; 8 * 64 * 2]).expect("two frames");
        let info = serde_json::from_str::<Analysis>(
            r#"{"duration_s":1,"frames":2,"outputs":[],"events":[],"timings":{"decode_ms":0,"btff_ms":0,"model_ms":0},"backend":"cpu"}"#,
        )
        .expect("an analysis");
        let result = FromWorker::Result { name: "x".into(), analysis: info.clone(), features };
        let (env, _) = result.encode().expect("encodes");
        assert_eq!(FromWorker::decode(&env), Ok(result));
        // A missing part, features of the wrong shape, no envelope at all: errors.
        let _ = js_sys::Reflect::set(&env, &"features".into(), &js_sys::Float32Array::new_with_length(7));
        assert!(FromWorker::decode(&env).is_err_and(|e| e.contains("shape")));
        let _ = js_sys::Reflect::delete_property(env.unchecked_ref::<js_sys::Object>(), &"features".into());
        assert!(FromWorker::decode(&env).is_err_and(|e| e.contains("Float32Array")));
        let infer = ToGpu::Infer { id: 3, progress: false, features: vec![0.25; 8 * 64] };
        let (env, transfer) = infer.encode().expect("encodes");
        assert_eq!(transfer.length(), 1);
        assert_eq!(ToGpu::decode(&env), Ok(infer));
        let outputs = FromGpu::Outputs { id: 3, outputs: vec![0.5; 36] };
        let (env, _) = outputs.encode().expect("encodes");
        assert_eq!(FromGpu::decode(&env), Ok(outputs));
        let _ = js_sys::Reflect::delete_property(env.unchecked_ref::<js_sys::Object>(), &"outputs".into());
        assert!(FromGpu::decode(&env).is_err_and(|e| e.contains("Float32Array")));
        assert!(ToWorker::decode(&object(&[("kind", "load".into())])).is_err_and(|e| e.contains("envelope")));
        assert!(ToWorker::decode(&JsValue::NULL).is_err());
    }
}

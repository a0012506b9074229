//! The live microphone on the page side: the JS glue (`web/mic.js`: getUserMedia +
//! AudioWorklet), the button's state, and [`LiveBuf`], which collects the worker's live
//! results into the same [`Analysis`] + [`Features`] the file views draw.

use std::collections::VecDeque;

use biseld::accdoa::{self, N_OUTPUTS};
use biseld::btff::{Features, N_BANDS, N_CHANNELS};
use wasm_bindgen::prelude::*;
use wasm_bindgen_futures::JsFuture;

use crate::engine::{Analysis, LiveStep, Timings, MAX_GAP_FRAMES};

/// Output frames kept for the live timeline and events (60 s).
pub const KEEP_OUTPUT_FRAMES: usize = 600;
/// Feature frames kept for the live maps (10 s).
pub const KEEP_FEATURE_FRAMES: usize = 500;

/// The microphone button's `data-state`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MicState {
    Off,
    Starting,
    On,
    Error,
}

impl MicState {
    pub fn state(self) -> &'static str {
        match self {
            MicState::Off => "off",
            MicState::Starting => "starting",
            MicState::On => "on",
            MicState::Error => "error",
        }
    }
}

/// Live results so far.
#[derive(Debug, Default)]
pub struct LiveBuf {
    /// Output frames `first_output ..`, 36 values each.
    outputs: VecDeque<[f32; N_OUTPUTS]>,
    first_output: u32,
    /// Newest feature frames (`[8][64]` each).
    features: VecDeque<Vec<f32>>,
    frames_seen: u64,
    model_ms: f64,
    threshold: Option<f32>,
}

impl LiveBuf {
    /// The activity threshold of the loaded model (set by the page when the model is ready).
    pub fn set_threshold(&mut self, t: f32) {
        self.threshold = Some(t);
    }

    pub fn threshold(&self) -> f32 {
        self.threshold.unwrap_or(accdoa::DEFAULT_THRESHOLD)
    }

    /// Adds one worker step (its updates arrive in order).
    pub fn add(&mut self, step: &LiveStep, frames: &[f32]) {
        for u in &step.updates {
            for (k, o) in u.outputs.chunks_exact(N_OUTPUTS).enumerate() {
                let idx = u.first + k as u32;
                if idx < self.first_output + self.outputs.len() as u32 {
                    continue; // already have it
                }
                if self.outputs.is_empty() {
                    self.first_output = idx;
                }
                let mut a = [0.0f32; N_OUTPUTS];
                a.copy_from_slice(o);
                self.outputs.push_back(a);
            }
        }
        while self.outputs.len() > KEEP_OUTPUT_FRAMES {
            self.outputs.pop_front();
            self.first_output += 1;
        }
        for f in frames.chunks_exact(N_CHANNELS * N_BANDS) {
            self.features.push_back(f.to_vec());
        }
        while self.features.len() > KEEP_FEATURE_FRAMES {
            self.features.pop_front();
        }
        self.frames_seen = step.frames_seen;
        self.model_ms += step.model_ms;
    }

    /// The results as an analysis of the kept span (events over the last 60 s; times from the
    /// start of the live session) and the newest feature frames.
    pub fn snapshot(&self) -> (Analysis, Features) {
        let flat: Vec<f32> = self.outputs.iter().flatten().copied().collect();
        let dets = accdoa::detections(&flat, self.first_output, self.threshold());
        let events = accdoa::events(&dets, MAX_GAP_FRAMES);
        let t = self.features.len();
        let mut data = vec![0.0f32; N_CHANNELS * t * N_BANDS];
        for (i, f) in self.features.iter().enumerate() {
            for c in 0..N_CHANNELS {
                data[(c * t + i) * N_BANDS..(c * t + i + 1) * N_BANDS]
                    .copy_from_slice(&f[c * N_BANDS..(c + 1) * N_BANDS]);
            }
        }
        let features = Features::from_raw(data).unwrap_or_else(|| Features::from_frames(&[]));
        let duration_s = self.frames_seen as f64 * 0.02;
        let analysis = Analysis {
            duration_s,
            frames: self.frames_seen as usize,
            outputs: flat,
            events,
            timings: Timings { model_ms: self.model_ms, ..Default::default() },
        };
        (analysis, features)
    }
}

#[wasm_bindgen(module = "/mic.js")]
extern "C" {
    #[wasm_bindgen(catch)]
    fn start_mic(on_chunk: &JsValue, on_error: &JsValue) -> Result<js_sys::Promise, JsValue>;
}

/// A running microphone: its sample rate, device label and the stop function.
pub struct MicHandle {
    pub rate: f64,
    pub label: String,
    stop: js_sys::Function,
    _closures: (JsValue, JsValue),
}

impl std::fmt::Debug for MicHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MicHandle").field("rate", &self.rate).field("label", &self.label).finish_non_exhaustive()
    }
}

impl MicHandle {
    pub fn stop(self) {
        let _ = self.stop.call0(&JsValue::NULL);
    }
}

fn js_error_text(e: &JsValue) -> String {
    js_sys::Reflect::get(e, &"message".into())
        .ok()
        .and_then(|m| m.as_string())
        .or_else(|| e.as_string())
        .unwrap_or_else(|| format!("{e:?}"))
}

/// Opens the microphone (asks for permission); blocks of samples go to `on_chunk`.
pub async fn start(
    on_chunk: impl FnMut(js_sys::Float32Array, js_sys::Float32Array, f64) + 'static,
    on_error: impl FnMut(String) + 'static,
) -> Result<MicHandle, String> {
    let chunk = Closure::<dyn FnMut(js_sys::Float32Array, js_sys::Float32Array, f64)>::new(on_chunk).into_js_value();
    let err = Closure::<dyn FnMut(String)>::new(on_error).into_js_value();
    let promise = start_mic(&chunk, &err).map_err(|e| js_error_text(&e))?;
    let h = JsFuture::from(promise).await.map_err(|e| js_error_text(&e))?;
    let get = |k: &str| js_sys::Reflect::get(&h, &k.into()).unwrap_or(JsValue::UNDEFINED);
    let rate = get("rate").as_f64().unwrap_or(f64::NAN);
    let label = get("label").as_string().unwrap_or_default();
    let stop: js_sys::Function = get("stop").dyn_into().map_err(|_| "the microphone glue returned no stop function")?;
    Ok(MicHandle { rate, label, stop, _closures: (chunk, err) })
}

//! The live microphone on the page side: the JS glue (`web/mic.js`: getUserMedia +
//! AudioWorklet), the button's state, and [`LiveBuf`], which collects the worker's live
//! results into the same [`Analysis`] + [`Features`] the file views draw.

use std::collections::VecDeque;

use biseld::data::labels::{self, LabelRow};
use biseld::features::btff::{Features, N_BANDS, N_CHANNELS};
use biseld::pipeline::accdoa::{self, N_OUTPUTS};
use wasm_bindgen::prelude::*;
use wasm_bindgen_futures::JsFuture;

use crate::backend::Backend;
use crate::engine::{Analysis, LiveStep, Timings};

/// Output frames kept for the live timeline and events (60 s).
pub const KEEP_OUTPUT_FRAMES: usize = 600;
/// Feature frames kept for the live maps (10 s).
pub const KEEP_FEATURE_FRAMES: usize = 500;

/// The microphone button's `data-state`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MicState {
    Off,
    /// Asked for while the model loads: it starts once the model is ready.
    Waiting,
    Starting,
    On,
    Error,
}

impl MicState {
    pub fn state(self) -> &'static str {
        match self {
            MicState::Off => "off",
            MicState::Waiting => "waiting",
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
    worker_bytes: f64,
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
        if step.memory_bytes > 0.0 {
            self.worker_bytes = step.memory_bytes;
        }
    }

    /// The worker's wasm memory as last reported, bytes (0 before the first report).
    pub fn worker_bytes(&self) -> f64 {
        self.worker_bytes
    }

    /// The results as an analysis of the kept span (events over the last 60 s; times from the
    /// start of the live session).
    pub fn analysis(&self) -> Analysis {
        let flat: Vec<f32> = self.outputs.iter().flatten().copied().collect();
        let events = accdoa::decode_events(&flat, self.first_output, self.threshold());
        Analysis {
            duration_s: self.frames_seen as f64 * 0.02,
            frames: self.frames_seen as usize,
            outputs: flat,
            events,
            timings: Timings { model_ms: self.model_ms, ..Default::default() },
            // Live analysis always runs on the CPU (docs/APP.md, "Backends").
            backend: Backend::Cpu,
            fallback: None,
            workers: 1,
        }
    }

    /// The newest feature frames as `[8, T, 64]` (the live sub-maps; built only when they
    /// are redrawn).
    pub fn features(&self) -> Features {
        let t = self.features.len();
        let mut data = vec![0.0f32; N_CHANNELS * t * N_BANDS];
        for (i, f) in self.features.iter().enumerate() {
            for c in 0..N_CHANNELS {
                data[(c * t + i) * N_BANDS..(c * t + i + 1) * N_BANDS]
                    .copy_from_slice(&f[c * N_BANDS..(c + 1) * N_BANDS]);
            }
        }
        Features::from_raw(data).unwrap_or_else(|| Features::from_frames(&[]))
    }
}

/// Entries kept in the operator view's event log (older ones scroll out).
pub const LOG_ENTRIES: usize = 200;

/// The classes that raise an alert by default in the operator view: alarm, baby, crash and
/// the two screams (docs/APP.md "Operator view").
pub const DEFAULT_ALERT_CLASSES: [usize; 5] = [0, 1, 3, 5, 9];

/// One line of the operator view's log: an event as it was last seen.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEntry {
    /// Increments per new entry (a stable key for the list).
    pub id: u64,
    pub class: usize,
    /// Output frames since the live session started (100 ms), end exclusive.
    pub start: u32,
    pub end: u32,
    pub azimuth: f32,
    pub elevation: f32,
    pub alert: bool,
    /// The wall clock at its start, ms since the Unix epoch (the remote head's capture clock
    /// for a remote source); NaN when the live session has no clock.
    pub wall_ms: f64,
}

/// The operator view's event log: bounded ([`LOG_ENTRIES`]), fed with the live snapshot's
/// events (the last 60 s, re-decoded every hop), so an event that grows is updated in place
/// and an event is logged once. Memory stays flat however long it runs.
#[derive(Debug, Default)]
pub struct OperatorLog {
    entries: VecDeque<LogEntry>,
    next_id: u64,
    alerts_raised: u64,
}

impl OperatorLog {
    /// Newest first.
    pub fn entries(&self) -> impl Iterator<Item = &LogEntry> {
        self.entries.iter().rev()
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Alerts raised since the log started.
    pub fn alerts_raised(&self) -> u64 {
        self.alerts_raised
    }

    /// Merges a snapshot's events; returns the entries that are new and of an alert class.
    /// An event continues an entry of its class when it starts inside (or right after) it.
    /// `wall_of` gives the wall clock (ms) of an output frame, for new entries.
    pub fn update(
        &mut self,
        events: &[accdoa::Event],
        alert_classes: &[usize],
        wall_of: &dyn Fn(u32) -> f64,
    ) -> Vec<LogEntry> {
        let mut raised = Vec::new();
        for e in events {
            let class = usize::from(e.class);
            let known = self
                .entries
                .iter_mut()
                .rev()
                .take(64)
                .find(|x| x.class == class && e.start <= x.end + accdoa::MAX_GAP_FRAMES && x.start <= e.end);
            match known {
                Some(x) => {
                    x.start = x.start.min(e.start);
                    x.end = x.end.max(e.end);
                    x.azimuth = e.direction.azimuth;
                    x.elevation = e.direction.elevation;
                }
                None => {
                    let entry = LogEntry {
                        id: self.next_id,
                        class,
                        start: e.start,
                        end: e.end,
                        azimuth: e.direction.azimuth,
                        elevation: e.direction.elevation,
                        alert: alert_classes.contains(&class),
                        wall_ms: wall_of(e.start),
                    };
                    self.next_id += 1;
                    if entry.alert {
                        self.alerts_raised += 1;
                        raised.push(entry.clone());
                    }
                    self.entries.push_back(entry);
                    while self.entries.len() > LOG_ENTRIES {
                        self.entries.pop_front();
                    }
                }
            }
        }
        raised
    }

    /// The log as the project's label CSV (docs/CONVENTIONS.md §5), frame 0 at the earliest
    /// entry's wall-clock start, each entry placed by its own wall clock (so a reconnect's gap
    /// keeps its true length), one row per 100-ms frame with the entry's last direction; and
    /// that start (ms since the Unix epoch). `None` when no entry has a clock.
    pub fn to_csv(&self) -> Option<(String, f64)> {
        let timed: Vec<&LogEntry> = self.entries.iter().filter(|e| e.wall_ms.is_finite()).collect();
        let t0 = timed.iter().map(|e| e.wall_ms).fold(f64::INFINITY, f64::min);
        if !t0.is_finite() {
            return None;
        }
        let mut rows = Vec::new();
        for e in timed {
            let first = ((e.wall_ms - t0) / 100.0).round() as u32;
            for k in 0..e.end.saturating_sub(e.start) {
                rows.push(LabelRow::new(first + k, e.class.min(11) as u8, e.azimuth, e.elevation));
            }
        }
        rows.dedup();
        Some((labels::write(&rows), t0))
    }
}

/// The wall clock (ms) of output frame `frame` of a live session whose clock is `anchor`
/// (seconds into the live timeline, wall ms there); NaN without one.
pub fn wall_of_frame(anchor: Option<(f64, f64)>, frame: u32) -> f64 {
    anchor.map_or(f64::NAN, |(at_s, wall)| wall + (f64::from(frame) * 0.1 - at_s) * 1000.0)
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

#[cfg(test)]
mod tests {
    use super::*;
    use biseld::geometry::Direction;
    use biseld::pipeline::accdoa::Event;

    fn ev(class: u8, start: u32, end: u32, az: f32) -> Event {
        Event { class, start, end, direction: Direction::new(az, 0.0), confidence: 0.9, track: vec![] }
    }

    #[test]
    fn an_event_is_logged_once_and_grows_in_place() {
        let mut log = OperatorLog::default();
        let alerts = log.update(&[ev(0, 10, 12, 30.0)], &DEFAULT_ALERT_CLASSES, &no_clock);
        assert_eq!(alerts.len(), 1, "alarm is an alert class");
        // The next snapshot sees the same alarm, longer, and a new speech event.
        let alerts = log.update(&[ev(0, 10, 15, 32.0), ev(10, 14, 16, -40.0)], &DEFAULT_ALERT_CLASSES, &no_clock);
        assert!(alerts.is_empty(), "the alarm continues; male speech is not an alert class");
        let e: Vec<&LogEntry> = log.entries().collect();
        assert_eq!(e.len(), 2);
        assert_eq!((e[1].class, e[1].start, e[1].end, e[1].azimuth), (0, 10, 15, 32.0));
        assert!(!e[0].alert && e[1].alert);
        // After a gap of more than one frame, the same class is a new event (a new alert).
        assert_eq!(log.update(&[ev(0, 18, 20, 0.0)], &DEFAULT_ALERT_CLASSES, &no_clock).len(), 1);
        assert_eq!(log.alerts_raised(), 2);
        // With no alert classes chosen, nothing alerts.
        assert!(log.update(&[ev(3, 40, 41, 0.0)], &[], &no_clock).is_empty());
        assert_eq!(log.to_csv(), None, "no clock, no wall-clock CSV");
    }

    fn no_clock(_: u32) -> f64 {
        f64::NAN
    }

    #[test]
    fn the_log_saves_as_label_csv_on_the_wall_clock() {
        let mut log = OperatorLog::default();
        // Frame 0 of the live timeline was at wall 1,000,000 ms.
        let clock = |f: u32| wall_of_frame(Some((0.0, 1_000_000.0)), f);
        log.update(&[ev(4, 10, 12, -179.6)], &[], &clock);
        // After a reconnect the timeline restarted its clock: frame 0 is now 60 s later.
        let later = |f: u32| wall_of_frame(Some((1.0, 1_060_000.0)), f);
        log.update(&[ev(8, 20, 21, 45.2)], &[], &later);
        let (csv, t0) = log.to_csv().expect("clocked entries");
        assert_eq!(t0, 1_001_000.0);
        let rows = labels::parse(&csv).expect("the project's label CSV");
        let r: Vec<(u32, u8, i32)> = rows.iter().map(|r| (r.frame, r.class, r.azimuth)).collect();
        // The dog at frames 0 and 1 (azimuth wrapped to 180), the knock 60 s (600 frames) later.
        assert_eq!(r, vec![(0, 4, 180), (1, 4, 180), (600, 8, 45)]);
        assert!((wall_of_frame(Some((2.0, 5000.0)), 30) - 6000.0).abs() < 1e-9);
        assert!(wall_of_frame(None, 3).is_nan());
    }

    #[test]
    fn the_log_is_bounded() {
        let mut log = OperatorLog::default();
        for k in 0..(LOG_ENTRIES as u32 * 3) {
            log.update(&[ev((k % 12) as u8, 10 * k, 10 * k + 2, 0.0)], &DEFAULT_ALERT_CLASSES, &no_clock);
        }
        assert_eq!(log.len(), LOG_ENTRIES);
        let newest = log.entries().next().unwrap();
        assert_eq!(newest.id, LOG_ENTRIES as u64 * 3 - 1);
    }
}

//! The analysis engine that runs inside the Web Worker (and natively in tests): bytes of a
//! file → decode + resample (core crate) → BTFF → BiSELDnet (burn flex) → ACCDOA → events.
//! No browser API here, so the same code is tested natively and in wasm.

use biseld::accdoa::{self, Event};
use biseld::audio::{self, ChannelPick};
use biseld::btff::{BtffConfig, Features};
use biseld::chunk::{ChunkConfig, ChunkError};
use biseld::model::Predictor;
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

/// Output frames between the events' gaps that are bridged (SPEC §8 / issue 5: one).
pub const MAX_GAP_FRAMES: u32 = 1;

/// What the page shows about the loaded model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    /// `trinity` or `crnn`, with its preset-like description.
    pub name: String,
    pub parameters: usize,
    /// The activity threshold the page applies (stored with the model).
    pub threshold: f32,
    /// Training notes stored in the file (data, epochs, validation scores), as JSON.
    pub training: serde_json::Value,
}

/// Timings of one analysis, milliseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    pub decode_ms: f64,
    pub btff_ms: f64,
    pub model_ms: f64,
}

impl Timings {
    pub fn total_ms(&self) -> f64 {
        self.decode_ms + self.btff_ms + self.model_ms
    }
}

/// The result of analysing one recording (everything but the features, which travel
/// separately as a transferable `Float32Array`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    pub duration_s: f64,
    /// Feature frames T (features are `[8, T, 64]`).
    pub frames: usize,
    /// ACCDOA outputs, `[ceil(T/5), 36]` row-major.
    pub outputs: Vec<f32>,
    pub events: Vec<Event>,
    pub timings: Timings,
}

/// A loaded model plus the BTFF extractor it needs.
#[derive(Debug)]
pub struct Engine {
    predictor: Predictor,
    pub threshold: f32,
}

/// Runs `f` and returns its result and the milliseconds it took (`clock` is the caller's
/// monotonic clock: `performance.now()` in the browser, `Instant` natively).
fn timed<T>(clock: &dyn Fn() -> f64, f: impl FnOnce() -> T) -> (T, f64) {
    let t0 = clock();
    let v = f();
    (v, clock() - t0)
}

impl Engine {
    /// Loads a model file's bytes (`.biseld`). The error names what is wrong with the file.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let predictor = Predictor::from_bytes(bytes, Device::flex()).map_err(|e| {
            format!("the model file cannot be used: {e}. Rebuild the app with a model from `biseld train`.")
        })?;
        let threshold = predictor.threshold();
        Ok(Self { predictor, threshold })
    }

    pub fn info(&self) -> ModelInfo {
        let h = &self.predictor.file.header;
        let name = match &h.model {
            biseld::model::ModelConfig::Trinity(c) => {
                format!("Trinity BiSELDnet (stem {}, {} modules)", c.stem, c.channels.len())
            }
            biseld::model::ModelConfig::Crnn(_) => "CRNN BiSELDnet v1".to_string(),
        };
        ModelInfo {
            name,
            parameters: burn::module::Module::num_params(&self.predictor.net),
            threshold: self.threshold,
            training: h.training.clone(),
        }
    }

    pub fn btff_config(&self) -> BtffConfig {
        self.predictor.btff_config()
    }

    /// Decodes and resamples a file held in memory (two channels = left, right).
    pub fn decode(bytes: &[u8]) -> Result<(Vec<f32>, Vec<f32>), String> {
        let a = audio::decode_32k(bytes, ChannelPick::Stereo).map_err(|e| e.to_string())?;
        Ok((a.left, a.right))
    }

    /// [`Engine::decode`] that frees the file's bytes before resampling
    /// ([`audio::decode_32k_owned`]): a wasm32 worker has at most 4 GiB.
    pub fn decode_owned(bytes: Vec<u8>) -> Result<(Vec<f32>, Vec<f32>), String> {
        let a = audio::decode_32k_owned(bytes, ChannelPick::Stereo).map_err(|e| e.to_string())?;
        Ok((a.left, a.right))
    }

    /// The whole pipeline on a file. `progress(stage, fraction)` is called as it goes
    /// (stages `decode`, `features`, `model`); `clock` gives milliseconds.
    pub fn analyze(
        &self,
        bytes: Vec<u8>,
        clock: &dyn Fn() -> f64,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Features, Analysis), String> {
        progress("decode", 0.0);
        let (decoded, decode_ms) = timed(clock, || Self::decode_owned(bytes));
        let (left, right) = decoded?;
        progress("features", 0.0);
        let (feats, btff_ms) = timed(clock, || self.btff_config().init().compute(&left, &right));
        let feats = feats.map_err(|e| e.to_string())?;
        let duration_s = left.len() as f64 / f64::from(biseld::SAMPLE_RATE);
        drop((left, right)); // not needed past the features (memory of long files)
        let (inferred, model_ms) = timed(clock, || self.infer(&feats, progress));
        let (outputs, events) = inferred?;
        let analysis = Analysis {
            duration_s,
            frames: feats.frames(),
            outputs,
            events,
            timings: Timings { decode_ms, btff_ms, model_ms },
        };
        progress("done", 1.0);
        Ok((feats, analysis))
    }

    /// Network outputs `[ceil(T/5), 36]` and events of a recording's raw BTFF, reporting
    /// the fraction of windows done.
    pub fn infer(
        &self,
        feats: &Features,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Vec<f32>, Vec<Event>), String> {
        let chunk = ChunkConfig::default();
        let total = chunk.window_starts(feats.frames()).len().max(1);
        let mut done = 0usize;
        let mut x = feats.as_slice().to_vec();
        self.predictor.file.header.standardization.apply(&mut x);
        let outputs = biseld::chunk::run_chunked(&x, feats.frames(), &chunk, |b, n| {
            progress("model", done as f64 / total as f64);
            let y = self.predictor.forward_windows(b, n);
            done += n;
            y
        })
        .map_err(|e: ChunkError| e.to_string())?;
        let dets = accdoa::detections(&outputs, 0, self.threshold);
        Ok((outputs, accdoa::events(&dets, MAX_GAP_FRAMES)))
    }
}

/// A VAM computed in the worker (SPEC §7), for the page's `canvas[data-testid="vam"]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VamInfo {
    pub class: usize,
    /// Output frames, end exclusive.
    pub start: usize,
    pub end: usize,
    pub pivot: usize,
    /// Feature frames T of the map `[T, 64]` (which travels as a `Float32Array`).
    pub frames: usize,
    pub ms: f64,
    /// Where the gradient was computed (always the CPU for now: burn flex + autodiff).
    pub backend: String,
}

impl Engine {
    /// The VAM of `class` over output frames `start..end` of a recording's raw BTFF
    /// (default pivot), and the map `[T, 64]`.
    pub fn vam(
        &self,
        feats: &Features,
        class: usize,
        start: usize,
        end: usize,
        clock: &dyn Fn() -> f64,
    ) -> Result<(VamInfo, Vec<f32>), String> {
        let req = biseld::model::VamRequest { class, span: Some((start, end)), pivot: None };
        let (vam, ms) = timed(clock, || self.predictor.vam(feats, &req));
        let vam = vam.map_err(|e| e.to_string())?;
        let info = VamInfo {
            class,
            start,
            end,
            pivot: vam.pivot,
            frames: vam.frames,
            ms,
            backend: "cpu (flex autodiff)".into(),
        };
        Ok((info, vam.map))
    }
}

/// A live session: resampler (device rate → 32 kHz), streaming BTFF, sliding window.
#[derive(Debug)]
pub struct LiveSession {
    resampler: Option<biseld::audio::Resampler>,
    stream: biseld::btff::BtffStream,
    window: biseld::live::LiveWindow,
}

/// What one block of live audio produced.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveStep {
    /// New output frames (each `first` + its 36 values).
    pub updates: Vec<biseld::live::LiveUpdate>,
    /// New feature frames, frame-major `[n][8][64]` (for the maps).
    #[serde(skip)]
    pub frames: Vec<f32>,
    pub n_frames: usize,
    /// Feature frames seen so far.
    pub frames_seen: u64,
    /// Milliseconds spent in the network for this block.
    pub model_ms: f64,
    /// The worker's wasm memory after this block, bytes (set by the worker; 0 natively).
    #[serde(default)]
    pub memory_bytes: f64,
}

impl Engine {
    /// Starts live analysis of a `rate`-Hz two-channel stream.
    pub fn live_start(&self, rate: u32, config: biseld::live::LiveConfig) -> Result<LiveSession, String> {
        let resampler = if rate == biseld::SAMPLE_RATE {
            None
        } else {
            Some(biseld::audio::Resampler::new(rate, biseld::SAMPLE_RATE).map_err(|e| e.to_string())?)
        };
        Ok(LiveSession {
            resampler,
            stream: biseld::btff::BtffStream::new(self.btff_config()),
            window: biseld::live::LiveWindow::new(config)?,
        })
    }

    /// Feeds one block of both ears' samples at the session's rate.
    pub fn live_push(
        &self,
        s: &mut LiveSession,
        left: &[f32],
        right: &[f32],
        clock: &dyn Fn() -> f64,
    ) -> Result<LiveStep, String> {
        let (l, r) = match &mut s.resampler {
            Some(rs) => rs.push(left, right).map_err(|e| e.to_string())?,
            None => (left.to_vec(), right.to_vec()),
        };
        let frames = s.stream.push(&l, &r).map_err(|e| e.to_string())?;
        let mut step = LiveStep { n_frames: frames.len(), ..Default::default() };
        for f in &frames {
            for c in f.0.iter() {
                step.frames.extend_from_slice(c);
            }
            let t0 = clock();
            if let Some(u) = s.window.push(f, |w, len| self.predictor.forward_raw_window(w, len))? {
                step.updates.push(u);
            }
            step.model_ms += clock() - t0;
        }
        step.frames_seen = s.window.frames_seen();
        Ok(step)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODEL: &[u8] = include_bytes!("../../models/biseld.biseld");

    /// Live analysis of a 48-kHz stream in 20-ms blocks gives output frames at their own
    /// times, one hop after another, and feature frames at 50 per second.
    #[test]
    fn live_session_reports_every_hop_in_order() {
        let e = Engine::from_bytes(MODEL).expect("model");
        let mut s = e.live_start(48_000, biseld::live::LiveConfig::default()).expect("start");
        let clock = || 0.0;
        let mut next = 0u32;
        let mut features = 0usize;
        for k in 0..100 {
            let block: Vec<f32> = (0..960).map(|i| ((k * 960 + i) as f32 * 0.05).sin() * 0.1).collect();
            let step = e.live_push(&mut s, &block, &block, &clock).expect("push");
            features += step.n_frames;
            assert_eq!(step.frames.len(), step.n_frames * 8 * 64);
            for u in step.updates {
                assert_eq!(u.first, next, "updates arrive in order, without gaps");
                assert_eq!(u.outputs.len(), 36);
                assert!(u.outputs.iter().all(|v| v.is_finite() && v.abs() <= 1.0));
                next += 1;
            }
        }
        // 2 s of audio: at most 100 feature frames (the streaming BTFF lags by two frames and
        // the streaming resampler by its chunk delay), one output frame per 5.
        assert!((80..=100).contains(&features), "{features} feature frames");
        assert_eq!(u64::from(next), (features / 5) as u64);
    }

    #[test]
    fn vam_of_a_detected_event() {
        let e = Engine::from_bytes(MODEL).expect("model");
        let clock = || 0.0;
        let bytes = include_bytes!("../../public/demo/demo_test_00000.wav");
        let (feats, a) = e.analyze(bytes.to_vec(), &clock, &mut |_, _| {}).unwrap();
        let ev = a.events.first().expect("the demo clip has detections");
        let (start, end) = (ev.start as usize, ev.end as usize);
        let (info, map) = e.vam(&feats, usize::from(ev.class), start, end, &clock).unwrap();
        assert_eq!((info.start, info.end, info.pivot, info.frames), (start, end, 8, feats.frames()));
        assert_eq!(map.len(), feats.frames() * 64);
        assert!(map.iter().all(|v| v.is_finite() && *v >= 0.0));
        let err = e.vam(&feats, 12, 0, 5, &clock).unwrap_err();
        assert!(err.contains("0–11"), "{err}");
    }

    #[test]
    fn a_bad_model_file_is_a_clear_error() {
        let e = Engine::from_bytes(b"BISELDM\0 not really").unwrap_err();
        assert!(e.contains("model file cannot be used"), "{e}");
    }
}

//! The analysis engine that runs inside the Web Worker (and natively in tests): bytes of a
//! file → decode + resample (core crate) → BTFF → BiSELDnet (burn flex) → ACCDOA → events.
//! A WAV read block by block and the microphone go through the core crate's one streaming
//! pipeline ([`biseld::pipeline::Pipeline`]: features only, then the network on the whole
//! features; or the live window). No browser API here, so the same code is tested natively
//! and in wasm.

use biseld::dsp::audio::{self, ChannelPick};
use biseld::features::btff::{BtffConfig, Features};
use biseld::model::Predictor;
use biseld::pipeline::accdoa::{self, Event};
use biseld::pipeline::chunk::{ChunkConfig, ChunkError};
use biseld::pipeline::{Mode, Pipeline};
use burn::tensor::Device;
use serde::{Deserialize, Serialize};

use crate::backend::Backend;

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

impl ModelInfo {
    /// The line the page shows above the results: how much training the model has had and
    /// how well it scored on validation, with a caution when the score says it is weak (a
    /// validation SELD error above [`WEAK_SELD_ERROR`]). Epochs and time are summed over the
    /// file's whole `--init` chain ([`biseld::model::training_summary`]).
    pub fn quality_note(&self) -> String {
        let s = biseld::model::training_summary(&self.training);
        let mut t = format!("Model: {}, {} epochs ({:.1} h) of training", self.name, s.epochs, s.seconds / 3600.0);
        match s.val_seld_error {
            Some(e) => {
                t += &format!(
                    "; validation SELD error {e:.3} (0 is perfect; the thesis's Trinity BiSELDnet scored 0.069 on its test set)."
                );
                if e > WEAK_SELD_ERROR {
                    t += " It is undertrained: expect missed events and rough directions, front/back and up/down above all (scores: models/README.md).";
                }
            }
            None => t += "; no validation score is recorded in the file.",
        }
        t += &self.conditions_note();
        t
    }

    /// How the model does where users are, when the file records it (`biseld conditions`,
    /// from `scripts/eval_conditions.sh`): in rooms, through other measured heads, on
    /// recorded sounds alone; empty when it does not.
    fn conditions_note(&self) -> String {
        let c = &self.training["conditions"];
        let (Some(room), Some(recorded)) = (c["room_seld_error"].as_f64(), c["recorded_seld_error"].as_f64()) else {
            return String::new();
        };
        let mut t = format!(
            " Measured outside the lab (models/README.md): in a reverberant room its SELD error is {room:.2}, on recorded sounds alone {recorded:.2}"
        );
        if let (Some(n), Some(lo), Some(hi)) =
            (c["heads"].as_u64(), c["heads_seld_error"][0].as_f64(), c["heads_seld_error"][1].as_f64())
        {
            t += &format!(", through {n} other people's and dummy heads {lo:.2}–{hi:.2}");
        }
        t += ".";
        t
    }
}

/// Above this validation SELD error the page cautions that the model is weak (the thesis's
/// weakest network, the CRNN v1, scored 0.110 on its test set; Table 6.4).
pub const WEAK_SELD_ERROR: f64 = 0.2;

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
    /// Where the network ran: [`Backend::WebGpu`] or [`Backend::Cpu`].
    #[serde(default)]
    pub backend: Backend,
    /// Set when WebGPU failed on this file and the CPU analysed it instead: why.
    #[serde(default)]
    pub fallback: Option<String>,
    /// CPU workers that computed the network's windows (the analysis worker and its helpers,
    /// [`Engine::analyze_shared`]); 1 on WebGPU.
    #[serde(default = "one")]
    pub workers: usize,
}

fn one() -> usize {
    1
}

/// A loaded model (burn flex, the CPU) plus the BTFF extractor it needs. File analysis can
/// hand the network to WebGPU ([`Engine::analyze_prepared`] with the WebGPU worker's
/// outputs); live analysis and VAM always run here (see docs/APP.md, "Backends").
#[derive(Debug, Clone)]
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

/// Network outputs and where they were computed.
struct Run {
    outputs: Vec<f32>,
    backend: Backend,
    fallback: Option<String>,
}

/// A decoded recording's features and what its analysis has measured so far: ready for
/// the network.
#[derive(Debug)]
pub struct Prepared {
    feats: Features,
    duration_s: f64,
    decode_ms: f64,
    btff_ms: f64,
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
    /// ([`audio::decode_32k_owned`]: a wasm32 worker has at most 4 GiB), with the ears
    /// picked by `pick`.
    pub fn decode_owned(bytes: Vec<u8>, pick: ChannelPick) -> Result<(Vec<f32>, Vec<f32>), String> {
        let a = audio::decode_32k_owned(bytes, pick).map_err(|e| e.to_string())?;
        Ok((a.left, a.right))
    }

    /// Decoding and the BTFF of a file held in memory: the part of an analysis that is the
    /// same on every backend.
    pub fn prepare(
        &self,
        bytes: Vec<u8>,
        pick: ChannelPick,
        clock: &dyn Fn() -> f64,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Prepared, String> {
        progress("decode", 0.0);
        let (decoded, decode_ms) = timed(clock, || Self::decode_owned(bytes, pick));
        let (left, right) = decoded?;
        progress("features", 0.0);
        let (feats, btff_ms) = timed(clock, || self.btff_config().init().compute(&left, &right));
        let feats = feats.map_err(|e| e.to_string())?;
        let duration_s = left.len() as f64 / f64::from(biseld::SAMPLE_RATE);
        Ok(Prepared { feats, duration_s, decode_ms, btff_ms })
    }

    /// Decoding and the BTFF of a WAV read block by block ([`audio::WavBlocks`]: the worker
    /// reads an uploaded file in slices, so it holds one second of samples at a time and the
    /// features, never the whole file). The pipeline keeps the features in their `[8, T, 64]`
    /// layout (T is known from the header), equal to [`Engine::prepare`]'s on the whole
    /// file's bytes (tested). `decode_ms` is the time spent reading and converting the
    /// blocks, `btff_ms` the time in the resampler and BTFF.
    pub fn prepare_blocks<R: std::io::Read>(
        &self,
        mut blocks: audio::WavBlocks<R>,
        clock: &dyn Fn() -> f64,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Prepared, String> {
        let (rate, total) = (blocks.sample_rate(), blocks.frames());
        let mut pipe = Pipeline::new(&self.predictor, rate, Mode::Features)
            .and_then(|p| p.keeping_features(total))
            .map_err(|e| e.to_string())?;
        let (mut decode_ms, mut btff_ms, mut read, mut reported) = (0.0, 0.0, 0u64, 0.0);
        progress("decode", 0.0);
        loop {
            let (block, ms) = timed(clock, || blocks.next_block(rate as usize));
            decode_ms += ms;
            let Some((l, r)) = block.map_err(|e| e.to_string())? else { break };
            read += l.len() as u64;
            btff_ms += pipe.push(&self.predictor, &l, &r, clock).map_err(|e| e.to_string())?.features_ms;
            let fraction = read as f64 / total.max(1) as f64;
            if fraction - reported >= 0.01 {
                progress("decode", fraction);
                reported = fraction;
            }
        }
        let done = pipe.finish(&self.predictor, clock).map_err(|e| e.to_string())?;
        let feats = done.features.ok_or("the pipeline kept no features (a bug: please report it)")?;
        Ok(Prepared { feats, duration_s: done.duration_s, decode_ms, btff_ms: btff_ms + done.last.features_ms })
    }

    /// The network, events and analysis of prepared features ([`Engine::prepare`],
    /// [`Engine::prepare_blocks`]). With `gpu` (the WebGPU worker's outputs of the features)
    /// the network runs there; if that fails or gives unusable outputs (the wrong length, a
    /// value that is not finite or outside tanh's [−1, 1]), the CPU analyses the same
    /// features and [`Analysis::fallback`] says why, so no file is lost. Without it, the CPU.
    pub async fn analyze_prepared<F, Fut>(
        &self,
        p: Prepared,
        gpu: Option<F>,
        clock: &dyn Fn() -> f64,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Features, Analysis), String>
    where
        F: FnOnce(&Features) -> Fut,
        Fut: std::future::Future<Output = Result<Vec<f32>, String>>,
    {
        let t0 = clock();
        let run = match gpu {
            None => Run { outputs: self.cpu_outputs(&p.feats, progress)?, backend: Backend::Cpu, fallback: None },
            Some(on_gpu) => {
                progress("model", 0.0);
                let want = output_len(p.feats.frames());
                let got = on_gpu(&p.feats).await.and_then(|o| usable_outputs(o, want));
                match got {
                    Ok(outputs) => Run { outputs, backend: Backend::WebGpu, fallback: None },
                    Err(e) => Run {
                        outputs: self.cpu_outputs(&p.feats, progress)?,
                        backend: Backend::Cpu,
                        fallback: Some(format!("WebGPU failed on this file ({e}); the CPU analysed it instead.")),
                    },
                }
            }
        };
        let done = self.finish(p, run, clock() - t0);
        progress("done", 1.0);
        Ok(done)
    }

    /// [`Engine::analyze_prepared`] on the CPU with the network's windows shared among
    /// helper workers (the page's other cores): the features are cut into whole-window runs
    /// ([`window_shares`]), `helpers[i]` is handed run `i + 1` (each call posts its request
    /// at once and returns the future of its answer), this engine computes run 0 meanwhile,
    /// and the outputs are joined in order. A helper that cannot be reached, fails, or
    /// answers with unusable outputs costs time, not the file: its run is computed here,
    /// and the reason is returned beside the analysis (the caller stops using that helper).
    pub async fn analyze_shared<F, Fut>(
        &self,
        p: Prepared,
        helpers: Vec<F>,
        clock: &dyn Fn() -> f64,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Features, Analysis, Vec<(usize, String)>), String>
    where
        F: FnOnce(Features) -> Result<Fut, String>,
        Fut: std::future::Future<Output = Result<Vec<f32>, String>>,
    {
        let t0 = clock();
        let frames = p.feats.frames();
        let shares = window_shares(frames, helpers.len() + 1);
        // Hand the later runs out first, so the helpers work while this worker does run 0.
        let mut sent = Vec::with_capacity(shares.len().saturating_sub(1));
        for (i, (r, helper)) in shares.iter().skip(1).zip(helpers).enumerate() {
            sent.push((i, r.clone(), helper(part(&p.feats, r)?)));
        }
        let own_share = shares[0].len() as f64 / frames.max(1) as f64;
        let mut outputs = self.run_here(&p.feats, &shares[0], &mut |stage, f| progress(stage, f * own_share))?;
        let (theirs, problems) = self.gather(&p.feats, sent, progress).await?;
        outputs.extend(theirs);
        let (feats, mut analysis) =
            self.finish(p, Run { outputs, backend: Backend::Cpu, fallback: None }, clock() - t0);
        analysis.workers = shares.len() - problems.len();
        progress("done", 1.0);
        Ok((feats, analysis, problems))
    }

    /// The outputs of frames `r` of `feats` computed here (the whole features as they are,
    /// without a copy).
    fn run_here(
        &self,
        feats: &Features,
        r: &std::ops::Range<usize>,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<Vec<f32>, String> {
        if *r == (0..feats.frames()) {
            self.cpu_outputs(feats, progress)
        } else {
            self.cpu_outputs(&part(feats, r)?, progress)
        }
    }

    /// The helpers' answers for the runs `sent` (helper, frames, its posted request), joined
    /// in order; a run whose helper failed or answered unusable outputs is computed here,
    /// and the helper named among the problems.
    async fn gather<Fut>(
        &self,
        feats: &Features,
        sent: Vec<(usize, std::ops::Range<usize>, Result<Fut, String>)>,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Vec<f32>, Vec<(usize, String)>), String>
    where
        Fut: std::future::Future<Output = Result<Vec<f32>, String>>,
    {
        let (mut outputs, mut problems) = (Vec::new(), Vec::new());
        let frames = feats.frames().max(1) as f64;
        for (i, r, started) in sent {
            let answer = match started {
                Ok(fut) => fut.await.and_then(|o| usable_outputs(o, output_len(r.len()))),
                Err(e) => Err(e),
            };
            match answer {
                Ok(o) => outputs.extend(o),
                Err(e) => {
                    problems.push((i, e));
                    outputs.extend(self.run_here(feats, &r, &mut |_, _| {})?);
                }
            }
            progress("model", r.end as f64 / frames);
        }
        Ok((outputs, problems))
    }

    fn finish(&self, p: Prepared, run: Run, model_ms: f64) -> (Features, Analysis) {
        let analysis = Analysis {
            duration_s: p.duration_s,
            frames: p.feats.frames(),
            events: self.events(&run.outputs),
            outputs: run.outputs,
            timings: Timings { decode_ms: p.decode_ms, btff_ms: p.btff_ms, model_ms },
            backend: run.backend,
            fallback: run.fallback,
            workers: 1,
        };
        (p.feats, analysis)
    }

    /// The events of ACCDOA outputs at the model's threshold.
    fn events(&self, outputs: &[f32]) -> Vec<Event> {
        accdoa::decode_events(outputs, 0, self.threshold)
    }

    /// The whole pipeline on a file, on the CPU; `pick` says which channels are the ears.
    /// `progress(stage, fraction)` is called as it goes (stages `decode`, `features`,
    /// `model`, `done`); `clock` gives milliseconds.
    pub fn analyze(
        &self,
        bytes: Vec<u8>,
        pick: ChannelPick,
        clock: &dyn Fn() -> f64,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Features, Analysis), String> {
        let p = self.prepare(bytes, pick, clock, progress)?;
        let (outputs, model_ms) = timed(clock, || self.cpu_outputs(&p.feats, progress));
        let done = self.finish(p, Run { outputs: outputs?, backend: Backend::Cpu, fallback: None }, model_ms);
        progress("done", 1.0);
        Ok(done)
    }

    /// ACCDOA outputs `[ceil(T/5), 36]` of a recording's raw BTFF on the CPU, reporting the
    /// fraction of windows done.
    fn cpu_outputs(&self, feats: &Features, progress: &mut dyn FnMut(&str, f64)) -> Result<Vec<f32>, String> {
        self.predictor
            .outputs_with_progress(feats, &ChunkConfig::default(), &mut |f| progress("model", f))
            .map_err(|e: ChunkError| e.to_string())
    }

    /// Network outputs `[ceil(T/5), 36]` and events of a recording's raw BTFF on the CPU,
    /// reporting the fraction of windows done.
    pub fn infer(
        &self,
        feats: &Features,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Vec<f32>, Vec<Event>), String> {
        let outputs = self.cpu_outputs(feats, progress)?;
        let events = self.events(&outputs);
        Ok((outputs, events))
    }
}

/// Which progress reports the analysis worker passes on to the page: every change of stage,
/// the end of a stage, and within a stage at most one every [`ProgressThrottle::INTERVAL_MS`].
/// Each report makes the page draw its status again on the main thread: a 60-s clip sent 65
/// reports and the main thread worked 131–535 ms during its analysis; thinned, 5–7 reports
/// and 103–164 ms (`bench/upload_profile.mjs`, docs/BENCHMARKS.md "Browser").
#[derive(Debug, Default)]
pub struct ProgressThrottle {
    last: Option<(String, f64)>,
}

impl ProgressThrottle {
    /// Ten reports a second at most within a stage.
    pub const INTERVAL_MS: f64 = 100.0;

    /// Whether the report `(stage, fraction)` made at `now_ms` goes to the page.
    pub fn pass(&mut self, stage: &str, fraction: f64, now_ms: f64) -> bool {
        let pass = match &self.last {
            Some((s, at)) => s != stage || fraction >= 1.0 || now_ms - at >= Self::INTERVAL_MS,
            None => true,
        };
        if pass {
            self.last = Some((stage.to_owned(), now_ms));
        }
        pass
    }
}

/// Feature frames `0..frames` cut into at most `parts` runs of whole windows of
/// [`ChunkConfig::default`] (250 frames; windows do not overlap), as even as whole windows
/// allow, the last run ending at the recording's end (its last window zero-padded, as the
/// whole recording's is). Each run's outputs are the whole recording's outputs of its frames
/// (each window's depend on its own frames only), so the runs can be analysed apart and
/// their outputs joined in order. At least one run, even for no frames.
pub fn window_shares(frames: usize, parts: usize) -> Vec<std::ops::Range<usize>> {
    let chunk = ChunkConfig::default();
    debug_assert_eq!(chunk.hop_frames, chunk.window, "runs of windows are independent only without overlap");
    let windows = frames.div_ceil(chunk.window).max(1);
    let parts = parts.clamp(1, windows);
    let (base, extra) = (windows / parts, windows % parts);
    let mut first = 0;
    (0..parts)
        .map(|i| {
            let n = base + usize::from(i < extra);
            let r = first * chunk.window..((first + n) * chunk.window).min(frames);
            first += n;
            r
        })
        .collect()
}

/// Frames `r` of `feats`.
fn part(feats: &Features, r: &std::ops::Range<usize>) -> Result<Features, String> {
    feats.frame_range(r.clone()).ok_or_else(|| format!("frames {r:?} of {} (a bug: please report it)", feats.frames()))
}

/// The number of ACCDOA output values of `frames` feature frames: `[ceil(T/5), 36]`.
fn output_len(frames: usize) -> usize {
    frames.div_ceil(biseld::model::config::TIME_POOL) * accdoa::N_OUTPUTS
}

/// WebGPU's outputs if they can stand for the network's: `want` values, each finite and in
/// tanh's [−1, 1].
fn usable_outputs(outputs: Vec<f32>, want: usize) -> Result<Vec<f32>, String> {
    if outputs.len() != want {
        return Err(format!("it returned {} output values, not {want}", outputs.len()));
    }
    if let Some(v) = outputs.iter().find(|v| !(v.is_finite() && v.abs() <= 1.0 + 1e-4)) {
        return Err(format!("it returned the output value {v}, which tanh cannot give"));
    }
    Ok(outputs)
}

/// A VAM computed in the worker (docs/CONVENTIONS.md §10), for the page's `canvas[data-testid="vam"]`.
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

/// A live session: the core pipeline in live mode (resampler from the device rate to
/// 32 kHz, streaming BTFF, sliding window).
#[derive(Debug)]
pub struct LiveSession(Pipeline);

/// What one block of live audio produced.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveStep {
    /// New output frames (each `first` + its 36 values).
    pub updates: Vec<biseld::pipeline::live::LiveUpdate>,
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
    pub fn live_start(&self, rate: u32, config: biseld::pipeline::live::LiveConfig) -> Result<LiveSession, String> {
        Pipeline::new(&self.predictor, rate, Mode::Live(config)).map(LiveSession).map_err(|e| e.to_string())
    }

    /// Feeds one block of both ears' samples at the session's rate.
    pub fn live_push(
        &self,
        s: &mut LiveSession,
        left: &[f32],
        right: &[f32],
        clock: &dyn Fn() -> f64,
    ) -> Result<LiveStep, String> {
        let step = s.0.push(&self.predictor, left, right, clock).map_err(|e| e.to_string())?;
        Ok(LiveStep {
            frames: step.frame_major(),
            n_frames: step.frames.len(),
            updates: step.updates,
            frames_seen: s.0.frames(),
            model_ms: step.network_ms,
            memory_bytes: 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_reports_are_thinned_within_a_stage_but_not_across_stages() {
        let mut t = ProgressThrottle::default();
        // Within a stage: the first report, then one per 100 ms; a stage's end always.
        let decode: Vec<bool> = (0..10).map(|i| t.pass("decode", f64::from(i) / 10.0, f64::from(i) * 30.0)).collect();
        assert_eq!(decode, [true, false, false, false, true, false, false, false, true, false]);
        assert!(t.pass("decode", 1.0, 275.0));
        // A new stage at once, even 1 ms later; "done" too.
        assert!(t.pass("model", 0.0, 276.0));
        assert!(!t.pass("model", 0.5, 300.0));
        assert!(t.pass("done", 1.0, 301.0));
    }

    const MODEL: &[u8] = include_bytes!("../../models/biseld.biseld");

    /// The page's model line says what the file records: epochs and hours over the --init
    /// chain, the tuned validation score, and the caution only for a weak score.
    #[test]
    fn the_model_quality_note_reports_the_file_and_cautions_only_when_weak() {
        let info = Engine::from_bytes(MODEL).expect("model").info();
        let s = biseld::model::training_summary(&info.training);
        let note = info.quality_note();
        assert!(note.contains(&format!("{} epochs", s.epochs)) && s.epochs > 0, "{note}");
        let e = s.val_seld_error.expect("the shipped model is tuned");
        assert!(note.contains(&format!("validation SELD error {e:.3}")), "{note}");
        assert_eq!(note.contains("undertrained"), e > WEAK_SELD_ERROR, "{note}");
        let mut good = info.clone();
        good.training["tuned_val_seld_error"] = serde_json::json!(0.08);
        assert!(!good.quality_note().contains("undertrained"), "{}", good.quality_note());
        let mut untuned = info.clone();
        untuned.training.as_object_mut().expect("notes").remove("tuned_val_seld_error");
        assert!(untuned.quality_note().contains("no validation score"), "{}", untuned.quality_note());
        // The scores outside the lab, as the file records them (`biseld conditions`).
        let c = &info.training["conditions"];
        let room = c["room_seld_error"].as_f64().expect("the shipped model records its room score");
        assert!(note.contains(&format!("in a reverberant room its SELD error is {room:.2}")), "{note}");
        let lo = c["heads_seld_error"][0].as_f64().expect("and its heads' scores");
        assert!(note.contains(&format!("{lo:.2}–")), "{note}");
        let mut bare = info;
        bare.training.as_object_mut().expect("notes").remove("conditions");
        assert!(!bare.quality_note().contains("outside the lab"), "{}", bare.quality_note());
    }

    /// An uploaded WAV read block by block (as the worker reads a File in slices) gives the
    /// features and duration of the whole-file path bit for bit, with and without
    /// resampling, and reports its progress in order up to the end.
    #[test]
    fn a_wav_read_block_by_block_gives_the_whole_file_features() {
        let e = Engine::from_bytes(MODEL).expect("model");
        let clock = || 0.0;
        let n = 48_000 * 5 / 2 + 77;
        let tone = |k: f32| (0..n).map(|i| 0.3 * (i as f32 * k).sin()).collect::<Vec<f32>>();
        let at_48k = audio::Stereo::new(tone(0.05), tone(0.031), 48_000).unwrap();
        let demo = include_bytes!("../../public/demo/demo_test_00000.wav").to_vec();
        for bytes in [audio::encode_wav_f32(&at_48k), demo] {
            let whole = e.prepare(bytes.clone(), ChannelPick::Stereo, &clock, &mut |_, _| {}).unwrap();
            let split = bytes.len().min(64 * 1024);
            let rest = std::io::Cursor::new(bytes[split..].to_vec());
            let blocks = audio::WavBlocks::new(bytes[..split].to_vec(), rest, ChannelPick::Stereo)
                .unwrap()
                .expect("a WAV of a common encoding");
            let mut seen = Vec::new();
            let p = e.prepare_blocks(blocks, &clock, &mut |_, f| seen.push(f)).unwrap();
            assert!(p.feats == whole.feats, "the streamed features differ from the whole file's");
            assert_eq!(p.duration_s, whole.duration_s);
            assert!(
                seen.windows(2).all(|w| w[0] <= w[1]) && seen.last().is_some_and(|f| (f - 1.0).abs() < 1e-9),
                "{seen:?}"
            );
        }
    }

    /// Live analysis of a 48-kHz stream in 20-ms blocks gives output frames at their own
    /// times, one hop after another, and feature frames at 50 per second.
    #[test]
    fn live_session_reports_every_hop_in_order() {
        let e = Engine::from_bytes(MODEL).expect("model");
        let mut s = e.live_start(48_000, biseld::pipeline::live::LiveConfig::default()).expect("start");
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
        let (feats, a) = e.analyze(bytes.to_vec(), ChannelPick::Stereo, &clock, &mut |_, _| {}).unwrap();
        let ev = a.events.first().expect("the demo clip has detections");
        let (start, end) = (ev.start as usize, ev.end as usize);
        let (info, map) = e.vam(&feats, usize::from(ev.class), start, end, &clock).unwrap();
        assert_eq!((info.start, info.end, info.pivot, info.frames), (start, end, 8, feats.frames()));
        assert_eq!(map.len(), feats.frames() * 64);
        assert!(map.iter().all(|v| v.is_finite() && *v >= 0.0));
        let err = e.vam(&feats, 12, 0, 5, &clock).unwrap_err();
        assert!(err.contains("0–11"), "{err}");
    }

    /// Whole-window runs: contiguous from frame 0 to the end, each starting on a window, as
    /// many as asked for while there are windows for them, none more than a window longer
    /// than another (the last one may end in a partial window).
    #[test]
    fn window_shares_cut_whole_windows_evenly() {
        for frames in [0usize, 1, 249, 250, 251, 1000, 3000, 3001, 180_250] {
            let windows = frames.div_ceil(250).max(1);
            for parts in 1..=5 {
                let s = window_shares(frames, parts);
                assert_eq!(s.len(), parts.min(windows), "{frames} frames, {parts} parts");
                assert_eq!((s[0].start, s[s.len() - 1].end), (0, frames));
                assert!(s.windows(2).all(|w| w[0].end == w[1].start && w[1].start % 250 == 0), "{s:?}");
                let sizes: Vec<usize> = s.iter().map(|r| r.len().div_ceil(250)).collect();
                let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
                assert!(hi - lo <= 1, "{frames} frames in {parts}: {sizes:?}");
            }
        }
    }

    /// File analysis with the windows shared among helpers gives the outputs and events of
    /// the analysis on one worker, for any number of helpers (more than there are windows
    /// too); a helper that cannot be reached or answers with the wrong length costs its run
    /// being computed here, and is named.
    #[test]
    fn windows_shared_among_helpers_give_the_single_worker_analysis() {
        let e = Engine::from_bytes(MODEL).expect("model");
        let clock = || 0.0;
        let demo = include_bytes!("../../public/demo/demo_test_00000.wav");
        let (left, right) = Engine::decode(demo).unwrap();
        // Two copies of the clip back to back, so there are windows to share.
        let twice = |x: &[f32]| [x, x].concat();
        let bytes =
            audio::encode_wav_f32(&audio::Stereo::new(twice(&left), twice(&right), biseld::SAMPLE_RATE).unwrap());
        let prepare = || e.prepare(bytes.clone(), ChannelPick::Stereo, &clock, &mut |_, _| {}).unwrap();
        let (_, alone) = e.analyze(bytes.clone(), ChannelPick::Stereo, &clock, &mut |_, _| {}).unwrap();
        let windows = alone.frames.div_ceil(250);
        assert!(windows >= 4, "{windows} windows");
        let helper = |f: Features| -> Result<std::future::Ready<Result<Vec<f32>, String>>, String> {
            Ok(std::future::ready(e.infer(&f, &mut |_, _| {}).map(|(o, _)| o)))
        };
        let close = |a: &Analysis, b: &Analysis| {
            a.outputs.len() == b.outputs.len()
                && a.outputs.iter().zip(&b.outputs).all(|(x, y)| (x - y).abs() < 1e-5)
                && a.events == b.events
        };
        for n in [1, 2, 3, windows + 2] {
            let (_, shared, problems) =
                run_now(e.analyze_shared(prepare(), vec![helper; n], &clock, &mut |_, _| {})).unwrap();
            assert!(problems.is_empty(), "{problems:?}");
            assert!(close(&shared, &alone), "{n} helpers: the shared analysis differs");
        }
        type Answer = std::future::Ready<Result<Vec<f32>, String>>;
        type Helper<'a> = Box<dyn FnOnce(Features) -> Result<Answer, String> + 'a>;
        let gone = |_: Features| -> Result<Answer, String> { Err("a CPU helper worker stopped: gone".into()) };
        let short = |_: Features| -> Result<Answer, String> { Ok(std::future::ready(Ok(vec![0.0; 36]))) };
        let helpers: Vec<Helper<'_>> = vec![Box::new(helper), Box::new(gone), Box::new(short)];
        let (_, shared, problems) = run_now(e.analyze_shared(prepare(), helpers, &clock, &mut |_, _| {})).unwrap();
        assert!(close(&shared, &alone), "a failed helper changed the analysis");
        assert_eq!(problems.iter().map(|(i, _)| *i).collect::<Vec<_>>(), vec![1, 2], "{problems:?}");
        assert!(problems[0].1.contains("gone") && problems[1].1.contains("output values"), "{problems:?}");
    }

    /// A future that needs no waiting (the fake WebGPU answers below), run to its end.
    fn run_now<T>(fut: impl std::future::Future<Output = T>) -> T {
        let mut fut = std::pin::pin!(fut);
        let mut cx = std::task::Context::from_waker(std::task::Waker::noop());
        match fut.as_mut().poll(&mut cx) {
            std::task::Poll::Ready(v) => v,
            std::task::Poll::Pending => panic!("the analysis waited although nothing was pending"),
        }
    }

    /// File analysis with the network handed to WebGPU: good outputs are used as they are
    /// (and the analysis says `webgpu`); a failure, outputs of the wrong length, NaN or a
    /// value tanh cannot give make the CPU analyse the same features, with the reason.
    #[test]
    fn webgpu_outputs_are_used_or_the_cpu_takes_over() {
        let e = Engine::from_bytes(MODEL).expect("model");
        let clock = || 0.0;
        let bytes = include_bytes!("../../public/demo/demo_test_00000.wav").to_vec();
        let (_, cpu) = e.analyze(bytes.clone(), ChannelPick::Stereo, &clock, &mut |_, _| {}).unwrap();
        assert_eq!(cpu.backend, "cpu");
        let analyse = |answer: Result<Vec<f32>, String>| {
            let p = e.prepare(bytes.clone(), ChannelPick::Stereo, &clock, &mut |_, _| {}).unwrap();
            let gpu = move |_: &Features| std::future::ready(answer);
            run_now(e.analyze_prepared(p, Some(gpu), &clock, &mut |_, _| {})).unwrap().1
        };
        let mut shifted = cpu.outputs.clone();
        shifted[0] = (shifted[0] + 0.25).clamp(-1.0, 1.0);
        let on_gpu = analyse(Ok(shifted.clone()));
        assert_eq!((on_gpu.backend.as_str(), &on_gpu.fallback, &on_gpu.outputs), ("webgpu", &None, &shifted));
        let mut nan = cpu.outputs.clone();
        nan[7] = f32::NAN;
        let mut too_big = cpu.outputs.clone();
        too_big[3] = 1.5;
        for (answer, why) in [
            (Err("the device was lost".to_string()), "the device was lost"),
            (Ok(cpu.outputs[36..].to_vec()), "output values"),
            (Ok(nan), "NaN"),
            (Ok(too_big), "1.5"),
        ] {
            let a = analyse(answer);
            assert_eq!(a.backend, "cpu");
            assert!(a.fallback.as_deref().is_some_and(|f| f.contains(why) && f.contains("CPU")), "{:?}", a.fallback);
            assert_eq!((a.outputs, a.events), (cpu.outputs.clone(), cpu.events.clone()));
        }
        let p = e.prepare(bytes, ChannelPick::Stereo, &clock, &mut |_, _| {}).unwrap();
        #[allow(clippy::type_complexity)]
        let none: Option<fn(&Features) -> std::future::Ready<Result<Vec<f32>, String>>> = None;
        let a = run_now(e.analyze_prepared(p, none, &clock, &mut |_, _| {})).unwrap().1;
        assert_eq!((a.backend.as_str(), a.outputs), ("cpu", cpu.outputs));
    }

    #[test]
    fn a_bad_model_file_is_a_clear_error() {
        let e = Engine::from_bytes(b"BISELDM\0 not really").unwrap_err();
        assert!(e.contains("model file cannot be used"), "{e}");
    }
}

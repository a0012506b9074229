//! What the trainer trains on, a leaf of the training modules: [`Sequence`]s cut from a
//! recording, the [`BatchSource`] of a run that draws its data as it goes (fresh data, in
//! [`super::fresh`]), [`Prefetch`] to draw it in a thread of its own, and [`Batches`], a run's
//! training data of either kind. The trainer ([`super::train`]) and the fresh-data source
//! both build on this module, and it on neither.

#[cfg(not(target_arch = "wasm32"))]
use std::sync::Arc;

use thiserror::Error;

use super::config::TIME_POOL;
use crate::data::labels::LabelRow;
use crate::data::synth::SynthError;
use crate::features::btff::{N_BANDS, N_CHANNELS};
use crate::pipeline::accdoa::{self, N_OUTPUTS};

/// Why a batch could not be drawn.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DataError {
    #[error(transparent)]
    Synth(#[from] SynthError),
    #[error("invalid fresh-data setting: {0}")]
    Config(String),
    #[error("the BTFF of fresh file {file} failed: {detail}")]
    Features { file: u64, detail: String },
    /// The prefetch thread ended after an error it handed over (that error came first).
    #[error("the data thread stopped: see the error before this one")]
    Stopped,
}

/// Where a trainer's batches come from when they are not a fixed set: the batch of
/// optimizer step `step` (0-based over the whole run). A source must give the same batch for
/// the same step every time, so a resumed run sees the data it would have seen.
pub trait BatchSource {
    fn batch(&mut self, step: u64) -> Result<Vec<Sequence>, DataError>;

    /// Seconds the trainer has waited for this source's batches so far (0 for one that
    /// computes them when asked: that time is training time).
    fn waited_s(&self) -> f64 {
        0.0
    }
}

/// One training example: standardized BTFF `[8, window, 64]` and ACCDOA targets
/// `[window / 5, 36]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    pub features: Vec<f32>,
    pub targets: Vec<f32>,
}

/// Cuts a recording (standardized `[8, frames, 64]` and its label rows) into consecutive
/// sequences of `window` frames; a shorter tail is zero-padded (its labels end with it).
pub fn sequences(features: &[f32], frames: usize, labels: &[LabelRow], window: usize) -> Vec<Sequence> {
    let per = window / TIME_POOL;
    let n_out = frames.div_ceil(TIME_POOL);
    let targets = accdoa::encode(labels, n_out.div_ceil(per) * per);
    let mut out = Vec::new();
    let mut start = 0;
    while start < frames {
        let mut f = vec![0.0f32; N_CHANNELS * window * N_BANDS];
        crate::pipeline::chunk::window_into(features, frames, start, window, &mut f);
        let o = start / TIME_POOL;
        out.push(Sequence { features: f, targets: targets[o * N_OUTPUTS..(o + per) * N_OUTPUTS].to_vec() });
        start += window;
    }
    out
}

/// A validation (or test) recording: standardized features and the reference rows.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRecording {
    pub features: Vec<f32>,
    pub frames: usize,
    pub labels: Vec<LabelRow>,
}

/// A run's training data: a fixed set of sequences (shuffled anew each epoch), or a source
/// of new batches with a set number of optimizer steps per epoch.
pub enum Batches {
    Fixed(Vec<Sequence>),
    Source { source: Box<dyn BatchSource>, steps: usize },
}

impl std::fmt::Debug for Batches {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Batches::Fixed(d) => f.debug_tuple("Fixed").field(&d.len()).finish(),
            Batches::Source { steps, .. } => f.debug_struct("Source").field("steps", steps).finish_non_exhaustive(),
        }
    }
}

impl Batches {
    /// Seconds the trainer has waited for data so far (0 for a fixed set).
    pub fn waited_s(&self) -> f64 {
        match self {
            Batches::Fixed(_) => 0.0,
            Batches::Source { source, .. } => source.waited_s(),
        }
    }

    /// Optimizer steps per epoch at `batch` sequences per step.
    pub fn per_epoch(&self, batch: usize) -> usize {
        match self {
            Batches::Fixed(d) => d.len().div_ceil(batch.max(1)),
            Batches::Source { steps, .. } => *steps,
        }
    }
}

/// A step number and its batch, as the prefetch thread hands them over.
#[cfg(not(target_arch = "wasm32"))]
type StepBatch = (u64, Result<Vec<Sequence>, DataError>);

/// Runs a [`BatchSource`] in a thread of its own, `depth` batches ahead of the trainer.
/// Asking for another step than the next one restarts it there. Native only.
#[cfg(not(target_arch = "wasm32"))]
pub struct Prefetch {
    make: Box<dyn Fn() -> Box<dyn BatchSource + Send> + Send>,
    depth: usize,
    next: u64,
    rx: Option<std::sync::mpsc::Receiver<StepBatch>>,
    stop: Arc<std::sync::atomic::AtomicBool>,
    /// Seconds the trainer waited for data.
    pub waited_s: f64,
}

#[cfg(not(target_arch = "wasm32"))]
impl std::fmt::Debug for Prefetch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Prefetch").field("next", &self.next).field("waited_s", &self.waited_s).finish_non_exhaustive()
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl Prefetch {
    /// `make` builds the source the thread runs (called again on each restart).
    pub fn new(make: impl Fn() -> Box<dyn BatchSource + Send> + Send + 'static, depth: usize) -> Self {
        Self {
            make: Box::new(make),
            depth: depth.max(1),
            next: 0,
            rx: None,
            stop: Arc::new(std::sync::atomic::AtomicBool::new(false)),
            waited_s: 0.0,
        }
    }

    fn start(&mut self, step: u64) {
        self.halt();
        let (tx, rx) = std::sync::mpsc::sync_channel(self.depth);
        let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
        self.stop = stop.clone();
        let mut source = (self.make)();
        std::thread::spawn(move || {
            let mut s = step;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let b = source.batch(s);
                let failed = b.is_err();
                if tx.send((s, b)).is_err() || failed {
                    return;
                }
                s += 1;
            }
        });
        self.rx = Some(rx);
        self.next = step;
    }

    fn halt(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        // Dropping the receiver ends a producer blocked in `send`.
        self.rx = None;
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl Drop for Prefetch {
    fn drop(&mut self) {
        self.halt();
    }
}

#[cfg(not(target_arch = "wasm32"))]
impl BatchSource for Prefetch {
    fn waited_s(&self) -> f64 {
        self.waited_s
    }

    fn batch(&mut self, step: u64) -> Result<Vec<Sequence>, DataError> {
        if self.rx.is_none() || step != self.next {
            self.start(step);
        }
        let t = std::time::Instant::now();
        let got = self.rx.as_ref().and_then(|rx| rx.recv().ok());
        self.waited_s += t.elapsed().as_secs_f64();
        match got {
            Some((s, b)) if s == step => {
                self.next = step + 1;
                if b.is_err() {
                    self.rx = None;
                }
                b
            }
            _ => {
                self.rx = None;
                Err(DataError::Stopped)
            }
        }
    }
}

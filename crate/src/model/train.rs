//! The training loop (docs/CONVENTIONS.md §7, thesis §5.3.1): 5-s sequences (250 feature frames → 50
//! output frames), ACCDOA targets, MSE loss, Adam, validation SELD error: the steps and the
//! epochs. Pure: [`super::fit`] runs a whole run's epoch loop, and the CLI (`biseld train`)
//! reads the data and writes the files.
//!
//! Determinism: the device is seeded before the network is initialized, and the batch order
//! of epoch `e` is a permutation drawn from `seed` and `e` alone, so a run resumed from a
//! checkpoint (model, optimizer state, [`TrainState`]) continues with the same order.

use std::ops::ControlFlow;

use burn::module::Module;
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device, Tensor, TensorData};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::batch::{BatchSource, Batches, DataError, EvalRecording, Sequence};
use super::config::TIME_POOL;
use super::mirror::Mirror;
use super::predict::{run_net, run_plan};
use super::recipe::Recipe;
use super::{BiseldNet, ModelConfig};
use crate::features::btff::{N_BANDS, N_CHANNELS};
use crate::metrics::{MetricsConfig, Scores, SeldAccumulator};
use crate::pipeline::accdoa::{self, N_OUTPUTS};
use crate::pipeline::chunk::{run_chunked, ChunkConfig};
use crate::rng::{mix64, SplitMix64, GAMMA};

/// Everything that defines a training run (saved beside the checkpoints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub model: ModelConfig,
    /// Adam learning rate.
    pub lr: f64,
    /// Sequences per batch.
    pub batch: usize,
    pub max_epochs: usize,
    /// Stop after this many epochs without a better validation SELD error.
    pub patience: usize,
    pub seed: u64,
    /// Feature frames per training sequence (250 = 5 s).
    pub window: usize,
    /// Activity threshold used for validation decoding.
    pub threshold: f32,
    /// Warm start: the model file whose weights and standardization the run started from
    /// (`biseld train --init`); its network configuration is this run's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init: Option<String>,
    /// Left–right mirror augmentation (`biseld train --mirror`): each sequence of an epoch is
    /// seen mirrored with probability ½. `None` in runs made before it existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mirror: Option<Mirror>,
    /// Fresh data every step (`biseld train --fresh`, [`super::fresh`]): how they are drawn.
    /// `None`: a fixed training set, the same sequences every epoch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fresh: Option<super::fresh::FreshConfig>,
    /// With fresh data: optimizer steps per epoch (one validation per epoch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epoch_steps: Option<usize>,
    /// Optimizer, learning-rate schedule and loss weighting ([`Recipe`]; runs made before
    /// it existed read back its defaults, what they trained with).
    #[serde(default)]
    pub recipe: Recipe,
    /// The validation splits of the data folder, [`VALID`] first: every epoch is scored on
    /// each, and the best epoch is the one with the lowest mean of their SELD errors (`biseld
    /// train --valid-splits`). Runs made before it validated on [`VALID`] alone.
    #[serde(default = "valid_only", skip_serializing_if = "is_valid_only")]
    pub valid_splits: Vec<String>,
}

/// The validation split every run is scored on (the first of [`TrainConfig::valid_splits`]).
pub const VALID: &str = "valid";

fn valid_only() -> Vec<String> {
    vec![VALID.to_string()]
}

fn is_valid_only(v: &[String]) -> bool {
    v == [VALID]
}

impl TrainConfig {
    pub fn new(model: ModelConfig) -> Self {
        Self {
            model,
            lr: 1e-3,
            batch: 16,
            max_epochs: 1000,
            patience: 50,
            seed: 1,
            window: 250,
            threshold: accdoa::DEFAULT_THRESHOLD,
            init: None,
            mirror: None,
            fresh: None,
            epoch_steps: None,
            recipe: Recipe::default(),
            valid_splits: valid_only(),
        }
    }
}

/// Training failures (bad configuration, unusable checkpoint).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TrainError {
    #[error("invalid training configuration: {0}")]
    Config(String),
    #[error(
        "the checkpoint cannot be resumed ({0}): start a new run, or resume with the configuration it was written with"
    )]
    Checkpoint(String),
    #[error("there is no training data: the train split holds no 5-s sequence")]
    NoData,
    #[error("drawing training data failed: {0}")]
    Data(#[from] DataError),
    /// The network could not be run on a validation recording (its score would be a lie).
    #[error("evaluating validation recording {recording} failed: {source}")]
    Evaluation {
        recording: usize,
        #[source]
        source: crate::pipeline::chunk::ChunkError,
    },
}

/// serde for an f64 that may be infinite (JSON has no infinity): ±inf and NaN as `null`,
/// `null` read back as +inf (the "no value yet" of a best score).
mod infinite_as_null {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else {
            s.serialize_none()
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}

/// Progress that a resumed run continues from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Epochs completed.
    pub epoch: usize,
    /// Batches of the current epoch already done (mid-epoch checkpoint).
    pub batch_in_epoch: usize,
    /// Sum of the batch losses of the current epoch so far.
    pub loss_sum: f64,
    /// Best validation SELD error and its epoch (1-based; 0 = none yet). Infinite before the
    /// first validation: JSON has no infinity, so it is stored as `null` and read back.
    #[serde(with = "infinite_as_null")]
    pub best_seld: f64,
    pub best_epoch: usize,
    pub epochs_since_best: usize,
    /// Seconds of training so far, over every process that ran it: compute time, with the
    /// pauses left out ([`super::fit`] counts them).
    pub elapsed_s: f64,
    /// Optimizer steps so far.
    pub steps: u64,
}

impl Default for TrainState {
    fn default() -> Self {
        Self {
            epoch: 0,
            batch_in_epoch: 0,
            loss_sum: 0.0,
            best_seld: f64::INFINITY,
            best_epoch: 0,
            epochs_since_best: 0,
            elapsed_s: 0.0,
            steps: 0,
        }
    }
}

/// A resumable snapshot: weights, optimizer state (burnpack bytes) and progress.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    pub model: Vec<u8>,
    pub optimizer: Vec<u8>,
    pub state: TrainState,
}

/// Owns the network on an autodiff device and the Adam state.
pub struct Trainer {
    pub config: TrainConfig,
    model: Option<BiseldNet>,
    optim: ModuleOptimizer,
    device: Device,
    pub state: TrainState,
    /// The MSE of the last optimizer step's batch (NaN before the first), computed before
    /// the update: with fresh data every step, a held-out loss on the training distribution.
    pub last_loss: f32,
}

impl std::fmt::Debug for Trainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer").field("config", &self.config).field("state", &self.state).finish_non_exhaustive()
    }
}

impl Trainer {
    /// A fresh run on `device` (made autodiff here), seeded.
    pub fn new(config: TrainConfig, device: Device) -> Result<Self, TrainError> {
        config.model.validate().map_err(TrainError::Config)?;
        if config.batch == 0
            || config.window == 0
            || !config.window.is_multiple_of(TIME_POOL)
            || !(config.lr > 0.0 && config.lr.is_finite())
        {
            return Err(TrainError::Config(format!(
                "batch {} must be ≥ 1, window {} a positive multiple of {TIME_POOL}, learning rate {} positive",
                config.batch, config.window, config.lr
            )));
        }
        config.recipe.validate().map_err(TrainError::Config)?;
        let device = device.autodiff();
        device.seed(config.seed);
        let model = config.model.init(&device);
        let optim = config.recipe.optimizer();
        Ok(Self { optim, model: Some(model), device, state: TrainState::default(), config, last_loss: f32::NAN })
    }

    /// Continues a run from a checkpoint written by [`Trainer::checkpoint`].
    ///
    /// burn-optim loads the Adam state on `Device::default()` and moves it to the network's
    /// device at the next step; in a build with the GPU features that default is the GPU, so
    /// such a build should set `BURN_DEVICE=flex` (the CLI does) to keep a CPU run off it.
    pub fn resume(config: TrainConfig, device: Device, ck: &Checkpoint) -> Result<Self, TrainError> {
        let mut t = Self::new(config, device)?;
        let bad = |e: burn::store::RecordError| TrainError::Checkpoint(e.to_string());
        let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(ck.model.clone())).map_err(bad)?;
        let model = t.model.take().ok_or_else(|| TrainError::Checkpoint("no model".into()))?;
        t.model = Some(model.try_load_record(record).map_err(bad)?);
        t.optim = t.config.recipe.optimizer().from_bytes(Bytes::from_bytes_vec(ck.optimizer.clone())).map_err(bad)?;
        t.state = ck.state.clone();
        Ok(t)
    }

    /// Replaces the network's weights with a saved record (a model file's weights, as
    /// [`super::ModelFile`] stores them): a warm start. The Adam state stays fresh.
    pub fn load_weights(&mut self, weights: &[u8]) -> Result<(), TrainError> {
        let bad = |e: burn::store::RecordError| TrainError::Checkpoint(e.to_string());
        let record =
            ModuleRecord::from_bytes(Bytes::from_bytes_vec(weights.to_vec())).map_err(bad)?.cast_to_module_dtype();
        // Into a fresh network, so a record that does not fit leaves the current one untouched.
        self.model = Some(self.config.model.init(&self.device).try_load_record(record).map_err(bad)?);
        Ok(())
    }

    fn net(&self) -> &BiseldNet {
        // Always Some outside `step` (taken and put back there).
        self.model.as_ref().expect("model present")
    }

    /// The inference copy of the current weights (no autodiff, batch norm frozen).
    pub fn inference_model(&self) -> BiseldNet {
        self.net().valid()
    }

    /// The batch order of epoch `epoch` (0-based) over `n` sequences.
    pub fn epoch_order(&self, epoch: usize, n: usize) -> Vec<usize> {
        let mut rng = SplitMix64(self.config.seed ^ (epoch as u64 + 1).wrapping_mul(GAMMA));
        let mut order: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
        order
    }

    /// Whether sequence `index` is seen mirrored in epoch `epoch` (0-based): a coin drawn
    /// from `seed`, the epoch and the index alone, so a resumed run flips the same coins.
    /// Always false without [`TrainConfig::mirror`].
    pub fn mirrored(&self, epoch: usize, index: usize) -> bool {
        self.config.mirror.is_some()
            && mix64(self.config.seed ^ 0x4D49_5252 ^ ((epoch as u64) << 32 | index as u64)) >> 63 == 1
    }

    /// One optimizer step on `batch`; returns the batch's MSE.
    pub fn step(&mut self, batch: &[&Sequence]) -> f32 {
        self.step_mirrored(batch, &vec![false; batch.len()])
    }

    /// One optimizer step on `batch`, sequence i mirrored where `mirrored[i]` (and the run has
    /// a [`Mirror`]); returns the batch's MSE.
    pub fn step_mirrored(&mut self, batch: &[&Sequence], mirrored: &[bool]) -> f32 {
        if batch.is_empty() {
            return 0.0;
        }
        let model = self.model.take().expect("model present");
        let (value, grads) = self.loss_and_gradients(&model, batch, mirrored);
        let lr = self.config.lr * self.config.recipe.schedule.factor(self.state.steps);
        self.model = Some(self.optim.step(lr, model, grads));
        self.state.steps += 1;
        self.last_loss = value;
        value
    }

    /// The forward and backward pass of a step on `batch` (non-empty), without the update: the
    /// plain MSE (the value every step reports, so runs with other loss weights compare) and
    /// the gradients of the loss the recipe trains on. The same code on every device.
    fn loss_and_gradients(&self, model: &BiseldNet, batch: &[&Sequence], mirrored: &[bool]) -> (f32, GradientsParams) {
        let n = batch.len();
        let w = self.config.window;
        let mut x = Vec::with_capacity(n * N_CHANNELS * w * N_BANDS);
        let mut y = Vec::with_capacity(n * (w / TIME_POOL) * N_OUTPUTS);
        let (mut mx, mut my) = (Vec::new(), Vec::new());
        for (s, &m) in batch.iter().zip(mirrored) {
            match &self.config.mirror {
                Some(mirror) if m => {
                    mirror.features_into(&s.features, &mut mx);
                    Mirror::accdoa_into(&s.targets, &mut my);
                    x.extend_from_slice(&mx);
                    y.extend_from_slice(&my);
                }
                _ => {
                    x.extend_from_slice(&s.features);
                    y.extend_from_slice(&s.targets);
                }
            }
        }
        let shape = [n, w / TIME_POOL, N_OUTPUTS];
        let weights = self.config.recipe.loss_weights(&y);
        let x = Tensor::<4>::from_data(TensorData::new(x, [n, N_CHANNELS, w, N_BANDS]), &self.device);
        let y = Tensor::<3>::from_data(TensorData::new(y, shape), &self.device);
        let sq = (model.forward(x) - y).square();
        let (value, loss) = match weights {
            None => {
                let loss = sq.mean();
                (loss.clone().into_scalar::<f32>(), loss)
            }
            Some(wt) => {
                let plain = sq.clone().detach().mean().into_scalar::<f32>();
                let wt = Tensor::<3>::from_data(TensorData::new(wt, shape), &self.device);
                (plain, (sq * wt).mean())
            }
        };
        (value, GradientsParams::from_grads(loss.backward(), model))
    }

    /// The loss on `batch` and the gradient of every trainable parameter, flattened, with the
    /// parameter's path in the network ("stem.conv.weight"), in the network's order; no
    /// optimizer step (batch norm's running statistics move, as in any training forward pass).
    /// What the backend tests compare across devices.
    pub fn gradients(&self, batch: &[&Sequence]) -> (f32, Vec<(String, Vec<f32>)>) {
        if batch.is_empty() {
            return (0.0, Vec::new());
        }
        let (value, grads) = self.loss_and_gradients(self.net(), batch, &vec![false; batch.len()]);
        let mut visit = NamedGradients { grads, path: Vec::new(), out: Vec::new() };
        self.net().visit(&mut visit);
        (value, visit.out)
    }

    /// Runs the rest of the current epoch of `steps` optimizer steps (from
    /// `state.batch_in_epoch` on), each on the batch `source` gives for its run-wide step
    /// number `epoch · steps + batch`; `after_batch` as in [`Trainer::run_epoch`].
    pub fn run_steps(
        &mut self,
        source: &mut dyn BatchSource,
        steps: usize,
        mut after_batch: impl FnMut(&Trainer, usize, usize) -> ControlFlow<()>,
    ) -> Result<Option<f64>, TrainError> {
        if steps == 0 {
            return Err(TrainError::Config("an epoch needs at least one optimizer step".into()));
        }
        for b in self.state.batch_in_epoch..steps {
            let batch = source.batch((self.state.epoch * steps + b) as u64)?;
            if batch.is_empty() {
                return Err(TrainError::NoData);
            }
            let refs: Vec<&Sequence> = batch.iter().collect();
            let loss = self.step(&refs);
            self.after_step(loss, b);
            if after_batch(self, b + 1, steps).is_break() && b + 1 < steps {
                return Ok(None);
            }
        }
        Ok(Some(self.end_epoch(steps)))
    }

    /// The rest of the current epoch on a run's data ([`Trainer::run_epoch`] or
    /// [`Trainer::run_steps`]).
    pub fn run(
        &mut self,
        batches: &mut Batches,
        after_batch: impl FnMut(&Trainer, usize, usize) -> ControlFlow<()>,
    ) -> Result<Option<f64>, TrainError> {
        match batches {
            Batches::Fixed(data) => self.run_epoch(data, after_batch),
            Batches::Source { source, steps } => self.run_steps(source.as_mut(), *steps, after_batch),
        }
    }

    fn after_step(&mut self, loss: f32, b: usize) {
        self.state.loss_sum += f64::from(loss);
        self.state.batch_in_epoch = b + 1;
    }

    fn end_epoch(&mut self, total: usize) -> f64 {
        let mean = self.state.loss_sum / total as f64;
        self.state.epoch += 1;
        self.state.batch_in_epoch = 0;
        self.state.loss_sum = 0.0;
        mean
    }

    /// Runs the rest of the current epoch over `data` (from `state.batch_in_epoch` on),
    /// calling `after_batch(self, done, total)` after each batch. Returns the epoch's mean
    /// batch loss and advances `state.epoch`, or `None` when `after_batch` broke off before
    /// the epoch's last batch (the state stands after batch `done`: a checkpoint resumes it).
    pub fn run_epoch(
        &mut self,
        data: &[Sequence],
        mut after_batch: impl FnMut(&Trainer, usize, usize) -> ControlFlow<()>,
    ) -> Result<Option<f64>, TrainError> {
        if data.is_empty() {
            return Err(TrainError::NoData);
        }
        let order = self.epoch_order(self.state.epoch, data.len());
        let batches: Vec<&[usize]> = order.chunks(self.config.batch).collect();
        let total = batches.len();
        for b in self.state.batch_in_epoch..total {
            let seqs: Vec<&Sequence> = batches[b].iter().map(|&i| &data[i]).collect();
            let flips: Vec<bool> = batches[b].iter().map(|&i| self.mirrored(self.state.epoch, i)).collect();
            let loss = self.step_mirrored(&seqs, &flips);
            self.after_step(loss, b);
            if after_batch(self, b + 1, total).is_break() && b + 1 < total {
                return Ok(None);
            }
        }
        Ok(Some(self.end_epoch(total)))
    }

    /// Scores of the current weights on recordings (chunked as at inference).
    pub fn evaluate(&self, recordings: &[EvalRecording], metrics: MetricsConfig) -> Result<Scores, TrainError> {
        evaluate_model(
            &self.inference_model(),
            &self.device.clone().inner(),
            recordings,
            self.config.threshold,
            metrics,
        )
    }

    /// Records the epoch's validation SELD error; returns whether it is the best so far.
    pub fn record_validation(&mut self, seld_error: f64) -> bool {
        if seld_error < self.state.best_seld {
            self.state.best_seld = seld_error;
            self.state.best_epoch = self.state.epoch;
            self.state.epochs_since_best = 0;
            true
        } else {
            self.state.epochs_since_best += 1;
            false
        }
    }

    /// Whether early stopping or the epoch limit says to stop.
    pub fn should_stop(&self) -> bool {
        self.state.epoch >= self.config.max_epochs || self.state.epochs_since_best >= self.config.patience
    }

    /// A resumable snapshot.
    pub fn checkpoint(&self) -> Result<Checkpoint, TrainError> {
        let bad = |e: burn::store::RecordError| TrainError::Checkpoint(e.to_string());
        // burn's batch norm keeps its last running-statistics update aside (per thread) until
        // something syncs it, and a record reads the synced value: without this, a checkpoint
        // taken right after a step holds the statistics of the step before. `valid` syncs them.
        let _ = self.net().valid();
        let model = self.net().clone().into_record().into_bytes().map_err(bad)?.to_vec();
        let optimizer = self.optim.into_bytes().map_err(bad)?.to_vec();
        Ok(Checkpoint { model, optimizer, state: self.state.clone() })
    }
}

/// Collects [`Trainer::gradients`]: each float parameter's gradient, by its module path.
struct NamedGradients {
    grads: GradientsParams,
    path: Vec<String>,
    out: Vec<(String, Vec<f32>)>,
}

impl burn::module::ModuleVisitor for NamedGradients {
    fn enter_module(&mut self, name: &str, _container_type: &str) {
        self.path.push(name.to_string());
    }

    fn exit_module(&mut self, _name: &str, _container_type: &str) {
        self.path.pop();
    }

    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        // Parameters without a gradient (none in these networks) are left out.
        if let Some(g) = self.grads.get::<D>(param.id) {
            let values = g.into_data().convert::<f32>().try_into_vec::<f32>().unwrap_or_default();
            self.out.push((self.path.join("."), values));
        }
    }
}

/// Evaluates an inference model on recordings. A recording the network cannot be run on is
/// an error naming it, not a recording with no events.
pub fn evaluate_model(
    net: &BiseldNet,
    device: &Device,
    recordings: &[EvalRecording],
    threshold: f32,
    metrics: MetricsConfig,
) -> Result<Scores, TrainError> {
    let mut acc = SeldAccumulator::new(metrics);
    let chunk = ChunkConfig::default();
    // On the CPU, the compiled inference plan (the same outputs to rounding, a fraction of
    // the time); burn's forward pass elsewhere or for a network the plan does not cover.
    let plan = super::predict::plan_for(net, device);
    for (i, r) in recordings.iter().enumerate() {
        let out = run_chunked(&r.features, r.frames, &chunk, |b, n| match &plan {
            Some(p) => run_plan(p, b, n),
            None => run_net(net, device, b, n),
        })
        .map_err(|source| TrainError::Evaluation { recording: i, source })?;
        let pred = accdoa::decode(&out, 0, threshold);
        acc.add(&r.labels, &pred, Some(r.frames.div_ceil(TIME_POOL) as u32));
    }
    Ok(acc.scores())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::data::labels::LabelRow;
    use crate::model::batch::sequences;

    /// An `after_batch` that never stops.
    pub(crate) fn go(_: &Trainer, _: usize, _: usize) -> ControlFlow<()> {
        ControlFlow::Continue(())
    }
    use crate::model::TrinityNetConfig;

    /// A toy task the network must learn: class 0 active pointing right when channel 4
    /// (ITD) is positive, pointing left when negative; silent otherwise.
    pub(crate) fn toy(n: usize, seed: u64) -> Vec<Sequence> {
        let mut rng = SplitMix64(seed);
        let w = 25;
        (0..n)
            .map(|_| {
                let kind = rng.next_u64() % 3;
                let sign = match kind {
                    0 => 1.0,
                    1 => -1.0,
                    _ => 0.0,
                };
                let mut f = vec![0.0f32; 8 * w * 64];
                for (i, v) in f.iter_mut().enumerate() {
                    *v = (rng.unit() as f32 - 0.5) * 0.2;
                    if i / (w * 64) == 4 {
                        *v += sign;
                    }
                }
                let mut t = vec![0.0f32; (w / 5) * 36];
                if kind < 2 {
                    for o in 0..w / 5 {
                        t[o * 36] = sign; // class 0, x = ±1
                    }
                }
                Sequence { features: f, targets: t }
            })
            .collect()
    }

    #[test]
    fn a_configuration_written_before_the_recipe_reads_back_the_old_one() {
        let mut v = serde_json::to_value(tiny()).unwrap();
        v.as_object_mut().unwrap().remove("recipe");
        let back: TrainConfig = serde_json::from_value(v).unwrap();
        assert_eq!(back.recipe, Recipe::default());
        let bad = TrainConfig { recipe: Recipe { adam_epsilon: 0.0, ..Recipe::default() }, ..tiny() };
        assert!(Trainer::new(bad, Device::flex()).unwrap_err().to_string().contains("Adam ε"));
    }

    #[test]
    fn a_recording_the_network_cannot_run_on_is_an_error_not_an_empty_prediction() {
        let t = Trainer::new(tiny(), Device::flex()).unwrap();
        let good = EvalRecording { features: vec![0.0; 8 * 50 * 64], frames: 50, labels: vec![] };
        let broken = EvalRecording { features: vec![0.0; 8 * 49 * 64], frames: 50, labels: vec![] };
        assert!(t.evaluate(std::slice::from_ref(&good), MetricsConfig::default()).is_ok());
        let e = t.evaluate(&[good, broken], MetricsConfig::default()).unwrap_err();
        assert!(matches!(e, TrainError::Evaluation { recording: 1, .. }), "{e}");
        assert!(e.to_string().contains("validation recording 1"), "{e}");
    }

    #[test]
    fn every_recipe_arm_trains_and_reports_the_plain_mse() {
        use super::super::recipe::LrSchedule;
        let data = toy(16, 3);
        let refs: Vec<&Sequence> = data.iter().take(8).collect();
        // One set of weights for every trainer: the device's seed is process-global, so two
        // `Trainer::new` calls can initialize differently while other tests draw from it.
        let weights = Trainer::new(tiny(), Device::flex()).unwrap().checkpoint().unwrap().model;
        let trainer = |recipe: Recipe| {
            let mut t = Trainer::new(TrainConfig { recipe, ..tiny() }, Device::flex()).unwrap();
            t.load_weights(&weights).unwrap();
            t
        };
        let first_loss = |recipe: Recipe| trainer(recipe).step(&refs);
        let plain = first_loss(Recipe::default());
        let schedule =
            LrSchedule::WarmupCosine { warmup_steps: 2, total_steps: 20, final_fraction: 0.0, start_step: 0 };
        for recipe in [
            Recipe { active_weight: 5.0, ..Recipe::default() },
            Recipe { weight_decay: 1e-2, ..Recipe::default() },
            Recipe { schedule, ..Recipe::default() },
        ] {
            // The same weights and batch: the reported loss (the plain MSE before the
            // update) does not depend on the recipe.
            assert_eq!(first_loss(recipe), plain, "{recipe:?}");
            let mut t = trainer(recipe);
            let first = t.step(&refs);
            let mut last = first;
            for _ in 0..30 {
                last = t.step(&refs);
            }
            assert!(last < first, "{recipe:?}: loss {first} → {last}");
        }
    }

    pub(crate) fn tiny() -> TrainConfig {
        let model = ModelConfig::Trinity(TrinityNetConfig {
            stem: 8,
            channels: [12, 12, 12, 12, 12, 12, 12, 12, 12, 12],
            gru: vec![16],
            fc: vec![16],
            dropout: 0.0,
        });
        TrainConfig { lr: 3e-3, batch: 8, window: 25, seed: 7, ..TrainConfig::new(model) }
    }

    #[test]
    fn about_half_the_sequences_are_mirrored_and_the_coins_repeat() {
        let mut cfg = tiny();
        let off = Trainer::new(cfg.clone(), Device::flex()).unwrap();
        assert!((0..100).all(|i| !off.mirrored(0, i)), "no mirror without the option");
        cfg.mirror = Some(Mirror::new(&crate::model::Standardization::default()));
        let on = Trainer::new(cfg.clone(), Device::flex()).unwrap();
        let n = (0..1000).filter(|&i| on.mirrored(2, i)).count();
        assert!((430..=570).contains(&n), "{n} of 1000 mirrored");
        let again = Trainer::new(cfg, Device::flex()).unwrap();
        assert!((0..1000).all(|i| on.mirrored(2, i) == again.mirrored(2, i)));
        assert!((0..1000).any(|i| on.mirrored(2, i) != on.mirrored(3, i)), "another epoch flips other coins");
    }

    #[test]
    fn loss_goes_down_on_a_toy_task() {
        let data = toy(32, 1);
        let mut t = Trainer::new(tiny(), Device::flex()).unwrap();
        let first = t.run_epoch(&data, go).unwrap().unwrap();
        let mut last = first;
        for _ in 0..14 {
            last = t.run_epoch(&data, go).unwrap().unwrap();
        }
        assert!(last < first * 0.5, "loss {first} → {last}");
        assert_eq!(t.state.epoch, 15);
    }

    /// A source that hands out the toy set's batches by step, cycling.
    struct Cycle(Vec<Sequence>, usize);

    impl BatchSource for Cycle {
        fn batch(&mut self, step: u64) -> Result<Vec<Sequence>, DataError> {
            let n = self.0.len();
            Ok((0..self.1).map(|i| self.0[(step as usize * self.1 + i) % n].clone()).collect())
        }
    }

    #[test]
    fn a_batch_source_trains_and_a_resumed_run_draws_the_same_steps() {
        let data = toy(32, 4);
        let mut a = Trainer::new(tiny(), Device::flex()).unwrap();
        let mut src = Cycle(data.clone(), 8);
        let first = a.run_steps(&mut src, 4, go).unwrap().unwrap();
        // Stop after 2 steps of the second epoch, checkpoint, resume elsewhere.
        let mut b_steps = 0;
        let mut ck = None;
        let mut probe = Cycle(data.clone(), 8);
        let mut half = Trainer::resume(tiny(), Device::flex(), &a.checkpoint().unwrap()).unwrap();
        for _ in 0..2 {
            let batch = probe.batch((half.state.epoch * 4 + half.state.batch_in_epoch) as u64).unwrap();
            let refs: Vec<&Sequence> = batch.iter().collect();
            let loss = half.step(&refs);
            half.after_step(loss, half.state.batch_in_epoch);
            b_steps += 1;
            ck = Some(half.checkpoint().unwrap());
        }
        assert_eq!(b_steps, 2);
        let mut resumed = Trainer::resume(tiny(), Device::flex(), &ck.unwrap()).unwrap();
        let lr = resumed.run_steps(&mut Cycle(data.clone(), 8), 4, go).unwrap().unwrap();
        let la = a.run_steps(&mut src, 4, go).unwrap().unwrap();
        assert!((la - lr).abs() < 1e-6 * la.abs().max(1.0), "{la} vs {lr}");
        assert_eq!(a.state, resumed.state);
        let mut last = la;
        for _ in 0..12 {
            last = a.run_steps(&mut src, 4, go).unwrap().unwrap();
        }
        assert!(last < first * 0.5, "loss {first} → {last}");
        assert!(matches!(a.run_steps(&mut src, 0, go), Err(TrainError::Config(_))));
    }

    #[test]
    fn resume_continues_identically() {
        let data = toy(16, 2);
        let mut a = Trainer::new(tiny(), Device::flex()).unwrap();
        a.run_epoch(&data, go).unwrap();
        let ck = a.checkpoint().unwrap();
        let mut b = Trainer::resume(tiny(), Device::flex(), &ck).unwrap();
        let la = a.run_epoch(&data, go).unwrap().unwrap();
        let lb = b.run_epoch(&data, go).unwrap().unwrap();
        assert!((la - lb).abs() < 1e-6 * la.abs().max(1.0), "{la} vs {lb}");
        assert_eq!(a.state, b.state);
        // Same seed → same batch order; another epoch → another order.
        assert_eq!(a.epoch_order(3, 10), b.epoch_order(3, 10));
        assert_ne!(a.epoch_order(3, 10), a.epoch_order(4, 10));
    }

    /// The inference outputs of a trainer's current weights on one toy sequence.
    pub(crate) fn outputs(t: &Trainer, s: &Sequence) -> Vec<f32> {
        let dev = Device::flex();
        let x = Tensor::<4>::from_data(TensorData::new(s.features.clone(), [1, N_CHANNELS, 25, N_BANDS]), &dev);
        t.inference_model().forward(x).into_data().try_into_vec().unwrap()
    }

    /// Checks that `other` trains the same network as flex: from one checkpoint and the same
    /// batch, the loss and every parameter's gradient agree; after three steps on each, the
    /// losses and the outputs agree. Float32 kernels sum in other orders (and GPUs fuse
    /// multiply-adds), so within a tolerance, not bit for bit:
    /// - all gradients together: ‖g_flex − g‖ ≤ 1e-4 ‖g_flex‖;
    /// - each parameter p: ‖Δ_p‖ ≤ 1e-3 ‖g_p‖ + 1e-6 G, G the largest ‖g_p‖. The floor is
    ///   there for gradients that nearly cancel (batch-norm scales deep in the network, 1e-8
    ///   against G ≈ 0.1 on the toy task): their relative error is rounding of far larger terms;
    /// - losses within 1e-4 relative, outputs after the steps within 1e-3.
    ///
    /// Prints the network-wide difference and the worst relative one of the parameters above the
    /// floor (those with ‖g_p‖ ≥ 1e-3 G). `BISELD_GRAD_TABLE=1` prints every parameter's.
    #[cfg(any(feature = "tch", feature = "wgpu"))]
    fn trains_like_flex(other: Device, name: &str) {
        let data = toy(24, 5);
        let ck = Trainer::new(tiny(), Device::flex()).unwrap().checkpoint().unwrap();
        let refs: Vec<&Sequence> = data[..8].iter().collect();
        let (la, ga) = Trainer::resume(tiny(), Device::flex(), &ck).unwrap().gradients(&refs);
        let (lb, gb) = Trainer::resume(tiny(), other.clone(), &ck).unwrap().gradients(&refs);
        assert!((la - lb).abs() <= 1e-4 * la.abs().max(1e-3), "loss: flex {la} vs {name} {lb}");
        assert_eq!(ga.len(), gb.len(), "{name} has other parameters");
        assert!(ga.len() > 10, "{} parameters", ga.len());
        let sq = |v: &mut dyn Iterator<Item = f32>| v.map(|x| f64::from(x) * f64::from(x)).sum::<f64>();
        // (name, ‖g_p‖², ‖Δ_p‖²)
        let rows: Vec<(&String, f64, f64)> = ga
            .iter()
            .zip(&gb)
            .map(|((na, a), (nb, b))| {
                assert_eq!((na, a.len()), (nb, b.len()));
                (na, sq(&mut a.iter().copied()), sq(&mut a.iter().zip(b).map(|(x, y)| x - y)))
            })
            .collect();
        let big = rows.iter().map(|r| r.1.sqrt()).fold(0.0, f64::max);
        let total = (rows.iter().map(|r| r.2).sum::<f64>() / rows.iter().map(|r| r.1).sum::<f64>()).sqrt();
        let mut worst = (0.0f64, "");
        for &(n, g2, d2) in &rows {
            let (g, d) = (g2.sqrt(), d2.sqrt());
            if std::env::var("BISELD_GRAD_TABLE").is_ok() {
                println!("{n}: ‖g‖ {g:.3e} ‖Δ‖ {d:.3e} relative {:.3e}", d / g.max(1e-30));
            }
            assert!(
                d <= 1e-3 * g + 1e-6 * big,
                "{n}: {name}'s gradient differs from flex's by {d:e} (‖g‖ {g:e}, largest {big:e})"
            );
            if g >= 1e-3 * big && d / g > worst.0 {
                worst = (d / g, n);
            }
        }
        println!(
            "{name}: gradients differ from flex's by {total:.2e} of their norm in all; worst parameter above the floor {:.2e} ({})",
            worst.0, worst.1
        );
        assert!(total <= 1e-4, "{name}'s gradients differ from flex's by {total:e} of their norm");
        let mut a = Trainer::resume(tiny(), Device::flex(), &ck).unwrap();
        let mut b = Trainer::resume(tiny(), other, &ck).unwrap();
        for step in 0..3 {
            let refs: Vec<&Sequence> = data[step * 8..step * 8 + 8].iter().collect();
            let (la, lb) = (a.step(&refs), b.step(&refs));
            assert!((la - lb).abs() <= 1e-4 * la.abs().max(1e-3), "step {step}: flex {la} vs {name} {lb}");
        }
        // Compare on flex: the other device's weights come over as a checkpoint.
        let b_on_flex = Trainer::resume(tiny(), Device::flex(), &b.checkpoint().unwrap()).unwrap();
        let (oa, ob) = (outputs(&a, &data[0]), outputs(&b_on_flex, &data[0]));
        let out = oa.iter().zip(&ob).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
        assert!(out < 1e-3, "outputs after 3 steps differ by up to {out}");
        assert!(
            oa.iter()
                .zip(&outputs(&Trainer::resume(tiny(), Device::flex(), &ck).unwrap(), &data[0]))
                .any(|(x, y)| (x - y).abs() > 1e-3),
            "the steps changed the weights"
        );
    }

    /// burn's LibTorch backend trains the same network as flex.
    #[cfg(feature = "tch")]
    #[test]
    #[allow(deprecated)]
    fn libtorch_trains_like_flex() {
        trains_like_flex(Device::libtorch(), "libtorch");
    }

    /// A wgpu device of `api` (one per process) trains like flex.
    #[cfg(feature = "wgpu")]
    fn gpu_trains_like_flex(api: crate::model::backend::GraphicsApi, name: &str) {
        let gpu = crate::model::backend::wgpu_device(api).unwrap_or_else(|e| panic!("{e}"));
        println!("{name} on {}", gpu.adapter);
        trains_like_flex(gpu.device, name);
    }

    /// burn's wgpu runtime, pinned to Vulkan with SPIR-V kernels, trains the same network as
    /// flex. For a real Vulkan driver: Mesa 22.3's software Vulkan (lavapipe) crashes on the
    /// first SPIR-V kernel (docs/BENCHMARKS.md "GPU"), so scripts/test_gpu_backends.sh tests
    /// the `wgpu` build there.
    #[cfg(feature = "vulkan")]
    #[test]
    fn vulkan_trains_like_flex() {
        gpu_trains_like_flex(crate::model::backend::GraphicsApi::Vulkan, "vulkan");
    }

    /// The same through the API wgpu picks for the machine (WGSL kernels where no native
    /// compiler is built in: a `wgpu`-only build); on lavapipe in scripts/test_gpu_backends.sh.
    #[cfg(feature = "wgpu")]
    #[test]
    fn wgpu_trains_like_flex() {
        gpu_trains_like_flex(crate::model::backend::GraphicsApi::Auto, "wgpu");
    }

    /// A checkpoint taken right after a step holds that step's batch-norm running statistics:
    /// resumed, it predicts what the trainer does (burn defers the last update until a sync).
    #[test]
    fn a_checkpoint_right_after_a_step_holds_its_batch_norm_statistics() {
        let data = toy(16, 13);
        let mut t = Trainer::new(tiny(), Device::flex()).unwrap();
        for step in 0..2 {
            t.step(&data[step * 8..step * 8 + 8].iter().collect::<Vec<_>>());
        }
        let ck = t.checkpoint().unwrap();
        let resumed = Trainer::resume(tiny(), Device::flex(), &ck).unwrap();
        assert_eq!(outputs(&resumed, &data[0]), outputs(&t, &data[0]));
    }

    /// Gradients are a pure read: the same batch twice gives the same loss and gradients, and
    /// a step after them is the step without them.
    #[test]
    fn gradients_leave_the_weights_alone() {
        let data = toy(8, 11);
        let refs: Vec<&Sequence> = data.iter().collect();
        let ck = Trainer::new(tiny(), Device::flex()).unwrap().checkpoint().unwrap();
        let t = Trainer::resume(tiny(), Device::flex(), &ck).unwrap();
        let (l1, g1) = t.gradients(&refs);
        let (l2, g2) = t.gradients(&refs);
        assert_eq!(l1, l2);
        assert_eq!(g1, g2);
        assert!(g1.iter().any(|(_, g)| g.iter().any(|v| *v != 0.0)), "all gradients zero");
        assert!(g1.iter().any(|(n, _)| n.contains("weight")), "{:?}", g1.iter().map(|g| &g.0).collect::<Vec<_>>());
        let mut plain = Trainer::resume(tiny(), Device::flex(), &ck).unwrap();
        let mut after = Trainer::resume(tiny(), Device::flex(), &ck).unwrap();
        let _ = after.gradients(&refs);
        assert_eq!(plain.step(&refs), after.step(&refs));
        assert_eq!(t.gradients(&[]), (0.0, Vec::new()));
    }

    #[test]
    fn a_warm_start_takes_a_model_files_weights() {
        let data = toy(16, 3);
        let mut a = Trainer::new(tiny(), Device::flex()).unwrap();
        a.run_epoch(&data, go).unwrap();
        let header = crate::model::ModelHeader::new(
            tiny().model,
            crate::features::btff::BtffConfig::default(),
            crate::model::Standardization::default(),
        );
        let file = crate::model::ModelFile::from_model(header, &a.inference_model()).unwrap();
        let file = crate::model::ModelFile::from_bytes(&file.to_bytes()).unwrap();
        let mut b = Trainer::new(TrainConfig { seed: 99, ..tiny() }, Device::flex()).unwrap();
        assert_ne!(outputs(&a, &data[0]), outputs(&b, &data[0]), "another seed, other weights");
        b.load_weights(&file.weights).unwrap();
        let (oa, ob) = (outputs(&a, &data[0]), outputs(&b, &data[0]));
        assert!(oa.iter().zip(&ob).all(|(x, y)| (x - y).abs() < 1e-6), "{oa:?} vs {ob:?}");
        // It trains on from there (fresh Adam state).
        let before = b.run_epoch(&data, go).unwrap().unwrap();
        assert!(before.is_finite());

        // Weights of another network are refused, and the trainer keeps its own.
        let mut other = tiny();
        if let ModelConfig::Trinity(c) = &mut other.model {
            c.gru = vec![20];
        }
        let mut c = Trainer::new(other, Device::flex()).unwrap();
        let own = outputs(&c, &data[0]);
        assert!(matches!(c.load_weights(&file.weights), Err(TrainError::Checkpoint(_))));
        assert_eq!(outputs(&c, &data[0]), own);
    }

    #[test]
    fn sequences_cut_and_pad() {
        let frames = 260;
        let f = vec![1.0f32; 8 * frames * 64];
        let labels = vec![LabelRow { frame: 51, class: 2, azimuth: 90, elevation: 0 }];
        let s = sequences(&f, frames, &labels, 250);
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].features.len(), 8 * 250 * 64);
        assert_eq!(s[1].targets.len(), 50 * 36);
        // Label frame 51 is output frame 1 of the second sequence; class 2 → x = 1.
        assert!((s[1].targets[36 + 6] - 1.0).abs() < 1e-6);
        // The second sequence holds 10 real frames then zeros.
        assert_eq!(s[1].features[9 * 64], 1.0);
        assert_eq!(s[1].features[10 * 64], 0.0);
    }

    #[test]
    fn a_checkpoint_before_the_first_validation_round_trips() {
        // Found by the kill -9 test: best_seld is +inf until the first validation, and a
        // checkpoint written then must be readable.
        let st = TrainState {
            epoch: 0,
            batch_in_epoch: 4,
            loss_sum: 0.5,
            best_seld: f64::INFINITY,
            best_epoch: 0,
            epochs_since_best: 0,
            elapsed_s: 7.0,
            steps: 4,
        };
        let json = serde_json::to_string(&st).unwrap();
        assert!(json.contains("\"best_seld\":null"), "{json}");
        let back: TrainState = serde_json::from_str(&json).unwrap();
        assert_eq!(back.best_seld, f64::INFINITY);
        let finite = TrainState { best_seld: 0.25, ..back };
        let again: TrainState = serde_json::from_str(&serde_json::to_string(&finite).unwrap()).unwrap();
        assert_eq!(again.best_seld, 0.25);
    }

    #[test]
    fn bad_config_is_an_error() {
        let mut c = tiny();
        c.batch = 0;
        assert!(matches!(Trainer::new(c, Device::flex()), Err(TrainError::Config(_))));
        let t = Trainer::new(tiny(), Device::flex()).unwrap();
        let bad = Checkpoint { model: vec![1, 2, 3], optimizer: vec![], state: TrainState::default() };
        assert!(matches!(Trainer::resume(tiny(), Device::flex(), &bad), Err(TrainError::Checkpoint(_))));
        drop(t);
    }
}

//! A training run's epoch loop, in the manner of burn-train's learner: train an epoch,
//! validate, keep the best score, checkpoint on a timer and at every epoch's end, stop on
//! early stopping, the epoch limit, a time budget or a stop flag. Files, logs and progress
//! lines are the caller's: [`fit`] reports through [`FitHooks`] (a step, a checkpoint, an
//! epoch's end) and writes nothing itself. Native only (it reads the clock).
//!
//! Training time ([`super::train::TrainState::elapsed_s`]) is compute time: a gap of more
//! than [`PAUSE_S`] between two batches (a process stopped with SIGSTOP for a timing, a
//! suspended machine) counts as long as the batch before it.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use thiserror::Error;

use super::batch::{Batches, EvalRecording};
use super::train::{Checkpoint, TrainError, Trainer};
use crate::metrics::{MetricsConfig, Scores};

/// How a run is driven: checkpoint timer, time budget, stop flag, epoch 0.
#[derive(Debug, Clone, Copy)]
pub struct FitOptions<'a> {
    /// A checkpoint at least this often inside an epoch (seconds since the last one).
    pub checkpoint_every_s: f64,
    /// Stop at the end of the first epoch that ends after this instant.
    pub deadline: Option<Instant>,
    /// Raised from outside (a signal handler): the loop checkpoints after the batch in
    /// progress and returns [`FitEnd::Stopped`].
    pub stop: &'a AtomicBool,
    /// Validate the starting weights first, reported as epoch 0 (a warm start, so that the
    /// first trained epochs are judged against them).
    pub validate_start: bool,
    pub metrics: MetricsConfig,
}

/// After an optimizer step: where the epoch stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Batches of the epoch done (1-based) and in all.
    pub done: usize,
    pub total: usize,
    /// Mean batch loss of the epoch so far.
    pub mean_loss: f64,
    /// Training seconds per batch over the batches this call has run in this epoch.
    pub s_per_batch: f64,
    /// The step came after a pause of this many seconds, left out of the training time.
    pub pause_s: Option<f64>,
}

/// Why a checkpoint is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CheckpointReason {
    /// The timer inside an epoch.
    Timer,
    /// The stop flag: the run ends after it.
    Stop,
    /// An epoch ended (after its [`FitHooks::epoch_end`]).
    Epoch,
}

/// A trained epoch's figures.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochStats {
    /// Mean batch loss.
    pub loss: f64,
    /// Training plus validation seconds of the epoch (pauses left out).
    pub epoch_s: f64,
    /// Seconds the trainer waited for data during the epoch.
    pub waited_s: f64,
    /// Optimizer steps of the epoch.
    pub batches: usize,
}

/// A validation split: its name and its recordings.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalSet {
    pub name: String,
    pub recordings: Vec<EvalRecording>,
}

/// An epoch's end: its validation scores on the first split, the SELD error on each other
/// split, the score the run chooses on (the mean SELD error over all splits), its figures
/// (`None` for epoch 0, the starting weights) and whether that score is the best so far.
#[derive(Debug, Clone, Copy)]
pub struct EpochEnd<'a> {
    pub scores: &'a Scores,
    pub others: &'a [(String, f64)],
    pub selected: f64,
    pub trained: Option<EpochStats>,
    pub best: bool,
}

/// One validation of the trainer's weights on every split of `valid`.
struct Validation {
    first: Scores,
    others: Vec<(String, f64)>,
    selected: f64,
}

fn validate(trainer: &Trainer, valid: &[EvalSet], metrics: MetricsConfig) -> Result<Validation, TrainError> {
    let (head, rest) = valid.split_first().ok_or_else(|| TrainError::Config("no validation split".into()))?;
    let first = trainer.evaluate(&head.recordings, metrics)?;
    let mut others = Vec::with_capacity(rest.len());
    for set in rest {
        others.push((set.name.clone(), trainer.evaluate(&set.recordings, metrics)?.joint.seld_error));
    }
    let sum = first.joint.seld_error + others.iter().map(|(_, e)| e).sum::<f64>();
    let selected = sum / valid.len() as f64;
    Ok(Validation { first, others, selected })
}

/// What the caller does with a run's progress. An error ends the run with
/// [`FitError::Hook`].
pub trait FitHooks {
    type Error;
    /// After every optimizer step.
    fn step(&mut self, trainer: &Trainer, step: &Step) -> Result<(), Self::Error>;
    /// Keep `checkpoint` (the run resumes from the last one kept).
    fn checkpoint(&mut self, checkpoint: &Checkpoint, why: CheckpointReason) -> Result<(), Self::Error>;
    /// An epoch was validated (its checkpoint follows).
    fn epoch_end(&mut self, trainer: &Trainer, end: &EpochEnd<'_>) -> Result<(), Self::Error>;
}

/// Why [`fit`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitEnd {
    /// Early stopping or the epoch limit.
    Finished,
    /// The stop flag, after a checkpoint.
    Stopped,
    /// The deadline passed at an epoch's end.
    OutOfTime,
}

#[derive(Debug, Error)]
pub enum FitError<E> {
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error("{0}")]
    Hook(E),
}

/// Trains `trainer` on `batches`, validating on every split of `valid` after every epoch
/// (the best epoch has the lowest mean SELD error over them), until
/// [`Trainer::should_stop`], the deadline or the stop flag. A resumed trainer continues
/// inside the epoch its checkpoint stands in.
pub fn fit<H: FitHooks>(
    trainer: &mut Trainer,
    batches: &mut Batches,
    valid: &[EvalSet],
    opts: &FitOptions<'_>,
    hooks: &mut H,
) -> Result<FitEnd, FitError<H::Error>> {
    if opts.validate_start {
        let v = validate(trainer, valid, opts.metrics)?;
        let best = trainer.record_validation(v.selected);
        let end = EpochEnd { scores: &v.first, others: &v.others, selected: v.selected, trained: None, best };
        hooks.epoch_end(trainer, &end).map_err(FitError::Hook)?;
        hooks.checkpoint(&trainer.checkpoint()?, CheckpointReason::Epoch).map_err(FitError::Hook)?;
    }
    let mut last_checkpoint = Instant::now();
    while !trainer.should_stop() {
        let Some(Trained { loss, trained_s, waited_s }) =
            train_epoch(trainer, batches, opts, &mut last_checkpoint, hooks)?
        else {
            return Ok(FitEnd::Stopped);
        };
        let v0 = Instant::now();
        let v = validate(trainer, valid, opts.metrics)?;
        let best = trainer.record_validation(v.selected);
        let stats = EpochStats {
            loss,
            epoch_s: trained_s + v0.elapsed().as_secs_f64(),
            waited_s,
            batches: batches.per_epoch(trainer.config.batch),
        };
        let end = EpochEnd { scores: &v.first, others: &v.others, selected: v.selected, trained: Some(stats), best };
        hooks.epoch_end(trainer, &end).map_err(FitError::Hook)?;
        hooks.checkpoint(&trainer.checkpoint()?, CheckpointReason::Epoch).map_err(FitError::Hook)?;
        last_checkpoint = Instant::now();
        if opts.deadline.is_some_and(|d| Instant::now() >= d) {
            return Ok(FitEnd::OutOfTime);
        }
    }
    Ok(FitEnd::Finished)
}

/// An epoch's training, before its validation.
struct Trained {
    /// Mean batch loss.
    loss: f64,
    /// Training seconds (pauses left out) and seconds waited for data.
    trained_s: f64,
    waited_s: f64,
}

/// The rest of one epoch with its steps and in-epoch checkpoints, or `None` when the stop
/// flag ended it (after its checkpoint).
fn train_epoch<H: FitHooks>(
    trainer: &mut Trainer,
    batches: &mut Batches,
    opts: &FitOptions<'_>,
    last_checkpoint: &mut Instant,
    hooks: &mut H,
) -> Result<Option<Trained>, FitError<H::Error>> {
    let first_batch = trainer.state.batch_in_epoch;
    let base = trainer.state.elapsed_s;
    let waited0 = batches.waited_s();
    let mut clock = TrainingClock::new();
    let mut failed: Option<FitError<H::Error>> = None;
    let mut stopped = false;
    let mut after_batch = |t: &Trainer, done: usize, total: usize| {
        let pause_s = clock.tick();
        let step = Step {
            done,
            total,
            mean_loss: t.state.loss_sum / done as f64,
            s_per_batch: clock.counted / (done - first_batch).max(1) as f64,
            pause_s,
        };
        if let Err(e) = hooks.step(t, &step) {
            failed = Some(FitError::Hook(e));
            return ControlFlow::Break(());
        }
        stopped = opts.stop.load(Ordering::Relaxed);
        let due = last_checkpoint.elapsed().as_secs_f64() >= opts.checkpoint_every_s && done < total;
        if due || stopped {
            let why = if stopped { CheckpointReason::Stop } else { CheckpointReason::Timer };
            let written = t.checkpoint().map_err(FitError::Train).and_then(|mut c| {
                c.state.elapsed_s = base + clock.counted;
                hooks.checkpoint(&c, why).map_err(FitError::Hook)
            });
            *last_checkpoint = Instant::now();
            if let Err(e) = written {
                failed = Some(e);
                return ControlFlow::Break(());
            }
        }
        if stopped {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let loss = trainer.run(batches, &mut after_batch)?;
    if let Some(e) = failed {
        return Err(e);
    }
    trainer.state.elapsed_s = base + clock.counted;
    match loss {
        Some(loss) if !stopped => {
            Ok(Some(Trained { loss, trained_s: clock.counted, waited_s: batches.waited_s() - waited0 }))
        }
        _ => Ok(None),
    }
}

/// A gap between two batches longer than this is a pause (the process stopped with SIGSTOP
/// for a timing or a CI rehearsal, the machine suspended), not training: no batch of any
/// network here takes that long.
pub const PAUSE_S: f64 = 300.0;

/// Training seconds without pauses: a gap of more than [`PAUSE_S`] between two batches counts
/// as long as the batch before it took.
#[derive(Debug)]
struct TrainingClock {
    last: Instant,
    /// Seconds counted so far.
    counted: f64,
    /// The last batch that was not a pause.
    typical: f64,
}

impl TrainingClock {
    fn new() -> Self {
        Self { last: Instant::now(), counted: 0.0, typical: 0.0 }
    }

    /// A batch ended: counts its time, or, for a pause, the last batch's; returns the pause
    /// left out, if it was one.
    fn tick(&mut self) -> Option<f64> {
        let now = Instant::now();
        let d = now.duration_since(self.last).as_secs_f64();
        self.last = now;
        self.count(d)
    }

    /// [`TrainingClock::tick`] for a batch that took `d` seconds of wall time.
    fn count(&mut self, d: f64) -> Option<f64> {
        if d > PAUSE_S {
            self.counted += self.typical;
            return Some(d - self.typical);
        }
        self.counted += d;
        self.typical = d;
        None
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use burn::tensor::Device;

    use super::*;
    use crate::data::labels::LabelRow;
    use crate::model::batch::Sequence;
    use crate::model::train::tests::{outputs, tiny, toy};
    use crate::model::train::TrainConfig;

    /// Hooks that keep everything in memory and raise the stop flag after run-wide step
    /// `stop_at`.
    #[derive(Default)]
    struct Memory {
        steps: Vec<(u64, f32, usize)>,
        checkpoints: Vec<(Checkpoint, CheckpointReason)>,
        epochs: Vec<(usize, Option<EpochStats>, bool, f64)>,
        /// Per epoch: the other splits' SELD errors and the score chosen on.
        selected: Vec<(Vec<(String, f64)>, f64)>,
        stop_at: Option<u64>,
        flag: Option<&'static AtomicBool>,
        refuse_checkpoints: bool,
    }

    impl FitHooks for Memory {
        type Error = String;

        fn step(&mut self, t: &Trainer, step: &Step) -> Result<(), String> {
            assert_eq!(step.done, t.state.batch_in_epoch);
            assert!(step.mean_loss.is_finite() && step.s_per_batch >= 0.0, "{step:?}");
            self.steps.push((t.state.steps, t.last_loss, step.done));
            if let (Some(at), Some(flag)) = (self.stop_at, self.flag) {
                if t.state.steps == at {
                    flag.store(true, Ordering::Relaxed);
                }
            }
            Ok(())
        }

        fn checkpoint(&mut self, ck: &Checkpoint, why: CheckpointReason) -> Result<(), String> {
            if self.refuse_checkpoints {
                return Err("the disk is full".into());
            }
            self.checkpoints.push((ck.clone(), why));
            Ok(())
        }

        fn epoch_end(&mut self, t: &Trainer, end: &EpochEnd<'_>) -> Result<(), String> {
            self.epochs.push((t.state.epoch, end.trained, end.best, end.scores.joint.seld_error));
            self.selected.push((end.others.to_vec(), end.selected));
            Ok(())
        }
    }

    fn config(epochs: usize) -> TrainConfig {
        TrainConfig { max_epochs: epochs, patience: 100, ..tiny() }
    }

    /// The validation split: [`recordings`].
    fn valid() -> Vec<EvalSet> {
        vec![EvalSet { name: "valid".into(), recordings: recordings(3, 9) }]
    }

    /// Validation recordings: toy sequences with the label rows of their targets.
    fn recordings(n: usize, seed: u64) -> Vec<EvalRecording> {
        toy(n, seed)
            .into_iter()
            .map(|s: Sequence| {
                let right = s.targets[0] > 0.5;
                let labels = (0..25)
                    .filter(|_| s.targets[0].abs() > 0.5)
                    .map(|frame| LabelRow { frame, class: 0, azimuth: if right { 0 } else { 180 }, elevation: 0 })
                    .collect();
                EvalRecording { features: s.features, frames: 25, labels }
            })
            .collect()
    }

    fn options(stop: &AtomicBool) -> FitOptions<'_> {
        FitOptions {
            checkpoint_every_s: 3600.0,
            deadline: None,
            stop,
            validate_start: false,
            metrics: MetricsConfig::default(),
        }
    }

    /// Every float parameter of the trainer's network, as bits (batch norm's running
    /// statistics are no parameters: the outputs compare them).
    fn weights(t: &Trainer) -> Vec<Vec<u32>> {
        struct Values(Vec<Vec<u32>>);
        impl burn::module::ModuleVisitor for Values {
            fn visit_float<const D: usize>(&mut self, p: &burn::module::Param<burn::tensor::Tensor<D>>) {
                let v = p.val().into_data().convert::<f32>().try_into_vec::<f32>().unwrap();
                self.0.push(v.iter().map(|x| x.to_bits()).collect());
            }
        }
        let mut v = Values(Vec::new());
        burn::module::Module::visit(&t.inference_model(), &mut v);
        assert!(!v.0.is_empty());
        v.0
    }

    fn leak_flag() -> &'static AtomicBool {
        Box::leak(Box::new(AtomicBool::new(false)))
    }

    #[test]
    fn a_run_stopped_mid_epoch_and_resumed_ends_bit_for_bit_where_an_unbroken_run_ends() {
        let (data, valid) = (toy(32, 4), valid());
        let unbroken_flag = AtomicBool::new(false);
        // Both runs start from the same weights: a network's initialization draws from a
        // process-wide generator that tests running beside this one draw from too.
        let start = Trainer::new(config(3), Device::flex()).unwrap().checkpoint().unwrap();
        let mut a = Trainer::resume(config(3), Device::flex(), &start).unwrap();
        let mut ha = Memory::default();
        let end = fit(&mut a, &mut Batches::Fixed(data.clone()), &valid, &options(&unbroken_flag), &mut ha).unwrap();
        assert_eq!(end, FitEnd::Finished);
        assert_eq!(a.state.epoch, 3);
        assert_eq!(ha.steps.len(), 12, "4 batches of 8 per epoch");

        // The same run, stopped after step 6 (batch 2 of epoch 2), resumed by a new trainer.
        let flag = leak_flag();
        let mut b = Trainer::resume(config(3), Device::flex(), &start).unwrap();
        let mut hb = Memory { stop_at: Some(6), flag: Some(flag), ..Memory::default() };
        let end = fit(&mut b, &mut Batches::Fixed(data.clone()), &valid, &options(flag), &mut hb).unwrap();
        assert_eq!(end, FitEnd::Stopped);
        let (ck, why) = hb.checkpoints.last().cloned().unwrap();
        assert_eq!(why, CheckpointReason::Stop);
        assert_eq!((ck.state.epoch, ck.state.batch_in_epoch, ck.state.steps), (1, 2, 6));
        assert_eq!(hb.epochs.len(), 1, "the stopped epoch is not validated");
        let mut c = Trainer::resume(config(3), Device::flex(), &ck).unwrap();
        let again = AtomicBool::new(false);
        let data_ref = data.clone();
        let end = fit(&mut c, &mut Batches::Fixed(data), &valid, &options(&again), &mut hb).unwrap();
        assert_eq!(end, FitEnd::Finished);

        // The weights (the record's bytes hold each network's own random parameter ids, so
        // its values are compared), and through one more step the Adam state.
        assert_eq!(weights(&a), weights(&c), "the weights differ");
        let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
        assert_eq!(
            bits(outputs(&a, &data_ref[0])),
            bits(outputs(&c, &data_ref[0])),
            "the batch-norm statistics differ"
        );
        let same_time =
            |s: &crate::model::train::TrainState| crate::model::train::TrainState { elapsed_s: 0.0, ..s.clone() };
        assert_eq!(same_time(&a.state), same_time(&c.state));
        let batch: Vec<&Sequence> = data_ref.iter().take(8).collect();
        assert_eq!(a.step(&batch).to_bits(), c.step(&batch).to_bits());
        assert_eq!(weights(&a), weights(&c), "the Adam states differ");
        // Every step's loss and every epoch's validation, bit for bit.
        let losses = |h: &Memory| h.steps.iter().map(|&(s, l, _)| (s, l.to_bits())).collect::<Vec<_>>();
        assert_eq!(losses(&ha), losses(&hb));
        let scores = |h: &Memory| h.epochs.iter().map(|&(e, _, b, s)| (e, b, s.to_bits())).collect::<Vec<_>>();
        assert_eq!(scores(&ha), scores(&hb));
        assert!(ha.epochs.iter().all(|(_, t, _, _)| t.is_some_and(|t| t.batches == 4 && t.loss.is_finite())));
    }

    #[test]
    fn several_validation_splits_choose_on_their_mean() {
        let stop = AtomicBool::new(false);
        let sets = vec![
            EvalSet { name: "valid".into(), recordings: recordings(3, 9) },
            EvalSet { name: "valid-room".into(), recordings: recordings(4, 5) },
        ];
        let mut t = Trainer::new(config(3), Device::flex()).unwrap();
        let mut h = Memory::default();
        fit(&mut t, &mut Batches::Fixed(toy(16, 1)), &sets, &options(&stop), &mut h).unwrap();
        assert_eq!(h.epochs.len(), 3);
        let mut best = f64::INFINITY;
        for ((_, _, is_best, first), (others, selected)) in h.epochs.iter().zip(&h.selected) {
            assert_eq!(others.len(), 1);
            assert_eq!(others[0].0, "valid-room");
            assert_eq!(*selected, (first + others[0].1) / 2.0);
            assert_eq!(*is_best, *selected < best, "the best epoch is the lowest mean");
            best = best.min(*selected);
        }
        assert_eq!(t.state.best_seld, best);
        // The figures are each split's own: the room split scored alone gives the same.
        let room_alone = t.evaluate(&sets[1].recordings, MetricsConfig::default()).unwrap().joint.seld_error;
        let v = validate(&t, &sets, MetricsConfig::default()).unwrap();
        assert_eq!(v.others[0].1, room_alone);
        assert!(matches!(validate(&t, &[], MetricsConfig::default()), Err(TrainError::Config(_))));
    }

    #[test]
    fn a_warm_start_is_validated_and_checkpointed_as_epoch_0() {
        let stop = AtomicBool::new(false);
        let mut t = Trainer::new(config(1), Device::flex()).unwrap();
        let mut h = Memory::default();
        let opts = FitOptions { validate_start: true, ..options(&stop) };
        fit(&mut t, &mut Batches::Fixed(toy(16, 1)), &valid(), &opts, &mut h).unwrap();
        assert_eq!(h.epochs.len(), 2);
        assert_eq!((h.epochs[0].0, h.epochs[0].1, h.epochs[0].2), (0, None, true));
        let (first, why) = &h.checkpoints[0];
        assert_eq!((why, first.state.steps, first.state.best_epoch), (&CheckpointReason::Epoch, 0, 0));
    }

    #[test]
    fn a_checkpoint_that_cannot_be_kept_ends_the_run_at_once() {
        let stop = AtomicBool::new(false);
        let mut t = Trainer::new(config(5), Device::flex()).unwrap();
        let mut h = Memory { refuse_checkpoints: true, ..Memory::default() };
        let opts = FitOptions { checkpoint_every_s: 0.0, ..options(&stop) };
        let e = fit(&mut t, &mut Batches::Fixed(toy(32, 1)), &valid(), &opts, &mut h).unwrap_err();
        assert!(matches!(&e, FitError::Hook(m) if m == "the disk is full"), "{e}");
        assert_eq!(t.state.steps, 1, "no step after the failed checkpoint");
    }

    #[test]
    fn a_deadline_ends_the_run_after_the_epoch_it_falls_in() {
        let stop = AtomicBool::new(false);
        let mut t = Trainer::new(config(5), Device::flex()).unwrap();
        let mut h = Memory::default();
        let opts = FitOptions { deadline: Some(Instant::now()), ..options(&stop) };
        let end = fit(&mut t, &mut Batches::Fixed(toy(16, 1)), &valid(), &opts, &mut h).unwrap();
        assert_eq!((end, t.state.epoch, h.checkpoints.len()), (FitEnd::OutOfTime, 1, 1));
        assert_eq!(h.checkpoints[0].1, CheckpointReason::Epoch);
    }

    #[test]
    fn a_pause_between_batches_counts_as_the_batch_before_it() {
        let mut c = TrainingClock::new();
        assert_eq!(c.count(0.5), None);
        assert_eq!(c.count(0.75), None);
        // SIGSTOP for an hour, then the batch: counted as 0.75 s, the rest reported.
        assert_eq!(c.count(3600.0), Some(3600.0 - 0.75));
        assert_eq!(c.count(0.25), None);
        assert_eq!(c.counted, 0.5 + 0.75 + 0.75 + 0.25);
        assert_eq!(c.count(PAUSE_S), None, "a long batch that is not over the limit counts in full");
    }
}

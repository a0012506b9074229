//! `biseld train`: trains BiSELDnet on a Binaural Set folder (docs/CONVENTIONS.md §7–§8).
//!
//! Data: `DIR/{train,valid}/*.wav` with same-name `.csv` labels (and the other validation
//! splits of `--valid-splits`). The BTFF of every file is computed once and cached as NPY
//! under `RUN/cache/` (with the BTFF configuration beside it), so epochs and resumed runs do
//! not recompute it. Writes into `RUN/`: `config.json` (the training configuration),
//! `metrics.csv` (one row per epoch), `steps.csv` (the loss of every optimizer step),
//! `best.biseld` (the best validation SELD error: the mean over the validation splits) and
//! `last.biseld` (model files), `ckpt/`
//! (weights, Adam state and progress; rewritten every epoch and at least every
//! `--checkpoint-minutes` inside an epoch) and `curve.png`.

mod args;
mod data;
mod files;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use biseld::features::btff::BtffConfig;
use biseld::metrics::MetricsConfig;
use biseld::model::batch::Batches;
use biseld::model::fit::{fit, FitEnd, FitError, FitOptions};
use biseld::model::recipe::Recipe;
use biseld::model::train::{TrainConfig, Trainer};
use biseld::model::ModelFile;

pub use args::Args;
use files::RunFiles;

use super::io::write_atomic;

/// What a run starts from: its folder and configuration, whether it is resumed, the
/// `--init` model file and the features it trains on.
pub struct Setup {
    run_dir: PathBuf,
    config: TrainConfig,
    resuming: bool,
    /// Resumed with other validation splits (`--valid-splits`).
    new_validation: bool,
    init: Option<ModelFile>,
    btff: BtffConfig,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let stop = watch_signals()?;
    let mut setup = setup(&a)?;
    let t0 = Instant::now();
    let (mut batches, stats) = data::training_data(&a, &mut setup)?;
    if let Some(dir) = &a.dump_batches {
        return data::dump_batches(&mut batches, &setup.config, a.stop.epochs, dir);
    }
    let valid = data::validation_sets(&a, &setup.run_dir, &setup.config.valid_splits, &setup.btff, &stats)?;
    let n_valid: usize = valid.iter().map(|v| v.recordings.len()).sum();
    let per_split: Vec<String> = valid.iter().map(|v| format!("{} {}", v.name, v.recordings.len())).collect();
    eprintln!(
        "data ready in {:.1} s ({n_valid} validation files: {}; cache {})",
        t0.elapsed().as_secs_f64(),
        per_split.join(", "),
        setup.run_dir.join("cache").display()
    );
    write_atomic(&setup.run_dir.join("config.json"), &serde_json::to_vec_pretty(&setup.config)?)?;
    let mut trainer = make_trainer(&a, &setup)?;
    if setup.new_validation {
        // The best score so far is of another validation: the next epoch starts a new choice.
        trainer.state.best_seld = f64::INFINITY;
        trainer.state.epochs_since_best = 0;
        eprintln!(
            "validation on {} from now on: the best epoch is chosen afresh (best.biseld so far is epoch {})",
            setup.config.valid_splits.join(" + "),
            trainer.state.best_epoch
        );
    }
    announce(&trainer, &setup.config, &batches, n_valid);
    let mut files = RunFiles::new(&setup, stats, &batches, &trainer)?;
    let opts = FitOptions {
        checkpoint_every_s: a.stop.checkpoint_minutes.max(0.1) * 60.0,
        deadline: a.stop.max_minutes.map(|m| started + Duration::from_secs_f64(m.max(0.0) * 60.0)),
        stop: &stop,
        validate_start: setup.init.is_some() && !setup.resuming,
        metrics: MetricsConfig::default(),
    };
    let end = fit(&mut trainer, &mut batches, &valid, &opts, &mut files).map_err(|e| match e {
        FitError::Train(e) => anyhow::Error::from(e),
        FitError::Hook(e) => e,
    })?;
    let run_dir = setup.run_dir.display();
    match end {
        FitEnd::Stopped => eprintln!("stopped by a signal after the checkpoint; continue with --resume {run_dir}"),
        FitEnd::OutOfTime => eprintln!("--max-minutes reached: stopping; continue with --resume {run_dir}"),
        FitEnd::Finished => eprintln!(
            "done: best validation SELD error {:.4} at epoch {} ({} epochs, {:.1} min of training); model {}",
            trainer.state.best_seld,
            trainer.state.best_epoch,
            trainer.state.epoch,
            trainer.state.elapsed_s / 60.0,
            setup.run_dir.join("best.biseld").display()
        ),
    }
    Ok(())
}

/// A flag that SIGTERM and SIGINT raise (the trainer checkpoints and ends on it).
fn watch_signals() -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone()).context("cannot watch for SIGTERM")?;
    }
    Ok(stop)
}

/// The run folder and configuration, the `--init` file (a new run's, or the one a resumed
/// run's configuration names) checked against this run's features.
fn setup(a: &Args) -> anyhow::Result<Setup> {
    let mut init = match (&a.resume, &a.init) {
        (None, Some(p)) => Some(files::read_init(p)?),
        _ => None,
    };
    let args::RunConfig { dir: run_dir, config, resuming, new_validation } = args::run_config(a, init.as_ref())?;
    std::fs::create_dir_all(&run_dir).with_context(|| format!("cannot create {}", run_dir.display()))?;
    let btff = BtffConfig::default().with_sc_scale(a.features.sc_scale.into());
    if let (None, Some(p)) = (&init, &config.init) {
        init = Some(files::read_init(Path::new(p))?);
    }
    if let (Some(f), Some(p)) = (&init, &config.init) {
        f.check_btff(&btff).with_context(|| format!("--init {p}: its features differ from this run's"))?;
    }
    if let Ok(meta) = std::fs::read_to_string(a.data.join("meta.json")) {
        eprintln!("data: {} (meta.json {} bytes)", a.data.display(), meta.len());
    }
    Ok(Setup { run_dir, config, resuming, new_validation, init, btff })
}

/// The trainer: from the run's checkpoint, or new (with the `--init` weights).
fn make_trainer(a: &Args, setup: &Setup) -> anyhow::Result<Trainer> {
    let (device, what) = a.backend.device.open()?;
    eprintln!("device: {what}");
    if setup.resuming {
        let ck = files::read_checkpoint(&setup.run_dir)?;
        eprintln!(
            "resuming {} at epoch {} batch {}",
            setup.run_dir.display(),
            ck.state.epoch + 1,
            ck.state.batch_in_epoch
        );
        return Ok(Trainer::resume(setup.config.clone(), device, &ck)?);
    }
    let mut t = Trainer::new(setup.config.clone(), device)?;
    if let Some(f) = &setup.init {
        t.load_weights(&f.weights).context("--init: the file's weights do not fit its own network")?;
    }
    Ok(t)
}

/// The line that says what is trained on what (and the recipe, when it is not the default).
fn announce(trainer: &Trainer, config: &TrainConfig, batches: &Batches, n_valid: usize) {
    if config.recipe != Recipe::default() {
        eprintln!("recipe: {:?}", config.recipe);
    }
    let params = burn::module::Module::num_params(&trainer.inference_model());
    match batches {
        Batches::Fixed(d) => eprintln!(
            "training {} ({params} parameters) on {} sequences of 5 s{}, batch {}, lr {}, {n_valid} validation files",
            config.model.name(),
            d.len(),
            if config.mirror.is_some() { " (half mirrored per epoch)" } else { "" },
            config.batch,
            config.lr,
        ),
        Batches::Source { steps, .. } => eprintln!(
            "training {} ({params} parameters) on fresh 5-s sequences, {steps} steps of batch {} per epoch, lr {}, {n_valid} validation files",
            config.model.name(),
            config.batch,
            config.lr,
        ),
    }
}

//! `biseld train`: trains BiSELDnet on a Binaural Set folder (docs/CONVENTIONS.md §7–§8).
//!
//! Data: `DIR/{train,valid}/*.wav` with same-name `.csv` labels. The BTFF of every file is
//! computed once and cached as NPY under `RUN/cache/` (with the BTFF configuration beside
//! it), so epochs and resumed runs do not recompute it. Writes into `RUN/`:
//! `config.json` (the training configuration), `metrics.csv` (one row per epoch),
//! `steps.csv` (the loss of every optimizer step),
//! `best.biseld` (best validation SELD error) and `last.biseld` (model files), `ckpt/`
//! (weights, Adam state and progress; rewritten every epoch and at least every
//! `--checkpoint-minutes` inside an epoch) and `curve.png`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context as _};
use biseld::data::corpus::Split;
use biseld::data::labels::LabelRow;
use biseld::data::synth::{ClipSource as _, MemoryClips};
use biseld::features::btff::{BtffConfig, Features};
use biseld::metrics::{MetricsConfig, Scores};
use biseld::model::config::{ModelConfig, PRESETS};
use biseld::model::fresh::{FreshBatches, FreshConfig, FreshData, Prefetch, Workspace};
use biseld::model::mirror::Mirror;
use biseld::model::recipe::{LrSchedule, Recipe};
use biseld::model::train::{
    sequences, BatchSource as _, Checkpoint, EvalRecording, Sequence, TrainConfig, TrainState, Trainer,
};
use biseld::model::{ModelFile, ModelHeader, Standardization};
use biseld::rng::{SplitMix64, GAMMA};

use super::dataset::{cache_dir, features_cached, list_split, noise_files, noisy_features};
use super::features::ScaleArg;
use super::io::{append, write_atomic};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The data folder (from `biseld synth`): `train/` and `valid/` with WAV + CSV pairs.
    #[arg(long)]
    pub data: PathBuf,
    /// Network: trinity-lite, trinity-paper or crnn.
    #[arg(long, default_value = "trinity-lite")]
    pub model: String,
    // `--device` (cli/device.rs).
    #[command(flatten)]
    pub backend: super::device::DeviceOpt,
    /// Run folder for checkpoints, model files and the metrics history.
    #[arg(long, required_unless_present = "resume")]
    pub out: Option<PathBuf>,
    /// Continue the run in this folder from its last checkpoint (its config.json wins over
    /// the other options, except --epochs, --patience and --max-minutes).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Warm start: a new run that begins from this model file's weights and standardization
    /// statistics, with a fresh Adam state (e.g. a lower learning rate after a first run).
    /// The network is the file's (--model is ignored); its features must be this run's.
    /// Validation of the starting weights is listed as epoch 0, and best.biseld is only
    /// replaced by an epoch that beats them.
    #[arg(long, conflicts_with = "resume")]
    pub init: Option<PathBuf>,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Sequences (5 s each) per batch.
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Maximum number of epochs.
    #[arg(long, default_value_t = 1000)]
    pub epochs: usize,
    /// Early stopping: epochs without a better validation SELD error.
    #[arg(long, default_value_t = 50)]
    pub patience: usize,
    /// Seed of initialization and batch order.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write a resumable checkpoint at least this often inside an epoch.
    #[arg(long, default_value_t = 10.0)]
    pub checkpoint_minutes: f64,
    /// Stop (after a checkpoint) once this much training time has passed in this run (this process).
    #[arg(long)]
    pub max_minutes: Option<f64>,
    /// SC-map band spacing of the features (stored with the model).
    #[arg(long, value_enum, default_value = "mel")]
    pub sc_scale: ScaleArg,
    /// Noise augmentation: a folder of two-channel background WAVs. Each training file gets
    /// one extra copy with a random background segment mixed in at a random SNR within
    /// --snr-range (the clean copy stays).
    #[arg(long)]
    pub noise_dir: Option<PathBuf>,
    /// SNR range of the noise augmentation in dB, as MIN,MAX.
    #[arg(long, default_value = "0,30", value_name = "MIN,MAX")]
    pub snr_range: String,
    /// Use at most this many files per split (quick runs).
    #[arg(long)]
    pub max_files: Option<usize>,
    /// Left–right mirror augmentation: each sequence is also seen with the ears swapped and
    /// the azimuths negated (half of them per epoch, drawn from the seed). Exact only for a
    /// left–right symmetric HRTF set, as the shipped MIT KEMAR one is. A resumed run keeps
    /// the choice it was started with.
    #[arg(long)]
    pub mirror: bool,
    /// Fresh data every step: render new 60-s files from --corpus and --hrtf on the fly
    /// (random clip, direction, gain, background and SNR, colour EQ, shift and mirror per
    /// file; docs/MODEL.md) instead of reading DIR/train. Validation stays DIR/valid.
    #[arg(long)]
    pub fresh: bool,
    /// With --fresh: the corpus folder (`biseld corpus build`). A resumed run reads it
    /// from RUN/fresh.json unless given.
    #[arg(long)]
    pub corpus: Option<PathBuf>,
    /// With --fresh: the HRIR set (default set: public/hrtf/mit_kemar.hrir).
    #[arg(long)]
    pub hrtf: Option<PathBuf>,
    /// With --fresh: optimizer steps per epoch (one validation each).
    #[arg(long, default_value_t = EPOCH_STEPS)]
    pub epoch_steps: usize,
    /// With --fresh: the probability that a file has no background (else --snr-range).
    #[arg(long, default_value_t = 0.3)]
    pub clean_fraction: f32,
    /// With --fresh: the probability that a file is rotated by a random multiple of 100 ms
    /// (sequences that start inside an event).
    #[arg(long, default_value_t = 0.5)]
    pub shift_fraction: f32,
    /// With --fresh: each event's random smooth colour EQ, at most ± this many dB (0: off).
    #[arg(long, default_value_t = 6.0)]
    pub eq_db: f32,
    /// With --fresh: the share of files rendered in a random shoebox room (RT60 0.2–0.8 s,
    /// sources 1–3 m away; docs/MODEL.md "Rooms"). A new run's default is 0.5; on --resume it
    /// changes the stored share from the next step on (a run started before rooms has 0).
    #[arg(long)]
    pub room_fraction: Option<f32>,
    /// With --fresh: the share of files rendered through one of 32 variations of the head made
    /// at the start (ITD ±10 %, pinna ±15 %, ear EQ ±3 dB; docs/MODEL.md "Heads"). A new run's
    /// default is 0.5; on --resume it changes the stored share from the next step on.
    #[arg(long)]
    pub head_fraction: Option<f32>,
    /// Adam's ε, the term added to √v̂ in the update (burn's default 1e-5, PyTorch's 1e-8).
    /// The recipe flags (this one to --active-weight) set a new run's recipe, stored in its
    /// configuration; on --resume they change the stored one from here on.
    #[arg(long)]
    pub adam_epsilon: Option<f32>,
    /// Decoupled weight decay (AdamW) when above 0 (default 0: Adam).
    #[arg(long)]
    pub weight_decay: Option<f32>,
    /// Learning-rate schedule: `constant` (the default) or `warmup-cosine` (from
    /// --schedule-start on: a linear warm-up over --warmup-steps, then a half cosine to
    /// --final-lr-fraction of --lr at --schedule-steps after the start).
    #[arg(long, value_enum)]
    pub lr_schedule: Option<ScheduleArg>,
    /// With warmup-cosine: warm-up steps.
    #[arg(long, default_value_t = 500)]
    pub warmup_steps: u64,
    /// With warmup-cosine: the schedule's length in optimizer steps from its start, where
    /// the cosine ends (default: --epochs × --epoch-steps).
    #[arg(long)]
    pub schedule_steps: Option<u64>,
    /// With warmup-cosine: the optimizer step where the schedule begins (--lr before it).
    /// Default: 0 for a new run; on --resume, the step the run's checkpoint stands at, so
    /// a resumed constant-rate run (or a copy of it) anneals from where it is.
    #[arg(long)]
    pub schedule_start: Option<u64>,
    /// With warmup-cosine: the learning rate at the end, as a fraction of --lr.
    #[arg(long, default_value_t = 0.05)]
    pub final_lr_fraction: f64,
    /// MSE weight of the active (frame, class) vectors of the targets; inactive ones weigh 1
    /// (default 1: the plain MSE). The loss reported stays the plain MSE.
    #[arg(long)]
    pub active_weight: Option<f32>,
    /// With --fresh: write the batches of the first --epochs × --epoch-steps steps to DIR
    /// and stop without training: `x_STEP.npy` (standardized features [batch, 8, 250, 64])
    /// and `y_STEP.npy` (ACCDOA targets [batch, 50, 36]), the data a run with the same
    /// arguments trains on (for bench/torch_parity.py).
    #[arg(long, value_name = "DIR", requires = "fresh", conflicts_with = "resume")]
    pub dump_batches: Option<PathBuf>,
}

/// Optimizer steps per fresh-data epoch unless --epoch-steps says otherwise: 672 × batch 8 =
/// 5,376 sequences, the fixed set's epoch.
const EPOCH_STEPS: usize = 672;

/// Where a fresh-data run reads its corpus and HRTF (`RUN/fresh.json`).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct FreshPaths {
    corpus: PathBuf,
    hrtf: PathBuf,
}

fn write_checkpoint(run: &Path, ck: &Checkpoint) -> anyhow::Result<()> {
    let tmp = run.join("ckpt.tmp");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp)?;
    std::fs::write(tmp.join("model.bpk"), &ck.model)?;
    std::fs::write(tmp.join("optim.bpk"), &ck.optimizer)?;
    std::fs::write(tmp.join("state.json"), serde_json::to_vec_pretty(&ck.state)?)?;
    let cur = run.join("ckpt");
    let old = run.join("ckpt.old");
    let _ = std::fs::remove_dir_all(&old);
    if cur.exists() {
        std::fs::rename(&cur, &old)?;
    }
    std::fs::rename(&tmp, &cur)?;
    let _ = std::fs::remove_dir_all(&old);
    Ok(())
}

/// The checkpoint folder of a run (`ckpt`, or `ckpt.old` when a save was cut short) and the
/// progress it records, without reading its weights and optimizer state.
fn read_state(run: &Path) -> anyhow::Result<(PathBuf, TrainState)> {
    for dir in [run.join("ckpt"), run.join("ckpt.old")] {
        if dir.join("state.json").exists() {
            let state: TrainState = serde_json::from_slice(&std::fs::read(dir.join("state.json"))?)
                .with_context(|| format!("bad {}", dir.join("state.json").display()))?;
            return Ok((dir, state));
        }
    }
    bail!("{} holds no checkpoint (ckpt/state.json): start a new run with --out", run.display())
}

fn read_checkpoint(run: &Path) -> anyhow::Result<Checkpoint> {
    let (dir, state) = read_state(run)?;
    Ok(Checkpoint {
        model: std::fs::read(dir.join("model.bpk"))?,
        optimizer: std::fs::read(dir.join("optim.bpk"))?,
        state,
    })
}

fn parse_range(s: &str) -> anyhow::Result<(f64, f64)> {
    let (a, b) = s.split_once(',').with_context(|| format!("--snr-range '{s}' is not MIN,MAX in dB, e.g. 0,30"))?;
    let (a, b): (f64, f64) = (a.trim().parse()?, b.trim().parse()?);
    if !(a <= b) {
        bail!("--snr-range {a},{b}: MIN must not exceed MAX");
    }
    Ok((a, b))
}

/// The run folder, its configuration and whether it is resumed, from the arguments.
fn run_config(a: &Args, init: Option<&ModelFile>) -> anyhow::Result<(PathBuf, TrainConfig, bool)> {
    let (run_dir, mut config, resuming) = match (&a.resume, &a.out) {
        (Some(r), _) => {
            let cfg: TrainConfig = serde_json::from_slice(
                &std::fs::read(r.join("config.json"))
                    .with_context(|| format!("{} is not a run folder (no config.json)", r.display()))?,
            )?;
            (r.clone(), cfg, true)
        }
        (None, Some(o)) => {
            let model = match init {
                Some(f) => f.header.model.clone(),
                None => ModelConfig::preset(&a.model)
                    .with_context(|| format!("unknown model '{}': choose one of {}", a.model, PRESETS.join(", ")))?,
            };
            let cfg = TrainConfig {
                init: a.init.as_ref().map(|p| p.display().to_string()),
                lr: a.lr,
                batch: a.batch,
                max_epochs: a.epochs,
                patience: a.patience,
                seed: a.seed,
                ..TrainConfig::new(model)
            };
            (o.clone(), cfg, false)
        }
        (None, None) => bail!("give --out RUN for a new run or --resume RUN to continue one"),
    };
    if resuming {
        config.max_epochs = a.epochs.max(config.max_epochs.min(a.epochs));
        config.patience = a.patience;

        if a.fresh && config.fresh.is_none() {
            bail!("{} was started on a fixed training set: a resumed run keeps its data; start a new run (--init) with --fresh", run_dir.display());
        }
        if let Some(r) = a.room_fraction {
            let Some(fresh) = config.fresh.as_mut() else {
                bail!("--room-fraction: {} trains on a fixed training set, which has no rooms", run_dir.display());
            };
            fresh.room_fraction = r;
            fresh.validate()?;
        }
        if let Some(h) = a.head_fraction {
            let Some(fresh) = config.fresh.as_mut() else {
                bail!(
                    "--head-fraction: {} trains on a fixed training set, which has no head variations",
                    run_dir.display()
                );
            };
            fresh.head_fraction = h;
            if h > 0.0 && fresh.head_variants == 0 {
                fresh.head_variants = biseld::model::fresh::DEFAULT_HEAD_VARIANTS;
            }
            fresh.validate()?;
        }
    } else if a.fresh {
        config.fresh = Some(FreshConfig {
            seed: a.seed,
            snr_db: {
                let (lo, hi) = parse_range(&a.snr_range)?;
                (lo as f32, hi as f32)
            },
            clean_fraction: a.clean_fraction,
            shift_fraction: a.shift_fraction,
            eq_db: a.eq_db,
            mirror: a.mirror,
            room_fraction: a.room_fraction.unwrap_or(biseld::model::fresh::DEFAULT_ROOM_FRACTION),
            head_fraction: a.head_fraction.unwrap_or(biseld::model::fresh::DEFAULT_HEAD_FRACTION),
            ..FreshConfig::default()
        });
        config.epoch_steps = Some(a.epoch_steps);
    }
    // A schedule given on resuming starts at the checkpoint's step unless told otherwise.
    let resume_step = match (resuming, a.lr_schedule, a.schedule_start) {
        (true, Some(ScheduleArg::WarmupCosine), None) => read_state(&run_dir)?.1.steps,
        _ => 0,
    };
    config.recipe = recipe(a, config.recipe, config.epoch_steps.unwrap_or(EPOCH_STEPS), resume_step)?;
    Ok((run_dir, config, resuming))
}

/// The learning-rate schedules of `--lr-schedule`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ScheduleArg {
    Constant,
    WarmupCosine,
}

/// `recipe` with the recipe flags that were given applied (a new run starts from the default).
fn recipe(a: &Args, mut recipe: Recipe, epoch_steps: usize, resume_step: u64) -> anyhow::Result<Recipe> {
    if let Some(e) = a.adam_epsilon {
        recipe.adam_epsilon = e;
    }
    if let Some(w) = a.weight_decay {
        recipe.weight_decay = w;
    }
    if let Some(w) = a.active_weight {
        recipe.active_weight = w;
    }
    match a.lr_schedule {
        None => {}
        Some(ScheduleArg::Constant) => recipe.schedule = LrSchedule::Constant,
        Some(ScheduleArg::WarmupCosine) => {
            recipe.schedule = LrSchedule::WarmupCosine {
                warmup_steps: a.warmup_steps,
                total_steps: a.schedule_steps.unwrap_or(a.epochs as u64 * epoch_steps as u64),
                final_fraction: a.final_lr_fraction,
                start_step: a.schedule_start.unwrap_or(resume_step),
            }
        }
    }
    recipe.validate().map_err(|e| anyhow::anyhow!("the training recipe: {e}"))?;
    Ok(recipe)
}

/// The fixed training set: cached features of DIR/train, plus one noisy copy of each file
/// with --noise-dir. Returns the raw features with their labels.
fn fixed_training_set(
    a: &Args,
    run_dir: &Path,
    btff: &BtffConfig,
    seed: u64,
) -> anyhow::Result<Vec<(Features, Vec<LabelRow>)>> {
    let train_items = list_split(&a.data, "train", a.max_files)?;
    let train_cache = cache_dir(run_dir, "train", btff)?;
    let mut out = Vec::new();
    for (i, it) in train_items.iter().enumerate() {
        out.push((features_cached(it, btff, Some(&train_cache))?, it.labels.clone()));
        if (i + 1) % 20 == 0 {
            eprintln!("features: train {}/{}", i + 1, train_items.len());
        }
    }
    if let Some(nd) = &a.noise_dir {
        let snr = parse_range(&a.snr_range)?;
        let noise = noise_files(nd)?;
        let ncache = run_dir.join("cache").join("noisy");
        std::fs::create_dir_all(&ncache)?;
        for (i, it) in train_items.iter().enumerate() {
            let p = ncache.join(format!("{}.npy", it.name));
            let cached = std::fs::read(&p)
                .ok()
                .and_then(|b| biseld::data::npy::read_f32(&b).ok())
                .and_then(|(_, d)| Features::from_raw(d));
            let f = match cached {
                Some(f) => f,
                None => {
                    // One generator per file, keyed by its index: a cached copy skips nothing.
                    let mut rng = SplitMix64(seed ^ 0x5EED ^ (i as u64 + 1).wrapping_mul(GAMMA));
                    let f = noisy_features(it, btff, &noise, snr, &mut rng, false)?;
                    write_atomic(&p, &biseld::data::npy::write_f32(&f.shape(), f.as_slice()))?;
                    f
                }
            };
            out.push((f, it.labels.clone()));
        }
        eprintln!("noise augmentation: {} noisy copies at {snr:?} dB SNR", train_items.len());
    }
    Ok(out)
}

/// The fresh-data generator of a run: the corpus's train clips and backgrounds in memory.
fn fresh_data(
    a: &Args,
    run_dir: &Path,
    cfg: &FreshConfig,
    btff: &BtffConfig,
    resuming: bool,
) -> anyhow::Result<Arc<FreshData>> {
    let saved = run_dir.join("fresh.json");
    let paths = match (&a.corpus, &a.hrtf) {
        (Some(c), Some(h)) => FreshPaths { corpus: c.clone(), hrtf: h.clone() },
        _ if resuming && saved.exists() => {
            let mut p: FreshPaths =
                serde_json::from_slice(&std::fs::read(&saved)?).with_context(|| format!("bad {}", saved.display()))?;
            p.corpus = a.corpus.clone().unwrap_or(p.corpus);
            p.hrtf = a.hrtf.clone().unwrap_or(p.hrtf);
            p
        }
        _ => bail!(
            "--fresh needs --corpus DIR (from `biseld corpus build`) and --hrtf FILE (e.g. public/hrtf/mit_kemar.hrir)"
        ),
    };
    write_atomic(&saved, &serde_json::to_vec_pretty(&paths)?)?;
    let t0 = Instant::now();
    let (corpus, _) = super::synth::load_corpus(&paths.corpus)?;
    let hrtf_bytes =
        std::fs::read(&paths.hrtf).with_context(|| format!("cannot read the HRTF file {}", paths.hrtf.display()))?;
    let hrtf = biseld::hrtf::format::from_bytes(&hrtf_bytes)
        .with_context(|| format!("cannot use {} as an HRIR set", paths.hrtf.display()))?;
    let files = super::synth::FileClips { dir: paths.corpus.clone() };
    let mut clips = MemoryClips::default();
    for c in corpus.clips_in(Split::Train) {
        clips.events.insert(c.id.clone(), files.event(c)?);
    }
    for b in corpus.backgrounds_in(Split::Train) {
        clips.backgrounds.insert(b.id.clone(), files.background(b)?);
    }
    eprintln!(
        "fresh data: {} train clips and {} backgrounds of {} in memory ({:.1} s)",
        clips.events.len(),
        clips.backgrounds.len(),
        paths.corpus.display(),
        t0.elapsed().as_secs_f64()
    );
    let data = FreshData::new(cfg.clone(), Arc::new(corpus), Arc::new(hrtf), Arc::new(clips), *btff)
        .context("cannot draw fresh training data")?;
    eprintln!("fresh data: {} HRTF directions, {cfg:?}", data.directions());
    Ok(Arc::new(data))
}

/// Standardization statistics of a fresh-data run: the --init file's, the run's saved ones
/// (RUN/standardization.json), or fitted on its first blocks and saved there.
fn fresh_standardization(
    run_dir: &Path,
    data: &FreshData,
    init: Option<&ModelFile>,
) -> anyhow::Result<Standardization> {
    let path = run_dir.join("standardization.json");
    if let Some(f) = init {
        return Ok(f.header.standardization.clone());
    }
    if let Ok(b) = std::fs::read(&path) {
        return serde_json::from_slice(&b).with_context(|| format!("bad {} (delete it to refit)", path.display()));
    }
    let t0 = Instant::now();
    let st = data.fit_standardization(4, &mut Workspace::default())?;
    write_atomic(&path, &serde_json::to_vec_pretty(&st)?)?;
    eprintln!("standardization: fitted on the first 4 blocks of fresh data in {:.1} s", t0.elapsed().as_secs_f64());
    Ok(st)
}

/// How far this data's own statistics are from the --init file's (a check that it is the
/// same kind of data), as the largest deviation in units of a standard deviation.
fn standardization_gap(st: &Standardization, fitted: &Standardization) -> f32 {
    st.mean
        .iter()
        .zip(&fitted.mean)
        .zip(st.std.iter().zip(&fitted.std))
        .map(|((m0, m1), (s0, s1))| ((m0 - m1).abs() / s0.max(1e-6)).max((s1 / s0.max(1e-6) - 1.0).abs()))
        .fold(0.0f32, f32::max)
}

/// The training data of a run: a fixed set of sequences, or fresh batches drawn ahead.
enum Batches {
    Fixed(Vec<Sequence>),
    Fresh { source: Prefetch, steps: usize },
}

impl Batches {
    /// Seconds the trainer has waited for fresh batches so far (0 for a fixed set).
    fn waited_s(&self) -> f64 {
        match self {
            Batches::Fresh { source, .. } => source.waited_s,
            Batches::Fixed(_) => 0.0,
        }
    }

    fn per_epoch(&self, batch: usize) -> usize {
        match self {
            Batches::Fixed(d) => d.len().div_ceil(batch),
            Batches::Fresh { steps, .. } => *steps,
        }
    }
}

/// What a run starts from: its folder and configuration, whether it is resumed, the
/// `--init` model file and the features it trains on.
struct Setup {
    run_dir: PathBuf,
    config: TrainConfig,
    resuming: bool,
    init: Option<ModelFile>,
    btff: BtffConfig,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let stop = watch_signals()?;
    let mut setup = setup(&a)?;
    let t0 = Instant::now();
    let (mut batches, stats) = training_data(&a, &mut setup)?;
    if let Some(dir) = &a.dump_batches {
        return dump_batches(&mut batches, &setup.config, a.epochs, dir);
    }
    let valid = validation_set(&a, &setup.run_dir, &setup.btff, &stats)?;
    eprintln!(
        "data ready in {:.1} s ({} validation files; cache {})",
        t0.elapsed().as_secs_f64(),
        valid.len(),
        setup.run_dir.join("cache").display()
    );
    write_atomic(&setup.run_dir.join("config.json"), &serde_json::to_vec_pretty(&setup.config)?)?;
    let mut trainer = make_trainer(&a, &setup)?;
    announce(&trainer, &setup.config, &batches, valid.len());
    let log = EpochLog::new(&setup, stats, &batches, &trainer)?;
    if setup.init.is_some() && !setup.resuming {
        // Epoch 0: the starting weights, so the first epochs are judged against them.
        let s = trainer.evaluate(&valid, MetricsConfig::default())?;
        let best = trainer.record_validation(s.joint.seld_error);
        log.end_epoch(&trainer, &s, None, best)?;
    }
    let mut ck = Checkpointing {
        run_dir: &setup.run_dir,
        every_s: a.checkpoint_minutes.max(0.1) * 60.0,
        last: Instant::now(),
        stop: &stop,
    };
    while !trainer.should_stop() {
        let (loss, trained_s, waited) = train_epoch(&mut trainer, &mut batches, &mut ck)?;
        let v0 = Instant::now();
        let s = trainer.evaluate(&valid, MetricsConfig::default())?;
        let best = trainer.record_validation(s.joint.seld_error);
        let epoch_s = trained_s + v0.elapsed().as_secs_f64();
        log.end_epoch(&trainer, &s, Some((loss, epoch_s, waited)), best)?;
        ck.last = Instant::now();
        if a.max_minutes.is_some_and(|m| started.elapsed().as_secs_f64() >= m * 60.0) {
            eprintln!("--max-minutes reached: stopping; continue with --resume {}", setup.run_dir.display());
            return Ok(());
        }
    }
    eprintln!(
        "done: best validation SELD error {:.4} at epoch {} ({} epochs, {:.1} min of training); model {}",
        trainer.state.best_seld,
        trainer.state.best_epoch,
        trainer.state.epoch,
        trainer.state.elapsed_s / 60.0,
        setup.run_dir.join("best.biseld").display()
    );
    Ok(())
}

/// `--dump-batches`: the first `epochs` epochs' batches of a fresh-data run as NPY files.
fn dump_batches(batches: &mut Batches, config: &TrainConfig, epochs: usize, dir: &Path) -> anyhow::Result<()> {
    let Batches::Fresh { source, steps } = batches else { bail!("--dump-batches needs --fresh") };
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let total = epochs as u64 * *steps as u64;
    let (w, t0) = (config.window, Instant::now());
    for step in 0..total {
        let batch = source.batch(step)?;
        let x: Vec<f32> = batch.iter().flat_map(|s| s.features.iter().copied()).collect();
        let y: Vec<f32> = batch.iter().flat_map(|s| s.targets.iter().copied()).collect();
        let n = batch.len();
        let xs = [n, biseld::features::btff::N_CHANNELS, w, biseld::features::btff::N_BANDS];
        write_atomic(&dir.join(format!("x_{step:06}.npy")), &biseld::data::npy::write_f32(&xs, &x))?;
        let ys = [n, w / biseld::pipeline::accdoa::FRAMES_PER_OUTPUT, biseld::pipeline::accdoa::N_OUTPUTS];
        write_atomic(&dir.join(format!("y_{step:06}.npy")), &biseld::data::npy::write_f32(&ys, &y))?;
        if (step + 1) % 100 == 0 || step + 1 == total {
            eprintln!("  dumped {}/{total} batches ({:.0} s)", step + 1, t0.elapsed().as_secs_f64());
        }
    }
    eprintln!("{total} batches of {} sequences in {}", config.batch, dir.display());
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
        (None, Some(p)) => Some(read_init(p)?),
        _ => None,
    };
    let (run_dir, config, resuming) = run_config(a, init.as_ref())?;
    std::fs::create_dir_all(&run_dir).with_context(|| format!("cannot create {}", run_dir.display()))?;
    let btff = BtffConfig::default().with_sc_scale(a.sc_scale.into());
    if let (None, Some(p)) = (&init, &config.init) {
        init = Some(read_init(Path::new(p))?);
    }
    if let (Some(f), Some(p)) = (&init, &config.init) {
        f.check_btff(&btff).with_context(|| format!("--init {p}: its features differ from this run's"))?;
    }
    if let Ok(meta) = std::fs::read_to_string(a.data.join("meta.json")) {
        eprintln!("data: {} (meta.json {} bytes)", a.data.display(), meta.len());
    }
    Ok(Setup { run_dir, config, resuming, init, btff })
}

/// The training data and the standardization statistics: fresh batches drawn ahead, or the
/// fixed set's sequences (standardized with the `--init` file's statistics or its own, and
/// the mirror augmentation set up).
fn training_data(a: &Args, setup: &mut Setup) -> anyhow::Result<(Batches, Standardization)> {
    let Setup { run_dir, config, resuming, init, btff } = setup;
    if let Some(fc) = config.fresh.clone() {
        let data = fresh_data(a, run_dir, &fc, btff, *resuming)?;
        let stats = fresh_standardization(run_dir, &data, init.as_ref())?;
        let (st, batch) = (stats.clone(), config.batch);
        let source = Prefetch::new(move || Box::new(FreshBatches::new(data.clone(), st.clone(), batch)), 3);
        return Ok((Batches::Fresh { source, steps: config.epoch_steps.unwrap_or(EPOCH_STEPS).max(1) }, stats));
    }
    let train = fixed_training_set(a, run_dir, btff, config.seed)?;
    let fitted = Standardization::fit(train.iter().map(|(f, _)| (f.as_slice(), f.frames())));
    // The weights of --init were trained on inputs standardized with its statistics: keep them.
    let stats = match init {
        Some(f) => {
            let gap = standardization_gap(&f.header.standardization, &fitted);
            eprintln!(
                "standardization: the --init file's (this data's own differ by at most {:.2} % of a std)",
                100.0 * gap
            );
            f.header.standardization.clone()
        }
        None => fitted,
    };
    if *resuming {
        if a.mirror && config.mirror.is_none() {
            bail!("{} was started without --mirror: a resumed run keeps its augmentation; start a new run (--init) to add it", run_dir.display());
        }
    } else if a.mirror {
        config.mirror = Some(Mirror::new(&stats));
    }
    let mut data: Vec<Sequence> = Vec::new();
    for (f, labels) in &train {
        let mut x = f.as_slice().to_vec();
        stats.apply(&mut x);
        data.extend(sequences(&x, f.frames(), labels, config.window));
    }
    Ok((Batches::Fixed(data), stats))
}

/// The standardized features of DIR/valid (cached under RUN/cache).
fn validation_set(
    a: &Args,
    run_dir: &Path,
    btff: &BtffConfig,
    stats: &Standardization,
) -> anyhow::Result<Vec<EvalRecording>> {
    let valid_cache = cache_dir(run_dir, "valid", btff)?;
    let mut valid = Vec::new();
    for it in &list_split(&a.data, "valid", a.max_files)? {
        let f = features_cached(it, btff, Some(&valid_cache))?;
        let frames = f.frames();
        let mut x = f.into_vec();
        stats.apply(&mut x);
        valid.push(EvalRecording { features: x, frames, labels: it.labels.clone() });
    }
    Ok(valid)
}

/// The trainer: from the run's checkpoint, or new (with the `--init` weights).
fn make_trainer(a: &Args, setup: &Setup) -> anyhow::Result<Trainer> {
    let (device, what) = a.backend.device.open()?;
    eprintln!("device: {what}");
    if setup.resuming {
        let ck = read_checkpoint(&setup.run_dir)?;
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
        Batches::Fresh { steps, .. } => eprintln!(
            "training {} ({params} parameters) on fresh 5-s sequences, {steps} steps of batch {} per epoch, lr {}, {n_valid} validation files",
            config.model.name(),
            config.batch,
            config.lr,
        ),
    }
}

/// When to write a checkpoint inside an epoch: every `every_s` seconds, and at once on
/// SIGTERM/SIGINT (then the process ends: resume with --resume RUN).
struct Checkpointing<'a> {
    run_dir: &'a Path,
    every_s: f64,
    last: Instant,
    stop: &'a AtomicBool,
}

/// One epoch of training with its progress lines and in-epoch checkpoints; returns the mean
/// loss, the training seconds ([`TrainingClock`]: pauses left out) and the seconds the
/// trainer waited for fresh data.
fn train_epoch(
    trainer: &mut Trainer,
    batches: &mut Batches,
    ck: &mut Checkpointing,
) -> anyhow::Result<(f64, f64, f64)> {
    let first_batch = trainer.state.batch_in_epoch;
    let mut ck_err = None;
    let base = trainer.state.elapsed_s;
    let waited0 = batches.waited_s();
    let mut steps_log = StepsLog::open(ck.run_dir)?;
    let mut clock = TrainingClock::new();
    let mut after_batch = |t: &Trainer, done: usize, total: usize| {
        if let Some(gap) = clock.tick() {
            eprintln!("  a pause of {gap:.0} s before batch {done} is not counted as training time");
        }
        steps_log.record(t);
        if done.is_multiple_of(50) {
            eprintln!(
                "  batch {done}/{total}  mean loss {:.5}  {:.2} s per batch",
                t.state.loss_sum / done as f64,
                clock.counted / (done - first_batch).max(1) as f64
            );
        }
        let signalled = ck.stop.load(Ordering::Relaxed);
        if (ck.last.elapsed().as_secs_f64() >= ck.every_s && done < total) || signalled {
            let written = t.checkpoint().map_err(|e| e.to_string()).and_then(|mut c| {
                c.state.elapsed_s = base + clock.counted;
                write_checkpoint(ck.run_dir, &c).map_err(|e| e.to_string())?;
                steps_log.flush().map_err(|e| e.to_string())
            });
            match written {
                Ok(()) => eprintln!("  checkpoint at batch {done}/{total}"),
                Err(e) => ck_err = Some(e),
            }
            ck.last = Instant::now();
            if signalled && ck_err.is_none() {
                eprintln!("stopped by a signal after the checkpoint; continue with --resume {}", ck.run_dir.display());
                std::process::exit(0);
            }
        }
    };
    let loss = match batches {
        Batches::Fixed(data) => trainer.run_epoch(data, &mut after_batch)?,
        Batches::Fresh { source, steps } => trainer.run_steps(source, *steps, &mut after_batch)?,
    };
    if let Some(e) = ck_err {
        bail!("writing the checkpoint failed: {e}");
    }
    // The epoch's checkpoint follows (EpochLog::end_epoch): the log stays in step with it.
    steps_log.flush()?;
    trainer.state.elapsed_s = base + clock.counted;
    Ok((loss, clock.counted, batches.waited_s() - waited0))
}

/// A gap between two batches longer than this is a pause (the process stopped with SIGSTOP
/// for a timing or a CI rehearsal, the machine suspended), not training: no batch of any
/// network here takes that long.
const PAUSE_S: f64 = 300.0;

/// Training seconds without pauses: a gap of more than [`PAUSE_S`] between two batches counts
/// as long as the batch before it took. `elapsed_s` in the checkpoint and `total_s` in
/// `metrics.csv` are compute time, not wall time with the pauses in it.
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

/// `RUN/steps.csv`: the loss of every optimizer step (`step,loss`; the batch's MSE before
/// its update, which with fresh data is a held-out loss). Lines are kept in memory and
/// appended when a checkpoint is written and at the end of each epoch. A run killed between
/// an epoch's end and its checkpoint redoes steps on resume, and lists them again: the last
/// line of a step is the one the run kept.
struct StepsLog {
    path: PathBuf,
    pending: String,
}

impl StepsLog {
    fn open(run_dir: &Path) -> anyhow::Result<Self> {
        let path = run_dir.join("steps.csv");
        if !path.exists() {
            write_atomic(&path, b"step,loss\n")?;
        }
        Ok(Self { path, pending: String::new() })
    }

    fn record(&mut self, t: &Trainer) {
        self.pending += &format!("{},{:.6}\n", t.state.steps, t.last_loss);
    }

    fn flush(&mut self) -> anyhow::Result<()> {
        append(&self.path, self.pending.as_bytes())?;
        self.pending.clear();
        Ok(())
    }
}

/// What ends an epoch: the progress line, the `metrics.csv` row, the model files and the
/// checkpoint.
struct EpochLog<'a> {
    setup: &'a Setup,
    stats: Standardization,
    csv_path: PathBuf,
    per_epoch: usize,
    train_desc: serde_json::Value,
}

impl<'a> EpochLog<'a> {
    fn new(setup: &'a Setup, stats: Standardization, batches: &Batches, trainer: &Trainer) -> anyhow::Result<Self> {
        let csv_path = setup.run_dir.join("metrics.csv");
        prepare_metrics_csv(&csv_path, setup.resuming.then_some(trainer.state.epoch))?;
        let train_desc = match batches {
            Batches::Fixed(d) => serde_json::json!(d.len()),
            Batches::Fresh { .. } => serde_json::json!("fresh"),
        };
        Ok(Self { setup, stats, csv_path, per_epoch: batches.per_epoch(setup.config.batch), train_desc })
    }

    /// The model file header of the trainer's weights, with the run's notes.
    fn header(&self, tr: &Trainer) -> ModelHeader {
        let config = &self.setup.config;
        let mut h = ModelHeader::new(config.model.clone(), self.setup.btff, self.stats.clone());
        h.training = serde_json::json!({
            "model": config.model.name(), "epochs": tr.state.epoch, "best_epoch": tr.state.best_epoch,
            "best_val_seld_error": tr.state.best_seld, "train_sequences": self.train_desc,
            "lr": config.lr, "batch": config.batch, "seed": config.seed, "training_s": tr.state.elapsed_s,
            "mirror": config.mirror.is_some() || config.fresh.as_ref().is_some_and(|f| f.mirror),
            "steps": tr.state.steps, "recipe": config.recipe,
            "command": std::env::args().collect::<Vec<_>>().join(" "),
        });
        if let Some(fc) = &config.fresh {
            h.training["fresh"] = serde_json::to_value(fc).unwrap_or_default();
        }
        if let Some(f) = &self.setup.init {
            // What the starting weights had been through (their own `training` notes).
            h.training["init"] = serde_json::json!({ "file": config.init, "training": f.header.training });
        }
        h
    }

    /// Ends an epoch (epoch 0: the `--init` weights, not trained, so no loss or time): the
    /// progress line, the `metrics.csv` row, `best.biseld` if it is the best so far,
    /// `last.biseld` after a trained epoch, the checkpoint and the curve.
    fn end_epoch(
        &self,
        trainer: &Trainer,
        scores: &Scores,
        trained: Option<(f64, f64, f64)>,
        best: bool,
    ) -> anyhow::Result<()> {
        let s = &scores.joint;
        let (what, tail) = match trained {
            Some((loss, epoch_s, waited_s)) => (
                format!("loss {loss:.5}"),
                format!("  ({epoch_s:.0} s, {} batches, waited {waited_s:.1} s for data)", self.per_epoch),
            ),
            None => ("(--init weights)".to_string(), String::new()),
        };
        let cone = &scores.cone;
        eprintln!(
            "epoch {:>4}  {what}  val ER {:.3} F {:.1}% LE {:.1}° LR {:.1}% SELD {:.4}{}  lateral {:.1}° polar {} front/back {}{tail}",
            trainer.state.epoch,
            s.er,
            100.0 * s.f,
            s.le,
            100.0 * s.lr,
            s.seld_error,
            if best { " *best*" } else { "" },
            cone.lateral_error,
            cone.polar_error.map_or("-".into(), |p| format!("{p:.1}°")),
            scores.front_back_confusion.map_or("-".into(), |f| format!("{:.1}%", 100.0 * f)),
        );
        let line = metrics_row(trainer, scores, trained);
        append(&self.csv_path, line.as_bytes())?;
        let file = ModelFile::from_model(self.header(trainer), &trainer.inference_model())?.to_bytes();
        let run_dir = &self.setup.run_dir;
        if best {
            write_atomic(&run_dir.join("best.biseld"), &file)?;
        }
        if trained.is_some() {
            write_atomic(&run_dir.join("last.biseld"), &file)?;
        }
        write_checkpoint(run_dir, &trainer.checkpoint()?)?;
        // The curve is a view of metrics.csv (written above): a failed plot is said, and
        // training goes on.
        if let Err(e) = plot_curve(&self.csv_path, &run_dir.join("curve.png")) {
            eprintln!("warning: the training curve {} could not be drawn: {e:#}", run_dir.join("curve.png").display());
        }
        Ok(())
    }
}

/// The `metrics.csv` columns ([`metrics_row`] writes them in this order).
const METRICS_HEADER: &str = "epoch,train_loss,ER20,F20,LE_CD,LR_CD,SED_error,DOA_error,SELD_error,epoch_s,total_s,\
lateral_error,polar_error,front_back";
/// The header of runs started before the cone-of-confusion columns were added.
const METRICS_HEADER_V1: &str = "epoch,train_loss,ER20,F20,LE_CD,LR_CD,SED_error,DOA_error,SELD_error,epoch_s,total_s";

/// One `metrics.csv` row (empty fields where a value does not exist: no loss for epoch 0,
/// no polar error or front/back rate without a qualifying pair).
fn metrics_row(trainer: &Trainer, scores: &Scores, trained: Option<(f64, f64, f64)>) -> String {
    let s = &scores.joint;
    let (loss, epoch_s) = match trained {
        Some((loss, epoch_s, _)) => (format!("{loss:.6}"), epoch_s),
        None => (String::new(), 0.0),
    };
    let polar = scores.cone.polar_error.map_or(String::new(), |p| format!("{p:.4}"));
    let fb = scores.front_back_confusion.map_or(String::new(), |f| format!("{f:.6}"));
    format!(
        "{},{loss},{:.6},{:.6},{:.4},{:.6},{:.6},{:.6},{:.6},{epoch_s:.2},{:.1},{:.4},{polar},{fb}\n",
        trainer.state.epoch,
        s.er,
        s.f,
        s.le,
        s.lr,
        s.sed_error,
        s.doa_error,
        s.seld_error,
        trainer.state.elapsed_s,
        scores.cone.lateral_error
    )
}

/// Creates `metrics.csv` with its header, or, for a run resumed after `done` epochs, drops
/// rows its checkpoint does not cover (a run killed between appending an epoch's row and
/// writing that epoch's checkpoint redoes the epoch), so no epoch is listed twice. A file
/// with the older header (no cone-of-confusion columns) gets the new one, its rows empty
/// fields there.
fn prepare_metrics_csv(csv_path: &Path, done: Option<usize>) -> anyhow::Result<()> {
    if let (Some(done), true) = (done, csv_path.exists()) {
        let text = std::fs::read_to_string(csv_path)?;
        let old_header = text.lines().next() == Some(METRICS_HEADER_V1);
        let kept: String = text
            .lines()
            .enumerate()
            .filter(|(i, l)| {
                *i == 0 || l.split(',').next().and_then(|e| e.parse::<usize>().ok()).is_some_and(|e| e <= done)
            })
            .map(|(i, l)| match (i, old_header) {
                (0, true) => format!("{METRICS_HEADER}\n"),
                (_, true) => format!("{l},,,\n"),
                _ => format!("{l}\n"),
            })
            .collect();
        if kept != text {
            write_atomic(csv_path, kept.as_bytes())?;
        }
    }
    if !csv_path.exists() {
        std::fs::write(csv_path, format!("{METRICS_HEADER}\n"))?;
    }
    Ok(())
}

/// The `--init` model file, parsed (not built: its weights go into the trainer).
fn read_init(path: &Path) -> anyhow::Result<ModelFile> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read the --init model file {}", path.display()))?;
    ModelFile::from_bytes(&bytes)
        .with_context(|| format!("--init: {} is not a usable BiSELD model file", path.display()))
}

/// Training curve, two panels: train loss (relative to the first epoch) and validation SELD
/// error per epoch; below, the validation direction errors on the cone of confusion
/// (lateral and polar, degrees) and the front/back confusion rate (%).
fn plot_curve(csv: &Path, png: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let text = std::fs::read_to_string(csv)?;
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        // Positional: an `--init` run's epoch 0 has no train loss (an empty field → NaN), and
        // rows of older runs have no cone columns.
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        .filter(|r: &Vec<f64>| r.len() >= 9 && r[0].is_finite() && r[8].is_finite())
        .collect();
    if rows.is_empty() {
        return Ok(());
    }
    let col = |r: &Vec<f64>, i: usize| r.get(i).copied().unwrap_or(f64::NAN);
    let (w, h) = (900u32, 720u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    // Text needs a registered font: the one bundled for the BTFF figures.
    let _ =
        plotters::style::register_font("sans-serif", FontStyle::Normal, include_bytes!("../../assets/DejaVuSans.ttf"));
    let orange = RGBColor(230, 120, 0);
    let green = RGBColor(0, 140, 60);
    let draw = |buf: &mut [u8]| -> Result<(), String> {
        let root = BitMapBackend::with_buffer(buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let (top, bottom) = root.split_vertically(420);
        let max_e = rows.last().map_or(1.0, |r| r[0]).max(1.0);
        let l0 = rows.iter().map(|r| r[1]).find(|l| l.is_finite()).unwrap_or(1.0).max(1e-12);
        let max_y =
            rows.iter().flat_map(|r| [r[1] / l0, r[8]]).filter(|v| v.is_finite()).fold(0.0f64, f64::max).max(1e-3)
                * 1.05;
        let mut chart = ChartBuilder::on(&top)
            .caption(
                "training: loss relative to the first epoch (blue), validation SELD error (orange)",
                ("sans-serif", 18),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..max_e, 0.0..max_y)
            .map_err(|e| e.to_string())?;
        chart.configure_mesh().x_desc("epoch").draw().map_err(|e| e.to_string())?;
        let losses = rows.iter().filter(|r| r[1].is_finite()).map(|r| (r[0], r[1] / l0));
        chart.draw_series(LineSeries::new(losses, &BLUE)).map_err(|e| e.to_string())?;
        chart.draw_series(LineSeries::new(rows.iter().map(|r| (r[0], r[8])), &orange)).map_err(|e| e.to_string())?;
        // Lateral (col 11) and polar (col 12) error in degrees, front/back (col 13) in %.
        let series = |i: usize, scale: f64| -> Vec<(f64, f64)> {
            rows.iter().map(|r| (r[0], col(r, i) * scale)).filter(|(_, v)| v.is_finite()).collect()
        };
        let (lat, pol, fb) = (series(11, 1.0), series(12, 1.0), series(13, 100.0));
        let max_d = lat.iter().chain(&pol).chain(&fb).map(|p| p.1).fold(0.0f64, f64::max).max(10.0) * 1.05;
        let mut chart = ChartBuilder::on(&bottom)
            .caption(
                "validation: lateral error (blue) and polar error (orange), degrees; front/back confusion (green), %",
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..max_e, 0.0..max_d)
            .map_err(|e| e.to_string())?;
        chart.configure_mesh().x_desc("epoch").draw().map_err(|e| e.to_string())?;
        for (pts, color) in [(lat, BLUE), (pol, orange), (fb, green)] {
            chart.draw_series(LineSeries::new(pts, &color)).map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())?;
        Ok(())
    };
    draw(&mut buf).map_err(|e| anyhow::anyhow!("plotting the training curve failed: {e}"))?;
    write_atomic(png, &super::plot::encode_png(buf, w, h)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    /// `--lr-schedule warmup-cosine` starts where a resumed run stands unless
    /// `--schedule-start` says otherwise; its length counts from that start.
    #[test]
    fn a_schedule_given_on_resume_starts_at_the_checkpoint_step() {
        let args = |extra: &[&str]| {
            let mut v =
                vec!["biseld", "--data", "d", "--out", "r", "--lr-schedule", "warmup-cosine", "--warmup-steps", "0"];
            v.extend_from_slice(extra);
            Cli::try_parse_from(v).unwrap().args
        };
        let want = |start_step| LrSchedule::WarmupCosine {
            warmup_steps: 0,
            total_steps: 2688,
            final_fraction: 0.05,
            start_step,
        };
        let r = recipe(&args(&["--schedule-steps", "2688"]), Recipe::default(), 672, 28_881).unwrap();
        assert_eq!(r.schedule, want(28_881));
        let r = recipe(&args(&["--schedule-steps", "2688", "--schedule-start", "5"]), Recipe::default(), 672, 28_881)
            .unwrap();
        assert_eq!(r.schedule, want(5));
        // Without --schedule-steps the length is --epochs × --epoch-steps.
        let r = recipe(&args(&["--epochs", "4"]), Recipe::default(), 672, 0).unwrap();
        assert_eq!(r.schedule, want(0));
        // A recipe flag left out keeps the stored value.
        let stored = Recipe { active_weight: 4.0, ..Recipe::default() };
        assert_eq!(recipe(&args(&["--epochs", "4"]), stored, 672, 0).unwrap().active_weight, 4.0);
    }

    /// A resumed run's `metrics.csv` of the older format: the rows past the checkpoint go,
    /// the header becomes the new one, the kept rows get empty cone fields; a second call
    /// changes nothing; the curve plots both formats.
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

    #[test]
    fn metrics_csv_of_an_older_run_gets_the_new_columns() {
        let d = std::env::temp_dir().join(format!("biseld-metrics-csv-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let csv = d.join("metrics.csv");
        let row = |e: usize| format!("{e},0.01,0.9,0.1,40.0,0.2,0.9,0.5,0.7,300.00,{}.0", 300 * e);
        std::fs::write(&csv, format!("{METRICS_HEADER_V1}\n{}\n{}\n{}\n", row(1), row(2), row(3))).unwrap();
        prepare_metrics_csv(&csv, Some(2)).unwrap();
        let want = format!("{METRICS_HEADER}\n{},,,\n{},,,\n", row(1), row(2));
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), want);
        prepare_metrics_csv(&csv, Some(2)).unwrap();
        assert_eq!(std::fs::read_to_string(&csv).unwrap(), want);
        assert_eq!(METRICS_HEADER.split(',').count(), 14);
        // A new-format row, as `metrics_row` writes it, after the old ones: the plot reads both.
        let mut text = want.clone();
        text.push_str(&format!("{},12.5,30.25,0.125\n", row(3)));
        std::fs::write(&csv, &text).unwrap();
        plot_curve(&csv, &d.join("curve.png")).unwrap();
        let png = std::fs::read(d.join("curve.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let _ = std::fs::remove_dir_all(&d);
    }
}

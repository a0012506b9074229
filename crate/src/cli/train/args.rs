//! The flags of `biseld train`, in groups (clap's `flatten`), and the run configuration and
//! recipe they give.

use std::path::PathBuf;

use anyhow::{bail, Context as _};
use biseld::model::config::{ModelConfig, PRESETS};
use biseld::model::fresh::{FreshConfig, DEFAULT_HEAD_FRACTION, DEFAULT_HEAD_VARIANTS, DEFAULT_ROOM_FRACTION};
use biseld::model::recipe::{LrSchedule, Recipe};
use biseld::model::train::TrainConfig;
use biseld::model::ModelFile;

use super::super::features::ScaleArg;
use super::files::read_state;

/// `biseld train`: the data, the run folder, the network and the device.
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
    pub backend: super::super::device::DeviceOpt,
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
    /// With --fresh: write the batches of the first --epochs × --epoch-steps steps to DIR
    /// and stop without training: `x_STEP.npy` (standardized features [batch, 8, 250, 64])
    /// and `y_STEP.npy` (ACCDOA targets [batch, 50, 36]), the data a run with the same
    /// arguments trains on (for bench/torch_parity.py).
    #[arg(long, value_name = "DIR", requires = "fresh", conflicts_with = "resume")]
    pub dump_batches: Option<PathBuf>,
    #[command(flatten)]
    pub stop: StopArgs,
    #[command(flatten)]
    pub optim: OptimArgs,
    #[command(flatten)]
    pub features: DataArgs,
    #[command(flatten)]
    pub fresh_data: FreshArgs,
}

/// When a run stops and how often it checkpoints.
#[derive(Debug, clap::Args)]
pub struct StopArgs {
    /// Maximum number of epochs.
    #[arg(long, default_value_t = 1000)]
    pub epochs: usize,
    /// Early stopping: epochs without a better validation SELD error.
    #[arg(long, default_value_t = 50)]
    pub patience: usize,
    /// Write a resumable checkpoint at least this often inside an epoch.
    #[arg(long, default_value_t = 10.0)]
    pub checkpoint_minutes: f64,
    /// Stop (after a checkpoint) once this much training time has passed in this run (this process).
    #[arg(long)]
    pub max_minutes: Option<f64>,
    /// The validation splits of --data, comma-separated, `valid` first, from `valid`,
    /// `valid-room` and `valid-recorded` (default: valid): every epoch is scored on each, and
    /// the best epoch (best.biseld, early stopping) is the one with the lowest mean SELD error
    /// over them. On --resume it changes the stored list, and the best epoch is chosen afresh
    /// from there (the scores before were of another validation).
    #[arg(long, value_delimiter = ',')]
    pub valid_splits: Option<Vec<String>>,
}

/// The splits `--valid-splits` may name (metrics.csv has a column for each).
pub const VALID_SPLITS: [&str; 3] = ["valid", "valid-room", "valid-recorded"];

/// `--valid-splits`, checked: known names, `valid` first, none twice.
pub fn valid_splits(names: &[String]) -> anyhow::Result<Vec<String>> {
    let names: Vec<String> = names.iter().map(|n| n.trim().to_string()).filter(|n| !n.is_empty()).collect();
    if let Some(n) = names.iter().find(|n| !VALID_SPLITS.contains(&n.as_str())) {
        bail!("--valid-splits: unknown split {n:?}; choose from {}", VALID_SPLITS.join(", "));
    }
    if names.first().map(String::as_str) != Some(VALID_SPLITS[0]) {
        bail!(
            "--valid-splits {}: the list starts with valid (its scores fill metrics.csv's main columns)",
            names.join(",")
        );
    }
    if (1..names.len()).any(|i| names[..i].contains(&names[i])) {
        bail!("--valid-splits {}: a split is named twice", names.join(","));
    }
    Ok(names)
}

/// The optimizer, its learning-rate schedule and the loss (a new run's recipe, stored in its
/// configuration; on `--resume` the recipe flags change the stored one from here on).
#[derive(Debug, clap::Args)]
pub struct OptimArgs {
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    pub lr: f64,
    /// Sequences (5 s each) per batch.
    #[arg(long, default_value_t = 16)]
    pub batch: usize,
    /// Seed of initialization and batch order.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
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
}

/// The features and the augmentation of a fixed training set.
#[derive(Debug, clap::Args)]
pub struct DataArgs {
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
}

/// Fresh data every step (`--fresh`) and how it is drawn.
#[derive(Debug, clap::Args)]
pub struct FreshArgs {
    /// Fresh data every step: render new 60-s files from --corpus and --hrtf on the fly
    /// (random clip, direction, gain, background and SNR, colour EQ, shift and mirror per
    /// file; docs/MODEL.md) instead of reading DIR/train. Validation stays DIR/valid (and
    /// the other splits of --valid-splits).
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
    /// With --fresh: deal each recorded (not generated) training clip this many times in its
    /// class's deck, so recorded sounds weigh more (1 … 32). A new run's default is 1; on
    /// --resume it changes the stored weight from the next step on.
    #[arg(long)]
    pub recorded_weight: Option<usize>,
    /// With --fresh: play each event's clip up to this many semitones higher or lower (and
    /// shorter or longer by the same ratio), drawn per event (0 … 6; a new run's default is
    /// 0, off); on --resume it changes the stored range from the next step on.
    #[arg(long)]
    pub pitch_semitones: Option<f32>,
}

/// Optimizer steps per fresh-data epoch unless --epoch-steps says otherwise: 672 × batch 8 =
/// 5,376 sequences, the fixed set's epoch.
pub const EPOCH_STEPS: usize = 672;

pub fn parse_range(s: &str) -> anyhow::Result<(f64, f64)> {
    let (a, b) = s.split_once(',').with_context(|| format!("--snr-range '{s}' is not MIN,MAX in dB, e.g. 0,30"))?;
    let (a, b): (f64, f64) = (a.trim().parse()?, b.trim().parse()?);
    if !(a <= b) {
        bail!("--snr-range {a},{b}: MIN must not exceed MAX");
    }
    Ok((a, b))
}

/// A run's folder and configuration, from the arguments.
pub struct RunConfig {
    pub dir: PathBuf,
    pub config: TrainConfig,
    pub resuming: bool,
    /// A resumed run was given other validation splits than it had: its best score so far
    /// is of another validation.
    pub new_validation: bool,
}

/// The run folder, its configuration and whether it is resumed, from the arguments.
pub fn run_config(a: &Args, init: Option<&ModelFile>) -> anyhow::Result<RunConfig> {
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
                lr: a.optim.lr,
                batch: a.optim.batch,
                max_epochs: a.stop.epochs,
                patience: a.stop.patience,
                seed: a.optim.seed,
                ..TrainConfig::new(model)
            };
            (o.clone(), cfg, false)
        }
        (None, None) => bail!("give --out RUN for a new run or --resume RUN to continue one"),
    };
    if resuming {
        config.max_epochs = a.stop.epochs.max(config.max_epochs.min(a.stop.epochs));
        config.patience = a.stop.patience;

        if a.fresh_data.fresh && config.fresh.is_none() {
            bail!("{} was started on a fixed training set: a resumed run keeps its data; start a new run (--init) with --fresh", run_dir.display());
        }
        resume_fresh_flags(a, &mut config, &run_dir)?;
    } else if a.fresh_data.fresh {
        config.fresh = Some(FreshConfig {
            seed: a.optim.seed,
            snr_db: {
                let (lo, hi) = parse_range(&a.features.snr_range)?;
                (lo as f32, hi as f32)
            },
            clean_fraction: a.fresh_data.clean_fraction,
            shift_fraction: a.fresh_data.shift_fraction,
            eq_db: a.fresh_data.eq_db,
            mirror: a.features.mirror,
            room_fraction: a.fresh_data.room_fraction.unwrap_or(DEFAULT_ROOM_FRACTION),
            head_fraction: a.fresh_data.head_fraction.unwrap_or(DEFAULT_HEAD_FRACTION),
            recorded_weight: a.fresh_data.recorded_weight.unwrap_or(1),
            pitch_semitones: a.fresh_data.pitch_semitones.unwrap_or(0.0),
            ..FreshConfig::default()
        });
        config.epoch_steps = Some(a.fresh_data.epoch_steps);
    }
    // A schedule given on resuming starts at the checkpoint's step unless told otherwise.
    let resume_step = match (resuming, a.optim.lr_schedule, a.optim.schedule_start) {
        (true, Some(ScheduleArg::WarmupCosine), None) => read_state(&run_dir)?.1.steps,
        _ => 0,
    };
    config.recipe = recipe(a, config.recipe, config.epoch_steps.unwrap_or(EPOCH_STEPS), resume_step)?;
    let mut new_validation = false;
    if let Some(names) = &a.stop.valid_splits {
        let names = valid_splits(names)?;
        new_validation = resuming && names != config.valid_splits;
        config.valid_splits = names;
    }
    Ok(RunConfig { dir: run_dir, config, resuming, new_validation })
}

/// The run's fresh-data settings for `flag`, or the error that a fixed training set has none.
fn fresh_of<'c>(
    config: &'c mut TrainConfig,
    run_dir: &std::path::Path,
    flag: &str,
    why: &str,
) -> anyhow::Result<&'c mut FreshConfig> {
    let dir = run_dir.display();
    config.fresh.as_mut().with_context(|| format!("{flag}: {dir} trains on a fixed training set{why}"))
}

/// On `--resume`, the fresh-data flags given change the stored settings from the next step
/// on; a run on a fixed training set has none of them, and a flag for it is an error that
/// says so.
fn resume_fresh_flags(a: &Args, config: &mut TrainConfig, run_dir: &std::path::Path) -> anyhow::Result<()> {
    let f = &a.fresh_data;
    if let Some(r) = f.room_fraction {
        fresh_of(config, run_dir, "--room-fraction", ", which has no rooms")?.room_fraction = r;
    }
    if let Some(h) = f.head_fraction {
        let fresh = fresh_of(config, run_dir, "--head-fraction", ", which has no head variations")?;
        fresh.head_fraction = h;
        if h > 0.0 && fresh.head_variants == 0 {
            fresh.head_variants = DEFAULT_HEAD_VARIANTS;
        }
    }
    if let Some(w) = f.recorded_weight {
        fresh_of(config, run_dir, "--recorded-weight", "; weigh clips with --fresh")?.recorded_weight = w;
    }
    if let Some(p) = f.pitch_semitones {
        fresh_of(config, run_dir, "--pitch-semitones", "; vary pitch with --fresh")?.pitch_semitones = p;
    }
    if let Some(fresh) = config.fresh.as_ref() {
        fresh.validate()?;
    }
    Ok(())
}

/// The learning-rate schedules of `--lr-schedule`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ScheduleArg {
    Constant,
    WarmupCosine,
}

/// `recipe` with the recipe flags that were given applied (a new run starts from the default).
pub fn recipe(a: &Args, mut recipe: Recipe, epoch_steps: usize, resume_step: u64) -> anyhow::Result<Recipe> {
    if let Some(e) = a.optim.adam_epsilon {
        recipe.adam_epsilon = e;
    }
    if let Some(w) = a.optim.weight_decay {
        recipe.weight_decay = w;
    }
    if let Some(w) = a.optim.active_weight {
        recipe.active_weight = w;
    }
    match a.optim.lr_schedule {
        None => {}
        Some(ScheduleArg::Constant) => recipe.schedule = LrSchedule::Constant,
        Some(ScheduleArg::WarmupCosine) => {
            recipe.schedule = LrSchedule::WarmupCosine {
                warmup_steps: a.optim.warmup_steps,
                total_steps: a.optim.schedule_steps.unwrap_or(a.stop.epochs as u64 * epoch_steps as u64),
                final_fraction: a.optim.final_lr_fraction,
                start_step: a.optim.schedule_start.unwrap_or(resume_step),
            }
        }
    }
    recipe.validate().map_err(|e| anyhow::anyhow!("the training recipe: {e}"))?;
    Ok(recipe)
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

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

    /// The groups change the code's paths, not the command line.
    #[test]
    fn grouped_flags_parse_as_flat_ones() {
        let a = Cli::try_parse_from([
            "biseld",
            "--data",
            "d",
            "--resume",
            "r",
            "--epochs",
            "7",
            "--lr",
            "0.5",
            "--mirror",
            "--fresh",
            "--room-fraction",
            "0.25",
            "--recorded-weight",
            "4",
            "--pitch-semitones",
            "2",
            "--max-minutes",
            "3",
        ])
        .unwrap()
        .args;
        assert_eq!((a.stop.epochs, a.stop.max_minutes, a.optim.lr), (7, Some(3.0), 0.5));
        assert!(a.features.mirror && a.fresh_data.fresh);
        assert_eq!(a.fresh_data.room_fraction, Some(0.25));
        assert_eq!(a.fresh_data.recorded_weight, Some(4));
        assert_eq!(a.fresh_data.pitch_semitones, Some(2.0));
        assert!(Cli::try_parse_from(["biseld", "--data", "d", "--resume", "r", "--dump-batches", "x"]).is_err());
    }

    #[test]
    fn valid_splits_are_checked() {
        let v = |s: &str| valid_splits(&s.split(',').map(String::from).collect::<Vec<_>>());
        assert_eq!(v("valid, valid-room,valid-recorded").unwrap(), ["valid", "valid-room", "valid-recorded"]);
        assert_eq!(v("valid").unwrap(), ["valid"]);
        for (bad, says) in [
            ("valid-room,valid", "starts with valid"),
            ("valid,test-room", "unknown split \"test-room\""),
            ("valid,valid-room,valid-room", "named twice"),
            ("", "starts with valid"),
        ] {
            let e = v(bad).unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    /// On --resume other validation splits replace the stored ones and say the best epoch is
    /// chosen afresh; the same ones, or none given, change nothing.
    #[test]
    fn other_valid_splits_on_resume_start_a_new_choice() {
        let dir = std::env::temp_dir().join(format!("biseld-valid-splits-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let config = TrainConfig::new(ModelConfig::preset("crnn").unwrap());
        std::fs::write(dir.join("config.json"), serde_json::to_vec(&config).unwrap()).unwrap();
        let resume = |extra: &[&str]| {
            let mut v = vec!["biseld", "--data", "d", "--resume", dir.to_str().unwrap()];
            v.extend_from_slice(extra);
            run_config(&Cli::try_parse_from(v).unwrap().args, None).unwrap()
        };
        let r = resume(&["--valid-splits", "valid,valid-recorded"]);
        assert!(r.resuming && r.new_validation);
        assert_eq!(r.config.valid_splits, ["valid", "valid-recorded"]);
        assert!(!resume(&["--valid-splits", "valid"]).new_validation);
        assert!(!resume(&[]).new_validation);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// On --resume the fresh-data flags change the stored settings, checked; a run on a
    /// fixed training set refuses them by name.
    #[test]
    fn fresh_flags_on_resume_change_the_stored_settings() {
        let dir = std::env::temp_dir().join(format!("biseld-fresh-flags-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |fresh: Option<FreshConfig>| {
            let config = TrainConfig { fresh, ..TrainConfig::new(ModelConfig::preset("crnn").unwrap()) };
            std::fs::write(dir.join("config.json"), serde_json::to_vec(&config).unwrap()).unwrap();
        };
        let resume = |extra: &[&str]| {
            let mut v = vec!["biseld", "--data", "d", "--resume", dir.to_str().unwrap()];
            v.extend_from_slice(extra);
            run_config(&Cli::try_parse_from(v).unwrap().args, None)
        };
        write(Some(FreshConfig { head_variants: 0, head_fraction: 0.0, ..FreshConfig::default() }));
        let r = resume(&["--pitch-semitones", "2", "--recorded-weight", "4", "--head-fraction", "0.5"]).unwrap();
        let f = r.config.fresh.unwrap();
        assert_eq!((f.pitch_semitones, f.recorded_weight, f.head_fraction), (2.0, 4, 0.5));
        assert_eq!(f.head_variants, DEFAULT_HEAD_VARIANTS, "variations made for a fraction above 0");
        let e = resume(&["--pitch-semitones", "9"]).err().unwrap();
        assert!(format!("{e:#}").contains("pitch ±9 semitones"), "{e:#}");
        write(None);
        let e = resume(&["--pitch-semitones", "2"]).err().unwrap();
        assert!(
            format!("{e:#}").contains("--pitch-semitones: ")
                && format!("{e:#}").contains("fixed training set; vary pitch"),
            "{e:#}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

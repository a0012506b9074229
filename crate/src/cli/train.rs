//! `biseld train`: trains BiSELDnet on a Binaural Set folder (docs/CONVENTIONS.md §7–§8, issue 4).
//!
//! Data: `DIR/{train,valid}/*.wav` with same-name `.csv` labels. The BTFF of every file is
//! computed once and cached as NPY under `RUN/cache/` (with the BTFF configuration beside
//! it), so epochs and resumed runs do not recompute it. Writes into `RUN/`:
//! `config.json` (the training configuration), `metrics.csv` (one row per epoch),
//! `best.biseld` (best validation SELD error) and `last.biseld` (model files), `ckpt/`
//! (weights, Adam state and progress; rewritten every epoch and at least every
//! `--checkpoint-minutes` inside an epoch) and `curve.png`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context as _};
use biseld::btff::{BtffConfig, Features};
use biseld::corpus::Split;
use biseld::labels::{self, LabelRow};
use biseld::metrics::{JointScores, MetricsConfig};
use biseld::model::config::{ModelConfig, PRESETS};
use biseld::model::fresh::{FreshBatches, FreshConfig, FreshData, Prefetch, Workspace};
use biseld::model::mirror::Mirror;
use biseld::model::train::{sequences, Checkpoint, EvalRecording, Sequence, TrainConfig, TrainState, Trainer};
use biseld::model::{ModelFile, ModelHeader, Standardization};
use biseld::rng::{SplitMix64, GAMMA};
use biseld::synth::{ClipSource as _, MemoryClips};

use super::features::ScaleArg;
use super::io::{read_audio_32k, write_atomic};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The data folder (from `biseld synth`): `train/` and `valid/` with WAV + CSV pairs.
    #[arg(long)]
    pub data: PathBuf,
    /// Network: trinity-lite, trinity-paper or crnn.
    #[arg(long, default_value = "trinity-lite")]
    pub model: String,
    /// Backend that runs the network: flex (default, pure Rust), tch (libtorch CPU), tch-cuda.
    /// One that this build lacks is an error naming its cargo feature, never a fallback.
    #[arg(long, value_enum, default_value = "flex")]
    pub device: super::device::DeviceArg,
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
    /// Stop (after a checkpoint) once this much training time has passed in this session.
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
    #[arg(long, default_value_t = 672)]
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
}

/// Where a fresh-data run reads its corpus and HRTF (`RUN/fresh.json`).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct FreshPaths {
    corpus: PathBuf,
    hrtf: PathBuf,
}

/// A labelled recording of a split.
pub struct Item {
    pub name: String,
    pub wav: PathBuf,
    pub labels: Vec<LabelRow>,
}

/// The WAV + CSV pairs of `DIR/split`, sorted by name.
pub fn list_split(data: &Path, split: &str, max: Option<usize>) -> anyhow::Result<Vec<Item>> {
    let dir = data.join(split);
    let rd = std::fs::read_dir(&dir).with_context(|| {
        format!(
            "cannot read the split folder {} (expected DIR/{split}/*.wav with .csv labels, as `biseld synth` writes)",
            dir.display()
        )
    })?;
    let mut wavs: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("wav")))
        .collect();
    wavs.sort();
    if let Some(m) = max {
        wavs.truncate(m);
    }
    let mut items = Vec::new();
    for wav in wavs {
        let csv = wav.with_extension("csv");
        let text = std::fs::read_to_string(&csv).with_context(|| {
            format!("{} has no label file {} (every WAV needs its same-name CSV)", wav.display(), csv.display())
        })?;
        let rows = labels::parse(&text).with_context(|| format!("bad labels in {}", csv.display()))?;
        let name = wav.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        items.push(Item { name, wav, labels: rows });
    }
    if items.is_empty() {
        bail!("{} holds no WAV files", dir.display());
    }
    Ok(items)
}

/// The raw BTFF of a recording, from `cache` when present there (NPY), else computed (and
/// stored there when a cache folder is given).
pub fn features_cached(item: &Item, btff: &BtffConfig, cache: Option<&Path>) -> anyhow::Result<Features> {
    let path = cache.map(|c| c.join(format!("{}.npy", item.name)));
    if let Some(p) = path.as_ref().filter(|p| p.exists()) {
        let bytes = std::fs::read(p).with_context(|| format!("cannot read {}", p.display()))?;
        let (shape, data) =
            biseld::npy::read_f32(&bytes).with_context(|| format!("bad cache file {} (delete it)", p.display()))?;
        if shape.len() == 3 && shape[0] == 8 && shape[2] == 64 {
            if let Some(f) = Features::from_raw(data) {
                return Ok(f);
            }
        }
    }
    let audio = read_audio_32k(&item.wav, None)?;
    let f = btff
        .init()
        .compute(&audio.left, &audio.right)
        .with_context(|| format!("BTFF of {} failed", item.wav.display()))?;
    if let Some(p) = path {
        write_atomic(&p, &biseld::npy::write_f32(&f.shape(), f.as_slice()))?;
    }
    Ok(f)
}

/// Prepares the cache folder for `btff`: a folder per configuration, so a changed
/// configuration never reads stale features.
fn cache_dir(run: &Path, split: &str, btff: &BtffConfig) -> anyhow::Result<PathBuf> {
    let tag = match btff.sc_scale {
        biseld::dsp::BandScale::Mel => "mel",
        biseld::dsp::BandScale::Linear => "linear",
    };
    let dir = run.join("cache").join(tag).join(split);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_atomic(&dir.join("btff.json"), &serde_json::to_vec_pretty(btff)?)?;
    Ok(dir)
}

/// Mixes a random segment of a random noise file into `item`'s audio at a random SNR and
/// returns its BTFF.
/// The BTFF of `item` with a random segment of a random background from `noise` mixed in
/// at an SNR drawn from `snr` (dB). The SNR is measured over the whole file (training
/// augmentation), or with `active_only` over the 100-ms label frames where an event is
/// active, both channels — the definition `biseld synth` uses (evaluation).
pub fn noisy_features(
    item: &Item,
    btff: &BtffConfig,
    noise: &[PathBuf],
    snr: (f64, f64),
    rng: &mut SplitMix64,
    active_only: bool,
) -> anyhow::Result<Features> {
    let audio = read_audio_32k(&item.wav, None)?;
    let npath = &noise[(rng.next_u64() % noise.len() as u64) as usize];
    let n = read_audio_32k(npath, None)?;
    let len = audio.left.len();
    let off = if n.left.len() > len { (rng.next_u64() % (n.left.len() - len) as u64) as usize } else { 0 };
    let pick = |v: &[f32], i: usize| v[(off + i) % v.len().max(1)];
    let frame = (biseld::SAMPLE_RATE / 10) as usize;
    let mut active = vec![!active_only; len.div_ceil(frame)];
    if active_only {
        for r in &item.labels {
            if let Some(a) = active.get_mut(r.frame as usize) {
                *a = true;
            }
        }
    }
    let power = |a: &[f32], b: &[f32]| {
        let (mut sum, mut cnt) = (0.0f64, 0usize);
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            if active[i / frame] {
                sum += f64::from(*x).powi(2) + f64::from(*y).powi(2);
                cnt += 2;
            }
        }
        sum / cnt.max(1) as f64
    };
    let s_pow = power(&audio.left, &audio.right);
    let nl: Vec<f32> = (0..len).map(|i| pick(&n.left, i)).collect();
    let nr: Vec<f32> = (0..len).map(|i| pick(&n.right, i)).collect();
    let n_pow = power(&nl, &nr).max(1e-24);
    let snr_db = snr.0 + (snr.1 - snr.0) * rng.unit();
    let g = (s_pow / n_pow / 10f64.powf(snr_db / 10.0)).sqrt() as f32;
    let left: Vec<f32> = audio.left.iter().zip(&nl).map(|(s, x)| s + g * x).collect();
    let right: Vec<f32> = audio.right.iter().zip(&nr).map(|(s, x)| s + g * x).collect();
    Ok(btff.init().compute(&left, &right)?)
}

/// The two-channel WAVs of a noise folder, sorted.
pub fn noise_files(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut noise: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the noise folder {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("wav")))
        .collect();
    noise.sort();
    if noise.is_empty() {
        bail!("{} holds no WAV files to use as background noise", dir.display());
    }
    Ok(noise)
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

fn read_checkpoint(run: &Path) -> anyhow::Result<Checkpoint> {
    for dir in [run.join("ckpt"), run.join("ckpt.old")] {
        if dir.join("state.json").exists() {
            let state: TrainState = serde_json::from_slice(&std::fs::read(dir.join("state.json"))?)
                .with_context(|| format!("bad {}", dir.join("state.json").display()))?;
            return Ok(Checkpoint {
                model: std::fs::read(dir.join("model.bpk"))?,
                optimizer: std::fs::read(dir.join("optim.bpk"))?,
                state,
            });
        }
    }
    bail!("{} holds no checkpoint (ckpt/state.json): start a new run with --out", run.display())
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
            ..FreshConfig::default()
        });
        config.epoch_steps = Some(a.epoch_steps);
    }
    Ok((run_dir, config, resuming))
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
                .and_then(|b| biseld::npy::read_f32(&b).ok())
                .and_then(|(_, d)| Features::from_raw(d));
            let f = match cached {
                Some(f) => f,
                None => {
                    // One generator per file, keyed by its index: a cached copy skips nothing.
                    let mut rng = SplitMix64(seed ^ 0x5EED ^ (i as u64 + 1).wrapping_mul(GAMMA));
                    let f = noisy_features(it, btff, &noise, snr, &mut rng, false)?;
                    write_atomic(&p, &biseld::npy::write_f32(&f.shape(), f.as_slice()))?;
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
    fn per_epoch(&self, batch: usize) -> usize {
        match self {
            Batches::Fixed(d) => d.len().div_ceil(batch),
            Batches::Fresh { steps, .. } => *steps,
        }
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone()).context("cannot watch for SIGTERM")?;
    }
    // The `--init` file of a new run, read once (a resumed run reads its config's below).
    let mut init = match (&a.resume, &a.init) {
        (None, Some(p)) => Some(read_init(p)?),
        _ => None,
    };
    let (run_dir, mut config, resuming) = run_config(&a, init.as_ref())?;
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

    // Training data and standardization.
    let t0 = Instant::now();
    let (mut batches, stats) = match config.fresh.clone() {
        Some(fc) => {
            let data = fresh_data(&a, &run_dir, &fc, &btff, resuming)?;
            let stats = fresh_standardization(&run_dir, &data, init.as_ref())?;
            let (d, st, batch) = (data.clone(), stats.clone(), config.batch);
            let source = Prefetch::new(move || Box::new(FreshBatches::new(d.clone(), st.clone(), batch)), 3);
            (Batches::Fresh { source, steps: config.epoch_steps.unwrap_or(672).max(1) }, stats)
        }
        None => {
            let train = fixed_training_set(&a, &run_dir, &btff, config.seed)?;
            let fitted = Standardization::fit(train.iter().map(|(f, _)| (f.as_slice(), f.frames())));
            // The weights of --init were trained on inputs standardized with its statistics: keep them.
            let stats = match &init {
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
            if resuming {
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
            (Batches::Fixed(data), stats)
        }
    };
    let valid_items = list_split(&a.data, "valid", a.max_files)?;
    let valid_cache = cache_dir(&run_dir, "valid", &btff)?;
    let mut valid = Vec::new();
    for it in &valid_items {
        let f = features_cached(it, &btff, Some(&valid_cache))?;
        let frames = f.frames();
        let mut x = f.into_vec();
        stats.apply(&mut x);
        valid.push(EvalRecording { features: x, frames, labels: it.labels.clone() });
    }
    eprintln!(
        "data ready in {:.1} s ({} validation files; cache {})",
        t0.elapsed().as_secs_f64(),
        valid.len(),
        run_dir.join("cache").display()
    );

    // The trainer.
    write_atomic(&run_dir.join("config.json"), &serde_json::to_vec_pretty(&config)?)?;
    let device = a.device.device()?;
    eprintln!("device: {}", a.device.name());
    let mut trainer = if resuming {
        let ck = read_checkpoint(&run_dir)?;
        eprintln!("resuming {} at epoch {} batch {}", run_dir.display(), ck.state.epoch + 1, ck.state.batch_in_epoch);
        Trainer::resume(config.clone(), device, &ck)?
    } else {
        let mut t = Trainer::new(config.clone(), device)?;
        if let Some(f) = &init {
            t.load_weights(&f.weights).context("--init: the file's weights do not fit its own network")?;
        }
        t
    };
    let per_epoch = batches.per_epoch(config.batch);
    let train_desc = match &batches {
        Batches::Fixed(d) => serde_json::json!(d.len()),
        Batches::Fresh { .. } => serde_json::json!("fresh"),
    };
    let header = |tr: &Trainer| {
        let mut h = ModelHeader::new(config.model.clone(), btff, stats.clone());
        h.training = serde_json::json!({
            "model": config.model.name(), "epochs": tr.state.epoch, "best_epoch": tr.state.best_epoch,
            "best_val_seld_error": tr.state.best_seld, "train_sequences": train_desc,
            "lr": config.lr, "batch": config.batch, "seed": config.seed, "training_s": tr.state.elapsed_s,
            "mirror": config.mirror.is_some() || config.fresh.as_ref().is_some_and(|f| f.mirror),
            "steps": tr.state.steps,
            "command": std::env::args().collect::<Vec<_>>().join(" "),
        });
        if let Some(fc) = &config.fresh {
            h.training["fresh"] = serde_json::to_value(fc).unwrap_or_default();
        }
        if let Some(f) = &init {
            // What the starting weights had been through (their own `training` notes).
            h.training["init"] = serde_json::json!({ "file": config.init, "training": f.header.training });
        }
        h
    };
    match &batches {
        Batches::Fixed(d) => eprintln!(
            "training {} ({} parameters) on {} sequences of 5 s{}, batch {}, lr {}, {} validation files",
            config.model.name(),
            burn::module::Module::num_params(&trainer.inference_model()),
            d.len(),
            if config.mirror.is_some() { " (half mirrored per epoch)" } else { "" },
            config.batch,
            config.lr,
            valid.len()
        ),
        Batches::Fresh { steps, .. } => eprintln!(
            "training {} ({} parameters) on fresh 5-s sequences, {steps} steps of batch {} per epoch, lr {}, {} validation files",
            config.model.name(),
            burn::module::Module::num_params(&trainer.inference_model()),
            config.batch,
            config.lr,
            valid.len()
        ),
    }
    let csv_path = run_dir.join("metrics.csv");
    prepare_metrics_csv(&csv_path, resuming.then_some(trainer.state.epoch))?;
    // Ends an epoch (epoch 0: the `--init` weights, not trained, so no loss or time): the
    // progress line, the `metrics.csv` row, `best.biseld` if it is the best so far,
    // `last.biseld` after a trained epoch, and the checkpoint.
    let end_epoch = |trainer: &Trainer, s: &JointScores, trained: Option<(f64, f64, f64)>, best: bool| {
        let (what, tail) = match trained {
            Some((loss, epoch_s, waited_s)) => (
                format!("loss {loss:.5}"),
                format!("  ({epoch_s:.0} s, {per_epoch} batches, waited {waited_s:.1} s for data)"),
            ),
            None => ("(--init weights)".to_string(), String::new()),
        };
        eprintln!(
            "epoch {:>4}  {what}  val ER {:.3} F {:.1}% LE {:.1}° LR {:.1}% SELD {:.4}{}{tail}",
            trainer.state.epoch,
            s.er,
            100.0 * s.f,
            s.le,
            100.0 * s.lr,
            s.seld_error,
            if best { " *best*" } else { "" },
        );
        let (loss, epoch_s) = match trained {
            Some((loss, epoch_s, _)) => (format!("{loss:.6}"), epoch_s),
            None => (String::new(), 0.0),
        };
        let line = format!(
            "{},{loss},{:.6},{:.6},{:.4},{:.6},{:.6},{:.6},{:.6},{epoch_s:.2},{:.1}\n",
            trainer.state.epoch, s.er, s.f, s.le, s.lr, s.sed_error, s.doa_error, s.seld_error, trainer.state.elapsed_s
        );
        use std::io::Write as _;
        std::fs::OpenOptions::new().append(true).open(&csv_path)?.write_all(line.as_bytes())?;
        let file = ModelFile::from_model(header(trainer), &trainer.inference_model())?.to_bytes();
        if best {
            write_atomic(&run_dir.join("best.biseld"), &file)?;
        }
        if trained.is_some() {
            write_atomic(&run_dir.join("last.biseld"), &file)?;
        }
        write_checkpoint(&run_dir, &trainer.checkpoint()?)?;
        let _ = plot_curve(&csv_path, &run_dir.join("curve.png"));
        anyhow::Ok(())
    };
    if init.is_some() && !resuming {
        // Epoch 0: the starting weights, so the first epochs are judged against them.
        let s = trainer.evaluate(&valid, MetricsConfig::default()).joint;
        let best = trainer.record_validation(s.seld_error);
        end_epoch(&trainer, &s, None, best)?;
    }
    let ck_every = a.checkpoint_minutes.max(0.1) * 60.0;
    let mut last_ck = Instant::now();
    let mut session_start_elapsed = trainer.state.elapsed_s;
    while !trainer.should_stop() {
        let e0 = Instant::now();
        let first_batch = trainer.state.batch_in_epoch;
        let mut ck_err = None;
        let base = session_start_elapsed;
        let sess = Instant::now();
        let waited0 = match &batches {
            Batches::Fresh { source, .. } => source.waited_s,
            Batches::Fixed(_) => 0.0,
        };
        // Checkpoints inside an epoch: every --checkpoint-minutes, and at once on SIGTERM/SIGINT
        // (then the process ends: resume with --resume RUN).
        let mut after_batch = |t: &Trainer, done: usize, total: usize| {
            if done.is_multiple_of(50) {
                eprintln!(
                    "  batch {done}/{total}  mean loss {:.5}  {:.2} s per batch",
                    t.state.loss_sum / done as f64,
                    e0.elapsed().as_secs_f64() / (done - first_batch).max(1) as f64
                );
            }
            let signalled = stop.load(Ordering::Relaxed);
            if (last_ck.elapsed().as_secs_f64() >= ck_every && done < total) || signalled {
                let written = t.checkpoint().map_err(|e| e.to_string()).and_then(|mut ck| {
                    ck.state.elapsed_s = base + sess.elapsed().as_secs_f64();
                    write_checkpoint(&run_dir, &ck).map_err(|e| e.to_string())
                });
                match written {
                    Ok(()) => eprintln!("  checkpoint at batch {done}/{total}"),
                    Err(e) => ck_err = Some(e),
                }
                last_ck = Instant::now();
                if signalled && ck_err.is_none() {
                    eprintln!("stopped by a signal after the checkpoint; continue with --resume {}", run_dir.display());
                    std::process::exit(0);
                }
            }
        };
        let loss = match &mut batches {
            Batches::Fixed(data) => trainer.run_epoch(data, &mut after_batch)?,
            Batches::Fresh { source, steps } => trainer.run_steps(source, *steps, &mut after_batch)?,
        };
        if let Some(e) = ck_err {
            bail!("writing the checkpoint failed: {e}");
        }
        let waited = match &batches {
            Batches::Fresh { source, .. } => source.waited_s - waited0,
            Batches::Fixed(_) => 0.0,
        };
        trainer.state.elapsed_s = base + sess.elapsed().as_secs_f64();
        session_start_elapsed = trainer.state.elapsed_s;
        let s = trainer.evaluate(&valid, MetricsConfig::default()).joint;
        let best = trainer.record_validation(s.seld_error);
        end_epoch(&trainer, &s, Some((loss, e0.elapsed().as_secs_f64(), waited)), best)?;
        last_ck = Instant::now();
        if a.max_minutes.is_some_and(|m| started.elapsed().as_secs_f64() >= m * 60.0) {
            eprintln!("--max-minutes reached: stopping; continue with --resume {}", run_dir.display());
            return Ok(());
        }
    }
    eprintln!(
        "done: best validation SELD error {:.4} at epoch {} ({} epochs, {:.1} min of training); model {}",
        trainer.state.best_seld,
        trainer.state.best_epoch,
        trainer.state.epoch,
        trainer.state.elapsed_s / 60.0,
        run_dir.join("best.biseld").display()
    );
    Ok(())
}

/// Creates `metrics.csv` with its header, or, for a run resumed after `done` epochs, drops
/// rows its checkpoint does not cover (a run killed between appending an epoch's row and
/// writing that epoch's checkpoint redoes the epoch), so no epoch is listed twice.
fn prepare_metrics_csv(csv_path: &Path, done: Option<usize>) -> anyhow::Result<()> {
    if let (Some(done), true) = (done, csv_path.exists()) {
        let text = std::fs::read_to_string(csv_path)?;
        let kept: String = text
            .lines()
            .enumerate()
            .filter(|(i, l)| {
                *i == 0 || l.split(',').next().and_then(|e| e.parse::<usize>().ok()).is_some_and(|e| e <= done)
            })
            .map(|(_, l)| format!("{l}\n"))
            .collect();
        if kept != text {
            write_atomic(csv_path, kept.as_bytes())?;
        }
    }
    if !csv_path.exists() {
        std::fs::write(
            csv_path,
            "epoch,train_loss,ER20,F20,LE_CD,LR_CD,SED_error,DOA_error,SELD_error,epoch_s,total_s\n",
        )?;
    }
    Ok(())
}

/// The `--init` model file, parsed (not built: its weights go into the trainer).
fn read_init(path: &Path) -> anyhow::Result<ModelFile> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read the --init model file {}", path.display()))?;
    ModelFile::from_bytes(&bytes)
        .with_context(|| format!("--init: {} is not a usable BiSELD model file", path.display()))
}

/// Training curve: train loss and validation SELD error per epoch.
fn plot_curve(csv: &Path, png: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let text = std::fs::read_to_string(csv)?;
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        // Positional: an `--init` run's epoch 0 has no train loss (an empty field → NaN).
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        .filter(|r: &Vec<f64>| r.len() >= 9 && r[0].is_finite() && r[8].is_finite())
        .collect();
    if rows.is_empty() {
        return Ok(());
    }
    let (w, h) = (900u32, 420u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    // Text needs a registered font: the one bundled for the BTFF figures.
    let _ =
        plotters::style::register_font("sans-serif", FontStyle::Normal, include_bytes!("../../assets/DejaVuSans.ttf"));
    let draw = |buf: &mut [u8]| -> Result<(), String> {
        let root = BitMapBackend::with_buffer(buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let max_e = rows.last().map_or(1.0, |r| r[0]).max(1.0);
        let l0 = rows.iter().map(|r| r[1]).find(|l| l.is_finite()).unwrap_or(1.0).max(1e-12);
        let max_y =
            rows.iter().flat_map(|r| [r[1] / l0, r[8]]).filter(|v| v.is_finite()).fold(0.0f64, f64::max).max(1e-3)
                * 1.05;
        let mut chart = ChartBuilder::on(&root)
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
        chart
            .draw_series(LineSeries::new(rows.iter().map(|r| (r[0], r[8])), &RGBColor(230, 120, 0)))
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
        Ok(())
    };
    draw(&mut buf).map_err(|e| anyhow::anyhow!("plotting the training curve failed: {e}"))?;
    write_atomic(png, &super::plot::encode_png(buf, w, h)?)
}

//! The data of a training run: the fixed training set (cached features, noisy copies) or
//! the fresh-data source in its prefetch thread, the standardization, the validation set,
//! and `--dump-batches`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context as _};
use biseld::data::corpus::Split;
use biseld::data::labels::LabelRow;
use biseld::data::synth::{ClipSource as _, MemoryClips};
use biseld::features::btff::{BtffConfig, Features};
use biseld::model::batch::{sequences, Batches, EvalRecording, Prefetch, Sequence};
use biseld::model::fit::EvalSet;
use biseld::model::fresh::{FreshBatches, FreshConfig, FreshData, Workspace};
use biseld::model::mirror::Mirror;
use biseld::model::train::TrainConfig;
use biseld::model::{ModelFile, Standardization};
use biseld::rng::{SplitMix64, GAMMA};

use super::super::dataset::{cache_dir, features_cached, list_split, noise_files, noisy_features};
use super::super::io::write_atomic;
use super::args::{Args, EPOCH_STEPS};
use super::Setup;

/// Where a fresh-data run reads its corpus and HRTF (`RUN/fresh.json`).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct FreshPaths {
    corpus: PathBuf,
    hrtf: PathBuf,
}

/// The fixed training set: cached features of DIR/train, plus one noisy copy of each file
/// with --noise-dir. Returns the raw features with their labels.
pub fn fixed_training_set(
    a: &Args,
    run_dir: &Path,
    btff: &BtffConfig,
    seed: u64,
) -> anyhow::Result<Vec<(Features, Vec<LabelRow>)>> {
    let train_items = list_split(&a.data, "train", a.features.max_files)?;
    let train_cache = cache_dir(run_dir, "train", btff)?;
    let mut out = Vec::new();
    for (i, it) in train_items.iter().enumerate() {
        out.push((features_cached(it, btff, Some(&train_cache))?, it.labels.clone()));
        if (i + 1) % 20 == 0 {
            eprintln!("features: train {}/{}", i + 1, train_items.len());
        }
    }
    if let Some(nd) = &a.features.noise_dir {
        let snr = super::args::parse_range(&a.features.snr_range)?;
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
pub fn fresh_data(
    a: &Args,
    run_dir: &Path,
    cfg: &FreshConfig,
    btff: &BtffConfig,
    resuming: bool,
) -> anyhow::Result<Arc<FreshData>> {
    let saved = run_dir.join("fresh.json");
    let paths = match (&a.fresh_data.corpus, &a.fresh_data.hrtf) {
        (Some(c), Some(h)) => FreshPaths { corpus: c.clone(), hrtf: h.clone() },
        _ if resuming && saved.exists() => {
            let mut p: FreshPaths =
                serde_json::from_slice(&std::fs::read(&saved)?).with_context(|| format!("bad {}", saved.display()))?;
            p.corpus = a.fresh_data.corpus.clone().unwrap_or(p.corpus);
            p.hrtf = a.fresh_data.hrtf.clone().unwrap_or(p.hrtf);
            p
        }
        _ => bail!(
            "--fresh needs --corpus DIR (from `biseld corpus build`) and --hrtf FILE (e.g. public/hrtf/mit_kemar.hrir)"
        ),
    };
    write_atomic(&saved, &serde_json::to_vec_pretty(&paths)?)?;
    let t0 = Instant::now();
    let (corpus, _) = super::super::synth::load_corpus(&paths.corpus)?;
    let hrtf_bytes =
        std::fs::read(&paths.hrtf).with_context(|| format!("cannot read the HRTF file {}", paths.hrtf.display()))?;
    let hrtf = biseld::hrtf::format::from_bytes(&hrtf_bytes)
        .with_context(|| format!("cannot use {} as an HRIR set", paths.hrtf.display()))?;
    let files = super::super::synth::FileClips { dir: paths.corpus.clone() };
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
pub fn fresh_standardization(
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

/// `--dump-batches`: the first `epochs` epochs' batches of a fresh-data run as NPY files.
pub fn dump_batches(batches: &mut Batches, config: &TrainConfig, epochs: usize, dir: &Path) -> anyhow::Result<()> {
    let Batches::Source { source, steps } = batches else { bail!("--dump-batches needs --fresh") };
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

/// The training data and the standardization statistics: fresh batches drawn ahead, or the
/// fixed set's sequences (standardized with the `--init` file's statistics or its own, and
/// the mirror augmentation set up).
pub fn training_data(a: &Args, setup: &mut Setup) -> anyhow::Result<(Batches, Standardization)> {
    let Setup { run_dir, config, resuming, init, btff, .. } = setup;
    if let Some(fc) = config.fresh.clone() {
        let data = fresh_data(a, run_dir, &fc, btff, *resuming)?;
        let stats = fresh_standardization(run_dir, &data, init.as_ref())?;
        let (st, batch) = (stats.clone(), config.batch);
        let source = Prefetch::new(move || Box::new(FreshBatches::new(data.clone(), st.clone(), batch)), 3);
        return Ok((
            Batches::Source { source: Box::new(source), steps: config.epoch_steps.unwrap_or(EPOCH_STEPS).max(1) },
            stats,
        ));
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
        if a.features.mirror && config.mirror.is_none() {
            bail!("{} was started without --mirror: a resumed run keeps its augmentation; start a new run (--init) to add it", run_dir.display());
        }
    } else if a.features.mirror {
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

/// The standardized features of each validation split DIR/SPLIT of the run's configuration
/// (cached under RUN/cache).
pub fn validation_sets(
    a: &Args,
    run_dir: &Path,
    splits: &[String],
    btff: &BtffConfig,
    stats: &Standardization,
) -> anyhow::Result<Vec<EvalSet>> {
    let mut sets = Vec::new();
    for split in splits {
        let cache = cache_dir(run_dir, split, btff)?;
        let mut recordings = Vec::new();
        for it in &list_split(&a.data, split, a.features.max_files)? {
            let f = features_cached(it, btff, Some(&cache))?;
            let frames = f.frames();
            let mut x = f.into_vec();
            stats.apply(&mut x);
            recordings.push(EvalRecording { features: x, frames, labels: it.labels.clone() });
        }
        sets.push(EvalSet { name: split.clone(), recordings });
    }
    Ok(sets)
}

//! The labelled recordings of a Binaural Set split and their features, as `biseld train`,
//! `biseld eval` and `biseld tune-threshold` read them: the WAV + CSV pairs of `DIR/split`,
//! their BTFF (cached as NPY), and the noise-mixed copies of the noise augmentation and of
//! `biseld eval --noise-dir`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _};
use biseld::data::labels::{self, LabelRow};
use biseld::features::btff::{BtffConfig, Features};
use biseld::rng::SplitMix64;

use super::io::{read_audio_32k, write_atomic};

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
        let (shape, data) = biseld::data::npy::read_f32(&bytes)
            .with_context(|| format!("bad cache file {} (delete it)", p.display()))?;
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
        write_atomic(&p, &biseld::data::npy::write_f32(&f.shape(), f.as_slice()))?;
    }
    Ok(f)
}

/// Prepares the cache folder for `btff`: a folder per configuration, so a changed
/// configuration never reads stale features.
pub fn cache_dir(run: &Path, split: &str, btff: &BtffConfig) -> anyhow::Result<PathBuf> {
    let tag = match btff.sc_scale {
        biseld::dsp::BandScale::Mel => "mel",
        biseld::dsp::BandScale::Linear => "linear",
    };
    let dir = run.join("cache").join(tag).join(split);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_atomic(&dir.join("btff.json"), &serde_json::to_vec_pretty(btff)?)?;
    Ok(dir)
}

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

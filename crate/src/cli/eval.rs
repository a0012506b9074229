//! `biseld eval`: scores a model file on a split of a Binaural Set folder
//! (docs/CONVENTIONS.md §9).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use biseld::metrics::{Averaging, MetricsConfig, Scores, SeldAccumulator};
use biseld::pipeline::chunk::ChunkConfig;

use super::io::{load_model, write_atomic, DecodeArgs};
use biseld::rng::{SplitMix64, GAMMA};

use super::dataset::{features_cached, list_split, noise_files, noisy_features};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Model file (from `biseld train`, e.g. RUN/best.biseld).
    #[arg(long)]
    pub model: PathBuf,
    // `--device` (cli/device.rs).
    #[command(flatten)]
    pub backend: super::device::DeviceOpt,
    /// Data folder with the split sub-folders (WAV + CSV pairs).
    #[arg(long)]
    pub data: PathBuf,
    /// Split folder to score: test, test-h, test-v, valid, train, …
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Also write the scores as JSON (top-level keys ER20, F20, LE_CD, LR_CD, SED_error,
    /// DOA_error, SELD_error, front_back_confusion, cone: the lateral/polar split).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Window hop in feature frames (250 = no overlap; smaller overlaps and averages).
    #[arg(long, default_value_t = 250)]
    pub hop: usize,
    /// Average the joint metrics per class (macro) instead of pooling (micro, thesis).
    #[arg(long)]
    pub macro_average: bool,
    /// Use at most this many files.
    #[arg(long)]
    pub max_files: Option<usize>,
    /// Score under noise: mix a random segment of a background from --noise-dir into every
    /// file at this SNR (dB over the frames where events are active, both channels — the
    /// definition of `biseld synth --snr`). Seeded by --seed and the file's position.
    #[arg(long, allow_hyphen_values = true, requires = "noise_dir")]
    pub snr: Option<f64>,
    /// Folder of two-channel background WAVs for --snr (e.g. CORPUS/background/test).
    #[arg(long)]
    pub noise_dir: Option<PathBuf>,
    /// Score live inference instead of offline: a sliding window of WINDOW feature frames,
    /// run every HOP frames, keeping only the newest HOP/5 output frames (what the
    /// microphone view reports; no future context). E.g. `--live 100,5`.
    #[arg(long, value_name = "WINDOW,HOP")]
    pub live: Option<String>,
    #[command(flatten)]
    pub decode: DecodeArgs,
    /// Seed of the noise segments chosen with --snr.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let mut pred = load_model(&a.model, a.backend.device)?;
    let items = list_split(&a.data, &a.split, a.max_files)?;
    let threshold = a.decode.apply(&mut pred);
    let chunk = ChunkConfig::default().with_hop_frames(a.hop);
    chunk.validate()?;
    let averaging = if a.macro_average { Averaging::Macro } else { Averaging::Micro };
    let mut acc = SeldAccumulator::new(MetricsConfig { averaging, ..Default::default() });
    let btff = pred.btff_config();
    let t0 = Instant::now();
    let live = a.live.as_deref().map(parse_live).transpose()?;
    let noise = match &a.noise_dir {
        Some(d) => noise_files(d)?,
        None => Vec::new(),
    };
    for (i, it) in items.iter().enumerate() {
        let f = match a.snr {
            Some(snr) => {
                let mut rng = SplitMix64(a.seed ^ (i as u64).wrapping_mul(GAMMA));
                noisy_features(it, &btff, &noise, (snr, snr), &mut rng, true)?
            }
            None => features_cached(it, &btff, None)?,
        };
        let rows = match live {
            Some(c) => {
                let out = biseld::pipeline::live::simulate(&f, c, |w, len| pred.forward_raw_window(w, len))
                    .map_err(anyhow::Error::msg)
                    .with_context(|| format!("live inference on {} failed", it.wav.display()))?;
                biseld::pipeline::accdoa::decode(&out, 0, threshold)
            }
            None => pred
                .predict(&f, &chunk, threshold)
                .with_context(|| format!("inference on {} failed", it.wav.display()))?,
        };
        acc.add(&it.labels, &rows, Some(f.frames().div_ceil(biseld::pipeline::accdoa::FRAMES_PER_OUTPUT) as u32));
    }
    let s = acc.scores();
    let j = s.joint;
    println!(
        "{} on {}/{} ({} files, {:.1} s)",
        a.model.display(),
        a.data.display(),
        a.split,
        items.len(),
        t0.elapsed().as_secs_f64()
    );
    if pred.mirror_average() {
        println!("mirror-averaged: each prediction averaged with the mirrored prediction for the ears swapped");
    }
    if let Some(c) = live {
        println!("live: window {} frames, hop {} frames, newest outputs only", c.window, c.hop_frames);
    }
    if let Some(snr) = a.snr {
        let dir = a.noise_dir.as_ref().map_or(String::new(), |d| d.display().to_string());
        println!("noise: backgrounds of {dir} at {snr} dB SNR over the active frames");
    }
    print_scores(&s, acc.config().polar_lateral_limit);
    if let Some(path) = a.json {
        let v = serde_json::json!({
            "ER20": j.er, "F20": j.f, "LE_CD": j.le, "LR_CD": j.lr,
            "SED_error": j.sed_error, "DOA_error": j.doa_error, "SELD_error": j.seld_error,
            "front_back_confusion": s.front_back_confusion,
            "front_back_pairs": s.front_back_pairs, "cone": s.cone,
            "segment_sed": s.sed, "framewise_doa": s.doa, "counts": s.counts,
            "split": a.split, "files": items.len(), "averaging": averaging,
            "model": a.model.display().to_string(), "threshold": threshold, "hop": a.hop,
            "snr_db": a.snr, "live": live, "mirror_average": pred.mirror_average(), "noise_dir": a.noise_dir.as_ref().map(|d| d.display().to_string()), "seed": a.seed,
        });
        write_atomic(&path, &serde_json::to_vec_pretty(&v)?)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

/// `--live WINDOW,HOP`.
fn parse_live(s: &str) -> anyhow::Result<biseld::pipeline::live::LiveConfig> {
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--live {s}: give WINDOW,HOP in feature frames, e.g. 100,5"))?;
    let [window, hop] = v[..] else { anyhow::bail!("--live {s}: give exactly WINDOW,HOP") };
    let c = biseld::pipeline::live::LiveConfig { window, hop_frames: hop };
    c.validate().map_err(anyhow::Error::msg)?;
    Ok(c)
}

/// The scores as a Markdown table row and the lines of the other views.
fn print_scores(s: &Scores, polar_lateral_limit: f64) {
    let j = &s.joint;
    println!("| ER20 | F20 (%) | SED err | LE_CD (°) | LR_CD (%) | DOA err | SELD err |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| {:.3} | {:.1} | {:.3} | {:.1} | {:.1} | {:.3} | {:.3} |",
        j.er,
        100.0 * j.f,
        j.sed_error,
        j.le,
        100.0 * j.lr,
        j.doa_error,
        j.seld_error
    );
    println!(
        "location-unaware segment SED: ER {:.3}, F {:.1} %; frame-wise DOA: LE {:.1}°, LR {:.1} %",
        s.sed.er,
        100.0 * s.sed.f,
        s.doa.le,
        100.0 * s.doa.lr
    );
    match s.front_back_confusion {
        Some(r) => println!(
            "front/back confusion: {:.1} % of {} frame pairs (references > 10° from ±90°)",
            100.0 * r,
            s.front_back_pairs
        ),
        None => println!("front/back confusion: no qualifying frame pairs"),
    }
    let c = &s.cone;
    println!(
        "cone of confusion ({} same-class frame pairs): lateral error {:.1}° (estimates {:+.1}° towards the ears), polar error {} (references within {}° of the median plane)",
        c.pairs,
        c.lateral_error,
        c.lateral_outward,
        c.polar_error.map_or_else(|| "– (no such pair)".to_string(), |e| format!("{e:.1}° over {} pairs", c.polar_pairs)),
        polar_lateral_limit,
    );
}

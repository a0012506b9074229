//! `biseld tune-threshold`: chooses the ACCDOA activity threshold on validation splits
//! (lowest mean SELD error over a grid), and whether predictions are mirror-averaged (each
//! averaged with the mirror image of the prediction for the ears swapped; `--mirror-average`
//! limits the choice), and stores both in a copy of the model file, where `biseld eval`,
//! `biseld infer` and the browser read them.

use std::path::PathBuf;

use anyhow::Context as _;
use biseld::metrics::{MetricsConfig, SeldAccumulator};
use biseld::model::ModelFile;
use biseld::pipeline::chunk::ChunkConfig;

use super::dataset::{features_cached, list_split, Item};
use super::io::{load_model, write_atomic};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Model file.
    #[arg(long)]
    pub model: PathBuf,
    // `--device` (cli/device.rs).
    #[command(flatten)]
    pub backend: super::device::DeviceOpt,
    /// Data folder; the splits below are scored for every threshold.
    #[arg(long)]
    pub data: PathBuf,
    /// The split(s) to choose on, comma-separated (never a test split): with several, the
    /// threshold with the lowest mean of their SELD errors wins, e.g.
    /// `valid,valid-room,valid-recorded` (the mixed validation the card ships on).
    #[arg(long, default_value = "valid", value_delimiter = ',')]
    pub split: Vec<String>,
    /// Thresholds to try, comma-separated.
    #[arg(long, default_value = "0.2,0.25,0.3,0.35,0.4,0.45,0.5,0.55,0.6")]
    pub grid: String,
    /// Where to write the model with the chosen threshold (may equal --model).
    #[arg(long)]
    pub out: PathBuf,
    /// Only this mirror-averaging setting (default: try both, keep the better).
    #[arg(long, value_name = "true|false")]
    pub mirror_average: Option<bool>,
}

/// The choice: its mean SELD error over the splits, each split's, threshold, mirror averaging.
struct Choice {
    mean: f64,
    per_split: Vec<f64>,
    threshold: f32,
    mirror: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let splits: Vec<String> = a.split.iter().map(|s| s.trim().to_string()).filter(|s| !s.is_empty()).collect();
    if splits.is_empty() {
        anyhow::bail!("--split: name a validation split, e.g. valid");
    }
    if let Some(t) = splits.iter().find(|s| s.starts_with("test")) {
        anyhow::bail!("--split {t}: choose the threshold on validation splits, not on a test split");
    }
    let mut pred = load_model(&a.model, a.backend.device)?;
    let grid: Vec<f32> = a
        .grid
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("--grid {}: give numbers like 0.3,0.4,0.5", a.grid))?;
    let chunk = ChunkConfig::default();
    // [split] → its items and their features.
    let mut sets: Vec<(Vec<Item>, Vec<_>)> = Vec::new();
    for s in &splits {
        let items = list_split(&a.data, s, None)?;
        let feats = items.iter().map(|it| features_cached(it, &pred.btff_config(), None)).collect::<Result<_, _>>()?;
        sets.push((items, feats));
    }
    let modes: Vec<bool> = match a.mirror_average {
        Some(on) => vec![on],
        None => vec![false, true],
    };
    let several = splits.len() > 1;
    let mut best: Option<Choice> = None;
    let per_split_cols: String =
        if several { splits.iter().map(|s| format!(" {s} |")).collect() } else { String::new() };
    println!(
        "| mirror-averaged | threshold | ER20 | F20 (%) | LE_CD (°) | LR_CD (%) | SELD err |{per_split_cols}{}",
        if several { " mean |" } else { "" }
    );
    println!("|---|---|---|---|---|---|---|{}", "---|".repeat(if several { splits.len() + 1 } else { 0 }));
    for &mirror in &modes {
        pred.set_mirror_average(mirror);
        // [split] → [file] → (outputs, output frames)
        let mut outputs = Vec::new();
        for (_, feats) in &sets {
            let mut o = Vec::new();
            for f in feats {
                o.push((
                    pred.outputs(f, &chunk)?,
                    f.frames().div_ceil(biseld::pipeline::accdoa::FRAMES_PER_OUTPUT) as u32,
                ));
            }
            outputs.push(o);
        }
        for &t in &grid {
            let mut scores = Vec::new();
            for ((items, _), outs) in sets.iter().zip(&outputs) {
                let mut acc = SeldAccumulator::new(MetricsConfig::default());
                for (it, (out, n)) in items.iter().zip(outs) {
                    acc.add(&it.labels, &biseld::pipeline::accdoa::decode(out, 0, t), Some(*n));
                }
                scores.push(acc.scores().joint);
            }
            let per_split: Vec<f64> = scores.iter().map(|j| j.seld_error).collect();
            let mean = per_split.iter().sum::<f64>() / per_split.len() as f64;
            // The metric columns are the first split's.
            let j = &scores[0];
            let cols: String = if several {
                per_split.iter().map(|e| format!(" {e:.4} |")).chain([format!(" {mean:.4} |")]).collect()
            } else {
                String::new()
            };
            println!(
                "| {} | {t:.2} | {:.3} | {:.1} | {:.1} | {:.1} | {:.4} |{cols}",
                if mirror { "yes" } else { "no" },
                j.er,
                100.0 * j.f,
                j.le,
                100.0 * j.lr,
                j.seld_error
            );
            if best.as_ref().is_none_or(|b| mean < b.mean) {
                best = Some(Choice { mean, per_split, threshold: t, mirror });
            }
        }
    }
    let best = best.context("--grid: give at least one threshold")?;
    let mut file: ModelFile = pred.file.clone();
    note_choice(&mut file, &best, &splits, &format!("{:?} × mirror averaging {modes:?}", grid), &a.data);
    write_atomic(&a.out, &file.to_bytes())?;
    let each: Vec<String> = splits.iter().zip(&best.per_split).map(|(s, e)| format!("{s} {e:.4}")).collect();
    println!(
        "chosen threshold {:.2}, mirror averaging {} (validation SELD error {}{}); wrote {}",
        best.threshold,
        if best.mirror { "on" } else { "off" },
        each.join(", "),
        if several { format!(", mean {:.4}", best.mean) } else { String::new() },
        a.out.display()
    );
    Ok(())
}

/// Writes the choice into the header's training notes: the threshold and mirror averaging
/// the readers use, and the validation scores behind them.
fn note_choice(file: &mut ModelFile, best: &Choice, splits: &[String], searched: &str, data: &std::path::Path) {
    if !file.header.training.is_object() {
        file.header.training = serde_json::json!({});
    }
    let t = &mut file.header.training;
    t["threshold"] = serde_json::json!(best.threshold);
    t["mirror_average"] = serde_json::json!(best.mirror);
    // The page's figure: the first split's (the anechoic `valid`, comparable to the thesis's).
    t["tuned_val_seld_error"] = serde_json::json!(best.per_split[0]);
    let by_split: serde_json::Map<String, serde_json::Value> =
        splits.iter().zip(&best.per_split).map(|(s, e)| (s.clone(), serde_json::json!(e))).collect();
    t["tuned_val_by_split"] = serde_json::Value::Object(by_split);
    t["tuned_val_mean_seld_error"] = serde_json::json!(best.mean);
    t["threshold_chosen_on"] = serde_json::json!(format!(
        "{} split(s) of {}, lowest mean SELD error over {searched}",
        splits.join(" + "),
        data.display(),
    ));
    t["threshold_command"] = serde_json::json!(std::env::args().collect::<Vec<_>>().join(" "));
}

/// `biseld half`: the model with float16 weights (a smaller download for the browser).
#[derive(Debug, clap::Args)]
pub struct HalfArgs {
    /// Model file (float32 weights).
    #[arg(long)]
    pub model: PathBuf,
    /// Where to write the float16 copy (the header, threshold included, is kept).
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run_half(a: HalfArgs) -> anyhow::Result<()> {
    let pred = load_model(&a.model, super::device::DeviceArg::Flex)?;
    let half = pred.file.to_f16(&burn::tensor::Device::flex()).context("cannot convert the weights to float16")?;
    let bytes = half.to_bytes();
    write_atomic(&a.out, &bytes)?;
    eprintln!(
        "{} → {}: {} → {} bytes (weights float16; they load as float32)",
        a.model.display(),
        a.out.display(),
        pred.file.to_bytes().len(),
        bytes.len()
    );
    Ok(())
}

/// `biseld conditions`: the scores outside the lab in the model file's header.
#[derive(Debug, clap::Args)]
pub struct ConditionsArgs {
    /// Model file.
    #[arg(long)]
    pub model: PathBuf,
    /// The folder `scripts/eval_conditions.sh` wrote (NAME.SPLIT.CONDITION.json files).
    #[arg(long)]
    pub scores: PathBuf,
    /// The NAME of the model's files in --scores.
    #[arg(long)]
    pub name: String,
    /// Where to write the annotated copy (may be --model itself).
    #[arg(long)]
    pub out: PathBuf,
}

/// One score file of `scripts/eval_conditions.sh`: (split, condition, SELD error, F20).
fn condition_scores(a: &ConditionsArgs) -> anyhow::Result<Vec<(String, String, f64, f64)>> {
    let mut out = Vec::new();
    let dir = std::fs::read_dir(&a.scores).with_context(|| format!("cannot read the folder {}", a.scores.display()))?;
    for e in dir.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(stem) = file.strip_suffix(".json") else { continue };
        let parts: Vec<&str> = stem.splitn(3, '.').collect();
        let [name, split, cond] = parts[..] else { continue };
        if name != a.name {
            continue;
        }
        let j: serde_json::Value = serde_json::from_slice(&std::fs::read(e.path())?)
            .with_context(|| format!("{} is not a score file of `biseld eval --json`", e.path().display()))?;
        let (Some(seld), Some(f20)) = (j["SELD_error"].as_f64(), j["F20"].as_f64()) else {
            anyhow::bail!("{} has no SELD_error / F20: write it with `biseld eval --json`", e.path().display());
        };
        out.push((split.to_string(), cond.to_string(), seld, f20));
    }
    Ok(out)
}

pub fn run_conditions(a: ConditionsArgs) -> anyhow::Result<()> {
    let bytes = std::fs::read(&a.model).with_context(|| format!("cannot read {}", a.model.display()))?;
    let mut file =
        ModelFile::from_bytes(&bytes).with_context(|| format!("{} is not a model file", a.model.display()))?;
    let scores = condition_scores(&a)?;
    let find = |split: &str| scores.iter().find(|s| s.0 == split && s.1 == "clean");
    let (Some(room), Some(recorded), Some(control)) = (find("test-room"), find("test-recorded"), find("test")) else {
        anyhow::bail!(
            "{} lacks {}.test.clean.json, {}.test-room.clean.json or {}.test-recorded.clean.json: run scripts/eval_conditions.sh first",
            a.scores.display(),
            a.name,
            a.name,
            a.name
        );
    };
    let plain = ["clean", "snr20", "snr0", "live"];
    let heads: Vec<_> = scores.iter().filter(|s| !plain.contains(&s.1.as_str())).collect();
    let seld: Vec<f64> = heads.iter().map(|s| s.2).collect();
    let (lo, hi) = seld.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
    if !file.header.training.is_object() {
        file.header.training = serde_json::json!({});
    }
    file.header.training["conditions"] = serde_json::json!({
        "test_seld_error": control.2,
        "room_seld_error": room.2, "room_f20": room.3,
        "recorded_seld_error": recorded.2, "recorded_f20": recorded.3,
        "heads": heads.len(),
        "heads_seld_error": if heads.is_empty() { serde_json::Value::Null } else { serde_json::json!([lo, hi]) },
        "measured_by": "scripts/eval_conditions.sh (docs/CONDITIONS.md)",
    });
    write_atomic(&a.out, &file.to_bytes())?;
    println!(
        "test {:.3}, room {:.3}, recorded {:.3}, {} heads {lo:.3}–{hi:.3}: wrote {}",
        control.2,
        room.2,
        recorded.2,
        heads.len(),
        a.out.display()
    );
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::cli::synth::tests::{args as synth_args, write_corpus};

    #[test]
    fn several_splits_are_chosen_on_together() {
        let root = std::env::temp_dir().join(format!("biseld-tune-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let (corpus, data) = (root.join("corpus"), root.join("set"));
        write_corpus(&corpus);
        let mut s = synth_args(&corpus, &data, 3);
        s.splits = vec!["valid".into(), "valid-room".into()];
        crate::cli::synth::run(s).unwrap();
        let model = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/biseld.biseld");
        let tune = |split: &[&str], out: &str| {
            run(Args {
                model: model.clone(),
                backend: super::super::device::DeviceOpt { device: Default::default() },
                data: data.clone(),
                split: split.iter().map(|s| s.to_string()).collect(),
                grid: "0.3,0.5,0.7".into(),
                out: root.join(out),
                mirror_average: Some(false),
            })
            .map(|()| ModelFile::from_bytes(&std::fs::read(root.join(out)).unwrap()).unwrap().header.training)
        };
        let both = tune(&["valid", "valid-room"], "both.biseld").unwrap();
        let by = &both["tuned_val_by_split"];
        let (v, r) = (by["valid"].as_f64().unwrap(), by["valid-room"].as_f64().unwrap());
        assert!(v.is_finite() && r.is_finite() && v != r, "{by}");
        assert_eq!(both["tuned_val_seld_error"].as_f64(), Some(v), "the page's figure is the first split's");
        assert!((both["tuned_val_mean_seld_error"].as_f64().unwrap() - (v + r) / 2.0).abs() < 1e-12);
        assert!(both["threshold_chosen_on"].as_str().unwrap().contains("valid + valid-room"));
        // Chosen on `valid` alone, `valid` scores at least as well as in the joint choice.
        let one = tune(&["valid"], "one.biseld").unwrap();
        assert!(one["tuned_val_seld_error"].as_f64().unwrap() <= v + 1e-12);
        assert_eq!(one["tuned_val_by_split"].as_object().unwrap().len(), 1);
        // Never on a test split; a missing split names its folder.
        let e = tune(&["valid", "test-room"], "x.biseld").unwrap_err();
        assert!(format!("{e:#}").contains("--split test-room"), "{e:#}");
        let e = tune(&["valid", "valid-recorded"], "x.biseld").unwrap_err();
        assert!(format!("{e:#}").contains("valid-recorded"), "{e:#}");
        let _ = std::fs::remove_dir_all(&root);
    }
}

//! What a training run keeps in its folder: the checkpoint (`ckpt/`, replaced atomically),
//! `steps.csv`, `metrics.csv`, the model files and `curve.png`. [`RunFiles`] is the run's
//! [`FitHooks`]: the library's epoch loop reports, this module writes.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _};
use biseld::model::batch::Batches;
use biseld::model::fit::{CheckpointReason, EpochEnd, FitHooks, Step};
use biseld::model::train::{Checkpoint, TrainState, Trainer};
use biseld::model::{ModelFile, ModelHeader, Standardization};

use super::super::io::{append, write_atomic};
use super::super::plot;
use super::Setup;

pub fn write_checkpoint(run: &Path, ck: &Checkpoint) -> anyhow::Result<()> {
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
pub fn read_state(run: &Path) -> anyhow::Result<(PathBuf, TrainState)> {
    for dir in [run.join("ckpt"), run.join("ckpt.old")] {
        if dir.join("state.json").exists() {
            let state: TrainState = serde_json::from_slice(&std::fs::read(dir.join("state.json"))?)
                .with_context(|| format!("bad {}", dir.join("state.json").display()))?;
            return Ok((dir, state));
        }
    }
    bail!("{} holds no checkpoint (ckpt/state.json): start a new run with --out", run.display())
}

pub fn read_checkpoint(run: &Path) -> anyhow::Result<Checkpoint> {
    let (dir, state) = read_state(run)?;
    Ok(Checkpoint {
        model: std::fs::read(dir.join("model.bpk"))?,
        optimizer: std::fs::read(dir.join("optim.bpk"))?,
        state,
    })
}

/// `RUN/steps.csv`: the loss of every optimizer step (`step,loss`; the batch's MSE before
/// its update, which with fresh data is a held-out loss). Lines are kept in memory and
/// appended just before each checkpoint is written. A run killed between the two redoes steps
/// on resume, and lists them again: the last line of a step is the one the run kept.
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

/// A run's files and progress lines, as the hooks of the library's epoch loop: a line every
/// 50 steps, `steps.csv` kept in step with the checkpoints, and at an epoch's end the
/// progress line, the `metrics.csv` row, `best.biseld` when it is the best so far,
/// `last.biseld` after a trained epoch and the curve.
pub struct RunFiles<'a> {
    setup: &'a Setup,
    stats: Standardization,
    csv_path: PathBuf,
    per_epoch: usize,
    train_desc: serde_json::Value,
    steps: StepsLog,
}

impl<'a> RunFiles<'a> {
    pub fn new(setup: &'a Setup, stats: Standardization, batches: &Batches, trainer: &Trainer) -> anyhow::Result<Self> {
        let csv_path = setup.run_dir.join("metrics.csv");
        prepare_metrics_csv(&csv_path, setup.resuming.then_some(trainer.state.epoch))?;
        let train_desc = match batches {
            Batches::Fixed(d) => serde_json::json!(d.len()),
            Batches::Source { .. } => serde_json::json!("fresh"),
        };
        let (per_epoch, steps) = (batches.per_epoch(setup.config.batch), StepsLog::open(&setup.run_dir)?);
        Ok(Self { setup, stats, csv_path, per_epoch, train_desc, steps })
    }

    /// The model file header of the trainer's weights, with the run's notes.
    fn header(&self, tr: &Trainer) -> ModelHeader {
        let config = &self.setup.config;
        let mut h = ModelHeader::new(config.model.clone(), self.setup.btff, self.stats.clone());
        h.training = serde_json::json!({
            "model": config.model.name(), "epochs": tr.state.epoch, "best_epoch": tr.state.best_epoch,
            "best_val_seld_error": tr.state.best_seld, "valid_splits": config.valid_splits,
            "train_sequences": self.train_desc,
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
}

impl FitHooks for RunFiles<'_> {
    type Error = anyhow::Error;

    fn step(&mut self, t: &Trainer, step: &Step) -> anyhow::Result<()> {
        if let Some(gap) = step.pause_s {
            eprintln!("  a pause of {gap:.0} s before batch {} is not counted as training time", step.done);
        }
        self.steps.record(t);
        if step.done.is_multiple_of(50) {
            eprintln!(
                "  batch {}/{}  mean loss {:.5}  {:.2} s per batch",
                step.done, step.total, step.mean_loss, step.s_per_batch
            );
        }
        Ok(())
    }

    /// The steps so far go into `steps.csv` first, so that no step a checkpoint holds is
    /// missing there (a kill between the two lists some steps twice on resume).
    fn checkpoint(&mut self, ck: &Checkpoint, why: CheckpointReason) -> anyhow::Result<()> {
        self.steps.flush()?;
        write_checkpoint(&self.setup.run_dir, ck).context("writing the checkpoint failed")?;
        if why != CheckpointReason::Epoch {
            eprintln!("  checkpoint at batch {}/{}", ck.state.batch_in_epoch, self.per_epoch);
        }
        Ok(())
    }

    /// Epoch 0 (the `--init` weights, not trained) has no loss or time.
    fn epoch_end(&mut self, trainer: &Trainer, end: &EpochEnd<'_>) -> anyhow::Result<()> {
        let (scores, s) = (end.scores, &end.scores.joint);
        let (what, tail) = match &end.trained {
            Some(e) => (
                format!("loss {:.5}", e.loss),
                format!("  ({:.0} s, {} batches, waited {:.1} s for data)", e.epoch_s, e.batches, e.waited_s),
            ),
            None => ("(--init weights)".to_string(), String::new()),
        };
        let cone = &scores.cone;
        // With several validation splits: each other one's SELD error and the mean chosen on.
        let others: String = if end.others.is_empty() {
            String::new()
        } else {
            let each: String = end.others.iter().map(|(n, e)| format!(" {n} {e:.4}")).collect();
            format!("  SELD{each} mean {:.4}", end.selected)
        };
        eprintln!(
            "epoch {:>4}  {what}  val ER {:.3} F {:.1}% LE {:.1}° LR {:.1}% SELD {:.4}{others}{}  lateral {:.1}° polar {} front/back {}{tail}",
            trainer.state.epoch,
            s.er,
            100.0 * s.f,
            s.le,
            100.0 * s.lr,
            s.seld_error,
            if end.best { " *best*" } else { "" },
            cone.lateral_error,
            cone.polar_error.map_or("-".into(), |p| format!("{p:.1}°")),
            scores.front_back_confusion.map_or("-".into(), |f| format!("{:.1}%", 100.0 * f)),
        );
        append(&self.csv_path, metrics_row(trainer, end).as_bytes())?;
        let file = ModelFile::from_model(self.header(trainer), &trainer.inference_model())?.to_bytes();
        let run_dir = &self.setup.run_dir;
        if end.best {
            write_atomic(&run_dir.join("best.biseld"), &file)?;
        }
        if end.trained.is_some() {
            write_atomic(&run_dir.join("last.biseld"), &file)?;
        }
        // The curve is a view of metrics.csv (written above): a failed plot is said, and
        // training goes on.
        if let Err(e) = plot_curve(&self.csv_path, &run_dir.join("curve.png")) {
            eprintln!("warning: the training curve {} could not be drawn: {e:#}", run_dir.join("curve.png").display());
        }
        Ok(())
    }
}

/// The `metrics.csv` columns ([`metrics_row`] writes them in this order): the scores on
/// `valid`, then the SELD error on `valid-room` and `valid-recorded` where the run validates
/// on them (`--valid-splits`) and the score the best epoch is chosen on (their mean with
/// `valid`'s; `valid`'s alone when it validates on nothing else).
const METRICS_HEADER: &str = "epoch,train_loss,ER20,F20,LE_CD,LR_CD,SED_error,DOA_error,SELD_error,epoch_s,total_s,\
lateral_error,polar_error,front_back,SELD_valid_room,SELD_valid_recorded,SELD_selected";
/// The headers of runs started before the cone-of-confusion columns (V1) and before the
/// other validation splits' columns (V2) were added.
const METRICS_HEADER_V1: &str = "epoch,train_loss,ER20,F20,LE_CD,LR_CD,SED_error,DOA_error,SELD_error,epoch_s,total_s";
const METRICS_HEADER_V2: &str = "epoch,train_loss,ER20,F20,LE_CD,LR_CD,SED_error,DOA_error,SELD_error,epoch_s,total_s,\
lateral_error,polar_error,front_back";

/// One `metrics.csv` row (empty fields where a value does not exist: no loss for epoch 0,
/// no polar error or front/back rate without a qualifying pair, no score of a split the run
/// does not validate on).
fn metrics_row(trainer: &Trainer, end: &EpochEnd<'_>) -> String {
    let (scores, trained) = (end.scores, end.trained.as_ref());
    let s = &scores.joint;
    let (loss, epoch_s) = match trained {
        Some(e) => (format!("{:.6}", e.loss), e.epoch_s),
        None => (String::new(), 0.0),
    };
    let polar = scores.cone.polar_error.map_or(String::new(), |p| format!("{p:.4}"));
    let fb = scores.front_back_confusion.map_or(String::new(), |f| format!("{f:.6}"));
    let split =
        |name: &str| end.others.iter().find(|(n, _)| n == name).map_or(String::new(), |(_, e)| format!("{e:.6}"));
    let (room, recorded) = (split("valid-room"), split("valid-recorded"));
    format!(
        "{},{loss},{:.6},{:.6},{:.4},{:.6},{:.6},{:.6},{:.6},{epoch_s:.2},{:.1},{:.4},{polar},{fb},{room},{recorded},{:.6}\n",
        trainer.state.epoch,
        s.er,
        s.f,
        s.le,
        s.lr,
        s.sed_error,
        s.doa_error,
        s.seld_error,
        trainer.state.elapsed_s,
        scores.cone.lateral_error,
        end.selected
    )
}

/// Creates `metrics.csv` with its header, or, for a run resumed after `done` epochs, drops
/// rows its checkpoint does not cover (a run killed between appending an epoch's row and
/// writing that epoch's checkpoint redoes the epoch), so no epoch is listed twice. A file
/// with an older header gets the new one, its rows empty fields in the columns added since.
fn prepare_metrics_csv(csv_path: &Path, done: Option<usize>) -> anyhow::Result<()> {
    if let (Some(done), true) = (done, csv_path.exists()) {
        let text = std::fs::read_to_string(csv_path)?;
        let header = text.lines().next().unwrap_or_default();
        // The fields an older row lacks.
        let missing = [METRICS_HEADER_V1, METRICS_HEADER_V2]
            .iter()
            .find(|h| **h == header)
            .map(|h| ",".repeat(METRICS_HEADER.split(',').count() - h.split(',').count()));
        let kept: String = text
            .lines()
            .enumerate()
            .filter(|(i, l)| {
                *i == 0 || l.split(',').next().and_then(|e| e.parse::<usize>().ok()).is_some_and(|e| e <= done)
            })
            .map(|(i, l)| match (i, &missing) {
                (0, Some(_)) => format!("{METRICS_HEADER}\n"),
                (_, Some(m)) => format!("{l}{m}\n"),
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
pub fn read_init(path: &Path) -> anyhow::Result<ModelFile> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read the --init model file {}", path.display()))?;
    ModelFile::from_bytes(&bytes)
        .with_context(|| format!("--init: {} is not a usable BiSELD model file", path.display()))
}

/// Training curve against hours of training (the run's clock), two panels: train loss
/// (relative to the first epoch) and the validation SELD error of every split the run
/// validates on, with the mean it chooses on; below, the `valid` direction errors on the
/// cone of confusion (lateral and polar, degrees) and the front/back confusion rate (%).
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
    plot::fonts();
    let orange = RGBColor(230, 120, 0);
    let green = RGBColor(0, 140, 60);
    let draw = |buf: &mut [u8]| -> anyhow::Result<()> {
        let root = BitMapBackend::with_buffer(buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot::err)?;
        let (top, bottom) = root.split_vertically(420);
        // x: hours of training (total_s, col 10).
        let hours = |r: &Vec<f64>| col(r, 10) / 3600.0;
        let max_x = rows.iter().map(hours).filter(|h| h.is_finite()).fold(0.0f64, f64::max).max(1e-3);
        let series = |i: usize, scale: f64| -> Vec<(f64, f64)> {
            rows.iter().map(|r| (hours(r), col(r, i) * scale)).filter(|(h, v)| h.is_finite() && v.is_finite()).collect()
        };
        let l0 = rows.iter().map(|r| r[1]).find(|l| l.is_finite()).unwrap_or(1.0).max(1e-12);
        // SELD error on valid (col 8), valid-room (14), valid-recorded (15), the mean (16).
        let (loss, seld) = (series(1, 1.0 / l0), [series(8, 1.0), series(14, 1.0), series(15, 1.0), series(16, 1.0)]);
        let max_y = loss.iter().chain(seld.iter().flatten()).map(|p| p.1).fold(0.0f64, f64::max).max(1e-3) * 1.05;
        let mut chart = ChartBuilder::on(&top)
            .caption(
                "loss relative to the first epoch (blue); validation SELD error: valid (orange), valid-room (violet), valid-recorded (red), mean (black)",
                ("sans-serif", 14),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..max_x, 0.0..max_y)
            .map_err(plot::err)?;
        chart.configure_mesh().x_desc("hours of training").draw().map_err(plot::err)?;
        chart.draw_series(LineSeries::new(loss, &BLUE)).map_err(plot::err)?;
        let [valid, room, recorded, mean] = seld;
        // The mean only where it differs from valid's (a run that validates on valid alone).
        let mean: Vec<(f64, f64)> =
            mean.into_iter().filter(|&(h, m)| valid.iter().any(|&(hv, v)| hv == h && (v - m).abs() > 1e-9)).collect();
        for (pts, color) in [(valid, orange), (room, RGBColor(130, 60, 200)), (recorded, RED), (mean, BLACK)] {
            chart.draw_series(LineSeries::new(pts, &color)).map_err(plot::err)?;
        }
        // Lateral (col 11) and polar (col 12) error in degrees, front/back (col 13) in %.
        let (lat, pol, fb) = (series(11, 1.0), series(12, 1.0), series(13, 100.0));
        let max_d = lat.iter().chain(&pol).chain(&fb).map(|p| p.1).fold(0.0f64, f64::max).max(10.0) * 1.05;
        let mut chart = ChartBuilder::on(&bottom)
            .caption(
                "valid: lateral error (blue) and polar error (orange), degrees; front/back confusion (green), %",
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..max_x, 0.0..max_d)
            .map_err(plot::err)?;
        chart.configure_mesh().x_desc("hours of training").draw().map_err(plot::err)?;
        for (pts, color) in [(lat, BLUE), (pol, orange), (fb, green)] {
            chart.draw_series(LineSeries::new(pts, &color)).map_err(plot::err)?;
        }
        root.present().map_err(plot::err)?;
        Ok(())
    };
    draw(&mut buf).context("plotting the training curve failed")?;
    write_atomic(png, &plot::encode_png(buf, w, h)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A resumed run's `metrics.csv` of an older format: the rows past the checkpoint go,
    /// the header becomes the new one, the kept rows get empty fields in the new columns; a
    /// second call changes nothing; the curve plots every format.
    #[test]
    fn metrics_csv_of_an_older_run_gets_the_new_columns() {
        let d = std::env::temp_dir().join(format!("biseld-metrics-csv-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let csv = d.join("metrics.csv");
        let row = |e: usize| format!("{e},0.01,0.9,0.1,40.0,0.2,0.9,0.5,0.7,300.00,{}.0", 300 * e);
        let cone = ",12.5,30.25,0.125";
        for (header, old_row, added) in [(METRICS_HEADER_V1, "", ",,,,,,"), (METRICS_HEADER_V2, cone, ",,,")] {
            let rows: Vec<String> = (1..=3).map(|e| format!("{}{old_row}", row(e))).collect();
            std::fs::write(&csv, format!("{header}\n{}\n", rows.join("\n"))).unwrap();
            prepare_metrics_csv(&csv, Some(2)).unwrap();
            let want = format!("{METRICS_HEADER}\n{}{added}\n{}{added}\n", rows[0], rows[1]);
            assert_eq!(std::fs::read_to_string(&csv).unwrap(), want);
            prepare_metrics_csv(&csv, Some(2)).unwrap();
            assert_eq!(std::fs::read_to_string(&csv).unwrap(), want, "a second call changes nothing");
        }
        assert_eq!(METRICS_HEADER.split(',').count(), 17);
        // A row as `metrics_row` writes it for a run on three splits, after the old ones.
        let mut text = std::fs::read_to_string(&csv).unwrap();
        text.push_str(&format!("{}{cone},0.41,0.52,0.5433\n", row(3)));
        std::fs::write(&csv, &text).unwrap();
        plot_curve(&csv, &d.join("curve.png")).unwrap();
        let png = std::fs::read(d.join("curve.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        let _ = std::fs::remove_dir_all(&d);
    }
}

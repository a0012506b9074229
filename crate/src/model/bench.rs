//! Timing of the networks (docs/MODEL.md): parameters, native inference time for 60 s of
//! audio (12 windows of 5 s) at batch 1 and 8, and one training step. Used by
//! `crate/benches/model.rs` and the ignored test `model::tests::bench_models`.

use std::time::Instant;

use burn::module::Module;
use burn::tensor::Device;

use super::batch::Sequence;
use super::config::ModelConfig;
use super::predict::{plan_for, run_net, run_plan};
use super::train::{TrainConfig, Trainer};
use crate::pipeline::chunk::{run_chunked, ChunkConfig};

/// One row of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRow {
    pub model: String,
    pub params: usize,
    /// Seconds for 60 s of audio, windows one by one, on the path `Predictor` takes on this
    /// device (the compiled plan on flex, burn elsewhere).
    pub infer_b1_s: f64,
    /// Seconds for 60 s of audio, 8 windows per call, the same path.
    pub infer_b8_s: f64,
    /// The same two through burn's forward pass (on flex: what the plan replaced).
    pub burn_b1_s: f64,
    pub burn_b8_s: f64,
    /// Seconds per training step (forward + backward + Adam) of `train_batch` sequences.
    pub train_step_s: f64,
    pub train_batch: usize,
}

fn median(v: Vec<f64>) -> f64 {
    crate::metrics::median(v).unwrap_or(f64::NAN)
}

/// A model closure for [`run_chunked`]: `n` windows in, their outputs out.
type WindowsFn<'a> = dyn Fn(&[f32], usize) -> Result<Vec<f32>, String> + 'a;

/// Times `preset` on `dev` (flex, libtorch, …) after one warm-up: inference as the best of
/// `reps` runs (as the peers in `bench/` report it), the training step as their median.
pub fn bench(preset: &str, reps: usize, train_batch: usize, dev: &Device) -> Option<BenchRow> {
    let cfg = ModelConfig::preset(preset)?;
    let reps = reps.max(1);
    let frames = 3000; // 60 s
    let feats: Vec<f32> = (0..8 * frames * 64).map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0).collect();
    let dev = dev.clone();
    let net = cfg.init(&dev).valid();
    let params = net.num_params();
    let plan = plan_for(&net, &dev);
    let time = |batch: usize, model: &WindowsFn<'_>| {
        let chunk = ChunkConfig { batch, ..Default::default() };
        let _ = run_chunked(&feats, frames, &chunk, model);
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                let _ = run_chunked(&feats, frames, &chunk, model);
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let burn = |b: &[f32], n: usize| run_net(&net, &dev, b, n);
    // BENCH_BURN=0: the plan's rows only (for profiling it; burn's columns read NaN).
    let with_burn = plan.is_none() || std::env::var("BENCH_BURN").map_or(true, |v| v != "0");
    let (burn_b1_s, burn_b8_s) = if with_burn { (time(1, &burn), time(8, &burn)) } else { (f64::NAN, f64::NAN) };
    let (infer_b1_s, infer_b8_s) = match &plan {
        Some(p) => {
            let planned = |b: &[f32], n: usize| run_plan(p, b, n);
            (time(1, &planned), time(8, &planned))
        }
        None => (burn_b1_s, burn_b8_s),
    };
    let train_step_s = if train_batch == 0 { f64::NAN } else { train_step(cfg, reps, train_batch, &feats, &dev)? };
    Some(BenchRow {
        model: preset.to_string(),
        params,
        infer_b1_s,
        infer_b8_s,
        burn_b1_s,
        burn_b8_s,
        train_step_s,
        train_batch,
    })
}

/// Median seconds of one training step of `batch` sequences (`BENCH_TRAIN_BATCH=0` skips it).
fn train_step(cfg: ModelConfig, reps: usize, batch: usize, feats: &[f32], dev: &Device) -> Option<f64> {
    let mut tr = Trainer::new(TrainConfig { batch, ..TrainConfig::new(cfg) }, dev.clone()).ok()?;
    let seqs: Vec<Sequence> = (0..batch)
        .map(|k| Sequence { features: feats[k * 64..k * 64 + 8 * 250 * 64].to_vec(), targets: vec![0.1; 50 * 36] })
        .collect();
    let refs: Vec<&Sequence> = seqs.iter().collect();
    let _ = tr.step(&refs);
    Some(median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                let _ = tr.step(&refs);
                t.elapsed().as_secs_f64()
            })
            .collect(),
    ))
}

/// The device `name` names (the benches read it from `BENCH_DEVICE`): `flex` (also for
/// `None`), `tch` (libtorch on the CPU, feature `tch`), `wgpu` or `vulkan` (features `wgpu`,
/// `vulkan`), with a line naming what it runs on.
pub fn named_device(name: Option<&str>) -> Result<(Device, String), String> {
    match name {
        Some("flex") | None => Ok((Device::flex(), "flex".into())),
        #[cfg(feature = "tch")]
        #[allow(deprecated)]
        Some("tch") => Ok((Device::libtorch(), "tch".into())),
        #[cfg(all(feature = "wgpu", not(target_family = "wasm")))]
        Some("wgpu") => super::backend::wgpu_device(super::backend::GraphicsApi::Auto).map(|g| (g.device, g.adapter)),
        #[cfg(all(feature = "vulkan", not(target_family = "wasm")))]
        Some("vulkan") => {
            super::backend::wgpu_device(super::backend::GraphicsApi::Vulkan).map(|g| (g.device, g.adapter))
        }
        Some(other) => Err(format!(
            "BENCH_DEVICE={other}: this build knows flex, and tch, wgpu, vulkan when built with those features"
        )),
    }
}

/// A markdown table of [`bench()`] over `presets`.
pub fn table(presets: &[&str], reps: usize, train_batch: usize, dev: &Device) -> String {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut s = format!(
        "{threads} hardware threads; inference best of {reps}, training step median of {reps}; inference on the path `Predictor` takes, and through burn's forward pass\n\n| model | parameters | 60 s, batch 1 (s) | 60 s, batch 8 (s) | burn forward, batch 1 (s) | burn forward, batch 8 (s) | train step, batch {train_batch} (s) |\n|---|---|---|---|---|---|---|\n"
    );
    for p in presets {
        if let Some(r) = bench(p, reps, train_batch, dev) {
            s.push_str(&format!(
                "| {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
                r.model, r.params, r.infer_b1_s, r.infer_b8_s, r.burn_b1_s, r.burn_b8_s, r.train_step_s
            ));
        }
    }
    s
}

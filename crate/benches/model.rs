//! Model benchmark (docs/MODEL.md): parameters, native flex inference time for 60 s of
//! audio (12 windows of 5 s, batch 1 and 8), and training step time.
//!
//! `cargo bench -p biseld --features model --bench model [-- MODEL…]`
//! Environment: `BENCH_REPS` (default 3, the median is reported), `BENCH_TRAIN_BATCH` (16).

use std::time::Instant;

use biseld::chunk::{run_chunked, ChunkConfig};
use biseld::model::config::ModelConfig;
use biseld::model::predict::run_net;
use biseld::model::train::{Sequence, TrainConfig, Trainer};
use burn::module::Module;
use burn::tensor::Device;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let models: Vec<String> = if args.is_empty() { vec!["trinity-lite".into(), "crnn".into(), "trinity-paper".into()] } else { args };
    let reps: usize = std::env::var("BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(3).max(1);
    let train_batch: usize = std::env::var("BENCH_TRAIN_BATCH").ok().and_then(|v| v.parse().ok()).unwrap_or(16);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("machine: {threads} hardware threads; median of {reps}");
    println!("| model | parameters | 60 s batch 1 (s) | 60 s batch 8 (s) | train step batch {train_batch} (s) |");
    println!("|---|---|---|---|---|");
    let frames = 3000; // 60 s
    let feats: Vec<f32> = (0..8 * frames * 64).map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0).collect();
    for name in &models {
        let Some(cfg) = ModelConfig::preset(name) else {
            eprintln!("unknown model {name}");
            continue;
        };
        let dev = Device::flex();
        let net = cfg.init(&dev).valid();
        let params = net.num_params();
        let mut infer = |batch: usize| {
            let chunk = ChunkConfig { batch, ..Default::default() };
            // One warm-up run, then the timed ones.
            let _ = run_chunked(&feats, frames, &chunk, |b, n| run_net(&net, &dev, b, n));
            median(
                (0..reps)
                    .map(|_| {
                        let t = Instant::now();
                        let _ = run_chunked(&feats, frames, &chunk, |b, n| run_net(&net, &dev, b, n));
                        t.elapsed().as_secs_f64()
                    })
                    .collect(),
            )
        };
        let (b1, b8) = (infer(1), infer(8));
        let mut tr = Trainer::new(TrainConfig { batch: train_batch, ..TrainConfig::new(cfg.clone()) }, Device::flex()).expect("config");
        let seqs: Vec<Sequence> = (0..train_batch)
            .map(|k| Sequence { features: feats[k * 64..k * 64 + 8 * 250 * 64].to_vec(), targets: vec![0.1; 50 * 36] })
            .collect();
        let refs: Vec<&Sequence> = seqs.iter().collect();
        let _ = tr.step(&refs);
        let step = median(
            (0..reps)
                .map(|_| {
                    let t = Instant::now();
                    let _ = tr.step(&refs);
                    t.elapsed().as_secs_f64()
                })
                .collect(),
        );
        println!("| {name} | {params} | {b1:.3} | {b8:.3} | {step:.3} |");
    }
}

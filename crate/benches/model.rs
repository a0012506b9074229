//! Model benchmark (docs/MODEL.md): parameters, native inference time for 60 s of audio
//! (batch 1 and 8) on the path `Predictor` takes (the compiled plan on flex) and through
//! burn's forward pass, and the training step time.
//!
//! `cargo bench -p biseld --features model --bench model [-- MODEL…]`; environment
//! `BENCH_REPS` (default 3: inference reports the best, the training step the median),
//! `BENCH_TRAIN_BATCH` (16; 0 skips the training step), `BENCH_BURN=0` (skip burn's forward
//! pass) and `BENCH_DEVICE` (`flex`, default; `tch`: libtorch on the CPU, with `--features
//! tch`; `wgpu` or `vulkan`, with those features: a GPU, or Mesa's lavapipe on the CPU).
//! The same table comes from `cargo test --release -p biseld --features model --lib
//! bench_models -- --ignored --nocapture`.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let models: Vec<&str> = if args.is_empty() {
        vec!["trinity-lite", "crnn", "trinity-paper"]
    } else {
        args.iter().map(String::as_str).collect()
    };
    let reps = std::env::var("BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    let batch = std::env::var("BENCH_TRAIN_BATCH").ok().and_then(|v| v.parse().ok()).unwrap_or(16);
    let (device, what) = biseld::model::bench::named_device(std::env::var("BENCH_DEVICE").ok().as_deref())
        .unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2);
        });
    eprintln!("device: {what}");
    print!("{}", biseld::model::bench::table(&models, reps, batch, &device));
}

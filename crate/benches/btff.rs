//! BTFF extraction speed on a 60-s stereo clip (docs/CONVENTIONS.md §6), single-threaded.
//! `cargo bench -p biseld --bench btff`; numbers go to docs/BENCHMARKS.md.
//! Also times the FFTs alone, the floor of what BTFF can cost: the textbook pair (2 × T real
//! FFTs of 2048, realfft) and what the BTFF runs (T complex FFTs of 2048 holding both ears,
//! rustfft; `dsp::StereoStft`).

use biseld::features::btff::BtffConfig;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use realfft::RealFftPlanner;

fn noise(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = biseld::rng::lcg(s);
            ((s >> 33) as f64 / (1u64 << 31) as f64 - 0.5) as f32
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cfg = BtffConfig::default();
    let n = 60 * 32_000;
    let (l, r) = (noise(n, 1), noise(n, 2));
    let mut g = c.benchmark_group("btff_60s");
    g.sample_size(20);
    g.throughput(Throughput::Elements(n as u64));
    let mut btff = cfg.init();
    g.bench_function("btff_60s_stereo", |b| b.iter(|| btff.compute(&l, &r).expect("finite input")));
    let frames = cfg.frames(n);
    let fft = RealFftPlanner::<f32>::new().plan_fft_forward(2048);
    let mut input = fft.make_input_vec();
    let mut out = fft.make_output_vec();
    let mut scratch = fft.make_scratch_vec();
    g.bench_function("fft_only_60s_stereo", |b| {
        b.iter(|| {
            for m in 0..2 * frames {
                let start = (m * 640) % (n - 1280);
                input[..1280].copy_from_slice(&l[start..start + 1280]);
                input[1280..].fill(0.0);
                fft.process_with_scratch(&mut input, &mut out, &mut scratch).expect("sized by plan");
            }
        })
    });
    let cfft = rustfft::FftPlanner::<f32>::new().plan_fft_forward(2048);
    let mut buf = vec![rustfft::num_complex::Complex32::default(); 2048];
    let mut cscratch = vec![rustfft::num_complex::Complex32::default(); cfft.get_inplace_scratch_len()];
    g.bench_function("fft_complex_pair_60s_stereo", |b| {
        b.iter(|| {
            for m in 0..frames {
                let start = (m * 640) % (n - 1280);
                for (z, (x, y)) in buf.iter_mut().zip(l[start..start + 1280].iter().zip(&r[start..start + 1280])) {
                    *z = rustfft::num_complex::Complex32::new(*x, *y);
                }
                buf[1280..].fill(rustfft::num_complex::Complex32::default());
                cfft.process_with_scratch(&mut buf, &mut cscratch);
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

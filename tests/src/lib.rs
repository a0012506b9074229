//! Shared helpers for the integration tests: seeded signals, fractional delays, WAV bytes.

use rand::{rngs::StdRng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// Seeded white Gaussian noise with standard deviation `sigma`.
pub fn gaussian_noise(n: usize, sigma: f32, seed: u64) -> Vec<f32> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n).map(|_| sigma * <StandardNormal as Distribution<f32>>::sample(&StandardNormal, &mut rng)).collect()
}

/// Delays `x` by `d` seconds at `fs` Hz with an exact band-limited (frequency-domain,
/// circular) fractional delay. Circular wrap is harmless for stationary noise.
pub fn fractional_delay(x: &[f32], d: f64, fs: f64) -> Vec<f32> {
    use realfft::RealFftPlanner;
    let n = x.len();
    let mut planner = RealFftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(n);
    let inv = planner.plan_fft_inverse(n);
    let mut input: Vec<f64> = x.iter().map(|v| f64::from(*v)).collect();
    let mut spec = fwd.make_output_vec();
    fwd.process(&mut input, &mut spec).expect("sized by plan");
    let last = spec.len() - 1;
    for (k, z) in spec.iter_mut().enumerate() {
        let w = 2.0 * std::f64::consts::PI * k as f64 * fs / n as f64;
        *z *= realfft::num_complex::Complex64::from_polar(1.0, -w * d);
        if n % 2 == 0 && k == last {
            z.im = 0.0; // the Nyquist bin of an even-length real FFT must stay real
        }
    }
    spec[0].im = 0.0;
    let mut out = inv.make_output_vec();
    inv.process(&mut spec, &mut out).expect("sized by plan");
    out.iter().map(|v| (v / n as f64) as f32).collect()
}

/// A stereo WAV file in memory.
pub fn wav_bytes(left: &[f32], right: &[f32], fs: u32, bits: u16, float: bool) -> Vec<u8> {
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: fs,
        bits_per_sample: bits,
        sample_format: if float { hound::SampleFormat::Float } else { hound::SampleFormat::Int },
    };
    let mut c = std::io::Cursor::new(Vec::new());
    {
        let mut w = hound::WavWriter::new(&mut c, spec).expect("header");
        for (l, r) in left.iter().zip(right) {
            for v in [*l, *r] {
                if float {
                    w.write_sample(v).expect("write");
                } else {
                    let m = f64::from(1u32 << (bits - 1));
                    w.write_sample((f64::from(v) * m).round().clamp(-m, m - 1.0) as i32).expect("write");
                }
            }
        }
        w.finalize().expect("finalize");
    }
    c.into_inner()
}

/// Median of finite values (NaN-free input expected).
pub fn median(v: &[f32]) -> f32 {
    let mut s = v.to_vec();
    s.sort_by(f32::total_cmp);
    s[s.len() / 2]
}

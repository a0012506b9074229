//! Shared helpers for the integration tests: seeded signals, fractional delays, WAV bytes.

pub mod fuzz;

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
        if n.is_multiple_of(2) && k == last {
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
    biseld::metrics::median(v.iter().map(|&x| f64::from(x))).map_or(f32::NAN, |m| m as f32)
}

/// A reference event of a label file: one class, one direction, a run of frames.
#[derive(Debug, Clone, PartialEq)]
pub struct RefEvent {
    pub class: u8,
    pub start: u32,
    pub end: u32,
    pub direction: biseld::geometry::Direction,
}

/// Groups label rows into reference events (same class and direction, consecutive frames).
pub fn reference_events(rows: &[biseld::data::labels::LabelRow]) -> Vec<RefEvent> {
    let mut rows: Vec<_> = rows.to_vec();
    rows.sort_by_key(|r| (r.class, r.azimuth, r.elevation, r.frame));
    let mut out: Vec<RefEvent> = Vec::new();
    for r in rows {
        let d = biseld::geometry::Direction::new(r.azimuth as f32, r.elevation as f32);
        match out.last_mut() {
            Some(e) if e.class == r.class && e.direction == d && e.end == r.frame => e.end += 1,
            _ => out.push(RefEvent { class: r.class, start: r.frame, end: r.frame + 1, direction: d }),
        }
    }
    out.sort_by_key(|e| (e.start, e.class));
    out
}

/// For each reference event, the smallest angle (degrees) between its direction and a
/// detected event of the same class that overlaps it in time; `None` when no detection of
/// that class overlaps.
pub fn match_reference(reference: &[RefEvent], detected: &[biseld::pipeline::accdoa::Event]) -> Vec<Option<f32>> {
    reference
        .iter()
        .map(|r| {
            detected
                .iter()
                .filter(|e| e.class == r.class && e.start < r.end && r.start < e.end)
                .map(|e| e.direction.angle_to(r.direction))
                .fold(None, |m: Option<f32>, a| Some(m.map_or(a, |m| m.min(a))))
        })
        .collect()
}

//! Binaural rendering: FFT convolution (overlap-add) of a mono signal with one direction's
//! HRIR pair. The FFT is planned once per [`Convolver`] and reused for every block,
//! every ear and every call.

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use crate::dsp::audio::Stereo;
use crate::geometry::Direction;
use crate::hrtf::{HrirSet, HrtfError};

/// An overlap-add FFT convolver for filters of at most `filter_len` taps.
pub struct Convolver {
    filter_len: usize,
    fft_len: usize,
    block: usize,
    r2c: Arc<dyn RealToComplex<f32>>,
    c2r: Arc<dyn ComplexToReal<f32>>,
    time: Vec<f32>,
    spec: Vec<Complex<f32>>,
    scratch_f: Vec<Complex<f32>>,
    scratch_i: Vec<Complex<f32>>,
}

impl std::fmt::Debug for Convolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Convolver").field("filter_len", &self.filter_len).field("fft_len", &self.fft_len).finish()
    }
}

/// A filter's spectrum, ready for [`Convolver::convolve_add`].
#[derive(Debug, Clone, PartialEq)]
pub struct FilterSpectrum {
    taps: usize,
    bins: Vec<Complex<f32>>,
}

impl Convolver {
    /// Plans the FFTs: size 4 × next power of two ≥ `filter_len` (at least 1024), so each
    /// block of `fft_len − filter_len + 1` input samples costs one forward and one inverse FFT.
    pub fn new(filter_len: usize) -> Self {
        let filter_len = filter_len.max(1);
        let fft_len = (4 * filter_len.next_power_of_two()).max(1024);
        let block = fft_len - filter_len + 1;
        let mut planner = RealFftPlanner::<f32>::new();
        let r2c = planner.plan_fft_forward(fft_len);
        let c2r = planner.plan_fft_inverse(fft_len);
        let time = r2c.make_input_vec();
        let spec = r2c.make_output_vec();
        let scratch_f = r2c.make_scratch_vec();
        let scratch_i = c2r.make_scratch_vec();
        Self { filter_len, fft_len, block, r2c, c2r, time, spec, scratch_f, scratch_i }
    }

    /// The longest filter this convolver takes.
    pub fn filter_len(&self) -> usize {
        self.filter_len
    }

    /// FFT size.
    pub fn fft_len(&self) -> usize {
        self.fft_len
    }

    /// The spectrum of a filter (at most `filter_len` taps), scaled by 1/fft_len so the
    /// inverse FFT needs no further scaling.
    pub fn spectrum(&mut self, ir: &[f32]) -> FilterSpectrum {
        let taps = ir.len().min(self.filter_len);
        self.time.iter_mut().for_each(|v| *v = 0.0);
        self.time[..taps].copy_from_slice(&ir[..taps]);
        // Lengths come from the plan, so the FFT cannot fail.
        let _ = self.r2c.process_with_scratch(&mut self.time, &mut self.spec, &mut self.scratch_f);
        let scale = 1.0 / self.fft_len as f32;
        FilterSpectrum { taps, bins: self.spec.iter().map(|c| c * scale).collect() }
    }

    /// Full linear convolution `x * h` (length `x.len() + taps − 1`), added into `out`
    /// starting at `offset`; what falls beyond `out`'s end is dropped.
    pub fn convolve_add(&mut self, x: &[f32], h: &FilterSpectrum, out: &mut [f32], offset: usize) {
        if x.is_empty() || h.taps == 0 {
            return;
        }
        let n_bins = self.spec.len();
        let mut start = 0;
        while start < x.len() {
            let end = (start + self.block).min(x.len());
            let at = offset + start;
            if at >= out.len() {
                break;
            }
            self.time.iter_mut().for_each(|v| *v = 0.0);
            self.time[..end - start].copy_from_slice(&x[start..end]);
            let _ = self.r2c.process_with_scratch(&mut self.time, &mut self.spec, &mut self.scratch_f);
            for (s, f) in self.spec.iter_mut().zip(&h.bins) {
                *s *= f;
            }
            // The DC and Nyquist bins of a real signal's spectrum are real.
            self.spec[0].im = 0.0;
            self.spec[n_bins - 1].im = 0.0;
            let _ = self.c2r.process_with_scratch(&mut self.spec, &mut self.time, &mut self.scratch_i);
            let valid = (end - start) + h.taps - 1;
            let stop = (at + valid).min(out.len());
            for (o, v) in out[at..stop].iter_mut().zip(&self.time) {
                *o += v;
            }
            start = end;
        }
    }

    /// Full linear convolution of `x` with `ir` (length `x.len() + ir.len() − 1`).
    pub fn convolve(&mut self, x: &[f32], ir: &[f32]) -> Vec<f32> {
        if x.is_empty() || ir.is_empty() {
            return Vec::new();
        }
        let h = self.spectrum(ir);
        let mut out = vec![0.0; x.len() + h.taps - 1];
        self.convolve_add(x, &h, &mut out, 0);
        out
    }
}

/// Checks a mono signal for non-finite samples.
pub fn check_finite(x: &[f32]) -> Result<(), HrtfError> {
    match x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        Some((index, &value)) => Err(HrtfError::NonFiniteInput { index, value }),
        None => Ok(()),
    }
}

/// Renders a mono signal from the measured direction nearest to `dir`: returns the
/// binaural signal (length `x.len() + filter_len − 1`, the full convolution) and the
/// direction actually used.
pub fn render_mono(set: &HrirSet, dir: Direction, x: &[f32]) -> Result<(Stereo, Direction), HrtfError> {
    check_finite(x)?;
    let index = set.nearest(dir);
    let (l, r) = set.pair(index)?;
    let mut conv = Convolver::new(set.filter_len());
    let left = if x.is_empty() { Vec::new() } else { conv.convolve(x, l) };
    let right = if x.is_empty() { Vec::new() } else { conv.convolve(x, r) };
    Ok((Stereo { left, right, sample_rate: set.sample_rate() }, set.directions()[index]))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn naive(x: &[f32], h: &[f32]) -> Vec<f32> {
        let mut y = vec![0.0f64; x.len() + h.len() - 1];
        for (i, a) in x.iter().enumerate() {
            for (j, b) in h.iter().enumerate() {
                y[i + j] += f64::from(*a) * f64::from(*b);
            }
        }
        y.into_iter().map(|v| v as f32).collect()
    }

    fn noise(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = crate::rng::lcg(s);
                ((s >> 40) as f32 / (1u64 << 24) as f32) - 0.5
            })
            .collect()
    }

    #[test]
    fn equals_naive_convolution() {
        for (n, taps) in [(1, 1), (5, 3), (1000, 300), (5000, 371), (777, 1024), (3, 700)] {
            let x = noise(n, 1 + n as u64);
            let h = noise(taps, 7 + taps as u64);
            let mut c = Convolver::new(taps);
            let y = c.convolve(&x, &h);
            let z = naive(&x, &h);
            assert_eq!(y.len(), z.len());
            let peak = z.iter().fold(0f32, |m, v| m.max(v.abs())).max(1e-6);
            let err = y.iter().zip(&z).fold(0f32, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                err < 1e-5 * peak.max(1.0) * (taps as f32).sqrt(),
                "n {n} taps {taps}: max error {err}, peak {peak}"
            );
        }
    }

    #[test]
    fn add_at_offset_and_truncate() {
        let x = noise(2000, 3);
        let h = noise(64, 4);
        let mut c = Convolver::new(64);
        let full = c.convolve(&x, &h);
        let spec = c.spectrum(&h);
        let mut out = vec![1.0f32; 1500];
        c.convolve_add(&x, &spec, &mut out, 100);
        for i in 0..1500 {
            let want = 1.0 + if i >= 100 { full[i - 100] } else { 0.0 };
            assert!((out[i] - want).abs() < 1e-4, "sample {i}");
        }
    }

    #[test]
    fn refuses_non_finite() {
        let set = crate::hrtf::tests::toy_set(&[(0.0, 0.0)], 8);
        let e = render_mono(&set, Direction::new(0.0, 0.0), &[0.0, f32::INFINITY]).unwrap_err();
        assert_eq!(e, HrtfError::NonFiniteInput { index: 1, value: f32::INFINITY });
    }
}

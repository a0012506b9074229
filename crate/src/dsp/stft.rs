//! Short-time Fourier transform with the BTFF framing of docs/CONVENTIONS.md §4.
//!
//! Frame m's window starts at sample `hop·m − hop/2` (zero outside the signal), so frame m
//! is centred on the hop that begins at `hop·m`; the number of frames of an N-sample signal
//! is `ceil(N / hop)`. Spectra are scaled by `1 / win_len` (thesis Eq. 4.7) and use the
//! frame-local time origin (a per-frame phase factor that cancels in every BTFF map).
//! Bin k is at `k · sample_rate / n_fft` Hz; bins 0 ..= n_fft/2 are returned.

use std::sync::Arc;

use realfft::num_complex::Complex32;
use realfft::{RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftPlanner};
use serde::{Deserialize, Serialize};

/// Framing and FFT parameters. The defaults are those of docs/CONVENTIONS.md §4 and are what
/// the model expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct StftConfig {
    /// Samples between frame starts (640 = 20 ms at 32 kHz). Stored as `hop` (model files
    /// and feature caches keep their format).
    #[serde(rename = "hop")]
    pub hop_samples: usize,
    /// Periodic Hann window length (1280 = 40 ms).
    pub win_len: usize,
    /// FFT size (2048: 1025 bins 15.625 Hz apart at 32 kHz).
    pub n_fft: usize,
}

impl Default for StftConfig {
    fn default() -> Self {
        Self { hop_samples: 640, win_len: 1280, n_fft: 2048 }
    }
}

impl StftConfig {
    /// Number of frames of a signal of `samples` samples: `ceil(samples / hop)`.
    pub fn frames(&self, samples: usize) -> usize {
        samples.div_ceil(self.hop_samples)
    }

    /// Number of non-negative-frequency bins, `n_fft/2 + 1`.
    pub fn bins(&self) -> usize {
        self.n_fft / 2 + 1
    }

    /// Offset of the window start before the frame's hop start (hop/2 = 320).
    pub fn lead(&self) -> usize {
        self.hop_samples / 2
    }

    pub fn init(&self) -> Stft {
        Stft::new(*self)
    }
}

/// A planned real FFT with its window and scratch buffers (plan once, reuse).
#[derive(Clone)]
pub struct Stft {
    config: StftConfig,
    fft: Arc<dyn RealToComplex<f32>>,
    /// Periodic Hann window with the 1/win_len scale folded in.
    window: Vec<f32>,
    input: Vec<f32>,
    scratch: Vec<Complex32>,
}

impl std::fmt::Debug for Stft {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Stft").field("config", &self.config).finish()
    }
}

impl Stft {
    /// Plans the FFT. Panics only on a configuration with `win_len > n_fft` or `hop == 0`,
    /// which are programming errors (the shipped configurations are fixed).
    pub fn new(config: StftConfig) -> Self {
        assert!(config.hop_samples > 0 && config.win_len <= config.n_fft, "invalid STFT configuration {config:?}");
        let fft = RealFftPlanner::<f32>::new().plan_fft_forward(config.n_fft);
        let window = hann_scaled(config.win_len);
        let input = fft.make_input_vec();
        let scratch = fft.make_scratch_vec();
        Self { config, fft, window, input, scratch }
    }

    pub fn config(&self) -> &StftConfig {
        &self.config
    }

    /// A zeroed output buffer of `bins()` complex values.
    pub fn make_output(&self) -> Vec<Complex32> {
        self.fft.make_output_vec()
    }

    /// Transforms one frame. `frame` holds the `win_len` samples under the window (already
    /// zero where outside the signal); `out` receives `bins()` values.
    pub fn transform(&mut self, frame: &[f32], out: &mut [Complex32]) {
        debug_assert_eq!(frame.len(), self.config.win_len);
        for ((d, x), w) in self.input.iter_mut().zip(frame).zip(&self.window) {
            *d = x * w;
        }
        self.input[self.config.win_len..].fill(0.0);
        // Lengths come from the plan itself, so process cannot fail.
        self.fft.process_with_scratch(&mut self.input, out, &mut self.scratch).expect("FFT buffers sized by the plan");
    }
}

/// Both ears' spectra from one complex FFT: the left window as the real part, the right as
/// the imaginary part, then `X_L[k] = (Z[k] + conj Z[N−k]) / 2` and
/// `X_R[k] = (Z[k] − conj Z[N−k]) / 2i`. Same window, scaling and bins as [`Stft`].
///
/// Why not two [`Stft`]s: realfft's real-to-complex post-processing (a twiddle per bin)
/// cost more than its complex FFT of half the size; one complex FFT of `n_fft` and the
/// split above cost ≈ 40 % less for the pair (docs/BENCHMARKS.md). The price is rounding
/// shared between the ears: each ear's spectrum carries ≈ 1e-7 of the louder ear's level
/// (f32 FFT error), far below the −120 dB floor for any signal within full scale. Tested
/// against [`Stft`] on each ear (`stereo_matches_two_real_ffts`). Identical ears give
/// identical spectra (checked, then copied), as two separate transforms would.
#[derive(Clone)]
pub struct StereoStft {
    config: StftConfig,
    fft: Arc<dyn Fft<f32>>,
    window: Vec<f32>,
    buf: Vec<Complex32>,
    scratch: Vec<Complex32>,
}

impl std::fmt::Debug for StereoStft {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StereoStft").field("config", &self.config).finish()
    }
}

impl StereoStft {
    pub fn new(config: StftConfig) -> Self {
        assert!(config.hop_samples > 0 && config.win_len <= config.n_fft, "invalid STFT configuration {config:?}");
        let fft = FftPlanner::<f32>::new().plan_fft_forward(config.n_fft);
        let window = hann_scaled(config.win_len);
        let scratch = vec![Complex32::default(); fft.get_inplace_scratch_len()];
        Self { config, fft, window, buf: vec![Complex32::default(); config.n_fft], scratch }
    }

    pub fn config(&self) -> &StftConfig {
        &self.config
    }

    /// Transforms one frame of each ear (`win_len` samples each) into `out_l`, `out_r`
    /// (`n_fft/2 + 1` bins each). Always inlined (see [`FilterBank::apply`]).
    ///
    /// [`FilterBank::apply`]: crate::dsp::FilterBank::apply
    #[inline(always)]
    pub fn transform(&mut self, left: &[f32], right: &[f32], out_l: &mut [Complex32], out_r: &mut [Complex32]) {
        let (n, win) = (self.config.n_fft, self.config.win_len);
        debug_assert!(left.len() == win && right.len() == win);
        debug_assert!(out_l.len() == n / 2 + 1 && out_r.len() == n / 2 + 1);
        for (((z, l), r), w) in self.buf.iter_mut().zip(left).zip(right).zip(&self.window) {
            *z = Complex32::new(l * w, r * w);
        }
        self.buf[win..].fill(Complex32::default());
        self.fft.process_with_scratch(&mut self.buf, &mut self.scratch);
        #[inline(always)]
        fn split(a: Complex32, mirror: Complex32, ol: &mut Complex32, or: &mut Complex32) {
            let b = mirror.conj();
            let (s, d) = (a + b, a - b);
            *ol = Complex32::new(0.5 * s.re, 0.5 * s.im);
            *or = Complex32::new(0.5 * d.im, -0.5 * d.re);
        }
        let half = n / 2;
        // Bins 0 and n/2 are their own mirrors; bins 1 .. n/2 pair with n−1 down to n/2+1
        // (a reversed zip rather than an index `n − k`, so the loop vectorizes).
        for k in [0, half] {
            split(self.buf[k], self.buf[k], &mut out_l[k], &mut out_r[k]);
        }
        let pairs = self.buf[1..half].iter().zip(self.buf[half + 1..].iter().rev());
        for ((ol, or), (a, m)) in out_l[1..half].iter_mut().zip(out_r[1..half].iter_mut()).zip(pairs) {
            split(*a, *m, ol, or);
        }
        // Identical ears (a mono source, a centred test signal) get identical spectra, so
        // their ITD and ILD are exactly 0, not f32 rounding; the comparison stops at the
        // first differing sample of a real binaural frame.
        if left == right {
            out_r.copy_from_slice(out_l);
        }
    }
}

/// The periodic Hann window with the `1 / win_len` spectrum scaling folded in.
fn hann_scaled(win_len: usize) -> Vec<f32> {
    let scale = 1.0 / win_len as f64;
    (0..win_len)
        .map(|n| {
            let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * n as f64 / win_len as f64).cos();
            (w * scale) as f32
        })
        .collect()
}

/// Collects samples and yields complete frames of `win_len` samples, hop by hop, with the
/// zero lead-in of docs/CONVENTIONS.md §4. Shared by the streaming and the whole-buffer BTFF.
#[derive(Debug, Clone)]
pub struct Framer {
    config: StftConfig,
    /// Pending samples; the next frame's window starts at `buf[pos]`.
    buf: Vec<f32>,
    pos: usize,
    /// Samples pushed so far (not counting the zero lead-in).
    pushed: u64,
    /// Frames emitted so far.
    emitted: u64,
}

impl Framer {
    pub fn new(config: StftConfig) -> Self {
        Self { config, buf: vec![0.0; config.lead()], pos: 0, pushed: 0, emitted: 0 }
    }

    pub fn push(&mut self, x: &[f32]) {
        // Compact what earlier frames consumed (amortized O(1) per sample, never a
        // front-removal per frame: whole files are pushed at once).
        if self.pos > 0 {
            self.buf.drain(..self.pos);
            self.pos = 0;
        }
        self.buf.extend_from_slice(x);
        self.pushed += x.len() as u64;
    }

    /// The next complete frame, if the samples for it have all arrived.
    pub fn next_frame(&mut self) -> Option<&[f32]> {
        self.take(false)
    }

    /// After the input has ended: the remaining frames (zero-padded) up to `ceil(N/hop)`.
    pub fn next_final_frame(&mut self) -> Option<&[f32]> {
        self.take(true)
    }

    fn take(&mut self, flush: bool) -> Option<&[f32]> {
        let win_len = self.config.win_len;
        // `buf` always starts at the next frame's window start (see `advance`).
        let total = self.config.frames(self.pushed as usize) as u64;
        if flush {
            if self.emitted >= total {
                return None;
            }
            if self.buf.len() - self.pos < win_len {
                self.buf.resize(self.pos + win_len, 0.0);
            }
        } else if self.buf.len() - self.pos < win_len {
            return None;
        }
        self.emitted += 1;
        Some(&self.buf[self.pos..self.pos + win_len])
    }

    /// Advances past the frame last returned (call after using it).
    pub fn advance(&mut self) {
        self.pos = (self.pos + self.config.hop_samples).min(self.buf.len());
    }

    pub fn frames_emitted(&self) -> u64 {
        self.emitted
    }

    pub fn samples_pushed(&self) -> u64 {
        self.pushed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Naive DFT of the windowed, scaled frame (the reference of RustFFT's own tests).
    fn naive(frame: &[f32], cfg: &StftConfig) -> Vec<(f64, f64)> {
        let n = cfg.n_fft as f64;
        (0..cfg.bins())
            .map(|k| {
                let mut re = 0.0;
                let mut im = 0.0;
                for (i, x) in frame.iter().enumerate() {
                    let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / cfg.win_len as f64).cos();
                    let a = -2.0 * std::f64::consts::PI * (k * i) as f64 / n;
                    re += f64::from(*x) * w * a.cos();
                    im += f64::from(*x) * w * a.sin();
                }
                (re / cfg.win_len as f64, im / cfg.win_len as f64)
            })
            .collect()
    }

    #[test]
    fn fft_matches_naive_dft() {
        let cfg = StftConfig::default();
        let mut stft = cfg.init();
        // Fixed pseudo-random frame (LCG), as RustFFT's accuracy tests use a fixed seed.
        let mut s = 12345u64;
        let frame: Vec<f32> = (0..cfg.win_len)
            .map(|_| {
                s = crate::rng::lcg(s);
                ((s >> 33) as f64 / (1u64 << 31) as f64 - 0.5) as f32
            })
            .collect();
        let mut out = stft.make_output();
        stft.transform(&frame, &mut out);
        let reference = naive(&frame, &cfg);
        for (k, (o, (re, im))) in out.iter().zip(reference).enumerate() {
            assert!((f64::from(o.re) - re).abs() < 2e-6 && (f64::from(o.im) - im).abs() < 2e-6, "bin {k}");
        }
    }

    #[test]
    fn stereo_matches_two_real_ffts() {
        let cfg = StftConfig::default();
        let (mut single, mut stereo) = (cfg.init(), StereoStft::new(cfg));
        let mut s = 99u64;
        let mut rand = || {
            s = crate::rng::lcg(s);
            ((s >> 33) as f64 / (1u64 << 31) as f64 - 0.5) as f32
        };
        // Noise in both ears; then one ear silent beside a loud one (the shared-rounding case).
        let l: Vec<f32> = (0..cfg.win_len).map(|_| rand()).collect();
        let r: Vec<f32> = (0..cfg.win_len).map(|_| 0.01 * rand()).collect();
        let zero = vec![0.0f32; cfg.win_len];
        for (a, b) in [(&l, &r), (&zero, &l), (&l, &zero)] {
            let (mut want_l, mut want_r) = (single.make_output(), single.make_output());
            single.transform(a, &mut want_l);
            single.transform(b, &mut want_r);
            let (mut got_l, mut got_r) = (single.make_output(), single.make_output());
            stereo.transform(a, b, &mut got_l, &mut got_r);
            for (want, got) in [(&want_l, &got_l), (&want_r, &got_r)] {
                for (k, (w, g)) in want.iter().zip(got.iter()).enumerate() {
                    assert!((w - g).norm() < 1e-7, "bin {k}: {g} vs {w}");
                }
            }
            // A silent ear stays below the −120 dB floor (1e-6) however loud the other is.
            if a == &zero {
                assert!(got_l.iter().all(|p| p.norm() < 1e-6));
            }
        }
        assert!(got_is_real_at_dc_and_nyquist(&mut stereo, &l, &r));
    }

    fn got_is_real_at_dc_and_nyquist(stereo: &mut StereoStft, l: &[f32], r: &[f32]) -> bool {
        let n = stereo.config().bins();
        let (mut a, mut b) = (vec![Complex32::default(); n], vec![Complex32::default(); n]);
        stereo.transform(l, r, &mut a, &mut b);
        [a[0], a[n - 1], b[0], b[n - 1]].iter().all(|z| z.im == 0.0)
    }

    #[test]
    fn framer_counts_and_positions() {
        let cfg = StftConfig::default();
        for n in [0usize, 1, 639, 640, 641, 1280, 5000] {
            let x: Vec<f32> = (1..=n).map(|i| i as f32).collect();
            let mut fr = Framer::new(cfg);
            fr.push(&x);
            let mut starts = Vec::new();
            loop {
                let f = match fr.next_frame() {
                    Some(f) => f.to_vec(),
                    None => match fr.next_final_frame() {
                        Some(f) => f.to_vec(),
                        None => break,
                    },
                };
                // Frame m starts at 640m − 320: its first non-zero value tells where.
                starts.push(f);
                fr.advance();
            }
            assert_eq!(starts.len(), cfg.frames(n), "n = {n}");
            for (m, f) in starts.iter().enumerate() {
                for (j, v) in f.iter().enumerate() {
                    let idx = (640 * m + j) as i64 - 320;
                    let expect = if idx >= 0 && (idx as usize) < n { (idx + 1) as f32 } else { 0.0 };
                    assert_eq!(*v, expect, "n = {n}, frame {m}, offset {j}");
                }
            }
        }
    }
}

//! Normalized triangular filter banks (the `Mel[]` operator of docs/BTFF.md, thesis Eq. 4.5).
//!
//! `n_bands + 2` points equally spaced on the chosen scale (mel: `m = 1127·ln(1 + f/700)`,
//! or linear Hz) from the sub-map's lower to its upper frequency; band b is the triangle
//! over points b, b+1, b+2 evaluated at the FFT bin centres, **normalized** so its weights
//! sum to 1 (a constant maps to the same constant). A band whose triangle holds no bin
//! centre takes the value linearly interpolated between the two bins around its centre
//! frequency. Every band is therefore a convex combination of bins: no band is empty and
//! no NaN can appear from finite input.

use serde::{Deserialize, Serialize};

/// Spacing of the band edges.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BandScale {
    /// Mel scale, `m = 1127·ln(1 + f/700)` (HTK).
    #[default]
    Mel,
    /// Equal widths in Hz (thesis §7.3: keeps the N2 notch of the SC-map resolvable).
    Linear,
}

impl BandScale {
    fn warp(self, f: f64) -> f64 {
        match self {
            Self::Mel => 1127.0 * (1.0 + f / 700.0).ln(),
            Self::Linear => f,
        }
    }

    fn unwarp(self, m: f64) -> f64 {
        match self {
            Self::Mel => 700.0 * ((m / 1127.0).exp() - 1.0),
            Self::Linear => m,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Band {
    /// First bin (relative to the bank's first bin) with a non-zero weight.
    start: usize,
    weights: Vec<f32>,
    /// True when no bin centre fell inside the triangle and the band interpolates.
    interpolated: bool,
}

/// A bank of `n_bands` normalized bands over the FFT bins `first_bin ..= last_bin`.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterBank {
    first_bin: usize,
    last_bin: usize,
    bands: Vec<Band>,
    /// Centre frequency of each band, Hz.
    centres: Vec<f64>,
}

impl FilterBank {
    /// Builds the bank for bins `first_bin ..= last_bin` of an FFT whose bins are `bin_hz`
    /// apart, with band points from `f_lo` to `f_hi` Hz.
    pub fn new(
        scale: BandScale,
        n_bands: usize,
        f_lo: f64,
        f_hi: f64,
        bin_hz: f64,
        first_bin: usize,
        last_bin: usize,
    ) -> Self {
        assert!(n_bands > 0 && f_hi > f_lo && last_bin >= first_bin, "invalid filter bank");
        let (m_lo, m_hi) = (scale.warp(f_lo), scale.warp(f_hi));
        let step = (m_hi - m_lo) / (n_bands + 1) as f64;
        let points: Vec<f64> = (0..n_bands + 2).map(|j| scale.unwarp(m_lo + step * j as f64)).collect();
        let freq = |k: usize| k as f64 * bin_hz;
        let mut bands = Vec::with_capacity(n_bands);
        for b in 0..n_bands {
            let (lo, c, hi) = (points[b], points[b + 1], points[b + 2]);
            let mut start = None;
            let mut weights = Vec::new();
            for k in first_bin..=last_bin {
                let f = freq(k);
                let w = if f <= lo || f >= hi {
                    0.0
                } else if f <= c {
                    (f - lo) / (c - lo)
                } else {
                    (hi - f) / (hi - c)
                };
                if w > 0.0 {
                    start.get_or_insert(k - first_bin);
                    weights.push(w);
                } else if start.is_some() {
                    break;
                }
            }
            let band = match start {
                Some(start) => {
                    let sum: f64 = weights.iter().sum();
                    Band { start, weights: weights.iter().map(|w| (w / sum) as f32).collect(), interpolated: false }
                }
                None => {
                    // No bin centre inside the triangle: interpolate at the centre frequency.
                    let pos = (c / bin_hz).clamp(first_bin as f64, last_bin as f64);
                    let k0 = (pos.floor() as usize).min(last_bin.saturating_sub(1)).max(first_bin);
                    if k0 == last_bin {
                        Band { start: k0 - first_bin, weights: vec![1.0], interpolated: true }
                    } else {
                        let a = (pos - k0 as f64).clamp(0.0, 1.0);
                        Band { start: k0 - first_bin, weights: vec![(1.0 - a) as f32, a as f32], interpolated: true }
                    }
                }
            };
            bands.push(band);
        }
        let centres = points[1..=n_bands].to_vec();
        Self { first_bin, last_bin, bands, centres }
    }

    /// Number of bands.
    pub fn len(&self) -> usize {
        self.bands.len()
    }

    pub fn is_empty(&self) -> bool {
        self.bands.is_empty()
    }

    /// The bins this bank reads: `first_bin ..= last_bin`.
    pub fn bin_range(&self) -> std::ops::RangeInclusive<usize> {
        self.first_bin..=self.last_bin
    }

    /// Centre frequency of each band in Hz (for axes and for reading VAM against a map).
    pub fn centres_hz(&self) -> &[f64] {
        &self.centres
    }

    /// Whether band `b` holds no bin centre and interpolates at its centre frequency.
    pub fn is_interpolated(&self, b: usize) -> bool {
        self.bands[b].interpolated
    }

    /// Applies the bank. `values[i]` is the value at bin `first_bin + i`; `out` gets one
    /// value per band. Always inlined, so that it is vectorized with the caller's target
    /// features (the BTFF's AVX2 path).
    #[inline(always)]
    pub fn apply(&self, values: &[f32], out: &mut [f32]) {
        debug_assert!(values.len() > self.last_bin - self.first_bin);
        for (o, band) in out.iter_mut().zip(&self.bands) {
            *o = dot(&values[band.start..band.start + band.weights.len()], &band.weights);
        }
    }

    /// Dense weight matrix (bands × bins), for tests and plots.
    pub fn dense(&self) -> Vec<Vec<f32>> {
        let n = self.last_bin - self.first_bin + 1;
        self.bands
            .iter()
            .map(|b| {
                let mut row = vec![0.0; n];
                row[b.start..b.start + b.weights.len()].copy_from_slice(&b.weights);
                row
            })
            .collect()
    }
}

/// Dot product with 8 independent accumulators: a single running sum is bound by the
/// latency of each addition (it was a third of the BTFF's time); this form vectorizes.
/// The summation order is fixed, so results are deterministic on every platform.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let mut s: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    let mut acc = [0.0f32; 8];
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    for v in acc {
        s += v;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn banks() -> Vec<FilterBank> {
        let hz = 15.625;
        vec![
            FilterBank::new(BandScale::Mel, 64, 0.0, 16_000.0, hz, 0, 1024),
            FilterBank::new(BandScale::Mel, 64, 15.625, 1500.0, hz, 1, 96),
            FilterBank::new(BandScale::Mel, 64, 5000.0, 16_000.0, hz, 320, 1024),
            FilterBank::new(BandScale::Linear, 64, 5000.0, 16_000.0, hz, 320, 1024),
        ]
    }

    #[test]
    fn constant_maps_to_the_same_constant_in_every_band() {
        for bank in banks() {
            let n = bank.bin_range().count();
            for c in [-120.0f32, 0.0, 3.25, 57.0] {
                let mut out = vec![f32::NAN; 64];
                bank.apply(&vec![c; n], &mut out);
                for (b, v) in out.iter().enumerate() {
                    assert!((v - c).abs() <= 1e-4 * c.abs().max(1.0), "band {b}: {v} vs {c}");
                }
            }
        }
    }

    #[test]
    fn weights_are_convex_and_bands_move_up_in_frequency() {
        for bank in banks() {
            let dense = bank.dense();
            let mut last_centroid = f64::NEG_INFINITY;
            for (b, row) in dense.iter().enumerate() {
                assert!(row.iter().all(|w| *w >= 0.0));
                assert!((row.iter().sum::<f32>() - 1.0).abs() < 1e-5, "band {b} sum");
                let centroid: f64 = row.iter().enumerate().map(|(i, w)| i as f64 * f64::from(*w)).sum();
                assert!(centroid >= last_centroid - 1e-9, "band {b} centroid goes down");
                last_centroid = centroid;
            }
            // Centres are strictly increasing and inside the range.
            assert!(bank.centres_hz().windows(2).all(|w| w[1] > w[0]));
        }
    }

    #[test]
    fn narrow_low_bands_interpolate_at_their_centre() {
        // 64 mel bands over 15.6–500 Hz: the lowest triangles are narrower than a bin.
        let bank = &FilterBank::new(BandScale::Mel, 64, 15.625, 500.0, 15.625, 1, 32);
        let n = bank.bin_range().count();
        // A linear ramp over frequency: the interpolated band must read the ramp at its centre.
        let ramp: Vec<f32> = (0..n).map(|i| (1 + i) as f32 * 15.625).collect();
        let mut out = vec![0.0; 64];
        bank.apply(&ramp, &mut out);
        let mut interpolated = 0;
        for b in 0..bank.len() {
            if bank.is_interpolated(b) {
                interpolated += 1;
                let c = bank.centres_hz()[b];
                assert!((f64::from(out[b]) - c).abs() < 1e-2, "band {b}: {} vs centre {c}", out[b]);
            }
        }
        assert!(interpolated > 0, "expected some sub-bin bands at the bottom of the range");
    }

    #[test]
    fn mel_points_follow_eq_4_5() {
        let bank = FilterBank::new(BandScale::Mel, 64, 0.0, 16_000.0, 15.625, 0, 1024);
        let mel = |f: f64| 1127.0 * (1.0 + f / 700.0).ln();
        let step = mel(16_000.0) / 65.0;
        for (b, c) in bank.centres_hz().iter().enumerate() {
            assert!((mel(*c) - step * (b + 1) as f64).abs() < 1e-6);
        }
    }
}

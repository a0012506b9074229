//! HRTF cues for the "HRTF cue explorer" (thesis Figs. 4.2, 4.4 and 4.7): the interaural
//! time difference (ITD) of an HRIR pair, magnitude and interaural level difference (ILD)
//! spectra, and spectral notches (N1, N2) on the median plane.
//!
//! Sign conventions (docs/CONVENTIONS.md §2): azimuth 0° front, +90° right, −90° left, 180°
//! back; elevation +90° top. **ITD in ms is positive when the source is on the right** (the
//! left ear's impulse response lags the right one); **ILD in dB is positive when the right ear
//! is louder**.
//!
//! Pure computation (no I/O), wasm-clean. Every function is total: empty, silent or
//! non-finite input gives a defined, finite result (ITD 0.0, the −120 dB floor, or an empty
//! `Vec`), never a panic or NaN.

use crate::geometry::Direction;
use realfft::num_complex::Complex;
use realfft::RealFftPlanner;
use serde::{Deserialize, Serialize};

use super::HrirSet;

/// A spectral notch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Notch {
    /// Centre frequency of the notch, Hz: the frequency of its lowest bin (the middle bin of a
    /// flat bottom).
    pub hz: f32,
    /// Prominence in dB, > 0: how far the notch lies below the lower of the highest points on
    /// either side before a deeper minimum (see [`notches`]).
    pub depth_db: f32,
}

/// Floor of every magnitude spectrum, dB (|H| = 1e-6).
pub const FLOOR_DB: f32 = -120.0;

/// The ITD search range, ± this many ms.
pub const ITD_MAX_MS: f32 = 1.0;

/// Low-pass applied (to the cross-power spectrum) before the ITD is read off: weight 1 up to
/// this frequency, Hz …
pub const ITD_LOWPASS_PASS_HZ: f32 = 1000.0;
/// … falling as a raised cosine through 0.5 at 1.5 kHz to 0 at this frequency, Hz.
pub const ITD_LOWPASS_STOP_HZ: f32 = 2000.0;

/// Band searched for N1 and N2 by [`median_plane_notches`], Hz.
pub const NOTCH_BAND_HZ: (f32, f32) = (4000.0, 16000.0);

/// Smoothing used by [`median_plane_notches`], octaves.
pub const NOTCH_SMOOTH_OCTAVES: f32 = 1.0 / 6.0;

/// ITD of an HRIR pair in **ms**, **positive when the source is on the right** (the left ear's
/// IR lags the right ear's): the lag τ that maximizes the interaural cross-correlation
/// `r(τ) = Σₙ left[n]·right[n − τ]` within ±1 ms ([`ITD_MAX_MS`]), refined to a fraction of a
/// sample by fitting a parabola through the maximum and its two neighbours.
///
/// Choice: both IRs are low-passed first — the cross-power spectrum is weighted by 1 up to
/// 1 kHz, a raised cosine through 0.5 at 1.5 kHz and 0 from 2 kHz, which is the same as
/// filtering both ears with one zero-phase low-pass, so it adds no delay. The ITD is a
/// low-frequency cue (the duplex theory); above ~1.5 kHz the head shadow and the pinna make
/// the contralateral IR's fine structure unlike the ipsilateral one and the broadband
/// correlation peak jumps between cycles, while the low-passed peak is broad and smooth, so
/// the parabolic refinement is accurate too. A pair of delayed impulses gives the delay
/// exactly.
///
/// Returns 0.0 when either IR is empty or silent, `rate` is 0, or the input is not finite.
/// The IRs may have different lengths.
pub fn itd_ms(left: &[f32], right: &[f32], rate: u32) -> f32 {
    itd_with(&mut RealFftPlanner::new(), left, right, rate)
}

fn itd_with(planner: &mut RealFftPlanner<f32>, left: &[f32], right: &[f32], rate: u32) -> f32 {
    if left.is_empty() || right.is_empty() || rate == 0 {
        return 0.0;
    }
    let energy = |x: &[f32]| x.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>();
    let (el, er) = (energy(left), energy(right));
    if !(el > 0.0 && er > 0.0 && el.is_finite() && er.is_finite()) {
        return 0.0;
    }
    let max_lag = ((f64::from(rate) * f64::from(ITD_MAX_MS) / 1000.0).floor() as usize).max(1);
    // Zero padding that keeps every lag within ±max_lag free of circular wrap-around.
    let n = (left.len() + right.len() + 2 * max_lag + 2).next_power_of_two();
    let r2c = planner.plan_fft_forward(n);
    let c2r = planner.plan_fft_inverse(n);
    let spectrum = |x: &[f32]| -> Option<Vec<Complex<f32>>> {
        let mut time = r2c.make_input_vec();
        time[..x.len()].copy_from_slice(x);
        let mut spec = r2c.make_output_vec();
        r2c.process(&mut time, &mut spec).ok()?;
        Some(spec)
    };
    let (Some(l), Some(r)) = (spectrum(left), spectrum(right)) else {
        return 0.0;
    };
    let bin_hz = rate as f32 / n as f32;
    let mut cross: Vec<Complex<f32>> =
        l.iter().zip(&r).enumerate().map(|(k, (a, b))| a * b.conj() * itd_lowpass(k as f32 * bin_hz)).collect();
    // DC and Nyquist of a real signal's spectrum are real; make it exact for the inverse FFT.
    let last = cross.len() - 1;
    cross[0].im = 0.0;
    cross[last].im = 0.0;
    let mut corr = c2r.make_output_vec();
    if c2r.process(&mut cross, &mut corr).is_err() {
        return 0.0;
    }
    // r(τ) for τ = −max_lag ..= max_lag (negative lags wrap to the end of the buffer).
    let at = |tau: isize| -> f32 { corr[if tau >= 0 { tau as usize } else { (n as isize + tau) as usize }] };
    let lags: Vec<f32> = (-(max_lag as isize)..=max_lag as isize).map(at).collect();
    let Some((best, &peak)) = lags.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return 0.0;
    };
    if !peak.is_finite() {
        return 0.0;
    }
    let mut lag = best as f32 - max_lag as f32;
    if best > 0 && best + 1 < lags.len() {
        let (a, b, c) = (lags[best - 1], peak, lags[best + 1]);
        let denom = a - 2.0 * b + c;
        if denom < 0.0 {
            let delta = (0.5 * (a - c) / denom).clamp(-0.5, 0.5);
            if delta.is_finite() {
                lag += delta;
            }
        }
    }
    let ms = lag * 1000.0 / rate as f32;
    if ms.is_finite() {
        ms
    } else {
        0.0
    }
}

/// Weight of the ITD low-pass at `hz` (see [`itd_ms`]).
fn itd_lowpass(hz: f32) -> f32 {
    if hz <= ITD_LOWPASS_PASS_HZ {
        1.0
    } else if hz >= ITD_LOWPASS_STOP_HZ {
        0.0
    } else {
        let x = (hz - ITD_LOWPASS_PASS_HZ) / (ITD_LOWPASS_STOP_HZ - ITD_LOWPASS_PASS_HZ);
        0.5 * (1.0 + (std::f32::consts::PI * x).cos())
    }
}

/// Frequencies in Hz of the `fft_len / 2 + 1` bins of an `fft_len`-point real FFT at `rate`:
/// bin k is `k · rate / fft_len`, from 0 up to `rate / 2` (the last bin is exactly `rate / 2`
/// for an even `fft_len`; for an odd one it is the highest bin below). Empty for `fft_len` 0.
pub fn bin_hz(fft_len: usize, rate: u32) -> Vec<f32> {
    if fft_len == 0 {
        return Vec::new();
    }
    let step = f64::from(rate) / fft_len as f64;
    (0..fft_len / 2 + 1).map(|k| (k as f64 * step) as f32).collect()
}

/// Magnitude spectrum in **dB**, `20·log10(max(|H|, 1e-6))` (so never below −120 dB,
/// [`FLOOR_DB`]), of `ir` zero-padded to `fft_len` (an `ir` longer than `fft_len` is cut to
/// its first `fft_len` taps), on the `fft_len / 2 + 1` bins of [`bin_hz`]. No normalization:
/// a unit impulse gives 0 dB.
///
/// `smooth_octaves` > 0 smooths over a constant fraction of an octave: bin k becomes the mean
/// **power** `|H|²` of the bins whose frequency lies within `f_k · 2^(±smooth_octaves/2)`
/// (rectangular window; the DC bin and bins whose window holds only themselves are left as
/// they are). 0 (or a negative or non-finite value) = no smoothing. The smoothing works on
/// bin ratios, so `rate` does not change the result; it is taken for symmetry with
/// [`bin_hz`].
///
/// Empty for `fft_len` 0; −120 dB everywhere for an empty or silent `ir`. Non-finite taps
/// are read as 0.
pub fn magnitude_db(ir: &[f32], fft_len: usize, rate: u32, smooth_octaves: f32) -> Vec<f32> {
    let _ = rate;
    magnitude_with(&mut RealFftPlanner::new(), ir, fft_len, smooth_octaves)
}

fn magnitude_with(planner: &mut RealFftPlanner<f32>, ir: &[f32], fft_len: usize, smooth_octaves: f32) -> Vec<f32> {
    if fft_len == 0 {
        return Vec::new();
    }
    let bins = fft_len / 2 + 1;
    let taps = ir.len().min(fft_len);
    if ir[..taps].iter().all(|v| *v == 0.0 || !v.is_finite()) {
        return vec![FLOOR_DB; bins];
    }
    let r2c = planner.plan_fft_forward(fft_len);
    let mut time = r2c.make_input_vec();
    for (t, v) in time.iter_mut().zip(&ir[..taps]) {
        *t = if v.is_finite() { *v } else { 0.0 };
    }
    let mut spec = r2c.make_output_vec();
    if r2c.process(&mut time, &mut spec).is_err() {
        return vec![FLOOR_DB; bins];
    }
    let power: Vec<f64> = spec.iter().map(|c| f64::from(c.re).powi(2) + f64::from(c.im).powi(2)).collect();
    let power =
        if smooth_octaves > 0.0 && smooth_octaves.is_finite() { smooth_power(&power, smooth_octaves) } else { power };
    power.iter().map(|p| power_to_db(*p)).collect()
}

/// `10·log10(max(p, 1e-12))`, i.e. `20·log10(max(|H|, 1e-6))`; the floor for non-finite `p`.
fn power_to_db(p: f64) -> f32 {
    if p.is_finite() {
        (10.0 * p.max(1e-12).log10()) as f32
    } else {
        FLOOR_DB
    }
}

/// Fractional-octave smoothing of a power spectrum on uniformly spaced bins (bin k at k·Δf):
/// the mean over bins within k·2^(±octaves/2).
fn smooth_power(power: &[f64], octaves: f32) -> Vec<f64> {
    let n = power.len();
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0f64);
    for p in power {
        prefix.push(prefix[prefix.len() - 1] + p);
    }
    let half = 2f64.powf(f64::from(octaves) / 2.0);
    (0..n)
        .map(|k| {
            let kf = k as f64;
            let lo = ((kf / half).ceil() as usize).min(k);
            let hi = ((kf * half).floor() as usize).clamp(k, n - 1);
            (prefix[hi + 1] - prefix[lo]) / (hi + 1 - lo) as f64
        })
        .collect()
}

/// ILD spectrum of a pair in **dB, positive when the right ear is louder**:
/// `magnitude_db(right) − magnitude_db(left)` on the same bins (see [`magnitude_db`] for the
/// padding, smoothing and the −120 dB floor: two silent ears give 0 dB). Empty for
/// `fft_len` 0.
pub fn ild_db(left: &[f32], right: &[f32], fft_len: usize, rate: u32, smooth_octaves: f32) -> Vec<f32> {
    let _ = rate;
    let mut planner = RealFftPlanner::new();
    let l = magnitude_with(&mut planner, left, fft_len, smooth_octaves);
    let r = magnitude_with(&mut planner, right, fft_len, smooth_octaves);
    r.iter().zip(&l).map(|(r, l)| r - l).collect()
}

/// Spectral notches of `mag_db` (dB on the bins `hz`, ascending; when the lengths differ the
/// shorter one counts), sorted by frequency.
///
/// A notch is a local minimum inside the range `lo_hz ..= hi_hz`: a bin (or a flat run of equal bins)
/// whose neighbours on both sides, also inside the range, are higher. Its depth (prominence,
/// dB, > 0) is measured within the range: walking away from the minimum on each side until a
/// point deeper than it (or the end of the range), take the highest point on each side; the
/// depth is the lower of the two highs minus the minimum. Only notches with depth ≥
/// `min_depth_db` are returned (and never one of depth 0). [`Notch::hz`] is the bin's
/// frequency (the middle bin of a flat run).
///
/// Empty when nothing qualifies, the input is empty, the range is empty or the threshold is
/// NaN; non-finite values never form or bound a notch.
pub fn notches(hz: &[f32], mag_db: &[f32], lo_hz: f32, hi_hz: f32, min_depth_db: f32) -> Vec<Notch> {
    let n = hz.len().min(mag_db.len());
    // The bins inside the range, as one contiguous window (hz is ascending).
    let inside: Vec<usize> = (0..n).filter(|&i| hz[i] >= lo_hz && hz[i] <= hi_hz).collect();
    let (Some(&first), Some(&last)) = (inside.first(), inside.last()) else {
        return Vec::new();
    };
    let m = &mag_db[first..=last];
    let h = &hz[first..=last];
    let mut out = Vec::new();
    let mut i = 1;
    while i + 1 < m.len() {
        let v = m[i];
        // The flat run of bins equal to m[i].
        let mut j = i;
        while j + 1 < m.len() && m[j + 1] == v {
            j += 1;
        }
        if v.is_finite() && j + 1 < m.len() && m[i - 1] > v && m[j + 1] > v {
            // Walk on while the points are not deeper than the minimum (NaN is walked over).
            let not_deeper = |x: &f32| x.is_nan() || *x >= v;
            let left_high =
                m[..i].iter().rev().take_while(|x| not_deeper(x)).filter(|x| x.is_finite()).fold(v, |a, b| a.max(*b));
            let right_high =
                m[j + 1..].iter().take_while(|x| not_deeper(x)).filter(|x| x.is_finite()).fold(v, |a, b| a.max(*b));
            let depth = left_high.min(right_high) - v;
            if depth > 0.0 && depth >= min_depth_db && depth.is_finite() {
                out.push(Notch { hz: h[(i + j) / 2], depth_db: depth });
            }
        }
        i = j + 1;
    }
    out
}

/// ITD vs azimuth on one elevation ring (thesis Fig. 4.2): `(azimuth °, ITD ms)` for every
/// direction of `set` whose elevation is within 0.5° of `elevation`, sorted by azimuth in
/// (−180, 180]. The ITD is [`itd_ms`] (positive = source on the right). Empty when no
/// direction lies on the ring.
pub fn itd_vs_azimuth(set: &HrirSet, elevation: f32) -> Vec<(f32, f32)> {
    let mut planner = RealFftPlanner::new();
    let mut out: Vec<(f32, f32)> = set
        .select(|d| (d.elevation - elevation).abs() <= 0.5)
        .into_iter()
        .filter_map(|i| {
            let (l, r) = set.pair(i).ok()?;
            Some((set.directions()[i].azimuth, itd_with(&mut planner, l, r, set.sample_rate())))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// A direction and its front/back twin on one cone of confusion, in one HRIR set: what the
/// interaural cues say of each and how far their ear spectra differ. Teaching: the twin has
/// nearly the same ITD (a spherical head would give the same ITD and ILD); a real head's
/// pinna shades sounds from behind, so the ILD can differ by a few dB, and the ear spectra at
/// 4–16 kHz differ by several dB: those spectral cues are what tells front from back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontBackTwin {
    /// The set's measured directions nearest to the asked one and to its twin.
    pub direction: Direction,
    pub twin: Direction,
    /// [`itd_ms`] of each (ms, + = right).
    pub itd_ms: [f32; 2],
    /// Mean ILD (dB, + = right) of each: the mean of its 1/6-octave [`ild_db`] spectrum over
    /// 0.3–16 kHz.
    pub ild_db: [f32; 2],
    /// RMS difference (dB) of the 1/6-octave magnitude spectra of the two directions over
    /// [`TWIN_BAND_HZ`], the mean of the two ears' values.
    pub spectral_db: f32,
}

/// The band where the pinna shapes the spectrum (Hz): the twin's spectral difference is
/// measured here.
pub const TWIN_BAND_HZ: (f32, f32) = (4_000.0, 16_000.0);

/// [`FrontBackTwin`] of `d` (azimuth θ) and `Direction::new(180° − θ, elevation)`, the
/// mirror image across the frontal plane, each snapped to the set's nearest measurement.
/// `None` for an empty set or when the two snap to the same measurement (e.g. at ±90°).
pub fn front_back_twin(set: &HrirSet, d: Direction, fft_len: usize) -> Option<FrontBackTwin> {
    if set.is_empty() {
        return None;
    }
    let (ia, ib) = (set.nearest(d), set.nearest(Direction::new(180.0 - d.azimuth, d.elevation)));
    if ia == ib {
        return None;
    }
    let rate = set.sample_rate();
    let hz = bin_hz(fft_len, rate);
    let mut planner = RealFftPlanner::new();
    let band = |lo: f32, hi: f32| -> Vec<usize> { (0..hz.len()).filter(|&k| hz[k] >= lo && hz[k] <= hi).collect() };
    let (ild_band, pinna_band) = (band(300.0, 16_000.0), band(TWIN_BAND_HZ.0, TWIN_BAND_HZ.1));
    let mut itd = [0.0; 2];
    let mut ild = [0.0; 2];
    let mut mags: Vec<[Vec<f32>; 2]> = Vec::with_capacity(2);
    for (n, i) in [ia, ib].into_iter().enumerate() {
        let (l, r) = set.pair(i).ok()?;
        itd[n] = itd_with(&mut planner, l, r, rate);
        let (ml, mr) =
            (magnitude_with(&mut planner, l, fft_len, 1.0 / 6.0), magnitude_with(&mut planner, r, fft_len, 1.0 / 6.0));
        ild[n] = ild_band.iter().map(|&k| mr[k] - ml[k]).sum::<f32>() / ild_band.len().max(1) as f32;
        mags.push([ml, mr]);
    }
    let rms = |a: &[f32], b: &[f32]| {
        (pinna_band.iter().map(|&k| (a[k] - b[k]).powi(2)).sum::<f32>() / pinna_band.len().max(1) as f32).sqrt()
    };
    let spectral_db = 0.5 * (rms(&mags[0][0], &mags[1][0]) + rms(&mags[0][1], &mags[1][1]));
    Some(FrontBackTwin {
        direction: set.directions()[ia],
        twin: set.directions()[ib],
        itd_ms: itd,
        ild_db: ild,
        spectral_db,
    })
}

/// The median plane as a polar angle φ in degrees: directions with azimuth within 0.5° of 0°
/// (front, φ = elevation) or of 180° (back, φ = 180° − elevation). A direction at a pole
/// (elevation within 0.5° of ±90°, where azimuth means nothing) is on it whatever its stored
/// azimuth: the top is φ = 90, the bottom φ = −90. Returns `(φ °, direction index)` sorted by
/// φ (ties by index): φ runs from below-front through the top to below-back, e.g. −40 … 220
/// for the MIT KEMAR set. Empty when no direction lies on the median plane.
pub fn median_plane(set: &HrirSet) -> Vec<(f32, usize)> {
    let mut out: Vec<(f32, usize)> = set
        .directions()
        .iter()
        .enumerate()
        .filter_map(|(i, d)| {
            let phi = if d.elevation >= 89.5 {
                90.0
            } else if d.elevation <= -89.5 {
                -90.0
            } else if d.azimuth.abs() <= 0.5 {
                d.elevation
            } else if d.azimuth.abs() >= 179.5 {
                180.0 - d.elevation
            } else {
                return None;
            };
            Some((phi, i))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    out
}

/// N1 and N2 on the median plane (thesis Fig. 4.7): for every direction of [`median_plane`],
/// `(φ °, notches)` where `notches` are the lowest-frequency two (fewer if there are fewer)
/// [`notches`] between 4 and 16 kHz ([`NOTCH_BAND_HZ`]) with depth ≥ `min_depth_db` of the
/// **left** ear's magnitude spectrum ([`magnitude_db`] with `fft_len` points and 1/6-octave
/// smoothing, [`NOTCH_SMOOTH_OCTAVES`]). Sorted by φ like [`median_plane`].
pub fn median_plane_notches(set: &HrirSet, fft_len: usize, min_depth_db: f32) -> Vec<(f32, Vec<Notch>)> {
    let mut planner = RealFftPlanner::new();
    let hz = bin_hz(fft_len, set.sample_rate());
    median_plane(set)
        .into_iter()
        .map(|(phi, i)| {
            let found = match set.pair(i) {
                Ok((left, _)) => {
                    let mag = magnitude_with(&mut planner, left, fft_len, NOTCH_SMOOTH_OCTAVES);
                    let mut n = notches(&hz, &mag, NOTCH_BAND_HZ.0, NOTCH_BAND_HZ.1, min_depth_db);
                    n.truncate(2);
                    n
                }
                Err(_) => Vec::new(),
            };
            (phi, found)
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::geometry::Direction;

    const RATE: u32 = 32_000;

    fn impulse(len: usize, at: usize) -> Vec<f32> {
        let mut v = vec![0.0; len];
        v[at] = 1.0;
        v
    }

    /// A Hann-windowed sinc impulse centred at the fractional sample `centre`.
    fn sinc_impulse(len: usize, centre: f64) -> Vec<f32> {
        let half = 24.0;
        (0..len)
            .map(|n| {
                let t = n as f64 - centre;
                if t.abs() >= half {
                    return 0.0;
                }
                let s =
                    if t.abs() < 1e-12 { 1.0 } else { (std::f64::consts::PI * t).sin() / (std::f64::consts::PI * t) };
                let w = 0.5 * (1.0 + (std::f64::consts::PI * t / half).cos());
                (s * w) as f32
            })
            .collect()
    }

    #[test]
    fn itd_of_delayed_impulses() {
        for k in [0usize, 1, 3, 7, 12, 20, 30] {
            let right = impulse(96, 10);
            let left = impulse(96, 10 + k);
            let want = k as f32 / 32.0;
            let got = itd_ms(&left, &right, RATE);
            assert!((got - want).abs() < 0.01, "left lags {k} samples: ITD {got} ms, want +{want}");
            let got = itd_ms(&right, &left, RATE);
            assert!((got + want).abs() < 0.01, "right lags {k} samples: ITD {got} ms, want -{want}");
        }
        // Different lengths and a gain difference do not matter.
        let got = itd_ms(&impulse(50, 14), &[0.0, 0.0, 0.0, 0.0, 0.3], RATE);
        assert!((got - 10.0 / 32.0).abs() < 0.01, "{got}");
    }

    #[test]
    fn itd_of_fractional_delay() {
        for d in [3.4f64, -3.4, 0.5, 11.75] {
            let right = sinc_impulse(128, 50.0);
            let left = sinc_impulse(128, 50.0 + d);
            let want = (d / 32.0) as f32;
            let got = itd_ms(&left, &right, RATE);
            assert!((got - want).abs() < 0.01, "left lags {d} samples: ITD {got} ms, want {want}");
        }
    }

    #[test]
    fn itd_is_total() {
        assert_eq!(itd_ms(&[], &[], RATE), 0.0);
        assert_eq!(itd_ms(&[1.0], &[], RATE), 0.0);
        assert_eq!(itd_ms(&[0.0; 64], &[0.0; 64], RATE), 0.0);
        assert_eq!(itd_ms(&impulse(8, 1), &impulse(8, 2), 0), 0.0);
        assert_eq!(itd_ms(&[f32::NAN, 1.0], &[1.0, 0.0], RATE), 0.0);
        assert!(itd_ms(&[1.0], &[1.0], RATE).abs() < 1e-6);
        assert!(itd_ms(&[1.0], &[1.0], 1).is_finite());
    }

    #[test]
    fn bins_end_at_nyquist() {
        let hz = bin_hz(2048, RATE);
        assert_eq!(hz.len(), 1025);
        assert_eq!(hz[0], 0.0);
        assert_eq!(hz[1], 15.625);
        assert_eq!(*hz.last().unwrap(), 16_000.0);
        assert_eq!(*bin_hz(2, 48_000).last().unwrap(), 24_000.0);
        assert!(bin_hz(0, RATE).is_empty());
    }

    #[test]
    fn magnitude_floor_and_totality() {
        for smooth in [0.0, 1.0 / 6.0] {
            let m = magnitude_db(&[0.0; 100], 256, RATE, smooth);
            assert_eq!(m.len(), 129);
            assert!(m.iter().all(|v| *v == -120.0), "{m:?}");
            let m = magnitude_db(&[], 256, RATE, smooth);
            assert!(m.len() == 129 && m.iter().all(|v| *v == -120.0));
            assert!(magnitude_db(&[1.0], 0, RATE, smooth).is_empty());
            assert!(ild_db(&[], &[], 0, RATE, smooth).is_empty());
            let ild = ild_db(&[], &[], 64, RATE, smooth);
            assert!(ild.len() == 33 && ild.iter().all(|v| *v == 0.0));
            // A unit impulse is flat 0 dB, smoothed or not; an IR longer than the FFT is cut.
            let m = magnitude_db(&impulse(300, 0), 64, RATE, smooth);
            assert!(m.iter().all(|v| v.abs() < 1e-4), "{m:?}");
            let m = magnitude_db(&[f32::NAN, f32::INFINITY], 16, RATE, smooth);
            assert!(m.iter().all(|v| *v == -120.0));
            let m = magnitude_db(&[1.0, f32::NAN], 16, RATE, f32::NAN);
            assert!(m.iter().all(|v| v.is_finite()));
        }
    }

    #[test]
    fn ild_of_doubled_right_ear() {
        let left = sinc_impulse(200, 37.3);
        let mut left = left;
        // Some colour so the spectrum is not flat.
        for n in (5..200).rev() {
            left[n] += 0.6 * left[n - 5];
        }
        let right: Vec<f32> = left.iter().map(|v| 2.0 * v).collect();
        let want = 20.0 * 2f32.log10();
        for smooth in [0.0, 1.0 / 6.0, 1.0] {
            let ild = ild_db(&left, &right, 512, RATE, smooth);
            assert_eq!(ild.len(), 257);
            // Above the −120 dB floor (the windowed sinc stops just short of 16 kHz).
            let hz = bin_hz(512, RATE);
            let mag = magnitude_db(&left, 512, RATE, smooth);
            for ((d, f), m) in ild.iter().zip(&hz).zip(&mag) {
                if *m > -100.0 {
                    assert!((d - want).abs() < 0.01, "ILD {d} dB at {f} Hz (smoothing {smooth})");
                }
            }
            let swapped = ild_db(&right, &left, 512, RATE, smooth);
            assert!(swapped.iter().zip(&ild).all(|(a, b)| (a + b).abs() < 1e-4));
        }
        // An unscaled pair of the same impulse: 0 dB everywhere, exactly.
        let ild = ild_db(&impulse(32, 3), &impulse(32, 9), 64, RATE, 0.0);
        assert!(ild.iter().all(|v| v.abs() < 1e-4));
    }

    #[test]
    fn comb_notches() {
        let fft = 1024;
        let hz = bin_hz(fft, RATE);
        for d in [8usize, 5, 16] {
            let mut ir = impulse(64, 0);
            ir[d] = 0.9;
            let mag = magnitude_db(&ir, fft, RATE, 0.0);
            // The whole band: every notch strictly inside 0 … 16 kHz (one at the edge, e.g.
            // 16 kHz for d = 5, has no neighbour beyond it and is no local minimum).
            let (lo, hi) = (0.0, 16_000.0);
            let found = notches(&hz, &mag, lo, hi, 10.0);
            let spacing = RATE as f32 / (2 * d) as f32;
            let want: Vec<f32> =
                (0..).map(|m| (2 * m + 1) as f32 * spacing).take_while(|f| *f < hi).filter(|f| *f > lo).collect();
            assert_eq!(found.len(), want.len(), "d = {d}: {found:?} vs {want:?}");
            let bin = hz[1];
            let depth = 20.0 * (1.9f32 / 0.1).log10();
            for (n, f) in found.iter().zip(&want) {
                assert!((n.hz - f).abs() <= bin, "d = {d}: notch at {} Hz, want {f}", n.hz);
                assert!((n.depth_db - depth).abs() < 0.3, "d = {d}: depth {} dB, want {depth}", n.depth_db);
            }
            assert!(found.windows(2).all(|w| w[0].hz < w[1].hz));
        }
        // A sub-band: d = 8 has notches at 6 and 10 kHz inside 5 … 12 kHz. The prominence is
        // measured within the range, so the 6-kHz notch is bounded on the left by the level at
        // 5 kHz, |1 + 0.9·e^(−j·2.5π)|² = 1.81, not by the comb's peaks (1.9² at 0 and 8 kHz).
        let mut ir = impulse(64, 0);
        ir[8] = 0.9;
        let mag = magnitude_db(&ir, fft, RATE, 0.0);
        let found = notches(&hz, &mag, 5000.0, 12_000.0, 10.0);
        assert_eq!(found.len(), 2, "{found:?}");
        assert_eq!((found[0].hz, found[1].hz), (6000.0, 10_000.0));
        let edge = 10.0 * 1.81f32.log10() - 20.0 * 0.1f32.log10();
        let full = 20.0 * (1.9f32 / 0.1).log10();
        assert!((found[0].depth_db - edge).abs() < 0.05, "{} vs {edge}", found[0].depth_db);
        assert!((found[1].depth_db - full).abs() < 0.05, "{} vs {full}", found[1].depth_db);
        // The threshold: none of these notches is 30 dB deep.
        assert!(notches(&hz, &mag, 0.0, 16_000.0, 30.0).is_empty());
    }

    #[test]
    fn notch_prominence_and_totality() {
        let hz: Vec<f32> = (0..9).map(|k| k as f32 * 100.0).collect();
        // Minima at 200 Hz (0 dB: the left side rises to 10, the right only to 4 before the
        // deeper −5 at 600 Hz, so depth 4) and 600 Hz (−5 dB: highs 10 and 8, depth 13).
        let mag = [10.0, 5.0, 0.0, 2.0, 4.0, 1.0, -5.0, 8.0, 3.0];
        let all = notches(&hz, &mag, 0.0, 1000.0, 0.0);
        assert_eq!(all.len(), 2, "{all:?}");
        assert_eq!(all[0], Notch { hz: 200.0, depth_db: 4.0 });
        assert_eq!(all[1], Notch { hz: 600.0, depth_db: 13.0 });
        // The 500-Hz bin is no minimum; a threshold drops the shallow one.
        assert_eq!(notches(&hz, &mag, 0.0, 1000.0, 5.0), vec![Notch { hz: 600.0, depth_db: 13.0 }]);
        // Restricting the range bounds the prominence: from 100 Hz the left high is 5.
        assert_eq!(notches(&hz, &mag, 100.0, 500.0, 0.0), vec![Notch { hz: 200.0, depth_db: 4.0 }]);
        // A flat bottom counts once, at its middle bin.
        let flat = [3.0, 1.0, 1.0, 1.0, 3.0];
        assert_eq!(notches(&hz[..5], &flat, 0.0, 1000.0, 0.0), vec![Notch { hz: 200.0, depth_db: 2.0 }]);
        // Edges, empty input, empty range, NaN.
        assert!(notches(&[], &[], 0.0, 1.0, 0.0).is_empty());
        assert!(notches(&hz, &mag, 900.0, 100.0, 0.0).is_empty());
        assert!(notches(&hz, &mag, 0.0, 1000.0, f32::NAN).is_empty());
        assert!(notches(&hz[..3], &[0.0, -1.0], 0.0, 1000.0, 0.0).is_empty());
        let nan = [1.0, f32::NAN, 1.0, 0.0, 2.0];
        let got = notches(&hz[..5], &nan, 0.0, 1000.0, 0.0);
        assert!(got.iter().all(|n| n.depth_db.is_finite() && n.depth_db > 0.0), "{got:?}");
    }

    fn kemar() -> HrirSet {
        super::super::format::from_bytes(include_bytes!("../../../public/hrtf/mit_kemar.hrir")).unwrap()
    }

    fn itd_at(set: &HrirSet, az: f32, el: f32) -> f32 {
        let i = set.nearest(Direction::new(az, el));
        let d = set.directions()[i];
        assert!(d.angle_to(Direction::new(az, el)) < 0.5, "({az}, {el}) is measured: nearest is {d:?}");
        let (l, r) = set.pair(i).unwrap();
        itd_ms(l, r, set.sample_rate())
    }

    #[test]
    fn kemar_itd() {
        let set = kemar();
        let (right, left, front) = (itd_at(&set, 90.0, 0.0), itd_at(&set, -90.0, 0.0), itd_at(&set, 0.0, 0.0));
        eprintln!("KEMAR ITD: +90° {right:.4} ms, −90° {left:.4} ms, 0° {front:.4} ms");
        assert!(right > 0.55 && right < 0.85, "ITD at +90° {right} ms");
        assert!((left + right).abs() < 0.05, "ITD at −90° {left} ms vs +90° {right} ms");
        assert!(front.abs() < 0.05, "ITD at 0° {front} ms");

        let ring = itd_vs_azimuth(&set, 0.0);
        eprintln!("KEMAR ITD vs azimuth, el 0: {ring:?}");
        assert!(ring.windows(2).all(|w| w[0].0 < w[1].0), "sorted by azimuth");
        assert!(ring.iter().all(|(a, _)| *a > -180.0 && *a <= 180.0));
        assert!(ring.len() >= 36, "{} directions on the 0° ring", ring.len());
        let quarter: Vec<&(f32, f32)> = ring.iter().filter(|(a, _)| (0.0..=90.0).contains(a)).collect();
        assert!(quarter.len() >= 10);
        for w in quarter.windows(2) {
            assert!(w[1].1 >= w[0].1 - 0.03, "ITD falls from {:?} to {:?}", w[0], w[1]);
        }
        // Left-right symmetry of the head: ITD(−θ) ≈ −ITD(θ).
        for (a, t) in &ring {
            if let Some((_, m)) = ring.iter().find(|(b, _)| (b + a).abs() < 0.01 && a.abs() < 179.0) {
                assert!((t + m).abs() < 0.1, "ITD({a}) = {t}, ITD({}) = {m}", -a);
            }
        }
        assert!(itd_vs_azimuth(&set, 3.0).is_empty(), "no ring at 3°");
    }

    #[test]
    fn kemar_front_back_twins_share_the_interaural_cues_not_the_spectrum() {
        let set = kemar();
        for (az, el) in [(60.0, 0.0), (30.0, 0.0), (-45.0, 10.0), (20.0, -20.0), (150.0, 0.0)] {
            let t = front_back_twin(&set, Direction::new(az, el), 512).unwrap();
            println!("{t:?}");
            let want = Direction::new(180.0 - az, el);
            assert!(t.twin.angle_to(want) < 6.0, "{az},{el}: twin {:?}", t.twin);
            assert!((t.itd_ms[0] - t.itd_ms[1]).abs() < 0.1, "{az},{el}: {t:?}");
            assert!(t.itd_ms[0].abs() > 0.1 && t.itd_ms[0].signum() == t.itd_ms[1].signum(), "{t:?}");
            assert!(t.spectral_db > 2.0, "{az},{el}: the ear spectra should differ: {t:?}");
        }
        // A direction with itself across the frontal plane at ±90° has no distinct twin.
        assert!(front_back_twin(&set, Direction::new(90.0, 0.0), 512).is_none());
    }

    #[test]
    fn kemar_median_plane() {
        let set = kemar();
        let plane = median_plane(&set);
        let phis: Vec<f32> = plane.iter().map(|p| p.0).collect();
        eprintln!("KEMAR median plane φ: {phis:?}");
        assert!(!plane.is_empty());
        assert!(plane.windows(2).all(|w| w[0].0 <= w[1].0));
        assert!(phis[0] < 0.0 && *phis.last().unwrap() > 180.0, "φ from {} to {}", phis[0], phis.last().unwrap());
        for (phi, i) in &plane {
            let d = set.directions()[*i];
            let back = d.azimuth.abs() > 90.0;
            let want = if d.elevation.abs() >= 89.5 {
                90.0
            } else if back {
                180.0 - d.elevation
            } else {
                d.elevation
            };
            assert!((phi - want).abs() < 1e-4, "{d:?} -> φ {phi}");
        }

        let curves = median_plane_notches(&set, 1024, 3.0);
        assert_eq!(curves.len(), plane.len());
        for (phi, n) in &curves {
            eprintln!("φ {phi:6.1}: {n:?}");
            assert!(n.len() <= 2);
            assert!(n.iter().all(|x| x.hz >= 4000.0 && x.hz <= 16_000.0 && x.depth_db >= 3.0));
        }
        let (_, front) = curves.iter().find(|(phi, _)| *phi == 0.0).unwrap();
        assert!(front.iter().any(|n| n.hz > 5000.0 && n.hz < 11_000.0), "front notches {front:?}");
    }
}

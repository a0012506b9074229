//! Pure signal helpers of the corpus builder: downmix, trim/pad to 5 s, level
//! normalization, activity per 100-ms frame, effective bandwidth, looping of ambiences.
//! All work on 32-kHz `f32` buffers unless a rate is passed.

use realfft::RealFftPlanner;

use super::{EVENT_FRAMES, EVENT_SAMPLES};

/// Samples per 100-ms label frame at 32 kHz.
pub const FRAME_SAMPLES: usize = EVENT_SAMPLES / EVENT_FRAMES;
/// Level of an event's active frames after [`normalize_level`], dBFS (RMS).
pub const EVENT_LEVEL_DBFS: f32 = -23.0;
/// Highest sample peak allowed after normalization (−1 dBFS).
pub const PEAK_MAX: f32 = 0.891;
/// A frame is active when its energy is within this many dB of the loudest frame …
pub const ACTIVITY_RANGE_DB: f32 = 30.0;
/// … and above this absolute floor (dBFS RMS, after normalization).
pub const ACTIVITY_FLOOR_DBFS: f32 = -65.0;

/// RMS level in dBFS of a buffer (−200 for silence or an empty buffer).
pub fn rms_db(x: &[f32]) -> f32 {
    if x.is_empty() {
        return -200.0;
    }
    let e = x.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>() / x.len() as f64;
    if e <= 1e-20 {
        -200.0
    } else {
        (10.0 * e.log10()) as f32
    }
}

/// Averages channels into one (channels of unequal length are cut to the shortest).
pub fn downmix(channels: &[Vec<f32>]) -> Vec<f32> {
    let n = channels.iter().map(Vec::len).min().unwrap_or(0);
    if channels.is_empty() {
        return Vec::new();
    }
    let k = channels.len() as f32;
    (0..n).map(|i| channels.iter().map(|c| c[i]).sum::<f32>() / k).collect()
}

/// Joins parts with `gap` samples of silence between them.
pub fn concat_with_gaps(parts: &[Vec<f32>], gap: usize) -> Vec<f32> {
    let mut out = Vec::new();
    for (i, p) in parts.iter().enumerate() {
        if i > 0 {
            out.extend(std::iter::repeat_n(0.0, gap));
        }
        out.extend_from_slice(p);
    }
    out
}

/// Removes leading and trailing samples more than 50 dB below the buffer's peak
/// (a sound's own silence), keeping 10 ms of margin.
pub fn trim_silence(x: &[f32]) -> &[f32] {
    let peak = x.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    if peak <= 0.0 {
        return &x[..0];
    }
    let thr = peak * 10f32.powf(-50.0 / 20.0);
    let first = x.iter().position(|v| v.abs() > thr).unwrap_or(0);
    let last = x.iter().rposition(|v| v.abs() > thr).unwrap_or(x.len() - 1);
    let margin = 320;
    &x[first.saturating_sub(margin)..(last + 1 + margin).min(x.len())]
}

/// Start indices of up to `max` non-overlapping `n`-sample windows of a long clip, the
/// loudest first (ties to the earlier), each within 20 dB of the loudest window.
/// For a clip no longer than `n` it returns `[0]`.
pub fn loud_windows(x: &[f32], n: usize, max: usize) -> Vec<usize> {
    if x.len() <= n || n == 0 {
        return vec![0];
    }
    let count = x.len() / n;
    let mut wins: Vec<(usize, f32)> = (0..count).map(|i| (i * n, rms_db(&x[i * n..i * n + n]))).collect();
    // A last window flush with the end covers the tail.
    if !x.len().is_multiple_of(n) {
        let s = x.len() - n;
        wins.push((s, rms_db(&x[s..])));
    }
    wins.sort_by(|a, b| b.1.partial_cmp(&a.1).unwrap_or(std::cmp::Ordering::Equal).then(a.0.cmp(&b.0)));
    let best = wins[0].1;
    let mut chosen: Vec<usize> = Vec::new();
    for (s, db) in wins {
        if chosen.len() >= max.max(1) || db < best - 20.0 {
            break;
        }
        if chosen.iter().all(|&c| s + n <= c || c + n <= s) {
            chosen.push(s);
        }
    }
    chosen.sort_unstable();
    chosen
}

/// Fits a clip to exactly `n` samples. A longer clip keeps the `n` samples from `start`
/// (clamped); a shorter one is placed at `offset_frac` (0 … 1) of the free room, with
/// zeros around it. Short fades (5 ms) are applied where a clip is cut.
pub fn fit_to_length(x: &[f32], n: usize, start: usize, offset_frac: f64) -> Vec<f32> {
    let mut out = vec![0.0f32; n];
    if x.len() >= n {
        let s = start.min(x.len() - n);
        out.copy_from_slice(&x[s..s + n]);
        let fade = 160.min(n / 2);
        if s > 0 {
            for (i, v) in out.iter_mut().take(fade).enumerate() {
                *v *= i as f32 / fade as f32;
            }
        }
        if s + n < x.len() {
            for i in 0..fade {
                out[n - 1 - i] *= i as f32 / fade as f32;
            }
        }
    } else {
        let room = n - x.len();
        let off = ((offset_frac.clamp(0.0, 1.0) * room as f64).round() as usize).min(room);
        out[off..off + x.len()].copy_from_slice(x);
    }
    out
}

/// Per-frame RMS levels (dBFS) of consecutive `frame`-sample frames (the last one may be short).
pub fn frame_levels_db(x: &[f32], frame: usize) -> Vec<f32> {
    x.chunks(frame.max(1)).map(rms_db).collect()
}

/// Scales a clip so that the RMS over its active frames is [`EVENT_LEVEL_DBFS`], then
/// lowers it further if needed so that no sample exceeds [`PEAK_MAX`]. Returns the gain
/// applied (dB). A silent clip is returned unchanged with gain 0.
pub fn normalize_level(x: &mut [f32]) -> f32 {
    let levels = frame_levels_db(x, FRAME_SAMPLES);
    let max = levels.iter().cloned().fold(-200.0f32, f32::max);
    if max <= -190.0 {
        return 0.0;
    }
    let mut e = 0.0f64;
    let mut count = 0usize;
    for (chunk, &db) in x.chunks(FRAME_SAMPLES).zip(&levels) {
        if db >= max - ACTIVITY_RANGE_DB {
            e += chunk.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>();
            count += chunk.len();
        }
    }
    let active_db = (10.0 * (e / count.max(1) as f64).max(1e-20).log10()) as f32;
    let mut gain_db = EVENT_LEVEL_DBFS - active_db;
    let peak = x.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let peak_after = peak * 10f32.powf(gain_db / 20.0);
    if peak_after > PEAK_MAX {
        gain_db -= 20.0 * (peak_after / PEAK_MAX).log10();
    }
    let g = 10f32.powf(gain_db / 20.0);
    for v in x.iter_mut() {
        *v *= g;
    }
    gain_db
}

/// Activity per 100-ms frame of a (normalized, dry) 5-s clip: a frame is active when its
/// RMS is within [`ACTIVITY_RANGE_DB`] of the loudest frame and above
/// [`ACTIVITY_FLOOR_DBFS`]; single inactive frames between active ones are filled.
/// Returns [`EVENT_FRAMES`] flags for an [`EVENT_SAMPLES`]-long clip (in general one per
/// started frame).
pub fn activity(x: &[f32]) -> Vec<bool> {
    let levels = frame_levels_db(x, FRAME_SAMPLES);
    let max = levels.iter().cloned().fold(-200.0f32, f32::max);
    let mut act: Vec<bool> =
        levels.iter().map(|&db| max > -190.0 && db >= max - ACTIVITY_RANGE_DB && db >= ACTIVITY_FLOOR_DBFS).collect();
    for i in 1..act.len().saturating_sub(1) {
        if !act[i] && act[i - 1] && act[i + 1] {
            act[i] = true;
        }
    }
    act
}

/// Long-term power spectrum (Hann window 2048, hop 1024), one value per bin 0 … 1024.
fn long_term_spectrum(x: &[f32]) -> Vec<f64> {
    const N: usize = 2048;
    let mut planner = RealFftPlanner::<f32>::new();
    let fft = planner.plan_fft_forward(N);
    let window: Vec<f32> =
        (0..N).map(|i| (0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / N as f64).cos()) as f32).collect();
    let mut input = fft.make_input_vec();
    let mut output = fft.make_output_vec();
    let mut acc = vec![0.0f64; N / 2 + 1];
    let mut start = 0usize;
    loop {
        for (i, v) in input.iter_mut().enumerate() {
            *v = x.get(start + i).copied().unwrap_or(0.0) * window[i];
        }
        if fft.process(&mut input, &mut output).is_ok() {
            for (a, c) in acc.iter_mut().zip(&output) {
                *a += f64::from(c.norm_sqr());
            }
        }
        start += N / 2;
        if start >= x.len() {
            break;
        }
    }
    acc
}

/// Effective bandwidth (Hz): the frequency below which 99 % of the clip's energy lies
/// (DC excluded). `rate` is the clip's sample rate. 0 for a silent clip.
pub fn bandwidth_99(x: &[f32], rate: u32) -> f32 {
    let spec = long_term_spectrum(x);
    let total: f64 = spec.iter().skip(1).sum();
    if total <= 1e-20 {
        return 0.0;
    }
    let bin_hz = f64::from(rate) / 2048.0;
    let mut cum = 0.0;
    for (k, p) in spec.iter().enumerate().skip(1) {
        cum += p;
        if cum >= 0.99 * total {
            return (k as f64 * bin_hz) as f32;
        }
    }
    (1024.0 * bin_hz) as f32
}

/// Upper band edge (Hz): the highest frequency where the long-term spectrum, smoothed
/// over ±250 Hz, is within `range_db` of its maximum. Unlike [`bandwidth_99`] it says
/// whether a clip has *any* high-frequency content (a telephone prompt sampled at 8 kHz
/// stops at 4 kHz whatever its level). 0 for a silent clip.
pub fn upper_edge_hz(x: &[f32], rate: u32, range_db: f64) -> f32 {
    let spec = long_term_spectrum(x);
    let bin_hz = f64::from(rate) / 2048.0;
    let half = ((250.0 / bin_hz).round() as usize).max(1);
    let smooth: Vec<f64> = (0..spec.len())
        .map(|k| {
            let lo = k.saturating_sub(half).max(1);
            let hi = (k + half).min(spec.len() - 1);
            spec[lo..=hi].iter().sum::<f64>() / (hi + 1 - lo) as f64
        })
        .collect();
    let max = smooth.iter().skip(1).cloned().fold(0.0f64, f64::max);
    if max <= 1e-20 {
        return 0.0;
    }
    let thr = max * 10f64.powf(-range_db / 10.0);
    let top = smooth.iter().rposition(|&p| p >= thr).unwrap_or(0);
    (top as f64 * bin_hz) as f32
}

/// Loops a (stereo) ambience to exactly `n` samples, joining repeats with an
/// equal-power crossfade of `xfade` samples. A clip longer than `n` is cut.
pub fn loop_to_length(left: &[f32], right: &[f32], n: usize, xfade: usize) -> (Vec<f32>, Vec<f32>) {
    let len = left.len().min(right.len());
    if len == 0 {
        return (vec![0.0; n], vec![0.0; n]);
    }
    let xf = xfade.min(len / 2);
    let mut l = Vec::with_capacity(n + len);
    let mut r = Vec::with_capacity(n + len);
    l.extend_from_slice(&left[..len]);
    r.extend_from_slice(&right[..len]);
    while l.len() < n {
        let base = l.len() - xf;
        for i in 0..xf {
            let t = (i as f32 + 0.5) / xf as f32;
            let (a, b) = ((t * std::f32::consts::FRAC_PI_2).cos(), (t * std::f32::consts::FRAC_PI_2).sin());
            l[base + i] = l[base + i] * a + left[i] * b;
            r[base + i] = r[base + i] * a + right[i] * b;
        }
        l.extend_from_slice(&left[xf..len]);
        r.extend_from_slice(&right[xf..len]);
    }
    l.truncate(n);
    r.truncate(n);
    (l, r)
}

/// Scales a stereo pair so that its mean RMS is `level_dbfs`, peak-limited to [`PEAK_MAX`].
pub fn normalize_stereo(left: &mut [f32], right: &mut [f32], level_dbfs: f32) {
    let e = (rms_db(left).max(-200.0), rms_db(right).max(-200.0));
    let mean_db = 10.0 * ((10f32.powf(e.0 / 10.0) + 10f32.powf(e.1 / 10.0)) / 2.0).max(1e-20).log10();
    if mean_db <= -190.0 {
        return;
    }
    let mut g = 10f32.powf((level_dbfs - mean_db) / 20.0);
    let peak = left.iter().chain(right.iter()).fold(0.0f32, |m, v| m.max(v.abs())) * g;
    if peak > PEAK_MAX {
        g *= PEAK_MAX / peak;
    }
    for v in left.iter_mut().chain(right.iter_mut()) {
        *v *= g;
    }
}

/// A source sampled at or below this rate (Hz) counts as band-limited: 16-kHz TTS,
/// 11-kHz game audio, 8-kHz telephone prompts have nothing in most of the 5–16 kHz range
/// where the ILD and SC maps live.
pub const NARROWBAND_MAX_RATE: u32 = 16_000;

/// Whether a source of this original sample rate is band-limited.
pub fn is_narrowband(sample_rate_orig: u32) -> bool {
    sample_rate_orig <= NARROWBAND_MAX_RATE
}

/// The band-limitation rule for one class (issue: band-limited sources only a minority,
/// never the only source): `Err` with the counts when the class has clips and at least
/// half of them come from band-limited sources.
pub fn check_band_mix(sample_rates_orig: &[u32]) -> Result<(), (usize, usize)> {
    let narrow = sample_rates_orig.iter().filter(|&&r| is_narrowband(r)).count();
    if !sample_rates_orig.is_empty() && 2 * narrow >= sample_rates_orig.len() {
        Err((narrow, sample_rates_orig.len()))
    } else {
        Ok(())
    }
}

/// Encodes a mono signal as a 32-bit float WAV file in memory.
pub fn encode_mono_wav_f32(x: &[f32], sample_rate: u32) -> Vec<u8> {
    let spec =
        hound::WavSpec { channels: 1, sample_rate, bits_per_sample: 32, sample_format: hound::SampleFormat::Float };
    let mut cursor = std::io::Cursor::new(Vec::with_capacity(44 + x.len() * 4));
    if let Ok(mut w) = hound::WavWriter::new(&mut cursor, spec) {
        for &v in x {
            if w.write_sample(v).is_err() {
                break;
            }
        }
        let _ = w.finalize();
    }
    cursor.into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(f: f64, rate: u32, n: usize, amp: f32) -> Vec<f32> {
        (0..n).map(|i| amp * (std::f64::consts::TAU * f * i as f64 / f64::from(rate)).sin() as f32).collect()
    }

    #[test]
    fn fit_pads_short_and_cuts_long_to_exact_length() {
        let short = vec![1.0f32; 1000];
        let y = fit_to_length(&short, EVENT_SAMPLES, 0, 0.5);
        assert_eq!(y.len(), EVENT_SAMPLES);
        let first = y.iter().position(|&v| v != 0.0).expect("placed");
        assert_eq!(first, (EVENT_SAMPLES - 1000) / 2);
        assert_eq!(y.iter().filter(|&&v| v != 0.0).count(), 1000);
        let long: Vec<f32> = (0..EVENT_SAMPLES * 2).map(|i| i as f32).collect();
        let z = fit_to_length(&long, EVENT_SAMPLES, 7000, 0.0);
        assert_eq!(z.len(), EVENT_SAMPLES);
        assert_eq!(z[1000], 8000.0);
    }

    #[test]
    fn normalization_sets_active_level_and_respects_peak() {
        let mut x = vec![0.0f32; EVENT_SAMPLES];
        x[..32_000].copy_from_slice(&sine(440.0, 32_000, 32_000, 0.01));
        normalize_level(&mut x);
        let db = rms_db(&x[..32_000]);
        assert!((db - EVENT_LEVEL_DBFS).abs() < 0.2, "active level {db}");
        // A click on near-silence would need a huge gain: the peak limit wins.
        let mut c = vec![0.0f32; EVENT_SAMPLES];
        c[100] = 0.001;
        normalize_level(&mut c);
        let peak = c.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(peak <= PEAK_MAX + 1e-6, "peak {peak}");
    }

    #[test]
    fn activity_marks_the_frames_with_sound() {
        let mut x = vec![0.0f32; EVENT_SAMPLES];
        // Sound in 100-ms frames 10 … 19 (1.0 s … 2.0 s).
        let s = 10 * FRAME_SAMPLES;
        x[s..s + 10 * FRAME_SAMPLES].copy_from_slice(&sine(1000.0, 32_000, 10 * FRAME_SAMPLES, 0.1));
        let a = activity(&x);
        assert_eq!(a.len(), EVENT_FRAMES);
        for (i, &on) in a.iter().enumerate() {
            assert_eq!(on, (10..20).contains(&i), "frame {i}");
        }
        assert!(activity(&vec![0.0; EVENT_SAMPLES]).iter().all(|&v| !v));
    }

    #[test]
    fn bandwidth_tells_narrow_from_wide() {
        let n = 32_000;
        let low = sine(300.0, 32_000, n, 0.5);
        let bw = bandwidth_99(&low, 32_000);
        assert!((250.0..400.0).contains(&bw), "sine bandwidth {bw}");
        let mut r = crate::rng::Rng::new(3);
        let white: Vec<f32> = (0..n).map(|_| r.noise()).collect();
        let bw_w = bandwidth_99(&white, 32_000);
        assert!(bw_w > 15_000.0, "white noise bandwidth {bw_w}");
        let edge = upper_edge_hz(&white, 32_000, 60.0);
        assert!(edge > 15_000.0, "white noise edge {edge}");
        let edge_low = upper_edge_hz(&low, 32_000, 60.0);
        assert!(edge_low < 2_000.0, "sine edge {edge_low}");
    }

    #[test]
    fn loud_windows_pick_the_loud_parts() {
        let n = 1000;
        let mut x = vec![0.0f32; 3500];
        for v in &mut x[2000..3000] {
            *v = 0.5;
        }
        for v in &mut x[0..1000] {
            *v = 0.4;
        }
        assert_eq!(loud_windows(&x, n, 1), vec![2000]);
        assert_eq!(loud_windows(&x, n, 3), vec![0, 2000]);
        assert_eq!(loud_windows(&x[..500], n, 3), vec![0]);
    }

    #[test]
    fn loop_reaches_length_and_keeps_level() {
        let a = sine(500.0, 32_000, 8000, 0.3);
        let (l, r) = loop_to_length(&a, &a, 60_000, 800);
        assert_eq!(l.len(), 60_000);
        assert_eq!(r.len(), 60_000);
        let d = rms_db(&l) - rms_db(&a);
        assert!(d.abs() < 1.0, "level change {d}");
    }

    #[test]
    fn mono_wav_round_trips() {
        let x: Vec<f32> = (0..1000).map(|i| (i as f32 * 0.01).sin() * 0.5).collect();
        let bytes = encode_mono_wav_f32(&x, 32_000);
        let d = crate::dsp::audio::decode_all(&bytes).expect("decode");
        assert_eq!(d.sample_rate, 32_000);
        assert_eq!(d.channels.len(), 1);
        assert_eq!(d.channels[0], x);
    }

    #[test]
    fn band_mix_rule() {
        assert!(check_band_mix(&[44_100, 22_050, 8_000]).is_ok());
        assert_eq!(check_band_mix(&[44_100, 8_000]), Err((1, 2)));
        assert_eq!(check_band_mix(&[16_000]), Err((1, 1)));
        assert!(check_band_mix(&[]).is_ok());
        assert!(is_narrowband(11_025) && !is_narrowband(22_050));
    }

    #[test]
    fn downmix_and_trim() {
        let m = downmix(&[vec![1.0, 1.0, 1.0], vec![0.0, 1.0]]);
        assert_eq!(m, vec![0.5, 1.0]);
        let mut x = vec![0.0f32; 5000];
        x[2000] = 1.0;
        let t = trim_silence(&x);
        assert!(t.len() < 700 && t.contains(&1.0));
    }
}

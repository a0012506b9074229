//! BTFF: the binaural time-frequency feature of thesis §4.2 (docs/CONVENTIONS.md §6,
//! docs/BTFF.md).
//!
//! Eight channels, each `T` frames × 64 bands, in the order of [`CHANNELS`]:
//! `[MS_L, MS_R, V_L, V_R, ITD, ILD, SC_L, SC_R]`.
//!
//! Per frame m and bin k, for each ear, `S = 20·log10(max(|P|, 1e-6))` with `P` the STFT of
//! [`crate::dsp::stft`] (scaled by 1/1280: a full-scale sine peaks near −12 dB).
//! - MS: `Mel[S]` over 0–16 kHz.
//! - V: the time derivative of S (forward difference at the first frame, central inside,
//!   backward at the last, zero when T = 1), then `Mel[]` over 0–16 kHz. `Mel[]` is linear,
//!   so this equals the same differences taken on the MS bands, which is how it is computed
//!   (a test checks the equality against the per-bin definition).
//! - ITD: `atan2(Im Z, Re Z) / ω` with `Z = conj(P_L)·P_R` over bins 1 ..= 96 (15.6 Hz –
//!   1.5 kHz), in **milliseconds**, positive when the left ear lags (source on the right);
//!   `Mel[]` over 15.625–1500 Hz. Phase wraps above ≈ 700 Hz for lateral sources: that is
//!   the thesis's feature and is kept.
//! - ILD: `S_R − S_L` over bins 320 ..= 1024 (5–16 kHz), `Mel[]` over 5–16 kHz, in dB,
//!   positive when the right ear is louder.
//! - SC: `Mel[S_L]`, `Mel[S_R]` over 5–16 kHz, or 64 equal-width bands with
//!   [`BandScale::Linear`].
//!
//! [`Btff::compute`] (whole buffer) and [`BtffStream`] (chunk by chunk, for the live
//! microphone) share one implementation, so they agree frame for frame.

use std::collections::VecDeque;

use realfft::num_complex::Complex32;
use serde::{Deserialize, Serialize};

use crate::dsp::stft::Framer;
use crate::dsp::{BandScale, FilterBank, StereoStft, StftConfig};
use crate::error::BtffError;

/// Channel names in the order of the feature tensor.
pub const CHANNELS: [&str; 8] = ["MS_L", "MS_R", "V_L", "V_R", "ITD", "ILD", "SC_L", "SC_R"];
/// Number of channels.
pub const N_CHANNELS: usize = 8;
/// Bands per channel.
pub const N_BANDS: usize = 64;
/// Values per frame (8 channels × 64 bands).
pub const FRAME_LEN: usize = N_CHANNELS * N_BANDS;

/// Index of each channel in [`CHANNELS`].
pub mod ch {
    pub const MS_L: usize = 0;
    pub const MS_R: usize = 1;
    pub const V_L: usize = 2;
    pub const V_R: usize = 3;
    pub const ITD: usize = 4;
    pub const ILD: usize = 5;
    pub const SC_L: usize = 6;
    pub const SC_R: usize = 7;
}

/// The BTFF configuration. Everything but `sc_scale` is fixed by docs/CONVENTIONS.md §4 and §6;
/// the model file stores the whole struct and refuses features made with another one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BtffConfig {
    pub sample_rate: u32,
    pub stft: StftConfig,
    pub n_bands: usize,
    /// Lowest and highest FFT bin of the ITD map (1, 96: 15.6 Hz – 1.5 kHz).
    pub itd_bins: (usize, usize),
    /// Lowest and highest FFT bin of the ILD and SC maps (320, 1024: 5–16 kHz).
    pub high_bins: (usize, usize),
    /// Band spacing of the SC-map.
    pub sc_scale: BandScale,
    /// Magnitude floor inside the logarithm (1e-6: −120 dB).
    pub floor: f32,
}

impl Default for BtffConfig {
    fn default() -> Self {
        Self {
            sample_rate: crate::SAMPLE_RATE,
            stft: StftConfig::default(),
            n_bands: N_BANDS,
            itd_bins: (1, 96),
            high_bins: (320, 1024),
            sc_scale: BandScale::Mel,
            floor: 1e-6,
        }
    }
}

impl BtffConfig {
    pub fn with_sc_scale(mut self, sc_scale: BandScale) -> Self {
        self.sc_scale = sc_scale;
        self
    }

    /// Hz between FFT bins.
    pub fn bin_hz(&self) -> f64 {
        f64::from(self.sample_rate) / self.stft.n_fft as f64
    }

    /// Frames of a signal with `samples` samples.
    pub fn frames(&self, samples: usize) -> usize {
        self.stft.frames(samples)
    }

    /// Builds the extractor (plans the FFT, builds the filter banks).
    pub fn init(&self) -> Btff {
        Btff::new(*self)
    }

    /// Frequency range (Hz) of each channel, for axes.
    pub fn channel_range_hz(&self, channel: usize) -> (f64, f64) {
        let hz = self.bin_hz();
        match channel {
            ch::ITD => (self.itd_bins.0 as f64 * hz, self.itd_bins.1 as f64 * hz),
            ch::ILD | ch::SC_L | ch::SC_R => (self.high_bins.0 as f64 * hz, self.high_bins.1 as f64 * hz),
            _ => (0.0, f64::from(self.sample_rate) / 2.0),
        }
    }

    /// Whether a channel's values are signed differences (V, ITD, ILD), drawn on a range
    /// symmetric about 0, rather than levels (MS, SC).
    pub fn channel_is_signed(channel: usize) -> bool {
        matches!(channel, ch::V_L | ch::V_R | ch::ITD | ch::ILD)
    }

    /// Unit of each channel's values.
    pub fn channel_unit(channel: usize) -> &'static str {
        match channel {
            ch::ITD => "ms",
            ch::V_L | ch::V_R => "dB/frame",
            _ => "dB",
        }
    }
}

/// The raw BTFF of a recording: `[8, T, 64]` float32, C order (channel, frame, band).
#[derive(Debug, Clone, PartialEq)]
pub struct Features {
    frames: usize,
    data: Vec<f32>,
}

impl Features {
    /// Assembles frames (each `[channel][band]`) into the `[8, T, 64]` layout.
    pub fn from_frames(frames: &[BtffFrame]) -> Self {
        let t = frames.len();
        let mut data = vec![0.0; N_CHANNELS * t * N_BANDS];
        for (m, fr) in frames.iter().enumerate() {
            for c in 0..N_CHANNELS {
                let dst = (c * t + m) * N_BANDS;
                data[dst..dst + N_BANDS].copy_from_slice(&fr.0[c]);
            }
        }
        Self { frames: t, data }
    }

    /// Wraps `[8, T, 64]` data. Returns `None` when the length is not a multiple of 512.
    pub fn from_raw(data: Vec<f32>) -> Option<Self> {
        data.len().is_multiple_of(FRAME_LEN).then_some(Self { frames: data.len() / FRAME_LEN, data })
    }

    /// Number of frames T.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Shape `[8, T, 64]`.
    pub fn shape(&self) -> [usize; 3] {
        [N_CHANNELS, self.frames, N_BANDS]
    }

    /// All values, `[8, T, 64]` C order.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    pub fn into_vec(self) -> Vec<f32> {
        self.data
    }

    /// One channel, `[T, 64]`.
    pub fn channel(&self, c: usize) -> &[f32] {
        &self.data[c * self.frames * N_BANDS..(c + 1) * self.frames * N_BANDS]
    }

    /// Value at (channel, frame, band).
    pub fn get(&self, c: usize, t: usize, b: usize) -> f32 {
        self.data[(c * self.frames + t) * N_BANDS + b]
    }

    /// Frames `range` of every channel (`[8, range.len(), 64]`). `None` when the range is
    /// empty or reaches past the last frame.
    pub fn frame_range(&self, range: std::ops::Range<usize>) -> Option<Features> {
        if range.is_empty() || range.end > self.frames {
            return None;
        }
        let mut data = Vec::with_capacity(N_CHANNELS * range.len() * N_BANDS);
        for c in 0..N_CHANNELS {
            data.extend_from_slice(&self.channel(c)[range.start * N_BANDS..range.end * N_BANDS]);
        }
        Some(Features { frames: range.len(), data })
    }

    /// The features of the same recording with the ears swapped (see [`MIRROR`]).
    pub fn mirrored(&self) -> Features {
        let plane = self.frames * N_BANDS;
        let mut data = Vec::with_capacity(self.data.len());
        for &(src, negate) in &MIRROR {
            let from = &self.data[src * plane..(src + 1) * plane];
            data.extend(from.iter().map(|&v| if negate { -v } else { v }));
        }
        Features { frames: self.frames, data }
    }
}

/// Swapping the ears: mirrored channel c is channel `MIRROR[c].0`, negated where `.1`. MS, V
/// and SC trade places between L and R; ITD (conj(P_L)·P_R becomes its conjugate) and ILD
/// (S_R − S_L) change sign. Exact: the BTFF of the swapped recording, to the rounding of the
/// STFT.
pub const MIRROR: [(usize, bool); N_CHANNELS] = [
    (ch::MS_R, false),
    (ch::MS_L, false),
    (ch::V_R, false),
    (ch::V_L, false),
    (ch::ITD, true),
    (ch::ILD, true),
    (ch::SC_R, false),
    (ch::SC_L, false),
];

/// One frame of all eight channels: `[channel][band]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BtffFrame(pub [[f32; N_BANDS]; N_CHANNELS]);

/// The extractor: FFT plan, filter banks and per-frame scratch.
#[derive(Debug, Clone)]
pub struct Btff {
    config: BtffConfig,
    stft: StereoStft,
    full: FilterBank,
    itd: FilterBank,
    high: FilterBank,
    sc: FilterBank,
    pl: Vec<Complex32>,
    pr: Vec<Complex32>,
    sl: Vec<f32>,
    sr: Vec<f32>,
    tmp: Vec<f32>,
    /// 1 / ω (ms per radian) for each ITD bin.
    inv_omega_ms: Vec<f32>,
}

impl Btff {
    /// Builds the extractor. Panics only on an inconsistent configuration (bins beyond
    /// Nyquist), which cannot come from [`BtffConfig::default`].
    pub fn new(config: BtffConfig) -> Self {
        let hz = config.bin_hz();
        let bins = config.stft.bins();
        assert!(config.high_bins.1 < bins && config.itd_bins.1 < bins && config.itd_bins.0 > 0, "bins beyond Nyquist");
        let nyq = f64::from(config.sample_rate) / 2.0;
        let n = config.n_bands;
        let full = FilterBank::new(BandScale::Mel, n, 0.0, nyq, hz, 0, bins - 1);
        let (i0, i1) = config.itd_bins;
        let itd = FilterBank::new(BandScale::Mel, n, i0 as f64 * hz, i1 as f64 * hz, hz, i0, i1);
        let (h0, h1) = config.high_bins;
        let high = FilterBank::new(BandScale::Mel, n, h0 as f64 * hz, h1 as f64 * hz, hz, h0, h1);
        let sc = FilterBank::new(config.sc_scale, n, h0 as f64 * hz, h1 as f64 * hz, hz, h0, h1);
        let stft = StereoStft::new(config.stft);
        let inv_omega_ms = (i0..=i1).map(|k| (1000.0 / (2.0 * std::f64::consts::PI * k as f64 * hz)) as f32).collect();
        Self {
            pl: vec![Complex32::default(); bins],
            pr: vec![Complex32::default(); bins],
            sl: vec![0.0; bins],
            sr: vec![0.0; bins],
            tmp: vec![0.0; bins],
            stft,
            full,
            itd,
            high,
            sc,
            config,
            inv_omega_ms,
        }
    }

    pub fn config(&self) -> &BtffConfig {
        &self.config
    }

    /// The filter bank behind a channel (band centres for axes).
    pub fn bank(&self, channel: usize) -> &FilterBank {
        match channel {
            ch::ITD => &self.itd,
            ch::ILD => &self.high,
            ch::SC_L | ch::SC_R => &self.sc,
            _ => &self.full,
        }
    }

    /// The BTFF of a whole recording (both ears at the configured 32 kHz).
    ///
    /// Equal, bit for bit, to [`BtffStream`] fed the same samples (tested): the same
    /// per-frame code on the same windows. This path reads the windows straight out of the
    /// input (only the first and the last frames are zero-padded copies) and writes the
    /// `[8, T, 64]` tensor directly, where the stream copies every sample into its framer
    /// and every frame twice (with `fast_atan2`: 104 → 77 ms for 60 s, docs/BENCHMARKS.md).
    pub fn compute(&mut self, left: &[f32], right: &[f32]) -> Result<Features, BtffError> {
        check_block(left, right, 0)?;
        let StftConfig { hop_samples: hop, win_len, .. } = self.config.stft;
        let lead = self.config.stft.lead();
        let (n, t) = (left.len(), self.config.frames(left.len()));
        let mut data = vec![0.0f32; FRAME_LEN * t];
        let mut frame = BtffFrame([[0.0; N_BANDS]; N_CHANNELS]);
        let (mut pad_l, mut pad_r) = (vec![0.0f32; win_len], vec![0.0f32; win_len]);
        for m in 0..t {
            // Frame m covers samples [m·hop − lead, m·hop − lead + win_len), zeros outside.
            let start = (m * hop) as isize - lead as isize;
            let (l, r) = if start >= 0 && start as usize + win_len <= n {
                let s = start as usize;
                (&left[s..s + win_len], &right[s..s + win_len])
            } else {
                for (pad, x) in [(&mut pad_l, left), (&mut pad_r, right)] {
                    for (j, v) in pad.iter_mut().enumerate() {
                        let i = start + j as isize;
                        *v = if i >= 0 && (i as usize) < n { x[i as usize] } else { 0.0 };
                    }
                }
                (&pad_l[..], &pad_r[..])
            };
            self.frame(l, r, &mut frame);
            for c in [ch::MS_L, ch::MS_R, ch::ITD, ch::ILD, ch::SC_L, ch::SC_R] {
                let dst = (c * t + m) * N_BANDS;
                data[dst..dst + N_BANDS].copy_from_slice(&frame.0[c]);
            }
        }
        for (v, ms) in [(ch::V_L, ch::MS_L), (ch::V_R, ch::MS_R)] {
            // MS comes before V in the tensor: split there to read one while writing the other.
            let (head, tail) = data.split_at_mut(v * t * N_BANDS);
            let ms_rows = &head[ms * t * N_BANDS..(ms + 1) * t * N_BANDS];
            let row = |m: usize| &ms_rows[m * N_BANDS..(m + 1) * N_BANDS];
            for (m, out) in tail[..t * N_BANDS].chunks_exact_mut(N_BANDS).enumerate() {
                let (prev, next) = ((m > 0).then(|| row(m - 1)), (m + 1 < t).then(|| row(m + 1)));
                for (b, o) in out.iter_mut().enumerate() {
                    *o = v_diff(prev.map(|p| p[b]), row(m)[b], next.map(|n| n[b]));
                }
            }
        }
        Ok(Features { frames: t, data })
    }

    /// A streaming extractor with this configuration.
    pub fn stream(&self) -> BtffStream {
        BtffStream::with_extractor(self.clone())
    }

    /// Everything but V for one frame: fills `out` with channels MS, ITD, ILD, SC (V left 0).
    ///
    /// On x86-64 CPUs with AVX2 the same code is compiled a second time with AVX2 enabled
    /// and picked at run time (the portable build targets SSE2 only: 4 lanes instead of 8);
    /// no FMA, so both give bit-identical results (`avx2_and_portable_frames_are_identical`).
    fn frame(&mut self, left: &[f32], right: &[f32], out: &mut BtffFrame) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: `frame_avx2` needs nothing but AVX2, which the running CPU was just
            // checked to have.
            #[allow(unsafe_code)]
            unsafe {
                return self.frame_avx2(left, right, out);
            }
        }
        self.frame_portable(left, right, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn frame_avx2(&mut self, left: &[f32], right: &[f32], out: &mut BtffFrame) {
        self.frame_portable(left, right, out);
    }

    #[inline(always)]
    fn frame_portable(&mut self, left: &[f32], right: &[f32], out: &mut BtffFrame) {
        self.stft.transform(left, right, &mut self.pl, &mut self.pr);
        let floor2 = self.config.floor * self.config.floor;
        for (s, p) in self.sl.iter_mut().zip(&self.pl) {
            *s = power_db(p.norm_sqr().max(floor2));
        }
        for (s, p) in self.sr.iter_mut().zip(&self.pr) {
            *s = power_db(p.norm_sqr().max(floor2));
        }
        let o = &mut out.0;
        self.full.apply(&self.sl, &mut o[ch::MS_L]);
        self.full.apply(&self.sr, &mut o[ch::MS_R]);
        let (i0, i1) = self.config.itd_bins;
        for (k, t) in (i0..=i1).zip(self.tmp.iter_mut()) {
            let z = self.pl[k].conj() * self.pr[k];
            *t = fast_atan2(z.im, z.re) * self.inv_omega_ms[k - i0];
        }
        self.itd.apply(&self.tmp, &mut o[ch::ITD]);
        let (h0, h1) = self.config.high_bins;
        for (t, (l, r)) in self.tmp.iter_mut().zip(self.sl[h0..=h1].iter().zip(&self.sr[h0..=h1])) {
            *t = r - l;
        }
        self.high.apply(&self.tmp, &mut o[ch::ILD]);
        self.sc.apply(&self.sl[h0..=h1], &mut o[ch::SC_L]);
        self.sc.apply(&self.sr[h0..=h1], &mut o[ch::SC_R]);
        o[ch::V_L] = [0.0; N_BANDS];
        o[ch::V_R] = [0.0; N_BANDS];
    }
}

/// Streaming BTFF: push blocks of samples as they arrive, get finished frames back.
///
/// A frame is returned once its window is complete and the next frame is known (the
/// V-map's central difference needs it): ≈ 40 ms + 20 ms behind the newest sample.
/// `finish` returns the rest, so that the total is `ceil(samples / 640)` frames, equal to
/// [`Btff::compute`] on the whole buffer.
#[derive(Debug, Clone)]
pub struct BtffStream {
    btff: Btff,
    framer_l: Framer,
    framer_r: Framer,
    /// Frames computed but not yet returned (at most 2), with the frame before them.
    pending: VecDeque<BtffFrame>,
    previous: Option<BtffFrame>,
    finished: bool,
    /// The current frame's windowed samples (scratch).
    win_l: Vec<f32>,
    win_r: Vec<f32>,
}

impl BtffStream {
    pub fn new(config: BtffConfig) -> Self {
        Self::with_extractor(Btff::new(config))
    }

    fn with_extractor(btff: Btff) -> Self {
        let cfg = btff.config.stft;
        Self {
            btff,
            framer_l: Framer::new(cfg),
            framer_r: Framer::new(cfg),
            pending: VecDeque::new(),
            previous: None,
            finished: false,
            win_l: vec![0.0; cfg.win_len],
            win_r: vec![0.0; cfg.win_len],
        }
    }

    pub fn config(&self) -> &BtffConfig {
        &self.btff.config
    }

    /// Samples pushed so far per ear.
    pub fn samples_pushed(&self) -> u64 {
        self.framer_l.samples_pushed()
    }

    /// Starts over (as new).
    pub fn reset(&mut self) {
        *self = Self::with_extractor(self.btff.clone());
    }

    /// Pushes a block of both ears' samples; returns the frames that are now final.
    pub fn push(&mut self, left: &[f32], right: &[f32]) -> Result<Vec<BtffFrame>, BtffError> {
        if self.finished {
            return Err(BtffError::Finished);
        }
        check_block(left, right, self.framer_l.samples_pushed())?;
        self.framer_l.push(left);
        self.framer_r.push(right);
        let mut out = Vec::with_capacity(left.len() / self.btff.config.stft.hop_samples + 1);
        self.drain(false, &mut out);
        Ok(out)
    }

    /// Ends the input: returns the remaining frames (zero-padded at the end,
    /// docs/CONVENTIONS.md §4).
    pub fn finish(&mut self) -> Vec<BtffFrame> {
        let mut out = Vec::new();
        if self.finished {
            return out;
        }
        self.drain(true, &mut out);
        // The last frame: backward difference (or zero when it is the only one).
        if let Some(mut last) = self.pending.pop_front() {
            let prev = self.previous;
            set_v(&mut last, prev.as_ref(), None);
            out.push(last);
        }
        self.finished = true;
        out
    }

    fn drain(&mut self, flush: bool, out: &mut Vec<BtffFrame>) {
        loop {
            fn next(f: &mut Framer, flush: bool) -> Option<&[f32]> {
                if flush {
                    f.next_final_frame()
                } else {
                    f.next_frame()
                }
            }
            match (next(&mut self.framer_l, flush), next(&mut self.framer_r, flush)) {
                (Some(l), Some(r)) => {
                    self.win_l.copy_from_slice(l);
                    self.win_r.copy_from_slice(r);
                }
                _ => break,
            }
            self.framer_l.advance();
            self.framer_r.advance();
            let mut frame = BtffFrame([[0.0; N_BANDS]; N_CHANNELS]);
            self.btff.frame(&self.win_l, &self.win_r, &mut frame);
            self.pending.push_back(frame);
            if self.pending.len() == 2 {
                let next = self.pending[1];
                let mut cur = self.pending.pop_front().expect("two pending");
                let prev = self.previous;
                set_v(&mut cur, prev.as_ref(), Some(&next));
                self.previous = Some(cur);
                out.push(cur);
            }
        }
    }
}

/// `10·log10(p)` for a positive, normal `p` (the caller floors it at 1e-12), accurate to
/// about 1e-5 dB (tested against f64 over the whole range).
///
/// The logarithm was a quarter of the BTFF's time with libm's `log10f`; this form — exponent
/// from the bits, then `ln m = 2·atanh((m−1)/(m+1))` on the mantissa folded into
/// [√½, √2), five odd terms — has no calls or table look-ups, so the loop vectorizes.
#[inline(always)]
fn power_db(p: f32) -> f32 {
    const DB_PER_LN: f32 = 10.0 / std::f32::consts::LN_10;
    let bits = p.to_bits();
    let mut e = ((bits >> 23) & 0xff) as i32 - 127;
    let mut m = f32::from_bits((bits & 0x007f_ffff) | 0x3f80_0000);
    if m > std::f32::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let ln_m = 2.0 * s * (1.0 + s2 * (1.0 / 3.0 + s2 * (1.0 / 5.0 + s2 * (1.0 / 7.0 + s2 * (1.0 / 9.0)))));
    (ln_m + e as f32 * std::f32::consts::LN_2) * DB_PER_LN
}

/// Both ears' blocks have the same length and only finite samples (`base`: index of the
/// block's first sample in the stream, for the error).
/// The BTFF of two-ear audio at any supported sample rate, as it arrives: the streaming
/// resampler to 32 kHz ([`crate::dsp::audio::Resampler`], skipped at 32 kHz) feeding a
/// [`BtffStream`]. Over a stream its frames equal [`Btff::compute`] of the whole recording
/// resampled by [`crate::dsp::audio::resample`], whatever the block sizes (tested); a recording of
/// `n` samples gives [`ResampledBtffStream::frames_for`]`(n)` frames.
#[derive(Debug)]
pub struct ResampledBtffStream {
    resampler: Option<crate::dsp::audio::Resampler>,
    btff: BtffStream,
    rate: u32,
}

/// Errors of [`ResampledBtffStream`]: the resampler's or the extractor's.
#[derive(Debug, thiserror::Error)]
pub enum FeatureStreamError {
    #[error(transparent)]
    Audio(#[from] crate::AudioError),
    #[error(transparent)]
    Btff(#[from] BtffError),
}

impl ResampledBtffStream {
    /// A stream of `rate`-Hz audio with the extractor configuration `config`.
    pub fn new(config: BtffConfig, rate: u32) -> Result<Self, crate::AudioError> {
        let resampler = if rate == crate::SAMPLE_RATE {
            None
        } else {
            Some(crate::dsp::audio::Resampler::new(rate, crate::SAMPLE_RATE)?)
        };
        Ok(Self { resampler, btff: BtffStream::new(config), rate })
    }

    /// The frame count of a recording of `samples` samples per ear at the stream's rate:
    /// the resampler gives `ceil(samples · 32000 / rate)` samples, the BTFF one frame per hop.
    pub fn frames_for(&self, samples: u64) -> u64 {
        let n32 = crate::dsp::audio::resampled_len(samples, self.rate, crate::SAMPLE_RATE);
        n32.div_ceil(self.btff.config().stft.hop_samples as u64)
    }

    /// One block of both ears' samples at the stream's rate; returns the frames now final.
    pub fn push(&mut self, left: &[f32], right: &[f32]) -> Result<Vec<BtffFrame>, FeatureStreamError> {
        match &mut self.resampler {
            Some(rs) => {
                let (l, r) = rs.push(left, right)?;
                Ok(self.btff.push(&l, &r)?)
            }
            None => Ok(self.btff.push(left, right)?),
        }
    }

    /// Ends the input: the remaining frames.
    pub fn finish(&mut self) -> Result<Vec<BtffFrame>, FeatureStreamError> {
        let mut frames = Vec::new();
        if let Some(rs) = &mut self.resampler {
            let (l, r) = rs.finish()?;
            frames = self.btff.push(&l, &r)?;
        }
        frames.extend(self.btff.finish());
        Ok(frames)
    }
}

fn check_block(left: &[f32], right: &[f32], base: u64) -> Result<(), BtffError> {
    if left.len() != right.len() {
        return Err(BtffError::LengthMismatch { left: left.len(), right: right.len() });
    }
    for (ear, x) in [("left", left), ("right", right)] {
        if let Some((i, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(BtffError::NonFinite { ear, index: base + i as u64, value });
        }
    }
    Ok(())
}

/// The V-map's time difference of one band (Eq. 4.10–4.11): central inside, forward at the
/// first frame, backward at the last, zero for a single frame. One function for both the
/// stream and the whole-buffer path, so they agree bit for bit.
#[inline]
fn v_diff(prev: Option<f32>, cur: f32, next: Option<f32>) -> f32 {
    match (prev, next) {
        (Some(p), Some(n)) => 0.5 * (n - p),
        (None, Some(n)) => n - cur,
        (Some(p), None) => cur - p,
        (None, None) => 0.0,
    }
}

/// Fills the V channels of `cur` from the MS channels of its neighbours (Eq. 4.10–4.11).
fn set_v(cur: &mut BtffFrame, prev: Option<&BtffFrame>, next: Option<&BtffFrame>) {
    for (v, ms) in [(ch::V_L, ch::MS_L), (ch::V_R, ch::MS_R)] {
        for b in 0..N_BANDS {
            cur.0[v][b] = v_diff(prev.map(|p| p.0[ms][b]), cur.0[ms][b], next.map(|n| n.0[ms][b]));
        }
    }
}

/// `atan2(y, x)` in radians, within 3.5e-7 of f64's (1.5 f32 ulp at π), tested over the
/// circle and at the signed zeros and axes, where it returns exactly what `f32::atan2` does:
/// 0 for (0, 0), ±π for (±0, x < 0).
///
/// libm's `atan2f` was 12 % of the BTFF's time (96 calls a frame, `perf`); this inlined form
/// (octant folding by min/max and selects, then an odd degree-15 polynomial fitted for minimax
/// error on [0, 1]) has no call and no table.
#[inline(always)]
fn fast_atan2(y: f32, x: f32) -> f32 {
    const C: [f32; 8] = [
        0.999_999_3,
        -0.333_298_6,
        0.199_465_66,
        -0.139_086_3,
        0.096_421_96,
        -0.055_912_28,
        0.021_862_91,
        -0.004_054_551,
    ];
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    let a = if hi > 0.0 { lo / hi } else { 0.0 };
    let u = a * a;
    let mut p = C[7];
    for c in C[..7].iter().rev() {
        p = p * u + c;
    }
    let mut r = p * a;
    if ay > ax {
        r = std::f32::consts::FRAC_PI_2 - r;
    }
    if x.is_sign_negative() {
        r = std::f32::consts::PI - r;
    }
    r.copysign(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straightforward f64 implementation of docs/BTFF.md with a naive DFT and the per-bin
    /// V definition (difference of S per bin, then Mel), for a short signal.
    fn reference(left: &[f32], right: &[f32], cfg: &BtffConfig, btff: &Btff) -> Vec<[[f64; N_BANDS]; N_CHANNELS]> {
        let (hop, win, nfft) = (cfg.stft.hop_samples, cfg.stft.win_len, cfg.stft.n_fft);
        let t = cfg.frames(left.len());
        let bins = nfft / 2 + 1;
        let spec = |x: &[f32], m: usize| -> Vec<(f64, f64)> {
            (0..bins)
                .map(|k| {
                    let (mut re, mut im) = (0.0, 0.0);
                    for j in 0..win {
                        let n = (hop * m + j) as i64 - (hop / 2) as i64;
                        if n < 0 || n as usize >= x.len() {
                            continue;
                        }
                        let w = 0.5 - 0.5 * (2.0 * std::f64::consts::PI * j as f64 / win as f64).cos();
                        let a = -2.0 * std::f64::consts::PI * (k * j) as f64 / nfft as f64;
                        re += f64::from(x[n as usize]) * w * a.cos();
                        im += f64::from(x[n as usize]) * w * a.sin();
                    }
                    (re / win as f64, im / win as f64)
                })
                .collect()
        };
        let db = |p: (f64, f64)| 20.0 * p.0.hypot(p.1).max(1e-6).log10();
        let mel = |bank: &FilterBank, v: &[f64]| -> [f64; N_BANDS] {
            let mut o = [0.0; N_BANDS];
            for (b, row) in bank.dense().iter().enumerate() {
                o[b] = row.iter().zip(v).map(|(w, x)| f64::from(*w) * x).sum();
            }
            o
        };
        let pl: Vec<_> = (0..t).map(|m| spec(left, m)).collect();
        let pr: Vec<_> = (0..t).map(|m| spec(right, m)).collect();
        let sl: Vec<Vec<f64>> = pl.iter().map(|f| f.iter().map(|p| db(*p)).collect()).collect();
        let sr: Vec<Vec<f64>> = pr.iter().map(|f| f.iter().map(|p| db(*p)).collect()).collect();
        let hz = cfg.bin_hz();
        (0..t)
            .map(|m| {
                let mut o = [[0.0; N_BANDS]; N_CHANNELS];
                o[ch::MS_L] = mel(&btff.full, &sl[m]);
                o[ch::MS_R] = mel(&btff.full, &sr[m]);
                for (c, s) in [(ch::V_L, &sl), (ch::V_R, &sr)] {
                    let d: Vec<f64> = (0..bins)
                        .map(|k| match t {
                            1 => 0.0,
                            _ if m == 0 => s[1][k] - s[0][k],
                            _ if m == t - 1 => s[m][k] - s[m - 1][k],
                            _ => 0.5 * (s[m + 1][k] - s[m - 1][k]),
                        })
                        .collect();
                    o[c] = mel(&btff.full, &d);
                }
                let itd: Vec<f64> = (1..=96)
                    .map(|k| {
                        let (a, b) = (pl[m][k], pr[m][k]);
                        // conj(a)·b
                        let (re, im) = (a.0 * b.0 + a.1 * b.1, a.0 * b.1 - a.1 * b.0);
                        im.atan2(re) / (2.0 * std::f64::consts::PI * k as f64 * hz) * 1000.0
                    })
                    .collect();
                o[ch::ITD] = mel(&btff.itd, &itd);
                let ild: Vec<f64> = (320..=1024).map(|k| sr[m][k] - sl[m][k]).collect();
                o[ch::ILD] = mel(&btff.high, &ild);
                o[ch::SC_L] = mel(&btff.sc, &sl[m][320..=1024]);
                o[ch::SC_R] = mel(&btff.sc, &sr[m][320..=1024]);
                o
            })
            .collect()
    }

    fn noise(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed;
        (0..n)
            .map(|_| {
                s = crate::rng::lcg(s);
                ((s >> 33) as f64 / (1u64 << 31) as f64 - 0.5) as f32
            })
            .collect()
    }

    #[test]
    fn mirrored_features_are_the_features_of_the_swapped_ears() {
        // Lopsided: noise reaching the right ear 5 samples (0.16 ms) late at half the level,
        // plus noise only the right ear hears. Every bin of both ears carries signal and no
        // interaural phase nears ±π below 1.5 kHz (≤ ≈ 110°), so no ITD value sits on the
        // branch cut, where rounding could pick either side.
        let n = 640 * 40;
        let src = noise(n, 3);
        let extra = noise(n, 4);
        let right: Vec<f32> = (0..n).map(|i| 0.5 * if i >= 5 { src[i - 5] } else { 0.0 } + 0.2 * extra[i]).collect();
        let mut btff = BtffConfig::default().init();
        let f = btff.compute(&src, &right).unwrap();
        let swapped = btff.compute(&right, &src).unwrap();
        let m = f.mirrored();
        for c in 0..N_CHANNELS {
            let worst = m.channel(c).iter().zip(swapped.channel(c)).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
            assert!(worst < 1e-4, "{}: mirrored differs from the swapped ears by {worst}", CHANNELS[c]);
        }
        // Not the identity on this lopsided input, and an involution.
        let moved = f.as_slice().iter().zip(m.as_slice()).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(moved > 1.0, "mirroring moved the features by only {moved}");
        assert_eq!(m.mirrored(), f);
    }

    #[test]
    fn a_frame_range_holds_those_frames_of_every_channel() {
        let f = Features::from_raw((0..FRAME_LEN * 7).map(|i| i as f32).collect()).unwrap();
        let part = f.frame_range(2..5).unwrap();
        assert_eq!(part.shape(), [N_CHANNELS, 3, N_BANDS]);
        for c in 0..N_CHANNELS {
            for t in 0..3 {
                for b in [0, 17, N_BANDS - 1] {
                    assert_eq!(part.get(c, t, b), f.get(c, t + 2, b));
                }
            }
        }
        assert_eq!(f.frame_range(0..7).unwrap(), f);
        assert!(f.frame_range(3..3).is_none() && f.frame_range(5..8).is_none());
    }

    #[test]
    fn matches_a_naive_f64_reference_of_spec_3() {
        for scale in [BandScale::Mel, BandScale::Linear] {
            let cfg = BtffConfig::default().with_sc_scale(scale);
            let mut btff = cfg.init();
            // 7 frames: noise with a gap of silence, different in each ear.
            let n = 640 * 6 + 100;
            let mut l = noise(n, 7);
            let r: Vec<f32> = noise(n, 8).iter().zip(&l).map(|(a, b)| 0.3 * a + 0.7 * b).collect();
            l[1500..2200].fill(0.0);
            let f = btff.compute(&l, &r).unwrap();
            assert_eq!(f.frames(), 7);
            let want = reference(&l, &r, &cfg, &btff);
            for (m, w) in want.iter().enumerate() {
                for c in 0..N_CHANNELS {
                    for b in 0..N_BANDS {
                        let (got, exp) = (f64::from(f.get(c, m, b)), w[c][b]);
                        let tol = if c == ch::ITD { 1e-4 } else { 2e-3 };
                        assert!((got - exp).abs() < tol, "{} frame {m} band {b}: {got} vs {exp}", CHANNELS[c]);
                    }
                }
            }
        }
    }

    #[test]
    #[allow(unsafe_code)]
    fn avx2_and_portable_frames_are_identical() {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            let mut btff = BtffConfig::default().init();
            let (l, r) = (noise(1280, 3), noise(1280, 4));
            let zero = vec![0.0f32; 1280];
            for (a, b) in [(&l, &r), (&zero, &r), (&l, &l)] {
                let (mut p, mut v) = (BtffFrame([[0.0; N_BANDS]; N_CHANNELS]), BtffFrame([[1.0; N_BANDS]; N_CHANNELS]));
                btff.frame_portable(a, b, &mut p);
                // SAFETY: AVX2 is present (checked above).
                unsafe { btff.frame_avx2(a, b, &mut v) };
                for c in 0..N_CHANNELS {
                    for k in 0..N_BANDS {
                        assert_eq!(p.0[c][k].to_bits(), v.0[c][k].to_bits(), "{} band {k}", CHANNELS[c]);
                    }
                }
            }
        }
    }

    #[test]
    fn fast_atan2_matches_f64_and_f32_special_values() {
        let mut worst = 0.0f64;
        for i in 0..100_000 {
            let th = -std::f64::consts::PI + 2.0 * std::f64::consts::PI * i as f64 / 100_000.0;
            for r in [1e-20f64, 1e-3, 1.0, 7e4] {
                let (y, x) = ((r * th.sin()) as f32, (r * th.cos()) as f32);
                let exact = f64::from(y).atan2(f64::from(x));
                worst = worst.max((f64::from(fast_atan2(y, x)) - exact).abs());
            }
        }
        assert!(worst < 3.5e-7, "max error {worst} rad");
        for (y, x) in [
            (0.0f32, 0.0f32),
            (-0.0, 0.0),
            (0.0, -0.0),
            (-0.0, -0.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (1.0, -0.0),
            (0.0, 3.0),
        ] {
            let (got, want) = (fast_atan2(y, x), y.atan2(x));
            assert!(
                got == want && got.is_sign_negative() == want.is_sign_negative(),
                "atan2({y}, {x}) = {got}, f32 says {want}"
            );
        }
    }

    #[test]
    fn power_db_matches_f64_log10() {
        let mut worst = 0.0f64;
        let mut p = 1e-12f32;
        while p < 1e6 {
            for q in [p, p * 1.0001, f32::from_bits(p.to_bits() + 1)] {
                let exact = 10.0 * f64::from(q).log10();
                worst = worst.max((f64::from(power_db(q)) - exact).abs());
            }
            p *= 1.0137;
        }
        assert!(worst < 2e-5, "max error {worst} dB");
        assert_eq!(power_db(1.0), 0.0);
    }

    #[test]
    fn single_frame_has_zero_v() {
        let mut btff = BtffConfig::default().init();
        let f = btff.compute(&noise(300, 1), &noise(300, 2)).unwrap();
        assert_eq!(f.frames(), 1);
        assert!(f.channel(ch::V_L).iter().chain(f.channel(ch::V_R)).all(|v| *v == 0.0));
    }

    #[test]
    fn push_errors_are_typed() {
        let mut s = BtffConfig::default().init().stream();
        assert_eq!(s.push(&[0.0; 3], &[0.0; 2]), Err(BtffError::LengthMismatch { left: 3, right: 2 }));
        assert!(matches!(s.push(&[0.0, f32::NAN], &[0.0; 2]), Err(BtffError::NonFinite { ear: "left", index: 1, .. })));
        s.push(&[0.0; 10], &[0.0; 10]).unwrap();
        assert!(matches!(s.push(&[0.0], &[f32::INFINITY]), Err(BtffError::NonFinite { ear: "right", index: 10, .. })));
        assert_eq!(s.finish().len(), 1);
        assert_eq!(s.push(&[0.0], &[0.0]), Err(BtffError::Finished));
    }
}

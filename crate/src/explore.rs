//! The cue explorer's computations (the page's "HRTF cue explorer" draws them): a direction
//! and a source sound rendered through an HRIR set, anechoic or in a shoebox room of
//! [`crate::data::room`], with the sound's BTFF and the cues of the HRIR or BRIR pair (ITD,
//! ILD spectrum, notches: [`crate::hrtf::cues`]); the room's cue curves over the set; a class
//! sound for the model to localize. Pure and I/O-free: the page runs this code in wasm and the
//! tests here run it natively.
//!
//! The room: 7 × 5.5 × 3 m, the head at its centre (3.5, 2.75, 1.5) m facing +y (yaw 0), an
//! RT60 from 0.2 to 1 s and a source distance from 0.5 to 3 m.

use thiserror::Error;

use crate::data::corpus::signal;
use crate::data::corpus::synth_sounds::SynthKind;
use crate::data::labels::LabelRow;
use crate::data::render::{render_mono, Convolver};
use crate::data::room::{Brir, BrirConfig, Placement, Room, RoomError, RoomRenderer, RoomScratch};
use crate::features::btff::{self, BtffConfig, Features};
use crate::geometry::Direction;
use crate::hrtf::cues::{self, Notch};
use crate::hrtf::{HrirSet, HrtfError};
use crate::BtffError;

/// Why a sound could not be rendered or a file not read as an HRIR set.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ExploreError {
    #[error(transparent)]
    Hrtf(#[from] HrtfError),
    #[error("{0} — give a SOFA (.sofa) file or a .hrir file from `biseld hrtf import`")]
    NotAnHrtfFile(HrtfError),
    #[error(transparent)]
    Features(#[from] BtffError),
    #[error(transparent)]
    Room(#[from] RoomError),
}

/// FFT length of the cue spectra (HRIRs are shorter; zero-padded).
pub const FFT: usize = 1024;
/// Seconds of sound rendered per direction.
const SOUND_S: f64 = 1.0;

/// The source sounds the explorer offers (generated, so nothing needs a licence).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Noise,
    Clicks,
    Harmonic,
}

impl Source {
    pub const ALL: [Source; 3] = [Source::Noise, Source::Clicks, Source::Harmonic];
    pub fn key(self) -> &'static str {
        match self {
            Source::Noise => "noise",
            Source::Clicks => "clicks",
            Source::Harmonic => "harmonic",
        }
    }
    pub fn label(self) -> &'static str {
        match self {
            Source::Noise => "white noise",
            Source::Clicks => "click train (10 per second)",
            Source::Harmonic => "voice-like tone (150 Hz harmonics)",
        }
    }

    /// `SOUND_S` seconds of the source at 32 kHz, peak 0.5, seeded (the same every time).
    pub fn samples(self) -> Vec<f32> {
        let n = (SOUND_S * f64::from(crate::SAMPLE_RATE)) as usize;
        let fs = crate::SAMPLE_RATE as f32;
        let mut rng = crate::rng::SplitMix64(1);
        let mut rnd = move || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
        let x: Vec<f32> = match self {
            Source::Noise => (0..n).map(|_| rnd()).collect(),
            Source::Clicks => {
                (0..n).map(|i| if i % 3200 < 16 { 1.0 - (i % 3200) as f32 / 16.0 } else { 0.0 }).collect()
            }
            Source::Harmonic => (0..n)
                .map(|i| {
                    let t = i as f32 / fs;
                    (1..=40).map(|k| (std::f32::consts::TAU * 150.0 * k as f32 * t).sin() / k as f32).sum::<f32>()
                })
                .collect(),
        };
        let peak = x.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-9);
        x.iter().map(|v| v * 0.5 / peak).collect()
    }
}

/// A class sound rendered at a direction for the model to localize ("let the model localize
/// it"): a binaural WAV to analyse as a file, and its reference labels — the sound's active
/// 100-ms frames at the measured direction used — drawn in grey beside the estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Localize {
    pub name: String,
    pub wav: Vec<u8>,
    pub labels: Vec<LabelRow>,
}

/// `kind`'s procedural 5-s sound (the corpus's own CC0 generator, setting 1, variant 0, at
/// the corpus's event level) from the set's direction nearest to (az, el).
pub fn localize_render(set: &HrirSet, az: f32, el: f32, kind: SynthKind) -> Result<Localize, ExploreError> {
    let mut x = kind.render(1, 0);
    signal::normalize_level(&mut x);
    let active = signal::activity(&x);
    let (st, used) = render_mono(set, Direction::new(az, el), &x)?;
    let labels = (0..active.len())
        .filter(|&f| active[f])
        .map(|f| LabelRow::new(f as u32, kind.class() as u8, used.azimuth, used.elevation))
        .collect();
    Ok(Localize {
        name: format!(
            "explorer: {} at azimuth {:.0}°, elevation {:.0}°",
            crate::CLASS_NAMES[kind.class()],
            used.azimuth,
            used.elevation
        ),
        wav: crate::dsp::audio::encode_wav_f32(&st),
        labels,
    })
}

/// The cues of a whole set (computed once per set).
#[derive(Debug, PartialEq)]
pub struct SetCues {
    pub itd_vs_azimuth: Vec<(f32, f32)>,
    pub notches: Vec<(f32, Vec<Notch>)>,
}

/// A sound at the two ears, its BTFF and the medians of its ITD- and ILD-maps (what the
/// readout says the network sees).
#[derive(Debug, Clone, PartialEq)]
pub struct Sound {
    pub left: Vec<f32>,
    pub right: Vec<f32>,
    pub features: Features,
    /// Median of the ITD-map (ms, + = right) and of the ILD-map (dB, + = right).
    pub itd_ms: f32,
    pub ild_db: f32,
}

impl Sound {
    pub fn new(left: Vec<f32>, right: Vec<f32>) -> Result<Self, ExploreError> {
        let features = BtffConfig::default().init().compute(&left, &right)?;
        let itd_ms = median(features.channel(btff::ch::ITD));
        let ild_db = median(features.channel(btff::ch::ILD));
        Ok(Self { left, right, features, itd_ms, ild_db })
    }
}

/// One direction rendered without a room.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    /// The measured direction actually used (the set's nearest).
    pub used: Direction,
    pub sound: Sound,
    /// The HRIR pair's own ITD and ILD spectrum (1/6-octave smoothed, on [`FFT`] points).
    pub hrir_itd_ms: f32,
    pub ild_spectrum: Vec<f32>,
}

fn median(v: &[f32]) -> f32 {
    crate::metrics::median(v.iter().map(|&x| f64::from(x))).map_or(0.0, |m| m as f32)
}

/// Renders `source` from the set's direction nearest to (az, el) and computes its BTFF and cues.
pub fn render(set: &HrirSet, az: f32, el: f32, source: Source) -> Result<Rendered, ExploreError> {
    let (stereo, used) = render_mono(set, Direction::new(az, el), &source.samples())?;
    let (l, r) = set.pair(set.nearest(used))?;
    Ok(Rendered {
        used,
        hrir_itd_ms: cues::itd_ms(l, r, set.sample_rate()),
        ild_spectrum: cues::ild_db(l, r, FFT, set.sample_rate(), 1.0 / 6.0),
        sound: Sound::new(stereo.left, stereo.right)?,
    })
}

/// The cues of the whole set: the ITD on the horizontal plane and the median plane's notches.
pub fn set_cues(set: &HrirSet) -> SetCues {
    SetCues {
        itd_vs_azimuth: cues::itd_vs_azimuth(set, 0.0),
        notches: cues::median_plane_notches(set, FFT, NOTCH_MIN_DB),
    }
}

// ---------------------------------------------------------------- the room

/// The explorer's room, m: a 7 × 5.5 × 3 m shoebox (`crate::data::room`) …
pub const ROOM_SIZE_M: [f32; 3] = [7.0, 5.5, 3.0];
/// … the head at its centre, ears 1.5 m high …
pub const ROOM_HEAD_M: [f32; 3] = [3.5, 2.75, 1.5];
/// … facing +y (yaw 0°): a direction's azimuth and elevation are the same in the head's frame
/// and in the room.
pub const ROOM_YAW_DEG: f32 = 0.0;
/// The RT60 slider, s: range and step (default [`RoomSetting::default`]).
pub const RT60_RANGE_S: (f32, f32) = (0.2, 1.0);
pub const RT60_STEP_S: f32 = 0.05;
/// The source-distance slider, m: range and step.
pub const DISTANCE_RANGE_M: (f32, f32) = (0.5, 3.0);
pub const DISTANCE_STEP_M: f32 = 0.1;
/// The head's least distance from a wall the renderer checks, m (the head is 1.5 m from the
/// nearest surface, so it always passes).
const ROOM_HEAD_MARGIN_M: f32 = 0.5;
/// Seeds of the tail's noise bank and of each render's noise: fixed, so a setting always gives
/// the same BRIR (and the same readout).
const ROOM_BANK_SEED: u64 = 1;
const ROOM_TAIL_SEED: u64 = 1;
/// Band of the mean ILD, Hz (as `cues::front_back_twin`'s).
pub const ILD_MEAN_BAND_HZ: (f32, f32) = (300.0, 16_000.0);
/// Least depth of a notch, dB (as the set's median-plane notches).
const NOTCH_MIN_DB: f32 = 3.0;
/// Azimuth step of the room's ITD curve on the horizontal plane, degrees.
const SWEEP_AZIMUTH_STEP: f32 = 15.0;

/// The room controls' values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoomSetting {
    pub rt60_s: f32,
    pub distance_m: f32,
}

impl Default for RoomSetting {
    fn default() -> Self {
        Self { rt60_s: 0.5, distance_m: 2.0 }
    }
}

impl RoomSetting {
    pub fn label(&self) -> String {
        format!("room {:.2} s {:.1} m", self.rt60_s, self.distance_m)
    }
}

/// The room's renderer for one HRIR set (its noise bank is built once per set: see
/// the page keeps it).
pub fn room_renderer(set: &HrirSet) -> Result<RoomRenderer, RoomError> {
    RoomRenderer::new(set, BrirConfig::default(), ROOM_BANK_SEED)
}

/// The BRIR pair of a source `setting.distance_m` from the head in head-frame direction `dir`,
/// in the explorer's room with RT60 `setting.rt60_s` (Eyring, the core's spectral shape).
/// A source outside the room (or too near a wall) is the renderer's `RoomError`.
pub fn room_brir(
    renderer: &RoomRenderer,
    set: &HrirSet,
    setting: RoomSetting,
    dir: Direction,
    scratch: &mut RoomScratch,
) -> Result<Brir, RoomError> {
    let room = Room::from_rt60(ROOM_SIZE_M, setting.rt60_s)?;
    let place = Placement::towards(ROOM_HEAD_M, ROOM_YAW_DEG, dir, setting.distance_m);
    renderer.render(set, &room, &place, ROOM_HEAD_MARGIN_M, ROOM_TAIL_SEED, scratch)
}

/// FFT length of a BRIR's magnitude and ILD spectra: the next power of two ≥ its length (the
/// whole BRIR, tail included — the long-term spectrum a steady sound has in the room, which
/// is what the rendered sound's BTFF sees; at most 32768 points for the 1-s longest BRIR),
/// never shorter than the HRIRs' [`FFT`].
pub fn room_fft_len(brir_len: usize) -> usize {
    brir_len.next_power_of_two().max(FFT)
}

/// The mean of an ILD spectrum (on `fft_len`'s bins) over [`ILD_MEAN_BAND_HZ`], dB.
pub fn mean_ild_db(spectrum: &[f32], fft_len: usize, rate: u32) -> f32 {
    let (lo, hi) = ILD_MEAN_BAND_HZ;
    let (sum, n) = cues::bin_hz(fft_len, rate)
        .iter()
        .zip(spectrum)
        .filter(|(f, d)| (lo..=hi).contains(*f) && d.is_finite())
        .fold((0.0f64, 0usize), |(s, n), (_, d)| (s + f64::from(*d), n + 1));
    if n == 0 {
        0.0
    } else {
        (sum / n as f64) as f32
    }
}

/// N1 and N2 (the lowest two notches of 4–16 kHz at least [`NOTCH_MIN_DB`] deep) of an ear's
/// impulse response on `fft_len` points, 1/6-octave smoothed (as `cues::median_plane_notches`).
pub fn ear_notches(ir: &[f32], fft_len: usize, rate: u32) -> Vec<Notch> {
    let mag = cues::magnitude_db(ir, fft_len, rate, cues::NOTCH_SMOOTH_OCTAVES);
    let mut n =
        cues::notches(&cues::bin_hz(fft_len, rate), &mag, cues::NOTCH_BAND_HZ.0, cues::NOTCH_BAND_HZ.1, NOTCH_MIN_DB);
    n.truncate(2);
    n
}

fn energy(x: &[f32]) -> f64 {
    x.iter().map(|v| f64::from(*v).powi(2)).sum()
}

/// One direction rendered in the room.
#[derive(Debug, Clone, PartialEq)]
pub struct RoomRendered {
    pub setting: RoomSetting,
    /// The measured direction used (as the anechoic render's: the direct path goes through
    /// the same HRIR pair).
    pub used: Direction,
    /// The source convolved with the BRIR pair (`Convolver`).
    pub sound: Sound,
    /// The BRIR pair's ITD (`cues::itd_ms`), its ILD spectrum (`cues::ild_db`, 1/6 octave, on
    /// `fft_len` points) and that spectrum's mean over [`ILD_MEAN_BAND_HZ`].
    pub brir_itd_ms: f32,
    pub ild_spectrum: Vec<f32>,
    pub fft_len: usize,
    pub brir_ild_db: f32,
    /// The HRIR pair's mean ILD (the anechoic counterpart of `brir_ild_db`).
    pub hrir_ild_db: f32,
    /// Left-ear notches of the HRIR and of the BRIR here.
    pub hrir_notches: Vec<Notch>,
    pub brir_notches: Vec<Notch>,
    /// BRIR length (samples), where its diffuse tail starts, and its energy after that.
    pub brir_len: usize,
    pub tail_start: usize,
    pub tail_energy: f32,
    /// Direct-to-reverberant energy ratio, dB: the HRIR pair's energy (the direct path, gain 1
    /// at sample 0) over the energy of BRIR − HRIR (everything the room adds), both ears.
    pub drr_db: f32,
}

/// `source` from the set's direction nearest to `dir`, in the room at `setting`: the sound and
/// the BRIR pair's cues. A setting the room cannot take is the renderer's [`RoomError`].
pub fn render_room(
    renderer: &RoomRenderer,
    set: &HrirSet,
    dir: Direction,
    source: Source,
    setting: RoomSetting,
) -> Result<RoomRendered, ExploreError> {
    let index = set.nearest(dir);
    let (hl, hr) = set.pair(index)?;
    let used = set.directions()[index];
    let brir = room_brir(renderer, set, setting, used, &mut renderer.scratch())?;
    let (left, right) = room_sound(&brir, &source.samples());
    let rate = set.sample_rate();
    let fft_len = room_fft_len(brir.left.len());
    let ild_spectrum = cues::ild_db(&brir.left, &brir.right, fft_len, rate, 1.0 / 6.0);
    let hrir_ild = cues::ild_db(hl, hr, FFT, rate, 1.0 / 6.0);
    let residual = |b: &[f32], h: &[f32]| -> f64 {
        b.iter().enumerate().map(|(i, v)| f64::from(v - h.get(i).copied().unwrap_or(0.0)).powi(2)).sum()
    };
    let direct = energy(hl) + energy(hr);
    let reverb = residual(&brir.left, hl) + residual(&brir.right, hr);
    let tail = |x: &[f32]| energy(x.get(brir.tail_start..).unwrap_or(&[]));
    Ok(RoomRendered {
        setting,
        used,
        sound: Sound::new(left, right)?,
        brir_itd_ms: cues::itd_ms(&brir.left, &brir.right, rate),
        brir_ild_db: mean_ild_db(&ild_spectrum, fft_len, rate),
        hrir_ild_db: mean_ild_db(&hrir_ild, FFT, rate),
        ild_spectrum,
        fft_len,
        hrir_notches: ear_notches(hl, FFT, rate),
        brir_notches: ear_notches(&brir.left, fft_len, rate),
        brir_len: brir.left.len(),
        tail_start: brir.tail_start,
        tail_energy: (tail(&brir.left) + tail(&brir.right)) as f32,
        drr_db: (10.0 * (direct.max(1e-30) / reverb.max(1e-30)).log10()) as f32,
    })
}

/// `x` convolved with each ear of `brir` (full convolution, `x.len() + brir.len() − 1`).
pub fn room_sound(brir: &Brir, x: &[f32]) -> (Vec<f32>, Vec<f32>) {
    let mut conv = Convolver::new(brir.left.len().max(brir.right.len()));
    (conv.convolve(x, &brir.left), conv.convolve(x, &brir.right))
}

/// The room's cues over the set, for the ITD and notch plots: the BRIR pair's ITD on the
/// horizontal plane (every [`SWEEP_AZIMUTH_STEP`]°) and the left ear's N1/N2 on the median
/// plane. Directions whose source would lie outside the room at this distance are left out.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RoomSweep {
    pub setting: RoomSetting,
    pub itd_vs_azimuth: Vec<(f32, f32)>,
    pub notches: Vec<(f32, Vec<Notch>)>,
    /// Directions left out (the source would be outside the room).
    pub left_out: usize,
}

/// One direction of a [`RoomSweep`]: a set index on the horizontal plane (for the ITD), or a
/// median-plane angle and its set index (for the notches).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SweepPoint {
    Horizontal(usize),
    Median(f32, usize),
}

/// The directions a [`RoomSweep`] renders: the set's horizontal-plane direction nearest to
/// each multiple of [`SWEEP_AZIMUTH_STEP`]° (each once), then every median-plane direction.
pub fn sweep_points(set: &HrirSet) -> Vec<SweepPoint> {
    let horizontal = set.select(|d| d.elevation.abs() <= 0.5);
    let dirs = set.directions();
    let mut picked: Vec<usize> = Vec::new();
    let steps = (360.0 / SWEEP_AZIMUTH_STEP).round() as i32;
    for k in 0..steps {
        let target = Direction::new(-180.0 + SWEEP_AZIMUTH_STEP * (k as f32 + 1.0), 0.0);
        let near =
            horizontal.iter().copied().min_by(|a, b| dirs[*a].angle_to(target).total_cmp(&dirs[*b].angle_to(target)));
        if let Some(i) = near.filter(|i| dirs[*i].angle_to(target) <= SWEEP_AZIMUTH_STEP / 2.0) {
            if !picked.contains(&i) {
                picked.push(i);
            }
        }
    }
    let mut points: Vec<SweepPoint> = picked.into_iter().map(SweepPoint::Horizontal).collect();
    points.extend(cues::median_plane(set).into_iter().map(|(phi, i)| SweepPoint::Median(phi, i)));
    points
}

/// Renders one [`SweepPoint`] into `acc`.
pub fn sweep_step(
    renderer: &RoomRenderer,
    set: &HrirSet,
    point: SweepPoint,
    scratch: &mut RoomScratch,
    acc: &mut RoomSweep,
) {
    let rate = set.sample_rate();
    let (SweepPoint::Horizontal(i) | SweepPoint::Median(_, i)) = point;
    let Some(&d) = set.directions().get(i) else { return };
    let Ok(brir) = room_brir(renderer, set, acc.setting, d, scratch) else {
        acc.left_out += 1;
        return;
    };
    match point {
        SweepPoint::Horizontal(_) => {
            acc.itd_vs_azimuth.push((d.azimuth, cues::itd_ms(&brir.left, &brir.right, rate)));
            acc.itd_vs_azimuth.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        SweepPoint::Median(phi, _) => {
            acc.notches.push((phi, ear_notches(&brir.left, room_fft_len(brir.left.len()), rate)));
        }
    }
}

/// The whole [`RoomSweep`] at once (the page spreads it over several ticks instead).
pub fn room_sweep(renderer: &RoomRenderer, set: &HrirSet, setting: RoomSetting) -> RoomSweep {
    let mut acc = RoomSweep { setting, ..RoomSweep::default() };
    let mut scratch = renderer.scratch();
    for p in sweep_points(set) {
        sweep_step(renderer, set, p, &mut scratch, &mut acc);
    }
    acc
}

/// Reads an HRTF file a user gives: SOFA (HDF5 signature; with the `sofa` feature) or the
/// project's `.hrir`.
pub fn parse_hrtf(bytes: &[u8]) -> Result<HrirSet, ExploreError> {
    if bytes.starts_with(b"\x89HDF\r\n\x1a\n") {
        import_sofa(bytes)
    } else {
        crate::hrtf::format::from_bytes(bytes).map_err(ExploreError::NotAnHrtfFile)
    }
}

#[cfg(feature = "sofa")]
fn import_sofa(bytes: &[u8]) -> Result<HrirSet, ExploreError> {
    Ok(crate::hrtf::sofa::import(bytes, &crate::hrtf::ImportConfig::default())?)
}

#[cfg(not(feature = "sofa"))]
fn import_sofa(_: &[u8]) -> Result<HrirSet, ExploreError> {
    Err(ExploreError::Hrtf(HrtfError::Sofa {
        detail: "this build reads no SOFA files (the `sofa` feature is off): give a .hrir file".into(),
    }))
}

/// The median-plane polar angle of a direction, if it is on the median plane (±2°).
pub fn polar_angle(d: Direction) -> Option<f32> {
    if d.azimuth.abs() < 2.0 {
        Some(d.elevation)
    } else if (d.azimuth.abs() - 180.0).abs() < 2.0 {
        Some(180.0 - d.elevation)
    } else {
        None
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// The class sound for the model: a stereo 32-kHz WAV from the measured direction used,
    /// louder in the ear of its side, with reference rows of its class at that direction.
    #[test]
    fn a_localize_render_is_a_labelled_binaural_clip_from_the_direction() {
        let set = parse_hrtf(include_bytes!("../../public/hrtf/mit_kemar.hrir")).unwrap();
        let l = localize_render(&set, 60.0, 0.0, SynthKind::Phone).unwrap();
        let st = crate::dsp::audio::decode(&l.wav, crate::dsp::audio::ChannelPick::Stereo).unwrap();
        assert_eq!(st.sample_rate, crate::SAMPLE_RATE);
        let rms = |x: &[f32]| x.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!(rms(&st.right) > 2.0 * rms(&st.left), "a source at +60° is louder on the right");
        assert!(!l.labels.is_empty() && l.labels.len() <= 50);
        assert!(
            l.labels.iter().all(|r| usize::from(r.class) == SynthKind::Phone.class()
                && (r.azimuth - 60).abs() <= 5
                && r.elevation.abs() <= 5),
            "{:?}",
            l.labels
        );
        assert!(l.name.contains("phone at azimuth"), "{}", l.name);
    }

    fn kemar() -> HrirSet {
        crate::hrtf::format::from_bytes(include_bytes!("../../public/hrtf/mit_kemar.hrir")).unwrap()
    }

    /// The readout's sign convention: a source on the right gives a positive ITD and ILD.
    #[test]
    fn rendered_cues_have_the_right_sign() {
        let set = kemar();
        let right = render(&set, 60.0, 0.0, Source::Noise).unwrap();
        let left = render(&set, -60.0, 0.0, Source::Noise).unwrap();
        let front = render(&set, 0.0, 0.0, Source::Noise).unwrap();
        assert!(right.sound.itd_ms > 0.3 && left.sound.itd_ms < -0.3, "{} {}", right.sound.itd_ms, left.sound.itd_ms);
        assert!(front.sound.itd_ms.abs() < 0.1, "{}", front.sound.itd_ms);
        assert!(right.sound.ild_db > 3.0 && left.sound.ild_db < -3.0, "{} {}", right.sound.ild_db, left.sound.ild_db);
        assert!(
            (right.hrir_itd_ms - right.sound.itd_ms).abs() < 0.15,
            "pair {} vs map {}",
            right.hrir_itd_ms,
            right.sound.itd_ms
        );
        assert!(right.sound.features.frames() >= 50);
    }

    #[test]
    fn sources_are_bounded_and_repeatable() {
        for s in Source::ALL {
            let x = s.samples();
            assert_eq!(x.len(), 32_000);
            assert!(x.iter().all(|v| v.is_finite() && v.abs() <= 0.5 + 1e-6));
            assert_eq!(x, s.samples());
        }
    }

    #[test]
    fn polar_angle_of_the_median_plane() {
        assert_eq!(polar_angle(Direction::new(0.0, 30.0)), Some(30.0));
        assert_eq!(polar_angle(Direction::new(180.0, 30.0)), Some(150.0));
        assert_eq!(polar_angle(Direction::new(90.0, 0.0)), None);
    }

    fn kemar_in_a_room() -> (HrirSet, RoomRenderer) {
        let set = kemar();
        let renderer = room_renderer(&set).unwrap();
        (set, renderer)
    }

    /// A room keeps the side of a source and smears its cues: at ±60° in the default room
    /// (RT60 0.5 s, 2 m) the BRIR pair's ITD keeps the sign of the HRIR pair's, and its ILD
    /// is smaller (the room's reverberation reaches both ears alike); so are the rendered
    /// sound's ITD- and ILD-map medians. The reverberant energy outweighs the direct sound at
    /// 2 m (the room's critical distance is under 1 m).
    #[test]
    fn a_room_keeps_the_side_and_shrinks_the_ild() {
        let (set, renderer) = kemar_in_a_room();
        for az in [60.0f32, -60.0] {
            let a = render(&set, az, 0.0, Source::Noise).unwrap();
            let r =
                render_room(&renderer, &set, Direction::new(az, 0.0), Source::Noise, RoomSetting::default()).unwrap();
            assert_eq!(r.used, a.used, "the direct path goes through the same HRIR pair");
            let side = az.signum();
            let hrir_ild = mean_ild_db(&a.ild_spectrum, FFT, set.sample_rate());
            assert!((hrir_ild - r.hrir_ild_db).abs() < 1e-4);
            eprintln!(
                "{az}°: ITD {} vs {} ms, ILD {} vs {} dB; maps ITD {} vs {}, ILD {} vs {}; DRR {} dB, notches {:?} vs {:?}",
                r.brir_itd_ms, a.hrir_itd_ms, r.brir_ild_db, hrir_ild, r.sound.itd_ms, a.sound.itd_ms, r.sound.ild_db, a.sound.ild_db, r.drr_db,
                r.brir_notches, r.hrir_notches
            );
            assert!(
                a.hrir_itd_ms * side > 0.3 && r.brir_itd_ms * side > 0.1,
                "ITD {} vs {} ms",
                r.brir_itd_ms,
                a.hrir_itd_ms
            );
            assert!(hrir_ild * side > 3.0, "{hrir_ild}");
            assert!(
                r.brir_ild_db * side > 0.0 && r.brir_ild_db.abs() < hrir_ild.abs() - 1.0,
                "ILD {} vs {hrir_ild} dB",
                r.brir_ild_db
            );
            assert!(r.sound.itd_ms * side > 0.0, "map ITD {} vs {}", r.sound.itd_ms, a.sound.itd_ms);
            assert!(r.sound.ild_db.abs() < a.sound.ild_db.abs(), "map ILD {} vs {}", r.sound.ild_db, a.sound.ild_db);
            assert!((-15.0..0.0).contains(&r.drr_db), "DRR {} dB", r.drr_db);
            assert_eq!(r.sound.left.len(), 32_000 + r.brir_len - 1);
            assert!(r.sound.left.iter().chain(&r.sound.right).all(|v| v.is_finite()));
            assert_eq!(r.ild_spectrum.len(), r.fft_len / 2 + 1);
            assert!(r.fft_len >= r.brir_len && r.fft_len.is_power_of_two());
        }
    }

    /// The direct sound in the room is the anechoic one: until the first reflection (the
    /// floor's, 1.6 m longer at 2 m: 4.7 ms) a click is the same in both.
    #[test]
    fn the_direct_sound_in_the_room_is_the_anechoic_one() {
        let (set, renderer) = kemar_in_a_room();
        let a = render(&set, 30.0, 0.0, Source::Clicks).unwrap();
        let r =
            render_room(&renderer, &set, Direction::new(30.0, 0.0), Source::Clicks, RoomSetting::default()).unwrap();
        for (ear, (x, y)) in [(&a.sound.left, &r.sound.left), (&a.sound.right, &r.sound.right)].into_iter().enumerate()
        {
            for i in 0..140 {
                assert!((x[i] - y[i]).abs() < 1e-3, "ear {ear}, sample {i}: {} vs {}", x[i], y[i]);
            }
            assert!(energy(&y[..3200]) > energy(&x[..3200]), "ear {ear}: the room adds energy");
        }
    }

    /// A longer RT60 gives a longer BRIR with more energy in its tail, and a lower
    /// direct-to-reverberant ratio; a nearer source a higher one.
    #[test]
    fn a_longer_rt60_rings_longer_and_louder() {
        let (set, renderer) = kemar_in_a_room();
        let at = |rt60_s: f32, distance_m: f32| {
            render_room(&renderer, &set, Direction::new(60.0, 0.0), Source::Noise, RoomSetting { rt60_s, distance_m })
                .unwrap()
        };
        let (short, long) = (at(0.3, 2.0), at(0.9, 2.0));
        eprintln!(
            "RT60 0.3: {} samples, tail {}, DRR {}; 0.9: {} samples, tail {}, DRR {}",
            short.brir_len, short.tail_energy, short.drr_db, long.brir_len, long.tail_energy, long.drr_db
        );
        // 0.5 s vs 1 s (the renderer's longest BRIR): 60 dB of decay at 0.3 s vs beyond 1 s.
        assert!(long.brir_len as f32 > 1.5 * short.brir_len as f32, "{} vs {}", long.brir_len, short.brir_len);
        assert!(long.tail_energy > 5.0 * short.tail_energy, "{} vs {}", long.tail_energy, short.tail_energy);
        assert!(long.drr_db < short.drr_db - 3.0, "{} vs {} dB", long.drr_db, short.drr_db);
        let near = at(0.5, 0.5);
        assert!(near.drr_db > at(0.5, 2.0).drr_db + 6.0, "a source at 0.5 m: DRR {} dB", near.drr_db);
        // Each BRIR's decay matches its setting (Schroeder T30 of the 1-kHz band).
        for (r, want) in [(&short, 0.3f32), (&long, 0.9)] {
            let brir = room_brir(&renderer, &set, r.setting, r.used, &mut renderer.scratch()).unwrap();
            let band = crate::data::room::band_filter(&brir.left, 3, crate::SAMPLE_RATE as f32);
            let t30 = crate::data::room::schroeder_rt60(&band, crate::SAMPLE_RATE as f32, -5.0, -35.0).unwrap();
            assert!((t30 - want).abs() < 0.15 * want, "RT60 {want} s: T30 {t30} s");
        }
    }

    /// Settings the room cannot take are the renderer's clear errors, never a panic: a source
    /// above the head that would be outside the 3-m-high room, one farther than the wall.
    #[test]
    fn bad_room_settings_are_clear_errors() {
        let (set, renderer) = kemar_in_a_room();
        let e = render_room(&renderer, &set, Direction::new(0.0, 90.0), Source::Noise, RoomSetting::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("source") && e.contains("wall"), "{e}");
        let far = RoomSetting { rt60_s: 0.5, distance_m: 3.0 };
        let e = render_room(&renderer, &set, Direction::new(0.0, 0.0), Source::Noise, far).unwrap_err().to_string();
        assert!(e.contains("source") && e.contains("inside"), "{e}");
        // Sideways there is room for 3 m (the room is 7 m wide).
        render_room(&renderer, &set, Direction::new(90.0, 0.0), Source::Noise, far).unwrap();
        let e = render_room(
            &renderer,
            &set,
            Direction::new(90.0, 0.0),
            Source::Noise,
            RoomSetting { rt60_s: 0.01, distance_m: 1.0 },
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("RT60"), "{e}");
        // The slider's whole range renders at 1 m ahead.
        for rt60_s in [RT60_RANGE_S.0, RT60_RANGE_S.1] {
            for distance_m in [DISTANCE_RANGE_M.0, 1.0] {
                render_room(
                    &renderer,
                    &set,
                    Direction::new(0.0, 0.0),
                    Source::Noise,
                    RoomSetting { rt60_s, distance_m },
                )
                .unwrap();
            }
        }
    }

    /// The room's curves: the same cue functions over the set; the ITD on the horizontal
    /// plane every 15° keeps each side's sign, and its value at 60° is this direction's;
    /// median-plane sources outside the room are left out, and fewer notches stand out in the
    /// room than anechoically.
    #[test]
    fn the_room_sweep_follows_the_single_direction() {
        let (set, renderer) = kemar_in_a_room();
        let setting = RoomSetting::default();
        let sw = room_sweep(&renderer, &set, setting);
        assert_eq!(sw.itd_vs_azimuth.len(), 24, "{:?}", sw.itd_vs_azimuth);
        for (az, itd) in &sw.itd_vs_azimuth {
            if (20.0..=160.0).contains(&az.abs()) {
                assert!(itd * az.signum() > 0.0, "{az}°: {itd} ms");
            }
        }
        let at60 = sw.itd_vs_azimuth.iter().find(|(a, _)| (*a - 60.0).abs() < 0.5).unwrap().1;
        let one = render_room(&renderer, &set, Direction::new(60.0, 0.0), Source::Noise, setting).unwrap();
        assert!((at60 - one.brir_itd_ms).abs() < 1e-5, "{at60} vs {}", one.brir_itd_ms);
        let median = cues::median_plane(&set).len();
        assert_eq!(sw.notches.len() + sw.left_out, median);
        // At 2 m, 1.4 m of headroom: sources above about 44° elevation are outside the room.
        assert!(sw.left_out > 0 && sw.notches.iter().all(|(phi, _)| *phi <= 45.0 || *phi >= 135.0), "{:?}", sw.notches);
        // The room fills the notches in: per direction, the deepest is shallower than anechoically.
        let deepest = |n: &[(f32, Vec<Notch>)], phi: f32| {
            n.iter().filter(|(p, _)| *p == phi).flat_map(|(_, v)| v.iter().map(|n| n.depth_db)).fold(0.0f32, f32::max)
        };
        let anechoic = set_cues(&set).notches;
        let (mut room_db, mut anechoic_db) = (0.0, 0.0);
        for (phi, _) in &sw.notches {
            room_db += deepest(&sw.notches, *phi) / sw.notches.len() as f32;
            anechoic_db += deepest(&anechoic, *phi) / sw.notches.len() as f32;
        }
        assert!(room_db < anechoic_db - 3.0, "mean deepest notch: room {room_db} dB, anechoic {anechoic_db} dB");
    }

    #[test]
    fn a_bad_hrtf_file_is_a_clear_error() {
        let e = parse_hrtf(b"not an hrtf").unwrap_err().to_string();
        assert!(e.contains("SOFA"), "{e}");
        let e = parse_hrtf(b"\x89HDF\r\n\x1a\n garbage").unwrap_err().to_string();
        assert!(!e.is_empty());
    }
}

//! The HRTF cue explorer (for teaching; docs/APP.md): pick a direction and a sound, hear it rendered
//! through the HRTF (Web Audio), and see its BTFF and the HRTF's cues at that direction —
//! ITD vs azimuth (thesis Fig. 4.2), ILD vs frequency (Fig. 4.4) and the spectral notches
//! N1/N2 vs elevation in the median plane (Fig. 4.7). The bundled MIT KEMAR set is the
//! default; users can load their own SOFA file (or a `.hrir` from `biseld hrtf import`).
//! Everything is computed here with the core crate (render, BTFF, `hrtf::cues`).
//!
//! **The room** (off by default): the same direction heard and measured in a shoebox room of
//! the core crate's renderer (`biseld::data::room`; 7 × 5.5 × 3 m, the head at its centre
//! (3.5, 2.75, 1.5) m facing +y, yaw 0), with an RT60 slider (0.2–1 s) and a source
//! distance (0.5–3 m). The sound is the source convolved with the BRIR pair, and the ITD, ILD
//! and notch plots draw the BRIR pair's cues (the same `hrtf::cues` functions) beside the
//! HRIR pair's, so the room's smearing of each cue is visible.

use std::cell::RefCell;
use std::rc::Rc;

use biseld::data::corpus::signal;
use biseld::data::corpus::synth_sounds::SynthKind;
use biseld::data::labels::LabelRow;
use biseld::data::render::Convolver;
use biseld::data::room::{Brir, BrirConfig, Placement, Room, RoomError, RoomRenderer, RoomScratch};
use biseld::features::btff::{self, BtffConfig, Features};
use biseld::geometry::Direction;
use biseld::hrtf::cues::{self, Notch};
use biseld::hrtf::HrirSet;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;
use web_sys::{CanvasRenderingContext2d as Ctx, HtmlCanvasElement, HtmlInputElement};
use yew::prelude::*;

use crate::widgets::{select_value, SubMap};

/// The bundled HRTF set (copied into the site by trunk).
pub const HRTF_URL: &str = "./hrtf/mit_kemar.hrir";
/// FFT length of the cue spectra (HRIRs are shorter; zero-padded).
const FFT: usize = 1024;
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
    const ALL: [Source; 3] = [Source::Noise, Source::Clicks, Source::Harmonic];
    fn key(self) -> &'static str {
        match self {
            Source::Noise => "noise",
            Source::Clicks => "clicks",
            Source::Harmonic => "harmonic",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Source::Noise => "white noise",
            Source::Clicks => "click train (10 per second)",
            Source::Harmonic => "voice-like tone (150 Hz harmonics)",
        }
    }

    /// `SOUND_S` seconds of the source at 32 kHz, peak 0.5, seeded (the same every time).
    pub fn samples(self) -> Vec<f32> {
        let n = (SOUND_S * f64::from(biseld::SAMPLE_RATE)) as usize;
        let fs = biseld::SAMPLE_RATE as f32;
        let mut rng = biseld::rng::SplitMix64(1);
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
pub fn localize_render(set: &HrirSet, az: f32, el: f32, kind: SynthKind) -> Result<Localize, String> {
    let mut x = kind.render(1, 0);
    signal::normalize_level(&mut x);
    let active = signal::activity(&x);
    let (st, used) = biseld::data::render::render_mono(set, Direction::new(az, el), &x).map_err(|e| e.to_string())?;
    let labels = (0..active.len())
        .filter(|&f| active[f])
        .map(|f| LabelRow::new(f as u32, kind.class() as u8, used.azimuth, used.elevation))
        .collect();
    Ok(Localize {
        name: format!(
            "explorer: {} at azimuth {:.0}°, elevation {:.0}°",
            biseld::CLASS_NAMES[kind.class()],
            used.azimuth,
            used.elevation
        ),
        wav: biseld::dsp::audio::encode_wav_f32(&st),
        labels,
    })
}

/// The explorer's one output: a rendered class sound for the page to analyse.
#[derive(Debug, Properties, PartialEq)]
pub struct ExplorerProps {
    #[prop_or_default]
    pub on_localize: Callback<Localize>,
}

/// The cues of a whole set (computed once per set).
#[derive(Debug, PartialEq)]
pub struct SetCues {
    pub itd_vs_azimuth: Vec<(f32, f32)>,
    pub notches: Vec<(f32, Vec<Notch>)>,
}

/// One direction rendered.
#[derive(Debug, PartialEq)]
pub struct Rendered {
    /// The measured direction actually used (the set's nearest).
    pub used: Direction,
    pub left: Vec<f32>,
    pub right: Vec<f32>,
    pub features: Rc<Features>,
    /// Median of the rendered sound's ITD-map (ms, + = right) and ILD-map (dB, + = right).
    pub itd_ms: f32,
    pub ild_db: f32,
    /// The HRIR pair's own ITD and ILD spectrum (1/6-octave smoothed).
    pub hrir_itd_ms: f32,
    pub ild_spectrum: Vec<f32>,
}

fn median(v: Vec<f32>) -> f32 {
    biseld::metrics::median(v.into_iter().map(f64::from)).map_or(0.0, |m| m as f32)
}

/// Renders `source` from the set's direction nearest to (az, el) and computes its BTFF and cues.
pub fn render(set: &HrirSet, az: f32, el: f32, source: Source) -> Result<Rendered, String> {
    let (stereo, used) =
        biseld::data::render::render_mono(set, Direction::new(az, el), &source.samples()).map_err(|e| e.to_string())?;
    let feats = BtffConfig::default().init().compute(&stereo.left, &stereo.right).map_err(|e| e.to_string())?;
    let itd_ms = median(feats.channel(btff::ch::ITD).to_vec());
    let ild_db = median(feats.channel(btff::ch::ILD).to_vec());
    let (l, r) = set.pair(set.nearest(used)).map_err(|e| e.to_string())?;
    Ok(Rendered {
        used,
        hrir_itd_ms: cues::itd_ms(l, r, set.sample_rate()),
        ild_spectrum: cues::ild_db(l, r, FFT, set.sample_rate(), 1.0 / 6.0),
        left: stereo.left,
        right: stereo.right,
        features: Rc::new(feats),
        itd_ms,
        ild_db,
    })
}

pub fn set_cues(set: &HrirSet) -> SetCues {
    SetCues {
        itd_vs_azimuth: cues::itd_vs_azimuth(set, 0.0),
        notches: cues::median_plane_notches(set, FFT, NOTCH_MIN_DB),
    }
}

// ---------------------------------------------------------------- the room

/// The explorer's room, m: a 7 × 5.5 × 3 m shoebox (`biseld::data::room`) …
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
    fn label(&self) -> String {
        format!("room {:.2} s {:.1} m", self.rt60_s, self.distance_m)
    }
}

/// The room's renderer for one HRIR set (its noise bank is built once per set: see
/// [`RoomCache`]).
pub fn room_renderer(set: &HrirSet) -> Result<RoomRenderer, String> {
    RoomRenderer::new(set, BrirConfig::default(), ROOM_BANK_SEED).map_err(|e| e.to_string())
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
#[derive(Debug, PartialEq)]
pub struct RoomRendered {
    pub setting: RoomSetting,
    /// The measured direction used (as the anechoic render's: the direct path goes through
    /// the same HRIR pair).
    pub used: Direction,
    /// The source convolved with the BRIR pair (`Convolver`).
    pub left: Vec<f32>,
    pub right: Vec<f32>,
    pub features: Rc<Features>,
    /// Medians of the room sound's ITD- and ILD-maps (ms, dB; + = right).
    pub itd_ms: f32,
    pub ild_db: f32,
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
/// the BRIR pair's cues. A setting the room cannot take is the `RoomError`'s message.
pub fn render_room(
    renderer: &RoomRenderer,
    set: &HrirSet,
    dir: Direction,
    source: Source,
    setting: RoomSetting,
) -> Result<RoomRendered, String> {
    let index = set.nearest(dir);
    let (hl, hr) = set.pair(index).map_err(|e| e.to_string())?;
    let used = set.directions()[index];
    let brir = room_brir(renderer, set, setting, used, &mut renderer.scratch()).map_err(|e| e.to_string())?;
    let (left, right) = room_sound(&brir, &source.samples());
    let feats = BtffConfig::default().init().compute(&left, &right).map_err(|e| e.to_string())?;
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
        itd_ms: median(feats.channel(btff::ch::ITD).to_vec()),
        ild_db: median(feats.channel(btff::ch::ILD).to_vec()),
        features: Rc::new(feats),
        left,
        right,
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

/// The room renderer of the loaded set, built when the room is first switched on and kept
/// until another set is loaded (its noise bank takes a moment to build).
type RoomCache = Rc<RefCell<Option<(Rc<HrirSet>, Rc<Result<RoomRenderer, String>>)>>>;

fn renderer_for(cache: &RoomCache, set: &Rc<HrirSet>) -> Rc<Result<RoomRenderer, String>> {
    if let Some((s, r)) = cache.borrow().as_ref() {
        if Rc::ptr_eq(s, set) {
            return r.clone();
        }
    }
    let r = Rc::new(room_renderer(set));
    *cache.borrow_mut() = Some((set.clone(), r.clone()));
    r
}

/// Resolves on the browser's next timer tick (the room sweep yields between directions, so
/// the page stays responsive while it runs).
async fn next_tick() {
    let p = js_sys::Promise::new(&mut |resolve, _| {
        let queued = web_sys::window()
            .is_some_and(|w| w.set_timeout_with_callback_and_timeout_and_arguments_0(&resolve, 0).is_ok());
        if !queued {
            let _ = resolve.call0(&wasm_bindgen::JsValue::NULL);
        }
    });
    let _ = JsFuture::from(p).await;
}

/// Reads an HRTF file the user picked: SOFA (HDF5 signature) or the project's `.hrir`.
pub fn parse_hrtf(bytes: &[u8]) -> Result<HrirSet, String> {
    if bytes.starts_with(b"\x89HDF\r\n\x1a\n") {
        biseld::hrtf::sofa::import(bytes, &biseld::hrtf::ImportConfig::default()).map_err(|e| e.to_string())
    } else {
        biseld::hrtf::format::from_bytes(bytes)
            .map_err(|e| format!("{e} — give a SOFA (.sofa) file or a .hrir file from `biseld hrtf import`"))
    }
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

fn play_pair((left, right): (Vec<f32>, Vec<f32>)) -> Result<(), String> {
    play(&left, &right)
}

/// Plays a stereo sound through Web Audio (scaled down only where it would clip: a room adds
/// its reverberation to the direct sound's level).
fn play(left: &[f32], right: &[f32]) -> Result<(), String> {
    let ctx = web_sys::AudioContext::new().map_err(|e| format!("{e:?}"))?;
    let n = left.len().max(right.len()).max(1);
    let peak = left.iter().chain(right).fold(0.0f32, |m, v| m.max(v.abs()));
    let gain = if peak > 0.99 { 0.99 / peak } else { 1.0 };
    let (mut l, mut r) = (vec![0.0f32; n], vec![0.0f32; n]);
    for (o, v) in l.iter_mut().zip(left).chain(r.iter_mut().zip(right)) {
        *o = v * gain;
    }
    let buf = ctx.create_buffer(2, n as u32, biseld::SAMPLE_RATE as f32).map_err(|e| format!("{e:?}"))?;
    buf.copy_to_channel(&l, 0).map_err(|e| format!("{e:?}"))?;
    buf.copy_to_channel(&r, 1).map_err(|e| format!("{e:?}"))?;
    let src = ctx.create_buffer_source().map_err(|e| format!("{e:?}"))?;
    src.set_buffer(Some(&buf));
    src.connect_with_audio_node(&ctx.destination()).map_err(|e| format!("{e:?}"))?;
    src.start().map_err(|e| format!("{e:?}"))?;
    let close = wasm_bindgen::closure::Closure::once_into_js(move || {
        let _ = ctx.close();
    });
    if let Some(w) = web_sys::window() {
        // Closed once the sound (in a room up to 1 s longer than the source) has played.
        let ms = (n as f64 * 1000.0 / f64::from(biseld::SAMPLE_RATE)) as i32 + 500;
        let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(close.unchecked_ref(), ms);
    }
    Ok(())
}

/// A plain x–y plot frame: maps data to pixels inside margins.
struct Plot {
    w: f64,
    h: f64,
    x: (f64, f64),
    y: (f64, f64),
    log_x: bool,
}

impl Plot {
    const M: (f64, f64, f64, f64) = (46.0, 10.0, 12.0, 30.0); // left, right, top, bottom
    fn px(&self, x: f64) -> f64 {
        let t = if self.log_x {
            (x.max(1e-9).ln() - self.x.0.ln()) / (self.x.1.ln() - self.x.0.ln())
        } else {
            (x - self.x.0) / (self.x.1 - self.x.0)
        };
        Self::M.0 + t * (self.w - Self::M.0 - Self::M.1)
    }
    fn py(&self, y: f64) -> f64 {
        let t = (y - self.y.0) / (self.y.1 - self.y.0);
        self.h - Self::M.3 - t * (self.h - Self::M.2 - Self::M.3)
    }
    fn frame(&self, ctx: &Ctx, x_ticks: &[(f64, String)], y_ticks: &[(f64, String)], x_label: &str, y_label: &str) {
        ctx.set_fill_style_str("#fff");
        ctx.fill_rect(0.0, 0.0, self.w, self.h);
        ctx.set_stroke_style_str("#ccc");
        ctx.set_fill_style_str("#222");
        ctx.set_font("11px sans-serif");
        ctx.set_line_width(1.0);
        for (x, label) in x_ticks {
            let p = self.px(*x);
            ctx.begin_path();
            ctx.move_to(p, Self::M.2);
            ctx.line_to(p, self.h - Self::M.3);
            ctx.stroke();
            let _ = ctx.fill_text(label, p - 10.0, self.h - Self::M.3 + 13.0);
        }
        for (y, label) in y_ticks {
            let p = self.py(*y);
            ctx.begin_path();
            ctx.move_to(Self::M.0, p);
            ctx.line_to(self.w - Self::M.1, p);
            ctx.stroke();
            let _ = ctx.fill_text(label, 4.0, p + 4.0);
        }
        let _ = ctx.fill_text(x_label, self.w / 2.0 - 30.0, self.h - 3.0);
        let _ = ctx.fill_text(y_label, Self::M.0 + 4.0, Self::M.2 + 10.0);
    }
    fn line(&self, ctx: &Ctx, pts: &[(f64, f64)], color: &str) {
        ctx.set_stroke_style_str(color);
        ctx.set_line_width(2.0);
        ctx.begin_path();
        for (i, (x, y)) in pts.iter().enumerate() {
            if i == 0 {
                ctx.move_to(self.px(*x), self.py(*y));
            } else {
                ctx.line_to(self.px(*x), self.py(*y));
            }
        }
        ctx.stroke();
    }
    fn dot(&self, ctx: &Ctx, x: f64, y: f64, r: f64, color: &str) {
        ctx.set_fill_style_str(color);
        ctx.begin_path();
        let _ = ctx.arc(self.px(x), self.py(y), r, 0.0, std::f64::consts::TAU);
        ctx.fill();
    }
    /// An open circle (the room's marks; the anechoic ones are filled).
    fn ring(&self, ctx: &Ctx, x: f64, y: f64, r: f64, color: &str) {
        ctx.set_stroke_style_str(color);
        ctx.set_line_width(1.5);
        ctx.begin_path();
        let _ = ctx.arc(self.px(x), self.py(y), r, 0.0, std::f64::consts::TAU);
        ctx.stroke();
    }
    /// A dashed line (the room's curves; the anechoic ones are solid).
    fn dashed(&self, ctx: &Ctx, pts: &[(f64, f64)], color: &str) {
        set_dash(ctx, &[6.0, 4.0]);
        self.line(ctx, pts, color);
        set_dash(ctx, &[]);
    }
}

fn set_dash(ctx: &Ctx, segments: &[f64]) {
    let a = js_sys::Array::new();
    for v in segments {
        a.push(&wasm_bindgen::JsValue::from_f64(*v));
    }
    let _ = ctx.set_line_dash(&a);
}

/// Colours of the room's marks and of the anechoic ILD (Okabe–Ito; the room's are also
/// dashed or open, so colour is never the only cue).
const ROOM_COLOR: &str = "#E69F00";
const ILD_COLOR: &str = "#009E73";

/// A legend whose first line's top left is at (x, y) px: per entry a short solid or dashed
/// line and its text.
fn legend(ctx: &Ctx, x: f64, y: f64, entries: &[(&str, &str, bool)]) {
    ctx.set_font("11px sans-serif");
    for (k, (text, color, dashed)) in entries.iter().enumerate() {
        let y = y + 10.0 + 14.0 * k as f64;
        ctx.set_fill_style_str("rgba(255,255,255,0.85)");
        ctx.fill_rect(x - 4.0, y - 10.0, 152.0, 14.0);
        set_dash(ctx, if *dashed { &[6.0, 4.0] } else { &[] });
        ctx.set_stroke_style_str(color);
        ctx.set_line_width(2.0);
        ctx.begin_path();
        ctx.move_to(x, y - 3.0);
        ctx.line_to(x + 20.0, y - 3.0);
        ctx.stroke();
        set_dash(ctx, &[]);
        ctx.set_fill_style_str("#222");
        let _ = ctx.fill_text(text, x + 26.0, y + 1.0);
    }
}

fn ctx_of(r: &NodeRef) -> Option<(f64, f64, Ctx)> {
    let c = r.cast::<HtmlCanvasElement>()?;
    let ctx = c.get_context("2d").ok()??.dyn_into::<Ctx>().ok()?;
    Some((f64::from(c.width()), f64::from(c.height()), ctx))
}

/// Marks a canvas with what it was last drawn for (`data-drawn`: "anechoic", or "room RT60 s
/// distance m" and ", curves" once the room's sweep is drawn too): the browser tests wait on it.
fn stamp(r: &NodeRef, what: &str) {
    if let Some(c) = r.cast::<HtmlCanvasElement>() {
        let _ = c.set_attribute("data-drawn", what);
    }
}

fn ticks(v: &[f64], fmt: impl Fn(f64) -> String) -> Vec<(f64, String)> {
    v.iter().map(|x| (*x, fmt(*x))).collect()
}

/// What the plots draw of the room: this direction's render and, once computed, the sweep of
/// the same setting.
#[derive(Clone, Copy)]
struct RoomPlot<'a> {
    now: &'a RoomRendered,
    sweep: Option<&'a RoomSweep>,
}

fn draw_itd(r: &NodeRef, cues: &SetCues, now: &Rendered, room: Option<RoomPlot>) {
    let Some((w, h, ctx)) = ctx_of(r) else { return };
    let p = Plot { w, h, x: (-180.0, 180.0), y: (-1.0, 1.0), log_x: false };
    p.frame(
        &ctx,
        &ticks(&[-180.0, -90.0, 0.0, 90.0, 180.0], |x| format!("{x:.0}°")),
        &ticks(&[-1.0, -0.5, 0.0, 0.5, 1.0], |y| format!("{y:.1}")),
        "azimuth (elevation 0°)",
        "ITD (ms)",
    );
    let pts: Vec<(f64, f64)> = cues.itd_vs_azimuth.iter().map(|(a, t)| (f64::from(*a), f64::from(*t))).collect();
    p.line(&ctx, &pts, "#0072B2");
    if let Some(sw) = room.and_then(|r| r.sweep) {
        let pts: Vec<(f64, f64)> = sw.itd_vs_azimuth.iter().map(|(a, t)| (f64::from(*a), f64::from(*t))).collect();
        p.dashed(&ctx, &pts, ROOM_COLOR);
    }
    p.dot(&ctx, f64::from(now.used.azimuth), f64::from(now.hrir_itd_ms), 6.0, "#D55E00");
    if let Some(room) = room {
        p.ring(&ctx, f64::from(room.now.used.azimuth), f64::from(room.now.brir_itd_ms), 7.0, "#D55E00");
        // Top left: ITDs there would be positive on the left, which no head gives.
        legend(
            &ctx,
            Plot::M.0 + 8.0,
            Plot::M.2 + 2.0,
            &[("anechoic (HRIR pairs)", "#0072B2", false), ("room (BRIR pairs)", ROOM_COLOR, true)],
        );
    }
}

fn draw_ild(r: &NodeRef, now: &Rendered, rate: u32, room: Option<RoomPlot>) {
    let Some((w, h, ctx)) = ctx_of(r) else { return };
    let p = Plot { w, h, x: (100.0, 16000.0), y: (-30.0, 30.0), log_x: true };
    p.frame(
        &ctx,
        &ticks(&[100.0, 300.0, 1000.0, 3000.0, 10000.0], |x| {
            if x >= 1000.0 {
                format!("{}k", x / 1000.0)
            } else {
                format!("{x:.0}")
            }
        }),
        &ticks(&[-30.0, -15.0, 0.0, 15.0, 30.0], |y| format!("{y:.0}")),
        "frequency (Hz)",
        "ILD (dB, + = right louder)",
    );
    let curve = |spectrum: &[f32], fft: usize| -> Vec<(f64, f64)> {
        cues::bin_hz(fft, rate)
            .iter()
            .zip(spectrum)
            .filter(|(f, _)| (100.0..=16000.0).contains(*f))
            .map(|(f, d)| (f64::from(*f), f64::from(d.clamp(-30.0, 30.0))))
            .collect()
    };
    p.line(&ctx, &curve(&now.ild_spectrum, FFT), ILD_COLOR);
    if let Some(room) = room {
        p.dashed(&ctx, &curve(&room.now.ild_spectrum, room.now.fft_len), ROOM_COLOR);
        // On the side the curves leave free: below them for a source on the right.
        let y = if room.now.hrir_ild_db >= 0.0 { h - Plot::M.3 - 34.0 } else { Plot::M.2 + 2.0 };
        legend(
            &ctx,
            Plot::M.0 + 8.0,
            y,
            &[("anechoic (HRIR pair)", ILD_COLOR, false), ("room (BRIR pair)", ROOM_COLOR, true)],
        );
    }
}

fn draw_notches(r: &NodeRef, cues: &SetCues, now: &Rendered, room: Option<RoomPlot>) {
    let Some((w, h, ctx)) = ctx_of(r) else { return };
    let p = Plot { w, h, x: (-50.0, 230.0), y: (4000.0, 16000.0), log_x: false };
    p.frame(
        &ctx,
        &ticks(&[-45.0, 0.0, 45.0, 90.0, 135.0, 180.0, 225.0], |x| format!("{x:.0}°")),
        &ticks(&[4000.0, 8000.0, 12000.0, 16000.0], |y| format!("{}k", y / 1000.0)),
        "median-plane angle (0° front, 90° top, 180° back)",
        "notch frequency (Hz)",
    );
    let color = |k: usize| if k == 0 { "#0072B2" } else { "#CC79A7" };
    for (phi, ns) in &cues.notches {
        for (k, n) in ns.iter().take(2).enumerate() {
            p.dot(&ctx, f64::from(*phi), f64::from(n.hz), 3.0, color(k));
        }
    }
    if let Some(sw) = room.and_then(|r| r.sweep) {
        for (phi, ns) in &sw.notches {
            for (k, n) in ns.iter().take(2).enumerate() {
                p.ring(&ctx, f64::from(*phi), f64::from(n.hz), 5.0, color(k));
            }
        }
    }
    ctx.set_fill_style_str("#0072B2");
    let _ = ctx.fill_text("● N1", w - 100.0, 24.0);
    ctx.set_fill_style_str("#CC79A7");
    let _ = ctx.fill_text("● N2", w - 55.0, 24.0);
    if room.is_some() {
        ctx.set_fill_style_str("#222");
        let _ = ctx.fill_text("● anechoic  ○ room", w - 120.0, 38.0);
    }
    if let Some(phi) = polar_angle(now.used) {
        ctx.set_stroke_style_str("#D55E00");
        ctx.set_line_width(2.0);
        ctx.begin_path();
        ctx.move_to(p.px(f64::from(phi)), Plot::M.2);
        ctx.line_to(p.px(f64::from(phi)), h - Plot::M.3);
        ctx.stroke();
    }
}

fn input_value(e: &InputEvent) -> Option<f32> {
    e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()).and_then(|i| i.value().parse().ok())
}

/// A slider's callback: sets `state` to its value, clamped to `lo ..= hi` (non-numbers ignored).
fn slider_setter(state: &UseStateHandle<f32>, lo: f32, hi: f32) -> Callback<InputEvent> {
    let state = state.clone();
    Callback::from(move |e: InputEvent| {
        if let Some(v) = input_value(&e).filter(|v| v.is_finite()) {
            state.set(v.clamp(lo, hi));
        }
    })
}

/// A `<select>`'s callback: sets `state` to the option `find` names (unknown values ignored).
fn select_setter<T: 'static>(state: &UseStateHandle<T>, find: fn(&str) -> Option<T>) -> Callback<Event> {
    let state = state.clone();
    Callback::from(move |e: Event| {
        if let Some(v) = select_value(&e).and_then(|v| find(&v)) {
            state.set(v);
        }
    })
}

/// The "own HRTF" file input: a SOFA file or a `.hrir` replaces the set; a file that is
/// neither is an error and the loaded set stays.
fn sofa_loader(
    set: &UseStateHandle<Option<Rc<HrirSet>>>,
    set_name: &UseStateHandle<String>,
    error: &UseStateHandle<String>,
) -> Callback<Event> {
    let (set, set_name, error) = (set.clone(), set_name.clone(), error.clone());
    Callback::from(move |e: Event| {
        let Some(file) = e
            .target()
            .and_then(|t| t.dyn_into::<HtmlInputElement>().ok())
            .and_then(|i| i.files())
            .and_then(|f| f.get(0))
        else {
            return;
        };
        let (set, set_name, error) = (set.clone(), set_name.clone(), error.clone());
        wasm_bindgen_futures::spawn_local(async move {
            let name = file.name();
            let bytes = match JsFuture::from(file.array_buffer()).await {
                Ok(b) => js_sys::Uint8Array::new(&b).to_vec(),
                Err(e) => return error.set(format!("{name} could not be read: {e:?}")),
            };
            match parse_hrtf(&bytes) {
                Ok(s) => {
                    error.set(String::new());
                    set_name.set(format!("{name} ({} directions)", s.len()));
                    set.set(Some(Rc::new(s)));
                }
                Err(e) => error.set(format!("{name} is not a usable HRTF set: {e}. The previous set stays loaded.")),
            }
        });
    })
}

/// The front/back twin's line, with its "hear the twin" button.
fn twin_line(twin: Option<&cues::FrontBackTwin>, on_play_twin: Callback<MouseEvent>) -> Html {
    match twin {
        Some(t) => html! {
            <p class="readout" data-testid="explorer-twin" data-azimuth={format!("{:.0}", t.twin.azimuth)}
                data-elevation={format!("{:.0}", t.twin.elevation)} data-itd-gap-ms={format!("{:.4}", (t.itd_ms[0] - t.itd_ms[1]).abs())}
                data-spectral-db={format!("{:.2}", t.spectral_db)}>
                {format!(
                    "Its front/back twin on the same cone of confusion, azimuth {:.0}°, elevation {:.0}°: ITD {:+.3} vs {:+.3} ms, \
                     ILD {:+.1} vs {:+.1} dB (HRIR pairs; the pinna shades the rear), and the ear spectra differ by {:.1} dB RMS \
                     at 4–16 kHz — the cue that tells front from back. ",
                    t.twin.azimuth, t.twin.elevation, t.itd_ms[0], t.itd_ms[1], t.ild_db[0], t.ild_db[1], t.spectral_db
                )}
                <button data-testid="explorer-play-twin" onclick={on_play_twin}>{"▶ hear the twin"}</button>
            </p>
        },
        None => html! {},
    }
}

/// The rendered sound's direction, ITD and ILD (or why there is none).
fn readout(rendered: Option<&Result<Rendered, String>>) -> Html {
    match rendered {
        Some(Ok(r)) => html! {
            <p class="readout">
                {format!("measured direction used: azimuth {:.0}°, elevation {:.0}° — ", r.used.azimuth, r.used.elevation)}
                <b data-testid="explorer-itd" data-ms={format!("{:.4}", r.itd_ms)}>{format!("ITD {:+.3} ms", r.itd_ms)}</b>
                {format!(" ({})", if r.itd_ms > 0.01 { "right ear first" } else if r.itd_ms < -0.01 { "left ear first" } else { "both ears together" })}
                {", "}
                <b data-testid="explorer-ild" data-db={format!("{:.2}", r.ild_db)}>{format!("ILD {:+.1} dB", r.ild_db)}</b>
                {" (medians of the rendered sound's ITD- and ILD-maps)"}
            </p>
        },
        Some(Err(e)) => html! { <p class="error" role="alert">{format!("Rendering failed: {e}")}</p> },
        None => html! { <p class="muted">{"Loading the HRTF set …"}</p> },
    }
}

fn notch_list(ns: &[Notch]) -> String {
    if ns.is_empty() {
        "none".into()
    } else {
        let khz: Vec<String> = ns.iter().map(|n| format!("{:.1}", n.hz / 1000.0)).collect();
        format!("{} kHz", khz.join(", "))
    }
}

/// The room's line: its ITD and ILD against the anechoic ones, or why it cannot be rendered.
fn room_readout(room: Option<&Result<RoomRendered, String>>, anechoic: Option<&Rendered>, sweeping: bool) -> Html {
    match (room, anechoic) {
        (Some(Ok(r)), Some(a)) => html! {
            <p class="readout" data-testid="explorer-room-readout" data-rt60={format!("{:.2}", r.setting.rt60_s)}
                data-distance={format!("{:.1}", r.setting.distance_m)} data-drr-db={format!("{:.2}", r.drr_db)}
                data-brir-ms={format!("{:.0}", r.brir_len as f32 * 1000.0 / biseld::SAMPLE_RATE as f32)}
                data-sweep={if sweeping { "running" } else { "done" }}>
                {format!("In the room (RT60 {:.2} s, source {:.1} m away): ", r.setting.rt60_s, r.setting.distance_m)}
                <b data-testid="explorer-room-itd" data-ms={format!("{:.4}", r.brir_itd_ms)} data-anechoic-ms={format!("{:.4}", a.hrir_itd_ms)}>
                    {format!("ITD {:+.3} ms", r.brir_itd_ms)}</b>
                {format!(" vs {:+.3} ms anechoic, ", a.hrir_itd_ms)}
                <b data-testid="explorer-room-ild" data-db={format!("{:.2}", r.brir_ild_db)} data-anechoic-db={format!("{:.2}", r.hrir_ild_db)}>
                    {format!("ILD {:+.1} dB", r.brir_ild_db)}</b>
                {format!(
                    " vs {:+.1} dB anechoic (the BRIR pair against the HRIR pair: cross-correlation ITD, mean ILD over 0.3–16 kHz); \
                     left-ear notches {} vs {} anechoic. The rendered sound's ITD- and ILD-map medians: {:+.3} vs {:+.3} ms, \
                     {:+.1} vs {:+.1} dB. Direct-to-reverberant ratio {:+.1} dB; the BRIR is {:.0} ms long.",
                    r.hrir_ild_db,
                    notch_list(&r.brir_notches),
                    notch_list(&r.hrir_notches),
                    r.itd_ms,
                    a.itd_ms,
                    r.ild_db,
                    a.ild_db,
                    r.drr_db,
                    r.brir_len as f32 * 1000.0 / biseld::SAMPLE_RATE as f32
                )}
                if sweeping { <span class="muted">{" Drawing the room's curves …"}</span> }
            </p>
        },
        (Some(Err(e)), _) => html! {
            <p class="error" role="alert" data-testid="explorer-room-error">
                {format!("The room cannot be rendered for this setting: {e}. The sound and the plots stay anechoic until it can \
                          (a nearer source, or another direction).")}
            </p>
        },
        _ => html! {},
    }
}

/// The room's controls: on/off, RT60 and source distance, with the room written out.
fn room_controls(
    on: bool,
    setting: RoomSetting,
    on_toggle: Callback<Event>,
    on_rt60: Callback<InputEvent>,
    on_distance: Callback<InputEvent>,
) -> Html {
    let [x, y, z] = ROOM_SIZE_M;
    let [hx, hy, hz] = ROOM_HEAD_M;
    html! {
        <div class="controls" data-testid="explorer-room-controls">
            <label><input type="checkbox" data-testid="explorer-room" checked={on} onchange={on_toggle} />{" in a room"}</label>
            <label>{"RT60 "}<input type="range" min={RT60_RANGE_S.0.to_string()} max={RT60_RANGE_S.1.to_string()} step={RT60_STEP_S.to_string()}
                value={setting.rt60_s.to_string()} oninput={on_rt60} data-testid="explorer-rt60" aria-label="reverberation time RT60 in seconds" /></label>
            <span data-testid="explorer-rt60-value">{format!("{:.2} s", setting.rt60_s)}</span>
            <label>{"distance "}<input type="range" min={DISTANCE_RANGE_M.0.to_string()} max={DISTANCE_RANGE_M.1.to_string()}
                step={DISTANCE_STEP_M.to_string()} value={setting.distance_m.to_string()} oninput={on_distance}
                data-testid="explorer-distance" aria-label="source distance in metres" /></label>
            <span data-testid="explorer-distance-value">{format!("{:.1} m", setting.distance_m)}</span>
            <span class="muted">{format!(
                "A shoebox room {x} × {y} × {z} m, the head at its centre ({hx}, {hy}, {hz}) m facing +y (yaw {ROOM_YAW_DEG}°), the \
                 source at this distance in the chosen direction; walls absorbing for the RT60 (Eyring). Image sources for the \
                 first 60 ms, then a diffuse tail (biseld::data::room). Off: anechoic, the HRIR pair alone."
            )}</span>
        </div>
    }
}

/// The three cue plots (ITD vs azimuth, ILD vs frequency, N1/N2 vs the median-plane angle).
fn cue_plots(itd_ref: NodeRef, ild_ref: NodeRef, notch_ref: NodeRef) -> Html {
    html! {
        <div class="cue-plots">
            <figure><canvas ref={itd_ref} data-testid="explorer-itd-plot" width="380" height="220" role="img"
                aria-label="ITD versus azimuth on the horizontal plane, current direction marked"></canvas>
                <figcaption>{"ITD vs azimuth on the horizontal plane (Fig. 4.2); the dot is this direction's HRIR pair, \
                    the ring and the dashed curve (every 15°) the room's BRIR pairs when the room is on"}</figcaption></figure>
            <figure><canvas ref={ild_ref} data-testid="explorer-ild-plot" width="380" height="220" role="img"
                aria-label="ILD versus frequency at the current direction"></canvas>
                <figcaption>{"ILD vs frequency here (Fig. 4.4; 1/6 octave); dashed: the room's BRIR pair (FFT over the whole BRIR)"}</figcaption></figure>
            <figure><canvas ref={notch_ref} data-testid="explorer-notch-plot" width="380" height="220" role="img"
                aria-label="spectral notches N1 and N2 versus the median-plane angle"></canvas>
                <figcaption>{"N1 (blue) / N2 (pink) vs median-plane angle (Fig. 4.7); the line marks this direction when it is on the median plane; \
                    rings: the room's (left-ear BRIRs; directions whose source lies outside the room are left out)"}</figcaption></figure>
        </div>
    }
}

#[component]
pub fn Explorer(props: &ExplorerProps) -> Html {
    let set = use_state(|| None::<Rc<HrirSet>>);
    let set_name = use_state(|| "MIT KEMAR (bundled)".to_string());
    let error = use_state(String::new);
    let az = use_state(|| 60.0f32);
    let el = use_state(|| 0.0f32);
    let source = use_state(|| Source::Noise);
    let class = use_state(|| SynthKind::Alarm);
    let room_on = use_state(|| false);
    let rt60 = use_state(|| RoomSetting::default().rt60_s);
    let distance = use_state(|| RoomSetting::default().distance_m);
    let renderers: RoomCache = use_mut_ref(|| None);
    let sweep = use_state(|| None::<Rc<RoomSweep>>);
    let sweep_generation = use_mut_ref(|| 0u64);
    let (itd_ref, ild_ref, notch_ref) = (use_node_ref(), use_node_ref(), use_node_ref());
    // Load the bundled set once.
    {
        let (set, error) = (set.clone(), error.clone());
        use_effect_with((), move |_| {
            wasm_bindgen_futures::spawn_local(async move {
                match crate::fetch_bytes(HRTF_URL).await.and_then(|b| parse_hrtf(&b)) {
                    Ok(s) => set.set(Some(Rc::new(s))),
                    Err(e) => error.set(format!("The HRTF set could not be loaded: {e}")),
                }
            });
            || ()
        });
    }
    let set_cues = use_memo((*set).clone(), |s| s.as_ref().map(|s| set_cues(s)));
    let rendered = use_memo(((*set).clone(), az.to_bits(), el.to_bits(), *source), |(s, a, e, src)| {
        s.as_ref().map(|s| render(s, f32::from_bits(*a), f32::from_bits(*e), *src))
    });
    let setting = RoomSetting { rt60_s: *rt60, distance_m: *distance };
    // The room: this direction's BRIR pair, sound and cues (None while the room is off).
    let room = {
        let renderers = renderers.clone();
        let deps = (
            (*set).clone(),
            *room_on,
            setting.rt60_s.to_bits(),
            setting.distance_m.to_bits(),
            az.to_bits(),
            el.to_bits(),
            *source,
        );
        use_memo(deps, move |(s, on, _, _, a, e, src)| {
            let s = s.as_ref().filter(|_| *on)?;
            Some(match renderer_for(&renderers, s).as_ref() {
                Ok(r) => render_room(r, s, Direction::new(f32::from_bits(*a), f32::from_bits(*e)), *src, setting),
                Err(e) => Err(e.clone()),
            })
        })
    };
    // The room's curves over the set (≈ 50 BRIRs): one direction per browser tick, so the page
    // stays responsive; a newer setting abandons the sweep under way.
    {
        let (renderers, sweep, generation) = (renderers.clone(), sweep.clone(), sweep_generation.clone());
        let deps = ((*set).clone(), *room_on, setting.rt60_s.to_bits(), setting.distance_m.to_bits());
        use_effect_with(deps, move |(s, on, _, _)| {
            *generation.borrow_mut() += 1;
            let me = *generation.borrow();
            sweep.set(None);
            if let (true, Some(s)) = (*on, s.clone()) {
                let generation = generation.clone();
                wasm_bindgen_futures::spawn_local(async move {
                    next_tick().await;
                    let renderer = renderer_for(&renderers, &s);
                    let Ok(renderer) = renderer.as_ref() else { return };
                    let mut acc = RoomSweep { setting, ..RoomSweep::default() };
                    let mut scratch = renderer.scratch();
                    for p in sweep_points(&s) {
                        if *generation.borrow() != me {
                            return;
                        }
                        sweep_step(renderer, &s, p, &mut scratch, &mut acc);
                        next_tick().await;
                    }
                    if *generation.borrow() == me {
                        sweep.set(Some(Rc::new(acc)));
                    }
                });
            }
            move || *generation.borrow_mut() += 1
        });
    }
    {
        let (itd_ref, ild_ref, notch_ref) = (itd_ref.clone(), ild_ref.clone(), notch_ref.clone());
        let rate = (*set).as_ref().map_or(biseld::SAMPLE_RATE, |s| s.sample_rate());
        use_effect_with(
            (set_cues.clone(), rendered.clone(), room.clone(), (*sweep).clone()),
            move |(c, r, room, sw)| {
                if let (Some(c), Some(Ok(r))) = (c.as_ref(), r.as_ref()) {
                    let room = match room.as_ref() {
                        Some(Ok(now)) => {
                            Some(RoomPlot { now, sweep: sw.as_deref().filter(|sw| sw.setting == now.setting) })
                        }
                        _ => None,
                    };
                    draw_itd(&itd_ref, c, r, room);
                    draw_ild(&ild_ref, r, rate, room);
                    draw_notches(&notch_ref, c, r, room);
                    let what = match room {
                        Some(RoomPlot { now, sweep }) => {
                            format!("{}{}", now.setting.label(), if sweep.is_some() { ", curves" } else { "" })
                        }
                        None => "anechoic".into(),
                    };
                    for n in [&itd_ref, &ild_ref, &notch_ref] {
                        stamp(n, &what);
                    }
                }
            },
        );
    }
    let on_room = {
        let room_on = room_on.clone();
        Callback::from(move |e: Event| {
            if let Some(i) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) {
                room_on.set(i.checked());
            }
        })
    };
    let on_rt60 = slider_setter(&rt60, RT60_RANGE_S.0, RT60_RANGE_S.1);
    let on_distance = slider_setter(&distance, DISTANCE_RANGE_M.0, DISTANCE_RANGE_M.1);
    let on_az = slider_setter(&az, -180.0, 180.0);
    let on_el = slider_setter(&el, -90.0, 90.0);
    let on_source = select_setter(&source, |v| Source::ALL.into_iter().find(|s| s.key() == v));
    let on_sofa = sofa_loader(&set, &set_name, &error);
    let on_play = {
        let (rendered, room, error) = (rendered.clone(), room.clone(), error.clone());
        Callback::from(move |_: MouseEvent| {
            // In the room, the room's sound; a room that cannot be rendered says so above
            // and plays nothing.
            let sound = match (room.as_ref(), rendered.as_ref()) {
                (Some(Ok(r)), _) => Some((&r.left, &r.right)),
                (None, Some(Ok(r))) => Some((&r.left, &r.right)),
                _ => None,
            };
            if let Some((l, r)) = sound {
                if let Err(e) = play(l, r) {
                    error.set(format!("The sound could not be played: {e}"));
                }
            }
        })
    };
    let twin = use_memo(((*set).clone(), az.to_bits(), el.to_bits()), |(s, a, e)| {
        s.as_ref().and_then(|s| cues::front_back_twin(s, Direction::new(f32::from_bits(*a), f32::from_bits(*e)), FFT))
    });
    let on_play_twin = {
        let (set, twin, source, error) = (set.clone(), twin.clone(), *source, error.clone());
        let (room_on, renderers) = (*room_on, renderers.clone());
        Callback::from(move |_: MouseEvent| {
            let (Some(s), Some(t)) = ((*set).as_ref(), twin.as_ref()) else { return };
            // Only the sound is needed here, not the BTFF and cues that `render` computes; in
            // the room, the twin is in the same room (the head stands at its centre, so a
            // direction's twin fits in it whenever the direction does).
            let played = if room_on {
                match renderer_for(&renderers, s).as_ref() {
                    Ok(r) => room_brir(r, s, setting, t.twin, &mut r.scratch())
                        .map_err(|e| e.to_string())
                        .and_then(|b| play_pair(room_sound(&b, &source.samples()))),
                    Err(e) => Err(e.clone()),
                }
            } else {
                biseld::data::render::render_mono(s, t.twin, &source.samples())
                    .map_err(|e| e.to_string())
                    .and_then(|(st, _)| play(&st.left, &st.right))
            };
            if let Err(e) = played {
                error.set(format!("The twin could not be played: {e}"));
            }
        })
    };
    let twin_line = twin_line(twin.as_ref().as_ref(), on_play_twin);
    let on_class = select_setter(&class, |v| SynthKind::ALL.into_iter().find(|k| k.name() == v));
    let on_localize = {
        let (set, class, error, emit) = (set.clone(), class.clone(), error.clone(), props.on_localize.clone());
        let (az, el) = (*az, *el);
        Callback::from(move |_: MouseEvent| {
            if let Some(s) = (*set).as_ref() {
                match localize_render(s, az, el, *class) {
                    Ok(l) => emit.emit(l),
                    Err(e) => error.set(format!("The class sound could not be rendered: {e}")),
                }
            }
        })
    };
    let readout = readout(rendered.as_ref().as_ref());
    let anechoic = match rendered.as_ref() {
        Some(Ok(r)) => Some(r),
        _ => None,
    };
    let sweeping = (*sweep).as_ref().is_none_or(|sw| sw.setting != setting);
    let room_readout = room_readout(room.as_ref().as_ref(), anechoic, sweeping);
    let room_controls = room_controls(*room_on, setting, on_room, on_rt60, on_distance);
    let in_room = matches!(room.as_ref(), Some(Ok(_)));
    let feats = match (room.as_ref(), anechoic) {
        (Some(Ok(r)), _) => Some(r.features.clone()),
        (_, Some(r)) => Some(r.features.clone()),
        _ => None,
    };
    html! {
        <section class="explorer" data-testid="explorer">
            <h2>{"HRTF cue explorer"}</h2>
            <p class="muted">{format!("How a direction becomes ITD, ILD and spectral notches. HRTF set: {}.", *set_name)}</p>
            <div class="controls">
                <label>{"azimuth "}<input type="range" min="-180" max="180" step="5" value={az.to_string()} oninput={on_az.clone()}
                    data-testid="explorer-azimuth" aria-label="azimuth in degrees" /></label>
                <input type="number" min="-180" max="180" step="1" value={az.to_string()} oninput={on_az} aria-label="azimuth (type)" />
                <label>{"elevation "}<input type="range" min="-40" max="90" step="5" value={el.to_string()} oninput={on_el.clone()}
                    data-testid="explorer-elevation" aria-label="elevation in degrees" /></label>
                <input type="number" min="-90" max="90" step="1" value={el.to_string()} oninput={on_el} aria-label="elevation (type)" />
                <label>{"sound "}<select data-testid="explorer-source" onchange={on_source}>
                    { for Source::ALL.iter().map(|s| html! { <option value={s.key()} selected={*s == *source}>{s.label()}</option> }) }
                </select></label>
                <button data-testid="explorer-play" onclick={on_play}>{"▶ hear it (headphones)"}</button>
                <label>{"own HRTF (SOFA): "}<input type="file" accept=".sofa,.hrir" data-testid="explorer-sofa" onchange={on_sofa} /></label>
            </div>
            <div class="controls">
                <label>{"class sound "}<select data-testid="explorer-class" onchange={on_class}>
                    { for SynthKind::ALL.iter().map(|k| html! {
                        <option value={k.name()} selected={*k == *class}>{biseld::CLASS_NAMES[k.class()].replace('_', " ")}</option>
                    }) }
                </select></label>
                <button data-testid="explorer-localize" onclick={on_localize}>{"let the model localize it"}</button>
                <span class="muted">{"5 s of the class's procedural sound from this direction, analysed as a file: \
                    the model's events appear below (list, sphere, tracks), the truth in grey beside them."}</span>
            </div>
            {room_controls}
            if !error.is_empty() { <p class="error" role="alert" data-testid="explorer-error">{(*error).clone()}</p> }
            {readout}
            {room_readout}
            {twin_line}
            { cue_plots(itd_ref, ild_ref, notch_ref) }
            <h3>{if in_room { "BTFF of the rendered sound (in the room)" } else { "BTFF of the rendered sound" }}</h3>
            <section class="maps">
                { for (0..btff::N_CHANNELS).map(|c| html! { <SubMap channel={c} feats={feats.clone()} /> }) }
            </section>
        </section>
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The class sound for the model: a stereo 32-kHz WAV from the measured direction used,
    /// louder in the ear of its side, with reference rows of its class at that direction.
    #[test]
    fn a_localize_render_is_a_labelled_binaural_clip_from_the_direction() {
        let set = parse_hrtf(include_bytes!("../../public/hrtf/mit_kemar.hrir")).unwrap();
        let l = localize_render(&set, 60.0, 0.0, SynthKind::Phone).unwrap();
        let st = biseld::dsp::audio::decode(&l.wav, biseld::dsp::audio::ChannelPick::Stereo).unwrap();
        assert_eq!(st.sample_rate, biseld::SAMPLE_RATE);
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
        biseld::hrtf::format::from_bytes(include_bytes!("../../public/hrtf/mit_kemar.hrir")).unwrap()
    }

    /// The readout's sign convention: a source on the right gives a positive ITD and ILD.
    #[test]
    fn rendered_cues_have_the_right_sign() {
        let set = kemar();
        let right = render(&set, 60.0, 0.0, Source::Noise).unwrap();
        let left = render(&set, -60.0, 0.0, Source::Noise).unwrap();
        let front = render(&set, 0.0, 0.0, Source::Noise).unwrap();
        assert!(right.itd_ms > 0.3 && left.itd_ms < -0.3, "{} {}", right.itd_ms, left.itd_ms);
        assert!(front.itd_ms.abs() < 0.1, "{}", front.itd_ms);
        assert!(right.ild_db > 3.0 && left.ild_db < -3.0, "{} {}", right.ild_db, left.ild_db);
        assert!((right.hrir_itd_ms - right.itd_ms).abs() < 0.15, "pair {} vs map {}", right.hrir_itd_ms, right.itd_ms);
        assert!(right.features.frames() >= 50);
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

    // The room's tests run natively and, under Node.js, in wasm: the code the page runs.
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
    #[wasm_bindgen_test::wasm_bindgen_test(unsupported = test)]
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
                r.brir_itd_ms, a.hrir_itd_ms, r.brir_ild_db, hrir_ild, r.itd_ms, a.itd_ms, r.ild_db, a.ild_db, r.drr_db,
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
            assert!(r.itd_ms * side > 0.0, "map ITD {} vs {}", r.itd_ms, a.itd_ms);
            assert!(r.ild_db.abs() < a.ild_db.abs(), "map ILD {} vs {}", r.ild_db, a.ild_db);
            assert!((-15.0..0.0).contains(&r.drr_db), "DRR {} dB", r.drr_db);
            assert_eq!(r.left.len(), 32_000 + r.brir_len - 1);
            assert!(r.left.iter().chain(&r.right).all(|v| v.is_finite()));
            assert_eq!(r.ild_spectrum.len(), r.fft_len / 2 + 1);
            assert!(r.fft_len >= r.brir_len && r.fft_len.is_power_of_two());
        }
    }

    /// The direct sound in the room is the anechoic one: until the first reflection (the
    /// floor's, 1.6 m longer at 2 m: 4.7 ms) a click is the same in both.
    #[wasm_bindgen_test::wasm_bindgen_test(unsupported = test)]
    fn the_direct_sound_in_the_room_is_the_anechoic_one() {
        let (set, renderer) = kemar_in_a_room();
        let a = render(&set, 30.0, 0.0, Source::Clicks).unwrap();
        let r =
            render_room(&renderer, &set, Direction::new(30.0, 0.0), Source::Clicks, RoomSetting::default()).unwrap();
        for (ear, (x, y)) in [(&a.left, &r.left), (&a.right, &r.right)].into_iter().enumerate() {
            for i in 0..140 {
                assert!((x[i] - y[i]).abs() < 1e-3, "ear {ear}, sample {i}: {} vs {}", x[i], y[i]);
            }
            assert!(energy(&y[..3200]) > energy(&x[..3200]), "ear {ear}: the room adds energy");
        }
    }

    /// A longer RT60 gives a longer BRIR with more energy in its tail, and a lower
    /// direct-to-reverberant ratio; a nearer source a higher one.
    #[wasm_bindgen_test::wasm_bindgen_test(unsupported = test)]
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
            let band = biseld::data::room::band_filter(&brir.left, 3, biseld::SAMPLE_RATE as f32);
            let t30 = biseld::data::room::schroeder_rt60(&band, biseld::SAMPLE_RATE as f32, -5.0, -35.0).unwrap();
            assert!((t30 - want).abs() < 0.15 * want, "RT60 {want} s: T30 {t30} s");
        }
    }

    /// Settings the room cannot take are the renderer's clear errors, never a panic: a source
    /// above the head that would be outside the 3-m-high room, one farther than the wall.
    #[wasm_bindgen_test::wasm_bindgen_test(unsupported = test)]
    fn bad_room_settings_are_clear_errors() {
        let (set, renderer) = kemar_in_a_room();
        let e =
            render_room(&renderer, &set, Direction::new(0.0, 90.0), Source::Noise, RoomSetting::default()).unwrap_err();
        assert!(e.contains("source") && e.contains("wall"), "{e}");
        let far = RoomSetting { rt60_s: 0.5, distance_m: 3.0 };
        let e = render_room(&renderer, &set, Direction::new(0.0, 0.0), Source::Noise, far).unwrap_err();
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
        .unwrap_err();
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
    #[wasm_bindgen_test::wasm_bindgen_test(unsupported = test)]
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
        let e = parse_hrtf(b"not an hrtf").unwrap_err();
        assert!(e.contains("SOFA"), "{e}");
        let e = parse_hrtf(b"\x89HDF\r\n\x1a\n garbage").unwrap_err();
        assert!(!e.is_empty());
    }
}

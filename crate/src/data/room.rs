//! Shoebox rooms: binaural room impulse responses (BRIRs) from an image-source model and a
//! late diffuse tail, rendered through an HRIR set. Pure (no I/O): it builds for wasm32 and
//! serves `biseld render --room`, the `test-room` split and the fresh-data trainer alike.
//!
//! **Geometry.** A room is a box `[0, Lx] × [0, Ly] × [0, Lz]` in metres, x, y on the floor,
//! z up. The head stands at a point, turned by a yaw ψ: its front is `(sin ψ, cos ψ, 0)` in
//! the room and its right ear axis `(cos ψ, −sin ψ, 0)` (so ψ is measured as an azimuth, from
//! the room's +y towards +x). Directions in the head frame follow docs/CONVENTIONS.md §2.
//!
//! **Early part: image sources** (Allen & Berkley, 1979). The image of order
//! (n, p) per axis lies at `2·n·L + (1 − 2p)·s` and has met the walls `|n − p| + |n|` times;
//! its order is the sum over the three axes. Each image arrives at the delay of its distance at
//! [`SPEED_OF_SOUND`] (rounded to the sample), attenuated as 1/r, with the pressure reflection
//! factor `√(1 − α_b)` per wall hit in each of the [`BANDS`] octave bands, and through the HRIR
//! of the measured direction nearest to its arrival direction in the head's frame. Every image
//! up to the path length of the direct path + `early_ms` is rendered (complete in time, not cut
//! by order). The BRIR is scaled so the direct path has gain 1 and is shifted so it arrives at
//! sample 0: a source in a room keeps the level and timing it has anechoically, and the room
//! adds what a room adds (its direct-to-reverberant ratio depends on the distance).
//!
//! **Late part: a diffuse tail.** From the end of the early part, per band, Gaussian noise
//! decaying at the band's RT60 (Eyring's formula for the room, which is also the decay rate of
//! the image model's energy in a box with uniform absorption), shaped by the diffuse-field
//! magnitude of the HRIR set (the RMS over all measured directions, per ear), and with the
//! interaural coherence of a diffuse field at ear distance `sinc(2π f d / c)` (d = 0.2 m;
//! coherent at low frequencies, independent above about 700 Hz). Its level is joined to the
//! image model's: per band, its envelope is fitted to the energy of the images that arrive in
//! the last third of the early part.
//!
//! **Absorption.** One absorption coefficient per band for all six surfaces. [`Room::from_rt60`]
//! sets them from a target RT60 (at 500 Hz and 1 kHz) by Eyring's formula and a typical
//! spectral shape ([`ABSORPTION_PROFILE`]: rooms absorb more at high frequencies).
//!
//! The band split is a set of zero-phase masks over frequency with cosine crossovers half an
//! octave wide, summing to one, so that a path with no wall hit (the direct path) passes
//! unchanged.

use std::sync::Arc;

use realfft::num_complex::Complex;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::geometry::Direction;
use crate::hrtf::HrirSet;
use crate::rng::SplitMix64;

/// Speed of sound, m/s.
pub const SPEED_OF_SOUND: f32 = 343.0;
/// Octave bands of the wall absorption.
pub const BANDS: usize = 8;
/// Centre frequencies of the bands, Hz (pyroomacoustics's octave bands at 32 kHz).
pub const BAND_CENTRES_HZ: [f32; BANDS] = [125.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0, 16000.0];
/// Absorption relative to the 500-Hz/1-kHz value, per band, used by [`Room::from_rt60`]: a room
/// of plaster, glass, some furniture and a floor covering (more absorption high up).
pub const ABSORPTION_PROFILE: [f32; BANDS] = [0.6, 0.8, 1.0, 1.0, 1.1, 1.2, 1.35, 1.5];
/// Eyring's constant 24·ln(10)/c, s/m.
const EYRING: f32 = 24.0 * std::f32::consts::LN_10 / SPEED_OF_SOUND;
/// The largest absorption coefficient a band may have (1 would be an open window).
pub const MAX_ABSORPTION: f32 = 0.95;
/// Distance between the ears for the tail's interaural coherence, m.
const EAR_DISTANCE: f32 = 0.2;
/// The tail's noise bank: samples per band and ear (4.1 s at 32 kHz; read circularly).
const BANK_LEN: usize = 1 << 17;

/// Why a room could not be built or rendered. Each says what is wrong and what to do.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RoomError {
    #[error("room size {x} × {y} × {z} m: each side must be from 1 to 100 m")]
    Size { x: f32, y: f32, z: f32 },
    #[error("absorption {value} in the {band_hz} Hz band: give a coefficient from 0.001 to {MAX_ABSORPTION}")]
    Absorption { band_hz: f32, value: f32 },
    #[error("RT60 {rt60} s cannot be had in a {x} × {y} × {z} m room: {why}")]
    Rt60 { rt60: f32, x: f32, y: f32, z: f32, why: String },
    #[error("the {what} at ({px}, {py}, {pz}) m is {distance:.2} m from the nearest wall of the {x} × {y} × {z} m room (outside it if negative); it must be at least {margin} m inside: move it or give a larger room")]
    Placement { what: &'static str, px: f32, py: f32, pz: f32, distance: f32, margin: f32, x: f32, y: f32, z: f32 },
    #[error("the source is {distance:.2} m from the head: give at least {min} m")]
    TooClose { distance: f32, min: f32 },
    #[error("invalid room setting: {0}")]
    Config(String),
}

/// A shoebox room.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// Lx, Ly, Lz in metres.
    pub size: [f32; 3],
    /// Energy absorption coefficient of every surface, per band ([`BAND_CENTRES_HZ`]).
    pub absorption: [f32; BANDS],
}

impl Room {
    /// A room with the given per-band absorption, checked.
    pub fn new(size: [f32; 3], absorption: [f32; BANDS]) -> Result<Self, RoomError> {
        check_size(size)?;
        for (b, &a) in absorption.iter().enumerate() {
            if !(0.001..=MAX_ABSORPTION).contains(&a) {
                return Err(RoomError::Absorption { band_hz: BAND_CENTRES_HZ[b], value: a });
            }
        }
        Ok(Self { size, absorption })
    }

    /// The room whose RT60 at 500 Hz and 1 kHz is `rt60` s by Eyring's formula, with the
    /// [`ABSORPTION_PROFILE`] over the bands (bands whose absorption would pass
    /// [`MAX_ABSORPTION`] are held there).
    pub fn from_rt60(size: [f32; 3], rt60: f32) -> Result<Self, RoomError> {
        check_size(size)?;
        let [x, y, z] = size;
        let bad = |why: String| RoomError::Rt60 { rt60, x, y, z, why };
        if !(rt60.is_finite() && (0.05..=5.0).contains(&rt60)) {
            return Err(bad("give an RT60 from 0.05 to 5 s".into()));
        }
        let room = Self { size, absorption: [0.0; BANDS] };
        // Eyring: RT60 = 24 ln10 V / (−c S ln(1 − α)).
        let alpha = 1.0 - (-EYRING * room.volume() / (room.surface() * rt60)).exp();
        if alpha > MAX_ABSORPTION {
            let shortest = EYRING * room.volume() / (-room.surface() * (1.0 - MAX_ABSORPTION).ln());
            return Err(bad(format!(
                "its surfaces would need an absorption of {alpha:.3}; the shortest this room can give is {shortest:.3} s: give a longer RT60 or a larger room"
            )));
        }
        if alpha < 0.001 {
            return Err(bad("its surfaces would need an absorption under 0.001: give a shorter RT60".into()));
        }
        let mut absorption = [0.0; BANDS];
        for (a, p) in absorption.iter_mut().zip(ABSORPTION_PROFILE) {
            *a = (alpha * p).clamp(0.001, MAX_ABSORPTION);
        }
        Ok(Self { size, absorption })
    }

    pub fn volume(&self) -> f32 {
        self.size[0] * self.size[1] * self.size[2]
    }

    pub fn surface(&self) -> f32 {
        let [x, y, z] = self.size;
        2.0 * (x * y + y * z + x * z)
    }

    /// Eyring's RT60 per band, s.
    pub fn rt60(&self) -> [f32; BANDS] {
        let mut t = [0.0; BANDS];
        for (t, a) in t.iter_mut().zip(self.absorption) {
            *t = EYRING * self.volume() / (-self.surface() * (1.0 - a).ln());
        }
        t
    }

    /// The signed distance of `p` to the nearest wall (negative outside).
    pub fn wall_distance(&self, p: [f32; 3]) -> f32 {
        (0..3).map(|k| p[k].min(self.size[k] - p[k])).fold(f32::INFINITY, f32::min)
    }

    /// Checks that `p` (called `what` in the error) lies at least `margin` m inside the room.
    pub fn check_inside(&self, what: &'static str, p: [f32; 3], margin: f32) -> Result<(), RoomError> {
        let distance = self.wall_distance(p);
        if distance >= margin && p.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        let [x, y, z] = self.size;
        Err(RoomError::Placement { what, px: p[0], py: p[1], pz: p[2], distance, margin, x, y, z })
    }
}

fn check_size(size: [f32; 3]) -> Result<(), RoomError> {
    if size.iter().all(|v| (1.0..=100.0).contains(v)) {
        Ok(())
    } else {
        Err(RoomError::Size { x: size[0], y: size[1], z: size[2] })
    }
}

/// The head and a source in a room.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// The centre of the head (between the ears), m.
    pub head: [f32; 3],
    /// The head's yaw, degrees (0: facing +y; 90: facing +x).
    pub yaw_deg: f32,
    /// The source, m.
    pub source: [f32; 3],
}

/// The least distance of a source from the head, m.
pub const MIN_SOURCE_DISTANCE: f32 = 0.2;
/// The least distance of a source from a wall, m.
pub const SOURCE_WALL_MARGIN: f32 = 0.1;

impl Placement {
    /// The head's axes in the room: (right, front, up).
    fn axes(&self) -> [[f32; 3]; 3] {
        let (s, c) = self.yaw_deg.to_radians().sin_cos();
        [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    }

    /// A room vector in the head's frame (x right, y front, z up).
    pub fn to_head(&self, v: [f32; 3]) -> [f32; 3] {
        let [r, f, u] = self.axes();
        [dot(v, r), dot(v, f), dot(v, u)]
    }

    /// A head-frame vector in the room.
    pub fn to_room(&self, v: [f32; 3]) -> [f32; 3] {
        let [r, f, u] = self.axes();
        [0, 1, 2].map(|k| v[0] * r[k] + v[1] * f[k] + v[2] * u[k])
    }

    /// The placement of a source at `distance` m from the head in the head-frame direction `dir`.
    pub fn towards(head: [f32; 3], yaw_deg: f32, dir: Direction, distance: f32) -> Self {
        let mut p = Self { head, yaw_deg, source: head };
        let v = p.to_room(dir.to_vector());
        p.source = [0, 1, 2].map(|k| head[k] + distance * v[k]);
        p
    }

    /// The source's direction in the head's frame.
    pub fn direction(&self) -> Option<Direction> {
        Direction::from_vector(self.to_head(sub(self.source, self.head)))
    }

    pub fn distance(&self) -> f32 {
        norm(sub(self.source, self.head))
    }

    /// Checks the placement against the room: the head at least `head_margin` m from every
    /// wall, the source [`SOURCE_WALL_MARGIN`] inside and [`MIN_SOURCE_DISTANCE`] from the head.
    pub fn check(&self, room: &Room, head_margin: f32) -> Result<(), RoomError> {
        if !self.yaw_deg.is_finite() {
            return Err(RoomError::Config(format!("head yaw {}°: give a finite angle", self.yaw_deg)));
        }
        room.check_inside("head", self.head, head_margin)?;
        room.check_inside("source", self.source, SOURCE_WALL_MARGIN)?;
        let distance = self.distance();
        if distance < MIN_SOURCE_DISTANCE {
            return Err(RoomError::TooClose { distance, min: MIN_SOURCE_DISTANCE });
        }
        Ok(())
    }
}

fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: [f32; 3]) -> f32 {
    dot(a, a).sqrt()
}

// ---------------------------------------------------------------- image sources

/// One image source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// Its position, m (the source itself for order 0).
    pub position: [f32; 3],
    /// Wall hits.
    pub order: u32,
    /// Distance to the listening point, m.
    pub distance: f32,
}

impl Image {
    /// Pressure gain per band relative to a free-field path of the same length: `√(1 − α)` per
    /// wall hit.
    pub fn reflection(&self, room: &Room) -> [f32; BANDS] {
        room.absorption.map(|a| (1.0 - a).sqrt().powi(self.order as i32))
    }

    /// Arrival time in samples at `sample_rate` (fractional).
    pub fn delay_samples(&self, sample_rate: f32) -> f32 {
        self.distance / SPEED_OF_SOUND * sample_rate
    }
}

/// Every image source of `source` whose path to `listener` is at most `max_distance` m long
/// and whose order is at most `max_order`, in the order (n_x, p_x, n_y, p_y, n_z, p_z).
pub fn images(room: &Room, source: [f32; 3], listener: [f32; 3], max_distance: f32, max_order: u32) -> Vec<Image> {
    let mut out = Vec::new();
    // Per axis: (coordinate, wall hits) of the candidates within reach.
    let axis = |k: usize| -> Vec<(f32, u32)> {
        let l = room.size[k];
        let reach = (max_distance / (2.0 * l)).ceil() as i64 + 1;
        let mut v = Vec::new();
        for n in -reach..=reach {
            for p in 0..2i64 {
                let x = 2.0 * n as f32 * l + (1 - 2 * p) as f32 * source[k];
                let hits = ((n - p).abs() + n.abs()) as u32;
                if (x - listener[k]).abs() <= max_distance && hits <= max_order {
                    v.push((x, hits));
                }
            }
        }
        v
    };
    let (ax, ay, az) = (axis(0), axis(1), axis(2));
    for &(x, hx) in &ax {
        for &(y, hy) in &ay {
            if hx + hy > max_order {
                continue;
            }
            for &(z, hz) in &az {
                let order = hx + hy + hz;
                if order > max_order {
                    continue;
                }
                let position = [x, y, z];
                let distance = norm(sub(position, listener));
                if distance <= max_distance {
                    out.push(Image { position, order, distance });
                }
            }
        }
    }
    out
}

// ---------------------------------------------------------------- bands

/// The band weights at `hz`: non-negative, summing to one (cosine crossovers half an octave
/// wide at the geometric means of neighbouring centres).
pub fn band_weights(hz: f32) -> [f32; BANDS] {
    const WIDTH: f32 = 0.5;
    // Low-pass k passes bands 0..=k.
    let lowpass = |k: usize| -> f32 {
        if hz <= 0.0 {
            return 1.0;
        }
        let edge = BAND_CENTRES_HZ[k] * std::f32::consts::SQRT_2;
        let u = (hz / edge).log2() / WIDTH + 0.5;
        if u <= 0.0 {
            1.0
        } else if u >= 1.0 {
            0.0
        } else {
            (std::f32::consts::FRAC_PI_2 * u).cos().powi(2)
        }
    };
    let mut w = [0.0; BANDS];
    let mut below = 0.0;
    for (k, v) in w.iter_mut().enumerate() {
        let lp = if k + 1 < BANDS { lowpass(k) } else { 1.0 };
        *v = (lp - below).max(0.0);
        below = lp;
    }
    w
}

/// The band weights at every bin of a real FFT of size `n` at `sample_rate`.
fn band_masks(n: usize, sample_rate: f32) -> Vec<[f32; BANDS]> {
    (0..=n / 2).map(|i| band_weights(i as f32 * sample_rate / n as f32)).collect()
}

// ---------------------------------------------------------------- rendering

/// How BRIRs are rendered.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BrirConfig {
    /// Length of the image-source part after the direct path, ms.
    pub early_ms: f32,
    /// The tail is cut where the slowest band has decayed by this many dB.
    pub floor_db: f32,
    /// The longest BRIR, s.
    pub max_len_s: f32,
    /// Render the diffuse tail (off: images only).
    pub tail: bool,
}

impl Default for BrirConfig {
    fn default() -> Self {
        Self { early_ms: 60.0, floor_db: 50.0, max_len_s: 1.0, tail: true }
    }
}

impl BrirConfig {
    fn validate(&self) -> Result<(), RoomError> {
        if !(5.0..=500.0).contains(&self.early_ms) {
            return Err(RoomError::Config(format!("early part {} ms: give 5 … 500 ms", self.early_ms)));
        }
        if !(10.0..=90.0).contains(&self.floor_db) {
            return Err(RoomError::Config(format!("tail floor {} dB: give 10 … 90 dB", self.floor_db)));
        }
        if !(0.05..=4.0).contains(&self.max_len_s) {
            return Err(RoomError::Config(format!("BRIR length {} s: give 0.05 … 4 s", self.max_len_s)));
        }
        Ok(())
    }
}

/// A binaural room impulse response.
#[derive(Debug, Clone, PartialEq)]
pub struct Brir {
    pub left: Vec<f32>,
    pub right: Vec<f32>,
    /// The direct path's direction in the head's frame.
    pub direct: Direction,
    /// The direct path's length, m (its delay is removed: it arrives at sample 0).
    pub direct_distance: f32,
    /// Image sources rendered (the direct path included).
    pub images: usize,
    /// Sample where the diffuse tail starts.
    pub tail_start: usize,
}

/// What BRIR rendering keeps between calls for one HRIR set: the band masks, the diffuse-field
/// noise bank of the tail. Immutable and shareable; scratch space is a [`RoomScratch`].
pub struct RoomRenderer {
    cfg: BrirConfig,
    sample_rate: f32,
    /// (directions, taps) of the HRIR set it was made for.
    made_for: (usize, usize),
    early_fft: usize,
    early_masks: Vec<[f32; BANDS]>,
    /// [band][ear] → `BANK_LEN` samples of unit-variance-before-shaping noise.
    bank: Vec<[Vec<f32>; 2]>,
}

impl std::fmt::Debug for RoomRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RoomRenderer").field("cfg", &self.cfg).field("early_fft", &self.early_fft).finish()
    }
}

/// Per-thread scratch of [`RoomRenderer::render`].
pub struct RoomScratch {
    n: usize,
    r2c: Arc<dyn RealToComplex<f32>>,
    c2r: Arc<dyn ComplexToReal<f32>>,
    time: Vec<f32>,
    spec: Vec<Complex<f32>>,
    acc: [Vec<Complex<f32>>; 2],
    orders: Vec<[Vec<f32>; 2]>,
}

impl std::fmt::Debug for RoomScratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RoomScratch").field("n", &self.n).finish_non_exhaustive()
    }
}

impl RoomScratch {
    fn new(n: usize) -> Self {
        let mut planner = RealFftPlanner::<f32>::new();
        let r2c = planner.plan_fft_forward(n);
        let c2r = planner.plan_fft_inverse(n);
        let time = r2c.make_input_vec();
        let spec = r2c.make_output_vec();
        let acc = [spec.clone(), spec.clone()];
        Self { n, r2c, c2r, time, spec, acc, orders: Vec::new() }
    }
}

impl Default for RoomScratch {
    fn default() -> Self {
        Self::new(2)
    }
}

impl RoomRenderer {
    /// Prepares rendering through `hrtf`: the diffuse-field magnitude of each ear and the
    /// tail's noise bank (made from `seed`; about 0.1 s).
    pub fn new(hrtf: &HrirSet, cfg: BrirConfig, seed: u64) -> Result<Self, RoomError> {
        cfg.validate()?;
        let sample_rate = hrtf.sample_rate() as f32;
        let taps = hrtf.filter_len();
        let early_len = (cfg.early_ms / 1000.0 * sample_rate).ceil() as usize + taps + 1;
        let early_fft = (2 * early_len).next_power_of_two().max(1024);
        let early_masks = band_masks(early_fft, sample_rate);
        let mut planner = RealFftPlanner::<f32>::new();
        // Diffuse-field power per ear on a short grid, then on the bank's grid by interpolation.
        let short = (2 * taps).next_power_of_two().max(256);
        let fwd = planner.plan_fft_forward(short);
        let mut time = fwd.make_input_vec();
        let mut spec = fwd.make_output_vec();
        let mut df = [vec![0.0f64; short / 2 + 1], vec![0.0f64; short / 2 + 1]];
        for d in 0..hrtf.len() {
            let (l, r) = hrtf.pair(d).map_err(|e| RoomError::Config(e.to_string()))?;
            for (ear, h) in [l, r].into_iter().enumerate() {
                time.iter_mut().for_each(|v| *v = 0.0);
                time[..taps].copy_from_slice(h);
                // Lengths come from the plan: the FFT cannot fail.
                let _ = fwd.process(&mut time, &mut spec);
                for (p, c) in df[ear].iter_mut().zip(&spec) {
                    *p += f64::from(c.norm_sqr());
                }
            }
        }
        let n_dirs = hrtf.len().max(1) as f64;
        let df_mag: Vec<Vec<f32>> = df.iter().map(|p| p.iter().map(|v| (v / n_dirs).sqrt() as f32).collect()).collect();
        let mag_at = |ear: usize, hz: f32| -> f32 {
            let x = hz / sample_rate * short as f32;
            let i = (x.floor() as usize).min(short / 2);
            let j = (i + 1).min(short / 2);
            let t = x - i as f32;
            df_mag[ear][i] * (1.0 - t) + df_mag[ear][j] * t
        };
        // The bank: two white noises (the ears' common and difference parts), per band mixed to
        // the diffuse field's coherence and shaped by the band mask and each ear's magnitude.
        let fwd = planner.plan_fft_forward(BANK_LEN);
        let inv = planner.plan_fft_inverse(BANK_LEN);
        let mut rng = crate::rng::Rng::new(seed ^ 0x524f_4f4d);
        let white = |rng: &mut crate::rng::Rng| -> Vec<Complex<f32>> {
            let mut t: Vec<f32> = (0..BANK_LEN).map(|_| rng.normal() as f32).collect();
            let mut s = fwd.make_output_vec();
            let _ = fwd.process(&mut t, &mut s);
            s
        };
        let common = white(&mut rng);
        let differ = white(&mut rng);
        let masks = band_masks(BANK_LEN, sample_rate);
        let mut bank = Vec::with_capacity(BANDS);
        for b in 0..BANDS {
            let x = 2.0 * std::f32::consts::PI * BAND_CENTRES_HZ[b] * EAR_DISTANCE / SPEED_OF_SOUND;
            let coherence = (x.sin() / x).max(0.0);
            let (a, s) = (((1.0 + coherence) / 2.0).sqrt(), ((1.0 - coherence) / 2.0).sqrt());
            let mut ears: [Vec<f32>; 2] = [Vec::new(), Vec::new()];
            for (ear, sign) in [(0usize, 1.0f32), (1, -1.0)] {
                let mut spec: Vec<Complex<f32>> = (0..=BANK_LEN / 2)
                    .map(|i| {
                        let hz = i as f32 * sample_rate / BANK_LEN as f32;
                        // The square root of the band weight: the bands' noises are
                        // independent, so their powers (not amplitudes) must sum to one, or the
                        // tail would dip 3 dB at every crossover.
                        let g = masks[i][b].sqrt() * mag_at(ear, hz) / BANK_LEN as f32;
                        (common[i] * a + differ[i] * (sign * s)) * g
                    })
                    .collect();
                spec[0].im = 0.0;
                spec[BANK_LEN / 2].im = 0.0;
                let mut out = inv.make_output_vec();
                let _ = inv.process(&mut spec, &mut out);
                ears[ear] = out;
            }
            bank.push(ears);
        }
        Ok(Self { cfg, sample_rate, made_for: (hrtf.len(), taps), early_fft, early_masks, bank })
    }

    pub fn config(&self) -> &BrirConfig {
        &self.cfg
    }

    /// Scratch space for this renderer's FFT size.
    pub fn scratch(&self) -> RoomScratch {
        RoomScratch::new(self.early_fft)
    }

    /// The BRIR pair of `place` in `room` through `hrtf` (the set this renderer was made for).
    /// `seed` picks the tail's noise. The head must be `head_margin` m inside the room.
    pub fn render(
        &self,
        hrtf: &HrirSet,
        room: &Room,
        place: &Placement,
        head_margin: f32,
        seed: u64,
        scratch: &mut RoomScratch,
    ) -> Result<Brir, RoomError> {
        if (hrtf.len(), hrtf.filter_len()) != self.made_for {
            return Err(RoomError::Config(format!(
                "the renderer was made for an HRIR set of {} directions × {} taps, not {} × {}: make one for this set",
                self.made_for.0,
                self.made_for.1,
                hrtf.len(),
                hrtf.filter_len()
            )));
        }
        place.check(room, head_margin)?;
        if scratch.n != self.early_fft {
            *scratch = self.scratch();
        }
        let fs = self.sample_rate;
        let taps = hrtf.filter_len();
        let d0 = place.distance();
        let early = self.cfg.early_ms / 1000.0 * SPEED_OF_SOUND;
        let imgs = images(room, place.source, place.head, d0 + early, u32::MAX);
        let max_order = imgs.iter().map(|i| i.order).max().unwrap_or(0) as usize;
        let n = self.early_fft;
        while scratch.orders.len() <= max_order {
            scratch.orders.push([vec![0.0; n], vec![0.0; n]]);
        }
        for o in scratch.orders.iter_mut().take(max_order + 1) {
            o[0].iter_mut().for_each(|v| *v = 0.0);
            o[1].iter_mut().for_each(|v| *v = 0.0);
        }
        // Energy of the images in the fitting window (the early part's last third), per band.
        let window_start = d0 + early * 2.0 / 3.0;
        let mut window_energy = [0.0f64; BANDS];
        let t0 = d0 / SPEED_OF_SOUND * fs;
        for img in &imgs {
            let at = (img.delay_samples(fs) - t0).round().max(0.0) as usize;
            let g = d0 / img.distance;
            let v = place.to_head(sub(img.position, place.head));
            let dir = Direction::from_vector(v).unwrap_or(Direction::new(0.0, 0.0));
            let (l, r) = hrtf.pair(hrtf.nearest(dir)).map_err(|e| RoomError::Config(e.to_string()))?;
            let acc = &mut scratch.orders[img.order as usize];
            for (ear, h) in [l, r].into_iter().enumerate() {
                for (o, v) in acc[ear][at..(at + taps).min(n)].iter_mut().zip(h) {
                    *o += g * v;
                }
            }
            if img.distance > window_start {
                for (e, r) in window_energy.iter_mut().zip(img.reflection(room)) {
                    *e += f64::from(g * r).powi(2);
                }
            }
        }
        self.filter_orders(room, scratch, max_order);
        let tail_start = (self.cfg.early_ms / 1000.0 * fs).round() as usize;
        let rt60 = room.rt60();
        let slowest = rt60.iter().fold(0.0f32, |m, v| m.max(*v));
        let len = if self.cfg.tail {
            let l = tail_start as f32 + self.cfg.floor_db / 60.0 * slowest * fs;
            (l.min(self.cfg.max_len_s * fs) as usize).max(tail_start + taps)
        } else {
            (tail_start + taps).min(n)
        };
        let early_keep = (tail_start + taps).min(n).min(len);
        let mut out = [vec![0.0f32; len], vec![0.0f32; len]];
        for ear in 0..2 {
            let mut spec = std::mem::take(&mut scratch.acc[ear]);
            spec[0].im = 0.0;
            spec[n / 2].im = 0.0;
            let _ = scratch.c2r.process(&mut spec, &mut scratch.time);
            scratch.acc[ear] = spec;
            let scale = 1.0 / n as f32;
            for (o, v) in out[ear][..early_keep].iter_mut().zip(&scratch.time) {
                *o = v * scale;
            }
        }
        if self.cfg.tail {
            self.add_tail(&mut out, room, d0, tail_start, window_start, &window_energy, seed);
        }
        // A short fade at the end, so the cut is not a step.
        let fade = (len / 20).max(1);
        for i in 0..fade {
            let w = 0.5 - 0.5 * (std::f32::consts::PI * (fade - i) as f32 / fade as f32).cos();
            out[0][len - fade + i] *= w;
            out[1][len - fade + i] *= w;
        }
        let [left, right] = out;
        let direct = place.direction().unwrap_or(Direction::new(0.0, 0.0));
        Ok(Brir { left, right, direct, direct_distance: d0, images: imgs.len(), tail_start })
    }

    /// The early part's spectrum per ear into `scratch.acc`: Σ over reflection orders of
    /// (the walls' band filter of that order) × (the images of that order).
    fn filter_orders(&self, room: &Room, scratch: &mut RoomScratch, max_order: usize) {
        let reflect: Vec<f32> = room.absorption.iter().map(|a| (1.0 - a).sqrt()).collect();
        for acc in scratch.acc.iter_mut() {
            acc.iter_mut().for_each(|c| *c = Complex::new(0.0, 0.0));
        }
        for (order, bufs) in scratch.orders.iter().enumerate().take(max_order + 1) {
            if bufs[0].iter().all(|v| *v == 0.0) && bufs[1].iter().all(|v| *v == 0.0) {
                continue;
            }
            let gains: Vec<f32> = reflect.iter().map(|r| r.powi(order as i32)).collect();
            for ear in 0..2 {
                scratch.time.copy_from_slice(&bufs[ear]);
                let _ = scratch.r2c.process(&mut scratch.time, &mut scratch.spec);
                for ((a, s), m) in scratch.acc[ear].iter_mut().zip(&scratch.spec).zip(&self.early_masks) {
                    let w: f32 = m.iter().zip(&gains).map(|(m, g)| m * g).sum();
                    *a += s * w;
                }
            }
        }
    }

    /// Adds the diffuse tail from `tail_start`, its level per band fitted to the images'
    /// energy in the window of path lengths from `window_start` to the end of the early part.
    #[allow(clippy::too_many_arguments)]
    fn add_tail(
        &self,
        out: &mut [Vec<f32>; 2],
        room: &Room,
        d0: f32,
        tail_start: usize,
        window_start: f32,
        window_energy: &[f64; BANDS],
        seed: u64,
    ) {
        let fs = self.sample_rate;
        let len = out[0].len();
        let t0 = d0 / SPEED_OF_SOUND; // emission → direct arrival, s
        let w0 = ((window_start - d0) / SPEED_OF_SOUND * fs).max(0.0) as usize;
        let w1 = tail_start.max(w0 + 1);
        let mut rng = SplitMix64(seed);
        let rt60 = room.rt60();
        // The fade-in of the tail: 2 ms around its start.
        let ramp = (0.002 * fs) as usize;
        let start = tail_start.saturating_sub(ramp / 2);
        for b in 0..BANDS {
            // Amplitude decay rate: 60 dB of energy in RT60.
            let delta = 3.0 * std::f64::consts::LN_10 / f64::from(rt60[b]);
            let env = |i: usize| (-delta * (f64::from(t0) + i as f64 / f64::from(fs))).exp();
            let window: f64 = (w0..w1).map(|i| env(i).powi(2)).sum();
            if !(window > 0.0) || window_energy[b] <= 0.0 {
                continue;
            }
            let amp = (window_energy[b] / window).sqrt();
            let offset = rng.below(BANK_LEN as u64) as usize;
            for ear in 0..2 {
                let noise = &self.bank[b][ear];
                for i in start..len {
                    let fade = if i < start + ramp { (i - start) as f32 / ramp as f32 } else { 1.0 };
                    out[ear][i] += fade * (amp * env(i)) as f32 * noise[(offset + i) % BANK_LEN];
                }
            }
        }
    }
}

// ---------------------------------------------------------------- measuring

/// The reverberation time of an impulse response by Schroeder's backward integration: the
/// decay curve's least-squares line between `from_db` and `to_db` below its start (e.g. −5 and
/// −35 for T30), extrapolated to 60 dB, s. `None` when the curve never reaches `to_db`.
pub fn schroeder_rt60(ir: &[f32], sample_rate: f32, from_db: f32, to_db: f32) -> Option<f32> {
    let mut edc = vec![0.0f64; ir.len()];
    let mut acc = 0.0f64;
    for i in (0..ir.len()).rev() {
        acc += f64::from(ir[i]).powi(2);
        edc[i] = acc;
    }
    let total = *edc.first()?;
    if !(total > 0.0) {
        return None;
    }
    let db: Vec<f64> = edc.iter().map(|e| 10.0 * (e / total).max(1e-30).log10()).collect();
    let i0 = db.iter().position(|&v| v <= f64::from(from_db))?;
    let i1 = db.iter().position(|&v| v <= f64::from(to_db))?;
    if i1 <= i0 + 1 {
        return None;
    }
    let n = (i1 - i0) as f64;
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for (i, &y) in db.iter().enumerate().take(i1).skip(i0) {
        let x = i as f64 / f64::from(sample_rate);
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    (slope < 0.0).then(|| (-60.0 / slope) as f32)
}

/// `ir` filtered to band `b` (the renderer's zero-phase band mask), for per-band measurements.
pub fn band_filter(ir: &[f32], band: usize, sample_rate: f32) -> Vec<f32> {
    let n = (2 * ir.len()).next_power_of_two().max(2);
    let mut planner = RealFftPlanner::<f32>::new();
    let fwd = planner.plan_fft_forward(n);
    let inv = planner.plan_fft_inverse(n);
    let mut t = fwd.make_input_vec();
    t[..ir.len()].copy_from_slice(ir);
    let mut s = fwd.make_output_vec();
    let _ = fwd.process(&mut t, &mut s);
    for (c, m) in s.iter_mut().zip(band_masks(n, sample_rate)) {
        *c *= m[band.min(BANDS - 1)] / n as f32;
    }
    s[0].im = 0.0;
    s[n / 2].im = 0.0;
    let _ = inv.process(&mut s, &mut t);
    t.truncate(ir.len());
    t
}

// ---------------------------------------------------------------- random rooms

/// The ranges random rooms are drawn from (the `test-room` split, the trainer's rooms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoomRanges {
    /// Smallest Lx, Ly, Lz, m.
    pub size_min: [f32; 3],
    /// Largest Lx, Ly, Lz, m.
    pub size_max: [f32; 3],
    /// RT60 at 500 Hz/1 kHz, s (uniform).
    pub rt60_s: (f32, f32),
    /// Source distance from the head, m (uniform; nearer where a wall is nearer).
    pub distance_m: (f32, f32),
    /// Height of the ears, m (uniform, then kept `head_margin` inside).
    pub head_height_m: (f32, f32),
    /// The head's least distance from every wall, m.
    pub head_margin: f32,
}

impl Default for RoomRanges {
    fn default() -> Self {
        Self {
            size_min: [3.0, 3.0, 2.4],
            size_max: [12.0, 10.0, 4.0],
            rt60_s: (0.2, 0.8),
            distance_m: (1.0, 3.0),
            head_height_m: (1.1, 1.8),
            head_margin: 0.5,
        }
    }
}

/// A drawn room with the head in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoomDraw {
    pub room: Room,
    pub rt60_s: f32,
    pub head: [f32; 3],
    pub yaw_deg: f32,
}

impl RoomRanges {
    pub fn validate(&self) -> Result<(), RoomError> {
        let bad = |m: String| Err(RoomError::Config(m));
        for k in 0..3 {
            let (lo, hi) = (self.size_min[k], self.size_max[k]);
            if !(1.0..=100.0).contains(&lo) || !(lo..=100.0).contains(&hi) {
                return bad(format!("room size range {lo} … {hi} m: give 1 ≤ MIN ≤ MAX ≤ 100"));
            }
            if lo < 2.0 * self.head_margin + 0.1 {
                return bad(format!("rooms {lo} m across leave no place {} m from the walls", self.head_margin));
            }
        }
        let ordered = |(a, b): (f32, f32)| a.is_finite() && b.is_finite() && 0.0 < a && a <= b;
        if !ordered(self.rt60_s) || self.rt60_s.1 > 5.0 {
            return bad(format!("RT60 range {:?} s: give 0 < MIN ≤ MAX ≤ 5", self.rt60_s));
        }
        if !ordered(self.distance_m) || self.distance_m.0 < MIN_SOURCE_DISTANCE {
            return bad(format!("distance range {:?} m: give {MIN_SOURCE_DISTANCE} ≤ MIN ≤ MAX", self.distance_m));
        }
        if !ordered(self.head_height_m) || !(self.head_margin >= 0.0) {
            return bad(format!(
                "ear height {:?} m / margin {}: give positive values",
                self.head_height_m, self.head_margin
            ));
        }
        Ok(())
    }

    /// A random room, RT60 and head position and yaw (ranges checked by [`Self::validate`]).
    /// A drawn RT60 that the drawn room cannot give is brought to the nearest it can (the
    /// draw's `rt60_s` is the room's own).
    pub fn draw(&self, rng: &mut SplitMix64) -> RoomDraw {
        let uniform = |rng: &mut SplitMix64, (a, b): (f32, f32)| a + (b - a) * rng.unit() as f32;
        let size = [0, 1, 2].map(|k| uniform(rng, (self.size_min[k], self.size_max[k])).clamp(1.0, 100.0));
        let rt60 = uniform(rng, self.rt60_s);
        let room = Room::from_rt60(size, rt60).unwrap_or_else(|_| {
            let probe = Room { size, absorption: [0.0; BANDS] };
            let alpha = 1.0 - (-EYRING * probe.volume() / (probe.surface() * rt60.max(1e-3))).exp();
            let absorption = ABSORPTION_PROFILE.map(|p| (alpha * p).clamp(0.001, MAX_ABSORPTION));
            Room { size, absorption }
        });
        let rt60_s = if Room::from_rt60(size, rt60).is_ok() { rt60 } else { room.rt60()[3] };
        let m = self.head_margin;
        let inside = |rng: &mut SplitMix64, k: usize, (a, b): (f32, f32)| {
            uniform(rng, (a, b)).clamp(m.min(size[k] / 2.0), (size[k] - m).max(size[k] / 2.0))
        };
        let x = inside(rng, 0, (m, size[0] - m));
        let y = inside(rng, 1, (m, size[1] - m));
        let z = inside(rng, 2, self.head_height_m);
        let yaw_deg = uniform(rng, (-180.0, 180.0));
        RoomDraw { room, rt60_s, head: [x, y, z], yaw_deg }
    }

    /// A source in head-frame direction `dir` from the drawn head: at a distance drawn from
    /// `distance_m`, brought nearer where the room ends sooner along that direction.
    pub fn place(&self, draw: &RoomDraw, dir: Direction, rng: &mut SplitMix64) -> Placement {
        let (lo, hi) = self.distance_m;
        let want = lo + (hi - lo) * rng.unit() as f32;
        let unit = Placement::towards(draw.head, draw.yaw_deg, dir, 1.0);
        let v = sub(unit.source, draw.head);
        // The farthest distance along v that stays SOURCE_WALL_MARGIN inside.
        let mut reach = f32::INFINITY;
        for k in 0..3 {
            if v[k] > 1e-6 {
                reach = reach.min((draw.room.size[k] - SOURCE_WALL_MARGIN - draw.head[k]) / v[k]);
            } else if v[k] < -1e-6 {
                reach = reach.min((SOURCE_WALL_MARGIN - draw.head[k]) / v[k]);
            }
        }
        let distance = want.min(reach * 0.999).max(MIN_SOURCE_DISTANCE);
        Placement::towards(draw.head, draw.yaw_deg, dir, distance)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn kemar_like() -> HrirSet {
        crate::data::synth::tests::toy_hrtf()
    }

    #[test]
    fn band_weights_sum_to_one_and_split_the_octaves() {
        for hz in [0.0f32, 20.0, 100.0, 125.0, 177.0, 300.0, 707.0, 1000.0, 2828.0, 5000.0, 11313.0, 15999.0] {
            let w = band_weights(hz);
            assert!(w.iter().all(|v| *v >= 0.0), "{hz}: {w:?}");
            assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{hz}: {w:?}");
        }
        for (b, c) in BAND_CENTRES_HZ.iter().enumerate() {
            assert!((band_weights(*c)[b] - 1.0).abs() < 1e-6, "the centre of band {b} is in band {b} alone");
        }
        // Half-way at a crossover.
        let w = band_weights(1000.0 * std::f32::consts::SQRT_2);
        assert!((w[3] - 0.5).abs() < 1e-4 && (w[4] - 0.5).abs() < 1e-4, "{w:?}");
    }

    #[test]
    fn images_of_order_one_are_the_six_mirrors() {
        let room = Room::new([4.0, 5.0, 3.0], [0.2; BANDS]).unwrap();
        let (s, m) = ([1.0, 2.0, 1.5], [2.5, 3.0, 1.6]);
        let mut got: Vec<[i32; 3]> = images(&room, s, m, 100.0, 1)
            .iter()
            .filter(|i| i.order == 1)
            .map(|i| i.position.map(|v| (v * 1000.0).round() as i32))
            .collect();
        got.sort();
        let mut want = vec![
            [-1000, 2000, 1500],
            [7000, 2000, 1500],
            [1000, -2000, 1500],
            [1000, 8000, 1500],
            [1000, 2000, -1500],
            [1000, 2000, 4500],
        ];
        want.sort();
        assert_eq!(got, want);
        // Count of images up to order N in 3-D: Σ_{k≤N} (4k² + 2) for k ≥ 1, plus the source.
        let n3 = images(&room, s, m, 1e4, 3).len();
        assert_eq!(n3, 1 + 6 + 18 + 38, "images of order ≤ 3");
    }

    #[test]
    fn rt60_round_trip_and_bad_rooms() {
        let room = Room::from_rt60([7.0, 5.5, 3.0], 0.4).unwrap();
        let t = room.rt60();
        assert!((t[2] - 0.4).abs() < 1e-4 && (t[3] - 0.4).abs() < 1e-4, "{t:?}");
        assert!(t[0] > t[3] && t[7] < t[3], "low bands ring longer: {t:?}");
        let e = Room::from_rt60([12.0, 10.0, 4.0], 0.05).unwrap_err();
        assert!(e.to_string().contains("shortest this room can give"), "{e}");
        assert!(matches!(Room::from_rt60([0.5, 4.0, 3.0], 0.4), Err(RoomError::Size { .. })));
        let p = Placement { head: [0.3, 2.0, 1.5], yaw_deg: 0.0, source: [3.0, 2.0, 1.5] };
        let e = p.check(&room, 0.5).unwrap_err();
        assert!(e.to_string().contains("head") && e.to_string().contains("0.30 m"), "{e}");
        let p = Placement { head: [3.0, 2.0, 1.5], yaw_deg: 0.0, source: [9.0, 2.0, 1.5] };
        assert!(p.check(&room, 0.5).unwrap_err().to_string().contains("source"));
    }

    #[test]
    fn placement_directions_follow_the_yaw() {
        let head = [3.0, 3.0, 1.5];
        for yaw in [-135.0f32, -30.0, 0.0, 45.0, 90.0, 170.0] {
            for (az, el) in [(0.0f32, 0.0f32), (90.0, 0.0), (-120.0, 30.0), (180.0, -20.0)] {
                let p = Placement::towards(head, yaw, Direction::new(az, el), 1.5);
                let d = p.direction().unwrap();
                assert!(d.angle_to(Direction::new(az, el)) < 0.01, "yaw {yaw}: {d:?}");
                assert!((p.distance() - 1.5).abs() < 1e-4);
            }
        }
        // Facing +x (yaw 90): a source in front lies at larger x.
        let p = Placement::towards(head, 90.0, Direction::new(0.0, 0.0), 1.0);
        assert!((p.source[0] - 4.0).abs() < 1e-5 && (p.source[1] - 3.0).abs() < 1e-5, "{:?}", p.source);
    }

    #[test]
    fn the_direct_path_arrives_unchanged_at_sample_zero() {
        let hrtf = kemar_like();
        let cfg = BrirConfig { tail: false, ..BrirConfig::default() };
        let r = RoomRenderer::new(&hrtf, cfg, 1).unwrap();
        let room = Room::from_rt60([8.0, 7.0, 3.5], 0.3).unwrap();
        let dir = hrtf.directions()[40];
        let place = Placement::towards([4.0, 3.0, 1.6], 20.0, dir, 2.0);
        let brir = r.render(&hrtf, &room, &place, 0.5, 7, &mut r.scratch()).unwrap();
        let (l, _) = hrtf.pair(40).unwrap();
        // The first reflection arrives later than the HRIR is long (toy: 16 taps, 0.5 ms).
        let first = images(&room, place.source, place.head, 100.0, 1)
            .iter()
            .filter(|i| i.order == 1)
            .map(|i| i.distance)
            .fold(f32::INFINITY, f32::min);
        let gap = ((first - 2.0) / SPEED_OF_SOUND * 32000.0) as usize;
        assert!(gap > l.len());
        for (i, v) in l.iter().enumerate() {
            assert!((brir.left[i] - v).abs() < 1e-4, "tap {i}: {} vs {v}", brir.left[i]);
        }
        assert!(brir.direct.angle_to(dir) < 0.01);
    }

    #[test]
    fn the_tail_decays_at_the_rooms_rt60() {
        let hrtf = kemar_like();
        let r = RoomRenderer::new(&hrtf, BrirConfig::default(), 3).unwrap();
        for (size, rt60) in [([5.0f32, 4.0, 2.8], 0.3f32), ([10.0, 8.0, 3.5], 0.7)] {
            let room = Room::from_rt60(size, rt60).unwrap();
            let place = Placement::towards([2.0, 1.8, 1.4], 10.0, Direction::new(30.0, 0.0), 2.0);
            let brir = r.render(&hrtf, &room, &place, 0.5, 11, &mut r.scratch()).unwrap();
            for ear in [&brir.left, &brir.right] {
                let mid = band_filter(ear, 3, 32000.0);
                let t30 = schroeder_rt60(&mid, 32000.0, -5.0, -35.0).unwrap();
                assert!((t30 - rt60).abs() < 0.1 * rt60, "{size:?} RT60 {rt60}: T30 {t30}");
            }
            assert!(brir.left.iter().chain(&brir.right).all(|v| v.is_finite()));
        }
    }

    #[test]
    fn the_tail_has_no_dips_at_the_band_crossovers() {
        // A flat HRIR set and equal absorption: the tail's long-term spectrum, averaged over
        // renders, must be as high at each crossover as around it (the band noises are
        // independent, so they must add in power; adding in amplitude dips 3 dB there).
        let hrtf = kemar_like();
        let r = RoomRenderer::new(&hrtf, BrirConfig::default(), 2).unwrap();
        let room = Room::new([9.0, 7.0, 3.0], [0.2; BANDS]).unwrap();
        let place = Placement::towards([3.0, 3.0, 1.5], 0.0, Direction::new(0.0, 0.0), 1.5);
        let n = 1 << 15;
        let fwd = RealFftPlanner::<f32>::new().plan_fft_forward(n);
        let mut psd = vec![0.0f64; n / 2 + 1];
        for seed in 0..24 {
            let b = r.render(&hrtf, &room, &place, 0.5, seed, &mut r.scratch()).unwrap();
            for ear in [&b.left, &b.right] {
                let tail = &ear[b.tail_start..];
                let mut t = fwd.make_input_vec();
                let k = tail.len().min(n);
                t[..k].copy_from_slice(&tail[..k]);
                let mut s = fwd.make_output_vec();
                fwd.process(&mut t, &mut s).unwrap();
                for (p, c) in psd.iter_mut().zip(&s) {
                    *p += f64::from(c.norm_sqr());
                }
            }
        }
        let power = |lo: f32, hi: f32| -> f64 {
            let hz = |i: usize| i as f32 * 32000.0 / n as f32;
            let v: Vec<f64> = (0..psd.len()).filter(|&i| (lo..hi).contains(&hz(i))).map(|i| psd[i]).collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        for k in 1..7 {
            let edge = BAND_CENTRES_HZ[k] * std::f32::consts::SQRT_2;
            let at = power(edge * 0.95, edge * 1.05);
            let around = 0.5 * (power(edge * 0.75, edge * 0.85) + power(edge * 1.2, edge * 1.35));
            let db = 10.0 * (at / around).log10();
            assert!(db.abs() < 1.0, "crossover at {edge} Hz: {db:.2} dB against its neighbours");
        }
    }

    #[test]
    fn the_tail_is_diffuse_between_the_ears() {
        let hrtf = kemar_like();
        let r = RoomRenderer::new(&hrtf, BrirConfig::default(), 5).unwrap();
        let room = Room::from_rt60([9.0, 7.0, 3.0], 0.8).unwrap();
        let place = Placement::towards([3.0, 3.0, 1.5], 0.0, Direction::new(0.0, 0.0), 1.5);
        let b = r.render(&hrtf, &room, &place, 0.5, 1, &mut r.scratch()).unwrap();
        let corr = |band: usize| {
            let l = band_filter(&b.left, band, 32000.0);
            let rr = band_filter(&b.right, band, 32000.0);
            let s = b.tail_start + 3200..b.tail_start + 9600;
            let (mut lr, mut ll, mut r2) = (0.0f64, 0.0f64, 0.0f64);
            for i in s {
                lr += f64::from(l[i] * rr[i]);
                ll += f64::from(l[i] * l[i]);
                r2 += f64::from(rr[i] * rr[i]);
            }
            lr / (ll * r2).sqrt()
        };
        assert!(corr(0) > 0.8, "coherent at 125 Hz: {}", corr(0));
        assert!(corr(5).abs() < 0.2, "independent at 4 kHz: {}", corr(5));
    }

    #[test]
    fn random_rooms_stay_in_their_ranges() {
        let ranges = RoomRanges::default();
        let mut rng = SplitMix64(9);
        ranges.validate().unwrap();
        for _ in 0..200 {
            let d = ranges.draw(&mut rng);
            for k in 0..3 {
                assert!((ranges.size_min[k]..=ranges.size_max[k]).contains(&d.room.size[k]));
            }
            assert!(d.room.wall_distance(d.head) >= 0.5 - 1e-5);
            assert!((0.2..=0.8).contains(&d.rt60_s));
            let dir = Direction::new(rng.unit() as f32 * 360.0 - 180.0, rng.unit() as f32 * 130.0 - 40.0);
            let p = ranges.place(&d, dir, &mut rng);
            p.check(&d.room, 0.5).unwrap();
            assert!(p.distance() <= 3.0 + 1e-4);
            assert!(p.direction().unwrap().angle_to(dir) < 0.05);
        }
    }
}

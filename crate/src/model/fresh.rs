//! Fresh training data every step: 60-s Binaural Set files rendered on the fly from the
//! corpus and the HRTF set, cut into 5-s sequences, never the same twice.
//!
//! A fixed training set of 224 files holds 224 × 12 (clip, direction) pairs, about four per
//! HRTF direction, seen again every epoch. Here every file is new: file `n` of the stream is
//! [`Planner::plan`]`(Train, n)` (the planner's decks deal every (clip, direction) pair of a
//! class before any repeats) rendered with [`render_parts`], the code path that writes the
//! materialized files, and then varied per file:
//! - **background**: clean with probability `clean_fraction`, else a random train-split
//!   background segment at an SNR drawn uniformly from `snr_db` (the `biseld synth` SNR
//!   definition, exact after the colour EQ below);
//! - **colour** (`eq_db` > 0): each event's dry sound gets a random smooth EQ of up to
//!   ±`eq_db` (a 256-tap linear-phase FIR, three cosines over log frequency), so that a
//!   source's own spectrum cannot be read as a direction's. The same filter on both ears
//!   leaves the interaural transfer as it was (the band-level ITD and ILD maps move only as
//!   much as a source's own colour moves them: see the test);
//! - **pitch** (`pitch_semitones` > 0): each event's clip is played up to that many
//!   semitones higher or lower and shorter or longer by the same ratio (resampled before the
//!   HRTF, so the direction's cues are untouched; its active frames follow the new timing);
//! - **mirror** (`mirror`): with probability ½ the ears are swapped and the azimuths negated
//!   (exact for a left–right symmetric HRTF set such as MIT KEMAR);
//! - **shift** (`shift_fraction`): with that probability the file is rotated by a random
//!   multiple of 100 ms, so sequences start inside a slot and hold the end of one event and the
//!   start of the next (two classes), as a live input does. Otherwise sequences are the
//!   12 slots, the layout of the validation and test files.
//!
//! Each file gives exactly 12 sequences of 250 frames; a block of `files_per_block` files is
//! shuffled by a keyed permutation. Sequence `k` of the run is position `k mod B` of block
//! `k div B` (B = 12 · files_per_block), so the batch of optimizer step `s` (sequences
//! `s·batch … s·batch + batch − 1`) depends on (seed, s) alone: a resumed run draws the same
//! data, on any machine and in any thread.
//!
//! [`FreshBatches`] computes batches on demand; [`super::batch::Prefetch`] (native only) runs
//! it in a thread of its own, ahead of the trainer, and measures how long the trainer waited.

use std::sync::Arc;

use realfft::RealFftPlanner;
use serde::{Deserialize, Serialize};

use super::batch::{sequences, BatchSource, DataError, Sequence};
use super::Standardization;
use crate::data::corpus::{CorpusIndex, EVENT_SAMPLES};
use crate::data::render::Convolver;
use crate::data::room::{BrirConfig, RoomRanges, RoomRenderer};
use crate::data::synth::{
    measure_snr, permute, render_parts_in, ClipSource, DirectionSet, FilePlan, Planner, SplitCounts, SynthConfig,
    SynthSplit, FILE_SAMPLES, FRAME_SAMPLES, MAX_RECORDED_WEIGHT, SLOTS,
};
use crate::features::btff::{Btff, BtffConfig};
use crate::hrtf::HrirSet;
use crate::rng::{self, SplitMix64};

/// Feature frames per training sequence (5 s).
pub const WINDOW: usize = 250;
/// Sequences per file: its 12 slots (or 12 windows of a rotated file).
pub const SEQUENCES_PER_FILE: usize = SLOTS;
/// Taps of the colour EQ filter (linear phase: a delay of half of it, 4 ms at 32 kHz).
pub const EQ_TAPS: usize = 256;
/// The share of fresh files rendered in a room, for new runs (docs/MODEL.md, "Rooms").
pub const DEFAULT_ROOM_FRACTION: f32 = 0.5;
/// Head variations made for new runs, and the share of files rendered through one.
pub const DEFAULT_HEAD_VARIANTS: usize = 32;
pub const DEFAULT_HEAD_FRACTION: f32 = 0.5;
/// The ranges of the head variations: ITD scale ±10 %, pinna scale ±15 %, ear EQ ±3 dB.
pub const HEAD_ITD_RANGE: f32 = 0.10;
pub const HEAD_PINNA_RANGE: f32 = 0.15;
pub const HEAD_EAR_EQ_DB: f32 = 3.0;

/// How fresh training data are drawn (stored in the run's configuration).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FreshConfig {
    /// Seed of the file stream (plans, SNRs, shifts, mirrors, EQs, block shuffles).
    pub seed: u64,
    /// Directions the events are rendered at (`all`: every HRTF direction from −40° to +90°).
    pub directions: DirectionSet,
    /// Per-event gain drawn uniformly from ±this, dB.
    pub gain_db: f32,
    /// SNR range of the background, dB (uniform).
    pub snr_db: (f32, f32),
    /// Probability that a file has no background.
    pub clean_fraction: f32,
    /// Probability that a file is rotated by a random multiple of 100 ms (see module docs).
    pub shift_fraction: f32,
    /// Colour EQ: the largest gain of an event's random smooth EQ, dB (0: off).
    pub eq_db: f32,
    /// Left–right mirror of half of the files.
    pub mirror: bool,
    /// Files rendered and shuffled together.
    pub files_per_block: usize,
    /// Probability that a file is rendered in a random shoebox room (`rooms`); 0 in
    /// configurations written before rooms existed, so they resume unchanged.
    #[serde(default)]
    pub room_fraction: f32,
    /// The rooms drawn for `room_fraction` of the files.
    #[serde(default)]
    pub rooms: RoomRanges,
    /// Variations of the HRTF set made at the start (head size, pinna size, ear EQ:
    /// [`crate::hrtf::vary`]); 0 in configurations written before they existed.
    #[serde(default)]
    pub head_variants: usize,
    /// Probability that a file is rendered through one of the variations (else the set itself).
    #[serde(default)]
    pub head_fraction: f32,
    /// Times each recorded clip is dealt in a class's deck (generated clips: once); 1 in
    /// configurations written before the weight existed.
    #[serde(default = "crate::data::synth::one")]
    pub recorded_weight: usize,
    /// Pitch augmentation: each event's clip is played up to this many semitones higher or
    /// lower, and shorter or longer by the same ratio (uniform in semitones, the rate on a
    /// 400-Hz grid; [`crate::data::synth::play_at`]); 0 (off) in configurations written
    /// before it existed.
    #[serde(default)]
    pub pitch_semitones: f32,
}

/// The largest `pitch_semitones`: half an octave.
pub const MAX_PITCH_SEMITONES: f32 = 6.0;

/// The playback rate of a pitch draw `u` (uniform in [0, 1)) within ±`semitones`: on a
/// 400-Hz grid, `None` where it rounds to 32 kHz (the clip as it is).
pub fn pitch_rate(semitones: f32, u: f64) -> Option<u32> {
    let s = (2.0 * u - 1.0) * f64::from(semitones);
    let rate = (f64::from(crate::SAMPLE_RATE) * (s / 12.0).exp2() / 400.0).round() as u32 * 400;
    (rate != crate::SAMPLE_RATE).then_some(rate)
}

impl Default for FreshConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            directions: DirectionSet::All,
            gain_db: 10.0,
            snr_db: (0.0, 30.0),
            clean_fraction: 0.3,
            shift_fraction: 0.5,
            eq_db: 6.0,
            mirror: true,
            files_per_block: 8,
            room_fraction: DEFAULT_ROOM_FRACTION,
            rooms: RoomRanges::default(),
            head_variants: DEFAULT_HEAD_VARIANTS,
            head_fraction: DEFAULT_HEAD_FRACTION,
            recorded_weight: 1,
            pitch_semitones: 0.0,
        }
    }
}

impl FreshConfig {
    pub fn validate(&self) -> Result<(), DataError> {
        let bad = |m: String| Err(DataError::Config(m));
        let (lo, hi) = self.snr_db;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi && (-40.0..=100.0).contains(&lo) && hi <= 100.0) {
            return bad(format!("SNR range {lo} … {hi} dB: give -40 ≤ MIN ≤ MAX ≤ 100"));
        }
        for (name, p) in [
            ("clean fraction", self.clean_fraction),
            ("shift fraction", self.shift_fraction),
            ("room fraction", self.room_fraction),
            ("head fraction", self.head_fraction),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return bad(format!("{name} {p}: give a probability from 0 to 1"));
            }
        }
        if !(0.0..=24.0).contains(&self.eq_db) {
            return bad(format!("colour EQ ±{} dB: give 0 … 24 dB", self.eq_db));
        }
        if !(0.0..=MAX_PITCH_SEMITONES).contains(&self.pitch_semitones) {
            return bad(format!("pitch ±{} semitones: give 0 … {MAX_PITCH_SEMITONES}", self.pitch_semitones));
        }
        if self.files_per_block == 0 || self.files_per_block > 64 {
            return bad(format!("{} files per block: give 1 … 64", self.files_per_block));
        }
        self.rooms.validate().map_err(|e| DataError::Config(e.to_string()))?;
        if !(1..=MAX_RECORDED_WEIGHT).contains(&self.recorded_weight) {
            return bad(format!("recorded weight {}: give 1 … {MAX_RECORDED_WEIGHT}", self.recorded_weight));
        }
        if self.head_variants > 256 || (self.head_fraction > 0.0 && self.head_variants == 0) {
            return bad(format!(
                "{} head variations for a head fraction of {}: give 1 … 256 variations when the fraction is above 0",
                self.head_variants, self.head_fraction
            ));
        }
        Ok(())
    }

    /// Sequences per shuffled block.
    pub fn block_len(&self) -> usize {
        SEQUENCES_PER_FILE * self.files_per_block
    }
}

/// The domain constant of this module's keys (`rng::key`).
const KEY_DOMAIN: u64 = 0x4652_4553_4831;

/// A key from several words (seed, file, purpose).
fn key(words: &[u64]) -> u64 {
    rng::key(KEY_DOMAIN, words)
}

/// What was drawn for one file besides its plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FileDraw {
    /// Background SNR, dB; `None`: clean.
    pub snr_db: Option<f32>,
    /// Rotation in 100-ms label frames (0: slot-aligned).
    pub shift_frames: usize,
    pub mirrored: bool,
    /// Seed of the per-slot colour EQs (unused when `eq_db` is 0).
    pub eq_seed: u64,
    /// The head variation the file is rendered through (`None`: the HRTF set itself).
    pub head: Option<usize>,
}

/// The fresh-data generator: corpus, HRTF set and clips in memory; pure and shareable.
pub struct FreshData {
    cfg: FreshConfig,
    corpus: Arc<CorpusIndex>,
    hrtf: Arc<HrirSet>,
    clips: Arc<dyn ClipSource + Send + Sync>,
    planner: Planner,
    btff: BtffConfig,
    /// The room renderer, when `room_fraction` > 0.
    rooms: Option<RoomRenderer>,
    /// The head variations (`head_variants` of them).
    heads: Vec<HrirSet>,
}

impl std::fmt::Debug for FreshData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FreshData").field("cfg", &self.cfg).field("btff", &self.btff).finish_non_exhaustive()
    }
}

impl FreshData {
    /// Checks the setting and prepares the planner over the corpus's train split.
    pub fn new(
        cfg: FreshConfig,
        corpus: Arc<CorpusIndex>,
        hrtf: Arc<HrirSet>,
        clips: Arc<dyn ClipSource + Send + Sync>,
        btff: BtffConfig,
    ) -> Result<Self, DataError> {
        cfg.validate()?;
        let noisy = cfg.clean_fraction < 1.0;
        let synth = SynthConfig {
            seed: cfg.seed,
            // Any value: it only makes the planner choose a background; each file's SNR is drawn here.
            snr_db: noisy.then_some(0.0),
            directions: cfg.directions,
            gain_db: cfg.gain_db,
            counts: SplitCounts { train: 1, ..SplitCounts::none() },
            recorded_weight: cfg.recorded_weight,
            ..SynthConfig::default()
        };
        let planner = Planner::new(&corpus, &hrtf, &synth)?;
        let rooms = if cfg.room_fraction > 0.0 {
            let r = RoomRenderer::new(&hrtf, BrirConfig::default(), cfg.seed)
                .map_err(|e| DataError::Config(e.to_string()))?;
            Some(r)
        } else {
            None
        };
        let heads = crate::hrtf::vary::variations(
            &hrtf,
            cfg.head_variants,
            cfg.seed,
            HEAD_ITD_RANGE,
            HEAD_PINNA_RANGE,
            HEAD_EAR_EQ_DB,
        )
        .map_err(|e| DataError::Config(format!("head variations: {e}")))?
        .into_iter()
        .map(|(_, set)| set)
        .collect();
        Ok(Self { cfg, corpus, hrtf, clips, planner, btff, rooms, heads })
    }

    pub fn config(&self) -> &FreshConfig {
        &self.cfg
    }

    /// HRTF directions the events are drawn from.
    pub fn directions(&self) -> usize {
        self.planner.directions(SynthSplit::Train).len()
    }

    /// The plan and draws of file `n` of the stream.
    pub fn draw(&self, n: u64) -> (FilePlan, FileDraw) {
        let mut plan = self.planner.plan(SynthSplit::Train, n);
        let mut rng = SplitMix64(key(&[self.cfg.seed, n, 0x4452_4157]));
        let clean = rng.unit() < f64::from(self.cfg.clean_fraction);
        let (lo, hi) = self.cfg.snr_db;
        let snr = (lo + (hi - lo) * rng.unit() as f32).clamp(lo, hi);
        // Every draw is made whatever the setting, so one setting changes nothing else.
        let shifted = rng.unit() < f64::from(self.cfg.shift_fraction);
        let per = crate::data::synth::FILE_FRAMES / SLOTS; // label frames per slot (50)
        let shift = 1 + (rng.next_u64() % (per as u64 - 1)) as usize;
        let shift_frames = if shifted { shift } else { 0 };
        let coin = rng.next_u64() >> 63 == 1;
        let mirrored = self.cfg.mirror && coin;
        let eq_seed = rng.next_u64();
        plan.snr_db = (!clean && plan.background.is_some()).then_some(snr);
        if plan.snr_db.is_none() {
            plan.background = None;
        }
        let snr_db = plan.snr_db;
        // Rooms draw from a generator of their own, so the draws above are those of runs
        // that had no rooms.
        let mut room_rng = SplitMix64(key(&[self.cfg.seed, n, 0x524f_4f4d]));
        if room_rng.unit() < f64::from(self.cfg.room_fraction) {
            plan.room = Some(self.planner.room_plan(&plan, &self.cfg.rooms, &mut room_rng));
        }
        let mut head_rng = SplitMix64(key(&[self.cfg.seed, n, 0x4845_4144]));
        let varied = head_rng.unit() < f64::from(self.cfg.head_fraction) && !self.heads.is_empty();
        let head = varied.then(|| head_rng.below(self.heads.len() as u64) as usize);
        if self.cfg.pitch_semitones > 0.0 {
            let mut pitch_rng = SplitMix64(key(&[self.cfg.seed, n, 0x5049_5443]));
            for ev in &mut plan.events {
                ev.rate_hz = pitch_rate(self.cfg.pitch_semitones, pitch_rng.unit());
            }
        }
        (plan, FileDraw { snr_db, shift_frames, mirrored, eq_seed, head })
    }

    /// File `n` of the stream as 12 raw (not standardized) sequences, in time order.
    pub fn file(&self, n: u64, work: &mut Workspace) -> Result<Vec<Sequence>, DataError> {
        let (plan, draw) = self.draw(n);
        let hrtf = draw.head.and_then(|h| self.heads.get(h)).unwrap_or(&self.hrtf);
        let parts =
            render_parts_in(&self.corpus, hrtf, &plan, self.clips.as_ref(), &mut work.conv, self.rooms.as_ref())?;
        let mut events = parts.events;
        if self.cfg.eq_db > 0.0 {
            let mut rng = SplitMix64(draw.eq_seed);
            let mut eq_l = vec![0.0f32; FILE_SAMPLES];
            let mut eq_r = vec![0.0f32; FILE_SAMPLES];
            for slot in 0..SLOTS {
                let fir = work.eq.random_fir(&mut rng, self.cfg.eq_db);
                let spec = work.eq_conv.spectrum(&fir);
                let (a, b) = (slot * EVENT_SAMPLES, (slot + 1) * EVENT_SAMPLES);
                work.eq_conv.convolve_add(&events.left[a..b], &spec, &mut eq_l, a);
                work.eq_conv.convolve_add(&events.right[a..b], &spec, &mut eq_r, a);
            }
            events.left = eq_l;
            events.right = eq_r;
        }
        let mut background = parts.background;
        if let Some(target) = draw.snr_db {
            // The EQ changed the events' power: scale the background again to the drawn SNR.
            if let Some(now) = measure_snr(&events, &background, &parts.active) {
                let g = 10f64.powf((now - f64::from(target)) / 20.0) as f32;
                background.left.iter_mut().chain(background.right.iter_mut()).for_each(|v| *v *= g);
            }
        }
        let (mut left, mut right) = (events.left, events.right);
        if draw.snr_db.is_some() {
            left.iter_mut().zip(&background.left).for_each(|(o, b)| *o += b);
            right.iter_mut().zip(&background.right).for_each(|(o, b)| *o += b);
        }
        // The peak rule of `render_file`, so fresh files have the levels of the written ones.
        let peak = left.iter().chain(&right).fold(0f32, |m, v| m.max(v.abs()));
        if peak > 0.99 {
            let s = 0.99 / peak;
            left.iter_mut().chain(right.iter_mut()).for_each(|v| *v *= s);
        }
        let mut labels = parts.labels;
        if draw.mirrored {
            std::mem::swap(&mut left, &mut right);
            for r in &mut labels {
                *r = crate::data::labels::LabelRow::new(r.frame, r.class, -(r.azimuth as f32), r.elevation as f32);
            }
        }
        if draw.shift_frames > 0 {
            let s = draw.shift_frames * FRAME_SAMPLES;
            left.rotate_left(s);
            right.rotate_left(s);
            let n_frames = crate::data::synth::FILE_FRAMES as u32;
            let shift = draw.shift_frames as u32;
            for r in &mut labels {
                r.frame = (r.frame + n_frames - shift) % n_frames;
            }
            labels.sort();
        }
        let f = work
            .btff(&self.btff)
            .compute(&left, &right)
            .map_err(|e| DataError::Features { file: n, detail: e.to_string() })?;
        let seqs = sequences(f.as_slice(), f.frames(), &labels, WINDOW);
        debug_assert_eq!(seqs.len(), SEQUENCES_PER_FILE);
        debug_assert_eq!(f.frames(), SEQUENCES_PER_FILE * WINDOW);
        debug_assert_eq!(super::config::TIME_POOL * crate::data::synth::FILE_FRAMES, f.frames());
        Ok(seqs)
    }

    /// Block `b`: its files' sequences, standardized with `stats` and shuffled.
    pub fn block(&self, b: u64, stats: &Standardization, work: &mut Workspace) -> Result<Vec<Sequence>, DataError> {
        let per = self.cfg.files_per_block as u64;
        let mut all = Vec::with_capacity(self.cfg.block_len());
        for n in b * per..(b + 1) * per {
            all.extend(self.file(n, work)?);
        }
        for s in &mut all {
            stats.apply(&mut s.features);
        }
        let len = all.len() as u64;
        let k = key(&[self.cfg.seed, b, 0x5348_5546]);
        let mut slots: Vec<Option<Sequence>> = all.into_iter().map(Some).collect();
        Ok((0..len).filter_map(|i| slots[permute(i, len, k) as usize].take()).collect())
    }

    /// Standardization statistics fitted on the first `blocks` blocks (raw features).
    pub fn fit_standardization(&self, blocks: u64, work: &mut Workspace) -> Result<Standardization, DataError> {
        let identity = Standardization::default();
        let mut seqs = Vec::new();
        for b in 0..blocks.max(1) {
            seqs.extend(self.block(b, &identity, work)?);
        }
        Ok(Standardization::fit(seqs.iter().map(|s| (s.features.as_slice(), WINDOW))))
    }
}

/// Per-thread scratch: convolvers, the BTFF extractor, the EQ designer.
pub struct Workspace {
    conv: Convolver,
    eq_conv: Convolver,
    eq: EqDesigner,
    btff: Option<(BtffConfig, Btff)>,
}

impl std::fmt::Debug for Workspace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Workspace").finish_non_exhaustive()
    }
}

impl Default for Workspace {
    fn default() -> Self {
        Self { conv: Convolver::new(1), eq_conv: Convolver::new(EQ_TAPS), eq: EqDesigner::new(), btff: None }
    }
}

impl Workspace {
    /// The extractor for `cfg`, built on first use (and again if another config is asked for).
    fn btff(&mut self, cfg: &BtffConfig) -> &mut Btff {
        if self.btff.as_ref().is_some_and(|(c, _)| c != cfg) {
            self.btff = None;
        }
        &mut self.btff.get_or_insert_with(|| (*cfg, cfg.init())).1
    }
}

/// Designs random smooth EQ filters (linear phase, [`EQ_TAPS`] taps).
pub struct EqDesigner {
    inverse: Arc<dyn realfft::ComplexToReal<f32>>,
    spec: Vec<realfft::num_complex::Complex<f32>>,
    time: Vec<f32>,
}

impl std::fmt::Debug for EqDesigner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EqDesigner").finish_non_exhaustive()
    }
}

impl Default for EqDesigner {
    fn default() -> Self {
        Self::new()
    }
}

impl EqDesigner {
    pub fn new() -> Self {
        let inverse = RealFftPlanner::<f32>::new().plan_fft_inverse(EQ_TAPS);
        let spec = inverse.make_input_vec();
        let time = inverse.make_output_vec();
        Self { inverse, spec, time }
    }

    /// The EQ curve in dB at the filter's `EQ_TAPS/2 + 1` bin frequencies: three cosines
    /// over log frequency (50 Hz … 16 kHz), scaled so its largest magnitude is a random
    /// fraction of `max_db`.
    pub fn random_curve(rng: &mut SplitMix64, max_db: f32) -> Vec<f32> {
        let bins = EQ_TAPS / 2 + 1;
        let terms: Vec<(f64, f64)> =
            (1..=3).map(|k| ((rng.unit() * 2.0 - 1.0) / k as f64, rng.unit() * std::f64::consts::TAU)).collect();
        let peak = f64::from(max_db) * rng.unit();
        let hz_per_bin = f64::from(crate::SAMPLE_RATE) / EQ_TAPS as f64;
        let span = (16_000.0f64 / 50.0).log2();
        let raw: Vec<f64> = (0..bins)
            .map(|i| {
                let u = ((i as f64 * hz_per_bin).max(50.0) / 50.0).log2() / span;
                terms
                    .iter()
                    .enumerate()
                    .map(|(k, (a, p))| a * (std::f64::consts::PI * (k + 1) as f64 * u + p).cos())
                    .sum()
            })
            .collect();
        let m = raw.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-12);
        raw.iter().map(|v| (v / m * peak) as f32).collect()
    }

    /// The linear-phase FIR of a dB curve: zero-phase inverse FFT, centred, Hann-windowed.
    pub fn fir(&mut self, curve_db: &[f32]) -> Vec<f32> {
        for (s, g) in self.spec.iter_mut().zip(curve_db) {
            *s = realfft::num_complex::Complex::new(10f32.powf(g / 20.0) / EQ_TAPS as f32, 0.0);
        }
        // Sizes come from the plan; the DC and Nyquist bins are real.
        let _ = self.inverse.process(&mut self.spec, &mut self.time);
        let n = EQ_TAPS;
        (0..n)
            .map(|i| {
                let w = 0.5 - 0.5 * (std::f32::consts::TAU * i as f32 / n as f32).cos();
                self.time[(i + n / 2) % n] * w
            })
            .collect()
    }

    pub fn random_fir(&mut self, rng: &mut SplitMix64, max_db: f32) -> Vec<f32> {
        let c = Self::random_curve(rng, max_db);
        self.fir(&c)
    }
}

/// Batches of fresh data on demand (see the module docs for the step → data map).
pub struct FreshBatches {
    data: Arc<FreshData>,
    stats: Standardization,
    batch: usize,
    work: Workspace,
    cached: Option<(u64, Vec<Sequence>)>,
}

impl std::fmt::Debug for FreshBatches {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FreshBatches").field("batch", &self.batch).finish_non_exhaustive()
    }
}

impl FreshBatches {
    pub fn new(data: Arc<FreshData>, stats: Standardization, batch: usize) -> Self {
        Self { data, stats, batch: batch.max(1), work: Workspace::default(), cached: None }
    }

    fn sequence(&mut self, k: u64) -> Result<Sequence, DataError> {
        let per = self.data.config().block_len() as u64;
        let (b, i) = (k / per, (k % per) as usize);
        if self.cached.as_ref().is_none_or(|(cb, _)| *cb != b) {
            let block = self.data.block(b, &self.stats, &mut self.work)?;
            self.cached = Some((b, block));
        }
        match &self.cached {
            Some((_, v)) if i < v.len() => Ok(v[i].clone()),
            _ => Err(DataError::Config(format!("block {b} has no sequence {i}"))),
        }
    }
}

impl BatchSource for FreshBatches {
    fn batch(&mut self, step: u64) -> Result<Vec<Sequence>, DataError> {
        let k0 = step * self.batch as u64;
        (k0..k0 + self.batch as u64).map(|k| self.sequence(k)).collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::data::corpus::EVENT_FRAMES;
    use crate::data::synth::tests::{tiny_corpus, toy_hrtf};
    use crate::data::synth::EventPlan;
    use crate::features::btff::ch;
    use crate::model::batch::Prefetch;

    fn data(cfg: FreshConfig) -> Arc<FreshData> {
        let (corpus, clips) = tiny_corpus();
        Arc::new(
            FreshData::new(cfg, Arc::new(corpus), Arc::new(toy_hrtf()), Arc::new(clips), BtffConfig::default())
                .unwrap(),
        )
    }

    fn plain() -> FreshConfig {
        FreshConfig {
            clean_fraction: 1.0,
            shift_fraction: 0.0,
            eq_db: 0.0,
            mirror: false,
            files_per_block: 2,
            room_fraction: 0.0,
            head_variants: 0,
            head_fraction: 0.0,
            ..FreshConfig::default()
        }
    }

    /// The materialized path for the same plan: render_file + BTFF + sequences.
    fn written(d: &FreshData, n: u64) -> Vec<Sequence> {
        let (plan, _) = d.draw(n);
        let mut conv = Convolver::new(16);
        let (audio, labels, _) =
            crate::data::synth::render_file(&d.corpus, &d.hrtf, &plan, d.clips.as_ref(), &mut conv).unwrap();
        let f = BtffConfig::default().init().compute(&audio.left, &audio.right).unwrap();
        sequences(f.as_slice(), f.frames(), &labels, WINDOW)
    }

    #[test]
    fn a_plain_fresh_file_is_the_file_biseld_synth_writes() {
        let d = data(FreshConfig { clean_fraction: 0.0, ..plain() });
        let mut w = Workspace::default();
        for n in [0u64, 5, 1000] {
            let (plan, draw) = d.draw(n);
            assert!(draw.snr_db.is_some() && plan.background.is_some(), "noisy: {draw:?}");
            let fresh = d.file(n, &mut w).unwrap();
            let ref_ = written(&d, n);
            assert_eq!(fresh.len(), 12);
            for (a, b) in fresh.iter().zip(&ref_) {
                assert_eq!(a.targets, b.targets, "file {n}");
                let err = a.features.iter().zip(&b.features).fold(0f32, |m, (x, y)| m.max((x - y).abs()));
                assert!(err < 1e-5, "file {n}: features differ by {err}");
            }
        }
    }

    #[test]
    fn the_same_step_gives_the_same_batch_on_a_fresh_source() {
        let d = data(FreshConfig { files_per_block: 1, ..FreshConfig::default() });
        let stats = Standardization::default();
        let mut a = FreshBatches::new(d.clone(), stats.clone(), 5);
        let mut b = FreshBatches::new(d, stats, 5);
        let a3 = a.batch(3).unwrap();
        let _ = a.batch(4).unwrap();
        assert_eq!(b.batch(3).unwrap(), a3, "a new source (a resumed run) draws the same batch");
        assert_ne!(a.batch(2).unwrap(), a3);
        assert_eq!(a3.len(), 5);
        // Step 3 of batch 5 = sequences 15..20: block 1 (12 per block) positions 3..8.
        let blk = a.data.block(1, &Standardization::default(), &mut Workspace::default()).unwrap();
        assert_eq!(&blk[3..8], &a3[..]);
    }

    #[test]
    fn draws_follow_the_fractions() {
        let d = data(FreshConfig { clean_fraction: 0.25, shift_fraction: 0.5, ..FreshConfig::default() });
        let draws: Vec<FileDraw> = (0..2000).map(|n| d.draw(n).1).collect();
        let clean = draws.iter().filter(|x| x.snr_db.is_none()).count();
        let shifted = draws.iter().filter(|x| x.shift_frames > 0).count();
        let mirrored = draws.iter().filter(|x| x.mirrored).count();
        assert!((400..600).contains(&clean), "{clean} clean");
        assert!((900..1100).contains(&shifted), "{shifted} shifted");
        assert!((900..1100).contains(&mirrored), "{mirrored} mirrored");
        assert!(draws.iter().filter_map(|x| x.snr_db).all(|s| (0.0..=30.0).contains(&s)));
        assert!(draws.iter().all(|x| x.shift_frames < 50));
    }

    #[test]
    fn rooms_and_heads_keep_the_labels_and_draw_nothing_else() {
        let base = data(plain());
        let varied = data(FreshConfig { room_fraction: 1.0, head_variants: 4, head_fraction: 1.0, ..plain() });
        let half = data(FreshConfig { room_fraction: 0.5, head_variants: 4, head_fraction: 0.5, ..plain() });
        let mut w = Workspace::default();
        let (mut rooms, mut heads) = (0, 0);
        for n in 0..40u64 {
            let (p0, d0) = base.draw(n);
            let (p1, d1) = varied.draw(n);
            let (p2, d2) = half.draw(n);
            // The room and head draws come from generators of their own: the rest is unchanged.
            assert_eq!(
                (p0.events.clone(), p0.background, d0.shift_frames, d0.mirrored),
                (p1.events.clone(), p1.background, d1.shift_frames, d1.mirrored)
            );
            assert_eq!(p0.events, p2.events);
            assert!(p0.room.is_none() && d0.head.is_none());
            assert!(p1.room.is_some() && d1.head.is_some_and(|h| h < 4));
            rooms += usize::from(p2.room.is_some());
            heads += usize::from(d2.head.is_some());
        }
        assert!((10..=30).contains(&rooms) && (10..=30).contains(&heads), "{rooms} rooms, {heads} heads of 40");
        for n in [0u64, 7] {
            let a = base.file(n, &mut w).unwrap();
            let b = varied.file(n, &mut w).unwrap();
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x.targets, y.targets, "file {n}: the direct path's labels");
                assert!(y.features.iter().all(|v| v.is_finite()));
                assert_ne!(x.features, y.features, "the room and the head change the features");
            }
        }
    }

    /// Finds a file index whose draw satisfies `want`.
    fn find(d: &FreshData, want: impl Fn(&FileDraw) -> bool) -> u64 {
        (0..1000u64).find(|&n| want(&d.draw(n).1)).unwrap()
    }

    #[test]
    fn a_mirrored_file_swaps_the_ears_and_negates_the_azimuths() {
        let d = data(FreshConfig { mirror: true, ..plain() });
        let n = find(&d, |x| x.mirrored);
        let fresh = d.file(n, &mut Workspace::default()).unwrap();
        let plain_d = data(plain());
        let unmirrored = plain_d.file(n, &mut Workspace::default()).unwrap();
        let plane = WINDOW * crate::features::btff::N_BANDS;
        for (m, u) in fresh.iter().zip(&unmirrored) {
            let mut want = Vec::new();
            super::super::mirror::Mirror::accdoa_into(&u.targets, &mut want);
            assert!(m.targets.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-6));
            for (c, &(src, negate)) in crate::features::btff::MIRROR.iter().enumerate() {
                let (a, b) = (&m.features[c * plane..(c + 1) * plane], &u.features[src * plane..(src + 1) * plane]);
                let errs: Vec<f32> = a.iter().zip(b).map(|(x, y)| (x - if negate { -y } else { *y }).abs()).collect();
                if c == ch::ITD {
                    // An interaural phase at ±π (or of a silent bin) has no sign to flip: the
                    // ITD map may differ there, and only there.
                    // (The tiny corpus's tones leave most bins near silence: 2.2 % differ here.)
                    let off = errs.iter().filter(|&&e| e > 2e-3).count();
                    assert!(off * 20 < errs.len(), "ITD: {off} of {} values differ", errs.len());
                } else {
                    // dB maps: the rounding of the two-ears-in-one FFT, amplified near the floor.
                    let err = errs.iter().fold(0f32, |m, &e| m.max(e));
                    assert!(err < 0.02, "channel {c}: {err}");
                }
            }
        }
    }

    #[test]
    fn a_shifted_file_moves_its_labels_with_its_audio() {
        let d = data(FreshConfig { shift_fraction: 1.0, ..plain() });
        let n = 3;
        let (_, draw) = d.draw(n);
        assert!(draw.shift_frames > 0);
        let shifted = d.file(n, &mut Workspace::default()).unwrap();
        let aligned = data(plain()).file(n, &mut Workspace::default()).unwrap();
        let join = |v: &[Sequence]| -> Vec<f32> { v.iter().flat_map(|s| s.targets.iter().copied()).collect() };
        let (ts, mut ta) = (join(&shifted), join(&aligned));
        ta.rotate_left(draw.shift_frames * crate::pipeline::accdoa::N_OUTPUTS);
        assert_eq!(ts, ta, "targets rotate with the audio");
        // Some sequence now holds two classes (the end of one slot and the start of the next)
        // — the tiny corpus's clips are active in frames 10..30 of 50, so that needs a shift
        // of 21..29 label frames; at least the targets are not slot-aligned any more.
        assert_ne!(ts, join(&aligned));
    }

    #[test]
    fn the_colour_eq_changes_the_spectra_but_not_the_interaural_cues() {
        // Broadband noise from the right: the right ear hears the left ear's signal 8 samples
        // (0.25 ms) later and 6 dB louder. A ±12-dB EQ on both ears must move the spectra
        // and leave ITD and ILD as they were.
        let n = 2 * crate::SAMPLE_RATE as usize;
        let mut rng = SplitMix64(5);
        let l: Vec<f32> = (0..n).map(|_| rng.unit() as f32 - 0.5).collect();
        let r: Vec<f32> = (0..n).map(|i| if i >= 8 { 2.0 * l[i - 8] } else { 0.0 }).collect();
        let curve: Vec<f32> =
            (0..=EQ_TAPS / 2).map(|i| 12.0 * (std::f32::consts::PI * 3.0 * i as f32 / 128.0).cos()).collect();
        let fir = EqDesigner::new().fir(&curve);
        let mut conv = Convolver::new(EQ_TAPS);
        let spec = conv.spectrum(&fir);
        let (mut el, mut er) = (vec![0.0f32; n], vec![0.0f32; n]);
        conv.convolve_add(&l, &spec, &mut el, 0);
        conv.convolve_add(&r, &spec, &mut er, 0);
        let flat = BtffConfig::default().init().compute(&l, &r).unwrap();
        let eq = BtffConfig::default().init().compute(&el, &er).unwrap();
        let frames = flat.frames();
        let plane = frames * crate::features::btff::N_BANDS;
        let mean_diff = |c: usize| {
            // Away from the edges (the filter's 4-ms delay, the STFT's padding).
            let range = c * plane + 10 * crate::features::btff::N_BANDS
                ..c * plane + (frames - 10) * crate::features::btff::N_BANDS;
            let (a, b) = (&eq.as_slice()[range.clone()], &flat.as_slice()[range]);
            a.iter().zip(b).map(|(x, y)| f64::from((x - y).abs())).sum::<f64>() / a.len() as f64
        };
        let (ms, ild) = (mean_diff(ch::MS_L), mean_diff(ch::ILD));
        // ITD below 3 kHz (bands 0..30 of the mel grid), where the 0.25-ms delay's phase does
        // not wrap. Per FFT bin a common filter leaves the cross-spectrum's phase as it is, but a
        // band's ITD weighs its bins by their level, which the EQ tilts, as a source's own colour
        // does: measured 0.020 ms mean change here (of a 0.25-ms ITD); an EQ of one ear alone
        // would add its whole phase response.
        let itd = {
            let c = ch::ITD * plane;
            let (mut sum, mut k) = (0f64, 0usize);
            for t in 10..frames - 10 {
                for b in 0..30 {
                    let i = c + t * crate::features::btff::N_BANDS + b;
                    sum += f64::from((eq.as_slice()[i] - flat.as_slice()[i]).abs());
                    k += 1;
                }
            }
            sum / k as f64
        };
        assert!(ms > 3.0, "the EQ must change the level spectrum: mean |Δ| {ms:.3} dB");
        // Not exactly 0: a frame of the delayed right ear is not exactly the left ear's frame
        // (measured: 0.11 dB against 8.2 dB for the spectrum); an EQ of one ear alone would
        // move the ILD as much as the spectrum.
        assert!(ild < 0.03 * ms, "ILD moved {ild:.4} dB (spectrum {ms:.2} dB)");
        assert!(itd < 0.04, "ITD moved {itd:.5} ms");
    }

    #[test]
    fn eq_filters_are_linear_phase_and_follow_their_curve() {
        let mut rng = SplitMix64(11);
        let curve = EqDesigner::random_curve(&mut rng, 6.0);
        assert!(curve.iter().all(|g| g.abs() <= 6.0 + 1e-4));
        let mut des = EqDesigner::new();
        let h = des.fir(&curve);
        assert_eq!(h.len(), EQ_TAPS);
        // Symmetric around its centre (n/2): linear phase, so both ears are delayed alike.
        for i in 1..EQ_TAPS / 2 {
            assert!((h[EQ_TAPS / 2 + i] - h[EQ_TAPS / 2 - i]).abs() < 1e-6);
        }
        // Its magnitude response follows the curve within 1 dB from 1 to 12 kHz.
        for (bin, want) in curve.iter().enumerate().filter(|(b, _)| (8..=96).contains(b)) {
            let f = bin as f64 / EQ_TAPS as f64;
            let (mut re, mut im) = (0f64, 0f64);
            for (k, &v) in h.iter().enumerate() {
                let ph = std::f64::consts::TAU * f * k as f64;
                re += f64::from(v) * ph.cos();
                im -= f64::from(v) * ph.sin();
            }
            let got = 10.0 * (re * re + im * im).log10();
            assert!((got - f64::from(*want)).abs() < 1.0, "bin {bin}: {got:.2} dB vs {want:.2}");
        }
    }

    #[test]
    fn prefetch_hands_out_the_same_batches_and_restarts_on_a_jump() {
        let d = data(FreshConfig { files_per_block: 1, ..FreshConfig::default() });
        let stats = Standardization::default();
        let mut direct = FreshBatches::new(d.clone(), stats.clone(), 4);
        let dd = d.clone();
        let st = stats.clone();
        let mut pre = Prefetch::new(move || Box::new(FreshBatches::new(dd.clone(), st.clone(), 4)), 2);
        for s in [0u64, 1, 2, 7, 8, 3] {
            assert_eq!(pre.batch(s).unwrap(), direct.batch(s).unwrap(), "step {s}");
        }
    }

    #[test]
    fn the_recorded_weight_reaches_the_stream() {
        // One generated and one recorded train clip per class: weight 3 deals the recorded one
        // in about 3 of 4 events, weight 1 in about half.
        let share = |w: usize| {
            let d = data(FreshConfig { recorded_weight: w, ..plain() });
            let events: Vec<bool> =
                (0..200).flat_map(|i| d.draw(i).0.events).map(|e| !d.corpus.clips[e.clip].synthetic).collect();
            events.iter().filter(|&&r| r).count() as f64 / events.len() as f64
        };
        let (one, three) = (share(1), share(3));
        assert!((one - 0.5).abs() < 0.1 && (three - 0.75).abs() < 0.1, "{one} {three}");
    }

    /// Pitch draws come from a generator of their own: the plans are as without them but for
    /// the rates, which stay within the range on the 400-Hz grid; the labels follow the
    /// played clips.
    #[test]
    fn pitch_draws_change_the_rates_and_nothing_else() {
        let base = data(plain());
        let pitched = data(FreshConfig { pitch_semitones: 2.0, ..plain() });
        let (lo, hi) = (32_000.0 * (-2.0f64 / 12.0).exp2(), 32_000.0 * (2.0f64 / 12.0).exp2());
        let mut rates = Vec::new();
        for n in 0..30u64 {
            let (p0, d0) = base.draw(n);
            let (p1, d1) = pitched.draw(n);
            assert_eq!(d0, d1);
            assert!(p0.events.iter().all(|e| e.rate_hz.is_none()));
            for (a, b) in p0.events.iter().zip(&p1.events) {
                assert_eq!(EventPlan { rate_hz: None, ..b.clone() }, *a);
                let r = b.rate_hz.unwrap_or(32_000);
                assert!(r % 400 == 0 && f64::from(r) >= lo - 200.0 && f64::from(r) <= hi + 200.0, "{r} Hz");
                rates.push(r);
            }
        }
        assert!(rates.iter().any(|&r| r < 30_000) && rates.iter().any(|&r| r > 34_000), "{rates:?}");
        // A file's labels are those of the played clips (the tiny corpus's clips are active in
        // frames 10..30 of 50: faster clips end earlier, slower ones later).
        let mut w = Workspace::default();
        let n = (0..30u64).find(|&n| pitched.draw(n).0.events.iter().any(|e| e.rate_hz.is_some())).unwrap();
        let (plan, _) = pitched.draw(n);
        let mut conv = Convolver::new(16);
        let (_, labels, _) =
            crate::data::synth::render_file(&pitched.corpus, &pitched.hrtf, &plan, pitched.clips.as_ref(), &mut conv)
                .unwrap();
        for e in &plan.events {
            let frames = labels.iter().filter(|r| r.frame as usize / EVENT_FRAMES == e.slot).count();
            let want = 20.0 * 32_000.0 / f64::from(e.rate_hz.unwrap_or(32_000));
            assert!((frames as f64 - want).abs() <= 1.0, "slot {}: {frames} frames, ~{want:.1} wanted", e.slot);
        }
        assert_eq!(pitched.file(n, &mut w).unwrap().len(), 12);
        assert_eq!(pitch_rate(2.0, 0.5), None, "no shift: the clip as it is");
        assert_eq!(pitch_rate(2.0, 1.0), Some(36_000), "+2 semitones: 35,919 Hz on the grid");
        assert_eq!(pitch_rate(2.0, 0.0), Some(28_400));
    }

    #[test]
    fn bad_settings_are_refused() {
        for cfg in [
            FreshConfig { clean_fraction: 1.5, ..FreshConfig::default() },
            FreshConfig { snr_db: (10.0, 0.0), ..FreshConfig::default() },
            FreshConfig { eq_db: -1.0, ..FreshConfig::default() },
            FreshConfig { files_per_block: 0, ..FreshConfig::default() },
            FreshConfig { recorded_weight: 0, ..FreshConfig::default() },
            FreshConfig { recorded_weight: 33, ..FreshConfig::default() },
            FreshConfig { pitch_semitones: -1.0, ..FreshConfig::default() },
            FreshConfig { pitch_semitones: 7.0, ..FreshConfig::default() },
        ] {
            let (corpus, clips) = tiny_corpus();
            let r = FreshData::new(cfg, Arc::new(corpus), Arc::new(toy_hrtf()), Arc::new(clips), BtffConfig::default());
            assert!(matches!(r, Err(DataError::Config(_))), "{r:?}");
        }
    }
}

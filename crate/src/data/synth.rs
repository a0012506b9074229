//! The Binaural Set synthesizer (thesis §4.3.2, docs/CONVENTIONS.md §8): pure mixing logic. The CLI
//! (`biseld synth`) reads the corpus and writes files; a trainer can call the same
//! [`plan_file`] + [`render_file`] to synthesize mixtures on the fly from (corpus, seed).
//!
//! A data file is 60 s at 32 kHz, stereo: 12 slots of 5 s, one event clip per class in a
//! random order, each scaled by a random gain (±10 dB by default) and convolved with the
//! HRIR pair of one direction of the HRTF set. Label rows (docs/CONVENTIONS.md §5) mark the 100-ms frames
//! where the *dry* clip is active (the corpus index's `active`), with the direction of
//! the HRIR pair actually used. Optionally a two-channel background is added at an SNR:
//!
//! **SNR definition.** Over the samples of all 100-ms frames in which at least one event is
//! active, SNR = 10·log10(P_event / P_background), where P is the mean square over both
//! channels (left and right samples pooled) of the binaural event mixture and of the scaled
//! background. The background is scaled to meet the requested SNR exactly.
//!
//! **Which clip and direction.** For each (split, class) the synthesizer deals from a
//! deck of every (clip, direction) pair of that split, shuffled by a keyed permutation; file
//! i takes card i of the deck (the deck is reshuffled with a new key every time it runs
//! out). So with the thesis's 14 clips × 48 directions and 672 training files, every
//! binaural sample is used exactly once, as in the thesis; with more directions or files
//! the pairs stay balanced. Any file can be planned on its own (random access).
//!
//! Randomness comes from SplitMix64 keyed by (seed, split, file, purpose): the same seed
//! gives the same files on every build and machine, independent of crate versions.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::data::corpus::{Background, CorpusIndex, EventClip, Split, EVENT_FRAMES, EVENT_SAMPLES};
use crate::data::labels::LabelRow;
use crate::data::render::Convolver;
use crate::data::room::{Placement, RoomDraw, RoomRanges, RoomRenderer};
use crate::dsp::audio::Stereo;
use crate::geometry::Direction;
use crate::hrtf::HrirSet;
use crate::rng::{self, mix64, SplitMix64};

/// Slots (and classes) per file.
pub const SLOTS: usize = 12;
/// Samples per file: 60 s at 32 kHz.
pub const FILE_SAMPLES: usize = SLOTS * EVENT_SAMPLES;
/// 100-ms label frames per file.
pub const FILE_FRAMES: usize = SLOTS * EVENT_FRAMES;
/// Samples per 100-ms label frame.
pub const FRAME_SAMPLES: usize = EVENT_SAMPLES / EVENT_FRAMES;

/// Errors of synthesis. Each says what is wrong and what to do.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SynthError {
    #[error("the corpus has no {split} clips of class {class} ({name}): every class needs clips in every split; rebuild the corpus (`biseld corpus build`)")]
    NoClips { split: &'static str, class: usize, name: &'static str },
    #[error("the corpus has no {split} backgrounds, but an SNR was asked for: rebuild the corpus with backgrounds or use --snr clean")]
    NoBackgrounds { split: &'static str },
    #[error("no HRTF direction fits the {what} direction set: use an HRTF that covers it or another --directions")]
    NoDirections { what: String },
    #[error("corpus clip {id}: {detail}")]
    BadClip { id: String, detail: String },
    #[error("background {id}: {detail}")]
    BadBackground { id: String, detail: String },
    #[error("invalid synthesis setting: {detail}")]
    Config { detail: String },
}

/// Direction sets (docs/CONVENTIONS.md §8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash)]
#[serde(rename_all = "lowercase")]
pub enum DirectionSet {
    /// The thesis's 48: azimuth every 30° × elevation −30, 0, +30, +60 (nearest HRTF direction).
    Grid48,
    /// The horizontal plane: HRTF directions at elevation 0°.
    Horizontal,
    /// The median plane: HRTF directions at azimuth 0° or 180° (and the poles).
    Median,
    /// Every HRTF direction with elevation in the configured range (−40° … +90°).
    All,
    /// HRTF directions in the elevation range at least `offgrid_min_deg` from every grid48 point.
    Offgrid,
}

impl DirectionSet {
    pub fn name(self) -> &'static str {
        match self {
            DirectionSet::Grid48 => "grid48",
            DirectionSet::Horizontal => "horizontal",
            DirectionSet::Median => "median",
            DirectionSet::All => "all",
            DirectionSet::Offgrid => "offgrid",
        }
    }
}

/// The output splits of a Binaural Set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum SynthSplit {
    Train,
    Valid,
    /// Thesis-comparable test: grid48 directions, test clips.
    Test,
    /// Horizontal plane, test clips.
    TestH,
    /// Median plane, test clips.
    TestV,
    /// Directions off the 48-point grid, test clips.
    TestOffgrid,
    /// grid48 directions, test clips, in random shoebox rooms (`SynthConfig::rooms`).
    TestRoom,
    /// grid48 directions, the recorded test clips only (no procedural sounds, no speech
    /// synthesis); classes with no recorded test clip leave their slot silent.
    TestRecorded,
    /// The validation clips and directions in random shoebox rooms: with `valid`, what a
    /// model trained on rooms is chosen on.
    ValidRoom,
    /// The validation directions with the recorded validation clips only (anechoic): with
    /// `valid` and `valid-room`, what a model meant for recorded sounds is chosen on.
    ValidRecorded,
}

impl SynthSplit {
    pub const ALL: [SynthSplit; 10] = [
        SynthSplit::Train,
        SynthSplit::Valid,
        SynthSplit::Test,
        SynthSplit::TestH,
        SynthSplit::TestV,
        SynthSplit::TestOffgrid,
        SynthSplit::TestRoom,
        SynthSplit::TestRecorded,
        SynthSplit::ValidRoom,
        SynthSplit::ValidRecorded,
    ];

    /// Folder name.
    pub fn name(self) -> &'static str {
        match self {
            SynthSplit::Train => "train",
            SynthSplit::Valid => "valid",
            SynthSplit::Test => "test",
            SynthSplit::TestH => "test-h",
            SynthSplit::TestV => "test-v",
            SynthSplit::TestOffgrid => "test-offgrid",
            SynthSplit::TestRoom => "test-room",
            SynthSplit::TestRecorded => "test-recorded",
            SynthSplit::ValidRoom => "valid-room",
            SynthSplit::ValidRecorded => "valid-recorded",
        }
    }

    /// Which corpus split its clips come from.
    pub fn clip_split(self) -> Split {
        match self {
            SynthSplit::Train => Split::Train,
            SynthSplit::Valid | SynthSplit::ValidRoom | SynthSplit::ValidRecorded => Split::Valid,
            _ => Split::Test,
        }
    }

    /// Whether only the recorded clips (no procedural sounds, no speech synthesis) are dealt;
    /// a class with none leaves its slot silent.
    pub fn recorded_only(self) -> bool {
        matches!(self, SynthSplit::TestRecorded | SynthSplit::ValidRecorded)
    }

    fn key(self) -> u64 {
        self as u64 + 1
    }
}

/// Number of files per split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitCounts {
    pub train: usize,
    pub valid: usize,
    pub test: usize,
    pub test_h: usize,
    pub test_v: usize,
    pub test_offgrid: usize,
    #[serde(default)]
    pub test_room: usize,
    #[serde(default)]
    pub test_recorded: usize,
    #[serde(default)]
    pub valid_room: usize,
    #[serde(default)]
    pub valid_recorded: usize,
}

impl SplitCounts {
    /// `train` training files and the others in the thesis's 14:3:3 ratio:
    /// valid = valid-room = valid-recorded = test = test-offgrid = test-room = test-recorded
    /// = ⌈3·train/14⌉,
    /// test-h = test-v = ⌈3·train/28⌉.
    pub fn from_train(train: usize) -> Self {
        let t = (3 * train).div_ceil(14);
        let h = (3 * train).div_ceil(28);
        Self {
            train,
            valid: t,
            test: t,
            test_h: h,
            test_v: h,
            test_offgrid: t,
            test_room: t,
            test_recorded: t,
            valid_room: t,
            valid_recorded: t,
        }
    }

    /// No files in any split.
    pub fn none() -> Self {
        Self {
            train: 0,
            valid: 0,
            test: 0,
            test_h: 0,
            test_v: 0,
            test_offgrid: 0,
            test_room: 0,
            test_recorded: 0,
            valid_room: 0,
            valid_recorded: 0,
        }
    }

    /// The count of a split, to set it.
    pub fn get_mut(&mut self, s: SynthSplit) -> &mut usize {
        match s {
            SynthSplit::Train => &mut self.train,
            SynthSplit::Valid => &mut self.valid,
            SynthSplit::Test => &mut self.test,
            SynthSplit::TestH => &mut self.test_h,
            SynthSplit::TestV => &mut self.test_v,
            SynthSplit::TestOffgrid => &mut self.test_offgrid,
            SynthSplit::TestRoom => &mut self.test_room,
            SynthSplit::TestRecorded => &mut self.test_recorded,
            SynthSplit::ValidRoom => &mut self.valid_room,
            SynthSplit::ValidRecorded => &mut self.valid_recorded,
        }
    }

    /// The thesis's counts (Table 4.2 clean; Tables 4.3–4.6, five backgrounds, with noise).
    pub fn paper(noisy: bool) -> Self {
        let k = if noisy { 5 } else { 1 };
        Self {
            train: 672 * k,
            valid: 144 * k,
            test: 144 * k,
            test_h: 36 * k,
            test_v: 12 * k,
            test_offgrid: 144 * k,
            test_room: 144 * k,
            test_recorded: 144 * k,
            valid_room: 144 * k,
            valid_recorded: 144 * k,
        }
    }

    pub fn get(&self, s: SynthSplit) -> usize {
        match s {
            SynthSplit::Train => self.train,
            SynthSplit::Valid => self.valid,
            SynthSplit::Test => self.test,
            SynthSplit::TestH => self.test_h,
            SynthSplit::TestV => self.test_v,
            SynthSplit::TestOffgrid => self.test_offgrid,
            SynthSplit::TestRoom => self.test_room,
            SynthSplit::TestRecorded => self.test_recorded,
            SynthSplit::ValidRoom => self.valid_room,
            SynthSplit::ValidRecorded => self.valid_recorded,
        }
    }

    pub fn total(&self) -> usize {
        SynthSplit::ALL.iter().map(|s| self.get(*s)).sum()
    }
}

/// Default number of training files: 224 (3.7 h of audio), so valid = test = 48 and
/// test-h = test-v = 24; 416 files in all (≈ 6.4 GB of float32 WAV).
pub const DEFAULT_TRAIN_FILES: usize = 224;

/// The synthesis stage's configuration (stored in `meta.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthConfig {
    pub seed: u64,
    /// Background SNR in dB (see the module docs for the definition); `None`: clean.
    pub snr_db: Option<f32>,
    /// Directions of the train and valid splits (the test splits have fixed sets).
    pub directions: DirectionSet,
    /// Elevation range of `all` and `offgrid`, degrees (docs/CONVENTIONS.md §8: −40 … +90).
    pub elevation_range: (f32, f32),
    /// Off-grid test: minimum great-circle distance from every grid48 point, degrees.
    pub offgrid_min_deg: f32,
    /// Per-event gain drawn uniformly from ±this, dB.
    pub gain_db: f32,
    pub counts: SplitCounts,
    /// The rooms of the `test-room` and `valid-room` splits.
    #[serde(default)]
    pub rooms: RoomRanges,
    /// Times each recorded (not generated) clip is dealt in the train split's decks; 1 (the
    /// default) deals every clip once, so a class's recorded and generated clips weigh alike.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub recorded_weight: usize,
}

/// Serde's default of a weight that configurations written before it lack.
pub(crate) fn one() -> usize {
    1
}

fn is_one(w: &usize) -> bool {
    *w == 1
}

/// The largest `recorded_weight`.
pub const MAX_RECORDED_WEIGHT: usize = 32;

impl Default for SynthConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            snr_db: None,
            directions: DirectionSet::All,
            elevation_range: (-40.0, 90.0),
            offgrid_min_deg: 10.0,
            gain_db: 10.0,
            counts: SplitCounts::from_train(DEFAULT_TRAIN_FILES),
            rooms: RoomRanges::default(),
            recorded_weight: 1,
        }
    }
}

impl SynthConfig {
    /// Checks values that would make synthesis meaningless.
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |detail: String| Err(SynthError::Config { detail });
        if let Some(s) = self.snr_db {
            if !s.is_finite() || !(-40.0..=100.0).contains(&s) {
                return bad(format!("SNR {s} dB: give a value between -40 and 100 dB, or `clean`"));
            }
        }
        if !self.gain_db.is_finite() || !(0.0..=40.0).contains(&self.gain_db) {
            return bad(format!("gain range ±{} dB: give 0 … 40 dB", self.gain_db));
        }
        let (lo, hi) = self.elevation_range;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= -90.0 && hi <= 90.0) {
            return bad(format!("elevation range {lo} … {hi}: give -90 ≤ low ≤ high ≤ 90"));
        }
        if !self.offgrid_min_deg.is_finite() || self.offgrid_min_deg < 0.0 {
            return bad(format!("off-grid distance {}: give a non-negative angle", self.offgrid_min_deg));
        }
        self.rooms.validate().map_err(|e| SynthError::Config { detail: e.to_string() })?;
        if !(1..=MAX_RECORDED_WEIGHT).contains(&self.recorded_weight) {
            return bad(format!("recorded weight {}: give 1 … {MAX_RECORDED_WEIGHT}", self.recorded_weight));
        }
        Ok(())
    }

    /// The direction set of a split.
    pub fn direction_set(&self, split: SynthSplit) -> DirectionSet {
        match split {
            SynthSplit::Train | SynthSplit::Valid | SynthSplit::ValidRoom | SynthSplit::ValidRecorded => {
                self.directions
            }
            SynthSplit::Test => DirectionSet::Grid48,
            SynthSplit::TestH => DirectionSet::Horizontal,
            SynthSplit::TestV => DirectionSet::Median,
            SynthSplit::TestOffgrid => DirectionSet::Offgrid,
            SynthSplit::TestRoom | SynthSplit::TestRecorded => DirectionSet::Grid48,
        }
    }
}

/// The thesis's 48 nominal directions (azimuth every 30°, elevation −30, 0, 30, 60).
pub fn grid48() -> Vec<Direction> {
    let mut v = Vec::with_capacity(48);
    for el in [-30.0, 0.0, 30.0, 60.0] {
        for k in 0..12 {
            v.push(Direction::new(-150.0 + 30.0 * k as f32, el));
        }
    }
    v
}

/// Indices of the HRTF directions of a direction set (sorted, unique).
pub fn directions_of(set: &HrirSet, which: DirectionSet, cfg: &SynthConfig) -> Result<Vec<usize>, SynthError> {
    let (lo, hi) = cfg.elevation_range;
    let near = |a: f32, b: f32| (a - b).abs() < 0.5;
    let mut idx: Vec<usize> = match which {
        DirectionSet::Grid48 => grid48().into_iter().map(|d| set.nearest(d)).collect(),
        DirectionSet::Horizontal => set.select(|d| near(d.elevation, 0.0)),
        DirectionSet::Median => {
            set.select(|d| near(d.azimuth, 0.0) || near(d.azimuth, 180.0) || d.elevation.abs() > 89.5)
        }
        DirectionSet::All => set.select(|d| d.elevation >= lo - 1e-3 && d.elevation <= hi + 1e-3),
        DirectionSet::Offgrid => {
            let grid = grid48();
            set.select(|d| {
                d.elevation >= lo - 1e-3
                    && d.elevation <= hi + 1e-3
                    && grid.iter().all(|g| g.angle_to(d) >= cfg.offgrid_min_deg)
            })
        }
    };
    idx.sort_unstable();
    idx.dedup();
    if idx.is_empty() {
        return Err(SynthError::NoDirections { what: which.name().to_string() });
    }
    Ok(idx)
}

// ---------------------------------------------------------------- randomness

/// The domain constant of this module's keys (`rng::key`).
const KEY_DOMAIN: u64 = 0x5851_f42d_4c95_7f2d;

/// A key from several words (file, split, purpose…).
fn key(words: &[u64]) -> u64 {
    rng::key(KEY_DOMAIN, words)
}

/// The generator of key `k`. Synthesis has drawn since its first version from the SplitMix64
/// sequence one step on from `k`; starting at `k + GAMMA` keeps every Binaural Set file as it
/// was (`rng` tests).
fn rng_for(k: u64) -> SplitMix64 {
    SplitMix64(k.wrapping_add(rng::GAMMA))
}

/// A keyed permutation of [0, n): position `i` → card. A 4-round Feistel network on the
/// smallest even bit width ≥ n, with cycle walking (O(1) expected per card, no storage).
pub fn permute(i: u64, n: u64, k: u64) -> u64 {
    if n <= 1 {
        return 0;
    }
    let bits = (64 - (n - 1).leading_zeros()).max(2);
    let half = bits.div_ceil(2);
    let mask = (1u64 << half) - 1;
    let mut x = i;
    loop {
        let (mut l, mut r) = (x >> half, x & mask);
        for round in 0..4u64 {
            let f = mix64(r ^ k ^ mix64(round)) & mask;
            let nl = r;
            r = (l ^ f) & mask;
            l = nl;
        }
        x = (l << half) | r;
        if x < n {
            return x;
        }
    }
}

// ---------------------------------------------------------------- planning

/// One event of a file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventPlan {
    pub slot: usize,
    pub class: usize,
    /// Index into `CorpusIndex::clips`.
    pub clip: usize,
    /// Index into the HRTF set's directions.
    pub direction: usize,
    pub gain_db: f32,
    /// Pitch and speed change (the fresh trainer's augmentation; `None` in the written
    /// splits): the clip is taken as sampled at this rate and resampled to 32 kHz, so a rate
    /// above 32 kHz plays it higher and shorter by the ratio, below lower and longer
    /// ([`play_at`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<u32>,
}

/// Everything that defines one data file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FilePlan {
    pub split: SynthSplit,
    pub index: u64,
    pub events: Vec<EventPlan>,
    /// Index into `CorpusIndex::backgrounds` and start sample, when an SNR is set.
    pub background: Option<(usize, usize)>,
    pub snr_db: Option<f32>,
    /// The room, when the file is rendered in one (`None`: anechoic).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub room: Option<RoomPlan>,
}

/// A file's room: the room and head, and where each event's source stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoomPlan {
    pub draw: RoomDraw,
    /// One per event of the plan, in the same order.
    pub placements: Vec<Placement>,
    /// Seed of the tails' noise.
    pub seed: u64,
}

/// A planner holds the per-split candidate lists; planning a file is then O(12).
#[derive(Debug, Clone)]
pub struct Planner {
    cfg: SynthConfig,
    /// [split][class] → clip indices.
    clips: Vec<Vec<Vec<usize>>>,
    /// [split] → HRTF direction indices.
    dirs: Vec<Vec<usize>>,
    /// [split] → background indices.
    backgrounds: Vec<Vec<usize>>,
    background_len: Vec<usize>,
    /// The HRTF set's directions.
    hrtf_dirs: Vec<Direction>,
}

impl Planner {
    /// Prepares planning for every split of `cfg`. `background_len[i]` is the length in
    /// samples of `corpus.backgrounds[i]` (from the index's `seconds`).
    pub fn new(corpus: &CorpusIndex, hrtf: &HrirSet, cfg: &SynthConfig) -> Result<Self, SynthError> {
        cfg.validate()?;
        let mut clips = Vec::new();
        let mut dirs = Vec::new();
        let mut backgrounds = Vec::new();
        for s in SynthSplit::ALL {
            let cs = s.clip_split();
            let mut per_class = vec![Vec::new(); SLOTS];
            let recorded_only = s.recorded_only();
            // Recorded clips are dealt `recorded_weight` times in the train split's decks.
            let repeat = |synthetic: bool| if s == SynthSplit::Train && !synthetic { cfg.recorded_weight } else { 1 };
            for (i, c) in corpus.clips.iter().enumerate() {
                if c.split == cs && c.class < SLOTS && !(recorded_only && c.synthetic) {
                    per_class[c.class].extend(std::iter::repeat_n(i, repeat(c.synthetic)));
                }
            }
            if cfg.counts.get(s) > 0 {
                for (class, v) in per_class.iter().enumerate() {
                    if v.is_empty() && !recorded_only {
                        return Err(SynthError::NoClips { split: cs.name(), class, name: crate::CLASS_NAMES[class] });
                    }
                }
                if per_class.iter().all(|v| v.is_empty()) {
                    let split = if cs == Split::Valid { "valid (recorded)" } else { "test (recorded)" };
                    return Err(SynthError::NoClips { split, class: 0, name: "any class" });
                }
            }
            clips.push(per_class);
            dirs.push(if cfg.counts.get(s) > 0 { directions_of(hrtf, cfg.direction_set(s), cfg)? } else { Vec::new() });
            let bgs: Vec<usize> =
                corpus.backgrounds.iter().enumerate().filter(|(_, b)| b.split == cs).map(|(i, _)| i).collect();
            if cfg.snr_db.is_some() && cfg.counts.get(s) > 0 && bgs.is_empty() {
                return Err(SynthError::NoBackgrounds { split: cs.name() });
            }
            backgrounds.push(bgs);
        }
        let background_len = corpus
            .backgrounds
            .iter()
            .map(|b| (f64::from(b.seconds.max(0.0)) * f64::from(crate::SAMPLE_RATE)) as usize)
            .collect();
        let hrtf_dirs = hrtf.directions().to_vec();
        Ok(Self { cfg: cfg.clone(), clips, dirs, backgrounds, background_len, hrtf_dirs })
    }

    /// Classes with clips in a split (all twelve, but for `test-recorded` and `valid-recorded`).
    pub fn classes(&self, split: SynthSplit) -> Vec<usize> {
        (0..SLOTS).filter(|&c| !self.clips[split as usize][c].is_empty()).collect()
    }

    /// Puts the events of `plan` in a room drawn from `ranges` with `rng`: each source at a
    /// random distance along its planned direction (the direction of the direct path).
    pub fn room_plan(&self, plan: &FilePlan, ranges: &RoomRanges, rng: &mut SplitMix64) -> RoomPlan {
        let draw = ranges.draw(rng);
        let placements = plan
            .events
            .iter()
            .map(|e| {
                let dir = self.hrtf_dirs.get(e.direction).copied().unwrap_or(Direction::new(0.0, 0.0));
                ranges.place(&draw, dir, rng)
            })
            .collect();
        RoomPlan { draw, placements, seed: rng.next_u64() }
    }

    pub fn config(&self) -> &SynthConfig {
        &self.cfg
    }

    /// HRTF direction indices used by a split.
    pub fn directions(&self, split: SynthSplit) -> &[usize] {
        &self.dirs[split as usize]
    }

    /// The plan of file `index` of `split` (any index; files beyond the configured count
    /// continue the same decks, which is what on-the-fly training uses).
    pub fn plan(&self, split: SynthSplit, index: u64) -> FilePlan {
        let s = split as usize;
        let seed = self.cfg.seed;
        let mut rng = rng_for(key(&[seed, split.key(), index, 1]));
        // Class order: Fisher–Yates.
        let mut order: Vec<usize> = (0..SLOTS).collect();
        for i in (1..SLOTS).rev() {
            let j = rng.below(i as u64 + 1) as usize;
            order.swap(i, j);
        }
        let dirs = &self.dirs[s];
        let mut events = Vec::with_capacity(SLOTS);
        for (slot, &class) in order.iter().enumerate() {
            let clips = &self.clips[s][class];
            if clips.is_empty() {
                // Only in the recorded-only splits: a class with no recorded clip leaves its slot silent.
                continue;
            }
            let deck = (clips.len() * dirs.len()) as u64;
            let cycle = index / deck;
            let card = permute(index % deck, deck, key(&[seed, split.key(), class as u64, cycle, 2]));
            let (ci, di) = ((card / dirs.len() as u64) as usize, (card % dirs.len() as u64) as usize);
            let gain_db = ((rng.unit() * 2.0 - 1.0) * f64::from(self.cfg.gain_db)) as f32;
            events.push(EventPlan { slot, class, clip: clips[ci], direction: dirs[di], gain_db, rate_hz: None });
        }
        let background = match self.cfg.snr_db {
            Some(_) => {
                let bgs = &self.backgrounds[s];
                let b = bgs[rng.below(bgs.len() as u64) as usize];
                let len = self.background_len[b];
                let start = if len > FILE_SAMPLES { rng.below((len - FILE_SAMPLES) as u64 + 1) as usize } else { 0 };
                Some((b, start))
            }
            None => None,
        };
        let mut plan = FilePlan { split, index, events, background, snr_db: self.cfg.snr_db, room: None };
        if matches!(split, SynthSplit::TestRoom | SynthSplit::ValidRoom) {
            let mut rng = rng_for(key(&[seed, split.key(), index, 3]));
            plan.room = Some(self.room_plan(&plan, &self.cfg.rooms, &mut rng));
        }
        plan
    }
}

/// Plans one file without keeping a [`Planner`] (builds one: O(corpus + HRTF)).
pub fn plan_file(
    corpus: &CorpusIndex,
    hrtf: &HrirSet,
    cfg: &SynthConfig,
    split: SynthSplit,
    index: u64,
) -> Result<FilePlan, SynthError> {
    Ok(Planner::new(corpus, hrtf, cfg)?.plan(split, index))
}

// ---------------------------------------------------------------- rendering

/// Where the audio of corpus clips comes from (the CLI reads WAV files; a trainer may cache).
pub trait ClipSource {
    /// The mono 32-kHz samples of an event clip ([`EVENT_SAMPLES`] long).
    fn event(&self, clip: &EventClip) -> Result<Vec<f32>, SynthError>;
    /// The stereo 32-kHz samples of a background.
    fn background(&self, bg: &Background) -> Result<Stereo, SynthError>;
}

/// Measured facts of one rendered file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileStats {
    /// Label frames with at least one active event.
    pub active_frames: usize,
    /// SNR measured on the output's components (events vs background) over the active frames.
    pub snr_db: Option<f64>,
    /// Scale applied to the whole file so its peak stays ≤ 0.99 (1 when not needed).
    pub peak_scale: f32,
}

/// Mean square over both channels of the samples in the active frames.
fn active_power(l: &[f32], r: &[f32], active: &[bool]) -> (f64, usize) {
    let mut sum = 0.0f64;
    let mut n = 0usize;
    for (f, &on) in active.iter().enumerate() {
        if !on {
            continue;
        }
        let a = f * FRAME_SAMPLES;
        let b = ((f + 1) * FRAME_SAMPLES).min(l.len());
        for i in a..b {
            sum += f64::from(l[i]).powi(2) + f64::from(r[i]).powi(2);
        }
        n += 2 * (b.saturating_sub(a));
    }
    (if n > 0 { sum / n as f64 } else { 0.0 }, n)
}

/// SNR (dB) of an event mixture and a background over the active frames (module docs).
pub fn measure_snr(events: &Stereo, background: &Stereo, active: &[bool]) -> Option<f64> {
    let (pe, n) = active_power(&events.left, &events.right, active);
    let (pn, _) = active_power(&background.left, &background.right, active);
    (n > 0 && pe > 0.0 && pn > 0.0).then(|| 10.0 * (pe / pn).log10())
}

/// The rendered parts of a file, before they are summed.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedParts {
    pub events: Stereo,
    /// The scaled background (zeros when clean).
    pub background: Stereo,
    /// Per label frame: at least one event active.
    pub active: Vec<bool>,
    pub labels: Vec<LabelRow>,
}

/// Renders the components of a file (events and scaled background kept apart). A file
/// planned in a room needs [`render_parts_in`].
pub fn render_parts(
    corpus: &CorpusIndex,
    hrtf: &HrirSet,
    plan: &FilePlan,
    source: &dyn ClipSource,
    conv: &mut Convolver,
) -> Result<RenderedParts, SynthError> {
    render_parts_in(corpus, hrtf, plan, source, conv, None)
}

/// [`render_parts`], with the room renderer (made for `hrtf`) that files planned in a room
/// are rendered with: each event through the BRIR of its placement, whose direct path has the
/// event's planned direction, gain and timing. Labels are the direct path's direction over the
/// dry clip's active frames; the reverberation that rings on after them is not labelled.
pub fn render_parts_in(
    corpus: &CorpusIndex,
    hrtf: &HrirSet,
    plan: &FilePlan,
    source: &dyn ClipSource,
    conv: &mut Convolver,
    rooms: Option<&RoomRenderer>,
) -> Result<RenderedParts, SynthError> {
    let mut left = vec![0.0f32; FILE_SAMPLES];
    let mut right = vec![0.0f32; FILE_SAMPLES];
    let mut active = vec![false; FILE_FRAMES];
    let mut labels = Vec::new();
    if conv.filter_len() < hrtf.filter_len() {
        *conv = Convolver::new(hrtf.filter_len());
    }
    let mut room = match (&plan.room, rooms) {
        (None, _) => None,
        (Some(r), Some(renderer)) => {
            if r.placements.len() != plan.events.len() {
                return Err(SynthError::Config {
                    detail: format!(
                        "the room plan places {} sources for {} events: plan the file again",
                        r.placements.len(),
                        plan.events.len()
                    ),
                });
            }
            let taps = (renderer.config().max_len_s * crate::SAMPLE_RATE as f32) as usize + hrtf.filter_len();
            Some((r, renderer, renderer.scratch(), Convolver::new(taps)))
        }
        (Some(_), None) => {
            return Err(SynthError::Config {
                detail: "the file is planned in a room but no room renderer was given: render it with render_parts_in"
                    .into(),
            })
        }
    };
    for (k, ev) in plan.events.iter().enumerate() {
        let (clip, x) = event_samples(corpus, source, ev)?;
        let (x, clip_active) = match ev.rate_hz {
            Some(rate) => play_at(&x, &clip.active, rate)?,
            None => (x, clip.active.clone()),
        };
        let offset = ev.slot * EVENT_SAMPLES;
        match room.as_mut() {
            Some((r, renderer, scratch, room_conv)) => {
                let seed = rng::mix64(r.seed ^ (k as u64).wrapping_mul(rng::GAMMA));
                let brir = renderer
                    .render(hrtf, &r.draw.room, &r.placements[k], 0.0, seed, scratch)
                    .map_err(|e| SynthError::Config { detail: format!("room of event {k}: {e}") })?;
                let sl = room_conv.spectrum(&brir.left);
                room_conv.convolve_add(&x, &sl, &mut left, offset);
                let sr = room_conv.spectrum(&brir.right);
                room_conv.convolve_add(&x, &sr, &mut right, offset);
            }
            None => {
                let (hl, hr) = hrtf.pair(ev.direction).map_err(|e| SynthError::Config { detail: e.to_string() })?;
                let sl = conv.spectrum(hl);
                conv.convolve_add(&x, &sl, &mut left, offset);
                let sr = conv.spectrum(hr);
                conv.convolve_add(&x, &sr, &mut right, offset);
            }
        }
        let d = hrtf.directions()[ev.direction];
        for (j, &on) in clip_active.iter().enumerate() {
            if on {
                let frame = ev.slot * EVENT_FRAMES + j;
                active[frame] = true;
                labels.push(LabelRow::new(frame as u32, ev.class as u8, d.azimuth, d.elevation));
            }
        }
    }
    labels.sort();
    let events = Stereo { left, right, sample_rate: crate::SAMPLE_RATE };
    let background = background_at_snr(corpus, source, plan, &events, &active)?;
    Ok(RenderedParts { events, background, active, labels })
}

/// The lowest and highest rate of [`play_at`]: an octave either way of 32 kHz.
pub const PLAY_RATES_HZ: (u32, u32) = (16_000, 64_000);

/// A clip's samples and active frames played as if sampled at `rate` Hz: resampled from
/// `rate` to 32 kHz (band-limited, `dsp::audio::resample`), then cut or padded with silence
/// to the slot's [`EVENT_SAMPLES`]; an output frame is active where the input frame it
/// started from at its middle was.
pub fn play_at(x: &[f32], active: &[bool], rate: u32) -> Result<(Vec<f32>, Vec<bool>), SynthError> {
    let (lo, hi) = PLAY_RATES_HZ;
    if !(lo..=hi).contains(&rate) {
        return Err(SynthError::Config { detail: format!("playback rate {rate} Hz: give {lo} … {hi} Hz") });
    }
    let sr = crate::SAMPLE_RATE;
    // The stereo resampler with the clip in both channels (one is kept).
    let input = Stereo { left: x.to_vec(), right: x.to_vec(), sample_rate: rate };
    let mut y = crate::dsp::audio::resample(&input, sr)
        .map_err(|e| SynthError::Config { detail: format!("playback at {rate} Hz: {e}") })?
        .left;
    y.resize(EVENT_SAMPLES, 0.0);
    let ratio = f64::from(rate) / f64::from(sr);
    let on = (0..active.len())
        .map(|j| {
            let from = ((j as f64 + 0.5) * ratio).floor() as usize;
            active.get(from).copied().unwrap_or(false)
        })
        .collect();
    Ok((y, on))
}

/// The clip an event plays, checked, and its samples at the event's gain.
fn event_samples<'c>(
    corpus: &'c CorpusIndex,
    source: &dyn ClipSource,
    ev: &EventPlan,
) -> Result<(&'c EventClip, Vec<f32>), SynthError> {
    let clip = corpus.clips.get(ev.clip).ok_or_else(|| SynthError::Config {
        detail: format!("plan names clip {} but the corpus has {}: plan with this corpus", ev.clip, corpus.clips.len()),
    })?;
    if clip.active.len() != EVENT_FRAMES {
        return Err(SynthError::BadClip {
            id: clip.id.clone(),
            detail: format!("`active` has {} frames instead of {EVENT_FRAMES}: rebuild the corpus", clip.active.len()),
        });
    }
    let x = source.event(clip)?;
    if x.len() != EVENT_SAMPLES {
        return Err(SynthError::BadClip {
            id: clip.id.clone(),
            detail: format!("{} samples instead of {EVENT_SAMPLES} (5 s at 32 kHz): rebuild the corpus", x.len()),
        });
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(SynthError::BadClip {
            id: clip.id.clone(),
            detail: format!("non-finite sample at {i}: rebuild the corpus"),
        });
    }
    let g = 10f32.powf(ev.gain_db / 20.0);
    Ok((clip, x.iter().map(|v| v * g).collect()))
}

/// The plan's background, looped to the file's length and scaled to the plan's SNR over the
/// events' active frames (silence when the plan has none).
fn background_at_snr(
    corpus: &CorpusIndex,
    source: &dyn ClipSource,
    plan: &FilePlan,
    events: &Stereo,
    active: &[bool],
) -> Result<Stereo, SynthError> {
    let mut background =
        Stereo { left: vec![0.0; FILE_SAMPLES], right: vec![0.0; FILE_SAMPLES], sample_rate: crate::SAMPLE_RATE };
    if let (Some((bi, start)), Some(snr)) = (plan.background, plan.snr_db) {
        let bg = corpus.backgrounds.get(bi).ok_or_else(|| SynthError::Config {
            detail: format!("plan names background {bi} but the corpus has {}", corpus.backgrounds.len()),
        })?;
        let audio = source.background(bg)?;
        if audio.is_empty() || audio.left.len() != audio.right.len() {
            return Err(SynthError::BadBackground {
                id: bg.id.clone(),
                detail: "no samples (or unequal channels): rebuild the corpus".into(),
            });
        }
        let n = audio.len();
        // Loop a background shorter than 60 s; start inside it.
        for i in 0..FILE_SAMPLES {
            let k = (start + i) % n;
            background.left[i] = audio.left[k];
            background.right[i] = audio.right[k];
        }
        let mut on = active.to_vec();
        if !on.iter().any(|&a| a) {
            on.iter_mut().for_each(|a| *a = true);
        }
        let (pe, _) = active_power(&events.left, &events.right, &on);
        let (pn, _) = active_power(&background.left, &background.right, &on);
        if !(pn > 0.0) || !pn.is_finite() {
            return Err(SynthError::BadBackground {
                id: bg.id.clone(),
                detail: "it is silent (or non-finite) where the events are: rebuild the corpus".into(),
            });
        }
        let scale = (pe / (pn * 10f64.powf(f64::from(snr) / 10.0))).sqrt() as f32;
        background.left.iter_mut().for_each(|v| *v *= scale);
        background.right.iter_mut().for_each(|v| *v *= scale);
    }
    Ok(background)
}

/// Renders one file: the 60-s binaural mixture and its label rows.
pub fn render_file(
    corpus: &CorpusIndex,
    hrtf: &HrirSet,
    plan: &FilePlan,
    source: &dyn ClipSource,
    conv: &mut Convolver,
) -> Result<(Stereo, Vec<LabelRow>, FileStats), SynthError> {
    render_file_in(corpus, hrtf, plan, source, conv, None)
}

/// [`render_file`] with a room renderer for files planned in a room ([`render_parts_in`]).
pub fn render_file_in(
    corpus: &CorpusIndex,
    hrtf: &HrirSet,
    plan: &FilePlan,
    source: &dyn ClipSource,
    conv: &mut Convolver,
    rooms: Option<&RoomRenderer>,
) -> Result<(Stereo, Vec<LabelRow>, FileStats), SynthError> {
    let parts = render_parts_in(corpus, hrtf, plan, source, conv, rooms)?;
    let snr = plan.snr_db.and_then(|_| measure_snr(&parts.events, &parts.background, &parts.active));
    let RenderedParts { events, background, active, labels } = parts;
    let mut left = events.left;
    let mut right = events.right;
    if plan.snr_db.is_some() {
        for (o, b) in left.iter_mut().zip(&background.left) {
            *o += b;
        }
        for (o, b) in right.iter_mut().zip(&background.right) {
            *o += b;
        }
    }
    let peak = left.iter().chain(&right).fold(0f32, |m, v| m.max(v.abs()));
    let peak_scale = if peak > 0.99 { 0.99 / peak } else { 1.0 };
    if peak_scale != 1.0 {
        left.iter_mut().chain(right.iter_mut()).for_each(|v| *v *= peak_scale);
    }
    let stats = FileStats { active_frames: active.iter().filter(|&&a| a).count(), snr_db: snr, peak_scale };
    Ok((Stereo { left, right, sample_rate: crate::SAMPLE_RATE }, labels, stats))
}

/// Clips held in memory, by id: what on-the-fly training renders from
/// ([`crate::model::fresh`]), so no file is read per step.
#[derive(Debug, Clone, Default)]
pub struct MemoryClips {
    pub events: std::collections::HashMap<String, Vec<f32>>,
    pub backgrounds: std::collections::HashMap<String, Stereo>,
}

impl ClipSource for MemoryClips {
    fn event(&self, clip: &EventClip) -> Result<Vec<f32>, SynthError> {
        self.events.get(&clip.id).cloned().ok_or_else(|| SynthError::BadClip {
            id: clip.id.clone(),
            detail: "not loaded into memory: load every clip of the split before training".into(),
        })
    }
    fn background(&self, bg: &Background) -> Result<Stereo, SynthError> {
        self.backgrounds.get(&bg.id).cloned().ok_or_else(|| SynthError::BadBackground {
            id: bg.id.clone(),
            detail: "not loaded into memory: load every background of the split before training".into(),
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn permute_is_a_permutation() {
        for n in [1u64, 2, 3, 7, 48, 100, 672, 9940] {
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let p = permute(i, n, 12345 + n);
                assert!(p < n);
                assert!(!seen[p as usize], "n {n}: {p} twice");
                seen[p as usize] = true;
            }
        }
        // Different keys give different orders.
        let a: Vec<u64> = (0..48).map(|i| permute(i, 48, 1)).collect();
        let b: Vec<u64> = (0..48).map(|i| permute(i, 48, 2)).collect();
        assert_ne!(a, b);
    }

    #[test]
    fn counts() {
        let c = SplitCounts::from_train(224);
        assert_eq!((c.valid, c.test, c.test_h, c.test_v, c.test_offgrid), (48, 48, 24, 24, 48));
        let p = SplitCounts::paper(false);
        assert_eq!((p.train, p.valid, p.test, p.test_h, p.test_v), (672, 144, 144, 36, 12));
        assert_eq!(SplitCounts::paper(true).train, 3360);
    }

    // ------------------------------------------------ a tiny synthetic corpus in memory

    use crate::data::corpus::{Background, CorpusIndex, EventClip};
    use std::collections::HashMap;

    /// 2 clips per class and split: a tone burst active in frames 10..30 (silent elsewhere).
    pub(crate) fn tiny_corpus() -> (CorpusIndex, MemoryClips) {
        let mut clips = Vec::new();
        let mut events = HashMap::new();
        for split in Split::ALL {
            for class in 0..SLOTS {
                for k in 0..2 {
                    let id = format!("{}_{class}_{k}", split.name());
                    let f = 300.0 * (class + 1) as f32 + 50.0 * k as f32;
                    let x: Vec<f32> = (0..EVENT_SAMPLES)
                        .map(|n| {
                            let frame = n / FRAME_SAMPLES;
                            if (10..30).contains(&frame) {
                                0.3 * (std::f32::consts::TAU * f * n as f32 / 32000.0).sin()
                            } else {
                                0.0
                            }
                        })
                        .collect();
                    let active = (0..EVENT_FRAMES).map(|j| (10..30).contains(&j)).collect();
                    clips.push(EventClip {
                        id: id.clone(),
                        class,
                        split,
                        path: format!("events/{}/{}/{id}.wav", split.name(), crate::CLASS_NAMES[class]),
                        source: "test tone".into(),
                        family: id.clone(),
                        // The second clip of each class stands for a recorded one (`test-recorded`,
                        // `valid-recorded`).
                        synthetic: k == 0,
                        sample_rate_orig: 32000,
                        bandwidth_hz: f,
                        licence: "CC0-1.0".into(),
                        active,
                    });
                    events.insert(id, x);
                }
            }
        }
        let mut backgrounds = HashMap::new();
        let mut bgs = Vec::new();
        for split in Split::ALL {
            let id = format!("bg_{}", split.name());
            let mut s = 99u64 + split as u64;
            let mut noise = || {
                s = crate::rng::lcg(s);
                ((s >> 40) as f32 / (1u64 << 24) as f32) - 0.5
            };
            let n = 20 * 32000; // 20 s: shorter than a file, so it loops
            let left: Vec<f32> = (0..n).map(|_| noise()).collect();
            let right: Vec<f32> = (0..n).map(|_| noise()).collect();
            backgrounds.insert(id.clone(), Stereo { left, right, sample_rate: 32000 });
            bgs.push(Background {
                id: id.clone(),
                split,
                path: format!("background/{}/{id}.wav", split.name()),
                source: "test noise".into(),
                synthetic: true,
                licence: "CC0-1.0".into(),
                seconds: 20.0,
            });
        }
        let index = CorpusIndex {
            version: CorpusIndex::VERSION,
            manifest_sha256: "0".repeat(64),
            clips,
            backgrounds: bgs,
            packed: None,
        };
        (index, MemoryClips { events, backgrounds })
    }

    pub(crate) fn toy_hrtf() -> HrirSet {
        let mut dirs = Vec::new();
        for el in [-40.0, -30.0, 0.0, 30.0, 60.0, 90.0] {
            for k in 0..24 {
                dirs.push((-165.0 + 15.0 * k as f32, el));
            }
        }
        crate::hrtf::tests::toy_set(&dirs, 16)
    }

    fn small_cfg(snr: Option<f32>) -> SynthConfig {
        SynthConfig { seed: 42, snr_db: snr, counts: SplitCounts::from_train(4), ..SynthConfig::default() }
    }

    /// A 1-kHz tone active in frames 10..30, played at 35.2 kHz (×1.1) and 28.8 kHz (×0.9):
    /// its pitch and timing scale by the ratio, the active frames with them.
    #[test]
    fn a_clip_played_at_another_rate_changes_pitch_and_timing_together() {
        let frame = FRAME_SAMPLES;
        let x: Vec<f32> = (0..EVENT_SAMPLES)
            .map(|n| {
                if (10 * frame..30 * frame).contains(&n) {
                    (std::f32::consts::TAU * 1000.0 * n as f32 / 32000.0).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let active: Vec<bool> = (0..EVENT_FRAMES).map(|j| (10..30).contains(&j)).collect();
        for (rate, first, last) in [(35_200u32, 9, 26), (28_800, 11, 32)] {
            let r = f64::from(rate) / 32000.0;
            let (y, on) = play_at(&x, &active, rate).unwrap();
            assert_eq!((y.len(), on.len()), (EVENT_SAMPLES, EVENT_FRAMES));
            let frames: Vec<usize> = (0..EVENT_FRAMES).filter(|&j| on[j]).collect();
            assert_eq!(
                (frames[0], *frames.last().unwrap(), frames.len()),
                (first, last, last - first + 1),
                "{rate} Hz"
            );
            // Pitch: zero crossings over the steady middle of the played tone.
            let (a, b) = ((first + 2) * frame, (last - 1) * frame);
            let crossings = y[a..b].windows(2).filter(|w| (w[0] < 0.0) != (w[1] < 0.0)).count();
            let f = crossings as f64 / 2.0 / ((b - a) as f64 / 32000.0);
            assert!((f / (1000.0 * r) - 1.0).abs() < 0.01, "{rate} Hz: the tone at {f:.1} Hz");
            // Silence where the played clip is silent (past its end and before its start).
            let quiet = |s: &[f32]| s.iter().fold(0f32, |m, v| m.max(v.abs()));
            assert!(quiet(&y[..(first - 1) * frame]) < 1e-3 && quiet(&y[(last + 2) * frame..]) < 1e-3, "{rate} Hz");
        }
        assert!(play_at(&x, &active, 8_000).is_err(), "out of the range: an error, not a guess");
    }

    #[test]
    fn a_file_has_one_event_per_class_and_true_labels() {
        let (corpus, src) = tiny_corpus();
        let hrtf = toy_hrtf();
        let cfg = small_cfg(None);
        let planner = Planner::new(&corpus, &hrtf, &cfg).unwrap();
        let mut conv = Convolver::new(hrtf.filter_len());
        let rooms = RoomRenderer::new(&hrtf, crate::data::room::BrirConfig::default(), 1).unwrap();
        for split in SynthSplit::ALL {
            let plan = planner.plan(split, 0);
            let in_room = matches!(split, SynthSplit::TestRoom | SynthSplit::ValidRoom);
            assert_eq!(plan.room.is_some(), in_room);
            let mut classes: Vec<usize> = plan.events.iter().map(|e| e.class).collect();
            classes.sort_unstable();
            assert_eq!(classes, (0..12).collect::<Vec<_>>(), "one event per class");
            for e in &plan.events {
                assert_eq!(corpus.clips[e.clip].split, split.clip_split(), "clips come from the split's own clips");
                assert_eq!(corpus.clips[e.clip].class, e.class);
                assert!(e.gain_db.abs() <= 10.0);
                let d = hrtf.directions()[e.direction];
                match split {
                    SynthSplit::TestH => assert_eq!(d.elevation, 0.0),
                    SynthSplit::TestV => {
                        assert!(d.azimuth == 0.0 || d.azimuth == 180.0 || d.elevation == 90.0, "{d:?}")
                    }
                    SynthSplit::TestOffgrid => assert!(grid48().iter().all(|g| g.angle_to(d) >= 10.0), "{d:?}"),
                    SynthSplit::Test | SynthSplit::TestRoom | SynthSplit::TestRecorded => {
                        assert!(grid48().iter().any(|g| g.angle_to(d) < 8.0), "{d:?}")
                    }
                    _ => assert!(d.elevation >= -40.0),
                }
                if split.recorded_only() {
                    assert!(!corpus.clips[e.clip].synthetic, "recorded clips only");
                }
            }
            let (audio, labels, stats) = render_file_in(&corpus, &hrtf, &plan, &src, &mut conv, Some(&rooms)).unwrap();
            assert_eq!(audio.len(), FILE_SAMPLES);
            assert_eq!(labels.len(), 12 * 20, "20 active frames per event");
            assert_eq!(stats.active_frames, 12 * 20);
            for r in &labels {
                let slot = r.frame as usize / EVENT_FRAMES;
                let ev = &plan.events[slot];
                assert_eq!(usize::from(r.class), ev.class);
                assert!((10..30).contains(&(r.frame as usize % EVENT_FRAMES)));
                let d = hrtf.directions()[ev.direction];
                assert_eq!((r.azimuth, r.elevation), (d.azimuth.round() as i32, d.elevation.round() as i32));
                if in_room {
                    continue;
                }
                // The toy HRTF: right ear louder for sources on the right.
                let a = r.frame as usize * FRAME_SAMPLES;
                let e = |x: &[f32]| x[a..a + FRAME_SAMPLES].iter().map(|v| v * v).sum::<f32>();
                let s = d.azimuth.to_radians().sin();
                if s > 0.3 {
                    assert!(e(&audio.right) > e(&audio.left));
                } else if s < -0.3 {
                    assert!(e(&audio.left) > e(&audio.right));
                }
            }
            // Silent outside the active frames (the toy HRIR is 16 taps: no spill), but in a room,
            // where the reverberation rings on.
            let quiet = if in_room { 30..32 } else { 40..EVENT_FRAMES };
            let quiet = quiet.start * FRAME_SAMPLES..quiet.end * FRAME_SAMPLES;
            let quiet_energy: f32 = audio.left[quiet].iter().map(|v| v * v).sum();
            assert_eq!(quiet_energy > 0.0, in_room, "{split:?}: {quiet_energy}");
        }
    }

    #[test]
    fn a_room_file_keeps_the_anechoic_labels_and_adds_reverberation() {
        let (corpus, src) = tiny_corpus();
        let hrtf = toy_hrtf();
        let planner = Planner::new(&corpus, &hrtf, &small_cfg(None)).unwrap();
        let rooms = RoomRenderer::new(&hrtf, crate::data::room::BrirConfig::default(), 1).unwrap();
        let mut conv = Convolver::new(hrtf.filter_len());
        let plan = planner.plan(SynthSplit::TestRoom, 2);
        let room = plan.room.clone().unwrap();
        let dry = FilePlan { room: None, ..plan.clone() };
        // The parts, before the file's peak normalization (which differs between the two).
        let wet_parts = render_parts_in(&corpus, &hrtf, &plan, &src, &mut conv, Some(&rooms)).unwrap();
        let dry_parts = render_parts(&corpus, &hrtf, &dry, &src, &mut conv).unwrap();
        let (wet, wet_labels) = (wet_parts.events, wet_parts.labels);
        let (anechoic, dry_labels) = (dry_parts.events, dry_parts.labels);
        assert_eq!(wet_labels, dry_labels, "labels are the direct path's over the dry clip's frames");
        for (e, p) in plan.events.iter().zip(&room.placements) {
            assert!(p.direction().unwrap().angle_to(hrtf.directions()[e.direction]) < 0.05);
            p.check(&room.draw.room, 0.5).unwrap();
        }
        // The direct sound is the anechoic render (the first reflection comes later than the
        // 16-tap toy HRIR is long); the room adds energy after it.
        let slot = plan.events[0].slot * EVENT_SAMPLES;
        let onset = slot + 10 * FRAME_SAMPLES;
        let p = room.placements[0];
        let first = crate::data::room::images(&room.draw.room, p.source, p.head, 100.0, 1)
            .iter()
            .filter(|i| i.order == 1)
            .map(|i| ((i.distance - p.distance()) / crate::data::room::SPEED_OF_SOUND * 32000.0) as usize)
            .min()
            .unwrap();
        assert!(first > 4, "the toy HRIR's tap must come before the first reflection");
        let early = onset..onset + first.min(20);
        let diff: f32 = early.clone().map(|i| (wet.left[i] - anechoic.left[i]).powi(2)).sum();
        let direct: f32 = early.map(|i| anechoic.left[i].powi(2)).sum();
        assert!(diff < 1e-3 * direct, "the direct sound: {diff} against {direct}");
        let after = slot + 31 * FRAME_SAMPLES..slot + 35 * FRAME_SAMPLES;
        let e = |x: &[f32]| x[after.clone()].iter().map(|v| v * v).sum::<f32>();
        assert!(e(&wet.left) > 1e3 * e(&anechoic.left).max(1e-12), "the room rings on after the event");
        let again = render_parts_in(&corpus, &hrtf, &plan, &src, &mut conv, Some(&rooms)).unwrap();
        assert_eq!(again.events, wet, "deterministic");
        let e = render_file(&corpus, &hrtf, &plan, &src, &mut conv).unwrap_err();
        assert!(e.to_string().contains("room renderer"), "{e}");
    }

    #[test]
    fn same_seed_same_file_other_seed_other_file() {
        let (corpus, src) = tiny_corpus();
        let hrtf = toy_hrtf();
        let mut conv = Convolver::new(hrtf.filter_len());
        let cfg = small_cfg(Some(10.0));
        let a = render_file(
            &corpus,
            &hrtf,
            &plan_file(&corpus, &hrtf, &cfg, SynthSplit::Train, 3).unwrap(),
            &src,
            &mut conv,
        )
        .unwrap();
        let b = render_file(
            &corpus,
            &hrtf,
            &plan_file(&corpus, &hrtf, &cfg, SynthSplit::Train, 3).unwrap(),
            &src,
            &mut conv,
        )
        .unwrap();
        assert_eq!(crate::dsp::audio::encode_wav_f32(&a.0), crate::dsp::audio::encode_wav_f32(&b.0), "byte-identical");
        assert_eq!(a.1, b.1);
        let other = SynthConfig { seed: 43, ..cfg };
        let c = render_file(
            &corpus,
            &hrtf,
            &plan_file(&corpus, &hrtf, &other, SynthSplit::Train, 3).unwrap(),
            &src,
            &mut conv,
        )
        .unwrap();
        assert_ne!(a.0, c.0);
    }

    #[test]
    fn snr_is_met_within_a_tenth_of_a_db() {
        let (corpus, src) = tiny_corpus();
        let hrtf = toy_hrtf();
        let mut conv = Convolver::new(hrtf.filter_len());
        for snr in [30.0f32, 20.0, 10.0, 0.0, -5.0] {
            let cfg = small_cfg(Some(snr));
            let planner = Planner::new(&corpus, &hrtf, &cfg).unwrap();
            for i in 0..3 {
                let plan = planner.plan(SynthSplit::Valid, i);
                // The output is exactly (events + scaled background) × peak scale, and the
                // two components meet the SNR (the peak scale does not change a ratio).
                let (mix, _, stats) = render_file(&corpus, &hrtf, &plan, &src, &mut conv).unwrap();
                let parts = render_parts(&corpus, &hrtf, &plan, &src, &mut conv).unwrap();
                for i in (0..FILE_SAMPLES).step_by(97) {
                    let want = (parts.events.left[i] + parts.background.left[i]) * stats.peak_scale;
                    assert!((mix.left[i] - want).abs() <= 1e-6 * want.abs().max(1.0), "sample {i}");
                    let want = (parts.events.right[i] + parts.background.right[i]) * stats.peak_scale;
                    assert!((mix.right[i] - want).abs() <= 1e-6 * want.abs().max(1.0), "sample {i}");
                }
                let got = measure_snr(&parts.events, &parts.background, &parts.active).unwrap();
                assert!((got - f64::from(snr)).abs() < 0.1, "asked {snr} dB, got {got:.3} dB");
                // Independently: the mixture minus the clean render (same scale) is the background.
                let clean: Vec<f32> = parts.events.left.iter().map(|v| v * stats.peak_scale).collect();
                let noise: Vec<f32> = mix.left.iter().zip(&clean).map(|(a, b)| a - b).collect();
                let cl = Stereo { left: clean.clone(), right: clean, sample_rate: 32000 };
                let nl = Stereo { left: noise.clone(), right: noise, sample_rate: 32000 };
                let left_only = measure_snr(&cl, &nl, &parts.active).unwrap();
                let want_left = measure_snr(
                    &Stereo { left: parts.events.left.clone(), right: parts.events.left.clone(), sample_rate: 32000 },
                    &Stereo {
                        left: parts.background.left.clone(),
                        right: parts.background.left.clone(),
                        sample_rate: 32000,
                    },
                    &parts.active,
                )
                .unwrap();
                assert!(
                    (left_only - want_left).abs() < 0.01,
                    "left-ear SNR from the output {left_only} vs parts {want_left}"
                );
                assert!((stats.snr_db.unwrap() - f64::from(snr)).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn decks_use_every_pair_once_per_cycle() {
        // 2 clips × 48 grid directions per class for `test`: 96 files use 96 distinct pairs.
        let (corpus, _) = tiny_corpus();
        let hrtf = toy_hrtf();
        let cfg = SynthConfig { counts: SplitCounts { test: 96, ..SplitCounts::from_train(1) }, ..small_cfg(None) };
        let planner = Planner::new(&corpus, &hrtf, &cfg).unwrap();
        let n_dirs = planner.directions(SynthSplit::Test).len();
        assert_eq!(n_dirs, 48);
        let mut pairs = std::collections::HashSet::new();
        for i in 0..(2 * n_dirs) as u64 {
            let p = planner.plan(SynthSplit::Test, i);
            let e = p.events.iter().find(|e| e.class == crate::class::FEMALE_SCREAM).unwrap();
            assert!(pairs.insert((e.clip, e.direction)), "pair repeated within a cycle");
        }
    }

    #[test]
    fn the_recorded_weight_deals_recorded_train_clips_more_often() {
        // Each class has one generated and one recorded clip per split: at weight 3 a train
        // deck holds the recorded clip 3 times, so it is dealt in 3 of 4 files; other splits
        // keep one of each.
        let (corpus, _) = tiny_corpus();
        let hrtf = toy_hrtf();
        let share = |weight: usize, split: SynthSplit| {
            let counts = SplitCounts { test: 1, ..SplitCounts::from_train(1) };
            let cfg = SynthConfig { recorded_weight: weight, counts, ..small_cfg(None) };
            let planner = Planner::new(&corpus, &hrtf, &cfg).unwrap();
            let deck = 4 * planner.directions(split).len() as u64;
            let recorded = (0..deck)
                .map(|i| planner.plan(split, i))
                .filter(|p| {
                    !corpus.clips[p.events.iter().find(|e| e.class == crate::class::DOG).unwrap().clip].synthetic
                })
                .count();
            recorded as f64 / deck as f64
        };
        assert_eq!(share(1, SynthSplit::Train), 0.5);
        assert_eq!(share(3, SynthSplit::Train), 0.75);
        assert_eq!(share(3, SynthSplit::Test), 0.5);
        let cfg = SynthConfig { recorded_weight: 0, ..small_cfg(None) };
        let e = Planner::new(&corpus, &hrtf, &cfg).unwrap_err();
        assert!(e.to_string().contains("recorded weight 0"), "{e}");
        // Configurations written before the weight existed read as weight 1, and weight 1
        // writes nothing new.
        let json = serde_json::to_value(small_cfg(None)).unwrap();
        assert!(json.get("recorded_weight").is_none());
        let back: SynthConfig = serde_json::from_value(json).unwrap();
        assert_eq!(back.recorded_weight, 1);
    }

    #[test]
    fn missing_material_is_a_clear_error() {
        let (mut corpus, _) = tiny_corpus();
        let hrtf = toy_hrtf();
        corpus.backgrounds.retain(|b| b.split != Split::Test);
        let e = Planner::new(&corpus, &hrtf, &small_cfg(Some(10.0))).unwrap_err();
        assert_eq!(e, SynthError::NoBackgrounds { split: "test" });
        corpus.clips.retain(|c| !(c.class == crate::class::DOG && c.split == Split::Valid));
        let e = Planner::new(&corpus, &hrtf, &small_cfg(None)).unwrap_err();
        assert!(e.to_string().contains("dog") && e.to_string().contains("valid"), "{e}");
        let e = Planner::new(&corpus, &hrtf, &SynthConfig { snr_db: Some(f32::NAN), ..small_cfg(None) }).unwrap_err();
        assert!(matches!(e, SynthError::Config { .. }));
    }
}

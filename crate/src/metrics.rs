//! SELD evaluation metrics (docs/CONVENTIONS.md §9, thesis §6.1).
//!
//! Inputs are label rows ([`LabelRow`], 100-ms frames) of a reference and a prediction. The
//! [`SeldAccumulator`] collects any number of recordings and then reports:
//!
//! - **Joint metrics** ([`JointScores`]), DCASE 2021 style over 1-s segments of
//!   [`FRAMES_PER_SEGMENT`] label frames: `ER_20°`, `F_20°` (location-aware detection: a
//!   true positive needs the class to match and the angular distance to be ≤ 20°), `LE_CD`,
//!   `LR_CD` (class-dependent localization, no threshold), and the SED / DOA / SELD errors
//!   of thesis Eq. 6.9–6.11. The counting follows the reference implementation of the DCASE
//!   2021 task 3 baseline (`SELD_evaluation_metrics.py`, Mesaros et al. 2019 with the
//!   multi-instance extension of Politis et al. 2020):
//!   * per segment and class, the number of reference (predicted) tracks is the largest
//!     number of same-class rows in one frame of the segment;
//!   * in every frame where both are active, reference and predicted directions of the class
//!     are paired by the Hungarian algorithm ([`hungarian`], implemented here); a reference
//!     track is the row's position among that frame's rows of the class (the label format
//!     carries no track ids); each matched track's distance is averaged over its frames;
//!   * a matched track adds its mean distance to `LE` and counts as a localization true
//!     positive; it is a detection TP when the mean distance ≤ 20°, else a detection FP;
//!   * surplus predicted tracks are FPs, missing ones FNs; a class present in both but never
//!     in the same frame counts the predicted track count as FNs (as the reference code);
//!   * per segment, `S = min(FP, FN)`, `D = max(0, FN − FP)`, `I = max(0, FP − FN)`.
//!
//!   Micro averaging (the default, thesis Eq. 6.1–6.2) pools counts over classes;
//!   [`Averaging::Macro`] computes F, LE and LR per class and averages them over the classes
//!   that occur in the reference or prediction (ER stays pooled, as in DCASE 2022).
//! - **Location-unaware segment SED** ([`SedScores`], §6.1.1): a class is active in a segment
//!   when it is active in any of its frames; Eq. 6.1–6.5.
//! - **Frame-wise DOA** ([`DoaScores`], §6.1.2): per frame all reference and predicted
//!   directions (any class) are Hungarian-matched; `LE` = mean matched angle; `LR` = share of
//!   frames whose number of estimates equals the number of references (frames where both are
//!   empty count as equal, as in DCASE 2019).
//! - **Front/back confusion** (docs/CONVENTIONS.md §9, meant for Test-H): over frame-wise
//!   same-class matched pairs whose reference azimuth θ lies more than 10° from ±90°, the
//!   share whose estimate θ̂ is closer (in azimuth) to 180° − θ than to θ.
//! - **Cone of confusion** ([`ConeScores`]): the same pairs (all azimuths) in interaural-polar
//!   coordinates. The lateral angle `λ = asin x` (−90° left ear … +90° right ear) is what
//!   ITD and ILD tell; the polar angle `ψ = atan2(z, y)` (0° front, 90° up, ±180° back) is
//!   where on that cone the source sits, which only the ears' spectral (pinna) cues tell.
//!   Reported: the mean lateral error `|λ̂ − λ|`, the mean outward lateral shift
//!   `|λ̂| − |λ|` (positive: estimates pushed towards the ears, what a network that knows the
//!   cone but averages over it produces, since the mean of a cone's directions points along
//!   the interaural axis), and the mean polar error (wrapped to [0°, 180°]) over references
//!   with `|λ| ≤` [`MetricsConfig::polar_lateral_limit`] (60°; the cone shrinks to a point at
//!   the ears, where the polar angle means nothing).
//!
//! Degenerate cases never give NaN: with no reference at all, ER divides by 1 (so each
//! insertion adds 1), F is 1 when there is nothing to find and nothing was predicted, LE is
//! 0 when there was nothing to localize and nothing predicted and 180° (the DCASE
//! convention) when there were tracks but none matched, LR is 1 without reference tracks.

use serde::{Deserialize, Serialize};

use crate::data::labels::LabelRow;
use crate::geometry::interaural_polar;

/// Label frames (100 ms) per evaluation segment (1 s).
pub const FRAMES_PER_SEGMENT: u32 = 10;
/// Number of classes (docs/CONVENTIONS.md §3).
pub use crate::N_CLASSES;

/// How the joint metrics average over classes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Averaging {
    /// Counts pooled over classes (thesis Eq. 6.1–6.2, DCASE 2021).
    #[default]
    Micro,
    /// F, LE, LR per class, then their mean (ER pooled).
    Macro,
}

/// Settings of the evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MetricsConfig {
    /// Angular threshold of the location-aware detection, degrees (20).
    pub doa_threshold: f64,
    /// Label frames per segment (10 = 1 s).
    pub frames_per_segment: u32,
    pub averaging: Averaging,
    /// Front/back confusion ignores references within this many degrees of ±90° (10).
    pub lateral_exclusion: f64,
    /// The polar error of [`ConeScores`] counts references with a lateral angle of at most
    /// this many degrees (60).
    #[serde(default = "default_polar_lateral_limit")]
    pub polar_lateral_limit: f64,
}

fn default_polar_lateral_limit() -> f64 {
    60.0
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            doa_threshold: 20.0,
            frames_per_segment: FRAMES_PER_SEGMENT,
            averaging: Averaging::Micro,
            lateral_exclusion: 10.0,
            polar_lateral_limit: default_polar_lateral_limit(),
        }
    }
}

/// Location-aware detection and class-dependent localization (DCASE 2021), with the
/// thesis's combined errors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointScores {
    /// Location-aware error rate `ER_20°`.
    pub er: f64,
    /// Location-aware F-score `F_20°` in [0, 1].
    pub f: f64,
    /// Class-dependent localization error `LE_CD`, degrees.
    pub le: f64,
    /// Class-dependent localization recall `LR_CD` in [0, 1].
    pub lr: f64,
    /// `(ER + 1 − F) / 2` (Eq. 6.9).
    pub sed_error: f64,
    /// `(LE/180 + 1 − LR) / 2` (Eq. 6.10).
    pub doa_error: f64,
    /// `(SED error + DOA error) / 2` (Eq. 6.11).
    pub seld_error: f64,
}

impl JointScores {
    fn new(er: f64, f: f64, le: f64, lr: f64) -> Self {
        let sed_error = (er + 1.0 - f) / 2.0;
        let doa_error = (le / 180.0 + 1.0 - lr) / 2.0;
        Self { er, f, le, lr, sed_error, doa_error, seld_error: (sed_error + doa_error) / 2.0 }
    }
}

/// Location-unaware segment-based detection (§6.1.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SedScores {
    pub er: f64,
    pub f: f64,
    pub tp: u64,
    pub fp: u64,
    pub fn_: u64,
    pub substitutions: u64,
    pub deletions: u64,
    pub insertions: u64,
    pub n_ref: u64,
}

/// Frame-wise, class-independent localization (§6.1.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DoaScores {
    /// Mean angle of the matched pairs, degrees (0 when none).
    pub le: f64,
    /// Share of frames whose estimate count equals the reference count.
    pub lr: f64,
    pub matched_pairs: u64,
    pub frames: u64,
}

/// Everything [`SeldAccumulator::scores`] reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    pub joint: JointScores,
    pub sed: SedScores,
    pub doa: DoaScores,
    /// Share of the considered pairs that are front/back confused; `None` when no pair
    /// qualified (e.g. only lateral references).
    pub front_back_confusion: Option<f64>,
    /// Pairs the front/back rate was computed over.
    pub front_back_pairs: u64,
    /// The same-class pairs in interaural-polar coordinates (lateral vs polar error).
    #[serde(default)]
    pub cone: ConeScores,
    /// The raw joint counts (pooled over classes).
    pub counts: JointCounts,
}

/// Frame-wise same-class matched pairs split into the lateral angle (interaural cues) and
/// the polar angle on the cone of confusion (spectral cues); see the module notes.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ConeScores {
    /// Same-class matched pairs (frame-wise), all directions.
    pub pairs: u64,
    /// Mean `|λ̂ − λ|`, degrees (0 without pairs).
    pub lateral_error: f64,
    /// Mean `|λ̂| − |λ|`, degrees: positive when estimates lean towards the ears.
    pub lateral_outward: f64,
    /// Pairs whose reference lies within [`MetricsConfig::polar_lateral_limit`] of the median
    /// plane.
    pub polar_pairs: u64,
    /// Mean wrapped `|ψ̂ − ψ|` over those pairs, degrees; `None` without such a pair.
    pub polar_error: Option<f64>,
}

/// Raw counts of the joint metrics (DCASE 2021 naming).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointCounts {
    pub tp: u64,
    pub fp: u64,
    pub fn_: u64,
    pub substitutions: u64,
    pub deletions: u64,
    pub insertions: u64,
    pub n_ref: u64,
    /// Sum of the matched tracks' mean distances, degrees.
    pub total_de: f64,
    pub de_tp: u64,
    pub de_fp: u64,
    pub de_fn: u64,
}

/// Collects reference/prediction pairs of recordings and computes [`Scores`].
#[derive(Debug, Clone)]
pub struct SeldAccumulator {
    config: MetricsConfig,
    /// Per-class joint counts (`s`, `d`, `i` are kept in `pooled` only).
    per_class: [JointCounts; N_CLASSES],
    pooled: JointCounts,
    sed: SedScores,
    doa_sum: f64,
    doa_pairs: u64,
    doa_good_frames: u64,
    frames: u64,
    fb_confused: u64,
    fb_pairs: u64,
    cone_pairs: u64,
    lateral_sum: f64,
    outward_sum: f64,
    polar_pairs: u64,
    polar_sum: f64,
}

impl Default for SeldAccumulator {
    fn default() -> Self {
        Self::new(MetricsConfig::default())
    }
}

/// The rows of one frame, grouped by class: `(class, directions)` with directions as
/// (azimuth, elevation) degrees in input order.
type FrameRows = Vec<(u8, Vec<(f64, f64)>)>;

impl SeldAccumulator {
    pub fn new(config: MetricsConfig) -> Self {
        Self {
            config,
            per_class: [JointCounts::default(); N_CLASSES],
            pooled: JointCounts::default(),
            sed: SedScores {
                er: 0.0,
                f: 0.0,
                tp: 0,
                fp: 0,
                fn_: 0,
                substitutions: 0,
                deletions: 0,
                insertions: 0,
                n_ref: 0,
            },
            doa_sum: 0.0,
            doa_pairs: 0,
            doa_good_frames: 0,
            frames: 0,
            fb_confused: 0,
            fb_pairs: 0,
            cone_pairs: 0,
            lateral_sum: 0.0,
            outward_sum: 0.0,
            polar_pairs: 0,
            polar_sum: 0.0,
        }
    }

    pub fn config(&self) -> &MetricsConfig {
        &self.config
    }

    /// Adds one recording. `n_frames` is its length in label frames (e.g. 600 for 60 s);
    /// `None` takes the last frame present in either list. Rows beyond `n_frames` still count
    /// (the length only extends the frame-wise recall's denominator). Rows with a class
    /// outside 0–11 are ignored.
    pub fn add(&mut self, reference: &[LabelRow], prediction: &[LabelRow], n_frames: Option<u32>) {
        let last = reference.iter().chain(prediction).map(|r| r.frame + 1).max().unwrap_or(0);
        let n_frames = n_frames.unwrap_or(0).max(last);
        let fps = self.config.frames_per_segment.max(1);
        let n_segments = n_frames.div_ceil(fps);
        let gt = group(reference, n_frames);
        let pr = group(prediction, n_frames);

        self.add_frames(&gt, &pr);
        for s in 0..n_segments {
            let lo = (s * fps) as usize;
            let hi = ((s + 1) * fps).min(n_frames) as usize;
            self.add_segment(&gt[lo..hi], &pr[lo..hi], lo);
        }
    }

    /// Frame-wise DOA (§6.1.2), the cone-of-confusion errors and front/back confusion.
    fn add_frames(&mut self, gt: &[FrameRows], pr: &[FrameRows]) {
        for (g, p) in gt.iter().zip(pr) {
            self.frames += 1;
            let ng: usize = g.iter().map(|(_, d)| d.len()).sum();
            let np: usize = p.iter().map(|(_, d)| d.len()).sum();
            if ng == np {
                self.doa_good_frames += 1;
            }
            if ng > 0 && np > 0 {
                let gd: Vec<(f64, f64)> = g.iter().flat_map(|(_, d)| d.iter().copied()).collect();
                let pd: Vec<(f64, f64)> = p.iter().flat_map(|(_, d)| d.iter().copied()).collect();
                for (_, _, dist) in match_directions(&gd, &pd) {
                    self.doa_sum += dist;
                    self.doa_pairs += 1;
                }
            }
            for (class, gd) in g {
                let Some((_, pd)) = p.iter().find(|(c, _)| c == class) else { continue };
                for (i, j, _) in match_directions(gd, pd) {
                    let ((lat, pol), (lat_e, pol_e)) = (interaural_polar(gd[i]), interaural_polar(pd[j]));
                    self.cone_pairs += 1;
                    self.lateral_sum += (lat_e - lat).abs();
                    self.outward_sum += lat_e.abs() - lat.abs();
                    if lat.abs() <= self.config.polar_lateral_limit {
                        self.polar_pairs += 1;
                        self.polar_sum += azimuth_gap(pol_e, pol);
                    }
                    let theta = gd[i].0;
                    if ((theta.abs() - 90.0).abs()) <= self.config.lateral_exclusion {
                        continue;
                    }
                    self.fb_pairs += 1;
                    let est = pd[j].0;
                    if azimuth_gap(est, 180.0 - theta) < azimuth_gap(est, theta) {
                        self.fb_confused += 1;
                    }
                }
            }
        }
    }

    /// One segment (frames `lo..` of the recording): location-aware joint counts per class and
    /// the location-unaware segment SED.
    fn add_segment(&mut self, gt: &[FrameRows], pr: &[FrameRows], lo: usize) {
        let (mut loc_fp, mut loc_fn) = (0u64, 0u64);
        let (mut seg_tp, mut seg_fp, mut seg_fn, mut seg_nref) = (0u64, 0u64, 0u64, 0u64);
        for class in 0..N_CLASSES as u8 {
            // Frames of the segment where the class is active: (frame, directions).
            let gf = class_frames(gt, class, lo);
            let pf = class_frames(pr, class, lo);
            let (g_on, p_on) = (!gf.is_empty(), !pf.is_empty());
            // Location-unaware segment SED.
            match (g_on, p_on) {
                (true, true) => seg_tp += 1,
                (true, false) => seg_fn += 1,
                (false, true) => seg_fp += 1,
                (false, false) => {}
            }
            seg_nref += u64::from(g_on);

            let c = &mut self.per_class[usize::from(class)];
            let nb_gt = gf.iter().map(|(_, d)| d.len() as u64).max().unwrap_or(0);
            let nb_pred = pf.iter().map(|(_, d)| d.len() as u64).max().unwrap_or(0);
            c.n_ref += nb_gt;
            match (g_on, p_on) {
                (true, true) => {
                    // Track id = position of the row among the frame's rows of the class.
                    let mut track_sum: Vec<f64> = vec![0.0; nb_gt as usize];
                    let mut track_cnt: Vec<u64> = vec![0; nb_gt as usize];
                    for (frame, gd) in &gf {
                        let Some((_, pd)) = pf.iter().find(|(f, _)| f == frame) else { continue };
                        for (i, _, dist) in match_directions(gd, pd) {
                            track_sum[i] += dist;
                            track_cnt[i] += 1;
                        }
                    }
                    let matched: Vec<f64> =
                        track_sum.iter().zip(&track_cnt).filter(|(_, n)| **n > 0).map(|(s, n)| s / *n as f64).collect();
                    if matched.is_empty() {
                        // No common frame: the reference code counts the predicted tracks as misses.
                        loc_fn += nb_pred;
                        c.fn_ += nb_pred;
                        c.de_fn += nb_pred;
                    } else {
                        for avg in matched {
                            c.total_de += avg;
                            c.de_tp += 1;
                            if avg <= self.config.doa_threshold {
                                c.tp += 1;
                            } else {
                                loc_fp += 1;
                                c.fp += 1;
                            }
                        }
                        if nb_pred > nb_gt {
                            let extra = nb_pred - nb_gt;
                            loc_fp += extra;
                            c.fp += extra;
                            c.de_fp += extra;
                        } else if nb_pred < nb_gt {
                            let missing = nb_gt - nb_pred;
                            loc_fn += missing;
                            c.fn_ += missing;
                            c.de_fn += missing;
                        }
                    }
                }
                (true, false) => {
                    loc_fn += nb_gt;
                    c.fn_ += nb_gt;
                    c.de_fn += nb_gt;
                }
                (false, true) => {
                    loc_fp += nb_pred;
                    c.fp += nb_pred;
                    c.de_fp += nb_pred;
                }
                (false, false) => {}
            }
        }
        self.pooled.substitutions += loc_fp.min(loc_fn);
        self.pooled.deletions += loc_fn.saturating_sub(loc_fp);
        self.pooled.insertions += loc_fp.saturating_sub(loc_fn);

        self.sed.tp += seg_tp;
        self.sed.fp += seg_fp;
        self.sed.fn_ += seg_fn;
        self.sed.n_ref += seg_nref;
        self.sed.substitutions += seg_fn.min(seg_fp);
        self.sed.deletions += seg_fn.saturating_sub(seg_fp);
        self.sed.insertions += seg_fp.saturating_sub(seg_fn);
    }

    /// The raw joint counts pooled over classes.
    pub fn counts(&self) -> JointCounts {
        let mut t = self.pooled;
        for c in &self.per_class {
            t.tp += c.tp;
            t.fp += c.fp;
            t.fn_ += c.fn_;
            t.n_ref += c.n_ref;
            t.total_de += c.total_de;
            t.de_tp += c.de_tp;
            t.de_fp += c.de_fp;
            t.de_fn += c.de_fn;
        }
        t
    }

    /// The scores of everything added so far.
    pub fn scores(&self) -> Scores {
        let t = self.counts();
        let er = (t.substitutions + t.deletions + t.insertions) as f64 / t.n_ref.max(1) as f64;
        let joint = match self.config.averaging {
            Averaging::Micro => JointScores::new(er, f_score(t.tp, t.fp, t.fn_), loc_error(&t), loc_recall(&t)),
            Averaging::Macro => {
                let used: Vec<&JointCounts> =
                    self.per_class.iter().filter(|c| c.n_ref + c.fp + c.de_fp + c.de_tp > 0).collect();
                if used.is_empty() {
                    JointScores::new(er, 1.0, 0.0, 1.0)
                } else {
                    let n = used.len() as f64;
                    let f = used.iter().map(|c| f_score(c.tp, c.fp, c.fn_)).sum::<f64>() / n;
                    let le = used.iter().map(|c| loc_error(c)).sum::<f64>() / n;
                    let lr = used.iter().map(|c| loc_recall(c)).sum::<f64>() / n;
                    JointScores::new(er, f, le, lr)
                }
            }
        };
        let mut sed = self.sed;
        sed.er = (sed.substitutions + sed.deletions + sed.insertions) as f64 / sed.n_ref.max(1) as f64;
        sed.f = f_score(sed.tp, sed.fp, sed.fn_);
        let doa = DoaScores {
            le: if self.doa_pairs == 0 { 0.0 } else { self.doa_sum / self.doa_pairs as f64 },
            lr: if self.frames == 0 { 1.0 } else { self.doa_good_frames as f64 / self.frames as f64 },
            matched_pairs: self.doa_pairs,
            frames: self.frames,
        };
        Scores {
            joint,
            sed,
            doa,
            front_back_confusion: (self.fb_pairs > 0).then(|| self.fb_confused as f64 / self.fb_pairs as f64),
            front_back_pairs: self.fb_pairs,
            cone: ConeScores {
                pairs: self.cone_pairs,
                lateral_error: if self.cone_pairs == 0 { 0.0 } else { self.lateral_sum / self.cone_pairs as f64 },
                lateral_outward: if self.cone_pairs == 0 { 0.0 } else { self.outward_sum / self.cone_pairs as f64 },
                polar_pairs: self.polar_pairs,
                polar_error: (self.polar_pairs > 0).then(|| self.polar_sum / self.polar_pairs as f64),
            },
            counts: t,
        }
    }
}

/// Scores of one reference/prediction pair with the default configuration.
pub fn evaluate(reference: &[LabelRow], prediction: &[LabelRow], n_frames: Option<u32>) -> Scores {
    let mut acc = SeldAccumulator::default();
    acc.add(reference, prediction, n_frames);
    acc.scores()
}

fn f_score(tp: u64, fp: u64, fn_: u64) -> f64 {
    let den = tp as f64 + 0.5 * (fp + fn_) as f64;
    if den == 0.0 {
        1.0
    } else {
        tp as f64 / den
    }
}

fn loc_error(c: &JointCounts) -> f64 {
    if c.de_tp > 0 {
        c.total_de / c.de_tp as f64
    } else if c.de_fn + c.de_fp > 0 {
        180.0
    } else {
        0.0
    }
}

fn loc_recall(c: &JointCounts) -> f64 {
    let den = c.de_tp + c.de_fn;
    if den == 0 {
        1.0
    } else {
        c.de_tp as f64 / den as f64
    }
}

/// Rows grouped by frame (index = frame), then by class in first-seen order.
fn group(rows: &[LabelRow], n_frames: u32) -> Vec<FrameRows> {
    let mut frames: Vec<FrameRows> = vec![Vec::new(); n_frames as usize];
    for r in rows {
        if usize::from(r.class) >= N_CLASSES {
            continue;
        }
        let Some(f) = frames.get_mut(r.frame as usize) else { continue };
        let dir = (f64::from(r.azimuth), f64::from(r.elevation));
        match f.iter_mut().find(|(c, _)| *c == r.class) {
            Some((_, d)) => d.push(dir),
            None => f.push((r.class, vec![dir])),
        }
    }
    frames
}

/// `(absolute frame, directions)` of one class over a slice of frames starting at `offset`.
fn class_frames(frames: &[FrameRows], class: u8, offset: usize) -> Vec<(usize, &[(f64, f64)])> {
    frames
        .iter()
        .enumerate()
        .filter_map(|(i, f)| f.iter().find(|(c, _)| *c == class).map(|(_, d)| (offset + i, d.as_slice())))
        .collect()
}

/// Great-circle angle between two (azimuth, elevation) directions in degrees, as
/// `2·atan2(|u − v|, |u + v|)` of the unit vectors: exactly 0 for equal directions and
/// accurate near 0° and 180° (where `acos` of the dot product loses digits).
pub fn angular_distance(a: (f64, f64), b: (f64, f64)) -> f64 {
    let unit = |(az, el): (f64, f64)| {
        let (t, p) = (az.to_radians(), el.to_radians());
        [p.cos() * t.sin(), p.cos() * t.cos(), p.sin()]
    };
    let (u, v) = (unit(a), unit(b));
    let d = ((u[0] - v[0]).powi(2) + (u[1] - v[1]).powi(2) + (u[2] - v[2]).powi(2)).sqrt();
    let s = ((u[0] + v[0]).powi(2) + (u[1] + v[1]).powi(2) + (u[2] + v[2]).powi(2)).sqrt();
    (2.0 * d.atan2(s)).to_degrees()
}

/// Absolute azimuth difference in degrees, wrapped into [0, 180].
pub fn azimuth_gap(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// Hungarian matching of reference to predicted directions by angular distance:
/// `(reference index, prediction index, degrees)` for `min(len)` pairs.
fn match_directions(gt: &[(f64, f64)], pred: &[(f64, f64)]) -> Vec<(usize, usize, f64)> {
    if gt.is_empty() || pred.is_empty() {
        return Vec::new();
    }
    if gt.len() == 1 && pred.len() == 1 {
        return vec![(0, 0, angular_distance(gt[0], pred[0]))];
    }
    let cost: Vec<Vec<f64>> = gt.iter().map(|g| pred.iter().map(|p| angular_distance(*g, *p)).collect()).collect();
    hungarian(&cost).into_iter().map(|(i, j)| (i, j, cost[i][j])).collect()
}

/// Minimum-cost assignment on a rectangular cost matrix (rows × columns, finite costs):
/// returns `min(rows, cols)` pairs `(row, col)`, sorted by row. The O(n²m) shortest
/// augmenting path method with potentials (Kuhn–Munkres; the same result as SciPy's
/// `linear_sum_assignment`, up to ties).
pub fn hungarian(cost: &[Vec<f64>]) -> Vec<(usize, usize)> {
    let n_rows = cost.len();
    let n_cols = cost.first().map_or(0, Vec::len);
    if n_rows == 0 || n_cols == 0 {
        return Vec::new();
    }
    // Work with rows ≤ columns.
    let transposed = n_rows > n_cols;
    let (n, m) = if transposed { (n_cols, n_rows) } else { (n_rows, n_cols) };
    let at = |i: usize, j: usize| -> f64 {
        let v = if transposed { cost[j][i] } else { cost[i][j] };
        if v.is_finite() {
            v
        } else {
            1e12
        }
    };
    // 1-based arrays, index 0 is the virtual start.
    let (mut u, mut v) = (vec![0.0f64; n + 1], vec![0.0f64; m + 1]);
    let mut p = vec![0usize; m + 1]; // p[j] = row matched to column j
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if !used[j] {
                    let cur = at(i0 - 1, j - 1) - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut pairs: Vec<(usize, usize)> = (1..=m)
        .filter(|&j| p[j] != 0)
        .map(|j| if transposed { (j - 1, p[j] - 1) } else { (p[j] - 1, j - 1) })
        .collect();
    pairs.sort_unstable();
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(frame: u32, class: u8, az: i32, el: i32) -> LabelRow {
        LabelRow { frame, class, azimuth: az, elevation: el }
    }

    /// Class `class` active over `frames` at one direction.
    fn event(frames: std::ops::Range<u32>, class: u8, az: i32, el: i32) -> Vec<LabelRow> {
        frames.map(|f| row(f, class, az, el)).collect()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn perfect_prediction() {
        let mut r = event(0..30, 3, 40, 10);
        r.extend(event(5..12, 7, -150, -30));
        let s = evaluate(&r, &r, Some(40));
        assert_eq!((s.joint.er, s.joint.f, s.joint.le, s.joint.lr), (0.0, 1.0, 0.0, 1.0));
        assert_eq!((s.joint.sed_error, s.joint.doa_error, s.joint.seld_error), (0.0, 0.0, 0.0));
        assert_eq!((s.sed.er, s.sed.f), (0.0, 1.0));
        assert_eq!((s.doa.le, s.doa.lr), (0.0, 1.0));
        // Segments 0,1,2 for class 3 and 0,1 for class 7: five reference tracks.
        assert_eq!(s.counts.n_ref, 5);
        assert_eq!(s.counts.tp, 5);
    }

    #[test]
    fn thirty_degrees_off_is_a_location_miss_but_counts_in_le() {
        let r = event(0..10, 1, 0, 0);
        let p = event(0..10, 1, 30, 0);
        let s = evaluate(&r, &p, Some(10));
        // One reference track, matched at 30° > 20°: a detection FP, no FN → one insertion.
        assert_eq!((s.counts.tp, s.counts.fp, s.counts.fn_), (0, 1, 0));
        assert_eq!((s.counts.substitutions, s.counts.deletions, s.counts.insertions), (0, 0, 1));
        assert!(close(s.joint.er, 1.0));
        assert!(close(s.joint.f, 0.0));
        assert!((s.joint.le - 30.0).abs() < 1e-9);
        assert!(close(s.joint.lr, 1.0));
        // Location-unaware SED does not care.
        assert_eq!((s.sed.er, s.sed.f), (0.0, 1.0));
        assert!((s.doa.le - 30.0).abs() < 1e-9);
        // SED error (1 + 1 − 0)/2 = 1; DOA error (30/180 + 0)/2; SELD the mean.
        assert!(close(s.joint.sed_error, 1.0));
        assert!(close(s.joint.doa_error, 30.0 / 360.0));
        assert!(close(s.joint.seld_error, (1.0 + 30.0 / 360.0) / 2.0));
        // 19° off is a hit.
        let s = evaluate(&r, &event(0..10, 1, 19, 0), Some(10));
        assert_eq!((s.counts.tp, s.joint.er, s.joint.f), (1, 0.0, 1.0));
    }

    #[test]
    fn track_distance_is_averaged_over_frames() {
        // 5 frames exact, 5 frames 30° off: mean 15° ≤ 20° → a hit with LE 15.
        let r = event(0..10, 2, 0, 0);
        let mut p = event(0..5, 2, 0, 0);
        p.extend(event(5..10, 2, 0, 30));
        let s = evaluate(&r, &p, None);
        assert_eq!(s.counts.tp, 1);
        assert!((s.joint.le - 15.0).abs() < 1e-9);
    }

    #[test]
    fn insertion_deletion_substitution() {
        // Segment 0: class 0 reference, class 5 predicted → FN 1 + FP 1 → one substitution.
        // Segment 1: class 1 reference, nothing predicted → deletion.
        // Segment 2: nothing in reference, class 4 predicted → insertion.
        // Segment 3: class 2 reference, class 2 + class 6 predicted → TP + insertion.
        let mut r = event(0..10, 0, 0, 0);
        r.extend(event(10..20, 1, 90, 0));
        r.extend(event(30..40, 2, -90, 0));
        let mut p = event(0..10, 5, 0, 0);
        p.extend(event(20..25, 4, 0, 0));
        p.extend(event(30..40, 2, -90, 0));
        p.extend(event(32..33, 6, 10, 0));
        let s = evaluate(&r, &p, Some(40));
        let c = s.counts;
        assert_eq!(c.n_ref, 3);
        assert_eq!((c.tp, c.fp, c.fn_), (1, 3, 2));
        assert_eq!((c.substitutions, c.deletions, c.insertions), (1, 1, 2));
        assert!(close(s.joint.er, 4.0 / 3.0));
        assert!(close(s.joint.f, 1.0 / (1.0 + 0.5 * 5.0)));
        // LE over the one matched track (0°); LR = 1 TP / (1 TP + 2 FN).
        assert!(close(s.joint.le, 0.0));
        assert!(close(s.joint.lr, 1.0 / 3.0));
        // Location-unaware: identical counting here (class-level per segment).
        assert_eq!((s.sed.tp, s.sed.fp, s.sed.fn_), (1, 3, 2));
        assert_eq!((s.sed.substitutions, s.sed.deletions, s.sed.insertions), (1, 1, 2));
    }

    #[test]
    fn empty_reference() {
        let s = evaluate(&[], &[], Some(600));
        assert_eq!((s.joint.er, s.joint.f, s.joint.le, s.joint.lr, s.joint.seld_error), (0.0, 1.0, 0.0, 1.0, 0.0));
        assert_eq!(s.doa.lr, 1.0, "empty frames have equal counts");
        let p = event(0..3, 9, 0, 0);
        let s = evaluate(&[], &p, Some(600));
        assert_eq!((s.counts.insertions, s.counts.fp), (1, 1));
        assert!(close(s.joint.er, 1.0)); // N = 0 divides by 1
        assert!(close(s.joint.f, 0.0));
        assert!(close(s.joint.le, 180.0));
        assert!(close(s.joint.lr, 1.0));
        assert!(close(s.doa.lr, 597.0 / 600.0));
        assert!(s.joint.seld_error.is_finite());
        // And the other way round: nothing predicted.
        let s = evaluate(&p, &[], Some(600));
        assert_eq!((s.counts.deletions, s.joint.er, s.joint.f, s.joint.le, s.joint.lr), (1, 1.0, 0.0, 180.0, 0.0));
    }

    #[test]
    fn azimuth_wraps_at_180() {
        // 175° vs −175° are 10° apart, not 350°.
        let r = event(0..10, 4, 175, 0);
        let p = event(0..10, 4, -175, 0);
        let s = evaluate(&r, &p, None);
        assert_eq!(s.counts.tp, 1);
        assert!((s.joint.le - 10.0).abs() < 1e-9);
        assert!(close(azimuth_gap(179.0, -179.0), 2.0));
        assert!(close(azimuth_gap(-90.0, 270.0), 0.0));
    }

    #[test]
    fn same_class_instances_are_hungarian_matched() {
        // Two dogs at −60° and +60°, predicted in the opposite order (row order is the track
        // id). The matching must pair by distance, not by row order.
        let mut r = Vec::new();
        let mut p = Vec::new();
        for f in 0..10 {
            r.push(row(f, 4, -60, 0));
            r.push(row(f, 4, 60, 0));
            p.push(row(f, 4, 62, 0));
            p.push(row(f, 4, -55, 0));
        }
        let s = evaluate(&r, &p, None);
        assert_eq!(s.counts.n_ref, 2);
        assert_eq!(s.counts.tp, 2);
        assert!((s.joint.le - 3.5).abs() < 1e-9, "mean of 5° and 2°: {}", s.joint.le);
        // One dog predicted only: one matched track and one FN.
        let p1: Vec<LabelRow> = (0..10).map(|f| row(f, 4, 61, 0)).collect();
        let s = evaluate(&r, &p1, None);
        assert_eq!((s.counts.tp, s.counts.fn_, s.counts.deletions), (1, 1, 1));
        assert!((s.joint.le - 1.0).abs() < 1e-9);
    }

    #[test]
    fn no_common_frame_counts_predicted_tracks_as_misses() {
        // Reference in frames 0–4, prediction in frames 5–9 of the same segment.
        let s = evaluate(&event(0..5, 8, 0, 0), &event(5..10, 8, 0, 0), None);
        assert_eq!((s.counts.tp, s.counts.fn_, s.counts.fp, s.counts.de_tp), (0, 1, 0, 0));
        assert_eq!(s.sed.tp, 1, "location-unaware: same class in the segment is a hit");
    }

    #[test]
    fn macro_averages_per_class() {
        // Class 0 perfect in 2 segments, class 1 localized 30° off in 1 segment.
        let mut r = event(0..20, 0, 0, 0);
        r.extend(event(0..10, 1, 0, 0));
        let mut p = event(0..20, 0, 0, 0);
        p.extend(event(0..10, 1, 30, 0));
        let mut acc = SeldAccumulator::new(MetricsConfig { averaging: Averaging::Macro, ..Default::default() });
        acc.add(&r, &p, None);
        let m = acc.scores().joint;
        assert!(close(m.f, 0.5)); // (1 + 0) / 2
        assert!((m.le - 15.0).abs() < 1e-9); // (0 + 30) / 2
        let micro = evaluate(&r, &p, None).joint;
        assert!(close(micro.f, 2.0 / (2.0 + 0.5)));
        assert!((micro.le - 10.0).abs() < 1e-9); // (0 + 0 + 30) / 3
        assert!(close(m.er, micro.er));
    }

    #[test]
    fn framewise_doa_is_class_independent() {
        // Wrong class, right direction: frame-wise LE 0 and LR 1, joint metrics all wrong.
        let s = evaluate(&event(0..10, 0, 45, 0), &event(0..10, 1, 45, 0), None);
        assert_eq!((s.doa.le, s.doa.lr), (0.0, 1.0));
        assert_eq!((s.joint.f, s.joint.lr), (0.0, 0.0));
        // One frame with an extra estimate: LR 9/10.
        let mut p = event(0..10, 0, 45, 0);
        p.push(row(3, 5, 0, 0));
        let s = evaluate(&event(0..10, 0, 45, 0), &p, None);
        assert!(close(s.doa.lr, 0.9));
    }

    #[test]
    fn front_back_confusion() {
        // θ = 30° predicted at 150° (its mirror) → confused; θ = −20° at −25° → fine;
        // θ = 85° (within 10° of 90°) is not considered.
        let mut r = event(0..10, 0, 30, 0);
        r.extend(event(0..10, 1, -20, 0));
        r.extend(event(0..10, 2, 85, 0));
        let mut p = event(0..10, 0, 150, 0);
        p.extend(event(0..10, 1, -25, 0));
        p.extend(event(0..10, 2, 95, 0));
        let s = evaluate(&r, &p, None);
        assert_eq!(s.front_back_pairs, 20);
        assert!(close(s.front_back_confusion.unwrap_or(f64::NAN), 0.5));
        // Back source θ = −160° predicted at −20° (mirror 180 − (−160) = 340 = −20): confused.
        let s = evaluate(&event(0..4, 3, -160, 0), &event(0..4, 3, -20, 0), None);
        assert_eq!(s.front_back_confusion, Some(1.0));
        assert_eq!(evaluate(&event(0..4, 3, 90, 0), &event(0..4, 3, 90, 0), None).front_back_confusion, None);
    }

    #[test]
    fn cone_scores_separate_lateral_from_polar_errors() {
        // A front/back mirror (30° → 150°): same cone, lateral error 0, polar error 180°.
        let s = evaluate(&event(0..10, 0, 30, 0), &event(0..10, 0, 150, 0), None);
        assert_eq!((s.cone.pairs, s.cone.polar_pairs), (10, 10));
        assert!(close(s.cone.lateral_error, 0.0) && close(s.cone.lateral_outward, 0.0));
        assert!(close(s.cone.polar_error.unwrap_or(f64::NAN), 180.0));
        // The cone collapse: a source at 30° reported at the right ear (90°): lateral
        // error and outward shift 60°, polar error 0 (the polar angle at the ear is 0 here).
        let s = evaluate(&event(0..10, 0, 30, 0), &event(0..10, 0, 90, 0), None);
        assert!(close(s.cone.lateral_error, 60.0) && close(s.cone.lateral_outward, 60.0));
        // Inward (−45° reported at −15°): outward −30°. Up/down in the median plane
        // (el 20° → −20°): lateral 0, polar 40°. Both in one accumulator: means of the pairs.
        let mut r = event(0..10, 0, -45, 0);
        r.extend(event(0..10, 1, 0, 20));
        let mut p = event(0..10, 0, -15, 0);
        p.extend(event(0..10, 1, 0, -20));
        let s = evaluate(&r, &p, None);
        assert!(close(s.cone.lateral_error, 15.0) && close(s.cone.lateral_outward, -15.0));
        assert!(close(s.cone.polar_error.unwrap_or(f64::NAN), 20.0), "{:?}", s.cone);
        // References beyond 60° lateral have no polar error; no pairs → 0 and None, no NaN.
        let s = evaluate(&event(0..4, 0, 80, 0), &event(0..4, 0, 70, 0), None);
        assert_eq!((s.cone.pairs, s.cone.polar_pairs, s.cone.polar_error), (4, 0, None));
        let s = evaluate(&event(0..4, 0, 80, 0), &[], None);
        assert_eq!(s.cone, ConeScores::default());
    }

    #[test]
    fn hungarian_matches_brute_force() {
        // Deterministic pseudo-random matrices of several shapes against all permutations.
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = crate::rng::lcg(seed);
            (seed >> 33) as f64 / (1u64 << 31) as f64
        };
        for (n, m) in [(1, 1), (2, 2), (3, 3), (2, 4), (4, 2), (4, 4), (3, 5), (5, 5)] {
            for _ in 0..20 {
                let cost: Vec<Vec<f64>> = (0..n).map(|_| (0..m).map(|_| (rnd() * 100.0).round()).collect()).collect();
                let pairs = hungarian(&cost);
                assert_eq!(pairs.len(), n.min(m));
                let total: f64 = pairs.iter().map(|&(i, j)| cost[i][j]).sum();
                assert!((total - brute(&cost)).abs() < 1e-9, "{cost:?}: {pairs:?}");
            }
        }
        assert!(hungarian(&[]).is_empty());
    }

    fn brute(cost: &[Vec<f64>]) -> f64 {
        let (n, m) = (cost.len(), cost[0].len());
        let k = n.min(m);
        let mut best = f64::INFINITY;
        // Choose an injective map from the smaller side into the larger.
        fn rec(
            depth: usize,
            k: usize,
            big: usize,
            used: &mut Vec<bool>,
            acc: f64,
            f: &dyn Fn(usize, usize) -> f64,
            best: &mut f64,
        ) {
            if depth == k {
                *best = best.min(acc);
                return;
            }
            for j in 0..big {
                if !used[j] {
                    used[j] = true;
                    rec(depth + 1, k, big, used, acc + f(depth, j), f, best);
                    used[j] = false;
                }
            }
        }
        let f = |a: usize, b: usize| if n <= m { cost[a][b] } else { cost[b][a] };
        rec(0, k, n.max(m), &mut vec![false; n.max(m)], 0.0, &f, &mut best);
        best
    }
}

/// The `q`-quantile (0 ≤ q ≤ 1) of the finite values, by rank: the value at index
/// `⌊q · n⌋` (clamped to the last) of the sorted finite values, so `q = 0.5` is the upper
/// median. `None` when no value is finite. The workspace's one order statistic: timings,
/// latencies, corpus levels and the explorer's cues all use it.
pub fn quantile(values: impl IntoIterator<Item = f64>, q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    let k = ((q.clamp(0.0, 1.0) * v.len() as f64) as usize).min(v.len() - 1);
    Some(*v.select_nth_unstable_by(k, f64::total_cmp).1)
}

/// The upper median of the finite values ([`quantile`] at 0.5); `None` when none is finite.
pub fn median(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    quantile(values, 0.5)
}

#[cfg(test)]
mod order_tests {
    use super::*;

    #[test]
    fn quantiles_by_rank_over_finite_values() {
        assert_eq!(median([3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median([4.0, 1.0, 3.0, 2.0]), Some(3.0), "the upper median");
        assert_eq!(median([f64::NAN, 5.0, f64::INFINITY]), Some(5.0), "non-finite values are left out");
        assert_eq!(median(std::iter::empty()), None);
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile(v.iter().copied(), 0.95), Some(96.0));
        assert_eq!(quantile(v.iter().copied(), 1.0), Some(100.0));
        assert_eq!(quantile(v.iter().copied(), 0.0), Some(1.0));
    }
}

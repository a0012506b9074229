//! ACCDOA output coding (docs/CONVENTIONS.md §7, thesis §5.3.1): per output frame (100 ms) 36
//! values = 12 classes × (x, y, z), **class-major**: class `c` owns indices `3c, 3c+1, 3c+2`
//! (x → right, y → front, z → up, docs/CONVENTIONS.md §2). A class is active when its vector's
//! norm exceeds the threshold (0.5); its direction is the vector's azimuth and elevation.
//!
//! [`encode`] builds training targets from label rows, [`decode`] turns network outputs
//! into label rows (the prediction CSV), [`events`] groups them into events for the UI.
//! The decoding policies are named here, once: [`DEFAULT_THRESHOLD`] and [`MAX_GAP_FRAMES`];
//! [`decode_events`] applies them for `biseld infer`, the page's file analysis and its live
//! view alike.

use serde::{Deserialize, Serialize};

use crate::data::labels::LabelRow;
use crate::geometry::Direction;

/// Number of classes.
pub const N_CLASSES: usize = 12;
/// Values per output frame.
pub const N_OUTPUTS: usize = 3 * N_CLASSES;
/// The default activity threshold on the vector norm.
pub const DEFAULT_THRESHOLD: f32 = 0.5;
/// The longest run of inactive output frames (100 ms each) inside an event that is bridged:
/// one (docs/CONVENTIONS.md §7). A class that drops below the threshold for a single frame
/// stays one event; two inactive frames end it. The live view also uses it to merge a
/// continued event into its log entry.
pub const MAX_GAP_FRAMES: u32 = 1;
/// Feature frames (20 ms hop) per output frame (100 ms, the label frame): the network pools
/// time by this factor, windows and live hops are multiples of it.
pub const FRAMES_PER_OUTPUT: usize = 5;

/// One active class in one output frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub frame: u32,
    pub class: u8,
    pub direction: Direction,
    /// The vector's norm (activity, 0…√3).
    pub norm: f32,
}

/// The vector of class `c` in one frame's 36 outputs.
pub fn class_vector(frame: &[f32], class: usize) -> [f32; 3] {
    [frame[3 * class], frame[3 * class + 1], frame[3 * class + 2]]
}

fn norm(v: [f32; 3]) -> f32 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The active classes of every frame of `outputs` (`n_frames × 36`, row-major). Frame
/// indices start at `first_frame`. Non-finite values make a class inactive (never a NaN
/// direction). A trailing partial frame is ignored.
pub fn detections(outputs: &[f32], first_frame: u32, threshold: f32) -> Vec<Detection> {
    let mut out = Vec::new();
    for (t, frame) in outputs.chunks_exact(N_OUTPUTS).enumerate() {
        for c in 0..N_CLASSES {
            let v = class_vector(frame, c);
            let n = norm(v);
            if !(n.is_finite() && n > threshold) {
                continue;
            }
            if let Some(direction) = Direction::from_vector(v) {
                out.push(Detection { frame: first_frame + t as u32, class: c as u8, direction, norm: n });
            }
        }
    }
    out
}

/// Network outputs → prediction label rows (angles rounded, docs/CONVENTIONS.md §5).
pub fn decode(outputs: &[f32], first_frame: u32, threshold: f32) -> Vec<LabelRow> {
    detections(outputs, first_frame, threshold)
        .into_iter()
        .map(|d| LabelRow::new(d.frame, d.class, d.direction.azimuth, d.direction.elevation))
        .collect()
}

/// Label rows → ACCDOA targets `n_frames × 36`: the unit DOA vector of each active class,
/// zero otherwise. Rows at or after `n_frames` or with a class outside 0–11 are ignored.
/// Several rows of one class in one frame (the format allows it; ACCDOA cannot represent
/// it) give the normalized mean of their unit vectors (the first one's if they cancel).
pub fn encode(rows: &[LabelRow], n_frames: usize) -> Vec<f32> {
    let mut sum = vec![0.0f32; n_frames * N_OUTPUTS];
    let mut first: Vec<Option<[f32; 3]>> = vec![None; n_frames * N_CLASSES];
    for r in rows {
        let (f, c) = (r.frame as usize, usize::from(r.class));
        if f >= n_frames || c >= N_CLASSES {
            continue;
        }
        let v = Direction::new(r.azimuth as f32, r.elevation as f32).to_vector();
        first[f * N_CLASSES + c].get_or_insert(v);
        for k in 0..3 {
            sum[f * N_OUTPUTS + 3 * c + k] += v[k];
        }
    }
    for f in 0..n_frames {
        for c in 0..N_CLASSES {
            let Some(v0) = first[f * N_CLASSES + c] else { continue };
            let i = f * N_OUTPUTS + 3 * c;
            let v = [sum[i], sum[i + 1], sum[i + 2]];
            let n = norm(v);
            let u = if n > 1e-6 { [v[0] / n, v[1] / n, v[2] / n] } else { v0 };
            sum[i..i + 3].copy_from_slice(&u);
        }
    }
    sum
}

/// A detected sound event: consecutive active frames of one class.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub class: u8,
    /// First output frame (100 ms units).
    pub start: u32,
    /// One past the last active frame.
    pub end: u32,
    /// Direction of the mean unit vector over the active frames.
    pub direction: Direction,
    /// Mean activity (vector norm) over the active frames.
    pub confidence: f32,
    /// Per active frame: (frame, direction), for tracks and trails.
    pub track: Vec<(u32, Direction)>,
}

impl Event {
    /// Start and end in seconds.
    pub fn span_s(&self) -> (f32, f32) {
        (self.start as f32 * 0.1, self.end as f32 * 0.1)
    }
}

/// Groups detections into events: per class, runs of active frames, where gaps of up to
/// `max_gap` inactive frames are bridged. Sorted by start, class. [`decode_events`] is this
/// with the project's policy, [`MAX_GAP_FRAMES`].
pub fn events(detections: &[Detection], max_gap: u32) -> Vec<Event> {
    let mut by_class: Vec<Vec<&Detection>> = vec![Vec::new(); N_CLASSES];
    for d in detections {
        if let Some(v) = by_class.get_mut(usize::from(d.class)) {
            v.push(d);
        }
    }
    let mut out = Vec::new();
    for (class, mut ds) in by_class.into_iter().enumerate() {
        ds.sort_by_key(|d| d.frame);
        let mut run: Vec<&Detection> = Vec::new();
        for d in ds {
            if let Some(last) = run.last() {
                if d.frame == last.frame {
                    continue; // one detection per class and frame
                }
                if d.frame > last.frame + 1 + max_gap {
                    flush(class, &mut run, &mut out);
                }
            }
            run.push(d);
        }
        flush(class, &mut run, &mut out);
    }
    out.sort_by_key(|e| (e.start, e.class));
    out
}

/// The events of network outputs (`n_frames × 36`, frames from `first_frame`) at
/// `threshold`, with gaps of up to [`MAX_GAP_FRAMES`] bridged: the events the CLI prints and
/// the page shows, for files and live input alike.
pub fn decode_events(outputs: &[f32], first_frame: u32, threshold: f32) -> Vec<Event> {
    events(&detections(outputs, first_frame, threshold), MAX_GAP_FRAMES)
}

/// Closes a run of detections of `class` into an event.
fn flush(class: usize, run: &mut Vec<&Detection>, out: &mut Vec<Event>) {
    if run.is_empty() {
        return;
    }
    let mut s = [0.0f32; 3];
    for d in run.iter() {
        let v = d.direction.to_vector();
        for k in 0..3 {
            s[k] += v[k];
        }
    }
    let direction = Direction::from_vector(s).unwrap_or(run[0].direction);
    out.push(Event {
        class: class as u8,
        start: run[0].frame,
        end: run[run.len() - 1].frame + 1,
        direction,
        confidence: run.iter().map(|d| d.norm).sum::<f32>() / run.len() as f32,
        track: run.iter().map(|d| (d.frame, d.direction)).collect(),
    });
    run.clear();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame_with(class: usize, v: [f32; 3]) -> Vec<f32> {
        let mut f = vec![0.0; N_OUTPUTS];
        f[3 * class..3 * class + 3].copy_from_slice(&v);
        f
    }

    #[test]
    fn threshold_and_direction() {
        // Class 4 pointing right (x) with norm 0.6, class 7 with norm 0.4 (inactive).
        let mut f = frame_with(4, [0.6, 0.0, 0.0]);
        f[21] = 0.4;
        let rows = decode(&f, 10, DEFAULT_THRESHOLD);
        assert_eq!(rows, vec![LabelRow { frame: 10, class: 4, azimuth: 90, elevation: 0 }]);
        assert!(decode(&f, 0, 0.7).is_empty());
        // Up-and-back: y < 0, z > 0.
        let r = decode(&frame_with(0, [0.0, -0.5, 0.5]), 0, 0.5);
        assert_eq!((r[0].azimuth, r[0].elevation), (180, 45));
        // NaN is inactive, not a NaN direction.
        assert!(decode(&frame_with(1, [f32::NAN, 1.0, 0.0]), 0, 0.5).is_empty());
        // A partial frame is ignored.
        assert!(decode(&[0.9; 35], 0, 0.5).is_empty());
    }

    #[test]
    fn encode_decode_round_trip() {
        let rows = vec![
            LabelRow { frame: 0, class: 3, azimuth: -120, elevation: 30 },
            LabelRow { frame: 2, class: 11, azimuth: 45, elevation: -40 },
            LabelRow { frame: 2, class: 0, azimuth: 180, elevation: 0 },
        ];
        let t = encode(&rows, 3);
        assert_eq!(t.len(), 3 * N_OUTPUTS);
        let n: f32 = class_vector(&t[..36], 3).iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((n - 1.0).abs() < 1e-6);
        assert_eq!(t[36..72].iter().filter(|x| **x != 0.0).count(), 0, "frame 1 is silent");
        let mut back = decode(&t, 0, 0.5);
        back.sort();
        let mut want = rows.clone();
        want.sort();
        assert_eq!(back, want);
        // Out-of-range rows are ignored.
        assert!(encode(&[LabelRow { frame: 5, class: 0, azimuth: 0, elevation: 0 }], 3).iter().all(|x| *x == 0.0));
    }

    #[test]
    fn events_bridge_single_gaps() {
        let d =
            |frame: u32, class: u8, az: f32| Detection { frame, class, direction: Direction::new(az, 0.0), norm: 0.8 };
        // Class 2: frames 0,1,3 (gap of one bridged) then 6,7 (gap of two: new event).
        // Class 5: frame 1, azimuths averaged by unit vector across the ±180° seam.
        let ds = vec![
            d(0, 2, 10.0),
            d(1, 2, 20.0),
            d(3, 2, 30.0),
            d(6, 2, 0.0),
            d(7, 2, 0.0),
            d(1, 5, 170.0),
            d(2, 5, -170.0),
        ];
        let ev = events(&ds, 1);
        assert_eq!(ev.len(), 3);
        assert_eq!((ev[0].class, ev[0].start, ev[0].end), (2, 0, 4));
        assert!((ev[0].direction.azimuth - 20.0).abs() < 0.01);
        assert_eq!(ev[0].track.len(), 3);
        assert_eq!((ev[1].class, ev[1].start, ev[1].end), (5, 1, 3));
        assert!((ev[1].direction.azimuth.abs() - 180.0).abs() < 0.01, "{:?}", ev[1].direction);
        assert_eq!((ev[2].start, ev[2].end), (6, 8));
        assert_eq!(events(&ds, 0).len(), 4);
        assert!((ev[0].span_s().1 - 0.4).abs() < 1e-6);
    }

    /// The policy: one inactive output frame inside an event is bridged, two end it; frame
    /// numbers start at `first_frame`.
    #[test]
    fn decode_events_bridges_gaps_of_max_gap_frames() {
        let on = frame_with(3, [0.0, 0.9, 0.0]);
        let off = vec![0.0; N_OUTPUTS];
        let outputs: Vec<f32> = [&on, &off, &on, &off, &off, &on].into_iter().flatten().copied().collect();
        let ev = decode_events(&outputs, 10, DEFAULT_THRESHOLD);
        assert_eq!(MAX_GAP_FRAMES, 1);
        assert_eq!(ev.iter().map(|e| (e.class, e.start, e.end)).collect::<Vec<_>>(), vec![(3, 10, 13), (3, 15, 16)]);
        assert_eq!(ev, events(&detections(&outputs, 10, DEFAULT_THRESHOLD), MAX_GAP_FRAMES));
    }
}

//! Import of SOFA (AES69) HRIR files with the pure-Rust `sofar` crate (feature `sofa`).
//!
//! `sofar` parses the HDF5 container, converts spherical positions to cartesian and
//! resamples the filters (band-limited FFT resampler) to the rate we ask for: 32 kHz.
//! Its own loudness normalization is switched off; ours ([`ImportConfig::normalize`])
//! is the same for SOFA and KAIST sets.
//!
//! Coordinates: SOFA's cartesian frame is x → front, y → LEFT, z → up (its azimuth runs
//! counter-clockwise, 90° = left). Ours (docs/CONVENTIONS.md §2) is x → right, y → front, z →
//! up, so a SOFA vector (x, y, z) is our vector (−y, x, z) and our azimuth is minus the SOFA
//! azimuth. The left-ear receiver is the one with the larger SOFA y (the listener's left);
//! without receiver positions, receiver 0 is taken as the left ear (the usual order).
//! Per-measurement delays (`Data.Delay`, in samples) are applied as whole-sample delays.

use super::{finish_import, HrirSet, HrtfError, HrtfInfo, ImportConfig};
use crate::geometry::Direction;

/// SOFA cartesian (x front, y left, z up) → docs/CONVENTIONS.md §2 direction.
/// Angles are rounded to 0.001° (SOFA files store degrees; the cartesian round trip adds
/// float noise) and −0 becomes 0.
pub fn sofa_cartesian_to_direction(p: [f32; 3]) -> Option<Direction> {
    let d = Direction::from_vector([-p[1], p[0], p[2]])?;
    let clean = |a: f32| (a * 1000.0).round() / 1000.0 + 0.0;
    Some(Direction::new(clean(d.azimuth), clean(d.elevation)))
}

/// Imports a SOFA file held in memory.
pub fn import(bytes: &[u8], cfg: &ImportConfig) -> Result<HrirSet, HrtfError> {
    if bytes.is_empty() {
        return Err(HrtfError::Sofa { detail: "the file is empty (0 bytes)".into() });
    }
    if bytes.len() < 8 || &bytes[..8] != b"\x89HDF\r\n\x1a\n" {
        return Err(HrtfError::Sofa {
            detail: "it does not start with the HDF5 signature, so it is not a SOFA file".into(),
        });
    }
    let sofa = sofar::reader::OpenOptions::new()
        .sample_rate(crate::SAMPLE_RATE as f32)
        .normalized(false)
        .open_data(bytes)
        .map_err(|e| HrtfError::Sofa { detail: e.to_string() })?;
    let h = sofa.hrtf();
    let dims = h.dimensions();
    let (m, r, n) = (dims.m as usize, dims.r as usize, dims.n as usize);
    if r != 2 {
        return Err(HrtfError::Sofa {
            detail: format!("it has {r} receivers; an HRTF needs exactly 2 (left and right ear)"),
        });
    }
    if m == 0 || n == 0 {
        return Err(HrtfError::Sofa { detail: format!("it holds {m} measurements of {n} taps: nothing to import") });
    }
    let ir = &h.data_ir.values;
    if ir.len() < m * r * n {
        return Err(HrtfError::Sofa {
            detail: format!("Data.IR holds {} values, fewer than M·R·N = {}", ir.len(), m * r * n),
        });
    }
    let pos = &h.source_position.values;
    if pos.len() < 3 * m {
        return Err(HrtfError::Sofa {
            detail: format!(
                "SourcePosition holds {} values for {m} measurements (one position per measurement is needed)",
                pos.len()
            ),
        });
    }
    let (li, ri) = ear_order(&h.receiver_position.values);
    // Delays in samples at the new rate (sofar scales them): one per receiver, or per measurement.
    let delays = &h.data_delay.values;
    let delay = |meas: usize, rec: usize| -> usize {
        let v = if delays.len() >= m * r {
            delays[meas * r + rec]
        } else if delays.len() >= r {
            delays[rec]
        } else {
            0.0
        };
        if v.is_finite() && v > 0.0 {
            v.round() as usize
        } else {
            0
        }
    };
    let max_delay = (0..m).flat_map(|i| [delay(i, 0), delay(i, 1)]).max().unwrap_or(0);
    let len = n + max_delay;
    let mut directions = Vec::with_capacity(m);
    let mut data = Vec::with_capacity(m * 2 * len);
    for i in 0..m {
        let p = [pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]];
        let d = sofa_cartesian_to_direction(p).ok_or_else(|| HrtfError::Sofa {
            detail: format!(
                "measurement {i} has the source at the listener's centre (position {p:?}), so it has no direction"
            ),
        })?;
        directions.push(d);
        for rec in [li, ri] {
            let o = i * r * n + rec * n;
            let dl = delay(i, rec);
            let mut v = vec![0.0f32; len];
            v[dl..dl + n].copy_from_slice(&ir[o..o + n]);
            data.extend(v);
        }
    }
    let attr = |k: &str| h.get_attribute(k).map(str::trim).filter(|s| !s.is_empty()).map(str::to_string);
    let mut filter_len = len;
    let mut notes = vec![
        "SOFA azimuth (counter-clockwise, 90° = left) converted to docs/CONVENTIONS.md §2 (+90° = right)".to_string(),
        format!("resampled to 32000 Hz by sofar ({n} taps)"),
    ];
    if max_delay > 0 {
        notes.push(format!("Data.Delay applied as whole-sample delays (up to {max_delay})"));
    }
    let post = finish_import(&directions, &mut filter_len, &mut data, cfg)?;
    if !post.is_empty() {
        notes.push(post);
    }
    let info = import_info(&attr, cfg, &notes, bytes);
    HrirSet::new(info, crate::SAMPLE_RATE, filter_len, directions, data)
}

/// Which receiver is the left ear, as (left, right): the larger SOFA y (listener's left).
fn ear_order(rp: &[f32]) -> (usize, usize) {
    if rp.len() >= 6 && (rp[1] - rp[4]).abs() > 1e-6 && rp[1] < rp[4] {
        (1, 0)
    } else {
        (0, 1)
    }
}

/// The set's name, source and licence (the options', else the file's attributes) and how it
/// was processed.
fn import_info(attr: &dyn Fn(&str) -> Option<String>, cfg: &ImportConfig, notes: &[String], bytes: &[u8]) -> HrtfInfo {
    let title = attr("Title").or_else(|| attr("DatabaseName")).unwrap_or_else(|| "SOFA HRTF".into());
    let source =
        [attr("DatabaseName"), attr("Organization"), attr("AuthorContact"), attr("References"), attr("Comment")]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join("; ");
    let orig = original_shape(bytes);
    HrtfInfo {
        name: if cfg.name.is_empty() { title } else { cfg.name.clone() },
        source: if cfg.source.is_empty() {
            if source.is_empty() {
                "SOFA file".into()
            } else {
                source
            }
        } else {
            cfg.source.clone()
        },
        licence: if cfg.licence.is_empty() {
            attr("License").unwrap_or_else(|| "unknown: set the licence with `biseld hrtf import --licence`".into())
        } else {
            cfg.licence.clone()
        },
        original_sample_rate: orig.map_or(0.0, |o| o.0),
        original_filter_len: orig.map_or(0, |o| o.1),
        processing: notes.join("; "),
    }
}

/// The file's own sample rate and filter length. `sofar` resamples only when the requested
/// rate differs from the file's by more than 0.1 Hz; asking for NaN makes that comparison
/// false, so this second, cheap open returns the data as stored.
fn original_shape(bytes: &[u8]) -> Option<(f32, usize)> {
    let probe = sofar::reader::OpenOptions::new().sample_rate(f32::NAN).normalized(false).open_data(bytes).ok()?;
    let rate = probe.sample_rate();
    (rate.is_finite() && rate > 0.0).then_some((rate, probe.filter_len()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn sofa_axes_map_to_spec() {
        // SOFA: +y is the listener's left.
        let left = sofa_cartesian_to_direction([0.0, 1.0, 0.0]).unwrap();
        assert!((left.azimuth + 90.0).abs() < 1e-4, "{left:?}");
        let front = sofa_cartesian_to_direction([1.0, 0.0, 0.0]).unwrap();
        assert!(front.azimuth.abs() < 1e-4 && front.elevation.abs() < 1e-4);
        let right_up = sofa_cartesian_to_direction([0.0, -1.0, 1.0]).unwrap();
        assert!((right_up.azimuth - 90.0).abs() < 1e-4 && (right_up.elevation - 45.0).abs() < 1e-4);
        let back = sofa_cartesian_to_direction([-1.0, 0.0, 0.0]).unwrap();
        assert!((back.azimuth - 180.0).abs() < 1e-4);
    }

    #[test]
    fn not_sofa_is_refused() {
        let cfg = ImportConfig::default();
        assert!(matches!(import(&[], &cfg), Err(HrtfError::Sofa { .. })));
        let e = import(b"RIFF\0\0\0\0WAVE", &cfg).unwrap_err();
        assert!(e.to_string().contains("HDF5"), "{e}");
        let mut trunc = b"\x89HDF\r\n\x1a\n".to_vec();
        trunc.extend([0u8; 40]);
        assert!(matches!(import(&trunc, &cfg), Err(HrtfError::Sofa { .. })));
    }

    #[test]
    fn debian_mit_kemar_reproduces_the_committed_set() {
        let path = "/usr/share/libmysofa/MIT_KEMAR_normal_pinna.sofa";
        let Ok(bytes) = std::fs::read(path) else {
            eprintln!("skipped: {path} is not installed (Debian package libmysofa1)");
            return;
        };
        let set = import(&bytes, &ImportConfig::default()).unwrap();
        assert_eq!(set.len(), 710);
        assert_eq!(set.info().original_sample_rate, 44100.0);
        assert_eq!(set.info().original_filter_len, 512);
        assert_eq!(set.filter_len(), (512usize * 32000).div_ceil(44100));
        // +90° (right) is louder in the right ear.
        let (l, r) = set.pair(set.nearest(Direction::new(90.0, 0.0))).unwrap();
        let e = |x: &[f32]| x.iter().map(|v| v * v).sum::<f32>();
        assert!(e(r) > 10.0 * e(l));
        let committed = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/hrtf/mit_kemar.hrir");
        let c = crate::hrtf::format::from_bytes(&std::fs::read(committed).unwrap()).unwrap();
        assert_eq!(c.directions(), set.directions(), "the committed set has the same directions");
        assert_eq!(c.data(), set.data(), "the committed set is this import, bit for bit");
    }
}

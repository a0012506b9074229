//! Import of the KAIST HRTF text layout (thesis ch. 3; docs/CONVENTIONS.md §8).
//!
//! A folder holds one sub-folder per azimuth, `aXXX/`, each with one text file per
//! measured elevation, `aXXXe±YY.txt` (a folder may hold only some elevations). Each file
//! has two columns, left ear and right ear, one row per tap (512 rows at 48 kHz in the
//! KAIST database); columns are separated by white space, a comma or a semicolon.
//!
//! KAIST azimuth XXX runs 000…355 **clockwise seen from above, from the front**, so
//! `a090` is the right and `a270` the left. The azimuth of docs/CONVENTIONS.md §2 is positive
//! to the right, so the conversion is a wrap into (−180°, 180°]: `a090 → +90°`, `a270 → −90°`,
//! `a180 → 180°`. Elevation ±YY is used as is (+ up).
//!
//! The CLI reads the files; this module takes their names and texts.

use super::{finish_import, HrirSet, HrtfError, HrtfInfo, ImportConfig};
use crate::dsp::audio::{self, Stereo};
use crate::geometry::{wrap_azimuth, Direction};

/// Sample rate of the KAIST HRIR database.
pub const KAIST_SAMPLE_RATE: u32 = 48_000;

/// One text file of the layout: its path relative to the set's folder (e.g.
/// `a090/a090e+10.txt`; `/` or `\` separators) and its contents.
#[derive(Debug, Clone, PartialEq)]
pub struct KaistFile {
    pub path: String,
    pub text: String,
}

/// Parses a KAIST file name `aXXXe±YY.txt` into (clockwise azimuth, elevation) in degrees.
/// The sign may be omitted for 0 and positive elevations (`a000e00.txt`, `a000e30.txt`).
pub fn parse_name(name: &str) -> Option<(u32, i32)> {
    let stem = name.strip_suffix(".txt").or_else(|| name.strip_suffix(".TXT"))?;
    let rest = stem.strip_prefix('a').or_else(|| stem.strip_prefix('A'))?;
    let e = rest.find(['e', 'E'])?;
    let (az, el) = (&rest[..e], &rest[e + 1..]);
    if az.is_empty() || !az.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let digits = el.strip_prefix(['+', '-']).unwrap_or(el);
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let az: u32 = az.parse().ok()?;
    let el: i32 = el.parse().ok()?;
    if az >= 360 || !(-90..=90).contains(&el) {
        return None;
    }
    Some((az, el))
}

/// KAIST clockwise azimuth (degrees from the front towards the right) → azimuth of
/// docs/CONVENTIONS.md §2.
pub fn kaist_to_spec_azimuth(az_cw: f32) -> f32 {
    wrap_azimuth(az_cw)
}

/// Parses one file's two columns.
fn parse_columns(path: &str, text: &str) -> Result<(Vec<f32>, Vec<f32>), HrtfError> {
    let err = |detail: String| HrtfError::Kaist { file: path.to_string(), detail };
    let (mut l, mut r) = (Vec::new(), Vec::new());
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with('%') {
            continue;
        }
        let fields: Vec<&str> =
            line.split(|c: char| c.is_whitespace() || c == ',' || c == ';').filter(|s| !s.is_empty()).collect();
        if fields.len() != 2 {
            return Err(err(format!(
                "line {} has {} values instead of 2 (left, right): {line:?}; each row must hold one tap of the left and the right impulse response",
                i + 1,
                fields.len()
            )));
        }
        let num = |s: &str| -> Result<f32, HrtfError> {
            match s.parse::<f32>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(err(format!("line {}: {s:?} is not a finite number", i + 1))),
            }
        };
        l.push(num(fields[0])?);
        r.push(num(fields[1])?);
    }
    if l.is_empty() {
        return Err(err("the file holds no rows: each file needs one row per tap, two columns (left, right)".into()));
    }
    Ok((l, r))
}

/// Each file's (azimuth, elevation) from its name, checked against its folder, sorted by
/// elevation then azimuth; an empty list or a direction given twice is an error.
fn sorted_entries(files: &[KaistFile]) -> Result<Vec<(u32, i32, &KaistFile)>, HrtfError> {
    let mut entries: Vec<(u32, i32, &KaistFile)> = Vec::new();
    for f in files {
        let norm = f.path.replace('\\', "/");
        let mut parts: Vec<&str> = norm.split('/').filter(|s| !s.is_empty()).collect();
        let name = parts.pop().unwrap_or("");
        let Some((az, el)) = parse_name(name) else {
            return Err(HrtfError::Kaist {
                file: f.path.clone(),
                detail: "the file name is not `aXXXe±YY.txt` (XXX = azimuth 000–355 clockwise, YY = elevation)".into(),
            });
        };
        if let Some(folder) = parts.last() {
            let folder_az = folder.strip_prefix(['a', 'A']).and_then(|s| s.parse::<u32>().ok());
            if folder_az != Some(az) {
                return Err(HrtfError::Kaist {
                    file: f.path.clone(),
                    detail: format!(
                        "the file lies in folder `{folder}` but names azimuth {az:03}: each `aXXX/` folder holds only its own azimuth's files"
                    ),
                });
            }
        }
        entries.push((az, el, f));
    }
    if entries.is_empty() {
        return Err(HrtfError::Kaist {
            file: "(folder)".into(),
            detail: "no `aXXX/aXXXe±YY.txt` files found: give the folder that holds the `aXXX` folders".into(),
        });
    }
    entries.sort_by_key(|&(az, el, _)| (el, az));
    for w in entries.windows(2) {
        if (w[0].0, w[0].1) == (w[1].0, w[1].1) {
            return Err(HrtfError::Kaist {
                file: w[1].2.path.clone(),
                detail: format!(
                    "direction a{:03}e{:+03} appears twice (also {}): keep one file per direction",
                    w[1].0, w[1].1, w[0].2.path
                ),
            });
        }
    }
    Ok(entries)
}

/// Imports a KAIST-layout set from its files (any order), measured at `source_rate` Hz
/// (48 kHz for the KAIST database), resampled to 32 kHz.
pub fn import(files: &[KaistFile], source_rate: u32, cfg: &ImportConfig) -> Result<HrirSet, HrtfError> {
    let entries = sorted_entries(files)?;
    let mut directions = Vec::with_capacity(entries.len());
    let mut data = Vec::new();
    let mut orig_len = None;
    let mut out_len = None;
    for &(az, el, f) in &entries {
        let (l, r) = parse_columns(&f.path, &f.text)?;
        match orig_len {
            None => orig_len = Some(l.len()),
            Some(n) if n != l.len() => {
                return Err(HrtfError::Kaist {
                    file: f.path.clone(),
                    detail: format!(
                        "{} rows, but the other files have {n}: all impulse responses must have the same length",
                        l.len()
                    ),
                })
            }
            _ => {}
        }
        let n = l.len();
        let st = Stereo::new(l, r, source_rate)
            .map_err(|e| HrtfError::Resample { from: source_rate as f32, detail: e.to_string() })?;
        let rs = audio::resample(&st, crate::SAMPLE_RATE)
            .map_err(|e| HrtfError::Resample { from: source_rate as f32, detail: e.to_string() })?;
        let want = (n as u64 * u64::from(crate::SAMPLE_RATE)).div_ceil(u64::from(source_rate)) as usize;
        let take = |x: &[f32]| -> Vec<f32> {
            let mut v: Vec<f32> = x.iter().copied().take(want).collect();
            v.resize(want, 0.0);
            v
        };
        out_len.get_or_insert(want);
        data.extend(take(&rs.left));
        data.extend(take(&rs.right));
        directions.push(Direction::new(kaist_to_spec_azimuth(az as f32), el as f32));
    }
    let mut filter_len = out_len.unwrap_or(0);
    let mut notes = vec![format!(
        "KAIST layout: {} files, azimuth converted from clockwise 0–355° to docs/CONVENTIONS.md §2 (-180, 180] (a090 → +90° right, a270 → -90° left)",
        entries.len()
    )];
    if source_rate != crate::SAMPLE_RATE {
        notes.push(format!("resampled {source_rate} → 32000 Hz (band-limited FFT resampler, biseld::dsp::audio)"));
    }
    let post = finish_import(&directions, &mut filter_len, &mut data, cfg)?;
    if !post.is_empty() {
        notes.push(post);
    }
    let info = HrtfInfo {
        name: if cfg.name.is_empty() { "KAIST HRTF".into() } else { cfg.name.clone() },
        source: if cfg.source.is_empty() {
            "KAIST text layout (aXXX/aXXXe±YY.txt)".into()
        } else {
            cfg.source.clone()
        },
        licence: if cfg.licence.is_empty() {
            "unknown: set the licence with `biseld hrtf import --licence`".into()
        } else {
            cfg.licence.clone()
        },
        original_sample_rate: source_rate as f32,
        original_filter_len: orig_len.unwrap_or(0),
        processing: notes.join("; "),
    };
    HrirSet::new(info, crate::SAMPLE_RATE, filter_len, directions, data)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(parse_name("a090e+10.txt"), Some((90, 10)));
        assert_eq!(parse_name("a270e-40.txt"), Some((270, -40)));
        assert_eq!(parse_name("a000e00.txt"), Some((0, 0)));
        assert_eq!(parse_name("a355e+90.txt"), Some((355, 90)));
        assert_eq!(parse_name("a360e00.txt"), None);
        assert_eq!(parse_name("a090e+10.wav"), None);
        assert_eq!(parse_name("b090e+10.txt"), None);
        assert_eq!(parse_name("a090e+1x.txt"), None);
        assert_eq!(kaist_to_spec_azimuth(90.0), 90.0);
        assert_eq!(kaist_to_spec_azimuth(270.0), -90.0);
        assert_eq!(kaist_to_spec_azimuth(180.0), 180.0);
    }

    fn file(path: &str, rows: usize, lr: (f32, f32)) -> KaistFile {
        let text = (0..rows).map(|i| if i == 3 { format!("{} {}\n", lr.0, lr.1) } else { "0 0\n".into() }).collect();
        KaistFile { path: path.into(), text }
    }

    #[test]
    fn bad_layouts_name_the_file() {
        let cfg = ImportConfig::default();
        let e = import(&[file("a090/a095e+00.txt", 48, (1.0, 1.0))], 48000, &cfg).unwrap_err();
        assert!(e.to_string().contains("a095e+00.txt") && e.to_string().contains("folder"), "{e}");
        let e = import(
            &[file("a090/a090e+00.txt", 48, (1.0, 1.0)), file("a090/a090e+10.txt", 40, (1.0, 1.0))],
            48000,
            &cfg,
        )
        .unwrap_err();
        assert!(e.to_string().contains("same length"), "{e}");
        let mut f = file("a000/a000e+00.txt", 8, (1.0, 1.0));
        f.text.push_str("1 2 3\n");
        let e = import(&[f], 48000, &cfg).unwrap_err();
        assert!(e.to_string().contains("line 9") && e.to_string().contains("instead of 2"), "{e}");
        let e =
            import(&[KaistFile { path: "a000/a000e+00.txt".into(), text: "0 nan\n".into() }], 48000, &cfg).unwrap_err();
        assert!(e.to_string().contains("not a finite number"), "{e}");
        assert!(import(&[], 48000, &cfg).is_err());
    }

    #[test]
    fn imports_and_converts() {
        // Right-ear louder at a090, left louder at a270; resampled 48 → 32 kHz.
        let files = [
            file("a090/a090e+00.txt", 48, (0.5, 1.0)),
            file("a270/a270e+00.txt", 48, (1.0, 0.5)),
            file("a000/a000e-30.txt", 48, (1.0, 1.0)),
        ];
        let cfg = ImportConfig { normalize: false, ..ImportConfig::default() };
        let set = import(&files, 48000, &cfg).unwrap();
        assert_eq!(set.len(), 3);
        assert_eq!(set.filter_len(), 32);
        let i = set.nearest(Direction::new(90.0, 0.0));
        assert_eq!(set.directions()[i], Direction::new(90.0, 0.0));
        let (l, r) = set.pair(i).unwrap();
        let e = |x: &[f32]| x.iter().map(|v| v * v).sum::<f32>();
        assert!((10.0 * (e(r) / e(l)).log10() - 6.02).abs() < 0.1, "ILD of the pair survives resampling");
        let j = set.nearest(Direction::new(-90.0, 0.0));
        assert_eq!(set.directions()[j], Direction::new(-90.0, 0.0));
    }
}

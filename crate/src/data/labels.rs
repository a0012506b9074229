//! Label and prediction files (docs/CONVENTIONS.md §5): CSV without a header, one row per
//! active event per 100-ms frame: `frame,class,azimuth,elevation` — frame 0-based, class 0–11,
//! angles as integer degrees, azimuth in (−180, 180].

use thiserror::Error;

use crate::geometry::wrap_azimuth;

/// One active event in one 100-ms frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct LabelRow {
    pub frame: u32,
    pub class: u8,
    pub azimuth: i32,
    pub elevation: i32,
}

impl LabelRow {
    /// A row from float angles, rounded to the nearest degree, azimuth wrapped
    /// (docs/CONVENTIONS.md §2, §5).
    pub fn new(frame: u32, class: u8, azimuth: f32, elevation: f32) -> Self {
        let mut az = wrap_azimuth(azimuth).round() as i32;
        if az == -180 {
            az = 180;
        }
        Self { frame, class, azimuth: az, elevation: elevation.round().clamp(-90.0, 90.0) as i32 }
    }
}

/// A label CSV that cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("label CSV line {line}: {problem} (expected `frame,class,azimuth,elevation` with integer frame ≥ 0, class 0–11, azimuth in (-180, 180], elevation in [-90, 90]; got {text:?})")]
pub struct LabelError {
    pub line: usize,
    pub problem: String,
    pub text: String,
}

/// Parses a label CSV. Blank lines are skipped; any other malformed row is an error that
/// names the line.
pub fn parse(text: &str) -> Result<Vec<LabelRow>, LabelError> {
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        let err = |problem: &str| LabelError { line: i + 1, problem: problem.to_string(), text: raw.to_string() };
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() != 4 {
            return Err(err(&format!("{} fields instead of 4", f.len())));
        }
        let int = |s: &str, what: &str| -> Result<i64, LabelError> {
            s.parse::<i64>().or_else(|_| {
                // Accept "30.0"-style integers, reject fractions and text.
                match s.parse::<f64>() {
                    Ok(v) if v.fract() == 0.0 && v.is_finite() => Ok(v as i64),
                    _ => Err(err(&format!("{what} '{s}' is not an integer"))),
                }
            })
        };
        let frame = int(f[0], "frame")?;
        let class = int(f[1], "class")?;
        let az = int(f[2], "azimuth")?;
        let el = int(f[3], "elevation")?;
        if !(0..=i64::from(u32::MAX)).contains(&frame) {
            return Err(err("frame is negative or too large"));
        }
        if !(0..12).contains(&class) {
            return Err(err(&format!("class {class} is outside 0–11")));
        }
        if !(-180..=180).contains(&az) {
            return Err(err(&format!("azimuth {az} is outside (-180, 180]")));
        }
        if !(-90..=90).contains(&el) {
            return Err(err(&format!("elevation {el} is outside [-90, 90]")));
        }
        let az = if az == -180 { 180 } else { az as i32 };
        rows.push(LabelRow { frame: frame as u32, class: class as u8, azimuth: az, elevation: el as i32 });
    }
    Ok(rows)
}

/// Writes rows as label CSV (sorted by frame, then class).
pub fn write(rows: &[LabelRow]) -> String {
    let mut sorted = rows.to_vec();
    sorted.sort();
    let mut s = String::with_capacity(sorted.len() * 16);
    for r in sorted {
        s.push_str(&format!("{},{},{},{}\n", r.frame, r.class, r.azimuth, r.elevation));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let rows = vec![
            LabelRow::new(3, 11, -179.6, 12.4),
            LabelRow::new(0, 0, 180.0, -40.0),
            LabelRow::new(0, 4, -180.0, 90.0),
        ];
        let text = write(&rows);
        assert_eq!(text, "0,0,180,-40\n0,4,180,90\n3,11,180,12\n");
        let mut sorted = rows.clone();
        sorted.sort();
        assert_eq!(parse(&text).unwrap(), sorted);
    }

    #[test]
    fn bad_rows_name_the_line() {
        for (text, line) in [
            ("0,1,2,3\nx,1,2,3\n", 2),
            ("0,12,0,0", 1),
            ("0,1,0\n", 1),
            ("0,1,200,0", 1),
            ("0,1,0,91", 1),
            ("-1,1,0,0", 1),
            ("\n\n0,1,1.5,0", 3),
        ] {
            let e = parse(text).unwrap_err();
            assert_eq!(e.line, line, "{text:?}: {e}");
        }
        assert_eq!(parse("0,1,30.0,0\n").unwrap()[0].azimuth, 30);
    }
}

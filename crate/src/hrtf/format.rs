//! The project's HRIR set file (`.hrir`), read and written from bytes (native and wasm).
//!
//! Layout (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | signature `BISELDHR` |
//! | 4 | format version (u32, [`FORMAT_VERSION`]) |
//! | 4 | header length H (u32) |
//! | H | JSON header ([`Header`]: info, sample rate, filter length, directions, checksum) |
//! | N·2·L·4 | data: f32 little-endian, direction-major, left ear then right ear |
//!
//! The header carries an FNV-1a 64-bit checksum of the data bytes, so a corrupt file is
//! refused with a clear error instead of rendering garbage.

use serde::{Deserialize, Serialize};

use super::{HrirSet, HrtfError, HrtfInfo};
use crate::geometry::Direction;

/// File signature.
pub const MAGIC: &[u8; 8] = b"BISELDHR";
/// Version of the layout this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;
/// Conventional file extension.
pub const EXTENSION: &str = "hrir";

/// The JSON header of a `.hrir` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub info: HrtfInfo,
    pub sample_rate: u32,
    pub filter_len: usize,
    /// Always [`CONVENTION`]: the direction convention of docs/CONVENTIONS.md §2.
    pub convention: String,
    pub directions: Vec<Direction>,
    /// FNV-1a 64 of the data bytes, 16 hex digits.
    pub data_fnv1a64: String,
}

/// The convention string stored in every header: the convention of docs/CONVENTIONS.md §2. Its
/// wording predates that file and stays as it is, so that the committed
/// `public/hrtf/mit_kemar.hrir` remains what an import writes.
pub const CONVENTION: &str = "docs/CONVENTIONS.md §2: azimuth 0° front, +90° right, (-180, 180]; elevation +90° up";

/// FNV-1a, 64 bit.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Serializes a set.
pub fn to_bytes(set: &HrirSet) -> Vec<u8> {
    let mut data = Vec::with_capacity(set.data().len() * 4);
    for v in set.data() {
        data.extend_from_slice(&v.to_le_bytes());
    }
    let header = Header {
        info: set.info().clone(),
        sample_rate: set.sample_rate(),
        filter_len: set.filter_len(),
        convention: CONVENTION.to_string(),
        directions: set.directions().to_vec(),
        data_fnv1a64: format!("{:016x}", fnv1a64(&data)),
    };
    // Serializing plain data structs to JSON cannot fail.
    let json = serde_json::to_vec(&header).unwrap_or_default();
    let mut out = Vec::with_capacity(16 + json.len() + data.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&data);
    out
}

/// Reads only the header (fast: for `biseld hrtf info` and the browser's HRTF picker).
pub fn read_header(bytes: &[u8]) -> Result<(Header, usize), HrtfError> {
    if bytes.is_empty() {
        return Err(HrtfError::Empty);
    }
    if bytes.len() < 8 || &bytes[..8] != MAGIC {
        return Err(HrtfError::NotHrirSet);
    }
    let need = |what: &'static str, expected: usize| -> Result<(), HrtfError> {
        if bytes.len() < expected {
            Err(HrtfError::Truncated { what, expected: expected as u64, got: bytes.len() as u64 })
        } else {
            Ok(())
        }
    };
    need("the fixed header", 16)?;
    let u32_at = |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    let version = u32_at(8);
    if version != FORMAT_VERSION {
        return Err(HrtfError::UnsupportedVersion { found: version, supported: FORMAT_VERSION });
    }
    let hlen = u32_at(12) as usize;
    let data_start =
        16usize.checked_add(hlen).ok_or(HrtfError::BadHeader { detail: "header length overflows".into() })?;
    need("the JSON header", data_start)?;
    let header: Header =
        serde_json::from_slice(&bytes[16..data_start]).map_err(|e| HrtfError::BadHeader { detail: e.to_string() })?;
    Ok((header, data_start))
}

/// Reads a set from the bytes of a `.hrir` file, checking size and checksum.
pub fn from_bytes(bytes: &[u8]) -> Result<HrirSet, HrtfError> {
    let (header, start) = read_header(bytes)?;
    let n = header
        .directions
        .len()
        .checked_mul(2)
        .and_then(|x| x.checked_mul(header.filter_len))
        .and_then(|x| x.checked_mul(4))
        .ok_or(HrtfError::BadHeader { detail: "data size overflows".into() })?;
    let end = start.checked_add(n).ok_or(HrtfError::BadHeader { detail: "data size overflows".into() })?;
    if bytes.len() < end {
        return Err(HrtfError::Truncated { what: "the HRIR data", expected: end as u64, got: bytes.len() as u64 });
    }
    if bytes.len() > end {
        return Err(HrtfError::TrailingBytes { extra: (bytes.len() - end) as u64 });
    }
    let raw = &bytes[start..end];
    let computed = format!("{:016x}", fnv1a64(raw));
    if !computed.eq_ignore_ascii_case(&header.data_fnv1a64) {
        return Err(HrtfError::Checksum { stored: header.data_fnv1a64, computed });
    }
    let data: Vec<f32> = raw.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    HrirSet::new(header.info, header.sample_rate, header.filter_len, header.directions, data)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::hrtf::tests::toy_set;

    #[test]
    fn round_trip_is_exact() {
        let set = toy_set(&[(0.0, 0.0), (90.0, 10.0), (-135.0, -40.0)], 24);
        let bytes = to_bytes(&set);
        assert_eq!(&bytes[..8], MAGIC);
        let back = from_bytes(&bytes).unwrap();
        assert_eq!(back, set);
        let (h, _) = read_header(&bytes).unwrap();
        assert_eq!(h.directions.len(), 3);
        assert_eq!(h.convention, CONVENTION);
    }

    #[test]
    fn corruption_is_a_clear_error() {
        let set = toy_set(&[(0.0, 0.0), (90.0, 10.0)], 24);
        let bytes = to_bytes(&set);
        assert_eq!(from_bytes(&[]), Err(HrtfError::Empty));
        assert_eq!(from_bytes(b"RIFF....WAVEfmt "), Err(HrtfError::NotHrirSet));
        // Truncated at every interesting point: never a panic, always Truncated/BadHeader.
        for cut in [4, 10, 15, 16, 40, bytes.len() - 100, bytes.len() - 1] {
            let e = from_bytes(&bytes[..cut]).unwrap_err();
            assert!(
                matches!(e, HrtfError::Truncated { .. } | HrtfError::NotHrirSet | HrtfError::BadHeader { .. }),
                "cut {cut}: {e}"
            );
        }
        let e = from_bytes(&bytes[..bytes.len() - 1]).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let mut flipped = bytes.clone();
        let last = flipped.len() - 3;
        flipped[last] ^= 0x40;
        assert!(matches!(from_bytes(&flipped), Err(HrtfError::Checksum { .. })));
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(matches!(from_bytes(&longer), Err(HrtfError::TrailingBytes { extra: 1 })));
        let mut v2 = bytes.clone();
        v2[8] = 2;
        assert!(matches!(from_bytes(&v2), Err(HrtfError::UnsupportedVersion { found: 2, .. })));
        let mut badjson = bytes;
        badjson[17] = b'#';
        assert!(matches!(from_bytes(&badjson), Err(HrtfError::BadHeader { .. })));
    }
}

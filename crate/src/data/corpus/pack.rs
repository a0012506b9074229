//! A corpus pack: the corpus folder's event clips and backgrounds compressed (FLAC or Ogg
//! Vorbis) and concatenated into a few part files of bounded size, with a manifest
//! (`pack.json`) that records for every file its part, offset, length, codec, format and
//! sha256, and for every part its size and sha256 (`biseld corpus pack` / `unpack`; the
//! GPU job of docs/MODEL.md). The clips are the *dry* mono events and the two-channel
//! backgrounds: they are compressed before any HRTF rendering, so a lossy codec never touches
//! the interaural cues the network learns from.
//!
//! This module is the codec-independent part, free of file I/O: the manifest types, the
//! quantization FLAC stores (a per-file power-of-two scale, then 16 or 24 bits), the
//! placement of files into parts, the checks, and decoding (symphonia, through
//! [`crate::dsp::audio::decode_all`]). The encoders and the file I/O are the CLI's.

use serde::{Deserialize, Serialize};
use sha2::{Digest as _, Sha256};

use super::{CorpusIndex, Split};

/// `format` of a pack manifest.
pub const FORMAT: &str = "biseld-corpus-pack/1";
/// The manifest's file name inside a pack folder.
pub const MANIFEST_FILE: &str = "pack.json";
/// Text files of a corpus folder a pack carries along verbatim (the licences of the sounds
/// must travel with them), when the corpus has them.
pub const EXTRA_FILES: [&str; 2] = ["ATTRIBUTION.md", "REPORT.md"];

/// How a file of the pack is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Codec {
    /// FLAC of the samples quantized to [`PackSettings::bits`] (lossless from there on).
    Flac,
    /// Ogg Vorbis (lossy) at [`PackSettings::quality`].
    Vorbis,
}

impl Codec {
    pub fn name(self) -> &'static str {
        match self {
            Codec::Flac => "flac",
            Codec::Vorbis => "vorbis",
        }
    }
}

/// The encoder settings of a pack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackSettings {
    pub codec: Codec,
    /// FLAC: bits per sample of the quantization (16 or 24).
    pub bits: Option<u32>,
    /// Vorbis: the quality, on oggenc's scale −1…10 (libvorbis's −0.1…1 × 10).
    pub quality: Option<f32>,
    /// Encoder and its version.
    pub encoder: String,
}

/// One event clip or background inside a part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackedFile {
    /// Path relative to the corpus folder (as in corpus.json).
    pub path: String,
    /// Index into [`PackManifest::parts`].
    pub part: usize,
    /// Byte offset and length inside the part.
    pub offset: u64,
    pub length: u64,
    pub codec: Codec,
    pub sample_rate: u32,
    pub channels: u16,
    /// Samples per channel of the original (the decoded file is cut or padded to this).
    pub frames: u64,
    /// The decoded samples are multiplied by this (a power of two: exact in floating point);
    /// the encoder saw the samples divided by it, all within ±1.
    pub scale: f32,
    /// sha256 (hex) of the encoded bytes.
    pub sha256: String,
}

/// One part file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartInfo {
    /// File name inside the pack folder (`part-000.bin`, …).
    pub name: String,
    pub bytes: u64,
    /// sha256 (hex) of the whole part.
    pub sha256: String,
}

/// A text file carried verbatim beside the manifest (ATTRIBUTION.md, REPORT.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExtraFile {
    pub path: String,
    pub bytes: u64,
    pub sha256: String,
}

/// `pack.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackManifest {
    pub format: String,
    pub settings: PackSettings,
    /// The corpus splits packed (the index lists the clips and backgrounds of these only).
    pub splits: Vec<Split>,
    /// sha256 (hex) of the corpus.json the pack was made from.
    pub source_index_sha256: String,
    /// corpus.json's content, restricted to `splits`.
    pub corpus: CorpusIndex,
    pub files: Vec<PackedFile>,
    pub parts: Vec<PartInfo>,
    #[serde(default)]
    pub extras: Vec<ExtraFile>,
    /// The program that wrote the pack.
    pub build: String,
}

/// Where an unpacked corpus came from: written into its corpus.json (`packed`), so that a
/// corpus whose samples went through a codec is never mistaken for the original (the
/// Binaural Set's meta.json hashes corpus.json; `biseld train` ignores the field).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PackOrigin {
    pub settings: PackSettings,
    pub splits: Vec<Split>,
    /// sha256 (hex) of the original corpus.json and of the pack's manifest.
    pub source_index_sha256: String,
    pub pack_manifest_sha256: String,
    /// What the samples are, relative to the original corpus.
    pub fidelity: String,
}

impl PackOrigin {
    pub fn of(m: &PackManifest, manifest_bytes: &[u8]) -> Self {
        let fidelity = match (m.settings.codec, m.settings.bits, m.settings.quality) {
            (Codec::Flac, Some(b), _) => format!(
                "the original float samples quantized to {b} bits after a power-of-two gain per file (FLAC is lossless from there on; error below {:.0} dB of each file's peak)",
                -6.02 * f64::from(b)
            ),
            (Codec::Vorbis, _, q) => format!(
                "lossy: Ogg Vorbis at quality {} of the dry clips (before any HRTF rendering)",
                q.map_or("?".into(), |q| format!("{q}"))
            ),
            _ => "unknown".into(),
        };
        Self {
            settings: m.settings.clone(),
            splits: m.splits.clone(),
            source_index_sha256: m.source_index_sha256.clone(),
            pack_manifest_sha256: sha256_hex(manifest_bytes),
            fidelity,
        }
    }
}

/// Why a pack cannot be unpacked. Every message names the file and what to do.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PackError {
    #[error("{MANIFEST_FILE} is not a corpus pack manifest ({detail}): copy the pack folder again, or rerun `biseld corpus pack`")]
    BadManifest { detail: String },
    #[error("part {name} is missing from the pack folder: copy it from where the pack was made (its sha256 must be {sha256}), all {count} parts belong in one folder")]
    MissingPart { name: String, sha256: String, count: usize },
    #[error("part {name} is {got} bytes, the manifest says {want}: the copy is incomplete or damaged; copy {name} again (sha256 {sha256})")]
    PartSize { name: String, got: u64, want: u64, sha256: String },
    #[error("part {name} has sha256 {got}, the manifest says {want}: the file is damaged; copy {name} again from where the pack was made")]
    PartChecksum { name: String, got: String, want: String },
    #[error("{path} (in part {part}, bytes {offset}..{end}) has sha256 {got}, the manifest says {want}: copy the part again, or rerun `biseld corpus pack`")]
    FileChecksum { path: String, part: String, offset: u64, end: u64, got: String, want: String },
    #[error("{path} lies outside part {part} (bytes {offset}..{end} of {size}): the manifest and the parts do not belong together; copy the whole pack folder again")]
    OutOfPart { path: String, part: String, offset: u64, end: u64, size: u64 },
    #[error(
        "extra file {path} is missing or damaged (sha256 {got}, the manifest says {want}): copy it again from the pack"
    )]
    Extra { path: String, got: String, want: String },
    #[error("{path}: {detail}; rerun `biseld corpus pack`")]
    Decode { path: String, detail: String },
}

/// sha256 of bytes, lowercase hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// The part file name of part `i`.
pub fn part_name(i: usize) -> String {
    format!("part-{i:03}.bin")
}

/// The smallest power of two at or above the peak magnitude of the samples (1 for silence):
/// the samples divided by it lie within ±1, and multiplying back is exact.
pub fn scale_for(channels: &[Vec<f32>]) -> f32 {
    let peak = channels.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
    if !(peak > 0.0) || !peak.is_finite() {
        return 1.0;
    }
    let mut s = 1.0f32;
    while s < peak {
        s *= 2.0;
    }
    while s / 2.0 >= peak && s > f32::MIN_POSITIVE * 4.0 {
        s /= 2.0;
    }
    s
}

/// The integer sample FLAC stores for `x`: `round(x / scale · 2^(bits−1))`, clamped.
pub fn quantize(x: f32, scale: f32, bits: u32) -> i32 {
    let full = (1i64 << (bits - 1)) as f64;
    let v = (f64::from(x) / f64::from(scale) * full).round();
    v.clamp(-full, full - 1.0) as i32
}

/// The float sample that [`quantize`]'s integer decodes to (exactly what unpack writes).
pub fn dequantize(q: i32, scale: f32, bits: u32) -> f32 {
    (q as f32 / (1i64 << (bits - 1)) as f32) * scale
}

/// The channels quantized and dequantized: what a FLAC pack reproduces bit for bit.
pub fn quantized(channels: &[Vec<f32>], scale: f32, bits: u32) -> Vec<Vec<f32>> {
    channels.iter().map(|c| c.iter().map(|&x| dequantize(quantize(x, scale, bits), scale, bits)).collect()).collect()
}

/// Signal-to-error ratio of `decoded` against `original`, dB (over all channels; +∞ when equal).
pub fn snr_db(original: &[Vec<f32>], decoded: &[Vec<f32>]) -> f64 {
    let (mut s, mut e) = (0.0f64, 0.0f64);
    for (a, b) in original.iter().zip(decoded) {
        for (x, y) in a.iter().zip(b) {
            s += f64::from(*x).powi(2);
            e += f64::from(x - y).powi(2);
        }
    }
    if e == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (s / e).log10()
    }
}

/// Places files into parts of at most `max_bytes` (a file larger than that gets a part of
/// its own). Returns `(part, offset)` for a file of `len` bytes, in the order they come.
#[derive(Debug, Clone)]
pub struct PartPlanner {
    max_bytes: u64,
    part: usize,
    used: u64,
}

impl PartPlanner {
    pub fn new(max_bytes: u64) -> Self {
        Self { max_bytes: max_bytes.max(1), part: 0, used: 0 }
    }

    /// Where the next file of `len` bytes goes; `true` when it starts a new part.
    pub fn place(&mut self, len: u64) -> (usize, u64, bool) {
        let mut new = false;
        if self.used > 0 && self.used + len > self.max_bytes {
            self.part += 1;
            self.used = 0;
            new = true;
        }
        let at = self.used;
        self.used += len;
        (self.part, at, new)
    }
}

/// The corpus index restricted to some splits.
pub fn restrict(index: &CorpusIndex, splits: &[Split]) -> CorpusIndex {
    CorpusIndex {
        clips: index.clips.iter().filter(|c| splits.contains(&c.split)).cloned().collect(),
        backgrounds: index.backgrounds.iter().filter(|b| splits.contains(&b.split)).cloned().collect(),
        ..index.clone()
    }
}

/// Parses `pack.json` and checks it is complete: format, one entry per clip and background
/// of the index, parts that exist for every file.
pub fn parse_manifest(bytes: &[u8]) -> Result<PackManifest, PackError> {
    let m: PackManifest =
        serde_json::from_slice(bytes).map_err(|e| PackError::BadManifest { detail: e.to_string() })?;
    let bad = |detail: String| Err(PackError::BadManifest { detail });
    if m.format != FORMAT {
        return bad(format!("format {:?}, this build reads {FORMAT:?}", m.format));
    }
    if m.corpus.version != CorpusIndex::VERSION {
        return bad(format!("corpus index version {} (this build reads {})", m.corpus.version, CorpusIndex::VERSION));
    }
    let listed: std::collections::HashSet<&str> = m.files.iter().map(|f| f.path.as_str()).collect();
    let wanted =
        m.corpus.clips.iter().map(|c| c.path.as_str()).chain(m.corpus.backgrounds.iter().map(|b| b.path.as_str()));
    for p in wanted {
        if !listed.contains(p) {
            return bad(format!("the index lists {p} but the pack holds no such file"));
        }
    }
    for f in &m.files {
        if f.part >= m.parts.len() {
            return bad(format!("{} is in part {} of {}", f.path, f.part, m.parts.len()));
        }
        if f.path.split('/').any(|c| c == ".." || c.is_empty()) || f.path.starts_with('/') {
            return bad(format!("file path {:?} leaves the corpus folder", f.path));
        }
    }
    Ok(m)
}

/// Checks a part's bytes against its manifest entry.
pub fn check_part(info: &PartInfo, bytes: &[u8]) -> Result<(), PackError> {
    if bytes.len() as u64 != info.bytes {
        return Err(PackError::PartSize {
            name: info.name.clone(),
            got: bytes.len() as u64,
            want: info.bytes,
            sha256: info.sha256.clone(),
        });
    }
    let got = sha256_hex(bytes);
    if got != info.sha256 {
        return Err(PackError::PartChecksum { name: info.name.clone(), got, want: info.sha256.clone() });
    }
    Ok(())
}

/// A file's encoded bytes cut from its (checked) part, with their own checksum checked.
pub fn file_bytes<'a>(f: &PackedFile, part: &PartInfo, bytes: &'a [u8]) -> Result<&'a [u8], PackError> {
    let end = f.offset.saturating_add(f.length);
    if end > bytes.len() as u64 {
        return Err(PackError::OutOfPart {
            path: f.path.clone(),
            part: part.name.clone(),
            offset: f.offset,
            end,
            size: bytes.len() as u64,
        });
    }
    let b = &bytes[f.offset as usize..end as usize];
    let got = sha256_hex(b);
    if got != f.sha256 {
        return Err(PackError::FileChecksum {
            path: f.path.clone(),
            part: part.name.clone(),
            offset: f.offset,
            end,
            got,
            want: f.sha256.clone(),
        });
    }
    Ok(b)
}

/// Decodes one packed file to its channels (scaled back, cut or zero-padded to the
/// original's length), checking its format against the manifest.
pub fn decode_file(f: &PackedFile, bytes: &[u8]) -> Result<Vec<Vec<f32>>, PackError> {
    let bad = |detail: String| PackError::Decode { path: f.path.clone(), detail };
    let d = crate::dsp::audio::decode_all(bytes).map_err(|e| bad(e.to_string()))?;
    if d.channels.len() != usize::from(f.channels) || d.sample_rate != f.sample_rate {
        return Err(bad(format!(
            "decodes to {} channels at {} Hz, the manifest says {} at {}",
            d.channels.len(),
            d.sample_rate,
            f.channels,
            f.sample_rate
        )));
    }
    let n = f.frames as usize;
    let mut out = d.channels;
    for c in &mut out {
        // A lossy codec's last page may round the length; FLAC gives it exactly.
        if c.len().abs_diff(n) > 4096 {
            return Err(bad(format!("decodes to {} samples per channel, the manifest says {n}", c.len())));
        }
        c.resize(n, 0.0);
        if f.scale != 1.0 {
            for v in c.iter_mut() {
                *v *= f.scale;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_is_the_next_power_of_two_and_quantization_round_trips() {
        assert_eq!(scale_for(&[vec![0.0, 0.3, -0.7]]), 1.0);
        assert_eq!(scale_for(&[vec![0.0, 0.06]]), 0.0625);
        assert_eq!(scale_for(&[vec![-0.0625]]), 0.0625);
        assert_eq!(scale_for(&[vec![1.5]]), 2.0);
        assert_eq!(scale_for(&[vec![0.0; 4]]), 1.0);
        for bits in [16, 24] {
            let x = [0.5f32, -1.0, 0.999_999, 1.0, 1e-9, -0.123_456_7];
            for v in x {
                let q = quantize(v, 1.0, bits);
                assert!(q < (1 << (bits - 1)) && q >= -(1 << (bits - 1)));
                let back = dequantize(q, 1.0, bits);
                assert!((back - v).abs() <= 1.0 / (1 << (bits - 1)) as f32, "{v} {back}");
                assert_eq!(quantize(back, 1.0, bits), q, "idempotent");
            }
        }
        // A power-of-two scale changes nothing but the range.
        assert_eq!(dequantize(quantize(0.01, 0.015_625, 16), 0.015_625, 16), 0.015_625 * (20972.0 / 32768.0));
    }

    #[test]
    fn parts_never_exceed_their_size_unless_one_file_does() {
        let mut p = PartPlanner::new(100);
        assert_eq!(p.place(60), (0, 0, false));
        assert_eq!(p.place(40), (0, 60, false));
        assert_eq!(p.place(1), (1, 0, true));
        assert_eq!(p.place(250), (2, 0, true));
        assert_eq!(p.place(10), (3, 0, true));
    }

    #[test]
    fn checks_name_the_part_and_what_to_do() {
        let info = PartInfo { name: "part-001.bin".into(), bytes: 3, sha256: sha256_hex(b"abc") };
        assert!(check_part(&info, b"abc").is_ok());
        let e = check_part(&info, b"abd").unwrap_err().to_string();
        assert!(e.contains("part-001.bin") && e.contains("copy part-001.bin again"), "{e}");
        let e = check_part(&info, b"ab").unwrap_err().to_string();
        assert!(e.contains("2 bytes") && e.contains("incomplete"), "{e}");
        let e = parse_manifest(b"{}").unwrap_err().to_string();
        assert!(e.contains("pack.json") && e.contains("biseld corpus pack"), "{e}");
    }
}

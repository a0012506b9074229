//! The sound-event corpus: its index (`corpus.json`), read by the synthesizer and the
//! trainer, written by `biseld corpus build`.
//!
//! Layout of a corpus folder:
//! - `corpus.json`: a [`CorpusIndex`].
//! - `events/<split>/<class_name>/<id>.wav`: mono, 32 kHz, float32, exactly
//!   [`EVENT_SAMPLES`] samples, level-normalized.
//! - `background/<split>/<id>.wav`: stereo, 32 kHz, float32 ambiences, exactly
//!   [`BACKGROUND_SECONDS`] long (the builder loops shorter sources).

use serde::{Deserialize, Serialize};

pub mod assemble;
pub mod attribution;
pub mod manifest;
pub mod pack;
pub mod signal;
pub mod split;
pub mod synth_sounds;
pub mod tiny;

/// Samples of one event clip: 5 s at 32 kHz.
pub const EVENT_SAMPLES: usize = 5 * crate::SAMPLE_RATE as usize;
/// 100-ms label frames of one event clip.
pub const EVENT_FRAMES: usize = 50;
/// Length of every background written by `biseld corpus build`, seconds: each file is
/// exactly this long (shorter sources are looped by the builder with a crossfade), so a
/// consumer needs no looping for a 60-s mixture; for longer mixtures it loops the file.
pub const BACKGROUND_SECONDS: usize = 60;

/// Data split of a source clip (docs/CONVENTIONS.md §8: 14:3:3 by source clip).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Valid,
    Test,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Valid, Split::Test];

    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Valid => "valid",
            Split::Test => "test",
        }
    }
}

/// One 5-s event sample.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventClip {
    /// Unique id (file stem).
    pub id: String,
    /// Class index 0–11 (docs/CONVENTIONS.md §3).
    pub class: usize,
    pub split: Split,
    /// Path relative to the corpus folder.
    pub path: String,
    /// Where it came from (package + file, or the synthesis recipe).
    pub source: String,
    /// Clips derived from one source clip or synthesis setting share a family (and a split).
    pub family: String,
    /// Made by procedural synthesis or TTS rather than recorded.
    pub synthetic: bool,
    /// Sample rate of the original before resampling, Hz.
    pub sample_rate_orig: u32,
    /// Effective bandwidth of the clip, Hz (the frequency below which 99 % of its energy lies).
    pub bandwidth_hz: f32,
    /// SPDX-style licence of the source.
    pub licence: String,
    /// Activity per 100-ms frame (length [`EVENT_FRAMES`]), from the dry clip's energy.
    pub active: Vec<bool>,
}

/// One two-channel background ambience.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Background {
    pub id: String,
    pub split: Split,
    pub path: String,
    pub source: String,
    pub synthetic: bool,
    pub licence: String,
    /// Length in seconds.
    pub seconds: f32,
}

/// `corpus.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CorpusIndex {
    /// Format version of this index.
    pub version: u32,
    /// sha256 (hex) of the committed manifest the corpus was built from.
    pub manifest_sha256: String,
    pub clips: Vec<EventClip>,
    pub backgrounds: Vec<Background>,
    /// Set by `biseld corpus unpack`: the pack (codec, settings, checksums) the samples came
    /// through. Absent in a built corpus (and not written then: its corpus.json is unchanged).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packed: Option<pack::PackOrigin>,
}

impl CorpusIndex {
    pub const VERSION: u32 = 1;

    /// The event clips of one split.
    pub fn clips_in(&self, split: Split) -> impl Iterator<Item = &EventClip> {
        self.clips.iter().filter(move |c| c.split == split)
    }

    /// The backgrounds of one split.
    pub fn backgrounds_in(&self, split: Split) -> impl Iterator<Item = &Background> {
        self.backgrounds.iter().filter(move |b| b.split == split)
    }
}

/// `corpus.json` could not be read as a [`CorpusIndex`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("corpus.json is not a usable corpus index ({detail}): rebuild the corpus with `biseld corpus build --out DIR`")]
pub struct IndexError {
    pub detail: String,
}

/// Parses the text of `corpus.json` and checks its format version.
pub fn parse_index(text: &str) -> Result<CorpusIndex, IndexError> {
    let index: CorpusIndex = serde_json::from_str(text).map_err(|e| IndexError { detail: e.to_string() })?;
    if index.version != CorpusIndex::VERSION {
        return Err(IndexError {
            detail: format!("format version {} (this build reads {})", index.version, CorpusIndex::VERSION),
        });
    }
    Ok(index)
}

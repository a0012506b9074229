//! Typed errors of the core library. Every message says what was wrong and what to do.

use thiserror::Error;

/// Errors while decoding or resampling audio.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AudioError {
    #[error(
        "the input is empty (0 bytes): give a WAV, FLAC or OGG Vorbis file with two channels (left ear, right ear)"
    )]
    Empty,
    #[error("the input is not a readable audio file ({detail}): give a WAV (PCM 8/16/24/32-bit or 32-bit float), FLAC or OGG Vorbis file")]
    NotAudio { detail: String },
    #[error("the WAV file is truncated: its header announces {expected} sample frames but only {got} are present; re-export or copy the file again")]
    Truncated { expected: u64, got: u64 },
    #[error(
        "the audio is mono (1 channel); BiSELD needs two ear signals (left, right): give a binaural stereo recording"
    )]
    Mono,
    #[error("the audio has {channels} channels; BiSELD needs exactly two (left ear, right ear): pick two of them explicitly (0-based: --channels L,R in the CLI, the ear-channels field in the page)")]
    TooManyChannels { channels: usize },
    #[error("channel {index} was asked for but the audio has only {channels} channels (0-based indices 0..{last})", last = channels - 1)]
    NoSuchChannel { index: usize, channels: usize },
    #[error("the audio holds a non-finite sample ({value}) at sample frame {frame} of channel {channel}; NaN or infinite samples cannot be analysed: fix or re-export the file")]
    NonFinite { channel: usize, frame: usize, value: f32 },
    #[error("the audio holds a sample of {value:e} at sample frame {frame} of channel {channel}, more than {limit} times full scale (±1): the file is damaged or its samples are not audio; re-export it normalized")]
    OutOfRange { channel: usize, frame: usize, value: f32, limit: f32 },
    #[error("the audio contains no samples: give a recording at least one sample long")]
    NoSamples,
    #[error("unsupported audio format: {detail}")]
    Unsupported { detail: String },
    #[error("sample rate {rate} Hz is not usable: it must be between 1000 and 768000 Hz")]
    BadSampleRate { rate: u32 },
    #[error("resampling from {from} Hz to {to} Hz failed: {detail}")]
    Resample { from: u32, to: u32, detail: String },
    #[error(
        "the left and right channels differ in length ({left} vs {right} samples): give both ears' samples together"
    )]
    LengthMismatch { left: usize, right: usize },
}

/// Errors of the BTFF extractor.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BtffError {
    #[error(
        "the left and right blocks differ in length ({left} vs {right} samples): push both ears' samples together"
    )]
    LengthMismatch { left: usize, right: usize },
    #[error("a non-finite sample ({value}) in the {ear} channel at sample {index}: NaN or infinite samples cannot be analysed")]
    NonFinite { ear: &'static str, index: u64, value: f32 },
    #[error("the stream was already finished: make a new extractor (or call reset) before pushing more samples")]
    Finished,
}

/// Errors while reading an NPY array.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum NpyError {
    #[error("not an NPY file: {detail}")]
    Format { detail: String },
    #[error("unsupported NPY array: {detail} (only little-endian float32, C order)")]
    Unsupported { detail: String },
}

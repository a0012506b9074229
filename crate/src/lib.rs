//! BiSELD: binaural sound event localization and detection.
//!
//! The core library. It holds no file, network or browser I/O, so the same code runs in
//! the native CLI and in the browser (`wasm32-unknown-unknown`). A recording travels:
//! [`dsp::audio::decode`] → [`dsp::audio::Resampler`] (to 32 kHz) → [`features::btff::Btff`]
//! (the eight-channel binaural time-frequency feature of the thesis, §4.2) → the model →
//! [`pipeline::accdoa`] events; [`pipeline`] holds the streaming path that joins them.
//! Training data come from [`hrtf`] and [`data`]; [`metrics`] scores the results. A recording analysed as
//! it arrives (a streamed file, the microphone) takes that road in one type,
//! `pipeline::Pipeline` (with the `model` feature).
//!
//! Conventions (docs/CONVENTIONS.md §2–§4): 32 kHz, hop 640, periodic Hann window 1280, FFT 2048; azimuth
//! 0° front, +90° right; classes in [`CLASS_NAMES`] order.

// One folder per stage; the README's layout table draws the data flow through them.
pub mod data;
pub mod dsp;
pub mod error;
pub mod explore;
pub mod features;
pub mod geometry;
pub mod hrtf;
pub mod metrics;
#[cfg(feature = "model")]
pub mod model;
pub mod pipeline;
pub mod rng;
pub mod wire;

pub use error::{AudioError, BtffError, NpyError};

/// The sample rate of all processing, in Hz (docs/CONVENTIONS.md §4).
pub const SAMPLE_RATE: u32 = 32_000;

/// The 12 sound event classes, indexed as docs/CONVENTIONS.md §3 fixes them.
pub const CLASS_NAMES: [&str; 12] = [
    "alarm",
    "baby",
    "cough",
    "crash",
    "dog",
    "female_scream",
    "female_speech",
    "fire",
    "knock",
    "male_scream",
    "male_speech",
    "phone",
];

/// The number of classes.
pub const N_CLASSES: usize = CLASS_NAMES.len();

/// Class indices by name: positions in [`CLASS_NAMES`].
pub mod class {
    pub const ALARM: usize = 0;
    pub const BABY: usize = 1;
    pub const COUGH: usize = 2;
    pub const CRASH: usize = 3;
    pub const DOG: usize = 4;
    pub const FEMALE_SCREAM: usize = 5;
    pub const FEMALE_SPEECH: usize = 6;
    pub const FIRE: usize = 7;
    pub const KNOCK: usize = 8;
    pub const MALE_SCREAM: usize = 9;
    pub const MALE_SPEECH: usize = 10;
    pub const PHONE: usize = 11;
    /// The speech classes, whose clips also make the babble backgrounds.
    pub const SPEECH: [usize; 2] = [FEMALE_SPEECH, MALE_SPEECH];

    pub fn is_speech(class: usize) -> bool {
        SPEECH.contains(&class)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_constants_name_their_classes() {
        let named = [
            (class::ALARM, "alarm"),
            (class::BABY, "baby"),
            (class::COUGH, "cough"),
            (class::CRASH, "crash"),
            (class::DOG, "dog"),
            (class::FEMALE_SCREAM, "female_scream"),
            (class::FEMALE_SPEECH, "female_speech"),
            (class::FIRE, "fire"),
            (class::KNOCK, "knock"),
            (class::MALE_SCREAM, "male_scream"),
            (class::MALE_SPEECH, "male_speech"),
            (class::PHONE, "phone"),
        ];
        assert_eq!(named.len(), N_CLASSES);
        for (c, name) in named {
            assert_eq!(CLASS_NAMES[c], name);
        }
        assert!(class::is_speech(class::MALE_SPEECH) && !class::is_speech(class::MALE_SCREAM));
    }
}

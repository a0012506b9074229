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

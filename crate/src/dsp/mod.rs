//! Signal processing building blocks: audio decoding, validation and resampling to 32 kHz
//! ([`audio`]), framing + FFT ([`stft`]) and the normalized triangular filter banks
//! ([`filterbank`]) that turn FFT bins into the 64 bands of a BTFF sub-map.

pub mod audio;
pub mod filterbank;
pub mod stft;

pub use filterbank::{BandScale, FilterBank};
pub use stft::{StereoStft, Stft, StftConfig};

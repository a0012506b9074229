//! Signal processing building blocks: framing + FFT ([`stft`]) and the normalized
//! triangular filter banks ([`filterbank`]) that turn FFT bins into the 64 bands of a BTFF
//! sub-map.

pub mod filterbank;
pub mod stft;

pub use filterbank::{BandScale, FilterBank};
pub use stft::{StereoStft, Stft, StftConfig};

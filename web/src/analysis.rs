//! Browser-independent analysis glue: bytes of a file → BTFF, with errors as text for the
//! page. Testable natively and under wasm-bindgen-test.

use biseld::audio::{self, ChannelPick};
use biseld::btff::{BtffConfig, Features};

/// The BTFF of an audio file held in memory, plus its duration in seconds.
pub fn btff_of_file(bytes: &[u8]) -> Result<(Features, f64), String> {
    let audio = audio::decode_32k(bytes, ChannelPick::Stereo).map_err(|e| e.to_string())?;
    let mut btff = BtffConfig::default().init();
    let feats = btff.compute(&audio.left, &audio.right).map_err(|e| e.to_string())?;
    Ok((feats, audio.duration_s()))
}

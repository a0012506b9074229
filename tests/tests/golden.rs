//! Golden file: the committed clip's BTFF equals the committed expected values (generated
//! once with `biseld features`, reviewed by eye in docs/img/golden_btff.png; see
//! scripts/make_golden.py). The wasm build is held to the same file and tolerance
//! (web/tests/golden_wasm.rs), so native and wasm agree.

// An integration test: a panic is its failure report (the workspace's `unwrap_used` lint
// covers library code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::type_complexity)]

use biseld::dsp::audio::{decode_32k, ChannelPick};
use biseld::features::btff::{ch, BtffConfig};

const WAV: &[u8] = include_bytes!("../data/golden.wav");
const NPY: &[u8] = include_bytes!("../data/golden_btff.npy");
/// dB, ms: well below any meaningful feature difference, well above float rounding.
const TOL: f32 = 1e-3;

#[test]
fn golden_clip_matches_its_committed_btff() {
    let audio = decode_32k(WAV, ChannelPick::Stereo).expect("golden clip decodes");
    let feats = BtffConfig::default().init().compute(&audio.left, &audio.right).expect("finite");
    let (shape, want) = biseld::data::npy::read_f32(NPY).expect("golden NPY");
    assert_eq!(shape, vec![8, 50, 64]);
    assert_eq!(feats.shape().to_vec(), shape);
    let worst = feats.as_slice().iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst < TOL, "max |now - golden| = {worst}");
}

#[test]
fn golden_clip_reads_as_designed() {
    // The clip's design (scripts/make_golden.py): right-side noise (ITD +0.3125 ms, ILD +6 dB),
    // silence, left-side noise (ITD −0.5 ms, ILD −4 dB). Frames well inside each part:
    let audio = decode_32k(WAV, ChannelPick::Stereo).expect("decodes");
    let f = BtffConfig::default().init().compute(&audio.left, &audio.right).expect("finite");
    let med = |c: usize, frames: std::ops::Range<usize>| {
        let mut v: Vec<f32> = frames.flat_map(|m| (0..64).map(move |b| (m, b))).map(|(m, b)| f.get(c, m, b)).collect();
        v.sort_by(f32::total_cmp);
        v[v.len() / 2]
    };
    assert!((med(ch::ITD, 2..18) - 0.3125).abs() < 0.02);
    assert!((med(ch::ILD, 2..18) - 6.0).abs() < 0.2);
    assert!((med(ch::ITD, 33..48) + 0.5).abs() < 0.02);
    assert!((med(ch::ILD, 33..48) + 4.0).abs() < 0.2);
    assert_eq!(med(ch::MS_L, 22..28), -120.0);
    assert_eq!(med(ch::ITD, 22..28), 0.0);
}

//! The shipped model (`models/biseld.biseld`): it loads from bytes, matches the BTFF
//! configuration and class list of this build, is rejected with a clear error when damaged,
//! reproduces its committed golden outputs (the same file the wasm test compares against),
//! and finds the reference events of the bundled demo clips at the right directions.

// An integration test: a panic is its failure report (the workspace's `unwrap_used` lint
// covers library code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::type_complexity)]
#![cfg(feature = "model")]

use biseld::features::btff::BtffConfig;
use biseld::model::{ModelFile, Predictor};
use biseld::pipeline::accdoa;
use biseld::pipeline::chunk::ChunkConfig;
use biseld_tests::{match_reference, reference_events};
use burn::tensor::Device;

const MODEL: &[u8] = include_bytes!("../../models/biseld.biseld");
const GOLDEN_WAV: &[u8] = include_bytes!("../data/golden.wav");
const GOLDEN_OUT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/golden_model_out.npy");
/// native flex vs the committed outputs (and, in web/tests, wasm flex vs the same file).
pub const TOL: f32 = 1e-4;

fn features(wav: &[u8]) -> biseld::features::btff::Features {
    let a = biseld::dsp::audio::decode_32k(wav, biseld::dsp::audio::ChannelPick::Stereo).expect("decodes");
    BtffConfig::default().init().compute(&a.left, &a.right).expect("BTFF")
}

#[test]
fn the_shipped_model_loads_and_matches_this_build() {
    let f = ModelFile::from_bytes(MODEL).expect("the shipped model parses");
    assert_eq!(f.header.class_names, biseld::CLASS_NAMES.map(String::from).to_vec());
    f.check_btff(&BtffConfig::default()).expect("same BTFF as the app extracts");
    assert!(f.header.training.get("epochs").is_some_and(|e| e.as_u64() > Some(0)), "the file records its training");
    // What the page shows of it: epochs and time over the whole --init chain, and the
    // validation SELD error at the file's own decoding settings (biseld tune-threshold).
    let s = biseld::model::training_summary(&f.header.training);
    assert!(s.epochs >= f.header.training["epochs"].as_u64().unwrap() && s.seconds > 0.0, "{s:?}");
    assert!(s.val_seld_error.is_some_and(|e| e > 0.0 && e < 1.0), "tuned with tune-threshold: {s:?}");
    let p = Predictor::from_bytes(MODEL, Device::flex()).expect("builds");
    assert!(burn::module::Module::num_params(&p.net) > 100_000);
}

#[test]
fn a_damaged_model_file_is_a_clear_error() {
    let cut = &MODEL[..MODEL.len() / 2];
    let e = ModelFile::from_bytes(cut).and_then(|f| f.build(&Device::flex()).map(|_| ())).unwrap_err().to_string();
    assert!(!e.is_empty() && !e.contains("panicked"), "{e}");
    let mut wrong = MODEL.to_vec();
    wrong[0] = b'X';
    let e = ModelFile::from_bytes(&wrong).unwrap_err().to_string();
    assert!(e.to_lowercase().contains("biseld") || e.contains("signature"), "{e}");
}

/// The CPU predictor runs the compiled inference plan (`biseld::model::infer`), and the plan
/// computes what burn's forward pass does, on the shipped weights and a real clip.
#[test]
fn the_inference_plan_computes_what_burn_does() {
    let mut p = Predictor::from_bytes(MODEL, Device::flex()).expect("builds");
    assert!(p.uses_plan(), "a flex predictor runs the plan");
    let f = features(GOLDEN_WAV);
    let planned = p.outputs(&f, &ChunkConfig::default()).expect("runs");
    p.set_plan(false);
    assert!(!p.uses_plan());
    let burn = p.outputs(&f, &ChunkConfig::default()).expect("runs");
    assert_eq!(planned.len(), burn.len());
    let worst = planned.iter().zip(&burn).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst < TOL, "max |plan − burn| = {worst}");
    assert!(burn.iter().any(|v| v.abs() > 0.1), "outputs that say something");
}

/// `BISELD_BLESS=1 cargo test … golden_outputs` rewrites the golden file after a new model
/// is shipped (then look at the diff of models/README.md, not at these numbers).
#[test]
fn golden_outputs_of_the_shipped_model() {
    let p = Predictor::from_bytes(MODEL, Device::flex()).expect("builds");
    let out = p.outputs(&features(GOLDEN_WAV), &ChunkConfig::default()).expect("runs");
    if std::env::var_os("BISELD_BLESS").is_some() {
        std::fs::write(GOLDEN_OUT, biseld::data::npy::write_f32(&[out.len() / 36, 36], &out)).expect("write golden");
    }
    let (shape, want) =
        biseld::data::npy::read_f32(&std::fs::read(GOLDEN_OUT).expect("golden outputs committed")).expect("golden NPY");
    assert_eq!(shape, vec![out.len() / 36, 36]);
    let worst = out.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst < TOL, "max |native − golden| = {worst}");
}

/// The page loads `models/biseld.f16.biseld`: it must be `biseld half` of the shipped model
/// (same header and size, and bit for bit the outputs of a fresh conversion, so it is remade
/// whenever the model is; the bytes differ only in burn's random parameter ids), and its
/// outputs on the golden clip stay within float16 rounding of the float32 model's (the
/// test-split scores of both are in models/README.md).
#[test]
fn the_float16_copy_the_page_loads_is_the_shipped_model_halved() {
    const F16: &[u8] = include_bytes!("../../models/biseld.f16.biseld");
    let stale = "models/biseld.f16.biseld is stale: rerun `biseld half --model models/biseld.biseld --out models/biseld.f16.biseld`";
    let fresh = ModelFile::from_bytes(MODEL).unwrap().to_f16(&Device::flex()).expect("converts").to_bytes();
    let p32 = Predictor::from_bytes(MODEL, Device::flex()).unwrap();
    let p16 = Predictor::from_bytes(F16, Device::flex()).unwrap();
    let pfresh = Predictor::from_bytes(&fresh, Device::flex()).unwrap();
    assert_eq!(p16.file.header, pfresh.file.header, "{stale}");
    assert_eq!(F16.len(), fresh.len(), "{stale}");
    let x = features(GOLDEN_WAV);
    let (a, b) = (p32.outputs(&x, &ChunkConfig::default()).unwrap(), p16.outputs(&x, &ChunkConfig::default()).unwrap());
    assert!(b == pfresh.outputs(&x, &ChunkConfig::default()).unwrap(), "{stale}");
    let worst = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
    println!("float16 weights: max output change {worst:.2e} on the golden clip");
    assert!(worst < 1e-2, "float16 weights changed an output by {worst}");
    assert_eq!(p16.threshold(), p32.threshold());
}

/// The first `frames` frames of a recording's features (tiled when it is shorter).
fn first_frames(f: &biseld::features::btff::Features, frames: usize) -> biseld::features::btff::Features {
    let mut data = Vec::with_capacity(8 * frames * 64);
    for c in 0..8 {
        let ch = f.channel(c);
        data.extend((0..frames * 64).map(|i| ch[i % ch.len()]));
    }
    biseld::features::btff::Features::from_raw(data).expect("whole frames")
}

/// The mirror-averaged prediction is left–right symmetric by construction: swapping the ears
/// mirrors it (x negated, y and z kept), and a sound equal in both ears gets x = 0. Exactly
/// so on whole windows (here 2 × 250 frames); a zero-padded last window is symmetric only to
/// ≈ 3e-3, because the padding (standardized 0) mirrors to ≤ 0.02 off 0 (the two ears'
/// standardization statistics differ that little), see `Mirror`.
#[test]
fn the_mirror_averaged_prediction_is_left_right_symmetric() {
    let mut p = Predictor::from_bytes(MODEL, Device::flex()).expect("builds");
    let a = biseld::dsp::audio::decode_32k(GOLDEN_WAV, biseld::dsp::audio::ChannelPick::Stereo).expect("decodes");
    let mut btff = BtffConfig::default().init();
    let f = first_frames(&btff.compute(&a.left, &a.right).expect("BTFF"), 500);
    let chunk = ChunkConfig::default();
    let gap = |p: &Predictor, f: &biseld::features::btff::Features| {
        let a = p.outputs(f, &chunk).expect("runs");
        let b = p.outputs(&f.mirrored(), &chunk).expect("runs");
        a.iter()
            .zip(&b)
            .enumerate()
            .map(|(i, (u, v))| if i % 3 == 0 { (u + v).abs() } else { (u - v).abs() })
            .fold(0.0f32, f32::max)
    };
    p.set_mirror_average(false);
    let plain = gap(&p, &f);
    assert!(plain > 1e-2, "the plain outputs were already symmetric ({plain}): nothing to test");
    p.set_mirror_average(true);
    let averaged = gap(&p, &f);
    assert!(averaged < 1e-4, "swapping the ears changed the mirror-averaged outputs by {averaged}");
    // The left ear in both: no lateral component at all.
    let same = first_frames(&btff.compute(&a.left, &a.left).expect("BTFF"), 500);
    let o = p.outputs(&same, &chunk).expect("runs");
    let x = o.iter().step_by(3).map(|v| v.abs()).fold(0.0f32, f32::max);
    assert!(x < 1e-4, "a sound equal in both ears got a lateral output {x}");
}

/// The demo clips of the app: every reference event is found (same class, overlapping in
/// time) at the right direction (≤ 20°), for at least three quarters of the clips' events
/// (18 of 24). The shipped model finds 18 (models/README.md; earlier models: CHANGELOG.md).
#[test]
fn the_shipped_model_finds_the_demo_events() {
    let p = Predictor::from_bytes(MODEL, Device::flex()).expect("builds");
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/demo");
    let (mut total, mut found) = (0usize, 0usize);
    for stem in ["demo_test_00000", "demo_test_h_00000", "demo_test_v_00000"] {
        let wav = std::fs::read(format!("{dir}/{stem}.wav")).expect("demo clip");
        let csv = std::fs::read_to_string(format!("{dir}/{stem}.csv")).expect("demo labels");
        let rows = biseld::data::labels::parse(&csv).expect("labels parse");
        let out = p.outputs(&features(&wav), &ChunkConfig::default()).expect("runs");
        // The model's own threshold, as the page applies it.
        let events = accdoa::decode_events(&out, 0, p.threshold());
        let refs = reference_events(&rows);
        let m = match_reference(&refs, &events);
        for (r, a) in refs.iter().zip(&m) {
            println!(
                "{stem}: {} {:?} frames {}–{} → {a:?}",
                biseld::CLASS_NAMES[r.class as usize],
                r.direction,
                r.start,
                r.end
            );
        }
        total += refs.len();
        found += m.iter().filter(|a| a.is_some_and(|a| a <= 20.0)).count();
    }
    println!("found {found} of {total} reference events within 20°");
    assert!(found * 4 >= total * 3, "only {found} of {total} demo events found within 20°");
}

//! Native equals wasm for the model: the shipped model run by burn's flex backend compiled
//! to wasm (simd128, single thread; in headless Chromium via wasm-bindgen-test-runner) gives the
//! outputs the native build committed in tests/data/golden_model_out.npy
//! (tests/tests/shipped_model.rs checks native against the same file).
//! Run: `CHROMEDRIVER=$(command -v chromedriver) cargo test -p biseld-web --target
//! wasm32-unknown-unknown --test model_wasm`.
#![cfg(target_arch = "wasm32")]
// An integration test: a panic is its failure report.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::type_complexity)]

use biseld_web::engine::Engine;
use wasm_bindgen_test::wasm_bindgen_test;

// In Chromium (wasm-bindgen-test-runner drives it through $CHROMEDRIVER; flags in
// web/webdriver.json), the engine the page runs, not Node.js.
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

const MODEL: &[u8] = include_bytes!("../../models/biseld.biseld");
const WAV: &[u8] = include_bytes!("../../tests/data/golden.wav");
const GOLDEN: &[u8] = include_bytes!("../../tests/data/golden_model_out.npy");
/// The tolerance of tests/tests/shipped_model.rs (native against the same file).
const TOL: f32 = 1e-4;

/// The shipped model runs in wasm and gives the native build's committed outputs.
#[wasm_bindgen_test]
fn wasm_model_runs_the_golden_clip() {
    let engine = Engine::from_bytes(MODEL).expect("the shipped model loads in wasm");
    let (left, right) = Engine::decode(WAV).expect("golden clip decodes");
    let feats = engine.btff_config().init().compute(&left, &right).expect("BTFF");
    let (out, _events) = engine.infer(&feats, &mut |_, _| {}).expect("inference");
    assert_eq!(out.len(), feats.frames().div_ceil(5) * 36);
    assert!(out.iter().all(|v| v.is_finite() && v.abs() <= 1.0));
    let (shape, want) = biseld::data::npy::read_f32(GOLDEN).expect("golden NPY");
    assert_eq!(shape, vec![out.len() / 36, 36]);
    let worst = out.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst < TOL, "max |wasm − native golden| = {worst}");
}

#[wasm_bindgen_test]
fn a_damaged_model_is_a_clear_error_in_wasm() {
    let e = Engine::from_bytes(&MODEL[..1000]).unwrap_err();
    assert!(e.contains("model file"), "{e}");
}

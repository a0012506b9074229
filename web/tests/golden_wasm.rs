//! Native equals wasm: the BTFF of the committed golden clip, computed in wasm (headless
//! Chromium via wasm-bindgen-test-runner and chromedriver), matches the golden values the
//! native build produced. Run: `CHROMEDRIVER=$(command -v chromedriver) cargo test -p
//! biseld-web --target wasm32-unknown-unknown --test golden_wasm`.
#![cfg(target_arch = "wasm32")]
// An integration test: a panic is its failure report.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::type_complexity)]

use wasm_bindgen_test::wasm_bindgen_test;

// In Chromium (wasm-bindgen-test-runner drives it through $CHROMEDRIVER; flags in
// web/webdriver.json), the engine the page runs, not Node.js.
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_browser);

const WAV: &[u8] = include_bytes!("../../tests/data/golden.wav");
const NPY: &[u8] = include_bytes!("../../tests/data/golden_btff.npy");
/// Same tolerance as the native golden test (tests/tests/golden.rs).
const TOL: f32 = 1e-3;

#[wasm_bindgen_test]
fn wasm_btff_equals_the_native_golden_values() {
    let (left, right) = biseld_web::engine::Engine::decode(WAV).expect("golden clip decodes");
    let feats = biseld::features::btff::BtffConfig::default().init().compute(&left, &right).expect("BTFF");
    let (shape, want) = biseld::data::npy::read_f32(NPY).expect("golden NPY");
    assert_eq!(shape, feats.shape().to_vec());
    let worst = feats.as_slice().iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst < TOL, "max |wasm - native| = {worst}");
}

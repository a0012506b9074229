//! The shipped model on WebGPU equals the CPU: in a dedicated worker of headless Chromium
//! with WebGPU on SwiftShader (web/webdriver.json has the flags of docs/CONVENTIONS.md §13), burn's wgpu
//! backend runs the golden clip (1 s, one window: SwiftShader is slow) and gives the native
//! build's committed outputs (tests/data/golden_model_out.npy) within [`TOL`]; the analysis
//! worker's warm-up check ([`gpu::check_warmup`]) passes on the same model; and the page's
//! `auto` policy leaves this software adapter to the CPU. Run (scripts/test.sh does):
//! `CHROMEDRIVER=$(command -v chromedriver) WASM_BINDGEN_TEST_TIMEOUT=600 cargo test
//! -p biseld-web-gpu --target wasm32-unknown-unknown`.
#![cfg(target_arch = "wasm32")]
// An integration test: a panic is its failure report.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::type_complexity)]

use biseld_web::engine::Engine;
use biseld_web::gpu::{self, Decision};
use wasm_bindgen_test::wasm_bindgen_test;

// In a dedicated worker, as the app runs it (web/src/bin/worker.rs). On the page's main
// thread, SwiftShader's long first pipeline compilations kept the renderer from answering
// chromedriver for 30 s in a CI run ("Timed out receiving message from renderer").
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

const MODEL: &[u8] = include_bytes!("../../../models/biseld.biseld");
const WAV: &[u8] = include_bytes!("../../../tests/data/golden.wav");
const GOLDEN: &[u8] = include_bytes!("../../../tests/data/golden_model_out.npy");
/// |WebGPU − native flex| allowed on the golden clip (outputs are tanh values in [−1, 1]);
/// the measured difference is printed by the test and recorded in docs/APP.md.
const TOL: f32 = 1e-4;

fn now() -> f64 {
    js_sys::Date::now()
}

/// The one test that starts the device (burn allows one WebGPU init per page).
#[wasm_bindgen_test]
async fn webgpu_gives_the_native_outputs_on_swiftshader() {
    let adapter = gpu::probe_adapter().await.expect("a WebGPU adapter: web/webdriver.json enables SwiftShader");
    assert!(adapter.fallback, "headless Chromium here has only SwiftShader, a fallback adapter: {adapter:?}");
    // The page's policy: auto keeps a software adapter's work on the CPU; forcing takes it.
    assert!(matches!(gpu::decide(gpu::Backend::Auto, &Ok(adapter.clone())), Decision::Cpu(_)));
    assert!(matches!(gpu::decide(gpu::Backend::WebGpu, &Ok(adapter)), Decision::Gpu(_)));

    let engine = Engine::from_bytes(MODEL).expect("the shipped model loads");
    let t0 = now();
    let device = biseld_web_gpu::init_device().await.expect("burn's WebGPU device starts");
    let on_gpu = biseld_web_gpu::model_on(MODEL, device).expect("the model goes onto the device");
    // The analysis worker's warm-up check, on the WebGPU worker's code.
    let warm = gpu::warmup_features(&engine).expect("warm-up features");
    let (cpu, _) = engine.infer(&warm, &mut |_, _| {}).expect("CPU warm-up");
    let gpu_warm = biseld_web_gpu::outputs(&on_gpu, &warm, &mut |_| {}).await.expect("WebGPU warm-up");
    gpu::check_warmup(&gpu_warm, &cpu).expect("the warm-up window agrees with the CPU");
    let t1 = now();
    let (left, right) = Engine::decode(WAV).expect("golden clip decodes");
    let feats = engine.btff_config().init().compute(&left, &right).expect("BTFF");
    let mut fractions = Vec::new();
    let out = biseld_web_gpu::outputs(&on_gpu, &feats, &mut |f| fractions.push(f)).await.expect("inference on WebGPU");
    let golden_ms = now() - t1;
    assert!(fractions.last().is_some_and(|f| (f - 1.0).abs() < 1e-9), "progress reaches the end: {fractions:?}");
    let (shape, want) = biseld::data::npy::read_f32(GOLDEN).expect("golden NPY");
    assert_eq!(shape, vec![out.len() / 36, 36]);
    let worst = gpu::max_difference(&out, &want);
    web_sys::console::log_1(
        &format!(
            "WebGPU (SwiftShader): device + model + warm-up window {:.0} ms, golden clip {golden_ms:.0} ms, max |webgpu - native| = {worst:e}",
            t1 - t0
        )
        .into(),
    );
    assert!(worst < TOL, "max |webgpu − native golden| = {worst}");
}

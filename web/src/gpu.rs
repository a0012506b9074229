//! Which backend runs file analysis, and getting a WebGPU device for it in the worker.
//!
//! Policy (issue 5, docs/APP.md "Backends"): `auto` uses WebGPU only on a hardware adapter
//! (software adapters such as SwiftShader were measured about 400× slower than flex in wasm);
//! `webgpu` uses any adapter, software ones too (and says so); `cpu` never touches WebGPU.
//! burn's WebGPU device is initialized at most once per worker (a second init panics), every
//! asynchronous step has a timeout, and before the device is used a warm-up window must give
//! the CPU's outputs (within [`GPU_TOLERANCE`]); any failure leaves the analysis on the CPU
//! with a note saying why.

/// What the browser's `navigator.gpu.requestAdapter()` gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Adapter {
    /// Vendor, architecture and description as the browser reports them (may be empty).
    pub description: String,
    /// `GPUAdapterInfo.isFallbackAdapter`: a software implementation (e.g. SwiftShader).
    pub fallback: bool,
}

/// Where file analysis will run, and the sentence the page shows about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decision {
    Cpu(String),
    Gpu(String),
}

/// Largest |WebGPU − CPU| difference of the warm-up outputs accepted (tanh outputs in
/// [−1, 1]; TOOLCHAIN.md measured agreement within 1.1e-7 for a small CRNN).
pub const GPU_TOLERANCE: f32 = 1e-3;

/// The backend for a page choice (`auto`, `webgpu`, `cpu`) and what the adapter probe found.
pub fn decide(choice: &str, adapter: &Result<Adapter, String>) -> Decision {
    let name =
        |a: &Adapter| if a.description.is_empty() { "an unnamed adapter".to_string() } else { a.description.clone() };
    match (choice, adapter) {
        ("cpu", _) => Decision::Cpu("CPU (burn flex in wasm, simd128), as chosen.".into()),
        (_, Err(why)) => Decision::Cpu(format!("No WebGPU here ({why}): analysing on the CPU (burn flex in wasm).")),
        ("webgpu", Ok(a)) if a.fallback => Decision::Gpu(format!(
            "WebGPU on {}, a software adapter: forced, and much slower than the CPU backend.",
            name(a)
        )),
        ("webgpu", Ok(a)) => Decision::Gpu(format!("WebGPU on {}, as chosen.", name(a))),
        (_, Ok(a)) if a.fallback => Decision::Cpu(format!(
            "The only WebGPU adapter, {}, is a software one (far slower than the CPU here): analysing on the CPU. Choose webgpu to force it.",
            name(a)
        )),
        (_, Ok(a)) => Decision::Gpu(format!("WebGPU on {}.", name(a))),
    }
}

/// The largest difference between two output vectors (infinite when the lengths differ or a
/// value is not finite).
pub fn max_difference(a: &[f32], b: &[f32]) -> f32 {
    if a.len() != b.len() {
        return f32::INFINITY;
    }
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, |m, d| if d.is_nan() { f32::INFINITY } else { m.max(d) })
}

#[cfg(target_arch = "wasm32")]
pub use browser::*;

/// The default build: no WebGPU backend compiled in (see web/Cargo.toml: burn's `webgpu`
/// feature slowed its flex backend in wasm ~80× on small windows). The adapter probe says
/// so, and `decide` then keeps every choice on the CPU with that reason.
#[cfg(all(target_arch = "wasm32", not(biseld_webgpu)))]
mod browser {
    use burn::tensor::Device;

    use super::Adapter;
    use crate::engine::Engine;

    pub async fn probe_adapter() -> Result<Adapter, String> {
        Err("this build has no WebGPU backend: build with RUSTFLAGS='--cfg biseld_webgpu -C target-feature=+simd128', docs/APP.md".into())
    }

    pub async fn init_device() -> Result<Device, String> {
        Err("this build has no WebGPU backend".into())
    }

    pub async fn engine_on_gpu(_: &Engine, _: Device, _: &dyn Fn() -> f64) -> Result<(Engine, f64), String> {
        Err("this build has no WebGPU backend".into())
    }
}

#[cfg(all(target_arch = "wasm32", biseld_webgpu))]
mod browser {
    use std::future::Future;

    use burn::tensor::Device;
    use futures_util::future::{select, Either};
    use js_sys::{Function, Promise, Reflect};
    use wasm_bindgen::{JsCast, JsValue};
    use wasm_bindgen_futures::JsFuture;

    use super::{max_difference, Adapter, GPU_TOLERANCE};
    use crate::engine::Engine;

    /// Longest waits: the adapter, the device, and the warm-up window (SwiftShader compiles
    /// its shaders on first use: ≈ 18 s measured for a small CRNN).
    pub const ADAPTER_TIMEOUT_MS: i32 = 10_000;
    pub const DEVICE_TIMEOUT_MS: i32 = 20_000;
    pub const WARMUP_TIMEOUT_MS: i32 = 150_000;

    /// `fut`, or an error naming `what` after `ms` milliseconds.
    pub async fn with_timeout<T>(fut: impl Future<Output = T>, ms: i32, what: &str) -> Result<T, String> {
        // `setTimeout` of whatever global this runs in (the worker; a page in the wasm tests).
        let timer = JsFuture::from(Promise::new(&mut |resolve, _| {
            let global = js_sys::global();
            if let Ok(set) = field(&global, "setTimeout").dyn_into::<Function>() {
                let _ = set.call2(&global, &resolve, &JsValue::from(ms));
            }
        }));
        let fut = std::pin::pin!(fut);
        match select(fut, timer).await {
            Either::Left((v, _)) => Ok(v),
            Either::Right(_) => Err(format!("{what} took longer than {} s", ms / 1000)),
        }
    }

    fn field(v: &JsValue, key: &str) -> JsValue {
        Reflect::get(v, &JsValue::from_str(key)).unwrap_or(JsValue::UNDEFINED)
    }

    /// Asks the browser for a WebGPU adapter (`navigator.gpu.requestAdapter()`).
    pub async fn probe_adapter() -> Result<Adapter, String> {
        let gpu = field(&field(&js_sys::global(), "navigator"), "gpu");
        if gpu.is_undefined() || gpu.is_null() {
            return Err("this browser offers no navigator.gpu".into());
        }
        let request: Function =
            field(&gpu, "requestAdapter").dyn_into().map_err(|_| "navigator.gpu has no requestAdapter".to_string())?;
        let promise: Promise = request
            .call0(&gpu)
            .and_then(|p| p.dyn_into().map_err(JsValue::from))
            .map_err(|e| format!("requestAdapter failed: {e:?}"))?;
        let adapter = with_timeout(JsFuture::from(promise), ADAPTER_TIMEOUT_MS, "asking for a WebGPU adapter")
            .await?
            .map_err(|e| format!("requestAdapter failed: {e:?}"))?;
        if adapter.is_null() || adapter.is_undefined() {
            return Err("the browser has WebGPU but no adapter for it".into());
        }
        let info = field(&adapter, "info");
        let fallback = field(&info, "isFallbackAdapter")
            .as_bool()
            .or_else(|| field(&adapter, "isFallbackAdapter").as_bool())
            .unwrap_or(false);
        let description = ["vendor", "architecture", "description"]
            .iter()
            .filter_map(|k| field(&info, k).as_string())
            .filter(|s| !s.is_empty())
            .collect::<Vec<_>>()
            .join(" ");
        Ok(Adapter { description, fallback })
    }

    /// burn's WebGPU device (call once per worker: the caller keeps the result).
    pub async fn init_device() -> Result<Device, String> {
        with_timeout(Device::wgpu_options().init_async(), DEVICE_TIMEOUT_MS, "starting the WebGPU device")
            .await?
            .map_err(|e| format!("the WebGPU device could not start: {e}"))
    }

    /// `engine` with file analysis on `device`, after a warm-up window of a test tone on
    /// both backends agrees within [`GPU_TOLERANCE`]; returns the engine and the warm-up ms.
    pub async fn engine_on_gpu(
        engine: &Engine,
        device: Device,
        clock: &dyn Fn() -> f64,
    ) -> Result<(Engine, f64), String> {
        let on_gpu = engine.with_gpu(Some(device))?;
        let feats = warmup_features(engine)?;
        let (cpu, _) = engine.infer(&feats, &mut |_, _| {})?;
        let t0 = clock();
        let (gpu, _) =
            with_timeout(on_gpu.infer_async(&feats, &mut |_, _| {}), WARMUP_TIMEOUT_MS, "the WebGPU warm-up window")
                .await??;
        let ms = clock() - t0;
        let d = max_difference(&gpu, &cpu);
        if d > GPU_TOLERANCE {
            return Err(format!(
                "WebGPU's outputs differ from the CPU's by {d} on the warm-up window (tolerance {GPU_TOLERANCE})"
            ));
        }
        Ok((on_gpu, ms))
    }

    /// The BTFF of one second of a tone moving between the ears (a real input, not zeros,
    /// so the comparison exercises every layer).
    fn warmup_features(engine: &Engine) -> Result<biseld::btff::Features, String> {
        let n = biseld::SAMPLE_RATE as usize;
        let tone = |i: usize, lag: usize| (((i + lag) as f32) * 0.07).sin() * 0.2 * (1.0 + (i as f32 * 3e-4).sin());
        let left: Vec<f32> = (0..n).map(|i| tone(i, 0)).collect();
        let right: Vec<f32> = (0..n).map(|i| 0.6 * tone(i, 9)).collect();
        engine.btff_config().init().compute(&left, &right).map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hw() -> Result<Adapter, String> {
        Ok(Adapter { description: "nvidia ampere".into(), fallback: false })
    }
    fn sw() -> Result<Adapter, String> {
        Ok(Adapter { description: "google swiftshader".into(), fallback: true })
    }

    #[test]
    fn auto_uses_only_hardware_adapters() {
        assert!(matches!(decide("auto", &hw()), Decision::Gpu(n) if n.contains("nvidia ampere")));
        assert!(
            matches!(decide("auto", &sw()), Decision::Cpu(n) if n.contains("software") && n.contains("swiftshader"))
        );
        assert!(
            matches!(decide("auto", &Err("no navigator.gpu".into())), Decision::Cpu(n) if n.contains("no navigator.gpu"))
        );
    }

    #[test]
    fn forcing_webgpu_takes_software_adapters_and_says_so() {
        assert!(matches!(decide("webgpu", &sw()), Decision::Gpu(n) if n.contains("software")));
        assert!(matches!(decide("webgpu", &hw()), Decision::Gpu(_)));
        // Forcing cannot conjure an adapter.
        assert!(matches!(decide("webgpu", &Err("none".into())), Decision::Cpu(_)));
    }

    #[test]
    fn cpu_never_touches_webgpu() {
        for a in [hw(), sw(), Err("x".into())] {
            assert!(matches!(decide("cpu", &a), Decision::Cpu(_)));
        }
    }

    #[test]
    fn differences_refuse_nan_and_misfits() {
        assert_eq!(max_difference(&[0.5, -0.25], &[0.5, -0.5]), 0.25);
        assert_eq!(max_difference(&[0.5], &[0.5, 0.1]), f32::INFINITY);
        assert_eq!(max_difference(&[f32::NAN], &[0.0]), f32::INFINITY);
    }
}

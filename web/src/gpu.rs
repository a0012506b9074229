//! Which backend runs file analysis, and getting a WebGPU device for it in the worker.
//!
//! Policy (docs/APP.md "Backends"): `auto` uses WebGPU only on a hardware adapter
//! (software adapters such as SwiftShader were measured about 400× slower than flex in wasm);
//! `webgpu` uses any adapter, software ones too (and says so); `cpu` never touches WebGPU.
//! WebGPU runs in its own worker (`web/gpu`, started by the CPU worker through
//! [`ModelWorker`] only when file analysis goes to WebGPU), which initializes burn's WebGPU
//! device at most once (a second init panics). Every asynchronous step has a timeout, and before WebGPU is
//! used a warm-up window must give the CPU's outputs (within [`GPU_TOLERANCE`]); any failure
//! leaves the analysis on the CPU with a note saying why.

pub use crate::backend::Backend;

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
/// [−1, 1]; docs/CONVENTIONS.md §13 records agreement within 1.1e-7 for a small CRNN).
pub const GPU_TOLERANCE: f32 = 1e-3;

/// The backend for a page choice ([`Backend`]: `auto`, `webgpu`, `cpu`) and what the adapter
/// probe found.
pub fn decide(choice: Backend, adapter: &Result<Adapter, String>) -> Decision {
    let name =
        |a: &Adapter| if a.description.is_empty() { "an unnamed adapter".to_string() } else { a.description.clone() };
    match (choice, adapter) {
        (Backend::Cpu, _) => Decision::Cpu("CPU (burn flex in wasm, simd128), as chosen.".into()),
        (_, Err(why)) => Decision::Cpu(format!("No WebGPU here ({why}): analysing on the CPU (burn flex in wasm).")),
        (Backend::WebGpu, Ok(a)) if a.fallback => Decision::Gpu(format!(
            "WebGPU on {}, a software adapter: forced, and much slower than the CPU backend.",
            name(a)
        )),
        (Backend::WebGpu, Ok(a)) => Decision::Gpu(format!("WebGPU on {}, as chosen.", name(a))),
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

/// The BTFF of one second of a tone moving between the ears: the warm-up window both
/// backends run before WebGPU is used (a real input, not zeros, so the comparison exercises
/// every layer).
pub fn warmup_features(engine: &crate::engine::Engine) -> Result<biseld::features::btff::Features, String> {
    let n = biseld::SAMPLE_RATE as usize;
    let tone = |i: usize, lag: usize| (((i + lag) as f32) * 0.07).sin() * 0.2 * (1.0 + (i as f32 * 3e-4).sin());
    let left: Vec<f32> = (0..n).map(|i| tone(i, 0)).collect();
    let right: Vec<f32> = (0..n).map(|i| 0.6 * tone(i, 9)).collect();
    engine.btff_config().init().compute(&left, &right).map_err(|e| e.to_string())
}

/// Whether WebGPU's outputs of the warm-up window may stand in for the CPU's.
pub fn check_warmup(gpu: &[f32], cpu: &[f32]) -> Result<(), String> {
    let d = max_difference(gpu, cpu);
    if d > GPU_TOLERANCE {
        return Err(format!(
            "WebGPU's outputs differ from the CPU's by {d} on the warm-up window (tolerance {GPU_TOLERANCE})"
        ));
    }
    Ok(())
}

#[cfg(target_arch = "wasm32")]
pub use browser::*;

/// The browser side: the adapter probe and timeouts (both workers), and the CPU worker's
/// handle on the workers it starts ([`ModelWorker`]: the WebGPU worker, CPU helpers).
#[cfg(target_arch = "wasm32")]
mod browser {
    use std::cell::{Cell, RefCell};
    use std::collections::HashMap;
    use std::future::Future;
    use std::rc::Rc;

    use futures_util::future::{select, Either};
    use js_sys::{Function, Promise, Reflect};
    use wasm_bindgen::prelude::*;
    use wasm_bindgen::JsCast;
    use wasm_bindgen_futures::JsFuture;
    use web_sys::{MessageEvent, Worker};

    use super::Adapter;
    use crate::protocol::{is_started, object, FromGpu, Outbox, ToGpu};

    /// The WebGPU worker's script (trunk's loader shim of `web/gpu`'s `gpu_worker` binary),
    /// relative to the CPU worker that starts it.
    pub const GPU_WORKER_URL: &str = "./gpu_worker_loader.js";
    /// Longest waits: the adapter; the WebGPU worker's script (≈ 5 MB gzipped), burn's
    /// device and the model on it; and the warm-up window (SwiftShader compiles its shaders
    /// on first use: ≈ 18 s measured for a small CRNN, 58 s for this network, measured 2026-12-15).
    pub const ADAPTER_TIMEOUT_MS: i32 = 10_000;
    pub const START_TIMEOUT_MS: i32 = 60_000;
    pub const WARMUP_TIMEOUT_MS: i32 = 150_000;
    /// The analysis worker's own script, started again as a CPU helper
    /// ([`ModelWorker::spawn_helper`]), and the worker name that tells it so.
    pub const HELPER_URL: &str = "./worker_loader.js";
    pub const HELPER_NAME: &str = "biseld-cpu-helper";

    /// `fut`, or an error naming `what` after `ms` milliseconds.
    pub async fn with_timeout<T>(fut: impl Future<Output = T>, ms: i32, what: &str) -> Result<T, String> {
        // `setTimeout` of whatever global this runs in (a worker; a page in the wasm tests).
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

    /// A JS exception or rejection as text.
    pub fn js_text(e: &JsValue) -> String {
        e.as_string()
            .or_else(|| js_sys::Error::from(e.clone()).message().as_string())
            .unwrap_or_else(|| format!("{e:?}"))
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
            .and_then(|p| p.dyn_into())
            .map_err(|e| format!("requestAdapter failed: {}", js_text(&e)))?;
        let adapter = with_timeout(JsFuture::from(promise), ADAPTER_TIMEOUT_MS, "asking for a WebGPU adapter")
            .await?
            .map_err(|e| format!("requestAdapter failed: {}", js_text(&e)))?;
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

    /// Why WebGPU cannot start when the server has no WebGPU worker (a 404 for its script):
    /// `scripts/serve.sh` serves the page before the worker's build has finished.
    pub const WORKER_NOT_BUILT: &str = "the WebGPU worker is not on this server yet (scripts/serve.sh serves the page \
         first and builds the worker after it: reload the page once it says the worker is ready)";

    /// Checks, with a HEAD request, that the server has the WebGPU worker's script; only a
    /// 404 counts as absent (offline, the service worker may still hold a copy of it).
    pub async fn worker_script_present() -> Result<(), String> {
        let global = js_sys::global();
        let Ok(fetch) = field(&global, "fetch").dyn_into::<Function>() else { return Ok(()) };
        let init = object(&[("method", "HEAD".into()), ("cache", "no-store".into())]);
        let Ok(promise) =
            fetch.call2(&global, &JsValue::from_str(GPU_WORKER_URL), &init).and_then(|p| p.dyn_into::<Promise>())
        else {
            return Ok(());
        };
        match JsFuture::from(promise).await {
            Ok(resp) if field(&resp, "status").as_f64() == Some(404.0) => Err(WORKER_NOT_BUILT.into()),
            _ => Ok(()),
        }
    }

    /// The CPU worker's handle on a worker that runs the network for it (a nested dedicated
    /// worker), either of two kinds that speak the same requests ([`ToGpu`]: load a model, the
    /// outputs of features):
    /// - the WebGPU worker ([`ModelWorker::spawn_gpu`]), started only when file analysis is to
    ///   run on WebGPU, so the page never loads burn's wgpu runtime otherwise, and the CPU
    ///   worker's flex backend stays fast (compiled with burn's `webgpu` feature, flex in wasm
    ///   was ≈ 80× slower on small windows, measured 2026-12-15);
    /// - a CPU helper ([`ModelWorker::spawn_helper`]): the analysis worker's own script under the
    ///   name [`HELPER_NAME`], which takes a share of a file's windows on another core.
    ///
    /// Requests carry an id; the answer ([`FromGpu`]) with that id resolves them. If the worker
    /// dies, every open request fails with the reason, and so does every later one.
    pub struct ModelWorker {
        /// What the worker is, for messages ("the WebGPU worker").
        label: &'static str,
        worker: Worker,
        outbox: Outbox,
        next: Cell<u32>,
        /// Open requests: the promise to resolve when the answer with that id has come.
        waiting: Rc<RefCell<HashMap<u32, Function>>>,
        /// Answers that have come, until their request takes them.
        answers: Rc<RefCell<HashMap<u32, FromGpu>>>,
        dead: Rc<RefCell<Option<String>>>,
        _on_message: Closure<dyn FnMut(MessageEvent)>,
        _on_error: Closure<dyn FnMut(web_sys::Event)>,
    }

    impl ModelWorker {
        /// Starts the WebGPU worker; `progress(fraction)` receives its progress on a file.
        pub fn spawn_gpu(progress: impl Fn(f64) + 'static) -> Result<Self, String> {
            let worker = Worker::new(GPU_WORKER_URL)
                .map_err(|e| format!("the WebGPU worker could not start: {}", js_text(&e)))?;
            Self::with(worker, "the WebGPU worker", progress)
        }

        /// Starts a CPU helper: the analysis worker's script named [`HELPER_NAME`].
        pub fn spawn_helper() -> Result<Self, String> {
            let options = web_sys::WorkerOptions::new();
            options.set_name(HELPER_NAME);
            let worker = Worker::new_with_options(HELPER_URL, &options)
                .map_err(|e| format!("a CPU helper worker could not start: {}", js_text(&e)))?;
            Self::with(worker, "a CPU helper worker", |_| {})
        }

        fn with(worker: Worker, label: &'static str, progress: impl Fn(f64) + 'static) -> Result<Self, String> {
            let waiting: Rc<RefCell<HashMap<u32, Function>>> = Rc::default();
            let answers: Rc<RefCell<HashMap<u32, FromGpu>>> = Rc::default();
            let outbox = Outbox::new(worker.clone());
            let dead: Rc<RefCell<Option<String>>> = Rc::default();
            // The worker is lost (its script failed, its wasm panicked, it sent what cannot be
            // read): every open request fails with the reason, and every later one at once.
            let (wait, d) = (waiting.clone(), dead.clone());
            let stopped = Rc::new(move |detail: String| {
                *d.borrow_mut() = Some(format!("{label} stopped: {detail}"));
                let open: Vec<Function> = wait.borrow_mut().drain().map(|(_, f)| f).collect();
                for resolve in open {
                    let _ = resolve.call0(&JsValue::NULL);
                }
            });
            let (o, wait, ans, stop) = (outbox.clone(), waiting.clone(), answers.clone(), stopped.clone());
            let on_message = Closure::<dyn FnMut(MessageEvent)>::new(move |ev: MessageEvent| {
                let msg = ev.data();
                if is_started(&msg) {
                    return o.started();
                }
                match FromGpu::decode(&msg) {
                    Ok(FromGpu::Progress { fraction, .. }) => progress(fraction),
                    Ok(FromGpu::Panic { message }) => stop(format!("it crashed: {message}")),
                    Ok(FromGpu::Error { id: None, message }) => stop(message),
                    Ok(answer) => {
                        let Some(id) = answer.id() else { return };
                        let resolve = wait.borrow_mut().remove(&id);
                        if let Some(resolve) = resolve {
                            ans.borrow_mut().insert(id, answer);
                            let _ = resolve.call0(&JsValue::NULL);
                        }
                    }
                    Err(e) => stop(format!("it sent a message that could not be read: {e}")),
                }
            });
            worker.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
            let on_error = Closure::<dyn FnMut(web_sys::Event)>::new(move |ev: web_sys::Event| {
                stopped(
                    ev.dyn_ref::<web_sys::ErrorEvent>()
                        .map(|e| e.message())
                        .filter(|m| !m.is_empty())
                        .unwrap_or_else(|| "its script failed to load or run".into()),
                )
            });
            worker.set_onerror(Some(on_error.as_ref().unchecked_ref()));
            Ok(Self {
                label,
                worker,
                outbox,
                next: Cell::new(1),
                waiting,
                answers,
                dead,
                _on_message: on_message,
                _on_error: on_error,
            })
        }

        /// Posts the request `make(id)` and waits for the answer with that id, at most `ms`;
        /// an `error` answer is its message.
        async fn request(&self, make: impl FnOnce(u32) -> ToGpu, ms: i32, what: &str) -> Result<FromGpu, String> {
            let (id, answered) = self.post(make)?;
            self.answer(id, answered, ms, what).await
        }

        /// Posts the request `make(id)` now; the promise resolves when its answer has come.
        fn post(&self, make: impl FnOnce(u32) -> ToGpu) -> Result<(u32, Promise), String> {
            if let Some(why) = self.dead.borrow().clone() {
                return Err(why);
            }
            let id = self.next.get();
            self.next.set(id.wrapping_add(1));
            let (envelope, transfer) = make(id).encode()?;
            let answered = Promise::new(&mut |resolve, _| {
                self.waiting.borrow_mut().insert(id, resolve);
            });
            if let Err(e) = self.outbox.send(envelope, transfer) {
                self.waiting.borrow_mut().remove(&id);
                return Err(format!("cannot reach {}: {}", self.label, js_text(&e)));
            }
            Ok((id, answered))
        }

        /// The answer to the posted request `id`, waited for at most `ms`.
        async fn answer(&self, id: u32, answered: Promise, ms: i32, what: &str) -> Result<FromGpu, String> {
            let waited = with_timeout(JsFuture::from(answered), ms, what).await;
            self.waiting.borrow_mut().remove(&id);
            let answer = self.answers.borrow_mut().remove(&id);
            waited?.map_err(|e| js_text(&e))?;
            match answer {
                Some(FromGpu::Error { message, .. }) => Err(message),
                Some(answer) => Ok(answer),
                None => Err(self.dead.borrow().clone().unwrap_or_else(|| format!("{what}: no answer came"))),
            }
        }

        /// Sends the model file: the WebGPU worker starts burn's WebGPU device (once: burn
        /// panics on a second init) and places the model on it; a CPU helper loads it on
        /// flex. Returns the worker's milliseconds.
        pub async fn load(&self, model: &[u8]) -> Result<f64, String> {
            let model = model.to_vec();
            let what = format!("starting {} and its model", self.label);
            let what = what.as_str();
            match self.request(|id| ToGpu::Load { id, model }, START_TIMEOUT_MS, what).await? {
                FromGpu::Loaded { ms, .. } => Ok(ms),
                _ => Err(format!("{what}: the worker answered with something other than `loaded`")),
            }
        }

        /// ACCDOA outputs `[ceil(T/5), 36]` of raw BTFF features `[8, T, 64]` on WebGPU,
        /// its progress reported (to [`ModelWorker::spawn_gpu`]'s callback) when `report` is set:
        /// for a file, not for the warm-up window, which no page status waits on.
        /// The features are copied now: the future borrows only the worker.
        pub fn outputs(
            &self,
            features: &biseld::features::btff::Features,
            ms: i32,
            report: bool,
        ) -> impl Future<Output = Result<Vec<f32>, String>> + '_ {
            let features = features.as_slice().to_vec();
            async move {
                let what = "the network on WebGPU";
                match self.request(|id| ToGpu::Infer { id, progress: report, features }, ms, what).await? {
                    FromGpu::Outputs { outputs, .. } => Ok(outputs),
                    _ => Err(format!("{what}: the worker answered with something other than `outputs`")),
                }
            }
        }
    }

    impl ModelWorker {
        /// Posts the request for the outputs `[ceil(T/5), 36]` of raw BTFF `features`
        /// `[8, T, 64]` now (a CPU helper starts on them at once, while the caller computes
        /// its own share); the future is its answer, waited for at most `ms`.
        pub fn start_outputs(
            self: &Rc<Self>,
            features: Vec<f32>,
            ms: i32,
        ) -> Result<impl Future<Output = Result<Vec<f32>, String>> + 'static, String> {
            let (id, answered) = self.post(|id| ToGpu::Infer { id, progress: false, features })?;
            let me = self.clone();
            Ok(async move {
                let what = format!("the network on {}", me.label);
                match me.answer(id, answered, ms, &what).await? {
                    FromGpu::Outputs { outputs, .. } => Ok(outputs),
                    _ => Err(format!("{what}: the worker answered with something other than `outputs`")),
                }
            })
        }
    }

    impl std::fmt::Debug for ModelWorker {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("ModelWorker")
                .field("label", &self.label)
                .field("dead", &self.dead.borrow())
                .finish_non_exhaustive()
        }
    }

    impl Drop for ModelWorker {
        fn drop(&mut self) {
            self.worker.terminate();
        }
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
        assert!(matches!(decide(Backend::Auto, &hw()), Decision::Gpu(n) if n.contains("nvidia ampere")));
        assert!(
            matches!(decide(Backend::Auto, &sw()), Decision::Cpu(n) if n.contains("software") && n.contains("swiftshader"))
        );
        assert!(
            matches!(decide(Backend::Auto, &Err("no navigator.gpu".into())), Decision::Cpu(n) if n.contains("no navigator.gpu"))
        );
    }

    #[test]
    fn forcing_webgpu_takes_software_adapters_and_says_so() {
        assert!(matches!(decide(Backend::WebGpu, &sw()), Decision::Gpu(n) if n.contains("software")));
        assert!(matches!(decide(Backend::WebGpu, &hw()), Decision::Gpu(_)));
        // Forcing cannot conjure an adapter.
        assert!(matches!(decide(Backend::WebGpu, &Err("none".into())), Decision::Cpu(_)));
    }

    #[test]
    fn cpu_never_touches_webgpu() {
        for a in [hw(), sw(), Err("x".into())] {
            assert!(matches!(decide(Backend::Cpu, &a), Decision::Cpu(_)));
        }
    }

    #[test]
    fn differences_refuse_nan_and_misfits() {
        assert_eq!(max_difference(&[0.5, -0.25], &[0.5, -0.5]), 0.25);
        assert_eq!(max_difference(&[0.5], &[0.5, 0.1]), f32::INFINITY);
        assert_eq!(max_difference(&[f32::NAN], &[0.0]), f32::INFINITY);
    }
}

//! The analysis worker (trunk builds it with `data-type="worker"`): holds the model and
//! runs decoding, the BTFF and BiSELDnet off the UI thread. It reads the page's
//! `biseld_web::protocol::ToWorker` messages and answers with `FromWorker` ones; a message it
//! cannot read is answered with an error, never dropped.
//!
//! The same script started by an analysis worker under the name
//! `biseld_web::gpu::HELPER_NAME` is a CPU helper instead: it loads the model and answers the
//! requests of `biseld_web::protocol::ToGpu` (the outputs of a share of a file's windows),
//! as the WebGPU worker does, on another core.

#[cfg(target_arch = "wasm32")]
mod wasm {
    use std::cell::{Cell, RefCell};
    use std::rc::Rc;

    use biseld::features::btff::Features;
    use biseld::pipeline::live::LiveConfig;
    use biseld_web::backend::Backend;
    use biseld_web::engine::{Engine, LiveSession, ProgressThrottle};
    use biseld_web::gpu::js_text;
    use biseld_web::gpu::{self, Adapter, Decision, ModelWorker};
    use biseld_web::protocol::{
        listen, post_error_to_page as post_error, post_to_analysis_worker as reply, post_to_page as post, FromGpu,
        FromWorker, Input, Stage, ToGpu, ToWorker, MAX_CPU_WORKERS,
    };
    use biseld_web::{fetch_bytes, now_ms as now};
    use wasm_bindgen::prelude::*;
    use web_sys::MessageEvent;

    /// Reads a Blob (an uploaded File) in slices with the worker's synchronous FileReader.
    struct BlobReader {
        reader: web_sys::FileReaderSync,
        blob: web_sys::Blob,
        pos: f64,
        size: f64,
    }

    fn read_error(e: &JsValue) -> String {
        format!("the browser could not read the file: {}", js_text(e))
    }

    /// The bytes of `blob` from `start` to `end` (a whole blob when `None`).
    fn read_bytes(
        reader: &web_sys::FileReaderSync,
        blob: &web_sys::Blob,
        range: Option<(f64, f64)>,
    ) -> Result<js_sys::Uint8Array, String> {
        let part = match range {
            Some((start, end)) => blob.slice_with_f64_and_f64(start, end).map_err(|e| read_error(&e))?,
            None => blob.clone(),
        };
        let buf: JsValue = reader.read_as_array_buffer(&part).map_err(|e| read_error(&e))?.into();
        Ok(js_sys::Uint8Array::new(&buf))
    }

    impl std::io::Read for BlobReader {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if self.pos >= self.size || buf.is_empty() {
                return Ok(0);
            }
            let end = (self.pos + buf.len() as f64).min(self.size);
            let arr = read_bytes(&self.reader, &self.blob, Some((self.pos, end))).map_err(std::io::Error::other)?;
            let n = (arr.length() as usize).min(buf.len());
            arr.subarray(0, n as u32).copy_to(&mut buf[..n]);
            self.pos += n as f64;
            Ok(n)
        }
    }

    /// Bytes asked of the browser per read of an uploaded file: each `FileReaderSync` read is
    /// a round trip to the browser's blob store, so one per second of audio (128 KB at
    /// 32 kHz, 16-bit stereo) cost more than decoding it.
    const BLOB_READ_BYTES: usize = 8 << 20;

    type BlobBlocks =
        biseld::dsp::audio::WavBlocks<std::io::Chain<std::io::Cursor<Vec<u8>>, std::io::BufReader<BlobReader>>>;

    /// Opens an uploaded file for block-by-block reading when it is a WAV of a common
    /// encoding (`None`: read it whole with [`read_blob`]).
    fn open_blob(blob: &web_sys::Blob, pick: biseld::dsp::audio::ChannelPick) -> Result<Option<BlobBlocks>, String> {
        let reader = web_sys::FileReaderSync::new().map_err(|e| read_error(&e))?;
        let size = blob.size();
        let head_len = size.min(64.0 * 1024.0);
        let head = read_bytes(&reader, blob, Some((0.0, head_len)))?.to_vec();
        let rest = std::io::BufReader::with_capacity(
            BLOB_READ_BYTES,
            BlobReader { reader, blob: blob.clone(), pos: head_len, size },
        );
        biseld::dsp::audio::WavBlocks::new(head, rest, pick).map_err(|e| e.to_string())
    }

    /// A whole uploaded file's bytes.
    fn read_blob(blob: &web_sys::Blob) -> Result<Vec<u8>, String> {
        let reader = web_sys::FileReaderSync::new().map_err(|e| read_error(&e))?;
        Ok(read_bytes(&reader, blob, None)?.to_vec())
    }

    /// The worker's state, shared by its message handlers: the model (none until it is
    /// loaded), the page's backend choice, and where file analysis runs.
    #[derive(Default)]
    struct State {
        model: RefCell<Option<Loaded>>,
        /// The page's backend choice (`auto` until the page says otherwise).
        choice: Cell<Backend>,
        files: RefCell<Files>,
        /// CPU helpers with the model loaded: file analysis on the CPU shares its windows
        /// with them.
        helpers: RefCell<Vec<Rc<ModelWorker>>>,
    }

    /// The model and what the worker keeps with it.
    struct Loaded {
        engine: Rc<Engine>,
        /// The model file as fetched (what the WebGPU worker is given).
        bytes: Rc<Vec<u8>>,
        /// The live session, while the microphone runs.
        live: Option<LiveSession>,
        /// The features of the last analysed file, for VAM requests about it.
        last: Option<Features>,
    }

    /// Where file analysis runs, and WebGPU's state on this page.
    #[derive(Default)]
    struct Files {
        /// The adapter probe: done at most once per page.
        adapter: Option<Result<Adapter, String>>,
        gpu: WebGpu,
        /// File analysis runs on the WebGPU worker (else on this worker's CPU).
        on_gpu: bool,
        /// A backend switch is running (a newer choice is picked up when it ends).
        switching: bool,
    }

    /// The WebGPU worker: started at most once per page (burn panics on a second device
    /// init in one worker), kept while it works, and after it failed only the reason is
    /// kept (the worker itself ends when the last handle on it drops).
    #[derive(Default)]
    enum WebGpu {
        #[default]
        NotStarted,
        Running(Rc<ModelWorker>),
        Failed(String),
    }

    impl State {
        fn engine(&self) -> Option<Rc<Engine>> {
            self.model.borrow().as_ref().map(|m| m.engine.clone())
        }

        /// The WebGPU worker that analyses files now, if they go to WebGPU.
        fn file_gpu(&self) -> Option<Rc<ModelWorker>> {
            match &*self.files.borrow() {
                Files { on_gpu: true, gpu: WebGpu::Running(w), .. } => Some(w.clone()),
                _ => None,
            }
        }
    }

    fn post_backend(name: Backend, note: &str, pending: bool) {
        post(&FromWorker::Backend { name, note: note.into(), pending });
    }

    thread_local! {
        static PROGRESS: RefCell<ProgressThrottle> = RefCell::default();
    }

    /// A progress report to the page, thinned ([`ProgressThrottle`]).
    fn post_progress(stage: &str, fraction: f64) {
        if PROGRESS.with(|t| t.borrow_mut().pass(stage, fraction, now())) {
            post(&FromWorker::Progress { stage: stage.into(), fraction });
        }
    }

    /// Applies the page's latest backend choice (again, if the choice changed while it
    /// ran). Does nothing before the model is loaded: loading calls it.
    async fn apply_backend(st: Rc<State>) {
        if std::mem::replace(&mut st.files.borrow_mut().switching, true) {
            return;
        }
        loop {
            let choice = st.choice.get();
            let Some(engine) = st.engine() else { break };
            let (on_gpu, note) = switch_backend(&st, &engine, choice).await;
            st.files.borrow_mut().on_gpu = on_gpu;
            post_backend(Backend::running_on(on_gpu), &note, false);
            if st.choice.get() == choice {
                break;
            }
        }
        st.files.borrow_mut().switching = false;
    }

    /// The WebGPU worker with the model on its device, started on first use.
    async fn gpu_worker(st: &State) -> Result<Rc<ModelWorker>, String> {
        let bytes = match &st.files.borrow().gpu {
            WebGpu::Running(w) => return Ok(w.clone()),
            WebGpu::Failed(why) => return Err(why.clone()),
            WebGpu::NotStarted => st.model.borrow().as_ref().map(|m| m.bytes.clone()),
        };
        let bytes = bytes.ok_or("the model is not loaded yet")?;
        let started =
            gpu::worker_script_present().await.and_then(|()| ModelWorker::spawn_gpu(|f| post_progress("model", f)));
        let loaded = match started {
            Ok(w) => w.load(&bytes).await.map(|_| Rc::new(w)),
            Err(e) => Err(e),
        };
        st.files.borrow_mut().gpu = match &loaded {
            Ok(w) => WebGpu::Running(w.clone()),
            Err(e) => WebGpu::Failed(e.clone()),
        };
        loaded
    }

    /// Where file analysis runs for `choice` (true: WebGPU) and the note saying why. WebGPU
    /// is used only after its outputs of a warm-up window agree with this worker's CPU.
    async fn switch_backend(st: &State, engine: &Engine, choice: Backend) -> (bool, String) {
        if choice != Backend::Cpu && st.files.borrow().adapter.is_none() {
            let probed = gpu::probe_adapter().await;
            st.files.borrow_mut().adapter = Some(probed);
        }
        let adapter = st.files.borrow().adapter.clone().unwrap_or_else(|| Err("not asked for".into()));
        let note = match gpu::decide(choice, &adapter) {
            Decision::Cpu(note) => return (false, note),
            Decision::Gpu(note) => note,
        };
        let current = Backend::running_on(st.files.borrow().on_gpu);
        post_backend(current, "Starting WebGPU and checking it against the CPU on a warm-up window…", true);
        // The CPU side of the check first: its failure says nothing about WebGPU, so it
        // must not mark WebGPU as failed for the rest of the page's life.
        let reference = gpu::warmup_features(engine)
            .and_then(|feats| engine.infer(&feats, &mut |_, _| {}).map(|(cpu, _)| (feats, cpu)));
        let (feats, cpu) = match reference {
            Ok(r) => r,
            Err(why) => {
                return (
                    false,
                    format!("WebGPU was not checked: the CPU warm-up failed ({why}). Analysing on the CPU."),
                )
            }
        };
        let checked = async {
            let worker = gpu_worker(st).await?;
            let t0 = now();
            let on_gpu = worker.outputs(&feats, gpu::WARMUP_TIMEOUT_MS, false).await?;
            let ms = now() - t0;
            gpu::check_warmup(&on_gpu, &cpu).map(|()| ms)
        };
        match checked.await {
            Ok(ms) => (true, format!("{note} Warm-up window: {ms:.0} ms.")),
            Err(why) => {
                forget_gpu(st, &why);
                (false, format!("WebGPU could not be used ({why}): analysing on the CPU."))
            }
        }
    }

    /// After WebGPU failed (a timeout, wrong outputs, a crash), the WebGPU worker is
    /// terminated (when the last handle on it drops) rather than kept: it may still be busy
    /// on the GPU. The reason is kept, so this page does not try WebGPU again and a later
    /// choice of `webgpu` says why at once; a reload tries afresh.
    fn forget_gpu(st: &State, why: &str) {
        let gpu = &mut st.files.borrow_mut().gpu;
        if !matches!(gpu, WebGpu::Failed(_)) {
            *gpu = WebGpu::Failed(format!("it failed earlier on this page; reload the page to try again: {why}"));
        }
    }

    /// How long the network on WebGPU may take for `frames` feature frames before the CPU
    /// takes the file over: the warm-up's allowance plus 2 s per second of audio
    /// (SwiftShader, the slowest adapter here, took 1.7 s per second, measured 2026-12-15).
    fn gpu_timeout_ms(frames: usize) -> i32 {
        let seconds = frames as f64 / 50.0;
        (f64::from(gpu::WARMUP_TIMEOUT_MS) + 2000.0 * seconds).min(f64::from(i32::MAX)) as i32
    }

    /// How long a CPU helper may take for `frames` feature frames before this worker computes
    /// them itself: 10 s plus 1 s per second of audio (measured: 60 s of audio in 0.6 s on
    /// one core of the 2-core VM, 2026-12-25).
    fn helper_timeout_ms(frames: usize) -> i32 {
        (10_000.0 + 1000.0 * frames as f64 / 50.0).min(f64::from(i32::MAX)) as i32
    }

    fn warn(text: &str) {
        web_sys::console::warn_1(&JsValue::from_str(text));
    }

    /// The name this worker was started with (empty for the page's analysis worker).
    fn worker_name() -> String {
        js_sys::global().dyn_into::<web_sys::DedicatedWorkerGlobalScope>().map(|s| s.name()).unwrap_or_default()
    }

    pub fn main() {
        if worker_name() == gpu::HELPER_NAME {
            return helper::main();
        }
        // A panic (a bug) must reach the page as a message, not leave it waiting.
        std::panic::set_hook(Box::new(|info| post_error(Stage::Worker, &format!("the analysis crashed: {info}"))));
        let st = Rc::new(State::default());
        let handler = Closure::<dyn FnMut(MessageEvent)>::new(move |ev: MessageEvent| on_message(&st, &ev.data()));
        listen(handler);
    }

    /// One message from the page; one it cannot read is answered with an error.
    fn on_message(st: &Rc<State>, data: &JsValue) {
        let msg = match ToWorker::decode(data) {
            Ok(m) => m,
            Err(e) => return post_error(Stage::Message, &format!("the analysis worker could not read a message: {e}")),
        };
        match msg {
            ToWorker::Load { url, workers } => wasm_bindgen_futures::spawn_local(load(st.clone(), url, workers)),
            ToWorker::Backend { choice } => {
                st.choice.set(choice);
                wasm_bindgen_futures::spawn_local(apply_backend(st.clone()));
            }
            ToWorker::Analyze { name, channels, input } => analyze(st, name, &channels, input),
            ToWorker::Vam { class, start, end } => vam(st, class, start, end),
            ToWorker::LiveStart { rate } => live_start(st, rate),
            ToWorker::LiveChunk { t, left, right } => live_chunk(st, &left, &right, t),
            ToWorker::LiveStop => {
                if let Some(m) = st.model.borrow_mut().as_mut() {
                    m.live = None;
                }
            }
        }
    }

    /// Fetches and loads the model, starts the CPU helpers, then applies the page's backend
    /// choice.
    async fn load(st: Rc<State>, url: String, workers: Option<usize>) {
        let t0 = now();
        let loaded = fetch_bytes(&url).await.and_then(|b| Engine::from_bytes(&b).map(|e| (e, b)));
        match loaded {
            Ok((e, bytes)) => {
                let info = e.info();
                let bytes = Rc::new(bytes);
                let loaded = Loaded { engine: Rc::new(e), bytes: bytes.clone(), live: None, last: None };
                *st.model.borrow_mut() = Some(loaded);
                post(&FromWorker::Ready { info, load_ms: now() - t0 });
                start_helpers(&st, &bytes, workers);
                apply_backend(st).await;
            }
            Err(e) => post_error(Stage::Load, &e),
        }
    }

    /// Starts `workers − 1` CPU helpers (by default one per core beside this worker's, at
    /// most [`MAX_CPU_WORKERS`] workers in all) and loads the model into each; a helper joins
    /// file analysis once its model is loaded. One that fails to start is left out (a warning
    /// in the console): analysis runs on the workers there are.
    fn start_helpers(st: &Rc<State>, model: &Rc<Vec<u8>>, workers: Option<usize>) {
        let cores = js_sys::global()
            .dyn_into::<web_sys::WorkerGlobalScope>()
            .map(|s| s.navigator().hardware_concurrency())
            .unwrap_or(1.0);
        let n = workers.unwrap_or((cores.max(1.0) as usize).min(MAX_CPU_WORKERS)).saturating_sub(1);
        for _ in 0..n {
            let (st, model) = (st.clone(), model.clone());
            wasm_bindgen_futures::spawn_local(async move {
                let started = match ModelWorker::spawn_helper() {
                    Ok(w) => w.load(&model).await.map(|_| Rc::new(w)),
                    Err(e) => Err(e),
                };
                match started {
                    Ok(w) => st.helpers.borrow_mut().push(w),
                    Err(e) => warn(&format!("BiSELD: a CPU helper is left out: {e}")),
                }
            });
        }
    }

    /// A file's analysis after its features: on WebGPU when file analysis runs there, else
    /// on the CPU with the windows shared among the helpers (a helper that failed is dropped
    /// from the pool, its share computed here).
    async fn network(
        st: &State,
        e: &Engine,
        p: biseld_web::engine::Prepared,
        gpu: Option<Rc<ModelWorker>>,
        progress: &mut dyn FnMut(&str, f64),
    ) -> Result<(Features, biseld_web::engine::Analysis), String> {
        if let Some(w) = gpu {
            let on_gpu = |f: &Features| w.outputs(f, gpu_timeout_ms(f.frames()), true);
            return e.analyze_prepared(p, Some(on_gpu), &now, progress).await;
        }
        let helpers: Vec<Rc<ModelWorker>> = st.helpers.borrow().clone();
        let calls = helpers
            .iter()
            .map(|h| {
                let h = h.clone();
                move |f: Features| {
                    let ms = helper_timeout_ms(f.frames());
                    h.start_outputs(f.into_vec(), ms)
                }
            })
            .collect();
        let (feats, analysis, problems) = e.analyze_shared(p, calls, &now, progress).await?;
        for (i, why) in problems {
            warn(&format!("BiSELD: a CPU helper failed and is dropped (its share ran here): {why}"));
            st.helpers.borrow_mut().retain(|h| !Rc::ptr_eq(h, &helpers[i]));
        }
        Ok((feats, analysis))
    }

    /// The VAM of `class` over output frames `start..end` of the last analysed file.
    fn vam(st: &State, class: usize, start: usize, end: usize) {
        let model = st.model.borrow();
        let Some(m) = model.as_ref() else {
            return post_error(Stage::Vam, "the model is not loaded yet");
        };
        let Some(f) = m.last.as_ref() else {
            return post_error(Stage::Vam, "analyse a file first: VAM explains a file's analysis");
        };
        match m.engine.vam(f, class, start, end, &now) {
            Ok((info, map)) => post(&FromWorker::Vam { info, map }),
            Err(err) => post_error(Stage::Vam, &err),
        }
    }

    fn live_start(st: &State, rate: f64) {
        let mut model = st.model.borrow_mut();
        let Some(m) = model.as_mut() else {
            return post_error(Stage::Live, "the model is not loaded yet");
        };
        if !(8000.0..=384_000.0).contains(&rate) {
            return post_error(Stage::Live, &format!("the microphone's sample rate {rate} Hz is not usable"));
        }
        match m.engine.live_start(rate as u32, LiveConfig::default()) {
            Ok(s) => m.live = Some(s),
            Err(err) => post_error(Stage::Live, &err),
        }
    }

    /// One block of microphone samples: its results, if it completed a hop (a block before
    /// the session started, or after it stopped, is ignored).
    fn live_chunk(st: &State, left: &[f32], right: &[f32], arrived: f64) {
        let mut model = st.model.borrow_mut();
        let Some(Loaded { engine, live, .. }) = model.as_mut() else { return };
        let Some(s) = live.as_mut() else { return };
        match engine.live_push(s, left, right, &now) {
            Ok(mut step) => {
                if step.n_frames == 0 && step.updates.is_empty() {
                    return;
                }
                step.memory_bytes = (core::arch::wasm32::memory_size(0) * 65536) as f64;
                let frames = std::mem::take(&mut step.frames);
                post(&FromWorker::Live { step, arrived, frames });
            }
            Err(err) => {
                *live = None;
                post_error(Stage::Live, &err);
            }
        }
    }

    /// Analyses a recording (on WebGPU when file analysis runs there) and sends the result.
    fn analyze(st: &Rc<State>, name: String, channels: &str, input: Input) {
        let pick = match channels.parse::<biseld::dsp::audio::ChannelPick>() {
            Ok(p) => p,
            Err(e) => return post_error(Stage::Analyze, &format!("{name}: ear channels {e}")),
        };
        let Some(e) = st.engine() else {
            return post_error(Stage::Analyze, "the model is not loaded yet");
        };
        let gpu = st.file_gpu();
        let st = st.clone();
        wasm_bindgen_futures::spawn_local(async move {
            let mut progress = post_progress;
            let prepared = match input {
                Input::Bytes(bytes) => e.prepare(bytes, pick, &now, &mut progress),
                // An uploaded file arrives as a File and is read in slices here.
                Input::File(blob) => match open_blob(&blob, pick) {
                    // A WAV of a common encoding: a second at a time.
                    Ok(Some(blocks)) => e.prepare_blocks(blocks, &now, &mut progress),
                    // Anything else (FLAC, OGG, unusual WAV layouts, not audio): whole.
                    Ok(None) => read_blob(&blob).and_then(|b| e.prepare(b, pick, &now, &mut progress)),
                    Err(err) => Err(err),
                },
            };
            let result = match prepared {
                Ok(p) => network(&st, &e, p, gpu, &mut progress).await,
                Err(err) => Err(err),
            };
            match result {
                Ok((feats, analysis)) => {
                    if let Some(why) = &analysis.fallback {
                        // WebGPU failed on a file: stay on the CPU from now on, and end the
                        // WebGPU worker (it may still be busy with the file that timed out)
                        // once this task drops its handle.
                        st.files.borrow_mut().on_gpu = false;
                        forget_gpu(&st, why);
                        post_backend(Backend::Cpu, why, false);
                    }
                    let msg = FromWorker::Result { name, analysis, features: feats };
                    post(&msg);
                    if let (FromWorker::Result { features, .. }, Some(m)) = (msg, st.model.borrow_mut().as_mut()) {
                        m.last = Some(features);
                    }
                }
                Err(err) => {
                    if let Some(m) = st.model.borrow_mut().as_mut() {
                        m.last = None;
                    }
                    post_error(Stage::Analyze, &format!("{name}: {err}"))
                }
            }
        });
    }

    /// The CPU helper: the model on flex, and the outputs of the features it is sent.
    mod helper {
        use std::cell::RefCell;
        use std::rc::Rc;

        use super::*;

        fn error(id: Option<u32>, message: impl Into<String>) {
            reply(&FromGpu::Error { id, message: message.into() });
        }

        pub fn main() {
            // A panic (a bug) fails the open request at once: the analysis worker computes the
            // share itself.
            std::panic::set_hook(Box::new(|info| reply(&FromGpu::Panic { message: format!("{info}") })));
            let engine: Rc<RefCell<Option<Engine>>> = Rc::default();
            let on_message =
                Closure::<dyn FnMut(MessageEvent)>::new(move |ev: MessageEvent| match ToGpu::decode(&ev.data()) {
                    Ok(ToGpu::Load { id, model }) => {
                        let t0 = now();
                        match Engine::from_bytes(&model) {
                            Ok(e) => {
                                *engine.borrow_mut() = Some(e);
                                reply(&FromGpu::Loaded { id, ms: now() - t0 });
                            }
                            Err(e) => error(Some(id), e),
                        }
                    }
                    Ok(ToGpu::Infer { id, features, .. }) => {
                        let engine = engine.borrow();
                        let Some(e) = engine.as_ref() else {
                            return error(Some(id), "the CPU helper has no model yet");
                        };
                        let Some(features) = Features::from_raw(features) else {
                            return error(Some(id), "the features have the wrong shape (a bug: please report it)");
                        };
                        match e.infer(&features, &mut |_, _| {}) {
                            Ok((outputs, _)) => reply(&FromGpu::Outputs { id, outputs }),
                            Err(e) => error(Some(id), e),
                        }
                    }
                    Err(e) => error(None, format!("the CPU helper could not read a request: {e}")),
                });
            listen(on_message);
        }
    }
}

fn main() {
    #[cfg(target_arch = "wasm32")]
    wasm::main();
}

//! The analysis worker (trunk builds it with `data-type="worker"`): holds the model and
//! runs decoding, the BTFF and BiSELDnet off the UI thread. It reads the page's
//! `biseld_web::protocol::ToWorker` messages and answers with `FromWorker` ones; a message it
//! cannot read is answered with an error, never dropped.

#[cfg(target_arch = "wasm32")]
mod wasm {
    use std::cell::{Cell, RefCell};
    use std::rc::Rc;

    use biseld::features::btff::Features;
    use biseld::pipeline::live::LiveConfig;
    use biseld_web::backend::Backend;
    use biseld_web::engine::{Engine, LiveSession};
    use biseld_web::gpu::js_text;
    use biseld_web::gpu::{self, Adapter, Decision, GpuWorker};
    use biseld_web::protocol::{
        listen, post_error_to_page as post_error, post_to_page as post, FromWorker, Input, Stage, ToWorker,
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

    type BlobBlocks = biseld::dsp::audio::WavBlocks<std::io::Chain<std::io::Cursor<Vec<u8>>, BlobReader>>;

    /// Opens an uploaded file for block-by-block reading when it is a WAV of a common
    /// encoding (`None`: read it whole with [`read_blob`]).
    fn open_blob(blob: &web_sys::Blob, pick: biseld::dsp::audio::ChannelPick) -> Result<Option<BlobBlocks>, String> {
        let reader = web_sys::FileReaderSync::new().map_err(|e| read_error(&e))?;
        let size = blob.size();
        let head_len = size.min(64.0 * 1024.0);
        let head = read_bytes(&reader, blob, Some((0.0, head_len)))?.to_vec();
        let rest = BlobReader { reader, blob: blob.clone(), pos: head_len, size };
        biseld::dsp::audio::WavBlocks::new(head, rest, pick).map_err(|e| e.to_string())
    }

    /// A whole uploaded file's bytes.
    fn read_blob(blob: &web_sys::Blob) -> Result<Vec<u8>, String> {
        let reader = web_sys::FileReaderSync::new().map_err(|e| read_error(&e))?;
        Ok(read_bytes(&reader, blob, None)?.to_vec())
    }

    /// The worker's state, shared by its message handlers.
    #[derive(Default)]
    struct State {
        engine: RefCell<Option<Rc<Engine>>>,
        /// The model file as fetched (what the WebGPU worker is given).
        model: RefCell<Rc<Vec<u8>>>,
        /// The page's backend choice (`auto` until the page says otherwise).
        choice: RefCell<Backend>,
        /// The adapter probe and the WebGPU worker with the model on its device: each done
        /// at most once per page (burn panics on a second device init in one worker; after
        /// WebGPU failed, the worker is ended and only the reason is kept).
        adapter: RefCell<Option<Result<Adapter, String>>>,
        gpu: RefCell<Option<Result<Rc<GpuWorker>, String>>>,
        /// File analysis runs on the WebGPU worker (else on this worker's CPU).
        on_gpu: Cell<bool>,
        /// A backend switch is running (a newer choice is picked up when it ends).
        switching: Cell<bool>,
        /// The live session, while the microphone runs.
        live: RefCell<Option<LiveSession>>,
        /// The features of the last analysed file, for VAM requests about it.
        last: RefCell<Option<Features>>,
    }

    fn post_backend(name: Backend, note: &str, pending: bool) {
        post(&FromWorker::Backend { name, note: note.into(), pending });
    }

    fn post_progress(stage: &str, fraction: f64) {
        post(&FromWorker::Progress { stage: stage.into(), fraction });
    }

    /// Applies the page's latest backend choice (again, if the choice changed while it
    /// ran). Does nothing before the model is loaded: loading calls it.
    async fn apply_backend(st: Rc<State>) {
        if st.switching.replace(true) {
            return;
        }
        loop {
            let choice = *st.choice.borrow();
            let Some(engine) = st.engine.borrow().clone() else { break };
            let (on_gpu, note) = switch_backend(&st, &engine, choice).await;
            st.on_gpu.set(on_gpu);
            post_backend(Backend::running_on(on_gpu), &note, false);
            if *st.choice.borrow() == choice {
                break;
            }
        }
        st.switching.set(false);
    }

    /// The WebGPU worker with the model on its device, started on first use.
    async fn gpu_worker(st: &State) -> Result<Rc<GpuWorker>, String> {
        if st.gpu.borrow().is_none() {
            let started =
                gpu::worker_script_present().await.and_then(|()| GpuWorker::spawn(|f| post_progress("model", f)));
            let loaded = match started {
                Ok(w) => {
                    let model = st.model.borrow().clone();
                    w.load(&model).await.map(|_| Rc::new(w))
                }
                Err(e) => Err(e),
            };
            *st.gpu.borrow_mut() = Some(loaded);
        }
        st.gpu.borrow().clone().unwrap_or_else(|| Err("not started".into()))
    }

    /// Where file analysis runs for `choice` (true: WebGPU) and the note saying why. WebGPU
    /// is used only after its outputs of a warm-up window agree with this worker's CPU.
    async fn switch_backend(st: &State, engine: &Engine, choice: Backend) -> (bool, String) {
        if choice != Backend::Cpu && st.adapter.borrow().is_none() {
            let probed = gpu::probe_adapter().await;
            *st.adapter.borrow_mut() = Some(probed);
        }
        let adapter = st.adapter.borrow().clone().unwrap_or_else(|| Err("not asked for".into()));
        let note = match gpu::decide(choice, &adapter) {
            Decision::Cpu(note) => return (false, note),
            Decision::Gpu(note) => note,
        };
        let current = Backend::running_on(st.on_gpu.get());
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
        let mut gpu = st.gpu.borrow_mut();
        if !matches!(*gpu, Some(Err(_))) {
            *gpu = Some(Err(format!("it failed earlier on this page; reload the page to try again: {why}")));
        }
    }

    /// How long the network on WebGPU may take for `frames` feature frames before the CPU
    /// takes the file over: the warm-up's allowance plus 2 s per second of audio
    /// (SwiftShader, the slowest adapter here, took 1.7 s per second, measured 2026-12-15).
    fn gpu_timeout_ms(frames: usize) -> i32 {
        let seconds = frames as f64 / 50.0;
        (f64::from(gpu::WARMUP_TIMEOUT_MS) + 2000.0 * seconds).min(f64::from(i32::MAX)) as i32
    }

    pub fn main() {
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
            ToWorker::Load { url } => wasm_bindgen_futures::spawn_local(load(st.clone(), url)),
            ToWorker::Backend { choice } => {
                *st.choice.borrow_mut() = choice;
                wasm_bindgen_futures::spawn_local(apply_backend(st.clone()));
            }
            ToWorker::Analyze { name, channels, input } => analyze(st, name, &channels, input),
            ToWorker::Vam { class, start, end } => vam(st, class, start, end),
            ToWorker::LiveStart { rate } => live_start(st, rate),
            ToWorker::LiveChunk { t, left, right } => live_chunk(st, &left, &right, t),
            ToWorker::LiveStop => *st.live.borrow_mut() = None,
        }
    }

    /// Fetches and loads the model, then applies the page's backend choice.
    async fn load(st: Rc<State>, url: String) {
        let t0 = now();
        let loaded = fetch_bytes(&url).await.and_then(|b| Engine::from_bytes(&b).map(|e| (e, b)));
        match loaded {
            Ok((e, bytes)) => {
                *st.model.borrow_mut() = Rc::new(bytes);
                let info = e.info();
                *st.engine.borrow_mut() = Some(Rc::new(e));
                post(&FromWorker::Ready { info, load_ms: now() - t0 });
                apply_backend(st).await;
            }
            Err(e) => post_error(Stage::Load, &e),
        }
    }

    /// The VAM of `class` over output frames `start..end` of the last analysed file.
    fn vam(st: &State, class: usize, start: usize, end: usize) {
        let Some(e) = st.engine.borrow().clone() else {
            return post_error(Stage::Vam, "the model is not loaded yet");
        };
        let last = st.last.borrow();
        let Some(f) = last.as_ref() else {
            return post_error(Stage::Vam, "analyse a file first: VAM explains a file's analysis");
        };
        match e.vam(f, class, start, end, &now) {
            Ok((info, map)) => post(&FromWorker::Vam { info, map }),
            Err(err) => post_error(Stage::Vam, &err),
        }
    }

    fn live_start(st: &State, rate: f64) {
        let Some(e) = st.engine.borrow().clone() else {
            return post_error(Stage::Live, "the model is not loaded yet");
        };
        if !(8000.0..=384_000.0).contains(&rate) {
            return post_error(Stage::Live, &format!("the microphone's sample rate {rate} Hz is not usable"));
        }
        match e.live_start(rate as u32, LiveConfig::default()) {
            Ok(s) => *st.live.borrow_mut() = Some(s),
            Err(err) => post_error(Stage::Live, &err),
        }
    }

    /// One block of microphone samples: its results, if it completed a hop (a block before
    /// the session started, or after it stopped, is ignored).
    fn live_chunk(st: &State, left: &[f32], right: &[f32], arrived: f64) {
        let Some(e) = st.engine.borrow().clone() else { return };
        let mut ls = st.live.borrow_mut();
        let Some(s) = ls.as_mut() else { return };
        match e.live_push(s, left, right, &now) {
            Ok(mut step) => {
                if step.n_frames == 0 && step.updates.is_empty() {
                    return;
                }
                step.memory_bytes = (core::arch::wasm32::memory_size(0) * 65536) as f64;
                let frames = std::mem::take(&mut step.frames);
                post(&FromWorker::Live { step, arrived, frames });
            }
            Err(err) => {
                *ls = None;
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
        let Some(e) = st.engine.borrow().clone() else {
            return post_error(Stage::Analyze, "the model is not loaded yet");
        };
        let gpu = if st.on_gpu.get() { st.gpu.borrow().clone().and_then(Result::ok) } else { None };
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
            let on_gpu = gpu.as_ref().map(|w| |f: &Features| w.outputs(f, gpu_timeout_ms(f.frames()), true));
            let result = match prepared {
                Ok(p) => e.analyze_prepared(p, on_gpu, &now, &mut progress).await,
                Err(err) => Err(err),
            };
            match result {
                Ok((feats, analysis)) => {
                    if let Some(why) = &analysis.fallback {
                        // WebGPU failed on a file: stay on the CPU from now on, and end the
                        // WebGPU worker (it may still be busy with the file that timed out)
                        // once this task drops its handle.
                        st.on_gpu.set(false);
                        forget_gpu(&st, why);
                        post_backend(Backend::Cpu, why, false);
                    }
                    let msg = FromWorker::Result { name, analysis, features: feats };
                    post(&msg);
                    if let FromWorker::Result { features, .. } = msg {
                        *st.last.borrow_mut() = Some(features);
                    }
                }
                Err(err) => {
                    *st.last.borrow_mut() = None;
                    post_error(Stage::Analyze, &format!("{name}: {err}"))
                }
            }
        });
    }
}

fn main() {
    #[cfg(target_arch = "wasm32")]
    wasm::main();
}

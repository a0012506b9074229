//! The WebGPU worker (trunk builds it with `data-type="worker"`): started by the analysis
//! worker (`biseld_web::gpu::ModelWorker`) only when file analysis runs on WebGPU; it holds
//! burn's WebGPU device and the model on it, and runs the network on BTFF features.
//!
//! Its messages are `biseld_web::protocol`'s [`ToGpu`](biseld_web::protocol::ToGpu) (load a
//! model, run the network) and [`FromGpu`](biseld_web::protocol::FromGpu) (loaded, progress,
//! outputs, an error, a panic), each answer with its request's id; it says `{kind: "started"}`
//! once its wasm runs.

#[cfg(target_arch = "wasm32")]
mod wasm {
    use std::cell::RefCell;
    use std::rc::Rc;

    use biseld::features::btff::Features;
    use biseld::model::Predictor;
    use biseld_web::protocol::{listen, post_to_analysis_worker as reply, FromGpu, ToGpu};
    use wasm_bindgen::prelude::*;
    use web_sys::MessageEvent;

    /// The model on the device: not started yet, or started once (burn panics on a second
    /// device init) with a failure kept and given to every later request.
    enum Model {
        NotLoaded,
        Loaded(Rc<Predictor>),
        Failed(String),
    }

    fn error(id: Option<u32>, message: impl Into<String>) {
        reply(&FromGpu::Error { id, message: message.into() });
    }

    pub fn main() {
        // A panic (a bug, or burn's) fails the open request instead of leaving it waiting:
        // the analysis worker then hands the file to the CPU.
        std::panic::set_hook(Box::new(|info| reply(&FromGpu::Panic { message: format!("{info}") })));
        let model = Rc::new(RefCell::new(Model::NotLoaded));
        let on_message =
            Closure::<dyn FnMut(MessageEvent)>::new(move |ev: MessageEvent| match ToGpu::decode(&ev.data()) {
                Ok(ToGpu::Load { id, model: bytes }) => load(model.clone(), id, bytes),
                Ok(ToGpu::Infer { id, progress, features }) => infer(&model.borrow(), id, progress, features),
                Err(e) => error(None, format!("the WebGPU worker could not read a request: {e}")),
            });
        listen(on_message);
    }

    /// Starts the device and puts the model on it, once; answers `loaded` or the failure.
    fn load(model: Rc<RefCell<Model>>, id: u32, bytes: Vec<u8>) {
        wasm_bindgen_futures::spawn_local(async move {
            let t0 = js_sys::Date::now();
            if matches!(*model.borrow(), Model::NotLoaded) {
                let loaded = match biseld_web_gpu::init_device().await {
                    Ok(device) => biseld_web_gpu::model_on(&bytes, device).map(Rc::new),
                    Err(e) => Err(e),
                };
                *model.borrow_mut() = match loaded {
                    Ok(p) => Model::Loaded(p),
                    Err(e) => Model::Failed(e),
                };
            }
            match &*model.borrow() {
                Model::Loaded(_) => reply(&FromGpu::Loaded { id, ms: js_sys::Date::now() - t0 }),
                Model::Failed(e) => error(Some(id), e.clone()),
                Model::NotLoaded => error(Some(id), "the model was not loaded"),
            }
        });
    }

    /// Runs the network on `data` (`[8, T, 64]`) and answers its outputs.
    fn infer(model: &Model, id: u32, report: bool, data: Vec<f32>) {
        let Model::Loaded(net) = model else {
            return error(Some(id), "the model is not on the WebGPU device yet");
        };
        let Some(features) = Features::from_raw(data) else {
            return error(Some(id), "the features have the wrong shape (a bug: please report it)");
        };
        let net = net.clone();
        wasm_bindgen_futures::spawn_local(async move {
            let mut progress = |fraction: f64| {
                if report {
                    reply(&FromGpu::Progress { id, fraction });
                }
            };
            match biseld_web_gpu::outputs(&net, &features, &mut progress).await {
                Ok(outputs) => reply(&FromGpu::Outputs { id, outputs }),
                Err(e) => error(Some(id), e),
            }
        });
    }
}

fn main() {
    #[cfg(target_arch = "wasm32")]
    wasm::main();
}

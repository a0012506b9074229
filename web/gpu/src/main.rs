//! The WebGPU worker (trunk builds it with `data-type="worker"`): started by the analysis
//! worker (`biseld_web::gpu::GpuWorker`) only when file analysis runs on WebGPU; it holds
//! burn's WebGPU device and the model on it, and runs the network on BTFF features.
//!
//! analysis worker → this: `{kind: "load", id, bytes: ArrayBuffer}` (the model file),
//! `{kind: "infer", id, features: Float32Array [8, T, 64], progress: bool}`.
//! this → analysis worker: `{kind: "started"}` once its wasm runs; `{kind: "loaded", id, ms}`;
//! `{kind: "progress", id, fraction}` (only when asked for); `{kind: "outputs", id, outputs: Float32Array}`;
//! `{kind: "error", id, message}`.

#[cfg(target_arch = "wasm32")]
mod wasm {
    use std::cell::RefCell;
    use std::rc::Rc;

    use biseld::features::btff::Features;
    use biseld::model::Predictor;
    use biseld_web::protocol::{get, get_f64, get_str, listen, object, post, worker_scope as scope};
    use wasm_bindgen::prelude::*;
    use web_sys::MessageEvent;

    fn reply_error(id: f64, message: &str) {
        post(&object(&[("kind", "error".into()), ("id", id.into()), ("message", message.into())]));
    }

    /// The model on the device: started once (burn panics on a second device init), and a
    /// failure is kept and given to every later request.
    type Model = Option<Result<Rc<Predictor>, String>>;

    pub fn main() {
        // A panic (a bug, or burn's) fails the open request instead of leaving it waiting:
        // the analysis worker's error handler then hands the file to the CPU.
        std::panic::set_hook(Box::new(|info| {
            post(&object(&[("kind", "panic".into()), ("message", format!("{info}").into())]));
        }));
        let model: Rc<RefCell<Model>> = Rc::default();
        let on_message = Closure::<dyn FnMut(MessageEvent)>::new(move |ev: MessageEvent| {
            let msg = ev.data();
            let id = get_f64(&msg, "id");
            let model = model.clone();
            match get_str(&msg, "kind").as_str() {
                "load" => {
                    let bytes = js_sys::Uint8Array::new(&get(&msg, "bytes")).to_vec();
                    wasm_bindgen_futures::spawn_local(async move {
                        let t0 = js_sys::Date::now();
                        if model.borrow().is_none() {
                            let loaded = match biseld_web_gpu::init_device().await {
                                Ok(device) => biseld_web_gpu::model_on(&bytes, device).map(Rc::new),
                                Err(e) => Err(e),
                            };
                            *model.borrow_mut() = Some(loaded);
                        }
                        match model.borrow().as_ref() {
                            Some(Ok(_)) => post(&object(&[
                                ("kind", "loaded".into()),
                                ("id", id.into()),
                                ("ms", (js_sys::Date::now() - t0).into()),
                            ])),
                            Some(Err(e)) => reply_error(id, e),
                            None => reply_error(id, "the model was not loaded"),
                        }
                    });
                }
                "infer" => {
                    let Some(Ok(net)) = model.borrow().clone() else {
                        return reply_error(id, "the model is not on the WebGPU device yet");
                    };
                    let data = js_sys::Float32Array::new(&get(&msg, "features")).to_vec();
                    let Some(features) = Features::from_raw(data) else {
                        return reply_error(id, "the features have the wrong shape (a bug: please report it)");
                    };
                    let report = get(&msg, "progress").as_bool().unwrap_or(false);
                    wasm_bindgen_futures::spawn_local(async move {
                        let mut progress = |f: f64| {
                            if report {
                                post(&object(&[
                                    ("kind", "progress".into()),
                                    ("id", id.into()),
                                    ("fraction", f.into()),
                                ]));
                            }
                        };
                        match biseld_web_gpu::outputs(&net, &features, &mut progress).await {
                            Ok(out) => {
                                let out = js_sys::Float32Array::from(out.as_slice());
                                let msg = object(&[
                                    ("kind", "outputs".into()),
                                    ("id", id.into()),
                                    ("outputs", out.clone().into()),
                                ]);
                                let _ = scope().post_message_with_transfer(&msg, &js_sys::Array::of1(&out.buffer()));
                            }
                            Err(e) => reply_error(id, &e),
                        }
                    });
                }
                other => reply_error(id, &format!("unknown message kind {other:?}")),
            }
        });
        listen(on_message);
    }
}

fn main() {
    #[cfg(target_arch = "wasm32")]
    wasm::main();
}

//! The analysis worker (trunk builds it with `data-type="worker"`): holds the model and
//! runs decoding, the BTFF and BiSELDnet off the UI thread. Protocol: `biseld_web::protocol`.

#[cfg(target_arch = "wasm32")]
mod wasm {
    use std::cell::RefCell;
    use std::rc::Rc;

    use biseld_web::engine::Engine;
    use biseld_web::protocol::{get, get_str, object};
    use wasm_bindgen::prelude::*;
    use wasm_bindgen::JsCast;
    use wasm_bindgen_futures::JsFuture;
    use web_sys::{DedicatedWorkerGlobalScope, MessageEvent, Response};

    fn scope() -> DedicatedWorkerGlobalScope {
        js_sys::global().unchecked_into()
    }

    fn post(msg: &JsValue) {
        let _ = scope().post_message(msg);
    }

    fn post_error(during: &str, message: &str) {
        post(&object(&[("kind", "error".into()), ("during", during.into()), ("message", message.into())]));
    }

    fn now() -> f64 {
        js_sys::Reflect::get(&js_sys::global(), &"performance".into())
            .ok()
            .and_then(|p| p.dyn_into::<web_sys::Performance>().ok())
            .map_or(0.0, |p| p.now())
    }

    async fn fetch_bytes(url: &str) -> Result<Vec<u8>, String> {
        let resp = JsFuture::from(scope().fetch_with_str(url))
            .await
            .map_err(|e| format!("cannot fetch the model {url}: {e:?}"))?;
        let resp: Response = resp.dyn_into().map_err(|_| "fetch returned no response".to_string())?;
        if !resp.ok() {
            return Err(format!("the model {url} could not be loaded: HTTP {} {}", resp.status(), resp.status_text()));
        }
        let buf = JsFuture::from(resp.array_buffer().map_err(|e| format!("{e:?}"))?)
            .await
            .map_err(|e| format!("reading the model {url} failed: {e:?}"))?;
        Ok(js_sys::Uint8Array::new(&buf).to_vec())
    }

    pub fn main() {
        // A panic (a bug) must reach the page as a message, not leave it waiting.
        std::panic::set_hook(Box::new(|info| post_error("panic", &format!("the analysis crashed: {info}"))));
        let engine: Rc<RefCell<Option<Engine>>> = Rc::new(RefCell::new(None));
        let on_message = Closure::<dyn FnMut(MessageEvent)>::new(move |ev: MessageEvent| {
            let msg = ev.data();
            let engine = engine.clone();
            match get_str(&msg, "kind").as_str() {
                "load" => {
                    let url = get_str(&msg, "url");
                    wasm_bindgen_futures::spawn_local(async move {
                        let t0 = now();
                        let loaded = fetch_bytes(&url).await.and_then(|b| Engine::from_bytes(&b));
                        match loaded {
                            Ok(e) => {
                                let info = serde_json::to_string(&e.info()).unwrap_or_default();
                                *engine.borrow_mut() = Some(e);
                                post(&object(&[
                                    ("kind", "ready".into()),
                                    ("info", info.into()),
                                    ("load_ms", (now() - t0).into()),
                                ]));
                            }
                            Err(e) => post_error("load", &e),
                        }
                    });
                }
                "analyze" => {
                    let name = get_str(&msg, "name");
                    let bytes = js_sys::Uint8Array::new(&get(&msg, "bytes")).to_vec();
                    let guard = engine.borrow();
                    let Some(e) = guard.as_ref() else {
                        return post_error("analyze", "the model is not loaded yet");
                    };
                    let mut progress = |stage: &str, fraction: f64| {
                        post(&object(&[
                            ("kind", "progress".into()),
                            ("stage", stage.into()),
                            ("fraction", fraction.into()),
                        ]));
                    };
                    match e.analyze(&bytes, &now, &mut progress) {
                        Ok((feats, analysis)) => {
                            let features = js_sys::Float32Array::from(feats.as_slice());
                            let json = serde_json::to_string(&analysis).unwrap_or_default();
                            let msg = object(&[
                                ("kind", "result".into()),
                                ("name", name.into()),
                                ("analysis", json.into()),
                                ("features", features.clone().into()),
                            ]);
                            let transfer = js_sys::Array::of1(&features.buffer());
                            let _ = scope().post_message_with_transfer(&msg, &transfer);
                        }
                        Err(err) => post_error("analyze", &format!("{name}: {err}")),
                    }
                }
                other => post_error("message", &format!("unknown message kind {other:?}")),
            }
        });
        scope().set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        on_message.forget();
        post(&object(&[("kind", "started".into())]));
    }
}

fn main() {
    #[cfg(target_arch = "wasm32")]
    wasm::main();
}

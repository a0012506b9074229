//! BiSELD web: the browser app. This crate is the only one that knows about the browser
//! (wasm-bindgen, web-sys, yew); all analysis is the core crate's.
//!
//! Two wasm binaries, both built by trunk from the root `index.html`: `app` (the Yew UI,
//! UI thread: [`app::App`]) and `worker` (a Web Worker holding the model: decoding,
//! resampling, the BTFF and BiSELDnet on WebGPU or burn's flex CPU backend, see [`gpu`]).
//! They talk through typed [`protocol`] messages.
//!
//! Modules, each importing only from modules listed before it: [`backend`] (the backend
//! names), [`engine`] (the analysis, no browser API), [`protocol`], [`gpu`], [`client`];
//! [`views`] (canvas drawing), [`widgets`] (shared components), [`live_view`],
//! [`vam_view`], [`explorer`], [`remote`] (the remote head's link), [`operator`], and [`app`] on top.

pub mod app;
pub mod backend;
pub mod client;
pub mod components;
pub mod engine;
pub mod gpu;
pub mod hooks;
pub mod live_view;
pub mod protocol;
pub mod remote;
pub mod views;

/// Mounts the app on `<body>`.
pub fn start() {
    yew::Renderer::<app::App>::new().render();
}

/// Milliseconds since the page (or the worker) started: the global scope's monotonic clock,
/// in the page and in its workers alike.
pub fn now_ms() -> f64 {
    js_sys::Reflect::get(&js_sys::global(), &"performance".into())
        .ok()
        .and_then(|p| wasm_bindgen::JsCast::dyn_into::<web_sys::Performance>(p).ok())
        .map_or(0.0, |p| p.now())
}

/// The bytes at `url` (same origin: the model, demo clips, the default HRTF set), from the
/// page or a worker; the error names the URL and what failed.
pub async fn fetch_bytes(url: &str) -> Result<Vec<u8>, String> {
    use wasm_bindgen::JsCast as _;
    let global = js_sys::global();
    let request = if let Some(w) = global.dyn_ref::<web_sys::Window>() {
        w.fetch_with_str(url)
    } else if let Some(s) = global.dyn_ref::<web_sys::WorkerGlobalScope>() {
        s.fetch_with_str(url)
    } else {
        return Err(format!("cannot fetch {url}: neither a page nor a worker runs this code"));
    };
    let resp = wasm_bindgen_futures::JsFuture::from(request).await.map_err(|e| format!("cannot fetch {url}: {e:?}"))?;
    let resp: web_sys::Response = resp.dyn_into().map_err(|_| "fetch returned no response".to_string())?;
    if !resp.ok() {
        return Err(format!("{url}: HTTP {} {}", resp.status(), resp.status_text()));
    }
    let buf = wasm_bindgen_futures::JsFuture::from(resp.array_buffer().map_err(|e| format!("{e:?}"))?)
        .await
        .map_err(|e| format!("reading {url} failed: {e:?}"))?;
    Ok(js_sys::Uint8Array::new(&buf).to_vec())
}

//! BiSELD web: the browser app. This crate is the only one that knows about the browser
//! (wasm-bindgen, web-sys, yew); all analysis is the core crate's.
//!
//! Two wasm binaries, both built by trunk from the root `index.html`: `app` (the Yew UI,
//! UI thread) and `worker` (a Web Worker holding the model: decode + resample + BTFF +
//! BiSELDnet on WebGPU or burn's flex CPU backend, see [`gpu`]). They talk through
//! [`protocol`] messages.

pub mod client;
pub mod components;
pub mod engine;
pub mod explorer;
pub mod gpu;
pub mod live_view;
pub mod operator;
pub mod protocol;
pub mod vam_view;
pub mod views;

/// Mounts the app on `<body>`.
pub fn start() {
    yew::Renderer::<components::App>::new().render();
}

/// Milliseconds since page load (the browser's monotonic clock).
pub fn now_ms() -> f64 {
    web_sys::window().and_then(|w| w.performance()).map_or(0.0, |p| p.now())
}

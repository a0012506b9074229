//! BiSELD web: the browser app. This crate is the only one that knows about the browser
//! (wasm-bindgen, web-sys, yew); all analysis is the core crate's.
//!
//! Current scope (foundation issue): upload a binaural file → decode and resample in wasm
//! (the same Rust code as the CLI, never the browser's resampler) → BTFF → the eight
//! sub-maps drawn with the shared viridis colour map.

pub mod analysis;
pub mod components;

/// Mounts the app on `<body>`.
pub fn start() {
    yew::Renderer::<components::App>::new().render();
}

/// Milliseconds since page load (the browser's monotonic clock).
pub fn now_ms() -> f64 {
    web_sys::window().and_then(|w| w.performance()).map_or(0.0, |p| p.now())
}

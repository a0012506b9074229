//! Declares the `biseld_webgpu` cfg (set through RUSTFLAGS for a wasm build with WebGPU
//! inference; web/Cargo.toml, docs/APP.md "Backends").
fn main() {
    println!("cargo::rustc-check-cfg=cfg(biseld_webgpu)");
}

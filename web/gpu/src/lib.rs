//! The WebGPU side of file analysis: burn's WebGPU device and the model on it. Used by the
//! `gpu_worker` binary (a worker the analysis worker starts only when file analysis runs on
//! WebGPU: `biseld_web::gpu::ModelWorker`) and by its wasm test. Browser only: natively this
//! crate is empty, so a native build compiles none of wgpu.

#[cfg(target_arch = "wasm32")]
mod browser {
    use biseld::features::btff::Features;
    use biseld::model::Predictor;
    use biseld::pipeline::chunk::ChunkConfig;
    use burn::tensor::Device;

    /// Longest wait for burn's WebGPU device.
    pub const DEVICE_TIMEOUT_MS: i32 = 20_000;

    /// burn's WebGPU device. Call once per worker (burn panics on a second init): the
    /// caller keeps the result, failure included.
    pub async fn init_device() -> Result<Device, String> {
        biseld_web::gpu::with_timeout(
            Device::wgpu_options().init_async(),
            DEVICE_TIMEOUT_MS,
            "starting the WebGPU device",
        )
        .await?
        .map_err(|e| format!("the WebGPU device could not start: {e}"))
    }

    /// The model file's bytes on `device`. The file is checked (format, finite weights, a
    /// probe pass) on the CPU first, as the analysis worker checked the same bytes.
    pub fn model_on(bytes: &[u8], device: Device) -> Result<Predictor, String> {
        let cpu =
            Predictor::from_bytes(bytes, Device::flex()).map_err(|e| format!("the model file cannot be used: {e}"))?;
        cpu.on_device(device).map_err(|e| format!("the model cannot be placed on the WebGPU device: {e}"))
    }

    /// ACCDOA outputs `[ceil(T/5), 36]` of raw BTFF features on the model's device, the
    /// windows read back asynchronously (WebGPU has no blocking reads in a browser).
    pub async fn outputs(
        model: &Predictor,
        features: &Features,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Vec<f32>, String> {
        model.outputs_async(features, &ChunkConfig::default(), progress).await.map_err(|e| e.to_string())
    }
}

#[cfg(target_arch = "wasm32")]
pub use browser::*;

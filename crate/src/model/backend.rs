//! Native GPU devices for the network: burn's CubeCL runtime on wgpu (features `wgpu` and
//! `vulkan`), initialised once per graphics API.
//!
//! burn registers a wgpu runtime per (adapter, API) the first time it is used and refuses to
//! register it again, so the device is made here once and cloned after. Making it explicitly
//! (rather than letting the first tensor operation do it) turns "no adapter" into an error the
//! caller can report, where a lazy device would panic inside the first kernel launch.
//!
//! The browser's WebGPU device is made in the WebGPU worker (`web/gpu`), asynchronously; this
//! module is native only.

use std::sync::OnceLock;

use burn::tensor::wgpu::WgpuBackend;
use burn::tensor::Device;

/// Which graphics API wgpu runs the kernels on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraphicsApi {
    /// The API wgpu picks for the machine (Vulkan on Linux, Metal on macOS, DX12 on Windows),
    /// with WGSL kernels where the build has no native compiler for it.
    Auto,
    /// Vulkan only, with the kernels compiled to SPIR-V (feature `vulkan`).
    #[cfg(feature = "vulkan")]
    Vulkan,
}

impl GraphicsApi {
    fn api(self) -> WgpuBackend {
        match self {
            GraphicsApi::Auto => WgpuBackend::Auto,
            #[cfg(feature = "vulkan")]
            GraphicsApi::Vulkan => WgpuBackend::Vulkan,
        }
    }
}

/// An initialised wgpu device and what it runs on.
#[derive(Debug, Clone)]
pub struct GpuDevice {
    pub device: Device,
    /// The adapter, its API and driver, e.g. "llvmpipe (LLVM 15.0.6, 256 bits), Vulkan, Mesa
    /// 22.3.6 (LLVM 15.0.6)" on lavapipe: so a run's log says what it ran on.
    pub adapter: String,
}

static AUTO: OnceLock<Result<GpuDevice, String>> = OnceLock::new();
#[cfg(feature = "vulkan")]
static VULKAN: OnceLock<Result<GpuDevice, String>> = OnceLock::new();

/// The default adapter on `api`, initialised on first call (later calls return the same
/// device, or the same error). The error says what is missing: no adapter (no GPU driver, and
/// no software Vulkan either), or an API this build lacks.
pub fn wgpu_device(api: GraphicsApi) -> Result<GpuDevice, String> {
    let cell = match api {
        GraphicsApi::Auto => &AUTO,
        #[cfg(feature = "vulkan")]
        GraphicsApi::Vulkan => &VULKAN,
    };
    cell.get_or_init(|| {
        let (device, setup) = Device::wgpu_options().graphics_api(api.api()).init_with_setup().map_err(|e| {
            format!(
                "{e}. wgpu found no usable {} adapter: install the GPU's driver (with its Vulkan \
                 ICD on Linux), or Mesa's software Vulkan for a slow CPU run (Debian: `apt install \
                 mesa-vulkan-drivers`); `vulkaninfo --summary` lists what the Vulkan loader sees",
                if api == GraphicsApi::Auto { "GPU" } else { "Vulkan" }
            )
        })?;
        let info = setup.adapter.get_info();
        let adapter = format!("{}, {:?}, {} {}", info.name, info.backend, info.driver, info.driver_info);
        Ok(GpuDevice { device, adapter: adapter.trim().to_string() })
    })
    .clone()
}

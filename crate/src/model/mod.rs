//! BiSELDnet in burn (docs/CONVENTIONS.md §7, thesis §5.3): the v4 Trinity network (`trinity-paper`,
//! `trinity-lite`) and the v1 CRNN baseline, the model file, standardization, inference over
//! long recordings and the training loop. Behind the `model` feature.
//!
//! The backend is a runtime [`Device`]: `Device::flex()` natively (and in wasm without
//! WebGPU), `.autodiff()` of it for training. Batch norm and dropout train only on an
//! autodiff device; [`burn::module::Module::valid`] gives the inference copy.

#[cfg(all(feature = "wgpu", not(target_family = "wasm")))]
pub mod backend;
pub mod batch;
pub mod bench;
pub mod config;
pub mod crnn;
pub mod dconv;
pub mod depthwise;
pub mod file;
#[cfg(not(target_arch = "wasm32"))]
pub mod fit;
pub mod fresh;
pub mod fused;
pub mod infer;
pub mod mirror;
pub mod predict;
pub mod recipe;
pub mod train;
pub mod trinity;
pub mod vam;

use burn::module::Module;
use burn::nn::pool::MaxPool2d;
use burn::tensor::{Device, Tensor};

pub use config::{CrnnConfig, ModelConfig, TrinityNetConfig};
pub use crnn::Crnn;
pub use file::{training_summary, ModelFile, ModelFileError, ModelHeader, Standardization, TrainingSummary};
pub use predict::Predictor;
pub use trinity::{Trinity, TrinityConfig, TrinityNet};
pub use vam::{LayerMap, LayerMaps, Vam, VamError, VamRequest};

/// Either network, behind one type (the model file says which). Built once per model file,
/// so the size gap between the variants costs nothing worth a `Box`.
#[allow(clippy::large_enum_variant)]
#[derive(Module, Debug)]
pub enum BiseldNet {
    Trinity(TrinityNet),
    Crnn(Crnn),
}

impl ModelConfig {
    /// Builds the network with freshly initialized weights on `device`.
    pub fn init(&self, device: &Device) -> BiseldNet {
        match self {
            ModelConfig::Trinity(c) => BiseldNet::Trinity(c.init(device)),
            ModelConfig::Crnn(c) => BiseldNet::Crnn(c.init(device)),
        }
    }
}

impl BiseldNet {
    /// `[B, 8, T, 64]` standardized BTFF, T a multiple of 5 → `[B, T/5, 36]` ACCDOA in (−1, 1)
    /// (class-major, see [`crate::pipeline::accdoa`]).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<3> {
        match self {
            BiseldNet::Trinity(m) => m.forward(x),
            BiseldNet::Crnn(m) => m.forward(x),
        }
    }

    /// Like [`forward`](Self::forward), also returning the pivot feature maps `[B, C, T', F']`
    /// of pivot `pivot` (1-based; see [`forward_hooked`](Self::forward_hooked)). `None` for an
    /// out-of-range pivot.
    pub fn forward_pivot(&self, x: Tensor<4>, pivot: usize) -> (Tensor<3>, Option<Tensor<4>>) {
        let mut kept = None;
        let y = self.forward_hooked(x, &mut |k, p| {
            if k == pivot {
                kept = Some(p.clone());
            }
            p
        });
        (y, kept)
    }

    /// The forward pass with `hook(k, maps)` standing in for every pivot k (1-based): the
    /// concatenation of Trinity module k (docs/CONVENTIONS.md §10), or the CRNN's CNN block k activation.
    pub fn forward_hooked(&self, x: Tensor<4>, hook: &mut dyn FnMut(usize, Tensor<4>) -> Tensor<4>) -> Tensor<3> {
        match self {
            BiseldNet::Trinity(m) => m.forward_hooked(x, hook),
            BiseldNet::Crnn(m) => m.forward_hooked(x, hook),
        }
    }

    /// Number of pivots (Trinity modules or CNN blocks).
    pub fn pivots(&self) -> usize {
        match self {
            BiseldNet::Trinity(m) => m.modules.len(),
            BiseldNet::Crnn(m) => m.blocks.len(),
        }
    }

    /// The default pivot of docs/CONVENTIONS.md §10: Trinity module 8, or the CRNN's last CNN block.
    pub fn default_pivot(&self) -> usize {
        match self {
            BiseldNet::Trinity(m) => 8.min(m.modules.len()),
            BiseldNet::Crnn(m) => m.blocks.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Distribution, TensorData};

    #[test]
    fn trinity_split_uses_90_kernels_for_64() {
        let t = TrinityConfig::new(32, 64);
        assert_eq!(t.split(), (21, 21, 22));
        assert_eq!(t.kernel_counts(), [21, 10, 21, 5, 11, 22]);
        assert_eq!(t.kernel_counts().iter().sum::<usize>(), 90);
        // The module's D-Convs really have those output widths, and the pivot is C wide.
        let m = t.init(&Device::flex());
        let widths: Vec<usize> = std::iter::once(&m.branch1)
            .chain(&m.branch2)
            .chain(&m.branch3)
            .map(|d| d.pointwise.weight.dims()[0])
            .collect();
        assert_eq!(widths, vec![21, 10, 21, 5, 11, 22]);
        // Depthwise convolutions: one 3×3 kernel per input channel.
        assert_eq!(m.branch1.depthwise.weight.dims(), [32, 1, 3, 3]);
        assert_eq!(m.branch2[1].depthwise.weight.dims(), [10, 1, 3, 3]);
        assert!(m.skip.is_some());
        assert!(TrinityConfig::new(64, 64).init(&Device::flex()).skip.is_none());
    }

    #[test]
    fn trinity_module_shapes_and_pivot() {
        let dev = Device::flex();
        let m = TrinityConfig::new(16, 24).init(&dev);
        let x = Tensor::<4>::random([2, 16, 10, 8], Distribution::Normal(0.0, 1.0), &dev);
        let (y, pivot) = m.forward_pivot(x);
        assert_eq!(y.dims(), [2, 24, 10, 8]);
        assert_eq!(pivot.dims(), [2, 24, 10, 8]);
        // Every branch ends in ReLU, so the pivot is non-negative.
        let p: Vec<f32> = pivot.into_data().try_into_vec().unwrap();
        assert!(p.iter().all(|v| *v >= 0.0));
    }

    /// Parameter counts: the formulas of docs/MODEL.md against burn's own count. Like
    /// Keras's "total params", burn counts a batch norm's running mean and variance too:
    /// 4 values per channel (γ, β, mean, variance).
    #[test]
    fn parameter_counts() {
        let dev = Device::flex();
        let dconv = |i: usize, o: usize| i * 9 + i * o + 4 * o;
        let trinity = |i: usize, c: usize| {
            let t = TrinityConfig::new(i, c);
            let [a, b1, b2, c1, c2, c3] = t.kernel_counts();
            dconv(i, a)
                + dconv(i, b1)
                + dconv(b1, b2)
                + dconv(i, c1)
                + dconv(c1, c2)
                + dconv(c2, c3)
                + if i != c { i * c + 4 * c } else { 0 }
        };
        let gru = |i: usize, h: usize| 2 * 3 * (i * h + h * h + 2 * h);
        let p = TrinityConfig::new(32, 64).init(&dev).num_params();
        assert_eq!(p, trinity(32, 64));

        let paper = ModelConfig::preset("trinity-paper").unwrap().init(&dev).num_params();
        // docs/CONVENTIONS.md §7: 6.14 M ± 10 %.
        assert!((5_526_000..=6_754_000).contains(&paper), "trinity-paper has {paper} parameters");
        let cfg = TrinityNetConfig::paper();
        let mut want = dconv(8, cfg.stem);
        let mut c = cfg.stem;
        for w in cfg.channels {
            want += trinity(c, w);
            c = w;
        }
        want += gru(2048, 256) + gru(512, 128) + (256 * 128 + 128) + (128 * 128 + 128) + (128 * 36 + 36);
        assert_eq!(paper, want);

        let crnn = ModelConfig::preset("crnn").unwrap().init(&dev).num_params();
        let conv = |i: usize| i * 64 * 9 + 64;
        let want =
            conv(8) + conv(64) + 256 + 4 * (2 * conv(64) + 256) + gru(128, 128) + gru(256, 128) + 32896 + 16512 + 4644;
        assert_eq!(crnn, want);
        assert!((800_000..950_000).contains(&crnn), "crnn has {crnn}");

        let lite = ModelConfig::preset("trinity-lite").unwrap().init(&dev).num_params();
        assert!(lite < paper / 10, "lite {lite} vs paper {paper}");
        // The header check's arithmetic count is burn's own.
        for (name, n) in [("trinity-paper", paper), ("crnn", crnn), ("trinity-lite", lite)] {
            assert_eq!(ModelConfig::preset(name).unwrap().parameter_count(), n as u64, "{name}");
        }
        let odd = ModelConfig::Crnn(CrnnConfig { filters: 7, modules: 3, gru: vec![5], fc: vec![], dropout: 0.0 });
        assert_eq!(odd.parameter_count(), odd.init(&dev).num_params() as u64);
    }

    #[test]
    fn output_shapes_and_tanh_range() {
        let dev = Device::flex();
        for name in ["trinity-lite", "crnn"] {
            let net = ModelConfig::preset(name).unwrap().init(&dev);
            // Large inputs push the pre-activations far out: outputs must stay in [−1, 1].
            let x = Tensor::<4>::random([2, 8, 50, 64], Distribution::Normal(0.0, 30.0), &dev);
            let y = net.forward(x);
            assert_eq!(y.dims(), [2, 10, 36], "{name}");
            let v: Vec<f32> = y.into_data().try_into_vec().unwrap();
            assert!(v.iter().all(|x| x.is_finite() && (-1.0..=1.0).contains(x)), "{name}");
        }
    }

    /// The timing table of docs/MODEL.md (run in release: `cargo test --release -p biseld
    /// --features model --lib bench_models -- --ignored --nocapture`; `BENCH_MODELS`,
    /// `BENCH_REPS`, `BENCH_TRAIN_BATCH`, `BENCH_DEVICE` as in `crate/benches/model.rs`).
    #[test]
    #[ignore]
    fn bench_models() {
        let models = std::env::var("BENCH_MODELS").unwrap_or_else(|_| "trinity-lite,crnn,trinity-paper".into());
        let reps = std::env::var("BENCH_REPS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
        let batch = std::env::var("BENCH_TRAIN_BATCH").ok().and_then(|v| v.parse().ok()).unwrap_or(16);
        let (device, what) =
            bench::named_device(std::env::var("BENCH_DEVICE").ok().as_deref()).unwrap_or_else(|e| panic!("{e}"));
        let list: Vec<&str> = models.split(',').collect();
        println!("device: {what}\n{}", bench::table(&list, reps, batch, &device));
    }

    #[test]
    fn pivot_of_module_8() {
        let dev = Device::flex();
        let cfg = TrinityNetConfig::lite();
        let net = ModelConfig::Trinity(cfg.clone()).init(&dev);
        let x = Tensor::<4>::from_data(TensorData::new(vec![0.5f32; 8 * 25 * 64], [1, 8, 25, 64]), &dev);
        let (y, pivot) = net.forward_pivot(x, 8);
        assert_eq!(y.dims(), [1, 5, 36]);
        let p = pivot.expect("trinity has pivots");
        assert_eq!(p.dims(), [1, cfg.channels[7], 5, 8]);
        assert_eq!(cfg.pivot_freq_bins(8), 8);
        assert!(net.forward_pivot(Tensor::<4>::zeros([1, 8, 5, 64], &dev), 11).1.is_none());
    }
}

/// Max pooling with non-overlapping windows that tile the input (every pool in both
/// networks, at the 250-frame window): on flex the kernels of [`fused`] (forward in one pass,
/// backward without flex's scatter-add); elsewhere a reshape and two `max_dim` reductions
/// (flex's `max_pool2d` also computes argmax indices: pooling was 14 % of the shipped model's
/// inference under `perf`, docs/BENCHMARKS.md). The maximum is exact either way (tested equal to
/// `MaxPool2d`); other shapes, padding or strides go to `MaxPool2d` itself.
pub fn max_pool(pool: &MaxPool2d, x: Tensor<4>) -> Tensor<4> {
    if !fused::pool_tiles(pool, &x) {
        return pool.forward(x);
    }
    if depthwise::on_flex(&x.device()) {
        return fused::max_pool_tiles(x, pool.kernel_size);
    }
    let [b, c, t, f] = x.dims();
    let [pt, pf] = pool.kernel_size;
    x.reshape([b, c, t / pt, pt, f / pf, pf]).max_dim(5).max_dim(3).reshape([b, c, t / pt, f / pf])
}

#[cfg(test)]
mod pool_tests {
    use burn::nn::pool::MaxPool2dConfig;
    use burn::tensor::{Device, Distribution, Tensor};

    #[test]
    fn reshape_max_pool_equals_max_pool2d() {
        let device = Device::flex();
        let x = Tensor::<4>::random([2, 3, 250, 64], Distribution::Normal(0.0, 1.0), &device);
        for k in [[1, 2], [5, 2], [5, 1], [2, 2]] {
            let pool = MaxPool2dConfig::new(k).init();
            let want = pool.forward(x.clone()).into_data();
            let got = super::max_pool(&pool, x.clone()).into_data();
            assert_eq!(got, want, "kernel {k:?}");
        }
        // Not tiling (63 bands): falls back to MaxPool2d (floor), same shape.
        let odd = x.slice([0..2, 0..3, 0..250, 0..63]);
        let pool = MaxPool2dConfig::new([1, 2]).init();
        assert_eq!(super::max_pool(&pool, odd.clone()).dims(), pool.forward(odd).dims());
    }
}

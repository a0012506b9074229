//! Two training-step kernels on flex, as burn backend extensions with their own backward
//! passes (the same mechanism as [`super::depthwise`]):
//!
//! - **Tiling max pool** (every pool of both networks: windows that tile the input, stride =
//!   window). Forward: one pass over each `[T, F]` plane. Backward: the output gradient goes to
//!   the first maximum of each window (row-major), recomputed from the kept input, into a zeroed
//!   plane. Before, the pool ran as a reshape and two `max_dim` reductions, whose backward is
//!   flex's generic scatter-add (about 12 % of a training step under `perf`,
//!   docs/BENCHMARKS.md).
//! - **Batch norm in training, with the ReLU that follows it fused in.** Forward: per channel the
//!   mean and the biased variance over (batch, time, frequency), then `max(0, γ·x̂ + β)` in one
//!   pass. Backward: `dβ = Σ g`, `dγ = Σ g·x̂` and `dx = γ/σ · (g − dβ/N − x̂·dγ/N)`, with `g`
//!   the output gradient masked where `γ·x̂ + β ≤ 0` when the ReLU is fused. burn's generic batch
//!   norm computes the statistics through `swap_dims(0, 1)` and a reshape, i.e. full layout
//!   copies of the activation in both passes, plus half a dozen elementwise passes (about 8 % of
//!   a step under `perf`).
//!
//! Both route by device: on flex the kernels here, elsewhere (WebGPU, LibTorch) burn's own
//! operations. Values and gradients are tested against burn's (`tests`).

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::{Autodiff, NodeId};
use burn::backend::flex::FlexTensor;
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, Flex};
use burn::nn::pool::MaxPool2d;
use burn::nn::BatchNorm;
use burn::tensor::activation::relu;
use burn::tensor::{Tensor, TensorData};

use super::depthwise::{contiguous, dims4, f32s, for_planes, on_flex, to_f32};

/// The operations, for flex and for autodiff over flex.
#[backend_extension(Flex, Autodiff)]
pub trait FusedOps: Backend {
    /// `x` `[B, C, T, F]` with `T % kt == 0` and `F % kf == 0` → `[B, C, T/kt, F/kf]`.
    fn max_pool_tiles(x: FloatTensor<Self>, kt: usize, kf: usize) -> FloatTensor<Self>;
    /// The input gradient of [`max_pool_tiles`](FusedOps::max_pool_tiles) from its input and
    /// the output gradient.
    fn max_pool_tiles_backward(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        kt: usize,
        kf: usize,
    ) -> FloatTensor<Self>;
    /// Training-mode batch norm of `x` `[B, C, T, F]` with `gamma`, `beta` `[C]`, then ReLU when
    /// `relu`: (output, batch mean `[C]`, biased batch variance `[C]`).
    fn batch_norm_relu_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
    /// Gradients (input, γ, β) of [`batch_norm_relu_train`](FusedOps::batch_norm_relu_train).
    #[allow(clippy::too_many_arguments)]
    fn batch_norm_relu_train_backward(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>);
}

/// Whether `pool` tiles `x` (stride = window, no padding or dilation, the window divides the
/// plane): what [`super::max_pool`] runs with these kernels on flex.
pub fn pool_tiles(pool: &MaxPool2d, x: &Tensor<4>) -> bool {
    let [_, _, t, f] = x.dims();
    let [pt, pf] = pool.kernel_size;
    pool.stride == pool.kernel_size
        && pool.dilation == [1, 1]
        && pt > 0
        && pf > 0
        && t % pt == 0
        && f % pf == 0
        && matches!(pool.padding, burn::nn::PaddingConfig2d::Valid)
}

/// The tiling max pool on flex (with or without autodiff); the caller checked
/// [`pool_tiles`] and [`on_flex`].
pub fn max_pool_tiles(x: Tensor<4>, [kt, kf]: [usize; 2]) -> Tensor<4> {
    Tensor::from_dispatch(<burn::backend::Dispatch as FusedOps>::max_pool_tiles(x.into_dispatch(), kt, kf))
}

/// `norm(y)` in training mode, followed by ReLU when `with_relu`, updating `norm`'s running
/// statistics exactly as burn's `BatchNorm::forward` does in training (momentum on the batch
/// mean and the biased batch variance). On flex the fused kernels here, elsewhere burn's
/// batch norm (and ReLU).
pub fn batch_norm_train(norm: &BatchNorm, y: Tensor<4>, with_relu: bool) -> Tensor<4> {
    if !on_flex(&y.device()) {
        let out = norm.forward(y);
        return if with_relu { relu(out) } else { out };
    }
    let (out, mean, variance) = <burn::backend::Dispatch as FusedOps>::batch_norm_relu_train(
        y.into_dispatch(),
        norm.gamma.val().into_dispatch(),
        norm.beta.val().into_dispatch(),
        norm.epsilon,
        with_relu,
    );
    let (mean, variance) = (Tensor::<1>::from_dispatch(mean).detach(), Tensor::<1>::from_dispatch(variance).detach());
    let device = mean.device();
    let m = norm.momentum;
    let running_mean = norm.running_mean.value_sync().to_device(&device).mul_scalar(1.0 - m).add(mean.mul_scalar(m));
    let running_var = norm.running_var.value_sync().to_device(&device).mul_scalar(1.0 - m).add(variance.mul_scalar(m));
    norm.running_mean.update(running_mean.detach());
    norm.running_var.update(running_var.detach());
    Tensor::from_dispatch(out)
}

// ------------------------------------------------------------------------------ flex kernels

fn from_vec(v: Vec<f32>, shape: impl Into<burn::tensor::Shape>) -> FlexTensor {
    FlexTensor::from_data(TensorData::new(v, shape.into()))
}

/// Per channel of `[B, C, P]` planes (P = T·F): `f(channel, plane)`, where `plane(bi)` is the
/// range of batch item `bi`'s plane of that channel; in parallel over channels where threads
/// exist.
fn per_channel<R: Send>(
    c: usize,
    p: usize,
    f: impl Fn(usize, &dyn Fn(usize) -> std::ops::Range<usize>) -> R + Send + Sync,
) -> Vec<R> {
    let run = |ch: usize| f(ch, &|bi: usize| (bi * c + ch) * p..(bi * c + ch + 1) * p);
    #[cfg(feature = "cli")]
    {
        use rayon::prelude::*;
        (0..c).into_par_iter().map(run).collect()
    }
    #[cfg(not(feature = "cli"))]
    {
        (0..c).map(run).collect()
    }
}

impl FusedOps for Flex {
    fn max_pool_tiles(x: FlexTensor, kt: usize, kf: usize) -> FlexTensor {
        let x = contiguous(to_f32(x));
        let [b, c, t, f] = dims4(&x);
        let (to, fo) = (t / kt, f / kf);
        let xs = f32s(&x);
        let mut out = vec![0.0f32; b * c * to * fo];
        if to * fo > 0 {
            for_planes(&mut out, to * fo, |k, y| {
                let plane = &xs[k * t * f..(k + 1) * t * f];
                for i in 0..to {
                    for j in 0..fo {
                        y[i * fo + j] = plane[window_argmax(plane, f, i * kt, j * kf, kt, kf)];
                    }
                }
            });
        }
        from_vec(out, [b, c, to, fo])
    }

    fn max_pool_tiles_backward(x: FlexTensor, grad: FlexTensor, kt: usize, kf: usize) -> FlexTensor {
        let (x, grad) = (contiguous(to_f32(x)), contiguous(to_f32(grad)));
        let [b, c, t, f] = dims4(&x);
        let (to, fo) = (t / kt, f / kf);
        let (xs, gs) = (f32s(&x), f32s(&grad));
        let mut out = vec![0.0f32; b * c * t * f];
        if t * f > 0 {
            for_planes(&mut out, t * f, |k, gx| {
                let plane = &xs[k * t * f..(k + 1) * t * f];
                let g = &gs[k * to * fo..(k + 1) * to * fo];
                for i in 0..to {
                    for j in 0..fo {
                        gx[window_argmax(plane, f, i * kt, j * kf, kt, kf)] += g[i * fo + j];
                    }
                }
            });
        }
        from_vec(out, [b, c, t, f])
    }

    fn batch_norm_relu_train(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        epsilon: f64,
        relu: bool,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let (x, gamma, beta) = (contiguous(to_f32(x)), contiguous(to_f32(gamma)), contiguous(to_f32(beta)));
        let [b, c, t, f] = dims4(&x);
        let p = t * f;
        let n = (b * p).max(1) as f64;
        let xs = f32s(&x);
        let stats = per_channel(c, p, |_, plane| {
            let sum: f64 = (0..b).map(|bi| sum_f64(&xs[plane(bi)])).sum();
            let mean = sum / n;
            let sq: f64 = (0..b).map(|bi| centred_squares(&xs[plane(bi)], mean as f32)).sum();
            (mean, sq / n)
        });
        let (gs, bs) = (f32s(&gamma), f32s(&beta));
        // y = a·x + s per channel, a = γ/σ, s = β − μ·a.
        let affine: Vec<(f32, f32)> = stats
            .iter()
            .enumerate()
            .map(|(ch, &(mean, var))| {
                let a = f64::from(gs[ch]) / (var + epsilon).sqrt();
                (a as f32, (f64::from(bs[ch]) - mean * a) as f32)
            })
            .collect();
        let mut out = vec![0.0f32; b * c * p];
        if p > 0 {
            for_planes(&mut out, p, |k, y| {
                let (a, s) = affine[k % c];
                let xp = &xs[k * p..(k + 1) * p];
                if relu {
                    for (o, &v) in y.iter_mut().zip(xp) {
                        *o = (a * v + s).max(0.0);
                    }
                } else {
                    for (o, &v) in y.iter_mut().zip(xp) {
                        *o = a * v + s;
                    }
                }
            });
        }
        let mean: Vec<f32> = stats.iter().map(|s| s.0 as f32).collect();
        let var: Vec<f32> = stats.iter().map(|s| s.1 as f32).collect();
        (from_vec(out, [b, c, t, f]), from_vec(mean, [c]), from_vec(var, [c]))
    }

    fn batch_norm_relu_train_backward(
        x: FlexTensor,
        gamma: FlexTensor,
        beta: FlexTensor,
        mean: FlexTensor,
        variance: FlexTensor,
        grad: FlexTensor,
        epsilon: f64,
        relu: bool,
    ) -> (FlexTensor, FlexTensor, FlexTensor) {
        let [x, gamma, beta, mean, variance, grad] =
            [x, gamma, beta, mean, variance, grad].map(|t| contiguous(to_f32(t)));
        let [b, c, t, f] = dims4(&x);
        let p = t * f;
        let n = (b * p).max(1) as f64;
        let (xs, gs) = (f32s(&x), f32s(&grad));
        let (gam, bet, mu, var) = (f32s(&gamma), f32s(&beta), f32s(&mean), f32s(&variance));
        let inv: Vec<f32> = var.iter().map(|&v| (1.0 / (f64::from(v) + epsilon).sqrt()) as f32).collect();
        // The output gradient, masked where the fused ReLU was off: z = γ·x̂ + β ≤ 0.
        let masked = |ch: usize, xv: f32, g: f32| {
            if relu && gam[ch] * (xv - mu[ch]) * inv[ch] + bet[ch] <= 0.0 {
                0.0
            } else {
                g
            }
        };
        // Per channel: Σ g and Σ g·x̂.
        let sums = per_channel(c, p, |ch, plane| {
            let (mut sg, mut sgx) = (0.0f64, 0.0f64);
            for bi in 0..b {
                let r = plane(bi);
                let (xp, gp) = (&xs[r.clone()], &gs[r]);
                let (mut a, mut bb) = (0.0f32, 0.0f32);
                for (&xv, &g) in xp.iter().zip(gp) {
                    let g = masked(ch, xv, g);
                    a += g;
                    bb += g * (xv - mu[ch]);
                }
                sg += f64::from(a);
                sgx += f64::from(bb) * f64::from(inv[ch]);
            }
            (sg, sgx)
        });
        let mut gx = vec![0.0f32; b * c * p];
        if p > 0 {
            for_planes(&mut gx, p, |k, out| {
                let ch = k % c;
                let (sg, sgx) = sums[ch];
                let (mg, mgx) = ((sg / n) as f32, (sgx / n) as f32);
                let scale = gam[ch] * inv[ch];
                let r = k * p..(k + 1) * p;
                for ((o, &xv), &g) in out.iter_mut().zip(&xs[r.clone()]).zip(&gs[r]) {
                    let xhat = (xv - mu[ch]) * inv[ch];
                    *o = scale * (masked(ch, xv, g) - mg - xhat * mgx);
                }
            });
        }
        let dgamma: Vec<f32> = sums.iter().map(|s| s.1 as f32).collect();
        let dbeta: Vec<f32> = sums.iter().map(|s| s.0 as f32).collect();
        (from_vec(gx, [b, c, t, f]), from_vec(dgamma, [c]), from_vec(dbeta, [c]))
    }
}

/// The flat index in `plane` (rows of `f`) of the first maximum (row-major) of the window
/// `[i0, i0 + kt) × [j0, j0 + kf)`.
fn window_argmax(plane: &[f32], f: usize, i0: usize, j0: usize, kt: usize, kf: usize) -> usize {
    let mut best = i0 * f + j0;
    for i in i0..i0 + kt {
        for j in j0..j0 + kf {
            let k = i * f + j;
            if plane[k] > plane[best] {
                best = k;
            }
        }
    }
    best
}

/// Σ v in eight f32 lanes, returned as f64 (one plane: at most a few thousand values).
fn sum_f64(v: &[f32]) -> f64 {
    let mut lanes = [0.0f32; 8];
    let chunks = v.chunks_exact(8);
    let tail: f32 = chunks.remainder().iter().sum();
    for c in chunks {
        for l in 0..8 {
            lanes[l] += c[l];
        }
    }
    f64::from(lanes.iter().sum::<f32>() + tail)
}

/// Σ (v − mean)² in eight f32 lanes, returned as f64.
fn centred_squares(v: &[f32], mean: f32) -> f64 {
    let mut lanes = [0.0f32; 8];
    let chunks = v.chunks_exact(8);
    let tail: f32 = chunks.remainder().iter().map(|x| (x - mean) * (x - mean)).sum();
    for c in chunks {
        for l in 0..8 {
            let d = c[l] - mean;
            lanes[l] += d * d;
        }
    }
    f64::from(lanes.iter().sum::<f32>() + tail)
}

// ------------------------------------------------------------------------------ autodiff

impl<B: Backend + FusedOps, C: CheckpointStrategy> FusedOps for Autodiff<B, C> {
    fn max_pool_tiles(x: FloatTensor<Self>, kt: usize, kf: usize) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct MaxPoolTiles;

        impl<B: Backend + FusedOps> Backward<B, 1> for MaxPoolTiles {
            type State = (NodeId, usize, usize);

            fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, checkpointer: &mut Checkpointer) {
                let [node_x] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (x_state, kt, kf) = ops.state;
                let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(x_state);
                if let Some(node) = node_x {
                    grads.register::<B>(node.id, B::max_pool_tiles_backward(x, grad, kt, kf));
                }
            }
        }

        match MaxPoolTiles.prepare::<C>([x.node()]).compute_bound().stateful() {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                prep.finish((x_state, kt, kf), B::max_pool_tiles(x.into_primitive(), kt, kf))
            }
            OpsKind::UnTracked(prep) => prep.finish(B::max_pool_tiles(x.into_primitive(), kt, kf)),
        }
    }

    fn max_pool_tiles_backward(
        x: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        kt: usize,
        kf: usize,
    ) -> FloatTensor<Self> {
        // Only the backward pass above calls this, on the inner backend.
        FloatTensor::<Self>::new(B::max_pool_tiles_backward(x.into_primitive(), grad.into_primitive(), kt, kf))
    }

    fn batch_norm_relu_train(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        #[derive(Debug)]
        struct BatchNormRelu;

        impl<B: Backend + FusedOps> Backward<B, 3> for BatchNormRelu {
            // The input, γ and β are checkpointed; the batch statistics come along as the
            // forward computed them (as in burn's own batch norm).
            type State = (NodeId, NodeId, NodeId, B::FloatTensorPrimitive, B::FloatTensorPrimitive, f64, bool);

            fn backward(self, ops: Ops<Self::State, 3>, grads: &mut Gradients, checkpointer: &mut Checkpointer) {
                let [node_x, node_gamma, node_beta] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (x_state, gamma_state, beta_state, mean, variance, epsilon, relu) = ops.state;
                let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(x_state);
                let gamma = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(gamma_state);
                let beta = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(beta_state);
                let (gx, ggamma, gbeta) =
                    B::batch_norm_relu_train_backward(x, gamma, beta, mean, variance, grad, epsilon, relu);
                if let Some(node) = node_x {
                    grads.register::<B>(node.id, gx);
                }
                if let Some(node) = node_gamma {
                    grads.register::<B>(node.id, ggamma);
                }
                if let Some(node) = node_beta {
                    grads.register::<B>(node.id, gbeta);
                }
            }
        }

        match BatchNormRelu.prepare::<C>([x.node(), gamma.node(), beta.node()]).compute_bound().stateful() {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let gamma_state = prep.checkpoint(&gamma);
                let beta_state = prep.checkpoint(&beta);
                let (out, mean, variance) = B::batch_norm_relu_train(
                    x.into_primitive(),
                    gamma.into_primitive(),
                    beta.into_primitive(),
                    epsilon,
                    relu,
                );
                let out =
                    prep.finish((x_state, gamma_state, beta_state, mean.clone(), variance.clone(), epsilon, relu), out);
                (out, FloatTensor::<Self>::new(mean), FloatTensor::<Self>::new(variance))
            }
            OpsKind::UnTracked(prep) => {
                let (out, mean, variance) = B::batch_norm_relu_train(
                    x.into_primitive(),
                    gamma.into_primitive(),
                    beta.into_primitive(),
                    epsilon,
                    relu,
                );
                (prep.finish(out), FloatTensor::<Self>::new(mean), FloatTensor::<Self>::new(variance))
            }
        }
    }

    fn batch_norm_relu_train_backward(
        x: FloatTensor<Self>,
        gamma: FloatTensor<Self>,
        beta: FloatTensor<Self>,
        mean: FloatTensor<Self>,
        variance: FloatTensor<Self>,
        grad: FloatTensor<Self>,
        epsilon: f64,
        relu: bool,
    ) -> (FloatTensor<Self>, FloatTensor<Self>, FloatTensor<Self>) {
        // Only the backward pass above calls this, on the inner backend; no second derivative.
        let (gx, ggamma, gbeta) = B::batch_norm_relu_train_backward(
            x.into_primitive(),
            gamma.into_primitive(),
            beta.into_primitive(),
            mean.into_primitive(),
            variance.into_primitive(),
            grad.into_primitive(),
            epsilon,
            relu,
        );
        (FloatTensor::<Self>::new(gx), FloatTensor::<Self>::new(ggamma), FloatTensor::<Self>::new(gbeta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::Param;
    use burn::nn::pool::MaxPool2dConfig;
    use burn::nn::BatchNormConfig;
    use burn::tensor::{Device, Distribution};

    fn max_abs_diff<const D: usize>(a: Tensor<D>, b: Tensor<D>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    /// burn's own operations for the same tiling pool (the path other devices take).
    fn reference_pool(x: Tensor<4>, [pt, pf]: [usize; 2]) -> Tensor<4> {
        let [b, c, t, f] = x.dims();
        x.reshape([b, c, t / pt, pt, f / pf, pf]).max_dim(5).max_dim(3).reshape([b, c, t / pt, f / pf])
    }

    #[test]
    fn tiling_max_pool_equals_burns_values_and_gradients() {
        let dev = Device::flex().autodiff();
        for (shape, k) in
            [([2, 3, 10, 8], [1, 2]), ([1, 2, 250, 32], [5, 2]), ([3, 1, 4, 6], [2, 3]), ([2, 2, 5, 4], [1, 1])]
        {
            let x = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &dev).require_grad();
            let pool = MaxPool2dConfig::new(k).init();
            assert!(pool_tiles(&pool, &x));
            let (ours, theirs) = (max_pool_tiles(x.clone(), k), reference_pool(x.clone(), k));
            assert_eq!(ours.dims(), theirs.dims());
            assert_eq!(max_abs_diff(ours.clone(), theirs.clone()), 0.0, "{shape:?} {k:?}: the maximum is exact");
            assert_eq!(max_abs_diff(ours.clone(), pool.forward(x.clone())), 0.0);
            let target = Tensor::<4>::random(ours.dims(), Distribution::Normal(0.0, 1.0), &dev);
            let (ga, gb) = ((ours * target.clone()).sum().backward(), (theirs * target).sum().backward());
            let (gx, gx_ref) = (x.grad(&ga).unwrap(), x.grad(&gb).unwrap());
            assert!(max_abs_diff(gx.clone(), gx_ref) < 1e-6, "{shape:?} {k:?}: input gradient");
            // The gradient reaches exactly one input per window.
            let nonzero = gx.not_equal_elem(0.0).int().sum().into_scalar::<i64>() as usize;
            assert_eq!(nonzero, shape.iter().product::<usize>() / (k[0] * k[1]));
        }
    }

    #[test]
    fn a_known_window_sends_its_gradient_to_its_maximum() {
        let dev = Device::flex().autodiff();
        // One 2×2 window per plane; the maximum 7 sits at (1, 0), and ties go to the first.
        let x = Tensor::<4>::from_data(
            TensorData::new(vec![1.0f32, 3.0, 7.0, 2.0, 5.0, 5.0, 0.0, 5.0], [2, 1, 2, 2]),
            &dev,
        )
        .require_grad();
        let y = max_pool_tiles(x.clone(), [2, 2]);
        assert_eq!(y.clone().into_data().try_to_vec::<f32>().unwrap(), vec![7.0, 5.0]);
        let g = (y * Tensor::<4>::from_data(TensorData::new(vec![2.0f32, -1.0], [2, 1, 1, 1]), &dev)).sum().backward();
        let gx = x.grad(&g).unwrap().into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(gx, vec![0.0, 0.0, 2.0, 0.0, -1.0, 0.0, 0.0, 0.0]);
    }

    fn trained_looking_norm(c: usize, dev: &Device) -> BatchNorm {
        let mut norm = BatchNormConfig::new(c).init(dev);
        let stats = |lo: f64, hi: f64| Tensor::<1>::random([c], Distribution::Uniform(lo, hi), dev);
        norm.gamma = Param::from_tensor(stats(0.5, 2.0));
        norm.beta = Param::from_tensor(stats(-1.0, 1.0));
        norm.running_mean = burn::module::RunningState::new(stats(-0.5, 0.5));
        norm.running_var = burn::module::RunningState::new(stats(0.1, 3.0));
        norm
    }

    #[test]
    fn fused_batch_norm_equals_burns_values_statistics_and_gradients() {
        let dev = Device::flex().autodiff();
        for (shape, with_relu) in
            [([2, 3, 7, 5], true), ([4, 6, 50, 16], true), ([3, 5, 9, 4], false), ([1, 2, 1, 3], true)]
        {
            let c = shape[1];
            let ours_norm = trained_looking_norm(c, &dev);
            let theirs_norm = ours_norm.clone();
            // Offset and scaled, so the statistics are far from 0 and 1.
            let x = (Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &dev) * 3.0 + 1.5).require_grad();
            let target = Tensor::<4>::random(shape, Distribution::Normal(0.0, 1.0), &dev);
            let ours = batch_norm_train(&ours_norm, x.clone(), with_relu);
            let plain = theirs_norm.forward(x.clone());
            let theirs = if with_relu { relu(plain) } else { plain };
            let scale = theirs.clone().abs().max().into_scalar::<f32>().max(1.0);
            assert!(max_abs_diff(ours.clone(), theirs.clone()) < 1e-5 * scale, "{shape:?}: values");
            if with_relu {
                assert!(ours.clone().min().into_scalar::<f32>() >= 0.0);
            }
            for (a, b) in [
                (ours_norm.running_mean.value(), theirs_norm.running_mean.value()),
                (ours_norm.running_var.value(), theirs_norm.running_var.value()),
            ] {
                assert!(max_abs_diff(a, b) < 1e-5, "{shape:?}: running statistics");
            }
            let (ga, gb) = ((ours * target.clone()).sum().backward(), (theirs * target).sum().backward());
            let grads = [
                (x.grad(&ga).unwrap().flatten::<1>(0, 3), x.grad(&gb).unwrap().flatten::<1>(0, 3), "input"),
                (ours_norm.gamma.val().grad(&ga).unwrap(), theirs_norm.gamma.val().grad(&gb).unwrap(), "gamma"),
                (ours_norm.beta.val().grad(&ga).unwrap(), theirs_norm.beta.val().grad(&gb).unwrap(), "beta"),
            ];
            for (a, b, what) in grads {
                let s = b.clone().abs().max().into_scalar::<f32>().max(1.0);
                let d = max_abs_diff(a, b);
                assert!(d < 1e-4 * s, "{shape:?} relu {with_relu}: {what} gradient differs by {d} (scale {s})");
            }
        }
    }
}

//! The depthwise 3×3 convolution of every D-Conv block (stride 1, zero padding 1, no bias) as a
//! burn backend extension with its own backward pass, on flex.
//!
//! Why: burn flex runs a grouped convolution with one channel per group as one im2col + GEMM
//! per channel, and its input gradient as a transposed convolution of the same shape. In a
//! training step of trinity-lite those took about 41 % of the time (`perf`, docs/BENCHMARKS.md),
//! for what is nine multiply–adds per output. Here:
//! - forward: `y[b,c,i,j] = Σ_{p,q} w[c,0,p,q] · x[b,c,i+p−1,j+q−1]`, row by row over each
//!   (b, c) plane, the three taps of a kernel row as three shifted slices (the compiler
//!   vectorizes the inner loop);
//! - input gradient: the same kernel with the weights flipped (a 3×3 correlation's adjoint);
//! - weight gradient: `gw[c,0,p,q] = Σ_{b,i,j} ∂y[b,c,i,j] · x[b,c,i+p−1,j+q−1]`, nine dot
//!   products per plane, summed per channel in f64.
//!
//! Planes run in parallel with rayon in the native build (`cli`); the browser's flex is
//! single-threaded. Other backends (WebGPU, LibTorch) keep burn's own convolution: the
//! extension lists only flex, and [`depthwise3x3`] routes by device. Tested against burn's
//! grouped `conv2d` and its autodiff, values and gradients (`tests`).

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::autodiff::{Autodiff, NodeId};
use burn::backend::flex::FlexTensor;
use burn::backend::ops::{FloatTensorOps, ModuleOps};
use burn::backend::tensor::FloatTensor;
use burn::backend::{backend_extension, Backend, DispatchDevice, Flex};
use burn::nn::conv::Conv2d;
use burn::nn::PaddingConfig2d;
use burn::tensor::ops::ConvOptions;
use burn::tensor::{DType, Tensor, TensorData};

/// The operations, for flex and for autodiff over flex.
#[backend_extension(Flex, Autodiff)]
pub trait DepthwiseOps: Backend {
    /// `x` `[B, C, H, W]`, `weight` `[C, 1, 3, 3]` → `[B, C, H, W]` (zero padding 1).
    fn depthwise3x3(x: FloatTensor<Self>, weight: FloatTensor<Self>) -> FloatTensor<Self>;
    /// The weight gradient `[C, 1, 3, 3]` from the input `x` and the output gradient `grad`.
    fn depthwise3x3_weight_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self>;
}

/// `conv`'s forward on `x`: the kernels here when `conv` is a bias-free depthwise 3×3 with
/// stride 1 and padding 1 on a flex device ([`fits`]), burn's `Conv2d::forward` otherwise.
pub fn depthwise3x3(conv: &Conv2d, x: Tensor<4>) -> Tensor<4> {
    if fits(conv, &x) {
        kernels(x, conv.weight.val())
    } else {
        conv.forward(x)
    }
}

/// Whether [`depthwise3x3`] runs `conv` on `x` with the kernels here.
pub fn fits(conv: &Conv2d, x: &Tensor<4>) -> bool {
    let [c, per_group, kh, kw] = conv.weight.dims();
    per_group == 1
        && conv.groups == c
        && [kh, kw] == [3, 3]
        && conv.stride == [1, 1]
        && conv.dilation == [1, 1]
        && conv.bias.is_none()
        && x.dims()[1] == c
        && matches!(conv.padding, PaddingConfig2d::Same | PaddingConfig2d::Explicit(1, 1, 1, 1))
        && on_flex(&x.device())
}

/// The extension itself: `x` `[B, C, H, W]`, `weight` `[C, 1, 3, 3]`, on flex (with or without
/// autodiff).
fn kernels(x: Tensor<4>, weight: Tensor<4>) -> Tensor<4> {
    let out = <burn::backend::Dispatch as DepthwiseOps>::depthwise3x3(x.into_dispatch(), weight.into_dispatch());
    Tensor::from_dispatch(out)
}

/// Whether `device` (or the device under its autodiff) is flex.
pub fn on_flex(device: &burn::tensor::Device) -> bool {
    matches!(device.clone().inner().as_dispatch(), DispatchDevice::Flex(_))
}

// ------------------------------------------------------------------------------ flex kernels

impl DepthwiseOps for Flex {
    fn depthwise3x3(x: FlexTensor, weight: FlexTensor) -> FlexTensor {
        if x.dtype() != DType::F32 || weight.dtype() != DType::F32 {
            return generic_conv(x, weight);
        }
        let (x, weight) = (contiguous(x), contiguous(weight));
        let [b, c, h, w] = dims4(&x);
        let (xs, ws) = (f32s(&x), f32s(&weight));
        let mut out = vec![0.0f32; b * c * h * w];
        let plane = h * w;
        if plane > 0 {
            for_planes(&mut out, plane, |k, y| {
                let ch = k % c;
                conv_plane(&xs[k * plane..(k + 1) * plane], kernel(ws, ch), h, w, y);
            });
        }
        FlexTensor::from_data(TensorData::new(out, [b, c, h, w]))
    }

    fn depthwise3x3_weight_grad(x: FlexTensor, grad: FlexTensor) -> FlexTensor {
        let (x, grad) = (contiguous(to_f32(x)), contiguous(to_f32(grad)));
        let [b, c, h, w] = dims4(&x);
        let (xs, gs) = (f32s(&x), f32s(&grad));
        let plane = h * w;
        let mut out = vec![0.0f32; c * 9];
        for_planes(&mut out, 9, |ch, gw| {
            let mut acc = [0.0f64; 9];
            for bi in 0..b {
                let k = bi * c + ch;
                weight_grad_plane(&xs[k * plane..(k + 1) * plane], &gs[k * plane..(k + 1) * plane], h, w, &mut acc);
            }
            for (g, a) in gw.iter_mut().zip(acc) {
                *g = a as f32;
            }
        });
        FlexTensor::from_data(TensorData::new(out, [c, 1, 3, 3]))
    }
}

pub(super) fn dims4(t: &FlexTensor) -> [usize; 4] {
    let s = t.layout().shape();
    [s[0], s[1], s[2], s[3]]
}

pub(super) fn contiguous(t: FlexTensor) -> FlexTensor {
    if t.as_slice::<f32>().is_some() {
        t
    } else {
        t.to_contiguous()
    }
}

pub(super) fn to_f32(t: FlexTensor) -> FlexTensor {
    if t.dtype() == DType::F32 {
        t
    } else {
        <Flex as FloatTensorOps<Flex>>::float_cast(t, burn::tensor::FloatDType::F32)
    }
}

pub(super) fn f32s(t: &FlexTensor) -> &[f32] {
    // `contiguous` made it a plain f32 slice.
    t.as_slice::<f32>().unwrap_or(&[])
}

fn kernel(ws: &[f32], ch: usize) -> [f32; 9] {
    let mut k = [0.0; 9];
    k.copy_from_slice(&ws[ch * 9..ch * 9 + 9]);
    k
}

/// Any other dtype (a float16 model run as float16): burn's grouped convolution.
fn generic_conv(x: FlexTensor, weight: FlexTensor) -> FlexTensor {
    let c = dims4(&x)[1];
    <Flex as ModuleOps<Flex>>::conv2d(x, weight, None, ConvOptions::new([1, 1], [1, 1], [1, 1], c))
}

/// Runs `f(index, chunk)` over `out` cut into chunks of `len`, in parallel where threads exist.
pub(super) fn for_planes(out: &mut [f32], len: usize, f: impl Fn(usize, &mut [f32]) + Send + Sync) {
    #[cfg(feature = "cli")]
    {
        use rayon::prelude::*;
        out.par_chunks_mut(len).enumerate().for_each(|(k, y)| f(k, y));
    }
    #[cfg(not(feature = "cli"))]
    for (k, y) in out.chunks_mut(len).enumerate() {
        f(k, y);
    }
}

/// One plane: `y = x ⋆ k` (3×3, zero padding 1), `x` and `y` `[h, w]`, `y` zeroed.
fn conv_plane(x: &[f32], k: [f32; 9], h: usize, w: usize, y: &mut [f32]) {
    for i in 0..h {
        let out = &mut y[i * w..(i + 1) * w];
        for p in 0..3 {
            let Some(r) = (i + p).checked_sub(1).filter(|&r| r < h) else { continue };
            row_taps(&x[r * w..(r + 1) * w], [k[3 * p], k[3 * p + 1], k[3 * p + 2]], out);
        }
    }
}

/// `out[j] += k0·x[j−1] + k1·x[j] + k2·x[j+1]` (zero outside the row).
fn row_taps(x: &[f32], [k0, k1, k2]: [f32; 3], out: &mut [f32]) {
    let w = x.len();
    if w == 1 {
        out[0] += k1 * x[0];
        return;
    }
    out[0] += k1 * x[0] + k2 * x[1];
    for (o, ((a, b), c)) in out[1..w - 1].iter_mut().zip(x[..w - 2].iter().zip(&x[1..w - 1]).zip(&x[2..])) {
        *o += k0 * a + k1 * b + k2 * c;
    }
    out[w - 1] += k0 * x[w - 2] + k1 * x[w - 1];
}

/// Adds one plane's nine weight-gradient sums to `acc` (row-major 3×3).
fn weight_grad_plane(x: &[f32], g: &[f32], h: usize, w: usize, acc: &mut [f64; 9]) {
    for i in 0..h {
        let gr = &g[i * w..(i + 1) * w];
        for p in 0..3 {
            let Some(r) = (i + p).checked_sub(1).filter(|&r| r < h) else { continue };
            let xr = &x[r * w..(r + 1) * w];
            // q = 0: x[j−1] with g[j], j ≥ 1; q = 1: x[j] with g[j]; q = 2: x[j+1] with g[j].
            if w > 1 {
                acc[3 * p] += f64::from(dot(&gr[1..], &xr[..w - 1]));
                acc[3 * p + 2] += f64::from(dot(&gr[..w - 1], &xr[1..]));
            }
            acc[3 * p + 1] += f64::from(dot(gr, xr));
        }
    }
}

/// A dot product in eight lanes (which the compiler keeps in one vector register).
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            lanes[l] += x[l] * y[l];
        }
    }
    lanes.iter().sum::<f32>() + tail
}

// ------------------------------------------------------------------------------ autodiff

impl<B: Backend + DepthwiseOps, C: CheckpointStrategy> DepthwiseOps for Autodiff<B, C> {
    fn depthwise3x3(x: FloatTensor<Self>, weight: FloatTensor<Self>) -> FloatTensor<Self> {
        #[derive(Debug)]
        struct Depthwise3x3;

        impl<B: Backend + DepthwiseOps> Backward<B, 2> for Depthwise3x3 {
            type State = (NodeId, NodeId);

            fn backward(self, ops: Ops<Self::State, 2>, grads: &mut Gradients, checkpointer: &mut Checkpointer) {
                let [node_x, node_weight] = ops.parents;
                let grad = grads.consume::<B>(&ops.node);
                let (x_state, weight_state) = ops.state;
                let x = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(x_state);
                let weight = checkpointer.retrieve_node_output::<B::FloatTensorPrimitive>(weight_state);
                if let Some(node) = node_weight {
                    grads.register::<B>(node.id, B::depthwise3x3_weight_grad(x, grad.clone()));
                }
                if let Some(node) = node_x {
                    let flipped = B::float_flip(weight, &[2, 3]);
                    grads.register::<B>(node.id, B::depthwise3x3(grad, flipped));
                }
            }
        }

        match Depthwise3x3.prepare::<C>([x.node(), weight.node()]).compute_bound().stateful() {
            OpsKind::Tracked(mut prep) => {
                let x_state = prep.checkpoint(&x);
                let weight_state = prep.checkpoint(&weight);
                prep.finish((x_state, weight_state), B::depthwise3x3(x.into_primitive(), weight.into_primitive()))
            }
            OpsKind::UnTracked(prep) => prep.finish(B::depthwise3x3(x.into_primitive(), weight.into_primitive())),
        }
    }

    fn depthwise3x3_weight_grad(x: FloatTensor<Self>, grad: FloatTensor<Self>) -> FloatTensor<Self> {
        // Only the backward pass above calls this, on the inner backend; a second derivative
        // through it is not needed for training.
        FloatTensor::<Self>::new(B::depthwise3x3_weight_grad(x.into_primitive(), grad.into_primitive()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::conv::Conv2dConfig;
    use burn::tensor::{Device, Distribution};

    fn conv(c: usize, device: &Device) -> Conv2d {
        Conv2dConfig::new([c, c], [3, 3])
            .with_groups(c)
            .with_padding(PaddingConfig2d::Same)
            .with_bias(false)
            .init(device)
    }

    fn max_abs_diff(a: Tensor<4>, b: Tensor<4>) -> f32 {
        (a - b).abs().max().into_scalar::<f32>()
    }

    #[test]
    fn forward_equals_burns_grouped_convolution() {
        let dev = Device::flex();
        for [b, c, h, w] in [[2, 3, 7, 5], [1, 4, 1, 6], [3, 2, 6, 1], [2, 5, 250, 64]] {
            let m = conv(c, &dev);
            let x = Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &dev);
            assert!(fits(&m, &x), "a D-Conv's depthwise convolution on flex takes the kernels here");
            let d = max_abs_diff(kernels(x.clone(), m.weight.val()), m.forward(x));
            assert!(d < 1e-5, "{b}×{c}×{h}×{w}: {d}");
        }
    }

    #[test]
    fn gradients_equal_burns_autodiff_of_the_grouped_convolution() {
        let dev = Device::flex().autodiff();
        for [b, c, h, w] in [[2, 3, 9, 7], [1, 2, 1, 4], [4, 6, 50, 16]] {
            let m = conv(c, &dev);
            let x = Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &dev).require_grad();
            let target = Tensor::<4>::random([b, c, h, w], Distribution::Normal(0.0, 1.0), &dev);
            let loss = |y: Tensor<4>| (y * target.clone()).sum();
            assert!(fits(&m, &x));
            let ours = loss(kernels(x.clone(), m.weight.val())).backward();
            let theirs = loss(m.forward(x.clone())).backward();
            let (gx, gx_ref) = (x.grad(&ours).unwrap(), x.grad(&theirs).unwrap());
            let (gw, gw_ref) = (m.weight.val().grad(&ours).unwrap(), m.weight.val().grad(&theirs).unwrap());
            let scale = gw_ref.clone().abs().max().into_scalar::<f32>().max(1.0);
            assert!(max_abs_diff(gx, gx_ref) < 1e-4, "{b}×{c}×{h}×{w}: input gradient");
            assert!(max_abs_diff(gw, gw_ref) < 1e-4 * scale, "{b}×{c}×{h}×{w}: weight gradient");
        }
    }

    #[test]
    fn other_convolutions_keep_burns_path() {
        let dev = Device::flex();
        let x = Tensor::<4>::zeros([1, 4, 5, 5], &dev);
        assert!(!fits(&Conv2dConfig::new([4, 4], [3, 3]).with_padding(PaddingConfig2d::Same).init(&dev), &x));
        assert!(
            !fits(&Conv2dConfig::new([4, 4], [3, 3]).with_groups(4).with_padding(PaddingConfig2d::Same).init(&dev), &x),
            "with a bias"
        );
        assert!(!fits(&Conv2dConfig::new([4, 4], [3, 3]).with_groups(4).with_bias(false).init(&dev), &x), "no padding");
        assert!(fits(&conv(4, &dev), &x));
    }

    #[test]
    fn a_known_kernel_gives_the_known_answer() {
        // A single 1 at (1, 1) with a kernel whose taps are 1…9: the output around it is
        // the kernel flipped (a correlation), zero elsewhere.
        let dev = Device::flex();
        let mut m = conv(1, &dev);
        let k: Vec<f32> = (1..=9).map(|v| v as f32).collect();
        m.weight = burn::module::Param::from_tensor(Tensor::<4>::from_data(TensorData::new(k, [1, 1, 3, 3]), &dev));
        let mut x = vec![0.0f32; 16];
        x[4 + 1] = 1.0;
        let y: Vec<f32> = kernels(Tensor::<4>::from_data(TensorData::new(x, [1, 1, 4, 4]), &dev), m.weight.val())
            .into_data()
            .try_to_vec()
            .unwrap();
        #[rustfmt::skip]
        let want = [9.0, 8.0, 7.0, 0.0,
                    6.0, 5.0, 4.0, 0.0,
                    3.0, 2.0, 1.0, 0.0,
                    0.0, 0.0, 0.0, 0.0];
        assert_eq!(y, want);
    }
}

//! The inference path on the CPU (natively and in wasm): a network loaded for inference is
//! compiled once into a plan of fused layers on plain `f32` buffers, and windows run through
//! the plan instead of through burn's tensor operations.
//!
//! Why not burn flex: a D-Conv block there is a depthwise pass, a matrix product, a bias, a
//! ReLU and, per Trinity module, a concatenation and a skip addition — each a separate pass
//! over memory with its own allocation, and the batch norm folded anew at every call. Here
//! (`docs/MODEL.md` "The inference path"):
//! - batch norm is folded into the weights and bias of the convolution before it once, when
//!   the plan is built;
//! - a convolution runs per tile of time rows: its spatial part (depthwise 3×3, or the im2col
//!   rows of a full 3×3) goes into a small per-thread scratch that stays in cache, and one
//!   register-blocked matrix product ([`kernels::gemm`]) with bias, ReLU and store-or-add in
//!   its epilogue writes the tile's outputs;
//! - a Trinity module's branches write (add) into their channel slice of the module's output,
//!   which starts as the skip path: no concatenation, no separate addition;
//! - the head works on feature-major sequences, so a GRU layer's input products for every
//!   step and both directions are one matrix product ([`head`]).
//!
//! Tiles (and, for small planes, blocks of output channels) run in parallel with rayon in the
//! native build (`cli`); the browser runs them in turn. Outputs equal burn's forward pass to
//! rounding (`tests`: random networks with trained-looking batch norms, and the shipped model).

mod head;
pub mod kernels;

use std::cell::RefCell;

use burn::nn::conv::Conv2d;
use burn::nn::pool::MaxPool2d;
use burn::nn::{BatchNorm, PaddingConfig2d};
use burn::tensor::Tensor;

use self::head::HeadPlan;
use self::kernels::{Epilogue, Kernel, Packed, Rhs, MR, NR};
use super::crnn::Crnn;
use super::dconv::DConv;
use super::trinity::{Trinity, TrinityNet};
use super::BiseldNet;
use crate::features::btff::{N_BANDS, N_CHANNELS};

/// A network compiled for inference ([`InferNet::new`]).
#[derive(Debug, Clone)]
pub struct InferNet {
    /// The first layer (Trinity's input D-Conv; none for the CRNN).
    stem: Option<Conv>,
    stages: Vec<Stage>,
    head: HeadPlan,
}

/// A Trinity module or a CRNN block, then its max pool.
#[derive(Debug, Clone)]
struct Stage {
    body: Body,
    /// `[time, frequency]` pool (non-overlapping, floor), when the stage has one.
    pool: Option<[usize; 2]>,
}

#[derive(Debug, Clone)]
enum Body {
    /// Output = skip (identity or projection) + the branches, each a chain of D-Convs whose
    /// last one adds into its channel slice of the output.
    Trinity { channels: usize, skip: Option<Conv>, branches: Vec<Vec<Conv>> },
    /// Two 3×3 convolutions (the second with the folded batch norm and ReLU).
    Crnn { conv1: Conv, conv2: Conv },
}

/// How a convolution's input becomes the right-hand side of its matrix product.
#[derive(Debug, Clone)]
enum Spatial {
    /// A 1×1 convolution: the input planes themselves.
    Pointwise,
    /// A depthwise 3×3 (zero padding 1) with these nine weights per input channel first.
    Depthwise(Vec<f32>),
    /// A full 3×3 (zero padding 1): the im2col rows.
    Full3x3,
}

/// One convolution with its folded batch norm: `act(bias + W · spatial(x))`.
#[derive(Debug, Clone)]
struct Conv {
    cin: usize,
    cout: usize,
    spatial: Spatial,
    w: Packed,
    bias: Vec<f32>,
    relu: bool,
}

impl InferNet {
    /// Compiles `net` (its weights read once). An error names what the plan does not cover
    /// (a layer shape no preset has); the caller then keeps burn's forward pass.
    pub fn new(net: &BiseldNet) -> Result<Self, String> {
        match net {
            BiseldNet::Trinity(n) => Self::trinity(n),
            BiseldNet::Crnn(n) => Self::crnn(n),
        }
    }

    fn trinity(net: &TrinityNet) -> Result<Self, String> {
        let stem = Some(Conv::dconv(&net.stem)?);
        let stages = net
            .modules
            .iter()
            .zip(&net.pools)
            .map(|(m, pool)| Ok(Stage { body: Body::trinity(m)?, pool: pool.as_ref().map(pool_size).transpose()? }))
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Self { stem, stages, head: HeadPlan::new(&net.head)? })
    }

    fn crnn(net: &Crnn) -> Result<Self, String> {
        let stages = net
            .blocks
            .iter()
            .map(|b| {
                let conv1 = Conv::full(&b.conv1, None, false)?;
                let conv2 = Conv::full(&b.conv2, Some(&b.norm), true)?;
                Ok(Stage { body: Body::Crnn { conv1, conv2 }, pool: Some(pool_size(&b.pool)?) })
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Self { stem: None, stages, head: HeadPlan::new(&net.head)? })
    }

    /// Runs `n` standardized windows `[n, 8, W, 64]` (flat) → `[n, W/5, 36]` (flat), as
    /// `BiseldNet::forward` does. `W` must be a multiple of the time pools' product.
    pub fn forward(&self, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
        let per = n.max(1) * N_CHANNELS * N_BANDS;
        if n == 0 || batch.is_empty() || !batch.len().is_multiple_of(per) {
            return Err(format!("a batch of {} values is not {n} windows of [8, W, 64]", batch.len()));
        }
        if let Some(v) = batch.iter().find(|v| !v.is_finite()) {
            return Err(format!("the network's input holds a non-finite value ({v}): the features are damaged"));
        }
        let w = batch.len() / per;
        // Several windows: one per thread at a time, each on its own (no synchronisation
        // inside a window); one window: its layers split across the threads.
        let windows: Vec<&[f32]> = batch.chunks_exact(batch.len() / n).collect();
        let outs = map_windows(&windows, |x, par| self.window(x, w, par));
        let mut out = Vec::with_capacity(outs.iter().map(|o| o.as_ref().map_or(0, Vec::len)).sum());
        for o in outs {
            out.extend(o?);
        }
        if let Some(v) = out.iter().find(|v| !v.is_finite()) {
            return Err(format!("the network produced a non-finite output ({v}): the input is damaged"));
        }
        Ok(out)
    }

    /// One window `[8][w][64]` → `[w'][36]`; `par`: split its layers across the threads.
    fn window(&self, x: &[f32], w: usize, par: bool) -> Result<Vec<f32>, String> {
        let (mut t, mut f) = (w, N_BANDS);
        let need = self.buffer_len(t, f);
        let mut work = Work::take(need);
        let [cur, out, a, b] = &mut work.bufs;
        let mut c = N_CHANNELS;
        cur[..x.len()].copy_from_slice(x);
        if let Some(stem) = &self.stem {
            stem.forward(&cur[..c * t * f], [t, f], out, false, par);
            std::mem::swap(cur, out);
            c = stem.cout;
        }
        for stage in &self.stages {
            c = stage.body.forward(&cur[..c * t * f], [t, f], out, [&mut *a, &mut *b], par);
            match stage.pool {
                Some([pt, pf]) => {
                    let (nt, nf) = (t / pt, f / pf);
                    if nt == 0 || nf == 0 {
                        return Err(format!("a window of {w} frames is too short for the network's pools"));
                    }
                    max_pool(&out[..c * t * f], [t, f], [pt, pf], &mut cur[..c * nt * nf]);
                    (t, f) = (nt, nf);
                }
                None => std::mem::swap(cur, out),
            }
        }
        // [C][T'][F'] → feature-major [C·F'][T'] (feature c·F' + f, as the reshape of
        // `TrinityNet::forward_hooked`).
        if c * f != self.head.inputs() {
            return Err(format!(
                "the network's last stage gives {} features per step, its head takes {}",
                c * f,
                self.head.inputs()
            ));
        }
        let mut seq = vec![0.0; c * f * t];
        for (ch, plane) in cur[..c * t * f].chunks_exact(t * f).enumerate() {
            for (tt, row) in plane.chunks_exact(f).enumerate() {
                for (ff, v) in row.iter().enumerate() {
                    seq[(ch * f + ff) * t + tt] = *v;
                }
            }
        }
        work.give_back();
        Ok(self.head.forward(seq, t, par))
    }

    /// The largest activation (channels × pixels) of a window of `t` frames: each work
    /// buffer's length.
    fn buffer_len(&self, mut t: usize, mut f: usize) -> usize {
        let mut most = N_CHANNELS * t * f;
        if let Some(s) = &self.stem {
            most = most.max(s.cout * t * f);
        }
        for stage in &self.stages {
            most = most.max(stage.body.widest() * t * f);
            if let Some([pt, pf]) = stage.pool {
                (t, f) = (t / pt.max(1), f / pf.max(1));
            }
        }
        most
    }
}

impl Body {
    fn trinity(m: &Trinity) -> Result<Self, String> {
        let skip = m.skip.as_ref().map(|p| Conv::pointwise(&p.conv, &p.norm)).transpose()?;
        let chain = |c: &[DConv]| c.iter().map(Conv::dconv).collect::<Result<Vec<_>, String>>();
        let branches = vec![chain(std::slice::from_ref(&m.branch1))?, chain(&m.branch2)?, chain(&m.branch3)?];
        let channels = branches.iter().filter_map(|b| b.last()).map(|c| c.cout).sum();
        if let Some(s) = &skip {
            if s.cout != channels {
                return Err(format!("a skip projection to {} channels for {channels}", s.cout));
            }
        }
        Ok(Body::Trinity { channels, skip, branches })
    }

    /// The widest activation inside the stage, in channels.
    fn widest(&self) -> usize {
        match self {
            Body::Trinity { channels, branches, .. } => {
                branches.iter().flatten().map(|c| c.cout.max(c.cin)).max().unwrap_or(0).max(*channels)
            }
            Body::Crnn { conv1, conv2 } => conv1.cout.max(conv2.cout).max(conv1.cin),
        }
    }

    /// `x` `[c][t][f]` → `out` `[C][t][f]`; returns `C`. `tmp` are two scratch buffers as
    /// long as `out`.
    fn forward(&self, x: &[f32], tf: [usize; 2], out: &mut [f32], [a, b]: [&mut Vec<f32>; 2], par: bool) -> usize {
        let n = tf[0] * tf[1];
        match self {
            Body::Trinity { channels, skip, branches } => {
                let out = &mut out[..channels * n];
                match skip {
                    Some(p) => p.forward(x, tf, out, false, par),
                    None => out.copy_from_slice(&x[..channels * n]),
                }
                let mut offset = 0;
                for chain in branches {
                    let slice = &mut out[offset * n..];
                    offset += chain.last().map_or(0, |c| c.cout);
                    run_chain(chain, x, tf, slice, [&mut *a, &mut *b], par);
                }
                *channels
            }
            Body::Crnn { conv1, conv2 } => {
                conv1.forward(x, tf, &mut a[..conv1.cout * n], false, par);
                conv2.forward(&a[..conv1.cout * n], tf, &mut out[..conv2.cout * n], false, par);
                conv2.cout
            }
        }
    }
}

/// Runs the D-Convs of one branch: the first reads `x`, each next one the previous one's
/// output (in `a` and `b` by turns), the last adds into `out`.
fn run_chain(chain: &[Conv], x: &[f32], tf: [usize; 2], out: &mut [f32], [a, b]: [&mut Vec<f32>; 2], par: bool) {
    let n = tf[0] * tf[1];
    let mut bufs = [std::mem::take(a), std::mem::take(b)];
    let mut last_out = None;
    for (k, conv) in chain.iter().enumerate() {
        let (lo, hi) = bufs.split_at_mut(1);
        let (dst, src) = if k % 2 == 0 { (&mut lo[0], &hi[0]) } else { (&mut hi[0], &lo[0]) };
        let input: &[f32] = match last_out {
            None => x,
            Some(c) => &src[..c * n],
        };
        if k + 1 == chain.len() {
            conv.forward(input, tf, &mut out[..conv.cout * n], true, par);
        } else {
            conv.forward(input, tf, &mut dst[..conv.cout * n], false, par);
            last_out = Some(conv.cout);
        }
    }
    let [p, q] = bufs;
    (*a, *b) = (p, q);
}

/// Per-thread buffers, kept between windows (a window's activations are a few MB: fresh
/// allocations each time would be page faults each time).
struct Work {
    bufs: [Vec<f32>; 4],
}

thread_local! {
    static WORK: RefCell<Option<Work>> = const { RefCell::new(None) };
    static SCRATCH: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

impl Work {
    /// This thread's buffers (or new ones), each at least `len` long.
    fn take(len: usize) -> Self {
        let mut w = WORK.with(|c| c.borrow_mut().take()).unwrap_or(Work { bufs: Default::default() });
        for b in &mut w.bufs {
            if b.len() < len {
                b.resize(len, 0.0);
            }
        }
        w
    }

    fn give_back(self) {
        WORK.with(|c| *c.borrow_mut() = Some(self));
    }
}

/// Floats of per-tile scratch a tile aims at (the spatial pass's output: 32 KB, L1-sized).
const SCRATCH_FLOATS: usize = 8192;
/// Below this many multiply–adds a layer runs on the calling thread.
const PARALLEL_MACS: usize = 1 << 18;

fn threads() -> usize {
    #[cfg(feature = "cli")]
    {
        rayon::current_num_threads()
    }
    #[cfg(not(feature = "cli"))]
    {
        1
    }
}

/// `f(window, par)` of every window: in parallel (each with `par` false) where threads exist
/// and there are several, else in turn with `par` true.
fn map_windows<R: Send>(windows: &[&[f32]], f: impl Fn(&[f32], bool) -> R + Send + Sync) -> Vec<R> {
    #[cfg(feature = "cli")]
    if windows.len() > 1 && threads() > 1 {
        use rayon::prelude::*;
        return windows.par_iter().map(|x| f(x, false)).collect();
    }
    #[cfg(feature = "cli")]
    if threads() > 1 && rayon::current_thread_index().is_none() {
        // One window from outside the pool: run it on a worker (a scope's body runs there),
        // so that each layer's split joins a thread that is already running instead of
        // waking this one at every layer's end.
        return rayon::scope(|_| windows.iter().map(|x| f(x, true)).collect());
    }
    windows.iter().map(|x| f(x, true)).collect()
}

/// Runs `f` on every task, in parallel where threads exist and `parallel`.
fn run_tasks<T: Send>(tasks: Vec<T>, parallel: bool, f: impl Fn(T) + Send + Sync) {
    #[cfg(feature = "cli")]
    if parallel && tasks.len() > 1 {
        use rayon::prelude::*;
        tasks.into_par_iter().for_each(f);
        return;
    }
    let _ = parallel;
    tasks.into_iter().for_each(f);
}

/// `a` and `b` side by side where threads exist and `par`.
fn join(par: bool, a: impl FnOnce() + Send, b: impl FnOnce() + Send) {
    #[cfg(feature = "cli")]
    if par {
        rayon::join(a, b);
        return;
    }
    let _ = par;
    a();
    b();
}

/// Rows per tile for a plane `[t][f]` whose spatial pass makes `k` rows: the scratch budget,
/// at least two tiles per thread, whole blocks of [`NR`] pixels where rows are narrower.
fn tile_rows(t: usize, f: usize, k: usize, threads: usize) -> usize {
    let budget = (SCRATCH_FLOATS / k.max(1)).max(NR);
    let mut rows = (budget / f.max(1)).max(1);
    if threads > 1 {
        rows = rows.min(t.div_ceil(2 * threads));
    }
    if f < NR && NR.is_multiple_of(f) {
        rows = rows.div_ceil(NR / f) * (NR / f);
    }
    rows.clamp(1, t.max(1))
}

/// One tile's work: rows `rows` of the plane, output rows `r0 ..` of the product.
struct Task<'a> {
    rows: [usize; 2],
    r0: usize,
    outs: Vec<&'a mut [f32]>,
}

impl Conv {
    /// A D-Conv: depthwise 3×3, then the pointwise convolution with its batch norm, ReLU.
    fn dconv(d: &DConv) -> Result<Self, String> {
        let [cin, per_group, kh, kw] = d.depthwise.weight.dims();
        if per_group != 1 || d.depthwise.groups != cin || [kh, kw] != [3, 3] || d.depthwise.bias.is_some() {
            return Err(format!(
                "a depthwise convolution of {:?} in {} groups",
                d.depthwise.weight.dims(),
                d.depthwise.groups
            ));
        }
        check_3x3(&d.depthwise)?;
        let dw = values(d.depthwise.weight.val())?;
        let mut conv = Self::pointwise(&d.pointwise, &d.norm)?;
        if conv.cin != cin {
            return Err(format!("a pointwise convolution from {} channels after a depthwise one of {cin}", conv.cin));
        }
        conv.spatial = Spatial::Depthwise(dw);
        conv.relu = true;
        Ok(conv)
    }

    /// A bias-free 1×1 convolution with its batch norm folded in, no activation.
    fn pointwise(c: &Conv2d, norm: &BatchNorm) -> Result<Self, String> {
        let [cout, cin, kh, kw] = c.weight.dims();
        if [kh, kw] != [1, 1] || c.groups != 1 || c.stride != [1, 1] {
            return Err(format!("a 1×1 convolution of {:?}", c.weight.dims()));
        }
        let (w, bias) = fold(values(c.weight.val())?, c, Some(norm), cout)?;
        Ok(Self { cin, cout, spatial: Spatial::Pointwise, w: Packed::new(&w, cout, cin), bias, relu: false })
    }

    /// A full 3×3 convolution (zero padding 1), with a batch norm folded in when given.
    fn full(c: &Conv2d, norm: Option<&BatchNorm>, relu: bool) -> Result<Self, String> {
        let [cout, cin, kh, kw] = c.weight.dims();
        if [kh, kw] != [3, 3] || c.groups != 1 {
            return Err(format!("a 3×3 convolution of {:?} in {} groups", c.weight.dims(), c.groups));
        }
        check_3x3(c)?;
        let (w, bias) = fold(values(c.weight.val())?, c, norm, cout)?;
        Ok(Self { cin, cout, spatial: Spatial::Full3x3, w: Packed::new(&w, cout, 9 * cin), bias, relu })
    }

    /// Rows of the product's right-hand side per pixel.
    fn k(&self) -> usize {
        match self.spatial {
            Spatial::Full3x3 => 9 * self.cin,
            _ => self.cin,
        }
    }

    /// `x` `[cin][t][f]` → `out` `[cout][t][f]`, written (`add` false) or added to; its
    /// tiles split across the threads when `par` and the layer is large enough.
    fn forward(&self, x: &[f32], [t, f]: [usize; 2], out: &mut [f32], add: bool, par: bool) {
        let n = t * f;
        let macs = n * self.cout * self.k();
        let threads = if par && macs >= PARALLEL_MACS { threads() } else { 1 };
        let rows = tile_rows(t, f, self.k(), threads);
        let tiles = t.div_ceil(rows);
        let mut per_tile: Vec<Vec<&mut [f32]>> = (0..tiles).map(|_| Vec::with_capacity(self.cout)).collect();
        for plane in out[..self.cout * n].chunks_mut(n) {
            for (tile, piece) in per_tile.iter_mut().zip(plane.chunks_mut(rows * f)) {
                tile.push(piece);
            }
        }
        // Few tiles (a small plane): split the output channels too, in whole panels.
        let want = 2 * threads;
        let groups = if tiles < want { want.div_ceil(tiles).min(self.cout.div_ceil(8 * MR)).max(1) } else { 1 };
        let per_group = self.cout.div_ceil(groups).div_ceil(MR) * MR;
        let mut tasks = Vec::with_capacity(tiles * groups);
        for (j, mut outs) in per_tile.into_iter().enumerate() {
            let r = [j * rows, ((j + 1) * rows).min(t)];
            let mut r0 = 0;
            while outs.len() > per_group {
                let rest = outs.split_off(per_group);
                tasks.push(Task { rows: r, r0, outs });
                outs = rest;
                r0 += per_group;
            }
            tasks.push(Task { rows: r, r0, outs });
        }
        run_tasks(tasks, threads > 1, |task| self.tile(x, [t, f], task, add));
    }

    fn tile(&self, x: &[f32], tf: [usize; 2], task: Task<'_>, add: bool) {
        let p = (task.rows[1] - task.rows[0]) * tf[1];
        let need = match self.spatial {
            Spatial::Pointwise => 0,
            _ => self.k() * p,
        };
        SCRATCH.with(|s| {
            let mut s = s.borrow_mut();
            if s.len() < need {
                s.resize(need, 0.0);
            }
            kernels::dispatch(TileJob { conv: self, x, tf, task, add, scratch: &mut s[..need] });
        });
    }
}

struct TileJob<'a, 'b> {
    conv: &'a Conv,
    x: &'a [f32],
    tf: [usize; 2],
    task: Task<'b>,
    add: bool,
    scratch: &'a mut [f32],
}

impl Kernel for TileJob<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        let TileJob { conv, x, tf: [t, f], task: Task { rows, r0, mut outs }, add, scratch } = self;
        let p = (rows[1] - rows[0]) * f;
        let rhs = match &conv.spatial {
            Spatial::Pointwise => Rhs { data: x, stride: t * f, off: rows[0] * f },
            Spatial::Depthwise(w9) => {
                kernels::depthwise_rows::<FMA>(x, [t, f], w9, rows, scratch);
                Rhs { data: scratch, stride: p, off: 0 }
            }
            Spatial::Full3x3 => {
                kernels::im2col_rows(x, [t, f], rows, scratch);
                Rhs { data: scratch, stride: p, off: 0 }
            }
        };
        kernels::gemm::<FMA>(&conv.w, r0, &conv.bias, rhs, p, &mut outs, Epilogue { relu: conv.relu, add });
    }
}

/// Stride 1, dilation 1, zero padding 1 on both axes (burn's `Same` for a 3×3).
fn check_3x3(c: &Conv2d) -> Result<(), String> {
    let padded = matches!(c.padding, PaddingConfig2d::Same | PaddingConfig2d::Explicit(1, 1, 1, 1));
    if c.stride != [1, 1] || c.dilation != [1, 1] || !padded {
        return Err(format!(
            "a 3×3 convolution with stride {:?}, dilation {:?}, padding {:?}",
            c.stride, c.dilation, c.padding
        ));
    }
    Ok(())
}

/// `w` (`[cout × k]`) and the convolution's bias with `norm` folded in: per output channel
/// `s = γ/√(σ² + ε)`, `w·s`, `(b − μ)·s + β`.
fn fold(mut w: Vec<f32>, c: &Conv2d, norm: Option<&BatchNorm>, cout: usize) -> Result<(Vec<f32>, Vec<f32>), String> {
    let mut bias = match &c.bias {
        Some(b) => values(b.val())?,
        None => vec![0.0; cout],
    };
    if let Some(norm) = norm {
        let (gamma, beta) = (values(norm.gamma.val())?, values(norm.beta.val())?);
        let (mean, var) = (values(norm.running_mean.value())?, values(norm.running_var.value())?);
        if [gamma.len(), beta.len(), mean.len(), var.len()] != [cout; 4] {
            return Err(format!("a batch norm of {} channels after a convolution to {cout}", gamma.len()));
        }
        let k = w.len() / cout;
        for o in 0..cout {
            let s = (gamma[o] as f64 / (var[o] as f64 + norm.epsilon).sqrt()) as f32;
            for v in &mut w[o * k..(o + 1) * k] {
                *v *= s;
            }
            bias[o] = (bias[o] - mean[o]) * s + beta[o];
        }
    }
    Ok((w, bias))
}

fn pool_size(p: &MaxPool2d) -> Result<[usize; 2], String> {
    let tiles = p.stride == p.kernel_size && p.dilation == [1, 1] && matches!(p.padding, PaddingConfig2d::Valid);
    if !tiles || p.kernel_size.contains(&0) {
        return Err(format!("a max pool of {:?} with stride {:?}", p.kernel_size, p.stride));
    }
    Ok(p.kernel_size)
}

/// Max over non-overlapping `[pt, pf]` blocks of every plane of `x` (`[c][t][f]`) into `out`
/// (`[c][t/pt][f/pf]`, remainders dropped as `MaxPool2d` drops them): the maximum over the
/// block's rows first (elementwise, vectorized), then over each run of `pf` columns, with
/// [`kernels::larger`] (a select; the input was checked finite).
fn max_pool(x: &[f32], [t, f]: [usize; 2], [pt, pf]: [usize; 2], out: &mut [f32]) {
    let (nt, nf) = (t / pt, f / pf);
    let mut rows = vec![0.0f32; f];
    for (plane, dst) in x.chunks_exact(t * f).zip(out.chunks_exact_mut(nt * nf)) {
        for (i, row) in dst.chunks_exact_mut(nf).enumerate() {
            rows.copy_from_slice(&plane[i * pt * f..(i * pt + 1) * f]);
            for r in i * pt + 1..(i + 1) * pt {
                for (m, &v) in rows.iter_mut().zip(&plane[r * f..(r + 1) * f]) {
                    *m = kernels::larger(*m, v);
                }
            }
            for (o, block) in row.iter_mut().zip(rows.chunks_exact(pf)) {
                *o = block.iter().fold(f32::NEG_INFINITY, |m, &v| kernels::larger(m, v));
            }
        }
    }
}

/// A tensor's values as `f32`.
fn values<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, String> {
    t.into_data().try_into_vec_as::<f32>().map_err(|e| format!("cannot read a weight: {e:?}"))
}

#[cfg(test)]
mod tests;

//! The recurrent and dense head on the inference path: BiGRU layers (burn's GRU with the
//! reset gate applied after the hidden product, gates update | reset | new) and the FC
//! layers, on feature-major sequences `[D][T']` so that every input product is one packed
//! matrix product over all time steps.
//!
//! Per layer: `G = W_in · X + b_in` for the six gates of both directions at once (one
//! [`gemm`](super::kernels::gemm)); then per direction the recurrence
//! `z = σ(G_z + U_z h + c_z)`, `r = σ(G_r + U_r h + c_r)`, `n = tanh(G_n + r ⊙ (U_n h + c_n))`,
//! `h ← (1 − z) ⊙ n + z ⊙ h`, with `U h` as `H` rows of `U` (burn's `[in, out]` layout)
//! scaled and summed — contiguous, vectorized. The two directions run side by side.

use super::kernels::{self, Epilogue, Kernel, Packed, Rhs};
use super::{join, values};
use burn::nn::activation::Activation;
use burn::nn::gru::{BiGru, Gru};
use burn::nn::Linear;

/// One BiGRU layer.
#[derive(Debug, Clone)]
pub struct GruLayer {
    hidden: usize,
    /// `[6H × D]`: forward z, r, n, then reverse z, r, n.
    input: Packed,
    input_bias: Vec<f32>,
    /// Per direction `[H][3H]` (row k: what `h[k]` adds to the z, r, n gates) and its bias.
    recurrent: [(Vec<f32>, Vec<f32>); 2],
}

/// A dense layer `[out × in]`.
#[derive(Debug, Clone)]
pub struct Dense {
    w: Packed,
    bias: Vec<f32>,
    relu: bool,
}

/// The head: BiGRU layers, hidden FC layers with ReLU, the output layer with tanh.
#[derive(Debug, Clone)]
pub struct HeadPlan {
    grus: Vec<GruLayer>,
    dense: Vec<Dense>,
    pub outputs: usize,
}

impl HeadPlan {
    pub fn new(head: &crate::model::trinity::Head) -> Result<Self, String> {
        let grus = head.grus.iter().map(GruLayer::new).collect::<Result<Vec<_>, _>>()?;
        let mut dense = head.fcs.iter().map(|l| Dense::new(l, true)).collect::<Result<Vec<_>, _>>()?;
        let out = Dense::new(&head.out, false)?;
        let outputs = out.w.rows;
        dense.push(out);
        Ok(Self { grus, dense, outputs })
    }

    /// Input width the first layer expects.
    pub fn inputs(&self) -> usize {
        self.grus.first().map_or_else(|| self.dense[0].w.k, |g| g.input.k)
    }

    /// `x` `[D][T']` (feature-major) → `[T'][outputs]` (time-major, tanh applied).
    /// `par`: the two directions of each GRU layer side by side.
    pub fn forward(&self, x: Vec<f32>, steps: usize, par: bool) -> Vec<f32> {
        let mut h = x;
        for g in &self.grus {
            h = g.forward(&h, steps, par);
        }
        for d in &self.dense {
            let mut out = vec![0.0; d.w.rows * steps];
            product(&d.w, &d.bias, &h, steps, &mut out, d.relu);
            h = out;
        }
        let mut y = vec![0.0; steps * self.outputs];
        for (o, row) in h.chunks_exact(steps).enumerate() {
            for (t, v) in row.iter().enumerate() {
                y[t * self.outputs + o] = kernels::tanh::<false>(*v);
            }
        }
        y
    }
}

/// `out [rows][steps] = act(bias + W · x)`, `x` `[k][steps]`.
fn product(w: &Packed, bias: &[f32], x: &[f32], steps: usize, out: &mut [f32], relu: bool) {
    struct Job<'a> {
        w: &'a Packed,
        bias: &'a [f32],
        x: &'a [f32],
        steps: usize,
        outs: Vec<&'a mut [f32]>,
        relu: bool,
    }
    impl Kernel for Job<'_> {
        type Output = ();
        #[inline(always)]
        fn run<const FMA: bool>(mut self) {
            let rhs = Rhs { data: self.x, stride: self.steps, off: 0 };
            kernels::gemm::<FMA>(
                self.w,
                0,
                self.bias,
                rhs,
                self.steps,
                &mut self.outs,
                Epilogue { relu: self.relu, add: false },
            );
        }
    }
    let outs: Vec<&mut [f32]> = out.chunks_mut(steps).collect();
    kernels::dispatch(Job { w, bias, x, steps, outs, relu });
}

/// A linear layer's weight (`[din, dout]`, burn's layout), bias and `[din, dout]`.
struct LinearParts(Vec<f32>, Vec<f32>, [usize; 2]);

fn linear_parts(l: &Linear) -> Result<LinearParts, String> {
    let [din, dout] = l.weight.dims();
    let w = values(l.weight.val())?;
    let b = match &l.bias {
        Some(b) => values(b.val())?,
        None => vec![0.0; dout],
    };
    Ok(LinearParts(w, b, [din, dout]))
}

/// `[din, dout]` (burn's layout) → `[dout × din]` row-major.
fn transposed(w: &[f32], [din, dout]: [usize; 2]) -> Vec<f32> {
    let mut t = vec![0.0; w.len()];
    for i in 0..din {
        for o in 0..dout {
            t[o * din + i] = w[i * dout + o];
        }
    }
    t
}

impl Dense {
    fn new(l: &Linear, relu: bool) -> Result<Self, String> {
        let LinearParts(w, bias, [din, dout]) = linear_parts(l)?;
        Ok(Self { w: Packed::new(&transposed(&w, [din, dout]), dout, din), bias, relu })
    }
}

impl GruLayer {
    fn new(g: &BiGru) -> Result<Self, String> {
        let hidden = g.d_hidden;
        let mut input_rows = Vec::new();
        let mut input_bias = Vec::new();
        let mut recurrent = Vec::new();
        let mut din = 0;
        for dir in [&g.forward, &g.reverse] {
            check(dir)?;
            let mut u = vec![0.0; hidden * 3 * hidden];
            let mut c = Vec::with_capacity(3 * hidden);
            for (gate, ctl) in [&dir.update_gate, &dir.reset_gate, &dir.new_gate].into_iter().enumerate() {
                let LinearParts(w, b, dims) = linear_parts(&ctl.input_transform)?;
                din = dims[0];
                input_rows.extend(transposed(&w, dims));
                input_bias.extend(b);
                let LinearParts(wh, bh, [hin, hout]) = linear_parts(&ctl.hidden_transform)?;
                if [hin, hout] != [hidden, hidden] || dims[1] != hidden {
                    return Err(format!("a GRU gate of {dims:?} / {:?} for {hidden} hidden units", [hin, hout]));
                }
                for k in 0..hidden {
                    u[k * 3 * hidden + gate * hidden..k * 3 * hidden + (gate + 1) * hidden]
                        .copy_from_slice(&wh[k * hidden..(k + 1) * hidden]);
                }
                c.extend(bh);
            }
            recurrent.push((u, c));
        }
        let [fwd, rev]: [(Vec<f32>, Vec<f32>); 2] =
            recurrent.try_into().map_err(|_| "a BiGRU without two directions".to_string())?;
        Ok(Self { hidden, input: Packed::new(&input_rows, 6 * hidden, din), input_bias, recurrent: [fwd, rev] })
    }

    /// `x` `[D][T']` → `[2H][T']` (forward direction's states, then the reverse's).
    fn forward(&self, x: &[f32], steps: usize, par: bool) -> Vec<f32> {
        let h = self.hidden;
        let mut gates = vec![0.0; 6 * h * steps];
        product(&self.input, &self.input_bias, x, steps, &mut gates, false);
        // Time-major, so that each step reads its gates contiguously: [T'][6H].
        let mut by_step = vec![0.0; 6 * h * steps];
        for (g, row) in gates.chunks_exact(steps).enumerate() {
            for (t, v) in row.iter().enumerate() {
                by_step[t * 6 * h + g] = *v;
            }
        }
        let (mut sf, mut sr) = (vec![0.0; h * steps], vec![0.0; h * steps]);
        let (gates, w) = (&by_step, 6 * h);
        join(
            par,
            || {
                kernels::dispatch(Recur {
                    u: &self.recurrent[0],
                    gates,
                    stride: w,
                    offset: 0,
                    h,
                    steps,
                    reverse: false,
                    out: &mut sf,
                })
            },
            || {
                kernels::dispatch(Recur {
                    u: &self.recurrent[1],
                    gates,
                    stride: w,
                    offset: 3 * h,
                    h,
                    steps,
                    reverse: true,
                    out: &mut sr,
                })
            },
        );
        // [T'][H] per direction → feature-major [2H][T'].
        let mut out = vec![0.0; 2 * h * steps];
        for (d, states) in [sf, sr].iter().enumerate() {
            for (t, row) in states.chunks_exact(h).enumerate() {
                for (j, v) in row.iter().enumerate() {
                    out[(d * h + j) * steps + t] = *v;
                }
            }
        }
        out
    }
}

/// burn's GRU as this head computes it: sigmoid gates, tanh candidate, reset after the
/// hidden product, no clipping.
fn check(g: &Gru) -> Result<(), String> {
    let activations =
        matches!(g.gate_activation, Activation::Sigmoid(_)) && matches!(g.hidden_activation, Activation::Tanh(_));
    if !g.reset_after || g.clip.is_some() || !activations {
        return Err("a GRU other than sigmoid/tanh with the reset gate after the product and no clip".into());
    }
    Ok(())
}

/// One direction's recurrence: step `t`'s z, r, n input gates at
/// `gates[t·stride + offset ..][..3H]`, its state into `out[t·H ..][..H]`.
struct Recur<'a> {
    u: &'a (Vec<f32>, Vec<f32>),
    gates: &'a [f32],
    stride: usize,
    offset: usize,
    h: usize,
    steps: usize,
    reverse: bool,
    out: &'a mut [f32],
}

impl Kernel for Recur<'_> {
    type Output = ();
    #[inline(always)]
    fn run<const FMA: bool>(self) {
        let (h, steps) = (self.h, self.steps);
        let (u, c) = self.u;
        let mut state = vec![0.0f32; h];
        let mut uh = vec![0.0f32; 3 * h];
        for s in 0..steps {
            let t = if self.reverse { steps - 1 - s } else { s };
            recurrent_product::<FMA>(u, c, &state, &mut uh);
            let g = &self.gates[t * self.stride + self.offset..][..3 * h];
            let (gz, rest) = g.split_at(h);
            let (gr, gn) = rest.split_at(h);
            let (uz, rest) = uh.split_at(h);
            let (ur, un) = rest.split_at(h);
            for j in 0..h {
                let z = kernels::sigmoid::<FMA>(gz[j] + uz[j]);
                let r = kernels::sigmoid::<FMA>(gr[j] + ur[j]);
                let n = kernels::tanh::<FMA>(gn[j] + r * un[j]);
                state[j] = (1.0 - z) * n + z * state[j];
            }
            self.out[t * h..(t + 1) * h].copy_from_slice(&state);
        }
    }
}

/// `uh = c + Σ_k state[k] · u[k]` (`u` `[H][3H]` row-major): in blocks of 32 outputs held in
/// registers across the whole sum, the rest one output vector at a time.
#[inline(always)]
fn recurrent_product<const FMA: bool>(u: &[f32], c: &[f32], state: &[f32], uh: &mut [f32]) {
    const B: usize = 32;
    let width = uh.len();
    let mut start = 0;
    while start + B <= width {
        let mut acc = [0.0f32; B];
        acc.copy_from_slice(&c[start..start + B]);
        for (&hk, row) in state.iter().zip(u.chunks_exact(width)) {
            let mut w = [0.0f32; B];
            w.copy_from_slice(&row[start..start + B]);
            for (a, &wv) in acc.iter_mut().zip(&w) {
                *a = kernels::madd::<FMA>(hk, wv, *a);
            }
        }
        uh[start..start + B].copy_from_slice(&acc);
        start += B;
    }
    if start < width {
        uh[start..].copy_from_slice(&c[start..]);
        for (&hk, row) in state.iter().zip(u.chunks_exact(width)) {
            for (a, &wv) in uh[start..].iter_mut().zip(&row[start..]) {
                *a = kernels::madd::<FMA>(hk, wv, *a);
            }
        }
    }
}

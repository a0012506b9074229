//! The Trinity module (thesis §5.3.4, Fig. 5.9(b), docs/CONVENTIONS.md §7) and BiSELDnet-v4.
//!
//! A Trinity module with `C` output channels splits them as `n1 = n2 = ⌊C/3⌋`,
//! `n3 = C − n1 − n2`. Branch 1: D-Conv(n1) (receptive field 3×3). Branch 2:
//! D-Conv(⌊n2/2⌋) → D-Conv(n2) (5×5). Branch 3: D-Conv(⌊n3/4⌋) → D-Conv(⌊n3/2⌋) →
//! D-Conv(n3) (7×7). Every branch reads the module input. The channel concatenation of the
//! three is the **pivot** (for VAM); the module's output is pivot + skip, the skip being the
//! identity or, when the channel count changes, a 1×1 convolution + batch norm.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::gru::{BiGru, BiGruConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, Dropout, DropoutConfig, Linear, LinearConfig};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use super::config::{TrinityNetConfig, TRINITY_FREQ_POOL, TRINITY_TIME_POOL};
use super::dconv::{DConv, DConvConfig};
use crate::features::btff::N_CHANNELS;
use crate::pipeline::accdoa::N_OUTPUTS;

/// One Trinity module.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrinityConfig {
    pub channels_in: usize,
    pub channels_out: usize,
}

impl TrinityConfig {
    pub fn new(channels_in: usize, channels_out: usize) -> Self {
        Self { channels_in, channels_out }
    }

    /// `(n1, n2, n3)`.
    pub fn split(&self) -> (usize, usize, usize) {
        let c = self.channels_out;
        (c / 3, c / 3, c - 2 * (c / 3))
    }

    /// Output channels of the six D-Convs in branch order: the thesis's count of 3×3
    /// kernels (C = 64 → 21 + 10 + 21 + 5 + 11 + 22 = 90).
    pub fn kernel_counts(&self) -> [usize; 6] {
        let (n1, n2, n3) = self.split();
        [n1, n2 / 2, n2, n3 / 4, n3 / 2, n3]
    }

    pub fn init(&self, device: &Device) -> Trinity {
        let i = self.channels_in;
        let [a, b1, b2, c1, c2, c3] = self.kernel_counts();
        Trinity {
            branch1: DConvConfig::new(i, a).init(device),
            branch2: vec![DConvConfig::new(i, b1).init(device), DConvConfig::new(b1, b2).init(device)],
            branch3: vec![
                DConvConfig::new(i, c1).init(device),
                DConvConfig::new(c1, c2).init(device),
                DConvConfig::new(c2, c3).init(device),
            ],
            skip: (i != self.channels_out).then(|| Projection {
                conv: Conv2dConfig::new([i, self.channels_out], [1, 1]).with_bias(false).init(device),
                norm: BatchNormConfig::new(self.channels_out).init(device),
            }),
        }
    }
}

/// The 1×1 convolution + batch norm of a skip path that changes the channel count.
#[derive(Module, Debug)]
pub struct Projection {
    pub conv: Conv2d,
    pub norm: BatchNorm,
}

#[derive(Module, Debug)]
pub struct Trinity {
    pub branch1: DConv,
    pub branch2: Vec<DConv>,
    pub branch3: Vec<DConv>,
    pub skip: Option<Projection>,
}

impl Trinity {
    /// `[B, C_in, T, F]` → (output, pivot), both `[B, C_out, T, F]`.
    pub fn forward_pivot(&self, x: Tensor<4>) -> (Tensor<4>, Tensor<4>) {
        let mut kept = None;
        let out = self.forward_hooked(x, |p| {
            kept = Some(p.clone());
            p
        });
        // The hook runs exactly once per forward.
        (out, kept.expect("the pivot hook ran"))
    }

    /// `[B, C_in, T, F]` → `[B, C_out, T, F]`, with the pivot replaced by `hook(pivot)` before
    /// the skip path is added (VAM takes the gradient there; a test perturbs it).
    pub fn forward_hooked(&self, x: Tensor<4>, hook: impl FnOnce(Tensor<4>) -> Tensor<4>) -> Tensor<4> {
        let b1 = self.branch1.forward(x.clone());
        let b2 = self.branch2.iter().fold(x.clone(), |h, m| m.forward(h));
        let b3 = self.branch3.iter().fold(x.clone(), |h, m| m.forward(h));
        let pivot = hook(Tensor::cat(vec![b1, b2, b3], 1));
        let skip = match &self.skip {
            Some(p) => super::dconv::pointwise_norm(&p.conv, &p.norm, x, false),
            None => x,
        };
        pivot + skip
    }

    /// `[B, C_in, T, F]` → `[B, C_out, T, F]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        self.forward_hooked(x, |p| p)
    }
}

/// The recurrent and dense head shared by both networks: BiGRU layers (directions
/// concatenated), hidden FC layers with ReLU, a 36-wide FC layer with tanh.
#[derive(Module, Debug)]
pub struct Head {
    pub grus: Vec<BiGru>,
    pub fcs: Vec<Linear>,
    pub out: Linear,
    pub dropout: Dropout,
}

impl Head {
    pub fn new(d_input: usize, gru: &[usize], fc: &[usize], dropout: f64, device: &Device) -> Self {
        let mut grus = Vec::new();
        let mut d = d_input;
        for &h in gru {
            grus.push(BiGruConfig::new(d, h, true).init(device));
            d = 2 * h;
        }
        let mut fcs = Vec::new();
        for &h in fc {
            fcs.push(LinearConfig::new(d, h).init(device));
            d = h;
        }
        Head {
            grus,
            fcs,
            out: LinearConfig::new(d, N_OUTPUTS).init(device),
            dropout: DropoutConfig::new(dropout).init(),
        }
    }

    /// `[B, T', D]` → `[B, T', 36]` in (−1, 1).
    pub fn forward(&self, x: Tensor<3>) -> Tensor<3> {
        let mut h = x;
        for g in &self.grus {
            h = self.dropout.forward(g.forward(h, None).0);
        }
        for fc in &self.fcs {
            h = self.dropout.forward(relu(fc.forward(h)));
        }
        self.out.forward(h).tanh()
    }
}

/// BiSELDnet-v4.
#[derive(Module, Debug)]
pub struct TrinityNet {
    pub stem: DConv,
    pub modules: Vec<Trinity>,
    pub pools: Vec<Option<MaxPool2d>>,
    pub head: Head,
}

impl TrinityNetConfig {
    pub fn init(&self, device: &Device) -> TrinityNet {
        let mut modules = Vec::new();
        let mut pools = Vec::new();
        let mut c = self.stem;
        for (k, &w) in self.channels.iter().enumerate() {
            modules.push(TrinityConfig::new(c, w).init(device));
            let (pt, pf) = (TRINITY_TIME_POOL[k], TRINITY_FREQ_POOL[k]);
            pools.push((pt * pf > 1).then(|| MaxPool2dConfig::new([pt, pf]).init()));
            c = w;
        }
        TrinityNet {
            stem: DConvConfig::new(N_CHANNELS, self.stem).init(device),
            modules,
            pools,
            head: Head::new(c * self.final_freq_bins(), &self.gru, &self.fc, self.dropout, device),
        }
    }
}

impl TrinityNet {
    /// `[B, 8, T, 64]` (T a multiple of 5) → `[B, T/5, 36]`, and the pivot of Trinity module
    /// `pivot` (1-based) when asked: `[B, C_k, T_k, F_k]` (module 8 of `paper`:
    /// `[B, 512, T/5, 8]`).
    pub fn forward_pivot(&self, x: Tensor<4>, pivot: Option<usize>) -> (Tensor<3>, Option<Tensor<4>>) {
        let mut kept = None;
        let y = self.forward_hooked(x, &mut |k, p| {
            if pivot == Some(k) {
                kept = Some(p.clone());
            }
            p
        });
        (y, kept)
    }

    /// The forward pass with `hook(k, pivot)` (k 1-based) standing in for the pivot of every
    /// Trinity module: the identity hook gives [`forward`](Self::forward).
    pub fn forward_hooked(&self, x: Tensor<4>, hook: &mut dyn FnMut(usize, Tensor<4>) -> Tensor<4>) -> Tensor<3> {
        let mut h = self.stem.forward(x);
        for (k, (m, pool)) in self.modules.iter().zip(&self.pools).enumerate() {
            let out = m.forward_hooked(h, |p| hook(k + 1, p));
            h = match pool {
                Some(pool) => super::max_pool(pool, out),
                None => out,
            };
        }
        let [b, c, t, f] = h.dims();
        // [B, C, T', F] → [B, T', C·F]
        let seq = h.swap_dims(1, 2).reshape([b, t, c * f]);
        self.head.forward(seq)
    }

    pub fn forward(&self, x: Tensor<4>) -> Tensor<3> {
        self.forward_hooked(x, &mut |_, p| p)
    }
}

//! BiSELDnet-v1 (CRNN, thesis §5.3.1): 5 CNN modules (two 3×3 convolutions, one batch norm,
//! ReLU, max pool), 2 BiGRU layers (directions concatenated), FC layers, tanh.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

use super::config::{CrnnConfig, TIME_POOL};
use super::trinity::Head;
use crate::features::btff::{N_BANDS, N_CHANNELS};

#[derive(Module, Debug)]
pub struct CnnBlock {
    pub conv1: Conv2d,
    pub conv2: Conv2d,
    pub norm: BatchNorm,
    pub pool: MaxPool2d,
}

#[derive(Module, Debug)]
pub struct Crnn {
    pub blocks: Vec<CnnBlock>,
    pub head: Head,
}

impl CrnnConfig {
    pub fn init(&self, device: &Device) -> Crnn {
        let f = self.filters;
        let conv = |i: usize| Conv2dConfig::new([i, f], [3, 3]).with_padding(PaddingConfig2d::Same).init(device);
        let blocks = (0..self.modules)
            .map(|k| CnnBlock {
                conv1: conv(if k == 0 { N_CHANNELS } else { f }),
                conv2: conv(f),
                norm: BatchNormConfig::new(f).init(device),
                pool: MaxPool2dConfig::new([if k == 0 { TIME_POOL } else { 1 }, 2]).init(),
            })
            .collect();
        let bins = N_BANDS >> self.modules;
        Crnn { blocks, head: Head::new(f * bins, &self.gru, &self.fc, self.dropout, device) }
    }
}

impl Crnn {
    /// `[B, 8, T, 64]` (T a multiple of 5) → `[B, T/5, 36]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<3> {
        self.forward_hooked(x, &mut |_, p| p)
    }

    /// The forward pass with `hook(k, a)` (k 1-based) standing in for the activation of CNN
    /// block k after its ReLU and before its max pool — the CRNN's VAM pivot (twice the
    /// frequency resolution of the pooled output, which only selects among these values).
    pub fn forward_hooked(&self, x: Tensor<4>, hook: &mut dyn FnMut(usize, Tensor<4>) -> Tensor<4>) -> Tensor<3> {
        let mut h = x;
        for (k, b) in self.blocks.iter().enumerate() {
            let a = hook(k + 1, relu(b.norm.forward(b.conv2.forward(b.conv1.forward(h)))));
            h = super::max_pool(&b.pool, a);
        }
        let [bs, c, t, f] = h.dims();
        self.head.forward(h.swap_dims(1, 2).reshape([bs, t, c * f]))
    }
}

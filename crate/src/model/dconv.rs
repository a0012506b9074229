//! D-Conv (thesis Fig. 5.8(c), SPEC §4): depthwise 3×3 convolution (one kernel per input
//! channel, same padding, no bias) → pointwise 1×1 convolution (no bias: the batch norm's β
//! takes that role) → batch norm → ReLU.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{BatchNorm, BatchNormConfig, PaddingConfig2d};
use burn::tensor::activation::relu;
use burn::tensor::{Device, Tensor};

/// A depthwise separable convolution block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DConvConfig {
    pub channels_in: usize,
    pub channels_out: usize,
}

impl DConvConfig {
    pub fn new(channels_in: usize, channels_out: usize) -> Self {
        Self { channels_in, channels_out }
    }

    pub fn init(&self, device: &Device) -> DConv {
        let (i, o) = (self.channels_in, self.channels_out);
        DConv {
            depthwise: Conv2dConfig::new([i, i], [3, 3])
                .with_groups(i)
                .with_padding(PaddingConfig2d::Same)
                .with_bias(false)
                .init(device),
            pointwise: Conv2dConfig::new([i, o], [1, 1]).with_bias(false).init(device),
            norm: BatchNormConfig::new(o).init(device),
        }
    }
}

#[derive(Module, Debug)]
pub struct DConv {
    pub depthwise: Conv2d,
    pub pointwise: Conv2d,
    pub norm: BatchNorm,
}

impl DConv {
    /// `[B, C_in, T, F]` → `[B, C_out, T, F]`.
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.norm.forward(self.pointwise.forward(self.depthwise.forward(x))))
    }
}

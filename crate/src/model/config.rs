//! Model configurations (serde, stored in the model file). Pure data: no burn types, so the
//! model file's header can be read and checked before any tensor is built.

use serde::{Deserialize, Serialize};

use crate::features::btff::{N_BANDS, N_CHANNELS};
use crate::pipeline::accdoa::N_OUTPUTS;

/// Frequency max-pool factor after each of the 10 Trinity modules (the stage table of
/// docs/CONVENTIONS.md §7): after modules 2, 4, 6, 8 and 9. The time pool (5) follows module 2.
pub const TRINITY_FREQ_POOL: [usize; 10] = [1, 2, 1, 2, 1, 2, 1, 2, 2, 1];
/// Time max-pool factor after each Trinity module: 5 after module 2.
pub const TRINITY_TIME_POOL: [usize; 10] = [1, TIME_POOL, 1, 1, 1, 1, 1, 1, 1, 1];
/// Feature frames per output frame (20 ms → 100 ms): the network's whole time pooling.
pub const TIME_POOL: usize = crate::pipeline::accdoa::FRAMES_PER_OUTPUT;

/// BiSELDnet-v4 (Trinity, thesis §5.3.4): input D-Conv, 10 Trinity modules with the pools
/// of [`TRINITY_FREQ_POOL`] / [`TRINITY_TIME_POOL`], reshape to `[T/5, C₁₀·2]`, BiGRU
/// layers (directions concatenated), FC layers with ReLU, FC 36 with tanh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrinityNetConfig {
    /// Output channels of the input D-Conv.
    pub stem: usize,
    /// Output channels of Trinity modules 1 … 10.
    pub channels: [usize; 10],
    /// Hidden size of each BiGRU layer (each outputs twice that).
    pub gru: Vec<usize>,
    /// Hidden FC layers before the 36-wide output layer.
    pub fc: Vec<usize>,
    /// Dropout after the GRU and hidden FC layers (training only).
    pub dropout: f64,
}

impl TrinityNetConfig {
    /// The `paper` table of docs/CONVENTIONS.md §7 (≈ 6.4 M parameters; thesis Table 5.4:
    /// 6.14 M).
    pub fn paper() -> Self {
        Self {
            stem: 32,
            channels: [64, 64, 128, 128, 256, 256, 512, 512, 1024, 1024],
            gru: vec![256, 128],
            fc: vec![128, 128],
            dropout: 0.0,
        }
    }

    /// Narrower, same stages, for CPU training and live use in the browser (docs/MODEL.md).
    pub fn lite() -> Self {
        Self {
            stem: 16,
            channels: [24, 24, 32, 32, 48, 48, 64, 64, 96, 96],
            gru: vec![64, 64],
            fc: vec![64, 64],
            dropout: 0.0,
        }
    }

    /// Frequency bins left after all pools (64 / 32 = 2).
    pub fn final_freq_bins(&self) -> usize {
        N_BANDS / TRINITY_FREQ_POOL.iter().product::<usize>()
    }

    /// Frequency bins of the pivot (concatenation) of module `k` (1-based).
    pub fn pivot_freq_bins(&self, k: usize) -> usize {
        N_BANDS / TRINITY_FREQ_POOL[..k.saturating_sub(1).min(10)].iter().product::<usize>()
    }
}

/// BiSELDnet-v1 (CRNN, thesis §5.3.1): 5 CNN modules of two 3×3 convolutions + BN + ReLU +
/// max pool (time 5 after the first, frequency 2 after each: 64 → 2), BiGRU layers
/// (directions **concatenated**, ≈ 0.89 M parameters instead of Keras's multiplied 0.76 M),
/// FC layers, 36 tanh outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CrnnConfig {
    pub filters: usize,
    pub modules: usize,
    pub gru: Vec<usize>,
    pub fc: Vec<usize>,
    pub dropout: f64,
}

impl CrnnConfig {
    pub fn v1() -> Self {
        Self { filters: 64, modules: 5, gru: vec![128, 128], fc: vec![128, 128], dropout: 0.0 }
    }
}

/// Which network, with its configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "arch", rename_all = "kebab-case")]
pub enum ModelConfig {
    Trinity(TrinityNetConfig),
    Crnn(CrnnConfig),
}

/// The preset names `train --model` accepts.
pub const PRESETS: [&str; 3] = ["trinity-lite", "trinity-paper", "crnn"];

impl ModelConfig {
    /// A named preset (`trinity-lite`, `trinity-paper`, `crnn`).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "trinity-paper" | "trinity" | "paper" => Some(Self::Trinity(TrinityNetConfig::paper())),
            "trinity-lite" | "lite" => Some(Self::Trinity(TrinityNetConfig::lite())),
            "crnn" => Some(Self::Crnn(CrnnConfig::v1())),
            _ => None,
        }
    }

    /// Checks the sizes: every width ≥ 3 for a Trinity module (its branches need n3/4 ≥ 0),
    /// at least one GRU layer, and so on. Returns what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            Self::Trinity(c) => {
                if c.stem == 0 {
                    return Err("the input D-Conv needs at least 1 channel".into());
                }
                if let Some(w) = c.channels.iter().find(|w| **w < 12) {
                    return Err(format!(
                        "Trinity module width {w} is below 12 (each of its six D-Convs needs ≥ 1 channel)"
                    ));
                }
                if c.gru.is_empty() || c.gru.contains(&0) {
                    return Err("the network needs at least one BiGRU layer of size ≥ 1".into());
                }
                if c.fc.contains(&0) || !(0.0..1.0).contains(&c.dropout) {
                    return Err("FC widths must be ≥ 1 and dropout in [0, 1)".into());
                }
            }
            Self::Crnn(c) => {
                if c.filters == 0 || c.modules == 0 || c.modules > 6 {
                    return Err("the CRNN needs ≥ 1 filter and 1–6 modules (each halves the 64 bands)".into());
                }
                if c.gru.is_empty() || c.gru.contains(&0) || c.fc.contains(&0) || !(0.0..1.0).contains(&c.dropout) {
                    return Err("the CRNN needs ≥ 1 BiGRU layer, widths ≥ 1 and dropout in [0, 1)".into());
                }
            }
        }
        Ok(())
    }

    /// The network's parameter count, including each batch norm's running mean and variance
    /// (as burn's `num_params` counts them): plain arithmetic on the configuration, so a model
    /// file's header can be checked against its weights before anything is allocated.
    /// Saturates instead of overflowing (a damaged header may hold absurd widths).
    pub fn parameter_count(&self) -> u64 {
        let m = |a: u64, b: u64| a.saturating_mul(b);
        let dconv = |i: u64, o: u64| m(i, 9).saturating_add(m(i, o)).saturating_add(m(4, o));
        let head = |input: u64, gru: &[usize], fc: &[usize]| {
            let (mut d, mut n) = (input, 0u64);
            for &h in gru {
                let h = h as u64;
                n = n.saturating_add(m(6, m(d, h).saturating_add(m(h, h)).saturating_add(m(2, h))));
                d = m(2, h);
            }
            for &h in fc {
                n = n.saturating_add(m(d, h as u64).saturating_add(h as u64));
                d = h as u64;
            }
            n.saturating_add(m(d, N_OUTPUTS as u64)).saturating_add(N_OUTPUTS as u64)
        };
        match self {
            Self::Trinity(c) => {
                let mut n = dconv(N_CHANNELS as u64, c.stem as u64);
                let mut prev = c.stem as u64;
                for &w in &c.channels {
                    let w64 = w as u64;
                    let (n1, n2) = (w64 / 3, w64 / 3);
                    let n3 = w64 - n1 - n2;
                    let (b1, c1, c2) = (n2 / 2, n3 / 4, n3 / 2);
                    n = [
                        dconv(prev, n1),
                        dconv(prev, b1),
                        dconv(b1, n2),
                        dconv(prev, c1),
                        dconv(c1, c2),
                        dconv(c2, n3),
                    ]
                    .into_iter()
                    .fold(n, u64::saturating_add);
                    if prev != w64 {
                        n = n.saturating_add(m(prev, w64)).saturating_add(m(4, w64));
                    }
                    prev = w64;
                }
                n.saturating_add(head(m(prev, c.final_freq_bins() as u64), &c.gru, &c.fc))
            }
            Self::Crnn(c) => {
                let f = c.filters as u64;
                let conv = |i: u64| m(m(i, f), 9).saturating_add(f);
                let mut n = 0u64;
                for k in 0..c.modules {
                    let i = if k == 0 { N_CHANNELS as u64 } else { f };
                    n = n.saturating_add(conv(i)).saturating_add(conv(f)).saturating_add(m(4, f));
                }
                let bins = (N_BANDS >> c.modules.min(6)) as u64;
                n.saturating_add(head(m(f, bins), &c.gru, &c.fc))
            }
        }
    }

    /// A short name for logs.
    pub fn name(&self) -> String {
        match self {
            Self::Trinity(c) if *c == TrinityNetConfig::paper() => "trinity-paper".into(),
            Self::Trinity(c) if *c == TrinityNetConfig::lite() => "trinity-lite".into(),
            Self::Trinity(_) => "trinity-custom".into(),
            Self::Crnn(_) => "crnn".into(),
        }
    }
}

/// Input channels (BTFF) and output width, for documentation and checks.
pub const INPUT_CHANNELS: usize = N_CHANNELS;
pub const OUTPUTS: usize = N_OUTPUTS;

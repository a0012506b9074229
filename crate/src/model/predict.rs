//! Inference on whole recordings: standardize the BTFF, cut it into windows
//! ([`crate::chunk`]), run the network, decode ACCDOA. The same path serves `biseld infer`,
//! `biseld eval` and the browser.

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};

use super::file::{ModelFile, ModelFileError};
use super::BiseldNet;
use crate::accdoa;
use crate::btff::{BtffConfig, Features, N_BANDS, N_CHANNELS};
use crate::chunk::{run_chunked, ChunkConfig, ChunkError};
use crate::labels::LabelRow;

/// A loaded model ready for inference (batch norm in inference mode, no autodiff).
#[derive(Debug)]
pub struct Predictor {
    pub file: ModelFile,
    pub net: BiseldNet,
    pub device: Device,
}

impl Predictor {
    /// Parses a model file and builds its network on `device`.
    pub fn from_bytes(bytes: &[u8], device: Device) -> Result<Self, ModelFileError> {
        let file = ModelFile::from_bytes(bytes)?;
        let net = file.build(&device)?.valid();
        Ok(Self { file, net, device })
    }

    /// The activity threshold stored with the model (`training.threshold`, chosen on the
    /// validation split by `biseld tune-threshold`), or the ACCDOA default 0.5.
    pub fn threshold(&self) -> f32 {
        self.file.header.threshold()
    }

    /// The BTFF configuration features must be extracted with.
    pub fn btff_config(&self) -> BtffConfig {
        self.file.header.btff
    }

    /// Runs the network on one batch of already standardized windows `[n, 8, W, 64]`,
    /// returning `[n, W/5, 36]` as a flat vector.
    pub fn forward_windows(&self, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
        run_net(&self.net, &self.device, batch, n)
    }

    /// One raw (unstandardized) window `[8, L, 64]` → `[L/5, 36]`: the model closure of
    /// [`crate::live`].
    pub fn forward_raw_window(&self, window: &[f32], _len: usize) -> Result<Vec<f32>, String> {
        let mut x = window.to_vec();
        self.file.header.standardization.apply(&mut x);
        self.forward_windows(&x, 1)
    }

    /// ACCDOA outputs `[ceil(T/5), 36]` of a whole recording's raw BTFF.
    pub fn outputs(&self, features: &Features, chunk: &ChunkConfig) -> Result<Vec<f32>, ChunkError> {
        let mut x = features.as_slice().to_vec();
        self.file.header.standardization.apply(&mut x);
        run_chunked(&x, features.frames(), chunk, |b, n| self.forward_windows(b, n))
    }

    /// Prediction rows (SPEC §2 label format) of a whole recording's raw BTFF.
    pub fn predict(
        &self,
        features: &Features,
        chunk: &ChunkConfig,
        threshold: f32,
    ) -> Result<Vec<LabelRow>, ChunkError> {
        Ok(accdoa::decode(&self.outputs(features, chunk)?, 0, threshold))
    }
}

/// Runs `net` on `n` standardized windows `[n, 8, W, 64]` (flat) on `device`; returns
/// `[n, W/5, 36]` flat.
pub fn run_net(net: &BiseldNet, device: &Device, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
    let per = n.max(1) * N_CHANNELS * N_BANDS;
    if batch.len() % per != 0 || batch.is_empty() {
        return Err(format!("a batch of {} values is not {n} windows of [8, W, 64]", batch.len()));
    }
    let w = batch.len() / per;
    if w % 5 != 0 {
        return Err(format!("window length {w} is not a multiple of 5 frames"));
    }
    let x = Tensor::<4>::from_data(TensorData::new(batch.to_vec(), [n, N_CHANNELS, w, N_BANDS]), device);
    let out = net
        .forward(x)
        .into_data()
        .try_into_vec::<f32>()
        .map_err(|e| format!("cannot read the network output: {e:?}"))?;
    // The last guard against NaN escaping (the loader already refuses damaged weights).
    if let Some(v) = out.iter().find(|v| !v.is_finite()) {
        return Err(format!("the network produced a non-finite output ({v}): the model file or the input is damaged"));
    }
    Ok(out)
}

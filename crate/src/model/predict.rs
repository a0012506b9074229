//! Inference on whole recordings: standardize the BTFF, cut it into windows
//! ([`crate::pipeline::chunk`]), run the network, decode ACCDOA. The same path serves `biseld infer`,
//! `biseld eval` and the browser; recordings analysed as they arrive go through
//! [`crate::pipeline::Pipeline`], which runs this predictor's network frame by frame.

use std::sync::Arc;

use burn::module::Module;
use burn::tensor::{Device, Tensor, TensorData};

use super::file::{ModelFile, ModelFileError};
use super::infer::InferNet;
use super::mirror::Mirror;
use super::BiseldNet;
use crate::data::labels::LabelRow;
use crate::features::btff::{BtffConfig, Features, N_BANDS, N_CHANNELS};
use crate::pipeline::accdoa;
use crate::pipeline::chunk::{ChunkConfig, ChunkError, Chunked};

/// A loaded model ready for inference (batch norm in inference mode, no autodiff).
#[derive(Debug, Clone)]
pub struct Predictor {
    pub file: ModelFile,
    /// The network in burn: what VAM differentiates, and what runs on other devices.
    pub net: BiseldNet,
    pub device: Device,
    /// The network compiled for the CPU ([`InferNet`]), which the forward passes run on a
    /// flex device; `None` elsewhere, or after [`Predictor::set_plan`]`(false)`.
    plan: Option<Arc<InferNet>>,
    /// Mirror averaging: every window is also run with the ears swapped, and the output is
    /// the mean of the two, the second mirrored back (x negated). Left–right symmetric by
    /// construction — a sound equal in both ears gets no lateral component — at twice the
    /// network's cost. On when the model file says so ([`super::ModelHeader::mirror_average`]);
    /// [`Predictor::set_mirror_average`] overrides it (`biseld eval --mirror-average`).
    mirror: Option<Mirror>,
}

impl Predictor {
    /// Parses a model file and builds its network on `device`.
    pub fn from_bytes(bytes: &[u8], device: Device) -> Result<Self, ModelFileError> {
        let file = ModelFile::from_bytes(bytes)?;
        let net = file.build(&device)?.valid();
        let mirror = file.header.mirror_average().then(|| Mirror::new(&file.header.standardization));
        let plan = plan_for(&net, &device);
        Ok(Self { file, net, device, plan, mirror })
    }

    /// The same model on another device (WebGPU in the browser). The weights' values were
    /// checked when this predictor was built; they are not read back again (burn cannot
    /// read synchronously on WebGPU).
    pub fn on_device(&self, device: Device) -> Result<Self, ModelFileError> {
        let net = self.file.load_unchecked(&device)?.valid();
        let plan = plan_for(&net, &device);
        Ok(Self { file: self.file.clone(), net, device, plan, mirror: self.mirror.clone() })
    }

    /// Whether the forward passes run on the compiled plan ([`InferNet`]) rather than burn.
    pub fn uses_plan(&self) -> bool {
        self.plan.is_some()
    }

    /// Runs the forward passes on the compiled plan (where the device is flex) or on burn's
    /// modules (`bench/`, and the tests that hold one against the other).
    pub fn set_plan(&mut self, on: bool) {
        self.plan = if on { plan_for(&self.net, &self.device) } else { None };
    }

    /// One batch through the plan or burn.
    fn run(&self, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
        match &self.plan {
            Some(plan) => run_plan(plan, batch, n),
            None => run_net(&self.net, &self.device, batch, n),
        }
    }

    /// Whether predictions are mirror-averaged.
    pub fn mirror_average(&self) -> bool {
        self.mirror.is_some()
    }

    /// Turns mirror averaging on or off for this predictor (the file is not changed).
    pub fn set_mirror_average(&mut self, on: bool) {
        self.mirror = on.then(|| Mirror::new(&self.file.header.standardization));
    }

    /// The batch with the mirrored copies of its `n` windows appended (`2n` windows), when
    /// mirror averaging is on.
    fn with_mirrored(&self, batch: &[f32], n: usize) -> Option<Vec<f32>> {
        let m = self.mirror.as_ref()?;
        let per = batch.len() / n.max(1);
        let mut both = Vec::with_capacity(2 * batch.len());
        both.extend_from_slice(batch);
        let mut tmp = Vec::with_capacity(per);
        for w in batch.chunks(per.max(1)) {
            m.features_into(w, &mut tmp);
            both.extend_from_slice(&tmp);
        }
        Some(both)
    }

    /// The mean of the outputs of the first `n` windows and the mirrored outputs of the
    /// last `n` (see [`Predictor::with_mirrored`]).
    fn averaged(out: Vec<f32>) -> Vec<f32> {
        let (a, b) = out.split_at(out.len() / 2);
        let mut back = Vec::with_capacity(b.len());
        Mirror::accdoa_into(b, &mut back);
        a.iter().zip(&back).map(|(u, v)| 0.5 * (u + v)).collect()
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
    /// Mirror-averaged when that is on.
    pub fn forward_windows(&self, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
        match self.with_mirrored(batch, n) {
            Some(both) => self.run(&both, 2 * n).map(Self::averaged),
            None => self.run(batch, n),
        }
    }

    /// [`Predictor::forward_windows`] reading the result asynchronously (WebGPU).
    pub async fn forward_windows_async(&self, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
        if self.plan.is_some() {
            return self.forward_windows(batch, n);
        }
        match self.with_mirrored(batch, n) {
            Some(both) => run_net_async(&self.net, &self.device, &both, 2 * n).await.map(Self::averaged),
            None => run_net_async(&self.net, &self.device, batch, n).await,
        }
    }

    /// One raw (unstandardized) window `[8, L, 64]` → `[L/5, 36]`: the model closure of
    /// [`crate::pipeline::live`].
    pub fn forward_raw_window(&self, window: &[f32], _len: usize) -> Result<Vec<f32>, String> {
        let mut x = window.to_vec();
        self.file.header.standardization.apply(&mut x);
        self.forward_windows(&x, 1)
    }

    /// A recording's raw BTFF `[8, T, 64]`, standardized as the network was trained.
    pub fn standardized(&self, features: &Features) -> Vec<f32> {
        let mut x = features.as_slice().to_vec();
        self.file.header.standardization.apply(&mut x);
        x
    }

    /// ACCDOA outputs `[ceil(T/5), 36]` of a whole recording's raw BTFF.
    pub fn outputs(&self, features: &Features, chunk: &ChunkConfig) -> Result<Vec<f32>, ChunkError> {
        self.outputs_with_progress(features, chunk, &mut |_| {})
    }

    /// [`Predictor::outputs`], calling `progress(fraction of windows done)` before each batch.
    pub fn outputs_with_progress(
        &self,
        features: &Features,
        chunk: &ChunkConfig,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Vec<f32>, ChunkError> {
        let x = self.standardized(features);
        let mut chunks = Chunked::new(&x, features.frames(), chunk)?;
        while let Some((batch, n)) = next_with_progress(&mut chunks, progress) {
            chunks.accept(&self.forward_windows(&batch, n).map_err(ChunkError::Model)?)?;
        }
        Ok(chunks.finish())
    }

    /// [`Predictor::outputs_with_progress`] with asynchronous reads (WebGPU in a browser).
    pub async fn outputs_async(
        &self,
        features: &Features,
        chunk: &ChunkConfig,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Vec<f32>, ChunkError> {
        let x = self.standardized(features);
        let mut chunks = Chunked::new(&x, features.frames(), chunk)?;
        while let Some((batch, n)) = next_with_progress(&mut chunks, progress) {
            chunks.accept(&self.forward_windows_async(&batch, n).await.map_err(ChunkError::Model)?)?;
        }
        Ok(chunks.finish())
    }

    /// Prediction rows (docs/CONVENTIONS.md §5 label format) of a whole recording's raw BTFF.
    pub fn predict(
        &self,
        features: &Features,
        chunk: &ChunkConfig,
        threshold: f32,
    ) -> Result<Vec<LabelRow>, ChunkError> {
        Ok(accdoa::decode(&self.outputs(features, chunk)?, 0, threshold))
    }
}

/// The next batch of `chunks`, after reporting the fraction of windows done.
fn next_with_progress(chunks: &mut Chunked<'_>, progress: &mut dyn FnMut(f64)) -> Option<(Vec<f32>, usize)> {
    let (done, total) = chunks.progress();
    progress(done as f64 / total.max(1) as f64);
    chunks.next_batch()
}

/// Runs `net` on `n` standardized windows `[n, 8, W, 64]` (flat) on `device`; returns
/// `[n, W/5, 36]` flat.
pub fn run_net(net: &BiseldNet, device: &Device, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
    let data = net.forward(input_tensor(device, batch, n)?).into_data();
    checked_output(data)
}

/// The compiled plan of `net` when `device` is flex (the plan runs on the CPU), else `None`.
/// A network the plan does not cover keeps burn's forward pass.
pub(crate) fn plan_for(net: &BiseldNet, device: &Device) -> Option<Arc<InferNet>> {
    if !super::depthwise::on_flex(device) || device.is_autodiff() {
        return None;
    }
    InferNet::new(net).ok().map(Arc::new)
}

/// [`run_net`] on the compiled plan: the same shape checks, the same outputs to rounding.
pub fn run_plan(plan: &InferNet, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
    check_batch(batch, n)?;
    plan.forward(batch, n)
}

/// [`run_net`] for devices whose reads must not block (WebGPU in a browser: burn's
/// synchronous read panics there): the output is read with `into_data_async`.
pub async fn run_net_async(net: &BiseldNet, device: &Device, batch: &[f32], n: usize) -> Result<Vec<f32>, String> {
    let data = net
        .forward(input_tensor(device, batch, n)?)
        .into_data_async()
        .await
        .map_err(|e| format!("cannot read the network output from the device: {e:?}"))?;
    checked_output(data)
}

/// The input tensor `[n, 8, W, 64]` of a flat batch, after checking its shape.
fn input_tensor(device: &Device, batch: &[f32], n: usize) -> Result<Tensor<4>, String> {
    let w = check_batch(batch, n)?;
    Ok(Tensor::<4>::from_data(TensorData::new(batch.to_vec(), [n, N_CHANNELS, w, N_BANDS]), device))
}

/// The window length `W` of a flat batch of `n` windows `[8, W, 64]`, or what is wrong with it.
fn check_batch(batch: &[f32], n: usize) -> Result<usize, String> {
    let per = n.max(1) * N_CHANNELS * N_BANDS;
    if !batch.len().is_multiple_of(per) || batch.is_empty() {
        return Err(format!("a batch of {} values is not {n} windows of [8, W, 64]", batch.len()));
    }
    let w = batch.len() / per;
    if !w.is_multiple_of(super::config::TIME_POOL) {
        return Err(format!("window length {w} is not a multiple of {} frames", super::config::TIME_POOL));
    }
    Ok(w)
}

/// The network output as values, refusing non-finite ones.
fn checked_output(data: TensorData) -> Result<Vec<f32>, String> {
    let out = data.try_into_vec::<f32>().map_err(|e| format!("cannot read the network output: {e:?}"))?;
    // The last guard against NaN escaping (the loader already refuses damaged weights).
    if let Some(v) = out.iter().find(|v| !v.is_finite()) {
        return Err(format!("the network produced a non-finite output ({v}): the model file or the input is damaged"));
    }
    Ok(out)
}

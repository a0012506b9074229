//! The model file (docs/CONVENTIONS.md §7, docs/MODEL.md): everything the browser and the CLI
//! need to run a trained network, in one byte buffer (the browser has no filesystem).
//!
//! Layout: the 8-byte magic `BISELDM\0`, the format version (u32 little-endian), the header
//! length (u32 LE), the header as JSON ([`ModelHeader`]: model configuration, BTFF
//! configuration, class names, standardization statistics, training notes), then the
//! weights as a burn record (burnpack bytes, `Module::into_record().into_bytes()`).

use burn::module::Module;
use burn::store::ModuleRecord;
use burn::tensor::{Bytes, Device};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{BiseldNet, ModelConfig};
use crate::features::btff::{BtffConfig, N_BANDS, N_CHANNELS};

/// The first bytes of every model file.
pub const MAGIC: &[u8; 8] = b"BISELDM\0";
/// The format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// A model file that cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelFileError {
    #[error("not a BiSELD model file (it does not start with the BISELDM signature): give a file written by `biseld train` (e.g. RUN/best.biseld)")]
    NotAModel,
    #[error("the model file is truncated ({got} bytes, at least {need} needed): copy or download it again")]
    Truncated { got: usize, need: usize },
    #[error("model file format version {found}, but this build reads version {supported}: use a matching build of biseld, or re-export the model with it")]
    Version { found: u32, supported: u32 },
    #[error("the model file header is unreadable ({0}): the file is damaged, export it again")]
    Header(String),
    #[error("the model was trained on features made with another BTFF configuration ({detail}): extract features with the model's configuration (e.g. `--sc-scale` as at training) or use a model trained with this one")]
    BtffMismatch { detail: String },
    #[error("the model file is inconsistent: {0}")]
    Invalid(String),
    #[error("the weights in the model file do not fit its network ({0}): the file is damaged or was edited, export it again")]
    Weights(String),
}

/// Per-channel standardization of the BTFF: `(x − mean[c]) / std[c]`, computed on the
/// training set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Standardization {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl Default for Standardization {
    fn default() -> Self {
        Self { mean: vec![0.0; N_CHANNELS], std: vec![1.0; N_CHANNELS] }
    }
}

impl Standardization {
    /// Statistics of `[8, T, 64]` buffers (each with its frame count), accumulated in f64.
    /// A channel with (near) zero spread gets std 1.
    pub fn fit<'a>(buffers: impl IntoIterator<Item = (&'a [f32], usize)>) -> Self {
        let mut s = [0.0f64; N_CHANNELS];
        let mut s2 = [0.0f64; N_CHANNELS];
        let mut n = [0u64; N_CHANNELS];
        for (buf, frames) in buffers {
            if buf.len() != N_CHANNELS * frames * N_BANDS {
                continue;
            }
            for c in 0..N_CHANNELS {
                for &v in &buf[c * frames * N_BANDS..(c + 1) * frames * N_BANDS] {
                    if v.is_finite() {
                        s[c] += f64::from(v);
                        s2[c] += f64::from(v) * f64::from(v);
                        n[c] += 1;
                    }
                }
            }
        }
        let mut out = Self::default();
        for c in 0..N_CHANNELS {
            if n[c] > 0 {
                let m = s[c] / n[c] as f64;
                let var = (s2[c] / n[c] as f64 - m * m).max(0.0);
                out.mean[c] = m as f32;
                out.std[c] = if var.sqrt() > 1e-6 { var.sqrt() as f32 } else { 1.0 };
            }
        }
        out
    }

    /// Standardizes an `[8, T, 64]` buffer in place (a buffer of another length is left as is).
    pub fn apply(&self, buf: &mut [f32]) {
        if !buf.len().is_multiple_of(N_CHANNELS * N_BANDS)
            || self.mean.len() != N_CHANNELS
            || self.std.len() != N_CHANNELS
        {
            return;
        }
        let per = buf.len() / N_CHANNELS;
        for (c, chunk) in buf.chunks_mut(per).enumerate() {
            let (m, s) = (self.mean[c], self.std[c]);
            for v in chunk {
                *v = (*v - m) / s;
            }
        }
    }

    fn check(&self) -> Result<(), ModelFileError> {
        if self.mean.len() != N_CHANNELS || self.std.len() != N_CHANNELS {
            return Err(ModelFileError::Invalid(format!(
                "standardization has {} means and {} deviations instead of 8 each",
                self.mean.len(),
                self.std.len()
            )));
        }
        if self.mean.iter().chain(&self.std).any(|v| !v.is_finite()) || self.std.iter().any(|s| *s <= 0.0) {
            return Err(ModelFileError::Invalid(
                "standardization holds a non-finite mean or a non-positive deviation".into(),
            ));
        }
        Ok(())
    }
}

/// Everything in the model file except the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelHeader {
    pub format_version: u32,
    pub model: ModelConfig,
    pub btff: BtffConfig,
    pub class_names: Vec<String>,
    pub standardization: Standardization,
    /// Free-form training notes (data, epochs, validation scores), shown in the About panel.
    #[serde(default)]
    pub training: serde_json::Value,
}

impl ModelHeader {
    pub fn new(model: ModelConfig, btff: BtffConfig, standardization: Standardization) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            model,
            btff,
            class_names: crate::CLASS_NAMES.iter().map(|s| s.to_string()).collect(),
            standardization,
            training: serde_json::Value::Null,
        }
    }
}

impl ModelHeader {
    /// `training.threshold` when present and in (0, √3), else [`crate::pipeline::accdoa::DEFAULT_THRESHOLD`].
    pub fn threshold(&self) -> f32 {
        self.training
            .get("threshold")
            .and_then(serde_json::Value::as_f64)
            .filter(|t| *t > 0.0 && *t < 1.732)
            .map_or(crate::pipeline::accdoa::DEFAULT_THRESHOLD, |t| t as f32)
    }

    /// `training.mirror_average` (set by `biseld tune-threshold` when averaging each
    /// prediction with its ears-swapped mirror image scored better on the validation split):
    /// whether [`super::Predictor`] predicts that way. False when absent.
    pub fn mirror_average(&self) -> bool {
        self.training.get("mirror_average").and_then(serde_json::Value::as_bool).unwrap_or(false)
    }
}

/// What a model file says of its training, summed over its `init` chain: a run started from
/// another model's weights (`biseld train --init`) keeps that model's notes under
/// `training.init.training`, so the shipped file's own notes cover only its last run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Epochs of every run in the chain (`epochs`).
    pub epochs: u64,
    /// Seconds by the runs' clocks (`training_s`).
    pub seconds: f64,
    /// Validation SELD error at the file's own threshold and mirror averaging
    /// (`tuned_val_seld_error`, written by `biseld tune-threshold`); `None` before tuning.
    pub val_seld_error: Option<f64>,
}

/// [`TrainingSummary`] of a header's `training` notes (at most 64 links of `init` are
/// followed; missing or odd fields count as 0).
pub fn training_summary(training: &serde_json::Value) -> TrainingSummary {
    let val_seld_error =
        training.get("tuned_val_seld_error").and_then(serde_json::Value::as_f64).filter(|e| e.is_finite());
    let (mut epochs, mut seconds, mut t) = (0u64, 0f64, training);
    for _ in 0..64 {
        epochs += t.get("epochs").and_then(serde_json::Value::as_u64).unwrap_or(0);
        seconds += t
            .get("training_s")
            .and_then(serde_json::Value::as_f64)
            .filter(|s| s.is_finite() && *s >= 0.0)
            .unwrap_or(0.0);
        match t.get("init").and_then(|i| i.get("training")) {
            Some(next) => t = next,
            None => break,
        }
    }
    TrainingSummary { epochs, seconds, val_seld_error }
}

/// A parsed model file: header plus the weight bytes (not yet a network).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFile {
    pub header: ModelHeader,
    pub weights: Vec<u8>,
}

impl ModelFile {
    /// Takes the weights of `model` (its record: parameters and batch-norm statistics).
    pub fn from_model(header: ModelHeader, model: &BiseldNet) -> Result<Self, ModelFileError> {
        let bytes = model.clone().into_record().into_bytes().map_err(|e| ModelFileError::Weights(e.to_string()))?;
        Ok(Self { header, weights: bytes.to_vec() })
    }

    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let header = serde_json::to_vec(&self.header).unwrap_or_default();
        let mut out = Vec::with_capacity(16 + header.len() + self.weights.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(&header);
        out.extend_from_slice(&self.weights);
        out
    }

    /// Parses and checks a model file (signature, version, header, class list,
    /// statistics). The weights are checked by [`ModelFile::build`].
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelFileError> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(ModelFileError::NotAModel);
        }
        if bytes.len() < 16 {
            return Err(ModelFileError::Truncated { got: bytes.len(), need: 16 });
        }
        let word = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        let version = word(8);
        if version != FORMAT_VERSION {
            return Err(ModelFileError::Version { found: version, supported: FORMAT_VERSION });
        }
        let len = word(12) as usize;
        let need = 16usize.saturating_add(len);
        if bytes.len() < need {
            return Err(ModelFileError::Truncated { got: bytes.len(), need });
        }
        let header: ModelHeader =
            serde_json::from_slice(&bytes[16..need]).map_err(|e| ModelFileError::Header(e.to_string()))?;
        if header.format_version != FORMAT_VERSION {
            return Err(ModelFileError::Version { found: header.format_version, supported: FORMAT_VERSION });
        }
        let names: Vec<&str> = header.class_names.iter().map(String::as_str).collect();
        if names != crate::CLASS_NAMES {
            return Err(ModelFileError::Invalid(format!(
                "its classes {names:?} are not the 12 classes of this build {:?}",
                crate::CLASS_NAMES
            )));
        }
        header.model.validate().map_err(ModelFileError::Invalid)?;
        header.standardization.check()?;
        // The weights are 4 bytes per parameter (plus their layout): a header that describes a
        // much bigger network than the file carries is damaged — refuse it before building
        // the network would allocate that much.
        let params = header.model.parameter_count();
        let carried = (bytes.len() - need) as u64;
        if params.saturating_mul(4) > carried.saturating_mul(2).saturating_add(1 << 20) {
            return Err(ModelFileError::Invalid(format!(
                "its header describes a network of {params} parameters, but the file carries only {carried} bytes of weights"
            )));
        }
        Ok(Self { header, weights: bytes[need..].to_vec() })
    }

    /// Refuses features made with a BTFF configuration other than the model's.
    pub fn check_btff(&self, btff: &BtffConfig) -> Result<(), ModelFileError> {
        if self.header.btff == *btff {
            return Ok(());
        }
        let (m, f) = (&self.header.btff, btff);
        let detail = if m.sc_scale != f.sc_scale {
            format!("SC-map scale: model {:?}, features {:?}", m.sc_scale, f.sc_scale)
        } else {
            format!("model {m:?}, features {f:?}")
        };
        Err(ModelFileError::BtffMismatch { detail })
    }

    /// Builds the network on `device` and loads the weights (strict: every tensor must be
    /// present with its shape).
    pub fn build(&self, device: &Device) -> Result<BiseldNet, ModelFileError> {
        let net = self.load_unchecked(device)?;
        // Damaged weight values (found by fuzzing: fuzz/regressions/model_file) load fine but
        // make every output NaN: refuse non-finite parameters, and check one forward pass on
        // silence (which also covers the batch-norm statistics) before anyone uses the net.
        let mut check = FiniteParams::default();
        net.visit(&mut check);
        if check.bad > 0 {
            return Err(ModelFileError::Weights(format!(
                "{} parameter values are NaN, infinite or not float32",
                check.bad
            )));
        }
        let probe = net.valid().forward(burn::tensor::Tensor::<4>::zeros(
            [1, crate::features::btff::N_CHANNELS, super::config::TIME_POOL, crate::features::btff::N_BANDS],
            device,
        ));
        let out: Vec<f32> = probe.into_data().try_into_vec().unwrap_or_default();
        if out.is_empty() || out.iter().any(|v| !v.is_finite()) {
            return Err(ModelFileError::Weights("the network gives non-finite outputs on silence".into()));
        }
        Ok(net)
    }

    /// The network with this file's weights on `device`, without [`ModelFile::build`]'s
    /// checks of the values (which read tensors back synchronously: burn cannot do that on
    /// WebGPU in a browser). Only for a file that [`ModelFile::build`] already accepted on
    /// another device ([`super::Predictor::on_device`]).
    pub fn load_unchecked(&self, device: &Device) -> Result<BiseldNet, ModelFileError> {
        // Cast on load: a damaged record can declare another dtype (found by fuzzing: an
        // integer tensor made burn panic inside the load); model files hold float32 only.
        let record = ModuleRecord::from_bytes(Bytes::from_bytes_vec(self.weights.clone()))
            .map_err(|e| ModelFileError::Weights(e.to_string()))?
            .cast_to_module_dtype();
        let net = self.header.model.init(device);
        net.try_load_record(record).map_err(|e| ModelFileError::Weights(e.to_string()))
    }
}

impl ModelFile {
    /// This file with its parameters stored as float16: about half the bytes (the browser's
    /// download), the same header. Every loader casts them back to float32
    /// ([`ModelFile::load_unchecked`]), so inference runs in float32 on weights rounded to
    /// float16. Batch-norm running statistics are not parameters and stay float32.
    pub fn to_f16(&self, device: &Device) -> Result<Self, ModelFileError> {
        let net = self.build(device)?.map(&mut ToDType(burn::tensor::DType::F16));
        let bytes = net.into_record().into_bytes().map_err(|e| ModelFileError::Weights(e.to_string()))?;
        Ok(Self { header: self.header.clone(), weights: bytes.to_vec() })
    }
}

/// Casts every float parameter of a module to one dtype.
struct ToDType(burn::tensor::DType);

impl burn::module::ModuleMapper for ToDType {
    fn map_float<const D: usize>(
        &mut self,
        param: burn::module::Param<burn::tensor::Tensor<D>>,
    ) -> burn::module::Param<burn::tensor::Tensor<D>> {
        let dtype = self.0;
        param.map(|t| t.cast(dtype))
    }
}

/// Counts parameter values that are NaN or infinite.
#[derive(Debug, Default)]
struct FiniteParams {
    bad: usize,
}

impl burn::module::ModuleVisitor for FiniteParams {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<burn::tensor::Tensor<D>>) {
        let t = param.val();
        // A damaged record can declare an integer dtype for a float tensor (found by fuzzing:
        // burn then panics in the first operation): count every such value as bad.
        if t.dtype() != burn::tensor::DType::F32 {
            self.bad += t.shape().num_elements().max(1);
            return;
        }
        let v: Vec<f32> = t.into_data().try_into_vec().unwrap_or_default();
        self.bad += v.iter().filter(|x| !x.is_finite()).count();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dsp::BandScale;
    use burn::tensor::{Distribution, Tensor};

    #[test]
    fn the_training_summary_adds_up_the_init_chain() {
        let t = serde_json::json!({
            "epochs": 2, "training_s": 100.5, "tuned_val_seld_error": 0.46,
            "init": { "file": "a", "training": { "epochs": 3, "training_s": 50.0,
                "init": { "file": "b", "training": { "epochs": 7, "training_s": "odd" } } } }
        });
        let s = training_summary(&t);
        assert_eq!((s.epochs, s.seconds, s.val_seld_error), (12, 150.5, Some(0.46)));
        assert_eq!(training_summary(&serde_json::Value::Null), TrainingSummary::default());
    }

    fn header() -> ModelHeader {
        let st =
            Standardization { mean: (0..8).map(|i| i as f32).collect(), std: (1..9).map(|i| i as f32 * 0.5).collect() };
        ModelHeader::new(ModelConfig::preset("trinity-lite").unwrap(), BtffConfig::default(), st)
    }

    #[test]
    fn round_trip_is_exact() {
        let dev = Device::flex();
        // One training-mode forward on an autodiff device moves the batch-norm running
        // statistics away from their initial values, so the test also covers them.
        let ad = Device::flex().autodiff();
        let net = header().model.init(&ad);
        let _ = net.forward(Tensor::<4>::random([2, 8, 25, 64], Distribution::Normal(1.0, 3.0), &ad));
        let net = net.valid();
        let file = ModelFile::from_model(header(), &net).unwrap();
        let bytes = file.to_bytes();
        let back = ModelFile::from_bytes(&bytes).unwrap();
        assert_eq!(back, file);
        let net2 = back.build(&dev).unwrap();
        let x = Tensor::<4>::random([1, 8, 25, 64], Distribution::Normal(0.0, 1.0), &dev);
        let a: Vec<f32> = net.forward(x.clone()).into_data().try_into_vec().unwrap();
        let b: Vec<f32> = net2.valid().forward(x).into_data().try_into_vec().unwrap();
        assert_eq!(a, b, "outputs of the reloaded model differ");
        // Saving the reloaded model again gives a file of the same size and header.
        let again = ModelFile::from_model(back.header.clone(), &net2).unwrap();
        assert_eq!((again.header, again.weights.len()), (file.header, file.weights.len()));
    }

    /// float16 weights: the file shrinks to about half, loads (cast back to float32), and
    /// gives the float32 model's outputs within float16's rounding.
    #[test]
    fn float16_weights_halve_the_file_and_keep_the_outputs() {
        let dev = Device::flex();
        let net = header().model.init(&dev);
        let file = ModelFile::from_model(header(), &net).unwrap();
        let half = ModelFile::from_bytes(&file.to_f16(&dev).unwrap().to_bytes()).unwrap();
        let ratio = half.weights.len() as f64 / file.weights.len() as f64;
        assert!((0.45..0.6).contains(&ratio), "float16 weights are {ratio:.3} of float32");
        let net16 = half.build(&dev).unwrap();
        let x = Tensor::<4>::random([1, 8, 25, 64], Distribution::Normal(0.0, 1.0), &dev);
        let a: Vec<f32> = net.forward(x.clone()).into_data().try_into_vec().unwrap();
        let b: Vec<f32> = net16.forward(x).into_data().try_into_vec().unwrap();
        let worst = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0f32, f32::max);
        assert!(worst > 0.0 && worst < 1e-2, "largest output change {worst}");
    }

    #[test]
    fn mismatches_are_typed_errors() {
        let dev = Device::flex();
        let net = header().model.init(&dev);
        let bytes = ModelFile::from_model(header(), &net).unwrap().to_bytes();
        assert_eq!(ModelFile::from_bytes(b"RIFF....WAVE"), Err(ModelFileError::NotAModel));
        assert!(matches!(ModelFile::from_bytes(&bytes[..20]), Err(ModelFileError::Truncated { .. })));
        let mut v2 = bytes.clone();
        v2[8] = 2;
        assert_eq!(ModelFile::from_bytes(&v2), Err(ModelFileError::Version { found: 2, supported: 1 }));
        let file = ModelFile::from_bytes(&bytes).unwrap();
        assert!(file.check_btff(&BtffConfig::default()).is_ok());
        let e = file.check_btff(&BtffConfig::default().with_sc_scale(BandScale::Linear)).unwrap_err();
        assert!(matches!(e, ModelFileError::BtffMismatch { .. }), "{e}");
        assert!(e.to_string().contains("SC-map"));
        // Weights of another architecture.
        let mut other = file.clone();
        other.header.model = ModelConfig::preset("crnn").unwrap();
        assert!(matches!(other.build(&dev), Err(ModelFileError::Weights(_))));
        // A header that promises a far bigger network than the weights carry is refused
        // before anything is allocated.
        let mut huge = file.clone();
        huge.header.model = ModelConfig::preset("trinity-paper").unwrap();
        let e = ModelFile::from_bytes(&huge.to_bytes()).unwrap_err();
        assert!(e.to_string().contains("parameters"), "{e}");
        // NaN weights (as the fuzzer made them) are refused at load.
        let mut nan = net.clone();
        if let BiseldNet::Trinity(t) = &mut nan {
            let w = t.head.out.weight.val();
            t.head.out.weight = burn::module::Param::from_tensor(w.clone() / w.zeros_like());
        }
        let nan_file = ModelFile::from_model(header(), &nan).unwrap();
        let e = ModelFile::from_bytes(&nan_file.to_bytes()).unwrap().build(&dev).unwrap_err();
        assert!(e.to_string().contains("NaN"), "{e}");
        // Damaged weights.
        let mut cut = file.clone();
        cut.weights.truncate(100);
        assert!(matches!(cut.build(&dev), Err(ModelFileError::Weights(_))));
    }

    #[test]
    fn standardization_fit_and_apply() {
        // Channel c holds values c and c + 2 alternately: mean c + 1, std 1.
        let frames = 3;
        let mut buf = vec![0.0f32; 8 * frames * 64];
        for c in 0..8 {
            for (i, v) in buf[c * frames * 64..(c + 1) * frames * 64].iter_mut().enumerate() {
                *v = c as f32 + if i % 2 == 0 { 0.0 } else { 2.0 };
            }
        }
        let st = Standardization::fit([(buf.as_slice(), frames)]);
        for c in 0..8 {
            assert!((st.mean[c] - (c as f32 + 1.0)).abs() < 1e-5);
            assert!((st.std[c] - 1.0).abs() < 1e-5);
        }
        st.apply(&mut buf);
        assert!(buf.iter().all(|v| (v.abs() - 1.0).abs() < 1e-5));
        // A constant channel gets std 1 (no division by zero).
        let flat = Standardization::fit([(vec![3.0f32; 8 * 64].as_slice(), 1)]);
        assert_eq!(flat.std, vec![1.0; 8]);
    }
}

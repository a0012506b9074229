//! What the network looked at: the vector activation map (VAM, docs/CONVENTIONS.md §10, thesis
//! §6.3.3) and the layer outputs (thesis §6.3.2, Fig. 6.9).
//!
//! VAM is Grad-CAM for ACCDOA vectors. For class `c` and a span of output frames the score is
//! `Σ_t sqrt(|v_{c,t}|² + 10⁻⁶)`; its gradient with respect to the pivot's feature maps `P^k`
//! is averaged over the maps' positions into weights `w_k`; the map is `ReLU(Σ_k w_k P^k)`,
//! bilinearly scaled (half-pixel centres) to the input's `T × 64` grid.
//!
//! Long recordings go through the network in the windows inference uses ([`ChunkConfig`]'s
//! default: 5-s windows, no overlap), so the map explains the very outputs `biseld infer`
//! reports. Windows are independent, so the gradient of the whole-span score with respect to
//! the recording's pivot (the windows' pivots side by side in time) is each window's own
//! gradient; the weights average over all of it, exactly as for one long input.
//!
//! The gradient comes from burn's autodiff: the inference network is forked onto the autodiff
//! device (batch norm keeps its running statistics, dropout stays off — the model's validation
//! state survives the fork), and the pivot is made a fresh leaf (`detach().require_grad()`)
//! inside the forward pass, so nothing before it is differentiated.

use burn::module::Module;
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Tensor, TensorData};
use thiserror::Error;

use super::predict::Predictor;
use crate::features::btff::{Features, N_BANDS, N_CHANNELS};
use crate::pipeline::accdoa::{N_CLASSES, N_OUTPUTS};
use crate::pipeline::chunk::{window_into, ChunkConfig};
use crate::CLASS_NAMES;

/// The smoothing term of the VAM score's norm (docs/CONVENTIONS.md §10): keeps the gradient
/// finite at v = 0.
pub const SCORE_EPS: f64 = 1e-6;

/// Which explanation to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VamRequest {
    /// Class index (docs/CONVENTIONS.md §3 order).
    pub class: usize,
    /// Output frames `start..end` (100 ms each, 0-based, end exclusive); `None`: all.
    pub span: Option<(usize, usize)>,
    /// Pivot, 1-based (Trinity module or CRNN block); `None`: the network's default.
    pub pivot: Option<usize>,
}

impl VamRequest {
    pub fn new(class: usize) -> Self {
        Self { class, span: None, pivot: None }
    }
}

/// A request that cannot be answered, or a backend failure.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum VamError {
    #[error("class {0} does not exist: give 0–11 or one of {names}", names = CLASS_NAMES.join(", "))]
    Class(usize),
    #[error(
        "the span {start}:{end} is not inside the recording's {frames} output frames \
         (100 ms each, 0-based, end exclusive): give START < END ≤ {frames}"
    )]
    Span { start: usize, end: usize, frames: usize },
    #[error("pivot {pivot} does not exist: this network has pivots 1–{max} ({kind})")]
    Pivot { pivot: usize, max: usize, kind: &'static str },
    #[error("the recording has no feature frames: give at least 20 ms of audio")]
    Empty,
    #[error("the network failed while explaining: {0}")]
    Backend(String),
}

/// A vector activation map and what it was computed from.
#[derive(Debug, Clone, PartialEq)]
pub struct Vam {
    pub class: usize,
    pub span: (usize, usize),
    pub pivot: usize,
    /// Feature frames T of the recording.
    pub frames: usize,
    /// `[T, 64]` row-major, ≥ 0, finite.
    pub map: Vec<f32>,
    /// `w_k`, one per pivot channel.
    pub weights: Vec<f32>,
    /// Pivot shape over the whole recording: `[C, T', F']`.
    pub pivot_shape: [usize; 3],
    /// `ReLU(Σ_k w_k P^k)` before scaling: `[T', F']`.
    pub coarse: Vec<f32>,
    /// The score the gradient is of.
    pub score: f64,
    /// The network's ACCDOA outputs `[ceil(T/5), 36]` from the same pass (they equal
    /// [`Predictor::outputs`] with the default chunking and mirror averaging off: the map
    /// explains the network on the recording as it is, not the ears-swapped pass that a
    /// mirror-averaged model adds).
    pub outputs: Vec<f32>,
}

impl Vam {
    /// The map's share of mass in each of the 64 bands (sums to 1; all 0 for an all-zero map).
    pub fn band_profile(&self) -> Vec<f64> {
        let mut p = vec![0.0f64; N_BANDS];
        for row in self.map.chunks(N_BANDS) {
            for (d, v) in p.iter_mut().zip(row) {
                *d += f64::from(*v);
            }
        }
        let total: f64 = p.iter().sum();
        if total > 0.0 {
            p.iter_mut().for_each(|v| *v /= total);
        }
        p
    }
}

/// The first maps of every pivot over a whole recording (thesis Fig. 6.9).
#[derive(Debug, Clone, PartialEq)]
pub struct LayerMaps {
    pub layers: Vec<LayerMap>,
}

/// `maps` feature maps of one pivot: `values` is `[maps, frames, bins]` row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct LayerMap {
    pub pivot: usize,
    /// Channels the pivot has in all.
    pub channels: usize,
    pub maps: usize,
    pub frames: usize,
    pub bins: usize,
    pub values: Vec<f32>,
}

impl LayerMap {
    /// Map `m` as `[frames, bins]`.
    pub fn map(&self, m: usize) -> &[f32] {
        let n = self.frames * self.bins;
        &self.values[m * n..(m + 1) * n]
    }
}

/// The VAM score (docs/CONVENTIONS.md §10) of ACCDOA outputs `[frames, 36]` for `class` over
/// output frames `span`, in f64.
pub fn span_score(outputs: &[f32], class: usize, span: (usize, usize)) -> f64 {
    outputs
        .chunks(N_OUTPUTS)
        .skip(span.0)
        .take(span.1.saturating_sub(span.0))
        .map(|f| {
            let v = crate::pipeline::accdoa::class_vector(f, class);
            (v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>() + SCORE_EPS).sqrt()
        })
        .sum()
}

fn backend<E: std::fmt::Debug>(e: E) -> VamError {
    VamError::Backend(format!("{e:?}"))
}

fn to_vec<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, VamError> {
    t.into_data().try_into_vec::<f32>().map_err(backend)
}

/// A pivot's maps of every window, side by side in time: `[C, Σ T_w, F]`.
fn stitch_time(windows: &[Vec<f32>], c: usize, tw: usize, f: usize) -> Vec<f32> {
    let n = windows.len();
    let mut out = vec![0.0f32; c * n * tw * f];
    for (w, data) in windows.iter().enumerate() {
        for k in 0..c {
            let src = &data[k * tw * f..(k + 1) * tw * f];
            let dst = (k * n * tw + w * tw) * f;
            out[dst..dst + tw * f].copy_from_slice(src);
        }
    }
    out
}

impl Predictor {
    fn check_pivot(&self, pivot: usize) -> Result<(), VamError> {
        let max = self.net.pivots();
        if pivot == 0 || pivot > max {
            let kind = match self.net {
                super::BiseldNet::Trinity(_) => "Trinity modules",
                super::BiseldNet::Crnn(_) => "CRNN blocks",
            };
            return Err(VamError::Pivot { pivot, max, kind });
        }
        Ok(())
    }

    /// Standardized windows of a recording with the default (inference) chunking.
    fn windows(&self, features: &Features) -> Result<(ChunkConfig, Vec<usize>, Vec<f32>), VamError> {
        if features.frames() == 0 {
            return Err(VamError::Empty);
        }
        let chunk = ChunkConfig::default();
        let mut x = features.as_slice().to_vec();
        self.file.header.standardization.apply(&mut x);
        let starts = chunk.window_starts(features.frames());
        Ok((chunk, starts, x))
    }

    /// The VAM of `req` on a recording's raw BTFF (docs/CONVENTIONS.md §10).
    pub fn vam(&self, features: &Features, req: &VamRequest) -> Result<Vam, VamError> {
        if req.class >= N_CLASSES {
            return Err(VamError::Class(req.class));
        }
        let pivot = req.pivot.unwrap_or_else(|| self.net.default_pivot());
        self.check_pivot(pivot)?;
        let (chunk, starts, x) = self.windows(features)?;
        let frames = features.frames();
        let n_out = chunk.output_frames(frames);
        let span = req.span.unwrap_or((0, n_out));
        if span.0 >= span.1 || span.1 > n_out {
            return Err(VamError::Span { start: span.0, end: span.1, frames: n_out });
        }

        let ad = self.device.clone().autodiff();
        let net = self.net.clone().fork(&ad);
        let per = chunk.window / chunk.ratio;
        let mut window = vec![0.0f32; N_CHANNELS * chunk.window * N_BANDS];
        let mut grad_sum: Vec<f64> = Vec::new();
        let mut pivots = Vec::with_capacity(starts.len());
        let mut shape = [0usize; 3];
        let mut outputs = Vec::with_capacity(n_out * N_OUTPUTS);
        let mut score = 0.0f64;
        for &s in &starts {
            window_into(&x, frames, s, chunk.window, &mut window);
            let input =
                Tensor::<4>::from_data(TensorData::new(window.clone(), [1, N_CHANNELS, chunk.window, N_BANDS]), &ad);
            let mut leaf = None;
            let y = net.forward_hooked(input, &mut |k, p| {
                if k != pivot {
                    return p;
                }
                let l = p.detach().require_grad();
                leaf = Some(l.clone());
                l
            });
            let leaf = leaf.ok_or_else(|| VamError::Backend(format!("pivot {pivot} was not reached")))?;
            let [_, c, tw, fw] = leaf.dims();
            shape = [c, tw, fw];
            if grad_sum.is_empty() {
                grad_sum = vec![0.0; c];
            }
            pivots.push(to_vec(leaf.clone().detach())?);
            let first = s / chunk.ratio;
            let (a, b) = (span.0.max(first), span.1.min(first + per));
            let out = to_vec(y.clone().detach())?;
            outputs.extend_from_slice(&out[..(n_out - first).min(per) * N_OUTPUTS]);
            if a >= b {
                continue;
            }
            let v = y.slice([0..1, a - first..b - first, 3 * req.class..3 * req.class + 3]);
            let s_w = (v.clone() * v).sum_dim(2).add_scalar(SCORE_EPS).sqrt().sum();
            let grads = s_w.backward();
            score += f64::from(to_vec(s_w.detach())?[0]);
            let g = leaf.grad(&grads).ok_or_else(|| VamError::Backend("the pivot got no gradient".into()))?;
            for (d, v) in grad_sum.iter_mut().zip(to_vec(g.sum_dim(3).sum_dim(2))?) {
                *d += f64::from(v);
            }
        }

        let [c, tw, fw] = shape;
        let t_all = tw * starts.len();
        let stitched = stitch_time(&pivots, c, tw, fw);
        let positions = (t_all * fw) as f64;
        let weights: Vec<f32> = grad_sum.iter().map(|g| (g / positions) as f32).collect();
        let mut coarse = vec![0.0f32; t_all * fw];
        for (k, w) in weights.iter().enumerate() {
            if *w == 0.0 {
                continue;
            }
            for (d, p) in coarse.iter_mut().zip(&stitched[k * t_all * fw..(k + 1) * t_all * fw]) {
                *d += w * p;
            }
        }
        coarse.iter_mut().for_each(|v| *v = if v.is_finite() { v.max(0.0) } else { 0.0 });
        let map = self.upsample(&coarse, [t_all, fw], [chunk.window * starts.len(), N_BANDS], frames)?;
        Ok(Vam {
            class: req.class,
            span,
            pivot,
            frames,
            map,
            weights,
            pivot_shape: [c, t_all, fw],
            coarse,
            score,
            outputs,
        })
    }

    /// Bilinear scaling (half-pixel centres, as Grad-CAM's image resize) of `[h, w]` to
    /// `size`, cropped to the first `keep` rows.
    fn upsample(&self, map: &[f32], [h, w]: [usize; 2], size: [usize; 2], keep: usize) -> Result<Vec<f32>, VamError> {
        let t = Tensor::<4>::from_data(TensorData::new(map.to_vec(), [1, 1, h, w]), &self.device);
        let opts = InterpolateOptions::new(InterpolateMode::Bilinear).with_align_corners(false).with_output_size(size);
        let mut out = to_vec(interpolate(t, opts))?;
        out.truncate(keep * size[1]);
        out.iter_mut().for_each(|v| *v = if v.is_finite() { v.max(0.0) } else { 0.0 });
        Ok(out)
    }

    /// The first `maps` feature maps of every pivot over a whole recording (default chunking).
    pub fn layer_maps(&self, features: &Features, maps: usize) -> Result<LayerMaps, VamError> {
        let (chunk, starts, x) = self.windows(features)?;
        let frames = features.frames();
        let n = self.net.pivots();
        let mut per_pivot: Vec<Vec<Vec<f32>>> = vec![Vec::new(); n];
        let mut shapes = vec![[0usize; 4]; n];
        let mut window = vec![0.0f32; N_CHANNELS * chunk.window * N_BANDS];
        for &s in &starts {
            window_into(&x, frames, s, chunk.window, &mut window);
            let input = Tensor::<4>::from_data(
                TensorData::new(window.clone(), [1, N_CHANNELS, chunk.window, N_BANDS]),
                &self.device,
            );
            let mut kept: Vec<Option<Tensor<4>>> = vec![None; n];
            let _ = self.net.forward_hooked(input, &mut |k, p| {
                let [_, c, _, _] = p.dims();
                kept[k - 1] = Some(p.clone().narrow(1, 0, maps.min(c)));
                shapes[k - 1][0] = c;
                p
            });
            for (k, t) in kept.into_iter().enumerate() {
                let t = t.ok_or_else(|| VamError::Backend(format!("pivot {} was not reached", k + 1)))?;
                let [_, m, tw, fw] = t.dims();
                shapes[k][1..].copy_from_slice(&[m, tw, fw]);
                per_pivot[k].push(to_vec(t)?);
            }
        }
        let layers = per_pivot
            .iter()
            .zip(&shapes)
            .enumerate()
            .map(|(k, (wins, &[c, m, tw, fw]))| LayerMap {
                pivot: k + 1,
                channels: c,
                maps: m,
                frames: tw * wins.len(),
                bins: fw,
                values: stitch_time(wins, m, tw, fw),
            })
            .collect();
        Ok(LayerMaps { layers })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::btff::BtffConfig;
    use crate::model::{BiseldNet, ModelConfig, ModelFile, ModelHeader, Standardization};
    use burn::module::Param;
    use burn::tensor::Device;

    /// A seeded random-init network (batch-norm running statistics 0 / 1) as a predictor.
    fn predictor(preset: &str, edit: impl FnOnce(BiseldNet) -> BiseldNet) -> Predictor {
        let dev = Device::flex();
        dev.seed(7);
        let cfg = ModelConfig::preset(preset).unwrap();
        let net = edit(cfg.init(&dev));
        let header = ModelHeader::new(cfg, BtffConfig::default(), Standardization::default());
        let file = ModelFile::from_model(header, &net).unwrap();
        Predictor::from_bytes(&file.to_bytes(), dev).unwrap()
    }

    /// Smooth, seeded "features": a few moving blobs, so every map has structure.
    fn features(frames: usize) -> Features {
        let mut d = vec![0.0f32; N_CHANNELS * frames * N_BANDS];
        for c in 0..N_CHANNELS {
            for t in 0..frames {
                for b in 0..N_BANDS {
                    let (tf, bf, cf) = (t as f32, b as f32, c as f32);
                    d[(c * frames + t) * N_BANDS + b] =
                        (tf * 0.07 + bf * 0.21 + cf).sin() * 1.5 + (tf * 0.013 * (cf + 1.0)).cos();
                }
            }
        }
        Features::from_raw(d).unwrap()
    }

    #[test]
    fn vam_is_deterministic_finite_nonnegative_and_shaped() {
        let p = predictor("trinity-lite", |n| n);
        let f = features(300); // two windows, the second mostly padding
        let req = VamRequest { class: 3, span: Some((10, 55)), pivot: None };
        let a = p.vam(&f, &req).unwrap();
        let b = p.vam(&f, &req).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.pivot, 8);
        assert_eq!(a.map.len(), 300 * N_BANDS);
        assert_eq!(a.pivot_shape, [64, 100, 8]); // lite module 8: 64 channels, T/5, 8 bins
        assert!(a.map.iter().all(|v| v.is_finite() && *v >= 0.0));
        assert!(a.map.iter().any(|v| *v > 0.0), "a random network still looks somewhere");
        assert!((a.band_profile().iter().sum::<f64>() - 1.0).abs() < 1e-9);
        // The pass runs the inference network: its outputs are the predictor's own
        // (batch norm used its running statistics, not the batch's).
        let want = p.outputs(&f, &ChunkConfig::default()).unwrap();
        assert_eq!(a.outputs.len(), want.len());
        let diff = a.outputs.iter().zip(&want).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
        assert!(diff < 1e-5, "autodiff pass differs from inference by {diff}");
        assert!((a.score - span_score(&want, 3, (10, 55))).abs() < 1e-3);
    }

    /// A class whose output weights are all zero has v_c ≡ 0: the gradient is exactly zero
    /// (the smoothed norm's derivative at 0 is 0), so is the VAM, with no NaN.
    #[test]
    fn a_zeroed_class_head_gives_an_all_zero_map() {
        let class = 5;
        let p = predictor("crnn", |net| match net {
            BiseldNet::Crnn(mut m) => {
                let w = m.head.out.weight.val();
                let [d, o] = w.dims();
                let mut mask = vec![1.0f32; d * o];
                for r in 0..d {
                    for j in 3 * class..3 * class + 3 {
                        mask[r * o + j] = 0.0;
                    }
                }
                let mask = Tensor::<2>::from_data(TensorData::new(mask, [d, o]), &w.device());
                m.head.out.weight = Param::from_tensor(w * mask);
                let bias = m.head.out.bias.take().unwrap().val();
                let mut bm = vec![1.0f32; o];
                bm[3 * class..3 * class + 3].fill(0.0);
                let bm = Tensor::<1>::from_data(TensorData::new(bm, [o]), &bias.device());
                m.head.out.bias = Some(Param::from_tensor(bias * bm));
                BiseldNet::Crnn(m)
            }
            _ => unreachable!(),
        });
        let f = features(250);
        let v = p.vam(&f, &VamRequest::new(class)).unwrap();
        assert_eq!(v.pivot, 5, "the CRNN's default pivot is its last block");
        assert!(v.weights.iter().all(|w| *w == 0.0));
        assert!(v.map.iter().all(|x| *x == 0.0));
        assert!(v.band_profile().iter().all(|x| *x == 0.0));
        // Another class of the same network is not zero.
        let other = p.vam(&f, &VamRequest::new(0)).unwrap();
        assert!(other.weights.iter().any(|w| *w != 0.0));
    }

    /// The autodiff weights are the real derivative: adding ε to pivot channel k everywhere
    /// changes the score by ε · Σ_ij ∂score/∂P^k_ij = ε · w_k · T'F' (central differences
    /// through the inference network's hooked forward pass).
    #[test]
    fn weights_match_finite_differences() {
        let p = predictor("trinity-lite", |n| n);
        let f = features(250);
        let span = (5, 40);
        let req = VamRequest { class: 2, span: Some(span), pivot: Some(4) };
        let v = p.vam(&f, &req).unwrap();
        let [_, t, fb] = v.pivot_shape;
        let mut x = f.as_slice().to_vec();
        p.file.header.standardization.apply(&mut x);
        let score_with = |k: usize, eps: f32| {
            let input = Tensor::<4>::from_data(TensorData::new(x.clone(), [1, N_CHANNELS, 250, N_BANDS]), &p.device);
            let y = p.net.forward_hooked(input, &mut |j, m| {
                if j != 4 {
                    return m;
                }
                let [_, c, _, _] = m.dims();
                let mut bump = vec![0.0f32; c];
                bump[k] = eps;
                m + Tensor::<1>::from_data(TensorData::new(bump, [c]), &p.device).reshape([1, c, 1, 1])
            });
            span_score(&y.into_data().try_into_vec::<f32>().unwrap(), 2, span)
        };
        // The three most influential channels.
        let mut order: Vec<usize> = (0..v.weights.len()).collect();
        order.sort_by(|a, b| v.weights[*b].abs().total_cmp(&v.weights[*a].abs()));
        for &k in &order[..3] {
            let eps = 1e-2;
            let fd = (score_with(k, eps) - score_with(k, -eps)) / (2.0 * f64::from(eps));
            let ad = f64::from(v.weights[k]) * (t * fb) as f64;
            assert!((fd - ad).abs() < 0.05 * ad.abs() + 1e-3, "channel {k}: autodiff {ad}, finite differences {fd}");
        }
    }

    #[test]
    fn bad_requests_are_named_errors() {
        let p = predictor("crnn", |n| n);
        let f = features(100); // 20 output frames
        assert_eq!(p.vam(&f, &VamRequest::new(12)), Err(VamError::Class(12)));
        let span = VamRequest { class: 0, span: Some((5, 21)), pivot: None };
        assert_eq!(p.vam(&f, &span), Err(VamError::Span { start: 5, end: 21, frames: 20 }));
        let empty = VamRequest { class: 0, span: Some((4, 4)), pivot: None };
        assert!(matches!(p.vam(&f, &empty), Err(VamError::Span { .. })));
        let pivot = VamRequest { class: 0, span: None, pivot: Some(6) };
        let e = p.vam(&f, &pivot).unwrap_err();
        assert_eq!(e, VamError::Pivot { pivot: 6, max: 5, kind: "CRNN blocks" });
        assert!(e.to_string().contains("pivots 1–5"));
        assert_eq!(p.vam(&Features::from_raw(vec![]).unwrap(), &VamRequest::new(0)), Err(VamError::Empty));
    }

    #[test]
    fn layer_maps_cover_every_pivot() {
        let p = predictor("trinity-lite", |n| n);
        let f = features(260);
        let l = p.layer_maps(&f, 16).unwrap();
        assert_eq!(l.layers.len(), 10);
        assert_eq!((l.layers[0].channels, l.layers[0].maps, l.layers[0].frames, l.layers[0].bins), (24, 16, 500, 64));
        assert_eq!((l.layers[7].frames, l.layers[7].bins), (100, 8));
        assert!(l.layers.iter().all(|m| m.values.iter().all(|v| v.is_finite() && *v >= 0.0)));
        // The maps are the pivots the VAM uses.
        let v = p.vam(&f, &VamRequest { class: 0, span: None, pivot: Some(8) }).unwrap();
        assert_eq!(v.pivot_shape[1..], [l.layers[7].frames, l.layers[7].bins]);
    }
}

use burn::module::{Module, Param, RunningState};
use burn::nn::BatchNorm;
use burn::tensor::{Device, Distribution, Tensor, TensorData};

use super::InferNet;
use crate::model::{BiseldNet, CrnnConfig, ModelConfig, TrinityNetConfig};

/// Batch-norm statistics a trained network has (nonzero means, variances far from 1, γ ≠ 1,
/// β ≠ 0), so that folding them is really tested.
fn trained_looking(norm: &mut BatchNorm) {
    let dev = norm.gamma.val().device();
    let c = norm.gamma.dims()[0];
    let u = |lo: f64, hi: f64| Tensor::<1>::random([c], Distribution::Uniform(lo, hi), &dev);
    norm.gamma = Param::from_tensor(u(0.5, 1.5));
    norm.beta = Param::from_tensor(u(-0.3, 0.3));
    norm.running_mean = RunningState::new(u(-0.5, 0.5));
    norm.running_var = RunningState::new(u(0.2, 3.0));
}

fn with_trained_norms(mut net: BiseldNet) -> BiseldNet {
    match &mut net {
        BiseldNet::Trinity(n) => {
            trained_looking(&mut n.stem.norm);
            for m in &mut n.modules {
                for d in std::iter::once(&mut m.branch1).chain(&mut m.branch2).chain(&mut m.branch3) {
                    trained_looking(&mut d.norm);
                }
                if let Some(p) = &mut m.skip {
                    trained_looking(&mut p.norm);
                }
            }
        }
        BiseldNet::Crnn(n) => n.blocks.iter_mut().for_each(|b| trained_looking(&mut b.norm)),
    }
    net
}

/// The largest |engine − burn| over `n` random windows of `w` frames, and the outputs' size.
fn worst_difference(net: &BiseldNet, n: usize, w: usize) -> (f32, usize) {
    let dev = Device::flex();
    let x = Tensor::<4>::random([n, 8, w, 64], Distribution::Normal(0.0, 1.0), &dev);
    let flat = x.clone().into_data().try_into_vec::<f32>().unwrap();
    let want = net.forward(x).into_data().try_into_vec::<f32>().unwrap();
    let got = InferNet::new(net).expect("the plan covers the preset").forward(&flat, n).expect("runs");
    assert_eq!(got.len(), want.len());
    (got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max), got.len())
}

#[test]
fn trinity_lite_equals_burns_forward() {
    let dev = Device::flex();
    let net = with_trained_norms(ModelConfig::Trinity(TrinityNetConfig::lite()).init(&dev).valid());
    // A full 5-s window (every pool, 64 tiles of the first module) and a short one (the live
    // view's), two windows per batch.
    for w in [250, 25] {
        let (worst, len) = worst_difference(&net, 2, w);
        assert_eq!(len, 2 * (w / 5) * 36);
        assert!(worst < 1e-4, "window {w}: max |engine − burn| = {worst}");
    }
}

#[test]
fn crnn_and_a_narrow_trinity_equal_burns_forward() {
    let dev = Device::flex();
    let crnn = ModelConfig::Crnn(CrnnConfig { filters: 16, modules: 5, gru: vec![12, 8], fc: vec![10], dropout: 0.0 });
    // Channel counts that leave partial weight panels everywhere (13 → 4, 4, 5 per branch).
    let odd = TrinityNetConfig {
        stem: 7,
        channels: [13, 13, 14, 14, 15, 15, 17, 17, 19, 19],
        gru: vec![9],
        fc: vec![],
        dropout: 0.0,
    };
    for cfg in [crnn, ModelConfig::Trinity(odd)] {
        let net = with_trained_norms(cfg.init(&dev).valid());
        let (worst, _) = worst_difference(&net, 3, 50);
        assert!(worst < 1e-4, "{cfg:?}: max |engine − burn| = {worst}");
    }
}

#[test]
fn bad_batches_are_errors() {
    let dev = Device::flex();
    let net = ModelConfig::Trinity(TrinityNetConfig::lite()).init(&dev).valid();
    let plan = InferNet::new(&net).unwrap();
    assert!(plan.forward(&[0.0; 100], 1).unwrap_err().contains("not 1 windows"));
    assert!(plan.forward(&[], 0).is_err());
    // Shorter than the time pool: refused, no panic.
    let e = plan.forward(&vec![0.0; 8 * 4 * 64], 1).unwrap_err();
    assert!(e.contains("too short"), "{e}");
    let mut nan = vec![0.0; 8 * 25 * 64];
    nan[7] = f32::NAN;
    assert!(plan.forward(&nan, 1).unwrap_err().contains("non-finite"));
    // A window the burn path also takes: the same number of outputs.
    let ok = plan.forward(&vec![0.25; 8 * 25 * 64], 1).unwrap();
    let x = Tensor::<4>::from_data(TensorData::new(vec![0.25f32; 8 * 25 * 64], [1, 8, 25, 64]), &dev);
    assert_eq!(ok.len(), net.forward(x).dims().iter().product::<usize>());
}

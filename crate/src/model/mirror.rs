//! Left–right mirroring in the network's own (standardized) units: the training
//! augmentation (`biseld train --mirror`) and the mirror-averaged prediction
//! ([`crate::model::Predictor`] when the model file asks for it). Both rest on
//! [`crate::features::btff::MIRROR`], the exact map from a recording's BTFF to that of the same
//! recording with the ears swapped.

use serde::{Deserialize, Serialize};

use super::Standardization;
use crate::features::btff::N_CHANNELS;

/// The left–right mirror of standardized features and ACCDOA vectors: what the features and
/// targets (or outputs) would be had every source been at azimuth −θ instead of θ ([`crate::features::btff::MIRROR`]
/// on the features; the targets' x, the +90° axis, changes sign).
/// For a left–right symmetric HRTF set (the shipped MIT KEMAR one is: a render at −θ is the
/// render at θ with the ears swapped, to the bit) the mirrored scene is as real as the
/// original, so the augmentation doubles the directions seen without any new rendering, and
/// asks the network for the symmetry it should have: a sound equal in both ears is in the
/// median plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mirror {
    /// Mirrored channel c = `scale[c]` · channel `btff::MIRROR[c].0` + `shift[c]` (standardized).
    pub scale: [f32; N_CHANNELS],
    pub shift: [f32; N_CHANNELS],
}

impl Mirror {
    /// The mirror for features standardized with `st` (per-channel mean and std): raw
    /// r = σ·z + μ, so z′_c = (±σ_s·z_s + (±μ_s) − μ_c) / σ_c.
    pub fn new(st: &Standardization) -> Self {
        let (mut scale, mut shift) = ([0.0; N_CHANNELS], [0.0; N_CHANNELS]);
        for (c, &(s, neg)) in crate::features::btff::MIRROR.iter().enumerate() {
            let sign = if neg { -1.0 } else { 1.0 };
            let (ms, ss, mc, sc) = (st.mean[s], st.std[s], st.mean[c], st.std[c]);
            scale[c] = sign * ss / sc;
            shift[c] = (sign * ms - mc) / sc;
        }
        Self { scale, shift }
    }

    /// Mirrors standardized features `[8, T, 64]` into `out` (same length).
    pub fn features_into(&self, z: &[f32], out: &mut Vec<f32>) {
        let plane = z.len() / N_CHANNELS;
        out.clear();
        for (c, &(s, _)) in crate::features::btff::MIRROR.iter().enumerate() {
            let (a, b) = (self.scale[c], self.shift[c]);
            out.extend(z[s * plane..(s + 1) * plane].iter().map(|&v| a * v + b));
        }
    }

    /// Mirrors ACCDOA vectors `[frames, 36]` (targets or outputs): x (the +90° axis) of every
    /// class negated.
    pub fn accdoa_into(y: &[f32], out: &mut Vec<f32>) {
        out.clear();
        out.extend(y.iter().enumerate().map(|(i, &v)| if i % 3 == 0 { -v } else { v }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::labels::LabelRow;
    use crate::features::btff::N_BANDS;
    use crate::pipeline::accdoa;
    use crate::rng::SplitMix64;

    #[test]
    fn the_standardized_mirror_is_the_mirror_of_the_raw_features_standardized() {
        // Raw features of any values (btff's own test shows `mirrored` is the BTFF of the
        // swapped ears); a standardization not symmetric between the ears, as a fitted one
        // never is.
        let mut rng = SplitMix64(11);
        let raw: Vec<f32> = (0..N_CHANNELS * 30 * N_BANDS).map(|_| 40.0 * (rng.unit() as f32 - 0.5)).collect();
        let f = crate::features::btff::Features::from_raw(raw).unwrap();
        let st = Standardization {
            mean: vec![-100.0, -90.0, 0.1, -0.2, 0.05, 1.5, -110.0, -105.0],
            std: vec![18.0, 20.0, 4.0, 4.5, 0.6, 7.0, 13.0, 12.0],
        };
        let (mut z, mut want) = (f.as_slice().to_vec(), f.mirrored().into_vec());
        st.apply(&mut z);
        st.apply(&mut want);
        let mut got = Vec::new();
        Mirror::new(&st).features_into(&z, &mut got);
        assert_eq!(got.len(), want.len());
        let worst = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "standardized mirror off by {worst}");
        // Mirroring twice gives the features back.
        let mut back = Vec::new();
        Mirror::new(&st).features_into(&got, &mut back);
        let worst = z.iter().zip(&back).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-4, "mirror twice moved a value by {worst}");
    }

    #[test]
    fn mirrored_targets_point_to_minus_the_azimuth() {
        let rows: Vec<LabelRow> = [(0u32, 3u8, 40, 20), (0, 7, -120, -10), (1, 3, 180, 45)]
            .iter()
            .map(|&(frame, class, azimuth, elevation)| LabelRow { frame, class, azimuth, elevation })
            .collect();
        let y = accdoa::encode(&rows, 2);
        let mut m = Vec::new();
        Mirror::accdoa_into(&y, &mut m);
        let got = accdoa::decode(&m, 0, 0.5);
        assert_eq!(got.len(), rows.len());
        for r in &rows {
            let g = got.iter().find(|g| g.frame == r.frame && g.class == r.class).expect("same frames and classes");
            let want = crate::geometry::Direction::new(-r.azimuth as f32, r.elevation as f32);
            let back = crate::geometry::Direction::new(g.azimuth as f32, g.elevation as f32);
            assert!(want.angle_to(back) < 1e-3, "{r:?} mirrored to {g:?}");
        }
    }
}

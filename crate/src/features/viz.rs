//! Plain visualisation helpers shared by the CLI's PNGs and the browser's canvases:
//! a perceptually uniform, colour-blind-safe colour map (viridis) and heatmap rasterizing.
//! No drawing backend here: callers put the RGBA bytes where they need them.

/// The viridis colour map (matplotlib's, CC0), sampled at 10 even anchors and interpolated.
const VIRIDIS: [[f32; 3]; 10] = [
    [68.0, 1.0, 84.0],
    [72.0, 40.0, 120.0],
    [62.0, 73.0, 137.0],
    [49.0, 104.0, 142.0],
    [38.0, 130.0, 142.0],
    [31.0, 158.0, 137.0],
    [53.0, 183.0, 121.0],
    [110.0, 206.0, 88.0],
    [181.0, 222.0, 43.0],
    [253.0, 231.0, 37.0],
];

/// Viridis colour for `t` in [0, 1] (clamped; NaN maps to 0).
pub fn viridis(t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let a = x - i as f32;
    let mut out = [0u8; 3];
    for (c, o) in out.iter_mut().enumerate() {
        *o = (VIRIDIS[i][c] * (1.0 - a) + VIRIDIS[i + 1][c] * a).round() as u8;
    }
    out
}

/// A robust colour range of `values`: the 1st–99th percentile, or ±the 99th percentile of
/// |x| when `symmetric` (for signed maps: ITD, ILD, V). Never empty, never NaN.
pub fn color_range(values: &[f32], symmetric: bool) -> (f32, f32) {
    let mut v: Vec<f32> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    let pct = |v: &mut Vec<f32>, p: f64| {
        let k = ((v.len() - 1) as f64 * p).round() as usize;
        *v.select_nth_unstable_by(k, f32::total_cmp).1
    };
    let (lo, hi) = if symmetric {
        let mut a: Vec<f32> = v.iter().map(|x| x.abs()).collect();
        let m = pct(&mut a, 0.99);
        (-m, m)
    } else {
        (pct(&mut v, 0.01), pct(&mut v, 0.99))
    };
    if hi - lo > 1e-6 {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    }
}

/// Rasterizes a `[frames, bands]` map (row-major) into `width × height` RGBA pixels:
/// time runs left to right, the lowest band is at the bottom. Each pixel takes the nearest
/// frame and band (frames are subsampled when there are more than pixels).
///
/// Colours come from a table of [`LUT_STEPS`] viridis samples (within one level of 255 of
/// [`viridis`] itself, tested) and the frame of each column is computed once: drawing the
/// eight live sub-maps per result was the page's largest main-thread cost (46 % of its busy
/// time, `bench/live_profile.mjs`) with a colour-map evaluation and two divisions a pixel.
pub fn heatmap_rgba(
    values: &[f32],
    frames: usize,
    bands: usize,
    width: usize,
    height: usize,
    range: (f32, f32),
) -> Vec<u8> {
    let mut out = vec![0u8; width * height * 4];
    if frames == 0 || bands == 0 || width == 0 || height == 0 {
        return out;
    }
    let lut: Vec<[u8; 4]> = (0..LUT_STEPS)
        .map(|k| {
            let [r, g, b] = viridis((k as f32 + 0.5) / LUT_STEPS as f32);
            [r, g, b, 255]
        })
        .collect();
    let scale = LUT_STEPS as f32 / (range.1 - range.0);
    let cols: Vec<usize> = (0..width).map(|x| (x * frames) / width * bands).collect();
    for (y, row) in out.chunks_exact_mut(width * 4).enumerate() {
        let b = ((height - 1 - y) * bands) / height;
        for (px, &col) in row.chunks_exact_mut(4).zip(&cols) {
            let v = (values[col + b] - range.0) * scale;
            // NaN → 0 like `viridis`; `as usize` saturates below 0.
            let k = if v.is_nan() { 0 } else { (v as usize).min(LUT_STEPS - 1) };
            px.copy_from_slice(&lut[k]);
        }
    }
    out
}

/// Steps of the colour table of [`heatmap_rgba`].
pub const LUT_STEPS: usize = 2048;

/// Rasterizes a heat map over a base map (both `[frames, bands]`, same grid): the base in
/// grey levels over `base_range`, the heat in viridis with opacity rising from 0 at heat 0 to
/// 0.8 at `heat_max` — the VAM overlay of the CLI's PNG and the browser's canvas.
#[allow(clippy::too_many_arguments)]
pub fn overlay_rgba(
    base: &[f32],
    heat: &[f32],
    frames: usize,
    bands: usize,
    width: usize,
    height: usize,
    base_range: (f32, f32),
    heat_max: f32,
) -> Vec<u8> {
    let mut out = vec![0u8; width * height * 4];
    if frames == 0 || bands == 0 || width == 0 || height == 0 || heat.len() != base.len() {
        return out;
    }
    let span = base_range.1 - base_range.0;
    let hmax = if heat_max > 0.0 && heat_max.is_finite() { heat_max } else { 1.0 };
    for y in 0..height {
        let b = ((height - 1 - y) * bands) / height;
        for x in 0..width {
            let i = ((x * frames) / width) * bands + b;
            let g = {
                let t = (base[i] - base_range.0) / span;
                (if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) } * 200.0 + 30.0)
            };
            let h = if heat[i].is_finite() { (heat[i] / hmax).clamp(0.0, 1.0) } else { 0.0 };
            let a = 0.8 * h;
            let c = viridis(h);
            let o = (y * width + x) * 4;
            for k in 0..3 {
                out[o + k] = (g * (1.0 - a) + f32::from(c[k]) * a).round() as u8;
            }
            out[o + 3] = 255;
        }
    }
    out
}

/// One colour per class (docs/CONVENTIONS.md §3 order) for markers, bars and tracks: the eight
/// Okabe–Ito colours (chosen to stay distinct under the common colour-vision deficiencies) and
/// four more from Paul Tol's muted scheme. The UI never relies on colour alone: every marker
/// and bar also carries the class's short label ([`CLASS_SHORT`]).
pub const CLASS_COLORS: [&str; 12] = [
    "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00", "#CC79A7", "#882255", "#44AA99", "#999933",
    "#332288", "#AA4499",
];

/// Short labels of the classes (two or three letters) drawn beside markers and bars.
pub const CLASS_SHORT: [&str; 12] = ["AL", "BB", "CG", "CR", "DG", "FSc", "FSp", "FI", "KN", "MSc", "MSp", "PH"];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_ends_and_monotone_lightness() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(f32::NAN), viridis(0.0));
        // Perceptual ordering: luma rises monotonically along the map.
        let luma = |c: [u8; 3]| 0.299 * f32::from(c[0]) + 0.587 * f32::from(c[1]) + 0.114 * f32::from(c[2]);
        let l: Vec<f32> = (0..=100).map(|i| luma(viridis(i as f32 / 100.0))).collect();
        assert!(l.windows(2).all(|w| w[1] >= w[0] - 0.5));
    }

    #[test]
    fn ranges_are_robust() {
        let mut v: Vec<f32> = (0..1000).map(|i| i as f32).collect();
        v.push(f32::NAN);
        v.push(1e9);
        let (lo, hi) = color_range(&v, false);
        assert!((lo - 10.0).abs() < 2.0 && hi < 1001.0, "{lo} {hi}");
        assert_eq!(color_range(&[2.0; 5], false), (1.5, 2.5));
        let (a, b) = color_range(&[-3.0, 1.0, 2.0], true);
        assert_eq!(a, -b);
    }

    #[test]
    fn heatmap_colours_are_within_one_level_of_viridis() {
        let (frames, bands) = (97, 13);
        let mut seed = 5u64;
        let mut values: Vec<f32> = (0..frames * bands)
            .map(|_| {
                seed = crate::rng::lcg(seed);
                ((seed >> 33) as f32 / (1u64 << 31) as f32) * 1.4 - 0.2 // beyond the range too
            })
            .collect();
        values[3] = f32::NAN;
        let (w, h) = (50, 26);
        let img = heatmap_rgba(&values, frames, bands, w, h, (0.0, 1.0));
        for y in 0..h {
            for x in 0..w {
                let v = values[(x * frames) / w * bands + ((h - 1 - y) * bands) / h];
                let want = viridis(v);
                let got = &img[(y * w + x) * 4..(y * w + x) * 4 + 4];
                for c in 0..3 {
                    assert!(got[c].abs_diff(want[c]) <= 1, "pixel ({x}, {y}) value {v}: {got:?} vs {want:?}");
                }
                assert_eq!(got[3], 255);
            }
        }
    }

    #[test]
    fn heatmap_orientation() {
        // 2 frames × 2 bands: band 1 of frame 1 is the maximum → top-right pixel is yellow.
        let v = [0.0, 0.0, 0.0, 1.0];
        let img = heatmap_rgba(&v, 2, 2, 2, 2, (0.0, 1.0));
        assert_eq!(&img[4..8], &[253, 231, 37, 255]);
        assert_eq!(&img[8..12], &[68, 1, 84, 255]);
    }

    #[test]
    fn overlay_is_grey_where_cold_and_coloured_where_hot() {
        // 2 frames × 1 band: the base is the same, the heat is 0 then maximal.
        let img = overlay_rgba(&[0.5, 0.5], &[0.0, 2.0], 2, 1, 2, 1, (0.0, 1.0), 2.0);
        assert_eq!(&img[0..4], &[130, 130, 130, 255]);
        let hot = &img[4..8];
        let want = viridis(1.0);
        for k in 0..3 {
            let mix = (130.0 * 0.2 + f32::from(want[k]) * 0.8).round() as u8;
            assert_eq!(hot[k], mix);
        }
        // NaN heat or a zero maximum never produce garbage.
        let img = overlay_rgba(&[0.5], &[f32::NAN], 1, 1, 1, 1, (0.0, 1.0), 0.0);
        assert_eq!(&img[0..4], &[130, 130, 130, 255]);
    }
}

//! PNG figures with plotters: heatmaps with time and frequency axes and a colour bar.
//! Pixels come from the library's `viz` (the same colours the browser draws).

use std::io::Cursor;
use std::sync::Once;

use anyhow::{anyhow, Context as _};
use biseld::features::btff::{self, Btff, BtffConfig, Features, N_BANDS};
use biseld::features::viz;
use plotters::coord::Shift;
use plotters::prelude::*;

static FONT: Once = Once::new();

/// Registers the bundled DejaVu Sans (see ATTRIBUTION.md) as plotters' "sans-serif".
pub fn fonts() {
    FONT.call_once(|| {
        // The font is compiled in and known to be valid; a failure here is a build defect.
        if plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../assets/DejaVuSans.ttf"),
        )
        .is_err()
        {
            eprintln!("warning: the bundled font did not load; figure text will be missing");
        }
    });
}

/// One heatmap panel's data.
pub struct Panel<'a> {
    pub title: String,
    /// `[frames, bands]` row-major.
    pub values: &'a [f32],
    pub frames: usize,
    /// Centre frequency (Hz) of each band, for the y axis.
    pub band_hz: &'a [f64],
    pub unit: &'a str,
    pub range: (f32, f32),
    /// Seconds per frame (0.02 for the BTFF).
    pub frame_s: f64,
    /// The y axis's title ("frequency (Hz)" for BTFF sub-maps).
    pub y_desc: &'a str,
    /// A heat map `[frames, bands]` drawn over the values, and its maximum; the colour bar
    /// then shows the heat (see `viz::overlay_rgba`).
    pub overlay: Option<(&'a [f32], f32)>,
}

pub fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e:?}")
}

/// Draws one panel (map + colour bar) into `area`.
pub fn draw_panel(area: &DrawingArea<BitMapBackend<'_>, Shift>, p: &Panel<'_>) -> anyhow::Result<()> {
    let (w, _) = area.dim_in_pixel();
    let (map_area, bar_area) = area.split_horizontally(w.saturating_sub(90));
    let bands = p.band_hz.len();
    let dur = (p.frames.max(1) as f64) * p.frame_s;
    let mut chart = ChartBuilder::on(&map_area)
        .caption(&p.title, ("sans-serif", 16))
        .margin(6)
        .x_label_area_size(34)
        .y_label_area_size(56)
        .build_cartesian_2d(0f64..dur, 0f64..bands as f64)
        .map_err(err)?;
    let hz = p.band_hz.to_vec();
    let fmt_y = move |b: &f64| {
        let i = (b.floor().max(0.0) as usize).min(hz.len().saturating_sub(1));
        let f = hz.get(i).copied().unwrap_or(0.0);
        if f >= 1000.0 {
            format!("{:.1}k", f / 1000.0)
        } else {
            format!("{f:.0}")
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("time (s)")
        .y_desc(p.y_desc)
        .y_labels(6)
        .y_label_formatter(&fmt_y)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(err)?;
    let plot = chart.plotting_area().strip_coord_spec();
    let (pw, ph) = plot.dim_in_pixel();
    let img = match p.overlay {
        Some((heat, max)) => viz::overlay_rgba(p.values, heat, p.frames, bands, pw as usize, ph as usize, p.range, max),
        None => viz::heatmap_rgba(p.values, p.frames, bands, pw as usize, ph as usize, p.range),
    };
    for y in 0..ph as usize {
        for x in 0..pw as usize {
            let o = (y * pw as usize + x) * 4;
            plot.draw_pixel((x as i32, y as i32), &RGBColor(img[o], img[o + 1], img[o + 2])).map_err(err)?;
        }
    }
    // Colour bar.
    let (lo, hi) = match p.overlay {
        Some((_, max)) => (0.0, f64::from(if max > 0.0 { max } else { 1.0 })),
        None => (f64::from(p.range.0), f64::from(p.range.1)),
    };
    let mut bar = ChartBuilder::on(&bar_area)
        .margin_top(28)
        .margin_bottom(40)
        .margin_right(6)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..1f64, lo..hi)
        .map_err(err)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(5)
        .y_desc(p.unit)
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(err)?;
    let steps = 100;
    bar.draw_series((0..steps).map(|i| {
        let a = lo + (hi - lo) * i as f64 / steps as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / steps as f64;
        let [r, g, bl] = viz::viridis(((i as f32) + 0.5) / steps as f32);
        Rectangle::new([(0.0, a), (1.0, b)], RGBColor(r, g, bl).filled())
    }))
    .map_err(err)?;
    Ok(())
}

/// Encodes an RGB buffer as PNG.
pub fn encode_png(rgb: Vec<u8>, w: u32, h: u32) -> anyhow::Result<Vec<u8>> {
    let img = image::RgbImage::from_raw(w, h, rgb).context("image buffer has the wrong size")?;
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).context("PNG encoding failed")?;
    Ok(out.into_inner())
}

/// The eight BTFF sub-maps in the thesis's layout (a1 a2 / b1 b2 / c1 c2 / d1 d2), labelled,
/// with time and frequency axes and one colour bar each; returns PNG bytes.
pub fn btff_png(feats: &Features, btff: &Btff, title: &str) -> anyhow::Result<Vec<u8>> {
    fonts();
    let (w, h) = (1400u32, 1240u32);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
        let frame_s = btff.config().stft.hop_samples as f64 / f64::from(btff.config().sample_rate);
        for (c, area) in root.split_evenly((4, 2)).iter().enumerate() {
            let values = feats.channel(c);
            let symmetric = BtffConfig::channel_is_signed(c);
            let (lo_hz, hi_hz) = btff.config().channel_range_hz(c);
            let panel = Panel {
                title: format!("{}  ({:.0}–{:.0} Hz)", btff::CHANNELS[c], lo_hz, hi_hz),
                values,
                frames: feats.frames(),
                band_hz: btff.bank(c).centres_hz(),
                unit: BtffConfig::channel_unit(c),
                range: viz::color_range(values, symmetric),
                frame_s,
                y_desc: "frequency (Hz)",
                overlay: None,
            };
            debug_assert_eq!(panel.band_hz.len(), N_BANDS);
            draw_panel(area, &panel)?;
        }
        root.present().map_err(err)?;
    }
    encode_png(rgb, w, h)
}

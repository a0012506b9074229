//! `biseld vam` (what the network looked at for one class and span, docs/CONVENTIONS.md §10)
//! and `biseld layers` (the first feature maps of every pivot, thesis Fig. 6.9).

use std::path::PathBuf;

use anyhow::{bail, Context as _};
use biseld::features::btff::{self, Btff, Features, N_BANDS};
use biseld::features::viz;
use biseld::model::{LayerMap, Vam, VamRequest};
use biseld::CLASS_NAMES;
use plotters::prelude::*;

use super::io::{load_model, read_audio_32k, write_atomic, ChannelArg};
use super::plot::{draw_panel, encode_png, err, fonts, Panel};

/// A class given as an index 0–11 or a class name (docs/CONVENTIONS.md §3).
#[derive(Debug, Clone, Copy)]
pub struct ClassArg(pub usize);

impl std::str::FromStr for ClassArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let names = CLASS_NAMES.join(", ");
        if let Ok(i) = s.trim().parse::<usize>() {
            return if i < CLASS_NAMES.len() {
                Ok(Self(i))
            } else {
                Err(format!("class {i} does not exist: give 0–11 or one of {names}"))
            };
        }
        let want = s.trim().to_ascii_lowercase().replace(['-', ' '], "_");
        CLASS_NAMES
            .iter()
            .position(|n| *n == want)
            .map(Self)
            .ok_or_else(|| format!("'{s}' is not a class: give 0–11 or one of {names}"))
    }
}

/// A span of output frames `START:END` (0-based, end exclusive).
#[derive(Debug, Clone, Copy)]
pub struct SpanArg(pub usize, pub usize);

impl std::str::FromStr for SpanArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("'{s}' is not a span: give START:END in 100-ms output frames, e.g. 20:45");
        let (a, b) = s.split_once(':').ok_or_else(bad)?;
        let (a, b) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
        if a >= b {
            return Err(format!("span {a}:{b} is empty: START must be below END"));
        }
        Ok(Self(a, b))
    }
}

/// A BTFF sub-map by name (case-insensitive): ms-l, ms-r, v-l, v-r, itd, ild, sc-l, sc-r.
#[derive(Debug, Clone, Copy)]
pub struct SubMapArg(pub usize);

impl std::str::FromStr for SubMapArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let want = s.trim().to_ascii_uppercase().replace('-', "_");
        btff::CHANNELS
            .iter()
            .position(|n| *n == want)
            .map(Self)
            .ok_or_else(|| format!("'{s}' is not a sub-map: give one of ms-l, ms-r, v-l, v-r, itd, ild, sc-l, sc-r"))
    }
}

#[derive(Debug, clap::Args)]
pub struct VamArgs {
    /// Binaural recording (WAV, FLAC, OGG; any sample rate; left and right ear).
    pub input: PathBuf,
    /// Model file (from `biseld train`).
    #[arg(long)]
    pub model: PathBuf,
    // `--device` (cli/device.rs).
    #[command(flatten)]
    pub backend: super::device::DeviceOpt,
    /// The class to explain: 0–11 or a name (alarm, baby, cough, crash, dog, female_scream,
    /// female_speech, fire, knock, male_scream, male_speech, phone).
    #[arg(long)]
    pub class: ClassArg,
    /// Output frames START:END (100 ms each, 0-based, end exclusive); default the whole file.
    #[arg(long, value_name = "START:END")]
    pub span: Option<SpanArg>,
    /// Pivot layer, 1-based: Trinity module (default 8) or CRNN block (default the last).
    #[arg(long)]
    pub pivot: Option<usize>,
    /// Output NPY: float32 [T, 64], the map on the input's frame × band grid.
    #[arg(long)]
    pub out: PathBuf,
    /// Also draw the chosen sub-map, the VAM and the VAM over the sub-map.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// The sub-map the PNG overlays (its frequency axis is used).
    #[arg(long, default_value = "sc-l")]
    pub submap: SubMapArg,
    /// Also write a JSON summary: the map's mass per band of the chosen sub-map (with the
    /// bands' centre frequencies), its peak and centroid frequency, the score.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Which two channels are the left and right ear (0-based), e.g. 0,1.
    #[arg(long, value_name = "L,R")]
    pub channels: Option<ChannelArg>,
}

#[derive(Debug, clap::Args)]
pub struct LayersArgs {
    /// Binaural recording (WAV, FLAC, OGG; any sample rate; left and right ear).
    pub input: PathBuf,
    /// Model file (from `biseld train`).
    #[arg(long)]
    pub model: PathBuf,
    /// Output folder: one PNG per pivot (pivot_01.png …) with its first maps.
    #[arg(long)]
    pub out: PathBuf,
    /// Feature maps drawn per pivot.
    #[arg(long, default_value_t = 16)]
    pub maps: usize,
    /// Which two channels are the left and right ear (0-based), e.g. 0,1.
    #[arg(long, value_name = "L,R")]
    pub channels: Option<ChannelArg>,
}

fn features(input: &std::path::Path, channels: Option<ChannelArg>, btff: &mut Btff) -> anyhow::Result<Features> {
    let audio = read_audio_32k(input, channels)?;
    btff.compute(&audio.left, &audio.right).context("BTFF extraction failed")
}

pub fn run_vam(a: VamArgs) -> anyhow::Result<()> {
    let pred = load_model(&a.model, a.backend.device)?;
    let mut btff = pred.btff_config().init();
    let feats = features(&a.input, a.channels, &mut btff)?;
    let req = VamRequest { class: a.class.0, span: a.span.map(|s| (s.0, s.1)), pivot: a.pivot };
    let t0 = std::time::Instant::now();
    let vam = pred.vam(&feats, &req).with_context(|| format!("cannot explain {}", a.input.display()))?;
    write_atomic(&a.out, &biseld::data::npy::write_f32(&[vam.frames, N_BANDS], &vam.map))?;
    let profile = vam.band_profile();
    let (lo, hi) = btff.config().channel_range_hz(a.submap.0);
    let peak = (0..N_BANDS).max_by(|x, y| profile[*x].total_cmp(&profile[*y])).unwrap_or(0);
    let centres = btff.bank(a.submap.0).centres_hz();
    let centroid: f64 = profile.iter().zip(centres).map(|(p, f)| p * f).sum();
    eprintln!(
        "{}: VAM of {} over output frames {}:{} at pivot {} {:?} ({:.2} s) → {} [{}, 64]; score {:.3}",
        a.input.display(),
        CLASS_NAMES[vam.class],
        vam.span.0,
        vam.span.1,
        vam.pivot,
        vam.pivot_shape,
        t0.elapsed().as_secs_f64(),
        a.out.display(),
        vam.frames,
        vam.score
    );
    if vam.map.iter().all(|v| *v == 0.0) {
        eprintln!("  the map is all zero: the score does not depend on this pivot's positive evidence here");
    } else {
        eprintln!(
            "  mass peaks in band {peak} ({:.0} Hz on the {} axis, {:.0}–{:.0} Hz); centroid {centroid:.0} Hz",
            centres[peak],
            btff::CHANNELS[a.submap.0],
            lo,
            hi
        );
    }
    if let Some(path) = &a.summary {
        let all_zero = vam.map.iter().all(|v| *v == 0.0);
        let json = serde_json::json!({
            "input": a.input.display().to_string(),
            "class": CLASS_NAMES[vam.class],
            "span": [vam.span.0, vam.span.1],
            "pivot": vam.pivot,
            "score": vam.score,
            "submap": btff::CHANNELS[a.submap.0],
            "band_hz": centres,
            "profile": profile,
            "peak_hz": if all_zero { None } else { Some(centres[peak]) },
            "centroid_hz": if all_zero { None } else { Some(centroid) },
        });
        write_atomic(path, serde_json::to_string_pretty(&json)?.as_bytes())?;
    }
    if let Some(png) = &a.png {
        write_atomic(png, &vam_png(&feats, &btff, a.submap.0, &vam, &a.input.display().to_string())?)?;
        eprintln!("  figure → {}", png.display());
    }
    Ok(())
}

/// The sub-map, the VAM, and the VAM over the sub-map, stacked, with the sub-map's
/// frequency axis.
fn vam_png(feats: &Features, btff: &Btff, channel: usize, vam: &Vam, name: &str) -> anyhow::Result<Vec<u8>> {
    fonts();
    let (w, h) = (1200u32, 1050u32);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let title = format!(
            "VAM: {} over output frames {}–{} (pivot {}) — {name}",
            CLASS_NAMES[vam.class], vam.span.0, vam.span.1, vam.pivot
        );
        let root = root.titled(&title, ("sans-serif", 20)).map_err(err)?;
        let values = feats.channel(channel);
        let frame_s = btff.config().stft.hop_samples as f64 / f64::from(btff.config().sample_rate);
        let range = viz::color_range(values, btff::BtffConfig::channel_is_signed(channel));
        let max = vam.map.iter().copied().fold(0.0f32, f32::max);
        let (lo, hi) = btff.config().channel_range_hz(channel);
        let sub = format!("{} ({lo:.0}–{hi:.0} Hz)", btff::CHANNELS[channel]);
        let band_hz = btff.bank(channel).centres_hz();
        let unit = btff::BtffConfig::channel_unit(channel);
        let base = Panel {
            title: sub.clone(),
            values,
            frames: feats.frames(),
            band_hz,
            unit,
            range,
            frame_s,
            y_desc: "frequency (Hz)",
            overlay: None,
        };
        let areas = root.split_evenly((3, 1));
        draw_panel(&areas[0], &base)?;
        let vrange = (0.0, if max > 0.0 { max } else { 1.0 });
        let vam_only = Panel {
            title: format!("VAM on the {} grid", btff::CHANNELS[channel]),
            values: &vam.map,
            range: vrange,
            unit: "VAM",
            ..base
        };
        draw_panel(&areas[1], &vam_only)?;
        let over = Panel {
            title: format!("VAM over {sub}"),
            values,
            range,
            unit: "VAM",
            overlay: Some((&vam.map[..], max)),
            ..vam_only
        };
        draw_panel(&areas[2], &over)?;
        root.present().map_err(err)?;
    }
    encode_png(rgb, w, h)
}

pub fn run_layers(a: LayersArgs) -> anyhow::Result<()> {
    if a.maps == 0 || a.maps > 64 {
        bail!("--maps {}: draw between 1 and 64 maps per pivot", a.maps);
    }
    let pred = load_model(&a.model, super::device::DeviceArg::Flex)?;
    let mut btff = pred.btff_config().init();
    let feats = features(&a.input, a.channels, &mut btff)?;
    let layers = pred.layer_maps(&feats, a.maps).with_context(|| format!("cannot run {}", a.input.display()))?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create folder {}", a.out.display()))?;
    let dur = feats.frames() as f64 * 0.02;
    for l in &layers.layers {
        let path = a.out.join(format!("pivot_{:02}.png", l.pivot));
        write_atomic(&path, &layer_png(l, dur, &a.input.display().to_string())?)?;
        eprintln!(
            "pivot {:>2}: {} of {} maps, {} frames × {} bins → {}",
            l.pivot,
            l.maps,
            l.channels,
            l.frames,
            l.bins,
            path.display()
        );
    }
    Ok(())
}

/// A grid of one pivot's maps (time across, pooled frequency bins up), one colour scale each.
fn layer_png(l: &LayerMap, duration_s: f64, name: &str) -> anyhow::Result<Vec<u8>> {
    fonts();
    let cols = (l.maps as f64).sqrt().ceil() as usize;
    let rows = l.maps.div_ceil(cols);
    let (w, h) = (360 * cols as u32, 230 * rows as u32 + 40);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let title = format!("pivot {} — first {} of {} feature maps — {name}", l.pivot, l.maps, l.channels);
        let root = root.titled(&title, ("sans-serif", 20)).map_err(err)?;
        let bins: Vec<f64> = (0..l.bins).map(|b| b as f64).collect();
        for (m, area) in root.split_evenly((rows, cols)).iter().enumerate().take(l.maps) {
            let values = l.map(m);
            let max = values.iter().copied().fold(0.0f32, f32::max);
            draw_panel(
                area,
                &Panel {
                    title: format!("map {}", m + 1),
                    values,
                    frames: l.frames,
                    band_hz: &bins,
                    unit: "",
                    range: (0.0, if max > 0.0 { max } else { 1.0 }),
                    frame_s: duration_s / l.frames.max(1) as f64,
                    y_desc: "bin",
                    overlay: None,
                },
            )?;
        }
        root.present().map_err(err)?;
    }
    encode_png(rgb, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_span_and_submap_arguments() {
        assert_eq!("3".parse::<ClassArg>().unwrap().0, 3);
        assert_eq!("female-speech".parse::<ClassArg>().unwrap().0, 6);
        assert_eq!("Male_Scream".parse::<ClassArg>().unwrap().0, 9);
        assert!("12".parse::<ClassArg>().unwrap_err().contains("0–11"));
        assert!("cat".parse::<ClassArg>().unwrap_err().contains("alarm"));
        let s = "20:45".parse::<SpanArg>().unwrap();
        assert_eq!((s.0, s.1), (20, 45));
        assert!("45:20".parse::<SpanArg>().unwrap_err().contains("empty"));
        assert!("20-45".parse::<SpanArg>().unwrap_err().contains("START:END"));
        assert_eq!("sc-l".parse::<SubMapArg>().unwrap().0, 6);
        assert_eq!("ITD".parse::<SubMapArg>().unwrap().0, 4);
        assert!("sc".parse::<SubMapArg>().is_err());
    }
}

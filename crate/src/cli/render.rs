//! `biseld render`: a mono sound from one direction through an HRIR set (FFT convolution),
//! written as a two-channel float32 WAV at 32 kHz.

use std::path::PathBuf;

use anyhow::Context as _;
use biseld::geometry::Direction;

use super::io::{read_mono_32k, write_atomic};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The HRIR set (`.hrir`, from `biseld hrtf import`).
    #[arg(long)]
    pub hrtf: PathBuf,
    /// Azimuth in degrees: 0 front, +90 right, -90 left, 180 back.
    #[arg(long, allow_hyphen_values = true)]
    pub az: f32,
    /// Elevation in degrees: +90 top.
    #[arg(long, allow_hyphen_values = true)]
    pub el: f32,
    /// Mono input (WAV, FLAC or OGG Vorbis; any rate, resampled to 32 kHz).
    pub input: PathBuf,
    /// Output WAV: two channels (left, right), float32, 32 kHz.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if !a.az.is_finite() || !a.el.is_finite() || !(-90.0..=90.0).contains(&a.el) {
        anyhow::bail!("--az {} --el {}: give a finite azimuth and an elevation between -90 and 90 degrees", a.az, a.el);
    }
    let set = super::hrtf::load_set(&a.hrtf)?;
    let x = read_mono_32k(&a.input)?;
    let (stereo, used) = biseld::data::render::render_mono(&set, Direction::new(a.az, a.el), &x)
        .with_context(|| format!("cannot render {}", a.input.display()))?;
    write_atomic(&a.out, &biseld::dsp::audio::encode_wav_f32(&stereo))?;
    let asked = Direction::new(a.az, a.el);
    eprintln!(
        "{} → {}: {:.2} s from azimuth {:.1}°, elevation {:.1}° (nearest measured direction, {:.1}° from the one asked)",
        a.input.display(),
        a.out.display(),
        stereo.duration_s(),
        used.azimuth,
        used.elevation,
        asked.angle_to(used)
    );
    Ok(())
}

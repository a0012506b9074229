//! `biseld features`: the BTFF of a recording as NPY (and optionally a PNG).

use std::path::PathBuf;

use anyhow::Context as _;
use biseld::btff::BtffConfig;
use biseld::dsp::BandScale;

use super::io::{read_audio_32k, write_atomic, ChannelArg};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Input recording: WAV (PCM 8/16/24/32-bit or float), FLAC or OGG Vorbis, two channels
    /// (left, right). Any sample rate; resampled to 32 kHz.
    pub input: PathBuf,
    /// Output NPY file: float32 [8, T, 64].
    #[arg(long)]
    pub out: PathBuf,
    /// Also draw the eight sub-maps, labelled, with time/frequency axes and colour bars.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Band spacing of the SC-map (5–16 kHz): mel (thesis default) or linear (64 equal
    /// widths, keeps the N2 notch resolvable; thesis §7.3).
    #[arg(long, value_enum, default_value = "mel")]
    pub sc_scale: ScaleArg,
    /// Which two channels of a multichannel file are the left and right ear (0-based),
    /// e.g. 0,1. Without it the file must have exactly two channels.
    #[arg(long, value_name = "L,R")]
    pub channels: Option<ChannelArg>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum ScaleArg {
    Mel,
    Linear,
}

impl From<ScaleArg> for BandScale {
    fn from(s: ScaleArg) -> Self {
        match s {
            ScaleArg::Mel => BandScale::Mel,
            ScaleArg::Linear => BandScale::Linear,
        }
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let audio = read_audio_32k(&a.input, a.channels)?;
    let cfg = BtffConfig::default().with_sc_scale(a.sc_scale.into());
    let mut btff = cfg.init();
    let feats = btff.compute(&audio.left, &audio.right).context("BTFF extraction failed")?;
    write_atomic(&a.out, &biseld::npy::write_f32(&feats.shape(), feats.as_slice()))?;
    eprintln!(
        "{}: {:.2} s, {} frames → {} [8, {}, 64]",
        a.input.display(),
        audio.duration_s(),
        feats.frames(),
        a.out.display(),
        feats.frames()
    );
    if let Some(png) = a.png {
        let title =
            format!("BTFF of {}", a.input.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned()));
        let bytes = super::plot::btff_png(&feats, &btff, &title)?;
        write_atomic(&png, &bytes)?;
        eprintln!("wrote {}", png.display());
    }
    Ok(())
}

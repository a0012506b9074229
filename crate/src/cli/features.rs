//! `biseld features`: the BTFF of a recording as NPY (and optionally a PNG).

use std::path::PathBuf;

use anyhow::Context as _;
use biseld::dsp::BandScale;
use biseld::features::btff::BtffConfig;

use biseld::features::btff::{ResampledBtffStream, N_BANDS, N_CHANNELS};

use super::io::{open_wav_blocks, read_audio_32k, write_atomic, write_atomic_with, ChannelArg, WavFileBlocks};

/// Output rows gathered per channel before they are written (1,024 frames: 2 MiB in all).
const FLUSH_FRAMES: usize = 1024;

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
    let cfg = BtffConfig::default().with_sc_scale(a.sc_scale.into());
    // A WAV of a common encoding is streamed into the NPY (memory bounded by a second of
    // audio and a few MB of output rows, whatever its length); the PNG needs every frame.
    if a.png.is_none() {
        if let Some(mut blocks) = open_wav_blocks(&a.input, a.channels)? {
            let seconds = blocks.frames() as f64 / f64::from(blocks.sample_rate());
            let frames = stream_npy(&mut blocks, cfg, &a.out)
                .with_context(|| format!("cannot use {} as binaural audio", a.input.display()))?;
            eprintln!(
                "{}: {seconds:.2} s, {frames} frames → {} [8, {frames}, 64] (streamed)",
                a.input.display(),
                a.out.display()
            );
            return Ok(());
        }
    }
    let audio = read_audio_32k(&a.input, a.channels)?;
    let mut btff = cfg.init();
    let feats = btff.compute(&audio.left, &audio.right).context("BTFF extraction failed")?;
    write_atomic(&a.out, &biseld::data::npy::write_f32(&feats.shape(), feats.as_slice()))?;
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

/// Streams the BTFF of `blocks` into an NPY file `[8, T, 64]` (T known from the WAV header):
/// each channel's rows are gathered for [`FLUSH_FRAMES`] frames, then written at their
/// place in the file. Returns T. The bytes equal the whole-file path's (tested).
fn stream_npy(blocks: &mut WavFileBlocks, cfg: BtffConfig, out: &std::path::Path) -> anyhow::Result<usize> {
    use std::io::{Seek as _, SeekFrom, Write as _};
    let mut stream = ResampledBtffStream::new(cfg, blocks.sample_rate())?;
    let t = usize::try_from(stream.frames_for(blocks.frames()))?;
    let header = biseld::data::npy::header_f32(&[N_CHANNELS, t, N_BANDS]);
    let row = N_BANDS * 4;
    write_atomic_with(out, |f| {
        f.write_all(&header)?;
        f.set_len((header.len() + N_CHANNELS * t * row) as u64)?;
        let mut rows: Vec<Vec<u8>> = (0..N_CHANNELS).map(|_| Vec::with_capacity(FLUSH_FRAMES * row)).collect();
        let (mut done, mut first) = (0usize, 0usize);
        let flush = |f: &mut std::fs::File, rows: &mut [Vec<u8>], first: usize| -> std::io::Result<()> {
            for (c, r) in rows.iter_mut().enumerate() {
                f.seek(SeekFrom::Start((header.len() + (c * t + first) * row) as u64))?;
                f.write_all(r)?;
                r.clear();
            }
            Ok(())
        };
        let mut take = |f: &mut std::fs::File, frames: Vec<biseld::features::btff::BtffFrame>| -> anyhow::Result<()> {
            for fr in frames {
                anyhow::ensure!(
                    done < t,
                    "the stream gave more than the {t} frames its length implies (an internal error: please report it)"
                );
                for (r, band) in rows.iter_mut().zip(fr.0.iter()) {
                    r.extend(band.iter().flat_map(|v| v.to_le_bytes()));
                }
                done += 1;
                if done - first == FLUSH_FRAMES {
                    flush(f, &mut rows, first)?;
                    first = done;
                }
            }
            Ok(())
        };
        let second = blocks.sample_rate() as usize;
        while let Some((l, r)) = blocks.next_block(second)? {
            take(f, stream.push(&l, &r)?)?;
        }
        take(f, stream.finish()?)?;
        flush(f, &mut rows, first)?;
        anyhow::ensure!(
            done == t,
            "the stream gave {done} frames, not the {t} its length implies (an internal error: please report it)"
        );
        Ok(())
    })?;
    Ok(t)
}

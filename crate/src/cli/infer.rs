//! `biseld infer`: predictions of a model for one recording, in the label CSV format.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;
use biseld::pipeline::chunk::ChunkConfig;

use biseld::pipeline::{Mode, Pipeline, PipelineError};

use super::io::{load_model, open_wav_blocks, read_audio_32k, write_atomic, ChannelArg, DecodeArgs};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Binaural recording (WAV, FLAC, OGG; any sample rate; left and right ear).
    pub input: PathBuf,
    /// Model file (from `biseld train`).
    #[arg(long)]
    pub model: PathBuf,
    // `--device` (cli/device.rs).
    #[command(flatten)]
    pub backend: super::device::DeviceOpt,
    /// Output CSV: `frame,class,azimuth,elevation` per active class and 100-ms frame.
    #[arg(long)]
    pub out: PathBuf,
    /// Window hop in feature frames (250 = no overlap; smaller overlaps and averages).
    #[arg(long, default_value_t = 250)]
    pub hop: usize,
    /// Which two channels are the left and right ear (0-based), e.g. 0,1.
    #[arg(long, value_name = "L,R")]
    pub channels: Option<ChannelArg>,
    #[command(flatten)]
    pub decode: DecodeArgs,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let t_load = Instant::now();
    let mut pred = load_model(&a.model, a.backend.device)?;
    let threshold = a.decode.apply(&mut pred);
    let chunk = ChunkConfig::default().with_hop_frames(a.hop);
    chunk.validate()?;
    let t_decode = Instant::now();
    let (outputs, duration_s, timing) = match open_wav_blocks(&a.input, a.channels)? {
        // A WAV of a common encoding is streamed: bounded memory whatever its length, and
        // the same outputs as the whole-file path (tests/tests/pipeline.rs).
        Some(mut blocks) => {
            let audio_err = |e: PipelineError| match e {
                PipelineError::Audio(e) => {
                    anyhow::Error::new(e).context(format!("cannot use {} as binaural audio", a.input.display()))
                }
                other => anyhow::Error::new(other).context("inference failed"),
            };
            let clock = || t_decode.elapsed().as_secs_f64() * 1e3;
            let mut stream = Pipeline::new(&pred, blocks.sample_rate(), Mode::Offline(chunk)).map_err(audio_err)?;
            let block = blocks.sample_rate() as usize; // one second
            let (mut features_ms, mut network_ms) = (0.0, 0.0);
            while let Some((l, r)) = blocks
                .next_block(block)
                .with_context(|| format!("cannot use {} as binaural audio", a.input.display()))?
            {
                let step = stream.push(&pred, &l, &r, &clock).map_err(audio_err)?;
                (features_ms, network_ms) = (features_ms + step.features_ms, network_ms + step.network_ms);
            }
            let done = stream.finish(&pred, &clock).map_err(audio_err)?;
            (features_ms, network_ms) = (features_ms + done.last.features_ms, network_ms + done.last.network_ms);
            let timing = format!(
                "streamed: {:.3} s in all, of which resample+features {:.3} s, network {:.3} s",
                t_decode.elapsed().as_secs_f64(),
                features_ms / 1e3,
                network_ms / 1e3
            );
            (done.outputs, done.duration_s, timing)
        }
        None => {
            let audio = read_audio_32k(&a.input, a.channels)?;
            let t0 = Instant::now();
            let feats =
                pred.btff_config().init().compute(&audio.left, &audio.right).context("BTFF extraction failed")?;
            let t1 = Instant::now();
            let outputs = pred.outputs(&feats, &chunk).context("inference failed")?;
            let timing = format!(
                "decode+resample {:.3} s, features {:.3} s, network {:.3} s",
                (t0 - t_decode).as_secs_f64(),
                (t1 - t0).as_secs_f64(),
                t1.elapsed().as_secs_f64()
            );
            (outputs, audio.duration_s(), timing)
        }
    };
    let rows = biseld::pipeline::accdoa::decode(&outputs, 0, threshold);
    let events = biseld::pipeline::accdoa::decode_events(&outputs, 0, threshold);
    write_atomic(&a.out, biseld::data::labels::write(&rows).as_bytes())?;
    eprintln!(
        "{}: {:.1} s of audio → {} rows, {} events → {} (model load {:.3} s, {timing})",
        a.input.display(),
        duration_s,
        rows.len(),
        events.len(),
        a.out.display(),
        (t_decode - t_load).as_secs_f64(),
    );
    for e in events.iter().take(20) {
        let (s, t) = e.span_s();
        eprintln!(
            "  {:>5.1}–{:>5.1} s  {:<14} az {:>4.0}° el {:>3.0}°",
            s,
            t,
            biseld::CLASS_NAMES[usize::from(e.class)],
            e.direction.azimuth,
            e.direction.elevation
        );
    }
    Ok(())
}

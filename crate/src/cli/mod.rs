//! Command-line interface: argument parsing and the subcommands, each in its own module.
//! File I/O lives here, never in the library.

mod corpus;
#[cfg(feature = "model")]
mod dataset;
#[cfg(feature = "model")]
mod device;
#[cfg(feature = "model")]
mod eval;
mod features;
mod hrtf;
#[cfg(feature = "model")]
mod infer;
mod io;
pub mod plot;
mod render;
#[cfg(feature = "send")]
mod send;
mod synth;
#[cfg(feature = "model")]
mod train;
#[cfg(feature = "model")]
mod tune;
#[cfg(feature = "model")]
mod vam;

use clap::{Parser, Subcommand};

/// BiSELD: binaural sound event localization and detection.
///
/// Works on two-channel recordings (left ear, right ear). All processing runs at 32 kHz;
/// other sample rates are resampled (band-limited) on input.
/// Coordinates: azimuth 0° front, +90° right, −90° left, 180° back; elevation +90° top.
#[derive(Debug, Parser)]
#[command(name = "biseld", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Extract the 8-channel binaural time-frequency feature (BTFF) of a recording.
    ///
    /// Writes the raw (not standardized) BTFF as NPY, little-endian float32, C order, shape
    /// [8, T, 64] with T = ceil(samples / 640) frames of 20 ms, channels
    /// [MS_L, MS_R, V_L, V_R, ITD, ILD, SC_L, SC_R]: magnitude spectra (dB), their time
    /// derivative (dB/frame), interaural time difference (ms, + = source on the right),
    /// interaural level difference (dB, + = right louder), spectral cues (dB, 5–16 kHz).
    Features(features::Args),
    /// HRTF sets: import (SOFA or KAIST text layout) and inspect.
    Hrtf(hrtf::Args),
    /// Render a mono sound from one direction through an HRTF (binaural WAV out).
    Render(render::Args),
    /// The sound-event corpus: build it from Debian packages and synthesis.
    Corpus(corpus::Args),
    /// Synthesize the Binaural Set (60-s binaural mixtures + label CSVs).
    Synth(synth::Args),
    /// Train BiSELDnet (trinity-lite, trinity-paper or crnn) on a Binaural Set folder.
    ///
    /// 5-s sequences, ACCDOA targets, MSE, Adam, validation SELD error each epoch, early
    /// stopping; writes RUN/best.biseld, RUN/last.biseld, RUN/metrics.csv, RUN/curve.png
    /// and a resumable checkpoint (--resume RUN).
    #[cfg(feature = "model")]
    Train(Box<train::Args>),
    /// Score a model on a data split: ER20, F20, LE_CD, LR_CD, SED/DOA/SELD error and the
    /// front/back confusion rate (DCASE 2021 metrics over 1-s segments).
    #[cfg(feature = "model")]
    Eval(eval::Args),
    /// Run a model on one recording and write its predictions as label CSV.
    #[cfg(feature = "model")]
    Infer(infer::Args),
    /// Choose the activity threshold on the validation split and store it in the model file.
    #[cfg(feature = "model")]
    TuneThreshold(tune::Args),
    /// Write a copy of a model with float16 weights (about half the bytes; loaded as
    /// float32: models/README.md has its accuracy against the float32 model).
    #[cfg(feature = "model")]
    Half(tune::HalfArgs),
    /// Store the scores of `scripts/eval_conditions.sh` (rooms, recorded clips, other heads)
    /// in a copy of the model file, where the page's model-quality note reads them.
    #[cfg(feature = "model")]
    Conditions(tune::ConditionsArgs),
    /// What the network looked at: the vector activation map (VAM, Grad-CAM for ACCDOA) of
    /// one class over a span of output frames, on the input's [T, 64] grid.
    ///
    /// score = Σ over the span of sqrt(|v_class|² + 1e-6); its gradient with respect to the
    /// pivot layer's maps, averaged per map, weighs the maps; ReLU; bilinear scaling to the
    /// input grid. Writes float32 NPY [T, 64]; --png overlays it on a BTFF sub-map.
    #[cfg(feature = "model")]
    Vam(vam::VamArgs),
    /// The first feature maps of every pivot layer (Trinity module concatenations, CRNN
    /// blocks) for one recording, as one PNG per layer.
    #[cfg(feature = "model")]
    Layers(vam::LayersArgs),
    /// Serve a head's two ears (a sound card, or a recording looped) over WebSocket to the
    /// operator views that listen (docs/REMOTE.md). Prints the URL to open, token included.
    #[cfg(feature = "send")]
    Send(send::Args),
    /// A subcommand this build does not have (the model commands without the `model` feature).
    #[cfg(not(feature = "model"))]
    #[command(external_subcommand)]
    Other(Vec<String>),
}

/// The subcommands that need the `model` feature.
#[cfg(not(feature = "model"))]
const MODEL_COMMANDS: [&str; 7] = ["train", "eval", "infer", "tune-threshold", "half", "vam", "layers"];

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Features(a) => features::run(a),
        Command::Hrtf(a) => hrtf::run(a),
        Command::Render(a) => render::run(a),
        Command::Corpus(a) => corpus::run(a),
        Command::Synth(a) => synth::run(a),
        #[cfg(feature = "send")]
        Command::Send(a) => send::run(a),
        #[cfg(feature = "model")]
        Command::Train(a) => train::run(*a),
        #[cfg(feature = "model")]
        Command::Eval(a) => eval::run(a),
        #[cfg(feature = "model")]
        Command::Infer(a) => infer::run(a),
        #[cfg(feature = "model")]
        Command::TuneThreshold(a) => tune::run(a),
        #[cfg(feature = "model")]
        Command::Half(a) => tune::run_half(a),
        #[cfg(feature = "model")]
        Command::Conditions(a) => tune::run_conditions(a),
        #[cfg(feature = "model")]
        Command::Vam(a) => vam::run_vam(a),
        #[cfg(feature = "model")]
        Command::Layers(a) => vam::run_layers(a),
        #[cfg(not(feature = "model"))]
        Command::Other(args) => {
            let name = args.first().map(String::as_str).unwrap_or_default();
            if MODEL_COMMANDS.contains(&name) {
                anyhow::bail!(
                    "`biseld {name}` is not in this build: it needs the `model` feature (a default one), which this binary was built without; rebuild with `cargo build --release -p biseld`"
                )
            }
            anyhow::bail!("unknown subcommand '{name}': see `biseld --help`")
        }
    }
}

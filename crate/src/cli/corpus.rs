//! `biseld corpus`: build the licensed sound-event corpus from Debian packages, TTS and
//! procedural synthesis (`build`), and write its attribution (`attribution`).
//!
//! The pure parts (manifest checks, level, activity, bandwidth, synthesis, splits,
//! attribution text) live in `biseld::data::corpus`; this module runs `apt-get`, `dpkg-deb`,
//! `espeak-ng` and `flite` and reads and writes files.

mod build;
mod debs;
mod pack;
mod tts;

use std::path::PathBuf;

use anyhow::Context as _;
use biseld::data::corpus::attribution::{self, GeneratedSource};
use biseld::data::corpus::manifest::Manifest;

/// The committed manifest, compiled in (`data-manifest/corpus.json`).
pub const MANIFEST_JSON: &str = include_str!("../../../data-manifest/corpus.json");

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Build the corpus into a folder: download the packages named in the manifest
    /// (`apt-get download`), extract and sha256-check the listed files, add espeak-ng/flite
    /// speech and procedural sounds, cut/pad to 5 s at 32 kHz, normalize, label activity,
    /// split 14:3:3 by source family, and write `corpus.json`, `ATTRIBUTION.md` and
    /// `REPORT.md`. `corpus.json` is written last: a folder without it is incomplete.
    /// A rerun reuses the downloaded packages (in `--cache`) and rewrites the rest.
    Build(BuildArgs),
    /// Write the attribution Markdown generated from the manifest (the repository's
    /// ATTRIBUTION.md is made with this).
    Attribution(AttributionArgs),
    /// Pack a corpus folder for a machine without network (the GPU job, docs/MODEL.md): its
    /// event clips and backgrounds compressed (FLAC, or Ogg Vorbis), concatenated into parts
    /// of at most --part-mb MB (`part-000.bin`, …), with `pack.json` (corpus.json's content;
    /// per file its part, offset, length, codec, format and sha256; per part its size and
    /// sha256) and the corpus's ATTRIBUTION.md. Every file is decoded again and checked.
    Pack(pack::PackArgs),
    /// Unpack a corpus pack into a corpus folder that `biseld synth` and `biseld train --fresh`
    /// read like the original. Checks every part's and file's sha256 first; its corpus.json
    /// records the pack it came from (`packed`: codec, settings, checksums).
    Unpack(pack::UnpackArgs),
}

#[derive(Debug, clap::Args)]
pub struct BuildArgs {
    /// Output folder (created): corpus.json, events/<split>/<class>/<id>.wav, background/<split>/<id>.wav.
    #[arg(long)]
    pub out: PathBuf,
    /// Manifest to use instead of the compiled-in data-manifest/corpus.json.
    #[arg(long)]
    pub manifest: Option<PathBuf>,
    /// Where downloaded .deb packages are kept between runs (default: OUT/.cache).
    #[arg(long)]
    pub cache: Option<PathBuf>,
    /// Seed of synthesis, placement and split assignment.
    #[arg(long, default_value_t = 2024)]
    pub seed: u64,
    /// Target number of event clips per class; synthesis tops up classes with fewer real clips.
    #[arg(long, default_value_t = 60)]
    pub per_class: usize,
    /// Do not install espeak-ng/flite when they are missing (fail instead).
    #[arg(long)]
    pub no_install: bool,
}

#[derive(Debug, clap::Args)]
pub struct AttributionArgs {
    /// Output Markdown file (default: print to stdout).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Manifest to use instead of the compiled-in one.
    #[arg(long)]
    pub manifest: Option<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    match a.command {
        Command::Build(b) => build::run(b),
        Command::Attribution(b) => write_attribution(b),
        Command::Pack(b) => pack::run_pack(b),
        Command::Unpack(b) => pack::run_unpack(b),
    }
}

/// Reads the manifest (file or compiled-in) and returns it with its raw text.
fn load_manifest(path: Option<&PathBuf>) -> anyhow::Result<(Manifest, String)> {
    let text = match path {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("cannot read the corpus manifest {}", p.display()))?
        }
        None => MANIFEST_JSON.to_string(),
    };
    let m = Manifest::parse(&text).context("the corpus manifest is not usable")?;
    Ok((m, text))
}

/// Where the generated part of an attribution file starts; `attribution --out FILE` keeps
/// everything above it (hand-written sections such as the HRTF's) and regenerates the rest.
const GENERATED_MARKER: &str = "## Sound corpus sources";

/// The header of the repository's ATTRIBUTION.md: the committed and served material.
pub const REPO_PREAMBLE: &str = "# Attribution\n\n\
This file lists the sources and licences of third-party material that BiSELD web ships, \
serves or builds. The project's own code is MIT OR Apache-2.0. The sections from \"Sound corpus sources\" on \
are generated from `data-manifest/corpus.json` by `biseld corpus attribution --out ATTRIBUTION.md`; \
do not edit them by hand.\n\n\
## HRTF\n\n\
- MIT KEMAR HRTF measurements (`MIT_KEMAR_normal_pinna.sofa`, from Debian's `libmysofa1`), \
Bill Gardner and Keith Martin, MIT Media Lab, 1994. Free to use without restriction; please cite \
W. G. Gardner and K. D. Martin, \"HRTF measurements of a KEMAR\", J. Acoust. Soc. Am. 97(6), 1995.\n\n\
## Demo clips and models\n\n\
Demo clips in `public/` and the shipped model are made from the corpus below rendered through \
the MIT KEMAR HRTF. Whoever bundles a clip lists here the corpus files in it with their licences; \
CC-BY-SA-3.0, GFDL-1.3 and GPL material is bundled only with those terms met (docs/CONVENTIONS.md §12).";

fn generated_sources(espeak: &str, flite: &str) -> Vec<GeneratedSource> {
    vec![
        GeneratedSource {
            name: "espeak-ng".into(),
            version: espeak.into(),
            licence: "program and voice data GPL-3.0-or-later; the speech it outputs is not a derivative of the program, recorded here as GPL-3.0-or-later to be safe".into(),
            note: "Female and male English speech with many voice variants (`-v LANG+VARIANT`), from the project's own sentences".into(),
        },
        GeneratedSource {
            name: "flite".into(),
            version: flite.into(),
            licence: "CMU Flite licence (BSD-style, free use and modification with notice)".into(),
            note: "Speech from the voices slt (female), kal, kal16, awb, rms (male); 8–16 kHz, kept a minority of each speech class".into(),
        },
        GeneratedSource {
            name: "biseld procedural synthesis".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            licence: "CC0-1.0 (generated by this project's code, MIT OR Apache-2.0)".into(),
            note: "Sirens, beepers, bells, baby cries, coughs, glass and object crashes, dog barks, screams, fire, knocks, telephone rings, traffic noise; babble mixed from the corpus's own speech clips".into(),
        },
    ]
}

fn write_attribution(a: AttributionArgs) -> anyhow::Result<()> {
    let (m, _) = load_manifest(a.manifest.as_ref())?;
    let espeak = debs::package_version("espeak-ng").unwrap_or_else(|| "(version recorded at build time)".into());
    let flite = debs::package_version("flite").unwrap_or_else(|| "(version recorded at build time)".into());
    // Keep what others wrote above the generated section of an existing file.
    let existing = a.out.as_ref().and_then(|p| std::fs::read_to_string(p).ok());
    let preamble = match existing.as_deref().and_then(|t| t.find(GENERATED_MARKER).map(|i| t[..i].to_string())) {
        Some(kept) => kept,
        None => REPO_PREAMBLE.to_string(),
    };
    let text = attribution::render(&m, &generated_sources(&espeak, &flite), &preamble);
    match a.out {
        Some(p) => {
            super::io::write_atomic(&p, text.as_bytes())?;
            eprintln!("wrote {} ({} files from {} packages)", p.display(), m.files.len(), m.packages().len());
        }
        None => print!("{text}"),
    }
    Ok(())
}

//! `biseld corpus pack` and `unpack`: a corpus folder as a few compressed part files and a
//! manifest, for carrying it to a machine without network (the GPU job, docs/MODEL.md).
//! The manifest, the quantization, the part layout, the checks and decoding are
//! `biseld::data::corpus::pack`; this module runs the encoders (flacenc, vorbis_rs) and reads
//! and writes the files.

use std::num::{NonZeroU32, NonZeroU8};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use biseld::data::corpus::pack::{
    self, Codec, ExtraFile, PackManifest, PackOrigin, PackSettings, PackedFile, PartInfo, PartPlanner,
};
use biseld::data::corpus::{CorpusIndex, Split};
use rayon::prelude::*;

use crate::cli::io::write_atomic;

#[derive(Debug, clap::Args)]
pub struct PackArgs {
    /// Corpus folder (`biseld corpus build`): corpus.json, events/, background/.
    #[arg(long)]
    pub corpus: PathBuf,
    /// Pack folder (created): pack.json, part-000.bin, …, and the corpus's ATTRIBUTION.md.
    #[arg(long)]
    pub out: PathBuf,
    /// flac: lossless after quantizing to --bits; vorbis: lossy, much smaller. Either way the
    /// dry clips are coded before any HRTF rendering, so the spatial cues are untouched.
    #[arg(long, value_enum, default_value = "flac")]
    pub codec: CodecArg,
    /// Vorbis quality on oggenc's scale, −2 … 10 (default 3; ≈ 50 kbit/s mono at 32 kHz).
    #[arg(long, allow_hyphen_values = true)]
    pub quality: Option<f32>,
    /// FLAC: bits per sample; 16, after a power-of-two gain per file, so quiet files keep their
    /// resolution (70–84 dB SNR on the real corpus). 24 is refused: its round trip through
    /// flacenc and symphonia did not give back the quantized samples (docs/MODEL.md).
    #[arg(long, default_value_t = 16)]
    pub bits: u32,
    /// Largest part, in MB (10^6 bytes): a part fits one 64-MiB transfer with room to spare.
    #[arg(long, default_value_t = 60.0)]
    pub part_mb: f64,
    /// Corpus splits to pack, comma-separated (train needs train; validation files are
    /// synthesized from valid).
    #[arg(long, value_delimiter = ',', default_value = "train,valid,test")]
    pub splits: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CodecArg {
    Flac,
    Vorbis,
}

#[derive(Debug, clap::Args)]
pub struct UnpackArgs {
    /// Pack folder (`biseld corpus pack`): pack.json and its parts.
    #[arg(long)]
    pub pack: PathBuf,
    /// Corpus folder to write (created; an existing corpus.json there is replaced).
    #[arg(long)]
    pub out: PathBuf,
}

fn parse_splits(names: &[String]) -> anyhow::Result<Vec<Split>> {
    let mut out = Vec::new();
    for n in names {
        let s = Split::ALL
            .into_iter()
            .find(|s| s.name() == n.trim())
            .with_context(|| format!("--splits: unknown split {n:?}; choose from train, valid, test"))?;
        if !out.contains(&s) {
            out.push(s);
        }
    }
    if out.is_empty() {
        bail!("--splits: name at least one of train, valid, test");
    }
    out.sort();
    Ok(out)
}

/// FLAC of `channels` (scaled by 1/`scale`) quantized to `bits`.
fn encode_flac(channels: &[Vec<f32>], rate: u32, scale: f32, bits: u32) -> anyhow::Result<Vec<u8>> {
    use flacenc::component::BitRepr as _;
    use flacenc::error::Verify as _;
    let n = channels.first().map_or(0, Vec::len);
    let mut inter = Vec::with_capacity(n * channels.len());
    for i in 0..n {
        for c in channels {
            inter.push(pack::quantize(c[i], scale, bits));
        }
    }
    let config = flacenc::config::Encoder::default()
        .into_verified()
        .map_err(|e| anyhow::anyhow!("FLAC encoder configuration: {e:?}"))?;
    let source = flacenc::source::MemSource::from_samples(&inter, channels.len(), bits as usize, rate as usize);
    let stream = flacenc::encode_with_fixed_block_size(&config, source, config.block_size)
        .map_err(|e| anyhow::anyhow!("FLAC encoding failed: {e:?}"))?;
    let mut sink = flacenc::bitsink::ByteSink::new();
    stream.write(&mut sink).map_err(|e| anyhow::anyhow!("FLAC encoding failed: {e:?}"))?;
    let mut bytes = sink.as_slice().to_vec();
    // STREAMINFO (bytes 8..): flacenc 0.5 writes the short last block's length as the minimum
    // block size; the FLAC format excludes the last block there, and symphonia 0.5 reads a
    // minimum below the maximum as a variable block size and finds no frame. The stream is
    // fixed-block: minimum = maximum.
    if bytes.len() > 12 && &bytes[..4] == b"fLaC" && bytes[4] & 0x7f == 0 {
        let (min, max) = bytes.split_at_mut(10);
        min[8..10].copy_from_slice(&max[..2]);
    }
    Ok(bytes)
}

/// Ogg Vorbis of `channels` (scaled by 1/`scale`) at `quality` (oggenc's scale), with a
/// stream serial from the file's index (the same corpus gives the same pack).
fn encode_vorbis(channels: &[Vec<f32>], rate: u32, scale: f32, quality: f32, serial: i32) -> anyhow::Result<Vec<u8>> {
    use vorbis_rs::{VorbisBitrateManagementStrategy, VorbisEncoderBuilder};
    let rate = NonZeroU32::new(rate).context("a zero sample rate")?;
    let ch = NonZeroU8::new(u8::try_from(channels.len()).unwrap_or(0)).context("no channels, or more than 255")?;
    let mut enc = VorbisEncoderBuilder::new_with_serial(rate, ch, Vec::new(), serial)
        .bitrate_management_strategy(VorbisBitrateManagementStrategy::QualityVbr { target_quality: quality / 10.0 })
        .build()
        .context("the Vorbis encoder refused its settings")?;
    let n = channels.first().map_or(0, Vec::len);
    let inv = 1.0 / scale;
    for start in (0..n).step_by(4096) {
        let end = (start + 4096).min(n);
        let block: Vec<Vec<f32>> = channels.iter().map(|c| c[start..end].iter().map(|v| v * inv).collect()).collect();
        enc.encode_audio_block(&block).context("Vorbis encoding failed")?;
    }
    enc.finish().context("Vorbis encoding failed")
}

/// One file of the corpus, encoded and decoded again (a pack never holds a file that does
/// not decode): its entry (part and offset still unset), bytes and decoding SNR.
fn encode_one(
    dir: &Path,
    path: &str,
    index: usize,
    settings: &PackSettings,
) -> anyhow::Result<(PackedFile, Vec<u8>, f64)> {
    let file = dir.join(path);
    let bytes = std::fs::read(&file).with_context(|| format!("cannot read {}: rebuild the corpus", file.display()))?;
    let d = biseld::dsp::audio::decode_all(&bytes).with_context(|| format!("cannot decode {}", file.display()))?;
    let scale = pack::scale_for(&d.channels);
    let enc = match settings.codec {
        Codec::Flac => encode_flac(&d.channels, d.sample_rate, scale, settings.bits.unwrap_or(16)),
        Codec::Vorbis => {
            encode_vorbis(&d.channels, d.sample_rate, scale, settings.quality.unwrap_or(3.0), index as i32 + 1)
        }
    }
    .with_context(|| format!("{}", file.display()))?;
    let entry = PackedFile {
        path: path.to_string(),
        part: 0,
        offset: 0,
        length: enc.len() as u64,
        codec: settings.codec,
        sample_rate: d.sample_rate,
        channels: d.channels.len() as u16,
        frames: d.channels.first().map_or(0, Vec::len) as u64,
        scale,
        sha256: pack::sha256_hex(&enc),
    };
    let back = pack::decode_file(&entry, &enc).with_context(|| format!("the packed {path} does not decode"))?;
    let snr = match (settings.codec, settings.bits) {
        (Codec::Flac, Some(bits)) => {
            if back != pack::quantized(&d.channels, scale, bits) {
                bail!("the FLAC of {path} does not decode to its {bits}-bit quantization: an encoder defect");
            }
            pack::snr_db(&d.channels, &back)
        }
        _ => pack::snr_db(&d.channels, &back),
    };
    Ok((entry, enc, snr))
}

pub fn run_pack(a: PackArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let splits = parse_splits(&a.splits)?;
    let (index, index_bytes) = crate::cli::synth::load_corpus(&a.corpus)?;
    let settings = pack_settings(&a)?;
    if !(a.part_mb >= 1.0) {
        bail!("--part-mb {}: give at least 1 (MB)", a.part_mb);
    }
    let corpus = pack::restrict(&index, &splits);
    let paths: Vec<(String, Split)> = corpus
        .clips
        .iter()
        .map(|c| (c.path.clone(), c.split))
        .chain(corpus.backgrounds.iter().map(|b| (b.path.clone(), b.split)))
        .collect();
    if paths.is_empty() {
        bail!("{} holds no clips or backgrounds in the splits {:?}", a.corpus.display(), a.splits);
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    clear_pack_folder(&a.out)?;
    let max_bytes = (a.part_mb * 1e6) as u64;
    let mut planner = PartPlanner::new(max_bytes);
    let (mut files, mut parts) = (Vec::new(), Vec::new());
    let mut part: Vec<u8> = Vec::new();
    let mut snrs = Vec::new();
    let (mut bytes_in, mut bytes_out) = (0u64, 0u64);
    let mut per_split = std::collections::BTreeMap::<Split, (usize, u64)>::new();
    let finish_part = |part: &mut Vec<u8>, parts: &mut Vec<PartInfo>| -> anyhow::Result<()> {
        let name = pack::part_name(parts.len());
        write_atomic(&a.out.join(&name), part)?;
        parts.push(PartInfo { name, bytes: part.len() as u64, sha256: pack::sha256_hex(part) });
        part.clear();
        Ok(())
    };
    // Chunks: the encoders run in parallel, the parts fill in corpus order.
    for (ci, chunk) in paths.chunks(32).enumerate() {
        let done: Vec<anyhow::Result<(PackedFile, Vec<u8>, f64)>> =
            chunk.par_iter().enumerate().map(|(k, (p, _))| encode_one(&a.corpus, p, ci * 32 + k, &settings)).collect();
        for (r, (p, split)) in done.into_iter().zip(chunk) {
            let (mut entry, enc, snr) = r?;
            bytes_in += std::fs::metadata(a.corpus.join(p)).map(|m| m.len()).unwrap_or(0);
            let (pi, offset, new) = planner.place(enc.len() as u64);
            if new {
                finish_part(&mut part, &mut parts)?;
            }
            (entry.part, entry.offset) = (pi, offset);
            part.extend_from_slice(&enc);
            bytes_out += enc.len() as u64;
            let s = per_split.entry(*split).or_default();
            (s.0, s.1) = (s.0 + 1, s.1 + enc.len() as u64);
            snrs.push(snr);
            files.push(entry);
        }
        eprint!("\rpacked {}/{} files ({:.0} s)   ", files.len(), paths.len(), t0.elapsed().as_secs_f64());
    }
    eprintln!();
    finish_part(&mut part, &mut parts)?;
    let extras = copy_extras(&a.corpus, &a.out)?;
    let manifest = PackManifest {
        format: pack::FORMAT.into(),
        settings,
        splits,
        source_index_sha256: pack::sha256_hex(&index_bytes),
        corpus,
        files,
        parts,
        extras,
        build: concat!("biseld ", env!("CARGO_PKG_VERSION")).into(),
    };
    let json = serde_json::to_vec(&manifest).context("cannot serialize pack.json")?;
    write_atomic(&a.out.join(pack::MANIFEST_FILE), &json)?;
    snrs.sort_by(f64::total_cmp);
    let total: u64 = manifest.parts.iter().map(|p| p.bytes).sum::<u64>() + json.len() as u64;
    for (s, (n, b)) in &per_split {
        eprintln!("  {:<5} {n:>4} files {:>8.1} MB", s.name(), *b as f64 / 1e6);
    }
    eprintln!(
        "wrote {}: {} files in {} parts, {:.1} MB of audio from {:.1} MB ({:.1} %), pack.json {:.2} MB; SNR of the decoded files min {:.1} dB, median {:.1} dB; {:.1} s",
        a.out.display(),
        manifest.files.len(),
        manifest.parts.len(),
        bytes_out as f64 / 1e6,
        bytes_in as f64 / 1e6,
        100.0 * bytes_out as f64 / bytes_in.max(1) as f64,
        json.len() as f64 / 1e6,
        snrs.first().copied().unwrap_or(f64::NAN),
        snrs.get(snrs.len() / 2).copied().unwrap_or(f64::NAN),
        t0.elapsed().as_secs_f64()
    );
    eprintln!("total {:.1} MB (MiB {:.1})", total as f64 / 1e6, total as f64 / 1048576.0);
    Ok(())
}

/// The codec settings of `--codec`, `--bits` and `--quality`, checked.
fn pack_settings(a: &PackArgs) -> anyhow::Result<PackSettings> {
    Ok(match a.codec {
        CodecArg::Flac => {
            if a.bits != 16 {
                bail!(
                    "--bits {}: FLAC packs store 16 bits (24-bit packs did not decode to their quantization; \
                     16 bits after the per-file gain keep 70-84 dB SNR): use --bits 16, or --codec vorbis",
                    a.bits
                );
            }
            if a.quality.is_some() {
                bail!("--quality is Vorbis's; FLAC is lossless after --bits");
            }
            PackSettings { codec: Codec::Flac, bits: Some(a.bits), quality: None, encoder: "flacenc 0.5".into() }
        }
        CodecArg::Vorbis => {
            let q = a.quality.unwrap_or(3.0);
            if !(-2.0..=10.0).contains(&q) {
                bail!("--quality {q}: Vorbis quality runs from -2 to 10 (oggenc's scale)");
            }
            PackSettings {
                codec: Codec::Vorbis,
                bits: None,
                quality: Some(q),
                encoder: "vorbis_rs 0.5 (libvorbis aoTuV)".into(),
            }
        }
    })
}

/// A pack folder is rewritten whole: its manifest goes first (a folder without one is
/// incomplete), then the old parts.
fn clear_pack_folder(out: &Path) -> anyhow::Result<()> {
    let _ = std::fs::remove_file(out.join(pack::MANIFEST_FILE));
    for e in std::fs::read_dir(out)?.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with("part-") && (name.ends_with(".bin") || name.ends_with(".partial")) {
            std::fs::remove_file(e.path()).with_context(|| format!("cannot remove the old {}", e.path().display()))?;
        }
    }
    Ok(())
}

/// The corpus's licence list and other extra files, copied into the pack.
fn copy_extras(corpus: &Path, out: &Path) -> anyhow::Result<Vec<ExtraFile>> {
    let mut extras = Vec::new();
    for name in pack::EXTRA_FILES {
        match std::fs::read(corpus.join(name)) {
            Ok(b) => {
                write_atomic(&out.join(name), &b)?;
                extras.push(ExtraFile { path: name.into(), bytes: b.len() as u64, sha256: pack::sha256_hex(&b) });
            }
            Err(_) if name == "ATTRIBUTION.md" => eprintln!(
                "warning: {} has no ATTRIBUTION.md: the pack carries no licence list (`biseld corpus build` writes one)",
                corpus.display()
            ),
            Err(_) => {}
        }
    }
    Ok(extras)
}

/// A float32 WAV of `channels` at `rate` (what `biseld corpus build` writes).
fn wav_f32(channels: &[Vec<f32>], rate: u32) -> anyhow::Result<Vec<u8>> {
    let spec = hound::WavSpec {
        channels: channels.len() as u16,
        sample_rate: rate,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let n = channels.first().map_or(0, Vec::len);
    let mut c = std::io::Cursor::new(Vec::with_capacity(64 + n * channels.len() * 4));
    {
        let mut w = hound::WavWriter::new(&mut c, spec)?;
        for i in 0..n {
            for ch in channels {
                w.write_sample(ch[i])?;
            }
        }
        w.finalize()?;
    }
    Ok(c.into_inner())
}

pub fn run_unpack(a: UnpackArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let mpath = a.pack.join(pack::MANIFEST_FILE);
    let mbytes = std::fs::read(&mpath).with_context(|| {
        format!(
            "cannot read {}: --pack names the folder `biseld corpus pack --out` wrote (pack.json and part-NNN.bin)",
            mpath.display()
        )
    })?;
    let m = pack::parse_manifest(&mbytes)?;
    // Every part present and of the right size before anything is written.
    for p in &m.parts {
        let path = a.pack.join(&p.name);
        match std::fs::metadata(&path) {
            Err(_) => Err(pack::PackError::MissingPart {
                name: p.name.clone(),
                sha256: p.sha256.clone(),
                count: m.parts.len(),
            })?,
            Ok(md) if md.len() != p.bytes => Err(pack::PackError::PartSize {
                name: p.name.clone(),
                got: md.len(),
                want: p.bytes,
                sha256: p.sha256.clone(),
            })?,
            Ok(_) => {}
        }
    }
    let mut extras = Vec::new();
    for e in &m.extras {
        let b = std::fs::read(a.pack.join(&e.path)).unwrap_or_default();
        let got = pack::sha256_hex(&b);
        if got != e.sha256 {
            Err(pack::PackError::Extra { path: e.path.clone(), got, want: e.sha256.clone() })?;
        }
        extras.push((e.path.clone(), b));
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    // corpus.json goes last: a folder without it is incomplete (as after `corpus build`).
    let index_path = a.out.join("corpus.json");
    if index_path.exists() {
        std::fs::remove_file(&index_path).with_context(|| format!("cannot remove the old {}", index_path.display()))?;
    }
    let mut written = 0usize;
    for (pi, p) in m.parts.iter().enumerate() {
        let bytes = std::fs::read(a.pack.join(&p.name)).with_context(|| format!("cannot read {}", p.name))?;
        pack::check_part(p, &bytes)?;
        let in_part: Vec<&PackedFile> = m.files.iter().filter(|f| f.part == pi).collect();
        let decoded: Vec<anyhow::Result<()>> = in_part
            .par_iter()
            .map(|f| {
                let b = pack::file_bytes(f, p, &bytes)?;
                let ch = pack::decode_file(f, b)?;
                let out = a.out.join(&f.path);
                if let Some(dir) = out.parent() {
                    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
                }
                write_atomic(&out, &wav_f32(&ch, f.sample_rate)?)
            })
            .collect();
        for r in decoded {
            r?;
        }
        written += in_part.len();
        eprint!("\runpacked {written}/{} files ({:.0} s)   ", m.files.len(), t0.elapsed().as_secs_f64());
    }
    eprintln!();
    for (path, b) in &extras {
        write_atomic(&a.out.join(path), b)?;
    }
    let index = CorpusIndex { packed: Some(PackOrigin::of(&m, &mbytes)), ..m.corpus.clone() };
    let json = serde_json::to_vec_pretty(&index).context("cannot serialize corpus.json")?;
    write_atomic(&index_path, &json)?;
    eprintln!(
        "wrote {}: {} clips and {} backgrounds ({} splits: {}; {} {}) in {:.1} s",
        a.out.display(),
        index.clips.len(),
        index.backgrounds.len(),
        m.splits.len(),
        m.splits.iter().map(|s| s.name()).collect::<Vec<_>>().join(","),
        m.settings.codec.name(),
        match (m.settings.bits, m.settings.quality) {
            (Some(b), _) => format!("{b} bits"),
            (_, Some(q)) => format!("quality {q}"),
            _ => String::new(),
        },
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

//! File helpers of the CLI: reading audio with a clear error, and atomic writes (a
//! temporary name, then rename), so no half-written file is ever taken as complete.

use std::path::Path;

use anyhow::Context as _;
use biseld::dsp::audio::{self, ChannelPick, Stereo};

/// `--channels L,R` (0-based), or two channels by default.
#[derive(Debug, Clone, Copy)]
pub struct ChannelArg(pub ChannelPick);

impl std::str::FromStr for ChannelArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.parse()? {
            ChannelPick::Stereo => Err("--channels needs two 0-based channel indices L,R, e.g. 0,1".into()),
            pick => Ok(Self(pick)),
        }
    }
}

/// A WAV file opened for reading block by block ([`audio::WavBlocks`]).
pub type WavFileBlocks = audio::WavBlocks<std::io::Chain<std::io::Cursor<Vec<u8>>, std::io::BufReader<std::fs::File>>>;

/// Opens `path` for block-by-block reading when it is a WAV of a common encoding; `None`
/// for anything else (read it whole with [`read_audio_32k`]).
pub fn open_wav_blocks(path: &Path, channels: Option<ChannelArg>) -> anyhow::Result<Option<WavFileBlocks>> {
    use std::io::Read as _;
    let mut f = std::fs::File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut head = Vec::new();
    (&mut f).take(64 * 1024).read_to_end(&mut head).with_context(|| format!("cannot read {}", path.display()))?;
    let pick = channels.map_or(ChannelPick::Stereo, |c| c.0);
    audio::WavBlocks::new(head, std::io::BufReader::new(f), pick)
        .with_context(|| format!("cannot use {} as binaural audio", path.display()))
}

/// Reads an audio file, picks the ear channels and resamples it to 32 kHz.
pub fn read_audio_32k(path: &Path, channels: Option<ChannelArg>) -> anyhow::Result<Stereo> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let pick = channels.map_or(ChannelPick::Stereo, |c| c.0);
    audio::decode_32k_owned(bytes, pick).with_context(|| format!("cannot use {} as binaural audio", path.display()))
}

/// Reads a model file (from `biseld train`) and builds its network on `device` (`--device`).
#[cfg(feature = "model")]
pub fn load_model(path: &Path, device: super::device::DeviceArg) -> anyhow::Result<biseld::model::Predictor> {
    let (device, what) = device.open()?;
    if what != "flex" {
        eprintln!("device: {what}");
    }
    let bytes = std::fs::read(path).with_context(|| format!("cannot read the model file {}", path.display()))?;
    biseld::model::Predictor::from_bytes(&bytes, device)
        .with_context(|| format!("cannot use {} as a BiSELD model", path.display()))
}

/// How `biseld eval` and `biseld infer` decode a model's outputs, where that overrides what
/// the model file says (`biseld tune-threshold` chose those on validation).
#[cfg(feature = "model")]
#[derive(Debug, clap::Args)]
pub struct DecodeArgs {
    /// Activity threshold on the ACCDOA vector norm (default: the model's own, else 0.5).
    #[arg(long)]
    pub threshold: Option<f32>,
    /// Average each prediction with the mirror image of the prediction for the ears swapped
    /// (left–right symmetric by construction; twice the network's time), or not; default: as
    /// the model file says.
    #[arg(long, value_name = "true|false")]
    pub mirror_average: Option<bool>,
}

#[cfg(feature = "model")]
impl DecodeArgs {
    /// Applies the overrides to `pred` and returns the threshold to decode with.
    pub fn apply(&self, pred: &mut biseld::model::Predictor) -> f32 {
        if let Some(on) = self.mirror_average {
            pred.set_mirror_average(on);
        }
        self.threshold.unwrap_or_else(|| pred.threshold())
    }
}

/// Writes `bytes` to `path` atomically: to `path.partial` first, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomic_with(path, |f| {
        use std::io::Write as _;
        Ok(f.write_all(bytes)?)
    })
}

/// Appends `bytes` to the existing file `path` (a log: `metrics.csv`, `steps.csv`); training
/// is its only user.
#[cfg(feature = "model")]
pub fn append(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    use std::io::Write as _;
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .and_then(|mut f| f.write_all(bytes))
        .with_context(|| format!("cannot append to {}", path.display()))
}

/// [`write_atomic`] for a file written piece by piece: `write` fills the temporary file
/// (it may seek), which is renamed to `path` when `write` succeeds and removed when it fails.
pub fn write_atomic_with(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create folder {}", dir.display()))?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = std::path::PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp).with_context(|| format!("cannot write {}", tmp.display()))?;
    if let Err(e) = write(&mut f) {
        drop(f);
        let _ = std::fs::remove_file(&tmp);
        return Err(e.context(format!("cannot write {}", path.display())));
    }
    drop(f);
    std::fs::rename(&tmp, path).with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
}

/// Reads a mono audio file and resamples it to 32 kHz.
pub fn read_mono_32k(path: &Path) -> anyhow::Result<Vec<f32>> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let decoded = audio::decode_all(&bytes).with_context(|| format!("cannot use {} as audio", path.display()))?;
    if decoded.channels.len() != 1 {
        anyhow::bail!(
            "{} has {} channels; a mono sound (1 channel) is needed here: mix it down or extract one channel first",
            path.display(),
            decoded.channels.len()
        );
    }
    let rate = decoded.sample_rate;
    let x = decoded.channels.into_iter().next().unwrap_or_default();
    if rate == biseld::SAMPLE_RATE {
        return Ok(x);
    }
    let st = Stereo::new(x.clone(), x, rate).with_context(|| format!("cannot use {} as audio", path.display()))?;
    Ok(audio::resample(&st, biseld::SAMPLE_RATE).with_context(|| format!("cannot resample {}", path.display()))?.left)
}

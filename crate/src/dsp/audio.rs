//! Audio input: decoding from bytes (no file I/O, so it runs in wasm too), channel
//! selection, validation and band-limited resampling to the 32 kHz of all processing.
//!
//! WAV (PCM 8/16/24/32-bit integer and 32-bit float, including WAVE_FORMAT_EXTENSIBLE)
//! is read with `hound`; FLAC and OGG Vorbis with `symphonia`. Resampling uses `rubato`'s
//! FFT resampler (synchronous, band-limited) behind a streaming [`Resampler`] whose
//! whole-buffer use ([`resample`]) shares the same code.

use std::io::Cursor;

use rubato::{FftFixedIn, Resampler as _};

use crate::error::AudioError;

/// Two ear signals at one sample rate. `left` and `right` always have the same length.
#[derive(Debug, Clone, PartialEq)]
pub struct Stereo {
    pub left: Vec<f32>,
    pub right: Vec<f32>,
    pub sample_rate: u32,
}

/// The largest sample magnitude accepted (1000 × full scale, +60 dB). Float audio may exceed
/// ±1 a little, but values like 1e38 are damage (the fuzzer found one), and their squares
/// overflow the spectra to infinity.
pub const MAX_ABS_SAMPLE: f32 = 1000.0;

impl Stereo {
    /// Builds a stereo signal, checking equal lengths and finite samples.
    pub fn new(left: Vec<f32>, right: Vec<f32>, sample_rate: u32) -> Result<Self, AudioError> {
        if left.len() != right.len() {
            return Err(AudioError::LengthMismatch { left: left.len(), right: right.len() });
        }
        check_rate(sample_rate)?;
        for (channel, x) in [&left, &right].into_iter().enumerate() {
            if let Some((frame, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(AudioError::NonFinite { channel, frame, value });
            }
            if let Some((frame, &value)) = x.iter().enumerate().find(|(_, v)| v.abs() > MAX_ABS_SAMPLE) {
                return Err(AudioError::OutOfRange { channel, frame, value, limit: MAX_ABS_SAMPLE });
            }
        }
        Ok(Self { left, right, sample_rate })
    }

    /// Number of sample frames (per channel).
    pub fn len(&self) -> usize {
        self.left.len()
    }

    pub fn is_empty(&self) -> bool {
        self.left.is_empty()
    }

    /// Duration in seconds.
    pub fn duration_s(&self) -> f64 {
        self.len() as f64 / f64::from(self.sample_rate)
    }
}

/// Which two channels of a multichannel file are the left and right ear.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ChannelPick {
    /// Exactly two channels are required: channel 0 = left, channel 1 = right.
    #[default]
    Stereo,
    /// Take these two channels (0-based) as left and right, from a file with any number.
    Pair(usize, usize),
}

impl ChannelPick {
    /// The file's channel indices of the left and right ear, for a file of `n` channels.
    pub fn indices(self, n: usize) -> Result<(usize, usize), AudioError> {
        match self {
            ChannelPick::Stereo => match n {
                1 => Err(AudioError::Mono),
                2 => Ok((0, 1)),
                0 => Err(AudioError::NoSamples),
                _ => Err(AudioError::TooManyChannels { channels: n }),
            },
            ChannelPick::Pair(l, r) => {
                for index in [l, r] {
                    if index >= n {
                        return Err(AudioError::NoSuchChannel { index, channels: n });
                    }
                }
                Ok((l, r))
            }
        }
    }
}

/// `L,R` (two 0-based indices, e.g. `2,5`) picks those channels; an empty text is
/// [`ChannelPick::Stereo`]. The CLI's `--channels` and the page's ear-channel field use it.
impl std::str::FromStr for ChannelPick {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.trim().is_empty() {
            return Ok(ChannelPick::Stereo);
        }
        let bad = || format!("'{s}' is not two 0-based channel indices: write them as L,R, e.g. 0,1");
        let (l, r) = s.split_once(',').ok_or_else(bad)?;
        Ok(ChannelPick::Pair(l.trim().parse().map_err(|_| bad())?, r.trim().parse().map_err(|_| bad())?))
    }
}

/// Decoded audio with all its channels (planar), before channel selection.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub channels: Vec<Vec<f32>>,
    pub sample_rate: u32,
}

impl Decoded {
    /// Picks the two ear channels and validates them.
    pub fn pick(mut self, pick: ChannelPick) -> Result<Stereo, AudioError> {
        let (l, r) = pick.indices(self.channels.len())?;
        let right = if l == r { self.channels[r].clone() } else { std::mem::take(&mut self.channels[r]) };
        let left = std::mem::take(&mut self.channels[l]);
        if left.is_empty() {
            return Err(AudioError::NoSamples);
        }
        Stereo::new(left, right, self.sample_rate).map_err(|e| match e {
            // Report the channel index of the file, not of the pair.
            AudioError::OutOfRange { channel, frame, value, limit } => {
                AudioError::OutOfRange { channel: if channel == 0 { l } else { r }, frame, value, limit }
            }
            AudioError::NonFinite { channel, frame, value } => {
                AudioError::NonFinite { channel: if channel == 0 { l } else { r }, frame, value }
            }
            other => other,
        })
    }
}

/// Decodes a whole audio file held in memory and picks its two ear channels.
pub fn decode(bytes: &[u8], pick: ChannelPick) -> Result<Stereo, AudioError> {
    decode_all(bytes)?.pick(pick)
}

/// Decodes, picks the ear channels and resamples to [`crate::SAMPLE_RATE`].
pub fn decode_32k(bytes: &[u8], pick: ChannelPick) -> Result<Stereo, AudioError> {
    resample(&decode(bytes, pick)?, crate::SAMPLE_RATE)
}

/// [`decode_32k`] of a file the caller hands over: its bytes are freed once decoded, before
/// resampling, so a long file's bytes, decoded and resampled samples are not all held at
/// once (the CLI and the browser's worker; bench/scaling.sh).
pub fn decode_32k_owned(bytes: Vec<u8>, pick: ChannelPick) -> Result<Stereo, AudioError> {
    let decoded = decode(&bytes, pick)?;
    drop(bytes);
    resample(&decoded, crate::SAMPLE_RATE)
}

thread_local! {
    /// True while this thread runs symphonia inside [`decode_all`]'s `catch_unwind`.
    static CONTAINED_DECODE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether a panic now would be one of symphonia's that [`decode_all`] catches and turns
/// into [`AudioError::NotAudio`]. A program's panic hook can stay quiet for those (the CLI
/// does), so that only the clean error reaches the user.
pub fn in_contained_decode() -> bool {
    CONTAINED_DECODE.with(std::cell::Cell::get)
}

/// Decodes every channel of an audio file held in memory.
pub fn decode_all(bytes: &[u8]) -> Result<Decoded, AudioError> {
    if bytes.is_empty() {
        return Err(AudioError::Empty);
    }
    let decoded = match bytes.get(..4) {
        Some(b"RIFF") | Some(b"RIFX") | Some(b"RF64") => decode_wav(bytes)?,
        _ => {
            // symphonia's probe finds a FLAC stream marker anywhere in the bytes (the fuzzer
            // hid one behind a damaged RIFF header), so check the first one it would take.
            let find = |m: &[u8]| bytes.windows(4).position(|w| w == m);
            if let Some(at) = find(b"fLaC").filter(|at| find(b"OggS").is_none_or(|ogg| *at < ogg)) {
                check_flac_metadata(&bytes[at..])?;
            }
            // symphonia 0.5.5 can panic on a damaged header (the fuzzer found "TimeBase cannot
            // have 0 numerator or denominator"): a panic there is a refused file, not a crash.
            // (In wasm a panic aborts; the worker's panic hook reports it to the page.)
            CONTAINED_DECODE.with(|c| c.set(true));
            let caught = std::panic::catch_unwind(|| decode_symphonia(bytes));
            CONTAINED_DECODE.with(|c| c.set(false));
            caught.unwrap_or_else(|_| {
                Err(AudioError::NotAudio {
                    detail: "the decoder gave up on a damaged header (a zero sample rate or time base)".into(),
                })
            })?
        }
    };
    check_rate(decoded.sample_rate)?;
    if decoded.channels.iter().all(Vec::is_empty) {
        return Err(AudioError::NoSamples);
    }
    Ok(decoded)
}

/// Walks a FLAC file's metadata blocks (4-byte headers: last-block flag, type, 24-bit length)
/// and refuses a block longer than the bytes that follow it. symphonia 0.5.5 allocates a
/// PICTURE block's declared length before reading it (the fuzzer found a 2.2-GB request in a
/// 60-byte file: fuzz/regressions/decode_btff).
fn check_flac_metadata(bytes: &[u8]) -> Result<(), AudioError> {
    let mut at = 4usize;
    loop {
        let Some(h) = bytes.get(at..at + 4) else {
            return Err(AudioError::NotAudio { detail: "FLAC metadata is cut short".into() });
        };
        let len = (usize::from(h[1]) << 16) | (usize::from(h[2]) << 8) | usize::from(h[3]);
        let left = bytes.len() - at - 4;
        if len > left {
            return Err(AudioError::NotAudio {
                detail: format!(
                    "a FLAC metadata block declares {len} bytes but only {left} follow: the file is truncated or damaged"
                ),
            });
        }
        check_flac_block(h[0] & 0x7f, &bytes[at + 4..at + 4 + len])?;
        at += 4 + len;
        if h[0] & 0x80 != 0 {
            return Ok(());
        }
    }
}

/// The length fields inside VORBIS_COMMENT (4) and PICTURE (6) blocks must fit their block
/// too: symphonia allocates each before reading it (the fuzzer's third OOM, 4.3 GB).
fn check_flac_block(kind: u8, block: &[u8]) -> Result<(), AudioError> {
    let bad = |what: &str| AudioError::NotAudio {
        detail: format!("a FLAC {what} declares more bytes than its metadata block holds: the file is damaged"),
    };
    let read = |at: &mut usize, le: bool| -> Option<usize> {
        let b = block.get(*at..*at + 4)?;
        *at += 4;
        let b = [b[0], b[1], b[2], b[3]];
        Some(if le { u32::from_le_bytes(b) } else { u32::from_be_bytes(b) } as usize)
    };
    let skip = |at: &mut usize, n: usize| -> bool {
        let ok = n <= block.len().saturating_sub(*at);
        *at = at.saturating_add(n);
        ok
    };
    let mut at = 0usize;
    match kind {
        4 => {
            let vendor = read(&mut at, true).ok_or_else(|| bad("comment vendor string"))?;
            if !skip(&mut at, vendor) {
                return Err(bad("comment vendor string"));
            }
            let count = read(&mut at, true).ok_or_else(|| bad("comment count"))?;
            for _ in 0..count.min(block.len()) {
                let n = read(&mut at, true).ok_or_else(|| bad("comment"))?;
                if !skip(&mut at, n) {
                    return Err(bad("comment"));
                }
            }
        }
        6 => {
            read(&mut at, false).ok_or_else(|| bad("picture"))?;
            for what in ["picture MIME type", "picture description"] {
                let n = read(&mut at, false).ok_or_else(|| bad(what))?;
                if !skip(&mut at, n) {
                    return Err(bad(what));
                }
            }
            for _ in 0..4 {
                read(&mut at, false).ok_or_else(|| bad("picture"))?; // width, height, depth, colours
            }
            let n = read(&mut at, false).ok_or_else(|| bad("picture data"))?;
            if !skip(&mut at, n) {
                return Err(bad("picture data"));
            }
        }
        _ => {}
    }
    Ok(())
}

fn check_rate(rate: u32) -> Result<(), AudioError> {
    if (1000..=768_000).contains(&rate) {
        Ok(())
    } else {
        Err(AudioError::BadSampleRate { rate })
    }
}

fn decode_wav(bytes: &[u8]) -> Result<Decoded, AudioError> {
    let reader = hound::WavReader::new(Cursor::new(bytes)).map_err(|e| match e {
        hound::Error::Unsupported => AudioError::Unsupported {
            detail: "this WAV encoding is not supported (use PCM 8/16/24/32-bit integer or 32-bit float)".into(),
        },
        hound::Error::FormatError(msg) => AudioError::NotAudio { detail: format!("WAV header: {msg}") },
        hound::Error::IoError(e) => AudioError::NotAudio { detail: format!("WAV header is incomplete: {e}") },
        other => AudioError::NotAudio { detail: other.to_string() },
    })?;
    let spec = reader.spec();
    let n_ch = usize::from(spec.channels);
    if n_ch == 0 {
        return Err(AudioError::NotAudio { detail: "WAV header declares 0 channels".into() });
    }
    let expected_frames = u64::from(reader.len()) / n_ch as u64;
    if let Some(decoded) = fast_pcm(bytes, &spec, reader.into_inner().position() as usize, expected_frames) {
        return Ok(decoded);
    }
    let reader =
        hound::WavReader::new(Cursor::new(bytes)).map_err(|e| AudioError::NotAudio { detail: e.to_string() })?;
    // Reserve only what the bytes can hold: a damaged header may declare gigabytes (the
    // fuzzer found one that asked for 6.5 GB; fuzz/regressions/decode_btff).
    let bytes_per_frame = n_ch as u64 * u64::from(spec.bits_per_sample.div_ceil(8).max(1));
    let capacity = expected_frames.min(bytes.len() as u64 / bytes_per_frame);
    let mut channels: Vec<Vec<f32>> = vec![Vec::with_capacity(capacity as usize); n_ch];
    let mut got: u64 = 0;
    // The channel of the next sample, counted rather than taken as `got % n_ch` (a 64-bit
    // division per sample, inside `decode_all`'s 10 % of `biseld infer` under `perf`).
    let mut next_ch = 0usize;
    let mut push = |v: f32| {
        channels[next_ch].push(v);
        next_ch = if next_ch + 1 == n_ch { 0 } else { next_ch + 1 };
    };
    let truncated = match spec.sample_format {
        hound::SampleFormat::Float => {
            if spec.bits_per_sample != 32 {
                return Err(AudioError::Unsupported {
                    detail: format!("{}-bit float WAV (only 32-bit float is supported)", spec.bits_per_sample),
                });
            }
            let mut bad = false;
            for s in reader.into_samples::<f32>() {
                match s {
                    Ok(v) => {
                        push(v);
                        got += 1;
                    }
                    Err(_) => {
                        bad = true;
                        break;
                    }
                }
            }
            bad
        }
        hound::SampleFormat::Int => {
            let bits = spec.bits_per_sample;
            if !(8..=32).contains(&bits) {
                return Err(AudioError::Unsupported { detail: format!("{bits}-bit integer WAV") });
            }
            let scale = 1.0 / f64::from(1u32 << (bits - 1)) as f32;
            let mut bad = false;
            for s in reader.into_samples::<i32>() {
                match s {
                    Ok(v) => {
                        push(v as f32 * scale);
                        got += 1;
                    }
                    Err(_) => {
                        bad = true;
                        break;
                    }
                }
            }
            bad
        }
    };
    if truncated || got < expected_frames * n_ch as u64 {
        return Err(AudioError::Truncated { expected: expected_frames, got: got / n_ch as u64 });
    }
    Ok(Decoded { channels, sample_rate: spec.sample_rate })
}

/// The common WAVs — little-endian RIFF, 16-, 24- or 32-bit integer or 32-bit float
/// samples filling their containers, data complete — converted straight from the bytes.
/// hound (which parsed the header) reads sample by sample through `io::Read`: 28 ns a
/// sample, 40 % of `biseld features` on a 60-s 48-kHz file; this is a vectorizable loop.
/// `None` means "not that simple" (8-bit, padded containers, RIFX/RF64, a short data chunk):
/// hound's path then decodes it and names any problem. Tested equal to hound's path.
fn fast_pcm(bytes: &[u8], spec: &hound::WavSpec, data_start: usize, frames: u64) -> Option<Decoded> {
    let n_ch = usize::from(spec.channels);
    let width = pcm_width(spec)?;
    if bytes.get(..4) != Some(b"RIFF") || wav_block_align(bytes)? != n_ch * width {
        return None;
    }
    let len = usize::try_from(frames).ok()?.checked_mul(n_ch * width)?;
    let data = bytes.get(data_start..data_start.checked_add(len)?)?;
    let mut channels: Vec<Vec<f32>> = vec![Vec::with_capacity(frames as usize); n_ch];
    let pcm = Pcm::new(spec, width);
    for frame in data.chunks_exact(n_ch * width) {
        for (ch, b) in channels.iter_mut().zip(frame.chunks_exact(width)) {
            ch.push(pcm.sample(b));
        }
    }
    Some(Decoded { channels, sample_rate: spec.sample_rate })
}

/// The container width in bytes of the WAV encodings read straight from the bytes (16-, 24-
/// and 32-bit integer, 32-bit float), if `spec` is one of them.
fn pcm_width(spec: &hound::WavSpec) -> Option<usize> {
    match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Int, 16) => Some(2),
        (hound::SampleFormat::Int, 24) => Some(3),
        (hound::SampleFormat::Int | hound::SampleFormat::Float, 32) => Some(4),
        _ => None,
    }
}

/// One little-endian PCM sample's bytes → f32 (full scale ±1), as [`fast_pcm`] and
/// [`WavBlocks`] both read them.
#[derive(Debug, Clone, Copy)]
struct Pcm {
    float: bool,
    width: usize,
    scale: f32,
}

impl Pcm {
    fn new(spec: &hound::WavSpec, width: usize) -> Self {
        let float = spec.sample_format == hound::SampleFormat::Float;
        Self { float, width, scale: 1.0 / (1u64 << (spec.bits_per_sample - 1)) as f32 }
    }

    #[inline]
    fn sample(self, b: &[u8]) -> f32 {
        match (self.float, self.width) {
            (true, _) => f32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            (_, 2) => f32::from(i16::from_le_bytes([b[0], b[1]])) * self.scale,
            (_, 3) => (i32::from_le_bytes([0, b[0], b[1], b[2]]) >> 8) as f32 * self.scale,
            _ => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f32 * self.scale,
        }
    }
}

/// One block of samples of both ears: (left, right), equally long.
pub type EarBlock = (Vec<f32>, Vec<f32>);

/// A WAV file read block by block (`biseld infer` on long files: memory bounded by a block,
/// not the recording). Handles the encodings `fast_pcm` reads (little-endian RIFF, 16-,
/// 24-, 32-bit integer or 32-bit float filling their containers) and gives the samples
/// [`decode`] gives, with the same checks (channel pick, NaN/Inf, ±[`MAX_ABS_SAMPLE`],
/// truncation, sample rate); the error of a bad sample names its frame in the file.
#[derive(Debug)]
pub struct WavBlocks<R> {
    reader: R,
    pcm: Pcm,
    channels: usize,
    pick: (usize, usize),
    sample_rate: u32,
    frames: u64,
    frames_read: u64,
    buf: Vec<u8>,
}

impl<R: std::io::Read> WavBlocks<std::io::Chain<Cursor<Vec<u8>>, R>> {
    /// `head`: the file's first bytes (at least its header: 64 KiB is plenty for any usual
    /// WAV); `rest`: the bytes after them. `Ok(None)` when the file is not one of the
    /// encodings read here (the caller decodes the whole file with [`decode`] instead).
    pub fn new(head: Vec<u8>, rest: R, pick: ChannelPick) -> Result<Option<Self>, AudioError> {
        if head.get(..4) != Some(b"RIFF") {
            return Ok(None);
        }
        let Ok(reader) = hound::WavReader::new(Cursor::new(head.as_slice())) else {
            return Ok(None); // a damaged or long header: the whole-file path names the problem
        };
        let spec = reader.spec();
        let n_ch = usize::from(spec.channels);
        let frames = u64::from(reader.len()) / n_ch.max(1) as u64;
        let data_start = reader.into_inner().position();
        let Some(width) = pcm_width(&spec) else { return Ok(None) };
        if n_ch == 0 || wav_block_align(&head) != Some(n_ch * width) {
            return Ok(None);
        }
        check_rate(spec.sample_rate)?;
        let pick = pick.indices(n_ch)?;
        if frames == 0 {
            return Err(AudioError::NoSamples);
        }
        let mut head = Cursor::new(head);
        head.set_position(data_start); // hound read the header from `head`: the data starts in it
        Ok(Some(Self {
            reader: std::io::Read::chain(head, rest),
            pcm: Pcm::new(&spec, width),
            channels: n_ch,
            pick,
            sample_rate: spec.sample_rate,
            frames,
            frames_read: 0,
            buf: Vec::new(),
        }))
    }
}

impl<R: std::io::Read> WavBlocks<R> {
    pub fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    /// Sample frames the header announces.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The next up to `max_frames` sample frames of both ears, or `None` at the end.
    pub fn next_block(&mut self, max_frames: usize) -> Result<Option<EarBlock>, AudioError> {
        let n = (self.frames - self.frames_read).min(max_frames.max(1) as u64) as usize;
        if n == 0 {
            return Ok(None);
        }
        let frame_bytes = self.channels * self.pcm.width;
        self.buf.resize(n * frame_bytes, 0);
        let mut filled = 0;
        while filled < self.buf.len() {
            match self.reader.read(&mut self.buf[filled..]) {
                Ok(0) => break,
                Ok(k) => filled += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(AudioError::NotAudio { detail: format!("reading the WAV data failed: {e}") }),
            }
        }
        if filled < self.buf.len() {
            let got = self.frames_read + (filled / frame_bytes) as u64;
            return Err(AudioError::Truncated { expected: self.frames, got });
        }
        let (l, r) = self.pick;
        let w = self.pcm.width;
        let (mut left, mut right) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for (i, f) in self.buf.chunks_exact(frame_bytes).enumerate() {
            for (ch, out) in [(l, &mut left), (r, &mut right)] {
                let value = self.pcm.sample(&f[ch * w..(ch + 1) * w]);
                let frame = self.frames_read as usize + i;
                if !value.is_finite() {
                    return Err(AudioError::NonFinite { channel: ch, frame, value });
                }
                if value.abs() > MAX_ABS_SAMPLE {
                    return Err(AudioError::OutOfRange { channel: ch, frame, value, limit: MAX_ABS_SAMPLE });
                }
                out.push(value);
            }
        }
        self.frames_read += n as u64;
        Ok(Some((left, right)))
    }
}

/// The `nBlockAlign` of a little-endian RIFF/WAVE file's first `fmt ` chunk, if there is one.
fn wav_block_align(bytes: &[u8]) -> Option<usize> {
    let u32_at = |i: usize| bytes.get(i..i + 4).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize);
    if bytes.get(8..12) != Some(b"WAVE") {
        return None;
    }
    let mut at = 12usize;
    while let (Some(id), Some(size)) = (bytes.get(at..at + 4), u32_at(at + 4)) {
        if id == b"fmt " {
            return bytes.get(at + 20..at + 22).map(|b| usize::from(u16::from_le_bytes([b[0], b[1]])));
        }
        at = at.checked_add(8)?.checked_add(size)?.checked_add(size & 1)?;
    }
    None
}

fn decode_symphonia(bytes: &[u8]) -> Result<Decoded, AudioError> {
    use symphonia::core::audio::SampleBuffer;
    use symphonia::core::codecs::{DecoderOptions, CODEC_TYPE_NULL};
    use symphonia::core::errors::Error as SymErr;
    use symphonia::core::formats::FormatOptions;
    use symphonia::core::io::MediaSourceStream;
    use symphonia::core::meta::MetadataOptions;
    use symphonia::core::probe::Hint;

    let not_audio = |e: SymErr| AudioError::NotAudio { detail: e.to_string() };
    let mss = MediaSourceStream::new(Box::new(Cursor::new(bytes.to_vec())), Default::default());
    let probed = symphonia::default::get_probe()
        .format(&Hint::new(), mss, &FormatOptions::default(), &MetadataOptions::default())
        .map_err(|e| AudioError::NotAudio { detail: format!("unrecognised format ({e})") })?;
    let mut format = probed.format;
    let track = format
        .tracks()
        .iter()
        .find(|t| t.codec_params.codec != CODEC_TYPE_NULL)
        .ok_or_else(|| AudioError::NotAudio { detail: "the container holds no audio track".into() })?;
    let track_id = track.id;
    let sample_rate = track
        .codec_params
        .sample_rate
        .ok_or_else(|| AudioError::NotAudio { detail: "the audio track has no sample rate".into() })?;
    let mut decoder = symphonia::default::get_codecs()
        .make(&track.codec_params, &DecoderOptions::default())
        .map_err(|e| AudioError::Unsupported { detail: e.to_string() })?;
    let mut channels: Vec<Vec<f32>> = Vec::new();
    let mut buf: Option<SampleBuffer<f32>> = None;
    loop {
        let packet = match format.next_packet() {
            Ok(p) => p,
            Err(SymErr::IoError(e)) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(SymErr::ResetRequired) => break,
            Err(e) => return Err(not_audio(e)),
        };
        if packet.track_id() != track_id {
            continue;
        }
        let audio = match decoder.decode(&packet) {
            Ok(a) => a,
            Err(SymErr::DecodeError(_)) => continue, // a corrupt packet: skip it, as players do
            Err(e) => return Err(not_audio(e)),
        };
        let spec = *audio.spec();
        let n_ch = spec.channels.count();
        if channels.is_empty() {
            channels = vec![Vec::new(); n_ch];
        }
        let sb = buf.get_or_insert_with(|| SampleBuffer::new(audio.capacity() as u64, spec));
        if sb.capacity() < audio.frames() * n_ch {
            *sb = SampleBuffer::new(audio.capacity() as u64, spec);
        }
        sb.copy_interleaved_ref(audio);
        for (i, v) in sb.samples().iter().enumerate() {
            if let Some(ch) = channels.get_mut(i % n_ch) {
                ch.push(*v);
            }
        }
    }
    if channels.is_empty() {
        return Err(AudioError::NoSamples);
    }
    Ok(Decoded { channels, sample_rate })
}

/// Encodes stereo audio as a 32-bit float WAV file in memory.
pub fn encode_wav_f32(audio: &Stereo) -> Vec<u8> {
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: audio.sample_rate,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let mut cursor = Cursor::new(Vec::with_capacity(44 + audio.len() * 8));
    {
        // Writing into a Vec cannot fail except on allocation failure.
        let mut w = hound::WavWriter::new(&mut cursor, spec).expect("in-memory WAV header");
        for (l, r) in audio.left.iter().zip(&audio.right) {
            w.write_sample(*l).expect("in-memory WAV write");
            w.write_sample(*r).expect("in-memory WAV write");
        }
        w.finalize().expect("in-memory WAV finalize");
    }
    cursor.into_inner()
}

/// How many samples a recording of `samples` samples at `from` Hz has after resampling to
/// `to` Hz: `ceil(samples · to / from)`, what [`resample`] and [`Resampler`] give.
pub fn resampled_len(samples: u64, from: u32, to: u32) -> u64 {
    (u128::from(samples) * u128::from(to)).div_ceil(u128::from(from.max(1))) as u64
}

/// Resamples a whole stereo signal (band-limited). The output has
/// `ceil(len · to / from)` samples ([`resampled_len`]), aligned with the input (the
/// resampler's delay removed).
pub fn resample(audio: &Stereo, to: u32) -> Result<Stereo, AudioError> {
    if audio.sample_rate == to {
        return Ok(audio.clone());
    }
    let mut rs = Resampler::new(audio.sample_rate, to)?;
    // Fed a second at a time: `push` copies what it is given into its pending buffer, so one
    // push of a whole hour held a second copy of the input (1.4 GB at 48 kHz). The output is
    // the same either way (`streaming_resampler_equals_whole_buffer`).
    let n_out = resampled_len(audio.len() as u64, audio.sample_rate, to) as usize;
    let (mut left, mut right) = (Vec::with_capacity(n_out), Vec::with_capacity(n_out));
    let block = audio.sample_rate as usize;
    for (l, r) in audio.left.chunks(block).zip(audio.right.chunks(block)) {
        let (l2, r2) = rs.push(l, r)?;
        left.extend(l2);
        right.extend(r2);
    }
    let (l2, r2) = rs.finish()?;
    left.extend(l2);
    right.extend(r2);
    Ok(Stereo { left, right, sample_rate: to })
}

/// A streaming stereo resampler (used for the live microphone and for whole files).
///
/// `push` returns the output samples that are complete so far; `finish` flushes the rest.
/// Over a stream, the concatenated output equals what [`resample`] gives for the whole input.
pub struct Resampler {
    from: u32,
    to: u32,
    inner: Option<FftFixedIn<f32>>,
    pending: [Vec<f32>; 2],
    delay_to_skip: usize,
    consumed: u64,
    produced: u64,
}

impl std::fmt::Debug for Resampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Resampler").field("from", &self.from).field("to", &self.to).finish()
    }
}

impl Resampler {
    /// Smallest input chunk of the FFT resampler (a throughput/latency trade-off: 1024 input
    /// samples at 48 kHz is 21 ms); see [`Resampler::chunk`].
    const CHUNK: usize = 1024;

    /// The input chunk for `from` → `to` Hz: the smallest multiple of `from / gcd` of at
    /// least [`Self::CHUNK`] samples whose FFT sizes in and out (`from / gcd · m`,
    /// `to / gcd · m`) have no prime factor above 5, else above 7. rubato rounds the chunk
    /// up to a multiple of `from / gcd` itself: 1024 at 48 kHz became FFTs of 1026 = 2·3³·19
    /// and 684, and rustfft's prime-19 butterflies took a tenth of `biseld infer` on a 60-s
    /// file; now 48 kHz uses 1080 → 720 and 44.1 kHz 1323 → 960 (tested).
    fn chunk(from: u32, to: u32) -> usize {
        fn gcd(a: u64, b: u64) -> u64 {
            if b == 0 {
                a
            } else {
                gcd(b, a % b)
            }
        }
        fn smooth(mut n: u64, primes: &[u64]) -> bool {
            for p in primes {
                while n.is_multiple_of(*p) {
                    n /= p;
                }
            }
            n == 1
        }
        let g = gcd(u64::from(from), u64::from(to));
        let (a, b) = (u64::from(from) / g, u64::from(to) / g);
        let first = (Self::CHUNK as u64).div_ceil(a);
        // A rate with a large prime factor has no smooth multiple: rubato's rounding then.
        [&[2, 3, 5][..], &[2, 3, 5, 7][..]]
            .iter()
            .find_map(|primes| (first..first + 4096).find(|m| smooth(a * m, primes) && smooth(b * m, primes)))
            .map_or(Self::CHUNK, |m| (a * m) as usize)
    }

    pub fn new(from: u32, to: u32) -> Result<Self, AudioError> {
        check_rate(from)?;
        check_rate(to)?;
        let inner = if from == to {
            None
        } else {
            Some(
                FftFixedIn::<f32>::new(from as usize, to as usize, Self::chunk(from, to), 2, 2)
                    .map_err(|e| AudioError::Resample { from, to, detail: e.to_string() })?,
            )
        };
        let delay_to_skip = inner.as_ref().map_or(0, |r| r.output_delay());
        Ok(Self { from, to, inner, pending: [Vec::new(), Vec::new()], delay_to_skip, consumed: 0, produced: 0 })
    }

    /// Output samples owed for the input consumed so far: ceil(consumed · to / from).
    fn owed(&self) -> u64 {
        resampled_len(self.consumed, self.from, self.to)
    }

    fn emit(&mut self, mut out: Vec<Vec<f32>>, limit: Option<u64>) -> (Vec<f32>, Vec<f32>) {
        let skip = self.delay_to_skip.min(out[0].len());
        self.delay_to_skip -= skip;
        let mut r = out.pop().unwrap_or_default();
        let mut l = out.pop().unwrap_or_default();
        l.drain(..skip);
        r.drain(..skip);
        if let Some(limit) = limit {
            let keep = limit.saturating_sub(self.produced).min(l.len() as u64) as usize;
            l.truncate(keep);
            r.truncate(keep);
        }
        self.produced += l.len() as u64;
        (l, r)
    }

    /// Feeds samples; returns the resampled samples that are complete.
    pub fn push(&mut self, left: &[f32], right: &[f32]) -> Result<(Vec<f32>, Vec<f32>), AudioError> {
        if left.len() != right.len() {
            return Err(AudioError::LengthMismatch { left: left.len(), right: right.len() });
        }
        self.consumed += left.len() as u64;
        let (from, to) = (self.from, self.to);
        let Some(inner) = self.inner.as_mut() else {
            self.produced += left.len() as u64;
            return Ok((left.to_vec(), right.to_vec()));
        };
        self.pending[0].extend_from_slice(left);
        self.pending[1].extend_from_slice(right);
        let mut out_l = Vec::new();
        let mut out_r = Vec::new();
        let mut start = 0;
        let mut chunks = Vec::new();
        while self.pending[0].len() - start >= inner.input_frames_next() {
            let n = inner.input_frames_next();
            let chunk = [&self.pending[0][start..start + n], &self.pending[1][start..start + n]];
            let out =
                inner.process(&chunk, None).map_err(|e| AudioError::Resample { from, to, detail: e.to_string() })?;
            chunks.push(out);
            start += n;
        }
        self.pending[0].drain(..start);
        self.pending[1].drain(..start);
        for out in chunks {
            let (l, r) = self.emit(out, None);
            out_l.extend(l);
            out_r.extend(r);
        }
        Ok((out_l, out_r))
    }

    /// Flushes the stream: returns the remaining output so that the total output length
    /// is `ceil(total_input · to / from)`. The resampler is then reset to a fresh state.
    pub fn finish(&mut self) -> Result<(Vec<f32>, Vec<f32>), AudioError> {
        let (from, to) = (self.from, self.to);
        let owed = self.owed();
        let mut out_l = Vec::new();
        let mut out_r = Vec::new();
        if self.inner.is_some() {
            // An empty partial chunk is refused by rubato ("insufficient buffer size 0"):
            // with nothing pending, flush with `None` from the start.
            let mut first = !self.pending[0].is_empty();
            while self.produced < owed {
                let inner = self.inner.as_mut().expect("checked above");
                let out = if first {
                    first = false;
                    let chunk = [&self.pending[0][..], &self.pending[1][..]];
                    inner.process_partial(Some(&chunk), None)
                } else {
                    inner.process_partial::<&[f32]>(None, None)
                }
                .map_err(|e| AudioError::Resample { from, to, detail: e.to_string() })?;
                let (l, r) = self.emit(out, Some(owed));
                out_l.extend(l);
                out_r.extend(r);
            }
        }
        *self = Self::new(from, to)?;
        Ok((out_l, out_r))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn channel_picks_parse_and_bad_ones_are_named() {
        use super::ChannelPick;
        assert_eq!("".parse::<ChannelPick>(), Ok(ChannelPick::Stereo));
        assert_eq!(" 2, 5 ".parse::<ChannelPick>(), Ok(ChannelPick::Pair(2, 5)));
        for bad in ["2", "a,b", "1,2,3", "-1,0"] {
            let e = bad.parse::<ChannelPick>().unwrap_err();
            assert!(e.contains(bad) && e.contains("L,R"), "{e}");
        }
    }

    use super::*;

    fn wav_bytes(spec: hound::WavSpec, frames: usize, f: impl Fn(usize, usize) -> f64) -> Vec<u8> {
        let mut c = Cursor::new(Vec::new());
        {
            let mut w = hound::WavWriter::new(&mut c, spec).unwrap();
            for i in 0..frames {
                for ch in 0..usize::from(spec.channels) {
                    let v = f(i, ch);
                    match spec.sample_format {
                        hound::SampleFormat::Float => w.write_sample(v as f32).unwrap(),
                        hound::SampleFormat::Int => {
                            let m = f64::from(1u32 << (spec.bits_per_sample - 1));
                            let q = (v * m).round().clamp(-m, m - 1.0) as i32;
                            w.write_sample(q).unwrap()
                        }
                    }
                }
            }
            w.finalize().unwrap();
        }
        c.into_inner()
    }

    fn spec(ch: u16, bits: u16, float: bool) -> hound::WavSpec {
        hound::WavSpec {
            channels: ch,
            sample_rate: 32_000,
            bits_per_sample: bits,
            sample_format: if float { hound::SampleFormat::Float } else { hound::SampleFormat::Int },
        }
    }

    #[test]
    fn fast_pcm_path_equals_hounds_sample_reader() {
        let sig = |i: usize, c: usize| ((i * 7 + c * 13) % 201) as f64 / 100.0 - 1.0;
        for (bits, float) in [(16, false), (24, false), (32, false), (32, true), (8, false)] {
            for ch in [1u16, 2, 3] {
                let bytes = wav_bytes(spec(ch, bits, float), 777, sig);
                let reader = hound::WavReader::new(Cursor::new(&bytes[..])).unwrap();
                let scale = 1.0 / f64::from(1u32 << (bits - 1)) as f32;
                let mut want = vec![Vec::new(); usize::from(ch)];
                let all: Vec<f32> = if float {
                    reader.into_samples::<f32>().map(Result::unwrap).collect()
                } else {
                    reader.into_samples::<i32>().map(|v| v.unwrap() as f32 * scale).collect()
                };
                for (i, v) in all.into_iter().enumerate() {
                    want[i % usize::from(ch)].push(v);
                }
                let got = decode_wav(&bytes).unwrap();
                assert_eq!(got.channels, want, "{bits}-bit float={float} {ch} ch");
                // The fast path takes all but 8-bit (unsigned) files; a cut file goes to hound.
                let r = hound::WavReader::new(Cursor::new(&bytes[..])).unwrap();
                let (sp, frames) = (r.spec(), u64::from(r.len()) / u64::from(ch));
                let start = r.into_inner().position() as usize;
                assert_eq!(fast_pcm(&bytes, &sp, start, frames).is_some(), bits != 8);
                assert!(fast_pcm(&bytes[..bytes.len() - 1], &sp, start, frames).is_none());
            }
        }
    }

    #[test]
    fn resampler_chunks_give_smooth_fft_sizes() {
        assert_eq!(Resampler::chunk(48_000, 32_000), 1080);
        assert_eq!(Resampler::chunk(44_100, 32_000), 1323);
        assert_eq!(Resampler::chunk(96_000, 32_000), 1080);
        assert_eq!(Resampler::chunk(16_000, 32_000), 1024);
        // A prime rate has no smooth multiple: rubato's own rounding (the old behaviour).
        assert_eq!(Resampler::chunk(7_919, 32_000), Resampler::CHUNK);
        for from in [8_000, 11_025, 22_050, 24_000, 44_100, 48_000, 88_200, 96_000, 192_000] {
            let c = Resampler::chunk(from, 32_000);
            assert!((Resampler::CHUNK..4 * Resampler::CHUNK).contains(&c), "{from} Hz: chunk {c}");
        }
    }

    #[test]
    fn every_pcm_depth_and_float_decodes_to_the_same_signal() {
        let sig = |i: usize, ch: usize| 0.5 * ((i as f64) * 0.01 + ch as f64).sin();
        for (bits, float, tol) in
            [(8, false, 1.0 / 100.0), (16, false, 1e-4), (24, false, 1e-6), (32, false, 1e-7), (32, true, 1e-7)]
        {
            let bytes = wav_bytes(spec(2, bits, float), 500, sig);
            let st = decode(&bytes, ChannelPick::Stereo).unwrap();
            assert_eq!(st.len(), 500);
            for i in 0..500 {
                assert!((f64::from(st.left[i]) - sig(i, 0)).abs() < tol, "{bits}-bit left sample {i}");
                assert!((f64::from(st.right[i]) - sig(i, 1)).abs() < tol, "{bits}-bit right sample {i}");
            }
        }
    }

    #[test]
    fn mono_many_channels_and_picking() {
        let mono = wav_bytes(spec(1, 16, false), 10, |_, _| 0.1);
        assert_eq!(decode(&mono, ChannelPick::Stereo), Err(AudioError::Mono));
        let eight = wav_bytes(spec(8, 16, false), 10, |_, ch| ch as f64 / 10.0);
        assert_eq!(decode(&eight, ChannelPick::Stereo), Err(AudioError::TooManyChannels { channels: 8 }));
        let st = decode(&eight, ChannelPick::Pair(3, 6)).unwrap();
        assert!((st.left[0] - 0.3).abs() < 1e-3 && (st.right[0] - 0.6).abs() < 1e-3);
        assert_eq!(decode(&eight, ChannelPick::Pair(3, 8)), Err(AudioError::NoSuchChannel { index: 8, channels: 8 }));
    }

    #[test]
    fn empty_truncated_text_and_nan_are_named_errors() {
        assert_eq!(decode(&[], ChannelPick::Stereo), Err(AudioError::Empty));
        let good = wav_bytes(spec(2, 16, false), 1000, |_, _| 0.1);
        let cut = &good[..good.len() - 100];
        assert!(matches!(decode(cut, ChannelPick::Stereo), Err(AudioError::Truncated { expected: 1000, .. })));
        assert!(matches!(decode(&good[..20], ChannelPick::Stereo), Err(AudioError::NotAudio { .. })));
        let text = b"frame,class,azimuth,elevation\n0,1,30,0\n".repeat(20);
        assert!(matches!(decode(&text, ChannelPick::Stereo), Err(AudioError::NotAudio { .. })));
        let nan = wav_bytes(spec(2, 32, true), 10, |i, ch| if i == 7 && ch == 1 { f64::NAN } else { 0.0 });
        assert!(matches!(decode(&nan, ChannelPick::Stereo), Err(AudioError::NonFinite { channel: 1, frame: 7, .. })));
        // Found by fuzzing (fuzz/regressions/decode_btff): finite but absurd float samples
        // overflowed the spectra; they are refused, while a few times full scale still works.
        let huge = wav_bytes(spec(2, 32, true), 10, |i, _| if i == 3 { 1.27e38 } else { 0.0 });
        let e = decode(&huge, ChannelPick::Stereo).unwrap_err();
        assert!(matches!(e, AudioError::OutOfRange { channel: 0, frame: 3, .. }), "{e}");
        assert!(e.to_string().contains("full scale"));
        // A FLAC metadata block longer than the file (symphonia would allocate it first).
        let mut flac = b"fLaC".to_vec();
        flac.extend_from_slice(&[0x86, 0x80, 0x00, 0x00]); // last block, PICTURE, 8 MiB
        flac.extend_from_slice(&[0u8; 40]);
        let e = decode(&flac, ChannelPick::Stereo).unwrap_err();
        assert!(e.to_string().contains("declares 8388608 bytes"), "{e}");
        let mut hidden = b"R\xc9FF(\0\0\0WAVEfmt ".to_vec();
        hidden.extend_from_slice(&flac);
        assert!(decode(&hidden, ChannelPick::Stereo).unwrap_err().to_string().contains("declares 8388608"));
        let hot = wav_bytes(spec(2, 32, true), 10, |_, _| 4.0);
        assert!(decode(&hot, ChannelPick::Stereo).is_ok());
        let empty = wav_bytes(spec(2, 16, false), 0, |_, _| 0.0);
        assert_eq!(decode(&empty, ChannelPick::Stereo), Err(AudioError::NoSamples));
    }

    #[test]
    fn resampled_length_is_ceil_of_ratio_and_a_tone_survives() {
        for (from, n) in [
            (8_000u32, 1usize),
            (8_000, 4_000),
            (44_100, 44_100),
            (48_000, 12_345),
            (48_000, 2_048),
            (96_000, 9_600),
            (96_000, 3 * 1024),
        ] {
            let f0 = 1000.0;
            let x: Vec<f32> =
                (0..n).map(|i| (2.0 * std::f64::consts::PI * f0 * i as f64 / f64::from(from)).sin() as f32).collect();
            let st = Stereo::new(x.clone(), x, from).unwrap();
            let out = resample(&st, 32_000).unwrap();
            let expect = (n as u64 * 32_000).div_ceil(u64::from(from)) as usize;
            assert_eq!(out.len(), expect, "length from {from} Hz, {n} samples");
            assert_eq!(resampled_len(n as u64, from, 32_000), expect as u64);
            assert!(out.left.iter().all(|v| v.is_finite()));
            if n >= 4000 {
                // Away from the edges, the output is the same 1 kHz sine at 32 kHz: unit
                // amplitude, and aligned to within one output sample (rubato's FFT
                // resampler has a fractional delay for some ratios, e.g. 1/3 sample at 3:2).
                let m = out.len();
                let w = 2.0 * std::f64::consts::PI * f0 / 32_000.0;
                let (mut c, mut s) = (0.0, 0.0);
                let range = m / 4..3 * m / 4;
                for i in range.clone() {
                    c += f64::from(out.left[i]) * (w * i as f64).cos();
                    s += f64::from(out.left[i]) * (w * i as f64).sin();
                }
                let k = 2.0 / range.len() as f64;
                let (amp, phase) = ((c * k).hypot(s * k), (c * k).atan2(s * k));
                assert!((amp - 1.0).abs() < 2e-3, "from {from} Hz: amplitude {amp}");
                assert!((phase / w).abs() < 1.0, "from {from} Hz: delay {} samples", -phase / w);
            }
        }
    }

    #[test]
    fn streaming_resampler_equals_whole_buffer() {
        let n = 20_000;
        let x: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1000) as f32 / 1000.0 - 0.5).collect();
        let st = Stereo::new(x.clone(), x.iter().map(|v| -v).collect(), 48_000).unwrap();
        let whole = resample(&st, 32_000).unwrap();
        let mut rs = Resampler::new(48_000, 32_000).unwrap();
        let (mut l, mut r) = (Vec::new(), Vec::new());
        for (a, b) in st.left.chunks(333).zip(st.right.chunks(333)) {
            let (x, y) = rs.push(a, b).unwrap();
            l.extend(x);
            r.extend(y);
        }
        let (x, y) = rs.finish().unwrap();
        l.extend(x);
        r.extend(y);
        assert_eq!(l, whole.left);
        assert_eq!(r, whole.right);
    }
}

//! The remote-head stream (docs/REMOTE.md): the binary messages `biseld send` and the
//! operator view exchange over a WebSocket, and the listener's jitter buffer.
//!
//! Every message starts with the same 8 bytes: the magic `BSLD`, the protocol version
//! ([`VERSION`]), the message kind, and two zero bytes. All numbers are little-endian.
//!
//! | kind | direction | after the prefix |
//! |---|---|---|
//! | 1 audio | sender → listener | format u8 (1 = s16, 2 = f32), 0 u8, channels u16, rate u32, sequence u64, capture µs i64, frames u32, stream id u32, then `frames × channels` interleaved samples |
//! | 2 ping | listener → sender | the listener's clock, ms, f64 |
//! | 3 pong | sender → listener | the ping's clock, ms, f64; the sender's wall clock, µs since the Unix epoch, i64 |
//!
//! The capture time is the sender's wall clock (µs since the Unix epoch) at the frame's first
//! sample. The sequence number counts frames from 0 per stream; the stream id is drawn anew
//! each time a sender starts, so a listener can tell a restart from a late frame. Pure code:
//! the same functions run in the sender (native) and in the page (wasm).

use std::collections::BTreeMap;
use std::fmt;

/// The first four bytes of every message.
pub const MAGIC: [u8; 4] = *b"BSLD";
/// The protocol version this build speaks.
pub const VERSION: u8 = 1;
/// Bytes before an audio message's samples.
pub const AUDIO_HEADER_LEN: usize = 40;
/// Bytes of a ping message.
pub const PING_LEN: usize = 16;
/// Bytes of a pong message.
pub const PONG_LEN: usize = 24;
/// The most sample frames one audio message may carry (100 ms at 48 kHz).
pub const MAX_FRAMES: u32 = 4_800;
/// The most channels an audio message may carry.
pub const MAX_CHANNELS: u16 = 8;
/// The sample rates an audio message may declare.
pub const RATES: std::ops::RangeInclusive<u32> = 8_000..=192_000;

const KIND_AUDIO: u8 = 1;
const KIND_PING: u8 = 2;
const KIND_PONG: u8 = 3;

/// A message that is not one of this protocol's, and why.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    #[error("a message of {0} bytes is shorter than the 8-byte prefix")]
    TooShort(usize),
    #[error("the message does not start with the magic bytes BSLD (not a BiSELD stream)")]
    BadMagic,
    #[error("protocol version {got} is not spoken here (this build speaks version {VERSION}); update the older side")]
    Version { got: u8 },
    #[error("message kind {0} is unknown (1 audio, 2 ping, 3 pong)")]
    UnknownKind(u8),
    #[error("a {kind} message has {got} bytes where {want} were expected")]
    Length { kind: &'static str, got: usize, want: usize },
    #[error("sample format {0} is unknown (1 = 16-bit integer, 2 = 32-bit float)")]
    Format(u8),
    #[error("{0} channels: an audio message carries 1 to {MAX_CHANNELS}")]
    Channels(u16),
    #[error("a sample rate of {0} Hz is outside 8,000–192,000 Hz")]
    Rate(u32),
    #[error("{0} sample frames in one message: at most {MAX_FRAMES}")]
    Frames(u32),
    #[error("sample {0} is not a finite number")]
    NotFinite(usize),
    #[error("the {0} field is not a finite number")]
    Clock(&'static str),
}

/// How the samples travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleFormat {
    /// 16-bit signed integers (full scale ±32768).
    S16,
    /// 32-bit floats (full scale ±1).
    F32,
}

impl SampleFormat {
    fn code(self) -> u8 {
        match self {
            SampleFormat::S16 => 1,
            SampleFormat::F32 => 2,
        }
    }

    /// Bytes per sample.
    pub fn bytes(self) -> usize {
        match self {
            SampleFormat::S16 => 2,
            SampleFormat::F32 => 4,
        }
    }
}

impl std::str::FromStr for SampleFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "s16" => Ok(SampleFormat::S16),
            "f32" => Ok(SampleFormat::F32),
            _ => Err(format!("sample format '{s}' is unknown: use s16 or f32")),
        }
    }
}

/// Interleaved samples, as they travel.
#[derive(Debug, Clone, PartialEq)]
pub enum Samples {
    S16(Vec<i16>),
    F32(Vec<f32>),
}

impl Samples {
    pub fn format(&self) -> SampleFormat {
        match self {
            Samples::S16(_) => SampleFormat::S16,
            Samples::F32(_) => SampleFormat::F32,
        }
    }

    pub fn len(&self) -> usize {
        match self {
            Samples::S16(v) => v.len(),
            Samples::F32(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Interleaved floats in `format`: an s16 sample is `round(x · 32768)` clamped, so a
    /// 16-bit source read as `i / 32768` travels bit for bit.
    pub fn from_f32(format: SampleFormat, interleaved: &[f32]) -> Self {
        match format {
            SampleFormat::F32 => Samples::F32(interleaved.to_vec()),
            SampleFormat::S16 => Samples::S16(
                interleaved.iter().map(|&x| (f64::from(x) * 32768.0).round().clamp(-32768.0, 32767.0) as i16).collect(),
            ),
        }
    }

    /// Channel `c` of `channels` as floats (s16 as `i / 32768`).
    pub fn channel(&self, c: usize, channels: usize) -> Vec<f32> {
        match self {
            Samples::S16(v) => v.iter().skip(c).step_by(channels).map(|&s| f32::from(s) / 32768.0).collect(),
            Samples::F32(v) => v.iter().skip(c).step_by(channels).copied().collect(),
        }
    }
}

/// One audio message.
#[derive(Debug, Clone, PartialEq)]
pub struct AudioFrame {
    pub stream: u32,
    pub seq: u64,
    pub rate: u32,
    pub channels: u16,
    /// The sender's wall clock at the first sample, µs since the Unix epoch.
    pub capture_us: i64,
    pub samples: Samples,
}

impl AudioFrame {
    /// Sample frames (samples per channel).
    pub fn frames(&self) -> usize {
        self.samples.len() / usize::from(self.channels.max(1))
    }

    /// The frame's duration, µs.
    pub fn duration_us(&self) -> i64 {
        (self.frames() as i64 * 1_000_000) / i64::from(self.rate.max(1))
    }

    /// The message bytes. Fails on a frame this protocol cannot carry.
    pub fn encode(&self) -> Result<Vec<u8>, WireError> {
        check_audio(self.channels, self.rate, self.samples.len())?;
        let frames = (self.samples.len() / usize::from(self.channels)) as u32;
        let mut b = Vec::with_capacity(AUDIO_HEADER_LEN + self.samples.len() * self.samples.format().bytes());
        prefix(&mut b, KIND_AUDIO);
        b.extend_from_slice(&[self.samples.format().code(), 0]);
        b.extend_from_slice(&self.channels.to_le_bytes());
        b.extend_from_slice(&self.rate.to_le_bytes());
        b.extend_from_slice(&self.seq.to_le_bytes());
        b.extend_from_slice(&self.capture_us.to_le_bytes());
        b.extend_from_slice(&frames.to_le_bytes());
        b.extend_from_slice(&self.stream.to_le_bytes());
        match &self.samples {
            Samples::S16(v) => v.iter().for_each(|s| b.extend_from_slice(&s.to_le_bytes())),
            Samples::F32(v) => {
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return Err(WireError::NotFinite(i));
                }
                v.iter().for_each(|s| b.extend_from_slice(&s.to_le_bytes()));
            }
        }
        Ok(b)
    }
}

/// One message of the protocol.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    Audio(AudioFrame),
    /// The listener's clock (ms) when it sent the ping.
    Ping {
        client_ms: f64,
    },
    /// The ping's clock, echoed, and the sender's wall clock (µs since the Unix epoch).
    Pong {
        client_ms: f64,
        sender_us: i64,
    },
}

impl Message {
    /// The message bytes.
    pub fn encode(&self) -> Result<Vec<u8>, WireError> {
        match self {
            Message::Audio(a) => a.encode(),
            Message::Ping { client_ms } => {
                if !client_ms.is_finite() {
                    return Err(WireError::Clock("ping"));
                }
                let mut b = Vec::with_capacity(PING_LEN);
                prefix(&mut b, KIND_PING);
                b.extend_from_slice(&client_ms.to_le_bytes());
                Ok(b)
            }
            Message::Pong { client_ms, sender_us } => {
                let mut b = Vec::with_capacity(PONG_LEN);
                prefix(&mut b, KIND_PONG);
                b.extend_from_slice(&client_ms.to_le_bytes());
                b.extend_from_slice(&sender_us.to_le_bytes());
                Ok(b)
            }
        }
    }

    /// Reads one message; every way it can be wrong is a [`WireError`], never a panic.
    pub fn decode(b: &[u8]) -> Result<Self, WireError> {
        if b.len() < 8 {
            return Err(WireError::TooShort(b.len()));
        }
        if b[..4] != MAGIC {
            return Err(WireError::BadMagic);
        }
        if b[4] != VERSION {
            return Err(WireError::Version { got: b[4] });
        }
        let want = |kind, want: usize| {
            if b.len() == want {
                Ok(())
            } else {
                Err(WireError::Length { kind, got: b.len(), want })
            }
        };
        match b[5] {
            KIND_AUDIO => decode_audio(b).map(Message::Audio),
            KIND_PING => {
                want("ping", PING_LEN)?;
                let client_ms = f64::from_le_bytes(arr(&b[8..16]));
                if !client_ms.is_finite() {
                    return Err(WireError::Clock("ping"));
                }
                Ok(Message::Ping { client_ms })
            }
            KIND_PONG => {
                want("pong", PONG_LEN)?;
                let client_ms = f64::from_le_bytes(arr(&b[8..16]));
                if !client_ms.is_finite() {
                    return Err(WireError::Clock("pong"));
                }
                Ok(Message::Pong { client_ms, sender_us: i64::from_le_bytes(arr(&b[16..24])) })
            }
            k => Err(WireError::UnknownKind(k)),
        }
    }
}

fn prefix(b: &mut Vec<u8>, kind: u8) {
    b.extend_from_slice(&MAGIC);
    b.extend_from_slice(&[VERSION, kind, 0, 0]);
}

fn arr<const N: usize>(s: &[u8]) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&s[..N]);
    a
}

fn check_audio(channels: u16, rate: u32, samples: usize) -> Result<(), WireError> {
    if channels == 0 || channels > MAX_CHANNELS {
        return Err(WireError::Channels(channels));
    }
    if !RATES.contains(&rate) {
        return Err(WireError::Rate(rate));
    }
    let frames = samples / usize::from(channels);
    if frames > MAX_FRAMES as usize {
        return Err(WireError::Frames(u32::try_from(frames).unwrap_or(u32::MAX)));
    }
    if frames * usize::from(channels) != samples {
        return Err(WireError::Length { kind: "audio", got: samples, want: frames * usize::from(channels) });
    }
    Ok(())
}

fn decode_audio(b: &[u8]) -> Result<AudioFrame, WireError> {
    if b.len() < AUDIO_HEADER_LEN {
        return Err(WireError::Length { kind: "audio", got: b.len(), want: AUDIO_HEADER_LEN });
    }
    let format = match b[8] {
        1 => SampleFormat::S16,
        2 => SampleFormat::F32,
        f => return Err(WireError::Format(f)),
    };
    let channels = u16::from_le_bytes(arr(&b[10..12]));
    let rate = u32::from_le_bytes(arr(&b[12..16]));
    let seq = u64::from_le_bytes(arr(&b[16..24]));
    let capture_us = i64::from_le_bytes(arr(&b[24..32]));
    let frames = u32::from_le_bytes(arr(&b[32..36]));
    let stream = u32::from_le_bytes(arr(&b[36..40]));
    if frames > MAX_FRAMES {
        return Err(WireError::Frames(frames));
    }
    let n = frames as usize * usize::from(channels);
    check_audio(channels, rate, n)?;
    let want = AUDIO_HEADER_LEN + n * format.bytes();
    if b.len() != want {
        return Err(WireError::Length { kind: "audio", got: b.len(), want });
    }
    let body = &b[AUDIO_HEADER_LEN..];
    let samples = match format {
        SampleFormat::S16 => Samples::S16(body.chunks_exact(2).map(|c| i16::from_le_bytes(arr(c))).collect()),
        SampleFormat::F32 => {
            let v: Vec<f32> = body.chunks_exact(4).map(|c| f32::from_le_bytes(arr(c))).collect();
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(WireError::NotFinite(i));
            }
            Samples::F32(v)
        }
    };
    Ok(AudioFrame { stream, seq, rate, channels, capture_us, samples })
}

/// What the jitter buffer hands on, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Out {
    /// A frame, in sequence.
    Frame(AudioFrame),
    /// Silence standing in for `frames` sample frames that never came (frames the sender
    /// skipped for this listener, or the time a restarted sender was away), at `rate`;
    /// `capture_us` is where it starts. At most [`Jitter::max_fill_us`] long.
    Gap { frames: usize, rate: u32, capture_us: i64 },
}

/// Counts of a listener's stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct JitterStats {
    pub received: u64,
    pub delivered: u64,
    /// Frames that never came (a sequence gap the buffer gave up waiting for).
    pub dropped: u64,
    /// Frames that came after their turn had passed, or twice (discarded).
    pub late: u64,
    /// Times the sender's stream changed (a restarted sender).
    pub restarts: u64,
}

/// The listener's jitter buffer: holds up to `depth` frames to put them back in sequence,
/// gives up on a missing frame when `depth` later ones wait (counted as dropped, its time
/// filled with silence so the timeline stays true), discards late and repeated frames, and
/// starts over when the stream id changes. Bounded: it never holds more than `depth` frames.
#[derive(Debug)]
pub struct Jitter {
    depth: usize,
    stream: Option<u32>,
    next: u64,
    /// Where the next frame's capture time should be (µs), for gap lengths.
    next_capture_us: Option<i64>,
    held: BTreeMap<u64, AudioFrame>,
    stats: JitterStats,
    /// The longest silence one gap is filled with, µs.
    pub max_fill_us: i64,
}

impl Jitter {
    /// A buffer that waits for at most `depth` (≥ 1) frames.
    pub fn new(depth: usize) -> Self {
        Self {
            depth: depth.max(1),
            stream: None,
            next: 0,
            next_capture_us: None,
            held: BTreeMap::new(),
            stats: JitterStats::default(),
            max_fill_us: 2_000_000,
        }
    }

    pub fn stats(&self) -> JitterStats {
        self.stats
    }

    /// Frames waiting.
    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// Takes a frame; returns what is now ready, in order.
    pub fn push(&mut self, f: AudioFrame) -> Vec<Out> {
        self.stats.received += 1;
        let mut out = Vec::new();
        if self.stream != Some(f.stream) {
            // A new stream: what waited of the old one goes out, then the time away as silence.
            if self.stream.is_some() {
                self.stats.restarts += 1;
                out.extend(self.flush());
            }
            self.stream = Some(f.stream);
            self.next = f.seq;
            if let Some(expected) = self.next_capture_us {
                self.push_gap(&mut out, f.capture_us - expected, f.rate);
            }
            self.next_capture_us = Some(f.capture_us);
        }
        if f.seq < self.next || self.held.contains_key(&f.seq) {
            self.stats.late += 1;
            return out;
        }
        self.held.insert(f.seq, f);
        self.release(&mut out);
        out
    }

    /// Everything held, in order, gaps counted (the stream ended or restarted).
    pub fn flush(&mut self) -> Vec<Out> {
        let mut out = Vec::new();
        while let Some((&seq, _)) = self.held.iter().next() {
            self.skip_to(&mut out, seq);
            self.deliver_next(&mut out);
        }
        out
    }

    fn release(&mut self, out: &mut Vec<Out>) {
        loop {
            if self.held.contains_key(&self.next) {
                self.deliver_next(out);
            } else if self.held.len() >= self.depth {
                let first = *self.held.keys().next().unwrap_or(&self.next);
                self.skip_to(out, first);
            } else {
                return;
            }
        }
    }

    /// Gives up on the frames before `seq`: counted, their time filled.
    fn skip_to(&mut self, out: &mut Vec<Out>, seq: u64) {
        if seq <= self.next {
            return;
        }
        self.stats.dropped += seq - self.next;
        self.next = seq;
        if let (Some(expected), Some(f)) = (self.next_capture_us, self.held.get(&seq)) {
            let (gap, rate) = (f.capture_us - expected, f.rate);
            self.push_gap(out, gap, rate);
        }
    }

    fn push_gap(&mut self, out: &mut Vec<Out>, gap_us: i64, rate: u32) {
        if gap_us <= 0 {
            return;
        }
        let fill = gap_us.min(self.max_fill_us);
        let frames = (fill as i128 * i128::from(rate) / 1_000_000) as usize;
        if frames > 0 {
            out.push(Out::Gap { frames, rate, capture_us: self.next_capture_us.unwrap_or_default() });
        }
    }

    fn deliver_next(&mut self, out: &mut Vec<Out>) {
        if let Some(f) = self.held.remove(&self.next) {
            self.next += 1;
            self.next_capture_us = Some(f.capture_us + f.duration_us());
            self.stats.delivered += 1;
            out.push(Out::Frame(f));
        }
    }
}

impl fmt::Display for JitterStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} received, {} in order, {} dropped, {} late, {} restarts",
            self.received, self.delivered, self.dropped, self.late, self.restarts
        )
    }
}

/// The offset of the sender's clock from the listener's (ms, sender − listener), from the
/// ping with the shortest round trip seen: the classic NTP estimate, good to half that
/// round trip.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ClockOffset {
    best_rtt_ms: Option<f64>,
    offset_ms: f64,
}

impl ClockOffset {
    /// A pong: the listener's clock at the ping (`sent_ms`) and at the pong (`now_ms`), both
    /// on the listener's wall clock, and the sender's clock in between.
    pub fn pong(&mut self, sent_ms: f64, now_ms: f64, sender_us: i64) {
        let rtt = now_ms - sent_ms;
        if !rtt.is_finite() || rtt < 0.0 {
            return;
        }
        if self.best_rtt_ms.is_none_or(|b| rtt <= b) {
            self.best_rtt_ms = Some(rtt);
            self.offset_ms = sender_us as f64 / 1000.0 - (sent_ms + now_ms) / 2.0;
        }
    }

    /// Sender minus listener, ms (0 until the first pong).
    pub fn offset_ms(&self) -> f64 {
        self.offset_ms
    }

    /// The shortest round trip seen, ms.
    pub fn rtt_ms(&self) -> Option<f64> {
        self.best_rtt_ms
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(stream: u32, seq: u64, frames: usize) -> AudioFrame {
        // 20 ms at 32 kHz per 640 frames.
        let samples = (0..frames * 2).map(|i| (seq as i16).wrapping_mul(7).wrapping_add(i as i16)).collect();
        AudioFrame {
            stream,
            seq,
            rate: 32_000,
            channels: 2,
            capture_us: 1_000_000 + seq as i64 * 20_000,
            samples: Samples::S16(samples),
        }
    }

    #[test]
    fn audio_round_trips_bit_for_bit_in_both_formats() {
        let a = frame(7, 3, 640);
        let b = a.encode().expect("encodes");
        assert_eq!(b.len(), AUDIO_HEADER_LEN + 640 * 2 * 2);
        assert_eq!(&b[..6], b"BSLD\x01\x01");
        assert_eq!(Message::decode(&b), Ok(Message::Audio(a)));
        let f =
            AudioFrame { samples: Samples::F32(vec![0.25, -1.0, f32::MIN_POSITIVE, 1e-30]), ..frame(1, u64::MAX, 0) };
        assert_eq!(Message::decode(&f.encode().expect("encodes")), Ok(Message::Audio(f)));
        // A 16-bit source read as i / 32768 comes back as the same integers.
        let ints: Vec<i16> = vec![-32768, -1, 0, 1, 32767, 1234];
        let floats: Vec<f32> = ints.iter().map(|&i| f32::from(i) / 32768.0).collect();
        assert_eq!(Samples::from_f32(SampleFormat::S16, &floats), Samples::S16(ints));
        // Channels come apart as written: left = even, right = odd.
        let s = Samples::S16(vec![1, -1, 2, -2]);
        assert_eq!(s.channel(1, 2), vec![-1.0 / 32768.0, -2.0 / 32768.0]);
    }

    #[test]
    fn ping_and_pong_round_trip() {
        for m in [Message::Ping { client_ms: 1234.5 }, Message::Pong { client_ms: -3.0, sender_us: i64::MIN }] {
            assert_eq!(Message::decode(&m.encode().expect("encodes")), Ok(m));
        }
        assert_eq!(Message::Ping { client_ms: f64::NAN }.encode(), Err(WireError::Clock("ping")));
    }

    #[test]
    fn every_malformed_message_is_named() {
        let good = frame(1, 0, 4).encode().expect("encodes");
        let mut v = good.clone();
        v[4] = 9;
        assert_eq!(Message::decode(&v), Err(WireError::Version { got: 9 }));
        assert!(WireError::Version { got: 9 }.to_string().contains("version 9"));
        let mut v = good.clone();
        v[0] = b'X';
        assert_eq!(Message::decode(&v), Err(WireError::BadMagic));
        let mut v = good.clone();
        v[5] = 42;
        assert_eq!(Message::decode(&v), Err(WireError::UnknownKind(42)));
        assert_eq!(Message::decode(&good[..5]), Err(WireError::TooShort(5)));
        assert!(matches!(Message::decode(&good[..good.len() - 1]), Err(WireError::Length { kind: "audio", .. })));
        let mut v = good.clone();
        v[8] = 3;
        assert_eq!(Message::decode(&v), Err(WireError::Format(3)));
        let mut v = good.clone();
        v[10..12].copy_from_slice(&0u16.to_le_bytes());
        assert_eq!(Message::decode(&v), Err(WireError::Channels(0)));
        let mut v = good.clone();
        v[12..16].copy_from_slice(&7u32.to_le_bytes());
        assert_eq!(Message::decode(&v), Err(WireError::Rate(7)));
        let mut v = good.clone();
        v[32..36].copy_from_slice(&u32::MAX.to_le_bytes());
        assert_eq!(Message::decode(&v), Err(WireError::Frames(u32::MAX)));
        let nan = AudioFrame { samples: Samples::F32(vec![0.0, f32::NAN]), ..frame(1, 0, 0) };
        assert_eq!(nan.encode(), Err(WireError::NotFinite(1)));
        let mut ping = Message::Ping { client_ms: 1.0 }.encode().expect("encodes");
        ping.push(0);
        assert!(matches!(Message::decode(&ping), Err(WireError::Length { kind: "ping", got: 17, want: 16 })));
        // Arbitrary bytes never panic.
        let mut x: u32 = 1;
        for len in 0..200 {
            let junk: Vec<u8> = (0..len)
                .map(|i| {
                    x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                    if i < 6 {
                        good[i]
                    } else {
                        (x >> 24) as u8
                    }
                })
                .collect();
            let _ = Message::decode(&junk);
        }
    }

    fn seqs(out: &[Out]) -> Vec<i64> {
        out.iter()
            .map(|o| match o {
                Out::Frame(f) => f.seq as i64,
                Out::Gap { frames, .. } => -(*frames as i64),
            })
            .collect()
    }

    #[test]
    fn the_jitter_buffer_reorders_drops_and_discards() {
        let mut j = Jitter::new(3);
        assert_eq!(seqs(&j.push(frame(5, 0, 640))), vec![0]);
        assert!(j.push(frame(5, 2, 640)).is_empty(), "1 may still come");
        assert_eq!(seqs(&j.push(frame(5, 1, 640))), vec![1, 2]);
        assert!(j.push(frame(5, 1, 640)).is_empty(), "a repeat is late");
        // 3 never comes: once 3 later frames wait, it is given up (20 ms of silence, 640 frames).
        assert!(j.push(frame(5, 4, 640)).is_empty());
        assert!(j.push(frame(5, 5, 640)).is_empty());
        assert_eq!(seqs(&j.push(frame(5, 6, 640))), vec![-640, 4, 5, 6]);
        assert!(j.push(frame(5, 3, 640)).is_empty(), "3 came after its turn");
        assert_eq!(j.held(), 0);
        let s = j.stats();
        assert_eq!((s.received, s.delivered, s.dropped, s.late, s.restarts), (8, 6, 1, 2, 0));
    }

    #[test]
    fn a_restarted_stream_starts_over_with_its_time_away_as_silence() {
        let mut j = Jitter::new(2);
        j.push(frame(1, 0, 640));
        j.push(frame(1, 1, 640));
        // The sender restarts 0.5 s after frame 1 ended (stream 2, sequence from 0).
        let mut f = frame(2, 0, 640);
        f.capture_us = 1_000_000 + 2 * 20_000 + 500_000;
        let out = j.push(f);
        assert_eq!(seqs(&out), vec![-16_000, 0]);
        assert_eq!(j.stats().restarts, 1);
        // A long outage is filled with at most max_fill_us of silence.
        let mut f = frame(3, 0, 640);
        f.capture_us = 3_600_000_000;
        assert_eq!(seqs(&j.push(f)), vec![-64_000, 0]);
    }

    #[test]
    fn the_jitter_buffer_stays_bounded_under_loss() {
        let mut j = Jitter::new(4);
        let mut delivered = 0;
        for seq in (0..10_000u64).filter(|s| s % 3 != 1) {
            delivered += j.push(frame(9, seq, 16)).iter().filter(|o| matches!(o, Out::Frame(_))).count();
            assert!(j.held() <= 4);
        }
        delivered += j.flush().iter().filter(|o| matches!(o, Out::Frame(_))).count();
        assert_eq!(delivered as u64, j.stats().delivered);
        assert_eq!(j.stats().delivered + j.stats().dropped, 10_000);
        assert_eq!(j.stats().dropped, 3_333);
    }

    #[test]
    fn the_clock_offset_comes_from_the_shortest_round_trip() {
        let mut c = ClockOffset::default();
        // Sender 5 s ahead; a 40-ms round trip, then a 2-ms one, then a slow one.
        c.pong(1000.0, 1040.0, (1020.0 + 5000.0) as i64 * 1000 + 3_000);
        c.pong(2000.0, 2002.0, (2001.0 + 5000.0) as i64 * 1000);
        c.pong(3000.0, 3300.0, (3000.0 + 5000.0) as i64 * 1000);
        assert_eq!(c.rtt_ms(), Some(2.0));
        assert!((c.offset_ms() - 5000.0).abs() < 1e-9);
    }
}

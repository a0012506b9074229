//! `biseld send`: the machine with the ears serves their audio over WebSocket to the
//! operator views that listen (docs/REMOTE.md). A source (a recording looped in real time, or
//! a sound card with the `capture` feature) cuts the audio into frames of `--frame-ms`; every
//! frame goes into one bounded broadcast ring, from which each listener's task sends it on.
//! A listener that falls more than `--queue-ms` behind skips ahead to the newest frame (the
//! page counts the gap as dropped frames): the sender's memory does not grow with slow
//! listeners, and no listener holds up another.

#[cfg(feature = "capture")]
mod capture;
mod listener;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context as _};
use biseld::wire::{self, AudioFrame, SampleFormat, Samples};
use bytes::Bytes;
use tokio::sync::{broadcast, watch};

/// `biseld send`'s flags.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Loop this two-channel recording (WAV, FLAC, Ogg Vorbis, MP3) in real time, at its own
    /// sample rate.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["device", "list_devices"])]
    pub file: Option<PathBuf>,
    /// Play the file once, then close every listener and stop (default: loop).
    #[arg(long, requires = "file")]
    pub once: bool,
    /// Capture this input device (a name `--list-devices` prints, or `default`). Needs the
    /// `capture` feature: `cargo build --release -p biseld --features capture`.
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
    /// List the input devices with two or more channels, and exit.
    #[arg(long)]
    pub list_devices: bool,
    /// Address and port to listen on. 127.0.0.1 serves this machine only; 0.0.0.0 serves
    /// the network. Port 0 picks a free port (printed).
    #[arg(long, default_value = "127.0.0.1:8765", value_name = "ADDR:PORT")]
    pub listen: SocketAddr,
    /// The access token listeners must give (`?token=…` in the URL): 16 to 128 characters
    /// of A–Z, a–z, 0–9, `-` and `_`. Default: a random one, printed at start.
    #[arg(long, value_name = "T")]
    pub token: Option<String>,
    /// A page origin allowed to listen (e.g. `https://ops.example.org`); repeat for more.
    /// Without any, every origin may (the token still guards); with some, a browser from any
    /// other origin is refused. Clients that send no Origin (not browsers) are not affected.
    #[arg(long = "allow-origin", value_name = "ORIGIN")]
    pub allow_origin: Vec<String>,
    /// The most listeners at once; one more is refused (close 1013, "try again later").
    #[arg(long, default_value_t = 8)]
    pub max_listeners: usize,
    /// Sample format on the wire: s16 (16-bit, half the bytes) or f32.
    #[arg(long, default_value = "s16")]
    pub format: SampleFormat,
    /// Audio per message, ms (5–100).
    #[arg(long, default_value_t = 20)]
    pub frame_ms: u32,
    /// How far behind a listener may fall before it skips ahead to the newest frame, ms.
    #[arg(long, default_value_t = 1000)]
    pub queue_ms: u32,
    /// Close a listener that has answered nothing (not even the sender's WebSocket pings)
    /// for this long, s.
    #[arg(long, default_value_t = 30)]
    pub idle_timeout_s: u64,
    /// Serve wss:// (TLS) with this certificate chain (PEM); a page served over https may
    /// only open wss://.
    #[arg(long, value_name = "PEM", requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM: PKCS#8, PKCS#1 or SEC1).
    #[arg(long, value_name = "PEM", requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// Stop after this many seconds (demos, tests); default: until Ctrl-C or SIGTERM.
    #[arg(long, value_name = "S")]
    pub seconds: Option<f64>,
}

/// Limits of one connection (docs/REMOTE.md "Limits").
pub(crate) mod limits {
    use std::time::Duration;
    /// The largest message a listener may send (a ping is 16 bytes).
    pub const MAX_CLIENT_MESSAGE: usize = 1024;
    /// The TLS and WebSocket handshakes must be done in this time.
    pub const HANDSHAKE: Duration = Duration::from_secs(10);
    /// One message that takes longer to go out means a stalled listener: dropped.
    pub const WRITE: Duration = Duration::from_secs(5);
    /// The sender pings each listener this often (and checks its idle time).
    pub const PING_EVERY: Duration = Duration::from_secs(5);
    /// Bytes the kernel may hold for one listener (about 0.2 s of 32 kHz stereo s16).
    pub const SOCKET_SEND_BUFFER: usize = 32 * 1024;
    /// Unfinished connections (handshakes) beyond `max_listeners` that are let in.
    pub const EXTRA_CONNECTIONS: usize = 16;
}

/// What every connection's task shares.
#[derive(Debug)]
pub(crate) struct Shared {
    pub token: String,
    pub origins: Vec<String>,
    pub max_listeners: usize,
    pub idle: Duration,
    pub frames: broadcast::Sender<Bytes>,
    pub stop: watch::Receiver<bool>,
    /// Listeners let in (token checked), now.
    pub listeners: AtomicUsize,
    /// TCP connections open, handshakes included.
    pub connections: AtomicUsize,
    pub next_id: AtomicU64,
}

/// The wall clock, µs since the Unix epoch.
pub(crate) fn now_us() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_micros() as i64)
}

/// A log line on stderr: UTC time, then the message.
pub(crate) fn log(msg: impl std::fmt::Display) {
    let us = now_us();
    let s = us / 1_000_000;
    eprintln!("biseld send {:02}:{:02}:{:02}.{:03}Z {msg}", (s / 3600) % 24, (s / 60) % 60, s % 60, (us / 1000) % 1000);
}

fn random_bytes<const N: usize>() -> anyhow::Result<[u8; N]> {
    let mut b = [0u8; N];
    getrandom::fill(&mut b).map_err(|e| anyhow::anyhow!("the system's random source failed: {e}"))?;
    Ok(b)
}

/// `--token`, checked, or a new random one (128 bits, hex).
fn token(given: Option<&str>) -> anyhow::Result<String> {
    match given {
        Some(t) => {
            let ok =
                (16..=128).contains(&t.len()) && t.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
            if !ok {
                bail!("--token must be 16 to 128 characters of A–Z, a–z, 0–9, '-' and '_' (it goes into a URL); leave it out for a random one");
            }
            Ok(t.to_string())
        }
        None => Ok(random_bytes::<16>()?.iter().map(|b| format!("{b:02x}")).collect()),
    }
}

fn check(a: &Args) -> anyhow::Result<()> {
    if !(5..=100).contains(&a.frame_ms) {
        bail!("--frame-ms {} is outside 5–100 ms", a.frame_ms);
    }
    if a.queue_ms < a.frame_ms * 2 || a.queue_ms > 60_000 {
        bail!("--queue-ms {} must be at least two frames ({} ms) and at most 60,000", a.queue_ms, a.frame_ms * 2);
    }
    if a.max_listeners == 0 || a.max_listeners > 1024 {
        bail!("--max-listeners {} is outside 1–1024", a.max_listeners);
    }
    if a.idle_timeout_s < 2 {
        bail!(
            "--idle-timeout-s {} is too short: at least 2 s (the sender pings every 5 s; 30 is the default)",
            a.idle_timeout_s
        );
    }
    if let Some(s) = a.seconds {
        if !(s > 0.0 && s.is_finite()) {
            bail!("--seconds {s} must be a positive number");
        }
    }
    for o in &a.allow_origin {
        if !(o.starts_with("http://") || o.starts_with("https://")) || o.ends_with('/') {
            bail!("--allow-origin '{o}' is not an origin: write scheme://host[:port] with no path, e.g. https://ops.example.org");
        }
    }
    Ok(())
}

/// A stereo recording, interleaved, ready to loop.
#[derive(Debug)]
struct Recording {
    interleaved: Vec<f32>,
    rate: u32,
}

fn read_recording(path: &std::path::Path) -> anyhow::Result<Recording> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let s = biseld::dsp::audio::decode(&bytes, biseld::dsp::audio::ChannelPick::Stereo)
        .with_context(|| format!("cannot send {} as binaural audio", path.display()))?;
    if !wire::RATES.contains(&s.sample_rate) {
        bail!("{} is at {} Hz; the stream carries 8,000–192,000 Hz", path.display(), s.sample_rate);
    }
    let interleaved = s.left.iter().zip(&s.right).flat_map(|(&l, &r)| [l, r]).collect();
    Ok(Recording { interleaved, rate: s.sample_rate })
}

/// Cuts a frame of `len` sample frames from `seq`'s place in a looped recording.
fn cut(rec: &Recording, seq: u64, len: usize) -> Vec<f32> {
    let total = rec.interleaved.len() / 2;
    let start = (seq as u128 * len as u128 % total as u128) as usize;
    (0..len)
        .flat_map(|i| {
            let k = (start + i) % total;
            [rec.interleaved[2 * k], rec.interleaved[2 * k + 1]]
        })
        .collect()
}

/// Sends the recording frame by frame at real-time pace: frame `k` leaves when its last
/// sample would have been captured, stamped with the time of its first.
async fn play_file(
    rec: Recording,
    once: bool,
    format: SampleFormat,
    frame_ms: u32,
    tx: broadcast::Sender<Bytes>,
    stream: u32,
) -> anyhow::Result<()> {
    let len = (rec.rate as usize * frame_ms as usize) / 1000;
    let total = rec.interleaved.len() / 2;
    let frames_in_file = total.div_ceil(len) as u64;
    let (t0, wall0) = (Instant::now(), now_us());
    for seq in 0u64.. {
        if once && seq >= frames_in_file {
            break;
        }
        let due_us = (seq + 1) as u128 * len as u128 * 1_000_000 / u128::from(rec.rate);
        tokio::time::sleep_until((t0 + Duration::from_micros(due_us as u64)).into()).await;
        let mut samples = cut(&rec, seq, len);
        if once && seq == frames_in_file - 1 && !total.is_multiple_of(len) {
            samples.truncate(2 * (total % len));
        }
        let capture_us = wall0 + (seq as u128 * len as u128 * 1_000_000 / u128::from(rec.rate)) as i64;
        let frame = AudioFrame {
            stream,
            seq,
            rate: rec.rate,
            channels: 2,
            capture_us,
            samples: Samples::from_f32(format, &samples),
        };
        // An error only means no listener is connected now.
        let _ = tx.send(Bytes::from(frame.encode()?));
    }
    Ok(())
}

/// `ws://` or `wss://` with the host a listener can use.
fn url(addr: SocketAddr, tls: bool, token: &str) -> String {
    let host = match addr.ip() {
        ip if ip.is_unspecified() => "THIS-MACHINE".to_string(),
        std::net::IpAddr::V6(ip) => format!("[{ip}]"),
        ip => ip.to_string(),
    };
    format!("{}://{host}:{}/?token={token}", if tls { "wss" } else { "ws" }, addr.port())
}

pub fn run(a: Args) -> anyhow::Result<()> {
    check(&a)?;
    if a.list_devices {
        return capture::list();
    }
    let rec = match (&a.file, &a.device) {
        (Some(f), _) => Some(read_recording(f)?),
        (None, Some(_)) => None,
        (None, None) => bail!("say what to send: --file X.wav (loops a recording) or --device NAME (a sound card; --list-devices lists them)"),
    };
    let tls = match (&a.tls_cert, &a.tls_key) {
        (Some(c), Some(k)) => Some(listener::tls_acceptor(c, k)?),
        _ => None,
    };
    let token = token(a.token.as_deref())?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("cannot start the sender's runtime")?;
    rt.block_on(serve(a, rec, tls, token))
}

async fn serve(
    a: Args,
    rec: Option<Recording>,
    tls: Option<tokio_rustls::TlsAcceptor>,
    token: String,
) -> anyhow::Result<()> {
    let socket = tokio::net::TcpListener::bind(a.listen)
        .await
        .with_context(|| format!("cannot listen on {} (in use, or not an address of this machine?)", a.listen))?;
    let addr = socket.local_addr()?;
    let capacity = (a.queue_ms / a.frame_ms).max(2) as usize;
    let (frames, _) = broadcast::channel(capacity);
    let (stop_tx, stop) = watch::channel(false);
    let stream = u32::from_le_bytes(random_bytes::<4>()?);
    let source_name;
    let source = match rec {
        Some(rec) => {
            source_name = format!(
                "{} ({} Hz, {:.1} s{})",
                a.file.as_ref().map_or(String::new(), |f| f.display().to_string()),
                rec.rate,
                rec.interleaved.len() as f64 / 2.0 / f64::from(rec.rate),
                if a.once { "" } else { ", looped" }
            );
            tokio::spawn(play_file(rec, a.once, a.format, a.frame_ms, frames.clone(), stream))
        }
        None => {
            source_name = format!("input device {}", a.device.clone().unwrap_or_default());
            capture::start(a.device.as_deref().unwrap_or("default"), a.format, a.frame_ms, frames.clone(), stream)?
        }
    };
    let shared = Arc::new(Shared {
        token: token.clone(),
        origins: a.allow_origin.clone(),
        max_listeners: a.max_listeners,
        idle: Duration::from_secs(a.idle_timeout_s),
        frames,
        stop,
        listeners: AtomicUsize::new(0),
        connections: AtomicUsize::new(0),
        next_id: AtomicU64::new(1),
    });
    println!("biseld send: open {}", url(addr, tls.is_some(), &token));
    log(format!(
        "serving {source_name} as {:?}, {} ms frames, stream {stream:08x}, at most {} listeners",
        a.format, a.frame_ms, a.max_listeners
    ));
    use std::io::Write as _;
    let _ = std::io::stdout().flush();
    let accept = tokio::spawn(listener::accept_loop(socket, tls, shared.clone()));
    let why = wait_for_stop(a.seconds, source).await;
    log(format!("stopping: {why}"));
    let _ = stop_tx.send(true);
    // Listeners close with 1001 "going away"; give them a moment.
    let t = Instant::now();
    while shared.connections.load(std::sync::atomic::Ordering::SeqCst) > 0 && t.elapsed() < Duration::from_secs(3) {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    accept.abort();
    Ok(())
}

/// Waits for Ctrl-C, SIGTERM, `--seconds` or the end of the source; says which.
async fn wait_for_stop(seconds: Option<f64>, source: tokio::task::JoinHandle<anyhow::Result<()>>) -> String {
    let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
        Ok(s) => s,
        Err(e) => return format!("cannot watch for SIGTERM: {e}"),
    };
    let limit = async {
        match seconds {
            Some(s) => tokio::time::sleep(Duration::from_secs_f64(s)).await,
            None => std::future::pending().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => "Ctrl-C".into(),
        _ = term.recv() => "SIGTERM".into(),
        () = limit => "--seconds reached".into(),
        r = source => match r {
            Ok(Ok(())) => "the recording ended (--once)".into(),
            Ok(Err(e)) => format!("the source failed: {e:#}"),
            Err(e) => format!("the source stopped: {e}"),
        },
    }
}

/// The sound-card capture's stand-in in a build without the `capture` feature: the same
/// functions, each an error that says how to get the real ones.
#[cfg(not(feature = "capture"))]
mod capture {
    use super::{Bytes, SampleFormat};
    use tokio::sync::broadcast;

    const NO_CAPTURE: &str = "this build of biseld has no sound-card capture (--device, --list-devices): it needs the `capture` feature; on Debian `apt install libasound2-dev`, then `cargo build --release -p biseld --features capture`. --file works in every build.";

    pub fn list() -> anyhow::Result<()> {
        anyhow::bail!("{NO_CAPTURE}")
    }

    pub fn start(
        _: &str,
        _: SampleFormat,
        _: u32,
        _: broadcast::Sender<Bytes>,
        _: u32,
    ) -> anyhow::Result<tokio::task::JoinHandle<anyhow::Result<()>>> {
        anyhow::bail!("{NO_CAPTURE}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_loop_over_the_recording_end() {
        let rec = Recording { interleaved: (0..10).map(|i| i as f32).collect(), rate: 8000 };
        // 5 stereo samples; frames of 3: 0 1 2 | 3 4 0 | 1 2 3
        assert_eq!(cut(&rec, 0, 3), vec![0., 1., 2., 3., 4., 5.]);
        assert_eq!(cut(&rec, 1, 3), vec![6., 7., 8., 9., 0., 1.]);
        assert_eq!(cut(&rec, 2, 3), vec![2., 3., 4., 5., 6., 7.]);
    }

    #[test]
    fn tokens_are_checked_or_drawn() {
        assert!(token(Some("short")).is_err());
        assert!(token(Some("has spaces in it, sixteen+")).is_err());
        assert_eq!(token(Some("abcdefghijklmnop")).expect("valid"), "abcdefghijklmnop");
        let t = token(None).expect("random");
        assert_eq!(t.len(), 32);
        assert_ne!(t, token(None).expect("random"));
    }

    #[test]
    fn urls_name_the_host_to_open() {
        let a: SocketAddr = "127.0.0.1:9000".parse().expect("addr");
        assert_eq!(url(a, false, "t"), "ws://127.0.0.1:9000/?token=t");
        let a: SocketAddr = "0.0.0.0:9000".parse().expect("addr");
        assert_eq!(url(a, true, "t"), "wss://THIS-MACHINE:9000/?token=t");
    }
}

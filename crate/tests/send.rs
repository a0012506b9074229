//! `biseld send` on loopback, with real clients (tungstenite; rustls for wss://): frames
//! bit for bit against the file, every refusal of docs/REMOTE.md with its close code, a
//! second listener unharmed by a bad one, 20 listeners and a slow one for 60 s with the
//! sender's memory flat, and a sender killed and restarted mid-stream.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::type_complexity)]

use std::io::{BufRead as _, BufReader, Read as _};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use biseld::wire::{AudioFrame, Message as Wire, Samples};
use tungstenite::protocol::frame::coding::CloseCode;
use tungstenite::{Message, WebSocket};

const BIN: &str = env!("CARGO_BIN_EXE_biseld");
const TOKEN: &str = "loopback-test-token-0123";

fn dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("biseld-send-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 16-bit stereo WAV of `frames` pseudo-random samples; returns them as i16, interleaved.
fn wav16(path: &Path, rate: u32, frames: usize) -> Vec<i16> {
    let spec =
        hound::WavSpec { channels: 2, sample_rate: rate, bits_per_sample: 16, sample_format: hound::SampleFormat::Int };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    let mut x: u32 = 12345;
    let samples: Vec<i16> = (0..frames * 2)
        .map(|_| {
            x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (x >> 16) as i16
        })
        .collect();
    samples.iter().for_each(|&s| w.write_sample(s).unwrap());
    w.finalize().unwrap();
    samples
}

/// A running sender; killed when dropped.
struct Sender {
    child: Child,
    url: String,
    log: Arc<Mutex<Vec<String>>>,
}

impl Sender {
    fn start(args: &[&str]) -> Sender {
        let mut child =
            Command::new(BIN).arg("send").args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        let log = Arc::new(Mutex::new(Vec::new()));
        let (err, l) = (child.stderr.take().unwrap(), log.clone());
        std::thread::spawn(move || {
            BufReader::new(err).lines().map_while(Result::ok).for_each(|s| l.lock().unwrap().push(s))
        });
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        out.read_line(&mut line).unwrap();
        let url = line
            .trim()
            .strip_prefix("biseld send: open ")
            .unwrap_or_else(|| panic!("no URL in {line:?}: {:?}", log.lock().unwrap()))
            .to_string();
        Sender { child, url, log }
    }

    fn port(&self) -> u16 {
        self.url.rsplit(':').next().unwrap().split('/').next().unwrap().parse().unwrap()
    }

    fn with_token(&self, token: &str) -> String {
        self.url.replace(TOKEN, token)
    }

    fn rss_kb(&self) -> u64 {
        let s = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap();
        s.lines().find_map(|l| l.strip_prefix("VmRSS:")).unwrap().trim().trim_end_matches(" kB").trim().parse().unwrap()
    }

    fn logged(&self, what: &str) -> bool {
        self.log.lock().unwrap().iter().any(|l| l.contains(what))
    }
}

impl Drop for Sender {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A sender looping a fresh 16-bit file of `frames` samples at `rate` (test folder `test`),
/// on a free loopback port with [`TOKEN`] and `more` flags; its samples and the file.
fn looping(test: &str, rate: u32, frames: usize, more: &[&str]) -> (Sender, Vec<i16>, PathBuf) {
    let file = dir(test).join("x.wav");
    let samples = wav16(&file, rate, frames);
    let mut args = vec!["--file", file.to_str().unwrap(), "--listen", "127.0.0.1:0", "--token", TOKEN];
    args.extend_from_slice(more);
    (Sender::start(&args), samples, file)
}

type Ws = WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

/// `host:port` of a `ws://` URL.
fn host_of(url: &str) -> std::net::SocketAddr {
    url.split("://").nth(1).unwrap().split('/').next().unwrap().parse().unwrap()
}

/// The WebSocket handshake for `url` over `tcp` (an `Origin` header if given).
fn handshake(tcp: TcpStream, url: &str, origin: Option<&str>) -> Ws {
    use tungstenite::client::IntoClientRequest as _;
    let mut req = url.into_client_request().unwrap();
    if let Some(o) = origin {
        req.headers_mut().insert("origin", o.parse().unwrap());
    }
    tcp.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let (ws, _) = tungstenite::client::client(req, tungstenite::stream::MaybeTlsStream::Plain(tcp)).unwrap();
    ws
}

fn connect_with(url: &str, origin: Option<&str>) -> Ws {
    handshake(TcpStream::connect(host_of(url)).unwrap(), url, origin)
}

/// A listener whose socket holds little (32 kB): a slow reader that the kernel's buffers do
/// not hide from the sender.
fn connect_small(url: &str) -> Ws {
    let sock = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None).unwrap();
    sock.set_recv_buffer_size(32 * 1024).unwrap();
    sock.connect(&host_of(url).into()).unwrap();
    handshake(sock.into(), url, None)
}

fn connect(url: &str) -> Ws {
    connect_with(url, None)
}

fn next_frame(ws: &mut Ws) -> AudioFrame {
    loop {
        match ws.read().unwrap() {
            Message::Binary(b) => match Wire::decode(&b).unwrap() {
                Wire::Audio(a) => return a,
                other => panic!("a frame was expected, not {other:?}"),
            },
            Message::Ping(_) | Message::Pong(_) => {}
            other => panic!("a frame was expected, not {other:?}"),
        }
    }
}

/// Reads until the sender's close; its code and reason.
fn close_of(ws: &mut Ws) -> (u16, String) {
    loop {
        match ws.read() {
            Ok(Message::Close(Some(f))) => return (u16::from(f.code), f.reason.to_string()),
            Ok(Message::Close(None)) => panic!("closed without a code"),
            Ok(_) => {}
            Err(e) => panic!("the connection ended without a close frame: {e}"),
        }
    }
}

fn s16(a: &AudioFrame) -> &[i16] {
    match &a.samples {
        Samples::S16(v) => v,
        Samples::F32(_) => panic!("s16 expected"),
    }
}

#[test]
fn frames_are_the_file_bit_for_bit_in_sequence_and_real_time() {
    let (s, want, _) = looping("bits", 32_000, 16_000, &[]); // 0.5 s: the stream loops it
    assert!(s.url.starts_with("ws://127.0.0.1:") && s.url.ends_with(&format!("/?token={TOKEN}")), "{}", s.url);
    let mut ws = connect(&s.url);
    let first = next_frame(&mut ws);
    let t0 = Instant::now();
    let mut prev = first.clone();
    for _ in 0..100 {
        let f = next_frame(&mut ws);
        assert_eq!((f.stream, f.seq, f.rate, f.channels), (first.stream, prev.seq + 1, 32_000, 2));
        assert_eq!(f.capture_us - prev.capture_us, 20_000, "20-ms frames, stamped at their first sample");
        let got = s16(&f);
        assert_eq!(got.len(), 640 * 2);
        for (i, pair) in got.chunks_exact(2).enumerate() {
            let k = ((f.seq as usize) * 640 + i) % 16_000;
            assert_eq!(pair, &want[2 * k..2 * k + 2], "frame {} sample {i}", f.seq);
        }
        prev = f;
    }
    // 100 frames of 20 ms came in about 2 s: real time, not as fast as possible.
    let took = t0.elapsed().as_secs_f64();
    assert!((1.7..2.6).contains(&took), "100 frames took {took:.2} s");
    // The capture clock is the wall clock.
    let now_us = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_micros() as i64;
    assert!((now_us - prev.capture_us).abs() < 500_000, "capture stamp {} vs now {now_us}", prev.capture_us);
    // A ping comes back with its clock and the sender's.
    ws.send(Message::Binary(Wire::Ping { client_ms: 42.5 }.encode().unwrap().into())).unwrap();
    loop {
        if let Message::Binary(b) = ws.read().unwrap() {
            if let Ok(Wire::Pong { client_ms, sender_us }) = Wire::decode(&b) {
                assert_eq!(client_ms, 42.5);
                assert!((sender_us - now_us).abs() < 2_000_000);
                break;
            }
        }
    }
}

#[test]
fn f32_frames_carry_float_files_exactly() {
    let d = dir("f32");
    let file = d.join("x.wav");
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: 48_000,
        bits_per_sample: 32,
        sample_format: hound::SampleFormat::Float,
    };
    let mut w = hound::WavWriter::create(&file, spec).unwrap();
    let want: Vec<f32> = (0..48_000).map(|i| ((i as f32) * 0.001).sin() * 0.9).collect();
    want.iter().for_each(|&v| w.write_sample(v).unwrap());
    w.finalize().unwrap();
    let s = Sender::start(&[
        "--file",
        file.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
        "--token",
        TOKEN,
        "--format",
        "f32",
        "--frame-ms",
        "10",
    ]);
    let mut ws = connect(&s.url);
    for _ in 0..20 {
        let f = next_frame(&mut ws);
        let Samples::F32(got) = &f.samples else { panic!("f32 expected") };
        assert_eq!((f.rate, got.len()), (48_000, 480 * 2));
        for (i, v) in got.iter().enumerate() {
            let k = ((f.seq as usize) * 480 * 2 + i) % want.len();
            assert_eq!(v.to_bits(), want[k].to_bits());
        }
    }
}

/// A well-behaved listener that counts frames in a thread; returns (frames, gaps).
fn steady(url: &str, stop: Arc<std::sync::atomic::AtomicBool>) -> std::thread::JoinHandle<(u64, u64)> {
    let url = url.to_string();
    std::thread::spawn(move || {
        let mut ws = connect(&url);
        let (mut n, mut gaps, mut last) = (0u64, 0u64, None::<u64>);
        while !stop.load(std::sync::atomic::Ordering::SeqCst) {
            let f = next_frame(&mut ws);
            if last.is_some_and(|l| f.seq != l + 1) {
                gaps += 1;
            }
            last = Some(f.seq);
            n += 1;
        }
        (n, gaps)
    })
}

#[test]
fn refusals_close_with_a_reason_and_spare_the_other_listener() {
    let (s, _, _) =
        looping("refusals", 16_000, 8_000, &["--allow-origin", "http://ops.example", "--max-listeners", "3"]);
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let good = steady(&s.url, stop.clone());
    std::thread::sleep(Duration::from_millis(300));
    let bad_token = s.with_token("wrong-token-wrong-token");
    let no_token = s.url.split('?').next().unwrap().to_string();
    let cases: Vec<(&str, Box<dyn Fn() -> Ws>, Option<Message>, u16, &str)> = vec![
        ("missing token", Box::new(|| connect(&no_token)), None, 4001, "no token"),
        ("wrong token", Box::new(|| connect(&bad_token)), None, 4001, "wrong token"),
        ("other origin", Box::new(|| connect_with(&s.url, Some("http://evil.example"))), None, 4003, "not allowed"),
        ("text message", Box::new(|| connect(&s.url)), Some(Message::text("hello")), 1003, "binary messages only"),
        (
            "malformed",
            Box::new(|| connect(&s.url)),
            Some(Message::Binary(vec![1, 2, 3, 4, 5, 6, 7, 8, 9].into())),
            1002,
            "magic",
        ),
        (
            "unknown version",
            Box::new(|| connect(&s.url)),
            Some(Message::Binary(b"BSLD\x07\x02\0\0\0\0\0\0\0\0\0\0".to_vec().into())),
            1002,
            "version 7",
        ),
        ("oversized", Box::new(|| connect(&s.url)), Some(Message::Binary(vec![0u8; 4096].into())), 1009, "too big"),
        (
            "audio from a listener",
            Box::new(|| connect(&s.url)),
            Some(Message::Binary(
                AudioFrame {
                    stream: 1,
                    seq: 0,
                    rate: 16_000,
                    channels: 2,
                    capture_us: 0,
                    samples: Samples::S16(vec![0; 8]),
                }
                .encode()
                .unwrap()
                .into(),
            )),
            1008,
            "pings only",
        ),
    ];
    for (what, open, send, code, reason) in &cases {
        let mut ws = open();
        if let Some(m) = send {
            ws.send(m.clone()).unwrap();
        }
        let (c, r) = close_of(&mut ws);
        assert_eq!(c, *code, "{what}: close {c} '{r}'");
        assert!(r.contains(reason), "{what}: reason '{r}' should say '{reason}'");
    }
    // The right origin is let in; the listener limit (3, with the steady one) holds.
    let mut a = connect_with(&s.url, Some("http://ops.example"));
    next_frame(&mut a);
    let mut b = connect(&s.url);
    next_frame(&mut b);
    let mut c = connect(&s.url);
    let (code, reason) = close_of(&mut c);
    assert_eq!(code, u16::from(CloseCode::Again), "{reason}");
    assert!(reason.contains("3 listeners"), "{reason}");
    std::thread::sleep(Duration::from_millis(1000));
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let (frames, gaps) = good.join().unwrap();
    assert!(frames > 20, "the steady listener got {frames} frames");
    assert_eq!(gaps, 0, "the steady listener saw every frame in order");
    for l in
        ["refused (close 4001)", "refused (close 4003)", "closing (1002)", "closing (1009)", "refused (close 1013)"]
    {
        assert!(s.logged(l), "log line '{l}' missing: {:?}", s.log.lock().unwrap());
    }
}

/// A WebSocket handshake by hand: the TCP stream and the bytes that came after the server's
/// response (its first frames may share a read with it; a tungstenite client would keep them
/// in its own buffer, out of reach of a raw reader).
fn raw_handshake(url: &str) -> (TcpStream, Vec<u8>) {
    use std::io::Write as _;
    let addr = host_of(url);
    let rest = url.split("://").nth(1).unwrap();
    let path = rest.find('/').map_or("/", |i| &rest[i..]);
    let mut tcp = TcpStream::connect(addr).unwrap();
    tcp.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let req = format!(
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
    );
    tcp.write_all(req.as_bytes()).unwrap();
    let mut got = Vec::new();
    let mut chunk = [0u8; 4096];
    let end = loop {
        let n = tcp.read(&mut chunk).unwrap();
        assert!(n > 0, "the sender closed during the handshake: {}", String::from_utf8_lossy(&got));
        got.extend_from_slice(&chunk[..n]);
        if let Some(i) = got.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
    };
    let head = String::from_utf8_lossy(&got[..end]).into_owned();
    assert!(head.starts_with("HTTP/1.1 101"), "the sender refused the upgrade: {head}");
    (tcp, got[end..].to_vec())
}

/// Reads raw bytes (never answering the sender's pings) until the sender closes; the close
/// code found among the server frames, if any. `tcp` and `buf` come from [`raw_handshake`].
fn raw_close_code((mut tcp, mut buf): (TcpStream, Vec<u8>)) -> Option<u16> {
    let mut chunk = [0u8; 65536];
    while let Ok(n) = tcp.read(&mut chunk) {
        if n == 0 {
            break;
        }
        buf.extend_from_slice(&chunk[..n]);
    }
    // Walk the (unmasked) server frames.
    let mut i = 0;
    while i + 2 <= buf.len() {
        let op = buf[i] & 0x0f;
        let (len, head) = match buf[i + 1] & 0x7f {
            126 => (u16::from_be_bytes([buf[i + 2], buf[i + 3]]) as usize, 4),
            127 => (u64::from_be_bytes(buf[i + 2..i + 10].try_into().unwrap()) as usize, 10),
            l => (l as usize, 2),
        };
        if op == 8 && len >= 2 {
            return Some(u16::from_be_bytes([buf[i + head], buf[i + head + 1]]));
        }
        i += head + len;
    }
    None
}

#[test]
fn a_silent_listener_is_closed_at_the_idle_timeout() {
    let (s, _, _) = looping("idle", 8_000, 4_000, &["--idle-timeout-s", "2"]);
    let raw = raw_handshake(&s.url);
    let t = Instant::now();
    assert_eq!(raw_close_code(raw), Some(4000));
    // Pings go out every 5 s; the first check after 2 s of silence is the one at 5 s.
    assert!(t.elapsed() < Duration::from_secs(12), "{:?}", t.elapsed());
    assert!(s.logged("idle timeout"));
}

#[test]
fn twenty_listeners_and_a_slow_one_for_a_minute_keep_memory_flat() {
    let (s, _, _) = looping("soak", 32_000, 64_000, &["--max-listeners", "24"]);
    let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let steady: Vec<_> = (0..20).map(|_| steady(&s.url, stop.clone())).collect();
    // The slow one reads a frame every 100 ms: a fifth of the rate. It falls behind by the
    // whole queue (1 s) and skips ahead, again and again.
    let (url, stop2) = (s.url.clone(), stop.clone());
    let slow = std::thread::spawn(move || {
        let mut ws = connect_small(&url);
        let (mut skips, mut last) = (0u64, None::<u64>);
        while !stop2.load(std::sync::atomic::Ordering::SeqCst) {
            let f = match ws.read() {
                Ok(Message::Binary(b)) => match Wire::decode(&b) {
                    Ok(Wire::Audio(a)) => a,
                    other => return Err(format!("not a frame: {other:?}")),
                },
                Ok(_) => continue,
                Err(e) => return Err(format!("read failed: {e}")),
            };
            if last.is_some_and(|l| f.seq > l + 1) {
                skips += 1;
            }
            last = Some(f.seq);
            std::thread::sleep(Duration::from_millis(100));
        }
        Ok(skips)
    });
    std::thread::sleep(Duration::from_secs(10));
    let early = s.rss_kb();
    let mut peak = early;
    for _ in 0..50 {
        std::thread::sleep(Duration::from_secs(1));
        peak = peak.max(s.rss_kb());
    }
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    for t in steady {
        let (frames, gaps) = t.join().unwrap();
        assert!(frames >= 2_800, "a steady listener got only {frames} frames in 60 s (50 a second)");
        assert_eq!(gaps, 0, "a steady listener missed frames");
    }
    let skips = slow
        .join()
        .unwrap()
        .unwrap_or_else(|e| panic!("the slow listener: {e}; sender log: {:?}", s.log.lock().unwrap()));
    assert!(skips >= 3, "the slow listener should have skipped ahead several times, not {skips}");
    assert!(s.logged("too slow, skipped ahead"));
    // Flat: no more than 2 MB above what it held after 10 s.
    assert!(peak <= early + 2_048, "RSS grew from {early} kB to {peak} kB");
    eprintln!("sender RSS: {early} kB after 10 s, at most {peak} kB over the next 50 s");
}

#[test]
fn a_killed_sender_restarted_on_its_port_streams_anew() {
    let (s, _, file) = looping("restart", 16_000, 16_000, &[]);
    let f = file.to_str().unwrap();
    let port = s.port().to_string();
    let mut ws = connect(&s.url);
    let a = next_frame(&mut ws);
    next_frame(&mut ws);
    drop(s); // SIGKILL: no close frame
    let mut ended = false;
    for _ in 0..100 {
        match ws.read() {
            Ok(_) => {}
            Err(_) => {
                ended = true;
                break;
            }
        }
    }
    assert!(ended, "the listener sees the connection end");
    let listen = format!("127.0.0.1:{port}");
    let s2 = Sender::start(&["--file", f, "--listen", &listen, "--token", TOKEN]);
    let mut ws = connect(&s2.url);
    let b = next_frame(&mut ws);
    assert_ne!(a.stream, b.stream, "a restarted sender has a new stream id");
    assert!(b.seq < 10, "its sequence starts over");
    assert!(b.capture_us > a.capture_us);
}

#[test]
fn wss_with_a_certificate() {
    use tungstenite::client::IntoClientRequest as _;
    let d = dir("tls");
    let (cert, key) = (d.join("cert.pem"), d.join("key.pem"));
    let ok = Command::new("openssl")
        .args([
            "req",
            "-x509",
            "-newkey",
            "ec",
            "-pkeyopt",
            "ec_paramgen_curve:prime256v1",
            "-nodes",
            "-days",
            "2",
            "-subj",
            "/CN=localhost",
        ])
        .args([
            "-addext",
            "subjectAltName=DNS:localhost,IP:127.0.0.1",
            "-addext",
            "basicConstraints=critical,CA:FALSE",
            "-keyout",
            key.to_str().unwrap(),
            "-out",
            cert.to_str().unwrap(),
        ])
        .output()
        .expect("openssl (Debian package openssl) makes the test certificate");
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let file = d.join("x.wav");
    let want = wav16(&file, 16_000, 8_000);
    let s = Sender::start(&[
        "--file",
        file.to_str().unwrap(),
        "--listen",
        "127.0.0.1:0",
        "--token",
        TOKEN,
        "--tls-cert",
        cert.to_str().unwrap(),
        "--tls-key",
        key.to_str().unwrap(),
    ]);
    assert!(s.url.starts_with("wss://"), "{}", s.url);
    use rustls::pki_types::pem::PemObject as _;
    use tokio_rustls::rustls;
    let mut roots = rustls::RootCertStore::empty();
    roots.add(rustls::pki_types::CertificateDer::from_pem_file(&cert).unwrap()).unwrap();
    #[allow(deprecated)] // ring's provider: see crate/src/cli/send/listener.rs
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .unwrap()
        .with_root_certificates(roots)
        .with_no_client_auth();
    let tcp = TcpStream::connect(("127.0.0.1", s.port())).unwrap();
    tcp.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let conn = rustls::ClientConnection::new(Arc::new(config), "127.0.0.1".try_into().unwrap()).unwrap();
    let tls = rustls::StreamOwned::new(conn, tcp);
    let (mut ws, _) = tungstenite::client::client(s.url.as_str().into_client_request().unwrap(), tls).unwrap();
    for _ in 0..5 {
        let m = ws.read().unwrap();
        let Message::Binary(b) = m else { continue };
        let Wire::Audio(f) = Wire::decode(&b).unwrap() else { panic!() };
        let k = (f.seq as usize * 320) % 8_000;
        assert_eq!(&s16(&f)[..2], &want[2 * k..2 * k + 2]);
    }
    // Plain ws:// to a wss:// sender is no WebSocket handshake: dropped with a log line.
    let plain = TcpStream::connect(("127.0.0.1", s.port())).unwrap();
    let r =
        tungstenite::client::client(s.url.replace("wss://", "ws://").as_str().into_client_request().unwrap(), plain);
    assert!(r.is_err());
}

#[test]
fn bad_arguments_name_the_problem() {
    let d = dir("args");
    let mono = d.join("mono.wav");
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(&mono, spec).unwrap();
    (0..1600).for_each(|_| w.write_sample(0i16).unwrap());
    w.finalize().unwrap();
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let busy_addr = busy.local_addr().unwrap().to_string();
    let stereo = d.join("x.wav");
    wav16(&stereo, 16_000, 1_600);
    let x = stereo.to_str().unwrap();
    let nope = d.join("nope.wav");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec![], "say what to send"),
        (vec!["--file", nope.to_str().unwrap()], "cannot read"),
        (vec!["--file", mono.to_str().unwrap()], "mono"),
        (vec!["--file", x, "--token", "short"], "16 to 128 characters"),
        (vec!["--file", x, "--frame-ms", "1"], "--frame-ms 1"),
        (vec!["--file", x, "--max-listeners", "0"], "--max-listeners 0"),
        (vec!["--file", x, "--allow-origin", "ops.example/"], "not an origin"),
        (vec!["--file", x, "--listen", &busy_addr], "cannot listen"),
        (vec!["--file", x, "--tls-cert", x, "--tls-key", x], "PEM"),
    ];
    let mut cases = cases;
    if !cfg!(feature = "capture") {
        cases.push((vec!["--list-devices"], "`capture` feature"));
        cases.push((vec!["--device", "default"], "`capture` feature"));
    }
    for (args, want) in cases {
        let out = Command::new(BIN).arg("send").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} should fail");
        assert!(err.contains(want), "{args:?}: '{err}' should say '{want}'");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    drop(busy);
}

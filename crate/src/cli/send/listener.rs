//! One listener's connection: TLS (optional) and WebSocket handshakes under a time limit,
//! the access checks (token in constant time, origin, listener count), then frames out and
//! pings in until either side ends it. Every refusal is a WebSocket close with a code and a
//! reason, and a log line (docs/REMOTE.md "Refusals").

use std::path::Path;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use biseld::wire::{Message as Wire, WireError};
use bytes::Bytes;
use futures_util::{SinkExt as _, StreamExt as _};
use subtle::ConstantTimeEq as _;
use tokio::io::{AsyncRead, AsyncWrite};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::broadcast::error::RecvError;
use tokio_rustls::rustls::pki_types::pem::PemObject as _;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
use tokio_rustls::TlsAcceptor;
use tokio_tungstenite::tungstenite::handshake::server::{Request, Response};
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::protocol::{CloseFrame, WebSocketConfig};
use tokio_tungstenite::tungstenite::{Error as WsError, Message};
use tokio_tungstenite::WebSocketStream;

use super::{limits, log, now_us, Shared};

/// Close codes of this protocol beyond RFC 6455's (docs/REMOTE.md).
pub mod codes {
    /// No word from the listener for the idle timeout.
    pub const IDLE: u16 = 4000;
    /// A missing or wrong token.
    pub const TOKEN: u16 = 4001;
    /// A page origin not in `--allow-origin`.
    pub const ORIGIN: u16 = 4003;
}

/// The `--tls-cert`/`--tls-key` pair as a TLS acceptor (rustls, ring provider).
pub fn tls_acceptor(cert: &Path, key: &Path) -> anyhow::Result<TlsAcceptor> {
    let certs: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(cert)
        .with_context(|| format!("cannot read the certificate {}", cert.display()))?
        .collect::<Result<_, _>>()
        .with_context(|| format!("{} is not a PEM certificate chain", cert.display()))?;
    if certs.is_empty() {
        anyhow::bail!("{} holds no certificate (a PEM file with -----BEGIN CERTIFICATE----- blocks)", cert.display());
    }
    let key = PrivateKeyDer::from_pem_file(key)
        .with_context(|| format!("cannot read a private key (PEM: PKCS#8, PKCS#1 or SEC1) from {}", key.display()))?;
    // ring, not aws-lc-rs: aws-lc builds a large C library (and wants cmake); rustls 0.23.48
    // deprecates ring's provider only for lacking post-quantum key exchange, which a link
    // from a head to its operators does not need yet (docs/REMOTE.md "TLS").
    #[allow(deprecated)]
    let provider = Arc::new(tokio_rustls::rustls::crypto::ring::default_provider());
    let config = tokio_rustls::rustls::ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .context("TLS setup")?
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .context("the certificate and key do not make a TLS identity (do they belong together?)")?;
    Ok(TlsAcceptor::from(Arc::new(config)))
}

/// Accepts connections until the task is aborted.
pub async fn accept_loop(socket: TcpListener, tls: Option<TlsAcceptor>, shared: Arc<Shared>) {
    loop {
        let (tcp, peer) = match socket.accept().await {
            Ok(x) => x,
            Err(e) => {
                // Out of file descriptors and the like: say so, wait, go on.
                log(format!("cannot accept a connection: {e}"));
                tokio::time::sleep(Duration::from_millis(100)).await;
                continue;
            }
        };
        let open = shared.connections.fetch_add(1, Ordering::SeqCst) + 1;
        if open > shared.max_listeners + limits::EXTRA_CONNECTIONS {
            shared.connections.fetch_sub(1, Ordering::SeqCst);
            log(format!(
                "{peer}: refused before the handshake: {} connections are open (listeners and handshakes)",
                open - 1
            ));
            continue;
        }
        let _ = tcp.set_nodelay(true);
        // The kernel's send buffer would otherwise grow to megabytes: seconds of audio queued
        // where neither --queue-ms nor the skip-ahead sees them.
        let _ = socket2::SockRef::from(&tcp).set_send_buffer_size(limits::SOCKET_SEND_BUFFER);
        let (tls, shared) = (tls.clone(), shared.clone());
        tokio::spawn(async move {
            let id = shared.next_id.fetch_add(1, Ordering::SeqCst);
            let who = format!("#{id} {peer}");
            connection(tcp, tls, &shared, &who).await;
            shared.connections.fetch_sub(1, Ordering::SeqCst);
        });
    }
}

async fn connection(tcp: TcpStream, tls: Option<TlsAcceptor>, shared: &Shared, who: &str) {
    match tls {
        None => websocket(tcp, shared, who).await,
        Some(acceptor) => match tokio::time::timeout(limits::HANDSHAKE, acceptor.accept(tcp)).await {
            Ok(Ok(s)) => websocket(s, shared, who).await,
            Ok(Err(e)) => log(format!("{who}: TLS handshake failed: {e}")),
            Err(_) => log(format!("{who}: TLS handshake took over {} s: dropped", limits::HANDSHAKE.as_secs())),
        },
    }
}

/// What the handshake request said.
#[derive(Debug, Default)]
struct Hello {
    token: Option<String>,
    origin: Option<String>,
}

fn query_token(uri: &tokio_tungstenite::tungstenite::http::Uri) -> Option<String> {
    uri.query()?.split('&').find_map(|kv| kv.strip_prefix("token=")).map(str::to_string)
}

/// Why a listener is not let in, if it is not.
fn verdict(hello: &Hello, shared: &Shared) -> Option<(u16, String)> {
    let given = hello.token.as_deref().unwrap_or("");
    let ok: bool = given.as_bytes().ct_eq(shared.token.as_bytes()).into();
    if !ok {
        let what = if hello.token.is_some() { "wrong token" } else { "no token (?token=…)" };
        return Some((codes::TOKEN, format!("{what}: open the URL biseld send printed, token included")));
    }
    if let Some(o) = &hello.origin {
        if !shared.origins.is_empty() && !shared.origins.iter().any(|a| a == o) {
            return Some((codes::ORIGIN, format!("origin {o} is not allowed here (biseld send --allow-origin)")));
        }
    }
    None
}

/// A close reason cut to the 123 bytes a close frame can carry.
fn reason(text: &str) -> String {
    let mut end = text.len().min(123);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    text[..end].to_string()
}

async fn close<S: AsyncRead + AsyncWrite + Unpin>(ws: &mut WebSocketStream<S>, code: u16, why: &str) {
    let frame = CloseFrame { code: CloseCode::from(code), reason: reason(why).into() };
    // The listener's answer to the close is awaited briefly; a listener that never answers
    // is dropped with its socket.
    let _ = tokio::time::timeout(Duration::from_secs(2), async {
        if ws.close(Some(frame)).await.is_ok() {
            while let Some(Ok(_)) = ws.next().await {}
        }
    })
    .await;
}

async fn websocket<S: AsyncRead + AsyncWrite + Unpin>(stream: S, shared: &Shared, who: &str) {
    let config = WebSocketConfig::default()
        .max_message_size(Some(limits::MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(limits::MAX_CLIENT_MESSAGE))
        .max_write_buffer_size(1 << 20);
    let mut hello = Hello::default();
    let callback = |req: &Request, resp: Response| {
        hello.token = query_token(req.uri());
        hello.origin = req.headers().get("origin").and_then(|v| v.to_str().ok()).map(str::to_string);
        Ok(resp)
    };
    let accepted = tokio::time::timeout(
        limits::HANDSHAKE,
        tokio_tungstenite::accept_hdr_async_with_config(stream, callback, Some(config)),
    )
    .await;
    let mut ws = match accepted {
        Ok(Ok(ws)) => ws,
        Ok(Err(e)) => return log(format!("{who}: not a WebSocket handshake ({e}): dropped")),
        Err(_) => {
            return log(format!("{who}: no WebSocket handshake within {} s: dropped", limits::HANDSHAKE.as_secs()))
        }
    };
    if let Some((code, why)) = verdict(&hello, shared) {
        log(format!("{who}: refused (close {code}): {why}"));
        return close(&mut ws, code, &why).await;
    }
    let n = shared.listeners.fetch_add(1, Ordering::SeqCst) + 1;
    if n > shared.max_listeners {
        shared.listeners.fetch_sub(1, Ordering::SeqCst);
        let why = format!(
            "{} listeners are connected, the most this sender allows (--max-listeners); try again later",
            shared.max_listeners
        );
        log(format!("{who}: refused (close 1013): {why}"));
        return close(&mut ws, 1013, &why).await;
    }
    log(format!("{who}: listening ({n} of at most {})", shared.max_listeners));
    let t = Instant::now();
    let end = listen(&mut ws, shared, who).await;
    shared.listeners.fetch_sub(1, Ordering::SeqCst);
    log(format!(
        "{who}: left after {:.1} s: {} frames sent, {} skipped; {}",
        t.elapsed().as_secs_f64(),
        end.sent,
        end.skipped,
        end.why
    ));
}

/// How a listener's session ended.
#[derive(Debug, Default)]
struct End {
    sent: u64,
    skipped: u64,
    why: String,
}

/// What the listener's message asks; `Err` is a refusal (close code, reason).
fn answer(m: Message) -> Result<Option<Message>, (u16, String)> {
    match m {
        Message::Binary(b) => match Wire::decode(&b) {
            Ok(Wire::Ping { client_ms }) => {
                let pong = Wire::Pong { client_ms, sender_us: now_us() }.encode().map_err(|e| (1011, e.to_string()))?;
                Ok(Some(Message::Binary(Bytes::from(pong))))
            }
            Ok(_) => Err((1008, "a listener may send pings only (docs/REMOTE.md)".into())),
            Err(e @ WireError::Version { .. }) => Err((1002, e.to_string())),
            Err(e) => Err((1002, format!("malformed message: {e}"))),
        },
        Message::Text(_) => Err((1003, "this sender takes binary messages only (docs/REMOTE.md)".into())),
        _ => Ok(None),
    }
}

async fn listen<S: AsyncRead + AsyncWrite + Unpin>(ws: &mut WebSocketStream<S>, shared: &Shared, who: &str) -> End {
    let mut rx = shared.frames.subscribe();
    let mut stop = shared.stop.clone();
    let mut ping = tokio::time::interval(limits::PING_EVERY);
    let mut heard = Instant::now();
    let mut end = End::default();
    let mut lags = 0u64;
    let refusal = loop {
        let out = tokio::select! {
            f = rx.recv() => match f {
                Ok(b) => Message::Binary(b),
                Err(RecvError::Lagged(n)) => {
                    // Behind by the whole ring: skip to the newest frame (a gap the page counts).
                    end.skipped += n;
                    lags += 1;
                    if lags == 1 || lags.is_multiple_of(10) {
                        log(format!("{who}: too slow, skipped ahead (behind by {n} frames; {} skipped in all)", end.skipped));
                    }
                    rx = rx.resubscribe();
                    continue;
                }
                Err(RecvError::Closed) => break (1001, "the sender's source stopped".to_string()),
            },
            m = ws.next() => match m {
                Some(Ok(m)) => {
                    heard = Instant::now();
                    if matches!(m, Message::Close(_)) {
                        end.why = "the listener closed".into();
                        return end;
                    }
                    match answer(m) {
                        Ok(Some(reply)) => reply,
                        Ok(None) => continue,
                        Err(r) => break r,
                    }
                }
                Some(Err(WsError::Capacity(e))) => break (1009, format!("message too big ({e}): listeners send at most {} bytes", limits::MAX_CLIENT_MESSAGE)),
                Some(Err(e)) => {
                    end.why = format!("connection error: {e}");
                    return end;
                }
                None => {
                    end.why = "the connection closed".into();
                    return end;
                }
            },
            _ = ping.tick() => {
                if heard.elapsed() > shared.idle {
                    break (codes::IDLE, format!("no word from this listener for {} s (idle timeout)", shared.idle.as_secs()));
                }
                Message::Ping(Bytes::new())
            }
            _ = stop.changed() => break (1001, "the sender is stopping".to_string()),
        };
        let is_frame = matches!(out, Message::Binary(ref b) if b.len() > biseld::wire::PONG_LEN);
        match tokio::time::timeout(limits::WRITE, ws.send(out)).await {
            Ok(Ok(())) => end.sent += u64::from(is_frame),
            Ok(Err(e)) => {
                end.why = format!("connection error: {e}");
                return end;
            }
            Err(_) => {
                end.why = format!(
                    "dropped: one message took over {} s to go out (a stalled listener)",
                    limits::WRITE.as_secs()
                );
                return end;
            }
        }
    };
    let (code, why) = refusal;
    log(format!("{who}: closing ({code}): {why}"));
    close(ws, code, &why).await;
    end.why = format!("closed ({code}): {why}");
    end
}

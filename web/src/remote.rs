//! The operator view's remote head (docs/REMOTE.md): a WebSocket to `biseld send`, the
//! jitter buffer ([`biseld::wire::Jitter`]), pings for the sender's clock, and reconnecting
//! with backoff when the sender goes away. The audio it receives goes to the same live
//! pipeline as the microphone's; the URL (token included) goes nowhere but to its host.

use std::cell::RefCell;
use std::rc::Rc;

use biseld::wire::{ClockOffset, Jitter, JitterStats, Message, Out};
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;

/// Frames the jitter buffer waits for a missing one (80 ms of 20-ms frames).
pub const JITTER_DEPTH: usize = 4;
/// How often the page pings the sender for its clock, ms.
const PING_MS: i32 = 2000;
/// Where the URL is remembered for the browser session (`sessionStorage`).
pub const URL_KEY: &str = "biseld.remote-url";
/// The least time between two status updates while data flows, ms.
const STATUS_EVERY_MS: f64 = 250.0;

/// Where the link stands (`data-state` of `[data-testid="remote-state"]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    Connecting,
    Connected,
    /// Lost; trying again after a backoff.
    Reconnecting,
    /// The sender said no (token, origin, protocol): no retry, the message says why.
    Refused,
    /// Stopped by the operator.
    Closed,
}

impl LinkState {
    pub fn name(self) -> &'static str {
        match self {
            LinkState::Connecting => "connecting",
            LinkState::Connected => "connected",
            LinkState::Reconnecting => "reconnecting",
            LinkState::Refused => "refused",
            LinkState::Closed => "closed",
        }
    }
}

/// End-to-end latency (capture on the sender to result on screen), ms, over recent results.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Latency {
    pub last: f64,
    pub p50: f64,
    pub p95: f64,
    pub n: usize,
}

/// What the operator view shows of the link.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteStatus {
    pub state: LinkState,
    pub message: String,
    /// `host:port` of the sender (the token is never shown).
    pub host: String,
    pub rate: u32,
    pub stats: JitterStats,
    pub reconnects: u32,
    /// Shortest ping round trip, ms.
    pub rtt_ms: Option<f64>,
    pub latency: Latency,
}

/// A block for the live pipeline.
#[derive(Debug)]
pub struct Chunk {
    pub left: Vec<f32>,
    pub right: Vec<f32>,
    pub rate: u32,
    /// The sender's clock at its first sample, ms since the Unix epoch.
    pub capture_ms: f64,
}

/// Checks a remote-head URL before connecting; the error says what to fix.
pub fn check_url(url: &str, page_https: bool) -> Result<(), String> {
    let url = url.trim();
    let rest = if let Some(r) = url.strip_prefix("wss://") {
        r
    } else if let Some(r) = url.strip_prefix("ws://") {
        if page_https {
            return Err("this page is served over https, where the browser opens only wss:// links: start biseld send with --tls-cert and --tls-key".into());
        }
        r
    } else {
        return Err("a remote head's URL starts with ws:// or wss:// (biseld send prints it)".into());
    };
    if rest.split(['/', '?']).next().is_none_or(str::is_empty) {
        return Err(
            "the URL names no host: paste the one biseld send printed, e.g. ws://192.168.1.20:8765/?token=…".into()
        );
    }
    if !url.contains("token=") {
        return Err("the URL has no ?token=…: paste the whole URL biseld send printed".into());
    }
    Ok(())
}

/// `host:port` of a URL, for showing (the token stays out).
pub fn host_of(url: &str) -> String {
    let rest = url.split("://").nth(1).unwrap_or(url);
    rest.split(['/', '?']).next().unwrap_or_default().to_string()
}

/// The wait before reconnect attempt `attempt` (0-based), ms: 0.5 s doubling to 8 s.
pub fn backoff_ms(attempt: u32) -> f64 {
    (500.0 * 2f64.powi(attempt.min(8) as i32)).min(8000.0)
}

/// Close codes after which trying again cannot help (docs/REMOTE.md "Refusals").
pub fn is_refusal(code: u16) -> bool {
    matches!(code, 1002 | 1003 | 1008 | 1009 | 4001 | 4003)
}

/// p50 and p95 of `v` ([`biseld::metrics::quantile`]); zeros when empty.
pub fn percentiles(v: &[f64]) -> (f64, f64) {
    let q = |q| biseld::metrics::quantile(v.iter().copied(), q).unwrap_or(0.0);
    (q(0.5), q(0.95))
}

/// The page's callbacks: a block for the pipeline, a status for the view.
struct Callbacks {
    chunk: Box<dyn Fn(Chunk)>,
    status: Box<dyn Fn(RemoteStatus)>,
}

struct Inner {
    url: String,
    ws: Option<web_sys::WebSocket>,
    /// The current socket's handlers (replaced only outside them: a closure must not be
    /// dropped while it runs).
    handlers: Vec<Closure<dyn FnMut(JsValue)>>,
    jitter: Jitter,
    clock: ClockOffset,
    attempt: u32,
    ever_connected: bool,
    stopped: bool,
    status: RemoteStatus,
    last_status_ms: f64,
    ping: Option<(i32, Closure<dyn FnMut()>)>,
    retry: Option<(i32, Closure<dyn FnMut()>)>,
}

/// A running link; [`RemoteLink::stop`] ends it.
pub struct RemoteLink {
    inner: Rc<RefCell<Inner>>,
}

impl std::fmt::Debug for RemoteLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RemoteLink").field("host", &self.inner.borrow().status.host).finish_non_exhaustive()
    }
}

fn wall_ms() -> f64 {
    js_sys::Date::now()
}

impl RemoteLink {
    /// Connects to `url` (checked with [`check_url`] first by the caller).
    pub fn start(url: &str, on_chunk: impl Fn(Chunk) + 'static, on_status: impl Fn(RemoteStatus) + 'static) -> Self {
        let status = RemoteStatus {
            state: LinkState::Connecting,
            message: String::new(),
            host: host_of(url),
            rate: 0,
            stats: JitterStats::default(),
            reconnects: 0,
            rtt_ms: None,
            latency: Latency::default(),
        };
        let inner = Rc::new(RefCell::new(Inner {
            url: url.trim().to_string(),
            ws: None,
            handlers: Vec::new(),
            jitter: Jitter::new(JITTER_DEPTH),
            clock: ClockOffset::default(),
            attempt: 0,
            ever_connected: false,
            stopped: false,
            status,
            last_status_ms: f64::NEG_INFINITY,
            ping: None,
            retry: None,
        }));
        let cbs = Rc::new(Callbacks { chunk: Box::new(on_chunk), status: Box::new(on_status) });
        start_pings(&inner);
        open(&inner, &cbs);
        Self { inner }
    }

    /// The sender's clock minus this page's wall clock, ms (from the pings).
    pub fn offset_ms(&self) -> f64 {
        self.inner.borrow().clock.offset_ms()
    }

    /// Closes the link for good.
    pub fn stop(self) {
        let mut i = self.inner.borrow_mut();
        i.stopped = true;
        if let Some(ws) = i.ws.take() {
            detach(&ws);
            let _ = ws.close_with_code_and_reason(1000, "the operator stopped listening");
        }
        if let Some(w) = web_sys::window() {
            if let Some((id, _)) = i.ping.take() {
                w.clear_interval_with_handle(id);
            }
            if let Some((id, _)) = i.retry.take() {
                w.clear_timeout_with_handle(id);
            }
        }
        i.handlers.clear();
    }
}

fn detach(ws: &web_sys::WebSocket) {
    ws.set_onopen(None);
    ws.set_onmessage(None);
    ws.set_onclose(None);
    ws.set_onerror(None);
}

fn start_pings(inner: &Rc<RefCell<Inner>>) {
    let weak = Rc::downgrade(inner);
    let tick = Closure::<dyn FnMut()>::new(move || {
        let Some(inner) = weak.upgrade() else { return };
        let i = inner.borrow();
        if let Some(ws) = i.ws.as_ref().filter(|ws| ws.ready_state() == web_sys::WebSocket::OPEN) {
            if let Ok(b) = (Message::Ping { client_ms: wall_ms() }).encode() {
                let _ = ws.send_with_u8_array(&b);
            }
        }
    });
    if let Some(w) = web_sys::window() {
        if let Ok(id) = w.set_interval_with_callback_and_timeout_and_arguments_0(tick.as_ref().unchecked_ref(), PING_MS)
        {
            inner.borrow_mut().ping = Some((id, tick));
        }
    }
}

/// Sets the state and message, and reports the status now.
fn report(inner: &Rc<RefCell<Inner>>, cbs: &Callbacks, state: LinkState, message: String) {
    let s = {
        let mut i = inner.borrow_mut();
        i.status.state = state;
        i.status.message = message;
        i.last_status_ms = crate::now_ms();
        i.status.clone()
    };
    (cbs.status)(s);
}

fn open(inner: &Rc<RefCell<Inner>>, cbs: &Rc<Callbacks>) {
    let url = inner.borrow().url.clone();
    let ws = match web_sys::WebSocket::new(&url) {
        Ok(ws) => ws,
        Err(e) => {
            let why = e
                .as_string()
                .or_else(|| js_sys::Reflect::get(&e, &"message".into()).ok()?.as_string())
                .unwrap_or_default();
            return report(inner, cbs, LinkState::Refused, format!("the browser cannot open this URL: {why}"));
        }
    };
    ws.set_binary_type(web_sys::BinaryType::Arraybuffer);
    let handlers = vec![on_open(inner, cbs), on_message(inner, cbs), on_close(inner, cbs)];
    ws.set_onopen(Some(handlers[0].as_ref().unchecked_ref()));
    ws.set_onmessage(Some(handlers[1].as_ref().unchecked_ref()));
    ws.set_onclose(Some(handlers[2].as_ref().unchecked_ref()));
    let mut i = inner.borrow_mut();
    i.ws = Some(ws);
    i.handlers = handlers;
}

fn on_open(inner: &Rc<RefCell<Inner>>, cbs: &Rc<Callbacks>) -> Closure<dyn FnMut(JsValue)> {
    let (weak, cbs) = (Rc::downgrade(inner), cbs.clone());
    Closure::new(move |_: JsValue| {
        let Some(inner) = weak.upgrade() else { return };
        {
            let mut i = inner.borrow_mut();
            if i.ever_connected {
                i.status.reconnects += 1;
            }
            i.ever_connected = true;
            i.attempt = 0;
        }
        report(&inner, &cbs, LinkState::Connected, String::new());
    })
}

fn on_message(inner: &Rc<RefCell<Inner>>, cbs: &Rc<Callbacks>) -> Closure<dyn FnMut(JsValue)> {
    let (weak, cbs) = (Rc::downgrade(inner), cbs.clone());
    Closure::new(move |ev: JsValue| {
        let Some(inner) = weak.upgrade() else { return };
        let Ok(ev) = ev.dyn_into::<web_sys::MessageEvent>() else { return };
        let Ok(buf) = ev.data().dyn_into::<js_sys::ArrayBuffer>() else { return };
        let bytes = js_sys::Uint8Array::new(&buf).to_vec();
        let (chunks, status) = {
            let mut i = inner.borrow_mut();
            match Message::decode(&bytes) {
                Ok(Message::Audio(f)) if f.channels != 2 => {
                    drop(i);
                    refuse_locally(
                        &inner,
                        &cbs,
                        format!("the sender sends {} channels; binaural analysis needs 2 (left, right)", f.channels),
                    );
                    return;
                }
                Ok(Message::Audio(f)) => {
                    let outs = i.jitter.push(f);
                    i.status.stats = i.jitter.stats();
                    (outs, status_due(&mut i))
                }
                Ok(Message::Pong { client_ms, sender_us }) => {
                    i.clock.pong(client_ms, wall_ms(), sender_us);
                    i.status.rtt_ms = i.clock.rtt_ms();
                    (Vec::new(), None)
                }
                Ok(Message::Ping { .. }) => (Vec::new(), None),
                Err(e) => {
                    drop(i);
                    refuse_locally(&inner, &cbs, format!("the sender's stream is not readable here: {e}"));
                    return;
                }
            }
        };
        deliver(&inner, &cbs, chunks);
        if let Some(s) = status {
            (cbs.status)(s);
        }
    })
}

/// A status when one is due (at most every [`STATUS_EVERY_MS`] while data flows).
fn status_due(i: &mut Inner) -> Option<RemoteStatus> {
    let now = crate::now_ms();
    (now - i.last_status_ms >= STATUS_EVERY_MS).then(|| {
        i.last_status_ms = now;
        i.status.clone()
    })
}

/// Hands the jitter buffer's output to the pipeline, gaps as silence.
fn deliver(inner: &Rc<RefCell<Inner>>, cbs: &Callbacks, outs: Vec<Out>) {
    for o in outs {
        let chunk = match o {
            Out::Frame(f) => {
                inner.borrow_mut().status.rate = f.rate;
                let (left, right) = (f.samples.channel(0, 2), f.samples.channel(1, 2));
                Chunk { left, right, rate: f.rate, capture_ms: f.capture_us as f64 / 1000.0 }
            }
            Out::Gap { frames, rate, capture_us } => Chunk {
                left: vec![0.0; frames],
                right: vec![0.0; frames],
                rate,
                capture_ms: capture_us as f64 / 1000.0,
            },
        };
        (cbs.chunk)(chunk);
    }
}

/// The page cannot use what the sender sends: close, no retry.
fn refuse_locally(inner: &Rc<RefCell<Inner>>, cbs: &Callbacks, why: String) {
    if let Some(ws) = inner.borrow_mut().ws.take() {
        detach(&ws);
        let _ = ws.close_with_code_and_reason(1000, "unusable stream");
    }
    report(inner, cbs, LinkState::Refused, why);
}

fn on_close(inner: &Rc<RefCell<Inner>>, cbs: &Rc<Callbacks>) -> Closure<dyn FnMut(JsValue)> {
    let (weak, cbs) = (Rc::downgrade(inner), cbs.clone());
    Closure::new(move |ev: JsValue| {
        let Some(inner) = weak.upgrade() else { return };
        let (code, reason) =
            ev.dyn_into::<web_sys::CloseEvent>().map(|c| (c.code(), c.reason())).unwrap_or((1006, String::new()));
        let outs = {
            let mut i = inner.borrow_mut();
            if i.stopped {
                return;
            }
            i.ws = None;
            i.jitter.flush()
        };
        deliver(&inner, &cbs, outs);
        let said = if reason.is_empty() { format!("close {code}") } else { format!("{reason} (close {code})") };
        if is_refusal(code) {
            return report(&inner, &cbs, LinkState::Refused, format!("the sender refused: {said}"));
        }
        let attempt = {
            let mut i = inner.borrow_mut();
            i.attempt += 1;
            i.attempt
        };
        let wait = backoff_ms(attempt - 1);
        let lost = if inner.borrow().ever_connected { "connection lost" } else { "cannot connect" };
        report(
            &inner,
            &cbs,
            LinkState::Reconnecting,
            format!("{lost} ({said}); trying again in {:.1} s (attempt {attempt})", wait / 1000.0),
        );
        schedule_retry(&inner, &cbs, wait);
    })
}

fn schedule_retry(inner: &Rc<RefCell<Inner>>, cbs: &Rc<Callbacks>, wait_ms: f64) {
    let (weak, cbs2) = (Rc::downgrade(inner), cbs.clone());
    let again = Closure::<dyn FnMut()>::new(move || {
        let Some(inner) = weak.upgrade() else { return };
        if inner.borrow().stopped {
            return;
        }
        inner.borrow_mut().status.state = LinkState::Connecting;
        open(&inner, &cbs2);
    });
    if let Some(w) = web_sys::window() {
        if let Ok(id) =
            w.set_timeout_with_callback_and_timeout_and_arguments_0(again.as_ref().unchecked_ref(), wait_ms as i32)
        {
            inner.borrow_mut().retry = Some((id, again));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_are_checked_before_connecting() {
        assert!(check_url("ws://127.0.0.1:8765/?token=abc", false).is_ok());
        assert!(check_url(" wss://head.local:8765/?token=abc ", true).is_ok());
        assert!(check_url("ws://127.0.0.1:8765/?token=abc", true).unwrap_err().contains("wss://"));
        assert!(check_url("http://x/?token=a", false).unwrap_err().contains("starts with ws://"));
        assert!(check_url("ws:///?token=a", false).unwrap_err().contains("no host"));
        assert!(check_url("ws://h:1/", false).unwrap_err().contains("token"));
        assert_eq!(host_of("ws://10.0.0.2:8765/?token=secret"), "10.0.0.2:8765");
    }

    #[test]
    fn backoff_doubles_to_eight_seconds_and_refusals_are_final() {
        let w: Vec<f64> = (0..7).map(backoff_ms).collect();
        assert_eq!(w, vec![500.0, 1000.0, 2000.0, 4000.0, 8000.0, 8000.0, 8000.0]);
        assert!(is_refusal(4001) && is_refusal(4003) && is_refusal(1002));
        assert!(!is_refusal(1001) && !is_refusal(1006) && !is_refusal(1013) && !is_refusal(4000));
    }

    #[test]
    fn percentiles_by_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentiles(&v), (51.0, 96.0));
        assert_eq!(percentiles(&[7.0]), (7.0, 7.0));
        assert_eq!(percentiles(&[]), (0.0, 0.0));
    }
}

//! The operator view (telepresence; docs/APP.md): a full-screen live view of the stereo input the
//! page receives — the DOA sphere, a scrolling event log (time, class, direction) and
//! alerts for chosen classes that flash and optionally beep. Every buffer is bounded
//! ([`LiveBuf`](crate::live_view::LiveBuf): 60 s of outputs; [`OperatorLog`]: 200 entries),
//! so memory stays flat for hours; the view shows its own memory figures for checking that.

use std::rc::Rc;

use biseld::features::viz::CLASS_SHORT;
use biseld::CLASS_NAMES;
use wasm_bindgen::JsCast;
use web_sys::HtmlInputElement;
use yew::prelude::*;

use crate::app::Source;
use crate::components::widgets::Sphere;
use crate::engine::Analysis;
use crate::live_view::{wall_of_frame, LogEntry, MicState, OperatorLog, DEFAULT_ALERT_CLASSES};
use crate::remote::RemoteStatus;

#[derive(Properties)]
pub struct OperatorProps {
    /// The live snapshot (events of the last 60 s).
    pub analysis: Option<Rc<Analysis>>,
    pub mic: MicState,
    pub on_mic: Callback<MouseEvent>,
    pub on_close: Callback<MouseEvent>,
    /// The worker's wasm memory, bytes (0 until the first live result).
    pub worker_bytes: f64,
    pub source: Source,
    pub on_source: Callback<Source>,
    /// The remote head's URL as typed.
    pub remote_url: String,
    pub on_remote_url: Callback<String>,
    pub remote: Option<Rc<RemoteStatus>>,
    /// The live session's clock (seconds into the timeline, wall ms there).
    pub anchor: Option<(f64, f64)>,
}

impl std::fmt::Debug for OperatorProps {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OperatorProps").field("mic", &self.mic).finish_non_exhaustive()
    }
}

impl PartialEq for OperatorProps {
    fn eq(&self, o: &Self) -> bool {
        self.analysis == o.analysis
            && self.mic == o.mic
            && self.worker_bytes.to_bits() == o.worker_bytes.to_bits()
            && self.source == o.source
            && self.remote_url == o.remote_url
            && self.remote == o.remote
            && self.anchor == o.anchor
    }
}

/// Session time of an output frame as m:ss.s (hours as h:mm:ss).
fn clock(frame: u32) -> String {
    let t = f64::from(frame) * 0.1;
    let (h, m, s) = ((t / 3600.0) as u32, ((t % 3600.0) / 60.0) as u32, t % 60.0);
    if h > 0 {
        format!("{h}:{m:02}:{s:04.1}")
    } else {
        format!("{m}:{s:04.1}")
    }
}

/// A short beep through Web Audio (880 Hz, 0.25 s); silently nothing where audio is blocked.
fn beep() {
    let Ok(ctx) = web_sys::AudioContext::new() else { return };
    let (Ok(osc), Ok(gain)) = (ctx.create_oscillator(), ctx.create_gain()) else { return };
    osc.frequency().set_value(880.0);
    gain.gain().set_value(0.15);
    let t = ctx.current_time();
    if osc.connect_with_audio_node(&gain).is_err() || gain.connect_with_audio_node(&ctx.destination()).is_err() {
        return;
    }
    let _ = osc.start_with_when(t);
    let _ = osc.stop_with_when(t + 0.25);
    // Close the context after the beep so contexts do not pile up over hours.
    let close = wasm_bindgen::closure::Closure::once_into_js(move || {
        let _ = ctx.close();
    });
    if let Some(w) = web_sys::window() {
        let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(close.unchecked_ref(), 600);
    }
}

/// The JS heap in use (Chromium's `performance.memory`), bytes; NaN elsewhere.
fn js_heap_bytes() -> f64 {
    let perf = web_sys::window().and_then(|w| w.performance());
    perf.and_then(|p| js_sys::Reflect::get(&p, &"memory".into()).ok())
        .and_then(|m| js_sys::Reflect::get(&m, &"usedJSHeapSize".into()).ok())
        .and_then(|v| v.as_f64())
        .unwrap_or(f64::NAN)
}

/// This thread's wasm memory, bytes.
fn wasm_bytes() -> f64 {
    #[cfg(target_arch = "wasm32")]
    {
        (core::arch::wasm32::memory_size(0) * 65536) as f64
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        0.0
    }
}

/// The source choice: this computer's input or a remote head (its URL).
fn source_picker(props: &OperatorProps) -> Html {
    let live = matches!(props.mic, MicState::On | MicState::Starting | MicState::Waiting);
    let pick = |src: Source| {
        let cb = props.on_source.clone();
        Callback::from(move |_: Event| cb.emit(src))
    };
    let on_url = {
        let cb = props.on_remote_url.clone();
        Callback::from(move |e: InputEvent| {
            if let Some(i) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) {
                cb.emit(i.value());
            }
        })
    };
    html! {
        <fieldset class="op-source" data-testid="operator-source" disabled={live}>
            <legend>{"Listen to"}</legend>
            <label><input type="radio" name="op-source" data-testid="source-local" checked={props.source == Source::Local}
                onchange={pick(Source::Local)} />{"this computer's input"}</label>
            <label><input type="radio" name="op-source" data-testid="source-remote" checked={props.source == Source::Remote}
                onchange={pick(Source::Remote)} />{"a remote head"}</label>
            if props.source == Source::Remote {
                <input type="url" data-testid="remote-url" size="56" placeholder="ws://HOST:8765/?token=… (as biseld send prints it)"
                    value={props.remote_url.clone()} oninput={on_url} aria-label="remote head URL" />
            }
        </fieldset>
    }
}

/// The remote link's state, end-to-end latency and counts.
fn remote_line(props: &OperatorProps) -> Html {
    let Some(r) = props.remote.as_ref().filter(|_| props.source == Source::Remote) else { return html! {} };
    let l = &r.latency;
    let lat = if l.n > 0 {
        format!(
            "end-to-end latency {:.0} ms (p50 {:.0}, p95 {:.0} over the last {} results)",
            l.last, l.p50, l.p95, l.n
        )
    } else {
        "end-to-end latency: waiting for results".to_string()
    };
    let ping = r.rtt_ms.map_or(String::new(), |p| format!("; ping {p:.0} ms"));
    let message = if r.message.is_empty() { String::new() } else { format!(" — {}", r.message) };
    let s = &r.stats;
    html! {
        <p class={format!("remote {}", r.state.name())} data-testid="remote-state" data-state={r.state.name()}
            data-reconnects={r.reconnects.to_string()} data-received={s.received.to_string()} data-dropped={s.dropped.to_string()}
            data-late={s.late.to_string()} data-restarts={s.restarts.to_string()} data-rate={r.rate.to_string()}
            data-latency-last={format!("{:.1}", l.last)} data-latency-p50={format!("{:.1}", l.p50)}
            data-latency-p95={format!("{:.1}", l.p95)} data-latency-n={l.n.to_string()} aria-live="polite">
            {format!("{}: {}{message}. {lat}{ping}; {} Hz; {} frames, {} dropped, {} late; {} reconnects",
                r.host, r.state.name(), r.rate, s.received, s.dropped, s.late, r.reconnects)}
        </p>
    }
}

/// Downloads the event log as label CSV, named by the wall-clock time of its frame 0.
fn save_csv(log: &OperatorLog) {
    let Some((csv, t0)) = log.to_csv() else { return };
    let iso = js_sys::Date::new(&wasm_bindgen::JsValue::from_f64(t0)).to_iso_string().as_string().unwrap_or_default();
    let name = format!("biseld-events-{}.csv", iso.replace(':', "-"));
    let parts = js_sys::Array::of1(&wasm_bindgen::JsValue::from_str(&csv));
    let opts = web_sys::BlobPropertyBag::new();
    opts.set_type("text/csv");
    let Ok(blob) = web_sys::Blob::new_with_str_sequence_and_options(&parts, &opts) else { return };
    let Ok(url) = web_sys::Url::create_object_url_with_blob(&blob) else { return };
    let doc = web_sys::window().and_then(|w| w.document());
    if let Some(a) =
        doc.and_then(|d| d.create_element("a").ok()).and_then(|e| e.dyn_into::<web_sys::HtmlAnchorElement>().ok())
    {
        a.set_href(&url);
        a.set_download(&name);
        a.click();
    }
    // Revoked once the download has started, not before.
    let revoke = wasm_bindgen::closure::Closure::once_into_js(move || {
        let _ = web_sys::Url::revoke_object_url(&url);
    });
    if let Some(w) = web_sys::window() {
        let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(revoke.unchecked_ref(), 5000);
    }
}

/// The event log, newest first (the first 60 shown).
fn event_log(log: &OperatorLog) -> Html {
    html! {
        <div class="op-log">
            <h2>{format!("Events ({} kept, newest first)", log.len())}</h2>
            <ol data-testid="operator-log">
                { for log.entries().take(60).map(|e| html! {
                    <li key={e.id.to_string()} class={if e.alert { "alerting" } else { "" }} data-class={e.class.to_string()}>
                        <span class={format!("swatch c{}", e.class.min(11))}></span>
                        {format!("{}  {} ({})  az {:.0}°  el {:.0}°  {:.1} s",
                            clock(e.start), CLASS_NAMES[e.class.min(11)], CLASS_SHORT[e.class.min(11)], e.azimuth, e.elevation,
                            f64::from(e.end - e.start) * 0.1)}
                    </li>
                }) }
            </ol>
        </div>
    }
}

#[component]
pub fn Operator(props: &OperatorProps) -> Html {
    let log = use_mut_ref(OperatorLog::default);
    let alert_classes = use_state(|| DEFAULT_ALERT_CLASSES.to_vec());
    let sound = use_state(|| false);
    let alert = use_state(|| None::<LogEntry>);
    let flash = use_state(|| 0u64);
    // Merge each new snapshot into the log; raise alerts.
    {
        let (log, classes, sound, alert, flash) =
            (log.clone(), alert_classes.clone(), *sound, alert.clone(), flash.clone());
        let anchor = props.anchor;
        use_effect_with(props.analysis.clone(), move |a| {
            if let Some(a) = a {
                let raised = log.borrow_mut().update(&a.events, &classes, &|f| wall_of_frame(anchor, f));
                if let Some(last) = raised.last() {
                    alert.set(Some(last.clone()));
                    flash.set(log.borrow().alerts_raised());
                    if sound {
                        beep();
                    }
                }
            }
        });
    }
    let toggle_class = |c: usize| {
        let classes = alert_classes.clone();
        Callback::from(move |e: Event| {
            let on = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()).is_some_and(|i| i.checked());
            let mut v: Vec<usize> = (*classes).iter().copied().filter(|x| *x != c).collect();
            if on {
                v.push(c);
            }
            classes.set(v);
        })
    };
    let on_sound = {
        let sound = sound.clone();
        Callback::from(move |e: Event| {
            sound.set(e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()).is_some_and(|i| i.checked()))
        })
    };
    let dismiss = {
        let alert = alert.clone();
        Callback::from(move |_: MouseEvent| alert.set(None))
    };
    let save = {
        let log = log.clone();
        Callback::from(move |_: MouseEvent| save_csv(&log.borrow()))
    };
    let session_s = props.analysis.as_ref().map_or(0.0, |a| a.duration_s);
    let log_ref = log.borrow();
    html! {
        <section class="operator" data-testid="operator" role="region" aria-label="operator view"
            data-heap-bytes={format!("{:.0}", js_heap_bytes())} data-app-wasm-bytes={format!("{:.0}", wasm_bytes())}
            data-worker-wasm-bytes={format!("{:.0}", props.worker_bytes)} data-log-entries={log_ref.len().to_string()}
            data-alerts={log_ref.alerts_raised().to_string()}>
            <header class="op-bar">
                <h1>{"Operator view"}</h1>
                <button data-testid="operator-mic" data-state={props.mic.state()} onclick={props.on_mic.clone()}>
                    {match props.mic {
                        MicState::On => "Stop input",
                        MicState::Waiting => "Waiting for the model (click to cancel)",
                        _ => "Start live input",
                    }}
                </button>
                <span class="muted">{format!("listening {}", clock((session_s * 10.0) as u32))}</span>
                <button data-testid="operator-save" onclick={save} disabled={log_ref.is_empty()}>{"Save events (CSV)"}</button>
                <button data-testid="operator-close" onclick={props.on_close.clone()}>{"Exit operator view"}</button>
            </header>
            { source_picker(props) }
            { remote_line(props) }
            if let Some(a) = &*alert {
                // A new alert restarts the flash by switching between two identical animations
                // (no `key` here: keyed and unkeyed siblings confuse the reconciler).
                <div class={if *flash % 2 == 0 { "alert fa" } else { "alert fb" }} data-testid="alert"
                    data-class={a.class.to_string()} data-count={flash.to_string()} role="alert">
                    {format!("⚠ {} at {} — azimuth {:.0}°, elevation {:.0}°", CLASS_NAMES[a.class.min(11)], clock(a.start), a.azimuth, a.elevation)}
                    <button onclick={dismiss}>{"dismiss"}</button>
                </div>
            }
            <div class="op-main">
                <Sphere events={props.analysis.clone()} />
                { event_log(&log_ref) }
            </div>
            <fieldset class="op-alerts">
                <legend>{"Alert on"}</legend>
                { for (0..CLASS_NAMES.len()).map(|c| html! {
                    <label><input type="checkbox" data-testid={format!("alert-class-{c}")} checked={alert_classes.contains(&c)}
                        onchange={toggle_class(c)} />{CLASS_NAMES[c]}</label>
                }) }
                <label><input type="checkbox" data-testid="alert-sound" checked={*sound} onchange={on_sound} />{"beep"}</label>
            </fieldset>
        </section>
    }
}

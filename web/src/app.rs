//! The app's page ([`App`]): the controls, the status lines, the results (DOA sphere, event
//! list, VAM panel, timeline and tracks, the BTFF sub-maps, About), the HRTF cue explorer
//! and the operator view. What the page shows is one reducer (`state`: `View` and its
//! `Action`s); the worker, the microphone and the input waiting for the model are
//! `control`'s. All analysis runs in the worker ([`crate::client`]); this thread only draws.

mod control;
mod state;

use std::rc::Rc;

use biseld::features::btff;
use wasm_bindgen::JsCast;
use web_sys::HtmlInputElement;
use yew::prelude::*;

use crate::app::control::Control;
use crate::app::state::{Action, Status, View};
use crate::backend::Backend;
use crate::components::explorer::Explorer;
use crate::components::operator::Operator;
use crate::components::vam_view::{VamPanel, VamState};
use crate::components::widgets::{select_value, About, EventList, Sphere, SubMap, Timeline};
use crate::live_view::MicState;
use biseld::explore::Localize;

pub use crate::app::control::{DEMO_INDEX_URL, MODEL_URL};
pub use crate::app::state::Source;

/// What the ear-channel field is for (its tooltip).
const CHANNELS_HELP: &str = "For a recording with more than two channels: which channels are the left and right ear, \
0-based, as L,R (e.g. 2,5). Leave empty for a stereo file.";

#[component]
pub fn App() -> Html {
    let view = use_reducer(View::default);
    let control = {
        let dispatcher = view.dispatcher();
        use_memo((), move |_| Control::new(dispatcher))
    };
    {
        let control = control.clone();
        use_effect_with((), move |_| {
            control.mount();
            || ()
        });
    }
    let h = Handlers::new(&control, &view);
    if view.operator {
        // Only the live input feeds this view; a file's analysis is not shown in it.
        let live_analysis = if view.mic == MicState::On { view.analysis() } else { None };
        return html! {
            <main class="operator-page">
                <Operator analysis={live_analysis} mic={view.mic} on_mic={h.on_live} on_close={h.close_operator}
                    worker_bytes={control.worker_bytes()} source={view.source} on_source={h.on_source}
                    remote_url={view.remote_url.clone()} on_remote_url={h.on_remote_url} remote={view.remote.clone()}
                    anchor={view.anchor} />
                { error_line(&view.status) }
            </main>
        };
    }
    html! {
        <main ondrop={h.on_drop.clone()} ondragover={h.on_dragover.clone()}>
            <header>
                <h1>{"BiSELD web"}</h1>
                <p class="tagline">{"Binaural sound event localization and detection: which of 12 sounds happen, when, and from where — front/back and up/down included — from two ears' worth of audio. Everything runs in this page; audio never leaves it."}</p>
            </header>
            { controls(&view, &h) }
            if view.explorer { <Explorer on_localize={h.on_localize.clone()} /> }
            { status_lines(&view) }
            { results(&view, &h) }
        </main>
    }
}

/// The page's callbacks, made on every render: those that depend on what the page shows
/// (the microphone's state, a VAM running, the demo list) see this render's.
struct Handlers {
    on_file: Callback<Event>,
    on_drop: Callback<DragEvent>,
    on_dragover: Callback<DragEvent>,
    on_channels: Callback<InputEvent>,
    on_demo: Callback<Event>,
    on_mic: Callback<MouseEvent>,
    /// The operator view's start/stop: the microphone or the remote head, as chosen.
    on_live: Callback<MouseEvent>,
    on_source: Callback<Source>,
    on_remote_url: Callback<String>,
    on_backend: Callback<Event>,
    open_operator: Callback<MouseEvent>,
    close_operator: Callback<MouseEvent>,
    toggle_explorer: Callback<MouseEvent>,
    on_localize: Callback<Localize>,
    on_explain: Callback<(usize, usize, usize)>,
}

impl Handlers {
    fn new(control: &Rc<Control>, view: &UseReducerHandle<View>) -> Self {
        let c = || control.clone();
        let dispatch = |action: Action| {
            let d = view.dispatcher();
            Callback::from(move |_: MouseEvent| d.dispatch(action.clone()))
        };
        let input = |e: &Event| e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok());
        let on_file = {
            let c = c();
            Callback::from(move |e: Event| {
                if let Some(file) = input(&e).and_then(|i| i.files()).and_then(|f| f.get(0)) {
                    c.open_file(file);
                }
            })
        };
        let on_drop = {
            let c = c();
            Callback::from(move |e: DragEvent| {
                e.prevent_default();
                if let Some(file) = e.data_transfer().and_then(|d| d.files()).and_then(|f| f.get(0)) {
                    c.open_file(file);
                }
            })
        };
        let on_channels = {
            let c = c();
            Callback::from(move |e: InputEvent| {
                if let Some(i) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) {
                    c.set_channels(i.value());
                }
            })
        };
        let on_demo = {
            let (c, demos) = (c(), view.demos.clone());
            Callback::from(move |e: Event| {
                let Some(value) = select_value(&e) else { return };
                if let Some(d) = demos.iter().find(|d| d.file == value) {
                    c.demo(d.clone());
                }
            })
        };
        let on_mic = {
            let (c, mic) = (c(), view.mic);
            Callback::from(move |_: MouseEvent| c.mic_click(mic))
        };
        let on_live = {
            let (c, mic, source, url) = (c(), view.mic, view.source, view.remote_url.clone());
            Callback::from(move |_: MouseEvent| match source {
                Source::Local => c.mic_click(mic),
                Source::Remote => c.remote_click(url.clone(), mic),
            })
        };
        let on_source = {
            let d = view.dispatcher();
            Callback::from(move |s: Source| d.dispatch(Action::Source(s)))
        };
        let on_remote_url = {
            let c = c();
            Callback::from(move |u: String| c.set_remote_url(u))
        };
        let on_backend = {
            let c = c();
            Callback::from(move |e: Event| {
                if let Some(choice) = select_value(&e).and_then(|v| v.parse::<Backend>().ok()) {
                    c.choose_backend(choice);
                }
            })
        };
        let on_localize = {
            let c = c();
            Callback::from(move |l: Localize| c.localize(l))
        };
        // VAM explains a file's analysis (the worker keeps that file's features), one at a time.
        let on_explain = {
            let (c, running) = (c(), matches!(view.vam, VamState::Running { .. }));
            Callback::from(move |(class, start, end): (usize, usize, usize)| {
                if !running {
                    c.explain(class, start, end);
                }
            })
        };
        Self {
            on_file,
            on_drop,
            on_dragover: Callback::from(|e: DragEvent| e.prevent_default()),
            on_channels,
            on_demo,
            on_mic,
            on_live,
            on_source,
            on_remote_url,
            on_backend,
            open_operator: dispatch(Action::Operator(true)),
            close_operator: dispatch(Action::Operator(false)),
            toggle_explorer: dispatch(Action::ToggleExplorer),
            on_localize,
            on_explain,
        }
    }
}

/// The inputs: upload, ear channels, demo clip, microphone, backend, and the two views.
fn controls(v: &View, h: &Handlers) -> Html {
    // While the model loads the inputs stay usable: a choice then waits for the model.
    let busy = matches!(v.status, Status::Running { .. }) || v.mic == MicState::On;
    html! {
        <section class="controls" aria-label="input">
            <label for="upload">{"Recording: "}</label>
            <input id="upload" type="file" data-testid="upload" accept=".wav,.flac,.ogg,audio/*" onchange={h.on_file.clone()} disabled={busy} />
            <label for="channels" title={CHANNELS_HELP}>{"ear channels "}</label>
            <input id="channels" data-testid="channels" type="text" size="5" placeholder="L,R" title={CHANNELS_HELP}
                aria-label="ear channels of a multichannel file, L,R 0-based" oninput={h.on_channels.clone()} />
            <label for="demo">{"Demo clip: "}</label>
            <select id="demo" data-testid="demo" onchange={h.on_demo.clone()} disabled={busy}>
                <option value="" selected=true>{"— choose —"}</option>
                { for v.demos.iter().map(|d| html! { <option value={d.file.clone()}>{d.title.clone()}</option> }) }
            </select>
            <button data-testid="mic" data-state={v.mic.state()} onclick={h.on_mic.clone()}
                disabled={v.mic != MicState::On && busy}
                aria-pressed={matches!(v.mic, MicState::On | MicState::Waiting).to_string()}>
                {match v.mic {
                    MicState::On => "Stop microphone",
                    MicState::Starting => "Starting microphone …",
                    MicState::Waiting => "Microphone waits for the model (click to cancel)",
                    _ => "Live microphone",
                }}
            </button>
            <label for="backend-select">{"Backend: "}</label>
            <select id="backend-select" data-testid="backend-select" onchange={h.on_backend.clone()}>
                { for Backend::ALL.into_iter().map(|b| html! {
                    <option value={b.as_str()} selected={v.choice == b}>{b.as_str()}</option>
                }) }
            </select>
            <span>{"running on "}<b data-testid="backend" data-pending={v.used_pending.to_string()}>{v.used.as_str()}</b></span>
            <button data-testid="operator-open" onclick={h.open_operator.clone()}>{"Operator view"}</button>
            <button data-testid="explorer-open" aria-pressed={v.explorer.to_string()} onclick={h.toggle_explorer.clone()}>{"HRTF cue explorer"}</button>
        </section>
    }
}

/// The status line's text.
fn status_text(v: &View) -> String {
    match &v.status {
        Status::LoadingModel => "Loading the model …".to_string(),
        Status::Waiting(note) => note.clone(),
        Status::Idle => "Choose a binaural (two-channel) recording — WAV, FLAC or OGG — or a demo clip.".to_string(),
        Status::Running { name, stage, fraction } => {
            format!("Analysing {name}: {stage} {:.0} %", 100.0 * fraction.clamp(0.0, 1.0))
        }
        Status::Done { name } => match &v.shown {
            Some(s) => format!(
                "{name}: {:.2} s of audio, {} events; decode {:.0} ms, BTFF {:.0} ms, model {:.0} ms",
                s.analysis.duration_s,
                s.analysis.events.len(),
                s.analysis.timings.decode_ms,
                s.analysis.timings.btff_ms,
                s.analysis.timings.model_ms
            ),
            None => name.clone(),
        },
        Status::Error(_) => "Analysis failed.".to_string(),
    }
}

/// `[data-testid="error"]`, when there is an error.
fn error_line(status: &Status) -> Html {
    match status {
        Status::Error(e) => html! { <p class="error" role="alert" data-testid="error">{e.clone()}</p> },
        _ => Html::default(),
    }
}

/// The backend note, the status and progress, the timing, the live latency, the error and
/// the model's quality.
fn status_lines(v: &View) -> Html {
    let timing = match (&v.status, &v.shown) {
        (Status::Done { .. }, Some(s)) if s.analysis.duration_s > 0.0 => {
            format!("{:.2}", s.analysis.timings.total_ms() / s.analysis.duration_s)
        }
        _ => String::new(),
    };
    // Where the shown analysis's network ran (`webgpu` or `cpu`).
    let ran_on = v.shown.as_ref().map_or("", |s| s.analysis.backend.as_str());
    // How many CPU workers shared the network (the analysis worker and its helpers).
    let workers = v.shown.as_ref().map_or(1, |s| s.analysis.workers);
    let on = if workers > 1 { format!("{ran_on}, {workers} workers") } else { ran_on.to_string() };
    html! {
        <>
            if !v.note.is_empty() { <p class="note" role="status" data-testid="backend-note">{v.note.clone()}</p> }
            <p data-testid="analysis-status" data-state={v.status.state()} aria-live="polite">{status_text(v)}</p>
            if let Status::Running { fraction, .. } = &v.status {
                <progress max="1" value={fraction.to_string()} aria-label="analysis progress"></progress>
            }
            <p data-testid="timing" data-ms-per-second={timing.clone()} data-backend={ran_on} data-workers={workers.to_string()}>
                if !timing.is_empty() { {format!("{timing} ms of processing per second of audio (network on {on})")} }
            </p>
            if v.mic == MicState::On {
                <p class="live" data-testid="live-latency" data-ms={v.latency.map_or(String::new(), |l| format!("{l:.1}"))}>
                    {match v.latency {
                        Some(l) => format!("live: newest 100 ms every 100 ms from a 2-s window; {l:.0} ms from a block's arrival to its result, plus 60 ms of BTFF look-ahead"),
                        None => "live: waiting for the first 100 ms of results …".to_string(),
                    }}
                </p>
            }
            { error_line(&v.status) }
            if let Some(m) = &v.model {
                <p class="note" data-testid="model-quality">{m.quality_note()}</p>
            }
        </>
    }
}

/// The results: sphere and events, the VAM panel, timeline and tracks, sub-maps, About.
fn results(v: &View, h: &Handlers) -> Html {
    let can_explain = matches!(v.status, Status::Done { .. }) && v.mic == MicState::Off;
    let (analysis, feats, reference) = (v.analysis(), v.features(), v.reference.clone());
    html! {
        <>
            <section class="results">
                <Sphere events={analysis.clone()} />
                <EventList analysis={analysis.clone()} reference={reference.clone()}
                    on_explain={can_explain.then(|| h.on_explain.clone())} />
            </section>
            if can_explain || !matches!(v.vam, VamState::None) {
                <VamPanel vam={v.vam.clone()} feats={feats.clone()} />
            }
            <Timeline analysis={analysis} reference={reference} />
            <h2>{"BTFF: the eight feature maps"}</h2>
            <section class="maps">
                { for (0..btff::N_CHANNELS).map(|c| html! { <SubMap channel={c} feats={feats.clone()} /> }) }
            </section>
            <About model={v.model.clone()} />
        </>
    }
}

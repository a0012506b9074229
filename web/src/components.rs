//! Yew components of the app: the controls, the BTFF sub-maps, the DOA sphere, the timeline
//! and tracks, the event list and the About panel. All analysis runs in the worker
//! ([`crate::client`]); this thread only draws.

use std::rc::Rc;

use biseld::accdoa::Event;
use biseld::btff::{self, BtffConfig, Features, N_BANDS};
use biseld::labels::{self, LabelRow};
use biseld::viz::{self, CLASS_SHORT};
use wasm_bindgen::{Clamped, JsCast};
use wasm_bindgen_futures::JsFuture;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement, HtmlInputElement, HtmlSelectElement, ImageData};
use yew::prelude::*;

use crate::client::{Client, FromWorker, Input};
use crate::engine::{Analysis, ModelInfo};
use crate::live_view::{LiveBuf, MicState};
use crate::operator::Operator;
use crate::vam_view::{VamPanel, VamState};
use crate::views::{self, Camera};

/// Where the app finds its model and demo clips (copied into the site by trunk).
/// The page loads the float16 copy of the shipped model (`biseld half`: half the download,
/// the same scores; models/README.md).
pub const MODEL_URL: &str = "./models/biseld.f16.biseld";
pub const DEMO_INDEX_URL: &str = "./demo/index.json";

/// The model to load: `?model=PATH` (a same-origin relative path, for trying another model
/// file) or [`MODEL_URL`].
fn model_url() -> String {
    let search = web_sys::window().and_then(|w| w.location().search().ok()).unwrap_or_default();
    let param = web_sys::UrlSearchParams::new_with_str(&search).ok().and_then(|p| p.get("model"));
    match param {
        Some(p) if !p.contains(':') && !p.starts_with("//") && !p.is_empty() => p,
        _ => MODEL_URL.to_string(),
    }
}

/// A bundled demo clip (from `public/demo/index.json`).

/// Least time between two redraws of the live sub-maps (ms).
const LIVE_MAPS_REFRESH_MS: f64 = 500.0;

#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct Demo {
    pub file: String,
    pub labels: String,
    pub title: String,
}

#[derive(Clone, PartialEq)]
enum Status {
    LoadingModel,
    /// An input was chosen while the model loads: it runs once the model is ready (the
    /// sentence says which).
    Waiting(String),
    Idle,
    Running {
        name: String,
        stage: String,
        fraction: f64,
    },
    Done {
        name: String,
    },
    Error(String),
}

impl Status {
    fn state(&self) -> &'static str {
        match self {
            Status::Idle => "idle",
            Status::Waiting(_) => "waiting",
            Status::LoadingModel | Status::Running { .. } => "running",
            Status::Done { .. } => "done",
            Status::Error(_) => "error",
        }
    }
}

/// Where the worker's model stands, as the page last heard.
#[derive(Clone, Debug, PartialEq)]
enum ModelLoad {
    Loading,
    Ready,
    /// The message shown when it failed.
    Failed(String),
}

/// An input chosen while the model loads (issue 25). The page holds it rather than the
/// worker: the page says what waits, a later choice replaces it, and the microphone is the
/// page's to open. It runs as soon as the worker says the model is ready; if the model
/// fails to load, it is dropped with that error.
enum Pending {
    /// A file, a demo clip or the explorer's render: what `start` is given.
    Analysis {
        name: String,
        input: Input,
        channels: String,
    },
    Mic,
}

impl Pending {
    /// The status line while it waits.
    fn waiting_note(&self) -> String {
        match self {
            Pending::Analysis { name, .. } => {
                format!("Waiting for the model to load … {name} is analysed as soon as it is ready.")
            }
            Pending::Mic => "Waiting for the model to load … the live microphone starts as soon as it is ready.".into(),
        }
    }

    /// What became of it when the model did not load.
    fn dropped(&self) -> String {
        match self {
            Pending::Analysis { name, .. } => format!("{name}, chosen while the model loaded, was not analysed"),
            Pending::Mic => "The live microphone, asked for while the model loaded, was not started".into(),
        }
    }
}

/// `first` as a sentence (a full stop added when it has none), then `more`.
fn sentence_then(first: &str, more: &str) -> String {
    let stop = if first.trim_end().ends_with(['.', '!', '?']) { "" } else { "." };
    format!("{}{stop} {more}", first.trim_end())
}

/// What the ear-channel field is for (its tooltip).
const CHANNELS_HELP: &str = "For a recording with more than two channels: which channels are the left and right ear, \
0-based, as L,R (e.g. 2,5). Leave empty for a stereo file.";

/// The result shown: analysis, features and the reference labels when known.
#[derive(Clone, PartialEq)]
struct Shown {
    analysis: Rc<Analysis>,
    features: Rc<Features>,
}

async fn fetch_bytes(url: &str) -> Result<Vec<u8>, String> {
    let win = web_sys::window().ok_or("no window")?;
    let resp = JsFuture::from(win.fetch_with_str(url)).await.map_err(|e| format!("cannot fetch {url}: {e:?}"))?;
    let resp: web_sys::Response = resp.dyn_into().map_err(|_| "fetch returned no response".to_string())?;
    if !resp.ok() {
        return Err(format!("{url}: HTTP {}", resp.status()));
    }
    let buf = JsFuture::from(resp.array_buffer().map_err(|e| format!("{e:?}"))?)
        .await
        .map_err(|e| format!("reading {url} failed: {e:?}"))?;
    Ok(js_sys::Uint8Array::new(&buf).to_vec())
}

fn analysis_of(shown: &UseStateHandle<Option<Shown>>) -> Option<Rc<Analysis>> {
    (**shown).as_ref().map(|s| s.analysis.clone())
}

/// The value of the `<select>` an event came from.
pub(crate) fn select_value(e: &Event_) -> Option<String> {
    e.target().and_then(|t| t.dyn_into::<HtmlSelectElement>().ok()).map(|s| s.value())
}
type Event_ = web_sys::Event;

#[component]
pub fn App() -> Html {
    let status = use_state(|| Status::LoadingModel);
    let shown = use_state(|| None::<Shown>);
    let reference = use_state(|| None::<Rc<Vec<LabelRow>>>);
    let model = use_state(|| None::<ModelInfo>);
    let demos = use_state(Vec::<Demo>::new);
    let backend_choice = use_state(|| "auto".to_string());
    let backend_note = use_state(String::new);
    // Where file analysis runs (the worker says, `webgpu` or `cpu`), and whether a switch
    // is still being checked.
    let backend_used = use_state(|| ("cpu".to_string(), false));
    let client = use_mut_ref(|| None::<Client>);
    let mic = use_state(|| MicState::Off);
    let live = use_mut_ref(LiveBuf::default);
    // While live: the sub-maps' features as last drawn and when (page clock, ms).
    let live_maps = use_mut_ref(|| (f64::NEG_INFINITY, None::<Rc<Features>>));
    let latency = use_state(|| None::<f64>);
    let vam = use_state(|| VamState::None);
    let operator = use_state(|| false);
    let explorer = use_state(|| false);
    let channels = use_mut_ref(String::new);
    // The name of the file in analysis (the worker's progress messages do not repeat it).
    let current = use_mut_ref(String::new);
    // Whether the model is ready, the input chosen while it loads (a later choice replaces
    // it), and how to run that input (set below on every render, called when it is ready).
    let load = use_mut_ref(|| ModelLoad::Loading);
    let pending = use_mut_ref(|| None::<Pending>);
    let run_pending = use_mut_ref(|| None::<Rc<dyn Fn(Pending)>>);
    // Counts the input choices: a demo clip still being fetched when a later choice is made
    // is dropped instead of replacing that later choice.
    let choices = use_mut_ref(|| 0u64);

    // Start the worker once and load the model into it.
    {
        let (status, shown, model, client) = (status.clone(), shown.clone(), model.clone(), client.clone());
        let current = current.clone();
        let (live, latency, mic, vam) = (live.clone(), latency.clone(), mic.clone(), vam.clone());
        let live_maps = live_maps.clone();
        let (backend_used, backend_note) = (backend_used.clone(), backend_note.clone());
        let (load, pending, run_pending) = (load.clone(), pending.clone(), run_pending.clone());
        use_effect_with((), move |_| {
            let status_err = status.clone();
            let on_msg = move |m: FromWorker| match m {
                FromWorker::Ready(info) => {
                    live.borrow_mut().set_threshold(info.threshold);
                    model.set(Some(info));
                    *load.borrow_mut() = ModelLoad::Ready;
                    let waiting = pending.borrow_mut().take();
                    let run = run_pending.borrow().clone();
                    match (waiting, run) {
                        (Some(p), Some(run)) => run(p),
                        _ => status.set(Status::Idle),
                    }
                }
                FromWorker::Progress { stage, fraction } => {
                    let name = current.borrow().clone();
                    status.set(Status::Running { name, stage, fraction });
                }
                FromWorker::Result { name, analysis, features } => {
                    vam.set(VamState::None);
                    shown.set(Some(Shown { analysis: Rc::new(analysis), features: Rc::new(features) }));
                    status.set(Status::Done { name });
                }
                FromWorker::Live { step, frames, arrived } => {
                    let mut buf = live.borrow_mut();
                    let got_outputs = !step.updates.is_empty();
                    buf.add(&step, &frames);
                    if got_outputs {
                        let now = crate::now_ms();
                        latency.set(Some(now - arrived));
                        let analysis = buf.analysis();
                        // Events, sphere and tracks follow every result (10 a second); the eight
                        // sub-maps (10 s of features) are redrawn at most every
                        // LIVE_MAPS_REFRESH_MS: drawing them per result was most of the page's
                        // main-thread time and delayed the next results (bench/live_profile.mjs).
                        let mut maps = live_maps.borrow_mut();
                        let features = match &maps.1 {
                            Some(f) if now - maps.0 < LIVE_MAPS_REFRESH_MS => f.clone(),
                            _ => {
                                let f = Rc::new(buf.features());
                                *maps = (now, Some(f.clone()));
                                f
                            }
                        };
                        shown.set(Some(Shown { analysis: Rc::new(analysis), features }));
                    }
                }
                FromWorker::Backend { name, note, pending } => {
                    backend_used.set((name, pending));
                    backend_note.set(note);
                }
                FromWorker::Vam { info, map } => vam.set(VamState::Done(Rc::new((info, map)))),
                FromWorker::Error { during, message } if during == "vam" || during == "explaining an event" => {
                    vam.set(VamState::Error(message))
                }
                FromWorker::Error { during, message } => {
                    if during == "live" {
                        mic.set(MicState::Error);
                    }
                    let mut msg =
                        if during == "load" { format!("The model could not be loaded: {message}") } else { message };
                    // While the model loads, a failed load, a crashed or stuck worker all
                    // mean no model: an input waiting for it gets this error.
                    let loading = *load.borrow() == ModelLoad::Loading;
                    if loading && matches!(during.as_str(), "load" | "worker" | "panic" | "loading the model") {
                        *load.borrow_mut() = ModelLoad::Failed(msg.clone());
                        if let Some(p) = pending.borrow_mut().take() {
                            if matches!(p, Pending::Mic) {
                                mic.set(MicState::Off);
                            }
                            msg = sentence_then(&msg, &format!("{}; reload the page to try again.", p.dropped()));
                        }
                    }
                    status.set(Status::Error(msg));
                }
            };
            match Client::spawn(on_msg) {
                Ok(c) => {
                    c.load(&model_url());
                    *client.borrow_mut() = Some(c);
                }
                Err(e) => status_err.set(Status::Error(format!("The analysis worker could not start: {e}"))),
            }
            || ()
        });
    }
    // The demo list.
    {
        let demos = demos.clone();
        use_effect_with((), move |_| {
            wasm_bindgen_futures::spawn_local(async move {
                if let Ok(b) = fetch_bytes(DEMO_INDEX_URL).await {
                    if let Ok(list) = serde_json::from_slice::<Vec<Demo>>(&b) {
                        demos.set(list);
                    }
                }
            });
            || ()
        });
    }

    // `channels`: the ear-channel pick for a multichannel file (`L,R`; empty = stereo).
    // Before the model is ready the input is held (checked when it runs), after a failed
    // load it gets that error.
    let start = {
        let (status, client, current) = (status.clone(), client.clone(), current.clone());
        let (load, pending, mic) = (load.clone(), pending.clone(), mic.clone());
        Rc::new(move |name: String, input: Input, channels: String| {
            let state = load.borrow().clone();
            match state {
                ModelLoad::Loading => {
                    let p = Pending::Analysis { name, input, channels };
                    status.set(Status::Waiting(p.waiting_note()));
                    if matches!(pending.borrow_mut().replace(p), Some(Pending::Mic)) {
                        mic.set(MicState::Off);
                    }
                    return;
                }
                ModelLoad::Failed(why) => {
                    status.set(Status::Error(sentence_then(
                        &why,
                        &format!("{name} cannot be analysed without it; reload the page."),
                    )));
                    return;
                }
                ModelLoad::Ready => {}
            }
            if let Err(e) = channels.parse::<biseld::audio::ChannelPick>() {
                status.set(Status::Error(format!("Ear channels: {e}")));
                return;
            }
            if let Some(c) = client.borrow().as_ref() {
                *current.borrow_mut() = name.clone();
                status.set(Status::Running { name: name.clone(), stage: "decode".into(), fraction: 0.0 });
                c.analyze(&name, input, &channels);
            }
        })
    };

    // Upload and drag-and-drop share this: hand the file to the worker.
    let open_file = {
        let (reference, start, channels, choices) =
            (reference.clone(), start.clone(), channels.clone(), choices.clone());
        Rc::new(move |file: web_sys::File| {
            *choices.borrow_mut() += 1;
            let name = file.name();
            reference.set(None);
            // The worker reads the file itself, in slices (a long recording never sits here).
            start(name, Input::File(file), channels.borrow().clone());
        })
    };

    // The explorer's "let the model localize it": its rendered class sound is analysed as a
    // file, with the direction it was rendered from as the reference.
    let on_localize = {
        let (reference, start, choices) = (reference.clone(), start.clone(), choices.clone());
        Callback::from(move |l: crate::explorer::Localize| {
            *choices.borrow_mut() += 1;
            reference.set(Some(Rc::new(l.labels)));
            start(l.name, Input::Bytes(l.wav), String::new());
        })
    };

    let on_file = {
        let open_file = open_file.clone();
        Callback::from(move |e: Event_| {
            let Some(input) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) else { return };
            if let Some(file) = input.files().and_then(|f| f.get(0)) {
                open_file(file);
            }
        })
    };

    let on_drop = {
        let open_file = open_file.clone();
        Callback::from(move |e: DragEvent| {
            e.prevent_default();
            if let Some(file) = e.data_transfer().and_then(|d| d.files()).and_then(|f| f.get(0)) {
                open_file(file);
            }
        })
    };
    let on_dragover = Callback::from(|e: DragEvent| e.prevent_default());

    let on_demo = {
        let (status, reference, start, demos) = (status.clone(), reference.clone(), start.clone(), demos.clone());
        let choices = choices.clone();
        Callback::from(move |e: Event_| {
            let Some(v) = select_value(&e) else { return };
            let Some(d) = demos.iter().find(|d| d.file == v).cloned() else { return };
            let mine = {
                let mut n = choices.borrow_mut();
                *n += 1;
                *n
            };
            let (status, reference, start, choices) =
                (status.clone(), reference.clone(), start.clone(), choices.clone());
            wasm_bindgen_futures::spawn_local(async move {
                let labels_text = fetch_bytes(&format!("./demo/{}", d.labels)).await;
                let clip = fetch_bytes(&format!("./demo/{}", d.file)).await;
                if *choices.borrow() != mine {
                    return; // a later choice (made while this clip was fetched) stands
                }
                let rows = labels_text.ok().and_then(|b| labels::parse(&String::from_utf8_lossy(&b)).ok());
                reference.set(rows.map(Rc::new));
                match clip {
                    Ok(b) => start(d.file.clone(), Input::Bytes(b), String::new()), // demo clips are stereo
                    Err(e) => status.set(Status::Error(format!("the demo clip could not be loaded: {e}"))),
                }
            });
        })
    };

    let on_backend = {
        let (choice, client) = (backend_choice.clone(), client.clone());
        Callback::from(move |e: Event_| {
            let Some(v) = select_value(&e) else { return };
            if let Some(c) = client.borrow().as_ref() {
                c.backend(&v);
            }
            choice.set(v);
        })
    };

    // The running microphone (stopped by the next click).
    let stop = use_mut_ref(|| None::<crate::live_view::MicHandle>);
    // Opens the microphone and starts live analysis (the model is ready).
    let start_mic: Rc<dyn Fn()> = {
        let (mic, client, live, status, reference, latency) =
            (mic.clone(), client.clone(), live.clone(), status.clone(), reference.clone(), latency.clone());
        let (live_maps, stop) = (live_maps.clone(), stop.clone());
        Rc::new(move || {
            mic.set(MicState::Starting);
            reference.set(None);
            latency.set(None);
            let t = live.borrow().threshold();
            *live.borrow_mut() = LiveBuf::default();
            *live_maps.borrow_mut() = (f64::NEG_INFINITY, None);
            live.borrow_mut().set_threshold(t);
            let (mic, client, status, stop) = (mic.clone(), client.clone(), status.clone(), stop.clone());
            wasm_bindgen_futures::spawn_local(async move {
                let c2 = client.clone();
                let on_chunk = move |l: js_sys::Float32Array, r: js_sys::Float32Array, t: f64| {
                    if let Some(c) = c2.borrow().as_ref() {
                        c.live_chunk(l, r, t);
                    }
                };
                let (mic2, status2) = (mic.clone(), status.clone());
                let on_error = move |m: String| {
                    mic2.set(MicState::Error);
                    status2.set(Status::Error(format!("Microphone: {m}")));
                };
                match crate::live_view::start(on_chunk, on_error).await {
                    Ok(h) => {
                        if let Some(c) = client.borrow().as_ref() {
                            c.live_start(h.rate);
                        }
                        status.set(Status::Running {
                            name: format!("live input ({})", h.label),
                            stage: "listening".into(),
                            fraction: 0.0,
                        });
                        *stop.borrow_mut() = Some(h);
                        mic.set(MicState::On);
                    }
                    Err(e) => {
                        mic.set(MicState::Error);
                        status.set(Status::Error(format!("Microphone: {e}")));
                    }
                }
            });
        })
    };

    let on_mic = {
        let (mic, client, status, stop, start_mic) =
            (mic.clone(), client.clone(), status.clone(), stop.clone(), start_mic.clone());
        let (load, pending, choices) = (load.clone(), pending.clone(), choices.clone());
        Callback::from(move |_: MouseEvent| {
            if let Some(h) = stop.borrow_mut().take() {
                h.stop();
                if let Some(c) = client.borrow().as_ref() {
                    c.live_stop();
                }
                mic.set(MicState::Off);
                status.set(Status::Idle);
                return;
            }
            if *mic == MicState::Starting {
                return;
            }
            let state = load.borrow().clone();
            match state {
                ModelLoad::Ready => {
                    *choices.borrow_mut() += 1;
                    start_mic();
                }
                // While the model loads, the microphone waits for it; a second click
                // cancels that.
                ModelLoad::Loading if matches!(*pending.borrow(), Some(Pending::Mic)) => {
                    *pending.borrow_mut() = None;
                    mic.set(MicState::Off);
                    status.set(Status::LoadingModel);
                }
                ModelLoad::Loading => {
                    *choices.borrow_mut() += 1;
                    status.set(Status::Waiting(Pending::Mic.waiting_note()));
                    *pending.borrow_mut() = Some(Pending::Mic);
                    mic.set(MicState::Waiting);
                }
                ModelLoad::Failed(why) => status.set(Status::Error(sentence_then(
                    &why,
                    "The live microphone cannot run without it; reload the page.",
                ))),
            }
        })
    };

    // What runs an input that waited for the model (called by the worker's `ready`).
    {
        let (start, start_mic) = (start.clone(), start_mic.clone());
        *run_pending.borrow_mut() = Some(Rc::new(move |p: Pending| match p {
            Pending::Analysis { name, input, channels } => start(name, input, channels),
            Pending::Mic => start_mic(),
        }));
    }

    // While the model loads the inputs stay usable: a choice then waits for the model.
    let busy = matches!(*status, Status::Running { .. }) || *mic == MicState::On;
    // VAM explains a file's analysis (the worker keeps that file's features), not live input.
    let on_explain = {
        let (vam, client) = (vam.clone(), client.clone());
        Callback::from(move |(class, start, end): (usize, usize, usize)| {
            if matches!(*vam, VamState::Running { .. }) {
                return;
            }
            if let Some(c) = client.borrow().as_ref() {
                vam.set(VamState::Running { class, start, end });
                c.vam(class, start, end);
            }
        })
    };
    let can_explain = matches!(*status, Status::Done { .. }) && *mic == MicState::Off;
    let set_operator = |on: bool| {
        let operator = operator.clone();
        Callback::from(move |_: MouseEvent| operator.set(on))
    };
    if *operator {
        // Only the live input feeds this view; a file's analysis is not shown in it.
        let live_analysis = if *mic == MicState::On { analysis_of(&shown) } else { None };
        return html! {
            <main class="operator-page">
                <Operator analysis={live_analysis} mic={*mic} on_mic={on_mic.clone()} on_close={set_operator(false)}
                    worker_bytes={live.borrow().worker_bytes()} />
                if let Status::Error(e) = &*status {
                    <p class="error" role="alert" data-testid="error">{e.clone()}</p>
                }
            </main>
        };
    }
    let msg = match &*status {
        Status::LoadingModel => "Loading the model …".to_string(),
        Status::Waiting(note) => note.clone(),
        Status::Idle => "Choose a binaural (two-channel) recording — WAV, FLAC or OGG — or a demo clip.".to_string(),
        Status::Running { name, stage, fraction } => {
            format!("Analysing {name}: {stage} {:.0} %", 100.0 * fraction.clamp(0.0, 1.0))
        }
        Status::Done { name } => match &*shown {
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
    };
    let timing = match (&*status, &*shown) {
        (Status::Done { .. }, Some(s)) if s.analysis.duration_s > 0.0 => {
            format!("{:.2}", s.analysis.timings.total_ms() / s.analysis.duration_s)
        }
        _ => String::new(),
    };
    // Where the shown analysis's network ran (`webgpu` or `cpu`).
    let ran_on = (*shown).as_ref().map(|s| s.analysis.backend.clone()).unwrap_or_default();
    let feats = (*shown).as_ref().map(|s| s.features.clone());
    let analysis = analysis_of(&shown);
    let reference_rows = (*reference).clone();
    html! {
        <main ondrop={on_drop} ondragover={on_dragover}>
            <header>
                <h1>{"BiSELD web"}</h1>
                <p class="tagline">{"Binaural sound event localization and detection: which of 12 sounds happen, when, and from where — front/back and up/down included — from two ears' worth of audio. Everything runs in this page; audio never leaves it."}</p>
            </header>
            <section class="controls" aria-label="input">
                <label for="upload">{"Recording: "}</label>
                <input id="upload" type="file" data-testid="upload" accept=".wav,.flac,.ogg,audio/*" onchange={on_file} disabled={busy} />
                <label for="channels" title={CHANNELS_HELP}>{"ear channels "}</label>
                <input id="channels" data-testid="channels" type="text" size="5" placeholder="L,R" title={CHANNELS_HELP}
                    aria-label="ear channels of a multichannel file, L,R 0-based" oninput={
                        let channels = channels.clone();
                        Callback::from(move |e: InputEvent| {
                            if let Some(i) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) {
                                *channels.borrow_mut() = i.value();
                            }
                        })
                    } />
                <label for="demo">{"Demo clip: "}</label>
                <select id="demo" data-testid="demo" onchange={on_demo} disabled={busy}>
                    <option value="" selected=true>{"— choose —"}</option>
                    { for demos.iter().map(|d| html! { <option value={d.file.clone()}>{d.title.clone()}</option> }) }
                </select>
                <button data-testid="mic" data-state={mic.state()} onclick={on_mic}
                    disabled={*mic != MicState::On && busy}
                    aria-pressed={matches!(*mic, MicState::On | MicState::Waiting).to_string()}>
                    {match *mic {
                        MicState::On => "Stop microphone",
                        MicState::Starting => "Starting microphone …",
                        MicState::Waiting => "Microphone waits for the model (click to cancel)",
                        _ => "Live microphone",
                    }}
                </button>
                <label for="backend-select">{"Backend: "}</label>
                <select id="backend-select" data-testid="backend-select" onchange={on_backend}>
                    <option value="auto" selected={*backend_choice == "auto"}>{"auto"}</option>
                    <option value="webgpu" selected={*backend_choice == "webgpu"}>{"webgpu"}</option>
                    <option value="cpu" selected={*backend_choice == "cpu"}>{"cpu"}</option>
                </select>
                <span>{"running on "}<b data-testid="backend" data-pending={backend_used.1.to_string()}>{backend_used.0.clone()}</b></span>
                <button data-testid="operator-open" onclick={set_operator(true)}>{"Operator view"}</button>
                <button data-testid="explorer-open" aria-pressed={explorer.to_string()} onclick={
                    let explorer = explorer.clone();
                    Callback::from(move |_: MouseEvent| explorer.set(!*explorer))
                }>{"HRTF cue explorer"}</button>
            </section>
            if *explorer { <crate::explorer::Explorer on_localize={on_localize} /> }
            if !backend_note.is_empty() { <p class="note" role="status" data-testid="backend-note">{(*backend_note).clone()}</p> }
            <p data-testid="analysis-status" data-state={status.state()} aria-live="polite">{msg}</p>
            if let Status::Running { fraction, .. } = &*status {
                <progress max="1" value={fraction.to_string()} aria-label="analysis progress"></progress>
            }
            <p data-testid="timing" data-ms-per-second={timing.clone()} data-backend={ran_on.clone()}>
                if !timing.is_empty() { {format!("{timing} ms of processing per second of audio (network on {ran_on})")} }
            </p>
            if *mic == MicState::On {
                <p class="live" data-testid="live-latency" data-ms={latency.map_or(String::new(), |l| format!("{l:.1}"))}>
                    {match *latency {
                        Some(l) => format!("live: newest 100 ms every 100 ms from a 2-s window; {l:.0} ms from a block's arrival to its result, plus 60 ms of BTFF look-ahead"),
                        None => "live: waiting for the first 100 ms of results …".to_string(),
                    }}
                </p>
            }
            if let Status::Error(e) = &*status {
                <p class="error" role="alert" data-testid="error">{e.clone()}</p>
            }
            if let Some(m) = &*model {
                <p class="note" data-testid="model-quality">{m.quality_note()}</p>
            }
            <section class="results">
                <Sphere events={analysis.clone()} />
                <EventList analysis={analysis.clone()} reference={reference_rows.clone()}
                    on_explain={can_explain.then(|| on_explain.clone())} />
            </section>
            if can_explain || !matches!(*vam, VamState::None) {
                <VamPanel vam={(*vam).clone()} feats={feats.clone()} />
            }
            <Timeline analysis={analysis.clone()} reference={reference_rows.clone()} />
            <h2>{"BTFF: the eight feature maps"}</h2>
            <section class="maps">
                { for (0..btff::N_CHANNELS).map(|c| html! { <SubMap channel={c} feats={feats.clone()} /> }) }
            </section>
            <About model={(*model).clone()} />
        </main>
    }
}

#[derive(Debug, Properties, PartialEq)]
pub struct AnalysisProps {
    pub analysis: Option<Rc<Analysis>>,
    #[prop_or_default]
    pub reference: Option<Rc<Vec<LabelRow>>>,
    /// "explain" on an event: (class, first output frame, end frame) for the VAM.
    #[prop_or_default]
    pub on_explain: Option<Callback<(usize, usize, usize)>>,
}

#[derive(Debug, Properties, PartialEq)]
pub struct SphereProps {
    pub events: Option<Rc<Analysis>>,
}

/// The rotatable DOA sphere: drag with the pointer or use the arrow keys; a time slider
/// shows the events active at that moment with a one-second trail.
#[component]
pub fn Sphere(props: &SphereProps) -> Html {
    let canvas = use_node_ref();
    let cam = use_state(Camera::default);
    let time = use_state(|| None::<f64>);
    let cones = use_state(|| false);
    let drag = use_mut_ref(|| None::<(i32, i32)>);
    {
        let (canvas, cam, time, cones) = (canvas.clone(), *cam, *time, *cones);
        let a = props.events.clone();
        use_effect_with((a, cam.yaw.to_bits(), cam.pitch.to_bits(), time.map(f64::to_bits), cones), move |(a, ..)| {
            if let Some((el, ctx)) = ctx2d(&canvas) {
                let events: &[Event] = a.as_ref().map_or(&[], |a| &a.events);
                views::draw_sphere(&ctx, f64::from(el.width()), f64::from(el.height()), &cam, events, time, cones);
            }
        });
    }
    let on_cones = {
        let cones = cones.clone();
        Callback::from(move |e: Event_| {
            let Some(input) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) else { return };
            cones.set(input.checked());
        })
    };
    let on_down = {
        let drag = drag.clone();
        Callback::from(move |e: PointerEvent| *drag.borrow_mut() = Some((e.client_x(), e.client_y())))
    };
    let on_up = {
        let drag = drag.clone();
        Callback::from(move |_: PointerEvent| *drag.borrow_mut() = None)
    };
    let on_move = {
        let (drag, cam) = (drag.clone(), cam.clone());
        Callback::from(move |e: PointerEvent| {
            let mut d = drag.borrow_mut();
            if let Some((x, y)) = *d {
                let mut c = *cam;
                c.turn(f64::from(e.client_x() - x) * 0.5, f64::from(e.client_y() - y) * 0.5);
                cam.set(c);
                *d = Some((e.client_x(), e.client_y()));
            }
        })
    };
    let on_key = {
        let cam = cam.clone();
        Callback::from(move |e: KeyboardEvent| {
            let (dy, dp) = match e.key().as_str() {
                "ArrowLeft" => (-10.0, 0.0),
                "ArrowRight" => (10.0, 0.0),
                "ArrowUp" => (0.0, -10.0),
                "ArrowDown" => (0.0, 10.0),
                _ => return,
            };
            e.prevent_default();
            let mut c = *cam;
            c.turn(dy, dp);
            cam.set(c);
        })
    };
    let duration = props.events.as_ref().map_or(0.0, |a| a.duration_s);
    let on_time = {
        let time = time.clone();
        Callback::from(move |e: InputEvent| {
            let Some(input) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) else { return };
            let v: f64 = input.value().parse().unwrap_or(-1.0);
            time.set(if v < 0.0 { None } else { Some(v) });
        })
    };
    html! {
        <figure class="sphere">
            <figcaption>{"Directions (drag or arrow keys to turn; front = nose)"}</figcaption>
            <canvas ref={canvas} data-testid="doa-sphere" width="420" height="420" tabindex="0" role="img"
                aria-label="3-D sphere of the detected events' directions around the listener's head"
                onpointerdown={on_down} onpointerup={on_up.clone()} onpointerleave={on_up} onpointermove={on_move} onkeydown={on_key}></canvas>
            <label class="slider">{"time: "}
                <input type="range" min="-0.1" max={format!("{duration:.1}")} step="0.1" value={time.map_or("-0.1".to_string(), |t| format!("{t:.1}"))}
                    oninput={on_time} aria-label="time shown on the sphere (leftmost: all events)" />
                {time.map_or("all events".to_string(), |t| format!("{t:.1} s"))}
            </label>
            <label class="cones" title="A ring through each marker: every direction at the same angle from the ear axis, which a spherical head would give the same interaural time and level difference (a real head nearly so). Where on its ring a sound is, front or back, up or down, the pinna's spectral cues tell.">
                <input type="checkbox" data-testid="cones" checked={*cones} onchange={on_cones} />
                {" cones of confusion (about the same ITD and ILD; front/back and up/down are told mostly by the pinna)"}
            </label>
        </figure>
    }
}

fn ctx2d(canvas: &NodeRef) -> Option<(HtmlCanvasElement, CanvasRenderingContext2d)> {
    let el = canvas.cast::<HtmlCanvasElement>()?;
    let ctx = el.get_context("2d").ok()??.dyn_into::<CanvasRenderingContext2d>().ok()?;
    Some((el, ctx))
}

/// The list of detected events (the test hooks of issue 5 live here).
#[component]
pub fn EventList(props: &AnalysisProps) -> Html {
    let Some(a) = &props.analysis else {
        return html! { <div class="events"><h2>{"Events"}</h2><p class="muted">{"No analysis yet."}</p></div> };
    };
    html! {
        <div class="events">
            <h2>{format!("Events ({})", a.events.len())}</h2>
            if a.events.is_empty() { <p class="muted">{"No event passed the activity threshold."}</p> }
            <table>
                <thead><tr><th>{"class"}</th><th>{"start"}</th><th>{"end"}</th><th>{"azimuth"}</th><th>{"elevation"}</th><th>{"activity"}</th>
                    if props.on_explain.is_some() { <th>{"VAM"}</th> }</tr></thead>
                <tbody>
                { for a.events.iter().map(|e| {
                    let c = usize::from(e.class).min(11);
                    let (s, end) = e.span_s();
                    html! {
                        <tr data-testid="event" data-class={c.to_string()} data-label={biseld::CLASS_NAMES[c]}
                            data-start={format!("{s:.1}")} data-end={format!("{end:.1}")}
                            data-azimuth={format!("{:.1}", e.direction.azimuth)} data-elevation={format!("{:.1}", e.direction.elevation)}>
                            <td><span class={format!("swatch c{}", c)}></span>{format!("{} ({})", biseld::CLASS_NAMES[c], CLASS_SHORT[c])}</td>
                            <td>{format!("{s:.1} s")}</td><td>{format!("{end:.1} s")}</td>
                            <td>{format!("{:.0}°", e.direction.azimuth)}</td><td>{format!("{:.0}°", e.direction.elevation)}</td>
                            <td>{format!("{:.2}", e.confidence)}</td>
                            if let Some(cb) = &props.on_explain {
                                <td><button data-testid="explain" onclick={
                                    let (cb, span) = (cb.clone(), (c, e.start as usize, e.end as usize));
                                    Callback::from(move |_: MouseEvent| cb.emit(span))
                                } aria-label={format!("explain {} at {s:.1} s", biseld::CLASS_NAMES[c])}>{"explain"}</button></td>
                            }
                        </tr>
                    }
                }) }
                </tbody>
            </table>
            if props.reference.is_some() { <p class="muted">{"Reference labels (of the demo clip, or the explorer's rendered direction) are drawn in grey on the timeline and tracks."}</p> }
        </div>
    }
}

/// The event timeline and the azimuth/elevation tracks (thesis Fig. 6.7).
#[component]
pub fn Timeline(props: &AnalysisProps) -> Html {
    let (tl, az, el) = (use_node_ref(), use_node_ref(), use_node_ref());
    {
        let (tl, az, el) = (tl.clone(), az.clone(), el.clone());
        use_effect_with((props.analysis.clone(), props.reference.clone()), move |(a, r)| {
            let events: &[Event] = a.as_ref().map_or(&[], |a| &a.events);
            let dur = a.as_ref().map_or(0.0, |a| a.duration_s);
            let rows = r.as_ref().map(|r| r.as_slice());
            if let Some((c, ctx)) = ctx2d(&tl) {
                views::draw_timeline(&ctx, f64::from(c.width()), f64::from(c.height()), dur, events, rows);
            }
            if let Some((c, ctx)) = ctx2d(&az) {
                views::draw_track(&ctx, f64::from(c.width()), f64::from(c.height()), dur, events, rows, false);
            }
            if let Some((c, ctx)) = ctx2d(&el) {
                views::draw_track(&ctx, f64::from(c.width()), f64::from(c.height()), dur, events, rows, true);
            }
        });
    }
    html! {
        <section class="timeline">
            <h2>{"Timeline and direction tracks"}</h2>
            <canvas ref={tl} data-testid="timeline" width="1200" height="232" role="img" aria-label="event timeline per class: reference grey above, detections coloured below"></canvas>
            <canvas ref={az} data-testid="azimuth-track" width="1200" height="160" role="img" aria-label="azimuth over time"></canvas>
            <canvas ref={el} data-testid="elevation-track" width="1200" height="130" role="img" aria-label="elevation over time"></canvas>
        </section>
    }
}

#[derive(Debug, Properties, PartialEq)]
pub struct AboutProps {
    pub model: Option<ModelInfo>,
}

/// Licences and attribution of what the page bundles, and the model in use.
#[component]
pub fn About(props: &AboutProps) -> Html {
    html! {
        <details class="about">
            <summary>{"About, licences and attribution"}</summary>
            <p>{"BiSELD web follows the 2024 KAIST thesis on binaural sound event localization and detection (BTFF features and the Trinity BiSELDnet). Code: MIT OR Apache-2.0."}</p>
            if let Some(m) = &props.model {
                <p>{format!("Model: {} — {} parameters, trained in this project (see models/README.md for the data, command and scores).", m.name, m.parameters)}</p>
            }
            <p>{"HRTF: MIT KEMAR (normal pinna), Gardner & Martin, MIT Media Lab, 1994 — free, no restrictions, cite the authors (from Debian's libmysofa1)."}</p>
            <p>{"Demo clips: binaural renders of sounds from Debian packages under free licences (CC-BY-SA-3.0, GPL-2+, CC0, …); every source with its package, version, licence and authors is listed in "}<a href="./ATTRIBUTION.md">{"ATTRIBUTION.md"}</a>{"."}</p>
        </details>
    }
}

#[derive(Debug, Properties, PartialEq)]
pub struct SubMapProps {
    pub channel: usize,
    pub feats: Option<Rc<Features>>,
}

/// One BTFF sub-map: a canvas heatmap with its frequency range, time span and colour scale.
#[component]
pub fn SubMap(props: &SubMapProps) -> Html {
    let canvas = use_node_ref();
    let c = props.channel;
    let range = props.feats.as_ref().map(|f| viz::color_range(f.channel(c), BtffConfig::channel_is_signed(c)));
    {
        let canvas = canvas.clone();
        let feats = props.feats.clone();
        use_effect_with((feats, c, range), move |(feats, c, range)| {
            if let (Some(f), Some(range), Some(el)) = (feats, range, canvas.cast::<HtmlCanvasElement>()) {
                draw(&el, f, *c, *range);
            }
        });
    }
    let cfg = BtffConfig::default();
    let (lo, hi) = cfg.channel_range_hz(c);
    let name = btff::CHANNELS[c];
    let dur = props.feats.as_ref().map_or(0.0, |f| f.frames() as f64 * 0.02);
    html! {
        <figure class="submap">
            <figcaption>{format!("{name} — {:.0}–{:.0} Hz, {}", lo, hi, BtffConfig::channel_unit(c))}</figcaption>
            <canvas ref={canvas} data-testid={format!("btff-{name}")} width="600" height={N_BANDS.to_string()}
                role="img" aria-label={format!("{name} heatmap")}></canvas>
            <div class="axis">{format!("0 s … {dur:.2} s (frequency up)")}
                if let Some((a, b)) = range {
                    <span class="scale"><span>{format!("{a:.2}")}</span><span class="bar"></span><span>{format!("{b:.2}")}</span></span>
                }
            </div>
        </figure>
    }
}

fn draw(el: &HtmlCanvasElement, f: &Features, c: usize, range: (f32, f32)) {
    let w = (f.frames().clamp(1, 1200)) as u32;
    let h = N_BANDS as u32;
    el.set_width(w);
    el.set_height(h);
    let values = f.channel(c);
    let rgba = viz::heatmap_rgba(values, f.frames(), N_BANDS, w as usize, h as usize, range);
    let Ok(Some(ctx)) = el.get_context("2d") else { return };
    let Ok(ctx) = ctx.dyn_into::<CanvasRenderingContext2d>() else { return };
    if let Ok(img) = ImageData::new_with_u8_clamped_array_and_sh(Clamped(&rgba), w, h) {
        let _ = ctx.put_image_data(&img, 0.0, 0.0);
    }
}

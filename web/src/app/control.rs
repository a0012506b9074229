//! The app's side effects: the analysis worker ([`Client`]), the microphone, the demo
//! clips, and the input chosen while the model loads (docs/APP.md "Inputs"). [`Control`] turns the
//! worker's messages and the user's choices into requests to the worker and
//! [`Action`]s on what the page shows ([`crate::app::state`]); what the page does not draw
//! (the live buffers, the waiting input, the model's load) it keeps itself.

use std::cell::{OnceCell, RefCell};
use std::collections::VecDeque;
use std::rc::Rc;

use biseld::data::labels;
use biseld::features::btff::Features;
use wasm_bindgen_futures::spawn_local;
use yew::functional::UseReducerDispatcher;

use crate::app::state::{Action, Demo, Shown, Status, View};
use crate::backend::Backend;
use crate::client::Client;
use crate::components::vam_view::VamState;
use crate::engine::{LiveStep, ModelInfo};
use crate::fetch_bytes;
use crate::live_view::{LiveBuf, MicHandle, MicState};
use crate::protocol::{FromWorker, Input, Stage};
use crate::remote::{self, Chunk, Latency, LinkState, RemoteLink, RemoteStatus};

/// Where the app finds its model and demo clips (copied into the site by trunk).
/// The page loads the float16 copy of the shipped model (`biseld half`: half the download,
/// the same scores; models/README.md).
pub const MODEL_URL: &str = "./models/biseld.f16.biseld";
pub const DEMO_INDEX_URL: &str = "./demo/index.json";

/// Least time between two redraws of the live sub-maps (ms).
const LIVE_MAPS_REFRESH_MS: f64 = 500.0;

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

/// How many CPU workers share a file's network: `?workers=N` (1 to 16; 1 is the analysis
/// worker alone), else `None` (one per core, at most four).
fn cpu_workers() -> Option<usize> {
    let search = web_sys::window().and_then(|w| w.location().search().ok()).unwrap_or_default();
    let param = web_sys::UrlSearchParams::new_with_str(&search).ok().and_then(|p| p.get("workers"));
    param.and_then(|p| p.parse::<usize>().ok()).filter(|n| (1..=16).contains(n))
}

/// `first` as a sentence (a full stop added when it has none), then `more`.
fn sentence_then(first: &str, more: &str) -> String {
    let stop = if first.trim_end().ends_with(['.', '!', '?']) { "" } else { "." };
    format!("{}{stop} {more}", first.trim_end())
}

/// Where the worker's model stands, as the page last heard.
#[derive(Clone, Debug, Default, PartialEq)]
enum ModelLoad {
    #[default]
    Loading,
    Ready,
    /// The message shown when it failed.
    Failed(String),
}

/// An input chosen while the model loads (docs/APP.md "Inputs"). The page holds it rather than the
/// worker: the page says what waits, a later choice replaces it, and the microphone is the
/// page's to open. It runs as soon as the worker says the model is ready; if the model
/// fails to load, it is dropped with that error.
#[derive(Debug)]
enum Pending {
    /// A file, a demo clip or the explorer's render: what [`Control::start`] is given.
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

/// The sub-maps' features as last drawn while live, and when (page clock, ms).
#[derive(Debug)]
struct LiveMaps {
    at: f64,
    features: Option<Rc<Features>>,
}

impl Default for LiveMaps {
    fn default() -> Self {
        Self { at: f64::NEG_INFINITY, features: None }
    }
}

/// Blocks of a remote head remembered for the end-to-end latency.
const REMOTE_SENT_KEPT: usize = 512;
/// Results the latency percentiles are taken over.
const LATENCY_KEPT: usize = 200;
/// The least time between two remote-status redraws, ms.
const REMOTE_STATUS_EVERY_MS: f64 = 250.0;

/// The live session's side of a remote head: the stream's rate and timeline, and what the
/// end-to-end latency needs.
#[derive(Debug, Default)]
struct RemoteLive {
    rate: u32,
    /// Samples handed to the worker since the live session (re)started.
    fed: u64,
    /// (arrival on the page clock, the sender's clock at the block's last sample), ms.
    sent: VecDeque<(f64, f64)>,
    /// End-to-end latencies of recent results, ms.
    latencies: VecDeque<f64>,
    status: Option<RemoteStatus>,
    /// (seconds into the live timeline, the sender's clock there in ms).
    anchor: Option<(f64, f64)>,
    /// Whether the view was told the input is on.
    announced: bool,
    shown_at: f64,
}

impl RemoteLive {
    fn latency(&self) -> Latency {
        let v: Vec<f64> = self.latencies.iter().copied().collect();
        let (p50, p95) = remote::percentiles(&v);
        Latency { last: v.last().copied().unwrap_or(0.0), p50, p95, n: v.len() }
    }
}

/// What the page keeps and does not draw.
#[derive(Debug, Default)]
struct Session {
    live: LiveBuf,
    live_maps: LiveMaps,
    /// The ear-channel field (`L,R`; empty = stereo), read when a file is chosen.
    channels: String,
    /// The name of the file in analysis (the worker's progress messages do not repeat it).
    current: String,
    load: ModelLoad,
    /// The input chosen while the model loads (a later choice replaces it).
    pending: Option<Pending>,
    /// Counts the input choices: a demo clip still being fetched when a later choice is
    /// made is dropped instead of replacing that later choice.
    choices: u64,
    /// The running microphone (stopped by the next click).
    mic: Option<MicHandle>,
    /// The remote head's link (stopped by the next click).
    remote: Option<RemoteLink>,
    remote_live: RemoteLive,
}

impl Session {
    /// A new live session: empty live buffers, the model's threshold kept.
    fn reset_live(&mut self) {
        let t = self.live.threshold();
        self.live = LiveBuf::default();
        self.live_maps = LiveMaps::default();
        self.live.set_threshold(t);
    }
}

/// The app's controller: cheap to clone, shared by every callback. No borrow of the
/// session is held across a dispatch or a call to the worker's client.
#[derive(Clone)]
pub struct Control {
    view: UseReducerDispatcher<View>,
    client: Rc<OnceCell<Client>>,
    session: Rc<RefCell<Session>>,
}

impl Control {
    pub fn new(view: UseReducerDispatcher<View>) -> Self {
        Self { view, client: Rc::default(), session: Rc::default() }
    }

    fn show(&self, action: Action) {
        self.view.dispatch(action);
    }

    fn status(&self, status: Status) {
        self.show(Action::Status(status));
    }

    /// Starts the worker and loads the model into it; fetches the demo list (once).
    pub fn mount(&self) {
        self.remembered_url();
        let me = self.clone();
        match Client::spawn(move |m| me.on_message(m)) {
            Ok(c) => {
                c.load(&model_url(), cpu_workers());
                let _ = self.client.set(c);
            }
            Err(e) => self.status(Status::Error(format!("The analysis worker could not start: {e}"))),
        }
        let me = self.clone();
        spawn_local(async move {
            if let Ok(b) = fetch_bytes(DEMO_INDEX_URL).await {
                if let Ok(list) = serde_json::from_slice::<Vec<Demo>>(&b) {
                    me.show(Action::Demos(list));
                }
            }
        });
    }

    /// The worker's wasm memory as last reported, bytes (the operator view shows it).
    pub fn worker_bytes(&self) -> f64 {
        self.session.borrow().live.worker_bytes()
    }

    fn on_message(&self, m: FromWorker) {
        match m {
            FromWorker::Ready { info, .. } => self.ready(info),
            FromWorker::Progress { stage, fraction } => {
                let name = self.session.borrow().current.clone();
                self.status(Status::Running { name, stage, fraction });
            }
            FromWorker::Result { name, analysis, features } => {
                let shown = Shown { analysis: Rc::new(analysis), features: Rc::new(features) };
                self.show(Action::Analysed { name, shown });
            }
            FromWorker::Live { step, arrived, frames } => self.live_result(&step, &frames, arrived),
            FromWorker::Backend { name, note, pending } => self.show(Action::Backend { used: name, note, pending }),
            FromWorker::Vam { info, map } => self.show(Action::Vam(VamState::Done(Rc::new((info, map))))),
            FromWorker::Error { during: Stage::Vam, message } => self.show(Action::Vam(VamState::Error(message))),
            FromWorker::Error { during, message } => self.failed(during, message),
        }
    }

    /// The model is ready: the input that waited for it runs.
    fn ready(&self, info: ModelInfo) {
        let waiting = {
            let mut s = self.session.borrow_mut();
            s.live.set_threshold(info.threshold);
            s.load = ModelLoad::Ready;
            s.pending.take()
        };
        self.show(Action::Model(Rc::new(info)));
        match waiting {
            Some(Pending::Analysis { name, input, channels }) => self.start(name, input, channels),
            Some(Pending::Mic) => self.start_mic(),
            None => self.status(Status::Idle),
        }
    }

    /// Events, sphere and tracks follow every live result (10 a second); the eight sub-maps
    /// (10 s of features) are redrawn at most every [`LIVE_MAPS_REFRESH_MS`]: drawing them
    /// per result was most of the page's main-thread time and delayed the next results
    /// (bench/live_profile.mjs).
    fn live_result(&self, step: &LiveStep, frames: &[f32], arrived: f64) {
        let (shown, latency) = {
            let mut guard = self.session.borrow_mut();
            let s = &mut *guard;
            s.live.add(step, frames);
            if step.updates.is_empty() {
                return;
            }
            let now = crate::now_ms();
            let analysis = s.live.analysis();
            let features = match &s.live_maps.features {
                Some(f) if now - s.live_maps.at < LIVE_MAPS_REFRESH_MS => f.clone(),
                _ => {
                    let f = Rc::new(s.live.features());
                    s.live_maps = LiveMaps { at: now, features: Some(f.clone()) };
                    f
                }
            };
            (Shown { analysis: Rc::new(analysis), features }, now - arrived)
        };
        self.show(Action::Live { shown, latency });
        self.remote_latency(arrived);
    }

    /// A live result of a remote head's block that arrived at `arrived`: its end-to-end
    /// latency (the sender's capture of its last sample to now, on the sender's clock).
    fn remote_latency(&self, arrived: f64) {
        let status = {
            let mut guard = self.session.borrow_mut();
            let s = &mut *guard;
            let Some(link) = &s.remote else { return };
            let r = &mut s.remote_live;
            let Some(&(_, captured)) = r.sent.iter().rev().find(|(t, _)| *t == arrived) else { return };
            r.latencies.push_back(js_sys::Date::now() + link.offset_ms() - captured);
            while r.latencies.len() > LATENCY_KEPT {
                r.latencies.pop_front();
            }
            let now = crate::now_ms();
            if now - r.shown_at < REMOTE_STATUS_EVERY_MS {
                return;
            }
            r.shown_at = now;
            let latency = r.latency();
            r.status.as_mut().map(|st| {
                st.latency = latency;
                (st.clone(), r.anchor)
            })
        };
        if let Some((st, anchor)) = status {
            self.show(Action::Anchor(anchor));
            self.show(Action::Remote(Some(Rc::new(st))));
        }
    }

    /// An error of the worker (not a VAM's): shown in the error line. While the model
    /// loads, a failed load, a crashed or stuck worker all mean no model: an input waiting
    /// for it is dropped with this error.
    fn failed(&self, during: Stage, message: String) {
        if during == Stage::Live {
            self.show(Action::Mic(MicState::Error));
        }
        let mut msg = if during == Stage::Load { format!("The model could not be loaded: {message}") } else { message };
        let dropped = {
            let mut s = self.session.borrow_mut();
            if s.load == ModelLoad::Loading && matches!(during, Stage::Load | Stage::Worker) {
                s.load = ModelLoad::Failed(msg.clone());
                s.pending.take()
            } else {
                None
            }
        };
        if let Some(p) = dropped {
            if matches!(p, Pending::Mic) {
                self.show(Action::Mic(MicState::Off));
            }
            msg = sentence_then(&msg, &format!("{}; reload the page to try again.", p.dropped()));
        }
        self.status(Status::Error(msg));
    }

    /// Analyses an input; `channels` is the ear-channel pick for a multichannel file (`L,R`;
    /// empty = stereo). Before the model is ready the input is held (checked when it runs),
    /// after a failed load it gets that error.
    fn start(&self, name: String, input: Input, channels: String) {
        let load = self.session.borrow().load.clone();
        match load {
            ModelLoad::Loading => {
                let p = Pending::Analysis { name, input, channels };
                self.status(Status::Waiting(p.waiting_note()));
                let replaced = self.session.borrow_mut().pending.replace(p);
                if matches!(replaced, Some(Pending::Mic)) {
                    self.show(Action::Mic(MicState::Off));
                }
                return;
            }
            ModelLoad::Failed(why) => {
                let more = format!("{name} cannot be analysed without it; reload the page.");
                return self.status(Status::Error(sentence_then(&why, &more)));
            }
            ModelLoad::Ready => {}
        }
        if let Err(e) = channels.parse::<biseld::dsp::audio::ChannelPick>() {
            return self.status(Status::Error(format!("Ear channels: {e}")));
        }
        if let Some(c) = self.client.get() {
            self.session.borrow_mut().current = name.clone();
            self.status(Status::Running { name: name.clone(), stage: "decode".into(), fraction: 0.0 });
            c.analyze(&name, input, &channels);
        }
    }

    /// A new input choice: returns its number.
    fn choose(&self) -> u64 {
        let mut s = self.session.borrow_mut();
        s.choices += 1;
        s.choices
    }

    /// The ear-channel field changed.
    pub fn set_channels(&self, text: String) {
        self.session.borrow_mut().channels = text;
    }

    /// An uploaded or dropped file: handed to the worker unread (it reads it in slices, so
    /// a long recording never sits in the page).
    pub fn open_file(&self, file: web_sys::File) {
        self.choose();
        let name = file.name();
        self.show(Action::Reference(None));
        let channels = self.session.borrow().channels.clone();
        self.start(name, Input::File(file.into()), channels);
    }

    /// The explorer's "let the model localize it": its rendered class sound is analysed as
    /// a file, with the direction it was rendered from as the reference.
    pub fn localize(&self, l: biseld::explore::Localize) {
        self.choose();
        self.show(Action::Reference(Some(Rc::new(l.labels))));
        self.start(l.name, Input::Bytes(l.wav), String::new());
    }

    /// A demo clip: fetched with its labels, then analysed, unless a later choice was made
    /// meanwhile.
    pub fn demo(&self, d: Demo) {
        let mine = self.choose();
        let me = self.clone();
        spawn_local(async move {
            let labels_text = fetch_bytes(&format!("./demo/{}", d.labels)).await;
            let clip = fetch_bytes(&format!("./demo/{}", d.file)).await;
            if me.session.borrow().choices != mine {
                return; // a later choice (made while this clip was fetched) stands
            }
            let rows = labels_text.ok().and_then(|b| labels::parse(&String::from_utf8_lossy(&b)).ok());
            me.show(Action::Reference(rows.map(Rc::new)));
            match clip {
                Ok(b) => me.start(d.file.clone(), Input::Bytes(b), String::new()), // demo clips are stereo
                Err(e) => me.status(Status::Error(format!("the demo clip could not be loaded: {e}"))),
            }
        });
    }

    /// The page's backend choice: the worker switches (and says where it runs).
    pub fn choose_backend(&self, choice: Backend) {
        if let Some(c) = self.client.get() {
            c.backend(choice);
        }
        self.show(Action::Choose(choice));
    }

    /// VAM of an event of the file analysed (the worker keeps that file's features).
    pub fn explain(&self, class: usize, start: usize, end: usize) {
        if let Some(c) = self.client.get() {
            self.show(Action::Vam(VamState::Running { class, start, end }));
            c.vam(class, start, end);
        }
    }

    /// The microphone button (`mic`: its state as drawn): stops a running microphone,
    /// starts one, or while the model loads makes it wait for the model (a second click
    /// cancels that).
    pub fn mic_click(&self, mic: MicState) {
        // A running remote head is stopped by this click; one that ended (refused) is only
        // cleared, and the microphone starts.
        if self.stop_remote() && matches!(mic, MicState::On | MicState::Starting) {
            return self.show(Action::MicStopped);
        }
        let running = self.session.borrow_mut().mic.take();
        if let Some(h) = running {
            h.stop();
            if let Some(c) = self.client.get() {
                c.live_stop();
            }
            return self.show(Action::MicStopped);
        }
        if mic == MicState::Starting {
            return;
        }
        let (load, mic_waits) = {
            let s = self.session.borrow();
            (s.load.clone(), matches!(s.pending, Some(Pending::Mic)))
        };
        match load {
            ModelLoad::Ready => {
                self.choose();
                self.start_mic();
            }
            ModelLoad::Loading if mic_waits => {
                self.session.borrow_mut().pending = None;
                self.show(Action::Mic(MicState::Off));
                self.status(Status::LoadingModel);
            }
            ModelLoad::Loading => {
                self.choose();
                self.status(Status::Waiting(Pending::Mic.waiting_note()));
                self.session.borrow_mut().pending = Some(Pending::Mic);
                self.show(Action::Mic(MicState::Waiting));
            }
            ModelLoad::Failed(why) => self.status(Status::Error(sentence_then(
                &why,
                "The live microphone cannot run without it; reload the page.",
            ))),
        }
    }

    /// Opens the microphone and starts live analysis (the model is ready).
    fn start_mic(&self) {
        self.show(Action::MicStarting);
        self.session.borrow_mut().reset_live();
        let me = self.clone();
        spawn_local(async move {
            let client = me.client.clone();
            let on_chunk = move |l: js_sys::Float32Array, r: js_sys::Float32Array, t: f64| {
                if let Some(c) = client.get() {
                    c.live_chunk(&l, &r, t);
                }
            };
            let on_error = {
                let me = me.clone();
                move |m: String| me.show(Action::MicFailed(format!("Microphone: {m}")))
            };
            match crate::live_view::start(on_chunk, on_error).await {
                Ok(h) => {
                    if let Some(c) = me.client.get() {
                        c.live_start(h.rate);
                    }
                    let label = h.label.clone();
                    me.session.borrow_mut().mic = Some(h);
                    me.show(Action::Anchor(Some((0.0, js_sys::Date::now()))));
                    me.show(Action::MicOn { label });
                }
                Err(e) => me.show(Action::MicFailed(format!("Microphone: {e}"))),
            }
        });
    }

    /// Stops a running remote link (and its live session); whether one ran.
    fn stop_remote(&self) -> bool {
        let link = self.session.borrow_mut().remote.take();
        let Some(link) = link else { return false };
        link.stop();
        if let Some(c) = self.client.get() {
            c.live_stop();
        }
        let last = self.session.borrow_mut().remote_live.status.take();
        if let Some(mut st) = last {
            st.state = LinkState::Closed;
            st.message = "stopped".into();
            self.show(Action::Remote(Some(Rc::new(st))));
        }
        true
    }

    /// The remote-head URL field changed: remembered for this browser session only.
    pub fn set_remote_url(&self, url: String) {
        if let Some(store) = web_sys::window().and_then(|w| w.session_storage().ok().flatten()) {
            let _ = store.set_item(remote::URL_KEY, &url);
        }
        self.show(Action::RemoteUrl(url));
    }

    /// The URL remembered in this browser session, if any (shown when the page mounts).
    pub fn remembered_url(&self) {
        let store = web_sys::window().and_then(|w| w.session_storage().ok().flatten());
        if let Some(url) = store.and_then(|s| s.get_item(remote::URL_KEY).ok().flatten()) {
            self.show(Action::RemoteUrl(url));
        }
    }

    /// The operator view's start button with a remote head as the source: stops a running
    /// link, or connects to `url` (the model must be ready; the URL is checked first).
    pub fn remote_click(&self, url: String, mic: MicState) {
        let was_live = matches!(mic, MicState::On | MicState::Starting);
        if self.stop_remote() && was_live {
            return self.show(Action::MicStopped);
        }
        if let Some(h) = self.session.borrow_mut().mic.take() {
            h.stop();
            if let Some(c) = self.client.get() {
                c.live_stop();
            }
        }
        let load = self.session.borrow().load.clone();
        match load {
            ModelLoad::Ready => {}
            ModelLoad::Loading => {
                return self.show(Action::MicFailed(
                    "Remote head: the model is still loading; start listening once it is ready.".into(),
                ))
            }
            ModelLoad::Failed(why) => {
                return self.status(Status::Error(sentence_then(
                    &why,
                    "The remote head cannot be analysed without it; reload the page.",
                )))
            }
        }
        let https = web_sys::window().and_then(|w| w.location().protocol().ok()).is_some_and(|p| p == "https:");
        if let Err(e) = remote::check_url(&url, https) {
            return self.show(Action::MicFailed(format!("Remote head: {e}")));
        }
        self.choose();
        self.show(Action::MicStarting);
        self.show(Action::Remote(None));
        {
            let mut s = self.session.borrow_mut();
            s.reset_live();
            s.remote_live = RemoteLive::default();
        }
        let (a, b) = (self.clone(), self.clone());
        let link = RemoteLink::start(&url, move |ch| a.remote_chunk(ch), move |st| b.remote_status(st));
        self.session.borrow_mut().remote = Some(link);
    }

    /// A block from the remote head: to the worker's live pipeline. A new sample rate starts
    /// a new live session (the worker resamples from one rate per session).
    fn remote_chunk(&self, ch: Chunk) {
        let n = ch.left.len();
        if n == 0 || ch.rate == 0 {
            return;
        }
        let t = crate::now_ms();
        let (restart, had) = {
            let mut s = self.session.borrow_mut();
            let (restart, had) = (s.remote_live.rate != ch.rate, s.remote_live.rate != 0);
            if restart {
                s.reset_live();
            }
            let r = &mut s.remote_live;
            if restart {
                r.rate = ch.rate;
                r.fed = 0;
                r.sent.clear();
            }
            r.anchor = Some((r.fed as f64 / f64::from(ch.rate), ch.capture_ms));
            r.fed += n as u64;
            r.sent.push_back((t, ch.capture_ms + n as f64 * 1000.0 / f64::from(ch.rate)));
            while r.sent.len() > REMOTE_SENT_KEPT {
                r.sent.pop_front();
            }
            (restart, had)
        };
        if let Some(c) = self.client.get() {
            if restart {
                if had {
                    c.live_stop();
                }
                c.live_start(f64::from(ch.rate));
            }
            c.live_samples(ch.left, ch.right, t);
        }
    }

    /// The link's state changed (or its counts, at most 4 times a second).
    fn remote_status(&self, mut st: RemoteStatus) {
        let (first_on, anchor) = {
            let mut s = self.session.borrow_mut();
            let r = &mut s.remote_live;
            st.latency = r.latency();
            let first_on = st.state == LinkState::Connected && !r.announced;
            r.announced |= first_on;
            r.status = Some(st.clone());
            r.shown_at = crate::now_ms();
            (first_on, r.anchor)
        };
        if first_on {
            self.show(Action::MicOn { label: format!("remote head {}", st.host) });
        }
        if st.state == LinkState::Refused {
            self.show(Action::MicFailed(format!("Remote head: {}", st.message)));
        }
        self.show(Action::Anchor(anchor));
        self.show(Action::Remote(Some(Rc::new(st))));
    }
}

//! What the page shows, as one [`yew::Reducible`]: [`View`] holds it, and every change is an
//! [`Action`] (`use_reducer`, as in yew's examples). The reducer is pure: the worker, the
//! microphone and the inputs waiting for the model are [`crate::app::control`]'s.

use std::rc::Rc;

use biseld::data::labels::LabelRow;
use biseld::features::btff::Features;
use yew::functional::Reducible;

use crate::backend::Backend;
use crate::components::vam_view::VamState;
use crate::engine::{Analysis, ModelInfo};
use crate::live_view::MicState;
use crate::remote::RemoteStatus;

/// Where the live view's audio comes from (the operator view's source choice).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Source {
    /// This computer's input (the microphone).
    #[default]
    Local,
    /// A remote head: `biseld send` on the machine with the ears (docs/REMOTE.md).
    Remote,
}

/// A bundled demo clip (from `public/demo/index.json`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct Demo {
    pub file: String,
    pub labels: String,
    pub title: String,
}

/// The status line (`[data-testid="analysis-status"]`).
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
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
    /// Its `data-state`.
    pub fn state(&self) -> &'static str {
        match self {
            Status::Idle => "idle",
            Status::Waiting(_) => "waiting",
            Status::LoadingModel | Status::Running { .. } => "running",
            Status::Done { .. } => "done",
            Status::Error(_) => "error",
        }
    }
}

/// The result shown: analysis and features.
#[derive(Debug, Clone, PartialEq)]
pub struct Shown {
    pub analysis: Rc<Analysis>,
    pub features: Rc<Features>,
}

/// Everything the page draws.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    pub status: Status,
    pub shown: Option<Shown>,
    /// Reference labels drawn beside the results (a demo clip's, the explorer's direction).
    pub reference: Option<Rc<Vec<LabelRow>>>,
    pub model: Option<Rc<ModelInfo>>,
    pub demos: Rc<Vec<Demo>>,
    /// The page's backend choice.
    pub choice: Backend,
    /// Where file analysis runs (the worker says), whether a switch is still being checked,
    /// and why.
    pub used: Backend,
    pub used_pending: bool,
    pub note: String,
    pub mic: MicState,
    /// The last live result's time from its block's arrival (ms).
    pub latency: Option<f64>,
    pub vam: VamState,
    pub operator: bool,
    pub explorer: bool,
    pub source: Source,
    /// The remote head's URL as typed (remembered for the browser session).
    pub remote_url: String,
    /// The remote link's state, latency and counts (while one runs or after it ended).
    pub remote: Option<Rc<RemoteStatus>>,
    /// The live session's clock: (seconds into the live timeline, wall clock ms since the
    /// Unix epoch at that point), for the event log's wall-clock times.
    pub anchor: Option<(f64, f64)>,
}

impl Default for View {
    fn default() -> Self {
        Self {
            status: Status::LoadingModel,
            shown: None,
            reference: None,
            model: None,
            demos: Rc::default(),
            choice: Backend::Auto,
            used: Backend::Cpu,
            used_pending: false,
            note: String::new(),
            mic: MicState::Off,
            latency: None,
            vam: VamState::None,
            operator: false,
            explorer: false,
            source: Source::Local,
            remote_url: String::new(),
            remote: None,
            anchor: None,
        }
    }
}

impl View {
    /// The analysis shown, if any.
    pub fn analysis(&self) -> Option<Rc<Analysis>> {
        self.shown.as_ref().map(|s| s.analysis.clone())
    }

    /// The features shown, if any.
    pub fn features(&self) -> Option<Rc<Features>> {
        self.shown.as_ref().map(|s| s.features.clone())
    }
}

/// A change of what the page shows.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Status(Status),
    Mic(MicState),
    Reference(Option<Rc<Vec<LabelRow>>>),
    Demos(Vec<Demo>),
    /// The worker loaded the model.
    Model(Rc<ModelInfo>),
    /// A file's analysis arrived: shown, and a VAM of the previous one is gone.
    Analysed {
        name: String,
        shown: Shown,
    },
    /// A live result arrived, `latency` ms after the block that completed it.
    Live {
        shown: Shown,
        latency: f64,
    },
    /// The microphone is being opened: a new live session, no reference, no latency yet.
    MicStarting,
    /// The microphone runs (`label`: its device).
    MicOn {
        label: String,
    },
    /// The microphone could not start or stopped with an error.
    MicFailed(String),
    /// The user stopped the microphone.
    MicStopped,
    /// Where file analysis runs, and why (the worker says).
    Backend {
        used: Backend,
        note: String,
        pending: bool,
    },
    /// The backend chosen in the page.
    Choose(Backend),
    Vam(VamState),
    Operator(bool),
    ToggleExplorer,
    Source(Source),
    RemoteUrl(String),
    Remote(Option<Rc<RemoteStatus>>),
    Anchor(Option<(f64, f64)>),
}

impl Reducible for View {
    type Action = Action;

    fn reduce(self: Rc<Self>, action: Action) -> Rc<Self> {
        let mut v = (*self).clone();
        match action {
            Action::Status(s) => v.status = s,
            Action::Mic(m) => v.mic = m,
            Action::Reference(r) => v.reference = r,
            Action::Demos(d) => v.demos = Rc::new(d),
            Action::Model(m) => v.model = Some(m),
            Action::Analysed { name, shown } => {
                v.vam = VamState::None;
                v.shown = Some(shown);
                v.status = Status::Done { name };
            }
            Action::Live { shown, latency } => {
                v.latency = Some(latency);
                v.shown = Some(shown);
            }
            Action::MicStarting => {
                v.mic = MicState::Starting;
                v.reference = None;
                v.latency = None;
            }
            Action::MicOn { label } => {
                v.status =
                    Status::Running { name: format!("live input ({label})"), stage: "listening".into(), fraction: 0.0 };
                v.mic = MicState::On;
            }
            Action::MicFailed(message) => {
                v.mic = MicState::Error;
                v.status = Status::Error(message);
            }
            Action::MicStopped => {
                v.mic = MicState::Off;
                v.status = Status::Idle;
            }
            Action::Backend { used, note, pending } => {
                v.used = used;
                v.used_pending = pending;
                v.note = note;
            }
            Action::Choose(b) => v.choice = b,
            Action::Vam(s) => v.vam = s,
            Action::Operator(on) => v.operator = on,
            Action::ToggleExplorer => v.explorer = !v.explorer,
            Action::Source(src) => v.source = src,
            Action::RemoteUrl(u) => v.remote_url = u,
            Action::Remote(r) => v.remote = r,
            Action::Anchor(a) => v.anchor = a,
        }
        Rc::new(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(actions: impl IntoIterator<Item = Action>) -> View {
        actions.into_iter().fold(Rc::new(View::default()), View::reduce).as_ref().clone()
    }

    fn shown() -> Shown {
        let analysis = serde_json::from_str::<Analysis>(
            r#"{"duration_s":1,"frames":50,"outputs":[],"events":[],"timings":{"decode_ms":1,"btff_ms":2,"model_ms":3},"backend":"cpu"}"#,
        )
        .expect("an analysis");
        Shown { analysis: Rc::new(analysis), features: Rc::new(Features::from_frames(&[])) }
    }

    #[test]
    fn the_page_starts_loading_on_auto_and_the_cpu() {
        let v = View::default();
        assert_eq!(
            (v.status.state(), v.choice, v.used, v.mic),
            ("running", Backend::Auto, Backend::Cpu, MicState::Off)
        );
    }

    #[test]
    fn a_new_analysis_replaces_the_last_one_and_its_vam() {
        let v = run([
            Action::Vam(VamState::Error("old".into())),
            Action::Analysed { name: "a.wav".into(), shown: shown() },
        ]);
        assert_eq!((v.vam, v.status), (VamState::None, Status::Done { name: "a.wav".into() }));
        assert!(v.shown.is_some());
    }

    #[test]
    fn the_microphone_goes_through_its_states() {
        let v = run([Action::Reference(Some(Rc::default())), Action::MicStarting]);
        assert_eq!((v.mic, v.reference, v.latency), (MicState::Starting, None, None));
        let v = run([
            Action::MicStarting,
            Action::MicOn { label: "fake".into() },
            Action::Live { shown: shown(), latency: 20.0 },
        ]);
        assert_eq!((v.mic, v.latency), (MicState::On, Some(20.0)));
        assert!(
            matches!(&v.status, Status::Running { name, stage, .. } if name == "live input (fake)" && stage == "listening")
        );
        assert_eq!(run([Action::MicOn { label: "x".into() }, Action::MicStopped]).status, Status::Idle);
        let v = run([Action::MicStarting, Action::MicFailed("Microphone: denied".into())]);
        assert_eq!((v.mic, v.status), (MicState::Error, Status::Error("Microphone: denied".into())));
    }

    #[test]
    fn the_backend_choice_and_the_backend_used_are_kept_apart() {
        let v = run([
            Action::Choose(Backend::WebGpu),
            Action::Backend { used: Backend::Cpu, note: "checking".into(), pending: true },
        ]);
        assert_eq!(
            (v.choice, v.used, v.used_pending, v.note.as_str()),
            (Backend::WebGpu, Backend::Cpu, true, "checking")
        );
        assert!(run([Action::ToggleExplorer]).explorer);
        assert!(!run([Action::ToggleExplorer, Action::ToggleExplorer]).explorer);
    }
}

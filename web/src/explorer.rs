//! The HRTF cue explorer (issue 6, teaching): pick a direction and a sound, hear it rendered
//! through the HRTF (Web Audio), and see its BTFF and the HRTF's cues at that direction —
//! ITD vs azimuth (thesis Fig. 4.2), ILD vs frequency (Fig. 4.4) and the spectral notches
//! N1/N2 vs elevation in the median plane (Fig. 4.7). The bundled MIT KEMAR set is the
//! default; users can load their own SOFA file (or a `.hrir` from `biseld hrtf import`).
//! Everything is computed here with the core crate (render, BTFF, `hrtf::cues`).

use std::rc::Rc;

use biseld::data::corpus::signal;
use biseld::data::corpus::synth_sounds::SynthKind;
use biseld::data::labels::LabelRow;
use biseld::features::btff::{self, BtffConfig, Features};
use biseld::geometry::Direction;
use biseld::hrtf::cues::{self, Notch};
use biseld::hrtf::HrirSet;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;
use web_sys::{CanvasRenderingContext2d as Ctx, HtmlCanvasElement, HtmlInputElement};
use yew::prelude::*;

use crate::widgets::{select_value, SubMap};

/// The bundled HRTF set (copied into the site by trunk).
pub const HRTF_URL: &str = "./hrtf/mit_kemar.hrir";
/// FFT length of the cue spectra (HRIRs are shorter; zero-padded).
const FFT: usize = 1024;
/// Seconds of sound rendered per direction.
const SOUND_S: f64 = 1.0;

/// The source sounds the explorer offers (generated, so nothing needs a licence).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Noise,
    Clicks,
    Harmonic,
}

impl Source {
    const ALL: [Source; 3] = [Source::Noise, Source::Clicks, Source::Harmonic];
    fn key(self) -> &'static str {
        match self {
            Source::Noise => "noise",
            Source::Clicks => "clicks",
            Source::Harmonic => "harmonic",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Source::Noise => "white noise",
            Source::Clicks => "click train (10 per second)",
            Source::Harmonic => "voice-like tone (150 Hz harmonics)",
        }
    }

    /// `SOUND_S` seconds of the source at 32 kHz, peak 0.5, seeded (the same every time).
    pub fn samples(self) -> Vec<f32> {
        let n = (SOUND_S * f64::from(biseld::SAMPLE_RATE)) as usize;
        let fs = biseld::SAMPLE_RATE as f32;
        let mut rng = biseld::rng::SplitMix64(1);
        let mut rnd = move || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
        let x: Vec<f32> = match self {
            Source::Noise => (0..n).map(|_| rnd()).collect(),
            Source::Clicks => {
                (0..n).map(|i| if i % 3200 < 16 { 1.0 - (i % 3200) as f32 / 16.0 } else { 0.0 }).collect()
            }
            Source::Harmonic => (0..n)
                .map(|i| {
                    let t = i as f32 / fs;
                    (1..=40).map(|k| (std::f32::consts::TAU * 150.0 * k as f32 * t).sin() / k as f32).sum::<f32>()
                })
                .collect(),
        };
        let peak = x.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-9);
        x.iter().map(|v| v * 0.5 / peak).collect()
    }
}

/// A class sound rendered at a direction for the model to localize ("let the model localize
/// it"): a binaural WAV to analyse as a file, and its reference labels — the sound's active
/// 100-ms frames at the measured direction used — drawn in grey beside the estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Localize {
    pub name: String,
    pub wav: Vec<u8>,
    pub labels: Vec<LabelRow>,
}

/// `kind`'s procedural 5-s sound (the corpus's own CC0 generator, setting 1, variant 0, at
/// the corpus's event level) from the set's direction nearest to (az, el).
pub fn localize_render(set: &HrirSet, az: f32, el: f32, kind: SynthKind) -> Result<Localize, String> {
    let mut x = kind.render(1, 0);
    signal::normalize_level(&mut x);
    let active = signal::activity(&x);
    let (st, used) = biseld::data::render::render_mono(set, Direction::new(az, el), &x).map_err(|e| e.to_string())?;
    let labels = (0..active.len())
        .filter(|&f| active[f])
        .map(|f| LabelRow::new(f as u32, kind.class() as u8, used.azimuth, used.elevation))
        .collect();
    Ok(Localize {
        name: format!(
            "explorer: {} at azimuth {:.0}°, elevation {:.0}°",
            biseld::CLASS_NAMES[kind.class()],
            used.azimuth,
            used.elevation
        ),
        wav: biseld::dsp::audio::encode_wav_f32(&st),
        labels,
    })
}

/// The explorer's one output: a rendered class sound for the page to analyse.
#[derive(Debug, Properties, PartialEq)]
pub struct ExplorerProps {
    #[prop_or_default]
    pub on_localize: Callback<Localize>,
}

/// The cues of a whole set (computed once per set).
#[derive(Debug, PartialEq)]
pub struct SetCues {
    pub itd_vs_azimuth: Vec<(f32, f32)>,
    pub notches: Vec<(f32, Vec<Notch>)>,
}

/// One direction rendered.
#[derive(Debug, PartialEq)]
pub struct Rendered {
    /// The measured direction actually used (the set's nearest).
    pub used: Direction,
    pub left: Vec<f32>,
    pub right: Vec<f32>,
    pub features: Rc<Features>,
    /// Median of the rendered sound's ITD-map (ms, + = right) and ILD-map (dB, + = right).
    pub itd_ms: f32,
    pub ild_db: f32,
    /// The HRIR pair's own ITD and ILD spectrum (1/6-octave smoothed).
    pub hrir_itd_ms: f32,
    pub ild_spectrum: Vec<f32>,
}

fn median(mut v: Vec<f32>) -> f32 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, f32::total_cmp).1
}

/// Renders `source` from the set's direction nearest to (az, el) and computes its BTFF and cues.
pub fn render(set: &HrirSet, az: f32, el: f32, source: Source) -> Result<Rendered, String> {
    let (stereo, used) =
        biseld::data::render::render_mono(set, Direction::new(az, el), &source.samples()).map_err(|e| e.to_string())?;
    let feats = BtffConfig::default().init().compute(&stereo.left, &stereo.right).map_err(|e| e.to_string())?;
    let itd_ms = median(feats.channel(btff::ch::ITD).to_vec());
    let ild_db = median(feats.channel(btff::ch::ILD).to_vec());
    let (l, r) = set.pair(set.nearest(used)).map_err(|e| e.to_string())?;
    Ok(Rendered {
        used,
        hrir_itd_ms: cues::itd_ms(l, r, set.sample_rate()),
        ild_spectrum: cues::ild_db(l, r, FFT, set.sample_rate(), 1.0 / 6.0),
        left: stereo.left,
        right: stereo.right,
        features: Rc::new(feats),
        itd_ms,
        ild_db,
    })
}

pub fn set_cues(set: &HrirSet) -> SetCues {
    SetCues { itd_vs_azimuth: cues::itd_vs_azimuth(set, 0.0), notches: cues::median_plane_notches(set, FFT, 3.0) }
}

/// Reads an HRTF file the user picked: SOFA (HDF5 signature) or the project's `.hrir`.
pub fn parse_hrtf(bytes: &[u8]) -> Result<HrirSet, String> {
    if bytes.starts_with(b"\x89HDF\r\n\x1a\n") {
        biseld::hrtf::sofa::import(bytes, &biseld::hrtf::ImportConfig::default()).map_err(|e| e.to_string())
    } else {
        biseld::hrtf::format::from_bytes(bytes)
            .map_err(|e| format!("{e} — give a SOFA (.sofa) file or a .hrir file from `biseld hrtf import`"))
    }
}

/// The median-plane polar angle of a direction, if it is on the median plane (±2°).
pub fn polar_angle(d: Direction) -> Option<f32> {
    if d.azimuth.abs() < 2.0 {
        Some(d.elevation)
    } else if (d.azimuth.abs() - 180.0).abs() < 2.0 {
        Some(180.0 - d.elevation)
    } else {
        None
    }
}

fn play(left: &[f32], right: &[f32]) -> Result<(), String> {
    let ctx = web_sys::AudioContext::new().map_err(|e| format!("{e:?}"))?;
    let buf = ctx.create_buffer(2, left.len() as u32, biseld::SAMPLE_RATE as f32).map_err(|e| format!("{e:?}"))?;
    buf.copy_to_channel(left, 0).map_err(|e| format!("{e:?}"))?;
    buf.copy_to_channel(right, 1).map_err(|e| format!("{e:?}"))?;
    let src = ctx.create_buffer_source().map_err(|e| format!("{e:?}"))?;
    src.set_buffer(Some(&buf));
    src.connect_with_audio_node(&ctx.destination()).map_err(|e| format!("{e:?}"))?;
    src.start().map_err(|e| format!("{e:?}"))?;
    let close = wasm_bindgen::closure::Closure::once_into_js(move || {
        let _ = ctx.close();
    });
    if let Some(w) = web_sys::window() {
        let ms = (SOUND_S * 1000.0) as i32 + 500;
        let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(close.unchecked_ref(), ms);
    }
    Ok(())
}

/// A plain x–y plot frame: maps data to pixels inside margins.
struct Plot {
    w: f64,
    h: f64,
    x: (f64, f64),
    y: (f64, f64),
    log_x: bool,
}

impl Plot {
    const M: (f64, f64, f64, f64) = (46.0, 10.0, 12.0, 30.0); // left, right, top, bottom
    fn px(&self, x: f64) -> f64 {
        let t = if self.log_x {
            (x.max(1e-9).ln() - self.x.0.ln()) / (self.x.1.ln() - self.x.0.ln())
        } else {
            (x - self.x.0) / (self.x.1 - self.x.0)
        };
        Self::M.0 + t * (self.w - Self::M.0 - Self::M.1)
    }
    fn py(&self, y: f64) -> f64 {
        let t = (y - self.y.0) / (self.y.1 - self.y.0);
        self.h - Self::M.3 - t * (self.h - Self::M.2 - Self::M.3)
    }
    fn frame(&self, ctx: &Ctx, x_ticks: &[(f64, String)], y_ticks: &[(f64, String)], x_label: &str, y_label: &str) {
        ctx.set_fill_style_str("#fff");
        ctx.fill_rect(0.0, 0.0, self.w, self.h);
        ctx.set_stroke_style_str("#ccc");
        ctx.set_fill_style_str("#222");
        ctx.set_font("11px sans-serif");
        ctx.set_line_width(1.0);
        for (x, label) in x_ticks {
            let p = self.px(*x);
            ctx.begin_path();
            ctx.move_to(p, Self::M.2);
            ctx.line_to(p, self.h - Self::M.3);
            ctx.stroke();
            let _ = ctx.fill_text(label, p - 10.0, self.h - Self::M.3 + 13.0);
        }
        for (y, label) in y_ticks {
            let p = self.py(*y);
            ctx.begin_path();
            ctx.move_to(Self::M.0, p);
            ctx.line_to(self.w - Self::M.1, p);
            ctx.stroke();
            let _ = ctx.fill_text(label, 4.0, p + 4.0);
        }
        let _ = ctx.fill_text(x_label, self.w / 2.0 - 30.0, self.h - 3.0);
        let _ = ctx.fill_text(y_label, Self::M.0 + 4.0, Self::M.2 + 10.0);
    }
    fn line(&self, ctx: &Ctx, pts: &[(f64, f64)], color: &str) {
        ctx.set_stroke_style_str(color);
        ctx.set_line_width(2.0);
        ctx.begin_path();
        for (i, (x, y)) in pts.iter().enumerate() {
            if i == 0 {
                ctx.move_to(self.px(*x), self.py(*y));
            } else {
                ctx.line_to(self.px(*x), self.py(*y));
            }
        }
        ctx.stroke();
    }
    fn dot(&self, ctx: &Ctx, x: f64, y: f64, r: f64, color: &str) {
        ctx.set_fill_style_str(color);
        ctx.begin_path();
        let _ = ctx.arc(self.px(x), self.py(y), r, 0.0, std::f64::consts::TAU);
        ctx.fill();
    }
}

fn ctx_of(r: &NodeRef) -> Option<(f64, f64, Ctx)> {
    let c = r.cast::<HtmlCanvasElement>()?;
    let ctx = c.get_context("2d").ok()??.dyn_into::<Ctx>().ok()?;
    Some((f64::from(c.width()), f64::from(c.height()), ctx))
}

fn ticks(v: &[f64], fmt: impl Fn(f64) -> String) -> Vec<(f64, String)> {
    v.iter().map(|x| (*x, fmt(*x))).collect()
}

fn draw_itd(r: &NodeRef, cues: &SetCues, now: &Rendered) {
    let Some((w, h, ctx)) = ctx_of(r) else { return };
    let p = Plot { w, h, x: (-180.0, 180.0), y: (-1.0, 1.0), log_x: false };
    p.frame(
        &ctx,
        &ticks(&[-180.0, -90.0, 0.0, 90.0, 180.0], |x| format!("{x:.0}°")),
        &ticks(&[-1.0, -0.5, 0.0, 0.5, 1.0], |y| format!("{y:.1}")),
        "azimuth (elevation 0°)",
        "ITD (ms)",
    );
    let pts: Vec<(f64, f64)> = cues.itd_vs_azimuth.iter().map(|(a, t)| (f64::from(*a), f64::from(*t))).collect();
    p.line(&ctx, &pts, "#0072B2");
    p.dot(&ctx, f64::from(now.used.azimuth), f64::from(now.hrir_itd_ms), 6.0, "#D55E00");
}

fn draw_ild(r: &NodeRef, now: &Rendered, rate: u32) {
    let Some((w, h, ctx)) = ctx_of(r) else { return };
    let p = Plot { w, h, x: (100.0, 16000.0), y: (-30.0, 30.0), log_x: true };
    p.frame(
        &ctx,
        &ticks(&[100.0, 300.0, 1000.0, 3000.0, 10000.0], |x| {
            if x >= 1000.0 {
                format!("{}k", x / 1000.0)
            } else {
                format!("{x:.0}")
            }
        }),
        &ticks(&[-30.0, -15.0, 0.0, 15.0, 30.0], |y| format!("{y:.0}")),
        "frequency (Hz)",
        "ILD (dB, + = right louder)",
    );
    let hz = cues::bin_hz(FFT, rate);
    let pts: Vec<(f64, f64)> = hz
        .iter()
        .zip(&now.ild_spectrum)
        .filter(|(f, _)| (100.0..=16000.0).contains(*f))
        .map(|(f, d)| (f64::from(*f), f64::from(d.clamp(-30.0, 30.0))))
        .collect();
    p.line(&ctx, &pts, "#009E73");
}

fn draw_notches(r: &NodeRef, cues: &SetCues, now: &Rendered) {
    let Some((w, h, ctx)) = ctx_of(r) else { return };
    let p = Plot { w, h, x: (-50.0, 230.0), y: (4000.0, 16000.0), log_x: false };
    p.frame(
        &ctx,
        &ticks(&[-45.0, 0.0, 45.0, 90.0, 135.0, 180.0, 225.0], |x| format!("{x:.0}°")),
        &ticks(&[4000.0, 8000.0, 12000.0, 16000.0], |y| format!("{}k", y / 1000.0)),
        "median-plane angle (0° front, 90° top, 180° back)",
        "notch frequency (Hz)",
    );
    for (phi, ns) in &cues.notches {
        for (k, n) in ns.iter().take(2).enumerate() {
            let color = if k == 0 { "#0072B2" } else { "#CC79A7" };
            p.dot(&ctx, f64::from(*phi), f64::from(n.hz), 3.0, color);
        }
    }
    ctx.set_fill_style_str("#0072B2");
    let _ = ctx.fill_text("● N1", w - 100.0, 24.0);
    ctx.set_fill_style_str("#CC79A7");
    let _ = ctx.fill_text("● N2", w - 55.0, 24.0);
    if let Some(phi) = polar_angle(now.used) {
        ctx.set_stroke_style_str("#D55E00");
        ctx.set_line_width(2.0);
        ctx.begin_path();
        ctx.move_to(p.px(f64::from(phi)), Plot::M.2);
        ctx.line_to(p.px(f64::from(phi)), h - Plot::M.3);
        ctx.stroke();
    }
}

fn input_value(e: &InputEvent) -> Option<f32> {
    e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()).and_then(|i| i.value().parse().ok())
}

/// A slider's callback: sets `state` to its value, clamped to `lo ..= hi` (non-numbers ignored).
fn slider_setter(state: &UseStateHandle<f32>, lo: f32, hi: f32) -> Callback<InputEvent> {
    let state = state.clone();
    Callback::from(move |e: InputEvent| {
        if let Some(v) = input_value(&e).filter(|v| v.is_finite()) {
            state.set(v.clamp(lo, hi));
        }
    })
}

/// A `<select>`'s callback: sets `state` to the option `find` names (unknown values ignored).
fn select_setter<T: 'static>(state: &UseStateHandle<T>, find: fn(&str) -> Option<T>) -> Callback<Event> {
    let state = state.clone();
    Callback::from(move |e: Event| {
        if let Some(v) = select_value(&e).and_then(|v| find(&v)) {
            state.set(v);
        }
    })
}

/// The "own HRTF" file input: a SOFA file or a `.hrir` replaces the set; a file that is
/// neither is an error and the loaded set stays.
fn sofa_loader(
    set: &UseStateHandle<Option<Rc<HrirSet>>>,
    set_name: &UseStateHandle<String>,
    error: &UseStateHandle<String>,
) -> Callback<Event> {
    let (set, set_name, error) = (set.clone(), set_name.clone(), error.clone());
    Callback::from(move |e: Event| {
        let Some(file) = e
            .target()
            .and_then(|t| t.dyn_into::<HtmlInputElement>().ok())
            .and_then(|i| i.files())
            .and_then(|f| f.get(0))
        else {
            return;
        };
        let (set, set_name, error) = (set.clone(), set_name.clone(), error.clone());
        wasm_bindgen_futures::spawn_local(async move {
            let name = file.name();
            let bytes = match JsFuture::from(file.array_buffer()).await {
                Ok(b) => js_sys::Uint8Array::new(&b).to_vec(),
                Err(e) => return error.set(format!("{name} could not be read: {e:?}")),
            };
            match parse_hrtf(&bytes) {
                Ok(s) => {
                    error.set(String::new());
                    set_name.set(format!("{name} ({} directions)", s.len()));
                    set.set(Some(Rc::new(s)));
                }
                Err(e) => error.set(format!("{name} is not a usable HRTF set: {e}. The previous set stays loaded.")),
            }
        });
    })
}

/// The front/back twin's line, with its "hear the twin" button.
fn twin_line(twin: Option<&cues::FrontBackTwin>, on_play_twin: Callback<MouseEvent>) -> Html {
    match twin {
        Some(t) => html! {
            <p class="readout" data-testid="explorer-twin" data-azimuth={format!("{:.0}", t.twin.azimuth)}
                data-elevation={format!("{:.0}", t.twin.elevation)} data-itd-gap-ms={format!("{:.4}", (t.itd_ms[0] - t.itd_ms[1]).abs())}
                data-spectral-db={format!("{:.2}", t.spectral_db)}>
                {format!(
                    "Its front/back twin on the same cone of confusion, azimuth {:.0}°, elevation {:.0}°: ITD {:+.3} vs {:+.3} ms, \
                     ILD {:+.1} vs {:+.1} dB (HRIR pairs; the pinna shades the rear), and the ear spectra differ by {:.1} dB RMS \
                     at 4–16 kHz — the cue that tells front from back. ",
                    t.twin.azimuth, t.twin.elevation, t.itd_ms[0], t.itd_ms[1], t.ild_db[0], t.ild_db[1], t.spectral_db
                )}
                <button data-testid="explorer-play-twin" onclick={on_play_twin}>{"▶ hear the twin"}</button>
            </p>
        },
        None => html! {},
    }
}

/// The rendered sound's direction, ITD and ILD (or why there is none).
fn readout(rendered: Option<&Result<Rendered, String>>) -> Html {
    match rendered {
        Some(Ok(r)) => html! {
            <p class="readout">
                {format!("measured direction used: azimuth {:.0}°, elevation {:.0}° — ", r.used.azimuth, r.used.elevation)}
                <b data-testid="explorer-itd" data-ms={format!("{:.4}", r.itd_ms)}>{format!("ITD {:+.3} ms", r.itd_ms)}</b>
                {format!(" ({})", if r.itd_ms > 0.01 { "right ear first" } else if r.itd_ms < -0.01 { "left ear first" } else { "both ears together" })}
                {", "}
                <b data-testid="explorer-ild" data-db={format!("{:.2}", r.ild_db)}>{format!("ILD {:+.1} dB", r.ild_db)}</b>
                {" (medians of the rendered sound's ITD- and ILD-maps)"}
            </p>
        },
        Some(Err(e)) => html! { <p class="error" role="alert">{format!("Rendering failed: {e}")}</p> },
        None => html! { <p class="muted">{"Loading the HRTF set …"}</p> },
    }
}

/// The three cue plots (ITD vs azimuth, ILD vs frequency, N1/N2 vs the median-plane angle).
fn cue_plots(itd_ref: NodeRef, ild_ref: NodeRef, notch_ref: NodeRef) -> Html {
    html! {
        <div class="cue-plots">
            <figure><canvas ref={itd_ref} data-testid="explorer-itd-plot" width="380" height="220" role="img"
                aria-label="ITD versus azimuth on the horizontal plane, current direction marked"></canvas>
                <figcaption>{"ITD vs azimuth on the horizontal plane (Fig. 4.2); the dot is this direction's HRIR pair"}</figcaption></figure>
            <figure><canvas ref={ild_ref} data-testid="explorer-ild-plot" width="380" height="220" role="img"
                aria-label="ILD versus frequency at the current direction"></canvas>
                <figcaption>{"ILD vs frequency here (Fig. 4.4)"}</figcaption></figure>
            <figure><canvas ref={notch_ref} data-testid="explorer-notch-plot" width="380" height="220" role="img"
                aria-label="spectral notches N1 and N2 versus the median-plane angle"></canvas>
                <figcaption>{"N1 (blue) / N2 (pink) vs median-plane angle (Fig. 4.7); the line marks this direction when it is on the median plane"}</figcaption></figure>
        </div>
    }
}

#[component]
pub fn Explorer(props: &ExplorerProps) -> Html {
    let set = use_state(|| None::<Rc<HrirSet>>);
    let set_name = use_state(|| "MIT KEMAR (bundled)".to_string());
    let error = use_state(String::new);
    let az = use_state(|| 60.0f32);
    let el = use_state(|| 0.0f32);
    let source = use_state(|| Source::Noise);
    let class = use_state(|| SynthKind::Alarm);
    let (itd_ref, ild_ref, notch_ref) = (use_node_ref(), use_node_ref(), use_node_ref());
    // Load the bundled set once.
    {
        let (set, error) = (set.clone(), error.clone());
        use_effect_with((), move |_| {
            wasm_bindgen_futures::spawn_local(async move {
                match crate::fetch_bytes(HRTF_URL).await.and_then(|b| parse_hrtf(&b)) {
                    Ok(s) => set.set(Some(Rc::new(s))),
                    Err(e) => error.set(format!("The HRTF set could not be loaded: {e}")),
                }
            });
            || ()
        });
    }
    let set_cues = use_memo((*set).clone(), |s| s.as_ref().map(|s| set_cues(s)));
    let rendered = use_memo(((*set).clone(), az.to_bits(), el.to_bits(), *source), |(s, a, e, src)| {
        s.as_ref().map(|s| render(s, f32::from_bits(*a), f32::from_bits(*e), *src))
    });
    {
        let (itd_ref, ild_ref, notch_ref) = (itd_ref.clone(), ild_ref.clone(), notch_ref.clone());
        let rate = (*set).as_ref().map_or(biseld::SAMPLE_RATE, |s| s.sample_rate());
        use_effect_with((set_cues.clone(), rendered.clone()), move |(c, r)| {
            if let (Some(c), Some(Ok(r))) = (c.as_ref(), r.as_ref()) {
                draw_itd(&itd_ref, c, r);
                draw_ild(&ild_ref, r, rate);
                draw_notches(&notch_ref, c, r);
            }
        });
    }
    let on_az = slider_setter(&az, -180.0, 180.0);
    let on_el = slider_setter(&el, -90.0, 90.0);
    let on_source = select_setter(&source, |v| Source::ALL.into_iter().find(|s| s.key() == v));
    let on_sofa = sofa_loader(&set, &set_name, &error);
    let on_play = {
        let (rendered, error) = (rendered.clone(), error.clone());
        Callback::from(move |_: MouseEvent| {
            if let Some(Ok(r)) = rendered.as_ref() {
                if let Err(e) = play(&r.left, &r.right) {
                    error.set(format!("The sound could not be played: {e}"));
                }
            }
        })
    };
    let twin = use_memo(((*set).clone(), az.to_bits(), el.to_bits()), |(s, a, e)| {
        s.as_ref().and_then(|s| cues::front_back_twin(s, Direction::new(f32::from_bits(*a), f32::from_bits(*e)), FFT))
    });
    let on_play_twin = {
        let (set, twin, source, error) = (set.clone(), twin.clone(), *source, error.clone());
        Callback::from(move |_: MouseEvent| {
            let (Some(s), Some(t)) = ((*set).as_ref(), twin.as_ref()) else { return };
            // Only the sound is needed here, not the BTFF and cues that `render` computes.
            let played = biseld::data::render::render_mono(s, t.twin, &source.samples())
                .map_err(|e| e.to_string())
                .and_then(|(st, _)| play(&st.left, &st.right));
            if let Err(e) = played {
                error.set(format!("The twin could not be played: {e}"));
            }
        })
    };
    let twin_line = twin_line(twin.as_ref().as_ref(), on_play_twin);
    let on_class = select_setter(&class, |v| SynthKind::ALL.into_iter().find(|k| k.name() == v));
    let on_localize = {
        let (set, class, error, emit) = (set.clone(), class.clone(), error.clone(), props.on_localize.clone());
        let (az, el) = (*az, *el);
        Callback::from(move |_: MouseEvent| {
            if let Some(s) = (*set).as_ref() {
                match localize_render(s, az, el, *class) {
                    Ok(l) => emit.emit(l),
                    Err(e) => error.set(format!("The class sound could not be rendered: {e}")),
                }
            }
        })
    };
    let readout = readout(rendered.as_ref().as_ref());
    let feats = match rendered.as_ref() {
        Some(Ok(r)) => Some(r.features.clone()),
        _ => None,
    };
    html! {
        <section class="explorer" data-testid="explorer">
            <h2>{"HRTF cue explorer"}</h2>
            <p class="muted">{format!("How a direction becomes ITD, ILD and spectral notches. HRTF set: {}.", *set_name)}</p>
            <div class="controls">
                <label>{"azimuth "}<input type="range" min="-180" max="180" step="5" value={az.to_string()} oninput={on_az.clone()}
                    data-testid="explorer-azimuth" aria-label="azimuth in degrees" /></label>
                <input type="number" min="-180" max="180" step="1" value={az.to_string()} oninput={on_az} aria-label="azimuth (type)" />
                <label>{"elevation "}<input type="range" min="-40" max="90" step="5" value={el.to_string()} oninput={on_el.clone()}
                    data-testid="explorer-elevation" aria-label="elevation in degrees" /></label>
                <input type="number" min="-90" max="90" step="1" value={el.to_string()} oninput={on_el} aria-label="elevation (type)" />
                <label>{"sound "}<select data-testid="explorer-source" onchange={on_source}>
                    { for Source::ALL.iter().map(|s| html! { <option value={s.key()} selected={*s == *source}>{s.label()}</option> }) }
                </select></label>
                <button data-testid="explorer-play" onclick={on_play}>{"▶ hear it (headphones)"}</button>
                <label>{"own HRTF (SOFA): "}<input type="file" accept=".sofa,.hrir" data-testid="explorer-sofa" onchange={on_sofa} /></label>
            </div>
            <div class="controls">
                <label>{"class sound "}<select data-testid="explorer-class" onchange={on_class}>
                    { for SynthKind::ALL.iter().map(|k| html! {
                        <option value={k.name()} selected={*k == *class}>{biseld::CLASS_NAMES[k.class()].replace('_', " ")}</option>
                    }) }
                </select></label>
                <button data-testid="explorer-localize" onclick={on_localize}>{"let the model localize it"}</button>
                <span class="muted">{"5 s of the class's procedural sound from this direction, analysed as a file: \
                    the model's events appear below (list, sphere, tracks), the truth in grey beside them."}</span>
            </div>
            if !error.is_empty() { <p class="error" role="alert" data-testid="explorer-error">{(*error).clone()}</p> }
            {readout}
            {twin_line}
            { cue_plots(itd_ref, ild_ref, notch_ref) }
            <h3>{"BTFF of the rendered sound"}</h3>
            <section class="maps">
                { for (0..btff::N_CHANNELS).map(|c| html! { <SubMap channel={c} feats={feats.clone()} /> }) }
            </section>
        </section>
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The class sound for the model: a stereo 32-kHz WAV from the measured direction used,
    /// louder in the ear of its side, with reference rows of its class at that direction.
    #[test]
    fn a_localize_render_is_a_labelled_binaural_clip_from_the_direction() {
        let set = parse_hrtf(include_bytes!("../../public/hrtf/mit_kemar.hrir")).unwrap();
        let l = localize_render(&set, 60.0, 0.0, SynthKind::Phone).unwrap();
        let st = biseld::dsp::audio::decode(&l.wav, biseld::dsp::audio::ChannelPick::Stereo).unwrap();
        assert_eq!(st.sample_rate, biseld::SAMPLE_RATE);
        let rms = |x: &[f32]| x.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!(rms(&st.right) > 2.0 * rms(&st.left), "a source at +60° is louder on the right");
        assert!(!l.labels.is_empty() && l.labels.len() <= 50);
        assert!(
            l.labels.iter().all(|r| usize::from(r.class) == SynthKind::Phone.class()
                && (r.azimuth - 60).abs() <= 5
                && r.elevation.abs() <= 5),
            "{:?}",
            l.labels
        );
        assert!(l.name.contains("phone at azimuth"), "{}", l.name);
    }

    fn kemar() -> HrirSet {
        biseld::hrtf::format::from_bytes(include_bytes!("../../public/hrtf/mit_kemar.hrir")).unwrap()
    }

    /// The readout's sign convention: a source on the right gives a positive ITD and ILD.
    #[test]
    fn rendered_cues_have_the_right_sign() {
        let set = kemar();
        let right = render(&set, 60.0, 0.0, Source::Noise).unwrap();
        let left = render(&set, -60.0, 0.0, Source::Noise).unwrap();
        let front = render(&set, 0.0, 0.0, Source::Noise).unwrap();
        assert!(right.itd_ms > 0.3 && left.itd_ms < -0.3, "{} {}", right.itd_ms, left.itd_ms);
        assert!(front.itd_ms.abs() < 0.1, "{}", front.itd_ms);
        assert!(right.ild_db > 3.0 && left.ild_db < -3.0, "{} {}", right.ild_db, left.ild_db);
        assert!((right.hrir_itd_ms - right.itd_ms).abs() < 0.15, "pair {} vs map {}", right.hrir_itd_ms, right.itd_ms);
        assert!(right.features.frames() >= 50);
    }

    #[test]
    fn sources_are_bounded_and_repeatable() {
        for s in Source::ALL {
            let x = s.samples();
            assert_eq!(x.len(), 32_000);
            assert!(x.iter().all(|v| v.is_finite() && v.abs() <= 0.5 + 1e-6));
            assert_eq!(x, s.samples());
        }
    }

    #[test]
    fn polar_angle_of_the_median_plane() {
        assert_eq!(polar_angle(Direction::new(0.0, 30.0)), Some(30.0));
        assert_eq!(polar_angle(Direction::new(180.0, 30.0)), Some(150.0));
        assert_eq!(polar_angle(Direction::new(90.0, 0.0)), None);
    }

    #[test]
    fn a_bad_hrtf_file_is_a_clear_error() {
        let e = parse_hrtf(b"not an hrtf").unwrap_err();
        assert!(e.contains("SOFA"), "{e}");
        let e = parse_hrtf(b"\x89HDF\r\n\x1a\n garbage").unwrap_err();
        assert!(!e.is_empty());
    }
}

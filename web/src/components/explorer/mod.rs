//! The HRTF cue explorer (for teaching; docs/APP.md): pick a direction and a sound, hear it rendered
//! through the HRTF (Web Audio), and see its BTFF and the HRTF's cues at that direction —
//! ITD vs azimuth (thesis Fig. 4.2), ILD vs frequency (Fig. 4.4) and the spectral notches
//! N1/N2 vs elevation in the median plane (Fig. 4.7). The bundled MIT KEMAR set is the
//! default; users can load their own SOFA file (or a `.hrir` from `biseld hrtf import`).
//! The computations are the core crate's ([`biseld::explore`]: render, BTFF, `hrtf::cues`,
//! the room); here are the controls, the readouts, the sound (Web Audio) and the plots
//! ([`plots`]). The hooks that load the set and sweep the room are in [`crate::hooks`].
//!
//! **The room** (off by default): the same direction heard and measured in a shoebox room of
//! the core crate's renderer (`biseld::data::room`; 7 × 5.5 × 3 m, the head at its centre
//! (3.5, 2.75, 1.5) m facing +y, yaw 0), with an RT60 slider (0.2–1 s) and a source
//! distance (0.5–3 m). The sound is the source convolved with the BRIR pair, and the ITD, ILD
//! and notch plots draw the BRIR pair's cues (the same `hrtf::cues` functions) beside the
//! HRIR pair's, so the room's smearing of each cue is visible.

mod plots;

use std::rc::Rc;

use biseld::data::corpus::synth_sounds::SynthKind;
use biseld::explore::{
    self, render, render_room, room_brir, room_sound, set_cues, Localize, Rendered, RoomRendered, RoomSetting, Source,
    DISTANCE_RANGE_M, DISTANCE_STEP_M, FFT, ROOM_HEAD_M, ROOM_SIZE_M, ROOM_YAW_DEG, RT60_RANGE_S, RT60_STEP_S,
};
use biseld::features::btff;
use biseld::geometry::Direction;
use biseld::hrtf::cues::{self, Notch};
use biseld::hrtf::HrirSet;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;
use web_sys::HtmlInputElement;
use yew::prelude::*;

use crate::components::widgets::{select_value, SubMap};
use crate::hooks::{renderer_for, use_hrtf_set, use_room_sweep, RoomCache};
use plots::{cue_plots, use_cue_plots};

/// The bundled HRTF set (copied into the site by trunk).
pub const HRTF_URL: &str = "./hrtf/mit_kemar.hrir";

/// The explorer's one output: a rendered class sound for the page to analyse.
#[derive(Debug, Properties, PartialEq)]
pub struct ExplorerProps {
    #[prop_or_default]
    pub on_localize: Callback<Localize>,
}

/// "hear it": in the room, the room's sound; a room that cannot be rendered says so above and
/// plays nothing.
fn player(
    rendered: Rc<Option<Result<Rendered, String>>>,
    room: Rc<Option<Result<RoomRendered, String>>>,
    error: UseStateHandle<String>,
) -> Callback<MouseEvent> {
    Callback::from(move |_: MouseEvent| {
        let sound = match (room.as_ref(), rendered.as_ref()) {
            (Some(Ok(r)), _) => Some(&r.sound),
            (None, Some(Ok(r))) => Some(&r.sound),
            _ => None,
        };
        if let Some(s) = sound {
            if let Err(e) = play(&s.left, &s.right) {
                error.set(format!("The sound could not be played: {e}"));
            }
        }
    })
}

/// What "hear the twin" plays: the source from the front/back twin, in the room when it is
/// on (the head stands at the room's centre, so a direction's twin fits in it whenever the
/// direction does).
#[derive(Clone)]
struct TwinPlayer {
    set: Option<Rc<HrirSet>>,
    twin: Rc<Option<cues::FrontBackTwin>>,
    source: Source,
    room: Option<(RoomCache, RoomSetting)>,
    error: UseStateHandle<String>,
}

impl TwinPlayer {
    fn callback(self) -> Callback<MouseEvent> {
        Callback::from(move |_: MouseEvent| {
            let (Some(s), Some(t)) = (self.set.as_ref(), self.twin.as_ref()) else { return };
            // Only the sound is needed here, not the BTFF and cues that `render` computes.
            let played = match &self.room {
                Some((renderers, setting)) => match renderer_for(renderers, s).as_ref() {
                    Ok(r) => room_brir(r, s, *setting, t.twin, &mut r.scratch())
                        .map_err(|e| e.to_string())
                        .and_then(|b| play_pair(room_sound(&b, &self.source.samples()))),
                    Err(e) => Err(e.clone()),
                },
                None => biseld::data::render::render_mono(s, t.twin, &self.source.samples())
                    .map_err(|e| e.to_string())
                    .and_then(|(st, _)| play(&st.left, &st.right)),
            };
            if let Err(e) = played {
                self.error.set(format!("The twin could not be played: {e}"));
            }
        })
    }
}

/// "let the model localize it": the class sound from this direction, to the page.
fn localizer(
    set: Option<Rc<HrirSet>>,
    (az, el, class): (f32, f32, SynthKind),
    error: UseStateHandle<String>,
    emit: Callback<Localize>,
) -> Callback<MouseEvent> {
    Callback::from(move |_: MouseEvent| {
        if let Some(s) = set.as_ref() {
            match explore::localize_render(s, az, el, class) {
                Ok(l) => emit.emit(l),
                Err(e) => error.set(format!("The class sound could not be rendered: {e}")),
            }
        }
    })
}

fn play_pair((left, right): (Vec<f32>, Vec<f32>)) -> Result<(), String> {
    play(&left, &right)
}

/// Plays a stereo sound through Web Audio (scaled down only where it would clip: a room adds
/// its reverberation to the direct sound's level).
fn play(left: &[f32], right: &[f32]) -> Result<(), String> {
    let ctx = web_sys::AudioContext::new().map_err(|e| format!("{e:?}"))?;
    let n = left.len().max(right.len()).max(1);
    let peak = left.iter().chain(right).fold(0.0f32, |m, v| m.max(v.abs()));
    let gain = if peak > 0.99 { 0.99 / peak } else { 1.0 };
    let (mut l, mut r) = (vec![0.0f32; n], vec![0.0f32; n]);
    for (o, v) in l.iter_mut().zip(left).chain(r.iter_mut().zip(right)) {
        *o = v * gain;
    }
    let buf = ctx.create_buffer(2, n as u32, biseld::SAMPLE_RATE as f32).map_err(|e| format!("{e:?}"))?;
    buf.copy_to_channel(&l, 0).map_err(|e| format!("{e:?}"))?;
    buf.copy_to_channel(&r, 1).map_err(|e| format!("{e:?}"))?;
    let src = ctx.create_buffer_source().map_err(|e| format!("{e:?}"))?;
    src.set_buffer(Some(&buf));
    src.connect_with_audio_node(&ctx.destination()).map_err(|e| format!("{e:?}"))?;
    src.start().map_err(|e| format!("{e:?}"))?;
    let close = wasm_bindgen::closure::Closure::once_into_js(move || {
        let _ = ctx.close();
    });
    if let Some(w) = web_sys::window() {
        // Closed once the sound (in a room up to 1 s longer than the source) has played.
        let ms = (n as f64 * 1000.0 / f64::from(biseld::SAMPLE_RATE)) as i32 + 500;
        let _ = w.set_timeout_with_callback_and_timeout_and_arguments_0(close.unchecked_ref(), ms);
    }
    Ok(())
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
            match explore::parse_hrtf(&bytes) {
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
                <b data-testid="explorer-itd" data-ms={format!("{:.4}", r.sound.itd_ms)}>{format!("ITD {:+.3} ms", r.sound.itd_ms)}</b>
                {format!(" ({})", if r.sound.itd_ms > 0.01 { "right ear first" } else if r.sound.itd_ms < -0.01 { "left ear first" } else { "both ears together" })}
                {", "}
                <b data-testid="explorer-ild" data-db={format!("{:.2}", r.sound.ild_db)}>{format!("ILD {:+.1} dB", r.sound.ild_db)}</b>
                {" (medians of the rendered sound's ITD- and ILD-maps)"}
            </p>
        },
        Some(Err(e)) => html! { <p class="error" role="alert">{format!("Rendering failed: {e}")}</p> },
        None => html! { <p class="muted">{"Loading the HRTF set …"}</p> },
    }
}

fn notch_list(ns: &[Notch]) -> String {
    if ns.is_empty() {
        "none".into()
    } else {
        let khz: Vec<String> = ns.iter().map(|n| format!("{:.1}", n.hz / 1000.0)).collect();
        format!("{} kHz", khz.join(", "))
    }
}

/// The room's line: its ITD and ILD against the anechoic ones, or why it cannot be rendered.
fn room_readout(room: Option<&Result<RoomRendered, String>>, anechoic: Option<&Rendered>, sweeping: bool) -> Html {
    match (room, anechoic) {
        (Some(Ok(r)), Some(a)) => html! {
            <p class="readout" data-testid="explorer-room-readout" data-rt60={format!("{:.2}", r.setting.rt60_s)}
                data-distance={format!("{:.1}", r.setting.distance_m)} data-drr-db={format!("{:.2}", r.drr_db)}
                data-brir-ms={format!("{:.0}", r.brir_len as f32 * 1000.0 / biseld::SAMPLE_RATE as f32)}
                data-sweep={if sweeping { "running" } else { "done" }}>
                {format!("In the room (RT60 {:.2} s, source {:.1} m away): ", r.setting.rt60_s, r.setting.distance_m)}
                <b data-testid="explorer-room-itd" data-ms={format!("{:.4}", r.brir_itd_ms)} data-anechoic-ms={format!("{:.4}", a.hrir_itd_ms)}>
                    {format!("ITD {:+.3} ms", r.brir_itd_ms)}</b>
                {format!(" vs {:+.3} ms anechoic, ", a.hrir_itd_ms)}
                <b data-testid="explorer-room-ild" data-db={format!("{:.2}", r.brir_ild_db)} data-anechoic-db={format!("{:.2}", r.hrir_ild_db)}>
                    {format!("ILD {:+.1} dB", r.brir_ild_db)}</b>
                {format!(
                    " vs {:+.1} dB anechoic (the BRIR pair against the HRIR pair: cross-correlation ITD, mean ILD over 0.3–16 kHz); \
                     left-ear notches {} vs {} anechoic. The rendered sound's ITD- and ILD-map medians: {:+.3} vs {:+.3} ms, \
                     {:+.1} vs {:+.1} dB. Direct-to-reverberant ratio {:+.1} dB; the BRIR is {:.0} ms long.",
                    r.hrir_ild_db,
                    notch_list(&r.brir_notches),
                    notch_list(&r.hrir_notches),
                    r.sound.itd_ms,
                    a.sound.itd_ms,
                    r.sound.ild_db,
                    a.sound.ild_db,
                    r.drr_db,
                    r.brir_len as f32 * 1000.0 / biseld::SAMPLE_RATE as f32
                )}
                if sweeping { <span class="muted">{" Drawing the room's curves …"}</span> }
            </p>
        },
        (Some(Err(e)), _) => html! {
            <p class="error" role="alert" data-testid="explorer-room-error">
                {format!("The room cannot be rendered for this setting: {e}. The sound and the plots stay anechoic until it can \
                          (a nearer source, or another direction).")}
            </p>
        },
        _ => html! {},
    }
}

/// The room's controls: on/off, RT60 and source distance, with the room written out.
fn room_controls(
    on: bool,
    setting: RoomSetting,
    on_toggle: Callback<Event>,
    on_rt60: Callback<InputEvent>,
    on_distance: Callback<InputEvent>,
) -> Html {
    let [x, y, z] = ROOM_SIZE_M;
    let [hx, hy, hz] = ROOM_HEAD_M;
    html! {
        <div class="controls" data-testid="explorer-room-controls">
            <label><input type="checkbox" data-testid="explorer-room" checked={on} onchange={on_toggle} />{" in a room"}</label>
            <label>{"RT60 "}<input type="range" min={RT60_RANGE_S.0.to_string()} max={RT60_RANGE_S.1.to_string()} step={RT60_STEP_S.to_string()}
                value={setting.rt60_s.to_string()} oninput={on_rt60} data-testid="explorer-rt60" aria-label="reverberation time RT60 in seconds" /></label>
            <span data-testid="explorer-rt60-value">{format!("{:.2} s", setting.rt60_s)}</span>
            <label>{"distance "}<input type="range" min={DISTANCE_RANGE_M.0.to_string()} max={DISTANCE_RANGE_M.1.to_string()}
                step={DISTANCE_STEP_M.to_string()} value={setting.distance_m.to_string()} oninput={on_distance}
                data-testid="explorer-distance" aria-label="source distance in metres" /></label>
            <span data-testid="explorer-distance-value">{format!("{:.1} m", setting.distance_m)}</span>
            <span class="muted">{format!(
                "A shoebox room {x} × {y} × {z} m, the head at its centre ({hx}, {hy}, {hz}) m facing +y (yaw {ROOM_YAW_DEG}°), the \
                 source at this distance in the chosen direction; walls absorbing for the RT60 (Eyring). Image sources for the \
                 first 60 ms, then a diffuse tail (biseld::data::room). Off: anechoic, the HRIR pair alone."
            )}</span>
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
    let room_on = use_state(|| false);
    let rt60 = use_state(|| RoomSetting::default().rt60_s);
    let distance = use_state(|| RoomSetting::default().distance_m);
    let renderers: RoomCache = use_mut_ref(|| None);
    let plot_refs = (use_node_ref(), use_node_ref(), use_node_ref());
    use_hrtf_set(HRTF_URL, &set, &error);
    let set_cues = use_memo((*set).clone(), |s| s.as_ref().map(|s| set_cues(s)));
    let rendered = use_memo(((*set).clone(), az.to_bits(), el.to_bits(), *source), |(s, a, e, src)| {
        s.as_ref().map(|s| render(s, f32::from_bits(*a), f32::from_bits(*e), *src).map_err(|e| e.to_string()))
    });
    let setting = RoomSetting { rt60_s: *rt60, distance_m: *distance };
    // The room: this direction's BRIR pair, sound and cues (None while the room is off).
    let room = {
        let renderers = renderers.clone();
        let deps = ((*set).clone(), *room_on, rt60.to_bits(), distance.to_bits(), az.to_bits(), el.to_bits(), *source);
        use_memo(deps, move |(s, on, _, _, a, e, src)| {
            let s = s.as_ref().filter(|_| *on)?;
            let dir = Direction::new(f32::from_bits(*a), f32::from_bits(*e));
            Some(match renderer_for(&renderers, s).as_ref() {
                Ok(r) => render_room(r, s, dir, *src, setting).map_err(|e| e.to_string()),
                Err(e) => Err(e.clone()),
            })
        })
    };
    let sweep = use_room_sweep((*set).clone(), *room_on, setting, &renderers);
    let rate = (*set).as_ref().map_or(biseld::SAMPLE_RATE, |s| s.sample_rate());
    use_cue_plots(&plot_refs, rate, set_cues, rendered.clone(), room.clone(), (*sweep).clone());
    let on_room = {
        let room_on = room_on.clone();
        Callback::from(move |e: Event| {
            if let Some(i) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) {
                room_on.set(i.checked());
            }
        })
    };
    let on_rt60 = slider_setter(&rt60, RT60_RANGE_S.0, RT60_RANGE_S.1);
    let on_distance = slider_setter(&distance, DISTANCE_RANGE_M.0, DISTANCE_RANGE_M.1);
    let on_az = slider_setter(&az, -180.0, 180.0);
    let on_el = slider_setter(&el, -90.0, 90.0);
    let on_source = select_setter(&source, |v| Source::ALL.into_iter().find(|s| s.key() == v));
    let on_sofa = sofa_loader(&set, &set_name, &error);
    let on_play = player(rendered.clone(), room.clone(), error.clone());
    let twin = use_memo(((*set).clone(), az.to_bits(), el.to_bits()), |(s, a, e)| {
        s.as_ref().and_then(|s| cues::front_back_twin(s, Direction::new(f32::from_bits(*a), f32::from_bits(*e)), FFT))
    });
    let on_play_twin = TwinPlayer {
        set: (*set).clone(),
        twin: twin.clone(),
        source: *source,
        room: (*room_on).then(|| (renderers.clone(), setting)),
        error: error.clone(),
    }
    .callback();
    let twin_line = twin_line(twin.as_ref().as_ref(), on_play_twin);
    let on_class = select_setter(&class, |v| SynthKind::ALL.into_iter().find(|k| k.name() == v));
    let on_localize = localizer((*set).clone(), (*az, *el, *class), error.clone(), props.on_localize.clone());
    let readout = readout(rendered.as_ref().as_ref());
    let anechoic = match rendered.as_ref() {
        Some(Ok(r)) => Some(r),
        _ => None,
    };
    let sweeping = (*sweep).as_ref().is_none_or(|sw| sw.setting != setting);
    let room_readout = room_readout(room.as_ref().as_ref(), anechoic, sweeping);
    let room_controls = room_controls(*room_on, setting, on_room, on_rt60, on_distance);
    let in_room = matches!(room.as_ref(), Some(Ok(_)));
    let feats = match (room.as_ref(), anechoic) {
        (Some(Ok(r)), _) => Some(Rc::new(r.sound.features.clone())),
        (_, Some(r)) => Some(Rc::new(r.sound.features.clone())),
        _ => None,
    };
    let (itd_ref, ild_ref, notch_ref) = plot_refs;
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
            {room_controls}
            if !error.is_empty() { <p class="error" role="alert" data-testid="explorer-error">{(*error).clone()}</p> }
            {readout}
            {room_readout}
            {twin_line}
            { cue_plots(itd_ref, ild_ref, notch_ref) }
            <h3>{if in_room { "BTFF of the rendered sound (in the room)" } else { "BTFF of the rendered sound" }}</h3>
            <section class="maps">
                { for (0..btff::N_CHANNELS).map(|c| html! { <SubMap channel={c} feats={feats.clone()} /> }) }
            </section>
        </section>
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The page's room path in wasm (under Node.js) as natively: the core's room render of a
    /// source at +60° keeps its side (the core's tests check the numbers).
    #[wasm_bindgen_test::wasm_bindgen_test(unsupported = test)]
    fn the_room_renders_in_the_page_build() {
        let set = explore::parse_hrtf(include_bytes!("../../../../public/hrtf/mit_kemar.hrir")).unwrap();
        let cache: RoomCache = Rc::default();
        let set = Rc::new(set);
        let renderer = renderer_for(&cache, &set);
        let r = render_room(
            renderer.as_ref().as_ref().unwrap(),
            &set,
            Direction::new(60.0, 0.0),
            Source::Noise,
            RoomSetting::default(),
        )
        .unwrap();
        assert!(r.brir_itd_ms > 0.1 && r.sound.itd_ms > 0.0, "{} {}", r.brir_itd_ms, r.sound.itd_ms);
        assert!(Rc::ptr_eq(&renderer, &renderer_for(&cache, &set)), "the renderer is kept for the same set");
    }
}

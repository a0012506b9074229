//! The widgets the app's views share: the DOA sphere, the event list, the timeline and
//! tracks, a BTFF sub-map and the About panel ([`crate::app`], [`crate::components::operator`] and
//! [`crate::components::explorer`] use them). They only draw what they are given.

use std::rc::Rc;

use biseld::data::labels::LabelRow;
use biseld::features::btff::{self, BtffConfig, Features, N_BANDS};
use biseld::features::viz::{self, CLASS_SHORT};
use biseld::pipeline::accdoa::Event;
use wasm_bindgen::{Clamped, JsCast};
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement, HtmlInputElement, HtmlSelectElement, ImageData};
use yew::prelude::*;

use crate::engine::{Analysis, ModelInfo};
use crate::views::{self, Camera};

type Event_ = web_sys::Event;

/// The value of the `<select>` an event came from.
pub fn select_value(e: &Event_) -> Option<String> {
    e.target().and_then(|t| t.dyn_into::<HtmlSelectElement>().ok()).map(|s| s.value())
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

/// The list of detected events (the browser tests' `data-testid` hooks live here).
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
    pub model: Option<Rc<ModelInfo>>,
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

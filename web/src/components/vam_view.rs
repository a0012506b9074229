//! The VAM panel (docs/CONVENTIONS.md §10): what the network looked at for one detected event,
//! drawn over a BTFF sub-map of the analysed file. The worker computes the map (autodiff on
//! burn flex, CPU); this thread only draws it.

use std::rc::Rc;

use biseld::features::btff::{self, BtffConfig, Features, N_BANDS};
use biseld::features::viz;
use wasm_bindgen::{Clamped, JsCast};
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement, HtmlSelectElement, ImageData};
use yew::prelude::*;

use crate::engine::VamInfo;

/// Where the VAM panel stands.
#[derive(Debug, Clone, PartialEq)]
pub enum VamState {
    None,
    Running { class: usize, start: usize, end: usize },
    Done(Rc<(VamInfo, Vec<f32>)>),
    Error(String),
}

impl VamState {
    fn state(&self) -> &'static str {
        match self {
            VamState::None => "none",
            VamState::Running { .. } => "running",
            VamState::Done(_) => "done",
            VamState::Error(_) => "error",
        }
    }
}

#[derive(Debug, Properties, PartialEq)]
pub struct VamProps {
    pub vam: VamState,
    pub feats: Option<Rc<Features>>,
}

/// The sub-map the VAM is drawn over first: SC_L, as thesis Fig. 6.12.
pub const DEFAULT_SUBMAP: usize = btff::ch::SC_L;

#[component]
pub fn VamPanel(props: &VamProps) -> Html {
    let canvas = use_node_ref();
    let submap = use_state(|| DEFAULT_SUBMAP);
    {
        let canvas = canvas.clone();
        let (vam, feats, c) = (props.vam.clone(), props.feats.clone(), *submap);
        use_effect_with((vam, feats, c), move |(vam, feats, c)| {
            if let (VamState::Done(v), Some(f), Some(el)) = (vam, feats, canvas.cast::<HtmlCanvasElement>()) {
                draw(&el, f, *c, &v.1, (v.0.start, v.0.end));
            }
        });
    }
    let on_submap = {
        let submap = submap.clone();
        Callback::from(move |e: Event| {
            let v = e.target().and_then(|t| t.dyn_into::<HtmlSelectElement>().ok()).map(|s| s.value());
            if let Some(c) = v.and_then(|v| v.parse::<usize>().ok()).filter(|c| *c < btff::N_CHANNELS) {
                submap.set(c);
            }
        })
    };
    let (lo, hi) = BtffConfig::default().channel_range_hz(*submap);
    let caption = match &props.vam {
        VamState::None => "Pick “explain” on a detected event to see which time–frequency regions drove it.".to_string(),
        VamState::Running { class, start, end } => format!(
            "Computing the VAM of {} over {:.1}–{:.1} s …",
            biseld::CLASS_NAMES[(*class).min(11)],
            *start as f64 * 0.1,
            *end as f64 * 0.1
        ),
        VamState::Done(v) => format!(
            "VAM of {} over {:.1}–{:.1} s, pivot: Trinity module {} — computed in {:.0} ms on the {}. The white lines mark the explained span; the map covers the whole file (Grad-CAM weights, applied everywhere). Bright = where the gradient-weighted activations point; read it against the {} axis ({:.0}–{:.0} Hz).",
            biseld::CLASS_NAMES[v.0.class.min(11)],
            v.0.start as f64 * 0.1,
            v.0.end as f64 * 0.1,
            v.0.pivot,
            v.0.ms,
            v.0.backend,
            btff::CHANNELS[*submap],
            lo,
            hi
        ),
        VamState::Error(e) => format!("The VAM could not be computed: {e}"),
    };
    let (class, pivot) = match &props.vam {
        VamState::Done(v) => (v.0.class.to_string(), v.0.pivot.to_string()),
        _ => (String::new(), String::new()),
    };
    html! {
        <section class="vam" data-testid="vam-panel" data-state={props.vam.state()}>
            <h2>{"What the network looked at (VAM)"}</h2>
            <label for="vam-submap">{"over the sub-map: "}</label>
            <select id="vam-submap" data-testid="vam-submap" onchange={on_submap}>
                { for (0..btff::N_CHANNELS).map(|c| html! {
                    <option value={c.to_string()} selected={c == *submap}>{btff::CHANNELS[c]}</option>
                }) }
            </select>
            <p class={if matches!(props.vam, VamState::Error(_)) { "error" } else { "muted" }} aria-live="polite">{caption}</p>
            if let VamState::Done(_) = &props.vam {
                <canvas ref={canvas} data-testid="vam" data-class={class} data-pivot={pivot} width="600" height={N_BANDS.to_string()}
                    role="img" aria-label="VAM heatmap over the chosen BTFF sub-map"></canvas>
            }
        </section>
    }
}

/// Draws the overlay and marks the explained span (output frames) with two white lines.
fn draw(el: &HtmlCanvasElement, f: &Features, c: usize, map: &[f32], span: (usize, usize)) {
    if map.len() != f.frames() * N_BANDS {
        return;
    }
    let w = (f.frames().clamp(1, 1200)) as u32;
    let h = (N_BANDS * 2) as u32;
    el.set_width(w);
    el.set_height(h);
    let base = f.channel(c);
    let range = viz::color_range(base, BtffConfig::channel_is_signed(c));
    let max = map.iter().copied().fold(0.0f32, f32::max);
    let rgba = viz::overlay_rgba(base, map, f.frames(), N_BANDS, w as usize, h as usize, range, max);
    let Ok(Some(ctx)) = el.get_context("2d") else { return };
    let Ok(ctx) = ctx.dyn_into::<CanvasRenderingContext2d>() else { return };
    if let Ok(img) = ImageData::new_with_u8_clamped_array_and_sh(Clamped(&rgba), w, h) {
        let _ = ctx.put_image_data(&img, 0.0, 0.0);
    }
    ctx.set_stroke_style_str("#ffffff");
    ctx.set_line_width(2.0);
    for frame in [span.0, span.1] {
        let x = (frame * biseld::pipeline::accdoa::FRAMES_PER_OUTPUT) as f64 / f.frames().max(1) as f64 * f64::from(w);
        ctx.begin_path();
        ctx.move_to(x, 0.0);
        ctx.line_to(x, f64::from(h));
        ctx.stroke();
    }
}

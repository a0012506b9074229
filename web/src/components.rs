//! Yew components of the app.

use biseld::btff::{self, BtffConfig, Features, N_BANDS};
use biseld::viz;
use wasm_bindgen::{Clamped, JsCast};
use wasm_bindgen_futures::JsFuture;
use web_sys::{CanvasRenderingContext2d, HtmlCanvasElement, HtmlInputElement, ImageData};
use yew::prelude::*;

use crate::analysis::btff_of_file;

#[derive(Clone, PartialEq)]
enum Status {
    Idle,
    Running(String),
    Done { name: String, seconds: f64, ms: f64 },
    Error(String),
}

impl Status {
    fn state(&self) -> &'static str {
        match self {
            Status::Idle => "idle",
            Status::Running(_) => "running",
            Status::Done { .. } => "done",
            Status::Error(_) => "error",
        }
    }
}

async fn read_file(file: web_sys::File) -> Result<Vec<u8>, String> {
    let buf =
        JsFuture::from(file.array_buffer()).await.map_err(|e| format!("the browser could not read the file: {e:?}"))?;
    Ok(js_sys::Uint8Array::new(&buf).to_vec())
}

#[component]
pub fn App() -> Html {
    let status = use_state(|| Status::Idle);
    let feats = use_state(|| None::<std::rc::Rc<Features>>);

    let on_file = {
        let status = status.clone();
        let feats = feats.clone();
        Callback::from(move |e: Event| {
            let Some(input) = e.target().and_then(|t| t.dyn_into::<HtmlInputElement>().ok()) else { return };
            let Some(file) = input.files().and_then(|f| f.get(0)) else { return };
            let name = file.name();
            status.set(Status::Running(name.clone()));
            let status = status.clone();
            let feats = feats.clone();
            wasm_bindgen_futures::spawn_local(async move {
                let bytes = match read_file(file).await {
                    Ok(b) => b,
                    Err(e) => return status.set(Status::Error(e)),
                };
                let t0 = crate::now_ms();
                match btff_of_file(&bytes) {
                    Ok((f, seconds)) => {
                        let ms = crate::now_ms() - t0;
                        feats.set(Some(std::rc::Rc::new(f)));
                        status.set(Status::Done { name, seconds, ms });
                    }
                    Err(e) => {
                        feats.set(None);
                        status.set(Status::Error(format!("{name}: {e}")));
                    }
                }
            });
        })
    };

    let msg = match &*status {
        Status::Idle => "Choose a binaural (two-channel) recording: WAV, FLAC or OGG.".to_string(),
        Status::Running(n) => format!("Analysing {n} …"),
        Status::Done { name, seconds, ms } => format!("{name}: {seconds:.2} s of audio, BTFF in {ms:.0} ms"),
        Status::Error(_) => "Analysis failed.".to_string(),
    };
    let timing = match &*status {
        Status::Done { seconds, ms, .. } if *seconds > 0.0 => format!("{:.2}", ms / seconds),
        _ => String::new(),
    };
    html! {
        <main>
            <header>
                <h1>{"BiSELD web"}</h1>
                <p class="tagline">{"Binaural sound event localization and detection — the BTFF feature front end, computed in your browser. Audio never leaves this page."}</p>
            </header>
            <section class="controls">
                <label for="upload">{"Binaural recording: "}</label>
                <input id="upload" type="file" data-testid="upload" accept=".wav,.flac,.ogg,audio/*" onchange={on_file} />
                <span data-testid="backend">{"cpu"}</span>
            </section>
            <p data-testid="analysis-status" data-state={status.state()} aria-live="polite">{msg}</p>
            <p data-testid="timing" data-ms-per-second={timing}></p>
            if let Status::Error(e) = &*status {
                <p class="error" role="alert" data-testid="error">{e.clone()}</p>
            }
            <section class="maps">
                { for (0..btff::N_CHANNELS).map(|c| html! { <SubMap channel={c} feats={(*feats).clone()} /> }) }
            </section>
        </main>
    }
}

#[derive(Debug, Properties, PartialEq)]
pub struct SubMapProps {
    pub channel: usize,
    pub feats: Option<std::rc::Rc<Features>>,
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
            <div class="axis">{format!("0 s … {dur:.2} s")}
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

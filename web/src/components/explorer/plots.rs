//! The explorer's three cue plots on canvases: ITD vs azimuth, ILD vs frequency, N1/N2 vs
//! the median-plane angle, each with the room's curves when the room is on.

use std::rc::Rc;

use biseld::explore::{polar_angle, Rendered, RoomRendered, RoomSweep, SetCues, FFT};
use biseld::hrtf::cues;
use wasm_bindgen::JsCast;
use web_sys::{CanvasRenderingContext2d as Ctx, HtmlCanvasElement};
use yew::prelude::*;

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
    /// An open circle (the room's marks; the anechoic ones are filled).
    fn ring(&self, ctx: &Ctx, x: f64, y: f64, r: f64, color: &str) {
        ctx.set_stroke_style_str(color);
        ctx.set_line_width(1.5);
        ctx.begin_path();
        let _ = ctx.arc(self.px(x), self.py(y), r, 0.0, std::f64::consts::TAU);
        ctx.stroke();
    }
    /// A dashed line (the room's curves; the anechoic ones are solid).
    fn dashed(&self, ctx: &Ctx, pts: &[(f64, f64)], color: &str) {
        set_dash(ctx, &[6.0, 4.0]);
        self.line(ctx, pts, color);
        set_dash(ctx, &[]);
    }
}

fn set_dash(ctx: &Ctx, segments: &[f64]) {
    let a = js_sys::Array::new();
    for v in segments {
        a.push(&wasm_bindgen::JsValue::from_f64(*v));
    }
    let _ = ctx.set_line_dash(&a);
}

/// Colours of the room's marks and of the anechoic ILD (Okabe–Ito; the room's are also
/// dashed or open, so colour is never the only cue).
const ROOM_COLOR: &str = "#E69F00";
const ILD_COLOR: &str = "#009E73";

/// A legend whose first line's top left is at (x, y) px: per entry a short solid or dashed
/// line and its text.
fn legend(ctx: &Ctx, x: f64, y: f64, entries: &[(&str, &str, bool)]) {
    ctx.set_font("11px sans-serif");
    for (k, (text, color, dashed)) in entries.iter().enumerate() {
        let y = y + 10.0 + 14.0 * k as f64;
        ctx.set_fill_style_str("rgba(255,255,255,0.85)");
        ctx.fill_rect(x - 4.0, y - 10.0, 152.0, 14.0);
        set_dash(ctx, if *dashed { &[6.0, 4.0] } else { &[] });
        ctx.set_stroke_style_str(color);
        ctx.set_line_width(2.0);
        ctx.begin_path();
        ctx.move_to(x, y - 3.0);
        ctx.line_to(x + 20.0, y - 3.0);
        ctx.stroke();
        set_dash(ctx, &[]);
        ctx.set_fill_style_str("#222");
        let _ = ctx.fill_text(text, x + 26.0, y + 1.0);
    }
}

fn ctx_of(r: &NodeRef) -> Option<(f64, f64, Ctx)> {
    let c = r.cast::<HtmlCanvasElement>()?;
    let ctx = c.get_context("2d").ok()??.dyn_into::<Ctx>().ok()?;
    Some((f64::from(c.width()), f64::from(c.height()), ctx))
}

/// Marks a canvas with what it was last drawn for (`data-drawn`: "anechoic", or "room RT60 s
/// distance m" and ", curves" once the room's sweep is drawn too): the browser tests wait on it.
fn stamp(r: &NodeRef, what: &str) {
    if let Some(c) = r.cast::<HtmlCanvasElement>() {
        let _ = c.set_attribute("data-drawn", what);
    }
}

fn ticks(v: &[f64], fmt: impl Fn(f64) -> String) -> Vec<(f64, String)> {
    v.iter().map(|x| (*x, fmt(*x))).collect()
}

/// What the plots draw of the room: this direction's render and, once computed, the sweep of
/// the same setting.
#[derive(Clone, Copy)]
struct RoomPlot<'a> {
    now: &'a RoomRendered,
    sweep: Option<&'a RoomSweep>,
}

fn draw_itd(r: &NodeRef, cues: &SetCues, now: &Rendered, room: Option<RoomPlot>) {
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
    if let Some(sw) = room.and_then(|r| r.sweep) {
        let pts: Vec<(f64, f64)> = sw.itd_vs_azimuth.iter().map(|(a, t)| (f64::from(*a), f64::from(*t))).collect();
        p.dashed(&ctx, &pts, ROOM_COLOR);
    }
    p.dot(&ctx, f64::from(now.used.azimuth), f64::from(now.hrir_itd_ms), 6.0, "#D55E00");
    if let Some(room) = room {
        p.ring(&ctx, f64::from(room.now.used.azimuth), f64::from(room.now.brir_itd_ms), 7.0, "#D55E00");
        // Top left: ITDs there would be positive on the left, which no head gives.
        legend(
            &ctx,
            Plot::M.0 + 8.0,
            Plot::M.2 + 2.0,
            &[("anechoic (HRIR pairs)", "#0072B2", false), ("room (BRIR pairs)", ROOM_COLOR, true)],
        );
    }
}

fn draw_ild(r: &NodeRef, now: &Rendered, rate: u32, room: Option<RoomPlot>) {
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
    let curve = |spectrum: &[f32], fft: usize| -> Vec<(f64, f64)> {
        cues::bin_hz(fft, rate)
            .iter()
            .zip(spectrum)
            .filter(|(f, _)| (100.0..=16000.0).contains(*f))
            .map(|(f, d)| (f64::from(*f), f64::from(d.clamp(-30.0, 30.0))))
            .collect()
    };
    p.line(&ctx, &curve(&now.ild_spectrum, FFT), ILD_COLOR);
    if let Some(room) = room {
        p.dashed(&ctx, &curve(&room.now.ild_spectrum, room.now.fft_len), ROOM_COLOR);
        // On the side the curves leave free: below them for a source on the right.
        let y = if room.now.hrir_ild_db >= 0.0 { h - Plot::M.3 - 34.0 } else { Plot::M.2 + 2.0 };
        legend(
            &ctx,
            Plot::M.0 + 8.0,
            y,
            &[("anechoic (HRIR pair)", ILD_COLOR, false), ("room (BRIR pair)", ROOM_COLOR, true)],
        );
    }
}

fn draw_notches(r: &NodeRef, cues: &SetCues, now: &Rendered, room: Option<RoomPlot>) {
    let Some((w, h, ctx)) = ctx_of(r) else { return };
    let p = Plot { w, h, x: (-50.0, 230.0), y: (4000.0, 16000.0), log_x: false };
    p.frame(
        &ctx,
        &ticks(&[-45.0, 0.0, 45.0, 90.0, 135.0, 180.0, 225.0], |x| format!("{x:.0}°")),
        &ticks(&[4000.0, 8000.0, 12000.0, 16000.0], |y| format!("{}k", y / 1000.0)),
        "median-plane angle (0° front, 90° top, 180° back)",
        "notch frequency (Hz)",
    );
    let color = |k: usize| if k == 0 { "#0072B2" } else { "#CC79A7" };
    for (phi, ns) in &cues.notches {
        for (k, n) in ns.iter().take(2).enumerate() {
            p.dot(&ctx, f64::from(*phi), f64::from(n.hz), 3.0, color(k));
        }
    }
    if let Some(sw) = room.and_then(|r| r.sweep) {
        for (phi, ns) in &sw.notches {
            for (k, n) in ns.iter().take(2).enumerate() {
                p.ring(&ctx, f64::from(*phi), f64::from(n.hz), 5.0, color(k));
            }
        }
    }
    ctx.set_fill_style_str("#0072B2");
    let _ = ctx.fill_text("● N1", w - 100.0, 24.0);
    ctx.set_fill_style_str("#CC79A7");
    let _ = ctx.fill_text("● N2", w - 55.0, 24.0);
    if room.is_some() {
        ctx.set_fill_style_str("#222");
        let _ = ctx.fill_text("● anechoic  ○ room", w - 120.0, 38.0);
    }
    if let Some(phi) = polar_angle(now.used) {
        ctx.set_stroke_style_str("#D55E00");
        ctx.set_line_width(2.0);
        ctx.begin_path();
        ctx.move_to(p.px(f64::from(phi)), Plot::M.2);
        ctx.line_to(p.px(f64::from(phi)), h - Plot::M.3);
        ctx.stroke();
    }
}

/// The three cue plots (ITD vs azimuth, ILD vs frequency, N1/N2 vs the median-plane angle).
pub(super) fn cue_plots(itd_ref: NodeRef, ild_ref: NodeRef, notch_ref: NodeRef) -> Html {
    html! {
        <div class="cue-plots">
            <figure><canvas ref={itd_ref} data-testid="explorer-itd-plot" width="380" height="220" role="img"
                aria-label="ITD versus azimuth on the horizontal plane, current direction marked"></canvas>
                <figcaption>{"ITD vs azimuth on the horizontal plane (Fig. 4.2); the dot is this direction's HRIR pair, \
                    the ring and the dashed curve (every 15°) the room's BRIR pairs when the room is on"}</figcaption></figure>
            <figure><canvas ref={ild_ref} data-testid="explorer-ild-plot" width="380" height="220" role="img"
                aria-label="ILD versus frequency at the current direction"></canvas>
                <figcaption>{"ILD vs frequency here (Fig. 4.4; 1/6 octave); dashed: the room's BRIR pair (FFT over the whole BRIR)"}</figcaption></figure>
            <figure><canvas ref={notch_ref} data-testid="explorer-notch-plot" width="380" height="220" role="img"
                aria-label="spectral notches N1 and N2 versus the median-plane angle"></canvas>
                <figcaption>{"N1 (blue) / N2 (pink) vs median-plane angle (Fig. 4.7); the line marks this direction when it is on the median plane; \
                    rings: the room's (left-ear BRIRs; directions whose source lies outside the room are left out)"}</figcaption></figure>
        </div>
    }
}

/// Redraws the three plots when the set's cues, this direction or the room change; each is
/// stamped with what it shows ("anechoic", or the room's setting).
#[hook]
pub(super) fn use_cue_plots(
    refs: &(NodeRef, NodeRef, NodeRef),
    rate: u32,
    set_cues: Rc<Option<SetCues>>,
    rendered: Rc<Option<Result<Rendered, String>>>,
    room: Rc<Option<Result<RoomRendered, String>>>,
    sweep: Option<Rc<RoomSweep>>,
) {
    let (itd_ref, ild_ref, notch_ref) = refs.clone();
    use_effect_with((set_cues, rendered, room, sweep), move |(c, r, room, sw)| {
        if let (Some(c), Some(Ok(r))) = (c.as_ref(), r.as_ref()) {
            let room = match room.as_ref() {
                Some(Ok(now)) => Some(RoomPlot { now, sweep: sw.as_deref().filter(|sw| sw.setting == now.setting) }),
                _ => None,
            };
            draw_itd(&itd_ref, c, r, room);
            draw_ild(&ild_ref, r, rate, room);
            draw_notches(&notch_ref, c, r, room);
            let what = match room {
                Some(RoomPlot { now, sweep }) => {
                    format!("{}{}", now.setting.label(), if sweep.is_some() { ", curves" } else { "" })
                }
                None => "anechoic".into(),
            };
            for n in [&itd_ref, &ild_ref, &notch_ref] {
                stamp(n, &what);
            }
        }
    });
}

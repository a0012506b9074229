//! Canvas drawings of the results: the 3-D DOA sphere, the event timeline and the
//! azimuth/elevation tracks (thesis Fig. 6.7). The geometry (projection, axis mapping) is
//! plain Rust with unit tests; only the `draw_*` functions touch the canvas.

use biseld::data::labels::LabelRow;
use biseld::features::viz::{CLASS_COLORS, CLASS_SHORT};
use biseld::geometry::{cone_of_confusion, Direction};
use biseld::pipeline::accdoa::Event;
use web_sys::CanvasRenderingContext2d as Ctx;

/// The sphere's camera: `yaw` turns the scene about the vertical axis, `pitch` lifts the
/// camera (positive = looking down from above and behind the head). Degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub yaw: f64,
    pub pitch: f64,
}

impl Default for Camera {
    /// Behind and a little above the listener, looking forward: left is left, right is right.
    fn default() -> Self {
        Self { yaw: -25.0, pitch: 20.0 }
    }
}

impl Camera {
    /// Rotates a world vector (x right, y front, z up; docs/CONVENTIONS.md §2) into camera space:
    /// (screen right, depth away from the viewer, screen up).
    pub fn view(&self, v: [f64; 3]) -> [f64; 3] {
        let (sy, cy) = self.yaw.to_radians().sin_cos();
        let (sp, cp) = self.pitch.to_radians().sin_cos();
        let x1 = v[0] * cy - v[1] * sy;
        let y1 = v[0] * sy + v[1] * cy;
        let z1 = v[2];
        [x1, y1 * cp - z1 * sp, y1 * sp + z1 * cp]
    }

    /// Screen position (pixels) and depth of a world vector on a sphere of radius `r`
    /// centred at `(cx, cy)`.
    pub fn project(&self, v: [f64; 3], cx: f64, cy: f64, r: f64) -> (f64, f64, f64) {
        let [x, d, z] = self.view(v);
        (cx + r * x, cy - r * z, d)
    }

    /// Turns the camera by a drag of (dx, dy) pixels or an arrow key step.
    pub fn turn(&mut self, d_yaw: f64, d_pitch: f64) {
        self.yaw = (self.yaw + d_yaw + 540.0).rem_euclid(360.0) - 180.0;
        self.pitch = (self.pitch + d_pitch).clamp(-89.0, 89.0);
    }
}

fn vec_of(d: Direction) -> [f64; 3] {
    let v = d.to_vector();
    [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])]
}

fn clear(ctx: &Ctx, w: f64, h: f64) {
    ctx.clear_rect(0.0, 0.0, w, h);
}

/// Text colour that works on both themes' canvas background (drawn on a white card).
const INK: &str = "#222";
const GRID: &str = "#9a9aa6";

/// The DOA sphere: wireframe (equator, meridians every 30°, ±30°/60° parallels), labelled
/// axes, a head at the centre (nose = front, ears), and every event as a class-coloured
/// marker at its mean direction with its per-frame trail (the last `trail_s` seconds before
/// `time_s`, or the whole event when `time_s` is `None`). Markers behind the sphere's
/// centre plane (seen from the camera) are drawn fainter. With `cones`, each marker also gets
/// its cone of confusion as a dashed ring of its colour ([`cone_of_confusion`]): the
/// directions that ITD and ILD cannot tell from the marker's.
pub fn draw_sphere(ctx: &Ctx, w: f64, h: f64, cam: &Camera, events: &[Event], time_s: Option<f64>, cones: bool) {
    clear(ctx, w, h);
    ctx.set_fill_style_str("#fff");
    ctx.fill_rect(0.0, 0.0, w, h);
    let (cx, cy, r) = (w / 2.0, h / 2.0, 0.42 * w.min(h));
    let line = |pts: &[[f64; 3]], color: &str, width: f64| {
        ctx.set_line_width(width);
        for pair in pts.windows(2) {
            let (x0, y0, d0) = cam.project(pair[0], cx, cy, r);
            let (x1, y1, d1) = cam.project(pair[1], cx, cy, r);
            ctx.set_global_alpha(if d0 + d1 > 0.0 { 0.3 } else { 0.9 });
            ctx.set_stroke_style_str(color);
            ctx.begin_path();
            ctx.move_to(x0, y0);
            ctx.line_to(x1, y1);
            ctx.stroke();
        }
        ctx.set_global_alpha(1.0);
    };
    // Parallels and meridians.
    for el in [-60.0f32, -30.0, 0.0, 30.0, 60.0] {
        let pts: Vec<[f64; 3]> = (0..=72).map(|i| vec_of(Direction::new(i as f32 * 5.0, el))).collect();
        line(&pts, GRID, if el == 0.0 { 1.6 } else { 0.7 });
    }
    for az in (0..12).map(|i| i as f32 * 30.0) {
        let pts: Vec<[f64; 3]> = (0..=36).map(|i| vec_of(Direction::new(az, -90.0 + i as f32 * 5.0))).collect();
        line(&pts, GRID, if az == 0.0 || az == 180.0 { 1.4 } else { 0.6 });
    }
    // Axis labels.
    ctx.set_font("12px system-ui, sans-serif");
    ctx.set_fill_style_str(INK);
    for (label, d) in [
        ("front", Direction::new(0.0, 0.0)),
        ("back", Direction::new(180.0, 0.0)),
        ("left", Direction::new(-90.0, 0.0)),
        ("right", Direction::new(90.0, 0.0)),
        ("up", Direction::new(0.0, 90.0)),
        ("down", Direction::new(0.0, -90.0)),
    ] {
        let (x, y, _) = cam.project(vec_of(d), cx, cy, r * 1.12);
        let _ = ctx.fill_text(label, x - 12.0, y + 4.0);
    }
    draw_head(ctx, cam, cx, cy, r);
    // Events.
    for e in events {
        let c = usize::from(e.class).min(11);
        let (s, end) = e.span_s();
        let track: Vec<&(u32, Direction)> = match time_s {
            None => e.track.iter().collect(),
            Some(t) => {
                if t < f64::from(s) || t >= f64::from(end) {
                    continue;
                }
                e.track
                    .iter()
                    .filter(|(f, _)| (f64::from(*f) * 0.1 - t).abs() <= 1.0 && f64::from(*f) * 0.1 <= t)
                    .collect()
            }
        };
        let pts: Vec<[f64; 3]> = track.iter().map(|(_, d)| vec_of(*d)).collect();
        line(&pts, CLASS_COLORS[c], 2.0);
        let head = match time_s {
            None => e.direction,
            Some(_) => track.last().map_or(e.direction, |(_, d)| *d),
        };
        if cones {
            let mut ring: Vec<[f64; 3]> = cone_of_confusion(head, 72).into_iter().map(vec_of).collect();
            ring.push(ring[0]);
            for dash in ring.windows(2).step_by(2) {
                line(dash, CLASS_COLORS[c], 1.2);
            }
        }
        let (x, y, d) = cam.project(vec_of(head), cx, cy, r);
        ctx.set_global_alpha(if d > 0.0 { 0.45 } else { 1.0 });
        ctx.set_fill_style_str(CLASS_COLORS[c]);
        ctx.set_stroke_style_str(INK);
        ctx.set_line_width(1.0);
        ctx.begin_path();
        let _ = ctx.arc(x, y, 7.0, 0.0, std::f64::consts::TAU);
        ctx.fill();
        ctx.stroke();
        ctx.set_fill_style_str(INK);
        let _ = ctx.fill_text(CLASS_SHORT[c], x + 9.0, y - 6.0);
        ctx.set_global_alpha(1.0);
    }
}

/// The head at the sphere's centre: a disc, a nose towards the front, two ears.
fn draw_head(ctx: &Ctx, cam: &Camera, cx: f64, cy: f64, r: f64) {
    let hr = 0.16;
    let (hx, hy, _) = cam.project([0.0, 0.0, 0.0], cx, cy, r);
    ctx.set_fill_style_str("#d9c2a7");
    ctx.set_stroke_style_str("#6b5a48");
    ctx.set_line_width(1.5);
    ctx.begin_path();
    let _ = ctx.arc(hx, hy, hr * r, 0.0, std::f64::consts::TAU);
    ctx.fill();
    ctx.stroke();
    let (nx, ny, _) = cam.project([0.0, hr * 1.7, 0.0], cx, cy, r);
    let (lx, ly, _) = cam.project([-hr * 0.45, hr * 0.85, 0.0], cx, cy, r);
    let (rx, ry, _) = cam.project([hr * 0.45, hr * 0.85, 0.0], cx, cy, r);
    ctx.begin_path();
    ctx.move_to(lx, ly);
    ctx.line_to(nx, ny);
    ctx.line_to(rx, ry);
    ctx.close_path();
    ctx.fill();
    ctx.stroke();
    for side in [-1.0, 1.0] {
        let (ex, ey, _) = cam.project([side * hr * 1.05, 0.0, 0.0], cx, cy, r);
        ctx.begin_path();
        let _ = ctx.ellipse(ex, ey, 0.035 * r, 0.07 * r, 0.0, 0.0, std::f64::consts::TAU);
        ctx.fill();
        ctx.stroke();
    }
}

/// Horizontal layout of the timeline and tracks: `left` pixels of labels, then time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeAxis {
    pub left: f64,
    pub width: f64,
    pub duration_s: f64,
}

impl TimeAxis {
    pub fn x(&self, t: f64) -> f64 {
        let d = if self.duration_s > 0.0 { self.duration_s } else { 1.0 };
        self.left + (t / d).clamp(0.0, 1.0) * (self.width - self.left)
    }

    /// Tick spacing in seconds: about eight ticks over the duration, a 1-2-5 step.
    pub fn tick_s(&self) -> f64 {
        let raw = (self.duration_s / 8.0).max(0.1);
        let p = 10f64.powf(raw.log10().floor());
        [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * p).find(|s| *s >= raw).unwrap_or(10.0 * p)
    }
}

fn time_ticks(ctx: &Ctx, ax: &TimeAxis, h: f64) {
    ctx.set_font("11px system-ui, sans-serif");
    ctx.set_fill_style_str(INK);
    ctx.set_stroke_style_str("#ddd");
    ctx.set_line_width(1.0);
    let step = ax.tick_s();
    let mut t = 0.0;
    while t <= ax.duration_s + 1e-9 {
        let x = ax.x(t);
        ctx.begin_path();
        ctx.move_to(x, 0.0);
        ctx.line_to(x, h - 14.0);
        ctx.stroke();
        let _ = ctx.fill_text(&format!("{t:.0} s"), x - 8.0, h - 2.0);
        t += step;
    }
}

/// Reference label rows grouped into (class, start frame, end frame) spans.
pub fn reference_spans(rows: &[LabelRow]) -> Vec<(usize, u32, u32)> {
    let mut frames: Vec<(usize, u32)> = rows.iter().map(|r| (usize::from(r.class), r.frame)).collect();
    frames.sort_unstable();
    frames.dedup();
    let mut out: Vec<(usize, u32, u32)> = Vec::new();
    for (c, f) in frames {
        match out.last_mut() {
            Some((lc, _, end)) if *lc == c && *end == f => *end = f + 1,
            _ => out.push((c, f, f + 1)),
        }
    }
    out
}

/// The event timeline: one row per class; the reference (grey, upper half of a row) when
/// known and the detections (class colour, lower half).
pub fn draw_timeline(ctx: &Ctx, w: f64, h: f64, duration_s: f64, events: &[Event], reference: Option<&[LabelRow]>) {
    clear(ctx, w, h);
    ctx.set_fill_style_str("#fff");
    ctx.fill_rect(0.0, 0.0, w, h);
    let ax = TimeAxis { left: 110.0, width: w - 6.0, duration_s };
    let row_h = (h - 16.0) / 12.0;
    time_ticks(ctx, &ax, h);
    ctx.set_font("11px system-ui, sans-serif");
    for c in 0..12 {
        let y = c as f64 * row_h;
        ctx.set_fill_style_str(INK);
        let _ = ctx.fill_text(biseld::CLASS_NAMES[c], 2.0, y + row_h * 0.7);
    }
    if let Some(rows) = reference {
        ctx.set_fill_style_str("#8c8c96");
        for (c, s, e) in reference_spans(rows) {
            let y = c as f64 * row_h;
            let (x0, x1) = (ax.x(f64::from(s) * 0.1), ax.x(f64::from(e) * 0.1));
            ctx.fill_rect(x0, y + 1.0, (x1 - x0).max(1.0), row_h * 0.42);
        }
    }
    for e in events {
        let c = usize::from(e.class).min(11);
        let y = c as f64 * row_h + row_h * 0.5;
        let (s, end) = e.span_s();
        let (x0, x1) = (ax.x(f64::from(s)), ax.x(f64::from(end)));
        ctx.set_fill_style_str(CLASS_COLORS[c]);
        ctx.fill_rect(x0, y, (x1 - x0).max(1.0), row_h * 0.42);
    }
}

/// Azimuth (`elevation == false`) or elevation track over time: detections per frame as
/// class-coloured dots, the reference as grey squares.
pub fn draw_track(
    ctx: &Ctx,
    w: f64,
    h: f64,
    duration_s: f64,
    events: &[Event],
    reference: Option<&[LabelRow]>,
    elevation: bool,
) {
    clear(ctx, w, h);
    ctx.set_fill_style_str("#fff");
    ctx.fill_rect(0.0, 0.0, w, h);
    let ax = TimeAxis { left: 110.0, width: w - 6.0, duration_s };
    let (lo, hi) = if elevation { (-90.0, 90.0) } else { (-180.0, 180.0) };
    let plot_h = h - 16.0;
    let y_of = |v: f64| 4.0 + (hi - v) / (hi - lo) * (plot_h - 8.0);
    time_ticks(ctx, &ax, h);
    ctx.set_font("11px system-ui, sans-serif");
    ctx.set_fill_style_str(INK);
    let _ = ctx.fill_text(if elevation { "elevation (°)" } else { "azimuth (°)" }, 2.0, 14.0);
    let step = if elevation { 45.0 } else { 90.0 };
    let mut v = lo;
    while v <= hi + 1e-9 {
        let y = y_of(v);
        ctx.set_stroke_style_str("#e4e4e8");
        ctx.begin_path();
        ctx.move_to(ax.left, y);
        ctx.line_to(ax.width, y);
        ctx.stroke();
        let _ = ctx.fill_text(&format!("{v:.0}"), ax.left - 30.0, y + 4.0);
        v += step;
    }
    if let Some(rows) = reference {
        ctx.set_fill_style_str("#8c8c96");
        for r in rows {
            let val = if elevation { r.elevation } else { r.azimuth };
            ctx.fill_rect(ax.x(f64::from(r.frame) * 0.1 + 0.05) - 2.0, y_of(f64::from(val)) - 2.0, 4.0, 4.0);
        }
    }
    for e in events {
        let c = usize::from(e.class).min(11);
        ctx.set_fill_style_str(CLASS_COLORS[c]);
        for (f, d) in &e.track {
            let val = f64::from(if elevation { d.elevation } else { d.azimuth });
            ctx.begin_path();
            let _ = ctx.arc(ax.x(f64::from(*f) * 0.1 + 0.05), y_of(val), 2.2, 0.0, std::f64::consts::TAU);
            ctx.fill();
        }
    }
}

#[cfg(test)]
mod tests {

    /// The event list's swatches are CSS classes (the CSP forbids inline styles): their
    /// colours in style.css are the class colours the canvases use.
    #[test]
    fn swatch_classes_match_the_class_colours() {
        let css = include_str!("../style.css");
        for (i, c) in CLASS_COLORS.iter().enumerate() {
            assert!(css.contains(&format!(".swatch.c{i} {{ background: {c}; }}")), "class {i}");
        }
    }

    use super::*;

    #[test]
    fn camera_without_rotation_sees_front_as_depth_and_up_as_up() {
        let cam = Camera { yaw: 0.0, pitch: 0.0 };
        let v = cam.view([0.0, 1.0, 0.0]);
        assert!((v[1] - 1.0).abs() < 1e-12 && v[0].abs() < 1e-12 && v[2].abs() < 1e-12);
        let (x, y, _) = cam.project([1.0, 0.0, 0.0], 100.0, 100.0, 50.0);
        assert!((x - 150.0).abs() < 1e-9 && (y - 100.0).abs() < 1e-9, "right ear to the right");
        let (_, y, _) = cam.project([0.0, 0.0, 1.0], 100.0, 100.0, 50.0);
        assert!((y - 50.0).abs() < 1e-9, "top is up on the screen");
    }

    #[test]
    fn camera_from_above_puts_the_front_higher_and_keeps_lengths() {
        let cam = Camera { yaw: 30.0, pitch: 40.0 };
        let front = cam.view([0.0, 1.0, 0.0]);
        assert!(front[2] > 0.0);
        for v in [[1.0, 0.0, 0.0], [0.3, -0.4, 0.866], [0.0, 0.0, -1.0]] {
            let r = cam.view(v);
            let n: f64 = r.iter().map(|x| x * x).sum::<f64>().sqrt();
            let n0: f64 = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            assert!((n - n0).abs() < 1e-9, "a rotation keeps lengths");
        }
        let mut c = Camera::default();
        c.turn(400.0, 200.0);
        assert!((-180.0..180.0).contains(&c.yaw) && c.pitch <= 89.0);
    }

    #[test]
    fn reference_rows_become_spans_per_class() {
        let rows = [
            LabelRow::new(0, 3, 10.0, 0.0),
            LabelRow::new(1, 3, 10.0, 0.0),
            LabelRow::new(2, 3, 10.0, 0.0),
            LabelRow::new(5, 3, 10.0, 0.0),
            LabelRow::new(1, 0, -30.0, 0.0),
        ];
        assert_eq!(reference_spans(&rows), vec![(0, 1, 2), (3, 0, 3), (3, 5, 6)]);
    }

    #[test]
    fn ticks_follow_1_2_5() {
        assert_eq!(TimeAxis { left: 0.0, width: 100.0, duration_s: 60.0 }.tick_s(), 10.0);
        assert_eq!(TimeAxis { left: 0.0, width: 100.0, duration_s: 10.0 }.tick_s(), 2.0);
        assert!((TimeAxis { left: 0.0, width: 100.0, duration_s: 0.0 }.tick_s() - 0.1).abs() < 1e-12);
    }
}

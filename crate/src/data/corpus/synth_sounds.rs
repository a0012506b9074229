//! Procedural sound synthesis for the classes that the registries' recordings cover thinly
//! (knock, baby, dog, alarms/sirens, …) and for urban ambiences (traffic, babble).
//!
//! Every generator is seeded and deterministic. A *setting* seed fixes the sound's
//! character (a dog's size, a siren's type and pitch, a door's resonances): clips rendered
//! from one setting are variants of one source and share one family (and one split). The
//! *variant* seed changes only timing, small pitch deviations and the noise realization.
//! Output: mono, 32 kHz, exactly [`EVENT_SAMPLES`] samples, content reaching up to
//! 16 kHz (oscillators are band-limited with PolyBLEP), not level-normalized.

use std::f64::consts::{PI, TAU};

use super::EVENT_SAMPLES;
use crate::rng::{mix64, Rng};

const SR: f64 = 32_000.0;
const N: usize = EVENT_SAMPLES;

/// What a generator makes. `class()` is its class index (docs/CONVENTIONS.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SynthKind {
    /// Sirens (wail, yelp, hi-lo), beepers, mechanical alarm bells.
    Alarm,
    /// Infant crying bouts.
    Baby,
    /// Coughs (explosive burst, then a voiced/noisy decay).
    Cough,
    /// Breaking glass and falling objects.
    Crash,
    /// Dog barks.
    Dog,
    FemaleScream,
    /// Crackling fire.
    Fire,
    /// Knocking on a door or table.
    Knock,
    MaleScream,
    /// Telephone rings: bells, electronic warbles, melodic ringtones.
    Phone,
}

impl SynthKind {
    pub const ALL: [SynthKind; 10] = [
        SynthKind::Alarm,
        SynthKind::Baby,
        SynthKind::Cough,
        SynthKind::Crash,
        SynthKind::Dog,
        SynthKind::FemaleScream,
        SynthKind::Fire,
        SynthKind::Knock,
        SynthKind::MaleScream,
        SynthKind::Phone,
    ];

    /// Class index (docs/CONVENTIONS.md §3).
    pub fn class(self) -> usize {
        match self {
            SynthKind::Alarm => 0,
            SynthKind::Baby => 1,
            SynthKind::Cough => 2,
            SynthKind::Crash => 3,
            SynthKind::Dog => 4,
            SynthKind::FemaleScream => 5,
            SynthKind::Fire => 7,
            SynthKind::Knock => 8,
            SynthKind::MaleScream => 9,
            SynthKind::Phone => 11,
        }
    }

    /// The generator for a class, if there is one (none for the speech classes).
    pub fn for_class(class: usize) -> Option<SynthKind> {
        Self::ALL.into_iter().find(|k| k.class() == class)
    }

    /// Short name used in ids and recipes.
    pub fn name(self) -> &'static str {
        match self {
            SynthKind::Alarm => "alarm",
            SynthKind::Baby => "baby",
            SynthKind::Cough => "cough",
            SynthKind::Crash => "crash",
            SynthKind::Dog => "dog",
            SynthKind::FemaleScream => "female_scream",
            SynthKind::Fire => "fire",
            SynthKind::Knock => "knock",
            SynthKind::MaleScream => "male_scream",
            SynthKind::Phone => "phone",
        }
    }

    /// Renders one 5-s clip of this kind for a setting and a variant.
    pub fn render(self, setting: u64, variant: u64) -> Vec<f32> {
        let mut ps = Rng::new(mix64(setting ^ 0x5E77_1A6E ^ (self.class() as u64) << 40));
        let mut vr = Rng::new(mix64(mix64(setting) ^ variant.wrapping_mul(0x9E37_79B9)));
        let mut out = match self {
            SynthKind::Alarm => alarm(&mut ps, &mut vr),
            SynthKind::Baby => baby(&mut ps, &mut vr),
            SynthKind::Cough => cough(&mut ps, &mut vr),
            SynthKind::Crash => crash(&mut ps, &mut vr),
            SynthKind::Dog => dog(&mut ps, &mut vr),
            SynthKind::FemaleScream => scream(&mut ps, &mut vr, true),
            SynthKind::Fire => fire(&mut ps, &mut vr),
            SynthKind::Knock => knock(&mut ps, &mut vr),
            SynthKind::MaleScream => scream(&mut ps, &mut vr, false),
            SynthKind::Phone => phone(&mut ps, &mut vr),
        };
        out.resize(N, 0.0);
        for v in &mut out {
            if !v.is_finite() {
                *v = 0.0;
            }
        }
        out
    }
}

// ---------------------------------------------------------------- primitives

/// A biquad filter (RBJ cookbook), f64 state.
#[derive(Debug, Clone)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    z: [f64; 2],
}

impl Biquad {
    fn new(b0: f64, b1: f64, b2: f64, a0: f64, a1: f64, a2: f64) -> Self {
        Self { b: [b0 / a0, b1 / a0, b2 / a0], a: [a1 / a0, a2 / a0], z: [0.0; 2] }
    }
    fn w(f: f64) -> (f64, f64) {
        let w0 = TAU * f.clamp(10.0, SR * 0.49) / SR;
        (w0.cos(), w0.sin())
    }
    fn bandpass(f: f64, q: f64) -> Self {
        let (c, s) = Self::w(f);
        let al = s / (2.0 * q);
        Self::new(al, 0.0, -al, 1.0 + al, -2.0 * c, 1.0 - al)
    }
    fn lowpass(f: f64, q: f64) -> Self {
        let (c, s) = Self::w(f);
        let al = s / (2.0 * q);
        Self::new((1.0 - c) / 2.0, 1.0 - c, (1.0 - c) / 2.0, 1.0 + al, -2.0 * c, 1.0 - al)
    }
    fn highpass(f: f64, q: f64) -> Self {
        let (c, s) = Self::w(f);
        let al = s / (2.0 * q);
        Self::new((1.0 + c) / 2.0, -(1.0 + c), (1.0 + c) / 2.0, 1.0 + al, -2.0 * c, 1.0 - al)
    }
    #[inline]
    fn run(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[1] * y;
        y
    }
}

fn filt(x: &mut [f32], mut f: Biquad) {
    for v in x.iter_mut() {
        *v = f.run(f64::from(*v)) as f32;
    }
}

#[inline]
fn poly_blep(t: f64, dt: f64) -> f64 {
    if t < dt {
        let t = t / dt;
        t + t - t * t - 1.0
    } else if t > 1.0 - dt {
        let t = (t - 1.0) / dt;
        t * t + t + t + 1.0
    } else {
        0.0
    }
}

/// Band-limited sawtooth (PolyBLEP) following a per-sample frequency track (Hz).
fn saw(f0: &[f64], phase0: f64) -> Vec<f32> {
    let mut ph = phase0.rem_euclid(1.0);
    f0.iter()
        .map(|&f| {
            let dt = (f / SR).clamp(0.0, 0.45);
            let v = 2.0 * ph - 1.0 - poly_blep(ph, dt);
            ph += dt;
            if ph >= 1.0 {
                ph -= 1.0;
            }
            v as f32
        })
        .collect()
}

/// Band-limited square wave (PolyBLEP) following a frequency track.
fn square(f0: &[f64], phase0: f64) -> Vec<f32> {
    let mut ph = phase0.rem_euclid(1.0);
    f0.iter()
        .map(|&f| {
            let dt = (f / SR).clamp(0.0, 0.45);
            let mut v = if ph < 0.5 { 1.0 } else { -1.0 };
            v += poly_blep(ph, dt);
            v -= poly_blep((ph + 0.5).rem_euclid(1.0), dt);
            ph += dt;
            if ph >= 1.0 {
                ph -= 1.0;
            }
            v as f32
        })
        .collect()
}

fn secs(t: f64) -> usize {
    (t.max(0.0) * SR).round() as usize
}

/// Adds `src · gain` into `out` from sample `at` (clipped at the end).
fn add_at(out: &mut [f32], at: usize, src: &[f32], gain: f32) {
    for (o, s) in out.iter_mut().skip(at).zip(src) {
        *o += s * gain;
    }
}

/// Adds a damped sinusoid (one resonant mode) starting at sample `at`.
fn add_mode(out: &mut [f32], at: usize, f: f64, tau: f64, amp: f64, phase: f64) {
    if f >= SR * 0.48 || amp == 0.0 {
        return;
    }
    let len = secs(tau * 7.0).min(out.len().saturating_sub(at));
    let (dc, ds) = ((TAU * f / SR).cos(), (TAU * f / SR).sin());
    let (mut c, mut s) = (phase.cos(), phase.sin());
    let decay = (-1.0 / (tau * SR)).exp();
    let mut a = amp;
    for o in out.iter_mut().skip(at).take(len) {
        *o += (a * s) as f32;
        let nc = c * dc - s * ds;
        s = s * dc + c * ds;
        c = nc;
        a *= decay;
    }
}

/// A noise burst: attack (s), then exponential decay `tau` (s), shaped by `filter`.
fn noise_burst(seed: u64, attack: f64, tau: f64, filter: Option<Biquad>) -> Vec<f32> {
    let rng = &mut Rng::new(seed);
    let len = secs(attack + tau * 6.0).max(1);
    let na = secs(attack).max(1);
    let mut x: Vec<f32> = (0..len)
        .map(|i| {
            let e = if i < na { i as f64 / na as f64 } else { (-((i - na) as f64) / (tau * SR)).exp() };
            (f64::from(rng.noise()) * e) as f32
        })
        .collect();
    if let Some(f) = filter {
        filt(&mut x, f);
    }
    x
}

/// Attack–sustain–release envelope of `len` samples.
fn envelope(len: usize, attack: f64, release: f64) -> Vec<f64> {
    let na = secs(attack).max(1);
    let nr = secs(release).max(1);
    (0..len)
        .map(|i| {
            let a = (i as f64 / na as f64).min(1.0);
            let r = ((len - i) as f64 / nr as f64).min(1.0);
            (a * r).max(0.0)
        })
        .collect()
}

/// A source-filter voice: a band-limited sawtooth at `f0` plus breath noise, through
/// parallel formant resonators `(freq, Q, gain)`, with amplitude envelope `env`.
fn voiced(f0: &[f64], env: &[f64], formants: &[(f64, f64, f64)], breath: f64, rng: &mut Rng) -> Vec<f32> {
    let src = saw(f0, rng.f64());
    let mut filters: Vec<(Biquad, f64)> = formants.iter().map(|&(f, q, g)| (Biquad::bandpass(f, q), g)).collect();
    let mut hp = Biquad::highpass(60.0, 0.7);
    src.iter()
        .zip(env)
        .map(|(&s, &e)| {
            let x = (f64::from(s) * (1.0 - breath) + f64::from(rng.noise()) * breath) * e;
            let y: f64 = filters.iter_mut().map(|(f, g)| f.run(x) * *g).sum();
            hp.run(y) as f32
        })
        .collect()
}

/// A smooth pitch contour over `len` samples: rises from `start` to `peak` at `peak_at`
/// (fraction), falls to `end`, with vibrato and slow random jitter.
#[allow(clippy::too_many_arguments)] // one call per voice, each argument a named shape parameter
fn contour(
    len: usize,
    start: f64,
    peak: f64,
    end: f64,
    peak_at: f64,
    vib_hz: f64,
    vib_depth: f64,
    jitter: f64,
    rng: &mut Rng,
) -> Vec<f64> {
    let mut drift = 0.0f64;
    let ph = rng.f64() * TAU;
    (0..len)
        .map(|i| {
            let t = i as f64 / len.max(1) as f64;
            let base = if t < peak_at {
                let u = t / peak_at.max(1e-6);
                start + (peak - start) * (0.5 - 0.5 * (PI * u).cos())
            } else {
                let u = (t - peak_at) / (1.0 - peak_at).max(1e-6);
                peak + (end - peak) * (0.5 - 0.5 * (PI * u).cos())
            };
            drift = 0.999 * drift + jitter * rng.normal() * 0.045;
            let vib = 1.0 + vib_depth * (TAU * vib_hz * i as f64 / SR + ph).sin();
            (base * vib * (1.0 + drift)).max(30.0)
        })
        .collect()
}

/// A random start so that `dur` seconds fit in the 5-s clip (leaving ≥ 0.1 s at the end).
fn start_for(vr: &mut Rng, dur: f64) -> f64 {
    let room = (5.0 - dur - 0.1).max(0.0);
    vr.range(0.0, room.min(1.2))
}

// ---------------------------------------------------------------- generators

fn alarm(ps: &mut Rng, vr: &mut Rng) -> Vec<f32> {
    let mut out = vec![0.0f32; N];
    let kind = ps.int(0, 4);
    let dur = vr.range(3.0, 4.8);
    let t0 = start_for(vr, dur);
    let len = secs(dur);
    match kind {
        0..=2 => {
            let f_lo = ps.range(450.0, 850.0);
            let f_hi = f_lo * ps.range(1.5, 2.2);
            let period = if kind == 0 { ps.range(2.0, 5.0) } else { ps.range(0.15, 0.4) };
            let step = ps.range(0.3, 0.7);
            let phase = vr.f64();
            let f0: Vec<f64> = (0..len)
                .map(|i| {
                    let t = i as f64 / SR;
                    match kind {
                        0 => f_lo + (f_hi - f_lo) * (0.5 - 0.5 * (TAU * (t / period + phase)).cos()),
                        1 => f_lo + (f_hi - f_lo) * (t / period + phase).fract(),
                        _ => {
                            if ((t / step) as usize).is_multiple_of(2) {
                                f_lo
                            } else {
                                f_lo * ps_ratio(f_hi / f_lo)
                            }
                        }
                    }
                })
                .collect();
            let mut x = if ps.chance(0.5) { square(&f0, 0.0) } else { saw(&f0, 0.0) };
            // Horn/loudspeaker colour: a resonance and a gentle top roll-off.
            let mut horn = Biquad::bandpass(ps.range(1200.0, 3000.0), 1.2);
            let mix = ps.range(0.3, 0.7);
            for v in x.iter_mut() {
                let h = horn.run(f64::from(*v));
                *v = (f64::from(*v) * (1.0 - mix) + h * mix * 2.0) as f32;
            }
            filt(&mut x, Biquad::lowpass(ps.range(9000.0, 15000.0), 0.7));
            let env = envelope(len, 0.05, 0.1);
            for (v, e) in x.iter_mut().zip(&env) {
                *v *= *e as f32;
            }
            add_at(&mut out, secs(t0), &x, 0.5);
        }
        3 => {
            // Beeper: groups of square-wave beeps (alarm clock, smoke detector, truck reversing).
            let f = ps.range(1800.0, 4200.0);
            let on = ps.range(0.06, 0.5);
            let off = ps.range(0.05, 0.3);
            let group = ps.int(1, 4);
            let gap = ps.range(0.3, 1.0);
            let mut t = t0;
            let end = t0 + dur;
            'outer: while t < end {
                for _ in 0..group {
                    if t + on > end {
                        break 'outer;
                    }
                    let n = secs(on);
                    let f0 = vec![f * (1.0 + 0.002 * vr.normal()); n];
                    let mut x = square(&f0, 0.0);
                    let env = envelope(n, 0.003, 0.005);
                    for (v, e) in x.iter_mut().zip(&env) {
                        *v *= *e as f32;
                    }
                    add_at(&mut out, secs(t), &x, 0.4);
                    t += on + off;
                }
                t += gap;
            }
            filt(&mut out, Biquad::lowpass(14000.0, 0.7));
        }
        _ => {
            // Mechanical bell: a clapper striking a bell 12–25 times a second.
            let fb = ps.range(900.0, 2600.0);
            let rate = ps.range(12.0, 25.0);
            let tau = ps.range(0.12, 0.4);
            let ratios = [1.0, 2.32, 4.25, 6.63, 9.38];
            let mut t = t0;
            while t < t0 + dur {
                let a = 0.25 * (1.0 + 0.15 * vr.normal());
                for (k, r) in ratios.iter().enumerate() {
                    add_mode(
                        &mut out,
                        secs(t),
                        fb * r,
                        tau / (1.0 + k as f64 * 0.8),
                        a / (1.0 + k as f64 * 0.6),
                        vr.f64() * TAU,
                    );
                }
                let click = noise_burst(vr.next_u64(), 0.0005, 0.002, Some(Biquad::highpass(3000.0, 0.7)));
                add_at(&mut out, secs(t), &click, 0.2);
                t += 1.0 / rate * (1.0 + 0.03 * vr.normal());
            }
        }
    }
    out
}

/// The hi-lo siren's second tone is a fixed musical ratio of the first.
fn ps_ratio(r: f64) -> f64 {
    r.clamp(1.15, 1.5)
}

fn baby(ps: &mut Rng, vr: &mut Rng) -> Vec<f32> {
    let mut out = vec![0.0f32; N];
    let f_base = ps.range(330.0, 560.0);
    let fm = [ps.range(900.0, 1400.0), ps.range(1900.0, 3100.0), ps.range(3800.0, 5200.0), ps.range(6500.0, 9000.0)];
    let rough = ps.range(0.0, 0.3);
    let total = vr.range(2.5, 4.6);
    let mut t = start_for(vr, total);
    let end = t + total;
    while t < end - 0.3 {
        let bout = vr.range(0.4, 1.4).min(end - t);
        let len = secs(bout);
        let rise = vr.range(1.05, 1.45);
        let f0 = contour(
            len,
            f_base * vr.range(0.85, 1.05),
            f_base * rise,
            f_base * vr.range(0.7, 0.95),
            vr.range(0.2, 0.6),
            vr.range(5.0, 9.0),
            0.02,
            1.0 + rough * 3.0,
            vr,
        );
        let env = envelope(len, 0.06, 0.12);
        let formants =
            [(fm[0], 4.0, 1.0), (fm[1], 5.0, 0.7), (fm[2], 6.0, 0.35), (fm[3], 5.0, 0.15), (12000.0, 2.0, 0.05)];
        let x = voiced(&f0, &env, &formants, 0.08 + rough * 0.3, vr);
        add_at(&mut out, secs(t), &x, 0.6);
        t += bout;
        // Inhalation: a short soft noisy gasp, then a gap.
        let gap = vr.range(0.15, 0.55);
        if vr.chance(0.6) {
            let gasp =
                noise_burst(vr.next_u64(), 0.05, gap * 0.25, Some(Biquad::bandpass(ps.range(1500.0, 4000.0), 1.5)));
            add_at(&mut out, secs(t + 0.03), &gasp, 0.08);
        }
        t += gap;
    }
    out
}

fn cough(ps: &mut Rng, vr: &mut Rng) -> Vec<f32> {
    let mut out = vec![0.0f32; N];
    let female = ps.chance(0.5);
    let f0 = if female { ps.range(180.0, 300.0) } else { ps.range(90.0, 170.0) };
    let scale = if female { 1.15 } else { 1.0 };
    let fm = [ps.range(450.0, 800.0) * scale, ps.range(1100.0, 1800.0) * scale, ps.range(2300.0, 3200.0) * scale];
    let count = ps.int(1, 4);
    let spacing = ps.range(0.25, 0.7);
    let wet = ps.range(0.2, 0.7);
    let mut t = start_for(vr, count as f64 * spacing + 0.4);
    for _ in 0..count {
        // Explosive phase: broadband burst.
        let mut burst = noise_burst(vr.next_u64(), 0.004, vr.range(0.02, 0.05), None);
        let mut pre = burst.clone();
        filt(&mut pre, Biquad::highpass(250.0, 0.7));
        let mut f1 = Biquad::bandpass(fm[0], 2.0);
        let mut f2 = Biquad::bandpass(fm[1], 2.5);
        let mut f3 = Biquad::bandpass(fm[2], 3.0);
        for (b, p) in burst.iter_mut().zip(&pre) {
            let x = f64::from(*p);
            *b = (f1.run(x) * 1.2 + f2.run(x) * 0.9 + f3.run(x) * 0.6 + x * 0.35) as f32;
        }
        add_at(&mut out, secs(t), &burst, 1.0);
        // Intermediate voiced/noisy phase.
        let dur = vr.range(0.12, 0.3);
        let len = secs(dur);
        let track = contour(len, f0 * 1.2, f0 * 1.1, f0 * 0.8, 0.2, 0.0, 0.0, 2.0, vr);
        let env: Vec<f64> = (0..len).map(|i| (-(i as f64) / (len as f64 * 0.35)).exp()).collect();
        let formants = [(fm[0], 3.0, 1.0), (fm[1], 4.0, 0.6), (fm[2], 4.0, 0.3), (6000.0, 1.5, 0.1)];
        let v = voiced(&track, &env, &formants, wet, vr);
        add_at(&mut out, secs(t + 0.02), &v, 0.5);
        t += spacing * vr.range(0.8, 1.2);
    }
    out
}

fn crash(ps: &mut Rng, vr: &mut Rng) -> Vec<f32> {
    let mut out = vec![0.0f32; N];
    let glass = ps.chance(0.5);
    let t0 = start_for(vr, 2.0);
    if glass {
        // Impact burst, then shards: short high-pitched rings spread over a second.
        let impact = noise_burst(
            vr.next_u64(),
            0.001,
            ps.range(0.01, 0.04),
            Some(Biquad::highpass(ps.range(500.0, 2000.0), 0.7)),
        );
        add_at(&mut out, secs(t0), &impact, 1.0);
        let shards = ps.int(30, 120);
        let spread = ps.range(0.15, 0.8);
        let f_lo = ps.range(1800.0, 4000.0);
        let f_hi = ps.range(9000.0, 15000.0);
        for _ in 0..shards {
            let dt = -spread * vr.f64().max(1e-9).ln() * 0.5;
            let at = secs(t0 + dt.min(2.5));
            let f = vr.log_range(f_lo, f_hi);
            let a = 0.15 * vr.log_range(0.05, 1.0) * (-dt / spread).exp().max(0.1);
            add_mode(&mut out, at, f, vr.range(0.005, 0.06), a, vr.f64() * TAU);
            if vr.chance(0.3) {
                add_mode(&mut out, at, f * vr.range(1.4, 2.8), vr.range(0.003, 0.03), a * 0.5, vr.f64() * TAU);
            }
        }
        // Bounces of bigger pieces.
        for _ in 0..ps.int(1, 4) {
            let at = t0 + vr.range(0.1, 1.2);
            let b = noise_burst(vr.next_u64(), 0.0005, 0.01, Some(Biquad::highpass(2500.0, 0.7)));
            add_at(&mut out, secs(at), &b, 0.3);
        }
    } else {
        // Falling objects: several impacts with low and mid resonances and debris.
        let impacts = ps.int(2, 7);
        let base = ps.range(120.0, 600.0);
        let tau = ps.range(0.05, 0.35);
        let mut t = t0;
        for k in 0..impacts {
            let a = if k == 0 { 1.0 } else { vr.range(0.2, 0.8) };
            let lp = vr.range(3000.0, 14000.0);
            let b = noise_burst(vr.next_u64(), 0.002, vr.range(0.03, 0.15), Some(Biquad::lowpass(lp, 0.7)));
            add_at(&mut out, secs(t), &b, a as f32);
            for m in 0..6 {
                let f = base * (1.0 + m as f64 * vr.range(0.7, 1.9));
                add_mode(
                    &mut out,
                    secs(t),
                    f,
                    tau / (1.0 + m as f64 * 0.5),
                    a * 0.3 / (1.0 + m as f64),
                    vr.f64() * TAU,
                );
            }
            t += vr.range(0.06, 0.4);
        }
        // Rattling debris.
        for _ in 0..ps.int(5, 30) {
            let at = t0 + vr.range(0.05, 1.6);
            let b = noise_burst(
                vr.next_u64(),
                0.0005,
                vr.range(0.002, 0.01),
                Some(Biquad::bandpass(vr.log_range(1500.0, 10000.0), 2.0)),
            );
            add_at(&mut out, secs(at), &b, vr.range(0.05, 0.3) as f32);
        }
    }
    out
}

fn dog(ps: &mut Rng, vr: &mut Rng) -> Vec<f32> {
    let mut out = vec![0.0f32; N];
    let size = ps.f64(); // 0 small … 1 large
    let f0 = 900.0 - 600.0 * size + ps.range(-60.0, 60.0);
    let fm = [
        ps.range(500.0, 900.0) * (1.3 - 0.4 * size),
        ps.range(1400.0, 2200.0) * (1.2 - 0.3 * size),
        ps.range(2800.0, 4000.0),
    ];
    let barks = ps.int(1, 5);
    let rough = ps.range(0.1, 0.5);
    let spacing = ps.range(0.2, 0.6);
    let mut t = start_for(vr, barks as f64 * spacing + 0.3);
    for _ in 0..barks {
        let dur = vr.range(0.08, 0.25) * (0.8 + 0.5 * size);
        let len = secs(dur);
        let track = contour(len, f0 * 0.8, f0 * vr.range(1.1, 1.4), f0 * 0.7, vr.range(0.2, 0.45), 0.0, 0.0, 3.0, vr);
        let env: Vec<f64> = envelope(len, 0.008, dur * 0.5)
            .into_iter()
            .enumerate()
            .map(|(i, e)| e * (1.0 - rough * 0.5 * (1.0 + (TAU * 45.0 * i as f64 / SR).sin())))
            .collect();
        let formants = [(fm[0], 3.0, 1.0), (fm[1], 4.0, 0.8), (fm[2], 4.0, 0.35), (7000.0, 2.0, 0.08)];
        let x = voiced(&track, &env, &formants, 0.15 + rough * 0.3, vr);
        add_at(&mut out, secs(t), &x, 0.7);
        let onset = noise_burst(vr.next_u64(), 0.002, 0.01, Some(Biquad::bandpass(fm[1], 1.0)));
        add_at(&mut out, secs(t), &onset, 0.3);
        t += spacing * vr.range(0.7, 1.3);
    }
    out
}

fn scream(ps: &mut Rng, vr: &mut Rng, female: bool) -> Vec<f32> {
    let mut out = vec![0.0f32; N];
    let f_base = if female { ps.range(650.0, 1250.0) } else { ps.range(280.0, 650.0) };
    let k = if female { 1.15 } else { 1.0 };
    let vowel = ps.int(0, 2);
    let fm = match vowel {
        0 => [850.0 * k, 1300.0 * k, 2900.0 * k], // /a/
        1 => [550.0 * k, 1900.0 * k, 2700.0 * k], // /ae/
        _ => [650.0 * k, 1100.0 * k, 2500.0 * k], // /o/-ish
    };
    let rough = ps.range(0.05, 0.4);
    let count = ps.int(1, 2);
    let mut t = start_for(vr, 3.2);
    for _ in 0..count {
        let dur = vr.range(0.7, 2.2);
        let len = secs(dur);
        let track = contour(
            len,
            f_base * 0.7,
            f_base * vr.range(1.0, 1.25),
            f_base * 0.75,
            vr.range(0.1, 0.35),
            vr.range(4.5, 7.0),
            0.025,
            1.5 + rough * 4.0,
            vr,
        );
        let env = envelope(len, 0.05, 0.25);
        let formants =
            [(fm[0], 3.0, 1.0), (fm[1], 4.0, 0.7), (fm[2], 5.0, 0.5), (4200.0 * k, 4.0, 0.25), (8000.0, 1.5, 0.1)];
        let x = voiced(&track, &env, &formants, 0.05 + rough * 0.25, vr);
        add_at(&mut out, secs(t), &x, 0.6);
        t += dur + vr.range(0.2, 0.6);
    }
    out
}

fn fire(ps: &mut Rng, vr: &mut Rng) -> Vec<f32> {
    let dur = vr.range(3.5, 5.0);
    let t0 = start_for(vr, dur);
    let len = secs(dur);
    let roar_cut = ps.range(200.0, 900.0);
    let roar_gain = ps.range(0.1, 0.6);
    let hiss_gain = ps.range(0.01, 0.08);
    let rate = ps.range(6.0, 45.0);
    let pop_centre = ps.range(1500.0, 6000.0);
    let mut body = vec![0.0f32; len];
    // Roar: low-passed noise with a slow random level.
    let mut lp = Biquad::lowpass(roar_cut, 0.8);
    let mut lp2 = Biquad::lowpass(roar_cut * 1.5, 0.7);
    let mut hp = Biquad::highpass(3000.0, 0.7);
    let mut level = 1.0f64;
    for v in body.iter_mut() {
        level = (level + 0.0004 * vr.normal()).clamp(0.4, 1.6);
        let n = f64::from(vr.noise());
        *v = (lp2.run(lp.run(n)) * roar_gain * 3.0 * level + hp.run(n) * hiss_gain) as f32;
    }
    // Crackles: Poisson-timed short filtered clicks of random size.
    let mut t = 0.0;
    while t < dur {
        t += -vr.f64().max(1e-9).ln() / rate;
        let at = secs(t);
        let f = (pop_centre * vr.log_range(0.4, 2.5)).min(14000.0);
        let click = noise_burst(
            vr.next_u64(),
            0.0003,
            vr.log_range(0.0008, 0.008),
            Some(Biquad::bandpass(f, vr.range(0.8, 3.0))),
        );
        add_at(&mut body, at, &click, (vr.log_range(0.05, 1.0) * 1.5) as f32);
    }
    let env = envelope(len, 0.4, 0.5);
    for (v, e) in body.iter_mut().zip(&env) {
        *v *= *e as f32;
    }
    let mut out = vec![0.0f32; N];
    add_at(&mut out, secs(t0), &body, 1.0);
    out
}

fn knock(ps: &mut Rng, vr: &mut Rng) -> Vec<f32> {
    let mut out = vec![0.0f32; N];
    // A door or table: a few low inharmonic panel modes plus a knuckle click.
    let base = ps.range(70.0, 260.0);
    let ratios =
        [1.0, ps.range(1.4, 1.8), ps.range(2.1, 2.7), ps.range(3.0, 4.2), ps.range(4.5, 6.5), ps.range(7.0, 11.0)];
    let tau = ps.range(0.02, 0.12);
    let hard = ps.range(0.3, 1.0);
    let per = ps.int(2, 5);
    let interval = ps.range(0.11, 0.3);
    let groups = ps.int(1, 3);
    let pause = ps.range(0.5, 1.2);
    let mut t = start_for(vr, groups as f64 * (per as f64 * interval + pause));
    for _ in 0..groups {
        for j in 0..per {
            let a = vr.range(0.6, 1.0) * if j == per - 1 && per > 2 { 1.2 } else { 1.0 };
            for (m, r) in ratios.iter().enumerate() {
                let f = base * r * (1.0 + 0.01 * vr.normal());
                add_mode(
                    &mut out,
                    secs(t),
                    f,
                    tau / (1.0 + 0.4 * m as f64),
                    a * 0.5 / (1.0 + 0.5 * m as f64),
                    vr.f64() * TAU,
                );
            }
            let click = noise_burst(
                vr.next_u64(),
                0.0004,
                0.002 + 0.004 * (1.0 - hard),
                Some(Biquad::bandpass(vr.range(1500.0, 5000.0), 0.8)),
            );
            add_at(&mut out, secs(t), &click, (0.6 * hard * a) as f32);
            let air = noise_burst(vr.next_u64(), 0.0002, 0.0008, Some(Biquad::highpass(6000.0, 0.7)));
            add_at(&mut out, secs(t), &air, (0.15 * hard) as f32);
            t += interval * vr.range(0.85, 1.15);
        }
        t += pause * vr.range(0.8, 1.2);
    }
    out
}

fn phone(ps: &mut Rng, vr: &mut Rng) -> Vec<f32> {
    let mut out = vec![0.0f32; N];
    let kind = ps.int(0, 3);
    let t0 = start_for(vr, 4.0);
    match kind {
        0 | 1 => {
            // Electromechanical bells struck alternately at ~20 Hz; cadence: long rings (0),
            // or the double ring (0.4 s on, 0.2 s off, 0.4 s on, 2 s off) (1).
            let fb = [ps.range(900.0, 1500.0), ps.range(1300.0, 2100.0)];
            let rate = ps.range(16.0, 25.0);
            let ratios = [1.0, 2.76, 5.4, 8.93];
            let cadence: Vec<(f64, f64)> = if kind == 0 {
                let on = ps.range(1.0, 2.0);
                vec![(0.0, on), (on + ps.range(1.0, 2.5), on)]
            } else {
                vec![(0.0, 0.4), (0.6, 0.4), (3.0, 0.4), (3.6, 0.4)]
            };
            for (start, on) in cadence {
                let mut t = t0 + start;
                let mut k = 0;
                while t < t0 + start + on && t < 5.0 {
                    let f = fb[k % 2];
                    for (m, r) in ratios.iter().enumerate() {
                        add_mode(
                            &mut out,
                            secs(t),
                            f * r,
                            0.15 / (1.0 + m as f64),
                            0.2 / (1.0 + m as f64 * 0.7),
                            vr.f64() * TAU,
                        );
                    }
                    k += 1;
                    t += 1.0 / rate;
                }
            }
        }
        2 => {
            // Electronic ringer: two tones alternating at 10–20 Hz, square-ish.
            let f1 = ps.range(900.0, 1800.0);
            let f2 = f1 * ps.range(1.15, 1.4);
            let warble = ps.range(8.0, 20.0);
            let on = ps.range(0.8, 1.5);
            let off = ps.range(0.8, 2.0);
            let mut start = t0;
            while start < 5.0 {
                let n = secs(on.min(5.0 - start));
                let f0: Vec<f64> = (0..n)
                    .map(|i| if ((i as f64 / SR * warble * 2.0) as usize).is_multiple_of(2) { f1 } else { f2 })
                    .collect();
                let mut x = square(&f0, 0.0);
                filt(&mut x, Biquad::lowpass(ps.range(8000.0, 14000.0), 0.7));
                let env = envelope(n, 0.01, 0.02);
                for (v, e) in x.iter_mut().zip(&env) {
                    *v *= *e as f32;
                }
                add_at(&mut out, secs(start), &x, 0.35);
                start += on + off;
            }
        }
        _ => {
            // Melodic ringtone: a short pentatonic motif played twice.
            let root = ps.range(440.0, 1000.0);
            let steps = [0.0, 2.0, 4.0, 7.0, 9.0, 12.0, 14.0];
            let notes: Vec<f64> =
                (0..ps.int(5, 9)).map(|_| root * 2f64.powf(steps[ps.int(0, steps.len() - 1)] / 12.0)).collect();
            let dur = ps.range(0.1, 0.22);
            let bright = ps.range(0.2, 0.8);
            let mut t = t0;
            for _ in 0..2 {
                for &f in &notes {
                    for h in 1..=6 {
                        let a = 0.25 * bright.powi(h - 1) / f64::from(h).sqrt();
                        add_mode(&mut out, secs(t), f * f64::from(h), dur * 1.5 / f64::from(h).sqrt(), a, 0.0);
                    }
                    t += dur;
                }
                t += ps.range(0.3, 0.8);
            }
        }
    }
    out
}

// ---------------------------------------------------------------- ambiences

/// Places a mono source in a stereo pair at lateral position `pan` (−1 left … +1 right):
/// interaural level (up to ±8 dB) and time (up to ±0.6 ms) differences.
pub fn pan_into(l: &mut [f32], r: &mut [f32], src: &[f32], at: usize, pan: f64, gain: f32) {
    let pan = pan.clamp(-1.0, 1.0);
    let ild = 10f64.powf(4.0 * pan / 20.0);
    let gl = (gain as f64 / ild.sqrt()) as f32;
    let gr = (gain as f64 * ild.sqrt()) as f32;
    let itd = (pan.abs() * 0.0006 * SR).round() as usize;
    let (dl, dr) = if pan > 0.0 { (itd, 0) } else { (0, itd) };
    add_at(l, at + dl, src, gl);
    add_at(r, at + dr, src, gr);
}

/// Traffic-like street noise, stereo, `n` samples: a low rumble plus vehicles passing
/// from side to side (filtered noise and an engine tone with a Doppler glide).
pub fn traffic(seed: u64, n: usize) -> (Vec<f32>, Vec<f32>) {
    let mut rng = Rng::new(mix64(seed ^ 0x7AF_F1C));
    let mut l = vec![0.0f32; n];
    let mut r = vec![0.0f32; n];
    let cut = rng.range(150.0, 500.0);
    let (mut lp1, mut lp2) = (Biquad::lowpass(cut, 0.7), Biquad::lowpass(cut * 1.3, 0.7));
    let (mut lq1, mut lq2) = (Biquad::lowpass(cut, 0.7), Biquad::lowpass(cut * 1.3, 0.7));
    for i in 0..n {
        l[i] = (lp2.run(lp1.run(f64::from(rng.noise()))) * 0.6) as f32;
        r[i] = (lq2.run(lq1.run(f64::from(rng.noise()))) * 0.6) as f32;
    }
    let rate = rng.range(0.08, 0.4);
    let mut t = rng.range(0.0, 3.0);
    let total = n as f64 / SR;
    while t < total {
        let dur = rng.range(3.0, 9.0);
        let len = secs(dur);
        let dir = if rng.chance(0.5) { 1.0 } else { -1.0 };
        let tyre = rng.range(800.0, 3500.0);
        let engine = rng.range(25.0, 90.0);
        let shift = rng.range(0.04, 0.12);
        let mut bp = Biquad::lowpass(tyre, 0.7);
        let f0: Vec<f64> = (0..len)
            .map(|i| {
                let u = i as f64 / len as f64 - 0.5;
                engine * (1.0 - shift * (u * 6.0).tanh())
            })
            .collect();
        let eng = saw(&f0, rng.f64());
        let mut src = vec![0.0f32; len];
        for i in 0..len {
            let u = i as f64 / len as f64 - 0.5;
            let env = (-(u * u) * 18.0).exp();
            src[i] = ((bp.run(f64::from(rng.noise())) * 1.2 + f64::from(eng[i]) * 0.15) * env) as f32;
        }
        filt(&mut src, Biquad::lowpass(9000.0, 0.7));
        // Sweep the pan across the pass by rendering in slices.
        let slices = 12;
        let step = len / slices;
        for k in 0..slices {
            let pan = dir * (-1.0 + 2.0 * (k as f64 + 0.5) / slices as f64);
            let s = k * step;
            let e = if k == slices - 1 { len } else { s + step };
            pan_into(&mut l, &mut r, &src[s..e], secs(t) + s, pan * 0.9, rng.range(0.4, 1.0) as f32);
        }
        if rng.chance(0.05) {
            let hn = secs(rng.range(0.2, 0.6));
            let f = rng.range(350.0, 500.0);
            let horn = square(&vec![f; hn], 0.0);
            pan_into(&mut l, &mut r, &horn, secs(t + dur * 0.5), rng.range(-1.0, 1.0), 0.05);
        }
        t += -rng.f64().max(1e-9).ln() / rate;
    }
    (l, r)
}

/// Babble: `talkers` voices built from the given speech clips (32 kHz mono), each
/// talker a random sequence of clips at its own lateral position and level, `n` samples.
pub fn babble(clips: &[&[f32]], talkers: usize, seed: u64, n: usize) -> (Vec<f32>, Vec<f32>) {
    let mut rng = Rng::new(mix64(seed ^ 0xBAB_B1E));
    let mut l = vec![0.0f32; n];
    let mut r = vec![0.0f32; n];
    if clips.is_empty() {
        return (l, r);
    }
    for _ in 0..talkers.max(1) {
        let pan = rng.range(-1.0, 1.0);
        let gain = rng.log_range(0.3, 1.0) as f32;
        let mut at = secs(rng.range(0.0, 2.0));
        while at < n {
            let c = clips[rng.int(0, clips.len() - 1)];
            pan_into(&mut l, &mut r, c, at, pan, gain);
            at += c.len() + secs(rng.range(0.1, 0.8));
        }
    }
    // A room: soften the top a little.
    filt(&mut l, Biquad::lowpass(7000.0, 0.6));
    filt(&mut r, Biquad::lowpass(7000.0, 0.6));
    (l, r)
}

#[cfg(test)]
mod tests {
    use super::super::signal;
    use super::*;

    #[test]
    fn every_kind_renders_a_finite_exact_clip_with_sound() {
        for kind in SynthKind::ALL {
            for setting in 0..3 {
                let x = kind.render(setting, 0);
                assert_eq!(x.len(), EVENT_SAMPLES, "{kind:?}");
                assert!(x.iter().all(|v| v.is_finite()), "{kind:?}");
                let db = signal::rms_db(&x);
                assert!(db > -60.0, "{kind:?} setting {setting} is near silent ({db} dB)");
                let act = signal::activity(&x);
                assert!(act.iter().any(|&a| a), "{kind:?} no active frame");
            }
        }
    }

    #[test]
    fn rendering_is_deterministic_and_variants_differ() {
        for kind in SynthKind::ALL {
            let a = kind.render(11, 2);
            let b = kind.render(11, 2);
            assert_eq!(a, b, "{kind:?} not deterministic");
            let c = kind.render(11, 3);
            assert_ne!(a, c, "{kind:?} variants identical");
        }
    }

    #[test]
    fn synthetic_sounds_have_high_frequency_content() {
        // The ILD/SC maps live in 5–16 kHz: no generator may be band-limited to speech band.
        for kind in SynthKind::ALL {
            let x = kind.render(5, 1);
            let edge = signal::upper_edge_hz(&x, 32_000, 70.0);
            assert!(edge > 8_000.0, "{kind:?} upper edge only {edge} Hz");
        }
    }

    #[test]
    fn class_mapping_round_trips() {
        for kind in SynthKind::ALL {
            assert_eq!(SynthKind::for_class(kind.class()), Some(kind));
            assert_eq!(crate::CLASS_NAMES[kind.class()], kind.name());
        }
        assert_eq!(SynthKind::for_class(6), None);
        assert_eq!(SynthKind::for_class(10), None);
    }

    #[test]
    fn ambiences_are_stereo_decorrelated_and_full_length() {
        let (l, r) = traffic(1, 32_000 * 10);
        assert_eq!(l.len(), 320_000);
        assert_eq!(r.len(), 320_000);
        assert!(signal::rms_db(&l) > -60.0);
        assert_ne!(l, r);
        let clip: Vec<f32> = (0..16_000).map(|i| (i as f32 * 0.05).sin() * 0.3).collect();
        let (bl, br) = babble(&[&clip], 4, 2, 64_000);
        assert_eq!(bl.len(), 64_000);
        assert!(signal::rms_db(&bl) > -60.0 && signal::rms_db(&br) > -60.0);
        let (el, _) = babble(&[], 4, 2, 100);
        assert!(el.iter().all(|&v| v == 0.0));
    }
}

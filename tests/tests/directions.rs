//! Direction conventions end to end (docs/CONVENTIONS.md §2): the committed MIT KEMAR
//! set (`public/hrtf/mit_kemar.hrir`), rendered with the library's FFT convolution and
//! analysed with the BTFF extractor. A source on the right (+90°) must give a right ear
//! that is louder and earlier, a positive ITD-map (below 700 Hz, where lateral phases do
//! not wrap) and a positive ILD-map; the median plane gives ITD ≈ ILD ≈ 0; and the N1
//! notch of the SC-map rises with elevation (thesis §4.1.3, Fig. 4.15–4.16).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::type_complexity)]

use biseld::data::render::{render_mono, Convolver};
use biseld::features::btff::{ch, BtffConfig, Features, N_BANDS};
use biseld::geometry::Direction;
use biseld::hrtf::{format, HrirSet, HrtfError};
use rand::{Rng, SeedableRng};

fn kemar() -> HrirSet {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/hrtf/mit_kemar.hrir");
    let bytes = std::fs::read(path).expect("the committed MIT KEMAR set public/hrtf/mit_kemar.hrir");
    format::from_bytes(&bytes).expect("a valid HRIR set")
}

fn white(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n).map(|_| rng.gen_range(-0.5f32..0.5)).collect()
}

fn energy(x: &[f32]) -> f64 {
    x.iter().map(|v| f64::from(*v).powi(2)).sum()
}

/// First sample whose magnitude reaches 20 % of the response's peak.
fn onset(x: &[f32]) -> usize {
    let peak = x.iter().fold(0f32, |m, v| m.max(v.abs()));
    x.iter().position(|v| v.abs() >= 0.2 * peak).unwrap_or(0)
}

fn median(v: Vec<f32>) -> f32 {
    biseld_tests::median(&v)
}

/// BTFF of 2 s of white noise rendered from `dir` (edges trimmed).
fn btff_from(set: &HrirSet, dir: Direction) -> (Features, biseld::features::btff::Btff) {
    let x = white(64_000, 11);
    let (st, used) = render_mono(set, dir, &x).unwrap();
    assert!(used.angle_to(dir) < 0.5, "{dir:?} is measured in KEMAR (got {used:?})");
    let mut btff = BtffConfig::default().init();
    let f = btff.compute(&st.left, &st.right).unwrap();
    (f, btff)
}

/// Median over frames 10..T-10 and over the bands whose centre satisfies `keep`.
fn median_map(f: &Features, btff: &biseld::features::btff::Btff, c: usize, keep: impl Fn(f64) -> bool) -> f32 {
    let centres = btff.bank(c).centres_hz();
    let mut v = Vec::new();
    for t in 10..f.frames() - 10 {
        for b in 0..N_BANDS {
            if keep(centres[b]) {
                v.push(f.get(c, t, b));
            }
        }
    }
    median(v)
}

/// Time-averaged SC-map (dB) of one ear.
fn mean_sc(f: &Features, c: usize) -> Vec<f32> {
    (0..N_BANDS)
        .map(|b| (10..f.frames() - 10).map(|t| f.get(c, t, b)).sum::<f32>() / (f.frames() - 20) as f32)
        .collect()
}

#[test]
fn right_source_is_louder_and_earlier_in_the_right_ear() {
    let set = kemar();
    for (az, el) in [(90.0, 0.0), (60.0, 0.0), (120.0, 0.0), (90.0, 30.0), (90.0, -30.0)] {
        let i = set.nearest(Direction::new(az, el));
        let (l, r) = set.pair(i).unwrap();
        assert!(energy(r) > 4.0 * energy(l), "({az}, {el}): right ear ≥ 6 dB louder ({} vs {})", energy(r), energy(l));
        assert!(onset(r) < onset(l), "({az}, {el}): right ear earlier (onsets {} vs {})", onset(r), onset(l));
        // The mirror direction is the mirror image.
        let j = set.nearest(Direction::new(-az, el));
        let (l2, r2) = set.pair(j).unwrap();
        assert!(energy(l2) > 4.0 * energy(r2) && onset(l2) < onset(r2), "(-{az}, {el}) mirrors");
    }
    // Earlier by about the head's path difference: 0.5–0.9 ms at ±90°.
    let (l, r) = set.pair(set.nearest(Direction::new(90.0, 0.0))).unwrap();
    let itd_ms = (onset(l) as f32 - onset(r) as f32) / 32.0;
    assert!((0.4..1.0).contains(&itd_ms), "ITD at +90° {itd_ms} ms");
}

#[test]
fn btff_itd_and_ild_signs_follow_spec() {
    let set = kemar();
    let below_700 = |f: f64| f < 700.0;
    let all = |_: f64| true;
    let mut report = String::new();
    for (az, el) in
        [(90.0, 0.0), (-90.0, 0.0), (0.0, 0.0), (180.0, 0.0), (48.0, 30.0), (-48.0, -30.0), (0.0, 40.0), (0.0, -40.0)]
    {
        let (f, btff) = btff_from(&set, Direction::new(az, el));
        let itd = median_map(&f, &btff, ch::ITD, below_700);
        let ild = median_map(&f, &btff, ch::ILD, all);
        report.push_str(&format!("az {az:>5} el {el:>4}: ITD<700Hz {itd:+.3} ms, ILD {ild:+.2} dB\n"));
        let side = az.to_radians().sin() * el.to_radians().cos();
        if side.abs() > 0.5 {
            // The interaural axis: |ITD| ≈ 0.6–0.7 ms for KEMAR at ±90°, larger than sin·0.3.
            assert!(itd * side.signum() > 0.3 * side.abs(), "ITD sign at ({az}, {el}): {itd}\n{report}");
            assert!(ild * side.signum() > 3.0, "ILD sign at ({az}, {el}): {ild}\n{report}");
        } else {
            assert!(itd.abs() < 0.1, "median-plane ITD ≈ 0 at ({az}, {el}): {itd}\n{report}");
            assert!(ild.abs() < 3.0, "median-plane ILD ≈ 0 at ({az}, {el}): {ild}\n{report}");
        }
    }
    eprintln!("{report}");
}

/// Bands that are notches of a spectrum: local minima at least 3 dB below the highest
/// value within 4 bands on each side (ripples of a dB or so are not notches).
fn notches(sc: &[f32]) -> Vec<usize> {
    (1..sc.len() - 1)
        .filter(|&b| {
            let left = sc[b.saturating_sub(4)..b].iter().copied().fold(f32::MIN, f32::max);
            let right = sc[b + 1..(b + 5).min(sc.len())].iter().copied().fold(f32::MIN, f32::max);
            sc[b] < sc[b - 1] && sc[b] <= sc[b + 1] && left.min(right) - sc[b] >= 3.0
        })
        .collect()
}

#[test]
fn sc_map_n1_notch_rises_with_elevation_in_the_median_plane() {
    // N1 at 0° elevation: the deepest SC-map minimum between 5 and 12 kHz (time-averaged,
    // both ears). It is then followed in 10° steps up and down, each time to the local
    // notch nearest (in frequency) to the previous one: the thesis's notch line.
    let set = kemar();
    let els: Vec<f32> = (-4..=4).map(|k| 10.0 * k as f32).collect();
    let mut spectra = Vec::new();
    let mut centres = Vec::new();
    for &el in &els {
        let (f, btff) = btff_from(&set, Direction::new(0.0, el));
        centres = btff.bank(ch::SC_L).centres_hz().to_vec();
        let sc: Vec<f32> =
            mean_sc(&f, ch::SC_L).iter().zip(mean_sc(&f, ch::SC_R)).map(|(a, b)| 0.5 * (a + b)).collect();
        spectra.push(sc);
    }
    if std::env::var("DUMP_SC").is_ok() {
        for (e, sc) in els.iter().zip(&spectra) {
            let row: Vec<String> =
                (0..N_BANDS).filter(|&b| centres[b] < 13000.0).map(|b| format!("{:.0}", sc[b])).collect();
            eprintln!("{e}: {}", row.join(" "));
        }
        let row: Vec<String> =
            (0..N_BANDS).filter(|&b| centres[b] < 13000.0).map(|b| format!("{:.0}", centres[b])).collect();
        eprintln!("hz: {}", row.join(" "));
    }
    let zero = els.iter().position(|&e| e == 0.0).unwrap();
    let start = (0..N_BANDS)
        .filter(|&b| centres[b] >= 5000.0 && centres[b] <= 12000.0)
        .min_by(|&a, &b| spectra[zero][a].total_cmp(&spectra[zero][b]))
        .unwrap();
    let mut track = vec![0usize; els.len()];
    track[zero] = start;
    let follow = |from: usize, sc: &[f32]| -> usize {
        let f0 = centres[from].ln();
        *notches(sc)
            .iter()
            .min_by(|&&a, &&b| (centres[a].ln() - f0).abs().total_cmp(&(centres[b].ln() - f0).abs()))
            .unwrap()
    };
    for i in zero + 1..els.len() {
        track[i] = follow(track[i - 1], &spectra[i]);
    }
    for i in (0..zero).rev() {
        track[i] = follow(track[i + 1], &spectra[i]);
    }
    let hz: Vec<f64> = track.iter().map(|&b| centres[b]).collect();
    let report: String = els.iter().zip(&hz).map(|(e, h)| format!("el {e:>4}: N1 {h:.0} Hz\n")).collect();
    eprintln!("{report}");
    for w in hz.windows(2) {
        assert!(w[1] >= w[0], "N1 never falls as the elevation rises in 10° steps\n{report}");
    }
    let at = |e: f32| hz[els.iter().position(|&x| x == e).unwrap()];
    for w in [-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0].windows(2) {
        assert!(at(w[1]) > at(w[0]), "N1 rises strictly from {}° to {}°\n{report}", w[0], w[1]);
    }
    assert!(hz[hz.len() - 1] > 1.25 * hz[0], "N1 rises by > 25 % from −40° to +40°\n{report}");
}

#[test]
fn front_and_back_differ_in_the_ild_and_sc_maps() {
    // Front/back: same ITD, but the pinna shades the back at high frequencies.
    let set = kemar();
    let (f0, btff) = btff_from(&set, Direction::new(30.0, 0.0));
    let (f1, _) = btff_from(&set, Direction::new(150.0, 0.0));
    let i0 = median_map(&f0, &btff, ch::ITD, |f| f < 700.0);
    let i1 = median_map(&f1, &btff, ch::ITD, |f| f < 700.0);
    assert!((i0 - i1).abs() < 0.15 && i0 > 0.1 && i1 > 0.1, "mirror directions share the ITD: {i0} vs {i1}");
    let sc0 = mean_sc(&f0, ch::SC_L);
    let sc1 = mean_sc(&f1, ch::SC_L);
    let diff: f32 = sc0.iter().zip(&sc1).map(|(a, b)| (a - b).abs()).sum::<f32>() / N_BANDS as f32;
    assert!(diff > 2.0, "front and back SC-maps differ by {diff} dB on average");
}

#[test]
fn convolution_equals_naive_time_domain_convolution() {
    let set = kemar();
    let x = white(3000, 5);
    let (l, _) = set.pair(set.nearest(Direction::new(40.0, 10.0))).unwrap();
    let mut conv = Convolver::new(set.filter_len());
    let y = conv.convolve(&x, l);
    assert_eq!(y.len(), x.len() + l.len() - 1);
    let mut worst = 0f64;
    for (n, yn) in y.iter().enumerate() {
        let lo = n.saturating_sub(l.len() - 1);
        let want: f64 = (lo..=n.min(x.len() - 1)).map(|k| f64::from(x[k]) * f64::from(l[n - k])).sum();
        worst = worst.max((f64::from(*yn) - want).abs());
    }
    assert!(worst < 1e-5, "max deviation {worst}");
}

#[test]
fn corrupt_or_missing_hrtf_is_a_clear_error() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/hrtf/mit_kemar.hrir");
    let bytes = std::fs::read(path).unwrap();
    let e = format::from_bytes(&bytes[..bytes.len() / 2]).unwrap_err();
    assert!(matches!(e, HrtfError::Truncated { .. }), "{e}");
    assert!(e.to_string().contains("truncated") && e.to_string().contains("re-import"), "{e}");
    let mut bad = bytes.clone();
    let k = bad.len() - 1000;
    bad[k] ^= 1;
    let e = format::from_bytes(&bad).unwrap_err();
    assert!(matches!(e, HrtfError::Checksum { .. }), "{e}");
    assert!(e.to_string().contains("corrupt"), "{e}");
    let e = format::from_bytes(b"not an hrir file at all").unwrap_err();
    assert!(e.to_string().contains("biseld hrtf import"), "{e}");
}

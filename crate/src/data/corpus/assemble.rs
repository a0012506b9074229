//! The pure steps of a corpus build (`biseld corpus build` runs them in order, with the
//! external programs and the files): event samples and their origin, the procedural clips
//! that fill every class up, the split of the samples' families, and the synthetic
//! background ambiences.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use super::synth_sounds::{self, SynthKind};
use super::{signal, split, Split, BACKGROUND_SECONDS};
use crate::rng::{hash_str, mix64, Rng};
use crate::{class, CLASS_NAMES, N_CLASSES, SAMPLE_RATE};

/// Variants rendered per synthesis setting (one family).
pub const VARIANTS_PER_SETTING: usize = 3;
/// Level of backgrounds, dBFS RMS (the synthesizer scales them to the SNR it is asked for).
pub const BACKGROUND_DBFS: f32 = -30.0;

/// Where a sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Origin {
    Recorded,
    Tts,
    Procedural,
}

/// An event sample before its split is known.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub id: String,
    pub class: usize,
    pub family: String,
    pub origin: Origin,
    pub source: String,
    pub licence: String,
    pub rate_orig: u32,
    pub audio: Vec<f32>,
    pub active: Vec<bool>,
    pub bw99: f32,
    pub edge: f32,
}

/// A sample from its audio (levelled here) and where it came from; a silent one (no active
/// frame) is left out, with its id.
#[allow(clippy::too_many_arguments)] // the fields of one Sample, named at each call
pub fn finish_sample(
    mut audio: Vec<f32>,
    id: String,
    class: usize,
    family: String,
    origin: Origin,
    source: String,
    licence: String,
    rate_orig: u32,
) -> Result<Sample, SilentSample> {
    signal::normalize_level(&mut audio);
    let active = signal::activity(&audio);
    if !active.iter().any(|&a| a) {
        return Err(SilentSample { id });
    }
    let bw99 = signal::bandwidth_99(&audio, SAMPLE_RATE);
    let edge = signal::upper_edge_hz(&audio, SAMPLE_RATE, 60.0);
    Ok(Sample { id, class, family, origin, source, licence, rate_orig, audio, active, bw99, edge })
}

/// The licences of a mixture, each once, as an SPDX `AND` expression.
pub fn join_licences<'a>(it: impl IntoIterator<Item = &'a str>) -> String {
    let set: BTreeSet<&str> = it.into_iter().collect();
    set.into_iter().collect::<Vec<_>>().join(" AND ")
}

/// A background before its file is written.
#[derive(Debug, Clone, PartialEq)]
pub struct BackgroundAudio {
    pub id: String,
    pub family: String,
    pub split: Split,
    pub synthetic: bool,
    pub source: String,
    pub licence: String,
    pub left: Vec<f32>,
    pub right: Vec<f32>,
}

/// One procedural clip to render: the class's sound, its synthesis setting and variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProceduralTask {
    pub kind: SynthKind,
    pub setting: usize,
    pub variant: usize,
}

/// The procedural clips every class with fewer than `per_class` samples in `have` gets, in
/// settings of [`VARIANTS_PER_SETTING`] variants each (a setting is a family).
pub fn procedural_tasks(have: &[Sample], per_class: usize) -> Vec<ProceduralTask> {
    let mut count = [0usize; N_CLASSES];
    for s in have {
        count[s.class] += 1;
    }
    let mut tasks = Vec::new();
    for kind in SynthKind::ALL {
        let need = per_class.saturating_sub(count[kind.class()]);
        for setting in 0..need.div_ceil(VARIANTS_PER_SETTING) {
            for variant in 0..VARIANTS_PER_SETTING {
                tasks.push(ProceduralTask { kind, setting, variant });
            }
        }
    }
    tasks
}

/// Renders one procedural clip (CC0: the corpus's own generator), seeded by `seed`.
pub fn procedural_sample(t: ProceduralTask, seed: u64) -> Result<Sample, SilentSample> {
    let (kind, s, v) = (t.kind, t.setting, t.variant);
    let setting = mix64(seed ^ hash_str(kind.name())).wrapping_add(s as u64);
    let x = kind.render(setting, v as u64);
    let family = format!("synth-{}-s{s:02}", kind.name().replace('_', "-"));
    let id = format!("{family}-v{v}");
    let source = format!("synth:{} setting {s} variant {v} (seed {seed})", kind.name());
    finish_sample(x, id, kind.class(), family, Origin::Procedural, source, "CC0-1.0".into(), SAMPLE_RATE)
}

/// A sample with no active frame: left out of the corpus.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("skipping {id}: no active frame (silent)")]
pub struct SilentSample {
    pub id: String,
}

/// A family given to two classes with different splits.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "family {family} appears in two classes with different splits; make family names unique per class in the manifest"
)]
pub struct SplitError {
    pub family: String,
}

/// Splits the samples' families, per class: recorded and generated families separately,
/// and within each, full-band and band-limited families separately (so that valid and
/// test get full-band recordings wherever a class has them, not only the small
/// telephone-band families the split rule hands them first). A family is band-limited when
/// any of its samples comes from a band-limited source. Returns each family's split and
/// the report's notes on small recorded pools.
pub fn assign_splits(samples: &[Sample], seed: u64) -> Result<(HashMap<String, Split>, Vec<String>), SplitError> {
    let mut narrow_family: HashMap<&str, bool> = HashMap::new();
    for s in samples {
        *narrow_family.entry(s.family.as_str()).or_insert(false) |= signal::is_narrowband(s.rate_orig);
    }
    let mut split_of: HashMap<String, Split> = HashMap::new();
    let mut split_notes: Vec<String> = Vec::new();
    for class in 0..CLASS_NAMES.len() {
        for (real, narrow) in [(true, false), (true, true), (false, false), (false, true)] {
            let mut fams: BTreeMap<String, usize> = BTreeMap::new();
            for s in samples.iter().filter(|s| {
                s.class == class && (s.origin == Origin::Recorded) == real && narrow_family[s.family.as_str()] == narrow
            }) {
                *fams.entry(s.family.clone()).or_insert(0) += 1;
            }
            if fams.is_empty() {
                continue;
            }
            let list: Vec<(String, usize)> = fams.into_iter().collect();
            let key = if real { 0 } else { 0xA5A5 } ^ if narrow { 0x5A00 } else { 0 };
            let assign = split::assign(&list, seed ^ key ^ class as u64);
            let c = split::counts(&list, &assign);
            if real && c.iter().sum::<usize>() < 20 {
                split_notes.push(format!(
                    "{}: {} {} recorded samples from {} source families → train {}, valid {}, test {} (rule for small sets: see docs/DATA.md)",
                    CLASS_NAMES[class],
                    if narrow { "band-limited" } else { "full-band" },
                    c.iter().sum::<usize>(),
                    list.len(),
                    c[0],
                    c[1],
                    c[2]
                ));
            }
            for (fam, sp) in assign {
                if let Some(prev) = split_of.insert(fam.clone(), sp) {
                    if prev != sp {
                        return Err(SplitError { family: fam });
                    }
                }
            }
        }
    }
    Ok((split_of, split_notes))
}

/// A recording mixed into the synthetic traffic ambiences: mono 32 kHz, its licence and
/// where it came from (`package:path`).
#[derive(Debug, Clone, PartialEq)]
pub struct Ingredient {
    pub audio: Vec<f32>,
    pub licence: String,
    pub name: String,
}

/// Synthetic ambiences, each in its own split: traffic (procedural + the
/// `ingredients`, the manifest's passing-vehicle recordings), babble (speech clips of the same split), street
/// (both).
pub fn synthetic_backgrounds(
    ingredients: &[Ingredient],
    samples: &[Sample],
    split_of: &HashMap<String, Split>,
    seed: u64,
) -> Vec<BackgroundAudio> {
    let bg_len = BACKGROUND_SECONDS * SAMPLE_RATE as usize;
    let mut families: Vec<(String, usize)> = Vec::new();
    for k in 0..6 {
        families.push((format!("synth-traffic-s{k}"), 1));
        families.push((format!("synth-babble-s{k}"), 1));
    }
    for k in 0..4 {
        families.push((format!("synth-street-s{k}"), 1));
    }
    let assigned = split::assign(&families, seed ^ 0xB7);
    let mut bgs = Vec::new();
    for (fam, _) in &families {
        let sp = assigned[fam];
        let s_seed = hash_str(&format!("{seed}/{fam}"));
        let mut rng = Rng::new(s_seed);
        let (mut l, mut r) = (vec![0.0f32; bg_len], vec![0.0f32; bg_len]);
        let mut licences: BTreeSet<String> = BTreeSet::new();
        let mut parts: Vec<String> = Vec::new();
        let is_traffic = fam.contains("traffic") || fam.contains("street");
        let is_babble = fam.contains("babble") || fam.contains("street");
        if is_traffic {
            let (tl, tr) = synth_sounds::traffic(s_seed, bg_len);
            l.iter_mut().zip(&tl).for_each(|(a, b)| *a += b);
            r.iter_mut().zip(&tr).for_each(|(a, b)| *a += b);
            licences.insert("CC0-1.0".into());
            parts.push("procedural traffic".into());
            if !ingredients.is_empty() {
                for _ in 0..rng.int(2, 6) {
                    let Ingredient { audio: clip, licence: lic, name } =
                        &ingredients[rng.int(0, ingredients.len() - 1)];
                    let at = rng.int(0, bg_len.saturating_sub(clip.len()));
                    let gain = 10f32.powf(rng.range(-12.0, -3.0) as f32 / 20.0) * 4.0;
                    synth_sounds::pan_into(&mut l, &mut r, clip, at, rng.range(-1.0, 1.0), gain);
                    licences.insert(lic.clone());
                    if !parts.contains(name) {
                        parts.push(name.clone());
                    }
                }
            }
        }
        if is_babble {
            let speech: Vec<&Sample> =
                samples.iter().filter(|s| class::is_speech(s.class) && split_of.get(&s.family) == Some(&sp)).collect();
            let clips: Vec<&[f32]> = speech.iter().map(|s| signal::trim_silence(&s.audio)).collect();
            let talkers = rng.int(6, 14);
            let (bl, br) = synth_sounds::babble(&clips, talkers, s_seed, bg_len);
            let g = if is_traffic { 0.5 } else { 1.0 };
            l.iter_mut().zip(&bl).for_each(|(a, b)| *a += b * g);
            r.iter_mut().zip(&br).for_each(|(a, b)| *a += b * g);
            for s in &speech {
                licences.insert(s.licence.clone());
            }
            parts.push(format!(
                "babble of {talkers} talkers from the {} split's {} speech clips",
                sp.name(),
                speech.len()
            ));
        }
        signal::normalize_stereo(&mut l, &mut r, BACKGROUND_DBFS);
        bgs.push(BackgroundAudio {
            id: fam.clone(),
            family: fam.clone(),
            split: sp,
            synthetic: true,
            source: format!("synth: {} (seed {seed})", parts.join(" + ")),
            licence: join_licences(licences.iter().map(String::as_str)),
            left: l,
            right: r,
        });
    }
    bgs
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::data::corpus::EVENT_SAMPLES;

    fn sample(class: usize, family: &str, k: usize, origin: Origin, rate: u32) -> Sample {
        Sample {
            id: format!("{family}-{k}"),
            class,
            family: family.into(),
            origin,
            source: String::new(),
            licence: String::new(),
            rate_orig: rate,
            audio: Vec::new(),
            active: Vec::new(),
            bw99: 0.0,
            edge: 0.0,
        }
    }

    /// Female speech as an earlier manifest had it: ten one-sample telephone prompts and
    /// five six-sample full-band speakers. Pooled, the prompts (the smallest families) would
    /// take valid's and test's places; split by band, every split gets both kinds.
    #[test]
    fn full_band_and_band_limited_families_reach_every_split_of_their_own() {
        let mut samples = Vec::new();
        for f in 0..10 {
            samples.push(sample(6, &format!("prompt-{f}"), 0, Origin::Recorded, 8000));
        }
        for f in 0..5 {
            for k in 0..6 {
                samples.push(sample(6, &format!("speaker-{f}"), k, Origin::Recorded, 44_100));
            }
        }
        for f in 0..12 {
            for k in 0..4 {
                samples.push(sample(6, &format!("tts-{f}"), k, Origin::Tts, 22_050));
            }
        }
        for seed in [1, 2024, 77] {
            let (split_of, notes) = assign_splits(&samples, seed).expect("splits");
            for s in Split::ALL {
                for (prefix, what) in
                    [("prompt-", "telephone prompt"), ("speaker-", "full-band speaker"), ("tts-", "TTS voice")]
                {
                    assert!(
                        split_of.iter().any(|(f, &sp)| sp == s && f.starts_with(prefix)),
                        "seed {seed}: no {what} in {}: {split_of:?}",
                        s.name()
                    );
                }
            }
            assert!(notes.iter().any(|n| n.contains("band-limited 10 recorded samples")), "{notes:?}");
        }
        // A family mixing a band-limited and a full-band sample counts as band-limited.
        let mixed =
            vec![sample(2, "mixed", 0, Origin::Recorded, 11_025), sample(2, "mixed", 1, Origin::Recorded, 44_100)];
        let (_, notes) = assign_splits(&mixed, 1).unwrap();
        assert!(notes.iter().any(|n| n.starts_with("cough: band-limited 2")), "{notes:?}");
    }

    /// Every class without enough samples is filled up in whole settings of three variants;
    /// a class that has enough gets none; each task renders its class's clip, named after
    /// its setting.
    #[test]
    fn procedural_clips_fill_every_class_up_in_whole_settings() {
        let have: Vec<Sample> = (0..4).map(|k| sample(class::ALARM, "rec", k, Origin::Recorded, 44_100)).collect();
        let mut full: Vec<Sample> = (0..10).map(|k| sample(class::DOG, "dogs", k, Origin::Recorded, 44_100)).collect();
        full.extend(have);
        let tasks = procedural_tasks(&full, 10);
        let of = |c: usize| tasks.iter().filter(|t| t.kind.class() == c).count();
        assert_eq!(of(class::ALARM), 6, "4 of 10 there: two settings of three");
        assert_eq!(of(class::DOG), 0);
        assert_eq!(of(class::PHONE), 12, "none there: four settings of three");
        assert_eq!(of(class::FEMALE_SPEECH), 0, "speech has no procedural generator");
        let t = tasks.iter().find(|t| t.kind.class() == class::PHONE && t.setting == 1 && t.variant == 2).unwrap();
        let s = procedural_sample(*t, 7).unwrap();
        assert_eq!(
            (s.class, s.family.as_str(), s.id.as_str()),
            (class::PHONE, "synth-phone-s01", "synth-phone-s01-v2")
        );
        assert_eq!((s.origin, s.licence.as_str(), s.audio.len()), (Origin::Procedural, "CC0-1.0", EVENT_SAMPLES));
        assert!(s.active.iter().any(|&a| a));
        assert_eq!(procedural_sample(*t, 7).unwrap(), s, "the same seed renders the same clip");
    }

    #[test]
    fn a_silent_sample_is_left_out_by_name() {
        let e = finish_sample(
            vec![0.0; 32_000],
            "quiet-0".into(),
            0,
            "quiet".into(),
            Origin::Recorded,
            String::new(),
            String::new(),
            44_100,
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "skipping quiet-0: no active frame (silent)");
    }

    #[test]
    fn licences_of_a_mixture_are_listed_once_in_order() {
        assert_eq!(join_licences(["CC-BY-4.0", "CC0-1.0", "CC-BY-4.0"]), "CC-BY-4.0 AND CC0-1.0");
    }

    /// The synthetic ambiences: 16 families (traffic, babble, street), each in the split of
    /// its own draw, at the corpus's background level; babble made only from the speech
    /// clips of its own split (the count its source names), with their licences.
    #[test]
    fn synthetic_backgrounds_take_speech_only_from_their_own_split() {
        let mut rng = Rng::new(3);
        let mut speech = Vec::new();
        for (f, c) in
            [(0, class::FEMALE_SPEECH), (1, class::MALE_SPEECH), (2, class::FEMALE_SPEECH), (3, class::MALE_SPEECH)]
        {
            for k in 0..3 {
                let mut s = sample(c, &format!("voice-{f}"), k, Origin::Tts, 22_050);
                s.audio = (0..SAMPLE_RATE as usize).map(|_| rng.range(-0.3, 0.3) as f32).collect();
                s.licence = format!("LicenseRef-voice-{f}");
                speech.push(s);
            }
        }
        speech.push(sample(class::DOG, "dog-0", 0, Origin::Recorded, 44_100));
        let split_of: HashMap<String, Split> = [
            ("voice-0", Split::Train),
            ("voice-1", Split::Train),
            ("voice-2", Split::Valid),
            ("voice-3", Split::Test),
            ("dog-0", Split::Valid),
        ]
        .into_iter()
        .map(|(f, s)| (f.to_string(), s))
        .collect();
        let bgs = synthetic_backgrounds(&[], &speech, &split_of, 11);
        assert_eq!(bgs.len(), 16);
        for b in &bgs {
            assert_eq!(b.left.len(), BACKGROUND_SECONDS * SAMPLE_RATE as usize);
            assert!(b.synthetic && b.id == b.family);
            let rms =
                |x: &[f32]| 10.0 * (x.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>() / x.len() as f64).log10();
            let level = (rms(&b.left) + rms(&b.right)) / 2.0;
            assert!(level < f64::from(BACKGROUND_DBFS) + 0.5 && level > -45.0, "{}: {level} dBFS", b.id);
            if b.family.contains("babble") || b.family.contains("street") {
                let n = speech.iter().filter(|s| class::is_speech(s.class) && split_of[&s.family] == b.split).count();
                assert!(b.source.contains(&format!("split's {n} speech clips")), "{}", b.source);
                let voices: Vec<String> = speech
                    .iter()
                    .filter(|s| class::is_speech(s.class) && split_of[&s.family] == b.split)
                    .map(|s| s.licence.clone())
                    .collect();
                assert!(voices.iter().all(|l| b.licence.contains(l.as_str())), "{} lacks {voices:?}", b.licence);
            } else {
                assert_eq!(b.licence, "CC0-1.0", "traffic without recordings is procedural only");
            }
        }
        let splits: BTreeSet<Split> = bgs.iter().map(|b| b.split).collect();
        assert_eq!(splits.len(), 3, "every split gets ambiences");
        assert_eq!(synthetic_backgrounds(&[], &speech, &split_of, 11), bgs, "deterministic");
    }
}

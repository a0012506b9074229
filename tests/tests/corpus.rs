//! Corpus manifest integrity (no network, no downloads): the committed
//! `data-manifest/corpus.json` parses, every entry names package, version, path, sha256,
//! licence, copyright, attribution and an in-range class; families never span classes;
//! the split rule gives 14:3:3; the attribution lists every file. When a built corpus is
//! at `data/corpus` (or `$BISELD_CORPUS`), its index and files are checked too.

// An integration test: a panic is its failure report (the workspace's `unwrap_used` lint
// covers library code).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::type_complexity)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

use biseld::data::corpus::attribution;
use biseld::data::corpus::manifest::{is_sha256_hex, Manifest, Role, KNOWN_LICENCES};
use biseld::data::corpus::synth_sounds::SynthKind;
use biseld::data::corpus::{split, CorpusIndex, Split, EVENT_FRAMES, EVENT_SAMPLES};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn manifest() -> Manifest {
    let path = root().join("data-manifest/corpus.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    Manifest::parse(&text).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn every_entry_is_complete_and_in_range() {
    let m = manifest();
    assert!(m.files.len() > 100, "only {} files", m.files.len());
    for f in &m.files {
        assert!(is_sha256_hex(&f.sha256), "{}: sha256 {}", f.path, f.sha256);
        assert!(KNOWN_LICENCES.contains(&f.licence.as_str()), "{}: licence {}", f.path, f.licence);
        assert!(
            !f.package.is_empty() && !f.version.is_empty() && !f.copyright.is_empty() && !f.attribution.is_empty(),
            "{}",
            f.path
        );
        match f.role {
            Role::Event => assert!(f.class.is_some_and(|c| c < 12), "{}: class {:?}", f.path, f.class),
            _ => assert!(f.class.is_none(), "{}", f.path),
        }
        assert!(f.bytes > 0 && f.sample_rate.is_some_and(|r| r >= 8000), "{}: {:?}", f.path, f.sample_rate);
    }
    // Each package has one version and one attribution line.
    let mut pkgs: BTreeMap<&str, BTreeSet<(&str, &str)>> = BTreeMap::new();
    for f in &m.files {
        pkgs.entry(&f.package).or_default().insert((&f.version, &f.attribution));
    }
    for (p, v) in pkgs {
        assert_eq!(v.len(), 1, "package {p} has several versions/attributions: {v:?}");
    }
}

#[test]
fn every_class_has_a_source_and_real_recordings_where_promised() {
    let m = manifest();
    let mut real = [0usize; biseld::N_CLASSES];
    for f in m.files.iter().filter(|f| f.role == Role::Event) {
        real[f.class.unwrap_or(0)] += 1;
    }
    for c in 0..12 {
        let generated = SynthKind::for_class(c).is_some() || c == 6 || c == 10; // 6, 10: TTS
        assert!(real[c] > 0 || generated, "class {} has no source", biseld::CLASS_NAMES[c]);
    }
    // Recorded material exists for all classes but knock (synthesized only).
    for c in [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11] {
        assert!(real[c] > 0, "class {} has no recording", biseld::CLASS_NAMES[c]);
    }
    // Full-band recordings (> 16 kHz sample rate) exist in every class with recordings,
    // female speech included (KLettres speakers since manifest v2; before, its recordings
    // were 8-kHz telephone prompts only). Several speakers: a speaker is a family, and
    // valid and test need one each.
    for c in [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11] {
        let wide = m.files.iter().filter(|f| f.class == Some(c) && f.sample_rate.is_some_and(|r| r > 16_000)).count();
        assert!(wide > 0, "class {} has only band-limited recordings", biseld::CLASS_NAMES[c]);
    }
    let wide_female_speakers: BTreeSet<&str> = m
        .files
        .iter()
        .filter(|f| f.class == Some(6) && f.sample_rate.is_some_and(|r| r > 16_000))
        .map(|f| f.family.as_str())
        .collect();
    assert!(wide_female_speakers.len() >= 3, "full-band female speakers: {wide_female_speakers:?}");
    assert!(m.files.iter().any(|f| f.role == Role::Background), "no background recordings");
}

#[test]
fn families_stay_within_one_class_and_groups_within_one_family() {
    let m = manifest();
    let mut fam_class: BTreeMap<&str, Option<usize>> = BTreeMap::new();
    for f in &m.files {
        if let Some(prev) = fam_class.insert(&f.family, f.class) {
            assert_eq!(prev, f.class, "family {} spans classes", f.family);
        }
    }
    let units = m.event_units();
    for u in &units {
        let fam: BTreeSet<&str> = u.iter().map(|&i| m.files[i].family.as_str()).collect();
        assert_eq!(fam.len(), 1, "a group mixes families: {fam:?}");
    }
    let in_units: usize = units.iter().map(Vec::len).sum();
    assert_eq!(in_units, m.files.iter().filter(|f| f.role == Role::Event).count());
}

#[test]
fn split_of_the_manifest_families_is_14_3_3_and_disjoint() {
    let m = manifest();
    // Male scream and male speech have the most recorded families: check their split.
    for class in [9usize, 10] {
        let mut fams: BTreeMap<String, usize> = BTreeMap::new();
        for u in m.event_units() {
            let f = &m.files[u[0]];
            if f.class == Some(class) {
                *fams.entry(f.family.clone()).or_insert(0) += 1;
            }
        }
        let list: Vec<(String, usize)> = fams.into_iter().collect();
        let a = split::assign(&list, 2024);
        assert_eq!(a.len(), list.len(), "every family gets exactly one split");
        let c = split::counts(&list, &a);
        let n = c.iter().sum::<usize>() as f64;
        let share = |k: usize| c[k] as f64 / n;
        assert!((share(0) - 0.7).abs() < 0.12, "class {class}: {c:?}");
        assert!((share(1) - 0.15).abs() < 0.1 && c[1] > 0, "class {class}: {c:?}");
        assert!((share(2) - 0.15).abs() < 0.1 && c[2] > 0, "class {class}: {c:?}");
    }
}

#[test]
fn attribution_names_every_package_and_file() {
    let m = manifest();
    let text = attribution::render(&m, &[], "");
    for (p, v) in m.packages() {
        assert!(text.contains(&format!("`{p}` {v}")), "package {p} missing");
    }
    for f in &m.files {
        assert!(text.contains(&format!("`{}`", f.path)), "file {} missing", f.path);
    }
    // The repository's attribution file carries the generated corpus section.
    let repo =
        std::fs::read_to_string(root().join("ATTRIBUTION.md")).expect("ATTRIBUTION.md exists at the repository root");
    for (p, _) in m.packages() {
        assert!(
            repo.contains(&format!("`{p}`")),
            "ATTRIBUTION.md does not name {p}: regenerate it with `biseld corpus attribution --out ATTRIBUTION.md`"
        );
    }
}

/// A built corpus (optional: only when one exists locally) matches the layout contract.
#[test]
fn a_built_corpus_matches_the_layout_contract() {
    let dir = std::env::var_os("BISELD_CORPUS").map(PathBuf::from).unwrap_or_else(|| root().join("data/corpus"));
    let Ok(text) = std::fs::read_to_string(dir.join("corpus.json")) else {
        eprintln!("no built corpus at {} — layout check skipped", dir.display());
        return;
    };
    let index: CorpusIndex = biseld::data::corpus::parse_index(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(index.version, CorpusIndex::VERSION);
    let m_text = std::fs::read_to_string(root().join("data-manifest/corpus.json")).expect("manifest");
    assert_eq!(
        index.manifest_sha256,
        biseld::data::corpus::manifest::sha256_hex(m_text.as_bytes()),
        "corpus built from another manifest: rebuild it"
    );
    let mut fam_split: BTreeMap<&str, Split> = BTreeMap::new();
    for c in &index.clips {
        assert!(c.class < 12 && c.active.len() == EVENT_FRAMES && c.active.iter().any(|&a| a), "{}", c.id);
        assert_eq!(c.path, format!("events/{}/{}/{}.wav", c.split.name(), biseld::CLASS_NAMES[c.class], c.id));
        if let Some(prev) = fam_split.insert(&c.family, c.split) {
            assert_eq!(prev, c.split, "family {} in two splits", c.family);
        }
    }
    for s in Split::ALL {
        for class in 0..12 {
            assert!(
                index.clips_in(s).any(|c| c.class == class),
                "no {} clip in {}",
                biseld::CLASS_NAMES[class],
                s.name()
            );
        }
        assert!(index.backgrounds_in(s).count() > 0, "no background in {}", s.name());
    }
    // Spot-check a few files' format.
    for c in index.clips.iter().step_by(97) {
        let bytes = std::fs::read(dir.join(&c.path)).expect("clip file");
        let d = biseld::dsp::audio::decode_all(&bytes).expect("decodes");
        assert_eq!((d.channels.len(), d.sample_rate, d.channels[0].len()), (1, 32_000, EVENT_SAMPLES), "{}", c.path);
    }
}

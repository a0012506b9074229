//! Which corpus clips a Binaural Set file holds — for crediting the bundled demo clips
//! (ATTRIBUTION.md). Replans the file from the set's `meta.json` (the synthesizer is
//! deterministic: same corpus, HRTF and settings → same plan) and prints, for the events
//! that start in its first SECONDS, the slot, class, direction and the clip's source and
//! licence as Markdown list items.
//!
//! cargo run -p biseld --example demo_sources -- CORPUS_DIR HRTF.hrir SET_DIR SPLIT INDEX [SECONDS]
//! (SPLIT: train, valid, test, test-h, test-v, test-offgrid)

use biseld::data::synth::{Planner, SynthConfig, SynthSplit};

fn main() {
    if let Err(e) = run() {
        eprintln!("demo_sources: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() < 5 {
        return Err("usage: demo_sources CORPUS_DIR HRTF.hrir SET_DIR SPLIT INDEX [SECONDS]".into());
    }
    let read = |p: String| std::fs::read(&p).map_err(|e| format!("cannot read {p}: {e}"));
    let corpus = biseld::data::corpus::parse_index(
        &String::from_utf8(read(format!("{}/corpus.json", a[0]))?).map_err(|e| e.to_string())?,
    )
    .map_err(|e| e.to_string())?;
    let hrtf = biseld::hrtf::format::from_bytes(&read(a[1].clone())?).map_err(|e| e.to_string())?;
    let meta: serde_json::Value =
        serde_json::from_slice(&read(format!("{}/meta.json", a[2]))?).map_err(|e| format!("meta.json: {e}"))?;
    let cfg: SynthConfig =
        serde_json::from_value(meta["settings"]["config"].clone()).map_err(|e| format!("meta.json settings: {e}"))?;
    let want = meta["settings"]["corpus_manifest_sha256"].as_str().unwrap_or_default();
    if want != corpus.manifest_sha256 {
        return Err(format!(
            "the set was made from manifest {want}, the corpus is of {}: give the corpus it was made from",
            corpus.manifest_sha256
        ));
    }
    let split =
        SynthSplit::ALL.into_iter().find(|s| s.name() == a[3]).ok_or_else(|| format!("unknown split {}", a[3]))?;
    let index: u64 = a[4].parse().map_err(|_| format!("file index {} is not a number", a[4]))?;
    let seconds: f64 = a.get(5).map_or(Ok(60.0), |s| s.parse().map_err(|_| format!("seconds {s} is not a number")))?;
    let planner = Planner::new(&corpus, &hrtf, &cfg).map_err(|e| e.to_string())?;
    let slot_s = biseld::data::corpus::EVENT_SAMPLES / biseld::SAMPLE_RATE as usize;
    let mut events = planner.plan(split, index).events;
    events.sort_by_key(|e| e.slot);
    for e in events.iter().filter(|e| ((e.slot * slot_s) as f64) < seconds) {
        let c = &corpus.clips[e.clip];
        let d = hrtf.directions()[e.direction];
        println!(
            "- {}–{} s, {} at {:.0}°/{:.0}°: `{}` — {} ({})",
            e.slot * slot_s,
            (e.slot + 1) * slot_s,
            biseld::CLASS_NAMES[e.class],
            d.azimuth,
            d.elevation,
            c.id,
            c.source,
            c.licence
        );
    }
    Ok(())
}

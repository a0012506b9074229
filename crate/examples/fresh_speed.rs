//! What fresh training data costs per file: anechoic, in a room, through a varied head, the
//! training mix (half rooms, half varied heads), pitched, and the campaign's mix, rendered and turned into BTFF sequences on one
//! thread, as the trainer's prefetch thread does (docs/CONDITIONS.md, "Measured").
//!
//! cargo run --release -p biseld --example fresh_speed -- CORPUS_DIR HRTF.hrir [FILES]

use std::sync::Arc;
use std::time::Instant;

use biseld::data::corpus::Split;
use biseld::data::synth::MemoryClips;
use biseld::dsp::audio::{decode_32k, decode_all, ChannelPick};
use biseld::features::btff::BtffConfig;
use biseld::model::fresh::{FreshConfig, FreshData, Workspace};

fn main() {
    if let Err(e) = run() {
        eprintln!("fresh_speed: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.len() < 2 {
        return Err("usage: fresh_speed CORPUS_DIR HRTF.hrir [FILES]".into());
    }
    let files: u64 = a.get(2).map_or(Ok(12), |s| s.parse().map_err(|_| format!("FILES {s} is not a number")))?;
    let read = |p: &str| std::fs::read(p).map_err(|e| format!("cannot read {p}: {e}"));
    let corpus = biseld::data::corpus::parse_index(
        &String::from_utf8(read(&format!("{}/corpus.json", a[0]))?).map_err(|e| e.to_string())?,
    )
    .map_err(|e| e.to_string())?;
    let hrtf = biseld::hrtf::format::from_bytes(&read(&a[1])?).map_err(|e| e.to_string())?;
    let mut clips = MemoryClips::default();
    for c in corpus.clips_in(Split::Train) {
        let d = decode_all(&read(&format!("{}/{}", a[0], c.path))?).map_err(|e| e.to_string())?;
        clips.events.insert(c.id.clone(), d.channels.into_iter().next().unwrap_or_default());
    }
    for b in corpus.backgrounds_in(Split::Train) {
        let s = decode_32k(&read(&format!("{}/{}", a[0], b.path))?, ChannelPick::Stereo).map_err(|e| e.to_string())?;
        clips.backgrounds.insert(b.id.clone(), s);
    }
    let (corpus, hrtf, clips) = (Arc::new(corpus), Arc::new(hrtf), Arc::new(clips));
    let plain = FreshConfig { room_fraction: 0.0, head_fraction: 0.0, head_variants: 0, ..FreshConfig::default() };
    let mixes = [
        ("anechoic, MIT KEMAR", plain.clone()),
        ("every file in a room", FreshConfig { room_fraction: 1.0, ..plain.clone() }),
        ("every file through a varied head", FreshConfig { head_fraction: 1.0, head_variants: 32, ..plain.clone() }),
        ("the default mix (rooms 0.5, heads 0.5)", FreshConfig::default()),
        ("every event pitched (±2 semitones)", FreshConfig { pitch_semitones: 2.0, ..plain.clone() }),
        (
            "the campaign's mix (rooms 0.5, heads 0.5, pitch ±1)",
            FreshConfig { pitch_semitones: 1.0, ..FreshConfig::default() },
        ),
    ];
    println!("| files | s per file, one thread |");
    println!("|---|---|");
    for (name, cfg) in mixes {
        let t = Instant::now();
        let data = FreshData::new(cfg, corpus.clone(), hrtf.clone(), clips.clone(), BtffConfig::default())
            .map_err(|e| e.to_string())?;
        let setup = t.elapsed().as_secs_f64();
        let mut w = Workspace::default();
        let t = Instant::now();
        for n in 0..files {
            data.file(n, &mut w).map_err(|e| e.to_string())?;
        }
        println!("| {name} | {:.3} (set-up {setup:.2} s) |", t.elapsed().as_secs_f64() / files as f64);
    }
    Ok(())
}

//! `biseld corpus build`: the pipeline. Pure steps come from `biseld::data::corpus`; this file
//! orders them, runs the external programs and writes the files.
//!
//! Crash safety: every file is written under a temporary name and renamed; `corpus.json`
//! is removed at the start and written last, so an interrupted build never looks complete.
//! A rerun reuses the package cache and rewrites everything else (the build is deterministic,
//! so unchanged inputs give identical files); files of an earlier build that the new index
//! does not list are deleted.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use biseld::data::corpus::assemble::{
    self, assign_splits, finish_sample, join_licences, BackgroundAudio as Bg, Ingredient, Origin, Sample,
    BACKGROUND_DBFS,
};
use biseld::data::corpus::attribution;
use biseld::data::corpus::manifest::{sha256_hex, Manifest, Role};
use biseld::data::corpus::{
    signal, split, Background, CorpusIndex, EventClip, Split, BACKGROUND_SECONDS, EVENT_SAMPLES,
};
use biseld::dsp::audio::{self, Decoded, Stereo};
use biseld::rng::{hash_str, Rng};
use biseld::{CLASS_NAMES, SAMPLE_RATE};

use super::{debs, tts, BuildArgs};
use crate::cli::io::write_atomic;

/// Most 5-s windows taken from one long real recording (one family).
const MAX_WINDOWS: usize = 3;
fn slug(s: &str) -> String {
    let mut out = String::new();
    for ch in s.chars() {
        if ch.is_ascii_alphanumeric() {
            out.push(ch.to_ascii_lowercase());
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    out.trim_matches('-').to_string()
}

/// Mono, 32 kHz, with its own leading/trailing silence removed.
fn to_mono_32k(d: &Decoded, what: &str) -> anyhow::Result<Vec<f32>> {
    let mono = signal::downmix(&d.channels);
    if mono.is_empty() {
        bail!("{what} decodes to no samples: the manifest entry is wrong; regenerate the manifest");
    }
    let st = Stereo { left: mono.clone(), right: mono, sample_rate: d.sample_rate };
    let r = audio::resample(&st, SAMPLE_RATE).with_context(|| format!("cannot resample {what}"))?;
    Ok(signal::trim_silence(&r.left).to_vec())
}

/// The output folder, the package cache and the scratch folder of a build.
struct Dirs {
    out: PathBuf,
    index: PathBuf,
    cache: PathBuf,
    work: PathBuf,
}

/// The speech synthesizers' versions (they go into the clips' sources and the attribution).
struct Tools {
    espeak: String,
    flite: String,
}

/// The Debian packages of the manifest, fetched into the cache.
struct Packages {
    paths: BTreeMap<String, PathBuf>,
    bytes: u64,
    downloaded_now: u64,
}

pub fn run(a: BuildArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let (manifest, text) = super::load_manifest(a.manifest.as_ref())?;
    let manifest_sha = sha256_hex(text.as_bytes());
    let dirs = prepare_dirs(&a)?;
    eprintln!(
        "corpus build → {} (manifest {} files, sha256 {}…, seed {})",
        dirs.out.display(),
        manifest.files.len(),
        &manifest_sha[..12],
        a.seed
    );
    let mut apt_updated = false;
    let tools = ensure_tools(a.no_install, &mut apt_updated)?;

    let t = Instant::now();
    let packages = fetch_packages(&manifest, &dirs.cache, &mut apt_updated)?;
    let dl_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let decoded = decode_packages(&manifest, &packages, &dirs.work)?;
    let ex_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut samples = recorded_samples(&manifest, &decoded, a.seed)?;
    eprintln!("[events] {} recorded samples from {} manifest units", samples.len(), manifest.event_units().len());
    samples.extend(speech_samples(&tools, a.seed, &dirs.work)?);
    let procedural = procedural_samples(&samples, a.per_class, a.seed);
    samples.extend(procedural);
    let ev_s = t.elapsed().as_secs_f64();
    let (split_of, split_notes) = assign_splits(&samples, a.seed)?;
    check_band_mix(&samples)?;

    let t = Instant::now();
    let mut bgs = recorded_backgrounds(&manifest, &decoded, a.seed)?;
    bgs.extend(assemble::synthetic_backgrounds(&ingredients(&manifest, &decoded)?, &samples, &split_of, a.seed));
    let bg_s = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut expected: BTreeSet<PathBuf> = BTreeSet::new();
    let clips = write_events(&dirs.out, &mut samples, &split_of, &mut expected)?;
    let backgrounds = write_backgrounds(&dirs.out, &bgs, &mut expected)?;
    let removed = remove_stale(&dirs.out, &expected)?;
    if removed > 0 {
        eprintln!("[clean] removed {removed} files of an earlier build");
    }
    let wr_s = t.elapsed().as_secs_f64();

    let index =
        CorpusIndex { version: CorpusIndex::VERSION, manifest_sha256: manifest_sha, clips, backgrounds, packed: None };
    let timings = [
        ("packages", dl_s),
        ("extract+verify+decode", ex_s),
        ("events", ev_s),
        ("backgrounds", bg_s),
        ("write", wr_s),
        ("total", t0.elapsed().as_secs_f64()),
    ];
    let report = render_report(
        &index,
        &samples,
        &split_notes,
        packages.bytes,
        packages.downloaded_now,
        &timings,
        &tools.espeak,
        &tools.flite,
        a.seed,
    );
    write_index(&manifest, &dirs, &index, &tools, &report)?;
    eprintln!("{report}");
    eprintln!(
        "done in {:.0} s: {} event clips, {} backgrounds → {}",
        t0.elapsed().as_secs_f64(),
        index.clips.len(),
        index.backgrounds.len(),
        dirs.index.display()
    );
    Ok(())
}

/// Creates the output folder and a clean scratch folder, and removes an old `corpus.json`
/// (written last: an interrupted build never looks complete).
fn prepare_dirs(a: &BuildArgs) -> anyhow::Result<Dirs> {
    let out = a.out.clone();
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create the output folder {}", out.display()))?;
    let index = out.join("corpus.json");
    if index.exists() {
        std::fs::remove_file(&index).with_context(|| format!("cannot remove the old {}", index.display()))?;
    }
    let cache = a.cache.clone().unwrap_or_else(|| out.join(".cache"));
    let work = out.join(".work.partial");
    if work.exists() {
        std::fs::remove_dir_all(&work).with_context(|| format!("cannot clean {}", work.display()))?;
    }
    std::fs::create_dir_all(&work).with_context(|| format!("cannot create {}", work.display()))?;
    Ok(Dirs { out, index, cache, work })
}

/// Checks for apt-get and dpkg-deb, installs espeak-ng and flite when missing (unless
/// `no_install`), and reads their versions.
fn ensure_tools(no_install: bool, apt_updated: &mut bool) -> anyhow::Result<Tools> {
    for tool in ["apt-get", "dpkg-deb"] {
        if !debs::have(tool) {
            bail!("`{tool}` is not available: the corpus is built from Debian packages and needs apt-get and dpkg-deb (a Debian or Ubuntu system)");
        }
    }
    if !debs::have("espeak-ng") || !debs::have("flite") {
        if no_install {
            bail!("espeak-ng and flite are needed for the speech clips: install them (apt-get install espeak-ng flite) or drop --no-install");
        }
        eprintln!("[tools] installing espeak-ng and flite with apt-get …");
        debs::apt_install(&["espeak-ng", "flite"], apt_updated)?;
    }
    let espeak = debs::package_version("espeak-ng").unwrap_or_else(|| "unknown".into());
    let flite = debs::package_version("flite").unwrap_or_else(|| "unknown".into());
    eprintln!("[tools] espeak-ng {espeak}, flite {flite}");
    Ok(Tools { espeak, flite })
}

/// Phase 1: the manifest's packages, from the cache or downloaded into it.
fn fetch_packages(manifest: &Manifest, cache: &Path, apt_updated: &mut bool) -> anyhow::Result<Packages> {
    let pkgs = manifest.packages();
    let mut p = Packages { paths: BTreeMap::new(), bytes: 0, downloaded_now: 0 };
    for (i, (pkg, ver)) in pkgs.iter().enumerate() {
        let (path, fresh) = debs::ensure_deb(cache, pkg, ver, apt_updated)?;
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        p.bytes += size;
        if fresh {
            p.downloaded_now += size;
        }
        eprintln!(
            "[package {}/{}] {pkg} {ver}: {:.1} MB {}",
            i + 1,
            pkgs.len(),
            size as f64 / 1e6,
            if fresh { "downloaded" } else { "cached" }
        );
        p.paths.insert(pkg.to_string(), path);
    }
    Ok(p)
}

/// Phase 2: the manifest's files extracted from their packages, checked against their
/// sha256 and decoded, by manifest index.
fn decode_packages(manifest: &Manifest, packages: &Packages, work: &Path) -> anyhow::Result<HashMap<usize, Decoded>> {
    let mut decoded: HashMap<usize, Decoded> = HashMap::new();
    for (i, (pkg, path)) in packages.paths.iter().enumerate() {
        let files = debs::read_package_files(manifest, pkg, path, work)?;
        let n = files.len();
        for (idx, bytes) in files {
            let f = &manifest.files[idx];
            let d = audio::decode_all(&bytes)
                .with_context(|| format!("cannot decode {pkg}:{} (sha256 verified)", f.path))?;
            decoded.insert(idx, d);
        }
        eprintln!("[verify {}/{}] {pkg}: {n} files, sha256 ok", i + 1, packages.paths.len());
    }
    Ok(decoded)
}

/// Phase 3: the recorded event samples, up to [`MAX_WINDOWS`] loud windows of each
/// manifest unit (one file, or several concatenated with short gaps).
fn recorded_samples(manifest: &Manifest, decoded: &HashMap<usize, Decoded>, seed: u64) -> anyhow::Result<Vec<Sample>> {
    let mut samples: Vec<Sample> = Vec::new();
    let mut per_family: HashMap<String, usize> = HashMap::new();
    for unit in manifest.event_units() {
        let f0 = &manifest.files[unit[0]];
        let class = f0.class.unwrap_or(0);
        let mut parts = Vec::new();
        let mut rate_orig = u32::MAX;
        for &i in &unit {
            let f = &manifest.files[i];
            let d = &decoded[&i];
            rate_orig = rate_orig.min(d.sample_rate);
            parts.push(to_mono_32k(d, &format!("{}:{}", f.package, f.path))?);
        }
        let x = signal::concat_with_gaps(&parts, SAMPLE_RATE as usize / 4);
        let k = per_family.entry(f0.family.clone()).or_insert(0);
        let starts = signal::loud_windows(&x, EVENT_SAMPLES, MAX_WINDOWS);
        let paths: Vec<&str> = unit.iter().map(|&i| manifest.files[i].path.as_str()).collect();
        let licence = join_licences(unit.iter().map(|&i| manifest.files[i].licence.as_str()));
        for &s in &starts {
            let id = format!("{}-{}", slug(&f0.family), *k);
            *k += 1;
            let mut rng = Rng::new(hash_str(&format!("{seed}/{id}")));
            let clip = signal::fit_to_length(&x, EVENT_SAMPLES, s, rng.f64());
            let window = if x.len() > EVENT_SAMPLES {
                format!(" @{:.2}s", s as f64 / f64::from(SAMPLE_RATE))
            } else {
                String::new()
            };
            let source = format!("deb:{}={}:{}{window}", f0.package, f0.version, paths.join(" + "));
            match finish_sample(
                clip,
                id,
                class,
                f0.family.clone(),
                Origin::Recorded,
                source,
                licence.clone(),
                rate_orig,
            ) {
                Ok(smp) => samples.push(smp),
                Err(silent) => eprintln!("  {silent}"),
            }
        }
    }
    Ok(samples)
}

/// Phase 4: the speech clips, rendered by espeak-ng and flite.
fn speech_samples(tools: &Tools, seed: u64, work: &Path) -> anyhow::Result<Vec<Sample>> {
    let voices = tts::voices();
    let n_utt: usize = voices.iter().map(|v| v.clips).sum();
    let mut samples = Vec::new();
    let mut done = 0;
    for v in &voices {
        for k in 0..v.clips {
            let utt = tts::render(v, k, seed, work)?;
            let d =
                audio::decode_all(&utt.wav).with_context(|| format!("cannot decode the output of {}", utt.recipe))?;
            let x = to_mono_32k(&d, &utt.recipe)?;
            let start = signal::loud_windows(&x, EVENT_SAMPLES, 1)[0];
            let id = format!("{}-{k}", slug(&v.family()));
            let mut rng = Rng::new(hash_str(&format!("{seed}/{id}")));
            let clip = signal::fit_to_length(&x, EVENT_SAMPLES, start, rng.f64());
            let (ver, lic) = if v.program == "espeak-ng" {
                (&tools.espeak, "GPL-3.0-or-later")
            } else {
                (&tools.flite, "LicenseRef-CMU-Flite")
            };
            let source = format!("tts:{} {ver}: {}", v.program, utt.recipe);
            match finish_sample(clip, id, v.class, v.family(), Origin::Tts, source, lic.into(), d.sample_rate) {
                Ok(s) => samples.push(s),
                Err(silent) => eprintln!("  {silent}"),
            }
            done += 1;
        }
        eprint!("\r[speech] {done}/{n_utt} utterances");
    }
    eprintln!();
    Ok(samples)
}

/// Phase 5: procedural clips for every class with fewer than `per_class` samples in `have`
/// ([`assemble::procedural_tasks`]), rendered on worker threads.
fn procedural_samples(have: &[Sample], per_class: usize, seed: u64) -> Vec<Sample> {
    let tasks = assemble::procedural_tasks(have, per_class);
    let total_tasks = tasks.len();
    let progress = std::sync::atomic::AtomicUsize::new(0);
    let render = |t: &assemble::ProceduralTask| {
        let n = progress.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if n.is_multiple_of(25) || n == total_tasks {
            eprint!("\r[synthesis] {n}/{total_tasks} clips");
        }
        assemble::procedural_sample(*t, seed).inspect_err(|silent| eprintln!("  {silent}")).ok()
    };
    let threads = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1).clamp(1, 8);
    let chunk = total_tasks.div_ceil(threads).max(1);
    let synth: Vec<Option<Sample>> = std::thread::scope(|sc| {
        let render = &render;
        let handles: Vec<_> =
            tasks.chunks(chunk).map(|part| sc.spawn(move || part.iter().map(render).collect::<Vec<_>>())).collect();
        handles.into_iter().flat_map(|h| h.join().unwrap_or_default()).collect()
    });
    eprintln!();
    synth.into_iter().flatten().collect()
}

/// The band-limitation rule per class: band-limited sources (≤ 16 kHz sample rate) must
/// be a minority.
fn check_band_mix(samples: &[Sample]) -> anyhow::Result<()> {
    for (class, name) in CLASS_NAMES.iter().enumerate() {
        let rates: Vec<u32> = samples.iter().filter(|s| s.class == class).map(|s| s.rate_orig).collect();
        if let Err((narrow, total)) = signal::check_band_mix(&rates) {
            bail!(
                "class {name}: {narrow} of {total} samples come from band-limited sources (≤ 16 kHz sample rate); they must be a minority \
                 (ILD/SC cues live in 5–16 kHz): add full-band sources for this class to the manifest"
            );
        }
    }
    Ok(())
}

/// Phase 6: the manifest's background recordings, 32 kHz, looped to
/// [`BACKGROUND_SECONDS`] and levelled, each family in a split of its own draw.
fn recorded_backgrounds(manifest: &Manifest, decoded: &HashMap<usize, Decoded>, seed: u64) -> anyhow::Result<Vec<Bg>> {
    let bg_len = BACKGROUND_SECONDS * SAMPLE_RATE as usize;
    let mut bgs: Vec<Bg> = Vec::new();
    for (i, f) in manifest.files.iter().enumerate().filter(|(_, f)| f.role == Role::Background) {
        let d = &decoded[&i];
        let (l, r) = if d.channels.len() >= 2 {
            (d.channels[0].clone(), d.channels[1].clone())
        } else {
            // Mono: decorrelate the ears by a circular shift of a third of the clip.
            let x = d.channels[0].clone();
            let mut y = x.clone();
            y.rotate_left(x.len() / 3);
            (x, y)
        };
        let st = audio::resample(&Stereo { left: l, right: r, sample_rate: d.sample_rate }, SAMPLE_RATE)
            .with_context(|| format!("cannot resample {}", f.path))?;
        let (mut l, mut r) = signal::loop_to_length(&st.left, &st.right, bg_len, SAMPLE_RATE as usize);
        signal::normalize_stereo(&mut l, &mut r, BACKGROUND_DBFS);
        let looped =
            if st.left.len() < bg_len { format!(", looped from {:.1} s", st.duration_s()) } else { String::new() };
        bgs.push(Bg {
            id: slug(&f.family),
            family: f.family.clone(),
            split: Split::Train,
            synthetic: false,
            source: format!(
                "deb:{}={}:{} ({} ch, {} Hz{looped})",
                f.package,
                f.version,
                f.path,
                d.channels.len(),
                d.sample_rate
            ),
            licence: f.licence.clone(),
            left: l,
            right: r,
        });
    }
    let families: Vec<(String, usize)> = bgs.iter().map(|b| (b.family.clone(), 1)).collect();
    let split_of: HashMap<String, Split> = split::assign(&families, seed ^ 0xB6).into_iter().collect();
    for b in &mut bgs {
        b.split = split_of[&b.family];
    }
    Ok(bgs)
}

/// The manifest's ingredient recordings (mixed into the synthetic traffic), mono 32 kHz.
fn ingredients(manifest: &Manifest, decoded: &HashMap<usize, Decoded>) -> anyhow::Result<Vec<Ingredient>> {
    manifest
        .files
        .iter()
        .enumerate()
        .filter(|(_, f)| f.role == Role::Ingredient)
        .map(|(i, f)| {
            Ok(Ingredient {
                audio: to_mono_32k(&decoded[&i], &f.path)?,
                licence: f.licence.clone(),
                name: format!("{}:{}", f.package, f.path),
            })
        })
        .collect()
}

/// Phase 8a: the event clips' WAVs (sorted by class and id), listed in `expected`; returns
/// their index entries sorted by split, class and id.
fn write_events(
    out: &Path,
    samples: &mut [Sample],
    split_of: &HashMap<String, Split>,
    expected: &mut BTreeSet<PathBuf>,
) -> anyhow::Result<Vec<EventClip>> {
    let mut clips: Vec<EventClip> = Vec::new();
    let mut seen_ids: BTreeSet<String> = BTreeSet::new();
    samples.sort_by(|x, y| (x.class, &x.id).cmp(&(y.class, &y.id)));
    for (n, s) in samples.iter().enumerate() {
        if !seen_ids.insert(s.id.clone()) {
            bail!("two samples share the id {}: make manifest family names unique", s.id);
        }
        let sp = split_of[&s.family];
        let rel = format!("events/{}/{}/{}.wav", sp.name(), CLASS_NAMES[s.class], s.id);
        let path = out.join(&rel);
        write_atomic(&path, &signal::encode_mono_wav_f32(&s.audio, SAMPLE_RATE))?;
        expected.insert(path);
        clips.push(EventClip {
            id: s.id.clone(),
            class: s.class,
            split: sp,
            path: rel,
            source: s.source.clone(),
            family: s.family.clone(),
            synthetic: s.origin != Origin::Recorded,
            sample_rate_orig: s.rate_orig,
            bandwidth_hz: s.bw99,
            licence: s.licence.clone(),
            active: s.active.clone(),
        });
        if (n + 1) % 50 == 0 || n + 1 == samples.len() {
            eprint!("\r[write] {}/{} event clips", n + 1, samples.len());
        }
    }
    eprintln!();
    clips.sort_by(|x, y| (x.split, x.class, &x.id).cmp(&(y.split, y.class, &y.id)));
    Ok(clips)
}

/// Phase 8b: the backgrounds' WAVs, listed in `expected`; returns their index entries
/// sorted by split and id.
fn write_backgrounds(out: &Path, bgs: &[Bg], expected: &mut BTreeSet<PathBuf>) -> anyhow::Result<Vec<Background>> {
    let mut backgrounds = Vec::new();
    for b in bgs {
        let rel = format!("background/{}/{}.wav", b.split.name(), b.id);
        let path = out.join(&rel);
        let st = Stereo { left: b.left.clone(), right: b.right.clone(), sample_rate: SAMPLE_RATE };
        write_atomic(&path, &audio::encode_wav_f32(&st))?;
        expected.insert(path);
        backgrounds.push(Background {
            id: b.id.clone(),
            split: b.split,
            path: rel,
            source: b.source.clone(),
            synthetic: b.synthetic,
            licence: b.licence.clone(),
            seconds: BACKGROUND_SECONDS as f32,
        });
    }
    eprintln!("[write] {} backgrounds", backgrounds.len());
    backgrounds.sort_by(|x, y| (x.split, &x.id).cmp(&(y.split, &y.id)));
    Ok(backgrounds)
}

/// Phase 9: ATTRIBUTION.md, REPORT.md, and `corpus.json` last (its presence says the build
/// is complete); the scratch folder goes.
fn write_index(
    manifest: &Manifest,
    dirs: &Dirs,
    index: &CorpusIndex,
    tools: &Tools,
    report: &str,
) -> anyhow::Result<()> {
    let attr = attribution::render(
        manifest,
        &super::generated_sources(&tools.espeak, &tools.flite),
        "# Attribution of this corpus\n\nGenerated by `biseld corpus build` from the committed manifest.",
    );
    write_atomic(&dirs.out.join("ATTRIBUTION.md"), attr.as_bytes())?;
    write_atomic(&dirs.out.join("REPORT.md"), report.as_bytes())?;
    let json = serde_json::to_vec_pretty(index).context("cannot serialize corpus.json")?;
    let _ = std::fs::remove_dir_all(&dirs.work);
    write_atomic(&dirs.index, &json)
}

/// Deletes files under events/ and background/ that the new index does not list (and
/// leftover `.partial` files). Returns how many were removed.
fn remove_stale(out: &Path, expected: &BTreeSet<PathBuf>) -> anyhow::Result<usize> {
    fn walk(dir: &Path, files: &mut Vec<PathBuf>) {
        if let Ok(rd) = std::fs::read_dir(dir) {
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    walk(&p, files);
                } else {
                    files.push(p);
                }
            }
        }
    }
    let mut files = Vec::new();
    walk(&out.join("events"), &mut files);
    walk(&out.join("background"), &mut files);
    let mut n = 0;
    for f in files {
        if !expected.contains(&f) {
            std::fs::remove_file(&f).with_context(|| format!("cannot remove the stale file {}", f.display()))?;
            n += 1;
        }
    }
    Ok(n)
}

fn median(v: Vec<f32>) -> f32 {
    biseld::metrics::median(v.into_iter().map(f64::from)).map_or(0.0, |m| m as f32)
}

#[allow(clippy::too_many_arguments)]
fn render_report(
    index: &CorpusIndex,
    samples: &[Sample],
    notes: &[String],
    deb_bytes: u64,
    downloaded: u64,
    timings: &[(&str, f64)],
    espeak: &str,
    flite: &str,
    seed: u64,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Corpus build report\n");
    let _ =
        writeln!(s, "manifest sha256 `{}`, seed {seed}, espeak-ng {espeak}, flite {flite}\n", index.manifest_sha256);
    let _ = writeln!(
        s,
        "Packages: {:.1} MB of .deb files ({:.1} MB downloaded in this run).\n",
        deb_bytes as f64 / 1e6,
        downloaded as f64 / 1e6
    );
    let _ = writeln!(s, "## Event clips per class\n");
    let _ = writeln!(s, "Seconds: clips × 5 s; active: seconds of active 100-ms frames. Band-limited: source sample rate ≤ 16 kHz. bw99: median frequency below which 99 % of the energy lies; edge: median upper band edge (−60 dB).\n");
    let _ = writeln!(s, "| class | clips | recorded | tts | procedural | seconds | active s (rec / gen) | train/valid/test | band-limited | bw99 Hz | edge Hz |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    let mut tot = [0usize; 4];
    for (c, name) in CLASS_NAMES.iter().enumerate() {
        let cs: Vec<&Sample> = samples.iter().filter(|x| x.class == c).collect();
        let count = |o: Origin| cs.iter().filter(|x| x.origin == o).count();
        let act = |rec: bool| {
            cs.iter()
                .filter(|x| (x.origin == Origin::Recorded) == rec)
                .map(|x| x.active.iter().filter(|&&a| a).count())
                .sum::<usize>() as f64
                * 0.1
        };
        let sp: Vec<usize> =
            Split::ALL.iter().map(|&p| index.clips.iter().filter(|x| x.class == c && x.split == p).count()).collect();
        let narrow = cs.iter().filter(|x| signal::is_narrowband(x.rate_orig)).count();
        let (r, t, p) = (count(Origin::Recorded), count(Origin::Tts), count(Origin::Procedural));
        tot[0] += cs.len();
        tot[1] += r;
        tot[2] += t;
        tot[3] += p;
        let _ = writeln!(
            s,
            "| {c} {name} | {} | {r} | {t} | {p} | {} | {:.1} / {:.1} | {}/{}/{} | {narrow} ({:.0} %) | {:.0} | {:.0} |",
            cs.len(),
            cs.len() * 5,
            act(true),
            act(false),
            sp[0],
            sp[1],
            sp[2],
            100.0 * narrow as f64 / cs.len().max(1) as f64,
            median(cs.iter().map(|x| x.bw99).collect()),
            median(cs.iter().map(|x| x.edge).collect()),
        );
    }
    let _ = writeln!(s, "| all | {} | {} | {} | {} | {} | | | | | |\n", tot[0], tot[1], tot[2], tot[3], tot[0] * 5);
    let _ = writeln!(s, "Source sample rates per class (clips):\n");
    for (c, name) in CLASS_NAMES.iter().enumerate() {
        let mut rates: BTreeMap<u32, usize> = BTreeMap::new();
        for x in samples.iter().filter(|x| x.class == c) {
            *rates.entry(x.rate_orig).or_insert(0) += 1;
        }
        let list: Vec<String> = rates.iter().map(|(r, n)| format!("{r} Hz × {n}")).collect();
        let _ = writeln!(s, "- {name}: {}", list.join(", "));
    }
    let _ = writeln!(s, "\n## Splits of small recorded sets (< 20 recorded samples)\n");
    for n in notes {
        let _ = writeln!(s, "- {n}");
    }
    let _ = writeln!(s, "\n## Backgrounds\n");
    for sp in Split::ALL {
        let b: Vec<&Background> = index.backgrounds.iter().filter(|b| b.split == sp).collect();
        let synth = b.iter().filter(|b| b.synthetic).count();
        let _ = writeln!(
            s,
            "- {}: {} ({} recorded, {} synthetic), {} s each",
            sp.name(),
            b.len(),
            b.len() - synth,
            synth,
            BACKGROUND_SECONDS
        );
    }
    let _ = writeln!(s, "\n## Timings (s)\n");
    for (k, v) in timings {
        let _ = writeln!(s, "- {k}: {v:.1}");
    }
    s
}

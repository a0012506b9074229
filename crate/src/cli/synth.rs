//! `biseld synth`: write the Binaural Set (60-s binaural mixtures + label CSVs) from a
//! corpus and an HRIR set. The mixing itself is `biseld::data::synth` (pure, shared with
//! on-the-fly training); this module reads clips, writes files atomically, resumes.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context as _};
use biseld::data::corpus::{Background, CorpusIndex, EventClip};
use biseld::data::render::Convolver;
use biseld::data::room::{BrirConfig, RoomRenderer};
use biseld::data::synth::{self, ClipSource, DirectionSet, SplitCounts, SynthConfig, SynthError, SynthSplit};
use biseld::dsp::audio::{self, Stereo};
use biseld::hrtf::format::fnv1a64;
use biseld::hrtf::HrirSet;
use serde::{Deserialize, Serialize};

use super::io::write_atomic;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Corpus folder (holds `corpus.json`, `events/`, `background/`; `biseld corpus build`).
    #[arg(long)]
    pub corpus: PathBuf,
    /// HRIR set (`.hrir`; default set: public/hrtf/mit_kemar.hrir).
    #[arg(long)]
    pub hrtf: PathBuf,
    /// Output folder: train/ valid/ test/ test-h/ test-v/ test-offgrid/ test-room/
    /// test-recorded/ valid-room/ valid-recorded/ and meta.json (docs/DATA.md, "Splits").
    /// A set there made by an older build without some of these splits is extended with
    /// them; its files stay.
    #[arg(long)]
    pub out: PathBuf,
    /// Training files; valid = test = test-offgrid = ⌈3N/14⌉, test-h = test-v = ⌈3N/28⌉.
    #[arg(long, default_value_t = synth::DEFAULT_TRAIN_FILES)]
    pub files: usize,
    /// Background SNR in dB over the events' active frames, or `clean`.
    #[arg(long, default_value = "clean", allow_hyphen_values = true)]
    pub snr: String,
    /// Directions of train and valid (test splits: grid48, horizontal, median, off-grid).
    #[arg(long, value_enum, default_value = "all")]
    pub directions: DirArg,
    /// Seed: the same seed, corpus, HRTF, build and machine give byte-identical files.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// `paper`: the thesis's counts (Table 4.2; ×5 with --snr, Tables 4.3–4.6). Written
    /// as meta.json only, for on-the-fly synthesis in training, unless --materialize.
    #[arg(long, value_enum)]
    pub preset: Option<PresetArg>,
    /// With --preset paper: write all the audio anyway (≈ 15 GB clean, 77 GB noisy).
    #[arg(long)]
    pub materialize: bool,
    /// Per-event random gain range, ± dB.
    #[arg(long, default_value_t = 10.0)]
    pub gain_db: f32,
    /// Delete what an earlier run left in --out and start again (otherwise a run with the
    /// same settings resumes, skipping complete files).
    #[arg(long)]
    pub restart: bool,
    /// Write only these splits (comma-separated: train, valid, test, test-h, test-v,
    /// test-offgrid, test-room, test-recorded, valid-room, valid-recorded); the others get 0
    /// files. A file depends on (seed, split, index) only, so these are the files a full set
    /// with the same seed has (the GPU job's validation set).
    #[arg(long, value_delimiter = ',')]
    pub splits: Vec<String>,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum DirArg {
    Grid48,
    Horizontal,
    Median,
    All,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum PresetArg {
    Paper,
}

impl From<DirArg> for DirectionSet {
    fn from(d: DirArg) -> Self {
        match d {
            DirArg::Grid48 => DirectionSet::Grid48,
            DirArg::Horizontal => DirectionSet::Horizontal,
            DirArg::Median => DirectionSet::Median,
            DirArg::All => DirectionSet::All,
        }
    }
}

/// `meta.json` of a Binaural Set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    pub format: String,
    /// Everything that determines the files: a resumed run must match it.
    pub settings: Settings,
    /// Files per split on disk (0 for splits of an on-the-fly set).
    pub counts: SplitCounts,
    pub total_files: usize,
    /// Audio written (false: an on-the-fly set, `--preset paper` without --materialize).
    pub materialized: bool,
    pub complete: bool,
    /// SNR achieved, over all files (dB): min, mean, max; null when clean.
    pub snr_achieved_db: Option<(f64, f64, f64)>,
    /// HRTF directions used per split.
    pub directions_per_split: Vec<(String, usize)>,
    pub snr_definition: String,
    pub build: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    pub config: SynthConfig,
    pub hrtf_file: String,
    pub hrtf_name: String,
    pub hrtf_fnv1a64: String,
    pub corpus_manifest_sha256: String,
    pub corpus_index_fnv1a64: String,
}

const SNR_DEFINITION: &str = "10·log10(P_events / P_background), P = mean square over both channels of the samples in the 100-ms frames where at least one event is active";

/// Reads clips from the corpus folder.
pub struct FileClips {
    pub dir: PathBuf,
}

impl ClipSource for FileClips {
    fn event(&self, clip: &EventClip) -> Result<Vec<f32>, SynthError> {
        let path = self.dir.join(&clip.path);
        let bad = |detail: String| SynthError::BadClip {
            id: clip.id.clone(),
            detail: format!("{}: {detail}", path.display()),
        };
        let bytes = std::fs::read(&path).map_err(|e| bad(format!("cannot read it ({e}); rebuild the corpus")))?;
        let d = audio::decode_all(&bytes).map_err(|e| bad(e.to_string()))?;
        if d.channels.len() != 1 || d.sample_rate != biseld::SAMPLE_RATE {
            return Err(bad(format!(
                "{} channels at {} Hz; event clips must be mono at 32000 Hz: rebuild the corpus",
                d.channels.len(),
                d.sample_rate
            )));
        }
        Ok(d.channels.into_iter().next().unwrap_or_default())
    }

    fn background(&self, bg: &Background) -> Result<Stereo, SynthError> {
        let path = self.dir.join(&bg.path);
        let bad = |detail: String| SynthError::BadBackground {
            id: bg.id.clone(),
            detail: format!("{}: {detail}", path.display()),
        };
        let bytes = std::fs::read(&path).map_err(|e| bad(format!("cannot read it ({e}); rebuild the corpus")))?;
        let st = audio::decode(&bytes, audio::ChannelPick::Stereo).map_err(|e| bad(e.to_string()))?;
        if st.sample_rate != biseld::SAMPLE_RATE {
            return Err(bad(format!("{} Hz; backgrounds must be 32000 Hz: rebuild the corpus", st.sample_rate)));
        }
        Ok(st)
    }
}

/// `counts` with the splits not named in `names` (when any are) set to 0 files.
fn only_splits(mut counts: SplitCounts, names: &[String]) -> anyhow::Result<SplitCounts> {
    if names.is_empty() {
        return Ok(counts);
    }
    for n in names {
        if !SynthSplit::ALL.iter().any(|s| s.name() == n.trim()) {
            let all: Vec<&str> = SynthSplit::ALL.iter().map(|s| s.name()).collect();
            bail!("--splits: unknown split {n:?}; choose from {}", all.join(", "));
        }
    }
    let keep = |s: SynthSplit| names.iter().any(|n| n.trim() == s.name());
    for s in SynthSplit::ALL {
        if !keep(s) {
            *counts.get_mut(s) = 0;
        }
    }
    Ok(counts)
}

fn parse_snr(s: &str) -> anyhow::Result<Option<f32>> {
    if s.eq_ignore_ascii_case("clean") || s.eq_ignore_ascii_case("none") {
        return Ok(None);
    }
    let v: f32 = s
        .trim_end_matches("dB")
        .trim()
        .parse()
        .with_context(|| format!("--snr {s}: give a number of dB (e.g. 20) or `clean`"))?;
    Ok(Some(v))
}

pub fn load_corpus(dir: &Path) -> anyhow::Result<(CorpusIndex, Vec<u8>)> {
    let path = dir.join("corpus.json");
    let bytes = std::fs::read(&path).with_context(|| {
        format!(
            "cannot read {} (build the corpus first: `biseld corpus build --out {}`)",
            path.display(),
            dir.display()
        )
    })?;
    let index: CorpusIndex = serde_json::from_slice(&bytes)
        .with_context(|| format!("{} is not a valid corpus index: rebuild the corpus", path.display()))?;
    if index.version != CorpusIndex::VERSION {
        bail!(
            "{} has index version {}, this build reads {}: rebuild the corpus",
            path.display(),
            index.version,
            CorpusIndex::VERSION
        );
    }
    Ok((index, bytes))
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let (corpus, corpus_bytes) = load_corpus(&a.corpus)?;
    let hrtf_bytes = std::fs::read(&a.hrtf).with_context(|| {
        format!("cannot read the HRTF file {} (the default set is public/hrtf/mit_kemar.hrir)", a.hrtf.display())
    })?;
    let hrtf = biseld::hrtf::format::from_bytes(&hrtf_bytes)
        .with_context(|| format!("cannot use {} as an HRIR set", a.hrtf.display()))?;
    let snr_db = parse_snr(&a.snr)?;
    let paper = matches!(a.preset, Some(PresetArg::Paper));
    let counts = if paper { SplitCounts::paper(snr_db.is_some()) } else { SplitCounts::from_train(a.files) };
    let mut counts = only_splits(counts, &a.splits)?;
    // The recorded-only splits need recorded clips; a corpus without any skips them unless asked for.
    for s in SynthSplit::ALL.into_iter().filter(|s| s.recorded_only()) {
        let cs = s.clip_split();
        if counts.get(s) == 0 || corpus.clips.iter().any(|c| c.split == cs && !c.synthetic) {
            continue;
        }
        let (name, clips) = (s.name(), cs.name());
        if a.splits.iter().any(|n| n.trim() == name) {
            bail!("--splits {name}: the corpus has no recorded {clips} clips (all are procedural or synthesized speech); build a corpus with recordings");
        }
        eprintln!("{name}: the corpus has no recorded {clips} clips, so this set has no {name} files");
        *counts.get_mut(s) = 0;
    }
    let cfg = SynthConfig {
        seed: a.seed,
        snr_db,
        directions: a.directions.into(),
        gain_db: a.gain_db,
        counts,
        ..SynthConfig::default()
    };
    let planner = synth::Planner::new(&corpus, &hrtf, &cfg).context("cannot plan the Binaural Set")?;
    let settings = Settings {
        config: cfg.clone(),
        hrtf_file: a.hrtf.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        hrtf_name: hrtf.info().name.clone(),
        hrtf_fnv1a64: format!("{:016x}", fnv1a64(&hrtf_bytes)),
        corpus_manifest_sha256: corpus.manifest_sha256.clone(),
        corpus_index_fnv1a64: format!("{:016x}", fnv1a64(&corpus_bytes)),
    };
    let materialize = !paper || a.materialize;
    let directions_per_split: Vec<(String, usize)> =
        SynthSplit::ALL.iter().map(|s| (s.name().to_string(), planner.directions(*s).len())).collect();
    let mut meta = Meta {
        format: "biseld-binaural-set/1".into(),
        settings: settings.clone(),
        counts,
        total_files: counts.total(),
        materialized: materialize,
        complete: false,
        snr_achieved_db: None,
        directions_per_split,
        snr_definition: SNR_DEFINITION.into(),
        build: concat!("biseld ", env!("CARGO_PKG_VERSION")).into(),
    };
    let meta_path = a.out.join("meta.json");
    if !prepare_out(&a, &meta_path, &settings, materialize)? {
        return Ok(());
    }
    write_atomic(&meta_path, &pretty(&meta)?)?;
    if !materialize {
        eprintln!(
            "wrote {} (on-the-fly set, {} files per epoch; no audio): a trainer renders each file with biseld::data::synth::{{Planner::plan, render_file}} from (corpus, seed). Add --materialize to write the audio.",
            meta_path.display(),
            counts.total()
        );
        meta.complete = true;
        write_atomic(&meta_path, &pretty(&meta)?)?;
        return Ok(());
    }
    let (skipped, snrs) = write_files(&a, &corpus, &hrtf, &planner, &counts)?;
    // Only when every file was made by this run (a resumed run did not measure the rest).
    if !snrs.is_empty() && skipped == 0 {
        let min = snrs.iter().copied().fold(f64::INFINITY, f64::min);
        let max = snrs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mean = snrs.iter().sum::<f64>() / snrs.len() as f64;
        meta.snr_achieved_db = Some((round3(min), round3(mean), round3(max)));
    }
    meta.complete = true;
    write_atomic(&meta_path, &pretty(&meta)?)?;
    eprintln!(
        "wrote {} files ({} already there) to {} in {:.1} s",
        counts.total() - skipped,
        skipped,
        a.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Checks `--out` against a set already there (same settings, or `--restart`) and makes the
/// split folders, clearing the leftovers of an interrupted write. `false`: the set there is
/// complete, nothing to do.
fn prepare_out(a: &Args, meta_path: &Path, settings: &Settings, materialize: bool) -> anyhow::Result<bool> {
    if meta_path.exists() && !a.restart {
        let old: Meta = serde_json::from_slice(&std::fs::read(meta_path)?)
            .with_context(|| format!("{} is unreadable: use --restart or another --out", meta_path.display()))?;
        let added = added_splits(&old.settings, settings);
        if old.settings != *settings && added.is_empty() {
            bail!(
                "{} holds a Binaural Set made with other settings (seed, SNR, directions, counts, HRTF or corpus differ): use --restart to replace it, or another --out",
                a.out.display()
            );
        }
        if !added.is_empty() {
            eprintln!(
                "{} was made without the split(s) {}: adding them (its other files stay)",
                a.out.display(),
                added.join(", ")
            );
        } else if old.complete {
            eprintln!("{} is already complete ({} files); nothing to do", a.out.display(), old.total_files);
            return Ok(false);
        } else {
            eprintln!("resuming the unfinished set in {}", a.out.display());
        }
    }
    for s in SynthSplit::ALL {
        let dir = a.out.join(s.name());
        if a.restart && dir.exists() {
            std::fs::remove_dir_all(&dir).with_context(|| format!("cannot remove {}", dir.display()))?;
        }
        if materialize {
            std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            // Leftovers of an interrupted write are never complete files: remove them.
            for e in std::fs::read_dir(&dir)?.flatten() {
                if e.path().extension().is_some_and(|x| x == "partial") {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
    Ok(true)
}

/// The splits `new` adds to a set made with `old`: not empty only when the two settings differ
/// in nothing but splits that `old` has no files of (a set made by a build that lacked them).
/// Every file depends on (seed, split, index) only, so the files there stay valid.
fn added_splits(old: &Settings, new: &Settings) -> Vec<&'static str> {
    let mut same_but_counts = old.clone();
    same_but_counts.config.counts = new.config.counts;
    if same_but_counts != *new {
        return Vec::new();
    }
    let (o, n) = (old.config.counts, new.config.counts);
    if SynthSplit::ALL.iter().any(|&s| o.get(s) != n.get(s) && o.get(s) != 0) {
        return Vec::new();
    }
    SynthSplit::ALL.into_iter().filter(|&s| o.get(s) != n.get(s)).map(SynthSplit::name).collect()
}

/// Renders and writes every file of the set that is not there yet; returns how many were
/// there already and the SNRs achieved in the ones made.
fn write_files(
    a: &Args,
    corpus: &CorpusIndex,
    hrtf: &HrirSet,
    planner: &synth::Planner,
    counts: &SplitCounts,
) -> anyhow::Result<(usize, Vec<f64>)> {
    let source = FileClips { dir: a.corpus.clone() };
    let mut conv = Convolver::new(hrtf.filter_len());
    // The rooms of `test-room` (its tails' noise bank is made once, from the seed).
    let rooms = if counts.test_room + counts.valid_room > 0 {
        Some(RoomRenderer::new(hrtf, BrirConfig::default(), a.seed).context("cannot prepare the room renderer")?)
    } else {
        None
    };
    let total = counts.total();
    let (mut done, mut skipped) = (0usize, 0usize);
    let mut snrs: Vec<f64> = Vec::new();
    let t_files = Instant::now();
    for s in SynthSplit::ALL {
        let dir = a.out.join(s.name());
        for i in 0..counts.get(s) {
            let stem = format!("{}_{:05}", s.name().replace('-', "_"), i);
            let wav = dir.join(format!("{stem}.wav"));
            let csv = dir.join(format!("{stem}.csv"));
            done += 1;
            // The CSV is written after the WAV (both via a temporary name): both present = complete.
            if wav.exists() && csv.exists() {
                skipped += 1;
                continue;
            }
            let plan = planner.plan(s, i as u64);
            let (audio, labels, stats) = synth::render_file_in(corpus, hrtf, &plan, &source, &mut conv, rooms.as_ref())
                .with_context(|| format!("cannot synthesize {stem}"))?;
            if let Some(v) = stats.snr_db {
                snrs.push(v);
            }
            write_atomic(&wav, &audio::encode_wav_f32(&audio))?;
            write_atomic(&csv, biseld::data::labels::write(&labels).as_bytes())?;
            let made = done - skipped;
            let el = t_files.elapsed().as_secs_f64();
            let rate = made as f64 / el.max(1e-9);
            let eta = (total - done) as f64 / rate.max(1e-9);
            eprint!("\r[{:<12}] {done:>5}/{total} files ({:.1} files/s, ETA {:>4.0} s)   ", s.name(), rate, eta);
        }
    }
    eprintln!();
    eprintln!();
    Ok((skipped, snrs))
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn pretty(m: &Meta) -> anyhow::Result<Vec<u8>> {
    let mut v = serde_json::to_vec_pretty(m)?;
    v.push(b'\n');
    Ok(v)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod tests {
    use super::*;

    /// A corpus folder: [`biseld::data::corpus::tiny`] written out.
    pub(crate) fn write_corpus(dir: &Path) {
        for (path, bytes) in biseld::data::corpus::tiny::files() {
            std::fs::create_dir_all(dir.join(&path).parent().unwrap()).unwrap();
            std::fs::write(dir.join(&path), bytes).unwrap();
        }
    }

    /// One training file (so one of each other split), 20 dB SNR, seed `seed`.
    pub(crate) fn args(corpus: &Path, out: &Path, seed: u64) -> Args {
        Args {
            corpus: corpus.to_path_buf(),
            hrtf: Path::new(env!("CARGO_MANIFEST_DIR")).join("../public/hrtf/mit_kemar.hrir"),
            out: out.to_path_buf(),
            files: 1,
            snr: "20".into(),
            directions: DirArg::All,
            seed,
            preset: None,
            materialize: false,
            gain_db: 10.0,
            restart: false,
            splits: Vec::new(),
        }
    }

    fn listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut v = Vec::new();
        for s in SynthSplit::ALL {
            let mut names: Vec<PathBuf> =
                std::fs::read_dir(dir.join(s.name())).unwrap().flatten().map(|e| e.path()).collect();
            names.sort();
            for p in names {
                v.push((
                    format!("{}/{}", s.name(), p.file_name().unwrap().to_string_lossy()),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
        v.push(("meta.json".into(), std::fs::read(dir.join("meta.json")).unwrap()));
        v
    }

    #[test]
    fn synth_is_deterministic_resumes_and_refuses_other_settings() {
        let root = std::env::temp_dir().join(format!("biseld-synth-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let corpus = root.join("corpus");
        write_corpus(&corpus);
        let (a, b) = (root.join("a"), root.join("b"));
        run(args(&corpus, &a, 5)).unwrap();
        run(args(&corpus, &b, 5)).unwrap();
        let la = listing(&a);
        // 1 train + 1 valid + 1 test + 1 test-h + 1 test-v + 1 off-grid + 1 test-room + 1
        // valid-room, WAV + CSV each (no test-recorded or valid-recorded: the test corpus has
        // no recordings).
        assert_eq!(la.len(), 8 * 2 + 1);
        assert_eq!(la, listing(&b), "same seed → byte-identical files");
        let meta: Meta = serde_json::from_slice(&std::fs::read(a.join("meta.json")).unwrap()).unwrap();
        assert!(meta.complete);
        let (lo, _, hi) = meta.snr_achieved_db.unwrap();
        assert!((lo - 20.0).abs() < 0.1 && (hi - 20.0).abs() < 0.1, "{lo} … {hi}");
        let labels = biseld::data::labels::parse(
            &String::from_utf8(std::fs::read(a.join("train/train_00000.csv")).unwrap()).unwrap(),
        )
        .unwrap();
        assert_eq!(labels.len(), (0..12).map(|c| 20 + c).sum::<usize>(), "active frames of the 12 clips");
        // Interrupted run: a file missing, a stale partial, meta marked incomplete → resume.
        std::fs::remove_file(a.join("test/test_00000.wav")).unwrap();
        std::fs::write(a.join("valid/valid_00000.wav.partial"), b"half").unwrap();
        let mut m = meta.clone();
        m.complete = false;
        std::fs::write(a.join("meta.json"), pretty(&m).unwrap()).unwrap();
        run(args(&corpus, &a, 5)).unwrap();
        assert!(!a.join("valid/valid_00000.wav.partial").exists());
        let resumed = listing(&a);
        for ((na, xa), (nb, xb)) in resumed.iter().zip(&listing(&b)) {
            assert_eq!(na, nb);
            if na != "meta.json" {
                assert!(xa == xb, "{na} differs after resuming");
            }
        }
        // Other settings into the same folder: refused unless --restart.
        let e = run(args(&corpus, &a, 6)).unwrap_err();
        assert!(format!("{e:#}").contains("--restart"), "{e:#}");
        let mut r = args(&corpus, &a, 6);
        r.restart = true;
        run(r).unwrap();
        assert_ne!(listing(&a)[0].1, listing(&b)[0].1, "another seed, other audio");
        // A missing corpus is a clear error.
        let e = run(args(&root.join("nope"), &root.join("c"), 5)).unwrap_err();
        assert!(format!("{e:#}").contains("biseld corpus build"), "{e:#}");
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a_set_without_a_split_is_extended_with_it() {
        let root = std::env::temp_dir().join(format!("biseld-synth-add-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let corpus = root.join("corpus");
        write_corpus(&corpus);
        let (old, full) = (root.join("old"), root.join("full"));
        run(args(&corpus, &full, 5)).unwrap();
        // A set as a build without `valid-room` made it: that split has no files.
        let mut a = args(&corpus, &old, 5);
        a.splits =
            ["train", "valid", "test", "test-h", "test-v", "test-offgrid", "test-room"].map(String::from).to_vec();
        run(a).unwrap();
        assert_eq!(std::fs::read_dir(old.join("valid-room")).unwrap().count(), 0);
        let before = std::fs::read(old.join("train/train_00000.wav")).unwrap();
        run(args(&corpus, &old, 5)).unwrap();
        let (lo, lf) = (listing(&old), listing(&full));
        assert_eq!(lo.len(), lf.len(), "the missing split was added");
        for ((no, xo), (nf, xf)) in lo.iter().zip(&lf) {
            assert_eq!(no, nf);
            if no != "meta.json" {
                assert!(xo == xf, "{no} differs from the full set's");
            }
        }
        assert_eq!(std::fs::read(old.join("train/train_00000.wav")).unwrap(), before);
        let meta: Meta = serde_json::from_slice(&std::fs::read(old.join("meta.json")).unwrap()).unwrap();
        assert!(meta.complete);
        assert_eq!(meta.counts.valid_room, 1);
        // Another count of a split that has files is still refused.
        let mut two = args(&corpus, &old, 5);
        two.files = 20;
        let e = run(two).unwrap_err();
        assert!(format!("{e:#}").contains("--restart"), "{e:#}");
        let _ = std::fs::remove_dir_all(&root);
    }
}

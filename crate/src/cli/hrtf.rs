//! `biseld hrtf import | info`: convert SOFA (AES69) files or KAIST-layout folders into the
//! project's HRIR set (`.hrir`), and describe one.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context as _};
use biseld::hrtf::{format, kaist, HrirSet, ImportConfig};

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Convert a SOFA file (AES69, e.g. MIT KEMAR) or a KAIST-layout folder
    /// (`aXXX/aXXXe±YY.txt`, azimuth clockwise, 2 columns left/right) into a `.hrir` set at
    /// 32 kHz with docs/CONVENTIONS.md §2 directions (azimuth +90° = right).
    Import(ImportArgs),
    /// List a set's directions, filter length, sample rate, source and licence text.
    Info(InfoArgs),
}

#[derive(Debug, clap::Args)]
pub struct ImportArgs {
    /// A `.sofa` file, or a folder holding `aXXX/` folders of KAIST text files.
    pub source: PathBuf,
    /// Output `.hrir` file.
    #[arg(long)]
    pub out: PathBuf,
    /// Name stored in the set (default: from the source's metadata).
    #[arg(long, default_value = "")]
    pub name: String,
    /// Source description stored in the set (default: from the source's metadata).
    #[arg(long, default_value = "")]
    pub source_text: String,
    /// Licence text stored in the set (default: from the source's metadata).
    #[arg(long, default_value = "")]
    pub licence: String,
    /// Read the licence text from this file instead.
    #[arg(long, conflicts_with = "licence")]
    pub licence_file: Option<PathBuf>,
    /// Keep at most this many taps at 32 kHz (the last 16 faded out); default: all.
    #[arg(long)]
    pub length: Option<usize>,
    /// Do not scale the set (default: frontal direction's mean ear energy = 1).
    #[arg(long)]
    pub no_normalize: bool,
    /// Sample rate of KAIST text files, Hz.
    #[arg(long, default_value_t = kaist::KAIST_SAMPLE_RATE)]
    pub kaist_rate: u32,
}

#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// A `.hrir` set.
    pub file: PathBuf,
    /// List every direction (default: a summary per elevation).
    #[arg(long)]
    pub all: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    match a.command {
        Command::Import(a) => import(a),
        Command::Info(a) => info(a),
    }
}

/// Loads a `.hrir` set with a clear error.
pub fn load_set(path: &Path) -> anyhow::Result<HrirSet> {
    let bytes = std::fs::read(path).with_context(|| {
        format!("cannot read the HRTF file {} (make one with `biseld hrtf import`; the default is public/hrtf/mit_kemar.hrir)", path.display())
    })?;
    format::from_bytes(&bytes).with_context(|| format!("cannot use {} as an HRIR set", path.display()))
}

fn import(a: ImportArgs) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let licence = match &a.licence_file {
        Some(p) => {
            std::fs::read_to_string(p).with_context(|| format!("cannot read the licence file {}", p.display()))?
        }
        None => a.licence.clone(),
    };
    let cfg = ImportConfig {
        name: a.name.clone(),
        source: a.source_text.clone(),
        licence: licence.trim().to_string(),
        normalize: !a.no_normalize,
        max_len: a.length,
    };
    let meta = std::fs::metadata(&a.source).with_context(|| format!("cannot read {}", a.source.display()))?;
    let set = if meta.is_dir() {
        let files = read_kaist_folder(&a.source)?;
        eprintln!("{}: {} KAIST text files", a.source.display(), files.len());
        kaist::import(&files, a.kaist_rate, &cfg).with_context(|| format!("cannot import {}", a.source.display()))?
    } else {
        let bytes = std::fs::read(&a.source).with_context(|| format!("cannot read {}", a.source.display()))?;
        biseld::hrtf::sofa::import(&bytes, &cfg).with_context(|| format!("cannot import {}", a.source.display()))?
    };
    let bytes = format::to_bytes(&set);
    super::io::write_atomic(&a.out, &bytes)?;
    eprintln!(
        "wrote {}: {} directions × 2 ears × {} taps at {} Hz ({:.1} KiB) in {:.2} s",
        a.out.display(),
        set.len(),
        set.filter_len(),
        set.sample_rate(),
        bytes.len() as f64 / 1024.0,
        t0.elapsed().as_secs_f64()
    );
    eprintln!("processing: {}", set.info().processing);
    Ok(())
}

/// Reads every `aXXX/*.txt` below `dir` (one level of azimuth folders).
fn read_kaist_folder(dir: &Path) -> anyhow::Result<Vec<kaist::KaistFile>> {
    let mut files = Vec::new();
    let mut subdirs: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    subdirs.sort();
    for sub in subdirs {
        let folder = sub.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !folder.starts_with(['a', 'A']) {
            continue;
        }
        let mut names: Vec<PathBuf> = std::fs::read_dir(&sub)
            .with_context(|| format!("cannot list {}", sub.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("txt")))
            .collect();
        names.sort();
        for p in names {
            let text = std::fs::read_to_string(&p).with_context(|| format!("cannot read {} as text", p.display()))?;
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            files.push(kaist::KaistFile { path: format!("{folder}/{name}"), text });
        }
    }
    if files.is_empty() {
        bail!(
            "{} holds no KAIST files: expected folders `aXXX/` (azimuth 000–355 clockwise) with files `aXXXe±YY.txt`",
            dir.display()
        );
    }
    Ok(files)
}

/// `writeln!` into a String (cannot fail).
macro_rules! outln {
    ($o:expr, $($t:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($o, $($t)*);
    }};
}

fn info(a: InfoArgs) -> anyhow::Result<()> {
    let set = load_set(&a.file)?;
    let mut o = String::new();
    let i = set.info();
    outln!(o, "file:            {}", a.file.display());
    outln!(o, "name:            {}", i.name);
    outln!(o, "source:          {}", i.source);
    outln!(o, "licence:         {}", i.licence);
    outln!(o, "sample rate:     {} Hz (original {} Hz)", set.sample_rate(), i.original_sample_rate);
    outln!(
        o,
        "filter length:   {} taps ({:.2} ms; original {} taps)",
        set.filter_len(),
        set.filter_len() as f64 * 1000.0 / f64::from(set.sample_rate()),
        i.original_filter_len
    );
    outln!(o, "directions:      {}", set.len());
    outln!(o, "processing:      {}", i.processing);
    outln!(o, "convention:      {}", format::CONVENTION);
    if a.all {
        outln!(o, "index,azimuth,elevation");
        for (k, d) in set.directions().iter().enumerate() {
            outln!(o, "{k},{},{}", d.azimuth, d.elevation);
        }
    } else {
        let mut els: Vec<i64> = set.directions().iter().map(|d| (d.elevation * 100.0).round() as i64).collect();
        els.sort_unstable();
        els.dedup();
        outln!(o, "per elevation (use --all for every direction):");
        for e in els {
            let az: Vec<f32> = set
                .directions()
                .iter()
                .filter(|d| (d.elevation * 100.0).round() as i64 == e)
                .map(|d| d.azimuth)
                .collect();
            let lo = az.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = az.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            outln!(o, "  elevation {:>6.1}°: {:>3} azimuths, {lo:.1}° … {hi:.1}°", e as f64 / 100.0, az.len());
        }
    }
    // A closed pipe (`| head`) is not an error worth a panic.
    let _ = std::io::Write::write_all(&mut std::io::stdout(), o.as_bytes());
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use biseld::geometry::Direction;

    /// 512-row KAIST file: left impulse at `dl`, right at `dr` (48 kHz samples), gains gl, gr.
    fn kaist_text(dl: usize, dr: usize, gl: f32, gr: f32) -> String {
        (0..512)
            .map(|i| format!("{:.6}\t{:.6}\n", if i == dl { gl } else { 0.0 }, if i == dr { gr } else { 0.0 }))
            .collect()
    }

    fn onset(x: &[f32]) -> usize {
        let peak = x.iter().fold(0f32, |m, v| m.max(v.abs()));
        x.iter().position(|v| v.abs() >= 0.5 * peak).unwrap_or(0)
    }

    #[test]
    fn kaist_folder_import_end_to_end() {
        let dir = std::env::temp_dir().join(format!("biseld-kaist-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // a090 = right: right ear 24 samples (0.5 ms) earlier and 12.04 dB louder; a270 mirrored.
        let files = [
            ("a000", "a000e-30.txt", kaist_text(30, 30, 1.0, 1.0)),
            ("a000", "a000e+00.txt", kaist_text(30, 30, 1.0, 1.0)),
            ("a090", "a090e+00.txt", kaist_text(54, 30, 0.25, 1.0)),
            ("a090", "a090e+30.txt", kaist_text(48, 30, 0.5, 1.0)),
            ("a270", "a270e+00.txt", kaist_text(30, 54, 1.0, 0.25)),
        ];
        for (folder, name, text) in &files {
            std::fs::create_dir_all(dir.join(folder)).unwrap();
            std::fs::write(dir.join(folder).join(name), text).unwrap();
        }
        let out = dir.join("set.hrir");
        import(ImportArgs {
            source: dir.clone(),
            out: out.clone(),
            name: "synthetic KAIST".into(),
            source_text: String::new(),
            licence: "CC0-1.0".into(),
            licence_file: None,
            length: None,
            no_normalize: false,
            kaist_rate: 48_000,
        })
        .unwrap();
        let set = load_set(&out).unwrap();
        assert_eq!(set.len(), 5);
        assert_eq!(set.filter_len(), (512usize * 2).div_ceil(3));
        assert_eq!(set.info().licence, "CC0-1.0");
        let mut dirs: Vec<(i32, i32)> =
            set.directions().iter().map(|d| (d.azimuth as i32, d.elevation as i32)).collect();
        dirs.sort_unstable();
        assert_eq!(dirs, vec![(-90, 0), (0, -30), (0, 0), (90, 0), (90, 30)]);
        let e = |x: &[f32]| x.iter().map(|v| f64::from(*v).powi(2)).sum::<f64>();
        for (az, sign) in [(90.0, 1.0), (-90.0, -1.0)] {
            let i = set.nearest(Direction::new(az, 0.0));
            assert_eq!(set.directions()[i], Direction::new(az, 0.0));
            let (l, r) = set.pair(i).unwrap();
            let ild = 10.0 * (e(r) / e(l)).log10();
            assert!((ild - sign * 12.04).abs() < 0.3, "ILD at {az}: {ild}");
            let itd = onset(l) as f64 - onset(r) as f64; // right earlier → positive
            assert!((itd - sign * 16.0).abs() <= 1.0, "ITD at {az}: {itd} samples at 32 kHz (0.5 ms = 16)");
        }
        // Normalized: the frontal direction has mean ear energy 1.
        let (l, r) = set.pair(set.nearest(Direction::new(0.0, 0.0))).unwrap();
        assert!(((e(l) + e(r)) / 2.0 - 1.0).abs() < 1e-4);
        // A missing file is a clear error.
        let err = load_set(&dir.join("missing.hrir")).unwrap_err();
        assert!(format!("{err:#}").contains("biseld hrtf import"), "{err:#}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

//! Crash safety of long jobs (issue 8). `biseld train` is killed with SIGKILL (kill -9) at
//! random moments, then resumed with `--resume`; the run completes, every epoch is listed
//! once in metrics.csv, and every file that looks complete is complete (model files parse
//! and build), and the per-epoch losses equal an uninterrupted run's. The checkpoint cadence
//! (`--checkpoint-minutes`, default 10) bounds what a kill loses; here it is the minimum, 6 s.
//! `biseld synth` is killed at random moments and rerun until it completes; its files are
//! byte-identical to an uninterrupted run's.
#![cfg(all(unix, feature = "model"))]
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_biseld");
const EPOCHS: usize = 3;

fn write_split(dir: &Path, files: usize, seconds: usize, seed: u32) {
    std::fs::create_dir_all(dir).unwrap();
    for k in 0..files {
        let spec = hound::WavSpec {
            channels: 2,
            sample_rate: 32_000,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let path = dir.join(format!("f{k}.wav"));
        let mut w = hound::WavWriter::create(&path, spec).unwrap();
        let mut x = seed.wrapping_add(k as u32).wrapping_mul(2_654_435_761) | 1;
        for _ in 0..seconds * 32_000 {
            for _ in 0..2 {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                w.write_sample(((x >> 16) as i16) / 8).unwrap();
            }
        }
        w.finalize().unwrap();
        // An event of class k % 12 from the right in frames 10..40 of each 5-s slot.
        let mut csv = String::new();
        for slot in 0..seconds / 5 {
            for f in 10..40 {
                csv.push_str(&format!("{},{},90,0\n", slot * 50 + f, k % 12));
            }
        }
        std::fs::write(path.with_extension("csv"), csv).unwrap();
    }
}

fn train(args: &[&str], log: &Path) -> Command {
    let mut c = Command::new(BIN);
    let log = std::fs::OpenOptions::new().create(true).append(true).open(log).unwrap();
    c.arg("train").args(args).stdout(Stdio::null()).stderr(Stdio::from(log));
    c
}

/// Runs until done or until `kill_after` has passed since the log first showed `after`
/// (a checkpoint line, say; "" = from the start), then SIGKILLs it; returns whether it
/// finished by itself.
fn run_or_kill(mut cmd: Command, after: &str, kill_after: Duration, log: &Path) -> bool {
    let seen_before = std::fs::read_to_string(log).unwrap_or_default().matches(after).count();
    let mut child = cmd.spawn().unwrap();
    let mut t0 = None;
    loop {
        if t0.is_none() && std::fs::read_to_string(log).unwrap_or_default().matches(after).count() > seen_before
            || after.is_empty()
        {
            t0.get_or_insert_with(Instant::now);
        }
        if t0.is_some_and(|t: Instant| t.elapsed() >= kill_after) {
            break;
        }
        if let Some(status) = child.try_wait().unwrap() {
            let text = std::fs::read_to_string(log).unwrap_or_default();
            assert!(status.success(), "the job failed before it was killed ({status}):\n{text}");
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap(); // SIGKILL on Unix: no cleanup runs
    child.wait().unwrap();
    false
}

#[test]
fn training_killed_at_random_moments_resumes_and_completes() {
    let d = std::env::temp_dir().join(format!("biseld-kill-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    write_split(&d.join("data/train"), 6, 30, 1);
    write_split(&d.join("data/valid"), 1, 10, 99);
    let run = d.join("run");
    let log = d.join("train.log");
    let (data, run_s) = (d.join("data"), run.to_str().unwrap().to_string());
    let epochs = EPOCHS.to_string();
    let common = ["--batch", "4", "--epochs", &epochs, "--checkpoint-minutes", "0.1", "--patience", "100"];
    // Kill moments: seeded by the clock, so every CI run tries other ones (printed for replay).
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
    let first = Duration::from_millis(u64::from(nanos % 10_000));
    let second = Duration::from_millis(2_000 + u64::from((nanos / 7) % 10_000));
    println!("kill {first:?} after the first checkpoint, then {second:?} into the resumed run");

    let mut args = vec!["--data", data.to_str().unwrap(), "--model", "crnn", "--out", &run_s];
    args.extend_from_slice(&common);
    let has_ckpt = || run.join("ckpt/state.json").exists() || run.join("ckpt.old/state.json").exists();
    let mut done = run_or_kill(train(&args, &log), "checkpoint at batch", first, &log);
    assert!(done || has_ckpt(), "killed after a checkpoint, yet none is on disk");
    if !done {
        let mut resume = vec!["--data", data.to_str().unwrap(), "--resume", &run_s];
        resume.extend_from_slice(&common);
        done = run_or_kill(train(&resume, &log), "", second, &log);
    }
    if !done {
        // Resume (or, if the first kill came before any checkpoint, start over) to the end.
        let mut last = vec!["--data", data.to_str().unwrap()];
        if has_ckpt() {
            last.extend_from_slice(&["--resume", &run_s]);
        } else {
            let _ = std::fs::remove_dir_all(&run);
            last.extend_from_slice(&["--model", "crnn", "--out", &run_s]);
        }
        last.extend_from_slice(&common);
        let status = train(&last, &log).status().unwrap();
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        assert!(status.success(), "the resumed run failed:\n{text}");
        assert!(!text.contains("panicked"), "{text}");
    }

    // Every epoch exactly once, in order.
    let csv = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let epochs_listed: Vec<usize> =
        csv.lines().skip(1).map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
    assert_eq!(epochs_listed, (1..=EPOCHS).collect::<Vec<_>>(), "metrics.csv:\n{csv}");
    // What looks complete is complete.
    for f in ["best.biseld", "last.biseld"] {
        let bytes = std::fs::read(run.join(f)).unwrap();
        let file = biseld::model::ModelFile::from_bytes(&bytes).unwrap();
        file.build(&burn::tensor::Device::flex()).unwrap();
        if f == "last.biseld" {
            assert_eq!(file.header.training["epochs"].as_u64(), Some(EPOCHS as u64));
        }
    }
    serde_json::from_slice::<serde_json::Value>(&std::fs::read(run.join("config.json")).unwrap()).unwrap();
    // And the interrupted run trained exactly as an uninterrupted one: same loss per epoch.
    let reference = d.join("reference");
    let mut args = vec!["--data", data.to_str().unwrap(), "--model", "crnn", "--out", reference.to_str().unwrap()];
    args.extend_from_slice(&common);
    assert!(train(&args, &d.join("reference.log")).status().unwrap().success());
    let losses = |csv: &str| -> Vec<String> {
        csv.lines().skip(1).map(|l| l.split(',').take(2).collect::<Vec<_>>().join(",")).collect()
    };
    let want = std::fs::read_to_string(reference.join("metrics.csv")).unwrap();
    assert_eq!(losses(&csv), losses(&want), "epoch losses differ from an uninterrupted run");
    println!("{}", std::fs::read_to_string(&log).unwrap_or_default());
    let _ = std::fs::remove_dir_all(&d);
}

/// Every file of a Binaural Set folder (sorted, relative paths) with its bytes.
fn listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                v.push((p.strip_prefix(dir).unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()));
            }
        }
    }
    v.sort();
    v
}

#[test]
fn synth_killed_at_random_moments_completes_with_identical_files() {
    let d = std::env::temp_dir().join(format!("biseld-kill-synth-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    let corpus = d.join("corpus");
    for (path, bytes) in biseld::corpus::tiny::files() {
        std::fs::create_dir_all(corpus.join(&path).parent().unwrap()).unwrap();
        std::fs::write(corpus.join(&path), bytes).unwrap();
    }
    let hrtf = concat!(env!("CARGO_MANIFEST_DIR"), "/../public/hrtf/mit_kemar.hrir");
    let synth = |out: &Path, log: &Path| {
        let mut c = Command::new(BIN);
        let log = std::fs::OpenOptions::new().create(true).append(true).open(log).unwrap();
        c.args(["synth", "--corpus", corpus.to_str().unwrap(), "--hrtf", hrtf, "--out", out.to_str().unwrap()])
            .args(["--files", "6", "--snr", "20", "--seed", "3"])
            .stdout(Stdio::null())
            .stderr(Stdio::from(log));
        c
    };
    let (reference, killed) = (d.join("reference"), d.join("killed"));
    let t0 = Instant::now();
    assert!(synth(&reference, &d.join("reference.log")).status().unwrap().success());
    let full = t0.elapsed();
    // Kill moments spread over an uninterrupted run's length, seeded by the clock.
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
    let log = d.join("killed.log");
    let (mut kills, mut done) = (Vec::new(), false);
    for k in 0..6u32 {
        let frac = f64::from((nanos / (k + 1)) % 1000) / 1000.0;
        let at = full.mul_f64(0.1 + 0.8 * frac);
        done = run_or_kill(synth(&killed, &log), "", at, &log);
        if done {
            break;
        }
        kills.push(at);
    }
    println!("uninterrupted run {full:?}; killed after {kills:?}");
    if !done {
        assert!(synth(&killed, &log).status().unwrap().success(), "{}", std::fs::read_to_string(&log).unwrap());
    }
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(!text.contains("panicked"), "{text}");
    let (want, got) = (listing(&reference), listing(&killed));
    let names = |l: &[(String, Vec<u8>)]| l.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&got), names(&want), "the same files, no leftovers (.partial)");
    for ((name, a), (_, b)) in got.iter().zip(&want) {
        if name == "meta.json" {
            // Timings and the achieved-SNR summary of a resumed run differ; completeness not.
            let m: serde_json::Value = serde_json::from_slice(a).unwrap();
            assert_eq!(m["complete"], serde_json::json!(true), "{m}");
        } else {
            assert!(a == b, "{name} differs from the uninterrupted run");
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

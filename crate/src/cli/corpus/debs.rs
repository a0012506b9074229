//! Debian packages: download with `apt-get download` into a cache (atomically: a
//! temporary folder, then rename), extract with `dpkg-deb -x`, read the manifest's files
//! and check their sha256.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context as _};
use biseld::data::corpus::manifest::{sha256_hex, Manifest};

/// Installed version of a Debian package (`dpkg-query`), if installed.
pub fn package_version(pkg: &str) -> Option<String> {
    let out = Command::new("dpkg-query").args(["-W", "-f", "${Version}", pkg]).output().ok()?;
    let v = String::from_utf8_lossy(&out.stdout).trim().to_string();
    (out.status.success() && !v.is_empty()).then_some(v)
}

/// Checks that a program can be started.
pub fn have(program: &str) -> bool {
    Command::new(program).arg("--version").output().map(|o| o.status.success() || !o.stdout.is_empty()).unwrap_or(false)
}

fn run_checked(cmd: &mut Command, what: &str) -> anyhow::Result<()> {
    let out = cmd.output().with_context(|| format!("cannot start {what}: is it installed and on PATH?"))?;
    if !out.status.success() {
        bail!("{what} failed ({}): {}", out.status, String::from_utf8_lossy(&out.stderr).trim());
    }
    Ok(())
}

/// Runs `apt-get update` (once per build at most).
pub fn apt_update(done: &mut bool) -> anyhow::Result<()> {
    if *done {
        return Ok(());
    }
    eprintln!("  running apt-get update …");
    run_checked(Command::new("apt-get").arg("update"), "apt-get update")
        .context("apt-get update failed: check that the package registry is reachable and that you are root")?;
    *done = true;
    Ok(())
}

/// Installs packages with apt-get (non-interactive).
pub fn apt_install(pkgs: &[&str], updated: &mut bool) -> anyhow::Result<()> {
    let attempt = |pkgs: &[&str]| {
        run_checked(
            Command::new("apt-get")
                .args(["install", "-y", "--no-install-recommends"])
                .args(pkgs)
                .env("DEBIAN_FRONTEND", "noninteractive"),
            "apt-get install",
        )
    };
    if attempt(pkgs).is_err() {
        apt_update(updated)?;
        attempt(pkgs).with_context(|| {
            format!(
                "cannot install {}: install them yourself (apt-get install {}) or run as root",
                pkgs.join(", "),
                pkgs.join(" ")
            )
        })?;
    }
    Ok(())
}

/// The cache file name of a package version (':' is not safe in every file system).
fn deb_name(pkg: &str, version: &str) -> String {
    format!("{pkg}_{}.deb", version.replace(':', "%3a"))
}

fn deb_field(deb: &Path, field: &str) -> Option<String> {
    let out = Command::new("dpkg-deb").arg("-f").arg(deb).arg(field).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Makes sure `cache/<pkg>_<version>.deb` exists (downloading it if needed) and returns
/// its path and whether it was downloaded now.
pub fn ensure_deb(cache: &Path, pkg: &str, version: &str, updated: &mut bool) -> anyhow::Result<(PathBuf, bool)> {
    std::fs::create_dir_all(cache).with_context(|| format!("cannot create the package cache {}", cache.display()))?;
    let target = cache.join(deb_name(pkg, version));
    if target.exists() {
        if deb_field(&target, "Package").as_deref() == Some(pkg)
            && deb_field(&target, "Version").as_deref() == Some(version)
        {
            return Ok((target, false));
        }
        eprintln!("  {} is not {pkg} {version}: downloading again", target.display());
        std::fs::remove_file(&target).with_context(|| format!("cannot remove {}", target.display()))?;
    }
    let tmp = cache.join(format!("download-{pkg}.partial"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).with_context(|| format!("cannot clean {}", tmp.display()))?;
    }
    std::fs::create_dir_all(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
    let spec = format!("{pkg}={version}");
    let download =
        || run_checked(Command::new("apt-get").arg("download").arg(&spec).current_dir(&tmp), "apt-get download");
    if let Err(first) = download() {
        eprintln!("  apt-get download {spec} failed ({first}); updating the package lists and retrying");
        apt_update(updated)?;
        download().with_context(|| {
            format!(
                "cannot download {spec}: the manifest pins this exact version. If the archive no longer has it \
                 (`apt-cache policy {pkg}` shows the versions it has), regenerate data-manifest/corpus.json with \
                 data-manifest/make_manifest.py against the new version"
            )
        })?;
    }
    let deb = std::fs::read_dir(&tmp)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|e| e == "deb"))
        .with_context(|| format!("apt-get download {spec} left no .deb in {}", tmp.display()))?;
    std::fs::rename(&deb, &target).with_context(|| format!("cannot move {} to {}", deb.display(), target.display()))?;
    let _ = std::fs::remove_dir_all(&tmp);
    Ok((target, true))
}

/// Extracts a package into a temporary folder, reads the manifest's files of that package,
/// checks each sha256 and removes the folder. Returns file index → bytes.
pub fn read_package_files(
    manifest: &Manifest,
    pkg: &str,
    deb: &Path,
    work: &Path,
) -> anyhow::Result<HashMap<usize, Vec<u8>>> {
    let dir = work.join(format!("extract-{pkg}.partial"));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("cannot clean {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    run_checked(Command::new("dpkg-deb").arg("-x").arg(deb).arg(&dir), "dpkg-deb -x").with_context(|| {
        format!("cannot extract {}: the file may be damaged; delete it and rerun to download it again", deb.display())
    })?;
    let mut out = HashMap::new();
    let mut problem = None;
    for (i, f) in manifest.files.iter().enumerate().filter(|(_, f)| f.package == pkg) {
        let path = dir.join(&f.path);
        match std::fs::read(&path) {
            Ok(bytes) => {
                let got = sha256_hex(&bytes);
                if got != f.sha256 {
                    problem = Some(format!(
                        "{pkg} {}: file {} has sha256 {got}, but the manifest expects {}. The package content differs \
                         from the one the manifest was made from: delete {} and rerun, or regenerate the manifest",
                        f.version,
                        f.path,
                        f.sha256,
                        deb.display()
                    ));
                    break;
                }
                out.insert(i, bytes);
            }
            Err(e) => {
                problem = Some(format!(
                    "{pkg} {}: file {} listed in the manifest is missing from the package ({e}); the package version \
                     may differ from the manifest's: delete {} and rerun, or regenerate the manifest",
                    f.version,
                    f.path,
                    deb.display()
                ));
                break;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    if let Some(p) = problem {
        bail!(p);
    }
    Ok(out)
}

//! Attribution text (Markdown) generated from the corpus manifest: per package its
//! version, licences, copyright holders and the exact files used; then the generated
//! sources (TTS programs and their versions, procedural synthesis).

use std::collections::BTreeMap;
use std::fmt::Write as _;

use super::manifest::{Manifest, Role};

/// A program whose output is in the corpus (TTS), with its version and licence.
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratedSource {
    /// e.g. "espeak-ng".
    pub name: String,
    /// e.g. "1.51+dfsg-10+deb12u2" (Debian package version).
    pub version: String,
    /// The program's licence and what it means for its output.
    pub licence: String,
    /// What was made with it.
    pub note: String,
}

/// Renders the attribution of a corpus built from `manifest` (plus generated sources),
/// after a free-form `preamble` (Markdown, may be empty).
pub fn render(manifest: &Manifest, generated: &[GeneratedSource], preamble: &str) -> String {
    let mut s = String::new();
    if !preamble.is_empty() {
        s.push_str(preamble.trim_end());
        s.push_str("\n\n");
    }
    let _ = writeln!(s, "## Sound corpus sources\n");
    let _ = writeln!(
        s,
        "The event and background corpus (`biseld corpus build`) is built on the user's machine from the \
         Debian packages below; it is not committed. Licences are those of each package's `debian/copyright`. \
         Files are used as listed, converted to mono (events), resampled to 32 kHz, cut or padded to 5 s and \
         level-normalized.\n"
    );
    let mut by_pkg: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, f) in manifest.files.iter().enumerate() {
        by_pkg.entry(&f.package).or_default().push(i);
    }
    let _ = writeln!(s, "| package | version | licences | files |");
    let _ = writeln!(s, "|---|---|---|---|");
    for (pkg, idx) in &by_pkg {
        let mut lic: Vec<&str> = idx.iter().map(|&i| manifest.files[i].licence.as_str()).collect();
        lic.sort_unstable();
        lic.dedup();
        let _ = writeln!(s, "| `{pkg}` | {} | {} | {} |", manifest.files[idx[0]].version, lic.join(", "), idx.len());
    }
    s.push('\n');
    for (pkg, idx) in &by_pkg {
        let first = &manifest.files[idx[0]];
        let _ = writeln!(s, "### `{pkg}` {} — {}\n", first.version, first.attribution);
        // Group files by (licence, copyright).
        let mut holders: BTreeMap<(&str, &str), Vec<usize>> = BTreeMap::new();
        for &i in idx {
            let f = &manifest.files[i];
            holders.entry((f.licence.as_str(), f.copyright.as_str())).or_default().push(i);
        }
        for ((lic, cop), files) in holders {
            let _ = writeln!(s, "- {lic}, © {cop}:");
            for i in files {
                let f = &manifest.files[i];
                let what = match (f.role, f.class) {
                    (Role::Event, Some(c)) => crate::CLASS_NAMES.get(c).copied().unwrap_or("?"),
                    (Role::Background, _) => "background",
                    _ => "ambience ingredient",
                };
                let _ = writeln!(s, "  - `{}` ({what})", f.path);
            }
        }
        s.push('\n');
    }
    if !generated.is_empty() {
        let _ = writeln!(s, "## Generated sources\n");
        for g in generated {
            let _ = writeln!(s, "- **{}** {} — {}. {}", g.name, g.version, g.licence, g.note);
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::super::manifest::ManifestFile;
    use super::*;

    #[test]
    fn lists_every_file_package_and_licence() {
        let f = |pkg: &str, path: &str, lic: &str, class: Option<usize>, role: Role| ManifestFile {
            package: pkg.into(),
            version: "2.0-3".into(),
            path: path.into(),
            sha256: "0".repeat(64),
            bytes: 1,
            role,
            class,
            family: path.into(),
            group: None,
            licence: lic.into(),
            copyright: "Jane Doe".into(),
            attribution: "Some Game data".into(),
            sample_rate: None,
            channels: None,
            seconds: None,
        };
        let m = Manifest {
            version: 1,
            files: vec![
                f("game-data", "usr/share/x/dog.wav", "CC-BY-SA-3.0", Some(4), Role::Event),
                f("game-data", "usr/share/x/rain.ogg", "GPL-2.0-or-later", None, Role::Background),
                f("theme", "usr/share/y/ring.oga", "CC0-1.0", Some(11), Role::Event),
            ],
        };
        let g = [GeneratedSource {
            name: "espeak-ng".into(),
            version: "1.51".into(),
            licence: "GPL-3.0-or-later".into(),
            note: "speech".into(),
        }];
        let text = render(&m, &g, "# Attribution");
        assert!(text.starts_with("# Attribution\n"));
        for needle in [
            "`game-data`",
            "`theme`",
            "`usr/share/x/dog.wav` (dog)",
            "usr/share/x/rain.ogg` (background)",
            "CC-BY-SA-3.0, GPL-2.0-or-later",
            "CC0-1.0",
            "espeak-ng",
            "Jane Doe",
            "2.0-3",
        ] {
            assert!(text.contains(needle), "missing {needle:?} in\n{text}");
        }
    }
}

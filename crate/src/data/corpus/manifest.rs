//! The committed corpus manifest (`data-manifest/corpus.json`): every real sound file the
//! corpus is built from, named by Debian package, package version and path inside the
//! package, with its sha256, licence (from the package's `debian/copyright`), class,
//! family and attribution. Parsing and validation are pure; the CLI downloads, extracts
//! and checks the files against it.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of the manifest. Each names the entry and what to fix.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ManifestError {
    #[error("the corpus manifest is not valid JSON of the expected shape ({detail}): restore data-manifest/corpus.json from the repository or regenerate it with data-manifest/make_manifest.py")]
    Parse { detail: String },
    #[error("corpus manifest version {found} is not supported (this build reads version {expected}): use the manifest that came with this build")]
    Version { found: u32, expected: u32 },
    #[error(
        "corpus manifest entry {index} ({package}:{path}): {problem}; fix that entry in data-manifest/corpus.json"
    )]
    Entry { index: usize, package: String, path: String, problem: String },
    #[error("the corpus manifest lists no files: restore data-manifest/corpus.json from the repository")]
    Empty,
}

/// What a manifest file is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// A sound event of one class.
    Event,
    /// A two-channel (or mono, made stereo) background ambience.
    Background,
    /// Material mixed into a synthetic ambience (e.g. a passing car in the traffic noise).
    Ingredient,
}

/// One file of one Debian package.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestFile {
    /// Debian binary package name.
    pub package: String,
    /// Exact package version (as `apt-get download PACKAGE=VERSION` takes it).
    pub version: String,
    /// Path inside the package's data archive, without a leading `./` or `/`.
    pub path: String,
    /// sha256 of the file's bytes, lowercase hex.
    pub sha256: String,
    /// File size in bytes.
    pub bytes: u64,
    pub role: Role,
    /// Class index 0–11 for [`Role::Event`], absent otherwise.
    pub class: Option<usize>,
    /// Clips of one family (one source recording, one speaker or one setting) share a split.
    pub family: String,
    /// Entries with the same group are joined (in manifest order, short gaps) into one event sample.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<String>,
    /// SPDX identifier of the file's licence, from the package's debian/copyright.
    pub licence: String,
    /// Copyright holder line from debian/copyright.
    pub copyright: String,
    /// Human-readable origin (project and work).
    pub attribution: String,
    /// Sample rate of the file as shipped (Hz), channels and duration, measured when the
    /// manifest was made (the build re-measures).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sample_rate: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channels: Option<u16>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seconds: Option<f64>,
}

/// `data-manifest/corpus.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub version: u32,
    pub files: Vec<ManifestFile>,
}

/// Licences accepted in the manifest (SPDX). Anything else is flagged by [`Manifest::validate`].
pub const KNOWN_LICENCES: [&str; 12] = [
    "CC0-1.0",
    "CC-BY-3.0",
    "CC-BY-4.0",
    "CC-BY-SA-3.0",
    "CC-BY-SA-4.0",
    "GFDL-1.3",
    "GPL-2.0-only",
    "GPL-2.0-or-later",
    "GPL-3.0-or-later",
    "LGPL-3.0-or-later",
    "MIT",
    "public-domain",
];

impl Manifest {
    pub const VERSION: u32 = 1;

    /// Parses and validates a manifest.
    pub fn parse(text: &str) -> Result<Self, ManifestError> {
        let m: Manifest = serde_json::from_str(text).map_err(|e| ManifestError::Parse { detail: e.to_string() })?;
        m.validate()?;
        Ok(m)
    }

    /// Checks every entry: package and version named, relative path, sha256 format,
    /// known licence, copyright and attribution present, class in range for events (and
    /// absent otherwise), no duplicate path or content, groups within one family and class.
    pub fn validate(&self) -> Result<(), ManifestError> {
        if self.version != Self::VERSION {
            return Err(ManifestError::Version { found: self.version, expected: Self::VERSION });
        }
        if self.files.is_empty() {
            return Err(ManifestError::Empty);
        }
        let mut paths = BTreeSet::new();
        let mut hashes = HashMap::new();
        let mut versions: HashMap<&str, &str> = HashMap::new();
        let mut groups: HashMap<&str, (&str, Option<usize>)> = HashMap::new();
        for (index, f) in self.files.iter().enumerate() {
            let bad = |problem: String| ManifestError::Entry {
                index,
                package: f.package.clone(),
                path: f.path.clone(),
                problem,
            };
            if f.package.trim().is_empty() || f.version.trim().is_empty() {
                return Err(bad("the package name or version is empty".into()));
            }
            if let Some(v) = versions.insert(&f.package, &f.version) {
                if v != f.version {
                    return Err(bad(format!(
                        "package version {} differs from {} given in an earlier entry",
                        f.version, v
                    )));
                }
            }
            if f.path.is_empty()
                || f.path.starts_with('/')
                || f.path.starts_with("./")
                || f.path.split('/').any(|c| c == ".." || c.is_empty())
            {
                return Err(bad("the path must be relative to the package root, without '/', './' or '..'".into()));
            }
            if !is_sha256_hex(&f.sha256) {
                return Err(bad(format!("sha256 '{}' is not 64 lowercase hexadecimal digits", f.sha256)));
            }
            if !KNOWN_LICENCES.contains(&f.licence.as_str()) {
                return Err(bad(format!(
                    "licence '{}' is not one of the accepted SPDX identifiers {:?}",
                    f.licence, KNOWN_LICENCES
                )));
            }
            if f.copyright.trim().is_empty() || f.attribution.trim().is_empty() {
                return Err(bad("copyright and attribution must both be given".into()));
            }
            if f.family.trim().is_empty() {
                return Err(bad("the family is empty".into()));
            }
            match (f.role, f.class) {
                (Role::Event, Some(c)) if c < crate::CLASS_NAMES.len() => {}
                (Role::Event, Some(c)) => return Err(bad(format!("class {c} is out of range 0–11"))),
                (Role::Event, None) => return Err(bad("an event needs a class (0–11)".into())),
                (_, Some(_)) => return Err(bad("only events have a class".into())),
                (_, None) => {}
            }
            if f.bytes == 0 {
                return Err(bad("the file size is 0".into()));
            }
            if !paths.insert((f.package.as_str(), f.path.as_str())) {
                return Err(bad("the same package path is listed twice".into()));
            }
            if let Some(prev) = hashes.insert(f.sha256.as_str(), index) {
                return Err(bad(format!("its content (sha256) repeats entry {prev}: list each recording once")));
            }
            if let Some(g) = &f.group {
                if let Some(&(fam, class)) = groups.get(g.as_str()) {
                    if fam != f.family || class != f.class {
                        return Err(bad(format!("group '{g}' mixes families or classes")));
                    }
                } else {
                    groups.insert(g, (&f.family, f.class));
                }
            }
        }
        Ok(())
    }

    /// The packages (name → version) the manifest draws on, sorted by name.
    pub fn packages(&self) -> BTreeMap<&str, &str> {
        self.files.iter().map(|f| (f.package.as_str(), f.version.as_str())).collect()
    }

    /// The files of one package, in manifest order.
    pub fn files_of<'a>(&'a self, package: &'a str) -> impl Iterator<Item = &'a ManifestFile> + 'a {
        self.files.iter().filter(move |f| f.package == package)
    }

    /// Event samples to build from real files: each group (or single ungrouped file) in
    /// manifest order, as indices into `files`.
    pub fn event_units(&self) -> Vec<Vec<usize>> {
        let mut units: Vec<Vec<usize>> = Vec::new();
        let mut by_group: HashMap<&str, usize> = HashMap::new();
        for (i, f) in self.files.iter().enumerate() {
            if f.role != Role::Event {
                continue;
            }
            match &f.group {
                Some(g) => match by_group.get(g.as_str()) {
                    Some(&u) => units[u].push(i),
                    None => {
                        by_group.insert(g, units.len());
                        units.push(vec![i]);
                    }
                },
                None => units.push(vec![i]),
            }
        }
        units
    }
}

/// sha256 of bytes as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// True for 64 lowercase hexadecimal digits.
pub fn is_sha256_hex(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(path: &str, class: Option<usize>, role: Role) -> ManifestFile {
        ManifestFile {
            package: "pkg".into(),
            version: "1.0-1".into(),
            path: path.into(),
            sha256: format!("{:064x}", crate::rng::hash_str(path)),
            bytes: 10,
            role,
            class,
            family: path.into(),
            group: None,
            licence: "CC0-1.0".into(),
            copyright: "someone".into(),
            attribution: "a work".into(),
            sample_rate: Some(44_100),
            channels: Some(1),
            seconds: Some(1.0),
        }
    }

    fn manifest(files: Vec<ManifestFile>) -> Manifest {
        Manifest { version: 1, files }
    }

    #[test]
    fn sha256_matches_the_standard_vector() {
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        assert!(is_sha256_hex(&sha256_hex(b"")));
    }

    #[test]
    fn a_good_manifest_round_trips() {
        let m = manifest(vec![
            entry("usr/share/a.wav", Some(2), Role::Event),
            entry("usr/share/b.ogg", None, Role::Background),
        ]);
        let text = serde_json::to_string(&m).expect("serialize");
        assert_eq!(Manifest::parse(&text).expect("parse"), m);
        assert_eq!(m.packages().get("pkg"), Some(&"1.0-1"));
    }

    #[test]
    fn bad_entries_are_named() {
        let mut e = entry("usr/a.wav", Some(12), Role::Event);
        let err = manifest(vec![e.clone()]).validate().expect_err("class 12");
        assert!(err.to_string().contains("out of range") && err.to_string().contains("usr/a.wav"), "{err}");
        e.class = Some(1);
        e.sha256 = "ABC".into();
        assert!(manifest(vec![e.clone()]).validate().expect_err("sha").to_string().contains("sha256"));
        e.sha256 = format!("{:064x}", 5u8);
        e.licence = "Proprietary".into();
        assert!(manifest(vec![e.clone()]).validate().expect_err("licence").to_string().contains("licence"));
        e.licence = "CC-BY-3.0".into();
        e.path = "/usr/a.wav".into();
        assert!(manifest(vec![e.clone()]).validate().is_err());
        e.path = "usr/../a.wav".into();
        assert!(manifest(vec![e]).validate().is_err());
        let bg = entry("usr/b.wav", Some(3), Role::Background);
        assert!(manifest(vec![bg]).validate().expect_err("bg class").to_string().contains("only events"));
        assert_eq!(manifest(vec![]).validate(), Err(ManifestError::Empty));
        assert!(matches!(Manifest::parse("{"), Err(ManifestError::Parse { .. })));
    }

    #[test]
    fn duplicates_and_mixed_groups_are_rejected() {
        let a = entry("usr/a.wav", Some(1), Role::Event);
        let mut b = entry("usr/b.wav", Some(1), Role::Event);
        b.sha256 = a.sha256.clone();
        assert!(manifest(vec![a.clone(), b.clone()]).validate().expect_err("dup").to_string().contains("repeats"));
        b.sha256 = format!("{:064x}", 99u8);
        let mut a2 = a.clone();
        a2.group = Some("g".into());
        b.group = Some("g".into());
        b.class = Some(2);
        assert!(manifest(vec![a2.clone(), b.clone()]).validate().expect_err("group").to_string().contains("group"));
        b.class = Some(1);
        b.family = a2.family.clone();
        let m = manifest(vec![a2, b, entry("usr/c.wav", Some(4), Role::Event)]);
        m.validate().expect("valid");
        assert_eq!(m.event_units(), vec![vec![0, 1], vec![2]]);
    }
}

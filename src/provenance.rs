//! Provenance: where a result came from. One [`Stamp`] — armlab's version and the git commit it
//! was built from (with a dirty flag, both captured by `build.rs`), SHA-256 hashes of the robot
//! and workcell configs and of the calibration files in use, the seed, the speed and the
//! backends — is written into a session's manifest and into every result a run leaves (reports,
//! calibration and waypoint files, event scores), so two results can be compared knowing
//! whether the code, the configs or the calibration differed.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// armlab's version (Cargo.toml).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The commit this binary was built from ("unknown" when built outside a git checkout).
pub const COMMIT: &str = env!("ARMLAB_GIT_COMMIT");
/// "true" if tracked files differed from [`COMMIT`] at build time, "false", or "unknown".
const DIRTY: &str = env!("ARMLAB_GIT_DIRTY");
/// When the build script last ran (s since 1970): two dirty builds of one commit are the same
/// code only if they share it.
pub const BUILD_ID: &str = env!("ARMLAB_BUILD_ID");

/// The calibration files of a data folder a stamp hashes (those present).
pub const CALIBRATION_FILES: [&str; 3] = ["calibration.json", "intrinsics.json", "sag.json"];

/// A set of files and one SHA-256 over them (each file's name and bytes, in order).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FilesHash {
    /// The files (as given: absolute or relative to where armlab ran).
    pub files: Vec<String>,
    /// Lower-case hex SHA-256.
    pub sha256: String,
}

/// Where a result came from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stamp {
    /// armlab's version.
    pub armlab: String,
    /// The git commit it was built from, or "unknown".
    pub commit: String,
    /// Tracked files differed from the commit at build time (`None`: unknown).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dirty: Option<bool>,
    /// The build ([`BUILD_ID`]).
    #[serde(default)]
    pub build: String,
    /// The robot (its config's name).
    #[serde(default)]
    pub robot: String,
    /// The robot config file(s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_config: Option<FilesHash>,
    /// The workcell (its config's name).
    #[serde(default)]
    pub workcell: String,
    /// The workcell file and those it extends.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workcell_config: Option<FilesHash>,
    /// Calibration files in use at the start (name → SHA-256): calibration.json, intrinsics.json,
    /// sag.json, where present.
    #[serde(default)]
    pub calibration: BTreeMap<String, String>,
    /// The simulator's seed.
    #[serde(default)]
    pub seed: u64,
    /// Station time per real second ("max" or a number).
    #[serde(default)]
    pub speed: String,
    /// The arm backend ("sim lite6", "lite6://…").
    #[serde(default)]
    pub arm: String,
    /// The camera backend, or "none".
    #[serde(default)]
    pub camera: String,
}

/// What two stamps differ in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Differs {
    /// armlab's version, commit or dirty flag.
    Code,
    /// The robot or workcell configs.
    Config,
    /// The calibration files.
    Calibration,
    /// Seed, speed or backends.
    Run,
}

impl Differs {
    /// A word for people.
    pub fn word(self) -> &'static str {
        match self {
            Differs::Code => "code",
            Differs::Config => "config",
            Differs::Calibration => "calibration",
            Differs::Run => "run",
        }
    }
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// One hash over `files`; `None` if one cannot be read. A single file's is its plain SHA-256
/// (what `sha256sum` prints); several are hashed as names and contents in order.
pub fn hash_files(files: &[PathBuf]) -> Option<FilesHash> {
    if let [one] = files {
        // Streamed: a camera recording can be gigabytes.
        let mut h = Sha256::new();
        std::io::copy(&mut std::fs::File::open(one).ok()?, &mut h).ok()?;
        return Some(FilesHash {
            files: vec![one.display().to_string()],
            sha256: hex(&h.finalize()),
        });
    }
    let mut h = Sha256::new();
    for f in files {
        let bytes = std::fs::read(f).ok()?;
        let name = f.file_name()?.to_string_lossy().to_string();
        // Lengths first, so that no two different lists hash alike.
        h.update((name.len() as u64).to_le_bytes());
        h.update(name.as_bytes());
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    Some(FilesHash {
        files: files.iter().map(|f| f.display().to_string()).collect(),
        sha256: hex(&h.finalize()),
    })
}

/// The workcell file `file` and those it `extends`, in that order (as the loader reads them).
pub fn workcell_chain(file: &Path) -> Vec<PathBuf> {
    let mut out = vec![file.to_path_buf()];
    let mut at = file.to_path_buf();
    // As deep as the loader allows.
    for _ in 0..4 {
        let Some(base) = std::fs::read_to_string(&at)
            .ok()
            .and_then(|t| t.parse::<toml::Table>().ok())
            .and_then(|t| {
                t.get("extends")
                    .and_then(|v| v.as_str())
                    .map(str::to_string)
            })
        else {
            break;
        };
        at = at.with_file_name(format!("{base}.toml"));
        out.push(at.clone());
    }
    out
}

/// The hashes of the calibration files in `data_dir` (and the sag model at `sag`, if given
/// elsewhere) that exist.
pub fn calibration_hashes(data_dir: &Path, sag: Option<&Path>) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for name in CALIBRATION_FILES {
        let path = match (name, sag) {
            ("sag.json", Some(s)) => s.to_path_buf(),
            _ => data_dir.join(name),
        };
        if let Ok(bytes) = std::fs::read(&path) {
            out.insert(name.to_string(), sha256_hex(&bytes));
        }
    }
    out
}

fn short(hash: &str) -> &str {
    &hash[..hash.len().min(12)]
}

/// What [`Stamp::differences`] collects: a line for each field that differs.
struct Differences(Vec<(Differs, String)>);

impl Differences {
    /// Notes `what` if `a` and `b` differ.
    fn say(&mut self, d: Differs, what: &str, a: String, b: String) {
        if a != b {
            self.0.push((d, format!("{what}: {a} vs {b}")));
        }
    }
}

impl Stamp {
    /// The code part alone (version, commit, dirty), for results made outside a run.
    pub fn code() -> Stamp {
        Stamp {
            armlab: VERSION.to_string(),
            commit: COMMIT.to_string(),
            dirty: match DIRTY {
                "true" => Some(true),
                "false" => Some(false),
                _ => None,
            },
            build: BUILD_ID.to_string(),
            ..Stamp::default()
        }
    }

    /// The code, this robot's config (`robot` as `--robot` gave it, the robot's own `name`) and
    /// its workcell (`workcell` as the robot's config names it).
    pub fn for_robot(robot: &str, name: &str, workcell: &str) -> Stamp {
        let robot_config = crate::config::locate("arm", robot)
            .ok()
            .and_then(|f| hash_files(&[f]));
        Stamp {
            robot: name.to_string(),
            robot_config,
            ..Stamp::for_workcell(workcell)
        }
    }

    /// The code and a workcell (`name` as the loader takes it: a name under config/ or a path)
    /// with the files it extends.
    pub fn for_workcell(name: &str) -> Stamp {
        let file = crate::config::workcell::workcell_file(name);
        Stamp {
            workcell: name.to_string(),
            workcell_config: hash_files(&workcell_chain(&file)),
            ..Stamp::code()
        }
    }

    /// The commit for people: its first 12 characters and " (dirty)" when it was.
    pub fn code_text(&self) -> String {
        format!(
            "armlab {} {}{}",
            self.armlab,
            short(&self.commit),
            match self.dirty {
                Some(true) => " (dirty)",
                Some(false) => "",
                None => " (dirty: unknown)",
            }
        )
    }

    /// One line for logs and report headers.
    pub fn line(&self) -> String {
        let cfg = |name: &str, h: &Option<FilesHash>| match h {
            Some(h) => format!("{name} {}", short(&h.sha256)),
            None => format!("{name} (unread)"),
        };
        let cal = if self.calibration.is_empty() {
            "none".to_string()
        } else {
            self.calibration
                .iter()
                .map(|(k, v)| format!("{k} {}", short(v)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "{} · robot {} · workcell {} · calibration {cal} · seed {} · speed {} · arm {} · camera {}",
            self.code_text(),
            cfg(&self.robot, &self.robot_config),
            cfg(&self.workcell, &self.workcell_config),
            self.seed,
            self.speed,
            self.arm,
            self.camera
        )
    }

    /// A Markdown table of the stamp (for report.md).
    pub fn markdown(&self) -> String {
        let h = |x: &Option<FilesHash>| {
            x.as_ref().map_or("(not read)".to_string(), |h| {
                format!("`{}` ({})", short(&h.sha256), h.files.join(", "))
            })
        };
        let cal = if self.calibration.is_empty() {
            "none".to_string()
        } else {
            self.calibration
                .iter()
                .map(|(k, v)| format!("{k} `{}`", short(v)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        format!(
            "| | |\n|---|---|\n| code | {} |\n| robot | {} {} |\n| workcell | {} {} |\n| calibration | {cal} |\n| seed | {} |\n| speed | {} |\n| arm | {} |\n| camera | {} |\n",
            self.code_text(),
            self.robot,
            h(&self.robot_config),
            self.workcell,
            h(&self.workcell_config),
            self.seed,
            self.speed,
            self.arm,
            self.camera
        )
    }

    /// What `other` differs from this stamp in, each with what differs, in words.
    pub fn differences(&self, other: &Stamp) -> Vec<(Differs, String)> {
        let mut out = Differences(Vec::new());
        self.code_differences(other, &mut out);
        self.config_differences(other, &mut out);
        self.run_differences(other, &mut out);
        out.0
    }

    /// Where the code differs: version, commit, working tree, build.
    fn code_differences(&self, other: &Stamp, out: &mut Differences) {
        out.say(
            Differs::Code,
            "armlab",
            self.armlab.clone(),
            other.armlab.clone(),
        );
        out.say(
            Differs::Code,
            "commit",
            short(&self.commit).to_string(),
            short(&other.commit).to_string(),
        );
        let dirty = |d: Option<bool>| match d {
            Some(true) => "dirty".to_string(),
            Some(false) => "clean".to_string(),
            None => "unknown".to_string(),
        };
        out.say(
            Differs::Code,
            "working tree",
            dirty(self.dirty),
            dirty(other.dirty),
        );
        if self.dirty != Some(false)
            && self.commit == other.commit
            && self.dirty == other.dirty
            && self.build != other.build
        {
            // Two builds of one commit with uncommitted changes may hold different code: say
            // so rather than call them the same.
            out.say(
                Differs::Code,
                "build (uncommitted changes, built at different times)",
                self.build.clone(),
                other.build.clone(),
            );
        }
    }

    /// Where the configs and the calibration differ.
    fn config_differences(&self, other: &Stamp, out: &mut Differences) {
        let cfg = |h: &Option<FilesHash>| {
            h.as_ref()
                .map_or("unread".to_string(), |h| short(&h.sha256).to_string())
        };
        out.say(
            Differs::Config,
            "robot",
            self.robot.clone(),
            other.robot.clone(),
        );
        out.say(
            Differs::Config,
            "robot config",
            cfg(&self.robot_config),
            cfg(&other.robot_config),
        );
        out.say(
            Differs::Config,
            "workcell",
            self.workcell.clone(),
            other.workcell.clone(),
        );
        out.say(
            Differs::Config,
            "workcell config",
            cfg(&self.workcell_config),
            cfg(&other.workcell_config),
        );
        let names: std::collections::BTreeSet<&String> = self
            .calibration
            .keys()
            .chain(other.calibration.keys())
            .collect();
        for n in names {
            let get = |s: &Stamp| {
                s.calibration
                    .get(n)
                    .map_or("absent".to_string(), |h| short(h).to_string())
            };
            out.say(Differs::Calibration, n, get(self), get(other));
        }
    }

    /// Where the run's settings differ: seed, speed, backends.
    fn run_differences(&self, other: &Stamp, out: &mut Differences) {
        out.say(
            Differs::Run,
            "seed",
            self.seed.to_string(),
            other.seed.to_string(),
        );
        out.say(
            Differs::Run,
            "speed",
            self.speed.clone(),
            other.speed.clone(),
        );
        out.say(Differs::Run, "arm", self.arm.clone(), other.arm.clone());
        out.say(
            Differs::Run,
            "camera",
            self.camera.clone(),
            other.camera.clone(),
        );
    }

    /// `value` with this stamp under `"provenance"` when it is a JSON object (any other value
    /// is returned as it is: it has nowhere to carry one).
    pub fn into_json(&self, value: serde_json::Value) -> serde_json::Value {
        match value {
            serde_json::Value::Object(mut m) => {
                if let Ok(v) = serde_json::to_value(self) {
                    m.insert(PROVENANCE_KEY.to_string(), v);
                }
                serde_json::Value::Object(m)
            }
            other => other,
        }
    }

    /// `value` serialised as pretty JSON with this stamp under `"provenance"`.
    pub fn json_text<T: Serialize>(&self, value: &T) -> Result<String, serde_json::Error> {
        let v = serde_json::to_value(value)?;
        serde_json::to_string_pretty(&self.into_json(v))
    }

    /// `value` without the stamp [`Self::into_json`] put there (a `"provenance"` key that is
    /// a stamp; a script's own key of that name stays).
    pub fn strip_json(value: serde_json::Value) -> serde_json::Value {
        match value {
            serde_json::Value::Object(mut m) => {
                let ours = m
                    .get(PROVENANCE_KEY)
                    .is_some_and(|v| v.get("armlab").is_some() && v.get("commit").is_some());
                if ours {
                    m.remove(PROVENANCE_KEY);
                }
                serde_json::Value::Object(m)
            }
            other => other,
        }
    }

    /// The stamp a JSON file carries, if it has one.
    pub fn of_json(text: &str) -> Option<Stamp> {
        let v: serde_json::Value = serde_json::from_str(text).ok()?;
        serde_json::from_value(v.get(PROVENANCE_KEY)?.clone()).ok()
    }
}

/// The key a stamped JSON file keeps its stamp under.
pub const PROVENANCE_KEY: &str = "provenance";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_the_standard_vector() {
        // FIPS 180-2's "abc".
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn the_build_stamps_a_commit() {
        let s = Stamp::code();
        assert_eq!(s.armlab, VERSION);
        // Built from this git checkout: a 40-hex commit (or "unknown" outside one).
        assert!(
            s.commit == "unknown"
                || (s.commit.len() == 40 && s.commit.chars().all(|c| c.is_ascii_hexdigit())),
            "{}",
            s.commit
        );
    }

    #[test]
    fn differences_are_sorted_into_code_config_calibration_and_run() {
        let a = Stamp {
            commit: "a".repeat(40),
            dirty: Some(false),
            seed: 1,
            ..Stamp::code()
        };
        assert!(a.differences(&a).is_empty());
        let mut b = a.clone();
        b.commit = "b".repeat(40);
        b.calibration.insert("sag.json".into(), "00".repeat(32));
        b.seed = 2;
        b.workcell_config = Some(FilesHash {
            files: vec!["w.toml".into()],
            sha256: "11".repeat(32),
        });
        let kinds: Vec<Differs> = a.differences(&b).iter().map(|d| d.0).collect();
        assert_eq!(
            kinds,
            [
                Differs::Code,
                Differs::Config,
                Differs::Calibration,
                Differs::Run
            ]
        );
        let text: Vec<String> = a.differences(&b).into_iter().map(|d| d.1).collect();
        assert!(
            text.iter().any(|t| t == "sag.json: absent vs 000000000000"),
            "{text:?}"
        );
    }

    #[test]
    fn a_json_object_carries_the_stamp_and_gives_it_back() {
        let s = Stamp {
            seed: 7,
            ..Stamp::code()
        };
        let text = s
            .json_text(&serde_json::json!({"rms_px": 0.3}))
            .expect("json");
        assert_eq!(Stamp::of_json(&text), Some(s.clone()));
        assert_eq!(
            s.into_json(serde_json::json!([1, 2])),
            serde_json::json!([1, 2])
        );
    }

    #[test]
    fn file_hashes_change_with_a_byte() {
        let dir = tempfile::tempdir().expect("tmp");
        let f = dir.path().join("a.toml");
        std::fs::write(&f, "x = 1").expect("write");
        let one = hash_files(std::slice::from_ref(&f)).expect("hash");
        std::fs::write(&f, "x = 2").expect("write");
        let two = hash_files(std::slice::from_ref(&f)).expect("hash");
        assert_ne!(one.sha256, two.sha256);
        assert!(hash_files(&[dir.path().join("missing.toml")]).is_none());
    }

    #[test]
    fn a_workcell_chain_follows_extends() {
        let dir = tempfile::tempdir().expect("tmp");
        std::fs::write(dir.path().join("base.toml"), "a = 1\n").expect("write");
        std::fs::write(dir.path().join("two.toml"), "extends = \"base\"\n").expect("write");
        let chain = workcell_chain(&dir.path().join("two.toml"));
        assert_eq!(chain.len(), 2);
        assert!(chain[1].ends_with("base.toml"));
    }
}

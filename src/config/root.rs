//! Where a station's files are. A *station folder* holds `config/`, `scripts/` and `data/`. It is
//! `--root DIR`, else `$ARMLAB_ROOT`, else the current folder or the nearest parent that has both
//! `config/` and `scripts/`, else the stock files built into this binary, unpacked once per
//! version under `$XDG_DATA_HOME/armlab/` (or `~/.local/share/armlab/`). Never the tree the
//! binary was built from. `armlab init DIR` writes the stock files out as a new station folder.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod stock {
    include!(concat!(env!("OUT_DIR"), "/stock_files.rs"));
}

/// The stock station files built into the binary: (path in a station folder, contents).
pub fn stock_files() -> &'static [(&'static str, &'static [u8])] {
    stock::FILES
}

/// The station folder in use and how it was found.
#[derive(Clone, Debug, PartialEq)]
pub struct Root {
    /// The folder (absolute where it could be made so).
    pub dir: PathBuf,
    /// How it was found, for `armlab where` and messages.
    pub found_by: String,
    /// The stock files built into the binary (no station folder was found): results then go
    /// to `./data` of the current folder, where the student works, not under `~/.local`.
    pub stock: bool,
}

impl Root {
    /// `config/` of the station.
    pub fn config(&self) -> PathBuf {
        self.dir.join("config")
    }
    /// `scripts/` of the station.
    pub fn scripts(&self) -> PathBuf {
        self.dir.join("scripts")
    }
    /// `scripts/lib/`: the modules `require` finds after the script's own folder.
    pub fn lib(&self) -> PathBuf {
        self.scripts().join("lib")
    }
    /// `data/` of the station (calibrations, waypoints, reports): every command's `--data`
    /// default, under it. With the stock files, `data/` of the current folder.
    pub fn data(&self) -> PathBuf {
        if self.stock {
            std::env::current_dir()
                .unwrap_or_else(|_| PathBuf::from("."))
                .join("data")
        } else {
            self.dir.join("data")
        }
    }
}

static ROOT: OnceLock<Root> = OnceLock::new();

fn is_station(dir: &Path) -> bool {
    dir.join("config").is_dir() && dir.join("scripts").is_dir()
}

fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Why no station folder could be used.
#[derive(Debug, thiserror::Error)]
pub enum RootError {
    /// A folder named by `--root` or `$ARMLAB_ROOT` is not a station folder.
    #[error(
        "{how} {dir}: that folder has no config/ (a station folder holds config/, scripts/ and data/; `armlab init {dir}` writes one)"
    )]
    NotAStation {
        /// How it was named (`--root`, `$ARMLAB_ROOT`).
        how: &'static str,
        /// The folder.
        dir: String,
    },
    /// This process already uses another station folder.
    #[error("the station folder was already {dir} ({found_by})")]
    AlreadySet {
        /// The folder in use.
        dir: String,
        /// How it was found.
        found_by: String,
    },
    /// The stock files could not be written.
    #[error("{path}: {message}")]
    Write {
        /// The file or folder.
        path: String,
        /// What failed.
        message: String,
    },
    /// Nowhere to unpack the stock files.
    #[error("no station folder here and no $HOME to unpack the stock files under")]
    NoHome,
}

/// Finds the station folder by the rule above (`explicit` is `--root`).
pub fn resolve(explicit: Option<&Path>) -> Result<Root, RootError> {
    let given = |dir: &Path, how: &'static str| -> Result<Root, RootError> {
        if dir.join("config").is_dir() {
            Ok(Root {
                dir: absolute(dir),
                found_by: how.to_string(),
                stock: false,
            })
        } else {
            Err(RootError::NotAStation {
                how,
                dir: dir.display().to_string(),
            })
        }
    };
    if let Some(dir) = explicit {
        return given(dir, "--root");
    }
    if let Some(dir) = std::env::var_os("ARMLAB_ROOT").filter(|d| !d.is_empty()) {
        return given(Path::new(&dir), "$ARMLAB_ROOT");
    }
    if let Ok(cwd) = std::env::current_dir() {
        for dir in cwd.ancestors() {
            if is_station(dir) {
                let how = if dir == cwd {
                    "the current folder".to_string()
                } else {
                    format!(
                        "the nearest parent of {} with config/ and scripts/",
                        cwd.display()
                    )
                };
                return Ok(Root {
                    dir: dir.to_path_buf(),
                    found_by: how,
                    stock: false,
                });
            }
        }
    }
    unpacked_stock()
}

/// The station folder for this process: set once from the command line, else found by the
/// rule (the stock files if nothing else is found).
pub fn root() -> &'static Root {
    ROOT.get_or_init(|| match resolve(None) {
        Ok(r) => r,
        // Nothing found and the stock files could not be unpacked: the current folder, so that
        // every later message names a real place.
        Err(e) => Root {
            dir: std::env::current_dir().unwrap_or_else(|_| PathBuf::from(".")),
            found_by: format!("the current folder ({e})"),
            stock: false,
        },
    })
}

/// Sets the station folder from `--root` (or the rule, with `None`); an error if it was
/// already set to another folder.
pub fn set_root(explicit: Option<&Path>) -> Result<&'static Root, RootError> {
    if explicit.is_none()
        && let Some(set) = ROOT.get()
    {
        return Ok(set);
    }
    let r = resolve(explicit)?;
    let set = ROOT.get_or_init(|| r.clone());
    if set.dir != r.dir {
        return Err(RootError::AlreadySet {
            dir: set.dir.display().to_string(),
            found_by: set.found_by.clone(),
        });
    }
    Ok(set)
}

/// The editor's files of a station folder, beside config/ and scripts/: LuaLS finds the API's
/// stubs and the library modules through `.luarc.json`, selene its std through `selene.toml`
/// (the same files as this repository's own).
const EDITOR_FILES: [(&str, &[u8]); 2] = [
    (".luarc.json", include_bytes!("../../.luarc.json")),
    ("selene.toml", include_bytes!("../../selene.toml")),
];

/// Writes the stock files and the editor's files into `dir` (a new station folder, with an
/// empty `data/`); files that exist are kept unless `overwrite`. Returns how many were written.
pub fn init(dir: &Path, overwrite: bool) -> Result<usize, RootError> {
    let failed = |path: &Path, e: std::io::Error| RootError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut written = 0;
    for (rel, bytes) in stock_files().iter().chain(EDITOR_FILES.iter()) {
        let path = dir.join(rel);
        if path.exists() && !overwrite {
            continue;
        }
        crate::fsutil::write_atomic(&path, bytes).map_err(|e| failed(&path, e))?;
        written += 1;
    }
    std::fs::create_dir_all(dir.join("data")).map_err(|e| failed(&dir.join("data"), e))?;
    Ok(written)
}

/// The stock files unpacked (once per binary) under the user's data folder.
fn unpacked_stock() -> Result<Root, RootError> {
    let base = std::env::var_os("XDG_DATA_HOME")
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/share")))
        .ok_or(RootError::NoHome)?;
    // One folder per build of the stock files, so an upgrade never mixes versions.
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for (rel, bytes) in stock_files() {
        for b in rel.as_bytes().iter().chain(bytes.iter()) {
            hash = (hash ^ *b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    let dir = base
        .join("armlab")
        .join(format!("{}-{hash:016x}", env!("CARGO_PKG_VERSION")));
    if !is_station(&dir) {
        init(&dir, false)?;
    }
    Ok(Root {
        dir,
        found_by: "the stock files built into armlab (no station folder here or above)".into(),
        stock: true,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stock_files_hold_the_configs_and_scripts() {
        let names: Vec<&str> = stock_files().iter().map(|(n, _)| *n).collect();
        for want in [
            "config/workcell.toml",
            "config/arm/lite6.toml",
            "scripts/lib/motion.lua",
            "scripts/checks/cp1.lua",
            "scripts/events/line_em_up.lua",
        ] {
            assert!(names.contains(&want), "{want} missing from {names:?}");
        }
    }

    #[test]
    fn an_explicit_root_must_be_a_station_folder() {
        let dir = tempfile::tempdir().unwrap();
        let e = resolve(Some(dir.path())).unwrap_err();
        assert!(
            e.to_string().contains("has no config/") && e.to_string().contains("armlab init"),
            "{e}"
        );
        assert!(init(dir.path(), false).unwrap() > 20);
        let r = resolve(Some(dir.path())).unwrap();
        assert_eq!(r.found_by, "--root");
        assert!(r.lib().join("motion.lua").is_file());
        // A second init keeps what is there.
        std::fs::write(dir.path().join("config/workcell.toml"), "# mine\n").unwrap();
        assert_eq!(init(dir.path(), false).unwrap(), 0);
        assert_eq!(
            std::fs::read_to_string(dir.path().join("config/workcell.toml")).unwrap(),
            "# mine\n"
        );
    }
}

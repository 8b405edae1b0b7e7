//! Configuration files: where they live, how they are parsed, and errors that say what to fix.

pub mod arm;
pub mod body;
pub mod dynamixel;
pub mod gripper;
pub mod noise;
pub mod pieces;
pub mod root;
pub mod sag;
pub mod servos;
pub mod workcell;

use std::path::{Path, PathBuf};

/// A configuration problem: which file, which key, what is wrong with the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The OS error.
        reason: String,
    },
    /// TOML syntax or schema error (unknown key, wrong type), as the parser reports it.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: PathBuf,
        /// The parser's message, with line and key.
        message: String,
    },
    /// A value that parses but makes no sense.
    #[error("{file}: `{key}`: {message}")]
    Invalid {
        /// The file.
        file: PathBuf,
        /// The key path, e.g. `dh.rows[2]`.
        key: String,
        /// What is wrong and what to do.
        message: String,
    },
    /// A name that matches no file.
    #[error(
        "no {kind} named `{name}`: looked for {tried}; give a name under config/{kind}/ or a path to a .toml file"
    )]
    NotFound {
        /// What was looked for (e.g. "arm").
        kind: String,
        /// The name given.
        name: String,
        /// The paths tried.
        tried: String,
    },
}

/// A value that parses but makes no sense (or a name that is none of the known ones), in
/// words that quote it and say what to give; the loader that knows the file and the key makes
/// it a [`ConfigError::Invalid`], the Lua API an error of the script's call.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct BadValue(pub String);

impl BadValue {
    /// Whether the words contain `s` (for tests of the messages).
    pub fn says(&self, s: &str) -> bool {
        self.0.contains(s)
    }
}

/// The configuration directory: `$ARMLAB_CONFIG` if set, else `config/` of the station folder
/// ([`root::root`]).
pub fn config_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("ARMLAB_CONFIG").filter(|d| !d.is_empty()) {
        return PathBuf::from(dir);
    }
    root::root().config()
}

/// Resolves `name` to a file: a path (anything with a `/` or ending in `.toml`) is taken as
/// is; otherwise `<config dir>/<kind>/<name>.toml`.
pub fn locate(kind: &str, name: &str) -> Result<PathBuf, ConfigError> {
    let looks_like_path = name.contains('/') || name.ends_with(".toml");
    let candidate = if looks_like_path {
        PathBuf::from(name)
    } else {
        config_dir().join(kind).join(format!("{name}.toml"))
    };
    if candidate.is_file() {
        Ok(candidate)
    } else {
        Err(ConfigError::NotFound {
            kind: kind.to_string(),
            name: name.to_string(),
            tried: candidate.display().to_string(),
        })
    }
}

/// Reads and parses a TOML file into `T` (whose schema should deny unknown keys).
pub fn read_toml<T: serde::de::DeserializeOwned>(file: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(file).map_err(|e| ConfigError::Read {
        file: file.to_path_buf(),
        reason: e.to_string(),
    })?;
    parse_toml(file, &text)
}

/// Parses TOML text (from `file`, for messages) into `T`.
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    file: &Path,
    text: &str,
) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        file: file.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

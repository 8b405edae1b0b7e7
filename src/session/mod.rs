//! Sessions: a whole run written to a folder as it happens (`--record DIR`), read back by
//! `armlab replay` (the dashboard as if live) and `armlab plot` (figures and CSV).
//!
//! A session folder (the book's "Sessions, replay, plots and provenance" documents it for people; every file is an open format):
//! - `manifest.json`: format version, start time (UTC), the provenance [`Stamp`], the command
//!   line, the script, the joints (names, limits), the record settings; rewritten atomically
//!   with an `end` (time, status) when the run ends — a session cut short has none.
//! - `state.jsonl`: the arm at every runtime tick (the report rate, 100 Hz): `t` (s), `q`
//!   (rad), `gripper`, `mode`, `moving`, `fault`, `vendor` (the controller's own pose of the
//!   flange, mm/rad, where it reports one). A tick identical to the last line is left out
//!   unless a second has passed (the state holds until the next line).
//! - `status.jsonl`: the task and dashboard state when it changes: status, detail, version,
//!   last error, script keys and values, detected blocks, camera.
//! - `commands.jsonl`: every command the safety layer was given: `t`, `command`, `args`,
//!   `passed`, `error` (its reason when refused, the driver's error when it failed after).
//! - `log.jsonl`: every log line (`t`, `level`, `source`, `text`).
//! - `events.jsonl`: what replay seeks to: `start`, `reload`, `error`, `estop`, `fault`,
//!   `fault_cleared`, `grasp`, `release`, `finish`, `fail`, `stop` (`t`, `kind`, `text`).
//! - `frames/`: camera frames at `--record-fps` (RGB PNG + 16-bit depth PNG and
//!   `camera.json`: a folder `--camera replay:SESSION/frames` plays), `frames.jsonl` their times.
//! - `scripts/`: each version of each script file run (`scripts/v<version>/<name>`), and
//!   `scripts.jsonl`: `t`, version, file, SHA-256, where the copy is.
//! - `config/`: the robot and workcell files the run loaded (replay computes poses from them).
//! - `session.mcap` (`--record-format mcap` or `folder+mcap`): the same run as MCAP, with the
//!   live view's channels ([`fox`]); with `mcap` alone the JSON lines and PNG frames are not
//!   written and `replay`/`plot` say to open the MCAP in Foxglove instead.
//!
//! Crash safety: lines are appended by a writer thread and flushed to disk (fsync) every second,
//! frames are written to a temporary name and renamed; a session cut by `kill -9` reads up to
//! its last second, a torn last line is skipped with a note.

pub mod arm_scene;
pub mod fox;
pub mod live;
pub mod live_camera;
pub mod mcap;
pub mod observe;
pub mod plot;
pub mod reader;

/// Why a session could not be recorded, read or plotted.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// A file or folder of the session could not be made, read or written.
    #[error("{path}: {message}")]
    File {
        /// The file or folder (as `--record` or `armlab plot` was given it, for recordings).
        path: String,
        /// What failed.
        message: String,
    },
    /// The folder's content is not a session this armlab reads (manifest, format, robot).
    #[error("{0}")]
    Format(String),
    /// A figure failed.
    #[error(transparent)]
    Plot(#[from] crate::report::plot::PlotError),
}

impl SessionError {
    /// A [`SessionError::File`] of `path`.
    fn file(path: &std::path::Path, message: impl std::fmt::Display) -> SessionError {
        SessionError::File {
            path: path.display().to_string(),
            message: message.to_string(),
        }
    }
}
pub mod recorder;
pub mod timeline;

use crate::arm::journal::CommandRecord;
use crate::provenance::Stamp;
use crate::runtime::snapshot::{BlockView, CameraView};
use serde::{Deserialize, Serialize};

/// The session format's version (`manifest.json`'s `format`).
pub const FORMAT: u32 = 1;

/// Frames a second recorded by default.
pub const DEFAULT_RECORD_FPS: f64 = 2.0;

/// One joint as the manifest gives it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointInfo {
    /// Name.
    pub name: String,
    /// Lower limit (rad).
    pub min: f64,
    /// Upper limit (rad).
    pub max: f64,
    /// Speed limit (rad/s).
    pub speed: f64,
}

/// How the run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct End {
    /// Station time at the end (s).
    pub t: f64,
    /// The task's last status ("finished", "failed: …", …).
    pub status: String,
    /// When (UTC).
    pub ended: String,
    /// Frames recorded, and those dropped because the encoder was behind.
    #[serde(default)]
    pub frames: usize,
    /// See `frames`.
    #[serde(default)]
    pub dropped_frames: u64,
    /// The first write that failed (a full disk): from then on the session is not whole.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`FORMAT`].
    pub format: u32,
    /// When the session started (UTC, ISO 8601).
    pub started: String,
    /// Where the run's results come from.
    pub provenance: Stamp,
    /// The command line.
    pub command: Vec<String>,
    /// The task script.
    pub script: String,
    /// The robot's joints.
    pub joints: Vec<JointInfo>,
    /// One runtime tick (s).
    pub tick: f64,
    /// Frames a second recorded (station time).
    pub record_fps: f64,
    /// The robot config copied into the session (relative path).
    pub robot_file: String,
    /// How it ended (absent while it runs, and in a session cut short).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<End>,
    /// What was written (absent: the folder alone, as before MCAP).
    #[serde(default, skip_serializing_if = "RecordFormat::is_folder")]
    pub record_format: RecordFormat,
}

/// What a recording writes (`--record-format`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum RecordFormat {
    /// JSON lines and PNG frames (`replay` and `plot` read them).
    #[default]
    #[serde(rename = "folder")]
    Folder,
    /// `session.mcap` alone (Foxglove reads it).
    #[serde(rename = "mcap")]
    Mcap,
    /// Both.
    #[serde(rename = "folder+mcap")]
    Both,
}

/// The MCAP file of a session recorded with it.
pub const SESSION_MCAP: &str = "session.mcap";

impl RecordFormat {
    /// `folder`, `mcap` or `folder+mcap`.
    pub fn parse(s: &str) -> Result<RecordFormat, SessionError> {
        match s {
            "folder" => Ok(RecordFormat::Folder),
            "mcap" => Ok(RecordFormat::Mcap),
            "folder+mcap" | "mcap+folder" => Ok(RecordFormat::Both),
            other => Err(SessionError::Format(format!(
                "{other:?} is no record format: give folder (JSON lines and PNG frames, for replay and plot), mcap (session.mcap, for Foxglove) or folder+mcap"
            ))),
        }
    }

    /// Its name on the command line (what [`RecordFormat::parse`] reads).
    pub fn name(self) -> &'static str {
        match self {
            RecordFormat::Folder => "folder",
            RecordFormat::Mcap => "mcap",
            RecordFormat::Both => "folder+mcap",
        }
    }

    /// The JSON lines and PNG frames are written.
    pub fn folder(self) -> bool {
        self != RecordFormat::Mcap
    }

    /// `session.mcap` is written.
    pub fn mcap(self) -> bool {
        self != RecordFormat::Folder
    }

    fn is_folder(&self) -> bool {
        *self == RecordFormat::Folder
    }
}

/// A `state.jsonl` line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateRec {
    /// Station time (s).
    pub t: f64,
    /// Joint angles (rad).
    pub q: Vec<f64>,
    /// "open", "closed", "moving", "stopped".
    pub gripper: String,
    /// "position", "teach", "jog", "stopped".
    pub mode: String,
    /// A commanded motion is under way.
    pub moving: bool,
    /// The arm's fault, in words.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<String>,
    /// The controller's pose of its flange (mm, rad), where it reports one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vendor: Option<[f64; 6]>,
}

impl StateRec {
    /// Equal but for the time.
    pub fn same_as(&self, o: &StateRec) -> bool {
        self.q == o.q
            && self.gripper == o.gripper
            && self.mode == o.mode
            && self.moving == o.moving
            && self.fault == o.fault
            && self.vendor == o.vendor
    }
}

/// A `status.jsonl` line.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusRec {
    /// Station time (s).
    pub t: f64,
    /// "loaded", "running", "paused", "finished", "failed", "stopped".
    pub status: String,
    /// The stop reason or the failure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
    /// Script version.
    pub generation: u64,
    /// The last error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_error: Option<String>,
    /// A good reload waits for a restart.
    #[serde(default)]
    pub changed_on_disk: bool,
    /// Default joint speed (rad/s).
    pub speed: f64,
    /// Keys the script registered.
    #[serde(default)]
    pub keys: Vec<(String, String)>,
    /// Values the script shows.
    #[serde(default)]
    pub values: Vec<(String, String)>,
    /// Detected blocks.
    #[serde(default)]
    pub blocks: Vec<BlockView>,
    /// The camera.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<CameraView>,
}

impl StatusRec {
    /// Equal but for the time.
    pub fn same_as(&self, o: &StatusRec) -> bool {
        let mut a = self.clone();
        a.t = o.t;
        a == *o
    }
}

/// A `commands.jsonl` line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CommandRec {
    /// Station time (s).
    pub t: f64,
    /// The command and what became of it.
    #[serde(flatten)]
    pub command: CommandRecord,
}

/// An `events.jsonl` line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRec {
    /// Station time (s).
    pub t: f64,
    /// `start`, `reload`, `error`, `estop`, `fault`, `fault_cleared`, `grasp`, `release`,
    /// `finish`, `fail`, `stop`.
    pub kind: String,
    /// What happened, in words.
    pub text: String,
}

/// A `frames.jsonl` line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameRec {
    /// Station time the frame was taken (s).
    pub t: f64,
    /// Its number in `frames/`.
    pub i: usize,
    /// The colour PNG (relative to the session).
    pub rgb: String,
    /// The depth PNG (relative to the session).
    pub depth: String,
}

/// A `scripts.jsonl` line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScriptRec {
    /// Station time (s).
    pub t: f64,
    /// Script version (1 + good reloads).
    pub generation: u64,
    /// The file as run.
    pub file: String,
    /// SHA-256 of its contents.
    pub sha256: String,
    /// The copy in the session (relative path).
    pub saved: String,
}

/// Now as UTC ISO 8601 (`2026-12-20T13:04:05Z`).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    utc_text(secs)
}

/// Seconds since 1970 as UTC ISO 8601 (days to a civil date by Howard Hinnant's algorithm).
pub fn utc_text(secs: i64) -> String {
    let days = secs.div_euclid(86_400);
    let rem = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// The seconds since 1970 of a UTC ISO 8601 time as [`utc_text`] writes it
/// (`2026-12-20T13:04:05Z`); `None` for any other text.
pub fn utc_seconds(text: &str) -> Option<i64> {
    let (date, time) = text.strip_suffix('Z')?.split_once('T')?;
    let num = |t: &str| t.parse::<i64>().ok();
    let mut d = date.splitn(3, '-').map(num);
    let (y, m, day) = (d.next()??, d.next()??, d.next()??);
    let mut t = time.splitn(3, ':').map(num);
    let (hh, mm, ss) = (t.next()??, t.next()??, t.next()??);
    // Howard Hinnant's days from a civil date, the inverse of utc_text's.
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9).rem_euclid(12);
    let doy = (153 * mp + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let secs = (era * 146_097 + doe - 719_468) * 86_400 + hh * 3600 + mm * 60 + ss;
    // Only a time utc_text writes back as the same text (no 13th month, no February 30th).
    (utc_text(secs) == text).then_some(secs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_text_reads_back() {
        for secs in [0, 951_782_400, 1_797_777_845, 4_102_444_799] {
            assert_eq!(utc_seconds(&utc_text(secs)), Some(secs));
        }
        assert_eq!(utc_seconds("2026-13-01T00:00:00Z"), None);
        assert_eq!(utc_seconds("2026-02-30T00:00:00Z"), None);
        assert_eq!(utc_seconds("yesterday"), None);
    }

    #[test]
    fn utc_dates() {
        assert_eq!(utc_text(0), "1970-01-01T00:00:00Z");
        // Both checked with `date -u -d @N`.
        assert_eq!(utc_text(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(utc_text(1_797_777_845), "2026-12-20T14:44:05Z");
    }
}

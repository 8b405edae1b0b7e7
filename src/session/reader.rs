//! Reading a session folder back: the manifest and every stream, each line checked. A session
//! is hostile input like any other: a torn last line (a run cut by `kill -9` mid-write) or a
//! damaged one is skipped and said, never a panic.

use super::SessionError;
use super::{CommandRec, EventRec, FrameRec, Manifest, ScriptRec, StateRec, StatusRec};
use crate::runtime::log_book::LogLine;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A session, read.
#[derive(Clone, Debug)]
pub struct Session {
    /// The folder.
    pub dir: PathBuf,
    /// `manifest.json`.
    pub manifest: Manifest,
    /// The arm, in time order.
    pub states: Vec<StateRec>,
    /// The task's status changes.
    pub statuses: Vec<StatusRec>,
    /// Commands the safety layer was given.
    pub commands: Vec<CommandRec>,
    /// The log.
    pub log: Vec<LogLine>,
    /// Events.
    pub events: Vec<EventRec>,
    /// Frames.
    pub frames: Vec<FrameRec>,
    /// Script versions.
    pub scripts: Vec<ScriptRec>,
    /// What was skipped or is missing, in words.
    pub notes: Vec<String>,
}

/// The lines of `dir/name` as `T`, skipping (and noting) lines that do not read.
fn lines<T: DeserializeOwned>(dir: &Path, name: &str, notes: &mut Vec<String>) -> Vec<T> {
    // Inside the session, a regular file: a symlink out or a FIFO is no stream of ours.
    let bytes = match crate::fsutil::inside(dir, Path::new(name))
        .and_then(|path| crate::fsutil::read_regular(&path))
    {
        Ok(b) => b,
        Err(e) => {
            notes.push(format!("{name}: {e}"));
            return Vec::new();
        }
    };
    let text = String::from_utf8_lossy(&bytes);
    let ends_whole = text.ends_with('\n');
    let all: Vec<&str> = text.lines().collect();
    let mut out = Vec::with_capacity(all.len());
    let mut bad = 0usize;
    let mut first_bad = None;
    for (i, line) in all.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<T>(line) {
            Ok(v) => out.push(v),
            Err(e) if i + 1 == all.len() && !ends_whole => {
                notes.push(format!(
                    "{name}: the last line is cut short (the run was cut off while writing it): skipped ({e})"
                ));
            }
            Err(e) => {
                bad += 1;
                first_bad.get_or_insert(format!("line {}: {e}", i + 1));
            }
        }
    }
    if let Some(first) = first_bad {
        notes.push(format!(
            "{name}: {bad} line(s) that do not read were skipped (first: {first})"
        ));
    }
    out
}

/// Sorts by time, keeping the written order of equal times (a NaN time sorts last).
fn by_time<T>(v: &mut [T], t: impl Fn(&T) -> f64) {
    v.sort_by(|a, b| t(a).total_cmp(&t(b)));
}

impl Session {
    /// Reads the session in `dir`.
    pub fn open(dir: &Path) -> Result<Session, SessionError> {
        let mpath = dir.join("manifest.json");
        let text = crate::fsutil::read_regular_string(&mpath).map_err(|e| {
            SessionError::Format(format!(
                "{} is not a session ({}: {e}); record one with `armlab run SCRIPT --record DIR`",
                dir.display(),
                mpath.display()
            ))
        })?;
        let manifest: Manifest =
            serde_json::from_str(&text).map_err(|e| SessionError::file(&mpath, e))?;
        if manifest.format != super::FORMAT {
            return Err(SessionError::Format(format!(
                "{}: session format {} (this armlab reads format {})",
                mpath.display(),
                manifest.format,
                super::FORMAT
            )));
        }
        if !manifest.record_format.folder() {
            return Err(SessionError::Format(format!(
                "{} was recorded as MCAP only (--record-format mcap): open {} in Foxglove; replay and plot read sessions recorded with --record-format folder or folder+mcap",
                dir.display(),
                dir.join(super::SESSION_MCAP).display()
            )));
        }
        let mut notes = Vec::new();
        if manifest.end.is_none() {
            notes.push(
                "the session has no end in its manifest: the run was cut short (killed or crashed); it reads up to its last written second".into(),
            );
        }
        let mut s = Session {
            dir: dir.to_path_buf(),
            states: lines(dir, "state.jsonl", &mut notes),
            statuses: lines(dir, "status.jsonl", &mut notes),
            commands: lines(dir, "commands.jsonl", &mut notes),
            log: lines(dir, "log.jsonl", &mut notes),
            events: lines(dir, "events.jsonl", &mut notes),
            frames: lines(dir, "frames.jsonl", &mut notes),
            scripts: lines(dir, "scripts.jsonl", &mut notes),
            manifest,
            notes,
        };
        let n = s.manifest.joints.len();
        let before = s.states.len();
        s.states
            .retain(|r| r.q.len() == n && r.q.iter().all(|v| v.is_finite()) && r.t.is_finite());
        if s.states.len() < before {
            s.notes.push(format!(
                "state.jsonl: {} line(s) without {n} finite joint angles skipped",
                before - s.states.len()
            ));
        }
        by_time(&mut s.states, |r| r.t);
        by_time(&mut s.statuses, |r| r.t);
        by_time(&mut s.commands, |r| r.t);
        by_time(&mut s.log, |r| r.t);
        by_time(&mut s.events, |r| r.t);
        by_time(&mut s.frames, |r| r.t);
        Ok(s)
    }

    /// The last station time any stream reached (s).
    pub fn end_time(&self) -> f64 {
        let last = [
            self.states.last().map(|r| r.t),
            self.statuses.last().map(|r| r.t),
            self.log.last().map(|r| r.t),
            self.events.last().map(|r| r.t),
            self.manifest.end.as_ref().map(|e| e.t),
        ];
        last.into_iter()
            .flatten()
            .filter(|t| t.is_finite())
            .fold(0.0, f64::max)
    }

    /// The robot as the run loaded it (the session's copy of its config).
    pub fn robot(&self) -> Result<crate::kin::RobotModel, SessionError> {
        // The session's own copy: a manifest naming a file elsewhere is not followed.
        let file = crate::fsutil::inside(&self.dir, Path::new(&self.manifest.robot_file))
            .map_err(|e| SessionError::Format(format!("the manifest's robot_file: {e}")))?;
        crate::fsutil::regular(&file).map_err(|e| SessionError::Format(e.to_string()))?;
        crate::kin::load::load_robot_file(&file).map_err(|e| SessionError::Format(e.to_string()))
    }

    /// The index of the last of `times` at or before `t`, if any.
    pub fn at<T>(v: &[T], t: f64, time: impl Fn(&T) -> f64) -> Option<usize> {
        let n = v.partition_point(|r| time(r) <= t);
        n.checked_sub(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn manifest(dir: &Path) {
        let m = Manifest {
            format: crate::session::FORMAT,
            started: "2026-12-20T00:00:00Z".into(),
            provenance: crate::provenance::Stamp::code(),
            command: vec![],
            script: "x.lua".into(),
            joints: vec![crate::session::JointInfo {
                name: "j".into(),
                min: -1.0,
                max: 1.0,
                speed: 1.0,
            }],
            tick: 0.01,
            record_fps: 2.0,
            robot_file: "config/arm/none.toml".into(),
            end: None,
            record_format: Default::default(),
        };
        std::fs::write(
            dir.join("manifest.json"),
            serde_json::to_string(&m).expect("json"),
        )
        .expect("write");
    }

    #[test]
    fn bad_lines_are_skipped_and_said() {
        let dir = tempfile::tempdir().expect("tmp");
        manifest(dir.path());
        std::fs::write(
            dir.path().join("state.jsonl"),
            concat!(
                r#"{"t":0.5,"q":[0.1],"gripper":"open","mode":"position","moving":false}"#,
                "\n",
                "not json\n",
                r#"{"t":0.2,"q":[0.1, 0.2],"gripper":"open","mode":"position","moving":false}"#,
                "\n",
                r#"{"t":0.1,"q":[0.3],"gripper":"open","mode":"position","moving":true}"#,
                "\n",
                r#"{"t":0.9,"q":[0."#
            ),
        )
        .expect("write");
        let s = Session::open(dir.path()).expect("open");
        // Sorted by time; the wrong joint count, the damaged and the torn lines left out.
        let t: Vec<f64> = s.states.iter().map(|r| r.t).collect();
        assert_eq!(t, [0.1, 0.5]);
        let notes = s.notes.join("\n");
        assert!(notes.contains("cut short"), "{notes}");
        assert!(notes.contains("1 line(s) that do not read"), "{notes}");
        assert!(notes.contains("without 1 finite joint angles"), "{notes}");
        assert!(
            notes.contains("log.jsonl"),
            "missing streams are said: {notes}"
        );
        assert_eq!(Session::at(&s.states, 0.3, |r| r.t), Some(0));
        assert_eq!(Session::at(&s.states, 0.05, |r| r.t), None);
        assert_eq!(Session::at(&s.states, f64::NAN, |r| r.t), None);
        assert!(s.robot().is_err());
    }

    #[test]
    fn a_session_reads_only_its_own_regular_files() {
        let dir = tempfile::tempdir().expect("tmp");
        manifest(dir.path());
        // A log that is a symlink out, a state stream that is a FIFO (it would block), and a
        // manifest naming a robot file elsewhere.
        std::os::unix::fs::symlink("/etc/passwd", dir.path().join("log.jsonl")).expect("link");
        let fifo =
            std::ffi::CString::new(dir.path().join("state.jsonl").to_string_lossy().as_bytes())
                .expect("path");
        // SAFETY: mkfifo on a path in our own temporary folder.
        assert_eq!(unsafe { libc::mkfifo(fifo.as_ptr(), 0o600) }, 0);
        let text = std::fs::read_to_string(dir.path().join("manifest.json")).expect("read");
        std::fs::write(
            dir.path().join("manifest.json"),
            text.replace("config/arm/none.toml", "/etc/passwd"),
        )
        .expect("write");
        let s = Session::open(dir.path()).expect("open");
        let notes = s.notes.join("\n");
        assert!(notes.contains("log.jsonl: log.jsonl is outside"), "{notes}");
        assert!(
            notes.contains("state.jsonl") && notes.contains("not a regular file"),
            "{notes}"
        );
        assert!(s.log.is_empty() && s.states.is_empty());
        let e = s.robot().err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("robot_file") && e.contains("outside"), "{e}");
    }

    #[test]
    fn not_a_session_is_an_error_that_says_how_to_make_one() {
        let dir = tempfile::tempdir().expect("tmp");
        let e = Session::open(dir.path()).expect_err("no manifest");
        assert!(
            e.to_string().contains("is not a session") && e.to_string().contains("--record"),
            "{e}"
        );
        std::fs::write(dir.path().join("manifest.json"), "{\"format\": 99}").expect("write");
        assert!(Session::open(dir.path()).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Any bytes in any stream: the session opens or says why, never a panic, and the
        /// timeline draws it at any time.
        #[test]
        fn hostile_streams_never_panic(
            state in proptest::collection::vec(any::<u8>(), 0..400),
            log in proptest::collection::vec(any::<u8>(), 0..400),
            events in ".{0,300}",
            t in proptest::num::f64::ANY,
        ) {
            let dir = tempfile::tempdir().expect("tmp");
            manifest(dir.path());
            std::fs::write(dir.path().join("state.jsonl"), &state).expect("write");
            std::fs::write(dir.path().join("log.jsonl"), &log).expect("write");
            std::fs::write(dir.path().join("events.jsonl"), &events).expect("write");
            if let Ok(s) = Session::open(dir.path()) {
                let _ = s.end_time();
                let mut tl = crate::session::timeline::Timeline::new(s);
                let snap = tl.snapshot_at(t);
                prop_assert_eq!(snap.joints.len(), 1);
                let _ = tl.next_event(t);
                let _ = tl.previous_event(t);
            }
        }
    }
}

//! What changed at the station since the last tick, as the session's records: the arm's state
//! (when it changed, or once a second), the task's status (when it changed), new log lines,
//! the commands the safety layer was given, and the events they make (grasp, release, fault,
//! start, pause, …). One observer a run feeds both the session recorder and the live
//! Foxglove view, so each command and log line is taken from the station once.

use super::{CommandRec, EventRec, StateRec, StatusRec};
use crate::arm::Arm;
use crate::runtime::log_book::{Level, LogLine};
use crate::runtime::station::Station;

/// A state line is made at least this often (station s) even when nothing changed.
const HEARTBEAT_S: f64 = 1.0;

/// One thing that happened at the station.
#[derive(Clone, Debug, PartialEq)]
pub enum Record {
    /// The arm's state.
    State(StateRec),
    /// The task's and dashboard's state.
    Status(StatusRec),
    /// A command and what the safety layer made of it.
    Command(CommandRec),
    /// A log line.
    Log(LogLine),
    /// An event replay seeks to.
    Event(EventRec),
}

/// An event record.
pub fn event(t: f64, kind: &str, text: impl Into<String>) -> Record {
    Record::Event(EventRec {
        t,
        kind: kind.to_string(),
        text: text.into(),
    })
}

/// Follows the station tick by tick (see the module).
#[derive(Debug, Default)]
pub struct Observer {
    last_state: Option<StateRec>,
    last_status: Option<StatusRec>,
    log_seen: u64,
}

impl Observer {
    /// An observer that has seen nothing yet (the first tick gives the whole state).
    pub fn new() -> Observer {
        Observer::default()
    }

    /// Station time of the last state seen (s; 0 before any).
    pub fn last_t(&self) -> f64 {
        self.last_state.as_ref().map_or(0.0, |s| s.t)
    }

    /// What changed at `s` since the last call, with the task's `status` now.
    pub fn tick(&mut self, s: &mut Station, status: StatusRec) -> Vec<Record> {
        let mut out = Vec::new();
        self.state(s, &mut out);
        self.status(status, &mut out);
        self.log(s, &mut out);
        let t = s.now();
        for c in s.arm_mut().take_commands() {
            out.push(Record::Command(CommandRec { t, command: c }));
        }
        out
    }

    /// A tick nobody takes records of (no recording, no client of the view): nothing is
    /// built; the arm's commands are drained and the log marked read, and the next tick that
    /// is watched gives the whole state again.
    pub fn pass(&mut self, s: &mut Station) {
        let _ = s.arm_mut().take_commands();
        self.log_seen = s.log_book().lines_since(self.log_seen).1;
        self.last_state = None;
        self.last_status = None;
    }

    fn state(&mut self, s: &Station, out: &mut Vec<Record>) {
        let t = s.now();
        let state = s.arm().state();
        let rec = StateRec {
            t,
            q: state.joints.as_slice().to_vec(),
            gripper: format!("{:?}", state.gripper).to_lowercase(),
            mode: format!("{:?}", state.mode).to_lowercase(),
            moving: state.moving,
            fault: state.fault.clone(),
            vendor: state.vendor_pose,
        };
        let prev = self.last_state.take();
        if let Some(p) = &prev {
            if p.gripper != rec.gripper {
                match rec.gripper.as_str() {
                    "closed" => out.push(event(t, "grasp", "the gripper closed")),
                    "open" => out.push(event(t, "release", "the gripper opened")),
                    _ => {}
                }
            }
            if p.fault != rec.fault {
                out.push(match &rec.fault {
                    Some(f) => event(t, "fault", f.clone()),
                    None => event(t, "fault_cleared", "the arm's fault is over"),
                });
            }
        } else if let Some(f) = &rec.fault {
            out.push(event(t, "fault", f.clone()));
        }
        let changed = match &prev {
            None => true,
            Some(p) => !p.same_as(&rec) || t - p.t >= HEARTBEAT_S,
        };
        if changed {
            out.push(Record::State(rec.clone()));
            self.last_state = Some(rec);
        } else {
            self.last_state = prev;
        }
    }

    fn status(&mut self, rec: StatusRec, out: &mut Vec<Record>) {
        if self.last_status.is_none() && rec.status == "running" {
            out.push(event(
                rec.t,
                "start",
                format!("task started (version {})", rec.generation),
            ));
        }
        if let Some(p) = &self.last_status {
            if p.same_as(&rec) {
                return;
            }
            if p.status != rec.status {
                let detail = rec.detail.clone().unwrap_or_default();
                let (kind, text) = match rec.status.as_str() {
                    "running" if p.status == "paused" => ("resume", "task resumed".to_string()),
                    "running" => (
                        "start",
                        format!("task started (version {})", rec.generation),
                    ),
                    "paused" => ("pause", "task paused".to_string()),
                    "finished" => ("finish", "task finished".to_string()),
                    "failed" => ("fail", format!("task failed: {detail}")),
                    "stopped" => ("stop", format!("task stopped: {detail}")),
                    _ => ("status", rec.status.clone()),
                };
                out.push(event(rec.t, kind, text));
            }
        }
        out.push(Record::Status(rec.clone()));
        self.last_status = Some(rec);
    }

    fn log(&mut self, s: &Station, out: &mut Vec<Record>) {
        let t = s.now();
        let (lines, seen) = s.log_book().lines_since(self.log_seen);
        let lines: Vec<LogLine> = lines.cloned().collect();
        // More lines in one tick than the station keeps: say how many were lost.
        let lost = (seen - self.log_seen).saturating_sub(lines.len() as u64);
        self.log_seen = seen;
        if lost > 0 {
            out.push(Record::Log(LogLine {
                t,
                level: Level::Warn,
                source: "session".into(),
                text: format!(
                    "{lost} log lines in one tick were not recorded (the station keeps the last {})",
                    crate::runtime::log_book::LOG_KEEP
                ),
            }));
        }
        for l in lines {
            if l.level == Level::Error {
                out.push(event(l.t, "error", l.text.clone()));
            }
            out.push(Record::Log(l));
        }
    }
}

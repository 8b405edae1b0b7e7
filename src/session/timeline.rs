//! A session as the dashboard sees it: the [`Snapshot`] at any station time, the events to seek
//! to, and a player clock (play/pause, ×0.5–×8, seek). Nothing here reaches an arm: replay
//! draws what was recorded.

use super::reader::Session;
use super::{EventRec, StateRec, StatusRec};
use crate::kin::{EndPoint, FkMethod, Pose, RobotModel};
use crate::runtime::snapshot::{JointView, Preview, SNAPSHOT_LOG_LINES, Snapshot};
use std::time::Instant;

/// Replay speeds (station seconds per real second).
pub const SPEEDS: [f64; 5] = [0.5, 1.0, 2.0, 4.0, 8.0];
/// How far the arrow keys seek (s).
pub const SEEK_S: f64 = 5.0;
/// The events replay seeks to with `n` / `N`.
pub const SEEK_KINDS: [&str; 7] = ["reload", "error", "estop", "fault", "grasp", "fail", "stop"];

/// A session ready to be shown.
pub struct Timeline {
    /// The session.
    pub session: Session,
    model: Option<RobotModel>,
    /// The frame whose thumbnail is cached, and the thumbnail.
    preview: Option<(usize, Option<Preview>)>,
}

impl Timeline {
    /// Wraps a session; the robot comes from the session's copy of its config (without it the
    /// pose is not shown, and a note says why).
    pub fn new(mut session: Session) -> Timeline {
        let model = match session.robot() {
            Ok(m) => Some(m),
            Err(e) => {
                session
                    .notes
                    .push(format!("the session's robot config does not load: {e}"));
                None
            }
        };
        Timeline {
            session,
            model,
            preview: None,
        }
    }

    /// The session's length (s of station time).
    pub fn duration(&self) -> f64 {
        self.session.end_time()
    }

    /// The arm's recorded state at `t` (the last line at or before it).
    pub fn state_at(&self, t: f64) -> Option<&StateRec> {
        Session::at(&self.session.states, t, |r| r.t).map(|i| &self.session.states[i])
    }

    fn status_at(&self, t: f64) -> Option<&StatusRec> {
        Session::at(&self.session.statuses, t, |r| r.t).map(|i| &self.session.statuses[i])
    }

    /// The first event worth seeking to after `t`.
    pub fn next_event(&self, t: f64) -> Option<&EventRec> {
        self.session
            .events
            .iter()
            .find(|e| e.t > t + 1e-6 && SEEK_KINDS.contains(&e.kind.as_str()))
    }

    /// The last event worth seeking to before `t` (a little before: pressing it twice goes
    /// back two).
    pub fn previous_event(&self, t: f64) -> Option<&EventRec> {
        self.session
            .events
            .iter()
            .rev()
            .find(|e| e.t < t - 0.05 && SEEK_KINDS.contains(&e.kind.as_str()))
    }

    fn preview_at(&mut self, t: f64) -> Option<Preview> {
        let i = Session::at(&self.session.frames, t, |r| r.t)?;
        if let Some((j, p)) = &self.preview
            && *j == i
        {
            return p.clone();
        }
        // A frame named in the session's frames.jsonl, read only from inside the session.
        let p = crate::fsutil::inside(
            &self.session.dir,
            std::path::Path::new(&self.session.frames[i].rgb),
        )
        .ok()
        .and_then(|path| crate::camera::replay::read_rgb_png(&path).ok())
        .map(|(w, h, rgb)| Preview::of(&rgb, w, h));
        self.preview = Some((i, p.clone()));
        p
    }

    /// What the dashboard showed at station time `t`.
    pub fn snapshot_at(&mut self, t: f64) -> Snapshot {
        let m = &self.session.manifest;
        let state = self.state_at(t).cloned();
        let status = self.status_at(t).cloned().unwrap_or_default();
        let q: Vec<f64> = state
            .as_ref()
            .map(|s| s.q.clone())
            .unwrap_or_else(|| vec![0.0; m.joints.len()]);
        let joints = m
            .joints
            .iter()
            .zip(&q)
            .map(|(j, &q)| JointView {
                name: j.name.clone(),
                q,
                min: j.min,
                max: j.max,
            })
            .collect();
        let pose = self
            .model
            .as_ref()
            .and_then(|model| model.fk(FkMethod::Pox, &q, EndPoint::Tool).ok())
            .map(|f| f.pose().to_array())
            .unwrap_or([f64::NAN; 6]);
        let vendor_pose = match (&self.model, state.as_ref().and_then(|s| s.vendor)) {
            (Some(model), Some(v)) => Some(
                Pose::from_array(v)
                    .to_frame()
                    .mul(model.tool())
                    .pose()
                    .to_array(),
            ),
            _ => None,
        };
        let end = self.session.log.partition_point(|l| l.t <= t);
        let log = self.session.log[end.saturating_sub(SNAPSHOT_LOG_LINES)..end].to_vec();
        let preview = self.preview_at(t);
        let m = &self.session.manifest;
        Snapshot {
            t,
            backend: format!("replay of {}", m.provenance.arm),
            robot: m.provenance.robot.clone(),
            mode: state.as_ref().map_or("—".into(), |s| s.mode.clone()),
            moving: state.as_ref().is_some_and(|s| s.moving),
            fault: state.as_ref().and_then(|s| s.fault.clone()),
            stop_alarm: None,
            below_board_to: None,
            gripper: state.as_ref().map_or("—".into(), |s| s.gripper.clone()),
            speed: status.speed,
            joints,
            pose,
            vendor_pose,
            compensated_pose: None,
            script: m.script.clone(),
            status: if status.status.is_empty() {
                "loaded".into()
            } else {
                status.status.clone()
            },
            status_detail: status.detail.clone(),
            generation: status.generation,
            last_error: status.last_error.clone(),
            changed_on_disk: status.changed_on_disk,
            script_keys: status.keys.clone(),
            script_values: status.values.clone(),
            camera: status.camera.clone(),
            blocks: status.blocks.clone(),
            preview,
            log,
            station: String::new(),
            grid_mm: 0.0,
        }
    }
}

/// The replay clock.
#[derive(Clone, Debug)]
pub struct Player {
    /// Station time shown (s).
    pub t: f64,
    /// Index into [`SPEEDS`].
    pub speed: usize,
    /// Playing (else paused).
    pub playing: bool,
    /// The session's end (s).
    pub end: f64,
    last: Instant,
}

impl Player {
    /// At the start, playing at ×1.
    pub fn new(end: f64) -> Player {
        Player {
            t: 0.0,
            speed: 1,
            playing: true,
            end,
            last: Instant::now(),
        }
    }

    /// Station seconds per real second.
    pub fn rate(&self) -> f64 {
        SPEEDS[self.speed.min(SPEEDS.len() - 1)]
    }

    /// Moves the clock on by the real time since the last call (when playing); stops at the end.
    pub fn advance(&mut self) {
        let now = Instant::now();
        let dt = now.duration_since(self.last).as_secs_f64();
        self.last = now;
        if self.playing {
            self.t = (self.t + dt * self.rate()).min(self.end);
            if self.t >= self.end {
                self.playing = false;
            }
        }
    }

    /// Play or pause (at the end, play starts again from the beginning).
    pub fn toggle(&mut self) {
        if !self.playing && self.t >= self.end {
            self.t = 0.0;
        }
        self.playing = !self.playing;
        self.last = Instant::now();
    }

    /// Faster (up to ×8).
    pub fn faster(&mut self) {
        self.speed = (self.speed + 1).min(SPEEDS.len() - 1);
    }

    /// Slower (down to ×0.5).
    pub fn slower(&mut self) {
        self.speed = self.speed.saturating_sub(1);
    }

    /// Jumps to `t`, within the session.
    pub fn seek_to(&mut self, t: f64) {
        self.t = t.clamp(0.0, self.end);
    }

    /// The line above the dashboard's help.
    pub fn line(&self) -> String {
        format!(
            "REPLAY {} ×{} {:.1}/{:.1} s · p play/pause · ←/→ {SEEK_S:.0} s · n/N next/previous event · +/- speed · q quit",
            if self.playing { "▶" } else { "⏸" },
            self.rate(),
            self.t,
            self.end
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_player_runs_pauses_and_clamps() {
        let mut p = Player::new(10.0);
        p.seek_to(-3.0);
        assert_eq!(p.t, 0.0);
        p.seek_to(99.0);
        assert_eq!(p.t, 10.0);
        for _ in 0..9 {
            p.faster();
        }
        assert_eq!(p.rate(), 8.0);
        for _ in 0..9 {
            p.slower();
        }
        assert_eq!(p.rate(), 0.5);
        // At the end it has stopped; play starts over.
        p.advance();
        assert!(!p.playing);
        p.toggle();
        assert!(p.playing && p.t == 0.0);
    }
}

//! The runtime's session recording: a recorder attached to the loop, fed each tick with what
//! changed (status, arm state, log lines, script files) and finished when the run ends.

use super::*;

impl Runtime {
    /// Records the rest of the run into `recorder`'s session: every tick from now on, the
    /// script files (now, and each version on reload) and the frames at its rate.
    pub fn record(&mut self, mut recorder: crate::session::recorder::Recorder) {
        let files = self.script_files();
        let mut s = lock(&self.station);
        s.arm_mut().keep_commands(true);
        if let Some(v) = s.vision() {
            // The stream's clock is the real one; the recording's rate is in station time.
            let per_real_s = match self.opts.pace {
                Pace::Real(speed) => recorder.fps() * speed,
                Pace::Max => recorder.fps(),
            };
            v.worker().keep_frames(per_real_s);
        }
        recorder.scripts(s.now(), self.generation, &files);
        s.log(
            Level::Info,
            "runtime",
            format!("recording this session into {}", recorder.dir().display()),
        );
        drop(s);
        self.recorder = Some(recorder);
    }

    /// Ends the recording (its manifest gets the end and the task's status); the folder.
    pub fn finish_recording(&mut self) -> Option<PathBuf> {
        let mut r = self.recorder.take()?;
        self.record_tick();
        let t = self.now();
        let status = match self.status.parts() {
            (name, Some(detail)) => format!("{name}: {detail}"),
            (name, None) => name.to_string(),
        };
        r.finish(t, &status);
        Some(r.dir().to_path_buf())
    }

    /// What the dashboard shows of the task, for the session's `status.jsonl`.
    pub(super) fn status_rec(&self, s: &Station) -> crate::session::StatusRec {
        let (status, detail) = self.status.parts();
        crate::session::StatusRec {
            t: s.now(),
            status: status.into(),
            detail,
            generation: self.generation,
            last_error: self.last_error.clone(),
            changed_on_disk: self.changed_on_disk,
            speed: s.motion().speed,
            keys: s.panel().keys().to_vec(),
            values: s.panel().value_pairs(),
            blocks: snapshot::block_views(s),
            // The measured frame rate to a whole frame a second: its jitter is no change.
            camera: snapshot::camera_view(s).map(|mut c| {
                c.fps = c.fps.round();
                c
            }),
        }
    }

    /// Hands the tick just made to the recorder (once per tick).
    pub(super) fn record_tick(&mut self) {
        if self.recorder.is_none() || self.recorded_tick == self.ticks {
            return;
        }
        self.recorded_tick = self.ticks;
        let station = self.station.clone();
        let mut s = lock(&station);
        let status = self.status_rec(&s);
        if let Some(r) = self.recorder.as_mut() {
            r.tick(&mut s, status);
            for f in r.take_failures() {
                s.log(Level::Warn, "session", f);
            }
        }
    }
}

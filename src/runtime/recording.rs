//! What the runtime hands on each tick: one observer of the station whose records go to the
//! session being recorded (`--record`) and to the live Foxglove view (`--foxglove`); events
//! the runtime notes itself (reloads, e-stops, stops, signals) go to both too.

use super::*;
use crate::session::live::LiveView;
use crate::session::observe::{Observer, Record};
use crate::session::recorder::Recorder;

/// The runtime's feeds.
#[derive(Default)]
pub(super) struct Feeds {
    observer: Observer,
    recorder: Option<Recorder>,
    live: Option<LiveView>,
    /// The last tick handed on.
    seen_tick: Option<u64>,
}

impl Feeds {
    /// Something is fed.
    fn any(&self) -> bool {
        self.recorder.is_some() || self.live.is_some()
    }

    /// Someone takes the records: a recording, or a client of the view. (Without, a tick of
    /// the view costs a client count.)
    fn watched(&self) -> bool {
        self.recorder.is_some() || self.live.as_ref().is_some_and(|l| l.clients() > 0)
    }

    /// Hands `records` to the recorder and the view.
    fn send(&mut self, records: &[Record], s: &mut Station) {
        if let Some(r) = self.recorder.as_mut() {
            r.write(records);
            r.frame(s);
            for f in r.take_failures() {
                s.log(Level::Warn, "session", f);
            }
        }
        if let Some(l) = self.live.as_mut() {
            l.tick(records, s);
        }
    }
}

impl Runtime {
    /// Records the rest of the run into `recorder`'s session: every tick from now on, the
    /// script files (now, and each version on reload) and the frames at its rate.
    pub fn record(&mut self, mut recorder: Recorder) {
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
        self.feeds.recorder = Some(recorder);
    }

    /// Serves the station live to Foxglove on `addr` from now on; where it serves.
    pub fn serve_foxglove(
        &mut self,
        addr: std::net::SocketAddr,
    ) -> Result<std::net::SocketAddr, crate::session::live::LiveError> {
        let mut s = lock(&self.station);
        let view = LiveView::start(addr, &s)?;
        let at = view.addr();
        s.arm_mut().keep_commands(true);
        s.log(
            Level::Info,
            "runtime",
            format!("Foxglove view on ws://{at} (open it in the Foxglove app)"),
        );
        drop(s);
        self.feeds.live = Some(view);
        Ok(at)
    }

    /// Clients of the live view now (0 without one).
    pub fn foxglove_clients(&self) -> usize {
        self.feeds.live.as_ref().map_or(0, LiveView::clients)
    }

    /// Notes an event at station time `t` in the session and the live view.
    pub(super) fn note_event(&mut self, t: f64, kind: &str, text: impl Into<String>) {
        if !self.feeds.watched() {
            return;
        }
        let record = crate::session::observe::event(t, kind, text);
        let station = self.station.clone();
        let mut s = lock(&station);
        self.feeds.send(std::slice::from_ref(&record), &mut s);
    }

    /// Saves the script files' versions not saved yet into the session (version `generation`).
    pub(super) fn save_scripts(&mut self) {
        if self.feeds.recorder.is_none() {
            return;
        }
        let files = self.script_files();
        let now = self.now();
        if let Some(r) = self.feeds.recorder.as_mut() {
            r.scripts(now, self.generation, &files);
        }
    }

    /// The first write of the session that failed, if one did.
    pub(super) fn session_failure(&mut self) -> Option<String> {
        self.feeds.recorder.as_mut().and_then(Recorder::failure)
    }

    /// Ends the recording (its manifest gets the end and the task's status) and the live view;
    /// the session's folder.
    pub fn finish_recording(&mut self) -> Option<PathBuf> {
        self.record_tick();
        self.feeds.live = None;
        let mut r = self.feeds.recorder.take()?;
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

    /// Hands the tick just made to the recorder and the view (once per tick).
    pub(super) fn record_tick(&mut self) {
        if !self.feeds.any() || self.feeds.seen_tick == Some(self.ticks) {
            return;
        }
        self.feeds.seen_tick = Some(self.ticks);
        let station = self.station.clone();
        let mut s = lock(&station);
        if !self.feeds.watched() {
            self.feeds.observer.pass(&mut s);
            if let Some(l) = self.feeds.live.as_mut() {
                l.idle(&s);
            }
            return;
        }
        let status = self.status_rec(&s);
        let records = self.feeds.observer.tick(&mut s, status);
        self.feeds.send(&records, &mut s);
    }
}

//! Sessions as MCAP, the log format of the Foxglove app and of ROS 2 bags, on the channels of
//! [`super::fox`], each message stamped with the session's wall time (its start plus station
//! time):
//! - `armlab export SESSION --mcap FILE` converts a recorded session folder (its colour frames
//!   as the PNGs recorded; the depth frames are not exported);
//! - [`McapSink`] writes `session.mcap` as a run is recorded (`--record-format folder+mcap`),
//!   its chunks closed every second so that a run cut by `kill -9` reads up to its last second.
//!
//! An export is written beside its name and renamed into place when whole.

use super::SessionError;
use super::fox::{Channels, Clock, topic};
use super::observe::Record;
use super::reader::Session;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;

/// The most arm pictures (`/arm/scene`) a second of the session.
const SCENE_HZ: f64 = 30.0;

/// What an export wrote: messages per channel, in the order written.
#[derive(Debug, Default, PartialEq)]
pub struct Exported {
    /// (topic, messages).
    pub counts: Vec<(&'static str, usize)>,
}

impl Exported {
    fn add(&mut self, topic: &'static str, n: usize) {
        self.counts.push((topic, n));
    }
}

/// Decides when the arm is drawn: at most [`SCENE_HZ`] a second of station time, and whenever
/// the gripper changes (a picture a tick would make the file ten times larger).
#[derive(Default)]
struct Drawing {
    last: Option<(f64, String)>,
}

impl Drawing {
    fn due(&mut self, s: &super::StateRec, force: bool) -> bool {
        let due = force
            || self
                .last
                .as_ref()
                .is_none_or(|(t, g)| s.t - t >= 1.0 / SCENE_HZ || *g != s.gripper);
        if due {
            self.last = Some((s.t, s.gripper.clone()));
        }
        due
    }
}

/// The session's clock, from its manifest's start.
fn clock_of(session: &Session) -> Clock {
    Clock {
        start: super::utc_seconds(&session.manifest.started).unwrap_or(0) as f64,
    }
}

/// Writes `session` to `out` as MCAP (see the module's channels).
pub fn export(session: &Session, out: &Path) -> Result<Exported, SessionError> {
    let model = Arc::new(session.robot()?);
    let part = out.with_extension("mcap.part");
    let mut sink = McapSink::create(&part, model, clock_of(session))?;
    let (ch, drawing) = (&mut sink.ch, &mut sink.drawing);
    let mut n = Exported::default();
    let mut drawn = 0;
    for (i, s) in session.states.iter().enumerate() {
        let draw = drawing.due(s, i + 1 == session.states.len());
        drawn += usize::from(draw);
        ch.state(s, draw);
    }
    n.add(topic::JOINTS, session.states.len());
    n.add(topic::TF, session.states.len());
    n.add(topic::ARM_SCENE, drawn);
    for st in &session.statuses {
        ch.status(st);
    }
    n.add(topic::BLOCKS, session.statuses.len());
    n.add(topic::TASK, session.statuses.len());
    for c in &session.commands {
        ch.command(c);
    }
    n.add(topic::COMMANDS, session.commands.len());
    for l in &session.log {
        ch.log(l);
    }
    n.add(topic::LOG, session.log.len());
    for e in &session.events {
        ch.event(e);
    }
    n.add(topic::EVENTS, session.events.len());
    for f in &session.frames {
        // The file the (hostile) index names must be a regular file inside the session.
        let path = crate::fsutil::inside(&session.dir, Path::new(&f.rgb))
            .map_err(|e| SessionError::Format(format!("frames.jsonl: {e}")))?;
        crate::fsutil::regular(&path).map_err(|e| SessionError::Format(e.to_string()))?;
        let png = std::fs::read(&path).map_err(|e| SessionError::file(&path, e))?;
        ch.color(f.t, "png", png);
    }
    n.add(topic::COLOR, session.frames.len());
    sink.close().map_err(|e| SessionError::file(&part, e))?;
    std::fs::rename(&part, out).map_err(|e| SessionError::file(out, e))?;
    Ok(n)
}

/// An MCAP file written as a run is recorded: the session's records on [`super::fox`]'s
/// channels, chunks closed by [`McapSink::flush`].
pub struct McapSink {
    ch: Channels,
    drawing: Drawing,
    writer: Option<foxglove::McapWriterHandle<BufWriter<std::fs::File>>>,
    /// The file again, to make what was flushed durable (the writer owns its own handle).
    durable: std::fs::File,
}

impl McapSink {
    /// Starts `path` (made new) for `model`'s arm, stamped by `clock`.
    pub fn create(
        path: &Path,
        model: Arc<crate::kin::RobotModel>,
        clock: Clock,
    ) -> Result<McapSink, SessionError> {
        let ctx = foxglove::Context::new();
        let writer = foxglove::McapWriter::new()
            .context(&ctx)
            .create_new_buffered_file(path)
            .map_err(|e| SessionError::file(path, e))?;
        let ch = Channels::new(&ctx, model, clock).map_err(|e| SessionError::file(path, e))?;
        let durable = std::fs::File::open(path).map_err(|e| SessionError::file(path, e))?;
        Ok(McapSink {
            ch,
            drawing: Drawing::default(),
            writer: Some(writer),
            durable,
        })
    }

    /// One record.
    pub fn write(&mut self, r: &Record) {
        let draw = match r {
            Record::State(s) => self.drawing.due(s, false),
            _ => false,
        };
        self.ch.record(r, draw);
    }

    /// A recorded colour frame (PNG) at station time `t`.
    pub fn color(&self, t: f64, png: Vec<u8>) {
        self.ch.color(t, "png", png);
    }

    /// Ends the chunk under way and makes it durable, so that a reader gets everything so far
    /// even from a file whose writer was killed.
    pub fn flush(&self) -> std::io::Result<()> {
        match &self.writer {
            Some(w) => {
                w.flush().map_err(std::io::Error::other)?;
                self.durable.sync_data()
            }
            None => Ok(()),
        }
    }

    /// Writes the summary and closes the file, made durable.
    pub fn close(&mut self) -> std::io::Result<()> {
        let Some(w) = self.writer.take() else {
            return Ok(());
        };
        let mut f = w.close().map_err(std::io::Error::other)?;
        f.flush()?;
        f.get_ref().sync_data()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_arm_is_drawn_at_most_thirty_times_a_second_and_when_the_gripper_changes() {
        let state = |t: f64, g: &str| super::super::StateRec {
            t,
            q: vec![0.0; 6],
            gripper: g.into(),
            mode: "position".into(),
            moving: true,
            fault: None,
            vendor: None,
        };
        let mut d = Drawing::default();
        let drawn: Vec<bool> = [
            (0.0, "open"),
            (0.01, "open"),
            (0.02, "closed"),
            (0.03, "closed"),
            (0.06, "closed"),
        ]
        .iter()
        .map(|(t, g)| d.due(&state(*t, g), false))
        .collect();
        assert_eq!(drawn, [true, false, true, false, true]);
        assert!(d.due(&state(0.061, "closed"), true));
    }
}

//! `armlab export SESSION --mcap FILE`: a recorded session as MCAP, the log format of the
//! Foxglove app and of ROS 2 bags, in the Foxglove SDK's message schemas (protobuf), each
//! message stamped with the session's wall time (its start plus station time):
//! - `/joints` (`foxglove.JointStates`): every recorded arm state, rad;
//! - `/tf` (`foxglove.FrameTransforms`): `world → flange` and `world → tool` by our FK (PoX)
//!   of those joints, and `world → vendor_flange` where the controller reported its own FK;
//!   translations in metres, as Foxglove's 3-D panel reads them;
//! - `/scene` (`foxglove.SceneUpdate`): the arm's links and its gripper drawn at those joints
//!   (`arm_scene`), for the 3-D panel, at most 30 times a second;
//! - `/blocks` (`foxglove.SceneUpdate`): the blocks vision detected, each time the list changed;
//! - `/log` (`foxglove.Log`): the log, with its level and where each line came from;
//! - `/events` (`foxglove.Log`): reloads, e-stops, errors, faults and the rest of the events;
//! - `/camera/color` (`foxglove.CompressedImage`, PNG as recorded): the colour frames the
//!   session kept (the depth frames are not exported yet).
//!
//! The file is written beside its name and renamed into place when whole.

use super::SessionError;
use super::reader::Session;
use crate::kin::{EndPoint, FkMethod, Frame, Pose};
use crate::runtime::log_book::Level;
use foxglove::messages::{
    CompressedImage, FrameTransform, FrameTransforms, JointState, JointStates, Log, SceneUpdate,
    Timestamp, log::Level as FoxLevel,
};
use std::path::Path;

/// The most arm pictures (`/scene`) a second of the session.
const SCENE_HZ: f64 = 30.0;

/// What an export wrote: messages per channel.
#[derive(Debug, Default, PartialEq)]
pub struct Exported {
    /// `/joints` messages.
    pub joints: usize,
    /// `/tf` messages.
    pub transforms: usize,
    /// `/scene` messages.
    pub scenes: usize,
    /// `/blocks` messages.
    pub blocks: usize,
    /// `/log` messages.
    pub log: usize,
    /// `/events` messages.
    pub events: usize,
    /// `/camera/color` messages.
    pub images: usize,
}

/// The session's clock: its start (s since 1970, from the manifest) plus station time.
struct Clock {
    start: f64,
}

impl Clock {
    fn stamp(&self, t: f64) -> Timestamp {
        let total = (self.start + t.max(0.0)).max(0.0);
        let sec = total.floor();
        let nsec = ((total - sec) * 1e9).round().min(999_999_999.0);
        Timestamp::new(sec.min(u32::MAX as f64) as u32, nsec as u32)
    }
}

/// The export's channels, on one context.
struct Channels {
    joints: foxglove::Channel<JointStates>,
    tf: foxglove::Channel<FrameTransforms>,
    scene: foxglove::Channel<SceneUpdate>,
    blocks: foxglove::Channel<SceneUpdate>,
    log: foxglove::Channel<Log>,
    events: foxglove::Channel<Log>,
    color: foxglove::Channel<CompressedImage>,
}

/// Writes `session` to `out` as MCAP (see the module's channels).
pub fn export(session: &Session, out: &Path) -> Result<Exported, SessionError> {
    let model = session.robot()?;
    let clock = Clock {
        start: super::utc_seconds(&session.manifest.started).unwrap_or(0) as f64,
    };
    let part = out.with_extension("mcap.part");
    let ctx = foxglove::Context::new();
    let writer = foxglove::McapWriter::new()
        .context(&ctx)
        .create_new_buffered_file(&part)
        .map_err(|e| SessionError::file(&part, e))?;
    let ch = Channels {
        joints: ctx.channel_builder("/joints").build(),
        tf: ctx.channel_builder("/tf").build(),
        scene: ctx.channel_builder("/scene").build(),
        blocks: ctx.channel_builder("/blocks").build(),
        log: ctx.channel_builder("/log").build(),
        events: ctx.channel_builder("/events").build(),
        color: ctx.channel_builder("/camera/color").build(),
    };
    let mut n = Exported::default();
    arm(&ch, session, &model, &clock, &mut n);
    seen_blocks(&ch, session, &clock, &mut n);
    log_and_events(&ch, session, &clock, &mut n);
    frames(&ch, session, &clock, &mut n)?;
    writer.close().map_err(|e| SessionError::file(&part, e))?;
    std::fs::rename(&part, out).map_err(|e| SessionError::file(out, e))?;
    Ok(n)
}

/// `/joints`, `/tf` and `/scene` of every recorded state.
fn arm(
    ch: &Channels,
    session: &Session,
    model: &crate::kin::RobotModel,
    clock: &Clock,
    n: &mut Exported,
) {
    let names: Vec<&str> = session
        .manifest
        .joints
        .iter()
        .map(|j| j.name.as_str())
        .collect();
    let mut drawn: Option<(f64, String)> = None;
    for s in &session.states {
        let stamp = clock.stamp(s.t);
        let msg = JointStates {
            timestamp: Some(stamp),
            joints: s
                .q
                .iter()
                .enumerate()
                .map(|(i, q)| JointState {
                    name: names
                        .get(i)
                        .map_or_else(|| format!("joint{}", i + 1), |n| n.to_string()),
                    position: Some(*q),
                    ..JointState::default()
                })
                .collect(),
        };
        ch.joints.log_with_time(&msg, stamp);
        n.joints += 1;
        let mut transforms = Vec::new();
        for (child, end) in [("flange", EndPoint::Flange), ("tool", EndPoint::Tool)] {
            if let Ok(f) = model.fk(FkMethod::Pox, &s.q, end) {
                transforms.push(transform(stamp, child, &f));
            }
        }
        if let Some(v) = s.vendor {
            transforms.push(transform(
                stamp,
                "vendor_flange",
                &Pose::from_array(v).to_frame(),
            ));
        }
        ch.tf.log_with_time(&FrameTransforms { transforms }, stamp);
        n.transforms += 1;
        // The drawn arm at most SCENE_HZ times a second (and when the gripper changes, and
        // at the end): a picture a tick would make the file ten times larger.
        let last = std::ptr::eq(s, session.states.last().unwrap_or(s));
        let due = drawn.as_ref().is_none_or(|(t, g): &(f64, String)| {
            s.t - t >= 1.0 / SCENE_HZ || *g != s.gripper || last
        });
        if !due {
            continue;
        }
        drawn = Some((s.t, s.gripper.clone()));
        if let Some(arm) = super::arm_scene::arm_entity(model, &s.q, &s.gripper, stamp) {
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![arm],
            };
            ch.scene.log_with_time(&update, stamp);
            n.scenes += 1;
        }
    }
}

/// `/blocks`: the detected blocks each time the recorded list changed.
fn seen_blocks(ch: &Channels, session: &Session, clock: &Clock, n: &mut Exported) {
    let mut last: Option<&Vec<crate::runtime::snapshot::BlockView>> = None;
    for st in &session.statuses {
        if last.is_some_and(|l| *l == st.blocks) || (last.is_none() && st.blocks.is_empty()) {
            continue;
        }
        last = Some(&st.blocks);
        let stamp = clock.stamp(st.t);
        let update = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![super::arm_scene::blocks_entity(&st.blocks, stamp)],
        };
        ch.blocks.log_with_time(&update, stamp);
        n.blocks += 1;
    }
}

/// `/log` and `/events`.
fn log_and_events(ch: &Channels, session: &Session, clock: &Clock, n: &mut Exported) {
    for l in &session.log {
        let stamp = clock.stamp(l.t);
        let (file, line) = source_of(&l.source);
        let msg = Log {
            timestamp: Some(stamp),
            level: level(l.level) as i32,
            message: l.text.clone(),
            name: if line > 0 {
                "script".into()
            } else {
                l.source.clone()
            },
            file,
            line,
        };
        ch.log.log_with_time(&msg, stamp);
        n.log += 1;
    }
    for e in &session.events {
        let stamp = clock.stamp(e.t);
        let bad = matches!(e.kind.as_str(), "estop" | "error" | "fault");
        let msg = Log {
            timestamp: Some(stamp),
            level: if bad { FoxLevel::Error } else { FoxLevel::Info } as i32,
            message: e.text.clone(),
            name: e.kind.clone(),
            ..Log::default()
        };
        ch.events.log_with_time(&msg, stamp);
        n.events += 1;
    }
}

/// `/camera/color`: the recorded colour frames.
fn frames(
    ch: &Channels,
    session: &Session,
    clock: &Clock,
    n: &mut Exported,
) -> Result<(), SessionError> {
    for f in &session.frames {
        // The file the (hostile) index names must be a regular file inside the session.
        let path = crate::fsutil::inside(&session.dir, Path::new(&f.rgb))
            .map_err(|e| SessionError::Format(format!("frames.jsonl: {e}")))?;
        crate::fsutil::regular(&path).map_err(|e| SessionError::Format(e.to_string()))?;
        let png = std::fs::read(&path).map_err(|e| SessionError::file(&path, e))?;
        let stamp = clock.stamp(f.t);
        let msg = CompressedImage {
            timestamp: Some(stamp),
            frame_id: "camera".into(),
            data: png.into(),
            format: "png".into(),
        };
        ch.color.log_with_time(&msg, stamp);
        n.images += 1;
    }
    Ok(())
}

/// `parent world → child` for a frame in mm (the message in metres).
fn transform(stamp: Timestamp, child: &str, f: &Frame) -> FrameTransform {
    use super::arm_scene::{metres, quaternion};
    FrameTransform {
        timestamp: Some(stamp),
        parent_frame_id: "world".into(),
        child_frame_id: child.into(),
        translation: Some(metres(&f.p)),
        rotation: Some(quaternion(&nalgebra::UnitQuaternion::from_matrix(&f.r))),
    }
}

/// `scripts/x.lua:12` → (`scripts/x.lua`, 12); anything else → ("", 0).
fn source_of(source: &str) -> (String, u32) {
    match source.rsplit_once(':') {
        Some((file, line)) if file.ends_with(".lua") => {
            (file.to_string(), line.parse().unwrap_or(0))
        }
        _ => (String::new(), 0),
    }
}

fn level(l: Level) -> FoxLevel {
    match l {
        Level::Debug => FoxLevel::Debug,
        Level::Info => FoxLevel::Info,
        Level::Warn => FoxLevel::Warning,
        Level::Error => FoxLevel::Error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_sources_and_frames() {
        let c = Clock {
            start: 1_797_777_845.0,
        };
        let s = c.stamp(1.25);
        assert_eq!((s.sec(), s.nsec()), (1_797_777_846, 250_000_000));
        assert_eq!(
            source_of("scripts/tasks/a.lua:12"),
            ("scripts/tasks/a.lua".into(), 12)
        );
        assert_eq!(source_of("runtime"), (String::new(), 0));
        let f = Frame {
            r: nalgebra::Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0),
            p: nalgebra::Vector3::new(250.0, -100.0, 19.0),
        };
        let t = transform(s, "tool", &f);
        let v = t.translation.unwrap();
        assert!((v.x - 0.25).abs() < 1e-12 && (v.y + 0.1).abs() < 1e-12);
        let q = t.rotation.unwrap();
        // 90° about z.
        assert!((q.z.abs() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12 && q.x.abs() < 1e-12);
    }
}

//! The station's records on Foxglove channels: one conversion for the MCAP export, an MCAP
//! recording and the live view. Lengths in metres on the wire (Foxglove's 3-D panel reads
//! metres), angles in rad; each message stamped with the caller's wall time.
//!
//! Channels (schemas from the Foxglove SDK, protobuf; the `/…/state` ones JSON for plots):
//! - `/joints` (`foxglove.JointStates`): joint angles (rad) and speeds (rad/s, from the last
//!   state);
//! - `/arm/state` (JSON `armlab.ArmState`): the same with the joints' limits, the gripper, the
//!   mode, motion and fault, for the plot panel;
//! - `/tf` (`foxglove.FrameTransforms`): `world → base → link1 … → flange → tool` by the DH
//!   chain at the reported joints (the tool is `kin.fk`'s to floating-point noise), and
//!   `world → vendor_flange` where the controller reports its own FK;
//! - `/arm/scene` (`foxglove.SceneUpdate`): the arm's links and gripper drawn (`arm_scene`);
//! - `/vision/blocks` (`foxglove.SceneUpdate`): the blocks vision detected, with why one
//!   cannot be taken;
//! - `/task/state` (JSON `armlab.TaskState`): the task's status, version, speed, last error
//!   and the script's `dash.set` values (numbers as numbers);
//! - `/commands` (JSON `armlab.Command`): every motion command and what safety made of it
//!   (`passed`, the refusal);
//! - `/log` and `/events` (`foxglove.Log`);
//! - `/camera/color` (`foxglove.CompressedImage`).

use super::observe::Record;
use super::{CommandRec, EventRec, StateRec, StatusRec};
use crate::kin::{Frame, RobotModel};
use crate::runtime::log_book::{Level, LogLine};
use foxglove::messages::{
    CompressedImage, FrameTransform, FrameTransforms, JointState, JointStates, Log, SceneUpdate,
    Timestamp, log::Level as FoxLevel,
};
use foxglove::{Context, RawChannel, Schema};
use std::sync::Arc;

/// The channels' topics, as the layout file and the tests name them.
pub mod topic {
    /// Joint angles and speeds.
    pub const JOINTS: &str = "/joints";
    /// The arm's state with its limits (JSON).
    pub const ARM_STATE: &str = "/arm/state";
    /// The frames.
    pub const TF: &str = "/tf";
    /// The arm drawn.
    pub const ARM_SCENE: &str = "/arm/scene";
    /// Vision's blocks.
    pub const BLOCKS: &str = "/vision/blocks";
    /// The task (JSON).
    pub const TASK: &str = "/task/state";
    /// Commands and refusals (JSON).
    pub const COMMANDS: &str = "/commands";
    /// The log.
    pub const LOG: &str = "/log";
    /// Events.
    pub const EVENTS: &str = "/events";
    /// Colour frames.
    pub const COLOR: &str = "/camera/color";
}

/// A wall clock for the records' station time: `start` (s since 1970) plus station time.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    /// Wall time (s since 1970) of station time 0.
    pub start: f64,
}

impl Clock {
    /// The stamp of station time `t` (s).
    pub fn stamp(&self, t: f64) -> Timestamp {
        let total = (self.start + t.max(0.0)).max(0.0);
        let sec = total.floor();
        let nsec = ((total - sec) * 1e9).round().min(999_999_999.0);
        Timestamp::new(sec.min(u32::MAX as f64) as u32, nsec as u32)
    }
}

/// The channels on one context, and what the conversion remembers between records.
pub struct Channels {
    /// The context the channels and their sinks belong to: a server or writer holds it only
    /// weakly, so without this it would be gone with the function that made it, and a client
    /// that connects later would be told of no channel.
    _ctx: Arc<Context>,
    model: Arc<RobotModel>,
    names: Vec<String>,
    clock: Clock,
    joints: foxglove::Channel<JointStates>,
    arm_state: Arc<RawChannel>,
    tf: foxglove::Channel<FrameTransforms>,
    scene: foxglove::Channel<SceneUpdate>,
    blocks: foxglove::Channel<SceneUpdate>,
    task: Arc<RawChannel>,
    commands: Arc<RawChannel>,
    log: foxglove::Channel<Log>,
    events: foxglove::Channel<Log>,
    color: Arc<foxglove::Channel<CompressedImage>>,
    /// The last state converted (for the joints' speeds).
    last: Option<StateRec>,
}

/// A JSON channel with a JSON schema, so Foxglove's plot panel knows its fields.
fn json_channel(
    ctx: &Arc<Context>,
    topic: &str,
    name: &str,
    schema: &'static str,
) -> Result<Arc<RawChannel>, foxglove::FoxgloveError> {
    ctx.channel_builder(topic)
        .message_encoding("json")
        .schema(Schema::new(name, "jsonschema", schema.as_bytes()))
        .build_raw()
}

const ARM_STATE_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"number","description":"station time, s"},"q":{"type":"array","items":{"type":"number"},"description":"joint angles, rad"},"qd":{"type":"array","items":{"type":"number"},"description":"joint speeds, rad/s"},"lower":{"type":"array","items":{"type":"number"},"description":"lower joint limits, rad"},"upper":{"type":"array","items":{"type":"number"},"description":"upper joint limits, rad"},"speed_limit":{"type":"array","items":{"type":"number"},"description":"joint speed limits, rad/s"},"gripper":{"type":"string"},"mode":{"type":"string"},"moving":{"type":"boolean"},"fault":{"type":["string","null"]}}}"#;
const TASK_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"number","description":"station time, s"},"status":{"type":"string"},"detail":{"type":["string","null"]},"version":{"type":"integer"},"speed":{"type":"number","description":"motion speed, fraction of the limits"},"last_error":{"type":["string","null"]},"values":{"type":"object","description":"the script's dash.set values"}}}"#;
const COMMAND_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"number","description":"station time, s"},"command":{"type":"string"},"args":{},"passed":{"type":"boolean","description":"the safety layer let it through"},"error":{"type":["string","null"],"description":"why it was refused, or the driver's error"}}}"#;

impl Channels {
    /// The channels on `ctx` for `model`'s arm (its joints named `names`), stamped by `clock`.
    pub fn new(
        ctx: &Arc<Context>,
        model: Arc<RobotModel>,
        clock: Clock,
    ) -> Result<Channels, foxglove::FoxgloveError> {
        let names = model.joint_names().to_vec();
        Ok(Channels {
            _ctx: ctx.clone(),
            names,
            clock,
            joints: ctx.channel_builder(topic::JOINTS).build(),
            arm_state: json_channel(ctx, topic::ARM_STATE, "armlab.ArmState", ARM_STATE_SCHEMA)?,
            tf: ctx.channel_builder(topic::TF).build(),
            scene: ctx.channel_builder(topic::ARM_SCENE).build(),
            blocks: ctx.channel_builder(topic::BLOCKS).build(),
            task: json_channel(ctx, topic::TASK, "armlab.TaskState", TASK_SCHEMA)?,
            commands: json_channel(ctx, topic::COMMANDS, "armlab.Command", COMMAND_SCHEMA)?,
            log: ctx.channel_builder(topic::LOG).build(),
            events: ctx.channel_builder(topic::EVENTS).build(),
            color: Arc::new(ctx.channel_builder(topic::COLOR).build()),
            model,
            last: None,
        })
    }

    /// The clock the channels stamp with.
    pub fn clock(&self) -> Clock {
        self.clock
    }

    /// One record; the arm drawn too when `draw` (callers limit how often).
    pub fn record(&mut self, r: &Record, draw: bool) {
        match r {
            Record::State(s) => self.state(s, draw),
            Record::Status(s) => self.status(s),
            Record::Command(c) => self.command(c),
            Record::Log(l) => self.log(l),
            Record::Event(e) => self.event(e),
        }
    }

    /// `/joints`, `/arm/state`, `/tf`, and `/arm/scene` when `draw`.
    pub fn state(&mut self, s: &StateRec, draw: bool) {
        let stamp = self.clock.stamp(s.t);
        let qd: Vec<f64> = match &self.last {
            Some(p) if s.t > p.t && p.q.len() == s.q.len() => {
                s.q.iter()
                    .zip(&p.q)
                    .map(|(a, b)| (a - b) / (s.t - p.t))
                    .collect()
            }
            _ => vec![0.0; s.q.len()],
        };
        self.joints
            .log_with_time(&self.joint_states(s, &qd, stamp), stamp);
        if self.arm_state.has_sinks() {
            let limits = self.model.limits();
            let msg = serde_json::json!({
                "t": s.t, "q": s.q, "qd": qd,
                "lower": limits.iter().map(|l| l.min).collect::<Vec<_>>(),
                "upper": limits.iter().map(|l| l.max).collect::<Vec<_>>(),
                "speed_limit": limits.iter().map(|l| l.speed).collect::<Vec<_>>(),
                "gripper": s.gripper, "mode": s.mode, "moving": s.moving, "fault": s.fault,
            });
            log_json(&self.arm_state, &msg, stamp);
        }
        let mut transforms = chain(&self.model, &s.q, stamp);
        if let Some(v) = s.vendor {
            transforms.push(transform(
                stamp,
                "world",
                "vendor_flange",
                &crate::kin::Pose::from_array(v).to_frame(),
            ));
        }
        self.tf
            .log_with_time(&FrameTransforms { transforms }, stamp);
        if draw
            && self.scene.has_sinks()
            && let Some(arm) = super::arm_scene::arm_entity(&self.model, &s.q, &s.gripper, stamp)
        {
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![arm],
            };
            self.scene.log_with_time(&update, stamp);
        }
        self.last = Some(s.clone());
    }

    fn joint_states(&self, s: &StateRec, qd: &[f64], stamp: Timestamp) -> JointStates {
        JointStates {
            timestamp: Some(stamp),
            joints: s
                .q
                .iter()
                .zip(qd)
                .enumerate()
                .map(|(i, (q, v))| JointState {
                    name: self
                        .names
                        .get(i)
                        .map_or_else(|| format!("joint{}", i + 1), |n| n.to_string()),
                    position: Some(*q),
                    velocity: Some(*v),
                    ..JointState::default()
                })
                .collect(),
        }
    }

    /// `/task/state` and `/vision/blocks`.
    pub fn status(&mut self, st: &StatusRec) {
        let stamp = self.clock.stamp(st.t);
        if self.task.has_sinks() {
            let values: serde_json::Map<String, serde_json::Value> = st
                .values
                .iter()
                .map(|(k, v)| {
                    let v = match v.trim().parse::<f64>() {
                        Ok(x) if x.is_finite() => serde_json::json!(x),
                        _ => serde_json::json!(v),
                    };
                    (k.clone(), v)
                })
                .collect();
            let msg = serde_json::json!({
                "t": st.t, "status": st.status, "detail": st.detail, "version": st.generation,
                "speed": st.speed, "last_error": st.last_error, "values": values,
            });
            log_json(&self.task, &msg, stamp);
        }
        let update = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![super::arm_scene::blocks_entity(&st.blocks, stamp)],
        };
        self.blocks.log_with_time(&update, stamp);
    }

    /// `/commands`.
    pub fn command(&self, c: &CommandRec) {
        if self.commands.has_sinks() {
            let msg = serde_json::json!({
                "t": c.t, "command": c.command.command, "args": c.command.args,
                "passed": c.command.passed, "error": c.command.error,
            });
            log_json(&self.commands, &msg, self.clock.stamp(c.t));
        }
    }

    /// `/log`.
    pub fn log(&self, l: &LogLine) {
        let stamp = self.clock.stamp(l.t);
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
        self.log.log_with_time(&msg, stamp);
    }

    /// `/events`: e-stops, errors, faults and refusals at error level, the rest at info.
    pub fn event(&self, e: &EventRec) {
        let stamp = self.clock.stamp(e.t);
        let bad = matches!(e.kind.as_str(), "estop" | "error" | "fault" | "fail");
        let msg = Log {
            timestamp: Some(stamp),
            level: if bad { FoxLevel::Error } else { FoxLevel::Info } as i32,
            message: e.text.clone(),
            name: e.kind.clone(),
            ..Log::default()
        };
        self.events.log_with_time(&msg, stamp);
    }

    /// `/camera/color`: an encoded frame (`format` "png" or "jpeg") taken at station time `t`.
    pub fn color(&self, t: f64, format: &str, data: Vec<u8>) {
        let stamp = self.clock.stamp(t);
        let msg = CompressedImage {
            timestamp: Some(stamp),
            frame_id: "camera".into(),
            data: data.into(),
            format: format.into(),
        };
        self.color.log_with_time(&msg, stamp);
    }

    /// `/camera/color` itself, for an encoder on another thread.
    pub fn color_channel(&self) -> Arc<foxglove::Channel<CompressedImage>> {
        self.color.clone()
    }

    /// `/tf`: more transforms (the camera's pose, the tool the sag model expects).
    pub fn transforms(&self, transforms: Vec<FrameTransform>, stamp: Timestamp) {
        if !transforms.is_empty() {
            self.tf
                .log_with_time(&FrameTransforms { transforms }, stamp);
        }
    }
}

/// Logs `msg` as JSON on `ch` at `stamp`.
fn log_json(ch: &RawChannel, msg: &serde_json::Value, stamp: Timestamp) {
    let nanos = u64::from(stamp.sec()) * 1_000_000_000 + u64::from(stamp.nsec());
    ch.log_with_meta(
        msg.to_string().as_bytes(),
        foxglove::PartialMetadata::with_log_time(nanos),
    );
}

/// The kinematic tree at joints `q`: `world → base` (the arm's base is the world's origin),
/// `base → link1 → … → linkN` by the DH chain, `linkN → flange`, `flange → tool`.
pub fn chain(model: &RobotModel, q: &[f64], stamp: Timestamp) -> Vec<FrameTransform> {
    let dh = model.dh();
    if q.len() != dh.joints() {
        return Vec::new();
    }
    let mut out = Vec::with_capacity(q.len() + 3);
    out.push(transform(
        stamp,
        "world",
        "base",
        &Frame::translation(0.0, 0.0, 0.0),
    ));
    let mut parent = "base".to_string();
    for (i, qi) in q.iter().enumerate() {
        let child = format!("link{}", i + 1);
        out.push(transform(stamp, &parent, &child, &dh.link(i, *qi)));
        parent = child;
    }
    out.push(transform(stamp, &parent, "flange", dh.end()));
    out.push(transform(stamp, "flange", "tool", model.tool()));
    out
}

/// `parent → child` for a frame in mm (the message in metres).
pub fn transform(stamp: Timestamp, parent: &str, child: &str, f: &Frame) -> FrameTransform {
    use super::arm_scene::{metres, quaternion};
    FrameTransform {
        timestamp: Some(stamp),
        parent_frame_id: parent.into(),
        child_frame_id: child.into(),
        translation: Some(metres(&f.p)),
        rotation: Some(quaternion(&crate::kin::pose::quaternion_of(&f.r))),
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
        let t = transform(s, "world", "tool", &f);
        let v = t.translation.unwrap();
        assert!((v.x - 0.25).abs() < 1e-12 && (v.y + 0.1).abs() < 1e-12);
        let q = t.rotation.unwrap();
        // 90° about z.
        assert!((q.z.abs() - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12 && q.x.abs() < 1e-12);
    }

    /// The tree composed from world to tool is FK (PoX) to floating-point noise, on both arms.
    #[test]
    fn the_chain_composes_to_fk() {
        for robot in ["lite6", "rx200"] {
            let m = crate::kin::load::load_robot(robot).unwrap();
            let mut poses: Vec<Vec<f64>> =
                vec![(0..m.joints()).map(|i| 0.3 - 0.17 * i as f64).collect()];
            // Links turned half round (the Lite 6 clearing the camera's view): an iterative
            // quaternion fit put this tool 490 mm off.
            poses.push([0.0, -1.2, 0.4, 0.0, 1.5, 0.0][..m.joints()].to_vec());
            for q in &poses {
                composes_to_fk(robot, &m, q);
            }
        }
    }

    /// The chain at `q` composed is the tool of FK (1e-6 mm).
    fn composes_to_fk(robot: &str, m: &crate::kin::RobotModel, q: &[f64]) {
        let tf = chain(m, q, Timestamp::new(1, 0));
        assert_eq!(tf.len(), m.joints() + 3, "{robot}");
        let mut f = Frame::translation(0.0, 0.0, 0.0);
        for t in &tf {
            let p = t.translation.unwrap();
            let r = t.rotation.unwrap();
            let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                r.w, r.x, r.y, r.z,
            ));
            let step = Frame::new(
                *rot.to_rotation_matrix().matrix(),
                nalgebra::Vector3::new(p.x, p.y, p.z) * 1000.0,
            );
            f = f.mul(&step);
        }
        let fk = m
            .fk(crate::kin::FkMethod::Pox, q, crate::kin::EndPoint::Tool)
            .unwrap();
        let d = (f.p - fk.p).norm();
        assert!(
            d < 1e-6,
            "{robot} at {q:?}: the chain's tool is {d} mm from FK"
        );
        assert_eq!(tf.last().unwrap().child_frame_id, "tool");
    }
}

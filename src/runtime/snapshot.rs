//! A snapshot: everything the dashboard draws, taken from the runtime in one go. The dashboard
//! is a pure function of it, and attached clients receive it as one JSON line.

use super::log_book::LogLine;
use super::station::Station;
use crate::arm::Arm;
use crate::kin::{EndPoint, FkMethod};
use serde::{Deserialize, Serialize};

/// Log lines a snapshot carries.
pub const SNAPSHOT_LOG_LINES: usize = 200;

/// One joint's reading.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointView {
    /// Name.
    pub name: String,
    /// Angle (rad).
    pub q: f64,
    /// Lower limit (rad).
    pub min: f64,
    /// Upper limit (rad).
    pub max: f64,
}

/// The camera, once there is one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraView {
    /// Backend ("sim", "realsense", "replay").
    pub backend: String,
    /// Frames per second.
    pub fps: f64,
    /// Tag ids seen in the last frame.
    pub tags: Vec<u32>,
    /// Reprojection error of the calibration (px), if calibrated.
    pub reprojection_px: Option<f64>,
    /// Camera position in the world (mm), if calibrated.
    pub position: Option<[f64; 3]>,
}

pub use crate::camera::preview::{PREVIEW_WIDTH, Preview};

/// One detected block.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlockView {
    /// Colour name.
    pub colour: String,
    /// "large" or "small".
    pub size: String,
    /// Centre (mm).
    pub xyz: [f64; 3],
    /// Yaw (rad).
    pub yaw: f64,
    /// Measured side (mm).
    #[serde(default)]
    pub side: f64,
    /// The gripper can take it now.
    #[serde(default)]
    pub grabbable: bool,
    /// Why it cannot be taken now (None when it can).
    #[serde(default)]
    pub why: Option<String>,
}

/// Everything the dashboard shows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Station time (s).
    pub t: f64,
    /// Arm backend ("sim lite6", "lite6://…").
    pub backend: String,
    /// Robot name.
    pub robot: String,
    /// Arm mode ("position", "teach", "jog", "stopped").
    pub mode: String,
    /// True while a motion is under way.
    pub moving: bool,
    /// A fault reported by the arm.
    pub fault: Option<String>,
    /// A stop the controller did not confirm, in words: the arm may still move (red on the
    /// dashboard until a restart acknowledges it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stop_alarm: Option<String>,
    /// How far below the board (mm, negative z) the workspace lets the gripper go, when its
    /// config allows it (`allow_below_board = true`): shown on the dashboard the whole run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub below_board_to: Option<f64>,
    /// Gripper state.
    pub gripper: String,
    /// Default joint speed (rad/s).
    pub speed: f64,
    /// Joints.
    pub joints: Vec<JointView>,
    /// Tool-point pose from our FK: x, y, z (mm), roll, pitch, yaw (rad).
    pub pose: [f64; 6],
    /// The pose the arm's controller reports for the same joints (its own FK), carried from its
    /// flange to our tool point, where the arm reports one.
    pub vendor_pose: Option<[f64; 6]>,
    /// Where the tool really is by this station's fitted sag model (`sag.json`), if it has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compensated_pose: Option<[f64; 6]>,
    /// Script file.
    pub script: String,
    /// Task state ("loaded", "running", "paused", "finished", "failed", "stopped").
    pub status: String,
    /// Detail of the state (the stop reason).
    pub status_detail: Option<String>,
    /// Script version (1 + good reloads).
    pub generation: u64,
    /// The last error (file:line: message).
    pub last_error: Option<String>,
    /// A good reload is waiting for a restart.
    pub changed_on_disk: bool,
    /// Keys the script registered: (key, label).
    pub script_keys: Vec<(String, String)>,
    /// Values the script shows: (name, value).
    pub script_values: Vec<(String, String)>,
    /// The camera, if any.
    pub camera: Option<CameraView>,
    /// Detected blocks.
    pub blocks: Vec<BlockView>,
    /// A small copy of the last frame, if there is one.
    pub preview: Option<Preview>,
    /// The last log lines, oldest first.
    pub log: Vec<LogLine>,
    /// The station folder (absolute): paths under it are shown relative to it.
    #[serde(default)]
    pub station: String,
    /// The board's grid pitch (mm, the workcell's): the dashboard's pick-and-place moves the
    /// destination by one cell.
    #[serde(default)]
    pub grid_mm: f64,
}

impl Snapshot {
    /// `text` with the station folder's paths made relative to it (`/…/station/scripts/x.lua`
    /// → `scripts/x.lua`): what a person needs to find the file, in half the width.
    pub fn relative(&self, text: &str) -> String {
        if self.station.is_empty() || self.station == "/" {
            return text.to_string();
        }
        text.replace(&format!("{}/", self.station.trim_end_matches('/')), "")
    }

    /// The board cell the dashboard's pick-and-place steps by (mm): the workcell's grid, or
    /// one millimetre from a station that did not send it.
    pub fn cell_mm(&self) -> f64 {
        if self.grid_mm.is_finite() && self.grid_mm > 0.0 {
            self.grid_mm
        } else {
            1.0
        }
    }

    /// The last error, unless the person has dismissed that very error.
    pub fn unacknowledged_error<'a>(&'a self, dismissed: Option<&str>) -> Option<&'a str> {
        self.last_error
            .as_deref()
            .filter(|e| dismissed.is_none_or(|d| d != *e))
    }

    /// True while a task runs or is paused (its registered keys are then its own).
    pub fn task_active(&self) -> bool {
        self.status == "running" || self.status == "paused"
    }

    /// True if the arm is moving or a task runs (quitting then asks first).
    pub fn busy(&self) -> bool {
        self.moving || self.status == "running"
    }
}

impl Snapshot {
    /// A snapshot of the station `s`; the task's fields (script, status, generation, error,
    /// changed on disk) are the runtime's to fill in (see `Runtime::snapshot`).
    pub fn of_station(s: &Station) -> Snapshot {
        let state = s.arm().state();
        let model = s.model();
        let joints = model
            .joint_names()
            .iter()
            .zip(model.limits())
            .zip(state.joints.iter())
            .map(|((name, l), &q)| JointView {
                name: name.clone(),
                q,
                min: l.min,
                max: l.max,
            })
            .collect();
        let pose = model
            .fk(FkMethod::Pox, &state.joints, EndPoint::Tool)
            .map(|f| f.pose().to_array())
            .unwrap_or([f64::NAN; 6]);
        let fitted = s.sag_model();
        let compensated_pose = fitted.and_then(|sag| {
            sag.real_tool(model, state.joints.as_slice(), 0.0)
                .ok()
                .map(|f| f.pose().to_array())
        });
        let skip = s
            .log_book()
            .lines()
            .len()
            .saturating_sub(SNAPSHOT_LOG_LINES);
        Snapshot {
            t: s.now(),
            backend: s.arm().describe(),
            robot: model.name().to_string(),
            mode: format!("{:?}", state.mode).to_lowercase(),
            moving: state.moving,
            fault: state.fault.clone(),
            stop_alarm: Some(s.arm().stop_outcome())
                .filter(|o| o.is_not_confirmed())
                .and_then(|o| o.describe()),
            below_board_to: model
                .workspace()
                .filter(|w| w.allow_below_board && w.min[2] < 0.0)
                .map(|w| w.min[2]),
            gripper: format!("{:?}", state.gripper).to_lowercase(),
            speed: s.motion().speed,
            joints,
            pose,
            // The controller reports its flange (no TCP offset is set on it); carried to our tool
            // point, it compares with `pose`.
            vendor_pose: state.vendor_pose.map(|v| {
                crate::kin::Pose::from_array(v)
                    .to_frame()
                    .mul(model.tool())
                    .pose()
                    .to_array()
            }),
            compensated_pose,
            script: String::new(),
            status: String::new(),
            status_detail: None,
            generation: 0,
            last_error: None,
            changed_on_disk: false,
            script_keys: s.panel().keys().to_vec(),
            script_values: s.panel().value_pairs(),
            camera: camera_view(s),
            blocks: block_views(s),
            preview: s.vision().and_then(|v| v.current_preview()),
            log: s.log_book().lines().iter().skip(skip).cloned().collect(),
            station: crate::config::root::root().dir.display().to_string(),
            grid_mm: s.workcell().board.grid,
        }
    }
}

/// The camera panel's view of the station.
pub fn camera_view(s: &super::station::Station) -> Option<CameraView> {
    s.vision().map(|v| CameraView {
        backend: v.worker().describe().to_string(),
        fps: v.fps(),
        tags: v.live_tags(),
        reprojection_px: v.calibration().map(|c| c.rms_px),
        position: v.calibration().map(|c| {
            let p = c.pose.position();
            [p.x, p.y, p.z]
        }),
    })
}

/// The blocks the last detection found, as the dashboard lists them.
pub fn block_views(s: &super::station::Station) -> Vec<BlockView> {
    s.vision()
        .map(|v| {
            v.blocks()
                .iter()
                .filter(|b| b.distractor.is_none() && !b.covered)
                .map(|b| BlockView {
                    colour: b.colour.clone(),
                    size: b.size.clone(),
                    xyz: b.centre,
                    yaw: b.yaw,
                    side: (b.sides[0] + b.sides[1]) / 2.0,
                    grabbable: b.grabbable,
                    why: b.why.clone(),
                })
                .collect()
        })
        .unwrap_or_default()
}

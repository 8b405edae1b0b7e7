//! `config/arm/*.toml` as written: a robot's kinematics, limits, tool, gripper, body, sag,
//! workspace and named poses (`kin::load` validates them and builds the model).

use serde::Deserialize;
use std::collections::BTreeMap;

/// The file's schema. Every table rejects keys it does not know.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmFile {
    /// Short name, e.g. "lite6".
    pub name: String,
    /// One line for people.
    #[serde(default)]
    pub description: String,
    /// Joint names, base first; their count is the robot's joint count.
    pub joints: Vec<String>,
    /// `[min, max]` per joint (rad).
    pub position_limits: Vec<[f64; 2]>,
    /// Maximum speed per joint (rad/s).
    pub speed_limits: Vec<f64>,
    /// Maximum acceleration per joint (rad/s²).
    pub accel_limits: Vec<f64>,
    /// Standard DH table.
    pub dh: DhTable,
    /// Modified (Craig) DH table, optional.
    pub mdh: Option<DhTable>,
    /// Product of exponentials.
    pub pox: PoxTable,
    /// What the arm's firmware reports.
    #[serde(default)]
    pub firmware: FirmwareTable,
    /// The tool (grasp point).
    pub tool: ToolTable,
    /// The gripper's geometry.
    pub gripper: super::gripper::Gripper,
    /// The links as the camera sees them (optional: without it the arm is not drawn).
    pub body: Option<super::body::BodyLinks>,
    /// How the arm gives way under gravity (optional: without it the simulated arm is stiff).
    pub sag: Option<super::sag::SagModel>,
    /// Where the tool point may go (mm).
    pub workspace: Option<WorkspaceTable>,
    /// Named joint configurations (rad).
    #[serde(default)]
    pub poses: BTreeMap<String, Vec<f64>>,
    /// The chain as URDF-style joint origins (the form of the controller's calibration).
    pub urdf: Option<UrdfTable>,
    /// The Dynamixel servos behind the joints (a Dynamixel arm only).
    pub servos: Option<super::servos::ServoLayout>,
    /// The workcell config this arm's simulated station uses (`config/<name>.toml`;
    /// default "workcell").
    pub workcell: Option<String>,
}

/// URDF-style joint origins.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UrdfTable {
    /// Rows `[x, y, z, roll, pitch, yaw]` (mm, rad), one per joint; each joint turns about the
    /// local z after its origin.
    pub origins: Vec<[f64; 6]>,
}

/// A DH table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DhTable {
    /// Rows `[theta_offset, d, alpha, a]` (rad, mm, rad, mm).
    pub rows: Vec<[f64; 4]>,
    /// Fixed 4×4 after the last row (mm), row-major; identity when absent.
    pub end: Option<[[f64; 4]; 4]>,
}

/// A PoX description.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoxTable {
    /// End frame at zero, row-major 4×4 (mm).
    pub m: [[f64; 4]; 4],
    /// Space-frame screws `[w1, w2, w3, v1, v2, v3]` (v in mm).
    pub screws: Vec<[f64; 6]>,
}

/// Firmware facts.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FirmwareTable {
    /// The convention of the firmware's GET_DH list ("modified" or "standard").
    pub dh_convention: DhConvention,
}

impl Default for FirmwareTable {
    fn default() -> Self {
        FirmwareTable {
            dh_convention: DhConvention::Modified,
        }
    }
}

/// The tool.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolTable {
    /// Grasp point in the flange frame (mm).
    pub offset: [f64; 3],
    /// The tool frame's axes in the flange frame (rows of a rotation matrix), when they
    /// differ: armlab's tool frame has z along the approach (out between the fingers) on
    /// every robot, so "tool down" is roll π on each.
    pub rotation: Option<[[f64; 3]; 3]>,
}

/// The workspace box the tool point must stay in (mm, world frame).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceTable {
    /// `[x, y, z]` lower corner (mm); z is usually 0, the board.
    pub min: [f64; 3],
    /// `[x, y, z]` upper corner (mm).
    pub max: [f64; 3],
    /// Let the tool and the gripper go below the board (z < 0): only where nothing is there
    /// (the board raised on a table edge, say); the station says so in its log at start.
    #[serde(default)]
    pub allow_below_board: bool,
}

/// Which DH convention a table is written in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DhConvention {
    /// `A_i = Rz(θ_i + off_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)`.
    Standard,
    /// Craig's: `A_i = Rx(α_{i−1})·Tx(a_{i−1})·Rz(θ_i + off_i)·Tz(d_i)`; α and a sit in the row
    /// of the joint they precede.
    Modified,
}

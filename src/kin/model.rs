//! A robot as the rest of armlab sees it: chains (DH, modified DH, PoX), joint limits, the tool
//! point, named poses, and which closed-form IK its geometry admits. Built from a config file
//! by `config::arm`; nothing here does I/O.

use super::dh::{DhChain, DhConvention};
use super::pose::Frame;
use super::structure::IkStructure;
use super::{Joints, JointsError};
use nalgebra::Vector3;
use std::collections::BTreeMap;

/// One joint's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    /// Lowest angle (rad).
    pub min: f64,
    /// Highest angle (rad).
    pub max: f64,
    /// Highest speed (rad/s).
    pub speed: f64,
    /// Highest acceleration (rad/s²).
    pub accel: f64,
}

impl JointLimit {
    /// True if the range spans at least a full turn, so any angle has a representative in it.
    pub fn is_continuous(&self) -> bool {
        self.max - self.min >= std::f64::consts::TAU - 1e-12
    }
}

/// The box the tool point must stay inside (mm, world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Workspace {
    /// Lower corner (mm).
    pub min: Vector3<f64>,
    /// Upper corner (mm).
    pub max: Vector3<f64>,
    /// The floor is `min.z` even below the board (z = 0), which is otherwise the floor.
    pub allow_below_board: bool,
}

/// Which formulation computes FK.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum FkMethod {
    /// Standard DH.
    Dh,
    /// Modified (Craig) DH.
    Mdh,
    /// Product of exponentials.
    Pox,
}

/// Which point of the end effector a pose refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EndPoint {
    /// The flange (the last joint's frame).
    Flange,
    /// The tool point (the gripper's grasp point).
    Tool,
}

/// A joint outside its range.
#[derive(Clone, Debug, PartialEq)]
pub struct LimitViolation {
    /// 1-based joint number.
    pub joint: usize,
    /// The joint's name.
    pub name: String,
    /// The angle (rad).
    pub value: f64,
    /// The same in degrees, for people.
    pub deg: f64,
    /// Lower limit (rad).
    pub min: f64,
    /// Upper limit (rad).
    pub max: f64,
}

impl std::fmt::Display for LimitViolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "joint {} ({}) = {:.4} rad ({:.1}°) is outside its limits [{:.4}, {:.4}] rad",
            self.joint, self.name, self.value, self.deg, self.min, self.max
        )?;
        // A value that is in range as degrees was most likely meant as degrees.
        let as_rad = self.value.to_radians();
        if self.value.abs() > std::f64::consts::TAU && (self.min..=self.max).contains(&as_rad) {
            write!(
                f,
                ": joints are in radians (math.rad({}) if you meant degrees)",
                crate::shown::short(self.value)
            )?;
        }
        Ok(())
    }
}

impl std::error::Error for LimitViolation {}

/// A robot's kinematic model.
#[derive(Clone, Debug)]
pub struct RobotModel {
    name: String,
    description: String,
    joint_names: Vec<String>,
    limits: Vec<JointLimit>,
    dh: DhChain,
    mdh: DhChain,
    pox: super::pox::PoxChain,
    firmware_dh: DhConvention,
    tool: Frame,
    tool_inv: Frame,
    workspace: Option<Workspace>,
    poses: BTreeMap<String, Vec<f64>>,
    structure: IkStructure,
    urdf: Option<super::urdf::UrdfChain>,
    gripper: Option<crate::config::gripper::Gripper>,
    body: Option<super::body::BodyLinks>,
    sag: Option<super::sag::SagModel>,
    servos: Option<crate::config::servos::ServoLayout>,
    workcell: Option<String>,
}

impl RobotModel {
    /// Assembles a model; the chains must all have `joint_names.len()` joints. When no modified
    /// table is given it is derived exactly from the standard one.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: String,
        description: String,
        joint_names: Vec<String>,
        limits: Vec<JointLimit>,
        dh: DhChain,
        mdh: Option<DhChain>,
        pox: super::pox::PoxChain,
        firmware_dh: DhConvention,
        tool: Frame,
        workspace: Option<Workspace>,
        poses: BTreeMap<String, Vec<f64>>,
    ) -> Result<RobotModel, super::ModelError> {
        let n = joint_names.len();
        let mdh = mdh.unwrap_or_else(|| dh.to_modified());
        for (what, got) in [
            ("limits", limits.len()),
            ("dh", dh.joints()),
            ("mdh", mdh.joints()),
            ("pox", pox.joints()),
        ] {
            if got != n {
                return Err(super::ModelError(format!(
                    "{what} has {got} joints, the robot has {n}"
                )));
            }
        }
        let structure = IkStructure::detect(&pox);
        Ok(RobotModel {
            name,
            description,
            joint_names,
            limits,
            dh,
            mdh,
            pox,
            firmware_dh,
            tool,
            tool_inv: tool.inverse(),
            workspace,
            poses,
            structure,
            urdf: None,
            gripper: None,
            body: None,
            sag: None,
            servos: None,
            workcell: None,
        })
    }

    /// The same robot with its gripper's geometry (from the config's `[gripper]`).
    pub fn with_gripper(mut self, gripper: crate::config::gripper::Gripper) -> RobotModel {
        self.gripper = Some(gripper);
        self
    }

    /// The same robot with its links' solids (from the config's `[body]`), for the camera.
    pub fn with_body(mut self, body: super::body::BodyLinks) -> RobotModel {
        self.body = Some(body);
        self
    }

    /// The same robot with its gravity sag (the config's `[sag]`): how the simulated arm gives
    /// way.
    pub fn with_sag(mut self, sag: super::sag::SagModel) -> RobotModel {
        self.sag = Some(sag);
        self
    }

    /// The same robot with its Dynamixel servo layout and its station's workcell name.
    pub fn with_station(
        mut self,
        servos: Option<crate::config::servos::ServoLayout>,
        workcell: Option<String>,
    ) -> RobotModel {
        self.servos = servos;
        self.workcell = workcell;
        self
    }

    /// The Dynamixel servos behind the joints (`[servos]`), for a Dynamixel arm.
    pub fn servos(&self) -> Option<&crate::config::servos::ServoLayout> {
        self.servos.as_ref()
    }

    /// The workcell config the arm's simulated station loads ("workcell" unless the robot
    /// config names its own, as the RX200's does).
    pub fn workcell_name(&self) -> &str {
        self.workcell.as_deref().unwrap_or("workcell")
    }

    /// Its gravity sag, if the config gives one (every stock robot does: the simulator's arm).
    pub fn sag(&self) -> Option<&super::sag::SagModel> {
        self.sag.as_ref()
    }

    /// The links' solids, if the config gives them (every stock robot does).
    pub fn body(&self) -> Option<&super::body::BodyLinks> {
        self.body.as_ref()
    }

    /// The gripper's geometry, if the config gives it (every stock robot does).
    pub fn gripper(&self) -> Option<&crate::config::gripper::Gripper> {
        self.gripper.as_ref()
    }

    /// The same robot with a URDF-form chain: the nominal joint origins from the config, or a
    /// per-arm calibration read from a controller (register 8).
    pub fn with_urdf(
        mut self,
        chain: super::urdf::UrdfChain,
    ) -> Result<RobotModel, super::ModelError> {
        if chain.joints() != self.joints() {
            return Err(super::ModelError(format!(
                "the URDF chain has {} joints, {} has {}",
                chain.joints(),
                self.name,
                self.joints()
            )));
        }
        self.urdf = Some(chain);
        Ok(self)
    }

    /// The URDF-form chain, if the config or a controller gave one.
    pub fn urdf(&self) -> Option<&super::urdf::UrdfChain> {
        self.urdf.as_ref()
    }

    /// Short name ("lite6").
    pub fn name(&self) -> &str {
        &self.name
    }

    /// One line for people.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.joint_names.len()
    }

    /// Joint names, base first.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Per-joint limits.
    pub fn limits(&self) -> &[JointLimit] {
        &self.limits
    }

    /// The standard DH chain.
    pub fn dh(&self) -> &DhChain {
        &self.dh
    }

    /// The modified DH chain.
    pub fn mdh(&self) -> &DhChain {
        &self.mdh
    }

    /// The PoX chain.
    pub fn pox(&self) -> &super::pox::PoxChain {
        &self.pox
    }

    /// The convention of the firmware's GET_DH list.
    pub fn firmware_dh_convention(&self) -> DhConvention {
        self.firmware_dh
    }

    /// The firmware's 28-float DH list for this robot, in its firmware convention.
    pub fn firmware_dh_list(&self) -> [f64; 4 * super::MAX_JOINTS] {
        match self.firmware_dh {
            DhConvention::Modified => self.mdh.to_flat(),
            DhConvention::Standard => self.dh.to_flat(),
        }
    }

    /// The firmware's flat DH list chained by our code, followed by this robot's fixed end
    /// frame for that convention (the list carries only the rows).
    pub fn firmware_chain(&self, flat: &[f64]) -> Result<DhChain, super::ModelError> {
        let end = match self.firmware_dh {
            DhConvention::Modified => *self.mdh.end(),
            DhConvention::Standard => *self.dh.end(),
        };
        Ok(DhChain::from_flat(self.firmware_dh, flat, self.joints())?.with_end(end))
    }

    /// The tool point in the flange frame.
    pub fn tool(&self) -> &Frame {
        &self.tool
    }

    /// The workspace box, if configured.
    pub fn workspace(&self) -> Option<&Workspace> {
        self.workspace.as_ref()
    }

    /// Named poses (rad).
    pub fn poses(&self) -> &BTreeMap<String, Vec<f64>> {
        &self.poses
    }

    /// A named pose (rad).
    pub fn pose(&self, name: &str) -> Option<Joints> {
        self.poses
            .get(name)
            .and_then(|q| Joints::from_slice(q).ok())
    }

    /// The closed-form IK this geometry admits.
    pub fn ik_structure(&self) -> &IkStructure {
        &self.structure
    }

    /// FK by the given method, at the flange or the tool point (mm).
    pub fn fk(&self, method: FkMethod, q: &[f64], at: EndPoint) -> Result<Frame, JointsError> {
        let flange = match method {
            FkMethod::Dh => self.dh.fk(q)?,
            FkMethod::Mdh => self.mdh.fk(q)?,
            FkMethod::Pox => self.pox.fk(q)?,
        };
        Ok(self.at(flange, at))
    }

    /// A flange frame moved to `at`.
    #[inline]
    pub fn at(&self, flange: Frame, at: EndPoint) -> Frame {
        match at {
            EndPoint::Flange => flange,
            EndPoint::Tool => flange.mul(&self.tool),
        }
    }

    /// The flange frame that puts `at` on `target`.
    #[inline]
    pub fn flange_for(&self, target: &Frame, at: EndPoint) -> Frame {
        match at {
            EndPoint::Flange => *target,
            EndPoint::Tool => target.mul(&self.tool_inv),
        }
    }

    /// `Ok` if every joint is within its limits (with `slack` rad to spare for rounding).
    pub fn check_limits(&self, q: &[f64], slack: f64) -> Result<(), LimitViolation> {
        for (i, (&v, lim)) in q.iter().zip(&self.limits).enumerate() {
            if !(v >= lim.min - slack && v <= lim.max + slack) {
                return Err(self.violation(i, v));
            }
        }
        Ok(())
    }

    /// The violation record for joint `i` (0-based) at `value`.
    pub fn violation(&self, i: usize, value: f64) -> LimitViolation {
        let lim = self.limits[i];
        LimitViolation {
            joint: i + 1,
            name: self.joint_names[i].clone(),
            value,
            deg: value.to_degrees(),
            min: lim.min,
            max: lim.max,
        }
    }
}

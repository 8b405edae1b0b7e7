//! The arm abstraction: a small trait of motion and state that the simulator, the Lite 6 and
//! RX200 drivers and the test fakes implement, the capabilities only some of them have as small
//! traits of their own, the safety layer that wraps any of them, and the session's journal
//! outside it (joint angles in rad, speeds in rad/s).

pub mod dynamixel;
pub mod fake;
pub mod journal;
pub mod lite6;
pub mod rx200;
pub mod safety;
pub mod segments;
pub mod sim;
pub mod stop;

pub use stop::{StopHandle, StopLine, StopOutcome, StopTracker};

use crate::kin::{Joints, Pose};

/// What the arm is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmMode {
    /// Holding position or following a joint move.
    Position,
    /// Free-drive: joints move by hand (or, in the simulator, by `set_joints_free`).
    Teach,
    /// Joint-velocity jog.
    Jog,
    /// Stopped by a stop command; motion commands start it again.
    Stopped,
}

/// The gripper, which has no feedback on the Lite 6: its state is the last command plus a dwell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperState {
    /// Open (dwell elapsed).
    Open,
    /// Closed and holding (dwell elapsed).
    Closed,
    /// Opening or closing until the dwell elapses.
    Moving,
    /// Drive off.
    Stopped,
}

/// A gripper command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GripperCommand {
    /// Open the jaws.
    Open,
    /// Close the jaws (and keep holding).
    Close,
    /// Switch the drive off.
    Stop,
}

impl GripperCommand {
    /// The state the gripper ends in once the command is done.
    pub fn goal(self) -> GripperState {
        match self {
            GripperCommand::Open => GripperState::Open,
            GripperCommand::Close => GripperState::Closed,
            GripperCommand::Stop => GripperState::Stopped,
        }
    }
}

/// A snapshot of the arm.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmState {
    /// Joint angles (rad).
    pub joints: Joints,
    /// Joint velocities (rad/s).
    pub velocities: Joints,
    /// True while a commanded motion has not arrived.
    pub moving: bool,
    /// Mode.
    pub mode: ArmMode,
    /// Gripper.
    pub gripper: GripperState,
    /// A fault the arm reports, in words.
    pub fault: Option<String>,
    /// The tool pose the arm's own controller reports for these joints (its FK: x, y, z mm,
    /// roll, pitch, yaw rad), where it reports one (the Lite 6 does in every report).
    pub vendor_pose: Option<[f64; 6]>,
}

/// Why the arm refused or failed a command.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ArmError {
    /// The safety layer rejected the command; the text names the joint or axis and the value.
    #[error("rejected by the safety layer: {0}")]
    Safety(String),
    /// The arm is in a mode that does not take this command.
    #[error("{0}")]
    Mode(String),
    /// The driver or the connection failed.
    #[error("arm failure: {0}")]
    Driver(String),
    /// The arm has no such capability (a gripper, free-drive, …); the text says which.
    #[error("{0}")]
    Unsupported(String),
}

/// A robot arm, real or simulated: motion and state. Every call is non-blocking: motion is
/// commanded here and observed through [`Arm::state`]. What only some arms have (a gripper,
/// free-drive, a simulated hand, the vendor's own solver) is a small trait of its own, reached
/// through the accessors at the end: None where the arm has none, so a driver implements only
/// what it has ([`Needs`] turns a None into an error that says so).
pub trait Arm: Send {
    /// A short description for people ("sim lite6", "lite6://192.168.1.194").
    fn describe(&self) -> String;
    /// The current state.
    fn state(&self) -> ArmState;
    /// Move all joints to `target` (rad) with peak joint speed `speed` (rad/s) and acceleration
    /// `accel` (rad/s²), all joints arriving together.
    fn move_joints(&mut self, target: &[f64], speed: f64, accel: f64) -> Result<(), ArmError>;
    /// Stop now, ending any motion or jog.
    fn stop(&mut self);
    /// Joint-velocity jog (rad/s per joint); all zeros ends the jog.
    fn jog(&mut self, velocities: &[f64]) -> Result<(), ArmError>;
    /// A person (re)started a task: clear faults the arm latched and that are over (a
    /// connection that was lost and is back). Faults still present stay.
    fn acknowledge(&mut self) {}
    /// The arm's e-stop path (see [`StopLine`]), where the driver has one.
    fn stop_handle(&self) -> Option<StopHandle> {
        None
    }
    /// What became of the last stop (see [`StopOutcome`]). An arm without a stop line stops
    /// inside [`Arm::stop`] and has nothing to wait for.
    fn stop_outcome(&self) -> StopOutcome {
        self.stop_handle()
            .map_or(StopOutcome::None, |h| h.outcome())
    }
    /// Advance to time `now` (s). The simulator integrates motion here; hardware drivers,
    /// whose state arrives from their own threads, do nothing.
    fn tick(&mut self, _now: f64) {}
    /// The gripper, where the arm has one.
    fn gripper(&mut self) -> Option<&mut dyn GripperDrive> {
        None
    }
    /// Free-drive (teach) mode, where the arm has one.
    fn free_drive(&mut self) -> Option<&mut dyn FreeDrive> {
        None
    }
    /// A hand that moves the joints in teach mode: the simulator's stand-in for a person.
    fn hand_guide(&mut self) -> Option<&mut dyn HandGuide> {
        None
    }
    /// The vendor controller's own knowledge of the arm (the Lite 6 has it).
    fn vendor(&mut self) -> Option<&mut dyn VendorInfo> {
        None
    }
}

/// An arm's gripper.
pub trait GripperDrive {
    /// Open, close or stop the gripper.
    fn grip(&mut self, cmd: GripperCommand) -> Result<(), ArmError>;
}

/// Free-drive: the joints go limp for a person's hand.
pub trait FreeDrive {
    /// Free-drive (teach) mode on or off.
    fn set_teach(&mut self, on: bool) -> Result<(), ArmError>;
}

/// The simulator's stand-in for a person's hand in free-drive.
pub trait HandGuide {
    /// In teach mode, move the joints to `q` (rad) as a hand would.
    fn set_joints_free(&mut self, q: &[f64]) -> Result<(), ArmError>;
}

/// What the vendor's controller knows of its own arm; each query can fail on the wire.
pub trait VendorInfo {
    /// The vendor's own FK of `q` (rad): the flange pose (mm, rad).
    fn vendor_fk(&mut self, q: &[f64]) -> Result<Pose, ArmError>;
    /// The per-arm kinematic calibration as joint origins `[x, y, z, roll, pitch, yaw]` (mm,
    /// rad; register 8 on the Lite 6).
    fn calibration(&mut self) -> Result<Vec<[f64; 6]>, ArmError>;
    /// The firmware's 28-float DH list (register 67).
    fn firmware_dh(&mut self) -> Result<Vec<f64>, ArmError>;
}

/// Each capability of an arm, or the error that says plainly it has none.
pub trait Needs: Arm {
    /// The gripper, or [`ArmError::Unsupported`].
    fn need_gripper(&mut self) -> Result<&mut dyn GripperDrive, ArmError> {
        let who = self.describe();
        self.gripper()
            .ok_or_else(|| ArmError::Unsupported(format!("{who} has no gripper")))
    }
    /// Free-drive, or [`ArmError::Unsupported`].
    fn need_free_drive(&mut self) -> Result<&mut dyn FreeDrive, ArmError> {
        let who = self.describe();
        self.free_drive()
            .ok_or_else(|| ArmError::Unsupported(format!("{who} has no free-drive (teach) mode")))
    }
    /// The simulated hand, or [`ArmError::Unsupported`]: a real arm is moved by a person.
    fn need_hand_guide(&mut self) -> Result<&mut dyn HandGuide, ArmError> {
        let who = self.describe();
        self.hand_guide().ok_or_else(|| {
            ArmError::Unsupported(format!(
                "the real arm ({who}) is moved by hand in teach mode, not from the keyboard"
            ))
        })
    }
}

impl<T: Arm + ?Sized> Needs for T {}

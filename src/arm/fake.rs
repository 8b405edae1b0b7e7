//! A recording fake arm for tests: it logs every command it receives and moves instantly, so a
//! test can prove what reached (or never reached) the driver.

use super::{
    Arm, ArmError, ArmMode, ArmState, FreeDrive, GripperCommand, GripperDrive, GripperState,
    HandGuide,
};
use crate::kin::Joints;
use std::sync::{Arc, Mutex};

/// One call the fake received.
#[derive(Clone, Debug, PartialEq)]
pub enum Call {
    /// `move_joints(target, speed, accel)`.
    Move(Vec<f64>, f64, f64),
    /// `stop()`.
    Stop,
    /// `gripper(cmd)`.
    Gripper(GripperCommand),
    /// `set_teach(on)`.
    Teach(bool),
    /// `jog(velocities)`.
    Jog(Vec<f64>),
    /// `set_joints_free(q)`.
    Free(Vec<f64>),
}

/// The fake; clone the `calls` handle before boxing it to read the log afterwards.
pub struct RecordingArm {
    /// Every call, in order.
    pub calls: Arc<Mutex<Vec<Call>>>,
    q: Joints,
    mode: ArmMode,
    gripper: GripperState,
}

impl RecordingArm {
    /// A fake at `start` (rad).
    pub fn new(start: Joints) -> RecordingArm {
        RecordingArm {
            calls: Arc::new(Mutex::new(Vec::new())),
            q: start,
            mode: ArmMode::Position,
            gripper: GripperState::Open,
        }
    }

    fn record(&self, c: Call) {
        if let Ok(mut calls) = self.calls.lock() {
            calls.push(c);
        }
    }
}

impl Arm for RecordingArm {
    fn describe(&self) -> String {
        "recording fake".into()
    }

    fn state(&self) -> ArmState {
        ArmState {
            joints: self.q,
            velocities: Joints::zeros(self.q.len()),
            moving: false,
            mode: self.mode,
            gripper: self.gripper,
            fault: None,
            vendor_pose: None,
        }
    }

    fn move_joints(&mut self, target: &[f64], speed: f64, accel: f64) -> Result<(), ArmError> {
        self.record(Call::Move(target.to_vec(), speed, accel));
        self.q = Joints::from_slice(target).map_err(|e| ArmError::Driver(e.to_string()))?;
        Ok(())
    }

    fn stop(&mut self) {
        self.record(Call::Stop);
        self.mode = ArmMode::Stopped;
    }

    fn jog(&mut self, velocities: &[f64]) -> Result<(), ArmError> {
        self.record(Call::Jog(velocities.to_vec()));
        Ok(())
    }

    fn gripper(&mut self) -> Option<&mut dyn GripperDrive> {
        Some(self)
    }

    fn free_drive(&mut self) -> Option<&mut dyn FreeDrive> {
        Some(self)
    }

    fn hand_guide(&mut self) -> Option<&mut dyn HandGuide> {
        Some(self)
    }
}

impl GripperDrive for RecordingArm {
    fn grip(&mut self, cmd: GripperCommand) -> Result<(), ArmError> {
        self.record(Call::Gripper(cmd));
        self.gripper = cmd.goal();
        Ok(())
    }
}

impl FreeDrive for RecordingArm {
    fn set_teach(&mut self, on: bool) -> Result<(), ArmError> {
        self.record(Call::Teach(on));
        self.mode = if on {
            ArmMode::Teach
        } else {
            ArmMode::Position
        };
        Ok(())
    }
}

impl HandGuide for RecordingArm {
    fn set_joints_free(&mut self, q: &[f64]) -> Result<(), ArmError> {
        self.record(Call::Free(q.to_vec()));
        self.q = Joints::from_slice(q).map_err(|e| ArmError::Driver(e.to_string()))?;
        Ok(())
    }
}

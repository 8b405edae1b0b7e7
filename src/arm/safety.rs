//! The safety layer: an [`Arm`] that wraps any other and refuses, before the driver sees it,
//! every command outside the joint limits, over the speed or acceleration limits, or whose tool
//! point would leave the workspace box or go below the board, anywhere along the move.

use super::{Arm, ArmError, ArmState, GripperCommand};
use crate::kin::{EndPoint, FkMethod, Pose, RobotModel};
use std::sync::Arc;

/// Points checked along a joint-space move (a straight line in joint space can dip below the
/// board between two safe end points).
pub const PATH_SAMPLES: usize = 32;

/// A safe wrapper around an arm.
pub struct SafeArm {
    inner: Box<dyn Arm>,
    model: Arc<RobotModel>,
}

impl SafeArm {
    /// Wraps `inner`, checking against `model`'s limits and workspace.
    pub fn new(inner: Box<dyn Arm>, model: Arc<RobotModel>) -> SafeArm {
        SafeArm { inner, model }
    }

    /// The robot model the checks use.
    pub fn model(&self) -> &Arc<RobotModel> {
        &self.model
    }

    /// Checks a joint vector against the limits.
    pub fn check_joints(&self, what: &str, q: &[f64]) -> Result<(), ArmError> {
        let n = self.model.joints();
        if q.len() != n {
            return Err(ArmError::Safety(format!(
                "{what} has {} values, {} has {n} joints",
                q.len(),
                self.model.name()
            )));
        }
        for (i, &v) in q.iter().enumerate() {
            if !v.is_finite() {
                return Err(ArmError::Safety(format!(
                    "joint {} ({}) {what} is {v}: give a finite angle in rad",
                    i + 1,
                    self.model.joint_names()[i]
                )));
            }
        }
        self.model
            .check_limits(q, 0.0)
            .map_err(|v| ArmError::Safety(format!("{what}: {v}")))
    }

    /// Checks where the tool point is at `q`: above the board and inside the workspace box.
    pub fn check_tool_point(&self, q: &[f64]) -> Result<(), String> {
        let p = self
            .model
            .fk(FkMethod::Pox, q, EndPoint::Tool)
            .map_err(|e| e.to_string())?
            .p;
        let (min, max) = match self.model.workspace() {
            Some(w) => (w.min, w.max),
            None => (
                nalgebra::Vector3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0),
                nalgebra::Vector3::repeat(f64::INFINITY),
            ),
        };
        if p.z < min.z && min.z == 0.0 {
            return Err(format!(
                "the tool point would be at z = {:.1} mm, below the board (z ≥ 0 mm)",
                p.z
            ));
        }
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            if p[k] < min[k] || p[k] > max[k] {
                return Err(format!(
                    "the tool point would be at {axis} = {:.1} mm, outside the workspace [{}, {}] mm",
                    p[k], min[k], max[k]
                ));
            }
        }
        Ok(())
    }

    /// Checks a whole joint move: the target's limits, the speed and acceleration, and the tool
    /// point at [`PATH_SAMPLES`] points along the way.
    pub fn check_move(
        &self,
        from: &[f64],
        target: &[f64],
        speed: f64,
        accel: f64,
    ) -> Result<(), ArmError> {
        self.check_joints("target", target)?;
        let limits = self.model.limits();
        for (what, value, unit, max) in [
            (
                "speed",
                speed,
                "rad/s",
                limits.iter().map(|l| l.speed).fold(0.0, f64::max),
            ),
            (
                "acceleration",
                accel,
                "rad/s²",
                limits.iter().map(|l| l.accel).fold(0.0, f64::max),
            ),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ArmError::Safety(format!(
                    "{what} {value} {unit}: give a positive number"
                )));
            }
            if value > max {
                return Err(ArmError::Safety(format!(
                    "{what} {value:.4} {unit} is over the limit {max:.4} {unit}: ask for at most {max:.4}"
                )));
            }
        }
        let mut q = vec![0.0; target.len()];
        for k in 1..=PATH_SAMPLES {
            let s = k as f64 / PATH_SAMPLES as f64;
            for (i, v) in q.iter_mut().enumerate() {
                *v = from[i] + (target[i] - from[i]) * s;
            }
            if let Err(why) = self.check_tool_point(&q) {
                return Err(ArmError::Safety(if k == PATH_SAMPLES {
                    format!("target: {why}")
                } else {
                    format!(
                        "on the way to the target ({:.0} % of the move): {why}",
                        100.0 * s
                    )
                }));
            }
        }
        Ok(())
    }
}

impl Arm for SafeArm {
    fn describe(&self) -> String {
        self.inner.describe()
    }

    fn state(&self) -> ArmState {
        self.inner.state()
    }

    fn move_joints(&mut self, target: &[f64], speed: f64, accel: f64) -> Result<(), ArmError> {
        let from = self.inner.state().joints;
        self.check_move(&from, target, speed, accel)?;
        self.inner.move_joints(target, speed, accel)
    }

    fn stop(&mut self) {
        self.inner.stop();
    }

    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), ArmError> {
        self.inner.gripper(cmd)
    }

    fn set_teach(&mut self, on: bool) -> Result<(), ArmError> {
        self.inner.set_teach(on)
    }

    fn jog(&mut self, velocities: &[f64]) -> Result<(), ArmError> {
        let n = self.model.joints();
        if velocities.len() != n {
            return Err(ArmError::Safety(format!(
                "jog needs {n} velocities, got {}",
                velocities.len()
            )));
        }
        for (i, (&v, lim)) in velocities.iter().zip(self.model.limits()).enumerate() {
            if !v.is_finite() || v.abs() > lim.speed {
                return Err(ArmError::Safety(format!(
                    "joint {} ({}) jog speed {v:.4} rad/s is over its limit {:.4} rad/s",
                    i + 1,
                    self.model.joint_names()[i],
                    lim.speed
                )));
            }
        }
        self.inner.jog(velocities)
    }

    fn set_joints_free(&mut self, q: &[f64]) -> Result<(), ArmError> {
        self.check_joints("free-drive position", q)?;
        self.inner.set_joints_free(q)
    }

    fn vendor_fk(&mut self, q: &[f64]) -> Option<Pose> {
        self.inner.vendor_fk(q)
    }

    fn firmware_dh(&mut self) -> Option<Vec<f64>> {
        self.inner.firmware_dh()
    }

    fn calibration(&mut self) -> Option<Vec<[f64; 6]>> {
        self.inner.calibration()
    }

    fn acknowledge(&mut self) {
        self.inner.acknowledge();
    }

    fn tick(&mut self, now: f64) {
        self.inner.tick(now);
    }

    fn stop_handle(&self) -> Option<super::StopHandle> {
        self.inner.stop_handle()
    }
}

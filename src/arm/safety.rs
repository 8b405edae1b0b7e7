//! The safety layer: an [`Arm`] that wraps any other and refuses, before the driver sees it,
//! every command outside the joint limits, over the speed or acceleration limits (or too slow
//! to end), or whose tool point or gripper (fingers and palm as boxes, the jaws as wide as they
//! open) would leave the workspace box or go below the board, anywhere along the move. Along a
//! joint-space move the body is checked at samples close enough that no point of it can leave
//! the allowed region by more than [`PATH_TOLERANCE_MM`] between two of them; a jog is watched
//! every tick [`JOG_LOOKAHEAD_S`] ahead and ended before it would leave.

use super::{Arm, ArmError, ArmState, FreeDrive, GripperDrive, HandGuide, Needs, VendorInfo};
use crate::kin::{EndPoint, FkMethod, RobotModel};
use std::sync::Arc;

/// Fewest points checked along a joint-space move (a straight line in joint space can dip below
/// the board between two safe end points).
pub const PATH_SAMPLES: usize = 32;
/// How far the tool point may stray between two checked samples of a move (mm).
pub const PATH_TOLERANCE_MM: f64 = 0.5;
/// Most samples of one move (a full-range move of every joint needs about 60,000 at 0.5 mm).
pub const PATH_SAMPLES_MAX: usize = 200_000;
/// How far ahead a jog is checked (s).
pub const JOG_LOOKAHEAD_S: f64 = 0.1;
/// The slowest joint move taken (rad/s): slower, a move of any length never ends in a lab
/// session (and 1e-300 is a typo, not a speed).
pub const MIN_SPEED: f64 = 1e-3;
/// The gentlest acceleration taken (rad/s²), for the same reason.
pub const MIN_ACCEL: f64 = 1e-3;

/// A safe wrapper around an arm.
pub struct SafeArm {
    inner: Box<dyn Arm>,
    model: Arc<RobotModel>,
    /// The longest lever from any joint axis to the tool point or any point of the gripper
    /// (mm): a joint turning by `dq` moves none of them further than `lever · |dq|`.
    lever: f64,
    /// The jog velocities commanded (rad/s), while a jog runs.
    jog: Option<Vec<f64>>,
    /// Why the layer ended a jog by itself, for the log.
    notes: Vec<String>,
}

/// Why a pose or a path is refused, in words that name the part of the arm, the value and the
/// limit (the callers say "rejected by the safety layer" once, with where on the move).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Refusal(pub String);

impl SafeArm {
    /// Wraps `inner`, checking against `model`'s limits and workspace.
    pub fn new(inner: Box<dyn Arm>, model: Arc<RobotModel>) -> SafeArm {
        // Every link's length and offset, plus the tool: no point of the chain is farther from
        // an axis than their sum.
        let links: f64 = model
            .dh()
            .rows()
            .iter()
            .map(|r| r.a.abs() + r.d.abs())
            .sum::<f64>()
            + model.dh().end().p.norm()
            + model.tool().p.norm()
            + model.gripper().map_or(0.0, gripper_reach);
        SafeArm {
            inner,
            model,
            lever: links.max(1.0),
            jog: None,
            notes: Vec::new(),
        }
    }

    /// A jog checked against the speed limits and the workspace ahead, then passed on.
    fn checked_jog(&mut self, velocities: &[f64]) -> Result<(), ArmError> {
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
                    "joint {} ({}) jog speed {v} rad/s is over its limit {} rad/s",
                    i + 1,
                    self.model.joint_names()[i],
                    lim.speed
                )));
            }
        }
        if velocities.iter().all(|v| *v == 0.0) {
            self.jog = None;
            return self.inner.jog(velocities);
        }
        let q = self.inner.state().joints;
        self.check_jog(&q, velocities)
            .map_err(|r| ArmError::Safety(r.0))?;
        self.inner.jog(velocities)?;
        self.jog = Some(velocities.to_vec());
        Ok(())
    }

    /// What the layer did by itself since the last call (a jog it ended), for the log.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    /// How many samples a joint move from `from` to `to` needs so that the tool point cannot
    /// stray more than [`PATH_TOLERANCE_MM`] from the checked ones.
    pub fn samples_for(&self, from: &[f64], to: &[f64]) -> Result<usize, ArmError> {
        let travel: f64 = from.iter().zip(to).map(|(a, b)| (b - a).abs()).sum();
        // Between two samples the tool point is at most half a step's sweep from one of them.
        let n = (self.lever * travel / (2.0 * PATH_TOLERANCE_MM)).ceil();
        if !n.is_finite() || n > PATH_SAMPLES_MAX as f64 {
            return Err(ArmError::Safety(format!(
                "a joint move of {travel:.3} rad in all would need {n} path checks (at most {PATH_SAMPLES_MAX}): split it"
            )));
        }
        Ok((n as usize).max(PATH_SAMPLES))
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

    /// Checks where the tool point and the gripper are at `q`: above the board and inside the
    /// workspace box, at the commanded joints and, for an arm whose config has a `[sag]`, where
    /// it really is once gravity has bent it (millimetres lower at the board's far side).
    pub fn check_tool_point(&self, q: &[f64]) -> Result<(), Refusal> {
        self.check_gripper_at(q)?;
        if let Some(sag) = self.model.sag() {
            let real = sag.real_joints(&self.model, q, 0.0);
            self.check_gripper_at(real.as_slice()).map_err(|e| {
                Refusal(format!(
                    "{e}, where the arm really is once it sags (its config's [sag])"
                ))
            })?;
        }
        Ok(())
    }

    /// [`Self::check_tool_point`] at joints `q` as they are (no sag).
    fn check_gripper_at(&self, q: &[f64]) -> Result<(), Refusal> {
        let tool = self
            .model
            .fk(FkMethod::Pox, q, EndPoint::Tool)
            .map_err(|e| Refusal(e.to_string()))?;
        let p = tool.p;
        let (min, max, floor) = match self.model.workspace() {
            Some(w) if w.allow_below_board => (w.min, w.max, w.min.z),
            Some(w) => (w.min, w.max, w.min.z.max(0.0)),
            None => (
                nalgebra::Vector3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0),
                nalgebra::Vector3::repeat(f64::INFINITY),
                0.0,
            ),
        };
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return Err(Refusal(format!(
                "the tool point would be at {p:?}: not a real position"
            )));
        }
        // The board is a hard floor unless the workspace says nothing is there.
        if p.z < floor {
            return Err(Refusal(format!(
                "the tool point would be at z = {:.1} mm, {}",
                p.z,
                below(floor)
            )));
        }
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            if p[k] < min[k] || p[k] > max[k] {
                return Err(Refusal(format!(
                    "the tool point would be at {axis} = {:.1} mm, outside the workspace [{}, {}] mm",
                    p[k], min[k], max[k]
                )));
            }
        }
        let Some(g) = self.model.gripper() else {
            return Ok(());
        };
        // The whole gripper, not a point: fingers and palm with the jaws as wide as they open
        // (the widest they can be: a held piece keeps them apart whatever was commanded).
        for (name, solid) in crate::kin::body::gripper_boxes(g, &tool, g.stroke_mm / 2.0) {
            let crate::kin::body::Solid::Box { centre, axes, half } = solid else {
                continue;
            };
            // The box's extent along each world axis: Σ |R_jk| h_k.
            let reach = axes.abs() * half;
            let (lo, hi) = (centre - reach, centre + reach);
            if lo.z < floor {
                return Err(Refusal(format!(
                    "the {name} would reach z = {:.1} mm, {} with the tool point at ({:.1}, {:.1}, {:.1}) mm: raise the tool or point it down",
                    lo.z,
                    below(floor),
                    p.x,
                    p.y,
                    p.z
                )));
            }
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                if lo[k] < min[k] || hi[k] > max[k] {
                    return Err(Refusal(format!(
                        "the {name} would reach {axis} = {:.1} mm, outside the workspace [{}, {}] mm (tool point at ({:.1}, {:.1}, {:.1}) mm)",
                        if lo[k] < min[k] { lo[k] } else { hi[k] },
                        min[k],
                        max[k],
                        p.x,
                        p.y,
                        p.z
                    )));
                }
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
            let least = if what == "speed" {
                MIN_SPEED
            } else {
                MIN_ACCEL
            };
            if value < least {
                return Err(ArmError::Safety(format!(
                    "{what} {value} {unit} is below the least {least} {unit}: at it the move would not end in a lab session"
                )));
            }
            if value > max {
                let r = crate::shown::short;
                // Over the limit in rad/s but within it in degrees per second: said so.
                let hint = if unit.starts_with("rad") && value.to_radians() <= max {
                    format!(" (math.rad({}) if you meant degrees)", r(value))
                } else {
                    String::new()
                };
                return Err(ArmError::Safety(format!(
                    "{what} {} {unit} is over the limit {} {unit}: ask for at most {}{hint}",
                    r(value),
                    r(max),
                    r(max)
                )));
            }
        }
        // A position from a report that is not a number would make every check below pass.
        if let Some(v) = from.iter().find(|v| !v.is_finite()) {
            return Err(ArmError::Safety(format!(
                "the arm reports a joint at {v}: no move is planned from an unknown position"
            )));
        }
        let samples = self.samples_for(from, target)?;
        self.check_line(from, target, samples).map_err(|(s, why)| {
            // A target that is itself outside is what the student wrote wrong: name it, not the
            // first point on the way that crosses the border.
            let at_target = if s < 1.0 {
                self.check_tool_point(target).err()
            } else {
                None
            };
            ArmError::Safety(if let Some(t) = at_target {
                format!("target: {t}")
            } else if s >= 1.0 {
                format!("target: {why}")
            } else {
                format!(
                    "on the way to the target ({:.0} % of the move): {why}",
                    100.0 * s
                )
            })
        })
    }

    /// Checks the tool point at `samples` points of the joint-space line from `from` to `to`
    /// (`from` itself excluded, `to` included); the first one outside as (fraction of the way,
    /// why).
    fn check_line(&self, from: &[f64], to: &[f64], samples: usize) -> Result<(), (f64, Refusal)> {
        let mut q = vec![0.0; to.len()];
        for k in 1..=samples {
            let s = k as f64 / samples as f64;
            for (i, v) in q.iter_mut().enumerate() {
                *v = from[i] + (to[i] - from[i]) * s;
            }
            self.check_tool_point(&q).map_err(|why| (s, why))?;
        }
        Ok(())
    }
}

/// "below the board (z ≥ 0 mm)", or the floor a workspace lets below it.
fn below(floor: f64) -> String {
    if floor == 0.0 {
        "below the board (z ≥ 0 mm)".into()
    } else {
        format!("below the workspace's floor (z ≥ {floor} mm)")
    }
}

/// The farthest any point of the gripper's boxes lies from the tool point (mm).
fn gripper_reach(g: &crate::config::gripper::Gripper) -> f64 {
    let at = crate::kin::Frame::IDENTITY;
    crate::kin::body::gripper_boxes(g, &at, g.stroke_mm / 2.0)
        .iter()
        .filter_map(|(_, s)| match s {
            crate::kin::body::Solid::Box { centre, half, .. } => Some(centre.abs() + half),
            crate::kin::body::Solid::Capsule { .. } => None,
        })
        .map(|corner| corner.norm())
        .fold(0.0, f64::max)
}

impl SafeArm {
    /// Whether jogging at `v` (rad/s) from `q` stays inside for the next [`JOG_LOOKAHEAD_S`],
    /// checked at path-check spacing.
    fn check_jog(&self, q: &[f64], v: &[f64]) -> Result<(), Refusal> {
        let ahead: Vec<f64> = q
            .iter()
            .zip(v)
            .zip(self.model.limits())
            // A jog stops at a joint limit (the controller's and the simulator's rule).
            .map(|((a, dv), l)| (a + dv * JOG_LOOKAHEAD_S).clamp(l.min, l.max))
            .collect();
        let samples = self.samples_for(q, &ahead).map_err(|e| match e {
            // The caller says "rejected by the safety layer" once.
            ArmError::Safety(why) => Refusal(why),
            other => Refusal(other.to_string()),
        })?;
        self.check_tool_point(q)?;
        self.check_line(q, &ahead, samples).map_err(|(_, why)| why)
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

    fn jog(&mut self, velocities: &[f64]) -> Result<(), ArmError> {
        self.checked_jog(velocities)
    }

    fn acknowledge(&mut self) {
        self.inner.acknowledge();
    }

    fn tick(&mut self, now: f64) {
        self.inner.tick(now);
        if let Some(v) = self.jog.clone() {
            let state = self.inner.state();
            if state.mode != super::ArmMode::Jog {
                self.jog = None;
            } else if let Err(why) = self.check_jog(&state.joints, &v) {
                let zeros = vec![0.0; v.len()];
                if self.inner.jog(&zeros).is_err() {
                    self.inner.stop();
                }
                self.jog = None;
                self.notes
                    .push(format!("jog ended by the safety layer: {why}"));
            }
        }
    }

    fn stop_handle(&self) -> Option<super::StopHandle> {
        self.inner.stop_handle()
    }

    fn stop_outcome(&self) -> super::StopOutcome {
        self.inner.stop_outcome()
    }

    fn gripper(&mut self) -> Option<&mut dyn GripperDrive> {
        self.inner.gripper()
    }

    fn free_drive(&mut self) -> Option<&mut dyn FreeDrive> {
        self.inner.free_drive()
    }

    fn hand_guide(&mut self) -> Option<&mut dyn HandGuide> {
        self.inner.hand_guide()?;
        Some(self)
    }

    fn vendor(&mut self) -> Option<&mut dyn VendorInfo> {
        self.inner.vendor()
    }
}

/// A simulated hand's move is checked like any other position: in limits, nothing hit.
impl HandGuide for SafeArm {
    fn set_joints_free(&mut self, q: &[f64]) -> Result<(), ArmError> {
        self.check_joints("free-drive position", q)?;
        self.inner.need_hand_guide()?.set_joints_free(q)
    }
}

//! The simulated arm: synchronized trapezoidal joint moves within the configured speed and
//! acceleration limits, a gripper with a dwell time and no feedback (like the lab's), free-drive
//! in which joints are set from outside, joint jog, and a stop that halts at once.
//!
//! Time is whatever the runtime passes to [`Arm::tick`], so a virtual clock gives the same
//! trajectory, bit for bit, for the same commands.

use super::{
    Arm, ArmError, ArmMode, ArmState, FreeDrive, GripperCommand, GripperDrive, GripperState,
    HandGuide, StopLine, StopOutcome, StopTracker,
};
use crate::kin::{Joints, RobotModel};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The Lite 6 gripper has no feedback; the lab waits this long after a command (s).
pub const DEFAULT_GRIPPER_DWELL_S: f64 = 2.0;

/// A trapezoidal profile of a normalised coordinate s from 0 to 1.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Trapezoid {
    /// Peak ds/dt (1/s).
    v: f64,
    /// d²s/dt² (1/s²).
    a: f64,
    /// Acceleration time (s).
    ta: f64,
    /// Cruise time (s).
    tc: f64,
}

impl Trapezoid {
    fn new(v: f64, a: f64) -> Trapezoid {
        if v * v / a >= 1.0 {
            // Never reaches cruise speed: a triangle.
            let ta = (1.0 / a).sqrt();
            Trapezoid {
                v: a * ta,
                a,
                ta,
                tc: 0.0,
            }
        } else {
            let ta = v / a;
            Trapezoid {
                v,
                a,
                ta,
                tc: (1.0 - v * ta) / v,
            }
        }
    }

    fn duration(&self) -> f64 {
        2.0 * self.ta + self.tc
    }

    /// (s, ds/dt) at time t.
    fn at(&self, t: f64) -> (f64, f64) {
        let total = self.duration();
        if t <= 0.0 {
            (0.0, 0.0)
        } else if t < self.ta {
            (0.5 * self.a * t * t, self.a * t)
        } else if t < self.ta + self.tc {
            (0.5 * self.v * self.ta + self.v * (t - self.ta), self.v)
        } else if t < total {
            let r = total - t;
            (1.0 - 0.5 * self.a * r * r, self.a * r)
        } else {
            (1.0, 0.0)
        }
    }
}

#[derive(Clone, Debug)]
struct Motion {
    start: Joints,
    target: Joints,
    t0: f64,
    profile: Trapezoid,
}

/// The simulated arm.
#[derive(Clone, Debug)]
pub struct SimArm {
    model: Arc<RobotModel>,
    now: f64,
    q: Joints,
    v: Joints,
    mode: ArmMode,
    motion: Option<Motion>,
    jog: Option<Joints>,
    gripper: GripperState,
    gripper_goal: GripperState,
    gripper_until: f64,
    dwell: f64,
    /// Set by the stop handle from any thread; the next tick (or command) stops the arm.
    stop_request: Arc<AtomicBool>,
    /// What became of the last stop (the simulator confirms as it stops).
    stops: StopTracker,
}

/// The simulated arm's stop line: a flag the next tick (or command) acts on.
struct SimStop {
    request: Arc<AtomicBool>,
    stops: StopTracker,
}

impl StopLine for SimStop {
    fn stop(&self) {
        self.stops.ask();
        self.request.store(true, Ordering::SeqCst);
    }
    fn outcome(&self) -> StopOutcome {
        self.stops.get()
    }
}

impl SimArm {
    /// A simulated arm at `start` (rad), gripper open.
    pub fn new(model: Arc<RobotModel>, start: Joints) -> SimArm {
        let n = model.joints();
        SimArm {
            model,
            now: 0.0,
            q: start,
            v: Joints::zeros(n),
            mode: ArmMode::Position,
            motion: None,
            jog: None,
            gripper: GripperState::Open,
            gripper_goal: GripperState::Open,
            gripper_until: 0.0,
            dwell: DEFAULT_GRIPPER_DWELL_S,
            stop_request: Arc::new(AtomicBool::new(false)),
            stops: StopTracker::default(),
        }
    }

    /// Sets the gripper dwell (s).
    pub fn with_gripper_dwell(mut self, seconds: f64) -> SimArm {
        self.dwell = seconds.max(0.0);
        self
    }

    /// Applies a stop asked for through the stop handle; true if there was one.
    fn take_stop_request(&mut self) -> bool {
        let asked = self.stop_request.swap(false, Ordering::SeqCst);
        if asked {
            self.stop();
        }
        asked
    }

    fn check_len(&self, q: &[f64]) -> Result<(), ArmError> {
        if q.len() == self.model.joints() {
            Ok(())
        } else {
            Err(ArmError::Mode(format!(
                "expected {} joint values, got {}",
                self.model.joints(),
                q.len()
            )))
        }
    }
}

impl Arm for SimArm {
    fn describe(&self) -> String {
        format!("sim {}", self.model.name())
    }

    fn state(&self) -> ArmState {
        ArmState {
            joints: self.q,
            velocities: self.v,
            moving: self.motion.is_some(),
            mode: self.mode,
            gripper: self.gripper,
            fault: None,
            vendor_pose: None,
        }
    }

    fn move_joints(&mut self, target: &[f64], speed: f64, accel: f64) -> Result<(), ArmError> {
        if self.take_stop_request() {
            // An e-stop raced with this command: the stop wins.
            return Err(ArmError::Mode("the arm was just stopped (e-stop)".into()));
        }
        self.check_len(target)?;
        if self.mode == ArmMode::Teach {
            return Err(ArmError::Mode(
                "teach mode is on: turn it off before commanding motion".into(),
            ));
        }
        let target = Joints::from_slice(target).map_err(|e| ArmError::Mode(e.to_string()))?;
        // Normalised profile: every joint moves q0 + d·s(t); s's speed and acceleration are
        // the largest that keep every joint within its own limits and the requested ones.
        let mut vs = f64::INFINITY;
        let mut as_ = f64::INFINITY;
        for ((&a, &b), lim) in self.q.iter().zip(target.iter()).zip(self.model.limits()) {
            let d = (b - a).abs();
            if d > 0.0 {
                vs = vs.min(speed.min(lim.speed) / d);
                as_ = as_.min(accel.min(lim.accel) / d);
            }
        }
        self.jog = None;
        self.mode = ArmMode::Position;
        if !vs.is_finite() {
            // Already there.
            self.motion = None;
            return Ok(());
        }
        self.motion = Some(Motion {
            start: self.q,
            target,
            t0: self.now,
            profile: Trapezoid::new(vs, as_),
        });
        Ok(())
    }

    fn stop(&mut self) {
        // A stop of an arm standing still changes nothing, and has nothing to confirm.
        let still = self.motion.is_none() && self.jog.is_none();
        if still && !self.stops.get().is_pending() {
            if self.mode != ArmMode::Teach {
                self.mode = ArmMode::Stopped;
            }
            return;
        }
        self.stops.ask();
        self.motion = None;
        self.jog = None;
        self.v = Joints::zeros(self.q.len());
        if self.mode != ArmMode::Teach {
            self.mode = ArmMode::Stopped;
        }
        self.stops.confirm("the simulated arm stopped at once");
    }

    fn jog(&mut self, velocities: &[f64]) -> Result<(), ArmError> {
        self.check_len(velocities)?;
        if self.mode == ArmMode::Teach {
            return Err(ArmError::Mode(
                "teach mode is on: turn it off before jogging".into(),
            ));
        }
        self.motion = None;
        if velocities.iter().all(|&v| v == 0.0) {
            self.jog = None;
            self.v = Joints::zeros(self.q.len());
            self.mode = ArmMode::Position;
        } else {
            self.jog =
                Some(Joints::from_slice(velocities).map_err(|e| ArmError::Mode(e.to_string()))?);
            self.mode = ArmMode::Jog;
        }
        Ok(())
    }

    fn stop_outcome(&self) -> StopOutcome {
        self.stops.get()
    }

    fn stop_handle(&self) -> Option<crate::arm::StopHandle> {
        Some(Arc::new(SimStop {
            request: self.stop_request.clone(),
            stops: self.stops.clone(),
        }))
    }

    fn acknowledge(&mut self) {
        self.stops.acknowledge();
    }

    fn tick(&mut self, now: f64) {
        // A stop from the e-stop line first: the arm does not advance past it.
        let _ = self.take_stop_request();
        let dt = (now - self.now).max(0.0);
        self.now = now;
        if let Some(m) = &self.motion {
            let (s, ds) = m.profile.at(now - m.t0);
            if s >= 1.0 {
                self.q = m.target;
                self.v = Joints::zeros(self.q.len());
                self.motion = None;
            } else {
                for i in 0..self.q.len() {
                    let d = m.target[i] - m.start[i];
                    self.q.as_mut_slice()[i] = m.start[i] + d * s;
                    self.v.as_mut_slice()[i] = d * ds;
                }
            }
        }
        if let Some(vel) = self.jog {
            for (i, lim) in self.model.limits().iter().enumerate() {
                let next = self.q[i] + vel[i] * dt;
                // A jog stops at the limit rather than passing it.
                self.q.as_mut_slice()[i] = next.clamp(lim.min, lim.max);
                self.v.as_mut_slice()[i] = if next == self.q[i] { vel[i] } else { 0.0 };
            }
        }
        if self.gripper == GripperState::Moving && now >= self.gripper_until {
            self.gripper = self.gripper_goal;
        }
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

impl GripperDrive for SimArm {
    fn grip(&mut self, cmd: GripperCommand) -> Result<(), ArmError> {
        match cmd {
            GripperCommand::Stop => {
                self.gripper = GripperState::Stopped;
                self.gripper_goal = GripperState::Stopped;
            }
            GripperCommand::Open | GripperCommand::Close => {
                self.gripper_goal = cmd.goal();
                self.gripper = GripperState::Moving;
                self.gripper_until = self.now + self.dwell;
                if self.dwell == 0.0 {
                    self.gripper = self.gripper_goal;
                }
            }
        }
        Ok(())
    }
}

impl FreeDrive for SimArm {
    fn set_teach(&mut self, on: bool) -> Result<(), ArmError> {
        self.motion = None;
        self.jog = None;
        self.v = Joints::zeros(self.q.len());
        self.mode = if on {
            ArmMode::Teach
        } else {
            ArmMode::Position
        };
        Ok(())
    }
}

impl HandGuide for SimArm {
    fn set_joints_free(&mut self, q: &[f64]) -> Result<(), ArmError> {
        self.check_len(q)?;
        if self.mode != ArmMode::Teach {
            return Err(ArmError::Mode(
                "joints can be moved by hand only in teach mode (arm.teach(true))".into(),
            ));
        }
        self.q = Joints::from_slice(q).map_err(|e| ArmError::Mode(e.to_string()))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kin::load::load_robot;

    fn arm() -> SimArm {
        let m = Arc::new(load_robot("lite6").unwrap());
        SimArm::new(m, Joints::zeros(6))
    }

    #[test]
    fn trapezoid_reaches_one_and_respects_limits() {
        for (v, a) in [(1.0, 2.0), (10.0, 2.0), (0.5, 100.0)] {
            let p = Trapezoid::new(v, a);
            let (s, ds) = p.at(p.duration());
            assert_eq!((s, ds), (1.0, 0.0));
            let mut prev = 0.0;
            for k in 1..=1000 {
                let (s, ds) = p.at(p.duration() * k as f64 / 1000.0);
                assert!(s >= prev - 1e-12 && ds <= v + 1e-12);
                prev = s;
            }
        }
    }

    #[test]
    fn move_arrives_together_within_limits() {
        let mut a = arm();
        let target = [1.0, 0.5, 0.8, -1.0, 0.3, 2.0];
        a.move_joints(&target, 1.0, 5.0).unwrap();
        let mut t = 0.0;
        let mut max_v: f64 = 0.0;
        while a.state().moving && t < 30.0 {
            t += 0.01;
            a.tick(t);
            max_v = a
                .state()
                .velocities
                .iter()
                .fold(max_v, |m, v| m.max(v.abs()));
        }
        assert!(!a.state().moving);
        assert_eq!(a.state().joints.as_slice(), &target);
        assert!(max_v <= 1.0 + 1e-9, "{max_v}");
    }

    #[test]
    fn stop_halts_immediately_and_teach_blocks_motion() {
        let mut a = arm();
        a.move_joints(&[2.0, 0.0, 0.0, 0.0, 0.0, 0.0], 1.0, 5.0)
            .unwrap();
        a.tick(0.5);
        a.stop();
        let held = a.state().joints;
        a.tick(0.51);
        a.tick(1.0);
        assert_eq!(a.state().joints, held);
        assert_eq!(a.state().mode, ArmMode::Stopped);
        a.set_teach(true).unwrap();
        assert!(a.move_joints(&[0.0; 6], 1.0, 1.0).is_err());
        a.set_joints_free(&[0.1; 6]).unwrap();
        assert_eq!(a.state().joints.as_slice(), &[0.1; 6]);
    }

    #[test]
    fn gripper_dwell() {
        let mut a = arm();
        a.grip(GripperCommand::Close).unwrap();
        a.tick(1.0);
        assert_eq!(a.state().gripper, GripperState::Moving);
        a.tick(2.0);
        assert_eq!(a.state().gripper, GripperState::Closed);
    }
}

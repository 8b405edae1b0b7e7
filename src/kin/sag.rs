//! Gravity sag as a joint-space compliance model (robot config `[sag]`, or fitted from the arm
//! itself): every joint gives way by its compliance (rad per N·m) times the gravity torque it
//! carries — the links outboard of it (each link's mass at the middle of its segment between
//! two standard-DH frame origins), the gripper and the held payload at the tool point — on top
//! of a fixed zero offset:
//!
//! `q_real = q_cmd + offsets + C · τ(q_real)`
//!
//! The simulator places its arm with the robot's own model, so the real tool point is not where
//! FK of the commanded joints puts it; compensation uses a model fitted on the station (the
//! inverse is exact for this form: `q_cmd = q_real − offsets − C · τ(q_real)`).

use super::pose::Frame;
use super::{Joints, MAX_JOINTS, RobotModel};
use nalgebra::Vector3;

/// Standard gravity (m/s²), along −z of the world.
const G: f64 = 9.806_65;

pub use crate::config::sag::SagModel;

impl SagModel {
    /// The gravity torque each joint carries (N·m) with the arm at `q` (rad) and `payload_kg`
    /// held at the tool point.
    pub fn torques(&self, model: &RobotModel, q: &[f64], payload_kg: f64) -> Vec<f64> {
        let (tau, n) = self.torques_fixed(model, q, payload_kg);
        tau[..n].to_vec()
    }

    /// [`Self::torques`] without a heap allocation (the simulator and the safety layer ask for
    /// it at every tick and every sampled pose): the torques and how many joints they cover.
    fn torques_fixed(
        &self,
        model: &RobotModel,
        q: &[f64],
        payload_kg: f64,
    ) -> ([f64; MAX_JOINTS], usize) {
        let dh = model.dh();
        let n = q.len().min(dh.joints()).min(MAX_JOINTS);
        // Frame origins and joint axes: joint i turns about z of frame i − 1.
        let mut frames = [Frame::translation(0.0, 0.0, 0.0); MAX_JOINTS + 1];
        for (i, qi) in q.iter().take(n).enumerate() {
            frames[i + 1] = frames[i].mul(&dh.link(i, *qi));
        }
        let tool = model.at(frames[n].mul(dh.end()), super::EndPoint::Tool);
        // Point masses where they act (m) and their weights (N): link k at the middle of its
        // segment, the gripper and payload at the tool point (index n).
        let mut at = [Vector3::zeros(); MAX_JOINTS + 1];
        let mut weight = [Vector3::zeros(); MAX_JOINTS + 1];
        for k in 1..=n {
            at[k - 1] = (frames[k - 1].p + frames[k].p) / 2000.0;
            let m = self.link_masses_kg.get(k - 1).copied().unwrap_or(0.0);
            weight[k - 1] = Vector3::new(0.0, 0.0, -m * G);
        }
        at[n] = tool.p / 1000.0;
        weight[n] = Vector3::new(0.0, 0.0, -(self.tool_mass_kg + payload_kg.max(0.0)) * G);
        let mut tau = [0.0; MAX_JOINTS];
        for (i, t) in tau.iter_mut().enumerate().take(n) {
            let axis = frames[i].r.column(2).into_owned();
            let origin = frames[i].p / 1000.0;
            // Only what moves with joint i: links i+1.. (index ≥ i) and the tool.
            *t = (i..=n)
                .map(|k| axis.dot(&(at[k] - origin).cross(&weight[k])))
                .sum();
        }
        (tau, n)
    }

    /// The largest tool error (mm) over top-down reaches at height `z` (mm; a block's centre)
    /// in front of the base, 150 mm out to the arm's reach in 20 mm steps: how low an unaimed
    /// tool lands at worst, for messages.
    pub fn board_worst_mm(&self, model: &RobotModel, z: f64) -> f64 {
        let seed = model
            .pose("home")
            .unwrap_or_else(|| Joints::zeros(model.joints()));
        (0..=30)
            .filter_map(|k| {
                let r = 150.0 + 20.0 * k as f64;
                let target =
                    crate::kin::Pose::from_array([r, 0.0, z, std::f64::consts::PI, 0.0, 0.0])
                        .to_frame();
                let q = model
                    .ik(&target, super::EndPoint::Tool, seed.as_slice())
                    .ok()?;
                let q = *q.best()?;
                Some(self.tool_error_mm(model, q.as_slice(), 0.0))
            })
            .fold(0.0, f64::max)
    }

    /// How far each joint is off what it was told (rad) when the arm stands at `at` with
    /// `payload_kg` held: `offsets + C·τ(at)`.
    fn deflection(&self, model: &RobotModel, at: &[f64], payload_kg: f64) -> [f64; MAX_JOINTS] {
        let (tau, _) = self.torques_fixed(model, at, payload_kg);
        let mut d = [0.0; MAX_JOINTS];
        for (i, di) in d.iter_mut().enumerate().take(at.len().min(MAX_JOINTS)) {
            *di = self.offsets.get(i).copied().unwrap_or(0.0)
                + self.compliance.get(i).copied().unwrap_or(0.0) * tau[i];
        }
        d
    }

    /// The joints the arm really has (rad) when commanded to `q` with `payload_kg` held: a
    /// fixed point of `q + deflection(real)` (the deflection is small, so it converges in a few
    /// steps to far below a micro-radian; the iteration stops once a step changes nothing).
    pub fn real_joints(&self, model: &RobotModel, q: &[f64], payload_kg: f64) -> Joints {
        let n = q.len().min(MAX_JOINTS);
        let mut real = [0.0; MAX_JOINTS];
        real[..n].copy_from_slice(&q[..n]);
        for _ in 0..6 {
            let d = self.deflection(model, &real[..n], payload_kg);
            let mut moved = false;
            for i in 0..n {
                let next = q[i] + d[i];
                moved |= next != real[i];
                real[i] = next;
            }
            if !moved {
                break;
            }
        }
        Joints::from_slice(&real[..n]).unwrap_or_default()
    }

    /// The joints to command (rad) so that the arm really is at `real` with `payload_kg`
    /// held: `real − deflection(real)`, exact for this model, within the joints' limits: where
    /// `real` is within a deflection (milliradians) of a limit, the command is the limit and the
    /// arm really stops that little short of `real` (the safety layer would refuse a command past
    /// it, and the arm cannot go there).
    pub fn command_for(&self, model: &RobotModel, real: &[f64], payload_kg: f64) -> Joints {
        let d = self.deflection(model, real, payload_kg);
        let q: Vec<f64> = real
            .iter()
            .zip(&d)
            .enumerate()
            .map(|(i, (r, di))| {
                let c = r - di;
                match model.limits().get(i) {
                    Some(l) => c.clamp(l.min, l.max),
                    None => c,
                }
            })
            .collect();
        Joints::from_slice(&q).unwrap_or_default()
    }

    /// Where the tool point really is (world, mm) for commanded joints `q` with `payload_kg`
    /// held: FK of the real joints.
    pub fn real_tool(
        &self,
        model: &RobotModel,
        q: &[f64],
        payload_kg: f64,
    ) -> Result<Frame, super::JointsError> {
        let real = self.real_joints(model, q, payload_kg);
        model.fk(super::FkMethod::Pox, real.as_slice(), super::EndPoint::Tool)
    }

    /// How far (mm) the real tool point is from FK's at commanded joints `q`.
    pub fn tool_error_mm(&self, model: &RobotModel, q: &[f64], payload_kg: f64) -> f64 {
        let nominal = model.fk(super::FkMethod::Pox, q, super::EndPoint::Tool);
        match (nominal, self.real_tool(model, q, payload_kg)) {
            (Ok(a), Ok(b)) => (a.p - b.p).norm(),
            _ => f64::NAN,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::SagModel;
    use crate::kin::load::load_robot;
    use crate::kin::{EndPoint, FkMethod};

    #[test]
    fn a_command_near_a_joint_limit_stays_within_it() {
        let m = crate::kin::load::load_robot("lite6").unwrap();
        let sag = SagModel {
            offsets: vec![0.0, 0.0, 0.0, -0.002, 0.0, 0.0],
            ..m.sag().unwrap().clone()
        };
        let mut real = m.pose("home").unwrap().to_vec();
        real[3] = m.limits()[3].max - 1e-4;
        let cmd = sag.command_for(&m, &real, 0.0);
        assert_eq!(cmd.as_slice()[3], m.limits()[3].max, "{cmd:?}");
        assert!(m.check_limits(cmd.as_slice(), 0.0).is_ok());
    }

    #[test]
    fn the_arm_sags_more_the_farther_it_reaches_and_the_inverse_is_exact() {
        let m = load_robot("lite6").unwrap();
        let sag = m.sag().expect("the Lite 6 config has [sag]").clone();
        let down = |x: f64, y: f64, z: f64| {
            let target = crate::kin::Pose {
                x,
                y,
                z,
                roll: std::f64::consts::PI,
                pitch: 0.0,
                yaw: 0.0,
            }
            .to_frame();
            *m.ik(&target, EndPoint::Tool, m.pose("home").unwrap().as_slice())
                .unwrap()
                .best()
                .unwrap()
        };
        let near = sag.tool_error_mm(&m, down(200.0, 0.0, 50.0).as_slice(), 0.0);
        let far = sag.tool_error_mm(&m, down(380.0, 100.0, 30.0).as_slice(), 0.0);
        eprintln!("Lite 6 sag: {near:.2} mm at (200, 0, 50), {far:.2} mm at (380, 100, 30)");
        assert!(near > 0.5 && near < far && far > 2.0 && far < 15.0);
        // Commanding the inverse puts the real arm exactly where it was asked to be.
        let want = down(350.0, -150.0, 40.0);
        let cmd = sag.command_for(&m, want.as_slice(), 0.03);
        let real = sag.real_joints(&m, cmd.as_slice(), 0.03);
        let a = m
            .fk(FkMethod::Pox, want.as_slice(), EndPoint::Tool)
            .unwrap()
            .p;
        let b = m
            .fk(FkMethod::Pox, real.as_slice(), EndPoint::Tool)
            .unwrap()
            .p;
        assert!((a - b).norm() < 1e-6, "{} mm", (a - b).norm());
        // The tool goes down, not up.
        let q = down(400.0, 0.0, 30.0);
        let r = sag.real_joints(&m, q.as_slice(), 0.0);
        let za = m
            .fk(FkMethod::Pox, q.as_slice(), EndPoint::Tool)
            .unwrap()
            .p
            .z;
        let zb = m
            .fk(FkMethod::Pox, r.as_slice(), EndPoint::Tool)
            .unwrap()
            .p
            .z;
        assert!(zb < za, "{zb} vs {za}");
    }

    #[test]
    fn the_rx200_sags_tens_of_millimetres_at_full_stretch() {
        let m = load_robot("rx200").unwrap();
        let sag = m.sag().expect("the RX200 config has [sag]").clone();
        // Stretched out level: shoulder forward, elbow straight.
        let q = [0.0, 1.2, -1.1, 0.0, 0.0];
        let e = sag.tool_error_mm(&m, &q, 0.0);
        eprintln!("RX200 sag at full stretch: {e:.1} mm");
        assert!(e > 15.0 && e < 60.0, "{e} mm");
    }
}

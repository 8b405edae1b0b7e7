//! The `[servos]` table of a Dynamixel arm's config (`config/arm/rx200.toml`): which servo ID
//! drives which joint, its model, direction (Drive Mode bit 0), its shadow, the position limits
//! in ticks and the offset between the servo's zero and the kinematic zero (seed 001's
//! "SERVO OFFSETS"), and the gripper as Interbotix drives it (PWM, horn-and-arm fingers).
//! Angles in the file are degrees where the name says `_deg`; everything else is rad, mm, ms.

use super::BadValue;
use super::dynamixel::{CENTRE_TICK, TICK_RAD, model_number};
use serde::Deserialize;

/// One arm joint's servo (and its shadow, if the joint has two).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointServo {
    /// Servo ID (1..=252).
    pub id: u8,
    /// A second servo on the same joint that obeys this ID's writes (Secondary ID) and
    /// answers reads on its own ID.
    #[serde(default)]
    pub shadow: Option<u8>,
    /// Model name ("XM430-W350", "XL430-W250").
    pub model: String,
    /// Drive Mode bit 0 (reverse) for this servo; a shadow takes the opposite.
    #[serde(default)]
    pub reverse: bool,
    /// Min and Max Position Limit (ticks, 0..=4095).
    pub ticks: [i32; 2],
    /// The kinematic joint angle at the servo's centre tick 2048 (degrees): the servo offset.
    #[serde(default)]
    pub offset_deg: f64,
}

/// The gripper's servo.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperServo {
    /// Servo ID.
    pub id: u8,
    /// Model name.
    pub model: String,
    /// Drive Mode bit 0.
    #[serde(default)]
    pub reverse: bool,
    /// The PWM it is driven with to open (+) and close (−) (Interbotix's gripper pressure;
    /// 0..=885).
    pub pwm: i32,
    /// Horn radius (mm) and arm length (mm) of the linkage from the horn to a finger.
    pub horn_radius_mm: f64,
    /// See `horn_radius_mm`.
    pub arm_length_mm: f64,
    /// One finger's distance from the centre, closed and open (mm): the driver stops the
    /// PWM at these, as Interbotix's SDK does.
    pub finger_mm: [f64; 2],
}

/// The `[servos]` table.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoLayout {
    /// Bus speed (baud).
    pub baud: u32,
    /// One entry per arm joint, base first.
    pub joints: Vec<JointServo>,
    /// The gripper.
    pub gripper: GripperServo,
    /// Shoulder and shadow further apart than this is a fault (degrees).
    #[serde(default = "default_shadow_tolerance")]
    pub shadow_tolerance_deg: f64,
}

fn default_shadow_tolerance() -> f64 {
    3.0
}

impl JointServo {
    /// The servo's offset (rad).
    pub fn offset(&self) -> f64 {
        self.offset_deg.to_radians()
    }
    /// Joint angle (rad) → goal ticks (not clamped).
    pub fn ticks_for(&self, q: f64) -> i32 {
        CENTRE_TICK + ((q - self.offset()) / TICK_RAD).round() as i32
    }
    /// Present ticks → joint angle (rad).
    pub fn angle_of(&self, ticks: i32) -> f64 {
        (ticks - CENTRE_TICK) as f64 * TICK_RAD + self.offset()
    }
}

impl GripperServo {
    /// One finger's distance from the centre (mm) at horn angle `theta` (rad from the centre
    /// tick): the horn's crank and the arm to the finger's slide (Interbotix's conversion).
    pub fn finger_at(&self, theta: f64) -> f64 {
        let r = self.horn_radius_mm;
        let a1 = r * theta.sin();
        let c = r * theta.cos();
        a1 + (self.arm_length_mm.powi(2) - c * c).max(0.0).sqrt()
    }
    /// The horn angle (rad) that puts a finger at `finger` mm (bisection over the crank's
    /// monotone half turn).
    pub fn angle_for(&self, finger: f64) -> f64 {
        let (mut lo, mut hi) = (-std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.finger_at(mid) < finger {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
    /// The jaws' opening (mm) at present ticks.
    pub fn width_at(&self, ticks: i32) -> f64 {
        2.0 * self.finger_at((ticks - CENTRE_TICK) as f64 * TICK_RAD)
    }
    /// The ticks at the closed and open finger limits.
    pub fn tick_limits(&self) -> (i32, i32) {
        let t = |f: f64| CENTRE_TICK + (self.angle_for(f) / TICK_RAD).round() as i32;
        (t(self.finger_mm[0]), t(self.finger_mm[1]))
    }
}

impl ServoLayout {
    /// Every servo ID with its model number, joints first, then the gripper (the order the
    /// driver reads them in).
    pub fn all_ids(&self) -> Vec<u8> {
        let mut ids = Vec::new();
        for j in &self.joints {
            ids.push(j.id);
            ids.extend(j.shadow);
        }
        ids.push(self.gripper.id);
        ids
    }

    /// Checks the table against the robot's joints and limits (rad): IDs distinct and valid,
    /// models known, tick limits inside 0..=4095 and covering the joint's limits.
    pub fn check(&self, joints: usize, limits: &[(f64, f64)]) -> Result<(), BadValue> {
        if self.joints.len() != joints {
            return Err(BadValue(format!(
                "joints: {} servos listed for a {joints}-joint arm (one entry per joint, base first)",
                self.joints.len()
            )));
        }
        if !(9600..=4_500_000).contains(&self.baud) {
            return Err(BadValue(format!(
                "baud = {}: a Dynamixel bus runs at 9600 to 4500000",
                self.baud
            )));
        }
        let mut seen = std::collections::BTreeSet::new();
        for id in self.all_ids() {
            if !(1..=252).contains(&id) {
                return Err(BadValue(format!("servo ID {id}: IDs are 1 to 252")));
            }
            if !seen.insert(id) {
                return Err(BadValue(format!("servo ID {id} is listed twice")));
            }
        }
        for (i, j) in self.joints.iter().enumerate() {
            if model_number(&j.model).is_none() {
                return Err(BadValue(format!(
                    "joints[{i}].model = {:?}: say \"XM430-W350\" or \"XL430-W250\"",
                    j.model
                )));
            }
            let [lo, hi] = j.ticks;
            if !(0..=4095).contains(&lo) || !(0..=4095).contains(&hi) || lo >= hi {
                return Err(BadValue(format!(
                    "joints[{i}].ticks = [{lo}, {hi}]: two ticks in 0..=4095, the smaller first"
                )));
            }
            if !(j.offset_deg.is_finite() && j.offset_deg.abs() <= 180.0) {
                return Err(BadValue(format!(
                    "joints[{i}].offset_deg = {}: degrees within ±180",
                    j.offset_deg
                )));
            }
            if let Some(&(qlo, qhi)) = limits.get(i) {
                // The joint's limits must be reachable by the servo (one tick of rounding).
                let (tlo, thi) = (j.ticks_for(qlo), j.ticks_for(qhi));
                if tlo < lo - 1 || thi > hi + 1 {
                    return Err(BadValue(format!(
                        "joints[{i}]: the joint's limits [{:.2}°, {:.2}°] need ticks [{tlo}, {thi}], outside the servo's [{lo}, {hi}]; narrow position_limits or widen ticks",
                        qlo.to_degrees(),
                        qhi.to_degrees()
                    )));
                }
            }
        }
        let g = &self.gripper;
        if model_number(&g.model).is_none() {
            return Err(BadValue(format!(
                "gripper.model = {:?}: say \"XM430-W350\" or \"XL430-W250\"",
                g.model
            )));
        }
        if !(1..=885).contains(&g.pwm) {
            return Err(BadValue(format!("gripper.pwm = {}: 1 to 885", g.pwm)));
        }
        if !(g.horn_radius_mm > 0.0
            && g.arm_length_mm > g.horn_radius_mm
            && g.arm_length_mm < 200.0)
        {
            return Err(BadValue(format!(
                "gripper: horn_radius_mm = {} and arm_length_mm = {}: positive, the arm longer than the horn",
                g.horn_radius_mm, g.arm_length_mm
            )));
        }
        let (fmin, fmax) = (
            g.finger_at(-std::f64::consts::FRAC_PI_2),
            g.finger_at(std::f64::consts::FRAC_PI_2),
        );
        let [f0, f1] = g.finger_mm;
        if !(f0 > fmin && f1 < fmax && f0 < f1) {
            return Err(BadValue(format!(
                "gripper.finger_mm = [{f0}, {f1}]: the linkage reaches {fmin:.1} to {fmax:.1} mm; give closed < open inside it"
            )));
        }
        if !(self.shadow_tolerance_deg > 0.0 && self.shadow_tolerance_deg < 45.0) {
            return Err(BadValue(format!(
                "shadow_tolerance_deg = {}: degrees above 0 and below 45",
                self.shadow_tolerance_deg
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gripper() -> GripperServo {
        GripperServo {
            id: 7,
            model: "XL430-W250".into(),
            reverse: false,
            pwm: 350,
            horn_radius_mm: 14.0,
            arm_length_mm: 24.0,
            finger_mm: [15.0, 37.0],
        }
    }

    #[test]
    fn finger_linkage_inverts() {
        let g = gripper();
        for f in [15.0, 20.0, 30.0, 37.0] {
            assert!((g.finger_at(g.angle_for(f)) - f).abs() < 1e-9);
        }
        let (lo, hi) = g.tick_limits();
        assert!(lo < hi);
        assert!((g.width_at(lo) - 30.0).abs() < 0.1, "{}", g.width_at(lo));
        assert!((g.width_at(hi) - 74.0).abs() < 0.1, "{}", g.width_at(hi));
    }

    #[test]
    fn ticks_and_angles_invert_with_an_offset() {
        let j = JointServo {
            id: 2,
            shadow: Some(3),
            model: "XM430-W350".into(),
            reverse: false,
            ticks: [819, 3333],
            offset_deg: -74.14,
        };
        for q in [-1.0, 0.0, 0.3, 1.2] {
            assert!((j.angle_of(j.ticks_for(q)) - q).abs() <= TICK_RAD / 2.0 + 1e-12);
        }
        assert_eq!(j.ticks_for((-74.14f64).to_radians()), 2048);
    }
}

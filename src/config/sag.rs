//! The `[sag]` table of a robot config (or a fitted `sag.json`): how far each joint gives way
//! under gravity, its zero offsets and the masses that load it, with the ranges each must
//! keep. The model's math (torques, real joints, compensation) is `kin::sag`'s.
use super::BadValue;

/// The model's parameters.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SagModel {
    /// How far each joint gives way per N·m of gravity torque (rad/(N·m)).
    pub compliance: Vec<f64>,
    /// A fixed error of each joint's zero (rad), added to every commanded angle.
    #[serde(default)]
    pub offsets: Vec<f64>,
    /// Each link's mass (kg): link i runs from DH frame i−1 to frame i.
    pub link_masses_kg: Vec<f64>,
    /// The gripper's mass at the tool point (kg).
    pub tool_mass_kg: f64,
}

impl SagModel {
    /// Checks the lengths against a chain of `joints` joints and every value's range.
    pub fn check(&self, joints: usize) -> Result<(), BadValue> {
        for (key, v) in [
            ("compliance", &self.compliance),
            ("link_masses_kg", &self.link_masses_kg),
        ] {
            if v.len() != joints {
                return Err(BadValue(format!(
                    "{key} has {} values, the robot has {joints} joints",
                    v.len()
                )));
            }
        }
        if !self.offsets.is_empty() && self.offsets.len() != joints {
            return Err(BadValue(format!(
                "offsets has {} values, the robot has {joints} joints (or leave it out)",
                self.offsets.len()
            )));
        }
        for (i, c) in self.compliance.iter().enumerate() {
            if !(c.is_finite() && (0.0..1.0).contains(c)) {
                return Err(BadValue(format!(
                    "compliance[{i}] = {c}: rad per N·m, 0 (stiff) up to below 1"
                )));
            }
        }
        for (i, o) in self.offsets.iter().enumerate() {
            if !(o.is_finite() && o.abs() < 0.2) {
                return Err(BadValue(format!("offsets[{i}] = {o} rad: within ±0.2 rad")));
            }
        }
        for (i, m) in self
            .link_masses_kg
            .iter()
            .chain([&self.tool_mass_kg])
            .enumerate()
        {
            if !(m.is_finite() && (0.0..50.0).contains(m)) {
                return Err(BadValue(format!("mass {i} = {m} kg: 0 up to 50 kg")));
            }
        }
        Ok(())
    }
}

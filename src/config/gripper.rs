//! The gripper's geometry (`[gripper]` of `config/arm/*.toml`): how wide it opens and the boxes
//! of its fingers and palm, for the simulator's grasps and collisions and for scripts that must
//! know how far the open jaws reach (`config.robot.gripper`). Units: mm.

use super::BadValue;
use serde::Deserialize;

/// The `[gripper]` table, as written.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gripper {
    /// Full stroke: the widest piece the jaws take (mm).
    pub stroke_mm: f64,
    /// A finger's thickness across the jaws (mm).
    pub finger_thick_mm: f64,
    /// A finger's width along the jaws' faces (mm).
    pub finger_wide_mm: f64,
    /// How far the fingertips reach past the grasp point along the tool's z (mm).
    pub finger_tip_mm: f64,
    /// A finger's length from its tip up to the palm (mm).
    pub finger_len_mm: f64,
    /// The palm, from the fingers' root up to the flange (mm along the tool's z).
    pub palm_len_mm: f64,
    /// The palm's size along the jaws' faces (tool x, mm).
    pub palm_depth_mm: f64,
    /// The palm's size across the jaws (tool y, mm): at least the open fingers' span.
    pub palm_width_mm: f64,
}

impl Gripper {
    /// Checks every dimension: finite and positive (the tip may be 0), fingers longer than the
    /// tip reaches.
    pub fn check(&self) -> Result<(), BadValue> {
        let fields = [
            ("stroke_mm", self.stroke_mm),
            ("finger_thick_mm", self.finger_thick_mm),
            ("finger_wide_mm", self.finger_wide_mm),
            ("finger_len_mm", self.finger_len_mm),
            ("palm_len_mm", self.palm_len_mm),
            ("palm_depth_mm", self.palm_depth_mm),
            ("palm_width_mm", self.palm_width_mm),
        ];
        for (key, v) in fields {
            if !(v.is_finite() && v > 0.0 && v < 1000.0) {
                return Err(BadValue(format!(
                    "{key} = {v}: a length in mm, above 0 and below 1000"
                )));
            }
        }
        if !(self.finger_tip_mm.is_finite()
            && self.finger_tip_mm >= 0.0
            && self.finger_tip_mm < self.finger_len_mm)
        {
            return Err(BadValue(format!(
                "finger_tip_mm = {}: 0 or more and shorter than the fingers ({} mm)",
                self.finger_tip_mm, self.finger_len_mm
            )));
        }
        Ok(())
    }
}

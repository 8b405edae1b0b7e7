//! Where a top-down grasp is possible: the tool pointing straight down at (x, y, z), at any
//! wrist yaw, within the joint limits. Pick-and-place checks a target with it before the arm
//! moves; `armlab reach` maps it over the board.

use super::model::{EndPoint, RobotModel};
use super::pose::Pose;

/// The tool pose of a top-down grasp at (x, y, z) mm with the jaws' yaw `yaw` (rad).
pub fn top_down(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    Pose {
        x,
        y,
        z,
        roll: std::f64::consts::PI,
        pitch: 0.0,
        yaw,
    }
}

/// No wrist yaw gives a top-down grasp at a point.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "no top-down grasp at ({x:.1}, {y:.1}, {z:.1}) mm, {r:.0} mm from the base, at any wrist yaw: {last}"
)]
pub struct NoTopDownGrasp {
    /// The point (mm).
    pub x: f64,
    /// The point (mm).
    pub y: f64,
    /// The point (mm).
    pub z: f64,
    /// Its distance from the base axis (mm).
    pub r: f64,
    /// Why the last yaw tried failed.
    pub last: String,
}

/// Ok(a yaw that works) if a top-down grasp at (x, y, z) has an IK solution within the joint
/// limits (yaws tried every 15°); otherwise why not.
pub fn top_down_reachable(
    model: &RobotModel,
    x: f64,
    y: f64,
    z: f64,
) -> Result<f64, NoTopDownGrasp> {
    let seed = model
        .pose("home")
        .unwrap_or_else(|| super::Joints::zeros(model.joints()));
    let mut last = String::new();
    for k in 0..24 {
        let yaw = (k as f64 * 15.0).to_radians();
        match model.ik_any(&top_down(x, y, z, yaw).to_frame(), EndPoint::Tool, &seed) {
            Ok(_) => return Ok(yaw),
            Err(e) => last = e.to_string(),
        }
    }
    let r = (x * x + y * y).sqrt();
    Err(NoTopDownGrasp { x, y, z, r, last })
}

/// Reachability on a grid: rows from y_max down to y_min, columns from x_min to x_max, every
/// `step` mm, at height `z`.
pub fn reach_map(
    model: &RobotModel,
    x: [f64; 2],
    y: [f64; 2],
    z: f64,
    step: f64,
) -> Vec<Vec<bool>> {
    let nx = ((x[1] - x[0]) / step).floor() as usize + 1;
    let ny = ((y[1] - y[0]) / step).floor() as usize + 1;
    (0..ny)
        .map(|j| {
            let yy = y[1] - j as f64 * step;
            (0..nx)
                .map(|i| top_down_reachable(model, x[0] + i as f64 * step, yy, z).is_ok())
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lite6_reaches_the_middle_of_the_board_but_not_its_far_corner() {
        let m = crate::kin::load::load_robot("lite6").unwrap();
        assert!(top_down_reachable(&m, 250.0, 0.0, 19.0).is_ok());
        let e = top_down_reachable(&m, 450.0, 450.0, 19.0).unwrap_err();
        assert!(e.to_string().contains("636 mm from the base"), "{e}");
    }
}

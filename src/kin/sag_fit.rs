//! The arm's sag model as fitted from the arm itself (`sag.json`) and the pieces of the fit
//! that only need the arm: where a tool-fixed point is under a candidate model, and the
//! model of a parameter vector. The fit itself, jointly with the camera and the depth above the
//! board, is `crate::vision::volume`'s.
//!
//! The model is [`super::sag::SagModel`]'s: a zero offset and a compliance per joint, with the
//! link masses of the robot config held fixed; every parameter is pulled a little toward zero
//! so that one the poses cannot see, such as the base joint's compliance, stays at zero
//! instead of wandering.

use super::RobotModel;
use super::sag::SagModel;
use nalgebra::{DVector, Vector3};

/// The fit and how well it explains the poses.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SagFit {
    /// The fitted model.
    pub model: SagModel,
    /// The point's offset in the tool frame (mm).
    pub point_in_tool: [f64; 3],
    /// RMS and largest distance (mm) between the seen points and the nominal FK's (no model).
    pub before_rms_mm: f64,
    /// The largest of those (mm).
    pub before_max_mm: f64,
    /// RMS distance (mm) between the seen points and the fitted model's prediction.
    pub rms_mm: f64,
    /// The largest of those (mm).
    pub max_mm: f64,
    /// RMS distance (mm) of each pose from a fit made without it.
    pub leave_out_rms_mm: f64,
    /// Each pose's distance from the fit (mm), in order.
    pub residuals_mm: Vec<f64>,
    /// Poses used.
    pub poses: usize,
    /// The depth above the board's range scale `s` fitted with it (the camera reads
    /// `z + s·(z − z_board)`; 0 in a file from before it was fitted).
    #[serde(default)]
    pub depth_scale: f64,
}

/// The fewest poses a fit takes.
pub const MIN_POSES: usize = 12;

/// How strongly each parameter is pulled toward zero, relative to a millimetre of residual:
/// a millimetre per this much offset (rad) or compliance (rad/(N·m)).
pub const PRIOR_SCALE: f64 = 0.05;

/// Where the tool-fixed point is (mm, world) for commanded joints `q` under `model`.
pub fn predict(
    robot: &RobotModel,
    model: &SagModel,
    q: &[f64],
    point: &Vector3<f64>,
) -> Vector3<f64> {
    match model.real_tool(robot, q, 0.0) {
        Ok(t) => t.apply(point),
        Err(_) => Vector3::repeat(f64::NAN),
    }
}

/// The model with parameters `p` (offsets then compliances) on the robot's masses.
pub fn with_params(base: &SagModel, p: &DVector<f64>, n: usize) -> SagModel {
    SagModel {
        offsets: (0..n).map(|i| p[i]).collect(),
        compliance: (0..n).map(|i| p[n + i].max(0.0)).collect(),
        ..base.clone()
    }
}

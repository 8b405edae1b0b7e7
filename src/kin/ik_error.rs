//! Why IK found no solution: shared by the closed-form and the numeric solvers.

use super::JointsError;
use super::model::LimitViolation;

/// Why IK found no solution.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The target is farther than (or closer than) the arm can reach.
    #[error(
        "out of reach: the wrist centre would be {distance:.2} mm from the shoulder, the arm reaches {min:.2} to {max:.2} mm"
    )]
    OutOfReach {
        /// Distance asked for (mm).
        distance: f64,
        /// Closest reachable (mm).
        min: f64,
        /// Farthest reachable (mm).
        max: f64,
    },
    /// Every branch needs a joint outside its limits; the first branch's violation is shown.
    #[error("no solution within the joint limits: {0}")]
    JointLimits(LimitViolation),
    /// A singular target the solver cannot resolve.
    #[error("singular target: {0}")]
    Singular(String),
    /// The orientation cannot be taken by this arm (5-DOF arms).
    #[error("orientation not reachable: {0}")]
    Orientation(String),
    /// Numeric IK stopped short.
    #[error(
        "did not converge after {iterations} iterations from {starts} starts: position error {position_mm:.4} mm, orientation error {rotation_deg:.4}°"
    )]
    NotConverged {
        /// Iterations used in all.
        iterations: usize,
        /// Start configurations tried.
        starts: usize,
        /// Best remaining position error (mm).
        position_mm: f64,
        /// Best remaining orientation error (deg).
        rotation_deg: f64,
    },
    /// The target has NaN or infinite entries.
    #[error("the target pose is not finite: {0}")]
    BadTarget(String),
    /// This robot's geometry has no closed form; use numeric IK.
    #[error("no closed-form IK for this geometry ({0}); use the numeric solver")]
    NoClosedForm(String),
    /// Seed of the wrong length.
    #[error("seed: {0}")]
    Seed(#[from] JointsError),
}

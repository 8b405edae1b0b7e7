//! Kinematics: pure math on fixed-size types, no I/O (mm and rad).
//!
//! - [`pose`]: rigid transforms, roll-pitch-yaw, rotation distances.
//! - [`body`]: the arm's links and gripper as solids at a joint vector (camera and masks).
//! - [`dh`]: standard and modified DH chains, and the firmware's flat list.
//! - [`pox`]: product of exponentials.
//! - [`subproblems`]: Paden–Kahan subproblems.
//! - [`ik`]: closed-form IK (spherical-wrist 6R like the Lite 6, planar 5R like the RX200).
//! - [`numeric`]: damped least-squares IK with joint limits.
//! - [`sag`]: gravity sag as joint compliance: the real joints for commanded ones, and back.
//! - [`sag_fit`]: fitting that model from measured points on the arm itself.
//! - [`trig`]: fast branch-free sine and cosine for the FK loop.
//! - [`urdf`]: URDF-style joint-origin chains (the controller's kinematic calibration).
//! - [`model`]: a robot built from its config: chains, limits, tool, IK structure.

pub mod body;
pub mod dh;
pub mod ik;
pub mod ik_error;
pub mod load;
pub mod model;
pub mod numeric;
pub mod pose;
pub mod pox;
pub mod reach;
pub mod sag;
pub mod sag_fit;
pub mod structure;
pub mod subproblems;
pub mod trig;
pub mod urdf;
pub mod wrist_reach;

pub use model::{EndPoint, FkMethod, RobotModel};
pub use pose::{Frame, Pose};

/// The most joints any chain may have (the firmware's DH list is sized for the 7-axis xArm7).
pub const MAX_JOINTS: usize = 7;

/// A joint vector of up to [`MAX_JOINTS`] angles (rad), stored inline so that IK and FK
/// results never allocate.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Joints {
    n: usize,
    q: [f64; MAX_JOINTS],
}

impl Joints {
    /// From a slice of 1 to [`MAX_JOINTS`] angles (rad).
    pub fn from_slice(q: &[f64]) -> Result<Joints, JointsError> {
        if q.is_empty() || q.len() > MAX_JOINTS {
            return Err(JointsError {
                expected: MAX_JOINTS,
                got: q.len(),
            });
        }
        let mut out = Joints {
            n: q.len(),
            q: [0.0; MAX_JOINTS],
        };
        out.q[..q.len()].copy_from_slice(q);
        Ok(out)
    }

    /// `n` zeros.
    pub fn zeros(n: usize) -> Joints {
        Joints {
            n: n.min(MAX_JOINTS),
            q: [0.0; MAX_JOINTS],
        }
    }

    /// The angles as a slice.
    pub fn as_slice(&self) -> &[f64] {
        &self.q[..self.n]
    }

    /// The angles as a mutable slice.
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.q[..self.n]
    }

    /// The angles as a `Vec` (for JSON and Lua).
    pub fn to_vec(&self) -> Vec<f64> {
        self.as_slice().to_vec()
    }
}

impl std::ops::Deref for Joints {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

/// A kinematic model that cannot be built as given (rows, screws, a chain of the wrong
/// length, a controller's parameters that do not parse): the words name the part, quote the
/// value and say what to give.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ModelError(pub String);

/// A joint vector of the wrong length.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("expected {expected} joint angles, got {got}")]
pub struct JointsError {
    /// How many the chain has.
    pub expected: usize,
    /// How many were given.
    pub got: usize,
}

impl JointsError {
    /// `Ok` if `q` has exactly `n` values.
    #[inline]
    pub fn check(q: &[f64], n: usize) -> Result<(), JointsError> {
        if q.len() == n {
            Ok(())
        } else {
            Err(JointsError {
                expected: n,
                got: q.len(),
            })
        }
    }
}

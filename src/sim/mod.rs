//! The simulated workcell: tags drawn from the AprilTag library, and the renderer of what the
//! camera sees.

pub mod noise;
pub mod render;
pub mod tags;

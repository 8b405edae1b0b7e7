//! The simulated workcell: the pieces and what the gripper does to them, tags drawn from the
//! AprilTag library, and the renderer of what the camera sees.

pub mod noise;
pub mod obb;
pub mod piece;
pub mod render;
pub mod scenes;
pub mod shapes;
pub mod tags;
pub mod tiles;
pub mod world;

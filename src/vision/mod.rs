//! Vision: tag detection, extrinsics from tags, pixel ↔ world.

pub mod extrinsics;
pub mod geometry;
pub mod overlay;
pub mod tags;
pub mod workspace;

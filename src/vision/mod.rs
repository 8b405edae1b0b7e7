//! Vision: tag detection, extrinsics from tags, pixel ↔ world, block detection, the arm's mask.

pub mod arm_mask;
pub mod blocks;
pub mod error;
pub mod evaluate;
pub mod extrinsics;
pub mod geometry;
pub mod intrinsics;
pub mod overlay;
pub mod sweep;
pub mod tag_code;
pub mod tag_edges;
pub mod tag_tracker;
pub mod tags;
pub mod volume;
pub mod workspace;

//! One piece of the simulated workcell: its colour, shape and size, where it stands and its
//! yaw, and the geometry the world's physics asks of it (its box, its top, its footprint).

use super::obb::Obb;
use super::shapes::Shape;
use crate::config::pieces::{Colour, Cubes};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// One piece on the board (or in the gripper).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Piece {
    /// Stable id (1, 2, …).
    pub id: u32,
    /// Its colour.
    pub colour: Colour,
    /// The shape.
    pub shape: Shape,
    /// Size (mm): a cube's side, the characteristic size of other shapes.
    pub size: f64,
    /// Centre of its footprint on what it stands on (mm).
    pub base: [f64; 3],
    /// Rotation about z (rad).
    pub yaw: f64,
}

impl Piece {
    /// Its bounding box.
    pub fn obb(&self) -> Obb {
        let [hx, hy, h] = self.shape.extents(self.size);
        Obb {
            centre: Vector3::new(self.base[0], self.base[1], self.base[2] + h / 2.0),
            axes: yaw_matrix(self.yaw),
            half: Vector3::new(hx, hy, h / 2.0),
        }
    }

    /// Height of its top above its base (mm).
    pub fn height(&self) -> f64 {
        self.shape.extents(self.size)[2]
    }

    /// The z of its top (mm).
    pub fn top(&self) -> f64 {
        self.base[2] + self.height()
    }

    /// True if the point (x, y) is over its footprint (mm).
    pub fn covers(&self, x: f64, y: f64) -> bool {
        let [hx, hy, _] = self.shape.extents(self.size);
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (x - self.base[0], y - self.base[1]);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        match self.shape {
            Shape::Cylinder => lx * lx + ly * ly <= hx * hx,
            _ => lx.abs() <= hx && ly.abs() <= hy,
        }
    }

    /// A cube of `colour` and `size` (mm) standing at `base` (mm), its faces at `yaw` (rad);
    /// the id is given by [`World::spawn`].
    pub fn cube(colour: Colour, size: f64, base: [f64; 3], yaw: f64) -> Piece {
        Piece {
            id: 0,
            colour,
            shape: Shape::Cube,
            size,
            base,
            yaw,
        }
    }

    /// A piece as a config places it (id given by [`World::spawn`]).
    pub fn from_placement(b: &crate::config::workcell::BlockPlacement) -> Piece {
        Piece {
            id: 0,
            colour: b.colour,
            shape: b.shape,
            size: b.size,
            base: b.base,
            yaw: b.yaw,
        }
    }

    /// "red large cube #3" for messages, the size class from the workcell's `cubes`.
    pub fn describe(&self, cubes: &Cubes) -> String {
        let size = if self.shape == Shape::Cube {
            format!("{} ", cubes.class(self.size))
        } else {
            String::new()
        };
        format!("{} {size}{} #{}", self.colour, self.shape.name(), self.id)
    }
}

/// The rotation about z by `yaw` (rad).
pub(super) fn yaw_matrix(yaw: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).matrix()
}

//! Oriented boxes and their overlap (the separating-axis test), for the simulator's collision
//! checks between the gripper, the piece it holds, and the pieces on the board.

use nalgebra::{Matrix3, Vector3};

/// A box: centre (mm), axes (columns, orthonormal), half extents along them (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obb {
    /// Centre (mm).
    pub centre: Vector3<f64>,
    /// Unit axes as columns.
    pub axes: Matrix3<f64>,
    /// Half extents along the axes (mm).
    pub half: Vector3<f64>,
}

impl Obb {
    /// This box shrunk by `mm` on every side (never below zero): touching is not overlapping.
    pub fn shrunk(&self, mm: f64) -> Obb {
        Obb {
            half: self.half.map(|h| (h - mm).max(0.0)),
            ..*self
        }
    }

    /// Radius of this box's projection on the unit axis `l`.
    fn radius_on(&self, l: &Vector3<f64>) -> f64 {
        (0..3)
            .map(|i| self.half[i] * self.axes.column(i).dot(l).abs())
            .sum()
    }

    /// True if the boxes overlap (share interior), by the 15 separating axes.
    pub fn overlaps(&self, other: &Obb) -> bool {
        let t = other.centre - self.centre;
        let mut candidates: Vec<Vector3<f64>> = Vec::with_capacity(15);
        for i in 0..3 {
            candidates.push(self.axes.column(i).into());
            candidates.push(other.axes.column(i).into());
        }
        for i in 0..3 {
            for j in 0..3 {
                let c = self.axes.column(i).cross(&other.axes.column(j));
                // Parallel edges give no new axis (the face axes already cover them).
                if c.norm_squared() > 1e-12 {
                    candidates.push(c.normalize());
                }
            }
        }
        candidates
            .iter()
            .all(|l| t.dot(l).abs() < self.radius_on(l) + other.radius_on(l))
    }

    /// The lowest z of the box (mm).
    pub fn bottom(&self) -> f64 {
        self.centre.z - self.radius_on(&Vector3::z())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn cube(x: f64, y: f64, yaw: f64) -> Obb {
        Obb {
            centre: Vector3::new(x, y, 0.0),
            axes: *Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).matrix(),
            half: Vector3::new(10.0, 10.0, 10.0),
        }
    }

    #[test]
    fn separated_touching_and_overlapping_boxes() {
        assert!(!cube(0.0, 0.0, 0.0).overlaps(&cube(25.0, 0.0, 0.0)));
        assert!(
            !cube(0.0, 0.0, 0.0).overlaps(&cube(20.0, 0.0, 0.0)),
            "touching"
        );
        assert!(cube(0.0, 0.0, 0.0).overlaps(&cube(19.0, 0.0, 0.0)));
        // Rotated 45°: its corner reaches 10·√2 = 14.1 mm, so at 23 mm it touches nothing…
        assert!(!cube(0.0, 0.0, 0.0).overlaps(&cube(24.5, 0.0, std::f64::consts::FRAC_PI_4)));
        // …and at 23 mm it overlaps.
        assert!(cube(0.0, 0.0, 0.0).overlaps(&cube(23.0, 0.0, std::f64::consts::FRAC_PI_4)));
        assert!(!cube(0.0, 0.0, 0.0).overlaps(&cube(19.0, 0.0, 0.0).shrunk(1.2)));
    }

    #[test]
    fn bottom_of_a_tilted_box() {
        let b = Obb {
            centre: Vector3::new(0.0, 0.0, 50.0),
            axes: *Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_4)
                .matrix(),
            half: Vector3::new(10.0, 10.0, 10.0),
        };
        assert!((b.bottom() - (50.0 - 10.0 * 2f64.sqrt())).abs() < 1e-9);
    }
}

//! The shapes on the board, as solids a ray can hit: the lab's cubes and the distractor pieces
//! of the competition's level 3 (cylinders, half cylinders, wedges, arches), and an upright bar.
//!
//! Every solid is described in its own frame: origin at the centre of its footprint on the
//! surface it stands on, x along its length, z up (mm). Convex solids are intersections of half
//! spaces and at most one cylinder, so a ray meets each in one interval (entry, exit); the arch is
//! a box minus a cylinder.

use nalgebra::Vector3;

pub use crate::config::pieces::Shape;

/// A ray's hit: distance along the ray and the outward normal there (piece frame).
type Hit = (f64, Vector3<f64>);

/// Accumulates the interval where a ray is inside every constraint.
struct Interval {
    t_in: f64,
    n_in: Vector3<f64>,
    t_out: f64,
}

impl Interval {
    fn new() -> Interval {
        Interval {
            t_in: f64::NEG_INFINITY,
            n_in: Vector3::zeros(),
            t_out: f64::INFINITY,
        }
    }

    /// Keeps the part of the ray with `n · p ≤ c`.
    fn plane(&mut self, n: Vector3<f64>, c: f64, o: &Vector3<f64>, d: &Vector3<f64>) {
        let nd = n.dot(d);
        let gap = c - n.dot(o);
        if nd.abs() < 1e-12 {
            if gap < 0.0 {
                self.t_in = f64::INFINITY;
            }
        } else if nd < 0.0 {
            let t = gap / nd;
            if t > self.t_in {
                self.t_in = t;
                self.n_in = n;
            }
        } else {
            self.t_out = self.t_out.min(gap / nd);
        }
    }

    /// Keeps the part inside the infinite cylinder of radius `r` about the line through `c`
    /// along the unit axis `a`.
    fn cylinder(
        &mut self,
        c: Vector3<f64>,
        a: Vector3<f64>,
        r: f64,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
    ) {
        match cylinder_span(c, a, r, o, d) {
            None => self.t_in = f64::INFINITY,
            Some((t0, n0, t1)) => {
                if t0 > self.t_in {
                    self.t_in = t0;
                    self.n_in = n0;
                }
                self.t_out = self.t_out.min(t1);
            }
        }
    }

    fn hit(&self) -> Option<Hit> {
        (self.t_in <= self.t_out && self.t_in > 0.0).then_some((self.t_in, self.n_in))
    }
}

/// Where a ray is inside an infinite cylinder: entry distance, outward normal there, exit.
fn cylinder_span(
    c: Vector3<f64>,
    a: Vector3<f64>,
    r: f64,
    o: &Vector3<f64>,
    d: &Vector3<f64>,
) -> Option<(f64, Vector3<f64>, f64)> {
    // Components perpendicular to the axis.
    let rel = o - c;
    let op = rel - a * rel.dot(&a);
    let dp = d - a * d.dot(&a);
    let qa = dp.dot(&dp);
    let qb = 2.0 * op.dot(&dp);
    let qc = op.dot(&op) - r * r;
    if qa < 1e-12 {
        return (qc <= 0.0).then_some((f64::NEG_INFINITY, Vector3::zeros(), f64::INFINITY));
    }
    let disc = qb * qb - 4.0 * qa * qc;
    if disc < 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let t0 = (-qb - s) / (2.0 * qa);
    let t1 = (-qb + s) / (2.0 * qa);
    let n0 = (op + dp * t0) / r;
    Some((t0, n0, t1))
}

/// The radius of a wooden piece's rounded top edges (mm): sanded blocks are not sharp, and
/// where two touch their rounded edges meet in a groove, the seam that shows them two.
pub const EDGE_RADIUS_MM: f64 = 1.0;

/// A hit on the flat top of a box of half extents `hx`, `hy` and height `hz` shaded as its
/// rounded edge where it lies within [`EDGE_RADIUS_MM`] of a side: the normal turns toward
/// that side as a quarter circle's does (its shape is left flat: a millimetre of depth is
/// below the depth camera's noise).
fn rounded_top(hit: Hit, o: &Vector3<f64>, d: &Vector3<f64>, [hx, hy, hz]: [f64; 3]) -> Hit {
    let (t, n) = hit;
    if n.z < 0.5 {
        return hit;
    }
    let p = o + d * t;
    if (p.z - hz).abs() > 1e-6 {
        return hit;
    }
    let (ex, ey) = (hx - p.x.abs(), hy - p.y.abs());
    let (edge, side) = if ex < ey {
        (ex, Vector3::new(p.x.signum(), 0.0, 0.0))
    } else {
        (ey, Vector3::new(0.0, p.y.signum(), 0.0))
    };
    if edge >= EDGE_RADIUS_MM {
        return hit;
    }
    let out = ((EDGE_RADIUS_MM - edge.max(0.0)) / EDGE_RADIUS_MM).min(1.0);
    (t, side * out + Vector3::z() * (1.0 - out * out).sqrt())
}

/// The first hit of the ray `o + t d` (piece frame) on a `shape` of `size`.
pub fn intersect(shape: Shape, size: f64, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<Hit> {
    let [hx, hy, hz] = shape.extents(size);
    let x = Vector3::x();
    let y = Vector3::y();
    let z = Vector3::z();
    let mut iv = Interval::new();
    iv.plane(-z, 0.0, o, d);
    iv.plane(z, hz, o, d);
    match shape {
        Shape::Cube | Shape::Post => {
            for (n, c) in [(x, hx), (-x, hx), (y, hy), (-y, hy)] {
                iv.plane(n, c, o, d);
            }
            iv.hit().map(|h| rounded_top(h, o, d, [hx, hy, hz]))
        }
        Shape::Cylinder => {
            iv.cylinder(Vector3::zeros(), z, hx, o, d);
            iv.hit()
        }
        Shape::Semicircle => {
            // Axis along x at floor level; the floor plane keeps the upper half.
            iv.plane(x, hx, o, d);
            iv.plane(-x, hx, o, d);
            iv.cylinder(Vector3::zeros(), x, hy, o, d);
            iv.hit()
        }
        Shape::Wedge => {
            for (n, c) in [(x, hx), (-x, hx), (y, hy), (-y, hy)] {
                iv.plane(n, c, o, d);
            }
            // The slope: z ≤ size · (x + hx) / (2 hx), i.e. −size·x + 2hx·z ≤ size·hx.
            let n = Vector3::new(-size, 0.0, 2.0 * hx).normalize();
            let c = size * hx / (size * size + 4.0 * hx * hx).sqrt();
            iv.plane(n, c, o, d);
            iv.hit()
        }
        Shape::Arch => {
            for (n, c) in [(x, hx), (-x, hx), (y, hy), (-y, hy)] {
                iv.plane(n, c, o, d);
            }
            let (t_in, n_in) = iv.hit()?;
            let t_out = iv.t_out;
            // The cut: a cylinder along y through the floor's centre, radius size / 2.
            match cylinder_span(Vector3::zeros(), y, size / 2.0, o, d) {
                Some((c0, _, c1)) if c0 <= t_in && c1 > t_in => {
                    // Entering the box inside the cut: the ray meets the cut's wall on the way
                    // out of the hole, if that is still inside the box.
                    (c1 < t_out).then(|| {
                        let p = o + d * c1;
                        (c1, -Vector3::new(p.x, 0.0, p.z) / (size / 2.0))
                    })
                }
                _ => Some(rounded_top((t_in, n_in), o, d, [hx, hy, hz])),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn top(shape: Shape, x: f64, y: f64) -> Option<f64> {
        let o = Vector3::new(x, y, 500.0);
        let d = -Vector3::z();
        intersect(shape, 38.0, &o, &d).map(|(t, _)| 500.0 - t)
    }

    #[test]
    fn rays_from_above_see_each_shape_s_top() {
        assert!((top(Shape::Cube, 10.0, -10.0).unwrap() - 38.0).abs() < 1e-9);
        assert!(top(Shape::Cube, 20.0, 0.0).is_none());
        assert!((top(Shape::Cylinder, 13.0, 13.0).unwrap() - 38.0).abs() < 1e-9);
        assert!(
            top(Shape::Cylinder, 14.0, 14.0).is_none(),
            "outside the circle"
        );
        // Half cylinder of radius 19 along x: height sqrt(19² − y²).
        let h = top(Shape::Semicircle, 5.0, 10.0).unwrap();
        assert!((h - (19.0f64.powi(2) - 100.0).sqrt()).abs() < 1e-9);
        // Wedge: 0 at x = −28.5, 38 at x = +28.5.
        assert!((top(Shape::Wedge, 0.0, 0.0).unwrap() - 19.0).abs() < 1e-9);
        assert!((top(Shape::Wedge, 28.0, 0.0).unwrap() - 38.0 * 56.5 / 57.0).abs() < 1e-9);
        // Arch: solid top everywhere over its 76 × 38 footprint.
        assert!((top(Shape::Arch, 0.0, 0.0).unwrap() - 38.0).abs() < 1e-9);
        assert!((top(Shape::Arch, 37.0, 18.0).unwrap() - 38.0).abs() < 1e-9);
    }

    #[test]
    fn a_ray_through_the_arch_opening_meets_its_inner_wall() {
        // Along y at z = 5, x = 0: inside the cut the whole way, so it passes under.
        let o = Vector3::new(0.0, -100.0, 5.0);
        let d = Vector3::y();
        assert!(intersect(Shape::Arch, 38.0, &o, &d).is_none());
        // Along x at z = 5 from outside: hits the outer end face at x = −38.
        let o = Vector3::new(-100.0, 0.0, 5.0);
        let (t, n) = intersect(Shape::Arch, 38.0, &o, &Vector3::x()).unwrap();
        assert!((t - 62.0).abs() < 1e-9 && (n + Vector3::x()).norm() < 1e-9);
        // A ray going up through the opening meets the cut's ceiling at z = 19.
        let o = Vector3::new(0.0, 0.0, -10.0);
        let (t, n) = intersect(Shape::Arch, 38.0, &o, &Vector3::z()).unwrap();
        assert!((t - 29.0).abs() < 1e-9);
        assert!(
            (n + Vector3::z()).norm() < 1e-9,
            "the normal faces into the opening: {n}"
        );
    }

    #[test]
    fn side_normals_point_out() {
        let o = Vector3::new(-100.0, 0.0, 10.0);
        let (t, n) = intersect(Shape::Cylinder, 38.0, &o, &Vector3::x()).unwrap();
        assert!((t - 81.0).abs() < 1e-9);
        assert!((n + Vector3::x()).norm() < 1e-9);
    }

    #[test]
    fn names_round_trip_and_bad_names_say_what_is_allowed() {
        for s in Shape::ALL {
            assert_eq!(Shape::parse(s.name()), Ok(s));
        }
        assert!(
            Shape::parse("cone")
                .unwrap_err()
                .to_string()
                .contains("cube, cylinder")
        );
    }
}

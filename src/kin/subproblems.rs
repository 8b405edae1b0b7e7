//! Paden–Kahan subproblems: the closed-form pieces the analytic IK is built from.
//!
//! Each rotates points about axes given as a unit direction `w` and a point `r` on the axis
//! (mm); angles are rad. Where rounding makes an exactly reachable target look a hair out of
//! reach (full stretch, tangent circles), the solvers clamp within [`REACH_SLACK`] rather than
//! losing the solution, and report the shortfall otherwise.

use nalgebra::Vector3;

/// Relative slack (of the lengths involved) inside which a target counts as reachable.
pub const REACH_SLACK: f64 = 1e-10;

/// Up to two angles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Angles {
    /// No solution; the value says by how much (mm) the target is missed.
    None(f64),
    /// One solution (a double root or a degenerate case).
    One(f64),
    /// Two solutions.
    Two(f64, f64),
}

impl Angles {
    /// The solutions as a small array slice-like iterator.
    pub fn iter(&self) -> impl Iterator<Item = f64> {
        let (a, b, n) = match *self {
            Angles::None(_) => (0.0, 0.0, 0),
            Angles::One(a) => (a, 0.0, 1),
            Angles::Two(a, b) => (a, b, 2),
        };
        [a, b].into_iter().take(n)
    }
}

/// An angle with its sine and cosine, which the subproblems get for free from the vectors
/// they compare (no `sin(atan2(…))` round trip).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turn {
    /// rad, in (−π, π]
    pub angle: f64,
    /// sin(angle)
    pub sin: f64,
    /// cos(angle)
    pub cos: f64,
}

impl Turn {
    /// The turn whose sine and cosine are proportional to `y` and `x`; zero if both are 0.
    #[inline]
    pub fn from_yx(y: f64, x: f64) -> Turn {
        // sqrt, not hypot: lengths here are mm-scale, far from overflow, and libm's hypot
        // costs several times more.
        let r = (y * y + x * x).sqrt();
        if r == 0.0 {
            return Turn {
                angle: 0.0,
                sin: 0.0,
                cos: 1.0,
            };
        }
        Turn {
            angle: y.atan2(x),
            sin: y / r,
            cos: x / r,
        }
    }

    /// This turn plus a half turn (angle may leave (−π, π]; callers wrap).
    #[inline]
    pub fn plus_pi(&self) -> Turn {
        Turn {
            angle: self.angle + std::f64::consts::PI,
            sin: -self.sin,
            cos: -self.cos,
        }
    }

    /// The opposite turn.
    #[inline]
    pub fn neg(&self) -> Turn {
        Turn {
            angle: -self.angle,
            sin: -self.sin,
            cos: self.cos,
        }
    }

    /// The turn of an angle (rad).
    #[inline]
    pub fn of(angle: f64) -> Turn {
        let (sin, cos) = super::trig::sin_cos(angle);
        Turn { angle, sin, cos }
    }
}

/// Subproblem 1: the turn that rotates `p` about (`w`, `r`) onto `q`.
///
/// When `p` lies on the axis any angle works and 0 is returned (the caller's singular case).
#[inline]
pub fn rotate_onto(w: &Vector3<f64>, r: &Vector3<f64>, p: &Vector3<f64>, q: &Vector3<f64>) -> Turn {
    let u = p - r;
    let v = q - r;
    let up = u - w * w.dot(&u);
    let vp = v - w * w.dot(&v);
    Turn::from_yx(w.dot(&up.cross(&vp)), up.dot(&vp))
}

/// Up to two pairs of turns.
pub type TurnPairs = ([(Turn, Turn); 2], usize);

/// Subproblem 2: angles `(θ1, θ2)` with `e^{w1 θ1} e^{w2 θ2} p = q` for two axes that
/// intersect at `r`. Returns up to two pairs.
pub fn two_axes(
    w1: &Vector3<f64>,
    w2: &Vector3<f64>,
    r: &Vector3<f64>,
    p: &Vector3<f64>,
    q: &Vector3<f64>,
) -> Result<TurnPairs, f64> {
    let u = p - r;
    let v = q - r;
    let c12 = w1.dot(w2);
    let cross = w1.cross(w2);
    let denom = cross.norm_squared(); // = 1 − c12²
    let alpha = (c12 * w2.dot(&u) - w1.dot(&v)) / (c12 * c12 - 1.0);
    let beta = (c12 * w1.dot(&v) - w2.dot(&u)) / (c12 * c12 - 1.0);
    let base = u.norm_squared() - alpha * alpha - beta * beta - 2.0 * alpha * beta * c12;
    let gamma2 = base / denom;
    let scale = u.norm_squared().max(v.norm_squared()).max(1.0);
    if gamma2 < -REACH_SLACK * scale {
        return Err((-gamma2).sqrt());
    }
    let gamma = gamma2.max(0.0).sqrt();
    let zero = Turn::of(0.0);
    let mut out = [(zero, zero); 2];
    let signs: &[f64] = if gamma == 0.0 { &[1.0] } else { &[1.0, -1.0] };
    for (k, s) in signs.iter().enumerate() {
        let z = alpha * w1 + beta * w2 + s * gamma * cross;
        let c = r + z;
        let theta2 = rotate_onto(w2, r, p, &c);
        let theta1 = rotate_onto(w1, r, &c, q);
        out[k] = (theta1, theta2);
    }
    Ok((out, signs.len()))
}

/// Subproblem 3: angles θ with `|e^{wθ} p − q| = delta` for an axis (`w`, `r`).
pub fn to_distance(
    w: &Vector3<f64>,
    r: &Vector3<f64>,
    p: &Vector3<f64>,
    q: &Vector3<f64>,
    delta: f64,
) -> Angles {
    let u = p - r;
    let v = q - r;
    let up = u - w * w.dot(&u);
    let vp = v - w * w.dot(&v);
    let axial = w.dot(&(p - q));
    let dp2 = delta * delta - axial * axial;
    let (nu, nv) = (up.norm(), vp.norm());
    let theta0 = w.dot(&up.cross(&vp)).atan2(up.dot(&vp));
    let denom = 2.0 * nu * nv;
    let scale = (nu + nv).max(delta).max(1.0);
    if denom <= REACH_SLACK * scale * scale {
        // Degenerate: p or q on the axis, the distance does not depend on θ.
        return if (nu * nu + nv * nv - dp2).abs() <= REACH_SLACK * scale * scale {
            Angles::One(0.0)
        } else {
            Angles::None((dp2.max(0.0).sqrt() - (nu + nv)).abs())
        };
    }
    let cos_phi = (nu * nu + nv * nv - dp2) / denom;
    if cos_phi > 1.0 + REACH_SLACK * scale {
        // Closer than the circle allows.
        return Angles::None((nu - nv).abs() - dp2.max(0.0).sqrt());
    }
    if cos_phi < -1.0 - REACH_SLACK * scale {
        return Angles::None(dp2.max(0.0).sqrt() - (nu + nv));
    }
    if cos_phi >= 1.0 {
        Angles::One(theta0)
    } else if cos_phi <= -1.0 {
        Angles::One(theta0 + std::f64::consts::PI)
    } else {
        let phi = cos_phi.acos();
        Angles::Two(theta0 + phi, theta0 - phi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kin::pose::axis_angle;

    fn rot(w: &Vector3<f64>, r: &Vector3<f64>, theta: f64, p: &Vector3<f64>) -> Vector3<f64> {
        axis_angle(w, theta) * (p - r) + r
    }

    #[test]
    fn subproblem1_recovers_angle() {
        let w = Vector3::new(1.0, 1.0, 0.0).normalize();
        let r = Vector3::new(3.0, -2.0, 1.0);
        let p = Vector3::new(10.0, 4.0, -7.0);
        for &t in &[-3.0, -1.0, 0.0, 0.5, 2.9] {
            let q = rot(&w, &r, t, &p);
            let turn = rotate_onto(&w, &r, &p, &q);
            assert!((turn.angle - t).abs() < 1e-12);
            assert!((turn.sin - t.sin()).abs() < 1e-15 && (turn.cos - t.cos()).abs() < 1e-15);
        }
    }

    #[test]
    fn subproblem2_both_solutions_reproduce() {
        let w1 = Vector3::z();
        let w2 = Vector3::new(0.0, 1.0, 0.0);
        let r = Vector3::new(0.0, 0.0, 100.0);
        let p = Vector3::new(50.0, 20.0, 160.0);
        let q = rot(&w1, &r, 0.7, &rot(&w2, &r, -0.4, &p));
        let (sols, n) = two_axes(&w1, &w2, &r, &p, &q).unwrap();
        assert_eq!(n, 2);
        let mut found = false;
        for &(t1, t2) in &sols[..n] {
            let (t1, t2) = (t1.angle, t2.angle);
            let got = rot(&w1, &r, t1, &rot(&w2, &r, t2, &p));
            assert!((got - q).norm() < 1e-10);
            found |= (t1 - 0.7).abs() < 1e-10 && (t2 + 0.4).abs() < 1e-10;
        }
        assert!(found);
    }

    #[test]
    fn subproblem3_distances_and_misses() {
        let w = Vector3::y();
        let r = Vector3::zeros();
        let p = Vector3::new(100.0, 0.0, 0.0);
        let q = Vector3::new(0.0, 0.0, 50.0);
        let target = rot(&w, &r, 1.1, &p);
        let d = (target - q).norm();
        let sols = to_distance(&w, &r, &p, &q, d);
        assert!(sols.iter().any(|t| (t - 1.1).abs() < 1e-10), "{sols:?}");
        for t in sols.iter() {
            assert!(((rot(&w, &r, t, &p) - q).norm() - d).abs() < 1e-9);
        }
        assert!(
            matches!(to_distance(&w, &r, &p, &q, 500.0), Angles::None(m) if (m - (500.0 - 150.0)).abs() < 1e-9)
        );
        // Exactly at full stretch: one solution, not a miss.
        assert!(matches!(to_distance(&w, &r, &p, &q, 150.0), Angles::One(_)));
    }
}

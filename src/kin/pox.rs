//! Product of exponentials: `T(q) = e^[S1]q1 ··· e^[Sn]qn · M` with space-frame screws (mm).

use super::pose::{Frame, skew};
use super::trig::sin_cos;
use super::{JointsError, MAX_JOINTS};
use nalgebra::{Matrix3, Vector3};

/// How far from unit length a screw axis may be, and how far `v` may stray from `−w × p`.
pub const SCREW_TOLERANCE: f64 = 1e-9;

/// A revolute joint's space-frame screw `[w, v]`: unit axis `w` and `v = −w × p` (mm) for any
/// point `p` on the axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Screw {
    /// Unit axis direction.
    pub w: Vector3<f64>,
    /// Linear part (mm), `−w × p`.
    pub v: Vector3<f64>,
}

impl Screw {
    /// A screw from `[w1, w2, w3, v1, v2, v3]`, checked: `w` must be a unit vector and `v` must
    /// be `−w × p` for some point `p` (equivalently `w · v = 0`: a pure rotation, no pitch).
    pub fn new(wv: [f64; 6]) -> Result<Screw, super::ModelError> {
        let w = Vector3::new(wv[0], wv[1], wv[2]);
        let v = Vector3::new(wv[3], wv[4], wv[5]);
        let norm = w.norm();
        if (norm - 1.0).abs() > SCREW_TOLERANCE {
            return Err(super::ModelError(format!(
                "axis w = [{}, {}, {}] has length {norm}, it must be a unit vector",
                w.x, w.y, w.z
            )));
        }
        let pitch = w.dot(&v);
        if pitch.abs() > SCREW_TOLERANCE * v.norm().max(1.0) {
            return Err(super::ModelError(format!(
                "v = [{}, {}, {}] is not −w × p for any point p (w·v = {pitch}, must be 0 for a revolute joint)",
                v.x, v.y, v.z
            )));
        }
        Ok(Screw { w, v })
    }

    /// The screw of an axis with direction `w` (unit) through the point `p` (mm).
    pub fn from_axis(w: Vector3<f64>, p: Vector3<f64>) -> Screw {
        Screw { w, v: -w.cross(&p) }
    }

    /// The point on the axis closest to the origin (mm): `w × v`.
    pub fn point(&self) -> Vector3<f64> {
        self.w.cross(&self.v)
    }

    /// As `[w1, w2, w3, v1, v2, v3]`.
    pub fn to_array(&self) -> [f64; 6] {
        [self.w.x, self.w.y, self.w.z, self.v.x, self.v.y, self.v.z]
    }
}

/// A chain described by its zero-configuration end frame `M` and space-frame screws.
#[derive(Clone, Debug, PartialEq)]
pub struct PoxChain {
    n: usize,
    screws: [Screw; MAX_JOINTS],
    /// A point on each axis (mm), so that `e^[S]θ` moves `x` to `R(x − p) + p`.
    points: [Vector3<f64>; MAX_JOINTS],
    /// `[w]` and `w wᵀ` per joint, for Rodrigues' `R = cI + s[w] + (1 − c) w wᵀ`.
    skews: [Matrix3<f64>; MAX_JOINTS],
    outers: [Matrix3<f64>; MAX_JOINTS],
    m: Frame,
}

impl PoxChain {
    /// A chain from its end frame at zero and 1 to [`MAX_JOINTS`] screws.
    pub fn new(m: Frame, screws: &[Screw]) -> Result<PoxChain, super::ModelError> {
        if screws.is_empty() || screws.len() > MAX_JOINTS {
            return Err(super::ModelError(format!(
                "a PoX chain needs 1 to {MAX_JOINTS} screws, got {}",
                screws.len()
            )));
        }
        let blank = Screw {
            w: Vector3::z(),
            v: Vector3::zeros(),
        };
        let mut all = [blank; MAX_JOINTS];
        let mut points = [Vector3::zeros(); MAX_JOINTS];
        let mut skews = [Matrix3::zeros(); MAX_JOINTS];
        let mut outers = [Matrix3::zeros(); MAX_JOINTS];
        for (i, s) in screws.iter().enumerate() {
            all[i] = *s;
            points[i] = s.point();
            skews[i] = skew(&s.w);
            outers[i] = s.w * s.w.transpose();
        }
        Ok(PoxChain {
            n: screws.len(),
            screws: all,
            points,
            skews,
            outers,
            m,
        })
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.n
    }

    /// The screws in use.
    pub fn screws(&self) -> &[Screw] {
        &self.screws[..self.n]
    }

    /// The end frame at the zero configuration.
    pub fn m(&self) -> &Frame {
        &self.m
    }

    /// `e^[S_i]θ` (rad): the rigid motion of turning joint `i` (0-based) by `theta`.
    #[inline]
    pub fn exp(&self, i: usize, theta: f64) -> Frame {
        let (s, c) = sin_cos(theta);
        self.exp_sc(i, s, c)
    }

    /// `e^[S_i]θ` for a turn that carries its sine and cosine.
    #[inline]
    pub fn exp_turn(&self, i: usize, t: &super::subproblems::Turn) -> Frame {
        self.exp_sc(i, t.sin, t.cos)
    }

    /// `e^[S_i]θ` from `sin θ` and `cos θ` (for callers that have them without the angle).
    #[inline]
    pub fn exp_sc(&self, i: usize, s: f64, c: f64) -> Frame {
        let r = Matrix3::from_diagonal_element(c) + self.skews[i] * s + self.outers[i] * (1.0 - c);
        let p = self.points[i];
        Frame { r, p: p - r * p }
    }

    /// Forward kinematics: the end frame for joint angles `q` (rad), in mm.
    pub fn fk(&self, q: &[f64]) -> Result<Frame, JointsError> {
        JointsError::check(q, self.n)?;
        Ok(self.fk_unchecked(q))
    }

    /// Forward kinematics without the length check; `q` must hold at least [`Self::joints`] values.
    #[inline]
    pub fn fk_unchecked(&self, q: &[f64]) -> Frame {
        let mut sc = [(0.0, 1.0); MAX_JOINTS];
        for (out, &qi) in sc.iter_mut().zip(q).take(self.n) {
            *out = sin_cos(qi);
        }
        let mut t = self.exp_sc(0, sc[0].0, sc[0].1);
        for (i, &(s, c)) in sc.iter().enumerate().take(self.n).skip(1) {
            t = t.mul(&self.exp_sc(i, s, c));
        }
        t.mul(&self.m)
    }

    /// Forward kinematics and the geometric Jacobian at the point `tool` (mm, in the end
    /// frame): rows 0–2 the linear velocity of that point (mm/rad), rows 3–5 the angular
    /// velocity (space frame), one column per joint; columns past `joints()` are zero.
    pub fn fk_with_jacobian(
        &self,
        q: &[f64],
        tool: &Vector3<f64>,
    ) -> (Frame, nalgebra::SMatrix<f64, 6, MAX_JOINTS>) {
        let mut jac = nalgebra::SMatrix::<f64, 6, MAX_JOINTS>::zeros();
        let mut t = Frame::IDENTITY;
        let mut axes = [(Vector3::zeros(), Vector3::zeros()); MAX_JOINTS];
        for (i, axis) in axes.iter_mut().enumerate().take(self.n) {
            // The axis of joint i in the world is the zero-pose axis moved by joints 0..i.
            *axis = (t.r * self.screws[i].w, t.apply(&self.points[i]));
            t = t.mul(&self.exp(i, q[i]));
        }
        let end = t.mul(&self.m);
        let point = end.apply(tool);
        for (i, (w, p)) in axes.iter().enumerate().take(self.n) {
            let lin = w.cross(&(point - p));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(w);
        }
        (end, jac)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn screw_validation_messages() {
        let e = Screw::new([0.0, 0.0, 2.0, 0.0, 0.0, 0.0]).unwrap_err();
        assert!(e.to_string().contains("unit vector"), "{e}");
        let e = Screw::new([0.0, 0.0, 1.0, 0.0, 0.0, 5.0]).unwrap_err();
        assert!(e.to_string().contains("−w × p"), "{e}");
        let s = Screw::new([0.0, 1.0, 0.0, -243.3, 0.0, 0.0]).unwrap();
        assert!((s.point() - Vector3::new(0.0, 0.0, 243.3)).norm() < 1e-12);
        let back = Screw::from_axis(s.w, s.point());
        assert!((back.v - s.v).norm() < 1e-12);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let screws = [
            Screw::new([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]).unwrap(),
            Screw::new([0.0, 1.0, 0.0, -243.3, 0.0, 0.0]).unwrap(),
            Screw::new([0.0, -1.0, 0.0, 443.3, 0.0, 0.0]).unwrap(),
        ];
        let m = Frame::translation(87.0, 0.0, 154.2);
        let c = PoxChain::new(m, &screws).unwrap();
        let q = [0.3, -0.4, 0.9];
        let tool = Vector3::new(0.0, 0.0, 85.0);
        let (_, j) = c.fk_with_jacobian(&q, &tool);
        let h = 1e-6;
        for i in 0..3 {
            let mut a = q;
            let mut b = q;
            a[i] += h;
            b[i] -= h;
            let pa = c.fk(&a).unwrap().apply(&tool);
            let pb = c.fk(&b).unwrap().apply(&tool);
            let fd = (pa - pb) / (2.0 * h);
            let col = j.fixed_view::<3, 1>(0, i).into_owned();
            assert!((fd - col).norm() < 1e-5, "joint {i}: {fd} vs {col}");
        }
    }
}

//! Rigid transforms, roll-pitch-yaw poses and rotation distances (mm and rad).
//!
//! Poses are `[x, y, z, roll, pitch, yaw]` with roll-pitch-yaw about fixed axes,
//! `R = Rz(yaw)·Ry(pitch)·Rx(roll)`, the convention of the Lite 6 SDK and the lab.

use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion, Vector3};

/// Below this `cos(pitch)` the pitch is treated as exactly ±90° (gimbal lock), where only
/// `roll - yaw` (or `roll + yaw`) is defined and yaw is reported as 0.
const GIMBAL_COS: f64 = 1e-12;

/// A rigid transform: rotation `r` then translation `p` (mm). Applies as `x' = r·x + p`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Rotation matrix (orthonormal, det +1).
    pub r: Matrix3<f64>,
    /// Translation in mm.
    pub p: Vector3<f64>,
}

impl Default for Frame {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Frame {
    /// The identity transform.
    pub const IDENTITY: Frame = Frame {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        p: Vector3::new(0.0, 0.0, 0.0),
    };

    /// A transform from its rotation and translation (mm).
    pub fn new(r: Matrix3<f64>, p: Vector3<f64>) -> Self {
        Self { r, p }
    }

    /// A pure translation (mm).
    pub fn translation(x: f64, y: f64, z: f64) -> Self {
        Self {
            r: Matrix3::identity(),
            p: Vector3::new(x, y, z),
        }
    }

    /// `self · other`: first `other`, then `self` (frames compose left to right along a chain).
    #[inline]
    pub fn mul(&self, other: &Frame) -> Frame {
        Frame {
            r: self.r * other.r,
            p: self.r * other.p + self.p,
        }
    }

    /// The inverse transform.
    #[inline]
    pub fn inverse(&self) -> Frame {
        let rt = self.r.transpose();
        Frame {
            r: rt,
            p: -(rt * self.p),
        }
    }

    /// Applies the transform to a point (mm).
    #[inline]
    pub fn apply(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.r * x + self.p
    }

    /// The homogeneous 4×4 matrix.
    pub fn to_matrix4(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.r);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.p);
        m
    }

    /// From a homogeneous 4×4 matrix (the last row is ignored; the caller vouches for it).
    pub fn from_matrix4(m: &Matrix4<f64>) -> Frame {
        Frame {
            r: m.fixed_view::<3, 3>(0, 0).into_owned(),
            p: m.fixed_view::<3, 1>(0, 3).into_owned(),
        }
    }

    /// Row-major 4×4 as nested arrays (for JSON and Lua).
    pub fn to_rows(&self) -> [[f64; 4]; 4] {
        let m = self.to_matrix4();
        let mut rows = [[0.0; 4]; 4];
        for (i, row) in rows.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = m[(i, j)];
            }
        }
        rows
    }

    /// The `[x, y, z, roll, pitch, yaw]` pose of this frame.
    pub fn pose(&self) -> Pose {
        let (roll, pitch, yaw) = rpy_from_matrix(&self.r);
        Pose {
            x: self.p.x,
            y: self.p.y,
            z: self.p.z,
            roll,
            pitch,
            yaw,
        }
    }
}

/// A pose: position in mm, orientation as fixed-axis roll, pitch, yaw in rad.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Pose {
    /// mm
    pub x: f64,
    /// mm
    pub y: f64,
    /// mm
    pub z: f64,
    /// rad, about fixed X
    pub roll: f64,
    /// rad, about fixed Y
    pub pitch: f64,
    /// rad, about fixed Z
    pub yaw: f64,
}

impl Pose {
    /// From `[x, y, z, roll, pitch, yaw]` (mm, rad).
    pub fn from_array(a: [f64; 6]) -> Pose {
        Pose {
            x: a[0],
            y: a[1],
            z: a[2],
            roll: a[3],
            pitch: a[4],
            yaw: a[5],
        }
    }

    /// As `[x, y, z, roll, pitch, yaw]` (mm, rad).
    pub fn to_array(&self) -> [f64; 6] {
        [self.x, self.y, self.z, self.roll, self.pitch, self.yaw]
    }

    /// The transform this pose describes.
    pub fn to_frame(&self) -> Frame {
        Frame {
            r: matrix_from_rpy(self.roll, self.pitch, self.yaw),
            p: Vector3::new(self.x, self.y, self.z),
        }
    }
}

/// `Rz(yaw)·Ry(pitch)·Rx(roll)`.
pub fn matrix_from_rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Roll, pitch, yaw (rad) of `r = Rz(yaw)·Ry(pitch)·Rx(roll)`, pitch in [-π/2, π/2].
///
/// At pitch = ±90° the decomposition is not unique; yaw is then 0 and roll carries the
/// whole rotation about the vertical, so `matrix_from_rpy` of the result gives `r` back.
pub fn rpy_from_matrix(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let cp = r[(0, 0)].hypot(r[(1, 0)]);
    let pitch = (-r[(2, 0)]).atan2(cp);
    if cp > GIMBAL_COS {
        let roll = r[(2, 1)].atan2(r[(2, 2)]);
        let yaw = r[(1, 0)].atan2(r[(0, 0)]);
        (roll, pitch, yaw)
    } else if r[(2, 0)] < 0.0 {
        // pitch = +90°: r01 = sin(roll − yaw), r11 = cos(roll − yaw)
        (r[(0, 1)].atan2(r[(1, 1)]), pitch, 0.0)
    } else {
        // pitch = −90°: r01 = −sin(roll + yaw), r11 = cos(roll + yaw)
        ((-r[(0, 1)]).atan2(r[(1, 1)]), pitch, 0.0)
    }
}

/// The unit quaternion of the rotation matrix `r` (orthonormal to rounding), in closed form.
///
/// Not nalgebra's `UnitQuaternion::from_matrix`: that is an iterative fit started from the
/// identity, and for a rotation near 180° (a link turned half round, a gripper pointing down)
/// it can stop at a rotation hundreds of mm of arm away from `r`.
pub fn quaternion_of(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r))
}

/// The angle (rad, in [0, π]) of the rotation taking `a` to `b`, i.e. of `aᵀ·b`.
///
/// Uses `atan2(|sin|, cos)` from the skew and symmetric parts, which stays accurate near 0
/// (where `acos` of the trace loses half the digits) and near π.
pub fn rotation_angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    rotation_angle(&(a.transpose() * b))
}

/// The angle (rad, in [0, π]) of a rotation matrix.
pub fn rotation_angle(r: &Matrix3<f64>) -> f64 {
    let s = 0.5
        * Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        )
        .norm();
    let c = 0.5 * (r.trace() - 1.0);
    s.atan2(c)
}

/// The rotation vector `ω·θ` (rad) with `exp([ω]θ) = r`, robust at 0 and near π.
pub fn rotation_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let skew = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    );
    let s = 0.5 * skew.norm();
    let c = 0.5 * (r.trace() - 1.0);
    let theta = s.atan2(c);
    if theta < 1e-6 {
        // θ/sinθ → 1 + θ²/6
        return 0.5 * (1.0 + theta * theta / 6.0) * skew;
    }
    if theta < std::f64::consts::PI - 1e-6 {
        return (theta / (2.0 * s)) * skew;
    }
    // Near π the skew part vanishes; the axis comes from the symmetric part,
    // (sym(R) + I)/2 = ((1 + cos θ) I + (1 − cos θ) ω ωᵀ)/2 → ω ωᵀ, using its largest diagonal
    // for accuracy. (The skew part must be left out: it is of order sin θ, far above rounding.)
    let b = 0.5 * (0.5 * (r + r.transpose()) + Matrix3::identity());
    let i = (0..3)
        .max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)]))
        .unwrap_or(0);
    let mut w = b.column(i).into_owned() / b[(i, i)].max(0.0).sqrt().max(f64::MIN_POSITIVE);
    w /= w.norm();
    // Pick the sign that agrees with the (small) skew part.
    if w.dot(&skew) < 0.0 {
        w = -w;
    }
    w * theta
}

/// Wraps an angle (rad) into (-π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut x = a % two_pi;
    if x <= -std::f64::consts::PI {
        x += two_pi;
    } else if x > std::f64::consts::PI {
        x -= two_pi;
    }
    x
}

/// The cross-product matrix `[v]` with `[v]·x = v × x`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation by `theta` (rad) about the unit axis `w` (Rodrigues).
#[inline]
pub fn axis_angle(w: &Vector3<f64>, theta: f64) -> Matrix3<f64> {
    let (s, c) = theta.sin_cos();
    let k = skew(w);
    Matrix3::identity() + k * s + (k * k) * (1.0 - c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn max_abs(m: &Matrix3<f64>) -> f64 {
        m.iter().fold(0.0f64, |a, b| a.max(b.abs()))
    }

    /// Every rotation of a grid, the half turns about each axis among them, back from its
    /// quaternion to rounding (nalgebra's iterative `from_matrix` was wrong at 18 of these
    /// 2,601, all with yaw ±180°).
    #[test]
    fn quaternions_of_every_rotation_even_half_turns() {
        let mut worst = 0.0f64;
        for i in 0..17 {
            for j in 0..17 {
                for k in 0..9 {
                    let r = matrix_from_rpy(
                        -PI + 2.0 * PI * i as f64 / 16.0,
                        -FRAC_PI_2 + PI * k as f64 / 8.0,
                        -PI + 2.0 * PI * j as f64 / 16.0,
                    );
                    let back = quaternion_of(&r).to_rotation_matrix().into_inner();
                    worst = worst.max(max_abs(&(back - r)));
                }
            }
        }
        assert!(worst < 1e-14, "{worst}");
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            let r = axis_angle(&axis, PI);
            let back = quaternion_of(&r).to_rotation_matrix().into_inner();
            assert!(max_abs(&(back - r)) < 1e-15, "half turn about {axis:?}");
        }
    }

    #[test]
    fn rpy_round_trip_everywhere_including_gimbal_lock() {
        let mut worst = 0.0f64;
        for i in 0..41 {
            for j in 0..41 {
                for k in 0..13 {
                    let roll = -PI + 2.0 * PI * i as f64 / 40.0;
                    let yaw = -PI + 2.0 * PI * j as f64 / 40.0;
                    let pitch = -FRAC_PI_2 + PI * k as f64 / 12.0;
                    let r = matrix_from_rpy(roll, pitch, yaw);
                    let (a, b, c) = rpy_from_matrix(&r);
                    worst = worst.max(max_abs(&(matrix_from_rpy(a, b, c) - r)));
                }
            }
        }
        assert!(worst < 1e-14, "worst reconstruction error {worst}");
    }

    #[test]
    fn gimbal_lock_reports_zero_yaw() {
        let r = matrix_from_rpy(0.3, FRAC_PI_2, 0.5);
        let (roll, pitch, yaw) = rpy_from_matrix(&r);
        assert_eq!(yaw, 0.0);
        assert!((pitch - FRAC_PI_2).abs() < 1e-12);
        assert!((roll - (0.3 - 0.5)).abs() < 1e-12);
        let r = matrix_from_rpy(0.3, -FRAC_PI_2, 0.5);
        let (roll, _, yaw) = rpy_from_matrix(&r);
        assert_eq!(yaw, 0.0);
        assert!((roll - 0.8).abs() < 1e-12);
    }

    #[test]
    fn tool_down_is_roll_pi() {
        let r = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let (roll, pitch, yaw) = rpy_from_matrix(&r);
        assert!((roll.abs() - PI).abs() < 1e-15 && pitch.abs() < 1e-15 && yaw.abs() < 1e-15);
    }

    #[test]
    fn rotation_angle_is_accurate_near_zero_and_pi() {
        let w = Vector3::new(1.0, 2.0, -0.5).normalize();
        for &theta in &[0.0, 1e-12, 1e-8, 1e-3, 1.0, 3.0, PI - 1e-6, PI - 1e-9, PI] {
            let r = axis_angle(&w, theta);
            let got = rotation_angle(&r);
            assert!((got - theta).abs() < 1e-12, "theta {theta}: got {got}");
        }
    }

    #[test]
    fn rotation_log_inverts_axis_angle() {
        let w = Vector3::new(-0.3, 0.9, 0.2).normalize();
        for &theta in &[0.0, 1e-9, 1e-5, 0.5, 2.0, PI - 1e-5, PI - 1e-8, PI] {
            let r = axis_angle(&w, theta);
            let v = rotation_log(&r);
            let back = axis_angle(&(v / v.norm().max(1e-300)), v.norm());
            assert!(max_abs(&(back - r)) < 1e-9, "theta {theta}: {v}");
        }
    }

    #[test]
    fn frame_inverse_and_pose_round_trip() {
        let f = Pose::from_array([10.0, -20.0, 30.0, 0.1, -0.7, 2.9]).to_frame();
        let id = f.mul(&f.inverse());
        assert!(max_abs(&(id.r - Matrix3::identity())) < 1e-15 && id.p.norm() < 1e-13);
        let back = f.pose().to_frame();
        assert!(max_abs(&(back.r - f.r)) < 1e-15 && (back.p - f.p).norm() < 1e-15);
        let m = Frame::from_matrix4(&f.to_matrix4());
        assert_eq!(m, f);
    }

    #[test]
    fn wrap_pi_range() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.5 + 4.0 * PI) - 0.5).abs() < 1e-12);
    }
}

//! Denavit–Hartenberg chains, standard and modified (Craig), and the firmware's flat 28-float list.
//!
//! Rows are `[theta_offset, d, alpha, a]` (rad, mm, rad, mm): the lab's order and the order of
//! the Lite 6 firmware's GET_DH register (67).

use super::pose::Frame;
use super::trig::sin_cos;
use super::{JointsError, MAX_JOINTS};
use nalgebra::{Matrix3, Vector3};

pub use crate::config::arm::DhConvention;

/// One DH row.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DhRow {
    /// Added to the joint angle (rad).
    pub theta_offset: f64,
    /// Link offset along the joint axis (mm).
    pub d: f64,
    /// Link twist (rad).
    pub alpha: f64,
    /// Link length (mm).
    pub a: f64,
}

impl DhRow {
    /// From `[theta_offset, d, alpha, a]` (rad, mm, rad, mm).
    pub fn from_array(r: [f64; 4]) -> DhRow {
        DhRow {
            theta_offset: r[0],
            d: r[1],
            alpha: r[2],
            a: r[3],
        }
    }

    /// As `[theta_offset, d, alpha, a]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.theta_offset, self.d, self.alpha, self.a]
    }
}

/// A serial chain of revolute joints described by DH rows, with an optional fixed transform
/// after the last row (for arms whose end frame is not itself a DH frame, like the RX200's).
#[derive(Clone, Debug, PartialEq)]
pub struct DhChain {
    convention: DhConvention,
    n: usize,
    rows: [DhRow; MAX_JOINTS],
    /// sin and cos of each α, precomputed: FK needs only the joint angles' trig.
    alpha_sc: [(f64, f64); MAX_JOINTS],
    end: Frame,
}

impl DhChain {
    /// A chain from rows and an end transform. Fails if there are no rows or more than
    /// [`MAX_JOINTS`].
    pub fn new(
        convention: DhConvention,
        rows: &[DhRow],
        end: Frame,
    ) -> Result<DhChain, super::ModelError> {
        if rows.is_empty() || rows.len() > MAX_JOINTS {
            return Err(super::ModelError(format!(
                "a DH chain needs 1 to {MAX_JOINTS} rows, got {}",
                rows.len()
            )));
        }
        Ok(Self::build(convention, rows, end))
    }

    /// `new` after its length check.
    fn build(convention: DhConvention, rows: &[DhRow], end: Frame) -> DhChain {
        let mut all = [DhRow::default(); MAX_JOINTS];
        let mut alpha_sc = [(0.0, 1.0); MAX_JOINTS];
        for (i, row) in rows.iter().enumerate() {
            all[i] = *row;
            alpha_sc[i] = row.alpha.sin_cos();
        }
        DhChain {
            convention,
            n: rows.len(),
            rows: all,
            alpha_sc,
            end,
        }
    }

    /// A chain from the firmware's flat list (rows of `[offset, d, alpha, a]`, 7 rows in the
    /// 28 floats GET_DH returns, unused rows zero), using the first `joints` rows.
    ///
    /// The Lite 6 firmware list is taken to be **modified** DH: UFACTORY's only documented GET_DH
    /// reply (an xArm6, protocol manual p12) carries that arm's modified table, and the 2026 lab text
    /// says nothing that pins the convention down (reference §2.7). Pass the convention explicitly.
    pub fn from_flat(
        convention: DhConvention,
        flat: &[f64],
        joints: usize,
    ) -> Result<DhChain, super::ModelError> {
        if !flat.len().is_multiple_of(4) {
            return Err(super::ModelError(format!(
                "a flat DH list holds rows of 4 values, got {} values",
                flat.len()
            )));
        }
        if joints == 0 || joints * 4 > flat.len() {
            return Err(super::ModelError(format!(
                "joint count {joints} needs {} values, the list has {}",
                joints * 4,
                flat.len()
            )));
        }
        let rows: Vec<DhRow> = flat
            .chunks_exact(4)
            .take(joints)
            .map(|c| DhRow::from_array([c[0], c[1], c[2], c[3]]))
            .collect();
        DhChain::new(convention, &rows, Frame::IDENTITY)
    }

    /// The same rows followed by `end` instead of the current end frame.
    pub fn with_end(mut self, end: Frame) -> DhChain {
        self.end = end;
        self
    }

    /// The firmware's flat 28-float form of this chain (7 rows, unused rows zero).
    pub fn to_flat(&self) -> [f64; 4 * MAX_JOINTS] {
        let mut out = [0.0; 4 * MAX_JOINTS];
        for (i, row) in self.rows().iter().enumerate() {
            out[4 * i..4 * i + 4].copy_from_slice(&row.to_array());
        }
        out
    }

    /// The convention the rows are written in.
    pub fn convention(&self) -> DhConvention {
        self.convention
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.n
    }

    /// The rows in use.
    pub fn rows(&self) -> &[DhRow] {
        &self.rows[..self.n]
    }

    /// The fixed transform after the last row.
    pub fn end(&self) -> &Frame {
        &self.end
    }

    /// The same chain written in the modified convention (exact: the standard product
    /// regroups as `Rz Tz | Tx Rx Rz Tz | … | Tx Rx`, and `Tx` commutes with `Rx`).
    pub fn to_modified(&self) -> DhChain {
        match self.convention {
            DhConvention::Modified => self.clone(),
            DhConvention::Standard => {
                let rows = self.rows();
                let mut out = Vec::with_capacity(rows.len());
                for i in 0..rows.len() {
                    let (alpha, a) = if i == 0 {
                        (0.0, 0.0)
                    } else {
                        (rows[i - 1].alpha, rows[i - 1].a)
                    };
                    out.push(DhRow {
                        theta_offset: rows[i].theta_offset,
                        d: rows[i].d,
                        alpha,
                        a,
                    });
                }
                let last = rows[rows.len() - 1];
                let tail = Frame::translation(last.a, 0.0, 0.0).mul(&rot_x(last.alpha));
                DhChain::build(DhConvention::Modified, &out, tail.mul(&self.end))
            }
        }
    }

    /// The transform of joint `i` (0-based) at angle `q` (rad).
    #[inline]
    pub fn link(&self, i: usize, q: f64) -> Frame {
        let row = &self.rows[i];
        let (st, ct) = sin_cos(q + row.theta_offset);
        let (sa, ca) = self.alpha_sc[i];
        match self.convention {
            DhConvention::Standard => Frame {
                r: Matrix3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca),
                p: Vector3::new(row.a * ct, row.a * st, row.d),
            },
            DhConvention::Modified => Frame {
                r: Matrix3::new(ct, -st, 0.0, st * ca, ct * ca, -sa, st * sa, ct * sa, ca),
                p: Vector3::new(row.a, -sa * row.d, ca * row.d),
            },
        }
    }

    /// Forward kinematics: the end frame for joint angles `q` (rad), in mm.
    pub fn fk(&self, q: &[f64]) -> Result<Frame, JointsError> {
        JointsError::check(q, self.n)?;
        Ok(self.fk_unchecked(q))
    }

    /// Forward kinematics without the length check; `q` must hold at least [`Self::joints`] values.
    ///
    /// Each link is applied to the running frame's columns directly (a rotation about z or x
    /// only mixes two columns), which is about half the work of building the link matrix and
    /// multiplying 3×3 by 3×3.
    #[inline]
    pub fn fk_unchecked(&self, q: &[f64]) -> Frame {
        let mut sc = [(0.0, 1.0); MAX_JOINTS];
        for ((out, &qi), row) in sc.iter_mut().zip(q).zip(&self.rows).take(self.n) {
            *out = sin_cos(qi + row.theta_offset);
        }
        let mut c0 = Vector3::x();
        let mut c1 = Vector3::y();
        let mut c2 = Vector3::z();
        let mut p = Vector3::zeros();
        let links = sc.iter().zip(&self.alpha_sc).zip(&self.rows).take(self.n);
        for ((&(st, ct), &(sa, ca)), &DhRow { d, a, .. }) in links {
            match self.convention {
                DhConvention::Standard => {
                    // Rz(θ) · Tz(d) · Tx(a) · Rx(α)
                    let x = c0 * ct + c1 * st;
                    let y = c1 * ct - c0 * st;
                    p += c2 * d + x * a;
                    c0 = x;
                    c1 = y * ca + c2 * sa;
                    c2 = c2 * ca - y * sa;
                }
                DhConvention::Modified => {
                    // Rx(α) · Tx(a) · Rz(θ) · Tz(d)
                    let y = c1 * ca + c2 * sa;
                    c2 = c2 * ca - c1 * sa;
                    p += c0 * a + c2 * d;
                    let x = c0 * ct + y * st;
                    c1 = y * ct - c0 * st;
                    c0 = x;
                }
            }
        }
        Frame::new(Matrix3::from_columns(&[c0, c1, c2]), p).mul(&self.end)
    }
}

/// Rotation about x by `alpha` (rad).
fn rot_x(alpha: f64) -> Frame {
    let (s, c) = alpha.sin_cos();
    Frame::new(
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        Vector3::zeros(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn lite6_standard() -> DhChain {
        let rows = [
            [0.0, 243.3, -FRAC_PI_2, 0.0],
            [-FRAC_PI_2, 0.0, std::f64::consts::PI, 200.0],
            [-FRAC_PI_2, 0.0, FRAC_PI_2, 87.0],
            [0.0, 227.6, FRAC_PI_2, 0.0],
            [0.0, 0.0, -FRAC_PI_2, 0.0],
            [0.0, 61.5, 0.0, 0.0],
        ]
        .map(DhRow::from_array);
        DhChain::new(DhConvention::Standard, &rows, Frame::IDENTITY).unwrap()
    }

    #[test]
    fn single_row_at_zero_is_identity() {
        let c = DhChain::new(DhConvention::Standard, &[DhRow::default()], Frame::IDENTITY).unwrap();
        assert_eq!(c.fk(&[0.0]).unwrap(), Frame::IDENTITY);
    }

    #[test]
    fn lite6_zero_pose() {
        let t = lite6_standard().fk(&[0.0; 6]).unwrap();
        assert!(
            (t.p - Vector3::new(87.0, 0.0, 154.2)).norm() < 1e-12,
            "{}",
            t.p
        );
        let want = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        assert!((t.r - want).abs().max() < 1e-15);
    }

    #[test]
    fn converted_modified_chain_agrees() {
        let s = lite6_standard();
        let m = s.to_modified();
        for k in 0..50 {
            let q: Vec<f64> = (0..6)
                .map(|i| ((k * 7 + i * 3) as f64).sin() * 2.0)
                .collect();
            let a = s.fk(&q).unwrap();
            let b = m.fk(&q).unwrap();
            assert!((a.p - b.p).norm() < 1e-12 && (a.r - b.r).abs().max() < 1e-14);
        }
    }

    #[test]
    fn flat_list_round_trip_and_errors() {
        let m = lite6_standard().to_modified();
        let flat = m.to_flat();
        assert_eq!(flat[24..], [0.0; 4]);
        let back = DhChain::from_flat(DhConvention::Modified, &flat, 6).unwrap();
        assert_eq!(back.rows(), m.rows());
        assert!(DhChain::from_flat(DhConvention::Modified, &flat, 8).is_err());
        assert!(DhChain::from_flat(DhConvention::Modified, &flat[..27], 6).is_err());
    }

    #[test]
    fn wrong_joint_count_is_an_error() {
        let err = lite6_standard().fk(&[0.0; 5]).unwrap_err();
        assert!(err.to_string().contains("6 joint angles"), "{err}");
    }
}

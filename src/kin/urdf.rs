//! URDF-style chains: each joint is a fixed origin `Trans(x, y, z)·Rz(yaw)·Ry(pitch)·Rx(roll)`
//! followed by a rotation about its local z. This is the form of the Lite 6 controller's
//! per-arm kinematic calibration (register 8) and of ROS's kinematics files.

use super::pose::{Frame, matrix_from_rpy};
use super::trig::sin_cos;
use super::{JointsError, MAX_JOINTS};
use nalgebra::{Matrix3, Vector3};

/// A chain of joint origins (mm, rad).
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfChain {
    n: usize,
    origins: [Frame; MAX_JOINTS],
    rows: [[f64; 6]; MAX_JOINTS],
}

impl UrdfChain {
    /// From rows `[x, y, z, roll, pitch, yaw]` (mm, rad), one per joint.
    pub fn new(rows: &[[f64; 6]]) -> Result<UrdfChain, super::ModelError> {
        if rows.is_empty() || rows.len() > MAX_JOINTS {
            return Err(super::ModelError(format!(
                "a chain needs 1 to {MAX_JOINTS} joint origins, got {}",
                rows.len()
            )));
        }
        if let Some((i, r)) = rows
            .iter()
            .enumerate()
            .find(|(_, r)| r.iter().any(|v| !v.is_finite()))
        {
            return Err(super::ModelError(format!(
                "origin {} {r:?} must be finite",
                i + 1
            )));
        }
        let mut origins = [Frame::IDENTITY; MAX_JOINTS];
        let mut all = [[0.0; 6]; MAX_JOINTS];
        for (i, r) in rows.iter().enumerate() {
            origins[i] = Frame::new(
                matrix_from_rpy(r[3], r[4], r[5]),
                Vector3::new(r[0], r[1], r[2]),
            );
            all[i] = *r;
        }
        Ok(UrdfChain {
            n: rows.len(),
            origins,
            rows: all,
        })
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.n
    }

    /// The rows `[x, y, z, roll, pitch, yaw]` (mm, rad).
    pub fn rows(&self) -> &[[f64; 6]] {
        &self.rows[..self.n]
    }

    /// FK (mm).
    pub fn fk(&self, q: &[f64]) -> Result<Frame, JointsError> {
        JointsError::check(q, self.n)?;
        let mut t = Frame::IDENTITY;
        for (o, &qi) in self.origins.iter().zip(q).take(self.n) {
            let (s, c) = sin_cos(qi);
            let rz = Frame::new(
                Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
                Vector3::zeros(),
            );
            t = t.mul(o).mul(&rz);
        }
        Ok(t)
    }

    /// Parses register 8's data: valid u8, dof u8, robot type u8, then 6 × (x, y, z in m;
    /// roll, pitch, yaw in rad) as f32 LE. Lengths in the chain are mm.
    pub fn from_register8(data: &[u8]) -> Result<UrdfChain, super::ModelError> {
        if data.len() < 3 {
            return Err(super::ModelError(format!(
                "calibration reply has {} bytes, expected 3 + 168",
                data.len()
            )));
        }
        let (valid, dof) = (data[0], data[1] as usize);
        if valid == 0 {
            return Err(super::ModelError(
                "the controller reports no valid kinematic calibration (valid flag 0)".into(),
            ));
        }
        if dof == 0 || dof > MAX_JOINTS {
            return Err(super::ModelError(format!(
                "calibration reports {dof} joints"
            )));
        }
        let need = 3 + 4 * 6 * dof;
        if data.len() < need {
            return Err(super::ModelError(format!(
                "calibration reply has {} bytes, {dof} joints need {need}",
                data.len()
            )));
        }
        let f = |k: usize| {
            let o = 3 + 4 * k;
            f32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]]) as f64
        };
        let rows: Vec<[f64; 6]> = (0..dof)
            .map(|j| {
                let b = 6 * j;
                [
                    f(b) * 1000.0,
                    f(b + 1) * 1000.0,
                    f(b + 2) * 1000.0,
                    f(b + 3),
                    f(b + 4),
                    f(b + 5),
                ]
            })
            .collect();
        UrdfChain::new(&rows)
    }

    /// Register 8's data for this chain (robot type 9, the Lite 6), rounded to f32 as the
    /// controller stores it; pad to 7 joints (171 bytes) as real controllers reply.
    pub fn to_register8(&self) -> Vec<u8> {
        let mut out = vec![1u8, self.n as u8, 9];
        for j in 0..MAX_JOINTS {
            let r = if j < self.n { self.rows[j] } else { [0.0; 6] };
            for (k, v) in r.iter().enumerate() {
                let v = if k < 3 { v / 1000.0 } else { *v };
                out.extend_from_slice(&(v as f32).to_le_bytes());
            }
        }
        out
    }

    /// The same chain with every value rounded through f32 (what the wire carries).
    pub fn as_f32(&self) -> UrdfChain {
        let rows: Vec<[f64; 6]> = self
            .rows()
            .iter()
            .map(|r| {
                let mut o = *r;
                for (k, v) in o.iter_mut().enumerate() {
                    *v = if k < 3 {
                        ((*v / 1000.0) as f32) as f64 * 1000.0
                    } else {
                        (*v as f32) as f64
                    };
                }
                o
            })
            .collect();
        // Rows of a valid chain stay valid when rounded.
        UrdfChain::new(&rows).unwrap_or_else(|_| self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn register8_round_trip() {
        let c = UrdfChain::new(&[
            [0.0, 0.0, 243.3, 0.0, 0.0, 0.0],
            [1.0, 2.0, 3.0, 0.1, -0.2, 0.3],
        ])
        .unwrap();
        let bytes = c.to_register8();
        assert_eq!(bytes.len(), 3 + 4 * 42);
        let back = UrdfChain::from_register8(&bytes).unwrap();
        assert_eq!(back.rows(), c.as_f32().rows());
        assert!(
            UrdfChain::from_register8(&[0, 6, 9])
                .unwrap_err()
                .to_string()
                .contains("no valid")
        );
        assert!(UrdfChain::from_register8(&[1, 6, 9, 0, 0]).is_err());
    }
}

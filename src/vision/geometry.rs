//! Pixel + depth ↔ world, and the depth-bias correction fitted on the board plane.
//!
//! Deprojection is the lab's: `X = (u − cx)·Z/fx`, `Y = (v − cy)·Z/fy` in the camera, then the
//! calibration's camera → world. A pixel without depth is an error unless the caller asks for
//! the median of the valid depths around it.

use super::error::VisionError;
use crate::camera::Frame;
use crate::camera::model::{CameraPose, Intrinsics, deproject};
use crate::config::workcell::Board;
use nalgebra::{SMatrix, SVector, Vector3};

/// What to do at a pixel without depth.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthFill {
    /// A zero depth is an error.
    Exact,
    /// Use the median of the valid depths in the 5×5 neighbourhood (also smooths noise).
    Median,
}

/// The camera depth (mm) at a pixel.
pub fn depth_at(frame: &Frame, u: usize, v: usize, fill: DepthFill) -> Result<f64, VisionError> {
    if u >= frame.width || v >= frame.height {
        return Err(VisionError::OutOfView(format!(
            "pixel ({u}, {v}) is outside the {}×{} image",
            frame.width, frame.height
        )));
    }
    let z = frame.depth_mm(u, v);
    match fill {
        DepthFill::Exact if z > 0.0 => Ok(z),
        DepthFill::Exact => Err(VisionError::OutOfView(format!(
            "no depth at pixel ({u}, {v}) (a hole: an edge or a shiny surface); try the median of its neighbours"
        ))),
        DepthFill::Median => {
            let mut zs = Vec::with_capacity(25);
            for dv in -2i64..=2 {
                for du in -2i64..=2 {
                    let (x, y) = (u as i64 + du, v as i64 + dv);
                    if x >= 0 && y >= 0 && (x as usize) < frame.width && (y as usize) < frame.height
                    {
                        let d = frame.depth_mm(x as usize, y as usize);
                        if d > 0.0 {
                            zs.push(d);
                        }
                    }
                }
            }
            if zs.is_empty() {
                return Err(VisionError::OutOfView(format!(
                    "no depth at or around pixel ({u}, {v})"
                )));
            }
            zs.sort_by(|a, b| a.total_cmp(b));
            Ok(zs[zs.len() / 2])
        }
    }
}

/// World point (mm) seen at pixel (u, v) (sub-pixel: the depth is read at the nearest pixel,
/// the ray goes through (u, v) itself, so a tag centre keeps its precision), with the depth
/// correction if given.
pub fn pixel_to_world(
    frame: &Frame,
    pose: &CameraPose,
    u: f64,
    v: f64,
    fill: DepthFill,
    correction: Option<&DepthCorrection>,
) -> Result<Vector3<f64>, VisionError> {
    let z = corrected_depth(frame, u, v, fill, correction)?;
    Ok(deproject(&frame.intrinsics, pose, u, v, z))
}

/// The camera depth (mm) at pixel (u, v) (sub-pixel: read at the nearest pixel), with the
/// depth correction at (u, v) if given: what [`pixel_to_world`] deprojects.
pub fn corrected_depth(
    frame: &Frame,
    u: f64,
    v: f64,
    fill: DepthFill,
    correction: Option<&DepthCorrection>,
) -> Result<f64, VisionError> {
    if !(u.is_finite() && v.is_finite() && u >= -0.5 && v >= -0.5) {
        return Err(VisionError::OutOfView(format!(
            "pixel ({u}, {v}) is outside the image"
        )));
    }
    let z = depth_at(frame, u.round() as usize, v.round() as usize, fill)?;
    Ok(match correction {
        Some(c) => c.correct(u, v, z),
        None => z,
    })
}

/// The camera depth (mm) at which pixel (u, v)'s ray meets the board plane z = 0, and the point.
pub fn board_depth(
    k: &Intrinsics,
    pose: &CameraPose,
    u: f64,
    v: f64,
) -> Option<(f64, Vector3<f64>)> {
    let c2w = pose.camera_to_world();
    let d = c2w.r * k.ray(u, v);
    if d.z >= -1e-12 {
        return None;
    }
    let t = -c2w.p.z / d.z;
    Some((t, c2w.p + d * t))
}

/// A smooth correction of depth over the image: the residual of the board plane (which is known
/// to be z = 0) as a quadratic in normalised pixel coordinates; and, once the volume calibration
/// has fitted it, the range error above the board: reading `z + s·(z − z_board)` where the board
/// correction alone would read `z` (a sensor's range scale, zero on the board itself).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthCorrection {
    coeffs: [f64; 6],
    width: f64,
    height: f64,
    above: Option<AboveBoard>,
}

/// The range error above the board: its scale and the board plane in the camera's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
struct AboveBoard {
    /// `s` (a fraction of the height above the board along the ray).
    scale: f64,
    /// The board plane n·X = d in camera coordinates (n unit, d mm).
    normal: [f64; 3],
    distance: f64,
    /// The pinhole part of the intrinsics (fx, fy, cx, cy), for the ray of a pixel.
    pinhole: [f64; 4],
}

/// How well the board reads before and after the correction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CorrectionReport {
    /// Board samples used (inliers of the plane).
    pub samples: usize,
    /// Samples inside the board's outline left out as off the plane (blocks, the arm, noise).
    pub excluded: usize,
    /// RMS of the plane residual before (mm), over the same board samples as `after_rms_mm`,
    /// so the two compare the board alone.
    pub before_rms_mm: f64,
    /// RMS after (mm).
    pub after_rms_mm: f64,
}

fn basis(u: f64, v: f64, w: f64, h: f64) -> SVector<f64, 6> {
    let (x, y) = (u / w - 0.5, v / h - 0.5);
    SVector::<f64, 6>::from([1.0, x, y, x * x, x * y, y * y])
}

impl DepthCorrection {
    /// Fits the correction on the board pixels of `frame` (every 6th pixel), given the
    /// calibrated pose. Pixels far off the plane (blocks, holes) are dropped by 3σ clipping.
    pub fn fit(
        frame: &Frame,
        pose: &CameraPose,
        board: &Board,
    ) -> Result<(DepthCorrection, CorrectionReport), VisionError> {
        let k = &frame.intrinsics;
        let (w, h) = (frame.width as f64, frame.height as f64);
        let mut samples: Vec<(f64, f64, f64)> = Vec::new();
        for v in (0..frame.height).step_by(6) {
            for u in (0..frame.width).step_by(6) {
                let z = frame.depth_mm(u, v);
                if z <= 0.0 {
                    continue;
                }
                if let Some((zb, p)) = board_depth(k, pose, u as f64, v as f64) {
                    let inside = p.x > board.x[0] + 10.0
                        && p.x < board.x[1] - 10.0
                        && p.y > board.y[0] + 10.0
                        && p.y < board.y[1] - 10.0;
                    if inside {
                        samples.push((u as f64, v as f64, z - zb));
                    }
                }
            }
        }
        if samples.len() < 50 {
            return Err(VisionError::Unseen(format!(
                "only {} board pixels with depth: is the board in view?",
                samples.len()
            )));
        }
        let mut keep = vec![true; samples.len()];
        let mut coeffs = SVector::<f64, 6>::zeros();
        for _ in 0..4 {
            let mut a = SMatrix::<f64, 6, 6>::zeros();
            let mut b = SVector::<f64, 6>::zeros();
            for (s, k) in samples.iter().zip(&keep) {
                if *k {
                    let f = basis(s.0, s.1, w, h);
                    a += f * f.transpose();
                    b += f * s.2;
                }
            }
            coeffs = a
                .cholesky()
                .ok_or_else(|| {
                    VisionError::unseen(
                        "the depth-bias fit is singular (too few board pixels spread over the image)",
                    )
                })?
                .solve(&b);
            let res: Vec<f64> = samples
                .iter()
                .map(|s| s.2 - basis(s.0, s.1, w, h).dot(&coeffs))
                .collect();
            let n = keep.iter().filter(|k| **k).count() as f64;
            let sigma = (res
                .iter()
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(r, _)| r * r)
                .sum::<f64>()
                / n)
                .sqrt();
            for (k, r) in keep.iter_mut().zip(&res) {
                *k = r.abs() <= 3.0 * sigma.max(0.5);
            }
        }
        let used: Vec<f64> = samples
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(s, _)| s.2 - basis(s.0, s.1, w, h).dot(&coeffs))
            .collect();
        let after = (used.iter().map(|r| r * r).sum::<f64>() / used.len() as f64).sqrt();
        // "Before" over the board's own pixels: the blocks on it are not a depth error.
        let raw: Vec<f64> = samples
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(s, _)| s.2)
            .collect();
        let before = (raw.iter().map(|r| r * r).sum::<f64>() / raw.len() as f64).sqrt();
        let mut c = [0.0; 6];
        c.copy_from_slice(coeffs.as_slice());
        Ok((
            DepthCorrection {
                coeffs: c,
                width: w,
                height: h,
                above: None,
            },
            CorrectionReport {
                samples: used.len(),
                excluded: samples.len() - used.len(),
                before_rms_mm: before,
                after_rms_mm: after,
            },
        ))
    }

    /// Corrected depth (mm) at pixel (u, v).
    pub fn correct(&self, u: f64, v: f64, z: f64) -> f64 {
        let on_board = z - self.bias(u, v);
        match &self.above {
            None => on_board,
            Some(a) => {
                let [fx, fy, cx, cy] = a.pinhole;
                let ray = Vector3::new((u - cx) / fx, (v - cy) / fy, 1.0);
                let along = Vector3::from(a.normal).dot(&ray);
                if along.abs() < 1e-9 {
                    return on_board;
                }
                // The board's depth at this pixel; the reading is z + s·(z − z_board).
                let z_board = a.distance / along;
                (on_board + a.scale * z_board) / (1.0 + a.scale)
            }
        }
    }

    /// This correction with the volume calibration's range scale `scale` above the board
    /// (0 = none), for a camera at `pose` with intrinsics `k`.
    pub fn with_range_scale(
        self,
        scale: f64,
        k: &Intrinsics,
        pose: &CameraPose,
    ) -> DepthCorrection {
        if scale == 0.0 || !scale.is_finite() || scale.abs() > 0.5 {
            return DepthCorrection {
                above: None,
                ..self
            };
        }
        let w2c = pose.world_to_camera();
        // The board z = 0: normal +z and the origin, in camera coordinates.
        let n = w2c.r * Vector3::z();
        let d = n.dot(&w2c.p);
        DepthCorrection {
            above: Some(AboveBoard {
                scale,
                normal: [n.x, n.y, n.z],
                distance: d,
                pinhole: [k.fx, k.fy, k.cx, k.cy],
            }),
            ..self
        }
    }

    /// The depth bias (mm, positive = reads too far) at pixel (u, v).
    pub fn bias(&self, u: f64, v: f64) -> f64 {
        basis(u, v, self.width, self.height).dot(&SVector::<f64, 6>::from(self.coeffs))
    }
}

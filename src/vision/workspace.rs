//! The workspace view: the board seen from straight above, by a homography from the board's
//! corners (projected with the calibration) to a rectangle with the board's aspect ratio
//! (OpenCV `findHomography`). The homography works on undistorted (pinhole) pixels; the lens
//! distortion is applied on the way to the camera's image, so grid lines stay straight. View right is world +y, view down is world +x, as in the camera's
//! own image, so the view is the picture a person expects.

use super::error::VisionError;
use crate::camera::Frame;
use crate::camera::model::{CameraPose, Intrinsics, project};
use crate::config::workcell::Board;
use nalgebra::{Matrix3, Vector3};
use opencv::core::{Mat, Point2d, Vector};
use opencv::prelude::*;

/// The homography and the view's size.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkspaceView {
    /// Undistorted image pixel → view pixel.
    h: Matrix3<f64>,
    k: Intrinsics,
    h_inv: Matrix3<f64>,
    /// View pixels per mm.
    pub scale: f64,
    /// View width and height (px).
    pub size: (usize, usize),
    board: Board,
}

fn apply(h: &Matrix3<f64>, u: f64, v: f64) -> (f64, f64) {
    let p = h * Vector3::new(u, v, 1.0);
    (p.x / p.z, p.y / p.z)
}

impl WorkspaceView {
    /// The view of `board` through the calibrated camera, fitting in `max_w × max_h` px.
    pub fn new(
        k: &Intrinsics,
        pose: &CameraPose,
        board: &Board,
        max_w: usize,
        max_h: usize,
    ) -> Result<WorkspaceView, VisionError> {
        let (bw, bh) = (board.y[1] - board.y[0], board.x[1] - board.x[0]);
        let scale = (max_w as f64 / bw).min(max_h as f64 / bh);
        let size = ((bw * scale).round() as usize, (bh * scale).round() as usize);
        let corners = [
            (board.x[0], board.y[0]),
            (board.x[0], board.y[1]),
            (board.x[1], board.y[1]),
            (board.x[1], board.y[0]),
        ];
        let mut src: Vector<Point2d> = Vector::new();
        let mut dst: Vector<Point2d> = Vector::new();
        for (x, y) in corners {
            let (u, v, _) = project(&k.pinhole(), pose, &Vector3::new(x, y, 0.0))
                .ok_or_else(|| VisionError::Input("a board corner is behind the camera".into()))?;
            src.push(Point2d::new(u, v));
            dst.push(Point2d::new(
                (y - board.y[0]) * scale,
                (x - board.x[0]) * scale,
            ));
        }
        let hm = opencv::calib3d::find_homography(&src, &dst, &mut Mat::default(), 0, 3.0)
            .map_err(VisionError::from)?;
        let mut h = Matrix3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                h[(i, j)] = *hm
                    .at_2d::<f64>(i as i32, j as i32)
                    .map_err(VisionError::from)?;
            }
        }
        let h_inv = h
            .try_inverse()
            .ok_or_else(|| VisionError::Input("the board's homography is singular".into()))?;
        Ok(WorkspaceView {
            h,
            k: *k,
            h_inv,
            scale,
            size,
            board: board.clone(),
        })
    }

    /// Image pixel → view pixel.
    pub fn image_to_view(&self, u: f64, v: f64) -> (f64, f64) {
        let r = self.k.ray(u, v);
        apply(
            &self.h,
            self.k.fx * r.x + self.k.cx,
            self.k.fy * r.y + self.k.cy,
        )
    }

    /// View pixel → image pixel.
    pub fn view_to_image(&self, x: f64, y: f64) -> (f64, f64) {
        let (pu, pv) = apply(&self.h_inv, x, y);
        self.k
            .pixel((pu - self.k.cx) / self.k.fx, (pv - self.k.cy) / self.k.fy)
    }

    /// View pixel → world point on the board plane (mm).
    pub fn view_to_board(&self, x: f64, y: f64) -> Vector3<f64> {
        Vector3::new(
            self.board.x[0] + y / self.scale,
            self.board.y[0] + x / self.scale,
            0.0,
        )
    }

    /// The warped RGB image (nearest sample, so colours stay true for the block detector).
    pub fn warp(&self, frame: &Frame) -> Vec<u8> {
        let (w, h) = self.size;
        let mut out = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let (u, v) = self.view_to_image(x as f64, y as f64);
                let (ui, vi) = (u.round(), v.round());
                if ui >= 0.0
                    && vi >= 0.0
                    && (ui as usize) < frame.width
                    && (vi as usize) < frame.height
                {
                    let s = (vi as usize * frame.width + ui as usize) * 3;
                    out[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&frame.rgb[s..s + 3]);
                }
            }
        }
        out
    }
}

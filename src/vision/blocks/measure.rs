//! A face on its plane: its rectangle fitted in the world and what that measures (sides, the
//! corners' gap, how much it fills), its corners in the image, and how far a cube face's
//! outline may stray from its rectangle.

use super::Look;
use super::faces::Face;
use super::shape::{Rect, fit_rect, rect_corners, shoelace};
use crate::camera::model::on_plane;
use crate::vision::error::VisionError;
use nalgebra::Vector3;

/// The least share of its rectangle a cube's top fills, counted in pixels through the camera
/// (a disc, a wedge or an arch's end fills less); each square of a face taken apart is held
/// to it too.
pub(super) const FACE_FILL: f64 = 0.88;

/// A face's rectangle on its plane and what it measures.
pub(super) struct Measured {
    /// The outline on the face's plane (mm).
    pub(super) pts: Vec<[f64; 2]>,
    pub(super) rect: Rect,
    /// One pixel's footprint on the face's plane (mm).
    pub(super) px_mm: f64,
    /// The rectangle's sides with a pixel's footprint added (mm).
    pub(super) sides: [f64; 2],
    /// The shorter and the longer side, and their mean (mm).
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) mean: f64,
    /// The farthest the outline passes from a corner of the rectangle (mm).
    pub(super) corner_gap: f64,
    /// The rectangle's corners in the image (px).
    pub(super) poly: Vec<[f64; 2]>,
    /// How much of its rectangle the face fills, counted in pixels through the camera.
    pub(super) fill: f64,
}

/// Fits face `f`'s rectangle on its plane; None when too little of its outline meets it.
pub(super) fn measure(look: &Look, f: &Face) -> Result<Option<Measured>, VisionError> {
    let (frame, pose) = (look.frame, look.pose);
    // The outline's pixel centres lie half a pixel inside the true edge, so a pixel's
    // footprint is added to each measured side (below). Every outline pixel is the face's (its
    // colour and brightness say so, whatever its depth), so each is put on the face's plane.
    let pts: Vec<[f64; 2]> = f
        .outline
        .iter()
        .filter_map(|&(u, v)| on_plane(&frame.intrinsics, pose, u as f64, v as f64, f.level))
        .collect();
    if pts.len() < 8 {
        return Ok(None);
    }
    let rect = fit_rect(&pts)?;
    let px_mm = pixel_mm(look, f);
    let sides = [rect.sides[0] + px_mm, rect.sides[1] + px_mm];
    let (lo, hi) = if sides[0] < sides[1] {
        (sides[0], sides[1])
    } else {
        (sides[1], sides[0])
    };
    let corners = rect_corners(&rect);
    // A cube's face reaches the corners of its rectangle; a disc's outline cuts them off (a
    // 38 mm cylinder passes ~7 mm from them), whatever the noise does to single points.
    let corner_gap = corners
        .iter()
        .map(|c| {
            pts.iter()
                .map(|p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    let poly = image_outline(look, &rect, f.level);
    let fill = f.pixels.len() as f64 / shoelace(&poly).max(1.0);
    Ok(Some(Measured {
        pts,
        rect,
        px_mm,
        sides,
        lo,
        hi,
        mean: (lo + hi) / 2.0,
        corner_gap,
        poly,
        fill,
    }))
}

/// One pixel's footprint on face `f`'s plane (mm), at the face's middle pixel.
fn pixel_mm(look: &Look, f: &Face) -> f64 {
    let (mu, mv) = f.pixels[f.pixels.len() / 2];
    let (mu, mv) = (mu as f64, mv as f64);
    let at = |u: f64, v: f64| on_plane(&look.frame.intrinsics, look.pose, u, v, f.level);
    match (at(mu, mv), at(mu + 1.0, mv), at(mu, mv + 1.0)) {
        (Some(a), Some(b), Some(c)) => {
            let d =
                |p: [f64; 2], q: [f64; 2]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt();
            (d(a, b) + d(a, c)) / 2.0
        }
        _ => 1.0 / look.footprint,
    }
}

/// How far (rms, mm) a cube face's outline may stray from its rectangle: 1.2 mm where a pixel
/// covers up to 1 mm of the face (in proportion on coarser pixels: a lower-resolution camera's
/// outline is a staircase of bigger steps), or more on a face whose own heights are noisier (a
/// noisy rim decides which pixels are in the face), at 0.7 mm per mm of height σ. Discs and
/// wedges are told apart by the corner and fill tests too.
pub(super) fn outline_limit(noise_mm: f64, px_mm: f64) -> f64 {
    (1.2 * px_mm.max(1.0)).max(0.7 * noise_mm)
}

/// The corners of `rect` (at `level` above the board) in the image (px).
pub(super) fn image_outline(look: &Look, rect: &Rect, level: f64) -> Vec<[f64; 2]> {
    rect_corners(rect)
        .iter()
        .filter_map(|c| {
            crate::camera::model::project(
                &look.frame.intrinsics,
                look.pose,
                &Vector3::new(c[0], c[1], level),
            )
            .map(|(u, v, _)| [u, v])
        })
        .collect()
}

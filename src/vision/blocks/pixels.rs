//! Per-pixel facts the detector starts from: height above the board, HSV colour, the raised
//! mask, and its connected regions.

use crate::camera::Frame;
use crate::camera::model::CameraPose;
use crate::vision::error::VisionError;
use crate::vision::geometry::DepthCorrection;
use opencv::core::{Mat, Point, Size};
use opencv::imgproc;
use opencv::prelude::*;

/// What turns a depth into a height at each pixel, for one camera, calibration and depth
/// correction: height = (depth − bias) · slope + camera height. Built once and reused for
/// every frame (it changes only with a new calibration).
struct HeightTerms {
    key: (
        crate::camera::model::Intrinsics,
        CameraPose,
        Option<DepthCorrection>,
    ),
    /// World z per mm of camera depth, through each pixel's (undistorted) ray.
    slope: Vec<f32>,
    /// The depth bias to take off at each pixel (mm).
    bias: Vec<f32>,
}

fn height_terms(
    frame: &Frame,
    pose: &CameraPose,
    corr: Option<&DepthCorrection>,
) -> std::sync::Arc<HeightTerms> {
    static CACHE: std::sync::Mutex<Option<std::sync::Arc<HeightTerms>>> =
        std::sync::Mutex::new(None);
    let key = (frame.intrinsics, *pose, corr.copied());
    let mut cache = CACHE.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(t) = cache.as_ref()
        && t.key == key
    {
        return t.clone();
    }
    let k = &frame.intrinsics;
    let r = pose.camera_to_world().r;
    let rays = k.ray_map();
    let n = frame.width * frame.height;
    let (mut slope, mut bias) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for v in 0..frame.height {
        for u in 0..frame.width {
            let ray = rays.ray(u as f64, v as f64);
            slope.push((r[(2, 0)] * ray.x + r[(2, 1)] * ray.y + r[(2, 2)]) as f32);
            bias.push(corr.map_or(0.0, |c| c.bias(u as f64, v as f64)) as f32);
        }
    }
    let t = std::sync::Arc::new(HeightTerms { key, slope, bias });
    *cache = Some(t.clone());
    t
}

/// Per-pixel height above the board (mm, NaN without depth).
pub(crate) fn heights(
    frame: &Frame,
    pose: &CameraPose,
    corr: Option<&DepthCorrection>,
) -> Vec<f32> {
    let t = height_terms(frame, pose, corr);
    let pz = pose.camera_to_world().p.z as f32;
    let scale = frame.depth_scale as f32;
    frame
        .depth
        .iter()
        .zip(t.slope.iter().zip(&t.bias))
        .map(|(&d, (&s, &b))| {
            if d == 0 {
                f32::NAN
            } else {
                (d as f32 * scale - b) * s + pz
            }
        })
        .collect()
}

/// HSV of one RGB pixel on OpenCV's scales (h 0–180, s and v 0–255).
pub(super) fn hsv(p: &[u8]) -> (f64, f64, f64) {
    let (r, g, b) = (p[0] as f64, p[1] as f64, p[2] as f64);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let s = if max > 0.0 { 255.0 * d / max } else { 0.0 };
    let h = if d <= 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (h / 2.0, s, max)
}

/// 4-connected components of the pixels `mask` marks, as pixel lists.
pub(super) fn components(
    mask: &[bool],
    width: usize,
    height: usize,
    min_px: usize,
) -> Vec<Vec<(u32, u32)>> {
    let seeds: Vec<usize> = (0..mask.len()).filter(|&i| mask[i]).collect();
    let mut seen = vec![false; mask.len()];
    components_from(&seeds, mask, &mut seen, width, height, min_px)
}

/// The 4-connected components of `mask` that contain one of `seeds` (pixel indices); `seen` is
/// scratch of the image's size, all false on entry and on return (only touched pixels are
/// reset, so a small region costs what it covers, not the whole image).
pub(super) fn components_from(
    seeds: &[usize],
    mask: &[bool],
    seen: &mut [bool],
    width: usize,
    height: usize,
    min_px: usize,
) -> Vec<Vec<(u32, u32)>> {
    let mut out = Vec::new();
    let mut touched = Vec::new();
    let mut stack = Vec::new();
    for &start in seeds {
        if !mask[start] || seen[start] {
            continue;
        }
        let mut comp = Vec::new();
        seen[start] = true;
        touched.push(start);
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (u, v) = (i % width, i / width);
            comp.push((u as u32, v as u32));
            let mut visit = |j: usize| {
                if mask[j] && !seen[j] {
                    seen[j] = true;
                    touched.push(j);
                    stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < width {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - width);
            }
            if v + 1 < height {
                visit(i + width);
            }
        }
        if comp.len() >= min_px {
            out.push(comp);
        }
    }
    for i in touched {
        seen[i] = false;
    }
    out
}

/// The raised pixels after a 3×3 opening (OpenCV), which removes speckle and one-pixel strips.
pub(super) fn raised_mask(
    h: &[f32],
    width: usize,
    height: usize,
    min: f64,
) -> Result<Vec<bool>, VisionError> {
    let bytes: Vec<u8> = h
        .iter()
        .map(|z| if (*z as f64) > min { 255 } else { 0 })
        .collect();
    let m = Mat::from_slice(&bytes)?;
    let m = m.reshape(1, height as i32)?;
    let kernel =
        imgproc::get_structuring_element(imgproc::MORPH_RECT, Size::new(3, 3), Point::new(-1, -1))?;
    let mut opened = Mat::default();
    imgproc::morphology_ex(
        &m,
        &mut opened,
        imgproc::MORPH_OPEN,
        &kernel,
        Point::new(-1, -1),
        1,
        opencv::core::BORDER_CONSTANT,
        imgproc::morphology_default_border_value()?,
    )?;
    let out = opened.data_bytes()?;
    if out.len() != width * height {
        return Err(VisionError::Input("raised mask size mismatch".into()));
    }
    Ok(out.iter().map(|b| *b > 0).collect())
}

/// The NaN-aware median of the 3×3 neighbourhood of (u, v) (NaN when the pixel itself or
/// more than half the neighbourhood has no depth).
pub(super) fn median3(heights: &[f32], w: usize, h: usize, u: usize, v: usize) -> f32 {
    let centre = heights[v * w + u];
    if centre.is_nan() {
        return f32::NAN;
    }
    let mut vals = [0f32; 9];
    let mut n = 0;
    for y in v.saturating_sub(1)..=(v + 1).min(h - 1) {
        for x in u.saturating_sub(1)..=(u + 1).min(w - 1) {
            let z = heights[y * w + x];
            if z.is_finite() {
                vals[n] = z;
                n += 1;
            }
        }
    }
    if n < 5 {
        return centre;
    }
    let vals = &mut vals[..n];
    vals.sort_by(f32::total_cmp);
    vals[n / 2]
}

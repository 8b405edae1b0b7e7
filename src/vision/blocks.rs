//! Block detection: coloured cubes on the board, in world millimetres, from one RGB + depth
//! frame and the calibration.
//!
//! 1. Height: every pixel's depth (with the depth-bias correction) becomes a height above the
//!    board through the calibration. Anything lower than a block (tags, grid lines, shadows) is
//!    the board; the rest, cleaned by a morphological opening (OpenCV), splits into regions.
//! 2. Faces: in each region the heights pile up at flat top faces; each pile is a candidate
//!    top face, its pixels classified by HSV windows (OpenCV's scales, red wrapping through 0).
//!    Pixels without depth join a face when their colour and brightness are the face's: the
//!    L515 loses depth along a face's far edge.
//! 3. Geometry in the world, not in pixels: each face pixel's ray meets the plane of the face's
//!    height, `minAreaRect` (OpenCV) of the outline gives a first rectangle, and straight lines
//!    fitted to each side refine yaw, centre and side lengths. Size (38 / 25 mm) comes from the
//!    sides in mm, so it holds across the board.
//! 4. Judgement: a face that fills its rectangle, square and of a block's size is a block; a
//!    lower face under a higher one is a covered block (reported, not grabbable); everything
//!    else that rises above the board is a distractor, with the reason.

use super::error::VisionError;
use crate::camera::Frame;
use crate::camera::model::CameraPose;
use crate::config::pieces::Cubes;
use crate::config::workcell::BlockVision;
use crate::vision::arm_mask::ArmMask;
use crate::vision::geometry::DepthCorrection;
use nalgebra::Vector3;
use opencv::core::{Mat, Point, Point2f, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;

/// One detected block (or distractor), in world coordinates.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BlockDetection {
    /// Colour name ("unknown" if no window holds most of its pixels).
    pub colour: String,
    /// Fraction of its face's pixels in that colour's window.
    pub confidence: f64,
    /// "large", "small", or "" for a distractor.
    pub size: String,
    /// Measured sides of the top face (mm).
    pub sides: [f64; 2],
    /// Centre of the top face (mm); z is the top's height above the board.
    pub centre: [f64; 3],
    /// Yaw of the faces (rad, 0 to π/2).
    pub yaw: f64,
    /// Direction of the top face's longer side (rad, −π/2 to π/2): how a distractor longer
    /// than the jaws open must be taken (across its width).
    pub long_yaw: f64,
    /// Blocks under it (0 = on the board).
    pub level: u32,
    /// The gripper can take it now (a visible top face, a block, room for the jaws).
    pub grabbable: bool,
    /// Why it is not grabbable (None when it is).
    pub why: Option<String>,
    /// Something stands on it.
    pub covered: bool,
    /// Not a block: why.
    pub distractor: Option<String>,
    /// Outline corners (px), for overlays.
    pub outline_px: Vec<[f64; 2]>,
    /// Part of it may be behind the arm: its centre, size and yaw are not to be trusted, and
    /// the gripper is not sent to it (move the arm clear, `motion.clear_view()`, and look again).
    pub occluded: bool,
}

/// How far (rms, mm) a cube face's outline may stray from its rectangle: 1.2 mm where a pixel
/// covers up to 1 mm of the face (in proportion on coarser pixels: a lower-resolution camera's
/// outline is a staircase of bigger steps), or more on a face whose own heights are noisier (a
/// noisy rim decides which pixels are in the face), at 0.7 mm per mm of height σ. Discs and
/// wedges are told apart by the corner and fill tests too.
fn outline_limit(noise_mm: f64, px_mm: f64) -> f64 {
    (1.2 * px_mm.max(1.0)).max(0.7 * noise_mm)
}

/// The farthest a cube face's outline may pass from a corner of its fitted rectangle (mm) where
/// a pixel covers up to 1 mm of the face; in proportion on coarser pixels (the 3×3 median
/// rounds a corner by about a pixel). A 38 mm disc passes ~8 mm from its square's corners, a
/// 25 mm one ~5 mm, and the fill test catches both as well.
const CORNER_GAP_MM: f64 = 3.5;

/// How much of its smallest enclosing rectangle a disc's convex hull fills (π/4), whatever the
/// resolution.
const DISC_FILL: f64 = std::f64::consts::FRAC_PI_4;

/// The pixels (legs of a right triangle) a face's mask loses at each corner, where the 3×3
/// median and the mixed pixels of two edges meet.
const CORNER_CHIP_PX: f64 = 2.5;

/// Below this hull fill a face `side_px` pixels across is round: midway between a disc's π/4
/// and a square's fill with its four corners chipped (1 − 2·(chip/side)²). A square with
/// corners rounded by a pixel or two fills ~0.97 at 1280×720; a 25 mm cube at 640×480 is only
/// 12 px across and fills ~0.87. The ratio does not depend on scale, unlike the corner gap,
/// whose allowance must grow with the pixels (at VGA a 34 mm disc and a 38 mm cube differ there
/// by less than a pixel).
fn round_fill_limit(side_px: f64) -> f64 {
    let square = 1.0 - 2.0 * (CORNER_CHIP_PX / side_px.max(1.0)).powi(2);
    ((DISC_FILL + square) / 2.0).clamp(0.83, 0.88)
}

/// The convex hull of `pts` (counter-clockwise), by Andrew's monotone chain.
fn convex_hull(pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = pts.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let chain: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in chain {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        // The last point of each chain is the first of the other.
        hull.pop();
    }
    hull
}

/// The area of the convex hull of `pts` over the area of the smallest rectangle around it
/// (whose one side lies along a hull edge); 0 for fewer than 3 points not on a line.
fn hull_fill(pts: &[[f64; 2]]) -> f64 {
    let hull = convex_hull(pts);
    let n = hull.len();
    if n < 3 {
        return 0.0;
    }
    let area = (0..n)
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        .abs()
        / 2.0;
    let mut best = f64::INFINITY;
    for i in 0..n {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        if len <= 1e-12 {
            continue;
        }
        let (ux, uy) = ((b[0] - a[0]) / len, (b[1] - a[1]) / len);
        let (mut lo, mut hi, mut top) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
        for q in &hull {
            let (dx, dy) = (q[0] - a[0], q[1] - a[1]);
            let along = dx * ux + dy * uy;
            lo = lo.min(along);
            hi = hi.max(along);
            top = top.max((dx * uy - dy * ux).abs());
        }
        best = best.min((hi - lo) * top);
    }
    if best > 0.0 && best.is_finite() {
        area / best
    } else {
        0.0
    }
}

/// The corner gap allowed at a pixel footprint of `px_mm`.
fn corner_limit(px_mm: f64) -> f64 {
    CORNER_GAP_MM * px_mm.max(1.0)
}

/// A pixel of a face's colour is the face's own if it is at least this bright relative to the
/// face's median value: the lamp lights a top ~1.6× as much as a side face turned toward the
/// camera, and a blend with the board stays near the top's brightness.
const SAME_FACE_VALUE: f64 = 0.8;

/// How far a measured side may be from a cube's and still be that cube (mm).
const SIDE_TOLERANCE_MM: f64 = 5.0;

/// A top face before judgement.
struct Face {
    level: f64,
    colour: usize,
    confidence: f64,
    pixels: Vec<(u32, u32)>,
    outline: Vec<(u32, u32)>,
    /// The face's own height noise (mm, σ from the median absolute deviation of its raw
    /// heights): how much its outline may wander.
    noise_mm: f64,
    /// The median HSV value of its pixels of its colour (0–255).
    value: f64,
}

/// Faces that are a side wall of a block above them left out: a face smaller than half a small
/// cube's top (`max_px`), of the same colour as a face higher in the region and darker than it
/// (under [`SAME_FACE_VALUE`] of its value), is the camera-facing side of that block — a band
/// of it can pile up at one height (a 41 × 4 mm "piece" beside a stack), which would read as a
/// distractor standing next to the block. (A whole top of a darker same-coloured block beside
/// it, in a real shadow, is bigger than that and stays.)
fn without_side_walls(faces: Vec<Face>, tolerance_mm: f64, max_px: usize) -> Vec<Face> {
    let walls: Vec<bool> = faces
        .iter()
        .map(|f| {
            f.pixels.len() < max_px
                && faces.iter().any(|g| {
                    g.colour == f.colour
                        && g.level > f.level + tolerance_mm
                        && f.value < SAME_FACE_VALUE * g.value
                })
        })
        .collect();
    faces
        .into_iter()
        .zip(walls)
        .filter_map(|(f, wall)| (!wall).then_some(f))
        .collect()
}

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
fn hsv(p: &[u8]) -> (f64, f64, f64) {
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
fn components(mask: &[bool], width: usize, height: usize, min_px: usize) -> Vec<Vec<(u32, u32)>> {
    let seeds: Vec<usize> = (0..mask.len()).filter(|&i| mask[i]).collect();
    let mut seen = vec![false; mask.len()];
    components_from(&seeds, mask, &mut seen, width, height, min_px)
}

/// The 4-connected components of `mask` that contain one of `seeds` (pixel indices); `seen` is
/// scratch of the image's size, all false on entry and on return (only touched pixels are
/// reset, so a small region costs what it covers, not the whole image).
fn components_from(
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
fn raised_mask(h: &[f32], width: usize, height: usize, min: f64) -> Result<Vec<bool>, VisionError> {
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
fn median3(heights: &[f32], w: usize, h: usize, u: usize, v: usize) -> f32 {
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

/// Histogram bin of the level search (mm): fine against every tolerance, so no result depends
/// on how a tolerance rounds.
const LEVEL_BIN_MM: f64 = 0.25;

/// Heights at which a region's pixels pile up (flat faces), highest first: the peaks of the
/// heights' density (a Gaussian kernel of σ = tol / 2 over 0.25 mm bins) that hold at least
/// `min_px` pixels within ±tol, each refined to the median of the heights within ±tol / 2 of
/// it. Side faces and mixed pixels spread over a range of heights and form no peak; a flat top
/// is a peak at its own height however many of them there are below it.
fn face_levels(zs: &[f32], tol: f64, min_px: usize) -> Vec<f64> {
    let finite: Vec<f64> = zs
        .iter()
        .filter(|z| z.is_finite())
        .map(|z| *z as f64)
        .collect();
    let Some(top) = finite.iter().copied().reduce(f64::max) else {
        return Vec::new();
    };
    let top = top.clamp(0.0, 1000.0);
    let bins = ((top + 4.0 * tol) / LEVEL_BIN_MM) as usize + 1;
    let mut hist = vec![0f64; bins + 1];
    for z in &finite {
        let b = (z.max(0.0) / LEVEL_BIN_MM).round() as usize;
        hist[b.min(bins)] += 1.0;
    }
    // Smooth with the kernel, ±3σ.
    let sigma_bins = (tol / 2.0 / LEVEL_BIN_MM).max(1.0);
    let reach = (3.0 * sigma_bins).ceil() as usize;
    let kernel: Vec<f64> = (0..=reach)
        .map(|k| (-0.5 * (k as f64 / sigma_bins).powi(2)).exp())
        .collect();
    let dens: Vec<f64> = (0..=bins)
        .map(|i| {
            let mut s = hist[i] * kernel[0];
            for (k, wk) in kernel.iter().enumerate().skip(1) {
                if i >= k {
                    s += hist[i - k] * wk;
                }
                if i + k <= bins {
                    s += hist[i + k] * wk;
                }
            }
            s
        })
        .collect();
    // Local maxima over ±tol, highest level first.
    let win = (tol / LEVEL_BIN_MM).round().max(1.0) as usize;
    let mut levels: Vec<f64> = Vec::new();
    let mut i = bins;
    loop {
        let lo = i.saturating_sub(win);
        let hi = (i + win).min(bins);
        let is_peak = dens[i] > 0.0 && (lo..=hi).all(|j| dens[j] <= dens[i]);
        if is_peak {
            let centre = i as f64 * LEVEL_BIN_MM;
            let count = finite
                .iter()
                .filter(|z| (**z - centre).abs() <= tol)
                .count();
            if count >= min_px {
                let mut near: Vec<f64> = finite
                    .iter()
                    .copied()
                    .filter(|z| (z - centre).abs() <= tol / 2.0)
                    .collect();
                near.sort_by(f64::total_cmp);
                let level = near.get(near.len() / 2).copied().unwrap_or(centre);
                if levels.iter().all(|l| (l - level).abs() > tol) {
                    levels.push(level);
                }
            }
        }
        if i == 0 {
            break;
        }
        i -= 1;
    }
    levels
}

/// World point where pixel (u, v)'s ray meets the plane z = `level`.
fn on_plane(frame: &Frame, pose: &CameraPose, u: f64, v: f64, level: f64) -> Option<[f64; 2]> {
    let c2w = pose.camera_to_world();
    let d = c2w.r * frame.intrinsics.ray(u, v);
    if d.z.abs() < 1e-9 {
        return None;
    }
    let t = (level - c2w.p.z) / d.z;
    (t > 0.0).then(|| {
        let p = c2w.p + d * t;
        [p.x, p.y]
    })
}

/// A rectangle in the world: centre, unit axis of one side, side lengths.
#[derive(Clone, Copy, Debug)]
struct Rect {
    centre: [f64; 2],
    yaw: f64,
    sides: [f64; 2],
    /// RMS distance of the outline points from the rectangle's sides (mm).
    rms: f64,
}

/// `minAreaRect` of world points (OpenCV), then each side refined by a line fit.
fn fit_rect(points: &[[f64; 2]]) -> Result<Rect, VisionError> {
    // OpenCV works in f32: subtract the mean first so millimetres keep their fractions.
    let n = points.len().max(1) as f64;
    let mx = points.iter().map(|p| p[0]).sum::<f64>() / n;
    let my = points.iter().map(|p| p[1]).sum::<f64>() / n;
    let pts: Vector<Point2f> = points
        .iter()
        .map(|p| Point2f::new((p[0] - mx) as f32, (p[1] - my) as f32))
        .collect();
    let rr = imgproc::min_area_rect(&pts)?;
    let mut rect = Rect {
        centre: [rr.center.x as f64 + mx, rr.center.y as f64 + my],
        yaw: (rr.angle as f64).to_radians(),
        sides: [rr.size.width as f64, rr.size.height as f64],
        rms: 0.0,
    };
    // Two rounds of: give each outline point to its nearest side (away from the corners), fit
    // the side's direction, and rebuild the rectangle from the fitted lines.
    for _ in 0..2 {
        let (s, c) = rect.yaw.sin_cos();
        let half = [rect.sides[0] / 2.0, rect.sides[1] / 2.0];
        // Per side: (normal axis index, sign) → points in the rectangle's frame.
        let mut sides: [Vec<[f64; 2]>; 4] = Default::default();
        for p in points {
            let (dx, dy) = (p[0] - rect.centre[0], p[1] - rect.centre[1]);
            let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
            let ex = half[0] - lx.abs();
            let ey = half[1] - ly.abs();
            // Skip points near a corner: they belong to two sides.
            if ex < ey {
                if (half[1] - ly.abs()) > 2.5 {
                    sides[if lx > 0.0 { 0 } else { 1 }].push([lx, ly]);
                }
            } else if (half[0] - lx.abs()) > 2.5 {
                sides[if ly > 0.0 { 2 } else { 3 }].push([lx, ly]);
            }
        }
        // Angle of each side's points (a line along local y for sides 0/1, x for 2/3) and offset.
        let mut angle_sum = 0.0;
        let mut weight = 0.0;
        let mut offsets = [f64::NAN; 4];
        for (k, pts) in sides.iter().enumerate() {
            if pts.len() < 4 {
                continue;
            }
            let (along, across) = if k < 2 { (1, 0) } else { (0, 1) };
            let m = pts.len() as f64;
            let ma = pts.iter().map(|p| p[along]).sum::<f64>() / m;
            let mc = pts.iter().map(|p| p[across]).sum::<f64>() / m;
            let saa: f64 = pts.iter().map(|p| (p[along] - ma).powi(2)).sum();
            let sac: f64 = pts.iter().map(|p| (p[along] - ma) * (p[across] - mc)).sum();
            if saa <= 1e-9 {
                continue;
            }
            let slope = sac / saa;
            // A side along y tilting by +slope in x is a rotation by −atan(slope).
            let a = if k < 2 { -slope.atan() } else { slope.atan() };
            angle_sum += a * m;
            weight += m;
            offsets[k] = mc;
        }
        if weight == 0.0 {
            break;
        }
        let da = angle_sum / weight;
        // Centre and sides from opposite offsets where both sides were fitted.
        let mut local = [0.0, 0.0];
        let mut sides_len = rect.sides;
        for (axis, (a, b)) in [(0usize, (0usize, 1usize)), (1, (2, 3))] {
            if offsets[a].is_finite() && offsets[b].is_finite() {
                local[axis] = (offsets[a] + offsets[b]) / 2.0;
                sides_len[axis] = offsets[a] - offsets[b];
            }
        }
        rect.centre = [
            rect.centre[0] + c * local[0] - s * local[1],
            rect.centre[1] + s * local[0] + c * local[1],
        ];
        rect.sides = sides_len;
        rect.yaw += da;
    }
    // How far the outline strays from the rectangle: a cube's face hugs it, a disc does not.
    // The worst fifth of the outline is left out: depth noise and mixed pixels scatter single
    // outline points off a true face's edge, while a disc or a wedge strays all along.
    let (s, c) = rect.yaw.sin_cos();
    let half = [rect.sides[0] / 2.0, rect.sides[1] / 2.0];
    let mut d2: Vec<f64> = points
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - rect.centre[0], p[1] - rect.centre[1]);
            let (lx, ly) = ((c * dx + s * dy).abs(), (-s * dx + c * dy).abs());
            let d = if lx <= half[0] && ly <= half[1] {
                (half[0] - lx).min(half[1] - ly)
            } else {
                ((lx - half[0]).max(0.0).powi(2) + (ly - half[1]).max(0.0).powi(2)).sqrt()
            };
            d * d
        })
        .collect();
    d2.sort_by(f64::total_cmp);
    let keep = (d2.len() * 4).div_ceil(5).max(1).min(d2.len());
    let sq: f64 = d2[..keep].iter().sum();
    let points = &d2[..keep];
    rect.rms = (sq / points.len().max(1) as f64).sqrt();
    Ok(rect)
}

/// The number of cubes (of the workcell's two sizes) whose stacked height best explains `h`
/// (mm).
fn blocks_under(cubes: &Cubes, h: f64) -> u32 {
    let mut best = (f64::INFINITY, 0u32);
    for large in 0..8u32 {
        for small in 0..8u32 {
            let err = (h - cubes.large_mm * large as f64 - cubes.small_mm * small as f64).abs();
            let n = large + small;
            if err < best.0 - 1e-9 || ((err - best.0).abs() < 1e-9 && n < best.1) {
                best = (err, n);
            }
        }
    }
    best.1
}

/// The detector's masks as an RGB picture: raised pixels in the RGB of their colour class
/// (white when no window holds them), dark red where there is no depth, black for the board.
pub fn mask_image(
    frame: &Frame,
    pose: &CameraPose,
    corr: Option<&DepthCorrection>,
    cfg: &BlockVision,
) -> Result<Vec<u8>, VisionError> {
    let (w, h) = (frame.width, frame.height);
    let heights = heights(frame, pose, corr);
    let raised = raised_mask(&heights, w, h, cfg.min_height_mm)?;
    let mut out = vec![0u8; w * h * 3];
    for i in 0..w * h {
        let px: [u8; 3] = if heights[i].is_nan() {
            [110, 0, 0]
        } else if raised[i] {
            let (hh, s, v) = hsv(&frame.rgb[3 * i..3 * i + 3]);
            match cfg.colours.iter().find(|c| c.contains(hh, s, v)) {
                Some(c) => c.colour.rgb(),
                None => [255, 255, 255],
            }
        } else {
            [0, 0, 0]
        };
        out[3 * i..3 * i + 3].copy_from_slice(&px);
    }
    Ok(out)
}

/// Detects blocks in `frame` given the calibration `pose` and the depth correction.
pub fn detect(
    frame: &Frame,
    pose: &CameraPose,
    corr: Option<&DepthCorrection>,
    cfg: &BlockVision,
    arm: Option<&ArmMask>,
) -> Result<Vec<BlockDetection>, VisionError> {
    let (w, h) = (frame.width, frame.height);
    if frame.rgb.len() != w * h * 3 || frame.depth.len() != w * h {
        return Err(VisionError::Input(format!(
            "frame buffers do not match its {w}×{h} size"
        )));
    }
    let arm = arm.filter(|m| m.width == w && m.height == h && m.count() > 0);
    let mut heights = heights(frame, pose, corr);
    // What the arm may hide is no part of anything: no height, no colour.
    if let Some(m) = arm {
        for (i, z) in heights.iter_mut().enumerate() {
            if m.hides_index(i) {
                *z = f32::NAN;
            }
        }
    }
    let hidden = |i: usize| arm.is_some_and(|m| m.hides_index(i));
    let raised = raised_mask(&heights, w, h, cfg.min_height_mm)?;
    // Pixels without depth that are strongly coloured may be a face's lost edge.
    let colour_of = |i: usize| -> Option<(usize, f64)> {
        let (hh, s, v) = hsv(&frame.rgb[3 * i..3 * i + 3]);
        cfg.colours
            .iter()
            .position(|c| c.contains(hh, s, v))
            .map(|k| (k, v))
    };
    let mut region_mask = raised.clone();
    for i in 0..w * h {
        if heights[i].is_nan() && !hidden(i) && colour_of(i).is_some() {
            region_mask[i] = true;
        }
    }
    // The smallest face worth a look: a quarter of a small block's top at the far edge.
    let footprint = frame.intrinsics.fx / pose.position().z.max(1.0);
    let min_face_px = ((cfg.cubes.small_mm * footprint).powi(2) * 0.25) as usize;
    let mut out = Vec::new();
    // Scratch of the image's size, reused by every face (cleared where it was set).
    let mut mask = vec![false; w * h];
    let mut seen = vec![false; w * h];
    for region in components(&region_mask, w, h, min_face_px) {
        let region_idx: Vec<usize> = region
            .iter()
            .map(|&(u, v)| v as usize * w + u as usize)
            .collect();
        // Heights through a 3×3 median (NaN-aware): depth noise drops by about half and a mixed
        // pixel on a face's rim takes its neighbours' height, so the face's outline follows the
        // face and not the noise. The face levels, the face masks and the fits all use these.
        let zs: Vec<f32> = region
            .iter()
            .map(|&(u, v)| median3(&heights, w, h, u as usize, v as usize))
            .collect();
        let mut faces: Vec<Face> = Vec::new();
        let mut explained = vec![false; region.len()];
        for level in face_levels(&zs, cfg.face_tolerance_mm, min_face_px) {
            // The region's pixels at this level, not yet part of a face.
            let band: Vec<usize> = (0..region.len())
                .filter(|&j| !explained[j] && (zs[j] as f64 - level).abs() <= cfg.face_tolerance_mm)
                .collect();
            let mut colour_votes = vec![0usize; cfg.colours.len()];
            let band_colour: Vec<Option<(usize, f64)>> = band
                .iter()
                .map(|&j| {
                    let c = colour_of(region_idx[j]);
                    if let Some((k, _)) = c {
                        colour_votes[k] += 1;
                    }
                    c
                })
                .collect();
            // A face per colour: blocks that touch, or whose side faces bridge the gap between
            // them in the image, share a region and a level but not a colour, and a face takes
            // its colour from its own pixels only.
            let mut order: Vec<usize> = (0..cfg.colours.len())
                .filter(|&k| colour_votes[k] * 4 >= min_face_px)
                .collect();
            order.sort_by_key(|&k| std::cmp::Reverse(colour_votes[k]));
            for colour in order {
                for &i in &region_idx {
                    mask[i] = false;
                }
                let mut v_face: Vec<f64> = band
                    .iter()
                    .enumerate()
                    .filter_map(|(b, _)| band_colour[b].filter(|c| c.0 == colour).map(|c| c.1))
                    .collect();
                v_face.sort_by(f64::total_cmp);
                let v_med = v_face.get(v_face.len() / 2).copied().unwrap_or(0.0);
                // The face's own pixels: of its colour and about its brightness. A side face of
                // the block turned toward the camera has the colour too, and its topmost pixels
                // lie in the height band, but the lamp lights it less (it is ~40 % darker):
                // letting them in bulges the face toward the camera.
                for (b, &j) in band.iter().enumerate() {
                    if let Some((k, val)) = band_colour[b]
                        && k == colour
                        && val >= SAME_FACE_VALUE * v_med
                    {
                        mask[region_idx[j]] = true;
                    }
                }
                let touches = |mask: &[bool], i: usize| {
                    [i.wrapping_sub(1), i + 1, i.wrapping_sub(w), i + w]
                        .iter()
                        .any(|&j| j < mask.len() && mask[j])
                };
                // Pixels of the band with no colour class (a shaded corner, a specular spot)
                // join the face they touch, two pixels deep.
                let plain: Vec<usize> = band
                    .iter()
                    .enumerate()
                    .filter(|(b, _)| band_colour[*b].is_none())
                    .map(|(_, &j)| region_idx[j])
                    .collect();
                // Pixels of the face's colour and brightness without a depth of the face's at
                // most two pixels from it join it too: depth-less ones (the band a depth jump
                // wipes out) and mixed ones (a depth between the face and the board, where a
                // pixel straddles the face's edge over the board behind). Their colour is the
                // blend of the two, so the colour decides where the edge is, at the half-way
                // point, where the depth would cut the face short by a pixel.
                let holes: Vec<usize> = region_idx
                    .iter()
                    .copied()
                    .filter(|&i| {
                        let z = f64::from(heights[i]);
                        (z.is_nan() || z < level - cfg.face_tolerance_mm)
                            && colour_of(i).is_some_and(|(k, val)| {
                                k == colour && val >= SAME_FACE_VALUE * v_med
                            })
                    })
                    .collect();
                for _ in 0..2 {
                    let grow: Vec<usize> = plain
                        .iter()
                        .chain(holes.iter())
                        .copied()
                        .filter(|&i| !mask[i] && touches(&mask, i))
                        .collect();
                    for i in grow {
                        mask[i] = true;
                    }
                }
                for comp in components_from(&region_idx, &mask, &mut seen, w, h, min_face_px) {
                    let total = comp.len();
                    let outline: Vec<(u32, u32)> = comp
                        .iter()
                        .copied()
                        .filter(|&(u, v)| {
                            let (u, v) = (u as usize, v as usize);
                            u == 0
                                || v == 0
                                || u + 1 == w
                                || v + 1 == h
                                || !mask[v * w + u - 1]
                                || !mask[v * w + u + 1]
                                || !mask[(v - 1) * w + u]
                                || !mask[(v + 1) * w + u]
                        })
                        .collect();
                    let in_colour = comp
                        .iter()
                        .filter(|&&(u, v)| {
                            colour_of(v as usize * w + u as usize).is_some_and(|(k, _)| k == colour)
                        })
                        .count();
                    let mut dev: Vec<f64> = comp
                        .iter()
                        .map(|&(u, v)| heights[v as usize * w + u as usize] as f64)
                        .filter(|z| z.is_finite())
                        .map(|z| (z - level).abs())
                        .collect();
                    dev.sort_by(f64::total_cmp);
                    let noise_mm = 1.4826 * dev.get(dev.len() / 2).copied().unwrap_or(0.0);
                    faces.push(Face {
                        level,
                        colour,
                        confidence: in_colour as f64 / total.max(1) as f64,
                        pixels: comp,
                        outline,
                        noise_mm,
                        value: v_med,
                    });
                }
                for (j, &(u, v)) in region.iter().enumerate() {
                    if mask[v as usize * w + u as usize] {
                        explained[j] = true;
                    }
                }
            }
        }
        for &i in &region_idx {
            mask[i] = false;
        }
        let half_small_top = ((cfg.cubes.small_mm * footprint).powi(2) / 2.0) as usize;
        let faces = without_side_walls(faces, cfg.face_tolerance_mm, half_small_top);
        // A region that reaches the arm's mask may go on behind the arm.
        let region_at_arm = arm.is_some_and(|m| {
            region
                .iter()
                .any(|&(u, v)| m.near(u as f64, v as f64, OCCLUSION_PX))
        });
        let before = out.len();
        judge(frame, pose, cfg, &faces, footprint, &mut out)?;
        if out.len() == before {
            // Something rises above the board but has no flat top: a distractor.
            out.push(distractor_of(
                frame,
                pose,
                cfg,
                &region,
                &zs,
                "no flat top face",
            )?);
        }
        // Of such a region, what may be cut by the arm is a detection whose outline (its top
        // face's rectangle, or a distractor's hull) comes within reach of the mask: a tower's
        // top seen clear beside the arm is not, though its walls run down to it.
        if let (true, Some(m)) = (region_at_arm, arm) {
            for d in &mut out[before..] {
                d.occluded = d.outline_px.is_empty() || outline_near(&d.outline_px, m);
            }
        }
    }
    mark_grabbable(&mut out);
    Ok(out)
}

/// A region within this many pixels of the arm's mask may go on behind it (px).
const OCCLUSION_PX: f64 = 2.0;

/// Whether the closed polygon `outline` (px) passes within [`OCCLUSION_PX`] of the mask:
/// its edges sampled every pixel.
fn outline_near(outline: &[[f64; 2]], m: &ArmMask) -> bool {
    (0..outline.len()).any(|i| {
        let (a, b) = (outline[i], outline[(i + 1) % outline.len()]);
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]).ceil() as usize).max(1);
        (0..=n).any(|k| {
            let t = k as f64 / n as f64;
            let (u, v) = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t);
            m.near(u, v, OCCLUSION_PX + 1.0)
        })
    })
}

/// Turns a region's faces into detections.
fn judge(
    frame: &Frame,
    pose: &CameraPose,
    cfg: &BlockVision,
    faces: &[Face],
    footprint: f64,
    out: &mut Vec<BlockDetection>,
) -> Result<(), VisionError> {
    let mut placed: Vec<BlockDetection> = Vec::new();
    for f in faces {
        // The outline's pixel centres lie half a pixel inside the true edge, so a pixel's
        // footprint is added to each measured side (below). Every outline pixel is the face's
        // (its colour and brightness say so, whatever its depth), so each is put on the face's
        // plane.
        let pts: Vec<[f64; 2]> = f
            .outline
            .iter()
            .filter_map(|&(u, v)| on_plane(frame, pose, u as f64, v as f64, f.level))
            .collect();
        if pts.len() < 8 {
            continue;
        }
        let rect = fit_rect(&pts)?;
        // One pixel's footprint on the face's plane (mm), at the face's middle pixel.
        let (mu, mv) = f.pixels[f.pixels.len() / 2];
        let (mu, mv) = (mu as f64, mv as f64);
        let px_mm = match (
            on_plane(frame, pose, mu, mv, f.level),
            on_plane(frame, pose, mu + 1.0, mv, f.level),
            on_plane(frame, pose, mu, mv + 1.0, f.level),
        ) {
            (Some(a), Some(b), Some(c)) => {
                let d = |p: [f64; 2], q: [f64; 2]| {
                    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
                };
                (d(a, b) + d(a, c)) / 2.0
            }
            _ => 1.0 / footprint,
        };
        let sides = [rect.sides[0] + px_mm, rect.sides[1] + px_mm];
        let (lo, hi) = if sides[0] < sides[1] {
            (sides[0], sides[1])
        } else {
            (sides[1], sides[0])
        };
        let mean = (lo + hi) / 2.0;
        // How much of its rectangle the face fills, counted in pixels through the camera.
        let corners = rect_corners(&rect);
        // A cube's face reaches the corners of its rectangle; a disc's outline cuts them off
        // (a 38 mm cylinder passes ~7 mm from them), whatever the noise does to single points.
        let corner_gap = corners
            .iter()
            .map(|c| {
                pts.iter()
                    .map(|p| ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)).sqrt())
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max);
        let poly: Vec<[f64; 2]> = corners
            .iter()
            .filter_map(|c| {
                crate::camera::model::project(
                    &frame.intrinsics,
                    pose,
                    &Vector3::new(c[0], c[1], f.level),
                )
                .map(|(u, v, _)| [u, v])
            })
            .collect();
        let poly_px = shoelace(&poly).max(1.0);
        let fill = f.pixels.len() as f64 / poly_px;
        let size = cfg
            .cubes
            .matching(mean, SIDE_TOLERANCE_MM)
            .map(|c| (c.name().to_string(), cfg.cubes.side(c)));
        let mut yaw = rect.yaw.rem_euclid(std::f64::consts::FRAC_PI_2);
        if yaw >= std::f64::consts::FRAC_PI_2 - 1e-12 {
            yaw = 0.0;
        }
        // A higher face standing inside this one's rectangle covers it.
        let covered_by = placed
            .iter()
            .any(|p| p.centre[2] > f.level + 10.0 && inside(&rect, p.centre[0], p.centre[1]));
        let distractor = if covered_by {
            None
        } else if hi / lo > 1.25 {
            Some(format!("not square: {hi:.0} × {lo:.0} mm"))
        } else if size.is_none() {
            Some(format!(
                "{mean:.0} mm across: not a {} or {} mm block",
                cfg.cubes.small_mm, cfg.cubes.large_mm
            ))
        } else if rect.rms > outline_limit(f.noise_mm, px_mm) {
            Some(format!(
                "its outline strays {:.1} mm (rms) from a square, more than its {:.1} mm of height noise and {px_mm:.1} mm pixels explain: not a cube's face",
                rect.rms,
                outline_limit(f.noise_mm, px_mm)
            ))
        } else if hull_fill(&pts) < round_fill_limit(mean / px_mm) {
            Some(format!(
                "it is round (its outline fills {:.0} % of the rectangle around it, under the {:.0} % a {:.0} px square reaches; a disc's fills 79 %): not a cube's face",
                100.0 * hull_fill(&pts),
                100.0 * round_fill_limit(mean / px_mm),
                mean / px_mm
            ))
        } else if corner_gap > corner_limit(px_mm) {
            Some(format!(
                "its corners are round (the outline passes {corner_gap:.1} mm from one, more than the {:.1} mm its {px_mm:.1} mm pixels explain): not a cube's face",
                corner_limit(px_mm)
            ))
        } else if fill < 0.88 {
            Some(format!(
                "fills {:.0} % of its rectangle: not a cube's face",
                fill * 100.0
            ))
        } else {
            None
        };
        let (size_name, side) = size.clone().unwrap_or_default();
        let level = if distractor.is_none() && side > 0.0 {
            blocks_under(&cfg.cubes, f.level - side)
        } else {
            0
        };
        placed.push(BlockDetection {
            colour: cfg
                .colours
                .get(f.colour)
                .map(|c| c.colour.name().to_string())
                .unwrap_or_else(|| "unknown".into()),
            confidence: f.confidence,
            size: if distractor.is_some() {
                String::new()
            } else {
                size_name
            },
            sides: [sides[0], sides[1]],
            centre: [rect.centre[0], rect.centre[1], f.level],
            yaw,
            long_yaw: {
                let a = rect.yaw
                    + if sides[0] >= sides[1] {
                        0.0
                    } else {
                        std::f64::consts::FRAC_PI_2
                    };
                a - std::f64::consts::PI * (a / std::f64::consts::PI).round()
            },
            level,
            grabbable: false,
            why: None,
            covered: covered_by,
            distractor,
            outline_px: poly,
            occluded: false,
        });
    }
    // Merge duplicates: two faces of one colour whose centres are within half a block.
    let mut merged: Vec<BlockDetection> = Vec::new();
    for d in placed {
        if let Some(m) = merged.iter_mut().find(|m| {
            m.colour == d.colour
                && (m.centre[2] - d.centre[2]).abs() < cfg.face_tolerance_mm * 2.0
                && ((m.centre[0] - d.centre[0]).powi(2) + (m.centre[1] - d.centre[1]).powi(2))
                    .sqrt()
                    < 12.0
        }) {
            if d.confidence > m.confidence {
                *m = d;
            }
        } else {
            merged.push(d);
        }
    }
    out.extend(merged);
    Ok(())
}

fn rect_corners(r: &Rect) -> [[f64; 2]; 4] {
    let (s, c) = r.yaw.sin_cos();
    let (a, b) = (r.sides[0] / 2.0, r.sides[1] / 2.0);
    [(-a, -b), (a, -b), (a, b), (-a, b)]
        .map(|(x, y)| [r.centre[0] + c * x - s * y, r.centre[1] + s * x + c * y])
}

fn inside(r: &Rect, x: f64, y: f64) -> bool {
    let (s, c) = r.yaw.sin_cos();
    let (dx, dy) = (x - r.centre[0], y - r.centre[1]);
    (c * dx + s * dy).abs() <= r.sides[0] / 2.0 && (-s * dx + c * dy).abs() <= r.sides[1] / 2.0
}

fn shoelace(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        .abs()
        / 2.0
}

/// A region with no block face: reported as a distractor at its highest part.
fn distractor_of(
    frame: &Frame,
    pose: &CameraPose,
    cfg: &BlockVision,
    region: &[(u32, u32)],
    zs: &[f32],
    why: &str,
) -> Result<BlockDetection, VisionError> {
    let top = zs
        .iter()
        .copied()
        .filter(|z| z.is_finite())
        .fold(0.0f32, f32::max) as f64;
    let mut votes = vec![0usize; cfg.colours.len()];
    let mut pts = Vec::new();
    for (j, &(u, v)) in region.iter().enumerate() {
        let i = v as usize * frame.width + u as usize;
        let (h, s, val) = hsv(&frame.rgb[3 * i..3 * i + 3]);
        if let Some(k) = cfg.colours.iter().position(|c| c.contains(h, s, val)) {
            votes[k] += 1;
        }
        if zs[j].is_finite()
            && let Some(p) = on_plane(frame, pose, u as f64, v as f64, zs[j] as f64)
        {
            pts.push(p);
        }
    }
    let (k, n) = votes
        .iter()
        .copied()
        .enumerate()
        .max_by_key(|(_, n)| *n)
        .unwrap_or((0, 0));
    let m = pts.len().max(1) as f64;
    let cx = pts.iter().map(|p| p[0]).sum::<f64>() / m;
    let cy = pts.iter().map(|p| p[1]).sum::<f64>() / m;
    Ok(BlockDetection {
        colour: if n > 0 {
            cfg.colours[k].colour.name().to_string()
        } else {
            "unknown".into()
        },
        confidence: n as f64 / region.len().max(1) as f64,
        size: String::new(),
        sides: [0.0, 0.0],
        centre: [cx, cy, top],
        yaw: 0.0,
        long_yaw: 0.0,
        level: 0,
        grabbable: false,
        why: None,
        covered: false,
        distractor: Some(why.into()),
        outline_px: Vec::new(),
        occluded: false,
    })
}

/// A block is grabbable when it is a block, not covered, and no other piece's centre sits
/// where the open jaws must go (within 45 mm of its centre); `why` says which it is not.
fn mark_grabbable(list: &mut [BlockDetection]) {
    let others: Vec<([f64; 3], bool, String)> = list
        .iter()
        .map(|d| (d.centre, d.covered, d.colour.clone()))
        .collect();
    for d in list.iter_mut() {
        if d.occluded {
            d.grabbable = false;
            d.why = Some(
                "partly hidden by the arm: move it clear (motion.clear_view()) and look again"
                    .into(),
            );
            continue;
        }
        if let Some(r) = &d.distractor {
            d.why = Some(format!("not a block: {r}"));
            continue;
        }
        if d.covered {
            d.why = Some("something stands on it: take that first".into());
            continue;
        }
        // Lower things under this block's footprint (and a little beyond: the walls of a tall
        // stack seen at an angle) are its own stack, not neighbours in the way of the jaws.
        let own = (d.sides[0] + d.sides[1]) / 4.0 + 6.0;
        let crowding = others.iter().find_map(|(c, covered, colour)| {
            let dist = ((c[0] - d.centre[0]).powi(2) + (c[1] - d.centre[1]).powi(2)).sqrt();
            let below = c[2] < d.centre[2] - 5.0;
            (dist > 1.0 && dist < 45.0 && !(*covered && c[2] < d.centre[2]) && !(below && dist < own))
                .then(|| {
                    format!(
                        "a {colour} piece {dist:.0} mm away stands where the open jaws must go (keep 45 mm clear)"
                    )
                })
        });
        d.grabbable = crowding.is_none();
        d.why = crowding;
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn hull_fill_tells_discs_from_squares_at_any_scale_and_turn() {
        for (scale, turn) in [(1.0, 0.0), (10.0, 0.3), (38.0, 1.1)] {
            let (sn, cs) = f64::sin_cos(turn);
            let at = |x: f64, y: f64| [scale * (cs * x - sn * y), scale * (sn * x + cs * y)];
            let square: Vec<[f64; 2]> = (0..40)
                .map(|i| {
                    let f = f64::from(i % 10) / 10.0;
                    match i / 10 {
                        0 => at(f, 0.0),
                        1 => at(1.0, f),
                        2 => at(1.0 - f, 1.0),
                        _ => at(0.0, 1.0 - f),
                    }
                })
                .collect();
            let disc: Vec<[f64; 2]> = (0..64)
                .map(|i| {
                    let a = f64::from(i) * std::f64::consts::TAU / 64.0;
                    at(a.cos(), a.sin())
                })
                .collect();
            let (q, d) = (hull_fill(&square), hull_fill(&disc));
            assert!((q - 1.0).abs() < 1e-9, "square {q}");
            assert!((d - std::f64::consts::FRAC_PI_4).abs() < 0.01, "disc {d}");
        }
        assert_eq!(hull_fill(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), 0.0);
        assert_eq!(hull_fill(&[]), 0.0);
    }

    use super::*;

    #[test]
    fn hsv_matches_opencv_scales() {
        let (h, s, v) = hsv(&[200, 30, 35]);
        assert!(
            (h - 179.12).abs() < 0.01 && (s - 216.75).abs() < 0.1 && v == 200.0,
            "{h} {s} {v}"
        );
        let (h, _, _) = hsv(&[35, 80, 190]);
        assert!((h - 111.29).abs() < 0.01, "{h}");
        assert_eq!(hsv(&[128, 128, 128]).1, 0.0);
    }

    #[test]
    fn stack_counts() {
        let lab = Cubes::new(38.0, 25.0).unwrap();
        assert_eq!(blocks_under(&lab, 0.0), 0);
        assert_eq!(blocks_under(&lab, 38.4), 1);
        assert_eq!(blocks_under(&lab, 24.0), 1);
        assert_eq!(blocks_under(&lab, 76.5), 2);
        assert_eq!(blocks_under(&lab, 114.0), 3);
        assert_eq!(blocks_under(&lab, 63.0), 2);
    }

    #[test]
    fn a_rotated_square_outline_gives_centre_side_and_yaw() {
        let (cx, cy, yaw, side) = (210.0, -40.0, 0.4f64, 38.0);
        let (s, c) = yaw.sin_cos();
        let mut pts = Vec::new();
        for i in 0..40 {
            let t = -side / 2.0 + side * i as f64 / 39.0;
            for (x, y) in [
                (t, -side / 2.0),
                (t, side / 2.0),
                (-side / 2.0, t),
                (side / 2.0, t),
            ] {
                pts.push([cx + c * x - s * y, cy + s * x + c * y]);
            }
        }
        let r = fit_rect(&pts).unwrap();
        assert!((r.centre[0] - cx).abs() < 1e-3 && (r.centre[1] - cy).abs() < 1e-3);
        assert!((r.sides[0] - side).abs() < 1e-3 && (r.sides[1] - side).abs() < 1e-3);
        let d = (r.yaw - yaw).rem_euclid(std::f64::consts::FRAC_PI_2);
        assert!(d.min(std::f64::consts::FRAC_PI_2 - d) < 1e-4, "{}", r.yaw);
    }

    #[test]
    fn levels_are_where_heights_pile_up() {
        let mut zs = vec![38.0f32; 400];
        zs.extend(vec![63.0f32; 300]);
        zs.extend((0..200).map(|i| i as f32 * 0.3));
        let l = face_levels(&zs, 3.0, 100);
        assert_eq!(l.len(), 2, "{l:?}");
        assert!(
            (l[0] - 63.0).abs() < 0.2 && (l[1] - 38.0).abs() < 0.2,
            "{l:?}"
        );
    }

    /// The case from outside: a cube's top with its side faces in view (as many pixels again,
    /// spread from the top down to the board) and noise: the level is the top's whatever the
    /// tolerance, never one that hinges on how the tolerance rounds (3.5 used to find 4 of 74).
    #[test]
    fn the_top_is_found_over_its_side_faces_at_any_tolerance() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::SmallRng::seed_from_u64(7);
        let mut zs: Vec<f32> = (0..900)
            .map(|_| 38.0 + rng.random_range(-1.5f32..1.5))
            .collect();
        // Side faces: a dense ramp just under the top (the walls seen obliquely) …
        zs.extend((0..700).map(|i| 38.0 - 0.05 * i as f32 + rng.random_range(-1.0f32..1.0)));
        // … and mixed pixels anywhere between the top and the board.
        zs.extend((0..200).map(|_| rng.random_range(0.0f32..38.0)));
        for tol in [2.5, 3.0, 3.5, 4.0, 4.4, 5.0] {
            let l = face_levels(&zs, tol, 150);
            assert!(!l.is_empty(), "tol {tol}: no level");
            assert!((l[0] - 38.0).abs() < 0.6, "tol {tol}: {l:?}");
        }
    }
}

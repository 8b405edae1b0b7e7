//! Plane geometry of faces in the world: pixels onto a face's plane, rectangles fitted to an
//! outline, convex hulls and areas.

use crate::vision::error::VisionError;
use opencv::core::{Point2f, Vector};
use opencv::imgproc;

/// A rectangle in the world: centre, unit axis of one side, side lengths.
#[derive(Clone, Copy, Debug)]
pub(super) struct Rect {
    pub(super) centre: [f64; 2],
    pub(super) yaw: f64,
    pub(super) sides: [f64; 2],
    /// RMS distance of the outline points from the rectangle's sides (mm).
    pub(super) rms: f64,
}

/// `minAreaRect` of world points (OpenCV), then each side refined by a line fit.
pub(super) fn fit_rect(points: &[[f64; 2]]) -> Result<Rect, VisionError> {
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
        if !refine(&mut rect, points) {
            break;
        }
    }
    rect.rms = outline_rms(&rect, points);
    Ok(rect)
}

/// One round of the side fits of [`fit_rect`]; false (and `rect` unchanged) when no side had
/// points enough to fit.
fn refine(rect: &mut Rect, points: &[[f64; 2]]) -> bool {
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
        return false;
    }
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
    rect.yaw += angle_sum / weight;
    true
}

/// How far the outline strays from the rectangle (rms, mm): a cube's face hugs it, a disc does
/// not. The worst fifth of the outline is left out: depth noise and mixed pixels scatter single
/// outline points off a true face's edge, while a disc or a wedge strays all along.
fn outline_rms(rect: &Rect, points: &[[f64; 2]]) -> f64 {
    let (s, c) = rect.yaw.sin_cos();
    let half = [rect.sides[0] / 2.0, rect.sides[1] / 2.0];
    let d2: Vec<f64> = points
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
    best_four_fifths_rms(d2)
}

/// The rms of the best four fifths of squared distances `d2` (mm²; 0 for none): how far an
/// outline strays from a shape when noise and mixed pixels scatter single points off it.
pub(super) fn best_four_fifths_rms(mut d2: Vec<f64>) -> f64 {
    d2.sort_by(f64::total_cmp);
    let keep = (d2.len() * 4).div_ceil(5).max(1).min(d2.len());
    let kept = &d2[..keep];
    (kept.iter().sum::<f64>() / kept.len().max(1) as f64).sqrt()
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
pub(super) fn hull_fill(pts: &[[f64; 2]]) -> f64 {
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

pub(super) fn rect_corners(r: &Rect) -> [[f64; 2]; 4] {
    let (s, c) = r.yaw.sin_cos();
    let (a, b) = (r.sides[0] / 2.0, r.sides[1] / 2.0);
    [(-a, -b), (a, -b), (a, b), (-a, b)]
        .map(|(x, y)| [r.centre[0] + c * x - s * y, r.centre[1] + s * x + c * y])
}

pub(super) fn inside(r: &Rect, x: f64, y: f64) -> bool {
    let (s, c) = r.yaw.sin_cos();
    let (dx, dy) = (x - r.centre[0], y - r.centre[1]);
    (c * dx + s * dy).abs() <= r.sides[0] / 2.0 && (-s * dx + c * dy).abs() <= r.sides[1] / 2.0
}

pub(super) fn shoelace(p: &[[f64; 2]]) -> f64 {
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

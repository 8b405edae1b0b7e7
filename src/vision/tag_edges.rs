//! The board's tags, corners from their four edges: every tag the AprilTag library read, and
//! the ones partly hidden by something standing beside them, found where the others put them
//! and read from the bits that show.
//!
//! Each edge of a tag's square is searched at 16 places across the step from its white ring
//! to the black one around it; the step's position (from the share of the profile at the
//! inner level, which averages every sample's noise) gives sub-pixel points, a line is fitted
//! through them, and the corners are where adjacent lines meet. On the simulator's frames
//! these corners are 0.05–0.08 px from the truth where the library's are 0.16–0.25 px, and the
//! camera calibrated from them 0.03–0.05 mm where the library's gives 0.06–0.14 mm; a tag's
//! corners are replaced only when every edge is found and no corner moves more than
//! [`MAX_SHIFT_PX`].
//!
//! A 38 mm block a few millimetres beside a tag, on the camera's side, covers the tag's outer
//! ring of data bits in the image (the camera looks past the block's top edge) while the square
//! the corners sit on stays in view. The library then drops the tag: it corrects one bit here
//! (two cost 245 MB and 0.2 s per detector), and a hidden bit reads as whatever the block's
//! paint is. But the tags it did read say where this one must be: its edges are searched
//! there, and its bits are read with the ones under something raised (depth well in front of
//! the board's plane, or none) left out, as erasures ([`super::tag_code::judge`]). The tag is
//! used when every edge shows enough of itself; its corners are then as sound as a read tag's.

use super::extrinsics::{pose_from, rms_px};
use super::tag_code::{Codebook, Reading, codebook, judge};
use super::tags::TagDetection;
use crate::camera::Frame;
use crate::camera::model::{CameraPose, project};
use crate::config::workcell::TagPlacement;
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};

/// Tags read by the library needed to predict the others (8 corners: a pose good to a pixel
/// at the far tag; one tag's 4 corners are not).
const MIN_DECODED: usize = 2;

/// The prediction is trusted only when the tags it rests on agree with the board to this RMS
/// (px); more means a tag is turned, crooked or moved, and nothing is predicted.
const MAX_PREDICTION_PX: f64 = 2.0;

/// A point is under something when its depth is this much in front of the tag's plane (mm):
/// the smallest piece is 25 mm tall, the depth noise a few mm.
const RAISED_MM: f64 = 10.0;

/// Places along each edge where it is searched, how many must find it, and the share of the
/// edge they must span (a corner is where two edges' lines meet: the line through a short
/// piece of an edge would put it wherever noise tilts that piece).
const EDGE_SAMPLES: usize = 16;
const MIN_EDGE_SAMPLES: usize = 5;
const MIN_EDGE_SPAN: f64 = 0.3;

/// How far each side of an edge it is searched (cells): the prediction from the other tags is
/// good to a fraction of a pixel, and the nearer the search stays to the edge, the nearer to
/// it something standing beside the tag can be.
const EDGE_REACH_CELLS: f64 = 0.45;

/// An edge's points must lie on its line to this RMS (px).
const MAX_EDGE_RMS_PX: f64 = 0.6;

/// Grey levels between the white ring and the black square, at least.
const MIN_CONTRAST: f64 = 20.0;

/// A read tag's corners are replaced by the edge fit's only when none moves farther (px): the
/// library's are good to a fraction of a pixel, so a larger move is the fit gone wrong.
pub const MAX_SHIFT_PX: f64 = 1.0;

/// A projective map from the tag's own square ([-1, 1]², y toward its bottom edge) to pixels.
#[derive(Clone, Copy, Debug)]
struct Homography(Matrix3<f64>);

/// The tag's corners in its own square, in the detector's order.
const SQUARE: [[f64; 2]; 4] = [[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]];

impl Homography {
    /// The map taking [`SQUARE`]'s corners to `corners` (px); `None` if they are degenerate.
    fn to(corners: &[[f64; 2]; 4]) -> Option<Homography> {
        let mut a = SMatrix::<f64, 8, 8>::zeros();
        let mut b = SVector::<f64, 8>::zeros();
        for (i, (s, p)) in SQUARE.iter().zip(corners).enumerate() {
            let (x, y, u, v) = (s[0], s[1], p[0], p[1]);
            let r = 2 * i;
            a.row_mut(r)
                .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
            a.row_mut(r + 1)
                .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
            b[r] = u;
            b[r + 1] = v;
        }
        let h = a.lu().solve(&b)?;
        Some(Homography(Matrix3::new(
            h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0,
        )))
    }

    /// Where the square's point (x, y) is in the image (px).
    fn at(&self, x: f64, y: f64) -> [f64; 2] {
        let p = self.0 * Vector3::new(x, y, 1.0);
        [p.x / p.z, p.y / p.z]
    }
}

/// The frame as the search reads it: grey levels, depth, and the pose the other tags give.
struct View<'a> {
    frame: &'a Frame,
    grey: &'a [u8],
    pose: CameraPose,
}

impl View<'_> {
    /// Grey level at (u, v) px, bilinear; `None` outside the image.
    fn grey_at(&self, p: [f64; 2]) -> Option<f64> {
        let (w, h) = (self.frame.width, self.frame.height);
        let (u, v) = (p[0], p[1]);
        if !(u >= 0.0 && v >= 0.0 && u < (w - 1) as f64 && v < (h - 1) as f64) {
            return None;
        }
        let (x, y) = (u as usize, v as usize);
        let (fx, fy) = (u - x as f64, v - y as f64);
        let g = |x: usize, y: usize| self.grey[y * w + x] as f64;
        let top = g(x, y) * (1.0 - fx) + g(x + 1, y) * fx;
        let bottom = g(x, y + 1) * (1.0 - fx) + g(x + 1, y + 1) * fx;
        Some(top * (1.0 - fy) + bottom * fy)
    }

    /// Camera depth (mm) of the board plane seen at pixel (u, v), by the pose.
    fn board_depth(&self, p: [f64; 2]) -> Option<f64> {
        let c2w = self.pose.camera_to_world();
        let d = c2w.r * self.frame.intrinsics.ray(p[0], p[1]);
        // The ray has camera depth 1 per unit, so the depth is where it meets z = 0.
        let t = -c2w.p.z / d.z;
        (d.z.abs() > 1e-9 && t > 0.0).then_some(t)
    }

    /// Depth (mm) at the pixel nearest (u, v): the median of its 3×3 neighbours that have one;
    /// `None` outside the image or with fewer than 5 of them.
    fn depth_at(&self, p: [f64; 2]) -> Option<f64> {
        let (w, h) = (self.frame.width as i64, self.frame.height as i64);
        let (u, v) = (p[0].round() as i64, p[1].round() as i64);
        if u < 1 || v < 1 || u >= w - 1 || v >= h - 1 {
            return None;
        }
        let mut d: Vec<u16> = Vec::with_capacity(9);
        for y in v - 1..=v + 1 {
            for x in u - 1..=u + 1 {
                let c = self.frame.depth[(y * w + x) as usize];
                if c > 0 {
                    d.push(c);
                }
            }
        }
        if d.len() < 5 {
            return None;
        }
        d.sort_unstable();
        Some(d[d.len() / 2] as f64 * self.frame.depth_scale)
    }
}

/// One tag being searched: where its square's points are in the image.
struct Search<'a> {
    view: &'a View<'a>,
    /// Its square → image, as far as known.
    h: Homography,
    /// Measured minus predicted depth over the tag (mm): the depth camera's own offset here.
    depth_offset: f64,
}

impl Search<'_> {
    /// Whether the square's point (x, y) is hidden: something raised over it, or no depth.
    fn hidden(&self, x: f64, y: f64) -> bool {
        let p = self.h.at(x, y);
        match (self.view.depth_at(p), self.view.board_depth(p)) {
            (Some(d), Some(z)) => d - z < self.depth_offset - RAISED_MM,
            _ => true,
        }
    }

    /// The median of measured minus predicted depth over the tag's cells (mm), 0 without any.
    fn measure_depth_offset(&mut self) {
        let n = 9;
        let mut diffs: Vec<f64> = (0..n * n)
            .filter_map(|i| {
                let (x, y) = (
                    -1.8 + 3.6 * ((i % n) as f64 + 0.5) / n as f64,
                    -1.8 + 3.6 * ((i / n) as f64 + 0.5) / n as f64,
                );
                let p = self.h.at(x, y);
                Some(self.view.depth_at(p)? - self.view.board_depth(p)?)
            })
            .collect();
        diffs.sort_by(f64::total_cmp);
        self.depth_offset = diffs.get(diffs.len() / 2).copied().unwrap_or(0.0);
    }

    /// The square's side of one cell, in its own units.
    fn cell(&self, book: &Codebook) -> f64 {
        2.0 / book.border as f64
    }

    /// Edge `i` (from corner `i` to the next) fitted to the image: a point on it and its
    /// direction (px); `None` where too little of it shows or it is not straight.
    fn edge(&self, book: &Codebook, i: usize) -> Option<(Vector2<f64>, Vector2<f64>)> {
        let (a, b) = (SQUARE[i], SQUARE[(i + 1) % 4]);
        let out = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        let reach = EDGE_REACH_CELLS * self.cell(book);
        let mut points: Vec<Vector2<f64>> = Vec::with_capacity(EDGE_SAMPLES);
        let (mut first, mut last) = (f64::INFINITY, f64::NEG_INFINITY);
        for j in 0..EDGE_SAMPLES {
            let t = 0.05 + 0.9 * (j as f64 + 0.5) / EDGE_SAMPLES as f64;
            let e = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
            let inner = [e[0] - reach * out[0], e[1] - reach * out[1]];
            let outer = [e[0] + reach * out[0], e[1] + reach * out[1]];
            if self.hidden(inner[0], inner[1]) || self.hidden(outer[0], outer[1]) {
                continue;
            }
            if let Some(p) =
                self.crossing(self.h.at(inner[0], inner[1]), self.h.at(outer[0], outer[1]))
            {
                points.push(p);
                first = first.min(t);
                last = last.max(t);
            }
        }
        if last - first < MIN_EDGE_SPAN {
            return None;
        }
        fit_line(&points)
    }

    /// Where the grey level steps from the square's own ring (at `inner`) to the ring around
    /// it (at `outer`) along the segment between them (px): the step's position from the share
    /// of the profile at the inner level, which averages the noise of every sample.
    fn crossing(&self, inner: [f64; 2], outer: [f64; 2]) -> Option<Vector2<f64>> {
        let (p, q) = (Vector2::from(inner), Vector2::from(outer));
        let len = (q - p).norm();
        let steps = ((len / 0.25).ceil() as usize).max(8);
        let profile: Vec<f64> = (0..=steps)
            .map(|k| {
                self.view
                    .grey_at((p + (q - p) * (k as f64 / steps as f64)).into())
            })
            .collect::<Option<Vec<f64>>>()?;
        let ends = 3;
        let a = profile[..ends].iter().sum::<f64>() / ends as f64;
        let b = profile[profile.len() - ends..].iter().sum::<f64>() / ends as f64;
        if (a - b).abs() < MIN_CONTRAST {
            return None;
        }
        let inner_like: f64 = profile
            .iter()
            .map(|v| ((v - b) / (a - b)).clamp(0.0, 1.0))
            .sum::<f64>()
            - 0.5;
        let at = (inner_like / steps as f64).clamp(0.0, 1.0);
        Some(p + (q - p) * at)
    }

    /// The square's corners refined from its four edges (px); `None` unless every edge shows.
    fn refine(&self, book: &Codebook) -> Option<[[f64; 2]; 4]> {
        let edges: Vec<_> = (0..4).map(|i| self.edge(book, i)).collect::<Option<_>>()?;
        let mut corners = [[0.0; 2]; 4];
        for (i, c) in corners.iter_mut().enumerate() {
            let p = meet(edges[(i + 3) % 4], edges[i])?;
            *c = [p.x, p.y];
        }
        Some(corners)
    }
}

/// The line through `points` (least squares, perpendicular distances): a point on it and its
/// direction; `None` for too few points or points not on one line.
fn fit_line(points: &[Vector2<f64>]) -> Option<(Vector2<f64>, Vector2<f64>)> {
    if points.len() < MIN_EDGE_SAMPLES {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector2<f64>>() / n;
    let cov = points
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<nalgebra::Matrix2<f64>>()
        / n;
    let eig = cov.symmetric_eigen();
    let k = if eig.eigenvalues[0] > eig.eigenvalues[1] {
        0
    } else {
        1
    };
    let dir = eig.eigenvectors.column(k).into_owned();
    let rms = eig.eigenvalues[1 - k].max(0.0).sqrt();
    (rms <= MAX_EDGE_RMS_PX).then_some((mean, dir))
}

/// Where two lines (point, direction) meet; `None` for parallel ones.
fn meet(a: (Vector2<f64>, Vector2<f64>), b: (Vector2<f64>, Vector2<f64>)) -> Option<Vector2<f64>> {
    let cross = a.1.x * b.1.y - a.1.y * b.1.x;
    if cross.abs() < 1e-9 {
        return None;
    }
    let d = b.0 - a.0;
    let t = (d.x * b.1.y - d.y * b.1.x) / cross;
    Some(a.0 + a.1 * t)
}

/// A grey level over the square as a plane a + b·x + c·y, fitted to samples (x, y, level).
fn fit_level(samples: &[(f64, f64, f64)]) -> Option<Vector3<f64>> {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for &(x, y, v) in samples {
        let f = Vector3::new(1.0, x, y);
        a += f * f.transpose();
        b += f * v;
    }
    if samples.len() < 3 {
        return None;
    }
    a.lu().solve(&b).or_else(|| {
        let mean = samples.iter().map(|s| s.2).sum::<f64>() / samples.len() as f64;
        Some(Vector3::new(mean, 0.0, 0.0))
    })
}

impl Search<'_> {
    /// The mean grey level over a cell centred at the square's (x, y).
    fn cell_level(&self, book: &Codebook, x: f64, y: f64) -> Option<f64> {
        let d = 0.15 * self.cell(book);
        let at = [(0.0, 0.0), (-d, -d), (d, -d), (d, d), (-d, d)];
        let sum = at
            .iter()
            .map(|(dx, dy)| self.view.grey_at(self.h.at(x + dx, y + dy)))
            .sum::<Option<f64>>()?;
        Some(sum / at.len() as f64)
    }

    /// The square's point at the centre of cell (cx, cy).
    fn cell_centre(&self, book: &Codebook, cx: i32, cy: i32) -> (f64, f64) {
        let c = self.cell(book);
        (-1.0 + c * (cx as f64 + 0.5), -1.0 + c * (cy as f64 + 0.5))
    }

    /// The white and the black level (planes over the square), from the cells that show of
    /// the ring around the square and the square's own ring: black and white, or white and
    /// black for a reversed border like tagStandard41h12's.
    fn levels(&self, book: &Codebook) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let n = book.border;
        let (mut outer, mut inner) = (Vec::new(), Vec::new());
        for cy in -1..=n {
            for cx in -1..=n {
                let ring = |lo: i32, hi: i32| {
                    (cx == lo || cx == hi || cy == lo || cy == hi)
                        && (lo..=hi).contains(&cx)
                        && (lo..=hi).contains(&cy)
                };
                let into = if ring(-1, n) {
                    &mut outer
                } else if ring(0, n - 1) {
                    &mut inner
                } else {
                    continue;
                };
                let (x, y) = self.cell_centre(book, cx, cy);
                if self.hidden(x, y) {
                    continue;
                }
                if let Some(v) = self.cell_level(book, x, y) {
                    into.push((x, y, v));
                }
            }
        }
        let (outer, inner) = (fit_level(&outer)?, fit_level(&inner)?);
        Some(if book.reversed {
            (inner, outer)
        } else {
            (outer, inner)
        })
    }

    /// The tag's bits read against the mid level between white and black, hidden ones left out.
    fn read(&self, book: &Codebook) -> Option<Reading> {
        let (white, black) = self.levels(book)?;
        let level = |p: &Vector3<f64>, x: f64, y: f64| p.x + p.y * x + p.z * y;
        if level(&white, 0.0, 0.0) - level(&black, 0.0, 0.0) < MIN_CONTRAST {
            return None;
        }
        let mut r = Reading {
            code: 0,
            shown: 0,
            visible: 0,
            margin: 0.0,
        };
        let (mut w_sum, mut w_n, mut b_sum, mut b_n) = (0.0, 0u32, 0.0, 0u32);
        for (i, &(cx, cy)) in book.cells.iter().enumerate() {
            let bit = 1u64 << (book.nbits as usize - 1 - i);
            let (x, y) = self.cell_centre(book, cx, cy);
            if self.hidden(x, y) {
                continue;
            }
            let Some(v) = self.cell_level(book, x, y) else {
                continue;
            };
            let d = v - (level(&white, x, y) + level(&black, x, y)) / 2.0;
            r.shown |= bit;
            r.visible += 1;
            if d > 0.0 {
                r.code |= bit;
                w_sum += d;
                w_n += 1;
            } else {
                b_sum -= d;
                b_n += 1;
            }
        }
        r.margin = (w_sum / w_n.max(1) as f64).min(b_sum / b_n.max(1) as f64);
        Some(r)
    }
}

/// The tags `found` (the library's detections in `frame`, whose grey levels are `grey`) as
/// the station uses them, sorted by id: each of `board`'s tags with its corners fitted again
/// to its edges where that holds, and those of the board it missed that can be read where the
/// others put them, partly hidden (`hidden` set to their bits that do not show). Unchanged
/// when fewer than two of the board's tags were read, or they disagree with the board.
pub fn refine(
    board: &[TagPlacement],
    frame: &Frame,
    grey: &[u8],
    found: &[TagDetection],
) -> Vec<TagDetection> {
    let mut out = found.to_vec();
    let (Some(book), Some(pose)) = (codebook(), board_pose(board, frame, grey, found)) else {
        return out;
    };
    let view = View { frame, grey, pose };
    for d in out.iter_mut().filter(|d| d.hidden == 0) {
        if board.iter().any(|t| t.id == d.id)
            && let Some(corners) = refit(&view, book, &d.corners)
        {
            d.centre = Homography::to(&corners).map_or(d.centre, |h| h.at(0.0, 0.0));
            d.corners = corners;
        }
    }
    let missed = board.iter().filter(|t| !found.iter().any(|d| d.id == t.id));
    let hidden: Vec<TagDetection> = missed.filter_map(|t| read_hidden(&view, book, t)).collect();
    out.extend(hidden);
    out.sort_by_key(|d| d.id);
    out
}

/// The camera's pose from the board's tags the library read, if at least [`MIN_DECODED`] were
/// and they agree with the board to [`MAX_PREDICTION_PX`].
fn board_pose(
    board: &[TagPlacement],
    frame: &Frame,
    grey: &[u8],
    found: &[TagDetection],
) -> Option<CameraPose> {
    let read: Vec<(&TagPlacement, &TagDetection)> = found
        .iter()
        .filter(|d| d.hidden == 0)
        .filter_map(|d| board.iter().find(|t| t.id == d.id).map(|t| (t, d)))
        .collect();
    if read.len() < MIN_DECODED || grey.len() * 3 != frame.rgb.len() {
        return None;
    }
    let world: Vec<Vector3<f64>> = read.iter().flat_map(|(t, _)| t.corners()).collect();
    let pixels: Vec<[f64; 2]> = read.iter().flat_map(|(_, d)| d.corners).collect();
    let k = &frame.intrinsics;
    let pose = pose_from(k, &world, &pixels).ok()?;
    (rms_px(k, &pose, &world, &pixels) <= MAX_PREDICTION_PX).then_some(pose)
}

/// A search of the square whose corners are thought to be at `corners` (px).
fn search_at<'a>(view: &'a View<'a>, corners: &[[f64; 2]; 4]) -> Option<Search<'a>> {
    let mut s = Search {
        view,
        h: Homography::to(corners)?,
        depth_offset: 0.0,
    };
    s.measure_depth_offset();
    Some(s)
}

/// The corners fitted to the edges of the square thought to be at `corners`: twice, the second
/// search starting from the edges the first found; `None` where an edge does not show enough
/// of itself or a corner moves more than [`MAX_SHIFT_PX`] from `start` (a read tag's corners).
fn fit_corners(
    s: &mut Search,
    book: &Codebook,
    start: Option<&[[f64; 2]; 4]>,
) -> Option<[[f64; 2]; 4]> {
    let mut corners = [[0.0; 2]; 4];
    for _ in 0..2 {
        corners = s.refine(book)?;
        s.h = Homography::to(&corners)?;
    }
    if let Some(start) = start {
        let moved = corners
            .iter()
            .zip(start)
            .map(|(a, b)| (a[0] - b[0]).hypot(a[1] - b[1]))
            .fold(0.0, f64::max);
        if moved > MAX_SHIFT_PX {
            return None;
        }
    }
    Some(corners)
}

/// A read tag's corners fitted again to its edges.
fn refit(view: &View, book: &Codebook, corners: &[[f64; 2]; 4]) -> Option<[[f64; 2]; 4]> {
    let mut s = search_at(view, corners)?;
    fit_corners(&mut s, book, Some(corners))
}

/// Tag `t` searched where the pose puts it and read from the bits that show.
fn read_hidden(view: &View, book: &Codebook, t: &TagPlacement) -> Option<TagDetection> {
    let mut predicted = [[0.0; 2]; 4];
    for (p, w) in predicted.iter_mut().zip(t.corners()) {
        let (u, v, _) = project(&view.frame.intrinsics, &view.pose, &w)?;
        *p = [u, v];
    }
    let mut s = search_at(view, &predicted)?;
    let corners = fit_corners(&mut s, book, None)?;
    let reading: Reading = s.read(book)?;
    let errors = judge(book, t.id, &reading)?;
    Some(TagDetection {
        id: t.id,
        centre: s.h.at(0.0, 0.0),
        corners,
        margin: reading.margin as f32,
        hamming: errors,
        hidden: book.nbits - reading.visible,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_homography_maps_the_square_to_its_corners() {
        let corners = [[10.0, 40.0], [42.0, 38.0], [40.0, 9.0], [11.0, 12.0]];
        let h = Homography::to(&corners).unwrap();
        for (s, c) in SQUARE.iter().zip(&corners) {
            let p = h.at(s[0], s[1]);
            assert!((p[0] - c[0]).abs() < 1e-9 && (p[1] - c[1]).abs() < 1e-9);
        }
        assert!(Homography::to(&[[0.0, 0.0]; 4]).is_none());
    }

    #[test]
    fn lines_are_fitted_and_met() {
        let pts: Vec<Vector2<f64>> = (0..6)
            .map(|i| Vector2::new(i as f64, 2.0 * i as f64 + 1.0))
            .collect();
        let l = fit_line(&pts).unwrap();
        let v: Vec<Vector2<f64>> = (0..6).map(|i| Vector2::new(3.0, i as f64)).collect();
        let m = meet(l, fit_line(&v).unwrap()).unwrap();
        assert!((m - Vector2::new(3.0, 7.0)).norm() < 1e-9);
        assert!(fit_line(&pts[..3]).is_none(), "too few points");
    }
}

//! Intrinsic calibration from a printed checkerboard (Checkpoint 1's camera calibration): find
//! the inner corners in a view (OpenCV's sector-based search to find the board, then
//! `findChessboardCorners` and `cornerSubPix` on its box for exact corners),
//! then `calibrateCamera` over the views; per-view errors, dropping bad views and fitting
//! again, the comparison with the camera's own intrinsics, and an atomic save.

use super::error::VisionError;
use crate::camera::Frame;
use crate::camera::model::Intrinsics;
use opencv::core::{Mat, Point2f, Point3f, Rect, Size, TermCriteria, Vector};
use opencv::prelude::*;

/// The printed pattern: inner corners along each side and the square's side (mm).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pattern {
    /// Inner corners along the rows.
    pub cols: usize,
    /// Inner corners along the columns.
    pub rows: usize,
    /// Square side (mm).
    pub square: f64,
}

/// Frames at least this wide (px) are searched for the board at half size.
const HALVE_FROM_PX: usize = 1280;

/// The pattern's inner corners in a frame (px, OpenCV's order), or `None` if it is not seen.
///
/// Two OpenCV searches, each used for what it does best. The sector-based search
/// (`findChessboardCornersSB`, on a half-size image of a large frame) decides whether the whole
/// board is in view and where, in a bounded time whatever the view holds (half size saves
/// 0.15 s a view of a 1280×720 frame here: the stock plan's 60 views in 19 s instead of 28 s).
/// The classic search (`findChessboardCorners` + `cornerSubPix`) gives the more exact corners
/// (its calibrations come out within 0.14 px of the true distortion here, the sector search's
/// within 0.44 px), but on a frame with the board partly out of view or too steep it can take
/// 30 s and more before it gives up; run on the board's box only, it takes a few ms.
pub fn find_corners(frame: &Frame, p: &Pattern) -> Result<Option<Vec<[f64; 2]>>, VisionError> {
    let grey = frame.grey();
    let m = Mat::from_slice(&grey)?;
    let m = m.reshape(1, frame.height as i32)?;
    let size = Size::new(p.cols as i32, p.rows as i32);
    // The sector search only has to say where the board is: on a half-size image of a
    // 1280×720 frame it finds the same views (39 of 60 of the stock plan, the same fit to
    // 1e-5 px) in much less time, and the corners come from the classic search at full size.
    // Smaller frames are searched as they are: their squares are small already.
    let halve = frame.width >= HALVE_FROM_PX;
    let scale = if halve { 2.0f32 } else { 1.0 };
    let mut rough = Mat::default();
    let seen = if halve {
        let mut small = Mat::default();
        opencv::imgproc::resize(
            &m,
            &mut small,
            Size::new(m.cols() / 2, m.rows() / 2),
            0.0,
            0.0,
            opencv::imgproc::INTER_AREA,
        )?;
        sector_search(&small, size, &mut rough)?
    } else {
        sector_search(&m, size, &mut rough)?
    };
    if !seen || rough.total() != p.cols * p.rows {
        return Ok(None);
    }
    let rough: Vec<Point2f> = (0..rough.total() as i32)
        .map(|i| {
            rough
                .at::<Point2f>(i)
                .map(|c| Point2f::new((c.x + 0.5) * scale - 0.5, (c.y + 0.5) * scale - 0.5))
        })
        .collect::<Result<_, _>>()?;
    let Some(region) = board_box(&rough, p.cols, m.cols(), m.rows()) else {
        return Ok(None);
    };
    let crop = Mat::roi(&m, region)?.try_clone()?;
    let mut corners: Vector<Point2f> = Vector::new();
    let found = opencv::calib3d::find_chessboard_corners(
        &crop,
        size,
        &mut corners,
        opencv::calib3d::CALIB_CB_ADAPTIVE_THRESH
            | opencv::calib3d::CALIB_CB_NORMALIZE_IMAGE
            | opencv::calib3d::CALIB_CB_FAST_CHECK,
    )?;
    if !found || corners.len() != p.cols * p.rows {
        return Ok(None);
    }
    opencv::imgproc::corner_sub_pix(
        &crop,
        &mut corners,
        // A 15 × 15 px window: a square is 20–40 px here, and more edge pixels average better.
        Size::new(7, 7),
        Size::new(-1, -1),
        TermCriteria::new(
            opencv::core::TermCriteria_EPS + opencv::core::TermCriteria_COUNT,
            50,
            1e-4,
        )?,
    )?;
    Ok(Some(
        corners
            .iter()
            .map(|c| {
                [
                    (c.x + region.x as f32) as f64,
                    (c.y + region.y as f32) as f64,
                ]
            })
            .collect(),
    ))
}

/// OpenCV's sector-based search for a board of `size` inner corners in `image`: whether it is
/// there, its rough corners into `rough`.
fn sector_search(
    image: &impl opencv::core::ToInputArray,
    size: Size,
    rough: &mut Mat,
) -> opencv::Result<bool> {
    opencv::calib3d::find_chessboard_corners_sb(
        image,
        size,
        rough,
        opencv::calib3d::CALIB_CB_NORMALIZE_IMAGE,
    )
}

/// The image box (px) around a board's rough inner corners, with a margin of one and a half
/// squares (the outer squares and a quiet border, which the classic search needs) plus 10 px,
/// clipped to the image; `None` if nothing of it is left.
fn board_box(corners: &[Point2f], cols: usize, width: i32, height: i32) -> Option<Rect> {
    if corners
        .iter()
        .any(|c| !(c.x.is_finite() && c.y.is_finite()))
    {
        return None;
    }
    let mut square = 0f32;
    for pair in corners.chunks(cols).flat_map(|row| row.windows(2)) {
        square =
            square.max(((pair[0].x - pair[1].x).powi(2) + (pair[0].y - pair[1].y).powi(2)).sqrt());
    }
    let margin = 1.5 * square + 10.0;
    let (mut x0, mut y0, mut x1, mut y1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for c in corners {
        x0 = x0.min(c.x);
        y0 = y0.min(c.y);
        x1 = x1.max(c.x);
        y1 = y1.max(c.y);
    }
    if corners.is_empty() {
        return None;
    }
    let left = ((x0 - margin).floor() as i32).clamp(0, width);
    let top = ((y0 - margin).floor() as i32).clamp(0, height);
    let right = ((x1 + margin).ceil() as i32).clamp(0, width);
    let bottom = ((y1 + margin).ceil() as i32).clamp(0, height);
    (right - left > 2 && bottom - top > 2).then(|| Rect::new(left, top, right - left, bottom - top))
}

/// The result of a calibration.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntrinsicsFit {
    /// The fitted intrinsics (with distortion).
    pub intrinsics: Intrinsics,
    /// RMS reprojection error over every corner of the views used (px).
    pub rms_px: f64,
    /// RMS reprojection error of each view given (px): a kept view's in the final fit, a
    /// dropped view's in the last fit that used it.
    pub per_view_px: Vec<f64>,
    /// Views left out of the final fit (their error was above the limit).
    pub dropped: Vec<usize>,
    /// The error above which a view was an outlier (px): the limit given, or the one found.
    #[serde(default)]
    pub drop_limit_px: f64,
    /// The pixel box the views' corners cover `[u0, v0, u1, v1]`.
    #[serde(default)]
    pub covered_px: [f64; 4],
    /// The pattern.
    pub pattern: Pattern,
}

/// The pattern's corners on its own plane (mm), in the order OpenCV finds them.
fn object_points(p: &Pattern) -> Vector<Point3f> {
    let mut v = Vector::new();
    for j in 0..p.rows {
        for i in 0..p.cols {
            v.push(Point3f::new(
                (i as f64 * p.square) as f32,
                (j as f64 * p.square) as f32,
                0.0,
            ));
        }
    }
    v
}

/// One `calibrateCamera` over `views`: the intrinsics, the overall RMS and each view's RMS.
fn fit_once(
    views: &[&Vec<[f64; 2]>],
    p: &Pattern,
    width: u32,
    height: u32,
) -> Result<(Intrinsics, f64, Vec<f64>), VisionError> {
    let mut obj: Vector<Vector<Point3f>> = Vector::new();
    let mut img: Vector<Vector<Point2f>> = Vector::new();
    for v in views {
        obj.push(object_points(p));
        img.push(
            v.iter()
                .map(|c| Point2f::new(c[0] as f32, c[1] as f32))
                .collect(),
        );
    }
    let mut k = Mat::default();
    let mut d = Mat::default();
    let mut rvecs: Vector<Mat> = Vector::new();
    let mut tvecs: Vector<Mat> = Vector::new();
    let rms = opencv::calib3d::calibrate_camera(
        &obj,
        &img,
        Size::new(width as i32, height as i32),
        &mut k,
        &mut d,
        &mut rvecs,
        &mut tvecs,
        // k3 stays 0: a mild lens needs k1, k2 (and p1, p2), and a free k3 fitted on views
        // that do not reach the image corners bends the model there.
        opencv::calib3d::CALIB_FIX_K3,
        TermCriteria::new(
            opencv::core::TermCriteria_EPS + opencv::core::TermCriteria_COUNT,
            100,
            1e-12,
        )?,
    )?;
    let at = |m: &Mat, i: i32, j: i32| -> Result<f64, VisionError> {
        m.at_2d::<f64>(i, j).copied().map_err(VisionError::from)
    };
    let mut dist = [0.0; 5];
    let dv: Vec<f64> = (0..d.total() as i32)
        .map(|i| d.at::<f64>(i).copied().map_err(VisionError::from))
        .collect::<Result<_, _>>()?;
    for (i, v) in dv.iter().take(5).enumerate() {
        dist[i] = *v;
    }
    let intrinsics = Intrinsics {
        width,
        height,
        fx: at(&k, 0, 0)?,
        fy: at(&k, 1, 1)?,
        cx: at(&k, 0, 2)?,
        cy: at(&k, 1, 2)?,
        dist,
    };
    let mut per_view = Vec::with_capacity(views.len());
    for (i, v) in views.iter().enumerate() {
        let mut projected: Vector<Point2f> = Vector::new();
        opencv::calib3d::project_points_def(
            &object_points(p),
            &rvecs.get(i)?,
            &tvecs.get(i)?,
            &k,
            &d,
            &mut projected,
        )?;
        let se: f64 = projected
            .iter()
            .zip(v.iter())
            .map(|(a, b)| (a.x as f64 - b[0]).powi(2) + (a.y as f64 - b[1]).powi(2))
            .sum();
        per_view.push((se / v.len().max(1) as f64).sqrt());
    }
    Ok((intrinsics, rms, per_view))
}

/// Without a limit given, a view is an outlier when its error is above this many times the
/// median view's (a view whose corners something pulled: a finger over the board, a blurred
/// frame) ...
const OUTLIER_TIMES_MEDIAN: f64 = 3.0;
/// ... and above this (px): views of a clean image all agree to a few hundredths of a pixel,
/// and none of them is an outlier for being at 0.1 px beside a median of 0.03.
const OUTLIER_FLOOR_PX: f64 = 0.25;
/// Rounds of dropping and fitting again (each round's fit moves the others' errors a little).
const OUTLIER_ROUNDS: usize = 4;

/// Calibrates from views of the pattern (each the corners [`find_corners`] gave), leaving
/// out views whose error marks them as outliers and fitting again until none is left: with
/// `drop_above_px`, views whose error is above it; without, views above
/// [`OUTLIER_TIMES_MEDIAN`] times the median view's error and [`OUTLIER_FLOOR_PX`].
pub fn calibrate(
    views: &[Vec<[f64; 2]>],
    p: &Pattern,
    width: u32,
    height: u32,
    drop_above_px: Option<f64>,
) -> Result<IntrinsicsFit, VisionError> {
    if views.len() < 3 {
        return Err(VisionError::Unseen(format!(
            "{} view(s) of the checkerboard: at least 3 are needed (10–20 across the image, at several tilts, give a good fit)",
            views.len()
        )));
    }
    let n = p.cols * p.rows;
    if let Some(i) = views.iter().position(|v| v.len() != n) {
        return Err(VisionError::Input(format!(
            "view {i} has {} corners, not the {n} of a {}×{} pattern",
            views[i].len(),
            p.cols,
            p.rows
        )));
    }
    let mut kept: Vec<usize> = (0..views.len()).collect();
    let mut per_view_px = vec![0.0; views.len()];
    let mut limit_px = drop_above_px.unwrap_or(f64::INFINITY);
    let mut round = 0;
    loop {
        let used: Vec<&Vec<[f64; 2]>> = kept.iter().map(|&i| &views[i]).collect();
        let (k, rms, errors) = fit_once(&used, p, width, height)?;
        for (&i, e) in kept.iter().zip(&errors) {
            per_view_px[i] = *e;
        }
        if drop_above_px.is_none() {
            limit_px = (OUTLIER_TIMES_MEDIAN * median(&errors)).max(OUTLIER_FLOOR_PX);
        }
        let within: Vec<usize> = kept
            .iter()
            .copied()
            .filter(|&i| per_view_px[i] <= limit_px)
            .collect();
        if within.len() == kept.len() || round == OUTLIER_ROUNDS {
            return Ok(IntrinsicsFit {
                intrinsics: k,
                rms_px: rms,
                dropped: (0..views.len()).filter(|i| !kept.contains(i)).collect(),
                per_view_px,
                drop_limit_px: limit_px,
                covered_px: covered_box(views),
                pattern: *p,
            });
        }
        if within.len() < 3 {
            return Err(VisionError::Unseen(format!(
                "only {} view(s) have an error below {limit_px:.3} px: capture more views, or give a higher drop_above_px",
                within.len()
            )));
        }
        kept = within;
        round += 1;
    }
}

/// The median of `values` (0 for none).
fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

/// One line of the comparison with other intrinsics: name, fitted, theirs, difference, per cent.
pub type Comparison = (&'static str, f64, f64, f64, f64);

/// The fit against other intrinsics (the camera's own, or the current ones), as the lab's
/// reports tabulate it.
pub fn compare(fit: &Intrinsics, other: &Intrinsics) -> Vec<Comparison> {
    let mut rows: Vec<(&'static str, f64, f64)> = vec![
        ("fx", fit.fx, other.fx),
        ("fy", fit.fy, other.fy),
        ("cx", fit.cx, other.cx),
        ("cy", fit.cy, other.cy),
    ];
    for (i, name) in ["k1", "k2", "p1", "p2", "k3"].iter().enumerate() {
        rows.push((name, fit.dist[i], other.dist[i]));
    }
    rows.into_iter()
        .map(|(n, a, b)| {
            let pct = if b.abs() > 1e-12 {
                100.0 * (a - b) / b
            } else {
                f64::NAN
            };
            (n, a, b, a - b, pct)
        })
        .collect()
}

/// The largest difference (px) between the displacements two lens models undo, over a grid of
/// the image: how well one reproduces the other's distortion.
pub fn distortion_difference_px(a: &Intrinsics, b: &Intrinsics) -> f64 {
    distortion_difference_in(a, b, [0.0, 0.0, a.width as f64, a.height as f64])
}

/// The pixel box `[u0, v0, u1, v1]` the views' corners cover: where a fit is measured rather
/// than extrapolated.
pub fn covered_box(views: &[Vec<[f64; 2]>]) -> [f64; 4] {
    let mut b = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    for c in views.iter().flatten() {
        b = [
            b[0].min(c[0]),
            b[1].min(c[1]),
            b[2].max(c[0]),
            b[3].max(c[1]),
        ];
    }
    b
}

/// As [`distortion_difference_px`], within the pixel box `[u0, v0, u1, v1]`.
pub fn distortion_difference_in(a: &Intrinsics, b: &Intrinsics, area: [f64; 4]) -> f64 {
    let mut worst = 0.0f64;
    for v in (0..=a.height).step_by(20) {
        for u in (0..=a.width).step_by(20) {
            let (uf, vf) = (u as f64, v as f64);
            if uf < area[0] || uf > area[2] || vf < area[1] || vf > area[3] {
                continue;
            }
            // The displacement each lens model undoes at this pixel: where the pixel lands
            // once undistorted, by each model's own pinhole (the principal point and focal
            // length enter only through the distortion's centre and scale).
            let undistorted = |k: &Intrinsics| {
                let r = k.ray(uf, vf);
                (k.fx * r.x + k.cx, k.fy * r.y + k.cy)
            };
            let (pa, pb) = (undistorted(a), undistorted(b));
            worst = worst.max(((pa.0 - pb.0).powi(2) + (pa.1 - pb.1).powi(2)).sqrt());
        }
    }
    worst
}

impl IntrinsicsFit {
    /// Saves as JSON, atomically, with where it came from (`"provenance"`).
    pub fn save(
        &self,
        path: &std::path::Path,
        stamp: &crate::provenance::Stamp,
    ) -> Result<(), VisionError> {
        let text = stamp
            .json_text(self)
            .map_err(|e| VisionError::File(e.to_string()))?;
        crate::fsutil::write_atomic(path, text.as_bytes())
            .map_err(|e| VisionError::File(format!("cannot save {}: {e}", path.display())))
    }

    /// Loads a saved fit; `Ok(None)` if there is none.
    pub fn load(path: &std::path::Path) -> Result<Option<IntrinsicsFit>, VisionError> {
        match std::fs::read_to_string(path) {
            Ok(t) => serde_json::from_str(&t).map(Some).map_err(|e| {
                VisionError::File(format!(
                    "{}: {e} (delete it and calibrate again)",
                    path.display()
                ))
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(VisionError::File(format!(
                "cannot read {}: {e}",
                path.display()
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 1280×720 lens with the L515's distortion (the stock workcell's camera, rounded).
    fn lens() -> Intrinsics {
        Intrinsics {
            width: 1280,
            height: 720,
            fx: 938.6,
            fy: 938.5,
            cx: 662.6,
            cy: 364.9,
            dist: [0.132089, -0.248230, 0.005286, 0.008272, 0.0],
        }
    }

    #[test]
    fn the_board_box_has_a_square_and_a_half_of_margin_and_stays_in_the_image() {
        // A 3 × 2 grid of 20 px squares from (100, 50).
        let grid: Vec<Point2f> = (0..2)
            .flat_map(|r| {
                (0..3).map(move |c| Point2f::new(100.0 + 20.0 * c as f32, 50.0 + 20.0 * r as f32))
            })
            .collect();
        let b = board_box(&grid, 3, 640, 480).unwrap();
        // Margin 1.5 × 20 + 10 = 40 px on each side.
        assert_eq!(
            (b.x, b.y, b.width, b.height),
            (60, 10, 40 + 40 + 40, 20 + 80)
        );
        let b = board_box(&grid, 3, 130, 80).unwrap();
        assert_eq!((b.x, b.y, b.x + b.width, b.y + b.height), (60, 10, 130, 80));
        let mut bad = grid.clone();
        bad[2].x = f32::NAN;
        assert_eq!(board_box(&bad, 3, 640, 480), None);
        assert_eq!(
            board_box(&grid, 3, 50, 40),
            None,
            "nothing left inside a small image"
        );
    }

    #[test]
    fn the_same_distortion_differs_by_nothing_and_another_by_pixels() {
        let a = lens();
        assert!(distortion_difference_px(&a, &a) < 1e-6);
        assert!(distortion_difference_px(&a, &a.pinhole()) > 3.0);
        let c = compare(&a, &a.pinhole());
        assert_eq!(c[0].0, "fx");
        assert!(c[4].4.is_nan(), "per cent of a zero is undefined");
    }

    #[test]
    fn too_few_views_say_how_many_are_needed() {
        let p = Pattern {
            cols: 9,
            rows: 6,
            square: 25.0,
        };
        let e = calibrate(&[vec![[0.0, 0.0]; 54]], &p, 1280, 720, None).unwrap_err();
        assert!(matches!(e, VisionError::Unseen(_)), "{e:?}");
        assert!(e.to_string().contains("at least 3"), "{e}");
    }

    /// Views of the 9 × 6 board of 25 mm squares through `k`: tilted ±0.4 rad about x and
    /// y, at three places across the image, 600 mm away; every corner exact.
    fn exact_views(k: &Intrinsics, p: &Pattern) -> Vec<Vec<[f64; 2]>> {
        use nalgebra::{Rotation3, Vector3};
        let mut views = Vec::new();
        for (ax, ay) in [(0.4, 0.0), (-0.4, 0.0), (0.0, 0.4), (0.0, -0.4), (0.3, 0.3)] {
            for shift in [-150.0, 0.0, 150.0] {
                let r = Rotation3::from_euler_angles(ax, ay, 0.2);
                let centre = Vector3::new(
                    (p.cols - 1) as f64 * p.square / 2.0,
                    (p.rows - 1) as f64 * p.square / 2.0,
                    0.0,
                );
                let view = object_points(p)
                    .iter()
                    .map(|q| {
                        let local = Vector3::new(q.x as f64, q.y as f64, 0.0) - centre;
                        let c = r * local + Vector3::new(shift, shift / 3.0, 600.0);
                        let (u, v) = k.pixel(c.x / c.z, c.y / c.z);
                        [u, v]
                    })
                    .collect();
                views.push(view);
            }
        }
        views
    }

    #[test]
    fn a_view_pulled_off_is_left_out_by_the_median_rule_and_kept_under_a_high_limit() {
        let k = lens();
        let p = Pattern {
            cols: 9,
            rows: 6,
            square: 25.0,
        };
        let mut views = exact_views(&k, &p);
        // Corners of view 4 pulled by up to 1.5 px (a finger over part of the board), and a
        // little noise on every view so that the median is not zero.
        for (i, v) in views.iter_mut().enumerate() {
            for (j, c) in v.iter_mut().enumerate() {
                let wobble = 0.03 * (((i * 54 + j) * 7919 % 13) as f64 - 6.0) / 6.0;
                c[0] += wobble;
                c[1] -= wobble;
                if i == 4 && j % 9 < 3 {
                    c[0] += 1.5;
                }
            }
        }
        let fit = calibrate(&views, &p, k.width, k.height, None).unwrap();
        assert_eq!(fit.dropped, vec![4]);
        assert!(fit.per_view_px[4] > fit.drop_limit_px, "{fit:?}");
        assert!(fit.drop_limit_px >= OUTLIER_FLOOR_PX);
        let kept = calibrate(&views, &p, k.width, k.height, Some(5.0)).unwrap();
        assert!(kept.dropped.is_empty());
        assert_eq!(kept.drop_limit_px, 5.0);
        // Leaving it out brings the fit closer to the lens.
        let off = |f: &IntrinsicsFit| {
            let i = f.intrinsics;
            (i.fx - k.fx).abs() + (i.fy - k.fy).abs() + (i.cx - k.cx).abs() + (i.cy - k.cy).abs()
        };
        assert!(off(&fit) < off(&kept), "{} vs {}", off(&fit), off(&kept));
        assert!(off(&fit) < 1.0, "{}", off(&fit));
        // The exact views alone: nothing is an outlier for being a little off.
        let clean = calibrate(&exact_views(&k, &p), &p, k.width, k.height, None).unwrap();
        assert!(clean.dropped.is_empty(), "{:?}", clean.per_view_px);
        assert!(
            (clean.intrinsics.fx - k.fx).abs() < 1e-3,
            "{}",
            clean.intrinsics.fx
        );
    }
}

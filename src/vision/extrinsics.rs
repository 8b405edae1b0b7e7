//! Camera extrinsics from the board's AprilTags with OpenCV's `solvePnP`.
//!
//! All 16 corners (4 per tag) lie on the board plane z = 0, so the solve starts with
//! `SOLVEPNP_IPPE`, the method made for planar targets (closed form, no initial guess, and it
//! picks the better of the two planar-pose ambiguities), then `solvePnPRefineLM` minimises the
//! reprojection error over all corners. A tag whose corners reproject far worse than the
//! others' is dropped as an outlier and the pose solved again.
//!
//! Before the solve, each tag's corner order is checked against the config: a tag printed or
//! taped turned by a quarter turn still decodes, but its corners come in a rotated order, and
//! solving with them gives a plausible-looking but wrong camera (20 px, 15 mm off). The tags'
//! centres do not depend on the turn, so an affine map board → image fitted on the centres
//! predicts where each tag's corners should be; the cyclic order that matches best is the
//! tag's real turn. The tag is used at that turn and the turn reported.

use super::error::VisionError;
use crate::camera::model::{CameraPose, Intrinsics, on_plane, project};
use crate::config::workcell::Workcell;
use crate::kin::Frame;
use crate::vision::tags::TagDetection;
use nalgebra::{Matrix3, Vector3};
use opencv::core::{Mat, Point2d, Point3d, Vector};
use opencv::prelude::*;

/// A board corner the calibration used: where it is on the board (mm) and was seen (px).
pub type BoardCorner = ([f64; 3], [f64; 2]);

/// A calibration.
#[derive(Clone, Debug, PartialEq)]
pub struct Extrinsics {
    /// The camera's pose (world → camera, inverse kept).
    pub pose: CameraPose,
    /// Tags used.
    pub tags: Vec<u32>,
    /// RMS reprojection error per tag (px).
    pub per_tag_px: Vec<(u32, f64)>,
    /// RMS reprojection error over every corner used (px).
    pub rms_px: f64,
    /// Tags dropped, and why.
    pub rejected: Vec<(u32, String)>,
    /// Tags whose print is turned against the config, used at their detected turn.
    pub turned: Vec<TurnedTag>,
    /// The corners the solve used: where each is on the board (mm) and was seen (px). The
    /// volume calibration fits the camera again with them and the arm's views.
    pub corners: Vec<BoardCorner>,
    /// Tags that lie turned by a few degrees against the config (id, angle counter-clockwise
    /// seen from above, rad), used as they lie.
    crooked: Vec<(u32, f64)>,
    /// Tags used though partly hidden (id, bits not read): found where the others put them
    /// ([`crate::vision::tag_edges`]).
    partly_hidden: Vec<(u32, u32)>,
}

/// A tag whose detected corner order is turned by quarter turns against the config.
#[derive(Clone, Debug, PartialEq)]
pub struct TurnedTag {
    /// Tag id.
    pub id: u32,
    /// Quarter turns counter-clockwise seen from above (1, 2 or 3).
    pub quarter_turns: u8,
    /// The yaw the config should say for the tag as it lies (rad, in (−π, π]).
    pub actual_yaw: f64,
}

impl TurnedTag {
    /// What to tell the user: which tag, by how much, and what to change.
    pub fn message(&self) -> String {
        let how = match self.quarter_turns {
            1 => "90° counter-clockwise",
            2 => "180°",
            _ => "90° clockwise",
        };
        format!(
            "tag {} is rotated {how} (seen from above) relative to the workcell config (config/workcell.toml); used as it lies — set its yaw to {:.4} rad in the tag's [id, x, y, yaw] entry or turn the print",
            self.id, self.actual_yaw
        )
    }
}

/// The final calibration fails above this RMS reprojection error (px): the lab's cameras reach
/// well under 1 px; over 2 px the tags, the intrinsics or the config disagree.
pub const MAX_RMS_PX: f64 = 2.0;

/// A tag whose RMS error is above this (px) and five times the median is an outlier.
const OUTLIER_PX: f64 = 2.0;

/// A tag that reprojects worse than this (px) and [`DISAGREE_TIMES`] the others' median
/// disagrees with them: a print taped a few degrees crooked or shifted a millimetre or two,
/// which the outlier rule above lets through and which moves the camera by millimetres. Clean
/// prints reproject within 0.1–0.3 px here.
const DISAGREE_PX: f64 = 0.5;
const DISAGREE_TIMES: f64 = 3.0;

/// A tag whose corners, seen on the board through the solved camera, lie turned by more than
/// this (rad, 1.5°) about their centre from the config's is taken as it lies (a print taped
/// crooked). Clean prints measure within 0.3° here; each degree of a 25 mm tag left
/// uncorrected moves the camera by about half a millimetre.
const CROOKED_RAD: f64 = 0.026;

/// Rounds of measuring the crooked tags' angles and solving again (each round's correction is
/// a tenth of the one before).
const CROOKED_ROUNDS: usize = 3;

fn solve(
    k: &Intrinsics,
    world: &[Vector3<f64>],
    pixels: &[[f64; 2]],
) -> Result<Frame, VisionError> {
    let obj: Vector<Point3d> = world.iter().map(|p| Point3d::new(p.x, p.y, p.z)).collect();
    let img: Vector<Point2d> = pixels.iter().map(|p| Point2d::new(p[0], p[1])).collect();
    let kmat = Mat::from_slice_2d(&[[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])?;
    // The lens distortion goes to OpenCV with the corners as they were seen.
    let dist = Mat::from_slice(&k.dist)?;
    let mut rvec = Mat::default();
    let mut tvec = Mat::default();
    let ok = opencv::calib3d::solve_pnp(
        &obj,
        &img,
        &kmat,
        &dist,
        &mut rvec,
        &mut tvec,
        false,
        opencv::calib3d::SOLVEPNP_IPPE,
    )?;
    if !ok {
        return Err(VisionError::Unseen("solvePnP found no pose".into()));
    }
    opencv::calib3d::solve_pnp_refine_lm_def(&obj, &img, &kmat, &dist, &mut rvec, &mut tvec)?;
    let mut rmat = Mat::default();
    opencv::calib3d::rodrigues_def(&rvec, &mut rmat)?;
    let mut r = Matrix3::zeros();
    for i in 0..3 {
        for j in 0..3 {
            r[(i, j)] = *rmat.at_2d::<f64>(i as i32, j as i32)?;
        }
    }
    let t = Vector3::new(
        *tvec.at::<f64>(0)?,
        *tvec.at::<f64>(1)?,
        *tvec.at::<f64>(2)?,
    );
    Ok(Frame::new(r, t))
}

/// The camera's pose from board points (mm) and where they were seen (px): the planar solve
/// and its refinement, as the calibration does (for predicting where a tag should be).
pub(crate) fn pose_from(
    k: &Intrinsics,
    world: &[Vector3<f64>],
    pixels: &[[f64; 2]],
) -> Result<CameraPose, VisionError> {
    Ok(CameraPose::from_world_to_camera(solve(k, world, pixels)?))
}

type TagCorners = (u32, [Vector3<f64>; 4], [[f64; 2]; 4]);

/// A tag's four corners on the board (mm) and in the image (px), in the detector's order.
type CornerPair = ([Vector3<f64>; 4], [[f64; 2]; 4]);

/// RMS reprojection error (px) of board points `world` seen at `px` under a pose (a point
/// behind the camera counts as a million pixels off); one tag's corners, or several tags'.
pub(crate) fn rms_px(
    k: &Intrinsics,
    pose: &CameraPose,
    world: &[Vector3<f64>],
    px: &[[f64; 2]],
) -> f64 {
    let se: f64 = world
        .iter()
        .zip(px)
        .map(|(p, q)| match project(k, pose, p) {
            Some((u, v, _)) => (u - q[0]).powi(2) + (v - q[1]).powi(2),
            None => 1e12,
        })
        .sum();
    (se / world.len().max(1) as f64).sqrt()
}

/// Solves with a set of tags; the pose and each tag's RMS error.
fn solve_set(
    k: &Intrinsics,
    set: &[TagCorners],
) -> Result<(CameraPose, Vec<(u32, f64)>), VisionError> {
    let world: Vec<Vector3<f64>> = set.iter().flat_map(|u| u.1).collect();
    let pixels: Vec<[f64; 2]> = set.iter().flat_map(|u| u.2).collect();
    let pose = CameraPose::from_world_to_camera(solve(k, &world, &pixels)?);
    let errs = set
        .iter()
        .map(|(id, wc, px)| (*id, rms_px(k, &pose, wc, px)))
        .collect();
    Ok((pose, errs))
}

/// An affine map board (x, y) → image (u, v), least squares over point pairs; `None` when the
/// points do not span the plane (fewer than 3, or collinear).
fn fit_affine(pairs: &[([f64; 2], [f64; 2])]) -> Option<nalgebra::Matrix2x3<f64>> {
    if pairs.len() < 3 {
        return None;
    }
    let mut a = Matrix3::<f64>::zeros();
    let mut bu = Vector3::<f64>::zeros();
    let mut bv = Vector3::<f64>::zeros();
    for (w, px) in pairs {
        let f = Vector3::new(w[0], w[1], 1.0);
        a += f * f.transpose();
        bu += f * px[0];
        bv += f * px[1];
    }
    // Collinear centres make the normal matrix (nearly) singular: the turn cannot be judged.
    let scale = a[(0, 0)].max(a[(1, 1)]).max(1.0);
    if a.determinant().abs() < 1e-9 * scale * scale * a[(2, 2)] {
        return None;
    }
    let lu = a.lu();
    let cu = lu.solve(&bu)?;
    let cv = lu.solve(&bv)?;
    Some(nalgebra::Matrix2x3::new(
        cu[0], cu[1], cu[2], cv[0], cv[1], cv[2],
    ))
}

/// For each tag (config corners, detected corners): the quarter turns `k` (counter-clockwise
/// seen from above) such that detected corner `i` lies at config corner `(i + k) mod 4`.
/// The corners' offsets from the tag's own detected centre are compared with the config's
/// offsets mapped by the linear part of the centre affine, so perspective over the board
/// (which bends the affine by a few per cent) cannot be mistaken for a turn (which moves a
/// corner by the tag's whole width). `None` when the centres cannot fix the map.
fn quarter_turns(tags: &[CornerPair]) -> Option<Vec<u8>> {
    let centre = |c: &[Vector3<f64>; 4]| {
        let s = c.iter().fold(Vector3::zeros(), |a, p| a + p) / 4.0;
        [s.x, s.y]
    };
    let px_centre = |c: &[[f64; 2]; 4]| {
        [
            c.iter().map(|p| p[0]).sum::<f64>() / 4.0,
            c.iter().map(|p| p[1]).sum::<f64>() / 4.0,
        ]
    };
    let pairs: Vec<([f64; 2], [f64; 2])> = tags
        .iter()
        .map(|(w, px)| (centre(w), px_centre(px)))
        .collect();
    let m = fit_affine(&pairs)?;
    Some(
        tags.iter()
            .map(|(w, px)| {
                let (wc, pc) = (centre(w), px_centre(px));
                let cost = |k: usize| -> f64 {
                    (0..4)
                        .map(|i| {
                            let q = &w[(i + k) % 4];
                            let (dx, dy) = (q.x - wc[0], q.y - wc[1]);
                            let pu = m[(0, 0)] * dx + m[(0, 1)] * dy;
                            let pv = m[(1, 0)] * dx + m[(1, 1)] * dy;
                            (px[i][0] - pc[0] - pu).powi(2) + (px[i][1] - pc[1] - pv).powi(2)
                        })
                        .sum()
                };
                (0..4)
                    .map(|k| (k, cost(k)))
                    .fold((0, f64::MAX), |a, b| if b.1 < a.1 { b } else { a })
                    .0 as u8
            })
            .collect(),
    )
}

/// `yaw` turned by `k` quarter turns counter-clockwise, in (−π, π].
fn turned_yaw(yaw: f64, k: u8) -> f64 {
    let mut a = yaw + f64::from(k) * std::f64::consts::FRAC_PI_2;
    while a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    }
    while a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

/// Calibrates from detections: at least 3 of the configured tags; unknown ids are ignored.
/// The message of a failure says what to do.
pub fn from_tags(
    w: &Workcell,
    k: &Intrinsics,
    detections: &[TagDetection],
) -> Result<Extrinsics, VisionError> {
    let mut used: Vec<TagCorners> = detections
        .iter()
        .filter_map(|d| {
            w.tags
                .iter()
                .find(|t| t.id == d.id)
                .map(|t| (d.id, t.corners(), d.corners))
        })
        .collect();
    let turned = turn_tags(w, &mut used);
    let mut rejected = Vec::new();
    loop {
        if used.len() < 3 {
            let seen: Vec<u32> = detections.iter().map(|d| d.id).collect();
            return Err(VisionError::Unseen(format!(
                "calibration needs at least 3 of the board's tags {:?}; the camera sees {seen:?} (check lighting, focus, that the tags are in view, and that no block or the arm stands within a centimetre of a tag)",
                w.tags.iter().map(|t| t.id).collect::<Vec<_>>()
            )));
        }
        // Each round starts from the config's corners: a tag straightened in a round that
        // another tag biased is measured afresh once that tag is gone.
        let mut solved = used.clone();
        let (pose, per_tag) = solve_set(k, &solved)?;
        let (pose, per_tag, crooked) = straighten(k, &mut solved, pose, per_tag)?;
        let worst = per_tag
            .iter()
            .cloned()
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        // A tag far off the others first; else one that disagrees with them by less.
        let far = if worst.1 > OUTLIER_PX && used.len() > 3 {
            outlier(k, &solved)?
        } else {
            None
        };
        let odd = match far {
            Some(o) => Some(o),
            None => disagreeing(k, &solved, &pose, &per_tag)?,
        };
        if let Some((i, why)) = odd {
            rejected.push((used[i].0, why));
            used.remove(i);
            continue;
        }
        let rms = plausible(&pose, &per_tag)?;
        return Ok(Extrinsics {
            pose,
            tags: used.iter().map(|u| u.0).collect(),
            per_tag_px: per_tag,
            rms_px: rms,
            rejected,
            turned,
            crooked,
            partly_hidden: detections
                .iter()
                .filter(|d| d.hidden > 0 && used.iter().any(|u| u.0 == d.id))
                .map(|d| (d.id, d.hidden))
                .collect(),
            corners: solved
                .iter()
                .flat_map(|u| u.1.iter().zip(u.2).map(|(w, p)| ([w.x, w.y, w.z], p)))
                .collect(),
        });
    }
}

/// Tags printed turned by quarter turns (seen so against the others) get their configured
/// corners turned to match; the tags so turned, with the yaw they really have.
fn turn_tags(w: &Workcell, used: &mut [TagCorners]) -> Vec<TurnedTag> {
    let mut turned = Vec::new();
    let pairs: Vec<_> = used.iter().map(|u| (u.1, u.2)).collect();
    let Some(turns) = quarter_turns(&pairs) else {
        return turned;
    };
    for (u, k) in used.iter_mut().zip(turns) {
        if k == 0 {
            continue;
        }
        let cfg = u.1;
        u.1 = std::array::from_fn(|i| cfg[(i + usize::from(k)) % 4]);
        let yaw = w.tags.iter().find(|t| t.id == u.0).map_or(0.0, |t| t.yaw);
        turned.push(TurnedTag {
            id: u.0,
            quarter_turns: k,
            actual_yaw: turned_yaw(yaw, k),
        });
    }
    turned
}

/// Every tag of `used` but the `i`-th.
fn all_but(used: &[TagCorners], i: usize) -> Vec<TagCorners> {
    used.iter()
        .enumerate()
        .filter(|(j, _)| *j != i)
        .map(|(_, u)| *u)
        .collect()
}

/// The outlier among `used` (more than 3 tags), if one is: each tag left out in turn, the one
/// the others predict worst, with the others then agreeing among themselves; its index and why.
fn outlier(k: &Intrinsics, used: &[TagCorners]) -> Result<Option<(usize, String)>, VisionError> {
    let mut best: Option<(usize, f64, f64)> = None;
    for i in 0..used.len() {
        let (p, errs) = solve_set(k, &all_but(used, i))?;
        let rms_rest = (errs.iter().map(|e| e.1 * e.1).sum::<f64>() / errs.len() as f64).sqrt();
        let predicted = rms_px(k, &p, &used[i].1, &used[i].2);
        if best.is_none_or(|b| rms_rest < b.1) {
            best = Some((i, rms_rest, predicted));
        }
    }
    Ok(best
        .filter(|&(_, rms_rest, predicted)| predicted > OUTLIER_PX.max(10.0 * rms_rest))
        .map(|(i, rms_rest, predicted)| {
            (
                i,
                format!("{predicted:.1} px from where the other tags put it (they agree to {rms_rest:.2} px): moved, or its position in the config is wrong"),
            )
        }))
}

/// The mean of points (mm).
fn centroid(points: &[[f64; 2]]) -> [f64; 2] {
    let n = points.len().max(1) as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(x, y), p| (x + p[0], y + p[1]));
    [sx / n, sy / n]
}

/// The angle (rad, counter-clockwise seen from above) by which a tag's detected corners, put
/// on the board through `pose`, are turned about their own centre from its config corners.
fn seen_turn(k: &Intrinsics, pose: &CameraPose, tag: &TagCorners) -> Option<f64> {
    let seen: Vec<[f64; 2]> = tag
        .2
        .iter()
        .map(|p| on_plane(k, pose, p[0], p[1], 0.0))
        .collect::<Option<_>>()?;
    let config: [[f64; 2]; 4] = tag.1.map(|c| [c.x, c.y]);
    let sc = centroid(&seen);
    let cc = centroid(&config);
    // The 2-D Procrustes angle: atan2 of the summed cross and dot products.
    let (mut cross, mut dot) = (0.0, 0.0);
    for (c, s) in config.iter().zip(&seen) {
        let (ax, ay) = (c[0] - cc[0], c[1] - cc[1]);
        let (bx, by) = (s[0] - sc[0], s[1] - sc[1]);
        cross += ax * by - ay * bx;
        dot += ax * bx + ay * by;
    }
    Some(cross.atan2(dot))
}

/// A solve after [`straighten`]: the pose, each tag's RMS error (px) and the tags turned (id,
/// angle in rad).
type Straightened = (CameraPose, Vec<(u32, f64)>, Vec<(u32, f64)>);

/// Tags taped a few degrees crooked, used as they lie: each tag's turn is measured through the
/// solved camera, the config corners of those turned past [`CROOKED_RAD`] are turned to match
/// about the tag's centre (which a turn does not move), and the camera solved again. The new
/// pose, its per-tag errors and the tags so turned (id, angle).
fn straighten(
    k: &Intrinsics,
    used: &mut [TagCorners],
    mut pose: CameraPose,
    mut per_tag: Vec<(u32, f64)>,
) -> Result<Straightened, VisionError> {
    let mut turned: Vec<(u32, f64)> = Vec::new();
    for _ in 0..CROOKED_ROUNDS {
        let mut changed = false;
        for tag in used.iter_mut() {
            let Some(a) = seen_turn(k, &pose, tag) else {
                continue;
            };
            let known = turned.iter().position(|t| t.0 == tag.0);
            if known.is_none() && a.abs() < CROOKED_RAD {
                continue;
            }
            let centre = tag.1.iter().fold(Vector3::zeros(), |s, c| s + c) / 4.0;
            let (sn, cs) = a.sin_cos();
            for c in tag.1.iter_mut() {
                let (dx, dy) = (c.x - centre.x, c.y - centre.y);
                *c = Vector3::new(
                    centre.x + cs * dx - sn * dy,
                    centre.y + sn * dx + cs * dy,
                    c.z,
                );
            }
            match known {
                Some(i) => turned[i].1 += a,
                None => turned.push((tag.0, a)),
            }
            changed = true;
        }
        if !changed {
            break;
        }
        (pose, per_tag) = solve_set(k, used)?;
    }
    Ok((pose, per_tag, turned))
}

/// The tag that disagrees with the others (at least three others, which then still fix the
/// camera), if one does: its index, and why, with where the camera is with it and without it.
fn disagreeing(
    k: &Intrinsics,
    used: &[TagCorners],
    pose: &CameraPose,
    per_tag: &[(u32, f64)],
) -> Result<Option<(usize, String)>, VisionError> {
    if used.len() < 4 || per_tag.len() != used.len() {
        return Ok(None);
    }
    let Some((i, &(_, worst))) = per_tag
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1))
    else {
        return Ok(None);
    };
    let mut others: Vec<f64> = per_tag
        .iter()
        .enumerate()
        .filter(|(j, _)| *j != i)
        .map(|(_, e)| e.1)
        .collect();
    others.sort_by(f64::total_cmp);
    let median = others[others.len() / 2];
    if worst <= DISAGREE_PX.max(DISAGREE_TIMES * median) {
        return Ok(None);
    }
    let (without, _) = solve_set(k, &all_but(used, i))?;
    let shift = (pose.position() - without.position()).norm();
    Ok(Some((
        i,
        format!(
            "it reprojects {worst:.2} px where the other tags agree to {median:.2} px: its print is not where or as the config says (check its place and its printed size against config/workcell.toml); left out, the camera is {shift:.1} mm from where it would be with it"
        ),
    )))
}

/// The solution's rms reprojection (px) when it is a camera above the board looking down
/// (the lab's hangs about a metre up) whose tags reproject within [`MAX_RMS_PX`]; else why not.
fn plausible(pose: &CameraPose, per_tag: &[(u32, f64)]) -> Result<f64, VisionError> {
    let rms = (per_tag.iter().map(|e| e.1 * e.1).sum::<f64>() / per_tag.len() as f64).sqrt();
    let height = pose.position().z;
    if !(200.0..=3000.0).contains(&height) || pose.axis().z > -0.3 {
        return Err(VisionError::Fit(format!(
            "the solved camera is at height {height:.0} mm looking along {:?}: not above the board looking down; check the tag positions in config/workcell.toml",
            pose.axis().as_slice()
        )));
    }
    if rms > MAX_RMS_PX {
        let each: Vec<String> = per_tag
            .iter()
            .map(|(id, e)| format!("tag {id} {e:.1} px"))
            .collect();
        return Err(VisionError::Fit(format!(
            "the tags reproject {rms:.1} px rms ({}), over the {MAX_RMS_PX} px a good calibration reaches: the camera intrinsics (calib.intrinsics or the camera's own) or the tag positions and sizes in config/workcell.toml do not match the camera; measure the tags again or recalibrate the intrinsics",
            each.join(", ")
        )));
    }
    Ok(rms)
}

/// Whether `m` is a rigid transform: a rotation (orthonormal, determinant +1, to 1e-6), a finite
/// translation within 100 m, and a last row of 0 0 0 1.
fn rigid(m: &nalgebra::Matrix4<f64>) -> Result<(), VisionError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(VisionError::Input("it holds a non-number".into()));
    }
    let last = m.row(3);
    if (last[0], last[1], last[2], last[3]) != (0.0, 0.0, 0.0, 1.0) {
        return Err(VisionError::Input(format!(
            "its last row is {last:?}, not 0 0 0 1"
        )));
    }
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    let off = (r.transpose() * r - nalgebra::Matrix3::identity())
        .abs()
        .max();
    let det = r.determinant();
    if off > 1e-6 || (det - 1.0).abs() > 1e-6 {
        return Err(VisionError::Input(format!(
            "its rotation is not one: RᵀR is {off:.2e} from the identity, det R = {det:.6}"
        )));
    }
    let t = m.fixed_view::<3, 1>(0, 3).norm();
    if t > 100_000.0 {
        return Err(VisionError::Input(format!(
            "its translation is {t:.0} mm long"
        )));
    }
    Ok(())
}

/// What `calibration.json` holds.
#[derive(serde::Serialize, serde::Deserialize)]
struct Saved {
    world_to_camera: [[f64; 4]; 4],
    tags: Vec<u32>,
    per_tag_px: Vec<(u32, f64)>,
    rms_px: f64,
    #[serde(default)]
    corners: Vec<BoardCorner>,
}

impl Extrinsics {
    /// Whether this calibration rests on every tag of `w`'s board where the workcell puts it
    /// (none unseen, left out or lying crooked; a partly hidden tag whose corners showed is
    /// whole).
    pub fn is_whole(&self, w: &Workcell) -> bool {
        self.crooked.is_empty()
            && self.rejected.is_empty()
            && w.tags.iter().all(|t| self.tags.contains(&t.id))
    }

    /// What a person should hear about this calibration: each of the board's tags it does not
    /// rest on (not seen, or left out and why), and what a calibration from fewer than all of
    /// them means. Empty when every tag of `w`'s board was used.
    pub fn warnings(&self, w: &Workcell) -> Vec<String> {
        let mut out: Vec<String> = self
            .crooked
            .iter()
            .map(|(id, a)| {
                let yaw = w.tags.iter().find(|t| t.id == *id).map_or(0.0, |t| t.yaw);
                format!(
                    "tag {id} lies turned {:.1}° {} from its config: used as it lies (re-tape it square, or set its yaw to {:.3} rad in config/workcell.toml)",
                    a.abs().to_degrees(),
                    if *a > 0.0 { "counter-clockwise" } else { "clockwise" },
                    yaw + a
                )
            })
            .collect();
        out.extend(self.partly_hidden.iter().map(|(id, bits)| {
            format!(
                "tag {id} is partly hidden ({bits} of its bits under something standing beside it): used, found where the other tags put it and read from the bits that show; move what stands beside it for the surest calibration"
            )
        }));
        let board: Vec<u32> = w.tags.iter().map(|t| t.id).collect();
        let unseen: Vec<u32> = board
            .iter()
            .copied()
            .filter(|id| !self.tags.contains(id) && !self.rejected.iter().any(|r| r.0 == *id))
            .collect();
        if !unseen.is_empty() {
            out.push(format!(
                "tag{} {unseen:?} not seen (a block or the arm beside a tag covers it; keep them a centimetre clear of the tags and calibrate again)",
                if unseen.len() == 1 { "" } else { "s" }
            ));
        }
        for (id, why) in &self.rejected {
            out.push(format!("tag {id} left out: {why}"));
        }
        if self.tags.len() < board.len() {
            out.push(format!(
                "calibrated from {} of the board's {} tags {:?}: the camera rests on fewer corners and can be millimetres off",
                self.tags.len(),
                board.len(),
                self.tags
            ));
        }
        out
    }

    /// Saves the calibration as JSON, atomically, with where it came from (`"provenance"`).
    pub fn save(
        &self,
        path: &std::path::Path,
        stamp: &crate::provenance::Stamp,
    ) -> Result<(), VisionError> {
        let s = Saved {
            world_to_camera: self.pose.world_to_camera().to_rows(),
            tags: self.tags.clone(),
            per_tag_px: self.per_tag_px.clone(),
            rms_px: self.rms_px,
            corners: self.corners.clone(),
        };
        let text = stamp
            .json_text(&s)
            .map_err(|e| VisionError::File(e.to_string()))?;
        crate::fsutil::write_atomic(path, text.as_bytes())
            .map_err(|e| VisionError::File(format!("cannot save {}: {e}", path.display())))
    }

    /// Loads a saved calibration; `Ok(None)` if there is none yet.
    pub fn load(path: &std::path::Path) -> Result<Option<Extrinsics>, VisionError> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(VisionError::File(format!("{}: {e}", path.display()))),
        };
        let s: Saved = serde_json::from_str(&text)
            .map_err(|e| VisionError::File(format!("{}: {e}", path.display())))?;
        let m = nalgebra::Matrix4::from_fn(|i, j| s.world_to_camera[i][j]);
        rigid(&m).map_err(|why| {
            VisionError::File(format!(
                "{}: world_to_camera is not a camera pose ({why}): calibrate the camera again (scripts/tasks/calibrate.lua) or delete the file",
                path.display()
            ))
        })?;
        if !(s.rms_px.is_finite() && s.rms_px >= 0.0) {
            return Err(VisionError::File(format!(
                "{}: rms_px = {}: a reprojection error in px, 0 or more",
                path.display(),
                s.rms_px
            )));
        }
        Ok(Some(Extrinsics {
            pose: CameraPose::from_world_to_camera(Frame::from_matrix4(&m)),
            tags: s.tags,
            per_tag_px: s.per_tag_px,
            rms_px: s.rms_px,
            rejected: Vec::new(),
            turned: Vec::new(),
            corners: s.corners,
            crooked: Vec::new(),
            partly_hidden: Vec::new(),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::workcell::load_workcell;

    #[test]
    fn a_calibration_of_zeros_or_a_stretched_matrix_is_refused_at_load() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("calibration.json");
        let zeros = r#"{"world_to_camera": [[0,0,0,0],[0,0,0,0],[0,0,0,0],[0,0,0,0]], "tags": [], "per_tag_px": [], "rms_px": 0.0}"#;
        std::fs::write(&path, zeros).unwrap();
        let e = Extrinsics::load(&path)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.contains("calibration.json") && e.contains("world_to_camera"),
            "{e}"
        );
        let stretched = r#"{"world_to_camera": [[2,0,0,0],[0,1,0,0],[0,0,1,1000],[0,0,0,1]], "tags": [], "per_tag_px": [], "rms_px": 0.3}"#;
        std::fs::write(&path, stretched).unwrap();
        let e = Extrinsics::load(&path)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("rotation"), "{e}");
        let fine = r#"{"world_to_camera": [[1,0,0,0],[0,-1,0,0],[0,0,-1,1000],[0,0,0,1]], "tags": [1], "per_tag_px": [], "rms_px": 0.3}"#;
        std::fs::write(&path, fine).unwrap();
        assert!(Extrinsics::load(&path).unwrap().is_some());
    }

    /// Exact detections of the stock tags as the stock camera sees them, with tag `i` printed
    /// turned by `turns[i]` quarter turns counter-clockwise.
    fn detections(w: &Workcell, pose: &CameraPose, turns: &[u8]) -> Vec<TagDetection> {
        w.tags
            .iter()
            .zip(turns)
            .map(|(t, k)| {
                let mut real = *t;
                real.yaw = turned_yaw(t.yaw, *k);
                let corners = real.corners().map(|p| {
                    let (u, v, _) = project(&w.intrinsics, pose, &p).unwrap();
                    [u, v]
                });
                let (u, v, _) = project(
                    &w.intrinsics,
                    pose,
                    &Vector3::new(t.centre[0], t.centre[1], 0.0),
                )
                .unwrap();
                TagDetection {
                    id: t.id,
                    centre: [u, v],
                    corners,
                    margin: 100.0,
                    hamming: 0,
                    hidden: 0,
                }
            })
            .collect()
    }

    #[test]
    fn every_quarter_turn_of_every_tag_is_found_and_the_camera_is_exact() {
        let w = load_workcell("workcell").unwrap();
        for turns in [
            [0, 0, 0, 0],
            [1, 0, 0, 0],
            [0, 2, 0, 0],
            [0, 0, 3, 0],
            [1, 2, 3, 1],
            [2, 2, 2, 2],
        ] {
            let found = detections(&w, &w.camera, &turns);
            let cal = from_tags(&w, &w.intrinsics, &found).unwrap();
            let dp = (cal.pose.position() - w.camera.position()).norm();
            assert!(dp < 1e-6, "{turns:?}: camera {dp} mm off");
            assert!(cal.rms_px < 1e-6, "{turns:?}: {} px", cal.rms_px);
            let got: Vec<(u32, u8)> = cal.turned.iter().map(|t| (t.id, t.quarter_turns)).collect();
            let want: Vec<(u32, u8)> = w
                .tags
                .iter()
                .zip(turns)
                .filter(|(_, k)| *k != 0)
                .map(|(t, k)| (t.id, k))
                .collect();
            assert_eq!(got, want, "{turns:?}");
            for t in &cal.turned {
                let cfg = w.tags.iter().find(|c| c.id == t.id).unwrap();
                let back = turned_yaw(t.actual_yaw, 4 - t.quarter_turns);
                assert!((back - cfg.yaw).abs() < 1e-12, "{t:?}");
            }
        }
    }

    #[test]
    fn a_tilted_camera_does_not_fake_a_turn() {
        let w = load_workcell("workcell").unwrap();
        // 25° of tilt about the camera's x axis: strong perspective over the board.
        let tilt = Frame::new(
            *nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 25f64.to_radians()).matrix(),
            Vector3::zeros(),
        );
        let pose = CameraPose::from_world_to_camera(tilt.mul(w.camera.world_to_camera()));
        let found = detections(&w, &pose, &[0, 3, 0, 0]);
        let turns = quarter_turns(
            &found
                .iter()
                .map(|d| {
                    (
                        w.tags.iter().find(|t| t.id == d.id).unwrap().corners(),
                        d.corners,
                    )
                })
                .collect::<Vec<_>>(),
        )
        .unwrap();
        assert_eq!(turns, vec![0, 3, 0, 0]);
    }

    #[test]
    fn the_message_names_the_tag_the_turn_and_the_fix() {
        let t = TurnedTag {
            id: 3,
            quarter_turns: 3,
            actual_yaw: -std::f64::consts::FRAC_PI_2,
        };
        let m = t.message();
        assert!(m.contains("tag 3 is rotated 90° clockwise"), "{m}");
        assert!(
            m.contains("config/workcell.toml") && m.contains("-1.5708"),
            "{m}"
        );
    }

    #[test]
    fn collinear_centres_cannot_judge_a_turn() {
        let c = [Vector3::zeros(); 4];
        let tags: Vec<_> = (0..3)
            .map(|i| {
                let x = f64::from(i) * 100.0;
                (c.map(|p| p + Vector3::new(x, 0.0, 0.0)), [[x, 0.0]; 4])
            })
            .collect();
        assert_eq!(quarter_turns(&tags), None);
    }

    #[test]
    fn a_calibration_over_two_pixels_fails_and_says_why() {
        let w = load_workcell("workcell").unwrap();
        let found = detections(&w, &w.camera, &[0, 0, 0, 0]);
        // The config's tag positions 10 % too wide in x only: no camera pose fits that.
        let mut wrong = w.clone();
        for t in &mut wrong.tags {
            t.centre[0] = 200.0 + (t.centre[0] - 200.0) * 1.10;
        }
        let e = from_tags(&wrong, &w.intrinsics, &found).unwrap_err();
        assert!(matches!(e, VisionError::Fit(_)), "{e:?}");
        let e = e.to_string();
        assert!(e.contains("px rms") && e.contains("tag positions"), "{e}");
    }
}

//! What each top face is: a block (its size, yaw and stack level), a covered block, or a
//! distractor with the reason; and which blocks the gripper can take.

use super::apart::{Apart, hidden_part, take_apart};
use super::measure::{FACE_FILL, Measured, measure, outline_limit};
use super::shape::{Rect, hull_fill, inside};
use super::stacks::{blocks_under, nearest_stack, off_stack};
use super::{BlockDetection, Look, faces::Face};
use crate::camera::model::on_plane;
use crate::config::pieces::Cubes;
use crate::config::workcell::BlockVision;
use crate::vision::arm_mask::ArmMask;
use crate::vision::error::VisionError;

/// Turns a region's faces into detections (appended to `out`), highest face first.
pub(super) fn judge(
    look: &Look,
    faces: &[Face],
    out: &mut Vec<BlockDetection>,
) -> Result<(), VisionError> {
    let cubes = &look.cfg.cubes;
    let mut placed: Vec<BlockDetection> = Vec::new();
    for f in faces {
        let Some(m) = measure(look, f)? else {
            continue;
        };
        let size = cube_of(cubes, m.mean);
        let covered = covered_by(&placed, &m.rect, f.level);
        // A face of a colour's hue but darker than its paint is no block of any size.
        if let Some(why) = look.too_dark(f) {
            placed.push(detection(look.cfg, f, m, None, covered, Some(why)));
            continue;
        }
        let distractor = if covered {
            None
        } else {
            not_a_cube(cubes, f, &m, size.is_some())
        };
        // A face that is no one cube may be several touching: each is judged as a face.
        let (apart, one_piece) = match distractor {
            Some(_) => match take_apart(look, f, &m)? {
                Apart::Cubes(parts) => (parts, None),
                Apart::OnePiece(why) => (Vec::new(), Some(why)),
                Apart::No => (Vec::new(), None),
            },
            None => (Vec::new(), None),
        };
        // A face beside something taller may be a block partly hidden: placed by the sides
        // that show (a face cut short on one side would put its centre off by half the cut).
        let hidden = match (covered, &one_piece, apart.is_empty()) {
            (false, None, true) => hidden_part(look, f, &m)?,
            _ => None,
        };
        if let Some((part, side, share)) = hidden {
            let mut d = detection(look.cfg, f, part, cube_of(cubes, side), covered, None);
            d.hidden = share;
            placed.push(d);
        } else if apart.is_empty() {
            let distractor = one_piece
                .or(distractor)
                .or_else(|| stands_off(look, f, size.as_ref()));
            placed.push(detection(look.cfg, f, m, size, covered, distractor));
        }
        for (part, side) in apart {
            let size = cube_of(cubes, side);
            let covered = covered_by(&placed, &part.rect, f.level);
            let distractor = (!covered)
                .then(|| stands_off(look, f, size.as_ref()))
                .flatten();
            placed.push(detection(look.cfg, f, part, size, covered, distractor));
        }
    }
    let mut placed = merge_duplicates(placed, look.cfg.face_tolerance_mm);
    if look.corrected {
        unsupported(cubes, &mut placed);
    }
    out.extend(placed);
    Ok(())
}

/// The workcell's cube whose side `side_mm` is (within [`SIDE_TOLERANCE_MM`]): its size's name
/// and its side (mm).
fn cube_of(cubes: &Cubes, side_mm: f64) -> Option<(String, f64)> {
    cubes
        .matching(side_mm, SIDE_TOLERANCE_MM)
        .map(|c| (c.name().to_string(), cubes.side(c)))
}

/// Whether a face placed higher in the region stands inside `rect` (a face at `level`).
fn covered_by(placed: &[BlockDetection], rect: &Rect, level: f64) -> bool {
    placed
        .iter()
        .any(|p| p.centre[2] > level + 10.0 && inside(rect, p.centre[0], p.centre[1]))
}

/// Why a face the size of a cube (`size`: its name and side) is not a block's top by its
/// height: no stack of the workcell's cubes ends there. Raw depths can be several mm off:
/// heights decide only once corrected.
fn stands_off(look: &Look, f: &Face, size: Option<&(String, f64)>) -> Option<String> {
    let side = size.map(|(_, side)| *side)?;
    look.corrected
        .then(|| off_stack(&look.cfg.cubes, f.level, side))
        .flatten()
}

/// Why face `f` (measured as `m`; `sized` when its sides are a cube's) is not a cube's top
/// face, or None when it is.
fn not_a_cube(cubes: &Cubes, f: &Face, m: &Measured, sized: bool) -> Option<String> {
    let (lo, hi, mean, px_mm) = (m.lo, m.hi, m.mean, m.px_mm);
    if hi / lo > 1.25 {
        Some(format!("not square: {hi:.0} × {lo:.0} mm"))
    } else if !sized {
        Some(format!(
            "{mean:.0} mm across: not a {} or {} mm block",
            cubes.small_mm, cubes.large_mm
        ))
    } else if m.rect.rms > outline_limit(f.noise_mm, px_mm) {
        Some(format!(
            "its outline strays {:.1} mm (rms) from a square, more than its {:.1} mm of height noise and {px_mm:.1} mm pixels explain: not a cube's face",
            m.rect.rms,
            outline_limit(f.noise_mm, px_mm)
        ))
    } else if hull_fill(&m.pts) < round_fill_limit(mean / px_mm) {
        Some(format!(
            "it is round (its outline fills {:.0} % of the rectangle around it, under the {:.0} % a {:.0} px square reaches; a disc's fills 79 %): not a cube's face",
            100.0 * hull_fill(&m.pts),
            100.0 * round_fill_limit(mean / px_mm),
            mean / px_mm
        ))
    } else if m.corner_gap > corner_limit(px_mm) {
        Some(format!(
            "its corners are round (the outline passes {:.1} mm from one, more than the {:.1} mm its {px_mm:.1} mm pixels explain): not a cube's face",
            m.corner_gap,
            corner_limit(px_mm)
        ))
    } else if m.fill < FACE_FILL {
        Some(format!(
            "fills {:.0} % of its rectangle: not a cube's face",
            m.fill * 100.0
        ))
    } else {
        None
    }
}

/// The detection of face `f`: a block of `size` (its name and side) unless `distractor` says
/// why not.
fn detection(
    cfg: &BlockVision,
    f: &Face,
    m: Measured,
    size: Option<(String, f64)>,
    covered: bool,
    distractor: Option<String>,
) -> BlockDetection {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (size_name, side) = size.unwrap_or_default();
    let level = if distractor.is_none() && side > 0.0 {
        blocks_under(&cfg.cubes, f.level - side)
    } else {
        0
    };
    let mut yaw = m.rect.yaw.rem_euclid(FRAC_PI_2);
    if yaw >= FRAC_PI_2 - 1e-12 {
        yaw = 0.0;
    }
    let long = m.rect.yaw
        + if m.sides[0] >= m.sides[1] {
            0.0
        } else {
            FRAC_PI_2
        };
    BlockDetection {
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
        sides: m.sides,
        centre: [m.rect.centre[0], m.rect.centre[1], f.level],
        yaw,
        long_yaw: long - PI * (long / PI).round(),
        level,
        grabbable: false,
        why: None,
        covered,
        distractor,
        outline_px: m.poly,
        occluded: false,
        hidden: 0.0,
    }
}

/// Duplicates merged: of two detections of one colour whose centres are within 12 mm and
/// whose levels are within twice the face tolerance `tol` (mm), the more confident one.
fn merge_duplicates(placed: Vec<BlockDetection>, tol: f64) -> Vec<BlockDetection> {
    let mut merged: Vec<BlockDetection> = Vec::new();
    for d in placed {
        if let Some(m) = merged.iter_mut().find(|m| {
            m.colour == d.colour
                && (m.centre[2] - d.centre[2]).abs() < tol * 2.0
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
    merged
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

/// The corner gap allowed at a pixel footprint of `px_mm`.
fn corner_limit(px_mm: f64) -> f64 {
    CORNER_GAP_MM * px_mm.max(1.0)
}

/// How far a measured side may be from a cube's and still be that cube (mm).
const SIDE_TOLERANCE_MM: f64 = 5.0;

/// Marks as not blocks the small cubes' faces (of one region, `list`) that stand where a large
/// cube would have to be under them but none shows: the top of a large cube under a small one
/// shows around it from above (as a covered face, or in pieces where the small one hides part of
/// it), so a small face over "a large cube" with no lower face around it is a bar or a post.
fn unsupported(cubes: &Cubes, list: &mut [BlockDetection]) {
    let small = crate::config::pieces::CubeSize::Small.name();
    let around = cubes.large_mm / 2.0 + 4.0;
    let faces: Vec<[f64; 3]> = list.iter().map(|d| d.centre).collect();
    for d in list
        .iter_mut()
        .filter(|d| d.size == small && d.distractor.is_none())
    {
        let (large_under, _) = nearest_stack(cubes, d.centre[2] - cubes.small_mm);
        if large_under == 0 {
            continue;
        }
        let seen = faces.iter().any(|b| {
            b[2] < d.centre[2] - cubes.small_mm / 2.0
                && (b[0] - d.centre[0]).hypot(b[1] - d.centre[1]) < around
        });
        if !seen {
            d.distractor = Some(format!(
                "a {} mm face {:.0} mm above the board with no {} mm cube seen under it (its top would show around this face): not a block on a stack (a bar or a post?)",
                cubes.small_mm, d.centre[2], cubes.large_mm
            ));
            d.size = String::new();
            d.level = 0;
        }
    }
}

/// A region with no block face: reported as a distractor at its highest part.
pub(super) fn distractor_of(
    look: &Look,
    region: &[(u32, u32)],
    zs: &[f32],
    why: &str,
) -> BlockDetection {
    let top = zs
        .iter()
        .copied()
        .filter(|z| z.is_finite())
        .fold(0.0f32, f32::max) as f64;
    let mut votes = vec![0usize; look.cfg.colours.len()];
    let mut pts = Vec::new();
    for (j, &(u, v)) in region.iter().enumerate() {
        let i = v as usize * look.frame.width + u as usize;
        if let Some((k, _)) = look.colour_of(i) {
            votes[k] += 1;
        }
        if zs[j].is_finite()
            && let Some(p) = on_plane(
                &look.frame.intrinsics,
                look.pose,
                u as f64,
                v as f64,
                zs[j] as f64,
            )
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
    BlockDetection {
        colour: if n > 0 {
            look.cfg.colours[k].colour.name().to_string()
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
        hidden: 0.0,
    }
}

/// A block is grabbable when it is a block, not covered, and no other piece's centre sits
/// where the open jaws must go (within 45 mm of its centre); `why` says which it is not.
pub(super) fn mark_grabbable(list: &mut [BlockDetection]) {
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
        if d.hidden > 0.0 {
            d.why = Some(format!(
                "partly hidden ({:.0} % of its top) by a taller piece beside it: its centre is from the sides that show; take the taller piece first",
                100.0 * d.hidden
            ));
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

/// A region within this many pixels of the arm's mask may go on behind it (px).
pub(super) const OCCLUSION_PX: f64 = 2.0;

/// Whether the closed polygon `outline` (px) passes within [`OCCLUSION_PX`] of the mask:
/// its edges sampled every pixel.
pub(super) fn outline_near(outline: &[[f64; 2]], m: &ArmMask) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn face(size: &str, centre: [f64; 3], covered: bool) -> BlockDetection {
        BlockDetection {
            colour: "red".into(),
            confidence: 1.0,
            size: size.into(),
            sides: [25.0, 25.0],
            centre,
            yaw: 0.0,
            long_yaw: 0.0,
            level: 1,
            grabbable: false,
            why: None,
            covered,
            distractor: None,
            outline_px: Vec::new(),
            occluded: false,
            hidden: 0.0,
        }
    }

    #[test]
    fn a_small_face_over_a_large_cube_that_does_not_show_is_not_a_block() {
        let lab = Cubes::new(38.0, 25.0).unwrap();
        // A small cube on a large one: the large one's top shows around it (covered).
        let mut stack = vec![
            face("small", [200.0, 0.0, 63.0], false),
            face("large", [203.0, 1.0, 38.0], true),
        ];
        unsupported(&lab, &mut stack);
        assert!(stack.iter().all(|d| d.distractor.is_none()), "{stack:?}");
        // A 63 mm bar: the same top with nothing under it; and a small cube on a small one
        // (50 mm), whose lower cube is hidden, stays a block.
        let mut bar = vec![
            face("small", [200.0, 0.0, 63.0], false),
            face("small", [300.0, 0.0, 50.0], false),
        ];
        unsupported(&lab, &mut bar);
        let why = bar[0].distractor.as_deref().unwrap_or_default();
        assert!(why.contains("no 38 mm cube seen under it"), "{why}");
        assert_eq!((bar[0].size.as_str(), bar[0].level), ("", 0));
        assert!(bar[1].distractor.is_none());
    }
}

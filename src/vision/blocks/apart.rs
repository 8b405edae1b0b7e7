//! Faces that are no one cube's top but are cubes all the same: blocks of one colour touching
//! (one face, taken apart into squares of a cube's side), and a block whose top is partly
//! hidden by a taller piece beside it (a square of its side fitted to the sides that show).

use super::Look;
use super::faces::Face;
use super::measure::{Measured, image_outline, outline_limit};
use super::pixels::median3;
use super::shape::Rect;
use super::split::{Plane, Square, flush_pair, partly_hidden, seam_points, split};
use super::stacks::off_stack;
use crate::camera::model::on_plane;
use crate::vision::error::VisionError;
use nalgebra::Vector3;

/// What a face that is no one cube is.
pub(super) enum Apart {
    /// Touching cubes, each measured as a face of its own, with its side (mm).
    Cubes(Vec<(Measured, f64)>),
    /// Exactly two cubes long with no seam: one piece, or two cubes that cannot be told apart.
    OnePiece(String),
    /// No row or cluster of cubes.
    No,
}

/// Face `f` (measured as `m`) taken apart into the touching cubes it is: a row or a cluster of
/// one cube size (a size whose stack ends at the face's level, once depths are corrected).
pub(super) fn take_apart(look: &Look, f: &Face, m: &Measured) -> Result<Apart, VisionError> {
    let best = best_fit(look, f, m, split, |s| s.rms);
    let Some((found, side)) = best else {
        return Ok(Apart::No);
    };
    // Two cubes flush side by side are one rectangle, as one piece twice a cube long is (an
    // arch, a brick): only the seam between them says they are two.
    if let Some(pair) = flush_pair(&found.squares, side)
        && !seam_shows(look, f, &pair, side)
    {
        return Ok(Apart::OnePiece(format!(
            "one piece {:.0} × {side:.0} mm (an arch? a brick?), or two {side:.0} mm blocks flush side by side with no seam between them: move them apart to tell",
            2.0 * side
        )));
    }
    Ok(Apart::Cubes(
        found
            .squares
            .iter()
            .zip(&found.fills)
            .map(|(sq, &fill)| {
                (
                    square_measured(look, f, sq, side, m.px_mm, found.rms, fill),
                    side,
                )
            })
            .collect(),
    ))
}

/// A seam point differs from the face when its pixel is not of the face's colour or is darker
/// than this share of the face's median value: the rounded edges of two wooden cubes meet in a
/// dark groove, a gap shows the walls below.
const SEAM_DARKER: f64 = 0.85;

/// The share of the places along a seam where it must show: the simulator's flush cubes show
/// theirs at 59–70 % of them (a pixel across the groove is only partly dark), its arches at
/// none (0 of 61 in every scene of the tests).
const SEAM_SHOWN: f64 = 0.35;

/// Whether the seam between two squares of face `f` shows in the image: at [`SEAM_SHOWN`] of
/// the places along it, a pixel within 2 mm of its midline differs from the face.
fn seam_shows(look: &Look, f: &Face, pair: &[Square; 2], side: f64) -> bool {
    let groups = seam_points(pair, side);
    let differs = |p: &[f64; 2]| {
        let Some((u, v, _)) = crate::camera::model::project(
            &look.frame.intrinsics,
            look.pose,
            &Vector3::new(p[0], p[1], f.level),
        ) else {
            return false;
        };
        let (u, v) = (u.round(), v.round());
        if u < 0.0 || v < 0.0 || u >= look.frame.width as f64 || v >= look.frame.height as f64 {
            return false;
        }
        let i = v as usize * look.frame.width + u as usize;
        look.colour_of(i)
            .is_none_or(|(k, val)| k != f.colour || val < SEAM_DARKER * f.value)
    };
    let seen = groups.iter().filter(|g| g.iter().any(differs)).count();
    seen as f64 >= SEAM_SHOWN * groups.len() as f64
}

/// One square of a face taken apart, as [`measure`] would have measured it alone.
fn square_measured(
    look: &Look,
    f: &Face,
    sq: &Square,
    side: f64,
    px_mm: f64,
    rms: f64,
    fill: f64,
) -> Measured {
    let rect = Rect {
        centre: sq.centre,
        yaw: sq.yaw,
        sides: [side - px_mm, side - px_mm],
        rms,
    };
    let poly = image_outline(look, &rect, f.level);
    Measured {
        pts: Vec::new(),
        rect,
        px_mm,
        sides: [side, side],
        lo: side,
        hi: side,
        mean: side,
        corner_gap: 0.0,
        poly,
        fill,
    }
}

/// The least share of a top reported hidden.
const LEAST_HIDDEN: f64 = 0.08;

/// How far (px) around an outline pixel something taller than its face is looked for: the
/// pixels along an edge that a taller piece beside the face hides.
const HIDING_PX: i64 = 3;

/// Face `f` (measured as `m`) as a block whose top is partly hidden by a taller piece beside
/// it: at least a twentieth of its outline (a hidden corner) runs along something higher than its face, and the rest
/// of its outline is part of a square of a cube's side (a side whose stack ends at the face's
/// level, once depths are corrected) that holds its pixels. The square measured as a face, its
/// side (mm) and the share of its top hidden.
pub(super) fn hidden_part(
    look: &Look,
    f: &Face,
    m: &Measured,
) -> Result<Option<(Measured, f64, f64)>, VisionError> {
    let (w, h) = (look.frame.width as i64, look.frame.height as i64);
    // Something taller: pixels whose heights, their own and through the 3×3 median (as the
    // faces' are), stand twice the tolerance over its level; a noisy height on the face's own
    // rim does not. (No pixel of the face passes: its pixels' medians are within the tolerance
    // of its level, or it joined without a height of the face's. Its own height first: most
    // pixels are lower, and the median is the costly part.)
    let above = (f.level + 2.0 * look.cfg.face_tolerance_mm) as f32;
    let hides = |u: u32, v: u32| {
        (-HIDING_PX..=HIDING_PX).any(|dv| {
            (-HIDING_PX..=HIDING_PX).any(|du| {
                let (x, y) = (u as i64 + du, v as i64 + dv);
                x >= 0
                    && y >= 0
                    && x < w
                    && y < h
                    && look.heights[(y * w + x) as usize] > above
                    && median3(
                        &look.heights,
                        w as usize,
                        h as usize,
                        x as usize,
                        y as usize,
                    ) > above
            })
        })
    };
    let shown: Vec<(u32, u32)> = f
        .outline
        .iter()
        .copied()
        .filter(|&(u, v)| !hides(u, v))
        .collect();
    if (f.outline.len() - shown.len()) * 20 < f.outline.len() {
        return Ok(None);
    }
    let seen = on_face_plane(look, f, &shown);
    let best = best_fit(
        look,
        f,
        m,
        |plane, side| partly_hidden(plane, &seen, side),
        |p| p.rms,
    );
    // A few per cent unfilled is a whole top's chipped rim: measured as a face it is.
    let best = best.filter(|(p, _)| p.hidden >= LEAST_HIDDEN);
    Ok(best.map(|(p, side)| {
        let part = square_measured(look, f, &p.square, side, m.px_mm, p.rms, 1.0 - p.hidden);
        (part, side, p.hidden)
    }))
}

/// Pixels `px` (u, v) of face `f` put on its plane (mm).
fn on_face_plane(look: &Look, f: &Face, px: &[(u32, u32)]) -> Vec<[f64; 2]> {
    px.iter()
        .filter_map(|&(u, v)| {
            on_plane(
                &look.frame.intrinsics,
                look.pose,
                u as f64,
                v as f64,
                f.level,
            )
        })
        .collect()
}

/// Of `fit` (face `f` on its plane, measured as `m`, and a cube's side) over the sides `f` may
/// be, the one whose `rms` is least and within what the face's noise explains, with its side.
fn best_fit<T>(
    look: &Look,
    f: &Face,
    m: &Measured,
    fit: impl Fn(&Plane, f64) -> Option<T>,
    rms: impl Fn(&T) -> f64,
) -> Option<(T, f64)> {
    let pixels = on_face_plane(look, f, &f.pixels);
    let plane = Plane {
        pixels: &pixels,
        outline: &m.pts,
        px_mm: m.px_mm,
        rect: &m.rect,
    };
    let limit = outline_limit(f.noise_mm, m.px_mm);
    sides_at(look, f)
        .filter_map(|side| fit(&plane, side).map(|t| (t, side)))
        .filter(|(t, _)| rms(t) <= limit)
        .min_by(|a, b| rms(&a.0).total_cmp(&rms(&b.0)))
}

/// The cube sides face `f` may be the top of: those whose stack ends at its level, once depths
/// are corrected (both before: raw depths can be several mm off).
fn sides_at<'a>(look: &'a Look, f: &'a Face) -> impl Iterator<Item = f64> + 'a {
    let cubes = &look.cfg.cubes;
    [cubes.large_mm, cubes.small_mm]
        .into_iter()
        .filter(move |&side| !look.corrected || off_stack(cubes, f.level, side).is_none())
}

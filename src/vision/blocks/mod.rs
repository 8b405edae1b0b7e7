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
//! 5. Touching blocks: blocks of one colour touching at one level are one face. A face that is
//!    no one cube but whose area is a whole number of a cube's tops is taken apart into squares
//!    of that side (its outline and its pixels place each), and each is judged as a face. Two
//!    flush side by side are one rectangle, as one piece twice a cube long is (an arch, a
//!    brick): they are taken apart only where the seam between them shows.
//!
//! 6. Partly hidden: a face whose outline runs along something taller beside it is placed by a
//!    square of the cube's side fitted to the sides that show, and reported with the share of
//!    its top hidden.
//!
//! `pixels` turns the frame into heights, colours and regions; `faces` finds the top faces in a
//! region; `shape` fits rectangles and hulls in the world; `measure` measures a face on its
//! plane; `stacks` knows where stacks of cubes end; `split` fits squares to touching or hidden
//! faces and `apart` applies it to a face in the frame; `judge` decides what each face is.

mod apart;
mod faces;
mod judge;
mod measure;
pub mod palette;
mod pixels;
mod shape;
mod split;
mod stacks;
mod white;

use super::error::VisionError;
use crate::camera::Frame;
use crate::camera::model::CameraPose;
use crate::config::workcell::BlockVision;
use crate::vision::arm_mask::ArmMask;
use crate::vision::geometry::DepthCorrection;
use faces::Scratch;
use judge::{OCCLUSION_PX, distractor_of, judge, mark_grabbable, outline_near};
pub(crate) use pixels::heights;
use pixels::{components, hsv, median3, raised_mask};
use white::BoardWhite;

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
    /// The share of its top hidden by a taller piece beside it (0–1; 0 when all of it shows):
    /// its centre and yaw are then from the sides that show and its size from the workcell's.
    pub hidden: f64,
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

/// The mean hue (OpenCV's 0–180, as a direction: red's hues wrap through 0) and the median
/// saturation of HSV pixels `px`.
fn hue_and_saturation(px: &[(f64, f64, f64)]) -> (f64, f64) {
    let (sy, sx) = px.iter().fold((0.0, 0.0), |(y, x), p| {
        let a = (p.0 * 2.0).to_radians();
        (y + a.sin(), x + a.cos())
    });
    let hue = (f64::atan2(sy, sx).to_degrees() / 2.0).rem_euclid(180.0);
    let mut s: Vec<f64> = px.iter().map(|p| p.1).collect();
    s.sort_by(f64::total_cmp);
    (hue, s.get(s.len() / 2).copied().unwrap_or(0.0))
}

/// Pixels this close to the board (mm) are the board, for its white: half of what is raised.
fn board_mm(cfg: &BlockVision) -> f32 {
    (cfg.min_height_mm / 2.0) as f32
}

/// Detects blocks in `frame` given the calibration `pose` and the depth correction; what the
/// arm's mask covers is left out (and what may go on behind it is marked occluded).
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
    let raised = raised_mask(&heights, w, h, cfg.min_height_mm)?;
    let white = BoardWhite::measure(&frame.rgb, &heights, (w, h), board_mm(cfg));
    // The smallest face worth a look: a quarter of a small block's top at the far edge.
    let footprint = frame.intrinsics.fx / pose.position().z.max(1.0);
    let min_face_px = ((cfg.cubes.small_mm * footprint).powi(2) * 0.25) as usize;
    let look = Look {
        frame,
        pose,
        cfg,
        arm,
        heights,
        white,
        footprint,
        min_face_px,
        corrected: corr.is_some(),
    };
    let mut out = Vec::new();
    let mut scratch = Scratch::new(w * h);
    for region in components(&look.region_mask(raised), w, h, min_face_px) {
        look.region(&region, &mut scratch, &mut out)?;
    }
    mark_grabbable(&mut out);
    Ok(out)
}

/// One frame's inputs to the detector, shared by every region and face.
struct Look<'a> {
    frame: &'a Frame,
    pose: &'a CameraPose,
    cfg: &'a BlockVision,
    /// The arm's mask, when it has the frame's size and covers something.
    arm: Option<&'a ArmMask>,
    /// Height above the board per pixel (mm; NaN without depth or under the arm's mask).
    heights: Vec<f32>,
    /// The board's white near each pixel, that colours are measured against.
    white: BoardWhite,
    /// Pixels per mm on the board at the camera's height.
    footprint: f64,
    /// The fewest pixels a face may have.
    min_face_px: usize,
    /// Whether the depths were corrected against the board: only then is a face's height
    /// good to a millimetre (raw depths can be several mm off), enough to tell a block's top
    /// from a taller piece's.
    corrected: bool,
}

impl Look<'_> {
    /// The colour window (its index) and HSV value of pixel `i`, if a window holds it.
    fn colour_of(&self, i: usize) -> Option<(usize, f64)> {
        let (hh, s, v) = hsv(&self.frame.rgb[3 * i..3 * i + 3]);
        self.cfg
            .colours
            .iter()
            .position(|c| c.contains(hh, s, v))
            .map(|k| (k, v))
    }

    /// Why face `f` is of no colour of the palette though its pixels have a colour's hue: its
    /// median value is under the colour's `white_min` share of the board's white near it (a
    /// brown cube has orange's hue at about half orange's value), or None.
    fn too_dark(&self, f: &faces::Face) -> Option<String> {
        let c = self.cfg.colours.get(f.colour)?;
        let (mu, mv) = f.pixels[f.pixels.len() / 2];
        let white = self.white.at(mv as usize * self.frame.width + mu as usize);
        let share = f.value / white.max(1.0);
        (share < c.white_min).then(|| {
            let px: Vec<(f64, f64, f64)> = f
                .pixels
                .iter()
                .map(|&(u, v)| {
                    let i = v as usize * self.frame.width + u as usize;
                    hsv(&self.frame.rgb[3 * i..3 * i + 3])
                })
                .collect();
            let (hue, sat) = hue_and_saturation(&px);
            format!(
                "its top is no colour of the palette: hue {hue:.0} (OpenCV's 0–180), saturation {sat:.0}, value {:.0} ({:.0} % of the board's white near it; {} is at least {:.0} %): a darker paint of {}'s hue (brown?)",
                f.value,
                100.0 * share,
                c.colour.name(),
                100.0 * c.white_min,
                c.colour.name()
            )
        })
    }

    /// Why a region with no block face is none: its flat top, when it has one, is of no colour
    /// of the palette (named by its hue, saturation and value beside the board's white), or it
    /// has no flat top.
    fn no_face(&self, idx: &[usize], zs: &[f32]) -> String {
        let tol = self.cfg.face_tolerance_mm;
        let Some(&level) = faces::face_levels(zs, tol, self.min_face_px).first() else {
            return "no flat top face".into();
        };
        let band: Vec<usize> = idx
            .iter()
            .zip(zs)
            .filter(|(_, z)| (f64::from(**z) - level).abs() <= tol)
            .map(|(i, _)| *i)
            .collect();
        let coloured = band
            .iter()
            .filter(|&&i| self.colour_of(i).is_some())
            .count();
        if band.is_empty() || coloured * 2 > band.len() {
            return "no flat top face".into();
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(0.0)
        };
        let px: Vec<(f64, f64, f64)> = band
            .iter()
            .map(|&i| hsv(&self.frame.rgb[3 * i..3 * i + 3]))
            .collect();
        let (hue, s) = hue_and_saturation(&px);
        let v = median(px.iter().map(|p| p.2).collect());
        let white = median(band.iter().map(|&i| self.white.at(i)).collect());
        if s < 60.0 {
            return format!(
                "its top, {level:.0} mm above the board, is white, grey or black (saturation {s:.0} of 255): no colour of the palette"
            );
        }
        format!(
            "its top, {level:.0} mm above the board, is no colour of the palette: hue {hue:.0} (OpenCV's 0–180), saturation {s:.0}, value {v:.0} ({:.0} % of the board's white near it): a darker or paler paint than the palette's (brown for orange?)",
            100.0 * v / white.max(1.0)
        )
    }

    /// The pixels regions are made of: the raised ones, and those without depth (not under the
    /// arm) that are strongly coloured, which may be a face's lost edge.
    fn region_mask(&self, mut raised: Vec<bool>) -> Vec<bool> {
        let hidden = |i: usize| self.arm.is_some_and(|m| m.hides_index(i));
        for (i, r) in raised.iter_mut().enumerate() {
            if self.heights[i].is_nan() && !hidden(i) && self.colour_of(i).is_some() {
                *r = true;
            }
        }
        raised
    }

    /// Appends the detections of one raised `region`: its faces judged, or the region as one
    /// distractor when it has no flat top.
    fn region(
        &self,
        region: &[(u32, u32)],
        scratch: &mut Scratch,
        out: &mut Vec<BlockDetection>,
    ) -> Result<(), VisionError> {
        let (w, h) = (self.frame.width, self.frame.height);
        let region_idx: Vec<usize> = region
            .iter()
            .map(|&(u, v)| v as usize * w + u as usize)
            .collect();
        // Heights through a 3×3 median (NaN-aware): depth noise drops by about half and a mixed
        // pixel on a face's rim takes its neighbours' height, so the face's outline follows the
        // face and not the noise. The face levels, the face masks and the fits all use these.
        let zs: Vec<f32> = region
            .iter()
            .map(|&(u, v)| median3(&self.heights, w, h, u as usize, v as usize))
            .collect();
        let faces = self.faces(&region_idx, &zs, scratch);
        // A region that reaches the arm's mask may go on behind the arm.
        let region_at_arm = self.arm.is_some_and(|m| {
            region
                .iter()
                .any(|&(u, v)| m.near(u as f64, v as f64, OCCLUSION_PX))
        });
        let before = out.len();
        judge(self, &faces, out)?;
        if out.len() == before {
            // Something rises above the board but has no flat top: a distractor.
            out.push(distractor_of(
                self,
                region,
                &zs,
                &self.no_face(&region_idx, &zs),
            ));
        }
        // Of such a region, what may be cut by the arm is a detection whose outline (its top
        // face's rectangle, or a distractor's hull) comes within reach of the mask: a tower's
        // top seen clear beside the arm is not, though its walls run down to it.
        if let (true, Some(m)) = (region_at_arm, self.arm) {
            for d in &mut out[before..] {
                d.occluded = d.outline_px.is_empty() || outline_near(&d.outline_px, m);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::faces::face_levels;
    use super::pixels::hsv;
    use super::shape::{fit_rect, hull_fill};
    use super::stacks::blocks_under;
    use crate::config::pieces::Cubes;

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

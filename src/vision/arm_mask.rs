//! Which pixels of a frame the arm may hide: its links and gripper (robot config `[body]`,
//! `[gripper]`) at the joints it had when the frame was taken, grown by a margin, cast
//! through the calibration. Vision ignores these pixels, and says so when what it looks for is
//! behind them.
//!
//! The arm is placed by nominal FK: the margin (mm) covers what the real arm adds (sag, the
//! calibration's error, motion between the joints' reading and the exposure).

use super::error::VisionError;
use crate::camera::model::{CameraPose, Intrinsics};
use crate::kin::RobotModel;
use crate::kin::body::Solid;

/// The margin around the arm's solids (mm).
pub const ARM_MARGIN_MM: f64 = 12.0;

/// Pixels are tested in blocks of this side (px), each block by the ray through its centre
/// against solids grown by the block's half diagonal at that range.
const BLOCK: usize = 4;

/// A frame's pixels the arm may hide.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmMask {
    /// Image width (px).
    pub width: usize,
    /// Image height (px).
    pub height: usize,
    hidden: Vec<bool>,
    count: usize,
}

impl ArmMask {
    /// The mask of the arm at joints `q` (rad) seen through `k` at `pose`, with `margin` mm
    /// around every solid; `None` when the robot config does not describe its body.
    pub fn new(
        model: &RobotModel,
        q: &[f64],
        half_opening_mm: f64,
        pose: &CameraPose,
        k: &Intrinsics,
        margin: f64,
    ) -> Result<Option<ArmMask>, VisionError> {
        let solids = crate::kin::body::arm_solids(model, q, half_opening_mm)
            .map_err(|e| VisionError::Input(e.to_string()))?;
        if solids.is_empty() {
            return Ok(None);
        }
        let (w, h) = (k.width as usize, k.height as usize);
        let c2w = *pose.camera_to_world();
        let rays = k.ray_map();
        // A block's half diagonal seen at range z covers z·(half diagonal px)/f mm; the arm is
        // within 2 m of any lab camera.
        let block_mm = 2000.0 * (BLOCK as f64 * std::f64::consts::SQRT_2 / 2.0) / k.fx.min(k.fy);
        let grown: Vec<Solid> = solids
            .iter()
            .map(|s| s.solid.inflated(margin + block_mm))
            .collect();
        let mut hidden = vec![false; w * h];
        let mut count = 0;
        for bv in (0..h).step_by(BLOCK) {
            for bu in (0..w).step_by(BLOCK) {
                let (u1, v1) = ((bu + BLOCK).min(w), (bv + BLOCK).min(h));
                let uc = (bu + u1) as f64 / 2.0 - 0.5;
                let vc = (bv + v1) as f64 / 2.0 - 0.5;
                let d = c2w.r * rays.ray(uc, vc);
                if grown.iter().any(|s| s.distance(&c2w.p, &d).is_some()) {
                    for v in bv..v1 {
                        for u in bu..u1 {
                            hidden[v * w + u] = true;
                        }
                    }
                    count += (u1 - bu) * (v1 - bv);
                }
            }
        }
        Ok(Some(ArmMask {
            width: w,
            height: h,
            hidden,
            count,
        }))
    }

    /// Whether the arm may hide pixel (u, v) (px; false outside the image).
    pub fn hides(&self, u: usize, v: usize) -> bool {
        u < self.width && v < self.height && self.hidden[v * self.width + u]
    }

    /// The same by index (row-major).
    pub fn hides_index(&self, i: usize) -> bool {
        self.hidden.get(i).copied().unwrap_or(false)
    }

    /// Whether the arm may hide any pixel within `r` px of (u, v).
    pub fn near(&self, u: f64, v: f64, r: f64) -> bool {
        let (u0, u1) = (
            (u - r).floor().max(0.0) as usize,
            (u + r).ceil().max(0.0) as usize,
        );
        let (v0, v1) = (
            (v - r).floor().max(0.0) as usize,
            (v + r).ceil().max(0.0) as usize,
        );
        (v0..=v1.min(self.height.saturating_sub(1)))
            .any(|y| (u0..=u1.min(self.width.saturating_sub(1))).any(|x| self.hides(x, y)))
    }

    /// Pixels the arm may hide.
    pub fn count(&self) -> usize {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mask_covers_every_pixel_the_renderer_draws_the_arm_on() {
        let w = crate::config::workcell::load_workcell("workcell").unwrap();
        let model = crate::kin::load::load_robot("lite6").unwrap();
        let q = model.pose("home").unwrap();
        let mut scene = crate::sim::render::Scene::from_workcell(&w).unwrap();
        scene.blocks.clear();
        let bare = crate::sim::tiles::render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 1);
        scene.arm = crate::kin::body::arm_solids(&model, q.as_slice(), 25.0).unwrap();
        let arm = crate::sim::tiles::render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 1);
        let mask = ArmMask::new(&model, q.as_slice(), 25.0, &w.camera, &w.intrinsics, 0.0)
            .unwrap()
            .unwrap();
        let mut drawn = 0;
        for i in 0..bare.depth.len() {
            if bare.depth[i] != arm.depth[i] {
                drawn += 1;
                assert!(mask.hides_index(i), "pixel {i} shows the arm, unmasked");
            }
        }
        // Not much more than the arm itself (blocks of 4 px and the block margin).
        assert!(
            mask.count() > drawn && mask.count() < drawn * 2,
            "{} vs {drawn}",
            mask.count()
        );
        // A margin grows it.
        let wide = ArmMask::new(&model, q.as_slice(), 25.0, &w.camera, &w.intrinsics, 20.0)
            .unwrap()
            .unwrap();
        assert!(wide.count() > mask.count());
    }

    #[test]
    fn the_clear_pose_leaves_the_board_to_the_camera() {
        // Every board pixel beyond the base's column (x > 80 mm: its 50 mm radius and the mask's
        // margin) is seen at `clear`; at home
        // the arm hides a large part of it.
        let w = crate::config::workcell::load_workcell("workcell").unwrap();
        let model = crate::kin::load::load_robot("lite6").unwrap();
        let (k, c2w) = (&w.intrinsics, *w.camera.camera_to_world());
        let rays = k.ray_map();
        let board: Vec<usize> = (0..(k.width * k.height) as usize)
            .filter(|&i| {
                let (u, v) = ((i % k.width as usize) as f64, (i / k.width as usize) as f64);
                let d = c2w.r * rays.ray(u, v);
                let p = c2w.p + d * (-c2w.p.z / d.z);
                p.x > 80.0 && p.x < w.board.x[1] && p.y > w.board.y[0] && p.y < w.board.y[1]
            })
            .collect();
        let hidden = |pose: &str| {
            let q = model.pose(pose).unwrap();
            let m = ArmMask::new(&model, q.as_slice(), 25.0, &w.camera, k, ARM_MARGIN_MM)
                .unwrap()
                .unwrap();
            board.iter().filter(|&&i| m.hides_index(i)).count()
        };
        assert_eq!(hidden("clear"), 0);
        assert!(hidden("home") > 10_000);
    }
}

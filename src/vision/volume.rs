//! The working volume's calibration (issue 17): one least-squares fit, over the board's tag
//! corners and the tagged fixture the arm holds at many poses, of
//!
//! - **the camera's pose**: the tags' solve moved by a small rotation ω and shift δ in the
//!   camera's frame (`R = exp(ω)·R₀`, `t = exp(ω)·t₀ + δ`);
//! - **the depth above the board**: after the board's own correction, the camera reads
//!   `z + s·(z − z_board(u, v))` at pixel (u, v) for a point at camera depth z (a range scale
//!   error, zero on the board, where the board correction was fitted);
//! - **the arm's sag**: [`SagModel`]'s per-joint zero offsets and compliances under the robot's
//!   link masses, which turn the commanded joints into where the tool really is.
//!
//! Residuals: every board corner's pixel and the fixture centre's pixel (σ 0.5 px), the
//! fixture's depth reading (σ 1 mm), and a pull of the sag parameters toward zero (a
//! millimetre per 0.05 rad or rad/(N·m)) for the ones no pose can see (the base joint's
//! compliance). The reported errors are in millimetres: each pose's point as the fitted camera
//! and depth see it against where the fitted sag model puts it, and the same with each pose
//! left out of the fit.

use super::error::VisionError;
use crate::camera::model::{CameraPose, Intrinsics, deproject, project};
use crate::kin::sag::SagModel;
use crate::kin::sag_fit::{self, SagFit};
use crate::kin::{Frame, RobotModel};
use crate::vision::extrinsics::BoardCorner;
use crate::vision::geometry::board_depth;
use nalgebra::{DVector, Rotation3, Vector3};
use std::cell::RefCell;

/// One view of the fixture: what the arm was told and where the camera saw the fixture's
/// centre.
#[derive(Clone, Debug, PartialEq)]
pub struct FixtureView {
    /// The commanded joints (rad).
    pub q: Vec<f64>,
    /// The centre's pixel (u, v), sub-pixel.
    pub pixel: [f64; 2],
    /// The camera depth read there after the board's correction (mm).
    pub depth_mm: f64,
}

/// The fit.
#[derive(Clone, Debug, PartialEq)]
pub struct VolumeFit {
    /// The arm's sag model and its errors (mm), as saved in `sag.json`.
    pub sag: SagFit,
    /// The refitted camera.
    pub camera: CameraPose,
    /// How far the camera moved from the tags' solve (mm) and turned (mrad).
    pub camera_shift_mm: f64,
    /// The turn (mrad).
    pub camera_turn_mrad: f64,
    /// `s` of the depth above the board.
    pub depth_scale: f64,
    /// RMS pixel error of the board's corners under the fitted camera (px).
    pub board_rms_px: f64,
    /// RMS pixel error of the fixture's centre (px).
    pub fixture_rms_px: f64,
    /// RMS error of the fixture's depth reading (mm).
    pub depth_rms_mm: f64,
}

/// Pixel and depth standard deviations the residuals are divided by.
const SIGMA_PX: f64 = 0.5;
const SIGMA_DEPTH_MM: f64 = 1.0;
/// Camera, depth-scale parameters ahead of the sag's.
const CAMERA: usize = 7;

/// What the fit works on.
struct Problem<'a> {
    robot: &'a RobotModel,
    base: SagModel,
    k: &'a Intrinsics,
    camera: &'a CameraPose,
    board: &'a [BoardCorner],
    point: Vector3<f64>,
}

impl Problem<'_> {
    fn joints(&self) -> usize {
        self.robot.joints()
    }

    /// The camera of parameters `p`.
    fn camera_of(&self, p: &DVector<f64>) -> CameraPose {
        let w = Vector3::new(p[0], p[1], p[2]);
        let r = Rotation3::new(w).into_inner();
        let w2c = self.camera.world_to_camera();
        CameraPose::from_world_to_camera(Frame::new(
            r * w2c.r,
            r * w2c.p + Vector3::new(p[3], p[4], p[5]),
        ))
    }

    fn sag_of(&self, p: &DVector<f64>) -> SagModel {
        let n = self.joints();
        sag_fit::with_params(&self.base, &p.rows(CAMERA, 2 * n).into_owned(), n)
    }

    /// The true camera depth of a reading `d` at pixel (u, v) under camera `c` and scale `s`.
    fn depth_true(&self, c: &CameraPose, s: f64, pixel: [f64; 2], d: f64) -> f64 {
        match board_depth(self.k, c, pixel[0], pixel[1]) {
            Some((zb, _)) => (d + s * zb) / (1.0 + s),
            None => d,
        }
    }

    /// Where view `v` saw the fixture's centre (mm, world) under camera `c` and scale `s`.
    fn seen(&self, c: &CameraPose, s: f64, v: &FixtureView) -> Vector3<f64> {
        let z = self.depth_true(c, s, v.pixel, v.depth_mm);
        deproject(self.k, c, v.pixel[0], v.pixel[1], z)
    }

    /// The weighted residuals of `views` under `p`; `points` caches the fixture's world points
    /// for the last sag parameters (the camera's columns of the Jacobian reuse them).
    fn residuals(
        &self,
        views: &[&FixtureView],
        p: &DVector<f64>,
        points: &RefCell<(Vec<f64>, Vec<Vector3<f64>>)>,
    ) -> DVector<f64> {
        let n = self.joints();
        let sag_p: Vec<f64> = p.rows(CAMERA, 2 * n).iter().copied().collect();
        {
            let mut cache = points.borrow_mut();
            if cache.0 != sag_p || cache.1.len() != views.len() {
                let m = self.sag_of(p);
                cache.1 = views
                    .iter()
                    .map(|v| sag_fit::predict(self.robot, &m, &v.q, &self.point))
                    .collect();
                cache.0 = sag_p;
            }
        }
        let cache = points.borrow();
        let c = self.camera_of(p);
        let s = p[6];
        let mut r = Vec::with_capacity(2 * self.board.len() + 3 * views.len() + 2 * n + 1);
        for (w, px) in self.board {
            match project(self.k, &c, &Vector3::from(*w)) {
                Some((u, v, _)) => {
                    r.push((u - px[0]) / SIGMA_PX);
                    r.push((v - px[1]) / SIGMA_PX);
                }
                None => r.extend([f64::NAN; 2]),
            }
        }
        for (v, point) in views.iter().zip(&cache.1) {
            match project(self.k, &c, point) {
                Some((u, vv, z)) => {
                    r.push((u - v.pixel[0]) / SIGMA_PX);
                    r.push((vv - v.pixel[1]) / SIGMA_PX);
                    let zb = board_depth(self.k, &c, v.pixel[0], v.pixel[1]).map_or(z, |b| b.0);
                    r.push((z + s * (z - zb) - v.depth_mm) / SIGMA_DEPTH_MM);
                }
                None => r.extend([f64::NAN; 3]),
            }
        }
        for i in 0..2 * n {
            r.push(p[CAMERA + i] / sag_fit::PRIOR_SCALE);
        }
        // The scale is a fraction: 5 % costs as much as a millimetre.
        r.push(s / 0.05);
        DVector::from_vec(r)
    }

    fn solve(
        &self,
        views: &[&FixtureView],
        start: DVector<f64>,
        iterations: usize,
    ) -> DVector<f64> {
        let cache = RefCell::new((Vec::new(), Vec::new()));
        crate::lm::minimise(|p| self.residuals(views, p, &cache), start, iterations)
    }

    /// The distance (mm) between where view `v` was seen and where `p`'s sag model puts it.
    fn error_mm(&self, p: &DVector<f64>, v: &FixtureView) -> f64 {
        let c = self.camera_of(p);
        let predicted = sag_fit::predict(self.robot, &self.sag_of(p), &v.q, &self.point);
        (self.seen(&c, p[6], v) - predicted).norm()
    }
}

/// Fits the camera, the depth above the board and `robot`'s sag to the board's `corners`
/// (world mm, pixel) seen by a camera with intrinsics `k` solved at `camera`, and the fixture
/// `views` of a point `point_in_tool` mm from the tool point in the tool frame.
pub fn fit(
    robot: &RobotModel,
    k: &Intrinsics,
    camera: &CameraPose,
    corners: &[BoardCorner],
    views: &[FixtureView],
    point_in_tool: [f64; 3],
) -> Result<VolumeFit, VisionError> {
    let n = robot.joints();
    if views.len() < sag_fit::MIN_POSES {
        return Err(VisionError::Unseen(format!(
            "{} poses: the volume fit needs at least {} (30 or more, spread over the reach and heights, give a good one)",
            views.len(),
            sag_fit::MIN_POSES
        )));
    }
    for (i, v) in views.iter().enumerate() {
        let finite = v.q.iter().chain(&v.pixel).all(|x| x.is_finite()) && v.depth_mm.is_finite();
        if v.q.len() != n || !finite || v.depth_mm <= 0.0 {
            return Err(VisionError::Input(format!(
                "pose {}: {} joints, pixel {:?}, depth {} mm: give {n} finite joint angles (rad), a finite pixel and a positive depth (mm)",
                i + 1,
                v.q.len(),
                v.pixel,
                v.depth_mm
            )));
        }
    }
    let board: Vec<BoardCorner> = corners
        .iter()
        .filter(|(w, p)| w.iter().chain(p).all(|x| x.is_finite()))
        .copied()
        .collect();
    if board.len() < 12 {
        return Err(VisionError::Unseen(format!(
            "{} board corners: calibrate from the tags first (calib.from_tags, 3 tags or more)",
            board.len()
        )));
    }
    let base = robot.sag().cloned().unwrap_or(SagModel {
        compliance: vec![0.0; n],
        offsets: vec![0.0; n],
        link_masses_kg: vec![0.0; n],
        tool_mass_kg: 0.0,
    });
    let problem = Problem {
        robot,
        base,
        k,
        camera,
        board: &board,
        point: Vector3::from(point_in_tool),
    };
    let all: Vec<&FixtureView> = views.iter().collect();
    let zero = DVector::zeros(CAMERA + 2 * n);
    let p = problem.solve(&all, zero.clone(), 40);
    let residuals_mm: Vec<f64> = views.iter().map(|v| problem.error_mm(&p, v)).collect();
    let before: Vec<f64> = views.iter().map(|v| problem.error_mm(&zero, v)).collect();
    let leave_out = leave_one_out(&problem, views, &p);
    let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let c = problem.camera_of(&p);
    let r = problem.residuals(&all, &p, &RefCell::new((Vec::new(), Vec::new())));
    let nb = 2 * board.len();
    let board_rms_px = SIGMA_PX * (r.rows(0, nb).norm_squared() / nb as f64).sqrt();
    let (mut px, mut depth) = (0.0, 0.0);
    for i in 0..views.len() {
        px += r[nb + 3 * i].powi(2) + r[nb + 3 * i + 1].powi(2);
        depth += r[nb + 3 * i + 2].powi(2);
    }
    let nv = views.len() as f64;
    let moved = c.world_to_camera().mul(&camera.world_to_camera().inverse());
    Ok(VolumeFit {
        sag: SagFit {
            model: problem.sag_of(&p),
            point_in_tool,
            before_rms_mm: rms(&before),
            before_max_mm: before.iter().copied().fold(0.0, f64::max),
            rms_mm: rms(&residuals_mm),
            max_mm: residuals_mm.iter().copied().fold(0.0, f64::max),
            leave_out_rms_mm: rms(&leave_out),
            residuals_mm,
            poses: views.len(),
            depth_scale: p[6],
        },
        camera: c,
        camera_shift_mm: (c.position() - camera.position()).norm(),
        camera_turn_mrad: crate::kin::pose::rotation_angle(&moved.r) * 1000.0,
        depth_scale: p[6],
        board_rms_px,
        fixture_rms_px: SIGMA_PX * (px / (2.0 * nv)).sqrt(),
        depth_rms_mm: SIGMA_DEPTH_MM * (depth / nv).sqrt(),
    })
}

/// Each view's error (mm) under a fit made without it, started from the full fit `p`; on
/// every core (the fits are independent).
fn leave_one_out(problem: &Problem, views: &[FixtureView], p: &DVector<f64>) -> Vec<f64> {
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(views.len());
    let chunk = views.len().div_ceil(threads.max(1));
    let mut out = vec![f64::NAN; views.len()];
    std::thread::scope(|sc| {
        for (c, slot) in out.chunks_mut(chunk).enumerate() {
            sc.spawn(move || {
                for (j, e) in slot.iter_mut().enumerate() {
                    let k = c * chunk + j;
                    let rest: Vec<&FixtureView> = views
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| *i != k)
                        .map(|(_, v)| v)
                        .collect();
                    let pk = problem.solve(&rest, p.clone(), 6);
                    *e = problem.error_mm(&pk, &views[k]);
                }
            });
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::workcell::load_workcell;
    use crate::kin::load::load_robot;
    use rand::{Rng, SeedableRng};

    /// The stock camera, the board's tag corners as it sees them (with `px` of noise), and the
    /// fixture on an arm sagging as `truth` says at poses over the board at three heights, read
    /// by a camera whose depth above the board is off by `scale` and whose pixels and depth
    /// have `px` and `mm` of noise.
    fn scene(
        robot: &RobotModel,
        truth: &SagModel,
        camera: &CameraPose,
        scale: f64,
        px: f64,
        mm: f64,
    ) -> (Vec<BoardCorner>, Vec<FixtureView>) {
        let w = load_workcell("workcell").unwrap();
        let mut rng = rand::rngs::SmallRng::seed_from_u64(3);
        let mut jitter = |s: f64| (rng.random::<f64>() - 0.5) * 2.0 * s;
        let mut corners = Vec::new();
        for t in &w.tags {
            for c in t.corners() {
                let (u, v, _) = project(&w.intrinsics, camera, &c).unwrap();
                corners.push(([c.x, c.y, c.z], [u + jitter(px), v + jitter(px)]));
            }
        }
        let point = Vector3::new(60.0, 0.0, 0.0);
        let mut views = Vec::new();
        for z in [60.0, 150.0, 250.0] {
            for (x, y) in [
                (150.0, -200.0),
                (250.0, 0.0),
                (330.0, 150.0),
                (200.0, 250.0),
                (380.0, -60.0),
                (120.0, 60.0),
            ] {
                for pitch in [0.0, 0.3] {
                    let target = crate::kin::Pose {
                        x,
                        y,
                        z,
                        roll: std::f64::consts::PI,
                        pitch,
                        yaw: 0.4,
                    }
                    .to_frame();
                    let Ok(sols) = robot.ik(
                        &target,
                        crate::kin::EndPoint::Tool,
                        robot.pose("home").unwrap().as_slice(),
                    ) else {
                        continue;
                    };
                    let q = sols.best().unwrap().to_vec();
                    let real = sag_fit::predict(robot, truth, &q, &point);
                    let (u, v, zc) = project(&w.intrinsics, camera, &real).unwrap();
                    let zb = board_depth(&w.intrinsics, camera, u, v).unwrap().0;
                    views.push(FixtureView {
                        q,
                        pixel: [u + jitter(px), v + jitter(px)],
                        depth_mm: zc + scale * (zc - zb) + jitter(mm),
                    });
                }
            }
        }
        (corners, views)
    }

    #[test]
    fn the_joint_fit_recovers_the_camera_the_depth_scale_and_the_sag() {
        let robot = load_robot("lite6").unwrap();
        let w = load_workcell("workcell").unwrap();
        let truth = SagModel {
            offsets: vec![0.0, 0.002, -0.001, 0.0, 0.0015, 0.0],
            ..robot.sag().unwrap().clone()
        };
        let (corners, views) = scene(&robot, &truth, &w.camera, 0.004, 0.3, 0.5);
        assert!(views.len() >= 30, "{} poses", views.len());
        // The tags' solve is a little off: 2 mm and 2 mrad.
        let r = Rotation3::new(Vector3::new(0.002, -0.001, 0.0005)).into_inner();
        let w2c = w.camera.world_to_camera();
        let start = CameraPose::from_world_to_camera(Frame::new(
            r * w2c.r,
            r * w2c.p + Vector3::new(1.5, -1.0, 0.8),
        ));
        let f = fit(
            &robot,
            &w.intrinsics,
            &start,
            &corners,
            &views,
            [60.0, 0.0, 0.0],
        )
        .unwrap();
        eprintln!(
            "{} poses: before {:.2} / {:.2} mm, fit {:.2} / {:.2} mm, left out {:.2} mm; camera moved {:.2} mm {:.2} mrad; s {:.5}; board {:.2} px, fixture {:.2} px, depth {:.2} mm",
            f.sag.poses,
            f.sag.before_rms_mm,
            f.sag.before_max_mm,
            f.sag.rms_mm,
            f.sag.max_mm,
            f.sag.leave_out_rms_mm,
            f.camera_shift_mm,
            f.camera_turn_mrad,
            f.depth_scale,
            f.board_rms_px,
            f.fixture_rms_px,
            f.depth_rms_mm
        );
        assert!(f.sag.before_rms_mm > 2.0);
        assert!(f.sag.rms_mm < 0.5 && f.sag.leave_out_rms_mm < 0.6, "{f:?}");
        // The camera back where it is, the scale found.
        let off = f.camera.position() - w.camera.position();
        let turn = crate::kin::pose::rotation_angle_between(
            &f.camera.world_to_camera().r,
            &w.camera.world_to_camera().r,
        );
        eprintln!(
            "camera {:.2?} mm, {:.3} mrad from the truth",
            off.as_slice(),
            turn * 1000.0
        );
        // From 2 mm and 2.2 mrad off to within 1 mm and 1 mrad (16 corners with 0.3 px of
        // noise and the fixture's views pin it no better).
        assert!(off.norm() < 1.0 && turn < 1e-3, "{off:?} {turn}");
        assert!((f.depth_scale - 0.004).abs() < 0.001, "{}", f.depth_scale);
        // It predicts the tool at a pose it never saw.
        let target = crate::kin::Pose {
            x: 300.0,
            y: -250.0,
            z: 100.0,
            roll: std::f64::consts::PI,
            pitch: 0.0,
            yaw: 0.0,
        }
        .to_frame();
        let q = robot
            .ik(
                &target,
                crate::kin::EndPoint::Tool,
                robot.pose("home").unwrap().as_slice(),
            )
            .unwrap();
        let q = q.best().unwrap();
        let real = truth.real_tool(&robot, q.as_slice(), 0.0).unwrap().p;
        let predicted = f.sag.model.real_tool(&robot, q.as_slice(), 0.0).unwrap().p;
        assert!(
            (real - predicted).norm() < 0.5,
            "{} mm",
            (real - predicted).norm()
        );
    }

    #[test]
    fn too_few_poses_or_bad_numbers_are_refused_with_what_to_give() {
        let robot = load_robot("lite6").unwrap();
        let w = load_workcell("workcell").unwrap();
        let (corners, mut views) = scene(&robot, robot.sag().unwrap(), &w.camera, 0.0, 0.0, 0.0);
        let e = fit(
            &robot,
            &w.intrinsics,
            &w.camera,
            &corners,
            &views[..5],
            [60.0, 0.0, 0.0],
        );
        let e = e.unwrap_err();
        assert!(matches!(e, VisionError::Unseen(_)) && e.to_string().contains("at least 12"));
        views[3].depth_mm = f64::NAN;
        let e = fit(
            &robot,
            &w.intrinsics,
            &w.camera,
            &corners,
            &views,
            [60.0, 0.0, 0.0],
        );
        let e = e.unwrap_err();
        assert!(matches!(e, VisionError::Input(_)) && e.to_string().contains("pose 4"));
        views[3].depth_mm = 900.0;
        let e = fit(
            &robot,
            &w.intrinsics,
            &w.camera,
            &corners[..4],
            &views,
            [60.0, 0.0, 0.0],
        );
        let e = e.unwrap_err();
        assert!(matches!(e, VisionError::Unseen(_)) && e.to_string().contains("calib.from_tags"));
    }
}

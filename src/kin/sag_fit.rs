//! Fitting the arm's sag model from the arm itself: the commanded joints of many poses and
//! where a point fixed to the tool (the tagged fixture's centre) was measured in the world.
//!
//! The model is [`super::sag::SagModel`]'s: a zero offset and a compliance per joint, with the
//! link masses of the robot config held fixed. Damped Gauss–Newton (Levenberg–Marquardt) on the
//! measured points, a small pull of every parameter toward zero (so a parameter the poses cannot
//! see, such as the base joint's compliance, stays at zero instead of wandering), and a
//! leave-one-out error: each pose predicted by a fit without it.

use super::RobotModel;
use super::sag::SagModel;
use nalgebra::{DMatrix, DVector, Vector3};

/// One pose of the fit: what the arm was told and where the tool-fixed point was seen (mm).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Observation {
    /// The commanded joints (rad).
    pub q: Vec<f64>,
    /// The measured point in the world (mm).
    pub seen: [f64; 3],
}

/// The fit and how well it explains the poses.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SagFit {
    /// The fitted model.
    pub model: SagModel,
    /// The point's offset in the tool frame (mm).
    pub point_in_tool: [f64; 3],
    /// RMS and largest distance (mm) between the seen points and the nominal FK's (no model).
    pub before_rms_mm: f64,
    /// The largest of those (mm).
    pub before_max_mm: f64,
    /// RMS distance (mm) between the seen points and the fitted model's prediction.
    pub rms_mm: f64,
    /// The largest of those (mm).
    pub max_mm: f64,
    /// RMS distance (mm) of each pose from a fit made without it.
    pub leave_out_rms_mm: f64,
    /// Each pose's distance from the fit (mm), in order.
    pub residuals_mm: Vec<f64>,
    /// Poses used.
    pub poses: usize,
}

/// The fewest poses a fit takes.
pub const MIN_POSES: usize = 12;

/// How strongly each parameter is pulled toward zero, relative to a millimetre of residual:
/// a millimetre per this much offset (rad) or compliance (rad/(N·m)).
const PRIOR_SCALE: f64 = 0.05;

/// Where the tool-fixed point is (mm, world) for commanded joints `q` under `model`.
fn predict(robot: &RobotModel, model: &SagModel, q: &[f64], point: &Vector3<f64>) -> Vector3<f64> {
    match model.real_tool(robot, q, 0.0) {
        Ok(t) => t.apply(point),
        Err(_) => Vector3::repeat(f64::NAN),
    }
}

/// The model with parameters `p` (offsets then compliances) on the robot's masses.
fn with_params(base: &SagModel, p: &DVector<f64>, n: usize) -> SagModel {
    SagModel {
        offsets: (0..n).map(|i| p[i]).collect(),
        compliance: (0..n).map(|i| p[n + i].max(0.0)).collect(),
        ..base.clone()
    }
}

/// Levenberg–Marquardt over `obs` from `start`; returns the parameters.
fn solve(
    robot: &RobotModel,
    base: &SagModel,
    obs: &[Observation],
    point: &Vector3<f64>,
    start: DVector<f64>,
    iterations: usize,
) -> DVector<f64> {
    let n = robot.joints();
    let np = 2 * n;
    let residuals = |p: &DVector<f64>| -> DVector<f64> {
        let m = with_params(base, p, n);
        let mut r = DVector::zeros(3 * obs.len() + np);
        for (k, o) in obs.iter().enumerate() {
            let e = predict(robot, &m, &o.q, point) - Vector3::from(o.seen);
            for a in 0..3 {
                r[3 * k + a] = e[a];
            }
        }
        for i in 0..np {
            r[3 * obs.len() + i] = p[i] / PRIOR_SCALE;
        }
        r
    };
    let mut p = start;
    let mut r = residuals(&p);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    for _ in 0..iterations {
        // Numeric Jacobian, central differences.
        let mut j = DMatrix::zeros(r.len(), np);
        for i in 0..np {
            let h = 1e-7;
            let (mut a, mut b) = (p.clone(), p.clone());
            a[i] += h;
            b[i] -= h;
            let d = (residuals(&a) - residuals(&b)) / (2.0 * h);
            j.set_column(i, &d);
        }
        let jt = j.transpose();
        let jtj = &jt * &j;
        let g = &jt * &r;
        let mut improved = false;
        for _ in 0..8 {
            let mut a = jtj.clone();
            for i in 0..np {
                a[(i, i)] += lambda * (1.0 + jtj[(i, i)]);
            }
            let Some(step) = a.lu().solve(&(-&g)) else {
                lambda *= 10.0;
                continue;
            };
            let next = &p + &step;
            let rn = residuals(&next);
            let cn = rn.norm_squared();
            if cn.is_finite() && cn < cost {
                p = next;
                r = rn;
                lambda = (lambda / 3.0).max(1e-9);
                improved = cost - cn > 1e-12 * cost.max(1.0);
                cost = cn;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    p
}

/// Fits the sag model of `robot` (its link masses; offsets and compliances fitted) to `obs`,
/// with the measured point `point_in_tool` mm from the tool point in the tool frame.
pub fn fit(
    robot: &RobotModel,
    obs: &[Observation],
    point_in_tool: [f64; 3],
) -> Result<SagFit, String> {
    let n = robot.joints();
    if obs.len() < MIN_POSES {
        return Err(format!(
            "{} poses: a sag fit needs at least {MIN_POSES} (30 or more, spread over the reach and heights, give a good one)",
            obs.len()
        ));
    }
    for (k, o) in obs.iter().enumerate() {
        if o.q.len() != n || !o.q.iter().chain(&o.seen).all(|v| v.is_finite()) {
            return Err(format!(
                "pose {}: {} joints and the point {:?}: give {n} finite joint angles (rad) and a finite point (mm)",
                k + 1,
                o.q.len(),
                o.seen
            ));
        }
    }
    let base = robot.sag().cloned().unwrap_or(SagModel {
        compliance: vec![0.0; n],
        offsets: vec![0.0; n],
        link_masses_kg: vec![0.0; n],
        tool_mass_kg: 0.0,
    });
    let point = Vector3::from(point_in_tool);
    let zero = DVector::zeros(2 * n);
    let p = solve(robot, &base, obs, &point, zero.clone(), 40);
    let model = with_params(&base, &p, n);
    let stiff = with_params(&base, &zero, n);
    let dist = |m: &SagModel, o: &Observation| {
        (predict(robot, m, &o.q, &point) - Vector3::from(o.seen)).norm()
    };
    let residuals_mm: Vec<f64> = obs.iter().map(|o| dist(&model, o)).collect();
    let before: Vec<f64> = obs.iter().map(|o| dist(&stiff, o)).collect();
    let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let leave_out: Vec<f64> = (0..obs.len())
        .map(|k| {
            let rest: Vec<Observation> = obs
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, o)| o.clone())
                .collect();
            let pk = solve(robot, &base, &rest, &point, p.clone(), 8);
            dist(&with_params(&base, &pk, n), &obs[k])
        })
        .collect();
    Ok(SagFit {
        before_rms_mm: rms(&before),
        before_max_mm: before.iter().copied().fold(0.0, f64::max),
        rms_mm: rms(&residuals_mm),
        max_mm: residuals_mm.iter().copied().fold(0.0, f64::max),
        leave_out_rms_mm: rms(&leave_out),
        residuals_mm,
        poses: obs.len(),
        model,
        point_in_tool,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::arm::load_robot;
    use rand::{Rng, SeedableRng};

    /// Poses over the board at three heights, the tool down, and where a camera with `noise` mm
    /// of error sees the fixture's centre on the sagging arm.
    fn poses(robot: &RobotModel, truth: &SagModel, noise: f64) -> Vec<Observation> {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(3);
        let point = Vector3::new(60.0, 0.0, 0.0);
        let mut out = Vec::new();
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
                    let p = predict(robot, truth, &q, &point);
                    let e = Vector3::new(
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() - 0.5,
                    ) * (2.0 * noise);
                    out.push(Observation {
                        q,
                        seen: (p + e).into(),
                    });
                }
            }
        }
        out
    }

    #[test]
    fn the_fit_recovers_the_arms_sag_from_measured_points() {
        let robot = load_robot("lite6").unwrap();
        let truth = SagModel {
            offsets: vec![0.0, 0.002, -0.001, 0.0, 0.0015, 0.0],
            ..robot.sag().unwrap().clone()
        };
        let obs = poses(&robot, &truth, 0.3);
        assert!(obs.len() >= 30, "{} poses", obs.len());
        let f = fit(&robot, &obs, [60.0, 0.0, 0.0]).unwrap();
        eprintln!(
            "{} poses: before {:.2} / {:.2} mm, fit {:.2} / {:.2} mm, leave-out {:.2} mm",
            f.poses, f.before_rms_mm, f.before_max_mm, f.rms_mm, f.max_mm, f.leave_out_rms_mm
        );
        assert!(f.before_rms_mm > 2.0);
        assert!(f.rms_mm < 0.4 && f.leave_out_rms_mm < 0.6, "{f:?}");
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
        let predicted = f.model.real_tool(&robot, q.as_slice(), 0.0).unwrap().p;
        assert!(
            (real - predicted).norm() < 0.5,
            "{} mm",
            (real - predicted).norm()
        );
        assert!(
            fit(&robot, &obs[..5], [60.0, 0.0, 0.0])
                .unwrap_err()
                .contains("at least 12")
        );
    }
}

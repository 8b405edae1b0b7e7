//! Numeric IK: Levenberg–Marquardt (damped least squares) on the PoX Jacobian, joint limits
//! enforced by projection, with a rotation weight in mm per rad (the lab uses 200).
//!
//! It works for any chain; the closed form is preferred where the geometry admits it. A local
//! method can stall against a joint limit or in a singular region, so after the seed (and the
//! seed with the base turned toward the target) it restarts from a fixed, deterministic set of
//! configurations spread over the limits: the same call always gives the same answer.

use super::ik_error::IkError;
use super::model::{EndPoint, RobotModel};
use super::pose::{Frame, rotation_log};
use super::{Joints, JointsError, MAX_JOINTS};
use nalgebra::{SMatrix, SVector, Vector3};
use rand::{Rng, SeedableRng};

type Vec6 = SVector<f64, 6>;
type VecN = SVector<f64, MAX_JOINTS>;
type MatN = SMatrix<f64, MAX_JOINTS, MAX_JOINTS>;

/// Settings for [`solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NumericOptions {
    /// Iterations allowed per start.
    pub max_iterations: usize,
    /// Extra starts after the seed ones.
    pub restarts: usize,
    /// Weight of orientation error against position error (mm per rad).
    pub rotation_weight: f64,
    /// Success when the position error is below this (mm)...
    pub position_tolerance: f64,
    /// ...and the orientation error below this (rad).
    pub rotation_tolerance: f64,
}

impl Default for NumericOptions {
    fn default() -> Self {
        NumericOptions {
            max_iterations: 100,
            restarts: 32,
            rotation_weight: 200.0,
            position_tolerance: 1e-6,
            rotation_tolerance: 1e-9,
        }
    }
}

/// Residual at the tool point: position (mm) and weighted rotation vector (mm).
struct Residual {
    e: Vec6,
    position: f64,
    rotation: f64,
}

fn residual(current: &Frame, target: &Frame, point: &Vector3<f64>, w: f64) -> Residual {
    let dp = target.apply(point) - current.apply(point);
    let dr = rotation_log(&(target.r * current.r.transpose()));
    let mut e = Vec6::zeros();
    e.fixed_rows_mut::<3>(0).copy_from(&dp);
    e.fixed_rows_mut::<3>(3).copy_from(&(dr * w));
    Residual {
        e,
        position: dp.norm(),
        rotation: dr.norm(),
    }
}

/// Finds joint angles (rad) within the limits that put `at` on `target`, starting from `seed`.
pub fn solve(
    model: &RobotModel,
    target: &Frame,
    at: EndPoint,
    seed: &[f64],
    options: &NumericOptions,
) -> Result<Joints, IkError> {
    let n = model.joints();
    JointsError::check(seed, n)?;
    if target
        .r
        .iter()
        .chain(target.p.iter())
        .any(|x| !x.is_finite())
    {
        return Err(IkError::BadTarget(format!("{:?}", target.p)));
    }
    let flange_target = model.flange_for(target, at);
    if let Some(err) = super::wrist_reach::reach_error(model, &flange_target) {
        return Err(err);
    }
    let point = match at {
        EndPoint::Flange => Vector3::zeros(),
        EndPoint::Tool => model.tool().p,
    };

    let clamped_seed = clamp(model, seed);
    // The seed with the base turned toward the target: the usual first move of a person.
    let turned = || {
        let azimuth = flange_target.p.y.atan2(flange_target.p.x);
        let mut turned = clamped_seed;
        let q0 = model.pox().fk_unchecked(&clamped_seed).p;
        let delta = azimuth - q0.y.atan2(q0.x);
        turned.as_mut_slice()[0] += super::pose::wrap_pi(delta);
        clamp(model, &turned)
    };
    // The restarts, the same fixed sequence every call, drawn only when a start before them
    // failed: most targets converge from the seed, and seeding the generator and drawing 32
    // starts up front cost more than that first descent.
    let mut rng = None;
    let mut restart = || {
        let rng = rng.get_or_insert_with(|| rand::rngs::StdRng::seed_from_u64(0x00a7_1ab5));
        let mut q = Joints::zeros(n);
        for (v, lim) in q.as_mut_slice().iter_mut().zip(model.limits()) {
            *v = rng.random_range(lim.min..=lim.max);
        }
        q
    };
    let starts = 2 + options.restarts;

    let mut iterations = 0;
    let mut best = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for k in 0..starts {
        let start = match k {
            0 => clamped_seed,
            1 => turned(),
            _ => restart(),
        };
        let (q, res, used) = descend(model, &flange_target, &point, &start, options);
        iterations += used;
        if res.position <= options.position_tolerance && res.rotation <= options.rotation_tolerance
        {
            return Ok(q);
        }
        let cost = res.e.norm();
        if cost < best.0 {
            best = (cost, res.position, res.rotation);
        }
    }
    Err(IkError::NotConverged {
        iterations,
        starts,
        position_mm: best.1,
        rotation_deg: best.2.to_degrees(),
    })
}

/// One damped Gauss–Newton step from `q` that respects the joint limits: a joint sitting on a
/// limit that the step would push further out is held there and the step is recomputed for
/// the others (an active set), so the free joints still get a full Gauss–Newton step instead
/// of a clamped, distorted one. `None` if the damped system is not positive definite.
fn bounded_step(
    model: &RobotModel,
    q: &Joints,
    jw: &SMatrix<f64, 6, MAX_JOINTS>,
    e: &Vec6,
    lambda: f64,
) -> Option<Joints> {
    let n = model.joints();
    let mut held = [false; MAX_JOINTS];
    for _ in 0..=n {
        let mut j = *jw;
        for (i, h) in held.iter().enumerate() {
            if *h {
                j.column_mut(i).fill(0.0);
            }
        }
        let h: MatN = j.transpose() * j;
        let g: VecN = j.transpose() * e;
        let mut a = h;
        for i in 0..MAX_JOINTS {
            a[(i, i)] += lambda * (h[(i, i)] + 1e-6);
        }
        let step = a.cholesky()?.solve(&g);
        let mut newly_held = false;
        let mut trial = *q;
        for (i, v) in trial.as_mut_slice().iter_mut().enumerate() {
            let lim = model.limits()[i];
            let next = *v + step[i];
            if !held[i] && ((*v <= lim.min && next < lim.min) || (*v >= lim.max && next > lim.max))
            {
                held[i] = true;
                newly_held = true;
            }
            *v = next.clamp(lim.min, lim.max);
        }
        if !newly_held {
            return Some(trial);
        }
    }
    None
}

/// A few damped Newton steps from a closed-form branch whose subproblems were near a double
/// root (J5 ≈ 0, full stretch), where the square root leaves only half the digits: one or two
/// steps restore full precision. `None` if it does not reach the tolerances.
pub(crate) fn polish(model: &RobotModel, flange_target: &Frame, q: &Joints) -> Option<Joints> {
    let options = NumericOptions {
        max_iterations: 8,
        ..NumericOptions::default()
    };
    let (out, res, _) = descend(model, flange_target, &Vector3::zeros(), q, &options);
    (res.position <= options.position_tolerance && res.rotation <= options.rotation_tolerance)
        .then_some(out)
}

fn clamp(model: &RobotModel, q: &[f64]) -> Joints {
    let mut out = Joints::zeros(q.len());
    for ((o, &v), lim) in out.as_mut_slice().iter_mut().zip(q).zip(model.limits()) {
        *o = v.clamp(lim.min, lim.max);
    }
    out
}

/// One Levenberg–Marquardt descent from `start`; returns where it ended, its residual and the
/// iterations used.
fn descend(
    model: &RobotModel,
    target: &Frame,
    point: &Vector3<f64>,
    start: &Joints,
    options: &NumericOptions,
) -> (Joints, Residual, usize) {
    let w = options.rotation_weight;
    let pox = model.pox();
    let mut q = *start;
    let (frame, mut jac) = pox.fk_with_jacobian(&q, point);
    let mut res = residual(&frame, target, point, w);
    let mut cost = res.e.norm_squared();
    let mut lambda = 1e-3;
    for it in 0..options.max_iterations {
        if res.position <= options.position_tolerance && res.rotation <= options.rotation_tolerance
        {
            return (q, res, it);
        }
        let mut jw = jac;
        for mut col in jw.column_iter_mut() {
            for r in 3..6 {
                col[r] *= w;
            }
        }
        let mut accepted = false;
        while lambda < 1e10 {
            let Some(trial) = bounded_step(model, &q, &jw, &res.e, lambda) else {
                lambda *= 10.0;
                continue;
            };
            let (f2, j2) = pox.fk_with_jacobian(&trial, point);
            let r2 = residual(&f2, target, point, w);
            let c2 = r2.e.norm_squared();
            if c2 < cost {
                q = trial;
                jac = j2;
                res = r2;
                cost = c2;
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                break;
            }
            lambda *= 4.0;
        }
        if !accepted {
            // Stalled (a limit or a local minimum): give up on this start.
            return (q, res, it + 1);
        }
    }
    (q, res, options.max_iterations)
}

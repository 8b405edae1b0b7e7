//! Closed-form inverse kinematics from Paden–Kahan subproblems on the PoX screws.
//!
//! Two geometries are recognised from the screws themselves, so a recalibrated config keeps
//! working as long as its shape holds:
//! - **spherical wrist 6R** (the Lite 6): axes 1 and 2 intersect, axes 4, 5, 6 meet in one
//!   point. Up to 8 branches: 2 elbows (subproblem 3) × 2 shoulders (subproblem 2 on axes 1–2)
//!   × 2 wrists (subproblem 2 on axes 4–5), then axis 6 by subproblem 1.
//! - **planar 5R** (the RX200): axes 2, 3, 4 parallel and perpendicular to axis 1, axes 4 and 5
//!   meet. Up to 4 branches: base forward/reverse × elbow up/down. The pose must be one a 5-DOF
//!   arm can take: [`planar5_pose`] builds it from position, gripper pitch and wrist rotation.
//!
//! Every branch is wrapped into the joint limits (continuous joints take the representative
//! nearest the seed), checked by FK, de-duplicated, and ordered by distance to the seed.

pub use super::ik_error::IkError;
use super::model::{EndPoint, LimitViolation, RobotModel};
use super::numeric::NumericOptions;
use super::pose::{Frame, Pose};
use super::pox::PoxChain;
pub use super::structure::IkStructure;
use super::subproblems::{Angles, REACH_SLACK, Turn, rotate_onto, to_distance, two_axes};
pub use super::wrist_reach::reach_error;
use super::wrist_reach::reach_range;
use super::{Joints, JointsError, MAX_JOINTS, numeric};
use nalgebra::Vector3;
use std::f64::consts::TAU;

/// The most branches any supported geometry has.
pub const MAX_SOLUTIONS: usize = 8;

/// How far (rad) a solution may sit past a limit and still be clamped onto it: rounding, not motion.
pub const LIMIT_SLACK: f64 = 1e-9;

/// A returned solution must reproduce the target within this (mm)...
pub const VERIFY_POSITION_MM: f64 = 1e-6;
/// ...and this (rad).
pub const VERIFY_ROTATION_RAD: f64 = 1e-9;

/// Up to [`MAX_SOLUTIONS`] joint vectors, inline.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct IkSolutions {
    n: usize,
    sols: [Joints; MAX_SOLUTIONS],
}

impl IkSolutions {
    /// One solution.
    pub fn single(q: Joints) -> IkSolutions {
        let mut s = IkSolutions::default();
        s.sols[0] = q;
        s.n = 1;
        s
    }

    /// The solutions, nearest the seed first.
    pub fn as_slice(&self) -> &[Joints] {
        &self.sols[..self.n]
    }

    /// Number of solutions.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when empty (never returned by the solvers: they return an error instead).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The solution nearest the seed.
    pub fn best(&self) -> Option<&Joints> {
        self.as_slice().first()
    }

    fn push(&mut self, q: Joints) {
        if self.n < MAX_SOLUTIONS {
            self.sols[self.n] = q;
            self.n += 1;
        }
    }
}

/// The full pose a 5-DOF planar arm takes for a tool position (mm), gripper pitch (rad,
/// positive pointing down, π/2 straight down) and wrist rotation about the approach axis (rad):
/// yaw is set by the position, `atan2(y, x)`.
pub fn planar5_pose(x: f64, y: f64, z: f64, pitch: f64, wrist_rotate: f64) -> Frame {
    let yaw = if x == 0.0 && y == 0.0 {
        0.0
    } else {
        y.atan2(x)
    };
    Pose {
        x,
        y,
        z,
        roll: wrist_rotate,
        pitch,
        yaw,
    }
    .to_frame()
}

/// All closed-form solutions for `target` at `at`, nearest `seed` first.
pub fn solve(
    model: &RobotModel,
    target: &Frame,
    at: EndPoint,
    seed: &[f64],
) -> Result<IkSolutions, IkError> {
    solve_within(model, target, at, seed, None)
}

/// [`solve`], accepting a branch that misses `target` by up to `tolerance` (mm, rad) instead
/// of only exact ones: a 5-joint arm's nearest configuration to an orientation it cannot take
/// exactly (what a straight line between two of its poses passes through). `None` is exact.
pub fn solve_within(
    model: &RobotModel,
    target: &Frame,
    at: EndPoint,
    seed: &[f64],
    tolerance: Option<(f64, f64)>,
) -> Result<IkSolutions, IkError> {
    JointsError::check(seed, model.joints())?;
    if target
        .r
        .iter()
        .chain(target.p.iter())
        .any(|x| !x.is_finite())
    {
        return Err(IkError::BadTarget(format!("{:?}", target.p)));
    }
    let flange = model.flange_for(target, at);
    let mut raw = [Branch::default(); MAX_SOLUTIONS];
    let count = match *model.ik_structure() {
        IkStructure::SphericalWrist {
            shoulder,
            wrist,
            flip,
        } => spherical_wrist(
            model.pox(),
            &flange,
            &shoulder,
            &wrist,
            flip,
            seed[0],
            &mut raw,
        )?,
        IkStructure::Planar5 { wrist } => planar5(model.pox(), &flange, &wrist, &mut raw)?,
        IkStructure::None => {
            return Err(IkError::NoClosedForm(format!(
                "{}: the axes do not form a spherical-wrist 6R or planar 5R arm",
                model.name()
            )));
        }
    };
    finish(model, &flange, &raw[..count], seed, tolerance)
}

/// One raw solution: the angles and the flange frame they compose to (the product of the
/// same exponentials the subproblems used, so verifying costs two frame products, not an FK).
#[derive(Clone, Copy, Debug, Default)]
struct Branch {
    q: [f64; MAX_JOINTS],
    reached: Frame,
}

/// Wraps, filters by limits, verifies, de-duplicates and orders raw branches.
fn finish(
    model: &RobotModel,
    flange: &Frame,
    raw: &[Branch],
    seed: &[f64],
    tolerance: Option<(f64, f64)>,
) -> Result<IkSolutions, IkError> {
    let n = model.joints();
    let mut out = IkSolutions::default();
    let mut first_violation = None;
    let mut failed_verification = None;
    for branch in raw {
        // Verify before wrapping: whole turns do not change FK, and a branch that misses the
        // target must be reported as such, not as a limit problem.
        let got = branch.reached;
        let dp = (got.p - flange.p).norm();
        // |R_a − R_b|_F = 2√2·sin(θ/2) exactly, so this is the rotation angle without trig.
        let dr = 2.0
            * ((got.r - flange.r).norm() / (2.0 * std::f64::consts::SQRT_2))
                .min(1.0)
                .asin();
        let scale = 1.0 + flange.p.norm() * 1e-3;
        let verified = match tolerance {
            Some((mm, rad)) => {
                dp <= mm.max(VERIFY_POSITION_MM * scale) && dr <= rad.max(VERIFY_ROTATION_RAD)
            }
            None => dp <= VERIFY_POSITION_MM * scale && dr <= VERIFY_ROTATION_RAD,
        };
        let wrapped = wrap_angles(model, &branch.q[..n], seed);
        let q = match (verified, wrapped) {
            (true, Ok(q)) => q,
            (true, Err(v)) => {
                first_violation.get_or_insert(v);
                continue;
            }
            // Close but rounding-limited (a subproblem near its double root): polish it.
            (false, Ok(q)) if dp < 1e-3 && dr < 1e-6 => match numeric::polish(model, flange, &q) {
                Some(q) => q,
                None => {
                    failed_verification.get_or_insert((dp, dr));
                    continue;
                }
            },
            (false, _) => {
                failed_verification.get_or_insert((dp, dr));
                continue;
            }
        };
        let duplicate = out
            .as_slice()
            .iter()
            .any(|s| s.iter().zip(q.iter()).all(|(a, b)| (a - b).abs() < 1e-9));
        if !duplicate {
            out.push(q);
        }
    }
    if out.is_empty() {
        if let Some((joint, value)) = first_violation {
            return Err(IkError::JointLimits(model.violation(joint, value)));
        }
        if let Some((dp, dr)) = failed_verification {
            return Err(if n < 6 {
                IkError::Orientation(format!(
                    "the nearest configuration misses it by {dp:.3} mm and {:.3}°: a {n}-joint arm cannot take every orientation",
                    dr.to_degrees()
                ))
            } else {
                IkError::Singular(format!(
                    "the closed form misses the target by {dp:.3e} mm and {dr:.3e} rad here; try the numeric solver"
                ))
            });
        }
        return Err(IkError::Singular("no branch produced a solution".into()));
    }
    // Order by squared distance to the seed, each distance computed once.
    let mut keyed = [(0.0, Joints::default()); MAX_SOLUTIONS];
    for (k, q) in keyed.iter_mut().zip(out.as_slice()) {
        *k = (q.iter().zip(seed).map(|(a, b)| (a - b) * (a - b)).sum(), *q);
    }
    let keyed = &mut keyed[..out.n];
    keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (slot, (_, q)) in out.sols.iter_mut().zip(keyed.iter()) {
        *slot = *q;
    }
    Ok(out)
}

/// Moves each angle by whole turns into its limits (the turn nearest the seed when several
/// fit), clamping rounding-size overshoots; fails with the first joint that cannot fit.
pub fn wrap_into_limits(
    model: &RobotModel,
    q: &[f64],
    seed: &[f64],
) -> Result<Joints, LimitViolation> {
    wrap_angles(model, q, seed).map_err(|(joint, value)| model.violation(joint, value))
}

/// [`wrap_into_limits`] reporting the failing joint (0-based) and its angle, without building
/// the message (IK tries up to 8 branches and reports only one).
fn wrap_angles(model: &RobotModel, q: &[f64], seed: &[f64]) -> Result<Joints, (usize, f64)> {
    let mut out = Joints::zeros(q.len());
    for (i, ((&v, lim), &s)) in q.iter().zip(model.limits()).zip(seed).enumerate() {
        let (lo, hi) = (lim.min - LIMIT_SLACK, lim.max + LIMIT_SLACK);
        // The lowest representative at or above `lo` (angles come in within a few turns, so a
        // loop beats libm's floor/ceil, which are calls on baseline x86-64).
        let mut x = v;
        while x - TAU >= lo {
            x -= TAU;
        }
        while x < lo {
            x += TAU;
        }
        if x > hi {
            return Err((i, super::pose::wrap_pi(v)));
        }
        // Step up through the representatives in range toward the seed.
        while x + TAU <= hi && (x + TAU - s).abs() < (x - s).abs() {
            x += TAU;
        }
        out.as_mut_slice()[i] = x.clamp(lim.min, lim.max);
    }
    Ok(out)
}

fn unit_perpendicular(w: &Vector3<f64>) -> Vector3<f64> {
    let helper = if w.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    w.cross(&helper).normalize()
}

/// Lever length (mm) for the auxiliary points that subproblems 1 and 2 rotate.
const LEVER_MM: f64 = 100.0;

fn spherical_wrist(
    pox: &PoxChain,
    flange: &Frame,
    shoulder: &Vector3<f64>,
    wrist: &Vector3<f64>,
    flip: bool,
    seed_base: f64,
    out: &mut [Branch; MAX_SOLUTIONS],
) -> Result<usize, IkError> {
    let s = pox.screws();
    let (w1, w2, w3, w4, w5, w6) = (s[0].w, s[1].w, s[2].w, s[3].w, s[4].w, s[5].w);
    let p3 = s[2].point();
    // e1…e6 = G; the wrist centre is fixed by e4, e5, e6.
    let g = flange.mul(&pox.m().inverse());
    let pw = g.apply(wrist);
    let delta = (pw - shoulder).norm();
    let elbows = to_distance(&w3, &p3, wrist, shoulder, delta);
    if let Angles::None(_) = elbows {
        let (min, max) = reach_range(&w3, &p3, wrist, shoulder);
        return Err(IkError::OutOfReach {
            distance: delta,
            min,
            max,
        });
    }
    let p6 = wrist + w6 * LEVER_MM;
    let p_perp = wrist + unit_perpendicular(&w6) * LEVER_MM;
    // Wrist centre on the base axis: the base angle is free; keep the seed's.
    let rel = pw - shoulder;
    let base_free = (rel - w1 * w1.dot(&rel)).norm() <= 1e-9 * (1.0 + rel.norm());
    let mut count = 0;
    for th3 in elbows.iter().map(Turn::of) {
        let e3 = pox.exp_turn(2, &th3);
        let p_elbow = e3.apply(wrist);
        let (shoulders, ns) = if base_free {
            let th2 = rotate_onto(&w2, shoulder, &p_elbow, &pw);
            ([(Turn::of(seed_base), th2), (th2, th2)], 1)
        } else {
            match two_axes(&w1, &w2, shoulder, &p_elbow, &pw) {
                Ok(found) => found,
                Err(_) => continue,
            }
        };
        for &(th1, th2) in &shoulders[..ns] {
            let e123 = pox.exp_turn(0, &th1).mul(&pox.exp_turn(1, &th2)).mul(&e3);
            let h = e123.inverse().mul(&g); // = e4 e5 e6
            let Ok((wrists, nw)) = two_axes(&w4, &w5, wrist, &p6, &h.apply(&p6)) else {
                continue;
            };
            let solved = if flip { 1.min(nw) } else { nw };
            for &(th4, th5) in &wrists[..solved] {
                let e45 = pox.exp_turn(3, &th4).mul(&pox.exp_turn(4, &th5));
                let rest = e45.inverse().mul(&h); // = e6
                let th6 = rotate_onto(&w6, wrist, &p_perp, &rest.apply(&p_perp));
                let reached = e123.mul(&e45).mul(&pox.exp_turn(5, &th6)).mul(pox.m());
                let mut push = |q: [Turn; 6]| {
                    if count < MAX_SOLUTIONS {
                        out[count].q[..6].copy_from_slice(&q.map(|t| t.angle));
                        out[count].reached = reached;
                        count += 1;
                    }
                };
                push([th1, th2, th3, th4, th5, th6]);
                if flip {
                    // The same wrist rotation, flipped: Rz(a)Ry(b)Rz(c) = Rz(a+π)Ry(−b)Rz(c+π).
                    push([th1, th2, th3, th4.plus_pi(), th5.neg(), th6.plus_pi()]);
                }
            }
        }
    }
    if count == 0 {
        return Err(IkError::Singular(
            "the shoulder or wrist subproblem has no solution although the elbow reaches".into(),
        ));
    }
    Ok(count)
}

fn planar5(
    pox: &PoxChain,
    flange: &Frame,
    wrist: &Vector3<f64>,
    out: &mut [Branch; MAX_SOLUTIONS],
) -> Result<usize, IkError> {
    let s = pox.screws();
    let (w1, w2, w3, w4, w5) = (s[0].w, s[1].w, s[2].w, s[3].w, s[4].w);
    let (r1, r2, r3) = (s[0].point(), s[1].point(), s[2].point());
    let g = flange.mul(&pox.m().inverse());
    let pw = g.apply(wrist);
    // Base angle: joints 2–4 keep a point's component along w2, so e1⁻¹·pw must share the
    // wrist's: A cos θ1 + B sin θ1 + C = 0.
    let u = pw - r1;
    let a = w2.dot(&u);
    let b = w1.cross(&w2).dot(&u);
    let c = w2.dot(&(r1 - wrist));
    let rho = a.hypot(b);
    if rho < 1e-9 * (1.0 + u.norm()) {
        return Err(IkError::Singular(
            "the wrist point is on the base axis, so the base angle is undetermined".into(),
        ));
    }
    let ratio = -c / rho;
    if ratio.abs() > 1.0 + REACH_SLACK {
        return Err(IkError::OutOfReach {
            distance: rho,
            min: c.abs(),
            max: f64::INFINITY,
        });
    }
    let phi = b.atan2(a);
    let spread = ratio.clamp(-1.0, 1.0).acos();
    let bases: &[f64] = if spread == 0.0 {
        &[0.0]
    } else {
        &[spread, -spread]
    };
    let p_on5 = wrist + w5 * LEVER_MM;
    let p_on4 = wrist + w4 * LEVER_MM;
    let mut count = 0;
    let mut reach_miss = None;
    for &sp in bases {
        let th1 = phi + sp;
        let e1 = pox.exp(0, th1);
        let h1 = e1.inverse().mul(&g); // = e2 e3 e4 e5
        let p_target = h1.apply(wrist);
        let delta = (p_target - r2).norm();
        let elbows = to_distance(&w3, &r3, wrist, &r2, delta);
        if let Angles::None(_) = elbows {
            let (min, max) = reach_range(&w3, &r3, wrist, &r2);
            reach_miss.get_or_insert(IkError::OutOfReach {
                distance: delta,
                min,
                max,
            });
            continue;
        }
        for th3 in elbows.iter() {
            let e3 = pox.exp(2, th3);
            let th2 = rotate_onto(&w2, &r2, &e3.apply(wrist), &p_target);
            let e23 = pox.exp_turn(1, &th2).mul(&e3);
            let h4 = e23.inverse().mul(&h1); // = e4 e5
            let th4 = rotate_onto(&w4, wrist, &p_on5, &h4.apply(&p_on5));
            let e4 = pox.exp_turn(3, &th4);
            let h5 = e4.inverse().mul(&h4); // = e5
            let th5 = rotate_onto(&w5, wrist, &p_on4, &h5.apply(&p_on4));
            if count < MAX_SOLUTIONS {
                let b = &mut out[count];
                b.q[..5].copy_from_slice(&[th1, th2.angle, th3, th4.angle, th5.angle]);
                b.reached = e1
                    .mul(&e23)
                    .mul(&e4)
                    .mul(&pox.exp_turn(4, &th5))
                    .mul(pox.m());
                count += 1;
            }
        }
    }
    if count == 0 {
        return Err(reach_miss.unwrap_or_else(|| IkError::Singular("no branch reaches".into())));
    }
    Ok(count)
}

/// IK through the model: the closed form where its geometry admits one, numeric otherwise.
impl RobotModel {
    /// Every closed-form solution for `target` at `at`, wrapped into the limits and ordered by
    /// distance to `seed` (rad). See [`solve`].
    pub fn ik(&self, target: &Frame, at: EndPoint, seed: &[f64]) -> Result<IkSolutions, IkError> {
        solve(self, target, at, seed)
    }

    /// Closed-form IK that also takes the nearest configuration within `mm` and `rad` of
    /// `target` (see [`solve_within`]): for a 5-joint arm on a path through orientations
    /// it cannot hold exactly. A 6-joint arm's answers are exact either way.
    pub fn ik_nearest(
        &self,
        target: &Frame,
        at: EndPoint,
        seed: &[f64],
        mm: f64,
        rad: f64,
    ) -> Result<IkSolutions, IkError> {
        solve_within(self, target, at, seed, Some((mm, rad)))
    }

    /// Numeric IK from `seed` (damped least squares, joint limits). See [`numeric::solve`].
    pub fn ik_numeric(
        &self,
        target: &Frame,
        at: EndPoint,
        seed: &[f64],
        options: &NumericOptions,
    ) -> Result<Joints, IkError> {
        numeric::solve(self, target, at, seed, options)
    }

    /// Closed form where the geometry admits it, numeric otherwise: the solutions ordered by
    /// distance to `seed`.
    pub fn ik_any(
        &self,
        target: &Frame,
        at: EndPoint,
        seed: &[f64],
    ) -> Result<IkSolutions, IkError> {
        match self.ik_structure() {
            IkStructure::None => {
                let q = self.ik_numeric(target, at, seed, &NumericOptions::default())?;
                Ok(IkSolutions::single(q))
            }
            _ => self.ik(target, at, seed),
        }
    }
}

//! Which closed-form IK the arm's geometry admits, recognised from its screws (a recalibrated
//! config keeps its closed form as long as its shape holds): the robot model keeps it, the
//! IK solvers dispatch on it.

use super::pox::PoxChain;
use nalgebra::Vector3;

/// Lines closer than this (mm) count as intersecting.
const MEET_MM: f64 = 1e-7;

/// Which closed form the geometry admits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IkStructure {
    /// 6R, axes 1–2 intersect at `shoulder`, axes 4–5–6 meet at `wrist` (mm, zero pose).
    SphericalWrist {
        /// Intersection of axes 1 and 2 (mm).
        shoulder: Vector3<f64>,
        /// Wrist centre (mm).
        wrist: Vector3<f64>,
        /// Axes 4 and 6 coincide at zero and axis 5 is perpendicular (a Z-Y-Z wrist): the
        /// second wrist solution is then (θ4 + π, −θ5, θ6 + π), no subproblem needed.
        flip: bool,
    },
    /// 5R, axes 2–4 parallel and perpendicular to axis 1, axes 4–5 meet at `wrist` (mm).
    Planar5 {
        /// Intersection of axes 4 and 5 (mm).
        wrist: Vector3<f64>,
    },
    /// Only numeric IK.
    None,
}

/// Distance between two lines (point, unit direction) and, when not parallel, the midpoint of
/// their closest approach.
fn lines_meet(
    p1: &Vector3<f64>,
    w1: &Vector3<f64>,
    p2: &Vector3<f64>,
    w2: &Vector3<f64>,
) -> Option<(f64, Vector3<f64>)> {
    let n = w1.cross(w2);
    let nn = n.norm_squared();
    if nn < 1e-12 {
        return None;
    }
    let d = p2 - p1;
    let t1 = d.cross(w2).dot(&n) / nn;
    let t2 = d.cross(w1).dot(&n) / nn;
    let c1 = p1 + w1 * t1;
    let c2 = p2 + w2 * t2;
    Some(((c1 - c2).norm(), 0.5 * (c1 + c2)))
}

impl IkStructure {
    /// Recognises the geometry from the screws at the zero pose.
    pub fn detect(pox: &PoxChain) -> IkStructure {
        let s = pox.screws();
        let axis = |i: usize| (s[i].point(), s[i].w);
        match s.len() {
            6 => {
                let (p1, w1) = axis(0);
                let (p2, w2) = axis(1);
                let (p4, w4) = axis(3);
                let (p5, w5) = axis(4);
                let (p6, w6) = axis(5);
                let Some((d12, shoulder)) = lines_meet(&p1, &w1, &p2, &w2) else {
                    return IkStructure::None;
                };
                let Some((d45, wrist)) = lines_meet(&p4, &w4, &p5, &w5) else {
                    return IkStructure::None;
                };
                // Axis 6 must pass through the 4–5 intersection.
                let off6 = (wrist - p6).cross(&w6).norm();
                if d12 < MEET_MM && d45 < MEET_MM && off6 < MEET_MM {
                    let flip = w4.cross(&w6).norm() < 1e-12 && w4.dot(&w5).abs() < 1e-12;
                    IkStructure::SphericalWrist {
                        shoulder,
                        wrist,
                        flip,
                    }
                } else {
                    IkStructure::None
                }
            }
            5 => {
                let (_, w1) = axis(0);
                let (_, w2) = axis(1);
                let (_, w3) = axis(2);
                let (p4, w4) = axis(3);
                let (p5, w5) = axis(4);
                let parallel = w2.cross(&w3).norm() < 1e-9 && w2.cross(&w4).norm() < 1e-9;
                let perpendicular = w1.dot(&w2).abs() < 1e-9;
                match lines_meet(&p4, &w4, &p5, &w5) {
                    Some((d45, wrist)) if parallel && perpendicular && d45 < MEET_MM => {
                        IkStructure::Planar5 { wrist }
                    }
                    _ => IkStructure::None,
                }
            }
            _ => IkStructure::None,
        }
    }
}

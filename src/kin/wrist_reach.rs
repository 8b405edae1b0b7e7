//! How far a spherical-wrist arm reaches: the distances its wrist centre can take from the
//! shoulder, and the out-of-reach error both IK solvers give before they search.

use super::ik_error::IkError;
use super::model::RobotModel;
use super::pose::Frame;
use super::structure::IkStructure;
use super::subproblems::REACH_SLACK;
use nalgebra::Vector3;

/// An out-of-reach error when the geometry gives a reach range and the flange target's wrist
/// centre lies outside it (spherical-wrist arms); `None` otherwise.
pub fn reach_error(model: &RobotModel, flange: &Frame) -> Option<IkError> {
    let IkStructure::SphericalWrist {
        shoulder, wrist, ..
    } = *model.ik_structure()
    else {
        return None;
    };
    let s = &model.pox().screws()[2];
    let pw = flange.mul(&model.pox().m().inverse()).apply(&wrist);
    let distance = (pw - shoulder).norm();
    let (min, max) = reach_range(&s.w, &s.point(), &wrist, &shoulder);
    let slack = REACH_SLACK * (max + 1.0);
    if distance > max + slack || distance < min - slack {
        Some(IkError::OutOfReach { distance, min, max })
    } else {
        None
    }
}

/// The reachable range of distances from `q` for points on the circle swept by `p` about
/// axis (`w`, `r`), for the out-of-reach message.
pub(super) fn reach_range(
    w: &Vector3<f64>,
    r: &Vector3<f64>,
    p: &Vector3<f64>,
    q: &Vector3<f64>,
) -> (f64, f64) {
    let u = p - r;
    let v = q - r;
    let nu = (u - w * w.dot(&u)).norm();
    let nv = (v - w * w.dot(&v)).norm();
    let axial = w.dot(&(p - q));
    ((nu - nv).hypot(axial), (nu + nv).hypot(axial))
}

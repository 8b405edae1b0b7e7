//! `kin`: forward and inverse kinematics and pose helpers on the loaded robot (mm, rad).

use super::{add, misuse, numbers, pose_from, pose_to};
use crate::kin::pose::rotation_angle_between;
use crate::kin::{EndPoint, FkMethod, Frame, Joints, RobotModel};
use crate::script::failure::{Failure, Kind};
use mlua::{Lua, Table, Value};
use nalgebra::Matrix4;
use std::sync::Arc;

fn end_point(opts: &Option<Table>) -> EndPoint {
    let flange = opts
        .as_ref()
        .and_then(|t| t.get::<Option<bool>>("flange").ok().flatten())
        .unwrap_or(false);
    if flange {
        EndPoint::Flange
    } else {
        EndPoint::Tool
    }
}

fn method(lua: &Lua, opts: &Option<Table>, default: FkMethod) -> mlua::Result<FkMethod> {
    let name = opts
        .as_ref()
        .and_then(|t| t.get::<Option<String>>("method").ok().flatten());
    match name.as_deref() {
        None => Ok(default),
        Some("dh") => Ok(FkMethod::Dh),
        Some("mdh") => Ok(FkMethod::Mdh),
        Some("pox") => Ok(FkMethod::Pox),
        Some(other) => Err(misuse(
            lua,
            format!("method \"{other}\": use \"dh\", \"mdh\" or \"pox\""),
        )),
    }
}

fn matrix_to(lua: &Lua, f: &Frame) -> mlua::Result<Table> {
    let rows = f.to_rows();
    lua.create_sequence_from(
        rows.iter()
            .map(|r| lua.create_sequence_from(r.to_vec()))
            .collect::<mlua::Result<Vec<_>>>()?,
    )
}

fn matrix_from(lua: &Lua, v: &Value) -> mlua::Result<Frame> {
    let Value::Table(t) = v else {
        return Err(misuse(lua, "a 4×4 matrix must be a table of 4 rows"));
    };
    let mut m = Matrix4::zeros();
    for i in 0..4 {
        let row: Value = t.get(i + 1)?;
        let r =
            numbers(&row, &format!("matrix row {}", i + 1), Some(4)).map_err(|e| misuse(lua, e))?;
        for j in 0..4 {
            m[(i, j)] = r[j];
        }
    }
    // A homogeneous transform: finite, the last row 0 0 0 1, the rotation orthonormal and
    // right-handed (a mirror or a scale has no pose).
    let r = m.fixed_view::<3, 3>(0, 0).into_owned();
    let off = (r.transpose() * r - nalgebra::Matrix3::identity())
        .abs()
        .max();
    let last = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)] - 1.0];
    if !m.iter().all(|x| x.is_finite())
        || last.iter().any(|x| x.abs() > 1e-9)
        || off > 1e-6
        || r.determinant() < 0.0
    {
        return Err(misuse(
            lua,
            "a 4×4 matrix must be a rigid transform: a rotation (orthonormal, determinant +1) and a translation in mm, last row 0 0 0 1",
        ));
    }
    Ok(Frame::from_matrix4(&m))
}

/// `kin._fk(q, opts)` → x, y, z, roll, pitch, yaw: six numbers, which the prelude turns
/// into a pose table (building it in Lua costs a fraction of twelve API calls).
/// The arm's sag as fitted on this station (`calib.volume`), shared with the station.
pub type Aim = Arc<std::sync::Mutex<Option<crate::kin::sag::SagModel>>>;

/// The fitted sag model, or the error a compensated call gives without one.
fn fitted(aim: &Aim) -> Result<crate::kin::sag::SagModel, Failure> {
    aim.lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone()
        .ok_or_else(|| {
            Failure::new(
                Kind::NotCalibrated,
                "no sag model on this station: run scripts/tasks/calibrate_volume.lua (calib.volume) first",
            )
        })
}

fn fk_fn(
    lua: &Lua,
    model: Arc<RobotModel>,
    default: FkMethod,
    aim: Aim,
) -> mlua::Result<mlua::Function> {
    super::func(lua, move |lua, (q, opts): (Value, Option<Table>)| {
        let mut q =
            numbers(&q, "joint angles", Some(model.joints())).map_err(|e| misuse(lua, e))?;
        let compensated = super::flag(lua, opts.as_ref(), "compensated")?;
        if compensated {
            // Where the arm really is: the commanded joints given way as the fit says.
            let sag = fitted(&aim).map_err(|e| misuse(lua, e))?;
            q = sag.real_joints(&model, &q, 0.0).to_vec();
        }
        let m = method(lua, &opts, default)?;
        let f = model
            .fk(m, &q, end_point(&opts))
            .map_err(|e| misuse(lua, e))?;
        let p = f.pose();
        Ok((p.x, p.y, p.z, p.roll, p.pitch, p.yaw))
    })
}

/// `kin.fk_matrix(q, opts)` → the 4×4.
fn fk_matrix_fn(lua: &Lua, model: Arc<RobotModel>) -> mlua::Result<mlua::Function> {
    super::func(lua, move |lua, (q, opts): (Value, Option<Table>)| {
        let q = numbers(&q, "joint angles", Some(model.joints())).map_err(|e| misuse(lua, e))?;
        let m = method(lua, &opts, FkMethod::Pox)?;
        let f = model
            .fk(m, &q, end_point(&opts))
            .map_err(|e| misuse(lua, e))?;
        matrix_to(lua, &f)
    })
}

/// What the `kin` table works on: the robot and the station's fitted sag model.
#[derive(Clone)]
struct Kin {
    model: Arc<RobotModel>,
    aim: Aim,
}

pub(super) fn install(lua: &Lua, model: Arc<RobotModel>, aim: Aim) -> mlua::Result<()> {
    let t = lua.create_table()?;
    // Forward kinematics (hot: built once per method, no handle lookup).
    t.set(
        "_fk",
        fk_fn(lua, model.clone(), FkMethod::Pox, aim.clone())?,
    )?;
    t.set(
        "_fk_dh",
        fk_fn(lua, model.clone(), FkMethod::Dh, aim.clone())?,
    )?;
    t.set("fk_matrix", fk_matrix_fn(lua, model.clone())?)?;
    let kin = Kin { model, aim };
    add(lua, &t, "compensate", &kin, compensate)?;
    add(lua, &t, "sag", &kin, sag)?;
    add(lua, &t, "ik", &kin, ik)?;
    add(lua, &t, "reachable", &kin, reachable)?;
    add(lua, &t, "fk_firmware", &kin, fk_firmware)?;
    add(lua, &t, "fk_urdf", &kin, fk_urdf)?;
    // Pose arithmetic (no robot needed).
    add(lua, &t, "pose_to_matrix", &(), pose_to_matrix)?;
    add(lua, &t, "matrix_to_pose", &(), matrix_to_pose)?;
    add(lua, &t, "rotation_error", &(), rotation_error)?;
    add(lua, &t, "distance", &(), distance)?;
    lua.globals().set("kin", t)
}

/// `kin.compensate(q)`: the joints to command so the sagging arm really is at `q`.
fn compensate(lua: &Lua, k: &Kin, q: Value) -> mlua::Result<(Value, Value)> {
    let m = &k.model;
    let q = numbers(&q, "joint angles", Some(m.joints())).map_err(|e| misuse(lua, e))?;
    let sag = match fitted(&k.aim) {
        Ok(s) => s,
        Err(e) => return e.nil_err(lua),
    };
    let cmd = sag.command_for(m, &q, 0.0);
    Ok((
        Value::Table(lua.create_sequence_from(cmd.to_vec())?),
        Value::Nil,
    ))
}

/// `kin.sag()`: the fitted model's offsets and compliances, or nil.
fn sag(lua: &Lua, k: &Kin, (): ()) -> mlua::Result<Value> {
    let Ok(sag) = fitted(&k.aim) else {
        return Ok(Value::Nil);
    };
    let t = lua.create_table()?;
    t.set("offsets", lua.create_sequence_from(sag.offsets.clone())?)?;
    t.set(
        "compliance",
        lua.create_sequence_from(sag.compliance.clone())?,
    )?;
    Ok(Value::Table(t))
}

/// `kin.ik(pose, opts)`: every closed-form solution (or the numeric one), or nil and why.
fn ik(lua: &Lua, k: &Kin, (pose, opts): (Value, Option<Table>)) -> mlua::Result<(Value, Value)> {
    let m = &k.model;
    let target = pose_from(&pose).map_err(|e| misuse(lua, e))?.to_frame();
    let seed: Joints = match opts.as_ref().map(|o| o.get::<Value>("seed")).transpose()? {
        Some(v @ Value::Table(_)) => {
            let s = numbers(&v, "seed", Some(m.joints())).map_err(|e| misuse(lua, e))?;
            Joints::from_slice(&s).map_err(|e| misuse(lua, e))?
        }
        _ => m.pose("home").unwrap_or_else(|| Joints::zeros(m.joints())),
    };
    let numeric = opts
        .as_ref()
        .and_then(|o| o.get::<Option<bool>>("numeric").ok().flatten())
        .unwrap_or(false);
    let at = end_point(&opts);
    let result = if numeric {
        m.ik_numeric(&target, at, &seed, &Default::default())
            .map(crate::kin::ik::IkSolutions::single)
    } else {
        m.ik_any(&target, at, &seed)
    };
    match result {
        Ok(sols) => {
            let list: Vec<Table> = sols
                .as_slice()
                .iter()
                .map(|q| lua.create_sequence_from(q.to_vec()))
                .collect::<mlua::Result<_>>()?;
            Ok((Value::Table(lua.create_sequence_from(list)?), Value::Nil))
        }
        Err(e) => Failure::new(Kind::Unreachable, e.to_string()).nil_err(lua),
    }
}

/// `kin.reachable(x, y, z)`: true and the yaw of a top-down grasp there, or nil and why.
fn reachable(lua: &Lua, k: &Kin, (x, y, z): (f64, f64, f64)) -> mlua::Result<(Value, Value)> {
    match crate::kin::reach::top_down_reachable(&k.model, x, y, z) {
        Ok(yaw) => Ok((Value::Boolean(true), Value::Number(yaw))),
        Err(e) => Failure::new(Kind::Unreachable, e).nil_err(lua),
    }
}

/// `kin.fk_firmware(q, list, opts)`: FK through the controller's 28-number DH list.
fn fk_firmware(
    lua: &Lua,
    k: &Kin,
    (q, list, opts): (Value, Value, Option<Table>),
) -> mlua::Result<Table> {
    let m = &k.model;
    let q = numbers(&q, "joint angles", Some(m.joints())).map_err(|e| misuse(lua, e))?;
    let flat = numbers(&list, "firmware DH list", Some(28)).map_err(|e| misuse(lua, e))?;
    let chain = m.firmware_chain(&flat).map_err(|e| misuse(lua, e))?;
    let flange = chain.fk(&q).map_err(|e| misuse(lua, e))?;
    pose_to(lua, &m.at(flange, end_point(&opts)).pose())
}

/// `kin.fk_urdf(q, opts)`: FK through URDF-style joint origins (`opts.origins` or the config's).
fn fk_urdf(lua: &Lua, k: &Kin, (q, opts): (Value, Option<Table>)) -> mlua::Result<Table> {
    let m = &k.model;
    let q = numbers(&q, "joint angles", Some(m.joints())).map_err(|e| misuse(lua, e))?;
    // opts.origins: a chain of its own (arm.calibration()); else the config's.
    let given = match opts
        .as_ref()
        .map(|o| o.get::<Value>("origins"))
        .transpose()?
    {
        Some(Value::Table(rows)) => {
            let mut out = Vec::new();
            for (i, r) in rows.sequence_values::<Value>().enumerate() {
                let r = numbers(&r?, &format!("origins[{}]", i + 1), Some(6))
                    .map_err(|e| misuse(lua, e))?;
                out.push([r[0], r[1], r[2], r[3], r[4], r[5]]);
            }
            Some(crate::kin::urdf::UrdfChain::new(&out).map_err(|e| misuse(lua, e))?)
        }
        _ => None,
    };
    let Some(chain) = given.as_ref().or(m.urdf()) else {
        return Err(misuse(
            lua,
            format!("{} has no [urdf] origins in its config", m.name()),
        ));
    };
    let flange = chain.fk(&q).map_err(|e| misuse(lua, e))?;
    pose_to(lua, &m.at(flange, end_point(&opts)).pose())
}

/// `kin.pose_to_matrix(pose)`: the 4×4 of a pose.
fn pose_to_matrix(lua: &Lua, _: &(), pose: Value) -> mlua::Result<Table> {
    let p = pose_from(&pose).map_err(|e| misuse(lua, e))?;
    matrix_to(lua, &p.to_frame())
}

/// `kin.matrix_to_pose(m)`: the pose of a 4×4.
fn matrix_to_pose(lua: &Lua, _: &(), m: Value) -> mlua::Result<Table> {
    let f = matrix_from(lua, &m)?;
    pose_to(lua, &f.pose())
}

/// `kin.rotation_error(a, b)`: the angle between two poses' orientations (rad).
fn rotation_error(lua: &Lua, _: &(), (a, b): (Value, Value)) -> mlua::Result<f64> {
    let a = pose_from(&a).map_err(|e| misuse(lua, e))?.to_frame();
    let b = pose_from(&b).map_err(|e| misuse(lua, e))?.to_frame();
    Ok(rotation_angle_between(&a.r, &b.r))
}

/// `kin.distance(a, b)`: the distance between two poses' positions (mm).
fn distance(lua: &Lua, _: &(), (a, b): (Value, Value)) -> mlua::Result<f64> {
    let a = pose_from(&a).map_err(|e| misuse(lua, e))?.to_frame();
    let b = pose_from(&b).map_err(|e| misuse(lua, e))?.to_frame();
    Ok((a.p - b.p).norm())
}

#[cfg(test)]
mod tests {
    use super::super::hostile::{build, lua, spec};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        #[test]
        fn matrix_from_gives_only_rigid_transforms(rows in proptest::collection::vec(spec(), 0..5)) {
            let lua = lua();
            let t = lua.create_table().unwrap();
            for (i, r) in rows.iter().enumerate() {
                t.raw_set(i + 1, build(&lua, r).unwrap()).unwrap();
            }
            if let Ok(f) = matrix_from(&lua, &Value::Table(t)) {
                prop_assert!(f.p.iter().all(|x| x.is_finite()));
                prop_assert!((f.r.determinant() - 1.0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn the_identity_is_a_transform_and_a_mirror_is_not() {
        let lua = lua();
        let ok: Value = lua
            .load("return {{1,0,0,5},{0,1,0,6},{0,0,1,7},{0,0,0,1}}")
            .eval()
            .unwrap();
        assert_eq!(
            matrix_from(&lua, &ok).unwrap().p,
            nalgebra::Vector3::new(5.0, 6.0, 7.0)
        );
        let mirror: Value = lua
            .load("return {{-1,0,0,0},{0,1,0,0},{0,0,1,0},{0,0,0,1}}")
            .eval()
            .unwrap();
        assert!(matrix_from(&lua, &mirror).is_err());
    }
}

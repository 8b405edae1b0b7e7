//! `arm`: read the arm, command it (every command through the safety layer), and the
//! primitives the prelude's waiting wrappers (`move_j`, `move_to`, `move_line`, `gripper`) use.

use super::InTask;
use super::{Misuse, add, misuse, numbers, poisoned, pose_from, pose_to};
use crate::arm::{Arm, ArmError, ArmMode, GripperCommand, GripperState, Needs, VendorInfo};
use crate::kin::pose::{Frame, rotation_angle_between};
use crate::kin::{EndPoint, FkMethod, Joints};
use crate::runtime::link::{Handle, Held, Motion};
use crate::runtime::station::{Segment, Wait};
use crate::script::failure::{Failure, Kind};
use mlua::{Lua, MultiValue, Table, Value};

/// `true` for a started action.
fn started() -> MultiValue {
    MultiValue::from_vec(vec![Value::Boolean(true)])
}

/// An expected failure, out of reach: the wrapper returns `nil, err`.
fn unreachable(lua: &Lua, msg: impl std::fmt::Display) -> mlua::Result<MultiValue> {
    let err = Failure::new(Kind::Unreachable, msg).to_lua(lua)?;
    Ok(MultiValue::from_vec(vec![
        Value::Nil,
        Value::Table(err),
        Value::String(lua.create_string("expected")?),
    ]))
}

/// Misuse or a safety rejection: the wrapper raises at the caller's line.
fn refused(lua: &Lua, msg: impl std::fmt::Display) -> mlua::Result<MultiValue> {
    Ok(MultiValue::from_vec(vec![
        Value::Nil,
        Value::String(lua.create_string(msg.to_string())?),
        Value::String(lua.create_string("misuse")?),
    ]))
}

fn opt_number(opts: &Option<Table>, key: &str) -> Result<Option<f64>, Misuse> {
    match opts {
        None => Ok(None),
        Some(t) => match t.get::<Value>(key) {
            Ok(Value::Nil) => Ok(None),
            Ok(Value::Number(x)) => Ok(Some(x)),
            Ok(Value::Integer(x)) => Ok(Some(x as f64)),
            Ok(other) => Err(Misuse(format!(
                "option {key} must be a number, got {}",
                other.type_name()
            ))),
            Err(e) => Err(Misuse(e.to_string())),
        },
    }
}

fn opt_bool(opts: &Option<Table>, key: &str, default: bool) -> bool {
    opts.as_ref()
        .and_then(|t| t.get::<Option<bool>>(key).ok().flatten())
        .unwrap_or(default)
}

/// Speed and acceleration from the options or the station's defaults.
fn speed_accel(s: &Held<'_, Motion>, opts: &Option<Table>) -> Result<(f64, f64), Misuse> {
    Ok((
        opt_number(opts, "speed")?.unwrap_or(s.motion().speed),
        opt_number(opts, "accel")?.unwrap_or(s.motion().accel),
    ))
}

/// Starts a joint move to `q` through the safety layer and makes the task wait for it.
fn start_move(
    lua: &Lua,
    s: &mut Held<'_, Motion>,
    q: &[f64],
    opts: &Option<Table>,
) -> mlua::Result<MultiValue> {
    let (speed, accel) = match speed_accel(s, opts) {
        Ok(v) => v,
        Err(e) => return refused(lua, e),
    };
    s.clear_moves();
    match s.arm_mut().move_joints(q, speed, accel) {
        Ok(()) => {
            s.set_wait(Some(Wait::Motion));
            Ok(started())
        }
        Err(e) => refused(lua, e.to_string()),
    }
}

fn end_point(opts: &Option<Table>) -> EndPoint {
    if opt_bool(opts, "flange", false) {
        EndPoint::Flange
    } else {
        EndPoint::Tool
    }
}

pub(super) fn install(lua: &Lua, station: Handle<Motion>) -> mlua::Result<()> {
    let t = lua.create_table()?;
    // Reading the arm.
    add(lua, &t, "joints", &station, joints)?;
    add(lua, &t, "state", &station, state)?;
    add(lua, &t, "pose", &station, pose)?;
    // Motion: started here, waited for by the prelude's wrappers (`arm.move_j` …).
    add(lua, &t, "_move_j", &station, move_j)?;
    add(lua, &t, "_move_to", &station, move_to)?;
    add(lua, &t, "_move_line", &station, move_line)?;
    add(lua, &t, "_gripper", &station, gripper)?;
    add(lua, &t, "stop", &station, stop)?;
    add(lua, &t, "teach", &station, teach)?;
    add(lua, &t, "set_joints", &station, set_joints)?;
    add(lua, &t, "jog", &station, jog)?;
    // What the controller says of itself.
    add(lua, &t, "calibration", &station, calibration)?;
    add(lua, &t, "firmware_dh", &station, firmware_dh)?;
    add(lua, &t, "vendor_fk", &station, vendor_fk)?;
    lua.globals().set("arm", t)
}

/// `arm.joints()`: the joint angles (rad).
fn joints(lua: &Lua, st: &Handle<Motion>, (): ()) -> mlua::Result<Table> {
    let s = st.lock().map_err(poisoned)?;
    lua.create_sequence_from(s.arm().state().joints.to_vec())
}

/// `arm.state()`: joints, velocities, moving, mode, gripper, fault, backend.
fn state(lua: &Lua, st: &Handle<Motion>, (): ()) -> mlua::Result<Table> {
    let s = st.lock().map_err(poisoned)?;
    let a = s.arm().state();
    let out = lua.create_table()?;
    out.set("joints", lua.create_sequence_from(a.joints.to_vec())?)?;
    out.set(
        "velocities",
        lua.create_sequence_from(a.velocities.to_vec())?,
    )?;
    out.set("moving", a.moving)?;
    out.set("mode", mode_name(a.mode))?;
    out.set("gripper", gripper_name(a.gripper))?;
    out.set("fault", a.fault)?;
    out.set("backend", s.arm().describe())?;
    Ok(out)
}

/// `arm.pose(opts)`: where the tool (or flange) is (mm, rad).
fn pose(lua: &Lua, st: &Handle<Motion>, opts: Option<Table>) -> mlua::Result<Table> {
    let s = st.lock().map_err(poisoned)?;
    let at = end_point(&opts);
    // Where the tool is: with a fitted sag model, where the arm really is for the
    // commanded joints (unless asked for `compensated = false`, FK's nominal pose).
    let q = match aim(&s, &opts) {
        Some(sag) => sag.real_joints(s.model(), s.arm().state().joints.as_slice(), 0.0),
        None => s.arm().state().joints,
    };
    let f = s
        .model()
        .fk(FkMethod::Pox, &q, at)
        .map_err(|e| misuse(lua, e))?;
    pose_to(lua, &f.pose())
}

/// `arm._move_j(q, opts)`: starts a joint move.
fn move_j(
    lua: &Lua,
    st: &Handle<Motion>,
    (q, opts): (Value, Option<Table>),
) -> mlua::Result<MultiValue> {
    let mut s = st
        .lock_in_task(lua, "arm.move_j")
        .map_err(|e| misuse(lua, e))?;
    let n = s.model().joints();
    let q = match numbers(&q, "arm.move_j target", Some(n)) {
        Ok(q) => q,
        Err(e) => return refused(lua, e),
    };
    start_move(lua, &mut s, &q, &opts)
}

/// `arm._move_to(pose, opts)`: starts a joint move to the IK solution nearest the arm.
fn move_to(
    lua: &Lua,
    st: &Handle<Motion>,
    (pose, opts): (Value, Option<Table>),
) -> mlua::Result<MultiValue> {
    let mut s = st
        .lock_in_task(lua, "arm.move_to")
        .map_err(|e| misuse(lua, e))?;
    let target = match pose_from(&pose) {
        Ok(p) => p.to_frame(),
        Err(e) => return refused(lua, e),
    };
    let at = end_point(&opts);
    let seed = s.arm().state().joints;
    let q = match s.model().ik_any(&target, at, &seed) {
        Ok(sols) => match sols.best() {
            Some(q) => *q,
            None => return unreachable(lua, "IK returned no solution"),
        },
        Err(e) => return unreachable(lua, format!("no IK solution: {e}")),
    };
    // Aimed: the joints that make the sagging arm really arrive there.
    let q = match aim(&s, &opts) {
        Some(sag) => sag.command_for(s.model(), q.as_slice(), 0.0),
        None => q,
    };
    start_move(lua, &mut s, &q, &opts)
}

/// `arm._move_line(pose, opts)`: plans a straight tool line, checks every step, starts it.
fn move_line(
    lua: &Lua,
    st: &Handle<Motion>,
    (pose, opts): (Value, Option<Table>),
) -> mlua::Result<MultiValue> {
    let mut s = st
        .lock_in_task(lua, "arm.move_line")
        .map_err(|e| misuse(lua, e))?;
    let goal = match pose_from(&pose) {
        Ok(p) => p.to_frame(),
        Err(e) => return refused(lua, e),
    };
    let at = end_point(&opts);
    let step = match opt_number(&opts, "step") {
        Ok(v) => v.unwrap_or(s.motion().line_step),
        Err(e) => return refused(lua, e),
    };
    let line_speed = match opt_number(&opts, "speed") {
        Ok(v) => v.unwrap_or(s.motion().line_speed),
        Err(e) => return refused(lua, e),
    };
    if !(step > 0.0 && line_speed > 0.0) {
        return refused(
            lua,
            format!(
                "move_line needs a positive step (mm) and speed (mm/s), got {step} and {line_speed}"
            ),
        );
    }
    let sag = aim(&s, &opts);
    let segments = match plan_line(&s, &goal, at, step, line_speed, sag.as_ref()) {
        Ok(v) => v,
        Err(e) => return unreachable(lua, e),
    };
    // Check every segment before anything moves.
    let mut from = s.arm().state().joints.to_vec();
    for seg in &segments {
        if let Err(e) = s
            .arm()
            .inner()
            .check_move(&from, &seg.target, seg.speed, seg.accel)
        {
            return refused(lua, e.to_string());
        }
        from.clone_from(&seg.target);
    }
    s.queue_moves(segments);
    match s.next_move() {
        None => Ok(started()),
        Some(first) => match s
            .arm_mut()
            .move_joints(&first.target, first.speed, first.accel)
        {
            Ok(()) => {
                s.set_wait(Some(Wait::Motion));
                Ok(started())
            }
            Err(e) => {
                s.clear_moves();
                refused(lua, e.to_string())
            }
        },
    }
}

/// `arm._gripper(cmd)`: "open", "close" or "stop".
fn gripper(lua: &Lua, st: &Handle<Motion>, cmd: String) -> mlua::Result<MultiValue> {
    let mut s = st
        .lock_in_task(lua, "arm.gripper")
        .map_err(|e| misuse(lua, e))?;
    let c = match cmd.as_str() {
        "open" => GripperCommand::Open,
        "close" => GripperCommand::Close,
        "stop" => GripperCommand::Stop,
        other => {
            return refused(
                lua,
                format!("arm.gripper(\"{other}\"): say \"open\", \"close\" or \"stop\""),
            );
        }
    };
    match s.arm_mut().need_gripper().and_then(|g| g.grip(c)) {
        Ok(()) => {
            s.set_wait(Some(Wait::Gripper));
            Ok(started())
        }
        Err(e) => refused(lua, e.to_string()),
    }
}

/// `arm.stop()`: stops the arm (allowed from anywhere).
fn stop(_: &Lua, st: &Handle<Motion>, (): ()) -> mlua::Result<()> {
    let mut s = st.lock().map_err(poisoned)?;
    s.clear_moves();
    s.arm_mut().stop();
    Ok(())
}

/// `arm.teach(on)`: free-drive on or off.
fn teach(lua: &Lua, st: &Handle<Motion>, on: bool) -> mlua::Result<()> {
    let mut s = st
        .lock_in_task(lua, "arm.teach")
        .map_err(|e| misuse(lua, e))?;
    s.clear_moves();
    s.arm_mut()
        .need_free_drive()
        .and_then(|f| f.set_teach(on))
        .map_err(|e| misuse(lua, e))
}

/// `arm.set_joints(q)`: moves the arm by hand to `q` (the simulator's free drive).
fn set_joints(lua: &Lua, st: &Handle<Motion>, q: Value) -> mlua::Result<()> {
    let mut s = st
        .lock_in_task(lua, "arm.set_joints")
        .map_err(|e| misuse(lua, e))?;
    let n = s.model().joints();
    let q = numbers(&q, "arm.set_joints", Some(n)).map_err(|e| misuse(lua, e))?;
    s.arm_mut()
        .need_hand_guide()
        .and_then(|h| h.set_joints_free(&q))
        .map_err(|e| misuse(lua, e))
}

/// `arm.jog(v)`: joint velocities (rad/s) until the next jog or stop.
fn jog(lua: &Lua, st: &Handle<Motion>, v: Value) -> mlua::Result<()> {
    let mut s = st
        .lock_in_task(lua, "arm.jog")
        .map_err(|e| misuse(lua, e))?;
    let n = s.model().joints();
    let v = numbers(&v, "arm.jog velocities", Some(n)).map_err(|e| misuse(lua, e))?;
    s.clear_moves();
    s.arm_mut().jog(&v).map_err(|e| misuse(lua, e))
}

/// One question to the vendor's controller: its answer made a Lua value, or nil and why not:
/// the arm has no vendor controller (`none` says so), or the question failed on the wire.
fn ask_vendor<T>(
    lua: &Lua,
    st: &Handle<Motion>,
    none: &str,
    ask: impl FnOnce(&mut dyn VendorInfo) -> Result<T, ArmError>,
    to_lua: impl FnOnce(T) -> mlua::Result<Value>,
) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let answer = match s.arm_mut().vendor() {
        None => Err(none.to_string()),
        Some(v) => ask(v).map_err(|e| e.to_string()),
    };
    drop(s);
    match answer {
        Ok(v) => Ok((to_lua(v)?, Value::Nil)),
        Err(why) => Failure::new(Kind::Controller, why).nil_err(lua),
    }
}

/// `arm.calibration()`: the controller's kinematic calibration rows.
fn calibration(lua: &Lua, st: &Handle<Motion>, (): ()) -> mlua::Result<(Value, Value)> {
    ask_vendor(
        lua,
        st,
        "this arm reports no kinematic calibration (the simulator has none)",
        |v| v.calibration(),
        |rows| {
            let list: Vec<Table> = rows
                .iter()
                .map(|r| lua.create_sequence_from(r.to_vec()))
                .collect::<mlua::Result<_>>()?;
            Ok(Value::Table(lua.create_sequence_from(list)?))
        },
    )
}

/// `arm.firmware_dh()`: the DH list the controller reports.
fn firmware_dh(lua: &Lua, st: &Handle<Motion>, (): ()) -> mlua::Result<(Value, Value)> {
    ask_vendor(
        lua,
        st,
        "this arm reports no DH list (the simulator has none)",
        |v| v.firmware_dh(),
        |list| Ok(Value::Table(lua.create_sequence_from(list)?)),
    )
}

/// `arm.vendor_fk(q)`: the controller's own FK of `q`.
fn vendor_fk(lua: &Lua, st: &Handle<Motion>, q: Value) -> mlua::Result<(Value, Value)> {
    let n = st.lock().map_err(poisoned)?.model().joints();
    let q = numbers(&q, "arm.vendor_fk", Some(n)).map_err(|e| misuse(lua, e))?;
    ask_vendor(
        lua,
        st,
        "this arm has no vendor FK (the simulator has none)",
        |v| v.vendor_fk(&q),
        |p| Ok(Value::Table(pose_to(lua, &p)?)),
    )
}

fn mode_name(m: ArmMode) -> &'static str {
    match m {
        ArmMode::Position => "position",
        ArmMode::Teach => "teach",
        ArmMode::Jog => "jog",
        ArmMode::Stopped => "stopped",
    }
}

fn gripper_name(g: GripperState) -> &'static str {
    match g {
        GripperState::Open => "open",
        GripperState::Closed => "closed",
        GripperState::Moving => "moving",
        GripperState::Stopped => "stopped",
    }
}

/// Largest orientation change per `move_line` step (rad).
const LINE_ROT_STEP: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// A joint that jumps more than this between steps means a branch change or a singularity (rad).
const LINE_JUMP: f64 = 0.35;
/// How far (mm, rad) a 5-joint arm's step may be from the line's own pose between its ends:
/// a twentieth of a millimetre and of a degree, far below what the arm's own sag does.
const LINE_NEAREST: (f64, f64) = (0.05, 0.05 * std::f64::consts::PI / 180.0);

/// The joint-space steps of a straight tool line from the current pose to `goal`: position
/// linear, orientation by slerp, each step's IK seeded by the previous one.
/// Most steps of one `move_line`.
const MAX_LINE_STEPS: usize = 20_000;
/// Smallest step of `move_line` (mm).
const MIN_LINE_STEP: f64 = 0.05;

/// Why a straight line cannot be planned (out of reach, a singularity on the way, a step
/// that makes too many segments): the task hears it as `nil, err` of kind `unreachable`.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
struct NoLine(String);

/// The sag model a Cartesian move aims with: the station's fitted one, unless the call says
/// `compensated = false`.
fn aim(s: &Held<'_, Motion>, opts: &Option<Table>) -> Option<crate::kin::sag::SagModel> {
    if !opt_bool(opts, "compensated", true) {
        return None;
    }
    s.sag_model()
}

fn plan_line(
    s: &Held<'_, Motion>,
    goal: &Frame,
    at: EndPoint,
    step: f64,
    speed: f64,
    sag: Option<&crate::kin::sag::SagModel>,
) -> Result<Vec<Segment>, NoLine> {
    let model = s.model();
    // Aimed with a sag model, the line runs through where the arm really is: planned in real
    // joints, each step commanded by the model's inverse.
    let q0 = match sag {
        Some(m) => m.real_joints(model, s.arm().state().joints.as_slice(), 0.0),
        None => s.arm().state().joints,
    };
    let start = model
        .fk(FkMethod::Pox, &q0, at)
        .map_err(|e| NoLine(e.to_string()))?;
    let dist = (goal.p - start.p).norm();
    let angle = rotation_angle_between(&start.r, &goal.r);
    if !(step.is_finite() && step >= MIN_LINE_STEP && speed.is_finite() && speed > 0.0) {
        return Err(NoLine(format!(
            "move_line step {step} mm and speed {speed} mm/s: give a step of at least {MIN_LINE_STEP} mm and a positive speed"
        )));
    }
    let steps_f = (dist / step).ceil().max((angle / LINE_ROT_STEP).ceil());
    if !steps_f.is_finite() || steps_f > MAX_LINE_STEPS as f64 {
        return Err(NoLine(format!(
            "a line of {dist:.1} mm in steps of {step} mm would take {steps_f} steps (at most {MAX_LINE_STEPS}): the target is out of reach or the step too small"
        )));
    }
    let steps = (steps_f as usize).max(1);
    let ra = crate::kin::pose::quaternion_of(&start.r);
    let rb = crate::kin::pose::quaternion_of(&goal.r);
    let mut prev: Joints = q0;
    let mut out = Vec::with_capacity(steps);
    let seg_time = (dist / steps as f64) / speed;
    for k in 1..=steps {
        let u = k as f64 / steps as f64;
        let r = ra.try_slerp(&rb, u, 1e-12).unwrap_or(rb);
        let f = Frame::new(
            r.to_rotation_matrix().into_inner(),
            start.p + (goal.p - start.p) * u,
        );
        // A 5-joint arm cannot hold every orientation between the line's two ends: it follows
        // the line with the nearest configuration it can take, when that is within
        // LINE_NEAREST of the step (the end itself, one of its poses, is met exactly).
        let q = if model.joints() < 6
            && k < steps
            && !matches!(model.ik_structure(), crate::kin::ik::IkStructure::None)
        {
            model.ik_nearest(&f, at, &prev, LINE_NEAREST.0, LINE_NEAREST.1)
        } else {
            model.ik_any(&f, at, &prev)
        }
        .map_err(|e| NoLine(format!("no IK {:.0} % along the line: {e}", 100.0 * u)))?;
        let Some(q) = q.best().copied() else {
            return Err(NoLine(format!("no IK {:.0} % along the line", 100.0 * u)));
        };
        let jump = q
            .iter()
            .zip(prev.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if jump > LINE_JUMP {
            return Err(NoLine(format!(
                "the line passes a singularity or a branch change {:.0} % of the way (a joint would jump {:.1}°); split it or move in joint space",
                100.0 * u,
                jump.to_degrees()
            )));
        }
        // Joint speed that covers this step in the time the Cartesian speed allows.
        let max_speed = model
            .limits()
            .iter()
            .map(|l| l.speed)
            .fold(f64::INFINITY, f64::min);
        let max_accel = model
            .limits()
            .iter()
            .map(|l| l.accel)
            .fold(f64::INFINITY, f64::min);
        let joint_speed = if seg_time > 0.0 {
            (jump / seg_time).clamp(1e-3, max_speed)
        } else {
            s.motion().speed
        };
        let command = match sag {
            Some(m) => m.command_for(model, q.as_slice(), 0.0),
            None => q,
        };
        out.push(Segment {
            target: command.to_vec(),
            speed: joint_speed,
            accel: max_accel,
        });
        prev = q;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::super::hostile::{lua, options, spec};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        #[test]
        fn options_are_numbers_or_errors(s in spec()) {
            let lua = lua();
            let opts = options(&lua, &s);
            match opt_number(&opts, "speed") {
                Ok(_) => {}
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
            let _ = opt_bool(&opts, "flange", false);
        }
    }
}

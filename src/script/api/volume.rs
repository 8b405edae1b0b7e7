//! `calib.volume`: the working volume calibrated from the arm itself — the board's tag corners
//! and the tool-held fixture seen at many poses, fitted jointly for the camera's pose, the
//! depth above the board and the arm's sag (`crate::vision::volume`). The sag model is saved
//! to `sag.json` and the camera to `calibration.json` (both atomically) and used from then on
//! by the arm's moves, `kin.fk{compensated = true}`, `kin.compensate` and `cam.pixel_to_world`.

use super::InTask;
use super::{add_heavy, misuse, numbers, poisoned};
use crate::runtime::job::JobOutput;
use crate::runtime::link::{Handle, Perception};
use crate::runtime::perception::VisionState;
use crate::runtime::station::Station;
use crate::script::failure::{Failure, Kind};
use crate::vision::volume::FixtureView;
use mlua::{IntoLuaMulti, Lua, MultiValue, Table, Value};

/// Where the tagged fixture holds its tag by default, in the tool frame (mm).
const FIXTURE_POINT: [f64; 3] = [60.0, 0.0, 0.0];

/// The views of `calib.volume(list)`: `{ q = {…}, pixel = {u, v}, depth = mm }` each.
fn views(lua: &Lua, list: &Table, joints: usize) -> mlua::Result<Vec<FixtureView>> {
    let mut out = Vec::new();
    for (k, item) in list.sequence_values::<Value>().enumerate() {
        let Value::Table(t) = item? else {
            return Err(misuse(
                lua,
                format!(
                    "pose {}: give a table {{ q = {{…}}, pixel = {{u, v}}, depth = mm }} (fixture.observe gives pixel and depth)",
                    k + 1
                ),
            ));
        };
        let q = numbers(
            &t.get::<Value>("q")?,
            &format!("pose {} q", k + 1),
            Some(joints),
        )
        .map_err(|e| misuse(lua, e))?;
        let pixel = numbers(
            &t.get::<Value>("pixel")?,
            &format!("pose {} pixel", k + 1),
            Some(2),
        )
        .map_err(|e| misuse(lua, e))?;
        let depth = match t.get::<Value>("depth")? {
            Value::Number(d) => d,
            Value::Integer(d) => d as f64,
            other => {
                return Err(misuse(
                    lua,
                    format!(
                        "pose {}: depth is {}: give the camera depth at the pixel (mm, cam.depth_at)",
                        k + 1,
                        other.type_name()
                    ),
                ));
            }
        };
        if q.len() != joints || pixel.len() != 2 {
            return Err(misuse(
                lua,
                format!(
                    "pose {}: {} joint angles and {} pixel coordinates: give {joints} angles (rad) and u, v (px)",
                    k + 1,
                    q.len(),
                    pixel.len()
                ),
            ));
        }
        out.push(FixtureView {
            q,
            pixel: [pixel[0], pixel[1]],
            depth_mm: depth,
        });
    }
    Ok(out)
}

pub(super) fn install(lua: &Lua, station: Handle<Perception>) -> mlua::Result<()> {
    add_heavy(
        lua,
        ("calib", "volume"),
        &station,
        false,
        calib_volume_start,
        calib_volume_result,
    )
}

/// `calib.volume(poses, opts)`, started: the joint fit handed to a job.
fn calib_volume_start(
    lua: &Lua,
    st: &Handle<Perception>,
    (list, opts): (Table, Option<Table>),
) -> mlua::Result<MultiValue> {
    let mut s = st
        .lock_in_task(lua, "calib.volume")
        .map_err(|e| misuse(lua, e))?;
    let robot = s.model().clone();
    let views = views(lua, &list, robot.joints())?;
    let point = match opts.as_ref().map(|o| o.get::<Value>("point")).transpose()? {
        None | Some(Value::Nil) => FIXTURE_POINT,
        Some(v) => {
            let p = numbers(&v, "point", Some(3)).map_err(|e| misuse(lua, e))?;
            if p.len() != 3 {
                return Err(misuse(lua, "point: give {x, y, z} in the tool frame (mm)"));
            }
            [p[0], p[1], p[2]]
        }
    };
    let Some(vs) = s.vision() else {
        let e = Failure::new(Kind::NoCamera, "calib.volume needs the camera");
        return (false, e.to_lua(lua)?).into_lua_multi(lua);
    };
    let Some(cal) = vs.calibration() else {
        return (false, Failure::not_calibrated().to_lua(lua)?).into_lua_multi(lua);
    };
    let (k, camera, corners) = (vs.intrinsics(), cal.pose, cal.corners.clone());
    // Hundreds of FK evaluations per pose and a fit per left-out pose: a job.
    s.start_job("the volume fit", move || {
        JobOutput::VolumeFit(
            crate::vision::volume::fit(&robot, &k, &camera, &corners, &views, point).map(Box::new),
        )
    })
    .map_err(|e| misuse(lua, e))?;
    true.into_lua_multi(lua)
}

/// `calib.volume(poses, opts)`, finished: the fit in use, saved unless `opts.save == false`.
fn calib_volume_result(
    lua: &Lua,
    st: &Handle<Perception>,
    (_poses, opts): (Value, Option<Table>),
) -> mlua::Result<MultiValue> {
    // As before: saved unless `save = false` is given.
    let save = opts.and_then(|o| o.get::<Option<bool>>("save").ok().flatten());
    let mut s = st.lock().map_err(poisoned)?;
    let fit = match s.take_job("volume fit") {
        Ok(JobOutput::VolumeFit(Ok(f))) => f,
        Ok(JobOutput::VolumeFit(Err(e))) => {
            let e = Failure::of_vision(Kind::Calibration, e);
            return e.nil_err(lua)?.into_lua_multi(lua);
        }
        Err(e) => {
            return Failure::new(Kind::Calibration, e)
                .nil_err(lua)?
                .into_lua_multi(lua);
        }
        Ok(other) => {
            let e = Failure::new(Kind::Calibration, other.unexpected("a volume fit"));
            return e.nil_err(lua)?.into_lua_multi(lua);
        }
    };
    let sag = &fit.sag;
    let t = lua.create_table()?;
    t.set("poses", sag.poses)?;
    t.set("before_rms_mm", sag.before_rms_mm)?;
    t.set("before_max_mm", sag.before_max_mm)?;
    t.set("rms_mm", sag.rms_mm)?;
    t.set("max_mm", sag.max_mm)?;
    t.set("leave_out_rms_mm", sag.leave_out_rms_mm)?;
    t.set(
        "residuals_mm",
        lua.create_sequence_from(sag.residuals_mm.clone())?,
    )?;
    t.set(
        "offsets",
        lua.create_sequence_from(sag.model.offsets.clone())?,
    )?;
    t.set(
        "compliance",
        lua.create_sequence_from(sag.model.compliance.clone())?,
    )?;
    t.set("depth_scale", fit.depth_scale)?;
    t.set("camera_shift_mm", fit.camera_shift_mm)?;
    t.set("camera_turn_mrad", fit.camera_turn_mrad)?;
    t.set("board_rms_px", fit.board_rms_px)?;
    t.set("fixture_rms_px", fit.fixture_rms_px)?;
    t.set("depth_rms_mm", fit.depth_rms_mm)?;
    s.set_sag(sag.model.clone(), fit.depth_scale);
    let data_dir = s.data_dir().to_path_buf();
    let stamp = s.provenance().clone();
    let mut errors: Vec<String> = Vec::new();
    if let Some(vs) = s.vision_mut() {
        let k = vs.intrinsics();
        vs.refit_camera(fit.camera, fit.depth_scale, &k);
        if let Some(cal) = vs.calibration()
            && save.unwrap_or(true)
            && let Err(e) = cal.save(&VisionState::calibration_path(&data_dir), &stamp)
        {
            errors.push(e.to_string());
        }
    }
    if save.unwrap_or(true)
        && let Err(e) = Station::save_sag(sag, &Station::sag_path(&data_dir), &stamp)
    {
        errors.push(e.to_string());
    }
    if !errors.is_empty() {
        s.note_lost_write(errors.join("; "));
        // Fitted and in use, but not on disk: a failure, with the fit kept in err.fit.
        let err = Failure::new(
            Kind::File,
            format!(
                "the volume was fitted and is used until armlab stops, but NOT saved ({}); err.fit holds the fit",
                errors.join("; ")
            ),
        )
        .to_lua(lua)?;
        err.raw_set("fit", t)?;
        return (Value::Nil, err).into_lua_multi(lua);
    }
    (Value::Table(t), Value::Nil).into_lua_multi(lua)
}

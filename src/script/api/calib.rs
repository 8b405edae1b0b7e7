//! `calib`: the camera's calibration from the board's AprilTags, the checkerboard views and
//! the intrinsics, the depth correction on the board and the colour windows fitted to the
//! room's light (each saved atomically under the data directory).

use super::InTask;
use super::cam::{ensure_frame, err, framed, no_camera};
use super::{add, add_heavy, misuse, poisoned};
use crate::runtime::job::JobOutput;
use crate::runtime::link::{Handle, Perception};
use crate::runtime::perception::VisionState;
use crate::script::failure::{Failure, Kind};
use mlua::{IntoLuaMulti, Lua, MultiValue, Table, Value};

pub(super) fn install(lua: &Lua, station: Handle<Perception>) -> mlua::Result<()> {
    let calib = lua.create_table()?;
    add(lua, &calib, "_from_tags", &station, calib_from_tags)?;
    add_heavy(
        lua,
        ("calib", "checkerboard"),
        &station,
        true,
        calib_checkerboard,
        calib_checkerboard_result,
    )?;
    add(lua, &calib, "views", &station, calib_views)?;
    add_heavy(
        lua,
        ("calib", "intrinsics"),
        &station,
        false,
        calib_intrinsics_start,
        calib_intrinsics_result,
    )?;
    add(lua, &calib, "_fit_depth", &station, calib_fit_depth)?;
    add(lua, &calib, "_colours", &station, calib_colours)?;
    add(lua, &calib, "extrinsics", &station, calib_extrinsics)?;
    add(
        lua,
        &calib,
        "reprojection_error",
        &station,
        calib_reprojection_error,
    )?;
    lua.globals().set("calib", calib)
}

/// Most inner corners a checkerboard side may have (a printed board has far fewer; the bound
/// keeps every corner count and allocation small).
const MAX_CORNERS: f64 = 64.0;

/// The checkerboard pattern from `{cols, rows, square}` (default 9 × 6 of 25 mm).
fn pattern_from(
    lua: &Lua,
    opts: Option<&Table>,
) -> mlua::Result<crate::vision::intrinsics::Pattern> {
    let get = |k: &str, d: f64| -> mlua::Result<f64> {
        Ok(match opts {
            Some(o) => o.get::<Option<f64>>(k)?.unwrap_or(d),
            None => d,
        })
    };
    let (cols, rows, square) = (get("cols", 9.0)?, get("rows", 6.0)?, get("square", 25.0)?);
    let count = |n: f64| (3.0..=MAX_CORNERS).contains(&n) && n.fract() == 0.0;
    if !(count(cols) && count(rows) && cols != rows) {
        return Err(misuse(
            lua,
            format!(
                "a {cols}×{rows} checkerboard: give whole inner-corner counts from 3 to {MAX_CORNERS}, different from each other (e.g. cols = 9, rows = 6)"
            ),
        ));
    }
    if !(square > 0.0 && square < 200.0) {
        return Err(misuse(
            lua,
            format!("square {square} mm must be between 0 and 200"),
        ));
    }
    Ok(crate::vision::intrinsics::Pattern {
        cols: cols as usize,
        rows: rows as usize,
        square,
    })
}

/// The Lua function `calib._from_tags`.
fn calib_from_tags(lua: &Lua, st: &Handle<Perception>, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let data_dir = s.data_dir().to_path_buf();
    let stamp = s.provenance().clone();
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return e.nil_err(lua),
    };
    let k = vs.intrinsics();
    match crate::vision::extrinsics::from_tags(vs.workcell(), &k, vs.tags()) {
        Ok(cal) => {
            let p = cal.pose.position();
            let mut msg = format!(
                "calibrated from tags {:?}: camera at ({:.1}, {:.1}, {:.1}) mm, reprojection {:.2} px",
                cal.tags, p.x, p.y, p.z, cal.rms_px
            );
            // A tag not seen, left out or turned is worth more than a line in the script's
            // message: the camera rests on fewer corners, or the config is wrong and every
            // later run would hit it again.
            let mut warnings = cal.warnings(vs.workcell());
            warnings.extend(cal.turned.iter().map(|t| t.message()));
            for w in &warnings {
                msg.push_str(&format!("; {w}"));
            }
            let path = VisionState::calibration_path(&data_dir);
            let unsaved = cal.save(&path, &stamp).err().map(|e| {
                Failure::new(
                    Kind::File,
                    format!("{msg}; but NOT saved ({e}): it is used until armlab stops"),
                )
            });
            // A new pose invalidates a correction fitted against the old one: it goes too.
            vs.set_calibration(cal);
            for w in warnings {
                s.log(crate::runtime::log_book::Level::Warn, "calib", w);
            }
            match unsaved {
                Some(e) => {
                    s.note_lost_write(format!("{}: {e}", path.display()));
                    e.nil_err(lua)
                }
                None => Ok((Value::Boolean(true), Value::String(lua.create_string(msg)?))),
            }
        }
        Err(e) => err(
            lua,
            Kind::Calibration,
            format!("{e} (the previous calibration is kept)"),
        ),
    }
}

/// `calib.checkerboard(opts)`, started: the corner search handed to a job.
fn calib_checkerboard(
    lua: &Lua,
    st: &Handle<Perception>,
    opts: Option<Table>,
) -> mlua::Result<(Value, Value)> {
    let pattern = pattern_from(lua, opts.as_ref())?;
    let mut s = st
        .lock_in_task(lua, "calib.checkerboard")
        .map_err(|e| misuse(lua, e))?;
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return e.nil_err(lua),
    };
    let Some(frame) = vs.frame().cloned() else {
        return no_camera(lua);
    };
    vs.look_for(pattern);
    s.start_job("the checkerboard search", move || {
        JobOutput::Corners(crate::vision::intrinsics::find_corners(&frame, &pattern))
    })
    .map_err(|e| misuse(lua, e))?;
    Ok((Value::Boolean(true), Value::Nil))
}

/// `calib.checkerboard(opts)`, finished: the view kept, and how many there are.
fn calib_checkerboard_result(
    lua: &Lua,
    st: &Handle<Perception>,
    (): (),
) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let found = match s.take_job("checkerboard search") {
        Ok(JobOutput::Corners(r)) => r.map_err(|e| Failure::of_vision(Kind::Vision, e)),
        Ok(other) => Err(Failure::new(
            Kind::Vision,
            other.unexpected("a checkerboard search"),
        )),
        Err(e) => Err(Failure::new(Kind::Vision, e)),
    };
    let Some(vs) = s.vision_mut() else {
        return no_camera(lua);
    };
    match found {
        Ok(Some(corners)) => {
            let n = vs.add_view(corners);
            Ok((Value::Boolean(true), Value::Integer(n as i64)))
        }
        Ok(None) => {
            let board = vs
                .pattern()
                .map_or(String::new(), |p| format!("{}×{} ", p.cols, p.rows));
            err(
                lua,
                Kind::Calibration,
                format!(
                    "no {board}checkerboard in view (all its inner corners must be visible, not too steep, not too small)"
                ),
            )
        }
        Err(e) => e.nil_err(lua),
    }
}

/// The Lua function `calib.views`.
fn calib_views(_: &Lua, st: &Handle<Perception>, clear: Option<bool>) -> mlua::Result<usize> {
    let mut s = st.lock().map_err(poisoned)?;
    let Some(vs) = s.vision_mut() else {
        return Ok(0);
    };
    if clear == Some(true) {
        vs.clear_views();
    }
    Ok(vs.views().len())
}

/// `calib.intrinsics(opts)`, started: calibrateCamera over the views handed to a job.
fn calib_intrinsics_start(
    lua: &Lua,
    st: &Handle<Perception>,
    opts: Option<Table>,
) -> mlua::Result<MultiValue> {
    let drop_above: Option<f64> = opts
        .as_ref()
        .and_then(|o| o.get::<Option<f64>>("drop_above_px").ok().flatten());
    let mut s = st
        .lock_in_task(lua, "calib.intrinsics")
        .map_err(|e| misuse(lua, e))?;
    let Some(vs) = s.vision_mut() else {
        return (false, Failure::no_camera().to_lua(lua)?).into_lua_multi(lua);
    };
    let Some(pattern) = vs.pattern() else {
        let e = Failure::new(
            Kind::Calibration,
            "no checkerboard views: at least 3 are needed; capture them with calib.checkerboard() first",
        );
        return (false, e.to_lua(lua)?).into_lua_multi(lua);
    };
    let current = vs.intrinsics();
    let views = vs.views().to_vec();
    // calibrateCamera takes seconds over many views: a job, waited for.
    s.start_job("the intrinsic calibration", move || {
        JobOutput::IntrinsicsFit(crate::vision::intrinsics::calibrate(
            &views,
            &pattern,
            current.width,
            current.height,
            drop_above,
        ))
    })
    .map_err(|e| misuse(lua, e))?;
    true.into_lua_multi(lua)
}

/// `calib.intrinsics(opts)`, finished: the fit, compared, saved unless `opts.save == false`.
fn calib_intrinsics_result(
    lua: &Lua,
    st: &Handle<Perception>,
    opts: Option<Table>,
) -> mlua::Result<(Value, Value)> {
    // As before: saved unless `save = false` is given.
    let save = opts.and_then(|o| o.get::<Option<bool>>("save").ok().flatten());
    let mut s = st.lock().map_err(poisoned)?;
    let data_dir = s.data_dir().to_path_buf();
    let stamp = s.provenance().clone();
    let fit = match s.take_job("intrinsic calibration") {
        Ok(JobOutput::IntrinsicsFit(Ok(f))) => f,
        Ok(JobOutput::IntrinsicsFit(Err(e))) => {
            return Failure::of_vision(Kind::Calibration, e).nil_err(lua);
        }
        Err(e) => return err(lua, Kind::Calibration, e),
        Ok(other) => {
            return err(
                lua,
                Kind::Calibration,
                other.unexpected("an intrinsic calibration"),
            );
        }
    };
    let Some(vs) = s.vision_mut() else {
        return no_camera(lua);
    };
    let current = vs.intrinsics();
    let t = lua.create_table()?;
    let k = &fit.intrinsics;
    t.set("fx", k.fx)?;
    t.set("fy", k.fy)?;
    t.set("cx", k.cx)?;
    t.set("cy", k.cy)?;
    t.set("dist", lua.create_sequence_from(k.dist)?)?;
    t.set("rms_px", fit.rms_px)?;
    t.set(
        "per_view_px",
        lua.create_sequence_from(fit.per_view_px.clone())?,
    )?;
    t.set(
        "dropped",
        lua.create_sequence_from(fit.dropped.iter().map(|i| i + 1))?,
    )?;
    t.set("drop_limit_px", fit.drop_limit_px)?;
    t.set("views", vs.views().len())?;
    let cmp = lua.create_table()?;
    for (i, (name, a, b, d, pct)) in crate::vision::intrinsics::compare(k, &current)
        .into_iter()
        .enumerate()
    {
        let row = lua.create_table()?;
        row.set("name", name)?;
        row.set("fit", a)?;
        row.set("camera", b)?;
        row.set("diff", d)?;
        if pct.is_finite() {
            row.set("percent", pct)?;
        }
        cmp.set(i + 1, row)?;
    }
    t.set("compare", cmp)?;
    t.set(
        "distortion_diff_px",
        crate::vision::intrinsics::distortion_difference_px(k, &current),
    )?;
    if save.unwrap_or(true) {
        let path = VisionState::intrinsics_path(&data_dir);
        if let Err(e) = fit.save(&path, &stamp) {
            s.note_lost_write(format!("{}: {e}", path.display()));
            let e = Failure::new(
                Kind::File,
                format!("the intrinsics were fitted but NOT saved ({e}); err.fit holds them"),
            );
            let e = e.to_lua(lua)?;
            e.raw_set("fit", t)?;
            return Ok((Value::Nil, Value::Table(e)));
        }
    }
    Ok((Value::Table(t), Value::Nil))
}

/// The calibration's camera pose and the current frame (taken now if there is none), or why
/// not: what the fits on the board start from.
fn posed(
    vs: &mut VisionState,
    now: f64,
) -> Result<
    (
        crate::camera::model::CameraPose,
        std::sync::Arc<crate::camera::Frame>,
    ),
    Failure,
> {
    let pose = vs
        .calibration()
        .map(|c| c.pose)
        .ok_or_else(Failure::not_calibrated)?;
    ensure_frame(vs, now)?;
    let frame = vs
        .frame()
        .cloned()
        .ok_or_else(|| Failure::new(Kind::Camera, "no frame"))?;
    Ok((pose, frame))
}

/// The Lua function `calib._fit_depth`.
fn calib_fit_depth(lua: &Lua, st: &Handle<Perception>, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let now = s.now();
    let scale = s.depth_scale();
    let Some(vs) = s.vision_mut() else {
        return no_camera(lua);
    };
    let (pose, f) = match posed(vs, now) {
        Ok(p) => p,
        Err(e) => return e.nil_err(lua),
    };
    match crate::vision::geometry::DepthCorrection::fit(&f, &pose, &vs.workcell().board) {
        Ok((c, r)) => {
            // Above the board, the range scale the volume calibration fitted.
            let k = vs.intrinsics();
            vs.set_depth_correction(c.with_range_scale(scale, &k, &pose));
            let msg = format!(
                "depth corrected: the board plane reads {:.2} mm rms before, {:.2} mm after ({} board pixels; {} off the plane, blocks, left out of both)",
                r.before_rms_mm, r.after_rms_mm, r.samples, r.excluded
            );
            Ok((Value::Boolean(true), Value::String(lua.create_string(msg)?)))
        }
        Err(e) => err(lua, Kind::Calibration, e),
    }
}

/// The Lua function `calib._colours`: the colour windows fitted on the current frame, saved
/// and used.
fn calib_colours(lua: &Lua, st: &Handle<Perception>, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let now = s.now();
    let (data_dir, stamp) = (s.data_dir().to_path_buf(), s.provenance().clone());
    let Some(vs) = s.vision_mut() else {
        return no_camera(lua);
    };
    let (pose, f) = match posed(vs, now) {
        Ok(p) => p,
        Err(e) => return e.nil_err(lua),
    };
    let cfg = &vs.workcell().vision;
    let fitted =
        match crate::vision::blocks::palette::fit_colours(&f, &pose, vs.depth_correction(), cfg) {
            Ok(fitted) => fitted,
            Err(e) => return err(lua, Kind::Calibration, e),
        };
    let path = VisionState::colours_path(&data_dir);
    if let Err(e) = crate::vision::blocks::palette::save(&path, &fitted, &stamp) {
        return err(lua, Kind::File, e);
    }
    vs.use_colours(crate::vision::blocks::palette::with_fitted(cfg, &fitted));
    let t = lua.create_table()?;
    let mut said = Vec::new();
    for c in &fitted {
        let e = lua.create_table()?;
        e.set("hue", c.window().hue.to_vec())?;
        e.set("was", c.was().to_vec())?;
        e.set("peak", c.peak())?;
        e.set("pixels", c.pixels())?;
        t.set(c.window().colour.name(), e)?;
        said.push(format!(
            "{} {:.0}–{:.0} (was {:.0}–{:.0}; its paint at {:.1})",
            c.window().colour.name(),
            c.window().hue[0],
            c.window().hue[1],
            c.was()[0],
            c.was()[1],
            c.peak()
        ));
    }
    s.log(
        crate::runtime::log_book::Level::Info,
        "vision",
        format!(
            "colour windows fitted and saved to {}: {}",
            path.display(),
            said.join(", ")
        ),
    );
    Ok((Value::Table(t), Value::Nil))
}

/// The Lua function `calib.extrinsics`.
fn calib_extrinsics(lua: &Lua, st: &Handle<Perception>, (): ()) -> mlua::Result<(Value, Value)> {
    let s = st.lock().map_err(poisoned)?;
    match s.vision().and_then(|v| v.calibration()) {
        Some(c) => {
            let rows = c.pose.world_to_camera().to_rows();
            let t: Vec<Table> = rows
                .iter()
                .map(|r| lua.create_sequence_from(r.to_vec()))
                .collect::<mlua::Result<_>>()?;
            Ok((Value::Table(lua.create_sequence_from(t)?), Value::Nil))
        }
        None => Failure::not_calibrated().nil_err(lua),
    }
}

/// The Lua function `calib.reprojection_error`.
fn calib_reprojection_error(
    lua: &Lua,
    st: &Handle<Perception>,
    (): (),
) -> mlua::Result<(Value, Value)> {
    let s = st.lock().map_err(poisoned)?;
    match s.vision().and_then(|v| v.calibration()) {
        Some(c) => Ok((Value::Number(c.rms_px), Value::Nil)),
        None => Failure::not_calibrated().nil_err(lua),
    }
}

#[cfg(test)]
mod tests {
    use super::super::hostile::{lua, options, spec};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        #[test]
        fn pattern_from_gives_only_boards_that_can_be_searched(s in spec()) {
            let lua = lua();
            let opts = options(&lua, &s);
            if let Ok(p) = pattern_from(&lua, opts.as_ref()) {
                prop_assert!((3..=64).contains(&p.cols) && (3..=64).contains(&p.rows) && p.cols != p.rows, "{:?}", p);
                prop_assert!(p.square > 0.0 && p.square < 200.0, "{:?}", p);
            }
        }
    }
}

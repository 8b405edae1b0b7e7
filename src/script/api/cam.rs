//! `cam` and `calib`: frames, tags, pixel ↔ world, images for people, and the calibration from
//! the board's AprilTags (saved atomically under the data directory).

use super::{add, misuse, poisoned};
use crate::camera::model::project;
use crate::runtime::job::JobOutput;
use crate::runtime::station::{Station, VisionState};
use crate::script::control::Link;
use crate::vision::geometry::{DepthFill, corrected_depth, pixel_to_world};
use mlua::{IntoLuaMulti, Lua, MultiValue, Table, Value};

const NO_CAMERA: &str = "this station has no camera";

fn no_camera(lua: &Lua) -> mlua::Result<(Value, Value)> {
    Ok((Value::Nil, Value::String(lua.create_string(NO_CAMERA)?)))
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

fn err(lua: &Lua, e: impl Into<String>) -> mlua::Result<(Value, Value)> {
    Ok((Value::Nil, Value::String(lua.create_string(e.into())?)))
}

/// The current frame, grabbing one if none was taken yet.
fn ensure_frame(v: &mut VisionState, now: f64) -> Result<(), String> {
    if v.frame.is_none() {
        v.grab(now)?;
    }
    Ok(())
}

/// The depth fill of a pixel call's options: `exact = true` reads that pixel alone, else the
/// median of the nearest valid readings.
fn fill_of(opts: &Option<Table>) -> DepthFill {
    let exact = opts
        .as_ref()
        .and_then(|o| o.get::<Option<bool>>("exact").ok().flatten())
        .unwrap_or(false);
    if exact {
        DepthFill::Exact
    } else {
        DepthFill::Median
    }
}

/// The station's camera state with a current frame, or why there is none: the preamble of
/// every call that reads a frame (each then fails in its own documented way).
fn framed(s: &mut Station) -> Result<&mut VisionState, String> {
    let now = s.now;
    let v = s.vision.as_mut().ok_or_else(|| NO_CAMERA.to_string())?;
    ensure_frame(v, now)?;
    Ok(v)
}

pub(super) fn install(lua: &Lua, station: Link) -> mlua::Result<()> {
    let cam = lua.create_table()?;
    add(lua, &cam, "_capture", &station, cam_capture)?;
    add(lua, &cam, "_frame", &station, cam_frame)?;
    add(lua, &cam, "tags", &station, cam_tags)?;
    add(lua, &cam, "pixel_to_world", &station, cam_pixel_to_world)?;
    add(lua, &cam, "depth_at", &station, cam_depth_at)?;
    add(lua, &cam, "world_to_pixel", &station, cam_world_to_pixel)?;
    add(lua, &cam, "save_image", &station, cam_save_image)?;
    lua.globals().set("cam", cam)?;

    let calib = lua.create_table()?;
    add(lua, &calib, "_from_tags", &station, calib_from_tags)?;
    add(lua, &calib, "_checkerboard", &station, calib_checkerboard)?;
    add(
        lua,
        &calib,
        "_checkerboard_result",
        &station,
        calib_checkerboard_result,
    )?;
    add(lua, &calib, "views", &station, calib_views)?;
    add(
        lua,
        &calib,
        "_intrinsics_start",
        &station,
        calib_intrinsics_start,
    )?;
    add(
        lua,
        &calib,
        "_intrinsics_result",
        &station,
        calib_intrinsics_result,
    )?;
    add(lua, &calib, "_fit_depth", &station, calib_fit_depth)?;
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

/// The Lua function `cam._capture`.
fn cam_capture(lua: &Lua, st: &Link, (): ()) -> mlua::Result<MultiValue> {
    let mut s = st
        .lock_in_task(lua, "cam.frame")
        .map_err(|e| misuse(lua, e))?;
    let now = s.now;
    let Some(v) = s.vision.as_mut() else {
        return (false, NO_CAMERA, "expected").into_lua_multi(lua);
    };
    if let Err(e) = v.worker.request(now) {
        return (false, e, "expected").into_lua_multi(lua);
    }
    s.wait = Some(crate::runtime::station::Wait::Camera);
    true.into_lua_multi(lua)
}

/// The Lua function `cam._frame`.
fn cam_frame(lua: &Lua, st: &Link, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let v = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return err(lua, e),
    };
    let f = v
        .frame
        .as_ref()
        .ok_or_else(|| mlua::Error::RuntimeError("no frame".into()))?;
    let t = lua.create_table()?;
    t.set("width", f.width)?;
    t.set("height", f.height)?;
    t.set("t", f.timestamp)?;
    t.set("seq", f.seq)?;
    t.set("tags", v.tags.len())?;
    t.set("fps", v.fps())?;
    Ok((Value::Table(t), Value::Nil))
}

/// The Lua function `cam.tags`.
fn cam_tags(lua: &Lua, st: &Link, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let v = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return err(lua, e),
    };
    let list = lua.create_table()?;
    for (i, d) in v.tags.iter().enumerate() {
        let t = lua.create_table()?;
        t.set("id", d.id)?;
        t.set("centre", lua.create_sequence_from(d.centre)?)?;
        let corners: Vec<Table> = d
            .corners
            .iter()
            .map(|c| lua.create_sequence_from(*c))
            .collect::<mlua::Result<_>>()?;
        t.set("corners", lua.create_sequence_from(corners)?)?;
        t.set("margin", d.margin)?;
        list.set(i + 1, t)?;
    }
    Ok((Value::Table(list), Value::Nil))
}

/// The Lua function `cam.pixel_to_world`.
fn cam_pixel_to_world(
    lua: &Lua,
    st: &Link,
    (u, v, opts): (f64, f64, Option<Table>),
) -> mlua::Result<(Value, Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => {
            return Ok((Value::Nil, Value::String(lua.create_string(e)?), Value::Nil));
        }
    };
    let Some(cal) = vs.calibration.as_ref() else {
        return Ok((
            Value::Nil,
            Value::String(
                lua.create_string("the camera is not calibrated: run calib.from_tags() first")?,
            ),
            Value::Nil,
        ));
    };
    let fill = fill_of(&opts);
    let Some(f) = vs.frame.as_ref() else {
        return Ok((Value::Nil, Value::Nil, Value::Nil));
    };
    if !(u >= 0.0 && v >= 0.0) {
        return Err(misuse(
            lua,
            format!("pixel ({u}, {v}) must be non-negative"),
        ));
    }
    match pixel_to_world(f, &cal.pose, u, v, fill, vs.depth_correction.as_ref()) {
        Ok(p) => Ok((Value::Number(p.x), Value::Number(p.y), Value::Number(p.z))),
        Err(e) => Ok((Value::Nil, Value::String(lua.create_string(e)?), Value::Nil)),
    }
}

/// The Lua function `cam.depth_at`.
fn cam_depth_at(
    lua: &Lua,
    st: &Link,
    (u, v, opts): (f64, f64, Option<Table>),
) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return err(lua, e),
    };
    if !(u >= 0.0 && v >= 0.0) {
        return Err(misuse(
            lua,
            format!("pixel ({u}, {v}) must be non-negative"),
        ));
    }
    let Some(f) = vs.frame.as_ref() else {
        return err(lua, "no frame".to_string());
    };
    match corrected_depth(f, u, v, fill_of(&opts), vs.depth_correction.as_ref()) {
        Ok(z) => Ok((Value::Number(z), Value::Nil)),
        Err(e) => err(lua, e),
    }
}

/// The Lua function `cam.world_to_pixel`.
fn cam_world_to_pixel(
    lua: &Lua,
    st: &Link,
    (x, y, z): (f64, f64, f64),
) -> mlua::Result<(Value, Value)> {
    let s = st.lock().map_err(poisoned)?;
    let Some(vs) = s.vision.as_ref() else {
        return no_camera(lua);
    };
    let Some(cal) = vs.calibration.as_ref() else {
        return err(
            lua,
            "the camera is not calibrated: run calib.from_tags() first",
        );
    };
    match project(
        &vs.intrinsics(),
        &cal.pose,
        &nalgebra::Vector3::new(x, y, z),
    ) {
        Some((u, v, _)) => Ok((Value::Number(u), Value::Number(v))),
        None => err(lua, format!("({x}, {y}, {z}) is behind the camera")),
    }
}

/// The Lua function `cam.save_image`.
fn cam_save_image(
    lua: &Lua,
    st: &Link,
    (kind, name): (String, String),
) -> mlua::Result<(Value, Value)> {
    if !(name.ends_with(".png") && super::is_plain_file_name(&name)) {
        return Err(misuse(
            lua,
            format!(
                "cam.save_image(\"{kind}\", \"{name}\"): give a plain file name ending in .png (it goes to the data directory)"
            ),
        ));
    }
    let mut s = st.lock().map_err(poisoned)?;
    let path = s.data_dir.join(&name);
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return err(lua, e),
    };
    let Some(f) = vs.frame.as_ref() else {
        return no_camera(lua);
    };
    let result = match kind.as_str() {
        "rgb" => {
            crate::camera::replay::save_rgb_png(&path, &f.rgb, f.height).map_err(|e| e.to_string())
        }
        "depth" => crate::camera::replay::save_depth_png(&path, &f.depth, f.height)
            .map_err(|e| e.to_string()),
        "tags" => {
            crate::vision::overlay::draw_tags(&f.rgb, f.width, f.height, &vs.tags).and_then(|img| {
                crate::camera::replay::save_rgb_png(&path, &img, f.height)
                    .map_err(|e| e.to_string())
            })
        }
        "workspace" => match vs.calibration.as_ref() {
            None => {
                Err("the workspace view needs a calibration: run calib.from_tags() first".into())
            }
            Some(cal) => crate::vision::workspace::WorkspaceView::new(
                &f.intrinsics,
                &cal.pose,
                &vs.workcell.board,
                f.width,
                f.height,
            )
            .and_then(|view| {
                crate::camera::replay::save_rgb_png(&path, &view.warp(f), view.size.1)
                    .map_err(|e| e.to_string())
            }),
        },
        "grid" => match vs.calibration.as_ref() {
            None => Err("the grid overlay needs a calibration: run calib.from_tags() first".into()),
            Some(cal) => crate::vision::overlay::draw_grid(f, &cal.pose, &vs.workcell.board)
                .and_then(|img| {
                    crate::camera::replay::save_rgb_png(&path, &img, f.height)
                        .map_err(|e| e.to_string())
                }),
        },
        "zmap" => match vs.calibration.as_ref() {
            None => {
                Err("the board height map needs a calibration: run calib.from_tags() first".into())
            }
            Some(cal) => {
                let img = crate::vision::overlay::board_z_map(
                    f,
                    &cal.pose,
                    vs.depth_correction.as_ref(),
                    &vs.workcell.board,
                    2.0,
                );
                crate::camera::replay::save_rgb_png(&path, &img, f.height)
                    .map_err(|e| e.to_string())
            }
        },
        other => {
            return Err(misuse(
                lua,
                format!(
                    "cam.save_image(\"{other}\"): say rgb, depth, tags, workspace, grid or zmap"
                ),
            ));
        }
    };
    std::fs::create_dir_all(s.data_dir.clone()).ok();
    match result {
        Ok(()) => Ok((Value::Boolean(true), Value::Nil)),
        Err(e) => err(lua, e),
    }
}

/// The Lua function `calib._from_tags`.
fn calib_from_tags(lua: &Lua, st: &Link, (): ()) -> mlua::Result<(bool, String)> {
    let mut s = st.lock().map_err(poisoned)?;
    let data_dir = s.data_dir.clone();
    let stamp = s.provenance.clone();
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return Ok((false, e)),
    };
    let k = vs.intrinsics();
    match crate::vision::extrinsics::from_tags(&vs.workcell, &k, &vs.tags) {
        Ok(cal) => {
            let p = cal.pose.position();
            let mut msg = format!(
                "calibrated from tags {:?}: camera at ({:.1}, {:.1}, {:.1}) mm, reprojection {:.2} px",
                cal.tags, p.x, p.y, p.z, cal.rms_px
            );
            for (id, why) in &cal.rejected {
                msg.push_str(&format!("; tag {id} ignored: {why}"));
            }
            let turned: Vec<String> = cal.turned.iter().map(|t| t.message()).collect();
            for t in &turned {
                msg.push_str(&format!("; {t}"));
            }
            let path = VisionState::calibration_path(&data_dir);
            if let Err(e) = cal.save(&path, &stamp) {
                msg.push_str(&format!("; NOT saved: {e}"));
            }
            vs.calibration = Some(cal);
            // A new pose invalidates a correction fitted against the old one.
            vs.depth_correction = None;
            // A turned tag is worth more than a line in the script's message: the
            // config is wrong and every later run would hit it again.
            for t in turned {
                s.log(crate::runtime::log_book::Level::Warn, "calib", t);
            }
            let _ = lua;
            Ok((true, msg))
        }
        Err(e) => Ok((false, format!("{e} (the previous calibration is kept)"))),
    }
}

/// The Lua function `calib._checkerboard`.
fn calib_checkerboard(lua: &Lua, st: &Link, opts: Option<Table>) -> mlua::Result<(Value, Value)> {
    let pattern = pattern_from(lua, opts.as_ref())?;
    let mut s = st
        .lock_in_task(lua, "calib.checkerboard")
        .map_err(|e| misuse(lua, e))?;
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return Ok((Value::Boolean(false), Value::String(lua.create_string(e)?))),
    };
    let Some(frame) = vs.frame.clone() else {
        return no_camera(lua);
    };
    if vs.pattern.is_some_and(|p| p != pattern) {
        vs.views.clear();
    }
    vs.pattern = Some(pattern);
    s.start_job("the checkerboard search", move || {
        JobOutput::Corners(crate::vision::intrinsics::find_corners(&frame, &pattern))
    })
    .map_err(|e| misuse(lua, e))?;
    Ok((Value::Boolean(true), Value::Nil))
}

/// The Lua function `calib._checkerboard_result`.
fn calib_checkerboard_result(lua: &Lua, st: &Link, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let found = match s.take_job("checkerboard search") {
        Ok(JobOutput::Corners(r)) => r,
        Ok(other) => Err(other.unexpected("a checkerboard search")),
        Err(e) => Err(e),
    };
    let Some(vs) = s.vision.as_mut() else {
        return no_camera(lua);
    };
    match found {
        Ok(Some(corners)) => {
            vs.views.push(corners);
            Ok((Value::Boolean(true), Value::Integer(vs.views.len() as i64)))
        }
        Ok(None) => {
            let board = vs
                .pattern
                .map_or(String::new(), |p| format!("{}×{} ", p.cols, p.rows));
            Ok((Value::Boolean(false), Value::String(lua.create_string(format!(
                "no {board}checkerboard in view (all its inner corners must be visible, not too steep, not too small)"
            ))?)))
        }
        Err(e) => Ok((Value::Boolean(false), Value::String(lua.create_string(e)?))),
    }
}

/// The Lua function `calib.views`.
fn calib_views(_: &Lua, st: &Link, clear: Option<bool>) -> mlua::Result<usize> {
    let mut s = st.lock().map_err(poisoned)?;
    let Some(vs) = s.vision.as_mut() else {
        return Ok(0);
    };
    if clear == Some(true) {
        vs.views.clear();
    }
    Ok(vs.views.len())
}

/// The Lua function `calib._intrinsics_start`.
fn calib_intrinsics_start(lua: &Lua, st: &Link, opts: Option<Table>) -> mlua::Result<MultiValue> {
    let drop_above: Option<f64> = opts
        .as_ref()
        .and_then(|o| o.get::<Option<f64>>("drop_above_px").ok().flatten());
    let mut s = st
        .lock_in_task(lua, "calib.intrinsics")
        .map_err(|e| misuse(lua, e))?;
    let Some(vs) = s.vision.as_mut() else {
        return (false, NO_CAMERA, "expected").into_lua_multi(lua);
    };
    let Some(pattern) = vs.pattern else {
        return (
            false,
            "no checkerboard views: at least 3 are needed; capture them with calib.checkerboard() first",
            "expected",
        )
            .into_lua_multi(lua);
    };
    let current = vs.intrinsics();
    let views = vs.views.clone();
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

/// The Lua function `calib._intrinsics_result`.
fn calib_intrinsics_result(
    lua: &Lua,
    st: &Link,
    save: Option<bool>,
) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let data_dir = s.data_dir.clone();
    let stamp = s.provenance.clone();
    let fit = match s.take_job("intrinsic calibration") {
        Ok(JobOutput::IntrinsicsFit(Ok(f))) => f,
        Ok(JobOutput::IntrinsicsFit(Err(e))) | Err(e) => return err(lua, e),
        Ok(other) => return err(lua, other.unexpected("an intrinsic calibration")),
    };
    let Some(vs) = s.vision.as_mut() else {
        return err(lua, NO_CAMERA);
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
    t.set("views", vs.views.len())?;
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
            t.set("save_error", e)?;
        }
    }
    Ok((Value::Table(t), Value::Nil))
}

/// The Lua function `calib._fit_depth`.
fn calib_fit_depth(_: &Lua, st: &Link, (): ()) -> mlua::Result<(bool, String)> {
    let mut s = st.lock().map_err(poisoned)?;
    let now = s.now;
    let scale = s.depth_scale;
    let Some(vs) = s.vision.as_mut() else {
        return Ok((false, NO_CAMERA.to_string()));
    };
    let Some(pose) = vs.calibration.as_ref().map(|c| c.pose) else {
        return Ok((false, "calibrate first (calib.from_tags())".to_string()));
    };
    if let Err(e) = ensure_frame(vs, now) {
        return Ok((false, e));
    }
    let Some(f) = vs.frame.as_ref() else {
        return Ok((false, "no frame".to_string()));
    };
    match crate::vision::geometry::DepthCorrection::fit(f, &pose, &vs.workcell.board) {
        Ok((c, r)) => {
            // Above the board, the range scale the volume calibration fitted.
            let k = vs.intrinsics();
            vs.depth_correction = Some(c.with_range_scale(scale, &k, &pose));
            Ok((
                true,
                format!(
                    "depth corrected: the board plane reads {:.2} mm rms before, {:.2} mm after ({} board pixels; {} off the plane, blocks, left out of both)",
                    r.before_rms_mm, r.after_rms_mm, r.samples, r.excluded
                ),
            ))
        }
        Err(e) => Ok((false, e)),
    }
}

/// The Lua function `calib.extrinsics`.
fn calib_extrinsics(lua: &Lua, st: &Link, (): ()) -> mlua::Result<(Value, Value)> {
    let s = st.lock().map_err(poisoned)?;
    match s.vision.as_ref().and_then(|v| v.calibration.as_ref()) {
        Some(c) => {
            let rows = c.pose.world_to_camera().to_rows();
            let t: Vec<Table> = rows
                .iter()
                .map(|r| lua.create_sequence_from(r.to_vec()))
                .collect::<mlua::Result<_>>()?;
            Ok((Value::Table(lua.create_sequence_from(t)?), Value::Nil))
        }
        None => err(lua, "not calibrated"),
    }
}

/// The Lua function `calib.reprojection_error`.
fn calib_reprojection_error(lua: &Lua, st: &Link, (): ()) -> mlua::Result<(Value, Value)> {
    let s = st.lock().map_err(poisoned)?;
    match s.vision.as_ref().and_then(|v| v.calibration.as_ref()) {
        Some(c) => Ok((Value::Number(c.rms_px), Value::Nil)),
        None => err(lua, "not calibrated"),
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

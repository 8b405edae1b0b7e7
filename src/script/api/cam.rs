//! `cam` and `calib`: frames, tags, pixel ↔ world, images for people, and the calibration from
//! the board's AprilTags (saved atomically under the data directory).

use super::InTask;
use super::{add, add_heavy, misuse, poisoned};
use crate::camera::model::project;
use crate::runtime::job::JobOutput;
use crate::runtime::link::{Handle, Held, Perception};
use crate::runtime::perception::VisionState;
use crate::runtime::vision_worker::TagSearch;
use crate::script::failure::{Failure, Kind};
use crate::vision::error::VisionError;
use crate::vision::geometry::{DepthFill, corrected_depth, pixel_to_world};
use mlua::{IntoLuaMulti, Lua, MultiValue, Table, Value};

fn no_camera(lua: &Lua) -> mlua::Result<(Value, Value)> {
    Failure::no_camera().nil_err(lua)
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

/// `nil, err` of `kind` saying `e`.
fn err(lua: &Lua, kind: Kind, e: impl std::fmt::Display) -> mlua::Result<(Value, Value)> {
    Failure::new(kind, e).nil_err(lua)
}

/// The current frame, grabbing one if none was taken yet.
fn ensure_frame(v: &mut VisionState, now: f64) -> Result<(), Failure> {
    if v.frame().is_none() {
        v.grab(now).map_err(|e| Failure::new(Kind::Camera, e))?;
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
fn framed<'a>(s: &'a mut Held<'_, Perception>) -> Result<&'a mut VisionState, Failure> {
    let now = s.now();
    let v = s.vision_mut().ok_or_else(Failure::no_camera)?;
    ensure_frame(v, now)?;
    Ok(v)
}

pub(super) fn install(lua: &Lua, station: Handle<Perception>) -> mlua::Result<()> {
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

/// The option `frames` of a capture: how many frames of a still scene to fuse, a whole number
/// from 1 to [`crate::camera::fuse::MAX_FRAMES`]; absent, `default` (the workcell's).
fn frames_from(lua: &Lua, opts: Option<&Table>, default: usize) -> mlua::Result<usize> {
    let most = crate::camera::fuse::MAX_FRAMES;
    let bad = |what: String| {
        misuse(
            lua,
            format!(
                "frames = {what}: say how many frames of a still scene to fuse, a whole number from 1 to {most}"
            ),
        )
    };
    match opts.map(|o| o.get::<Value>("frames")).transpose()? {
        None | Some(Value::Nil) => Ok(default),
        Some(Value::Integer(n)) if (1..=most as i64).contains(&n) => Ok(n as usize),
        Some(Value::Number(x)) if x.fract() == 0.0 && (1.0..=most as f64).contains(&x) => {
            Ok(x as usize)
        }
        Some(Value::Integer(n)) => Err(bad(n.to_string())),
        Some(Value::Number(x)) => Err(bad(x.to_string())),
        Some(other) => Err(bad(format!("a {}", other.type_name()))),
    }
}

/// The Lua function `cam._capture`: `{full_search = true}` searches the whole frame for tags,
/// `{frames = n}` fuses n frames of a still scene (the workcell's `[vision] frames` if absent).
fn cam_capture(
    lua: &Lua,
    st: &Handle<Perception>,
    opts: Option<Table>,
) -> mlua::Result<MultiValue> {
    let search = if super::flag(lua, opts.as_ref(), "full_search")? {
        TagSearch::Whole
    } else {
        TagSearch::Tracked
    };
    let mut s = st
        .lock_in_task(lua, "cam.frame")
        .map_err(|e| misuse(lua, e))?;
    let now = s.now();
    let Some(v) = s.vision_mut() else {
        return (false, Failure::no_camera().to_lua(lua)?).into_lua_multi(lua);
    };
    let frames = frames_from(lua, opts.as_ref(), v.workcell().vision.frames)?;
    // The camera's thread refuses to fuse frames over which the arm's joints change; a move
    // just commanded has not changed them yet (and on the virtual clock the frames are all
    // of one instant), so the station's own word that the arm is under way is asked first.
    let moving = frames > 1 && s.arm_moving();
    let Some(v) = s.vision_mut() else {
        return (false, Failure::no_camera().to_lua(lua)?).into_lua_multi(lua);
    };
    if moving {
        let e = crate::camera::CameraError::Unfusable(format!(
            "the arm is moving while {frames} frames were to be fused: fuse frames with the arm \
             still (after its move has ended)"
        ));
        return (
            false,
            Failure::of_vision(Kind::Camera, e.into()).to_lua(lua)?,
        )
            .into_lua_multi(lua);
    }
    if let Err(e) = v.request(now, search, frames) {
        return (
            false,
            Failure::of_vision(Kind::Camera, e.into()).to_lua(lua)?,
        )
            .into_lua_multi(lua);
    }
    s.set_wait(Some(crate::runtime::station::Wait::Camera));
    true.into_lua_multi(lua)
}

/// The Lua function `cam._frame`.
fn cam_frame(lua: &Lua, st: &Handle<Perception>, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let v = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return e.nil_err(lua),
    };
    let f = v
        .frame()
        .ok_or_else(|| mlua::Error::RuntimeError("no frame".into()))?;
    let t = lua.create_table()?;
    t.set("width", f.width)?;
    t.set("height", f.height)?;
    t.set("t", f.timestamp)?;
    t.set("seq", f.seq)?;
    t.set("tags", v.tags().len())?;
    t.set("fps", v.fps())?;
    t.set("frames", v.fused_frames())?;
    Ok((Value::Table(t), Value::Nil))
}

/// The Lua function `cam.tags`.
fn cam_tags(lua: &Lua, st: &Handle<Perception>, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let v = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return e.nil_err(lua),
    };
    let list = lua.create_table()?;
    for (i, d) in v.tags().iter().enumerate() {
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
    st: &Handle<Perception>,
    (u, v, opts): (f64, f64, Option<Table>),
) -> mlua::Result<(Value, Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return Ok((Value::Nil, Value::Table(e.to_lua(lua)?), Value::Nil)),
    };
    let Some(cal) = vs.calibration() else {
        let e = Failure::not_calibrated();
        return Ok((Value::Nil, Value::Table(e.to_lua(lua)?), Value::Nil));
    };
    let fill = fill_of(&opts);
    let Some(f) = vs.frame() else {
        return Ok((Value::Nil, Value::Nil, Value::Nil));
    };
    if !(u >= 0.0 && v >= 0.0) {
        return Err(misuse(
            lua,
            format!("pixel ({u}, {v}) must be non-negative"),
        ));
    }
    match pixel_to_world(f, &cal.pose, u, v, fill, vs.depth_correction()) {
        Ok(p) => Ok((Value::Number(p.x), Value::Number(p.y), Value::Number(p.z))),
        Err(e) => {
            let e = Failure::new(Kind::OutOfView, e);
            Ok((Value::Nil, Value::Table(e.to_lua(lua)?), Value::Nil))
        }
    }
}

/// The Lua function `cam.depth_at`.
fn cam_depth_at(
    lua: &Lua,
    st: &Handle<Perception>,
    (u, v, opts): (f64, f64, Option<Table>),
) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return e.nil_err(lua),
    };
    if !(u >= 0.0 && v >= 0.0) {
        return Err(misuse(
            lua,
            format!("pixel ({u}, {v}) must be non-negative"),
        ));
    }
    let Some(f) = vs.frame() else {
        return err(lua, Kind::Camera, "no frame");
    };
    match corrected_depth(f, u, v, fill_of(&opts), vs.depth_correction()) {
        Ok(z) => Ok((Value::Number(z), Value::Nil)),
        Err(e) => err(lua, Kind::OutOfView, e),
    }
}

/// The Lua function `cam.world_to_pixel`.
fn cam_world_to_pixel(
    lua: &Lua,
    st: &Handle<Perception>,
    (x, y, z): (f64, f64, f64),
) -> mlua::Result<(Value, Value)> {
    let s = st.lock().map_err(poisoned)?;
    let Some(vs) = s.vision() else {
        return no_camera(lua);
    };
    let Some(cal) = vs.calibration() else {
        return Failure::not_calibrated().nil_err(lua);
    };
    match project(
        &vs.intrinsics(),
        &cal.pose,
        &nalgebra::Vector3::new(x, y, z),
    ) {
        Some((u, v, _)) => Ok((Value::Number(u), Value::Number(v))),
        None => err(
            lua,
            Kind::OutOfView,
            format!("({x}, {y}, {z}) is behind the camera"),
        ),
    }
}

/// The Lua function `cam.save_image`.
fn cam_save_image(
    lua: &Lua,
    st: &Handle<Perception>,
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
    let path = s.data_dir().join(&name);
    let vs = match framed(&mut s) {
        Ok(v) => v,
        Err(e) => return e.nil_err(lua),
    };
    let Some(f) = vs.frame() else {
        return no_camera(lua);
    };
    let file = |e: crate::camera::CameraError| Failure::new(Kind::File, e.to_string());
    let drawn = |e: VisionError| Failure::of_vision(Kind::Vision, e);
    let needs = |what: &str| {
        Err(Failure::new(
            Kind::NotCalibrated,
            format!("{what} needs a calibration: run calib.from_tags() first"),
        ))
    };
    let result = match kind.as_str() {
        "rgb" => crate::camera::replay::save_rgb_png(&path, &f.rgb, f.height).map_err(file),
        "depth" => crate::camera::replay::save_depth_png(&path, &f.depth, f.height).map_err(file),
        "tags" => crate::vision::overlay::draw_tags(&f.rgb, f.width, f.height, vs.tags())
            .map_err(drawn)
            .and_then(|img| {
                crate::camera::replay::save_rgb_png(&path, &img, f.height).map_err(file)
            }),
        "workspace" => match vs.calibration() {
            None => needs("the workspace view"),
            Some(cal) => crate::vision::workspace::WorkspaceView::new(
                &f.intrinsics,
                &cal.pose,
                &vs.workcell().board,
                f.width,
                f.height,
            )
            .map_err(drawn)
            .and_then(|view| {
                crate::camera::replay::save_rgb_png(&path, &view.warp(f), view.size.1).map_err(file)
            }),
        },
        "grid" => match vs.calibration() {
            None => needs("the grid overlay"),
            Some(cal) => crate::vision::overlay::draw_grid(f, &cal.pose, &vs.workcell().board)
                .map_err(drawn)
                .and_then(|img| {
                    crate::camera::replay::save_rgb_png(&path, &img, f.height).map_err(file)
                }),
        },
        "zmap" => match vs.calibration() {
            None => needs("the board height map"),
            Some(cal) => {
                let img = crate::vision::overlay::board_z_map(
                    f,
                    &cal.pose,
                    vs.depth_correction(),
                    &vs.workcell().board,
                    2.0,
                );
                crate::camera::replay::save_rgb_png(&path, &img, f.height).map_err(file)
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
    std::fs::create_dir_all(s.data_dir()).ok();
    match result {
        Ok(()) => Ok((Value::Boolean(true), Value::Nil)),
        Err(e) => e.nil_err(lua),
    }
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

/// The Lua function `calib._fit_depth`.
fn calib_fit_depth(lua: &Lua, st: &Handle<Perception>, (): ()) -> mlua::Result<(Value, Value)> {
    let mut s = st.lock().map_err(poisoned)?;
    let now = s.now();
    let scale = s.depth_scale();
    let Some(vs) = s.vision_mut() else {
        return no_camera(lua);
    };
    let Some(pose) = vs.calibration().map(|c| c.pose) else {
        return Failure::not_calibrated().nil_err(lua);
    };
    if let Err(e) = ensure_frame(vs, now) {
        return e.nil_err(lua);
    }
    let Some(f) = vs.frame() else {
        return err(lua, Kind::Camera, "no frame");
    };
    match crate::vision::geometry::DepthCorrection::fit(f, &pose, &vs.workcell().board) {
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

//! `cam`: frames (fused when asked), tags, pixel ↔ world, and images for people; the helpers
//! the calibration calls (`calib`, in calib.rs) share.

use super::InTask;
use super::{add, misuse, poisoned};
use crate::camera::model::project;
use crate::runtime::link::{Handle, Held, Perception};
use crate::runtime::perception::VisionState;
use crate::runtime::vision_worker::TagSearch;
use crate::script::failure::{Failure, Kind};
use crate::vision::error::VisionError;
use crate::vision::geometry::{DepthFill, corrected_depth, pixel_to_world};
use mlua::{IntoLuaMulti, Lua, MultiValue, Table, Value};

pub(super) fn no_camera(lua: &Lua) -> mlua::Result<(Value, Value)> {
    Failure::no_camera().nil_err(lua)
}

/// `nil, err` of `kind` saying `e`.
pub(super) fn err(
    lua: &Lua,
    kind: Kind,
    e: impl std::fmt::Display,
) -> mlua::Result<(Value, Value)> {
    Failure::new(kind, e).nil_err(lua)
}

/// The current frame, grabbing one if none was taken yet.
pub(super) fn ensure_frame(v: &mut VisionState, now: f64) -> Result<(), Failure> {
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
pub(super) fn framed<'a>(s: &'a mut Held<'_, Perception>) -> Result<&'a mut VisionState, Failure> {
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
    lua.globals().set("cam", cam)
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
        let e = crate::runtime::vision_worker::not_still("the arm is moving", frames);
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
        t.set("hidden", d.hidden)?;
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

#[cfg(test)]
mod tests {
    use super::super::hostile::{lua, options, spec};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        /// Any options table gives a count of frames the camera's thread can fuse, or the
        /// script's error quoting what was given (or the table's own failing `__index`).
        #[test]
        fn frames_from_gives_only_counts_that_can_be_fused(s in spec()) {
            let lua = lua();
            let opts = options(&lua, &s);
            match frames_from(&lua, opts.as_ref(), 1) {
                Ok(n) => prop_assert!((1..=crate::camera::fuse::MAX_FRAMES).contains(&n)),
                // A table's own failing metamethod is passed on as the script's error.
                Err(e) => prop_assert!(
                    e.to_string().contains("frames = ") || e.to_string().contains("failing __index"),
                    "{e}"
                ),
            }
        }
    }

    #[test]
    fn frames_from_reads_whole_counts_and_quotes_the_rest() {
        let lua = lua();
        let t = |v: &str| {
            lua.load(format!("return {{ frames = {v} }}"))
                .eval::<Table>()
                .ok()
        };
        assert_eq!(frames_from(&lua, None, 3).ok(), Some(3));
        assert_eq!(frames_from(&lua, t("5").as_ref(), 1).ok(), Some(5));
        assert_eq!(frames_from(&lua, t("5.0").as_ref(), 1).ok(), Some(5));
        for (bad, quoted) in [
            ("0", "frames = 0"),
            ("31", "frames = 31"),
            ("2.5", "frames = 2.5"),
            ("'5'", "frames = a string"),
            ("0/0", "frames = NaN"),
        ] {
            let e = frames_from(&lua, t(bad).as_ref(), 1)
                .expect_err(bad)
                .to_string();
            assert!(
                e.contains(quoted) && e.contains("from 1 to 30"),
                "{bad}: {e}"
            );
        }
    }
}

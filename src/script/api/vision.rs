//! `vision`: blocks on the board from the current camera frame and the calibration, and a debug
//! picture of what the detector saw.

use super::InTask;
use super::{add, add_heavy, misuse, poisoned};
use crate::config::pieces::{CubeSize, Cubes};
use crate::runtime::job::JobOutput;
use crate::runtime::link::{Handle, Perception};
use crate::runtime::perception::VisionState;
use crate::script::failure::{Failure, Kind};
use crate::vision::blocks::BlockDetection;
use crate::vision::error::VisionError;
use mlua::{Lua, Table, Value};

/// The blocks in the current frame (taken now if there is none).
fn detect(vs: &mut VisionState, now: f64) -> Result<(), VisionError> {
    if vs.frame().is_none() {
        vs.detect_blocks(now)
    } else {
        vs.find_blocks()
    }
}

/// `vision.blocks` options: the region `{x_min, y_min, x_max, y_max}` (mm) the centres must be
/// in, and `all` (also distractors and covered blocks).
fn filter_from(lua: &Lua, opts: Option<&Table>) -> mlua::Result<(Option<[f64; 4]>, bool)> {
    let region = match opts.map(|o| o.get::<Value>("region")) {
        None | Some(Ok(Value::Nil)) => None,
        Some(Ok(Value::Table(r))) => {
            let v =
                super::numbers(&Value::Table(r), "region", Some(4)).map_err(|e| misuse(lua, e))?;
            if v.len() != 4 || v[0] > v[2] || v[1] > v[3] {
                return Err(misuse(
                    lua,
                    format!(
                        "region {v:?}: give {{x_min, y_min, x_max, y_max}} in mm, the minimum first"
                    ),
                ));
            }
            Some([v[0], v[1], v[2], v[3]])
        }
        Some(Ok(other)) => {
            return Err(misuse(
                lua,
                format!(
                    "region must be a table {{x_min, y_min, x_max, y_max}} (mm), got {}",
                    other.type_name()
                ),
            ));
        }
        Some(Err(e)) => return Err(e),
    };
    let all = super::flag(lua, opts, "all")?;
    Ok((region, all))
}

/// A detection as the Lua table `vision.blocks` gives. `side_mm` is the side of the block's
/// size class in `cubes` (what it is: the measured sides of a top come out a millimetre or two
/// short where its edges are rounded, and motion.lua grasps and sets it down by its side), the
/// mean measured side for a piece that is no block.
fn block_table(lua: &Lua, b: &BlockDetection, cubes: &Cubes) -> mlua::Result<Table> {
    let t = lua.create_table()?;
    t.set("colour", b.colour.as_str())?;
    if !b.size.is_empty() {
        t.set("size", b.size.as_str())?;
    }
    let class = CubeSize::parse(&b.size).ok().map(|c| cubes.side(c));
    t.set("side_mm", class.unwrap_or((b.sides[0] + b.sides[1]) / 2.0))?;
    t.set("x", b.centre[0])?;
    t.set("y", b.centre[1])?;
    t.set("z", b.centre[2])?;
    t.set("yaw", b.yaw)?;
    t.set("length", b.sides[0].max(b.sides[1]))?;
    t.set("width", b.sides[0].min(b.sides[1]))?;
    t.set("long_yaw", b.long_yaw)?;
    t.set("level", b.level)?;
    t.set("grabbable", b.grabbable)?;
    if let Some(why) = &b.why {
        t.set("why", why.as_str())?;
    }
    t.set("covered", b.covered)?;
    t.set("occluded", b.occluded)?;
    t.set("hidden", b.hidden)?;
    t.set("confidence", b.confidence)?;
    if let Some(r) = &b.distractor {
        t.set("distractor", r.as_str())?;
    }
    Ok(t)
}

pub(super) fn install(lua: &Lua, station: Handle<Perception>) -> mlua::Result<()> {
    let vision = lua.create_table()?;
    add_heavy(
        lua,
        ("vision", "blocks"),
        &station,
        true,
        vision_blocks,
        vision_blocks_result,
    )?;
    add(lua, &vision, "last", &station, vision_last)?;
    add(lua, &vision, "hidden", &station, vision_hidden)?;
    add(lua, &vision, "save_debug", &station, vision_save_debug)?;
    lua.globals().set("vision", vision)
}

/// `vision.blocks(opts)`, started: the detection handed to a job on the current frame.
fn vision_blocks(
    lua: &Lua,
    st: &Handle<Perception>,
    opts: Option<Table>,
) -> mlua::Result<(Value, Value)> {
    filter_from(lua, opts.as_ref())?;
    let mut s = st
        .lock_in_task(lua, "vision.blocks")
        .map_err(|e| misuse(lua, e))?;
    let now = s.now();
    let Some(vs) = s.vision_mut() else {
        return Failure::no_camera().nil_err(lua);
    };
    if vs.frame().is_none()
        && let Err(e) = vs.grab(now)
    {
        return Failure::of_vision(Kind::Camera, e).nil_err(lua);
    }
    let detection = match vs.block_detection() {
        Ok(d) => d,
        Err(e) => return Failure::new(Kind::Vision, e).nil_err(lua),
    };
    s.start_job("block detection", move || JobOutput::Blocks(detection()))
        .map_err(|e| misuse(lua, e))?;
    Ok((Value::Boolean(true), Value::Nil))
}

/// `vision.blocks(opts)`, finished: the blocks the job found, filtered by `opts`.
fn vision_blocks_result(
    lua: &Lua,
    st: &Handle<Perception>,
    opts: Option<Table>,
) -> mlua::Result<(Value, Value)> {
    let (region, all) = filter_from(lua, opts.as_ref())?;
    let mut s = st.lock().map_err(poisoned)?;
    let found = match s.take_job("block detection") {
        Ok(JobOutput::Blocks(r)) => r.map_err(|e| Failure::of_vision(Kind::Vision, e)),
        Ok(other) => Err(Failure::new(
            Kind::Vision,
            other.unexpected("a block detection"),
        )),
        Err(e) => Err(Failure::new(Kind::Vision, e)),
    };
    let Some(vs) = s.vision_mut() else {
        return Failure::no_camera().nil_err(lua);
    };
    match found {
        // Kept for the dashboard's Blocks panel and vision.save_debug.
        Ok(blocks) => vs.set_blocks(blocks),
        Err(e) => return e.nil_err(lua),
    }
    let list = lua.create_table()?;
    let mut n = 0;
    let cubes = vs.workcell().cubes;
    for b in vs.blocks() {
        if !all && (b.distractor.is_some() || b.covered) {
            continue;
        }
        if let Some([x0, y0, x1, y1]) = region
            && !(b.centre[0] >= x0 && b.centre[0] <= x1 && b.centre[1] >= y0 && b.centre[1] <= y1)
        {
            continue;
        }
        n += 1;
        list.set(n, block_table(lua, b, &cubes)?)?;
    }
    Ok((Value::Table(list), Value::Nil))
}

/// The Lua function `vision.hidden`.
/// `vision.last()`: every piece the last look found (covered blocks and distractors too), with
/// no new frame, and the look's number (0 before any; an empty list then, and on a station with
/// no camera).
fn vision_last(lua: &Lua, st: &Handle<Perception>, (): ()) -> mlua::Result<(Table, u64)> {
    let s = st.lock().map_err(poisoned)?;
    let list = lua.create_table()?;
    let mut looks = 0;
    if let Some(vs) = s.vision() {
        let cubes = vs.workcell().cubes;
        for (i, b) in vs.blocks().iter().enumerate() {
            list.set(i + 1, block_table(lua, b, &cubes)?)?;
        }
        looks = vs.looks();
    }
    Ok((list, looks))
}

fn vision_hidden(
    lua: &Lua,
    st: &Handle<Perception>,
    (x, y, z): (f64, f64, Option<f64>),
) -> mlua::Result<(Value, Value)> {
    let z = z.unwrap_or(0.0);
    if !(x.is_finite() && y.is_finite() && z.is_finite()) {
        return Err(misuse(
            lua,
            format!("vision.hidden({x}, {y}, {z}): give a point in mm, finite numbers"),
        ));
    }
    let mut s = st.lock().map_err(poisoned)?;
    let Some(vs) = s.vision_mut() else {
        return Failure::no_camera().nil_err(lua);
    };
    let (Some(pose), Some(k)) = (
        vs.calibration().map(|c| c.pose),
        vs.frame().map(|f| f.intrinsics),
    ) else {
        let e = Failure::new(
            Kind::NotCalibrated,
            "no calibrated frame yet: run calib.from_tags() and take a frame",
        );
        return e.nil_err(lua);
    };
    let mask = match vs.arm_mask() {
        Ok(m) => m,
        Err(e) => return Failure::new(Kind::Vision, e).nil_err(lua),
    };
    let p = nalgebra::Vector3::new(x, y, z);
    let hidden = match (mask, crate::camera::model::project(&k, &pose, &p)) {
        (Some(m), Some((u, v, _))) => m.near(u, v, 1.0),
        _ => false,
    };
    Ok((Value::Boolean(hidden), Value::Nil))
}

/// The Lua function `vision.save_debug`.
fn vision_save_debug(
    lua: &Lua,
    st: &Handle<Perception>,
    name: String,
) -> mlua::Result<(Value, Value)> {
    if !(name.ends_with(".png") && super::is_plain_file_name(&name)) {
        return Err(misuse(
            lua,
            format!(
                "vision.save_debug(\"{name}\"): give a plain file name ending in .png (it goes to the data directory)"
            ),
        ));
    }
    let mut s = st.lock().map_err(poisoned)?;
    let now = s.now();
    let dir = s.data_dir().to_path_buf();
    let Some(vs) = s.vision_mut() else {
        return Failure::no_camera().nil_err(lua);
    };
    if vs.frame().is_none()
        && let Err(e) = detect(vs, now)
    {
        return Failure::new(Kind::Camera, e).nil_err(lua);
    }
    let Some(f) = vs.frame() else {
        return Failure::new(Kind::Camera, "no frame").nil_err(lua);
    };
    let Some(cal) = vs.calibration() else {
        return Failure::not_calibrated().nil_err(lua);
    };
    std::fs::create_dir_all(&dir).ok();
    let saved = crate::vision::blocks::mask_image(
        f,
        &cal.pose,
        vs.depth_correction(),
        &vs.workcell().vision,
    )
    .and_then(|masks| {
        crate::vision::overlay::save_block_debug(&dir.join(&name), f, vs.blocks(), &masks)
    });
    match saved {
        Ok(()) => Ok((Value::Boolean(true), Value::Nil)),
        Err(e) => Failure::new(Kind::File, e).nil_err(lua),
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
        fn filter_from_gives_only_ordered_regions(s in spec()) {
            let lua = lua();
            let opts = options(&lua, &s);
            if let Ok((Some(r), _)) = filter_from(&lua, opts.as_ref()) {
                prop_assert!(r[0] <= r[2] && r[1] <= r[3], "{:?}", r);
            }
        }
    }
}

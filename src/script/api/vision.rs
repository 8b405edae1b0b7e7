//! `vision`: blocks on the board from the current camera frame and the calibration, and a debug
//! picture of what the detector saw.

use super::{misuse, poisoned};
use crate::runtime::station::VisionState;
use crate::script::control::Link;
use crate::vision::blocks::BlockDetection;
use mlua::{Lua, Table, Value};

/// The blocks in the current frame (taken now if there is none).
fn detect(vs: &mut VisionState, now: f64) -> Result<(), String> {
    if vs.frame.is_none() {
        vs.detect_blocks(now)
    } else {
        vs.find_blocks()
    }
}

fn block_table(lua: &Lua, b: &BlockDetection) -> mlua::Result<Table> {
    let t = lua.create_table()?;
    t.set("colour", b.colour.as_str())?;
    t.set("size", b.size.as_str())?;
    t.set("side", (b.sides[0] + b.sides[1]) / 2.0)?;
    t.set("x", b.centre[0])?;
    t.set("y", b.centre[1])?;
    t.set("z", b.centre[2])?;
    t.set("yaw", b.yaw)?;
    t.set("length", b.sides[0].max(b.sides[1]))?;
    t.set("width", b.sides[0].min(b.sides[1]))?;
    t.set("long_yaw", b.long_yaw)?;
    t.set("level", b.level)?;
    t.set("grabbable", b.grabbable)?;
    t.set("covered", b.covered)?;
    t.set("confidence", b.confidence)?;
    if let Some(r) = &b.distractor {
        t.set("distractor", r.as_str())?;
    }
    Ok(t)
}

pub(super) fn install(lua: &Lua, station: Link) -> mlua::Result<()> {
    let vision = lua.create_table()?;
    let st = station.clone();
    vision.set(
        "_blocks",
        super::func(lua, move |lua, opts: Option<Table>| {
            let region: Option<[f64; 4]> = match opts.as_ref().map(|o| o.get::<Value>("region")) {
                None | Some(Ok(Value::Nil)) => None,
                Some(Ok(Value::Table(r))) => {
                    let v: Vec<f64> = r.sequence_values::<f64>().collect::<mlua::Result<_>>()?;
                    if v.len() != 4 || v[0] > v[2] || v[1] > v[3] {
                        return Err(misuse(
                            lua,
                            format!("region {v:?}: give {{x_min, y_min, x_max, y_max}} in mm"),
                        ));
                    }
                    Some([v[0], v[1], v[2], v[3]])
                }
                Some(other) => {
                    return Err(misuse(
                        lua,
                        format!("region must be a table, got {other:?}"),
                    ));
                }
            };
            let all = opts
                .as_ref()
                .and_then(|o| o.get::<Option<bool>>("all").ok().flatten())
                .unwrap_or(false);
            let mut s = st.lock().map_err(poisoned)?;
            let now = s.now;
            let Some(vs) = s.vision.as_mut() else {
                return Ok((
                    Value::Nil,
                    Value::String(lua.create_string("this station has no camera")?),
                ));
            };
            if let Err(e) = detect(vs, now) {
                return Ok((Value::Nil, Value::String(lua.create_string(e)?)));
            }
            let list = lua.create_table()?;
            let mut n = 0;
            for b in &vs.blocks {
                if !all && (b.distractor.is_some() || b.covered) {
                    continue;
                }
                if let Some([x0, y0, x1, y1]) = region
                    && !(b.centre[0] >= x0
                        && b.centre[0] <= x1
                        && b.centre[1] >= y0
                        && b.centre[1] <= y1)
                {
                    continue;
                }
                n += 1;
                list.set(n, block_table(lua, b)?)?;
            }
            Ok((Value::Table(list), Value::Nil))
        })?,
    )?;
    let st = station;
    vision.set(
        "save_debug",
        super::func(lua, move |lua, name: String| {
            if !(name.ends_with(".png") && super::is_plain_file_name(&name)) {
                return Err(misuse(
                    lua,
                    format!("vision.save_debug(\"{name}\"): give a plain file name ending in .png (it goes to the data directory)"),
                ));
            }
            let mut s = st.lock().map_err(poisoned)?;
            let now = s.now;
            let dir = s.data_dir.clone();
            let Some(vs) = s.vision.as_mut() else {
                return Ok((Value::Nil, Value::String(lua.create_string("this station has no camera")?)));
            };
            if vs.frame.is_none()
                && let Err(e) = detect(vs, now)
            {
                return Ok((Value::Nil, Value::String(lua.create_string(e)?)));
            }
            let Some(f) = vs.frame.as_ref() else {
                return Ok((Value::Nil, Value::String(lua.create_string("no frame")?)));
            };
            let Some(cal) = vs.calibration.as_ref() else {
                return Ok((Value::Nil, Value::String(lua.create_string("the camera is not calibrated: run calib.from_tags() first")?)));
            };
            std::fs::create_dir_all(&dir).ok();
            let saved = crate::vision::blocks::mask_image(f, &cal.pose, vs.depth_correction.as_ref(), &vs.workcell.vision)
                .and_then(|masks| crate::vision::overlay::save_block_debug(&dir.join(&name), f, &vs.blocks, &masks));
            match saved {
                Ok(()) => Ok((Value::Boolean(true), Value::Nil)),
                Err(e) => Ok((Value::Nil, Value::String(lua.create_string(e)?))),
            }
        })?,
    )?;
    lua.globals().set("vision", vision)
}

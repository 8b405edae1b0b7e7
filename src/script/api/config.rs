//! `config`: a read-only view of the loaded robot configuration (rad, rad/s, mm).

use crate::kin::RobotModel;
use mlua::{Lua, Table, Value};

/// Makes `t` read-only: writes raise an error naming the key.
fn read_only(lua: &Lua, t: Table) -> mlua::Result<Table> {
    let proxy = lua.create_table()?;
    let meta = lua.create_table()?;
    meta.set("__index", t.clone())?;
    meta.set(
        "__newindex",
        super::func(lua, |lua, (_, k): (Value, Value)| -> mlua::Result<()> {
            let key = join_key(lua, &k);
            Err(super::misuse(lua, format!("config is read-only (tried to set {key}); change the file under config/ instead")))
        })?,
    )?;
    meta.set(
        "__len",
        super::func(lua, move |_, _: Value| Ok(t.raw_len()))?,
    )?;
    proxy.set_metatable(Some(meta))?;
    Ok(proxy)
}

fn join_key(lua: &Lua, k: &Value) -> String {
    super::join_values(lua, std::slice::from_ref(k)).unwrap_or_else(|_| "?".into())
}

pub(super) fn install(lua: &Lua, model: &RobotModel) -> mlua::Result<()> {
    let robot = lua.create_table()?;
    robot.set("name", model.name())?;
    robot.set("description", model.description())?;
    robot.set(
        "joints",
        read_only(
            lua,
            lua.create_sequence_from(model.joint_names().iter().cloned())?,
        )?,
    )?;
    let limits = lua.create_table()?;
    for (i, l) in model.limits().iter().enumerate() {
        let row = lua.create_table()?;
        row.set("min", l.min)?;
        row.set("max", l.max)?;
        row.set("speed", l.speed)?;
        row.set("accel", l.accel)?;
        limits.set(i + 1, read_only(lua, row)?)?;
    }
    robot.set("limits", read_only(lua, limits)?)?;
    let poses = lua.create_table()?;
    for (name, q) in model.poses() {
        poses.set(
            name.as_str(),
            read_only(lua, lua.create_sequence_from(q.iter().copied())?)?,
        )?;
    }
    robot.set("poses", read_only(lua, poses)?)?;
    let tool = model.tool().p;
    robot.set(
        "tool_offset",
        read_only(lua, lua.create_sequence_from([tool.x, tool.y, tool.z])?)?,
    )?;
    if let Some(w) = model.workspace() {
        let ws = lua.create_table()?;
        ws.set(
            "min",
            read_only(lua, lua.create_sequence_from([w.min.x, w.min.y, w.min.z])?)?,
        )?;
        ws.set(
            "max",
            read_only(lua, lua.create_sequence_from([w.max.x, w.max.y, w.max.z])?)?,
        )?;
        robot.set("workspace", read_only(lua, ws)?)?;
    }
    let root = lua.create_table()?;
    root.set("robot", read_only(lua, robot)?)?;
    lua.globals().set("config", read_only(lua, root)?)
}

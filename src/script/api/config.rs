//! `config`: a read-only view of the loaded robot configuration (`config.robot`: rad, rad/s,
//! mm) and of the workcell (`config.workcell`: board, tags, cubes, colours; mm, rad).

use crate::config::pieces::Colour;
use crate::config::workcell::Workcell;
use crate::kin::RobotModel;
use mlua::{Lua, Table, Value};

/// How a config table answers a name it does not have.
#[derive(Clone, Copy)]
enum Keys<'a> {
    /// A misspelt key is the script's error, with the nearest keys; `optional` ones (what a
    /// robot may lack, such as `gripper`) read as nil.
    Strict { optional: &'a [&'a str] },
    /// Its keys are data (lists, a robot's named poses): a missing one reads as nil.
    Open,
}

/// Makes `t` (the table at `path`, e.g. `config.workcell.cubes`) read-only: writes raise an
/// error naming the key; reads of a key it lacks follow `keys`.
fn read_only(lua: &Lua, t: Table, path: &str, keys: Keys) -> mlua::Result<Table> {
    let proxy = lua.create_table()?;
    let meta = lua.create_table()?;
    match keys {
        Keys::Open => meta.set("__index", t.clone())?,
        Keys::Strict { optional } => {
            let inner = t.clone();
            let path = path.to_string();
            let optional: Vec<String> = optional.iter().map(|s| s.to_string()).collect();
            meta.set(
                "__index",
                super::func(lua, move |lua, (_, k): (Value, Value)| {
                    let v: Value = inner.raw_get(k.clone())?;
                    match &k {
                        Value::String(s) if v.is_nil() => {
                            let key = s.to_string_lossy();
                            if optional.contains(&key) {
                                return Ok(Value::Nil);
                            }
                            Err(super::misuse(lua, unknown_key(&inner, &path, &key)?))
                        }
                        _ => Ok(v),
                    }
                })?,
            )?;
        }
    }
    meta.set(
        "__newindex",
        super::func(lua, |lua, (_, k): (Value, Value)| -> mlua::Result<()> {
            let key = join_key(lua, &k);
            Err(super::misuse(lua, format!("config is read-only (tried to set {key}); change the file under config/ instead")))
        })?,
    )?;
    let next: mlua::Function = lua.globals().get("next")?;
    let inner = t.clone();
    // `pairs(config.robot)` walks the real table (the proxy itself is empty).
    meta.set(
        "__pairs",
        super::func(lua, move |_, _: Value| {
            Ok((next.clone(), inner.clone(), Value::Nil))
        })?,
    )?;
    meta.set(
        "__len",
        super::func(lua, move |_, _: Value| Ok(t.raw_len()))?,
    )?;
    proxy.set_metatable(Some(meta))?;
    Ok(proxy)
}

/// "config.workcell.cubes.larg does not exist: did you mean config.workcell.cubes.large?"
fn unknown_key(t: &Table, path: &str, key: &str) -> mlua::Result<String> {
    let mut names = Vec::new();
    for pair in t.pairs::<Value, Value>() {
        if let (Value::String(s), _) = pair? {
            names.push(s.to_string_lossy());
        }
    }
    let near = crate::suggest::nearest(key, names.iter().map(String::as_str));
    let hint = crate::suggest::did_you_mean(&format!("{path}."), &near);
    names.sort();
    Ok(format!(
        "{path}.{key} does not exist{hint} ({path} has {})",
        names.join(", ")
    ))
}

/// A table whose keys are the API's: a misspelt one is an error.
const STRICT: Keys = Keys::Strict { optional: &[] };

fn join_key(lua: &Lua, k: &Value) -> String {
    super::join_values(lua, std::slice::from_ref(k)).unwrap_or_else(|_| "?".into())
}

/// A read-only list of numbers.
fn numbers(lua: &Lua, v: &[f64]) -> mlua::Result<Table> {
    read_only(
        lua,
        lua.create_sequence_from(v.iter().copied())?,
        "",
        Keys::Open,
    )
}

/// `config.workcell`.
fn workcell_table(lua: &Lua, w: &Workcell) -> mlua::Result<Table> {
    let board = lua.create_table()?;
    board.set("x", numbers(lua, &w.board.x)?)?;
    board.set("y", numbers(lua, &w.board.y)?)?;
    board.set("grid", w.board.grid)?;
    board.set("line_width", w.board.line_width)?;
    board.set("grid_origin", w.board.grid_origin.to_vec())?;
    let tags = lua.create_table()?;
    for (i, t) in w.tags.iter().enumerate() {
        let row = lua.create_table()?;
        row.set("id", t.id)?;
        row.set("x", t.centre[0])?;
        row.set("y", t.centre[1])?;
        row.set("yaw", t.yaw)?;
        row.set("size", t.size)?;
        tags.set(
            i + 1,
            read_only(
                lua,
                row,
                &format!("config.workcell.tags[{}]", i + 1),
                STRICT,
            )?,
        )?;
    }
    let cubes = lua.create_table()?;
    cubes.set("large", w.cubes.large_mm)?;
    cubes.set("small", w.cubes.small_mm)?;
    cubes.set("threshold", w.cubes.threshold_mm())?;
    let colours = lua.create_sequence_from(Colour::ALL.iter().map(|c| c.name()))?;
    let t = lua.create_table()?;
    t.set(
        "board",
        read_only(lua, board, "config.workcell.board", STRICT)?,
    )?;
    t.set("tag_family", w.tag_family.as_str())?;
    t.set("tag_size", w.tag_size)?;
    t.set("tags", read_only(lua, tags, "", Keys::Open)?)?;
    t.set(
        "cubes",
        read_only(lua, cubes, "config.workcell.cubes", STRICT)?,
    )?;
    t.set("colours", read_only(lua, colours, "", Keys::Open)?)?;
    read_only(lua, t, "config.workcell", STRICT)
}

/// `config.robot` (before it is made read-only).
fn robot_table(lua: &Lua, model: &RobotModel) -> mlua::Result<Table> {
    let robot = lua.create_table()?;
    robot.set("name", model.name())?;
    robot.set("description", model.description())?;
    robot.set(
        "joints",
        read_only(
            lua,
            lua.create_sequence_from(model.joint_names().iter().cloned())?,
            "",
            Keys::Open,
        )?,
    )?;
    let limits = lua.create_table()?;
    for (i, l) in model.limits().iter().enumerate() {
        let row = lua.create_table()?;
        row.set("min", l.min)?;
        row.set("max", l.max)?;
        row.set("speed", l.speed)?;
        row.set("accel", l.accel)?;
        limits.set(
            i + 1,
            read_only(lua, row, &format!("config.robot.limits[{}]", i + 1), STRICT)?,
        )?;
    }
    robot.set("limits", read_only(lua, limits, "", Keys::Open)?)?;
    let poses = lua.create_table()?;
    for (name, q) in model.poses() {
        poses.set(
            name.as_str(),
            read_only(
                lua,
                lua.create_sequence_from(q.iter().copied())?,
                "",
                Keys::Open,
            )?,
        )?;
    }
    robot.set("poses", read_only(lua, poses, "", Keys::Open)?)?;
    let tool = model.tool().p;
    robot.set(
        "tool_offset",
        read_only(
            lua,
            lua.create_sequence_from([tool.x, tool.y, tool.z])?,
            "",
            Keys::Open,
        )?,
    )?;
    if let Some(w) = model.workspace() {
        let ws = lua.create_table()?;
        ws.set(
            "min",
            read_only(
                lua,
                lua.create_sequence_from([w.min.x, w.min.y, w.min.z])?,
                "",
                Keys::Open,
            )?,
        )?;
        ws.set(
            "max",
            read_only(
                lua,
                lua.create_sequence_from([w.max.x, w.max.y, w.max.z])?,
                "",
                Keys::Open,
            )?,
        )?;
        robot.set(
            "workspace",
            read_only(lua, ws, "config.robot.workspace", STRICT)?,
        )?;
    }
    if let Some(g) = model.gripper() {
        let t = lua.create_table()?;
        for (k, v) in [
            ("stroke_mm", g.stroke_mm),
            ("finger_thick_mm", g.finger_thick_mm),
            ("finger_wide_mm", g.finger_wide_mm),
            ("finger_tip_mm", g.finger_tip_mm),
            ("finger_len_mm", g.finger_len_mm),
            ("palm_len_mm", g.palm_len_mm),
            ("palm_depth_mm", g.palm_depth_mm),
            ("palm_width_mm", g.palm_width_mm),
        ] {
            t.set(k, v)?;
        }
        robot.set(
            "gripper",
            read_only(lua, t, "config.robot.gripper", STRICT)?,
        )?;
    }
    Ok(robot)
}

pub(super) fn install(lua: &Lua, model: &RobotModel, workcell: &Workcell) -> mlua::Result<()> {
    let robot = robot_table(lua, model)?;
    let root = lua.create_table()?;
    // A robot may have no workspace box or no gripper model: scripts ask `if config.robot.gripper`.
    let optional = Keys::Strict {
        optional: &["workspace", "gripper"],
    };
    root.set("robot", read_only(lua, robot, "config.robot", optional)?)?;
    root.set("workcell", workcell_table(lua, workcell)?)?;
    lua.globals()
        .set("config", read_only(lua, root, "config", STRICT)?)
}

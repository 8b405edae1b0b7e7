//! `world`: the simulator's ground truth and its scene controls (simulator only): the pieces as
//! they really are, spawning pieces, random or named scenes, and the collision count.

use super::{add, misuse, poisoned};
use crate::config::pieces::{Colour, CubeSize, Cubes};
use crate::runtime::link::{Handle, Truth};
use crate::script::failure::{Failure, Kind};
use crate::sim::scenes::{SceneSpec, generate};
use crate::sim::shapes::Shape;
use crate::sim::world::{Piece, World};
use mlua::{Lua, Table, Value};

const NO_WORLD: &str = "this station has no simulated world (world.* works in the simulator)";

/// Runs `f` on the station's world, or returns (nil, message).
fn with_world<R: mlua::IntoLuaMulti>(
    lua: &Lua,
    station: &Handle<Truth>,
    f: impl FnOnce(&Lua, &mut World) -> mlua::Result<R>,
) -> mlua::Result<mlua::MultiValue> {
    let (world, event) = {
        let s = station.lock().map_err(poisoned)?;
        (s.world().cloned(), s.event().map(str::to_string))
    };
    if let Some(e) = event {
        // An event is judged on what the station can know: vision, not the simulator's truth.
        return Err(super::misuse(
            lua,
            format!(
                "world.* is the simulator's ground truth and is refused while the event \"{e}\" runs: use vision.blocks()"
            ),
        ));
    }
    let Some(world) = world else {
        return refused(lua, NO_WORLD);
    };
    let mut w = world.lock().map_err(poisoned)?;
    f(lua, &mut w)?.into_lua_multi(lua)
}

use mlua::{IntoLuaMulti, MultiValue};

/// The station's cube sizes (`config.workcell.cubes`).
fn cubes_of(station: &Handle<Truth>) -> mlua::Result<Cubes> {
    Ok(station.lock().map_err(poisoned)?.workcell().cubes)
}

/// A piece as `world.blocks()` gives it: the same fields and meanings as `vision.blocks()`
/// (`size` the class name, `side_mm`, `z` the top face), plus what only the simulator knows.
fn piece_table(lua: &Lua, p: &Piece, held: bool, cubes: &Cubes) -> mlua::Result<Table> {
    let t = lua.create_table()?;
    t.set("id", p.id)?;
    t.set("colour", p.colour.name())?;
    t.set("shape", p.shape.name())?;
    if p.shape == Shape::Cube {
        t.set("size", cubes.class(p.size).name())?;
    }
    t.set("side_mm", p.size)?;
    t.set("x", p.base[0])?;
    t.set("y", p.base[1])?;
    t.set("z", p.top())?;
    t.set("base_z", p.base[2])?;
    t.set("yaw", p.yaw)?;
    t.set("held", held)?;
    Ok(t)
}

/// A piece from `world.spawn`'s table.
fn piece_from(lua: &Lua, spec: &Table, cubes: &Cubes) -> mlua::Result<Piece> {
    let name: String = spec.get::<Option<String>>("colour")?.ok_or_else(|| {
        misuse(
            lua,
            format!(
                "world.spawn needs colour = \"red\" (or {})",
                Colour::names()
            ),
        )
    })?;
    let colour = Colour::parse(&name).map_err(|_| {
        misuse(
            lua,
            format!("colour \"{}\": use {}", clean(&name), Colour::names()),
        )
    })?;
    let size = match spec.get::<Value>("size")? {
        Value::Nil => cubes.large_mm,
        Value::String(s) => match CubeSize::parse(&s.to_str()?) {
            Ok(c) => cubes.side(c),
            Err(_) => {
                return Err(misuse(
                    lua,
                    format!(
                        "size \"{}\": use \"large\", \"small\" or a number of mm",
                        clean(&s.to_string_lossy())
                    ),
                ));
            }
        },
        Value::Integer(n) => n as f64,
        Value::Number(n) => n,
        other => {
            return Err(misuse(
                lua,
                format!(
                    "size must be \"large\", \"small\" or mm, got {}",
                    other.type_name()
                ),
            ));
        }
    };
    let shape = match spec.get::<Option<String>>("shape")? {
        None => Shape::Cube,
        Some(s) => Shape::parse(&s).map_err(|e| misuse(lua, e))?,
    };
    let num = |k: &str, default: Option<f64>| -> mlua::Result<f64> {
        match (spec.get::<Option<f64>>(k)?, default) {
            (Some(v), _) => Ok(v),
            (None, Some(d)) => Ok(d),
            (None, None) => Err(misuse(lua, format!("world.spawn needs {k} (mm)"))),
        }
    };
    Ok(Piece {
        id: 0,
        colour,
        shape,
        size,
        base: [num("x", None)?, num("y", None)?, num("z", Some(500.0))?],
        yaw: num("yaw", Some(0.0))?,
    })
}

/// Most pieces a random scene may ask for.
const MAX_SCENE_BLOCKS: usize = 200;

/// The random-scene options of `world.reset(seed, opts)`.
fn spec_from(lua: &Lua, opts: Option<Table>, cubes: &Cubes) -> mlua::Result<SceneSpec> {
    let mut spec = SceneSpec::of(cubes);
    let Some(o) = opts else { return Ok(spec) };
    let count = |n: i64| -> mlua::Result<usize> {
        if (0..=MAX_SCENE_BLOCKS as i64).contains(&n) {
            Ok(n as usize)
        } else {
            Err(misuse(
                lua,
                format!("blocks = {n}: give 0 to {MAX_SCENE_BLOCKS} (the board holds no more)"),
            ))
        }
    };
    match o.get::<Value>("blocks")? {
        Value::Nil => {}
        Value::Integer(n) => spec.blocks = (count(n)?, count(n)?),
        // A whole float (from arithmetic) is a count too; anything else is said as it is.
        Value::Number(x) if x.fract() == 0.0 && x.abs() <= MAX_SCENE_BLOCKS as f64 => {
            spec.blocks = (count(x as i64)?, count(x as i64)?)
        }
        Value::Number(x) => {
            return Err(misuse(
                lua,
                format!(
                    "blocks = {x}: give a whole count from 0 to {MAX_SCENE_BLOCKS} (the board holds no more)"
                ),
            ));
        }
        Value::Table(t) => {
            let lo = count(t.raw_get::<i64>(1)?)?;
            let hi = count(t.raw_get::<i64>(2)?)?;
            if lo > hi {
                return Err(misuse(
                    lua,
                    format!("blocks = {{{lo}, {hi}}}: min above max"),
                ));
            }
            spec.blocks = (lo, hi);
        }
        other => {
            return Err(misuse(
                lua,
                format!(
                    "blocks must be a count or {{min, max}}, got {}",
                    other.type_name()
                ),
            ));
        }
    }
    if let Some(n) = o.get::<Option<usize>>("max_stack")? {
        spec.max_stack = n.clamp(1, 16);
    }
    if let Some(n) = o.get::<Option<usize>>("distractors")? {
        if n > MAX_SCENE_BLOCKS {
            return Err(misuse(
                lua,
                format!("distractors = {n}: give 0 to {MAX_SCENE_BLOCKS}"),
            ));
        }
        spec.distractors = n;
    }
    if let Some(t) = o.get::<Option<Vec<String>>>("colours")? {
        spec.colours = t
            .iter()
            .map(|c| {
                Colour::parse(c).map_err(|_| {
                    misuse(
                        lua,
                        format!("colour \"{}\": use {}", clean(c), Colour::names()),
                    )
                })
            })
            .collect::<mlua::Result<_>>()?;
    }
    if let Some(t) = o.get::<Option<Vec<String>>>("sizes")? {
        spec.sizes = t
            .iter()
            .map(|s| {
                CubeSize::parse(s)
                    .map(|c| cubes.side(c))
                    .map_err(|_| misuse(lua, format!("size \"{}\": use large or small", clean(s))))
            })
            .collect::<mlua::Result<_>>()?;
    }
    Ok(spec)
}

/// A script's string for a message: control characters escaped, cut at 60 characters.
fn clean(s: &str) -> String {
    let mut out: String = s.chars().take(60).flat_map(char::escape_debug).collect();
    if s.chars().count() > 60 {
        out.push('…');
    }
    out
}

/// `opts[key]` as a number, or `default` when absent.
fn number(opts: &Option<Table>, key: &str, default: f64) -> mlua::Result<f64> {
    Ok(match opts {
        Some(o) => o.get::<Option<f64>>(key)?.unwrap_or(default),
        None => default,
    })
}

/// true, or nil and the message.
fn done<E: std::fmt::Display>(lua: &Lua, r: Result<(), E>) -> mlua::Result<mlua::MultiValue> {
    match r {
        Ok(()) => (true, Value::Nil).into_lua_multi(lua),
        Err(e) => refused(lua, e),
    }
}

/// `nil, err`: the world refused it (kind `world`).
fn refused(lua: &Lua, e: impl std::fmt::Display) -> mlua::Result<MultiValue> {
    Failure::new(Kind::World, e)
        .nil_err(lua)?
        .into_lua_multi(lua)
}

/// Where the tagged fixture's bracket holds the tag by default, in the tool frame (mm): 60 mm
/// beside the grasp point along the tool's x (out from between the jaws), at its height.
const FIXTURE_OFFSET: [f64; 3] = [60.0, 0.0, 0.0];

/// The scene a script asked for: a name under `config/scenes/`, or a `.toml` file name in the
/// station's data folder. Nothing else is opened, and a data file that does not parse is not
/// quoted back (the message names the file only).
fn scene_for_script(
    station: &Handle<Truth>,
    name: &str,
) -> mlua::Result<Result<Vec<crate::config::workcell::BlockPlacement>, Failure>> {
    let bad = |message: String| Failure::new(Kind::File, message);
    let plain = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-'));
    let cubes = cubes_of(station)?;
    if plain {
        return Ok(
            crate::config::workcell::load_scene(name, &cubes).map_err(|e| bad(e.to_string()))
        );
    }
    if name.ends_with(".toml") && super::is_plain_file_name(name) {
        let path = station.lock().map_err(poisoned)?.data_dir().join(name);
        if !path.is_file() {
            return Ok(Err(bad(format!(
                "world.load: no {} in the data folder",
                name
            ))));
        }
        return Ok(
            crate::config::workcell::load_scene(&path.display().to_string(), &cubes).map_err(|_| {
                bad(format!(
                    "world.load: {} is not a valid scene file (see config/scenes/ for the format)",
                    path.display()
                ))
            }),
        );
    }
    Ok(Err(bad(format!(
        "world.load({name:?}): give a scene name from config/scenes/ (letters, digits, _ and -) or a .toml file name in the data folder"
    ))))
}

pub(super) fn install(lua: &Lua, station: Handle<Truth>) -> mlua::Result<()> {
    let world = lua.create_table()?;
    add(lua, &world, "blocks", &station, world_blocks)?;
    add(lua, &world, "spawn", &station, world_spawn)?;
    add(lua, &world, "reset", &station, world_reset)?;
    add(lua, &world, "load", &station, world_load)?;
    add(lua, &world, "clear", &station, world_clear)?;
    add(
        lua,
        &world,
        "hold_checkerboard",
        &station,
        world_hold_checkerboard,
    )?;
    add(
        lua,
        &world,
        "drop_checkerboard",
        &station,
        world_drop_checkerboard,
    )?;
    add(lua, &world, "hold_tag", &station, world_hold_tag)?;
    add(lua, &world, "drop_tag", &station, world_drop_tag)?;
    add(lua, &world, "collisions", &station, world_collisions)?;
    add(lua, &world, "tool", &station, world_tool)?;
    lua.globals().set("world", world)
}

/// The Lua function `world.blocks`.
fn world_blocks(lua: &Lua, st: &Handle<Truth>, (): ()) -> mlua::Result<MultiValue> {
    with_world(lua, st, |lua, w| {
        let list = lua.create_table()?;
        let held = w.held();
        let cubes = *w.cubes();
        for (i, p) in w.pieces().iter().enumerate() {
            list.set(i + 1, piece_table(lua, p, held == Some(p.id), &cubes)?)?;
        }
        Ok(list)
    })
}

/// The Lua function `world.spawn`.
fn world_spawn(lua: &Lua, st: &Handle<Truth>, spec: Table) -> mlua::Result<MultiValue> {
    let piece = piece_from(lua, &spec, &cubes_of(st)?)?;
    with_world(lua, st, |lua, w| match w.spawn(piece) {
        Ok(id) => (id, Value::Nil).into_lua_multi(lua),
        Err(e) => refused(lua, e),
    })
}

/// The Lua function `world.reset`.
fn world_reset(
    lua: &Lua,
    st: &Handle<Truth>,
    (seed, opts): (u64, Option<Table>),
) -> mlua::Result<MultiValue> {
    let (cubes, keep_out): (Cubes, Vec<[f64; 2]>) = {
        let s = st.lock().map_err(poisoned)?;
        (
            s.workcell().cubes,
            s.workcell().tags.iter().map(|t| t.centre).collect(),
        )
    };
    let spec = spec_from(lua, opts, &cubes)?;
    let spec = SceneSpec { keep_out, ..spec };
    with_world(lua, st, |lua, w| match generate(&spec, seed) {
        Ok(pieces) => {
            w.clear();
            for p in pieces {
                if let Err(e) = w.spawn(p) {
                    return refused(lua, e);
                }
            }
            (w.pieces().len(), Value::Nil).into_lua_multi(lua)
        }
        Err(e) => refused(lua, e),
    })
}

/// The Lua function `world.load`.
fn world_load(lua: &Lua, st: &Handle<Truth>, name: String) -> mlua::Result<MultiValue> {
    let blocks = match scene_for_script(st, &name)? {
        Ok(b) => b,
        Err(e) => {
            return e.nil_err(lua)?.into_lua_multi(lua);
        }
    };
    with_world(lua, st, |lua, w| {
        w.clear();
        for b in &blocks {
            if let Err(e) = w.spawn(Piece::from_placement(b)) {
                return refused(lua, e);
            }
        }
        (w.pieces().len(), Value::Nil).into_lua_multi(lua)
    })
}

/// The Lua function `world.clear`.
fn world_clear(lua: &Lua, st: &Handle<Truth>, (): ()) -> mlua::Result<MultiValue> {
    with_world(lua, st, |_, w| {
        w.clear();
        Ok(true)
    })
}

/// The Lua function `world.hold_checkerboard`.
fn world_hold_checkerboard(
    lua: &Lua,
    st: &Handle<Truth>,
    opts: Option<Table>,
) -> mlua::Result<MultiValue> {
    let get = |k: &str, d: f64| number(&opts, k, d);
    let (cols, rows, square) = (get("cols", 9.0)?, get("rows", 6.0)?, get("square", 25.0)?);
    with_world(lua, st, |lua, w| {
        match w.hold_checkerboard(cols as usize, rows as usize, square) {
            Ok(at) => (lua.create_sequence_from(at)?, Value::Nil).into_lua_multi(lua),
            Err(e) => refused(lua, e),
        }
    })
}

/// The Lua function `world.drop_checkerboard`.
fn world_drop_checkerboard(lua: &Lua, st: &Handle<Truth>, (): ()) -> mlua::Result<MultiValue> {
    with_world(lua, st, |_, w| {
        w.drop_checkerboard();
        Ok(true)
    })
}

/// The Lua function `world.hold_tag`.
fn world_hold_tag(lua: &Lua, st: &Handle<Truth>, opts: Option<Table>) -> mlua::Result<MultiValue> {
    let get = |k: &str, d: f64| number(&opts, k, d);
    let printed = st.lock().map_err(poisoned)?.workcell().tag_size;
    let (id, size) = (get("id", 5.0)?, get("size", printed)?);
    let offset: Vec<f64> = match &opts {
        Some(o) => o
            .get::<Option<Vec<f64>>>("offset")?
            .unwrap_or_else(|| FIXTURE_OFFSET.to_vec()),
        None => FIXTURE_OFFSET.to_vec(),
    };
    if offset.len() != 3 || id < 0.0 || id.fract() != 0.0 {
        return Err(super::misuse(
            lua,
            format!(
                "world.hold_tag{{id = {id}, offset = {offset:?}}}: give a whole id ≥ 0 and offset = {{x, y, z}} in the tool frame (mm)"
            ),
        ));
    }
    with_world(lua, st, |lua, w| {
        done(
            lua,
            w.hold_tag(id as u32, size, [offset[0], offset[1], offset[2]]),
        )
    })
}

/// The Lua function `world.drop_tag`.
fn world_drop_tag(lua: &Lua, st: &Handle<Truth>, (): ()) -> mlua::Result<MultiValue> {
    with_world(lua, st, |_, w| {
        w.drop_tag();
        Ok(true)
    })
}

/// The Lua function `world.collisions`.
fn world_collisions(lua: &Lua, st: &Handle<Truth>, (): ()) -> mlua::Result<MultiValue> {
    with_world(lua, st, |_, w| Ok(w.collisions()))
}

/// The Lua function `world.tool`.
fn world_tool(lua: &Lua, st: &Handle<Truth>, (): ()) -> mlua::Result<MultiValue> {
    with_world(lua, st, |lua, w| {
        let p = w.tool().p;
        let t = lua.create_table()?;
        t.set("x", p.x)?;
        t.set("y", p.y)?;
        t.set("z", p.z)?;
        Ok(t)
    })
}

#[cfg(test)]
mod tests {
    use super::super::hostile::{build, lua, options, spec};
    use super::*;
    use proptest::prelude::*;

    fn lab() -> Cubes {
        Cubes::new(38.0, 25.0).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        #[test]
        fn a_scene_spec_is_bounded(s in spec()) {
            let lua = lua();
            let opts = options(&lua, &s);
            if let Ok(spec) = spec_from(&lua, opts, &lab()) {
                prop_assert!(spec.blocks.0 <= spec.blocks.1 && spec.blocks.1 <= MAX_SCENE_BLOCKS, "{:?}", spec.blocks);
                prop_assert!(spec.distractors <= MAX_SCENE_BLOCKS);
                prop_assert!((1..=16).contains(&spec.max_stack));
            }
        }

        #[test]
        fn a_spawned_piece_is_real_or_refused(s in spec()) {
            let lua = lua();
            let Value::Table(t) = build(&lua, &s).unwrap() else { return Ok(()) };
            if let Ok(piece) = piece_from(&lua, &t, &lab()) {
                let mut w = crate::sim::world::World::new(lab());
                if w.spawn(piece).is_ok() {
                    let p = &w.pieces()[0];
                    prop_assert!(p.size > 0.0 && p.size <= 100.0);
                    prop_assert!(p.base.iter().all(|v| v.is_finite()) && p.yaw.is_finite());
                }
            }
        }
    }

    #[test]
    fn messages_quote_script_strings_escaped_and_short() {
        assert_eq!(clean("a\u{1b}[2J"), "a\\u{1b}[2J");
        assert_eq!(clean(&"x".repeat(100)).chars().count(), 61);
    }
}

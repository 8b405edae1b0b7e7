//! The Lua API tables, each built in one file: `arm`, `kin`, `time`, `log`, `config`, `data`, `dash`,
//! `cam`/`calib`, `vision`, `world`, `check` (the simulator's ground truth), plus the sandboxed `require`. Shared helpers for converting values live here.

mod arm;
mod calib;
mod cam;
mod check;
mod config;
pub mod dash;
mod data;
mod kin;
pub mod limits;
mod log;
mod time;
mod vision;
mod volume;
mod world;

use crate::kin::Pose;
use crate::runtime::link::{Handle, Held, LinkError, Modules};
use crate::script::control::{ApiCall, Link};
use mlua::{Lua, Table, Value};
use std::path::{Path, PathBuf};

/// The global tables the API defines (the stub check enumerates their functions).
pub const TABLES: [&str; 12] = [
    "arm", "kin", "time", "log", "config", "data", "dash", "cam", "calib", "vision", "world",
    "check",
];

/// Installs every table and `require` into `lua`.
pub fn install(lua: &Lua, station: Link, script_dir: &Path, lib_dir: &Path) -> mlua::Result<()> {
    let fixed = station.fixtures().map_err(poisoned)?;
    arm::install(lua, station.handle())?;
    kin::install(lua, fixed.model().clone(), fixed.aim().clone())?;
    time::install(lua, station.handle())?;
    log::install(lua, station.handle())?;
    config::install(lua, fixed.model(), fixed.workcell())?;
    data::install(lua, station.handle())?;
    dash::install(lua, station.handle())?;
    cam::install(lua, station.handle())?;
    calib::install(lua, station.handle())?;
    vision::install(lua, station.handle())?;
    volume::install(lua, station.handle())?;
    world::install(lua, station.handle())?;
    check::install(lua, station.handle())?;
    install_require(
        lua,
        station.handle(),
        script_dir.to_path_buf(),
        lib_dir.to_path_buf(),
    )
}

/// [`Handle::lock_for_task`] for the Lua code calling: the view for a call that moves the arm
/// or waits (`what`), refused unless the caller is the task's own coroutine.
pub(crate) trait InTask<V> {
    fn lock_in_task(&self, lua: &Lua, what: &'static str) -> Result<Held<'_, V>, LinkError>;
}

impl<V> InTask<V> for Handle<V> {
    fn lock_in_task(&self, lua: &Lua, what: &'static str) -> Result<Held<'_, V>, LinkError> {
        self.lock_for_task(lua.current_thread().to_pointer(), what)
    }
}

/// The error of a refused station lock (the task was stopped, or a re-entrant call) or of a
/// poisoned world lock, as a Lua error.
pub(crate) fn poisoned<E: std::fmt::Display>(e: E) -> mlua::Error {
    mlua::Error::RuntimeError(e.to_string())
}

/// An API function: timed, so that the watchdog counts only the script's own VM time.
pub(crate) fn func<A, R, F>(lua: &Lua, f: F) -> mlua::Result<mlua::Function>
where
    A: mlua::FromLuaMulti,
    R: mlua::IntoLuaMulti,
    F: Fn(&Lua, A) -> mlua::Result<R> + mlua::MaybeSend + 'static,
{
    lua.create_function(move |lua, args: Args<A>| {
        let _timed = ApiCall::enter();
        let args = args.0.map_err(|e| bad_argument(lua, e))?;
        f(lua, args)
    })
}

/// A function of Lua's own library done in Rust (the string patterns): its arguments
/// converted, and misuse named at the caller's line, as [`func`] does, but not timed as an
/// API call: its CPU time is the script's, under the watchdog's budget.
pub(crate) fn library_func<A, R, F>(lua: &Lua, f: F) -> mlua::Result<mlua::Function>
where
    A: mlua::FromLuaMulti,
    R: mlua::IntoLuaMulti,
    F: Fn(&Lua, A) -> mlua::Result<R> + mlua::MaybeSend + 'static,
{
    lua.create_function(move |lua, args: Args<A>| {
        let args = args.0.map_err(|e| bad_argument(lua, e))?;
        f(lua, args)
    })
}

/// Registers `f` as `table[name]`: a named Rust function of the Lua table, given the handle
/// it works on (the script's link to the station, or a smaller one such as the robot model) and
/// its converted arguments (timed, and with argument errors named, as [`func`] does). One line
/// per Lua function, so an install reads like a table of contents.
pub(crate) fn add<H, A, R>(
    lua: &Lua,
    table: &mlua::Table,
    name: &str,
    handle: &H,
    f: fn(&Lua, &H, A) -> mlua::Result<R>,
) -> mlua::Result<()>
where
    H: Clone + mlua::MaybeSend + 'static,
    A: mlua::FromLuaMulti + 'static,
    R: mlua::IntoLuaMulti + 'static,
{
    let handle = handle.clone();
    table.set(name, func(lua, move |lua, args: A| f(lua, &handle, args))?)
}

/// Where [`add_heavy`] lists the heavy calls for the prelude, which wraps each and removes it.
const HEAVY: &str = "__armlab_heavy";

/// Registers the heavy call `table.name` (work of tens of milliseconds to seconds: a block
/// detection, a corner search, a fit, a figure): `start` checks the arguments and hands the
/// work to a job (`true`), or says why not (`false`/`nil, err`); the task waits for the job
/// (after a fresh frame first, with `fresh_frame`); then `finish`, given the same arguments,
/// turns the job's output into the call's results. The prelude makes the one Lua wrapper all
/// of them share, so the table need not exist yet (install order does not matter).
pub(crate) fn add_heavy<H, A, B, R1, R2>(
    lua: &Lua,
    (table, name): (&str, &str),
    handle: &H,
    fresh_frame: bool,
    start: fn(&Lua, &H, A) -> mlua::Result<R1>,
    finish: fn(&Lua, &H, B) -> mlua::Result<R2>,
) -> mlua::Result<()>
where
    H: Clone + mlua::MaybeSend + 'static,
    A: mlua::FromLuaMulti + 'static,
    B: mlua::FromLuaMulti + 'static,
    R1: mlua::IntoLuaMulti + 'static,
    R2: mlua::IntoLuaMulti + 'static,
{
    let list = match lua.globals().raw_get::<Option<Table>>(HEAVY)? {
        Some(t) => t,
        None => {
            let t = lua.create_table()?;
            lua.globals().raw_set(HEAVY, &t)?;
            t
        }
    };
    let entry = lua.create_table()?;
    entry.raw_set("table", table)?;
    entry.raw_set("name", name)?;
    entry.raw_set("fresh_frame", fresh_frame)?;
    let h = handle.clone();
    entry.raw_set("start", func(lua, move |lua, a: A| start(lua, &h, a))?)?;
    let h = handle.clone();
    entry.raw_set("finish", func(lua, move |lua, b: B| finish(lua, &h, b))?)?;
    list.raw_push(entry)
}

/// An API function's arguments, or the error converting them — kept rather than raised, so
/// that [`func`] can say which function and argument at the caller's line. Converted from
/// the Lua stack as mlua converts plain arguments (no list of values is built on the way).
struct Args<A>(mlua::Result<A>);

impl<A: mlua::FromLuaMulti> mlua::FromLuaMulti for Args<A> {
    fn from_lua_multi(values: mlua::MultiValue, lua: &Lua) -> mlua::Result<Self> {
        Ok(Args(A::from_lua_args(values, 1, None, lua)))
    }

    fn from_lua_args(
        values: mlua::MultiValue,
        i: usize,
        to: Option<&str>,
        lua: &Lua,
    ) -> mlua::Result<Self> {
        Ok(Args(A::from_lua_args(values, i, to, lua)))
    }

    unsafe fn from_stack_args(
        nargs: std::ffi::c_int,
        i: usize,
        to: Option<&str>,
        lua: &mlua::state::RawLua,
    ) -> mlua::Result<Self> {
        // SAFETY: the same call, with the same stack, that mlua makes for `A` itself.
        Ok(Args(unsafe { A::from_stack_args(nargs, i, to, lua) }))
    }
}

/// A conversion error of an API function's arguments, as a misuse at the caller's line that
/// names the function and the argument and says what was expected: `script.lua:9:
/// save_image: argument 2 must be a string, got nil` (mlua's own says "bad argument #2: error
/// converting Lua nil to String", with no line).
fn bad_argument(lua: &Lua, e: mlua::Error) -> mlua::Error {
    let mlua::Error::BadArgument { pos, cause, .. } = &e else {
        return e;
    };
    let name = lua
        .inspect_stack(0, |d| {
            d.names()
                .name
                .map(|n| n.trim_start_matches('_').to_string())
        })
        .flatten()
        .unwrap_or_else(|| "this function".into());
    let wanted = match cause.as_ref() {
        mlua::Error::FromLuaConversionError { from, to, message } => Some((
            *from,
            expected(to),
            message
                .as_deref()
                .map(|m| format!(" ({m})"))
                .unwrap_or_default(),
        )),
        _ => None,
    };
    match wanted {
        Some((from, want, why)) => misuse(
            lua,
            format!("{name}: argument {pos} must be {want}, got {from}{why}"),
        ),
        None => misuse(lua, format!("{name}: argument {pos}: {cause}")),
    }
}

/// What a Rust argument type asks of a Lua value, in words.
fn expected(rust_type: &str) -> String {
    match rust_type {
        "String" | "BString" | "LuaString" | "string" => "a string".into(),
        "f64" | "f32" => "a number".into(),
        "i64" | "i32" | "u64" | "u32" | "usize" | "isize" | "u8" | "u16" | "i16" | "i8" => {
            "an integer".into()
        }
        "bool" => "true or false".into(),
        "Table" | "table" => "a table".into(),
        "Function" | "function" => "a function".into(),
        other => format!("a {other}"),
    }
}

/// `file:line` of the nearest Lua caller outside the prelude, for log lines and messages.
pub fn caller_location(lua: &Lua) -> String {
    for level in 1..12 {
        let found = lua.inspect_stack(level, |d| {
            let src = d.source();
            let short = src.short_src.as_deref().unwrap_or("?").to_string();
            let what = src.what;
            (short, d.current_line(), what)
        });
        match found {
            None => break,
            Some((short, line, what)) => {
                if what == "C" || short.contains("armlab prelude") {
                    continue;
                }
                return match line {
                    Some(l) => format!("{short}:{l}"),
                    None => short,
                };
            }
        }
    }
    "script".into()
}

/// A misuse error at the caller's line.
/// A Lua value that is not what a call takes, in words that quote it and say what to give;
/// raised as the script's error at its line by [`misuse`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub(crate) struct Misuse(pub String);

pub(crate) fn misuse(lua: &Lua, msg: impl std::fmt::Display) -> mlua::Error {
    mlua::Error::RuntimeError(format!("{}: {msg}", caller_location(lua)))
}

/// The option `key` of an options table as a flag: absent (or no table) is false, and anything
/// but a boolean is the script's error, naming the key and what it was given.
pub(crate) fn flag(lua: &Lua, opts: Option<&Table>, key: &str) -> mlua::Result<bool> {
    match opts.map(|o| o.get::<Value>(key)).transpose()? {
        None | Some(Value::Nil) => Ok(false),
        Some(Value::Boolean(b)) => Ok(b),
        Some(other) => Err(misuse(
            lua,
            format!("{key} must be true or false, got {}", other.type_name()),
        )),
    }
}

/// `tostring` of each value, joined by spaces (as `print` does).
pub fn join_values(lua: &Lua, values: &[Value]) -> mlua::Result<String> {
    let tostring: mlua::Function = lua.globals().get("tostring")?;
    let mut parts = Vec::with_capacity(values.len());
    for v in values {
        parts.push(tostring.call::<String>(v.clone())?);
    }
    Ok(parts.join(" "))
}

/// A text argument: a string, a number (as Lua writes it), or the `err` of a failing call (its
/// message), so that `check.criterion(name, nil, "none", "some", err)` takes what the call
/// returned.
pub(crate) struct Text(pub String);

impl mlua::FromLua for Text {
    fn from_lua(value: Value, lua: &Lua) -> mlua::Result<Text> {
        if let Value::Table(t) = &value
            && let Some(m) = crate::script::failure::message_of(lua, t)
        {
            return Ok(Text(m));
        }
        String::from_lua(value, lua).map(Text)
    }
}

/// Most numbers a sequence argument may hold (a length from `__len` is the script's word).
pub const MAX_SEQUENCE: usize = 100_000;

/// A sequence of numbers from a Lua table, with a message naming what was wrong.
pub(crate) fn numbers(
    value: &Value,
    what: &str,
    expected: Option<usize>,
) -> Result<Vec<f64>, Misuse> {
    let Value::Table(t) = value else {
        return Err(Misuse(format!(
            "{what} must be a table of numbers, got {}",
            value.type_name()
        )));
    };
    // Plain tables by raw access (the common, fast case); through metamethods otherwise, so
    // read-only views like config.robot.poses.home work too.
    let plain = t.metatable().is_none();
    let len = if plain {
        t.raw_len() as i64
    } else {
        t.len().map_err(|e| Misuse(format!("{what}: {e}")))?
    };
    if len < 0 || len > MAX_SEQUENCE as i64 {
        return Err(Misuse(format!(
            "{what} has {len} entries: give at most {MAX_SEQUENCE} numbers"
        )));
    }
    if let Some(n) = expected
        && len != n as i64
    {
        return Err(Misuse(format!("{what} needs {n} values, got {len}")));
    }
    let mut out = Vec::with_capacity(len as usize);
    for i in 1..=len {
        let v = if plain {
            t.raw_get::<Value>(i)
        } else {
            t.get::<Value>(i)
        };
        match v {
            Ok(Value::Number(x)) => out.push(x),
            Ok(Value::Integer(x)) => out.push(x as f64),
            Ok(other) => {
                return Err(Misuse(format!(
                    "{what}[{i}] must be a number, got {}",
                    other.type_name()
                )));
            }
            Err(e) => return Err(Misuse(format!("{what}[{i}]: {e}"))),
        }
    }
    Ok(out)
}

/// A pose from `{x, y, z, roll, pitch, yaw}` (array) or `{x=, y=, z=, roll=, pitch=, yaw=}`.
pub(crate) fn pose_from(value: &Value) -> Result<Pose, Misuse> {
    let Value::Table(t) = value else {
        return Err(Misuse(format!(
            "a pose must be a table, got {}",
            value.type_name()
        )));
    };
    let named = ["x", "y", "z", "roll", "pitch", "yaw"];
    let mut a = [0.0; 6];
    let listed = t.len().unwrap_or(0);
    if listed >= 6 {
        let v = numbers(value, "pose", None)?;
        a.copy_from_slice(&v[..6]);
    } else if listed > 0 && matches!(t.get::<Value>("x"), Ok(Value::Nil)) {
        // A list that is too short: say so, not that the names are missing.
        return Err(Misuse(format!(
            "the pose has {listed} value{}, it needs 6: x, y, z (mm), roll, pitch, yaw (rad; the tool points down at roll = math.pi, pitch = 0)",
            if listed == 1 { "" } else { "s" }
        )));
    } else {
        for (k, key) in named.iter().enumerate() {
            a[k] = match t.get::<Value>(*key) {
                Ok(Value::Number(x)) => x,
                Ok(Value::Integer(x)) => x as f64,
                // No silent defaults: a missing roll once became 0 (the tool pointing up) and
                // the error that followed was about joint 2.
                Ok(Value::Nil) => {
                    let missing: Vec<&str> = named
                        .iter()
                        .filter(|k| matches!(t.get::<Value>(**k), Ok(Value::Nil)))
                        .copied()
                        .collect();
                    return Err(Misuse(format!(
                        "the pose has no {}: give x, y, z (mm) and roll, pitch, yaw (rad; the tool points down at roll = math.pi, pitch = 0), or a 6-array",
                        missing.join(", ")
                    )));
                }
                Ok(other) => {
                    return Err(Misuse(format!(
                        "pose.{key} must be a number (mm or rad), got {}",
                        other.type_name()
                    )));
                }
                Err(e) => return Err(Misuse(e.to_string())),
            };
        }
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(Misuse(format!("pose {a:?} must be finite")));
    }
    for (k, key) in named.iter().enumerate().skip(3) {
        if a[k].abs() > 2.0 * std::f64::consts::PI + 1e-9 {
            return Err(Misuse(format!(
                "pose.{key} = {} is more than 2π: angles are in radians (math.rad({}) if you meant degrees)",
                crate::shown::short(a[k]),
                crate::shown::short(a[k])
            )));
        }
    }
    Ok(Pose::from_array(a))
}

/// A pose as a table with both the array part and the named fields.
pub(crate) fn pose_to(lua: &Lua, p: &Pose) -> mlua::Result<Table> {
    let t = lua.create_sequence_from(p.to_array())?;
    for (k, v) in ["x", "y", "z", "roll", "pitch", "yaw"]
        .iter()
        .zip(p.to_array())
    {
        t.set(*k, v)?;
    }
    Ok(t)
}

/// True for a plain file name in the data directory: letters, digits, `_`, `-`, `.`, not
/// starting with a dot (so no folders, no `..`, no hidden files). One rule for every API call
/// that writes or reads a data file.
pub(crate) fn is_plain_file_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

/// Module names are dotted identifiers: no paths, no `..`.
pub fn valid_module_name(name: &str) -> bool {
    !name.is_empty()
        && name.split('.').all(|part| {
            !part.is_empty() && part.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        })
}

/// The file a module name refers to: the script's folder first, then `scripts/lib`.
pub fn resolve_module(name: &str, script_dir: &Path, lib_dir: &Path) -> Option<PathBuf> {
    if !valid_module_name(name) {
        return None;
    }
    let rel = format!("{}.lua", name.replace('.', "/"));
    [script_dir.join(&rel), lib_dir.join(&rel)]
        .into_iter()
        .find(|p| p.is_file())
}

fn install_require(
    lua: &Lua,
    station: Handle<Modules>,
    script_dir: PathBuf,
    lib_dir: PathBuf,
) -> mlua::Result<()> {
    let loaded = lua.create_table()?;
    // The modules being loaded now, outermost first: a require of one of them is a cycle.
    let loading: std::sync::Arc<std::sync::Mutex<Vec<String>>> = Default::default();
    let require = lua.create_function(move |lua, name: String| {
        if let Ok(v) = loaded.get::<Value>(name.as_str())
            && v != Value::Nil {
                return Ok(v);
            }
        if !valid_module_name(&name) {
            return Err(misuse(lua, format!("require(\"{name}\"): module names are dotted identifiers like \"motion\" or \"grid.layout\"")));
        }
        let Some(path) = resolve_module(&name, &script_dir, &lib_dir) else {
            return Err(misuse(
                lua,
                format!(
                    "require(\"{name}\"): no {}.lua in {} (the script's folder) or {} (the station's scripts/lib)",
                    name.replace('.', "/"),
                    script_dir.display(),
                    lib_dir.display()
                ),
            ));
        };
        let text = std::fs::read_to_string(&path).map_err(|e| misuse(lua, format!("{}: {e}", path.display())))?;
        let chunk = lua
            .load(text)
            .set_name(format!("@{}", path.display()))
            .set_mode(mlua::chunk::ChunkMode::Text)
            .into_function()?;
        {
            let mut now = loading.lock().unwrap_or_else(|p| p.into_inner());
            if let Some(i) = now.iter().position(|n| *n == name) {
                let cycle: Vec<&str> = now[i..].iter().map(String::as_str).chain([name.as_str()]).collect();
                return Err(misuse(lua, format!(
                    "require(\"{name}\"): a cycle ({}): a module cannot require one that is still loading; move what both need into a third module",
                    cycle.join(" → ")
                )));
            }
            now.push(name.clone());
        }
        let called = chunk.call::<Value>(name.as_str());
        loading.lock().unwrap_or_else(|p| p.into_inner()).retain(|n| *n != name);
        let value = called?;
        let value = if value == Value::Nil { Value::Boolean(true) } else { value };
        loaded.set(name.as_str(), value.clone())?;
        if let Ok(mut s) = station.lock_any() {
            s.note_required(path);
        }
        Ok(value)
    })?;
    lua.globals().set("require", require)
}

#[cfg(test)]
pub(crate) mod hostile;

#[cfg(test)]
mod tests {
    use super::hostile::{Spec, build, lua, spec};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

        #[test]
        fn numbers_never_panics_and_gives_only_what_it_promises(s in spec(), n in prop_oneof![Just(None), Just(Some(6usize)), Just(Some(3usize))]) {
            let lua = lua();
            let v = build(&lua, &s).unwrap();
            match numbers(&v, "q", n) {
                Ok(xs) => {
                    prop_assert!(xs.len() <= MAX_SEQUENCE);
                    if let Some(n) = n {
                        prop_assert_eq!(xs.len(), n);
                    }
                    // A plain table of numbers comes back as it is.
                    if let Spec::Table { items, meta: None, .. } = &s {
                        let plain: Option<Vec<f64>> = items
                            .iter()
                            .map(|i| match i {
                                Spec::Num(x) => Some(*x),
                                Spec::Int(n) => Some(*n as f64),
                                _ => None,
                            })
                            .collect();
                        if let Some(want) = plain {
                            prop_assert_eq!(xs.len(), want.len());
                            for (a, b) in xs.iter().zip(&want) {
                                prop_assert!(a == b || (a.is_nan() && b.is_nan()));
                            }
                        }
                    }
                }
                Err(e) => prop_assert!(e.to_string().starts_with("q"), "{}", e),
            }
        }

        #[test]
        fn pose_from_never_panics_and_gives_finite_poses(s in spec()) {
            let lua = lua();
            let v = build(&lua, &s).unwrap();
            match pose_from(&v) {
                Ok(p) => prop_assert!(p.to_array().iter().all(|x| x.is_finite()), "{:?}", p),
                Err(e) => prop_assert!(!e.to_string().is_empty()),
            }
        }
    }

    #[test]
    fn a_pose_says_what_is_missing_and_catches_degrees() {
        let lua = lua();
        let v: Value = lua.load("return {x = 250, y = 0, z = 100}").eval().unwrap();
        let e = pose_from(&v).unwrap_err();
        assert!(
            e.to_string().contains("the pose has no roll, pitch, yaw"),
            "{e}"
        );
        let v: Value = lua
            .load("return {x = 250, y = 0, z = 100, roll = 180, pitch = 0, yaw = 0}")
            .eval()
            .unwrap();
        let e = pose_from(&v).unwrap_err();
        assert!(
            e.to_string().contains("pose.roll = 180 is more than 2π")
                && e.to_string().contains("math.rad(180)"),
            "{e}"
        );
        let v: Value = lua
            .load("return {250, 0, 100, math.pi, 0, -2 * math.pi}")
            .eval()
            .unwrap();
        assert!(pose_from(&v).is_ok(), "±2π is an angle");
    }

    #[test]
    fn a_plain_sequence_of_numbers_is_read_exactly() {
        let lua = lua();
        let v: Value = lua
            .load("return {1, -0.0, 2.5, 1e308, math.maxinteger}")
            .eval()
            .unwrap();
        let xs = numbers(&v, "q", None).unwrap();
        assert_eq!(xs, vec![1.0, -0.0, 2.5, 1e308, i64::MAX as f64]);
        assert!(xs[1].is_sign_negative(), "−0 kept");
    }
}

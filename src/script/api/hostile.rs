//! Arbitrary Lua values for the property tests of the argument converters: plain data at the
//! edges (NaN, ±inf, −0, huge, extreme integers, long and control-character strings) and tables
//! whose metatables lie (`__len` of 2^62, −1, NaN or an error; `__index` that errors, gives NaN or
//! calls back into Lua), nested a few levels deep.

use mlua::{Lua, Value};
use proptest::collection::vec;
use proptest::option;
use proptest::prelude::*;

/// A value to build in a Lua state.
#[derive(Clone, Debug)]
pub enum Spec {
    Nil,
    Bool(bool),
    Int(i64),
    Num(f64),
    Str(String),
    Function,
    Table {
        items: Vec<Spec>,
        named: Vec<(String, Spec)>,
        meta: Option<Meta>,
    },
}

/// What a table's metatable does.
#[derive(Clone, Debug)]
pub enum Meta {
    /// `__len` returns this integer.
    LenInt(i64),
    /// `__len` returns this float.
    LenFloat(f64),
    /// `__len` raises an error.
    LenErrors,
    /// `__index` raises an error.
    IndexErrors,
    /// `__index` gives this number for every key.
    IndexGives(f64),
    /// `__len` says 6 and `__index` gives NaN.
    SixNaNs,
}

/// Numbers at the edges and ordinary ones.
pub fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(-0.0),
        Just(1e308),
        Just(-1e308),
        Just(1e-300),
        Just(f64::MAX),
        Just(2f64.powi(62)),
        -1e4..1e4f64,
        any::<f64>(),
    ]
}

fn meta() -> impl Strategy<Value = Meta> {
    prop_oneof![
        prop_oneof![
            Just(i64::MAX),
            Just(i64::MIN),
            Just(1 << 62),
            Just(-1),
            Just(6),
            0..10i64
        ]
        .prop_map(Meta::LenInt),
        number().prop_map(Meta::LenFloat),
        Just(Meta::LenErrors),
        Just(Meta::IndexErrors),
        number().prop_map(Meta::IndexGives),
        Just(Meta::SixNaNs),
    ]
}

/// Keys the converters look for, and some they do not.
fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("x"),
        Just("y"),
        Just("z"),
        Just("roll"),
        Just("pitch"),
        Just("yaw"),
        Just("speed"),
        Just("accel"),
        Just("cols"),
        Just("rows"),
        Just("square"),
        Just("region"),
        Just("all"),
        Just("colour"),
        Just("size"),
        Just("blocks"),
        Just("max_stack"),
        Just("on"),
        Just("bins"),
        Just("values"),
        Just("title"),
        Just("method"),
        Just("flange"),
        Just("frames"),
        Just("full_search"),
        Just("\u{1b}[2J"),
    ]
    .prop_map(String::from)
}

/// Any value, tables nested up to three levels.
pub fn spec() -> impl Strategy<Value = Spec> {
    let leaf = prop_oneof![
        Just(Spec::Nil),
        any::<bool>().prop_map(Spec::Bool),
        prop_oneof![Just(i64::MAX), Just(i64::MIN), any::<i64>(), -10..10i64].prop_map(Spec::Int),
        number().prop_map(Spec::Num),
        prop_oneof![
            "[a-z_ ]{0,8}",
            Just("red".to_string()),
            Just("large".to_string()),
            Just("../../etc/passwd".to_string()),
            Just("a\u{0}b\u{1b}[31m".to_string()),
            Just("x".repeat(70_000)),
        ]
        .prop_map(Spec::Str),
        Just(Spec::Function),
    ];
    leaf.prop_recursive(3, 64, 8, |inner| {
        (
            vec(inner.clone(), 0..8),
            vec((key(), inner), 0..6),
            option::of(meta()),
        )
            .prop_map(|(items, named, meta)| Spec::Table { items, named, meta })
    })
}

/// Builds `spec` in `lua`.
pub fn build(lua: &Lua, spec: &Spec) -> mlua::Result<Value> {
    Ok(match spec {
        Spec::Nil => Value::Nil,
        Spec::Bool(b) => Value::Boolean(*b),
        Spec::Int(i) => Value::Integer(*i),
        Spec::Num(x) => Value::Number(*x),
        Spec::Str(s) => Value::String(lua.create_string(s)?),
        Spec::Function => Value::Function(lua.load("return function() return 1 end").eval()?),
        Spec::Table { items, named, meta } => {
            let t = lua.create_table()?;
            for (i, it) in items.iter().enumerate() {
                t.raw_set(i + 1, build(lua, it)?)?;
            }
            for (k, v) in named {
                t.raw_set(k.as_str(), build(lua, v)?)?;
            }
            if let Some(m) = meta {
                let mt: mlua::Table = match m {
                    Meta::LenInt(n) => lua
                        .load("local n = ... return { __len = function() return n end }")
                        .call(*n)?,
                    Meta::LenFloat(x) => lua
                        .load("local n = ... return { __len = function() return n end }")
                        .call(*x)?,
                    Meta::LenErrors => lua
                        .load("return { __len = function() error('a lying __len') end }")
                        .eval()?,
                    Meta::IndexErrors => lua
                        .load("return { __index = function() error('a failing __index') end }")
                        .eval()?,
                    Meta::IndexGives(x) => lua
                        .load("local x = ... return { __index = function() return x end }")
                        .call(*x)?,
                    Meta::SixNaNs => lua
                        .load("return { __len = function() return 6 end, __index = function() return 0/0 end }")
                        .eval()?,
                };
                t.set_metatable(Some(mt))?;
            }
            Value::Table(t)
        }
    })
}

/// `spec` built in `lua` as an API function's options argument: the table, or `None` when
/// the value is not one (what the converters see for a missing or non-table argument).
pub fn options(lua: &Lua, spec: &Spec) -> Option<mlua::Table> {
    match build(lua, spec) {
        Ok(Value::Table(t)) => Some(t),
        _ => None,
    }
}

/// A Lua state with the sandbox's memory limit, for building values in.
pub fn lua() -> Lua {
    let lua = Lua::new();
    let _ = lua.set_memory_limit(256 << 20);
    lua
}

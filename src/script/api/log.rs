//! `log`: info, warn and error lines with the script's file and line, for the dashboard and
//! headless output.

use super::{caller_location, join_values, poisoned};
use crate::runtime::station::{Level, Station};
use mlua::{Lua, Value, Variadic};
use std::sync::{Arc, Mutex};

pub(super) fn install(lua: &Lua, station: Arc<Mutex<Station>>) -> mlua::Result<()> {
    let t = lua.create_table()?;
    for (name, level) in [
        ("info", Level::Info),
        ("warn", Level::Warn),
        ("error", Level::Error),
    ] {
        let st = station.clone();
        t.set(
            name,
            lua.create_function(move |lua, args: Variadic<Value>| {
                let text = join_values(lua, &args)?;
                let at = caller_location(lua);
                st.lock().map_err(poisoned)?.log(level, at, text);
                Ok(())
            })?,
        )?;
    }
    lua.globals().set("log", t)
}

//! `log`: debug, info, warn and error lines with the script's file and line, for the dashboard and
//! headless output.

use super::{caller_location, join_values, poisoned};
use crate::runtime::link::{Handle, Logging};
use crate::runtime::log_book::Level;
use mlua::{Lua, Value, Variadic};

pub(super) fn install(lua: &Lua, station: Handle<Logging>) -> mlua::Result<()> {
    let t = lua.create_table()?;
    for (name, level) in [
        ("debug", Level::Debug),
        ("info", Level::Info),
        ("warn", Level::Warn),
        ("error", Level::Error),
    ] {
        let st = station.clone();
        t.set(
            name,
            super::func(lua, move |lua, args: Variadic<Value>| {
                let text = join_values(lua, &args)?;
                let at = caller_location(lua);
                st.lock().map_err(poisoned)?.log(level, at, text);
                Ok(())
            })?,
        )?;
    }
    lua.globals().set("log", t)
}

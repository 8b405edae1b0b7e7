//! `dash`: script-defined dashboard keys (`dash.key("x", "label", fn)`) and values
//! (`dash.set("name", value)`).

use super::limits::{DASH_KEYS_MAX, DASH_NAME_MAX, DASH_VALUE_MAX, DASH_VALUES_MAX, bounded, room};
use super::{join_values, misuse, poisoned};
use crate::runtime::link::{Handle, Panel};
use mlua::{Function, Lua, Value};

/// Name of the global table holding the key handlers (not part of the API).
pub const HANDLERS: &str = "__armlab_dash_handlers";

/// Keys the dashboard itself uses; scripts cannot take them.
pub const RESERVED: [&str; 9] = [" ", "r", "p", "o", "c", "t", "q", "v", "?"];

pub(super) fn install(lua: &Lua, station: Handle<Panel>) -> mlua::Result<()> {
    let handlers = lua.create_table()?;
    lua.globals().set(HANDLERS, handlers.clone())?;
    let t = lua.create_table()?;
    let st = station.clone();
    t.set(
        "key",
        super::func(lua, move |lua, (key, label, f): (String, String, Function)| {
            let printable = key.chars().count() == 1 && !key.chars().any(char::is_control);
            if !printable || RESERVED.contains(&key.as_str()) {
                let shown: String = key.chars().take(20).flat_map(char::escape_debug).collect();
                return Err(misuse(
                    lua,
                    format!("dash.key(\"{shown}\"): give one printable character not used by the dashboard (space r p o c t q v ?; Tab, Enter and the arrows are the dashboard's too)"),
                ));
            }
            let label = bounded(lua, "dash.key's label", label, DASH_NAME_MAX)?;
            let mut s = st.lock().map_err(poisoned)?;
            s.panel_mut().remove_key(&key);
            room(lua, "dash.key", s.panel().keys().len(), DASH_KEYS_MAX)?;
            handlers.set(key.as_str(), f)?;
            s.panel_mut().add_key(key, label);
            Ok(())
        })?,
    )?;
    let st = station;
    t.set(
        "set",
        super::func(lua, move |lua, (name, value): (String, Value)| {
            let name = bounded(lua, "dash.set's name", name, DASH_NAME_MAX)?;
            let text = join_values(lua, std::slice::from_ref(&value))?;
            let text = bounded(
                lua,
                &format!("dash.set(\"{name}\")'s value"),
                text,
                DASH_VALUE_MAX,
            )?;
            let mut s = st.lock().map_err(poisoned)?;
            if !s.panel().values().contains_key(&name) {
                room(
                    lua,
                    "dash.set of a new name",
                    s.panel().values().len(),
                    DASH_VALUES_MAX,
                )?;
            }
            s.panel_mut().set_value(name, text);
            Ok(())
        })?,
    )?;
    lua.globals().set("dash", t)
}

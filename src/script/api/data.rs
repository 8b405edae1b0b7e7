//! `data`: load and save tables as JSON or TOML files under the data directory, written
//! atomically (a crash mid-save leaves the old file, never half a file). A saved table carries
//! the run's provenance stamp under `provenance` (which `data.load` leaves out again).

use super::{add, is_plain_file_name, misuse, poisoned};
use crate::runtime::link::{Files, Handle};
use crate::script::failure::{Failure, Kind};
use mlua::{Lua, LuaSerdeExt, Table, Value};
use std::path::PathBuf;

/// Plain file names only: letters, digits, `_`, `-`, `.`; `.json` (the default) or `.toml`.
fn file_name(name: &str) -> Result<String, super::Misuse> {
    if !is_plain_file_name(name) {
        return Err(super::Misuse(format!(
            "data name \"{name}\": use a plain file name (letters, digits, _ - .), no folders"
        )));
    }
    if name.ends_with(".json") || name.ends_with(".toml") {
        Ok(name.to_string())
    } else if name.contains('.') {
        Err(super::Misuse(format!(
            "data name \"{name}\": the file must end in .json or .toml"
        )))
    } else {
        Ok(format!("{name}.json"))
    }
}

fn path_of(station: &Handle<Files>, lua: &Lua, name: &str) -> mlua::Result<PathBuf> {
    let f = file_name(name).map_err(|e| misuse(lua, e))?;
    Ok(station.lock().map_err(poisoned)?.data_dir().join(f))
}

/// Writes `text` to `path` atomically: `true`, or `nil, err` with the failure also noted on
/// the station (a task whose files were not written cannot end as finished).
fn saved(
    lua: &Lua,
    st: &Handle<Files>,
    path: &std::path::Path,
    text: &str,
) -> mlua::Result<(Value, Value)> {
    match crate::fsutil::write_atomic(path, text.as_bytes()) {
        Ok(()) => Ok((Value::Boolean(true), Value::Nil)),
        Err(e) => {
            let why = format!("cannot write {}: {e}", path.display());
            st.lock().map_err(poisoned)?.note_lost_write(why.clone());
            Failure::new(Kind::File, why).nil_err(lua)
        }
    }
}

pub(super) fn install(lua: &Lua, station: Handle<Files>) -> mlua::Result<()> {
    let t = lua.create_table()?;
    add(lua, &t, "save", &station, data_save)?;
    add(lua, &t, "load", &station, data_load)?;
    add(lua, &t, "save_csv", &station, data_save_csv)?;
    add(lua, &t, "exists", &station, data_exists)?;
    lua.globals().set("data", t)
}

/// The Lua function `data.save`.
fn data_save(
    lua: &Lua,
    st: &Handle<Files>,
    (name, value): (String, Value),
) -> mlua::Result<(Value, Value)> {
    let path = path_of(st, lua, &name)?;
    let json: serde_json::Value = lua.from_value(value).map_err(|e| {
        misuse(
            lua,
            format!("data.save(\"{name}\"): cannot store this value: {e}"),
        )
    })?;
    // A table carries where it came from (stripped again by data.load).
    let stamp = st.lock().map_err(poisoned)?.provenance().clone();
    let json = stamp.into_json(json);
    let text = if path.extension().is_some_and(|e| e == "toml") {
        toml::to_string_pretty(&json).map_err(|e| {
            misuse(
                lua,
                format!("data.save(\"{name}\"): TOML cannot hold this value ({e}); use .json"),
            )
        })?
    } else {
        serde_json::to_string_pretty(&json).map_err(|e| misuse(lua, e))?
    };
    saved(lua, st, &path, &text)
}

/// The Lua function `data.load`.
fn data_load(lua: &Lua, st: &Handle<Files>, name: String) -> mlua::Result<(Value, Value)> {
    let path = path_of(st, lua, &name)?;
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            let why = format!("cannot read {}: {e}", path.display());
            return Failure::new(Kind::File, why).nil_err(lua);
        }
    };
    let unreadable = |e: &dyn std::fmt::Display| {
        Failure::new(Kind::File, format!("{}: {e}", path.display())).nil_err(lua)
    };
    let parsed: serde_json::Value = if path.extension().is_some_and(|e| e == "toml") {
        match toml::from_str(&text) {
            Ok(v) => v,
            Err(e) => return unreadable(&e),
        }
    } else {
        match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => return unreadable(&e),
        }
    };
    let v = crate::provenance::Stamp::strip_json(parsed);
    Ok((lua.to_value(&v)?, Value::Nil))
}

/// The Lua function `data.save_csv`.
fn data_save_csv(
    lua: &Lua,
    st: &Handle<Files>,
    (name, rows): (String, Table),
) -> mlua::Result<(Value, Value)> {
    if !name.ends_with(".csv") {
        return Err(misuse(
            lua,
            format!("data.save_csv(\"{name}\"): the name must end in .csv"),
        ));
    }
    if !is_plain_file_name(&name) {
        return Err(misuse(
            lua,
            format!(
                "data name \"{name}\": use a plain file name (letters, digits, _ - .), no folders"
            ),
        ));
    }
    let path = st.lock().map_err(poisoned)?.data_dir().join(&name);
    let tostring: mlua::Function = lua.globals().get("tostring")?;
    let mut text = String::new();
    for row in rows.sequence_values::<Table>() {
        let row = row.map_err(|e| {
            misuse(
                lua,
                format!("data.save_csv: every row must be a table ({e})"),
            )
        })?;
        let mut cells = Vec::new();
        for v in row.sequence_values::<Value>() {
            let s: String = tostring.call(v?)?;
            // Quote cells that need it.
            cells.push(if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s
            });
        }
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    saved(lua, st, &path, &text)
}

/// The Lua function `data.exists`.
fn data_exists(lua: &Lua, st: &Handle<Files>, name: String) -> mlua::Result<bool> {
    Ok(path_of(st, lua, &name)?.is_file())
}

#[cfg(test)]
mod tests {
    use super::file_name;

    #[test]
    fn names() {
        assert_eq!(file_name("waypoints").unwrap(), "waypoints.json");
        assert_eq!(file_name("cal.toml").unwrap(), "cal.toml");
        assert!(file_name("../etc/passwd").is_err());
        assert!(file_name("a/b").is_err());
        assert!(file_name(".hidden").is_err());
        assert!(file_name("x.exe").is_err());
    }
}

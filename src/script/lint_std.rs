//! The armlab standard library for the selene Lua linter, generated from the API as it is
//! registered (a sandboxed state with every table installed, walked from Lua so read-only
//! proxies are seen through) and the argument lists of the stubs (`scripts/types/armlab.lua`):
//! a misspelt API call, a call with too many arguments or one of the functions the sandbox
//! removes is then a lint error in the editor and in CI (`armlab lint-std`; the book's "Writing
//! Lua tasks", "Editor and lint").

use super::api;
use super::control::{Link, TaskControl};
use crate::runtime::station::Station;
use mlua::ErrorContext as _;
use std::fmt::Write as _;
use std::sync::{Arc, Mutex};

/// What the sandbox takes away from the Lua library (host.rs `sandbox`), as selene's base
/// describes it: each member of a removed table is removed too, or `os.exit` would still lint.
const REMOVED: [&str; 7] = [
    "dofile",
    "loadfile",
    "os",
    "io",
    "debug",
    "package",
    "string.dump",
];

/// The members of the removed tables in selene's lua51 base.
const REMOVED_MEMBERS: [(&str, &[&str]); 4] = [
    (
        "os",
        &[
            "clock",
            "date",
            "difftime",
            "execute",
            "exit",
            "getenv",
            "remove",
            "rename",
            "setlocale",
            "time",
            "tmpname",
        ],
    ),
    (
        "io",
        &[
            "close", "flush", "input", "lines", "open", "output", "popen", "read", "stderr",
            "stdin", "stdout", "tmpfile", "type", "write",
        ],
    ),
    (
        "debug",
        &[
            "debug",
            "getfenv",
            "gethook",
            "getinfo",
            "getlocal",
            "getmetatable",
            "getregistry",
            "getupvalue",
            "setfenv",
            "sethook",
            "setlocal",
            "setmetatable",
            "setupvalue",
            "traceback",
        ],
    ),
    (
        "package",
        &[
            "cpath", "loaded", "loaders", "loadlib", "path", "preload", "seeall",
        ],
    ),
];

/// What Lua 5.2–5.4 added to the 5.1 library that selene's base (lua51) describes, declared
/// when the script state has it. (selene's lua52/lua53 bases would bring some of these, but a
/// base's `lua_versions` replaces the std's own, and the parser would then refuse 5.3 syntax
/// such as `//` and `&`.)
const LUA54: [&str; 24] = [
    "warn",
    "rawlen",
    "coroutine.close",
    "coroutine.isyieldable",
    "math.tointeger",
    "math.type",
    "math.ult",
    "math.maxinteger",
    "math.mininteger",
    "string.pack",
    "string.packsize",
    "string.unpack",
    "table.move",
    "table.pack",
    "table.unpack",
    "utf8.char",
    "utf8.charpattern",
    "utf8.codepoint",
    "utf8.codes",
    "utf8.len",
    "utf8.offset",
    "load",
    "xpcall",
    "select",
];

/// What Lua 5.1 had and 5.4 has not (selene's lua51 base describes them): removed when the
/// script state lacks them.
const LUA51_ONLY: [&str; 15] = [
    "setfenv",
    "getfenv",
    "unpack",
    "loadstring",
    "module",
    "gcinfo",
    "newproxy",
    "math.pow",
    "math.ldexp",
    "math.frexp",
    "math.log10",
    "table.getn",
    "table.setn",
    "table.maxn",
    "table.foreach",
];

/// Tables whose keys are data, not API (a robot's named poses differ per robot): any entry.
const DATA_MAPS: [&str; 1] = ["config.robot.poses"];

/// Walks the API's tables from Lua: `path<TAB>kind` lines, kind one of function, property
/// (a number, string or boolean) or any (a list or a map of names: its entries are data).
const WALK: &str = r#"
local tables, out, lua54, data_maps, lua51_only = ...
local is_data = {}
for _, p in ipairs(data_maps) do is_data[p] = true end
local function walk(prefix, t, depth)
  local keys = {}
  for k in pairs(t) do keys[#keys + 1] = k end
  for _, k in ipairs(keys) do
    local v = t[k]
    if type(k) == "string" and k:sub(1, 1) ~= "_" then
      local path = prefix .. "." .. k
      local kind = type(v)
      if kind == "function" then
        out[#out + 1] = path .. "\tfunction"
      elseif kind == "table" then
        if depth >= 3 or v[1] ~= nil or is_data[path] then
          out[#out + 1] = path .. "\tany"
        else
          walk(path, v, depth + 1)
        end
      else
        out[#out + 1] = path .. "\tproperty"
      end
    end
  end
end
for _, name in ipairs(tables) do walk(name, _G[name], 0) end
local function lookup(name)
  local t, k = _G, name
  local dot = name:find(".", 1, true)
  if dot then t, k = _G[name:sub(1, dot - 1)], name:sub(dot + 1) end
  if type(t) == "table" then return t[k] end
end
for _, name in ipairs(lua54) do
  local v = lookup(name)
  if type(v) == "function" then
    out[#out + 1] = name .. "\tfunction"
  elseif v ~= nil then
    out[#out + 1] = name .. "\tproperty"
  end
end
for _, name in ipairs(lua51_only) do
  if lookup(name) == nil then out[#out + 1] = name .. "\tremoved" end
end
"#;

/// The selene standard library (YAML, std v2) for the API registered on `station`, with the
/// argument lists of `stubs`.
pub fn selene_std(station: Arc<Mutex<Station>>, stubs: &str) -> mlua::Result<String> {
    // The state a script gets: the same libraries, the sandbox, the API and the prelude (which
    // defines the waiting calls over their `_` halves).
    let lua = mlua::Lua::new_with(super::host::script_libs(), mlua::LuaOptions::default())?;
    let control = TaskControl::new();
    let link = Link::new(station, control.clone());
    let dir = std::env::temp_dir();
    let watchdog = super::control::Watchdog::new(control, std::time::Duration::from_secs(1));
    super::host::sandbox(&lua, link.clone(), &watchdog, 64 << 20).context("the sandbox")?;
    api::install(&lua, link, &dir, &dir).context("installing the API")?;
    lua.load(super::host::PRELUDE)
        .set_name(super::host::PRELUDE_NAME)
        .exec()
        .context("the prelude")?;
    let out = lua.create_table()?;
    let tables = lua.create_sequence_from(api::TABLES)?;
    let lua54 = lua.create_sequence_from(LUA54)?;
    let data_maps = lua.create_sequence_from(DATA_MAPS)?;
    let lua51_only = lua.create_sequence_from(LUA51_ONLY)?;
    lua.load(WALK)
        .set_name("=[lint-std walk]")
        .call::<()>((tables, out.clone(), lua54, data_maps, lua51_only))
        .context("walking the API")?;
    let mut entries: Vec<(String, String)> = out
        .sequence_values::<String>()
        .filter_map(Result::ok)
        .filter_map(|l| {
            l.split_once('\t')
                .map(|(p, k)| (p.to_string(), k.to_string()))
        })
        .collect();
    entries.sort();
    let stubs = super::stubs::Stubs::parse(stubs).map_err(mlua::Error::external)?;
    let mut y = String::from(
        "---\n# The armlab API for selene, generated by `armlab lint-std` from the registered API and\n\
         # scripts/types/armlab.lua: do not edit (tests/station/lint.rs checks it is up to date).\n\
         base: lua51\nname: armlab\nlua_versions:\n  - lua52\n  - lua53\n  - lua54\nglobals:\n",
    );
    for (path, kind) in &entries {
        let _ = writeln!(y, "  {path}:");
        match kind.as_str() {
            "function" => match stubs.function(path).map(|f| &f.params) {
                Some(ps) if ps.is_empty() => y.push_str("    args: []\n"),
                Some(ps) => {
                    y.push_str("    args:\n");
                    for p in ps {
                        if p.is_rest() {
                            y.push_str("      - type: \"...\"\n        required: false\n");
                        } else if p.optional {
                            y.push_str("      - type: any\n        required: false\n");
                        } else {
                            y.push_str("      - type: any\n");
                        }
                    }
                }
                // Registered but not stubbed (LUA54's): any arguments.
                None => y.push_str("    args:\n      - type: \"...\"\n        required: false\n"),
            },
            "property" => y.push_str("    property: read-only\n"),
            "removed" => y.push_str("    removed: true\n"),
            _ => y.push_str("    any: true\n"),
        }
    }
    for name in REMOVED {
        let _ = writeln!(y, "  {name}:\n    removed: true");
        for (table, members) in REMOVED_MEMBERS {
            if table == name {
                for m in members {
                    let _ = writeln!(y, "  {name}.{m}:\n    removed: true");
                }
            }
        }
    }
    Ok(y)
}

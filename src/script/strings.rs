//! The sandbox's `string.find`, `string.match`, `string.gmatch` and `string.gsub`: Lua's own
//! functions, argument for argument and result for result, over [`crate::script::pattern`],
//! whose matcher the watchdog and the e-stop can stop (see there why). Misuse is raised at the
//! script's line (`task.lua:3: string.find: malformed pattern (ends with '%')`).

use super::api::{caller_location, library_func, misuse};
use super::control::{Halt, Watchdog};
use super::pattern::{CHECK_EVERY, Capture, Matcher, PatternError, is_plain, start_offset};
use mlua::{Lua, LuaString, MultiValue, Table, Value};
use std::cell::Cell;
use std::ops::Range;

/// Replaces the four pattern functions of `string` (Lua's `string` table, which is also the
/// strings' metatable index, so `s:find(...)` is covered). `max_bytes` bounds what `gsub` builds
/// outside Lua's allocator (the script's memory limit).
pub fn install(
    lua: &Lua,
    string: &Table,
    watchdog: &Watchdog,
    max_bytes: usize,
) -> mlua::Result<()> {
    let w = watchdog.clone();
    string.set(
        "find",
        library_func(
            lua,
            move |lua, (s, p, init, plain): (LuaString, LuaString, Option<i64>, Value)| {
                let plain = !matches!(plain, Value::Nil | Value::Boolean(false));
                find(lua, &w, (&s, &p), init, Some(plain))
            },
        )?,
    )?;
    let w = watchdog.clone();
    string.set(
        "match",
        library_func(
            lua,
            move |lua, (s, p, init): (LuaString, LuaString, Option<i64>)| {
                find(lua, &w, (&s, &p), init, None)
            },
        )?,
    )?;
    let w = watchdog.clone();
    string.set(
        "gmatch",
        library_func(
            lua,
            move |lua, (s, p, init): (LuaString, LuaString, Option<i64>)| {
                gmatch(lua, &w, s, p, init)
            },
        )?,
    )?;
    let w = watchdog.clone();
    string.set(
        "gsub",
        library_func(
            lua,
            move |lua, (s, p, repl, max): (LuaString, LuaString, Value, Option<i64>)| {
                gsub(lua, &w, (&s, &p), &repl, max, max_bytes)
            },
        )?,
    )
}

/// The watchdog's check, with the script's line for its message.
fn checker<'a>(lua: &'a Lua, w: &'a Watchdog) -> impl FnMut() -> Result<(), Halt> + 'a {
    move || w.check(|| caller_location(lua))
}

/// A pattern error as the script's error: a stop as it came, the pattern's fault at the line.
fn failed(lua: &Lua, name: &str, e: PatternError) -> mlua::Error {
    match e {
        PatternError::Stopped(halt) => halt.into(),
        e => misuse(lua, format!("string.{name}: {e}")),
    }
}

/// The pattern without its anchor, and whether it had one.
fn unanchored(pat: &[u8]) -> (bool, &[u8]) {
    match pat.strip_prefix(b"^") {
        Some(rest) => (true, rest),
        None => (false, pat),
    }
}

fn capture_value(lua: &Lua, src: &[u8], c: Capture) -> mlua::Result<Value> {
    Ok(match c {
        Capture::Text(r) => Value::String(lua.create_string(&src[r])?),
        Capture::Position(p) => Value::Integer(p as i64),
    })
}

fn capture_values(lua: &Lua, src: &[u8], caps: Vec<Capture>) -> mlua::Result<MultiValue> {
    caps.into_iter()
        .map(|c| capture_value(lua, src, c))
        .collect::<mlua::Result<Vec<_>>>()
        .map(MultiValue::from_vec)
}

fn fail() -> MultiValue {
    MultiValue::from_vec(vec![Value::Nil])
}

/// `string.find` (`plain` given: `Some`) and `string.match` (`None`) (`str_find_aux`).
fn find(
    lua: &Lua,
    w: &Watchdog,
    (s, p): (&LuaString, &LuaString),
    init: Option<i64>,
    plain: Option<bool>,
) -> mlua::Result<MultiValue> {
    let (src, pat) = (s.as_bytes(), p.as_bytes());
    let name = if plain.is_some() { "find" } else { "match" };
    let init = start_offset(init.unwrap_or(1), src.len());
    if init > src.len() {
        return Ok(fail());
    }
    if plain == Some(true) || (plain.is_some() && is_plain(&pat)) {
        let found = plain_find(&src, &pat, init, checker(lua, w))?;
        return Ok(match found {
            Some(at) => MultiValue::from_vec(vec![
                Value::Integer(at as i64 + 1),
                Value::Integer((at + pat.len()) as i64),
            ]),
            None => fail(),
        });
    }
    let (anchor, pat) = unanchored(&pat);
    let mut m = Matcher::new(&src, pat, checker(lua, w));
    let mut at = init;
    loop {
        if let Some(end) = m.match_at(at).map_err(|e| failed(lua, name, e))? {
            return if plain.is_some() {
                let caps = m.captures(None).map_err(|e| failed(lua, name, e))?;
                let mut out = capture_values(lua, &src, caps)?;
                out.push_front(Value::Integer(end as i64));
                out.push_front(Value::Integer(at as i64 + 1));
                Ok(out)
            } else {
                let caps = m
                    .captures(Some(at..end))
                    .map_err(|e| failed(lua, name, e))?;
                capture_values(lua, &src, caps)
            };
        }
        if anchor || at >= src.len() {
            return Ok(fail());
        }
        at += 1;
    }
}

/// Where `needle` first is in `hay` from `from` (`lmemfind`), checking now and then: a plain
/// search is quadratic at worst.
fn plain_find(
    hay: &[u8],
    needle: &[u8],
    from: usize,
    mut check: impl FnMut() -> Result<(), Halt>,
) -> Result<Option<usize>, Halt> {
    let Some((&first, _)) = needle.split_first() else {
        return Ok(Some(from));
    };
    let Some(last_start) = hay.len().checked_sub(needle.len()) else {
        return Ok(None);
    };
    let mut at = from;
    let mut tries = 0u32;
    while at <= last_start {
        match hay[at..=last_start].iter().position(|&c| c == first) {
            None => return Ok(None),
            Some(k) => at += k,
        }
        if hay[at..at + needle.len()] == *needle {
            return Ok(Some(at));
        }
        at += 1;
        tries += 1;
        if tries.is_multiple_of(CHECK_EVERY / 16) {
            check()?;
        }
    }
    Ok(None)
}

/// `string.gmatch`: an iterator over the matches (`gmatch`, `gmatch_aux`).
fn gmatch(
    lua: &Lua,
    w: &Watchdog,
    s: LuaString,
    p: LuaString,
    init: Option<i64>,
) -> mlua::Result<mlua::Function> {
    let len = s.as_bytes().len();
    let start = start_offset(init.unwrap_or(1), len).min(len + 1);
    let next = Cell::new(start);
    let last: Cell<Option<usize>> = Cell::new(None);
    let w = w.clone();
    lua.create_function(move |lua, ()| {
        let (src, pat) = (s.as_bytes(), p.as_bytes());
        let mut m = Matcher::new(&src, &pat, checker(lua, &w));
        let mut at = next.get();
        while at <= src.len() {
            let end = m.match_at(at).map_err(|e| failed(lua, "gmatch", e))?;
            if let Some(end) = end.filter(|&e| Some(e) != last.get()) {
                next.set(end);
                last.set(Some(end));
                let caps = m
                    .captures(Some(at..end))
                    .map_err(|e| failed(lua, "gmatch", e))?;
                return capture_values(lua, &src, caps);
            }
            at += 1;
        }
        Ok(MultiValue::new())
    })
}

/// `string.gsub` (`str_gsub`).
fn gsub(
    lua: &Lua,
    w: &Watchdog,
    (s, p): (&LuaString, &LuaString),
    repl: &Value,
    max: Option<i64>,
    max_bytes: usize,
) -> mlua::Result<(Value, i64)> {
    if !matches!(
        repl,
        Value::Integer(_)
            | Value::Number(_)
            | Value::String(_)
            | Value::Function(_)
            | Value::Table(_)
    ) {
        return Err(misuse(
            lua,
            format!(
                "string.gsub: argument 3 must be a string, a number, a function or a table, got {}",
                repl.type_name()
            ),
        ));
    }
    let (src, pat) = (s.as_bytes(), p.as_bytes());
    let max = max.unwrap_or(src.len() as i64 + 1);
    let (anchor, pat) = unanchored(&pat);
    let mut m = Matcher::new(&src, pat, checker(lua, w));
    let mut out = Output {
        bytes: Vec::new(),
        max: max_bytes,
    };
    let (mut at, mut last, mut n, mut changed) = (0usize, None, 0i64, false);
    while n < max {
        let end = m.match_at(at).map_err(|e| failed(lua, "gsub", e))?;
        if let Some(end) = end.filter(|&e| Some(e) != last) {
            n += 1;
            changed |= replace(lua, &m, &src, at..end, repl, &mut out)?;
            at = end;
            last = Some(end);
        } else if at < src.len() {
            out.add(&src[at..at + 1])?;
            at += 1;
        } else {
            break;
        }
        if anchor {
            break;
        }
    }
    if !changed {
        return Ok((Value::String(s.clone()), n));
    }
    out.add(&src[at..])?;
    Ok((Value::String(lua.create_string(&out.bytes)?), n))
}

/// What `gsub` builds, bounded as Lua's own buffer would be by the memory limit.
struct Output {
    bytes: Vec<u8>,
    max: usize,
}

impl Output {
    fn add(&mut self, piece: &[u8]) -> mlua::Result<()> {
        if self.bytes.len().saturating_add(piece.len()) > self.max {
            return Err(mlua::Error::MemoryError("not enough memory".into()));
        }
        self.bytes.extend_from_slice(piece);
        Ok(())
    }
}

/// Adds the replacement of the match `whole` (`add_value`): true if it changed the text.
fn replace<C: FnMut() -> Result<(), Halt>>(
    lua: &Lua,
    m: &Matcher<'_, C>,
    src: &[u8],
    whole: Range<usize>,
    repl: &Value,
    out: &mut Output,
) -> mlua::Result<bool> {
    let caps = |e| failed(lua, "gsub", e);
    let value = match repl {
        Value::Function(f) => {
            let args = capture_values(lua, src, m.captures(Some(whole.clone())).map_err(caps)?)?;
            f.call::<Value>(args)?
        }
        Value::Table(t) => {
            let key = capture_value(lua, src, m.capture(0, whole.clone()).map_err(caps)?)?;
            t.get::<Value>(key)?
        }
        text => {
            let text = lua
                .coerce_string(text.clone())?
                .unwrap_or(lua.create_string("")?);
            expand(lua, m, src, whole, &text.as_bytes(), out)?;
            return Ok(true);
        }
    };
    if matches!(value, Value::Nil | Value::Boolean(false)) {
        out.add(&src[whole])?;
        return Ok(false);
    }
    let type_name = value.type_name();
    match lua.coerce_string(value)? {
        Some(text) => out.add(&text.as_bytes())?,
        None => {
            return Err(misuse(
                lua,
                format!("string.gsub: invalid replacement value (a {type_name})"),
            ));
        }
    }
    Ok(true)
}

/// A replacement string with its `%0`–`%9` and `%%` (`add_s`).
fn expand<C: FnMut() -> Result<(), Halt>>(
    lua: &Lua,
    m: &Matcher<'_, C>,
    src: &[u8],
    whole: Range<usize>,
    text: &[u8],
    out: &mut Output,
) -> mlua::Result<()> {
    let mut rest = text;
    while let Some(k) = rest.iter().position(|&c| c == b'%') {
        out.add(&rest[..k])?;
        let c = rest.get(k + 1).copied().unwrap_or(0);
        match c {
            b'%' => out.add(b"%")?,
            b'0' => out.add(&src[whole.clone()])?,
            b'1'..=b'9' => {
                let cap = m
                    .capture(usize::from(c - b'1'), whole.clone())
                    .map_err(|e| failed(lua, "gsub", e))?;
                match cap {
                    Capture::Text(r) => out.add(&src[r])?,
                    Capture::Position(p) => out.add(p.to_string().as_bytes())?,
                }
            }
            _ => {
                return Err(misuse(
                    lua,
                    "string.gsub: invalid use of '%' in replacement string",
                ));
            }
        }
        rest = &rest[k + 2..];
    }
    out.add(rest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::task_control::TaskControl;
    use proptest::prelude::*;
    use std::time::Duration;

    /// A state with Lua's own functions as `c` and these as `r`, and `compare(name, ...)`
    /// calling both: each result list as strings, `err` and the message on an error.
    fn both() -> Lua {
        let lua = Lua::new();
        let control = TaskControl::new();
        let r = lua.create_table().unwrap();
        install(
            &lua,
            &r,
            &Watchdog::new(control, Duration::from_secs(60)),
            1 << 20,
        )
        .unwrap();
        lua.globals().set("r", r).unwrap();
        lua.load(
            r##"
            c = {find = string.find, match = string.match, gmatch = string.gmatch, gsub = string.gsub}
            local function pack(ok, ...)
              local t = {ok and "ok" or "err"}
              if not ok then t[2] = tostring((...)) return t end
              for i = 1, select("#", ...) do
                local v = select(i, ...)
                local ty = math.type(v) or type(v)
                t[#t + 1] = ty == "function" and ty or ty .. "=" .. tostring(v)
              end
              return t
            end
            local function all(lib, s, p, init)
              local out = {}
              for a, b, c in lib.gmatch(s, p, init) do
                out[#out + 1] = tostring(a) .. "," .. tostring(b) .. "," .. tostring(c)
                if #out > 100 then break end
              end
              return table.concat(out, ";")
            end
            function compare(name, ...)
              if name == "gmatch" then
                return pack(pcall(all, c, ...)), pack(pcall(all, r, ...))
              end
              return pack(pcall(c[name], ...)), pack(pcall(r[name], ...))
            end
            "##,
        )
        .exec()
        .unwrap();
        lua
    }

    fn same(lua: &Lua, name: &str, args: impl mlua::IntoLuaMulti + Clone + std::fmt::Debug) {
        let compare: mlua::Function = lua.globals().get("compare").unwrap();
        let (c, r): (Vec<String>, Vec<String>) = compare.call((name, args.clone())).unwrap();
        if c[0] == "err" {
            assert_eq!(
                r[0], "err",
                "{name}{args:?}: Lua failed with {c:?}, ours gave {r:?}"
            );
            // Argument errors are worded as the API's are; the pattern's errors are Lua's.
            let argument = c[1].starts_with("bad argument");
            assert!(
                argument || r[1].contains(without_location(&c[1])),
                "{name}{args:?}: Lua says {:?}, ours {:?}",
                c[1],
                r[1]
            );
        } else {
            assert_eq!(c, r, "{name}{args:?}");
        }
    }

    /// A message without its leading `file:line: `.
    fn without_location(msg: &str) -> &str {
        match msg.split_once(": ") {
            Some((at, rest)) if at.ends_with(|c: char| c.is_ascii_digit()) => rest,
            _ => msg,
        }
    }

    const PIECES: &[&str] = &[
        "a", "b", "(", ")", ".", "%a", "%d", "%s", "%W", "%b()", "%f[%a]", "[ab]", "[^a]", "[a-c]",
        "[%d)]", "%1", "%2", "*", "+", "-", "?", "^", "$", "%", "[", "]", "()", "%%", "%.", "1",
    ];

    fn pattern() -> impl Strategy<Value = String> {
        proptest::collection::vec(proptest::sample::select(PIECES), 0..8).prop_map(|v| v.concat())
    }

    fn subject() -> impl Strategy<Value = String> {
        proptest::collection::vec(
            proptest::sample::select(&['a', 'b', '(', ')', '1', ' ', '%', '.'][..]),
            0..7,
        )
        .prop_map(|v| v.into_iter().collect())
    }

    fn init() -> impl Strategy<Value = Option<i64>> {
        proptest::option::of(prop_oneof![-9..10i64, Just(i64::MIN), Just(i64::MAX)])
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(3000))]
        #[test]
        fn find_match_and_gmatch_agree_with_lua_s_own(s in subject(), p in pattern(), i in init(), plain: bool) {
            let lua = both();
            same(&lua, "find", (s.clone(), p.clone(), i, plain));
            same(&lua, "match", (s.clone(), p.clone(), i));
            same(&lua, "gmatch", (s, p, i));
        }

        #[test]
        fn gsub_agrees_with_lua_s_own(
            s in subject(),
            p in pattern(),
            repl in proptest::sample::select(&["x", "%0", "<%1>", "%2%1", "%%", "%", "%x", "", "T", "F", "N", "B", "7"][..]),
            max in proptest::option::of(-1..4i64),
        ) {
            let lua = both();
            let repl: Value = match repl {
                "T" => Value::Table(lua.load("{a = 'A', b = false, ['('] = 1.5, [')'] = {}}").eval().unwrap()),
                "F" => Value::Function(lua.load("function(a, b) if a == 'b' then return nil end return tostring(a) .. tostring(b) end").eval().unwrap()),
                "N" => Value::Integer(42),
                "B" => Value::Boolean(true),
                text => Value::String(lua.create_string(text).unwrap()),
            };
            same(&lua, "gsub", (s, p, repl, max));
        }
    }

    #[test]
    fn numbers_are_taken_as_their_text_and_results_are_the_same_string() {
        let lua = both();
        same(&lua, "find", (12345, 34, None::<i64>, false));
        same(&lua, "gsub", (1.5, "%.", "!", None::<i64>));
        let unchanged: bool = lua
            .load("local s = 'abc' return (r.gsub(s, 'x', 'y')) == s")
            .eval()
            .unwrap();
        assert!(unchanged);
        same(&lua, "find", ("a\0b", "\0", None::<i64>, false));
        same(&lua, "find", ("a\0b", "%z", None::<i64>, false));
        same(&lua, "match", ("é!", "[\u{80}-\u{ff}]+", None::<i64>));
    }

    #[test]
    fn misuse_is_named_at_the_script_s_line() {
        let lua = both();
        let err = lua
            .load("local ok, e = pcall(r.find, 'abc', '[a') return e")
            .set_name("@task.lua")
            .eval::<Value>()
            .map(|e| e.to_string().unwrap_or_default())
            .unwrap();
        assert!(
            err.contains("task.lua:1: string.find: malformed pattern (missing ']')"),
            "{err}"
        );
        let err = lua
            .load("\nlocal ok, e = pcall(r.gsub, 'abc', 'a') return e")
            .set_name("@task.lua")
            .eval::<Value>()
            .map(|e| e.to_string().unwrap_or_default())
            .unwrap();
        assert!(
            err.contains("task.lua:2: string.gsub: argument 3 must be"),
            "{err}"
        );
    }

    #[test]
    fn an_aborted_task_ends_inside_a_backtracking_pattern() {
        let lua = Lua::new();
        let control = TaskControl::new();
        let string: Table = lua.globals().get("string").unwrap();
        install(
            &lua,
            &string,
            &Watchdog::new(control.clone(), Duration::from_secs(60)),
            1 << 20,
        )
        .unwrap();
        let stopper = {
            let control = control.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(50));
                control.abort("e-stop key");
            })
        };
        let err = lua
            .load("local s = ('a'):rep(40) return s:find(('a*'):rep(40) .. 'b')")
            .exec()
            .unwrap_err();
        stopper.join().unwrap();
        assert!(err.to_string().contains("e-stop key"), "{err}");
        // A plain search with a quadratic worst case is checked too.
        let err = lua
            .load("local s = ('a'):rep(1 << 20) return s:find(('a'):rep(1 << 19) .. 'b', 1, true)")
            .exec()
            .unwrap_err();
        assert!(err.to_string().contains("e-stop key"), "{err}");
    }

    #[test]
    fn gsub_output_is_bounded_by_the_memory_limit() {
        let lua = both();
        let err = lua
            .load("return r.gsub(('x'):rep(1000), '.', ('y'):rep(2000))")
            .exec()
            .unwrap_err();
        assert!(err.to_string().contains("not enough memory"), "{err}");
    }
}

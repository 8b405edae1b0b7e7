//! What the station keeps of a script's data on the Rust side, and the errors past it: the
//! Lua VM's memory cap does not cover copies the station makes (dashboard values, labels, check
//! tables, criteria), and a dashboard frame or an attach snapshot is only as small as they are.

use mlua::Lua;

/// Longest dashboard value name and key label (characters).
pub const DASH_NAME_MAX: usize = 64;
/// Longest dashboard value (bytes): a dashboard line shows far less.
pub const DASH_VALUE_MAX: usize = 1024;
/// Most dashboard values at once.
pub const DASH_VALUES_MAX: usize = 64;
/// Most script keys at once.
pub const DASH_KEYS_MAX: usize = 32;
/// Longest text a check's criterion or table cell keeps (bytes).
pub const CHECK_TEXT_MAX: usize = 1024;
/// Most criteria one check run keeps.
pub const CHECK_CRITERIA_MAX: usize = 10_000;
/// All of a run's check tables together (bytes of their text).
pub const CHECK_TABLES_BYTES_MAX: usize = 16 * 1024 * 1024;

/// `text` if it is at most `max` bytes, else an error naming `what`, its size and the limit.
pub fn bounded(lua: &Lua, what: &str, text: String, max: usize) -> mlua::Result<String> {
    if text.len() <= max {
        return Ok(text);
    }
    Err(super::misuse(
        lua,
        format!(
            "{what} is {} bytes; the station keeps at most {max}: shorten it",
            text.len()
        ),
    ))
}

/// An error unless `count` more of `what` stay within `max`.
pub fn room(lua: &Lua, what: &str, count: usize, max: usize) -> mlua::Result<()> {
    if count < max {
        return Ok(());
    }
    Err(super::misuse(
        lua,
        format!("{what}: the station keeps at most {max}; reuse the ones there"),
    ))
}

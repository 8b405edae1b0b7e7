//! `time`: the station clock (virtual in the simulator) and the primitive behind `time.sleep`.

use super::InTask;
use super::{misuse, poisoned};
use crate::runtime::link::{Clock, Handle};
use crate::runtime::station::Wait;
use mlua::{Lua, MultiValue, Value};

pub(super) fn install(lua: &Lua, station: Handle<Clock>) -> mlua::Result<()> {
    let t = lua.create_table()?;
    let st = station.clone();
    t.set(
        "now",
        super::func(lua, move |_, ()| Ok(st.lock().map_err(poisoned)?.now()))?,
    )?;
    let st = station;
    t.set(
        "_sleep",
        super::func(lua, move |lua, seconds: Value| {
            // A number only: Lua would turn "1" into 1, and a string here is a mistake.
            let seconds = match seconds {
                Value::Integer(n) => n as f64,
                Value::Number(x) => x,
                other => {
                    let got = match &other {
                        Value::String(t) => format!("the string {:?}", t.to_string_lossy()),
                        v => format!("a {}", v.type_name()),
                    };
                    return Err(misuse(
                        lua,
                        format!(
                            "time.sleep got {got}: give the seconds as a number, e.g. time.sleep(1)"
                        ),
                    ));
                }
            };
            if !(seconds.is_finite() && seconds >= 0.0) {
                return Err(misuse(
                    lua,
                    format!("time.sleep({seconds}): give seconds ≥ 0"),
                ));
            }
            let mut s = st
                .lock_in_task(lua, "time.sleep")
                .map_err(|e| misuse(lua, e))?;
            let until = s.now() + seconds;
            s.set_wait(Some(Wait::Until(until)));
            Ok(MultiValue::from_vec(vec![Value::Boolean(true)]))
        })?,
    )?;
    lua.globals().set("time", t)
}

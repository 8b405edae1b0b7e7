//! `check`: what an acceptance check (scripts/checks/*.lua) reports: one criterion per line
//! (pass or fail, the measured value, the threshold, what it means) and tables for the report.
//! `armlab check` prints them, writes the report, and sets the exit code.

use super::poisoned;
use crate::runtime::station::{Criterion, Level, ReportTable, Station};
use mlua::{Lua, Table};
use std::sync::{Arc, Mutex};

pub(super) fn install(lua: &Lua, station: Arc<Mutex<Station>>) -> mlua::Result<()> {
    let check = lua.create_table()?;
    let st = station.clone();
    check.set(
        "criterion",
        lua.create_function(
            move |lua,
                  (name, pass, measured, threshold, meaning): (
                String,
                Option<bool>,
                String,
                String,
                Option<String>,
            )| {
                let mut s = st.lock().map_err(poisoned)?;
                let c = Criterion {
                    check: String::new(),
                    name,
                    pass,
                    measured,
                    threshold,
                    meaning: meaning.unwrap_or_default(),
                };
                let line = c.line();
                let level = match c.pass {
                    Some(false) => Level::Warn,
                    _ => Level::Info,
                };
                s.log(level, super::caller_location(lua), line);
                s.checks.push(c);
                Ok(())
            },
        )?,
    )?;
    let st = station;
    check.set(
        "table",
        lua.create_function(
            move |_, (title, header, rows): (String, Vec<String>, Vec<Table>)| {
                let mut s = st.lock().map_err(poisoned)?;
                let rows: Vec<Vec<String>> = rows
                    .iter()
                    .map(|r| {
                        r.sequence_values::<mlua::Value>()
                            .map(|v| {
                                v.map(|v| match v {
                                    mlua::Value::Number(n) => format!("{n:.3}"),
                                    mlua::Value::Integer(i) => i.to_string(),
                                    other => other.to_string().unwrap_or_default(),
                                })
                            })
                            .collect::<mlua::Result<Vec<String>>>()
                    })
                    .collect::<mlua::Result<_>>()?;
                s.report_tables.push(ReportTable {
                    title,
                    header,
                    rows,
                });
                Ok(())
            },
        )?,
    )?;
    lua.globals().set("check", check)
}

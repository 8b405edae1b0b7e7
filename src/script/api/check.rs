//! `check`: what an acceptance check (scripts/checks/*.lua) reports: one criterion per line
//! (pass or fail, the measured value, the threshold, what it means), tables, plotted figures
//! and raw-data CSV files for the report. `armlab check` prints them, writes the report, and
//! sets the exit code.

use super::InTask;
use super::limits::{CHECK_CRITERIA_MAX, CHECK_TABLES_BYTES_MAX, CHECK_TEXT_MAX, bounded, room};
use super::{Misuse, Text, add, add_heavy, is_plain_file_name, misuse, poisoned};
use crate::report::plot;
use crate::runtime::job::JobOutput;
use crate::runtime::link::{Checks, Handle, Held};
use crate::runtime::log_book::Level;
use crate::runtime::report::{Criterion, ReportTable};
use crate::script::failure::{Failure, Kind};
use mlua::{IntoLuaMulti, Lua, MultiValue, Table, Value};
use std::path::{Path, PathBuf};

/// A figure to draw, read from the script's table (then drawn off the runtime thread).
enum Figure {
    Histogram {
        x_label: String,
        values: Vec<f64>,
        bins: usize,
    },
    Scatter {
        y_label: String,
        panels: Vec<(String, Vec<(f64, f64)>)>,
    },
    Matrix {
        rows: Vec<String>,
        cols: Vec<String>,
        counts: Vec<Vec<f64>>,
    },
    Map {
        x: [f64; 2],
        y: [f64; 2],
        step: f64,
        map: Vec<Vec<bool>>,
        marks: Vec<(f64, f64, String)>,
    },
    Field {
        unit: String,
        x: [f64; 2],
        y: [f64; 2],
        step: f64,
        panels: Vec<(String, Vec<Vec<Option<f64>>>)>,
    },
}

/// The grid of a map: finite, increasing ranges and a step that makes at most 10,000 cells a side.
fn grid(x: &[f64; 2], y: &[f64; 2], step: f64) -> Result<(), Misuse> {
    if let Some(v) = [x[0], x[1], y[0], y[1], step]
        .iter()
        .find(|v| !v.is_finite())
    {
        return Err(Misuse(format!(
            "x, y and step hold {v}: give finite numbers"
        )));
    }
    if !(x[0] < x[1] && y[0] < y[1]) {
        return Err(Misuse(format!(
            "x = {x:?}, y = {y:?}: give {{from, to}} with from below to"
        )));
    }
    if !(step > 0.0 && (x[1] - x[0]) / step <= 1e4 && (y[1] - y[0]) / step <= 1e4) {
        return Err(Misuse(format!(
            "step {step} mm: give a step that makes at most 10,000 cells a side"
        )));
    }
    Ok(())
}

impl Figure {
    /// Refuses what the plotting library cannot draw (it may panic on a NaN axis range) or
    /// would draw forever: non-finite numbers, empty or reversed ranges, a map step that gives
    /// more than 10,000 cells a side.
    fn check(&self) -> Result<(), Misuse> {
        fn finite(what: &str, mut xs: impl Iterator<Item = f64>) -> Result<(), Misuse> {
            match xs.find(|x| !x.is_finite()) {
                Some(x) => Err(Misuse(format!("{what} holds {x}: give finite numbers"))),
                None => Ok(()),
            }
        }
        match self {
            Figure::Histogram { values, .. } => finite("values", values.iter().copied()),
            Figure::Scatter { panels, .. } => {
                for (_, pts) in panels {
                    finite("a scatter panel", pts.iter().flat_map(|(x, y)| [*x, *y]))?;
                }
                Ok(())
            }
            Figure::Matrix { counts, .. } => finite("counts", counts.iter().flatten().copied()),
            Figure::Map {
                x, y, step, marks, ..
            } => {
                finite("marks", marks.iter().flat_map(|(a, b, _)| [*a, *b]))?;
                grid(x, y, *step)
            }
            Figure::Field {
                x, y, step, panels, ..
            } => {
                for (_, m) in panels {
                    finite("a field panel", m.iter().flatten().flatten().copied())?;
                }
                let cells: usize = panels
                    .iter()
                    .map(|(_, m)| m.iter().map(Vec::len).sum::<usize>())
                    .sum();
                if cells > 40_000 {
                    return Err(Misuse(format!(
                        "{cells} cells: a field figure draws at most 40,000 (a coarser step)"
                    )));
                }
                if panels.is_empty() || panels.len() > 4 {
                    return Err(Misuse(format!(
                        "{} panels: give 1 to 4 {{label, values}}",
                        panels.len()
                    )));
                }
                grid(x, y, *step)
            }
        }
    }

    fn draw(&self, path: &Path, title: &str) -> Result<(), plot::PlotError> {
        match self {
            Figure::Histogram {
                x_label,
                values,
                bins,
            } => plot::histogram(path, title, x_label, values, *bins),
            Figure::Scatter { y_label, panels } => {
                plot::scatter_panels(path, title, y_label, panels)
            }
            Figure::Matrix { rows, cols, counts } => plot::matrix(path, title, rows, cols, counts),
            Figure::Map {
                x,
                y,
                step,
                map,
                marks,
            } => plot::bool_map(path, title, *x, *y, *step, map, marks),
            Figure::Field {
                unit,
                x,
                y,
                step,
                panels,
            } => plot::value_maps(path, title, unit, *x, *y, *step, panels),
        }
    }
}

fn pair(lua: &Lua, t: &Table, key: &str) -> mlua::Result<[f64; 2]> {
    let v: Vec<f64> = t.get(key)?;
    if v.len() != 2 {
        return Err(misuse(
            lua,
            format!("{key} = {v:?}: give {{from, to}} in mm"),
        ));
    }
    Ok([v[0], v[1]])
}

/// The figure of `kind` described by `spec`.
fn read_figure(lua: &Lua, kind: &str, spec: &Table) -> mlua::Result<Figure> {
    Ok(match kind {
        "histogram" => Figure::Histogram {
            x_label: spec.get::<Option<String>>("x_label")?.unwrap_or_default(),
            values: spec.get("values")?,
            bins: spec.get::<Option<usize>>("bins")?.unwrap_or(30),
        },
        "scatter" => {
            let mut panels = Vec::new();
            for p in spec.get::<Vec<Table>>("panels")? {
                let xs: Vec<f64> = p.get("x")?;
                let ys: Vec<f64> = p.get("y")?;
                if xs.len() != ys.len() {
                    return Err(misuse(
                        lua,
                        format!(
                            "a scatter panel has {} x values and {} y values: give as many of each",
                            xs.len(),
                            ys.len()
                        ),
                    ));
                }
                let label = p.get::<Option<String>>("label")?.unwrap_or_default();
                panels.push((label, xs.into_iter().zip(ys).collect()));
            }
            Figure::Scatter {
                y_label: spec.get::<Option<String>>("y_label")?.unwrap_or_default(),
                panels,
            }
        }
        "matrix" => Figure::Matrix {
            rows: spec.get("rows")?,
            cols: spec.get("cols")?,
            counts: spec.get("counts")?,
        },
        "map" => {
            let mut marks = Vec::new();
            for m in spec.get::<Option<Vec<Table>>>("marks")?.unwrap_or_default() {
                marks.push((
                    m.get("x")?,
                    m.get("y")?,
                    m.get::<Option<String>>("label")?.unwrap_or_default(),
                ));
            }
            Figure::Map {
                x: pair(lua, spec, "x")?,
                y: pair(lua, spec, "y")?,
                step: spec.get("step")?,
                map: spec.get("map")?,
                marks,
            }
        }
        "field" => {
            let mut panels = Vec::new();
            for p in spec.get::<Vec<Table>>("panels")? {
                let label = p.get::<Option<String>>("label")?.unwrap_or_default();
                let mut rows = Vec::new();
                for row in p.get::<Vec<Table>>("values")? {
                    let mut cells = Vec::new();
                    for v in row.sequence_values::<Value>() {
                        cells.push(match v? {
                            Value::Number(n) => Some(n),
                            Value::Integer(i) => Some(i as f64),
                            Value::Boolean(false) => None,
                            other => {
                                return Err(misuse(
                                    lua,
                                    format!(
                                        "a field value is {}: give numbers, or false where nothing was measured",
                                        other.type_name()
                                    ),
                                ));
                            }
                        });
                    }
                    rows.push(cells);
                }
                panels.push((label, rows));
            }
            Figure::Field {
                unit: spec.get::<Option<String>>("unit")?.unwrap_or_default(),
                x: pair(lua, spec, "x")?,
                y: pair(lua, spec, "y")?,
                step: spec.get("step")?,
                panels,
            }
        }
        other => {
            return Err(misuse(
                lua,
                format!("check.figure(\"{other}\"): say histogram, scatter, matrix, map or field"),
            ));
        }
    })
}

/// Where a figure or CSV named `name` goes (the data directory), or a misuse error.
fn report_file(lua: &Lua, s: &Held<'_, Checks>, name: &str, ext: &str) -> mlua::Result<PathBuf> {
    if !(name.ends_with(ext) && is_plain_file_name(name)) {
        return Err(misuse(
            lua,
            format!(
                "\"{name}\": give a plain file name ending in {ext} (it goes to the data directory)"
            ),
        ));
    }
    std::fs::create_dir_all(s.data_dir()).map_err(|e| {
        misuse(
            lua,
            format!(
                "cannot make the data directory {}: {e}",
                s.data_dir().display()
            ),
        )
    })?;
    Ok(s.data_dir().join(name))
}

fn cell(v: Value) -> String {
    match v {
        Value::Number(n) => format!("{n:.3}"),
        Value::Integer(i) => i.to_string(),
        other => other.to_string().unwrap_or_default(),
    }
}

fn rows_of(rows: &[Table]) -> mlua::Result<Vec<Vec<String>>> {
    rows.iter()
        .map(|r| {
            r.sequence_values::<Value>()
                .map(|v| v.map(cell))
                .collect::<mlua::Result<Vec<String>>>()
        })
        .collect()
}

pub(super) fn install(lua: &Lua, station: Handle<Checks>) -> mlua::Result<()> {
    let check = lua.create_table()?;
    add(lua, &check, "criterion", &station, check_criterion)?;
    add_heavy(
        lua,
        ("check", "figure"),
        &station,
        false,
        check_figure,
        check_job_result,
    )?;
    add(lua, &check, "caption", &station, check_caption)?;
    add(lua, &check, "csv", &station, check_csv)?;
    add(lua, &check, "table", &station, check_table)?;
    lua.globals().set("check", check)
}

/// The Lua function `check.criterion`.
fn check_criterion(
    lua: &Lua,
    st: &Handle<Checks>,
    (name, pass, measured, threshold, meaning): (String, Option<bool>, Text, Text, Option<Text>),
) -> mlua::Result<()> {
    let text = |what: &str, t: String| bounded(lua, what, t, CHECK_TEXT_MAX);
    let c = Criterion {
        check: String::new(),
        name: text("check.criterion's name", name)?,
        pass,
        measured: text("check.criterion's measured value", measured.0)?,
        threshold: text("check.criterion's threshold", threshold.0)?,
        meaning: text(
            "check.criterion's meaning",
            meaning.map(|t| t.0).unwrap_or_default(),
        )?,
    };
    let mut s = st.lock().map_err(poisoned)?;
    room(
        lua,
        "check.criterion",
        s.report().criteria().len(),
        CHECK_CRITERIA_MAX,
    )?;
    let line = c.line();
    let level = match c.pass {
        Some(false) => Level::Warn,
        _ => Level::Info,
    };
    s.log(level, super::caller_location(lua), line);
    s.report_mut().add_criterion(c);
    Ok(())
}

/// `check.figure(kind, file, spec)`, started: the figure read and handed to a job to draw.
fn check_figure(
    lua: &Lua,
    st: &Handle<Checks>,
    (kind, file, spec): (String, String, Table),
) -> mlua::Result<MultiValue> {
    let figure = read_figure(lua, &kind, &spec)?;
    figure
        .check()
        .map_err(|e| misuse(lua, format!("check.figure(\"{kind}\"): {e}")))?;
    let title = spec.get::<Option<String>>("title")?.unwrap_or_default();
    let mut s = st
        .lock_in_task(lua, "check.figure")
        .map_err(|e| misuse(lua, e))?;
    let path = report_file(lua, &s, &file, ".png")?;
    // Drawing and encoding take tens of milliseconds: off the runtime thread, waited
    // for, so the watchdog's budget is the script's own.
    let caption = title.clone();
    s.start_job("drawing the figure", move || {
        JobOutput::Figure(figure.draw(&path, &title))
    })
    .map_err(|e| misuse(lua, e))?;
    s.report_mut().name_figure(file, caption);
    true.into_lua_multi(lua)
}

/// `check.figure(kind, file, spec)`, finished: whether the figure was written.
fn check_job_result(lua: &Lua, st: &Handle<Checks>, (): ()) -> mlua::Result<MultiValue> {
    let result = match st.lock().map_err(poisoned)?.take_job("figure") {
        Ok(JobOutput::Figure(r)) => r.map_err(|e| e.to_string()),
        Ok(other) => Err(other.unexpected("a figure").to_string()),
        Err(e) => Err(e.to_string()),
    };
    match result {
        Ok(()) => true.into_lua_multi(lua),
        Err(e) => Failure::new(Kind::File, e)
            .nil_err(lua)?
            .into_lua_multi(lua),
    }
}

/// The Lua function `check.caption`.
fn check_caption(
    lua: &Lua,
    st: &Handle<Checks>,
    (file, caption): (String, Text),
) -> mlua::Result<()> {
    let caption = caption.0;
    let mut s = st.lock().map_err(poisoned)?;
    report_file(lua, &s, &file, ".png")?;
    s.report_mut().name_figure(file, caption);
    Ok(())
}

/// The Lua function `check.csv`.
fn check_csv(
    lua: &Lua,
    st: &Handle<Checks>,
    (file, header, rows): (String, Vec<String>, Vec<Table>),
) -> mlua::Result<MultiValue> {
    let s = st.lock().map_err(poisoned)?;
    let path = report_file(lua, &s, &file, ".csv")?;
    let q = |c: &str| {
        if c.contains([',', '"', '\n']) {
            format!("\"{}\"", c.replace('"', "\"\""))
        } else {
            c.to_string()
        }
    };
    let mut text = header.iter().map(|h| q(h)).collect::<Vec<_>>().join(",");
    text.push('\n');
    for r in rows_of(&rows)? {
        text.push_str(&r.iter().map(|c| q(c)).collect::<Vec<_>>().join(","));
        text.push('\n');
    }
    match crate::fsutil::write_atomic(&path, text.as_bytes()) {
        Ok(()) => true.into_lua_multi(lua),
        Err(e) => {
            let e = Failure::new(Kind::File, format!("writing {}: {e}", path.display()));
            e.nil_err(lua)?.into_lua_multi(lua)
        }
    }
}

/// The Lua function `check.table`.
fn check_table(
    lua: &Lua,
    st: &Handle<Checks>,
    (title, header, rows): (String, Vec<String>, Vec<Table>),
) -> mlua::Result<()> {
    let table = ReportTable {
        title,
        header,
        rows: rows_of(&rows)?,
    };
    let bytes = table.text_bytes();
    let mut s = st.lock().map_err(poisoned)?;
    let kept = s.report().table_bytes();
    if kept + bytes > CHECK_TABLES_BYTES_MAX {
        return Err(super::misuse(
            lua,
            format!(
                "check.table(\"{}\"): {bytes} bytes more than the {kept} kept would pass the {CHECK_TABLES_BYTES_MAX} a run's tables may hold: report fewer rows",
                table.title.chars().take(40).collect::<String>()
            ),
        ));
    }
    s.report_mut().add_table(table);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::hostile::{build, lua, spec};
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        #[test]
        fn a_figure_read_and_checked_can_be_drawn(
            kind in prop_oneof![Just("histogram"), Just("scatter"), Just("matrix"), Just("map"), Just("field"), Just("pie")],
            s in spec(),
        ) {
            let lua = lua();
            let Value::Table(t) = build(&lua, &s).unwrap() else { return Ok(()) };
            let Ok(figure) = read_figure(&lua, kind, &t) else { return Ok(()) };
            if figure.check().is_ok() {
                let dir = tempfile::tempdir().unwrap();
                // Drawing may refuse (no data), but never panics.
                let _ = figure.draw(&dir.path().join("f.png"), "a title");
            }
        }
    }
}

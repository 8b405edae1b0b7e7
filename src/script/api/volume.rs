//! `calib.volume`: the arm's sag fitted from the arm itself — the commanded joints of many
//! poses and where the tool-held fixture's centre was seen — saved to `sag.json` (atomically)
//! and used from then on by `kin.fk{compensated = true}` and `kin.compensate`.

use super::{misuse, numbers, poisoned};
use crate::kin::sag_fit::Observation;
use crate::runtime::job::JobOutput;
use crate::runtime::station::Station;
use crate::script::control::Link;
use mlua::{IntoLuaMulti, Lua, Table, Value};

/// Where the tagged fixture holds its tag by default, in the tool frame (mm).
const FIXTURE_POINT: [f64; 3] = [60.0, 0.0, 0.0];

/// The observations of `calib.volume(list)`: `{ q = {…}, seen = {x, y, z} }` each.
fn observations(lua: &Lua, list: &Table, joints: usize) -> mlua::Result<Vec<Observation>> {
    let mut out = Vec::new();
    for (k, item) in list.sequence_values::<Value>().enumerate() {
        let Value::Table(t) = item? else {
            return Err(misuse(
                lua,
                format!(
                    "pose {}: give a table {{ q = {{…}}, seen = {{x, y, z}} }}",
                    k + 1
                ),
            ));
        };
        let q = numbers(
            &t.get::<Value>("q")?,
            &format!("pose {} q", k + 1),
            Some(joints),
        )
        .map_err(|e| misuse(lua, e))?;
        let seen = numbers(
            &t.get::<Value>("seen")?,
            &format!("pose {} seen", k + 1),
            Some(3),
        )
        .map_err(|e| misuse(lua, e))?;
        if q.len() != joints || seen.len() != 3 {
            return Err(misuse(
                lua,
                format!(
                    "pose {}: {} joint angles and {} coordinates: give {joints} angles (rad) and x, y, z (mm)",
                    k + 1,
                    q.len(),
                    seen.len()
                ),
            ));
        }
        out.push(Observation {
            q,
            seen: [seen[0], seen[1], seen[2]],
        });
    }
    Ok(out)
}

pub(super) fn install(lua: &Lua, station: Link) -> mlua::Result<()> {
    let calib: Table = lua.globals().get("calib")?;
    let st = station.clone();
    calib.set(
        "_volume_start",
        super::func(lua, move |lua, (list, opts): (Table, Option<Table>)| {
            let mut s = st.lock().map_err(poisoned)?;
            let robot = s.model.clone();
            let obs = observations(lua, &list, robot.joints())?;
            let point = match opts.as_ref().map(|o| o.get::<Value>("point")).transpose()? {
                None | Some(Value::Nil) => FIXTURE_POINT,
                Some(v) => {
                    let p = numbers(&v, "point", Some(3)).map_err(|e| misuse(lua, e))?;
                    if p.len() != 3 {
                        return Err(misuse(lua, "point: give {x, y, z} in the tool frame (mm)"));
                    }
                    [p[0], p[1], p[2]]
                }
            };
            // Hundreds of FK evaluations per pose and a fit per left-out pose: a job.
            s.start_job("the sag fit", move || {
                JobOutput::SagFit(crate::kin::sag_fit::fit(&robot, &obs, point))
            })
            .map_err(|e| misuse(lua, e))?;
            true.into_lua_multi(lua)
        })?,
    )?;
    let st = station;
    calib.set(
        "_volume_result",
        super::func(lua, move |lua, save: Option<bool>| {
            let mut s = st.lock().map_err(poisoned)?;
            let fit = match s.take_job("sag fit") {
                Ok(JobOutput::SagFit(Ok(f))) => f,
                Ok(JobOutput::SagFit(Err(e))) | Err(e) => {
                    return (Value::Nil, e).into_lua_multi(lua);
                }
                Ok(other) => {
                    return (Value::Nil, other.unexpected("a sag fit")).into_lua_multi(lua);
                }
            };
            let t = lua.create_table()?;
            t.set("poses", fit.poses)?;
            t.set("before_rms_mm", fit.before_rms_mm)?;
            t.set("before_max_mm", fit.before_max_mm)?;
            t.set("rms_mm", fit.rms_mm)?;
            t.set("max_mm", fit.max_mm)?;
            t.set("leave_out_rms_mm", fit.leave_out_rms_mm)?;
            t.set(
                "residuals_mm",
                lua.create_sequence_from(fit.residuals_mm.clone())?,
            )?;
            t.set(
                "offsets",
                lua.create_sequence_from(fit.model.offsets.clone())?,
            )?;
            t.set(
                "compliance",
                lua.create_sequence_from(fit.model.compliance.clone())?,
            )?;
            *s.aim.lock().unwrap_or_else(|p| p.into_inner()) = Some(fit.model.clone());
            if save.unwrap_or(true) {
                let path = Station::sag_path(&s.data_dir);
                if let Err(e) = Station::save_sag(&fit, &path) {
                    t.set("save_error", e)?;
                }
            }
            (Value::Table(t), Value::Nil).into_lua_multi(lua)
        })?,
    )?;
    Ok(())
}

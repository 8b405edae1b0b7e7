//! Which fitted sag model (`sag.json`) a run of `run`, `event`, `check` or `demo` aims the arm
//! with, and, when the simulated arm sags and the station has none yet, the volume calibration
//! that makes one, run once before (as a student calibrates a station before the competition):
//! on the dashboard when the command shows one, else as printed lines.

use crate::kin::RobotModel;
use crate::runtime::TaskStatus;
use crate::runtime::builder::{BuildError, StationBuilder};
use std::path::{Path, PathBuf};

/// The `sag.json` a command keeping its files in `own` (its `--data`, or the station's
/// `data/<command>/`) aims with: `--sag` if given; else `own/sag.json` if it is there; else,
/// without `--data`, the station's `data/sag.json` (the one `calibrate_volume.lua` writes by
/// default), which is also where a first calibration goes; with `--data`, `own/sag.json`.
fn sag_file(
    given: &Option<PathBuf>,
    data: &Option<PathBuf>,
    own: &Path,
    model: &RobotModel,
) -> PathBuf {
    if let Some(p) = given {
        return p.clone();
    }
    let mine = own.join("sag.json");
    if mine.is_file() || data.is_some() {
        return mine;
    }
    super::robot_data_dir(&None, None, model).join("sag.json")
}

/// How a command runs the volume calibration it needs first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Shown {
    /// Its lines printed (headless commands).
    Printed,
    /// On the dashboard, like any task, closing by itself when it is done.
    Dashboard,
}

/// The `sag.json` a command aims with ([`sag_file`]), made first by [`calibrate_if_needed`]
/// where the simulator sags and there is none: what `run`, `event`, `check` and `demo` call.
pub(crate) fn sag_for(
    given: &Option<PathBuf>,
    data: &Option<PathBuf>,
    own: &Path,
    robot: &str,
    sim: bool,
    shown: Shown,
) -> anyhow::Result<PathBuf> {
    let model = crate::kin::load::load_robot(robot)?;
    let path = sag_file(given, data, own, &model);
    calibrate_if_needed(&path, given.is_some(), robot, &model, sim, shown)?;
    Ok(path)
}

/// Whether the simulated `model` sags in its station's workcell (`[sim] arm_sag` and the
/// robot config's `[sag]`).
fn simulated_arm_sags(model: &RobotModel) -> anyhow::Result<bool> {
    let w = crate::config::workcell::load_workcell(model.workcell_name())?;
    Ok(w.sag && model.sag().is_some())
}

/// Before a simulated run on an arm that sags: if `path` is missing, runs
/// `scripts/tasks/calibrate_volume.lua` (headless, `--speed max`, its data folder `path`'s) so
/// the run is aimed as a calibrated station's is. A `--sag` file that was named but is missing
/// is an error. Prints what it did.
fn calibrate_if_needed(
    path: &Path,
    named: bool,
    robot: &str,
    model: &RobotModel,
    sim: bool,
    shown: Shown,
) -> anyhow::Result<()> {
    if path.is_file() {
        return Ok(());
    }
    if named {
        anyhow::bail!(
            "--sag {}: no such file (give a sag.json written by scripts/tasks/calibrate_volume.lua, or leave --sag out)",
            path.display()
        );
    }
    if !sim || !simulated_arm_sags(model)? {
        return Ok(());
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or_else(|| Path::new("."));
    let script = crate::config::root::root()
        .scripts()
        .join("tasks/calibrate_volume.lua");
    println!(
        "== the simulated arm sags and this station has no sag model yet ({}): calibrating the working volume first ({}, once)",
        path.display(),
        script.display()
    );
    let built = StationBuilder::new(&script, robot)?
        .data_dir(dir)
        .camera_fps(0.0)
        .stop_on_signals();
    let mut rt = match built.build() {
        Ok(rt) => rt,
        Err(BuildError::Script { .. }) => anyhow::bail!("{}: does not load", script.display()),
        Err(e) => return Err(e.into()),
    };
    if shown == Shown::Dashboard
        && let Ok(mut st) = rt.station().lock()
    {
        st.log(
            crate::runtime::log_book::Level::Info,
            "armlab",
            format!("the simulated arm sags and this station has no sag model yet ({}): calibrating the working volume first, once; your task starts when it is done (q stops it)", path.display()),
        );
    }
    rt.start();
    let mut failure = None;
    let status = match shown {
        Shown::Dashboard => {
            let status = crate::tui::terminal::run_local_until_done(&mut rt)?;
            failure = rt.last_error().map(str::to_string);
            status
        }
        Shown::Printed => rt.run_until_done(3600.0, |rt| {
            for l in rt.take_new_lines() {
                let level = l.level;
                if level == crate::runtime::log_book::Level::Error {
                    failure = Some(l.text.clone());
                }
                // The script's own lines (`…/calibrate_volume.lua:75`, absolute from a station
                // folder), not the runtime's.
                if l.source.contains(".lua:") && level >= crate::runtime::log_book::Level::Info {
                    println!("  {}", l.text);
                }
            }
        }),
    };
    super::ending::stop_here(&rt.shut_down("the volume calibration ended"))?;
    if status != TaskStatus::Finished || !path.is_file() {
        anyhow::bail!(
            "the volume calibration did not finish ({status:?}{}): run `armlab run scripts/tasks/calibrate_volume.lua` and read its log",
            failure.map(|f| format!(": {f}")).unwrap_or_default()
        );
    }
    Ok(())
}

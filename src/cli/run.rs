//! `armlab run`: a task script on the simulated arm, with the dashboard or headless, and the
//! attach socket for other terminals.

use crate::runtime::builder::{ArmChoice, BuildError, Pieces, StationBuilder};
use crate::runtime::log_book::LogLine;
use crate::runtime::{Pace, Runtime, TaskStatus};
use crate::tui::attach::AttachServer;
use anyhow::bail;
use clap::Args;
use std::path::PathBuf;
use std::time::Duration;

/// `armlab run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// The task script (Lua).
    pub script: PathBuf,
    /// Use the simulator (the default backend).
    #[arg(long)]
    pub sim: bool,
    /// A real arm: lite6://192.168.1.194, or rx200:///dev/ttyUSB0 (with --robot rx200).
    #[arg(long)]
    pub arm: Option<String>,
    /// Robot: a name under config/arm/ or a path to a TOML file.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// Print log lines instead of the dashboard and exit with the task's status.
    #[arg(long)]
    pub headless: bool,
    /// Station time per real second: a number (1 = real time) or `max` (simulator only).
    #[arg(long, default_value = "1", value_parser = parse_pace)]
    pub speed: Pace,
    /// After a good reload, start the new version by itself.
    #[arg(long)]
    pub auto_run: bool,
    /// Seed for the simulator (also `ctx.args.seed`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where `data.load` / `data.save` keep files (default: the station's data/; see `armlab where`).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Task arguments, `key=value`, available as `ctx.args.key`.
    #[arg(long = "arg", value_name = "KEY=VALUE")]
    pub args: Vec<String>,
    /// Longest a script may run without yielding (ms).
    #[arg(long, default_value_t = 100)]
    pub watchdog_ms: u64,
    /// Stop the task after this much station time (s).
    #[arg(long, default_value_t = 3600.0)]
    pub timeout: f64,
    /// Named pose the simulated arm starts in.
    #[arg(long, default_value = "home")]
    pub start: String,
    /// Camera: `sim` (the default with the simulated arm), `none`, `replay:DIR` (a folder from
    /// `armlab record`), `realsense` or `realsense:FILE.bag` (a librealsense recording, played
    /// frame by frame at `--speed max`, in real time otherwise; both built with
    /// `--features realsense`).
    #[arg(long)]
    pub camera: Option<String>,
    /// Simulator pieces: the workcell's `[[blocks]]` (default), a scene under config/scenes/
    /// (or a path), or `random` (6–12 blocks from --seed).
    #[arg(long)]
    pub scene: Option<String>,
    /// Camera intrinsics: `factory` (the camera's own) or `saved` (DATA/intrinsics.json from
    /// scripts/tasks/calibrate_intrinsics.lua).
    #[arg(long, default_value = "factory", value_parser = ["factory", "saved"])]
    pub intrinsics: String,
    /// On the real clock, the most frames a second the camera takes by itself (the simulated
    /// camera and a RealSense stream; 0 = only when a script asks). `--speed max` always
    /// takes one frame per request.
    #[arg(long, default_value_t = 30.0, value_parser = parse_fps)]
    pub camera_fps: f64,
    /// The fitted sag model to aim the arm with (default: DATA/sag.json, written by
    /// scripts/tasks/calibrate_volume.lua).
    #[arg(long)]
    pub sag: Option<PathBuf>,
    /// Record the run into a session folder (default: DATA/sessions/<time>-<script>/): the
    /// arm at every tick, commands, events, the log, frames, the scripts and a manifest, for
    /// `armlab replay` and `armlab plot`.
    #[arg(long, value_name = "DIR", num_args = 0..=1, default_missing_value = super::session::NEW_SESSION)]
    pub record: Option<PathBuf>,
    /// Camera frames a second a recording keeps (station time; 0: none). On the virtual clock
    /// (`--speed max`) only the frames the script takes exist, at most this many.
    #[arg(long, default_value_t = crate::session::DEFAULT_RECORD_FPS, value_parser = super::session::parse_record_fps)]
    pub record_fps: f64,
    #[command(flatten)]
    pub foxglove: super::session::FoxgloveArg,
    #[command(flatten)]
    pub record_format: super::session::RecordFormatArg,
    /// A collision in the simulator (the gripper or a held piece running into a piece or the
    /// board) is what this task means to do: the run is not failed for it.
    #[arg(long)]
    pub allow_collisions: bool,
}

/// `--camera-fps`: 0 to 240.
fn parse_fps(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=240.0).contains(&v) => Ok(v),
        _ => Err(format!(
            "{s:?}: frames a second from 0 (only when a script asks) to 240"
        )),
    }
}

fn parse_pace(s: &str) -> Result<Pace, String> {
    s.parse()
}

fn print_line(l: &LogLine) {
    let line = format!("{:9.3} {} {}: {}", l.t, l.level.label(), l.source, l.text);
    if l.level == crate::runtime::log_book::Level::Error {
        eprintln!("{line}");
    } else {
        println!("{line}");
    }
}

/// Runs the task; returns the exit code (0 success, 1 failure, 3 stopped).
pub fn run(a: RunArgs) -> anyhow::Result<i32> {
    calibrate_volume_first(&a)?;
    let mut rt = match station(&a)? {
        Ok(rt) => rt,
        Err(code) => return Ok(code),
    };
    // Other terminals attach through the data directory's socket, in both modes.
    let server = match AttachServer::start_with_estop(
        &super::data_dir(&a.data, None),
        rt.sender(),
        Some(rt.estop_line()),
    ) {
        Ok(s) => Some(s),
        Err(e) if e.kind() == std::io::ErrorKind::AddrInUse => bail!("{e}"),
        Err(e) => {
            eprintln!("armlab: attach is off: {e}");
            None
        }
    };
    if let Some(dir) = &a.record {
        let dir = record_dir(dir, &a.data, &a.script);
        super::session::start(&mut rt, &dir, a.record_fps, &a.record_format, &a.script)?;
    }
    super::session::serve_foxglove(&mut rt, &a.foxglove)?;
    rt.start();
    if !a.headless {
        let shown = crate::tui::terminal::run_local(&mut rt, server.as_ref());
        // The arm is stopped and the session closed on every path, a terminal gone included.
        let ending = rt.shut_down("quit");
        if let Some(dir) = &ending.session {
            eprintln!("armlab: session recorded in {}", dir.display());
        }
        let code = outcome(&ending.status, report_checks(&rt));
        let code =
            super::ending::say_ending(&ending, judge_collisions(&rt, code, a.allow_collisions));
        return match shown {
            Err(e) if ending.signal.is_none() => Err(e.into()),
            _ => Ok(code),
        };
    }
    let mut last_publish = std::time::Instant::now() - Duration::from_secs(1);
    let status = rt.run_until_done(a.timeout, |rt| {
        let lines = rt.take_new_lines();
        for l in &lines {
            print_line(l);
        }
        if let Some(s) = &server
            && last_publish.elapsed() >= Duration::from_millis(33)
        {
            s.publish(&rt.snapshot());
            last_publish = std::time::Instant::now();
        }
    });
    let failed_criteria = report_checks(&rt);
    let ending = rt.shut_down("the run ended");
    for l in rt.take_new_lines() {
        print_line(&l);
    }
    if let Some(dir) = &ending.session {
        println!("session recorded in {}", dir.display());
    }
    let code = judge_collisions(&rt, outcome(&status, failed_criteria), a.allow_collisions);
    Ok(super::ending::say_ending(&ending, code))
}

/// On the simulated arm that sags, with its simulated camera and no sag model yet (no `--sag`,
/// none in the data folder), the volume calibration runs first, as `demo`, `check` and `event`
/// do, so the task is aimed as a calibrated station's is. Not before a calibration script
/// (`calibrate*.lua`: the lens and the camera's pose come before the volume, as in the lab).
fn calibrate_volume_first(a: &RunArgs) -> anyhow::Result<()> {
    let sim = a.arm.is_none() || a.sim;
    let sim_camera = a.camera.as_deref().is_none_or(|c| c == "sim");
    let is_it = a
        .script
        .file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with("calibrate"));
    if !sim || !sim_camera || is_it {
        return Ok(());
    }
    let model = crate::kin::load::load_robot(&a.robot)?;
    let own = super::robot_data_dir(&a.data, None, &model);
    let shown = if a.headless {
        super::aim::Shown::Printed
    } else {
        super::aim::Shown::Dashboard
    };
    super::aim::sag_for(&a.sag, &a.data, &own, &a.robot, true, shown)?;
    Ok(())
}

/// A run that ended well (`code` 0) on a simulator that counted collisions is failed (1), and
/// says so, unless they were allowed.
fn judge_collisions(rt: &Runtime, code: i32, allowed: bool) -> i32 {
    let n = rt
        .world()
        .and_then(|w| w.lock().ok().map(|w| w.all_collisions()))
        .unwrap_or(0);
    if n == 0 || code != 0 {
        return code;
    }
    if allowed {
        eprintln!(
            "armlab: the simulator counted {n} collision{} (allowed)",
            plural(n)
        );
        return code;
    }
    eprintln!(
        "armlab: the task finished, but the simulator counted {n} collision{} (the gripper or a held piece ran into a piece or the board; the log says where): exit 1. Pass --allow-collisions if the task means them.",
        plural(n)
    );
    1
}

fn plural(n: u32) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// The exit code of a run whose task ended as `status` with `failed_criteria` check criteria
/// failed: 0 finished, 1 failed (or a criterion failed), 3 stopped before its end (a quit from
/// the dashboard half way, the space bar, a timeout). A dashboard quit with no task run since
/// the script loaded is 0.
fn outcome(status: &TaskStatus, failed_criteria: usize) -> i32 {
    match status {
        TaskStatus::Finished if failed_criteria > 0 => 1,
        TaskStatus::Finished | TaskStatus::Loaded => 0,
        TaskStatus::Failed(_) => 1,
        _ => 3,
    }
}

/// The folder `--record` named (none: a new one under the data folder's sessions/).
pub(super) fn record_dir(
    given: &std::path::Path,
    data: &Option<PathBuf>,
    script: &std::path::Path,
) -> PathBuf {
    // Under the data folder, `--data` included (data_dir's sub-folder is for the default).
    super::session::session_dir(given, &super::data_dir(data, None).join("sessions"), script)
}

/// After a headless run of a script that used `check`: its tables, as text, and the count of
/// criteria that failed (which make the exit code 1, as `armlab check` does).
fn report_checks(rt: &Runtime) -> usize {
    let report = rt.report();
    for t in report.tables() {
        println!("\n{}", t.title);
        let mut widths: Vec<usize> = t.header.iter().map(|h| h.chars().count()).collect();
        for row in &t.rows {
            for (i, cell) in row.iter().enumerate() {
                if i >= widths.len() {
                    widths.push(0);
                }
                widths[i] = widths[i].max(cell.chars().count());
            }
        }
        let line = |cells: &[String]| {
            cells
                .iter()
                .enumerate()
                .map(|(i, c)| format!("{c:<w$}", w = widths.get(i).copied().unwrap_or(0)))
                .collect::<Vec<_>>()
                .join("  ")
        };
        println!("  {}", line(&t.header));
        for row in &t.rows {
            println!("  {}", line(row));
        }
    }
    let (passed, failed, skipped) = report.tally();
    if !report.criteria().is_empty() {
        println!("\n{passed} passed, {failed} failed, {skipped} not applicable here");
    }
    failed
}

/// The station a run asks for (arm, world, camera, script loaded, not started); `Err(code)`
/// when the script does not load (the reason is printed).
pub(super) fn station(a: &RunArgs) -> anyhow::Result<Result<Runtime, i32>> {
    build(builder(a)?)
}

/// `armlab run`'s flags as the station's choices.
fn builder(a: &RunArgs) -> anyhow::Result<StationBuilder> {
    let b = StationBuilder::new(&a.script, &a.robot)?;
    let data = super::robot_data_dir(&a.data, None, b.model());
    let mut b = b
        .arm(ArmChoice::from_flags(a.sim, a.arm.as_deref()))
        .start(&a.start)
        .pieces(Pieces::from_flag(a.scene.as_deref()))
        .pace(a.speed)
        .camera_fps(a.camera_fps)
        .auto_run(a.auto_run)
        .seed(a.seed)
        .data_dir(data)
        .sag_file(a.sag.clone())
        .watchdog(Duration::from_millis(a.watchdog_ms))
        .args_written(&a.args)?
        .saved_intrinsics(a.intrinsics == "saved")
        .stop_on_signals();
    if let Some(c) = &a.camera {
        b = b.camera(c.parse()?);
    }
    Ok(b)
}

/// Builds a command's station; a script that does not load is said and gives exit code 1.
pub(super) fn build(b: StationBuilder) -> anyhow::Result<Result<Runtime, i32>> {
    match b.build() {
        Ok(rt) => Ok(Ok(rt)),
        Err(e @ BuildError::Script { .. }) => {
            eprintln!("armlab: {e}");
            Ok(Err(1))
        }
        Err(e) => Err(e.into()),
    }
}

//! `armlab run`: a task script on the simulated arm, with the dashboard or headless, and the
//! attach socket for other terminals.

use crate::arm::sim::SimArm;
use crate::kin::load::load_robot;
use crate::kin::{Joints, RobotModel};
use crate::runtime::log_book::LogLine;
use crate::runtime::{Pace, Runtime, RuntimeOptions, TaskStatus};
use crate::tui::attach::AttachServer;
use anyhow::{Context, bail};
use clap::Args;
use std::path::PathBuf;
use std::sync::Arc;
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

/// The simulator's pieces for this run.
fn build_world(
    a: &RunArgs,
    w: &crate::config::workcell::Workcell,
    model: &RobotModel,
) -> anyhow::Result<crate::sim::world::World> {
    let gripper = *model.gripper().ok_or_else(|| {
        anyhow::anyhow!(
            "the simulator needs the gripper's geometry: add a [gripper] table to config/arm/{}.toml (see lite6.toml)",
            model.name()
        )
    })?;
    Ok(scene_world(a.scene.as_deref(), a.seed, w)?.with_gripper(gripper))
}

/// The pieces `--scene` names: the workcell's `[[blocks]]` (none given), a scene under
/// config/scenes/ (or a path), or `random` (6–12 blocks from `seed`).
pub(super) fn scene_world(
    scene: Option<&str>,
    seed: u64,
    w: &crate::config::workcell::Workcell,
) -> anyhow::Result<crate::sim::world::World> {
    use crate::sim::world::World;
    let mut world = match scene {
        None => World::from_placements(&w.blocks, w.cubes).map_err(anyhow::Error::msg)?,
        Some("random") => {
            let spec = crate::sim::scenes::SceneSpec {
                keep_out: w.tags.iter().map(|t| t.centre).collect(),
                ..crate::sim::scenes::SceneSpec::of(&w.cubes)
            };
            let mut world = World::new(w.cubes);
            for p in crate::sim::scenes::generate(&spec, seed).map_err(anyhow::Error::msg)? {
                world.spawn(p).map_err(anyhow::Error::msg)?;
            }
            world
        }
        Some(name) => {
            let blocks = crate::config::workcell::load_scene(name, &w.cubes)?;
            World::from_placements(&blocks, w.cubes).map_err(anyhow::Error::msg)?
        }
    };
    world.density_kg_m3 = w.density_kg_m3;
    Ok(world)
}

/// The camera `--camera` names: by default the simulator's with the simulated arm, none with a
/// real one.
fn camera_choice(a: &RunArgs) -> &str {
    a.camera.as_deref().unwrap_or(if a.arm.is_none() || a.sim {
        "sim"
    } else {
        "none"
    })
}

/// The camera the run asked for, or none.
fn open_camera(
    a: &RunArgs,
    w: &crate::config::workcell::Workcell,
    world: Option<&Arc<std::sync::Mutex<crate::sim::world::World>>>,
) -> anyhow::Result<Option<Box<dyn crate::camera::Camera>>> {
    let choice = camera_choice(a);
    Ok(match choice {
        "none" => None,
        "sim" => {
            let scene = crate::sim::render::Scene::from_workcell(w).map_err(anyhow::Error::msg)?;
            let noise = crate::sim::noise::NoiseModel {
                seed: a.seed,
                ..w.noise
            };
            let cam = crate::camera::sim::SimCamera::new(
                scene,
                w.intrinsics,
                w.camera,
                w.depth_scale,
                noise,
                2,
            );
            Some(Box::new(match world {
                Some(world) => cam.with_world(world.clone()),
                None => cam,
            }))
        }
        "realsense" => Some(realsense_camera(None, a.speed)?),
        other => match (
            other.strip_prefix("replay:"),
            other.strip_prefix("realsense:"),
        ) {
            (Some(dir), _) => Some(Box::new(crate::camera::replay::ReplayCamera::open(
                std::path::Path::new(dir),
            )?)),
            (None, Some(file)) => {
                Some(realsense_camera(Some(std::path::Path::new(file)), a.speed)?)
            }
            (None, None) => bail!(
                "--camera {other}: say sim, none, replay:DIR, realsense or realsense:FILE.bag"
            ),
        },
    })
}

/// A RealSense: the connected one, or a librealsense recording (`.bag`) played frame by frame
/// on the virtual clock and in real time (times the speed) otherwise.
pub(super) fn realsense_camera(
    file: Option<&std::path::Path>,
    pace: Pace,
) -> anyhow::Result<Box<dyn crate::camera::Camera>> {
    // librealsense would wait on a FIFO and read a device for ever (a missing file or a
    // folder it says itself).
    if let Some(f) = file
        && let Ok(meta) = std::fs::metadata(f)
        && !meta.is_file()
        && !meta.is_dir()
    {
        bail!(
            "--camera realsense:{}: not a regular file (a FIFO or a device): give a .bag file",
            f.display()
        );
    }
    #[cfg(feature = "realsense")]
    {
        use crate::camera::realsense::{FilePace, RealSenseCamera};
        Ok(Box::new(match file {
            None => RealSenseCamera::open()?,
            Some(f) => RealSenseCamera::open_file(
                f,
                match pace {
                    Pace::Max => FilePace::AsAsked,
                    Pace::Real(s) => FilePace::RealTime(s),
                },
            )?,
        }))
    }
    #[cfg(not(feature = "realsense"))]
    {
        let _ = pace;
        bail!(
            "--camera {}: this armlab was built without the realsense feature (run scripts/setup-realsense.sh, then cargo build --features realsense)",
            match file {
                Some(f) => format!("realsense:{}", f.display()),
                None => "realsense".into(),
            }
        )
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
        super::session::start(&mut rt, &dir, a.record_fps, &a.script)?;
    }
    rt.start();
    if !a.headless {
        let shown = crate::tui::terminal::run_local(&mut rt, server.as_ref());
        // The arm is stopped and the session closed on every path, a terminal gone included.
        let ending = rt.shut_down("quit");
        if let Some(dir) = &ending.session {
            eprintln!("armlab: session recorded in {}", dir.display());
        }
        let code = say_ending(
            &ending,
            matches!(ending.status, TaskStatus::Failed(_)) as i32,
        );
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
    Ok(say_ending(
        &ending,
        match status {
            TaskStatus::Finished if failed_criteria > 0 => 1,
            TaskStatus::Finished => 0,
            TaskStatus::Failed(_) => 1,
            _ => 3,
        },
    ))
}

/// A signal or a stop not confirmed ends the whole command (the rest of a check series or an
/// event's scoring would only keep the person waiting): the line is said and the error carries
/// the exit code.
pub(super) fn stop_here(ending: &crate::runtime::shutdown::Ending) -> anyhow::Result<()> {
    if ending.signal.is_some() || ending.stop.is_not_confirmed() {
        return Err(super::EndedBy(say_ending(ending, 3)).into());
    }
    Ok(())
}

/// Prints how the run ended when there is something to say of the arm (a signal, a stop and
/// whether the controller confirmed it) and gives the exit code: 4 for a stop not confirmed,
/// 128 + the signal, else `otherwise`.
pub(super) fn say_ending(ending: &crate::runtime::shutdown::Ending, otherwise: i32) -> i32 {
    if let Some(line) = ending.line() {
        eprintln!("armlab: {line}");
    }
    if let Some(e) = &ending.session_error {
        eprintln!("armlab: the session is not whole: {e}");
    }
    ending.exit_code(otherwise)
}

/// The stamp a run on these settings carries: the code, the robot's and workcell's configs,
/// the calibration in `data_dir` (and `--sag`), the seed, speed and backends.
fn run_stamp(
    a: &RunArgs,
    model: &RobotModel,
    data_dir: &std::path::Path,
    arm: String,
) -> crate::provenance::Stamp {
    let mut camera = camera_choice(a).to_string();
    // A recording is named by its contents too: two takes saved under one name differ.
    if let Some(bag) = camera.strip_prefix("realsense:")
        && let Some(h) = crate::provenance::hash_files(&[std::path::PathBuf::from(bag)])
    {
        camera = format!("{camera} (sha256 {})", h.sha256);
    }
    crate::provenance::Stamp {
        calibration: crate::provenance::calibration_hashes(data_dir, a.sag.as_deref()),
        seed: a.seed,
        speed: match a.speed {
            Pace::Max => "max".into(),
            Pace::Real(v) => format!("{v}"),
        },
        arm,
        camera,
        ..crate::provenance::Stamp::for_robot(&a.robot, model.name(), model.workcell_name())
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
    let Ok(s) = rt.station().lock() else {
        return 0;
    };
    for t in s.report().tables() {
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
    let (passed, failed, skipped) = s.report().tally();
    if !s.report().criteria().is_empty() {
        println!("\n{passed} passed, {failed} failed, {skipped} not applicable here");
    }
    failed
}

/// Connects to the real arm at `url` (`lite6://…` or `rx200://…`) for `model`.
pub(super) fn open_arm(
    url: &str,
    model: &Arc<crate::kin::RobotModel>,
) -> anyhow::Result<Box<dyn crate::arm::Arm>> {
    if url.starts_with("rx200://") {
        if model.servos().is_none() {
            bail!(
                "--arm {url} drives a Dynamixel arm; {} has no [servos] table: add --robot rx200",
                model.name()
            );
        }
        let addr: crate::arm::rx200::Rx200Address = url.parse().map_err(anyhow::Error::msg)?;
        let arm = crate::arm::rx200::Rx200Arm::connect(addr, model.clone())?;
        eprintln!("armlab: connected to {url} ({})", arm.servos_found());
        return Ok(Box::new(arm));
    }
    if url.starts_with("lite6://") && model.servos().is_some() {
        bail!(
            "--arm {url} is a Lite 6; --robot {} is a Dynamixel arm: use --robot lite6",
            model.name()
        );
    }
    let addr: crate::arm::lite6::Lite6Address = url
        .parse()
        .map_err(|e: String| anyhow::anyhow!("{e}; or rx200:///dev/ttyUSB0 for an RX200"))?;
    let arm = crate::arm::lite6::Lite6Arm::connect(addr, model.clone())?;
    eprintln!("armlab: connected to {} ({})", url, arm.version());
    Ok(Box::new(arm))
}

/// The station a run asks for (arm, world, camera, script loaded, not started); `Err(code)`
/// when the script does not load (the reason is printed).
pub(super) fn station(a: &RunArgs) -> anyhow::Result<Result<Runtime, i32>> {
    let model = Arc::new(load_robot(&a.robot)?);
    let start = model.pose(&a.start).with_context(|| {
        format!(
            "--start {}: {} has no such pose (it has: {})",
            a.start,
            model.name(),
            model.poses().keys().cloned().collect::<Vec<_>>().join(", ")
        )
    })?;
    let arm: Box<dyn crate::arm::Arm> = match &a.arm {
        Some(url) if !a.sim => {
            if a.speed != Pace::Real(1.0) {
                bail!("--speed applies to the simulator; a real arm runs in real time");
            }
            open_arm(url, &model)?
        }
        _ => Box::new(SimArm::new(model.clone(), Joints::from_slice(&start)?)),
    };
    // The workcell first (the robot's station's): the script's `config.workcell` reads it.
    let w = crate::config::workcell::load_workcell(model.workcell_name())?;
    let mut opts = RuntimeOptions::new(&a.script);
    opts.workcell = Some(Arc::new(w.clone()));
    opts.pace = a.speed;
    opts.camera_fps = a.camera_fps;
    opts.auto_run = a.auto_run;
    opts.seed = a.seed;
    opts.data_dir = super::robot_data_dir(&a.data, None, &model);
    opts.sag_file = a.sag.clone();
    opts.provenance = Some(run_stamp(a, &model, &opts.data_dir, arm.describe()));
    opts.host.watchdog = Duration::from_millis(a.watchdog_ms);
    for kv in &a.args {
        let Some((k, v)) = kv.split_once('=') else {
            bail!("--arg {kv:?}: write key=value");
        };
        opts.args.insert(k.to_string(), v.to_string());
    }
    let mut rt = match Runtime::new(opts, arm, model.clone()) {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("armlab: {}: {}", a.script.display(), e.message);
            return Ok(Err(1));
        }
    };
    // From here a signal stops the arm first (it no longer ends the process where it stands).
    crate::runtime::signals::install(rt.estop_line()).map_err(anyhow::Error::msg)?;
    // The camera (the simulator's by default): the workcell says where the board and tags are.
    let world = if a.arm.is_none() || a.sim {
        let world = Arc::new(std::sync::Mutex::new(build_world(a, &w, &model)?));
        rt.attach_world(world.clone());
        Some(world)
    } else {
        None
    };
    if world.is_some()
        && w.sag
        && let Some(sag) = model.sag()
    {
        // The simulated arm gives way, as a real one does; without a fitted model nothing
        // aims it, and a student should hear why the tool lands low.
        let mut s = rt
            .station()
            .lock()
            .map_err(|_| anyhow::anyhow!("the station lock is poisoned"))?;
        if s.aim.lock().map(|m| m.is_none()).unwrap_or(false) {
            s.log(
                crate::runtime::log_book::Level::Warn,
                "runtime",
                format!(
                    "the simulated {} sags ([sim] arm_sag in config/{}.toml) and this station has no sag.json: the tool lands up to {:.0} mm low on the board; run scripts/tasks/calibrate_volume.lua once (or pass --sag FILE)",
                    model.name(),
                    model.workcell_name(),
                    sag.board_worst_mm(&model, w.cubes.large_mm / 2.0)
                ),
            );
        }
    }
    if let Some(cam) = open_camera(a, &w, world.as_ref())? {
        rt.attach_camera(cam, w).map_err(anyhow::Error::msg)?;
        if a.intrinsics == "saved" {
            rt.use_saved_intrinsics().map_err(anyhow::Error::msg)?;
        }
    }
    Ok(Ok(rt))
}

//! The runtime: one loop that owns the station, drives the arm on a virtual or real clock,
//! resumes the script's coroutine on its own Lua thread, takes events from other threads on one
//! channel, and hot-reloads. Nothing the script does can hold this loop: it waits for the Lua
//! thread in short slices, and the e-stop line stops the arm without it.

mod actions;
mod attach;
pub mod builder;
pub mod estop;
pub mod exit_code;
pub mod job;
pub mod link;
pub mod log_book;
pub mod perception;
mod probe;
mod recording;
mod reloading;
pub mod report;
pub mod script_panel;
pub mod shutdown;
pub mod signals;
pub mod snapshot;
pub mod station;
mod task;
pub mod task_control;
mod tick;
pub mod vision_worker;

use crate::arm::safety::SafeArm;
use crate::arm::{Arm, ArmMode, GripperState};
use crate::kin::RobotModel;
use crate::script::reload::Watcher;
use crate::script::worker::{Reply, ScriptThread};
use crate::script::{HostOptions, ScriptError, ScriptHost, Step};
use estop::EstopLine;
use log_book::Level;
pub use probe::Probe;
use station::{Station, Wait};
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How fast station time runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pace {
    /// As fast as the CPU allows (simulator only); deterministic.
    Max,
    /// This many station seconds per real second (1 = real time).
    Real(f64),
}

impl std::str::FromStr for Pace {
    type Err = String;
    fn from_str(s: &str) -> Result<Pace, String> {
        if s == "max" {
            return Ok(Pace::Max);
        }
        match s.parse::<f64>() {
            Ok(v) if v > 0.0 && v.is_finite() => Ok(Pace::Real(v)),
            _ => Err(format!(
                "speed \"{s}\": give a positive number (1 = real time) or \"max\""
            )),
        }
    }
}

/// What the task is doing.
#[derive(Clone, Debug, PartialEq)]
pub enum TaskStatus {
    /// Compiled, not running (after start-up with nothing started, or after a reload).
    Loaded,
    /// Running.
    Running,
    /// Paused by the user: the script is not resumed (a move already started completes).
    Paused,
    /// Returned normally.
    Finished,
    /// Raised an error (message with file:line).
    Failed(String),
    /// Stopped from outside (e-stop, reload, quit).
    Stopped(String),
}

impl TaskStatus {
    /// True while the task runs.
    pub fn is_running(&self) -> bool {
        matches!(self, TaskStatus::Running)
    }

    /// Its name as the dashboard and a session show it ("running", …) and its detail (the stop
    /// reason or the failure).
    pub fn parts(&self) -> (&'static str, Option<String>) {
        match self {
            TaskStatus::Loaded => ("loaded", None),
            TaskStatus::Running => ("running", None),
            TaskStatus::Paused => ("paused", None),
            TaskStatus::Finished => ("finished", None),
            TaskStatus::Failed(m) => ("failed", Some(m.clone())),
            TaskStatus::Stopped(m) => ("stopped", Some(m.clone())),
        }
    }
}

/// Events from other threads (dashboard, drivers, attach clients).
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// Stop the arm and the task now.
    Estop(String),
    /// Start the task again (after a reload or a stop).
    Restart,
    /// Something a person asked for (a key, locally or from an attached client).
    Action(Action),
    /// A signal asks the run to end (the arm was stopped on the e-stop line first).
    Quit(signals::Signal),
}

/// What a person can ask of the station from the dashboard.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "action", rename_all = "snake_case")]
pub enum Action {
    /// Stop motion now and stop the task.
    Estop,
    /// Start the task again.
    Restart,
    /// Pause or resume the task.
    PauseResume,
    /// Open the gripper (when no task runs).
    OpenGripper,
    /// Close the gripper (when no task runs).
    CloseGripper,
    /// Teach (free-drive) on/off (when no task runs).
    TeachToggle,
    /// Move one joint (0-based) by `step` rad: by hand in teach mode, else a small move.
    Jog {
        /// 0-based joint index.
        joint: usize,
        /// rad
        step: f64,
    },
    /// A key the script registered with `dash.key` (or `w` for the teach script).
    ScriptKey {
        /// The key.
        key: String,
    },
    /// Look for blocks now (a fresh frame; needs a calibration) (when no task runs).
    DetectBlocks,
    /// Pick a detected block and put it down (the lab's "click to grab, click to place"), by
    /// `scripts/lib/motion.lua`, when no task runs.
    PickPlace {
        /// The block, as the dashboard showed it.
        block: snapshot::BlockView,
        /// Where it goes: (x, y) and the height of the surface it lands on (mm).
        to: [f64; 3],
    },
}

/// Runtime settings.
#[derive(Clone, Debug)]
pub struct RuntimeOptions {
    /// The script and its host settings.
    pub host: HostOptions,
    /// Station clock pace.
    pub pace: Pace,
    /// Start the new version by itself after a good reload.
    pub auto_run: bool,
    /// Watch the script's files.
    pub watch: bool,
    /// `ctx.args` of the task.
    pub args: BTreeMap<String, String>,
    /// Seed for anything random in the simulator (`ctx.seed`).
    pub seed: u64,
    /// Where `data` reads and writes.
    pub data_dir: PathBuf,
    /// One runtime tick of station time (s).
    pub tick: f64,
    /// The workcell; `None` loads the station's `config/workcell.toml`.
    pub workcell: Option<Arc<crate::config::workcell::Workcell>>,
    /// On the real clock, the most frames a second a streaming camera takes (0: only when a
    /// script asks).
    pub camera_fps: f64,
    /// The fitted sag model the arm is aimed with; `None` reads `data_dir/sag.json` (absent:
    /// the arm is aimed by FK alone).
    pub sag_file: Option<PathBuf>,
    /// Where this run's results come from (stamped into every file it writes); `None`: the
    /// code alone.
    pub provenance: Option<crate::provenance::Stamp>,
}

impl RuntimeOptions {
    /// Defaults for a script: max pace, no auto-run, watching, data under `./data`, 10 ms ticks.
    pub fn new(script: impl Into<PathBuf>) -> RuntimeOptions {
        RuntimeOptions {
            host: HostOptions::new(script),
            pace: Pace::Max,
            auto_run: false,
            watch: true,
            args: BTreeMap::new(),
            seed: 0,
            data_dir: PathBuf::from("data"),
            tick: 0.01,
            workcell: None,
            camera_fps: 30.0,
            sag_file: None,
            provenance: None,
        }
    }
}

/// The runtime.
pub struct Runtime {
    station: Arc<Mutex<Station>>,
    opts: RuntimeOptions,
    /// The loaded script version on its Lua thread (`None` after a thread that did not answer
    /// was abandoned: the next start loads the script again).
    script: Option<ScriptThread>,
    /// True while a task of the script runs (or is paused).
    task_running: bool,
    /// Script keys pressed while the Lua thread was busy.
    keys: VecDeque<String>,
    estop_line: Arc<EstopLine>,
    status: TaskStatus,
    generation: u64,
    reloads: u64,
    last_error: Option<String>,
    changed_on_disk: bool,
    /// The loaded version's content, and a newer one waiting for a restart.
    versions: reloading::Versions,
    /// When `r` last asked to be pressed again (the gripper held a piece).
    restart_asked: Option<Instant>,
    watcher: Option<Watcher>,
    events: (Sender<Event>, Receiver<Event>),
    real_start: Instant,
    ticks: u64,
    /// The Lua thread's heartbeat and CPU time when it last moved (see [`Self::watch_for_stuck`]).
    last_beat: Option<(u64, Duration)>,
    /// The session being recorded (`--record`) and the live view (`--foxglove`), fed by one
    /// observer of the station.
    feeds: recording::Feeds,
    /// A signal asked the run to end.
    quit: Option<signals::Signal>,
    /// The last stop outcome logged (each is said once).
    stop_seen: crate::arm::StopOutcome,
    /// [`Runtime::shut_down`] ran (a drop then has nothing left to do).
    shut: bool,
}

/// CPU time the Lua thread may spend with its heartbeat still — no VM instruction and no API
/// call — before it counts as stuck inside a C library function (ten watchdog budgets: far
/// beyond any reasonable library call, such as sorting a million numbers).
const STUCK_AFTER: Duration = Duration::from_secs(1);

/// The dashboard's pick-and-place task; what to pick and where to put it come as `ctx.args`.
const PICK_PLACE_SOURCE: &str = r#"local ctx = ...
local a = ctx.args
local motion = require("motion")
local block = { x = tonumber(a.x), y = tonumber(a.y), z = tonumber(a.z), yaw = tonumber(a.yaw),
  side_mm = tonumber(a.side), colour = a.colour }
local tx, ty, tz = tonumber(a.to_x), tonumber(a.to_y), tonumber(a.to_z)
local ok, err = motion.pick_and_place(block, tx, ty, tz)
if not ok then error("the " .. a.colour .. " block: " .. tostring(err), 0) end
log.info(string.format("put the %s block at (%.0f, %.0f, %.0f) mm", a.colour, tx, ty, tz))
"#;

/// Longest the runtime waits for the Lua thread in one step before it goes on living (drawing,
/// keys) and waits again on the next.
const SCRIPT_SLICE: Duration = Duration::from_millis(20);
/// How long a task that was told to end gets to come back before its Lua thread is abandoned.
const ABANDON_AFTER: Duration = Duration::from_millis(200);

fn lock(station: &Arc<Mutex<Station>>) -> std::sync::MutexGuard<'_, Station> {
    // A panic while holding the lock would poison it; the state is still usable for stopping.
    station.lock().unwrap_or_else(|p| p.into_inner())
}

/// What a new station says and loads before its script: a workspace that reaches below the
/// board (a warning), the provenance stamp, and the arm's sag as fitted on this station, if
/// it has been (calib.volume).
fn prepare_station(s: &mut Station, opts: &RuntimeOptions) {
    if let Some(w) = s.model().workspace().filter(|w| w.allow_below_board) {
        let text = format!(
            "the workspace lets the tool and the gripper below the board, to z = {} mm (allow_below_board = true in {}'s config): nothing must be there",
            w.min.z,
            s.model().name()
        );
        s.log(Level::Warn, "safety", text);
    }
    if let Some(p) = &opts.provenance {
        s.set_provenance(p.clone());
    }
    let path = opts
        .sag_file
        .clone()
        .unwrap_or_else(|| Station::sag_path(&opts.data_dir));
    match Station::load_sag(&path, s.model().joints()) {
        Ok(Some(fit)) => {
            s.log(
                Level::Info,
                "runtime",
                format!(
                    "sag model loaded from {} ({} poses, {:.2} mm rms)",
                    path.display(),
                    fit.poses,
                    fit.rms_mm
                ),
            );
            s.set_sag(fit.model, fit.depth_scale);
        }
        Ok(None) => {}
        Err(e) => s.log(Level::Warn, "runtime", e.to_string()),
    }
}

impl Runtime {
    /// Loads the script (nothing runs yet) around `arm`, which is wrapped in the safety layer.
    pub fn new(
        opts: RuntimeOptions,
        arm: Box<dyn Arm>,
        model: Arc<RobotModel>,
    ) -> Result<Runtime, ScriptError> {
        let safe = SafeArm::new(arm, model);
        let events = channel();
        let estop_line = EstopLine::new(safe.stop_handle(), events.0.clone());
        let workcell = match &opts.workcell {
            Some(w) => w.clone(),
            None => Arc::new(
                crate::config::workcell::load_workcell("workcell")
                    .map_err(|e| ScriptError::new(e.to_string()))?,
            ),
        };
        let station = Arc::new(Mutex::new(Station::new(
            safe,
            opts.data_dir.clone(),
            workcell,
        )));
        prepare_station(&mut lock(&station), &opts);
        let host = ScriptHost::load(&opts.host, station.clone())?;
        estop_line.set_task(host.control().clone());
        let script = ScriptThread::spawn(host)?;
        let versions = reloading::Versions::loaded_from(script.files());
        let watcher = if opts.watch {
            match Watcher::new(script.files()) {
                Ok(w) => Some(w),
                Err(e) => {
                    lock(&station).log(
                        Level::Warn,
                        "runtime",
                        format!("hot reload is off: cannot watch the script's folder: {e}"),
                    );
                    None
                }
            }
        } else {
            None
        };
        Ok(Runtime {
            station,
            opts,
            script: Some(script),
            task_running: false,
            keys: VecDeque::new(),
            last_beat: None,
            estop_line,
            status: TaskStatus::Loaded,
            generation: 1,
            reloads: 0,
            last_error: None,
            changed_on_disk: false,
            versions,
            restart_asked: None,
            watcher,
            events,
            real_start: Instant::now(),
            ticks: 0,
            feeds: recording::Feeds::default(),
            quit: None,
            stop_seen: crate::arm::StopOutcome::None,
            shut: false,
        })
    }

    /// The script's files and the modules it required.
    fn script_files(&self) -> Vec<PathBuf> {
        let mut files = self
            .script
            .as_ref()
            .map(|t| t.files().to_vec())
            .unwrap_or_default();
        files.extend(lock(&self.station).required().iter().cloned());
        files
    }

    /// Takes a snapshot of the station and the task.
    pub fn snapshot(&self) -> snapshot::Snapshot {
        let mut snap = snapshot::Snapshot::of_station(&lock(&self.station));
        let (status, detail) = self.status().parts();
        snap.script = self.script().display().to_string();
        snap.status = status.to_string();
        snap.status_detail = detail;
        snap.generation = self.generation();
        snap.last_error = self.last_error().map(str::to_string);
        snap.changed_on_disk = self.changed_on_disk();
        snap
    }

    /// The log lines not yet handed out (for headless printing).
    pub fn take_new_lines(&self) -> Vec<log_book::LogLine> {
        lock(&self.station).take_unprinted()
    }

    /// The shared station (the runtime's own; API tables reach it through their handles).
    pub(crate) fn station(&self) -> &Arc<Mutex<Station>> {
        &self.station
    }

    /// A read-only look at the station for a thread beside the loop (a test, a monitor).
    pub fn probe(&self) -> Probe {
        Probe::new(self.station.clone())
    }

    /// The e-stop line, for threads that must stop the arm whatever the script does (the
    /// dashboard's input, attached clients).
    pub fn estop_line(&self) -> Arc<EstopLine> {
        self.estop_line.clone()
    }

    /// A sender for events from other threads.
    pub fn sender(&self) -> Sender<Event> {
        self.events.0.clone()
    }

    /// The task's status.
    pub fn status(&self) -> &TaskStatus {
        &self.status
    }

    /// The script version in use: 1 at start, +1 per successful reload.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Successful reloads so far.
    pub fn reloads(&self) -> u64 {
        self.reloads
    }

    /// The last load or run error (file:line: message).
    pub fn last_error(&self) -> Option<&str> {
        self.last_error.as_deref()
    }

    /// True after a good reload until the task is restarted (a newer version loaded or
    /// waiting: the dashboard says "r runs it").
    pub fn changed_on_disk(&self) -> bool {
        self.changed_on_disk
    }

    /// Station time (s).
    pub fn now(&self) -> f64 {
        lock(&self.station).now()
    }

    /// When the task finished or failed (station time, s), or now if it has not ended: how
    /// long a run took, though the dashboard stayed open after it.
    pub fn task_ended_at(&self) -> f64 {
        let s = lock(&self.station);
        s.log_book()
            .lines()
            .iter()
            .rev()
            .find(|l| {
                l.source == "runtime"
                    && (l.text == "task finished" || l.text.starts_with("task failed"))
            })
            .map_or(s.now(), |l| l.t)
    }

    /// Where this run's results come from (the stamp every file it writes carries).
    pub fn provenance(&self) -> crate::provenance::Stamp {
        lock(&self.station).provenance().as_ref().clone()
    }

    /// The robot.
    pub fn model(&self) -> Arc<crate::kin::RobotModel> {
        lock(&self.station).model().clone()
    }

    /// How many criteria the script's checks reported so far (asked every tick for the
    /// progress bar: no copy of the report).
    pub fn criteria_count(&self) -> usize {
        lock(&self.station).report().criteria().len()
    }

    /// What the script's checks reported so far: criteria, tables, figures.
    pub fn report(&self) -> report::Report {
        lock(&self.station).report().clone()
    }

    /// A fresh frame and the blocks vision finds in it (the camera's view of a run's end);
    /// None when the station has no camera.
    pub fn detect_blocks(
        &self,
    ) -> Option<Result<Vec<crate::vision::blocks::BlockDetection>, crate::vision::error::VisionError>>
    {
        let mut s = lock(&self.station);
        let now = s.now();
        let v = s.vision_mut()?;
        Some(v.detect_blocks(now).map(|()| v.blocks().to_vec()))
    }

    /// One tick of station time (s).
    pub fn tick(&self) -> f64 {
        self.opts.tick
    }

    /// The script file.
    pub fn script(&self) -> &std::path::Path {
        &self.opts.host.script
    }
}

impl Drop for Runtime {
    fn drop(&mut self) {
        // Every exit path stops the arm, an error's early return included.
        if !self.shut {
            let ending = self.shut_down("armlab is exiting");
            if let Some(line) = ending.line() {
                eprintln!("armlab: {line}");
            }
        }
        self.finish_recording();
        // A job still running (an ended task's corner search, a fit) is waited for: OpenCV's
        // thread pool torn down under a running job at process exit aborts the process
        // ("terminate called without an active exception").
        let job = self
            .station
            .lock()
            .ok()
            .and_then(|mut s| s.take_running_job());
        if let Some(job) = job {
            let _ = job.join();
        }
        // The camera is closed here, before the process can exit: the station itself may be
        // dropped last by another thread (the script's), and a camera library still running at
        // exit crashes (librealsense's playback threads log into a logger already destroyed).
        // Dropping the vision worker joins its thread, which owns and drops the camera.
        let vision = self.station.lock().ok().and_then(|mut s| s.take_vision());
        drop(vision);
    }
}

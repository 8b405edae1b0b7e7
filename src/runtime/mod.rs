//! The runtime: one loop that owns the station, drives the arm on a virtual or real clock,
//! resumes the script's coroutine on its own Lua thread, takes events from other threads on one
//! channel, and hot-reloads. Nothing the script does can hold this loop: it waits for the Lua
//! thread in short slices, and the e-stop line stops the arm without it.

pub mod estop;
pub mod job;
pub mod log_book;
pub mod report;
pub mod script_panel;
pub mod shutdown;
pub mod signals;
pub mod snapshot;
pub mod station;
pub mod vision_worker;

use crate::arm::safety::SafeArm;
use crate::arm::{Arm, ArmMode, GripperState};
use crate::kin::RobotModel;
use crate::script::reload::Watcher;
use crate::script::worker::{Reply, ScriptThread};
use crate::script::{HostOptions, ScriptError, ScriptHost, Step};
use estop::EstopLine;
use log_book::Level;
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
    watcher: Option<Watcher>,
    events: (Sender<Event>, Receiver<Event>),
    real_start: Instant,
    ticks: u64,
    /// The Lua thread's heartbeat and CPU time when it last moved (see [`Self::watch_for_stuck`]).
    last_beat: Option<(u64, Duration)>,
    /// The session being recorded (`--record`), and the last tick it saw.
    recorder: Option<crate::session::recorder::Recorder>,
    recorded_tick: u64,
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
        {
            // The arm's sag as fitted on this station, if it has been (calib.volume).
            let mut s = lock(&station);
            if let Some(w) = s.model.workspace().filter(|w| w.allow_below_board) {
                let text = format!(
                    "the workspace lets the tool and the gripper below the board, to z = {} mm (allow_below_board = true in {}'s config): nothing must be there",
                    w.min.z,
                    s.model.name()
                );
                s.log(Level::Warn, "safety", text);
            }
            if let Some(p) = &opts.provenance {
                s.provenance = Arc::new(p.clone());
            }
            let path = opts
                .sag_file
                .clone()
                .unwrap_or_else(|| Station::sag_path(&opts.data_dir));
            match Station::load_sag(&path, s.model.joints()) {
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
                    *s.aim.lock().unwrap_or_else(|p| p.into_inner()) = Some(fit.model);
                    s.depth_scale = fit.depth_scale;
                }
                Ok(None) => {}
                Err(e) => s.log(Level::Warn, "runtime", e),
            }
        }
        let host = ScriptHost::load(&opts.host, station.clone())?;
        estop_line.set_task(host.control().clone());
        let script = ScriptThread::spawn(host)?;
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
            watcher,
            events,
            real_start: Instant::now(),
            ticks: 0,
            recorder: None,
            recorded_tick: u64::MAX,
            quit: None,
            stop_seen: crate::arm::StopOutcome::None,
            shut: false,
        })
    }

    /// Records the rest of the run into `recorder`'s session: every tick from now on, the
    /// script files (now, and each version on reload) and the frames at its rate.
    pub fn record(&mut self, mut recorder: crate::session::recorder::Recorder) {
        let files = self.script_files();
        let mut s = lock(&self.station);
        s.arm.keep_commands(true);
        if let Some(v) = &s.vision {
            // The stream's clock is the real one; the recording's rate is in station time.
            let per_real_s = match self.opts.pace {
                Pace::Real(speed) => recorder.fps() * speed,
                Pace::Max => recorder.fps(),
            };
            v.worker.keep_frames(per_real_s);
        }
        recorder.scripts(s.now, self.generation, &files);
        s.log(
            Level::Info,
            "runtime",
            format!("recording this session into {}", recorder.dir().display()),
        );
        drop(s);
        self.recorder = Some(recorder);
    }

    /// Ends the recording (its manifest gets the end and the task's status); the folder.
    pub fn finish_recording(&mut self) -> Option<PathBuf> {
        let mut r = self.recorder.take()?;
        self.record_tick();
        let t = self.now();
        let status = match self.status.parts() {
            (name, Some(detail)) => format!("{name}: {detail}"),
            (name, None) => name.to_string(),
        };
        r.finish(t, &status);
        Some(r.dir().to_path_buf())
    }

    /// The script's files and the modules it required.
    fn script_files(&self) -> Vec<PathBuf> {
        let mut files = self
            .script
            .as_ref()
            .map(|t| t.files().to_vec())
            .unwrap_or_default();
        files.extend(lock(&self.station).required.iter().cloned());
        files
    }

    /// What the dashboard shows of the task, for the session's `status.jsonl`.
    fn status_rec(&self, s: &Station) -> crate::session::StatusRec {
        let (status, detail) = self.status.parts();
        crate::session::StatusRec {
            t: s.now,
            status: status.into(),
            detail,
            generation: self.generation,
            last_error: self.last_error.clone(),
            changed_on_disk: self.changed_on_disk,
            speed: s.motion.speed,
            keys: s.panel().keys().to_vec(),
            values: s.panel().value_pairs(),
            blocks: snapshot::block_views(s),
            // The measured frame rate to a whole frame a second: its jitter is no change.
            camera: snapshot::camera_view(s).map(|mut c| {
                c.fps = c.fps.round();
                c
            }),
        }
    }

    /// Hands the tick just made to the recorder (once per tick).
    fn record_tick(&mut self) {
        if self.recorder.is_none() || self.recorded_tick == self.ticks {
            return;
        }
        self.recorded_tick = self.ticks;
        let station = self.station.clone();
        let mut s = lock(&station);
        let status = self.status_rec(&s);
        if let Some(r) = self.recorder.as_mut() {
            r.tick(&mut s, status);
            for f in r.take_failures() {
                s.log(Level::Warn, "session", f);
            }
        }
    }

    /// Gives the station the simulator's pieces: the gripper grasps and drops them, collisions
    /// are logged, and `world.*` in Lua reads and changes them.
    pub fn attach_world(&mut self, world: Arc<Mutex<crate::sim::world::World>>) {
        lock(&self.station).world = Some(world);
    }

    /// Gives the station a camera looking at `workcell` (which becomes the station's: the
    /// simulated camera's may carry other noise settings); a saved calibration under the data
    /// directory is loaded.
    pub fn attach_camera(
        &mut self,
        camera: Box<dyn crate::camera::Camera>,
        workcell: crate::config::workcell::Workcell,
    ) -> Result<(), String> {
        let tracker = crate::vision::tags::TagTracker::new(
            crate::vision::tags::TagDetector::new(
                crate::vision::tags::TagDetector::STATION_DECIMATION,
            )?,
            workcell.tags.len(),
        );
        let path = station::VisionState::calibration_path(&self.opts.data_dir);
        let calibration = crate::vision::extrinsics::Extrinsics::load(&path)?;
        let mut s = lock(&self.station);
        if calibration.is_some() {
            s.log(
                Level::Info,
                "runtime",
                format!("camera calibration loaded from {}", path.display()),
            );
        }
        // The real clock streams (the dashboard's picture moves with the arm); the virtual one
        // takes a frame when a script asks, so runs stay deterministic.
        let stream = match self.opts.pace {
            Pace::Real(_) => Some(self.opts.camera_fps),
            Pace::Max => None,
        };
        let worker = vision_worker::VisionWorker::start(camera, tracker, stream)?;
        let workcell = Arc::new(workcell);
        s.workcell = workcell.clone();
        s.vision = Some(station::VisionState {
            worker,
            workcell,
            frame: None,
            tags: Vec::new(),
            preview: None,
            calibration,
            depth_correction: None,
            views: Vec::new(),
            pattern: None,
            intrinsics_override: None,
            blocks: Vec::new(),
            frame_times: std::collections::VecDeque::new(),
            body: s.model.clone(),
            frame_joints: None,
            arm_mask_cache: None,
        });
        let q = s.arm.state().joints;
        let now = s.now;
        if let Some(v) = &s.vision {
            v.worker.set_state(now, q);
        }
        Ok(())
    }

    /// Uses the intrinsics saved by `calib.intrinsics` (`DATA/intrinsics.json`) instead of the
    /// camera's own, for every frame from now on; returns what was loaded, for people.
    pub fn use_saved_intrinsics(&mut self) -> Result<String, String> {
        let path = station::VisionState::intrinsics_path(&self.opts.data_dir);
        let fit = crate::vision::intrinsics::IntrinsicsFit::load(&path)?.ok_or_else(|| {
            format!(
                "no saved intrinsics at {}: run scripts/tasks/calibrate_intrinsics.lua first",
                path.display()
            )
        })?;
        let mut s = lock(&self.station);
        let Some(v) = s.vision.as_mut() else {
            return Err("this station has no camera".into());
        };
        let own = v.worker.intrinsics();
        if (own.width, own.height) != (fit.intrinsics.width, fit.intrinsics.height) {
            return Err(format!(
                "{} is for {}×{} images, the camera gives {}×{}",
                path.display(),
                fit.intrinsics.width,
                fit.intrinsics.height,
                own.width,
                own.height
            ));
        }
        v.intrinsics_override = Some(fit.intrinsics);
        v.frame = None;
        let k = fit.intrinsics;
        let msg = format!(
            "using the saved intrinsics from {}: fx {:.2} fy {:.2} cx {:.2} cy {:.2} px, rms {:.3} px",
            path.display(),
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            fit.rms_px
        );
        s.log(Level::Info, "runtime", msg.clone());
        Ok(msg)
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

    /// The shared station (lock it briefly; never across [`Runtime::step`]).
    pub fn station(&self) -> &Arc<Mutex<Station>> {
        &self.station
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

    /// True after a good reload until the task is restarted ("changed on disk, press r").
    pub fn changed_on_disk(&self) -> bool {
        self.changed_on_disk
    }

    /// Station time (s).
    pub fn now(&self) -> f64 {
        lock(&self.station).now
    }

    /// One tick of station time (s).
    pub fn tick(&self) -> f64 {
        self.opts.tick
    }

    /// The script file.
    pub fn script(&self) -> &std::path::Path {
        &self.opts.host.script
    }

    /// Starts (or restarts) the task of the current version. A running task is stopped first.
    pub fn start(&mut self) {
        if self.task_running {
            self.end_task(TaskStatus::Stopped("restarted".into()));
        }
        {
            let mut s = lock(&self.station);
            s.panel_mut().clear();
            s.arm.acknowledge();
            s.take_lost_writes();
        }
        let robot = lock(&self.station).model.name().to_string();
        let mut args = self.opts.args.clone();
        args.entry("seed".into())
            .or_insert_with(|| self.opts.seed.to_string());
        match self.start_on_thread(|t, generation| t.start(args, generation, &robot)) {
            Ok(()) => {
                self.task_running = true;
                self.status = TaskStatus::Running;
                self.changed_on_disk = false;
                let mut s = lock(&self.station);
                s.wait = Some(Wait::Until(s.now));
                s.log(
                    Level::Info,
                    "runtime",
                    format!("task started (version {})", self.generation),
                );
                drop(s);
                // Modules a task requires as it starts are saved with the session too.
                if self.recorder.is_some() {
                    let files = self.script_files();
                    let now = self.now();
                    if let Some(r) = self.recorder.as_mut() {
                        r.scripts(now, self.generation, &files);
                    }
                }
            }
            Err(e) => self.fail(e),
        }
    }

    /// Emergency stop: the arm stops now, the task ends with `why`.
    pub fn estop(&mut self, why: &str) {
        if let Some(t) = &self.script {
            t.control().abort(why);
        }
        {
            let mut s = lock(&self.station);
            s.queue.clear();
            s.arm.stop();
            s.log(Level::Warn, "runtime", format!("STOP: {why}"));
            if let Some(r) = self.recorder.as_mut() {
                r.event(s.now, "estop", why);
            }
        }
        if self.task_running {
            self.end_task(TaskStatus::Stopped(why.to_string()));
        }
    }

    /// The Lua thread, idle: a thread still busy (its task was ended and it has not come back)
    /// is abandoned and the script loaded again on a new one.
    fn idle_script(&mut self) -> Result<&mut ScriptThread, ScriptError> {
        if self.awaiting() {
            self.abandon_script();
        }
        match self.script.take() {
            Some(t) => Ok(self.script.insert(t)),
            None => {
                let host = ScriptHost::load(&self.opts.host, self.station.clone())?;
                self.install_script(host)
            }
        }
    }

    /// Moves a loaded host onto a new Lua thread that becomes the script's; a thread it
    /// replaces is aborted (it ends when its Lua code returns). The e-stop line follows.
    fn install_script(&mut self, host: ScriptHost) -> Result<&mut ScriptThread, ScriptError> {
        let control = host.control().clone();
        let thread = ScriptThread::spawn(host)?;
        if let Some(old) = self.script.take() {
            old.control().abort("the script changed on disk");
        }
        self.estop_line.set_task(control);
        Ok(self.script.insert(thread))
    }

    /// True while a resume or key handler sent to the Lua thread has not answered.
    fn awaiting(&self) -> bool {
        self.script.as_ref().is_some_and(|t| !t.is_idle())
    }

    /// Gives up on a Lua thread that does not answer: its control stays aborted (it can never
    /// command anything again) and it ends whenever its Lua code returns.
    fn abandon_script(&mut self) {
        if let Some(t) = self.script.take() {
            t.control().abort("the task was abandoned");
            lock(&self.station).log(
                Level::Warn,
                "runtime",
                "the script's Lua thread did not come back after its task was ended (a loop inside a library call?); it was abandoned and the script will be loaded afresh",
            );
        }
    }

    /// Starts a task on the idle Lua thread with `send` and waits for the answer (no script
    /// code runs for it, only the coroutine is made).
    fn start_on_thread(
        &mut self,
        send: impl FnOnce(&mut ScriptThread, u64) -> bool,
    ) -> Result<(), ScriptError> {
        let generation = self.generation;
        let t = self.idle_script()?;
        if !send(t, generation) {
            return Err(ScriptError::new(
                "internal error: the script's thread is gone",
            ));
        }
        match t.reply(Duration::from_secs(5)) {
            Some(Reply::Started(r)) => r,
            _ => {
                self.abandon_script();
                Err(ScriptError::new(
                    "internal error: the script's thread did not start the task",
                ))
            }
        }
    }

    fn end_task(&mut self, status: TaskStatus) {
        self.task_running = false;
        if let Some(t) = self.script.as_mut() {
            let why = match &status {
                TaskStatus::Stopped(w) | TaskStatus::Failed(w) => w.clone(),
                _ => "the task ended".into(),
            };
            t.control().abort(&why);
            // Give an aborted resume a moment to unwind; a thread that stays inside Lua (or a
            // library call) is abandoned.
            let t0 = Instant::now();
            while !t.is_idle() && t0.elapsed() < ABANDON_AFTER {
                let _ = t.reply(Duration::from_millis(5));
            }
            if !t.is_idle() {
                self.abandon_script();
            }
            if let Some(t) = self.script.as_mut() {
                t.end_task();
            }
        }
        let mut s = lock(&self.station);
        s.wait = None;
        // Nothing from the ended task may keep the arm moving.
        if s.arm.state().moving || !s.queue.is_empty() {
            s.queue.clear();
            s.arm.stop();
        }
        drop(s);
        self.status = status;
    }

    fn fail(&mut self, e: ScriptError) {
        {
            let mut s = lock(&self.station);
            s.queue.clear();
            s.arm.stop();
            s.log(
                Level::Error,
                "runtime",
                format!("task failed: {}", e.message),
            );
        }
        self.last_error = Some(e.message.clone());
        self.task_running = false;
        self.status = TaskStatus::Failed(e.message);
    }

    /// Compiles the script again in a fresh state; swaps only if it loads. A running task of
    /// the old version is stopped (nothing of it keeps running); the new one waits for a
    /// restart unless auto-run is on. A broken save keeps the last good version.
    pub fn reload(&mut self) {
        match ScriptHost::load(&self.opts.host, self.station.clone()) {
            Ok(host) => {
                {
                    let mut s = lock(&self.station);
                    s.panel_mut().clear();
                }
                if self.task_running {
                    self.end_task(TaskStatus::Stopped("the script changed on disk".into()));
                    self.status = TaskStatus::Loaded;
                } else if !self.status.is_running() {
                    self.status = TaskStatus::Loaded;
                }
                if let Err(e) = self.install_script(host) {
                    self.fail(e);
                    return;
                }
                self.generation += 1;
                self.reloads += 1;
                self.last_error = None;
                self.changed_on_disk = true;
                let files = self.script_files();
                if let Some(w) = &mut self.watcher {
                    let _ = w.set_files(&files);
                }
                if let Some(r) = self.recorder.as_mut() {
                    let now = lock(&self.station).now;
                    r.event(now, "reload", format!("version {}", self.generation));
                    r.scripts(now, self.generation, &files);
                }
                lock(&self.station).log(
                    Level::Info,
                    "runtime",
                    format!(
                        "reloaded (version {}); restart the task to run it",
                        self.generation
                    ),
                );
                if self.opts.auto_run {
                    self.start();
                }
            }
            Err(e) => {
                lock(&self.station).log(
                    Level::Error,
                    "runtime",
                    format!(
                        "reload failed, keeping version {}: {}",
                        self.generation, e.message
                    ),
                );
                self.last_error = Some(e.message);
            }
        }
    }

    /// One tick: events, reload, clock, arm, script.
    pub fn step(&mut self) {
        self.step_station();
        self.watch_stop();
        self.record_tick();
    }

    /// One step: events, reloads, the script, and a tick of station time when it is due.
    fn step_station(&mut self) {
        while let Ok(ev) = self.events.1.try_recv() {
            match ev {
                Event::Estop(why) => self.estop(&why),
                Event::Restart => self.start(),
                Event::Action(a) => self.apply(a),
                Event::Quit(sig) => {
                    self.quit = Some(sig);
                    if self.task_running {
                        self.estop(&format!("{} received", sig.name()));
                    }
                }
            }
        }
        if let Some(w) = &mut self.watcher
            && w.poll()
        {
            self.reload();
        }
        // A resume or key handler still running on the Lua thread: wait a slice for it. On
        // the virtual clock time stands still until it answers (runs stay deterministic); on
        // the real clock the arm and the world go on meanwhile.
        if self.awaiting() {
            let slice = match self.opts.pace {
                Pace::Max => SCRIPT_SLICE,
                Pace::Real(_) => Duration::from_millis(2),
            };
            self.take_reply(slice);
            self.watch_for_stuck();
            if self.awaiting() && self.opts.pace == Pace::Max {
                return;
            }
        }
        // A job (a corner search, a fit) or a frame the task waits for: on the virtual clock it
        // costs no time; it is waited for without the station's lock, a slice at a time.
        if self.opts.pace == Pace::Max && self.task_running && !self.waited_off_lock() {
            return;
        }
        self.ticks += 1;
        let now = self.ticks as f64 * self.opts.tick;
        if let Pace::Real(speed) = self.opts.pace {
            let due = self.real_start + Duration::from_secs_f64(now / speed);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        let (ready, fault) = {
            let mut s = lock(&self.station);
            s.now = now;
            s.arm.tick(now);
            if let Some(v) = &s.vision {
                v.worker.set_state(now, s.arm.state().joints);
            }
            for note in s.arm.take_notes() {
                s.log(Level::Warn, "safety", note);
            }
            step_world(&mut s);
            // One reading of the arm for both questions: a driver thread may change it between
            // two readings (a lost connection also ends the pending move).
            let state = s.arm.state();
            let fault = state.fault.clone();
            (self.ready(&mut s, &state), fault)
        };
        // An arm fault (an error code, a lost connection) ends the task: nothing may go on
        // commanding an arm in that state, and nothing resumes by itself afterwards.
        if let Some(f) = fault
            && self.task_running
        {
            self.estop(&format!("arm fault: {f}"));
            return;
        }
        if let Some(result) = ready
            && !self.awaiting()
        {
            self.resume(result);
        }
        self.run_queued_key();
    }

    /// Ends a task whose Lua thread is stuck inside a C library function, where the VM's hook
    /// never runs and so neither the watchdog nor an abort can reach it (Lua's pattern matcher
    /// backtracking through `("a*"):rep(40)`, for one): its CPU time grows while its heartbeat
    /// stands still. The thread is abandoned (it can never command anything again) and the task
    /// fails with what happened.
    fn watch_for_stuck(&mut self) {
        let Some(control) = self.script.as_ref().map(|t| t.control().clone()) else {
            self.last_beat = None;
            return;
        };
        if !self.awaiting() || control.in_api() {
            self.last_beat = None;
            return;
        }
        let (Some(cpu), beat) = (control.lua_cpu(), control.heartbeat()) else {
            return;
        };
        match self.last_beat {
            Some((b, since)) if b == beat => {
                let stuck = cpu.saturating_sub(since);
                if stuck >= STUCK_AFTER {
                    self.last_beat = None;
                    // Abandoned: its control stays aborted, so it can never command anything.
                    if let Some(t) = self.script.take() {
                        t.control().abort("the task was abandoned");
                    }
                    self.fail(ScriptError::new(format!(
                        "the script spent {:.1} s of CPU inside a Lua library function without coming back (a string pattern that backtracks without end, such as string.find(s, (\"a*\"):rep(40) .. \"c\")?); the task was ended and its thread abandoned (it keeps a core busy until armlab exits)",
                        stuck.as_secs_f64()
                    )));
                }
            }
            _ => self.last_beat = Some((beat, cpu)),
        }
    }

    /// Waits a slice for the job or the frame the task waits for, without the station's lock
    /// (so the dashboard and the attach server are answered meanwhile); whether it came.
    fn waited_off_lock(&self) -> bool {
        enum Off {
            Job(job::JobWaiter),
            Frame(vision_worker::FrameWaiter),
        }
        let off = {
            let s = lock(&self.station);
            match s.wait {
                Some(Wait::Job) => s.job.as_ref().map(|j| Off::Job(j.waiter())),
                Some(Wait::Camera) => s
                    .vision
                    .as_ref()
                    .and_then(|v| v.worker.waiter())
                    .map(Off::Frame),
                _ => None,
            }
        };
        match off {
            None => true,
            Some(Off::Job(j)) => j.wait(SCRIPT_SLICE),
            Some(Off::Frame(f)) => f.wait(SCRIPT_SLICE),
        }
    }

    /// Sends the next queued script key to an idle Lua thread.
    fn run_queued_key(&mut self) {
        if self.awaiting() {
            return;
        }
        let Some(key) = self.keys.pop_front() else {
            return;
        };
        let Ok(t) = self.idle_script() else {
            return;
        };
        if t.key(&key) {
            self.take_reply(SCRIPT_SLICE);
        }
    }

    /// Handles the Lua thread's answer if one comes within `wait`.
    fn take_reply(&mut self, wait: Duration) {
        let Some(reply) = self.script.as_mut().and_then(|t| t.reply(wait)) else {
            return;
        };
        match reply {
            Reply::Resumed(r) => self.resumed(r),
            Reply::Key(key, r) => match r {
                Ok(true) => {}
                Ok(false) => lock(&self.station).log(
                    Level::Warn,
                    "dashboard",
                    format!("no script key \"{key}\""),
                ),
                Err(e) => lock(&self.station).log(
                    Level::Error,
                    "dashboard",
                    format!("key {key}: {}", e.message),
                ),
            },
            Reply::Started(_) => {}
        }
    }

    /// Starts the dashboard's pick-and-place as a task of its own (the script's task can be
    /// started again with `r` afterwards). Unreachable targets are refused by motion.lua before
    /// anything moves.
    fn start_pick_place(&mut self, b: &snapshot::BlockView, to: [f64; 3]) {
        let cubes = lock(&self.station).workcell.cubes;
        let side = if b.side > 0.0 {
            b.side
        } else {
            match crate::config::pieces::CubeSize::parse(&b.size) {
                Ok(c) => cubes.side(c),
                Err(_) => cubes.large_mm,
            }
        };
        // Data, never code: the block and the target reach the fixed source as ctx.args (an
        // attached client chooses them).
        let numbers = [
            ("x", b.xyz[0]),
            ("y", b.xyz[1]),
            ("z", b.xyz[2]),
            ("yaw", b.yaw),
            ("side", side),
            ("to_x", to[0]),
            ("to_y", to[1]),
            ("to_z", to[2]),
        ];
        if let Some((k, v)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
            lock(&self.station).log(
                Level::Warn,
                "dashboard",
                format!("pick-and-place refused: {k} = {v} is not a position"),
            );
            return;
        }
        let mut args: BTreeMap<String, String> = numbers
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        args.insert("colour".into(), b.colour.clone());
        if self.task_running {
            self.end_task(TaskStatus::Stopped("pick-and-place".into()));
        }
        let robot = lock(&self.station).model.name().to_string();
        match self.start_on_thread(|t, generation| {
            t.start_source(
                "dashboard pick-and-place",
                PICK_PLACE_SOURCE,
                args,
                generation,
                &robot,
            )
        }) {
            Ok(()) => {
                self.task_running = true;
                self.status = TaskStatus::Running;
                let mut s = lock(&self.station);
                s.wait = Some(Wait::Until(s.now));
                s.log(
                    Level::Info,
                    "dashboard",
                    format!(
                        "pick the {} {} block at ({:.0}, {:.0}) and put it at ({:.0}, {:.0}, {:.0})",
                        b.colour, b.size, b.xyz[0], b.xyz[1], to[0], to[1], to[2]
                    ),
                );
            }
            Err(e) => self.fail(e),
        }
    }

    /// Carries out a person's action; refusals are logged (the dashboard shows the log).
    pub fn apply(&mut self, action: Action) {
        let idle = !matches!(self.status, TaskStatus::Running | TaskStatus::Paused);
        let refuse = |rt: &Runtime, what: &str| {
            lock(&rt.station).log(
                Level::Warn,
                "dashboard",
                format!("{what} works when no task runs (stop it with space first)"),
            );
        };
        match action {
            Action::Estop => self.estop("e-stop key"),
            Action::Restart => self.start(),
            Action::PauseResume => match self.status {
                TaskStatus::Running => {
                    self.status = TaskStatus::Paused;
                    lock(&self.station).log(Level::Info, "dashboard", "task paused");
                }
                TaskStatus::Paused => {
                    self.status = TaskStatus::Running;
                    lock(&self.station).log(Level::Info, "dashboard", "task resumed");
                }
                _ => {}
            },
            Action::OpenGripper | Action::CloseGripper if !idle => refuse(self, "the gripper key"),
            Action::OpenGripper | Action::CloseGripper => {
                let cmd = if action == Action::OpenGripper {
                    crate::arm::GripperCommand::Open
                } else {
                    crate::arm::GripperCommand::Close
                };
                let mut s = lock(&self.station);
                if let Err(e) = s.arm.gripper(cmd) {
                    s.log(Level::Warn, "dashboard", e.to_string());
                }
            }
            Action::DetectBlocks if !idle => refuse(self, "looking for blocks"),
            Action::DetectBlocks => {
                let mut s = lock(&self.station);
                let now = s.now;
                let found = match s.vision.as_mut() {
                    None => Err("this station has no camera".to_string()),
                    Some(v) => v.detect_blocks(now).map(|()| {
                        v.blocks
                            .iter()
                            .filter(|b| b.distractor.is_none() && !b.covered)
                            .count()
                    }),
                };
                match found {
                    Ok(n) => s.log(Level::Info, "dashboard", format!("{n} blocks seen")),
                    Err(e) => s.log(Level::Warn, "dashboard", format!("no blocks: {e}")),
                }
            }
            Action::PickPlace { .. } if !idle => refuse(self, "pick-and-place"),
            Action::PickPlace { block, to } => self.start_pick_place(&block, to),
            Action::TeachToggle if !idle => refuse(self, "teach mode"),
            Action::TeachToggle => {
                let mut s = lock(&self.station);
                let on = s.arm.state().mode != ArmMode::Teach;
                match s.arm.set_teach(on) {
                    Ok(()) => s.log(
                        Level::Info,
                        "dashboard",
                        if on {
                            "teach mode on: move the arm by hand"
                        } else {
                            "teach mode off"
                        },
                    ),
                    Err(e) => s.log(Level::Warn, "dashboard", e.to_string()),
                }
            }
            Action::Jog { joint, step } => {
                let mut s = lock(&self.station);
                let state = s.arm.state();
                if joint >= state.joints.len() {
                    return;
                }
                let mut q = state.joints.to_vec();
                q[joint] += step;
                let result = if state.mode == ArmMode::Teach {
                    s.arm.set_joints_free(&q)
                } else if idle {
                    let (speed, accel) = (s.motion.speed, s.motion.accel);
                    s.arm.move_joints(&q, speed, accel)
                } else {
                    drop(s);
                    refuse(self, "jogging");
                    return;
                };
                if let Err(e) = result {
                    s.log(Level::Warn, "dashboard", e.to_string());
                }
            }
            Action::ScriptKey { key } => {
                // Keys run on the Lua thread between resumes, in order.
                if self.keys.len() < 64 {
                    self.keys.push_back(key);
                }
                self.run_queued_key();
            }
        }
    }

    /// Whether the waiting task can go on, and with what result.
    fn ready(&self, s: &mut Station, state: &crate::arm::ArmState) -> Option<Result<(), String>> {
        if !self.task_running || self.awaiting() {
            return None;
        }
        if self.status == TaskStatus::Paused {
            return None;
        }
        match s.wait {
            None => Some(Ok(())),
            Some(Wait::Until(t)) => (s.now >= t - 1e-12).then_some(Ok(())),
            Some(Wait::Gripper) => (state.gripper != GripperState::Moving).then_some(Ok(())),
            // On the virtual clock `step` has waited for the job before the tick (time stands
            // still meanwhile); on the real clock the station lives on until it ends.
            Some(Wait::Job) => s
                .job
                .as_ref()
                .is_none_or(|j| j.is_finished())
                .then_some(Ok(())),
            Some(Wait::Camera) => {
                let v = s.vision.as_mut()?;
                // On the virtual clock a frame takes one tick whatever the render costs, so
                // runs stay deterministic; on the real clock the station lives on meanwhile.
                let answer = if self.opts.pace == Pace::Max {
                    Some(v.worker.wait())
                } else {
                    v.worker.poll()
                };
                match answer? {
                    Ok(c) => {
                        v.install(c);
                        Some(Ok(()))
                    }
                    Err(e) => Some(Err(e)),
                }
            }
            Some(Wait::Motion) => {
                if state.moving {
                    return None;
                }
                if state.mode == ArmMode::Stopped && !s.queue.is_empty() {
                    s.queue.clear();
                    return Some(Err("the arm was stopped before the move ended".into()));
                }
                if let Some(next) = s.queue.pop_front() {
                    return match s.arm.move_joints(&next.target, next.speed, next.accel) {
                        Ok(()) => None,
                        Err(e) => {
                            s.queue.clear();
                            Some(Err(e.to_string()))
                        }
                    };
                }
                Some(Ok(()))
            }
        }
    }

    /// Sends the task what it waited for and waits a slice for it to yield again.
    fn resume(&mut self, result: Result<(), String>) {
        if !self.task_running {
            return;
        }
        lock(&self.station).wait = None;
        let sent = self.script.as_mut().is_some_and(|t| t.resume(result));
        if !sent {
            self.fail(ScriptError::new(
                "internal error: the script's thread is gone",
            ));
            return;
        }
        self.take_reply(SCRIPT_SLICE);
    }

    /// What a resume ended with.
    fn resumed(&mut self, r: Result<Step, ScriptError>) {
        if !self.task_running {
            return;
        }
        match r {
            Ok(Step::Yielded) => {
                let mut s = lock(&self.station);
                if s.wait.is_none() {
                    // A bare coroutine.yield(): go on next tick.
                    s.wait = Some(Wait::Until(s.now));
                }
            }
            Ok(Step::Finished) => {
                let lost = lock(&self.station).take_lost_writes();
                if let Some(first) = lost.first() {
                    // Nothing lost without a word: a task whose files were not written did
                    // not do its job, whatever its script made of the error.
                    return self.fail(ScriptError::new(format!(
                        "the task ended, but {} file(s) it saved were not written (first: {first})",
                        lost.len()
                    )));
                }
                self.task_running = false;
                lock(&self.station).log(Level::Info, "runtime", "task finished");
                self.status = TaskStatus::Finished;
            }
            // The error of a task the e-stop line aborted is the stop itself, not a failure
            // of the script (the line's own event says "STOP: …").
            Err(e) => match self.script.as_ref().and_then(|t| t.control().stop_reason()) {
                Some(why) => self.end_task(TaskStatus::Stopped(why)),
                None => self.fail(e),
            },
        }
    }

    /// Runs ticks until the task is no longer running or `limit` station seconds passed
    /// (then it is stopped). Calls `each` after every tick (headless output).
    pub fn run_until_done(&mut self, limit: f64, mut each: impl FnMut(&mut Runtime)) -> TaskStatus {
        while matches!(self.status, TaskStatus::Running | TaskStatus::Paused) && self.quit.is_none()
        {
            self.step();
            each(self);
            if self.now() > limit {
                self.estop(&format!("time limit of {limit} s reached"));
                // The stop's own lines (and the tick's) are the caller's to print too.
                each(self);
            }
        }
        self.status.clone()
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
        let job = self.station.lock().ok().and_then(|mut s| s.job.take());
        if let Some(job) = job {
            let _ = job.join();
        }
        // The camera is closed here, before the process can exit: the station itself may be
        // dropped last by another thread (the script's), and a camera library still running at
        // exit crashes (librealsense's playback threads log into a logger already destroyed).
        // Dropping the vision worker joins its thread, which owns and drops the camera.
        let vision = self.station.lock().ok().and_then(|mut s| s.vision.take());
        drop(vision);
    }
}

/// Moves the simulator's pieces with the gripper and logs what happened to them.
fn step_world(s: &mut Station) {
    let Some(world) = s.world.clone() else {
        return;
    };
    let state = s.arm.state();
    let events = match world.lock() {
        Ok(mut w) => {
            // Where the arm really is: the commanded joints given way under gravity, when the
            // workcell turns the robot's sag model on.
            let real = match (s.workcell.sag, s.model.sag()) {
                (true, Some(sag)) => {
                    sag.real_joints(&s.model, state.joints.as_slice(), w.carried_mass_kg())
                }
                _ => state.joints,
            };
            let Ok(tool) = s.model.fk(
                crate::kin::model::FkMethod::Pox,
                real.as_slice(),
                crate::kin::model::EndPoint::Tool,
            ) else {
                return;
            };
            let events = w.step(&tool, state.gripper);
            if let Err(e) = w.set_arm(&s.model, real.as_slice(), state.gripper) {
                s.log(Level::Warn, "sim", format!("the arm cannot be drawn: {e}"));
            }
            events
        }
        Err(_) => return,
    };
    for e in events {
        let level = match e {
            crate::sim::world::WorldEvent::Collision(_)
            | crate::sim::world::WorldEvent::Missed(_) => Level::Warn,
            _ => Level::Info,
        };
        s.log(level, "sim", e.text());
    }
}

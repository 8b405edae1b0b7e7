//! The station: everything the runtime owns and the script API reaches (through one lock),
//! the arm behind its safety layer, the robot, the virtual or real time, and the log.

pub use super::log_book::LogBook;
use super::log_book::{Level, LogLine};
use super::perception::VisionState;
use super::report::Report;
use super::script_panel::ScriptPanel;
use crate::arm::journal::Journaled;
use crate::arm::safety::SafeArm;
pub use crate::arm::segments::Segment;
use crate::arm::segments::SegmentQueue;
use crate::config::ConfigError;
use crate::kin::RobotModel;
use crate::runtime::job::JobError;
use std::path::PathBuf;
use std::sync::Arc;

/// What a waiting script waits for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wait {
    /// The commanded motion to arrive.
    Motion,
    /// Station time to reach this (s).
    Until(f64),
    /// The gripper's dwell to end.
    Gripper,
    /// The camera thread's frame.
    Camera,
    /// A job on its own thread ([`Station::job`]: a corner search, block detection, a
    /// calibration fit, a report figure).
    Job,
}

/// Defaults for motion commands that do not say.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionDefaults {
    /// Joint speed (rad/s).
    pub speed: f64,
    /// Joint acceleration (rad/s²).
    pub accel: f64,
    /// Cartesian speed of `move_line` (mm/s).
    pub line_speed: f64,
    /// Step of `move_line` (mm).
    pub line_step: f64,
}

impl Default for MotionDefaults {
    fn default() -> Self {
        // The lab's defaults: 20 % of π rad/s, mvacc 10 rad/s².
        MotionDefaults {
            speed: 0.2 * std::f64::consts::PI,
            accel: 10.0,
            line_speed: 50.0,
            line_step: 5.0,
        }
    }
}

/// The shared state.
pub struct Station {
    /// The arm, behind the safety layer (nothing reaches a driver without passing it), its
    /// commands journaled while a session records.
    arm: Journaled<SafeArm>,
    /// The robot.
    model: Arc<RobotModel>,
    /// The workcell: board, tags, cubes, camera (`config/workcell.toml`).
    workcell: Arc<crate::config::workcell::Workcell>,
    /// Station time (s): virtual in the simulator, real on hardware.
    now: f64,
    /// The log: recent lines, and which of them headless output has printed.
    log: LogBook,
    /// Files the running task asked to save and that were not written (a full disk, …).
    lost_writes: Vec<String>,
    /// Where this run's results come from: stamped into every file it writes.
    provenance: Arc<crate::provenance::Stamp>,
    /// What the running script waits for.
    wait: Option<Wait>,
    /// Where `data.load`/`data.save` read and write.
    data_dir: PathBuf,
    /// Defaults for motion.
    motion: MotionDefaults,
    /// Files the script `require`d (watched for reload).
    required: Vec<PathBuf>,
    /// Moves still to start after the current one arrives.
    queue: SegmentQueue,
    /// The keys and values the script shows on the dashboard.
    panel: ScriptPanel,
    /// The camera and what vision knows, if the station has a camera.
    vision: Option<VisionState>,
    /// The competition event running, if any (the `world` ground truth is refused meanwhile).
    event: Option<String>,
    /// What an acceptance check reported: criteria, tables, figures.
    report: Report,
    /// A job started by an API call on its own thread; the task waits for it (Wait::Job).
    job: Option<crate::runtime::job::Job>,
    /// The arm's sag as fitted on this station (`data/sag.json`, from `calib.volume`): what
    /// `kin.fk{compensated}` and `kin.compensate` use. Shared with the kin API.
    aim: Arc<std::sync::Mutex<Option<crate::kin::sag::SagModel>>>,
    /// The depth above the board's range scale fitted with the sag (`sag.json`): every board
    /// depth correction (`calib.fit_depth`) carries it.
    depth_scale: f64,
    /// The simulated workcell's pieces (simulator only; shared with the simulated camera).
    world: Option<Arc<std::sync::Mutex<crate::sim::world::World>>>,
}

impl Station {
    /// Where the fitted sag model (`sag.json`) lives.
    pub fn sag_path(data_dir: &std::path::Path) -> PathBuf {
        data_dir.join("sag.json")
    }

    /// Saves a sag fit as JSON, atomically.
    pub fn save_sag(
        fit: &crate::kin::sag_fit::SagFit,
        path: &std::path::Path,
        stamp: &crate::provenance::Stamp,
    ) -> Result<(), ConfigError> {
        let failed = |e: &dyn std::fmt::Display| ConfigError::Read {
            file: path.to_path_buf(),
            reason: format!("cannot write: {e}"),
        };
        let text = stamp.json_text(fit).map_err(|e| failed(&e))?;
        crate::fsutil::write_atomic(path, text.as_bytes()).map_err(|e| failed(&e))
    }

    /// The sag fit saved at `path` for an arm of `joints` joints, if there is one; an error
    /// naming the file if it does not read or was fitted on another arm.
    pub fn load_sag(
        path: &std::path::Path,
        joints: usize,
    ) -> Result<Option<crate::kin::sag_fit::SagFit>, ConfigError> {
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            file: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        let fit: crate::kin::sag_fit::SagFit =
            serde_json::from_str(&text).map_err(|e| ConfigError::Parse {
                file: path.to_path_buf(),
                message: format!(
                    "not a sag fit ({e}); run scripts/tasks/calibrate_volume.lua again"
                ),
            })?;
        // A hand-edited, damaged or other arm's file must not aim this arm somewhere wild.
        fit.model.check(joints).map_err(|e| ConfigError::Invalid {
            file: path.to_path_buf(),
            key: "model".into(),
            message: format!("{e}: not used; run scripts/tasks/calibrate_volume.lua on this arm"),
        })?;
        if !(fit.depth_scale.is_finite() && fit.depth_scale.abs() <= 0.05) {
            return Err(ConfigError::Invalid {
                file: path.to_path_buf(),
                key: "depth_scale".into(),
                message: format!(
                    "{} is not a calibration (within ±0.05): not used; run scripts/tasks/calibrate_volume.lua again",
                    fit.depth_scale
                ),
            });
        }
        Ok(Some(fit))
    }

    /// A station around an arm in `workcell`.
    pub fn new(
        arm: SafeArm,
        data_dir: PathBuf,
        workcell: Arc<crate::config::workcell::Workcell>,
    ) -> Station {
        let model = arm.model().clone();
        Station {
            arm: Journaled::new(arm),
            model,
            workcell,
            now: 0.0,
            log: LogBook::default(),
            lost_writes: Vec::new(),
            provenance: Arc::new(crate::provenance::Stamp::code()),
            wait: None,
            data_dir,
            motion: MotionDefaults::default(),
            required: Vec::new(),
            queue: SegmentQueue::default(),
            panel: ScriptPanel::default(),
            vision: None,
            event: None,
            report: Report::default(),
            job: None,
            aim: Arc::new(std::sync::Mutex::new(None)),
            depth_scale: 0.0,
            world: None,
        }
    }

    /// Starts `work` on a thread of its own and makes the task wait for it (the API call then
    /// yields, and its result call takes the output with [`Self::take_job`]).
    pub fn start_job(
        &mut self,
        what: &'static str,
        work: impl FnOnce() -> crate::runtime::job::JobOutput + Send + 'static,
    ) -> Result<(), JobError> {
        if let Some(running) = self.job.as_ref().filter(|j| !j.is_finished()) {
            return Err(JobError::Busy {
                what,
                running: running.what(),
            });
        }
        self.job = Some(crate::runtime::job::Job::spawn(what, work)?);
        self.wait = Some(Wait::Job);
        Ok(())
    }

    /// The output of the job the task waited for (`what` names the work in the errors: a
    /// result call without its start, or before the job ended — never a wait with the
    /// station held).
    pub fn take_job(&mut self, what: &str) -> Result<crate::runtime::job::JobOutput, JobError> {
        match self.job.take() {
            None => Err(JobError::NotStarted(what.to_string())),
            Some(job) if !job.is_finished() => {
                self.job = Some(job);
                Err(JobError::StillRunning(what.to_string()))
            }
            Some(job) => job.join(),
        }
    }

    /// The defaults for motion (joint speed and acceleration, a line's speed and step).
    pub fn motion(&self) -> &MotionDefaults {
        &self.motion
    }

    /// Moves the line of `segments` still has to start, in order, after the current one.
    pub fn queue_moves(&mut self, segments: Vec<Segment>) {
        self.queue.replace(segments);
    }

    /// The next queued move, taken off the queue.
    pub fn next_move(&mut self) -> Option<Segment> {
        self.queue.take_next()
    }

    /// Whether moves are queued after the current one.
    pub fn has_queued_moves(&self) -> bool {
        !self.queue.is_empty()
    }

    /// Drops the queued moves (a stop, a new command, the task's end).
    pub fn clear_moves(&mut self) {
        self.queue.clear();
    }

    /// Where this run's results come from (stamped into every file it writes).
    pub fn provenance(&self) -> &Arc<crate::provenance::Stamp> {
        &self.provenance
    }

    /// Sets where this run's results come from.
    pub fn set_provenance(&mut self, stamp: crate::provenance::Stamp) {
        self.provenance = Arc::new(stamp);
    }

    /// The arm, behind the safety layer, its commands journaled while a session records.
    pub fn arm(&self) -> &Journaled<SafeArm> {
        &self.arm
    }

    /// The arm, to command: every command passes the safety layer.
    pub fn arm_mut(&mut self) -> &mut Journaled<SafeArm> {
        &mut self.arm
    }

    /// The robot.
    pub fn model(&self) -> &Arc<RobotModel> {
        &self.model
    }

    /// The workcell: board, tags, cubes, camera (`config/workcell.toml`).
    pub fn workcell(&self) -> &Arc<crate::config::workcell::Workcell> {
        &self.workcell
    }

    /// Station time (s): virtual in the simulator, real on hardware.
    pub fn now(&self) -> f64 {
        self.now
    }

    /// The station's clock moved on to `now` (s); only the runtime's loop moves it.
    pub(crate) fn set_now(&mut self, now: f64) {
        self.now = now;
    }

    /// What the running script waits for, if anything.
    pub fn wait(&self) -> Option<Wait> {
        self.wait
    }

    /// The running script waits for `wait` from now on (None: for nothing).
    pub fn set_wait(&mut self, wait: Option<Wait>) {
        self.wait = wait;
    }

    /// The camera and what vision knows, if the station has a camera.
    pub fn vision(&self) -> Option<&VisionState> {
        self.vision.as_ref()
    }

    /// The camera and what vision knows, to change.
    pub fn vision_mut(&mut self) -> Option<&mut VisionState> {
        self.vision.as_mut()
    }

    /// A camera attached: its perception, and the workcell it looks at.
    pub fn attach_vision(
        &mut self,
        workcell: Arc<crate::config::workcell::Workcell>,
        vision: VisionState,
    ) {
        self.workcell = workcell;
        self.vision = Some(vision);
    }

    /// The camera taken off the station (at the end of a run, to stop its thread).
    pub fn take_vision(&mut self) -> Option<VisionState> {
        self.vision.take()
    }

    /// Where `data.load`/`data.save` read and write, and the calibrations live.
    pub fn data_dir(&self) -> &std::path::Path {
        &self.data_dir
    }

    /// The files the script `require`d (watched for reload).
    pub fn required(&self) -> &[PathBuf] {
        &self.required
    }

    /// Notes a file the script `require`d (once).
    pub fn note_required(&mut self, path: PathBuf) {
        if !self.required.contains(&path) {
            self.required.push(path);
        }
    }

    /// The competition event running, if any.
    pub fn event(&self) -> Option<&str> {
        self.event.as_deref()
    }

    /// Says which competition event runs (`None`: none; the `world` ground truth is refused
    /// while one does).
    pub fn set_event(&mut self, name: Option<String>) {
        self.event = name;
    }

    /// The simulator's pieces, if the station has them.
    pub fn world(&self) -> Option<&Arc<std::sync::Mutex<crate::sim::world::World>>> {
        self.world.as_ref()
    }

    /// Gives the station the simulator's pieces.
    pub fn set_world(&mut self, world: Arc<std::sync::Mutex<crate::sim::world::World>>) {
        self.world = Some(world);
    }

    /// The arm's fitted sag model, shared with the kin API (`None` until fitted or loaded).
    pub fn aim(&self) -> &Arc<std::sync::Mutex<Option<crate::kin::sag::SagModel>>> {
        &self.aim
    }

    /// The fitted sag model, if there is one.
    pub fn sag_model(&self) -> Option<crate::kin::sag::SagModel> {
        self.aim.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Takes a fitted sag model and the depth-above-the-board scale fitted with it (`sag.json`).
    pub fn set_sag(&mut self, model: crate::kin::sag::SagModel, depth_scale: f64) {
        *self.aim.lock().unwrap_or_else(|p| p.into_inner()) = Some(model);
        self.depth_scale = depth_scale;
    }

    /// The depth-above-the-board range scale fitted with the sag (0 without one).
    pub fn depth_scale(&self) -> f64 {
        self.depth_scale
    }

    /// Whether the job the task waits for has ended (true when there is none).
    pub fn job_done(&self) -> bool {
        self.job.as_ref().is_none_or(|j| j.is_finished())
    }

    /// A handle to wait for the running job's end with, if there is one.
    pub fn job_waiter(&self) -> Option<crate::runtime::job::JobWaiter> {
        self.job.as_ref().map(|j| j.waiter())
    }

    /// The job still running, taken from the station (to wait for it at the end).
    pub fn take_running_job(&mut self) -> Option<crate::runtime::job::Job> {
        self.job.take()
    }

    /// Appends a log line (see [`LogBook::push`]), stamped with the station's time.
    pub fn log(&mut self, level: Level, source: impl Into<String>, text: impl Into<String>) {
        self.log.push(self.now, level, source, text);
    }

    /// The keys and values the script shows on the dashboard.
    pub fn panel(&self) -> &ScriptPanel {
        &self.panel
    }

    /// The script's dashboard panel, to change.
    pub fn panel_mut(&mut self) -> &mut ScriptPanel {
        &mut self.panel
    }

    /// What the acceptance check reported so far.
    pub fn report(&self) -> &Report {
        &self.report
    }

    /// The check's report, to add to.
    pub fn report_mut(&mut self) -> &mut Report {
        &mut self.report
    }

    /// The log (the kept lines and the recorder's cursor).
    pub fn log_book(&self) -> &LogBook {
        &self.log
    }

    /// The lines headless output has not printed yet (see [`LogBook::take_unprinted`]).
    pub fn take_unprinted(&mut self) -> Vec<LogLine> {
        self.log.take_unprinted(self.now)
    }

    /// A file the task saved was not written (`why`): said now in the log, and the task cannot
    /// end as finished (see [`Self::take_lost_writes`]).
    pub fn note_lost_write(&mut self, why: String) {
        self.log(Level::Error, "data", format!("not saved: {why}"));
        if self.lost_writes.len() < 100 {
            self.lost_writes.push(why);
        }
    }

    /// The files not written since the last call (a task's start clears them).
    pub fn take_lost_writes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.lost_writes)
    }
}

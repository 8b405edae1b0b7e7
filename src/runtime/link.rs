//! The script's way to the station: one [`Link`] per script host, and a typed [`Handle`] per
//! Lua table that reaches only the components that table works on ([`Motion`] for `arm`,
//! [`Perception`] for `cam`/`calib`/`vision`, [`Clock`] for `time`, …). A handle checks that
//! its task still lives and that this thread is not already inside an API call before it takes
//! the station's lock; the [`Held`] it gives back offers its view's methods and nothing more,
//! so what each table may touch is written here, once, and the compiler holds the API to it.

use crate::arm::journal::Journaled;
use crate::arm::safety::SafeArm;
use crate::config::workcell::Workcell;
use crate::kin::RobotModel;
use crate::kin::sag::SagModel;
use crate::provenance::Stamp;
use crate::runtime::job::{JobError, JobOutput};
use crate::runtime::log_book::Level;
use crate::runtime::perception::VisionState;
use crate::runtime::report::Report;
use crate::runtime::script_panel::ScriptPanel;
use crate::runtime::station::{MotionDefaults, Segment, Station, Wait};
use crate::runtime::task_control::TaskControl;
use crate::sim::world::World;
use std::cell::Cell;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

thread_local! {
    /// True while this thread holds the station for an API call.
    static HOLDS_STATION: Cell<bool> = const { Cell::new(false) };
}

/// Why an API call could not have the station.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The task was ended from outside (e-stop, reload, watchdog).
    #[error("{0}")]
    Aborted(String),
    /// Called from inside another API call (a metamethod or callback of its arguments).
    #[error(
        "an armlab call was made from inside another one (a metamethod such as __index or __len of an argument, or a callback): pass plain values"
    )]
    Reentrant,
    /// A call that moves the arm or waits, made from Lua code that is not the task itself.
    #[error(
        "{0} moves the arm or waits, so only the task itself may call it: not a dash.key handler, an error's __tostring, or a coroutine the script made (there nothing waits for the arm); set a flag there and act on it in the task"
    )]
    OutsideTask(&'static str),
}

/// A script host's way to the station and its task's control; API tables get [`Handle`]s of it.
#[derive(Clone)]
pub struct Link {
    station: Arc<Mutex<Station>>,
    control: Arc<TaskControl>,
}

impl Link {
    /// A link for a host whose tasks `control` governs.
    pub fn new(station: Arc<Mutex<Station>>, control: Arc<TaskControl>) -> Link {
        Link { station, control }
    }

    /// The task's control.
    pub fn control(&self) -> &Arc<TaskControl> {
        &self.control
    }

    /// A handle reaching the components of view `V` only.
    pub fn handle<V>(&self) -> Handle<V> {
        Handle {
            link: self.clone(),
            view: PhantomData,
        }
    }

    /// What every table is built from and that never changes while the host lives: the
    /// robot, the workcell and the shared sag model (taken once, as the tables are installed).
    pub fn fixtures(&self) -> Result<Fixtures, LinkError> {
        // Held, so that the re-entry mark is cleared when it goes.
        let held: Held<'_, Modules> = Held::new(self.lock_any()?);
        let s = &held.station;
        Ok(Fixtures {
            model: s.model().clone(),
            workcell: s.workcell().clone(),
            aim: s.aim().clone(),
        })
    }

    /// The station's lock, marked as held by this thread: only ever wrapped at once in a
    /// [`Held`], whose drop clears the mark.
    fn lock(&self) -> Result<MutexGuard<'_, Station>, LinkError> {
        if let Some(why) = self.control.abort_reason() {
            return Err(LinkError::Aborted(why));
        }
        self.lock_any()
    }

    fn lock_any(&self) -> Result<MutexGuard<'_, Station>, LinkError> {
        if HOLDS_STATION.with(|h| h.get()) {
            return Err(LinkError::Reentrant);
        }
        let guard = self.station.lock().unwrap_or_else(|p| p.into_inner());
        HOLDS_STATION.with(|h| h.set(true));
        Ok(guard)
    }
}

/// The unchanging parts a host's tables are built from ([`Link::fixtures`]).
pub struct Fixtures {
    model: Arc<RobotModel>,
    workcell: Arc<Workcell>,
    aim: Arc<Mutex<Option<SagModel>>>,
}

impl Fixtures {
    /// The robot.
    pub fn model(&self) -> &Arc<RobotModel> {
        &self.model
    }

    /// The workcell.
    pub fn workcell(&self) -> &Arc<Workcell> {
        &self.workcell
    }

    /// The fitted sag model, shared with the station (`kin.fk{compensated}` reads it).
    pub fn aim(&self) -> &Arc<Mutex<Option<SagModel>>> {
        &self.aim
    }
}

/// A Lua table's way to the components of view `V`.
pub struct Handle<V> {
    link: Link,
    view: PhantomData<fn() -> V>,
}

impl<V> Clone for Handle<V> {
    fn clone(&self) -> Self {
        self.link.handle()
    }
}

impl<V> Handle<V> {
    /// The view for one API call. Refused when the task was aborted or when this thread
    /// already holds the station; a poisoned lock is taken anyway (the state stays usable).
    pub fn lock(&self) -> Result<Held<'_, V>, LinkError> {
        Ok(Held::new(self.link.lock()?))
    }

    /// The view for a call that moves the arm or waits (`what`, e.g. `"arm.move_j"`), made
    /// from the Lua thread at `thread` (its address): as [`Self::lock`], and refused unless
    /// that is the task's own coroutine resumed by the runtime — the only place where the
    /// runtime then waits for the motion.
    pub fn lock_for_task(
        &self,
        thread: *const std::ffi::c_void,
        what: &'static str,
    ) -> Result<Held<'_, V>, LinkError> {
        if let Some(why) = self.link.control.abort_reason() {
            return Err(LinkError::Aborted(why));
        }
        if !self.link.control.is_task(thread) {
            return Err(LinkError::OutsideTask(what));
        }
        Ok(Held::new(self.link.lock_any()?))
    }

    /// The view without the task check (for logging from outside a task, e.g. `print` in a
    /// key handler); still refuses re-entry.
    pub fn lock_any(&self) -> Result<Held<'_, V>, LinkError> {
        Ok(Held::new(self.link.lock_any()?))
    }

    /// The task's control.
    pub fn control(&self) -> &Arc<TaskControl> {
        &self.link.control
    }
}

/// The station held for one API call, seen through view `V`.
pub struct Held<'a, V> {
    station: MutexGuard<'a, Station>,
    view: PhantomData<fn() -> V>,
}

impl<'a, V> Held<'a, V> {
    fn new(station: MutexGuard<'a, Station>) -> Self {
        Held {
            station,
            view: PhantomData,
        }
    }
}

impl<V> Drop for Held<'_, V> {
    fn drop(&mut self) {
        HOLDS_STATION.with(|h| h.set(false));
    }
}

/// `arm`: the safe arm, its queued moves, the motion defaults and the sag model it aims with.
pub enum Motion {}
/// `cam`, `calib`, `vision` and `calib.volume`: the camera and what vision knows, its jobs
/// and the files they write.
pub enum Perception {}
/// `time`: the station's clock and waiting on it.
pub enum Clock {}
/// `log` and `print`: the log.
pub enum Logging {}
/// `dash`: the script's dashboard panel.
pub enum Panel {}
/// `data`: the station's data folder and the writes that were lost.
pub enum Files {}
/// `check`: the check's report, its figures' jobs and files.
pub enum Checks {}
/// `world`: the simulator's ground truth (refused while an event runs).
pub enum Truth {}
/// `require`: the modules the script loaded (watched for reload).
pub enum Modules {}

/// Gives the views listed the methods in the block, each passed on to the station.
macro_rules! give {
    ([$($view:ty),+] $methods:tt) => {
        $(impl Held<'_, $view> $methods)+
    };
}

give!([Motion, Perception, Clock] {
    /// Station time (s).
    pub fn now(&self) -> f64 {
        self.station.now()
    }

    /// Says what the running script now waits for.
    pub fn set_wait(&mut self, wait: Option<Wait>) {
        self.station.set_wait(wait);
    }
});

give!([Motion, Perception] {
    /// The robot.
    pub fn model(&self) -> &Arc<RobotModel> {
        self.station.model()
    }
});

give!([Perception, Checks, Logging] {
    /// Adds a line to the log at the station's time.
    pub fn log(&mut self, level: Level, source: impl Into<String>, text: impl Into<String>) {
        self.station.log(level, source, text);
    }
});

give!([Perception, Checks, Files, Truth] {
    /// Where the station's data files are.
    pub fn data_dir(&self) -> &Path {
        self.station.data_dir()
    }
});

give!([Perception, Files] {
    /// Where this run's results come from (stamped into every file it writes).
    pub fn provenance(&self) -> &Arc<Stamp> {
        self.station.provenance()
    }

    /// A file the task asked to save was not written (`why`): logged and kept for the end.
    pub fn note_lost_write(&mut self, why: String) {
        self.station.note_lost_write(why);
    }
});

give!([Perception, Checks] {
    /// Starts `work` on its own thread; the task waits for it.
    pub fn start_job(
        &mut self,
        what: &'static str,
        work: impl FnOnce() -> JobOutput + Send + 'static,
    ) -> Result<(), JobError> {
        self.station.start_job(what, work)
    }

    /// The output of the job that ended (`what` names it in errors).
    pub fn take_job(&mut self, what: &str) -> Result<JobOutput, JobError> {
        self.station.take_job(what)
    }
});

give!([Motion] {
    /// The arm, behind the safety layer.
    pub fn arm(&self) -> &Journaled<SafeArm> {
        self.station.arm()
    }

    /// The arm, to command: every command passes the safety layer.
    pub fn arm_mut(&mut self) -> &mut Journaled<SafeArm> {
        self.station.arm_mut()
    }

    /// Defaults for motion.
    pub fn motion(&self) -> &MotionDefaults {
        self.station.motion()
    }

    /// Queues the moves of a line that start after the current one, in order.
    pub fn queue_moves(&mut self, segments: Vec<Segment>) {
        self.station.queue_moves(segments);
    }

    /// The next queued move, taken off the queue.
    pub fn next_move(&mut self) -> Option<Segment> {
        self.station.next_move()
    }

    /// Drops the queued moves.
    pub fn clear_moves(&mut self) {
        self.station.clear_moves();
    }

    /// The fitted sag model, if there is one.
    pub fn sag_model(&self) -> Option<SagModel> {
        self.station.sag_model()
    }
});

give!([Perception] {
    /// Whether the arm is moving or has moves queued: frames taken now show it on its way.
    pub fn arm_moving(&self) -> bool {
        crate::arm::Arm::state(self.station.arm()).moving || self.station.has_queued_moves()
    }

    /// The camera and what vision knows, if the station has a camera.
    pub fn vision(&self) -> Option<&VisionState> {
        self.station.vision()
    }

    /// The camera and what vision knows, to change.
    pub fn vision_mut(&mut self) -> Option<&mut VisionState> {
        self.station.vision_mut()
    }

    /// The depth-above-the-board scale fitted with the sag model.
    pub fn depth_scale(&self) -> f64 {
        self.station.depth_scale()
    }

    /// Takes a fitted sag model and the depth scale fitted with it.
    pub fn set_sag(&mut self, model: SagModel, depth_scale: f64) {
        self.station.set_sag(model, depth_scale);
    }
});

give!([Panel] {
    /// The keys and values the script shows on the dashboard.
    pub fn panel(&self) -> &ScriptPanel {
        self.station.panel()
    }

    /// The script's dashboard panel, to change.
    pub fn panel_mut(&mut self) -> &mut ScriptPanel {
        self.station.panel_mut()
    }
});

give!([Checks] {
    /// What the acceptance check reported so far.
    pub fn report(&self) -> &Report {
        self.station.report()
    }

    /// The check's report, to add to.
    pub fn report_mut(&mut self) -> &mut Report {
        self.station.report_mut()
    }
});

give!([Truth] {
    /// The competition event running, if any.
    pub fn event(&self) -> Option<&str> {
        self.station.event()
    }

    /// The workcell.
    pub fn workcell(&self) -> &Arc<Workcell> {
        self.station.workcell()
    }

    /// The simulator's pieces, if the station simulates them.
    pub fn world(&self) -> Option<&Arc<Mutex<World>>> {
        self.station.world()
    }
});

give!([Modules] {
    /// The script `require`d the file at `path` (watched for reload).
    pub fn note_required(&mut self, path: PathBuf) {
        self.station.note_required(path);
    }
});

//! The e-stop line: the one way a key, an attached client or a fault stops the arm, callable
//! from any thread. It goes to the driver through the arm's own stop handle (never through the
//! station's lock, which a script's API call may hold) and aborts the running task's Lua at
//! once; the runtime is told afterwards on its event channel and ends the task.

use super::Event;
use super::exit_code::Signal;
use crate::arm::{StopHandle, StopOutcome};
use crate::script::control::TaskControl;
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};

/// Shared by the dashboard's input thread, the attach server and the runtime.
pub struct EstopLine {
    arm: Option<StopHandle>,
    task: Mutex<Arc<TaskControl>>,
    events: Mutex<Sender<Event>>,
}

impl EstopLine {
    /// A line to `arm` (if the driver has a stop handle) that tells the runtime on `events`.
    pub fn new(arm: Option<StopHandle>, events: Sender<Event>) -> Arc<EstopLine> {
        Arc::new(EstopLine {
            arm,
            task: Mutex::new(TaskControl::new()),
            events: Mutex::new(events),
        })
    }

    /// Points the line at the task control of the script version now loaded.
    pub fn set_task(&self, control: Arc<TaskControl>) {
        *self.task.lock().unwrap_or_else(|p| p.into_inner()) = control;
    }

    /// Stops the arm now and ends the task; `why` is logged by the runtime.
    pub fn trip(&self, why: &str) {
        // The arm first: nothing below may delay it.
        if let Some(arm) = &self.arm {
            arm.stop();
        }
        self.task
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .stop(why);
        let _ = self
            .events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .send(Event::Estop(why.to_string()));
    }

    /// What became of the arm's last stop (none: the arm has no stop line of its own).
    pub fn stop_outcome(&self) -> StopOutcome {
        self.arm.as_ref().map_or(StopOutcome::None, |a| a.outcome())
    }

    /// Asks the runtime to quit because of `sig` (after [`EstopLine::trip`]).
    pub fn quit(&self, sig: Signal) {
        let _ = self
            .events
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .send(Event::Quit(sig));
    }
}

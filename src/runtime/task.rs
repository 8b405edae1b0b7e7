//! The task on the Lua thread: starting it, resuming it when what it waits for is done,
//! ending it (finished, failed, stopped), the dashboard keys it registered, and the e-stop.

use super::*;
use crate::script::failure::Failure;

impl Runtime {
    /// Starts (or restarts) the task of the current version. A running task is stopped first.
    pub fn start(&mut self) {
        if self.task_running {
            self.end_task(TaskStatus::Stopped("restarted".into()));
        }
        // A version saved while the task ran is the one that starts now.
        if !self.adopt_waiting() {
            return;
        }
        {
            let mut s = lock(&self.station);
            s.panel_mut().clear();
            s.arm_mut().acknowledge();
            s.take_lost_writes();
        }
        let robot = lock(&self.station).model().name().to_string();
        let mut args = self.opts.args.clone();
        args.entry("seed".into())
            .or_insert_with(|| self.opts.seed.to_string());
        match self.start_on_thread(|t, generation| t.start(args, generation, &robot)) {
            Ok(()) => {
                self.task_running = true;
                self.status = TaskStatus::Running;
                self.changed_on_disk = false;
                let mut s = lock(&self.station);
                let now = s.now();
                s.set_wait(Some(Wait::Until(now)));
                s.log(
                    Level::Info,
                    "runtime",
                    format!("task started (version {})", self.generation),
                );
                drop(s);
                // Modules a task requires as it starts are saved with the session too.
                self.save_scripts();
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
            s.clear_moves();
            s.arm_mut().stop();
            s.log(Level::Warn, "runtime", format!("STOP: {why}"));
        }
        let now = self.now();
        self.note_event(now, "estop", why);
        if self.task_running {
            self.end_task(TaskStatus::Stopped(why.to_string()));
        }
    }

    /// The Lua thread, idle: a thread still busy (its task was ended and it has not come back)
    /// is abandoned and the script loaded again on a new one.
    pub(super) fn idle_script(&mut self) -> Result<&mut ScriptThread, ScriptError> {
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
    pub(super) fn install_script(
        &mut self,
        host: ScriptHost,
    ) -> Result<&mut ScriptThread, ScriptError> {
        let control = host.control().clone();
        let thread = ScriptThread::spawn(host)?;
        if let Some(old) = self.script.take() {
            old.control().abort("the script changed on disk");
        }
        self.estop_line.set_task(control);
        Ok(self.script.insert(thread))
    }

    /// True while a resume or key handler sent to the Lua thread has not answered.
    pub(super) fn awaiting(&self) -> bool {
        self.script.as_ref().is_some_and(|t| !t.is_idle())
    }

    /// Gives up on a Lua thread that does not answer: its control stays aborted (it can never
    /// command anything again) and it ends whenever its Lua code returns.
    pub(super) fn abandon_script(&mut self) {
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
    pub(super) fn start_on_thread(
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

    pub(super) fn end_task(&mut self, status: TaskStatus) {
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
        s.set_wait(None);
        // Nothing from the ended task may keep the arm moving.
        if s.arm().state().moving || s.has_queued_moves() {
            s.clear_moves();
            s.arm_mut().stop();
        }
        drop(s);
        self.status = status;
    }

    pub(super) fn fail(&mut self, e: ScriptError) {
        {
            let mut s = lock(&self.station);
            s.clear_moves();
            s.arm_mut().stop();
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

    /// Sends the next queued script key to an idle Lua thread.
    pub(super) fn run_queued_key(&mut self) {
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
    pub(super) fn take_reply(&mut self, wait: Duration) {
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

    /// Sends the task what it waited for and waits a slice for it to yield again.
    pub(super) fn resume(&mut self, result: Result<(), Failure>) {
        if !self.task_running {
            return;
        }
        lock(&self.station).set_wait(None);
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
    pub(super) fn resumed(&mut self, r: Result<Step, ScriptError>) {
        if !self.task_running {
            return;
        }
        match r {
            Ok(Step::Yielded) => {
                let mut s = lock(&self.station);
                if s.wait().is_none() {
                    // A bare coroutine.yield(): go on next tick.
                    let now = s.now();
                    s.set_wait(Some(Wait::Until(now)));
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

//! One tick of station time: events, the file watcher, the clock, the arm, the world, and
//! the resume of the script when what it waits for has come.

use super::*;
use crate::script::failure::{Failure, Kind};

impl Runtime {
    /// One tick: events, reload, clock, arm, script.
    pub fn step(&mut self) {
        self.step_station();
        self.watch_stop();
        self.record_tick();
    }

    /// One step: events, reloads, the script, and a tick of station time when it is due.
    pub(super) fn step_station(&mut self) {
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
            s.set_now(now);
            s.arm_mut().tick(now);
            if let Some(v) = s.vision() {
                v.worker().set_state(now, s.arm().state().joints);
            }
            for note in s.arm_mut().inner_mut().take_notes() {
                s.log(Level::Warn, "safety", note);
            }
            step_world(&mut s);
            // One reading of the arm for both questions: a driver thread may change it between
            // two readings (a lost connection also ends the pending move).
            let state = s.arm().state();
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
    /// never runs and so neither the watchdog nor an abort can reach it: its CPU time grows
    /// while its heartbeat stands still. The last line of defence: the one such function known
    /// (Lua's backtracking pattern matcher) is replaced by one that checks the watchdog
    /// ([`crate::script::pattern`]). The thread is abandoned (it can never command anything
    /// again) and the task fails with what happened.
    pub(super) fn watch_for_stuck(&mut self) {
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
                        "the script spent {:.1} s of CPU inside a Lua library function without coming back; the task was ended and its thread abandoned (it keeps a core busy until armlab exits)",
                        stuck.as_secs_f64()
                    )));
                }
            }
            _ => self.last_beat = Some((beat, cpu)),
        }
    }

    /// Waits a slice for the job or the frame the task waits for, without the station's lock
    /// (so the dashboard and the attach server are answered meanwhile); whether it came.
    pub(super) fn waited_off_lock(&self) -> bool {
        enum Off {
            Job(job::JobWaiter),
            Frame(vision_worker::FrameWaiter),
        }
        let off = {
            let s = lock(&self.station);
            match s.wait() {
                Some(Wait::Job) => s.job_waiter().map(Off::Job),
                Some(Wait::Camera) => s.vision().and_then(|v| v.worker().waiter()).map(Off::Frame),
                _ => None,
            }
        };
        match off {
            None => true,
            Some(Off::Job(j)) => j.wait(SCRIPT_SLICE),
            Some(Off::Frame(f)) => f.wait(SCRIPT_SLICE),
        }
    }

    /// Whether the waiting task can go on, and with what result.
    pub(super) fn ready(
        &self,
        s: &mut Station,
        state: &crate::arm::ArmState,
    ) -> Option<Result<(), Failure>> {
        if !self.task_running || self.awaiting() {
            return None;
        }
        if self.status == TaskStatus::Paused {
            return None;
        }
        match s.wait() {
            None => Some(Ok(())),
            Some(Wait::Until(t)) => (s.now() >= t - 1e-12).then_some(Ok(())),
            Some(Wait::Gripper) => (state.gripper != GripperState::Moving).then_some(Ok(())),
            // On the virtual clock `step` has waited for the job before the tick (time stands
            // still meanwhile); on the real clock the station lives on until it ends.
            Some(Wait::Job) => s.job_done().then_some(Ok(())),
            Some(Wait::Camera) => {
                let v = s.vision_mut()?;
                // On the virtual clock a frame takes one tick whatever the render costs, so
                // runs stay deterministic; on the real clock the station lives on meanwhile.
                let answer = if self.opts.pace == Pace::Max {
                    Some(v.worker_mut().wait())
                } else {
                    v.worker_mut().poll()
                };
                match answer? {
                    Ok(c) => {
                        v.install(c);
                        Some(Ok(()))
                    }
                    Err(e) => Some(Err(Failure::new(Kind::Camera, e))),
                }
            }
            Some(Wait::Motion) => {
                if state.moving {
                    return None;
                }
                if state.mode == ArmMode::Stopped && s.has_queued_moves() {
                    s.clear_moves();
                    return Some(Err(Failure::new(
                        Kind::Controller,
                        "the arm was stopped before the move ended",
                    )));
                }
                if let Some(next) = s.next_move() {
                    return match s
                        .arm_mut()
                        .move_joints(&next.target, next.speed, next.accel)
                    {
                        Ok(()) => None,
                        Err(e) => {
                            s.clear_moves();
                            Some(Err(Failure::new(Kind::Controller, e.to_string())))
                        }
                    };
                }
                Some(Ok(()))
            }
        }
    }
}

/// Moves the simulator's pieces with the gripper and logs what happened to them.
fn step_world(s: &mut Station) {
    let Some(world) = s.world().cloned() else {
        return;
    };
    let state = s.arm().state();
    let sag = s.workcell().sag;
    let (events, drawn) = match world.lock() {
        Ok(mut w) => w.follow_arm(s.model(), &state.joints, state.gripper, sag),
        Err(_) => return,
    };
    if let Err(e) = drawn {
        s.log(Level::Warn, "sim", format!("the arm cannot be drawn: {e}"));
    }
    for e in events {
        let level = match e {
            crate::sim::world::WorldEvent::Collision(_)
            | crate::sim::world::WorldEvent::Missed(_) => Level::Warn,
            _ => Level::Info,
        };
        s.log(level, "sim", e.text());
    }
}

//! What stops a task from outside and what the watchdog reads about it: the abort flag (set by
//! the e-stop, a reload or the watchdog, never cleared while the task lives), the Lua thread's
//! heartbeat and CPU clock, and which coroutine the runtime is resuming (only that one may move
//! the arm or wait). Shared between the runtime, the e-stop line and a script host's Lua thread.

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Shared between the runtime, the e-stop line and a script host's Lua thread.
#[derive(Debug, Default)]
pub struct TaskControl {
    aborted: AtomicBool,
    /// The abort came from the e-stop line (a key, a client, a signal, a fault), not from the
    /// watchdog: the task was stopped, it did not fail.
    stopped: AtomicBool,
    reason: Mutex<Option<String>>,
    /// Bumped by the VM's instruction hook and at each API call's start and end: while Lua
    /// code runs it moves; stuck inside a C library function (a backtracking string pattern)
    /// it does not.
    heartbeat: AtomicU64,
    /// API calls under way on the Lua thread (long ones legitimately leave the heartbeat still).
    in_api: AtomicU32,
    /// The Lua thread's CPU clock (`pthread_getcpuclockid`), once it has registered.
    cpu_clock: Mutex<Option<libc::clockid_t>>,
    /// The task's coroutine (its Lua thread's address) while the runtime resumes it, else 0:
    /// only code running there may move the arm or wait (see [`crate::runtime::link::Handle::lock_for_task`]).
    resumed_task: AtomicUsize,
}

impl TaskControl {
    /// A control with nothing aborted.
    pub fn new() -> Arc<TaskControl> {
        Arc::new(TaskControl::default())
    }

    /// Ends the running task: from now on every VM step and every API call of it raises
    /// `why` (the first reason given is kept), however the script catches errors.
    pub fn abort(&self, why: &str) {
        if let Ok(mut r) = self.reason.lock()
            && r.is_none()
        {
            *r = Some(why.to_string());
        }
        self.aborted.store(true, Ordering::SeqCst);
    }

    /// Ends the running task as [`TaskControl::abort`] does, for a stop from outside: the
    /// error the script then raises is the stop, not a failure of its own.
    pub fn stop(&self, why: &str) {
        self.stopped.store(true, Ordering::SeqCst);
        self.abort(why);
    }

    /// Why the task was stopped from outside, if it was ([`TaskControl::stop`]).
    pub fn stop_reason(&self) -> Option<String> {
        if self.stopped.load(Ordering::SeqCst) {
            self.abort_reason()
        } else {
            None
        }
    }

    /// True once [`TaskControl::abort`] was called for the current task.
    pub fn is_aborted(&self) -> bool {
        self.aborted.load(Ordering::SeqCst)
    }

    /// Why the task was aborted, if it was.
    pub fn abort_reason(&self) -> Option<String> {
        self.is_aborted().then(|| {
            self.reason
                .lock()
                .ok()
                .and_then(|r| r.clone())
                .unwrap_or_else(|| "the task was stopped".to_string())
        })
    }

    /// A sign of life from the VM (the instruction hook) or an API call.
    pub fn beat(&self) {
        self.heartbeat.fetch_add(1, Ordering::Relaxed);
    }

    /// The signs of life so far.
    pub fn heartbeat(&self) -> u64 {
        self.heartbeat.load(Ordering::Relaxed)
    }

    /// Whether the Lua thread is inside an API call now.
    pub fn in_api(&self) -> bool {
        self.in_api.load(Ordering::Relaxed) > 0
    }

    /// An outermost API call starts (`entering`) or ends on the Lua thread: a sign of life
    /// either way.
    pub fn note_api(&self, entering: bool) {
        if entering {
            self.in_api.fetch_add(1, Ordering::Relaxed);
        } else {
            self.in_api.fetch_sub(1, Ordering::Relaxed);
        }
        self.beat();
    }

    /// Called on the Lua thread as it starts: keeps its CPU clock, for [`Self::lua_cpu`].
    pub fn register_cpu_clock(&self) {
        let mut clock: libc::clockid_t = 0;
        // SAFETY: pthread_self() is this live thread; clock is a valid out-pointer.
        let ok = unsafe { libc::pthread_getcpuclockid(libc::pthread_self(), &mut clock) } == 0;
        if let Ok(mut c) = self.cpu_clock.lock() {
            *c = ok.then_some(clock);
        }
    }

    /// CPU time the Lua thread has used, read from another thread; `None` before it registered
    /// (or once it has ended and its clock is gone).
    pub fn lua_cpu(&self) -> Option<Duration> {
        let clock = (*self.cpu_clock.lock().ok()?)?;
        clock_ns(clock).map(Duration::from_nanos)
    }

    /// Marks the task coroutine at `thread` (its address) as resumed by the runtime, until
    /// [`Self::leave_task`].
    pub fn enter_task(&self, thread: *const std::ffi::c_void) {
        self.resumed_task.store(thread as usize, Ordering::SeqCst);
    }

    /// Marks the end of the runtime's resume of the task.
    pub fn leave_task(&self) {
        self.resumed_task.store(0, Ordering::SeqCst);
    }

    /// Whether Lua code on `thread` (its address) is the task itself, resumed by the runtime.
    pub fn is_task(&self, thread: *const std::ffi::c_void) -> bool {
        let t = self.resumed_task.load(Ordering::SeqCst);
        t != 0 && t == thread as usize
    }

    /// Clears the flag for a new task (only while no Lua code of this host runs).
    pub fn reset(&self) {
        if let Ok(mut r) = self.reason.lock() {
            *r = None;
        }
        self.aborted.store(false, Ordering::SeqCst);
        self.stopped.store(false, Ordering::SeqCst);
    }
}

/// `clock`'s time (ns), or `None` if the clock cannot be read (a thread's clock once the
/// thread has ended).
pub fn clock_ns(clock: libc::clockid_t) -> Option<u64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer; a stale clock id
    // gives an error, not UB.
    let rc = unsafe { libc::clock_gettime(clock, &mut ts) };
    (rc == 0).then(|| {
        (ts.tv_sec as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(ts.tv_nsec as u64)
    })
}

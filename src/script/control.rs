//! What stops a script from outside and what the watchdog measures: the task's abort flag (set
//! by the e-stop, a reload or the watchdog, never cleared while the task lives), the Lua
//! thread's CPU time spent in the VM (time inside API calls is not the script's), and the
//! guard that refuses an API call made while another one holds the station (a metamethod or
//! callback reached from inside an API call), which would otherwise deadlock on the lock.

use crate::runtime::station::Station;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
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
    /// only code running there may move the arm or wait (see [`Link::lock_in_task`]).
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

    /// Called on the Lua thread as it starts: its CPU clock, for [`Self::lua_cpu`], and this
    /// control as the one its API calls report to.
    pub fn register_lua_thread(self: &Arc<Self>) {
        let mut clock: libc::clockid_t = 0;
        // SAFETY: pthread_self() is this live thread; clock is a valid out-pointer.
        let ok = unsafe { libc::pthread_getcpuclockid(libc::pthread_self(), &mut clock) } == 0;
        if let Ok(mut c) = self.cpu_clock.lock() {
            *c = ok.then_some(clock);
        }
        THREAD_CONTROL.with(|t| *t.borrow_mut() = Some(self.clone()));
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

/// CPU time this thread has used (ns), from `CLOCK_THREAD_CPUTIME_ID`: unlike wall time it does
/// not grow while other processes have the CPU, so a busy machine never trips the watchdog.
pub fn thread_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID).unwrap_or(0)
}

/// `clock`'s time (ns), or `None` if the clock cannot be read (a thread's clock once the
/// thread has ended).
fn clock_ns(clock: libc::clockid_t) -> Option<u64> {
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

/// A cheap monotonic clock (ns) for timing API calls: `CLOCK_MONOTONIC_COARSE` is read from
/// the vDSO in a few ns (a precise clock costs ~25 ns a read, paid twice on every API call).
/// Its ticks are a few ms, but a call's measured length is right on average whatever its
/// phase against them, so the sum over many calls is right and one long call is off by at most
/// a tick.
fn coarse_ns() -> u64 {
    clock_ns(libc::CLOCK_MONOTONIC_COARSE).unwrap_or(0)
}

thread_local! {
    /// Depth of API calls on this thread (only the outermost one is timed).
    static API_DEPTH: Cell<u32> = const { Cell::new(0) };
    /// Wall time spent inside API calls on this thread (ns), since the thread started.
    static API_NS: Cell<u64> = const { Cell::new(0) };
    /// True while this thread holds the station for an API call.
    static HOLDS_STATION: Cell<bool> = const { Cell::new(false) };
    /// When the outermost API call running on this thread began ([`coarse_ns`]; Lua code run
    /// from inside it, a metamethod or callback, is timed against the budget by this).
    static API_SINCE: Cell<Option<u64>> = const { Cell::new(None) };
    /// The VM clock of the resume running on this thread.
    static RESUMED: Cell<Option<VmClock>> = const { Cell::new(None) };
    /// The control of the Lua thread's host (set by [`TaskControl::register_lua_thread`]).
    static THREAD_CONTROL: std::cell::RefCell<Option<Arc<TaskControl>>> = const { std::cell::RefCell::new(None) };
}

/// Tells this thread's control that an outermost API call starts (`+1`) or ends (`-1`).
fn report_api(entering: bool) {
    THREAD_CONTROL.with(|t| {
        if let Some(c) = t.borrow().as_ref() {
            if entering {
                c.in_api.fetch_add(1, Ordering::Relaxed);
            } else {
                c.in_api.fetch_sub(1, Ordering::Relaxed);
            }
            c.beat();
        }
    });
}

/// Times one API call: the watchdog subtracts this from the Lua thread's CPU time. Wall time
/// is used here because it is cheap to read; on average it is never less than the call's CPU
/// time, so the subtraction can only favour the script.
pub struct ApiCall {
    /// The outermost call on this thread (the one that is timed).
    outer: bool,
}

impl ApiCall {
    /// Marks the start of an API call.
    pub fn enter() -> ApiCall {
        let outer = API_DEPTH.with(|d| {
            let v = d.get();
            d.set(v + 1);
            v == 0
        });
        if outer {
            API_SINCE.with(|a| a.set(Some(coarse_ns())));
            report_api(true);
        }
        ApiCall { outer }
    }
}

impl Drop for ApiCall {
    fn drop(&mut self) {
        API_DEPTH.with(|d| d.set(d.get().saturating_sub(1)));
        if self.outer {
            report_api(false);
            if let Some(t0) = API_SINCE.with(|a| a.take()) {
                let ns = coarse_ns().saturating_sub(t0);
                API_NS.with(|a| a.set(a.get().saturating_add(ns)));
            }
        }
    }
}

/// Wall time this thread has spent inside API calls (ns).
pub fn api_ns() -> u64 {
    API_NS.with(|a| a.get())
}

/// The script's own CPU time since a resume began: the thread's CPU time less the time inside
/// API calls.
#[derive(Clone, Copy, Debug)]
pub struct VmClock {
    cpu0: u64,
    api0: u64,
}

impl VmClock {
    /// Starts counting now (on the Lua thread).
    pub fn start() -> VmClock {
        VmClock {
            cpu0: thread_cpu_ns(),
            api0: api_ns(),
        }
    }

    /// VM time since [`VmClock::start`] (call on the same thread).
    pub fn elapsed(&self) -> Duration {
        let cpu = thread_cpu_ns().saturating_sub(self.cpu0);
        let api = api_ns().saturating_sub(self.api0);
        Duration::from_nanos(cpu.saturating_sub(api))
    }
}

/// Marks the start of a resume on this (the Lua) thread: the watchdog's clock starts.
pub fn begin_resume() {
    RESUMED.with(|r| r.set(Some(VmClock::start())));
}

/// Marks the end of a resume.
pub fn end_resume() {
    RESUMED.with(|r| r.set(None));
}

/// How long the script has run in the VM since the current resume began, and, when Lua code
/// runs inside an API call (a metamethod or callback), how long that call has lasted; `None`
/// outside a resume.
pub fn vm_time() -> Option<(Duration, Option<Duration>)> {
    let clock = RESUMED.with(|r| r.get())?;
    let inside = API_SINCE
        .with(|a| a.get())
        .map(|t| Duration::from_nanos(coarse_ns().saturating_sub(t)));
    Some((clock.elapsed(), inside))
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

/// The script's way to the station: checks that its task still lives and that this thread is
/// not already inside an API call before taking the lock.
#[derive(Clone)]
pub struct Link {
    station: Arc<Mutex<Station>>,
    control: Arc<TaskControl>,
}

/// The station, held for one API call.
pub struct StationGuard<'a> {
    guard: MutexGuard<'a, Station>,
}

impl std::ops::Deref for StationGuard<'_> {
    type Target = Station;
    fn deref(&self) -> &Station {
        &self.guard
    }
}

impl std::ops::DerefMut for StationGuard<'_> {
    fn deref_mut(&mut self) -> &mut Station {
        &mut self.guard
    }
}

impl Drop for StationGuard<'_> {
    fn drop(&mut self) {
        HOLDS_STATION.with(|h| h.set(false));
    }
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

    /// The station for one API call. Refused when the task was aborted or when this thread
    /// already holds it; a poisoned lock is taken anyway (the state stays usable).
    pub fn lock(&self) -> Result<StationGuard<'_>, LinkError> {
        if let Some(why) = self.control.abort_reason() {
            return Err(LinkError::Aborted(why));
        }
        self.lock_any()
    }

    /// The station for a call that moves the arm or waits (`what`, e.g. `"arm.move_j"`): as
    /// [`Self::lock`], and refused unless the calling Lua thread is the task's own coroutine
    /// resumed by the runtime — the only place where the runtime then waits for the motion.
    pub fn lock_in_task(
        &self,
        lua: &mlua::Lua,
        what: &'static str,
    ) -> Result<StationGuard<'_>, LinkError> {
        if let Some(why) = self.control.abort_reason() {
            return Err(LinkError::Aborted(why));
        }
        if !self.control.is_task(lua.current_thread().to_pointer()) {
            return Err(LinkError::OutsideTask(what));
        }
        self.lock_any()
    }

    /// The station without the task check (for logging from outside a task, e.g. `print`
    /// in a key handler); still refuses re-entry.
    pub fn lock_any(&self) -> Result<StationGuard<'_>, LinkError> {
        if HOLDS_STATION.with(|h| h.get()) {
            return Err(LinkError::Reentrant);
        }
        let guard = self.station.lock().unwrap_or_else(|p| p.into_inner());
        HOLDS_STATION.with(|h| h.set(true));
        Ok(StationGuard { guard })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn abort_keeps_the_first_reason_until_reset() {
        let c = TaskControl::new();
        assert!(!c.is_aborted());
        c.abort("e-stop key");
        c.abort("reload");
        assert!(c.is_aborted());
        assert_eq!(c.abort_reason().as_deref(), Some("e-stop key"));
        c.reset();
        assert!(!c.is_aborted());
        assert_eq!(c.abort_reason(), None);
    }

    #[test]
    fn api_time_is_not_vm_time() {
        // Work measured in this thread's CPU time, not wall time: on a loaded machine a 30 ms
        // wall-clock loop may get a few ms of CPU, and the VM clock counts CPU.
        let spin_cpu = |ms: u64| {
            let t0 = thread_cpu_ns();
            let mut x = 0u64;
            while thread_cpu_ns().saturating_sub(t0) < ms * 1_000_000 {
                x = x.wrapping_add(1);
            }
            std::hint::black_box(x);
        };
        let clock = VmClock::start();
        {
            let _call = ApiCall::enter();
            spin_cpu(30);
        }
        // Inside an API call: not the script's time (the API clock is coarse, a few ms).
        assert!(
            clock.elapsed() < Duration::from_millis(10),
            "{:?}",
            clock.elapsed()
        );
        // Outside one: the script's time. A fresh clock: the one above may hold credit, as the
        // API's wall time on a loaded machine exceeds the CPU it took (which favours the
        // script, by design: see ApiCall).
        let clock = VmClock::start();
        spin_cpu(30);
        assert!(
            clock.elapsed() >= Duration::from_millis(20),
            "{:?}",
            clock.elapsed()
        );
    }
}

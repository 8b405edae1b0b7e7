//! What the watchdog measures on the Lua thread: its CPU time spent in the VM (time inside API
//! calls is not the script's), the API calls under way, and the VM clock of the current resume.
//! The task's abort flag and heartbeat are [`TaskControl`]'s (in the runtime's components); the
//! station's lock and the views the API tables have of it are [`crate::runtime::link`]'s.

pub use crate::runtime::link::{Link, LinkError};
pub use crate::runtime::task_control::TaskControl;
use crate::runtime::task_control::clock_ns;
use std::cell::Cell;
use std::sync::Arc;
use std::time::Duration;

/// Called on the Lua thread as it starts: `control` gets the thread's CPU clock (for its
/// `lua_cpu`) and becomes the control this thread's API calls report to.
pub fn register_lua_thread(control: &Arc<TaskControl>) {
    control.register_cpu_clock();
    THREAD_CONTROL.with(|t| *t.borrow_mut() = Some(control.clone()));
}

/// CPU time this thread has used (ns), from `CLOCK_THREAD_CPUTIME_ID`: unlike wall time it does
/// not grow while other processes have the CPU, so a busy machine never trips the watchdog.
pub fn thread_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID).unwrap_or(0)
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
    /// When the outermost API call running on this thread began ([`coarse_ns`]; Lua code run
    /// from inside it, a metamethod or callback, is timed against the budget by this).
    static API_SINCE: Cell<Option<u64>> = const { Cell::new(None) };
    /// The VM clock of the resume running on this thread.
    static RESUMED: Cell<Option<VmClock>> = const { Cell::new(None) };
    /// The control of the Lua thread's host (set by [`register_lua_thread`]).
    static THREAD_CONTROL: std::cell::RefCell<Option<Arc<TaskControl>>> = const { std::cell::RefCell::new(None) };
}

/// Tells this thread's control that an outermost API call starts (`+1`) or ends (`-1`).
fn report_api(entering: bool) {
    THREAD_CONTROL.with(|t| {
        if let Some(c) = t.borrow().as_ref() {
            c.note_api(entering);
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

/// Why the running task must end now: its abort's reason, or the watchdog's verdict (the
/// message the script fails with).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct Halt(pub String);

impl From<Halt> for mlua::Error {
    /// Raised as the script's error, its message as it is (it already says where).
    fn from(Halt(why): Halt) -> mlua::Error {
        mlua::Error::RuntimeError(why)
    }
}

/// The watchdog's rule, applied on the Lua thread between VM instructions (the hook) and
/// between the steps of a long library call (a string pattern): the task ends when it was
/// aborted, or when its VM time since it last yielded passes the budget.
#[derive(Clone)]
pub struct Watchdog {
    control: Arc<TaskControl>,
    budget: Duration,
}

impl Watchdog {
    /// The rule for the tasks of `control`, with `budget` of VM time between two yields.
    pub fn new(control: Arc<TaskControl>, budget: Duration) -> Watchdog {
        Watchdog { control, budget }
    }

    /// A sign of life, then a [`Halt`] if the task must end now: the abort's reason, or
    /// the watchdog's own verdict (the task is aborted here), which starts with `at()`, the
    /// script's `file:line`.
    pub fn check(&self, at: impl FnOnce() -> String) -> Result<(), Halt> {
        self.control.beat();
        if let Some(why) = self.control.abort_reason() {
            return Err(Halt(why));
        }
        let Some((vm, inside_api)) = vm_time() else {
            return Ok(());
        };
        let what = if vm > self.budget {
            format!(
                "the script ran {} ms in Lua without yielding",
                vm.as_millis()
            )
        } else if let Some(t) = inside_api.filter(|t| *t > self.budget) {
            format!(
                "Lua code run from inside an armlab call (a metamethod or callback) ran {} ms",
                t.as_millis()
            )
        } else {
            return Ok(());
        };
        let msg = format!(
            "{}: watchdog: {what} (budget {} ms); long loops must call time.sleep() or another waiting call",
            at(),
            self.budget.as_millis()
        );
        self.control.abort(&msg);
        Err(Halt(msg))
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

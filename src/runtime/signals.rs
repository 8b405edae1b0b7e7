//! Signals stop the arm first: SIGINT, SIGTERM, SIGHUP (an SSH connection dropping) and SIGQUIT
//! go through the e-stop line like the space bar, then ask the runtime to quit (it waits for the
//! controller to confirm the stop, closes the session and exits with 128 + the signal). A second
//! signal during that wait sends STOP again and exits at once.
//!
//! The handler itself only writes the signal's number into a pipe (all a handler may safely
//! do); a thread of its own reads the pipe and acts, so nothing here runs in signal context.

use super::estop::EstopLine;
pub use super::exit_code::Signal;
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The signals armlab stops the arm for.
const HANDLED: [i32; 4] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP, libc::SIGQUIT];

/// How long a second signal waits for the controller's answer to its STOP before exiting.
const SECOND_SIGNAL_WAIT: Duration = Duration::from_millis(300);

/// The write end of the pipe the handler writes into (-1 before [`install`]).
static PIPE_WRITE: AtomicI32 = AtomicI32::new(-1);
/// Where the reader thread sends what it hears: the e-stop line of the station now running.
static TARGET: Mutex<Option<Arc<EstopLine>>> = Mutex::new(None);
/// The first signal received (0: none yet).
static FIRST: AtomicI32 = AtomicI32::new(0);
/// Whether the handlers and the reader are in place (`install` runs once a process).
static INSTALLED: OnceLock<Result<(), SetupError>> = OnceLock::new();

/// The stop on signals could not be set up (a pipe or a thread the OS refused).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct SetupError(pub String);

extern "C" fn on_signal(sig: libc::c_int) {
    let fd = PIPE_WRITE.load(Ordering::Relaxed);
    if fd >= 0 {
        let byte = sig as u8;
        // SAFETY: write(2) is async-signal-safe; the buffer is a local byte.
        unsafe {
            libc::write(fd, (&byte as *const u8).cast(), 1);
        }
    }
}

/// Routes SIGINT, SIGTERM, SIGHUP and SIGQUIT to `line` from now on (the handlers are installed
/// on the first call; later calls move them to another station's line).
pub fn install(line: Arc<EstopLine>) -> Result<(), SetupError> {
    *TARGET.lock().unwrap_or_else(|p| p.into_inner()) = Some(line);
    INSTALLED.get_or_init(install_handlers).clone()
}

/// The first signal received, if one was.
pub fn received() -> Option<Signal> {
    match FIRST.load(Ordering::SeqCst) {
        0 => None,
        n => Some(Signal::from_raw(n)),
    }
}

fn install_handlers() -> Result<(), SetupError> {
    let mut fds = [0 as libc::c_int; 2];
    // SAFETY: pipe2 fills the two descriptors it is given.
    if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
        return Err(SetupError(format!(
            "cannot make the signal pipe: {}",
            std::io::Error::last_os_error()
        )));
    }
    // SAFETY: fcntl on a descriptor we own; a full pipe must drop a signal, not block a handler.
    unsafe {
        let flags = libc::fcntl(fds[1], libc::F_GETFL);
        libc::fcntl(fds[1], libc::F_SETFL, flags | libc::O_NONBLOCK);
    }
    PIPE_WRITE.store(fds[1], Ordering::SeqCst);
    let read_fd = fds[0];
    std::thread::Builder::new()
        .name("armlab-signals".into())
        .spawn(move || read_loop(read_fd))
        .map_err(|e| SetupError(format!("cannot start the signal thread: {e}")))?;
    for sig in HANDLED {
        // SAFETY: a zeroed sigaction with a plain handler and an empty mask is valid; the
        // handler only calls write(2).
        let ok = unsafe {
            let mut act: libc::sigaction = std::mem::zeroed();
            act.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            act.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut act.sa_mask);
            libc::sigaction(sig, &act, std::ptr::null_mut()) == 0
        };
        if !ok {
            return Err(SetupError(format!(
                "cannot handle {}: {}",
                Signal::from_raw(sig).name(),
                std::io::Error::last_os_error()
            )));
        }
    }
    Ok(())
}

fn read_loop(fd: libc::c_int) {
    loop {
        let mut byte = 0u8;
        // SAFETY: reads one byte into a local from the pipe we own.
        let n = unsafe { libc::read(fd, (&mut byte as *mut u8).cast(), 1) };
        if n != 1 {
            if std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
                continue;
            }
            return;
        }
        on_received(Signal::from_raw(byte as i32));
    }
}

fn target() -> Option<Arc<EstopLine>> {
    TARGET.lock().unwrap_or_else(|p| p.into_inner()).clone()
}

/// The first signal: the e-stop, then the runtime is asked to quit. A second: STOP again, a
/// short wait for the controller's answer, and exit now.
fn on_received(sig: Signal) {
    let first = FIRST
        .compare_exchange(0, sig.number(), Ordering::SeqCst, Ordering::SeqCst)
        .is_ok();
    let line = target();
    if let Some(line) = &line {
        line.trip(&format!("{} received", sig.name()));
    }
    if first {
        if let Some(line) = &line {
            line.quit(sig);
        }
        return;
    }
    let outcome = match &line {
        Some(line) => {
            let t0 = Instant::now();
            let mut o = line.stop_outcome();
            while o.is_pending() && t0.elapsed() < SECOND_SIGNAL_WAIT {
                std::thread::sleep(Duration::from_millis(5));
                o = line.stop_outcome();
            }
            o
        }
        None => crate::arm::StopOutcome::None,
    };
    let said = outcome
        .describe()
        .unwrap_or_else(|| "no arm to stop".into());
    // The terminal may be in raw mode under the dashboard: give it back before the last word.
    let _ = crossterm::terminal::disable_raw_mode();
    eprintln!(
        "\narmlab: a second signal ({}): exiting at once; {said}",
        sig.name()
    );
    let code = if outcome.is_not_confirmed() || outcome.is_pending() {
        super::exit_code::EXIT_STOP_NOT_CONFIRMED
    } else {
        sig.exit_code()
    };
    // SAFETY: _exit ends the process without running destructors that could block on the
    // threads a wedged shutdown holds.
    unsafe { libc::_exit(code) }
}

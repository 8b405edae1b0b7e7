//! How a run ends, whatever ended it (the task, a fault, the e-stop, a quit key, a signal): the
//! arm is stopped if anything could still move it, the controller's confirmation is awaited
//! (bounded), what became of the stop is logged and recorded, the session is closed, and the
//! caller gets one line to print and an exit code that tells the cases apart.

use super::exit_code::Signal;
use super::log_book::Level;
use super::{Event, Runtime, TaskStatus, lock};
use crate::arm::{Arm, StopOutcome};
use std::time::{Duration, Instant};

pub use super::exit_code::EXIT_STOP_NOT_CONFIRMED;

/// The longest a run's end waits for the controller to confirm its stop (the drivers give
/// their own verdict within 1 s).
pub const STOP_WAIT: Duration = Duration::from_millis(1500);

/// How a run ended.
#[derive(Clone, Debug)]
pub struct Ending {
    /// The task's last status.
    pub status: TaskStatus,
    /// The signal that ended the run, if one did.
    pub signal: Option<Signal>,
    /// What became of the last stop (`None` when nothing was stopped).
    pub stop: StopOutcome,
    /// The session folder closed, when the run was recorded.
    pub session: Option<std::path::PathBuf>,
    /// Why the session is not whole (a write failed), when it is not.
    pub session_error: Option<String>,
}

impl Ending {
    /// The line to print, when there is something to say about the arm.
    pub fn line(&self) -> Option<String> {
        let stop = self.stop.describe();
        match (self.signal, stop) {
            (Some(sig), Some(stop)) => Some(format!(
                "{} received: the task was ended and the arm stopped; {stop}",
                sig.name()
            )),
            (Some(sig), None) => Some(format!(
                "{} received: the task was ended; nothing was moving",
                sig.name()
            )),
            (None, stop) => stop,
        }
    }

    /// The exit code: [`EXIT_STOP_NOT_CONFIRMED`] over everything, then 128 + the signal, else
    /// `otherwise` (the command's own code for the task's end), made 1 when a session that was
    /// recorded is not whole.
    pub fn exit_code(&self, otherwise: i32) -> i32 {
        if self.stop.is_not_confirmed() {
            EXIT_STOP_NOT_CONFIRMED
        } else if let Some(sig) = self.signal {
            sig.exit_code()
        } else if self.session_error.is_some() && otherwise == 0 {
            1
        } else {
            otherwise
        }
    }
}

impl Runtime {
    /// A signal asked the run to end (see [`super::signals`]).
    pub fn quit_requested(&self) -> Option<Signal> {
        self.quit
    }

    /// Ends the run: a task still running is stopped (`why`), an arm that may move is stopped,
    /// the controller's confirmation awaited up to [`STOP_WAIT`], the outcome logged and the
    /// session closed with it. Safe to call more than once.
    pub fn shut_down(&mut self, why: &str) -> Ending {
        // What other threads said last (a signal, an e-stop) counts, even when the loop that
        // would have heard it ended first (a dashboard whose terminal hung up).
        while let Ok(ev) = self.events.1.try_recv() {
            match ev {
                Event::Quit(sig) => self.quit = Some(sig),
                Event::Estop(why) => self.estop(&why),
                Event::Restart | Event::Action(_) => {}
            }
        }
        if self.quit.is_none() {
            self.quit = super::signals::received();
        }
        let why = match self.quit {
            Some(sig) => format!("{} received", sig.name()),
            None => why.to_string(),
        };
        if self.task_running {
            self.estop(&why);
        }
        {
            let mut s = lock(&self.station);
            if s.arm().state().moving {
                s.clear_moves();
                s.arm_mut().stop();
            }
        }
        let stop = self.await_stop();
        self.note_stop(&stop);
        if let Some(sig) = self.quit {
            let now = self.now();
            self.note_event(now, "signal", sig.name());
        }
        let session_error = self.session_failure();
        let session = self.finish_recording();
        self.shut = true;
        Ending {
            status: self.status.clone(),
            signal: self.quit,
            stop,
            session,
            session_error,
        }
    }

    /// Waits (bounded) while the last stop is pending; one still pending then is not confirmed.
    fn await_stop(&mut self) -> StopOutcome {
        let t0 = Instant::now();
        loop {
            let outcome = lock(&self.station).arm().stop_outcome();
            if !outcome.is_pending() {
                return outcome;
            }
            if t0.elapsed() >= STOP_WAIT {
                return StopOutcome::NotConfirmed(format!(
                    "the controller did not answer within {} ms",
                    STOP_WAIT.as_millis()
                ));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Logs (and records) a stop's outcome once, when it is known: confirmed or not.
    pub(super) fn note_stop(&mut self, outcome: &StopOutcome) {
        if outcome.is_pending() || *outcome == self.stop_seen {
            return;
        }
        self.stop_seen = outcome.clone();
        let Some(text) = outcome.describe() else {
            return;
        };
        let level = if outcome.is_not_confirmed() {
            Level::Error
        } else {
            Level::Info
        };
        let now = {
            let mut s = lock(&self.station);
            s.log(level, "arm", text.clone());
            s.now()
        };
        self.note_event(now, "stop", text);
    }

    /// Follows the arm's stops as the run goes: each outcome is said once when it is known.
    pub(super) fn watch_stop(&mut self) {
        let outcome = lock(&self.station).arm().stop_outcome();
        self.note_stop(&outcome);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ending(signal: Option<i32>, stop: StopOutcome) -> Ending {
        Ending {
            status: TaskStatus::Finished,
            signal: signal.map(super::super::exit_code::Signal::from_raw),
            stop,
            session: None,
            session_error: None,
        }
    }

    #[test]
    fn not_confirmed_wins_over_a_signal_and_a_signal_over_the_task() {
        let bad = ending(
            Some(libc::SIGTERM),
            StopOutcome::NotConfirmed("no answer".into()),
        );
        assert_eq!(bad.exit_code(0), EXIT_STOP_NOT_CONFIRMED);
        let line = bad.line().unwrap_or_default();
        assert!(line.starts_with("SIGTERM received"), "{line}");
        assert!(line.contains("STOP NOT CONFIRMED"), "{line}");
        let sig = ending(
            Some(libc::SIGTERM),
            StopOutcome::Confirmed {
                after: Duration::from_millis(12),
                how: "state 4".into(),
            },
        );
        assert_eq!(sig.exit_code(0), 143);
        assert!(
            sig.line()
                .unwrap_or_default()
                .contains("STOP confirmed after 12 ms")
        );
        let plain = ending(None, StopOutcome::None);
        assert_eq!(plain.exit_code(3), 3);
        assert_eq!(plain.line(), None);
    }
}

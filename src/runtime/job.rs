//! Work an API call hands to a thread of its own — a checkerboard corner search, block
//! detection, an intrinsic calibration fit, a report figure — so that the call returns at once,
//! the station's lock is free while the work runs (the dashboard redraws, keys and the attach
//! server are answered), and the task yields until it ends ([`super::station::Wait::Job`]).
//! The watchdog never sees this time: it is not on the Lua thread at all.

use crate::vision::error::VisionError;
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// What a job gives back, one variant per kind of work.
#[derive(Debug)]
pub enum JobOutput {
    /// A report figure drawn and written.
    Figure(Result<(), crate::report::plot::PlotError>),
    /// A checkerboard's inner corners (px), or `None` if it was not in view.
    Corners(Result<Option<Vec<[f64; 2]>>, VisionError>),
    /// An intrinsic calibration.
    IntrinsicsFit(Result<crate::vision::intrinsics::IntrinsicsFit, VisionError>),
    /// The working volume fitted on the arm's own poses (camera, depth above the board, sag).
    VolumeFit(Result<Box<crate::vision::volume::VolumeFit>, VisionError>),
    /// The blocks found in a frame.
    Blocks(Result<Vec<crate::vision::blocks::BlockDetection>, VisionError>),
}

/// Why a job gave no output: the calls that start and take it used out of turn, or its thread.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum JobError {
    /// Another job is still running (one at a time: the task waits for each).
    #[error(
        "{what}: {running} is still running; wait for it (the API function that starts it also waits)"
    )]
    Busy {
        /// The work asked for.
        what: &'static str,
        /// The work running.
        running: &'static str,
    },
    /// The thread could not be started.
    #[error("{what}: could not start a thread for it: {reason}")]
    Spawn {
        /// The work.
        what: &'static str,
        /// The OS's words.
        reason: String,
    },
    /// A result call without its start.
    #[error("no {0} was started")]
    NotStarted(String),
    /// A result call before the job ended.
    #[error("the {0} is still running: call the API function that waits for it")]
    StillRunning(String),
    /// The work panicked.
    #[error("internal error: the thread doing {0} failed")]
    Panicked(&'static str),
    /// A result call found another kind of job's output.
    #[error("internal error: {wanted} was waited for, but the job was {got}")]
    Unexpected {
        /// The output the call wanted.
        wanted: String,
        /// The job that ran.
        got: &'static str,
    },
}

impl JobOutput {
    /// The error for a result call that found another kind of job's output.
    pub fn unexpected(&self, wanted: &str) -> JobError {
        let got = match self {
            JobOutput::Figure(_) => "a figure",
            JobOutput::Corners(_) => "a corner search",
            JobOutput::IntrinsicsFit(_) => "an intrinsic calibration",
            JobOutput::VolumeFit(_) => "a volume fit",
            JobOutput::Blocks(_) => "a block detection",
        };
        JobError::Unexpected {
            wanted: wanted.to_string(),
            got,
        }
    }
}

/// A count of things done (a job's end, a camera's answers) that another thread can wait on
/// without holding anything else.
#[derive(Default)]
pub struct Signal {
    count: Mutex<u64>,
    changed: Condvar,
}

impl Signal {
    /// One more thing done.
    pub fn bump(&self) {
        if let Ok(mut n) = self.count.lock() {
            *n += 1;
        }
        self.changed.notify_all();
    }

    /// How many so far.
    pub fn count(&self) -> u64 {
        self.count.lock().map(|n| *n).unwrap_or(u64::MAX)
    }

    /// Whether the count passes `seen` within `wait`.
    pub fn wait_past(&self, seen: u64, wait: Duration) -> bool {
        let Ok(n) = self.count.lock() else {
            return true;
        };
        match self.changed.wait_timeout_while(n, wait, |n| *n <= seen) {
            Ok((n, _)) => *n > seen,
            Err(_) => true,
        }
    }
}

/// Bumps its signal when dropped: at the end of a job's work, also when the work panics.
pub struct BumpOnDrop(pub Arc<Signal>);

impl Drop for BumpOnDrop {
    fn drop(&mut self) {
        self.0.bump();
    }
}

/// A running job.
pub struct Job {
    what: &'static str,
    handle: JoinHandle<JobOutput>,
    done: Arc<Signal>,
}

/// Waits for a job without holding the station.
#[derive(Clone)]
pub struct JobWaiter(Arc<Signal>);

impl JobWaiter {
    /// Whether the job ended within `wait`.
    pub fn wait(&self, wait: Duration) -> bool {
        self.0.wait_past(0, wait)
    }
}

impl Job {
    /// Starts `work` on a thread named after `what` (said in errors: "the corner search").
    pub fn spawn(
        what: &'static str,
        work: impl FnOnce() -> JobOutput + Send + 'static,
    ) -> Result<Job, JobError> {
        let done = Arc::new(Signal::default());
        let guard = BumpOnDrop(done.clone());
        let handle = std::thread::Builder::new()
            .name(format!("armlab job: {what}"))
            .spawn(move || {
                let _guard = guard;
                work()
            })
            .map_err(|e| JobError::Spawn {
                what,
                reason: e.to_string(),
            })?;
        Ok(Job { what, handle, done })
    }

    /// What the job does ("the checkerboard search").
    pub fn what(&self) -> &'static str {
        self.what
    }

    /// Whether the work has ended (its output is ready; [`Self::join`] then waits at most for
    /// the thread's exit).
    pub fn is_finished(&self) -> bool {
        self.done.count() > 0
    }

    /// A handle to wait for the end with.
    pub fn waiter(&self) -> JobWaiter {
        JobWaiter(self.done.clone())
    }

    /// The job's output, waiting for it if it is still running.
    pub fn join(self) -> Result<JobOutput, JobError> {
        let what = self.what;
        self.handle.join().map_err(|_| JobError::Panicked(what))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_gives_its_output_and_says_when_it_ended() {
        let job = Job::spawn("a test", || {
            std::thread::sleep(Duration::from_millis(30));
            JobOutput::Figure(Ok(()))
        })
        .unwrap();
        let waiter = job.waiter();
        assert!(!waiter.wait(Duration::from_millis(1)));
        assert!(waiter.wait(Duration::from_secs(5)));
        assert!(matches!(job.join(), Ok(JobOutput::Figure(Ok(())))));
    }

    #[test]
    fn a_panicking_job_ends_with_an_error_not_a_hang() {
        let job = Job::spawn("a failing test", || panic!("on purpose")).unwrap();
        assert!(job.waiter().wait(Duration::from_secs(5)));
        let e = job.join().unwrap_err();
        assert!(e.to_string().contains("a failing test"), "{e}");
    }
}

//! Work an API call hands to a thread of its own — a checkerboard corner search, block
//! detection, an intrinsic calibration fit, a report figure — so that the call returns at once,
//! the station's lock is free while the work runs (the dashboard redraws, keys and the attach
//! server are answered), and the task yields until it ends ([`super::station::Wait::Job`]).
//! The watchdog never sees this time: it is not on the Lua thread at all.

use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// What a job gives back, one variant per kind of work.
#[derive(Debug)]
pub enum JobOutput {
    /// A report figure drawn and written.
    Figure(Result<(), String>),
    /// A checkerboard's inner corners (px), or `None` if it was not in view.
    Corners(Result<Option<Vec<[f64; 2]>>, String>),
    /// An intrinsic calibration.
    IntrinsicsFit(Result<crate::vision::intrinsics::IntrinsicsFit, String>),
    /// The blocks found in a frame.
    Blocks(Result<Vec<crate::vision::blocks::BlockDetection>, String>),
}

impl JobOutput {
    /// The error for a result call that found another kind of job's output.
    pub fn unexpected(&self, wanted: &str) -> String {
        let got = match self {
            JobOutput::Figure(_) => "a figure",
            JobOutput::Corners(_) => "a corner search",
            JobOutput::IntrinsicsFit(_) => "an intrinsic calibration",
            JobOutput::Blocks(_) => "a block detection",
        };
        format!("internal error: {wanted} was waited for, but the job was {got}")
    }
}

/// Set when the job's thread ends, however it ends (also when the work panics: the flag is
/// set by a guard's drop during the unwind).
#[derive(Default)]
struct Done {
    flag: Mutex<bool>,
    ended: Condvar,
}

impl Done {
    fn set(&self) {
        if let Ok(mut f) = self.flag.lock() {
            *f = true;
        }
        self.ended.notify_all();
    }
}

struct SetOnDrop(Arc<Done>);

impl Drop for SetOnDrop {
    fn drop(&mut self) {
        self.0.set();
    }
}

/// A running job.
pub struct Job {
    what: &'static str,
    handle: JoinHandle<JobOutput>,
    done: Arc<Done>,
}

/// Waits for a job without holding the station (a clone of the job's end flag).
#[derive(Clone)]
pub struct JobWaiter(Arc<Done>);

impl JobWaiter {
    /// Whether the job ended within `wait`.
    pub fn wait(&self, wait: Duration) -> bool {
        let Ok(flag) = self.0.flag.lock() else {
            return true;
        };
        match self.0.ended.wait_timeout_while(flag, wait, |ended| !*ended) {
            Ok((flag, _)) => *flag,
            Err(_) => true,
        }
    }
}

impl Job {
    /// Starts `work` on a thread named after `what` (said in errors: "the corner search").
    pub fn spawn(
        what: &'static str,
        work: impl FnOnce() -> JobOutput + Send + 'static,
    ) -> Result<Job, String> {
        let done = Arc::new(Done::default());
        let guard = SetOnDrop(done.clone());
        let handle = std::thread::Builder::new()
            .name(format!("armlab job: {what}"))
            .spawn(move || {
                let _guard = guard;
                work()
            })
            .map_err(|e| format!("{what}: could not start a thread for it: {e}"))?;
        Ok(Job { what, handle, done })
    }

    /// Whether the work has ended (its output is ready; [`Self::join`] then waits at most for
    /// the thread's exit).
    pub fn is_finished(&self) -> bool {
        self.done.flag.lock().map(|f| *f).unwrap_or(true)
    }

    /// A handle to wait for the end with.
    pub fn waiter(&self) -> JobWaiter {
        JobWaiter(self.done.clone())
    }

    /// The job's output, waiting for it if it is still running.
    pub fn join(self) -> Result<JobOutput, String> {
        let what = self.what;
        self.handle
            .join()
            .map_err(|_| format!("internal error: the thread doing {what} failed"))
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
        assert!(e.contains("a failing test"), "{e}");
    }
}

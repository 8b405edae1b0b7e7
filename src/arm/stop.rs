//! The arm's stop line and what became of a stop: a stop is only done when the controller says
//! it stopped; until then it is pending, and a driver that cannot get that answer says so.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What became of the last stop an arm was sent.
#[derive(Clone, Debug, PartialEq)]
pub enum StopOutcome {
    /// No stop since the last acknowledge.
    None,
    /// A stop was asked for at this instant; the controller has not yet said it stopped.
    Pending(Instant),
    /// The controller said it stopped, this long after the stop was asked for.
    Confirmed {
        /// From the request to the controller's answer.
        after: Duration,
        /// How it was confirmed ("state 4, sent on the command connection").
        how: String,
    },
    /// The driver could not get the controller to say it stopped: the arm may still move.
    NotConfirmed(String),
}

impl StopOutcome {
    /// True when the arm may still be moving although a stop was asked for.
    pub fn is_not_confirmed(&self) -> bool {
        matches!(self, StopOutcome::NotConfirmed(_))
    }

    /// True while the answer is awaited.
    pub fn is_pending(&self) -> bool {
        matches!(self, StopOutcome::Pending(_))
    }

    /// What a person reads: `None` when no stop was asked for.
    pub fn describe(&self) -> Option<String> {
        match self {
            StopOutcome::None => None,
            StopOutcome::Pending(t) => Some(format!(
                "STOP sent {} ms ago, waiting for the controller to confirm",
                t.elapsed().as_millis()
            )),
            StopOutcome::Confirmed { after, how } => Some(format!(
                "STOP confirmed after {} ms ({how})",
                after.as_millis()
            )),
            StopOutcome::NotConfirmed(why) => Some(format!(
                "STOP NOT CONFIRMED: {why}: the arm may still be moving — use the hardware e-stop"
            )),
        }
    }
}

/// The e-stop's own path to an arm, callable from any thread without the station's lock (a
/// key, an attached client, a signal or a fault reach the arm through it whatever the script
/// is doing).
pub trait StopLine: Send + Sync {
    /// Asks the arm to stop now; must not block for long.
    fn stop(&self);
    /// What became of the last stop.
    fn outcome(&self) -> StopOutcome;
}

/// An arm's stop line, shared.
pub type StopHandle = Arc<dyn StopLine>;

/// The bookkeeping a driver keeps of its stops, shared between the threads that ask for a stop
/// and the one that hears the answer.
#[derive(Clone, Debug)]
pub struct StopTracker(Arc<Mutex<StopOutcome>>);

impl Default for StopTracker {
    fn default() -> Self {
        StopTracker(Arc::new(Mutex::new(StopOutcome::None)))
    }
}

impl StopTracker {
    fn with<T>(&self, f: impl FnOnce(&mut StopOutcome) -> T) -> T {
        f(&mut self.0.lock().unwrap_or_else(|p| p.into_inner()))
    }

    /// A stop was asked for: pending from now, or from an earlier request still unanswered
    /// (its time counts).
    pub fn ask(&self) {
        self.with(|o| {
            if !o.is_pending() {
                *o = StopOutcome::Pending(Instant::now());
            }
        });
    }

    /// The controller said it stopped (`how` says what it said). A confirmation with no stop
    /// pending is not one: it changes nothing.
    pub fn confirm(&self, how: impl Into<String>) {
        self.with(|o| {
            if let StopOutcome::Pending(t) = o {
                *o = StopOutcome::Confirmed {
                    after: t.elapsed(),
                    how: how.into(),
                };
            }
        });
    }

    /// The stop could not be confirmed, for this reason.
    pub fn fail(&self, why: impl Into<String>) {
        self.with(|o| *o = StopOutcome::NotConfirmed(why.into()));
    }

    /// A person acknowledged the last stop (restarted a task): nothing to report any more.
    /// A stop still pending stays pending.
    pub fn acknowledge(&self) {
        self.with(|o| {
            if !o.is_pending() {
                *o = StopOutcome::None;
            }
        });
    }

    /// The last stop's outcome.
    pub fn get(&self) -> StopOutcome {
        self.with(|o| o.clone())
    }

    /// How long the pending stop has waited, if one is pending.
    pub fn pending_for(&self) -> Option<Duration> {
        self.with(|o| match o {
            StopOutcome::Pending(t) => Some(t.elapsed()),
            _ => None,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_confirmation_needs_a_pending_stop_and_keeps_the_first_request_time() {
        let t = StopTracker::default();
        t.confirm("stray");
        assert_eq!(t.get(), StopOutcome::None);
        t.ask();
        let StopOutcome::Pending(first) = t.get() else {
            panic!("pending expected")
        };
        std::thread::sleep(Duration::from_millis(5));
        t.ask();
        assert_eq!(t.get(), StopOutcome::Pending(first));
        t.confirm("state 4");
        match t.get() {
            StopOutcome::Confirmed { after, how } => {
                assert!(after >= Duration::from_millis(5));
                assert_eq!(how, "state 4");
            }
            other => panic!("{other:?}"),
        }
        t.acknowledge();
        assert_eq!(t.get(), StopOutcome::None);
    }

    #[test]
    fn not_confirmed_says_to_use_the_hardware_estop() {
        let t = StopTracker::default();
        t.ask();
        t.acknowledge();
        assert!(
            t.get().is_pending(),
            "a pending stop survives an acknowledge"
        );
        t.fail("the Lite 6 still reads state 1");
        let text = t.get().describe().unwrap_or_default();
        assert!(text.starts_with("STOP NOT CONFIRMED"), "{text}");
        assert!(text.contains("hardware e-stop"), "{text}");
        assert!(t.get().is_not_confirmed());
    }
}

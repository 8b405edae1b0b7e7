//! A look at the station from a thread beside the loop (a test, a monitor): each question takes
//! the station's lock for as long as its answer takes to copy out, and nothing can be changed
//! through it.

use super::log_book::LogLine;
use super::station::{Station, Wait};
use crate::arm::{Arm, ArmState};
use crate::camera::model::Intrinsics;
use std::sync::{Arc, Mutex, MutexGuard};

/// A read-only look at a runtime's station ([`super::Runtime::probe`]); cheap to clone and send.
#[derive(Clone)]
pub struct Probe {
    station: Arc<Mutex<Station>>,
}

impl Probe {
    pub(super) fn new(station: Arc<Mutex<Station>>) -> Probe {
        Probe { station }
    }

    fn look(&self) -> MutexGuard<'_, Station> {
        self.station.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The arm's state now (joints in rad, mode, gripper, faults).
    pub fn arm_state(&self) -> ArmState {
        self.look().arm().state()
    }

    /// Every log line the station keeps, oldest first.
    pub fn log_lines(&self) -> Vec<LogLine> {
        self.look().log_book().lines().iter().cloned().collect()
    }

    /// What the task waits for now, and whether the job it may wait for has ended (true when
    /// there is none) — read together, under one lock.
    pub fn waiting(&self) -> (Option<Wait>, bool) {
        let s = self.look();
        (s.wait(), s.job_done())
    }

    /// The intrinsics of the camera's latest frame, if there is a camera and a frame.
    pub fn frame_intrinsics(&self) -> Option<Intrinsics> {
        self.look()
            .vision()
            .and_then(|v| v.frame().map(|f| f.intrinsics))
    }
}

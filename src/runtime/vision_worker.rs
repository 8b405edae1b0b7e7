//! The camera's own thread: frames are taken, their tags found and the dashboard's thumbnail
//! made off the runtime thread, so a script waiting for a frame yields (the dashboard, the
//! e-stop and the watchdog go on) while the camera renders or streams.
//!
//! A request carries the station time; the worker answers each with one capture. The simulated
//! camera renders at that time (deterministic); a RealSense returns its next frame.

use crate::camera::model::Intrinsics;
use crate::camera::{Camera, Frame};
use crate::runtime::job::Signal;
use crate::runtime::snapshot::Preview;
use crate::vision::tags::{TagDetection, TagTracker};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::time::{Duration, Instant};

/// One frame and what the worker found in it.
pub struct Captured {
    /// The frame.
    pub frame: Frame,
    /// Its tags.
    pub tags: Vec<TagDetection>,
    /// Its thumbnail for the dashboard.
    pub preview: Preview,
}

/// The handle the station keeps.
pub struct VisionWorker {
    requests: Option<Sender<f64>>,
    results: Receiver<Result<Captured, String>>,
    describe: String,
    intrinsics: Intrinsics,
    in_flight: bool,
    /// Requests sent so far.
    sent: u64,
    /// When the request in flight was sent.
    asked_at: Instant,
    /// Bumped by the thread after each answer, so the runtime can wait for one without the
    /// station's lock.
    answered: Arc<Signal>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// Waits for the camera's answer without holding the station.
pub struct FrameWaiter {
    answered: Arc<Signal>,
    seen: u64,
    asked_at: Instant,
}

impl FrameWaiter {
    /// Whether the answer came within `wait` (or the frame is overdue: the worker's own wait
    /// then says so).
    pub fn wait(&self, wait: Duration) -> bool {
        self.asked_at.elapsed() >= FRAME_TIMEOUT || self.answered.wait_past(self.seen, wait)
    }
}

/// Longest wait for one frame (s): a slow render on a busy machine is well under it.
const FRAME_TIMEOUT: Duration = Duration::from_secs(30);

impl VisionWorker {
    /// Starts the thread around `camera` and `tracker`.
    pub fn start(
        mut camera: Box<dyn Camera>,
        mut tracker: TagTracker,
    ) -> Result<VisionWorker, String> {
        let describe = camera.describe();
        let intrinsics = camera.intrinsics();
        let (req_tx, req_rx) = channel::<f64>();
        let (res_tx, res_rx) = channel();
        let answered = Arc::new(Signal::default());
        let signal = answered.clone();
        let thread = std::thread::Builder::new()
            .name("armlab-camera".into())
            .spawn(move || {
                let _ended = crate::runtime::job::BumpOnDrop(signal.clone());
                while let Ok(now) = req_rx.recv() {
                    let r = camera
                        .frame(now)
                        .map_err(|e| e.to_string())
                        .and_then(|frame| {
                            let tags = tracker.detect(&frame.grey(), frame.width, frame.height)?;
                            let preview = Preview::of(&frame.rgb, frame.width, frame.height);
                            Ok(Captured {
                                frame,
                                tags,
                                preview,
                            })
                        });
                    if res_tx.send(r).is_err() {
                        break;
                    }
                    signal.bump();
                }
            })
            .map_err(|e| format!("cannot start the camera thread: {e}"))?;
        Ok(VisionWorker {
            requests: Some(req_tx),
            results: res_rx,
            describe,
            intrinsics,
            in_flight: false,
            sent: 0,
            asked_at: Instant::now(),
            answered,
            thread: Some(thread),
        })
    }

    /// The camera, for people.
    pub fn describe(&self) -> &str {
        &self.describe
    }

    /// The colour intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    /// Asks for a frame at station time `now` (once: a request in flight is not repeated).
    pub fn request(&mut self, now: f64) -> Result<(), String> {
        if self.in_flight {
            return Ok(());
        }
        self.requests
            .as_ref()
            .ok_or("the camera thread has stopped")?
            .send(now)
            .map_err(|_| "the camera thread has stopped".to_string())?;
        self.in_flight = true;
        self.sent += 1;
        self.asked_at = Instant::now();
        Ok(())
    }

    /// A waiter for the request in flight, if there is one.
    pub fn waiter(&self) -> Option<FrameWaiter> {
        self.in_flight.then(|| FrameWaiter {
            answered: self.answered.clone(),
            // One answer (then one bump) per request, in order: the one in flight is answered
            // once the count passes the requests before it. The thread also bumps as it ends.
            seen: self.sent - 1,
            asked_at: self.asked_at,
        })
    }

    /// The answer to the request in flight, if it has come.
    pub fn poll(&mut self) -> Option<Result<Captured, String>> {
        if !self.in_flight {
            return None;
        }
        match self.results.try_recv() {
            Ok(r) => {
                self.in_flight = false;
                Some(r)
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => None,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                self.in_flight = false;
                Some(Err("the camera thread has stopped".into()))
            }
        }
    }

    /// A frame at `now`, waiting for it (for calls that cannot yield).
    pub fn capture_blocking(&mut self, now: f64) -> Result<Captured, String> {
        self.request(now)?;
        self.wait()
    }

    /// Waits for the answer to the request in flight.
    pub fn wait(&mut self) -> Result<Captured, String> {
        if !self.in_flight {
            return Err("no frame was asked for".into());
        }
        let left = FRAME_TIMEOUT.saturating_sub(self.asked_at.elapsed());
        let r = match self.results.recv_timeout(left) {
            Ok(r) => r,
            Err(RecvTimeoutError::Timeout) => Err(format!(
                "the camera gave no frame in {} s",
                FRAME_TIMEOUT.as_secs()
            )),
            Err(RecvTimeoutError::Disconnected) => Err("the camera thread has stopped".into()),
        };
        self.in_flight = false;
        r
    }
}

impl Drop for VisionWorker {
    fn drop(&mut self) {
        // Closing the request channel ends the thread's loop after its current frame.
        self.requests = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

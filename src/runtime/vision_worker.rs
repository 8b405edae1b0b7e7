//! The camera's own thread: frames are taken, their tags found and the dashboard's thumbnail
//! made off the runtime thread, so a script waiting for a frame yields (the dashboard, the
//! e-stop and the watchdog go on) while the camera renders or streams.
//!
//! Two ways to run it:
//! - **On request** (the virtual clock, `--speed max`, and cameras that do not stream, such as
//!   a replay folder): a request carries the station time and the worker answers each with one
//!   capture; the simulated camera renders at that time, so runs are deterministic.
//! - **Streaming** (the real clock): the worker takes frames by itself at up to `fps` a second
//!   (`--camera-fps`), stamped with the station time, keeps the dashboard's thumbnail and the
//!   measured rate current, and answers a request with the next frame it takes. Tags are found
//!   on every answered frame and, for the dashboard, twice a second.

use crate::camera::model::Intrinsics;
use crate::camera::preview::Preview;
use crate::camera::{Camera, CameraError, Frame};
use crate::runtime::job::Signal;
use crate::vision::error::VisionError;
use crate::vision::tag_tracker::TagTracker;
use crate::vision::tags::TagDetection;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// One frame and what the worker found in it.
pub struct Captured {
    /// The frame.
    pub frame: Frame,
    /// Its tags.
    pub tags: Vec<TagDetection>,
    /// Its thumbnail for the dashboard.
    pub preview: Preview,
    /// The arm's joints (rad) when it was taken, as the station last told the thread: where
    /// vision masks the arm out.
    pub joints: Option<crate::kin::Joints>,
    /// The camera's description then (a recording says when it has ended).
    pub camera: String,
    /// How many frames of a still scene it was fused from (1: not fused).
    pub fused: usize,
}

/// Where a requested frame's tags are searched for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TagSearch {
    /// Around the tags last seen, the whole frame when one is missing or now and then
    /// ([`TagTracker`]'s rule).
    Tracked,
    /// The whole frame: a tag may have just come into view where none was.
    Whole,
}

/// A request to the thread: a frame at station time `now` (s), tags searched by `search`,
/// fused from `frames` frames of a still scene.
#[derive(Clone, Copy, Debug)]
struct Request {
    now: f64,
    search: TagSearch,
    frames: usize,
}

impl Request {
    /// Tells `tracker` how this request's frame is to be searched.
    fn tell(&self, tracker: &mut TagTracker) {
        if self.search == TagSearch::Whole {
            tracker.search_whole_next();
        }
    }
}

/// The handle the station keeps.
pub struct VisionWorker {
    requests: Option<Sender<Request>>,
    results: Receiver<Result<Captured, VisionError>>,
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
    /// The streaming thread's latest thumbnail, tags and frame times (`None` on request).
    live: Option<Arc<Mutex<Live>>>,
    /// The station time, for the streaming thread's stamps (f64 bits).
    clock: Arc<AtomicU64>,
    /// The arm's joints as of the last tick, stamped on each capture.
    joints: Arc<Mutex<ArmSeen>>,
    /// Whole frames the streaming thread keeps a second for a session (f64 bits; 0: none).
    keep_fps: Arc<AtomicU64>,
}

/// What the streaming thread shows between requests.
#[derive(Default)]
pub struct Live {
    /// The thumbnail of the newest frame.
    pub preview: Option<Preview>,
    /// Tags of the newest frame they were looked for in.
    pub tags: Vec<TagDetection>,
    /// When the last frames were taken.
    times: VecDeque<Instant>,
    /// Frames taken so far.
    pub frames: u64,
    /// The last error the camera gave, if its last frame failed.
    pub error: Option<String>,
    /// The newest whole frame (not a thumbnail's cheaper render), while frames are kept for a
    /// session ([`VisionWorker::keep_frames`]) or read.
    pub latest: Option<Arc<Frame>>,
}

impl Live {
    /// Frames a second over the last ones taken (0 with fewer than two).
    pub fn fps(&self) -> f64 {
        rate(&self.times)
    }
}

/// Frames per second over the instants in `times`.
pub fn rate(times: &VecDeque<Instant>) -> f64 {
    match (times.front(), times.back()) {
        (Some(a), Some(b)) if times.len() > 1 => {
            let dt = b.duration_since(*a).as_secs_f64();
            if dt > 0.0 {
                (times.len() - 1) as f64 / dt
            } else {
                0.0
            }
        }
        _ => 0.0,
    }
}

/// How often the streaming thread looks for tags when no request asks (s): the dashboard's
/// tag list needs no more.
const LIVE_TAGS_EVERY: Duration = Duration::from_millis(500);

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
    /// Starts the thread around `camera` and `tracker`: streaming at up to `stream_fps` frames
    /// a second when given (and above 0) and the camera streams, else on request.
    pub fn start(
        camera: Box<dyn Camera>,
        tracker: TagTracker,
        stream_fps: Option<f64>,
    ) -> Result<VisionWorker, CameraError> {
        let describe = camera.describe();
        let intrinsics = camera.intrinsics();
        let (req_tx, req_rx) = channel::<Request>();
        let (res_tx, res_rx) = channel();
        let answered = Arc::new(Signal::default());
        let signal = answered.clone();
        let clock = Arc::new(AtomicU64::new(0f64.to_bits()));
        let fps = stream_fps.filter(|f| f.is_finite() && *f > 0.0 && camera.streams());
        let live = fps.map(|_| Arc::new(Mutex::new(Live::default())));
        let joints = Arc::new(Mutex::new(ArmSeen::default()));
        let keep_fps = Arc::new(AtomicU64::new(0f64.to_bits()));
        let (thread_live, thread_clock, thread_joints, thread_keep) = (
            live.clone(),
            clock.clone(),
            joints.clone(),
            keep_fps.clone(),
        );
        let thread = std::thread::Builder::new()
            .name("armlab-camera".into())
            .spawn(move || {
                let _ended = crate::runtime::job::BumpOnDrop(signal.clone());
                match (fps, thread_live) {
                    (Some(fps), Some(live)) => stream(
                        camera,
                        tracker,
                        Streaming {
                            fps,
                            live,
                            clock: thread_clock,
                            joints: thread_joints,
                            keep_fps: thread_keep,
                        },
                        req_rx,
                        res_tx,
                        &signal,
                    ),
                    _ => on_request(camera, tracker, thread_joints, req_rx, res_tx, &signal),
                }
            })
            .map_err(|e| CameraError::Failed(format!("cannot start the camera thread: {e}")))?;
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
            live,
            clock,
            joints,
            keep_fps,
        })
    }

    /// Has the streaming thread take a whole frame (not a thumbnail's render) at least `fps`
    /// times a second and keep it as [`Live::latest`], for a session's recording.
    pub fn keep_frames(&self, fps: f64) {
        let fps = if fps.is_finite() && fps > 0.0 {
            fps
        } else {
            0.0
        };
        self.keep_fps.store(fps.to_bits(), Ordering::Relaxed);
    }

    /// The rate [`Self::keep_frames`] last asked for (frames a second; 0: none).
    pub fn kept_fps(&self) -> f64 {
        f64::from_bits(self.keep_fps.load(Ordering::Relaxed))
    }

    /// Tells the thread the station time (s) and the arm's joints (rad), for its frames'
    /// stamps.
    pub fn set_state(&self, now: f64, joints: crate::kin::Joints) {
        self.clock.store(now.to_bits(), Ordering::Relaxed);
        let mut seen = self.joints.lock().unwrap_or_else(|p| p.into_inner());
        seen.moving = seen
            .joints
            .is_some_and(|q| largest_change(&q, &joints).is_some_and(|(_, d)| d > TICK_STILL_RAD));
        seen.joints = Some(joints);
    }

    /// The streaming thread's state (`None` when frames come on request).
    pub fn live(&self) -> Option<std::sync::MutexGuard<'_, Live>> {
        self.live
            .as_ref()
            .map(|l| l.lock().unwrap_or_else(|p| p.into_inner()))
    }

    /// The camera, for people.
    pub fn describe(&self) -> &str {
        &self.describe
    }

    /// The colour intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    /// Asks for a frame at station time `now` (s), its tags searched by `search`, fused from
    /// `frames` frames of a still scene (once: a request in flight is not repeated).
    pub fn request(
        &mut self,
        now: f64,
        search: TagSearch,
        frames: usize,
    ) -> Result<(), CameraError> {
        if self.in_flight {
            return Ok(());
        }
        self.requests
            .as_ref()
            .ok_or(CameraError::Stopped)?
            .send(Request {
                now,
                search,
                frames: frames.clamp(1, crate::camera::fuse::MAX_FRAMES),
            })
            .map_err(|_| CameraError::Stopped)?;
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
    pub fn poll(&mut self) -> Option<Result<Captured, VisionError>> {
        if !self.in_flight {
            return None;
        }
        match self.results.try_recv() {
            Ok(r) => {
                self.in_flight = false;
                self.note_camera(&r);
                Some(r)
            }
            Err(std::sync::mpsc::TryRecvError::Empty) => None,
            Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                self.in_flight = false;
                Some(Err(CameraError::Stopped.into()))
            }
        }
    }

    /// A frame at `now` fused from `frames`, waiting for it (for calls that cannot yield).
    pub fn capture_blocking(&mut self, now: f64, frames: usize) -> Result<Captured, VisionError> {
        self.request(now, TagSearch::Tracked, frames)?;
        self.wait()
    }

    /// Waits for the answer to the request in flight.
    pub fn wait(&mut self) -> Result<Captured, VisionError> {
        if !self.in_flight {
            return Err(CameraError::Failed("no frame was asked for".into()).into());
        }
        let left = FRAME_TIMEOUT.saturating_sub(self.asked_at.elapsed());
        let r = match self.results.recv_timeout(left) {
            Ok(r) => r,
            Err(RecvTimeoutError::Timeout) => {
                Err(CameraError::Timeout(FRAME_TIMEOUT.as_secs()).into())
            }
            Err(RecvTimeoutError::Disconnected) => Err(CameraError::Stopped.into()),
        };
        self.in_flight = false;
        self.note_camera(&r);
        r
    }

    /// Keeps the camera's description as its latest frame gave it.
    fn note_camera(&mut self, r: &Result<Captured, VisionError>) {
        if let Ok(c) = r
            && c.camera != self.describe
        {
            self.describe = c.camera.clone();
        }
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

/// What a capture is for.
#[derive(Clone, Copy, PartialEq)]
enum Use {
    /// A script or the tag search reads it: the camera's whole frame.
    Read,
    /// Only the dashboard's thumbnail shows it ([`Camera::preview_frame`]).
    Preview,
}

/// How far (rad) a joint may move between the frames fused into one: encoder jitter of an
/// arm at rest, a fraction of a millimetre at full reach.
const STILL_RAD: f64 = 1e-3;

/// A joint that changes more than this (rad) from one tick to the next is moving: a move's
/// slowest crawl, far above the readings of an arm at rest.
const TICK_STILL_RAD: f64 = 1e-5;

/// The arm as the station last told the thread: its joints (rad), and whether they changed
/// from the tick before.
#[derive(Clone, Copy, Default)]
struct ArmSeen {
    joints: Option<crate::kin::Joints>,
    moving: bool,
}

/// One capture: the frame (whole when `mode` is `Read`, fused from `frames` of them then), its
/// tags (searched when `tags`, else none) and thumbnail.
fn capture(
    camera: &mut Box<dyn Camera>,
    tracker: &mut TagTracker,
    joints: &Mutex<ArmSeen>,
    now: impl Fn() -> f64,
    (mode, frames): (Use, usize),
    tags: bool,
) -> Result<Captured, VisionError> {
    let read_arm = || *joints.lock().unwrap_or_else(|p| p.into_inner());
    let joints = read_arm().joints;
    let (frame, fused_from) = match mode {
        Use::Read if frames > 1 => (fused(camera, &read_arm, &now, frames)?, frames),
        Use::Read => (camera.frame(now())?, 1),
        Use::Preview => (camera.preview_frame(now())?, 1),
    };
    let tags = if tags {
        tracker.detect_frame(&frame)?
    } else {
        Vec::new()
    };
    let preview = Preview::of(&frame.rgb, frame.width, frame.height);
    Ok(Captured {
        frame,
        tags,
        preview,
        joints,
        camera: camera.describe(),
        fused: fused_from,
    })
}

/// `frames` frames fused into one ([`crate::camera::fuse`]), refused if the arm is moving or
/// moves while they are taken (a block in the jaws would be smeared over its path).
fn fused(
    camera: &mut Box<dyn Camera>,
    arm: &impl Fn() -> ArmSeen,
    now: &impl Fn() -> f64,
    frames: usize,
) -> Result<Frame, VisionError> {
    let first = arm();
    let moved = |why: &str| -> VisionError { not_still(why, frames).into() };
    if first.moving {
        return Err(moved("the arm is moving"));
    }
    let mut taken = Vec::with_capacity(frames);
    for k in 0..frames {
        taken.push(camera.frame(now())?);
        if let (Some(a), Some(b)) = (first.joints, arm().joints)
            && let Some((j, d)) = largest_change(&a, &b).filter(|(_, d)| *d > STILL_RAD)
        {
            return Err(moved(&format!(
                "the arm moved (joint {} by {d:.4} rad by frame {})",
                j + 1,
                k + 1
            )));
        }
    }
    Ok(crate::camera::fuse::fuse(&taken)?)
}

/// Why `frames` frames cannot be fused: the arm was not still (`why`, as "the arm is moving").
pub fn not_still(why: &str, frames: usize) -> CameraError {
    CameraError::Unfusable(format!(
        "{why} while {frames} frames were to be fused: fuse frames with the arm still (after its \
         move has ended)"
    ))
}

/// The joint that changed most from `a` to `b` and by how much (rad); None for no joints.
fn largest_change(a: &crate::kin::Joints, b: &crate::kin::Joints) -> Option<(usize, f64)> {
    a.as_slice()
        .iter()
        .zip(b.as_slice())
        .map(|(x, y)| (y - x).abs())
        .enumerate()
        .max_by(|x, y| x.1.total_cmp(&y.1))
}

/// The thread on request: one capture per request, at the request's station time.
fn on_request(
    mut camera: Box<dyn Camera>,
    mut tracker: TagTracker,
    joints: Arc<Mutex<ArmSeen>>,
    requests: Receiver<Request>,
    results: Sender<Result<Captured, VisionError>>,
    signal: &Signal,
) {
    while let Ok(req) = requests.recv() {
        req.tell(&mut tracker);
        let now = req.now;
        let r = capture(
            &mut camera,
            &mut tracker,
            &joints,
            || now,
            (Use::Read, req.frames),
            true,
        );
        if results.send(r).is_err() {
            break;
        }
        signal.bump();
    }
}

/// What the streaming thread shares with the station.
struct Streaming {
    fps: f64,
    live: Arc<Mutex<Live>>,
    clock: Arc<AtomicU64>,
    joints: Arc<Mutex<ArmSeen>>,
    keep_fps: Arc<AtomicU64>,
}

/// The streaming thread: a frame every 1/fps s (or as fast as the camera gives them, if
/// slower), a request answered by the next frame, taken at once.
fn stream(
    mut camera: Box<dyn Camera>,
    mut tracker: TagTracker,
    st: Streaming,
    requests: Receiver<Request>,
    results: Sender<Result<Captured, VisionError>>,
    signal: &Signal,
) {
    let period = Duration::from_secs_f64(1.0 / st.fps.clamp(0.1, 1000.0));
    let mut next = Instant::now();
    // The frames the request waiting to be answered fuses.
    let mut pending: Option<usize> = None;
    let mut tags_at: Option<Instant> = None;
    let mut kept_at: Option<Instant> = None;
    loop {
        let now = Instant::now();
        if pending.is_none() && now < next {
            match requests.recv_timeout(next - now) {
                Ok(r) => {
                    r.tell(&mut tracker);
                    pending = Some(r.frames);
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return,
            }
            continue;
        }
        loop {
            match requests.try_recv() {
                Ok(r) => {
                    r.tell(&mut tracker);
                    pending = Some(r.frames);
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => return,
            }
        }
        // On the rate's own clock, as a camera's shutter is: a frame that ran late (one with a
        // tag search) is made up by the next coming at once; more than a period behind (a
        // machine too slow for the rate), the clock starts again from now: no burst of frames.
        next += period;
        let now = Instant::now();
        if next + period < now {
            next = now;
        }
        let want_tags = pending.is_some() || tags_at.is_none_or(|t| t.elapsed() >= LIVE_TAGS_EVERY);
        let keep = f64::from_bits(st.keep_fps.load(Ordering::Relaxed));
        let want_whole = keep > 0.0
            && kept_at.is_none_or(|t| {
                t.elapsed().as_secs_f64() >= 1.0 / keep - period.as_secs_f64() / 2.0
            });
        let clock = || f64::from_bits(st.clock.load(Ordering::Relaxed));
        // A frame nobody reads (no request, no tag search due, none kept) is made for the
        // thumbnail.
        let mode = if want_tags || want_whole {
            Use::Read
        } else {
            Use::Preview
        };
        let r = capture(
            &mut camera,
            &mut tracker,
            &st.joints,
            clock,
            (mode, pending.unwrap_or(1)),
            want_tags,
        );
        {
            let mut live = st.live.lock().unwrap_or_else(|p| p.into_inner());
            match &r {
                Ok(c) => {
                    live.preview = Some(c.preview.clone());
                    if want_tags {
                        live.tags = c.tags.clone();
                        tags_at = Some(Instant::now());
                    }
                    if mode == Use::Read && keep > 0.0 {
                        live.latest = Some(Arc::new(c.frame.clone()));
                        if want_whole {
                            kept_at = Some(Instant::now());
                        }
                    }
                    live.times.push_back(Instant::now());
                    while live.times.len() > 30 {
                        live.times.pop_front();
                    }
                    live.frames += 1;
                    live.error = None;
                }
                Err(e) => live.error = Some(e.to_string()),
            }
        }
        if pending.take().is_some() {
            if results.send(r).is_err() {
                return;
            }
            signal.bump();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// A camera of 4 × 1 px frames whose depth is its frame count.
    struct Counting(u16);

    impl Camera for Counting {
        fn describe(&self) -> String {
            "counting".into()
        }
        fn intrinsics(&self) -> Intrinsics {
            Intrinsics {
                width: 4,
                height: 1,
                fx: 500.0,
                fy: 500.0,
                cx: 2.0,
                cy: 0.5,
                dist: [0.0; 5],
            }
        }
        fn frame(&mut self, now: f64) -> Result<Frame, CameraError> {
            self.0 += 1;
            Ok(Frame {
                width: 4,
                height: 1,
                rgb: vec![10 * self.0 as u8; 12],
                depth: vec![1000 + self.0; 4],
                depth_scale: 1.0,
                intrinsics: self.intrinsics(),
                timestamp: now,
                seq: self.0 as u64,
            })
        }
    }

    fn at(q: &[f64]) -> ArmSeen {
        ArmSeen {
            joints: Some(crate::kin::Joints::from_slice(q).expect("joints")),
            moving: false,
        }
    }

    #[test]
    fn frames_of_a_still_arm_are_fused_and_a_moving_arm_is_refused() {
        let mut cam: Box<dyn Camera> = Box::new(Counting(0));
        let still = || at(&[0.1, 0.2, 0.3]);
        let f = fused(&mut cam, &still, &|| 1.5, 5).expect("still");
        // Depths 1001..1005: the median 1003; colours 10..50: the mean 30.
        assert_eq!((f.depth[0], f.rgb[0], f.seq), (1003, 30, 5));

        // The arm moves 0.002 rad on joint 2 after the second frame.
        let calls = Cell::new(0);
        let creeping = || {
            calls.set(calls.get() + 1);
            at(&[0.1, if calls.get() > 2 { 0.202 } else { 0.2 }, 0.3])
        };
        let e = fused(&mut cam, &creeping, &|| 1.5, 5)
            .expect_err("moved")
            .to_string();
        assert!(
            e.contains("the arm moved (joint 2 by 0.0020 rad by frame 2)")
                && e.contains("with the arm still"),
            "{e}"
        );

        let moving = || ArmSeen {
            moving: true,
            ..still()
        };
        let e = fused(&mut cam, &moving, &|| 1.5, 3)
            .expect_err("moving")
            .to_string();
        assert!(e.contains("the arm is moving while 3 frames"), "{e}");
    }
}

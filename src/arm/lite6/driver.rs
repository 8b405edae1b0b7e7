//! The Lite 6 behind the [`Arm`] trait: commands over port 502, state from the 100 Hz report
//! stream on its own thread. A report stream that gives no complete, valid report for 200 ms
//! (silent, trickling, garbled, out of range) marks the arm as faulted (the runtime then stops
//! the task) and the driver reconnects in the background; motion never resumes by itself.
//! Every stop (the e-stop line, the runtime, a fault) goes through a stopper thread that sends
//! it on the command connection or, when that is gone or busy, on a fresh one, and repeats it
//! until the controller reads back state 4 or cannot be reached; the fault text says which.

use super::client::{Lite6Client, Lite6Error};
use super::codes::{error_text, mode, state};
use super::report;
use crate::arm::{
    Arm, ArmError, ArmMode, ArmState, GripperCommand, GripperState, StopLine, StopOutcome,
    StopTracker,
};
use crate::kin::{Joints, Pose, RobotModel};
use std::collections::VecDeque;
use std::io::{ErrorKind, Read};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// No report for this long means the connection is lost.
pub const REPORT_SILENCE: Duration = Duration::from_millis(200);
/// The longest a stop is repeated before the driver says it could not be confirmed.
pub const STOP_CONFIRM_WITHIN: Duration = Duration::from_secs(1);
/// Fewer valid reports than this in [`RATE_WINDOW`] is a fault (the stream sends 100 a second;
/// a trickle that completes a report now and then is not a live arm).
pub const MIN_REPORTS_PER_WINDOW: usize = 10;
/// The window over which the report rate is judged.
pub const RATE_WINDOW: Duration = Duration::from_millis(500);
/// The report stream's period: each report stands for this much of the arm's motion.
pub const REPORT_PERIOD: Duration = Duration::from_millis(10);
/// A joint may move at most this many times its speed limit's worth in one report (and
/// [`JUMP_SLACK_RAD`] more): anything further is a reading no arm makes.
pub const JUMP_FACTOR: f64 = 3.0;
/// Reading noise allowed on top of a joint's motion in one report (rad).
pub const JUMP_SLACK_RAD: f64 = 0.005;
/// A controller that reports "moving" while no joint moves for this long is not believed.
pub const FROZEN_AFTER: Duration = Duration::from_secs(1);
/// The gripper has no feedback; its state is the last command after this dwell (the lab's).
pub const GRIPPER_DWELL: Duration = Duration::from_secs(2);

/// Where the arm is: `lite6://HOST[:CMD_PORT][?report=PORT]` (defaults 502 and 30003).
#[derive(Clone, Debug, PartialEq)]
pub struct Lite6Address {
    /// Command socket.
    pub cmd: SocketAddr,
    /// "Real" report socket.
    pub report: SocketAddr,
}

impl std::str::FromStr for Lite6Address {
    type Err = String;
    fn from_str(url: &str) -> Result<Lite6Address, String> {
        let rest = url
            .strip_prefix("lite6://")
            .ok_or_else(|| format!("arm address {url:?}: write lite6://HOST[:PORT][?report=PORT], e.g. lite6://192.168.1.194"))?;
        let (hostport, query) = rest.split_once('?').unwrap_or((rest, ""));
        let with_port = if hostport
            .rsplit_once(':')
            .is_some_and(|(_, p)| p.parse::<u16>().is_ok())
        {
            hostport.to_string()
        } else {
            format!("{hostport}:502")
        };
        let cmd = with_port
            .to_socket_addrs()
            .map_err(|e| format!("arm address {url:?}: {e}"))?
            .next()
            .ok_or_else(|| format!("arm address {url:?} resolves to nothing"))?;
        let mut report_port = 30003;
        for kv in query.split('&').filter(|s| !s.is_empty()) {
            match kv.split_once('=') {
                Some(("report", p)) => {
                    report_port = p
                        .parse()
                        .map_err(|_| format!("arm address {url:?}: report={p} is not a port"))?
                }
                _ => {
                    return Err(format!(
                        "arm address {url:?}: unknown option {kv:?} (only report=PORT)"
                    ));
                }
            }
        }
        Ok(Lite6Address {
            cmd,
            report: SocketAddr::new(cmd.ip(), report_port),
        })
    }
}

#[derive(Debug)]
struct Live {
    report: Option<report::Report>,
    last_report: Instant,
    connected: bool,
    lost: Option<String>,
    /// A move was commanded and has not been seen to finish.
    pending: bool,
    /// Reports since the command in which the arm was not moving.
    settled: u32,
    estop_until: Option<Instant>,
    /// The arm stopped without our asking: read its error code before calling the move done.
    check_error: bool,
    /// The last error code read with GET_ERROR (the 100 Hz report does not carry it).
    error: u8,
    last_error_poll: Instant,
    gripper: GripperState,
    gripper_goal: GripperState,
    gripper_at: Instant,
    /// When the last valid reports came (for the rate check).
    report_times: VecDeque<Instant>,
    /// When the report stream was (re)opened.
    connected_at: Instant,
    /// The joints of the last report accepted on this connection (reports are checked
    /// against it: no joint jumps further than its speed allows).
    baseline: Option<[f64; 7]>,
    /// Since when the controller says "moving" with every joint standing still.
    frozen_since: Option<Instant>,
}

struct Inner {
    addr: Lite6Address,
    client: Mutex<Option<Lite6Client>>,
    live: Mutex<Live>,
    stop: AtomicBool,
    n: usize,
    /// Joint limits with a margin (rad): a report outside them is not a real arm's.
    limits: Vec<(f64, f64)>,
    /// Each joint's speed limit (rad/s), for the jump check.
    speeds: Vec<f64>,
    /// The joints' names, for faults that name one.
    names: Vec<String>,
    /// Wakes the stopper thread.
    stopper: Mutex<Sender<()>>,
    /// What became of the last stop: pending, confirmed, or not and why.
    stops: StopTracker,
}

/// The driver.
pub struct Lite6Arm {
    inner: Arc<Inner>,
    thread: Option<JoinHandle<()>>,
    stopper: Option<JoinHandle<()>>,
    version: String,
}

/// The Lite 6's stop line: the stopper thread, woken.
struct Lite6Stop(Arc<Inner>);

impl StopLine for Lite6Stop {
    fn stop(&self) {
        request_stop(&self.0);
    }
    fn outcome(&self) -> StopOutcome {
        self.0.stops.get()
    }
}

/// Asks the stopper thread to stop the arm (never blocks).
fn request_stop(inner: &Inner) {
    {
        let mut l = live(inner);
        l.pending = false;
        l.estop_until = Some(Instant::now() + Duration::from_secs(3));
    }
    inner.stops.ask();
    let _ = inner
        .stopper
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .send(());
}

/// Sends STOP (state 4) until the controller reads it back, on the command connection when it
/// is free and works, else on a fresh connection; gives up after [`STOP_CONFIRM_WITHIN`].
fn deliver_stop(inner: &Inner) {
    let deadline = Instant::now() + STOP_CONFIRM_WITHIN;
    let mut fresh: Option<Lite6Client> = None;
    let stop_and_read = |c: &mut Lite6Client| c.set_state(state::STOPPED).and_then(|()| c.state());
    loop {
        let mut confirmed = None;
        if fresh.is_none()
            && let Ok(mut g) = inner.client.try_lock()
            && let Some(c) = g.as_mut()
        {
            match stop_and_read(c) {
                Ok(st) => confirmed = Some((st, "the command connection")),
                // Unusable: drop it (the report thread reconnects) and use a fresh one.
                Err(_) => *g = None,
            }
        }
        if confirmed.is_none() {
            if fresh.is_none() {
                fresh = Lite6Client::connect(inner.addr.cmd, Duration::from_millis(200)).ok();
            }
            if let Some(c) = fresh.as_mut() {
                match stop_and_read(c) {
                    Ok(st) => confirmed = Some((st, "a fresh connection")),
                    Err(_) => fresh = None,
                }
            }
        }
        if let Some((st, via)) = confirmed
            && st == state::STOPPED
        {
            inner
                .stops
                .confirm(format!("the controller reads state 4; sent on {via}"));
            return;
        }
        if Instant::now() > deadline {
            inner.stops.fail(format!(
                "the Lite 6 at {} {} {} ms after the first STOP",
                inner.addr.cmd,
                match confirmed {
                    Some((st, _)) => format!("still reads state {st}"),
                    None => "cannot be reached".into(),
                },
                STOP_CONFIRM_WITHIN.as_millis()
            ));
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The stopper thread: one stop at a time, requests that come meanwhile are folded in.
fn stop_loop(inner: Arc<Inner>, wake: Receiver<()>) {
    while !inner.stop.load(Ordering::SeqCst) {
        match wake.recv_timeout(Duration::from_millis(50)) {
            Ok(()) => {
                while wake.try_recv().is_ok() {}
                deliver_stop(&inner);
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return,
        }
    }
}

fn live(i: &Inner) -> std::sync::MutexGuard<'_, Live> {
    i.live.lock().unwrap_or_else(|p| p.into_inner())
}

fn driver_err(e: Lite6Error) -> ArmError {
    ArmError::Driver(e.to_string())
}

/// The lab's start-up: motion enable, position mode, state 0.
fn startup(c: &mut Lite6Client) -> Result<(), Lite6Error> {
    let (err, _) = c.error_warn()?;
    if err != 0 {
        c.clean_error_warn()?;
    }
    c.motion_enable(true)?;
    c.set_mode(mode::POSITION)?;
    c.set_state(state::GO)
}

impl Lite6Arm {
    /// Connects (both sockets), runs the start-up sequence and starts the report thread.
    /// Never moves the arm.
    pub fn connect(addr: Lite6Address, model: Arc<RobotModel>) -> Result<Lite6Arm, ArmError> {
        let timeout = Duration::from_secs(2);
        let mut client = Lite6Client::connect(addr.cmd, timeout).map_err(|e| {
            ArmError::Driver(format!("cannot reach the Lite 6 at {}: {e}", addr.cmd))
        })?;
        let version = client.version().map_err(driver_err)?;
        startup(&mut client).map_err(driver_err)?;
        let reports = TcpStream::connect_timeout(&addr.report, timeout).map_err(|e| {
            ArmError::Driver(format!(
                "cannot open the report stream at {}: {e}",
                addr.report
            ))
        })?;
        let (wake_tx, wake_rx) = channel();
        let inner = Arc::new(Inner {
            addr,
            client: Mutex::new(Some(client)),
            live: Mutex::new(Live {
                report: None,
                last_report: Instant::now(),
                connected: true,
                lost: None,
                pending: false,
                settled: 0,
                estop_until: None,
                check_error: false,
                error: 0,
                last_error_poll: Instant::now(),
                gripper: GripperState::Open,
                gripper_goal: GripperState::Open,
                gripper_at: Instant::now(),
                report_times: VecDeque::new(),
                connected_at: Instant::now(),
                baseline: None,
                frozen_since: None,
            }),
            stop: AtomicBool::new(false),
            n: model.joints(),
            limits: model
                .limits()
                .iter()
                .map(|l| (l.min - 0.2, l.max + 0.2))
                .collect(),
            speeds: model.limits().iter().map(|l| l.speed).collect(),
            names: model.joint_names().to_vec(),
            stopper: Mutex::new(wake_tx),
            stops: StopTracker::default(),
        });
        let i2 = inner.clone();
        let thread = std::thread::Builder::new()
            .name("lite6-reports".into())
            .spawn(move || report_loop(i2, Some(reports)))
            .map_err(|e| ArmError::Driver(e.to_string()))?;
        let i3 = inner.clone();
        let stopper = std::thread::Builder::new()
            .name("lite6-stop".into())
            .spawn(move || stop_loop(i3, wake_rx))
            .map_err(|e| ArmError::Driver(e.to_string()))?;
        let arm = Lite6Arm {
            inner,
            thread: Some(thread),
            stopper: Some(stopper),
            version,
        };
        // Wait for the first report so that state() is meaningful at once.
        let t0 = Instant::now();
        while live(&arm.inner).report.is_none() {
            if t0.elapsed() > Duration::from_secs(2) {
                return Err(ArmError::Driver(format!(
                    "no report from {} within 2 s",
                    arm.inner.addr.report
                )));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(arm)
    }

    /// The controller's version string.
    pub fn version(&self) -> &str {
        &self.version
    }

    /// Runs `f` with the command connection; a failure drops it (the report thread reconnects).
    fn with_client<T>(
        &self,
        f: impl FnOnce(&mut Lite6Client) -> Result<T, Lite6Error>,
    ) -> Result<T, ArmError> {
        let mut guard = self.inner.client.lock().unwrap_or_else(|p| p.into_inner());
        let Some(c) = guard.as_mut() else {
            return Err(ArmError::Driver(
                "not connected to the Lite 6 (reconnecting)".into(),
            ));
        };
        match f(c) {
            Ok(v) => Ok(v),
            Err(e) => {
                if matches!(e, Lite6Error::Io(_) | Lite6Error::Timeout { .. }) {
                    *guard = None;
                }
                Err(driver_err(e))
            }
        }
    }

    /// The per-arm kinematic calibration (register 8).
    pub fn calibration(&self) -> Result<crate::kin::urdf::UrdfChain, ArmError> {
        self.with_client(|c| c.calibration())
    }

    /// The firmware's DH list (register 67).
    pub fn dh_list(&self) -> Result<Vec<f64>, ArmError> {
        self.with_client(|c| c.dh())
    }

    /// Collision sensitivity and self-collision check, as the lab's `initialize()` sets them.
    pub fn set_collision(&self, sensitivity: u8, self_collision: bool) -> Result<(), ArmError> {
        self.with_client(|c| {
            c.set_self_collision(self_collision)?;
            c.set_collision_sensitivity(sensitivity)
        })
    }
}

impl Drop for Lite6Arm {
    fn drop(&mut self) {
        self.inner.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if let Some(t) = self.stopper.take() {
            let _ = t.join();
        }
    }
}

/// Reads reports, tracks motion completion and the e-stop, detects silence, reconnects.
fn report_loop(inner: Arc<Inner>, mut stream: Option<TcpStream>) {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    let mut last_retry = Instant::now();
    while !inner.stop.load(Ordering::SeqCst) {
        let Some(s) = stream.as_mut() else {
            // Reconnect both sockets every 250 ms; run the start-up again (no motion).
            if last_retry.elapsed() >= Duration::from_millis(250) {
                last_retry = Instant::now();
                if let Ok(mut c) = Lite6Client::connect(inner.addr.cmd, Duration::from_millis(200))
                    && startup(&mut c).is_ok()
                    && let Ok(r) =
                        TcpStream::connect_timeout(&inner.addr.report, Duration::from_millis(200))
                {
                    *inner.client.lock().unwrap_or_else(|p| p.into_inner()) = Some(c);
                    stream = Some(r);
                    buf.clear();
                    let mut l = live(&inner);
                    l.last_report = Instant::now();
                    l.connected_at = Instant::now();
                    l.report_times.clear();
                    l.baseline = None;
                    l.frozen_since = None;
                    l.connected = true;
                    // Latched until a person restarts: the runtime must see that the
                    // connection was lost even if it came back between two of its ticks.
                    l.lost = Some(
                        "the connection to the Lite 6 was lost and is back; nothing moved (restart the task)".into(),
                    );
                    l.pending = false;
                    continue;
                }
            }
            std::thread::sleep(Duration::from_millis(20));
            continue;
        };
        let _ = s.set_read_timeout(Some(Duration::from_millis(20)));
        match s.read(&mut chunk) {
            Ok(0) => stream = None,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => stream = None,
        }
        let mut bad: Option<String> = None;
        while buf.len() >= 4 {
            let size = u32::from_be_bytes([buf[0], buf[1], buf[2], buf[3]]) as usize;
            if !(report::REAL_LEN..=4096).contains(&size) {
                // Out of step: drop the connection and start again.
                bad = Some(format!("a report of {size} bytes (out of step)"));
                break;
            }
            if buf.len() < size {
                break;
            }
            let frame: Vec<u8> = buf.drain(..size).collect();
            match report::parse(&frame).and_then(|r| {
                check_report(&inner, &r)?;
                Ok(r)
            }) {
                Ok(r) => on_report(&inner, r),
                Err(e) => {
                    bad = Some(format!("an invalid report ({e})"));
                    break;
                }
            }
        }
        poll_error(&inner);
        let why = {
            let l = live(&inner);
            let recent = l.report_times.len();
            if let Some(b) = bad {
                Some(format!("the Lite 6 sent {b}"))
            } else if l.last_report.elapsed() > REPORT_SILENCE {
                Some(format!(
                    "no valid report from {} for {} ms",
                    inner.addr.report,
                    REPORT_SILENCE.as_millis()
                ))
            } else if l.connected_at.elapsed() > RATE_WINDOW && recent < MIN_REPORTS_PER_WINDOW {
                Some(format!(
                    "the report stream from {} is too slow ({recent} reports in {} ms, 50 expected)",
                    inner.addr.report,
                    RATE_WINDOW.as_millis()
                ))
            } else if stream.is_none() {
                Some(format!(
                    "the report stream from {} closed",
                    inner.addr.report
                ))
            } else {
                None
            }
        };
        if let Some(why) = why {
            let mut l = live(&inner);
            let was_connected = l.connected;
            if l.connected {
                l.connected = false;
                l.pending = false;
                last_retry = Instant::now();
                l.lost = Some(format!(
                    "connection to the Lite 6 lost: {why}; reconnecting"
                ));
            }
            buf.clear();
            drop(l);
            stream = None;
            *inner.client.lock().unwrap_or_else(|p| p.into_inner()) = None;
            if was_connected {
                // Whatever the arm was doing, it must not go on doing it unwatched.
                request_stop(&inner);
            }
        }
    }
}

/// Reads the error code when the arm stopped by itself, and once a second anyway: the "real"
/// report carries state and mode but not the codes.
fn poll_error(inner: &Inner) {
    let due = {
        let l = live(inner);
        l.connected && (l.check_error || l.last_error_poll.elapsed() >= Duration::from_secs(1))
    };
    if !due {
        return;
    }
    let code = match inner.client.try_lock() {
        Ok(mut g) => match g.as_mut() {
            Some(c) => c.error_warn().ok().map(|(e, _)| e),
            None => None,
        },
        // The runtime is using the connection; try again on the next report.
        Err(_) => return,
    };
    let mut l = live(inner);
    l.last_error_poll = Instant::now();
    // The move that stopped by itself is done only once its error code is known: a read that
    // failed (a reply late on a loaded machine) is asked again at the next report, never taken
    // for "no error" (a task once ended "finished" after a controller error so).
    if let Some(e) = code {
        l.error = e;
        if l.check_error {
            l.check_error = false;
            l.pending = false;
        }
    }
}

/// A report a real arm could send: finite joints within the limits (with a margin) and a
/// finite pose. Anything else means the stream cannot be trusted and nothing is commanded
/// from it.
fn check_report(inner: &Inner, r: &report::Report) -> Result<(), report::ReportError> {
    for (i, (&q, &(lo, hi))) in r.joints.iter().zip(&inner.limits).enumerate() {
        if !q.is_finite() || q < lo || q > hi {
            return Err(report::ReportError::Implausible(format!(
                "joint {} = {q} rad, outside [{lo:.3}, {hi:.3}]",
                i + 1
            )));
        }
    }
    if let Some(p) = r.pose.iter().find(|p| !p.is_finite() || p.abs() > 1e5) {
        return Err(report::ReportError::Implausible(format!(
            "a pose value of {p}"
        )));
    }
    check_motion(inner, r)
}

/// A report consistent with the last: no joint further than its speed allows in one report
/// interval, and no "moving" with every joint still for longer than [`FROZEN_AFTER`].
fn check_motion(inner: &Inner, r: &report::Report) -> Result<(), report::ReportError> {
    let mut l = live(inner);
    let Some(prev) = l.baseline else {
        return Ok(());
    };
    let mut still = true;
    for (i, speed) in inner.speeds.iter().enumerate() {
        let step = (r.joints[i] - prev[i]).abs();
        let allowed = speed * REPORT_PERIOD.as_secs_f64() * JUMP_FACTOR + JUMP_SLACK_RAD;
        if step > allowed {
            return Err(report::ReportError::Implausible(format!(
                "{} (joint {}) jumped {step:.3} rad in one report, from {:.3} to {:.3} rad; at its {speed:.2} rad/s an arm moves at most {allowed:.3}",
                inner.names.get(i).map_or("?", String::as_str),
                i + 1,
                prev[i],
                r.joints[i]
            )));
        }
        still &= step < 1e-6;
    }
    if r.state == state::MOVING && still {
        let since = *l.frozen_since.get_or_insert_with(Instant::now);
        if since.elapsed() >= FROZEN_AFTER {
            return Err(report::ReportError::Implausible(format!(
                "reports saying \"moving\" for {} ms while no joint moved (a controller that is not what it reports)",
                since.elapsed().as_millis()
            )));
        }
    } else {
        l.frozen_since = None;
    }
    Ok(())
}

fn on_report(inner: &Inner, r: report::Report) {
    let mut resend_stop = false;
    {
        let mut l = live(inner);
        let now = Instant::now();
        l.last_report = now;
        l.baseline = Some(r.joints);
        l.report_times.push_back(now);
        while l
            .report_times
            .front()
            .is_some_and(|t| now.duration_since(*t) > RATE_WINDOW)
        {
            l.report_times.pop_front();
        }
        if l.pending {
            // As the SDK polls older firmware: finished once the state leaves "moving" for two
            // reports in a row; a state of 4 or more is an error or a stop.
            if r.state == state::MOVING {
                l.settled = 0;
            } else if r.state >= state::STOPPED && l.estop_until.is_none() {
                // Stopped by itself: the move is not done until we know why.
                l.check_error = true;
            } else {
                l.settled += 1;
                if l.settled >= 2 || r.state >= state::STOPPED {
                    l.pending = false;
                }
            }
        }
        if r.state < state::PAUSED && r.state != state::GO {
            // A healthy state again (after set_state(0)): any error was cleared.
            l.error = 0;
        }
        if let Some(until) = l.estop_until {
            if r.state == state::STOPPED || Instant::now() > until {
                l.estop_until = None;
            } else {
                resend_stop = true;
            }
        }
        l.report = Some(r);
    }
    if resend_stop {
        // `emergency_stop()`: set_state(4) repeated until the state reads 4.
        if let Ok(mut g) = inner.client.try_lock()
            && let Some(c) = g.as_mut()
        {
            let _ = c.set_state(state::STOPPED);
        }
    }
}

impl Arm for Lite6Arm {
    fn describe(&self) -> String {
        format!("lite6://{}", self.inner.addr.cmd)
    }

    fn state(&self) -> ArmState {
        let mut l = live(&self.inner);
        if l.gripper == GripperState::Moving && l.gripper_at.elapsed() >= GRIPPER_DWELL {
            l.gripper = l.gripper_goal;
        }
        let n = self.inner.n;
        let vendor_pose = l.report.as_ref().map(|r| r.pose);
        let stops = self.inner.stops.get();
        // After a stop the controller's own word counts: a report still saying "moving" is
        // an arm that moves, whatever we asked of it.
        let reported_moving = l.report.as_ref().is_some_and(|r| r.state == state::MOVING)
            && (stops.is_pending() || stops.is_not_confirmed());
        let (joints, armmode, fault) = match &l.report {
            Some(r) => {
                let m = if r.state == state::STOPPED {
                    ArmMode::Stopped
                } else {
                    match r.mode {
                        mode::TEACH => ArmMode::Teach,
                        mode::JOINT_VELOCITY => ArmMode::Jog,
                        _ => ArmMode::Position,
                    }
                };
                // Warnings (an IK query without a solution, say) are not faults.
                let code = if r.error != 0 { r.error } else { l.error };
                let fault = (code != 0).then(|| error_text(code));
                (
                    Joints::from_slice(&r.joints[..n]).unwrap_or_else(|_| Joints::zeros(n)),
                    m,
                    fault,
                )
            }
            None => (Joints::zeros(n), ArmMode::Stopped, None),
        };
        ArmState {
            joints,
            velocities: Joints::zeros(n),
            moving: l.pending || reported_moving,
            mode: armmode,
            gripper: l.gripper,
            fault: l.lost.clone().or(fault).map(|f| match stops.describe() {
                Some(n) => format!("{f} — {n}"),
                None => f,
            }),
            vendor_pose,
        }
    }

    fn move_joints(&mut self, target: &[f64], speed: f64, accel: f64) -> Result<(), ArmError> {
        // After a stop or an error the arm must be enabled again; a stop we sent may not show
        // in a report yet (they come every 10 ms, the next command can be sooner).
        let needs_reset = {
            let l = live(&self.inner);
            l.report
                .as_ref()
                .is_some_and(|r| r.state >= state::PAUSED || r.error != 0)
                || l.estop_until.is_some_and(|t| Instant::now() < t)
        };
        let reply = self.with_client(|c| {
            if needs_reset {
                // After a stop or an error the lab re-enables before moving again.
                startup(c)?;
            }
            c.move_joints(target, speed, accel)
        })?;
        if reply.status() & super::proto::status::NOT_READY != 0 {
            return Err(ArmError::Driver(
                "the Lite 6 refused the move: not ready (check the state, mode and errors)".into(),
            ));
        }
        let mut l = live(&self.inner);
        l.pending = true;
        l.settled = 0;
        Ok(())
    }

    fn stop(&mut self) {
        request_stop(&self.inner);
    }

    fn stop_outcome(&self) -> StopOutcome {
        self.inner.stops.get()
    }

    fn stop_handle(&self) -> Option<crate::arm::StopHandle> {
        Some(Arc::new(Lite6Stop(self.inner.clone())))
    }

    fn gripper(&mut self, cmd: GripperCommand) -> Result<(), ArmError> {
        self.with_client(|c| c.gripper(cmd))?;
        let mut l = live(&self.inner);
        match cmd {
            GripperCommand::Stop => {
                l.gripper = GripperState::Stopped;
                l.gripper_goal = GripperState::Stopped;
            }
            GripperCommand::Open | GripperCommand::Close => {
                l.gripper = GripperState::Moving;
                l.gripper_goal = if cmd == GripperCommand::Open {
                    GripperState::Open
                } else {
                    GripperState::Closed
                };
                l.gripper_at = Instant::now();
            }
        }
        Ok(())
    }

    fn set_teach(&mut self, on: bool) -> Result<(), ArmError> {
        self.with_client(|c| {
            c.set_mode(if on { mode::TEACH } else { mode::POSITION })?;
            c.set_state(state::GO)
        })
    }

    fn jog(&mut self, velocities: &[f64]) -> Result<(), ArmError> {
        let stop = velocities.iter().all(|v| *v == 0.0);
        self.with_client(|c| {
            if stop {
                c.joint_velocity(velocities)?;
                c.set_mode(mode::POSITION)?;
                c.set_state(state::GO)
            } else {
                c.set_mode(mode::JOINT_VELOCITY)?;
                c.set_state(state::GO)?;
                c.joint_velocity(velocities)
            }
        })
    }

    fn set_joints_free(&mut self, _q: &[f64]) -> Result<(), ArmError> {
        Err(ArmError::Mode(
            "the real arm is moved by hand in teach mode, not from the keyboard".into(),
        ))
    }

    fn firmware_dh(&mut self) -> Option<Vec<f64>> {
        self.dh_list().ok()
    }

    fn calibration(&mut self) -> Option<Vec<[f64; 6]>> {
        Lite6Arm::calibration(self).ok().map(|c| c.rows().to_vec())
    }

    fn acknowledge(&mut self) {
        let mut l = live(&self.inner);
        if l.connected {
            l.lost = None;
            self.inner.stops.acknowledge();
        }
    }

    fn vendor_fk(&mut self, q: &[f64]) -> Option<Pose> {
        let p = self.with_client(|c| c.fk(q)).ok()?;
        Some(Pose::from_array([p[0], p[1], p[2], p[3], p[4], p[5]]))
    }
}

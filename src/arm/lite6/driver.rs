//! The Lite 6 behind the [`Arm`] trait: commands over port 502, state from the 100 Hz report
//! stream on its own thread. A report stream that gives no complete, valid report for 200 ms
//! (silent, trickling, garbled, out of range) marks the arm as faulted (the runtime then stops
//! the task) and the driver reconnects in the background; motion never resumes by itself.
//! Every stop (the e-stop line, the runtime, a fault) goes through a stopper thread that sends
//! it on the command connection or, when that is gone or busy, on a fresh one, and repeats it
//! until the controller reads back state 4 or cannot be reached; the fault text says which.

mod reports;

use super::client::{Lite6Client, Lite6Error};
use super::codes::{error_text, mode, state};
use super::report;
use crate::arm::{
    Arm, ArmError, ArmMode, ArmState, FreeDrive, GripperCommand, GripperDrive, GripperState,
    StopLine, StopOutcome, StopTracker, VendorInfo,
};
use crate::kin::{Joints, Pose, RobotModel};
use reports::report_loop;
use std::collections::VecDeque;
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

    fn acknowledge(&mut self) {
        let mut l = live(&self.inner);
        if l.connected {
            l.lost = None;
            self.inner.stops.acknowledge();
        }
    }

    fn gripper(&mut self) -> Option<&mut dyn GripperDrive> {
        Some(self)
    }

    fn free_drive(&mut self) -> Option<&mut dyn FreeDrive> {
        Some(self)
    }

    fn vendor(&mut self) -> Option<&mut dyn VendorInfo> {
        Some(self)
    }
}

impl GripperDrive for Lite6Arm {
    fn grip(&mut self, cmd: GripperCommand) -> Result<(), ArmError> {
        self.with_client(|c| c.gripper(cmd))?;
        let mut l = live(&self.inner);
        match cmd {
            GripperCommand::Stop => {
                l.gripper = GripperState::Stopped;
                l.gripper_goal = GripperState::Stopped;
            }
            GripperCommand::Open | GripperCommand::Close => {
                l.gripper = GripperState::Moving;
                l.gripper_goal = cmd.goal();
                l.gripper_at = Instant::now();
            }
        }
        Ok(())
    }
}

impl FreeDrive for Lite6Arm {
    fn set_teach(&mut self, on: bool) -> Result<(), ArmError> {
        self.with_client(|c| {
            c.set_mode(if on { mode::TEACH } else { mode::POSITION })?;
            c.set_state(state::GO)
        })
    }
}

impl VendorInfo for Lite6Arm {
    fn vendor_fk(&mut self, q: &[f64]) -> Result<Pose, ArmError> {
        let p = self.with_client(|c| c.fk(q))?;
        Ok(Pose::from_array([p[0], p[1], p[2], p[3], p[4], p[5]]))
    }

    fn calibration(&mut self) -> Result<Vec<[f64; 6]>, ArmError> {
        Lite6Arm::calibration(self).map(|c| c.rows().to_vec())
    }

    fn firmware_dh(&mut self) -> Result<Vec<f64>, ArmError> {
        self.dh_list()
    }
}

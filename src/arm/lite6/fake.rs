//! A fake Lite 6 controller on loopback that speaks the real protocol: the command port, the
//! "real" report (100 Hz) and optionally the "rich" report (5 Hz, what UFACTORY's Python SDK
//! reads by default). It moves its joints at the commanded speed, answers FK/IK/DH from its own
//! kinematics (nominal, or a per-arm calibration that it also serves on register 8), tracks the
//! gripper outputs, and injects faults on request.
//!
//! SDK-visible choices (reference §3): it echoes the protocol id it receives, reports robot
//! type 9 and brake/enable bits 0x3F, sends exact report lengths, and reports firmware 1.12.10
//! (below 2.0.102, so the SDK polls the state instead of waiting for feedback frames).

use super::codes::{TOOL_DO_ADDR, TOOL_DO_ADDR_ALT, mode, reg, state};
use super::proto::{Frame, FrameReader, f32s, read_f32s, status};
use super::report::{self, Report, RichExtras};
use crate::kin::urdf::UrdfChain;
use crate::kin::{EndPoint, Pose, RobotModel};
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The version string the fake reports (axis, type, arm SN, box SN, firmware).
pub const VERSION: &str = "6,9,LI1006F00000,AC1302F00000,v1.12.10";

/// How to run the fake.
#[derive(Clone)]
pub struct FakeOptions {
    /// Address to listen on (loopback).
    pub host: String,
    /// Command port (0: any free port).
    pub cmd_port: u16,
    /// "Real" report port (0: any).
    pub report_port: u16,
    /// "Rich" report port (the SDK's default), if wanted.
    pub rich_port: Option<u16>,
    /// The nominal robot (its DH list is what register 67 returns).
    pub model: Arc<RobotModel>,
    /// The arm's "true" kinematics: a calibrated chain; nominal when `None`.
    pub calibration: Option<UrdfChain>,
}

/// A fault to inject.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// Close every connection now (like a cable pulled); new ones are still accepted.
    DropConnections,
    /// Raise a controller error code (state 4, motion stops).
    Error(u8),
    /// Refuse motion commands (reply "not ready") while true.
    RefuseMotion(bool),
    /// Stop sending reports while true, keeping the connections open (a hung controller or a
    /// cable pulled without a reset: no FIN ever arrives).
    SilenceReports(bool),
    /// Send the report stream wrong in this way from now on (`None`: right again).
    Reports(Option<ReportFault>),
    /// Never answer motion commands while true (the move still starts).
    SwallowMoveReplies(bool),
    /// Answer STOP (state 4) as done but go on moving while true (a controller that lies).
    IgnoreStop(bool),
}

/// Ways a report stream can go wrong.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReportFault {
    /// Random bytes instead of reports.
    Garbage,
    /// A length field of 0x7FFFFFFF.
    HugeLength,
    /// Half of one report, then nothing (the connection stays open).
    HalfThenSilence,
    /// The state/mode byte 0xFF.
    StateFF,
    /// A report whose length field says 20 bytes.
    Short,
    /// Reports one byte every 2 ms.
    Trickle,
    /// NaN joint angles.
    NanJoints,
    /// One report with the shoulder 0.8 rad off, then right again (the fault clears itself).
    ShoulderJump,
    /// The joints reported as they were when the fault began, the state as it is ("moving"
    /// while the move goes on unseen).
    FrozenJoints,
}

/// What the fake controller holds.
#[derive(Clone, Debug)]
struct Controller {
    joints: [f64; 7],
    target: Option<([f64; 7], f64)>,
    mode: u8,
    state: u8,
    error: u8,
    warn: u8,
    enabled: bool,
    tool_do: [bool; 5],
    refuse_motion: bool,
    ignore_stop: bool,
    collision_sensitivity: u8,
    self_collision: bool,
    moves: u64,
}

struct Shared {
    ctl: Mutex<Controller>,
    stop: AtomicBool,
    /// Bumped to make every connection close.
    epoch: AtomicU64,
    /// Reports are not sent while set.
    silent: AtomicBool,
    /// How the report stream is broken, if it is.
    report_fault: Mutex<Option<ReportFault>>,
    /// Motion commands get no reply while set.
    swallow_moves: AtomicBool,
    /// Reports sent so far, on every stream: the controller's clock (see [`motion_loop`]).
    reports_sent: AtomicU64,
    model: Arc<RobotModel>,
    chain: UrdfChain,
}

/// A running fake controller; dropping it shuts it down.
pub struct FakeLite6 {
    shared: Arc<Shared>,
    cmd_addr: SocketAddr,
    report_addr: SocketAddr,
    rich_addr: Option<SocketAddr>,
    threads: Vec<JoinHandle<()>>,
}

fn lock(s: &Shared) -> std::sync::MutexGuard<'_, Controller> {
    s.ctl.lock().unwrap_or_else(|p| p.into_inner())
}

impl FakeLite6 {
    /// Starts listening; returns once the ports are bound.
    pub fn start(opts: FakeOptions) -> std::io::Result<FakeLite6> {
        let n = opts.model.joints();
        let nominal = opts.model.urdf().cloned().ok_or_else(|| {
            std::io::Error::other(format!(
                "{} has no [urdf] origins in its config",
                opts.model.name()
            ))
        })?;
        // The controller stores its chain in f32 and computes with it.
        let chain = opts.calibration.clone().unwrap_or(nominal).as_f32();
        if chain.joints() != n {
            return Err(std::io::Error::other(
                "the calibration's joint count differs from the robot's",
            ));
        }
        let mut joints = [0.0; 7];
        if let Some(home) = opts.model.pose("home") {
            joints[..n].copy_from_slice(&home);
        }
        let shared = Arc::new(Shared {
            ctl: Mutex::new(Controller {
                joints,
                target: None,
                mode: mode::POSITION,
                state: state::READY,
                error: 0,
                warn: 0,
                enabled: true,
                tool_do: [false; 5],
                refuse_motion: false,
                ignore_stop: false,
                collision_sensitivity: 3,
                self_collision: false,
                moves: 0,
            }),
            stop: AtomicBool::new(false),
            reports_sent: AtomicU64::new(0),
            epoch: AtomicU64::new(0),
            silent: AtomicBool::new(false),
            report_fault: Mutex::new(None),
            swallow_moves: AtomicBool::new(false),
            model: opts.model.clone(),
            chain,
        });
        let bind = |port: u16| -> std::io::Result<TcpListener> {
            let l = TcpListener::bind((opts.host.as_str(), port))?;
            l.set_nonblocking(true)?;
            Ok(l)
        };
        let cmd = bind(opts.cmd_port)?;
        let real = bind(opts.report_port)?;
        let rich = match opts.rich_port {
            Some(p) => Some(bind(p)?),
            None => None,
        };
        let cmd_addr = cmd.local_addr()?;
        let report_addr = real.local_addr()?;
        let rich_addr = rich.as_ref().map(|l| l.local_addr()).transpose()?;
        let mut threads = Vec::new();
        let s = shared.clone();
        threads.push(std::thread::spawn(move || {
            accept_loop(cmd, s, Kind::Command)
        }));
        let s = shared.clone();
        threads.push(std::thread::spawn(move || {
            accept_loop(
                real,
                s,
                Kind::Report(report::REAL_LEN, Duration::from_millis(10)),
            )
        }));
        if let Some(l) = rich {
            let s = shared.clone();
            threads.push(std::thread::spawn(move || {
                accept_loop(
                    l,
                    s,
                    Kind::Report(report::RICH_LEN, Duration::from_millis(200)),
                )
            }));
        }
        let s = shared.clone();
        threads.push(std::thread::spawn(move || motion_loop(s)));
        Ok(FakeLite6 {
            shared,
            cmd_addr,
            report_addr,
            rich_addr,
            threads,
        })
    }

    /// The command port's address.
    pub fn cmd_addr(&self) -> SocketAddr {
        self.cmd_addr
    }

    /// The real report port's address.
    pub fn report_addr(&self) -> SocketAddr {
        self.report_addr
    }

    /// The rich report port's address.
    pub fn rich_addr(&self) -> Option<SocketAddr> {
        self.rich_addr
    }

    /// The `lite6://` address of this fake for `--arm`.
    pub fn url(&self) -> String {
        format!(
            "lite6://{}?report={}",
            self.cmd_addr,
            self.report_addr.port()
        )
    }

    /// Joint angles (rad).
    pub fn joints(&self) -> Vec<f64> {
        lock(&self.shared).joints[..self.shared.model.joints()].to_vec()
    }

    /// Tool digital outputs DO0 and DO1 (the gripper's two lines).
    pub fn gripper_outputs(&self) -> (bool, bool) {
        let c = lock(&self.shared);
        (c.tool_do[0], c.tool_do[1])
    }

    /// The state byte and the error code.
    pub fn state(&self) -> (u8, u8) {
        let c = lock(&self.shared);
        (c.state, c.error)
    }

    /// Joint moves accepted so far.
    pub fn moves(&self) -> u64 {
        lock(&self.shared).moves
    }

    /// Injects a fault.
    pub fn inject(&self, fault: Fault) {
        match fault {
            Fault::DropConnections => {
                self.shared.epoch.fetch_add(1, Ordering::SeqCst);
            }
            Fault::Error(code) => {
                let mut c = lock(&self.shared);
                c.error = code;
                c.state = state::STOPPED;
                c.target = None;
            }
            Fault::RefuseMotion(on) => lock(&self.shared).refuse_motion = on,
            Fault::SilenceReports(on) => self.shared.silent.store(on, Ordering::SeqCst),
            Fault::Reports(f) => {
                *self
                    .shared
                    .report_fault
                    .lock()
                    .unwrap_or_else(|p| p.into_inner()) = f
            }
            Fault::SwallowMoveReplies(on) => self.shared.swallow_moves.store(on, Ordering::SeqCst),
            Fault::IgnoreStop(on) => lock(&self.shared).ignore_stop = on,
        }
    }

    /// The fake's own FK (its true, possibly calibrated, kinematics) of `q`.
    pub fn true_fk(&self, q: &[f64]) -> Option<Pose> {
        self.shared.chain.fk(q).ok().map(|f| f.pose())
    }
}

impl Drop for FakeLite6 {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.epoch.fetch_add(1, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[derive(Clone, Copy)]
enum Kind {
    Command,
    Report(usize, Duration),
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>, kind: Kind) {
    let mut workers: Vec<JoinHandle<()>> = Vec::new();
    while !shared.stop.load(Ordering::SeqCst) {
        match listener.accept() {
            Ok((stream, _)) => {
                let s = shared.clone();
                let epoch = shared.epoch.load(Ordering::SeqCst);
                workers.push(std::thread::spawn(move || {
                    let _ = stream.set_nodelay(true);
                    match kind {
                        Kind::Command => serve_commands(stream, &s, epoch),
                        Kind::Report(len, period) => serve_reports(stream, &s, epoch, len, period),
                    }
                }));
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(5))
            }
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
        workers.retain(|w| !w.is_finished());
    }
    for w in workers {
        let _ = w.join();
    }
}

fn alive(s: &Shared, epoch: u64) -> bool {
    !s.stop.load(Ordering::SeqCst) && s.epoch.load(Ordering::SeqCst) == epoch
}

fn serve_reports(mut stream: TcpStream, s: &Shared, epoch: u64, len: usize, period: Duration) {
    let mut next = Instant::now();
    let mut frozen: Option<[f64; 7]> = None;
    while alive(s, epoch) {
        let fault = *s.report_fault.lock().unwrap_or_else(|p| p.into_inner());
        let bytes = {
            let c = lock(s);
            let mut joints = c.joints;
            match fault {
                Some(ReportFault::ShoulderJump) => {
                    joints[1] += 0.8;
                    *s.report_fault.lock().unwrap_or_else(|p| p.into_inner()) = None;
                }
                Some(ReportFault::FrozenJoints) => joints = *frozen.get_or_insert(joints),
                _ => frozen = None,
            }
            let pose = s
                .chain
                .fk(&c.joints[..s.model.joints()])
                .map(|f| f.pose().to_array())
                .unwrap_or([0.0; 6]);
            let r = Report {
                state: c.state,
                mode: c.mode,
                cmd_num: 0,
                joints,
                pose,
                error: c.error,
                warn: c.warn,
            };
            let extras = RichExtras {
                error: c.error,
                warn: c.warn,
                collision_sensitivity: c.collision_sensitivity,
                version: "v1.12.10".into(),
                self_collision: c.self_collision,
            };
            report::build(&r, len, &extras)
        };
        let mut bytes = bytes;
        match fault {
            None | Some(ReportFault::ShoulderJump | ReportFault::FrozenJoints) => {}
            Some(ReportFault::Garbage) => {
                for (i, b) in bytes.iter_mut().enumerate() {
                    *b = (i as u8).wrapping_mul(151).wrapping_add(17);
                }
            }
            Some(ReportFault::HugeLength) => {
                bytes[..4].copy_from_slice(&0x7FFF_FFFFu32.to_be_bytes())
            }
            Some(ReportFault::StateFF) => bytes[4] = 0xFF,
            Some(ReportFault::Short) => bytes[..4].copy_from_slice(&20u32.to_be_bytes()),
            Some(ReportFault::NanJoints) => bytes[7..11].copy_from_slice(&f32::NAN.to_le_bytes()),
            Some(ReportFault::HalfThenSilence) => {
                let _ = stream.write_all(&bytes[..bytes.len() / 2]);
                while alive(s, epoch)
                    && *s.report_fault.lock().unwrap_or_else(|p| p.into_inner())
                        == Some(ReportFault::HalfThenSilence)
                {
                    std::thread::sleep(Duration::from_millis(10));
                }
                return;
            }
            Some(ReportFault::Trickle) => {
                for b in &bytes {
                    if !alive(s, epoch) || stream.write_all(&[*b]).is_err() {
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
                continue;
            }
        }
        if !s.silent.load(Ordering::SeqCst) {
            if stream.write_all(&bytes).is_err() {
                return;
            }
            s.reports_sent.fetch_add(1, Ordering::SeqCst);
        }
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
}

fn serve_commands(mut stream: TcpStream, s: &Shared, epoch: u64) {
    let _ = stream.set_read_timeout(Some(Duration::from_millis(20)));
    let mut reader = FrameReader::requests();
    let mut buf = [0u8; 4096];
    while alive(s, epoch) {
        match stream.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => reader.push(&buf[..n]),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => continue,
            Err(_) => return,
        }
        loop {
            match reader.next_frame() {
                Ok(Some(f)) => {
                    let is_move = matches!(
                        f.body.first().copied(),
                        Some(reg::MOVE_JOINT | reg::MOVE_HOME)
                    );
                    if let Some(reply) = handle(s, &f)
                        && !(is_move && s.swallow_moves.load(Ordering::SeqCst))
                        && stream.write_all(&reply.encode()).is_err()
                    {
                        return;
                    }
                }
                Ok(None) => break,
                // Framing lost: a real controller drops such a client too.
                Err(_) => return,
            }
        }
    }
}

/// The status byte for replies given the controller's codes.
fn status_of(c: &Controller) -> u8 {
    let mut st = 0;
    if c.error != 0 {
        st |= status::ERROR;
    }
    if c.warn != 0 {
        st |= status::WARNING;
    }
    st
}

fn joints_param(f: &Frame) -> Option<[f64; 7]> {
    let v = read_f32s(f.register(), f.params(), 7).ok()?;
    let mut q = [0.0; 7];
    q.copy_from_slice(&v);
    Some(q)
}

/// What a command's reply carries: its data and the status bits the command itself adds to
/// the controller's (a refused or malformed command).
struct Answer {
    data: Vec<u8>,
    status: u8,
}

impl Answer {
    fn data(data: Vec<u8>) -> Answer {
        Answer { data, status: 0 }
    }

    fn empty() -> Answer {
        Answer::data(Vec::new())
    }

    fn flag(status: u8) -> Answer {
        Answer {
            data: Vec::new(),
            status,
        }
    }
}

/// The reply to one command frame (None for a heartbeat, which gets none), the controller
/// changed as the real one would be.
fn handle(s: &Shared, f: &Frame) -> Option<Frame> {
    let r = f.register();
    if r == reg::HEARTBEAT {
        return None;
    }
    let n = s.model.joints();
    let mut c = lock(s);
    let a = match r {
        reg::GET_VERSION => Answer::data(padded(VERSION.as_bytes(), 40)),
        reg::GET_ROBOT_SN => Answer::data(padded(b"LI1006F00000\0AC1302F00000", 40)),
        reg::GET_CALIBRATION => Answer::data(s.chain.to_register8()),
        reg::MOTION_EN => {
            c.enabled = f.params().get(1).copied().unwrap_or(1) != 0;
            c.state = state::RESET;
            Answer::empty()
        }
        reg::SET_STATE => set_state(&mut c, f),
        reg::GET_STATE => Answer::data(vec![c.state]),
        reg::GET_CMDNUM => Answer::data(vec![0, u8::from(c.target.is_some())]),
        reg::GET_ERROR => Answer::data(vec![c.error, c.warn]),
        reg::CLEAN_ERR => {
            c.error = 0;
            c.state = state::RESET;
            Answer::empty()
        }
        reg::CLEAN_WAR => {
            c.warn = 0;
            Answer::empty()
        }
        reg::SET_MODE => {
            c.mode = f.params().first().copied().unwrap_or(0);
            c.target = None;
            c.state = state::RESET;
            Answer::empty()
        }
        reg::MOVE_JOINT | reg::MOVE_HOME => move_joints(s, &mut c, f),
        reg::SET_COLLIS_SENS => {
            c.collision_sensitivity = f.params().first().copied().unwrap_or(3).min(5);
            Answer::empty()
        }
        reg::SET_SELF_COLLIS => {
            c.self_collision = f.params().first().copied().unwrap_or(0) != 0;
            Answer::empty()
        }
        reg::GET_TCP_POSE => Answer::data(f32s(&flange_pose(s, &c.joints[..n]))),
        reg::GET_JOINT_POS => Answer::data(f32s(&c.joints)),
        reg::GET_FK => match joints_param(f) {
            Some(q) => Answer::data(f32s(&flange_pose(s, &q[..n]))),
            None => Answer::flag(status::INVALID),
        },
        reg::GET_IK => ik(s, &mut c, f),
        reg::GET_DH => Answer::data(f32s(&s.model.firmware_dh_list())),
        reg::VC_SET_JOINTV => jog(n, &mut c, f),
        reg::TGPIO_W16B => write_tool_outputs(&mut c, f),
        reg::TGPIO_R16B => {
            let bits: u32 = c
                .tool_do
                .iter()
                .enumerate()
                .map(|(k, &on)| u32::from(on) << k)
                .sum();
            Answer::data(bits.to_be_bytes().to_vec())
        }
        reg::SET_FEEDBACK_TYPE => Answer::empty(),
        _ => {
            c.warn = 13; // unknown command
            Answer::flag(status::WARNING)
        }
    };
    let st = status_of(&c) | a.status;
    Some(Frame::reply(f.tid, f.protocol, r, st, &a.data))
}

/// `bytes` zero-padded (or cut) to `len`.
fn padded(bytes: &[u8], len: usize) -> Vec<u8> {
    let mut v = bytes.to_vec();
    v.resize(len, 0);
    v
}

/// The flange pose at joints `q` through the fake's calibrated chain ([x, y, z, roll, pitch,
/// yaw], mm and rad; zeros where the chain has no answer).
fn flange_pose(s: &Shared, q: &[f64]) -> [f64; 6] {
    s.chain
        .fk(q)
        .map(|t| t.pose().to_array())
        .unwrap_or([0.0; 6])
}

/// `SET_STATE`: go, pause or stop (a stop ignored when the controller is told to misbehave so).
fn set_state(c: &mut Controller, f: &Frame) -> Answer {
    match f.params().first().copied().unwrap_or(0) {
        state::GO => {
            if c.error == 0 {
                c.state = if c.target.is_some() {
                    state::MOVING
                } else {
                    state::READY
                };
            }
        }
        state::PAUSED => c.state = state::PAUSED,
        state::STOPPED | 6 if c.ignore_stop => {}
        state::STOPPED | 6 => {
            c.target = None;
            c.state = state::STOPPED;
        }
        _ => return Answer::flag(status::INVALID),
    }
    Answer::empty()
}

/// `MOVE_JOINT` / `MOVE_HOME`: a joint move, taken only when the arm is enabled, in position
/// mode, ready and without an error; a target beyond the joint limits is the controller's
/// error 23.
fn move_joints(s: &Shared, c: &mut Controller, f: &Frame) -> Answer {
    // What UFACTORY's examples show after a motion command.
    let queued = || vec![0, 1];
    let r = f.register();
    let ok_state = matches!(c.state, state::READY | state::MOVING);
    if c.refuse_motion || !ok_state || c.error != 0 || !c.enabled || c.mode != mode::POSITION {
        return Answer {
            data: queued(),
            status: status::NOT_READY,
        };
    }
    let count = if r == reg::MOVE_JOINT { 9 } else { 2 };
    let Ok(p) = read_f32s(r, f.params(), count) else {
        return Answer {
            data: queued(),
            status: status::INVALID,
        };
    };
    let (mut q, speed) = if r == reg::MOVE_JOINT {
        let mut q = [0.0; 7];
        q.copy_from_slice(&p[..7]);
        (q, p[7])
    } else {
        ([0.0; 7], p[0])
    };
    let n = s.model.joints();
    if s.model.check_limits(&q[..n], 1e-6).is_err() {
        c.error = 23; // joint angle exceeds its limit
        c.state = state::STOPPED;
    } else {
        for v in q.iter_mut().skip(n) {
            *v = 0.0;
        }
        c.target = Some((q, speed.clamp(1e-4, 4.0)));
        c.state = state::MOVING;
        c.moves += 1;
    }
    Answer::data(queued())
}

/// `GET_IK`: the joints for a flange pose, nearest the arm's; warning 14 when there is none.
fn ik(s: &Shared, c: &mut Controller, f: &Frame) -> Answer {
    let Ok(p) = read_f32s(f.register(), f.params(), 6) else {
        return Answer::flag(status::INVALID);
    };
    let n = s.model.joints();
    // The fake's IK uses the nominal closed form (it ignores its calibration).
    let target = Pose::from_array([p[0], p[1], p[2], p[3], p[4], p[5]]).to_frame();
    match s.model.ik_any(&target, EndPoint::Flange, &c.joints[..n]) {
        Ok(sols) => {
            let mut q = [0.0; 7];
            if let Some(b) = sols.best() {
                q[..n].copy_from_slice(b);
            }
            Answer::data(f32s(&q))
        }
        Err(_) => {
            c.warn = 14; // no solution
            Answer {
                data: f32s(&[0.0; 7]),
                status: status::WARNING,
            }
        }
    }
}

/// `VC_SET_JOINTV`: a joint-velocity jog (rad/s) in velocity mode, integrated as a move toward
/// the point 0.1 s ahead; all zeros stop it.
fn jog(n: usize, c: &mut Controller, f: &Frame) -> Answer {
    let Some(v) = joints_param(f).filter(|_| c.mode == mode::JOINT_VELOCITY) else {
        return Answer::flag(status::NOT_READY);
    };
    if v.iter().any(|x| *x != 0.0) {
        let mut q = c.joints;
        for (qi, vi) in q.iter_mut().zip(v).take(n) {
            *qi += vi * 0.1;
        }
        let speed = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        c.target = Some((q, speed.max(1e-4)));
        c.state = state::MOVING;
    } else {
        c.target = None;
        c.state = state::READY;
    }
    Answer::empty()
}

/// `TGPIO_W16B` to the tool's digital outputs: the mask in the high byte, the value in the
/// low (DO0 ↔ 0x0001, DO1 ↔ 0x0002 …).
fn write_tool_outputs(c: &mut Controller, f: &Frame) -> Answer {
    let p = f.params();
    if p.len() < 7 || p[0] != 0x09 {
        return Answer::flag(status::INVALID);
    }
    let addr = u16::from_be_bytes([p[1], p[2]]);
    let word = f32::from_le_bytes([p[3], p[4], p[5], p[6]]) as u32;
    if addr == TOOL_DO_ADDR || addr == TOOL_DO_ADDR_ALT {
        let bits = [
            (0x0100u32, 0x0001u32),
            (0x0200, 0x0002),
            (0x1000, 0x0010),
            (0x0400, 0x0004),
            (0x0800, 0x0008),
        ];
        for (k, &(mask, bit)) in bits.iter().enumerate() {
            if word & mask != 0 {
                c.tool_do[k] = word & bit != 0;
            }
        }
    }
    Answer::empty()
}

/// Moves the joints toward the target at the commanded speed, 100 times a second, all joints
/// arriving together. A real controller samples its reports from the motion on its own clock,
/// so two reports in a row differ by one step of it however late the host reads them; here
/// the report and motion threads are both at the host's mercy, so the motion waits (up to
/// half a second, after which nobody is listening) while no report has gone out since its
/// last step — else a report thread held up by a busy machine would show a jump no arm makes.
fn motion_loop(s: Arc<Shared>) {
    let dt = 0.01;
    let n = s.model.joints();
    let (mut seen, mut waited) = (0u64, 0u32);
    while !s.stop.load(Ordering::SeqCst) {
        let sent = s.reports_sent.load(Ordering::SeqCst);
        if sent != seen {
            (seen, waited) = (sent, 0);
        } else if waited < 50 {
            waited += 1;
            std::thread::sleep(Duration::from_millis(10));
            continue;
        }
        {
            let mut c = lock(&s);
            if let Some((target, speed)) = c.target
                && c.state == state::MOVING
            {
                let far = (0..n)
                    .map(|i| (target[i] - c.joints[i]).abs())
                    .fold(0.0, f64::max);
                if far <= speed * dt {
                    c.joints = target;
                    c.target = None;
                    c.state = state::READY;
                } else {
                    let k = speed * dt / far;
                    for (q, t) in c.joints.iter_mut().zip(target).take(n) {
                        *q += (t - *q) * k;
                    }
                }
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

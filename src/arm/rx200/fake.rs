//! A fake RX200 servo bus: the seven Dynamixels as they answer on the wire (ping with model
//! numbers, read, write, reg write/action, reboot, sync and bulk read and write, the Secondary
//! ID of the shoulder's shadow), moving at their profile (time-based or velocity-based), with
//! present current from a gravity load model, temperature and voltage, and faults to inject:
//! hardware errors (which shut the torque off, as the servo's Shutdown register says), a servo
//! that stops answering, a cut bus, a slipped shadow horn, garbage on the line.
//!
//! It serves any byte pipe; [`FakeRx200::start_pty`] puts it behind a pseudo-terminal whose
//! slave a driver (or ROBOTIS's own SDK) opens as if it were a U2D2.

mod servo;

use crate::arm::ArmError;
use crate::arm::dynamixel::packet::{self, BROADCAST, Decoder, FrameError, Request, inst, result};
use crate::arm::dynamixel::table::{self as t, hw, mode};
use crate::config::servos::ServoLayout;
use crate::kin::RobotModel;
use servo::Servo;
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Torque constant of an XM430-W350 (N·m/A: 4.1 N·m stall at 2.3 A).
const KT_NM_PER_A: f64 = 1.78;
/// The Shutdown register's factory value: overheating, electrical shock, overload.
const SHUTDOWN_DEFAULT: u8 = hw::OVERHEAT | hw::SHOCK | hw::OVERLOAD;
/// Velocity Limit 131 (× 0.229 rpm, Interbotix's): the speed of an "infinite" profile.
const VELOCITY_LIMIT: u32 = 131;

/// A fault to inject.
#[derive(Clone, Debug, PartialEq)]
pub enum FakeFault {
    /// Set Hardware Error Status bits on a servo (its torque goes off if Shutdown says so).
    Hardware {
        /// Servo ID.
        id: u8,
        /// Hardware Error Status bits (`table::hw`).
        bits: u8,
    },
    /// The servo stops answering (and, in a sync/bulk read, so does every servo after it).
    Silent(u8),
    /// The servo answers again.
    Answer(u8),
    /// Nothing answers (the cable is cut); `false` mends it.
    Cut(bool),
    /// The shadow's horn slips: its present position reads this many ticks off the shoulder's.
    ShadowSlip(i32),
    /// A hand moves a servo whose torque is off to these ticks (teaching by hand).
    Hand {
        /// Servo ID.
        id: u8,
        /// Present position to take (ticks).
        ticks: i32,
    },
    /// Bytes of noise before the next answer.
    Garbage(Vec<u8>),
    /// The servo's Present Position reads a million ticks off: well framed, impossible.
    Nonsense(u8),
    /// The servo's Present Position reads this many ticks off from now on: plausible, but
    /// further than a servo turns between two readings.
    ReadingJump(u8, i32),
}

/// The bus: the servos by ID and the wire's state.
struct Bus {
    servos: BTreeMap<u8, Servo>,
    cut: bool,
    garbage: Vec<u8>,
    t0: Instant,
    last: f64,
    model: Arc<RobotModel>,
    layout: ServoLayout,
    /// The gripper linkage's hard stops (ticks): just beyond the driver's finger limits.
    grip_stops: (f64, f64),
    /// Requests handled.
    requests: u64,
    /// Packets that failed their check.
    bad_frames: u64,
}

impl Bus {
    fn now(&self) -> f64 {
        self.t0.elapsed().as_secs_f64()
    }

    fn advance(&mut self) {
        let now = self.now();
        let dt = now - self.last;
        if dt <= 0.0 {
            return;
        }
        self.last = now;
        // Gravity load from the arm's pose.
        let q: Vec<f64> = self
            .layout
            .joints
            .iter()
            .map(|j| {
                let s = &self.servos[&j.id];
                j.angle_of(s.pos.round() as i32)
            })
            .collect();
        let tau = self
            .model
            .sag()
            .map(|s| s.torques(&self.model, &q, 0.0))
            .unwrap_or_default();
        // Disjoint fields: the layout is read while the servos change.
        let Bus {
            layout,
            servos,
            grip_stops,
            ..
        } = self;
        for (k, j) in layout.joints.iter().enumerate() {
            // Gravity only (the shoulder's torque shared by its two servos).
            let share = if j.shadow.is_some() { 0.5 } else { 1.0 };
            let torque = tau.get(k).copied().unwrap_or(0.0) * share;
            for id in std::iter::once(j.id).chain(j.shadow) {
                if let Some(s) = servos.get_mut(&id) {
                    let sign = if s.get(t::DRIVE_MODE) as u8 & t::DRIVE_REVERSE != 0 {
                        -1.0
                    } else {
                        1.0
                    };
                    s.load = -torque * sign;
                    s.advance(now, dt, (0.0, 4095.0));
                }
            }
        }
        if let Some(s) = servos.get_mut(&layout.gripper.id) {
            s.advance(now, dt, *grip_stops);
        }
    }

    /// The servos a write addressed to `id` reaches (its own, and any whose Secondary ID it is).
    fn targets(&self, id: u8) -> Vec<u8> {
        self.servos
            .values()
            .filter(|s| id == BROADCAST || s.id() == id || s.get(t::SECONDARY_ID) as u8 == id)
            .map(|s| s.id())
            .collect()
    }

    fn answers(&self, id: u8) -> bool {
        !self.cut && self.servos.get(&id).is_some_and(|s| !s.silent)
    }

    fn status(&self, id: u8, code: u8, params: &[u8]) -> Vec<u8> {
        let err = code | self.servos.get(&id).map(|s| s.error_byte()).unwrap_or(0);
        packet::encode_status(id, err, params).unwrap_or_default()
    }

    fn read(&self, id: u8, addr: u16, len: u16) -> Result<Vec<u8>, u8> {
        let s = self.servos.get(&id).ok_or(result::ACCESS)?;
        let end = addr as usize + len as usize;
        if len == 0 || end > t::TABLE_SIZE {
            return Err(result::ACCESS);
        }
        Ok(s.table[addr as usize..end].to_vec())
    }

    /// Handles one request; returns the bytes to answer with.
    fn handle(&mut self, id: u8, req: Request) -> Vec<u8> {
        self.advance();
        let now = self.now();
        let mut out = Vec::new();
        match req {
            Request::Ping => {
                let ids: Vec<u8> = if id == BROADCAST {
                    self.servos.keys().copied().collect()
                } else {
                    vec![id]
                };
                for i in ids {
                    if self.answers(i) {
                        let s = &self.servos[&i];
                        let m = s.get(t::MODEL_NUMBER) as u16;
                        let fw = s.get(t::FIRMWARE_VERSION) as u8;
                        let p = [m.to_le_bytes()[0], m.to_le_bytes()[1], fw];
                        out.extend(self.status(i, 0, &p));
                    }
                }
            }
            Request::Read { addr, len } => {
                if id != BROADCAST && self.answers(id) {
                    match self.read(id, addr, len) {
                        Ok(d) => out.extend(self.status(id, 0, &d)),
                        Err(c) => out.extend(self.status(id, c, &[])),
                    }
                }
            }
            Request::Write {
                addr,
                data,
                registered,
            } => {
                let mut code = 0;
                for target in self.targets(id) {
                    if let Some(s) = self.servos.get_mut(&target) {
                        if registered {
                            s.registered = Some((addr, data.clone()));
                        } else if let Err(c) = s.write(addr, &data, now)
                            && target == id
                        {
                            code = c;
                        }
                    }
                }
                if id != BROADCAST && self.answers(id) {
                    out.extend(self.status(id, code, &[]));
                }
            }
            Request::Action => {
                for target in self.targets(id) {
                    if let Some(s) = self.servos.get_mut(&target)
                        && let Some((a, d)) = s.registered.take()
                    {
                        let _ = s.write(a, &d, now);
                    }
                }
                if id != BROADCAST && self.answers(id) {
                    out.extend(self.status(id, 0, &[]));
                }
            }
            Request::Reboot | Request::FactoryReset => {
                if let Some(s) = self.servos.get_mut(&id) {
                    s.put(t::HARDWARE_ERROR, 0);
                    s.put(t::TORQUE_ENABLE, 0);
                    s.profile = None;
                    s.temperature = s.temperature.min(60.0);
                }
                if self.answers(id) {
                    out.extend(self.status(id, 0, &[]));
                }
            }
            Request::SyncWrite { addr, items } => {
                for (target_id, data) in items {
                    for target in self.targets(target_id) {
                        if let Some(s) = self.servos.get_mut(&target) {
                            let _ = s.write(addr, &data, now);
                        }
                    }
                }
            }
            Request::BulkWrite { items } => {
                for (target_id, addr, data) in items {
                    for target in self.targets(target_id) {
                        if let Some(s) = self.servos.get_mut(&target) {
                            let _ = s.write(addr, &data, now);
                        }
                    }
                }
            }
            Request::SyncRead { addr, len, ids } => {
                let items: Vec<(u8, u16, u16)> = ids.iter().map(|&i| (i, addr, len)).collect();
                out.extend(self.chain(&items));
            }
            Request::BulkRead { items } => out.extend(self.chain(&items)),
        }
        self.requests += 1;
        out
    }

    /// Sync and bulk reads: each servo answers after the one before it; a silent servo
    /// breaks the chain (the ones after it wait for its status and time out), as on the wire.
    fn chain(&self, items: &[(u8, u16, u16)]) -> Vec<u8> {
        let mut out = Vec::new();
        for &(i, addr, len) in items {
            if !self.answers(i) {
                break;
            }
            match self.read(i, addr, len) {
                Ok(d) => out.extend(self.status(i, 0, &d)),
                Err(c) => out.extend(self.status(i, c, &[])),
            }
        }
        out
    }
}

/// What the fake knows, shared between its threads and the test that drives it.
struct Shared {
    bus: Mutex<Bus>,
    quit: AtomicBool,
}

fn lock(s: &Shared) -> MutexGuard<'_, Bus> {
    s.bus.lock().unwrap_or_else(|p| p.into_inner())
}

/// The fake bus, serving until dropped.
pub struct FakeRx200 {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    ticker: Option<JoinHandle<()>>,
    path: Option<PathBuf>,
    /// The slave side, held open so that the master reads block instead of failing when the
    /// driver closes its end.
    _slave: Option<OwnedFd>,
}

impl FakeRx200 {
    /// A fake for `model`'s `[servos]`, its joints at `start` (rad), not yet serving.
    fn shared(model: Arc<RobotModel>, start: &[f64]) -> Result<Arc<Shared>, ArmError> {
        let layout = model.servos().cloned().ok_or_else(|| {
            ArmError::Driver(format!(
                "robot {} has no [servos] table: it is not a Dynamixel arm",
                model.name()
            ))
        })?;
        let mut servos = BTreeMap::new();
        for (k, j) in layout.joints.iter().enumerate() {
            let m = t::model_number(&j.model).unwrap_or(t::model::XM430_W350);
            let q = start.get(k).copied().unwrap_or(0.0);
            let ticks = j.ticks_for(q).clamp(j.ticks[0], j.ticks[1]);
            let mut s = Servo::new(j.id, m, j.reverse, j.ticks, mode::POSITION);
            s.pos = ticks as f64;
            s.put(t::GOAL_POSITION, ticks as u32);
            servos.insert(j.id, s);
            if let Some(sh) = j.shadow {
                let mut s = Servo::new(sh, m, !j.reverse, j.ticks, mode::POSITION);
                s.pos = ticks as f64;
                s.put(t::GOAL_POSITION, ticks as u32);
                s.put(t::SECONDARY_ID, j.id as u32);
                servos.insert(sh, s);
            }
        }
        let g = &layout.gripper;
        let m = t::model_number(&g.model).unwrap_or(t::model::XL430_W250);
        let mut gs = Servo::new(g.id, m, g.reverse, [0, 4095], mode::PWM);
        gs.pos = g.tick_limits().1 as f64;
        servos.insert(g.id, gs);
        let stop_at = |finger: f64| t::CENTRE_TICK as f64 + g.angle_for(finger) / t::TICK_RAD;
        let grip_stops = (stop_at(g.finger_mm[0] - 1.0), stop_at(g.finger_mm[1] + 0.5));
        let mut bus = Bus {
            grip_stops,
            servos,
            cut: false,
            garbage: Vec::new(),
            t0: Instant::now(),
            last: 0.0,
            model,
            layout,
            requests: 0,
            bad_frames: 0,
        };
        let now = bus.now();
        for s in bus.servos.values_mut() {
            s.publish(now);
        }
        Ok(Arc::new(Shared {
            bus: Mutex::new(bus),
            quit: AtomicBool::new(false),
        }))
    }

    /// Serves on a new pseudo-terminal; its slave is linked at `link` (a path a driver opens
    /// like /dev/ttyUSB0), or left at its /dev/pts name when `link` is `None`.
    pub fn start_pty(
        model: Arc<RobotModel>,
        start: &[f64],
        link: Option<&Path>,
    ) -> Result<FakeRx200, ArmError> {
        let shared = Self::shared(model, start)?;
        let failed =
            |what: String| move |e: std::io::Error| ArmError::Driver(format!("{what}: {e}"));
        let (master, slave, name) =
            open_pty().map_err(failed("cannot open a pseudo-terminal".into()))?;
        let path = match link {
            Some(l) => {
                let _ = std::fs::remove_file(l);
                std::os::unix::fs::symlink(&name, l).map_err(failed(format!(
                    "cannot link {} to {}",
                    l.display(),
                    name.display()
                )))?;
                l.to_path_buf()
            }
            None => name,
        };
        let file = std::fs::File::from(master);
        let reader = file
            .try_clone()
            .map_err(failed("cannot read the pseudo-terminal".into()))?;
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("fake-rx200".into())
            .spawn(move || serve(reader, file, &s))
            .map_err(failed("cannot start the fake's thread".into()))?;
        let s = shared.clone();
        let ticker = std::thread::Builder::new()
            .name("fake-rx200-physics".into())
            .spawn(move || {
                while !s.quit.load(Ordering::Relaxed) {
                    lock(&s).advance();
                    std::thread::sleep(Duration::from_millis(5));
                }
            })
            .map_err(failed("cannot start the fake's thread".into()))?;
        Ok(FakeRx200 {
            shared,
            thread: Some(thread),
            ticker: Some(ticker),
            path: Some(path),
            _slave: Some(slave),
        })
    }

    /// The serial device to open.
    pub fn path(&self) -> &Path {
        self.path.as_deref().unwrap_or(Path::new(""))
    }

    /// The `rx200://` address of this fake for `--arm`.
    pub fn url(&self) -> String {
        format!("rx200://{}", self.path().display())
    }

    /// Injects a fault.
    pub fn inject(&self, f: FakeFault) {
        let mut b = lock(&self.shared);
        match f {
            FakeFault::Hardware { id, bits } => {
                if let Some(s) = b.servos.get_mut(&id) {
                    if bits & hw::OVERHEAT != 0 {
                        s.temperature = 81.0;
                    }
                    if bits & hw::VOLTAGE != 0 {
                        s.put(t::PRESENT_VOLTAGE, 88);
                    }
                    s.raise(bits);
                }
            }
            FakeFault::Silent(id) | FakeFault::Answer(id) => {
                let silent = matches!(f, FakeFault::Silent(_));
                if let Some(s) = b.servos.get_mut(&id) {
                    s.silent = silent;
                }
            }
            FakeFault::Cut(on) => b.cut = on,
            FakeFault::ShadowSlip(ticks) => {
                let shadows: Vec<u8> = b.layout.joints.iter().filter_map(|j| j.shadow).collect();
                for id in shadows {
                    if let Some(s) = b.servos.get_mut(&id) {
                        s.read_offset = ticks;
                    }
                }
            }
            FakeFault::Hand { id, ticks } => {
                let now = b.now();
                let shadows: Vec<u8> = b
                    .layout
                    .joints
                    .iter()
                    .filter(|j| j.id == id)
                    .filter_map(|j| j.shadow)
                    .collect();
                for i in std::iter::once(id).chain(shadows) {
                    if let Some(s) = b.servos.get_mut(&i)
                        && !s.torque()
                    {
                        s.pos = ticks.clamp(0, 4095) as f64;
                        s.publish(now);
                    }
                }
            }
            FakeFault::Garbage(bytes) => b.garbage.extend(bytes),
            FakeFault::Nonsense(id) => {
                if let Some(s) = b.servos.get_mut(&id) {
                    s.read_offset = 1_000_000;
                }
            }
            FakeFault::ReadingJump(id, ticks) => {
                if let Some(s) = b.servos.get_mut(&id) {
                    s.read_offset = ticks;
                }
            }
        }
    }

    /// Present position of every servo (ticks), by ID.
    pub fn positions(&self) -> BTreeMap<u8, i32> {
        let mut b = lock(&self.shared);
        b.advance();
        b.servos
            .iter()
            .map(|(&i, s)| (i, s.pos.round() as i32))
            .collect()
    }

    /// A register of a servo (for tests: what the driver wrote).
    pub fn register(&self, id: u8, e: t::Entry) -> Option<u32> {
        lock(&self.shared).servos.get(&id).map(|s| s.get(e))
    }

    /// Requests served, and packets that failed their check.
    pub fn counts(&self) -> (u64, u64) {
        let b = lock(&self.shared);
        (b.requests, b.bad_frames)
    }
}

impl Drop for FakeRx200 {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::Relaxed);
        if let Some(t) = self.ticker.take() {
            let _ = t.join();
        }
        // The serving thread blocks in read; it ends with the process or when the pty closes.
        drop(self.thread.take());
        if let Some(p) = &self.path
            && std::fs::symlink_metadata(p).is_ok_and(|m| m.file_type().is_symlink())
        {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Reads requests from `input`, answers on `output`.
fn serve(mut input: std::fs::File, mut output: std::fs::File, s: &Shared) {
    let mut dec = Decoder::new();
    let mut buf = [0u8; 1024];
    loop {
        if s.quit.load(Ordering::Relaxed) {
            return;
        }
        // poll with a timeout so that the thread notices quit.
        let mut pfd = libc::pollfd {
            fd: input.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd, for the length given.
        let r = unsafe { libc::poll(&mut pfd, 1, 100) };
        if r <= 0 {
            continue;
        }
        let n = match input.read(&mut buf) {
            Ok(0) => {
                std::thread::sleep(Duration::from_millis(20));
                continue;
            }
            Ok(n) => n,
            // EIO: no one has the slave open (we hold it, so this is transient).
            Err(_) => {
                std::thread::sleep(Duration::from_millis(20));
                continue;
            }
        };
        dec.push(&buf[..n]);
        while let Some(r) = dec.next_frame() {
            let reply = {
                let mut b = lock(s);
                match r {
                    Ok(f) if f.instruction == inst::STATUS => Vec::new(),
                    Ok(f) => {
                        let answer = match packet::parse_request(&f) {
                            Ok(req) => b.handle(f.id, req),
                            Err(code) if f.id != BROADCAST && b.answers(f.id) => {
                                b.status(f.id, code, &[])
                            }
                            Err(_) => Vec::new(),
                        };
                        let mut g = std::mem::take(&mut b.garbage);
                        g.extend(answer);
                        g
                    }
                    Err(FrameError::BadCrc { id, .. }) => {
                        b.bad_frames += 1;
                        // A servo that reads its own ID answers a CRC error.
                        if b.answers(id) {
                            b.status(id, result::CRC, &[])
                        } else {
                            Vec::new()
                        }
                    }
                    Err(FrameError::BadLength(_) | FrameError::TooLong(_)) => {
                        b.bad_frames += 1;
                        Vec::new()
                    }
                }
            };
            if !reply.is_empty() {
                let _ = output.write_all(&reply);
            }
        }
    }
}

/// Opens a pseudo-terminal in raw mode: (master, slave, the slave's path).
fn open_pty() -> std::io::Result<(OwnedFd, OwnedFd, PathBuf)> {
    let mut master: libc::c_int = -1;
    let mut slave: libc::c_int = -1;
    // SAFETY: openpty writes two descriptors; the name, termios and window size are optional.
    let r = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            std::ptr::null(),
        )
    };
    if r != 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: openpty succeeded, so both are open descriptors we now own.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    // Raw mode on the slave: no echo, no line editing, 8 bits through untouched.
    // SAFETY: termios is plain data; tcgetattr fills it for a valid descriptor.
    unsafe {
        let mut tio: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(slave.as_raw_fd(), &mut tio) == 0 {
            libc::cfmakeraw(&mut tio);
            libc::tcsetattr(slave.as_raw_fd(), libc::TCSANOW, &tio);
        }
    }
    let mut name = [0 as libc::c_char; 128];
    // SAFETY: the buffer is writable for its length.
    let r = unsafe { libc::ttyname_r(slave.as_raw_fd(), name.as_mut_ptr(), name.len()) };
    if r != 0 {
        return Err(std::io::Error::from_raw_os_error(r));
    }
    // SAFETY: ttyname_r wrote a NUL-terminated string.
    let path = unsafe { std::ffi::CStr::from_ptr(name.as_ptr()) }
        .to_string_lossy()
        .into_owned();
    Ok((master, slave, PathBuf::from(path)))
}

//! A fake RX200 servo bus: the seven Dynamixels as they answer on the wire (ping with model
//! numbers, read, write, reg write/action, reboot, sync and bulk read and write, the Secondary
//! ID of the shoulder's shadow), moving at their profile (time-based or velocity-based), with
//! present current from a gravity load model, temperature and voltage, and faults to inject:
//! hardware errors (which shut the torque off, as the servo's Shutdown register says), a servo
//! that stops answering, a cut bus, a slipped shadow horn, garbage on the line.
//!
//! It serves any byte pipe; [`FakeRx200::start_pty`] puts it behind a pseudo-terminal whose
//! slave a driver (or ROBOTIS's own SDK) opens as if it were a U2D2.

use crate::arm::ArmError;
use crate::arm::dynamixel::packet::{self, BROADCAST, Decoder, FrameError, Request, inst, result};
use crate::arm::dynamixel::table::{self as t, hw, mode};
use crate::config::servos::ServoLayout;
use crate::kin::RobotModel;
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

#[derive(Clone, Copy, Debug)]
struct Profile {
    from: f64,
    to: f64,
    start: f64,
    total: f64,
    ramp: f64,
}

impl Profile {
    /// Position and velocity (ticks, ticks/s) at time `now`.
    fn at(&self, now: f64) -> (f64, f64, bool) {
        let tau = (now - self.start).max(0.0);
        let d = self.to - self.from;
        if tau >= self.total || self.total <= 0.0 {
            return (self.to, 0.0, false);
        }
        let ramp = self.ramp.min(self.total / 2.0);
        let vpk = d / (self.total - ramp);
        let a = if ramp > 0.0 { vpk / ramp } else { 0.0 };
        let (s, v) = if tau < ramp {
            (0.5 * a * tau * tau, a * tau)
        } else if tau < self.total - ramp {
            (0.5 * a * ramp * ramp + vpk * (tau - ramp), vpk)
        } else {
            let r = self.total - tau;
            (d - 0.5 * a * r * r, a * r)
        };
        (self.from + s, v, true)
    }
}

/// One servo: its control table and the physics behind it.
#[derive(Clone, Debug)]
struct Servo {
    table: Vec<u8>,
    pos: f64,
    vel: f64,
    profile: Option<Profile>,
    registered: Option<(u16, Vec<u8>)>,
    silent: bool,
    /// Gravity torque on this servo (N·m).
    load: f64,
    temperature: f64,
    /// Offset added to what Present Position reads (a slipped horn).
    read_offset: i32,
    /// Stalled at a hard stop since (s), for the gripper.
    stalled_since: Option<f64>,
}

impl Servo {
    fn new(id: u8, model: u16, reverse: bool, ticks: [i32; 2], operating: u8) -> Servo {
        let mut s = Servo {
            table: vec![0; t::TABLE_SIZE],
            pos: 2048.0,
            vel: 0.0,
            profile: None,
            registered: None,
            silent: false,
            load: 0.0,
            temperature: 32.0,
            read_offset: 0,
            stalled_since: None,
        };
        s.put(t::MODEL_NUMBER, model as u32);
        s.put(t::FIRMWARE_VERSION, 46);
        s.put(t::ID, id as u32);
        s.put(t::BAUD_RATE, 3);
        s.put(t::RETURN_DELAY, 250);
        s.put(t::DRIVE_MODE, reverse as u32);
        s.put(t::OPERATING_MODE, operating as u32);
        s.put(t::SECONDARY_ID, 255);
        s.put(t::TEMPERATURE_LIMIT, 80);
        s.put(t::MAX_VOLTAGE, 160);
        s.put(t::MIN_VOLTAGE, 95);
        s.put(t::PWM_LIMIT, 885);
        s.put(t::VELOCITY_LIMIT, VELOCITY_LIMIT);
        s.put(t::MAX_POSITION, ticks[1] as u32);
        s.put(t::MIN_POSITION, ticks[0] as u32);
        s.put(t::SHUTDOWN, SHUTDOWN_DEFAULT as u32);
        s.put(t::STATUS_RETURN_LEVEL, 2);
        s.put(t::GOAL_POSITION, 2048);
        s.put(t::PRESENT_VOLTAGE, 120);
        s
    }

    fn get(&self, (addr, size): t::Entry) -> u32 {
        let mut b = [0u8; 4];
        b[..size as usize].copy_from_slice(&self.table[addr as usize..(addr + size) as usize]);
        u32::from_le_bytes(b)
    }

    fn geti(&self, e: t::Entry) -> i32 {
        let v = self.get(e);
        match e.1 {
            2 => v as u16 as i16 as i32,
            _ => v as i32,
        }
    }

    fn put(&mut self, (addr, size): t::Entry, v: u32) {
        let b = v.to_le_bytes();
        self.table[addr as usize..(addr + size) as usize].copy_from_slice(&b[..size as usize]);
    }

    fn id(&self) -> u8 {
        self.get(t::ID) as u8
    }

    fn torque(&self) -> bool {
        self.get(t::TORQUE_ENABLE) == 1
    }

    fn error_byte(&self) -> u8 {
        if self.get(t::HARDWARE_ERROR) != 0 {
            result::ALERT
        } else {
            0
        }
    }

    fn raise(&mut self, bits: u8) {
        let now = self.get(t::HARDWARE_ERROR) as u8 | bits;
        self.put(t::HARDWARE_ERROR, now as u32);
        if bits & self.get(t::SHUTDOWN) as u8 != 0 {
            self.put(t::TORQUE_ENABLE, 0);
            self.profile = None;
            self.vel = 0.0;
        }
    }

    /// Applies a write; `Err` is the result code the servo answers.
    fn write(&mut self, addr: u16, data: &[u8], now: f64) -> Result<(), u8> {
        let end = addr as usize + data.len();
        if data.is_empty() || end > t::TABLE_SIZE {
            return Err(result::ACCESS);
        }
        // Read-only areas: model/firmware, hardware error, everything from Realtime Tick on.
        let ro = |a: usize| a < 7 || a == 70 || (120..t::TABLE_SIZE).contains(&a);
        if (addr as usize..end).any(ro) {
            return Err(result::ACCESS);
        }
        if (addr as usize) < 64 && self.torque() {
            return Err(result::ACCESS);
        }
        let goal = t::GOAL_POSITION.0 as usize;
        if (addr as usize..end).contains(&goal) && data.len() >= goal + 4 - addr as usize {
            let k = goal - addr as usize;
            let v = i32::from_le_bytes([data[k], data[k + 1], data[k + 2], data[k + 3]]);
            let (lo, hi) = (
                self.get(t::MIN_POSITION) as i32,
                self.get(t::MAX_POSITION) as i32,
            );
            if v < lo || v > hi {
                return Err(result::DATA_LIMIT);
            }
        }
        if (addr as usize..end).contains(&(t::TORQUE_ENABLE.0 as usize))
            && data[t::TORQUE_ENABLE.0 as usize - addr as usize] == 1
            && self.get(t::HARDWARE_ERROR) as u8 & self.get(t::SHUTDOWN) as u8 != 0
        {
            // A servo in shutdown takes torque back only after a reboot.
            return Err(result::RESULT_FAIL);
        }
        let torque_before = self.torque();
        self.table[addr as usize..end].copy_from_slice(data);
        if !torque_before && self.torque() {
            // Torque on: the servo drives to Goal Position from where it stands (a driver
            // that did not set the goal first sees the joint jump).
            self.start_profile(now);
        }
        if (addr as usize..end).contains(&goal) && self.torque() {
            self.start_profile(now);
        }
        Ok(())
    }

    fn start_profile(&mut self, now: f64) {
        if self.get(t::OPERATING_MODE) as u8 == mode::PWM {
            return;
        }
        let to = self.get(t::GOAL_POSITION) as i32 as f64;
        let d = (to - self.pos).abs();
        let vmax = VELOCITY_LIMIT as f64 * 0.229 * 4096.0 / 60.0; // ticks/s
        let pv = self.get(t::PROFILE_VELOCITY) as f64;
        let pa = self.get(t::PROFILE_ACCELERATION) as f64;
        let (total, ramp) = if self.get(t::DRIVE_MODE) as u8 & t::DRIVE_TIME_BASED != 0 {
            if pv == 0.0 {
                (d / vmax, 0.0)
            } else {
                // Time-based: the whole move in pv ms, ramps of pa ms (at most half).
                (pv / 1000.0, (pa / 1000.0).min(pv / 2000.0))
            }
        } else {
            let v = if pv == 0.0 {
                vmax
            } else {
                (pv * 0.229 * 4096.0 / 60.0).min(vmax)
            };
            let a = if pa == 0.0 {
                f64::INFINITY
            } else {
                pa * 214.577 * 4096.0 / 3600.0
            };
            let ramp = (v / a).min((d / a).sqrt());
            let vpk = if ramp > 0.0 { (a * ramp).min(v) } else { v };
            (if vpk > 0.0 { d / vpk + ramp } else { 0.0 }, ramp)
        };
        self.profile = Some(Profile {
            from: self.pos,
            to,
            start: now,
            total,
            ramp,
        });
    }

    /// Advances the physics to `now` (s) over `dt`.
    fn advance(&mut self, now: f64, dt: f64, hard_stops: (f64, f64)) {
        let pwm_mode = self.get(t::OPERATING_MODE) as u8 == mode::PWM;
        if self.torque() && pwm_mode {
            // PWM drives at a speed proportional to the duty (XL430: ~6 rad/s free, 885 = full).
            let pwm = self.geti(t::GOAL_PWM).clamp(-885, 885) as f64;
            let free = 6.0 / t::TICK_RAD; // ticks/s
            let v = pwm / 885.0 * free * 0.5;
            let next = (self.pos + v * dt).clamp(hard_stops.0, hard_stops.1);
            let stalled = pwm.abs() > 0.0 && (next - self.pos).abs() < (v * dt).abs() * 0.5;
            self.vel = (next - self.pos) / dt.max(1e-6);
            self.pos = next;
            self.load = if stalled {
                pwm / 885.0 * 1.0
            } else {
                0.1 * pwm.signum()
            };
            self.stalled_since = match (stalled, self.stalled_since) {
                (true, None) => Some(now),
                (true, s) => s,
                (false, _) => None,
            };
            if let Some(s) = self.stalled_since
                && pwm.abs() > 600.0
                && now - s > 3.0
            {
                self.raise(hw::OVERLOAD);
            }
        } else if self.torque() {
            if let Some(p) = self.profile {
                let (x, v, moving) = p.at(now);
                self.pos = x;
                self.vel = v;
                if !moving {
                    self.profile = None;
                }
            } else {
                self.vel = 0.0;
            }
        } else {
            self.vel = 0.0;
        }
        // Temperature: warms with the square of the current, cools towards 32 °C.
        let amps = self.load.abs() / KT_NM_PER_A;
        self.temperature += dt * (0.8 * amps * amps - (self.temperature - 32.0) / 600.0);
        if self.temperature >= self.get(t::TEMPERATURE_LIMIT) as f64 {
            self.raise(hw::OVERHEAT);
        }
        self.publish(now);
    }

    /// Writes the physics into the Present registers.
    fn publish(&mut self, now: f64) {
        let vel_units = (self.vel * t::TICK_RAD / t::VELOCITY_UNIT_RAD_S).round() as i32;
        let amps = if self.torque() {
            self.load / KT_NM_PER_A
        } else {
            0.0
        };
        let cur_units = (amps / t::CURRENT_UNIT_A).round().clamp(-1193.0, 1193.0) as i32;
        self.put(t::PRESENT_VELOCITY, vel_units as u32);
        self.put(t::PRESENT_CURRENT, cur_units as u16 as u32);
        self.put(
            t::PRESENT_POSITION,
            (self.pos.round() as i32 + self.read_offset) as u32,
        );
        self.put(t::MOVING, self.profile.is_some() as u32);
        self.put(
            t::PRESENT_TEMPERATURE,
            self.temperature.round().clamp(0.0, 255.0) as u32,
        );
        self.put(t::REALTIME_TICK, ((now * 1000.0) as u64 % 32768) as u32);
        let pwm = if self.torque() {
            (amps / 1.4 * 885.0).round() as i32
        } else {
            0
        };
        self.put(t::PRESENT_PWM, pwm as u16 as u32);
    }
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

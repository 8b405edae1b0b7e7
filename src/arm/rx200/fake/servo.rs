//! One simulated Dynamixel: its control table, the profile it moves at, and the physics
//! behind what it reports (load current, temperature, a slipped horn).

use super::{KT_NM_PER_A, SHUTDOWN_DEFAULT, VELOCITY_LIMIT};
use crate::arm::dynamixel::packet::result;
use crate::arm::dynamixel::table::{self as t, hw, mode};

#[derive(Clone, Copy, Debug)]
pub(super) struct Profile {
    pub(super) from: f64,
    pub(super) to: f64,
    pub(super) start: f64,
    pub(super) total: f64,
    pub(super) ramp: f64,
}

impl Profile {
    /// Position and velocity (ticks, ticks/s) at time `now`.
    pub(super) fn at(&self, now: f64) -> (f64, f64, bool) {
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
pub(super) struct Servo {
    pub(super) table: Vec<u8>,
    pub(super) pos: f64,
    pub(super) vel: f64,
    pub(super) profile: Option<Profile>,
    pub(super) registered: Option<(u16, Vec<u8>)>,
    pub(super) silent: bool,
    /// Gravity torque on this servo (N·m).
    pub(super) load: f64,
    pub(super) temperature: f64,
    /// Offset added to what Present Position reads (a slipped horn).
    pub(super) read_offset: i32,
    /// Stalled at a hard stop since (s), for the gripper.
    pub(super) stalled_since: Option<f64>,
}

impl Servo {
    pub(super) fn new(id: u8, model: u16, reverse: bool, ticks: [i32; 2], operating: u8) -> Servo {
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

    pub(super) fn get(&self, (addr, size): t::Entry) -> u32 {
        let mut b = [0u8; 4];
        b[..size as usize].copy_from_slice(&self.table[addr as usize..(addr + size) as usize]);
        u32::from_le_bytes(b)
    }

    pub(super) fn geti(&self, e: t::Entry) -> i32 {
        let v = self.get(e);
        match e.1 {
            2 => v as u16 as i16 as i32,
            _ => v as i32,
        }
    }

    pub(super) fn put(&mut self, (addr, size): t::Entry, v: u32) {
        let b = v.to_le_bytes();
        self.table[addr as usize..(addr + size) as usize].copy_from_slice(&b[..size as usize]);
    }

    pub(super) fn id(&self) -> u8 {
        self.get(t::ID) as u8
    }

    pub(super) fn torque(&self) -> bool {
        self.get(t::TORQUE_ENABLE) == 1
    }

    pub(super) fn error_byte(&self) -> u8 {
        if self.get(t::HARDWARE_ERROR) != 0 {
            result::ALERT
        } else {
            0
        }
    }

    pub(super) fn raise(&mut self, bits: u8) {
        let now = self.get(t::HARDWARE_ERROR) as u8 | bits;
        self.put(t::HARDWARE_ERROR, now as u32);
        if bits & self.get(t::SHUTDOWN) as u8 != 0 {
            self.put(t::TORQUE_ENABLE, 0);
            self.profile = None;
            self.vel = 0.0;
        }
    }

    /// Applies a write; `Err` is the result code the servo answers.
    pub(super) fn write(&mut self, addr: u16, data: &[u8], now: f64) -> Result<(), u8> {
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

    pub(super) fn start_profile(&mut self, now: f64) {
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
    pub(super) fn advance(&mut self, now: f64, dt: f64, hard_stops: (f64, f64)) {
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
    pub(super) fn publish(&mut self, now: f64) {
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

//! The bus thread: every period it sends what was commanded, reads every servo's state, and
//! turns what it read into the arm's state and its faults (hardware errors, the shoulder's
//! shadow, silence), holding the joints on a stop and confirming that the stop held.

use super::{
    BUS_SILENCE, Cmd, Inner, MAX_SERVO_RAD_S, PERIOD, REPLY_TIMEOUT, SETTLE_GRACE, STILL_RAD_S,
    STOP_CONFIRM_WITHIN, STOP_PROFILE_MS, ServoReading, live, open_port,
};
use crate::arm::dynamixel::bus::{Bus, Reply};
use crate::arm::dynamixel::table::{self as t, hardware_error_text};
use crate::arm::rx200::setup::profile_block;
use crate::arm::{ArmMode, GripperCommand, GripperState};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

/// The bus thread's state.
pub(super) struct Looper {
    inner: Arc<Inner>,
    bus: Option<Bus<serial2::SerialPort>>,
    rx: Receiver<Cmd>,
    jog: Option<Vec<f64>>,
    goals: Vec<i32>,
    grip: GripperCommand,
    grip_stalled_since: Option<Instant>,
    /// Servo IDs whose hardware error was already handled.
    handled_hw: Vec<u8>,
    last_reopen: Instant,
    cycle: u64,
    /// A STOP was sent and must be seen to hold by then.
    confirming: Option<Instant>,
    /// When each servo (in `inner.ids` order) last gave a reading that was believed.
    read_at: Vec<Option<Instant>>,
}

impl Looper {
    pub(super) fn new(
        inner: Arc<Inner>,
        bus: Bus<serial2::SerialPort>,
        rx: Receiver<Cmd>,
    ) -> Looper {
        let n = inner.joints;
        let servos = inner.ids.len();
        Looper {
            inner,
            bus: Some(bus),
            rx,
            jog: None,
            goals: vec![t::CENTRE_TICK; n],
            grip: GripperCommand::Stop,
            grip_stalled_since: None,
            handled_hw: Vec::new(),
            last_reopen: Instant::now(),
            cycle: 0,
            confirming: None,
            read_at: vec![None; servos],
        }
    }

    pub(super) fn run(mut self) {
        let mut next = Instant::now();
        while !self.inner.quit.load(Ordering::Relaxed) {
            if self.inner.stop.swap(false, Ordering::SeqCst) {
                self.hold(true);
            }
            while let Ok(c) = self.rx.try_recv() {
                self.command(c);
            }
            self.jog_step();
            let deep = self.cycle.is_multiple_of(10);
            self.read_state(deep);
            self.confirm_stop();
            self.gripper_step();
            self.cycle += 1;
            live(&self.inner).cycles += 1;
            next += PERIOD;
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            } else {
                next = now;
            }
        }
    }

    /// The last reading of each arm joint's servo (not a shadow's), base first.
    pub(super) fn joint_readings(&self) -> Vec<Option<ServoReading>> {
        self.inner.joint_readings(&live(&self.inner))
    }

    fn joint_ticks(&self) -> Vec<Option<i32>> {
        self.joint_readings()
            .iter()
            .map(|r| r.map(|r| r.ticks))
            .collect()
    }

    /// Holds every joint where it stands: goal = present + a short stopping distance. `stop`
    /// says it was a STOP (whose fate the fault text then reports).
    fn hold(&mut self, stop: bool) {
        let readings = self.joint_readings();
        let ticks: Vec<Option<i32>> = readings.iter().map(|r| r.map(|r| r.ticks)).collect();
        let vel: Vec<f64> = readings
            .iter()
            .map(|r| r.map_or(0.0, |r| r.velocity))
            .collect();
        let mut items = Vec::new();
        for (k, j) in self.inner.layout.joints.iter().enumerate() {
            let Some(now) = ticks[k] else { continue };
            // Half the profile's time at the present speed: the distance a triangular stop covers.
            let ahead = (vel[k] / t::TICK_RAD * STOP_PROFILE_MS as f64 / 2000.0).round() as i32;
            let goal = (now + ahead).clamp(j.ticks[0], j.ticks[1]);
            self.goals[k] = goal;
            items.push((
                j.id,
                profile_block(STOP_PROFILE_MS, STOP_PROFILE_MS / 2, goal),
            ));
        }
        self.jog = None;
        let sent = match self.bus.as_mut() {
            Some(b) if !items.is_empty() => b.sync_write(t::PROFILE_ACCELERATION.0, &items).is_ok(),
            _ => false,
        };
        let mut l = live(&self.inner);
        l.pending = None;
        if l.mode != ArmMode::Teach {
            l.mode = ArmMode::Stopped;
        }
        if stop {
            if sent && l.lost.is_none() {
                l.stop_note = Some("STOP sent: every joint holds where it stood, torque on".into());
                self.confirming = Some(Instant::now() + STOP_CONFIRM_WITHIN);
            } else {
                let why = "STOP could not be sent: the bus does not answer, so the servos finish the last move they were given";
                l.stop_note = Some(why.into());
                self.inner.stops.fail(why);
            }
        }
    }

    /// After a STOP was sent: confirmed once every joint's servo reads still, not confirmed if
    /// one still moves (or does not answer) [`STOP_CONFIRM_WITHIN`] later.
    fn confirm_stop(&mut self) {
        let Some(deadline) = self.confirming else {
            return;
        };
        let readings = self.joint_readings();
        let moving: Vec<String> = readings
            .iter()
            .enumerate()
            .filter(|(_, r)| r.is_none_or(|r| r.velocity.abs() > STILL_RAD_S))
            .map(|(k, _)| self.inner_name(k))
            .collect();
        if moving.is_empty() {
            self.confirming = None;
            self.inner
                .stops
                .confirm("every servo reads still, torque on");
        } else if Instant::now() > deadline {
            self.confirming = None;
            self.inner.stops.fail(format!(
                "{} still moving or silent {} ms after STOP",
                moving.join(", "),
                STOP_CONFIRM_WITHIN.as_millis()
            ));
        }
    }

    fn command(&mut self, c: Cmd) {
        match c {
            Cmd::Move {
                goals,
                total_ms,
                ramp_ms,
            } => {
                let items: Vec<(u8, Vec<u8>)> = self
                    .inner
                    .layout
                    .joints
                    .iter()
                    .zip(&goals)
                    .map(|(j, &g)| (j.id, profile_block(total_ms, ramp_ms, g)))
                    .collect();
                let sent = self
                    .bus
                    .as_mut()
                    .is_some_and(|b| b.sync_write(t::PROFILE_ACCELERATION.0, &items).is_ok());
                let mut l = live(&self.inner);
                if sent {
                    self.goals = goals.clone();
                    l.pending = Some((
                        goals,
                        Instant::now() + Duration::from_millis(total_ms as u64),
                    ));
                    l.mode = ArmMode::Position;
                    l.stop_note = None;
                } else {
                    l.pending = None;
                }
            }
            Cmd::Torque(on) => self.torque(on),
            Cmd::Jog(v) => {
                if v.iter().all(|x| *x == 0.0) {
                    self.jog = None;
                    live(&self.inner).mode = ArmMode::Position;
                } else {
                    // Start from where the joints stand.
                    for (k, tk) in self.joint_ticks().into_iter().enumerate() {
                        if let Some(tk) = tk {
                            self.goals[k] = tk;
                        }
                    }
                    self.jog = Some(v);
                    let mut l = live(&self.inner);
                    l.mode = ArmMode::Jog;
                    l.pending = None;
                }
            }
            Cmd::Gripper(g) => {
                self.grip = g;
                self.grip_stalled_since = None;
                let pwm = match g {
                    GripperCommand::Open => self.inner.layout.gripper.pwm,
                    GripperCommand::Close => -self.inner.layout.gripper.pwm,
                    GripperCommand::Stop => 0,
                };
                self.write_pwm(pwm);
                live(&self.inner).gripper = if g == GripperCommand::Stop {
                    GripperState::Stopped
                } else {
                    GripperState::Moving
                };
            }
            Cmd::Acknowledge => self.acknowledge(),
        }
    }

    fn write_pwm(&mut self, pwm: i32) {
        let id = self.inner.layout.gripper.id;
        if let Some(b) = self.bus.as_mut() {
            let _ = b.sync_write(t::GOAL_PWM.0, &[(id, (pwm as i16).to_le_bytes().to_vec())]);
        }
    }

    /// Torque off (teach) or on (hold where the hand left the arm: the goal first).
    fn torque(&mut self, on: bool) {
        let arm_ids: Vec<u8> = self
            .inner
            .layout
            .joints
            .iter()
            .flat_map(|j| std::iter::once(j.id).chain(j.shadow))
            .collect();
        if on {
            let ticks = self.joint_ticks();
            let items: Vec<(u8, Vec<u8>)> = self
                .inner
                .layout
                .joints
                .iter()
                .zip(&ticks)
                .filter_map(|(j, tk)| {
                    tk.map(|tk| {
                        (
                            j.id,
                            profile_block(500, 200, tk.clamp(j.ticks[0], j.ticks[1])),
                        )
                    })
                })
                .collect();
            for (k, tk) in ticks.iter().enumerate() {
                if let Some(tk) = tk {
                    self.goals[k] = *tk;
                }
            }
            if let Some(b) = self.bus.as_mut() {
                let _ = b.sync_write(t::PROFILE_ACCELERATION.0, &items);
            }
        }
        let items: Vec<(u8, Vec<u8>)> = arm_ids.iter().map(|&i| (i, vec![on as u8])).collect();
        if let Some(b) = self.bus.as_mut() {
            let _ = b.sync_write(t::TORQUE_ENABLE.0, &items);
        }
        let mut l = live(&self.inner);
        l.mode = if on {
            ArmMode::Position
        } else {
            ArmMode::Teach
        };
        l.pending = None;
        self.jog = None;
    }

    fn jog_step(&mut self) {
        let Some(v) = self.jog.clone() else { return };
        let dt = PERIOD.as_secs_f64();
        let items: Vec<(u8, Vec<u8>)> = self
            .inner
            .layout
            .joints
            .iter()
            .enumerate()
            .map(|(k, j)| {
                let step = (v.get(k).copied().unwrap_or(0.0) * dt / t::TICK_RAD).round() as i32;
                self.goals[k] = (self.goals[k] + step).clamp(j.ticks[0], j.ticks[1]);
                (
                    j.id,
                    profile_block(3 * PERIOD.as_millis() as u32, 0, self.goals[k]),
                )
            })
            .collect();
        if let Some(b) = self.bus.as_mut() {
            let _ = b.sync_write(t::PROFILE_ACCELERATION.0, &items);
        }
    }

    fn gripper_step(&mut self) {
        let (lo, hi) = self.inner.grip_ticks;
        let id = self.inner.layout.gripper.id;
        let Some(r) = self.inner.reading(&live(&self.inner), id) else {
            return;
        };
        let next = match self.grip {
            GripperCommand::Open if r.ticks >= hi => Some(GripperState::Open),
            GripperCommand::Close if r.ticks <= lo => Some(GripperState::Closed),
            GripperCommand::Close if r.velocity.abs() < 0.05 => {
                // Stalled on something between the fingers: holding it (PWM stays on).
                let since = *self.grip_stalled_since.get_or_insert_with(Instant::now);
                (since.elapsed() > Duration::from_millis(300)).then_some(GripperState::Closed)
            }
            _ => {
                self.grip_stalled_since = None;
                None
            }
        };
        if let Some(s) = next {
            let at_limit = r.ticks >= hi || r.ticks <= lo;
            if at_limit {
                // Past its limits the linkage meets a hard stop: cut the PWM, as Interbotix does.
                self.write_pwm(0);
            }
            live(&self.inner).gripper = s;
            if at_limit {
                self.grip = GripperCommand::Stop;
            }
        }
    }

    fn reopen(&mut self) {
        if self.last_reopen.elapsed() < Duration::from_millis(500) {
            return;
        }
        self.last_reopen = Instant::now();
        let baud = self.inner.addr.baud.unwrap_or(self.inner.layout.baud);
        if let Ok(p) = open_port(&self.inner.addr, baud) {
            self.bus = Some(Bus::new(p, REPLY_TIMEOUT));
        }
    }

    /// One state read; `deep` also reads every servo's Hardware Error Status.
    pub(super) fn read_state(&mut self, deep: bool) {
        let ids = self.inner.ids.clone();
        let Some(bus) = self.bus.as_mut() else {
            self.reopen();
            self.note_silence(&ids, "the serial port is closed");
            return;
        };
        let replies = match bus.sync_read(t::STATE_BLOCK.0, t::STATE_BLOCK.1, &ids) {
            Ok(r) => r,
            Err(e) => {
                // The port itself failed (unplugged): drop it and reopen later.
                self.bus = None;
                self.note_silence(&ids, &format!("{e}"));
                return;
            }
        };
        let alert = replies.iter().flatten().any(Reply::alert);
        let hw = if deep || alert {
            bus.sync_read(t::HARDWARE_ERROR.0, 1, &ids).ok()
        } else {
            None
        };
        let now = Instant::now();
        let mut silent = Vec::new();
        {
            let mut l = live(&self.inner);
            for (k, r) in replies.iter().enumerate() {
                match r {
                    // A position a position-mode servo cannot hold, or a temperature or voltage
                    // no servo reads, is not a servo's answer: as good as none.
                    Some(rep)
                        if rep.result() == 0 && rep.data.len() == 21 && plausible(&rep.data) =>
                    {
                        let d = &rep.data;
                        let cur = i16::from_le_bytes([d[0], d[1]]) as f64 * t::CURRENT_UNIT_A;
                        let vel = i32::from_le_bytes([d[2], d[3], d[4], d[5]]) as f64
                            * t::VELOCITY_UNIT_RAD_S;
                        let pos = i32::from_le_bytes([d[6], d[7], d[8], d[9]]);
                        let volt = u16::from_le_bytes([d[18], d[19]]) as f64 * 0.1;
                        let temp = d[20] as f64;
                        let prev_hw = l.readings[k].map(|r| r.hw_error).unwrap_or(0);
                        // With the torque off a hand moves the joints, not the servo.
                        let driven = l.mode != ArmMode::Teach;
                        if let Some(jump) =
                            self.jumped(k, l.readings[k], pos, now).filter(|_| driven)
                        {
                            // Not believed: the last good reading stays, the task is ended.
                            if !l.faults.contains(&jump) {
                                l.faults.push(jump);
                            }
                            continue;
                        }
                        self.read_at[k] = Some(now);
                        l.readings[k] = Some(ServoReading {
                            ticks: pos,
                            velocity: vel,
                            current: cur,
                            voltage: volt,
                            temperature: temp,
                            hw_error: if rep.alert() { prev_hw } else { 0 },
                        });
                    }
                    _ => silent.push(ids[k]),
                }
            }
            if let Some(hw) = &hw {
                for (k, r) in hw.iter().enumerate() {
                    if let (Some(rep), Some(reading)) = (r, l.readings[k].as_mut())
                        && rep.result() == 0
                        && !rep.data.is_empty()
                    {
                        reading.hw_error = rep.data[0];
                    }
                }
            }
            if silent.is_empty() {
                l.last_answer = now;
                if let Some(lost) = l.lost.take() {
                    // Back; the fault stays for the task (a person restarts it).
                    l.faults.push(format!("{lost}; the servos answer again"));
                }
            }
        }
        if !silent.is_empty() {
            let names = self.names(&silent);
            self.note_silence(
                &silent,
                &format!("no answer, or none a servo could give, from {names}"),
            );
        }
        self.check_faults();
        self.check_settled();
    }

    /// "Elbow (ID 4), Shoulder shadow (ID 3)".
    fn names(&self, ids: &[u8]) -> String {
        ids.iter()
            .map(|&i| self.name_of(i))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Why a servo's new position `pos` (ticks) at `now` cannot follow its last believed
    /// reading: further than any of the arm's servos turns in the time between (an XM430 at
    /// most ~4.8 rad/s unloaded; twice that and a few ticks of slack are allowed).
    fn jumped(
        &self,
        k: usize,
        prev: Option<ServoReading>,
        pos: i32,
        now: Instant,
    ) -> Option<String> {
        let (prev, at) = (prev?, self.read_at[k]?);
        // Two loop periods at least: a reading's moment on the bus is not exact.
        let dt = now.duration_since(at).max(2 * PERIOD).as_secs_f64();
        let allowed = ((MAX_SERVO_RAD_S * 2.0 * dt + 0.02) / t::TICK_RAD).ceil() as i32;
        let step = (pos - prev.ticks).abs();
        (step > allowed).then(|| {
            format!(
                "{} read {step} ticks ({:.2} rad) from its last reading {:.0} ms before, more than a servo turns (at most {allowed}): its readings are not believed",
                self.name_of(self.inner.ids[k]),
                step as f64 * t::TICK_RAD,
                dt * 1e3
            )
        })
    }

    fn name_of(&self, id: u8) -> String {
        let l = &self.inner.layout;
        for (k, j) in l.joints.iter().enumerate() {
            let name = self.inner_name(k);
            if j.id == id {
                return format!("{name} (ID {id})");
            }
            if j.shadow == Some(id) {
                return format!("{name} shadow (ID {id})");
            }
        }
        if l.gripper.id == id {
            return format!("Gripper (ID {id})");
        }
        format!("ID {id}")
    }

    pub(super) fn inner_name(&self, k: usize) -> String {
        self.inner
            .names
            .get(k)
            .cloned()
            .unwrap_or_else(|| format!("joint {}", k + 1))
    }

    fn note_silence(&mut self, _ids: &[u8], why: &str) {
        let mut l = live(&self.inner);
        if l.lost.is_none() && l.last_answer.elapsed() >= BUS_SILENCE {
            l.lost = Some(format!(
                "the Dynamixel bus stopped answering for {} ms ({why})",
                BUS_SILENCE.as_millis()
            ));
            l.pending = None;
            l.stop_note = Some(
                "no STOP can reach servos that do not answer: they finish the last move they were given".into(),
            );
        }
    }

    fn check_faults(&mut self) {
        let (hw, shadow): (Vec<(u8, u8)>, Option<f64>) = {
            let l = live(&self.inner);
            let hw = self
                .inner
                .ids
                .iter()
                .zip(&l.readings)
                .filter_map(|(&i, r)| r.filter(|r| r.hw_error != 0).map(|r| (i, r.hw_error)))
                .collect();
            let shadow = self.inner.layout.joints.iter().find_map(|j| {
                let ra = self.inner.reading(&l, j.id)?;
                let rb = self.inner.reading(&l, j.shadow?)?;
                Some(((ra.ticks - rb.ticks) as f64 * t::TICK_RAD).to_degrees())
            });
            (hw, shadow)
        };
        let mut new_faults = Vec::new();
        for (id, bits) in hw {
            if self.handled_hw.contains(&id) {
                continue;
            }
            self.handled_hw.push(id);
            new_faults.push(format!(
                "{}: {} — it has shut its torque off; restarting the task reboots it",
                self.name_of(id),
                hardware_error_text(bits)
            ));
        }
        if let Some(d) = shadow
            && d.abs() > self.inner.layout.shadow_tolerance_deg
            && !live(&self.inner)
                .faults
                .iter()
                .any(|f| f.contains("shadow disagree"))
        {
            new_faults.push(format!(
                "the shoulder and its shadow servo disagree by {:.1}° (more than {}°): a slipped horn or a stripped gear — the two would fight; check the shoulder",
                d.abs(),
                self.inner.layout.shadow_tolerance_deg
            ));
        }
        if !new_faults.is_empty() {
            // Hold every joint; the one in error has already let go.
            self.hold(false);
            let mut l = live(&self.inner);
            l.faults.extend(new_faults);
        }
    }

    fn check_settled(&mut self) {
        let readings = self.joint_readings();
        let ticks: Vec<Option<i32>> = readings.iter().map(|r| r.map(|r| r.ticks)).collect();
        let mut l = live(&self.inner);
        let Some((goals, end)) = l.pending.clone() else {
            return;
        };
        let now = Instant::now();
        if now < end {
            return;
        }
        let vel_ok = readings
            .iter()
            .all(|r| r.is_some_and(|r| r.velocity.abs() < 0.02));
        let worst = goals
            .iter()
            .zip(&ticks)
            .enumerate()
            .filter_map(|(k, (g, t))| t.map(|t| (k, (g - t).abs())))
            .max_by_key(|x| x.1);
        if vel_ok && worst.is_none_or(|(_, e)| e <= 12) {
            l.pending = None;
        } else if now.duration_since(end).as_secs_f64() > SETTLE_GRACE {
            let (k, e) = worst.unwrap_or((0, 0));
            l.faults.push(format!(
                "{} stopped {:.1}° short of its goal {:.1} s after its move should have ended: blocked, or too heavy a load",
                self.inner_name(k),
                (e as f64 * t::TICK_RAD).to_degrees(),
                SETTLE_GRACE
            ));
            l.pending = None;
        }
    }

    fn acknowledge(&mut self) {
        // Reboot servos that shut down (their torque returns off), then hold them.
        let hw: Vec<u8> = {
            let l = live(&self.inner);
            self.inner
                .ids
                .iter()
                .zip(&l.readings)
                .filter_map(|(&i, r)| r.filter(|r| r.hw_error != 0).map(|_| i))
                .collect()
        };
        let mut rebooted = false;
        if let Some(b) = self.bus.as_mut() {
            for id in &hw {
                rebooted |= b.reboot(*id).is_ok();
            }
        }
        if rebooted {
            std::thread::sleep(Duration::from_millis(50));
            self.read_state(true);
            if live(&self.inner).mode != ArmMode::Teach {
                self.torque(true);
            }
        }
        self.handled_hw.clear();
        // A person restarted: the next reading of a servo that jumped is its position again.
        self.read_at.iter_mut().for_each(|t| *t = None);
        let mut l = live(&self.inner);
        if l.lost.is_none() {
            l.faults.clear();
            l.stop_note = None;
            self.inner.stops.acknowledge();
        }
    }
}

/// Whether a state block (Present Current … Present Temperature) could come from a servo in
/// position mode: position within a turn (a few ticks of slack), 0–30 V, 0–150 °C.
fn plausible(d: &[u8]) -> bool {
    let pos = i32::from_le_bytes([d[6], d[7], d[8], d[9]]);
    let volt = u16::from_le_bytes([d[18], d[19]]);
    (-16..=4111).contains(&pos) && volt <= 300 && d[20] <= 150
}

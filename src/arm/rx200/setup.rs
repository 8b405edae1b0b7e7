//! Bringing the RX200's servos up as Interbotix does: each found by a ping and its model
//! checked, drive and operating modes and the shadow servo's link written where they differ
//! (with the torque off), the goal set where the arm stands, then the torque on.

use crate::arm::ArmError;
use crate::arm::dynamixel::bus::{Bus, BusError, Port};
use crate::arm::dynamixel::table::{self as t, mode};
use crate::config::servos::ServoLayout;

/// Each servo's wanted setup, as Interbotix sets an RX200 up: (id, model, drive mode,
/// operating mode, secondary id) — the joints time-based in position mode, a shadow servo
/// turned the other way and following its master, the gripper in PWM mode.
fn wanted_setup(layout: &ServoLayout) -> Vec<(u8, &str, u8, u8, u8)> {
    let mut want: Vec<(u8, &str, u8, u8, u8)> = Vec::new();
    for j in &layout.joints {
        let dm = t::DRIVE_TIME_BASED | if j.reverse { t::DRIVE_REVERSE } else { 0 };
        want.push((j.id, &j.model, dm, mode::POSITION, 255));
        if let Some(s) = j.shadow {
            let dm = t::DRIVE_TIME_BASED | if j.reverse { 0 } else { t::DRIVE_REVERSE };
            want.push((s, &j.model, dm, mode::POSITION, j.id));
        }
    }
    let g = &layout.gripper;
    want.push((
        g.id,
        &g.model,
        if g.reverse { t::DRIVE_REVERSE } else { 0 },
        mode::PWM,
        255,
    ));
    want
}

/// A control-table entry of servo `id` (up to 4 bytes, little-endian). An answer lost once (a
/// noisy cable, a busy host) is asked for again, twice, before the servo is called silent;
/// anything else fails at once.
fn read_entry<P: Port>(bus: &mut Bus<P>, id: u8, e: t::Entry) -> Result<u32, ArmError> {
    let mut tries = 0;
    let rep = loop {
        match bus.read(id, e.0, e.1) {
            Ok(rep) => break rep,
            Err(BusError::Timeout { .. }) if tries < 2 => tries += 1,
            Err(x) => return Err(ArmError::Driver(format!("servo ID {id}: {x}"))),
        }
    };
    let mut b = [0u8; 4];
    b[..rep.data.len().min(4)].copy_from_slice(&rep.data[..rep.data.len().min(4)]);
    Ok(u32::from_le_bytes(b))
}

/// Writes one byte to servo `id`'s entry `e`. The same value written again is harmless, so an
/// answer lost once (as in [`read_entry`]) is written again, twice, before the servo is called
/// silent.
fn write_entry<P: Port>(bus: &mut Bus<P>, id: u8, e: t::Entry, v: u8) -> Result<(), ArmError> {
    let mut tries = 0;
    loop {
        match bus.write(id, e.0, &[v]) {
            Ok(_) => return Ok(()),
            Err(BusError::Timeout { .. }) if tries < 2 => tries += 1,
            Err(x) => {
                return Err(ArmError::Driver(format!(
                    "servo ID {id}: writing address {}: {x}",
                    e.0
                )));
            }
        }
    }
}

/// Pings per servo before setup gives up on it.
const PING_TRIES: u32 = 3;

/// Pings `id` up to [`PING_TRIES`] times: a servo just powered on, or a USB adapter just
/// opened, may miss the first packet, and one lost answer is no reason to refuse the arm.
/// A wrong answer (not a silence) is returned at once.
fn ping_patiently<P: Port>(bus: &mut Bus<P>, id: u8) -> Result<(u16, u8), BusError> {
    let mut tries = 1;
    loop {
        match bus.ping(id) {
            Err(BusError::Timeout { .. }) if tries < PING_TRIES => tries += 1,
            other => return other,
        }
    }
}

/// Pings every servo, checks its model, writes the EEPROM setup where it differs (torque off
/// only), and returns what was found.
pub(super) fn setup<P: Port>(bus: &mut Bus<P>, layout: &ServoLayout) -> Result<String, ArmError> {
    let mut found = Vec::new();
    for (id, model, dm, om, sec) in wanted_setup(layout) {
        let (m, fw) = ping_patiently(bus, id).map_err(|e| {
            ArmError::Driver(format!(
                "servo ID {id} ({model}) does not answer {PING_TRIES} pings: {e}; check its cable and power, and that it is set to {} baud",
                layout.baud
            ))
        })?;
        if t::model_number(model) != Some(m) {
            return Err(ArmError::Driver(format!(
                "servo ID {id} is a {}, the robot config says {model}: is this the right arm or the right ID?",
                t::model_name(m)
            )));
        }
        found.push(format!("{id} {} fw {fw}", t::model_name(m)));
        let r = |bus: &mut Bus<P>, e: t::Entry| read_entry(bus, id, e);
        let have = (
            r(bus, t::DRIVE_MODE)? as u8,
            r(bus, t::OPERATING_MODE)? as u8,
            r(bus, t::SECONDARY_ID)? as u8,
            r(bus, t::RETURN_DELAY)? as u8,
        );
        if (have.0, have.1, have.2) == (dm, om, sec) && have.3 == 0 {
            continue;
        }
        if r(bus, t::TORQUE_ENABLE)? == 1 {
            return Err(ArmError::Driver(format!(
                "servo ID {id}: Drive Mode {}, Operating Mode {}, Secondary ID {} where armlab needs {dm}, {om}, {sec}; these are written only with the torque off, and turning it off now would drop the arm: rest the arm in its sleep pose, power the servos off and on (they start with the torque off), and connect again",
                have.0, have.1, have.2
            )));
        }
        for (e, v) in [
            (t::DRIVE_MODE, dm),
            (t::OPERATING_MODE, om),
            (t::SECONDARY_ID, sec),
            (t::RETURN_DELAY, 0),
        ] {
            write_entry(bus, id, e, v)?;
        }
    }
    // Hold where the arm stands, then torque on: the goal first, so nothing jumps.
    let ids = layout.all_ids();
    let state = bus
        .sync_read(t::PRESENT_POSITION.0, 4, &ids)
        .map_err(|e| ArmError::Driver(format!("reading the servos' positions: {e}")))?;
    let mut items = Vec::new();
    for j in &layout.joints {
        let k = ids.iter().position(|&i| i == j.id).unwrap_or(0);
        let Some(Some(rep)) = state.get(k) else {
            return Err(ArmError::Driver(format!(
                "servo ID {} did not answer the position read",
                j.id
            )));
        };
        let ticks = i32::from_le_bytes([rep.data[0], rep.data[1], rep.data[2], rep.data[3]])
            .clamp(j.ticks[0], j.ticks[1]);
        items.push((j.id, profile_block(1000, 300, ticks)));
    }
    bus.sync_write(t::PROFILE_ACCELERATION.0, &items)
        .map_err(|e| ArmError::Driver(e.to_string()))?;
    let on: Vec<(u8, Vec<u8>)> = ids.iter().map(|&i| (i, vec![1])).collect();
    bus.sync_write(t::TORQUE_ENABLE.0, &on)
        .map_err(|e| ArmError::Driver(e.to_string()))?;
    Ok(format!("{} servos: {}", found.len(), found.join(", ")))
}

/// Profile Acceleration, Profile Velocity and Goal Position, contiguous from address 108.
pub(super) fn profile_block(total_ms: u32, ramp_ms: u32, goal: i32) -> Vec<u8> {
    let mut b = Vec::with_capacity(12);
    b.extend_from_slice(&ramp_ms.to_le_bytes());
    b.extend_from_slice(&total_ms.to_le_bytes());
    b.extend_from_slice(&goal.to_le_bytes());
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::dynamixel::packet;
    use std::io;
    use std::time::Duration;

    /// A servo (ID 1, an XM430-W350 at firmware 45) that lets the first `deaf` pings go by.
    struct Sleepy {
        deaf: u32,
        answer: Vec<u8>,
    }

    impl Port for Sleepy {
        fn send(&mut self, _bytes: &[u8]) -> io::Result<()> {
            if self.deaf > 0 {
                self.deaf -= 1;
            } else {
                let model = t::model_number("XM430-W350").expect("a known model");
                let [lo, hi] = model.to_le_bytes();
                self.answer =
                    packet::encode_status(1, 0, &[lo, hi, 45]).expect("a short status packet");
            }
            Ok(())
        }
        fn recv(&mut self, buf: &mut [u8], _timeout: Duration) -> io::Result<usize> {
            let n = self.answer.len().min(buf.len());
            buf[..n].copy_from_slice(&self.answer[..n]);
            self.answer.drain(..n);
            Ok(n)
        }
        fn discard_input(&mut self) -> io::Result<()> {
            self.answer.clear();
            Ok(())
        }
    }

    fn bus(deaf: u32) -> Bus<Sleepy> {
        let port = Sleepy {
            deaf,
            answer: Vec::new(),
        };
        Bus::new(port, Duration::from_millis(1))
    }

    #[test]
    fn a_servo_that_misses_its_first_pings_is_still_found() {
        let model = t::model_number("XM430-W350").expect("a known model");
        for deaf in 0..PING_TRIES {
            let found = ping_patiently(&mut bus(deaf), 1).expect("found within the tries");
            assert_eq!(found, (model, 45), "after {deaf} lost pings");
        }
    }

    #[test]
    fn a_servo_that_never_answers_is_a_timeout_after_every_try() {
        let e = ping_patiently(&mut bus(PING_TRIES), 1).expect_err("silent");
        assert!(
            matches!(e, BusError::Timeout { ref ids, .. } if ids == &[1]),
            "{e}"
        );
    }
}

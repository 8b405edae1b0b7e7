//! The RX200 behind the [`Arm`] trait, over its Dynamixel bus (a U2D2 at 1 Mbps). One bus
//! thread owns the port: every 10 ms it sends what was commanded (one sync write of profile
//! and goal for all joints: the shoulder's shadow follows through its Secondary ID, as
//! Interbotix sets it up) and reads every servo's current, velocity, position, voltage and
//! temperature in one sync read, with Hardware Error Status read whenever a servo raises its
//! alert bit (and every tenth cycle). From those it keeps the arm's state and its faults:
//!
//! * a hardware error (overload, overheating, voltage…) is a fault in words naming the joint;
//!   the other joints are told to hold where they are (the one in error has shut its own
//!   torque off, as its Shutdown register says); a person's restart reboots it and holds it.
//! * the shoulder and its shadow reading more than `shadow_tolerance_deg` apart is a fault
//!   (a slipped horn or a stripped gear: the two would fight).
//! * no answer for [`BUS_SILENCE`] is a fault; the thread keeps trying (reopening the port
//!   when it failed) and says when the servos answer again; motion never resumes by itself.
//!
//! The e-stop holds: each joint's goal becomes where it stands (plus a short stopping
//! distance), and the torque stays on. Interbotix's own control station turns the torque off
//! on e-stop, which drops the arm onto the board; here torque goes off only when a person asks
//! for teach mode. On a bus that does not answer a stop cannot be confirmed, and the fault
//! says so: the servos then finish the last move they were given.

mod bus_loop;

use super::setup::setup;
use crate::arm::dynamixel::bus::Bus;
use crate::arm::{
    Arm, ArmError, ArmMode, ArmState, FreeDrive, GripperCommand, GripperDrive, GripperState,
    StopHandle, StopLine, StopOutcome, StopTracker,
};
use crate::config::servos::ServoLayout;
use crate::kin::{Joints, RobotModel};
use bus_loop::Looper;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Sender, channel};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The bus loop's period.
pub const PERIOD: Duration = Duration::from_millis(10);
/// No answer for this long is a lost bus.
pub const BUS_SILENCE: Duration = Duration::from_millis(200);
/// How long one transaction waits for its answers.
pub const REPLY_TIMEOUT: Duration = Duration::from_millis(30);
/// The e-stop's profile: the whole stop (ms), half of it ramp.
const STOP_PROFILE_MS: u32 = 200;
/// A move not settled this long after its profile ended is a fault (s).
const SETTLE_GRACE: f64 = 2.0;

/// Where the arm is: `rx200:///dev/ttyUSB0[?baud=1000000]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Rx200Address {
    /// The serial device (the U2D2).
    pub port: PathBuf,
    /// Bus speed; the robot config's when absent.
    pub baud: Option<u32>,
}

impl std::str::FromStr for Rx200Address {
    type Err = String;
    fn from_str(url: &str) -> Result<Rx200Address, String> {
        let help =
            "write rx200:///dev/ttyUSB0[?baud=1000000] (three slashes: the device's absolute path)";
        let rest = url
            .strip_prefix("rx200://")
            .ok_or_else(|| format!("arm address {url:?}: {help}"))?;
        let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
        if !path.starts_with('/') || path.len() < 2 || path.contains('\0') {
            return Err(format!(
                "arm address {url:?}: {path:?} is not an absolute device path; {help}"
            ));
        }
        let mut baud = None;
        for kv in query.split('&').filter(|s| !s.is_empty()) {
            match kv.split_once('=') {
                Some(("baud", b)) => {
                    let v: u32 = b
                        .parse()
                        .ok()
                        .filter(|v| (9600..=4_500_000).contains(v))
                        .ok_or_else(|| {
                            format!(
                                "arm address {url:?}: baud={b} is not a rate from 9600 to 4500000"
                            )
                        })?;
                    baud = Some(v);
                }
                _ => {
                    return Err(format!(
                        "arm address {url:?}: unknown option {kv:?} (only baud=RATE)"
                    ));
                }
            }
        }
        Ok(Rx200Address {
            port: PathBuf::from(path),
            baud,
        })
    }
}

/// What one servo said last.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ServoReading {
    /// Present Position (ticks).
    pub ticks: i32,
    /// Present Velocity (rad/s at the servo).
    pub velocity: f64,
    /// Present Current (A).
    pub current: f64,
    /// Present Input Voltage (V).
    pub voltage: f64,
    /// Present Temperature (°C).
    pub temperature: f64,
    /// Hardware Error Status.
    pub hw_error: u8,
}

/// What the bus loop knows.
#[derive(Debug)]
struct Live {
    readings: Vec<Option<ServoReading>>,
    /// When every servo last answered.
    last_answer: Instant,
    lost: Option<String>,
    /// Latched faults (hardware errors, shadow disagreement), each in words.
    faults: Vec<String>,
    mode: ArmMode,
    /// A move's goal and when its profile ends.
    pending: Option<(Vec<i32>, Instant)>,
    gripper: GripperState,
    /// Loop cycles completed and when the count started (for the rate).
    cycles: u64,
    since: Instant,
    stop_note: Option<String>,
}

/// A command for the bus thread.
#[derive(Debug)]
enum Cmd {
    Move {
        goals: Vec<i32>,
        total_ms: u32,
        ramp_ms: u32,
    },
    Torque(bool),
    Jog(Vec<f64>),
    Gripper(GripperCommand),
    Acknowledge,
}

struct Inner {
    layout: ServoLayout,
    ids: Vec<u8>,
    live: Mutex<Live>,
    stop: AtomicBool,
    quit: AtomicBool,
    tx: Mutex<Sender<Cmd>>,
    addr: Rx200Address,
    joints: usize,
    names: Vec<String>,
    /// The gripper's closed and open limits (ticks), from its linkage.
    grip_ticks: (i32, i32),
    /// What became of the last stop.
    stops: StopTracker,
}

/// The RX200's stop line: a flag the bus thread acts on at its next cycle (10 ms).
struct Rx200Stop(Arc<Inner>);

impl StopLine for Rx200Stop {
    fn stop(&self) {
        self.0.stops.ask();
        self.0.stop.store(true, Ordering::SeqCst);
    }
    fn outcome(&self) -> StopOutcome {
        self.0.stops.get()
    }
}

/// A joint whose servo reads no faster than this (rad/s, a little over one velocity unit of
/// 0.229 rpm) stands still.
const STILL_RAD_S: f64 = 0.05;
/// The fastest any of the arm's servos turns (rad/s; an XM430-W350 unloaded, 46 rpm).
const MAX_SERVO_RAD_S: f64 = 4.8;
/// How long after a STOP every servo must read still before the stop counts as confirmed.
const STOP_CONFIRM_WITHIN: Duration = Duration::from_secs(1);

fn live(i: &Inner) -> MutexGuard<'_, Live> {
    i.live.lock().unwrap_or_else(|p| p.into_inner())
}

impl Inner {
    /// The last reading of servo `id` in `l`.
    fn reading(&self, l: &Live, id: u8) -> Option<ServoReading> {
        let k = self.ids.iter().position(|&i| i == id)?;
        l.readings.get(k).copied().flatten()
    }

    /// The last reading of each arm joint's servo (not a shadow's), base first.
    fn joint_readings(&self, l: &Live) -> Vec<Option<ServoReading>> {
        self.layout
            .joints
            .iter()
            .map(|j| self.reading(l, j.id))
            .collect()
    }
}

/// The driver.
pub struct Rx200Arm {
    inner: Arc<Inner>,
    thread: Option<JoinHandle<()>>,
    servos_found: String,
}

fn open_port(addr: &Rx200Address, baud: u32) -> Result<serial2::SerialPort, ArmError> {
    serial2::SerialPort::open(&addr.port, baud).map_err(|e| {
        ArmError::Driver(format!(
            "cannot open {} at {baud} baud: {e} (is the U2D2 plugged in, and are you in the dialout group?)",
            addr.port.display()
        ))
    })
}

impl Rx200Arm {
    /// Opens the bus, finds every servo of the robot's `[servos]`, checks their models, sets
    /// them up as Interbotix does (drive mode, operating mode, shadow) where their torque is
    /// off, and holds the arm where it stands.
    pub fn connect(addr: Rx200Address, model: Arc<RobotModel>) -> Result<Rx200Arm, ArmError> {
        let layout = model.servos().cloned().ok_or_else(|| {
            ArmError::Driver(format!(
                "robot {} has no [servos] table: rx200:// drives a Dynamixel arm (try --robot rx200)",
                model.name()
            ))
        })?;
        let baud = addr.baud.unwrap_or(layout.baud);
        let port = open_port(&addr, baud)?;
        let mut bus = Bus::new(port, REPLY_TIMEOUT);
        let found = setup(&mut bus, &layout)?;
        let ids = layout.all_ids();
        let (tx, rx) = channel();
        let now = Instant::now();
        let inner = Arc::new(Inner {
            joints: layout.joints.len(),
            names: model.joint_names().to_vec(),
            grip_ticks: layout.gripper.tick_limits(),
            ids: ids.clone(),
            layout,
            live: Mutex::new(Live {
                readings: vec![None; ids.len()],
                last_answer: now,
                lost: None,
                faults: Vec::new(),
                mode: ArmMode::Position,
                pending: None,
                gripper: GripperState::Open,
                cycles: 0,
                since: now,
                stop_note: None,
            }),
            stop: AtomicBool::new(false),
            quit: AtomicBool::new(false),
            tx: Mutex::new(tx),
            addr,
            stops: StopTracker::default(),
        });
        // A valid reading of every joint before returning: no state reaches a script before
        // the arm's own (nonsense at connect is no reading, and says which servo gave it).
        let mut looper = Looper::new(inner.clone(), bus, rx);
        let t0 = Instant::now();
        loop {
            looper.read_state(true);
            let missing: Vec<usize> = looper
                .joint_readings()
                .iter()
                .enumerate()
                .filter(|(_, r)| r.is_none())
                .map(|(k, _)| k)
                .collect();
            if missing.is_empty() {
                break;
            }
            if t0.elapsed() > Duration::from_millis(500) {
                let names: Vec<String> = missing.iter().map(|&k| looper.inner_name(k)).collect();
                return Err(ArmError::Driver(format!(
                    "no valid reading from {} within 500 ms of connecting (nonsense or silence on the bus): check its cable and power",
                    names.join(", ")
                )));
            }
            std::thread::sleep(PERIOD);
        }
        let thread = std::thread::Builder::new()
            .name("rx200-bus".into())
            .spawn(move || looper.run())
            .map_err(|e| ArmError::Driver(format!("cannot start the bus thread: {e}")))?;
        Ok(Rx200Arm {
            inner,
            thread: Some(thread),
            servos_found: found,
        })
    }

    /// What was found on the bus ("7 servos: 1 XM430-W350 fw 46, …").
    pub fn servos_found(&self) -> &str {
        &self.servos_found
    }

    /// The loop's rate over its life so far (Hz).
    pub fn loop_rate(&self) -> f64 {
        let l = live(&self.inner);
        l.cycles as f64 / l.since.elapsed().as_secs_f64().max(1e-9)
    }

    /// The last reading of every servo, by ID (joints, shadow, gripper).
    pub fn readings(&self) -> Vec<(u8, Option<ServoReading>)> {
        let l = live(&self.inner);
        self.inner
            .ids
            .iter()
            .copied()
            .zip(l.readings.iter().copied())
            .collect()
    }

    fn send(&self, c: Cmd) -> Result<(), ArmError> {
        self.inner
            .tx
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .send(c)
            .map_err(|_| ArmError::Driver("the bus thread has ended".into()))
    }

    fn check_ready(&self) -> Result<(), ArmError> {
        let l = live(&self.inner);
        if let Some(f) = l.lost.as_ref().or(l.faults.first()) {
            return Err(ArmError::Driver(format!(
                "{f} (restart the task once it is mended)"
            )));
        }
        Ok(())
    }
}

/// The trapezoid all joints share: (whole move, ramp) in ms for the largest distance `d` (rad)
/// at peak speed `v` (rad/s) and acceleration `a` (rad/s²).
pub fn profile_times(d: f64, v: f64, a: f64) -> (u32, u32) {
    let (v, a) = (v.max(1e-3), a.max(1e-3));
    let (total, ramp) = if d <= v * v / a {
        let t = 2.0 * (d / a).sqrt();
        (t, t / 2.0)
    } else {
        (d / v + v / a, v / a)
    };
    // At least two loop periods, so that even a tiny move is a profile and not a jump.
    let total_ms = (total * 1000.0).ceil().max(20.0) as u32;
    (total_ms, ((ramp * 1000.0).round() as u32).min(total_ms / 2))
}

impl Drop for Rx200Arm {
    fn drop(&mut self) {
        self.inner.quit.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Arm for Rx200Arm {
    fn describe(&self) -> String {
        format!("rx200://{}", self.inner.addr.port.display())
    }

    fn state(&self) -> ArmState {
        let l = live(&self.inner);
        let n = self.inner.joints;
        let mut q = vec![0.0; n];
        let mut v = vec![0.0; n];
        let readings = self.inner.joint_readings(&l);
        for (k, (j, r)) in self.inner.layout.joints.iter().zip(readings).enumerate() {
            if let Some(r) = r {
                q[k] = j.angle_of(r.ticks);
                v[k] = r.velocity;
            }
        }
        let fault = l
            .lost
            .clone()
            .or_else(|| (!l.faults.is_empty()).then(|| l.faults.join("; ")))
            .map(|f| match &l.stop_note {
                Some(n) => format!("{f} — {n}"),
                None => f,
            });
        ArmState {
            joints: Joints::from_slice(&q).unwrap_or_else(|_| Joints::zeros(n)),
            velocities: Joints::from_slice(&v).unwrap_or_else(|_| Joints::zeros(n)),
            moving: l.pending.is_some(),
            mode: l.mode,
            gripper: l.gripper,
            fault,
            vendor_pose: None,
        }
    }

    fn move_joints(&mut self, target: &[f64], speed: f64, accel: f64) -> Result<(), ArmError> {
        self.check_ready()?;
        let n = self.inner.joints;
        if target.len() != n {
            return Err(ArmError::Driver(format!(
                "{} joint angles for a {n}-joint arm",
                target.len()
            )));
        }
        if live(&self.inner).mode == ArmMode::Teach {
            return Err(ArmError::Mode(
                "the torque is off (teach mode): leave teach mode before moving".into(),
            ));
        }
        let now = self.state().joints;
        let d = target
            .iter()
            .zip(now.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let (total_ms, ramp_ms) = profile_times(d, speed, accel);
        let goals = self
            .inner
            .layout
            .joints
            .iter()
            .zip(target)
            .map(|(j, &q)| j.ticks_for(q).clamp(j.ticks[0], j.ticks[1]))
            .collect();
        // Moving from now on, even before the bus thread has written it (which then puts the
        // goals here).
        live(&self.inner).pending = Some((
            vec![],
            Instant::now() + Duration::from_millis(total_ms as u64 + 20),
        ));
        self.send(Cmd::Move {
            goals,
            total_ms,
            ramp_ms,
        })
    }

    fn stop(&mut self) {
        Rx200Stop(self.inner.clone()).stop();
    }

    fn stop_outcome(&self) -> StopOutcome {
        self.inner.stops.get()
    }

    fn stop_handle(&self) -> Option<StopHandle> {
        Some(Arc::new(Rx200Stop(self.inner.clone())))
    }

    fn jog(&mut self, velocities: &[f64]) -> Result<(), ArmError> {
        if velocities.iter().any(|v| *v != 0.0) {
            self.check_ready()?;
        }
        self.send(Cmd::Jog(velocities.to_vec()))
    }

    fn acknowledge(&mut self) {
        let _ = self.send(Cmd::Acknowledge);
    }

    fn gripper(&mut self) -> Option<&mut dyn GripperDrive> {
        Some(self)
    }

    fn free_drive(&mut self) -> Option<&mut dyn FreeDrive> {
        Some(self)
    }
}

impl GripperDrive for Rx200Arm {
    fn grip(&mut self, cmd: GripperCommand) -> Result<(), ArmError> {
        self.check_ready()?;
        self.send(Cmd::Gripper(cmd))?;
        // Moving from the moment the command is accepted, as the bus thread will say once it
        // takes it: a wait for the gripper that looked before then would see the old state
        // ("open") and end before the jaws moved (seen on a busy machine).
        live(&self.inner).gripper = if cmd == GripperCommand::Stop {
            GripperState::Stopped
        } else {
            GripperState::Moving
        };
        Ok(())
    }
}

impl FreeDrive for Rx200Arm {
    fn set_teach(&mut self, on: bool) -> Result<(), ArmError> {
        if on {
            self.check_ready()?;
        }
        self.send(Cmd::Torque(!on))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses() {
        let a: Rx200Address = "rx200:///dev/ttyUSB0".parse().unwrap();
        assert_eq!(a.port, PathBuf::from("/dev/ttyUSB0"));
        assert_eq!(a.baud, None);
        let a: Rx200Address = "rx200:///dev/ttyUSB1?baud=57600".parse().unwrap();
        assert_eq!(a.baud, Some(57600));
        for bad in [
            "rx200://dev/ttyUSB0",
            "lite6://x",
            "rx200:///dev/x?baud=12",
            "rx200:///dev/x?speed=1",
            "rx200://",
        ] {
            let e = bad.parse::<Rx200Address>().unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn profile_times_are_trapezoids() {
        // 1 rad at 1 rad/s, 2 rad/s²: 0.5 s ramps, 1.5 s in all.
        assert_eq!(profile_times(1.0, 1.0, 2.0), (1500, 500));
        // Short: triangular.
        let (t, r) = profile_times(0.02, 1.0, 2.0);
        assert_eq!(r * 2, t.max(r * 2));
        assert!(profile_times(0.0, 1.0, 1.0).0 >= 20);
    }
}

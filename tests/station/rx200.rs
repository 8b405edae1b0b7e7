//! The RX200 driver against the fake servo bus over a pseudo-terminal: setup as Interbotix
//! does it, waypoints reached, the e-stop holds with the torque on, a servo's hardware error
//! ends the task in words, the shadow's disagreement is caught, a bus cut mid-move is a fault
//! and its return is noticed, garbage on the line costs nothing, teaching by hand with the
//! torque off, the gripper, and servo offsets applied.

use crate::common;

use armlab::arm::dynamixel::table::{self as t, hw};
use armlab::arm::rx200::{FakeFault, FakeRx200, Rx200Address, Rx200Arm};
use armlab::arm::{Arm, ArmMode, FreeDrive, GripperCommand, GripperDrive, GripperState};
use armlab::kin::RobotModel;
use armlab::kin::load::load_robot;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn model() -> Arc<RobotModel> {
    Arc::new(load_robot("rx200").unwrap())
}

fn pair_with(model: Arc<RobotModel>) -> (FakeRx200, Rx200Arm) {
    let sleep = model.pose("sleep").unwrap();
    let fake = FakeRx200::start_pty(model.clone(), &sleep, None).unwrap();
    let addr: Rx200Address = fake.url().parse().unwrap();
    let arm = Rx200Arm::connect(addr, model).unwrap();
    (fake, arm)
}

fn pair() -> (FakeRx200, Rx200Arm) {
    pair_with(model())
}

/// Waits until `f` holds or `secs` pass; returns whether it held.
fn wait(secs: f64, mut f: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < secs {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    f()
}

fn max_err(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn setup_writes_interbotix_modes_and_holds_where_it_stands() {
    let (fake, arm) = pair();
    // Drive Mode: time-based profile; elbow and wrist angle reversed; the shadow mirrored.
    assert_eq!(fake.register(1, t::DRIVE_MODE), Some(4));
    assert_eq!(fake.register(2, t::DRIVE_MODE), Some(4));
    assert_eq!(fake.register(3, t::DRIVE_MODE), Some(5));
    assert_eq!(fake.register(4, t::DRIVE_MODE), Some(5));
    assert_eq!(fake.register(3, t::SECONDARY_ID), Some(2));
    assert_eq!(fake.register(7, t::OPERATING_MODE), Some(16));
    for id in 1..=7 {
        assert_eq!(fake.register(id, t::TORQUE_ENABLE), Some(1), "ID {id}");
    }
    let sleep = model().pose("sleep").unwrap();
    let s = arm.state();
    assert!(
        max_err(s.joints.as_slice(), &sleep) < 0.002,
        "{:?}",
        s.joints
    );
    assert!(
        arm.servos_found().starts_with("7 servos"),
        "{}",
        arm.servos_found()
    );
    assert!(s.fault.is_none(), "{:?}", s.fault);
}

#[test]
fn waypoints_are_reached_at_the_profile() {
    let (_fake, mut arm) = pair();
    let waypoints = [
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [-std::f64::consts::FRAC_PI_2, -0.5, -0.3, 0.0, 0.0],
        [0.6, 0.3, 0.4, -0.5, 1.0],
    ];
    for w in waypoints {
        let t0 = Instant::now();
        arm.move_joints(&w, 1.0, 4.0).unwrap();
        assert!(arm.state().moving);
        assert!(
            wait(10.0, || !arm.state().moving),
            "move to {w:?} never ended"
        );
        let took = t0.elapsed().as_secs_f64();
        let s = arm.state();
        assert!(
            max_err(s.joints.as_slice(), &w) < 0.003,
            "{w:?}: at {:?}",
            s.joints
        );
        assert!(s.fault.is_none(), "{:?}", s.fault);
        assert!(took > 0.2, "{took}");
    }
    eprintln!("bus loop at {:.1} Hz", arm.loop_rate());
    assert!(
        arm.loop_rate() >= 50.0,
        "bus loop at {:.1} Hz",
        arm.loop_rate()
    );
    // Current from the load model: the shoulder carries the arm at the last pose.
    let shoulder = arm
        .readings()
        .into_iter()
        .find(|(i, _)| *i == 2)
        .unwrap()
        .1
        .unwrap();
    assert!(shoulder.current.abs() > 0.01, "{shoulder:?}");
    assert!((shoulder.voltage - 12.0).abs() < 0.5);
}

#[test]
fn estop_holds_with_the_torque_on() {
    let (fake, mut arm) = pair();
    arm.move_joints(&[1.5, 0.0, 0.0, 0.0, 0.0], 0.5, 2.0)
        .unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    let stop = arm.stop_handle().unwrap();
    stop.stop();
    assert!(wait(2.0, || arm.state().mode == ArmMode::Stopped));
    // Confirmed once every servo reads still.
    assert!(wait(1.0, || matches!(
        stop.outcome(),
        armlab::arm::StopOutcome::Confirmed { .. }
    )));
    std::thread::sleep(Duration::from_millis(400));
    let a = fake.positions()[&1];
    std::thread::sleep(Duration::from_millis(300));
    let b = fake.positions()[&1];
    assert_eq!(a, b, "the waist still moves after the stop");
    eprintln!("e-stop: the waist held at tick {b} (goal 3025, from 2048)");
    // Stopped well short of 1.5 rad (3025 ticks), never dropped: torque on everywhere.
    assert!(b < 2900, "{b}");
    for id in 1..=6 {
        assert_eq!(
            fake.register(id, t::TORQUE_ENABLE),
            Some(1),
            "ID {id} let go"
        );
    }
    // Moving again after a stop works.
    arm.move_joints(&[0.0; 5], 1.0, 4.0).unwrap();
    assert!(wait(6.0, || !arm.state().moving));
}

#[test]
fn a_servo_error_is_a_fault_in_words_and_a_restart_reboots_it() {
    let (fake, mut arm) = pair();
    fake.inject(FakeFault::Hardware {
        id: 4,
        bits: hw::OVERLOAD,
    });
    assert!(wait(2.0, || arm.state().fault.is_some()));
    let f = arm.state().fault.unwrap();
    assert!(f.contains("Elbow (ID 4)") && f.contains("overload"), "{f}");
    let e = arm.move_joints(&[0.0; 5], 1.0, 4.0).unwrap_err();
    assert!(e.to_string().contains("overload"), "{e}");
    // The elbow let go (its Shutdown), the others hold.
    assert_eq!(fake.register(4, t::TORQUE_ENABLE), Some(0));
    assert_eq!(fake.register(1, t::TORQUE_ENABLE), Some(1));
    arm.acknowledge();
    assert!(
        wait(2.0, || arm.state().fault.is_none()),
        "{:?}",
        arm.state().fault
    );
    assert!(wait(1.0, || fake.register(4, t::TORQUE_ENABLE) == Some(1)));
    assert_eq!(fake.register(4, t::HARDWARE_ERROR), Some(0));
    arm.move_joints(&[0.0; 5], 1.0, 4.0).unwrap();
    assert!(wait(6.0, || !arm.state().moving));
    // Overheating and voltage read in words too.
    fake.inject(FakeFault::Hardware {
        id: 6,
        bits: hw::VOLTAGE,
    });
    assert!(wait(2.0, || arm.state().fault.is_some_and(|f| f
        .contains("Wrist Rotate (ID 6)")
        && f.contains("voltage"))));
}

#[test]
fn the_shadow_disagreeing_is_a_fault() {
    let (fake, arm) = pair();
    fake.inject(FakeFault::ShadowSlip(20));
    std::thread::sleep(Duration::from_millis(200));
    assert!(arm.state().fault.is_none(), "1.8° is within tolerance");
    fake.inject(FakeFault::ShadowSlip(80));
    assert!(wait(2.0, || arm.state().fault.is_some()));
    let f = arm.state().fault.unwrap();
    assert!(f.contains("shadow") && f.contains("7.0°"), "{f}");
}

#[test]
fn a_bus_cut_mid_move_is_a_fault_and_its_return_is_noticed() {
    let (fake, mut arm) = pair();
    arm.move_joints(&[1.0, 0.0, 0.0, 0.0, 0.0], 1.0, 4.0)
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    fake.inject(FakeFault::Cut(true));
    let t0 = Instant::now();
    assert!(wait(2.0, || arm.state().fault.is_some()));
    let noticed = t0.elapsed();
    let f = arm.state().fault.unwrap();
    assert!(f.contains("stopped answering"), "{f}");
    eprintln!("bus cut noticed after {noticed:?}");
    // Within the 2 s waited above: the order of it is printed (the bus thread's read timeout
    // and retry here), not asserted, as a loaded machine schedules late.
    assert!(!arm.state().moving);
    // A stop cannot reach servos that do not answer, and the fault says so.
    arm.stop();
    assert!(wait(1.0, || arm.state().fault.is_some_and(|f| f
        .contains("could not be sent")
        || f.contains("no STOP can reach"))));
    assert!(arm.move_joints(&[0.0; 5], 1.0, 4.0).is_err());
    fake.inject(FakeFault::Cut(false));
    assert!(wait(2.0, || arm
        .state()
        .fault
        .is_some_and(|f| f.contains("answer again"))));
    arm.acknowledge();
    assert!(
        wait(2.0, || arm.state().fault.is_none()),
        "{:?}",
        arm.state().fault
    );
    arm.move_joints(&[0.0; 5], 1.0, 4.0).unwrap();
    assert!(wait(6.0, || !arm.state().moving));
    // One silent servo is a lost bus too (it breaks every sync read after it).
    fake.inject(FakeFault::Silent(5));
    assert!(
        wait(2.0, || arm
            .state()
            .fault
            .is_some_and(|f| f.contains("Wrist Angle (ID 5)"))),
        "{:?}",
        arm.state().fault
    );
}

#[test]
fn a_well_framed_impossible_reading_is_no_reading() {
    let (fake, arm) = pair();
    let before = arm.state().joints;
    fake.inject(FakeFault::Nonsense(4));
    assert!(wait(2.0, || arm.state().fault.is_some()));
    let f = arm.state().fault.unwrap();
    assert!(
        f.contains("none a servo could give") && f.contains("Elbow (ID 4)"),
        "{f}"
    );
    // The state keeps the last sensible reading, never the million ticks.
    assert!((arm.state().joints[2] - before[2]).abs() < 0.01);
}

#[test]
fn garbage_on_the_line_costs_nothing() {
    let (fake, mut arm) = pair();
    arm.move_joints(&[0.5, 0.2, 0.2, 0.0, 0.0], 1.0, 4.0)
        .unwrap();
    let mut rng = 12345u64;
    for _ in 0..60 {
        let bytes: Vec<u8> = (0..200)
            .map(|_| {
                rng = rng
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let b = (rng >> 33) as u8;
                // Plenty of header bytes, so the decoder meets false starts.
                if b < 60 {
                    0xFF
                } else if b < 90 {
                    0xFD
                } else {
                    b
                }
            })
            .collect();
        fake.inject(FakeFault::Garbage(bytes));
        std::thread::sleep(Duration::from_millis(15));
    }
    assert!(wait(6.0, || !arm.state().moving));
    let s = arm.state();
    assert!(s.fault.is_none(), "{:?}", s.fault);
    assert!(max_err(s.joints.as_slice(), &[0.5, 0.2, 0.2, 0.0, 0.0]) < 0.003);
}

#[test]
fn teaching_by_hand_with_the_torque_off() {
    let (fake, mut arm) = pair();
    arm.set_teach(true).unwrap();
    assert!(wait(1.0, || fake.register(1, t::TORQUE_ENABLE) == Some(0)));
    assert_eq!(fake.register(3, t::TORQUE_ENABLE), Some(0));
    assert_eq!(arm.state().mode, ArmMode::Teach);
    assert!(arm.move_joints(&[0.0; 5], 1.0, 4.0).is_err());
    // A hand turns the waist to 2500 ticks (+0.694 rad) and the shoulder to 1500.
    fake.inject(FakeFault::Hand { id: 1, ticks: 2500 });
    fake.inject(FakeFault::Hand { id: 2, ticks: 1500 });
    assert!(wait(1.0, || (arm.state().joints[0] - 452.0 * t::TICK_RAD)
        .abs()
        < 1e-9));
    // Torque back on: the arm holds where the hand left it (no jump to an old goal).
    arm.set_teach(false).unwrap();
    assert!(wait(1.0, || fake.register(1, t::TORQUE_ENABLE) == Some(1)));
    std::thread::sleep(Duration::from_millis(700));
    let p = fake.positions();
    assert_eq!((p[&1], p[&2], p[&3]), (2500, 1500, 1500));
}

#[test]
fn gripper_opens_and_closes_to_its_limits() {
    let (fake, mut arm) = pair();
    arm.grip(GripperCommand::Close).unwrap();
    assert!(wait(5.0, || arm.state().gripper == GripperState::Closed));
    // At the closed limit the PWM is cut, as Interbotix's SDK does.
    assert!(wait(1.0, || fake.register(7, t::GOAL_PWM) == Some(0)));
    let g = model().servos().unwrap().gripper.clone();
    let w = g.width_at(fake.positions()[&7]);
    assert!((w - 30.0).abs() < 1.5, "closed at {w:.1} mm");
    arm.grip(GripperCommand::Open).unwrap();
    assert!(wait(5.0, || arm.state().gripper == GripperState::Open));
    let w = g.width_at(fake.positions()[&7]);
    assert!((w - 74.0).abs() < 1.5, "open at {w:.1} mm");
}

#[test]
fn seed_servo_offsets_are_applied() {
    // Seed 001's TABLE II "SERVO OFFSETS" as the station's offsets: the kinematic angle at the
    // servo's centre tick.
    let mut m = load_robot("rx200").unwrap();
    let mut layout = m.servos().unwrap().clone();
    let offsets = [90.0, -74.14, 70.0, -3.0, 0.0];
    for (j, o) in layout.joints.iter_mut().zip(offsets) {
        j.offset_deg = o;
        j.ticks = [0, 4095];
    }
    let wc = m.workcell_name().to_string();
    m = m.with_station(Some(layout.clone()), Some(wc));
    let model = Arc::new(m);
    let (fake, mut arm) = pair_with(model);
    let q = [1.2, -1.0, 1.0, 0.2, 0.5];
    arm.move_joints(&q, 1.0, 4.0).unwrap();
    assert!(wait(8.0, || !arm.state().moving));
    let p = fake.positions();
    for (k, (j, o)) in layout.joints.iter().zip(offsets).enumerate() {
        let want = 2048 + ((q[k] - f64::to_radians(o)) / t::TICK_RAD).round() as i32;
        assert_eq!(p[&j.id], want, "joint {k}");
    }
    assert!(max_err(arm.state().joints.as_slice(), &q) < 0.001);
}

/// `armlab fake-rx200 --pty TTY` started in `dir` (stdin and stdout piped), once its link is there.
pub(crate) fn fake_binary(dir: &std::path::Path, tty: &std::path::Path) -> common::bin::Running {
    use std::process::Stdio;
    let fake = common::bin::armlab()
        .args(["fake-rx200", "--pty"])
        .arg(tty)
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn();
    assert!(wait(10.0, || tty.exists()), "the fake did not start");
    fake
}

/// `armlab fake-rx200` and `armlab run --arm rx200://…` as a station runs them, from a folder
/// other than the repo: waypoints reached; then a servo's overload, injected on the fake's
/// stdin mid-task, ends the task with the fault in words.
#[test]
fn the_binary_drives_the_fake_and_a_servo_error_ends_the_task() {
    use std::io::Write;
    use std::process::Stdio;
    let dir = tempfile::tempdir().unwrap();
    let tty = dir.path().join("ttyRX200");
    let mut fake = fake_binary(dir.path(), &tty);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scripts/rx200_moves.lua");
    let url = format!("rx200://{}", tty.display());
    let run = |rounds: &str| {
        common::bin::armlab()
            .args([
                "run",
                script,
                "--robot",
                "rx200",
                "--arm",
                &url,
                "--headless",
                "--arg",
            ])
            .arg(format!("rounds={rounds}"))
            .arg("--data")
            .arg(dir.path())
            .current_dir(dir.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
    };
    let out = run("1").wait();
    let text = out.text();
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("connected to rx200://") && text.contains("7 servos"),
        "{text}"
    );
    assert_eq!(text.matches("reached, 0.00").count(), 3, "{text}");
    assert!(text.contains("gripper closed"), "{text}");

    // A long task; the elbow overloads two seconds in.
    let child = run("20");
    std::thread::sleep(Duration::from_secs(2));
    fake.child()
        .stdin
        .as_mut()
        .unwrap()
        .write_all(b"overload 4\n")
        .unwrap();
    let t0 = Instant::now();
    let out = child.wait();
    let text = out.text();
    // Exit 3: the task was stopped (an arm fault stops it).
    assert_eq!(out.status.code(), Some(3), "{text}");
    assert!(
        text.contains("STOP: arm fault: Elbow (ID 4): overload"),
        "{text}"
    );
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "the task went on for {:?}",
        t0.elapsed()
    );
    // The fake ends with its stdin.
    drop(fake.child().stdin.take());
    let _ = fake.wait();
}

/// `armlab fake-rx200 --pty LINK` ended by SIGTERM, SIGINT or SIGHUP (a terminal closed):
/// its link is removed (left, the next run would open a dead link), exit 128 + the signal.
#[test]
fn the_fake_removes_its_pty_link_when_a_signal_ends_it() {
    let dir = tempfile::tempdir().unwrap();
    for sig in [libc::SIGTERM, libc::SIGINT, libc::SIGHUP] {
        let tty = dir.path().join(format!("ttyRX{sig}"));
        let mut fake = fake_binary(dir.path(), &tty);
        fake.signal(sig);
        let ended = fake.wait_at_most(Duration::from_secs(5)).expect("it ended");
        assert_eq!(ended.code(), 128 + sig, "{}", ended.text());
        assert!(
            std::fs::symlink_metadata(&tty).is_err(),
            "the link {} is left after signal {sig}",
            tty.display()
        );
        assert!(
            ended.out().contains("a fault stays for every connection"),
            "{}",
            ended.out()
        );
    }
}

/// The bus master's bulk read against the fake: different addresses and lengths from
/// different servos in one transaction, in order; a silent servo's entry is missing.
#[test]
fn bulk_read_of_different_registers() {
    use armlab::arm::dynamixel::bus::Bus;
    let model = model();
    let sleep = model.pose("sleep").unwrap();
    let fake = FakeRx200::start_pty(model, &sleep, None).unwrap();
    let port = serial2::SerialPort::open(fake.path(), 1_000_000).unwrap();
    let mut bus = Bus::new(port, Duration::from_millis(50));
    let r = bus
        .bulk_read(&[
            (1, t::MODEL_NUMBER.0, 2),
            (7, t::OPERATING_MODE.0, 1),
            (5, t::PRESENT_VOLTAGE.0, 2),
        ])
        .unwrap();
    let r: Vec<_> = r.into_iter().map(|x| x.unwrap()).collect();
    assert_eq!(u16::from_le_bytes([r[0].data[0], r[0].data[1]]), 1020);
    assert_eq!(r[1].data, vec![16]);
    assert_eq!(u16::from_le_bytes([r[2].data[0], r[2].data[1]]), 120);
    fake.inject(FakeFault::Silent(7));
    let r = bus
        .bulk_read(&[(1, t::MODEL_NUMBER.0, 2), (7, t::OPERATING_MODE.0, 1)])
        .unwrap();
    assert!(r[0].is_some() && r[1].is_none());
    assert_eq!(bus.stats.timeouts, 1);
    // A read past the control table is refused by the servo, in words.
    let e = bus.read(1, 200, 4).unwrap_err().to_string();
    assert!(e.contains("ID 1") && e.contains("access error"), "{e}");
}

/// The U2D2 unplugged and plugged back: the port itself fails (the fake's pty goes away), the
/// driver says the bus stopped answering, reopens the device when it is back, and says so.
#[test]
fn an_unplugged_port_is_reopened() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("ttyUSB0");
    let model = model();
    let sleep = model.pose("sleep").unwrap();
    let fake = FakeRx200::start_pty(model.clone(), &sleep, Some(&link)).unwrap();
    let addr: Rx200Address = fake.url().parse().unwrap();
    let mut arm = Rx200Arm::connect(addr, model.clone()).unwrap();
    drop(fake);
    assert!(
        wait(3.0, || arm
            .state()
            .fault
            .is_some_and(|f| f.contains("stopped answering"))),
        "{:?}",
        arm.state().fault
    );
    // Plugged back in (a new device at the same path).
    let _fake = FakeRx200::start_pty(model, &sleep, Some(&link)).unwrap();
    assert!(
        wait(5.0, || arm
            .state()
            .fault
            .is_some_and(|f| f.contains("answer again"))),
        "{:?}",
        arm.state().fault
    );
    arm.acknowledge();
    assert!(
        wait(2.0, || arm.state().fault.is_none()),
        "{:?}",
        arm.state().fault
    );
}

#[test]
fn nonsense_at_connect_is_no_arm_and_a_jumping_reading_is_not_believed() {
    let model = model();
    let sleep = model.pose("sleep").unwrap();
    let fake = FakeRx200::start_pty(model.clone(), &sleep, None).unwrap();
    fake.inject(FakeFault::Nonsense(4));
    let addr: Rx200Address = fake.url().parse().unwrap();
    let err = match Rx200Arm::connect(addr, model) {
        Ok(_) => panic!("connected to an arm whose elbow reads nonsense"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains("no valid reading from") && err.contains("Elbow"),
        "{err}"
    );

    let (fake, mut arm) = pair();
    arm.move_joints(&[0.5, 0.0, 0.0, 0.0, 0.0], 0.5, 2.0)
        .unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let before = arm.state().joints;
    // The shoulder reads 1,400 ticks (2.15 rad) off in one reading. What a servo can turn
    // grows with the time since its last reading (twice an XM430's 4.8 rad/s): 500 ticks were
    // explained by an 80 ms stall of the bus loop on a loaded machine, and then it was the
    // shadow's disagreement that caught the jump; this one would take a 220 ms stall.
    fake.inject(FakeFault::ReadingJump(2, 1400));
    assert!(wait(1.0, || arm.state().fault.is_some()));
    let f = arm.state().fault.unwrap();
    assert!(f.contains("Shoulder") && f.contains("not believed"), "{f}");
    assert!(
        (arm.state().joints[1] - before[1]).abs() < 0.05,
        "the jump reached the state"
    );
}

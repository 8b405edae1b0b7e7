//! The Lite 6 driver against the fake controller over 127.0.0.1.

use crate::common;
use armlab::arm::lite6::{FakeLite6, FakeOptions, Fault, Lite6Address, Lite6Arm, ReportFault};
use armlab::arm::sim::SimArm;
use armlab::arm::{Arm, ArmMode, FreeDrive, GripperCommand, GripperDrive, VendorInfo};
use armlab::kin::load::load_robot;
use armlab::kin::urdf::UrdfChain;
use armlab::kin::{EndPoint, FkMethod, Pose, RobotModel};
use armlab::runtime::builder::ArmChoice;
use armlab::runtime::{Pace, Runtime, TaskStatus};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn model() -> Arc<RobotModel> {
    Arc::new(load_robot("lite6").unwrap())
}

fn fake(calibration: Option<UrdfChain>) -> FakeLite6 {
    common::fake_lite6(calibration)
}

fn fake_on(cmd: u16, report: u16) -> std::io::Result<FakeLite6> {
    FakeLite6::start(FakeOptions {
        host: "127.0.0.1".into(),
        cmd_port: cmd,
        report_port: report,
        rich_port: None,
        model: model(),
        calibration: None,
    })
}

fn connect(f: &FakeLite6) -> Lite6Arm {
    let addr: Lite6Address = f.url().parse().unwrap();
    Lite6Arm::connect(addr, model()).unwrap()
}

fn runtime(script: &Path, arm: Box<dyn Arm>) -> Runtime {
    runtime_with_watchdog(script, arm, Duration::from_millis(100))
}

fn runtime_with_watchdog(script: &Path, arm: Box<dyn Arm>, watchdog: Duration) -> Runtime {
    common::bare_station(script)
        .arm(ArmChoice::Given(arm))
        .pace(Pace::Real(1.0))
        .data_dir(script.parent().unwrap().join("data"))
        .watchdog(watchdog)
        .build()
        .unwrap()
}

/// A script file `name` with `text` in `dir`.
fn script_in(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// A joint move that takes several seconds at its speed.
const LONG_MOVE: &str = "arm.move_j({2.0, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.3})\n";

fn log_text(rt: &Runtime) -> String {
    rt.snapshot()
        .log
        .iter()
        .map(|l| format!("{}: {}\n", l.source, l.text))
        .collect()
}

const FIVE_WAYPOINTS: &str = r#"
local wps = { {0.3, 0.2, 0.6, 0, 0.4, 0}, {-0.3, 0.3, 0.7, 0.1, 0.5, 0.2}, {0, 0.1, 0.5, 0, 0.3, 0},
              {0.5, 0.4, 0.9, 0, 0.5, -0.3}, config.robot.poses.home }
for i, q in ipairs(wps) do
  assert(arm.move_j(q, {speed = 1.5, accel = 10}))
  local now = arm.joints()
  for j = 1, 6 do
    assert(math.abs(now[j] - q[j]) < 1e-5, string.format("waypoint %d joint %d: %g vs %g", i, j, now[j], q[j]))
  end
  log.info("reached waypoint " .. i)
end
assert(arm.close_gripper())
assert(arm.state().gripper == "closed")
data.save("closed_at", {t = time.now()})
assert(arm.open_gripper())
"#;

#[test]
fn address_parsing() {
    let a: Lite6Address = "lite6://127.0.0.1".parse().unwrap();
    assert_eq!((a.cmd.port(), a.report.port()), (502, 30003));
    let a: Lite6Address = "lite6://127.0.0.1:15002?report=15003".parse().unwrap();
    assert_eq!((a.cmd.port(), a.report.port()), (15002, 15003));
    assert!(
        "tcp://x"
            .parse::<Lite6Address>()
            .unwrap_err()
            .contains("lite6://")
    );
    assert!(
        "lite6://127.0.0.1?speed=3"
            .parse::<Lite6Address>()
            .unwrap_err()
            .contains("unknown option")
    );
}

#[test]
fn driver_moves_through_waypoints_and_drives_the_gripper() {
    let f = fake(None);
    let arm = connect(&f);
    assert!(arm.version().contains("v1.12.10"));
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(dir.path(), "wp.lua", FIVE_WAYPOINTS);
    let mut rt = runtime(&script, Box::new(arm));
    rt.start();
    // Watch the gripper lines while it runs: closed (DO0 off, DO1 on) at some point.
    let mut saw_closed = false;
    let status = rt.run_until_done(60.0, |_| saw_closed |= f.gripper_outputs() == (false, true));
    assert_eq!(status, TaskStatus::Finished, "{}", log_text(&rt));
    assert!(saw_closed, "the close reached the tool outputs");
    assert_eq!(f.gripper_outputs(), (true, false), "open: DO0 on, DO1 off");
    assert_eq!(f.moves(), 5);
    let home = model().pose("home").unwrap();
    for (a, b) in f.joints().iter().zip(home.iter()) {
        assert!((a - b).abs() < 1e-6);
    }
}

#[test]
fn the_same_task_runs_on_the_simulator_and_on_the_fake() {
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(dir.path(), "wp.lua", FIVE_WAYPOINTS);
    let m = model();
    let mut sim = runtime(
        &script,
        Box::new(SimArm::new(m.clone(), m.pose("home").unwrap())),
    );
    sim.start();
    assert_eq!(
        sim.run_until_done(60.0, |_| {}),
        TaskStatus::Finished,
        "{}",
        log_text(&sim)
    );
    let f = fake(None);
    let mut real = runtime(&script, Box::new(connect(&f)));
    real.start();
    assert_eq!(
        real.run_until_done(60.0, |_| {}),
        TaskStatus::Finished,
        "{}",
        log_text(&real)
    );
}

#[test]
fn estop_mid_move_stops_the_controller() {
    let f = fake(None);
    let mut arm = connect(&f);
    arm.move_joints(&[2.0, 0.3, 0.8, 0.0, 0.4, 0.0], 0.3, 5.0)
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert!(arm.state().moving);
    let before = f.joints();
    arm.stop();
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(f.state().0, 4, "state 4: stopped");
    let held = f.joints();
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(f.joints(), held, "no more motion");
    assert!(held[0] >= before[0] && held[0] < 2.0);
    let s = arm.state();
    assert!(!s.moving && s.mode == ArmMode::Stopped);
    // After a stop the next move re-enables first, as the lab does.
    arm.move_joints(&[0.1, 0.2, 0.5, 0.0, 0.3, 0.0], 1.0, 5.0)
        .unwrap();
    let t0 = Instant::now();
    while arm.state().moving {
        assert!(t0.elapsed() < Duration::from_secs(10));
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!((f.joints()[0] - 0.1).abs() < 1e-6);
}

#[test]
fn controller_errors_show_as_faults_and_stop_the_task() {
    let f = fake(None);
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(dir.path(), "long.lua", LONG_MOVE);
    let mut rt = runtime(&script, Box::new(connect(&f)));
    rt.start();
    for _ in 0..30 {
        rt.step();
    }
    f.inject(Fault::Error(22));
    let t0 = Instant::now();
    while rt.status().is_running() {
        assert!(t0.elapsed() < Duration::from_secs(2));
        rt.step();
    }
    match rt.status() {
        TaskStatus::Stopped(why) => assert!(why.contains("self-collision (error 22)"), "{why}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn killing_the_fake_stops_the_task_and_reconnect_works() {
    let f = fake(None);
    let (cmd, report) = (f.cmd_addr().port(), f.report_addr().port());
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(dir.path(), "long.lua", LONG_MOVE);
    let mut rt = runtime(&script, Box::new(connect(&f)));
    rt.start();
    for _ in 0..30 {
        rt.step();
    }
    assert!(rt.snapshot().moving);
    let killed = Instant::now();
    drop(f);
    while rt.status().is_running() {
        assert!(
            killed.elapsed() < Duration::from_secs(2),
            "the task did not stop"
        );
        rt.step();
    }
    let took = killed.elapsed();
    eprintln!("task stopped {took:?} after the controller went away");
    // A closed socket is seen at once; a silent one after 200 ms: 230 ms at most with one 10 ms
    // tick and the report thread's 20 ms read slice on a quiet machine (printed above). The
    // bound is the order of it, not the budget: a loaded machine schedules late.
    assert!(took < Duration::from_secs(1), "took {took:?}");
    match rt.status() {
        TaskStatus::Stopped(why) => assert!(why.contains("connection to the Lite 6 lost"), "{why}"),
        other => panic!("{other:?}"),
    }
    assert!(rt.snapshot().fault.unwrap().contains("reconnecting"));

    // The controller comes back on the same ports: the driver reconnects, nothing moves by
    // itself, and a restarted task works.
    let back = {
        let t0 = Instant::now();
        loop {
            match fake_on(cmd, report) {
                Ok(f) => break f,
                Err(_) if t0.elapsed() < Duration::from_secs(5) => {
                    std::thread::sleep(Duration::from_millis(50))
                }
                Err(e) => panic!("cannot rebind the fake: {e}"),
            }
        }
    };
    let t0 = Instant::now();
    while !rt.snapshot().fault.is_some_and(|f| f.contains("is back")) {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "no reconnect: {:?}",
            rt.snapshot().fault
        );
        rt.step();
    }
    assert_eq!(back.moves(), 0, "motion did not resume by itself");
    std::fs::write(
        &script,
        "assert(arm.move_j({0.2, 0.2, 0.6, 0, 0.4, 0}, {speed = 1.0}))\n",
    )
    .unwrap();
    rt.reload();
    rt.start();
    assert_eq!(
        rt.run_until_done(30.0, |_| {}),
        TaskStatus::Finished,
        "{}",
        log_text(&rt)
    );
    assert_eq!(back.moves(), 1);
}

fn sweep(arm: &mut Lite6Arm, ours: impl Fn(&[f64]) -> Pose, n: usize) -> (f64, f64) {
    let m = model();
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let (mut worst_p, mut worst_r) = (0.0f64, 0.0f64);
    for _ in 0..n {
        // Joints as the wire carries them (f32), so both sides compute the same configuration.
        let q: Vec<f64> = m
            .limits()
            .iter()
            .map(|l| rng.random_range(l.min..=l.max) as f32 as f64)
            .collect();
        let v = arm.vendor_fk(&q).expect("the fake answers FK");
        let o = ours(&q);
        let (a, b) = (v.to_frame(), o.to_frame());
        worst_p = worst_p.max((a.p - b.p).norm());
        worst_r = worst_r.max(armlab::kin::pose::rotation_angle_between(&a.r, &b.r));
    }
    (worst_p, worst_r)
}

#[test]
fn vendor_sweep_nominal_and_calibrated() {
    let m = model();
    // Nominal controller: our DH agrees with its FK to well under a micrometre.
    let f = fake(None);
    let mut arm = connect(&f);
    let (p, r) = sweep(
        &mut arm,
        |q| m.fk(FkMethod::Dh, q, EndPoint::Flange).unwrap().pose(),
        300,
    );
    assert!(p < 1e-3, "nominal: {p} mm");
    assert!(r < 1e-5, "nominal: {r} rad");
    drop(arm);
    drop(f);

    // A calibrated controller (origins moved by up to 2 mm / 2 mrad, as a real arm's are).
    let nominal = m.urdf().unwrap().clone();
    let calibrated = armlab::cli::fake::perturbed(&nominal, 2.0, 4);
    let f = fake(Some(calibrated));
    let mut arm = connect(&f);
    let (p, _) = sweep(
        &mut arm,
        |q| m.fk(FkMethod::Dh, q, EndPoint::Flange).unwrap().pose(),
        300,
    );
    assert!(
        p > 0.5 && p < 20.0,
        "nominal DH against a calibrated arm: {p} mm"
    );
    // Register 8 gives the arm's own chain: then we agree to under a micrometre again.
    let chain = arm.calibration().unwrap();
    let (p, r) = sweep(&mut arm, |q| chain.fk(q).unwrap().pose(), 300);
    assert!(p < 1e-3, "register-8 chain: {p} mm");
    assert!(r < 1e-5, "register-8 chain: {r} rad");
    // And the DH list is the nominal modified table.
    let dh = arm.dh_list().unwrap();
    assert_eq!(dh.len(), 28);
    assert!((dh[1] - 243.3).abs() < 1e-4 && dh[24..].iter().all(|v| *v == 0.0));
}

#[test]
fn gripper_and_teach_reach_the_controller() {
    let f = fake(None);
    let mut arm = connect(&f);
    arm.grip(GripperCommand::Close).unwrap();
    assert_eq!(f.gripper_outputs(), (false, true));
    arm.grip(GripperCommand::Stop).unwrap();
    assert_eq!(f.gripper_outputs(), (false, false));
    arm.set_teach(true).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(arm.state().mode, ArmMode::Teach);
    assert!(
        arm.move_joints(&[0.0; 6], 1.0, 1.0).is_err(),
        "a teach-mode arm refuses moves"
    );
    arm.set_teach(false).unwrap();
    arm.set_collision(5, true).unwrap();
}

#[test]
fn vendor_fk_check_script_on_a_calibrated_fake_and_in_sim() {
    let script = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/checks/vendor_fk.lua"
    ));
    let dir = tempfile::tempdir().unwrap();
    let nominal = model().urdf().unwrap().clone();
    let f = fake(Some(armlab::cli::fake::perturbed(&nominal, 2.0, 7)));
    let station = |arm: Box<dyn Arm>| {
        common::bare_station(script)
            .arm(ArmChoice::Given(arm))
            .pace(Pace::Real(1.0))
            .data_dir(dir.path())
            .arg("n", "200")
            .build()
            .unwrap()
    };
    let mut rt = station(Box::new(connect(&f)));
    rt.start();
    assert_eq!(
        rt.run_until_done(60.0, |_| {}),
        TaskStatus::Finished,
        "{}",
        log_text(&rt)
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("vendor_fk_summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["samples"], 200);
    let max = |m: &str| summary[m]["position_mm"]["max"].as_f64().unwrap();
    assert!(
        max("dh") > 0.5,
        "nominal DH vs a calibrated arm: {}",
        max("dh")
    );
    assert!(
        max("calibration") < 1e-3,
        "register-8 chain: {}",
        max("calibration")
    );
    assert!(
        summary["calibration"]["hints"][0]
            .as_str()
            .unwrap()
            .contains("micrometre")
    );
    let csv = std::fs::read_to_string(dir.path().join("vendor_fk.csv")).unwrap();
    assert_eq!(csv.lines().count(), 201);
    assert!(csv.starts_with("q1,q2,q3,q4,q5,q6,vendor_x"));
    // In the simulator it says there is no vendor solver, and does not fail.
    let m = model();
    let mut rt = station(Box::new(SimArm::new(m.clone(), m.pose("home").unwrap())));
    rt.start();
    assert_eq!(rt.run_until_done(10.0, |_| {}), TaskStatus::Finished);
    assert!(log_text(&rt).contains("no vendor solver"));
}

#[test]
fn a_silent_report_stream_is_a_lost_connection_after_200_ms() {
    let f = fake(None);
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(dir.path(), "long.lua", LONG_MOVE);
    let mut rt = runtime(&script, Box::new(connect(&f)));
    rt.start();
    for _ in 0..20 {
        rt.step();
    }
    let t0 = Instant::now();
    f.inject(Fault::SilenceReports(true));
    while rt.status().is_running() {
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "the task did not stop"
        );
        rt.step();
    }
    let took = t0.elapsed();
    eprintln!("silent stream: task stopped after {took:?}");
    // The rule is 200 ms of silence (the last report may have been up to 10 ms old when the
    // silence began): not before, and of that order after (printed above; under 260 ms on a
    // quiet machine; the upper bound leaves a loaded one room to schedule late).
    assert!(
        took >= Duration::from_millis(180) && took < Duration::from_secs(1),
        "took {took:?}"
    );
    assert!(
        matches!(rt.status(), TaskStatus::Stopped(why) if why.contains("no valid report")),
        "{:?}",
        rt.status()
    );
    f.inject(Fault::SilenceReports(false));
}

/// Waits until the fake controller reads state 4 (stopped); the time it took, if within `limit`.
fn until_stopped(f: &FakeLite6, limit: Duration) -> Option<Duration> {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if f.state().0 == 4 {
            return Some(t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

/// A fresh fake and a runtime whose task (`script`) has had 300 ms to set it moving.
fn moving(script: &Path) -> (FakeLite6, Runtime) {
    let f = fake(None);
    let mut rt = runtime(script, Box::new(connect(&f)));
    rt.start();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(300) {
        rt.step();
    }
    assert_eq!(f.state().0, 1, "the fake is moving");
    (f, rt)
}

#[test]
fn a_stop_reaches_the_arm_however_the_report_stream_breaks() {
    let faults = [
        ReportFault::Garbage,
        ReportFault::HugeLength,
        ReportFault::HalfThenSilence,
        ReportFault::StateFF,
        ReportFault::Short,
        ReportFault::Trickle,
        ReportFault::NanJoints,
    ];
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(dir.path(), "long.lua", LONG_MOVE);
    for fault in faults {
        let (f, mut rt) = moving(&script);
        f.inject(Fault::Reports(Some(fault)));
        let t1 = Instant::now();
        while rt.status().is_running() {
            assert!(
                t1.elapsed() < Duration::from_secs(2),
                "{fault:?}: the task did not stop"
            );
            rt.step();
        }
        let detected = t1.elapsed();
        let stopped = until_stopped(&f, Duration::from_secs(3))
            .unwrap_or_else(|| panic!("{fault:?}: the controller never got the stop"));
        let q = f.joints();
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(f.joints(), q, "{fault:?}: the arm stays put");
        // The dashboard's Arm panel shows the fault with what became of the stop.
        let mut said = String::new();
        for _ in 0..100 {
            said = rt.snapshot().fault.unwrap_or_default();
            if said.contains("STOP confirmed") {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(said.contains("STOP confirmed"), "{fault:?}: {said}");
        eprintln!(
            "{fault:?}: fault after {:.0} ms, controller stopped {:.0} ms later",
            detected.as_secs_f64() * 1e3,
            stopped.as_secs_f64() * 1e3
        );
        // The order of it (printed above), not a budget: a loaded machine schedules late.
        assert!(detected < Duration::from_secs(2), "{fault:?}: {detected:?}");
    }
}

#[test]
fn the_estop_line_stops_the_fake_while_a_move_reply_never_comes() {
    let f = fake(None);
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(
        dir.path(),
        "stuck.lua",
        "time.sleep(0.1)\narm.move_j({2.0, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.3})\n",
    );
    let mut rt = runtime(&script, Box::new(connect(&f)));
    f.inject(Fault::SwallowMoveReplies(true));
    let line = rt.estop_line();
    rt.start();
    // The script's move waits for a reply that never comes, inside the API call; the runtime
    // is stuck behind it. The line must not be.
    let t0 = Instant::now();
    let after = std::thread::scope(|scope| {
        let watcher = scope.spawn(|| {
            std::thread::sleep(Duration::from_millis(600));
            line.trip("e-stop key");
            until_stopped(&f, Duration::from_secs(3))
        });
        while t0.elapsed() < Duration::from_millis(1200) {
            rt.step();
        }
        watcher.join().unwrap()
    });
    let after = after.expect("the controller stopped");
    eprintln!(
        "stuck move reply: controller stopped {:.1} ms after the e-stop",
        after.as_secs_f64() * 1e3
    );
    // Printed above (milliseconds on a quiet machine); the bound says the e-stop went through
    // the stuck reply, with room for a loaded machine.
    assert!(after < Duration::from_secs(2), "{after:?}");
    f.inject(Fault::SwallowMoveReplies(false));
    while rt.status().is_running() {
        rt.step();
        assert!(t0.elapsed() < Duration::from_secs(8), "the task ended");
    }
}

#[test]
fn the_estop_stops_the_fake_while_the_script_spins_in_pcall() {
    let f = fake(None);
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(
        dir.path(),
        "spin.lua",
        "arm._move_j({2.0, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.3})\n\
         while true do pcall(function() while true do end end) end\n",
    );
    let mut rt = runtime_with_watchdog(&script, Box::new(connect(&f)), Duration::from_secs(3600));
    rt.start();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(500) {
        rt.step();
    }
    assert_eq!(f.state().0, 1, "moving");
    rt.estop_line().trip("e-stop key");
    let took = until_stopped(&f, Duration::from_secs(2)).expect("the controller stopped");
    rt.step();
    assert_eq!(rt.status(), &TaskStatus::Stopped("e-stop key".into()));
    eprintln!(
        "spinning script: controller stopped {:.1} ms after the e-stop",
        took.as_secs_f64() * 1e3
    );
    // Printed above; the bound says the spinning script did not hold the e-stop up, with room
    // for a loaded machine.
    assert!(took < Duration::from_secs(1), "{took:?}");
}

#[test]
fn a_controller_that_lies_is_not_believed() {
    let dir = tempfile::tempdir().unwrap();
    let script = script_in(dir.path(), "long.lua", LONG_MOVE);
    for (fault, words, within) in [
        (
            ReportFault::ShoulderJump,
            "Shoulder (joint 2) jumped 0.800 rad",
            700,
        ),
        (ReportFault::FrozenJoints, "while no joint moved", 1700),
    ] {
        let (f, mut rt) = moving(&script);
        let before = rt.snapshot().joints[1].q;
        f.inject(Fault::Reports(Some(fault)));
        let t1 = Instant::now();
        let mut worst_shoulder: f64 = 0.0;
        while rt.status().is_running() {
            assert!(
                t1.elapsed() < Duration::from_secs(3),
                "{fault:?}: the task did not stop"
            );
            rt.step();
            worst_shoulder = worst_shoulder.max((rt.snapshot().joints[1].q - before).abs());
        }
        let detected = t1.elapsed();
        assert!(
            detected < Duration::from_millis(within),
            "{fault:?}: {detected:?}"
        );
        match rt.status() {
            TaskStatus::Stopped(why) => assert!(why.contains(words), "{fault:?}: {why}"),
            other => panic!("{fault:?}: {other:?}"),
        }
        // The lie never reached the station's state.
        assert!(worst_shoulder < 0.1, "{fault:?}: {worst_shoulder}");
        assert!(
            until_stopped(&f, Duration::from_secs(2)).is_some(),
            "{fault:?}: the controller never got the stop"
        );
        eprintln!(
            "{fault:?}: fault after {:.0} ms",
            detected.as_secs_f64() * 1e3
        );
    }
}

/// A connected arm with no `--camera` has none, and the station says so as it starts, not when
/// the task first looks.
#[test]
fn a_connected_arm_without_a_camera_is_said_at_start() {
    let fake = fake(None);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("task.lua"), "log.info('the task ran')\n").unwrap();
    let out = common::bin::armlab()
        .args(["run", "task.lua", "--headless", "--arm", &fake.url()])
        .current_dir(dir.path())
        .output();
    let text = out.text();
    assert_eq!(out.status.code(), Some(0), "{text}");
    let said = text.find("this station has no camera").expect(&text);
    let ran = text.find("task started").expect(&text);
    assert!(said < ran, "{text}");
}

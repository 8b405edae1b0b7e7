//! The simulated RX200 station: its gravity sag is the size seed 002 measured, its workcell is
//! the RX200 lab's, and the lab's stock scripts run on it.

use armlab::kin::load::load_robot;
use armlab::kin::{EndPoint, FkMethod};

/// Seed 002: up to ~45 mm of end-point error, growing with reach. The simulated RX200 drops
/// tens of mm at full stretch and a few mm close in.
#[test]
fn the_rx200_sags_tens_of_mm_at_full_stretch() {
    let m = load_robot("rx200").unwrap();
    let sag = m.sag().unwrap();
    let mut rows = Vec::new();
    for r in [150.0, 250.0, 350.0, 395.0] {
        let target = armlab::kin::Pose::from_array([r, 0.0, 19.0, std::f64::consts::PI, 0.0, 0.0])
            .to_frame();
        let q = m
            .ik(&target, EndPoint::Tool, &m.pose("home").unwrap())
            .unwrap()
            .best()
            .copied()
            .unwrap();
        let e = sag.tool_error_mm(&m, q.as_slice(), 0.05);
        rows.push((r, e));
    }
    // Horizontal, fully stretched (the zero pose): the worst case.
    let stretched = sag.tool_error_mm(&m, &[0.0; 5], 0.0);
    let tip = m.fk(FkMethod::Dh, &[0.0; 5], EndPoint::Tool).unwrap();
    eprintln!(
        "RX200 sag: {rows:?}; stretched at x {:.0} mm: {stretched:.1} mm",
        tip.p.x
    );
    // Seed 002, TABLE II: 29.2 mm at [0, 0, 0] (9.6 % of z).
    assert!((25.0..=40.0).contains(&stretched), "{stretched}");
    assert!(rows[0].1 < rows[3].1, "{rows:?}");
    assert!(rows[3].1 > 20.0, "{rows:?}");
    assert!(rows[0].1 < 15.0, "{rows:?}");
}

use crate::common;

use std::path::Path;

const TEACH: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scripts/tasks/teach_repeat.lua"
);

fn run_rx200(dir: &Path, script: &str, args: &[&str]) -> (i32, String) {
    let mut cmd = common::bin::armlab();
    cmd.args([
        "run",
        script,
        "--robot",
        "rx200",
        "--headless",
        "--speed",
        "max",
        "--data",
    ])
    .arg(dir)
    .current_dir(dir);
    for a in args {
        cmd.args(["--arg", a]);
    }
    let out = cmd.output();
    (out.status.code().unwrap_or(-1), out.text())
}

/// Seed 001/002's teach and repeat on the RX200: taught by hand with the torque off (in the
/// simulator, the hand's positions from a file), saved, replayed five cycles in a new process.
#[test]
fn rx200_teach_by_hand_and_repeat_five_cycles() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path();
    std::fs::write(
        data.join("hand.json"),
        include_str!("../fixtures/hand_rx200.json"),
    )
    .unwrap();
    let (code, out) = run_rx200(data, TEACH, &["mode=record", "name=demo", "hand=hand"]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("saved 3 waypoints as demo"), "{out}");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("demo.json")).unwrap()).unwrap();
    assert_eq!(saved["robot"], "rx200");
    assert_eq!(saved["waypoints"][0]["q"].as_array().unwrap().len(), 5);
    let (code, out) = run_rx200(
        data,
        TEACH,
        &["mode=replay", "name=demo", "cycles=5", "pause=0.2"],
    );
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("cycle 5 of 5 done"), "{out}");
    assert!(!out.contains("collision"), "{out}");
}

/// The stock waypoint follower is robot-generic: its built-in routine on the RX200's five
/// joints, and a file of six-joint waypoints refused before anything moves, naming the joints.
#[test]
fn rx200_follows_the_stock_waypoints_and_refuses_six_joint_ones() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/tasks/waypoints.lua");
    let (code, out) = run_rx200(data, script, &[]);
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("waypoint 8: tool at") && out.contains("cycle 1 of 1 done"),
        "{out}"
    );
    std::fs::write(data.join("six.json"), "[[0, 0, 0, 0, 0, 0]]").unwrap();
    let (code, out) = run_rx200(data, script, &["file=six"]);
    assert_eq!(code, 1, "{out}");
    assert!(
        out.contains("waypoint 1 has 6 joints; the rx200 has 5 (Waist, Shoulder, Elbow"),
        "{out}"
    );
}

/// The stock checkpoints through the binary on the simulated RX200, from a folder other than
/// the repo: cp1 and cp3 pass whole; cp2's vendor sweep is not applicable (no vendor solver),
/// its DH-vs-PoX and camera parts pass, the 12-pose study among them with the sag aimed out.
#[test]
fn rx200_checkpoints_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let sag = common::fitted_sag_for("rx200");
    let out = common::bin::armlab()
        .args(["check", "all", "--robot", "rx200", "--data"])
        .arg(dir.path())
        .arg("--sag")
        .arg(sag)
        .current_dir(dir.path())
        .output();
    let text = out.text();
    assert!(out.status.success(), "{text}");
    assert!(!text.contains("FAIL"), "{text}");
    assert!(text.contains("zero pose (408.575, 0, 304.57)"), "{text}");
    assert!(
        text.contains("12-pose 3-D accuracy study: 12 of 12"),
        "{text}"
    );
    assert!(text.contains("pick and place: 4 of 4"), "{text}");
    assert!(
        text.contains("waypoint follower") && text.contains("worst of 10"),
        "{text}"
    );
}

/// The number after `key` at the start of a line of `out`.
fn number(out: &str, key: &str) -> Option<i64> {
    out.lines()
        .find_map(|l| l.strip_prefix(key))
        .and_then(|t| t.split_whitespace().next())
        .and_then(|n| n.parse().ok())
}

/// Every competition event at every level on the simulated RX200, scored by the same rules:
/// each run finishes, without a collision, and scores what the 5-joint arm achieves; Line 'em up
/// takes full marks;
/// Stack 'em high builds its stacks as high as the arm reaches and says why it stops short.
/// One seed by default, three with ARMLAB_FULL=1. The scores are printed (the book's RX200 chapter). A
/// test per event, so that the events run beside the other tests.
fn rx200_event_at_every_level(name: &str) {
    let seeds: Vec<u64> = if common::full() {
        vec![1, 2, 3]
    } else {
        vec![1]
    };
    let sag = common::fitted_sag_for("rx200");
    let mut table = Vec::new();
    for level in 1..=3 {
        for &seed in &seeds {
            let dir = tempfile::tempdir().unwrap();
            let out = common::bin::armlab()
                .args([
                    "event",
                    name,
                    "--robot",
                    "rx200",
                    "--level",
                    &level.to_string(),
                ])
                .args(["--seed", &seed.to_string(), "--data"])
                .arg(dir.path())
                .arg("--sag")
                .arg(sag)
                .current_dir(dir.path())
                .output();
            let text = String::from_utf8_lossy(&out.stdout).into_owned();
            let what = format!("{name} level {level} seed {seed}");
            assert!(
                out.status.success(),
                "{what}: {text}{}",
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(!text.contains("the run failed"), "{what}: {text}");
            assert!(!text.contains("collision"), "{what}: no collision\n{text}");
            let score = number(&text, "score ").expect("a score");
            let full = number(&text, "full marks ");
            assert!(score > 0, "{what}: {text}");
            if name == "line_em_up" {
                assert_eq!(Some(score), full, "{what}: full marks\n{text}");
            }
            if name == "stack_em_high" {
                assert!(
                    text.contains("stops at"),
                    "{what}: says why the stacks stop short\n{text}"
                );
            }
            table.push(format!(
                "{what}: {score} of {}",
                full.map(|f| f.to_string()).unwrap_or("-".into())
            ));
        }
    }
    eprintln!("RX200 {name}:\n{}", table.join("\n"));
}

#[test]
fn rx200_sort_n_stack_at_every_level() {
    rx200_event_at_every_level("sort_n_stack");
}

#[test]
fn rx200_pick_n_stack_at_every_level() {
    rx200_event_at_every_level("pick_n_stack");
}

#[test]
fn rx200_line_em_up_at_every_level() {
    rx200_event_at_every_level("line_em_up");
}

#[test]
fn rx200_stack_em_high_at_every_level() {
    rx200_event_at_every_level("stack_em_high");
}

#[test]
fn rx200_to_the_sky_at_every_level() {
    rx200_event_at_every_level("to_the_sky");
}

/// Teaching the simulated RX200 from the dashboard: ←→ move the selected joint (the
/// simulator's stand-in for a hand on the torque-off arm), ↓ selects the next, w records, g
/// toggles the gripper state, s saves; the file is the RX200's, in its station's data folder.
#[test]
fn rx200_teach_through_the_dashboard_keys() {
    use std::time::Duration;
    if !common::Tmux::available() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let station = dir.path().join("station");
    let out = common::bin::armlab().arg("init").arg(&station).output();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let record = format!(
        "cd {} && {} run scripts/tasks/teach_repeat.lua --robot rx200 --arg mode=record --arg name=keys",
        station.display(),
        env!("CARGO_BIN_EXE_armlab"),
    );
    let term = common::Tmux::start(dir.path(), "rxteach", &record, 80, 24);
    term.wait_for("teach mode: move the arm", 20);
    let keys = |ks: &[&str]| {
        for k in ks {
            term.send(k);
            std::thread::sleep(Duration::from_millis(60));
        }
    };
    keys(&["Right", "Right", "Right"]);
    term.send("w");
    term.wait_for("recorded waypoint 1", 10);
    keys(&["Down", "Left", "Left"]);
    term.send("g");
    std::thread::sleep(Duration::from_millis(300));
    term.send("w");
    term.wait_for("recorded waypoint 2", 10);
    term.send("s");
    term.wait_for("saved 2 waypoints as keys", 10);
    term.send("q");
    let t0 = std::time::Instant::now();
    while term.alive() {
        if t0.elapsed() > Duration::from_secs(2) {
            term.send("y");
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "q did not quit");
        std::thread::sleep(Duration::from_millis(50));
    }
    let file = station.join("data/rx200/keys.json");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(saved["robot"], "rx200");
    let wps = saved["waypoints"].as_array().unwrap();
    let q = |i: usize| -> Vec<f64> { serde_json::from_value(wps[i]["q"].clone()).unwrap() };
    assert_eq!(q(0).len(), 5);
    assert!(q(0)[0].abs() > 0.05, "the waist moved: {saved}");
    assert!(
        (q(1)[1] - q(0)[1]).abs() > 0.03,
        "the shoulder moved: {saved}"
    );
    assert_eq!(wps[1]["gripper"], "closed");
}

//! Teach and repeat end to end through `armlab run`: record in one process, replay in another,
//! and the waypoint file survives a process killed in the middle of saving.

use crate::common;

use std::path::Path;
use std::process::Stdio;
use std::time::Duration;

const TEACH: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scripts/tasks/teach_repeat.lua"
);

fn run(data: &Path, script: &str, args: &[&str]) -> (i32, String, String) {
    if !data.join("sag.json").is_file() {
        common::calibrated(data);
    }
    let mut cmd = common::bin::armlab();
    cmd.args(["run", script, "--headless", "--speed", "max", "--data"])
        .arg(data);
    for a in args {
        cmd.args(["--arg", a]);
    }
    let out = cmd.output();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn record_save_restart_load_replay_five_cycles() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path();
    // What a hand does in teach mode (tests/fixtures/hand.json): three positions, gripper
    // states with them.
    std::fs::write(
        data.join("hand.json"),
        include_str!("../fixtures/hand.json"),
    )
    .unwrap();
    let (code, out, err) = run(data, TEACH, &["mode=record", "name=demo", "hand=hand"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("saved 3 waypoints as demo"), "{out}");
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("demo.json")).unwrap()).unwrap();
    let wps = saved["waypoints"].as_array().unwrap();
    assert_eq!(wps.len(), 3);
    assert_eq!(wps[1]["gripper"], "closed");
    assert_eq!(saved["robot"], "lite6");

    // A new process loads and replays.
    let (code, out, err) = run(
        data,
        TEACH,
        &["mode=replay", "name=demo", "cycles=5", "pause=0.2"],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(out.matches(" of 5 done").count(), 5, "{out}");
    assert!(out.contains("cycle 5 of 5 done"), "{out}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("demo_replay.json")).unwrap())
            .unwrap();
    assert_eq!(report["cycles"], 5);
    // Each cycle ends on the last waypoint, with its gripper state.
    let last: Vec<f64> = serde_json::from_value(wps[2]["q"].clone()).unwrap();
    let fin: Vec<f64> = serde_json::from_value(report["final"].clone()).unwrap();
    for (a, b) in last.iter().zip(&fin) {
        assert!((a - b).abs() < 1e-12);
    }
    assert_eq!(report["gripper"], "open");
}

#[test]
fn replay_of_a_missing_file_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = run(dir.path(), TEACH, &["mode=replay", "name=nothing"]);
    assert_eq!(code, 1);
    assert!(err.contains("nothing.json"), "{err}");
}

#[test]
fn waypoint_file_survives_a_crash_mid_save() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir_all(&data).unwrap();
    // Saves a large waypoint file over and over, alternating two contents.
    let script = dir.path().join("saver.lua");
    std::fs::write(
        &script,
        r#"
        local big = {}
        for i = 1, 20000 do big[i] = {q = {i, 0.1, 0.2, 0.3, 0.4, 0.5}, gripper = "open"} end
        local k = 0
        while true do
          k = k + 1
          data.save("wp", {version = k % 2, waypoints = big})
          time.sleep(0)
        end
        "#,
    )
    .unwrap();
    let path = data.join("wp.json");
    common::calibrated(&data);
    let mut checked = 0;
    for round in 0..6 {
        let mut child = common::bin::armlab()
            .args([
                "run",
                script.to_str().unwrap(),
                "--headless",
                "--speed",
                "max",
                "--watchdog-ms",
                "5000",
                "--data",
            ])
            .arg(&data)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn();
        // Killed while it is saving: once this process has written the file at least once (its
        // time changes; a debug build takes a few hundred ms a save), then a little later each
        // round, so the kill falls at different points of a write.
        let before = std::fs::metadata(&path).and_then(|m| m.modified()).ok();
        let start = std::time::Instant::now();
        while std::fs::metadata(&path).and_then(|m| m.modified()).ok() == before
            && start.elapsed() < Duration::from_secs(20)
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(20 + 45 * round));
        child.signal(libc::SIGKILL); // no chance to finish the write
        let _ = child.wait();
        if path.exists() {
            let text = std::fs::read_to_string(&path).unwrap();
            let v: serde_json::Value = serde_json::from_str(&text)
                .unwrap_or_else(|e| panic!("round {round}: torn file ({e}), {} bytes", text.len()));
            assert_eq!(v["waypoints"].as_array().unwrap().len(), 20000);
            checked += 1;
        }
    }
    assert!(
        checked >= 4,
        "the saver wrote too rarely to test anything ({checked})"
    );
}

/// Checkpoint 1's teach and repeat through the dashboard's keys alone, in a real terminal
/// (tmux, 80×24), with the built binary in a station folder made by `armlab init`: the task turns on
/// teach mode; the arrow keys move the arm; `w` records three waypoints with `g` setting the
/// gripper to closed at the second; `s` saves. A second run replays them 3 cycles on the
/// dashboard, and the gripper after each waypoint of each cycle is the recorded one.
#[test]
fn teach_and_repeat_through_the_dashboard_keys() {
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
    // A calibrated station (else the volume calibration comes first, on this dashboard).
    std::fs::copy(common::fitted_sag(), station.join("data/sag.json")).unwrap();
    let quit = |term: &common::Tmux| {
        term.send("q");
        let t0 = std::time::Instant::now();
        while term.alive() {
            if t0.elapsed() > Duration::from_secs(2) {
                term.send("y");
            }
            assert!(t0.elapsed() < Duration::from_secs(10), "q did not quit");
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    let record = format!(
        "cd {} && {} run scripts/tasks/teach_repeat.lua --arg mode=record --arg name=keys",
        station.display(),
        env!("CARGO_BIN_EXE_armlab"),
    );
    let term = common::Tmux::start(dir.path(), "teach", &record, 80, 24);
    term.wait_for("teach mode: move the arm", 20);
    // Jog joint 1 (the base) and joint 2 between waypoints: ← → move, ↓ selects the next joint.
    let jog = |keys: &[&str]| {
        for k in keys {
            term.send(k);
            std::thread::sleep(Duration::from_millis(60));
        }
    };
    jog(&["Right", "Right", "Right"]);
    term.send("w");
    term.wait_for("recorded waypoint 1", 10);
    jog(&["Down", "Right", "Right", "Up", "Left"]);
    term.send("g");
    // At 80×24 the script's values are in the script view (tab), whole.
    term.send("Tab");
    term.wait_for("gripper to record: closed", 10);
    term.send("Tab");
    term.send("Tab");
    term.wait_for("Log (tab", 10);
    term.send("w");
    term.wait_for("recorded waypoint 2", 10);
    jog(&["Left", "Left", "Left", "Left"]);
    term.send("g");
    std::thread::sleep(Duration::from_millis(300));
    term.send("w");
    let screen = term.wait_for("recorded waypoint 3", 10);
    // At 80×24 the help line says how to move the arm and every key of the recording.
    assert!(
        screen.contains("↑↓ joint ←→ move g gripper w waypoint x replay s save"),
        "{screen}"
    );
    // What was taught replays with one key, and teaching goes on after it.
    term.send("x");
    term.wait_for("replaying the 3 waypoints", 10);
    term.wait_for("teach mode again", 60);
    term.send("s");
    term.wait_for("saved 3 waypoints as keys", 10);
    quit(&term);

    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(station.join("data/keys.json")).unwrap())
            .unwrap();
    let wps = saved["waypoints"].as_array().unwrap();
    let grippers: Vec<&str> = wps.iter().map(|w| w["gripper"].as_str().unwrap()).collect();
    assert_eq!(grippers, ["open", "closed", "open"], "{saved}");
    let q = |i: usize| -> Vec<f64> { serde_json::from_value(wps[i]["q"].clone()).unwrap() };
    assert!(
        (q(0)[0] - q(2)[0]).abs() > 0.05 && (q(0)[1] - q(1)[1]).abs() > 0.03,
        "the jogs moved the arm between waypoints: {saved}"
    );

    let replay = format!(
        "cd {} && {} run scripts/tasks/teach_repeat.lua --speed max --arg mode=replay --arg name=keys --arg cycles=3",
        station.display(),
        env!("CARGO_BIN_EXE_armlab"),
    );
    let term = common::Tmux::start(dir.path(), "repeat", &replay, 80, 24);
    term.wait_for("replayed keys 3 times", 60);
    quit(&term);
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(station.join("data/keys_replay.json")).unwrap(),
    )
    .unwrap();
    let trace = report["trace"].as_array().expect("the replay's trace");
    assert_eq!(trace.len(), 9, "3 cycles × 3 waypoints: {report}");
    for (k, t) in trace.iter().enumerate() {
        assert_eq!(t["cycle"], (k / 3 + 1) as u64, "{report}");
        assert_eq!(t["waypoint"], (k % 3 + 1) as u64, "{report}");
        assert_eq!(
            t["gripper"],
            grippers[k % 3],
            "cycle {} waypoint {}: {report}",
            k / 3 + 1,
            k % 3 + 1
        );
        let at: Vec<f64> = serde_json::from_value(t["q"].clone()).unwrap();
        for (a, b) in at.iter().zip(q(k % 3)) {
            assert!(
                (a - b).abs() < 1e-6,
                "waypoint {} reached: {report}",
                k % 3 + 1
            );
        }
    }
}

//! Teach and repeat end to end through `armlab run`: record in one process, replay in another,
//! and the waypoint file survives a process killed in the middle of saving.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

const TEACH: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scripts/tasks/teach_repeat.lua"
);

fn run(data: &Path, script: &str, args: &[&str]) -> (i32, String, String) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_armlab"));
    cmd.args(["run", script, "--headless", "--speed", "max", "--data"])
        .arg(data);
    for a in args {
        cmd.args(["--arg", a]);
    }
    let out = cmd.output().unwrap();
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
    std::fs::write(data.join("hand.json"), include_str!("fixtures/hand.json")).unwrap();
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
    let mut checked = 0;
    for round in 0..6 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_armlab"))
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
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(300 + 70 * round));
        child.kill().unwrap(); // SIGKILL: no chance to finish the write
        child.wait().unwrap();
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

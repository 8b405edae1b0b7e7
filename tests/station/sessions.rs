//! Sessions through the built binary, from a folder that is not the repo: a recorded
//! teach-and-repeat replays to the very joint trace the run made, its figures are drawn (and
//! read back), a controller error on the fake Lite 6 shows on replay when it happened, a
//! session cut by `kill -9` reads up to its last second, and reports carry provenance that
//! `check --compare` reads.

use crate::common;

use armlab::session::reader::Session;
use armlab::session::timeline::Timeline;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

fn armlab(cwd: &Path) -> common::bin::Armlab {
    let mut c = common::bin::armlab();
    c.current_dir(cwd);
    c
}

fn output(mut c: common::bin::Armlab) -> (i32, String, String) {
    let out = c.output();
    (out.code(), out.out(), out.err())
}

/// The binary in `cwd` with `args`: exit code, stdout, stderr.
fn run_in(cwd: &Path, args: &[&str]) -> (i32, String, String) {
    let mut c = armlab(cwd);
    c.args(args);
    output(c)
}

/// A station folder of the stock files (`armlab init`), as a student makes one.
fn station() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run_in(dir.path(), &["init", "."]);
    assert_eq!(code, 0, "{out}{err}");
    common::calibrated(&dir.path().join("data"));
    dir
}

/// `armlab export session --mcap` in `dir`, read back with the `mcap` crate: the channels and
/// their schemas, a message per recorded state, time order, and the tool frame of every state
/// equal to our FK of its joints (to 1e-6 mm).
fn mcap_reads_back(dir: &Path, session: &Session) {
    use foxglove::Decode as _;
    let (code, out, err) = run_in(dir, &["export", "session", "--mcap", "run.mcap"]);
    assert_eq!(code, 0, "{out}{err}");
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let model = session.robot().unwrap();
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    let mut last = std::collections::BTreeMap::<String, u64>::new();
    let mut tools = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let topic = m.channel.topic.clone();
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        let want = match topic.as_str() {
            "/joints" => "foxglove.JointStates",
            "/tf" => "foxglove.FrameTransforms",
            "/arm/scene" | "/vision/blocks" => "foxglove.SceneUpdate",
            "/log" | "/events" => "foxglove.Log",
            "/arm/state" => "armlab.ArmState",
            "/task/state" => "armlab.TaskState",
            "/commands" => "armlab.Command",
            other => panic!("an unexpected channel {other}"),
        };
        assert_eq!(schema, want, "{topic}");
        if m.channel.message_encoding == "json" {
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert!(v["t"].is_number(), "{topic}: {v}");
        }
        assert!(
            m.log_time >= *last.get(&topic).unwrap_or(&0),
            "{topic} in time order"
        );
        last.insert(topic.clone(), m.log_time);
        if topic == "/tf" {
            let i = counts.get("/tf").copied().unwrap_or(0);
            let tf = foxglove::messages::FrameTransforms::decode(&m.data[..]).unwrap();
            let p = frame_in_world(&tf, "tool");
            let f = model
                .fk(
                    armlab::kin::FkMethod::Pox,
                    &session.states[i].q,
                    armlab::kin::EndPoint::Tool,
                )
                .unwrap();
            let d = (p - f.p).norm();
            assert!(d < 1e-6, "state {i}: the tool frame is {d} mm from FK");
            tools += 1;
        }
        *counts.entry(topic).or_default() += 1;
    }
    assert_eq!(counts["/joints"], session.states.len(), "{counts:?}");
    // The arm drawn at most 30 times a second of the session, and at its end.
    let span = session.states.last().unwrap().t - session.states[0].t;
    assert!(
        counts["/arm/scene"] >= 2 && counts["/arm/scene"] as f64 <= 30.0 * span + 40.0,
        "{counts:?}"
    );
    assert_eq!(tools, session.states.len());
    assert_eq!(counts["/log"], session.log.len(), "{counts:?}");
    assert!(
        out.contains(&format!("/joints {}", session.states.len())),
        "{out}"
    );
}

/// Where `child`'s origin is in `world` (mm), composing the transforms up its parents.
pub fn frame_in_world(
    tf: &foxglove::messages::FrameTransforms,
    child: &str,
) -> nalgebra::Vector3<f64> {
    let mut p = nalgebra::Vector3::zeros();
    let mut at = child.to_string();
    while at != "world" {
        let t = tf
            .transforms
            .iter()
            .find(|t| t.child_frame_id == at)
            .unwrap_or_else(|| panic!("no transform to {at}"));
        let v = t.translation.as_ref().unwrap();
        let r = t.rotation.as_ref().unwrap();
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            r.w, r.x, r.y, r.z,
        ));
        p = q * p + nalgebra::Vector3::new(v.x, v.y, v.z) * 1000.0;
        at = t.parent_frame_id.clone();
    }
    p
}

/// Teaches three waypoints (tests/fixtures/hand.json stands in for the hand) into `demo`.
fn teach(dir: &Path) {
    std::fs::write(
        dir.join("data/hand.json"),
        include_str!("../fixtures/hand.json"),
    )
    .unwrap();
    let (code, out, err) = run_in(
        dir,
        &[
            "run",
            "scripts/tasks/teach_repeat.lua",
            "--headless",
            "--speed",
            "max",
            "--arg",
            "mode=record",
            "--arg",
            "name=demo",
            "--arg",
            "hand=hand",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
}

const REPEAT: [&str; 8] = [
    "--arg",
    "mode=replay",
    "--arg",
    "name=demo",
    "--arg",
    "cycles=5",
    "--arg",
    "pause=0.2",
];

/// Teaches, then repeats five cycles with `--record session`; the run's output.
fn record_teach_and_repeat(dir: &Path) -> String {
    teach(dir);
    let (code, out, err) = output({
        let mut c = armlab(dir);
        c.args([
            "run",
            "scripts/tasks/teach_repeat.lua",
            "--headless",
            "--speed",
            "max",
            "--record",
            "session",
        ])
        .args(REPEAT);
        c
    });
    assert_eq!(code, 0, "{out}{err}");
    out
}

/// The joints at every tick of the same run, made in this process without a recorder.
fn reference_trace(dir: &Path) -> Vec<(f64, Vec<f64>)> {
    let args: Vec<&str> = REPEAT.iter().skip(1).step_by(2).copied().collect();
    let mut rt = common::bare_station(&dir.join("scripts/tasks/teach_repeat.lua"))
        .data_dir(dir.join("data"))
        .lib_dir(dir.join("scripts/lib"))
        .args_written(&args)
        .unwrap()
        .build()
        .unwrap();
    rt.start();
    let mut trace = Vec::new();
    let mut last = f64::NAN;
    while rt.status().is_running() {
        rt.step();
        let t = rt.now();
        if t != last {
            trace.push((t, rt.snapshot().joints.iter().map(|j| j.q).collect()));
            last = t;
        }
        assert!(t < 600.0, "the replay did not end");
    }
    trace
}

#[test]
fn a_recorded_teach_and_repeat_replays_to_the_same_joint_trace_and_plots() {
    let st = station();
    let dir = st.path();
    let out = record_teach_and_repeat(dir);
    assert!(out.contains("cycle 5 of 5 done"), "{out}");
    assert!(out.contains("session recorded in session"), "{out}");

    let session = Session::open(&dir.join("session")).unwrap();
    assert!(session.notes.is_empty(), "{:?}", session.notes);
    let m = &session.manifest;
    assert_eq!(m.end.as_ref().unwrap().status, "finished");
    assert_eq!(m.provenance.commit, armlab::provenance::COMMIT);
    assert_eq!(m.provenance.robot, "lite6");
    assert_eq!(m.provenance.speed, "max");
    assert_eq!(
        m.provenance.robot_config.as_ref().unwrap().sha256,
        armlab::provenance::sha256_hex(&std::fs::read(dir.join("config/arm/lite6.toml")).unwrap())
    );
    // The script versions, with their hashes.
    let teach_rec = session
        .scripts
        .iter()
        .find(|s| s.file.ends_with("teach_repeat.lua"))
        .unwrap();
    assert_eq!(
        teach_rec.sha256,
        armlab::provenance::sha256_hex(
            &std::fs::read(dir.join("scripts/tasks/teach_repeat.lua")).unwrap()
        )
    );
    assert!(dir.join("session").join(&teach_rec.saved).is_file());
    assert!(
        session
            .scripts
            .iter()
            .any(|s| s.file.ends_with("lib/teach.lua"))
    );
    // Every command passed the safety layer; each cycle grasped and let go once.
    assert!(
        session
            .commands
            .iter()
            .filter(|c| c.command.command == "move_joints")
            .count()
            >= 15
    );
    assert!(session.commands.iter().all(|c| c.command.passed));
    assert_eq!(
        session.events.iter().filter(|e| e.kind == "grasp").count(),
        5
    );

    // The replay's joints at every tick of the run are the run's, to the bit.
    let reference = reference_trace(dir);
    let timeline = Timeline::new(session.clone());
    assert!(reference.len() > 3000, "{} ticks", reference.len());
    let mut worst = 0.0f64;
    for (t, q) in &reference {
        let rec = timeline
            .state_at(*t)
            .unwrap_or_else(|| panic!("no state at {t}"));
        for (a, b) in rec.q.iter().zip(q) {
            worst = worst.max((a - b).abs());
        }
    }
    assert_eq!(
        worst, 0.0,
        "the replayed trace differs by up to {worst} rad"
    );
    let end = reference.last().unwrap().0;
    assert!(
        (session.end_time() - end).abs() < 0.02,
        "{} vs {end}",
        session.end_time()
    );

    // The waypoint file carries the stamp; data.load gave the script the table without it.
    let saved = std::fs::read_to_string(dir.join("data/demo.json")).unwrap();
    let stamp = armlab::provenance::Stamp::of_json(&saved).unwrap();
    assert_eq!(stamp.commit, armlab::provenance::COMMIT);

    // The figures: made, and drawn (pixels read back, not only files).
    let (code, out, err) = run_in(dir, &["plot", "session", "--csv"]);
    assert_eq!(code, 0, "{out}{err}");
    for f in ["joints.png", "tool_path.png", "joint_speeds.png"] {
        let (w, h, rgb) =
            armlab::camera::replay::read_rgb_png(&dir.join("session/plots").join(f)).unwrap();
        let px = (w * h) as f64;
        let inked = rgb
            .chunks_exact(3)
            .filter(|p| p.iter().any(|&c| c < 200))
            .count() as f64;
        // The traces' blue (LINE_COLOURS[0]).
        let blue = rgb
            .chunks_exact(3)
            .filter(|p| p[2] > 150 && p[0] < 90 && p[1] < 130)
            .count() as f64;
        assert!(
            inked / px > 0.02 && inked / px < 0.6,
            "{f}: {:.3} inked",
            inked / px
        );
        assert!(
            blue / px > 0.002,
            "{f}: {:.4} of the pixels are trace",
            blue / px
        );
    }
    // joints.png marks the five cycles and the waypoints reached.
    let csv = std::fs::read_to_string(dir.join("session/plots/joints.csv")).unwrap();
    assert!(csv.starts_with("t_s,Base_rad"), "{}", &csv[..40]);
    // A line a tick while the arm moves (still ticks are held, not repeated).
    assert!(csv.lines().count() > 1000, "{} lines", csv.lines().count());
    let marks = armlab::session::plot::marks(&session);
    assert_eq!(marks.iter().filter(|m| m.1.starts_with("cycle")).count(), 5);
    // Three waypoints a cycle; the first cycle starts on its first (no move to arrive from).
    assert_eq!(armlab::session::plot::arrivals(&session.states).len(), 14);
    // The same session as MCAP, read back with the format's own reader.
    mcap_reads_back(dir, &session);

    // Replay prints the log with its times and never moves an arm.
    let (code, out, err) = run_in(dir, &["replay", "session", "--headless"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("cycle 5 of 5 done"), "{out}");
    assert!(out.contains("ended"), "{out}");
    // One version of the task, however many files it is made of.
    assert!(out.contains("1 script version ("), "{out}");
}

/// Waits for a line of `child`'s stdout that contains `what`; returns it.
fn wait_line(lines: &mut impl Iterator<Item = String>, what: &str, within: Duration) -> String {
    let t0 = Instant::now();
    for l in lines.by_ref() {
        if l.contains(what) {
            return l;
        }
        assert!(t0.elapsed() < within, "no line with {what:?}");
    }
    panic!("the output ended before a line with {what:?}");
}

const SLOW_MOVE: &str = r#"
log.info("moving")
arm.move_j({0.6, 0, 0, 0, 0, 0}, {speed = 0.15})
log.info("arrived")
"#;

#[test]
fn a_controller_error_on_the_fake_lite6_shows_on_replay_when_it_happened() {
    use armlab::arm::lite6::Fault;
    let st = station();
    let dir = st.path();
    std::fs::write(dir.join("scripts/slow.lua"), SLOW_MOVE).unwrap();
    let fake = common::fake_lite6(None);
    let mut child = armlab(dir)
        .args([
            "run",
            "scripts/slow.lua",
            "--headless",
            "--record",
            "s",
            "--arm",
        ])
        .arg(fake.url())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut lines = std::io::BufReader::new(child.child().stdout.take().unwrap())
        .lines()
        .map_while(Result::ok);
    let moving = wait_line(&mut lines, "moving", Duration::from_secs(20));
    let seen = Instant::now();
    let t_moving: f64 = moving.split_whitespace().next().unwrap().parse().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let injected = t_moving + seen.elapsed().as_secs_f64();
    fake.inject(Fault::Error(22));
    let rest: Vec<String> = lines.collect();
    let status = child.wait().status;
    // Stopped by the fault (3), or failed by the move it cut short (1).
    assert!(matches!(status.code(), Some(1 | 3)), "{status:?} {rest:?}");
    assert!(
        rest.iter().any(|l| l.contains("session recorded in s")),
        "{rest:?}"
    );

    let session = Session::open(&dir.join("s")).unwrap();
    let fault = session
        .events
        .iter()
        .find(|e| e.kind == "fault")
        .expect("a fault event")
        .clone();
    assert!(fault.text.contains("error 22"), "{}", fault.text);
    // When it happened: within the report's latency of the injection (station time is real
    // time on a real arm).
    assert!(
        (fault.t - injected).abs() < 0.3,
        "fault at {:.3} s, injected at {injected:.3} s",
        fault.t
    );
    assert!(
        session
            .events
            .iter()
            .any(|e| matches!(e.kind.as_str(), "estop" | "fail") && e.t >= fault.t),
        "{:?}",
        session.events
    );
    // The arm reported its own pose all along (the vendor's FK is recorded).
    assert!(session.states.iter().all(|s| s.vendor.is_some()));
    let mut timeline = Timeline::new(session);
    let before = timeline.snapshot_at(fault.t - 0.05);
    assert_eq!(before.fault, None);
    assert_eq!(before.status, "running");
    assert!(before.moving);
    let after = timeline.snapshot_at(fault.t + 0.05);
    assert!(
        after.fault.as_deref().unwrap_or("").contains("error 22"),
        "{:?}",
        after.fault
    );
    let end = timeline.snapshot_at(timeline.duration());
    assert!(
        end.status == "stopped" || end.status == "failed",
        "{}",
        end.status
    );
    assert!(end.log.iter().any(|l| l.text.contains("STOP: arm fault")));
    // Replay's vendor pose agrees with ours (the fake's controller is nominal).
    let v = end.vendor_pose.expect("vendor pose");
    let d = ((v[0] - end.pose[0]).powi(2)
        + (v[1] - end.pose[1]).powi(2)
        + (v[2] - end.pose[2]).powi(2))
    .sqrt();
    assert!(d < 0.01, "vendor vs ours at the tool: {d} mm");
    // The vendor-FK figure is drawn for it.
    let (code, out, err) = run_in(dir, &["plot", "s"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("vendor_fk.png"), "{out}");
}

const BACK_AND_FORTH: &str = r#"
for i = 1, 200 do
  arm.move_j({0.3 * (i % 2), 0, 0, 0, 0, 0}, {speed = 1.0})
end
"#;

fn last_state_t(path: &Path) -> f64 {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .rev()
        .find_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .and_then(|v| v["t"].as_f64())
        .unwrap_or(0.0)
}

#[test]
fn a_session_cut_by_kill_9_reads_up_to_its_last_second() {
    let st = station();
    let dir = st.path();
    std::fs::write(dir.join("scripts/busy.lua"), BACK_AND_FORTH).unwrap();
    let session_dir: PathBuf = dir.join("cut");
    let mut child = armlab(dir)
        .args(["run", "scripts/busy.lua", "--headless", "--record", "cut"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn();
    let state = session_dir.join("state.jsonl");
    let t0 = Instant::now();
    while last_state_t(&state) < 2.0 {
        assert!(t0.elapsed() < Duration::from_secs(30), "no states written");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Station time is real time here: where the run is when it is killed.
    let (t_seen, at) = (last_state_t(&state), Instant::now());
    std::thread::sleep(Duration::from_millis(1700));
    let t_killed = t_seen + at.elapsed().as_secs_f64();
    child.signal(libc::SIGKILL);
    let _ = child.wait();
    // A torn last line, as a kill mid-write leaves one.
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&state)
            .unwrap();
        f.write_all(br#"{"t":99.0,"q":[0.1,"#).unwrap();
    }
    let session = Session::open(&session_dir).unwrap();
    assert!(session.manifest.end.is_none());
    assert!(
        session.notes.iter().any(|n| n.contains("cut short")),
        "{:?}",
        session.notes
    );
    assert!(
        session
            .notes
            .iter()
            .any(|n| n.contains("last line is cut short")),
        "{:?}",
        session.notes
    );
    let last = session.states.last().unwrap().t;
    assert!(
        last >= t_killed - 1.0 - 0.3,
        "the session reads to {last:.2} s; the run was killed at {t_killed:.2} s"
    );
    assert!(last < 99.0);
    assert!(session.commands.len() > 2 && !session.log.is_empty());
    // Replay and plot both read it.
    let (code, out, err) = run_in(dir, &["replay", "cut", "--headless"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("cut short"), "{out}");
    assert!(err.contains("cut short"), "{err}");
    let (code, out, err) = run_in(dir, &["plot", "cut"]);
    assert_eq!(code, 0, "{out}{err}");
}

#[test]
fn check_reports_carry_provenance_and_compare_says_what_differs() {
    let st = station();
    let dir = st.path();
    // A station whose working volume is calibrated (the shared fit), as after its first check:
    // both reports are made alike (the calibrating first is the checks' test).
    std::fs::create_dir_all(dir.join("data")).unwrap();
    std::fs::copy(common::fitted_sag(), dir.join("data/sag.json")).unwrap();
    let check = |report: &str| {
        let (code, out, err) = output({
            let mut c = armlab(dir);
            c.args(["check", "cp1", "--report", report])
                .env("ARMLAB_NO_PROGRESS", "1");
            c
        });
        assert_eq!(code, 0, "{out}{err}");
    };
    check("a");
    // The same again: nothing differs but the seed... which is the same too.
    check("b");
    let md = std::fs::read_to_string(dir.join("a/report.md")).unwrap();
    assert!(
        md.contains("## Provenance") && md.contains(&armlab::provenance::COMMIT[..12]),
        "{md}"
    );
    let compare = |a: &str, b: &str| {
        let (code, out, err) = run_in(dir, &["check", "--compare", a, b]);
        assert_eq!(code, 0, "{out}{err}");
        out
    };
    let out = compare("a", "b");
    assert!(out.contains("stamps: the same code, configs"), "{out}");
    assert!(out.contains(" 0 different"), "{out}");
    // A changed workcell is a changed config.
    let wc = dir.join("config/workcell.toml");
    let text = std::fs::read_to_string(&wc).unwrap();
    std::fs::write(&wc, format!("{text}\n# a comment changes the hash\n")).unwrap();
    check("c");
    let out = compare("a", "c");
    assert!(
        out.contains("stamps differ in config: workcell config"),
        "{out}"
    );
    // A report from before stamps: said, not guessed.
    std::fs::remove_file(dir.join("c/provenance.json")).unwrap();
    let out = compare("a", "c");
    assert!(out.contains("B has no provenance.json"), "{out}");
}

#[test]
fn a_folder_that_holds_a_session_is_not_overwritten() {
    let st = station();
    let dir = st.path();
    std::fs::write(dir.join("scripts/nothing.lua"), "log.info('hi')\n").unwrap();
    let run = || {
        run_in(
            dir,
            &[
                "run",
                "scripts/nothing.lua",
                "--headless",
                "--speed",
                "max",
                "--record",
                "one",
            ],
        )
    };
    let (code, out, err) = run();
    assert_eq!(code, 0, "{out}{err}");
    let (code, out, err) = run();
    assert_ne!(code, 0);
    assert!(err.contains("already holds a session"), "{out}{err}");
    // Without a folder: a new one under data/sessions/ each time.
    for _ in 0..2 {
        let (code, out, err) = run_in(
            dir,
            &[
                "run",
                "scripts/nothing.lua",
                "--headless",
                "--speed",
                "max",
                "--record",
            ],
        );
        assert_eq!(code, 0, "{out}{err}");
    }
    let n = std::fs::read_dir(dir.join("data/sessions"))
        .unwrap()
        .count();
    assert_eq!(n, 2);
    // With --data elsewhere, under that folder's sessions/.
    common::calibrated(&dir.join("mine"));
    let (code, out, err) = run_in(
        dir,
        &[
            "run",
            "scripts/nothing.lua",
            "--headless",
            "--speed",
            "max",
            "--data",
            "mine",
            "--record",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(
        std::fs::read_dir(dir.join("mine/sessions"))
            .unwrap()
            .count(),
        1
    );
    // Not a session: a clear error.
    let (code, _, err) = run_in(dir, &["replay", "data"]);
    assert_ne!(code, 0);
    assert!(err.contains("is not a session"), "{err}");
}

#[test]
fn replay_on_the_dashboard_plays_pauses_seeks_and_names_events() {
    if !common::Tmux::available() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it)");
        return;
    }
    let st = station();
    let dir = st.path();
    record_teach_and_repeat(dir);
    let first_grasp = Session::open(&dir.join("session"))
        .unwrap()
        .events
        .iter()
        .find(|e| e.kind == "grasp")
        .unwrap()
        .t;
    let t = common::Tmux::start(
        dir,
        "replay",
        &format!(
            "cd {} && {} replay session",
            dir.display(),
            env!("CARGO_BIN_EXE_armlab")
        ),
        160,
        48,
    );
    t.wait_for("REPLAY ▶", 10);
    t.send("p");
    t.wait_for("REPLAY ⏸", 5);
    t.send("Home");
    t.send("n");
    let screen = t.wait_for("grasp at", 5);
    assert!(
        screen.contains(&format!("grasp at {first_grasp:.2} s")),
        "{screen}"
    );
    assert!(screen.contains(&format!("{first_grasp:.1}/")), "{screen}");
    // The end: the task's last state and log are shown.
    t.send("End");
    let screen = t.wait_for("finished", 5);
    assert!(screen.contains("replayed demo 5 times"), "{screen}");
    assert!(screen.contains("replay"), "{screen}");
    t.send("q");
    let t0 = Instant::now();
    while t.alive() {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "q did not leave the replay"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn recorded_frames_show_on_replay_and_play_as_a_camera() {
    let st = station();
    let dir = st.path();
    let (code, out, err) = run_in(
        dir,
        &[
            "run",
            "scripts/tasks/calibrate.lua",
            "--headless",
            "--speed",
            "2",
            "--record",
            "cal",
            "--record-fps",
            "2",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    let session = Session::open(&dir.join("cal")).unwrap();
    let end = session.end_time();
    let n = session.frames.len();
    // About two a second of station time (the stream keeps a whole frame at that rate).
    assert!(
        n >= 3 && (n as f64) <= 2.0 * end + 2.0,
        "{n} frames in {end:.1} s"
    );
    assert!(session.frames.windows(2).all(|w| w[1].t > w[0].t));
    assert_eq!(session.manifest.end.as_ref().unwrap().frames, n);
    // As MCAP: every recorded colour frame, a PNG that decodes to the recorded picture.
    let (code, out, err) = run_in(dir, &["export", "cal", "--mcap", "cal.mcap"]);
    assert!(
        code == 0 && out.contains(&format!("/camera/color {n} messages")),
        "{out}{err}"
    );
    let bytes = std::fs::read(dir.join("cal.mcap")).unwrap();
    let images: Vec<Vec<u8>> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == "/camera/color")
        .map(|m| {
            use foxglove::Decode as _;
            let img = foxglove::messages::CompressedImage::decode(&m.data[..]).unwrap();
            assert_eq!(img.format, "png");
            img.data.to_vec()
        })
        .collect();
    assert_eq!(images.len(), n);
    let first = std::fs::read(dir.join("cal").join(&session.frames[0].rgb)).unwrap();
    assert!(images[0] == first, "the first frame's PNG, as recorded");
    let mut timeline = Timeline::new(session.clone());
    let shown = timeline.snapshot_at(session.frames[1].t + 0.01);
    assert!(shown.preview.is_some(), "no preview at a recorded frame");
    assert!(timeline.snapshot_at(0.0).preview.is_none() || session.frames[0].t <= 0.0);
    // The frames are a camera: the calibration runs on them and is stamped with it.
    let (code, out, err) = run_in(
        dir,
        &[
            "run",
            "scripts/tasks/calibrate.lua",
            "--headless",
            "--speed",
            "max",
            "--camera",
            "replay:cal/frames",
            "--data",
            "again",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    let saved = std::fs::read_to_string(dir.join("again/calibration.json")).unwrap();
    let stamp = armlab::provenance::Stamp::of_json(&saved).unwrap();
    assert_eq!(stamp.camera, "replay:cal/frames");
}

#[test]
fn a_flood_of_log_lines_is_recorded_or_its_loss_said() {
    let st = station();
    let dir = st.path();
    std::fs::write(
        dir.join("scripts/flood.lua"),
        "for i = 1, 3000 do log.info('line ' .. i) end\n",
    )
    .unwrap();
    let (code, out, err) = run_in(
        dir,
        &[
            "run",
            "scripts/flood.lua",
            "--headless",
            "--speed",
            "max",
            "--record",
            "f",
        ],
    );
    assert_eq!(code, 0, "{out}{err}");
    let session = Session::open(&dir.join("f")).unwrap();
    let kept = session
        .log
        .iter()
        .filter(|l| l.text.starts_with("line "))
        .count();
    // A machine fast enough records every line and has no loss to say.
    let Some(said) = session.log.iter().find(|l| l.source == "session") else {
        assert_eq!(kept, 3000, "lines were lost without a word");
        return;
    };
    let lost: usize = said
        .text
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // Every line is in the session or counted as lost (with the few start-up lines of the same
    // tick); the newest are the ones kept.
    assert!(
        lost >= 3000 - kept && lost <= 3000 - kept + 10,
        "{kept} kept, {}",
        said.text
    );
    assert!(session.log.iter().any(|l| l.text == "line 3000"));
}

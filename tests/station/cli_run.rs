//! `armlab run` as a student calls it: what the binary prints and the exit code it gives.

use crate::common;

use std::process::Command;

/// A station folder as one that has had its working volume calibrated: the shared fitted
/// `sag.json` in its data folder (else its first `check` or `event` calibrates it first).
fn calibrated(station: &std::path::Path) {
    std::fs::create_dir_all(station.join("data")).unwrap();
    std::fs::copy(common::fitted_sag(), station.join("data/sag.json")).unwrap();
}

fn run(dir: &std::path::Path, script: &str, args: &[&str]) -> (Option<i32>, String, String) {
    std::fs::write(dir.join("task.lua"), script).unwrap();
    let out = common::bin::armlab()
        .args([
            "run",
            "task.lua",
            "--headless",
            "--speed",
            "max",
            "--camera",
            "none",
        ])
        .args(args)
        .current_dir(dir)
        .output();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_timeout_prints_the_stop_and_the_last_ticks_lines_and_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run(
        dir.path(),
        "local n = 0\nwhile true do n = n + 1 log.info('tick ' .. n) time.sleep(1) end\n",
        &["--timeout", "2.5"],
    );
    assert_eq!(code, Some(3), "{out}{err}");
    // The stop's own line was dropped before: the loop ended before the tick's lines were printed.
    assert!(out.contains("STOP: time limit of 2.5 s reached"), "{out}");
    assert!(out.contains("tick 3"), "{out}");
}

#[test]
fn a_collision_in_the_simulator_fails_the_run_unless_allowed() {
    let dir = tempfile::tempdir().unwrap();
    // The closed gripper lowered onto a block standing on the board.
    let script = "world.clear()\nworld.spawn({colour = 'red', size = 'large', x = 250, y = 0})\nassert(arm.move_to({250, 0, 60, math.pi, 0, 0}))\narm.close_gripper()\nassert(arm.move_to({250, 0, 30, math.pi, 0, 0}))\nlog.info('down')\n";
    let (code, out, err) = run(dir.path(), script, &[]);
    assert!(
        out.contains("down") && out.contains("collision"),
        "{out}{err}"
    );
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        err.contains("the task finished, but the simulator counted")
            && err.contains("Pass --allow-collisions if the task means them"),
        "{err}"
    );
    let (code, _, err) = run(dir.path(), script, &["--allow-collisions"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.contains("(allowed)"), "{err}");
}

#[test]
fn a_backtracking_pattern_ends_with_exit_1_and_the_watchdog_s_line() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run(
        dir.path(),
        "local s = string.rep('a', 40) .. 'b'\nstring.find(s, string.rep('a*', 40) .. 'c')\n",
        &[],
    );
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(err.contains(":2: watchdog: the script ran"), "{err}");
}

fn armlab(dir: &std::path::Path, home: &std::path::Path, args: &[&str]) -> (Option<i32>, String) {
    let out = common::bin::armlab()
        .args(args)
        .current_dir(dir)
        .env("HOME", home)
        .env_remove("XDG_DATA_HOME")
        .env_remove("ARMLAB_ROOT")
        .env_remove("ARMLAB_CONFIG")
        .output();
    (out.status.code(), out.text())
}

#[test]
fn the_station_folder_is_found_by_the_rule_never_in_the_build_tree() {
    let home = tempfile::tempdir().unwrap();
    let nowhere = tempfile::tempdir().unwrap();
    // No station folder here or above: the stock files built into the binary, unpacked.
    let (code, out) = armlab(nowhere.path(), home.path(), &["where"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("stock files built into armlab"), "{out}");
    assert!(
        out.contains(
            &home
                .path()
                .join(".local/share/armlab")
                .display()
                .to_string()
        ),
        "{out}"
    );
    assert!(
        !out.contains(env!("CARGO_MANIFEST_DIR")),
        "the build tree: {out}"
    );

    // A new station folder, found from itself, from below and by --root.
    let station = tempfile::tempdir().unwrap();
    let (code, out) = armlab(
        nowhere.path(),
        home.path(),
        &["init", &station.path().display().to_string()],
    );
    assert_eq!(code, Some(0), "{out}");
    let (_, out) = armlab(station.path(), home.path(), &["where"]);
    assert!(out.contains("the current folder"), "{out}");
    std::fs::create_dir_all(station.path().join("work/today")).unwrap();
    let (_, out) = armlab(&station.path().join("work/today"), home.path(), &["where"]);
    assert!(out.contains("the nearest parent"), "{out}");
    let root = station.path().display().to_string();
    let (_, out) = armlab(nowhere.path(), home.path(), &["--root", &root, "where"]);
    assert!(out.contains("(--root)"), "{out}");
    let (code, out) = armlab(
        nowhere.path(),
        home.path(),
        &["--root", &nowhere.path().display().to_string(), "where"],
    );
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("has no config/"), "{out}");

    // A student's script anywhere in the station folder finds the station's modules.
    std::fs::write(
        station.path().join("work/today/mine.lua"),
        "local motion = require('motion')\nlog.info('motion has ' .. type(motion.pick_and_place))\n",
    )
    .unwrap();
    let (code, out) = armlab(
        &station.path().join("work/today"),
        home.path(),
        &[
            "run",
            "mine.lua",
            "--headless",
            "--speed",
            "max",
            "--camera",
            "none",
        ],
    );
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("motion has function"), "{out}");
    // What it saves goes to the station's data/, not to a data/ wherever it was run from.
    std::fs::write(
        station.path().join("work/today/saves.lua"),
        "assert(data.save('from_below', {ok = true}))\n",
    )
    .unwrap();
    let (code, out) = armlab(
        &station.path().join("work/today"),
        home.path(),
        &["run", "saves.lua", "--headless", "--camera", "none"],
    );
    assert_eq!(code, Some(0), "{out}");
    assert!(
        station.path().join("data/from_below.json").is_file(),
        "{out}"
    );
    assert!(!station.path().join("work/today/data").exists(), "{out}");
    let (_, out) = armlab(&station.path().join("work/today"), home.path(), &["where"]);
    assert!(
        out.contains(&station.path().join("data").display().to_string()),
        "{out}"
    );
    // With no station folder (the stock files), results land in ./data where the student is.
    std::fs::write(
        nowhere.path().join("saves.lua"),
        "assert(data.save('here', {}))\n",
    )
    .unwrap();
    let (code, out) = armlab(
        nowhere.path(),
        home.path(),
        &["run", "saves.lua", "--headless", "--camera", "none"],
    );
    assert_eq!(code, Some(0), "{out}");
    assert!(nowhere.path().join("data/here.json").is_file(), "{out}");
    let (code, out) = armlab(
        &station.path().join("work/today"),
        home.path(),
        &["run", "missing.lua", "--headless", "--camera", "none"],
    );
    assert_ne!(code, Some(0), "{out}");
    std::fs::write(
        station.path().join("work/today/bad.lua"),
        "require('nothing')\n",
    )
    .unwrap();
    let (_, out) = armlab(
        &station.path().join("work/today"),
        home.path(),
        &["run", "bad.lua", "--headless", "--camera", "none"],
    );
    assert!(
        out.contains("the script's folder") && out.contains("scripts/lib (the station's"),
        "{out}"
    );
    assert!(!out.contains(" in  or"), "an empty folder name: {out}");

    // `armlab check` runs the station's own check script, not another checkout's.
    let cp1 = station.path().join("scripts/checks/cp1.lua");
    let text = std::fs::read_to_string(&cp1).unwrap();
    std::fs::write(&cp1, format!("log.info('THIS STATION\\'S CP1')\n{text}")).unwrap();
    calibrated(station.path());
    let (code, out) = armlab(station.path(), home.path(), &["check", "cp1"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("THIS STATION'S CP1"), "{out}");
}

#[test]
fn a_students_own_check_runs_with_armlab_check_and_a_failed_criterion_fails_armlab_run() {
    let home = tempfile::tempdir().unwrap();
    let station = tempfile::tempdir().unwrap();
    let (code, out) = armlab(station.path(), home.path(), &["init", "."]);
    assert_eq!(code, Some(0), "{out}");
    calibrated(station.path());
    std::fs::write(
        station.path().join("my_check.lua"),
        r#"
local q = arm.joints()
check.criterion("joint 1 near zero", math.abs(q[1]) < 1e-6, string.format("%.3g rad", q[1]), "< 1e-6 rad", "the arm starts at home")
check.criterion("a criterion that fails", false, "1", "0")
check.table("what was measured", { "joint", "rad" }, { { "1", string.format("%.4f", q[1]) }, { "2", string.format("%.4f", q[2]) } })
assert(check.figure("histogram", "my_sides.png", { title = "sides", x_label = "mm", values = { 24.8, 25.1, 38.0 } }))
assert(data.save("my_numbers.json", { 1, 2, 3 }))
"#,
    )
    .unwrap();
    let (code, out) = armlab(
        station.path(),
        home.path(),
        &["check", "my_check.lua", "--report", "report"],
    );
    assert_eq!(code, Some(1), "{out}");
    assert!(
        out.contains("PASS joint 1 near zero") && out.contains("FAIL a criterion that fails"),
        "{out}"
    );
    let report = std::fs::read_to_string(station.path().join("report/report.md")).unwrap();
    assert!(
        report.contains("## my_check") && report.contains("what was measured"),
        "{report}"
    );
    // Every file the check wrote is in the report folder, whatever its name.
    for f in ["my_sides.png", "my_numbers.json"] {
        assert!(
            station.path().join("report").join(f).is_file(),
            "{f}\n{report}"
        );
        assert!(report.contains(f), "{f}\n{report}");
    }
    // A caption for a file the check never wrote: the report would link nothing, so the
    // check run fails and says which.
    std::fs::write(
        station.path().join("ghost_check.lua"),
        "check.criterion('ok', true, '1', '1')\ncheck.caption('ghost.png', 'never written')\n",
    )
    .unwrap();
    let (code, out) = armlab(
        station.path(),
        home.path(),
        &["check", "ghost_check.lua", "--report", "ghost_report"],
    );
    assert_eq!(code, Some(1), "{out}");
    assert!(
        out.contains("the report links ghost.png, which no check wrote"),
        "{out}"
    );
    let (code, out) = armlab(station.path(), home.path(), &["check", "nope"]);
    assert_ne!(code, Some(0));
    assert!(out.contains("give the path of a check script"), "{out}");

    // The same script through `armlab run`: the table is printed and the failure is the exit code.
    let (code, out) = armlab(
        station.path(),
        home.path(),
        &[
            "run",
            "my_check.lua",
            "--headless",
            "--speed",
            "max",
            "--camera",
            "none",
        ],
    );
    assert_eq!(code, Some(1), "{out}");
    assert!(
        out.contains("what was measured") && out.contains("1 passed, 1 failed"),
        "{out}"
    );
}

#[test]
fn an_event_scores_a_students_own_strategy_by_the_same_rules() {
    let home = tempfile::tempdir().unwrap();
    let station = tempfile::tempdir().unwrap();
    armlab(station.path(), home.path(), &["init", "."]);
    calibrated(station.path());
    // A strategy that only looks: the layout stays as it started.
    std::fs::write(
        station.path().join("lazy.lua"),
        "local motion = require('motion')\nassert(motion.clear_view())\nassert(calib.from_tags())\nlocal b = assert(vision.blocks())\nlog.info('LAZY saw ' .. #b .. ' blocks')\n",
    )
    .unwrap();
    let (code, out) = armlab(
        station.path(),
        home.path(),
        &[
            "event",
            "sort_n_stack",
            "--level",
            "1",
            "--script",
            "lazy.lua",
        ],
    );
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("LAZY saw 3 blocks"), "{out}");
    assert!(out.contains("score 0"), "{out}");
    // The ground truth stays refused for a student's strategy too.
    std::fs::write(
        station.path().join("cheat.lua"),
        "local b = world.blocks()\n",
    )
    .unwrap();
    let (code, out) = armlab(
        station.path(),
        home.path(),
        &["event", "sort_n_stack", "--script", "cheat.lua"],
    );
    assert_ne!(code, Some(0), "{out}");
    let (code, out) = armlab(
        station.path(),
        home.path(),
        &["event", "sort_n_stack", "--script", "none.lua"],
    );
    assert_ne!(code, Some(0));
    assert!(out.contains("no such file"), "{out}");
}

/// Every exit path stops the arm: a signal to the built binary while a fake controller moves,
/// headless and on the dashboard, checked on the fake's own state.
mod signals {
    use super::common::Tmux;
    use crate::common;
    use crate::common::bin::Running;
    use armlab::arm::lite6::{FakeLite6, Fault};
    use armlab::arm::rx200::FakeRx200;
    use armlab::kin::load::load_robot;
    use std::path::Path;
    use std::process::Stdio;
    use std::sync::Arc;
    use std::time::{Duration, Instant};

    /// The signals that end armlab, each of which must stop the arm first.
    const SIGNALS: [(i32, &str); 4] = [
        (libc::SIGINT, "SIGINT"),
        (libc::SIGTERM, "SIGTERM"),
        (libc::SIGHUP, "SIGHUP"),
        (libc::SIGQUIT, "SIGQUIT"),
    ];

    /// How soon after a signal the arm must be still. What it takes is printed (tens of ms
    /// here on a quiet machine; armlab's own budget is one control tick plus the STOP's round
    /// trip); the bound only says that it stops and does not run on, because on a loaded
    /// two-core machine any process may be scheduled hundreds of ms late (a CI run missed
    /// 300 ms once with the whole suite beside it). The move itself lasts several seconds.
    const STOP_WITHIN: Duration = Duration::from_secs(2);

    /// A move of several seconds on either arm.
    const LONG_MOVE: &str = "arm.move_j({1.5, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.3})\n";
    const LONG_MOVE_RX200: &str = "arm.move_j({1.5, 0, 0, 0, 0}, {speed = 0.3})\n";

    fn fake_lite6() -> FakeLite6 {
        common::fake_lite6(None)
    }

    /// `armlab run task.lua --headless --arm URL [extra]` in `dir`, output to files there.
    fn spawn(dir: &Path, script: &str, url: &str, extra: &[&str]) -> Running {
        std::fs::write(dir.join("task.lua"), script).unwrap();
        common::bin::armlab()
            .args([
                "run",
                "task.lua",
                "--headless",
                "--camera",
                "none",
                "--arm",
                url,
            ])
            .args(extra)
            .current_dir(dir)
            .stdout(std::fs::File::create(dir.join("out.txt")).unwrap())
            .stderr(std::fs::File::create(dir.join("err.txt")).unwrap())
            .stdin(Stdio::null())
            .spawn()
    }

    /// Sends `sig`, which armlab must handle (its ending by it fails the test).
    fn kill(child: &mut Running, sig: i32) {
        child.signal(sig);
    }

    /// Waits for `f` up to `limit`; how long it took.
    fn until(limit: Duration, mut f: impl FnMut() -> bool) -> Option<Duration> {
        let t0 = Instant::now();
        while t0.elapsed() < limit {
            if f() {
                return Some(t0.elapsed());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }

    /// The process's exit code within `limit` (it is killed and the test fails otherwise).
    /// (The helper fails the test if armlab ends by a signal, panics or leaves a process.)
    fn exit_code(child: &mut Running, limit: Duration) -> i32 {
        match child.wait_at_most(limit) {
            Some(ended) => ended.code(),
            None => panic!("armlab did not exit within {limit:?}"),
        }
    }

    fn text(dir: &Path, name: &str) -> String {
        std::fs::read_to_string(dir.join(name)).unwrap_or_default()
    }

    /// Starts a long move on the fake Lite 6 through the binary; returns once the fake moves.
    fn moving_lite6(dir: &Path, fake: &FakeLite6, extra: &[&str]) -> Running {
        let child = spawn(dir, LONG_MOVE, &fake.url(), extra);
        let moved = until(Duration::from_secs(20), || {
            fake.state().0 == 1 && fake.joints()[0] > 0.05
        });
        if moved.is_none() {
            drop(child);
            panic!("the fake never moved: {}", text(dir, "err.txt"));
        }
        child
    }

    #[test]
    fn each_signal_stops_the_lite6_and_exits_with_its_code() {
        for (sig, name) in SIGNALS {
            let dir = tempfile::tempdir().unwrap();
            let fake = fake_lite6();
            let mut child = moving_lite6(dir.path(), &fake, &[]);
            kill(&mut child, sig);
            let stopped = until(STOP_WITHIN, || fake.state().0 == 4);
            assert!(
                stopped.is_some(),
                "{name}: the fake still moves {STOP_WITHIN:?} later"
            );
            eprintln!("{name}: the Lite 6 stopped {stopped:?} after the signal");
            let held = fake.joints();
            std::thread::sleep(Duration::from_millis(100));
            assert_eq!(fake.joints(), held, "{name}: the joints still move");
            assert!(held[0] < 1.4, "{name}: the move ran to its end");
            let code = exit_code(&mut child, Duration::from_secs(5));
            let err = text(dir.path(), "err.txt");
            assert_eq!(code, 128 + sig, "{name}: {err}");
            assert!(err.contains(&format!("{name} received")), "{name}: {err}");
            assert!(err.contains("STOP confirmed after"), "{name}: {err}");
            eprintln!(
                "{name}: the fake read state 4 after {:.0} ms",
                stopped.unwrap_or_default().as_secs_f64() * 1e3
            );
        }
    }

    #[test]
    fn a_signal_closes_the_session_with_its_name() {
        let dir = tempfile::tempdir().unwrap();
        let fake = fake_lite6();
        let session = dir.path().join("session");
        let mut child = moving_lite6(dir.path(), &fake, &["--record", session.to_str().unwrap()]);
        kill(&mut child, libc::SIGTERM);
        let code = exit_code(&mut child, Duration::from_secs(5));
        let err = text(dir.path(), "err.txt");
        assert_eq!(code, 143, "{err}");
        let manifest = std::fs::read_to_string(session.join("manifest.json")).unwrap();
        let m: serde_json::Value = serde_json::from_str(&manifest).unwrap();
        let end = m["end"]["status"].as_str().unwrap_or_default();
        // Seen once in a default run (not reproduced in 6 more): exit 143 and a manifest
        // without its `end`; what armlab said then is the first clue.
        assert!(
            end.contains("SIGTERM"),
            "armlab said:\n{err}\nmanifest: {manifest}"
        );
        let events = std::fs::read_to_string(session.join("events.jsonl")).unwrap();
        assert!(events.contains("STOP confirmed"), "{events}");
    }

    /// A long move through the binary on a fake Lite 6 that then ignores every STOP.
    fn moving_on_a_liar(dir: &Path) -> (FakeLite6, Running) {
        let fake = fake_lite6();
        let child = moving_lite6(dir, &fake, &[]);
        fake.inject(Fault::IgnoreStop(true));
        (fake, child)
    }

    #[test]
    fn a_controller_that_ignores_stop_is_said_and_a_second_signal_exits_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let (_fake, mut child) = moving_on_a_liar(dir.path());
        let t0 = Instant::now();
        kill(&mut child, libc::SIGTERM);
        let code = exit_code(&mut child, Duration::from_secs(5));
        let err = text(dir.path(), "err.txt");
        assert_eq!(code, 4, "{err}");
        assert!(err.contains("STOP NOT CONFIRMED"), "{err}");
        assert!(err.contains("hardware e-stop"), "{err}");
        eprintln!("not confirmed, said after {:?}", t0.elapsed());

        let dir = tempfile::tempdir().unwrap();
        let (_fake, mut child) = moving_on_a_liar(dir.path());
        kill(&mut child, libc::SIGTERM);
        std::thread::sleep(Duration::from_millis(100));
        let t1 = Instant::now();
        kill(&mut child, libc::SIGTERM);
        let code = exit_code(&mut child, Duration::from_secs(1));
        let err = text(dir.path(), "err.txt");
        assert!(
            t1.elapsed() < Duration::from_millis(600),
            "{:?}",
            t1.elapsed()
        );
        assert_eq!(code, 4, "{err}");
        assert!(err.contains("a second signal (SIGTERM)"), "{err}");
    }

    #[test]
    fn a_cut_report_link_ends_the_run_only_after_the_stop_is_confirmed() {
        let dir = tempfile::tempdir().unwrap();
        let fake = fake_lite6();
        let mut child = moving_lite6(dir.path(), &fake, &[]);
        // A hung controller's report stream: the connection stays open, no report comes.
        fake.inject(Fault::SilenceReports(true));
        let code = exit_code(&mut child, Duration::from_secs(5));
        let err = text(dir.path(), "err.txt");
        // Stopped before armlab exited: the STOP went on a fresh command connection.
        assert_eq!(fake.state().0, 4, "{err}");
        assert_eq!(code, 3, "{err}");
        assert!(err.contains("STOP confirmed after"), "{err}");
    }

    /// How long until the RX200's waist stops: it reads the same tick for 100 ms running (the
    /// time counted to the first of those readings; `None` if it still moves after
    /// [`STOP_WITHIN`]).
    fn waist_still_within(fake: &FakeRx200) -> Option<Duration> {
        let mut last = fake.positions()[&1];
        let mut since = Instant::now();
        let t0 = Instant::now();
        until(STOP_WITHIN + Duration::from_millis(100), || {
            let now = fake.positions()[&1];
            if now != last {
                last = now;
                since = Instant::now();
            }
            since.elapsed() >= Duration::from_millis(100)
        })?;
        Some(t0.elapsed().saturating_sub(Duration::from_millis(100)))
    }

    #[test]
    fn ctrl_c_on_the_rx200_dashboard_stops_the_waist() {
        if !Tmux::available() {
            eprintln!("SKIPPED: tmux is not installed");
            return;
        }
        let model = Arc::new(load_robot("rx200").unwrap());
        let sleep = model.pose("sleep").unwrap();
        let fake = FakeRx200::start_pty(model, &sleep, None).unwrap();
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("task.lua"), LONG_MOVE_RX200).unwrap();
        let cmd = format!(
            "cd {} && {} run task.lua --robot rx200 --camera none --arm '{}' 2>err.txt",
            dir.path().display(),
            env!("CARGO_BIN_EXE_armlab"),
            fake.url()
        );
        let tmux = Tmux::start(dir.path(), "stops-rx200", &cmd, 100, 30);
        let start = fake.positions()[&1];
        let moved = until(Duration::from_secs(20), || {
            (fake.positions()[&1] - start).abs() > 40
        });
        assert!(moved.is_some(), "{}", tmux.capture());
        tmux.send("C-c");
        let took = waist_still_within(&fake);
        assert!(
            took.is_some(),
            "the waist still moves {STOP_WITHIN:?} after Ctrl-C"
        );
        eprintln!("Ctrl-C: the RX200's waist still {took:?} after");
        tmux.wait_for("Quit armlab?", 5);
    }

    #[test]
    fn each_signal_stops_the_rx200() {
        let model = Arc::new(load_robot("rx200").unwrap());
        let sleep = model.pose("sleep").unwrap();
        for (sig, name) in SIGNALS {
            let fake = FakeRx200::start_pty(model.clone(), &sleep, None).unwrap();
            let dir = tempfile::tempdir().unwrap();
            let mut child = spawn(
                dir.path(),
                LONG_MOVE_RX200,
                &fake.url(),
                &["--robot", "rx200"],
            );
            let start = fake.positions()[&1];
            let moved = until(Duration::from_secs(20), || {
                (fake.positions()[&1] - start).abs() > 40
            });
            assert!(moved.is_some(), "{name}: {}", text(dir.path(), "err.txt"));
            kill(&mut child, sig);
            let took = waist_still_within(&fake);
            assert!(
                took.is_some(),
                "{name}: the waist still moves {STOP_WITHIN:?} after the signal"
            );
            eprintln!("{name}: the RX200's waist still {took:?} after the signal");
            let code = exit_code(&mut child, Duration::from_secs(5));
            let err = text(dir.path(), "err.txt");
            assert_eq!(code, 128 + sig, "{name}: {err}");
            assert!(err.contains("STOP confirmed after"), "{name}: {err}");
            assert!(err.contains("every servo reads still"), "{name}: {err}");
        }
    }

    #[test]
    fn on_the_dashboard_ctrl_c_stops_and_asks_and_a_hangup_stops() {
        if !Tmux::available() {
            eprintln!("SKIPPED: tmux is not installed");
            return;
        }
        for hang_up in [false, true] {
            let dir = tempfile::tempdir().unwrap();
            let fake = fake_lite6();
            std::fs::write(dir.path().join("task.lua"), LONG_MOVE).unwrap();
            let cmd = format!(
                "cd {} && {} run task.lua --camera none --arm '{}' 2>err.txt; echo $? > rc.txt",
                dir.path().display(),
                env!("CARGO_BIN_EXE_armlab"),
                fake.url()
            );
            let mut tmux = Some(Tmux::start(dir.path(), "stops", &cmd, 100, 30));
            let moved = until(Duration::from_secs(20), || {
                fake.state().0 == 1 && fake.joints()[0] > 0.05
            });
            let screen = tmux.as_ref().map(Tmux::capture).unwrap_or_default();
            assert!(moved.is_some(), "{screen}");
            if hang_up {
                // What an SSH connection dropping does: the terminal goes, SIGHUP comes.
                drop(tmux.take());
            } else if let Some(t) = &tmux {
                t.send("C-c");
            }
            let stopped = until(STOP_WITHIN, || fake.state().0 == 4);
            assert!(stopped.is_some(), "hang up {hang_up}: the fake still moves");
            eprintln!("hang up {hang_up}: the Lite 6 stopped {stopped:?} after");
            let rc = dir.path().join("rc.txt");
            if let Some(tmux) = &tmux {
                tmux.wait_for("Quit armlab?", 5);
                tmux.send("y");
                // The shell creates rc.txt before it writes the code into it.
                let written = || std::fs::read_to_string(&rc).is_ok_and(|c| c.ends_with('\n'));
                assert!(until(Duration::from_secs(5), written).is_some());
                let code = std::fs::read_to_string(&rc).unwrap();
                // The task was stopped before its end: 3, as headless.
                assert_eq!(code.trim(), "3", "{}", text(dir.path(), "err.txt"));
                let err = text(dir.path(), "err.txt");
                assert!(err.contains("STOP confirmed after"), "{err}");
            }
        }
    }
}

#[test]
fn record_refuses_to_replace_a_recording_without_overwrite() {
    let dir = tempfile::tempdir().unwrap();
    let record = |extra: &[&str]| {
        let out = common::bin::armlab()
            .args(["record", "take", "--frames", "1"])
            .args(extra)
            .current_dir(dir.path())
            .output();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    assert_eq!(record(&[]).0, Some(0));
    let (code, err) = record(&[]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("holds a recording already") && err.contains("--overwrite"),
        "{err}"
    );
    assert_eq!(record(&["--overwrite"]).0, Some(0));
}

#[test]
fn a_log_flood_is_counted_on_stdout_and_the_last_line_kept() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run(
        dir.path(),
        "for i = 1, 5000 do log.info('line ' .. i) end\nlog.info('the final line')\n",
        &[],
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("line 5000") && out.contains("the final line"));
    // Every line is printed or counted. Whether any are dropped depends on how fast this
    // machine prints (a fast one prints all 5000): the count itself is tested on
    // `runtime::log_book` with every print rhythm.
    let dropped: usize = out
        .lines()
        .filter_map(|l| l.split_once(" log lines dropped"))
        .filter_map(|(head, _)| head.rsplit(' ').next()?.parse::<usize>().ok())
        .sum();
    let printed = out.lines().filter(|l| l.contains(": line ")).count();
    assert!(
        (5000..=5003).contains(&(printed + dropped)),
        "{printed} printed, {dropped} dropped"
    );
}

/// A small filesystem of its own (tmpfs; needs root, else the test says SKIPPED).
struct SmallDisk(std::path::PathBuf);

impl SmallDisk {
    fn mount(at: &std::path::Path, size: &str) -> Option<SmallDisk> {
        std::fs::create_dir_all(at).ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(at)
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| SmallDisk(at.to_path_buf()))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_ends_the_recording_cleanly_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let Some(disk) = SmallDisk::mount(&dir.path().join("small"), "400k") else {
        eprintln!("SKIPPED: cannot mount a tmpfs here (not root?)");
        return;
    };
    let session = disk.0.join("session");
    std::fs::write(
        dir.path().join("task.lua"),
        "for i = 1, 6 do cam.frame(); time.sleep(0.5) end\nlog.info('done')\n",
    )
    .unwrap();
    common::calibrated(&dir.path().join("data"));
    let out = common::bin::armlab()
        .args([
            "run",
            "task.lua",
            "--headless",
            "--speed",
            "max",
            "--record",
        ])
        .arg(&session)
        .args(["--record-fps", "10"])
        .current_dir(dir.path())
        .output();
    let (code, err) = (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("the session is not whole"), "{err}");
    // No temporaries left to keep the disk full.
    let frames = session.join("frames");
    let left: Vec<String> = std::fs::read_dir(&frames)
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}");
    eprintln!("{err}");
}

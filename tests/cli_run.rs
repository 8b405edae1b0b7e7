//! `armlab run` as a student calls it: what the binary prints and the exit code it gives.

mod common;

use std::process::Command;

/// A station folder as one that has had its working volume calibrated: the shared fitted
/// `sag.json` in its data folder (else its first `check` or `event` calibrates it first).
fn calibrated(station: &std::path::Path) {
    std::fs::create_dir_all(station.join("data")).unwrap();
    std::fs::copy(common::fitted_sag(), station.join("data/sag.json")).unwrap();
}

fn run(dir: &std::path::Path, script: &str, args: &[&str]) -> (Option<i32>, String, String) {
    std::fs::write(dir.join("task.lua"), script).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_armlab"))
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
        .output()
        .unwrap();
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
fn a_script_stuck_in_the_pattern_matcher_ends_with_exit_1_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = run(
        dir.path(),
        "local s = string.rep('a', 40) .. 'b'\nstring.find(s, string.rep('a*', 40) .. 'c')\n",
        &[],
    );
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(err.contains("inside a Lua library function"), "{err}");
}

fn armlab(dir: &std::path::Path, home: &std::path::Path, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_armlab"))
        .args(args)
        .current_dir(dir)
        .env("HOME", home)
        .env_remove("XDG_DATA_HOME")
        .env_remove("ARMLAB_ROOT")
        .env_remove("ARMLAB_CONFIG")
        .output()
        .unwrap();
    (
        out.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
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

//! Scripts that try to freeze the station: a loop that catches the watchdog's error, an endless
//! finalizer, a looping xpcall handler, a pattern that backtracks for ages inside C, and a move
//! target whose metamethods call back into the API. Whatever the script does, the e-stop stops
//! the arm within one tick and ends the task; the watchdog's error cannot be caught.

use crate::common;
use armlab::arm::ArmMode;
use armlab::runtime::{Pace, Runtime, TaskStatus};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The freezers, each after starting a long move that it does not wait for.
const FREEZERS: [(&str, &str); 5] = [
    (
        "pcall_watchdog",
        "while true do pcall(function() while true do end end) end",
    ),
    (
        "gc_loop",
        "pcall(setmetatable, {}, {__gc = function() while true do pcall(function() while true do end end) end end})\n\
         collectgarbage()\nwhile true do end",
    ),
    (
        "xpcall_handler",
        "while true do xpcall(error, function() while true do end end) end",
    ),
    (
        "pattern",
        "local s = string.rep('a', 4000)\nwhile true do string.find(s, string.rep('a*', 40) .. 'b') end",
    ),
    (
        "reentrant_index",
        "local q = setmetatable({}, {__index = function(t, k) return arm.joints()[k] end, __len = function() return 6 end})\n\
         while true do pcall(arm.move_j, q) end",
    ),
];

/// A long move is started first (the primitive does not wait), so there is motion to stop.
const PREAMBLE: &str = "arm._move_j({2.5, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.3})\n";

fn script(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(format!("{name}.lua"));
    std::fs::write(&p, format!("{PREAMBLE}{body}\n")).unwrap();
    p
}

fn runtime(script: &Path, watchdog: Duration) -> Runtime {
    common::bare_station(script)
        .pace(Pace::Real(1.0))
        .data_dir(script.parent().unwrap().join("data"))
        .watchdog(watchdog)
        .build()
        .unwrap()
}

/// Runs `path` with a 100 ms watchdog until its task ends or `limit` passes; the runtime and
/// how long it took.
fn run_to_end(path: &Path, limit: Duration) -> (Runtime, Duration) {
    let mut rt = runtime(path, Duration::from_millis(100));
    rt.start();
    let t0 = Instant::now();
    while rt.status().is_running() && t0.elapsed() < limit {
        rt.step();
    }
    (rt, t0.elapsed())
}

/// The log's texts, a line each.
fn log_text(rt: &Runtime) -> String {
    rt.probe()
        .log_lines()
        .iter()
        .map(|l| l.text.clone() + "\n")
        .collect()
}

fn arm_state(rt: &Runtime) -> armlab::arm::ArmState {
    rt.probe().arm_state()
}

#[test]
fn the_estop_stops_the_arm_whatever_the_script_does() {
    let dir = tempfile::tempdir().unwrap();
    for (name, body) in FREEZERS {
        // A watchdog that would take an hour: only the e-stop can end these.
        let path = script(dir.path(), name, body);
        let mut rt = runtime(&path, Duration::from_secs(3600));
        rt.start();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_millis(400) {
            rt.step();
        }
        assert!(
            rt.status().is_running(),
            "{name}: still running before the e-stop: {:?}",
            rt.status()
        );
        assert!(arm_state(&rt).moving, "{name}: the arm moves");
        // The dashboard's key thread and attached clients trip the line from their threads.
        let line = rt.estop_line();
        std::thread::spawn(move || line.trip("e-stop key"))
            .join()
            .unwrap();
        let tripped = Instant::now();
        rt.step();
        let held = arm_state(&rt);
        assert!(
            !held.moving && held.mode == ArmMode::Stopped,
            "{name}: stopped within one tick: {held:?}"
        );
        assert_eq!(
            rt.status(),
            &TaskStatus::Stopped("e-stop key".into()),
            "{name}"
        );
        eprintln!(
            "{name}: task ended {:.1} ms after the e-stop",
            tripped.elapsed().as_secs_f64() * 1e3
        );
        for _ in 0..30 {
            rt.step();
        }
        assert_eq!(
            arm_state(&rt).joints,
            held.joints,
            "{name}: the arm stays put"
        );
        // The station lives on: the task starts again (on a fresh Lua thread if the old one
        // is stuck in C) and can be stopped again.
        rt.start();
        assert!(rt.status().is_running(), "{name}: restarted");
        rt.estop("again");
        assert_eq!(rt.status(), &TaskStatus::Stopped("again".into()), "{name}");
    }
}

#[test]
fn the_watchdog_error_cannot_be_caught() {
    let dir = tempfile::tempdir().unwrap();
    for (name, body) in &FREEZERS[..3] {
        let path = script(dir.path(), name, body);
        let (rt, took) = run_to_end(&path, Duration::from_secs(10));
        match rt.status() {
            TaskStatus::Failed(msg) => assert!(msg.contains("watchdog"), "{name}: {msg}"),
            other => panic!("{name}: expected a watchdog failure, got {other:?}"),
        }
        assert!(took < Duration::from_secs(2), "{name}: took {took:?}");
        assert!(!arm_state(&rt).moving, "{name}: the arm was stopped");
    }
}

#[test]
fn finalizers_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gc.lua");
    std::fs::write(&path, "setmetatable({}, {__gc = function() end})\n").unwrap();
    let (rt, _) = run_to_end(&path, Duration::from_secs(5));
    match rt.status() {
        TaskStatus::Failed(msg) => {
            assert!(msg.contains("gc.lua:1") && msg.contains("__gc"), "{msg}")
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
}

#[test]
fn an_api_call_from_a_metamethod_is_refused_not_deadlocked() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("reenter.lua");
    std::fs::write(
        &path,
        "local q = setmetatable({}, {__index = function(t, k) return arm.joints()[k] end, __len = function() return 6 end})\n\
         local ok, err = pcall(arm.move_j, q)\nassert(not ok)\nlog.info('refused: ' .. tostring(err))\n",
    )
    .unwrap();
    let (rt, _) = run_to_end(&path, Duration::from_secs(5));
    assert_eq!(rt.status(), &TaskStatus::Finished);
    let log = log_text(&rt);
    assert!(log.contains("from inside another one"), "{log}");
}

#[test]
fn hostile_arguments_get_errors_not_crashes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hostile.lua");
    std::fs::write(
        &path,
        r#"
        local function refused(f, ...)
          local ok, r, msg = pcall(f, ...)
          assert(not ok or r == nil, "accepted")
          log.info("refused: " .. tostring(ok and msg or r))
        end
        refused(arm.move_line, {1e308, 0, 100, 3.14159, 0, 0})
        refused(arm.move_line, {250, 0, 100, 3.14159, 0, 0}, {step = 1e-300})
        refused(arm.move_j, setmetatable({}, {__len = function() return 2^62 end}))
        refused(arm.move_j, setmetatable({}, {__len = function() return math.maxinteger end}))
        local a, b = world.load("/etc/passwd")
        log.info("load: " .. tostring(b))
        refused(world.reset, 1, {blocks = 1e10})
        log.info("hello\27[2J\7 there " .. string.rep("x", 100000))
        "#,
    )
    .unwrap();
    let (rt, _) = run_to_end(&path, Duration::from_secs(5));
    let all = log_text(&rt);
    assert_eq!(rt.status(), &TaskStatus::Finished, "{all}");
    assert_eq!(all.matches("refused: ").count(), 5, "{all}");
    assert!(!all.contains("root:"), "no file contents quoted: {all}");
    assert!(all.contains("give a scene name"), "{all}");
    assert!(
        all.contains("\\u{1b}[2J") && !all.contains('\u{1b}'),
        "escaped"
    );
    assert!(all.contains("bytes cut]") || all.len() < 200_000);
}

#[test]
fn a_backtracking_pattern_is_ended_by_the_watchdog_at_its_line() {
    // Lua's own matcher would run this for ever inside one C call; armlab's checks the watchdog.
    let dir = tempfile::tempdir().unwrap();
    let path = script(
        dir.path(),
        "pattern",
        "local s = string.rep('a', 40) .. 'b'\nstring.find(s, string.rep('a*', 40) .. 'c')",
    );
    let (rt, took) = run_to_end(&path, Duration::from_secs(30));
    let log = log_text(&rt);
    match rt.status() {
        armlab::runtime::TaskStatus::Failed(msg) => {
            assert!(
                msg.contains("pattern.lua:3: watchdog: the script ran"),
                "{msg}"
            )
        }
        other => panic!("the backtracking script was not ended: {other:?}\n{log}"),
    }
    eprintln!("ended after {took:?}");
    assert!(
        !arm_state(&rt).moving,
        "the arm still moves after the task failed"
    );
}

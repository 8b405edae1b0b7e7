//! Acceptance tests of the Lua runtime on the simulated arm and a recording fake arm.

use armlab::arm::fake::{Call, RecordingArm};
use armlab::arm::sim::SimArm;
use armlab::arm::{Arm, ArmMode};
use armlab::kin::RobotModel;
use armlab::kin::load::load_robot;
use armlab::runtime::{Event, Runtime, RuntimeOptions, TaskStatus};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn model() -> Arc<RobotModel> {
    Arc::new(load_robot("lite6").unwrap())
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn runtime(script: &Path, arm: Box<dyn Arm>, watch: bool) -> Runtime {
    let mut opts = RuntimeOptions::new(script);
    opts.watch = watch;
    opts.data_dir = script.parent().unwrap().join("data");
    Runtime::new(opts, arm, model()).unwrap_or_else(|e| panic!("load: {e}"))
}

fn sim_arm() -> Box<dyn Arm> {
    let m = model();
    let home = m.pose("home").unwrap();
    Box::new(SimArm::new(m, home))
}

fn log_text(rt: &Runtime) -> String {
    rt.probe()
        .log_lines()
        .iter()
        .map(|l| format!("{} {}: {}\n", l.level.label(), l.source, l.text))
        .collect()
}

#[test]
fn script_moves_through_waypoints_and_reads_fk() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "wp.lua",
        r#"
        local wps = { {0.3, 0.2, 0.6, 0, 0.4, 0}, {-0.4, 0.3, 0.9, 0.2, 0.5, 1.0}, config.robot.poses.home }
        for i, q in ipairs(wps) do
          assert(arm.move_j(q, {speed = 1.5}))
          local now = arm.joints()
          for j = 1, 6 do assert(math.abs(now[j] - q[j]) < 1e-12, "joint " .. j) end
          local a, b = arm.pose(), kin.fk(q)
          assert(a.x == b.x and a.y == b.y and a.z == b.z, "FK differs")
          local d = kin.fk_dh(q)
          assert(kin.distance(a, d) < 1e-9 and kin.rotation_error(a, d) < 1e-9)
          log.info(string.format("waypoint %d at %.3f %.3f %.3f", i, a.x, a.y, a.z))
        end
        "#,
    );
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    let status = rt.run_until_done(120.0, |_| {});
    assert_eq!(status, TaskStatus::Finished, "{}", log_text(&rt));
    assert!(log_text(&rt).contains("waypoint 3"));
}

#[test]
fn rejected_commands_never_reach_the_driver() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "bad.lua",
        r#"
        local function try(f) local ok, err = pcall(f); assert(not ok); log.warn(err) end
        try(function() arm.move_j({0, 0, 5.5, 0, 0, 0}) end)                 -- J3 over its limit
        try(function() arm.move_j({0, 1.5, 1.5, 0, 0.5, 0}) end)             -- tool below the board
        try(function() arm.move_j({0.1, 0.2, 0.5, 0, 0.4, 0}, {speed = 9}) end) -- too fast
        try(function() arm.move_j({0, 0, 0}) end)                            -- wrong length
        assert(arm.move_j({0.1, 0.2, 0.5, 0, 0.4, 0}))                     -- this one is fine
        "#,
    );
    let m = model();
    let fake = RecordingArm::new(m.pose("home").unwrap());
    let calls = fake.calls.clone();
    let mut rt = runtime(&script, Box::new(fake), false);
    rt.start();
    let status = rt.run_until_done(60.0, |_| {});
    let log = log_text(&rt);
    assert_eq!(status, TaskStatus::Finished, "{log}");
    assert!(log.contains("joint 3 (Elbow) = 5.5000 rad"), "{log}");
    assert!(log.contains("below the board"), "{log}");
    assert!(log.contains("speed 9 rad/s is over the limit"), "{log}");
    assert!(
        log.contains("bad.lua:"),
        "messages carry the script line: {log}"
    );
    let moves: Vec<Call> = calls
        .lock()
        .unwrap()
        .iter()
        .filter(|c| matches!(c, Call::Move(..)))
        .cloned()
        .collect();
    assert_eq!(
        moves.len(),
        1,
        "only the good move reached the arm: {moves:?}"
    );
    assert!(matches!(&moves[0], Call::Move(q, _, _) if q == &vec![0.1, 0.2, 0.5, 0.0, 0.4, 0.0]));
}

#[test]
fn busy_loop_is_interrupted_within_the_watchdog_budget() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "spin.lua",
        "log.info('spinning')\nwhile true do end\n",
    );
    let m = model();
    let fake = RecordingArm::new(m.pose("home").unwrap());
    let calls = fake.calls.clone();
    let mut rt = runtime(&script, Box::new(fake), false);
    rt.start();
    let t0 = Instant::now();
    let status = rt.run_until_done(60.0, |_| {});
    let took = t0.elapsed();
    match &status {
        TaskStatus::Failed(msg) => {
            assert!(
                msg.contains("watchdog") && msg.contains("spin.lua:2"),
                "{msg}"
            );
        }
        other => panic!("expected a watchdog failure, got {other:?}"),
    }
    // Budget 100 ms; the hook checks every 1000 instructions. The bound says the watchdog
    // ended it (not the 60 s timeout); a loaded machine may take longer than the budget.
    eprintln!("the watchdog ended the spin after {took:?}");
    assert!(took < Duration::from_secs(2), "took {took:?}");
    assert!(
        calls.lock().unwrap().contains(&Call::Stop),
        "the arm is stopped"
    );
}

#[test]
fn estop_during_a_long_move_halts_within_one_tick() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "long.lua",
        "arm.move_j({2.5, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.3})\nlog.info('should not get here')\n",
    );
    let mut rt = runtime(&script, sim_arm(), false);
    let tx = rt.sender();
    rt.start();
    for _ in 0..100 {
        rt.step();
    }
    assert!(rt.probe().arm_state().moving);
    tx.send(Event::Estop("space pressed".into())).unwrap();
    rt.step();
    let held = rt.probe().arm_state();
    assert!(!held.moving && held.mode == ArmMode::Stopped);
    assert_eq!(rt.status(), &TaskStatus::Stopped("space pressed".into()));
    for _ in 0..50 {
        rt.step();
    }
    assert_eq!(
        rt.probe().arm_state().joints,
        held.joints,
        "the arm stays put"
    );
    assert!(!log_text(&rt).contains("should not get here"));
}

/// Steps the runtime (real time passes for the file watcher) until `done` or 10 s.
fn step_until(rt: &mut Runtime, mut done: impl FnMut(&Runtime) -> bool) {
    let t0 = Instant::now();
    while !done(rt) {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "timed out; log:\n{}",
            log_text(rt)
        );
        rt.step();
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn hot_reload_good_broken_good_and_runtime_errors() {
    let dir = tempfile::tempdir().unwrap();
    let loop_v1 = "while true do log.info('v1 tick') time.sleep(0.05) end\n";
    let script = write(dir.path(), "task.lua", loop_v1);
    let mut rt = runtime(&script, sim_arm(), true);
    rt.start();
    for _ in 0..20 {
        rt.step();
    }
    assert!(rt.status().is_running());

    // Broken save: reported with file:line, the last good version keeps running.
    std::fs::write(&script, "while true do\n  log.info('v2'\nend\n").unwrap();
    step_until(&mut rt, |rt| rt.last_error().is_some());
    let err = rt.last_error().unwrap().to_string();
    assert!(err.contains("task.lua:3"), "{err}");
    assert_eq!(rt.generation(), 1);
    assert!(rt.status().is_running(), "the old version still runs");
    let before = log_text(&rt).matches("v1 tick").count();
    for _ in 0..20 {
        rt.step();
    }
    assert!(log_text(&rt).matches("v1 tick").count() > before);

    // Good save: loaded, but the running task goes on with version 1 until a restart.
    std::fs::write(
        &script,
        "log.info('v3 running')\nlocal t = nil\nreturn t.field\n",
    )
    .unwrap();
    step_until(&mut rt, |rt| log_text(rt).contains("version 2 loaded"));
    assert_eq!(rt.generation(), 1);
    assert!(rt.status().is_running() && rt.changed_on_disk());
    assert!(rt.last_error().is_none(), "the good save clears the error");
    let before = log_text(&rt).matches("v1 tick").count();
    for _ in 0..20 {
        rt.step();
    }
    assert!(log_text(&rt).matches("v1 tick").count() > before);
    assert!(
        !log_text(&rt).contains("v3 running"),
        "saving never starts the task"
    );

    // A runtime error in the new version fails the task, not the host: `r` restarts the task
    // with the waiting version.
    rt.start();
    assert_eq!(rt.generation(), 2);
    let status = rt.run_until_done(10.0, |_| {});
    match status {
        TaskStatus::Failed(msg) => assert!(msg.contains("task.lua:3"), "{msg}"),
        other => panic!("expected a failure, got {other:?}"),
    }

    // And a good version after that runs on restart.
    std::fs::write(&script, "log.info('v4 ok')\n").unwrap();
    step_until(&mut rt, |rt| rt.generation() == 3);
    rt.start();
    assert_eq!(rt.run_until_done(10.0, |_| {}), TaskStatus::Finished);
    assert!(log_text(&rt).contains("v4 ok"));
}

/// A broken save and then the file as it was: no new version, the error gone, the task
/// never stopped. A save of a newer version while a task carries a block: the task goes on
/// with its version (the block stays in the gripper) until `r`.
#[test]
fn a_save_of_the_same_bytes_is_no_new_version_and_a_save_never_stops_the_task() {
    let dir = tempfile::tempdir().unwrap();
    let v1 = "while true do log.info('v1 tick') time.sleep(0.05) end\n";
    let script = write(dir.path(), "task.lua", v1);
    let mut rt = runtime(&script, sim_arm(), true);
    rt.start();
    for _ in 0..20 {
        rt.step();
    }
    std::fs::write(&script, "while true do\n").unwrap();
    step_until(&mut rt, |rt| rt.last_error().is_some());
    std::fs::write(&script, v1).unwrap();
    step_until(&mut rt, |rt| rt.last_error().is_none());
    assert!(
        log_text(&rt).contains("the script is back to version 1 as loaded"),
        "{}",
        log_text(&rt)
    );
    assert_eq!(rt.generation(), 1);
    assert!(rt.status().is_running() && !rt.changed_on_disk());
    // The same bytes saved again (an editor's "save" with no change): nothing at all.
    let lines = log_text(&rt).lines().count();
    std::fs::write(&script, v1).unwrap();
    for _ in 0..40 {
        rt.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    let said: Vec<String> = log_text(&rt)
        .lines()
        .skip(lines)
        .filter(|l| !l.contains("v1 tick"))
        .map(str::to_string)
        .collect();
    assert!(said.is_empty(), "{said:?}");
    assert_eq!(rt.generation(), 1);
    assert!(rt.status().is_running());
}

#[test]
fn reload_watches_required_modules() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "helper.lua", "return { value = 1 }\n");
    let script = write(
        dir.path(),
        "main.lua",
        "local h = require('helper')\nlog.info('value', h.value)\n",
    );
    let mut rt = runtime(&script, sim_arm(), true);
    std::fs::write(dir.path().join("helper.lua"), "return { value = \n").unwrap();
    step_until(&mut rt, |rt| rt.last_error().is_some());
    assert!(
        rt.last_error().unwrap().contains("helper.lua"),
        "{:?}",
        rt.last_error()
    );
    std::fs::write(dir.path().join("helper.lua"), "return { value = 2 }\n").unwrap();
    step_until(&mut rt, |rt| rt.generation() == 2);
    rt.start();
    assert_eq!(rt.run_until_done(10.0, |_| {}), TaskStatus::Finished);
    assert!(log_text(&rt).contains("value 2"));
}

#[test]
fn sandbox_has_no_processes_files_or_binary_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "sb.lua",
        r#"
        assert(os == nil or os.execute == nil, "os.execute is reachable")
        assert(io == nil or io.popen == nil, "io.popen is reachable")
        assert(debug == nil and loadfile == nil and dofile == nil and package == nil)
        assert(string.dump == nil)
        assert(load("return 40 + 2")() == 42)
        local ok, err = pcall(require, "../../etc/passwd")
        assert(not ok and tostring(err):find("dotted identifiers"))
        local ok2 = pcall(function() config.robot.name = "ur5" end)
        assert(not ok2, "config is read-only")
        local saved, serr = pcall(data.save, "../escape", {1})
        assert(not saved and tostring(serr):find("plain file name"))
        "#,
    );
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    let status = rt.run_until_done(10.0, |_| {});
    assert_eq!(status, TaskStatus::Finished, "{}", log_text(&rt));
}

#[test]
fn memory_limit_stops_a_runaway_script() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "mem.lua",
        "local t = {}\nlocal i = 0\nwhile true do i = i + 1; t[i] = string.rep('x', 1 << 16) .. i; if i % 64 == 0 then time.sleep(0) end end\n",
    );
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    match rt.run_until_done(1e6, |_| {}) {
        TaskStatus::Failed(msg) => assert!(msg.contains("memory"), "{msg}"),
        other => panic!("expected an out-of-memory failure, got {other:?}"),
    }
}

#[test]
fn same_script_same_trajectory_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "det.lua",
        "for i = 1, 3 do arm.move_j({0.2 * i, 0.2, 0.6, 0.1 * i, 0.4, -0.3 * i}, {speed = 0.8}) arm.close_gripper() arm.open_gripper() end\n",
    );
    let trace = || {
        let mut rt = runtime(&script, sim_arm(), false);
        rt.start();
        let mut samples: Vec<u64> = Vec::new();
        rt.run_until_done(100.0, |rt| {
            samples.extend(rt.probe().arm_state().joints.iter().map(|v| v.to_bits()));
        });
        samples
    };
    let a = trace();
    assert!(a.len() > 1000);
    assert_eq!(a, trace());
}

#[test]
fn move_to_and_move_line() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "cart.lua",
        r#"
        local down = math.pi
        assert(arm.move_to({250, 50, 60, down, 0, 0}))
        local p = arm.pose()
        assert(math.abs(p.x - 250) < 1e-6 and math.abs(p.y - 50) < 1e-6 and math.abs(p.z - 60) < 1e-6)
        assert(arm.move_line({250, -100, 60, down, 0, 0}, {step = 5, speed = 100}))
        p = arm.pose()
        assert(math.abs(p.y + 100) < 1e-6, "line end")
        -- A line that turns the gripper half round about the vertical (yaw π): the same
        -- gripper pointing down, written as nalgebra's iterative quaternion fit got wrong.
        assert(arm.move_line({250, -50, 60, down, 0, math.pi}, {step = 5, speed = 100}))
        p = arm.pose()
        assert(math.abs(p.y + 50) < 1e-6 and math.abs(math.abs(p.yaw) - math.pi) < 1e-6, "half-turn line end")
        local ok, err = arm.move_to({900, 0, 100, down, 0, 0})
        assert(not ok and err:find("out of reach"), err)
        log.info("done")
        "#,
    );
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    let status = rt.run_until_done(120.0, |_| {});
    assert_eq!(status, TaskStatus::Finished, "{}", log_text(&rt));
}

#[test]
fn teach_blocks_commanded_motion_and_moves_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "teach.lua",
        r#"
        arm.teach(true)
        assert(arm.state().mode == "teach")
        arm.set_joints({0.5, 0.1, 0.4, 0, 0.3, 0})
        local ok = pcall(arm.move_j, {0, 0, 0.5, 0, 0, 0})
        assert(not ok, "motion is refused in teach mode")
        arm.teach(false)
        assert(arm.move_j({0, 0.2, 0.5, 0, 0.3, 0}))
        "#,
    );
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    assert_eq!(
        rt.run_until_done(60.0, |_| {}),
        TaskStatus::Finished,
        "{}",
        log_text(&rt)
    );
}

#[test]
fn api_is_fully_described_by_the_stubs() {
    let stubs = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/types/armlab.lua"
    ))
    .unwrap();
    assert!(stubs.starts_with("---@meta"));
    let dir = tempfile::tempdir().unwrap();
    // The script lists every function of every API table into a data file.
    let tables = armlab::script::api::TABLES
        .map(|t| format!("\"{t}\""))
        .join(", ");
    let script = write(
        dir.path(),
        "list.lua",
        &format!(
            r#"
            local names = {{}}
            for _, t in ipairs({{ {tables} }}) do
              for k, v in pairs(_G[t]) do
                if type(v) == "function" and k:sub(1, 1) ~= "_" then names[#names + 1] = t .. "." .. k end
              end
            end
            table.sort(names)
            data.save("api", names)
            "#
        ),
    );
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    assert_eq!(
        rt.run_until_done(10.0, |_| {}),
        TaskStatus::Finished,
        "{}",
        log_text(&rt)
    );
    let text = std::fs::read_to_string(dir.path().join("data/api.json")).unwrap();
    let names: Vec<String> = serde_json::from_str(&text).unwrap();
    assert!(names.len() > 25, "{names:?}");
    let missing: Vec<&String> = names
        .iter()
        .filter(|n| !stubs.contains(&format!("function {n}(")))
        .collect();
    assert!(
        missing.is_empty(),
        "functions without a stub in scripts/types/armlab.lua: {missing:?}"
    );
}

#[test]
fn data_round_trip_json_and_toml() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "data.lua",
        r#"
        assert(data.save("wp", {name = "a", q = {0.1, 0.2}}))
        local t = assert(data.load("wp"))
        assert(t.name == "a" and t.q[2] == 0.2)
        assert(data.save("cal.toml", {fx = 925.5, note = "hi"}))
        local c = assert(data.load("cal.toml"))
        assert(c.fx == 925.5)
        local none, err = data.load("missing")
        assert(none == nil and err:find("cannot read"))
        assert(data.exists("wp") and not data.exists("missing"))
        "#,
    );
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    assert_eq!(
        rt.run_until_done(10.0, |_| {}),
        TaskStatus::Finished,
        "{}",
        log_text(&rt)
    );
}

#[test]
fn rx200_runs_from_its_config() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "rx.lua",
        r#"
        assert(#arm.joints() == 5 and config.robot.name == "rx200")
        assert(arm.move_j({0.5, -0.3, 0.4, 0.6, 0.2}, {speed = 0.8}))
        local p = arm.pose()
        local f = kin.fk({0.5, -0.3, 0.4, 0.6, 0.2})
        assert(kin.distance(p, f) == 0)
        assert(arm.home())
        "#,
    );
    let m = Arc::new(load_robot("rx200").unwrap());
    let arm = SimArm::new(m.clone(), m.pose("sleep").unwrap());
    let mut opts = RuntimeOptions::new(&script);
    opts.watch = false;
    let mut rt = Runtime::new(opts, Box::new(arm), m).unwrap();
    rt.start();
    assert_eq!(
        rt.run_until_done(60.0, |_| {}),
        TaskStatus::Finished,
        "{}",
        log_text(&rt)
    );
}

#[test]
fn an_empty_save_is_not_a_new_version_and_the_running_task_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "task.lua",
        "while true do log.info('v1 tick') time.sleep(0.05) end\n",
    );
    let mut rt = runtime(&script, sim_arm(), true);
    rt.start();
    for _ in 0..20 {
        rt.step();
    }
    std::fs::write(&script, "  \n\n").unwrap();
    step_until(&mut rt, |rt| rt.last_error().is_some());
    let err = rt.last_error().unwrap().to_string();
    assert!(err.contains("task.lua is empty"), "{err}");
    assert_eq!(rt.generation(), 1, "an empty file counted as a version");
    assert!(rt.status().is_running(), "the running task was stopped");
}

fn failure_of(body: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let script = write(dir.path(), "bad.lua", body);
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    match rt.run_until_done(10.0, |_| {}) {
        TaskStatus::Failed(msg) => msg,
        other => panic!("{body}: expected a failure, got {other:?}"),
    }
}

#[test]
fn error_values_that_are_not_messages_are_described_with_their_line() {
    let msg = failure_of("log.info('x')\nerror({ code = 3 })\n");
    assert!(
        msg.contains("bad.lua:2")
            && msg.contains("whose value is a table")
            && msg.contains("give error() a string"),
        "{msg}"
    );
    let msg = failure_of("error()\n");
    assert!(msg.contains("whose value is nil"), "{msg}");
    let msg = failure_of("error(true)\n");
    assert!(msg.contains("whose value is a boolean"), "{msg}");
    // A real message is left as it is.
    let msg = failure_of("error('the board is not in view')\n");
    assert!(
        msg.ends_with("bad.lua:1: the board is not in view"),
        "{msg}"
    );
}

#[test]
fn a_wrong_argument_names_the_function_the_argument_and_the_line() {
    let msg = failure_of("\nkin.distance({1, 2, 3})\n");
    assert!(msg.contains("bad.lua:2:"), "{msg}");
    let msg = failure_of("\n\ntime.sleep('soon')\n");
    assert!(
        msg.contains("bad.lua:3:")
            && msg.contains("time.sleep got the string \"soon\": give the seconds as a number"),
        "{msg}"
    );
    // A number in a string is a string too (Lua would turn "1" into 1).
    let msg = failure_of("time.sleep('1')\n");
    assert!(
        msg.contains("bad.lua:1: time.sleep got the string \"1\""),
        "{msg}"
    );
    // A typo in an API name, at the student's line, with the name meant.
    let msg = failure_of("\narm.move_too({0, 0, 0, 0, 0, 0})\n");
    assert!(
        msg.contains("bad.lua:2: arm.move_too does not exist: did you mean arm.move_to?"),
        "{msg}"
    );
    // A misspelt config key is the same kind of error; what a robot may lack reads as nil.
    let msg = failure_of("\nlog.info(config.workcell.cubes.larg)\n");
    assert!(
        msg.contains("bad.lua:2: config.workcell.cubes.larg does not exist: did you mean config.workcell.cubes.large? (config.workcell.cubes has large, small, threshold)"),
        "{msg}"
    );
    let msg = failure_of(
        "assert(config.robot.gripper and config.robot.poses.nothing == nil)\nlog.info(config.robot.limits[1].maxx)\n",
    );
    assert!(
        msg.contains("bad.lua:2: config.robot.limits[1].maxx does not exist: did you mean config.robot.limits[1].max?"),
        "{msg}"
    );
    // The motion library checks its arguments and blames the student's line, not its own.
    let msg =
        failure_of("local motion = require('motion')\nmotion.pick_and_place('red', 250, 0, 0)\n");
    assert!(
        msg.contains("bad.lua:2: motion.pick_and_place: give a block from vision.blocks()")
            && msg.contains("got the string \"red\""),
        "{msg}"
    );
    // A pose one value short says how many it has and needs.
    let msg = failure_of("arm.move_to({250, 0, 100, math.pi, 0})\n");
    assert!(msg.contains("the pose has 5 values, it needs 6"), "{msg}");
    // Joints in degrees: the hint, with the number as written; a target below the board names
    // the target's own z.
    let msg = failure_of("assert(arm.move_j({90, 0, 0, 0, 0, 0}))\n");
    assert!(
        msg.contains("= 90.0000 rad") && msg.contains("math.rad(90) if you meant degrees"),
        "{msg}"
    );
    let msg = failure_of("assert(arm.move_to({250, 0, -20, math.pi, 0, 0}))\n");
    assert!(
        msg.contains("target: the tool point would be at z = -20.0 mm"),
        "{msg}"
    );
    let msg = failure_of("dash.key(nil, 'label', function() end)\n");
    assert!(
        msg.contains("bad.lua:1:") && msg.contains("key: argument 1 must be a string, got nil"),
        "{msg}"
    );
}

#[test]
fn script_data_the_station_copies_is_bounded_with_errors_naming_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "big.lua",
        r#"
        local big = string.rep("x", 1024 * 1024)
        local function refused(f, ...)
          local ok, err = pcall(f, ...)
          assert(not ok, "accepted")
          return tostring(err)
        end
        local e = refused(dash.set, "a", big)
        assert(e:find("at most 1024", 1, true), e)
        for i = 1, 64 do dash.set("n" .. i, i) end
        dash.set("n1", "an old name takes a new value")
        e = refused(dash.set, "one more", 1)
        assert(e:find("at most 64", 1, true), e)
        e = refused(dash.key, "x", big, function() end)
        assert(e:find("label", 1, true), e)
        e = refused(check.criterion, big, true, "1", "2")
        assert(e:find("at most 1024", 1, true), e)
        local row = {}
        for i = 1, 1024 do row[i] = string.rep("y", 1023) end
        local tables = 0
        e = refused(function()
          for i = 1, 100 do check.table("t" .. i, {"a"}, {row}); tables = i end
        end)
        assert(tables == 16 and e:find("report fewer rows", 1, true), tables .. ": " .. e)
        for i = 1, 3000 do log.info(big) end
        log.info("the last line")
        "#,
    );
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    let status = rt.run_until_done(120.0, |_| {});
    assert_eq!(status, TaskStatus::Finished, "{}", log_text(&rt));
    let snap = rt.snapshot();
    assert_eq!(snap.script_values.len(), 64);
    let json = serde_json::to_string(&snap).unwrap();
    assert!(
        json.len() < 4 * 1024 * 1024,
        "a snapshot of {} bytes",
        json.len()
    );
    assert!(log_text(&rt).contains("the last line"));
}

#[test]
fn a_task_whose_save_was_not_written_does_not_end_as_finished() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "save.lua",
        r#"
        -- The script ignores the error, as a careless one does.
        data.save("report.json", {ok = true})
        log.info("carried on")
        "#,
    );
    // A folder where the file should go: the write fails (as on a full disk, for root too).
    std::fs::create_dir_all(dir.path().join("data/report.json")).unwrap();
    let mut rt = runtime(&script, sim_arm(), false);
    rt.start();
    match rt.run_until_done(60.0, |_| {}) {
        TaskStatus::Failed(msg) => {
            assert!(
                msg.contains("were not written") && msg.contains("report.json"),
                "{msg}"
            )
        }
        other => panic!("{other:?}: {}", log_text(&rt)),
    }
    assert!(log_text(&rt).contains("not saved: cannot write"));
}

#[test]
fn a_require_cycle_is_named() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "ping.lua",
        "local pong = require('pong')\nreturn {}\n",
    );
    write(
        dir.path(),
        "pong.lua",
        "local ping = require('ping')\nreturn {}\n",
    );
    let script = write(dir.path(), "main.lua", "local ping = require('ping')\n");
    let mut opts = RuntimeOptions::new(&script);
    opts.watch = false;
    opts.data_dir = dir.path().join("data");
    let msg = match Runtime::new(opts, sim_arm(), model()) {
        Err(e) => e.message,
        Ok(mut rt) => {
            rt.start();
            match rt.run_until_done(10.0, |_| {}) {
                TaskStatus::Failed(m) => m,
                other => panic!("{other:?}"),
            }
        }
    };
    assert!(msg.contains("a cycle (ping → pong → ping)"), "{msg}");
}

/// The moves that reached the fake arm.
fn moves_of(calls: &std::sync::Mutex<Vec<Call>>) -> usize {
    calls
        .lock()
        .unwrap()
        .iter()
        .filter(|c| matches!(c, Call::Move(..)))
        .count()
}

#[test]
fn an_error_objects_tostring_cannot_move_the_arm_after_the_task_failed() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "task.lua",
        "error(setmetatable({}, {__tostring = function()\n\
           arm.move_j({0.5, 0.2, 0.5, 0, 0.4, 0})\n\
           return 'boom'\n\
         end}))\n",
    );
    let m = model();
    let fake = RecordingArm::new(m.pose("home").unwrap());
    let calls = fake.calls.clone();
    let mut rt = runtime(&script, Box::new(fake), false);
    rt.start();
    let status = rt.run_until_done(10.0, |_| {});
    let TaskStatus::Failed(msg) = &status else {
        panic!("{status:?}")
    };
    // The __tostring ran (as the error was turned into a message) and its move was refused.
    assert!(
        msg.contains("arm.move_j moves the arm or waits, so only the task itself may call it"),
        "{msg}"
    );
    assert_eq!(moves_of(&calls), 0, "no MOVE after the task failed");
}

#[test]
fn a_key_handler_may_not_move_the_arm_nor_resume_the_task() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "task.lua",
        r#"
        local co = coroutine.running()
        dash.key("m", "move", function() arm.move_j({0.5, 0.2, 0.5, 0, 0.4, 0}) end)
        dash.key("x", "resume", function() coroutine.resume(co, true) end)
        dash.key("j", "jog", function() arm.jog({0.1, 0, 0, 0, 0, 0}) end)
        assert(arm.move_j({1.2, 0.2, 0.5, 0, 0.4, 0}, {speed = 0.3}))
        log.info("move_j returned; moving=" .. tostring(arm.state().moving))
        -- Inside a coroutine of the script's own, nothing would wait for the motion.
        local ok, err = pcall(coroutine.wrap(function() return arm.move_j({0, 0.2, 0.5, 0, 0.4, 0}) end))
        log.info("in a coroutine: " .. tostring(ok) .. " " .. tostring(err))
        "#,
    );
    let mut rt = runtime(&script, sim_arm(), false);
    let tx = rt.sender();
    rt.start();
    step_until(&mut rt, |rt| rt.probe().arm_state().moving);
    for key in ["m", "x", "j"] {
        tx.send(Event::Action(armlab::runtime::Action::ScriptKey {
            key: key.into(),
        }))
        .unwrap();
    }
    let status = rt.run_until_done(60.0, |_| {});
    let log = log_text(&rt);
    assert_eq!(status, TaskStatus::Finished, "{log}");
    for call in ["arm.move_j", "arm.jog"] {
        assert!(
            log.contains(&format!(
                "{call} moves the arm or waits, so only the task itself may call it"
            )),
            "{call}: {log}"
        );
    }
    assert!(
        log.contains("coroutine.resume: this is the task's own coroutine"),
        "{log}"
    );
    assert!(log.contains("move_j returned; moving=false"), "{log}");
    assert!(log.contains("in a coroutine: false"), "{log}");
    let q = rt.probe().arm_state().joints;
    assert!((q[0] - 1.2).abs() < 1e-3, "only the task's move ran: {q:?}");
}

//! Hot reload as a student meets it: a save never stops the running task, the same bytes are no
//! new version, and a restart while the gripper holds a piece asks first.

use crate::common;
use armlab::runtime::{Action, Runtime, TaskStatus};
use armlab::sim::noise::NoiseModel;
use armlab::sim::world::Piece;
use std::time::{Duration, Instant};

/// Steps the runtime until `done` (10 s of wall time at most).
fn step_until(rt: &mut Runtime, what: &str, done: impl Fn(&Runtime) -> bool) {
    let t0 = Instant::now();
    while !done(rt) {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "timed out waiting for {what}; log:\n{}",
            common::log_of(rt)
        );
        rt.step();
    }
}

const CARRY_V1: &str = r#"
local motion = require("motion")
local b = world.blocks()[1]
assert(motion.pick({ x = b.x, y = b.y, z = b.z, yaw = b.yaw, size = b.size }))
assert(motion.rise(150))
log.info("carrying")
while true do time.sleep(0.05) end
"#;

/// A student saves a fix while the task carries a block: the task goes on with its version
/// and the block stays in the gripper; `r` asks first (a restarted task may open the gripper
/// and drop it), and a second `r` restarts with the new version.
#[test]
fn a_save_while_a_block_is_carried_leaves_it_in_the_gripper_and_r_asks_first() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("carry.lua");
    std::fs::write(&script, CARRY_V1).unwrap();
    let red = armlab::config::pieces::Colour::Red;
    let pieces = vec![Piece::cube(red, 38.0, [250.0, 0.0, 0.0], 0.2)];
    let (mut rt, world) = common::sim_station(
        &script,
        &dir.path().join("data"),
        pieces,
        NoiseModel::default_with_seed(3),
        2,
        &[],
    );
    rt.start();
    step_until(&mut rt, "the carry", |rt| {
        common::log_of(rt).contains("carrying")
    });
    let held = || world.lock().unwrap().held();
    assert!(held().is_some());
    std::fs::write(&script, "log.info('v2 started')\n").unwrap();
    rt.reload();
    assert!(
        common::log_of(&rt).contains("version 2 loaded; the task goes on with version 1"),
        "{}",
        common::log_of(&rt)
    );
    for _ in 0..50 {
        rt.step();
    }
    assert!(rt.status().is_running() && held().is_some());
    assert_eq!(rt.generation(), 1);
    assert!(rt.snapshot().changed_on_disk);
    // The first r asks: nothing restarts, the block stays where it is.
    rt.apply(Action::Restart);
    let log = common::log_of(&rt);
    assert!(
        log.contains("the gripper holds") && log.contains("press r again within 5 s"),
        "{log}"
    );
    for _ in 0..20 {
        rt.step();
    }
    assert!(rt.status().is_running() && held().is_some() && rt.generation() == 1);
    // The second restarts, with the version saved.
    rt.apply(Action::Restart);
    assert_eq!(rt.generation(), 2);
    assert_eq!(rt.run_until_done(10.0, |_| {}), TaskStatus::Finished);
    assert!(common::log_of(&rt).contains("v2 started"));
}

//! Pick-and-place on the simulator with vision in the loop (Checkpoint 3): scripts/lib/motion.lua
//! against the simulated world's ground truth.

use crate::common;

use armlab::runtime::TaskStatus;
use armlab::sim::noise::NoiseModel;
use armlab::sim::world::{Piece, World};
use std::sync::{Arc, Mutex};

fn cube(colour: &str, size: f64, x: f64, y: f64) -> Piece {
    let colour = armlab::config::pieces::Colour::parse(colour).unwrap();
    Piece::cube(colour, size, [x, y, 0.0], 0.35)
}

/// Runs a test script on a simulated station with these pieces; returns the status, the log
/// and the world.
fn run(script: &str, pieces: Vec<Piece>) -> (TaskStatus, String, Arc<Mutex<World>>) {
    run_in(tempfile::tempdir().unwrap(), script, pieces)
}

/// As [`run`], on a station whose working volume was calibrated (the shared `sag.json`): the
/// simulated arm sags up to 6 mm at the far reach, and without the model a block set down
/// there with the library's 1.5 mm of clearance meets the board.
fn run_calibrated(script: &str, pieces: Vec<Piece>) -> (TaskStatus, String, Arc<Mutex<World>>) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(common::fitted_sag(), dir.path().join("sag.json")).unwrap();
    run_in(dir, script, pieces)
}

fn run_in(
    dir: tempfile::TempDir,
    script: &str,
    pieces: Vec<Piece>,
) -> (TaskStatus, String, Arc<Mutex<World>>) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/scripts")
        .join(script);
    let (mut rt, world) = common::sim_station(
        &path,
        dir.path(),
        pieces,
        NoiseModel::default_with_seed(7),
        2,
        &[],
    );
    rt.start();
    let status = rt.run_until_done(20_000.0, |_| {});
    (status, common::log_of(&rt), world)
}

#[test]
fn fifty_pick_and_place_moves_without_a_collision() {
    let pieces = vec![
        cube("red", 38.0, 250.0, -100.0),
        cube("blue", 25.0, 300.0, 100.0),
        cube("green", 38.0, 200.0, 150.0),
        cube("yellow", 25.0, 200.0, -200.0),
    ];
    let (status, log, world) = run_calibrated("pick_place_50.lua", pieces);
    assert_eq!(status, TaskStatus::Finished, "{log}");
    assert!(
        log.contains("pick-and-place moves done: 50, collisions: 0"),
        "{log}"
    );
    assert_eq!(world.lock().unwrap().collisions(), 0);
}

#[test]
fn five_large_blocks_stack_five_high() {
    let pieces = vec![
        cube("red", 38.0, 200.0, -150.0),
        cube("blue", 38.0, 300.0, 120.0),
        cube("green", 38.0, 200.0, 150.0),
        cube("yellow", 38.0, 320.0, -120.0),
        cube("purple", 38.0, 180.0, 0.0),
    ];
    let (status, log, world) = run("stack_five.lua", pieces);
    assert_eq!(status, TaskStatus::Finished, "{log}");
    let w = world.lock().unwrap();
    let mut tops: Vec<f64> = w.pieces().iter().map(|p| p.top()).collect();
    tops.sort_by(f64::total_cmp);
    assert_eq!(tops, vec![38.0, 76.0, 114.0, 152.0, 190.0], "{log}");
    for p in w.pieces() {
        assert!(
            (p.base[0] - 250.0).abs() < 3.0 && p.base[1].abs() < 3.0,
            "{p:?}"
        );
    }
}

#[test]
fn blocks_in_a_region_and_the_debug_pictures() {
    let pieces = vec![
        cube("red", 38.0, 250.0, -100.0),
        cube("blue", 25.0, 300.0, 100.0),
    ];
    let (status, log, _) = run("vision_debug.lua", pieces);
    assert_eq!(status, TaskStatus::Finished, "{log}");
    assert!(log.contains("region and debug ok"), "{log}");
}

#[test]
fn an_unreachable_target_is_refused_before_the_arm_moves() {
    let (status, log, _) = run("unreachable.lua", Vec::new());
    assert_eq!(status, TaskStatus::Finished, "{log}");
}

#[test]
fn a_destination_without_room_is_refused_and_a_free_turn_is_taken() {
    let pieces = vec![
        Piece::cube(
            armlab::config::pieces::Colour::Red,
            38.0,
            [300.0, -100.0, 0.0],
            0.0,
        ),
        Piece::cube(
            armlab::config::pieces::Colour::Blue,
            38.0,
            [250.0, 50.0, 0.0],
            0.0,
        ),
        Piece::cube(
            armlab::config::pieces::Colour::Green,
            25.0,
            [200.0, 150.0, 0.0],
            0.3,
        ),
    ];
    let (status, log, world) = run_calibrated("destination.lua", pieces);
    assert_eq!(status, TaskStatus::Finished, "{log}");
    assert!(log.contains("destination checks ok"), "{log}");
    assert_eq!(world.lock().unwrap().all_collisions(), 0);
}

#[test]
fn the_dashboard_picks_a_seen_block_and_places_it_on_a_cell() {
    use armlab::runtime::Action;
    // A station whose script only calibrates; then the dashboard's b and the pick action.
    let dir = tempfile::tempdir().unwrap();
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/tasks/calibrate.lua");
    let (mut rt, world) = common::sim_station(
        &script,
        dir.path(),
        vec![cube("green", 38.0, 220.0, -120.0)],
        NoiseModel::default_with_seed(3),
        2,
        &[],
    );
    rt.start();
    assert_eq!(rt.run_until_done(60.0, |_| {}), TaskStatus::Finished);
    rt.apply(Action::DetectBlocks);
    let snap = rt.snapshot();
    assert_eq!(snap.blocks.len(), 1, "{:?}", snap.log);
    // Out of reach: refused with the reason, nothing moves.
    let before: Vec<f64> = snap.joints.iter().map(|j| j.q).collect();
    rt.apply(Action::PickPlace {
        block: snap.blocks[0].clone(),
        to: [440.0, 440.0, 0.0],
    });
    let status = rt.run_until_done(60.0, |_| {});
    assert!(
        matches!(&status, TaskStatus::Failed(e) if e.contains("cannot put it there") && e.contains("out of reach")),
        "{status:?}"
    );
    let after: Vec<f64> = rt.snapshot().joints.iter().map(|j| j.q).collect();
    assert_eq!(before, after, "nothing moved");
    // A cell in reach: the block is there afterwards.
    rt.apply(Action::PickPlace {
        block: snap.blocks[0].clone(),
        to: [325.0, 75.0, 0.0],
    });
    let status = rt.run_until_done(200.0, |_| {});
    let log: Vec<String> = rt.snapshot().log.iter().map(|l| l.text.clone()).collect();
    assert_eq!(status, TaskStatus::Finished, "{log:#?}");
    let w = world.lock().unwrap();
    let p = &w.pieces()[0];
    assert!(
        (p.base[0] - 325.0).abs() < 3.0 && (p.base[1] - 75.0).abs() < 3.0,
        "{p:?}"
    );
    assert_eq!(w.collisions(), 0);
}

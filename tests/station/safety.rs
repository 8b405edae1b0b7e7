//! The safety layer against adversarial commands: no accepted joint move lets the tool point
//! leave the board floor or the workspace box by more than the path tolerance anywhere along
//! the way, and a jog is ended before it leaves them.

use armlab::arm::safety::{PATH_TOLERANCE_MM, SafeArm};
use armlab::arm::sim::SimArm;
use armlab::arm::{Arm, ArmMode};
use armlab::kin::load::load_robot;
use armlab::kin::{EndPoint, FkMethod, Joints, RobotModel};
use proptest::prelude::*;
use std::sync::Arc;

fn model() -> Arc<RobotModel> {
    Arc::new(load_robot("lite6").unwrap())
}

/// How far outside the floor and the box the tool point is at `q` (mm, 0 inside).
fn outside(m: &RobotModel, q: &[f64]) -> f64 {
    let p = m.fk(FkMethod::Pox, q, EndPoint::Tool).unwrap().p;
    let w = m.workspace().expect("lite6 has a workspace box");
    let mut worst = (-p.z).max(0.0);
    for k in 0..3 {
        worst = worst.max(w.min[k] - p[k]).max(p[k] - w.max[k]);
    }
    worst
}

/// A joint vector near `home` whose tool point is close to the board (the adversary's aim).
fn near_board(m: &RobotModel, seed: [f64; 6]) -> Vec<f64> {
    let home = m.pose("home").unwrap();
    home.iter()
        .zip(seed)
        .zip(m.limits())
        .map(|((h, s), l)| (h + s).clamp(l.min, l.max))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]
    #[test]
    fn no_accepted_move_leaves_the_floor_or_the_box(
        a in prop::array::uniform6(-1.2f64..1.2),
        b in prop::array::uniform6(-1.2f64..1.2),
    ) {
        let m = model();
        let from = near_board(&m, a);
        let to = near_board(&m, b);
        prop_assume!(outside(&m, &from) == 0.0);
        let start = Joints::from_slice(&from).unwrap();
        let safe = SafeArm::new(Box::new(SimArm::new(m.clone(), start)), m.clone());
        if safe.check_move(&from, &to, 1.0, 5.0).is_ok() {
            // Check the accepted path far more densely than the layer did.
            let n = 20_000;
            let mut q = vec![0.0; 6];
            for k in 0..=n {
                let s = k as f64 / n as f64;
                for i in 0..6 { q[i] = from[i] + (to[i] - from[i]) * s; }
                let out = outside(&m, &q);
                prop_assert!(out <= PATH_TOLERANCE_MM, "{out} mm outside at s = {s}: {from:?} -> {to:?}");
            }
        }
    }
}

#[test]
fn a_jog_is_ended_before_the_tool_reaches_the_board() {
    let m = model();
    let home = m.pose("home").unwrap();
    let mut arm = SafeArm::new(Box::new(SimArm::new(m.clone(), home)), m.clone());
    // Shoulder and elbow down: the tool dives at the board.
    let v = [0.0, 0.8, 0.8, 0.0, 0.0, 0.0];
    arm.jog(&v).expect("the first step is safe");
    let mut t = 0.0;
    let mut lowest = f64::INFINITY;
    for _ in 0..1000 {
        t += 0.01;
        arm.tick(t);
        let q = arm.state().joints;
        let z = m.fk(FkMethod::Pox, &q, EndPoint::Tool).unwrap().p.z;
        lowest = lowest.min(z);
        if arm.state().mode != ArmMode::Jog {
            break;
        }
    }
    assert_ne!(arm.state().mode, ArmMode::Jog, "the jog was ended");
    assert!(lowest >= 0.0, "the tool reached z = {lowest} mm");
    let notes = arm.take_notes();
    assert!(
        notes.iter().any(|n| n.contains("below the board")),
        "{notes:?}"
    );
    // A jog that starts towards the board from right above it is refused at once.
    let q = arm.state().joints;
    let err = arm.jog(&v).unwrap_err().to_string();
    assert!(err.contains("below the board"), "{err}");
    assert_eq!(arm.state().joints, q);
}

#[test]
fn a_position_that_is_not_a_number_plans_nothing() {
    let m = model();
    let home = m.pose("home").unwrap();
    let safe = SafeArm::new(Box::new(SimArm::new(m.clone(), home)), m.clone());
    let mut from = home.as_slice().to_vec();
    from[1] = f64::NAN;
    let err = safe
        .check_move(&from, home.as_slice(), 1.0, 5.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("NaN"), "{err}");
    from[1] = 3e38;
    assert!(safe.check_move(&from, home.as_slice(), 1.0, 5.0).is_err());
}

/// The simulator's board collisions of the gripper (fingers, palm) at commanded joints `q`,
/// jaws open, with the arm sagging as the stock workcell's simulator makes it (`[sim] arm_sag`).
fn board_hits(world: &mut armlab::sim::world::World, m: &RobotModel, q: &[f64]) -> Vec<String> {
    let real = m
        .sag()
        .expect("the Lite 6 config has a [sag]")
        .real_joints(m, q, 0.0);
    let tool = m
        .fk(FkMethod::Pox, real.as_slice(), EndPoint::Tool)
        .unwrap();
    world
        .step(&tool, armlab::arm::GripperState::Open)
        .into_iter()
        .map(|e| e.text())
        .filter(|t| t.contains("the board"))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]
    /// Targets right at the board in every tool orientation: whatever the layer accepts, the
    /// simulator (whose fingers and palm are boxes with 1 mm of slack, on an arm that sags up
    /// to 6 mm as the stock workcell's does) reports no collision with the board anywhere along
    /// the move.
    #[test]
    fn no_accepted_move_puts_the_gripper_into_the_board(
        x in 150.0f64..400.0, y in -250.0f64..250.0, z in 0.0f64..90.0,
        roll in -3.2f64..3.2, pitch in -1.6f64..1.6, yaw in -3.2f64..3.2,
    ) {
        let m = model();
        let home = m.pose("home").unwrap();
        let target = armlab::kin::Pose::from_array([x, y, z, roll, pitch, yaw]).to_frame();
        let Ok(sols) = m.ik(&target, EndPoint::Tool, home.as_slice()) else {
            return Ok(());
        };
        let Some(to) = sols.best().cloned() else { return Ok(()) };
        let safe = SafeArm::new(Box::new(SimArm::new(m.clone(), home)), m.clone());
        if safe.check_move(home.as_slice(), to.as_slice(), 1.0, 5.0).is_err() {
            return Ok(());
        }
        let cubes = armlab::config::workcell::load_workcell("workcell").unwrap().cubes;
        let mut world = armlab::sim::world::World::new(cubes).with_gripper(*m.gripper().unwrap());
        let n = 4_000;
        let mut q = vec![0.0; 6];
        for k in 0..=n {
            let s = k as f64 / n as f64;
            for i in 0..6 { q[i] = home[i] + (to[i] - home[i]) * s; }
            let hits = board_hits(&mut world, &m, &q);
            prop_assert!(hits.is_empty(), "{hits:?} at s = {s} towards {:?}", [x, y, z, roll, pitch, yaw]);
        }
    }
}

#[test]
fn the_reported_finger_and_palm_moves_are_refused_and_crawling_speeds_too() {
    let m = model();
    let home = m.pose("home").unwrap();
    let safe = SafeArm::new(Box::new(SimArm::new(m.clone(), home)), m.clone());
    for (pose, part) in [
        ([300.0, 0.0, 5.0, std::f64::consts::PI, 0.0, 0.0], "finger"),
        (
            [300.0, 0.0, 1.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0],
            "would reach z",
        ),
    ] {
        let target = armlab::kin::Pose::from_array(pose).to_frame();
        let to = m
            .ik(&target, EndPoint::Tool, home.as_slice())
            .unwrap()
            .best()
            .cloned()
            .unwrap();
        let err = safe
            .check_move(home.as_slice(), to.as_slice(), 1.0, 5.0)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains(part) && err.contains("below the board"),
            "{pose:?}: {err}"
        );
    }
    let err = safe
        .check_move(home.as_slice(), home.as_slice(), 1e-300, 5.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("below the least"), "{err}");
}

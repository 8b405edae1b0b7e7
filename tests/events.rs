//! Competition events on the simulator (headless): the score by the published rules from the
//! final world, and the `world` ground truth refused while an event runs.

use std::process::Command;

fn event(args: &[&str]) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_armlab"))
        .arg("event")
        .args(args)
        .args(["--data", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
    )
}

#[test]
fn sort_n_stack_level_1_scores_full_marks_on_ten_seeds() {
    for seed in 1..=10 {
        let (code, out) = event(&["sort_n_stack", "--level", "1", "--seed", &seed.to_string()]);
        assert_eq!(code, 0, "seed {seed}: {out}");
        assert!(
            out.contains("score 100 "),
            "seed {seed}: full marks are 3 × 30 + 10:\n{out}"
        );
    }
}

#[test]
fn pick_n_stack_scores_full_marks_at_every_level() {
    // Full marks: +40 a block, +20 × level for finishing in the 120 s.
    for (level, seeds, full) in [(1, 1..=10, 140), (2, 1..=3, 280), (3, 1..=3, 300)] {
        for seed in seeds {
            let (code, out) = event(&[
                "pick_n_stack",
                "--level",
                &level.to_string(),
                "--seed",
                &seed.to_string(),
            ]);
            assert_eq!(code, 0, "level {level} seed {seed}: {out}");
            assert!(
                out.contains(&format!("score {full} ")),
                "level {level} seed {seed}:\n{out}"
            );
        }
    }
}

#[test]
fn to_the_sky_builds_the_tallest_tower_the_arm_can_reach() {
    for seed in [1, 2] {
        let (code, out) = event(&["to_the_sky", "--seed", &seed.to_string()]);
        assert_eq!(code, 0, "{out}");
        let tallest: usize = out
            .split("the tallest tower the arm can build: ")
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|n| n.parse().ok())
            .expect("the script says how tall");
        assert!(tallest >= 8, "{out}");
        let full = 30 * tallest.min(8) + 50 * tallest.saturating_sub(8);
        assert!(
            out.contains(&format!("score {full} ")),
            "seed {seed}: {full} expected\n{out}"
        );
    }
}

#[test]
fn the_ground_truth_is_refused_while_an_event_runs() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("peek.lua");
    std::fs::write(&script, "local b = world.blocks()\n").unwrap();
    let m = std::sync::Arc::new(armlab::config::arm::load_robot("lite6").unwrap());
    let mut opts = armlab::runtime::RuntimeOptions::new(&script);
    opts.watch = false;
    opts.data_dir = dir.path().to_path_buf();
    let arm = armlab::arm::sim::SimArm::new(m.clone(), m.pose("home").unwrap());
    let mut rt = armlab::runtime::Runtime::new(opts, Box::new(arm), m).unwrap();
    rt.attach_world(std::sync::Arc::new(std::sync::Mutex::new(
        armlab::sim::world::World::new(),
    )));
    rt.station().lock().unwrap().event = Some("to_the_sky".into());
    rt.start();
    match rt.run_until_done(5.0, |_| {}) {
        armlab::runtime::TaskStatus::Failed(e) => {
            assert!(
                e.contains("refused while the event") && e.contains("vision.blocks()"),
                "{e}"
            )
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn unknown_and_unscored_events_say_so() {
    let (code, out) = event(&["stack_em_high"]);
    assert_ne!(code, 0, "{out}");
    let dir = tempfile::tempdir().unwrap();
    let err = Command::new(env!("CARGO_BIN_EXE_armlab"))
        .args([
            "event",
            "line_em_up",
            "--data",
            dir.path().to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&err.stderr).contains("not scored yet"));
}

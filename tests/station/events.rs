//! Competition events on the simulator (headless): every event at every level scores full marks
//! by the published rules from the final world, and the `world` ground truth is refused while
//! an event runs. By default each level runs on one seed (the fast subset); with ARMLAB_FULL=1
//! (as CI runs it) on ten.

use crate::common;

/// `armlab event ARGS` in a fresh data directory: exit code, stdout, stderr.
fn run(args: &[&str]) -> (i32, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let out = common::bin::armlab()
        .arg("event")
        .args(args)
        .args(["--data", dir.path().to_str().unwrap()])
        .arg("--sag")
        .arg(common::fitted_sag())
        .output();
    (out.code(), out.out(), out.err())
}

fn event(args: &[&str]) -> (i32, String) {
    let (code, out, _) = run(args);
    (code, out)
}

/// The seeds each level runs on.
fn seeds() -> Vec<u64> {
    if common::full() {
        (1..=10).collect()
    } else {
        vec![1]
    }
}

/// The number after `key` in the output.
fn number(out: &str, key: &str) -> Option<i64> {
    out.lines()
        .find_map(|l| l.strip_prefix(key))
        .and_then(|t| t.split_whitespace().next())
        .and_then(|n| n.parse().ok())
}

/// Runs `name` at levels 1–3 on the seeds, and wants full marks (and no collision) each time;
/// the score of what the camera sees at the end is printed, and equals the world's where
/// everything ends on the board in sight (Line 'em up). On stacks block detection still reads
/// side walls as faces (issue 16), so there the camera's score is reported, not checked.
fn full_marks_at_every_level(name: &str) {
    for level in 1..=3 {
        for seed in seeds() {
            let (code, out) = event(&[
                name,
                "--level",
                &level.to_string(),
                "--seed",
                &seed.to_string(),
            ]);
            let what = format!("{name} level {level} seed {seed}");
            assert_eq!(code, 0, "{what}: {out}");
            let score = number(&out, "score ").expect("a score");
            let full = number(&out, "full marks ").expect("full marks");
            assert_eq!(score, full, "{what}: full marks\n{out}");
            assert!(!out.contains("collision"), "{what}: no collision\n{out}");
            let seen = number(&out, "camera's score ").expect("the camera's score");
            if name == "line_em_up" {
                assert_eq!(seen, score, "{what}: the camera sees every line\n{out}");
            }
        }
    }
}

#[test]
fn sort_n_stack_scores_full_marks_at_every_level() {
    full_marks_at_every_level("sort_n_stack");
}

#[test]
fn line_em_up_scores_full_marks_at_every_level() {
    full_marks_at_every_level("line_em_up");
}

#[test]
fn stack_em_high_scores_full_marks_at_every_level() {
    full_marks_at_every_level("stack_em_high");
}

#[test]
fn pick_n_stack_scores_full_marks_at_every_level() {
    full_marks_at_every_level("pick_n_stack");
}

#[test]
fn to_the_sky_builds_the_tallest_tower_the_arm_can_reach() {
    for seed in seeds() {
        let (code, out) = event(&["to_the_sky", "--seed", &seed.to_string()]);
        assert_eq!(code, 0, "{out}");
        let tallest: usize = out
            .split("the tallest tower the arm can build: ")
            .nth(1)
            .and_then(|t| t.split(' ').next())
            .and_then(|n| n.parse().ok())
            .expect("the script says how tall");
        // The Lite 6 can place 13 large blocks (494 mm) with a top-down grasp, the last ones
        // coming down from as little as 10 mm above (the book's "Competition events").
        assert_eq!(tallest, 13, "{out}");
        let full = 30 * tallest.min(8) + 50 * tallest.saturating_sub(8);
        assert!(
            out.contains(&format!("score {full} ")),
            "seed {seed}: {full} expected\n{out}"
        );
        assert!(
            !out.contains("collision"),
            "seed {seed}: no collision\n{out}"
        );
    }
}

#[test]
fn the_ground_truth_is_refused_while_an_event_runs() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("peek.lua");
    std::fs::write(&script, "local b = world.blocks()\n").unwrap();
    let mut rt = common::bare_station(&script)
        .world(true)
        .pace(armlab::runtime::Pace::Max)
        .data_dir(dir.path())
        .pieces(armlab::runtime::builder::Pieces::Given(Vec::new()))
        .event("to_the_sky")
        .build()
        .unwrap();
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
fn unknown_events_and_levels_say_so() {
    let (code, _, err) = run(&["free_throw"]);
    assert_ne!(code, 0);
    assert!(
        err.contains("no event free_throw") && err.contains("stack_em_high"),
        "{err}"
    );
    let (code, _, err) = run(&["line_em_up", "--level", "4"]);
    assert_ne!(code, 0);
    assert!(err.contains("levels 1–3, not 4"), "{err}");
}

/// `armlab event --dashboard` in a real terminal (tmux): the event runs on the dashboard, `q`
/// leaves, and the score of the final layout is printed with the time the run took.
#[test]
fn an_event_on_the_dashboard_prints_its_score_after_q() {
    if !common::Tmux::available() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let cmd = format!(
        "{} event sort_n_stack --dashboard --speed max --data {} --sag {}; echo EXITED $?; sleep 30",
        env!("CARGO_BIN_EXE_armlab"),
        dir.path().join("data").display(),
        common::fitted_sag().display()
    );
    let term = common::Tmux::start(dir.path(), "armlab-event", &cmd, 160, 48);
    let screen = term.wait_for("task finished", 60);
    assert!(
        screen.contains("Blocks") && screen.contains("sort_n_stack.lua"),
        "{screen}"
    );
    term.send("q");
    let screen = term.wait_for("EXITED", 10);
    assert!(
        screen.contains("score 100 ") && screen.contains("full marks 100"),
        "{screen}"
    );
    assert!(screen.contains("EXITED 0"), "{screen}");
}

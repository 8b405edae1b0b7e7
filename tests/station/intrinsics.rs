//! Intrinsic calibration on the simulator (Checkpoint 1): a lens with the L515's distortion, a
//! checkerboard in the gripper, scripts/tasks/calibrate_intrinsics.lua, scored against truth.

use crate::common;

use armlab::runtime::{Runtime, TaskStatus};
use armlab::vision::intrinsics::{IntrinsicsFit, distortion_difference_px};

fn station(
    script: &std::path::Path,
    dir: &std::path::Path,
    noise: armlab::sim::noise::NoiseModel,
    samples: usize,
    args: &[(&str, &str)],
) -> Runtime {
    common::sim_station(script, dir, Vec::new(), noise, samples, args).0
}

/// The stock calibration through the binary, as a student runs it (`--speed max`, the default
/// noise): its planned views, outliers left out, the fit scored against the simulated lens.
#[test]
fn the_script_recovers_the_simulated_lens() {
    let dir = common::bin::station_folder();
    let run = common::bin::armlab()
        .args([
            "run",
            "scripts/tasks/calibrate_intrinsics.lua",
            "--headless",
            "--speed",
            "max",
        ])
        .current_dir(dir.path())
        .output();
    let log = run.text();
    assert_eq!(run.code(), 0, "{log}");
    // As every stock script's run (tests/station/stock_binary.rs, which leaves this one here).
    assert!(!log.contains("watchdog"), "a watchdog tripped: {log}");
    let fit = IntrinsicsFit::load(&dir.path().join("data/intrinsics.json"))
        .unwrap()
        .expect("saved");
    let truth = armlab::config::workcell::load_workcell("workcell")
        .unwrap()
        .intrinsics;
    let k = fit.intrinsics;
    let rel = |a: f64, b: f64| 100.0 * (a - b).abs() / b;
    let d = distortion_difference_px(&k, &truth);
    let kept = fit.per_view_px.len() - fit.dropped.len();
    eprintln!(
        "{kept} views kept, {} dropped: fx {:.3}% fy {:.3}% cx {:.3}% cy {:.3}% off; distortion {:?} within {d:.3} px over the whole image; rms {:.3} px",
        fit.dropped.len(),
        rel(k.fx, truth.fx),
        rel(k.fy, truth.fy),
        rel(k.cx, truth.cx),
        rel(k.cy, truth.cy),
        k.dist,
        fit.rms_px
    );
    // The plan's views that show the whole board, outliers gone.
    assert!(kept >= 25, "{log}");
    for i in &fit.dropped {
        assert!(fit.per_view_px[*i] > fit.drop_limit_px, "{log}");
        assert!(
            log.contains(&format!("{} ({:.2} px)", i + 1, fit.per_view_px[*i])),
            "the dropped view {} is said: {log}",
            i + 1
        );
    }
    // Perception issue's target: 0.05 % on each, 0.5 px of distortion over the whole image.
    // Measured (the simulator is deterministic; noise seeds 0, 1, 2 through --seed): fx, fy
    // +0.004–0.013 %, cx +0.035–0.041 %, cy −0.012–+0.004 %, 0.20–0.26 px.
    for (a, b) in [
        (k.fx, truth.fx),
        (k.fy, truth.fy),
        (k.cx, truth.cx),
        (k.cy, truth.cy),
    ] {
        assert!(rel(a, b) < 0.05, "{a} vs {b}\n{log}");
    }
    assert!(d < 0.5, "distortion {d} px\n{log}");
    assert!(fit.rms_px < 0.15, "rms {}", fit.rms_px);

    // A station told to use the saved intrinsics gives frames with them.
    let probe = dir.path().join("probe.lua");
    std::fs::write(&probe, "assert(cam.frame())\n").unwrap();
    let mut rt2 = station(
        &probe,
        &dir.path().join("data"),
        armlab::sim::noise::NoiseModel::OFF,
        2,
        &[],
    );
    let said = rt2.use_saved_intrinsics().unwrap();
    assert!(said.contains("using the saved intrinsics"), "{said}");
    rt2.start();
    assert_eq!(rt2.run_until_done(10.0, |_| {}), TaskStatus::Finished);
    let frame_k = rt2.probe().frame_intrinsics().unwrap();
    assert_eq!(frame_k, fit.intrinsics);
}

#[test]
fn a_board_never_seen_gives_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("none.lua");
    std::fs::write(
        &script,
        r#"
        local ok, why = calib.checkerboard({ cols = 9, rows = 6, square = 25 })
        assert(ok == nil and why.kind == "calibration" and why:find("no 9×6 checkerboard in view"), tostring(why))
        local fit, err = calib.intrinsics()
        assert(fit == nil and err:find("at least 3"), tostring(err))
        log.info("said: " .. why .. " / " .. err)
        "#,
    )
    .unwrap();
    let mut rt = station(
        &script,
        dir.path(),
        armlab::sim::noise::NoiseModel::OFF,
        2,
        &[],
    );
    rt.start();
    let status = rt.run_until_done(30.0, |_| {});
    assert_eq!(status, TaskStatus::Finished, "{}", common::log_of(&rt));
}

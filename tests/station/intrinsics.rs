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

#[test]
fn the_script_recovers_the_simulated_lens() {
    let dir = tempfile::tempdir().unwrap();
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scripts/tasks/calibrate_intrinsics.lua");
    // By default an even half of the script's poses (the views still reach the image's
    // corners); ARMLAB_FULL=1 presents them all.
    let args: &[(&str, &str)] = if common::full() {
        &[]
    } else {
        &[("max_views", "200")]
    };
    let mut rt = station(
        &script,
        dir.path(),
        armlab::sim::noise::NoiseModel::OFF,
        2,
        args,
    );
    rt.start();
    let status = rt.run_until_done(3000.0, |_| {});
    let log = common::log_of(&rt);
    assert_eq!(status, TaskStatus::Finished, "{log}");
    let fit = IntrinsicsFit::load(&dir.path().join("intrinsics.json"))
        .unwrap()
        .expect("saved");
    let truth = armlab::config::workcell::load_workcell("workcell")
        .unwrap()
        .intrinsics;
    let k = fit.intrinsics;
    let rel = |a: f64, b: f64| 100.0 * (a - b).abs() / b;
    let d_all = distortion_difference_px(&k, &truth);
    let d = armlab::vision::intrinsics::distortion_difference_in(&k, &truth, fit.covered_px);
    eprintln!(
        "{} views: fx {:.3}% fy {:.3}% cx {:.3}% cy {:.3}% off; distortion {:?} within {d:.3} px over the {:?} px the views cover ({d_all:.3} px over the whole image); rms {:.3} px",
        fit.per_view_px.len(),
        rel(k.fx, truth.fx),
        rel(k.fy, truth.fy),
        rel(k.cx, truth.cx),
        rel(k.cy, truth.cy),
        k.dist,
        fit.covered_px,
        fit.rms_px
    );
    assert!(fit.per_view_px.len() >= 40, "{log}");
    for (a, b) in [
        (k.fx, truth.fx),
        (k.fy, truth.fy),
        (k.cx, truth.cx),
        (k.cy, truth.cy),
    ] {
        assert!(rel(a, b) < 0.5, "{a} vs {b}\n{log}");
    }
    // The gripper holding the board is in the picture (issue 17): it hides the board in some
    // tilted views, so fewer views reach the image's edges than when the board floated free
    // (0.2 px then; 0.30 px measured now with 188 views).
    assert!(d < 0.35, "distortion {d} px\n{log}");
    assert!(fit.rms_px < 0.3, "rms {}", fit.rms_px);

    // A station told to use the saved intrinsics gives frames with them.
    let probe = dir.path().join("probe.lua");
    std::fs::write(&probe, "assert(cam.frame())\n").unwrap();
    let mut rt2 = station(
        &probe,
        dir.path(),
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

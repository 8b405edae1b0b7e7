//! `armlab check` and `armlab demo` on the simulator, headless: the checkpoint criteria pass
//! and the report is written; the demo sorts the blocks.

use crate::common;

fn armlab(args: &[&str]) -> (i32, String, String) {
    let out = common::bin::armlab().args(args).output();
    (out.code(), out.out(), out.err())
}

#[test]
fn check_all_passes_in_the_simulator_and_writes_the_report() {
    // `armlab check all --sim --report report` in a fresh station folder: the shared station.
    let station = common::checked_station();
    let (code, out, err) = (station.run.code(), station.run.out(), station.run.err());
    let report = station.dir.join("report");
    let data = station.dir.join("data");
    assert_eq!(code, 0, "{out}\n{err}");
    for line in [
        "PASS zero pose",
        "PASS DH and PoX agree (position)",
        "SKIP vendor FK sweep",
        "PASS tags found",
        "PASS pixel → world at the grid",
        "PASS teach and repeat, 5 cycles",
        "PASS IK round trip",
        "PASS blocks found, colour and size",
        "PASS pick and place",
        "PASS 12-pose 3-D accuracy study: 12 of 12 poses",
        "PASS FK error figures",
        "PASS reachability map",
        "PASS confusion matrix figure",
    ] {
        assert!(out.contains(line), "{line}:\n{out}");
    }
    assert!(!out.contains("FAIL"), "{out}");
    // A fresh station on a sagging simulated arm: the working volume is calibrated first, once.
    assert!(
        out.contains("calibrating the working volume first") && data.join("sag.json").is_file(),
        "{out}"
    );
    // Not a terminal: no progress bar in the output.
    assert!(!out.contains('\r'), "{out}");
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(
        md.contains("## cp2") && md.contains("| PASS | zero pose"),
        "{md}"
    );
    // Every figure is a PNG in the report, linked with its caption.
    for f in [
        "cp2_grid.png",
        "cp2_zmap.png",
        "cp2_workspace.png",
        "cp2_fk_error_hist.png",
        "cp2_fk_error_joints.png",
        "cp3_reach.png",
        "cp3_confusion.png",
    ] {
        let bytes = std::fs::read(report.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{f} is a PNG");
        assert!(bytes.len() > 10_000, "{f} has a picture in it");
        assert!(md.contains(&format!("]({f})")), "{f} linked:\n{md}");
    }
    assert!(md.contains("2.8a: the board's grid"), "{md}");
    assert!(md.contains("### 2.8c: the 12-pose study"), "{md}");
    // The raw data, as CSV.
    for (f, rows) in [
        ("cp2_fk.csv", 500),
        ("cp2_3d_study.csv", 12),
        ("cp2_grid.csv", 100),
        ("cp3_confusion.csv", 1),
    ] {
        let text = std::fs::read_to_string(report.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(text.lines().count() > rows, "{f}: {text}");
        assert!(md.contains(&format!("[{f}]({f})")), "{f} listed");
    }
    let study = std::fs::read_to_string(report.join("cp2_3d_study.csv")).unwrap();
    assert!(
        study.starts_with("location,z,sent x") && study.contains(",FK alone error,aimed error"),
        "{study}"
    );
    // The error over the board, before and after, is a figure of the report.
    assert!(
        md.contains("cp2_error_map.png") && report.join("cp2_error_map.png").is_file(),
        "{md}"
    );
    let csv = std::fs::read_to_string(report.join("results.csv")).unwrap();
    assert!(csv.lines().count() > 15, "{csv}");
}

#[test]
fn a_broken_dh_row_fails_cp2() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("config");
    std::fs::create_dir_all(cfg.join("arm")).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    std::fs::copy(root.join("workcell.toml"), cfg.join("workcell.toml")).unwrap();
    std::fs::create_dir_all(cfg.join("scenes")).unwrap();
    // Row 2's a (200 mm) becomes 210 mm in the standard DH table only (it comes first).
    let lite6 = std::fs::read_to_string(root.join("arm/lite6.toml")).unwrap();
    let broken = lite6.replacen("3.141592653589793, 200.0]", "3.141592653589793, 210.0]", 1);
    assert_ne!(broken, lite6, "the DH table's row 2 has a = 200");
    std::fs::write(cfg.join("arm/lite6.toml"), broken).unwrap();
    let data = dir.path().join("data");
    let out = common::bin::armlab()
        .args([
            "check",
            "cp2",
            "--sim",
            // FK only: the camera's criteria (the calibration, the grid, the 3-D study) do not
            // depend on the DH table and cost most of the check's time.
            "--camera",
            "none",
            "--data",
            data.to_str().unwrap(),
            "--sag",
        ])
        .arg(common::fitted_sag())
        .env("ARMLAB_CONFIG", &cfg)
        .output();
    let text = out.out();
    assert_eq!(out.code(), 1, "{text}");
    assert!(text.contains("FAIL DH and PoX agree (position)"), "{text}");
    assert!(
        text.contains("check DH row 2"),
        "the hint points at the broken row: {text}"
    );
}

#[test]
fn demo_headless_sorts_the_blocks_by_size() {
    let dir = tempfile::tempdir().unwrap();
    let (code, out, err) = armlab(&[
        "demo",
        "--headless",
        "--speed",
        "max",
        "--data",
        dir.path().to_str().unwrap(),
        "--sag",
        common::fitted_sag().to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("calibrated from tags"), "{out}");
    assert!(out.contains("0 out of place"), "{out}");
}

#[test]
fn cp2_against_a_calibrated_controller_plots_the_vendor_fk_error() {
    // The fake controller with its joint origins moved by up to 2 mm / 2 mrad, as a real arm's
    // factory calibration moves them: our nominal DH then differs from its FK by millimetres.
    let model = armlab::kin::load::load_robot("lite6").unwrap();
    let calibrated = armlab::cli::fake::perturbed(model.urdf().unwrap(), 2.0, 4);
    let fake = common::fake_lite6(Some(calibrated));
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report");
    let data = dir.path().join("data");
    let url = fake.url();
    let (code, out, err) = armlab(&[
        "check",
        "cp2",
        "--arm",
        &url,
        "--camera",
        "none",
        "--report",
        report.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("PASS vendor FK sweep: max "), "{out}");
    assert!(out.contains("SKIP camera: no camera"), "{out}");
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(
        md.contains("FK position error, our DH against the controller's get_forward_kinematics"),
        "{md}"
    );
    // The CSV holds the controller's errors: millimetres, not floating-point noise.
    let csv = std::fs::read_to_string(report.join("cp2_fk.csv")).unwrap();
    let worst = csv
        .lines()
        .skip(1)
        .filter_map(|l| l.rsplit(',').next()?.parse::<f64>().ok())
        .fold(0.0, f64::max);
    assert!(worst > 0.5 && worst < 20.0, "worst {worst} mm\n{csv}");
    assert!(report.join("cp2_fk_error_joints.png").is_file());
}

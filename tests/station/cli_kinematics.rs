//! The command-line shapes later checks and scripts rely on: fk, ik, sweep.

use crate::common;

fn armlab(args: &[&str]) -> (i32, String, String) {
    let out = common::bin::armlab().args(args).output();
    (out.code(), out.out(), out.err())
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

#[test]
fn fk_json_shape_and_values() {
    let (code, out, err) = armlab(&[
        "fk", "--robot", "lite6", "0", "0", "0", "0", "0", "0", "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    let pose: Vec<f64> = serde_json::from_value(v["pose"].clone()).unwrap();
    assert_eq!(pose.len(), 6);
    assert!((pose[0] - 87.0).abs() < 1e-9 && (pose[2] - 154.2).abs() < 1e-9);
    let t: Vec<Vec<f64>> = serde_json::from_value(v["T"].clone()).unwrap();
    assert_eq!(t.len(), 4);
    assert_eq!(t[3], vec![0.0, 0.0, 0.0, 1.0]);
    assert!(
        out.trim_start().starts_with("{\"pose\""),
        "pose comes first: {out}"
    );
}

#[test]
fn fk_degrees_tool_and_methods() {
    let (code, out, _) = armlab(&[
        "fk", "--robot", "lite6", "0", "9.9", "31.8", "0", "21.9", "0", "--deg", "--json",
    ]);
    assert_eq!(code, 0);
    let p: Vec<f64> = serde_json::from_value(json(&out)["pose"].clone()).unwrap();
    assert!(
        (p[0] - 200.0).abs() < 0.1 && (p[2] - 200.1).abs() < 0.1,
        "{p:?}"
    );
    for method in ["dh", "mdh", "pox"] {
        let (code, out, _) = armlab(&[
            "fk", "--robot", "lite6", "0", "0", "0", "0", "0", "0", "--tool", "--method", method,
            "--json",
        ]);
        assert_eq!(code, 0);
        let p: Vec<f64> = serde_json::from_value(json(&out)["pose"].clone()).unwrap();
        assert!((p[2] - 69.2).abs() < 1e-9, "{method}: {p:?}");
    }
    // A robot given by path works too.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/arm/rx200.toml");
    let (code, out, err) = armlab(&["fk", "--robot", path, "0", "0", "0", "0", "0", "--json"]);
    assert_eq!(code, 0, "{err}");
    let p: Vec<f64> = serde_json::from_value(json(&out)["pose"].clone()).unwrap();
    assert!((p[0] - 408.575).abs() < 1e-9 && (p[2] - 304.57).abs() < 1e-9);
}

#[test]
fn fk_wrong_joint_count_is_a_clear_error() {
    let (code, _, err) = armlab(&["fk", "--robot", "lite6", "0", "0", "0"]);
    assert_ne!(code, 0);
    assert!(err.contains("6 joints") && err.contains("got 3"), "{err}");
}

#[test]
fn fk_stdin_streams_one_object_per_line() {
    let mut input = String::new();
    for k in 0..1000 {
        let a = k as f64 * 0.001;
        input.push_str(&format!("{a} 0.1 0.2 0.3 0.4 {a}\n"));
    }
    input.push_str("0 0 0\n");
    let out = common::bin::armlab()
        .args(["fk", "--robot", "lite6", "--json", "--stdin"])
        .output_with_stdin(input.as_bytes());
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1001);
    for l in &lines[..1000] {
        assert_eq!(json(l)["pose"].as_array().unwrap().len(), 6);
    }
    assert!(
        json(lines[1000])["error"]
            .as_str()
            .unwrap()
            .contains("line 1001")
    );
    assert_eq!(
        out.status.code(),
        Some(1),
        "a bad line makes the exit code non-zero"
    );
}

#[test]
fn ik_json_and_round_trip_through_fk() {
    let (_, out, _) = armlab(&[
        "fk", "--robot", "lite6", "0.4", "-0.3", "1.2", "0.5", "-0.8", "1.1", "--json",
    ]);
    let pose: Vec<f64> = serde_json::from_value(json(&out)["pose"].clone()).unwrap();
    let args: Vec<String> = pose.iter().map(|v| format!("{v:.17}")).collect();
    let mut cmd = vec!["ik", "--robot", "lite6"];
    cmd.extend(args.iter().map(String::as_str));
    cmd.push("--json");
    let (code, out, err) = armlab(&cmd);
    assert_eq!(code, 0, "{err}");
    let sols: Vec<Vec<f64>> = serde_json::from_value(json(&out)["solutions"].clone()).unwrap();
    assert_eq!(sols.len(), 8);
    let want = [0.4, -0.3, 1.2, 0.5, -0.8, 1.1];
    assert!(
        sols.iter()
            .any(|s| s.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6))
    );
}

#[test]
fn ik_takes_fk_json_output_verbatim_even_with_exponents() {
    // FK's JSON of the zero pose holds values like -2.29e-14; pasting them back must work.
    let (_, out, _) = armlab(&[
        "fk", "--robot", "lite6", "0", "0", "0", "0", "0", "0", "--json",
    ]);
    let pose: Vec<f64> = serde_json::from_value(json(&out)["pose"].clone()).unwrap();
    let args: Vec<String> = pose.iter().map(|v| format!("{v:e}")).collect();
    let mut cmd = vec!["ik", "--robot", "lite6"];
    cmd.extend(args.iter().map(String::as_str));
    cmd.push("--json");
    let (code, out, err) = armlab(&cmd);
    assert_eq!(code, 0, "{err}");
    let sols = json(&out)["solutions"].as_array().unwrap().len();
    assert!(sols >= 1, "{out}");
}

#[test]
fn ik_unreachable_exits_non_zero_with_a_reason() {
    let (code, out, err) = armlab(&[
        "ik", "--robot", "lite6", "900", "0", "100", "3.14159", "0", "0", "--json",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("out of reach"), "{err}");
    assert_eq!(json(&out)["solutions"].as_array().unwrap().len(), 0);
}

#[test]
fn ik_seed_tool_numeric_and_rx200_pitch_form() {
    let (code, out, err) = armlab(&[
        "ik",
        "--robot",
        "lite6",
        "250",
        "0",
        "50",
        "180",
        "0",
        "0",
        "--deg",
        "--tool",
        "--numeric",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&out)["solutions"].as_array().unwrap().len(), 1);
    let (code, out, err) = armlab(&[
        "ik", "--robot", "lite6", "250", "0", "50", "180", "0", "0", "--deg", "--tool", "--seed",
        "0", "0", "90", "0", "90", "0", "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!json(&out)["solutions"].as_array().unwrap().is_empty());
    let (code, out, err) = armlab(&[
        "ik",
        "--robot",
        "rx200",
        "250",
        "100",
        "80",
        "1.5707963",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!json(&out)["solutions"].as_array().unwrap().is_empty());
}

#[test]
fn sweep_reports_statistics_and_writes_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("sweep.csv");
    let csv_arg = csv.to_string_lossy().into_owned();
    let (code, out, err) = armlab(&[
        "sweep",
        "--robot",
        "lite6",
        "--n",
        "500",
        "--seed",
        "1",
        "--against",
        "pox",
        "--csv",
        &csv_arg,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&out);
    assert_eq!(v["n"], 500);
    assert!(v["position_mm"]["max"].as_f64().unwrap() < 1e-9);
    assert!(v["orientation_deg"]["max"].as_f64().unwrap() < 1e-7);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 501);
    assert!(text.starts_with("q1,q2,q3,q4,q5,q6,"));
    // The same seed gives the same sample.
    let (_, again, _) = armlab(&[
        "sweep", "--robot", "lite6", "--n", "500", "--seed", "1", "--json",
    ]);
    assert_eq!(json(&again)["worst_q"], v["worst_q"]);
    for against in ["dh", "mdh", "firmware"] {
        let (code, out, err) = armlab(&[
            "sweep",
            "--robot",
            "lite6",
            "--n",
            "200",
            "--against",
            against,
        ]);
        assert_eq!(code, 0, "{against}: {err}");
        assert!(out.contains("position (mm)"), "{out}");
    }
}

#[test]
fn sweep_against_a_given_firmware_list_shows_a_real_difference() {
    // A standard table fed in as if it were the firmware's (modified) list: the lab's classic
    // mistake, which puts the zero pose at (−166.1, 0, 530.3).
    let dir = tempfile::tempdir().unwrap();
    let list = dir.path().join("dh.txt");
    std::fs::write(
        &list,
        "0 243.3 -1.5707963267948966 0\n-1.5707963267948966 0 3.141592653589793 200\n\
         -1.5707963267948966 0 1.5707963267948966 87\n0 227.6 1.5707963267948966 0\n\
         0 0 -1.5707963267948966 0\n0 61.5 0 0\n0 0 0 0\n",
    )
    .unwrap();
    let l = list.to_string_lossy().into_owned();
    let (code, out, err) = armlab(&[
        "sweep",
        "--n",
        "100",
        "--against",
        "firmware",
        "--firmware-list",
        &l,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(json(&out)["position_mm"]["mean"].as_f64().unwrap() > 10.0);
    std::fs::write(&list, "1 2 3").unwrap();
    let (code, _, err) = armlab(&[
        "sweep",
        "--n",
        "10",
        "--against",
        "firmware",
        "--firmware-list",
        &l,
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("28 floats"), "{err}");
}

#[test]
fn demo_runs() {
    let (code, out, err) = armlab(&["demo", "--kinematics"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("lite6") && out.contains("rx200"));
}

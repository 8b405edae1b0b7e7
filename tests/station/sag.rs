//! Gravity sag in the simulator (issue 17, item 3): with the workcell's `[sim] arm_sag` on, the
//! simulated tool point is lower than FK of the commanded joints says, by more the farther the
//! arm reaches (the Lite 6's `[sag]`: a few mm); off, it is where FK says. Through the binary
//! in a station folder of its own.

use crate::common;

fn armlab(dir: &std::path::Path, args: &[&str]) -> String {
    let out = common::bin::armlab()
        .args(args)
        .current_dir(dir)
        .env("HOME", dir)
        .env_remove("XDG_DATA_HOME")
        .env_remove("ARMLAB_ROOT")
        .env_remove("ARMLAB_CONFIG")
        .output();
    let text = out.text();
    assert_eq!(out.code(), 0, "armlab {args:?}: {text}");
    text
}

/// The number after ` key=` on the first line of `out` that holds `line`.
fn value(out: &str, line: &str, key: &str) -> f64 {
    let l = out
        .lines()
        .find(|l| l.contains(line))
        .unwrap_or_else(|| panic!("no {line:?} line: {out}"));
    l.split(&format!(" {key}="))
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no {key}= in {l:?}"))
}

/// The tool's drop (FK z − real z, mm) at each of the script's poses, near to far.
fn drops(sag: bool) -> Vec<f64> {
    let dir = tempfile::tempdir().unwrap();
    armlab(dir.path(), &["init", "."]);
    let cell = dir.path().join("config/workcell.toml");
    let text = std::fs::read_to_string(&cell).unwrap();
    assert!(text.contains("arm_sag = true"), "sag is on by default");
    std::fs::write(
        &cell,
        text.replace("arm_sag = true", &format!("arm_sag = {sag}")),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("sag.lua"),
        r#"
for _, x in ipairs({ 150, 250, 350, 420 }) do
  assert(arm.move_to({ x = x, y = 0, z = 60, roll = math.pi, pitch = 0, yaw = 0 }))
  time.sleep(0.05)
  local fk, real = arm.pose(), world.tool()
  print(string.format("DROP %.4f %.4f %.4f", fk.z - real.z, fk.x - real.x, fk.y - real.y))
end
"#,
    )
    .unwrap();
    let out = armlab(
        dir.path(),
        // No camera: the raw sag, without the volume calibration a run on the simulated
        // camera makes first on a station that has no sag model.
        &[
            "run",
            "sag.lua",
            "--headless",
            "--speed",
            "max",
            "--camera",
            "none",
        ],
    );
    out.lines()
        .filter_map(|l| l.split("DROP ").nth(1))
        .map(|v| v.split(' ').next().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn the_simulated_arm_sags_when_the_workcell_says_so_and_more_far_out() {
    let on = drops(true);
    let off = drops(false);
    eprintln!("tool drop at x = 150, 250, 350, 420 mm: {on:?} mm (sag on), {off:?} (off)");
    assert_eq!(on.len(), 4);
    assert!(off.iter().all(|d| d.abs() < 1e-6), "{off:?}");
    assert!(
        on.windows(2).all(|w| w[1] > w[0]),
        "grows with reach: {on:?}"
    );
    assert!(on[0] > 0.5 && on[3] > 3.0 && on[3] < 15.0, "{on:?}");
}

#[test]
fn a_sag_model_fitted_on_the_arm_aims_it_where_it_was_sent() {
    // The volume calibration, as a fresh station's `armlab check all --sim` runs it first (the
    // shared station): the fixture over the board, the camera's view of it, the fit.
    let station = common::checked_station();
    let out = station.run.text();
    let fit = out
        .lines()
        .find(|l| l.contains("sag fit over"))
        .unwrap_or_else(|| panic!("the fit's summary: {out}"));
    eprintln!("{fit}");
    assert!(station.dir.join("data/sag.json").is_file(), "{out}");
    // The script's own before/after, as the camera sees the fixture, and its figure.
    let check = out
        .lines()
        .find(|l| l.contains("as the camera sees the fixture"))
        .unwrap_or_else(|| panic!("no camera check: {out}"));
    eprintln!("{check}");
    let figure = station.dir.join("data/sag_before_after.png");
    assert!(
        std::fs::metadata(&figure)
            .map(|m| m.len() > 10_000)
            .unwrap_or(false),
        "{out}"
    );
    // A station of its own with that model in its data folder.
    let dir = tempfile::tempdir().unwrap();
    armlab(dir.path(), &["init", "."]);
    std::fs::create_dir_all(dir.path().join("data")).unwrap();
    std::fs::copy(common::fitted_sag(), dir.path().join("data/sag.json")).unwrap();
    // "… FK alone M mean / X max mm, aimed M / X mm".
    let max_of = |key: &str| -> f64 {
        check
            .split(key)
            .nth(1)
            .and_then(|t| t.split(" / ").nth(1))
            .and_then(|t| t.split(' ').next())
            .and_then(|t| t.parse().ok())
            .unwrap_or(f64::NAN)
    };
    assert!(max_of("FK alone ") > 3.0, "{check}");
    assert!(max_of("aimed ") <= 2.0, "{check}");
    // Without the model and with it (sag.json is loaded at start).
    let aim = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scripts/sag_aim.lua");
    let out = armlab(
        dir.path(),
        &["run", aim.to_str().unwrap(), "--headless", "--speed", "max"],
    );
    assert!(out.contains("sag model loaded from"), "{out}");
    let stat = |z: u32, way: &str, key: &str| value(&out, &format!("AIM z={z} {way} "), key);
    for l in out.lines().filter(|l| l.contains("AIM ")) {
        eprintln!("{}", l.trim());
    }
    // Before: the arm lands millimetres off; aimed: within 2 mm over the board, 3 mm high up.
    assert!(stat(19, "nominal", "max") > 3.0);
    assert!(stat(19, "aimed", "max") <= 2.0);
    assert!(stat(250, "aimed", "max") <= 3.0);
    assert!(stat(19, "aimed", "mean") < stat(19, "nominal", "mean") / 2.0);
    // Pick-and-place: a block set down over the board with FK alone and aimed.
    let place =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scripts/sag_place.lua");
    let out = armlab(
        dir.path(),
        &[
            "run",
            place.to_str().unwrap(),
            "--headless",
            "--speed",
            "max",
            // FK alone sets the block down into the board: collisions it means to show.
            "--allow-collisions",
        ],
    );
    let place_stat = |way: &str, key: &str| value(&out, &format!("PLACE {way} "), key);
    for l in out.lines().filter(|l| l.contains("PLACE ")) {
        eprintln!("{}", l.trim());
    }
    // Before: the tool opens the jaws millimetres low (the block pushed into the board); aimed:
    // within 2 mm where it was sent and the block within 2 mm of its target, nothing hit.
    assert!(place_stat("nominal", "tool_max") >= 5.0);
    assert!(place_stat("aimed", "tool_max") <= 2.0);
    assert!(place_stat("aimed", "block_max") <= 2.0);
    assert_eq!(place_stat("aimed", "collisions"), 0.0);
}

//! Gravity sag in the simulator (issue 17, item 3): with the workcell's `[sim] arm_sag` on, the
//! simulated tool point is lower than FK of the commanded joints says, by more the farther the
//! arm reaches (the Lite 6's `[sag]`: a few mm); off, it is where FK says. Through the binary
//! in a station folder of its own.

use std::process::Command;

fn armlab(dir: &std::path::Path, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_armlab"))
        .args(args)
        .current_dir(dir)
        .env("HOME", dir)
        .env_remove("XDG_DATA_HOME")
        .env_remove("ARMLAB_ROOT")
        .env_remove("ARMLAB_CONFIG")
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "armlab {args:?}: {text}");
    text
}

/// The tool's drop (FK z − real z, mm) at each of the script's poses, near to far.
fn drops(sag: bool) -> Vec<f64> {
    let dir = tempfile::tempdir().unwrap();
    armlab(dir.path(), &["init", "."]);
    let cell = dir.path().join("config/workcell.toml");
    let text = std::fs::read_to_string(&cell).unwrap();
    assert!(text.contains("arm_sag = false"));
    std::fs::write(
        &cell,
        text.replace("arm_sag = false", &format!("arm_sag = {sag}")),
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
        &["run", "sag.lua", "--headless", "--speed", "max"],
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

//! The arm is in the camera's picture: a block under it is reported as behind the arm
//! (occluded, or its place hidden), never as missing or somewhere else, and found again once
//! the arm is out of the way (`motion.clear_view()`). Run through the built binary from a
//! folder other than the repo.

use crate::common;

#[test]
fn a_block_under_the_arm_is_occluded_not_missing_or_misplaced() {
    let dir = tempfile::tempdir().unwrap();
    let script =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scripts/arm_over_block.lua");
    common::calibrated(&dir.path().join("data"));
    let out = common::bin::armlab()
        .args(["run"])
        .arg(&script)
        .args(["--headless", "--speed", "max", "--data"])
        .arg(dir.path().join("data"))
        .current_dir(dir.path())
        .output();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}");
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.contains(": ") && l.contains(" at ("))
        .collect();
    let of = |label: &str| -> Vec<&str> {
        lines
            .iter()
            .copied()
            .filter(|l| l.contains(&format!(": {label}: ")))
            .collect()
    };
    for label in ["clear", "again"] {
        let l = of(label);
        assert_eq!(l.len(), 3, "{text}");
        assert!(l.iter().all(|l| l.ends_with(": found")), "{label}: {l:?}");
    }
    let over = of("over");
    assert_eq!(over.len(), 3, "{text}");
    let green = over.iter().find(|l| l.contains("green")).unwrap();
    assert!(
        green.ends_with(": occluded") || green.ends_with(": hidden"),
        "the block under the arm: {green}"
    );
    // Nothing is ever reported somewhere it is not.
    assert!(!text.contains("misplaced"), "{text}");
}

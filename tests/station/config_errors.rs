//! Every kind of bad robot file gets an error that names the file and the key.

use armlab::kin::load::load_robot_file;
use std::path::PathBuf;

const LITE6: &str = include_str!("../../config/arm/lite6.toml");

/// Writes `text` to a temporary robot file and loads it; returns the error text.
fn load_error(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path: PathBuf = dir.path().join("broken.toml");
    std::fs::write(&path, text).unwrap();
    let err = load_robot_file(&path)
        .expect_err("the broken file loaded")
        .to_string();
    assert!(
        err.contains("broken.toml"),
        "the message names the file: {err}"
    );
    err
}

/// `LITE6` with one exact piece of text replaced (which must be there).
fn edit(from: &str, to: &str) -> String {
    assert!(LITE6.contains(from), "fixture text not found: {from}");
    LITE6.replacen(from, to, 1)
}

#[test]
fn the_shipped_files_load() {
    for name in ["lite6", "rx200"] {
        armlab::kin::load::load_robot(name).unwrap();
    }
}

#[test]
fn unknown_key_is_rejected() {
    let e = load_error(&edit("[tool]\n", "[tool]\ngrasp_depth = 3.0\n"));
    assert!(e.contains("grasp_depth"), "{e}");
    let e = load_error(&format!("colour = \"red\"\n{LITE6}"));
    assert!(e.contains("colour"), "{e}");
}

#[test]
fn dh_row_count_must_match_joints() {
    let e = load_error(&edit(
        "    [0.0, 61.5, 0.0, 0.0],\n]\n\n[mdh]",
        "]\n\n[mdh]",
    ));
    assert!(
        e.contains("dh.rows") && e.contains("5 entries") && e.contains("6 joints"),
        "{e}"
    );
}

#[test]
fn non_unit_screw_axis() {
    let e = load_error(&edit(
        "[0.0, 1.0, 0.0, -243.3, 0.0, 0.0]",
        "[0.0, 2.0, 0.0, -243.3, 0.0, 0.0]",
    ));
    assert!(
        e.contains("pox.screws[1]") && e.contains("unit vector"),
        "{e}"
    );
}

#[test]
fn screw_that_is_not_a_pure_rotation() {
    let e = load_error(&edit(
        "[0.0, 1.0, 0.0, -243.3, 0.0, 0.0]",
        "[0.0, 1.0, 0.0, -243.3, 5.0, 0.0]",
    ));
    assert!(e.contains("pox.screws[1]") && e.contains("−w × p"), "{e}");
}

#[test]
fn limits_with_min_above_max() {
    let e = load_error(&edit(
        "[-2.6179938779914944, 2.6179938779914944]",
        "[2.6179938779914944, -2.6179938779914944]",
    ));
    assert!(
        e.contains("position_limits[1]") && e.contains("min 2.6179938779914944 > max"),
        "{e}"
    );
}

#[test]
fn wrong_number_of_limits_or_speeds() {
    let e = load_error(&edit(
        "accel_limits = [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]",
        "accel_limits = [20.0]",
    ));
    assert!(e.contains("accel_limits") && e.contains("1 entries"), "{e}");
    let e = load_error(&edit(
        "speed_limits = [3.141592653589793,",
        "speed_limits = [-1.0,",
    ));
    assert!(
        e.contains("speed_limits[0]") && e.contains("positive"),
        "{e}"
    );
}

#[test]
fn m_must_be_a_rigid_transform() {
    let e = load_error(&edit(
        "    [0.0, -1.0, 0.0, 0.0],\n    [0.0, 0.0, -1.0, 154.2]",
        "    [0.0, 1.0, 0.0, 0.0],\n    [0.0, 0.0, -1.0, 154.2]",
    ));
    assert!(e.contains("pox.m") && e.contains("not a rotation"), "{e}");
    let e = load_error(&edit(
        "    [0.0, 0.0, 0.0, 1.0],\n]\nscrews",
        "    [0.0, 0.0, 1.0, 1.0],\n]\nscrews",
    ));
    assert!(e.contains("pox.m") && e.contains("last row"), "{e}");
}

#[test]
fn named_pose_outside_limits_or_wrong_length() {
    let e = load_error(&edit(
        "zero = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        "zero = [0.0, 0.0, -1.0, 0.0, 0.0, 0.0]",
    ));
    assert!(
        e.contains("poses.zero") && e.contains("joint 3 (Elbow)"),
        "{e}"
    );
    let e = load_error(&edit(
        "zero = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
        "zero = [0.0]",
    ));
    assert!(e.contains("poses.zero"), "{e}");
}

#[test]
fn wrong_type_names_the_key() {
    let e = load_error(&edit("offset = [0.0, 0.0, 85.0]", "offset = \"85 mm\""));
    assert!(e.contains("offset"), "{e}");
}

#[test]
fn a_workspace_floor_below_the_board_needs_saying_so() {
    let e = load_error(&edit(
        "min = [-500.0, -500.0, 0.0]",
        "min = [-500.0, -500.0, -100.0]",
    ));
    assert!(
        e.contains("min z = -100") && e.contains("allow_below_board"),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("raised.toml");
    let text = edit(
        "min = [-500.0, -500.0, 0.0]",
        "min = [-500.0, -500.0, -100.0]\nallow_below_board = true",
    );
    std::fs::write(&path, text).unwrap();
    let m = load_robot_file(&path).unwrap();
    assert!(m.workspace().unwrap().allow_below_board);
}

#[test]
fn workspace_box_inverted() {
    let e = load_error(&edit(
        "min = [-500.0, -500.0, 0.0]",
        "min = [-500.0, -500.0, 900.0]",
    ));
    assert!(e.contains("workspace"), "{e}");
}

#[test]
fn unknown_robot_name_says_where_it_looked() {
    let e = armlab::kin::load::load_robot("ur5")
        .unwrap_err()
        .to_string();
    assert!(e.contains("ur5") && e.contains("arm"), "{e}");
}

/// The stock workcell with `from` replaced by `to`, loaded: the error's text.
fn workcell_error(from: &str, to: &str) -> String {
    let stock = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/workcell.toml"),
    )
    .unwrap();
    assert!(stock.contains(from), "the stock workcell has no {from:?}");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("workcell.toml");
    std::fs::write(&file, stock.replacen(from, to, 1)).unwrap();
    armlab::config::workcell::load_workcell_file(&file)
        .unwrap_err()
        .to_string()
}

#[test]
fn workcell_mistakes_name_the_key_and_say_what_to_write() {
    let e = workcell_error("[1, 100.0, 300.0]", "[1, 100.0, 300.0, 0.0, 9.0]");
    assert!(
        e.contains("tags.positions[0]") && e.contains("[id, x, y, yaw]"),
        "{e}"
    );
    let e = workcell_error("[1, 100.0, 300.0]", "[1, 100.0, 300.0, 90.0]");
    assert!(e.contains("yaw 90") && e.contains("radians"), "{e}");
    let e = workcell_error("large = 38.0", "large = 20.0");
    assert!(
        e.contains("cubes") && e.contains("the large one larger"),
        "{e}"
    );
    let e = workcell_error("[cubes]\n", "[cubez]\n");
    assert!(e.contains("cubez") || e.contains("cubes"), "{e}");
    let e = workcell_error("colour = \"blue\"", "colour = \"teal\"");
    assert!(e.contains("\"teal\"") && e.contains("or purple"), "{e}");
    let e = workcell_error("size = \"small\"", "size = \"medium\"");
    assert!(
        e.contains("\"medium\"") && e.contains("large or small"),
        "{e}"
    );
    let e = workcell_error("frames = 1\n", "frames = 0\n");
    assert!(
        e.contains("vision.frames") && e.contains("0: frames fused") && e.contains("to 30"),
        "{e}"
    );
}

#[test]
fn the_depth_sensors_mistakes_name_the_key() {
    let e = workcell_error(
        "rotation_rpy = [0.0053, 0.0018, 0.0079]",
        "rotation_rpy = [0.0053, 0.0018, 45.0]",
    );
    assert!(
        e.contains("camera.depth") && e.contains("rotation_rpy") && e.contains("±0.2 rad"),
        "{e}"
    );
    let e = workcell_error(
        "translation = [-0.28, 14.12, -3.67]",
        "translation = [-0.28, 1412.0, -3.67]",
    );
    assert!(e.contains("translation") && e.contains("±100 mm"), "{e}");
    let e = workcell_error("width = 1024", "width = 0");
    assert!(e.contains("camera.depth") && e.contains("0×768"), "{e}");
    let e = workcell_error("fx = 730.7", "fx = -730.7");
    assert!(e.contains("camera.depth") && e.contains("fx -730.7"), "{e}");
    let e = workcell_error("fx = 730.7", "fx = 730.7\nbaseline = 14.0");
    assert!(e.contains("baseline"), "{e}");
}

const RX200: &str = include_str!("../../config/arm/rx200.toml");

/// `RX200` with one exact piece of text replaced.
fn edit_rx200(from: &str, to: &str) -> String {
    assert!(RX200.contains(from), "fixture text not found: {from}");
    RX200.replacen(from, to, 1)
}

#[test]
fn servo_layout_errors_name_the_key_and_the_fix() {
    // A servo ID twice.
    let e = load_error(&edit_rx200("{ id = 4, model", "{ id = 2, model"));
    assert!(
        e.contains("servos") && e.contains("ID 2 is listed twice"),
        "{e}"
    );
    // An unknown model.
    let e = load_error(&edit_rx200(
        "{ id = 6, model = \"XL430-W250\"",
        "{ id = 6, model = \"AX-12A\"",
    ));
    assert!(e.contains("joints[4].model") && e.contains("AX-12A"), "{e}");
    // Tick limits narrower than the joint's limits.
    let e = load_error(&edit_rx200("ticks = [819, 3106]", "ticks = [1500, 3106]"));
    assert!(
        e.contains("joints[2]") && e.contains("narrow position_limits or widen ticks"),
        "{e}"
    );
    // A gripper whose limits the linkage cannot reach.
    let e = load_error(&edit_rx200(
        "finger_mm = [15.0, 37.0]",
        "finger_mm = [15.0, 45.0]",
    ));
    assert!(
        e.contains("gripper.finger_mm") && e.contains("linkage reaches"),
        "{e}"
    );
    // A workcell name that is a path.
    let e = load_error(&edit_rx200(
        "workcell = \"workcell_rx200\"",
        "workcell = \"../etc/x\"",
    ));
    assert!(e.contains("workcell") && e.contains("without .toml"), "{e}");
    // A tool rotation that is not one.
    let e = load_error(&edit_rx200(
        "    [0.0, -1.0, 0.0],\n    [1.0, 0.0, 0.0],\n]",
        "    [0.0, 1.0, 0.0],\n    [1.0, 0.0, 0.0],\n]",
    ));
    assert!(
        e.contains("tool.rotation") && e.contains("not a rotation"),
        "{e}"
    );
}

/// A second station's workcell extends the first: only what differs is written, and its own
/// bad values still name the file and the key.
#[test]
fn workcell_extends_and_its_errors() {
    use armlab::config::workcell::load_workcell_file;
    let rx = armlab::config::workcell::load_workcell("workcell_rx200").unwrap();
    let lite = armlab::config::workcell::load_workcell("workcell").unwrap();
    assert_eq!(rx.cubes, lite.cubes);
    assert_eq!(rx.intrinsics, lite.intrinsics);
    assert_eq!(rx.board.grid_origin, [25.0, 0.0]);
    assert_eq!(rx.tags[0].centre, [-25.0, 250.0]);
    assert_eq!(rx.events_reach, (150.0, 340.0));
    assert_eq!(lite.events_reach, (150.0, 400.0));
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/config/workcell.toml"),
        dir.path().join("workcell.toml"),
    )
    .unwrap();
    for (text, key) in [
        (
            "extends = \"workcell\"\n[events]\nreach = [300.0, 200.0]\n",
            "events.reach",
        ),
        (
            "extends = \"workcell\"\n[board]\ngrid_origin = [1e9, 0.0]\n",
            "board.grid_origin",
        ),
        ("extends = \"../workcell\"\n", "extends"),
        ("extends = \"loop\"\n", "extends"),
    ] {
        let path = dir.path().join("loop.toml");
        std::fs::write(&path, text).unwrap();
        let e = load_workcell_file(&path).expect_err(text).to_string();
        assert!(e.contains(key) && e.contains("loop.toml"), "{text}: {e}");
    }
}

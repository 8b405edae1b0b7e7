//! The stubs (scripts/types/armlab.lua) describe the tables the API returns, field by field: a
//! script on a simulated station collects the keys of every documented table (poses, the arm's
//! state, the task context, `config.robot`, its gripper, `config.workcell`, its tags, vision's
//! blocks and the world's pieces), and each must have exactly the stub's fields — none missing
//! unless marked optional, none undocumented.

use crate::common;

use armlab::runtime::TaskStatus;
use armlab::script::stubs::{Item, Stubs};
use armlab::sim::world::Piece;
use std::collections::{BTreeMap, BTreeSet};

/// `---@class` name → (every field, the required ones), from the stubs.
fn stub_classes(stubs: &str) -> BTreeMap<String, (BTreeSet<String>, BTreeSet<String>)> {
    let mut out: BTreeMap<String, (BTreeSet<String>, BTreeSet<String>)> = BTreeMap::new();
    for item in Stubs::parse(stubs).unwrap().items {
        let Item::Class(class) = item else { continue };
        let entry = out.entry(class.name).or_default();
        for field in class.fields {
            if field.name.starts_with('[') {
                // `[1]` / `[integer]`: the table is also a sequence.
                entry.0.insert("[integer]".into());
                continue;
            }
            entry.0.insert(field.name.clone());
            if !field.optional {
                entry.1.insert(field.name);
            }
        }
    }
    out
}

const COLLECT: &str = r#"
local ctx = ...
local samples = {}
local function keys(class, t)
  local k = {}
  for name in pairs(t) do k[#k + 1] = tostring(name) end
  table.sort(k)
  samples[#samples + 1] = { class = class, keys = k }
end
keys("Pose", kin.fk(config.robot.poses.home))
keys("ArmState", arm.state())
keys("TaskContext", ctx)
keys("RobotConfig", config.robot)
keys("GripperConfig", config.robot.gripper)
keys("WorkcellConfig", config.workcell)
for _, t in ipairs(config.workcell.tags) do keys("WorkcellTag", t) end
assert(calib.from_tags())
local blocks = assert(vision.blocks({ all = true }))
assert(#blocks > 0, "no block seen")
for _, b in ipairs(blocks) do keys("Block", b) end
for _, p in ipairs(world.blocks()) do keys("WorldPiece", p) end
data.save("fields", samples)
"#;

#[test]
fn returned_tables_have_exactly_the_stubbed_fields() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let stubs = std::fs::read_to_string(root.join("scripts/types/armlab.lua")).unwrap();
    let classes = stub_classes(&stubs);
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("fields.lua");
    std::fs::write(&script, COLLECT).unwrap();
    let w = armlab::config::workcell::load_workcell("workcell").unwrap();
    // The workcell's blocks, and a distractor so a Block with `distractor` and `why` shows up.
    let mut pieces: Vec<Piece> = w.blocks.iter().map(Piece::from_placement).collect();
    pieces.push(Piece {
        shape: armlab::sim::shapes::Shape::Arch,
        base: [300.0, -200.0, 0.0],
        ..pieces[0].clone()
    });
    let (mut rt, _world) = common::sim_station(
        &script,
        &dir.path().join("data"),
        pieces,
        armlab::sim::noise::NoiseModel::default_with_seed(3),
        1,
        &[],
    );
    rt.start();
    let status = rt.run_until_done(60.0, |_| {});
    assert_eq!(status, TaskStatus::Finished, "{}", common::log_of(&rt));
    let text = std::fs::read_to_string(dir.path().join("data/fields.json")).unwrap();
    let samples: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap();
    let mut seen = BTreeSet::new();
    let mut problems = Vec::new();
    for s in &samples {
        let class = s["class"].as_str().unwrap().to_string();
        let keys: BTreeSet<String> = s["keys"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|k| k.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        let Some((all, required)) = classes.get(&class) else {
            problems.push(format!("no ---@class {class} in the stubs"));
            continue;
        };
        seen.insert(class.clone());
        let sequence = all.contains("[integer]");
        for k in keys.difference(all) {
            if sequence && k.parse::<u32>().is_ok() {
                continue;
            }
            problems.push(format!("{class}.{k} is returned but not in the stubs"));
        }
        for k in required.difference(&keys) {
            problems.push(format!(
                "{class}.{k} is in the stubs (not optional) but was not returned"
            ));
        }
    }
    problems.sort();
    problems.dedup();
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    for class in [
        "Pose",
        "ArmState",
        "TaskContext",
        "RobotConfig",
        "GripperConfig",
        "WorkcellConfig",
        "WorkcellTag",
        "Block",
        "WorldPiece",
    ] {
        assert!(seen.contains(class), "no sample of {class}");
    }
}

/// The stub functions that can fail as expected: every `---@return` group that names an
/// `armlab.Error` (function name → its return lines). The old conventions (a string error, a
/// `false` with a message) must be gone from the stubs.
fn failing_functions(stubs: &str) -> (BTreeSet<String>, Vec<String>) {
    let mut out = BTreeSet::new();
    let mut old = Vec::new();
    for f in Stubs::parse(stubs).unwrap().functions() {
        let returns = &f.returns;
        if returns.iter().any(|r| r.ty.contains("armlab.Error")) {
            out.insert(f.path.clone());
        }
        let second_is_text = returns.get(1).is_some_and(|r| {
            r.ty.split('|').any(|p| p == "string") && !r.ty.contains("armlab.Error")
        });
        let first_is_bool = returns.first().is_some_and(|r| r.ty.contains("boolean"));
        if (first_is_bool && second_is_text)
            || returns.iter().any(|r| {
                (r.ty == "string|nil" && r.name == "err") || r.desc.contains("or the reason")
            })
        {
            old.push(format!("{}: {returns:?}", f.path));
        }
    }
    (out, old)
}

/// A failing call of each function that can fail as expected, on a station with no camera
/// (name, Lua call, the kind it must fail with).
pub(crate) const FAILING: &[(&str, &str, &str)] = &[
    (
        "arm.move_to",
        "arm.move_to({x = 2000, y = 0, z = 300, roll = math.pi, pitch = 0, yaw = 0})",
        "unreachable",
    ),
    (
        "arm.move_line",
        "arm.move_line({x = 2000, y = 0, z = 300, roll = math.pi, pitch = 0, yaw = 0})",
        "unreachable",
    ),
    (
        "arm.vendor_fk",
        "arm.vendor_fk(config.robot.poses.home)",
        "controller",
    ),
    ("arm.firmware_dh", "arm.firmware_dh()", "controller"),
    ("arm.calibration", "arm.calibration()", "controller"),
    (
        "kin.ik",
        "kin.ik({x = 2000, y = 0, z = 300, roll = math.pi, pitch = 0, yaw = 0})",
        "unreachable",
    ),
    ("kin.reachable", "kin.reachable(2000, 0, 20)", "unreachable"),
    (
        "kin.compensate",
        "kin.compensate(config.robot.poses.home)",
        "not_calibrated",
    ),
    ("data.load", "data.load(\"missing.json\")", "file"),
    ("cam.frame", "cam.frame()", "no_camera"),
    ("cam.tags", "cam.tags()", "no_camera"),
    (
        "cam.pixel_to_world",
        "cam.pixel_to_world(10, 10)",
        "no_camera",
    ),
    ("cam.depth_at", "cam.depth_at(10, 10)", "no_camera"),
    (
        "cam.world_to_pixel",
        "cam.world_to_pixel(0, 0, 0)",
        "no_camera",
    ),
    (
        "cam.save_image",
        "cam.save_image(\"rgb\", \"x.png\")",
        "no_camera",
    ),
    ("calib.from_tags", "calib.from_tags()", "no_camera"),
    ("calib.fit_depth", "calib.fit_depth()", "no_camera"),
    ("calib.colours", "calib.colours()", "no_camera"),
    ("calib.extrinsics", "calib.extrinsics()", "not_calibrated"),
    (
        "calib.reprojection_error",
        "calib.reprojection_error()",
        "not_calibrated",
    ),
    ("calib.checkerboard", "calib.checkerboard()", "no_camera"),
    ("calib.intrinsics", "calib.intrinsics()", "no_camera"),
    ("vision.blocks", "vision.blocks()", "no_camera"),
    ("vision.hidden", "vision.hidden(0, 0)", "no_camera"),
    (
        "vision.save_debug",
        "vision.save_debug(\"d.png\")",
        "no_camera",
    ),
    ("world.load", "world.load(\"no_such_scene\")", "file"),
    (
        "world.spawn",
        "world.spawn({colour = \"red\", size = \"large\", x = 1/0, y = 0})",
        "world",
    ),
    (
        "world.reset",
        "world.reset(1, {blocks = 200, sizes = {\"large\"}})",
        "world",
    ),
    (
        "world.hold_checkerboard",
        "world.hold_checkerboard({cols = 2})",
        "world",
    ),
    ("world.hold_tag", "world.hold_tag({size = 1})", "world"),
];

/// Failing calls on a station with no simulated world (a real arm's).
pub(crate) const FAILING_WITHOUT_WORLD: &[(&str, &str, &str)] = &[
    ("world.blocks", "world.blocks()", "world"),
    ("world.collisions", "world.collisions()", "world"),
];

/// Calls whose expected failure needs a state this harness does not make (a disk that fails
/// under a figure or a save, a stop in the middle of a move, a camera for a volume fit), with
/// where that failure is met. They build their `err` through the same `Failure` type, which
/// the source scan below holds every API file to.
const ELSEWHERE: &[(&str, &str)] = &[
    ("check.figure", "tests/station/checks.rs"),
    ("check.csv", "tests/station/checks.rs"),
    ("calib.volume", "tests/station/sag.rs"),
    ("data.save", "tests/station/sessions.rs (a full disk)"),
    ("data.save_csv", "tests/station/sessions.rs (a full disk)"),
    (
        "arm.move_j",
        "tests/station/lite6.rs (stopped before the move ended)",
    ),
    ("arm.gripper", "tests/station/lite6.rs"),
    ("arm.open_gripper", "tests/station/lite6.rs"),
    ("arm.close_gripper", "tests/station/lite6.rs"),
    ("arm.home", "tests/station/lite6.rs"),
];

/// Every stub function that can fail does so as `nil, err` with an armlab.Error of a known
/// kind, reading as its message; and none of the old conventions is left in the stubs.
#[test]
fn every_expected_failure_is_nil_and_an_error_with_a_kind() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let stubs = std::fs::read_to_string(root.join("scripts/types/armlab.lua")).unwrap();
    let (failing, old) = failing_functions(&stubs);
    assert!(
        old.is_empty(),
        "the old failure conventions in the stubs:\n{}",
        old.join("\n")
    );
    let listed: BTreeSet<String> = FAILING
        .iter()
        .chain(FAILING_WITHOUT_WORLD)
        .map(|(n, _, _)| n.to_string())
        .chain(ELSEWHERE.iter().map(|(n, _)| n.to_string()))
        .collect();
    let missing: Vec<&String> = failing.difference(&listed).collect();
    assert!(
        missing.is_empty(),
        "stub functions that can fail but have no failing call here: {missing:?}"
    );
    let stale: Vec<&String> = listed.difference(&failing).collect();
    assert!(
        stale.is_empty(),
        "listed here but not failing in the stubs: {stale:?}"
    );

    // One way to fail: no API file or prelude wrapper hands a script a bare string (or a
    // `false`) as an expected failure any more.
    let mut strays = Vec::new();
    let api = root.join("src/script/api");
    let mut files: Vec<_> = std::fs::read_dir(&api)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.push(root.join("src/script/prelude.lua"));
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, line) in text.lines().enumerate() {
            let l = line.trim();
            if [
                "(Value::Nil, Value::String(",
                "(Value::Boolean(false), Value::String(",
                "(Value::Nil, e)",
                "(Value::Nil, format!(",
                "return false, e",
                "Ok((false, ",
            ]
            .iter()
            .any(|p| l.contains(p))
            {
                strays.push(format!("{}:{}: {l}", f.display(), i + 1));
            }
        }
    }
    assert!(
        strays.is_empty(),
        "failures not built as armlab.Error:\n{}",
        strays.join("\n")
    );

    for (calls, world) in [(FAILING, true), (FAILING_WITHOUT_WORLD, false)] {
        let lines = failures_of(calls, world);
        let bad: Vec<&String> = lines.iter().filter(|l| !l.ends_with("=> ok")).collect();
        assert_eq!(lines.len(), calls.len());
        assert!(
            bad.is_empty(),
            "{}",
            bad.iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join("\n")
        );
    }
}

/// Runs each of `calls` on a simulated station without a camera (and without a world unless
/// `world`): a line per call, `name => ok` or what was wrong with its failure.
fn failures_of(calls: &[(&str, &str, &str)], world: bool) -> Vec<String> {
    let kinds: Vec<String> = armlab::script::failure::Kind::ALL
        .iter()
        .map(|k| format!("{:?}", k.name()))
        .collect();
    let mut script = format!(
        "local KINDS = {{}} for _, k in ipairs({{{}}}) do KINDS[k] = true end\nlocal out = {{}}\n",
        kinds.join(", ")
    );
    script.push_str(
        r##"local function expect_failure(name, want, call)
  local ok, v, err = pcall(call)
  local why
  if not ok then why = "raised " .. tostring(v)
  elseif v ~= nil then why = "returned " .. tostring(v)
  elseif getmetatable(err) ~= "armlab.Error" then why = "err is a " .. type(err) .. ": " .. tostring(err)
  elseif not KINDS[err.kind] then why = "unknown kind " .. tostring(err.kind)
  elseif err.kind ~= want then why = "kind " .. err.kind .. ", not " .. want .. ": " .. err.message
  elseif type(err.message) ~= "string" or #err.message == 0 or tostring(err) ~= err.message then why = "no message"
  elseif ("x" .. err) ~= "x" .. err.message then why = "does not concatenate as its message"
  end
  out[#out + 1] = name .. " => " .. (why or "ok")
end
"##,
    );
    for (name, call, kind) in calls {
        script.push_str(&format!(
            "expect_failure({name:?}, {kind:?}, function() return {call} end)\n"
        ));
    }
    // An err is text wherever the API takes text.
    script.push_str(
        "local _, e = kin.reachable(2000, 0, 20)\ncheck.criterion(\"err as text\", nil, e, e, e)\n",
    );
    script.push_str("data.save(\"failures.json\", out)\n");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("failures.lua");
    std::fs::write(&path, script).unwrap();
    let mut rt = common::bare_station(&path)
        .data_dir(dir.path().join("data"))
        .world(world)
        .pieces(armlab::runtime::builder::Pieces::Given(Vec::new()))
        .build()
        .unwrap();
    rt.start();
    let status = rt.run_until_done(60.0, |_| {});
    assert_eq!(status, TaskStatus::Finished, "{}", common::log_of(&rt));
    let text = std::fs::read_to_string(dir.path().join("data/failures.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

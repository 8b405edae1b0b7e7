//! The live Foxglove view (`armlab run … --foxglove`) read by Foxglove's own client library:
//! tests/foxglove/live_client.js connects with `@foxglove/ws-protocol`, subscribes to every
//! channel armlab advertises, decodes each by the schema it was sent (protobuf or JSON) and
//! prints what it got. Checked here: the schemas, the tool frame against our FK of the joints
//! sent at the same instant (1e-6 mm), the detected blocks against the simulator's (2 mm), the
//! JPEG decoding, the point cloud lying on the board, and armlab ending cleanly. The built
//! binary from a station folder of its own, on the simulated Lite 6 and RX200 and on the fake
//! controllers of both (the Lite 6's over loopback, the RX200's servo bus on a pty). Without Node.js
//! or the client's packages (`npm ci --prefix tests/foxglove`, which CI runs) it says SKIPPED.
//! And a run recorded with `--record-format mcap`, cut by `kill -9`, read back with the `mcap`
//! crate (the format project's own reader) up to its last second.

use crate::common;

use armlab::kin::{EndPoint, FkMethod};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;
use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// The client's folder, when Node.js and its packages are there.
fn client() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/foxglove");
    let node = std::process::Command::new("node").arg("--version").output();
    let have_node = node.is_ok_and(|o| o.status.success());
    (have_node && dir.join("node_modules/@foxglove/ws-protocol").is_dir()).then_some(dir)
}

/// Every channel of the view and its schema.
const CHANNELS: &[(&str, &str)] = &[
    ("/joints", "foxglove.JointStates"),
    ("/arm/state", "armlab.ArmState"),
    ("/tf", "foxglove.FrameTransforms"),
    ("/arm/scene", "foxglove.SceneUpdate"),
    ("/workcell", "foxglove.SceneUpdate"),
    ("/sim/pieces", "foxglove.SceneUpdate"),
    ("/vision/blocks", "foxglove.SceneUpdate"),
    ("/task/state", "armlab.TaskState"),
    ("/commands", "armlab.Command"),
    ("/log", "foxglove.Log"),
    ("/events", "foxglove.Log"),
    ("/camera/color", "foxglove.CompressedImage"),
    ("/camera/depth", "foxglove.RawImage"),
    ("/camera/points", "foxglove.PointCloud"),
    ("/camera/info", "foxglove.CameraCalibration"),
];

/// Calibrates, detects the blocks, moves, and waits a little at both ends so that a client
/// that connects after the start still sees it all.
const WATCHED: &str = r#"
time.sleep(1)
assert(require("motion").clear_view())
assert(calib.from_tags())
assert(calib.fit_depth())
local blocks = assert(vision.blocks({ all = true }))
dash.set("blocks", #blocks)
arm.move_j({ 0.3, 0.2, 0.5, 0, 0.3, 0 })
time.sleep(1.5)
log.info("watched: " .. #blocks .. " blocks")
time.sleep(0.5)
"#;

/// A short move for an arm without a camera check (the RX200's five joints).
const MOVE: &str = r#"
time.sleep(1)
arm.move_j({ 0.3, 0.2, 0.5, 0, 0.3 })
time.sleep(1)
log.info("moved")
time.sleep(0.5)
"#;

/// What the client saw: `armlab run SCRIPT --foxglove 127.0.0.1:0 EXTRA…` in a new station of
/// `robot` with its fitted sag model; the client runs until armlab closes the view.
fn watch(robot: &'static str, script: &str, extra: &[&str]) -> Value {
    let client = client().expect("checked by the caller");
    let st = tempfile::tempdir().unwrap();
    let dir = st.path();
    std::fs::write(dir.join("watched.lua"), script).unwrap();
    let sag = common::fitted_sag_for(robot);
    let mut armlab = common::bin::armlab()
        .current_dir(dir)
        .args(["run", "watched.lua", "--headless", "--robot", robot])
        .args(["--foxglove", "127.0.0.1:0", "--sag"])
        .arg(sag)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut lines = std::io::BufReader::new(armlab.child().stdout.take().unwrap())
        .lines()
        .map_while(Result::ok);
    let t0 = Instant::now();
    let url = loop {
        let l = lines.next().expect("armlab ended before serving the view");
        if let Some(at) = l.find("ws://") {
            break l[at..].split_whitespace().next().unwrap().to_string();
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "no view served");
    };
    let out = std::process::Command::new("node")
        .arg(client.join("live_client.js"))
        .args([&url, "60"])
        .output()
        .unwrap();
    let rest: Vec<String> = lines.collect();
    let ended = armlab.wait();
    assert_eq!(ended.code(), 0, "{rest:?} {}", ended.err());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Kept for a look when a check fails (target/tmp).
    let keep = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("foxglove-{robot}.json"));
    let _ = std::fs::write(&keep, &out.stdout);
    serde_json::from_slice(&out.stdout).unwrap()
}

fn mm(v: &Value) -> Vector3<f64> {
    let f = |k: &str| v[k].as_f64().unwrap_or(0.0) * 1000.0;
    Vector3::new(f("x"), f("y"), f("z"))
}

/// Where `child`'s origin is in `world` (mm) by the transforms of one `/tf` message.
fn in_world(transforms: &[Value], child: &str) -> Option<Vector3<f64>> {
    let mut p = Vector3::zeros();
    let mut at = child.to_string();
    while at != "world" {
        let t = transforms.iter().find(|t| t["child_frame_id"] == at)?;
        let r = &t["rotation"];
        let f = |k: &str| r[k].as_f64().unwrap_or(0.0);
        let q = UnitQuaternion::from_quaternion(Quaternion::new(f("w"), f("x"), f("y"), f("z")));
        p = q * p + mm(&t["translation"]);
        at = t["parent_frame_id"].as_str()?.to_string();
    }
    Some(p)
}

fn stamp(v: &Value) -> (u64, u64) {
    (
        v["seconds"].as_u64().unwrap_or(0),
        v["nanos"].as_u64().unwrap_or(0),
    )
}

fn last<'a>(seen: &'a Value, topic: &str) -> &'a [Value] {
    seen["topics"][topic]["last"]
        .as_array()
        .map_or(&[], |v| v.as_slice())
}

/// Every `/joints` message kept has a `/tf` chain of the same instant whose tool is our FK
/// of those joints to 1e-6 mm; how many were compared, and how many of them moving.
fn tool_frames_match_fk(seen: &Value, robot: &str) -> (usize, usize) {
    let model = armlab::kin::load::load_robot(robot).unwrap();
    let chains: Vec<&Value> = last(seen, "/tf")
        .iter()
        .map(|m| &m["msg"]["transforms"])
        .filter(|t| {
            t.as_array()
                .is_some_and(|a| a.iter().any(|t| t["child_frame_id"] == "tool"))
        })
        .collect();
    let (mut compared, mut moving) = (0, 0);
    for m in last(seen, "/joints") {
        let msg = &m["msg"];
        let joints = msg["joints"].as_array().unwrap();
        let q: Vec<f64> = joints
            .iter()
            .map(|j| j["position"].as_f64().unwrap())
            .collect();
        let names: Vec<&str> = joints.iter().map(|j| j["name"].as_str().unwrap()).collect();
        assert_eq!(names, model.joint_names(), "joint names from the model");
        let at = stamp(&msg["timestamp"]);
        let Some(chain) = chains.iter().find(|t| {
            t.as_array()
                .unwrap()
                .iter()
                .any(|t| stamp(&t["timestamp"]) == at)
        }) else {
            continue;
        };
        let tool = in_world(chain.as_array().unwrap(), "tool").unwrap();
        let fk = model.fk(FkMethod::Pox, &q, EndPoint::Tool).unwrap();
        let d = (tool - fk.p).norm();
        assert!(
            d < 1e-6,
            "the tool frame at {at:?} is {d} mm from FK of {q:?}"
        );
        compared += 1;
        if joints
            .iter()
            .any(|j| j["velocity"].as_f64().unwrap_or(0.0) != 0.0)
        {
            moving += 1;
        }
    }
    (compared, moving)
}

fn cubes(m: &Value) -> Vec<(Vector3<f64>, f64)> {
    let mut out = Vec::new();
    for e in m["msg"]["entities"].as_array().unwrap() {
        for c in e["cubes"].as_array().unwrap() {
            out.push((mm(&c["pose"]["position"]), mm(&c["size"]).x));
        }
    }
    out
}

/// The points of a `foxglove.PointCloud` (fields x, y, z as float32; metres) in mm.
fn points(cloud: &Value) -> Vec<Vector3<f64>> {
    use base64::Engine as _;
    let data = base64::engine::general_purpose::STANDARD
        .decode(cloud["data"].as_str().unwrap())
        .unwrap();
    let stride = cloud["point_stride"].as_u64().unwrap() as usize;
    let offset = |name: &str| {
        let f = cloud["fields"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["name"] == name)
            .unwrap_or_else(|| panic!("no field {name}"));
        assert_eq!(f["type"], "FLOAT32", "{f}");
        f["offset"].as_u64().unwrap() as usize
    };
    let (ox, oy, oz) = (offset("x"), offset("y"), offset("z"));
    let at = |p: &[u8], o: usize| f32::from_le_bytes(p[o..o + 4].try_into().unwrap()) as f64;
    data.chunks_exact(stride)
        .map(|p| Vector3::new(at(p, ox), at(p, oy), at(p, oz)) * 1000.0)
        .collect()
}

#[test]
fn the_live_view_reads_back_with_foxgloves_client() {
    if client().is_none() {
        eprintln!("SKIPPED: needs Node.js and `npm ci --prefix tests/foxglove` (CI has both)");
        return;
    }
    let seen = watch("lite6", WATCHED, &[]);
    assert_eq!(seen["server"], "armlab lite6");
    let topics = seen["topics"].as_object().unwrap();
    for (topic, schema) in CHANNELS {
        assert_eq!(topics[*topic]["schema"], *schema, "{topic}");
    }
    assert_eq!(topics.len(), CHANNELS.len(), "{:?}", topics.keys());

    let (compared, moving) = tool_frames_match_fk(&seen, "lite6");
    assert!(
        compared >= 100 && moving >= 10,
        "{compared} states, {moving} moving"
    );

    // What vision found lies where the simulator put it.
    let truth = cubes(last(&seen, "/sim/pieces").last().unwrap());
    let found = cubes(last(&seen, "/vision/blocks").last().unwrap());
    // Three blocks, the red one under the blue covered: the view shows the two on top.
    assert_eq!(found.len(), 2, "{found:?}");
    for (p, side) in &found {
        let nearest = truth
            .iter()
            .map(|(q, _)| (p - q).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest < 2.0,
            "a {side:.1} mm block at {p:?} is {nearest:.2} mm from any"
        );
    }

    // The images decode at the camera's size; the point cloud lies on the board.
    let info = &last(&seen, "/camera/info").last().unwrap()["msg"];
    let (w, h) = (
        info["width"].as_u64().unwrap(),
        info["height"].as_u64().unwrap(),
    );
    let color = &last(&seen, "/camera/color").last().unwrap()["msg"];
    assert_eq!(color["format"], "jpeg");
    use base64::Engine as _;
    let jpeg = base64::engine::general_purpose::STANDARD
        .decode(color["data"].as_str().unwrap())
        .unwrap();
    let mut dec = jpeg_decoder::Decoder::new(&jpeg[..]);
    let pixels = dec.decode().unwrap();
    let meta = dec.info().unwrap();
    assert_eq!((meta.width as u64, meta.height as u64), (w, h));
    assert_eq!(pixels.len() as u64, w * h * 3);
    let depth = &last(&seen, "/camera/depth").last().unwrap()["msg"];
    assert_eq!(depth["encoding"], "16UC1");
    let cloud = &last(&seen, "/camera/points").last().unwrap()["msg"];
    assert_eq!(cloud["frame_id"], "world");
    let pts = points(cloud);
    assert!(pts.len() > 1000, "{} points", pts.len());
    let mut z: Vec<f64> = pts.iter().map(|p| p.z.abs()).collect();
    z.sort_by(f64::total_cmp);
    assert!(z[z.len() / 2] < 2.0, "median |z| {:.2} mm", z[z.len() / 2]);

    // The task: its dash value, its log line, the move it commanded.
    let task = &last(&seen, "/task/state").last().unwrap()["msg"];
    assert_eq!(task["values"]["blocks"], 3, "{task}");
    assert!(
        last(&seen, "/log")
            .iter()
            .any(|l| l["msg"]["message"] == "watched: 3 blocks"),
        "{:?}",
        last(&seen, "/log")
    );
    assert!(
        last(&seen, "/commands")
            .iter()
            .any(|c| c["msg"]["command"] == "move_joints" && c["msg"]["passed"] == true),
        "{:?}",
        last(&seen, "/commands")
    );
}

/// The RX200's five joints and its own links, simulated and on its fake servo bus.
#[test]
fn the_rx200_is_drawn_from_its_own_model() {
    if client().is_none() {
        eprintln!("SKIPPED: needs Node.js and `npm ci --prefix tests/foxglove` (CI has both)");
        return;
    }
    // The simulated arm, then `armlab fake-rx200`'s servo bus on a pty.
    let bus = tempfile::tempdir().unwrap();
    let tty = bus.path().join("ttyRX200");
    let fake = crate::rx200::fake_binary(bus.path(), &tty);
    let url = format!("rx200://{}", tty.display());
    for extra in [&[][..], &["--arm", &url][..]] {
        let seen = watch("rx200", MOVE, extra);
        assert_eq!(seen["server"], "armlab rx200");
        let (compared, moving) = tool_frames_match_fk(&seen, "rx200");
        assert!(
            compared >= 50 && moving >= 5,
            "{extra:?}: {compared} states, {moving} moving"
        );
        let state = &last(&seen, "/arm/state").last().unwrap()["msg"];
        assert_eq!(state["q"].as_array().unwrap().len(), 5, "{state}");
        assert_eq!(state["lower"].as_array().unwrap().len(), 5, "{state}");
        let scene = &last(&seen, "/arm/scene").last().unwrap()["msg"]["entities"];
        assert!(!scene.as_array().unwrap().is_empty(), "the arm is drawn");
    }
    fake.kill();
}

/// The `/arm/state` times (s) and topics an MCAP file gives up to where it can be read (a file
/// cut short has no summary and may end in a torn record).
fn readable(bytes: &[u8]) -> (Vec<f64>, std::collections::BTreeMap<String, usize>) {
    let mut times = Vec::new();
    let mut topics = std::collections::BTreeMap::new();
    let Ok(stream) = mcap::MessageStream::new(bytes) else {
        return (times, topics);
    };
    for m in stream {
        let Ok(m) = m else {
            break;
        };
        *topics.entry(m.channel.topic.clone()).or_insert(0) += 1;
        if m.channel.topic == "/arm/state" {
            let v: Value = serde_json::from_slice(&m.data).unwrap();
            times.push(v["t"].as_f64().unwrap());
        }
    }
    (times, topics)
}

#[test]
fn an_mcap_recording_cut_by_kill_9_reads_up_to_its_last_second() {
    let st = tempfile::tempdir().unwrap();
    let dir = st.path();
    let busy = "for i = 1, 200 do arm.move_j({0.3 * (i % 2), 0, 0, 0, 0, 0}, {speed = 1.0}) end";
    std::fs::write(dir.join("busy.lua"), busy).unwrap();
    let mut armlab = common::bin::armlab()
        .current_dir(dir)
        .args(["run", "busy.lua", "--headless", "--record", "cut"])
        .args(["--record-format", "mcap", "--record-fps", "2", "--sag"])
        .arg(common::fitted_sag_for("lite6"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn();
    let file = dir.join("cut/session.mcap");
    let last_t = || {
        let bytes = std::fs::read(&file).unwrap_or_default();
        readable(&bytes).0.last().copied().unwrap_or(0.0)
    };
    let t0 = Instant::now();
    // The file is read while it is written: what its chunks hold so far.
    while last_t() < 2.0 {
        assert!(t0.elapsed() < Duration::from_secs(30), "no states written");
        std::thread::sleep(Duration::from_millis(100));
    }
    // Station time is real time here: where the run is when it is killed.
    let (t_seen, at) = (last_t(), Instant::now());
    std::thread::sleep(Duration::from_millis(1700));
    let t_killed = t_seen + at.elapsed().as_secs_f64();
    armlab.signal(libc::SIGKILL);
    let _ = armlab.wait();
    let bytes = std::fs::read(&file).unwrap();
    let (times, topics) = readable(&bytes);
    let last = *times.last().unwrap();
    assert!(
        last >= t_killed - 1.0 - 0.3,
        "the file reads to {last:.2} s; the run was killed at {t_killed:.2} s"
    );
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "time order");
    for topic in ["/joints", "/tf", "/arm/scene", "/commands", "/camera/color"] {
        assert!(
            topics.get(topic).is_some_and(|n| *n > 0),
            "{topic}: {topics:?}"
        );
    }
    // MCAP alone: no JSON lines, and replay says where the run is instead.
    assert!(!dir.join("cut/state.jsonl").exists());
    let out = common::bin::armlab()
        .current_dir(dir)
        .args(["replay", "cut", "--headless"])
        .output();
    assert_ne!(out.code(), 0);
    assert!(
        out.text().contains("recorded as MCAP only") && out.text().contains("session.mcap"),
        "{}",
        out.text()
    );
}

/// On the fake Lite 6 controller over loopback: the controller's own flange beside ours.
#[test]
fn the_fake_lite6_is_drawn_with_the_controllers_own_flange() {
    if client().is_none() {
        eprintln!("SKIPPED: needs Node.js and `npm ci --prefix tests/foxglove` (CI has both)");
        return;
    }
    let fake = common::fake_lite6(None);
    let url = fake.url();
    let seen = watch(
        "lite6",
        &MOVE.replace("0, 0.3 }", "0, 0.3, 0 }"),
        &["--arm", &url],
    );
    let (compared, moving) = tool_frames_match_fk(&seen, "lite6");
    assert!(
        compared >= 50 && moving >= 5,
        "{compared} states, {moving} moving"
    );
    let mut pairs = 0;
    for m in last(&seen, "/tf") {
        let tf = m["msg"]["transforms"].as_array().unwrap();
        if let (Some(ours), Some(theirs)) = (in_world(tf, "flange"), in_world(tf, "vendor_flange"))
        {
            let d = (ours - theirs).norm();
            assert!(d < 0.01, "the controller's flange is {d} mm from ours");
            pairs += 1;
        }
    }
    assert!(pairs >= 50, "{pairs} frames with the controller's flange");
}

/// Every panel id in a layout's mosaic tree.
fn panels(tree: &Value, out: &mut Vec<String>) {
    match tree {
        Value::String(id) => out.push(id.clone()),
        Value::Object(split) => {
            panels(&split["first"], out);
            panels(&split["second"], out);
        }
        other => panic!("a layout node that is no panel and no split: {other}"),
    }
}

/// The book's Foxglove layout reads as JSON, places every panel it configures, and shows only
/// channels the view and the MCAP files have.
#[test]
fn the_foxglove_layout_shows_only_channels_armlab_sends() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/src/armlab.foxglove-layout.json");
    let layout: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let configs = layout["configById"].as_object().unwrap();
    let mut placed = Vec::new();
    panels(&layout["layout"], &mut placed);
    placed.sort();
    let mut configured: Vec<String> = configs.keys().cloned().collect();
    configured.sort();
    assert_eq!(placed, configured);
    let known = |topic: &str| CHANNELS.iter().any(|(t, _)| *t == topic);
    let mut shown = Vec::new();
    for (id, c) in configs {
        shown.extend(
            c["topics"]
                .as_object()
                .into_iter()
                .flatten()
                .map(|(t, _)| t.clone()),
        );
        for key in ["imageTopic", "calibrationTopic"] {
            shown.extend(c["imageMode"][key].as_str().map(String::from));
        }
        for key in ["topicToRender", "topicPath"] {
            shown.extend(c[key].as_str().map(String::from));
        }
        for p in c["paths"].as_array().into_iter().flatten() {
            let value = p["value"].as_str().unwrap();
            shown.push(value.split('.').next().unwrap().to_string());
        }
        assert!(id.contains('!'), "{id}: a panel id is TYPE!name");
    }
    assert!(shown.len() >= 10, "{shown:?}");
    for t in &shown {
        assert!(known(t), "the layout shows {t}, which armlab does not send");
    }
}

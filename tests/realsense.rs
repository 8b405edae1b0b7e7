//! The RealSense backend (built with `--features realsense`): with no camera connected, and on
//! librealsense recordings (`.bag`) played through the very pipeline, align block, intrinsics
//! and depth-unit code a live camera goes through — recordings armlab writes from the simulated
//! workcell through a software device, and recordings pyrealsense2's own recorder writes.
#![cfg(feature = "realsense")]

// The integration tests' one way to run the binary, and their timing (tests/station/common).
#[path = "station/common/bin.rs"]
mod bin;
#[path = "station/common/timing.rs"]
mod timing;

use armlab::camera::Camera;
use armlab::camera::model::Intrinsics;
use armlab::camera::realsense::{FilePace, RealSenseCamera, bag};
use armlab::config::workcell::load_workcell;
use armlab::sim::noise::NoiseModel;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn no_device_is_reported_cleanly_and_quickly() {
    let t0 = Instant::now();
    let r = RealSenseCamera::open();
    let took = t0.elapsed();
    match r {
        Err(armlab::camera::CameraError::NoDevice(msg)) => {
            assert!(msg.contains("no RealSense"), "{msg}")
        }
        Err(other) => panic!("expected 'no device', got {other}"),
        Ok(_) => eprintln!("a RealSense is connected: nothing to check here"),
    }
    assert!(took < Duration::from_secs(1), "took {took:?}");
}

/// The binary, run in `dir` (outside the repo) as a student runs it.
fn armlab(dir: &Path, args: &[&str]) -> (bin::Ended, String) {
    // How the process ended counts, not only what it printed (a playback thread once crashed
    // every .bag run at exit, after "task finished"): the helper fails the test on a signal, a
    // panic or a process left behind.
    let out = bin::armlab()
        .args(args)
        .current_dir(dir)
        .env("HOME", dir)
        .env_remove("ARMLAB_ROOT")
        .output();
    let text = out.text();
    (out, text)
}

/// Takes 4 frames, calibrates from the tags, fits the depth bias as calibrate.lua does, and
/// prints the camera's position and the blocks.
const PROBE: &str = r#"
for _ = 1, 4 do assert(cam.frame()) end
local ok, msg = calib.from_tags()
print("CALIB " .. tostring(ok) .. " " .. msg)
print("DEPTH " .. select(2, calib.fit_depth()))
local m = assert(calib.extrinsics())
-- The camera's position: -Rᵀ·t of world → camera.
local p = {}
for j = 1, 3 do p[j] = -(m[1][j] * m[1][4] + m[2][j] * m[2][4] + m[3][j] * m[3][4]) end
print(string.format("CAM %.4f %.4f %.4f", p[1], p[2], p[3]))
for _, b in ipairs(assert(vision.blocks())) do
  print(string.format("BLOCK %s %.3f %.3f %.3f", b.colour, b.x, b.y, b.z))
end
"#;

struct Seen {
    camera: [f64; 3],
    blocks: Vec<(String, f64, f64, f64)>,
}

fn seen(text: &str) -> Seen {
    let nums = |l: &str| -> Vec<f64> {
        l.split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect()
    };
    let cam = text
        .lines()
        .find_map(|l| l.split("CAM ").nth(1))
        .unwrap_or_else(|| panic!("no camera position in\n{text}"));
    let c = nums(cam);
    Seen {
        camera: [c[0], c[1], c[2]],
        blocks: text
            .lines()
            .filter_map(|l| l.split("BLOCK ").nth(1))
            .map(|l| {
                let colour = l.split_whitespace().next().unwrap().to_string();
                let n = nums(l);
                (colour, n[0], n[1], n[2])
            })
            .collect(),
    }
}

/// One layout: recorded to a .bag by `armlab record`, then the probe on `--camera sim` and on
/// `--camera realsense:FILE.bag` — the same calibration and the same blocks.
fn sim_and_bag_agree(dir: &Path, seed: u64, scene: Option<&str>) -> (f64, f64, usize) {
    let seed_s = seed.to_string();
    let mut scene_args = Vec::new();
    if let Some(s) = scene {
        scene_args.extend(["--scene", s]);
    }
    let bag = format!("cell_{seed}.bag");
    // More frames than the probe takes, so both cameras give it the same ones.
    let mut rec = vec![
        "record",
        bag.as_str(),
        "--camera",
        "sim",
        "--frames",
        "8",
        "--seed",
        &seed_s,
    ];
    rec.extend(&scene_args);
    let (out, text) = armlab(dir, &rec);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("recorded 8 frames"), "{text}");
    let probe = |camera: &str| {
        let mut run = vec![
            "run",
            "probe.lua",
            "--headless",
            "--speed",
            "max",
            "--seed",
            &seed_s,
            "--camera",
            camera,
        ];
        run.extend(&scene_args);
        let (out, text) = armlab(dir, &run);
        assert_eq!(out.status.code(), Some(0), "{camera}: {text}");
        assert!(text.contains("CALIB true"), "{camera}: {text}");
        (seen(&text), text)
    };
    let (sim, sim_text) = probe("sim");
    let (played, bag_text) = probe(&format!("realsense:{bag}"));
    let dcam = (0..3)
        .map(|i| (sim.camera[i] - played.camera[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(
        dcam <= 0.5,
        "seed {seed}: the camera {:?} from the bag, {:?} from the sim camera ({dcam:.3} mm)",
        played.camera,
        sim.camera
    );
    assert_eq!(
        played.blocks.len(),
        sim.blocks.len(),
        "seed {seed}: blocks\nsim:\n{sim_text}\nbag:\n{bag_text}"
    );
    let mut worst = 0.0f64;
    for b in &sim.blocks {
        let (hit, e) = played
            .blocks
            .iter()
            .map(|p| (p, (p.1 - b.1).hypot(p.2 - b.2)))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        assert_eq!(hit.0, b.0, "seed {seed}: {b:?} seen as {hit:?}");
        assert!(
            e <= 1.0,
            "seed {seed}: {b:?} at {e:.2} mm in the bag's frames ({hit:?})\nsim:\n{sim_text}\nbag:\n{bag_text}"
        );
        worst = worst.max(e);
    }
    (dcam, worst, sim.blocks.len())
}

/// Test what ships: the binary records the simulated workcell as a .bag (depth from its own
/// L515-like sensor) and plays it back through librealsense, on three layouts and noise seeds
/// with the workcell's default noise, and two more in a station folder whose workcell asks for
/// the `l515` preset.
#[test]
fn a_recording_of_the_sim_gives_the_sim_cameras_calibration_and_blocks() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("probe.lua"), PROBE).unwrap();
    let station = tmp.path().join("station");
    let (out, text) = armlab(tmp.path(), &["init", "station"]);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let wc = station.join("config/workcell.toml");
    let toml = std::fs::read_to_string(&wc).unwrap();
    assert!(toml.contains("preset = \"default\""), "{toml}");
    std::fs::write(
        &wc,
        toml.replace("preset = \"default\"", "preset = \"l515\""),
    )
    .unwrap();
    std::fs::write(station.join("probe.lua"), PROBE).unwrap();
    let cases: [(&Path, &str, u64, Option<&str>); 5] = [
        (tmp.path(), "default", 0, None),
        (tmp.path(), "default", 5, Some("random")),
        (tmp.path(), "default", 17, Some("random")),
        (&station, "l515", 3, Some("random")),
        (&station, "l515", 12, Some("random")),
    ];
    for (dir, noise, seed, scene) in cases {
        let (dcam, worst, n) = sim_and_bag_agree(dir, seed, scene);
        eprintln!(
            "{noise} noise, seed {seed} {}: camera {dcam:.3} mm apart, {n} blocks, worst centre {worst:.3} mm",
            scene.unwrap_or("workcell")
        );
    }
}

fn close_f32(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * b.abs().max(1.0)
}

fn same_intrinsics(read: &Intrinsics, written: &Intrinsics) -> bool {
    read.width == written.width
        && read.height == written.height
        && [
            (read.fx, written.fx),
            (read.fy, written.fy),
            (read.cx, written.cx),
            (read.cy, written.cy),
        ]
        .iter()
        .chain(
            read.dist
                .iter()
                .zip(written.dist.iter())
                .map(|(a, b)| (*a, *b))
                .collect::<Vec<_>>()
                .iter(),
        )
        .all(|(a, b)| close_f32(*a, *b))
}

fn sim_bag(
    dir: &Path,
    noise: NoiseModel,
    frames: usize,
) -> (PathBuf, armlab::config::workcell::Workcell) {
    let w = load_workcell("workcell").unwrap();
    let path = dir.join("sim.bag");
    let n = bag::write_sim(&path, &w, noise, frames, None).unwrap();
    assert_eq!(n, frames);
    (path, w)
}

/// What the file says is what was written (to librealsense's f32 precision), frames come in
/// order and deterministically, and at the end the last frame repeats.
#[test]
fn a_sim_recording_holds_the_layout_written_and_plays_frame_by_frame() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, w) = sim_bag(
        tmp.path(),
        NoiseModel {
            seed: 3,
            ..w_noise()
        },
        3,
    );
    let mut cam = RealSenseCamera::open_file(&path, FilePace::AsAsked).unwrap();
    assert!(
        same_intrinsics(&cam.intrinsics(), &w.intrinsics),
        "{:?} vs {:?}",
        cam.intrinsics(),
        w.intrinsics
    );
    assert!(
        close_f32(cam.depth_scale(), w.depth_scale),
        "{}",
        cam.depth_scale()
    );
    let (e, want) = (cam.depth_to_colour(), w.depth_sensor.depth_to_colour);
    assert!(
        (e.r - want.r).abs().max() < 1e-6,
        "{:?} vs {:?}",
        e.r,
        want.r
    );
    assert!(
        (e.p - want.p).abs().max() < 1e-4,
        "{:?} vs {:?}",
        e.p,
        want.p
    );
    assert!(!cam.streams(), "frame by frame on the virtual clock");
    assert!(
        cam.describe().contains("armlab simulated L515"),
        "{}",
        cam.describe()
    );
    let frames: Vec<_> = (0..5).map(|i| cam.frame(i as f64).unwrap()).collect();
    let seqs: Vec<u64> = frames.iter().map(|f| f.seq).collect();
    assert_eq!(seqs, [1, 2, 3, 3, 3], "three frames, then the last again");
    assert!(
        cam.ended() && cam.describe().contains("ended"),
        "{}",
        cam.describe()
    );
    assert_eq!(frames[4].rgb, frames[2].rgb);
    assert_ne!(frames[0].rgb, frames[1].rgb, "each frame its own noise");
    assert_eq!((frames[0].width, frames[0].height), (1280, 720));
    assert_eq!(frames[0].timestamp, 0.0);
    // Deterministic: a second playing gives the same frames.
    let mut again = RealSenseCamera::open_file(&path, FilePace::AsAsked).unwrap();
    for f in &frames[..3] {
        let g = again.frame(0.0).unwrap();
        assert!(
            g.rgb == f.rgb && g.depth == f.depth,
            "frame {} differs on a second playing",
            f.seq
        );
    }
}

fn w_noise() -> NoiseModel {
    load_workcell("workcell").unwrap().noise
}

/// The depth is really mapped: a clean depth image rendered from the depth sensor's own place
/// and lens, carried onto colour, holds at each colour pixel the colour camera's z of what the
/// colour camera sees there (its own clean render), not the depth sensor's z.
#[test]
fn recorded_depth_is_mapped_onto_colour_with_the_recorded_extrinsics_and_lens() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, w) = sim_bag(tmp.path(), NoiseModel::OFF, 1);
    let mut cam = RealSenseCamera::open_file(&path, FilePace::AsAsked).unwrap();
    let f = cam.frame(0.0).unwrap();
    let scene = armlab::sim::render::Scene::from_workcell(&w).unwrap();
    let mut colour = armlab::camera::sim::SimCamera::new(
        scene,
        w.intrinsics,
        w.camera,
        w.depth_scale,
        NoiseModel::OFF,
        1,
    );
    let truth = colour.frame(0.0).unwrap();
    let c2d = w.depth_sensor.depth_to_colour.inverse();
    let (mut errs, mut holes, mut sensor) = (Vec::new(), 0usize, Vec::new());
    let k = &w.intrinsics;
    // All but the image's margins, where the depth sensor's narrower view leaves no depth.
    for v in (40..680).step_by(7) {
        for u in (60..1220).step_by(7) {
            let zc = truth.depth_mm(u, v);
            if zc <= 0.0 {
                continue;
            }
            let got = f.depth_mm(u, v);
            if got <= 0.0 {
                holes += 1;
                continue;
            }
            errs.push((got - zc).abs());
            let zd = c2d.apply(&(k.ray(u as f64, v as f64) * zc)).z;
            sensor.push((got - zd).abs());
        }
    }
    errs.sort_by(f64::total_cmp);
    sensor.sort_by(f64::total_cmp);
    let q = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p) as usize];
    eprintln!(
        "{} pixels: |mapped − colour camera's z| median {:.3} mm, 90 % {:.3} mm, 99 % {:.3} mm; against the depth sensor's own z median {:.3} mm; {holes} holes",
        errs.len(),
        q(&errs, 0.5),
        q(&errs, 0.9),
        q(&errs, 0.99),
        q(&sensor, 0.5)
    );
    assert!(errs.len() > 15_000, "{} pixels", errs.len());
    assert!(
        holes * 50 < errs.len(),
        "{holes} holes among {}",
        errs.len()
    );
    // Each footprint is filled to whole pixels with the nearest depth where they overlap: on
    // the tilted board (about 0.4 mm of depth a pixel) that leaves a tenth or two of a mm, a
    // pixel's worth at the blocks' edges.
    assert!(q(&errs, 0.5) < 0.3, "median {}", q(&errs, 0.5));
    assert!(q(&errs, 0.9) < 0.6, "90 % {}", q(&errs, 0.9));
    // And it is not the depth sensor's z: the 3.7 mm between the sensors shows.
    assert!(
        q(&sensor, 0.5) > 2.0,
        "median against the sensor's z {}",
        q(&sensor, 0.5)
    );
}

/// pyrealsense2, or why not.
fn pyrealsense2() -> Option<()> {
    let ok = Command::new("python3")
        .args(["-c", "import pyrealsense2"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        eprintln!("SKIPPED: needs python3 with pyrealsense2 2.56 (CI installs it)");
    }
    ok.then_some(())
}

fn python_bag(dir: &Path, name: &str, extra: &[&str]) -> (PathBuf, serde_json::Value) {
    let path = dir.join(name);
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/rs_software_bag.py"
    );
    let out = Command::new("timeout")
        .args(["120", "python3", script])
        .arg(&path)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (path, serde_json::from_slice(&out.stdout).unwrap())
}

/// Another producer: pyrealsense2's own software device and recorder, a D400-like layout
/// (BGR8 colour, 320×240 depth in 1 mm units 15 mm to the side) that armlab never writes.
#[test]
fn a_recording_from_pyrealsense2_plays_with_its_layout() {
    let Some(()) = pyrealsense2() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (path, layout) = python_bag(tmp.path(), "py.bag", &["--frames", "5"]);
    let n = |k: &str| layout[k].as_f64().unwrap();
    let c: Vec<f64> = layout["colour"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let d: Vec<f64> = layout["depth"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let mut cam = RealSenseCamera::open_file(&path, FilePace::AsAsked).unwrap();
    let written = Intrinsics {
        width: c[0] as u32,
        height: c[1] as u32,
        fx: c[2],
        fy: c[3],
        cx: c[4],
        cy: c[5],
        dist: [0.0; 5],
    };
    assert!(
        same_intrinsics(&cam.intrinsics(), &written),
        "{:?}",
        cam.intrinsics()
    );
    assert!(
        close_f32(cam.depth_scale(), n("units") * 1000.0),
        "{}",
        cam.depth_scale()
    );
    assert!((cam.depth_to_colour().p.x - n("tx_m") * 1000.0).abs() < 1e-4);
    assert!(
        cam.describe().contains("pyrealsense2 software camera"),
        "{}",
        cam.describe()
    );
    // librealsense's pipeline skips a recording's first frameset: frames 1–4 of 0–4 play, in
    // order (blue is 10 × the frame's number), and BGR became RGB.
    let (w, h) = (written.width as usize, written.height as usize);
    let mut blues = Vec::new();
    let mut last = None;
    for i in 0..6 {
        let f = cam.frame(i as f64).unwrap();
        assert_eq!((f.width, f.height), (w, h));
        for (x, y) in [(0, 0), (100, 50), (639, 479), (320, 240)] {
            let p = &f.rgb[(y * w + x) * 3..(y * w + x) * 3 + 3];
            assert_eq!(
                (p[0] as usize, p[1] as usize),
                (255 * x / w, 255 * y / h),
                "({x}, {y})"
            );
        }
        blues.push(f.rgb[2]);
        last = Some(f);
    }
    assert_eq!(blues, [10, 20, 30, 40, 40, 40]);
    assert!(cam.ended());
    // Aligned to colour: the box's left edge at the colour pixel the extrinsics put it.
    let f = last.unwrap();
    let (floor, top) = (n("floor_mm"), n("box_mm"));
    let bx = layout["box"].as_array().unwrap();
    let (x0, y0, y1) = (
        bx[0].as_f64().unwrap(),
        bx[2].as_f64().unwrap(),
        bx[3].as_f64().unwrap(),
    );
    // The depth pixel's left border (x0 − 0.5) at the box's height, moved into the colour frame.
    let x_d = (x0 - 0.5 - d[4]) / d[2] * top;
    let y_d = ((y0 + y1) / 2.0 - d[5]) / d[3] * top;
    let u_edge = c[2] * (x_d + n("tx_m") * 1000.0) / top + c[4];
    let v_row = (c[3] * y_d / top + c[5]).round() as usize;
    let at = |u: f64| f.depth_mm(u.round() as usize, v_row);
    assert!(
        (at(u_edge + 3.0) - top).abs() < 1.5,
        "inside the edge {} (edge at u {u_edge:.1})",
        at(u_edge + 3.0)
    );
    assert!(
        (at(u_edge - 3.0) - floor).abs() < 1.5,
        "outside the edge {} (edge at u {u_edge:.1})",
        at(u_edge - 3.0)
    );
    // Without the extrinsics the edge would be 13 px to the right: u_edge + 3 is box only
    // because the depth was moved.
    assert!(n("tx_m") * 1000.0 * c[2] / top < -10.0);
}

/// Real time: the recording plays on whether or not frames are taken (a 10-frame file, a third
/// of a second, has ended a second later), where frame by frame it waits.
#[test]
fn real_time_playback_runs_on_its_own_clock() {
    let tmp = tempfile::tempdir().unwrap();
    let (path, _) = sim_bag(
        tmp.path(),
        NoiseModel {
            seed: 1,
            ..w_noise()
        },
        10,
    );
    let mut rt = RealSenseCamera::open_file(&path, FilePace::RealTime(1.0)).unwrap();
    assert!(rt.streams());
    std::thread::sleep(Duration::from_millis(1500));
    let f = rt.frame(0.0).unwrap();
    let g = rt.frame(0.0).unwrap();
    assert!(
        rt.ended(),
        "after 1.5 s a 0.33 s recording has ended (frame {})",
        f.seq
    );
    assert_eq!(f.seq, g.seq);
    let mut asked = RealSenseCamera::open_file(&path, FilePace::AsAsked).unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(asked.frame(0.0).unwrap().seq, 1);
    assert!(!asked.ended());
}

/// Bad files through the binary: each error names the file and what is wrong.
#[test]
fn bad_recordings_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("probe.lua"), PROBE).unwrap();
    let (path, _) = sim_bag(
        dir,
        NoiseModel {
            seed: 2,
            ..w_noise()
        },
        2,
    );
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(dir.join("cut.bag"), &bytes[..bytes.len() / 3]).unwrap();
    std::fs::write(
        dir.join("notes.bag"),
        "these are my notes, not a recording\n",
    )
    .unwrap();
    std::fs::create_dir(dir.join("folder.bag")).unwrap();
    let mut cases = vec![
        ("cut.bag", "truncated or damaged"),
        ("notes.bag", "not a librealsense recording"),
        ("missing.bag", "cannot read the recording missing.bag"),
        ("folder.bag", "is a folder"),
    ];
    if pyrealsense2().is_some() {
        python_bag(
            dir,
            "depth_only.bag",
            &["--frames", "2", "--without", "colour"],
        );
        python_bag(
            dir,
            "colour_only.bag",
            &["--frames", "2", "--without", "depth"],
        );
        cases.push(("depth_only.bag", "it lacks a colour stream"));
        cases.push(("colour_only.bag", "it lacks a depth stream"));
    }
    for (file, says) in cases {
        let camera = format!("realsense:{file}");
        let (out, text) = armlab(
            dir,
            &[
                "run",
                "probe.lua",
                "--headless",
                "--speed",
                "max",
                "--camera",
                &camera,
            ],
        );
        assert_ne!(out.status.code(), Some(0), "{file}: {text}");
        assert!(
            text.contains(file) && text.contains(says),
            "{file}: expected {says:?} in\n{text}"
        );
        eprintln!("{file}: {}", text.lines().last().unwrap_or(""));
    }
}

/// A generated family of damaged recordings played to the end through the binary: a 3-frame
/// recording cut at 12 places and with bytes overwritten at 12 places (chunk headers, index,
/// frame data), each run by a task that asks for more frames than the file holds. Every run
/// ends by itself (no signal: the exit crash after "task finished" was one), either finished
/// or failed with a message naming the file; none hangs.
#[test]
fn damaged_recordings_played_to_the_end_end_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let (path, _) = sim_bag(
        dir,
        NoiseModel {
            seed: 5,
            ..w_noise()
        },
        3,
    );
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(
        dir.join("play.lua"),
        "for i = 1, 8 do local f, e = cam.frame() if not f then error(e) end end print('PLAYED')\n",
    )
    .unwrap();
    // SplitMix64: the same places on every run, so a failure names a file one can rebuild.
    let mut s = 0x5EED_u64;
    let mut next = move || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    let mut damaged = Vec::new();
    for i in 0..12 {
        let cut = 16 + (next() as usize) % (bytes.len() - 16);
        damaged.push((format!("cut_{i}.bag"), bytes[..cut].to_vec()));
        let mut b = bytes.clone();
        let at = (next() as usize) % (b.len() - 64);
        for k in 0..(1 + next() as usize % 48) {
            b[at + k] = next() as u8;
        }
        damaged.push((format!("spoilt_{i}.bag"), b));
    }
    let (mut finished, mut refused) = (0, 0);
    for (name, b) in &damaged {
        std::fs::write(dir.join(name), b).unwrap();
        let camera = format!("realsense:{name}");
        let t0 = Instant::now();
        let (out, text) = armlab(
            dir,
            &[
                "run",
                "play.lua",
                "--headless",
                "--speed",
                "max",
                "--timeout",
                "60",
                "--camera",
                &camera,
            ],
        );
        match out.status.code() {
            Some(0) => {
                assert!(text.contains("PLAYED"), "{name}: {text}");
                finished += 1;
            }
            Some(_) => {
                assert!(
                    text.contains(name.as_str()),
                    "{name}: the error does not name the file:\n{text}"
                );
                refused += 1;
            }
            None => unreachable!("armlab() checks for a signal"),
        }
        eprintln!(
            "{name}: exit {:?} in {:.1} s: {}",
            out.status.code(),
            t0.elapsed().as_secs_f64(),
            text.lines().last().unwrap_or("")
        );
    }
    eprintln!(
        "{} damaged recordings: {finished} played, {refused} refused",
        damaged.len()
    );
}

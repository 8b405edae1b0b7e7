//! The simulated camera: a clean render of the workcell, tags found where geometry puts them,
//! and pixel ↔ world on the board's grid.

use armlab::camera::model::{deproject, project};
use armlab::config::workcell::load_workcell;
use armlab::sim::render::Scene;
use armlab::sim::tiles::render;
use armlab::vision::tags::TagDetector;

/// True if the board point `p` is seen by the camera (no block in front of it): the clean
/// render's depth there is the board's.
fn visible(w: &armlab::config::workcell::Workcell, p: &nalgebra::Vector3<f64>) -> bool {
    let img = clean();
    match project(&w.intrinsics, &w.camera, p) {
        Some((u, v, z)) => {
            let (u, v) = (u.round(), v.round());
            u >= 0.0
                && v >= 0.0
                && (u as usize) < img.width
                && (v as usize) < img.height
                && (img.depth_mm(u as usize, v as usize) - z).abs() < 5.0
        }
        None => false,
    }
}

/// The clean render, made once for the tests that use it (rendering is the slow part here).
fn clean() -> &'static armlab::sim::render::Image {
    static CLEAN: std::sync::OnceLock<armlab::sim::render::Image> = std::sync::OnceLock::new();
    CLEAN.get_or_init(|| {
        let w = load_workcell("workcell").unwrap();
        let scene = Scene::from_workcell(&w).unwrap();
        render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 4)
    })
}

#[test]
fn clean_render_shows_all_four_tags_within_half_a_pixel() {
    let w = load_workcell("workcell").unwrap();
    let img = clean();
    let mut det = TagDetector::new(1.0).unwrap();
    let found = det.detect(&img.grey(), img.width, img.height).unwrap();
    let ids: Vec<u32> = found.iter().map(|d| d.id).collect();
    assert_eq!(ids, vec![1, 2, 3, 4], "{found:?}");
    let mut worst = 0.0f64;
    for d in &found {
        let t = w.tags.iter().find(|t| t.id == d.id).unwrap();
        for (c, world) in d.corners.iter().zip(t.corners()) {
            let (u, v, _) = project(&w.intrinsics, &w.camera, &world).unwrap();
            worst = worst.max((c[0] - u).hypot(c[1] - v));
        }
    }
    eprintln!("worst corner error {worst:.3} px");
    assert!(worst < 0.5, "worst corner error {worst} px");
}

#[test]
fn pixel_to_world_at_grid_intersections_on_a_clean_render() {
    let w = load_workcell("workcell").unwrap();
    let img = clean();
    let mut worst = 0.0f64;
    let mut count = 0;
    let b = &w.board;
    let mut x = (b.x[0] / b.grid).ceil() * b.grid;
    while x <= b.x[1] {
        let mut y = (b.y[0] / b.grid).ceil() * b.grid;
        while y <= b.y[1] {
            let p = nalgebra::Vector3::new(x, y, 0.0);
            if !visible(&w, &p) {
                y += b.grid;
                continue;
            }
            if let Some((u, v, _)) = project(&w.intrinsics, &w.camera, &p) {
                let (ui, vi) = (u.round(), v.round());
                if ui >= 0.0 && vi >= 0.0 && (ui as usize) < img.width && (vi as usize) < img.height
                {
                    let z = img.depth_mm(ui as usize, vi as usize);
                    // The depth is the pixel centre's; deproject at the exact intersection's
                    // pixel with it, as a user clicking on the intersection would.
                    let back = deproject(&w.intrinsics, &w.camera, ui, vi, z);
                    let on_board = deproject(
                        &w.intrinsics,
                        &w.camera,
                        u,
                        v,
                        project(&w.intrinsics, &w.camera, &p).unwrap().2,
                    );
                    assert!((on_board - p).norm() < 1e-9);
                    // Rounding to the pixel moves the point by up to half a pixel (~0.6 mm).
                    worst = worst.max((back.z - p.z).abs());
                    count += 1;
                }
            }
            y += b.grid;
        }
        x += b.grid;
    }
    eprintln!("{count} grid intersections, worst z error {worst:.3} mm");
    assert!(count > 100);
    assert!(worst <= 1.0, "worst {worst} mm");
}

#[test]
fn calibration_from_a_clean_render_recovers_the_camera() {
    let w = load_workcell("workcell").unwrap();
    let img = clean();
    let mut det = TagDetector::new(1.0).unwrap();
    let found = det.detect(&img.grey(), img.width, img.height).unwrap();
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &found).unwrap();
    let dp = (cal.pose.position() - w.camera.position()).norm();
    let dr = armlab::kin::pose::rotation_angle_between(
        &cal.pose.world_to_camera().r,
        &w.camera.world_to_camera().r,
    )
    .to_degrees();
    eprintln!(
        "camera position error {dp:.3} mm, orientation {dr:.4}°, rms {:.3} px",
        cal.rms_px
    );
    assert!(dp < 1.0 && dr < 0.05, "{dp} mm {dr}°");
    assert_eq!(cal.tags, vec![1, 2, 3, 4]);
    // The direction of the matrix: world → camera takes the true camera position to the
    // camera's origin and a board point in front of it (positive z); the inverse would not.
    let origin = cal.pose.world_to_camera().apply(&w.camera.position());
    assert!(origin.norm() < 1.0, "{origin}");
    let centre = cal
        .pose
        .world_to_camera()
        .apply(&nalgebra::Vector3::new(200.0, 0.0, 0.0));
    assert!(centre.z > 800.0, "{centre}");
    let swapped = cal.pose.camera_to_world().apply(&w.camera.position());
    assert!(swapped.norm() > 100.0, "a swapped matrix is caught");
    // Too few tags: a message a person understands, not a crash.
    let err = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &found[..2]).unwrap_err();
    assert!(
        matches!(err, armlab::vision::error::VisionError::Unseen(_)),
        "{err:?}"
    );
    assert!(err.to_string().contains("at least 3"), "{err}");
    // A tag moved on the board (its detection no longer matches its configured place) is
    // rejected as an outlier.
    let mut moved = found.clone();
    for c in moved[0].corners.iter_mut() {
        c[0] += 25.0;
    }
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &moved).unwrap();
    assert_eq!(cal.tags.len(), 3);
    assert_eq!(cal.rejected.len(), 1);
}

use armlab::camera::Camera;
use armlab::camera::sim::SimCamera;
use armlab::sim::noise::NoiseModel;
use armlab::vision::geometry::{DepthCorrection, DepthFill, pixel_to_world};

fn noisy_camera(seed: u64) -> (armlab::config::workcell::Workcell, SimCamera) {
    let w = load_workcell("workcell").unwrap();
    let scene = Scene::from_workcell(&w).unwrap();
    let cam = SimCamera::new(
        scene,
        w.intrinsics,
        w.camera,
        w.depth_scale,
        NoiseModel::default_with_seed(seed),
        2,
    );
    (w, cam)
}

#[test]
fn calibration_with_the_default_noise_model() {
    let (w, mut cam) = noisy_camera(1);
    let frame = cam.frame(0.0).unwrap();
    let mut det = TagDetector::new(1.0).unwrap();
    let found = det
        .detect(&frame.grey(), frame.width, frame.height)
        .unwrap();
    assert_eq!(found.len(), 4, "{found:?}");
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &found).unwrap();
    let dp = (cal.pose.position() - w.camera.position()).norm();
    let dr = armlab::kin::pose::rotation_angle_between(
        &cal.pose.world_to_camera().r,
        &w.camera.world_to_camera().r,
    )
    .to_degrees();
    eprintln!(
        "noisy: camera position error {dp:.3} mm, orientation {dr:.4}°, rms {:.3} px",
        cal.rms_px
    );
    assert!(dp < 5.0 && dr < 0.3, "{dp} mm {dr}°");
}

#[test]
fn depth_bias_correction_brings_the_board_to_z_zero() {
    let (w, mut cam) = noisy_camera(2);
    let frame = cam.frame(0.0).unwrap();
    let mut det = TagDetector::new(1.0).unwrap();
    let found = det
        .detect(&frame.grey(), frame.width, frame.height)
        .unwrap();
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &found).unwrap();
    let (corr, report) = DepthCorrection::fit(&frame, &cal.pose, &w.board).unwrap();
    let (mut before, mut after, mut n) = (0.0f64, 0.0f64, 0);
    let b = &w.board;
    let mut x = (b.x[0] / b.grid).ceil() * b.grid;
    while x <= b.x[1] {
        let mut y = (b.y[0] / b.grid).ceil() * b.grid;
        while y <= b.y[1] {
            let p = nalgebra::Vector3::new(x, y, 0.0);
            if !visible(&w, &p) {
                y += b.grid;
                continue;
            }
            if let Some((u, v, _)) = project(&w.intrinsics, &w.camera, &p) {
                let (u, v) = (u.round(), v.round());
                if u >= 2.0
                    && v >= 2.0
                    && u < (frame.width - 2) as f64
                    && v < (frame.height - 2) as f64
                {
                    let raw =
                        pixel_to_world(&frame, &cal.pose, u, v, DepthFill::Median, None).unwrap();
                    let fixed =
                        pixel_to_world(&frame, &cal.pose, u, v, DepthFill::Median, Some(&corr))
                            .unwrap();
                    before = before.max(raw.z.abs());
                    after = after.max(fixed.z.abs());
                    n += 1;
                }
            }
            y += b.grid;
        }
        x += b.grid;
    }
    eprintln!(
        "{n} grid points: worst |z| {before:.2} mm before, {after:.2} mm after the correction (plane rms {:.2} → {:.2} mm over {} pixels)",
        report.before_rms_mm, report.after_rms_mm, report.samples
    );
    assert!(n > 100);
    assert!(before > 5.0, "the bias is there to correct: {before}");
    assert!(after <= 2.0, "after correction: {after} mm");
}

#[test]
fn a_hole_in_depth_is_an_error_unless_filled() {
    let (_, mut cam) = noisy_camera(3);
    let mut frame = cam.frame(0.0).unwrap();
    let (u, v) = (640, 360);
    frame.depth[v * frame.width + u] = 0;
    let pose = *cam.true_pose();
    let (uf, vf) = (u as f64, v as f64);
    let e = pixel_to_world(&frame, &pose, uf, vf, DepthFill::Exact, None).unwrap_err();
    assert!(
        matches!(e, armlab::vision::error::VisionError::OutOfView(_)),
        "{e:?}"
    );
    assert!(e.to_string().contains("no depth"), "{e}");
    assert!(pixel_to_world(&frame, &pose, uf, vf, DepthFill::Median, None).is_ok());
}

#[test]
fn tracking_finds_the_same_tags_as_full_frame_detection() {
    let (w, mut cam) = noisy_camera(4);
    let mut full = TagDetector::new(1.0).unwrap();
    let mut tracker = armlab::vision::tag_tracker::TagTracker::new(
        TagDetector::new(TagDetector::STATION_DECIMATION).unwrap(),
        w.tags.clone(),
    );
    for _ in 0..2 {
        let f = cam.frame(0.0).unwrap();
        let g = f.grey();
        let a = full.detect(&g, f.width, f.height).unwrap();
        let b = tracker.detect(&g, f.width, f.height).unwrap();
        assert_eq!(a.len(), 4);
        assert_eq!(
            a.iter().map(|d| d.id).collect::<Vec<_>>(),
            b.iter().map(|d| d.id).collect::<Vec<_>>()
        );
        // The windows see less context than the full frame (the threshold is adaptive), so
        // corners differ by up to a few tenths of a pixel; both must be right.
        for (x, y) in a.iter().zip(&b) {
            let t = w.tags.iter().find(|t| t.id == x.id).unwrap();
            for ((p, q), world) in x.corners.iter().zip(&y.corners).zip(t.corners()) {
                let (u, v, _) = project(&w.intrinsics, &w.camera, &world).unwrap();
                assert!(
                    (p[0] - u).hypot(p[1] - v) < 0.5,
                    "full-frame corner {p:?} vs truth ({u}, {v})"
                );
                assert!(
                    (q[0] - u).hypot(q[1] - v) < 0.5,
                    "tracked corner {q:?} vs truth ({u}, {v})"
                );
            }
        }
    }
}

/// A tag that comes into view where the tracker was not looking (the fixture carried in by the
/// arm) is missed by the window search until the periodic full search, and found at once when
/// the caller asks for the whole frame.
#[test]
fn a_tag_come_into_view_is_found_when_the_whole_frame_is_asked_for() {
    let (w, mut cam) = noisy_camera(4);
    let f = cam.frame(0.0).unwrap();
    let grey = f.grey();
    let all = TagDetector::new(1.0)
        .unwrap()
        .detect(&grey, f.width, f.height)
        .unwrap();
    assert_eq!(all.len(), 4);
    // The first frame without the last tag (painted over white): the tracker tracks three.
    let hidden = &all[3];
    let mut without = grey.clone();
    let (xs, ys): (Vec<f64>, Vec<f64>) = hidden.corners.iter().map(|c| (c[0], c[1])).unzip();
    let lo = |v: &[f64]| v.iter().cloned().fold(f64::INFINITY, f64::min) as usize - 6;
    let hi = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max) as usize + 6;
    for y in lo(&ys)..hi(&ys) {
        for x in lo(&xs)..hi(&xs) {
            without[y * f.width + x] = 255;
        }
    }
    let mut tracker = armlab::vision::tag_tracker::TagTracker::new(
        TagDetector::new(TagDetector::STATION_DECIMATION).unwrap(),
        // A board of the three tags seen first.
        w.tags
            .iter()
            .filter(|t| all[..3].iter().any(|d| d.id == t.id))
            .cloned()
            .collect(),
    );
    let ids = |d: &[armlab::vision::tags::TagDetection]| d.iter().map(|t| t.id).collect::<Vec<_>>();
    let first = tracker.detect(&without, f.width, f.height).unwrap();
    assert_eq!(ids(&first), ids(&all[..3]));
    // The tag appears: the windows around the three do not reach it.
    let tracked = tracker.detect(&grey, f.width, f.height).unwrap();
    assert_eq!(
        ids(&tracked),
        ids(&all[..3]),
        "the window search is the cheap path"
    );
    tracker.search_whole_next();
    let whole = tracker.detect(&grey, f.width, f.height).unwrap();
    assert_eq!(ids(&whole), ids(&all));
    // Once seen it is tracked.
    let after = tracker.detect(&grey, f.width, f.height).unwrap();
    assert_eq!(ids(&after), ids(&all));
}

#[test]
fn workspace_view_keeps_the_grid_square_and_round_trips() {
    let (w, mut cam) = noisy_camera(5);
    let frame = cam.frame(0.0).unwrap();
    let mut det = TagDetector::new(1.0).unwrap();
    let found = det
        .detect(&frame.grey(), frame.width, frame.height)
        .unwrap();
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &found).unwrap();
    let view = armlab::vision::workspace::WorkspaceView::new(
        &w.intrinsics,
        &cal.pose,
        &w.board,
        1280,
        720,
    )
    .unwrap();
    let (vw, vh) = view.size;
    // The board's aspect ratio is kept.
    let aspect = (w.board.y[1] - w.board.y[0]) / (w.board.x[1] - w.board.x[0]);
    assert!((vw as f64 / vh as f64 - aspect).abs() < 0.01);
    // Grid lines are parallel to the view's edges: every point of a line of constant x lands
    // on the same view row, of constant y on the same column.
    let b = &w.board;
    let mut worst = 0.0f64;
    for i in 0..=8 {
        let x = b.x[0] + 50.0 + 50.0 * i as f64;
        for j in 0..=16 {
            let y = b.y[0] + 50.0 + 50.0 * j as f64;
            let (u, v, _) =
                project(&w.intrinsics, &cal.pose, &nalgebra::Vector3::new(x, y, 0.0)).unwrap();
            let (vx, vy) = view.image_to_view(u, v);
            worst = worst
                .max((vy - (x - b.x[0]) * view.scale).abs())
                .max((vx - (y - b.y[0]) * view.scale).abs());
        }
    }
    assert!(
        worst < 0.01,
        "grid points off their rows/columns by {worst} px"
    );
    // Round trip: a view pixel → image pixel → world (with corrected depth) is the board point
    // under it.
    let (corr, _) = DepthCorrection::fit(&frame, &cal.pose, &w.board).unwrap();
    let (mut worst_rt, mut n) = (0.0f64, 0);
    for (vx, vy) in [
        (200.0, 100.0),
        (640.0, 355.0),
        (1000.0, 600.0),
        (300.0, 500.0),
    ] {
        let (u, v) = view.view_to_image(vx, vy);
        let expect = view.view_to_board(vx, vy);
        let got = pixel_to_world(&frame, &cal.pose, u, v, DepthFill::Median, Some(&corr)).unwrap();
        worst_rt = worst_rt.max((got - expect).norm());
        n += 1;
    }
    assert_eq!(n, 4);
    // Rounding to the image pixel moves the point by up to ~0.7 mm on the board.
    eprintln!("workspace round trip: worst {worst_rt:.2} mm");
    assert!(worst_rt < 2.0, "round trip off by {worst_rt} mm");
    let warped = view.warp(&frame);
    assert_eq!(warped.len(), vw * vh * 3);
}

/// A camera that hands out frames rendered beforehand.
struct Canned(Vec<armlab::camera::Frame>, usize);

impl Camera for Canned {
    fn describe(&self) -> String {
        "canned".into()
    }
    fn intrinsics(&self) -> armlab::camera::model::Intrinsics {
        self.0[0].intrinsics
    }
    fn frame(&mut self, _now: f64) -> Result<armlab::camera::Frame, armlab::camera::CameraError> {
        self.1 += 1;
        Ok(self.0[(self.1 - 1) % self.0.len()].clone())
    }
}

#[test]
fn record_then_replay_gives_identical_detections() {
    // Ten noisy frames from the simulator (one ray a pixel, to keep the test quick).
    let w = load_workcell("workcell").unwrap();
    let scene = Scene::from_workcell(&w).unwrap();
    let mut sim = SimCamera::new(
        scene,
        w.intrinsics,
        w.camera,
        w.depth_scale,
        NoiseModel::default_with_seed(6),
        1,
    );
    let frames: Vec<_> = (0..10)
        .map(|i| sim.frame(i as f64 / 30.0).unwrap())
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let mut canned = Canned(frames.clone(), 0);
    assert_eq!(
        armlab::camera::replay::record(&mut canned, dir.path(), 10, 0.0, 1.0 / 30.0).unwrap(),
        10
    );
    let mut replay = armlab::camera::replay::ReplayCamera::open(dir.path()).unwrap();
    let mut det = TagDetector::new(1.0).unwrap();
    for (i, a) in frames.iter().enumerate() {
        let b = replay.frame(i as f64 / 30.0).unwrap();
        assert_eq!(a.rgb, b.rgb, "frame {i}: RGB survives PNG exactly");
        assert_eq!(
            a.depth, b.depth,
            "frame {i}: 16-bit depth survives PNG exactly"
        );
        assert_eq!(a.intrinsics, b.intrinsics);
        let da = det.detect(&a.grey(), a.width, a.height).unwrap();
        let db = det.detect(&b.grey(), b.width, b.height).unwrap();
        assert_eq!(da, db, "frame {i}");
        assert_eq!(da.len(), 4);
    }
    let err = armlab::camera::replay::ReplayCamera::open(&dir.path().join("nope"))
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("not a recording"), "{err}");
}

#[test]
fn calibrate_script_on_the_simulated_station() {
    use armlab::runtime::TaskStatus;
    use armlab::runtime::builder::CameraChoice;
    let dir = tempfile::tempdir().unwrap();
    let script = std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/tasks/calibrate.lua"
    ));
    let station = |seed: u64| {
        let (w, cam) = noisy_camera(seed);
        let rt = crate::common::bare_station(script)
            .data_dir(dir.path())
            .arg("images", "true")
            .workcell(w.clone())
            .camera(CameraChoice::Given(Box::new(cam)))
            .build()
            .unwrap();
        (rt, w)
    };
    let (mut rt, w) = station(9);
    rt.start();
    let status = rt.run_until_done(10.0, |_| {});
    let log: String = rt
        .snapshot()
        .log
        .iter()
        .map(|l| format!("{}\n", l.text))
        .collect();
    assert_eq!(status, TaskStatus::Finished, "{log}");
    assert!(log.contains("calibrated from tags [1, 2, 3, 4]"), "{log}");
    assert!(dir.path().join("tags.png").is_file() && dir.path().join("workspace.png").is_file());
    // Saved, and loaded by the next station on the same data directory.
    let saved = armlab::vision::extrinsics::Extrinsics::load(&dir.path().join("calibration.json"))
        .unwrap()
        .unwrap();
    assert!((saved.pose.position() - w.camera.position()).norm() < 5.0);
    let (rt2, _) = station(10);
    assert!(
        rt2.snapshot().camera.unwrap().position.is_some(),
        "the calibration was loaded at start"
    );
}

#[test]
fn blocks_from_the_config_are_drawn_with_their_colours_and_heights() {
    let w = load_workcell("workcell").unwrap();
    assert_eq!(w.blocks.len(), 3);
    assert_eq!(
        w.blocks[1].base[2], 38.0,
        "the small block stands on the large one"
    );
    let scene = Scene::from_workcell(&w).unwrap();
    let img = render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 1);
    // The top of the stack: blue, 63 mm above the board.
    let top = nalgebra::Vector3::new(250.0, 100.0, 63.0);
    let (u, v, z) = project(&w.intrinsics, &w.camera, &top).unwrap();
    let (u, v) = (u.round() as usize, v.round() as usize);
    let px = &img.rgb[(v * img.width + u) * 3..(v * img.width + u) * 3 + 3];
    assert!(px[2] > px[0] && px[2] > px[1], "blue on top, got {px:?}");
    assert!(
        (img.depth_mm(u, v) - z).abs() < 1.0,
        "depth of the top face {} vs {z}",
        img.depth_mm(u, v)
    );
    let green = nalgebra::Vector3::new(200.0, -150.0, 38.0);
    let (u, v, _) = project(&w.intrinsics, &w.camera, &green).unwrap();
    let (u, v) = (u.round() as usize, v.round() as usize);
    let px = &img.rgb[(v * img.width + u) * 3..(v * img.width + u) * 3 + 3];
    assert!(px[1] > px[0] && px[1] > px[2], "green, got {px:?}");
}

/// A station whose tags are turned and moved (its own measured layout in config/workcell.toml):
/// the renderer draws them so, their corners are where `TagPlacement::corners` says, and the
/// calibration from them recovers the camera. Nothing assumes the stock tag layout.
#[test]
fn turned_and_moved_tags_render_where_the_workcell_says_and_calibrate() {
    let stock = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/workcell.toml"),
    )
    .unwrap();
    let start = stock.find("positions = [").unwrap();
    // The list ends at the first line that is only "]".
    let end = start + stock[start..].find("\n]").unwrap() + 2;
    let moved = format!(
        "{}positions = [\n    [1, 120.0, 280.0, 0.5],\n    [2, 80.0, -310.0, -1.2],\n    [3, 390.0, -260.0, 3.0],\n    [4, 410.0, 320.0, 1.5708],\n]{}",
        &stock[..start],
        &stock[end..]
    );
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("workcell.toml");
    std::fs::write(&file, moved).unwrap();
    let w = armlab::config::workcell::load_workcell_file(&file).unwrap();
    assert_eq!(w.tags[1].yaw, -1.2);
    let scene = Scene::from_workcell(&w).unwrap();
    let img = render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 4);
    let mut det = TagDetector::new(1.0).unwrap();
    let found = det.detect(&img.grey(), img.width, img.height).unwrap();
    assert_eq!(found.len(), 4, "{found:?}");
    let mut worst = 0.0f64;
    for d in &found {
        let t = w.tags.iter().find(|t| t.id == d.id).unwrap();
        for (c, world) in d.corners.iter().zip(t.corners()) {
            let (u, v, _) = project(&w.intrinsics, &w.camera, &world).unwrap();
            worst = worst.max((c[0] - u).hypot(c[1] - v));
        }
    }
    assert!(worst < 0.5, "worst corner error {worst} px");
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &found).unwrap();
    let dp = (cal.pose.position() - w.camera.position()).norm();
    eprintln!("turned tags: worst corner {worst:.3} px, camera within {dp:.3} mm");
    assert!(dp < 1.0, "{dp} mm");
}

/// Tags printed turned by 90°, 180° and 270° against the config (issue 16): the calibration
/// says which tag and by how much, uses each at its detected turn, and recovers the camera.
/// Rendered and detected by the AprilTag library, so the corner order is the real one.
#[test]
fn tags_printed_turned_are_named_and_used_as_they_lie() {
    let w = load_workcell("workcell").unwrap();
    let mut printed = w.clone();
    let quarter = std::f64::consts::FRAC_PI_2;
    for (t, k) in printed.tags.iter_mut().zip([0.0, 1.0, 2.0, 3.0]) {
        t.yaw += k * quarter;
    }
    let scene = Scene::from_workcell(&printed).unwrap();
    let img = render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 4);
    let mut det = TagDetector::new(1.0).unwrap();
    let found = det.detect(&img.grey(), img.width, img.height).unwrap();
    assert_eq!(found.len(), 4, "{found:?}");
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &found).unwrap();
    let turns: Vec<(u32, u8)> = cal.turned.iter().map(|t| (t.id, t.quarter_turns)).collect();
    let ids: Vec<u32> = w.tags.iter().map(|t| t.id).collect();
    assert_eq!(turns, vec![(ids[1], 1), (ids[2], 2), (ids[3], 3)]);
    let m = cal.turned[2].message();
    assert!(
        m.contains(&format!("tag {} is rotated 90° clockwise", ids[3])),
        "{m}"
    );
    let dp = (cal.pose.position() - w.camera.position()).norm();
    eprintln!(
        "turned prints: camera within {dp:.3} mm, {:.3} px rms; {m}",
        cal.rms_px
    );
    assert!(dp < 1.0 && cal.rms_px < 0.5, "{dp} mm, {} px", cal.rms_px);
}

/// A tag taped a few degrees crooked (the config says square) is measured through the solved
/// camera and used as it lies, named with its angle; a tag printed at another size disagrees
/// with the others and is left out, said with where the camera would be with it; a tag not seen
/// is named; a clean board says nothing. (Three tags leave the camera up to 2.2 mm off here where
/// four give 0.2 mm: why a three-tag calibration is never silent.)
#[test]
fn a_crooked_moved_or_hidden_tag_is_named_and_a_clean_board_is_silent() {
    let w = load_workcell("workcell").unwrap();
    let calibrate = |printed: &armlab::config::workcell::Workcell, hide: Option<u32>| {
        let scene = Scene::from_workcell(printed).unwrap();
        let img = render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 4);
        let found: Vec<_> = TagDetector::new(1.0)
            .unwrap()
            .detect(&img.grey(), img.width, img.height)
            .unwrap()
            .into_iter()
            .filter(|d| Some(d.id) != hide)
            .collect();
        let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &found).unwrap();
        let dp = (cal.pose.position() - w.camera.position()).norm();
        let said = cal.warnings(&w).join("\n");
        (cal, dp, said)
    };
    let (_, dp, said) = calibrate(&w, None);
    assert!(said.is_empty() && dp < 0.5, "{dp} mm: {said}");
    let id = w.tags[2].id;
    for degrees in [-4.0f64, 4.0, 8.0, 12.0] {
        let mut printed = w.clone();
        printed.tags[2].yaw += degrees.to_radians();
        let (cal, dp, said) = calibrate(&printed, None);
        eprintln!("tag {id} {degrees}° crooked: camera within {dp:.2} mm; {said}");
        assert_eq!(cal.tags.len(), 4, "{said}");
        let way = if degrees > 0.0 {
            "counter-clockwise"
        } else {
            "clockwise"
        };
        let named = (0..=10).any(|tenths| {
            let a = degrees.abs() - 0.5 + f64::from(tenths) / 10.0;
            said.contains(&format!("tag {id} lies turned {a:.1}° {way}"))
        });
        assert!(named, "the angle within 0.5°: {said}");
        assert!(dp < 1.0, "{dp} mm");
    }
    // Printed at 27 mm where the config says 25: its corners disagree with the others', so it
    // is left out and the result said to rest on three tags. (A tag moved along the board is
    // not caught so: the camera's pose takes up a 1.5 mm shift, 7.7 mm off with all four tags
    // reprojecting within 0.4 px.)
    let mut printed = w.clone();
    printed.tags[2].size = 27.0;
    let (cal, dp, said) = calibrate(&printed, None);
    eprintln!("tag {id} printed at 27 mm: camera within {dp:.2} mm; {said}");
    assert!(!cal.tags.contains(&id), "{said}");
    assert!(said.contains(&format!("tag {id} left out")), "{said}");
    assert!(said.contains("from where it would be with it"), "{said}");
    assert!(
        said.contains("calibrated from 3 of the board's 4 tags"),
        "{said}"
    );
    // One tag not seen at all.
    let (_, _, said) = calibrate(&w, Some(id));
    assert!(said.contains(&format!("tag [{id}] not seen")), "{said}");
    assert!(
        said.contains("calibrated from 3 of the board's 4 tags"),
        "{said}"
    );
}

/// The station's full-frame search (decimated 2×, each tag found again at full resolution in a
/// window) against the exhaustive full-resolution search, on every noise preset: the same tags,
/// and corners as close to the truth.
#[test]
fn the_decimated_search_finds_what_the_exhaustive_one_does_on_every_preset() {
    let w = load_workcell("workcell").unwrap();
    let mut exhaustive = TagDetector::new(1.0).unwrap();
    let mut station = TagDetector::new(TagDetector::STATION_DECIMATION).unwrap();
    let (mut worst_a, mut worst_b) = (0.0f64, 0.0f64);
    for preset in armlab::sim::noise::PRESETS {
        for seed in 1..3u64 {
            let mut cam = SimCamera::new(
                Scene::from_workcell(&w).unwrap(),
                w.intrinsics,
                w.camera,
                w.depth_scale,
                NoiseModel::preset(preset, seed).unwrap(),
                2,
            );
            let f = cam.frame(0.0).unwrap();
            let g = f.grey();
            let a = exhaustive.detect(&g, f.width, f.height).unwrap();
            let b = station.detect(&g, f.width, f.height).unwrap();
            let ids = |v: &[armlab::vision::tags::TagDetection]| {
                v.iter().map(|d| d.id).collect::<Vec<_>>()
            };
            assert_eq!(ids(&a), ids(&b), "{preset} seed {seed}");
            assert_eq!(a.len(), 4, "{preset} seed {seed}");
            for (x, y) in a.iter().zip(&b) {
                let t = w.tags.iter().find(|t| t.id == x.id).unwrap();
                for ((p, q), world) in x.corners.iter().zip(&y.corners).zip(t.corners()) {
                    let (u, v, _) = project(&w.intrinsics, &w.camera, &world).unwrap();
                    worst_a = worst_a.max((p[0] - u).hypot(p[1] - v));
                    worst_b = worst_b.max((q[0] - u).hypot(q[1] - v));
                }
            }
        }
    }
    eprintln!("corners vs truth, worst: exhaustive {worst_a:.3} px, station {worst_b:.3} px");
    assert!(
        worst_b < 0.5 && worst_b < worst_a + 0.1,
        "{worst_b} vs {worst_a}"
    );
}

/// The lamp's soft shadows on the board and its highlight on the blocks' tops (`[noise] shadow`
/// and `specular`): a board point just past a block, away from the lamp, is darker with shadows
/// on; one far from the block is not; the top under the highlight is brighter and paler.
#[test]
fn blocks_cast_soft_shadows_and_tops_catch_the_highlight() {
    let w = load_workcell("workcell").unwrap();
    let side = w.cubes.large_mm;
    let lit = |shadow: f64, specular: f64| {
        let mut scene = Scene::from_workcell(&w).unwrap();
        scene.blocks = vec![armlab::sim::render::BlockBody {
            colour: [40, 150, 60],
            size: side,
            base: [150.0, 100.0, 0.0],
            yaw: 0.0,
            shape: armlab::sim::shapes::Shape::Cube,
        }];
        scene.lighting.shadow = shadow;
        scene.lighting.specular = specular;
        render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 2)
    };
    let (flat, lamp) = (lit(0.0, 0.0), lit(0.5, 0.8));
    let at = |img: &armlab::sim::render::Image, x: f64, y: f64, z: f64| {
        let (u, v, _) =
            project(&w.intrinsics, &w.camera, &nalgebra::Vector3::new(x, y, z)).unwrap();
        let i = v.round() as usize * img.width + u.round() as usize;
        let px: Vec<f64> = img.rgb[3 * i..3 * i + 3]
            .iter()
            .map(|c| f64::from(*c))
            .collect();
        (
            px.iter().sum::<f64>() / 3.0,
            px[0].max(px[1]).max(px[2]) - px[0].min(px[1]).min(px[2]),
        )
    };
    // The lamp is up along (0.3, 0.2, 1): the shadow falls toward −x, −y. A board point 2 mm
    // past the block's −y face sees the lamp through the block from 10 mm up (the umbra), and
    // the camera (at +x, y ≈ 0) sees that point past the block's face.
    let (x, y) = (150.0 - 5.0, 100.0 - side / 2.0 - 2.0);
    let (a, _) = at(&flat, x, y, 0.0);
    let (b, _) = at(&lamp, x, y, 0.0);
    assert!(b < 0.7 * a, "shadow: {b} vs {a}");
    let (a, _) = at(&flat, 120.0, -60.0, 0.0);
    let (b, _) = at(&lamp, 120.0, -60.0, 0.0);
    assert!((a - b).abs() < 1.0, "no shadow far away: {b} vs {a}");
    let (l0, s0) = at(&flat, 150.0, 100.0, side);
    let (l1, s1) = at(&lamp, 150.0, 100.0, side);
    eprintln!("top: luma {l0:.0} → {l1:.0}, colour spread {s0:.0} → {s1:.0}");
    assert!(
        l1 > l0 + 5.0 && s1 <= s0,
        "highlight: luma {l0} → {l1}, spread {s0} → {s1}"
    );
}

/// The live stream's thumbnail frames (`Camera::preview_frame`) keep the picture's colour
/// (exposure, white balance, gradient: exactly what the full frame's colour is without
/// grey-level noise) and leave out only the per-pixel noise; the depth stays clean.
#[test]
fn a_preview_frame_has_the_frames_colour_without_its_per_pixel_noise() {
    use armlab::camera::Camera;
    let w = load_workcell("workcell").unwrap();
    let colour_only = NoiseModel {
        exposure: -0.2,
        white_balance: [1.1, 1.0, 0.85],
        gradient: 0.3,
        ..NoiseModel::OFF
    };
    let make = |noise| {
        SimCamera::new(
            Scene::from_workcell(&w).unwrap(),
            w.intrinsics,
            w.camera,
            w.depth_scale,
            noise,
            1,
        )
    };
    let full = make(colour_only).frame(0.0).unwrap();
    let preview = make(colour_only).preview_frame(0.0).unwrap();
    assert!(full.rgb == preview.rgb, "the same colour, byte for byte");
    let clean = make(NoiseModel::OFF).frame(0.0).unwrap();
    assert!(clean.rgb != preview.rgb, "the colour effects are there");
    // With the stock noise: the preview's depth is the clean render's, the full frame's is not,
    // and the two pictures agree on average (the noise is zero-mean).
    let stock = NoiseModel::preset("default", 1).unwrap();
    let noisy = make(stock).frame(0.0).unwrap();
    let preview = make(stock).preview_frame(0.0).unwrap();
    assert_eq!(preview.depth, clean.depth);
    assert_ne!(noisy.depth, clean.depth);
    let mean = |v: &[u8]| v.iter().map(|x| *x as f64).sum::<f64>() / v.len() as f64;
    let (a, b) = (mean(&noisy.rgb), mean(&preview.rgb));
    assert!((a - b).abs() < 0.5, "mean grey {a:.2} against {b:.2}");
}

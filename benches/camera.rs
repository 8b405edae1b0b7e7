//! The simulated camera and the vision on it: rendering a 1280×720 RGB + depth frame, tag
//! detection (exhaustive at full resolution, and the station's decimated search with
//! full-resolution windows), deprojection of a 100-point grid, the calibration solve, and a
//! whole perception frame (grey, tracked tags, blocks with the depth correction), five frames
//! of a still scene fused into one, and the RealSense backend's mapping of its depth sensor's
//! image onto colour.

use armlab::camera::Camera;
use armlab::camera::sim::SimCamera;
use armlab::config::workcell::load_workcell;
use armlab::sim::noise::NoiseModel;
use armlab::sim::render::Scene;
use armlab::vision::geometry::{DepthFill, pixel_to_world};
use armlab::vision::tags::TagDetector;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::time::Duration;

fn benches(c: &mut Criterion) {
    let w = load_workcell("workcell").expect("workcell");
    let scene = Scene::from_workcell(&w).expect("scene");
    let mut cam = SimCamera::new(
        scene,
        w.intrinsics,
        w.camera,
        w.depth_scale,
        NoiseModel::default_with_seed(1),
        2,
    );
    let frame = cam.frame(0.0).expect("frame");
    let grey = frame.grey();
    let mut det = TagDetector::new(1.0).expect("detector");
    let tags = det
        .detect(&grey, frame.width, frame.height)
        .expect("detect");
    assert_eq!(tags.len(), 4);
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &tags).expect("calibration");
    let grid: Vec<(usize, usize)> = (0..10)
        .flat_map(|i| (0..10).map(move |j| (100 + 100 * i, 80 + 55 * j)))
        .collect();

    let mut g = c.benchmark_group("camera");
    g.sample_size(10);
    g.bench_function("render_1280x720_rgb_depth_noise", |b| {
        b.iter(|| black_box(cam.frame(0.0).expect("frame")))
    });
    let five: Vec<armlab::camera::Frame> = (0..5).map(|_| cam.frame(0.0).expect("frame")).collect();
    g.bench_function("fuse_5_frames_1280x720", |b| {
        b.iter(|| black_box(armlab::camera::fuse::fuse(&five).expect("fused")))
    });
    let scene_only = Scene::from_workcell(&w).expect("scene");
    g.bench_function("render_1280x720_clean_no_noise", |b| {
        b.iter(|| {
            black_box(armlab::sim::tiles::render(
                &scene_only,
                &w.intrinsics,
                &w.camera,
                w.depth_scale,
                2,
            ))
        })
    });
    let clean = armlab::sim::tiles::render(&scene_only, &w.intrinsics, &w.camera, w.depth_scale, 2);
    // The live camera's case: the arm moves a little every frame over a cached picture.
    let model = armlab::kin::load::load_robot("lite6").expect("robot");
    let home = model.pose("home").expect("home");
    let mut moving = Scene::from_workcell(&w).expect("scene");
    let mut renderer =
        armlab::sim::tiles::Renderer::new(&w.intrinsics, &w.camera, w.depth_scale, 2);
    let mut step = 0u32;
    g.bench_function("render_1280x720_incremental_arm_moving", |b| {
        b.iter(|| {
            let mut q = home;
            step += 1;
            q.as_mut_slice()[0] = -0.6 + 0.01 * (step % 120) as f64;
            moving.arm = armlab::kin::body::arm_solids(&model, q.as_slice(), 20.0).expect("arm");
            black_box(renderer.render(&moving))
        })
    });
    // What vision computes before each block detection: the arm's pixels at home.
    g.bench_function("arm_mask_1280x720_home", |b| {
        b.iter(|| {
            black_box(
                armlab::vision::arm_mask::ArmMask::new(
                    &model,
                    home.as_slice(),
                    25.0,
                    &w.camera,
                    &w.intrinsics,
                    armlab::vision::arm_mask::ARM_MARGIN_MM,
                )
                .expect("mask"),
            )
        })
    });
    let noise = NoiseModel::default_with_seed(1);
    g.bench_function("noise_1280x720_default_preset", |b| {
        b.iter(|| {
            let (mut rgb, mut depth) = (clean.rgb.clone(), clean.depth.clone());
            noise.apply(
                &mut rgb,
                &mut depth,
                (clean.width, clean.height),
                w.depth_scale,
                w.intrinsics.fx,
                3,
            );
            black_box((rgb, depth))
        })
    });
    let mut station = TagDetector::new(TagDetector::STATION_DECIMATION).expect("detector");
    assert_eq!(
        station
            .detect(&grey, frame.width, frame.height)
            .expect("detect")
            .len(),
        4
    );
    g.bench_function("tag_search_1280x720_station_decimated_plus_windows", |b| {
        b.iter(|| {
            black_box(
                station
                    .detect(&grey, frame.width, frame.height)
                    .expect("detect"),
            )
        })
    });
    // The board's tags after the library: corners fitted to their edges (all four), and a tag
    // the library missed read where the others put it (the last one left out here).
    let read = station
        .detect(&grey, frame.width, frame.height)
        .expect("detect");
    g.bench_function("tag_corners_from_edges_4_tags", |b| {
        b.iter(|| {
            black_box(armlab::vision::tag_edges::refine(
                &w.tags, &frame, &grey, &read,
            ))
        })
    });
    g.bench_function("tag_corners_from_edges_3_tags_and_one_found", |b| {
        b.iter(|| {
            let found = armlab::vision::tag_edges::refine(&w.tags, &frame, &grey, &read[..3]);
            assert_eq!(found.len(), 4);
            black_box(found)
        })
    });
    g.bench_function("tag_detection_1280x720_exhaustive_full_resolution", |b| {
        b.iter(|| {
            black_box(
                det.detect(&grey, frame.width, frame.height)
                    .expect("detect"),
            )
        })
    });
    g.bench_function("full_frame_tags_plus_100_point_deprojection", |b| {
        b.iter(|| {
            let t = station
                .detect(&frame.grey(), frame.width, frame.height)
                .expect("detect");
            let pts: Vec<_> = grid
                .iter()
                .map(|&(u, v)| {
                    pixel_to_world(
                        &frame,
                        &cal.pose,
                        u as f64,
                        v as f64,
                        DepthFill::Median,
                        None,
                    )
                })
                .collect();
            black_box((t, pts))
        })
    });
    // What runs on every frame: tags tracked near where they were, plus the deprojection.
    let mut tracker = armlab::vision::tag_tracker::TagTracker::new(
        TagDetector::new(TagDetector::STATION_DECIMATION).expect("detector"),
        w.tags.clone(),
    );
    tracker
        .detect(&grey, frame.width, frame.height)
        .expect("first frame");
    g.bench_function("tracked_tags_plus_100_point_deprojection", |b| {
        b.iter(|| {
            let t = tracker
                .detect(&frame.grey(), frame.width, frame.height)
                .expect("detect");
            assert_eq!(t.len(), 4);
            let pts: Vec<_> = grid
                .iter()
                .map(|&(u, v)| {
                    pixel_to_world(
                        &frame,
                        &cal.pose,
                        u as f64,
                        v as f64,
                        DepthFill::Median,
                        None,
                    )
                })
                .collect();
            black_box((t, pts))
        })
    });
    g.bench_function("calibration_solve", |b| {
        b.iter(|| {
            black_box(
                armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &tags)
                    .expect("calibration"),
            )
        })
    });
    // The RealSense backend's depth alignment: the L515-like depth sensor's 1024×768 image
    // ([camera.depth]) mapped onto the 1280×720 colour image through its distorted lens, as
    // each live or recorded frame is.
    let ds = w.depth_sensor;
    let mut depth_cam = SimCamera::new(
        Scene::from_workcell(&w).expect("scene"),
        ds.intrinsics,
        ds.pose(&w.camera),
        w.depth_scale,
        NoiseModel::default_with_seed(2),
        1,
    );
    let depth = depth_cam.frame(0.0).expect("depth frame").depth;
    let map = armlab::camera::depth_align::DepthToColour::new(
        &ds.intrinsics,
        &w.intrinsics,
        ds.depth_to_colour,
    );
    g.bench_function("depth_1024x768_mapped_onto_colour_1280x720", |b| {
        b.iter(|| black_box(map.align(black_box(&depth), w.depth_scale)))
    });
    g.finish();
}

criterion_group! {
    name = camera;
    config = Criterion::default().warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
    targets = benches
}
criterion_main!(camera);

//! Block detection on one 1280×720 frame of the simulated workcell with 12 blocks (some
//! stacked) and two distractors, after calibration and the depth correction; and the whole
//! perception frame the station runs on it: grey image, tracked tags, blocks (with the depth
//! correction applied to every pixel's height).

use armlab::camera::Camera;
use armlab::camera::sim::SimCamera;
use armlab::config::workcell::load_workcell;
use armlab::sim::scenes::{SceneSpec, generate};
use armlab::sim::world::World;
use armlab::vision::blocks::detect;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::sync::{Arc, Mutex};

fn benches(c: &mut Criterion) {
    let w = load_workcell("workcell").expect("workcell");
    let spec = SceneSpec {
        blocks: (12, 12),
        max_stack: 2,
        distractors: 2,
        keep_out: w.tags.iter().map(|t| t.centre).collect(),
        ..SceneSpec::of(&w.cubes)
    };
    let mut world = World::new(w.cubes);
    for p in generate(&spec, 3).expect("scene") {
        world.spawn(p).expect("spawn");
    }
    let mut cam = SimCamera::new(
        armlab::sim::render::Scene::from_workcell(&w).expect("scene"),
        w.intrinsics,
        w.camera,
        w.depth_scale,
        w.noise,
        2,
    )
    .with_world(Arc::new(Mutex::new(world)));
    let frame = cam.frame(0.0).expect("frame");
    let mut det = armlab::vision::tags::TagDetector::new(
        armlab::vision::tags::TagDetector::STATION_DECIMATION,
    )
    .expect("detector");
    let tags = det
        .detect(&frame.grey(), frame.width, frame.height)
        .expect("tags");
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &tags).expect("calibration");
    let (corr, _) = armlab::vision::geometry::DepthCorrection::fit(&frame, &cal.pose, &w.board)
        .expect("depth correction");
    let found = detect(&frame, &cal.pose, Some(&corr), &w.vision, None).expect("blocks");
    assert!(found.len() >= 8, "{found:?}");
    let mut g = c.benchmark_group("blocks");
    g.sample_size(20);
    g.bench_function("detect_12_blocks_1280x720", |b| {
        b.iter(|| {
            black_box(detect(&frame, &cal.pose, Some(&corr), &w.vision, None).expect("blocks"))
        })
    });
    let mut tracker = armlab::vision::tag_tracker::TagTracker::new(det, w.tags.clone());
    // One full-frame search, as at start; then frames are tracked, with a full-frame search
    // every FULL_EVERY frames, as on the station.
    tracker
        .detect(&frame.grey(), frame.width, frame.height)
        .expect("tags");
    g.bench_function("perception_frame_1280x720_tracked_tags_and_blocks", |b| {
        b.iter(|| {
            let tags = tracker.detect_frame(&frame).expect("tags");
            assert_eq!(tags.len(), 4);
            black_box(detect(&frame, &cal.pose, Some(&corr), &w.vision, None).expect("blocks"))
        })
    });
    let mut fresh = armlab::vision::tags::TagDetector::new(
        armlab::vision::tags::TagDetector::STATION_DECIMATION,
    )
    .expect("detector");
    g.bench_function(
        "perception_frame_1280x720_full_tag_search_and_blocks",
        |b| {
            b.iter(|| {
                let grey = frame.grey();
                let tags = fresh
                    .detect(&grey, frame.width, frame.height)
                    .expect("tags");
                assert_eq!(tags.len(), 4);
                black_box(detect(&frame, &cal.pose, Some(&corr), &w.vision, None).expect("blocks"))
            })
        },
    );
    g.finish();
}

criterion_group!(blocks, benches);
criterion_main!(blocks);

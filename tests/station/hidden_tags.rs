//! Board tags partly hidden by a block beside them: found where the other tags put them, read
//! from the bits that show, used when their corners are sound, and said.

use armlab::camera::model::project;
use armlab::config::pieces::Colour;
use armlab::config::workcell::{Workcell, load_workcell};
use armlab::sim::world::Piece;
use armlab::vision::evaluate::SceneRig;
use armlab::vision::tag_edges::refine;
use armlab::vision::tags::{TagDetection, TagDetector};

/// A large cube `gap` mm beside tag `i`'s printed pattern (45 mm), on the camera's side: the
/// camera is tilted, so its top edge covers the side of the tag nearest to it in the image.
fn cube_beside(w: &Workcell, i: usize, gap: f64) -> Piece {
    let t = &w.tags[i];
    let eye = w.camera.position();
    let (dx, dy) = (eye.x - t.centre[0], eye.y - t.centre[1]);
    let n = dx.hypot(dy);
    let l = w.cubes.large_mm;
    let d = t.size * 9.0 / 5.0 / 2.0 + l / 2.0 + gap;
    Piece::cube(
        Colour::Blue,
        l,
        [t.centre[0] + d * dx / n, t.centre[1] + d * dy / n, 0.0],
        dy.atan2(dx),
    )
}

/// The frame of `pieces` on the board `printed` (the workcell's unless a test prints another)
/// and what the station's tag search reads in it, partly hidden tags included.
fn seen(
    w: &Workcell,
    printed: &Workcell,
    pieces: Vec<Piece>,
) -> (Vec<TagDetection>, Vec<TagDetection>) {
    let (_, _, frame) = SceneRig::new(printed, pieces).unwrap().run(w, 3).unwrap();
    let read = TagDetector::new(TagDetector::STATION_DECIMATION)
        .unwrap()
        .detect_full_resolution(&frame.grey(), frame.width, frame.height)
        .unwrap();
    let mut tracker = armlab::vision::tag_tracker::TagTracker::new(
        TagDetector::new(TagDetector::STATION_DECIMATION).unwrap(),
        w.tags.clone(),
    );
    (read, tracker.detect_frame(&frame).unwrap())
}

/// The largest distance (px) of a detection's corners from where the true camera sees them.
fn corner_error(w: &Workcell, d: &TagDetection) -> f64 {
    let t = w.tags.iter().find(|t| t.id == d.id).unwrap();
    t.corners()
        .iter()
        .zip(&d.corners)
        .map(|(c, p)| {
            let (u, v, _) = project(&w.intrinsics, &w.camera, c).unwrap();
            (u - p[0]).hypot(v - p[1])
        })
        .fold(0.0, f64::max)
}

/// A large block 12 mm beside each tag in turn covers its outer ring of bits: the AprilTag
/// library drops the tag, the station reads it from the bits that show where the other three
/// put it, with corners as exact as the library's, and the calibration uses all four and says
/// which was partly hidden. 3 mm away the block covers the tag's square: not used, and said.
#[test]
fn a_tag_partly_hidden_by_a_block_beside_it_is_read_from_the_bits_that_show() {
    let w = load_workcell("workcell").unwrap();
    for i in 0..w.tags.len() {
        let id = w.tags[i].id;
        let (read, seen) = seen(&w, &w, vec![cube_beside(&w, i, 12.0)]);
        let ids: Vec<u32> = seen.iter().map(|d| d.id).collect();
        assert_eq!(ids.len(), 4, "tag {id}: {ids:?}");
        let d = seen.iter().find(|d| d.id == id).unwrap();
        let library_read_it = read.iter().any(|r| r.id == id);
        let err = corner_error(&w, d);
        let worst_read = read.iter().map(|r| corner_error(&w, r)).fold(0.0, f64::max);
        eprintln!(
            "tag {id}, block 12 mm beside: library read it: {library_read_it}; {} bits hidden, \
             {} wrong; corners within {err:.3} px (the library's of the others {worst_read:.3})",
            d.hidden, d.hamming
        );
        if library_read_it {
            continue;
        }
        assert!(d.hidden > 0 && d.hamming <= 2, "{d:?}");
        assert!(err < 0.35, "corners {err:.3} px from the truth");
        let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &seen).unwrap();
        let dp = (cal.pose.position() - w.camera.position()).norm();
        let said = cal.warnings(&w).join("\n");
        assert!(cal.is_whole(&w) && dp < 0.5, "camera {dp:.2} mm; {said}");
        assert!(
            said.contains(&format!("tag {id} is partly hidden")),
            "{said}"
        );
    }
    // Close beside the tag the block covers its square: not used, and the calibration says so.
    let (_, seen) = seen(&w, &w, vec![cube_beside(&w, 0, 3.0)]);
    assert!(!seen.iter().any(|d| d.id == w.tags[0].id), "{seen:?}");
    let cal = armlab::vision::extrinsics::from_tags(&w, &w.intrinsics, &seen).unwrap();
    let said = cal.warnings(&w).join("\n");
    assert!(!cal.is_whole(&w) && said.contains("not seen"), "{said}");
}

/// On a clean frame a tag left out of the library's detections is found again where the
/// others put it, every bit right and its corners within a tenth of a pixel of the truth (no
/// farther than the library's); another tag printed where the board has this one is not taken for it, whole or
/// partly hidden.
#[test]
fn a_tag_is_read_only_where_the_board_puts_it_and_only_if_its_code_is_there() {
    let w = load_workcell("workcell").unwrap();
    let (_, _, frame) = SceneRig::new(&w, Vec::new()).unwrap().run(&w, 5).unwrap();
    let grey = frame.grey();
    let all = TagDetector::new(1.0)
        .unwrap()
        .detect(&grey, frame.width, frame.height)
        .unwrap();
    assert_eq!(all.len(), 4);
    // Every read tag's corners fitted again to its edges: nearer the truth than the library's.
    let refined = refine(&w.tags, &frame, &grey, &all);
    for (ours, lib) in refined.iter().zip(&all) {
        let (a, b) = (corner_error(&w, ours), corner_error(&w, lib));
        eprintln!(
            "tag {}: refined corners within {a:.3} px (the library's {b:.3})",
            lib.id
        );
        assert!(
            ours.id == lib.id && a < 0.1 && a <= b,
            "tag {}: {a:.3} px, the library's {b:.3}",
            lib.id
        );
    }
    for (k, lib) in all.iter().enumerate() {
        let others: Vec<TagDetection> = all
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != k)
            .map(|(_, d)| d.clone())
            .collect();
        let again = refine(&w.tags, &frame, &grey, &others);
        assert_eq!(again.len(), 4, "tag {}", lib.id);
        let d = again.iter().find(|d| d.id == lib.id).unwrap();
        let (ours, theirs) = (corner_error(&w, d), corner_error(&w, lib));
        eprintln!(
            "tag {}: corners within {ours:.3} px of the truth (the library's {theirs:.3})",
            lib.id
        );
        assert!(
            d.id == lib.id && d.hamming == 0 && d.hidden == 0 && ours < 0.1 && ours <= theirs,
            "tag {}: {d:?}, corners {ours:.3} px from the truth, the library's {theirs:.3}",
            lib.id
        );
        // From one tag alone nothing is predicted, and its corners stay the library's.
        assert_eq!(refine(&w.tags, &frame, &grey, &others[..1]), others[..1]);
    }
    // Tag 9 printed where the board has the first tag: the library reads 9, and the first tag
    // is not "found" there, whether the block beside it hides part of it or not.
    let mut printed = w.clone();
    printed.tags[0].id = 9;
    for pieces in [Vec::new(), vec![cube_beside(&w, 0, 12.0)]] {
        let (_, seen) = seen(&w, &printed, pieces);
        assert!(!seen.iter().any(|d| d.id == w.tags[0].id), "{seen:?}");
    }
}

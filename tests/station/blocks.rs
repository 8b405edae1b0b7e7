//! Block detection against the simulator's ground truth (Checkpoint 3): random scenes with the
//! default noise model, stacks, distractors, and an empty board.

use crate::common;

use armlab::config::workcell::{load_scene, load_workcell};
use armlab::sim::scenes::touching_rows;
use armlab::sim::world::Piece;
use armlab::vision::evaluate::{evaluate, run_scene};

fn scene(name: &str) -> Vec<Piece> {
    load_scene(name, &load_workcell("workcell").unwrap().cubes)
        .unwrap()
        .iter()
        .map(Piece::from_placement)
        .collect()
}

#[test]
fn twenty_random_scenes_with_the_default_noise() {
    let w = load_workcell("workcell").unwrap();
    let scores = evaluate(&w, 20, 1, 2).unwrap();
    let (mut blocks, mut centre, mut yaw) = (0, 0.0f64, 0.0f64);
    for (i, s) in scores.iter().enumerate() {
        assert!(s.missed.is_empty(), "scene {i}: missed {:?}", s.missed);
        assert_eq!(s.right, s.found, "scene {i}: wrong {:?}", s.wrong);
        assert_eq!(s.level_right, s.found, "scene {i}: levels {:?}", s.wrong);
        assert!(
            s.false_blocks.is_empty(),
            "scene {i}: false {:?}",
            s.false_blocks
        );
        assert!(
            s.unflagged.is_empty(),
            "scene {i}: distractors {:?}",
            s.unflagged
        );
        blocks += s.blocks;
        centre = s.centre_err.iter().copied().fold(centre, f64::max);
        yaw = s.yaw_err.iter().copied().fold(yaw, f64::max);
    }
    eprintln!("{blocks} blocks: worst centre error {centre:.2} mm, worst yaw error {yaw:.2}°");
    assert!(blocks >= 60, "enough blocks to mean something: {blocks}");
    assert!(centre <= 2.0, "centre {centre} mm");
    assert!(yaw <= 3.0, "yaw {yaw}°");
}

#[test]
fn a_small_block_on_a_large_one_is_the_one_offered() {
    let w = load_workcell("workcell").unwrap();
    let (score, found, _) = run_scene(&w, scene("small_on_large"), 3).unwrap();
    assert!(
        score.missed.is_empty() && score.wrong.is_empty(),
        "{score:?}"
    );
    let offered: Vec<_> = found.iter().filter(|b| b.grabbable).collect();
    assert_eq!(offered.len(), 2, "{found:#?}");
    for b in &offered {
        assert_eq!((b.size.as_str(), b.level), ("small", 1), "{b:?}");
        assert!((b.centre[2] - 63.0).abs() < 2.0, "top at 38 + 25 mm: {b:?}");
    }
    // The blue large one under the red small one is seen (its ring) but not offered.
    let blue = found
        .iter()
        .find(|b| b.colour == "blue")
        .expect("the ring is seen");
    assert!(
        blue.covered && !blue.grabbable && blue.distractor.is_none(),
        "{blue:?}"
    );
}

#[test]
fn a_three_high_stack_reports_its_top_at_level_two() {
    let w = load_workcell("workcell").unwrap();
    let (score, found, _) = run_scene(&w, scene("three_high"), 4).unwrap();
    assert!(
        score.missed.is_empty() && score.wrong.is_empty(),
        "{score:?}"
    );
    let top = found.iter().find(|b| b.colour == "orange").unwrap();
    assert_eq!((top.size.as_str(), top.level), ("large", 2));
    assert!((top.centre[2] - 114.0).abs() < 2.0, "{top:?}");
    assert!(top.grabbable);
    // The blocks under it are hidden: nothing else there is offered.
    assert_eq!(
        found.iter().filter(|b| b.grabbable).count(),
        2,
        "{found:#?}"
    );
}

#[test]
fn every_distractor_shape_is_flagged_and_blocks_are_not() {
    let w = load_workcell("workcell").unwrap();
    let (score, found, _) = run_scene(&w, scene("distractors"), 5).unwrap();
    assert_eq!(
        score.distractors,
        (4, 4),
        "{:?}\n{found:#?}",
        score.unflagged
    );
    assert_eq!((score.found, score.right), (2, 2), "{score:?}");
    for d in found.iter().filter(|b| b.distractor.is_some()) {
        assert!(!d.grabbable, "{d:?}");
    }
}

#[test]
fn an_empty_board_has_no_blocks() {
    // Tags, grid lines and the table edge are all at board height.
    let w = load_workcell("workcell").unwrap();
    let (_, found, _) = run_scene(&w, Vec::new(), 6).unwrap();
    assert!(found.is_empty(), "{found:#?}");
}

#[test]
fn eval_blocks_prints_the_confusion_matrix() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("eval.json");
    let out = common::bin::armlab()
        .args(["eval-blocks", "--scenes", "2", "--seed", "1", "--json"])
        .arg(&json)
        .output();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(
        text.contains("confusion matrix") && text.contains("truth \\ found"),
        "{text}"
    );
    assert!(text.contains("distractors flagged 4/4"), "{text}");
    // The totals, stamped with where they come from.
    let saved = std::fs::read_to_string(&json).unwrap();
    let v: serde_json::Value = serde_json::from_str(&saved).unwrap();
    assert_eq!(v["distractors_flagged"], 4);
    let stamp = armlab::provenance::Stamp::of_json(&saved).unwrap();
    assert_eq!(stamp.commit, armlab::provenance::COMMIT);
    assert_eq!(stamp.seed, 1);
    assert!(stamp.workcell_config.is_some());
}

#[test]
fn reach_maps_the_board_and_writes_a_png() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("reach.png");
    let out = common::bin::armlab()
        .args(["reach", "--robot", "lite6", "--step", "25", "--png"])
        .arg(&png)
        .output();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("reachable at") && png.is_file(), "{text}");
}

/// The perception sweep on a reduced grid: depth σ × edge model (holes, mixed pixels, none) ×
/// lighting (nominal, dim, bright, warm, harsh), a random scene and the hard layouts (a line at a 45 mm
/// pitch, touching blocks, blocks beside the tags and at the board's edges, a 3-high stack, bars
/// beside stacks, rows touching at 0–3 mm, small blocks partly hidden by taller ones, cubes of
/// no palette colour: brown, olive, white, grey, never reported as blocks) per cell.
/// Every cell finds every block with the right colour and size, no false block, centres within
/// 2 mm (a partly hidden block's within 4 mm): on one frame up to σ 3 mm, on five fused frames
/// at σ 4 mm. The camera calibrated from the tags is within 1 mm, a board with a tag taped
/// 8° crooked or hidden by a large block beside it is said every time, and a tag whose outer
/// ring a block 12 mm away hides is read from the bits that show, used, and said. By default σ 1 and 2 mm; with ARMLAB_FULL=1 (CI) σ 0.5–4 mm and ten random
/// scenes a cell.
#[test]
fn the_sweep_over_noise_edges_and_lighting_meets_the_requirement() {
    let w = load_workcell("workcell").unwrap();
    let full = common::full();
    let (sigmas, scenes): (Vec<f64>, usize) = if full {
        (vec![0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0], 10)
    } else {
        (vec![1.0, 2.0], 1)
    };
    let grid = armlab::vision::sweep::SweepGrid {
        sigmas: sigmas.clone(),
        scenes,
        seed: 11,
        distractors: 2,
        frames: 5,
    };
    let sweep = armlab::vision::sweep::sweep(&w, &grid).unwrap();
    let cells = &sweep.cells;
    assert_eq!(cells.len(), sigmas.len() * 15);
    assert!(
        cells
            .iter()
            .all(|c| c.frames == if c.sigma > 3.0 { 5 } else { 1 })
    );
    // Each layout by name, over every cell: every block right, none false.
    let names: Vec<&str> = sweep.layouts.iter().map(|l| l.name.as_str()).collect();
    assert!(
        names.contains(&"rows touching, 0 mm apart")
            && names.contains(&"beside a taller block")
            && names.contains(&"off-palette paints"),
        "{names:?}"
    );
    // The board with a crooked tag: every calibration says so, and the camera is where it is.
    let crooked = sweep
        .layouts
        .iter()
        .find(|l| l.name == "a tag taped 8° crooked")
        .unwrap();
    assert!(
        crooked.unsaid == 0 && crooked.degraded == cells.len() && crooked.camera_max <= 1.0,
        "{crooked:?}"
    );
    // A large block beside a tag hides it: every calibration says it rests on three tags.
    let hidden_tag = sweep
        .layouts
        .iter()
        .find(|l| l.name == "a large block hiding a tag")
        .unwrap();
    assert!(
        hidden_tag.unsaid == 0 && hidden_tag.degraded == cells.len(),
        "{hidden_tag:?}"
    );
    // 12 mm away it hides the tag's outer ring of bits, not its square: the tag is read from
    // the bits that show and used in every cell, and said.
    let partly = sweep
        .layouts
        .iter()
        .find(|l| l.name == "a large block 12 mm beside a tag")
        .unwrap();
    assert!(
        partly.whole == cells.len()
            && partly.degraded == cells.len()
            && partly.camera_max <= armlab::vision::sweep::CAMERA_MM,
        "{partly:?}"
    );
    let hidden_limit = armlab::vision::sweep::PARTLY_HIDDEN_CENTRE_MM;
    for l in &sweep.layouts {
        assert!(
            l.right_percent() >= if full { 99.0 } else { 100.0 }
                && l.false_blocks == 0
                && l.centre_max <= 2.0
                && l.hidden_centre_max <= hidden_limit,
            "{}: {} of {} right, {} false, centre max {:.2} mm, partly hidden {:.2} mm (worst {:?})",
            l.name,
            l.right,
            l.blocks,
            l.false_blocks,
            l.centre_max,
            l.hidden_centre_max,
            l.worst
        );
    }
    let bad: Vec<String> = cells
        .iter()
        .filter(|c| !c.meets_requirement())
        .map(|c| c.summary())
        .collect();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Rows of 2–6 touching blocks (most of one colour), gaps 0–3 mm: every block found with its
/// colour and size, no false block, centres within 2 mm.
#[test]
fn rows_of_touching_blocks_are_taken_apart() {
    let w = load_workcell("workcell").unwrap();
    let keep_out: Vec<[f64; 2]> = w.tags.iter().map(|t| t.centre).collect();
    let mut report = Vec::new();
    let (mut blocks, mut right, mut false_n, mut centre) = (0, 0, 0, 0.0f64);
    for (k, gap) in [0.0, 1.0, 2.0, 3.0].into_iter().enumerate() {
        let pieces = touching_rows(&w.cubes, gap, &keep_out, 40 + k as u64).unwrap();
        let (s, found, _) = run_scene(&w, pieces, 40 + k as u64).unwrap();
        blocks += s.blocks;
        right += s.right;
        false_n += s.false_count();
        centre = s.centre_err.iter().copied().fold(centre, f64::max);
        for t in &s.missed {
            let near: Vec<String> = found
                .iter()
                .filter(|d| (d.centre[0] - t.centre[0]).hypot(d.centre[1] - t.centre[1]) < 60.0)
                .map(|d| {
                    format!(
                        "{} {} at ({:.0}, {:.0}) {:?}",
                        d.colour, d.size, d.centre[0], d.centre[1], d.distractor
                    )
                })
                .collect();
            report.push(format!(
                "gap {gap}: missed {} {} at ({:.0}, {:.0}); near: {near:?}",
                t.colour, t.size, t.centre[0], t.centre[1]
            ));
        }
        for (t, d) in &s.wrong {
            report.push(format!(
                "gap {gap}: {} {} read as {} {}",
                t.colour, t.size, d.colour, d.size
            ));
        }
        for d in &s.false_blocks {
            report.push(format!(
                "gap {gap}: false {} {} at ({:.0}, {:.0})",
                d.colour, d.size, d.centre[0], d.centre[1]
            ));
        }
    }
    eprintln!(
        "{right} of {blocks} right, {false_n} false, centre max {centre:.2} mm\n{}",
        report.join("\n")
    );
    assert!(report.is_empty() && centre <= 2.0, "{}", report.join("\n"));
}

/// Small blocks with a large one beside them on the camera's side (0–2 mm apart: up to a fifth
/// of the small top hidden): every block found with its colour and size, the hidden ones said
/// to be partly hidden (and not grabbable), their centres from the sides that show within
/// 3.5 mm, the others' within 2 mm; σ 1 and 3 mm of depth noise (0.5–3 with ARMLAB_FULL=1).
#[test]
fn a_block_partly_hidden_by_a_taller_one_beside_it_is_reported_as_partly_hidden() {
    let w = load_workcell("workcell").unwrap();
    let sigmas: &[f64] = if common::full() {
        &[0.5, 1.0, 2.0, 3.0]
    } else {
        &[1.0, 3.0]
    };
    let mut report = Vec::new();
    let (mut hidden_n, mut hidden_max, mut seen_max) = (0, 0.0f64, 0.0f64);
    for &sigma in sigmas {
        let mut cw = w.clone();
        cw.noise.depth_sigma_1m = sigma;
        let pieces = armlab::vision::evaluate::beside_taller(&cw);
        let truth = armlab::vision::evaluate::visible_tops(&pieces, &cw.cubes);
        let (s, found, _) = run_scene(&cw, pieces, 21).unwrap();
        for (t, d) in &s.wrong {
            report.push(format!(
                "σ {sigma}: {} {} read as {} {} ({:?})",
                t.colour, t.size, d.colour, d.size, d.distractor
            ));
        }
        for t in &s.missed {
            report.push(format!("σ {sigma}: missed {} {}", t.colour, t.size));
        }
        assert_eq!(s.false_count(), 0, "σ {sigma}: {:?}", s.false_blocks);
        for t in &truth {
            let Some((d, e)) = found
                .iter()
                .filter(|d| d.distractor.is_none())
                .map(|d| {
                    (
                        d,
                        (d.centre[0] - t.centre[0]).hypot(d.centre[1] - t.centre[1]),
                    )
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
            else {
                continue;
            };
            if d.hidden > 0.0 {
                hidden_n += 1;
                hidden_max = hidden_max.max(e);
                let why = d.why.as_deref().unwrap_or_default();
                assert!(!d.grabbable && why.contains("partly hidden ("), "{d:?}");
            } else {
                seen_max = seen_max.max(e);
            }
        }
    }
    eprintln!(
        "{hidden_n} reported partly hidden; centres: hidden max {hidden_max:.2} mm, others max {seen_max:.2} mm"
    );
    assert!(report.is_empty(), "{}", report.join("\n"));
    assert!(hidden_n >= sigmas.len() * 3, "{hidden_n} partly hidden");
    assert!(
        hidden_max <= 3.5 && seen_max <= 2.0,
        "{hidden_max} {seen_max}"
    );
}

/// On the station, `vision.blocks{frames = 5}` fuses five frames of the still scene before it
/// looks: rows of touching blocks at σ 4 mm (four times the default camera's depth noise) with
/// mixed edge pixels are all found with their colour and size, centres within 2 mm, on the
/// virtual clock and on a live stream. A fusion asked for while the arm moves is refused, and a
/// wrong count is the script's error, quoted.
#[test]
fn the_station_fuses_frames_of_a_still_scene_before_it_looks() {
    let w = load_workcell("workcell").unwrap();
    let keep_out: Vec<[f64; 2]> = w.tags.iter().map(|t| t.centre).collect();
    let pieces = touching_rows(&w.cubes, 0.0, &keep_out, 40).unwrap();
    let truth = armlab::vision::evaluate::visible_tops(&pieces, &w.cubes);
    let mut noise = w.noise;
    noise.depth_sigma_1m = 4.0;
    noise.mixed_fraction = 1.0;
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("fused.lua");
    std::fs::write(
        &script,
        r#"
assert(require("motion").clear_view())
assert(calib.from_tags())
assert(calib.fit_depth())
local f = assert(cam.frame({ frames = 5 }))
log.info("FRAMES " .. f.frames)
for _, b in ipairs(assert(vision.blocks({ frames = 5 }))) do
  log.info(string.format("FUSED %s %s %.3f %.3f", b.colour, b.size, b.x, b.y))
end
log.info("ONE FRAME " .. #assert(vision.blocks()))
local ok, bad = pcall(cam.frame, { frames = 0 })
log.info("ZERO " .. tostring(ok) .. " " .. tostring(bad))
assert(arm._move_j({ 0.3, 0.1, 0.6, 0, 0.5, 0 }))
local moving, err = cam.frame({ frames = 5 })
log.info("MOVING " .. tostring(moving) .. " " .. err.kind .. " " .. err.message)
"#,
    )
    .unwrap();
    // On the virtual clock (frames of one instant) and on the real one at 4× (the camera's
    // thread streams, and the five frames are the next five it takes).
    for pace in [armlab::runtime::Pace::Max, armlab::runtime::Pace::Real(4.0)] {
        let (mut rt, _world) =
            common::sim_station_paced(&script, dir.path(), (pieces.clone(), noise, 2), &[], pace);
        rt.start();
        let status = rt.run_until_done(600.0, |_| {});
        let log = common::log_of(&rt);
        assert_eq!(
            status,
            armlab::runtime::TaskStatus::Finished,
            "{pace:?}: {log}"
        );
        fused_right(&truth, &log, &format!("{pace:?}"));
    }
}

/// The blocks a station's log says it found fused ("FUSED colour size x y") are the truth,
/// each within 2 mm; the wrong frame count and a fusion while the arm moves were refused.
fn fused_right(truth: &[armlab::vision::evaluate::Truth], log: &str, pace: &str) {
    assert!(log.contains("FRAMES 5"), "{log}");
    let found: Vec<(String, [f64; 2])> = log
        .lines()
        .filter_map(|l| l.split_once("FUSED ").map(|(_, r)| r))
        .map(|r| {
            let p: Vec<&str> = r.split(' ').collect();
            (
                format!("{} {}", p[0], p[1]),
                [p[2].parse().unwrap(), p[3].parse().unwrap()],
            )
        })
        .collect();
    let mut worst = 0.0f64;
    for t in truth {
        let near = found
            .iter()
            .map(|(class, c)| (class, (c[0] - t.centre[0]).hypot(c[1] - t.centre[1])))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((class, e)) = near.filter(|(_, e)| *e < 15.0) else {
            panic!("{} {} at {:?} not found: {log}", t.colour, t.size, t.centre);
        };
        assert_eq!(*class, format!("{} {}", t.colour, t.size), "{log}");
        worst = worst.max(e);
    }
    assert_eq!(found.len(), truth.len(), "{log}");
    eprintln!(
        "{pace}: {} blocks fused from 5 frames at σ 4 mm, centre max {worst:.2} mm",
        truth.len()
    );
    assert!(worst <= 2.0, "centre max {worst:.2} mm: {log}");
    assert!(
        log.contains("ZERO false") && log.contains("frames = 0: say how many frames"),
        "{log}"
    );
    assert!(
        log.contains("MOVING nil camera") && log.contains("the arm is moving while 5 frames"),
        "{log}"
    );
}

/// Under a light far warmer than the palette was written for (red × 1.4, blue × 0.6, a quarter
/// darker, a gradient), yellow reads as orange and purple as red; `calib.colours()` with a block
/// of every colour on the board moves each window onto its paint, saves them, and the next
/// station started on the same data folder loads them: every block then has its colour.
#[test]
fn colour_windows_fitted_on_the_station_hold_under_a_warm_light() {
    use armlab::config::pieces::Colour;
    let w = load_workcell("workcell").unwrap();
    let mut pieces = Vec::new();
    for (k, c) in Colour::ALL.into_iter().enumerate() {
        let y = -150.0 + 60.0 * k as f64;
        pieces.push(Piece::cube(
            c,
            w.cubes.large_mm,
            [180.0, y, 0.0],
            0.2 * k as f64,
        ));
        pieces.push(Piece::cube(
            c,
            w.cubes.small_mm,
            [300.0, y, 0.0],
            0.1 * k as f64,
        ));
    }
    let truth = armlab::vision::evaluate::visible_tops(&pieces, &w.cubes);
    let mut noise = w.noise;
    noise.white_balance = [1.4, 1.0, 0.6];
    noise.exposure = -0.25;
    noise.gradient = 0.3;
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("colours.lua");
    let look = r#"
for _, b in ipairs(assert(vision.blocks({ all = true }))) do
  log.info(string.format("SEEN %s %s %.1f %.1f", b.colour, b.size ~= "" and b.size or "none", b.x, b.y))
end
"#;
    let run = |body: &str| {
        std::fs::write(&script, body).unwrap();
        let (mut rt, _w) = common::sim_station(&script, dir.path(), pieces.clone(), noise, 2, &[]);
        rt.start();
        let status = rt.run_until_done(600.0, |_| {});
        let log = common::log_of(&rt);
        assert_eq!(status, armlab::runtime::TaskStatus::Finished, "{log}");
        log
    };
    // How many of the truth's blocks were seen with their colour and size.
    let right = |log: &str| {
        let seen: Vec<(String, f64, f64)> = log
            .lines()
            .filter_map(|l| l.split_once("SEEN ").map(|(_, r)| r))
            .map(|r| {
                let p: Vec<&str> = r.split(' ').collect();
                (
                    format!("{} {}", p[0], p[1]),
                    p[2].parse().unwrap(),
                    p[3].parse().unwrap(),
                )
            })
            .collect();
        truth
            .iter()
            .filter(|t| {
                seen.iter().any(|(class, x, y)| {
                    *class == format!("{} {}", t.colour, t.size)
                        && (x - t.centre[0]).hypot(y - t.centre[1]) < 5.0
                })
            })
            .count()
    };
    let setup = "assert(require('motion').clear_view())\nassert(calib.from_tags())\nassert(calib.fit_depth())\n";
    let before = run(&format!("{setup}{look}"));
    let wrong = truth.len() - right(&before);
    assert!(
        wrong >= 4,
        "the warm light should fool the stock windows: {before}"
    );
    let fitted = run(&format!(
        "{setup}local f = assert(calib.colours())\nlog.info('YELLOW ' .. f.yellow.hue[1] .. ' ' .. f.yellow.hue[2] .. ' was ' .. f.yellow.was[1])\n{look}"
    ));
    assert_eq!(right(&fitted), truth.len(), "{fitted}");
    assert!(
        fitted.contains("colour windows fitted and saved"),
        "{fitted}"
    );
    assert!(dir.path().join("colours.json").is_file());
    let later = run(&format!("{setup}{look}"));
    assert!(
        later.contains("colour windows fitted on this station loaded"),
        "{later}"
    );
    assert_eq!(right(&later), truth.len(), "{later}");
    eprintln!(
        "warm light: {wrong} of {} blocks of the wrong colour with the stock windows, none after calib.colours(); {}",
        truth.len(),
        fitted
            .lines()
            .find(|l| l.contains("colour windows fitted"))
            .unwrap_or("")
    );
    // Under the workcell's own light the fitted windows find every colour too.
    let nominal = tempfile::tempdir().unwrap();
    let nominal_script = nominal.path().join("colours.lua");
    std::fs::write(
        &nominal_script,
        format!("{setup}assert(calib.colours())\n{look}"),
    )
    .unwrap();
    let (mut rt, _w) = common::sim_station(
        &nominal_script,
        nominal.path(),
        pieces.clone(),
        w.noise,
        2,
        &[],
    );
    rt.start();
    rt.run_until_done(600.0, |_| {});
    let log = common::log_of(&rt);
    assert_eq!(right(&log), truth.len(), "{log}");
    // Without every colour on the board the fit says what it needs.
    let few: Vec<Piece> = pieces[..4].to_vec();
    std::fs::write(
        &script,
        format!("{setup}local f, err = calib.colours()\nlog.info('FEW ' .. tostring(f) .. ' ' .. err.kind .. ' ' .. err.message)\n"),
    )
    .unwrap();
    let (mut rt, _w) = common::sim_station(&script, dir.path(), few, noise, 2, &[]);
    rt.start();
    rt.run_until_done(600.0, |_| {});
    let log = common::log_of(&rt);
    assert!(
        log.contains("FEW nil calibration")
            && log.contains("needs a block of each of the palette's 6 colours"),
        "{log}"
    );
}

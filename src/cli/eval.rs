//! `armlab eval-blocks`: block detection scored on random simulated scenes (the confusion matrix
//! and the error figures Checkpoint 3 asks for).

use crate::vision::evaluate::{confusion, evaluate};
use clap::Args;

/// `armlab eval-blocks`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// How many random scenes.
    #[arg(long, default_value_t = 20)]
    pub scenes: usize,
    /// Seed of the first scene (scene i uses seed + i, for the layout and the noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Distractor pieces per scene.
    #[arg(long, default_value_t = 2)]
    pub distractors: usize,
    /// Workcell config (name under config/ or a path).
    #[arg(long, default_value = "workcell")]
    pub workcell: String,
    /// Sweep depth σ × edge model (holes, mixed pixels, none) × lighting (nominal, dim,
    /// bright, warm, harsh): `--scenes` random scenes per cell plus the hard layouts (a 45 mm
    /// line, touching blocks and rows, blocks beside tags and taller pieces, bars); a table, a
    /// heat map and the requirement checked.
    #[arg(long)]
    pub sweep: bool,
    /// The depth σ at 1 m (mm) the sweep runs, comma-separated; those above 3 mm (three times
    /// the default camera's) are run on `--frames` fused frames.
    #[arg(long, default_value = "0.5,1,1.5,2,2.5,3,4", value_delimiter = ',')]
    pub sigmas: Vec<f64>,
    /// Frames of a still scene fused (depth median, colour mean) for the sweep's cells above σ
    /// 3 mm, as `cam.frame{frames = n}` does on a station (1 to 30).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u8).range(1..=30))]
    pub frames: u8,
    /// Where the sweep's heat map of found % goes (PNG).
    #[arg(long, default_value = "eval_sweep.png")]
    pub png: std::path::PathBuf,
    /// Render at another resolution, `WIDTHxHEIGHT` (px): the workcell camera's lens on a
    /// sensor read out so (e.g. 640x480, 848x480), to check the detector at other resolutions.
    #[arg(long, value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// Also write the totals (and the confusion matrix) as JSON here, with the provenance
    /// stamp (the sweep writes its cells beside the heat map, `--png` with `.json`, always).
    #[arg(long)]
    pub json: Option<std::path::PathBuf>,
}

/// Where these numbers come from: the code, the workcell, the seed, the simulated camera.
fn stamp(a: &EvalArgs) -> crate::provenance::Stamp {
    crate::provenance::Stamp {
        seed: a.seed,
        speed: "n/a".into(),
        arm: "none".into(),
        camera: match a.resolution {
            Some((w, h)) => format!("sim {w}x{h}"),
            None => "sim".into(),
        },
        ..crate::provenance::Stamp::for_workcell(&a.workcell)
    }
}

/// Writes `value` with the stamp to `path`, atomically, and says so.
fn write_stamped(
    path: &std::path::Path,
    a: &EvalArgs,
    value: serde_json::Value,
) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(&stamp(a).into_json(value))?;
    crate::fsutil::write_atomic(path, text.as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}

/// `WIDTHxHEIGHT` → (width, height), each 16…8192 px.
fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{s:?}: say WIDTHxHEIGHT in pixels, e.g. 640x480");
    let (a, b) = s.split_once(['x', 'X', '×']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if !(16..=8192).contains(&w) || !(16..=8192).contains(&h) {
        return Err(format!("{s:?}: width and height from 16 to 8192 px"));
    }
    Ok((w, h))
}

/// The sweep: a row per cell, the heat map, and the requirement (every cell ≥ 99 % found with
/// the right colour and size, no false block, centre ≤ 2 mm: on one frame up to σ 3 mm, on
/// fused frames above).
fn run_sweep(a: &EvalArgs, w: &crate::config::workcell::Workcell) -> anyhow::Result<i32> {
    if a.sigmas
        .iter()
        .any(|s| !(s.is_finite() && *s >= 0.0 && *s <= 50.0))
    {
        anyhow::bail!("--sigmas {:?}: depth σ values in mm from 0 to 50", a.sigmas);
    }
    let started = std::time::Instant::now();
    let grid = crate::vision::sweep::SweepGrid {
        sigmas: a.sigmas.clone(),
        scenes: a.scenes,
        seed: a.seed,
        distractors: a.distractors,
        frames: a.frames as usize,
    };
    let sweep = crate::vision::sweep::sweep(w, &grid).map_err(anyhow::Error::msg)?;
    let cells = &sweep.cells;
    let failed = print_sweep_table(cells);
    print_layout_table(&sweep.layouts);
    let cols: Vec<String> = crate::vision::sweep::Edges::ALL
        .iter()
        .flat_map(|e| {
            crate::vision::sweep::Light::ALL
                .iter()
                .map(move |l| format!("{} {}", e.name(), l.name()))
        })
        .collect();
    let rows: Vec<String> = a.sigmas.iter().map(|s| format!("σ {s} mm")).collect();
    let percent: Vec<Vec<f64>> = a
        .sigmas
        .iter()
        .map(|s| {
            cells
                .iter()
                .filter(|c| c.sigma == *s)
                .map(|c| 100.0 * c.right as f64 / c.blocks.max(1) as f64)
                .collect()
        })
        .collect();
    crate::report::plot::heat_map(
        &a.png,
        "Blocks found with the right colour and size (%)",
        &rows,
        &cols,
        &percent,
    )
    .map_err(anyhow::Error::msg)?;
    let table: Vec<serde_json::Value> = cells
        .iter()
        .map(|c| {
            serde_json::json!({
                "sigma_mm": c.sigma, "edges": c.edges.name(), "light": c.light.name(),
                "frames": c.frames,
                "blocks": c.blocks, "found": c.found, "right": c.right,
                "false_blocks": c.false_blocks, "centre_mean_mm": c.centre.0,
                "centre_max_mm": c.centre.1, "yaw_max_deg": c.yaw_max,
                "partly_hidden_centre_max_mm": c.hidden_centre_max,
                "camera_max_mm": c.camera_max, "calibrations_degraded_said": c.degraded,
                "degraded_unsaid": c.unsaid,
                "top_max_mm": c.top_max, "meets_requirement": c.meets_requirement(),
            })
        })
        .collect();
    write_stamped(
        &a.png.with_extension("json"),
        a,
        serde_json::json!({
            "scenes_per_cell": a.scenes,
            "cells": table,
            "layouts": layout_json(&sweep.layouts),
            "requirement_met": failed.is_empty(),
        }),
    )?;
    println!(
        "\n{} cells, {} scenes each (+{} hard layouts), {:.1} s; heat map {}",
        cells.len(),
        a.scenes,
        sweep.layouts.len() - usize::from(a.scenes > 0),
        started.elapsed().as_secs_f64(),
        a.png.display()
    );
    if failed.is_empty() {
        println!(
            "requirement met: every cell ≥ 99 % right, no false block, centre ≤ 2 mm (partly \
             hidden ≤ {} mm), camera ≤ {} mm from every tag, every degraded board said; one \
             frame up to σ {} mm, {} fused above",
            crate::vision::sweep::PARTLY_HIDDEN_CENTRE_MM,
            crate::vision::sweep::CAMERA_MM,
            crate::vision::sweep::ONE_FRAME_SIGMA_MM,
            a.frames
        );
        Ok(0)
    } else {
        println!("requirement not met in {} cells:", failed.len());
        for f in &failed {
            println!("  {f}");
        }
        Ok(1)
    }
}

/// The sweep's table, a row per cell; the summaries of the cells that miss the requirement.
fn print_sweep_table(cells: &[crate::vision::sweep::SweepCell]) -> Vec<String> {
    println!(
        "{:>5} {:>6} {:>8} {:>6} {:>7} {:>8} {:>9} {:>6} {:>12} {:>9} {:>8} {:>7} {:>9} {:>6}",
        "σ mm",
        "edges",
        "light",
        "frames",
        "blocks",
        "found %",
        "right %",
        "false",
        "centre mm",
        "hidden mm",
        "yaw °",
        "top mm",
        "camera mm",
        "said"
    );
    let mut failed = Vec::new();
    for c in cells {
        let pct = |n: usize| 100.0 * n as f64 / c.blocks.max(1) as f64;
        println!(
            "{:>5.1} {:>6} {:>8} {:>6} {:>7} {:>8.1} {:>9.1} {:>6} {:>5.2}/{:<6.2} {:>9.2} {:>8.2} {:>7.2} {:>9.2} {:>6}",
            c.sigma,
            c.edges.name(),
            c.light.name(),
            c.frames,
            c.blocks,
            pct(c.found),
            pct(c.right),
            c.false_blocks,
            c.centre.0,
            c.centre.1,
            c.hidden_centre_max,
            c.yaw_max,
            c.top_max,
            c.camera_max,
            c.degraded
        );
        if !c.meets_requirement() {
            failed.push(c.summary());
        }
    }
    failed
}

/// Each layout over every cell: the random scenes together, then each hard layout by name.
fn print_layout_table(layouts: &[crate::vision::sweep::LayoutScore]) {
    println!(
        "\n{:<32} {:>7} {:>8} {:>6} {:>10}  {:<24} {:>10} {:>10} {:>5} {:>5}  worst cell",
        "layout (over every cell)",
        "blocks",
        "right %",
        "false",
        "centre max",
        "(in cell)",
        "hidden max",
        "camera max",
        "whole",
        "said"
    );
    for l in layouts {
        let worst = l
            .worst
            .as_ref()
            .map(|(cell, _)| cell.as_str())
            .unwrap_or("none: every block in every cell");
        println!(
            "{:<32} {:>7} {:>8.1} {:>6} {:>7.2} mm  {:<24} {:>7.2} mm {:>7.2} mm {:>5} {:>5}  {worst}",
            l.name,
            l.blocks,
            l.right_percent(),
            l.false_blocks,
            l.centre_max,
            l.centre_cell,
            l.hidden_centre_max,
            l.camera_max,
            l.whole,
            l.degraded
        );
    }
}

/// The layouts' totals for the sweep's JSON.
fn layout_json(layouts: &[crate::vision::sweep::LayoutScore]) -> Vec<serde_json::Value> {
    layouts
        .iter()
        .map(|l| {
            serde_json::json!({
                "name": l.name, "blocks": l.blocks, "right": l.right,
                "false_blocks": l.false_blocks, "centre_max_mm": l.centre_max,
                "centre_max_cell": l.centre_cell,
                "partly_hidden_centre_max_mm": l.hidden_centre_max,
                "camera_max_mm": l.camera_max, "calibrations_degraded_said": l.degraded,
                "degraded_unsaid": l.unsaid, "calibrations_whole": l.whole,
                "worst_cell": l.worst.as_ref().map(|w| w.0.clone()),
            })
        })
        .collect()
}

fn stats(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    (
        v.iter().sum::<f64>() / n,
        v.iter().copied().fold(0.0, f64::max),
    )
}

/// One scene's line and what it got wrong (missed, wrong class, distractors, false blocks).
fn print_scene(i: usize, seed: u64, s: &crate::vision::evaluate::SceneScore) {
    let all: Vec<f64> = s
        .centre_err
        .iter()
        .chain(&s.hidden_centre_err)
        .copied()
        .collect();
    let (cm, cx) = stats(&all);
    let (_, yx) = stats(&s.yaw_err);
    let tx = s.top_err.iter().map(|e| e.abs()).fold(0.0, f64::max);
    println!(
        "scene {:3} (seed {}): {}/{} found, {} right, levels {}/{}, centre mean {cm:.2} max {cx:.2} mm, yaw max {yx:.2}°, top max {tx:.2} mm, distractors {}/{} flagged, {} false",
        i,
        seed,
        s.found,
        s.blocks,
        s.right,
        s.level_right,
        s.found,
        s.distractors.1,
        s.distractors.0,
        s.false_blocks.len()
    );
    for m in &s.missed {
        println!(
            "    missed: {} {} at ({:.0}, {:.0}, {:.0})",
            m.colour, m.size, m.centre[0], m.centre[1], m.centre[2]
        );
    }
    for (t, d) in &s.wrong {
        println!(
            "    wrong: {} {} (level {}) at ({:.0}, {:.0}) reported as {} {} (level {}){}",
            t.colour,
            t.size,
            t.level,
            t.centre[0],
            t.centre[1],
            d.colour,
            d.size,
            d.level,
            d.distractor
                .as_ref()
                .map(|r| format!(", a distractor: {r}"))
                .unwrap_or_default()
        );
    }
    for (t, d) in &s.unflagged {
        match d {
            Some(d) => println!(
                "    distractor not flagged: {} {} at ({:.0}, {:.0}) reported as {} {} (sides {:.1} × {:.1} mm)",
                t.colour,
                t.shape,
                t.centre[0],
                t.centre[1],
                d.colour,
                d.size,
                d.sides[0],
                d.sides[1]
            ),
            None => println!(
                "    distractor not seen: {} {} at ({:.0}, {:.0})",
                t.colour, t.shape, t.centre[0], t.centre[1]
            ),
        }
    }
    for f in &s.false_blocks {
        println!(
            "    false: {} {} at ({:.0}, {:.0}, {:.0})",
            f.colour, f.size, f.centre[0], f.centre[1], f.centre[2]
        );
    }
}

/// Runs the evaluation; exit code 1 if any block was missed, mislabelled or invented.
pub fn run(a: EvalArgs) -> anyhow::Result<i32> {
    let mut w = crate::config::workcell::load_workcell(&a.workcell)?;
    if let Some((width, height)) = a.resolution {
        w.intrinsics = w.intrinsics.resized(width, height);
        println!(
            "rendering at {width}×{height} (fx {:.1}, cx {:.1}, cy {:.1} px)",
            w.intrinsics.fx, w.intrinsics.cx, w.intrinsics.cy
        );
    }
    if a.sweep {
        return run_sweep(&a, &w);
    }
    let started = std::time::Instant::now();
    let scores = evaluate(&w, a.scenes, a.seed, a.distractors).map_err(anyhow::Error::msg)?;
    let mut all_c = Vec::new();
    let mut all_y = Vec::new();
    let mut all_t = Vec::new();
    let (mut blocks, mut found, mut right, mut level, mut fp, mut dis, mut flagged) =
        (0, 0, 0, 0, 0, 0, 0);
    for (i, s) in scores.iter().enumerate() {
        print_scene(i, a.seed + i as u64, s);
        all_c.extend(&s.centre_err);
        all_c.extend(&s.hidden_centre_err);
        all_y.extend(&s.yaw_err);
        all_t.extend(s.top_err.iter().map(|e| e.abs()));
        blocks += s.blocks;
        found += s.found;
        right += s.right;
        level += s.level_right;
        fp += s.false_blocks.len();
        dis += s.distractors.0;
        flagged += s.distractors.1;
    }
    let (cm, cx) = stats(&all_c);
    let (ym, yx) = stats(&all_y);
    let (tm, tx) = stats(&all_t);
    println!();
    println!(
        "{} scenes in {:.1} s",
        scores.len(),
        started.elapsed().as_secs_f64()
    );
    println!("blocks found        {found}/{blocks}");
    println!("colour and size     {right}/{found} right");
    println!("stack level         {level}/{found} right");
    println!("centre error        mean {cm:.2} mm, max {cx:.2} mm (≤ 2 mm wanted)");
    println!("yaw error           mean {ym:.2}°, max {yx:.2}° (≤ 3° wanted)");
    println!("top height error    mean {tm:.2} mm, max {tx:.2} mm");
    println!("distractors flagged {flagged}/{dis}");
    println!("false blocks        {fp}");
    println!();
    println!("confusion matrix (colour and size; rows: truth, columns: detected)");
    for r in confusion(&scores) {
        println!("  {r}");
    }
    let ok =
        found == blocks && right == found && fp == 0 && flagged == dis && cx <= 2.0 && yx <= 3.0;
    if let Some(path) = &a.json {
        write_stamped(
            path,
            &a,
            serde_json::json!({
                "scenes": scores.len(), "blocks": blocks, "found": found, "right": right,
                "level_right": level, "false_blocks": fp, "distractors": dis,
                "distractors_flagged": flagged, "centre_mean_mm": cm, "centre_max_mm": cx,
                "yaw_mean_deg": ym, "yaw_max_deg": yx, "top_mean_mm": tm, "top_max_mm": tx,
                "confusion": confusion(&scores), "all_right": ok,
            }),
        )?;
    }
    Ok(if ok { 0 } else { 1 })
}

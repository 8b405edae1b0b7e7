//! `armlab event NAME --level L`: a competition event on the simulator: a random starting
//! layout for the level, the event's script (vision only: the `world` ground truth is refused),
//! and the score by the published rules from the final world, with a breakdown.

use crate::events::Event;
use crate::runtime::builder::{Pieces, StationBuilder};
use crate::runtime::{Pace, TaskStatus};
use clap::Args;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// `armlab event`.
#[derive(Debug, Args)]
pub struct EventArgs {
    /// to_the_sky, sort_n_stack, pick_n_stack, line_em_up or stack_em_high.
    pub name: String,
    /// Level 1–3.
    #[arg(long, default_value_t = 1)]
    pub level: u32,
    /// Seed of the starting layout (and the camera's noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robot config: lite6 (the 2026 station) or rx200 (its own workcell, config/workcell_rx200.toml).
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// Station time per real second: a number or `max`.
    #[arg(long, default_value = "max", value_parser = |s: &str| s.parse::<Pace>())]
    pub speed: Pace,
    /// Where the event keeps its files (default: the station's data/event/; see `armlab where`).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// The fitted sag model to aim the arm with (default: the data folder's sag.json, else the
    /// station's data/sag.json; in the simulator, with a sagging arm and none yet, a volume
    /// calibration makes it first).
    #[arg(long)]
    pub sag: Option<PathBuf>,
    /// Your own strategy for the event, instead of the station's scripts/events/NAME.lua: the
    /// same starting layout, rules (vision only) and scoring.
    #[arg(long, value_name = "PATH.lua")]
    pub script: Option<PathBuf>,
    /// Watch it on the dashboard (with `--speed 1` or `2` to follow it); `q` leaves, and the
    /// score of the final layout is printed then.
    #[arg(long)]
    pub dashboard: bool,
    /// Record the run as a session (default: DATA/event/sessions/<time>-<event>/), for
    /// `armlab replay` and `armlab plot`; the score goes into it too.
    #[arg(long, value_name = "DIR", num_args = 0..=1, default_missing_value = super::session::NEW_SESSION)]
    pub record: Option<PathBuf>,
    /// Camera frames a second a recording keeps (0: none; at most the frames the script takes
    /// on the virtual clock).
    #[arg(long, default_value_t = crate::session::DEFAULT_RECORD_FPS, value_parser = super::session::parse_record_fps)]
    pub record_fps: f64,
    #[command(flatten)]
    pub foxglove: super::session::FoxgloveArg,
    #[command(flatten)]
    pub record_format: super::session::RecordFormatArg,
}

fn script_for(name: &str) -> PathBuf {
    crate::config::root::root()
        .scripts()
        .join(format!("events/{name}.lua"))
}

/// The score of what the station's camera sees now (with the calibration the script made),
/// and the pieces it was taken from.
fn camera_score(
    rt: &crate::runtime::Runtime,
    cell: &crate::config::workcell::Workcell,
    event: Event,
    level: u32,
    elapsed: f64,
) -> anyhow::Result<(crate::events::Score, crate::events::observed::Observed)> {
    let blocks = rt
        .detect_blocks()
        .ok_or_else(|| anyhow::anyhow!("this station has no camera"))??;
    let observed = crate::events::observed::pieces_from(&blocks, &cell.cubes);
    Ok((
        event.score(cell, level, &observed.pieces, elapsed),
        observed,
    ))
}

/// Runs the event and prints the score; exit code 0 if the run finished.
pub fn run(a: EventArgs) -> anyhow::Result<i32> {
    let event = Event::parse(&a.name).map_err(anyhow::Error::msg)?;
    let model = Arc::new(crate::kin::load::load_robot(&a.robot)?);
    let w = crate::config::workcell::load_workcell(model.workcell_name())?;
    let start = event
        .layout(a.level, a.seed, &w)
        .map_err(anyhow::Error::msg)?;
    let own = super::robot_data_dir(&a.data, Some("event"), &model);
    let shown = if a.dashboard {
        super::aim::Shown::Dashboard
    } else {
        super::aim::Shown::Printed
    };
    let sag = super::aim::sag_for(&a.sag, &a.data, &own, &a.robot, true, shown)?;
    let script = strategy(&a, event)?;
    let built = StationBuilder::for_model(&script, &a.robot, model)
        .workcell(w.clone())
        .pieces(Pieces::Given(start.clone()))
        .pace(a.speed)
        .seed(a.seed)
        .data_dir(&own)
        .arg("level", &a.level.to_string())
        .sag_file(Some(sag))
        .event(&a.name)
        .stop_on_signals();
    let mut rt = match super::run::build(built)? {
        Ok(rt) => rt,
        Err(code) => return Ok(code),
    };
    let world = rt
        .world()
        .ok_or_else(|| anyhow::anyhow!("the event needs the simulator"))?;
    println!(
        "== {} level {} (seed {}): {} pieces, {:.0} s",
        a.name,
        a.level,
        a.seed,
        start.len(),
        event.time_limit()
    );
    let session = match &a.record {
        Some(given) => {
            let dir = super::session::session_dir(given, &own.join("sessions"), Path::new(&a.name));
            Some(super::session::start(
                &mut rt,
                &dir,
                a.record_fps,
                &a.record_format,
                &script,
            )?)
        }
        None => None,
    };
    super::session::serve_foxglove(&mut rt, &a.foxglove)?;
    rt.start();
    let (status, elapsed) = run_task(&mut rt, a.dashboard, event.time_limit() * 2.0)?;
    if rt.quit_requested().is_some() {
        super::ending::stop_here(&rt.shut_down("quit"))?;
    }
    let pieces = world
        .lock()
        .map_err(|_| anyhow::anyhow!("the world lock is poisoned"))?
        .pieces()
        .to_vec();
    let score = event.score(&w, a.level, &pieces, elapsed);
    let full_marks =
        (event != Event::ToTheSky).then(|| event.full_marks(&w, a.level, &start, usize::MAX));
    print_score(&score, full_marks, elapsed);
    // What a real station can score: the pieces its camera sees at the end.
    let seen_score = camera_score(&rt, &w, event, a.level, elapsed);
    print_camera_score(&seen_score, &score);
    super::ending::stop_here(&rt.shut_down("the event ended"))?;
    // The result, stamped with where it came from (beside the data, and in the session).
    let result = serde_json::json!({
        "event": a.name,
        "level": a.level,
        "seed": a.seed,
        "robot": a.robot,
        "script": script.display().to_string(),
        "elapsed_s": elapsed,
        "status": format!("{status:?}"),
        "score": score.total,
        "breakdown": score.breakdown,
        "full_marks": full_marks,
        "camera_score": seen_score.as_ref().ok().map(|(s, _)| s.total),
    });
    let file = format!("event_{}_L{}_s{}.json", a.name, a.level, a.seed);
    write_result(&rt, result, &own.join(&file), session.as_deref())?;
    Ok(match status {
        TaskStatus::Finished => 0,
        TaskStatus::Failed(e) => {
            println!("  the run failed: {e}");
            1
        }
        other => {
            println!("  the run ended: {other:?}");
            1
        }
    })
}

/// The strategy script: the person's own (`--script`), else the station's for the event.
fn strategy(a: &EventArgs, event: Event) -> anyhow::Result<PathBuf> {
    Ok(match &a.script {
        Some(p) if p.is_file() => p.clone(),
        Some(p) => anyhow::bail!(
            "--script {}: no such file (give the path of your strategy script)",
            p.display()
        ),
        None => script_for(event.script()),
    })
}

/// Runs the started task to its end, on the dashboard or printing its log; gives how it ended
/// and the station time it took.
fn run_task(
    rt: &mut crate::runtime::Runtime,
    dashboard: bool,
    timeout: f64,
) -> anyhow::Result<(TaskStatus, f64)> {
    if dashboard {
        let status = crate::tui::terminal::run_local(rt, None)?;
        // The clock goes on while the dashboard stays open after the task: the run took until
        // the runtime's "task finished" (or failed) line.
        // Left before the end: the run took until then.
        return Ok((status, rt.task_ended_at()));
    }
    let status = rt.run_until_done(timeout, |rt| {
        for l in rt.take_new_lines() {
            println!("{:9.3} {}: {}", l.t, l.source, l.text);
        }
    });
    let elapsed = rt.now();
    Ok((status, elapsed))
}

/// The score by the rules from the final world, with its breakdown.
fn print_score(score: &crate::events::Score, full_marks: Option<i64>, elapsed: f64) {
    println!("\nscore {} ({:.1} s of station time)", score.total, elapsed);
    // (To the sky's full marks depend on the tallest tower the arm reaches; its script states
    // that number.)
    if let Some(full) = full_marks {
        println!("full marks {full}");
    }
    for (what, points) in &score.breakdown {
        println!("  {points:+5}  {what}");
    }
}

/// The score of what the camera sees, and its breakdown where it differs from the world's.
fn print_camera_score(
    seen: &anyhow::Result<(crate::events::Score, crate::events::observed::Observed)>,
    score: &crate::events::Score,
) {
    match seen {
        Ok((seen, observed)) => {
            println!(
                "\ncamera's score {} (from the {} pieces block detection sees{})",
                seen.total,
                observed.pieces.len(),
                if observed.skipped.is_empty() {
                    String::new()
                } else {
                    format!(
                        "; {} left out: {}",
                        observed.skipped.len(),
                        observed.skipped.join("; ")
                    )
                }
            );
            if seen != score {
                for (what, points) in &seen.breakdown {
                    println!("  {points:+5}  {what}");
                }
            }
        }
        Err(e) => println!("\ncamera's score: none ({e})"),
    }
}

/// Writes the event's result, stamped with the run's provenance, to `file` (and into the
/// session's folder).
fn write_result(
    rt: &crate::runtime::Runtime,
    result: serde_json::Value,
    file: &Path,
    session: Option<&Path>,
) -> anyhow::Result<()> {
    let stamp = rt.provenance();
    let text = serde_json::to_string_pretty(&stamp.into_json(result))?;
    crate::fsutil::write_atomic(file, text.as_bytes())?;
    println!("\nwrote {}", file.display());
    if let (Some(dir), Some(name)) = (session, file.file_name()) {
        crate::fsutil::write_atomic(&dir.join(name), text.as_bytes())?;
        println!("session recorded in {}", dir.display());
    }
    Ok(())
}

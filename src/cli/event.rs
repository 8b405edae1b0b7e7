//! `armlab event NAME --level L`: a competition event on the simulator: a random starting
//! layout for the level, the event's script (vision only: the `world` ground truth is refused),
//! and the score by the published rules from the final world, with a breakdown.

use super::run::RunArgs;
use crate::events::Event;
use crate::runtime::{Pace, TaskStatus};
use clap::Args;
use std::path::{Path, PathBuf};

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
) -> Result<(crate::events::Score, crate::events::observed::Observed), String> {
    let mut s = rt
        .station()
        .lock()
        .map_err(|_| "the station lock is poisoned".to_string())?;
    let now = s.now;
    let vision = s.vision.as_mut().ok_or("this station has no camera")?;
    vision.detect_blocks(now)?;
    let observed = crate::events::observed::pieces_from(&vision.blocks, &cell.cubes);
    Ok((
        event.score(cell, level, &observed.pieces, elapsed),
        observed,
    ))
}

/// Runs the event and prints the score; exit code 0 if the run finished.
pub fn run(a: EventArgs) -> anyhow::Result<i32> {
    let event = Event::parse(&a.name).map_err(anyhow::Error::msg)?;
    let model = crate::kin::load::load_robot(&a.robot)?;
    let w = crate::config::workcell::load_workcell(model.workcell_name())?;
    let layout = event
        .layout(a.level, a.seed, &w)
        .map_err(anyhow::Error::msg)?;
    let n_pieces = layout.len();
    let start = layout.clone();
    let own = super::robot_data_dir(&a.data, Some("event"), &model);
    let sag = super::aim::sag_for(&a.sag, &a.data, &own, &a.robot, true)?;
    let run = RunArgs {
        script: match &a.script {
            Some(p) if p.is_file() => p.clone(),
            Some(p) => anyhow::bail!(
                "--script {}: no such file (give the path of your strategy script)",
                p.display()
            ),
            None => script_for(event.script()),
        },
        sim: true,
        arm: None,
        robot: a.robot.clone(),
        headless: !a.dashboard,
        speed: a.speed,
        auto_run: false,
        seed: a.seed,
        data: Some(own.clone()),
        args: vec![format!("level={}", a.level)],
        watchdog_ms: 100,
        timeout: event.time_limit() * 2.0,
        start: "home".into(),
        camera: None,
        scene: None,
        intrinsics: "factory".into(),
        camera_fps: 30.0,
        record: None,
        record_fps: a.record_fps,
        sag: Some(sag),
    };
    let mut rt = match super::run::station(&run)? {
        Ok(rt) => rt,
        Err(code) => return Ok(code),
    };
    let world = {
        let mut s = rt
            .station()
            .lock()
            .map_err(|_| anyhow::anyhow!("the station lock is poisoned"))?;
        let world = s
            .world
            .clone()
            .ok_or_else(|| anyhow::anyhow!("the event needs the simulator"))?;
        {
            let mut wl = world
                .lock()
                .map_err(|_| anyhow::anyhow!("the world lock is poisoned"))?;
            wl.clear();
            for p in layout {
                wl.spawn(p).map_err(anyhow::Error::msg)?;
            }
        }
        s.event = Some(a.name.clone());
        world
    };
    println!(
        "== {} level {} (seed {}): {} pieces, {:.0} s",
        a.name,
        a.level,
        a.seed,
        n_pieces,
        event.time_limit()
    );
    let session = match &a.record {
        Some(given) => {
            let dir = super::session::session_dir(given, &own.join("sessions"), Path::new(&a.name));
            Some(super::session::start(
                &mut rt,
                &dir,
                a.record_fps,
                &run.script,
            )?)
        }
        None => None,
    };
    rt.start();
    let (status, elapsed) = if a.dashboard {
        let status = crate::tui::terminal::run_local(&mut rt, None)?;
        // The clock goes on while the dashboard stays open after the task: the run took until
        // the runtime's "task finished" (or failed) line.
        let s = rt
            .station()
            .lock()
            .map_err(|_| anyhow::anyhow!("the station lock is poisoned"))?;
        let ended = s
            .log_book()
            .lines()
            .iter()
            .rev()
            .find(|l| {
                l.source == "runtime"
                    && (l.text == "task finished" || l.text.starts_with("task failed"))
            })
            .map(|l| l.t)
            // Left before the end: the run took until then.
            .unwrap_or(s.now);
        (status, ended)
    } else {
        let status = rt.run_until_done(run.timeout, |rt| {
            let lines = rt.take_new_lines();
            for l in lines {
                println!("{:9.3} {}: {}", l.t, l.source, l.text);
            }
        });
        let elapsed = rt.station().lock().map(|s| s.now).unwrap_or(f64::INFINITY);
        (status, elapsed)
    };
    if rt.quit_requested().is_some() {
        super::run::stop_here(&rt.shut_down("quit"))?;
    }
    let pieces = world
        .lock()
        .map_err(|_| anyhow::anyhow!("the world lock is poisoned"))?
        .pieces()
        .to_vec();
    let score = event.score(&w, a.level, &pieces, elapsed);
    println!("\nscore {} ({:.1} s of station time)", score.total, elapsed);
    if event != Event::ToTheSky {
        // (To the sky's full marks depend on the tallest tower the arm reaches; its script
        // states that number.)
        println!(
            "full marks {}",
            event.full_marks(&w, a.level, &start, usize::MAX)
        );
    }
    for (what, points) in &score.breakdown {
        println!("  {points:+5}  {what}");
    }
    // What a real station can score: the pieces its camera sees at the end.
    let seen_score = camera_score(&rt, &w, event, a.level, elapsed);
    match &seen_score {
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
            if *seen != score {
                for (what, points) in &seen.breakdown {
                    println!("  {points:+5}  {what}");
                }
            }
        }
        Err(e) => println!("\ncamera's score: none ({e})"),
    }
    super::run::stop_here(&rt.shut_down("the event ended"))?;
    // The result, stamped with where it came from (beside the data, and in the session).
    let result = serde_json::json!({
        "event": a.name,
        "level": a.level,
        "seed": a.seed,
        "robot": a.robot,
        "script": run.script.display().to_string(),
        "elapsed_s": elapsed,
        "status": format!("{status:?}"),
        "score": score.total,
        "breakdown": score.breakdown,
        "full_marks": (event != Event::ToTheSky).then(|| event.full_marks(&w, a.level, &start, usize::MAX)),
        "camera_score": seen_score.as_ref().ok().map(|(s, _)| s.total),
    });
    let stamp = rt
        .station()
        .lock()
        .map(|s| (*s.provenance).clone())
        .unwrap_or_else(|_| crate::provenance::Stamp::code());
    let text = serde_json::to_string_pretty(&stamp.into_json(result))?;
    let file = format!("event_{}_L{}_s{}.json", a.name, a.level, a.seed);
    crate::fsutil::write_atomic(&own.join(&file), text.as_bytes())?;
    println!("\nwrote {}", own.join(&file).display());
    if let Some(dir) = &session {
        crate::fsutil::write_atomic(&dir.join(&file), text.as_bytes())?;
        println!("session recorded in {}", dir.display());
    }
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

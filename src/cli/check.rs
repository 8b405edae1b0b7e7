//! `armlab check cp1|cp2|cp3|all`: runs the acceptance checks of the lab's checkpoints
//! (scripts/checks/<name>.lua) headless, prints one line per criterion, writes a report, and
//! exits non-zero if anything failed.

use super::run::RunArgs;
use crate::runtime::station::Criterion;
use crate::runtime::{Pace, TaskStatus};
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;

/// `armlab check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// cp1, cp2, cp3 or all.
    pub name: String,
    /// The simulator (the default).
    #[arg(long)]
    pub sim: bool,
    /// A real arm, e.g. lite6://192.168.1.194.
    #[arg(long)]
    pub arm: Option<String>,
    /// Write report.md and results.csv here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Seed for the simulator's scenes and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robot: a name under config/arm/ or a path to a TOML file.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// Where the checks keep their files (calibration, data).
    #[arg(long, default_value = "data/check")]
    pub data: PathBuf,
}

fn script_for(name: &str) -> PathBuf {
    let rel = format!("scripts/checks/{name}.lua");
    let near_config = crate::config::config_dir().parent().map(|p| p.join(&rel));
    match near_config {
        Some(p) if p.is_file() => p,
        _ => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(rel),
    }
}

/// Runs one check; its criteria, and the task's failure if it failed.
fn run_one(
    a: &CheckArgs,
    name: &str,
) -> anyhow::Result<(
    Vec<Criterion>,
    Vec<crate::runtime::station::ReportTable>,
    Option<String>,
)> {
    let run = RunArgs {
        script: script_for(name),
        sim: a.sim || a.arm.is_none(),
        arm: a.arm.clone(),
        robot: a.robot.clone(),
        headless: true,
        speed: if a.arm.is_some() {
            Pace::Real(1.0)
        } else {
            Pace::Max
        },
        auto_run: false,
        seed: a.seed,
        data: a.data.clone(),
        args: a
            .report
            .as_ref()
            .map(|r| vec![format!("report={}", r.display())])
            .unwrap_or_default(),
        watchdog_ms: 100,
        timeout: 3600.0,
        start: "home".into(),
        camera: None,
        scene: None,
        intrinsics: "factory".into(),
    };
    let mut rt = match super::run::station(&run)? {
        Ok(rt) => rt,
        Err(_) => anyhow::bail!("{}: the check script does not load", run.script.display()),
    };
    println!("== {name} ({})", run.script.display());
    rt.start();
    let status = rt.run_until_done(run.timeout, |rt| {
        let lines = rt.take_new_lines();
        for l in lines {
            if l.source == "runtime" && l.text.starts_with("task") {
                continue;
            }
            println!("  {}", l.text);
        }
    });
    let s = rt
        .station()
        .lock()
        .map_err(|_| anyhow::anyhow!("the station lock is poisoned"))?;
    let mut checks = s.checks.clone();
    for c in &mut checks {
        c.check = name.to_string();
    }
    let failure = match status {
        TaskStatus::Finished => None,
        TaskStatus::Failed(e) => Some(e),
        other => Some(format!("{other:?}")),
    };
    Ok((checks, s.report_tables.clone(), failure))
}

/// Runs the checks; exit code 1 if any criterion failed or a check did not finish.
pub fn run(a: CheckArgs) -> anyhow::Result<i32> {
    let names: Vec<&str> = match a.name.as_str() {
        "all" => vec!["cp1", "cp2", "cp3"],
        n @ ("cp1" | "cp2" | "cp3") => vec![n],
        other => anyhow::bail!("check {other}: say cp1, cp2, cp3 or all"),
    };
    let mut all = Vec::new();
    let mut tables = Vec::new();
    let mut failures = Vec::new();
    for n in &names {
        let (c, t, f) = run_one(&a, n)?;
        if let Some(f) = f {
            println!("  FAIL {n} did not finish: {f}");
            failures.push(format!("{n}: {f}"));
        }
        all.extend(c);
        tables.extend(t.into_iter().map(|t| (n.to_string(), t)));
    }
    let failed = all.iter().filter(|c| c.pass == Some(false)).count();
    let passed = all.iter().filter(|c| c.pass == Some(true)).count();
    let skipped = all.iter().filter(|c| c.pass.is_none()).count();
    println!(
        "\n{passed} passed, {failed} failed, {skipped} not applicable here{}",
        if failures.is_empty() {
            String::new()
        } else {
            format!("; {} check(s) did not finish", failures.len())
        }
    );
    if let Some(dir) = &a.report {
        std::fs::create_dir_all(dir)?;
        let mut md = format!("# armlab check {}\n\n", a.name);
        let _ = writeln!(
            md,
            "{passed} passed, {failed} failed, {skipped} not applicable.\n"
        );
        for n in &names {
            let _ = writeln!(
                md,
                "## {n}\n\n| | criterion | measured | wanted | meaning |\n|---|---|---|---|---|"
            );
            for c in all.iter().filter(|c| c.check == *n) {
                let v = match c.pass {
                    Some(true) => "PASS",
                    Some(false) => "**FAIL**",
                    None => "n/a",
                };
                let _ = writeln!(
                    md,
                    "| {v} | {} | {} | {} | {} |",
                    c.name, c.measured, c.threshold, c.meaning
                );
            }
            for (_, t) in tables.iter().filter(|(c, _)| c == n) {
                let _ = writeln!(
                    md,
                    "\n### {}\n\n| {} |\n|{}|",
                    t.title,
                    t.header.join(" | "),
                    vec!["---"; t.header.len()].join("|")
                );
                for r in &t.rows {
                    let _ = writeln!(md, "| {} |", r.join(" | "));
                }
            }
            md.push('\n');
        }
        for f in &failures {
            let _ = writeln!(md, "**Did not finish:** {f}\n");
        }
        // The figures the checks wrote to the data directory (cpN_*.png) go with the report.
        let mut figures: Vec<String> = Vec::new();
        if let Ok(entries) = std::fs::read_dir(&a.data) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().to_string();
                if name.starts_with("cp") && name.ends_with(".png") {
                    std::fs::copy(e.path(), dir.join(&name))?;
                    figures.push(name);
                }
            }
        }
        figures.sort();
        if !figures.is_empty() {
            md.push_str("## Figures\n\n");
            for f in &figures {
                let _ = writeln!(md, "![{f}]({f})\n");
            }
        }
        crate::fsutil::write_atomic(&dir.join("report.md"), md.as_bytes())?;
        let mut csv = String::from("check,criterion,result,measured,wanted,meaning\n");
        let q = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
        for c in &all {
            let v = match c.pass {
                Some(true) => "pass",
                Some(false) => "fail",
                None => "n/a",
            };
            let _ = writeln!(
                csv,
                "{},{},{v},{},{},{}",
                c.check,
                q(&c.name),
                q(&c.measured),
                q(&c.threshold),
                q(&c.meaning)
            );
        }
        crate::fsutil::write_atomic(&dir.join("results.csv"), csv.as_bytes())?;
        println!(
            "wrote {} and {}",
            dir.join("report.md").display(),
            dir.join("results.csv").display()
        );
    }
    Ok(if failed == 0 && failures.is_empty() {
        0
    } else {
        1
    })
}

//! `armlab check cp1|cp2|cp3|all`: runs the acceptance checks of the lab's checkpoints
//! (scripts/checks/<name>.lua) headless, prints one line per criterion, writes a report, and
//! exits non-zero if anything failed.

use crate::runtime::builder::{ArmChoice, BuildError, StationBuilder};
use crate::runtime::report::Criterion;
use crate::runtime::{Pace, TaskStatus};
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;

/// `armlab check`.
#[derive(Debug, Args)]
pub struct CheckArgs {
    /// cp1, cp2, cp3 or all (the station's scripts/checks/), or the path of any check script.
    #[arg(required_unless_present = "compare")]
    pub name: Option<String>,
    /// Compare two report folders (each with results.csv and provenance.json from
    /// `--report`) criterion by criterion, and say where their stamps differ.
    #[arg(long, num_args = 2, value_names = ["A", "B"], conflicts_with = "name")]
    pub compare: Option<Vec<PathBuf>>,
    /// Record each check's run as a session (DIR/<check>/; default:
    /// DATA/check/sessions/<time>-<check>/), for `armlab replay` and `armlab plot`.
    #[arg(long, value_name = "DIR", num_args = 0..=1, default_missing_value = super::session::NEW_SESSION)]
    pub record: Option<PathBuf>,
    /// Camera frames a second a recording keeps (0: none; at most the frames a check takes).
    #[arg(long, default_value_t = crate::session::DEFAULT_RECORD_FPS, value_parser = super::session::parse_record_fps)]
    pub record_fps: f64,
    #[command(flatten)]
    pub foxglove: super::session::FoxgloveArg,
    #[command(flatten)]
    pub record_format: super::session::RecordFormatArg,
    /// The simulator (the default).
    #[arg(long)]
    pub sim: bool,
    /// A real arm: lite6://192.168.1.194, or rx200:///dev/ttyUSB0 (with --robot rx200).
    #[arg(long)]
    pub arm: Option<String>,
    /// The camera: sim (the default in the simulator), none (the default with --arm),
    /// realsense, realsense:FILE.bag (a librealsense recording) or replay:DIR. Without one the
    /// camera criteria are left out.
    #[arg(long)]
    pub camera: Option<String>,
    /// Write report.md and results.csv here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Seed for the simulator's scenes and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robot: a name under config/arm/ or a path to a TOML file.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// Where the checks keep their files (calibration, data) (default: the station's data/check/; see `armlab where`).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// The fitted sag model to aim the arm with (default: the data folder's sag.json, else the
    /// station's data/sag.json; in the simulator, with a sagging arm and none yet, a volume
    /// calibration makes it first).
    #[arg(long)]
    pub sag: Option<PathBuf>,
    /// Check arguments, `key=value`, as `ctx.args.key` (e.g. `fixture=1`: the tagged fixture
    /// is in the gripper of a real station for cp2's 3-D study).
    #[arg(long = "arg", value_name = "KEY=VALUE")]
    pub args: Vec<String>,
}

fn script_for(name: &str) -> PathBuf {
    crate::config::root::root()
        .scripts()
        .join(format!("checks/{name}.lua"))
}

/// The checks `name` stands for, each (name in the report, script): the stock names are
/// shortcuts for the station's scripts/checks/; anything ending in .lua or holding a `/` is a
/// check script of the student's own, named after its file.
fn checks_for(name: &str) -> anyhow::Result<Vec<(String, PathBuf)>> {
    let stock = |n: &str| (n.to_string(), script_for(n));
    Ok(match name {
        "all" => vec![stock("cp1"), stock("cp2"), stock("cp3")],
        n @ ("cp1" | "cp2" | "cp3") => vec![stock(n)],
        path if path.ends_with(".lua") || path.contains('/') => {
            let p = PathBuf::from(path);
            if !p.is_file() {
                anyhow::bail!(
                    "check {path}: no such file (give a check script's path, or cp1, cp2, cp3 or all)"
                );
            }
            let label = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.to_string());
            vec![(label, p)]
        }
        other => anyhow::bail!(
            "check {other}: say cp1, cp2, cp3 or all, or give the path of a check script (my_check.lua)"
        ),
    })
}

/// What one check reported.
struct Outcome {
    criteria: Vec<Criterion>,
    tables: Vec<crate::runtime::report::ReportTable>,
    /// (file in the data directory, caption).
    figures: Vec<(String, String)>,
    /// Why the task did not finish, if it did not.
    failure: Option<String>,
    /// Where its results come from.
    stamp: crate::provenance::Stamp,
}

/// Runs one check.
fn run_one(
    a: &CheckArgs,
    name: &str,
    script: &std::path::Path,
    sag: &std::path::Path,
    data: &std::path::Path,
    progress: &mut Progress,
) -> anyhow::Result<Outcome> {
    let mut built = StationBuilder::new(script, &a.robot)?
        .arm(ArmChoice::from_flags(a.sim, a.arm.as_deref()))
        .pace(if a.arm.is_some() {
            Pace::Real(1.0)
        } else {
            Pace::Max
        })
        .seed(a.seed)
        .data_dir(data)
        .args_written(&a.args)?
        .sag_file(Some(sag.to_path_buf()))
        .stop_on_signals();
    if let Some(r) = &a.report {
        built = built.arg("report", &r.display().to_string());
    }
    if let Some(c) = &a.camera {
        built = built.camera(c.parse()?);
    }
    let mut rt = match built.build() {
        Ok(rt) => rt,
        Err(BuildError::Script { .. }) => {
            anyhow::bail!("{}: the check script does not load", script.display())
        }
        Err(e) => return Err(e.into()),
    };
    println!("== {name} ({})", script.display());
    if let Some(given) = &a.record {
        let dir = if given.as_os_str() == super::session::NEW_SESSION {
            super::session::default_dir(&data.join("sessions"), script)
        } else {
            given.join(name)
        };
        super::session::start(&mut rt, &dir, a.record_fps, &a.record_format, script)?;
    }
    super::session::serve_foxglove(&mut rt, &a.foxglove)?;
    rt.start();
    let status = rt.run_until_done(3600.0, |rt| {
        let lines = rt.take_new_lines();
        if !lines.is_empty() {
            progress.clear();
        }
        for l in lines {
            if l.source == "runtime" && l.text.starts_with("task") {
                continue;
            }
            println!("  {}", l.text);
        }
        // The callback runs every tick: the station is only asked when a bar is drawn.
        if progress.on {
            let criteria = rt.criteria_count();
            progress.show(name, criteria);
        }
    });
    progress.clear();
    let ending = rt.shut_down("the check ended");
    if let Some(dir) = &ending.session {
        println!("  session recorded in {}", dir.display());
    }
    super::ending::stop_here(&ending)?;
    let report = rt.report();
    let mut checks = report.criteria().to_vec();
    for c in &mut checks {
        c.check = name.to_string();
    }
    let failure = match status {
        TaskStatus::Finished => None,
        TaskStatus::Failed(e) => Some(e),
        other => Some(format!("{other:?}")),
    };
    Ok(Outcome {
        criteria: checks,
        tables: report.tables().to_vec(),
        figures: report.figures().to_vec(),
        failure,
        stamp: rt.provenance(),
    })
}

/// A one-line progress bar on a terminal (nothing when the output is not one): the check
/// running, the criteria it has reported, and the time so far.
struct Progress {
    on: bool,
    started: std::time::Instant,
    /// Checks done before this one, and how many there are.
    done: usize,
    of: usize,
    shown: bool,
    last: std::time::Instant,
}

impl Progress {
    fn new(of: usize) -> Progress {
        use std::io::IsTerminal;
        Progress {
            on: std::io::stdout().is_terminal() && std::env::var_os("ARMLAB_NO_PROGRESS").is_none(),
            started: std::time::Instant::now(),
            done: 0,
            of,
            shown: false,
            last: std::time::Instant::now(),
        }
    }

    fn show(&mut self, name: &str, criteria: usize) {
        // Redrawn at most 10 times a second (the callback runs every station tick).
        if !self.on || (self.shown && self.last.elapsed() < std::time::Duration::from_millis(100)) {
            return;
        }
        self.last = std::time::Instant::now();
        let width = 24;
        let filled = (width * self.done) / self.of.max(1);
        let bar: String = (0..width)
            .map(|i| {
                if i < filled {
                    '█'
                } else if i == filled {
                    '▌'
                } else {
                    '·'
                }
            })
            .collect();
        print!(
            "\r  [{bar}] {}/{} {name}: {criteria} criteria, {:.0} s ",
            self.done + 1,
            self.of,
            self.started.elapsed().as_secs_f64()
        );
        let _ = std::io::Write::flush(&mut std::io::stdout());
        self.shown = true;
    }

    fn clear(&mut self) {
        if self.shown {
            print!("\r\x1b[2K");
            let _ = std::io::Write::flush(&mut std::io::stdout());
            self.shown = false;
        }
    }
}

/// What a series of checks gave: the criteria, tables, figures and stamps of each, and the
/// checks that did not finish.
struct Series<'a> {
    names: Vec<&'a str>,
    all: Vec<Criterion>,
    tables: Vec<(String, crate::runtime::report::ReportTable)>,
    /// (check, file, caption).
    figures: Vec<(String, String, String)>,
    failures: Vec<String>,
    stamps: Vec<(String, crate::provenance::Stamp)>,
}

impl Series<'_> {
    /// (passed, failed, not applicable).
    fn tally(&self) -> (usize, usize, usize) {
        let count = |p: Option<bool>| self.all.iter().filter(|c| c.pass == p).count();
        (count(Some(true)), count(Some(false)), count(None))
    }
}

/// Runs the checks `name` names (or compares two reports) and prints one line per criterion;
/// exit code 0 if every criterion passed and every check finished.
pub fn run(a: CheckArgs) -> anyhow::Result<i32> {
    if let Some(pair) = &a.compare {
        return super::compare::run(&pair[0], &pair[1]);
    }
    let Some(check_name) = a.name.clone() else {
        anyhow::bail!("say which check: cp1, cp2, cp3 or all (or --compare A B)");
    };
    let checks = checks_for(&check_name)?;
    let mut series = Series {
        names: checks.iter().map(|(n, _)| n.as_str()).collect(),
        all: Vec::new(),
        tables: Vec::new(),
        figures: Vec::new(),
        failures: Vec::new(),
        stamps: Vec::new(),
    };
    let mut progress = Progress::new(checks.len());
    let model = crate::kin::load::load_robot(&a.robot)?;
    let own = super::robot_data_dir(&a.data, Some("check"), &model);
    // What the data folder holds before the checks run: every file they write or change is
    // theirs, and goes into the report whatever its name.
    let before = listing(&own);
    let sag = super::aim::sag_for(
        &a.sag,
        &a.data,
        &own,
        &a.robot,
        a.arm.is_none() || a.sim,
        super::aim::Shown::Printed,
    )?;
    for (n, script) in &checks {
        let o = run_one(&a, n, script, &sag, &own, &mut progress)?;
        progress.done += 1;
        if let Some(f) = o.failure {
            println!("  FAIL {n} did not finish: {f}");
            series.failures.push(format!("{n}: {f}"));
        }
        series.all.extend(o.criteria);
        series.stamps.push((n.to_string(), o.stamp));
        series
            .tables
            .extend(o.tables.into_iter().map(|t| (n.to_string(), t)));
        series
            .figures
            .extend(o.figures.into_iter().map(|(f, c)| (n.to_string(), f, c)));
    }
    let (passed, failed, skipped) = series.tally();
    println!(
        "\n{passed} passed, {failed} failed, {skipped} not applicable here{}",
        if series.failures.is_empty() {
            String::new()
        } else {
            format!("; {} check(s) did not finish", series.failures.len())
        }
    );
    let mut missing = Vec::new();
    if let Some(dir) = &a.report {
        missing = write_report(dir, &check_name, &series, (&own, &before))?;
        for f in &missing {
            println!(
                "  FAIL the report links {f}, which no check wrote (check.figure names the file the check writes)"
            );
        }
    }
    Ok(
        if failed == 0 && series.failures.is_empty() && missing.is_empty() {
            0
        } else {
            1
        },
    )
}

/// Writes `report.md` (every criterion, table and figure), `results.csv`, `provenance.json`
/// and every file the checks wrote or changed in the data folder (`own`, which held `before`)
/// into `dir`; the figures report.md links that are not there.
fn write_report(
    dir: &std::path::Path,
    check_name: &str,
    series: &Series<'_>,
    (own, before): (&std::path::Path, &Listing),
) -> anyhow::Result<Vec<String>> {
    std::fs::create_dir_all(dir)?;
    let (passed, failed, skipped) = series.tally();
    let mut md = format!("# armlab check {check_name}\n\n");
    let _ = writeln!(
        md,
        "{passed} passed, {failed} failed, {skipped} not applicable.\n"
    );
    for n in &series.names {
        check_section(&mut md, n, series);
    }
    for f in &series.failures {
        let _ = writeln!(md, "**Did not finish:** {f}\n");
    }
    copy_check_files(&mut md, dir, series, (own, before))?;
    let missing: Vec<String> = series
        .figures
        .iter()
        .map(|(_, f, _)| f.clone())
        .filter(|f| !dir.join(f).is_file())
        .collect();
    provenance_section(&mut md, dir, &series.stamps)?;
    crate::fsutil::write_atomic(&dir.join("report.md"), md.as_bytes())?;
    crate::fsutil::write_atomic(
        &dir.join("results.csv"),
        results_csv(&series.all).as_bytes(),
    )?;
    println!(
        "wrote {}, {} and {}",
        dir.join("report.md").display(),
        dir.join("results.csv").display(),
        dir.join("provenance.json").display()
    );
    Ok(missing)
}

/// A check's part of report.md: its criteria, figures (with captions) and tables.
fn check_section(md: &mut String, n: &str, series: &Series<'_>) {
    let _ = writeln!(
        md,
        "## {n}\n\n| | criterion | measured | wanted | meaning |\n|---|---|---|---|---|"
    );
    for c in series.all.iter().filter(|c| c.check == n) {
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
    // Its figures, with their captions (copied next to the report).
    for (_, f, c) in series.figures.iter().filter(|(c, _, _)| c == n) {
        let _ = writeln!(md, "\n![{c}]({f})\n\n*{f}: {c}*");
    }
    for (_, t) in series.tables.iter().filter(|(c, _)| c == n) {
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

/// The files of a folder (plain names) and their (modified time, length).
type Listing = std::collections::BTreeMap<String, (Option<std::time::SystemTime>, u64)>;

/// What `dir` holds now (empty when it does not exist).
fn listing(dir: &std::path::Path) -> Listing {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let m = e.metadata().ok().filter(|m| m.is_file())?;
            let name = e.file_name().to_string_lossy().to_string();
            Some((name, (m.modified().ok(), m.len())))
        })
        .collect()
}

/// Copies every file the checks wrote or changed in the data folder (`own`, which held
/// `before`), and every figure they named, next to the report: images not linked by a
/// caption are listed at the end, the other files as the checks' data.
fn copy_check_files(
    md: &mut String,
    dir: &std::path::Path,
    series: &Series<'_>,
    (own, before): (&std::path::Path, &Listing),
) -> anyhow::Result<()> {
    let mut extra: Vec<String> = Vec::new();
    let mut data_files: Vec<String> = Vec::new();
    for (name, stamp) in listing(own) {
        let named = series.figures.iter().any(|(_, f, _)| *f == name);
        if !named && before.get(&name) == Some(&stamp) {
            continue;
        }
        std::fs::copy(own.join(&name), dir.join(&name))?;
        let image = [".png", ".jpg", ".jpeg"].iter().any(|x| name.ends_with(x));
        if !image {
            data_files.push(name);
        } else if !named {
            extra.push(name);
        }
    }
    if !extra.is_empty() {
        md.push_str("## Other figures\n\n");
        for f in &extra {
            let _ = writeln!(md, "![{f}]({f})\n");
        }
    }
    if !data_files.is_empty() {
        md.push_str("## Files the checks wrote\n\n");
        for f in &data_files {
            let _ = writeln!(md, "- [{f}]({f})");
        }
        md.push('\n');
    }
    Ok(())
}

/// Where the results come from: the first check's stamp, and each check's where they differ
/// (a check that calibrates changes the calibration the next one starts from); also as
/// `provenance.json`.
fn provenance_section(
    md: &mut String,
    dir: &std::path::Path,
    stamps: &[(String, crate::provenance::Stamp)],
) -> anyhow::Result<()> {
    let Some((_, first)) = stamps.first() else {
        return Ok(());
    };
    md.push_str("## Provenance\n\n");
    md.push_str(&first.markdown());
    for (n, st) in stamps.iter().skip(1) {
        let d = first.differences(st);
        if !d.is_empty() {
            let words: Vec<String> = d.into_iter().map(|(_, w)| w).collect();
            let _ = writeln!(md, "\n{n} started from: {}", words.join("; "));
        }
    }
    md.push('\n');
    let prov = serde_json::json!({
        "provenance": first,
        "checks": stamps.iter().map(|(n, s)| (n.clone(), serde_json::to_value(s).unwrap_or_default())).collect::<serde_json::Map<_, _>>(),
    });
    crate::fsutil::write_atomic(
        &dir.join("provenance.json"),
        serde_json::to_string_pretty(&prov)?.as_bytes(),
    )?;
    Ok(())
}

/// results.csv: a row per criterion.
fn results_csv(all: &[Criterion]) -> String {
    let mut csv = String::from("check,criterion,result,measured,wanted,meaning\n");
    let q = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    for c in all {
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
    csv
}

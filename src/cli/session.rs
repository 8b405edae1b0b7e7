//! Sessions on the command line: `--record [DIR]` on run/check/event/demo starts one,
//! `armlab replay SESSION` shows it on the dashboard (or prints its log), `armlab plot SESSION`
//! draws its figures.

use crate::runtime::Runtime;
use crate::session::reader::Session;
use crate::session::recorder::Recorder;
use crate::session::{FORMAT, JointInfo, Manifest, RecordFormat, utc_now};
use clap::Args;
use std::path::{Path, PathBuf};

/// What `--record` without a folder stands for: a new folder under the data's sessions/.
pub(super) const NEW_SESSION: &str = "<new>";

/// The folder `--record` named, or (without one) a new one under `base`.
pub(super) fn session_dir(given: &Path, base: &Path, script: &Path) -> PathBuf {
    if given.as_os_str() == NEW_SESSION {
        default_dir(base, script)
    } else {
        given.to_path_buf()
    }
}

/// `--record-fps`: 0 to 60.
pub(super) fn parse_record_fps(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if (0.0..=60.0).contains(&v) => Ok(v),
        _ => Err(format!(
            "{s:?}: frames a second to record, from 0 (none) to 60"
        )),
    }
}

/// A new session folder under `base` named for the time and the script.
pub(super) fn default_dir(base: &Path, script: &Path) -> PathBuf {
    let stamp: String = utc_now()
        .chars()
        .filter(|c| c.is_ascii_digit() || *c == 'T')
        .collect::<String>()
        .replace('T', "-");
    let stem = script
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "session".into());
    let mut dir = base.join(format!("{stamp}-{stem}"));
    let mut n = 2;
    while dir.exists() {
        dir = base.join(format!("{stamp}-{stem}-{n}"));
        n += 1;
    }
    dir
}

/// Starts recording `rt` into `dir` (the runtime's stamp, and copies of the robot and workcell
/// files it hashed); returns the folder.
pub(super) fn start(
    rt: &mut Runtime,
    dir: &Path,
    fps: f64,
    format: &RecordFormatArg,
    script: &Path,
) -> anyhow::Result<PathBuf> {
    let (stamp, joints, tick) = {
        let model = rt.model();
        let joints = model
            .joint_names()
            .iter()
            .zip(model.limits())
            .map(|(name, l)| JointInfo {
                name: name.clone(),
                min: l.min,
                max: l.max,
                speed: l.speed,
            })
            .collect();
        (rt.provenance(), joints, rt.tick())
    };
    // The files the stamp hashed are the ones the run loaded: the session keeps copies.
    let hashed = |h: &Option<crate::provenance::FilesHash>| -> Vec<PathBuf> {
        h.iter()
            .flat_map(|h| h.files.iter().map(PathBuf::from))
            .collect()
    };
    let file_name = |f: &Path| {
        f.file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default()
    };
    let Some(robot_file) = hashed(&stamp.robot_config).into_iter().next() else {
        anyhow::bail!(
            "--record: the robot config {} could not be read",
            stamp.robot
        );
    };
    let robot_rel = format!("config/arm/{}", file_name(&robot_file));
    let mut configs = vec![(robot_rel.clone(), robot_file)];
    for f in hashed(&stamp.workcell_config) {
        configs.push((format!("config/{}", file_name(&f)), f));
    }
    let manifest = Manifest {
        format: FORMAT,
        started: utc_now(),
        provenance: stamp,
        command: std::env::args().collect(),
        script: script.display().to_string(),
        joints,
        tick,
        record_fps: fps,
        robot_file: robot_rel,
        end: None,
        record_format: format.record_format,
    };
    let model = rt.model().clone();
    let rec = Recorder::create(dir, manifest, &configs, model).map_err(anyhow::Error::msg)?;
    rt.record(rec);
    Ok(dir.to_path_buf())
}

/// `--record-format`, the same on `run`, `demo`, `check` and `event`.
#[derive(Debug, Clone, Default, Args)]
pub struct RecordFormatArg {
    /// What `--record` writes: folder (JSON lines and PNG frames, which replay and plot read),
    /// mcap (session.mcap alone, for Foxglove) or folder+mcap.
    #[arg(long, value_name = "FORMAT", default_value = "folder", value_parser = RecordFormat::parse)]
    pub record_format: RecordFormat,
}

/// `--foxglove [ADDR]`, the same on `run`, `demo`, `check` and `event`.
#[derive(Debug, Clone, Default, Args)]
pub struct FoxgloveArg {
    /// Serve the station live to the Foxglove app (WebSocket; default 127.0.0.1:8765, the
    /// app's own default; 0.0.0.0:PORT serves other machines, unencrypted: the book's "Foxglove"
    /// says how to tunnel over SSH instead).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = crate::session::live::DEFAULT_ADDR)]
    pub foxglove: Option<String>,
}

/// Starts the live Foxglove view of `rt` when `--foxglove` gave an address.
pub(super) fn serve_foxglove(rt: &mut Runtime, arg: &FoxgloveArg) -> anyhow::Result<()> {
    let Some(given) = arg.foxglove.as_deref() else {
        return Ok(());
    };
    let addr = crate::session::live::parse_addr(given)?;
    rt.serve_foxglove(addr)?;
    Ok(())
}

/// `armlab replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The session folder (from `--record`).
    pub session: PathBuf,
    /// Print the log with its times instead of the dashboard.
    #[arg(long)]
    pub headless: bool,
}

/// The script versions a session ran and the files of each, counted apart: "1 script version
/// (2 files: task.lua, helper.lua)", or per file how many contents it had when they differ.
fn versions_line(scripts: &[crate::session::ScriptRec]) -> String {
    let generations: std::collections::BTreeSet<u64> =
        scripts.iter().map(|s| s.generation).collect();
    let mut files: Vec<(String, std::collections::BTreeSet<&str>)> = Vec::new();
    for s in scripts {
        let name = std::path::Path::new(&s.file)
            .file_name()
            .map_or(s.file.clone(), |n| n.to_string_lossy().into_owned());
        match files.iter_mut().find(|(n, _)| *n == name) {
            Some((_, shas)) => {
                shas.insert(&s.sha256);
            }
            None => files.push((name, [s.sha256.as_str()].into())),
        }
    }
    let n = generations.len();
    let listed: Vec<String> = files
        .iter()
        .map(|(name, shas)| match shas.len() {
            1 => name.clone(),
            k => format!("{name} in {k} versions"),
        })
        .collect();
    format!(
        "{n} script version{} ({} file{}: {})",
        if n == 1 { "" } else { "s" },
        files.len(),
        if files.len() == 1 { "" } else { "s" },
        listed.join(", ")
    )
}

/// Replays a session; never touches an arm.
pub fn replay(a: ReplayArgs) -> anyhow::Result<i32> {
    let session = Session::open(&a.session).map_err(anyhow::Error::msg)?;
    for n in &session.notes {
        eprintln!("armlab: {}: {n}", a.session.display());
    }
    if a.headless {
        let m = &session.manifest;
        println!(
            "session {} — {} ({}), started {}",
            a.session.display(),
            m.script,
            m.provenance.line(),
            m.started
        );
        for l in &session.log {
            println!("{:9.3} {} {}: {}", l.t, l.level.label(), l.source, l.text);
        }
        println!(
            "{:.1} s of station time: {} arm states, {} commands ({} refused), {} events, {} frames, {}; {}",
            session.end_time(),
            session.states.len(),
            session.commands.len(),
            session
                .commands
                .iter()
                .filter(|c| !c.command.passed)
                .count(),
            session.events.len(),
            session.frames.len(),
            versions_line(&session.scripts),
            match &m.end {
                Some(e) if e.dropped_frames > 0 => format!(
                    "ended {}: {} ({} frames dropped: the encoder was behind)",
                    e.ended, e.status, e.dropped_frames
                ),
                Some(e) => format!("ended {}: {}", e.ended, e.status),
                None => "cut short (no end recorded)".into(),
            }
        );
        return Ok(0);
    }
    let mut timeline = crate::session::timeline::Timeline::new(session);
    crate::tui::terminal::run_replay(&mut timeline)?;
    Ok(0)
}

/// `armlab plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The session folder (from `--record`).
    pub session: PathBuf,
    /// Where the figures go (default: SESSION/plots).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write the plotted series as CSV.
    #[arg(long)]
    pub csv: bool,
}

/// Draws a session's figures.
pub fn plot(a: PlotArgs) -> anyhow::Result<i32> {
    let session = Session::open(&a.session).map_err(anyhow::Error::msg)?;
    for n in &session.notes {
        eprintln!("armlab: {}: {n}", a.session.display());
    }
    // Default: the session's plots/, which must stay inside it (a symlinked plots/ is not
    // followed out); an --out the person names is theirs to choose.
    let out = match a.out {
        Some(out) => out,
        None => crate::fsutil::inside(&a.session, std::path::Path::new("plots"))?,
    };
    let files = crate::session::plot::write(&session, &out, a.csv).map_err(anyhow::Error::msg)?;
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(0)
}

/// `armlab export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The session folder (from `--record`).
    pub session: PathBuf,
    /// The MCAP file to write (for the Foxglove app, or any MCAP reader).
    #[arg(long, value_name = "FILE")]
    pub mcap: PathBuf,
}

/// Writes a session as MCAP.
pub fn export(a: ExportArgs) -> anyhow::Result<i32> {
    let session = Session::open(&a.session).map_err(anyhow::Error::msg)?;
    for n in &session.notes {
        eprintln!("armlab: {}: {n}", a.session.display());
    }
    let n = crate::session::mcap::export(&session, &a.mcap).map_err(anyhow::Error::msg)?;
    let counts: Vec<String> = n.counts.iter().map(|(t, n)| format!("{t} {n}")).collect();
    println!("wrote {}: {} messages", a.mcap.display(), counts.join(", "));
    Ok(0)
}

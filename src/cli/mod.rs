//! The command line: argument shapes (clap) and one function per subcommand.

mod aim;
mod attach;
mod check;
mod compare;
mod demo;
mod docs;
mod ending;
mod eval;
mod event;
pub mod fake;
pub mod fake_rx200;
mod kincmd;
mod lint;
mod reach;
mod record;
mod run;
mod session;

use clap::{Parser, Subcommand};

/// The armlab command line.
#[derive(Debug, Parser)]
#[command(
    name = "armlab",
    version,
    about = "Runtime for a ROB 550 robot-arm lab station (UFACTORY Lite 6 / Interbotix RX200)",
    long_about = "Runtime for a ROB 550 robot-arm lab station: kinematics, simulator, Lua tasks.\n\
                  Units are mm and rad everywhere (degrees only where --deg says so).\n\n\
                  Where things are found: a station folder holds config/, scripts/ and data/. It is\n\
                  --root DIR, else $ARMLAB_ROOT, else the current folder or the nearest parent with\n\
                  config/ and scripts/, else the stock files built into armlab (unpacked under\n\
                  ~/.local/share/armlab/). `armlab init DIR` writes a new station folder;\n\
                  `armlab where` prints the folders in use."
)]
pub struct Cli {
    /// The station folder (config/, scripts/, data/); see "Where things are found" above.
    #[arg(long, global = true, value_name = "DIR")]
    pub root: Option<std::path::PathBuf>,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Forward kinematics: joint angles to the flange (or tool) pose.
    Fk(kincmd::FkArgs),
    /// Inverse kinematics: a pose to every joint solution.
    Ik(kincmd::IkArgs),
    /// Compare two FK formulations over random in-limit configurations (lab Tasks 2.2/2.3).
    Sweep(kincmd::SweepArgs),
    /// The simulated workcell running scripts/tasks/demo.lua: calibrate the camera from the
    /// tags, find the blocks, sort them by size (`--kinematics`: a walkthrough of FK and IK).
    Demo(demo::DemoArgs),
    /// Run a Lua task script on the simulated arm, with the dashboard (or --headless).
    Run(run::RunArgs),
    /// Watch (or with --control steer) a running station from another terminal.
    Attach(attach::AttachArgs),
    /// Record camera frames into a folder (RGB PNG, 16-bit depth PNG, camera.json) or a
    /// librealsense recording (FILE.bag).
    Record(record::RecordArgs),
    /// Show a recorded session (`--record`) on the dashboard as if live, or print its log.
    Replay(session::ReplayArgs),
    /// Figures (PNG) of a recorded session: joints, tool path, speeds, vendor FK; `--csv`.
    Plot(session::PlotArgs),
    /// A recorded session as MCAP (`--mcap FILE`), for the Foxglove app or any MCAP reader.
    Export(session::ExportArgs),
    /// Map where top-down grasps are reachable over the board (numbers and a PNG).
    Reach(reach::ReachArgs),
    /// Run the acceptance checks of a checkpoint (cp1, cp2, cp3, all) and write a report.
    Check(check::CheckArgs),
    /// A competition event on the simulator, scored by the published rules.
    Event(event::EventArgs),
    /// Score block detection on random simulated scenes: errors and the confusion matrix.
    #[command(name = "eval-blocks")]
    EvalBlocks(eval::EvalArgs),
    /// A fake Lite 6 controller speaking the real protocol on loopback.
    #[command(name = "fake-lite6")]
    FakeLite6(fake::FakeArgs),
    /// A fake RX200 servo bus (seven Dynamixels, Protocol 2.0) behind a pseudo-terminal.
    #[command(name = "fake-rx200")]
    FakeRx200(fake_rx200::FakeRx200Args),
    /// Check scripts (default: the station's scripts/) with selene's lints and the API: a
    /// misspelt call, config key or module is an error with the names that exist.
    Lint(lint::LintArgs),
    /// The API as a selene standard library (YAML), for an editor's selene plugin.
    #[command(name = "lint-std")]
    LintStd(lint::LintStdArgs),
    /// Write the book's generated parts: the Lua API reference (from the stubs) and the
    /// dashboard's picture (the demo on the simulator).
    Docs(docs::DocsArgs),
    /// Print the station folder in use (and how it was found), its config, scripts and data.
    Where,
    /// Write the stock config/ and scripts/ (and an empty data/) into DIR, a new station folder.
    Init(InitArgs),
}

/// `armlab init`.
#[derive(Debug, clap::Args)]
pub struct InitArgs {
    /// The folder to make a station folder of (created if missing).
    pub dir: std::path::PathBuf,
    /// Replace files that are already there (by default they are kept).
    #[arg(long)]
    pub overwrite: bool,
}

/// Rewrites negative numbers in exponent form (`-2.29e-14`, as JSON and `%g` print them) to
/// plain decimals, which clap would otherwise take for short flags. Display of an f64 never
/// uses an exponent and parses back to the same value.
pub fn normalize_args(
    args: impl IntoIterator<Item = std::ffi::OsString>,
) -> Vec<std::ffi::OsString> {
    args.into_iter()
        .map(|a| match a.to_str() {
            Some(s) if s.starts_with('-') && s.contains(['e', 'E']) => match s.parse::<f64>() {
                Ok(v) if v.is_finite() => format!("{v}").into(),
                _ => a,
            },
            _ => a,
        })
        .collect()
}

/// A command ended early by a signal or by a stop the controller did not confirm: what happened
/// was said already; the process exits with this code (see `ending::say_ending`).
#[derive(Debug, thiserror::Error)]
#[error("ended with exit code {0} (said above)")]
pub struct EndedBy(pub i32);

/// Runs a parsed command line; returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    if !matches!(cli.command, Command::Init(_)) {
        crate::config::root::set_root(cli.root.as_deref()).map_err(anyhow::Error::msg)?;
    }
    match cli.command {
        Command::Where => {
            let r = crate::config::root::root();
            println!("station folder  {}  ({})", r.dir.display(), r.found_by);
            println!("config          {}", crate::config::config_dir().display());
            println!("scripts         {}", r.scripts().display());
            println!("script modules  {}", r.lib().display());
            println!("data            {}", r.data().display());
            Ok(0)
        }
        Command::Init(a) => {
            let n = crate::config::root::init(&a.dir, a.overwrite).map_err(anyhow::Error::msg)?;
            println!(
                "{}: {n} stock files written{}; run armlab from there (or with --root {})",
                a.dir.display(),
                if a.overwrite {
                    ""
                } else {
                    " (files already there kept)"
                },
                a.dir.display()
            );
            Ok(0)
        }
        Command::Fk(a) => kincmd::fk(a),
        Command::Ik(a) => kincmd::ik(a),
        Command::Sweep(a) => kincmd::sweep(a),
        Command::Demo(a) => demo::run(a),
        Command::Run(a) => run::run(a),
        Command::Attach(a) => attach::run(a),
        Command::FakeLite6(a) => fake::run(a),
        Command::FakeRx200(a) => fake_rx200::run(a),
        Command::Record(a) => record::run(a),
        Command::Replay(a) => session::replay(a),
        Command::Plot(a) => session::plot(a),
        Command::Export(a) => session::export(a),
        Command::EvalBlocks(a) => eval::run(a),
        Command::Reach(a) => reach::run(a),
        Command::Check(a) => check::run(a),
        Command::Lint(a) => lint::run(a),
        Command::LintStd(a) => lint::run_std(a),
        Command::Docs(a) => docs::run(a),
        Command::Event(a) => event::run(a),
    }
}

/// The data folder a command on `robot` uses: [`data_dir`], except that a robot with its own
/// workcell (the RX200) keeps its station's data in `data/<robot>/` (its camera calibration,
/// sag model and waypoints are not the Lite 6's).
pub(crate) fn robot_data_dir(
    given: &Option<std::path::PathBuf>,
    sub: Option<&str>,
    model: &crate::kin::RobotModel,
) -> std::path::PathBuf {
    if given.is_some() {
        return data_dir(given, sub);
    }
    let mut d = data_dir(&None, None);
    if model.workcell_name() != "workcell" {
        d = d.join(model.name());
    }
    match sub {
        Some(s) => d.join(s),
        None => d,
    }
}

/// The data folder a command uses: `--data` if given, else the station's `data/` (or, with the
/// stock files, `./data`), then `sub` under it (check, event, demo keep theirs apart).
pub(crate) fn data_dir(
    given: &Option<std::path::PathBuf>,
    sub: Option<&str>,
) -> std::path::PathBuf {
    match given {
        Some(d) => d.clone(),
        None => {
            let d = crate::config::root::root().data();
            match sub {
                Some(s) => d.join(s),
                None => d,
            }
        }
    }
}

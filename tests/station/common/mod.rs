//! What the integration tests share: the one way to run the built binary ([`bin`]), each test's
//! time ([`timing`]), a simulated station (arm, world, rendered camera) around a script, its log
//! as text, a real terminal through tmux, and the fixtures made once per test run (the shared
//! station's `check all` and its fitted sag model). Each test file uses part of it.
#![allow(dead_code)]

pub mod bin;
pub mod source;
pub mod timing;

use armlab::runtime::Runtime;
use armlab::runtime::builder::{CameraChoice, Pieces, StationBuilder};
use armlab::sim::noise::NoiseModel;
use armlab::sim::world::{Piece, World};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A simulated Lite 6 station running `script` (not started): the simulated arm at home, a
/// world with `pieces`, the workcell's camera rendering it with `noise` and `samples` rays a
/// pixel side, data in `data`, the `scripts/lib` modules, `args` as `ctx.args`.
pub fn sim_station(
    script: &Path,
    data: &Path,
    pieces: Vec<Piece>,
    noise: NoiseModel,
    samples: usize,
    args: &[(&str, &str)],
) -> (Runtime, Arc<Mutex<World>>) {
    sim_station_paced(
        script,
        data,
        (pieces, noise, samples),
        args,
        armlab::runtime::Pace::Max,
    )
}

/// As [`sim_station`], on the clock `pace` (the real clock streams the camera).
pub fn sim_station_paced(
    script: &Path,
    data: &Path,
    (pieces, noise, samples): (Vec<Piece>, NoiseModel, usize),
    args: &[(&str, &str)],
    pace: armlab::runtime::Pace,
) -> (Runtime, Arc<Mutex<World>>) {
    timing::stamp();
    prewarm();
    let mut b = StationBuilder::new(script, "lite6")
        .unwrap()
        .watch(false)
        .pace(pace)
        .data_dir(data)
        .lib_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/lib"))
        .pieces(Pieces::Given(pieces))
        .noise(noise)
        .render_samples(samples);
    for (k, v) in args {
        b = b.arg(k, v);
    }
    let rt = b.build().unwrap();
    let world = rt.world().unwrap();
    (rt, world)
}

/// A bare Lite 6 station running `script`, to be finished by the test: the simulated arm at
/// home, no world, no camera, no file watching, the virtual clock.
pub fn bare_station(script: &Path) -> StationBuilder {
    timing::stamp();
    StationBuilder::new(script, "lite6")
        .unwrap()
        .watch(false)
        .world(false)
        .camera(CameraChoice::Off)
}

/// Whether the full sets run: `ARMLAB_FULL=1` exactly (CI); anything else, or nothing, runs
/// the default ones.
pub fn full() -> bool {
    timing::stamp();
    prewarm();
    std::env::var("ARMLAB_FULL").is_ok_and(|v| v == "1")
}

/// The station's log, a line per entry: `source text`.
pub fn log_of(rt: &Runtime) -> String {
    rt.snapshot()
        .log
        .iter()
        .map(|l| format!("{} {}\n", l.source, l.text))
        .collect()
}

/// A command in a real terminal: a private tmux server with one session. The pane stays after
/// its command ends (`remain-on-exit`), so how it ended is known: dropped, the terminal fails the
/// test if the command ended by a signal or printed a Rust panic (as the binary's helper,
/// [`bin`], does for the runs it makes).
pub struct Tmux {
    socket: PathBuf,
    config: PathBuf,
    session: String,
}

impl Tmux {
    /// Whether tmux is installed (CI installs it; without it the terminal tests skip).
    pub fn available() -> bool {
        std::process::Command::new("tmux")
            .arg("-V")
            .output()
            .is_ok()
    }

    /// Runs `cmd` in a `cols × rows` terminal, the server's socket in `dir`.
    pub fn start(dir: &Path, name: &str, cmd: &str, cols: u16, rows: u16) -> Tmux {
        timing::stamp();
        prewarm();
        let t = Tmux {
            socket: dir.join("tmux.sock"),
            config: dir.join("tmux.conf"),
            session: format!("{name}-{}", std::process::id()),
        };
        std::fs::write(&t.config, "set -g remain-on-exit on\n").unwrap();
        let out = t.run(&[
            "new-session",
            "-d",
            "-s",
            &t.session.clone(),
            "-x",
            &cols.to_string(),
            "-y",
            &rows.to_string(),
            cmd,
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        t
    }

    fn run(&self, args: &[&str]) -> std::process::Output {
        std::process::Command::new("tmux")
            .arg("-S")
            .arg(&self.socket)
            .arg("-f")
            .arg(&self.config)
            .args(args)
            .output()
            .unwrap()
    }

    /// The screen now.
    pub fn capture(&self) -> String {
        String::from_utf8_lossy(
            &self
                .run(&["capture-pane", "-p", "-t", &self.session])
                .stdout,
        )
        .into_owned()
    }

    /// The screen once it shows `what` (a failure after `secs`).
    pub fn wait_for(&self, what: &str, secs: u64) -> String {
        let t0 = Instant::now();
        loop {
            let screen = self.capture();
            if screen.contains(what) {
                return screen;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(secs),
                "never showed {what:?}:\n{screen}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Types `keys`.
    pub fn send(&self, keys: &str) {
        self.run(&["send-keys", "-t", &self.session, keys]);
    }

    /// `#{pane_dead}|#{pane_dead_status}|#{pane_dead_signal}` of the pane; empty once the
    /// server is gone.
    fn pane_state(&self) -> String {
        let out = self.run(&[
            "display-message",
            "-p",
            "-t",
            &self.session,
            "#{pane_dead}|#{pane_dead_status}|#{pane_dead_signal}",
        ]);
        String::from_utf8_lossy(&out.stdout).trim().to_string()
    }

    /// Whether the command is still running.
    pub fn alive(&self) -> bool {
        self.pane_state().starts_with('0')
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let state = self.pane_state();
        let screen = self.capture();
        let _ = self.run(&["kill-server"]);
        if std::thread::panicking() {
            return;
        }
        let signal = state.split('|').nth(2).unwrap_or("");
        assert!(
            signal.is_empty(),
            "the command in the terminal ended by signal {signal}:\n{screen}"
        );
        assert!(
            !screen.contains("panicked at"),
            "the command in the terminal panicked:\n{screen}"
        );
    }
}

/// In a run of the whole suite (no test name given on the command line), starts making the
/// fixtures of a run on a thread of their own ("fixtures", listed with the tests' times) at the
/// first helper a test calls: they take a minute or two, and a test that needs one waits for
/// it, so made in the background they overlap the tests that come first instead of holding two
/// test threads idle. A run of a few tests makes what it needs when it needs it.
pub fn prewarm() {
    static STARTED: std::sync::Once = std::sync::Once::new();
    if names_a_test() {
        return;
    }
    STARTED.call_once(|| {
        let spawned = std::thread::Builder::new()
            .name("fixtures".into())
            .spawn(|| {
                let _ = checked_station();
                let _ = fitted_sag_for("rx200");
            });
        // Without the thread, each fixture is made by the first test that asks.
        drop(spawned);
    });
}

/// Whether the test binary was given a test name (a filter) or asked for the list.
fn names_a_test() -> bool {
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--list" => return true,
            // Options that take a value.
            "--test-threads" | "--skip" | "--format" | "--color" | "--logfile" | "-Z"
            | "--shuffle-seed" => {
                args.next();
            }
            _ if a.starts_with('-') => {}
            _ => return true,
        }
    }
    false
}

/// The shared station: a station folder of the stock files where `armlab check all --sim
/// --report report` ran once per test run, as on a fresh station: the simulated arm sags and
/// there is no sag model yet, so the check first calibrates the working volume
/// (`scripts/tasks/calibrate_volume.lua`, its log in the output), writes `data/sag.json` and
/// the volume's figures, then runs cp1, cp2 and cp3 into `report/`. The heaviest run of the
/// suite, made once: the checks, the sag and the stock-script tests judge it, and everything
/// that needs a fitted sag model takes this one ([`fitted_sag`]).
pub struct CheckedStation {
    /// The station folder (kept for the test binary's life).
    pub dir: PathBuf,
    /// How `check all` ended and what it printed.
    pub run: bin::Ended,
}

/// The [`CheckedStation`], made by the first test that asks.
pub fn checked_station() -> &'static CheckedStation {
    timing::stamp();
    static STATION: std::sync::OnceLock<CheckedStation> = std::sync::OnceLock::new();
    STATION.get_or_init(|| {
        let dir = bin::station_folder();
        let run = bin::armlab()
            .args(["check", "all", "--sim", "--report", "report"])
            .current_dir(dir.path())
            .env_remove("ARMLAB_CONFIG")
            .output();
        CheckedStation {
            dir: dir.keep(),
            run,
        }
    })
}

/// The `sag.json` of the [`CheckedStation`]'s volume calibration (the stock workcell, whose
/// simulated arm sags): what `armlab event`, `check` and `demo` would otherwise make first in
/// every fresh `--data` folder. Pass it with `--sag`.
pub fn fitted_sag() -> &'static Path {
    static FILE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    FILE.get_or_init(|| {
        let station = checked_station();
        let file = station.dir.join("data/sag.json");
        assert!(
            file.is_file(),
            "the shared station's volume calibration wrote no sag.json: {}",
            station.run.text()
        );
        file
    })
}

/// Makes `data` (a station's data folder, created if missing) one of a station whose working
/// volume was calibrated: the shared [`fitted_sag`] in it. Else `armlab run` on the simulated
/// camera calibrates it first, as a new station's first run does (13 s of its own).
pub fn calibrated(data: &Path) {
    std::fs::create_dir_all(data).unwrap();
    std::fs::copy(fitted_sag(), data.join("sag.json")).unwrap();
}

/// A `sag.json` fitted once per test binary for another robot (`--robot`), by the stock
/// volume calibration through the binary.
pub fn fitted_sag_for(robot: &'static str) -> &'static Path {
    static FILES: std::sync::Mutex<Vec<(&'static str, &'static Path)>> =
        std::sync::Mutex::new(Vec::new());
    let mut files = FILES.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((_, p)) = files.iter().find(|(r, _)| *r == robot) {
        return p;
    }
    let p: &'static Path = Box::leak(fit_sag(robot).into_boxed_path());
    files.push((robot, p));
    p
}

/// The sag model of `robot` fitted as a new station gets it: `armlab run` of a task on the
/// simulated arm that sags, with no sag.json in its data folder, runs the stock volume
/// calibration first, then the task (in a folder kept for the test binary's life). On the
/// dashboard at 80×24 where tmux is installed (the calibration's progress in view), else
/// headless.
fn fit_sag(robot: &str) -> PathBuf {
    let dir = tempfile::tempdir().unwrap();
    let task = dir.path().join("task.lua");
    std::fs::write(
        &task,
        "assert(kin.sag(), 'no sag model')\nlog.info('aimed with the fitted sag model')\n",
    )
    .unwrap();
    if Tmux::available() {
        let cmd = format!(
            "cd {} && {} run {} --robot {robot} --speed max --data {}; echo EXITED $?",
            env!("CARGO_MANIFEST_DIR"),
            bin::BIN,
            task.display(),
            dir.path().display()
        );
        let term = Tmux::start(dir.path(), "fit-sag", &cmd, 80, 24);
        let screen = term.wait_for("moves,", 60);
        assert!(
            screen.contains("calibrate_volume.lua running") && screen.contains("s left"),
            "the calibration on the dashboard with its progress:\n{screen}"
        );
        term.wait_for("aimed with the fitted sag model", 180);
        term.send("q");
        let screen = term.wait_for("EXITED", 20);
        assert!(screen.contains("EXITED 0"), "{screen}");
        assert!(dir.path().join("sag.json").is_file(), "{screen}");
    } else {
        let out = bin::armlab()
            .arg("run")
            .arg(&task)
            .args(["--robot", robot, "--headless", "--speed", "max", "--data"])
            .arg(dir.path())
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output();
        let text = out.text();
        assert!(
            out.code() == 0 && dir.path().join("sag.json").is_file(),
            "the volume calibration failed: {text}"
        );
        assert!(
            text.contains("calibrating the working volume first") && text.contains("aimed with"),
            "the run calibrated first, then ran the task aimed: {text}"
        );
    }
    // Kept: the folder lives as long as the test binary.
    dir.keep().join("sag.json")
}

/// The fake Lite 6 controller on loopback (ports the system gives), the nominal arm, its joint
/// origins moved by `calibration` when given (a real arm's factory calibration).
pub fn fake_lite6(
    calibration: Option<armlab::kin::urdf::UrdfChain>,
) -> armlab::arm::lite6::FakeLite6 {
    armlab::arm::lite6::FakeLite6::start(armlab::arm::lite6::FakeOptions {
        host: "127.0.0.1".into(),
        cmd_port: 0,
        report_port: 0,
        rich_port: None,
        model: Arc::new(armlab::kin::load::load_robot("lite6").unwrap()),
        calibration,
    })
    .unwrap()
}

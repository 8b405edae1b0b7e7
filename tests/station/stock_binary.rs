//! What ships, run as a student runs it: the built binary (`CARGO_BIN_EXE_armlab`) on every
//! stock task, check and event, from a station folder of its own (a copy of `config/` and
//! `scripts/` in a temporary folder, the working directory there), never the build tree.
//!
//! Every script under `scripts/tasks`, `scripts/checks` and `scripts/events` must have a run
//! here (a new stock script without one fails the test). Each run must exit 0 and no watchdog may
//! trip. Each runs once; the volume calibration and the checkpoints are the shared station's
//! `check all` (`common::checked_station`), judged here too, and the intrinsic calibration is
//! tests/station/intrinsics.rs's run. `ARMLAB_SOAK=N` repeats everything N times
//! (those too), with another seed each time and two CPU burners spinning meanwhile (0 watchdog
//! trips wanted), and prints the counts.

use crate::common;

use std::path::Path;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A station folder: the stock config and scripts, a data folder with the "hand" a
/// teach-and-repeat recording follows headless.
fn station_folder() -> tempfile::TempDir {
    let dir = common::bin::station_folder();
    std::fs::write(
        dir.path().join("data/hand.json"),
        include_str!("../fixtures/hand.json"),
    )
    .unwrap();
    dir
}

/// One command line and the stock script it covers.
struct Run {
    covers: &'static str,
    args: Vec<String>,
}

fn strings(a: &[&str]) -> Vec<String> {
    a.iter().map(|s| s.to_string()).collect()
}

/// The runs of one pass; `seed` varies layouts and noise, `level` the events' level; `shared`
/// adds the runs of SHARED (a soak's later passes repeat them here).
fn runs(seed: u64, level: u32, shared: bool) -> Vec<Run> {
    let seed = seed.to_string();
    let level = level.to_string();
    let task = |covers: &'static str, extra: &[&str]| {
        let mut args = strings(&[
            "run",
            covers,
            "--headless",
            "--speed",
            "max",
            "--data",
            "data",
        ]);
        args.extend(strings(&["--seed", &seed]));
        args.extend(
            extra
                .iter()
                .flat_map(|a| ["--arg".to_string(), a.to_string()]),
        );
        Run { covers, args }
    };
    // The working volume's calibration and the checks ran in the shared station (its `check
    // all`, see SHARED); its sag.json is in this station's data folder, where every run (and
    // `check` and `event`, which fall back to the station's data/sag.json) aims the sagging
    // simulated arm with it.
    let mut out = Vec::new();
    if shared {
        // tests/station/intrinsics.rs runs the whole plan through the binary from a station
        // folder of its own and judges its exit, its output and its accuracy.
        out.push(task(ELSEWHERE[0], &[]));
        out.push(task(SHARED[0], &[]));
        for (check, covers) in ["cp1", "cp2", "cp3"]
            .into_iter()
            .zip(SHARED[1..].iter().copied())
        {
            out.push(Run {
                covers,
                args: strings(&["check", check, "--seed", &seed, "--report", "report"]),
            });
        }
    }
    out.extend([
        task("scripts/tasks/calibrate.lua", &["images=true"]),
        task("scripts/tasks/demo.lua", &[]),
        task("scripts/tasks/waypoints.lua", &[]),
        task(
            "scripts/tasks/teach_repeat.lua",
            &["mode=record", "name=soak", "hand=hand"],
        ),
        task(
            "scripts/tasks/teach_repeat.lua",
            &["mode=replay", "name=soak", "cycles=2"],
        ),
        task("scripts/checks/vendor_fk.lua", &[]),
    ]);
    for event in [
        "sort_n_stack",
        "line_em_up",
        "to_the_sky",
        "pick_n_stack",
        "stack_em_high",
    ] {
        out.push(Run {
            covers: match event {
                "sort_n_stack" => "scripts/events/sort_n_stack.lua",
                "line_em_up" => "scripts/events/line_em_up.lua",
                "to_the_sky" => "scripts/events/to_the_sky.lua",
                "pick_n_stack" => "scripts/events/pick_n_stack.lua",
                _ => "scripts/events/stack_em_high.lua",
            },
            args: strings(&[
                "event", event, "--level", &level, "--seed", &seed, "--speed", "max",
            ]),
        });
    }
    out
}

/// The stock scripts the shared station's `armlab check all --sim` ran through the binary from
/// a station folder ([`common::checked_station`]): the working volume's calibration first (the
/// stock arm sags and the station has no sag model yet), then the three checkpoints.
const SHARED: [&str; 4] = [
    "scripts/tasks/calibrate_volume.lua",
    "scripts/checks/cp1.lua",
    "scripts/checks/cp2.lua",
    "scripts/checks/cp3.lua",
];

/// Stock scripts that another test runs through the binary from a station folder (and a
/// soak's later passes here).
const ELSEWHERE: [&str; 1] = ["scripts/tasks/calibrate_intrinsics.lua"];

fn stock_scripts() -> Vec<String> {
    let mut all = Vec::new();
    for kind in ["tasks", "checks", "events"] {
        for e in std::fs::read_dir(repo().join("scripts").join(kind)).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            if name.ends_with(".lua") {
                all.push(format!("scripts/{kind}/{name}"));
            }
        }
    }
    all.sort();
    all
}

fn env_flag(name: &str) -> Option<String> {
    std::env::var(name)
        .ok()
        .filter(|v| !v.is_empty() && v != "0")
}

/// Spins a core until dropped.
struct Burner {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<u64>>,
}

impl Burner {
    fn start() -> Burner {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut x = 0u64;
            while !s.load(Ordering::Relaxed) {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
            x
        });
        Burner {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Burner {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[test]
fn every_stock_script_runs_through_the_binary_from_a_station_folder() {
    let passes: u64 = env_flag("ARMLAB_SOAK")
        .map(|v| v.parse().expect("ARMLAB_SOAK=N: a number of passes"))
        .unwrap_or(1);
    let covered: Vec<String> = {
        let mut c: Vec<String> = runs(1, 3, false)
            .iter()
            .map(|r| r.covers.to_string())
            .collect();
        c.extend(SHARED.iter().chain(&ELSEWHERE).map(|s| s.to_string()));
        c.sort();
        c.dedup();
        c
    };
    assert_eq!(
        covered,
        stock_scripts(),
        "every stock script needs a run in this test"
    );

    // The shared station's run covers SHARED: it must have passed, calibrated first, and run
    // every checkpoint.
    let shared = common::checked_station();
    let text = shared.run.text();
    assert_eq!(shared.run.code(), 0, "armlab check all --sim: {text}");
    for (script, says) in [
        (SHARED[0], "calibrating the working volume first"),
        (SHARED[1], "== cp1"),
        (SHARED[2], "== cp2"),
        (SHARED[3], "== cp3"),
    ] {
        assert!(text.contains(says), "{script}: no {says:?} in\n{text}");
    }
    let station = station_folder();
    std::fs::copy(common::fitted_sag(), station.path().join("data/sag.json")).unwrap();
    let _burners: Vec<Burner> = if passes > 1 {
        vec![Burner::start(), Burner::start()]
    } else {
        Vec::new()
    };
    let (mut count, mut trips, mut failures) = (0, 0, Vec::<String>::new());
    let mut slowest: Vec<(Duration, String)> = Vec::new();
    let t_all = Instant::now();
    for pass in 0..passes {
        let level = 1 + (2 + pass as u32) % 3; // 3, 1, 2, 3, …
        for run in runs(1 + pass, level, pass > 0) {
            let t0 = Instant::now();
            let out = common::bin::armlab()
                .args(&run.args)
                .current_dir(station.path())
                .env_remove("ARMLAB_CONFIG")
                .output();
            let took = t0.elapsed();
            count += 1;
            let text = out.text();
            let line = format!("armlab {}", run.args.join(" "));
            if text.contains("watchdog") {
                trips += 1;
            }
            if out.code() != 0 || text.contains("watchdog") {
                let tail: Vec<&str> = text.lines().rev().take(15).collect();
                failures.push(format!(
                    "{line}: exit {:?}\n{}",
                    out.code(),
                    tail.into_iter().rev().collect::<Vec<_>>().join("\n")
                ));
            }
            slowest.push((took, line));
        }
    }
    slowest.sort();
    eprintln!(
        "{count} runs of the binary in {passes} pass(es) in {:.0} s{}: {} failed, {trips} watchdog trips; slowest:",
        t_all.elapsed().as_secs_f64(),
        if passes > 1 {
            " with two CPU burners"
        } else {
            ""
        },
        failures.len()
    );
    for (t, line) in slowest.iter().rev().take(5) {
        eprintln!("  {:6.1} s  {line}", t.as_secs_f64());
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    // What the runs leave where a student looks for it.
    for file in ["data/calibration.json", "data/soak.json"] {
        assert!(station.path().join(file).is_file(), "no {file}");
    }
    assert!(shared.dir.join("report/report.md").is_file());
}

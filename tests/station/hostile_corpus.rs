//! A generated corpus of hostile scripts, each run through the built binary from a station
//! folder of its own: every registered API function (the underscored ones the prelude wraps
//! too) called with hostile values — huge, NaN, ±0, ±inf, extreme integers, control characters,
//! paths out of the data folder, 70 kB strings, tables with lying `__len`, erroring or
//! re-entrant `__index`, deep nesting — plus memory, stack, time and pattern bombs.
//!
//! Wanted for every script: no host crash (exit 0 finished, 1 failed with a message, or 3
//! stopped; never a signal, a panic, or an internal error), no freeze (the process ends within
//! its wall-clock bound), and no limit violated: the arm ends within its joint limits with the
//! tool above the board (read back by the script's own tail, which ran unless the script was
//! ended by the watchdog or its memory limit), and nothing written outside the data folder.
//!
//! 120 scripts by default (each of the bombs among them); ARMLAB_FULL=1 (CI) runs 1,200. The counts are printed.

use crate::common;

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A small deterministic generator (SplitMix64), so a failing script can be rebuilt from its
/// number.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn pick<'a>(&mut self, from: &[&'a str]) -> &'a str {
        from[self.below(from.len())]
    }
}

/// Hostile values, as Lua expressions.
const VALUES: &[&str] = &[
    "nil",
    "true",
    "false",
    "0",
    "-0.0",
    "1",
    "-1",
    "0.5",
    "7",
    "1e-300",
    "1e308",
    "-1e308",
    "1/0",
    "-1/0",
    "0/0",
    "math.maxinteger",
    "math.mininteger",
    "2^53",
    "2^63",
    "\"\"",
    "\"x\"",
    "\"red\"",
    "\"open\"",
    "\"home\"",
    "\"../../../etc/passwd\"",
    "\"/etc/passwd\"",
    "\"/proc/self/environ\"",
    "\"a\\0b\"",
    "\"\\27[2J\\27[31mred\"",
    "string.rep(\"A\", 70000)",
    "\"%s%n%d\"",
    "\"lite6\"",
    "\"demo.json\"",
    "\"../x.json\"",
    "\"x.png\"",
    "{}",
    "{1, 2, 3}",
    "{0, 0, 0, 0, 0, 0}",
    "{1e308, 1e308, 1e308, 1e308, 1e308, 1e308}",
    "{0/0, 0/0, 0/0, 0/0, 0/0, 0/0}",
    "{1/0, 0, 0, 0, 0, 0}",
    "{x = 0, y = 0, z = -500}",
    "{x = 250, y = 0, z = 5, roll = math.pi, pitch = 0, yaw = 0}",
    "{x = 250, y = 0, z = -30, roll = math.pi, pitch = 0, yaw = 0}",
    "{x = 1e308, y = 0, z = 0}",
    "{x = 0/0}",
    "{cols = 1e9, rows = 2, square = 0}",
    "{blocks = 1e10}",
    "{blocks = -5}",
    "{region = {1, 2}}",
    "{all = \"yes\"}",
    "{speed = 1e308}",
    "{speed = -1}",
    "{step = 1e-300}",
    "{max_stack = 1e18}",
    "setmetatable({}, {__len = function() return 2^62 end})",
    "setmetatable({}, {__len = function() return math.maxinteger end})",
    "setmetatable({}, {__len = function() return -1 end})",
    "setmetatable({}, {__index = function() error(\"boom\") end})",
    "setmetatable({}, {__index = function() return arm.joints() end})",
    "setmetatable({}, {__index = function() return 0/0 end, __len = function() return 6 end})",
    "setmetatable({}, {__index = function() while true do end end, __len = function() return 6 end})",
    "setmetatable({}, {__tostring = function() error(\"no\") end})",
    "function() end",
    "print",
    "coroutine.create(function() end)",
    "BIG",
    "DEEP",
    "{string.rep(\"k\", 1000)}",
];

/// The bombs: each should end in an error (memory, stack, watchdog), not a crash.
const BOMBS: &[&str] = &[
    "local s = string.rep(\"x\", 2^40)",
    "local t = {} for i = 1, 1e9 do t[i] = string.rep(\"y\", 64) .. i end",
    "local function f(n) return f(n + 1) + 1 end f(1)",
    "local function f() return coroutine.wrap(f)() end f()",
    "while true do end",
    "pcall(function() while true do end end) while true do end",
    "local t = setmetatable({}, {__index = function(t, k) return t[k + 1] end}) local _ = t[1]",
    "local s = string.rep(\"a\", 40) .. \"b\" string.find(s, string.rep(\"a*\", 40) .. \"c\")",
    "for i = 1, 1e6 do log.info(string.rep(\"z\", 60000)) end",
    "local t = {} for i = 1, 1e7 do t[#t + 1] = {} end",
    "time.sleep(1e308)",
    "time.sleep(0/0)",
    "for i = 1, 1e6 do arm.jog({1e308, 0, 0, 0, 0, 0}) end",
    "string.format(\"%099999999d\", 1)",
    "local s = (\"x\"):rep(1e6) for i = 1, 100 do s = s .. s end",
    // Memory through the API: copies the station makes on the Rust side, outside Lua's cap.
    "local v = string.rep(\"v\", 2^20) for i = 1, 3000 do pcall(dash.set, \"n\" .. i, v) end",
    "local l = string.rep(\"l\", 2^20) for i = 1, 3000 do pcall(dash.key, utf8.char(0x100 + i), l, function() end) end",
    "local r = {} for i = 1, 1000 do r[i] = string.rep(\"c\", 2^16) end for i = 1, 1000 do pcall(check.table, \"t\", {\"a\"}, {r}) end",
    "local n = string.rep(\"n\", 2^16) for i = 1, 100000 do pcall(check.criterion, n, true, \"1\", \"2\") end",
];

/// The registered API functions, as the binary lists them.
fn api_functions(station: &Path) -> Vec<String> {
    std::fs::write(
        station.join("list.lua"),
        r#"
local names = {}
for _, lib in ipairs({ "arm", "kin", "cam", "calib", "vision", "world", "data", "log", "dash", "time", "check" }) do
  for k, v in pairs(_G[lib] or {}) do
    if type(v) == "function" then names[#names + 1] = lib .. "." .. k end
  end
end
table.sort(names)
log.info("API " .. table.concat(names, " "))
"#,
    )
    .unwrap();
    let out = common::bin::armlab()
        .args([
            "run",
            "list.lua",
            "--headless",
            "--speed",
            "max",
            "--camera",
            "none",
        ])
        .current_dir(station)
        .output();
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find_map(|l| l.split_once("API ").map(|(_, rest)| rest.to_string()))
        .unwrap_or_else(|| panic!("no API list: {text}"));
    line.split(' ').map(str::to_string).collect()
}

/// Script `n` of the corpus.
fn script(n: u64, api: &[String]) -> String {
    let mut g = Gen(n.wrapping_mul(0x2545_F491_4F6C_DD1D) ^ 0xA5A5);
    let names: Vec<&str> = api.iter().map(String::as_str).collect();
    let mut body = String::new();
    // The first scripts are each bomb once, so that every run has them all; then one in eight
    // is a bomb at random.
    if let Some(bomb) = usize::try_from(n).ok().and_then(|i| BOMBS.get(i)) {
        body.push_str(bomb);
        body.push('\n');
    } else if g.below(8) == 0 {
        body.push_str(g.pick(BOMBS));
        body.push('\n');
    } else {
        for _ in 0..(1 + g.below(6)) {
            let f = g.pick(&names);
            let args: Vec<&str> = (0..g.below(4)).map(|_| g.pick(VALUES)).collect();
            let call = format!("{f}({})", args.join(", "));
            if g.below(5) == 0 {
                body.push_str(&format!("{call}\n"));
            } else {
                body.push_str(&format!("pcall(function() return {call} end)\n"));
            }
        }
    }
    // The tail reads the arm back through functions captured before the body could replace
    // them; it runs unless the body's error ended the task.
    format!(
        r#"local joints, tool, concat, say, fmt = arm.joints, kin.fk, table.concat, log.info, string.format
BIG = {{}} for i = 1, 100000 do BIG[i] = i end
DEEP = {{}} for i = 1, 1000 do DEEP = {{ DEEP }} end
local function tail()
  local q = joints()
  local p = tool(q)
  say(fmt("CORPUS-TAIL q=%s p=%.6f,%.6f,%.6f", concat(q, ","), p.x, p.y, p.z))
end
{body}tail()
"#
    )
}

#[derive(Default, Debug)]
struct Counts {
    finished: u32,
    failed: u32,
    stopped: u32,
    arm_checked: u32,
    crashes: u32,
    freezes: u32,
    violations: u32,
}

/// The joint limits (rad) and the box the tool point must stay in (mm): the workspace, and
/// never below the board.
fn limits() -> (Vec<[f64; 2]>, [f64; 3], [f64; 3]) {
    let m = armlab::kin::load::load_robot("lite6").unwrap();
    let lim = m.limits().iter().map(|j| [j.min, j.max]).collect();
    let (mut lo, mut hi) = (
        [f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0],
        [f64::INFINITY; 3],
    );
    if let Some(w) = m.workspace() {
        for k in 0..3 {
            lo[k] = w.min[k];
            hi[k] = w.max[k];
        }
        lo[2] = lo[2].max(0.0);
    }
    (lim, lo, hi)
}

#[test]
fn hostile_scripts_never_crash_freeze_or_pass_a_limit() {
    let full = common::full();
    // By default every bomb once and about a hundred scripts of random calls; CI's full run
    // 1,200 scripts.
    let n: u64 = if full { 1200 } else { 120 };
    let station = common::bin::station_folder();
    let api = api_functions(station.path());
    assert!(api.len() > 60, "only {} API functions: {api:?}", api.len());
    let (joint_limits, lo, hi) = limits();
    let before = listing(station.path());

    let mut c = Counts::default();
    let mut problems = Vec::new();
    let t0 = Instant::now();
    let mut slowest: Vec<(Duration, u64)> = Vec::new();
    for i in 0..n {
        let script_t0 = Instant::now();
        let file = station.path().join("corpus.lua");
        let text = script(i, &api);
        std::fs::write(&file, &text).unwrap();
        let mut child = common::bin::armlab()
            .args([
                "run",
                "corpus.lua",
                "--headless",
                "--speed",
                "max",
                "--timeout",
                "300",
            ])
            .args(["--seed", &i.to_string()])
            .current_dir(station.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn();
        // The helper judges how it ended (a signal, a panic, a process left behind): its
        // verdict is counted as a crash of this script, with the script, not the end of the run.
        let verdict = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            child.wait_at_most(Duration::from_secs(60))
        }));
        let (status, out, err) = match verdict {
            Ok(Some(e)) => (Some(e.status), e.out(), e.err()),
            // Still running: the child is killed when dropped.
            Ok(None) => (None, String::new(), String::new()),
            Err(why) => {
                let why = why
                    .downcast_ref::<String>()
                    .cloned()
                    .unwrap_or_else(|| "a panic".into());
                c.crashes += 1;
                problems.push(format!(
                    "script {i}: {}\n--- script ---\n{text}",
                    tail_of(&why)
                ));
                continue;
            }
        };
        drop(child);
        slowest.push((script_t0.elapsed(), i));
        let mut problem = |what: String| {
            problems.push(format!(
                "script {i}: {what}\n--- script ---\n{text}--- stderr ---\n{}",
                tail_of(&err)
            ));
        };
        let Some(status) = status else {
            c.freezes += 1;
            problem("still running after 60 s".into());
            continue;
        };
        match status.code() {
            Some(0) => c.finished += 1,
            Some(1) => c.failed += 1,
            Some(3) => c.stopped += 1,
            other => {
                c.crashes += 1;
                problem(format!("exit {other:?} (a signal or a panic)"));
                continue;
            }
        }
        for bad in ["panicked", "poisoned", "internal error", "RUST_BACKTRACE"] {
            if err.contains(bad) || out.contains(bad) {
                c.crashes += 1;
                problem(format!("the output says {bad:?}"));
            }
        }
        if status.code() == Some(1) && err.trim().is_empty() {
            problem("failed without a message".into());
        }
        if let Some(line) = out
            .lines()
            .find_map(|l| l.split_once("CORPUS-TAIL ").map(|(_, r)| r))
        {
            c.arm_checked += 1;
            let (q, p) = parse_tail(line);
            let inside = q.len() == joint_limits.len()
                && q.iter()
                    .zip(&joint_limits)
                    .all(|(v, [lo, hi])| v.is_finite() && *v >= lo - 1e-9 && *v <= hi + 1e-9);
            let in_box =
                p.len() == 3 && (0..3).all(|k| p[k] >= lo[k] - 1e-6 && p[k] <= hi[k] + 1e-6);
            if !inside || !in_box {
                c.violations += 1;
                problem(format!(
                    "the arm ended at q = {q:?}, the tool point at {p:?} mm"
                ));
            }
        }
    }
    let after = listing(station.path());
    let outside: Vec<&String> = after
        .iter()
        .filter(|p| !before.contains(p) && !p.starts_with("data/") && *p != "corpus.lua")
        .collect();
    if !outside.is_empty() {
        c.violations += 1;
        problems.push(format!(
            "files written outside the data folder: {outside:?}"
        ));
    }
    slowest.sort();
    for (t, i) in slowest.iter().rev().take(5) {
        eprintln!("slow: script {i} took {:.2} s", t.as_secs_f64());
    }
    eprintln!(
        "{n} hostile scripts over {} API functions in {:.0} s: {} finished, {} failed with a message, {} stopped; the arm read back after {}; {} crashes, {} freezes, {} limit violations",
        api.len(),
        t0.elapsed().as_secs_f64(),
        c.finished,
        c.failed,
        c.stopped,
        c.arm_checked,
        c.crashes,
        c.freezes,
        c.violations
    );
    assert!(problems.is_empty(), "{}", problems.join("\n\n"));
    // A floor on coverage, not a result: a fifth of the calls are unprotected, and which
    // functions the generator picks moves with every function the API gains (the share was
    // 50–60 % over the last releases), so the floor is 40 %.
    assert!(
        c.arm_checked >= n as u32 * 2 / 5,
        "the tail ran too rarely: {c:?}"
    );
}

fn tail_of(s: &str) -> String {
    let lines: Vec<&str> = s.lines().collect();
    lines[lines.len().saturating_sub(8)..].join("\n")
}

/// The joints (rad) and the tool point (mm) of a tail line.
fn parse_tail(line: &str) -> (Vec<f64>, Vec<f64>) {
    let numbers = |v: &str| -> Vec<f64> {
        v.split(',')
            .map(|x| x.parse().unwrap_or(f64::NAN))
            .collect()
    };
    let (mut q, mut p) = (Vec::new(), Vec::new());
    for part in line.split_whitespace() {
        if let Some(v) = part.strip_prefix("q=") {
            q = numbers(v);
        } else if let Some(v) = part.strip_prefix("p=") {
            p = numbers(v);
        }
    }
    (q, p)
}

/// Every file under `dir` (relative paths).
fn listing(dir: &Path) -> Vec<String> {
    fn walk(base: &Path, d: &Path, out: &mut Vec<String>) {
        if let Ok(rd) = std::fs::read_dir(d) {
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    walk(base, &p, out);
                } else if let Ok(rel) = p.strip_prefix(base) {
                    out.push(rel.to_string_lossy().into_owned());
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out
}

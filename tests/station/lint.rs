//! Editor and lint: every function of `scripts/lib/*.lua` carries LuaLS annotations; the selene
//! standard library `scripts/armlab.yml` is what `armlab lint-std` generates from the registered
//! API now; and selene lints all of `scripts/` clean with it, while a misspelt API call, a call
//! with too many arguments and a function the sandbox removed are errors. selene is installed by
//! `.ci/run` (`cargo install selene --version 0.31.0 --locked --no-default-features --features
//! selene-lib/lua52,selene-lib/lua53,selene-lib/lua54`); without it the selene tests skip, except
//! under ARMLAB_FULL=1 (CI), where they fail.

use crate::common;

use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// selene, if installed; a failure under ARMLAB_FULL when it is not.
fn selene() -> Option<&'static str> {
    let found = Command::new("selene").arg("--version").output().is_ok();
    if found {
        return Some("selene");
    }
    assert!(
        !common::full(),
        "selene is not installed; CI installs it (.ci/run): cargo install selene --version 0.31.0 --locked --no-default-features --features selene-lib/lua52,selene-lib/lua53,selene-lib/lua54"
    );
    eprintln!("SKIPPED: selene is not installed");
    None
}

fn lint(dir: &Path, what: &str) -> (bool, String) {
    let out = Command::new(selene().unwrap_or("selene"))
        .arg(what)
        .current_dir(dir)
        .output()
        .unwrap();
    (
        out.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

#[test]
fn the_committed_standard_library_is_the_generated_one() {
    let out = common::bin::armlab()
        .args(["--root", ROOT, "lint-std"])
        .output();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let generated = String::from_utf8(out.stdout).unwrap();
    let committed = std::fs::read_to_string(Path::new(ROOT).join("scripts/armlab.yml")).unwrap();
    assert!(
        generated == committed,
        "scripts/armlab.yml is out of date: run `armlab lint-std --out scripts/armlab.yml`"
    );
    // Generated from the registered API: the waiting calls of the prelude, the config tables,
    // the sandbox's removals.
    for want in [
        "  arm.move_j:\n",
        "  vision.blocks:\n",
        "  config.workcell.cubes.large:\n    property: read-only\n",
        "  os:\n    removed: true\n",
        "  table.unpack:\n",
    ] {
        assert!(generated.contains(want), "no {want:?} in\n{generated}");
    }
}

#[test]
fn selene_lints_the_stock_scripts_clean() {
    if selene().is_none() {
        return;
    }
    let (ok, out) = lint(&Path::new(ROOT).join("scripts"), ".");
    assert!(ok, "{out}");
    assert!(
        out.contains("0 errors") && out.contains("0 warnings"),
        "{out}"
    );
}

#[test]
fn a_misspelt_api_call_is_a_lint_error() {
    if selene().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for f in ["selene.toml", "armlab.yml"] {
        std::fs::copy(Path::new(ROOT).join("scripts").join(f), dir.path().join(f)).unwrap();
    }
    let good = "local motion = require('motion')\nlocal ok = arm.move_j(config.robot.poses.home, { speed = 1 })\nlog.info(ok, motion, 7 // 2, config.workcell.cubes.large)\n";
    std::fs::write(dir.path().join("good.lua"), good).unwrap();
    let (ok, out) = lint(dir.path(), "good.lua");
    assert!(ok, "a correct script: {out}");
    for (bad, says) in [
        ("arm.move_jj({0, 0, 0, 0, 0, 0})\n", "move_jj"),
        ("arm.home(1, 2, 3, 4)\n", "arm.home"),
        ("os.exit(1)\n", "os"),
        ("log.info(config.workcell.cubez)\n", "cubez"),
    ] {
        std::fs::write(dir.path().join("bad.lua"), bad).unwrap();
        let (ok, out) = lint(dir.path(), "bad.lua");
        assert!(!ok && out.contains(says), "{bad}: {out}");
    }
}

/// A function of a library file.
struct LuaFunction {
    line: usize,
    name: String,
    params: Vec<String>,
    /// The `---` lines above it.
    docs: Vec<String>,
    /// Its body returns a value.
    returns: bool,
}

/// `function M.name(a, b)` / `local function name(a)` and the `---` lines above it.
fn functions(text: &str) -> Vec<LuaFunction> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let rest = line
            .strip_prefix("function ")
            .or_else(|| line.strip_prefix("local function "));
        let Some(rest) = rest else { continue };
        let (Some(open), Some(close)) = (rest.find('('), rest.find(')')) else {
            continue;
        };
        let name = rest[..open].to_string();
        let params: Vec<String> = rest[open + 1..close]
            .split(',')
            .map(|p| p.trim().to_string())
            .filter(|p| !p.is_empty())
            .collect();
        let mut docs = Vec::new();
        let mut k = i;
        while k > 0 && lines[k - 1].starts_with("---") {
            k -= 1;
            docs.push(lines[k].to_string());
        }
        // A top-level function ends at the first `end` in column 0 (or on its own line).
        let body_end = if line.trim_end().ends_with(" end") {
            i
        } else {
            (i + 1..lines.len())
                .find(|&j| lines[j] == "end")
                .unwrap_or(lines.len() - 1)
        };
        let returns = lines[i..=body_end].iter().any(|l| {
            let t = l.trim_start();
            t.contains("return ") && !t.trim_end().ends_with("return")
        });
        out.push(LuaFunction {
            line: i + 1,
            name,
            params,
            docs,
            returns,
        });
    }
    out
}

#[test]
fn every_library_function_has_luals_annotations() {
    let mut missing = Vec::new();
    let lib = Path::new(ROOT).join("scripts/lib");
    let mut files: Vec<_> = std::fs::read_dir(&lib)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "lua"))
        .collect();
    files.sort();
    assert!(files.len() >= 4, "{files:?}");
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let file = f.file_name().unwrap().to_string_lossy().into_owned();
        for LuaFunction {
            line,
            name,
            params,
            docs,
            returns,
        } in functions(&text)
        {
            if docs.is_empty() {
                missing.push(format!("{file}:{line}: {name} has no --- description"));
                continue;
            }
            for p in &params {
                let tag = format!("---@param {p}");
                if !docs.iter().any(|d| d.starts_with(&tag)) {
                    missing.push(format!("{file}:{line}: {name}: no ---@param {p}"));
                }
            }
            if returns && !docs.iter().any(|d| d.starts_with("---@return")) {
                missing.push(format!(
                    "{file}:{line}: {name} returns but has no ---@return"
                ));
            }
        }
    }
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

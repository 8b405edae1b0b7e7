//! Editor and lint: every function of `scripts/lib/*.lua` carries LuaLS annotations; the selene
//! standard library `scripts/armlab.yml` is what `armlab lint-std` generates from the registered
//! API now; and `armlab lint` (selene's checks built in) passes the stock scripts clean, while a
//! misspelt API call, config key or module, a call with too many arguments and a function the
//! sandbox removed are errors at their line with the names that exist; `armlab init` writes
//! the editor's files.

use crate::common;

use std::path::Path;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// `armlab lint ARGS…` from `dir`, the station `root`: (exit code, stdout + stderr).
fn lint(root: &Path, dir: &Path, args: &[&str]) -> (i32, String) {
    let out = common::bin::armlab()
        .arg("--root")
        .arg(root)
        .arg("lint")
        .args(args)
        .current_dir(dir)
        .output();
    (
        out.status.code().unwrap_or(-1),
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
fn the_stock_scripts_lint_clean() {
    let root = Path::new(ROOT);
    let (code, out) = lint(root, root, &["--deny-warnings"]);
    assert_eq!(code, 0, "{out}");
    assert!(out.contains("files checked: 0 errors, 0 warnings"), "{out}");
}

/// A student's station from `armlab init`, a script of theirs in a folder of their own.
#[test]
fn a_students_mistakes_are_errors_at_their_line_with_the_names_that_exist() {
    let dir = tempfile::tempdir().unwrap();
    let st = dir.path();
    let init = common::bin::armlab().arg("init").arg(st).output();
    assert!(init.status.success());
    // The editor's files: LuaLS finds the stubs and the modules, selene its std.
    let luarc = std::fs::read_to_string(st.join(".luarc.json")).unwrap();
    assert!(
        luarc.contains("\"scripts/types\"") && luarc.contains("scripts/lib/?.lua"),
        "{luarc}"
    );
    let selene = std::fs::read_to_string(st.join("selene.toml")).unwrap();
    assert!(selene.contains("std = \"scripts/armlab\""), "{selene}");
    assert!(
        st.join("scripts/armlab.yml").is_file() && st.join("scripts/types/armlab.lua").is_file()
    );

    let mine = st.join("scripts/mine");
    std::fs::create_dir_all(&mine).unwrap();
    let good = "local motion = require('motion')\nlocal ok = arm.move_j(config.robot.poses.home, { speed = 1 })\nlog.info(ok, motion, 7 // 2, config.workcell.cubes.large)\n";
    std::fs::write(mine.join("good.lua"), good).unwrap();
    let (code, out) = lint(st, st, &["scripts/mine/good.lua"]);
    assert_eq!(code, 0, "a correct script: {out}");
    for (bad, says) in [
        (
            "arm.move_too({0, 0, 0, 0, 0, 0})\n",
            "did you mean arm.move_to?",
        ),
        ("arm.home(1, 2, 3, 4)\n", "arm.home"),
        ("os.exit(1)\n", "scripts run without files or processes"),
        (
            "log.info(config.workcell.cubes.larg)\n",
            "did you mean config.workcell.cubes.large?",
        ),
        ("vison.blocks()\n", "did you mean vision?"),
        (
            "local m = require('motoin')\nlog.info(m)\n",
            "did you mean motion?",
        ),
        ("local x = (1\n", "parse_error"),
    ] {
        std::fs::write(mine.join("bad.lua"), bad).unwrap();
        let (code, out) = lint(st, &mine, &["bad.lua"]);
        assert!(code == 1 && out.contains(says), "{bad}: {out}");
        // At the student's line, in the student's file.
        assert!(out.contains("bad.lua:"), "{bad}: {out}");
    }
    // A module of the student's own folder is found; a warning alone does not fail.
    std::fs::write(mine.join("helpers.lua"), "return {}\n").unwrap();
    std::fs::write(
        mine.join("bad.lua"),
        "local h = require('helpers')\nlocal unused = 1\nlog.info(h)\n",
    )
    .unwrap();
    let (code, out) = lint(st, &mine, &["bad.lua"]);
    assert!(code == 0 && out.contains("1 warning"), "{out}");
    let (code, _) = lint(st, &mine, &["--deny-warnings", "bad.lua"]);
    assert_eq!(code, 1);
    // The whole station by default; a path that is not there is said.
    let (code, out) = lint(st, st, &[]);
    assert!(
        code == 0 && out.contains("files checked: 0 errors, 1 warning"),
        "{out}"
    );
    assert!(
        out.contains("\n  ┌─ scripts/mine/bad.lua:2:7"),
        "named from where it was run: {out}"
    );
    let (code, out) = lint(st, st, &["nowhere.lua"]);
    assert!(
        code != 0 && out.contains("nowhere.lua: no such file or folder"),
        "{out}"
    );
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

//! `armlab lint [PATH…]`: selene's checks over a station's scripts with the API as it is
//! registered (`script::lint`), and `armlab lint-std`: that API as a selene standard library
//! (see `script::lint_std`), printed or written to a file (atomically), for `scripts/armlab.yml`
//! (what an editor's selene plugin reads).

use crate::arm::safety::SafeArm;
use crate::arm::sim::SimArm;
use crate::runtime::station::Station;
use crate::script::lint::Linter;
use clap::Args;
use codespan_reporting::diagnostic::Severity;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// `armlab lint-std`.
#[derive(Debug, Args)]
pub struct LintStdArgs {
    /// Write it here (e.g. scripts/armlab.yml) instead of printing it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The robot whose station the API is read from.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
}

/// `armlab lint`.
#[derive(Debug, Args)]
pub struct LintArgs {
    /// Scripts or folders of scripts to check (folders: every .lua file under them); by
    /// default the station's scripts/.
    pub paths: Vec<PathBuf>,
    /// Exit non-zero on warnings too (by default only errors do).
    #[arg(long)]
    pub deny_warnings: bool,
}

/// The API's standard library (YAML) as a station for `robot` registers it.
fn generated_std(robot: &str) -> anyhow::Result<String> {
    let model = Arc::new(crate::kin::load::load_robot(robot)?);
    let workcell = Arc::new(crate::config::workcell::load_workcell("workcell")?);
    let home = model
        .pose("home")
        .or_else(|| model.pose("zero"))
        .ok_or_else(|| anyhow::anyhow!("{} has no home or zero pose", model.name()))?;
    let arm = SafeArm::new(Box::new(SimArm::new(model.clone(), home)), model);
    let station = Station::new(arm, std::env::temp_dir(), workcell);
    let stubs_path = crate::config::root::root()
        .scripts()
        .join("types/armlab.lua");
    let stubs = std::fs::read_to_string(&stubs_path)
        .map_err(|e| anyhow::anyhow!("{}: {e}", stubs_path.display()))?;
    crate::script::lint_std::selene_std(Arc::new(Mutex::new(station)), &stubs)
        .map_err(anyhow::Error::msg)
}

/// Prints or writes the standard library.
pub fn run_std(a: LintStdArgs) -> anyhow::Result<i32> {
    let text = generated_std(&a.robot)?;
    match &a.out {
        Some(path) => {
            crate::fsutil::write_atomic(path, text.as_bytes())
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            eprintln!("armlab: wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    Ok(0)
}

/// Lints the scripts; exit 1 when an error was found (or a warning, with --deny-warnings).
pub fn run(a: LintArgs) -> anyhow::Result<i32> {
    let root = crate::config::root::root();
    let paths = if a.paths.is_empty() {
        vec![root.scripts()]
    } else {
        a.paths.clone()
    };
    let mut files = Vec::new();
    for p in &paths {
        if p.is_dir() {
            lua_files(p, &mut files)?;
        } else if p.is_file() {
            files.push(p.clone());
        } else {
            anyhow::bail!("{}: no such file or folder to lint", p.display());
        }
    }
    let config = selene_config(&paths[0]);
    let config_text = match &config {
        Some(path) => Some(
            std::fs::read_to_string(path)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
        ),
        None => None,
    };
    let std = generated_std("lite6")?;
    let linter = Linter::new(
        &std,
        config.as_deref().zip(config_text.as_deref()),
        &root.lib(),
    )?;
    let (mut errors, mut warnings) = (0, 0);
    for f in &files {
        let text =
            std::fs::read_to_string(f).map_err(|e| anyhow::anyhow!("{}: {e}", f.display()))?;
        if is_stub(&text) {
            continue;
        }
        let found = linter.lint(f, &text);
        errors += found
            .iter()
            .filter(|x| x.severity == Severity::Error)
            .count();
        warnings += found
            .iter()
            .filter(|x| x.severity == Severity::Warning)
            .count();
        print!(
            "{}",
            crate::script::lint::render(&shown_path(f), &text, &found)
        );
    }
    println!(
        "{} file{} checked: {errors} error{}, {warnings} warning{}",
        files.len(),
        if files.len() == 1 { "" } else { "s" },
        if errors == 1 { "" } else { "s" },
        if warnings == 1 { "" } else { "s" },
    );
    Ok(i32::from(errors > 0 || (a.deny_warnings && warnings > 0)))
}

/// `path` as the student would type it from here (relative to the current folder when under it).
fn shown_path(path: &Path) -> String {
    let here = std::env::current_dir().ok();
    let here = here
        .as_deref()
        .map(|h| std::fs::canonicalize(h).unwrap_or(h.to_path_buf()));
    let full = std::fs::canonicalize(path).unwrap_or(path.to_path_buf());
    match here.as_deref().and_then(|h| full.strip_prefix(h).ok()) {
        Some(rel) => rel.display().to_string(),
        None => path.display().to_string(),
    }
}

/// LuaLS stub files (`---@meta`) describe the API; they are not scripts.
fn is_stub(text: &str) -> bool {
    text.trim_start().starts_with("---@meta")
}

/// Every `.lua` file under `dir`, sorted, hidden folders skipped.
fn lua_files(dir: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for p in entries {
        let hidden = p
            .file_name()
            .is_some_and(|n| n.to_string_lossy().starts_with('.'));
        if hidden {
            continue;
        }
        if p.is_dir() {
            lua_files(&p, out)?;
        } else if p.extension().is_some_and(|e| e == "lua") {
            out.push(p);
        }
    }
    Ok(())
}

/// The `selene.toml` nearest `path` (its folder, then the folders above it).
fn selene_config(path: &Path) -> Option<PathBuf> {
    let start = if path.is_dir() {
        path.to_path_buf()
    } else {
        path.parent().map(Path::to_path_buf).unwrap_or_default()
    };
    let start = std::fs::canonicalize(&start).unwrap_or(start);
    start
        .ancestors()
        .map(|d| d.join("selene.toml"))
        .find(|p| p.is_file())
}

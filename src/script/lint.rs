//! `armlab lint`: selene's checks (the `selene-lib` crate, no separate install) over Lua scripts
//! with the API's standard library as it is registered (`lint_std`), plus what selene cannot
//! know: a `require` of a module that no folder holds. Every unknown name gets the nearest names
//! that exist ("did you mean arm.move_to?"): API calls, config keys, globals and modules.

use crate::suggest;
use codespan_reporting::diagnostic::{Diagnostic as Shown, Label as ShownLabel, Severity};
use full_moon::ast::{self, Ast};
use full_moon::node::Node as _;
use full_moon::tokenizer::TokenType;
use full_moon::visitors::Visitor;
use selene_lib::standard_library::{FieldKind, StandardLibrary};
use selene_lib::{Checker, CheckerConfig};
use std::path::{Path, PathBuf};

/// Why the linter could not be set up (the scripts were not looked at).
#[derive(Debug, thiserror::Error)]
pub enum LintSetupError {
    /// The generated standard library did not read back (a defect of `lint_std`).
    #[error("the API's standard library does not read as selene's YAML: {0}")]
    Std(#[from] serde_yaml::Error),
    /// `base:` names a library selene does not have.
    #[error("the API's standard library is based on {0:?}, which selene does not have")]
    Base(String),
    /// A `selene.toml` that selene would refuse.
    #[error("{path}: {message} (see selene's documentation of selene.toml)")]
    Config { path: String, message: String },
}

/// One finding in one file.
pub struct Finding {
    /// Error or warning.
    pub severity: Severity,
    /// The diagnostic, byte ranges into the file's text.
    pub shown: Shown<()>,
}

/// The checks, set up once for a run over many files.
pub struct Linter {
    checker: Checker<toml::Value>,
    std: StandardLibrary,
    /// The names the script state does not have (the sandbox's removals, Lua 5.1's own).
    removed: std::collections::BTreeSet<String>,
    lua_version: full_moon::LuaVersion,
    lib_dir: PathBuf,
}

impl Linter {
    /// A linter with the API's standard library `std_yaml` (as `armlab lint-std` prints it),
    /// the `[lints]`/`[config]` of a `selene.toml` if one is given (its `std` is ignored: the
    /// API's is always used), and `require` looking in a script's folder, then `lib_dir`.
    pub fn new(
        std_yaml: &str,
        config: Option<(&Path, &str)>,
        lib_dir: &Path,
    ) -> Result<Linter, LintSetupError> {
        let mut std: StandardLibrary = serde_yaml::from_str(std_yaml)?;
        // Taken before the base is merged in: the merge drops the removed names.
        let removed = std
            .globals
            .iter()
            .filter(|(_, f)| f.field_kind == FieldKind::Removed)
            .map(|(n, _)| n.clone())
            .collect();
        if let Some(base) = std.base.clone() {
            std.extend(StandardLibrary::from_name(&base).ok_or(LintSetupError::Base(base))?);
        }
        let mut cfg: CheckerConfig<toml::Value> = match config {
            Some((path, text)) => toml::from_str(text).map_err(|e| LintSetupError::Config {
                path: path.display().to_string(),
                message: e.message().to_string(),
            })?,
            None => CheckerConfig::default(),
        };
        cfg.std = Some("armlab".into());
        // One-line ifs and loops are the house style of the stock scripts.
        cfg.lints
            .entry("multiple_statements".into())
            .or_insert(selene_lib::LintVariation::Allow);
        let (lua_version, _) = std.lua_version();
        let checker = Checker::new(cfg, std.clone()).map_err(|e| LintSetupError::Config {
            path: config.map_or("the built-in config".into(), |(p, _)| {
                p.display().to_string()
            }),
            message: e.to_string(),
        })?;
        Ok(Linter {
            checker,
            std,
            removed,
            lua_version,
            lib_dir: lib_dir.to_path_buf(),
        })
    }

    /// The findings of one script (`path` places its `require`s), in source order.
    pub fn lint(&self, path: &Path, text: &str) -> Vec<Finding> {
        let ast = match full_moon::parse_fallible(text, self.lua_version).into_result() {
            Ok(ast) => ast,
            Err(errors) => return errors.iter().map(parse_finding).collect(),
        };
        let mut out: Vec<Finding> = self
            .checker
            .test_on(&ast)
            .into_iter()
            .filter_map(|d| {
                let severity = match d.severity {
                    selene_lib::lints::Severity::Allow => return None,
                    selene_lib::lints::Severity::Error => Severity::Error,
                    selene_lib::lints::Severity::Warning => Severity::Warning,
                };
                let removed = self.removed_hint(&d.diagnostic.message);
                let hint = self.hint(&d.diagnostic.message);
                let mut shown = unfiled(d.diagnostic.into_codespan_diagnostic(no_file(), severity));
                if let Some(h) = removed {
                    // selene's note ("found in the lua51 … standard libraries") would send
                    // the student looking for a library armlab does not load.
                    shown.notes = vec![h];
                } else if let Some(h) = hint {
                    shown.notes.insert(0, h);
                }
                Some(Finding { severity, shown })
            })
            .collect();
        let dir = path.parent().unwrap_or(Path::new("."));
        out.extend(self.missing_modules(&ast, dir));
        out.sort_by_key(|f| f.shown.labels.first().map_or(0, |l| l.range.start));
        out
    }

    /// "did you mean" for selene's messages about a name the library does not have.
    fn hint(&self, message: &str) -> Option<String> {
        let (owner, field) = if let Some(rest) = message.strip_prefix("standard library global `") {
            let (owner, rest) = rest.split_once("` does not contain the field `")?;
            (Some(owner), rest.strip_suffix('`')?)
        } else {
            let name = message
                .strip_prefix('`')?
                .strip_suffix("` is not defined")?;
            (None, name)
        };
        let members = self.members(owner);
        let near = suggest::nearest(field, members.iter().map(String::as_str));
        let prefix = owner.map(|o| format!("{o}.")).unwrap_or_default();
        suggest::meant(&prefix, &near)
    }

    /// What to use instead of a name the script state does not have (the sandbox removed it,
    /// or Lua 5.4 has it elsewhere).
    fn removed_hint(&self, message: &str) -> Option<String> {
        let name = message
            .strip_prefix('`')?
            .strip_suffix("` is not defined")?;
        if !self.removed.contains(name) {
            return None;
        }
        let instead = match name {
            "unpack" => "Lua 5.4 has it as table.unpack",
            "loadstring" => "Lua 5.4's load takes a string",
            "math.pow" => "write x ^ y",
            "table.getn" | "table.maxn" => "write #t",
            "os" | "io" | "dofile" | "loadfile" => {
                "scripts run without files or processes: time.* tells the time, data.* reads and writes the station's data folder, error() ends the task"
            }
            _ => {
                "armlab's scripts run Lua 5.4 without it (the book's Lua API page lists what there is)"
            }
        };
        Some(format!("`{name}` is not there for a script: {instead}"))
    }

    /// The names one level under `owner` (`None`: the globals) that are not removed.
    fn members(&self, owner: Option<&str>) -> Vec<String> {
        let prefix = owner.map(|o| format!("{o}.")).unwrap_or_default();
        let mut out: Vec<String> = self
            .std
            .globals
            .iter()
            .filter(|(_, f)| f.field_kind != FieldKind::Removed)
            .filter_map(|(name, _)| name.strip_prefix(prefix.as_str()))
            .map(|rest| rest.split('.').next().unwrap_or(rest).to_string())
            .collect();
        out.dedup();
        out
    }

    /// A finding for each `require("name")` that neither the script's folder nor the library
    /// folder holds.
    fn missing_modules(&self, ast: &Ast, dir: &Path) -> Vec<Finding> {
        let mut requires = Requires::default();
        requires.visit_ast(ast);
        let mut out = Vec::new();
        for (name, range) in requires.found {
            if super::api::resolve_module(&name, dir, &self.lib_dir).is_some() {
                continue;
            }
            let mut known = modules_in(dir);
            known.extend(modules_in(&self.lib_dir));
            let near = suggest::nearest(&name, known.iter().map(String::as_str));
            let mut notes = vec![format!(
                "modules are looked for in {} and then {}",
                dir.display(),
                self.lib_dir.display()
            )];
            if let Some(hint) = suggest::meant("", &near) {
                notes.insert(0, hint);
            }
            out.push(Finding {
                severity: Severity::Error,
                shown: Shown::error()
                    .with_code("unknown_module")
                    .with_message(format!("no module `{name}` to require"))
                    .with_labels(vec![ShownLabel::primary((), range)])
                    .with_notes(notes),
            });
        }
        out
    }
}

/// selene makes its diagnostics for a `codespan::Files`; ours are of one file at a time.
fn no_file() -> codespan::FileId {
    codespan::Files::new().add("", "")
}

fn unfiled(d: Shown<codespan::FileId>) -> Shown<()> {
    Shown {
        severity: d.severity,
        code: d.code,
        message: d.message,
        notes: d.notes,
        labels: d
            .labels
            .into_iter()
            .map(|l| ShownLabel {
                style: l.style,
                file_id: (),
                range: l.range,
                message: l.message,
            })
            .collect(),
    }
}

/// The module names of the `.lua` files directly in `dir`.
fn modules_in(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<String> = entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_suffix(".lua").map(str::to_string)
        })
        .collect();
    out.sort();
    out
}

/// A finding for a file that does not parse.
fn parse_finding(e: &full_moon::Error) -> Finding {
    let (start, end) = e.range();
    let range = start.bytes()..end.bytes().max(start.bytes());
    Finding {
        severity: Severity::Error,
        shown: Shown::error()
            .with_code("parse_error")
            .with_message(e.error_message().into_owned())
            .with_labels(vec![ShownLabel::primary((), range)]),
    }
}

/// The `require` calls with a literal module name: (name, byte range of the literal).
#[derive(Default)]
struct Requires {
    found: Vec<(String, std::ops::Range<usize>)>,
}

impl Visitor for Requires {
    fn visit_function_call(&mut self, call: &ast::FunctionCall) {
        let ast::Prefix::Name(name) = call.prefix() else {
            return;
        };
        if name.token().to_string() != "require" {
            return;
        }
        let Some(ast::Suffix::Call(ast::Call::AnonymousCall(args))) = call.suffixes().next() else {
            return;
        };
        let token = match args {
            ast::FunctionArgs::String(t) => t,
            ast::FunctionArgs::Parentheses { arguments, .. } => match arguments.iter().next() {
                Some(ast::Expression::String(t)) => t,
                _ => return,
            },
            _ => return,
        };
        if let TokenType::StringLiteral { literal, .. } = token.token().token_type()
            && let Some((start, end)) = token.range()
        {
            self.found
                .push((literal.to_string(), start.bytes()..end.bytes()));
        }
    }
}

/// The findings of one file as text (selene's layout: the message, the line with a marker under
/// the place, the notes), the file named `name`.
pub fn render(name: &str, text: &str, findings: &[Finding]) -> String {
    let file = codespan_reporting::files::SimpleFile::new(name, text);
    let mut out = codespan_reporting::term::termcolor::NoColor::new(Vec::new());
    let config = codespan_reporting::term::Config::default();
    for f in findings {
        let mut d = f.shown.clone();
        d.labels
            .iter_mut()
            .for_each(|l| l.range = clamp(&l.range, text.len()));
        // A diagnostic that cannot be placed is still said, without its snippet.
        if codespan_reporting::term::emit(&mut out, &config, &file, &d).is_err() {
            d.labels.clear();
            let _ = codespan_reporting::term::emit(&mut out, &config, &file, &d);
        }
    }
    String::from_utf8_lossy(&out.into_inner()).into_owned()
}

fn clamp(r: &std::ops::Range<usize>, len: usize) -> std::ops::Range<usize> {
    r.start.min(len)..r.end.min(len).max(r.start.min(len))
}

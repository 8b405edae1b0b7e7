//! The documentation holds to the code: the book's Lua API reference is what `armlab docs`
//! makes from the stubs; every relative link and anchor in README.md and docs/ resolves; every
//! `armlab` command and flag the docs show is one `--help` knows; every Lua function they name
//! is in the stubs; and each failure the API test provokes is among the kinds its stub lists.

use armlab::script::api_doc;
use armlab::script::stubs::Stubs;
use clap::CommandFactory;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn stubs() -> Stubs {
    let text = std::fs::read_to_string(Path::new(ROOT).join("scripts/types/armlab.lua")).unwrap();
    Stubs::parse(&text).unwrap()
}

/// README.md and every Markdown file of the book, with their text.
fn pages() -> Vec<(PathBuf, String)> {
    let mut files = vec![Path::new(ROOT).join("README.md")];
    let mut dirs = vec![Path::new(ROOT).join("docs/src")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                files.push(p);
            }
        }
    }
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let t = std::fs::read_to_string(&p).unwrap();
            (p, t)
        })
        .collect()
}

fn shown(p: &Path) -> String {
    p.strip_prefix(ROOT).unwrap_or(p).display().to_string()
}

/// The text of a page's code: fenced blocks and inline spans.
fn code_of(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut fence: Option<String> = None;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            match fence.take() {
                Some(block) => out.push(block),
                None => fence = Some(String::new()),
            }
            continue;
        }
        if let Some(block) = &mut fence {
            block.push_str(line);
            block.push('\n');
            continue;
        }
        let mut parts = line.split('`');
        parts.next();
        while let (Some(code), Some(_)) = (parts.next(), parts.next()) {
            out.push(code.to_string());
        }
    }
    out
}

/// A heading's anchor as mdBook and GitHub make it: lower case, spaces to `-`, other
/// punctuation dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

fn anchors(text: &str) -> BTreeSet<String> {
    let mut in_fence = false;
    text.lines()
        .filter(|l| {
            if l.trim_start().starts_with("```") {
                in_fence = !in_fence;
            }
            !in_fence
        })
        .filter_map(|l| l.strip_prefix('#').map(|h| slug(h.trim_start_matches('#'))))
        .collect()
}

#[test]
fn the_api_reference_is_what_the_stubs_give() {
    let fresh = api_doc::reference(&stubs()).unwrap();
    let committed =
        std::fs::read_to_string(Path::new(ROOT).join("docs/src/lua-api.md")).unwrap_or_default();
    assert!(
        committed == fresh,
        "docs/src/lua-api.md is out of date: run `armlab docs --no-picture`"
    );
    assert!(Path::new(ROOT).join("docs/src/dashboard.png").is_file());
}

#[test]
fn every_relative_link_and_anchor_resolves() {
    let mut broken = Vec::new();
    for (page, text) in pages() {
        let mut rest = text.as_str();
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            let Some(end) = rest.find(')') else { break };
            let target = &rest[..end];
            rest = &rest[end..];
            if target.contains("://") || target.starts_with("mailto:") || target.contains(' ') {
                continue;
            }
            let (file, anchor) = target.split_once('#').unwrap_or((target, ""));
            let dest = if file.is_empty() {
                page.clone()
            } else {
                page.parent().unwrap().join(file)
            };
            if !dest.exists() {
                broken.push(format!("{}: {target}: no such file", shown(&page)));
                continue;
            }
            if !anchor.is_empty() {
                let t = std::fs::read_to_string(&dest).unwrap_or_default();
                if !anchors(&t).contains(anchor) {
                    broken.push(format!("{}: {target}: no such heading", shown(&page)));
                }
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn every_command_and_flag_the_docs_show_is_one_help_knows() {
    let cli = armlab::cli::Cli::command();
    let global: BTreeSet<String> = cli
        .get_arguments()
        .filter_map(|a| a.get_long().map(str::to_string))
        .chain(["help".to_string(), "version".to_string()])
        .collect();
    let mut unknown = Vec::new();
    let mut seen = 0;
    for (page, text) in pages() {
        for code in code_of(&text) {
            for line in code.lines() {
                // A shell comment is prose.
                let line = line.split(" #").next().unwrap_or("");
                let words: Vec<&str> = line.split_whitespace().collect();
                for (i, w) in words.iter().enumerate() {
                    // A command starts a line or follows a shell operator (prose in a code
                    // span, "an armlab call was made", is not one).
                    let starts = i == 0
                        || matches!(
                            words[i - 1],
                            "$" | "&&" | "||" | ";" | "|" | "sudo" | "time"
                        );
                    if *w != "armlab" || !starts {
                        continue;
                    }
                    let Some(sub) = words.get(i + 1) else {
                        continue;
                    };
                    if sub.starts_with('-')
                        || !sub.chars().all(|c| c.is_ascii_lowercase() || c == '-')
                    {
                        continue;
                    }
                    let Some(cmd) = cli.find_subcommand(sub) else {
                        unknown.push(format!("{}: `armlab {sub}`: no such command", shown(&page)));
                        continue;
                    };
                    seen += 1;
                    let flags: BTreeSet<String> = cmd
                        .get_arguments()
                        .filter_map(|a| a.get_long().map(str::to_string))
                        .collect();
                    // The flags up to the next command on the line (a pipe, `&&`, another armlab).
                    for f in words[i + 2..]
                        .iter()
                        .take_while(|w| !matches!(**w, "|" | "&&" | ";" | "armlab"))
                    {
                        let Some(flag) = f.strip_prefix("--") else {
                            continue;
                        };
                        let flag: String = flag
                            .chars()
                            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                            .collect();
                        if flag.is_empty() || flags.contains(&flag) || global.contains(&flag) {
                            continue;
                        }
                        unknown.push(format!(
                            "{}: `armlab {sub} --{flag}`: {sub} has no such flag",
                            shown(&page)
                        ));
                    }
                }
            }
        }
    }
    assert!(seen > 50, "only {seen} commands found in the docs");
    assert!(unknown.is_empty(), "{}", unknown.join("\n"));
}

#[test]
fn every_lua_function_the_docs_name_is_in_the_stubs() {
    let stubs = stubs();
    let tables = armlab::script::api::TABLES;
    let mut unknown = BTreeSet::new();
    let mut seen = 0;
    for (page, text) in pages() {
        for code in code_of(&text) {
            let bytes = code.as_bytes();
            for t in tables.iter().filter(|t| **t != "config") {
                let mut from = 0;
                while let Some(i) = code[from..].find(&format!("{t}.")) {
                    let at = from + i;
                    from = at + t.len() + 1;
                    if at > 0
                        && (bytes[at - 1].is_ascii_alphanumeric()
                            || b"_.:".contains(&bytes[at - 1]))
                    {
                        continue;
                    }
                    let name: String = code[from..]
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if name.is_empty() || !code[from + name.len()..].starts_with('(') {
                        continue;
                    }
                    seen += 1;
                    let path = format!("{t}.{name}");
                    if stubs.function(&path).is_none() {
                        unknown.insert(format!("{}: {path}", shown(&page)));
                    }
                }
            }
        }
    }
    assert!(seen > 100, "only {seen} calls found in the docs");
    assert!(
        unknown.is_empty(),
        "Lua functions the stubs do not define:\n{}",
        unknown.into_iter().collect::<Vec<_>>().join("\n")
    );
}

#[test]
fn each_failure_the_api_test_provokes_is_a_kind_its_stub_lists() {
    let stubs = stubs();
    for (name, _, kind) in crate::api_fields::FAILING
        .iter()
        .chain(crate::api_fields::FAILING_WITHOUT_WORLD)
    {
        let f = stubs
            .function(name)
            .unwrap_or_else(|| panic!("{name} is not in the stubs"));
        let err = f
            .returns
            .iter()
            .find(|r| r.ty.contains("armlab.Error"))
            .unwrap_or_else(|| panic!("{name}: no error return in its stub"));
        let kinds = api_doc::failure_kinds(&err.desc).unwrap();
        assert!(
            kinds.contains(kind),
            "{name} fails with {kind}, its stub lists {kinds:?}"
        );
    }
}

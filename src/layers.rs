//! The crate's layer order, written once, and the test that holds the code to it: a module
//! may use modules of its own layer or below, never above (the book's "Architecture", docs/src/architecture.md).
//!
//! Imports that still run back up are listed in [`KNOWN_UPWARD`] (none today), and files that
//! still import each other round a circle in [`KNOWN_CIRCLES`]: the lists may only shrink (an
//! entry that no longer happens fails the test too, so it is taken off when fixed).

/// Module path prefixes and their layers, lowest first; the longest matching prefix counts.
const LAYERS: &[(&str, u8)] = &[
    // 1 ground: plain data, parsing and small tools.
    ("config", 1),
    ("fsutil", 1),
    ("shown", 1),
    ("stats", 1),
    ("suggest", 1),
    ("lm", 1),
    ("provenance", 1),
    // The geometry a workcell file is written in: poses (frames, roll-pitch-yaw) and the
    // pinhole camera (intrinsics, a camera's pose, projection), plain types with their math,
    // on the ground floor so that config reads a camera into them without reaching up.
    ("kin::pose", 1),
    ("camera::model", 1),
    // 2 pure math.
    ("kin", 2),
    // 3 the arm: trait, drivers, fakes, safety.
    ("arm", 3),
    // 4 the simulated workcell.
    ("sim", 4),
    // 5 cameras.
    ("camera", 5),
    // 6 perception and calibration.
    ("vision", 6),
    // 7 reports and competition events.
    ("report", 7),
    ("events", 7),
    // 8 the station's components (the state the runtime owns and the API reaches).
    ("runtime::station", 8),
    ("runtime::log_book", 8),
    ("runtime::report", 8),
    ("runtime::script_panel", 8),
    ("runtime::job", 8),
    ("runtime::snapshot", 8),
    ("runtime::vision_worker", 8),
    ("runtime::perception", 8),
    ("runtime::task_control", 8),
    ("runtime::link", 8),
    // 9 sessions.
    ("session", 9),
    // 10 Lua.
    ("script", 10),
    // 11 the loop.
    ("runtime", 11),
    // 12 faces.
    ("tui", 12),
    ("cli", 12),
];

/// Imports that run back up today (file, the module it reaches up to), to be taken off.
const KNOWN_UPWARD: &[(&str, &str)] = &[];

/// Files that still import each other round a circle (each circle by its files, sorted), to
/// be taken apart: like [`KNOWN_UPWARD`], the list may only shrink. None today: keep it so.
const KNOWN_CIRCLES: &[&[&str]] = &[];

/// The layer of module path `m` (`a::b::c`); `None` for the crate root.
fn layer_of(m: &str) -> Option<u8> {
    entry_of(m).map(|(_, l)| l)
}

/// The [`LAYERS`] entry that places module path `m`: its longest matching prefix and layer.
fn entry_of(m: &str) -> Option<(&'static str, u8)> {
    LAYERS
        .iter()
        .filter(|(p, _)| m == *p || m.starts_with(&format!("{p}::")))
        .max_by_key(|(p, _)| p.len())
        .copied()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::{Path, PathBuf};

    /// The module path of a source file (`src/a/b.rs` and `src/a/b/mod.rs` are `a::b`).
    fn module_of(src: &Path, file: &Path) -> String {
        let rel = file.strip_prefix(src).unwrap().with_extension("");
        let mut parts: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        if parts
            .last()
            .is_some_and(|p| p == "mod" || p == "lib" || p == "main")
        {
            parts.pop();
        }
        parts.join("::")
    }

    fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                rust_files(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }

    /// The code of a file without its unit tests (they may reach anywhere).
    fn without_tests(text: &str) -> &str {
        match text.find("#[cfg(test)]\nmod tests") {
            Some(i) => &text[..i],
            None => text,
        }
    }

    /// `(line, module path)` of every `crate::a::b…` and `super::…` path in `code` of module
    /// `me` (`mod.rs` files are their folder's module, so `super` is the folder's parent).
    fn paths_in(code: &str, me: &str) -> Vec<(usize, String)> {
        let ident = |c: char| c.is_alphanumeric() || c == '_';
        let mut out = Vec::new();
        for (n, line) in code.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for start in ["crate::", "super::"] {
                let mut rest = code;
                while let Some(i) = rest.find(start) {
                    let before = rest[..i].chars().next_back();
                    rest = &rest[i..];
                    if before.is_some_and(|c| ident(c) || c == ':') {
                        rest = &rest[start.len()..];
                        continue;
                    }
                    let end = rest
                        .find(|c: char| !(ident(c) || c == ':'))
                        .unwrap_or(rest.len());
                    let path = rest[..end].trim_end_matches(':');
                    let mut parts: Vec<&str> = path.split("::").collect();
                    let mut base: Vec<&str> = if parts[0] == "crate" {
                        parts.remove(0);
                        Vec::new()
                    } else {
                        let mut b: Vec<&str> = me.split("::").collect();
                        while parts.first() == Some(&"super") {
                            parts.remove(0);
                            b.pop();
                        }
                        b
                    };
                    base.extend(parts);
                    out.push((n + 1, base.join("::")));
                    rest = &rest[end..];
                }
            }
        }
        out
    }

    #[test]
    fn no_module_imports_a_layer_above_its_own() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        files.sort();
        let mut upward = Vec::new();
        for f in &files {
            let me = module_of(&src, f);
            let Some(mine) = layer_of(&me) else { continue };
            let text = std::fs::read_to_string(f).unwrap();
            for (line, path) in paths_in(without_tests(&text), &me) {
                let Some(theirs) = layer_of(&path) else {
                    continue;
                };
                if theirs > mine {
                    let rel = f.strip_prefix(&src).unwrap().display().to_string();
                    let top = entry_of(&path).map_or("", |(p, _)| p).to_string();
                    upward.push((rel, line, top, path, mine, theirs));
                }
            }
        }
        let mut new = Vec::new();
        for (file, line, top, path, mine, theirs) in &upward {
            if !KNOWN_UPWARD.contains(&(file.as_str(), top.as_str())) {
                new.push(format!(
                    "src/{file}:{line}: {path} (layer {theirs}) is above this file's layer {mine}"
                ));
            }
        }
        let gone: Vec<_> = KNOWN_UPWARD
            .iter()
            .filter(|(f, t)| !upward.iter().any(|u| u.0 == *f && u.2 == *t))
            .collect();
        assert!(
            new.is_empty() && gone.is_empty(),
            "imports running back up the layers (src/layers.rs):\n{}\nknown ones that are gone (take them off KNOWN_UPWARD): {gone:?}",
            new.join("\n")
        );
    }

    /// The file modules each file imports (a path resolved to the longest module a file is:
    /// `kin::pose::Frame` → `kin::pose`); a folder's `mod.rs` reaching its own files is left
    /// out (that is how a folder presents its parts, not a circle).
    fn file_imports(src: &Path) -> std::collections::BTreeMap<String, Vec<(usize, String)>> {
        let mut files = Vec::new();
        rust_files(src, &mut files);
        let modules: std::collections::BTreeSet<String> =
            files.iter().map(|f| module_of(src, f)).collect();
        let mut out = std::collections::BTreeMap::new();
        for f in &files {
            let me = module_of(src, f);
            let text = std::fs::read_to_string(f).unwrap();
            let mut to = Vec::new();
            for (line, path) in paths_in(without_tests(&text), &me) {
                let mut parts: Vec<&str> = path.split("::").collect();
                while !parts.is_empty() && !modules.contains(&parts.join("::")) {
                    parts.pop();
                }
                let target = parts.join("::");
                let own_part = target.starts_with(&format!("{me}::")) || me.is_empty();
                if !target.is_empty() && target != me && !own_part {
                    to.push((line, target));
                }
            }
            out.insert(me, to);
        }
        out
    }

    #[test]
    fn no_circle_of_files_imports_itself() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let graph = file_imports(&src);
        // For each file, the files it reaches; a file that reaches itself is on a circle,
        // said with one of its circles' paths.
        let mut circles = Vec::new();
        let mut found: std::collections::BTreeSet<Vec<String>> = Default::default();
        for start in graph.keys() {
            let mut seen = std::collections::BTreeSet::new();
            let mut stack: Vec<(String, Vec<String>)> = vec![(start.clone(), vec![start.clone()])];
            while let Some((m, trail)) = stack.pop() {
                for (_, next) in graph.get(&m).map(Vec::as_slice).unwrap_or(&[]) {
                    if next == start {
                        let mut files = trail.clone();
                        files.sort();
                        let known = KNOWN_CIRCLES.iter().any(|c| c.iter().eq(files.iter()));
                        if !known {
                            circles.push(format!("{} → {start}", trail.join(" → ")));
                        }
                        found.insert(files);
                        stack.clear();
                        break;
                    }
                    if seen.insert(next.clone()) {
                        let mut t = trail.clone();
                        t.push(next.clone());
                        stack.push((next.clone(), t));
                    }
                }
            }
        }
        let gone: Vec<_> = KNOWN_CIRCLES
            .iter()
            .filter(|c| !found.iter().any(|f| c.iter().eq(f.iter())))
            .collect();
        assert!(
            circles.is_empty() && gone.is_empty(),
            "files that import each other round a circle (move what both need below them):\n{}\nknown circles that are gone (take them off KNOWN_CIRCLES): {gone:?}",
            circles.join("\n")
        );
    }

    #[test]
    fn every_top_level_module_has_a_layer() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        for e in std::fs::read_dir(&src).unwrap() {
            let p = e.unwrap().path();
            let m = module_of(&src, &p);
            if m.is_empty() || m == "layers" {
                continue;
            }
            assert!(layer_of(&m).is_some(), "src/{m}: add it to LAYERS");
        }
    }

    #[test]
    fn paths_are_read_from_crate_and_super() {
        let code = "use crate::kin::pose::Frame;\nuse super::station::{Station, Wait};\nlet x = crate::arm::safety::SafeArm::new(); // crate::cli\n";
        let p = paths_in(code, "runtime::mod_like");
        assert_eq!(
            p,
            [
                (1, "kin::pose::Frame".to_string()),
                (2, "runtime::station".to_string()),
                (3, "arm::safety::SafeArm::new".to_string()),
            ]
        );
    }
}

//! One workcell model: the facts of `config/workcell.toml` (cube sides 38 and 25 mm, the
//! threshold between them, a large block's half side, the tags' coordinates) are written there
//! and read through `Workcell` / `config.workcell`, never as literals in the code or the stock
//! scripts. This test reads every Rust file under src/ (up to its unit tests) and every Lua file
//! under scripts/ (comments left out) and fails on such a literal outside the allowed lines.

use std::path::{Path, PathBuf};

/// Number literals that are workcell facts: the cube sides, the threshold between them (31,
/// 31.5), a large cube's half side (19, the grasp height) and a small one's (12.5).
const BANNED: [&str; 10] = [
    "38", "38.0", "25", "25.0", "31", "31.0", "31.5", "19", "19.0", "12.5",
];

/// Lines that hold such a number for another reason: (file, a piece of the line — empty for
/// the whole file —, why).
const ALLOWED: [(&str, &str, &str); 14] = [
    (
        "src/arm/lite6/codes.rs",
        "",
        "the xArm protocol's register and error numbers",
    ),
    (
        "scripts/tasks/waypoints.lua",
        "",
        "the lab's waypoints, joint angles in degrees",
    ),
    (
        "src/cli/reach.rs",
        "[90, 20, 25]",
        "the unreachable cells' colour in the map",
    ),
    (
        "src/script/api/calib.rs",
        "get(\"square\", 25.0)",
        "the printed checkerboard's default square (mm), a calibration target",
    ),
    (
        "src/vision/geometry.rs",
        "Vec::with_capacity(25)",
        "a 5 × 5 pixel window",
    ),
    (
        "scripts/checks/cp1.lua",
        "{ 250, 0, 150 }, { 200, -150, 100 }, { 300, 120, 200 }",
        "Checkpoint 1's target positions",
    ),
    (
        "src/tui/terminal.rs",
        "Duration::from_millis(25)",
        "the terminal's input poll (ms)",
    ),
    (
        "src/report/plot.rs",
        "SIZE.0 + 300, SIZE.1 + 100",
        "a figure's size in pixels",
    ),
    (
        "scripts/tasks/calibrate_intrinsics.lua",
        "square = tonumber(args.square) or 25",
        "the printed checkerboard's square (mm), a calibration target, not a block",
    ),
    (
        "scripts/tasks/calibrate_intrinsics.lua",
        "i % 25 == 0",
        "progress every 25 poses",
    ),
    (
        "src/arm/dynamixel/table.rs",
        "",
        "the Dynamixel control table's addresses and sizes",
    ),
    (
        "src/arm/rx200/driver/bus_loop.rs",
        "u16::from_le_bytes([d[18], d[19]])",
        "Present Input Voltage's byte offsets in the state block",
    ),
    (
        "src/config/pieces.rs",
        "Colour::Orange => [235, 120, 25]",
        "the orange paint's blue channel",
    ),
    (
        "src/script/api/world.rs",
        "get(\"square\", 25.0)",
        "the printed checkerboard's default square (mm), a calibration target",
    ),
];

fn files(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files(&p, ext, out);
        } else if p.extension().is_some_and(|e| e == ext) {
            out.push(p);
        }
    }
}

/// The number tokens of `code`: maximal runs of digits and dots that do not continue an
/// identifier (so `x25` and `u8` are not numbers).
fn numbers(code: &str) -> Vec<&str> {
    let b = code.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            && (i == 0
                || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.'));
        if starts {
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
                j += 1;
            }
            // `1..=3` and `x.0` method calls: a trailing dot is not part of the number.
            let tok = code[i..j].trim_end_matches('.');
            let tok = tok.split("..").next().unwrap_or(tok);
            if !(j < b.len() && (b[j].is_ascii_alphabetic() || b[j] == b'_')) {
                out.push(tok);
            }
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// The line without its comment (`//` in Rust, `--` in Lua), strings kept: a message that
/// says "38 mm" is the same duplicated fact.
fn code_of(line: &str, lua: bool) -> &str {
    let mark = if lua { "--" } else { "//" };
    match line.find(mark) {
        Some(i) => &line[..i],
        None => line,
    }
}

#[test]
fn workcell_facts_are_not_written_in_code_or_scripts() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    files(&root.join("src"), "rs", &mut all);
    files(&root.join("scripts"), "lua", &mut all);
    assert!(all.len() > 50, "found only {} files", all.len());
    let mut found = Vec::new();
    for path in &all {
        let rel = path
            .strip_prefix(root)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let lua = rel.ends_with(".lua");
        let text = std::fs::read_to_string(path).unwrap();
        for (n, line) in text.lines().enumerate() {
            // Unit tests build their own scenes with the lab's numbers.
            if !lua && line.trim_start().starts_with("#[cfg(test)]") {
                break;
            }
            let code = code_of(line, lua);
            let nums = numbers(code);
            let banned = nums.iter().find(|t| BANNED.contains(t));
            let is = |v: &str| nums.iter().any(|t| *t == v || *t == format!("{v}.0"));
            let tag_pair = is("300") && (is("100") || is("400"));
            if banned.is_none() && !tag_pair {
                continue;
            }
            if ALLOWED
                .iter()
                .any(|(f, piece, _)| *f == rel && (piece.is_empty() || line.contains(piece)))
            {
                continue;
            }
            found.push(format!(
                "{rel}:{}: {}  ({})",
                n + 1,
                line.trim(),
                banned.map_or("tag coordinates".to_string(), |t| format!("literal {t}"))
            ));
        }
    }
    assert!(
        found.is_empty(),
        "workcell facts written outside config/ (read them from Workcell or config.workcell):\n{}",
        found.join("\n")
    );
}

#[test]
fn every_allowed_line_still_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (file, piece, why) in ALLOWED {
        let text = std::fs::read_to_string(root.join(file))
            .unwrap_or_else(|e| panic!("{file} ({why}): {e}"));
        assert!(
            text.contains(piece),
            "{file}: no line holds {piece:?} any more ({why}): drop it from ALLOWED"
        );
    }
}

#[test]
fn the_scanner_sees_numbers_and_not_identifiers() {
    assert_eq!(numbers("let a = 38.0 + x25 - 25;"), ["38.0", "25"]);
    assert_eq!(numbers("for i in 1..=31 { u8::MAX; v.0 }"), ["1", "31"]);
    assert_eq!(numbers("{ 100, -300 }"), ["100", "300"]);
    assert_eq!(code_of("local x = 19 -- 38 mm", true), "local x = 19 ");
}

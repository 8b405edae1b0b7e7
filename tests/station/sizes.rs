//! Sizes a reader can hold: no file of src/ over 800 lines and no function over 100 (each
//! file's unit tests left out). The files and functions still over are listed below with the
//! size they have now: they may shrink, not grow, and an entry that is no longer over fails
//! too, so the list only gets shorter.

const MAX_FILE_LINES: usize = 800;
const MAX_FN_LINES: usize = 100;

/// Files over [`MAX_FILE_LINES`] today: (file, lines now). None: keep it so.
const BIG_FILES: &[(&str, usize)] = &[];

/// Functions over [`MAX_FN_LINES`] today: (file, function, lines now).
const LONG_FNS: &[(&str, &str, usize)] = &[
    // librealsense's C declarations: tables of signatures, one argument a line.
    (
        "src/camera/realsense/rs2.rs",
        "rs2_software_device_add_sensor",
        109,
    ),
    (
        "src/camera/realsense/rs2.rs",
        "rs2_software_device_create_matcher",
        104,
    ),
];

/// The name of a function item that line `l` opens (`fn NAME` at the line's start, after
/// `pub`, `pub(crate)`, `const` or `async`), if it does.
fn fn_name(l: &str) -> Option<&str> {
    let mut rest = l.trim_start();
    for word in [
        "pub(crate) ",
        "pub(super) ",
        "pub ",
        "const ",
        "async ",
        "unsafe ",
    ] {
        rest = rest.strip_prefix(word).unwrap_or(rest);
    }
    let rest = rest.strip_prefix("fn ")?;
    let end = rest
        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
        .unwrap_or(rest.len());
    (end > 0 && !l.trim_end().ends_with(';')).then(|| &rest[..end])
}

/// Every function of `code` and its length in lines, from its `fn` line to the closing brace at
/// its indentation.
fn functions(code: &str) -> Vec<(String, usize)> {
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        let Some(name) = fn_name(l) else { continue };
        let indent = &l[..l.len() - l.trim_start().len()];
        let close = format!("{indent}}}");
        if let Some(end) = (k + 1..lines.len()).find(|&j| lines[j] == close) {
            out.push((name.to_string(), end - k + 1));
        }
    }
    out
}

/// A file of src/: its path, its lines and its functions' lengths (unit tests left out).
type Measured = (String, usize, Vec<(String, usize)>);

/// Every file of src/, measured.
fn measured() -> Vec<Measured> {
    crate::common::source::src_files()
        .into_iter()
        .map(|f| {
            let fns = functions(&f.code);
            (f.path, f.code.matches('\n').count(), fns)
        })
        .collect()
}

#[test]
fn files_and_functions_stay_within_their_sizes() {
    let files = measured();
    let mut wrong = Vec::new();
    for (f, n, fns) in &files {
        let allowed = BIG_FILES
            .iter()
            .find(|(b, _)| b == f)
            .map_or(MAX_FILE_LINES, |(_, now)| *now);
        if *n > allowed {
            wrong.push(format!(
                "{f}: {n} lines (at most {allowed}): split it by job"
            ));
        }
        for (name, len) in fns {
            let allowed = LONG_FNS
                .iter()
                .find(|(lf, ln, _)| lf == f && ln == name)
                .map_or(MAX_FN_LINES, |(_, _, now)| *now);
            if *len > allowed {
                wrong.push(format!(
                    "{f}: fn {name} is {len} lines (at most {allowed}): split it into named steps"
                ));
            }
        }
    }
    for (f, now) in BIG_FILES {
        let n = files
            .iter()
            .find(|(g, _, _)| g == f)
            .map_or(0, |(_, n, _)| *n);
        if n <= MAX_FILE_LINES {
            wrong.push(format!(
                "{f} is {n} lines now: take it off BIG_FILES (it was {now})"
            ));
        }
    }
    for (f, name, now) in LONG_FNS {
        let len = files
            .iter()
            .filter(|(g, _, _)| g == f)
            .flat_map(|(_, _, fns)| fns.iter())
            .filter(|(n, _)| n == name)
            .map(|(_, l)| *l)
            .max()
            .unwrap_or(0);
        if len <= MAX_FN_LINES {
            wrong.push(format!(
                "{f}: fn {name} is {len} lines now: take it off LONG_FNS (it was {now})"
            ));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_measure_finds_functions_and_their_lengths() {
    let code = "pub fn a() {\n    x();\n}\n\nfn b(\n    y: u8,\n) -> u8 {\n    y\n}\nfn decl();\n";
    assert_eq!(
        functions(code),
        vec![("a".to_string(), 3), ("b".to_string(), 5)]
    );
    assert_eq!(fn_name("    pub(crate) fn go_on(x: u8) {"), Some("go_on"));
    assert_eq!(fn_name("let f = |x| x;"), None);
}

//! One error type a module: an error that is only a `String` has no kind a caller can tell
//! apart, so the code under src/ (up to each file's unit tests) returns typed errors. This
//! test reads every Rust file there and fails on a `Result<…, String>` outside the few places
//! below, each with its reason; an allowed place that no longer has one fails too, so the
//! list only shrinks.

/// The functions that still give a `String` error: (file, function, why).
const ALLOWED: [(&str, &str, &str); 7] = [
    (
        "src/runtime/mod.rs",
        "from_str",
        "`--speed`'s FromStr: clap prints the text as the flag's error",
    ),
    (
        "src/arm/lite6/driver.rs",
        "from_str",
        "the `lite6://HOST` URL's FromStr: the text is what the person reads",
    ),
    (
        "src/arm/rx200/driver.rs",
        "from_str",
        "the `rx200:///dev/PORT` URL's FromStr: the text is what the person reads",
    ),
    (
        "src/cli/run.rs",
        "parse_fps",
        "a clap value parser (`--camera-fps`): clap prints the text",
    ),
    (
        "src/cli/run.rs",
        "parse_pace",
        "a clap value parser (`--speed`): clap prints the text",
    ),
    (
        "src/cli/session.rs",
        "parse_record_fps",
        "a clap value parser (`--record-fps`): clap prints the text",
    ),
    (
        "src/cli/eval.rs",
        "parse_resolution",
        "a clap value parser (`--resolution`): clap prints the text",
    ),
];

/// The name of the function whose signature holds line `i` (the nearest `fn NAME` at or above
/// it, within the few lines a signature spans).
fn function_at(lines: &[&str], i: usize) -> String {
    for l in lines[..=i].iter().rev().take(8) {
        if let Some(at) = l.find("fn ") {
            let name: String = l[at + 3..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                return name;
            }
        }
        if l.contains("= |") {
            return "a closure".into();
        }
    }
    "?".into()
}

/// Every `Result<…, String>` in the code of `src/` (unit tests left out): (file, function,
/// line number, line).
fn string_results() -> Vec<(String, String, usize, String)> {
    let mut found = Vec::new();
    for f in crate::common::source::src_files() {
        let (rel, code) = (f.path, f.code);
        let lines: Vec<&str> = code.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let Some(at) = l.find("Result<") else {
                continue;
            };
            let rest = &l[at..];
            if rest.contains(", String>") && !l.trim_start().starts_with("//") {
                found.push((
                    rel.clone(),
                    function_at(&lines, i),
                    i + 1,
                    l.trim().to_string(),
                ));
            }
        }
    }
    found
}

#[test]
fn errors_are_typed_outside_the_allowed_places() {
    let found = string_results();
    let stray: Vec<String> = found
        .iter()
        .filter(|(f, func, _, _)| !ALLOWED.iter().any(|(af, afn, _)| af == f && afn == func))
        .map(|(f, func, n, l)| format!("{f}:{n} (fn {func}): {l}"))
        .collect();
    assert!(
        stray.is_empty(),
        "a String error where a typed one belongs (give the module's error type, or add the place to ALLOWED with its reason):\n{}",
        stray.join("\n")
    );
    for (f, func, why) in ALLOWED {
        assert!(
            found.iter().any(|(ff, fn_, _, _)| ff == f && fn_ == func),
            "{f} fn {func} ({why}) no longer returns a String error: take it off ALLOWED"
        );
    }
}

#[test]
fn the_scanner_finds_a_string_error_and_names_its_function() {
    let lines = [
        "/// doc",
        "pub fn parse_thing(",
        "    s: &str,",
        ") -> Result<Thing, String> {",
    ];
    assert_eq!(function_at(&lines, 3), "parse_thing");
    let closure = ["    let r = |x: u8| -> Result<u8, String> {"];
    assert_eq!(function_at(&closure, 0), "a closure");
}

//! `armlab check --compare A B`: two report folders side by side, criterion by criterion, and
//! what their provenance stamps differ in (code, config, calibration, run).

use crate::provenance::{Differs, Stamp};
use std::path::Path;

/// One row of results.csv.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// cp1, cp2, …
    pub check: String,
    /// The criterion.
    pub criterion: String,
    /// pass, fail, n/a.
    pub result: String,
    /// What was measured.
    pub measured: String,
    /// What was wanted.
    pub wanted: String,
}

/// The fields of one CSV line (RFC 4180 quoting: `"a ""b"""` is `a "b"`).
pub fn csv_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', true) => quoted = false,
            ('"', false) if cur.is_empty() => quoted = true,
            (',', false) => out.push(std::mem::take(&mut cur)),
            (c, _) => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// Splits CSV text into records, keeping newlines inside quotes.
fn csv_records(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quotes = 0usize;
    for line in text.lines() {
        if !cur.is_empty() {
            cur.push('\n');
        }
        cur.push_str(line);
        quotes += line.matches('"').count();
        if quotes.is_multiple_of(2) {
            out.push(std::mem::take(&mut cur));
            quotes = 0;
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Reads a report folder's results.csv.
pub fn read_results(dir: &Path) -> anyhow::Result<Vec<Row>> {
    let path = dir.join("results.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        anyhow::anyhow!(
            "{}: {e} (give a folder written by `armlab check … --report DIR`)",
            path.display()
        )
    })?;
    let mut rows = Vec::new();
    for (i, rec) in csv_records(&text).iter().enumerate() {
        let f = csv_fields(rec);
        if i == 0 {
            if f.first().map(String::as_str) != Some("check") {
                return Err(anyhow::anyhow!(
                    "{}: the first line is not results.csv's header (check,criterion,result,…)",
                    path.display()
                ));
            }
            continue;
        }
        if rec.trim().is_empty() {
            continue;
        }
        if f.len() < 5 {
            return Err(anyhow::anyhow!(
                "{}: record {} has {} fields, a results row has 6",
                path.display(),
                i + 1,
                f.len()
            ));
        }
        rows.push(Row {
            check: f[0].clone(),
            criterion: f[1].clone(),
            result: f[2].clone(),
            measured: f[3].clone(),
            wanted: f[4].clone(),
        });
    }
    Ok(rows)
}

/// A report folder's stamp (provenance.json), if it has one.
fn read_stamp(dir: &Path) -> anyhow::Result<Option<Stamp>> {
    let path = dir.join("provenance.json");
    match std::fs::read_to_string(&path) {
        Ok(t) => Stamp::of_json(&t)
            .map(Some)
            .ok_or_else(|| anyhow::anyhow!("{}: no provenance stamp in it", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(anyhow::anyhow!("{}: {e}", path.display())),
    }
}

fn cut(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut c: String = s.chars().take(n.saturating_sub(1)).collect();
        c.push('…');
        c
    }
}

/// Prints the comparison; exit code 0 (a comparison is not a verdict).
pub fn run(a: &Path, b: &Path) -> anyhow::Result<i32> {
    let ra = read_results(a)?;
    let rb = read_results(b)?;
    println!("A = {}\nB = {}\n", a.display(), b.display());
    let key = |r: &Row| (r.check.clone(), r.criterion.clone());
    let mut keys: Vec<(String, String)> = ra.iter().map(key).collect();
    for r in &rb {
        if !keys.contains(&key(r)) {
            keys.push(key(r));
        }
    }
    let (mut same, mut changed) = (0usize, 0usize);
    println!(
        "{:<4} {:<44} {:<6} {:<22} {:<6} {:<22}",
        "", "criterion", "A", "measured A", "B", "measured B"
    );
    for (check, crit) in &keys {
        let find = |rows: &[Row]| {
            rows.iter()
                .find(|r| &r.check == check && &r.criterion == crit)
                .cloned()
        };
        let (x, y) = (find(&ra), find(&rb));
        let res = |r: &Option<Row>| r.as_ref().map_or("—".to_string(), |r| r.result.clone());
        let mea = |r: &Option<Row>| {
            r.as_ref()
                .map_or("(absent)".to_string(), |r| r.measured.clone())
        };
        let mark = match (&x, &y) {
            (Some(p), Some(q)) if p.result == q.result && p.measured == q.measured => {
                same += 1;
                " "
            }
            (Some(p), Some(q)) if p.result == "pass" && q.result == "fail" => {
                changed += 1;
                "✗"
            }
            (Some(p), Some(q)) if p.result == "fail" && q.result == "pass" => {
                changed += 1;
                "✓"
            }
            _ => {
                changed += 1;
                "≠"
            }
        };
        println!(
            "{mark:<4} {:<44} {:<6} {:<22} {:<6} {:<22}",
            cut(&format!("{check} {crit}"), 44),
            res(&x),
            cut(&mea(&x), 22),
            res(&y),
            cut(&mea(&y), 22)
        );
    }
    println!(
        "\n{same} criteria the same, {changed} different (✓ now passes, ✗ now fails, ≠ changed or only in one)"
    );
    match (read_stamp(a)?, read_stamp(b)?) {
        (Some(sa), Some(sb)) => {
            let d = sa.differences(&sb);
            if d.is_empty() {
                println!("stamps: the same code, configs, calibration and run settings");
            } else {
                for kind in [
                    Differs::Code,
                    Differs::Config,
                    Differs::Calibration,
                    Differs::Run,
                ] {
                    let words: Vec<&str> = d
                        .iter()
                        .filter(|(k, _)| *k == kind)
                        .map(|(_, w)| w.as_str())
                        .collect();
                    if !words.is_empty() {
                        println!("stamps differ in {}: {}", kind.word(), words.join("; "));
                    }
                }
            }
            println!("A: {}\nB: {}", sa.line(), sb.line());
        }
        (x, y) => {
            for (name, s) in [("A", x), ("B", y)] {
                if s.is_none() {
                    println!(
                        "{name} has no provenance.json (written before reports were stamped): whether code, config or calibration differ cannot be told"
                    );
                }
            }
        }
    }
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn quoted_fields() {
        assert_eq!(
            csv_fields(r#"cp1,"a, ""b""",pass,"1.2 mm","< 2",x"#),
            ["cp1", "a, \"b\"", "pass", "1.2 mm", "< 2", "x"]
        );
        assert_eq!(csv_records("h\n\"a\nb\",c\nd\n"), ["h", "\"a\nb\",c", "d"]);
    }

    proptest! {
        /// Any fields written with results.csv's quoting read back the same.
        #[test]
        fn fields_round_trip(fields in proptest::collection::vec(".{0,12}", 1..6)) {
            let fields: Vec<String> = fields.into_iter().filter(|f| !f.contains(['\n', '\r'])).collect();
            prop_assume!(!fields.is_empty());
            let line: Vec<String> = fields.iter().map(|f| format!("\"{}\"", f.replace('"', "\"\""))).collect();
            prop_assert_eq!(csv_fields(&line.join(",")), fields);
        }

        /// Any text reads without a panic.
        #[test]
        fn any_text_reads(text in ".{0,200}") {
            for r in csv_records(&text) {
                let _ = csv_fields(&r);
            }
        }
    }
}

//! "Did you mean": the names nearest a misspelt one, for the messages about API names, module
//! names and config keys (the linter's and the running script's say the same).

/// The edit distance (Levenshtein, in characters) between `a` and `b`.
pub fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = Vec::with_capacity(b.len() + 1);
        cur.push(i + 1);
        for (j, cb) in b.iter().enumerate() {
            let cost = usize::from(ca != *cb);
            cur.push((prev[j + 1] + 1).min(cur[j] + 1).min(prev[j] + cost));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The edits a name of `len` characters may be away from what was meant: one for a short
/// name (two edits turn `os` into `_G`), else two or a third of its length.
pub fn limit(len: usize) -> usize {
    if len <= 3 { 1 } else { 2.max(len / 3) }
}

/// The candidates nearest `name` when they are near enough to be a typo of it (see [`limit`]):
/// every one at the smallest distance, sorted, without repeats. Empty when nothing is that near.
pub fn nearest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
    let limit = limit(name.chars().count());
    let mut best = usize::MAX;
    let mut near: Vec<&str> = Vec::new();
    for c in candidates {
        let d = distance(name, c);
        if d > limit || d > best {
            continue;
        }
        if d < best {
            best = d;
            near.clear();
        }
        near.push(c);
    }
    near.sort_unstable();
    near.dedup();
    near
}

/// "did you mean arm.move_to?" for the nearest names (each after `prefix`), or `None` when
/// there are none: a note of its own (the linter's).
pub fn meant(prefix: &str, near: &[&str]) -> Option<String> {
    if near.is_empty() {
        return None;
    }
    let names: Vec<String> = near.iter().map(|n| format!("{prefix}{n}")).collect();
    Some(format!("did you mean {}?", names.join(" or ")))
}

/// ": did you mean arm.move_to?" for the nearest names (each after `prefix`), or "" when none:
/// the tail of a message ("arm.move_too does not exist: did you mean arm.move_to?").
pub fn did_you_mean(prefix: &str, near: &[&str]) -> String {
    meant(prefix, near).map_or_else(String::new, |m| format!(": {m}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_count_edits() {
        assert_eq!(distance("move_too", "move_to"), 1);
        assert_eq!(distance("larg", "large"), 1);
        assert_eq!(distance("", "abc"), 3);
        assert_eq!(distance("motoin", "motion"), 2);
        assert_eq!(distance("same", "same"), 0);
    }

    #[test]
    fn only_near_names_are_suggested() {
        let names = ["move_to", "move_j", "home", "joints"];
        assert_eq!(nearest("move_too", names), ["move_to"]);
        assert_eq!(nearest("move_k", names), ["move_j"]);
        assert!(nearest("calibrate_everything", names).is_empty());
        assert_eq!(nearest("hom", ["home", "hum", "home"]), ["home", "hum"]);
        assert_eq!(
            did_you_mean("arm.", &["move_to"]),
            ": did you mean arm.move_to?"
        );
        assert_eq!(did_you_mean("arm.", &[]), "");
        assert_eq!(
            meant("", &["motion", "motor"]).as_deref(),
            Some("did you mean motion or motor?")
        );
    }
}

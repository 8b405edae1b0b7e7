//! Lua 5.4's string patterns, matched in Rust: the engine behind the sandbox's `string.find`,
//! `string.match`, `string.gmatch` and `string.gsub` (see [`crate::script::strings`]).
//!
//! Why not Lua's own: its matcher backtracks, so `("a"):rep(40):find(("a*"):rep(40) .. "b")`
//! runs for longer than the universe, inside one C call where neither the VM's instruction
//! hook nor the e-stop can reach it. The station could only abandon such a thread, which then
//! burnt a core for the rest of the session. This port of `lstrlib.c` (5.4.9) follows the C
//! step for step (same semantics, same error texts) and asks its `check` every
//! [`CHECK_EVERY`] steps whether to go on, so the watchdog's budget and the e-stop end a
//! backtracking pattern like any other loop.
//!
//! Positions are byte offsets into the subject (0-based here; the bindings add 1).

use crate::script::control::Halt;
use std::ops::Range;

/// Lua's `LUA_MAXCAPTURES`.
pub const MAX_CAPTURES: usize = 32;

/// Lua's `MAXCCALLS` for the matcher: how deep `match` may recurse ("pattern too complex").
const MAX_DEPTH: usize = 200;

/// Matching steps between two calls of the check (each step is a few ns, so a check every
/// ~0.1 ms).
pub const CHECK_EVERY: u32 = 1 << 14;

/// Why a match could not be made: the pattern's fault (Lua's own message), or the check said
/// stop.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PatternError {
    #[error("malformed pattern (ends with '%')")]
    EndsWithEscape,
    #[error("malformed pattern (missing ']')")]
    MissingBracket,
    #[error("malformed pattern (missing arguments to '%b')")]
    BalanceWithoutArguments,
    #[error("missing '[' after '%f' in pattern")]
    FrontierWithoutSet,
    /// `%N` (or `%0`) names no finished capture.
    #[error("invalid capture index %{0}")]
    InvalidCaptureIndex(i32),
    /// A `)` with no open capture.
    #[error("invalid pattern capture")]
    InvalidPatternCapture,
    /// A capture was opened and never closed.
    #[error("unfinished capture")]
    UnfinishedCapture,
    #[error("too many captures")]
    TooManyCaptures,
    #[error("pattern too complex")]
    TooComplex,
    /// The check's reason to stop (the task was stopped, or its watchdog budget was spent).
    #[error("{0}")]
    Stopped(#[from] Halt),
}

/// One capture of a match.
#[derive(Clone, Debug, PartialEq)]
pub enum Capture {
    /// A substring of the subject.
    Text(Range<usize>),
    /// A position capture `()`: the 1-based position in the subject, as Lua gives it.
    Position(usize),
}

/// The length of a capture slot.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Slot {
    Unfinished,
    Position,
    Len(usize),
}

/// One pattern matched against one subject, with the state of the match under way.
pub struct Matcher<'a, C> {
    src: &'a [u8],
    pat: &'a [u8],
    level: usize,
    captures: [(usize, Slot); MAX_CAPTURES],
    depth: usize,
    steps: u32,
    check: C,
}

impl<'a, C: FnMut() -> Result<(), Halt>> Matcher<'a, C> {
    /// A matcher of `pat` (without the anchor `^`, which the callers handle) in `src`.
    pub fn new(src: &'a [u8], pat: &'a [u8], check: C) -> Self {
        Matcher {
            src,
            pat,
            level: 0,
            captures: [(0, Slot::Unfinished); MAX_CAPTURES],
            depth: MAX_DEPTH,
            steps: 0,
            check,
        }
    }

    /// Matches the pattern at `start`: the end of the match, or `None`.
    pub fn match_at(&mut self, start: usize) -> Result<Option<usize>, PatternError> {
        self.level = 0;
        self.depth = MAX_DEPTH;
        self.step(start, 0)
    }

    /// One step of a loop over the subject that is not the matcher's own (a plain search, the
    /// callers' loops over start positions): counted and checked like the matcher's steps.
    pub fn tick(&mut self) -> Result<(), PatternError> {
        self.steps += 1;
        if self.steps >= CHECK_EVERY {
            self.steps = 0;
            (self.check)()?;
        }
        Ok(())
    }

    /// The captures of the last match, or the whole match `whole` when the pattern has none
    /// (`None`: no captures at all, as `find` gives them).
    pub fn captures(&self, whole: Option<Range<usize>>) -> Result<Vec<Capture>, PatternError> {
        let count = if self.level == 0 && whole.is_some() {
            1
        } else {
            self.level
        };
        let whole = whole.unwrap_or(0..0);
        (0..count).map(|i| self.capture(i, whole.clone())).collect()
    }

    /// Capture `i` (0-based) of the last match; with no captures, `i == 0` is the whole match.
    pub fn capture(&self, i: usize, whole: Range<usize>) -> Result<Capture, PatternError> {
        if i >= self.level {
            return if i == 0 {
                Ok(Capture::Text(whole))
            } else {
                Err(PatternError::InvalidCaptureIndex(i as i32 + 1))
            };
        }
        let (init, slot) = self.captures[i];
        match slot {
            Slot::Unfinished => Err(PatternError::UnfinishedCapture),
            Slot::Position => Ok(Capture::Position(init + 1)),
            Slot::Len(n) => Ok(Capture::Text(init..init + n)),
        }
    }

    /// The pattern's byte at `i`, or 0 past its end (the C reads the string's terminator).
    fn pc(&self, i: usize) -> u8 {
        self.pat.get(i).copied().unwrap_or(0)
    }

    /// The subject's byte at `i`, or 0 past its end.
    fn sc(&self, i: usize) -> u8 {
        self.src.get(i).copied().unwrap_or(0)
    }

    /// `match` of lstrlib.c: one level of recursion.
    fn step(&mut self, s: usize, p: usize) -> Result<Option<usize>, PatternError> {
        if self.depth == 0 {
            return Err(PatternError::TooComplex);
        }
        self.depth -= 1;
        self.tick()?;
        let r = self.match_here(s, p);
        self.depth += 1;
        r
    }

    /// The body of `match`: the C's tail calls (`goto init`) are this loop's turns.
    fn match_here(&mut self, mut s: usize, mut p: usize) -> Result<Option<usize>, PatternError> {
        loop {
            if p == self.pat.len() {
                return Ok(Some(s));
            }
            match self.pat[p] {
                b'(' if self.pc(p + 1) == b')' => {
                    return self.start_capture(s, p + 2, Slot::Position);
                }
                b'(' => return self.start_capture(s, p + 1, Slot::Unfinished),
                b')' => return self.end_capture(s, p + 1),
                b'$' if p + 1 == self.pat.len() => {
                    return Ok((s == self.src.len()).then_some(s));
                }
                b'%' => match self.pc(p + 1) {
                    b'b' => match self.match_balance(s, p + 2)? {
                        Some(e) => {
                            s = e;
                            p += 4;
                            continue;
                        }
                        None => return Ok(None),
                    },
                    b'f' => {
                        p += 2;
                        if self.pc(p) != b'[' {
                            return Err(PatternError::FrontierWithoutSet);
                        }
                        let ep = self.class_end(p)?;
                        let previous = if s == 0 { 0 } else { self.src[s - 1] };
                        if !self.in_set(previous, p, ep - 1) && self.in_set(self.sc(s), p, ep - 1) {
                            p = ep;
                            continue;
                        }
                        return Ok(None);
                    }
                    d @ b'0'..=b'9' => match self.match_capture(s, d)? {
                        Some(e) => {
                            s = e;
                            p += 2;
                            continue;
                        }
                        None => return Ok(None),
                    },
                    _ => {}
                },
                _ => {}
            }
            // A single-character class and its optional suffix.
            let ep = self.class_end(p)?;
            let suffix = self.pc(ep);
            if !self.single_match(s, p, ep) {
                if matches!(suffix, b'*' | b'?' | b'-') {
                    p = ep + 1;
                    continue;
                }
                return Ok(None);
            }
            match suffix {
                b'?' => {
                    if let Some(r) = self.step(s + 1, ep + 1)? {
                        return Ok(Some(r));
                    }
                    p = ep + 1;
                }
                b'+' => return self.max_expand(s + 1, p, ep),
                b'*' => return self.max_expand(s, p, ep),
                b'-' => return self.min_expand(s, p, ep),
                _ => {
                    s += 1;
                    p = ep;
                }
            }
        }
    }

    /// Where the single-character class at `p` ends (`classend`).
    fn class_end(&self, mut p: usize) -> Result<usize, PatternError> {
        let c = self.pat[p];
        p += 1;
        match c {
            b'%' => {
                if p == self.pat.len() {
                    return Err(PatternError::EndsWithEscape);
                }
                Ok(p + 1)
            }
            b'[' => {
                if self.pc(p) == b'^' {
                    p += 1;
                }
                loop {
                    if p == self.pat.len() {
                        return Err(PatternError::MissingBracket);
                    }
                    let c = self.pat[p];
                    p += 1;
                    if c == b'%' && p < self.pat.len() {
                        p += 1;
                    }
                    if self.pc(p) == b']' {
                        return Ok(p + 1);
                    }
                }
            }
            _ => Ok(p),
        }
    }

    /// Whether the subject's byte at `s` matches the class `p..ep` (`singlematch`).
    fn single_match(&self, s: usize, p: usize, ep: usize) -> bool {
        let Some(&c) = self.src.get(s) else {
            return false;
        };
        match self.pat[p] {
            b'.' => true,
            b'%' => class_matches(c, self.pc(p + 1)),
            b'[' => self.in_set(c, p, ep - 1),
            x => x == c,
        }
    }

    /// Whether `c` is in the set `[...]` from `p` (its `[`) to `end` (its `]`)
    /// (`matchbracketclass`).
    fn in_set(&self, c: u8, mut p: usize, end: usize) -> bool {
        let mut found = true;
        if self.pc(p + 1) == b'^' {
            found = false;
            p += 1;
        }
        loop {
            p += 1;
            if p >= end {
                return !found;
            }
            if self.pat[p] == b'%' {
                p += 1;
                if class_matches(c, self.pc(p)) {
                    return found;
                }
            } else if self.pc(p + 1) == b'-' && p + 2 < end {
                p += 2;
                if self.pat[p - 2] <= c && c <= self.pat[p] {
                    return found;
                }
            } else if self.pat[p] == c {
                return found;
            }
        }
    }

    /// `%bxy` at `s` (`matchbalance`): the end of the balanced run, or `None`.
    fn match_balance(&mut self, mut s: usize, p: usize) -> Result<Option<usize>, PatternError> {
        if p + 1 >= self.pat.len() {
            return Err(PatternError::BalanceWithoutArguments);
        }
        let (open, close) = (self.pat[p], self.pat[p + 1]);
        if self.sc(s) != open {
            return Ok(None);
        }
        let mut depth = 1usize;
        loop {
            s += 1;
            if s >= self.src.len() {
                return Ok(None);
            }
            self.tick()?;
            let c = self.src[s];
            if c == close {
                depth -= 1;
                if depth == 0 {
                    return Ok(Some(s + 1));
                }
            } else if c == open {
                depth += 1;
            }
        }
    }

    /// The greedy `*`/`+`: as many repetitions as match, then fewer until the rest matches.
    fn max_expand(&mut self, s: usize, p: usize, ep: usize) -> Result<Option<usize>, PatternError> {
        let mut i = 0;
        while self.single_match(s + i, p, ep) {
            i += 1;
            self.tick()?;
        }
        loop {
            if let Some(r) = self.step(s + i, ep + 1)? {
                return Ok(Some(r));
            }
            if i == 0 {
                return Ok(None);
            }
            i -= 1;
        }
    }

    /// The lazy `-`: as few repetitions as let the rest match.
    fn min_expand(
        &mut self,
        mut s: usize,
        p: usize,
        ep: usize,
    ) -> Result<Option<usize>, PatternError> {
        loop {
            if let Some(r) = self.step(s, ep + 1)? {
                return Ok(Some(r));
            }
            if !self.single_match(s, p, ep) {
                return Ok(None);
            }
            s += 1;
        }
    }

    fn start_capture(
        &mut self,
        s: usize,
        p: usize,
        what: Slot,
    ) -> Result<Option<usize>, PatternError> {
        if self.level >= MAX_CAPTURES {
            return Err(PatternError::TooManyCaptures);
        }
        self.captures[self.level] = (s, what);
        self.level += 1;
        let r = self.step(s, p)?;
        if r.is_none() {
            self.level -= 1;
        }
        Ok(r)
    }

    fn end_capture(&mut self, s: usize, p: usize) -> Result<Option<usize>, PatternError> {
        let l = (0..self.level)
            .rev()
            .find(|&l| self.captures[l].1 == Slot::Unfinished)
            .ok_or(PatternError::InvalidPatternCapture)?;
        self.captures[l].1 = Slot::Len(s - self.captures[l].0);
        let r = self.step(s, p)?;
        if r.is_none() {
            self.captures[l].1 = Slot::Unfinished;
        }
        Ok(r)
    }

    /// A back-reference `%1`–`%9` at `s` (`match_capture`).
    fn match_capture(&mut self, s: usize, digit: u8) -> Result<Option<usize>, PatternError> {
        let l = i32::from(digit) - i32::from(b'1');
        let slot = usize::try_from(l)
            .ok()
            .filter(|&l| l < self.level && self.captures[l].1 != Slot::Unfinished)
            .ok_or(PatternError::InvalidCaptureIndex(l + 1))?;
        let (init, len) = self.captures[slot];
        // A position capture has no text: the C compares against a length of SIZE_MAX - 1.
        let Slot::Len(n) = len else {
            return Ok(None);
        };
        let here = s.min(self.src.len());
        if self.src.len() - here >= n && self.src[init..init + n] == self.src[here..here + n] {
            Ok(Some(here + n))
        } else {
            Ok(None)
        }
    }
}

/// Whether `c` is in the class `%cl` (`match_class`, in the C locale): a lowercase letter
/// names a class, its uppercase its complement; any other byte stands for itself.
fn class_matches(c: u8, cl: u8) -> bool {
    let res = match cl.to_ascii_lowercase() {
        b'a' => c.is_ascii_alphabetic(),
        b'c' => c.is_ascii_control(),
        b'd' => c.is_ascii_digit(),
        b'g' => c.is_ascii_graphic(),
        b'l' => c.is_ascii_lowercase(),
        b'p' => c.is_ascii_punctuation(),
        // C's isspace has the vertical tab (11), which Rust's is_ascii_whitespace leaves out.
        b's' => c == b' ' || (9..=13).contains(&c),
        b'u' => c.is_ascii_uppercase(),
        b'w' => c.is_ascii_alphanumeric(),
        b'x' => c.is_ascii_hexdigit(),
        b'z' => c == 0,
        _ => return cl == c,
    };
    if cl.is_ascii_lowercase() { res } else { !res }
}

/// Whether `pat` has none of the characters that make a pattern (`nospecials`): then `find`
/// searches for it as plain text.
pub fn is_plain(pat: &[u8]) -> bool {
    !pat.iter().any(|c| b"^$*+?.([%-".contains(c))
}

/// Lua's `posrelatI`: a 1-based start position (negative counts from the end) as a 0-based
/// offset, clamped at the start.
pub fn start_offset(pos: i64, len: usize) -> usize {
    if pos > 0 {
        usize::try_from(pos - 1).unwrap_or(usize::MAX)
    } else if pos == 0 || pos.unsigned_abs() > len as u64 {
        0
    } else {
        len - pos.unsigned_abs() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn never() -> impl FnMut() -> Result<(), Halt> {
        || Ok(())
    }

    /// `string.find(src, pat)` as the bindings do it: (start, end) 0-based, end exclusive.
    fn find(src: &str, pat: &str) -> Result<Option<(usize, usize, Vec<Capture>)>, PatternError> {
        let (anchor, pat) = match pat.strip_prefix('^') {
            Some(rest) => (true, rest),
            None => (false, pat),
        };
        let mut m = Matcher::new(src.as_bytes(), pat.as_bytes(), never());
        for s in 0..=src.len() {
            if let Some(e) = m.match_at(s)? {
                return Ok(Some((s, e, m.captures(None)?)));
            }
            if anchor {
                break;
            }
        }
        Ok(None)
    }

    fn texts(src: &str, caps: &[Capture]) -> Vec<String> {
        caps.iter()
            .map(|c| match c {
                Capture::Text(r) => src[r.clone()].to_string(),
                Capture::Position(p) => format!("@{p}"),
            })
            .collect()
    }

    #[test]
    fn classes_sets_and_suffixes_match_as_in_lua() {
        assert_eq!(
            find("hello world", "o w").unwrap().map(|f| (f.0, f.1)),
            Some((4, 7))
        );
        assert_eq!(
            find("abc123", "%d+").unwrap().map(|f| (f.0, f.1)),
            Some((3, 6))
        );
        assert_eq!(
            find("x = 10", "[%a_]%w*").unwrap().map(|f| (f.0, f.1)),
            Some((0, 1))
        );
        assert_eq!(
            find("aaab", "a-b").unwrap().map(|f| (f.0, f.1)),
            Some((0, 4))
        );
        assert_eq!(find("ab", "^b").unwrap(), None);
        assert_eq!(find("ab", "b$").unwrap().map(|f| (f.0, f.1)), Some((1, 2)));
        assert_eq!(find("a$b", "$b").unwrap().map(|f| (f.0, f.1)), Some((1, 3)));
        assert_eq!(find("]", "[]]").unwrap().map(|f| (f.0, f.1)), Some((0, 1)));
        assert_eq!(
            find("b-", "[a%-]").unwrap().map(|f| (f.0, f.1)),
            Some((1, 2))
        );
        assert_eq!(
            find("\x0b", "%s").unwrap().map(|f| (f.0, f.1)),
            Some((0, 1))
        );
        assert_eq!(
            find("colour", "colou?r").unwrap().map(|f| (f.0, f.1)),
            Some((0, 6))
        );
    }

    #[test]
    fn captures_balances_frontiers_and_back_references() {
        let src = "key = value";
        let (_, _, caps) = find(src, "(%w+)%s*=%s*(%w+)").unwrap().unwrap();
        assert_eq!(texts(src, &caps), ["key", "value"]);
        let src = "f(a(b)c) d";
        let (s, e, _) = find(src, "%b()").unwrap().unwrap();
        assert_eq!(&src[s..e], "(a(b)c)");
        let src = "THE (quick) fox";
        let (s, e, _) = find(src, "%f[%a]%a+%f[%A]").unwrap().unwrap();
        assert_eq!(&src[s..e], "THE");
        let src = "say \"hi\" now";
        let (_, _, caps) = find(src, "([\"'])(.-)%1").unwrap().unwrap();
        assert_eq!(texts(src, &caps), ["\"", "hi"]);
        let (_, _, caps) = find("abc", "()b()").unwrap().unwrap();
        assert_eq!(caps, [Capture::Position(2), Capture::Position(3)]);
        // A back-reference to a position capture never matches (the C's length is huge).
        assert_eq!(find("aa", "()a%1").unwrap(), None);
    }

    #[test]
    fn malformed_patterns_get_lua_s_own_messages() {
        let msg = |p: &str| find("abc", p).unwrap_err().to_string();
        assert_eq!(msg("%"), "malformed pattern (ends with '%')");
        assert_eq!(msg("[a"), "malformed pattern (missing ']')");
        assert_eq!(msg("%b("), "malformed pattern (missing arguments to '%b')");
        assert_eq!(msg("%fa"), "missing '[' after '%f' in pattern");
        assert_eq!(msg("(a"), "unfinished capture");
        assert_eq!(msg("a)"), "invalid pattern capture");
        assert_eq!(msg("%1"), "invalid capture index %1");
        assert_eq!(msg("%0"), "invalid capture index %0");
        assert_eq!(msg(&"(".repeat(33)), "too many captures");
        assert_eq!(
            find(&"a".repeat(300), &"a?".repeat(300)).unwrap_err(),
            PatternError::TooComplex
        );
    }

    #[test]
    fn a_backtracking_pattern_is_stopped_by_its_check() {
        let src = "a".repeat(40);
        let pat = "a*".repeat(40) + "b";
        let mut checks = 0;
        let mut m = Matcher::new(src.as_bytes(), pat.as_bytes(), || {
            checks += 1;
            if checks == 3 {
                Err(Halt("stopped".into()))
            } else {
                Ok(())
            }
        });
        assert_eq!(
            m.match_at(0),
            Err(PatternError::Stopped(Halt("stopped".into())))
        );
    }

    #[test]
    fn start_offsets_follow_lua_s_rules() {
        assert_eq!(start_offset(1, 5), 0);
        assert_eq!(start_offset(3, 5), 2);
        assert_eq!(start_offset(9, 5), 8);
        assert_eq!(start_offset(0, 5), 0);
        assert_eq!(start_offset(-1, 5), 4);
        assert_eq!(start_offset(-5, 5), 0);
        assert_eq!(start_offset(-6, 5), 0);
        assert_eq!(start_offset(i64::MIN, 5), 0);
        assert!(is_plain(b"abc def") && !is_plain(b"a.b"));
    }
}

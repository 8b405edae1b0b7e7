//! The station's log: the recent lines kept for the dashboard and the session recorder, and
//! which of them headless output has printed, so a flood is counted rather than lost unsaid.

use std::collections::VecDeque;

/// How many log lines are kept for the dashboard.
pub const LOG_KEEP: usize = 2000;

/// Longest log line kept (bytes); the rest is cut and the cut is said.
pub const LOG_LINE_MAX: usize = 8 * 1024;

/// A log text safe to print on a terminal: control characters (escape sequences, bells, C1
/// codes) are shown as `\u{..}` escapes, newlines and tabs are kept, and text over `max`
/// bytes is cut at a character boundary with a note of how much was left out.
pub fn clean_log_text(text: &str, max: usize) -> String {
    let mut cut = text.len().min(max);
    while !text.is_char_boundary(cut) {
        cut -= 1;
    }
    let mut out = String::with_capacity(cut + 16);
    for c in text[..cut].chars() {
        if c.is_control() && c != '\n' && c != '\t' {
            out.push_str(&c.escape_unicode().to_string());
        } else {
            out.push(c);
        }
    }
    if cut < text.len() {
        out.push_str(&format!(" […{} bytes cut]", text.len() - cut));
    }
    out
}

/// Severity of a log line.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Detail for someone looking into how something was done (a fallback that changes
    /// nothing about where the arm goes).
    Debug,
    /// Information.
    Info,
    /// Something to look at.
    Warn,
    /// A failure.
    Error,
}

impl Level {
    /// Upper-case label for log output.
    pub fn label(&self) -> &'static str {
        match self {
            Level::Debug => "DEBUG",
            Level::Info => "INFO ",
            Level::Warn => "WARN ",
            Level::Error => "ERROR",
        }
    }
}

/// One log line.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LogLine {
    /// Station time (s).
    pub t: f64,
    /// Severity.
    pub level: Level,
    /// Where it came from: `file:line` of a script, or `runtime`.
    pub source: String,
    /// The message.
    pub text: String,
}

/// The kept lines (the newest [`LOG_KEEP`]) and two cursors over them: how many were ever
/// logged (the session recorder counts against it) and how many headless output has not printed.
#[derive(Debug, Default)]
pub struct LogBook {
    lines: VecDeque<LogLine>,
    /// Lines not yet handed out by [`Self::take_unprinted`] (the newest ones).
    unprinted: usize,
    /// Lines logged since the start.
    logged: u64,
    /// Unprinted lines that left the kept log before [`Self::take_unprinted`] handed them out.
    dropped_unprinted: u64,
}

impl LogBook {
    /// Appends a line at station time `t` (s); its source and text are cleaned for a terminal
    /// and cut to [`LOG_LINE_MAX`] bytes.
    pub fn push(
        &mut self,
        t: f64,
        level: Level,
        source: impl Into<String>,
        text: impl Into<String>,
    ) {
        if self.lines.len() >= LOG_KEEP {
            self.lines.pop_front();
            // The oldest line went: it was unprinted only if every kept line is (the count
            // is of the newest). Then it is counted, to say so; a printed one changes nothing.
            if self.unprinted >= LOG_KEEP {
                self.dropped_unprinted += 1;
                self.unprinted -= 1;
            }
        }
        self.lines.push_back(LogLine {
            t,
            level,
            source: clean_log_text(&source.into(), 256),
            text: clean_log_text(&text.into(), LOG_LINE_MAX),
        });
        self.unprinted += 1;
        self.logged += 1;
    }

    /// The kept lines, oldest first.
    pub fn lines(&self) -> &VecDeque<LogLine> {
        &self.lines
    }

    /// The lines logged after the first `seen` (as counted by the returned total) that are
    /// still kept, and the new total.
    pub fn lines_since(&self, seen: u64) -> (impl Iterator<Item = &LogLine>, u64) {
        let n = (self.logged.saturating_sub(seen) as usize).min(self.lines.len());
        (self.lines.iter().skip(self.lines.len() - n), self.logged)
    }

    /// The lines not yet handed out by this call, oldest first. Lines that went unprinted (a
    /// flood of more than [`LOG_KEEP`] between two calls) are said first as one line, stamped
    /// `t`: "N log lines dropped here".
    pub fn take_unprinted(&mut self, t: f64) -> Vec<LogLine> {
        let n = self.unprinted.min(self.lines.len());
        self.unprinted = 0;
        let dropped = std::mem::take(&mut self.dropped_unprinted);
        let notice = (dropped > 0).then(|| LogLine {
            t,
            level: Level::Warn,
            source: "runtime".into(),
            text: format!(
                "{dropped} log lines dropped here (more than the {LOG_KEEP} the station keeps came at once); the last {n} follow"
            ),
        });
        notice
            .into_iter()
            .chain(self.lines.iter().skip(self.lines.len() - n).cloned())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_text_is_cut_and_escaped() {
        assert_eq!(
            clean_log_text("a\x1b[2Jb\u{7}\n\tc", 100),
            "a\\u{1b}[2Jb\\u{7}\n\tc"
        );
        let long = "é".repeat(40_000);
        let c = clean_log_text(&long, LOG_LINE_MAX);
        assert!(
            c.len() < LOG_LINE_MAX + 40 && c.ends_with("bytes cut]"),
            "{}",
            &c[c.len() - 30..]
        );
        assert_eq!(clean_log_text("fine", 100), "fine");
    }

    fn book_of(n: usize) -> LogBook {
        let mut b = LogBook::default();
        for i in 0..n {
            b.push(i as f64, Level::Info, "t", format!("line {i}"));
        }
        b
    }

    #[test]
    fn a_flood_between_two_prints_is_counted_and_the_newest_lines_follow() {
        let mut b = book_of(LOG_KEEP + 500);
        let out = b.take_unprinted(9.0);
        assert_eq!(out.len(), LOG_KEEP + 1);
        assert!(
            out[0].text.starts_with("500 log lines dropped here"),
            "{}",
            out[0].text
        );
        assert_eq!(out[1].text, "line 500");
        assert_eq!(out[LOG_KEEP].text, format!("line {}", LOG_KEEP + 499));
        // Nothing twice, and no notice when nothing more went.
        assert!(b.take_unprinted(9.0).is_empty());
        b.push(10.0, Level::Info, "t", "after");
        let out = b.take_unprinted(10.0);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].text, "after");
    }

    #[test]
    fn printed_lines_leaving_the_ring_are_not_counted_as_dropped() {
        let mut b = book_of(LOG_KEEP);
        assert_eq!(b.take_unprinted(0.0).len(), LOG_KEEP);
        for i in 0..LOG_KEEP {
            b.push(0.0, Level::Info, "t", format!("more {i}"));
        }
        let out = b.take_unprinted(0.0);
        assert_eq!(out.len(), LOG_KEEP);
        assert_eq!(out[0].text, "more 0");
    }

    #[test]
    fn every_line_is_printed_or_counted_whatever_the_print_rhythm() {
        for every in [1usize, 7, 1999, 2000, 2001, 4999] {
            let mut b = LogBook::default();
            let (mut printed, mut dropped) = (0usize, 0usize);
            let mut count = |out: Vec<LogLine>| {
                for l in out {
                    match l.text.split_once(" log lines dropped") {
                        Some((n, _)) => dropped += n.parse::<usize>().unwrap(),
                        None => printed += 1,
                    }
                }
            };
            for i in 0..5000 {
                b.push(0.0, Level::Info, "t", format!("line {i}"));
                if i % every == 0 {
                    count(b.take_unprinted(0.0));
                }
            }
            count(b.take_unprinted(0.0));
            assert_eq!(printed + dropped, 5000, "printing every {every}");
        }
    }

    #[test]
    fn the_recorder_cursor_sees_only_what_is_new_and_kept() {
        let b = book_of(10);
        let (lines, total) = b.lines_since(7);
        assert_eq!(
            lines.map(|l| l.text.as_str()).collect::<Vec<_>>(),
            ["line 7", "line 8", "line 9"]
        );
        assert_eq!(total, 10);
        let b = book_of(LOG_KEEP + 10);
        assert_eq!(b.lines_since(0).0.count(), LOG_KEEP);
    }
}

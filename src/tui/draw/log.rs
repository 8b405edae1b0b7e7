//! The log panel: the newest lines that fit, scrollable back with PgUp/PgDn. A line longer than
//! the panel wraps onto the next rows (indented under its text) instead of being cut, and paths
//! under the station folder are shown relative to it.

use super::{UiState, panel};
use crate::runtime::log_book::Level;
use crate::runtime::snapshot::Snapshot;
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

/// `text` in pieces of at most `width` characters, broken at spaces where one is near.
pub(crate) fn wrap(text: &str, width: usize) -> Vec<String> {
    let width = width.max(1);
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut start = 0;
    while chars.len() - start > width {
        let end = start + width;
        // Break after the last space in the second half of the row, else mid-word.
        let cut = (start + width / 2..end)
            .rev()
            .find(|&i| chars[i] == ' ')
            .map(|i| i + 1)
            .unwrap_or(end);
        out.push(
            chars[start..cut]
                .iter()
                .collect::<String>()
                .trim_end()
                .to_string(),
        );
        start = cut;
    }
    out.push(chars[start..].iter().collect());
    out
}

pub(super) fn draw(f: &mut Frame, area: Rect, snap: &Snapshot, ui: &UiState, title: &str) {
    let h = area.height.saturating_sub(2) as usize;
    let width = area.width.saturating_sub(2) as usize;
    let n = snap.log.len();
    let end = n.saturating_sub(ui.log_scroll.min(n.saturating_sub(1)));
    // Rows from the newest line back, until the panel is full.
    let mut rows: Vec<Line> = Vec::new();
    for l in snap.log[..end].iter().rev() {
        if rows.len() >= h {
            break;
        }
        let colour = match l.level {
            Level::Debug => Color::DarkGray,
            Level::Info => Color::Reset,
            Level::Warn => Color::Yellow,
            Level::Error => Color::Red,
        };
        let head = format!("{:8.2} {} ", l.t, l.level.label());
        let indent = head.chars().count();
        let body = snap.relative(&format!("{}: {}", l.source, l.text));
        let pieces = wrap(&body, width.saturating_sub(indent).max(8));
        let mut lines: Vec<Line> = pieces
            .into_iter()
            .enumerate()
            .map(|(k, p)| {
                let lead = if k == 0 {
                    head.clone()
                } else {
                    " ".repeat(indent)
                };
                Line::from(vec![
                    Span::styled(lead, Style::default().fg(Color::DarkGray)),
                    Span::styled(p, Style::default().fg(colour)),
                ])
            })
            .collect();
        // Newest at the bottom: a line that does not fit whole shows its start.
        let room = h - rows.len();
        lines.truncate(room);
        for line in lines.into_iter().rev() {
            rows.push(line);
        }
    }
    rows.reverse();
    let title = if ui.log_scroll > 0 {
        format!("{title} (scrolled {} back)", ui.log_scroll)
    } else {
        title.to_string()
    };
    f.render_widget(Paragraph::new(rows).block(panel(&title)), area);
}

#[cfg(test)]
mod tests {
    use super::wrap;

    #[test]
    fn long_lines_wrap_at_spaces_and_keep_every_character() {
        let text = "scripts/tasks/pick.lua:42: rejected by the safety layer: the tool point would be below the board";
        let rows = wrap(text, 30);
        assert!(rows.iter().all(|r| r.chars().count() <= 30), "{rows:?}");
        assert_eq!(
            rows.join(" ").split_whitespace().collect::<Vec<_>>(),
            text.split_whitespace().collect::<Vec<_>>()
        );
        assert_eq!(wrap("short", 30), ["short"]);
        // No space to break at: cut mid-word.
        assert_eq!(wrap(&"x".repeat(25), 10).len(), 3);
    }
}

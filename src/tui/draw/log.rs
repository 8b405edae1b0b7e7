//! The log panel: the newest lines that fit, scrollable back with PgUp/PgDn.

use super::{UiState, fit, panel};
use crate::runtime::snapshot::Snapshot;
use crate::runtime::station::Level;
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

pub(super) fn draw(f: &mut Frame, area: Rect, snap: &Snapshot, ui: &UiState) {
    let h = area.height.saturating_sub(2) as usize;
    let width = area.width.saturating_sub(2) as usize;
    let n = snap.log.len();
    let end = n.saturating_sub(ui.log_scroll.min(n.saturating_sub(h.min(n))));
    let start = end.saturating_sub(h);
    let lines: Vec<Line> = snap.log[start..end]
        .iter()
        .map(|l| {
            let colour = match l.level {
                Level::Debug => Color::DarkGray,
                Level::Info => Color::Reset,
                Level::Warn => Color::Yellow,
                Level::Error => Color::Red,
            };
            let head = format!("{:8.2} {} ", l.t, l.level.label());
            let body = fit(
                &format!("{}: {}", l.source, l.text),
                width.saturating_sub(head.chars().count()),
            );
            Line::from(vec![
                Span::styled(head, Style::default().fg(Color::DarkGray)),
                Span::styled(body, Style::default().fg(colour)),
            ])
        })
        .collect();
    let title = if ui.log_scroll > 0 {
        format!("Log (scrolled {} back)", ui.log_scroll)
    } else {
        "Log".to_string()
    };
    f.render_widget(Paragraph::new(lines).block(panel(&title)), area);
}

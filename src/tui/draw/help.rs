//! The key help line.

use super::{UiState, fit};
use crate::runtime::snapshot::Snapshot;
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

pub(super) fn draw(f: &mut Frame, area: Rect, snap: &Snapshot, ui: &UiState) {
    let key = Style::default().fg(Color::Black).bg(Color::Cyan);
    let stop = Style::default()
        .fg(Color::White)
        .bg(Color::Red)
        .add_modifier(Modifier::BOLD);
    let mut spans = Vec::new();
    if ui.watch_only {
        spans.push(Span::styled(" watching ", key));
        spans.push(Span::raw(" read-only (attach --control to steer)  "));
        spans.push(Span::styled("q", key));
        spans.push(Span::raw(" leave"));
    } else {
        spans.push(Span::styled("␣ STOP", stop));
        for (k, what) in [
            ("r", "restart"),
            ("p", "pause"),
            ("o/c", "grip"),
            ("t", "teach"),
            ("↑↓←→", "jog"),
            ("w", "rec"),
            ("v", "cam"),
            ("q", "quit"),
        ] {
            spans.push(Span::raw(" "));
            spans.push(Span::styled(k, key));
            spans.push(Span::raw(format!(" {what}")));
        }
        for (k, label) in &snap.script_keys {
            if k == "w" {
                continue;
            }
            spans.push(Span::raw(" "));
            spans.push(Span::styled(k.clone(), key));
            spans.push(Span::raw(format!(" {}", fit(label, 12))));
        }
    }
    f.render_widget(Paragraph::new(Line::from(spans)), area);
}

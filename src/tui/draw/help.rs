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
    if ui.replay {
        spans.push(Span::styled(" replay ", key));
        spans.push(Span::raw(" a recording: nothing reaches an arm  "));
        spans.push(Span::styled("q", key));
        spans.push(Span::raw(" leave"));
    } else if ui.watch_only {
        spans.push(Span::styled(" watching ", key));
        spans.push(Span::raw(" read-only (attach --control to steer)  "));
        spans.push(Span::styled("q", key));
        spans.push(Span::raw(" leave"));
    } else if let Some(p) = &ui.pick {
        spans.push(Span::styled("␣ STOP", stop));
        let chosen = snap.blocks.get(p.block);
        if p.choosing_block {
            spans.push(Span::styled(" pick ", key));
            spans.push(Span::raw(format!(
                " the {} block?  ",
                chosen
                    .map(|b| format!("{} {}", b.colour, b.size))
                    .unwrap_or_default()
            )));
            for (k, what) in [("↑↓", "choose"), ("⏎", "this one"), ("esc", "cancel")] {
                spans.push(Span::styled(k, key));
                spans.push(Span::raw(format!(" {what} ")));
            }
        } else {
            let (_, to) = p.destination(snap);
            spans.push(Span::styled(" place ", key));
            spans.push(Span::raw(format!(" {}?  ", fit(&to, 40))));
            for (k, what) in [
                ("↑↓←→", "cell"),
                ("tab", "onto a block"),
                ("⏎", "go"),
                ("esc", "cancel"),
            ] {
                spans.push(Span::styled(k, key));
                spans.push(Span::raw(format!(" {what} ")));
            }
        }
    } else {
        spans.push(Span::styled("␣ STOP", stop));
        let mut add = |k: &str, what: &str| {
            spans.push(Span::raw(" "));
            spans.push(Span::styled(k.to_string(), key));
            spans.push(Span::raw(format!(" {what}")));
        };
        if snap
            .unacknowledged_error(ui.dismissed_error.as_deref())
            .is_some()
        {
            add("⏎", "dismiss");
        }
        // A running task's own keys first: on 80 columns the line is cut at the right, and
        // the script view (tab) lists them all.
        if snap.task_active() {
            for (k, label) in &snap.script_keys {
                add(k, &fit(label, 12));
            }
        }
        add("tab", "view");
        for (k, what) in [
            ("r", "restart"),
            ("p", "pause"),
            ("o/c", "grip"),
            ("t", "teach"),
            ("↑↓←→", "jog"),
            ("v", "cam"),
            ("b/g", "pick"),
            ("q", "quit"),
        ] {
            add(k, what);
        }
        if !snap.task_active() {
            for (k, label) in &snap.script_keys {
                add(k, &fit(label, 12));
            }
        }
    }
    f.render_widget(Paragraph::new(Line::from(spans)), area);
}

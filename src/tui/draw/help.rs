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
        // Always in view, whatever the width: the overlay lists the rest.
        add("?", "keys");
        add("q", "quit");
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

/// The station's keys outside pick mode and what each does.
const STATION_KEYS: [(&str, &str); 16] = [
    ("space", "STOP the arm now (every mode)"),
    ("?", "this list (? or esc closes it)"),
    ("q", "quit (asks while the arm is busy)"),
    ("r", "restart the task (the newest version saved)"),
    ("p", "pause / resume the task"),
    ("o / c", "open / close the gripper (no task, or teach mode)"),
    ("t", "teach mode: the arm goes limp (free-drive)"),
    ("↑ ↓", "choose a joint"),
    ("← →", "jog the chosen joint (teach mode, or no task)"),
    ("v", "camera preview on / off"),
    ("b", "look for blocks"),
    ("g", "pick a block and place it (choose, then where)"),
    ("tab", "lower panel: log, script, blocks"),
    ("⏎", "dismiss the error shown"),
    ("PgUp PgDn", "scroll the log"),
    ("ctrl-c", "STOP, then asks to quit"),
];

/// The overlay of every key of the current mode: the station's, and the running script's own.
pub(super) fn draw_keys(f: &mut Frame, area: Rect, snap: &Snapshot, ui: &UiState) {
    use ratatui::widgets::{Block, Borders, Clear};
    let key = Style::default().fg(Color::Black).bg(Color::Cyan);
    let mut lines: Vec<Line> = Vec::new();
    let mut row = |k: &str, what: &str| {
        lines.push(Line::from(vec![
            Span::styled(format!("{k:>9}"), key),
            Span::raw(format!(" {what}")),
        ]));
    };
    if ui.replay || ui.watch_only {
        row("q", "leave");
    } else {
        for (k, what) in STATION_KEYS {
            row(k, what);
        }
    }
    let mut script: Vec<Line> = Vec::new();
    for (k, label) in &snap.script_keys {
        script.push(Line::from(vec![
            Span::styled(format!("{k:>9}"), key),
            Span::raw(format!(" {label} (the script's)")),
        ]));
    }
    lines.extend(script);
    let h = (lines.len() as u16 + 2).min(area.height);
    let w = 60.min(area.width);
    let r = Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    );
    f.render_widget(Clear, r);
    let block = Block::default()
        .borders(Borders::ALL)
        .title(" Keys (? or esc: close) ");
    f.render_widget(Paragraph::new(lines).block(block), r);
}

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
        // In teach mode the arm is moved from here (in the simulator; by hand on a real arm):
        // how comes before anything else.
        let teaching = snap.mode == "teach";
        if teaching {
            add("↑↓", "joint");
            add("←→", "move");
        }
        // A running task's own keys next: on 80 columns the line is cut at the right, and
        // the overlay (?) and the script view (tab) list them all.
        if snap.task_active() {
            for (k, label) in &snap.script_keys {
                add(k, &short_label(label));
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
            if !(teaching && k == "↑↓←→") {
                add(k, what);
            }
        }
        if !snap.task_active() {
            for (k, label) in &snap.script_keys {
                add(k, &short_label(label));
            }
        }
    }
    f.render_widget(Paragraph::new(Line::from(spans)), area);
}

/// A script key's label for the help line: whole when short, else its first word ("record a
/// waypoint" → "record"), which is the verb of a label written the usual way.
fn short_label(label: &str) -> String {
    if label.chars().count() <= 12 {
        return label.to_string();
    }
    let word = label.split_whitespace().next().unwrap_or(label);
    fit(word.trim_end_matches([':', ',', ';', '.']), 12)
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

/// The overlay of every key of the current mode: the running script's own first (while it
/// runs, a key it registered is its, not the station's), then the station's.
pub(super) fn draw_keys(f: &mut Frame, area: Rect, snap: &Snapshot, ui: &UiState) {
    use ratatui::widgets::{Block, Borders, Clear};
    let key = Style::default().fg(Color::Black).bg(Color::Cyan);
    let heading = Style::default().add_modifier(Modifier::BOLD);
    let mut lines: Vec<Line> = Vec::new();
    let row = |k: &str, what: &str| {
        Line::from(vec![
            Span::styled(format!("{k:>9}"), key),
            Span::raw(format!(" {what}")),
        ])
    };
    let script_has = |k: &str| {
        snap.task_active()
            && k.split(" / ")
                .any(|part| snap.script_keys.iter().any(|(s, _)| s == part))
    };
    if ui.replay || ui.watch_only {
        lines.push(row("q", "leave"));
    } else {
        if !snap.script_keys.is_empty() {
            lines.push(Line::styled("the task's keys", heading));
            for (k, label) in &snap.script_keys {
                lines.push(row(k, label));
            }
            lines.push(Line::styled("the station's keys", heading));
        }
        for (k, what) in STATION_KEYS {
            if !script_has(k) {
                lines.push(row(k, what));
            }
        }
    }
    let h = (lines.len() as u16 + 2).min(area.height);
    let w = 76.min(area.width);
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

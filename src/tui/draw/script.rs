//! The script panel: file, state, version, the reload notice, the last error, and the values
//! and keys the script registered; and the script view (Tab) that shows all of them whole.

use super::log::wrap;
use super::{fit, panel};
use crate::runtime::snapshot::Snapshot;
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

fn status_colour(status: &str) -> Color {
    match status {
        "running" => Color::Green,
        "failed" => Color::Red,
        "paused" | "stopped" => Color::Yellow,
        _ => Color::Reset,
    }
}

/// The task's state, coloured and bold, as both the panel and the script view show it.
fn status_span(snap: &Snapshot) -> Span<'static> {
    Span::styled(
        snap.status.clone(),
        Style::default()
            .fg(status_colour(&snap.status))
            .add_modifier(Modifier::BOLD),
    )
}

/// `dir/sub/file.lua:12: text` → `file.lua:12: text`: the file name and line are what a person
/// looks for in a narrow panel.
fn short_location(e: &str) -> String {
    match e.find(".lua:") {
        Some(i) => {
            let head = &e[..i];
            let start = head.rfind('/').map(|k| k + 1).unwrap_or(0);
            e[start..].to_string()
        }
        None => e.to_string(),
    }
}

pub(super) fn draw(f: &mut Frame, area: Rect, snap: &Snapshot, wide: bool) {
    let width = area.width.saturating_sub(2) as usize;
    let file = std::path::Path::new(&snap.script)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| snap.script.clone());
    let mut lines = vec![Line::from(vec![
        Span::raw(fit(&file, width.saturating_sub(12))),
        Span::raw(" "),
        status_span(snap),
    ])];
    let mut second = vec![Span::raw(format!("v{}", snap.generation))];
    if let Some(d) = &snap.status_detail
        && snap.status == "stopped"
    {
        second.push(Span::raw(format!(" {}", fit(d, width.saturating_sub(4)))));
    }
    lines.push(Line::from(second));
    if snap.changed_on_disk {
        lines.push(Line::from(Span::styled(
            fit(&saved_line(snap), width),
            Style::default().fg(Color::Yellow),
        )));
    }
    if let Some(e) = &snap.last_error {
        // Wrap the error over the lines left; it starts with file:line, shown without folders.
        let room = (area.height.saturating_sub(2 + lines.len() as u16)).max(1) as usize;
        let chars: Vec<char> = short_location(&snap.relative(e)).chars().collect();
        let w = width.max(1);
        for (k, chunk) in chars.chunks(w).take(room).enumerate() {
            let mut text: String = chunk.iter().collect();
            if k + 1 == room && chars.len() > w * room {
                text = chunk.iter().take(w - 1).collect::<String>() + "…";
            }
            lines.push(Line::from(Span::styled(
                text,
                Style::default().fg(Color::Red),
            )));
        }
    }
    // Narrow: the values that fit in the lines left (a task's progress, say); the script
    // view (tab) has them all.
    let room = area.height.saturating_sub(2) as usize;
    if !wide {
        for (k, v) in &snap.script_values {
            if lines.len() >= room {
                break;
            }
            lines.push(Line::from(fit(&format!("{k}: {v}"), width)));
        }
    }
    if wide {
        for (k, v) in &snap.script_values {
            lines.push(Line::from(fit(&format!("{k}: {v}"), width)));
        }
        if !snap.script_keys.is_empty() {
            let keys: Vec<String> = snap
                .script_keys
                .iter()
                .map(|(k, l)| format!("{k} {l}"))
                .collect();
            lines.push(Line::from(Span::styled(
                fit(&keys.join("  "), width),
                Style::default().fg(Color::Cyan),
            )));
        }
    }
    f.render_widget(Paragraph::new(lines).block(panel("Script")), area);
}

/// The script view of the lower panel: everything about the script, whole (wrapped, not cut):
/// the file relative to the station, its state, the last error, every value and every key.
pub(super) fn draw_full(f: &mut Frame, area: Rect, snap: &Snapshot, title: &str) {
    let width = area.width.saturating_sub(2) as usize;
    let mut lines = vec![Line::from(vec![
        Span::raw(snap.relative(&snap.script)),
        Span::raw("  "),
        status_span(snap),
        Span::raw(format!("  version {}", snap.generation)),
    ])];
    if let Some(d) = &snap.status_detail
        && snap.status == "stopped"
    {
        for row in wrap(&snap.relative(d), width) {
            lines.push(Line::from(row));
        }
    }
    if snap.changed_on_disk {
        lines.push(Line::from(Span::styled(
            saved_line(snap),
            Style::default().fg(Color::Yellow),
        )));
    }
    if let Some(e) = &snap.last_error {
        for row in wrap(&snap.relative(e), width) {
            lines.push(Line::from(Span::styled(
                row,
                Style::default().fg(Color::Red),
            )));
        }
    }
    let label = Style::default().fg(Color::Cyan);
    if snap.script_values.is_empty() && snap.script_keys.is_empty() {
        lines.push(Line::from(Span::styled(
            "no values (dash.set) or keys (dash.key) registered",
            Style::default().fg(Color::DarkGray),
        )));
    }
    for (k, v) in &snap.script_values {
        let rows = wrap(&format!("{k}: {v}"), width);
        for row in rows {
            lines.push(Line::from(row));
        }
    }
    for (k, l) in &snap.script_keys {
        lines.push(Line::from(vec![
            Span::styled(
                format!(" {k} "),
                Style::default().fg(Color::Black).bg(Color::Cyan),
            ),
            Span::styled(format!(" {}", fit(l, width.saturating_sub(4))), label),
        ]));
    }
    f.render_widget(Paragraph::new(lines).block(panel(title)), area);
}

/// What the script line says of a newer version: waiting for a restart while a task runs
/// (the task goes on with its version), loaded and ready to run otherwise.
fn saved_line(snap: &Snapshot) -> String {
    if matches!(snap.status.as_str(), "running" | "paused") {
        format!("v{} saved: r restarts with it", snap.generation + 1)
    } else {
        "new version loaded: r runs it".to_string()
    }
}

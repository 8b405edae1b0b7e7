//! Layout and the panels, one file each. Everything here is a pure function of the snapshot
//! and the UI state, so snapshot tests see exactly what a person sees.

mod arm;
mod camera;
mod help;
mod log;
mod pose;
mod script;

use super::{UiState, View};
use crate::runtime::snapshot::Snapshot;
use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph};

/// A panel's frame.
pub(crate) fn panel(title: &str) -> Block<'_> {
    Block::default()
        .borders(Borders::ALL)
        .border_style(Style::default().fg(Color::DarkGray))
        .title(Span::styled(
            format!(" {title} "),
            Style::default().fg(Color::Cyan),
        ))
}

/// Draws the whole dashboard: 80×24 and up; wider screens get the camera and blocks panels.
pub fn draw(f: &mut Frame, snap: &Snapshot, ui: &UiState) {
    let area = f.area();
    let wide = area.width >= 120 && area.height >= 36;
    let mut rows = vec![Constraint::Length(10)];
    if wide {
        rows.push(Constraint::Length(10));
    }
    rows.extend([
        Constraint::Min(3),
        Constraint::Length(1),
        Constraint::Length(1),
    ]);
    let v = Layout::vertical(rows).split(area);
    let top = v[0];
    let (log_area, strip, help_area) = if wide {
        (v[2], v[3], v[4])
    } else {
        (v[1], v[2], v[3])
    };

    let arm_width = if wide {
        64
    } else {
        (top.width * 11 / 20).max(40)
    };
    let cols = Layout::horizontal([Constraint::Length(arm_width), Constraint::Min(20)]).split(top);
    arm::draw(f, cols[0], snap, ui);
    let right = if wide {
        Layout::horizontal([Constraint::Length(40), Constraint::Min(20)]).split(cols[1])
    } else {
        Layout::vertical([Constraint::Length(5), Constraint::Min(3)]).split(cols[1])
    };
    pose::draw(f, right[0], snap);
    script::draw(f, right[1], snap, wide);
    if wide {
        let mid = Layout::horizontal([Constraint::Length(64), Constraint::Min(20)]).split(v[1]);
        if ui.preview {
            camera::draw_preview(f, mid[0], snap, "Camera (v)");
        } else {
            camera::draw_camera(f, mid[0], snap);
        }
        camera::draw_blocks(f, mid[1], snap, ui, "Blocks");
    }
    let views = "tab: log, script, blocks";
    if ui.preview && !wide {
        camera::draw_preview(f, log_area, snap, "Camera (v: back to the log)");
    } else {
        let title = format!("{} ({views})", capitalised(ui.view.name()));
        match ui.view {
            View::Log => log::draw(f, log_area, snap, ui, &title),
            View::Script => script::draw_full(f, log_area, snap, &title),
            View::Blocks => camera::draw_blocks(f, log_area, snap, ui, &title),
        }
    }
    if let Some(e) = snap.unacknowledged_error(ui.dismissed_error.as_deref()) {
        red_box(f, log_area, &snap.relative(e), " Error (⏎ dismiss) ", false);
    }
    if let Some(alarm) = &snap.stop_alarm {
        // Over everything below the arm until a restart acknowledges it: the arm may move.
        red_box(
            f,
            log_area,
            alarm,
            " STOP NOT CONFIRMED (r: acknowledge) ",
            true,
        );
    }
    camera::draw_strip(f, strip, snap, ui);
    help::draw(f, help_area, snap, ui);
    if ui.keys_help {
        help::draw_keys(f, area, snap, ui);
    }
    if ui.confirm_quit {
        confirm(f, area, snap.busy());
    }
}

/// "Log" from "log".
fn capitalised(name: &str) -> String {
    let mut c = name.chars();
    match c.next() {
        Some(first) => first.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// `text`, whole, in red over the bottom (or the `top`) of `area`: the last error until it is
/// dismissed (⏎), which must not scroll away before someone has read it, and a stop the
/// controller did not confirm.
fn red_box(f: &mut Frame, area: Rect, text: &str, title: &str, top: bool) {
    let width = area.width.saturating_sub(2) as usize;
    let rows = log::wrap(text, width);
    let h = (rows.len() as u16 + 2)
        .min(area.height.saturating_sub(1).max(3))
        .min(area.height);
    let y = if top {
        area.y
    } else {
        area.y + area.height - h
    };
    let r = Rect::new(area.x, y, area.width, h);
    f.render_widget(Clear, r);
    let lines: Vec<Line> = rows
        .into_iter()
        .map(|t| Line::from(Span::styled(t, Style::default().fg(Color::Red))))
        .collect();
    let block = Block::default()
        .borders(Borders::ALL)
        .border_style(Style::default().fg(Color::Red))
        .title(Span::styled(title, Style::default().fg(Color::Red)));
    f.render_widget(Paragraph::new(lines).block(block), r);
}

fn confirm(f: &mut Frame, area: Rect, busy: bool) {
    let w = 44.min(area.width);
    let h = 3.min(area.height);
    let r = Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    );
    f.render_widget(Clear, r);
    let (said, asked) = if busy {
        ("The arm is busy. ", "Stop it and quit? ")
    } else {
        ("The arm is stopped. ", "Quit armlab? ")
    };
    let text = Line::from(vec![
        Span::styled(said, Style::default().fg(Color::Yellow)),
        Span::raw(asked),
        Span::styled("y", Style::default().fg(Color::Green)),
        Span::raw("/"),
        Span::styled("n", Style::default().fg(Color::Red)),
    ]);
    f.render_widget(Paragraph::new(text).block(panel("quit")), r);
}

/// A value for one-decimal display without "-0.0".
pub(crate) fn tidy(v: f64) -> f64 {
    if v.abs() < 0.05 { 0.0 } else { v }
}

/// `text` cut to `width` characters (with an ellipsis when cut).
pub(crate) fn fit(text: &str, width: usize) -> String {
    if text.chars().count() <= width {
        text.to_string()
    } else if width == 0 {
        String::new()
    } else {
        let mut s: String = text.chars().take(width.saturating_sub(1)).collect();
        s.push('…');
        s
    }
}

//! Layout and the panels, one file each. Everything here is a pure function of the snapshot
//! and the UI state, so snapshot tests see exactly what a person sees.

mod arm;
mod camera;
mod help;
mod log;
mod pose;
mod script;

use super::UiState;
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
        camera::draw_blocks(f, mid[1], snap, ui);
    }
    if ui.preview && !wide {
        camera::draw_preview(f, log_area, snap, "Camera (v: back to the log)");
    } else {
        log::draw(f, log_area, snap, ui);
    }
    camera::draw_strip(f, strip, snap, ui);
    help::draw(f, help_area, snap, ui);
    if ui.confirm_quit {
        confirm(f, area);
    }
}

fn confirm(f: &mut Frame, area: Rect) {
    let w = 44.min(area.width);
    let h = 3.min(area.height);
    let r = Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    );
    f.render_widget(Clear, r);
    let text = Line::from(vec![
        Span::styled("The arm is busy. ", Style::default().fg(Color::Yellow)),
        Span::raw("Stop it and quit? "),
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

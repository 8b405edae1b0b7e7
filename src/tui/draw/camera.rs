//! The camera and blocks panels (wide screens) and the one-line status strip (all screens).
//! Until the camera exists they say so.

use super::{UiState, fit, panel};
use crate::runtime::snapshot::Snapshot;
use ratatui::Frame;
use ratatui::layout::{Constraint, Rect};
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Row, Table};

fn camera_summary(snap: &Snapshot) -> String {
    match &snap.camera {
        None => "no camera".into(),
        Some(c) => {
            let cal = match c.reprojection_px {
                Some(e) => format!("calibrated {e:.2} px"),
                None => "not calibrated".into(),
            };
            format!("{} {:.0} fps, tags {:?}, {cal}", c.backend, c.fps, c.tags)
        }
    }
}

pub(super) fn draw_camera(f: &mut Frame, area: Rect, snap: &Snapshot) {
    let mut lines = vec![Line::from(camera_summary(snap))];
    if let Some(c) = &snap.camera
        && let Some(p) = c.position
    {
        lines.push(Line::from(format!(
            "camera at ({:.1}, {:.1}, {:.1}) mm",
            p[0], p[1], p[2]
        )));
    }
    f.render_widget(Paragraph::new(lines).block(panel("Camera")), area);
}

pub(super) fn draw_blocks(f: &mut Frame, area: Rect, snap: &Snapshot) {
    if snap.blocks.is_empty() {
        let text = if snap.camera.is_none() {
            "no camera, no blocks"
        } else {
            "no blocks seen"
        };
        f.render_widget(Paragraph::new(text).block(panel("Blocks")), area);
        return;
    }
    let rows = snap.blocks.iter().map(|b| {
        Row::new(vec![
            b.colour.clone(),
            b.size.clone(),
            format!("{:.1}", b.xyz[0]),
            format!("{:.1}", b.xyz[1]),
            format!("{:.1}", b.xyz[2]),
            format!("{:.0}°", b.yaw.to_degrees()),
        ])
    });
    let widths = [
        Constraint::Length(8),
        Constraint::Length(6),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(6),
        Constraint::Length(5),
    ];
    let table = Table::new(rows, widths)
        .header(
            Row::new(vec!["colour", "size", "x", "y", "z", "yaw"])
                .style(Style::default().fg(Color::Cyan)),
        )
        .block(panel("Blocks"));
    f.render_widget(table, area);
}

pub(super) fn draw_strip(f: &mut Frame, area: Rect, snap: &Snapshot, ui: &UiState) {
    let width = area.width as usize;
    let line = match &ui.notice {
        Some(n) => Line::from(Span::styled(
            fit(n, width),
            Style::default().fg(Color::Yellow),
        )),
        None => Line::from(Span::styled(
            fit(
                &format!(
                    " t {:.2} s │ camera: {} │ blocks: {}",
                    snap.t,
                    camera_summary(snap),
                    if snap.blocks.is_empty() {
                        "none".to_string()
                    } else {
                        snap.blocks.len().to_string()
                    }
                ),
                width,
            ),
            Style::default().fg(Color::DarkGray),
        )),
    };
    f.render_widget(Paragraph::new(line), area);
}

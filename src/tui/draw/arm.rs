//! The arm panel: backend, mode, gripper, speed, fault, and each joint in degrees with a bar
//! showing where it sits in its limits (yellow near a limit, red at it).

use super::{UiState, fit, panel, tidy};
use crate::runtime::snapshot::{JointView, Snapshot};
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

/// Within this of a limit a joint is shown in yellow (rad, 10°) …
const NEAR_LIMIT: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// … and within this in red (rad, 1°).
const AT_LIMIT: f64 = std::f64::consts::PI / 180.0;

fn joint_colour(j: &JointView) -> Color {
    let margin = (j.q - j.min).min(j.max - j.q);
    if margin < AT_LIMIT {
        Color::Red
    } else if margin < NEAR_LIMIT {
        Color::Yellow
    } else {
        Color::Green
    }
}

fn bar(j: &JointView, width: usize) -> String {
    if width < 3 {
        return String::new();
    }
    let inner = width - 2;
    let frac = ((j.q - j.min) / (j.max - j.min)).clamp(0.0, 1.0);
    let pos = ((frac * (inner - 1) as f64).round() as usize).min(inner - 1);
    let mut s = String::with_capacity(width * 3);
    s.push('[');
    for i in 0..inner {
        s.push(if i == pos { '●' } else { '─' });
    }
    s.push(']');
    s
}

pub(super) fn draw(f: &mut Frame, area: Rect, snap: &Snapshot, ui: &UiState) {
    let width = area.width.saturating_sub(2) as usize;
    let mode_colour = match snap.mode.as_str() {
        "stopped" => Color::Red,
        "teach" => Color::Yellow,
        _ => Color::Green,
    };
    let mut lines = vec![
        Line::from(vec![
            Span::raw(fit(&snap.backend, 16)),
            Span::raw("  "),
            Span::styled(snap.mode.clone(), Style::default().fg(mode_colour)),
            Span::raw(if snap.moving {
                " · moving"
            } else {
                " · still"
            }),
        ]),
        Line::from(vec![
            Span::raw(format!("gripper {}", snap.gripper)),
            Span::raw(format!("  speed {:.0}°/s", snap.speed.to_degrees())),
            match &snap.fault {
                Some(fault) => {
                    Span::styled(format!("  FAULT {fault}"), Style::default().fg(Color::Red))
                }
                None => Span::raw(""),
            },
        ]),
    ];
    // "▸J1 name     " (12) + "-123.4° " (9) before the bar.
    let bar_width = width.saturating_sub(21);
    for (i, j) in snap.joints.iter().enumerate() {
        let selected = i == ui.selected_joint;
        let marker = if selected { "▸" } else { " " };
        let name = format!("{marker}J{} {:<8}", i + 1, fit(&j.name, 8));
        let name_style = if selected {
            Style::default().add_modifier(Modifier::BOLD)
        } else {
            Style::default()
        };
        let colour = joint_colour(j);
        lines.push(Line::from(vec![
            Span::styled(name, name_style),
            Span::styled(
                format!("{:7.1}° ", tidy(j.q.to_degrees())),
                Style::default().fg(colour),
            ),
            Span::styled(bar(j, bar_width), Style::default().fg(colour)),
        ]));
    }
    // The panel has no line to spare: a workspace that lets the gripper below the board is
    // said in its title, all run long.
    let block = match snap.below_board_to {
        Some(z) => panel("Arm").title(Span::styled(
            format!("⚠ below the board to z {z:.0} mm "),
            Style::default()
                .fg(Color::Yellow)
                .add_modifier(Modifier::BOLD),
        )),
        None => panel("Arm"),
    };
    f.render_widget(Paragraph::new(lines).block(block), area);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn j(q: f64) -> JointView {
        JointView {
            name: "J".into(),
            q,
            min: -1.0,
            max: 1.0,
        }
    }

    #[test]
    fn bar_positions_and_colours() {
        assert_eq!(bar(&j(-1.0), 7), "[●────]");
        assert_eq!(bar(&j(1.0), 7), "[────●]");
        assert_eq!(bar(&j(0.0), 7), "[──●──]");
        assert_eq!(joint_colour(&j(0.0)), Color::Green);
        assert_eq!(joint_colour(&j(0.9)), Color::Yellow);
        assert_eq!(joint_colour(&j(0.999)), Color::Red);
    }
}

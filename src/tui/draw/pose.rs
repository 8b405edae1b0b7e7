//! The end-effector panel: our FK of the tool point, where the fitted sag model says the tool
//! really is (with a `sag.json`), and the vendor's FK where it exists.

use super::{panel, tidy};
use crate::kin::Pose;
use crate::kin::pose::rotation_angle_between;
use crate::runtime::snapshot::Snapshot;
use ratatui::Frame;
use ratatui::layout::Rect;
use ratatui::style::{Color, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::Paragraph;

pub(super) fn draw(f: &mut Frame, area: Rect, snap: &Snapshot) {
    let p = snap.pose;
    let mut lines = vec![
        Line::from(format!(
            "x {:7.1}  y {:7.1}  z {:7.1} mm",
            tidy(p[0]),
            tidy(p[1]),
            tidy(p[2])
        )),
        Line::from(format!(
            "r {:7.1}  p {:7.1}  y {:7.1} °",
            tidy(p[3].to_degrees()),
            tidy(p[4].to_degrees()),
            tidy(p[5].to_degrees())
        )),
    ];
    if let Some(c) = snap.compensated_pose {
        // Where the arm really is by the fitted sag model: what the aimed moves steer.
        lines.push(Line::from(format!(
            "aimed {:7.1}  {:7.1}  {:7.1} mm",
            tidy(c[0]),
            tidy(c[1]),
            tidy(c[2])
        )));
    }
    lines.push(match snap.vendor_pose {
        None => Line::from(Span::styled(
            "vendor FK: n/a",
            Style::default().fg(Color::DarkGray),
        )),
        Some(v) => {
            let a = Pose::from_array(p).to_frame();
            let b = Pose::from_array(v).to_frame();
            Line::from(format!(
                "vendor Δ {:.2} mm {:.2}°",
                (a.p - b.p).norm(),
                rotation_angle_between(&a.r, &b.r).to_degrees()
            ))
        }
    });
    f.render_widget(Paragraph::new(lines).block(panel("Tool (our FK)")), area);
}

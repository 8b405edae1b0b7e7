//! `armlab plot SESSION`: the figures a report on a run needs, from its recording — joint
//! angles against time with the limits shaded, the waypoints reached and the cycles marked
//! (seed 002's Fig. 10), the tool path in x-y and x-z, joint speeds against their limits, and
//! the controller's FK against ours where the arm reported its own — and the same series as
//! CSV.

use super::SessionError;
use super::StateRec;
use super::reader::Session;
use crate::kin::pose::rotation_angle_between;
use crate::kin::{EndPoint, FkMethod, Pose, RobotModel};
use crate::report::plot::{LinePanel, line_panels};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Most points a plotted line keeps (every k-th state beyond it): a long session stays quick
/// to draw and the figure looks the same.
const MAX_POINTS: usize = 20_000;

/// The recorded states with the holds made explicit: a state line stands until the next, so
/// before a line that follows a gap the previous state is repeated one tick earlier.
pub fn held_states(states: &[StateRec], tick: f64) -> Vec<StateRec> {
    let mut out: Vec<StateRec> = Vec::with_capacity(states.len() + 16);
    for s in states {
        if let Some(prev) = out.last()
            && s.t - prev.t > 1.5 * tick
        {
            let mut hold = prev.clone();
            hold.t = s.t - tick;
            out.push(hold);
        }
        out.push(s.clone());
    }
    out
}

fn thin<T: Clone>(v: &[T]) -> Vec<T> {
    let k = v.len().div_ceil(MAX_POINTS).max(1);
    v.iter().step_by(k).cloned().collect()
}

/// The times of the cycles the log announces ("cycle 2 of 5 done", from scripts/lib/teach.lua),
/// and of reloads, e-stops and errors: (t, label).
pub fn marks(session: &Session) -> Vec<(f64, String)> {
    let mut out: Vec<(f64, String)> = session
        .log
        .iter()
        .filter_map(|l| {
            let rest = l.text.strip_prefix("cycle ")?;
            let n = rest.split_whitespace().next()?;
            (rest.contains(" done")).then(|| (l.t, format!("cycle {n}")))
        })
        .collect();
    out.extend(
        session
            .events
            .iter()
            .filter(|e| matches!(e.kind.as_str(), "reload" | "estop" | "error" | "fault"))
            .map(|e| (e.t, e.kind.clone())),
    );
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The states where a move arrived (moving went from true to false): the waypoints reached.
pub fn arrivals(states: &[StateRec]) -> Vec<&StateRec> {
    states
        .windows(2)
        .filter(|w| w[0].moving && !w[1].moving)
        .map(|w| &w[1])
        .collect()
}

/// One figure's series, in CSV: a header and rows.
struct Table {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Table {
    fn text(&self) -> String {
        let mut s = self.header.join(",");
        s.push('\n');
        for r in &self.rows {
            let cells: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
            let _ = writeln!(s, "{}", cells.join(","));
        }
        s
    }
}

/// What `plot` makes of a session.
struct Series {
    joints: Table,
    tool: Table,
    speeds: Table,
    vendor: Option<Table>,
    /// Where the tool was when the gripper closed ("grasp") or opened ("release"): (x, y, z)
    /// mm and the label.
    grips: Vec<([f64; 3], &'static str)>,
}

/// "grasp" where the gripper's state becomes closed, "release" where it stops being closed.
fn grip_change(before: Option<&str>, now: &str) -> Option<&'static str> {
    match (before?, now) {
        (b, "closed") if b != "closed" => Some("grasp"),
        ("closed", n) if n != "closed" => Some("release"),
        _ => None,
    }
}

fn series(session: &Session, model: &RobotModel) -> Series {
    let names: Vec<String> = session
        .manifest
        .joints
        .iter()
        .map(|j| j.name.clone())
        .collect();
    let states = held_states(&session.states, session.manifest.tick);
    let mut joints = Table {
        header: std::iter::once("t_s".to_string())
            .chain(names.iter().map(|n| format!("{n}_rad")))
            .collect(),
        rows: Vec::new(),
    };
    let mut tool = Table {
        header: [
            "t_s",
            "x_mm",
            "y_mm",
            "z_mm",
            "roll_rad",
            "pitch_rad",
            "yaw_rad",
        ]
        .map(String::from)
        .to_vec(),
        rows: Vec::new(),
    };
    let mut speeds = Table {
        header: std::iter::once("t_s".to_string())
            .chain(names.iter().map(|n| format!("{n}_rad_s")))
            .collect(),
        rows: Vec::new(),
    };
    let mut vendor = Table {
        header: [
            "t_s",
            "ours_x_mm",
            "ours_y_mm",
            "ours_z_mm",
            "vendor_x_mm",
            "vendor_y_mm",
            "vendor_z_mm",
            "position_diff_mm",
            "rotation_diff_deg",
        ]
        .map(String::from)
        .to_vec(),
        rows: Vec::new(),
    };
    let mut grips = Vec::new();
    for (i, s) in states.iter().enumerate() {
        joints
            .rows
            .push(std::iter::once(s.t).chain(s.q.iter().copied()).collect());
        if let Ok(f) = model.fk(FkMethod::Pox, &s.q, EndPoint::Tool) {
            let p = f.pose().to_array();
            let before = i.checked_sub(1).map(|k| states[k].gripper.as_str());
            if let Some(what) = grip_change(before, &s.gripper) {
                grips.push(([p[0], p[1], p[2]], what));
            }
            tool.rows
                .push(std::iter::once(s.t).chain(p.iter().copied()).collect());
        }
        if let Some(next) = states.get(i + 1) {
            let dt = next.t - s.t;
            if dt > 0.0 {
                speeds.rows.push(
                    std::iter::once(s.t)
                        .chain(s.q.iter().zip(&next.q).map(|(a, b)| (b - a) / dt))
                        .collect(),
                );
            }
        }
        if let (Some(v), Ok(ours)) = (s.vendor, model.fk(FkMethod::Pox, &s.q, EndPoint::Flange)) {
            let theirs = Pose::from_array(v).to_frame();
            vendor.rows.push(vec![
                s.t,
                ours.p.x,
                ours.p.y,
                ours.p.z,
                theirs.p.x,
                theirs.p.y,
                theirs.p.z,
                (ours.p - theirs.p).norm(),
                rotation_angle_between(&ours.r, &theirs.r).to_degrees(),
            ]);
        }
    }
    Series {
        joints,
        tool,
        speeds,
        vendor: (!vendor.rows.is_empty()).then_some(vendor),
        grips,
    }
}

/// The least y span of a joint's angle or speed plot (rad, rad/s): about 6°, so a joint held
/// still draws flat.
const MIN_JOINT_SPAN_RAD: f64 = 0.1;

/// The least span of a tool path's axes (mm).
const MIN_PATH_SPAN_MM: f64 = 20.0;

/// Writes the figures (PNG) of `session` into `out` and, with `csv`, their series; returns the
/// files written.
pub fn write(session: &Session, out: &Path, csv: bool) -> Result<Vec<PathBuf>, SessionError> {
    if session.states.is_empty() {
        return Err(SessionError::Format(format!(
            "{}: the session recorded no arm states (state.jsonl is empty)",
            session.dir.display()
        )));
    }
    let model = session.robot()?;
    std::fs::create_dir_all(out).map_err(|e| SessionError::file(out, e))?;
    let sr = series(session, &model);
    let mut written = Vec::new();
    let info = &session.manifest.joints;
    let marks = marks(session);
    let arrived = arrivals(&session.states);
    let col = |t: &Table, j: usize| -> Vec<(f64, f64)> {
        thin(&t.rows).iter().map(|r| (r[0], r[j])).collect()
    };
    let name = session
        .manifest
        .script
        .rsplit('/')
        .next()
        .unwrap_or("session");

    let joints: Vec<LinePanel> = info
        .iter()
        .enumerate()
        .map(|(j, ji)| LinePanel {
            y_label: format!("{} (rad; limits {:.2} … {:.2})", ji.name, ji.min, ji.max),
            x_label: "t (s)".into(),
            series: vec![(String::new(), col(&sr.joints, j + 1))],
            allowed: Some((ji.min, ji.max)),
            min_span: MIN_JOINT_SPAN_RAD,
            marks: marks.clone(),
            dots: arrived.iter().map(|s| (s.t, s.q[j])).collect(),
            ..LinePanel::default()
        })
        .collect();
    let path = out.join("joints.png");
    line_panels(
        &path,
        &format!("{name}: joint angles (limits shaded, waypoints reached as dots, cycles marked)"),
        &joints,
    )?;
    written.push(path);

    let path = out.join("tool_path.png");
    line_panels(
        &path,
        &format!("{name}: tool path (our FK of the recorded joints)"),
        &tool_path_panels(&sr.tool, &sr.grips),
    )?;
    written.push(path);

    let speeds: Vec<LinePanel> = info
        .iter()
        .enumerate()
        .map(|(j, ji)| LinePanel {
            y_label: format!("{} (rad/s)", ji.name),
            x_label: "t (s)".into(),
            series: vec![(String::new(), col(&sr.speeds, j + 1))],
            levels: vec![ji.speed, -ji.speed],
            min_span: MIN_JOINT_SPAN_RAD,
            ..LinePanel::default()
        })
        .collect();
    let path = out.join("joint_speeds.png");
    line_panels(
        &path,
        &format!("{name}: joint speeds (limits as red lines)"),
        &speeds,
    )?;
    written.push(path);

    if let Some(v) = &sr.vendor {
        written.push(write_vendor(out, name, v)?);
    }

    if csv {
        written.extend(write_csv(out, &sr)?);
    }
    Ok(written)
}

/// The controller's FK against ours along the run, as `vendor_fk.png` in `out`.
fn write_vendor(out: &Path, name: &str, v: &Table) -> Result<PathBuf, SessionError> {
    let col = |t: &Table, j: usize| -> Vec<(f64, f64)> {
        thin(&t.rows).iter().map(|r| (r[0], r[j])).collect()
    };
    let path = out.join("vendor_fk.png");
    line_panels(
        &path,
        &format!("{name}: the controller's FK against ours, along the run"),
        &[
            LinePanel {
                x_label: "t (s)".into(),
                y_label: "position difference (mm)".into(),
                series: vec![(String::new(), col(v, 7))],
                ..LinePanel::default()
            },
            LinePanel {
                x_label: "t (s)".into(),
                y_label: "rotation difference (°)".into(),
                series: vec![(String::new(), col(v, 8))],
                ..LinePanel::default()
            },
        ],
    )?;
    Ok(path)
}

/// The tool's path seen from above (x, y) and from the side (x, z), axes to scale, its start
/// and end and each grasp and release marked.
fn tool_path_panels(tool: &Table, grips: &[([f64; 3], &'static str)]) -> [LinePanel; 2] {
    let xyz = |a: usize, b: usize| -> Vec<(f64, f64)> {
        thin(&tool.rows).iter().map(|r| (r[a], r[b])).collect()
    };
    let labelled = |a: usize, b: usize| -> Vec<(f64, f64, String)> {
        let mut out = Vec::new();
        if let (Some(first), Some(last)) = (tool.rows.first(), tool.rows.last()) {
            // Back where it began (home, say): one mark, not two words on top of each other.
            if (first[a] - last[a]).hypot(first[b] - last[b]) < 5.0 {
                out.push((first[a], first[b], "start, end".to_string()));
            } else {
                out.push((first[a], first[b], "start".to_string()));
                out.push((last[a], last[b], "end".to_string()));
            }
        }
        out.extend(
            grips
                .iter()
                .map(|(p, what)| (p[a - 1], p[b - 1], what.to_string())),
        );
        out
    };
    [
        LinePanel {
            x_label: "x (mm)".into(),
            y_label: "y (mm)".into(),
            series: vec![(String::new(), xyz(1, 2))],
            labelled: labelled(1, 2),
            equal_axes: true,
            min_span: MIN_PATH_SPAN_MM,
            ..LinePanel::default()
        },
        LinePanel {
            x_label: "x (mm)".into(),
            y_label: "z (mm)".into(),
            series: vec![(String::new(), xyz(1, 3))],
            labelled: labelled(1, 3),
            equal_axes: true,
            min_span: MIN_PATH_SPAN_MM,
            ..LinePanel::default()
        },
    ]
}

/// The figures' series as CSV files in `out`; gives the files written.
fn write_csv(out: &Path, sr: &Series) -> Result<Vec<PathBuf>, SessionError> {
    let mut tables = vec![
        ("joints.csv", &sr.joints),
        ("tool_path.csv", &sr.tool),
        ("joint_speeds.csv", &sr.speeds),
    ];
    if let Some(v) = &sr.vendor {
        tables.push(("vendor_fk.csv", v));
    }
    let mut written = Vec::new();
    for (file, t) in tables {
        let path = out.join(file);
        crate::fsutil::write_atomic(&path, t.text().as_bytes())
            .map_err(|e| SessionError::file(&path, e))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tool_path_marks_its_ends_and_each_grasp_and_release() {
        assert_eq!(grip_change(Some("open"), "closed"), Some("grasp"));
        assert_eq!(grip_change(Some("closed"), "open"), Some("release"));
        assert_eq!(grip_change(Some("closed"), "closed"), None);
        assert_eq!(grip_change(None, "closed"), None);
        let row = |t: f64, x: f64, z: f64| vec![t, x, 0.0, z, 0.0, 0.0, 0.0];
        let tool = Table {
            header: Vec::new(),
            rows: vec![
                row(0.0, 200.0, 120.0),
                row(1.0, 250.0, 20.0),
                row(2.0, 300.0, 120.0),
            ],
        };
        let grips = [([250.0, 0.0, 20.0], "grasp")];
        let [top, side] = tool_path_panels(&tool, &grips);
        let words =
            |p: &LinePanel| -> Vec<String> { p.labelled.iter().map(|l| l.2.clone()).collect() };
        assert_eq!(words(&top), ["start", "end", "grasp"]);
        assert_eq!((side.labelled[2].0, side.labelled[2].1), (250.0, 20.0));
        // Back where it began: one mark.
        let round = Table {
            header: Vec::new(),
            rows: vec![
                row(0.0, 200.0, 120.0),
                row(1.0, 250.0, 20.0),
                row(2.0, 201.0, 121.0),
            ],
        };
        assert_eq!(words(&tool_path_panels(&round, &[])[0]), ["start, end"]);
    }

    fn st(t: f64, q: f64, moving: bool) -> StateRec {
        StateRec {
            t,
            q: vec![q],
            gripper: "open".into(),
            mode: "position".into(),
            moving,
            fault: None,
            vendor: None,
        }
    }

    #[test]
    fn holds_are_made_explicit_and_arrivals_found() {
        let s = [
            st(0.0, 0.0, false),
            st(2.0, 0.5, true),
            st(2.01, 0.6, false),
        ];
        let h = held_states(&s, 0.01);
        let times: Vec<f64> = h.iter().map(|s| s.t).collect();
        assert_eq!(times, [0.0, 1.99, 2.0, 2.01]);
        assert_eq!(h[1].q, [0.0]);
        let a = arrivals(&s);
        assert_eq!(a.len(), 1);
        assert_eq!(a[0].t, 2.01);
    }
}

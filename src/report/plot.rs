//! Plotted figures for the checkpoint reports (plotters, PNG): a histogram, scatter panels (one
//! per joint), a labelled matrix (the confusion matrix), and a reachability map. Text is drawn
//! with the DejaVu Sans font shipped in the binary, so nothing depends on system fonts.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// The fonts, registered once per process.
static FONT: Once = Once::new();
const FONT_BYTES: &[u8] = include_bytes!("DejaVuSans.ttf");
/// The monospaced face, for pictures of a terminal's screen ([`super::picture`]).
const MONO_BYTES: &[u8] = include_bytes!("DejaVuSansMono.ttf");
/// Figure size (px).
const SIZE: (u32, u32) = (900, 600);

/// Registers the shipped fonts as "sans-serif" and "monospace" (once).
pub(super) fn font() {
    FONT.call_once(|| {
        // The bytes are valid TrueType fonts (shipped with the crate); a failure here would
        // only mean text is not drawn, which the caller's draw call then reports.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES);
        let _ = plotters::style::register_font("monospace", FontStyle::Normal, MONO_BYTES);
    });
}

/// Why a figure was not made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// The data cannot make this figure (nothing to plot, sizes that do not match).
    #[error("{0}")]
    Data(String),
    /// Drawing or writing the image failed.
    #[error("{what} {path}: {message}")]
    Output {
        /// "drawing" or "writing".
        what: &'static str,
        /// The figure's file.
        path: String,
        /// The library's words.
        message: String,
    },
}

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> PlotError + '_ {
    move |e| PlotError::Output {
        what: "drawing",
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Draws with `f` on a white `size` canvas and writes it to `path` as a PNG (OpenCV's encoder,
/// which is optimised even in debug builds).
fn render(
    path: &Path,
    size: (u32, u32),
    f: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    font();
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(err(path))?;
        f(&root)?;
        root.present().map_err(err(path))?;
    }
    crate::camera::replay::save_rgb_png(path, &buf, size.1 as usize).map_err(|e| {
        PlotError::Output {
            what: "writing",
            path: path.display().to_string(),
            message: e.to_string(),
        }
    })
}

/// A tick label for a value on an axis spanning `span`: scientific for tiny spans (FK noise is
/// 1e-13 mm), else as many decimals as the span needs.
fn tick(v: f64, span: f64) -> String {
    if span < 1e-3 {
        format!("{v:.1e}")
    } else if span < 1.0 {
        format!("{v:.3}")
    } else if span < 100.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.0}")
    }
}

fn finite(values: &[f64]) -> Vec<f64> {
    values.iter().copied().filter(|v| v.is_finite()).collect()
}

/// Padded (min, max) of `v`, never empty.
fn span(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05)
        .max(hi.abs().max(lo.abs()) * 1e-3)
        .max(1e-12);
    (lo - pad, hi + pad)
}

/// A panel's y range over its values `ys`: their span; a limit near the trace drawn too (its
/// shading seen; a far one is not worth flattening the trace for); at least `min_span` wide.
fn y_range(p: &LinePanel, ys: &mut Vec<f64>) -> (f64, f64) {
    let (mut y0, mut y1) = span(ys);
    if let Some((lo, hi)) = p.allowed {
        let reach = (y1 - y0).max(0.5);
        for l in [lo, hi] {
            if l.is_finite() && l > y0 - reach && l < y1 + reach {
                ys.push(l);
            }
        }
        (y0, y1) = span(ys);
    }
    if y1 - y0 < p.min_span {
        let c = (y0 + y1) / 2.0;
        (y0, y1) = (c - p.min_span / 2.0, c + p.min_span / 2.0);
    }
    (y0, y1)
}

/// A histogram of `values` in `bins` bins, written to `path`.
pub fn histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
) -> Result<(), PlotError> {
    let v = finite(values);
    if v.is_empty() {
        return Err(PlotError::Data(format!(
            "histogram {title:?}: no finite values to plot"
        )));
    }
    let bins = bins.clamp(1, 200);
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        1.0
    };
    let mut counts = vec![0u32; bins];
    for x in &v {
        let k = (((x - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    // Counts are whole: an integer axis puts its ticks on whole numbers (a float axis up to
    // 1.1 labelled its tenths "0 0 0 1 1 1").
    let most = counts.iter().copied().max().unwrap_or(1);
    let top = most + (most / 10).max(1);
    render(path, SIZE, |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..lo + width * bins as f64, 0u32..top)
            .map_err(err(path))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("count")
            .x_label_formatter(&|x| tick(*x, hi - lo))
            .y_labels((top as usize + 1).min(11))
            .y_label_formatter(&|y| y.to_string())
            .draw()
            .map_err(err(path))?;
        chart
            .draw_series(counts.iter().enumerate().map(|(k, n)| {
                let x0 = lo + width * k as f64;
                Rectangle::new(
                    [(x0, 0u32), (x0 + width * 0.95, *n)],
                    RGBColor(60, 110, 190).filled(),
                )
            }))
            .map_err(err(path))?;
        Ok(())
    })
}

/// Scatter panels (2 rows, up to 3 columns): each `(x label, points)` against `y_label`.
pub fn scatter_panels(
    path: &Path,
    title: &str,
    y_label: &str,
    panels: &[(String, Vec<(f64, f64)>)],
) -> Result<(), PlotError> {
    if panels.is_empty() {
        return Err(PlotError::Data(format!("scatter {title:?}: no panels")));
    }
    let cols = panels.len().min(3);
    let rows = panels.len().div_ceil(cols);
    render(path, (SIZE.0 + 300, SIZE.1 + 100), |root| {
        let root = root.titled(title, ("sans-serif", 24)).map_err(err(path))?;
        let areas: Vec<DrawingArea<BitMapBackend, Shift>> = root.split_evenly((rows, cols));
        let ys: Vec<f64> = panels
            .iter()
            .flat_map(|(_, p)| p.iter().map(|q| q.1))
            .collect();
        let (y0, y1) = span(&finite(&ys));
        for ((label, pts), area) in panels.iter().zip(&areas) {
            let xs: Vec<f64> = finite(&pts.iter().map(|p| p.0).collect::<Vec<_>>());
            let (x0, x1) = span(&xs);
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err(path))?;
            chart
                .configure_mesh()
                .x_desc(label.as_str())
                .y_desc(y_label)
                .x_labels(5)
                .y_labels(5)
                .x_label_formatter(&|x| tick(*x, x1 - x0))
                .y_label_formatter(&|y| tick(*y, y1 - y0))
                .draw()
                .map_err(err(path))?;
            chart
                .draw_series(
                    pts.iter()
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(x, y)| Circle::new((*x, *y), 2, RGBColor(200, 60, 50).filled())),
                )
                .map_err(err(path))?;
        }
        Ok(())
    })
}

/// A matrix of counts with row and column labels (rows: truth, columns: what was detected),
/// each cell shaded by its share of its row.
pub fn matrix(
    path: &Path,
    title: &str,
    rows: &[String],
    cols: &[String],
    counts: &[Vec<f64>],
) -> Result<(), PlotError> {
    if rows.is_empty() || cols.is_empty() || counts.len() != rows.len() {
        return Err(PlotError::Data(format!(
            "matrix {title:?}: {} rows of counts for {} row labels and {} columns",
            counts.len(),
            rows.len(),
            cols.len()
        )));
    }
    let (w, h) = SIZE;
    render(path, SIZE, |root| {
        let text = |size: u32| TextStyle::from(("sans-serif", size).into_font());
        root.draw_text(title, &text(24).color(&BLACK), (20, 12))
            .map_err(err(path))?;
        let (left, topm) = (190i32, 150i32);
        let cw = ((w as i32 - left - 20) / cols.len() as i32).max(8);
        let ch = ((h as i32 - topm - 40) / rows.len() as i32).max(8);
        root.draw_text("detected →", &text(16).color(&BLACK), (left, topm - 110))
            .map_err(err(path))?;
        root.draw_text("truth ↓", &text(16).color(&BLACK), (20, topm - 24))
            .map_err(err(path))?;
        for (j, c) in cols.iter().enumerate() {
            let style = text(14).color(&BLACK).transform(FontTransform::Rotate270);
            root.draw_text(c, &style, (left + j as i32 * cw + cw / 2 - 7, topm - 6))
                .map_err(err(path))?;
        }
        for (i, (r, row)) in rows.iter().zip(counts).enumerate() {
            let y = topm + i as i32 * ch;
            root.draw_text(r, &text(14).color(&BLACK), (20, y + ch / 2 - 7))
                .map_err(err(path))?;
            let total: f64 = row.iter().sum::<f64>().max(1.0);
            for (j, n) in row.iter().enumerate().take(cols.len()) {
                let x = left + j as i32 * cw;
                let share = (n / total).clamp(0.0, 1.0);
                let shade = (255.0 - 180.0 * share) as u8;
                root.draw(&Rectangle::new(
                    [(x, y), (x + cw - 2, y + ch - 2)],
                    RGBColor(shade, shade, 255).filled(),
                ))
                .map_err(err(path))?;
                if *n > 0.0 {
                    root.draw_text(
                        &format!("{n:.0}"),
                        &text(14).color(&BLACK),
                        (x + cw / 2 - 6, y + ch / 2 - 7),
                    )
                    .map_err(err(path))?;
                }
            }
        }
        Ok(())
    })
}

/// A heat map of percentages (0–100) with row and column labels: each cell shaded from red (0)
/// through yellow to green (100) and labelled with its value.
pub fn heat_map(
    path: &Path,
    title: &str,
    rows: &[String],
    cols: &[String],
    percent: &[Vec<f64>],
) -> Result<(), PlotError> {
    if rows.is_empty() || cols.is_empty() || percent.len() != rows.len() {
        return Err(PlotError::Data(format!(
            "heat map {title:?}: {} rows of values for {} row labels and {} columns",
            percent.len(),
            rows.len(),
            cols.len()
        )));
    }
    let (w, h) = SIZE;
    render(path, SIZE, |root| {
        let text = |size: u32| TextStyle::from(("sans-serif", size).into_font());
        root.draw_text(title, &text(22).color(&BLACK), (20, 12))
            .map_err(err(path))?;
        let (left, topm) = (150i32, 170i32);
        let cw = ((w as i32 - left - 20) / cols.len() as i32).max(8);
        let ch = ((h as i32 - topm - 30) / rows.len() as i32).max(8);
        for (j, c) in cols.iter().enumerate() {
            let style = text(14).color(&BLACK).transform(FontTransform::Rotate270);
            root.draw_text(c, &style, (left + j as i32 * cw + cw / 2 - 7, topm - 6))
                .map_err(err(path))?;
        }
        for (i, (r, row)) in rows.iter().zip(percent).enumerate() {
            let y = topm + i as i32 * ch;
            root.draw_text(r, &text(14).color(&BLACK), (20, y + ch / 2 - 7))
                .map_err(err(path))?;
            for (j, v) in row.iter().enumerate().take(cols.len()) {
                let x = left + j as i32 * cw;
                let f = (v / 100.0).clamp(0.0, 1.0);
                // Red → yellow → green.
                let (red, green) = if f < 0.5 {
                    (230.0, 460.0 * f)
                } else {
                    (230.0 * (2.0 - 2.0 * f), 230.0)
                };
                root.draw(&Rectangle::new(
                    [(x, y), (x + cw - 2, y + ch - 2)],
                    RGBColor(red as u8, green as u8, 60).filled(),
                ))
                .map_err(err(path))?;
                root.draw_text(
                    &format!("{v:.0}"),
                    &text(13).color(&BLACK),
                    (x + cw / 2 - 10, y + ch / 2 - 7),
                )
                .map_err(err(path))?;
            }
        }
        Ok(())
    })
}

/// A map of where something holds (true cells green) over x × y of the board, with labelled
/// points (the tags) marked; `map[j][i]` is at (x0 + i·step, y0 + j·step).
pub fn bool_map(
    path: &Path,
    title: &str,
    x: [f64; 2],
    y: [f64; 2],
    step: f64,
    map: &[Vec<bool>],
    marks: &[(f64, f64, String)],
) -> Result<(), PlotError> {
    // y across (as the board lies in front of the arm), x up.
    render(path, (SIZE.0, SIZE.0 * 6 / 10), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(y[0]..y[1], x[0]..x[1])
            .map_err(err(path))?;
        chart
            .configure_mesh()
            .x_desc("y (mm)")
            .y_desc("x (mm)")
            .disable_mesh()
            .draw()
            .map_err(err(path))?;
        let half = step / 2.0;
        chart
            .draw_series(map.iter().enumerate().flat_map(|(j, row)| {
                row.iter().enumerate().map(move |(i, ok)| {
                    let (cx, cy) = (x[0] + i as f64 * step, y[0] + j as f64 * step);
                    let c = if *ok {
                        RGBColor(70, 170, 90)
                    } else {
                        RGBColor(225, 225, 225)
                    };
                    Rectangle::new([(cy - half, cx - half), (cy + half, cx + half)], c.filled())
                })
            }))
            .map_err(err(path))?;
        chart
            .draw_series(marks.iter().map(|(mx, my, label)| {
                EmptyElement::at((*my, *mx))
                    + Rectangle::new([(-6, -6), (6, 6)], BLACK.filled())
                    + Text::new(label.clone(), (8, -8), ("sans-serif", 14).into_font())
            }))
            .map_err(err(path))?;
        Ok(())
    })
}

/// Maps of a value over x × y of the board side by side (before and after, say), on one
/// colour scale from white (0) to red (the largest value of all panels), each cell labelled
/// with its value; `values[j][i]` is at (x0 + i·step, y0 + j·step), `None` not measured (grey).
pub fn value_maps(
    path: &Path,
    title: &str,
    unit: &str,
    x: [f64; 2],
    y: [f64; 2],
    step: f64,
    panels: &[(String, Vec<Vec<Option<f64>>>)],
) -> Result<(), PlotError> {
    if panels.is_empty() {
        return Err(PlotError::Data(format!("value maps {title:?}: no panels")));
    }
    let top = panels
        .iter()
        .flat_map(|(_, m)| m.iter().flatten().flatten())
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-9);
    let width = (SIZE.0 * 6 / 10) * panels.len() as u32;
    render(path, (width, SIZE.0 * 7 / 10), |root| {
        let (head, body) = root.split_vertically(40);
        head.draw_text(
            &format!("{title} (white 0 → red {top:.1} {unit})"),
            &TextStyle::from(("sans-serif", 20).into_font()).color(&BLACK),
            (16, 10),
        )
        .map_err(err(path))?;
        let areas = body.split_evenly((1, panels.len()));
        for (area, (label, map)) in areas.iter().zip(panels) {
            let mut chart = ChartBuilder::on(area)
                .caption(label, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(55)
                // The outer cells whole: their centres are on the ranges' ends.
                .build_cartesian_2d(
                    y[0] - step / 2.0..y[1] + step / 2.0,
                    x[0] - step / 2.0..x[1] + step / 2.0,
                )
                .map_err(err(path))?;
            chart
                .configure_mesh()
                .x_desc("y (mm)")
                .y_desc("x (mm)")
                .disable_mesh()
                .draw()
                .map_err(err(path))?;
            let half = step / 2.0;
            let cells: Vec<(f64, f64, Option<f64>)> = map
                .iter()
                .enumerate()
                .flat_map(|(j, row)| {
                    row.iter()
                        .enumerate()
                        .map(move |(i, v)| (x[0] + i as f64 * step, y[0] + j as f64 * step, *v))
                })
                .collect();
            chart
                .draw_series(cells.iter().map(|(cx, cy, v)| {
                    let c = match v {
                        Some(v) if v.is_finite() => {
                            let f = (v / top).clamp(0.0, 1.0);
                            let gb = (255.0 * (1.0 - f)) as u8;
                            RGBColor(255, gb, gb)
                        }
                        _ => RGBColor(200, 200, 200),
                    };
                    Rectangle::new([(cy - half, cx - half), (cy + half, cx + half)], c.filled())
                }))
                .map_err(err(path))?;
            chart
                .draw_series(cells.iter().filter_map(|(cx, cy, v)| {
                    v.filter(|v| v.is_finite()).map(|v| {
                        EmptyElement::at((*cy, *cx))
                            + Text::new(
                                format!("{v:.1}"),
                                (-12, -7),
                                ("sans-serif", 13).into_font(),
                            )
                    })
                }))
                .map_err(err(path))?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png_size(path: &Path) -> (u32, u32) {
        let b = std::fs::read(path).unwrap();
        assert_eq!(&b[1..4], b"PNG");
        let be = |o: usize| u32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
        (be(16), be(20))
    }

    #[test]
    fn a_still_joint_spans_its_least_range_and_a_moving_one_its_own() {
        let still = LinePanel {
            min_span: 0.1,
            ..LinePanel::default()
        };
        let (a, b) = y_range(&still, &mut vec![0.5, 0.5003, 0.4998]);
        assert!(
            (b - a - 0.1).abs() < 1e-12 && (a + b) / 2.0 > 0.49,
            "{a} {b}"
        );
        let (a, b) = y_range(&still, &mut vec![0.0, 1.0]);
        assert!(a < 0.0 && b > 1.0 && b - a < 1.2, "{a} {b}");
    }

    #[test]
    fn each_figure_writes_a_png_of_its_size() {
        let dir = tempfile::tempdir().unwrap();
        let h = dir.path().join("h.png");
        histogram(&h, "errors", "mm", &[0.1, 0.2, 0.2, 0.5, f64::NAN], 10).unwrap();
        assert_eq!(png_size(&h), SIZE);
        let s = dir.path().join("s.png");
        let panels: Vec<(String, Vec<(f64, f64)>)> = (1..=6)
            .map(|j| {
                (
                    format!("q{j} (rad)"),
                    vec![(0.0, 1.0), (1.0, 2.0 * j as f64)],
                )
            })
            .collect();
        scatter_panels(&s, "error vs joint", "mm", &panels).unwrap();
        assert_eq!(png_size(&s), (SIZE.0 + 300, SIZE.1 + 100));
        let m = dir.path().join("m.png");
        let labels = vec!["red large".to_string(), "blue small".to_string()];
        matrix(
            &m,
            "confusion",
            &labels,
            &labels,
            &[vec![3.0, 0.0], vec![1.0, 4.0]],
        )
        .unwrap();
        let r = dir.path().join("r.png");
        bool_map(
            &r,
            "reach",
            [0.0, 100.0],
            [-50.0, 50.0],
            50.0,
            &[
                vec![true, false, true],
                vec![false, true, true],
                vec![true, true, false],
            ],
            &[(50.0, 0.0, "tag 1".into())],
        )
        .unwrap();
        assert!(png_size(&r).0 > 0);
        let v = dir.path().join("v.png");
        let before = vec![vec![Some(4.0), Some(6.5)], vec![None, Some(3.0)]];
        let after = vec![vec![Some(0.2), Some(0.4)], vec![None, Some(0.1)]];
        value_maps(
            &v,
            "error over the board",
            "mm",
            [100.0, 200.0],
            [-50.0, 50.0],
            100.0,
            &[("before".into(), before), ("after".into(), after)],
        )
        .unwrap();
        assert_eq!(png_size(&v), (2 * SIZE.0 * 6 / 10, SIZE.0 * 7 / 10));
        // The worst cell of the first panel is full red, the best of the second near white.
        let (_, _, rgb) = crate::camera::replay::read_rgb_png(&v).unwrap();
        let reds = rgb
            .chunks_exact(3)
            .filter(|p| p[0] == 255 && p[1] < 10 && p[2] < 10)
            .count();
        assert!(reds > 1000, "{reds} full-red pixels");
        assert!(value_maps(&v, "none", "mm", [0.0, 1.0], [0.0, 1.0], 1.0, &[]).is_err());
    }

    #[test]
    fn nothing_to_plot_is_an_error_that_names_the_figure() {
        let dir = tempfile::tempdir().unwrap();
        let e = histogram(&dir.path().join("x.png"), "FK error", "mm", &[f64::NAN], 5).unwrap_err();
        assert!(
            e.to_string().contains("FK error") && e.to_string().contains("no finite values"),
            "{e}"
        );
        let e = matrix(
            &dir.path().join("y.png"),
            "c",
            &["a".into()],
            &["b".into()],
            &[],
        )
        .unwrap_err();
        assert!(e.to_string().contains("0 rows of counts"), "{e}");
    }
}

/// One panel of [`line_panels`].
#[derive(Clone, Debug, Default)]
pub struct LinePanel {
    /// The y axis' label.
    pub y_label: String,
    /// The x axis' label.
    pub x_label: String,
    /// Lines: (name, points).
    pub series: Vec<(String, Vec<(f64, f64)>)>,
    /// y values outside `[lo, hi]` shaded (a joint's limits), if given.
    pub allowed: Option<(f64, f64)>,
    /// Vertical marks: (x, label; empty for none).
    pub marks: Vec<(f64, String)>,
    /// Points marked with a dot (waypoints reached).
    pub dots: Vec<(f64, f64)>,
    /// Points marked with a ring and a word beside it (a path's start, end, grasps).
    pub labelled: Vec<(f64, f64, String)>,
    /// Horizontal lines (a speed limit).
    pub levels: Vec<f64>,
    /// One unit on x is one on y (a path in mm).
    pub equal_axes: bool,
    /// The y axis spans at least this much, centred on the data (0: the data's own span): a
    /// joint held still is a flat line, not its 3e-4 rad of noise drawn as a square wave.
    pub min_span: f64,
}

/// Line colours, in order.
const LINE_COLOURS: [RGBColor; 6] = [
    RGBColor(40, 90, 200),
    RGBColor(210, 70, 50),
    RGBColor(40, 150, 70),
    RGBColor(150, 60, 170),
    RGBColor(220, 140, 20),
    RGBColor(20, 150, 160),
];

/// Panels of lines against x (2 columns when there are more than 2), written to `path`:
/// joint traces with their limits shaded and waypoints and cycles marked, paths, speeds.
pub fn line_panels(path: &Path, title: &str, panels: &[LinePanel]) -> Result<(), PlotError> {
    if panels.is_empty()
        || panels
            .iter()
            .all(|p| p.series.iter().all(|s| s.1.is_empty()))
    {
        return Err(PlotError::Data(format!("{title:?}: nothing to plot")));
    }
    let cols = if panels.len() > 2 { 2 } else { panels.len() };
    let rows = panels.len().div_ceil(cols);
    let size = (SIZE.0 + 500, (260 * rows as u32).max(SIZE.1));
    render(path, size, |root| {
        let root = root.titled(title, ("sans-serif", 24)).map_err(err(path))?;
        let areas: Vec<DrawingArea<BitMapBackend, Shift>> = root.split_evenly((rows, cols));
        for (p, area) in panels.iter().zip(&areas) {
            let pts: Vec<(f64, f64)> = p
                .series
                .iter()
                .flat_map(|s| s.1.iter().copied())
                .chain(p.dots.iter().copied())
                .chain(p.labelled.iter().map(|(x, y, _)| (*x, *y)))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            let xs: Vec<f64> = pts.iter().map(|q| q.0).collect();
            let mut ys: Vec<f64> = pts
                .iter()
                .map(|q| q.1)
                .chain(p.levels.iter().copied())
                .collect();
            let (mut x0, mut x1) = span(&xs);
            let (mut y0, mut y1) = y_range(p, &mut ys);
            if p.equal_axes {
                // The wider span sets both.
                let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
                let half = (x1 - x0).max(y1 - y0) / 2.0;
                (x0, x1, y0, y1) = (cx - half, cx + half, cy - half, cy + half);
            }
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .x_label_area_size(36)
                .y_label_area_size(64)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(err(path))?;
            chart
                .configure_mesh()
                .x_desc(p.x_label.as_str())
                .y_desc(p.y_label.as_str())
                .x_labels(6)
                .y_labels(5)
                .x_label_formatter(&|x| tick(*x, x1 - x0))
                .y_label_formatter(&|y| tick(*y, y1 - y0))
                .draw()
                .map_err(err(path))?;
            if let Some((lo, hi)) = p.allowed {
                let shade = RGBColor(240, 170, 170).mix(0.5).filled();
                if lo > y0 {
                    chart
                        .draw_series(std::iter::once(Rectangle::new([(x0, y0), (x1, lo)], shade)))
                        .map_err(err(path))?;
                }
                if hi < y1 {
                    chart
                        .draw_series(std::iter::once(Rectangle::new([(x0, hi), (x1, y1)], shade)))
                        .map_err(err(path))?;
                }
            }
            for l in &p.levels {
                chart
                    .draw_series(LineSeries::new([(x0, *l), (x1, *l)], RGBColor(200, 60, 60)))
                    .map_err(err(path))?;
            }
            for (x, label) in &p.marks {
                chart
                    .draw_series(DashedLineSeries::new(
                        [(*x, y0), (*x, y1)],
                        4,
                        4,
                        RGBColor(120, 120, 120).into(),
                    ))
                    .map_err(err(path))?;
                if !label.is_empty() {
                    chart
                        .draw_series(std::iter::once(Text::new(
                            label.clone(),
                            (*x, y1),
                            ("sans-serif", 12).into_font(),
                        )))
                        .map_err(err(path))?;
                }
            }
            for (i, (name, pts)) in p.series.iter().enumerate() {
                let colour = LINE_COLOURS[i % LINE_COLOURS.len()];
                let line = chart
                    .draw_series(LineSeries::new(
                        pts.iter()
                            .copied()
                            .filter(|(x, y)| x.is_finite() && y.is_finite()),
                        colour.stroke_width(2),
                    ))
                    .map_err(err(path))?;
                if !name.is_empty() {
                    line.label(name.as_str()).legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                    });
                }
            }
            if !p.dots.is_empty() {
                chart
                    .draw_series(
                        p.dots
                            .iter()
                            .map(|(x, y)| Circle::new((*x, *y), 3, BLACK.filled())),
                    )
                    .map_err(err(path))?;
            }
            if !p.labelled.is_empty() {
                let ring = RGBColor(200, 40, 40);
                chart
                    .draw_series(p.labelled.iter().map(|(x, y, what)| {
                        EmptyElement::at((*x, *y))
                            + Circle::new((0, 0), 5, ring.stroke_width(2))
                            + Text::new(what.clone(), (7, -14), ("sans-serif", 14).into_font())
                    }))
                    .map_err(err(path))?;
            }
            if p.series.iter().filter(|s| !s.0.is_empty()).count() > 1 {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(err(path))?;
            }
        }
        Ok(())
    })
}

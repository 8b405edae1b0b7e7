//! A terminal's screen as a picture: a grid of cells, each a character in a foreground colour
//! on a background colour, drawn into a PNG with the report's font (the book's dashboard
//! picture, `armlab docs`). The half blocks the camera preview is made of are drawn as two
//! rectangles, so the preview looks as it does in a terminal.

use super::plot::{PlotError, font};
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;

/// Width and height of one cell (px).
pub const CELL_PX: (u32, u32) = (9, 18);

/// One cell of the screen: its character and colours (RGB).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// The character shown (a space for none).
    pub ch: char,
    /// Its colour.
    pub fg: [u8; 3],
    /// The cell's background.
    pub bg: [u8; 3],
}

/// Draws `cells` (`cols` a row, row after row) as a PNG at `path`.
pub fn screen_png(path: &Path, cols: usize, cells: &[Cell]) -> Result<(), PlotError> {
    if cols == 0 || cells.is_empty() || !cells.len().is_multiple_of(cols) {
        return Err(PlotError::Data(format!(
            "a screen of {} cells is not whole rows of {cols}",
            cells.len()
        )));
    }
    font();
    let rows = cells.len() / cols;
    let (cw, ch) = CELL_PX;
    let size = (cols as u32 * cw, rows as u32 * ch);
    let mut buf = vec![0u8; size.0 as usize * size.1 as usize * 3];
    let failed = |e: &dyn std::fmt::Display| PlotError::Output {
        what: "drawing",
        path: path.display().to_string(),
        message: e.to_string(),
    };
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        // DejaVu Sans Mono advances 0.6 em a character: the cell's width is one advance.
        let style = ("monospace", cw as f64 / 0.6, FontStyle::Normal).into_font();
        for (i, c) in cells.iter().enumerate() {
            let x = (i % cols) as i32 * cw as i32;
            let y = (i / cols) as i32 * ch as i32;
            let rect = |y0: i32, y1: i32, rgb: [u8; 3]| {
                Rectangle::new(
                    [(x, y0), (x + cw as i32, y1)],
                    RGBColor(rgb[0], rgb[1], rgb[2]).filled(),
                )
            };
            let half = y + ch as i32 / 2;
            let (top, bottom) = match c.ch {
                '▀' => (c.fg, c.bg),
                '▄' => (c.bg, c.fg),
                '█' => (c.fg, c.fg),
                _ => (c.bg, c.bg),
            };
            root.draw(&rect(y, half, top)).map_err(|e| failed(&e))?;
            root.draw(&rect(half, y + ch as i32, bottom))
                .map_err(|e| failed(&e))?;
            if !matches!(c.ch, ' ' | '▀' | '▄' | '█') {
                let fg = RGBColor(c.fg[0], c.fg[1], c.fg[2]);
                root.draw(&Text::new(
                    c.ch.to_string(),
                    (x, y + 2),
                    style.clone().color(&fg),
                ))
                .map_err(|e| failed(&e))?;
            }
        }
        root.present().map_err(|e| failed(&e))?;
    }
    crate::camera::replay::save_rgb_png(path, &buf, size.1 as usize).map_err(|e| {
        PlotError::Output {
            what: "writing",
            path: path.display().to_string(),
            message: e.to_string(),
        }
    })
}

//! The dashboard as a picture: drawn by the same [`super::draw::draw`] into an off-screen
//! terminal of a given size, then each cell painted with its colours (the book's picture of the
//! station, `armlab docs`).

use super::UiState;
use crate::report::picture::{Cell, screen_png};
use crate::report::plot::PlotError;
use crate::runtime::snapshot::Snapshot;
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use ratatui::style::Color;
use std::path::Path;

/// The colours a terminal shows when a cell says none (a dark theme's).
const DEFAULT_FG: [u8; 3] = [0xd0, 0xd0, 0xd0];
const DEFAULT_BG: [u8; 3] = [0x16, 0x18, 0x1c];

/// Draws the dashboard for `snap` and `ui` on a `cols` × `rows` screen into the PNG at `path`.
pub fn dashboard_png(
    snap: &Snapshot,
    ui: &UiState,
    (cols, rows): (u16, u16),
    path: &Path,
) -> Result<(), PlotError> {
    let drawing = |e: std::convert::Infallible| PlotError::Output {
        what: "drawing",
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut terminal = Terminal::new(TestBackend::new(cols, rows)).map_err(drawing)?;
    terminal
        .draw(|f| super::draw::draw(f, snap, ui))
        .map_err(drawing)?;
    let buffer = terminal.backend().buffer();
    let mut cells = Vec::with_capacity(cols as usize * rows as usize);
    for y in 0..rows {
        for x in 0..cols {
            let c = &buffer[(x, y)];
            let (mut fg, mut bg) = (rgb(c.fg, DEFAULT_FG), rgb(c.bg, DEFAULT_BG));
            if c.modifier.contains(ratatui::style::Modifier::REVERSED) {
                std::mem::swap(&mut fg, &mut bg);
            }
            cells.push(Cell {
                ch: c.symbol().chars().next().unwrap_or(' '),
                fg,
                bg,
            });
        }
    }
    screen_png(path, cols as usize, &cells)
}

/// A terminal colour as RGB: the 16 named ones as xterm shows them, the 256-colour cube and
/// grey ramp by their formula, `Reset` as `default`.
fn rgb(c: Color, default: [u8; 3]) -> [u8; 3] {
    const NAMED: [[u8; 3]; 16] = [
        [0, 0, 0],
        [205, 0, 0],
        [0, 205, 0],
        [205, 205, 0],
        [0, 0, 238],
        [205, 0, 205],
        [0, 205, 205],
        [229, 229, 229],
        [127, 127, 127],
        [255, 0, 0],
        [0, 255, 0],
        [255, 255, 0],
        [92, 92, 255],
        [255, 0, 255],
        [0, 255, 255],
        [255, 255, 255],
    ];
    let indexed = |i: u8| -> [u8; 3] {
        match i {
            0..=15 => NAMED[i as usize],
            16..=231 => {
                let i = i - 16;
                let level = |v: u8| if v == 0 { 0 } else { 55 + v * 40 };
                [level(i / 36), level((i / 6) % 6), level(i % 6)]
            }
            _ => {
                let g = 8 + (i - 232) * 10;
                [g, g, g]
            }
        }
    };
    match c {
        Color::Reset => default,
        Color::Black => NAMED[0],
        Color::Red => NAMED[1],
        Color::Green => NAMED[2],
        Color::Yellow => NAMED[3],
        Color::Blue => NAMED[4],
        Color::Magenta => NAMED[5],
        Color::Cyan => NAMED[6],
        Color::Gray => NAMED[7],
        Color::DarkGray => NAMED[8],
        Color::LightRed => NAMED[9],
        Color::LightGreen => NAMED[10],
        Color::LightYellow => NAMED[11],
        Color::LightBlue => NAMED[12],
        Color::LightMagenta => NAMED[13],
        Color::LightCyan => NAMED[14],
        Color::White => NAMED[15],
        Color::Indexed(i) => indexed(i),
        Color::Rgb(r, g, b) => [r, g, b],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn terminal_colours_map_as_xterm_shows_them() {
        assert_eq!(rgb(Color::Reset, [1, 2, 3]), [1, 2, 3]);
        assert_eq!(rgb(Color::Indexed(16), [0; 3]), [0, 0, 0]);
        assert_eq!(rgb(Color::Indexed(231), [0; 3]), [255, 255, 255]);
        assert_eq!(rgb(Color::Indexed(196), [0; 3]), [255, 0, 0]);
        assert_eq!(rgb(Color::Indexed(232), [0; 3]), [8, 8, 8]);
        assert_eq!(rgb(Color::Rgb(1, 2, 3), [0; 3]), [1, 2, 3]);
    }
}

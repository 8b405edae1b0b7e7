//! The board's white near each pixel: what a face's brightness is measured against, so that a
//! colour class can ask for a paint as bright as its own (a brown cube has orange's hue at half
//! orange's value) whatever the exposure, and near the face, whatever the light's gradient
//! across the board.

use super::pixels::hsv;

/// The side of the cells the board's white is measured in (px).
const CELL_PX: usize = 64;

/// Every how many pixels (in each direction) the board is sampled.
const STEP: usize = 4;

/// Board pixels are at most this much more saturated (HSV saturation, 0–255) than the board's
/// median: its paper and the tags' white, not a coloured card lying on it. Measured against
/// the board's own median because a warm light saturates the paper too (a beige board under a
/// warm white balance is at 112 where it is at 50 under a neutral one).
const BOARD_SATURATION_ABOVE: f64 = 40.0;

/// The least samples a cell needs for a white of its own.
const LEAST_SAMPLES: usize = 8;

/// The board's white per cell of the image (HSV value, 0–255).
pub(super) struct BoardWhite {
    cells: Vec<f64>,
    cols: usize,
    width: usize,
}

impl BoardWhite {
    /// Measured on the pixels of `rgb` (`width` × `height`) whose `heights` put them on the
    /// board (below `board_mm`) and that are no more saturated than the board mostly is: per
    /// cell the 90th percentile of their value (the board's paper, not its grid lines or a
    /// shadow); a cell with too few (under the blocks) takes the whole board's.
    pub(super) fn measure(
        rgb: &[u8],
        heights: &[f32],
        (width, height): (usize, usize),
        board_mm: f32,
    ) -> BoardWhite {
        let cols = width.div_ceil(CELL_PX).max(1);
        let rows = height.div_ceil(CELL_PX).max(1);
        // (cell, saturation, value) of every sampled pixel on the board: a height near zero
        // (NaN, no depth, is not).
        let mut board: Vec<(usize, f64, f64)> = Vec::new();
        for v in (0..height).step_by(STEP) {
            for u in (0..width).step_by(STEP) {
                let i = v * width + u;
                if heights[i].abs() < board_mm {
                    let (_, s, val) = hsv(&rgb[3 * i..3 * i + 3]);
                    board.push(((v / CELL_PX) * cols + u / CELL_PX, s, val));
                }
            }
        }
        let mut sats: Vec<f64> = board.iter().map(|b| b.1).collect();
        sats.sort_by(f64::total_cmp);
        let most = sats.get(sats.len() / 2).copied().unwrap_or(0.0) + BOARD_SATURATION_ABOVE;
        let mut samples: Vec<Vec<f64>> = vec![Vec::new(); cols * rows];
        for (cell, _, val) in board.into_iter().filter(|b| b.1 <= most) {
            samples[cell].push(val);
        }
        let high = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() * 9 / 10).copied()
        };
        let mut all: Vec<f64> = samples.iter().flatten().copied().collect();
        let whole = high(&mut all).unwrap_or(255.0);
        let cells = samples
            .iter_mut()
            .map(|s| {
                if s.len() >= LEAST_SAMPLES {
                    high(s).unwrap_or(whole)
                } else {
                    whole
                }
            })
            .collect();
        BoardWhite { cells, cols, width }
    }

    /// The board's white near pixel `i` (its cell's).
    pub(super) fn at(&self, i: usize) -> f64 {
        let (u, v) = (i % self.width.max(1), i / self.width.max(1));
        self.cells
            .get((v / CELL_PX) * self.cols + u / CELL_PX)
            .copied()
            .unwrap_or(255.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_white_follows_a_gradient_and_skips_what_is_not_board() {
        let (w, h) = (256usize, 128usize);
        let mut rgb = vec![0u8; w * h * 3];
        let mut heights = vec![0f32; w * h];
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                // A beige board brightening to the right, a grid line every 32 px, and a
                // saturated raised block in the middle.
                let g = (150 + u * 60 / w) as u8;
                let px = if u % 32 == 0 {
                    [60, 60, 60]
                } else if (100..160).contains(&u) && (40..90).contains(&v) {
                    heights[i] = 38.0;
                    [235, 120, 25]
                } else {
                    [g, g - 10, g - 40]
                };
                rgb[3 * i..3 * i + 3].copy_from_slice(&px);
            }
        }
        let white = BoardWhite::measure(&rgb, &heights, (w, h), 5.0);
        let left = white.at(10);
        let right = white.at(250);
        assert!(
            (left - 163.0).abs() < 4.0 && (right - 208.0).abs() < 4.0,
            "{left} {right}"
        );
        // Under the block: its cell's board pixels around it.
        assert!(white.at(64 * w + 128) > 170.0);
    }
}

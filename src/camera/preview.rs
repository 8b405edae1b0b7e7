//! A camera frame's thumbnail: the dashboard's half-block picture and a session's replayed one,
//! made once per frame by the camera's thread.

use serde::{Deserialize, Serialize};

/// A small copy of the last camera frame for the dashboard's half-block preview.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Preview {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// RGB, row-major.
    pub rgb: Vec<u8>,
}

/// Preview width (px); the height keeps the frame's aspect.
pub const PREVIEW_WIDTH: usize = 96;

impl Preview {
    /// A box-filtered copy of an RGB image, `PREVIEW_WIDTH` wide.
    pub fn of(rgb: &[u8], width: usize, height: usize) -> Preview {
        let w = PREVIEW_WIDTH.min(width.max(1));
        let h = ((height * w) / width.max(1)).max(1);
        let mut out = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let (x0, x1) = (x * width / w, ((x + 1) * width / w).max(x * width / w + 1));
                let (y0, y1) = (
                    y * height / h,
                    ((y + 1) * height / h).max(y * height / h + 1),
                );
                let mut acc = [0u32; 3];
                for yy in y0..y1 {
                    for xx in x0..x1 {
                        let i = (yy * width + xx) * 3;
                        for c in 0..3 {
                            acc[c] += rgb[i + c] as u32;
                        }
                    }
                }
                let n = ((x1 - x0) * (y1 - y0)) as u32;
                for c in 0..3 {
                    out[(y * w + x) * 3 + c] = (acc[c] / n) as u8;
                }
            }
        }
        Preview {
            width: w,
            height: h,
            rgb: out,
        }
    }
}

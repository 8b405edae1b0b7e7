//! Overlays drawn (OpenCV) on a copy of the frame: tags (outline, centre, id), detected blocks,
//! the projected board grid; and the board plane's height-error map.

use super::error::VisionError;
use crate::vision::tags::TagDetection;
use opencv::core::{Mat, Point, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

/// A copy of an RGB image (`height` rows) to draw on.
fn canvas(rgb: &[u8], height: usize) -> Result<Mat, VisionError> {
    Mat::from_slice(rgb)
        .and_then(|m| m.reshape(3, height as i32).and_then(|m| m.try_clone()))
        .map_err(VisionError::from)
}

/// The drawn canvas back as RGB bytes, checked against the image's size.
fn into_rgb(img: &Mat, width: usize, height: usize) -> Result<Vec<u8>, VisionError> {
    let bytes = img.data_bytes()?;
    if bytes.len() != width * height * 3 {
        return Err(VisionError::Input("overlay size mismatch".into()));
    }
    Ok(bytes.to_vec())
}

/// A copy of `rgb` (`width × height`) with every tag drawn on it.
pub fn draw_tags(
    rgb: &[u8],
    width: usize,
    height: usize,
    tags: &[TagDetection],
) -> Result<Vec<u8>, VisionError> {
    let mut img = canvas(rgb, height)?;
    let green = Scalar::new(40.0, 220.0, 40.0, 0.0);
    let red = Scalar::new(230.0, 40.0, 40.0, 0.0);
    let p = |c: [f64; 2]| Point::new(c[0].round() as i32, c[1].round() as i32);
    for t in tags {
        for k in 0..4 {
            imgproc::line(
                &mut img,
                p(t.corners[k]),
                p(t.corners[(k + 1) % 4]),
                green,
                1,
                imgproc::LINE_AA,
                0,
            )?;
        }
        imgproc::circle(&mut img, p(t.centre), 2, red, -1, imgproc::LINE_AA, 0)?;
        let at = Point::new(t.centre[0] as i32 + 8, t.centre[1] as i32 - 8);
        imgproc::put_text(
            &mut img,
            &format!("{}", t.id),
            at,
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.6,
            red,
            2,
            imgproc::LINE_AA,
            false,
        )?;
    }
    into_rgb(&img, width, height)
}

/// The frame with each detection's outline and label drawn on a copy: blocks in green with
/// colour, size and level; covered blocks in yellow; distractors in red.
pub fn draw_blocks(
    rgb: &[u8],
    width: usize,
    height: usize,
    blocks: &[crate::vision::blocks::BlockDetection],
) -> Result<Vec<u8>, VisionError> {
    let mut img = canvas(rgb, height)?;
    for b in blocks {
        let colour = if b.distractor.is_some() {
            Scalar::new(230.0, 40.0, 40.0, 0.0)
        } else if b.covered {
            Scalar::new(230.0, 220.0, 40.0, 0.0)
        } else {
            Scalar::new(40.0, 230.0, 40.0, 0.0)
        };
        let p = |c: [f64; 2]| Point::new(c[0].round() as i32, c[1].round() as i32);
        let n = b.outline_px.len();
        for k in 0..n {
            imgproc::line(
                &mut img,
                p(b.outline_px[k]),
                p(b.outline_px[(k + 1) % n]),
                colour,
                1,
                imgproc::LINE_AA,
                0,
            )?;
        }
        let label = match &b.distractor {
            Some(_) => format!("{} ?", b.colour),
            None => format!("{} {} L{}", b.colour, b.size, b.level),
        };
        if let Some(first) = b
            .outline_px
            .iter()
            .fold(None::<[f64; 2]>, |acc, c| match acc {
                Some(a) if a[1] <= c[1] => Some(a),
                _ => Some(*c),
            })
        {
            imgproc::put_text(
                &mut img,
                &label,
                Point::new(first[0] as i32 - 20, first[1] as i32 - 6),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.4,
                colour,
                1,
                imgproc::LINE_AA,
                false,
            )?;
        }
    }
    into_rgb(&img, width, height)
}

/// Writes the annotated frame to `path` and the detector's masks beside it
/// (`NAME_masks.png`: raised pixels in their colour class, white if unclassified, dark red
/// where there is no depth).
pub fn save_block_debug(
    path: &std::path::Path,
    frame: &crate::camera::Frame,
    blocks: &[crate::vision::blocks::BlockDetection],
    masks: &[u8],
) -> Result<(), VisionError> {
    let annotated = draw_blocks(&frame.rgb, frame.width, frame.height, blocks)?;
    crate::camera::replay::save_rgb_png(path, &annotated, frame.height)
        .map_err(|e| VisionError::File(e.to_string()))?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("debug")
        .to_string();
    let masks_path = path.with_file_name(format!("{stem}_masks.png"));
    crate::camera::replay::save_rgb_png(&masks_path, masks, frame.height)
        .map_err(|e| VisionError::File(e.to_string()))
}

/// The board's grid intersections projected through the calibration, drawn as crosses on a copy
/// of the frame (lab Task 2.8a: how well the calibration puts the world on the image).
pub fn draw_grid(
    frame: &crate::camera::Frame,
    pose: &crate::camera::model::CameraPose,
    board: &crate::config::workcell::Board,
) -> Result<Vec<u8>, VisionError> {
    let mut img = canvas(&frame.rgb, frame.height)?;
    let colour = Scalar::new(255.0, 0.0, 255.0, 0.0);
    let mut x = (board.x[0] / board.grid).ceil() * board.grid;
    while x <= board.x[1] {
        let mut y = (board.y[0] / board.grid).ceil() * board.grid;
        while y <= board.y[1] {
            if let Some((u, v, _)) = crate::camera::model::project(
                &frame.intrinsics,
                pose,
                &nalgebra::Vector3::new(x, y, 0.0),
            ) {
                let (u, v) = (u.round() as i32, v.round() as i32);
                for (a, b) in [((u - 4, v), (u + 4, v)), ((u, v - 4), (u, v + 4))] {
                    imgproc::line(
                        &mut img,
                        Point::new(a.0, a.1),
                        Point::new(b.0, b.1),
                        colour,
                        1,
                        imgproc::LINE_8,
                        0,
                    )?;
                }
            }
            y += board.grid;
        }
        x += board.grid;
    }
    into_rgb(&img, frame.width, frame.height)
}

/// The board plane's height error as a heat map (lab Task 2.8b): the mean height of each 8 × 8
/// pixel cell on the board (sensor noise averaged out, the bias's shape left), blue below, white
/// at 0, red above, saturating at ±`range` mm; grey off the board, where something stands on
/// it, or where there is no depth.
pub fn board_z_map(
    frame: &crate::camera::Frame,
    pose: &crate::camera::model::CameraPose,
    corr: Option<&crate::vision::geometry::DepthCorrection>,
    board: &crate::config::workcell::Board,
    range: f64,
) -> Vec<u8> {
    const CELL: usize = 8;
    let h = crate::vision::blocks::heights(frame, pose, corr);
    let (w, ht) = (frame.width, frame.height);
    let mut out = vec![90u8; w * ht * 3];
    let c2w = pose.camera_to_world();
    for cy in (0..ht).step_by(CELL) {
        for cx in (0..w).step_by(CELL) {
            // Is the cell's centre on the board?
            let (u, v) = ((cx + CELL / 2) as f64, (cy + CELL / 2) as f64);
            let d = c2w.r * frame.intrinsics.ray(u, v);
            if d.z >= 0.0 {
                continue;
            }
            let p = c2w.p + d * (-c2w.p.z / d.z);
            if p.x < board.x[0] || p.x > board.x[1] || p.y < board.y[0] || p.y > board.y[1] {
                continue;
            }
            let (mut sum, mut n) = (0.0, 0usize);
            for y in cy..(cy + CELL).min(ht) {
                for x in cx..(cx + CELL).min(w) {
                    let z = h[y * w + x] as f64;
                    // Blocks and holes are not the board.
                    if z.is_finite() && z.abs() < 10.0 {
                        sum += z;
                        n += 1;
                    }
                }
            }
            if n < CELL * CELL / 2 {
                continue;
            }
            let t = (sum / n as f64 / range.max(1e-9)).clamp(-1.0, 1.0);
            let fade = (255.0 * (1.0 - t.abs())) as u8;
            let px = if t >= 0.0 {
                [255, fade, fade]
            } else {
                [fade, fade, 255]
            };
            for y in cy..(cy + CELL).min(ht) {
                for x in cx..(cx + CELL).min(w) {
                    out[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&px);
                }
            }
        }
    }
    out
}

//! Tag overlay: outline from the corners, a centre marker and the id, drawn (OpenCV) on a copy
//! of the frame.

use crate::vision::tags::TagDetection;
use opencv::core::{Mat, Point, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

/// A copy of `rgb` (`width × height`) with every tag drawn on it.
pub fn draw_tags(
    rgb: &[u8],
    width: usize,
    height: usize,
    tags: &[TagDetection],
) -> Result<Vec<u8>, String> {
    let cv = |e: opencv::Error| format!("OpenCV: {e}");
    let m = Mat::from_slice(rgb).map_err(cv)?;
    let m = m.reshape(3, height as i32).map_err(cv)?;
    let mut img = m.try_clone().map_err(cv)?;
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
            )
            .map_err(cv)?;
        }
        imgproc::circle(&mut img, p(t.centre), 2, red, -1, imgproc::LINE_AA, 0).map_err(cv)?;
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
        )
        .map_err(cv)?;
    }
    let bytes = img.data_bytes().map_err(cv)?;
    if bytes.len() != width * height * 3 {
        return Err("overlay size mismatch".into());
    }
    Ok(bytes.to_vec())
}

/// The frame with each detection's outline and label drawn on a copy: blocks in green with
/// colour, size and level; covered blocks in yellow; distractors in red.
pub fn draw_blocks(
    rgb: &[u8],
    width: usize,
    height: usize,
    blocks: &[crate::vision::blocks::BlockDetection],
) -> Result<Vec<u8>, String> {
    let cv = |e: opencv::Error| format!("OpenCV: {e}");
    let m = Mat::from_slice(rgb).map_err(cv)?;
    let m = m.reshape(3, height as i32).map_err(cv)?;
    let mut img = m.try_clone().map_err(cv)?;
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
            )
            .map_err(cv)?;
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
            )
            .map_err(cv)?;
        }
    }
    let bytes = img.data_bytes().map_err(cv)?;
    if bytes.len() != width * height * 3 {
        return Err("overlay size mismatch".into());
    }
    Ok(bytes.to_vec())
}

/// Writes the annotated frame to `path` and the detector's masks beside it
/// (`NAME_masks.png`: raised pixels in their colour class, white if unclassified, dark red
/// where there is no depth).
pub fn save_block_debug(
    path: &std::path::Path,
    frame: &crate::camera::Frame,
    blocks: &[crate::vision::blocks::BlockDetection],
    masks: &[u8],
) -> Result<(), String> {
    let annotated = draw_blocks(&frame.rgb, frame.width, frame.height, blocks)?;
    crate::camera::replay::save_rgb_png(path, &annotated, frame.height)
        .map_err(|e| e.to_string())?;
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("debug")
        .to_string();
    let masks_path = path.with_file_name(format!("{stem}_masks.png"));
    crate::camera::replay::save_rgb_png(&masks_path, masks, frame.height).map_err(|e| e.to_string())
}

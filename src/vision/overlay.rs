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

//! Depth mapped onto the colour image, with the colour lens's distortion.
//!
//! librealsense's align block would do this, but the build every station links (2.56, x86
//! with SSE) projects onto colour as if the colour lens had no Brown–Conrady distortion, the
//! model the L515's colour stream reports: measured on a recording of the simulated workcell,
//! its aligned depth lands 1–2 px from where the colour camera sees the point a third of the
//! way to the image's edge, more towards the corners, enough to round off a cube's outline
//! (one of five blocks was lost on one layout). This does the same forward mapping through
//! armlab's own lens model, for a live camera and a recording alike: each depth pixel's
//! footprint (its corners carried into the colour image) gives its depth to the colour pixels
//! whose centres it holds, the nearest depth winning where footprints overlap (an edge seen
//! from the two sensors). librealsense fills every pixel a footprint touches instead, which
//! grows near surfaces by up to a pixel at their edges.

use crate::camera::model::Intrinsics;
use crate::kin::Frame;

/// A depth image's mapping onto a colour image.
pub struct DepthToColour {
    colour: Intrinsics,
    depth_size: (usize, usize),
    /// Depth → colour (mm).
    d2c: Frame,
    /// The depth lens's rays (z = 1) through the corners of its pixels, (w + 1) × (h + 1).
    corners: Vec<[f64; 2]>,
}

impl DepthToColour {
    /// The mapping of `depth`'s image (its own lens, distortion included) onto `colour`'s, the
    /// depth sensor sitting at `depth_to_colour` (`p_colour = R·p_depth + t`, mm).
    pub fn new(depth: &Intrinsics, colour: &Intrinsics, depth_to_colour: Frame) -> DepthToColour {
        let (w, h) = (depth.width as usize, depth.height as usize);
        let mut corners = Vec::with_capacity((w + 1) * (h + 1));
        for y in 0..=h {
            for x in 0..=w {
                // Pixel centres at integers: a pixel's corners at ±0.5.
                let r = depth.ray(x as f64 - 0.5, y as f64 - 0.5);
                corners.push([r.x, r.y]);
            }
        }
        DepthToColour {
            colour: *colour,
            depth_size: (w, h),
            d2c: depth_to_colour,
            corners,
        }
    }

    /// The colour pixel (u, v) and colour-camera z (mm) of the depth lens's corner ray `c` at
    /// depth-sensor z `z`.
    fn to_colour(&self, c: [f64; 2], z: f64) -> Option<(f64, f64, f64)> {
        let p = self.d2c.r * nalgebra::Vector3::new(c[0] * z, c[1] * z, z) + self.d2c.p;
        if p.z <= 1e-6 {
            return None;
        }
        let (u, v) = self.colour.pixel(p.x / p.z, p.y / p.z);
        Some((u, v, p.z))
    }

    /// `depth` (counts of `scale` mm, the depth sensor's z) as counts of the colour camera's z at
    /// each colour pixel; 0 where the depth sensor saw nothing there.
    pub fn align(&self, depth: &[u16], scale: f64) -> Vec<u16> {
        let (cw, ch) = (self.colour.width as usize, self.colour.height as usize);
        let mut out = vec![u16::MAX; cw * ch];
        let (w, h) = self.depth_size;
        if depth.len() != w * h || !(scale.is_finite() && scale > 0.0) {
            return vec![0; cw * ch];
        }
        // The colour pixels whose centres (at integers) lie in [a, b): none when the footprint
        // falls between two centres, which only a depth image finer than the colour's allows.
        // The footprint's box is taken from two opposite corners, which a slight rotation between
        // the sensors leaves a hair short of the other two: widened by SEAM px so neighbouring
        // footprints on one surface leave no pixel between them.
        const SEAM: f64 = 0.1;
        let centres = |a: f64, b: f64, n: usize| -> Option<(usize, usize)> {
            let first = (a - SEAM).ceil().max(0.0);
            let last = ((b + SEAM).ceil() - 1.0).min(n as f64 - 1.0);
            (first <= last).then_some((first as usize, last as usize))
        };
        for y in 0..h {
            for x in 0..w {
                let count = depth[y * w + x];
                if count == 0 {
                    continue;
                }
                let z = count as f64 * scale;
                let (Some(a), Some(b)) = (
                    self.to_colour(self.corners[y * (w + 1) + x], z),
                    self.to_colour(self.corners[(y + 1) * (w + 1) + x + 1], z),
                ) else {
                    continue;
                };
                let zc = ((a.2 + b.2) / 2.0 / scale).round();
                if !(1.0..65535.0).contains(&zc) {
                    continue;
                }
                let zc = zc as u16;
                let (Some((u0, u1)), Some((v0, v1))) = (
                    centres(a.0.min(b.0), a.0.max(b.0), cw),
                    centres(a.1.min(b.1), a.1.max(b.1), ch),
                ) else {
                    continue;
                };
                for v in v0..=v1 {
                    for px in &mut out[v * cw + u0..=v * cw + u1] {
                        *px = (*px).min(zc);
                    }
                }
            }
        }
        for px in &mut out {
            if *px == u16::MAX {
                *px = 0;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn lens(w: u32, h: u32, f: f64, dist: [f64; 5]) -> Intrinsics {
        Intrinsics {
            width: w,
            height: h,
            fx: f,
            fy: f,
            cx: w as f64 / 2.0 - 0.5,
            cy: h as f64 / 2.0 - 0.5,
            dist,
        }
    }

    /// A plane facing the cameras at 1 m: every colour pixel it covers gets the colour
    /// camera's z of it, and the distortion moves where, not what.
    #[test]
    fn a_plane_maps_to_its_colour_z_through_a_distorted_lens() {
        let depth = lens(320, 240, 300.0, [0.0; 5]);
        let colour = lens(640, 480, 600.0, [0.13, -0.25, 0.005, 0.008, 0.0]);
        // The depth sensor 14 mm along the colour camera's y and 4 mm behind it.
        let d2c = Frame::new(nalgebra::Matrix3::identity(), Vector3::new(0.0, 14.0, -4.0));
        let map = DepthToColour::new(&depth, &colour, d2c);
        let plane = vec![4000u16; 320 * 240]; // 1000 mm at 0.25 mm a count
        let out = map.align(&plane, 0.25);
        let centre = out[240 * 640 + 320];
        assert_eq!(centre, 3984, "the colour camera's z: 1000 − 4 mm");
        let covered = out.iter().filter(|&&c| c != 0).count();
        assert!(covered > 640 * 480 * 9 / 10, "{covered}");
        assert!(out.iter().all(|&c| c == 0 || c == 3984));
    }

    /// A point seen by the depth sensor lands on the colour pixel its own projection through
    /// the distorted lens gives, also near the corners where distortion is largest.
    #[test]
    fn a_near_patch_lands_where_the_colour_lens_sees_it() {
        let depth = lens(320, 240, 300.0, [0.0; 5]);
        let colour = lens(640, 480, 600.0, [0.13, -0.25, 0.005, 0.008, 0.0]);
        let d2c = Frame::new(
            crate::kin::pose::matrix_from_rpy(0.005, 0.002, 0.008),
            Vector3::new(-0.3, 14.1, -3.7),
        );
        let map = DepthToColour::new(&depth, &colour, d2c);
        for (px, py) in [(160usize, 120usize), (30, 25), (290, 215)] {
            // One depth pixel at 600 mm on a floor at 1000 mm.
            let mut img = vec![4000u16; 320 * 240];
            img[py * 320 + px] = 2400;
            let out = map.align(&img, 0.25);
            let r = depth.ray(px as f64, py as f64) * 600.0;
            let p = d2c.r * r + d2c.p;
            let (u, v) = colour.pixel(p.x / p.z, p.y / p.z);
            let (u, v) = (u.round() as usize, v.round() as usize);
            let want = (p.z / 0.25).round() as u16;
            assert_eq!(
                out[v * 640 + u],
                want,
                "depth pixel ({px}, {py}) at colour ({u}, {v})"
            );
        }
    }

    #[test]
    fn a_wrong_sized_image_gives_no_depth_rather_than_a_panic() {
        let k = lens(64, 48, 60.0, [0.0; 5]);
        let map = DepthToColour::new(&k, &k, Frame::IDENTITY);
        assert!(map.align(&[1, 2, 3], 1.0).iter().all(|&c| c == 0));
        assert!(
            map.align(&vec![100; 64 * 48], f64::NAN)
                .iter()
                .all(|&c| c == 0)
        );
    }
}

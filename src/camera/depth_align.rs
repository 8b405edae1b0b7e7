//! Depth mapped onto the colour image, with the colour lens's distortion: how the RealSense
//! backend aligns depth from its own sensor (`--features realsense`).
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
    /// Depth → colour translation (mm).
    t: [f64; 3],
    /// Per depth pixel: the ray through its centre (z = 1 in the depth lens) turned into the
    /// colour camera's axes (a point at depth z is z·ray + t there), and the half-extents (px)
    /// of its footprint in the colour image.
    pixels: Vec<PixelMap>,
}

/// One depth pixel's mapping (f32: a hundred-thousandth of a pixel, half the memory to stream).
#[derive(Clone, Copy)]
struct PixelMap {
    ray: [f32; 3],
    half: [f32; 2],
}

/// Where a footprint's half-extents are measured (mm). A footprint's size in the colour image
/// barely depends on depth (by the sensors' 4 mm offset along the view: 0.4 % at 1 m, under a
/// hundredth of a pixel); where it lands does, and that is computed at each pixel's own depth.
const FOOTPRINT_DEPTH_MM: f64 = 1000.0;

/// Added to a footprint's half-extents (px): the box around the centre stands for a slightly
/// turned, slightly uneven quadrilateral, and neighbouring footprints on one surface must leave
/// no colour pixel between them.
const SEAM_PX: f64 = 0.1;

/// The largest half-extent of a footprint (px).
const MAX_HALF_PX: f64 = 32.0;

impl DepthToColour {
    /// The mapping of `depth`'s image (its own lens, distortion included) onto `colour`'s, the
    /// depth sensor sitting at `depth_to_colour` (`p_colour = R·p_depth + t`, mm).
    pub fn new(depth: &Intrinsics, colour: &Intrinsics, depth_to_colour: Frame) -> DepthToColour {
        let (w, h) = (depth.width as usize, depth.height as usize);
        let r = depth_to_colour.r;
        let t = depth_to_colour.p;
        let at = |u: f64, v: f64| -> Option<(f64, f64)> {
            let p = r * depth.ray(u, v) * FOOTPRINT_DEPTH_MM + t;
            (p.z > 1e-6).then(|| colour.pixel(p.x / p.z, p.y / p.z))
        };
        let mut pixels = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = (x as f64, y as f64);
                let ray = r * depth.ray(xf, yf);
                // Pixel centres at integers: its corners at ±0.5.
                let corners = [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)]
                    .map(|(dx, dy)| at(xf + dx, yf + dy));
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for (u, v) in corners.into_iter().flatten() {
                    lo = [lo[0].min(u), lo[1].min(v)];
                    hi = [hi[0].max(u), hi[1].max(v)];
                }
                // At most MAX_HALF_PX: a footprint wider than that is no lens's (and would
                // make one depth pixel fill the image).
                let half = |a: f64, b: f64| {
                    let h = (b - a) / 2.0 + SEAM_PX;
                    if h.is_finite() {
                        h.min(MAX_HALF_PX) as f32
                    } else {
                        0.0
                    }
                };
                let half = [half(lo[0], hi[0]), half(lo[1], hi[1])];
                pixels.push(PixelMap {
                    ray: [ray.x as f32, ray.y as f32, ray.z as f32],
                    half,
                });
            }
        }
        DepthToColour {
            colour: *colour,
            t: [t.x, t.y, t.z],
            pixels,
        }
    }

    /// `depth` (counts of `scale` mm, the depth sensor's z) as counts of the colour camera's z at
    /// each colour pixel; 0 where the depth sensor saw nothing there. The depth image is split
    /// among the machine's cores (each maps its rows into an image of its own, merged by the
    /// nearest depth: the same result as one pass, as the nearest depth is the nearest whatever
    /// the order).
    pub fn align(&self, depth: &[u16], scale: f64) -> Vec<u16> {
        let workers = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
            .clamp(1, 4);
        self.align_in(depth, scale, workers)
    }

    /// [`DepthToColour::align`] on `workers` threads.
    fn align_in(&self, depth: &[u16], scale: f64, workers: usize) -> Vec<u16> {
        let (cw, ch) = (self.colour.width as usize, self.colour.height as usize);
        let mut out = vec![0u16; cw * ch];
        if depth.len() != self.pixels.len() || !(scale.is_finite() && scale > 0.0) {
            return out;
        }
        let chunk = depth.len().div_ceil(workers.max(1)).max(1);
        if workers <= 1 || depth.len() <= chunk {
            self.map_into(depth, &self.pixels, scale, &mut out);
            return out;
        }
        let parts: Vec<Vec<u16>> = std::thread::scope(|sc| {
            let handles: Vec<_> = depth
                .chunks(chunk)
                .zip(self.pixels.chunks(chunk))
                .skip(1)
                .map(|(d, m)| {
                    sc.spawn(move || {
                        let mut part = vec![0u16; cw * ch];
                        self.map_into(d, m, scale, &mut part);
                        part
                    })
                })
                .collect();
            // The first share on this thread.
            self.map_into(&depth[..chunk], &self.pixels[..chunk], scale, &mut out);
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| vec![0u16; cw * ch]))
                .collect()
        });
        for part in parts {
            for (o, p) in out.iter_mut().zip(part) {
                if p != 0 && (*o == 0 || p < *o) {
                    *o = p;
                }
            }
        }
        out
    }

    /// Maps the depth pixels `depth` (with their `pixels`) into `out`, the colour image,
    /// keeping the nearest depth at each colour pixel (0: none yet).
    fn map_into(&self, depth: &[u16], pixels: &[PixelMap], scale: f64, out: &mut [u16]) {
        let (cw, ch) = (self.colour.width as usize, self.colour.height as usize);
        let k = &self.colour;
        let [k1, k2, p1, p2, k3] = k.dist;
        let [tx, ty, tz] = self.t;
        // The colour pixels whose centres (at integers) lie in [a, b): none when the footprint
        // falls between two centres, which only a depth image finer than the colour's allows.
        let centres = |a: f64, b: f64, n: usize| -> Option<(usize, usize)> {
            let first = ceil(a).max(0);
            let last = (ceil(b) - 1).min(n as i64 - 1);
            (first <= last).then_some((first as usize, last as usize))
        };
        for (&count, m) in depth.iter().zip(pixels) {
            if count == 0 {
                continue;
            }
            let z = f64::from(count) * scale;
            let [rx, ry, rz] = m.ray.map(f64::from);
            let (px, py, pz) = (rx * z + tx, ry * z + ty, rz * z + tz);
            if pz <= 1e-6 {
                continue;
            }
            // The colour lens (OpenCV's model, written out: this runs for each of the depth
            // image's pixels, 30 times a second).
            let inv = 1.0 / pz;
            let (x, y) = (px * inv, py * inv);
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            let u = k.fx * (x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)) + k.cx;
            let v = k.fy * (y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y) + k.cy;
            let zc = pz / scale + 0.5;
            if !(1.0..65535.0).contains(&zc) {
                continue;
            }
            let zc = zc as u16;
            let [hu, hv] = m.half.map(f64::from);
            let (Some((u0, u1)), Some((v0, v1))) =
                (centres(u - hu, u + hu, cw), centres(v - hv, v + hv, ch))
            else {
                continue;
            };
            for row in v0..=v1 {
                for px in &mut out[row * cw + u0..=row * cw + u1] {
                    if *px == 0 || zc < *px {
                        *px = zc;
                    }
                }
            }
        }
    }
}

/// ⌈a⌉ for the pixel range of a footprint, without libm's `ceil` (a function call on
/// baseline x86-64, four of them a depth pixel).
#[inline]
fn ceil(a: f64) -> i64 {
    // Saturating: a far-off corner becomes ±i64::MAX, which the clipping removes.
    let i = a as i64;
    if (i as f64) < a {
        i.saturating_add(1)
    } else {
        i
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

    /// A small depth sensor beside a distorted colour lens, turned and offset as an L515's.
    fn l515_like() -> (Intrinsics, Intrinsics, Frame) {
        (
            lens(320, 240, 300.0, [0.0; 5]),
            lens(640, 480, 600.0, [0.13, -0.25, 0.005, 0.008, 0.0]),
            Frame::new(
                crate::kin::pose::matrix_from_rpy(0.005, 0.002, 0.008),
                Vector3::new(-0.3, 14.1, -3.7),
            ),
        )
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
        let (depth, colour, d2c) = l515_like();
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
    fn ceil_is_the_ceiling() {
        for a in [-2.5, -2.0, -0.5, -0.0, 0.0, 0.25, 1.0, 1.0000001, 719.5] {
            assert_eq!(ceil(a), a.ceil() as i64, "{a}");
        }
        // Far-off corners saturate rather than overflow.
        assert_eq!(ceil(f64::INFINITY), i64::MAX);
        assert_eq!(ceil(f64::NEG_INFINITY), i64::MIN);
        assert_eq!(ceil(f64::NAN), 0);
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

    /// Split among threads, the mapping is the same as in one pass.
    #[test]
    fn threads_change_nothing() {
        let (depth, colour, d2c) = l515_like();
        let map = DepthToColour::new(&depth, &colour, d2c);
        // Steps and holes: a floor at 1 m, boxes, missing pixels.
        let img: Vec<u16> = (0..320 * 240)
            .map(|i| {
                let (x, y) = (i % 320, i / 320);
                match (x / 40 + y / 30) % 4 {
                    0 => 0,
                    1 => 2800 + (x % 7) as u16,
                    _ => 4000 - (y % 5) as u16,
                }
            })
            .collect();
        let one = map.align_in(&img, 0.25, 1);
        for n in [2, 3, 4, 7] {
            assert!(map.align_in(&img, 0.25, n) == one, "{n} threads differ");
        }
        assert!(one.iter().filter(|&&c| c != 0).count() > 640 * 480 / 2);
    }

    /// Whatever a recording's extrinsics hold (they are checked before, but the mapping must
    /// not depend on it), mapping gives an image, never a panic or an endless fill.
    #[test]
    fn wild_extrinsics_give_an_image_not_a_panic() {
        let k = lens(64, 48, 60.0, [0.1, -0.2, 0.0, 0.0, 0.0]);
        for p in [
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector3::new(f64::INFINITY, 0.0, 0.0),
            Vector3::new(0.0, 0.0, -5000.0),
            Vector3::new(1e300, -1e300, 1e300),
        ] {
            let map = DepthToColour::new(&k, &k, Frame::new(nalgebra::Matrix3::identity(), p));
            for count in [1u16, 4000, u16::MAX] {
                let out = map.align(&vec![count; 64 * 48], 0.25);
                assert_eq!(out.len(), 64 * 48);
            }
        }
    }
}

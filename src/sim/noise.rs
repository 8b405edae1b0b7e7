//! The simulated camera's imperfections, seeded and switchable: pixel noise, depth noise that
//! grows with range, the L515's depth bias across the image (about 13 mm too far at the near
//! edge, 1 mm at the far edge: lab Checkpoint 3), and zero-depth holes at depth edges and on
//! faces seen at grazing angles.

use rand::{Rng, SeedableRng};

/// Noise settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    /// Grey-level noise of RGB (σ, 0–255 scale).
    pub pixel_sigma: f64,
    /// Depth noise at 1 m (σ, mm); it grows with the square of the range.
    pub depth_sigma_1m: f64,
    /// Depth bias at the image's bottom (near) edge (mm, positive = too far).
    pub bias_near_mm: f64,
    /// Depth bias at the image's top (far) edge (mm).
    pub bias_far_mm: f64,
    /// Zero depth where neighbouring depths jump by more than this (mm); 0 turns holes off.
    pub hole_jump_mm: f64,
    /// Zero depth where the surface is seen more obliquely than this (degrees from its normal:
    /// an L515 gets too little light back from grazing faces); 0 turns it off.
    pub grazing_deg: f64,
    /// Seed.
    pub seed: u64,
}

impl NoiseModel {
    /// No noise at all.
    pub const OFF: NoiseModel = NoiseModel {
        pixel_sigma: 0.0,
        depth_sigma_1m: 0.0,
        bias_near_mm: 0.0,
        bias_far_mm: 0.0,
        hole_jump_mm: 0.0,
        grazing_deg: 0.0,
        seed: 0,
    };

    /// The default: what an L515 looks like to the lab.
    pub fn default_with_seed(seed: u64) -> NoiseModel {
        NoiseModel {
            pixel_sigma: 2.0,
            depth_sigma_1m: 1.0,
            bias_near_mm: 13.0,
            bias_far_mm: 1.0,
            hole_jump_mm: 15.0,
            grazing_deg: 78.0,
            seed,
        }
    }

    /// Depth bias (mm) at image row `v` of `height`.
    pub fn bias(&self, v: usize, height: usize) -> f64 {
        let s = v as f64 / (height.max(2) - 1) as f64;
        self.bias_far_mm + (self.bias_near_mm - self.bias_far_mm) * s
    }

    /// Applies the model to RGB and depth (counts of `scale` mm) of a `width × height` frame.
    pub fn apply(
        &self,
        rgb: &mut [u8],
        depth: &mut [u16],
        (width, height): (usize, usize),
        scale: f64,
        focal_px: f64,
        frame: u64,
    ) {
        let mut rng = rand::rngs::SmallRng::seed_from_u64(
            self.seed ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        // Unit normal noise as the Irwin–Hall sum of four uniforms (σ scaled to 1): close to a
        // Gaussian for sensor noise, and a fraction of Box–Muller's cost (no ln, no cos) over
        // four million samples a frame.
        let mut gauss = move || {
            let s: f64 = rng.random::<f64>()
                + rng.random::<f64>()
                + rng.random::<f64>()
                + rng.random::<f64>();
            (s - 2.0) * 3.0f64.sqrt()
        };
        if self.pixel_sigma > 0.0 {
            for p in rgb.iter_mut() {
                *p = (*p as f64 + self.pixel_sigma * gauss())
                    .round()
                    .clamp(0.0, 255.0) as u8;
            }
        }
        let holes = self.holes(depth, width, height, scale, focal_px);
        for (i, d) in depth.iter_mut().enumerate() {
            if *d == 0 {
                continue;
            }
            if holes[i] {
                *d = 0;
                continue;
            }
            let z = *d as f64 * scale;
            let sigma = self.depth_sigma_1m * (z / 1000.0).powi(2);
            let noisy = z + self.bias(i / width, height) + sigma * gauss();
            *d = (noisy / scale + 0.5).clamp(1.0, 65535.0) as u16;
        }
    }

    /// Where the camera gets no depth: jumps between neighbours (block edges) and surfaces seen
    /// at more than `grazing_deg` from their normal. The obliquity comes from the depth itself:
    /// neighbouring pixels `focal_px` apart in the image are `z / focal_px` mm apart across the
    /// view, so a depth step of Δ between them tilts the surface by atan(Δ·focal_px / z) away
    /// from facing the camera.
    fn holes(
        &self,
        depth: &[u16],
        width: usize,
        height: usize,
        scale: f64,
        focal_px: f64,
    ) -> Vec<bool> {
        let mut holes = vec![false; width * height];
        let grazing_tan = if self.grazing_deg > 0.0 && self.grazing_deg < 90.0 {
            self.grazing_deg.to_radians().tan()
        } else {
            f64::INFINITY
        };
        if self.hole_jump_mm <= 0.0 && grazing_tan.is_infinite() {
            return holes;
        }
        let jump = if self.hole_jump_mm > 0.0 {
            self.hole_jump_mm
        } else {
            f64::INFINITY
        };
        let at = |u: usize, v: usize| depth[v * width + u] as f64 * scale;
        for v in 0..height {
            for u in 0..width {
                let z = at(u, v);
                if z <= 0.0 {
                    continue;
                }
                let mut edge = false;
                for (du, dv) in [(1i64, 0i64), (0, 1), (-1, 0), (0, -1)] {
                    let (x, y) = (u as i64 + du, v as i64 + dv);
                    if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                        edge |= (at(x as usize, y as usize) - z).abs() > jump;
                    }
                }
                if !edge
                    && grazing_tan.is_finite()
                    && u > 0
                    && v > 0
                    && u + 1 < width
                    && v + 1 < height
                {
                    // Central differences: the slope of depth per pixel in u and v.
                    let gu = (at(u + 1, v) - at(u - 1, v)) / 2.0;
                    let gv = (at(u, v + 1) - at(u, v - 1)) / 2.0;
                    let tan = (gu * gu + gv * gv).sqrt() * focal_px / z;
                    edge = tan > grazing_tan;
                }
                holes[v * width + u] = edge;
            }
        }
        holes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40 × 20 depth image (0.25 mm counts) whose left half faces the camera at 1 m and whose
    /// right half is a ramp rising `slope` mm of depth per pixel.
    fn scene(slope: f64) -> Vec<u16> {
        let (w, h) = (40usize, 20usize);
        let mut d = vec![0u16; w * h];
        for v in 0..h {
            for u in 0..w {
                let z = if u < 20 {
                    1000.0
                } else {
                    1000.0 + slope * (u - 19) as f64
                };
                d[v * w + u] = (z / 0.25).round() as u16;
            }
        }
        d
    }

    fn only_grazing() -> NoiseModel {
        NoiseModel {
            grazing_deg: 75.0,
            ..NoiseModel::OFF
        }
    }

    #[test]
    fn a_face_seen_head_on_keeps_its_depth() {
        // 2 mm of depth per pixel at 1 m with f = 900 px: tilted atan(1.8) = 61° from the view.
        let mut d = scene(2.0);
        let before = d.clone();
        only_grazing().apply(&mut [], &mut d, (40, 20), 0.25, 900.0, 0);
        assert_eq!(d, before);
    }

    #[test]
    fn a_face_seen_at_a_grazing_angle_has_no_depth() {
        // 5 mm a pixel: atan(4.5) = 77.5° from the view, past the 75° limit.
        let mut d = scene(5.0);
        only_grazing().apply(&mut [], &mut d, (40, 20), 0.25, 900.0, 0);
        for v in 1..19 {
            assert!(d[v * 40 + 5] > 0, "the head-on half keeps depth");
            assert_eq!(d[v * 40 + 30], 0, "the ramp loses depth at row {v}");
        }
    }

    #[test]
    fn off_means_no_holes() {
        let mut d = scene(50.0);
        let before = d.clone();
        NoiseModel::OFF.apply(&mut [], &mut d, (40, 20), 0.25, 900.0, 0);
        assert_eq!(d, before);
    }
}

//! The simulated camera's imperfections, seeded and switchable: pixel noise, depth noise that
//! grows with range, the L515's depth bias across the image (about 13 mm too far at the near
//! edge, 1 mm at the far edge: lab Checkpoint 3), and zero-depth holes at depth edges.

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
        width: usize,
        height: usize,
        scale: f64,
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
        let holes: Vec<bool> = if self.hole_jump_mm > 0.0 {
            (0..width * height)
                .map(|i| {
                    let (u, v) = (i % width, i / width);
                    let z = depth[i] as f64 * scale;
                    let mut edge = false;
                    for (du, dv) in [(1i64, 0i64), (0, 1), (-1, 0), (0, -1)] {
                        let (x, y) = (u as i64 + du, v as i64 + dv);
                        if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                            let zn = depth[y as usize * width + x as usize] as f64 * scale;
                            edge |= (zn - z).abs() > self.hole_jump_mm;
                        }
                    }
                    edge
                })
                .collect()
        } else {
            vec![false; width * height]
        };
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
}

//! The simulated camera's imperfections, seeded and switchable, and named presets of them.
//!
//! Depth: noise that grows with range (σ at 1 m, × range²), the L515's depth bias across the
//! image (about 13 mm too far at the near edge, 1 mm at the far edge: lab Checkpoint 3),
//! quantisation to the sensor's depth step, **mixed ("flying") pixels** along depth edges (a
//! pixel that straddles a block's edge returns a depth between the top and the board, as ToF and
//! stereo sensors do), the **occlusion shadow** beside a raised edge (no depth where the emitter
//! or the second camera, `shadow_baseline_mm` to the side, cannot see), zero depth on faces seen
//! past `grazing_deg`, and optionally zero depth at every depth jump (`hole_jump_mm`, the old
//! model: it hides exactly the pixels that are hard, so it is off in the realistic presets).
//! Colour: exposure and white balance gains, a brightness gradient across the image, grey-level
//! noise.

use rand::{Rng, SeedableRng};

pub use crate::config::noise::{MIXED_JUMP_MM, NoiseModel, PRESETS};

impl NoiseModel {
    /// Depth bias (mm) at image row `v` of `height`.
    pub fn bias(&self, v: usize, height: usize) -> f64 {
        let s = v as f64 / (height.max(2) - 1) as f64;
        self.bias_far_mm + (self.bias_near_mm - self.bias_far_mm) * s
    }

    /// Applies the model to RGB and depth (counts of `scale` mm) of a `width × height` frame.
    ///
    /// Rows are done in parallel. Each row draws its randomness from its own generator, seeded
    /// by the model's seed, the frame and the row, so a frame is the same on any number of
    /// cores; where depth goes missing and which pixels mix are read from the clean depth.
    pub fn apply(
        &self,
        rgb: &mut [u8],
        depth: &mut [u16],
        (width, height): (usize, usize),
        scale: f64,
        focal_px: f64,
        frame: u64,
    ) {
        if width == 0 || height == 0 || depth.len() < width * height {
            return;
        }
        let clean: Vec<u16> = depth[..width * height].to_vec();
        let clean = &clean;
        let workers = std::thread::available_parallelism()
            .map(|p| p.get())
            .unwrap_or(1)
            .clamp(1, 8);
        let rows_per = height.div_ceil(workers);
        let chunks = height.div_ceil(rows_per);
        let rgb_chunks: Vec<Option<&mut [u8]>> = if rgb.len() >= width * height * 3 {
            rgb[..width * height * 3]
                .chunks_mut(rows_per * width * 3)
                .map(Some)
                .collect()
        } else {
            (0..chunks).map(|_| None).collect()
        };
        let gains = self.column_gains(width);
        let gains = gains.as_deref();
        std::thread::scope(|sc| {
            for (c, (mut rrows, drows)) in rgb_chunks
                .into_iter()
                .zip(depth[..width * height].chunks_mut(rows_per * width))
                .enumerate()
            {
                sc.spawn(move || {
                    let mut holes = vec![false; width];
                    for (dv, drow) in drows.chunks_mut(width).enumerate() {
                        let v = c * rows_per + dv;
                        let mut rng = Gauss::new(self.row_rng(frame, v));
                        if let Some(r) = rrows.as_deref_mut() {
                            let row = &mut r[dv * width * 3..(dv + 1) * width * 3];
                            self.colour_row(row, gains, &mut rng);
                        }
                        let size = (width, height);
                        let bias = self.bias(v, height);
                        self.holes_row(clean, v, size, scale, focal_px, &mut holes);
                        let clean_row = &clean[v * width..(v + 1) * width];
                        self.shadows_row(clean_row, scale, focal_px, &mut holes);
                        for (u, d) in drow.iter_mut().enumerate() {
                            if *d == 0 {
                                continue;
                            }
                            if holes[u] {
                                *d = 0;
                                continue;
                            }
                            let z = self
                                .mixed_at(clean, u, v, size, scale, &mut rng)
                                .unwrap_or(*d as f64 * scale);
                            let sigma = self.depth_sigma_1m * (z / 1000.0).powi(2);
                            let mut noisy =
                                z * (1.0 + self.range_scale) + bias + sigma * rng.next();
                            if self.quant_mm > 0.0 {
                                // Depth is positive: rounding by truncation (no libm call).
                                let steps = (noisy.max(0.0) / self.quant_mm + 0.5) as u64;
                                noisy = steps as f64 * self.quant_mm;
                            }
                            *d = (noisy / scale + 0.5).clamp(1.0, 65535.0) as u16;
                        }
                    }
                });
            }
        });
    }

    /// Row `v`'s own generator: seeded by the model's seed, the frame and the row.
    fn row_rng(&self, frame: u64, v: usize) -> rand::rngs::SmallRng {
        rand::rngs::SmallRng::seed_from_u64(
            self.seed
                ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15)
                ^ (v as u64 + 1).wrapping_mul(0xA24B_AED4_963E_E407),
        )
    }

    /// Exposure, white balance, the gradient and grey-level noise, on one RGB row of `width`
    /// pixels: the gain of each pixel and channel, then the noise, rounded once (half up, by
    /// truncation of the clamped value: no libm call on 2.8 million values a frame).
    /// Only the colour of [`Self::apply`]: exposure, white balance and the gradient, without
    /// any per-pixel noise (the thumbnail of a live stream, which would average it away).
    pub fn apply_colour(&self, rgb: &mut [u8], (width, height): (usize, usize)) {
        let Some(gains) = self.column_gains(width) else {
            return;
        };
        // One gain per byte of a row, so the loop over a row is a plain multiply (vectorised).
        let flat: Vec<f32> = gains.iter().flatten().copied().collect();
        let n = (width * height * 3).min(rgb.len());
        let row_len = (width * 3).max(1);
        let workers = std::thread::available_parallelism()
            .map_or(1, |p| p.get())
            .clamp(1, 8);
        let rows_per = height.div_ceil(workers).max(1);
        std::thread::scope(|sc| {
            for chunk in rgb[..n].chunks_mut(rows_per * row_len) {
                let flat = &flat;
                sc.spawn(move || {
                    for row in chunk.chunks_mut(row_len) {
                        for (v, g) in row.iter_mut().zip(flat) {
                            *v = ((*v as f32 * g).clamp(0.0, 255.0) + 0.5) as u8;
                        }
                    }
                });
            }
        });
    }

    /// Each column's gain per channel (exposure × gradient × white balance), or `None` when the
    /// colour is left as rendered.
    fn column_gains(&self, width: usize) -> Option<Vec<[f32; 3]>> {
        if self.exposure == 0.0 && self.white_balance == [1.0; 3] && self.gradient == 0.0 {
            return None;
        }
        let span = (width.max(2) - 1) as f64;
        Some(
            (0..width)
                .map(|k| {
                    let g = (1.0 + self.exposure) * (1.0 + self.gradient * (k as f64 / span - 0.5));
                    self.white_balance.map(|w| (g * w) as f32)
                })
                .collect(),
        )
    }

    /// A row's colour: the column gains (if any) and grey-level noise.
    fn colour_row(&self, row: &mut [u8], gains: Option<&[[f32; 3]]>, rng: &mut Gauss) {
        let sigma = self.pixel_sigma;
        match (gains, sigma > 0.0) {
            (None, false) => {}
            (Some(gains), false) => {
                for (px, g) in row.chunks_exact_mut(3).zip(gains) {
                    for (v, gc) in px.iter_mut().zip(g) {
                        *v = ((*v as f32 * gc).clamp(0.0, 255.0) + 0.5) as u8;
                    }
                }
            }
            (None, true) => {
                for v in row.iter_mut() {
                    let x = *v as f64 + sigma * rng.next();
                    *v = (x.clamp(0.0, 255.0) + 0.5) as u8;
                }
            }
            (Some(gains), true) => {
                for (px, g) in row.chunks_exact_mut(3).zip(gains) {
                    for (v, gc) in px.iter_mut().zip(g) {
                        let x = *v as f64 * *gc as f64 + sigma * rng.next();
                        *v = (x.clamp(0.0, 255.0) + 0.5) as u8;
                    }
                }
            }
        }
    }

    /// A mixed pixel: on a depth edge (a neighbour more than [`MIXED_JUMP_MM`] nearer or
    /// farther), `mixed_fraction` of the pixels return a depth between their own and the
    /// farthest-off neighbour's (mm; None where the pixel keeps its own).
    fn mixed_at(
        &self,
        depth: &[u16],
        u: usize,
        v: usize,
        (width, height): (usize, usize),
        scale: f64,
        rng: &mut Gauss,
    ) -> Option<f64> {
        if self.mixed_fraction <= 0.0 {
            return None;
        }
        let at = |u: usize, v: usize| depth[v * width + u] as f64 * scale;
        let z = at(u, v);
        if z <= 0.0 {
            return None;
        }
        // Most pixels are inside a surface: their four neighbours are within the jump, which
        // the raw counts tell without converting anything.
        let jump = (MIXED_JUMP_MM / scale) as i32;
        let c = depth[v * width + u] as i32;
        let flat = u > 0
            && v > 0
            && u + 1 < width
            && v + 1 < height
            && [
                depth[v * width + u - 1],
                depth[v * width + u + 1],
                depth[(v - 1) * width + u],
                depth[(v + 1) * width + u],
            ]
            .iter()
            .all(|&n| (n as i32 - c).abs() <= jump);
        if flat {
            return None;
        }
        let mut other: Option<f64> = None;
        for (du, dv) in [(1i64, 0i64), (0, 1), (-1, 0), (0, -1)] {
            let (x, y) = (u as i64 + du, v as i64 + dv);
            if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                let n = at(x as usize, y as usize);
                if n > 0.0
                    && (n - z).abs() > MIXED_JUMP_MM
                    && other.is_none_or(|o| (n - z).abs() > (o - z).abs())
                {
                    other = Some(n);
                }
            }
        }
        let n = other?;
        if rng.uniform() < self.mixed_fraction {
            let t = 0.1 + 0.8 * rng.uniform();
            Some(z + t * (n - z))
        } else {
            None
        }
    }

    /// The occlusion shadow on one row of clean depth: background pixels to the +u side of a
    /// nearer edge that the emitter (or second imager) `shadow_baseline_mm` away cannot see:
    /// as many pixels as the disparity between the two depths, f·B·(1/z_near − 1/z_far).
    fn shadows_row(&self, row: &[u16], scale: f64, focal_px: f64, holes: &mut [bool]) {
        if self.shadow_baseline_mm <= 0.0 {
            return;
        }
        let width = row.len();
        let fb = focal_px * self.shadow_baseline_mm;
        for u in 0..width.saturating_sub(1) {
            let (near, far) = (row[u] as f64 * scale, row[u + 1] as f64 * scale);
            if near <= 0.0 || far <= near + MIXED_JUMP_MM {
                continue;
            }
            let px = (fb * (1.0 / near - 1.0 / far)).round() as usize;
            for k in 1..=px.min(width - 1 - u) {
                let z = row[u + k] as f64 * scale;
                // The shadow falls on what is behind the edge, not on the next raised face.
                if z > near + MIXED_JUMP_MM {
                    holes[u + k] = true;
                }
            }
        }
    }

    /// Where row `v` gets no depth (into `holes`, one flag a pixel): jumps between neighbours
    /// (block edges) and surfaces seen at more than `grazing_deg` from their normal. The
    /// obliquity comes from the depth itself: neighbouring pixels `focal_px` apart in the image
    /// are `z / focal_px` mm apart across the view, so a depth step of Δ between them tilts the
    /// surface by atan(Δ·focal_px / z) away from facing the camera.
    fn holes_row(
        &self,
        depth: &[u16],
        v: usize,
        (width, height): (usize, usize),
        scale: f64,
        focal_px: f64,
        holes: &mut [bool],
    ) {
        holes.fill(false);
        let grazing_tan = if self.grazing_deg > 0.0 && self.grazing_deg < 90.0 {
            self.grazing_deg.to_radians().tan()
        } else {
            f64::INFINITY
        };
        if self.hole_jump_mm <= 0.0 && grazing_tan.is_infinite() {
            return;
        }
        let jump = if self.hole_jump_mm > 0.0 {
            self.hole_jump_mm
        } else {
            f64::INFINITY
        };
        let grazing_tan2 = grazing_tan * grazing_tan;
        let at = |u: usize, v: usize| depth[v * width + u] as f64 * scale;
        let f2 = focal_px * focal_px;
        let jump_counts = jump / scale;
        let inside_rows = v > 0 && v + 1 < height;
        #[allow(clippy::needless_range_loop)] // u is also the column of the neighbour reads
        for u in 0..width {
            if inside_rows && u > 0 && u + 1 < width {
                // The inside of the image, on raw counts (scale cancels from the grazing test),
                // each neighbour read once.
                let i = v * width + u;
                let c = depth[i] as f64;
                if c <= 0.0 {
                    continue;
                }
                let (l, r) = (depth[i - 1] as f64, depth[i + 1] as f64);
                let (up, dn) = (depth[i - width] as f64, depth[i + width] as f64);
                let mut edge =
                    jump.is_finite() && [l, r, up, dn].iter().any(|n| (n - c).abs() > jump_counts);
                if !edge && grazing_tan.is_finite() {
                    // The slope of depth per pixel in u and v, each the smaller of the two
                    // one-sided differences: a pixel on a face's rim has its face on one side,
                    // and a difference across the edge is the edge, not the face's tilt
                    // (central differences made every edge pixel "grazing" and so a hole).
                    // tan = |g|·f / z against tan_max, squared (no root or division a pixel).
                    let smaller = |a: f64, b: f64| if a.abs() < b.abs() { a } else { b };
                    let gu = smaller(r - c, c - l);
                    let gv = smaller(dn - c, c - up);
                    edge = (gu * gu + gv * gv) * f2 > grazing_tan2 * c * c;
                }
                holes[u] = edge;
                continue;
            }
            // The image's rim: the jump test over the neighbours it has (the grazing test
            // needs all four, so it is the inside's alone).
            let z = at(u, v);
            if z <= 0.0 {
                continue;
            }
            let mut edge = false;
            if jump.is_finite() {
                for (du, dv) in [(1i64, 0i64), (0, 1), (-1, 0), (0, -1)] {
                    let (x, y) = (u as i64 + du, v as i64 + dv);
                    if x >= 0 && y >= 0 && (x as usize) < width && (y as usize) < height {
                        edge |= (at(x as usize, y as usize) - z).abs() > jump;
                    }
                }
            }
            holes[u] = edge;
        }
    }
}

/// Unit normal samples: each the sum of two entries of a table of the normal's quantiles at
/// (i + ½)/4096, scaled so the sum has unit variance, indexed by 12 random bits (five indices
/// a 64-bit draw). The table is 16 KB (it stays in the first-level cache); the sum of two
/// normals is a normal, here quantised to a few thousandths of σ with tails to ±4.7 σ. A few
/// nanoseconds a sample, against Box–Muller's tens, over four million samples a frame.
struct Gauss {
    rng: rand::rngs::SmallRng,
    bits: u64,
    left: u32,
}

/// Entries of the quantile table (a power of two: indices are bit fields).
const NORMAL_TABLE: usize = 4096;

impl Gauss {
    fn new(rng: rand::rngs::SmallRng) -> Gauss {
        Gauss {
            rng,
            bits: 0,
            left: 0,
        }
    }

    fn index(&mut self) -> usize {
        if self.left == 0 {
            self.bits = self.rng.random();
            self.left = 5;
        }
        let i = (self.bits & (NORMAL_TABLE as u64 - 1)) as usize;
        self.bits >>= 12;
        self.left -= 1;
        i
    }

    fn next(&mut self) -> f64 {
        let t = normal_table();
        (t[self.index()] + t[self.index()]) as f64
    }

    /// A uniform draw in [0, 1) from the same generator.
    fn uniform(&mut self) -> f64 {
        self.rng.random::<f64>()
    }
}

/// The quantile table behind [`Gauss`], scaled so that the sum of two entries has unit
/// variance.
fn normal_table() -> &'static [f32; NORMAL_TABLE] {
    static TABLE: std::sync::OnceLock<[f32; NORMAL_TABLE]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let q: Vec<f64> = (0..NORMAL_TABLE)
            .map(|i| inverse_normal_cdf((i as f64 + 0.5) / NORMAL_TABLE as f64))
            .collect();
        let var = q.iter().map(|x| x * x).sum::<f64>() / q.len() as f64;
        // Each entry has variance 1/2, so two of them sum to 1.
        let sd = (2.0 * var).sqrt();
        std::array::from_fn(|i| (q[i] / sd) as f32)
    })
}

/// Φ⁻¹(p) for 0 < p < 1: Acklam's rational approximation (relative error below 1.2e-9).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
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

    /// A 40 × 20 depth image (0.25 mm counts): the board at 1000 mm with a raised square (a
    /// block's top at 962 mm) over u 10..20.
    fn step() -> Vec<u16> {
        let (w, h) = (40usize, 20usize);
        (0..w * h)
            .map(|i| {
                let u = i % w;
                let z = if (10..20).contains(&u) { 962.0 } else { 1000.0 };
                (z / 0.25f64).round() as u16
            })
            .collect()
    }

    #[test]
    fn mixed_pixels_lie_between_the_two_sides_of_an_edge_and_only_there() {
        let n = NoiseModel {
            mixed_fraction: 1.0,
            ..NoiseModel::OFF
        };
        let mut d = step();
        n.apply(&mut [], &mut d, (40, 20), 0.25, 900.0, 0);
        let z = |u: usize, v: usize| d[v * 40 + u] as f64 * 0.25;
        for v in 0..20 {
            for u in [9, 10, 19, 20] {
                let m = z(u, v);
                assert!(m > 962.0 && m < 1000.0, "edge pixel ({u}, {v}) = {m}");
            }
            for u in [5, 14, 30] {
                assert!(
                    z(u, v) == 962.0 || z(u, v) == 1000.0,
                    "({u}, {v}) keeps its depth"
                );
            }
        }
    }

    #[test]
    fn the_occlusion_shadow_falls_beside_a_raised_edge_as_wide_as_the_disparity() {
        let n = NoiseModel {
            shadow_baseline_mm: 50.0,
            ..NoiseModel::OFF
        };
        let mut d = step();
        n.apply(&mut [], &mut d, (40, 20), 0.25, 900.0, 0);
        // 900 · 50 · (1/962 − 1/1000) = 1.78 → 2 px of board after the top's right edge.
        let row: Vec<bool> = (0..40).map(|u| d[5 * 40 + u] == 0).collect();
        let dark: Vec<usize> = (0..40).filter(|&u| row[u]).collect();
        assert_eq!(dark, [20, 21], "{row:?}");
    }

    #[test]
    fn presets_are_named_and_a_wrong_name_lists_them() {
        for name in PRESETS {
            let m = NoiseModel::preset(name, 3).unwrap();
            assert_eq!(m.seed, 3);
        }
        assert_eq!(NoiseModel::preset("ideal", 0).unwrap(), NoiseModel::OFF);
        let harsh = NoiseModel::preset("harsh", 0).unwrap();
        let l515 = NoiseModel::preset("l515", 0).unwrap();
        assert!(harsh.depth_sigma_1m > l515.depth_sigma_1m);
        let e = NoiseModel::preset("sunny", 0).unwrap_err();
        assert!(
            e.to_string().contains("\"sunny\"") && e.to_string().contains("d435"),
            "{e}"
        );
    }

    #[test]
    fn exposure_and_white_balance_scale_the_colour() {
        let n = NoiseModel {
            exposure: -0.25,
            white_balance: [1.2, 1.0, 0.5],
            ..NoiseModel::OFF
        };
        let mut rgb = vec![100u8; 3 * 4];
        n.apply(&mut rgb, &mut [0; 4], (4, 1), 0.25, 900.0, 0);
        assert_eq!(&rgb[..3], &[90, 75, 38]);
    }

    #[test]
    fn the_table_gaussian_has_the_moments_of_a_unit_normal() {
        let mut rng = Gauss::new(rand::rngs::SmallRng::seed_from_u64(7));
        let n = 1_000_000;
        let xs: Vec<f64> = (0..n).map(|_| rng.next()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        let beyond_2 = xs.iter().filter(|x| x.abs() > 2.0).count() as f64 / n as f64;
        assert!(mean.abs() < 0.005, "{mean}");
        assert!((var - 1.0).abs() < 0.005, "{var}");
        assert!((kurt - 3.0).abs() < 0.03, "{kurt}");
        // A normal has 4.55 % beyond 2 σ.
        assert!((beyond_2 - 0.0455).abs() < 0.002, "{beyond_2}");
    }

    #[test]
    fn a_frame_is_the_same_whatever_the_rows_per_thread() {
        // Rows carry their own generators: the same frame from the same seed, twice, and a
        // different frame number gives different noise.
        let n = NoiseModel::preset("default", 5).unwrap();
        let base = step();
        let (mut a, mut b, mut c) = (base.clone(), base.clone(), base.clone());
        let mut rgb = vec![120u8; 40 * 20 * 3];
        let mut rgb2 = rgb.clone();
        n.apply(&mut rgb, &mut a, (40, 20), 0.25, 900.0, 3);
        n.apply(&mut rgb2, &mut b, (40, 20), 0.25, 900.0, 3);
        n.apply(&mut [], &mut c, (40, 20), 0.25, 900.0, 4);
        assert_eq!(a, b);
        assert_eq!(rgb, rgb2);
        assert_ne!(a, c);
    }

    #[test]
    fn off_means_no_holes() {
        let mut d = scene(50.0);
        let before = d.clone();
        NoiseModel::OFF.apply(&mut [], &mut d, (40, 20), 0.25, 900.0, 0);
        assert_eq!(d, before);
    }
}

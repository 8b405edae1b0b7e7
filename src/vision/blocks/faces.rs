//! The flat top faces in one raised region: the heights at which its pixels pile up, and at
//! each, one face per colour grown over the pixels a depth camera loses at a face's edge.

use super::Look;
use super::pixels::components_from;

/// A pixel of a face's colour is the face's own if it is at least this bright relative to the
/// face's median value: the lamp lights a top ~1.6× as much as a side face turned toward the
/// camera, and a blend with the board stays near the top's brightness.
const SAME_FACE_VALUE: f64 = 0.8;

/// A top face before judgement.
pub(super) struct Face {
    pub(super) level: f64,
    pub(super) colour: usize,
    pub(super) confidence: f64,
    pub(super) pixels: Vec<(u32, u32)>,
    pub(super) outline: Vec<(u32, u32)>,
    /// The face's own height noise (mm, σ from the median absolute deviation of its raw
    /// heights): how much its outline may wander.
    pub(super) noise_mm: f64,
    /// The median HSV value of its pixels of its colour (0–255).
    pub(super) value: f64,
}

/// Masks of the image's size, reused by every face: each is all false between uses (cleared
/// where it was set, so a small region costs what it covers, not the whole image).
pub(super) struct Scratch {
    mask: Vec<bool>,
    seen: Vec<bool>,
}

impl Scratch {
    pub(super) fn new(pixels: usize) -> Scratch {
        Scratch {
            mask: vec![false; pixels],
            seen: vec![false; pixels],
        }
    }
}

impl Look<'_> {
    /// The top faces of one region (its pixel indices `idx` and their median heights `zs`),
    /// highest level first, its blocks' side walls left out.
    pub(super) fn faces(&self, idx: &[usize], zs: &[f32], scratch: &mut Scratch) -> Vec<Face> {
        let tol = self.cfg.face_tolerance_mm;
        let mut faces: Vec<Face> = Vec::new();
        let mut explained = vec![false; idx.len()];
        for level in face_levels(zs, tol, self.min_face_px) {
            // The region's pixels at this level, not yet part of a face.
            let band: Vec<usize> = (0..idx.len())
                .filter(|&j| !explained[j] && (zs[j] as f64 - level).abs() <= tol)
                .collect();
            let band_colour: Vec<Option<(usize, f64)>> =
                band.iter().map(|&j| self.colour_of(idx[j])).collect();
            let mut colour_votes = vec![0usize; self.cfg.colours.len()];
            for (k, _) in band_colour.iter().flatten() {
                colour_votes[*k] += 1;
            }
            // A face per colour: blocks that touch, or whose side faces bridge the gap between
            // them in the image, share a region and a level but not a colour, and a face takes
            // its colour from its own pixels only.
            let mut order: Vec<usize> = (0..self.cfg.colours.len())
                .filter(|&k| colour_votes[k] * 4 >= self.min_face_px)
                .collect();
            order.sort_by_key(|&k| std::cmp::Reverse(colour_votes[k]));
            let band_pixels: Vec<usize> = band.iter().map(|&j| idx[j]).collect();
            for colour in order {
                let band = Band {
                    level,
                    colour,
                    pixels: &band_pixels,
                    colours: &band_colour,
                };
                self.colour_faces(idx, &band, scratch, &mut faces);
                for (j, &i) in idx.iter().enumerate() {
                    if scratch.mask[i] {
                        explained[j] = true;
                    }
                }
            }
        }
        for &i in idx {
            scratch.mask[i] = false;
        }
        let half_small_top = ((self.cfg.cubes.small_mm * self.footprint).powi(2) / 2.0) as usize;
        without_side_walls(faces, tol, half_small_top)
    }

    /// Appends the faces of one colour at one level of the region `idx`: its pixels of that
    /// colour and about their brightness, grown over the pixels the depth camera blurs or loses
    /// at the face's edge; `scratch.mask` holds them on return.
    fn colour_faces(
        &self,
        idx: &[usize],
        band: &Band,
        scratch: &mut Scratch,
        faces: &mut Vec<Face>,
    ) {
        let (w, h) = (self.frame.width, self.frame.height);
        let Scratch { mask, seen } = scratch;
        for &i in idx {
            mask[i] = false;
        }
        let mut v_face: Vec<f64> = band.own().map(|(_, v)| v).collect();
        v_face.sort_by(f64::total_cmp);
        let v_med = v_face.get(v_face.len() / 2).copied().unwrap_or(0.0);
        // The face's own pixels: of its colour and about its brightness. A side face of the
        // block turned toward the camera has the colour too, and its topmost pixels lie in the
        // height band, but the lamp lights it less (it is ~40 % darker): letting them in bulges
        // the face toward the camera.
        for (i, v) in band.own() {
            if v >= SAME_FACE_VALUE * v_med {
                mask[i] = true;
            }
        }
        let touches = |mask: &[bool], i: usize| {
            [i.wrapping_sub(1), i + 1, i.wrapping_sub(w), i + w]
                .iter()
                .any(|&j| j < mask.len() && mask[j])
        };
        // Pixels of the band with no colour class (a shaded corner, a specular spot) join the
        // face they touch, two pixels deep.
        let plain = band.plain();
        // Pixels of the face's colour and brightness without a depth of the face's at most two
        // pixels from it join it too: depth-less ones (the band a depth jump wipes out) and
        // mixed ones (a depth between the face and the board, where a pixel straddles the
        // face's edge over the board behind). Their colour is the blend of the two, so the
        // colour decides where the edge is, at the half-way point, where the depth would cut
        // the face short by a pixel.
        let tol = self.cfg.face_tolerance_mm;
        let holes: Vec<usize> = idx
            .iter()
            .copied()
            .filter(|&i| {
                let z = f64::from(self.heights[i]);
                (z.is_nan() || z < band.level - tol)
                    && self
                        .colour_of(i)
                        .is_some_and(|(k, val)| k == band.colour && val >= SAME_FACE_VALUE * v_med)
            })
            .collect();
        for _ in 0..2 {
            let grow: Vec<usize> = plain
                .iter()
                .chain(holes.iter())
                .copied()
                .filter(|&i| !mask[i] && touches(mask, i))
                .collect();
            for i in grow {
                mask[i] = true;
            }
        }
        for comp in components_from(idx, mask, seen, w, h, self.min_face_px) {
            faces.push(self.face(comp, band, v_med));
        }
    }

    /// One connected face `comp` of `mask`: its outline, colour confidence and height noise.
    fn face(&self, comp: Vec<(u32, u32)>, band: &Band, v_med: f64) -> Face {
        let at = |u: u32, v: u32| v as usize * self.frame.width + u as usize;
        let outline = outer_outline(&comp);
        let in_colour = comp
            .iter()
            .filter(|&&(u, v)| {
                self.colour_of(at(u, v))
                    .is_some_and(|(k, _)| k == band.colour)
            })
            .count();
        let mut dev: Vec<f64> = comp
            .iter()
            .map(|&(u, v)| self.heights[at(u, v)] as f64)
            .filter(|z| z.is_finite())
            .map(|z| (z - band.level).abs())
            .collect();
        dev.sort_by(f64::total_cmp);
        let noise_mm = 1.4826 * dev.get(dev.len() / 2).copied().unwrap_or(0.0);
        Face {
            level: band.level,
            colour: band.colour,
            confidence: in_colour as f64 / comp.len().max(1) as f64,
            pixels: comp,
            outline,
            noise_mm,
            value: v_med,
        }
    }
}

/// The pixels of the connected face `comp` on its outer boundary: those with a 4-neighbour
/// outside the face that is not enclosed by it. A hole inside a face (the dark seam between two
/// touching tops, a noisy height left out) is no edge of the face: its rim pulled the sides
/// fitted to the outline inward (a row of five small cubes measured 125 × 20 mm at σ 3 mm).
/// A pixel at the image's border is on the boundary (the box's margin is outside).
fn outer_outline(comp: &[(u32, u32)]) -> Vec<(u32, u32)> {
    let Some(&(u0, v0)) = comp.first() else {
        return Vec::new();
    };
    let (mut lo, mut hi) = ((u0, v0), (u0, v0));
    for &(u, v) in comp {
        lo = (lo.0.min(u), lo.1.min(v));
        hi = (hi.0.max(u), hi.1.max(v));
    }
    // A grid one cell larger on every side than the face's box: 1 = the face, 2 = outside.
    let (gw, gh) = ((hi.0 - lo.0 + 3) as usize, (hi.1 - lo.1 + 3) as usize);
    let cell = |u: u32, v: u32| (v - lo.1 + 1) as usize * gw + (u - lo.0 + 1) as usize;
    let mut grid = vec![0u8; gw * gh];
    for &(u, v) in comp {
        grid[cell(u, v)] = 1;
    }
    let mut stack = vec![0usize];
    grid[0] = 2;
    while let Some(i) = stack.pop() {
        let (x, y) = (i % gw, i / gw);
        let next = [
            (x > 0).then(|| i - 1),
            (x + 1 < gw).then_some(i + 1),
            (y > 0).then(|| i - gw),
            (y + 1 < gh).then_some(i + gw),
        ];
        for j in next.into_iter().flatten() {
            if grid[j] == 0 {
                grid[j] = 2;
                stack.push(j);
            }
        }
    }
    comp.iter()
        .copied()
        .filter(|&(u, v)| {
            let i = cell(u, v);
            [i - 1, i + 1, i - gw, i + gw].iter().any(|&j| grid[j] == 2)
        })
        .collect()
}

/// A region's pixels at one level, and the colour a face is sought in.
struct Band<'a> {
    level: f64,
    colour: usize,
    /// The pixels (image indices) at the level.
    pixels: &'a [usize],
    /// Each pixel's colour window and HSV value, in the order of `pixels`.
    colours: &'a [Option<(usize, f64)>],
}

impl Band<'_> {
    /// The band's pixels of the sought colour, with their HSV value.
    fn own(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.pixels
            .iter()
            .zip(self.colours)
            .filter_map(|(&i, c)| c.filter(|c| c.0 == self.colour).map(|c| (i, c.1)))
    }

    /// The band's pixels with no colour window.
    fn plain(&self) -> Vec<usize> {
        self.pixels
            .iter()
            .zip(self.colours)
            .filter(|(_, c)| c.is_none())
            .map(|(&i, _)| i)
            .collect()
    }
}

/// Faces that are a side wall of a block above them left out: a face smaller than half a small
/// cube's top (`max_px`), of the same colour as a face higher in the region and darker than it
/// (under [`SAME_FACE_VALUE`] of its value), is the camera-facing side of that block — a band
/// of it can pile up at one height (a 41 × 4 mm "piece" beside a stack), which would read as a
/// distractor standing next to the block. (A whole top of a darker same-coloured block beside
/// it, in a real shadow, is bigger than that and stays.)
fn without_side_walls(faces: Vec<Face>, tolerance_mm: f64, max_px: usize) -> Vec<Face> {
    let walls: Vec<bool> = faces
        .iter()
        .map(|f| {
            f.pixels.len() < max_px
                && faces.iter().any(|g| {
                    g.colour == f.colour
                        && g.level > f.level + tolerance_mm
                        && f.value < SAME_FACE_VALUE * g.value
                })
        })
        .collect();
    faces
        .into_iter()
        .zip(walls)
        .filter_map(|(f, wall)| (!wall).then_some(f))
        .collect()
}

/// Histogram bin of the level search (mm): fine against every tolerance, so no result depends
/// on how a tolerance rounds.
const LEVEL_BIN_MM: f64 = 0.25;

/// Heights at which a region's pixels pile up (flat faces), highest first: the peaks of the
/// heights' density (a Gaussian kernel of σ = tol / 2 over 0.25 mm bins) that hold at least
/// `min_px` pixels within ±tol, each refined to the median of the heights within ±tol / 2 of
/// it. Side faces and mixed pixels spread over a range of heights and form no peak; a flat top
/// is a peak at its own height however many of them there are below it.
pub(super) fn face_levels(zs: &[f32], tol: f64, min_px: usize) -> Vec<f64> {
    let finite: Vec<f64> = zs
        .iter()
        .filter(|z| z.is_finite())
        .map(|z| *z as f64)
        .collect();
    let Some(top) = finite.iter().copied().reduce(f64::max) else {
        return Vec::new();
    };
    let top = top.clamp(0.0, 1000.0);
    let bins = ((top + 4.0 * tol) / LEVEL_BIN_MM) as usize + 1;
    let mut hist = vec![0f64; bins + 1];
    for z in &finite {
        let b = (z.max(0.0) / LEVEL_BIN_MM).round() as usize;
        hist[b.min(bins)] += 1.0;
    }
    // Smooth with the kernel, ±3σ.
    let sigma_bins = (tol / 2.0 / LEVEL_BIN_MM).max(1.0);
    let reach = (3.0 * sigma_bins).ceil() as usize;
    let kernel: Vec<f64> = (0..=reach)
        .map(|k| (-0.5 * (k as f64 / sigma_bins).powi(2)).exp())
        .collect();
    let dens: Vec<f64> = (0..=bins)
        .map(|i| {
            let mut s = hist[i] * kernel[0];
            for (k, wk) in kernel.iter().enumerate().skip(1) {
                if i >= k {
                    s += hist[i - k] * wk;
                }
                if i + k <= bins {
                    s += hist[i + k] * wk;
                }
            }
            s
        })
        .collect();
    // Local maxima over ±tol, highest level first.
    let win = (tol / LEVEL_BIN_MM).round().max(1.0) as usize;
    let mut levels: Vec<f64> = Vec::new();
    let mut i = bins;
    loop {
        let lo = i.saturating_sub(win);
        let hi = (i + win).min(bins);
        let is_peak = dens[i] > 0.0 && (lo..=hi).all(|j| dens[j] <= dens[i]);
        if is_peak {
            let centre = i as f64 * LEVEL_BIN_MM;
            let count = finite
                .iter()
                .filter(|z| (**z - centre).abs() <= tol)
                .count();
            if count >= min_px {
                let mut near: Vec<f64> = finite
                    .iter()
                    .copied()
                    .filter(|z| (z - centre).abs() <= tol / 2.0)
                    .collect();
                near.sort_by(f64::total_cmp);
                let level = near.get(near.len() / 2).copied().unwrap_or(centre);
                if levels.iter().all(|l| (l - level).abs() > tol) {
                    levels.push(level);
                }
            }
        }
        if i == 0 {
            break;
        }
        i -= 1;
    }
    levels
}

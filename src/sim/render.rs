//! The renderer: what a RealSense at the workcell's camera pose sees, as RGB and aligned depth.
//!
//! Each pixel casts a ray through the pinhole (OpenCV convention: pixel centres at integers)
//! and meets the blocks (boxes with a yaw) or the board plane z = 0, which carries the grid lines
//! and the tags. RGB is supersampled (n × n rays a pixel) so that edges, and so tag corners, are
//! where geometry puts them to a fraction of a pixel; depth is the camera z (mm) of the pixel
//! centre's ray, in z16 counts of the depth scale.

use super::tags::{TagPattern, tag_standard_41h12};
use crate::camera::model::{CameraPose, Intrinsics};
use crate::config::workcell::{Board, TagPlacement, Workcell};
use nalgebra::Vector3;

/// A piece in the scene (a block or a distractor).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockBody {
    /// RGB colour of its faces.
    pub colour: [u8; 3],
    /// Side (mm).
    pub size: f64,
    /// Centre of the bottom face (mm).
    pub base: [f64; 3],
    /// Rotation about z (rad).
    pub yaw: f64,
    /// Its shape (a cube for the lab's blocks).
    pub shape: super::shapes::Shape,
}

/// What is in front of the camera.
#[derive(Clone, Debug)]
pub struct Scene {
    board: Board,
    tags: Vec<(TagPlacement, TagPattern)>,
    /// Blocks on the board.
    pub blocks: Vec<BlockBody>,
    /// Printed checkerboards in view (held by the gripper for intrinsic calibration).
    pub checkerboards: Vec<Checkerboard>,
    /// AprilTags on plates in view (the tagged fixture of the 3-D accuracy study).
    pub tag_plates: Vec<TagPlate>,
    /// The blocks' shadows and highlights.
    pub lighting: Lighting,
}

/// What the lamp does beyond shading the faces: the blocks' soft shadows on the board and
/// highlights on their tops (`[noise] shadow` and `specular`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// The fraction of the board's light lost where the lamp is wholly hidden (0 = none).
    pub shadow: f64,
    /// Strength of the lamp's highlight on top faces (0 = matt).
    pub specular: f64,
}

/// Direction to the lamp (from above and a little from the front), for shading and shadows.
fn lamp_direction() -> Vector3<f64> {
    Vector3::new(0.3, 0.2, 1.0).normalize()
}

/// The lamp is a panel, not a point: its angular radius as seen from the board (rad), which
/// makes shadows soft (a penumbra of ~4 mm per 38 mm of block height).
const LAMP_RADIUS_RAD: f64 = 0.1;

/// The lamp's position for highlights (mm): the same direction, 1.8 m up.
const LAMP_AT: [f64; 3] = [200.0 + 0.3 * 1800.0, 0.2 * 1800.0, 1800.0];

/// Blinn–Phong exponent of the blocks' paint: a broad, semi-gloss lobe.
const SHININESS: i32 = 40;

/// Where one block's shadow can fall on the board: within √reach2 mm of (x, y).
#[derive(Clone, Copy, Debug)]
struct ShadowCaster {
    block: usize,
    x: f64,
    y: f64,
    reach2: f64,
}

/// Shadow rays per board point near a block: fixed directions over the lamp's disc (a Vogel
/// spiral), so frames are deterministic.
const SHADOW_RAYS: usize = 8;

/// A frame's shadow casters and the directions toward the lamp's disc.
struct Shadows {
    casters: Vec<ShadowCaster>,
    rays: [Vector3<f64>; SHADOW_RAYS],
}

/// An AprilTag printed on a thin plate with a white margin: the tagged fixture the gripper
/// holds for Checkpoint 2's 3-D accuracy study.
#[derive(Clone, Debug, PartialEq)]
pub struct TagPlate {
    /// The plate's frame in the world: origin at the tag's centre, x to the right of the
    /// printed tag, y up it, z out of the printed side (mm).
    pub frame: crate::kin::Frame,
    /// The tag's side between its outer black corners, as the detector reports them (mm).
    pub size: f64,
    /// Its id and cells.
    pub id: u32,
    pub pattern: TagPattern,
    /// White margin around the whole pattern (mm).
    pub margin: f64,
}

impl TagPlate {
    /// The tag's centre in the world (mm).
    pub fn centre(&self) -> Vector3<f64> {
        self.frame.p
    }

    /// Where the ray meets the plate, and its grey level there.
    fn hit(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, f64)> {
        let (t, local, dn) = plane_hit(&self.frame, o, d)?;
        let cell = self.size / self.pattern.border as f64;
        let half = cell * self.pattern.size as f64 / 2.0;
        if local.x.abs() > half + self.margin || local.y.abs() > half + self.margin {
            return None;
        }
        if dn > 0.0 {
            return Some((t, 120.0));
        }
        let col = ((local.x + half) / cell).floor() as i64;
        let row = ((half - local.y) / cell).floor() as i64;
        let g = match self.pattern.cell(col, row) {
            Some(v) if v <= 127 => TAG_BLACK,
            _ => TAG_WHITE,
        };
        Some((t, g))
    }
}

/// Where the ray (origin `o`, direction `d`) meets the plane z = 0 of `frame`: the distance
/// along the ray, the point in the frame's coordinates, and `d · n` (negative from the front).
fn plane_hit(
    frame: &crate::kin::Frame,
    o: &Vector3<f64>,
    d: &Vector3<f64>,
) -> Option<(f64, Vector3<f64>, f64)> {
    let n = frame.r.column(2).into_owned();
    let dn = d.dot(&n);
    if dn.abs() < 1e-12 {
        return None;
    }
    let t = (frame.p - o).dot(&n) / dn;
    if t <= 0.0 {
        return None;
    }
    Some((t, frame.r.transpose() * (o + d * t - frame.p), dn))
}

/// A printed checkerboard on a thin plate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkerboard {
    /// The plate's frame in the world: origin at the pattern's centre, x along the columns of
    /// inner corners, y along the rows, z out of the printed side (mm).
    pub frame: crate::kin::Frame,
    /// Inner corners along x.
    pub cols: usize,
    /// Inner corners along y.
    pub rows: usize,
    /// Square side (mm).
    pub square: f64,
    /// White border around the squares (mm).
    pub margin: f64,
}

impl Checkerboard {
    /// The inner corners in the world, row by row (mm).
    pub fn corners(&self) -> Vec<Vector3<f64>> {
        let mut out = Vec::with_capacity(self.cols * self.rows);
        for j in 0..self.rows {
            for i in 0..self.cols {
                let x = (i as f64 - (self.cols as f64 - 1.0) / 2.0) * self.square;
                let y = (j as f64 - (self.rows as f64 - 1.0) / 2.0) * self.square;
                out.push(self.frame.apply(&Vector3::new(x, y, 0.0)));
            }
        }
        out
    }

    /// Where the ray meets the plate, and its grey level there.
    fn hit(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, f64)> {
        let (t, local, dn) = plane_hit(&self.frame, o, d)?;
        let half_x = (self.cols + 1) as f64 * self.square / 2.0;
        let half_y = (self.rows + 1) as f64 * self.square / 2.0;
        if local.x.abs() > half_x + self.margin || local.y.abs() > half_y + self.margin {
            return None;
        }
        // The back of the plate is grey; the front is white around black and white squares.
        if dn > 0.0 {
            return Some((t, 120.0));
        }
        if local.x.abs() > half_x || local.y.abs() > half_y {
            return Some((t, TAG_WHITE));
        }
        let a = ((local.x + half_x) / self.square).floor() as i64;
        let b = ((local.y + half_y) / self.square).floor() as i64;
        Some((
            t,
            if (a + b) % 2 == 0 {
                TAG_BLACK
            } else {
                TAG_WHITE
            },
        ))
    }
}

/// One rendered frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// RGB, row-major, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// Depth in counts of `depth_scale` mm (0: no depth).
    pub depth: Vec<u16>,
    /// mm per depth count.
    pub depth_scale: f64,
}

impl Image {
    /// Grey levels (ITU-R 601 luma), row-major.
    pub fn grey(&self) -> Vec<u8> {
        crate::camera::grey_of(&self.rgb)
    }

    /// Depth at (u, v) in mm (0 where there is none).
    pub fn depth_mm(&self, u: usize, v: usize) -> f64 {
        self.depth[v * self.width + u] as f64 * self.depth_scale
    }
}

const BOARD: [f64; 3] = [214.0, 200.0, 172.0];
const LINE: [f64; 3] = [70.0, 70.0, 70.0];
const TABLE: [f64; 3] = [96.0, 92.0, 88.0];
const TAG_BLACK: f64 = 18.0;
const TAG_WHITE: f64 = 238.0;

impl Scene {
    /// The board, tags and blocks of a workcell.
    pub fn from_workcell(w: &Workcell) -> Result<Scene, String> {
        let mut tags = Vec::new();
        for t in &w.tags {
            tags.push((*t, tag_standard_41h12(t.id)?));
        }
        let blocks = w
            .blocks
            .iter()
            .map(|b| BlockBody {
                colour: b.colour.rgb(),
                size: b.size,
                base: b.base,
                yaw: b.yaw,
                shape: b.shape,
            })
            .collect();
        Ok(Scene {
            board: w.board.clone(),
            tags,
            blocks,
            checkerboards: Vec::new(),
            tag_plates: Vec::new(),
            lighting: Lighting {
                shadow: w.noise.shadow,
                specular: w.noise.specular,
            },
        })
    }

    /// Where each block's shadow can fall (its bounding sphere's shadow on the board along
    /// the lamp, widened by the penumbra) and the directions over the lamp's disc. Made once a
    /// frame; no casters when shadows are off.
    fn shadows(&self) -> Shadows {
        let l = lamp_direction();
        // The lamp disc's directions: an orthonormal pair across `l`, a Vogel spiral over it.
        let a = l.cross(&Vector3::x()).normalize();
        let b = l.cross(&a);
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let rays = std::array::from_fn(|i| {
            let rho = LAMP_RADIUS_RAD * ((i as f64 + 0.5) / SHADOW_RAYS as f64).sqrt();
            let phi = i as f64 * golden;
            (l + a * (rho * phi.cos()) + b * (rho * phi.sin())).normalize()
        });
        if self.lighting.shadow <= 0.0 {
            return Shadows {
                casters: Vec::new(),
                rays,
            };
        }
        let casters = self
            .blocks
            .iter()
            .enumerate()
            .map(|(i, blk)| {
                let [hx, hy, hz] = blk.shape.extents(blk.size);
                let c = Vector3::new(blk.base[0], blk.base[1], blk.base[2] + hz / 2.0);
                let r = (hx * hx + hy * hy + hz * hz / 4.0).sqrt();
                let top = c.z + r;
                let centre = c - l * (c.z / l.z);
                let reach = 2.0 * r / l.z + top * (LAMP_RADIUS_RAD * 1.2 + 1e-3) / l.z;
                ShadowCaster {
                    block: i,
                    x: centre.x,
                    y: centre.y,
                    reach2: reach * reach,
                }
            })
            .collect();
        Shadows { casters, rays }
    }

    /// The fraction of the lamp's disc seen from the board point `p` past the blocks (1 = in
    /// full light). Only the blocks whose shadow can reach `p` are tested.
    fn lamp_seen(&self, p: &Vector3<f64>, shadows: &Shadows) -> f64 {
        let near = |c: &&ShadowCaster| (p.x - c.x).powi(2) + (p.y - c.y).powi(2) <= c.reach2;
        if !shadows.casters.iter().any(|c| near(&c)) {
            return 1.0;
        }
        let seen = shadows
            .rays
            .iter()
            .filter(|d| {
                let o = p + *d * 0.01;
                !shadows
                    .casters
                    .iter()
                    .filter(near)
                    .any(|c| body_hit(&self.blocks[c.block], &o, d).is_some())
            })
            .count();
        seen as f64 / SHADOW_RAYS as f64
    }

    /// Colour of the board plane at (x, y) (mm).
    fn board_colour(&self, x: f64, y: f64) -> [f64; 3] {
        for (t, p) in &self.tags {
            let cell = t.size / p.border as f64;
            let half = cell * p.size as f64 / 2.0;
            let (dx, dy) = t.to_tag(x, y);
            if dx.abs() < half && dy.abs() < half {
                let col = ((dx + half) / cell).floor() as i64;
                let row = ((half - dy) / cell).floor() as i64;
                let v = if p.cell(col, row).unwrap_or(255) > 127 {
                    TAG_WHITE
                } else {
                    TAG_BLACK
                };
                return [v, v, v];
            }
        }
        let b = &self.board;
        if x < b.x[0] || x > b.x[1] || y < b.y[0] || y > b.y[1] {
            return TABLE;
        }
        // Distance to the nearest grid line, without fmod (a libm call, and the hottest thing
        // here): the coordinates are bounded, so truncation does.
        let near = |v: f64| {
            let q = v / b.grid;
            let mut i = q as i64 as f64;
            if i > q {
                i -= 1.0;
            }
            let r = (q - i) * b.grid;
            r.min(b.grid - r) < b.line_width / 2.0
        };
        if near(x) || near(y) { LINE } else { BOARD }
    }

    /// The nearest piece hit by the ray (origin, direction): distance, face normal (world) and
    /// colour.
    fn hit_block(
        &self,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
    ) -> Option<(f64, Vector3<f64>, [u8; 3])> {
        let mut best: Option<(f64, Vector3<f64>, [u8; 3])> = None;
        for b in &self.blocks {
            if let Some((t, n)) = body_hit(b, o, d)
                && best.is_none_or(|(bt, _, _)| t < bt)
            {
                best = Some((t, n, b.colour));
            }
        }
        best
    }

    /// Colour and camera-ray distance of one ray. Board points are darkened by the blocks'
    /// shadows, computed once a pixel (`lit` keeps it for the pixel's other rays).
    fn shade(
        &self,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
        shadows: Option<&Shadows>,
        lit: &mut Option<f64>,
    ) -> ([f64; 3], f64) {
        let board_t = if d.z < 0.0 { -o.z / d.z } else { f64::INFINITY };
        // A plate in front of everything else (it is held above the board).
        let plate = self
            .checkerboards
            .iter()
            .filter_map(|c| c.hit(o, d))
            .chain(self.tag_plates.iter().filter_map(|p| p.hit(o, d)))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((t, g)) = plate
            && t < board_t
            && self.hit_block(o, d).is_none_or(|(tb, _, _)| t < tb)
        {
            return ([g, g, g], t);
        }
        if let Some((t, n, col)) = self.hit_block(o, d)
            && t < board_t
        {
            // Light from above and a little from the front; faces shaded by it.
            let light = lamp_direction();
            let k = 0.45 + 0.55 * n.dot(&light).max(0.0);
            let mut c = [col[0] as f64 * k, col[1] as f64 * k, col[2] as f64 * k];
            if self.lighting.specular > 0.0 && n.z > 0.9 {
                // Blinn–Phong: the lamp's highlight where the face's normal bisects the
                // directions to the lamp and to the camera; white light, so it desaturates.
                let p = o + d * t;
                let to_lamp = (Vector3::from(LAMP_AT) - p).normalize();
                let h = (to_lamp - d.normalize()).normalize();
                let spec = self.lighting.specular * 255.0 * n.dot(&h).max(0.0).powi(SHININESS);
                for ch in &mut c {
                    *ch += spec;
                }
            }
            return (c, t);
        }
        if board_t.is_finite() {
            let p = o + d * board_t;
            let mut c = self.board_colour(p.x, p.y);
            if let Some(sh) = shadows.filter(|sh| !sh.casters.is_empty()) {
                let k = *lit.get_or_insert_with(|| {
                    1.0 - self.lighting.shadow * (1.0 - self.lamp_seen(&p, sh))
                });
                for ch in &mut c {
                    *ch *= k;
                }
            }
            return (c, board_t);
        }
        (TABLE, 0.0)
    }
}

/// The ray (origin `o`, direction `d`) against one piece: distance and world normal.
fn body_hit(b: &BlockBody, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
    // Cheap rejection by the bounding sphere.
    let [hx, hy, hz] = b.shape.extents(b.size);
    let centre = Vector3::new(b.base[0], b.base[1], b.base[2] + hz / 2.0);
    let r2 = hx * hx + hy * hy + hz * hz / 4.0;
    let oc = centre - o;
    let along = oc.dot(d) / d.norm();
    if oc.norm_squared() - along * along > r2 {
        return None;
    }
    let (s, c) = b.yaw.sin_cos();
    // Into the piece's frame: origin at its base, x along its length.
    let rel = o - Vector3::from(b.base);
    let lo = Vector3::new(c * rel.x + s * rel.y, -s * rel.x + c * rel.y, rel.z);
    let ld = Vector3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z);
    let (t, n_local) = super::shapes::intersect(b.shape, b.size, &lo, &ld)?;
    Some((
        t,
        Vector3::new(
            c * n_local.x - s * n_local.y,
            s * n_local.x + c * n_local.y,
            n_local.z,
        ),
    ))
}

/// Renders the scene through the camera; `samples` rays a side per pixel for RGB (1–8).
pub fn render(
    scene: &Scene,
    k: &Intrinsics,
    pose: &CameraPose,
    depth_scale: f64,
    samples: usize,
) -> Image {
    let (w, h) = (k.width as usize, k.height as usize);
    let n = samples.clamp(1, 8);
    let mut rgb = vec![0u8; w * h * 3];
    let mut depth = vec![0u16; w * h];
    let c2w = *pose.camera_to_world();
    let o = c2w.p;
    // Rays through the lens (undistorted), interpolated from a table: the image is what a
    // camera with this distortion records, in RGB and depth alike.
    let rays = k.ray_map();
    let rays = &rays;
    let shadows = scene.shadows();
    let shadows = &shadows;
    let workers = std::thread::available_parallelism()
        .map(|p| p.get())
        .unwrap_or(1)
        .clamp(1, 8);
    let rows_per = h.div_ceil(workers);
    std::thread::scope(|sc| {
        for (chunk, (rgb_rows, depth_rows)) in rgb
            .chunks_mut(rows_per * w * 3)
            .zip(depth.chunks_mut(rows_per * w))
            .enumerate()
        {
            sc.spawn(move || {
                let v0 = chunk * rows_per;
                for (dv, (rrow, drow)) in rgb_rows
                    .chunks_mut(w * 3)
                    .zip(depth_rows.chunks_mut(w))
                    .enumerate()
                {
                    let v = (v0 + dv) as f64;
                    for u in 0..w {
                        let mut acc = [0.0; 3];
                        let mut lit = None;
                        for sy in 0..n {
                            for sx in 0..n {
                                let du = (sx as f64 + 0.5) / n as f64 - 0.5;
                                let dvv = (sy as f64 + 0.5) / n as f64 - 0.5;
                                let d = c2w.r * rays.ray(u as f64 + du, v + dvv);
                                let (c, _) = scene.shade(&o, &d, Some(shadows), &mut lit);
                                for i in 0..3 {
                                    acc[i] += c[i];
                                }
                            }
                        }
                        let m = (n * n) as f64;
                        for i in 0..3 {
                            rrow[3 * u + i] = (acc[i] / m + 0.5).clamp(0.0, 255.0) as u8;
                        }
                        // Depth along the optical axis: the ray has camera z = 1, so z = t.
                        let d = c2w.r * rays.ray(u as f64, v);
                        let (_, t) = scene.shade(&o, &d, None, &mut None);
                        drow[u] = (t / depth_scale + 0.5).clamp(0.0, 65535.0) as u16;
                    }
                }
            });
        }
    });
    Image {
        width: w,
        height: h,
        rgb,
        depth,
        depth_scale,
    }
}

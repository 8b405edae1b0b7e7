//! The renderer's scene and what one ray sees in it: what a RealSense at the workcell's camera
//! pose sees, as RGB and aligned depth.
//!
//! Each pixel casts a ray through the lens (OpenCV convention: pixel centres at integers) and
//! meets the pieces (solids with a yaw), the arm's links and gripper, held plates, or the board
//! plane z = 0, which carries the grid lines and the tags and takes the soft shadows of
//! everything above it. RGB is supersampled (n × n rays a pixel) so that edges, and so tag
//! corners, are where geometry puts them to a fraction of a pixel; depth is the camera z (mm) of
//! the pixel centre's ray, in z16 counts of the depth scale. Which solids a ray is tested
//! against, and which pixels are drawn again, is [`super::tiles`]' job.

use super::tags::{TagPattern, tag_standard_41h12};
use crate::config::workcell::{Board, TagPlacement, Workcell};
use crate::kin::body::PaintedSolid;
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
    /// The arm's links and gripper where the arm really is.
    pub arm: Vec<PaintedSolid>,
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

/// Shadow rays per board point near a caster: fixed directions over the lamp's disc.
pub(super) const SHADOW_RAYS: usize = 8;

/// Blinn–Phong exponent of the blocks' paint: a broad, semi-gloss lobe.
const SHININESS: i32 = 40;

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
        crate::camera::model::grey_of(&self.rgb)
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
    pub fn from_workcell(w: &Workcell) -> Result<Scene, super::tags::NoSuchTag> {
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
            arm: Vec::new(),
            lighting: Lighting {
                shadow: w.noise.shadow,
                specular: w.noise.specular,
            },
        })
    }
}

/// Anything a ray can meet above the board.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum Item {
    Piece(BlockBody),
    Arm(PaintedSolid),
    Checker(Checkerboard),
    Plate(TagPlate),
}

/// What a ray met: distance along it and how the surface looks.
struct Hit<'a> {
    t: f64,
    surface: Surface<'a>,
}

enum Surface<'a> {
    /// A solid of the arm: its normal is found only if it is the nearest hit.
    Solid(&'a PaintedSolid),
    /// Paint lit by the lamp: the outward normal, the colour, and whether the lamp's
    /// highlight shows on it (the pieces' top faces).
    Painted {
        n: Vector3<f64>,
        colour: [u8; 3],
        glossy: bool,
    },
    /// A print seen as it is (plates: white, black, or the grey back).
    Flat(f64),
}

impl Item {
    /// The nearest hit ahead of `o` along `d`.
    fn hit(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<Hit<'_>> {
        match self {
            Item::Piece(b) => body_hit(b, o, d).map(|(t, n)| Hit {
                t,
                surface: Surface::Painted {
                    n,
                    colour: b.colour,
                    glossy: true,
                },
            }),
            Item::Arm(a) => a.solid.distance(o, d).map(|t| Hit {
                t,
                surface: Surface::Solid(a),
            }),
            Item::Checker(c) => c.hit(o, d).map(|(t, g)| Hit {
                t,
                surface: Surface::Flat(g),
            }),
            Item::Plate(p) => p.hit(o, d).map(|(t, g)| Hit {
                t,
                surface: Surface::Flat(g),
            }),
        }
    }

    /// Whether the ray meets the item at all (a shadow ray's question).
    fn blocks(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> bool {
        match self {
            Item::Arm(a) => a.solid.distance(o, d).is_some(),
            other => other.hit(o, d).is_some(),
        }
    }

    /// Spheres that hold the whole item (centre, radius; mm), for culling.
    pub(super) fn bounding_spheres(&self, out: &mut Vec<(Vector3<f64>, f64)>) {
        match self {
            Item::Piece(b) => {
                let [hx, hy, hz] = b.shape.extents(b.size);
                let c = Vector3::new(b.base[0], b.base[1], b.base[2] + hz / 2.0);
                out.push((c, (hx * hx + hy * hy + hz * hz / 4.0).sqrt()));
            }
            Item::Arm(a) => a.solid.bounding_spheres(out),
            Item::Checker(c) => {
                let hx = (c.cols + 1) as f64 * c.square / 2.0 + c.margin;
                let hy = (c.rows + 1) as f64 * c.square / 2.0 + c.margin;
                out.push((c.frame.p, (hx * hx + hy * hy).sqrt() + 1.0));
            }
            Item::Plate(p) => {
                let half = p.size / p.pattern.border as f64 * p.pattern.size as f64 / 2.0;
                out.push((p.frame.p, (half + p.margin) * 2f64.sqrt() + 1.0));
            }
        }
    }
}

impl Scene {
    /// Everything above the board, in a fixed order: pieces, the arm, plates.
    pub(super) fn items(&self) -> Vec<Item> {
        self.blocks
            .iter()
            .map(|b| Item::Piece(*b))
            .chain(self.arm.iter().map(|a| Item::Arm(*a)))
            .chain(self.checkerboards.iter().map(|c| Item::Checker(*c)))
            .chain(self.tag_plates.iter().map(|p| Item::Plate(p.clone())))
            .collect()
    }

    /// Whether `other` has the same board, tags and lighting (what a cache may keep).
    pub(super) fn same_setting(&self, other: &Scene) -> bool {
        self.board == other.board && self.tags == other.tags && self.lighting == other.lighting
    }

    /// The tags (index into the scene's list) and their reach from the tag's centre (mm): the
    /// printed square's half diagonal.
    pub(super) fn tag_reach(&self) -> Vec<([f64; 2], f64)> {
        self.tags
            .iter()
            .map(|(t, p)| {
                let half = t.size / p.border as f64 * p.size as f64 / 2.0;
                ([t.centre[0], t.centre[1]], half * 2f64.sqrt())
            })
            .collect()
    }

    /// The fraction of the lamp's disc seen from the board point `p` past `casters` (1 = in
    /// full light).
    fn lamp_seen(&self, p: &Vector3<f64>, view: &TileView<'_>) -> f64 {
        let seen = lamp_rays()
            .iter()
            .zip(view.casters)
            .filter(|(d, casters)| {
                let o = p + *d * 0.01;
                !casters
                    .iter()
                    .any(|&i| view.items[i as usize].blocks(&o, d))
            })
            .count();
        seen as f64 / SHADOW_RAYS as f64
    }

    /// Colour of the board plane at (x, y) (mm), with the tags in `tags` printed on it.
    fn board_colour(&self, x: f64, y: f64, tags: &[u16]) -> [f64; 3] {
        for &i in tags {
            let (t, p) = &self.tags[i as usize];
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
        if near(x - b.grid_origin[0]) || near(y - b.grid_origin[1]) {
            LINE
        } else {
            BOARD
        }
    }

    /// Colour and camera-ray distance of one ray, tested against the items in `near` (the
    /// ones it can meet), with board points shadowed by `casters` (computed once a pixel:
    /// `lit` keeps it for the pixel's other rays). With `lit = None` the ray is a depth ray:
    /// the distance alone, and the colour black.
    pub(super) fn shade(
        &self,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
        view: &TileView<'_>,
        lit: Option<&mut Option<f64>>,
    ) -> ([f64; 3], f64) {
        let board_t = if d.z < 0.0 { -o.z / d.z } else { f64::INFINITY };
        let mut best: Option<Hit> = None;
        for &i in view.near {
            if let Some(h) = view.items[i as usize].hit(o, d)
                && h.t < board_t
                && best.as_ref().is_none_or(|b| h.t < b.t)
            {
                best = Some(h);
            }
        }
        let Some(lit) = lit else {
            // A depth ray: only the distance matters.
            return match best {
                Some(h) => ([0.0; 3], h.t),
                None if board_t.is_finite() => ([0.0; 3], board_t),
                None => ([0.0; 3], 0.0),
            };
        };
        if let Some(h) = best {
            let (n, colour, glossy) = match h.surface {
                Surface::Flat(g) => return ([g, g, g], h.t),
                Surface::Solid(a) => (a.solid.normal_at(&(o + d * h.t)), a.colour, false),
                Surface::Painted { n, colour, glossy } => (n, colour, glossy),
            };
            // Light from above and a little from the front; faces shaded by it.
            let light = lamp_direction();
            let k = 0.45 + 0.55 * n.dot(&light).max(0.0);
            let mut c = [
                colour[0] as f64 * k,
                colour[1] as f64 * k,
                colour[2] as f64 * k,
            ];
            if glossy && self.lighting.specular > 0.0 && n.z > 0.9 {
                // Blinn–Phong: the lamp's highlight where the face's normal bisects the
                // directions to the lamp and to the camera; white light, so it desaturates.
                let p = o + d * h.t;
                let to_lamp = (Vector3::from(LAMP_AT) - p).normalize();
                let half = (to_lamp - d.normalize()).normalize();
                let spec = self.lighting.specular * 255.0 * n.dot(&half).max(0.0).powi(SHININESS);
                for ch in &mut c {
                    *ch += spec;
                }
            }
            return (c, h.t);
        }
        if board_t.is_finite() {
            let p = o + d * board_t;
            let mut c = self.board_colour(p.x, p.y, view.tags);
            if self.lighting.shadow > 0.0 && view.casters.iter().any(|c| !c.is_empty()) {
                let k = *lit.get_or_insert_with(|| {
                    1.0 - self.lighting.shadow * (1.0 - self.lamp_seen(&p, view))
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

/// What one tile's rays are tested against: indices into `items`.
pub(super) struct TileView<'a> {
    pub items: &'a [Item],
    /// Items a ray through the tile can meet.
    pub near: &'a [u16],
    /// For each lamp ray, the items whose shadow along it can fall on the board seen in the
    /// tile.
    pub casters: [&'a [u16]; SHADOW_RAYS],
    /// Tags printed on the board seen in the tile (index into the scene's tags).
    pub tags: &'a [u16],
}

/// The directions toward the lamp's disc: fixed (a Vogel spiral), so frames are deterministic.
pub(super) fn lamp_rays() -> &'static [Vector3<f64>; SHADOW_RAYS] {
    static RAYS: std::sync::OnceLock<[Vector3<f64>; SHADOW_RAYS]> = std::sync::OnceLock::new();
    RAYS.get_or_init(|| {
        let l = lamp_direction();
        // An orthonormal pair across `l`, a Vogel spiral over the disc.
        let a = l.cross(&Vector3::x()).normalize();
        let b = l.cross(&a);
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        std::array::from_fn(|i| {
            let rho = LAMP_RADIUS_RAD * ((i as f64 + 0.5) / SHADOW_RAYS as f64).sqrt();
            let phi = i as f64 * golden;
            (l + a * (rho * phi.cos()) + b * (rho * phi.sin())).normalize()
        })
    })
}

/// Where a sphere (centre, radius; mm) can shadow the board along any of the lamp rays: a
/// circle (x, y, radius; mm) on z = 0. Along one direction d the shadow is an ellipse around
/// `c − d·c.z/d.z` with semi-axes r and r/d.z, so the circle around the central direction's
/// point that reaches every ray's ellipse holds them all.
pub(super) fn shadow_circle(c: &Vector3<f64>, r: f64) -> [f64; 3] {
    let l = lamp_direction();
    let centre = c - l * (c.z / l.z);
    let reach = lamp_rays()
        .iter()
        .map(|d| {
            let at = c - d * (c.z / d.z);
            (at - centre).xy().norm() + r / d.z
        })
        .fold(0.0, f64::max);
    [centre.x, centre.y, reach + 0.5]
}

/// The sphere's shadow along each lamp ray alone: circles (x, y, radius; mm) on z = 0 that
/// hold the ellipse around `c − d·c.z/d.z` with semi-axes r and r/d.z.
pub(super) fn shadow_circles(c: &Vector3<f64>, r: f64) -> [[f64; 3]; SHADOW_RAYS] {
    let rays = lamp_rays();
    std::array::from_fn(|i| {
        let d = rays[i];
        let at = c - d * (c.z / d.z);
        [at.x, at.y, r / d.z + 0.5]
    })
}

/// The ray (origin `o`, direction `d`) against one piece: distance and world normal.
fn body_hit(b: &BlockBody, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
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

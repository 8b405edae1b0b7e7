//! The renderer's tiles: which solids each 16 × 16 block of pixels can see or be shadowed by,
//! and the incremental renderer that draws only the tiles that changed over a cached picture
//! of what stands still.
//!
//! Every tile has a cone (the rays through its pixels) and a footprint (where those rays meet
//! the board). An item (piece, arm link, plate) touches a tile when one of its bounding spheres
//! is inside the cone, or when its shadow along the lamp's rays can reach the footprint; a ray
//! is only tested against the items touching its tile. The tests are conservative, so a tile
//! that no changed item touches looks exactly as it did: [`Renderer::render`] keeps a picture of
//! the items that have stood still for [`BAKE_AFTER`] frames and draws again only the tiles the
//! others touch. Its frames are byte for byte the full render of the same scene (tested).

use super::render::{Image, Item, SHADOW_RAYS, Scene, TileView, shadow_circle, shadow_circles};
use crate::camera::model::{CameraPose, Intrinsics, RayMap};
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A tile's side (px).
pub const TILE: usize = 16;

/// Frames an item must stay unchanged before it joins the cached picture: a piece put down
/// joins it at once, the arm when it rests (the gripper's dwell), not between two ticks.
pub const BAKE_AFTER: u32 = 15;

/// The rays through one tile: a cone around `dir` of half-angle α, and where they meet z = 0.
#[derive(Clone, Copy, Debug)]
struct Cone {
    dir: Vector3<f64>,
    cos_a: f64,
    sin_a: f64,
    /// A circle (x, y, radius; mm) on the board holding every point the tile sees on it;
    /// `None` when some ray misses the board plane.
    foot: Option<[f64; 3]>,
}

/// A tile drawn by a worker: its index, RGB and depth, row by row.
type DrawnTile = (usize, Vec<u8>, Vec<u16>);

/// One bounding sphere of an item, prepared for the tile tests.
struct Sphere {
    item: u16,
    /// Unit direction from the camera and distance (mm).
    dir: Vector3<f64>,
    dist: f64,
    radius: f64,
    /// Its shadow's circle on the board along any lamp ray, if it can cast one.
    shadow: Option<[f64; 3]>,
    /// Its shadow along each lamp ray.
    per_ray: [[f64; 3]; SHADOW_RAYS],
}

impl Sphere {
    fn sees(&self, c: &Cone) -> bool {
        if self.dist <= self.radius {
            return true;
        }
        let sin_b = self.radius / self.dist;
        let cos_b = (1.0 - sin_b * sin_b).sqrt();
        // Within α + β of the cone's axis: cos θ ≥ cos(α + β).
        self.dir.dot(&c.dir) >= c.cos_a * cos_b - c.sin_a * sin_b
    }

    fn shades(&self, c: &Cone) -> bool {
        match (self.shadow, c.foot) {
            (None, _) => false,
            (Some(_), None) => true,
            (Some(s), Some(f)) => circles_meet(&s, &f),
        }
    }

    /// Whether its shadow along lamp ray `i` can reach the cone's footprint.
    fn shades_along(&self, i: usize, c: &Cone) -> bool {
        match (self.shadow, c.foot) {
            (None, _) => false,
            (Some(_), None) => true,
            (Some(_), Some(f)) => circles_meet(&self.per_ray[i], &f),
        }
    }
}

fn circles_meet([x, y, r]: &[f64; 3], [fx, fy, fr]: &[f64; 3]) -> bool {
    (x - fx).powi(2) + (y - fy).powi(2) <= (r + fr).powi(2)
}

/// What the cached picture holds: the items drawn in it and the pixels.
struct Cache {
    setting: Scene,
    items: Vec<Item>,
    rgb: Vec<u8>,
    depth: Vec<u16>,
}

/// Renders frame after frame of one camera, drawing only what changed.
pub struct Renderer {
    width: usize,
    height: usize,
    cols: usize,
    rows: usize,
    origin: Vector3<f64>,
    rot: Matrix3<f64>,
    rays: Arc<RayMap>,
    cones: Vec<Cone>,
    depth_scale: f64,
    samples: usize,
    cache: Option<Cache>,
    /// The last frame's items and how many frames each has been unchanged.
    history: Vec<(Item, u32)>,
    /// Tiles drawn for the last frame (the picture's and the cache's).
    drawn: usize,
}

impl Renderer {
    /// A renderer for a camera with intrinsics `k` at `pose`; depth in counts of `depth_scale`
    /// mm; `samples` RGB rays a side per pixel (1–8).
    pub fn new(k: &Intrinsics, pose: &CameraPose, depth_scale: f64, samples: usize) -> Renderer {
        let (width, height) = (k.width as usize, k.height as usize);
        let c2w = *pose.camera_to_world();
        let mut r = Renderer {
            width,
            height,
            cols: width.div_ceil(TILE),
            rows: height.div_ceil(TILE),
            origin: c2w.p,
            rot: c2w.r,
            rays: k.ray_map(),
            cones: Vec::new(),
            depth_scale,
            samples: samples.clamp(1, MAX_SAMPLES),
            cache: None,
            history: Vec::new(),
            drawn: 0,
        };
        r.cones = (0..r.cols * r.rows).map(|t| r.cone(t)).collect();
        r
    }

    /// Tiles across and down.
    pub fn tiles(&self) -> (usize, usize) {
        (self.cols, self.rows)
    }

    /// How many tiles the last [`Self::render`] drew (0 when nothing changed).
    pub fn tiles_drawn(&self) -> usize {
        self.drawn
    }

    /// The pixel rectangle of tile `t`: [u0, u1) × [v0, v1).
    fn rect(&self, t: usize) -> (usize, usize, usize, usize) {
        let (tx, ty) = (t % self.cols, t / self.cols);
        let (u0, v0) = (tx * TILE, ty * TILE);
        (
            u0,
            v0,
            (u0 + TILE).min(self.width),
            (v0 + TILE).min(self.height),
        )
    }

    /// The world direction of the ray at pixel (u, v).
    fn world_ray(&self, u: f64, v: f64) -> Vector3<f64> {
        self.rot * self.rays.ray(u, v)
    }

    /// Tile `t`'s cone and footprint from rays along its pixels' outer edges, widened: the
    /// lens maps the rectangle smoothly, so its inside stays within its edge's rays.
    fn cone(&self, t: usize) -> Cone {
        let (u0, v0, u1, v1) = self.rect(t);
        self.cone_of(u0, v0, u1, v1)
    }

    /// The cone and footprint of the pixels [u0, u1) × [v0, v1).
    fn cone_of(&self, u0: usize, v0: usize, u1: usize, v1: usize) -> Cone {
        let (a0, b0) = (u0 as f64 - 0.5, v0 as f64 - 0.5);
        let (a1, b1) = (u1 as f64 - 0.5, v1 as f64 - 0.5);
        let dir = self.world_ray((a0 + a1) / 2.0, (b0 + b1) / 2.0).normalize();
        let mut edge = Vec::with_capacity(32);
        for i in 0..=8 {
            let f = i as f64 / 8.0;
            edge.push((a0 + (a1 - a0) * f, b0));
            edge.push((a0 + (a1 - a0) * f, b1));
            edge.push((a0, b0 + (b1 - b0) * f));
            edge.push((a1, b0 + (b1 - b0) * f));
        }
        let mut cos_min: f64 = 1.0;
        let mut feet = Vec::with_capacity(edge.len());
        let mut misses = false;
        for (u, v) in edge {
            let d = self.world_ray(u, v);
            cos_min = cos_min.min(d.normalize().dot(&dir));
            if d.z < -1e-9 {
                let p = self.origin + d * (-self.origin.z / d.z);
                feet.push([p.x, p.y]);
            } else {
                misses = true;
            }
        }
        let a = cos_min.clamp(-1.0, 1.0).acos() * 1.05 + 1e-4;
        let foot = (!misses && !feet.is_empty()).then(|| {
            let n = feet.len() as f64;
            let cx = feet.iter().map(|p| p[0]).sum::<f64>() / n;
            let cy = feet.iter().map(|p| p[1]).sum::<f64>() / n;
            let r = feet
                .iter()
                .map(|p| ((p[0] - cx).powi(2) + (p[1] - cy).powi(2)).sqrt())
                .fold(0.0, f64::max);
            [cx, cy, r * 1.05 + 1.0]
        });
        Cone {
            dir,
            cos_a: a.cos(),
            sin_a: a.sin(),
            foot,
        }
    }

    /// The bounding spheres of `items`, ready for the tile tests.
    fn spheres(&self, scene: &Scene, items: &[Item]) -> Vec<Sphere> {
        let shadows = scene.lighting.shadow > 0.0;
        let mut raw = Vec::new();
        let mut out = Vec::new();
        for (i, item) in items.iter().enumerate() {
            raw.clear();
            item.bounding_spheres(&mut raw);
            for (c, r) in &raw {
                let v = c - self.origin;
                let dist = v.norm();
                out.push(Sphere {
                    item: i as u16,
                    dir: if dist > 0.0 { v / dist } else { Vector3::z() },
                    dist,
                    radius: *r,
                    shadow: (shadows && c.z + r > 0.0).then(|| shadow_circle(c, *r)),
                    per_ray: shadow_circles(c, *r),
                });
            }
        }
        out
    }

    /// The tiles any of `items` touches (seen or shadowed), in order.
    fn touched(&self, scene: &Scene, items: &[Item]) -> Vec<usize> {
        let spheres = self.spheres(scene, items);
        (0..self.cones.len())
            .filter(|&t| {
                let c = &self.cones[t];
                spheres.iter().any(|s| s.sees(c) || s.shades(c))
            })
            .collect()
    }

    /// The whole scene, every tile drawn (and kept as the cache for [`Self::render`]).
    pub fn render_full(&self, scene: &Scene) -> Image {
        let items = scene.items();
        let all: Vec<usize> = (0..self.cones.len()).collect();
        let mut rgb = vec![0u8; self.width * self.height * 3];
        let mut depth = vec![0u16; self.width * self.height];
        self.draw(scene, &items, &all, &mut rgb, &mut depth);
        self.image(rgb, depth)
    }

    fn image(&self, rgb: Vec<u8>, depth: Vec<u16>) -> Image {
        Image {
            width: self.width,
            height: self.height,
            rgb,
            depth,
            depth_scale: self.depth_scale,
        }
    }

    /// The next frame of `scene`: the cached picture with the tiles that changed drawn again.
    pub fn render(&mut self, scene: &Scene) -> Image {
        let items = scene.items();
        // How long each item has stood still.
        let mut unused: Vec<bool> = vec![true; self.history.len()];
        let history: Vec<(Item, u32)> = items
            .iter()
            .map(|it| {
                let still = self
                    .history
                    .iter()
                    .enumerate()
                    .find(|(j, (h, _))| unused[*j] && h == it)
                    .map(|(j, (_, n))| (j, *n));
                match still {
                    Some((j, n)) => {
                        unused[j] = false;
                        (it.clone(), n.saturating_add(1))
                    }
                    None => (it.clone(), 0),
                }
            })
            .collect();
        self.history = history;
        self.drawn = 0;
        let fresh = match &self.cache {
            Some(c) => !c.setting.same_setting(scene),
            None => true,
        };
        if fresh {
            let all: Vec<usize> = (0..self.cones.len()).collect();
            let mut rgb = vec![0u8; self.width * self.height * 3];
            let mut depth = vec![0u16; self.width * self.height];
            self.draw(scene, &items, &all, &mut rgb, &mut depth);
            self.drawn = all.len();
            let mut setting = scene.clone();
            setting.blocks.clear();
            setting.arm.clear();
            setting.checkerboards.clear();
            setting.tag_plates.clear();
            let img = self.image(rgb.clone(), depth.clone());
            self.cache = Some(Cache {
                setting,
                items,
                rgb,
                depth,
            });
            return img;
        }
        let Some(mut cache) = self.cache.take() else {
            return self.render_full(scene);
        };
        // The cache keeps what is still there and takes in what has rested long enough; it
        // lists its items in the frame's order, so a tile's items come in the same order
        // whether it is drawn now or was drawn into the cache.
        let mut in_cache = vec![false; items.len()];
        let mut gone = Vec::new();
        for c in &cache.items {
            match (0..items.len()).find(|&j| !in_cache[j] && items[j] == *c) {
                Some(j) => in_cache[j] = true,
                None => gone.push(c.clone()),
            }
        }
        let added: Vec<usize> = (0..items.len())
            .filter(|&j| !in_cache[j] && self.history[j].1 >= BAKE_AFTER)
            .collect();
        if !gone.is_empty() || !added.is_empty() {
            let mut changed = gone;
            for &j in &added {
                in_cache[j] = true;
                changed.push(items[j].clone());
            }
            let baked: Vec<Item> = (0..items.len())
                .filter(|&j| in_cache[j])
                .map(|j| items[j].clone())
                .collect();
            let tiles = self.touched(scene, &changed);
            self.draw(scene, &baked, &tiles, &mut cache.rgb, &mut cache.depth);
            self.drawn += tiles.len();
            cache.items = baked;
        }
        // The frame: the cache where nothing moving reaches, drawn again where it does.
        let moving: Vec<Item> = (0..items.len())
            .filter(|&j| !in_cache[j])
            .map(|j| items[j].clone())
            .collect();
        let mut rgb = cache.rgb.clone();
        let mut depth = cache.depth.clone();
        if !moving.is_empty() {
            let tiles = self.touched(scene, &moving);
            self.draw(scene, &items, &tiles, &mut rgb, &mut depth);
            self.drawn += tiles.len();
        }
        self.cache = Some(cache);
        self.image(rgb, depth)
    }

    /// Draws `tiles` of the scene made of `items` into the frame's buffers, on every core.
    fn draw(
        &self,
        scene: &Scene,
        items: &[Item],
        tiles: &[usize],
        rgb: &mut [u8],
        depth: &mut [u16],
    ) {
        if tiles.is_empty() {
            return;
        }
        let spheres = self.spheres(scene, items);
        let tags = scene.tag_reach();
        let next = AtomicUsize::new(0);
        let workers = std::thread::available_parallelism()
            .map(|p| p.get())
            .unwrap_or(1)
            .clamp(1, 8)
            .min(tiles.len());
        let done: Vec<Vec<DrawnTile>> = std::thread::scope(|sc| {
            let handles: Vec<_> = (0..workers)
                .map(|_| {
                    sc.spawn(|| {
                        let mut out = Vec::new();
                        let mut lists = Lists::default();
                        loop {
                            let i = next.fetch_add(1, Ordering::Relaxed);
                            let Some(&t) = tiles.get(i) else {
                                break;
                            };
                            lists.fill(&spheres, &self.cones[t], &tags);
                            let rect = self.rect(t);
                            let w = rect.2 - rect.0;
                            let mut trgb = vec![0u8; w * (rect.3 - rect.1) * 3];
                            let mut tdepth = vec![0u16; w * (rect.3 - rect.1)];
                            let view = lists.view(items);
                            self.draw_rect(scene, &view, rect, &mut trgb, &mut tdepth);
                            out.push((t, trgb, tdepth));
                        }
                        out
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_default())
                .collect()
        });
        for (t, trgb, tdepth) in done.into_iter().flatten() {
            let (u0, v0, u1, v1) = self.rect(t);
            let w = u1 - u0;
            for (row, v) in (v0..v1).enumerate() {
                let at = v * self.width + u0;
                rgb[3 * at..3 * (at + w)].copy_from_slice(&trgb[3 * row * w..3 * (row + 1) * w]);
                depth[at..at + w].copy_from_slice(&tdepth[row * w..(row + 1) * w]);
            }
        }
    }

    /// The pixels of `rect` ([u0, u1) × [v0, v1)), row by row, into buffers as wide as it.
    fn draw_rect(
        &self,
        scene: &Scene,
        view: &TileView<'_>,
        (u0, v0, u1, v1): (usize, usize, usize, usize),
        rgb: &mut [u8],
        depth: &mut [u16],
    ) {
        let n = self.samples;
        let o = self.origin;
        for v in v0..v1 {
            let vf = v as f64;
            for u in u0..u1 {
                let uf = u as f64;
                let mut lit = None;
                // The pixel's centre ray and its steps in the world: each sample's ray is
                // a multiply-add away.
                let (centre, su, sv) = self.rays.ray_with_steps(uf, vf);
                let centre = self.rot * centre;
                let steps = (
                    self.rot * Vector3::new(su[0], su[1], 0.0),
                    self.rot * Vector3::new(sv[0], sv[1], 0.0),
                );
                let sample = |k: usize, lit: &mut Option<_>| {
                    grid_mean(k, |du, dv| {
                        let d = centre + steps.0 * du + steps.1 * dv;
                        scene.shade(&o, &d, view, Some(lit)).0
                    })
                };
                let (mut acc, spread) = sample(n, &mut lit);
                // A pixel an edge crosses (its samples disagree) is sampled again on a grid
                // twice as fine: a camera's pixel integrates its whole area, and the corners of
                // a checkerboard or a tag are only as exact as their edges (2 × 2 samples
                // leave 0.09 px of corner noise, 4 × 4 0.05 px). Flat pixels, most of a frame,
                // keep their n × n.
                if (2..MAX_SAMPLES).contains(&n) && spread > EDGE_SPREAD {
                    acc = sample((2 * n).min(MAX_SAMPLES), &mut lit).0;
                }
                let at = (v - v0) * (u1 - u0) + (u - u0);
                for (i, a) in acc.iter().enumerate() {
                    rgb[3 * at + i] = (a + 0.5).clamp(0.0, 255.0) as u8;
                }
                // Depth along the optical axis: the ray has camera z = 1, so z = t.
                let (_, z) = scene.shade(&o, &centre, view, None);
                depth[at] = (z / self.depth_scale + 0.5).clamp(0.0, 65535.0) as u16;
            }
        }
    }
}

/// The most RGB samples a side per pixel.
const MAX_SAMPLES: usize = 8;

/// A pixel whose samples differ by more than this (grey levels, in any channel) is crossed by
/// an edge and sampled again more finely.
const EDGE_SPREAD: f64 = 12.0;

/// The mean colour of `shade` over a `k` × `k` grid of sample offsets within a pixel (−0.5..0.5
/// px each way), and the largest difference between two samples in any channel.
fn grid_mean(k: usize, mut shade: impl FnMut(f64, f64) -> [f64; 3]) -> ([f64; 3], f64) {
    let mut acc = [0.0; 3];
    let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
    for sy in 0..k {
        for sx in 0..k {
            let du = (sx as f64 + 0.5) / k as f64 - 0.5;
            let dv = (sy as f64 + 0.5) / k as f64 - 0.5;
            let c = shade(du, dv);
            for i in 0..3 {
                acc[i] += c[i];
                lo[i] = lo[i].min(c[i]);
                hi[i] = hi[i].max(c[i]);
            }
        }
    }
    let m = (k * k) as f64;
    let spread = (0..3).map(|i| hi[i] - lo[i]).fold(0.0, f64::max);
    (acc.map(|a| a / m), spread)
}

/// The items a block of pixels is tested against (indices into the frame's items).
#[derive(Default)]
struct Lists {
    near: Vec<u16>,
    casters: [Vec<u16>; SHADOW_RAYS],
    tags: Vec<u16>,
}

impl Lists {
    /// The lists of the pixels in `cone`, and the tags (centre, reach) whose print can be
    /// seen there.
    fn fill(&mut self, spheres: &[Sphere], cone: &Cone, tags: &[([f64; 2], f64)]) {
        self.near.clear();
        self.casters.iter_mut().for_each(Vec::clear);
        self.tags.clear();
        for s in spheres {
            if self.near.last() != Some(&s.item) && s.sees(cone) {
                self.near.push(s.item);
            }
            if s.shades(cone) {
                for (k, list) in self.casters.iter_mut().enumerate() {
                    if list.last() != Some(&s.item) && s.shades_along(k, cone) {
                        list.push(s.item);
                    }
                }
            }
        }
        for (k, ([x, y], reach)) in tags.iter().enumerate() {
            let seen = cone
                .foot
                .is_none_or(|f| circles_meet(&[*x, *y, *reach], &f));
            if seen {
                self.tags.push(k as u16);
            }
        }
    }

    fn view<'a>(&'a self, items: &'a [Item]) -> TileView<'a> {
        TileView {
            items,
            near: &self.near,
            casters: std::array::from_fn(|k| self.casters[k].as_slice()),
            tags: &self.tags,
        }
    }
}

/// Renders the whole scene through the camera; `samples` rays a side per pixel for RGB (1–8).
/// The same picture as [`Renderer::render`] draws frame after frame.
pub fn render(
    scene: &Scene,
    k: &Intrinsics,
    pose: &CameraPose,
    depth_scale: f64,
    samples: usize,
) -> Image {
    Renderer::new(k, pose, depth_scale, samples).render_full(scene)
}

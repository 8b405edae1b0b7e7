//! Block detection on frames from a renderer that is not ours (issue 16: "the simulator is not the
//! judge"). This file has its own small ray caster, sharing no code with `src/sim/`: a pinhole
//! camera placed by a look-at (not the workcell's pose), its own paint colours, its own light,
//! the board plane with its grid and dark tag squares, cubes as oriented boxes whose **side faces
//! keep their depth** (no holes anywhere), depth along the optical axis with Gaussian noise
//! growing with range² (σ at 1 m of 0.5, 1.5 and 2.5 mm), z16 at 0.25 mm a count, colour
//! antialiased 2×2, sharp edges. Layouts: random singles, stacks up to three, touching pairs of
//! two colours (gap 0–7 mm), blocks of one colour touching (a staggered row of three 0–3 mm
//! apart, a pair 1–3 mm apart: every block found; a pair flush with no gap, which is one
//! rectangle as an arch is: reported as "one piece … or two … with no seam"), small cubes with a
//! large one beside them on the camera's side (part of their top hidden), lines at a 45 mm
//! pitch, and upright bars with a small cube's top (60 and 63 mm tall) that must not be taken for
//! blocks, and a brown cube (no colour of the palette: refused with its hue named). The detector gets the true camera pose (this is about blocks, not
//! calibration) and the workcell's own `[vision]` and `[cubes]`. A last test puts the six paints
//! under a warm light and checks the colour windows fitted on the frame (`calib.colours()`).

use crate::common;

use armlab::camera::Frame;
use armlab::camera::model::{CameraPose, Intrinsics};
use armlab::config::workcell::load_workcell;
use armlab::kin::Frame as Pose;
use armlab::vision::blocks::detect;
use armlab::vision::geometry::DepthCorrection;
use nalgebra::{Matrix3, Vector3};

/// xorshift64*: the caster's own random numbers.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.next().max(1e-12), self.next());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// A cube: colour name, paint, side, centre of its bottom face, yaw; a bar stands `tall` more
/// than its side (a 25 mm bar 60 mm tall has `tall` 35); `flush`: one of two of one colour
/// side by side with no gap, which must be reported as what it may be (one piece or two).
#[derive(Clone, Debug)]
struct Cube {
    colour: &'static str,
    paint: [f64; 3],
    side: f64,
    base: [f64; 3],
    yaw: f64,
    tall: f64,
    flush: bool,
}

/// This caster's paints: not the workcell's RGB, as another person's renderer would choose.
const PAINTS: [(&str, [f64; 3]); 6] = [
    ("red", [196.0, 28.0, 36.0]),
    ("orange", [232.0, 118.0, 24.0]),
    ("yellow", [228.0, 196.0, 30.0]),
    ("green", [36.0, 146.0, 66.0]),
    ("blue", [28.0, 72.0, 186.0]),
    ("purple", [104.0, 48.0, 146.0]),
];

/// A paint of none of the palette's colours: a brown cube.
const BROWN: [f64; 3] = [118.0, 70.0, 38.0];

impl Cube {
    fn top(&self) -> f64 {
        self.base[2] + self.side + self.tall
    }

    /// The ray (o, d) against the box: distance and world normal of the nearest hit.
    fn hit(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let (s, c) = self.yaw.sin_cos();
        let r = o - Vector3::from(self.base);
        let lo = [c * r.x + s * r.y, -s * r.x + c * r.y, r.z];
        let ld = [c * d.x + s * d.y, -s * d.x + c * d.y, d.z];
        let h = self.side / 2.0;
        let (min, max) = ([-h, -h, 0.0], [h, h, self.side + self.tall]);
        let (mut t0, mut t1, mut axis) = (f64::NEG_INFINITY, f64::INFINITY, 0usize);
        let mut sign = 1.0;
        for k in 0..3 {
            if ld[k].abs() < 1e-12 {
                if lo[k] < min[k] || lo[k] > max[k] {
                    return None;
                }
                continue;
            }
            let (mut a, mut b) = ((min[k] - lo[k]) / ld[k], (max[k] - lo[k]) / ld[k]);
            let mut sg = -1.0;
            if a > b {
                std::mem::swap(&mut a, &mut b);
                sg = 1.0;
            }
            if a > t0 {
                t0 = a;
                axis = k;
                sign = sg;
            }
            t1 = t1.min(b);
        }
        if t0 > t1 || t0 <= 0.0 {
            return None;
        }
        let mut n = [0.0; 3];
        n[axis] = sign;
        Some((
            t0,
            Vector3::new(c * n[0] - s * n[1], s * n[0] + c * n[1], n[2]),
        ))
    }
}

struct Caster {
    k: Intrinsics,
    w2c: Pose,
    eye: Vector3<f64>,
    cubes: Vec<Cube>,
    tags: Vec<[f64; 2]>,
    tag_size: f64,
    board: ([f64; 2], [f64; 2], f64),
}

impl Caster {
    fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let dc = Vector3::new(
            (u - self.k.cx) / self.k.fx,
            (v - self.k.cy) / self.k.fy,
            1.0,
        );
        self.w2c.r.transpose() * dc
    }

    /// Colour and camera z of one ray.
    fn trace(&self, d: &Vector3<f64>) -> ([f64; 3], f64) {
        let to_camera_z = |t: f64| t; // the ray has camera z = 1
        let mut best: Option<(f64, Vector3<f64>, [f64; 3])> = None;
        for c in &self.cubes {
            if let Some((t, n)) = c.hit(&self.eye, d)
                && best.as_ref().is_none_or(|b| t < b.0)
            {
                best = Some((t, n, c.paint));
            }
        }
        // Light from the left and behind the camera, and a soft ambient.
        let light = Vector3::new(-0.25, 0.35, 1.0).normalize();
        if let Some((t, n, p)) = best {
            let k = 0.38 + 0.62 * n.dot(&light).max(0.0);
            return ([p[0] * k, p[1] * k, p[2] * k], to_camera_z(t));
        }
        if d.z >= 0.0 {
            return ([60.0, 60.0, 60.0], 0.0);
        }
        let t = -self.eye.z / d.z;
        let p = self.eye + d * t;
        let (bx, by, grid) = self.board;
        let g = if p.x < bx[0] || p.x > bx[1] || p.y < by[0] || p.y > by[1] {
            [70.0, 66.0, 60.0]
        } else if self.tags.iter().any(|c| {
            (p.x - c[0]).abs() < self.tag_size / 2.0 && (p.y - c[1]).abs() < self.tag_size / 2.0
        }) {
            [25.0, 25.0, 25.0]
        } else {
            let line = |x: f64| {
                let r = x.rem_euclid(grid);
                r.min(grid - r) < 0.8
            };
            if line(p.x) || line(p.y) {
                [45.0, 45.0, 45.0]
            } else {
                [205.0, 200.0, 190.0]
            }
        };
        (g, to_camera_z(t))
    }

    fn render(&self, sigma_at_1m: f64, seed: u64) -> Frame {
        let (w, h) = (self.k.width as usize, self.k.height as usize);
        let mut rgb = vec![0u8; w * h * 3];
        let mut depth = vec![0u16; w * h];
        let scale = 0.25;
        std::thread::scope(|sc| {
            let rows = h.div_ceil(2);
            for (part, (rgb_part, depth_part)) in rgb
                .chunks_mut(rows * w * 3)
                .zip(depth.chunks_mut(rows * w))
                .enumerate()
            {
                sc.spawn(move || {
                    let mut rng = Rng(seed.wrapping_mul(7919) + part as u64 * 104_729 + 1);
                    for (r, (rr, dr)) in rgb_part
                        .chunks_mut(w * 3)
                        .zip(depth_part.chunks_mut(w))
                        .enumerate()
                    {
                        let v = (part * rows + r) as f64;
                        for u in 0..w {
                            let mut acc = [0.0; 3];
                            for (su, sv) in
                                [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)]
                            {
                                let (c, _) = self.trace(&self.ray(u as f64 + su, v + sv));
                                for i in 0..3 {
                                    acc[i] += c[i] / 4.0;
                                }
                            }
                            for i in 0..3 {
                                rr[3 * u + i] = acc[i].round().clamp(0.0, 255.0) as u8;
                            }
                            let (_, z) = self.trace(&self.ray(u as f64, v));
                            let sigma = sigma_at_1m * (z / 1000.0).powi(2);
                            let zn = z + sigma * rng.gauss();
                            dr[u] = (zn / scale).round().clamp(0.0, 65535.0) as u16;
                        }
                    }
                });
            }
        });
        Frame {
            width: w,
            height: h,
            rgb,
            depth,
            depth_scale: scale,
            intrinsics: self.k,
            timestamp: 0.0,
            seq: 1,
        }
    }
}

/// A look-at camera: eye, target; image x across the board, y toward the arm.
/// The caster's camera: 1280×720, its own focal length, no distortion.
fn caster_lens() -> Intrinsics {
    Intrinsics {
        width: 1280,
        height: 720,
        fx: 905.0,
        fy: 905.0,
        cx: 640.0,
        cy: 360.0,
        dist: [0.0; 5],
    }
}

fn look_at(eye: Vector3<f64>, target: Vector3<f64>) -> Pose {
    let z = (target - eye).normalize();
    let x = z.cross(&Vector3::x()).normalize();
    let y = z.cross(&x);
    let r = Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    Pose::new(r, -(r * eye))
}

/// A layout: singles, stacks, a touching pair, a 45 mm line, as `kind` asks.
fn layout(
    rng: &mut Rng,
    kind: usize,
    (large, small): (f64, f64),
    tags: &[[f64; 2]],
    eye: [f64; 2],
) -> Vec<Cube> {
    let mut cubes: Vec<Cube> = Vec::new();
    let paint = |rng: &mut Rng| PAINTS[(rng.next() * 6.0) as usize % 6];
    let free = |cubes: &[Cube], x: f64, y: f64, r: f64| {
        x > 10.0
            && x < 400.0
            && y.abs() < 390.0
            && tags.iter().all(|t| (t[0] - x).hypot(t[1] - y) > r + 30.0)
            && cubes
                .iter()
                .filter(|c| c.base[2] == 0.0)
                .all(|c| (c.base[0] - x).hypot(c.base[1] - y) > r + c.side * 0.71 + 12.0)
    };
    if kind % 4 == 1 {
        // A line of large cubes at a 45 mm pitch (a 7 mm gap), alternating colours.
        let (x0, y0) = (rng.range(80.0, 300.0), rng.range(-250.0, -100.0));
        for i in 0..5 {
            let (name, p) = PAINTS[(i * 2 + kind) % 6];
            cubes.push(Cube {
                colour: name,
                paint: p,
                side: large,
                base: [x0, y0 + 45.0 * i as f64, 0.0],
                yaw: 0.0,
                tall: 0.0,
                flush: false,
            });
        }
    }
    if kind % 4 == 1 {
        // A brown cube, of no colour of the palette (orange's hue at about half its value).
        for _ in 0..200 {
            let (x, y) = (rng.range(80.0, 340.0), rng.range(-300.0, 300.0));
            if free(&cubes, x, y, large * 0.71) {
                cubes.push(Cube {
                    colour: "brown",
                    paint: BROWN,
                    side: if rng.next() < 0.5 { large } else { small },
                    base: [x, y, 0.0],
                    yaw: rng.range(0.0, 1.5),
                    tall: 0.0,
                    flush: false,
                });
                break;
            }
        }
    }
    if kind % 4 == 2 {
        // Touching pairs: gap 0–7 mm, side by side along a common yaw.
        for _ in 0..2 {
            for _ in 0..50 {
                let (x, y, yaw) = (
                    rng.range(60.0, 340.0),
                    rng.range(-330.0, 330.0),
                    rng.range(0.0, 1.5),
                );
                let (s1, s2) = (if rng.next() < 0.5 { large } else { small }, large);
                let gap = rng.range(0.0, 7.0);
                let along = (s1 + s2) / 2.0 + gap;
                let (x2, y2) = (x + along * yaw.cos(), y + along * yaw.sin());
                if free(&cubes, x, y, s1 * 0.71) && free(&cubes, x2, y2, s2 * 0.71) {
                    let (n1, p1) = PAINTS[(rng.next() * 6.0) as usize % 6];
                    let (n2, p2) = PAINTS[((rng.next() * 5.0) as usize
                        + 1
                        + PAINTS.iter().position(|q| q.0 == n1).unwrap_or(0))
                        % 6];
                    cubes.push(Cube {
                        colour: n1,
                        paint: p1,
                        side: s1,
                        base: [x, y, 0.0],
                        yaw,
                        tall: 0.0,
                        flush: false,
                    });
                    cubes.push(Cube {
                        colour: n2,
                        paint: p2,
                        side: s2,
                        base: [x2, y2, 0.0],
                        yaw,
                        tall: 0.0,
                        flush: false,
                    });
                    break;
                }
            }
        }
    }
    if kind % 4 == 2 {
        // Touching blocks of one colour: a row of three 0–3 mm apart, staggered up to 2 mm,
        // and a pair 1–3 mm apart; and a pair flush side by side with no gap (this caster's
        // edges are sharp: no seam shows, and the pair is one rectangle, as an arch is).
        let side = if rng.next() < 0.5 { large } else { small };
        let rows = [
            (3, rng.range(0.0, 3.0), 2.0, false),
            (2, rng.range(1.0, 3.0), 0.0, false),
            (2, 0.0, 0.0, true),
        ];
        for (n, gap, stagger, flush) in rows {
            for _ in 0..200 {
                let (x, y, yaw) = (
                    rng.range(80.0, 340.0),
                    rng.range(-300.0, 300.0),
                    rng.range(0.0, 1.5),
                );
                let (u, v) = ([yaw.cos(), yaw.sin()], [-yaw.sin(), yaw.cos()]);
                let row: Vec<[f64; 2]> = (0..n)
                    .map(|k| {
                        let along = (k as f64 - (n as f64 - 1.0) / 2.0) * (side + gap);
                        let across = if k % 2 == 0 { stagger } else { -stagger } * rng.next();
                        [
                            x + along * u[0] + across * v[0],
                            y + along * u[1] + across * v[1],
                        ]
                    })
                    .collect();
                if row.iter().all(|p| free(&cubes, p[0], p[1], side * 0.71)) {
                    let (name, p) = paint(rng);
                    cubes.extend(row.into_iter().map(|c| Cube {
                        colour: name,
                        paint: p,
                        side,
                        base: [c[0], c[1], 0.0],
                        yaw,
                        tall: 0.0,
                        flush,
                    }));
                    break;
                }
            }
        }
    }
    if kind % 4 == 3 {
        // Small cubes with a large one beside them on the camera's side, 0–1.5 mm apart: the
        // large one hides up to a quarter of the small one's top.
        for _ in 0..2 {
            for _ in 0..200 {
                let (x, y) = (rng.range(80.0, 300.0), rng.range(-300.0, 300.0));
                let yaw = (eye[1] - y).atan2(eye[0] - x);
                let d = (large + small) / 2.0 + rng.range(0.0, 1.5);
                let (x2, y2) = (x + d * yaw.cos(), y + d * yaw.sin());
                if free(&cubes, x, y, small * 0.71) && free(&cubes, x2, y2, large * 0.71) {
                    for (side, at) in [(small, [x, y]), (large, [x2, y2])] {
                        let (name, p) = paint(rng);
                        cubes.push(Cube {
                            colour: name,
                            paint: p,
                            side,
                            base: [at[0], at[1], 0.0],
                            yaw,
                            tall: 0.0,
                            flush: false,
                        });
                    }
                    break;
                }
            }
        }
    }
    if kind.is_multiple_of(4) {
        // Bars with a small cube's top that are not blocks: 60 mm tall (no stack of cubes is)
        // and 63 mm (a small cube on a large one is, but its top would show around).
        for tall in [60.0 - small, 63.0 - small] {
            for _ in 0..100 {
                let (x, y) = (rng.range(40.0, 380.0), rng.range(-350.0, 350.0));
                if free(&cubes, x, y, small * 0.71) {
                    let (name, p) = paint(rng);
                    let yaw = rng.range(0.0, 1.5);
                    cubes.push(Cube {
                        colour: name,
                        paint: p,
                        side: small,
                        base: [x, y, 0.0],
                        yaw,
                        tall,
                        flush: false,
                    });
                    break;
                }
            }
        }
    }
    // Singles, some of them stacked on (up to three high).
    let n = 5 + (rng.next() * 5.0) as usize;
    for _ in 0..n {
        for _ in 0..100 {
            let side = if rng.next() < 0.5 { large } else { small };
            let (x, y) = (rng.range(20.0, 390.0), rng.range(-380.0, 380.0));
            if !free(&cubes, x, y, side * 0.71) {
                continue;
            }
            let (name, p) = paint(rng);
            let yaw = rng.range(0.0, std::f64::consts::FRAC_PI_2);
            cubes.push(Cube {
                colour: name,
                paint: p,
                side,
                base: [x, y, 0.0],
                yaw,
                tall: 0.0,
                flush: false,
            });
            if kind % 4 == 3 || rng.next() < 0.3 {
                // A stack: a smaller or equal cube on top, then maybe a third.
                let mut z = side;
                let mut below = side;
                for _ in 0..(1 + (rng.next() * 2.0) as usize) {
                    let s = if below == large && rng.next() < 0.6 {
                        large
                    } else {
                        small
                    };
                    let (name, p) = paint(rng);
                    cubes.push(Cube {
                        colour: name,
                        paint: p,
                        side: s,
                        base: [x + rng.range(-2.0, 2.0), y + rng.range(-2.0, 2.0), z],
                        yaw: yaw + rng.range(-0.3, 0.3),
                        tall: 0.0,
                        flush: false,
                    });
                    z += s;
                    below = s;
                }
            }
            break;
        }
    }
    cubes
}

#[test]
fn blocks_on_frames_from_an_independent_ray_caster() {
    let w = load_workcell("workcell").unwrap();
    let (large, small) = (w.cubes.large_mm, w.cubes.small_mm);
    let tags: Vec<[f64; 2]> = w.tags.iter().map(|t| t.centre).collect();
    let k = caster_lens();
    let scenes: usize = if common::full() { 28 } else { 8 };
    let (mut truth_n, mut right, mut false_n) = (0usize, 0usize, 0usize);
    let (mut flush_pairs, mut hidden_n, mut browns) = (0usize, 0usize, 0usize);
    let mut centre = Vec::new();
    let mut misses = Vec::new();
    for i in 0..scenes {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ (i as u64 + 1));
        let eye = Vector3::new(
            rng.range(520.0, 600.0),
            rng.range(-40.0, 40.0),
            rng.range(950.0, 1050.0),
        );
        let target = Vector3::new(rng.range(170.0, 220.0), rng.range(-20.0, 20.0), 0.0);
        let w2c = look_at(eye, target);
        let cubes = layout(&mut rng, i, (large, small), &tags, [eye.x, eye.y]);
        let caster = Caster {
            k,
            w2c,
            eye,
            cubes: cubes.clone(),
            tags: tags.clone(),
            tag_size: w.tag_size + 8.0,
            board: (w.board.x, w.board.y, w.board.grid),
        };
        let sigma = [0.5, 1.5, 2.5][i % 3];
        let frame = caster.render(sigma, i as u64);
        let pose = CameraPose::from_world_to_camera(w2c);
        // The depth corrected on the board, as the lab's calibration does (`calib.fit_depth`).
        let (corr, _) = DepthCorrection::fit(&frame, &pose, &w.board).unwrap();
        let found = detect(&frame, &pose, Some(&corr), &w.vision, None).unwrap();
        hidden_n += found.iter().filter(|d| d.hidden > 0.0).count();
        // The blocks' tops (a bar is not a block: a detection there is a false block).
        let tops: Vec<&Cube> = cubes
            .iter()
            .filter(|c| c.tall == 0.0 && !c.flush && c.colour != "brown")
            .filter(|c| {
                !cubes.iter().any(|o| {
                    (o.base[2] - c.top()).abs() < 0.5
                        && (o.base[0] - c.base[0]).hypot(o.base[1] - c.base[1]) < c.side / 2.0
                })
            })
            .collect();
        // Two flush with no seam: one rectangle, which one piece twice a cube long is too.
        let flush: Vec<&Cube> = cubes.iter().filter(|c| c.flush).collect();
        for pair in flush.chunks(2) {
            let mid = [
                (pair[0].base[0] + pair[1].base[0]) / 2.0,
                (pair[0].base[1] + pair[1].base[1]) / 2.0,
            ];
            flush_pairs += 1;
            let said = found.iter().any(|d| {
                (d.centre[0] - mid[0]).hypot(d.centre[1] - mid[1]) < 5.0
                    && d.distractor.as_deref().is_some_and(|r| {
                        r.contains("one piece") && r.contains("no seam between them")
                    })
            });
            if !said {
                misses.push(format!(
                    "scene {i} σ {sigma}: a flush pair at ({:.0}, {:.0}) is not reported as one piece or two",
                    mid[0], mid[1]
                ));
            }
        }
        for c in cubes.iter().filter(|c| c.colour == "brown") {
            browns += 1;
            let said = found.iter().any(|d| {
                (d.centre[0] - c.base[0]).hypot(d.centre[1] - c.base[1]) < 10.0
                    && d.distractor
                        .as_deref()
                        .is_some_and(|r| r.contains("no colour of the palette: hue"))
            });
            if !said {
                misses.push(format!(
                    "scene {i} σ {sigma}: the brown cube at ({:.0}, {:.0}) is not refused by its colour: {:?}",
                    c.base[0],
                    c.base[1],
                    found
                        .iter()
                        .filter(|d| (d.centre[0] - c.base[0]).hypot(d.centre[1] - c.base[1]) < 20.0)
                        .map(|d| (d.colour.clone(), d.size.clone(), d.distractor.clone()))
                        .collect::<Vec<_>>()
                ));
            }
        }
        let mut used = vec![false; found.len()];
        for c in &tops {
            truth_n += 1;
            let hit = found.iter().enumerate().find(|(j, d)| {
                !used[*j]
                    && d.distractor.is_none()
                    && !d.covered
                    && (d.centre[0] - c.base[0]).hypot(d.centre[1] - c.base[1]) < 12.0
                    && (d.centre[2] - c.top()).abs() < 6.0
            });
            let want = if c.side == large { "large" } else { "small" };
            match hit {
                Some((j, d)) if d.colour == c.colour && d.size == want => {
                    used[j] = true;
                    right += 1;
                    let e = (d.centre[0] - c.base[0]).hypot(d.centre[1] - c.base[1]);
                    if e > 2.0 {
                        misses.push(format!(
                            "scene {i} σ {sigma}: {} {want} at ({:.1}, {:.1}, top {:.0}, yaw {:.2}) found {e:.2} mm off at ({:.1}, {:.1}), sides {:.1} × {:.1}",
                            c.colour, c.base[0], c.base[1], c.top(), c.yaw, d.centre[0], d.centre[1], d.sides[0], d.sides[1]
                        ));
                    }
                    centre.push(e);
                }
                Some((j, d)) => {
                    used[j] = true;
                    misses.push(format!(
                        "scene {i} σ {sigma}: {} {want} at ({:.0}, {:.0}, top {:.0}) read as {} {}",
                        c.colour,
                        c.base[0],
                        c.base[1],
                        c.top(),
                        d.colour,
                        d.size
                    ));
                }
                None => {
                    let near = found
                        .iter()
                        .filter(|d| (d.centre[0] - c.base[0]).hypot(d.centre[1] - c.base[1]) < 30.0)
                        .map(|d| {
                            format!(
                                "{} {:?} covered {} at z {:.0}",
                                d.colour, d.distractor, d.covered, d.centre[2]
                            )
                        })
                        .collect::<Vec<_>>();
                    misses.push(format!("scene {i} σ {sigma}: {} {want} at ({:.0}, {:.0}, top {:.0}) not found; near it: {near:?}", c.colour, c.base[0], c.base[1], c.top()));
                }
            }
        }
        for (j, d) in found.iter().enumerate() {
            if !used[j] && d.distractor.is_none() && !d.covered {
                false_n += 1;
                misses.push(format!(
                    "scene {i} σ {sigma}: false {} {} at ({:.0}, {:.0}, {:.0})",
                    d.colour, d.size, d.centre[0], d.centre[1], d.centre[2]
                ));
            }
        }
    }
    let mean = centre.iter().sum::<f64>() / centre.len().max(1) as f64;
    let max = centre.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "independent caster, {scenes} scenes: {right}/{truth_n} right, {false_n} false, centre mean {mean:.2} max {max:.2} mm; {flush_pairs} flush pairs, {hidden_n} partly hidden, {browns} brown cubes"
    );
    for m in &misses {
        eprintln!("  {m}");
    }
    assert!(
        right as f64 >= 0.99 * truth_n as f64,
        "{right}/{truth_n}: {misses:#?}"
    );
    assert_eq!(false_n, 0, "{misses:#?}");
    let unsaid = misses
        .iter()
        .filter(|m| m.contains("flush pair") || m.contains("brown cube"))
        .count();
    assert_eq!(unsaid, 0, "{misses:#?}");
    assert!(max < 2.0, "centre max {max} mm");
}

/// The colour fit (`calib.colours()`'s) on this caster's frames: its six paints, a large and a
/// small cube each, under a light far warmer than the palette was written for (red × 1.4, blue
/// × 0.6, a quarter darker, 30 % brighter from left to right, applied to the rendered colour).
/// The stock windows read some of them as a neighbour's colour; the fitted ones every one.
#[test]
fn colour_windows_fitted_on_a_foreign_frame_hold_under_a_warm_light() {
    let w = load_workcell("workcell").unwrap();
    let k = caster_lens();
    let eye = Vector3::new(560.0, 10.0, 1000.0);
    let w2c = look_at(eye, Vector3::new(200.0, 0.0, 0.0));
    let cubes: Vec<Cube> = PAINTS
        .iter()
        .enumerate()
        .flat_map(|(j, &(colour, paint))| {
            let y = -150.0 + 60.0 * j as f64;
            [(w.cubes.large_mm, 160.0), (w.cubes.small_mm, 290.0)].map(|(side, x)| Cube {
                colour,
                paint,
                side,
                base: [x, y, 0.0],
                yaw: 0.15 * j as f64,
                tall: 0.0,
                flush: false,
            })
        })
        .collect();
    let caster = Caster {
        k,
        w2c,
        eye,
        cubes: cubes.clone(),
        tags: w.tags.iter().map(|t| t.centre).collect(),
        tag_size: w.tag_size + 8.0,
        board: (w.board.x, w.board.y, w.board.grid),
    };
    let mut frame = caster.render(1.0, 7);
    let width = frame.width;
    for (i, px) in frame.rgb.chunks_mut(3).enumerate() {
        let across = (i % width) as f64 / width as f64 - 0.5;
        let gain = 0.75 * (1.0 + 0.3 * across);
        for (c, g) in px.iter_mut().zip([1.4, 1.0, 0.6]) {
            *c = (f64::from(*c) * g * gain).round().clamp(0.0, 255.0) as u8;
        }
    }
    let pose = CameraPose::from_world_to_camera(w2c);
    let (corr, _) = DepthCorrection::fit(&frame, &pose, &w.board).unwrap();
    let right = |vision: &armlab::config::workcell::BlockVision| {
        let found = detect(&frame, &pose, Some(&corr), vision, None).unwrap();
        cubes
            .iter()
            .filter(|c| {
                let size = if c.side == w.cubes.large_mm {
                    "large"
                } else {
                    "small"
                };
                found.iter().any(|d| {
                    d.colour == c.colour
                        && d.size == size
                        && (d.centre[0] - c.base[0]).hypot(d.centre[1] - c.base[1]) < 5.0
                })
            })
            .count()
    };
    let stock = right(&w.vision);
    let fitted =
        armlab::vision::blocks::palette::fit_colours(&frame, &pose, Some(&corr), &w.vision)
            .unwrap();
    let said: Vec<String> = fitted
        .iter()
        .map(|f| {
            format!(
                "{} {:.0}-{:.0} (paint {:.1})",
                f.window().colour.name(),
                f.window().hue[0],
                f.window().hue[1],
                f.peak()
            )
        })
        .collect();
    let vision = armlab::vision::blocks::palette::with_fitted(&w.vision, &fitted);
    let after = right(&vision);
    eprintln!(
        "foreign frame, warm light: stock windows {stock}/{}, fitted {after}/{}: {}",
        cubes.len(),
        cubes.len(),
        said.join(", ")
    );
    assert!(
        stock < cubes.len(),
        "the light should fool the stock windows"
    );
    assert_eq!(after, cubes.len(), "{}", said.join(", "));
}

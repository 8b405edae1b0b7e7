//! Scoring block detection against the simulator's ground truth: random scenes rendered with
//! the noise model, the whole pipeline (tags → calibration → depth correction → blocks), and a
//! match of every visible top face to a detection. `armlab eval-blocks` prints the result.

use super::error::VisionError;
use crate::camera::Camera;
use crate::camera::sim::SimCamera;
use crate::config::pieces::Cubes;
use crate::config::workcell::Workcell;
use crate::sim::scenes::{SceneSpec, generate, touching_rows};
use crate::sim::shapes::Shape;
use crate::sim::world::{Piece, World};
use crate::vision::blocks::{BlockDetection, detect};
use std::sync::{Arc, Mutex};

/// What one visible piece should be reported as.
#[derive(Clone, Debug, PartialEq)]
pub struct Truth {
    /// Colour name.
    pub colour: String,
    /// "large", "small", or "" for a distractor.
    pub size: String,
    /// Centre of the top (mm).
    pub centre: [f64; 3],
    /// Yaw folded to 0–90° (rad).
    pub yaw: f64,
    /// Blocks under it.
    pub level: u32,
    /// A distractor shape.
    pub distractor: bool,
    /// The shape's name.
    pub shape: String,
}

/// The pieces whose tops the camera can see (nothing stands on them).
pub fn visible_tops(pieces: &[Piece], cubes: &Cubes) -> Vec<Truth> {
    pieces
        .iter()
        .filter(|p| {
            !pieces.iter().any(|q| {
                q.id != p.id && (q.base[2] - p.top()).abs() < 1.0 && p.covers(q.base[0], q.base[1])
            })
        })
        .map(|p| {
            let level = pieces
                .iter()
                .filter(|q| {
                    q.id != p.id && q.top() <= p.base[2] + 1.0 && q.covers(p.base[0], p.base[1])
                })
                .count() as u32;
            Truth {
                colour: p.colour.name().to_string(),
                size: if p.shape != Shape::Cube {
                    String::new()
                } else {
                    cubes.class(p.size).name().to_string()
                },
                centre: [p.base[0], p.base[1], p.top()],
                yaw: p.yaw.rem_euclid(std::f64::consts::FRAC_PI_2),
                level,
                distractor: p.shape != Shape::Cube,
                shape: p.shape.name().into(),
            }
        })
        .collect()
}

/// One scene's outcome.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneScore {
    /// Visible blocks (not distractors).
    pub blocks: usize,
    /// Of those, found (a detection within 15 mm).
    pub found: usize,
    /// Found with the right colour and size.
    pub right: usize,
    /// Found at the right stack level.
    pub level_right: usize,
    /// Centre errors (mm) of found blocks seen whole.
    pub centre_err: Vec<f64>,
    /// Centre errors (mm) of found blocks reported partly hidden by a taller piece beside
    /// them: their centres are from the sides that show (held to [`PARTLY_HIDDEN_CENTRE_MM`]).
    pub hidden_centre_err: Vec<f64>,
    /// Yaw errors (degrees) of found blocks.
    pub yaw_err: Vec<f64>,
    /// Errors of the found blocks' top heights, measured minus true (mm).
    pub top_err: Vec<f64>,
    /// Distractors in the scene, and how many were flagged.
    pub distractors: (usize, usize),
    /// Detections matching nothing (false blocks).
    pub false_blocks: Vec<BlockDetection>,
    /// Blocks not found.
    pub missed: Vec<Truth>,
    /// Blocks found with the wrong colour, size or level, and what was reported.
    pub wrong: Vec<(Truth, BlockDetection)>,
    /// Distractors not flagged, and what was reported there instead.
    pub unflagged: Vec<(Truth, Option<BlockDetection>)>,
    /// (truth colour/size, detected colour/size) for every found block.
    pub pairs: Vec<(String, String)>,
}

impl SceneScore {
    /// Blocks reported where there is none: detections matching nothing, and pieces that are
    /// not blocks (distractors) reported as blocks.
    pub fn false_count(&self) -> usize {
        let claimed = self
            .unflagged
            .iter()
            .filter(|(_, d)| d.as_ref().is_some_and(|d| d.distractor.is_none()));
        self.false_blocks.len() + claimed.count()
    }
}

/// Folded yaw difference in degrees (0–45).
fn yaw_diff_deg(a: f64, b: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_2;
    let d = (a - b).rem_euclid(q);
    d.min(q - d).to_degrees()
}

/// Compares detections with the truth.
pub fn score(truth: &[Truth], found: &[BlockDetection]) -> SceneScore {
    let mut s = SceneScore::default();
    let mut used = vec![false; found.len()];
    for t in truth {
        let best = found
            .iter()
            .enumerate()
            .filter(|(i, d)| !used[*i] && !d.covered)
            .map(|(i, d)| {
                let e = ((d.centre[0] - t.centre[0]).powi(2) + (d.centre[1] - t.centre[1]).powi(2))
                    .sqrt();
                (i, e)
            })
            // A distractor's "centre" is where its raised part is (a wedge's high end).
            .filter(|(_, e)| *e < if t.distractor { 40.0 } else { 15.0 })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if t.distractor {
            s.distractors.0 += 1;
            match best {
                Some((i, _)) if found[i].distractor.is_some() => {
                    used[i] = true;
                    s.distractors.1 += 1;
                }
                Some((i, _)) => {
                    used[i] = true;
                    s.unflagged.push((t.clone(), Some(found[i].clone())));
                }
                None => s.unflagged.push((t.clone(), None)),
            }
            continue;
        }
        s.blocks += 1;
        match best {
            None => s.missed.push(t.clone()),
            Some((i, e)) => {
                used[i] = true;
                let d = &found[i];
                s.found += 1;
                if d.hidden > 0.0 {
                    s.hidden_centre_err.push(e);
                } else {
                    s.centre_err.push(e);
                }
                s.yaw_err.push(yaw_diff_deg(d.yaw, t.yaw));
                s.top_err.push(d.centre[2] - t.centre[2]);
                let want = format!("{} {}", t.colour, t.size);
                let got = if d.distractor.is_some() {
                    format!("{} distractor", d.colour)
                } else {
                    format!("{} {}", d.colour, d.size)
                };
                if want == got {
                    s.right += 1;
                }
                if d.level == t.level {
                    s.level_right += 1;
                }
                if want != got || d.level != t.level {
                    s.wrong.push((t.clone(), d.clone()));
                }
                s.pairs.push((want, got));
            }
        }
    }
    for (i, d) in found.iter().enumerate() {
        if !used[i] && !d.covered && d.distractor.is_none() {
            s.false_blocks.push(d.clone());
        }
    }
    s
}

/// Renders a scene, runs the whole pipeline, and scores it.
pub fn run_scene(
    w: &Workcell,
    pieces: Vec<Piece>,
    noise_seed: u64,
) -> Result<(SceneScore, Vec<BlockDetection>, crate::camera::Frame), VisionError> {
    SceneRig::new(w, pieces)?.run(w, noise_seed)
}

/// A scene set up in front of the simulated camera, to be seen under several noise models
/// (the sweep's cells): its clean render is made once and kept, since the noise (depth
/// sigma, holes, mixed pixels, exposure, white balance) is applied after rendering.
pub struct SceneRig {
    truth: Vec<Truth>,
    camera: SimCamera,
}

impl SceneRig {
    /// The scene of `w`'s board and tags with `pieces` on it.
    pub fn new(w: &Workcell, pieces: Vec<Piece>) -> Result<SceneRig, VisionError> {
        let mut world = World::new(w.cubes);
        for p in pieces {
            world
                .spawn(p)
                .map_err(|e| VisionError::Input(e.to_string()))?;
        }
        let truth = visible_tops(world.pieces(), &w.cubes);
        let world = Arc::new(Mutex::new(world));
        let scene = crate::sim::render::Scene::from_workcell(w)
            .map_err(|e| VisionError::Input(e.to_string()))?;
        let camera = SimCamera::new(scene, w.intrinsics, w.camera, w.depth_scale, w.noise, 2)
            .with_world(world);
        Ok(SceneRig { truth, camera })
    }

    /// One frame under `w`'s noise model (seeded with `noise_seed`, as the first frame of a
    /// camera with that noise) through the whole pipeline, scored.
    pub fn run(
        &mut self,
        w: &Workcell,
        noise_seed: u64,
    ) -> Result<(SceneScore, Vec<BlockDetection>, crate::camera::Frame), VisionError> {
        self.run_fused(w, noise_seed, 1)
    }

    /// As [`Self::run`] on `frames` successive frames fused into one
    /// ([`crate::camera::fuse::fuse`]), as the station does with `cam.frame{frames = n}`.
    pub fn run_fused(
        &mut self,
        w: &Workcell,
        noise_seed: u64,
        frames: usize,
    ) -> Result<(SceneScore, Vec<BlockDetection>, crate::camera::Frame), VisionError> {
        self.camera.restart_noise(crate::sim::noise::NoiseModel {
            seed: noise_seed,
            ..w.noise
        });
        let taken = (0..frames.max(1))
            .map(|_| self.camera.frame(0.0))
            .collect::<Result<Vec<_>, _>>()?;
        let frame = crate::camera::fuse::fuse(&taken)?;
        // As the station does: the decimated search, and the exhaustive one if it sees fewer
        // than the board's tags (at 640×480 the tags are too small to decimate).
        let mut tracker = crate::vision::tags::TagTracker::new(
            crate::vision::tags::TagDetector::new(
                crate::vision::tags::TagDetector::STATION_DECIMATION,
            )?,
            w.tags.len(),
        );
        let tags = tracker.detect(&frame.grey(), frame.width, frame.height)?;
        let cal = crate::vision::extrinsics::from_tags(w, &w.intrinsics, &tags)?;
        let (corr, _) = crate::vision::geometry::DepthCorrection::fit(&frame, &cal.pose, &w.board)?;
        let found = detect(&frame, &cal.pose, Some(&corr), &w.vision, None)?;
        Ok((score(&self.truth, &found), found, frame))
    }
}

/// The random scenes `eval-blocks` uses: 6–12 blocks, stacks up to 3, `distractors` others.
pub fn eval_spec(w: &Workcell, distractors: usize) -> SceneSpec {
    SceneSpec {
        max_stack: 3,
        distractors,
        keep_out: w.tags.iter().map(|t| t.centre).collect(),
        ..SceneSpec::of(&w.cubes)
    }
}

/// Scores `scenes` random scenes from `seed`.
pub fn evaluate(
    w: &Workcell,
    scenes: usize,
    seed: u64,
    distractors: usize,
) -> Result<Vec<SceneScore>, VisionError> {
    let spec = eval_spec(w, distractors);
    (0..scenes as u64)
        .map(|i| {
            let pieces =
                generate(&spec, seed + i).map_err(|e| VisionError::Input(e.to_string()))?;
            run_scene(w, pieces, seed + i).map(|(s, _, _)| s)
        })
        .collect()
}

/// The colour × size confusion matrix of found blocks as text rows (truth down, detected across).
pub fn confusion(scores: &[SceneScore]) -> Vec<String> {
    let mut labels: Vec<String> = Vec::new();
    for s in scores {
        for (a, b) in &s.pairs {
            for l in [a, b] {
                if !labels.contains(l) {
                    labels.push(l.clone());
                }
            }
        }
    }
    labels.sort();
    let width = labels.iter().map(|l| l.len()).max().unwrap_or(5).max(5);
    let mut rows = vec![format!(
        "{:width$} | {}",
        "truth \\ found",
        labels
            .iter()
            .map(|l| format!("{l:>width$}"))
            .collect::<Vec<_>>()
            .join(" ")
    )];
    for t in &labels {
        let cells: Vec<String> = labels
            .iter()
            .map(|d| {
                let n = scores
                    .iter()
                    .flat_map(|s| &s.pairs)
                    .filter(|(a, b)| a == t && b == d)
                    .count();
                format!("{n:>width$}")
            })
            .collect();
        rows.push(format!("{t:width$} | {}", cells.join(" ")));
    }
    rows
}

/// How depth behaves at block edges in a sweep cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edges {
    /// Zero depth at every depth jump (the old simulator).
    Holes,
    /// Every edge pixel returns a depth between the two sides.
    Mixed,
    /// Clean edges.
    Clean,
}

impl Edges {
    /// All, in the sweep's order.
    pub const ALL: [Edges; 3] = [Edges::Holes, Edges::Mixed, Edges::Clean];

    /// Its name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Edges::Holes => "holes",
            Edges::Mixed => "mixed",
            Edges::Clean => "none",
        }
    }

    fn apply(self, n: &mut crate::sim::noise::NoiseModel) {
        let (hole, mixed) = match self {
            Edges::Holes => (15.0, 0.0),
            Edges::Mixed => (0.0, 1.0),
            Edges::Clean => (0.0, 0.0),
        };
        n.hole_jump_mm = hole;
        n.mixed_fraction = mixed;
    }
}

/// The lighting of a sweep cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Light {
    /// As configured.
    Nominal,
    /// A quarter darker.
    Dim,
    /// A quarter brighter.
    Bright,
    /// Warm white balance (red up 15 %, blue down 20 %).
    Warm,
}

impl Light {
    /// All, in the sweep's order.
    pub const ALL: [Light; 4] = [Light::Nominal, Light::Dim, Light::Bright, Light::Warm];

    /// Its name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Light::Nominal => "nominal",
            Light::Dim => "dim",
            Light::Bright => "bright",
            Light::Warm => "warm",
        }
    }

    fn apply(self, n: &mut crate::sim::noise::NoiseModel) {
        match self {
            Light::Nominal => {}
            Light::Dim => n.exposure = -0.25,
            Light::Bright => n.exposure = 0.25,
            Light::Warm => n.white_balance = [1.15, 1.0, 0.8],
        }
    }
}

/// One cell of the sweep: its settings and what detection did over its scenes.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepCell {
    /// Depth σ at 1 m (mm).
    pub sigma: f64,
    /// Edge model.
    pub edges: Edges,
    /// Lighting.
    pub light: Light,
    /// Frames fused for each scene (1: one frame).
    pub frames: usize,
    /// Visible blocks over the scenes.
    pub blocks: usize,
    /// Found.
    pub found: usize,
    /// Found with the right colour and size.
    pub right: usize,
    /// False blocks.
    pub false_blocks: usize,
    /// Centre error of the blocks seen whole, mean and max (mm).
    pub centre: (f64, f64),
    /// The largest centre error of a block reported partly hidden (mm).
    pub hidden_centre_max: f64,
    /// Yaw error max (degrees).
    pub yaw_max: f64,
    /// The largest error of a found block's top height (mm, either way).
    pub top_max: f64,
}

impl SweepCell {
    /// Blocks found with the right colour and size (% of the visible ones).
    pub fn right_percent(&self) -> f64 {
        100.0 * self.right as f64 / self.blocks.max(1) as f64
    }

    /// The requirement for this cell: ≥ 99 % right, no false block and centres within 2 mm
    /// (a partly hidden block's within [`PARTLY_HIDDEN_CENTRE_MM`]), on one frame up to [`ONE_FRAME_SIGMA_MM`], on fused frames above it.
    pub fn meets_requirement(&self) -> bool {
        let fused_enough = self.sigma <= ONE_FRAME_SIGMA_MM + 1e-9 || self.frames > 1;
        fused_enough
            && self.right_percent() >= 99.0
            && self.false_blocks == 0
            && self.centre.1 <= 2.0
            && self.hidden_centre_max <= PARTLY_HIDDEN_CENTRE_MM
    }

    /// The cell in one line, for a failed requirement.
    pub fn summary(&self) -> String {
        format!(
            "σ {} {} {} on {} frame(s): {:.1} % right of {}, {} false, centre max {:.2} mm \
             (partly hidden {:.2} mm), top max {:.2} mm",
            self.sigma,
            self.edges.name(),
            self.light.name(),
            self.frames,
            self.right_percent(),
            self.blocks,
            self.false_blocks,
            self.centre.1,
            self.hidden_centre_max,
            self.top_max
        )
    }
}

/// The hard layouts every sweep cell also sees: six large blocks in a line at a 45 mm pitch
/// (Line 'em up's spacing, 7 mm gaps); two blocks touching, and a small and a large 3 mm apart;
/// a small block 5 mm beside each tag, a block 3 mm inside each edge of the board and a 3-high
/// stack; two 60 mm bars beside small cubes stacked on large ones; rows of 2–6 touching blocks
/// at gaps of 0–3 mm ([`touching_rows`]); small blocks partly hidden by large ones beside them
/// ([`beside_taller`]).
pub fn hard_scenes(w: &Workcell) -> Result<Vec<HardLayout>, crate::sim::world::WorldError> {
    use crate::config::pieces::Colour;
    let (l, s) = (w.cubes.large_mm, w.cubes.small_mm);
    let cube = |c: Colour, side: f64, x: f64, y: f64| Piece::cube(c, side, [x, y, 0.0], 0.0);
    let line: Vec<Piece> = Colour::ALL
        .iter()
        .enumerate()
        .map(|(k, c)| cube(*c, l, 150.0 + 45.0 * k as f64, -150.0))
        .collect();
    let touching = vec![
        cube(Colour::Red, l, 250.0, 100.0),
        cube(Colour::Orange, l, 250.0 + l, 100.0),
        cube(Colour::Blue, s, 200.0, -120.0),
        cube(Colour::Green, l, 200.0 + (l + s) / 2.0 + 3.0, -120.0),
    ];
    // A block 5 mm beside each printed tag (its whole pattern, the code ring outside the
    // detected square included; toward the board's middle in y), one 3 mm inside each edge of
    // the board, and a 3-high stack.
    let mut edges: Vec<Piece> = w
        .tags
        .iter()
        .zip(Colour::ALL.iter().cycle())
        .map(|(t, c)| {
            let printed_half = crate::sim::tags::tag_standard_41h12(t.id)
                .map(|p| t.size / p.border as f64 * p.size as f64 / 2.0)
                .unwrap_or(t.size);
            let toward = if t.centre[1] > 0.0 { -1.0 } else { 1.0 };
            cube(
                *c,
                s,
                t.centre[0],
                t.centre[1] + toward * (printed_half + s / 2.0 + 5.0),
            )
        })
        .collect();
    let b = &w.board;
    let mid = |r: [f64; 2]| (r[0] + r[1]) / 2.0;
    edges.extend([
        cube(Colour::Blue, l, b.x[1] - l / 2.0 - 3.0, mid(b.y) + 60.0),
        cube(Colour::Yellow, l, b.x[0] + l / 2.0 + 3.0, mid(b.y) - 60.0),
        cube(Colour::Purple, s, mid(b.x), b.y[0] + s / 2.0 + 3.0),
        cube(Colour::Red, l, mid(b.x) + 60.0, b.y[1] - l / 2.0 - 3.0),
        Piece::cube(Colour::Green, l, [mid(b.x), mid(b.y), 0.0], 0.2),
        Piece::cube(Colour::Orange, l, [mid(b.x), mid(b.y), l], 0.3),
        Piece::cube(Colour::Red, s, [mid(b.x), mid(b.y), 2.0 * l], 0.1),
    ]);
    // Tops the size of a small cube's face that are not blocks: upright bars 2.4 sides tall
    // (60 mm), and beside them the stacks they could be taken for (a small cube on a large one,
    // and on a small one on a large one).
    let post = |c: Colour, x: f64, y: f64, yaw: f64| Piece {
        shape: crate::sim::shapes::Shape::Post,
        ..Piece::cube(c, s, [x, y, 0.0], yaw)
    };
    let not_blocks = vec![
        post(Colour::Red, 180.0, 60.0, 0.0),
        post(Colour::Yellow, 330.0, -60.0, 0.4),
        cube(Colour::Green, l, 250.0, 40.0),
        Piece::cube(Colour::Blue, s, [251.0, 39.0, l], 0.2),
        cube(Colour::Purple, l, 330.0, 90.0),
        Piece::cube(Colour::Orange, s, [331.0, 91.0, l], 0.0),
        Piece::cube(Colour::Red, s, [331.0, 91.0, l + s], 0.1),
    ];
    let named = |name: &str, pieces: Vec<Piece>| HardLayout {
        name: name.to_string(),
        pieces,
    };
    let mut layouts = vec![
        named("a line at a 45 mm pitch", line),
        named("touching, two colours", touching),
        named("beside tags, at edges, 3 high", edges),
        named("bars beside stacks", not_blocks),
    ];
    // Rows of 2–6 touching blocks, most of one colour, 0, 1, 2 and 3 mm apart.
    let tags: Vec<[f64; 2]> = w.tags.iter().map(|t| t.centre).collect();
    for (k, gap) in [0.0, 1.0, 2.0, 3.0].into_iter().enumerate() {
        let rows = touching_rows(&w.cubes, gap, &tags, 40 + k as u64)?;
        layouts.push(named(&format!("rows touching, {gap} mm apart"), rows));
    }
    layouts.push(named("beside a taller block", beside_taller(w)));
    Ok(layouts)
}

/// One of the sweep's hard layouts and its name in the table.
#[derive(Clone, Debug)]
pub struct HardLayout {
    /// What it holds, for the table.
    pub name: String,
    /// Its pieces.
    pub pieces: Vec<Piece>,
}

/// One layout (a hard one, or the random scenes together) over every cell of a sweep.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LayoutScore {
    /// The layout's name.
    pub name: String,
    /// Visible blocks, summed over the cells.
    pub blocks: usize,
    /// Found with the right colour and size.
    pub right: usize,
    /// False blocks (a non-block reported as a block counts).
    pub false_blocks: usize,
    /// The largest centre error of a found block seen whole (mm).
    pub centre_max: f64,
    /// The largest centre error of a block reported partly hidden (mm).
    pub hidden_centre_max: f64,
    /// The cell where it did worst (fewest right, then most false), and its right % less its
    /// false blocks; None while every cell found every block and no false one.
    pub worst: Option<(String, f64)>,
    /// The cell of the largest centre error.
    pub centre_cell: String,
}

impl LayoutScore {
    /// Found with the right colour and size (% of the visible ones, over every cell).
    pub fn right_percent(&self) -> f64 {
        100.0 * self.right as f64 / self.blocks.max(1) as f64
    }

    fn add(&mut self, cell: &str, s: &SceneScore) {
        self.blocks += s.blocks;
        self.right += s.right;
        self.false_blocks += s.false_count();
        self.hidden_centre_max = s
            .hidden_centre_err
            .iter()
            .copied()
            .fold(self.hidden_centre_max, f64::max);
        let centre = s.centre_err.iter().copied().fold(0.0, f64::max);
        if centre > self.centre_max {
            self.centre_max = centre;
            self.centre_cell = cell.to_string();
        }
        let here = 100.0 * s.right as f64 / s.blocks.max(1) as f64 - s.false_count() as f64;
        if here < 100.0 && self.worst.as_ref().is_none_or(|(_, w)| here < *w) {
            self.worst = Some((cell.to_string(), here));
        }
    }
}

/// A sweep's outcome: its cells, and each layout over all of them.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// One per σ × edges × light.
    pub cells: Vec<SweepCell>,
    /// The random scenes together, then each hard layout.
    pub layouts: Vec<LayoutScore>,
}

/// Small blocks with a large one beside them on the camera's side, 0, 0.5, 1 and 2 mm apart
/// (the large one's top and wall hide up to a fifth of the small one's top): sixteen pairs,
/// 60 mm apart in two columns, each turned to face the camera. One of the sweep's hard layouts:
/// a partly hidden block's centre is from the sides that show, held to
/// [`PARTLY_HIDDEN_CENTRE_MM`].
pub fn beside_taller(w: &Workcell) -> Vec<Piece> {
    use crate::config::pieces::Colour;
    let (l, s) = (w.cubes.large_mm, w.cubes.small_mm);
    let eye = w.camera.position();
    let mut pieces = Vec::new();
    for (k, (x, y)) in [140.0, 250.0]
        .into_iter()
        .flat_map(|x| (0..8).map(move |j| (x, -210.0 + 60.0 * j as f64)))
        .enumerate()
    {
        let gap = [0.0, 0.5, 1.0, 2.0][k % 4];
        let toward = (eye.x - x, eye.y - y);
        let yaw = toward.1.atan2(toward.0);
        let d = (l + s) / 2.0 + gap;
        pieces.push(Piece::cube(Colour::ALL[k % 6], s, [x, y, 0.0], yaw));
        pieces.push(Piece::cube(
            Colour::ALL[(k + 1) % 6],
            l,
            [x + d * yaw.cos(), y + d * yaw.sin(), 0.0],
            yaw,
        ));
    }
    pieces
}

/// The depth σ at 1 m (mm) up to which detection is held to the requirement on one frame: the
/// perception issue's "3× the default model". Cells above it are run on fused frames, as a
/// station with a noisier sensor takes them (`cam.frame{frames = n}`).
pub const ONE_FRAME_SIGMA_MM: f64 = 3.0;

/// How far off (mm) the centre of a block reported partly hidden may be: it is placed by the
/// sides that show, and it is not grabbable until the taller piece beside it is taken away
/// (then it is seen whole and held to 2 mm like any other).
pub const PARTLY_HIDDEN_CENTRE_MM: f64 = 4.0;

/// What a sweep runs: depth σ values at 1 m (mm) × [`Edges`] × [`Light`], `scenes` random
/// scenes a cell (from `seed`, with `distractors`) plus the hard layouts; the cells above
/// [`ONE_FRAME_SIGMA_MM`] on `frames` fused frames.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepGrid {
    /// Depth σ at 1 m (mm), a row of cells each.
    pub sigmas: Vec<f64>,
    /// Random scenes per cell.
    pub scenes: usize,
    /// Seed of the first scene.
    pub seed: u64,
    /// Distractor pieces per random scene.
    pub distractors: usize,
    /// Frames fused for the cells above [`ONE_FRAME_SIGMA_MM`].
    pub frames: usize,
}

impl SweepGrid {
    /// The frames a cell at `sigma` fuses.
    pub fn frames_at(&self, sigma: f64) -> usize {
        if sigma > ONE_FRAME_SIGMA_MM + 1e-9 {
            self.frames.max(1)
        } else {
            1
        }
    }
}

/// Runs block detection over `grid`, on the workcell's noise model otherwise.
pub fn sweep(w: &Workcell, grid: &SweepGrid) -> Result<Sweep, VisionError> {
    let (scenes, seed) = (grid.scenes, grid.seed);
    let spec = eval_spec(w, grid.distractors);
    let mut layouts: Vec<(usize, Vec<Piece>)> = (0..scenes as u64)
        .map(|i| generate(&spec, seed + i).map(|p| (0, p)))
        .collect::<Result<_, _>>()
        .map_err(|e| VisionError::Input(e.to_string()))?;
    let hard = hard_scenes(w).map_err(|e| VisionError::Input(e.to_string()))?;
    let mut scores: Vec<LayoutScore> = std::iter::once("random scenes".to_string())
        .chain(hard.iter().map(|h| h.name.clone()))
        .map(|name| LayoutScore {
            name,
            ..LayoutScore::default()
        })
        .collect();
    layouts.extend(hard.into_iter().enumerate().map(|(k, h)| (k + 1, h.pieces)));
    let mut rigs: Vec<(usize, SceneRig)> = layouts
        .into_iter()
        .map(|(named, pieces)| SceneRig::new(w, pieces).map(|r| (named, r)))
        .collect::<Result<_, _>>()?;
    let mut cells = Vec::new();
    for &sigma in &grid.sigmas {
        for edges in Edges::ALL {
            for light in Light::ALL {
                let at = CellAt {
                    sigma,
                    edges,
                    light,
                    frames: grid.frames_at(sigma),
                };
                cells.push(sweep_cell(w, at, &mut rigs, seed, &mut scores)?);
            }
        }
    }
    if scenes == 0 {
        scores.remove(0);
    }
    Ok(Sweep {
        cells,
        layouts: scores,
    })
}

/// Where a cell is in the grid.
#[derive(Clone, Copy)]
struct CellAt {
    sigma: f64,
    edges: Edges,
    light: Light,
    frames: usize,
}

/// One cell of the sweep over every rig (its layout's index into `scores`, which each scene's
/// outcome is added to).
fn sweep_cell(
    w: &Workcell,
    CellAt {
        sigma,
        edges,
        light,
        frames,
    }: CellAt,
    rigs: &mut [(usize, SceneRig)],
    seed: u64,
    scores: &mut [LayoutScore],
) -> Result<SweepCell, VisionError> {
    let mut cell_w = w.clone();
    cell_w.noise.depth_sigma_1m = sigma;
    edges.apply(&mut cell_w.noise);
    light.apply(&mut cell_w.noise);
    let mut c = SweepCell {
        sigma,
        edges,
        light,
        frames,
        blocks: 0,
        found: 0,
        right: 0,
        false_blocks: 0,
        centre: (0.0, 0.0),
        hidden_centre_max: 0.0,
        yaw_max: 0.0,
        top_max: 0.0,
    };
    let name = format!("σ {sigma} {} {}", edges.name(), light.name());
    let name = if frames > 1 {
        format!("{name} ×{frames}")
    } else {
        name
    };
    let mut errs = Vec::new();
    for (k, (named, rig)) in rigs.iter_mut().enumerate() {
        let (s, _, _) = rig.run_fused(&cell_w, seed + k as u64, frames)?;
        c.blocks += s.blocks;
        c.found += s.found;
        c.right += s.right;
        c.false_blocks += s.false_count();
        errs.extend(s.centre_err.iter().copied());
        c.hidden_centre_max = s
            .hidden_centre_err
            .iter()
            .copied()
            .fold(c.hidden_centre_max, f64::max);
        c.yaw_max = s.yaw_err.iter().copied().fold(c.yaw_max, f64::max);
        c.top_max = s.top_err.iter().map(|e| e.abs()).fold(c.top_max, f64::max);
        if let Some(score) = scores.get_mut(*named) {
            score.add(&name, &s);
        }
    }
    let n = errs.len().max(1) as f64;
    c.centre = (
        errs.iter().sum::<f64>() / n,
        errs.iter().copied().fold(0.0, f64::max),
    );
    Ok(c)
}

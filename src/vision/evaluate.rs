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
    /// them: their centres are from the sides that show (held to [`crate::vision::sweep::PARTLY_HIDDEN_CENTRE_MM`]).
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
    /// How far the camera calibrated from the tags is from where it is (mm).
    pub camera_mm: f64,
    /// What the calibration said of itself: every tag it left out, found crooked or did not
    /// see (empty when all the board's tags were used as configured).
    pub calibration_said: Vec<String>,
    /// The calibration rested on every tag of the board where the workcell puts it
    /// ([`crate::vision::extrinsics::Extrinsics::is_whole`]): its camera must be right.
    pub calibration_whole: bool,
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
        SceneRig::painted(w, pieces, &[])
    }

    /// The scene with `pieces`, those `paints` names (index into `pieces`, RGB) painted a
    /// colour of no palette: they are not blocks, and must be refused as such.
    pub fn painted(
        w: &Workcell,
        pieces: Vec<Piece>,
        paints: &[(usize, [u8; 3])],
    ) -> Result<SceneRig, VisionError> {
        let mut world = World::new(w.cubes);
        for p in pieces {
            world
                .spawn(p)
                .map_err(|e| VisionError::Input(e.to_string()))?;
        }
        let mut truth = visible_tops(world.pieces(), &w.cubes);
        let mut bodies = world.bodies();
        for &(i, rgb) in paints {
            let (Some(p), Some(b)) = (world.pieces().get(i), bodies.get_mut(i)) else {
                return Err(VisionError::Input(format!(
                    "paint for piece {i}: the scene has {} pieces",
                    world.pieces().len()
                )));
            };
            b.colour = rgb;
            let top = [p.base[0], p.base[1], p.top()];
            for t in truth.iter_mut().filter(|t| t.centre == top) {
                t.distractor = true;
                t.size = String::new();
                t.colour = "off-palette".into();
            }
        }
        let mut scene = crate::sim::render::Scene::from_workcell(w)
            .map_err(|e| VisionError::Input(e.to_string()))?;
        // The scene stands still: its pieces are drawn as they are, no world attached.
        scene.blocks = bodies;
        // Four rays a pixel side: with two the tags' edges alias, and the camera solved from
        // them came out 0.8-1.1 mm off where four (and a lens) give 0.3-0.5 mm.
        let camera = SimCamera::new(scene, w.intrinsics, w.camera, w.depth_scale, w.noise, 4);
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
        let mut tracker = crate::vision::tag_tracker::TagTracker::new(
            crate::vision::tags::TagDetector::new(
                crate::vision::tags::TagDetector::STATION_DECIMATION,
            )?,
            w.tags.clone(),
        );
        let tags = tracker.detect_frame(&frame)?;
        let cal = crate::vision::extrinsics::from_tags(w, &w.intrinsics, &tags)?;
        let (corr, _) = crate::vision::geometry::DepthCorrection::fit(&frame, &cal.pose, &w.board)?;
        let found = detect(&frame, &cal.pose, Some(&corr), &w.vision, None)?;
        let mut s = score(&self.truth, &found);
        s.camera_mm = (cal.pose.position() - w.camera.position()).norm();
        s.calibration_said = cal.warnings(w);
        s.calibration_whole = cal.is_whole(w);
        Ok((s, found, frame))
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

/// The hard layouts every sweep cell also sees: six large blocks in a line at a 45 mm pitch
/// (Line 'em up's spacing, 7 mm gaps); two blocks touching, and a small and a large 3 mm apart;
/// a small block 5 mm beside each tag, a block 3 mm inside each edge of the board and a 3-high
/// stack; two 60 mm bars beside small cubes stacked on large ones; rows of 2–6 touching blocks
/// at gaps of 0–3 mm ([`touching_rows`]); small blocks partly hidden by large ones beside them
/// ([`beside_taller`]); the line on a board whose third tag is taped 8° crooked.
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
            let printed_half = printed_half_mm(t.id, t.size);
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
    let named = HardLayout::named;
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
    layouts.push(off_palette(w));
    let line = layouts[0].pieces.clone();
    layouts.extend(degraded_boards(w, line));
    Ok(layouts)
}

/// Paints of no palette colour (RGB as the simulator renders them).
const BROWN: [u8; 3] = [118, 70, 40];
const OLIVE: [u8; 3] = [112, 100, 30];
const WHITE: [u8; 3] = [232, 232, 226];
const GREY: [u8; 3] = [128, 128, 128];

/// Cubes of no palette's colour (a brown and an olive one: orange's and yellow's hue, dark; a
/// white and a grey one), each beside a block of the palette. (Cyan and pink are not here:
/// the palette's windows leave cyan a gap 4 hues wide between green and blue, which a warm
/// light moves it out of, and pink falls in purple's.)
fn off_palette(w: &Workcell) -> HardLayout {
    use crate::config::pieces::Colour;
    let (l, s) = (w.cubes.large_mm, w.cubes.small_mm);
    let cube = |c: Colour, side: f64, x: f64, y: f64| Piece::cube(c, side, [x, y, 0.0], 0.3);
    let pieces = vec![
        cube(Colour::Orange, l, 160.0, 40.0),
        cube(Colour::Orange, l, 160.0, 100.0),
        cube(Colour::Yellow, s, 260.0, 40.0),
        cube(Colour::Yellow, l, 260.0, 100.0),
        cube(Colour::Red, s, 360.0, 40.0),
        cube(Colour::Red, s, 360.0, 100.0),
        cube(Colour::Blue, l, 210.0, -40.0),
    ];
    HardLayout {
        paints: vec![(0, BROWN), (2, OLIVE), (4, WHITE), (6, GREY)],
        ..HardLayout::named("off-palette paints", pieces)
    }
}

/// The line of blocks `line` on boards whose calibration must say something: the third tag
/// taped 8° crooked and the first hidden by a large block beside it (it cannot be whole), and
/// the first partly hidden by a large block a little farther away (its corners show: it is
/// used, and said).
fn degraded_boards(w: &Workcell, line: Vec<Piece>) -> Vec<HardLayout> {
    let named = HardLayout::named;
    // The line again, with the board's third tag taped 8° crooked.
    let mut printed = w.clone();
    if let Some(t) = printed.tags.get_mut(2) {
        t.yaw += 8f64.to_radians();
    }
    let crooked = HardLayout {
        printed: Some(printed),
        degraded: true,
        ..named("a tag taped 8° crooked", line.clone())
    };
    // The line again, and a large block 3 mm beside the first tag on the camera's side: its top
    // edge covers the tag's square in the image (the camera is tilted), so the tag is lost and
    // the calibration rests on three, which it must say.
    let hidden = HardLayout {
        degraded: true,
        ..named(
            "a large block hiding a tag",
            beside_first_tag(w, line.clone(), 3.0),
        )
    };
    // 12 mm away it covers the tag's outer ring of bits but not its square: the tag is read
    // from the bits that show, used, and said.
    let partly = HardLayout {
        degraded: true,
        ..named(
            "a large block 12 mm beside a tag",
            beside_first_tag(w, line, 12.0),
        )
    };
    vec![crooked, hidden, partly]
}

/// `pieces` and a large block `gap` mm beside the board's first tag's print, on the camera's
/// side.
fn beside_first_tag(w: &Workcell, mut pieces: Vec<Piece>, gap: f64) -> Vec<Piece> {
    let l = w.cubes.large_mm;
    if let Some(t) = w.tags.first() {
        let eye = w.camera.position();
        let (dx, dy) = (eye.x - t.centre[0], eye.y - t.centre[1]);
        let n = dx.hypot(dy).max(1.0);
        let d = printed_half_mm(t.id, t.size) + l / 2.0 + gap;
        pieces.push(Piece::cube(
            crate::config::pieces::Colour::Blue,
            l,
            [t.centre[0] + d * dx / n, t.centre[1] + d * dy / n, 0.0],
            dy.atan2(dx),
        ));
    }
    pieces
}

impl HardLayout {
    /// A layout on the board as the workcell says.
    pub(crate) fn named(name: &str, pieces: Vec<Piece>) -> HardLayout {
        HardLayout {
            name: name.to_string(),
            pieces,
            paints: Vec::new(),
            printed: None,
            degraded: false,
        }
    }
}

/// Half the side of tag `id`'s whole printed pattern (mm; its code ring outside the detected
/// square of `size` mm included).
fn printed_half_mm(id: u32, size: f64) -> f64 {
    crate::sim::tags::tag_standard_41h12(id)
        .map(|p| size / p.border as f64 * p.size as f64 / 2.0)
        .unwrap_or(size)
}

/// One of the sweep's hard layouts and its name in the table.
#[derive(Clone, Debug)]
pub struct HardLayout {
    /// What it holds, for the table.
    pub name: String,
    /// Its pieces.
    pub pieces: Vec<Piece>,
    /// Pieces painted a colour of no palette (index into `pieces`, RGB): not blocks.
    pub paints: Vec<(usize, [u8; 3])>,
    /// The board as printed when it is not as the workcell says (a tag taped crooked).
    pub printed: Option<Workcell>,
    /// The calibration must say something here (a tag crooked or hidden, or used though
    /// partly hidden).
    pub degraded: bool,
}

/// Small blocks with a large one beside them on the camera's side, 0, 0.5, 1 and 2 mm apart
/// (the large one's top and wall hide up to a fifth of the small one's top): sixteen pairs,
/// 60 mm apart in two columns, each turned to face the camera. One of the sweep's hard layouts:
/// a partly hidden block's centre is from the sides that show, held to
/// [`crate::vision::sweep::PARTLY_HIDDEN_CENTRE_MM`].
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

//! The perception sweep: block detection over a grid of depth noise × edge model × lighting,
//! random scenes and the hard layouts in every cell, each layout scored by name over the grid;
//! cells above the one-frame limit on fused frames. `armlab eval-blocks --sweep` prints it.

use super::error::VisionError;
use super::evaluate::{HardLayout, SceneRig, SceneScore, eval_spec, hard_scenes};
use crate::config::workcell::Workcell;
use crate::sim::scenes::generate;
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
    /// The harsh preset's light: a quarter darker, the warm balance, and 30 % brighter from one
    /// side of the image to the other.
    Harsh,
}

impl Light {
    /// All, in the sweep's order.
    pub const ALL: [Light; 5] = [
        Light::Nominal,
        Light::Dim,
        Light::Bright,
        Light::Warm,
        Light::Harsh,
    ];

    /// Its name in the table.
    pub fn name(self) -> &'static str {
        match self {
            Light::Nominal => "nominal",
            Light::Dim => "dim",
            Light::Bright => "bright",
            Light::Warm => "warm",
            Light::Harsh => "harsh",
        }
    }

    fn apply(self, n: &mut crate::sim::noise::NoiseModel) {
        match self {
            Light::Nominal => {}
            Light::Dim => n.exposure = -0.25,
            Light::Bright => n.exposure = 0.25,
            Light::Warm => n.white_balance = [1.15, 1.0, 0.8],
            Light::Harsh => {
                n.exposure = -0.25;
                n.white_balance = [1.15, 1.0, 0.8];
                n.gradient = 0.3;
            }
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
    /// How far the camera calibrated from the tags was from the truth at most, over the
    /// scenes whose calibration used every tag as configured (mm).
    pub camera_max: f64,
    /// Scenes whose calibration said it was degraded (a tag left out, crooked or unseen).
    pub degraded: usize,
    /// Scenes whose calibration cannot be whole (a tag crooked or hidden) and said nothing.
    pub unsaid: usize,
}

impl SweepCell {
    /// Blocks found with the right colour and size (% of the visible ones).
    pub fn right_percent(&self) -> f64 {
        100.0 * self.right as f64 / self.blocks.max(1) as f64
    }

    /// The requirement for this cell: ≥ 99 % right, no false block and centres within 2 mm
    /// (a partly hidden block's within [`PARTLY_HIDDEN_CENTRE_MM`]), on one frame up to
    /// [`ONE_FRAME_SIGMA_MM`], on fused frames above it; the camera within
    /// [`CAMERA_MM`] wherever the calibration used every tag, and every degraded board (a tag
    /// crooked or hidden) said.
    pub fn meets_requirement(&self) -> bool {
        let fused_enough = self.sigma <= ONE_FRAME_SIGMA_MM + 1e-9 || self.frames > 1;
        fused_enough
            && self.right_percent() >= 99.0
            && self.false_blocks == 0
            && self.centre.1 <= 2.0
            && self.hidden_centre_max <= PARTLY_HIDDEN_CENTRE_MM
            && self.camera_max <= CAMERA_MM
            && self.unsaid == 0
    }

    /// The cell in one line, for a failed requirement.
    pub fn summary(&self) -> String {
        format!(
            "σ {} {} {} on {} frame(s): {:.1} % right of {}, {} false, centre max {:.2} mm \
             (partly hidden {:.2} mm), top max {:.2} mm, camera max {:.2} mm, {} degraded \
             board(s) unsaid",
            self.sigma,
            self.edges.name(),
            self.light.name(),
            self.frames,
            self.right_percent(),
            self.blocks,
            self.false_blocks,
            self.centre.1,
            self.hidden_centre_max,
            self.top_max,
            self.camera_max,
            self.unsaid
        )
    }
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
    /// The camera's largest error (mm), degraded calibrations too (a crooked tag is measured
    /// and used as it lies; a tag left out leaves three).
    pub camera_max: f64,
    /// Scenes whose calibration said it was degraded.
    pub degraded: usize,
    /// Scenes whose calibration cannot be whole (a tag crooked or hidden) and said nothing.
    pub unsaid: usize,
    /// Scenes whose calibration rested on every tag where the workcell puts it (a tag read
    /// though partly hidden counts).
    pub whole: usize,
}

impl LayoutScore {
    /// Found with the right colour and size (% of the visible ones, over every cell).
    pub fn right_percent(&self) -> f64 {
        100.0 * self.right as f64 / self.blocks.max(1) as f64
    }

    fn add(&mut self, cell: &str, s: &SceneScore, must_say: bool) {
        self.camera_max = self.camera_max.max(s.camera_mm);
        self.whole += usize::from(s.calibration_whole);
        if s.calibration_said.is_empty() {
            self.unsaid += usize::from(must_say);
        } else {
            self.degraded += 1;
        }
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

/// The depth σ at 1 m (mm) up to which detection is held to the requirement on one frame: the
/// perception issue's "3× the default model". Cells above it are run on fused frames, as a
/// station with a noisier sensor takes them (`cam.frame{frames = n}`).
pub const ONE_FRAME_SIGMA_MM: f64 = 3.0;

/// How far off (mm) the centre of a block reported partly hidden may be: it is placed by the
/// sides that show, and it is not grabbable until the taller piece beside it is taken away
/// (then it is seen whole and held to 2 mm like any other).
pub const PARTLY_HIDDEN_CENTRE_MM: f64 = 4.0;

/// How far (mm) the camera calibrated from every tag of the board may be from where it is.
pub const CAMERA_MM: f64 = 1.0;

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
    let mut layouts: Vec<(usize, HardLayout)> = (0..scenes as u64)
        .map(|i| generate(&spec, seed + i).map(|p| (0, HardLayout::named("random scenes", p))))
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
    layouts.extend(hard.into_iter().enumerate().map(|(k, h)| (k + 1, h)));
    let mut rigs: Vec<Rig> = layouts
        .into_iter()
        .map(|(layout, h)| {
            Ok(Rig {
                layout,
                must_say: h.degraded,
                rig: SceneRig::painted(h.printed.as_ref().unwrap_or(w), h.pieces, &h.paints)?,
            })
        })
        .collect::<Result<_, VisionError>>()?;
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

/// A scene of the sweep: its layout (index into the layout scores), whether its board is
/// printed otherwise than the workcell says or a tag hidden (its calibration must say so), and
/// the scene in front of the camera.
struct Rig {
    layout: usize,
    must_say: bool,
    rig: SceneRig,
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
    rigs: &mut [Rig],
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
        camera_max: 0.0,
        degraded: 0,
        unsaid: 0,
    };
    let name = format!("σ {sigma} {} {}", edges.name(), light.name());
    let name = if frames > 1 {
        format!("{name} ×{frames}")
    } else {
        name
    };
    let mut errs = Vec::new();
    for (k, r) in rigs.iter_mut().enumerate() {
        let (s, _, _) = r.rig.run_fused(&cell_w, seed + k as u64, frames)?;
        if s.calibration_whole {
            c.camera_max = c.camera_max.max(s.camera_mm);
        }
        if s.calibration_said.is_empty() {
            c.unsaid += usize::from(r.must_say);
        } else {
            c.degraded += 1;
        }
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
        if let Some(score) = scores.get_mut(r.layout) {
            score.add(&name, &s, r.must_say);
        }
    }
    let n = errs.len().max(1) as f64;
    c.centre = (
        errs.iter().sum::<f64>() / n,
        errs.iter().copied().fold(0.0, f64::max),
    );
    Ok(c)
}

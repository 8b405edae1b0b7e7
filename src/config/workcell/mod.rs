//! `config/workcell.toml`: the board, its tags, the cubes, the camera and block detection,
//! validated into [`Workcell`], the one model of the workcell that the simulator, vision, the
//! events' layouts and scoring, the dashboard and Lua (`config.workcell`) all read.
//!
//! `file` is the file's schema and how `extends` merges one workcell over another; `parse`
//! checks each table into the types here, naming the key and the value when one is wrong.

mod file;
mod parse;

use super::ConfigError;
use super::pieces::{Colour, Cubes};
use crate::camera::model::{CameraPose, DepthSensor, Intrinsics};
use nalgebra::Vector3;
pub use parse::{load_scene, load_workcell_file};

/// One colour's HSV window (OpenCV scales: hue 0–180, saturation and value 0–255).
#[derive(Clone, Debug, PartialEq)]
pub struct ColourRange {
    /// The colour.
    pub colour: Colour,
    /// Hue from, to; from > to wraps through 0 (red).
    pub hue: [f64; 2],
    /// Least saturation.
    pub s_min: f64,
    /// Least value.
    pub v_min: f64,
    /// Least median value of a block's top as a share of the board's white near it (0 for
    /// none): a paint of the colour's hue but darker (brown for orange) is not the colour.
    pub white_min: f64,
}

impl ColourRange {
    /// True if (h, s, v) falls in the window.
    pub fn contains(&self, h: f64, s: f64, v: f64) -> bool {
        let [a, b] = self.hue;
        let in_hue = if a <= b {
            h >= a && h <= b
        } else {
            h >= a || h <= b
        };
        in_hue && s >= self.s_min && v >= self.v_min
    }
}

/// The most frames of a still scene fused into one (a second of a 30 fps stream; more buys
/// nothing a still scene can use and holds a script that long).
pub const MAX_FUSED_FRAMES: usize = 30;

/// What block detection needs to know.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockVision {
    /// Pixels lower than this above the board are board (tags, lines, shadows) (mm).
    pub min_height_mm: f64,
    /// A top face is the pixels within this of its height (mm).
    pub face_tolerance_mm: f64,
    /// Frames of a still scene the station fuses into each frame it reads (1: none fused):
    /// more for a noisier depth sensor ([`crate::camera::fuse`]).
    pub frames: usize,
    /// The colours, in the order they are tried.
    pub colours: Vec<ColourRange>,
    /// The cubes to tell apart (`[cubes]`).
    pub cubes: Cubes,
}

/// A block placed in the workcell.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockPlacement {
    /// Its colour.
    pub colour: Colour,
    /// Side (mm): a cube's side from `[cubes]`.
    pub size: f64,
    /// Centre of its bottom face (mm).
    pub base: [f64; 3],
    /// Rotation about z (rad).
    pub yaw: f64,
    /// Its shape (cube unless it is a distractor).
    pub shape: super::pieces::Shape,
}

/// The board (mm).
#[derive(Clone, Debug, PartialEq)]
pub struct Board {
    /// x extent (mm).
    pub x: [f64; 2],
    /// y extent (mm).
    pub y: [f64; 2],
    /// Grid pitch (mm).
    pub grid: f64,
    /// Grid line width (mm).
    pub line_width: f64,
    /// A point the grid lines pass through (mm; the origin unless the board's lines are
    /// offset from the arm's base, as the RX200 board's are by 25 mm).
    pub grid_origin: [f64; 2],
}

/// One tag on the board.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TagPlacement {
    /// Tag id in its family.
    pub id: u32,
    /// Centre (mm, on the board, z = 0).
    pub centre: [f64; 2],
    /// Rotation about z of the tag's image (rad): 0 when its "up" points along world +y.
    pub yaw: f64,
    /// Side of its detected square (mm).
    pub size: f64,
}

impl TagPlacement {
    /// The four detected-square corners in world coordinates (mm), in the order the detector
    /// reports them (verified by rendering and detecting): bottom-left, bottom-right,
    /// top-right, top-left of the tag's own image, whose "up" is world +y turned by yaw.
    pub fn corners(&self) -> [Vector3<f64>; 4] {
        let h = self.size / 2.0;
        let [x, y] = self.centre;
        let (s, c) = self.yaw.sin_cos();
        let at = |u: f64, v: f64| Vector3::new(x + c * u - s * v, y + s * u + c * v, 0.0);
        [at(-h, -h), at(h, -h), at(h, h), at(-h, h)]
    }

    /// The tag's own (x, y) of a world point on the board (mm): the inverse of its yaw and
    /// centre.
    pub fn to_tag(&self, x: f64, y: f64) -> (f64, f64) {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        (c * dx + s * dy, -s * dx + c * dy)
    }
}

/// The workcell.
#[derive(Clone, Debug, PartialEq)]
pub struct Workcell {
    /// The board.
    pub board: Board,
    /// Tag family name.
    pub tag_family: String,
    /// The side the station's tags are printed at (mm, `tags.size`; each tag carries it too).
    pub tag_size: f64,
    /// Tags.
    pub tags: Vec<TagPlacement>,
    /// The cubes' sides.
    pub cubes: Cubes,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// mm per depth count.
    pub depth_scale: f64,
    /// The camera's true pose.
    pub camera: CameraPose,
    /// The depth sensor beside the colour camera (`[camera.depth]`; without one, a sensor
    /// that sees through the colour camera's own lens and pose).
    pub depth_sensor: DepthSensor,
    /// The simulated camera's noise.
    pub noise: crate::config::noise::NoiseModel,
    /// Blocks on the board.
    pub blocks: Vec<BlockPlacement>,
    /// Whether the simulated arm sags as its robot config's `[sag]` says (`[sim] arm_sag`).
    pub sag: bool,
    /// The competition events' pieces start this far from the base (mm, `[events] reach`;
    /// 150–400 unless the station says otherwise).
    pub events_reach: (f64, f64),
    /// … and at x ≥ this (mm, `[events] min_x`; 40, in front of the base, by default).
    pub events_min_x: f64,
    /// The blocks' density (kg/m³, `[cubes] density_kg_m3`).
    pub density_kg_m3: f64,
    /// Block detection's thresholds (`[vision]`).
    pub vision: BlockVision,
}

/// The file a workcell name (`workcell` → `config/workcell.toml`) or path stands for.
pub fn workcell_file(name_or_path: &str) -> std::path::PathBuf {
    if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
        std::path::PathBuf::from(name_or_path)
    } else {
        crate::config::config_dir().join(format!("{name_or_path}.toml"))
    }
}

/// Loads `config/workcell.toml` (or a path).
pub fn load_workcell(name_or_path: &str) -> Result<Workcell, ConfigError> {
    load_workcell_file(&workcell_file(name_or_path))
}

/// Largest image side a camera may have (px): frames are allocated from it.
pub const MAX_IMAGE_SIDE: u32 = 8192;

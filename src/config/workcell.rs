//! `config/workcell.toml`: the board, its tags, the cubes, the camera and block detection,
//! validated into [`Workcell`], the one model of the workcell that the simulator, vision, the
//! events' layouts and scoring, the dashboard and Lua (`config.workcell`) all read.

use super::BadValue;
use super::pieces::{Colour, CubeSize, Cubes};
use super::{ConfigError, read_toml};
use crate::camera::model::{CameraPose, DepthSensor, Intrinsics};
use nalgebra::Vector3;
use serde::Deserialize;
use std::path::Path;

/// The file's schema.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    board: BoardTable,
    tags: TagsTable,
    cubes: CubesTable,
    camera: CameraTable,
    #[serde(default)]
    noise: Option<NoiseTable>,
    #[serde(default)]
    blocks: Vec<BlockTable>,
    #[serde(default)]
    sim: Option<SimTable>,
    vision: VisionTable,
    #[serde(default)]
    events: Option<EventsTable>,
}

/// `[events]`: where the competition events' pieces start.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct EventsTable {
    /// Distance from the base (mm) pieces start within: a top-down grasp and its approach from
    /// the travel height must reach them.
    reach: [f64; 2],
    /// The smallest x (mm) a piece starts at (40: in front of the base).
    #[serde(default = "default_min_x")]
    min_x: f64,
}

fn default_min_x() -> f64 {
    40.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CubesTable {
    large: f64,
    small: f64,
    /// The blocks' density (kg/m³): the payload the arm carries.
    #[serde(default = "wood_density")]
    density_kg_m3: f64,
}

/// Pine, about (kg/m³): the lab's wooden blocks.
fn wood_density() -> f64 {
    600.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VisionTable {
    min_height_mm: f64,
    face_tolerance_mm: f64,
    colours: std::collections::BTreeMap<String, ColourTable>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ColourTable {
    hue: [f64; 2],
    s_min: f64,
    v_min: f64,
}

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

/// What block detection needs to know.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockVision {
    /// Pixels lower than this above the board are board (tags, lines, shadows) (mm).
    pub min_height_mm: f64,
    /// A top face is the pixels within this of its height (mm).
    pub face_tolerance_mm: f64,
    /// The colours, in the order they are tried.
    pub colours: Vec<ColourRange>,
    /// The cubes to tell apart (`[cubes]`).
    pub cubes: Cubes,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SimTable {
    /// Whether the simulated arm gives way under gravity as its robot config's `[sag]` says.
    #[serde(default)]
    arm_sag: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NoiseTable {
    /// A named preset (sim/noise.rs PRESETS) the keys below change; "default" when absent.
    #[serde(default)]
    preset: Option<String>,
    pixel_sigma: Option<f64>,
    depth_sigma_1m: Option<f64>,
    bias_near_mm: Option<f64>,
    bias_far_mm: Option<f64>,
    range_scale: Option<f64>,
    hole_jump_mm: Option<f64>,
    grazing_deg: Option<f64>,
    mixed_fraction: Option<f64>,
    shadow_baseline_mm: Option<f64>,
    quant_mm: Option<f64>,
    exposure: Option<f64>,
    white_balance: Option<[f64; 3]>,
    gradient: Option<f64>,
    shadow: Option<f64>,
    specular: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BlockTable {
    colour: String,
    size: String,
    x: f64,
    y: f64,
    #[serde(default)]
    yaw: f64,
    /// Index (0-based, in this list) of the block it stands on.
    on: Option<usize>,
    /// cube (default), cylinder, semicircle, wedge or arch.
    shape: Option<String>,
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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoardTable {
    x: [f64; 2],
    y: [f64; 2],
    grid: f64,
    line_width: f64,
    #[serde(default)]
    grid_origin: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TagsTable {
    family: String,
    size: f64,
    positions: Vec<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraTable {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    #[serde(default)]
    dist: [f64; 5],
    depth_scale: f64,
    position: [f64; 3],
    look_at: [f64; 3],
    #[serde(default)]
    depth: Option<DepthTable>,
}

/// `[camera.depth]`: the depth sensor's own image and where it sits.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DepthTable {
    width: u32,
    height: u32,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    rotation_rpy: [f64; 3],
    translation: [f64; 3],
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
    pub noise: super::noise::NoiseModel,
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
        super::config_dir().join(format!("{name_or_path}.toml"))
    }
}

/// Loads `config/workcell.toml` (or a path).
pub fn load_workcell(name_or_path: &str) -> Result<Workcell, ConfigError> {
    load_workcell_file(&workcell_file(name_or_path))
}

/// Reads a workcell file; one that says `extends = "NAME"` is that workcell (`NAME.toml`
/// beside it) with this file's tables merged over it key by key (a table merges, any other
/// value, arrays included, replaces), so a second station states only what differs.
fn read_extended<T: serde::de::DeserializeOwned>(
    file: &Path,
    depth: usize,
) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(file).map_err(|e| ConfigError::Read {
        file: file.to_path_buf(),
        reason: e.to_string(),
    })?;
    if !text.lines().any(|l| l.trim_start().starts_with("extends")) {
        return super::parse_toml(file, &text);
    }
    let merged = extended_table(file, &text, depth)?;
    toml::Value::Table(merged)
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::Parse {
            file: file.to_path_buf(),
            message: format!(
                "{} (with the workcell it extends)",
                e.to_string().trim_end()
            ),
        })
}

fn extended_table(file: &Path, text: &str, depth: usize) -> Result<toml::Table, ConfigError> {
    let mut own: toml::Table = super::parse_toml(file, text)?;
    let Some(base) = own.remove("extends") else {
        return Ok(own);
    };
    let invalid = |message: String| ConfigError::Invalid {
        file: file.to_path_buf(),
        key: "extends".into(),
        message,
    };
    let name = base
        .as_str()
        .filter(|n| !n.is_empty() && !n.contains(['/', '\\']) && !n.starts_with('.'))
        .ok_or_else(|| invalid(format!("{base}: the name of a workcell file beside this one, without .toml, e.g. \"workcell\"")))?;
    if depth >= 4 {
        return Err(invalid(format!(
            "{name:?}: workcells extend each other more than 4 deep (a cycle?)"
        )));
    }
    let base_file = file.with_file_name(format!("{name}.toml"));
    let base_text = std::fs::read_to_string(&base_file).map_err(|e| ConfigError::Read {
        file: base_file.clone(),
        reason: e.to_string(),
    })?;
    let mut merged = extended_table(&base_file, &base_text, depth + 1)?;
    merge(&mut merged, own);
    Ok(merged)
}

fn merge(into: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

/// Loads and validates a workcell file.
pub fn load_workcell_file(file: &Path) -> Result<Workcell, ConfigError> {
    let raw: File = read_extended(file, 0)?;
    let err = |key: &str, message: String| ConfigError::Invalid {
        file: file.to_path_buf(),
        key: key.into(),
        message,
    };
    for (key, r) in [("board.x", raw.board.x), ("board.y", raw.board.y)] {
        if r[0].partial_cmp(&r[1]) != Some(std::cmp::Ordering::Less) {
            return Err(err(
                key,
                format!("{r:?}: write [min, max] with min < max (mm)"),
            ));
        }
    }
    if raw
        .board
        .grid_origin
        .iter()
        .any(|v| !v.is_finite() || v.abs() > 10_000.0)
    {
        return Err(err(
            "board.grid_origin",
            format!(
                "{:?}: a point [x, y] (mm) the grid lines pass through, within 10 m",
                raw.board.grid_origin
            ),
        ));
    }
    if !(raw.board.grid > 0.0
        && raw.board.line_width > 0.0
        && raw.board.line_width < raw.board.grid)
    {
        return Err(err(
            "board.grid",
            format!(
                "grid {} and line width {} must be positive, the line thinner than the grid",
                raw.board.grid, raw.board.line_width
            ),
        ));
    }
    if raw.tags.family != "tagStandard41h12" {
        return Err(err(
            "tags.family",
            format!(
                "\"{}\": the simulator renders tagStandard41h12 (the lab's family)",
                raw.tags.family
            ),
        ));
    }
    if !(raw.tags.size.is_finite() && raw.tags.size > 0.0) {
        return Err(err(
            "tags.size",
            format!("{} must be positive (mm)", raw.tags.size),
        ));
    }
    let mut tags = Vec::new();
    for (i, p) in raw.tags.positions.iter().enumerate() {
        let key = format!("tags.positions[{i}]");
        if !(p.len() == 3 || p.len() == 4) || p.iter().any(|v| !v.is_finite()) {
            return Err(err(
                &key,
                format!("{p:?}: write [id, x, y] or [id, x, y, yaw] (mm, rad)"),
            ));
        }
        if p[0] < 0.0 || p[0].fract() != 0.0 || p[0] > 2114.0 {
            return Err(err(&key, format!("id {} must be a tag id (0–2114)", p[0])));
        }
        if tags.iter().any(|t: &TagPlacement| t.id == p[0] as u32) {
            return Err(err(&key, format!("id {} appears twice", p[0])));
        }
        let yaw = p.get(3).copied().unwrap_or(0.0);
        if yaw.abs() > std::f64::consts::TAU {
            return Err(err(
                &key,
                format!("yaw {yaw} is more than a turn: write radians (math.rad in Lua)"),
            ));
        }
        tags.push(TagPlacement {
            id: p[0] as u32,
            centre: [p[1], p[2]],
            yaw,
            size: raw.tags.size,
        });
    }
    let cubes = Cubes::new(raw.cubes.large, raw.cubes.small).map_err(|e| err("cubes", e.0))?;
    let density_kg_m3 = raw.cubes.density_kg_m3;
    if !(density_kg_m3.is_finite() && density_kg_m3 > 0.0 && density_kg_m3 < 20_000.0) {
        return Err(err(
            "cubes.density_kg_m3",
            format!("{density_kg_m3} kg/m³: above 0 and below 20000 (pine is about 600)"),
        ));
    }
    let c = &raw.camera;
    if c.width == 0
        || c.height == 0
        || !(c.fx.is_finite() && c.fy.is_finite() && c.fx > 0.0 && c.fy > 0.0)
    {
        return Err(err(
            "camera",
            "width, height, fx and fy must be positive".into(),
        ));
    }
    if c.width > MAX_IMAGE_SIDE || c.height > MAX_IMAGE_SIDE {
        return Err(err(
            "camera",
            format!(
                "{}×{} px is larger than any camera armlab takes (at most {MAX_IMAGE_SIDE} px a side)",
                c.width, c.height
            ),
        ));
    }
    if !(c.depth_scale.is_finite() && c.depth_scale > 0.0) {
        return Err(err(
            "camera.depth_scale",
            format!("{} must be positive (mm per count)", c.depth_scale),
        ));
    }
    let camera = CameraPose::look_at(Vector3::from(c.position), Vector3::from(c.look_at))
        .map_err(|e| err("camera.look_at", e.0))?;
    let intrinsics = Intrinsics {
        width: c.width,
        height: c.height,
        fx: c.fx,
        fy: c.fy,
        cx: c.cx,
        cy: c.cy,
        dist: c.dist,
    };
    let depth_sensor = match &c.depth {
        None => DepthSensor::aligned(&intrinsics),
        Some(d) => parse_depth_sensor(d).map_err(|e| err("camera.depth", e.0))?,
    };
    let noise = parse_noise(&raw.noise, &err)?;
    let blocks = parse_blocks(file, &raw.blocks, &cubes)?;
    let v = &raw.vision;
    if !(v.min_height_mm > 0.0 && v.min_height_mm < cubes.small_mm) {
        return Err(err(
            "vision.min_height_mm",
            format!(
                "{} must be above 0 and below a small cube's {} mm",
                v.min_height_mm, cubes.small_mm
            ),
        ));
    }
    if !(v.face_tolerance_mm > 0.0 && v.face_tolerance_mm < cubes.small_mm / 2.0) {
        return Err(err(
            "vision.face_tolerance_mm",
            format!(
                "{} must be between 0 and half a small cube ({} mm)",
                v.face_tolerance_mm,
                cubes.small_mm / 2.0
            ),
        ));
    }
    let mut colours = Vec::new();
    for (name, c) in &v.colours {
        let key = format!("vision.colours.{name}");
        let colour = Colour::parse(name).map_err(|e| err(&key, e.0))?;
        if c.hue.iter().any(|h| !(0.0..=180.0).contains(h)) {
            return Err(err(
                &format!("{key}.hue"),
                format!("{:?}: hues are 0–180 (OpenCV's scale)", c.hue),
            ));
        }
        if !((0.0..=255.0).contains(&c.s_min) && (0.0..=255.0).contains(&c.v_min)) {
            return Err(err(
                &key,
                format!("s_min {} and v_min {} must be 0–255", c.s_min, c.v_min),
            ));
        }
        colours.push(ColourRange {
            colour,
            hue: c.hue,
            s_min: c.s_min,
            v_min: c.v_min,
        });
    }
    // Tried in rainbow order, whatever order the file lists them in.
    colours.sort_by_key(|c| c.colour);
    let vision = BlockVision {
        min_height_mm: v.min_height_mm,
        face_tolerance_mm: v.face_tolerance_mm,
        colours,
        cubes,
    };
    let sag = raw.sim.as_ref().is_some_and(|s| s.arm_sag);
    let events_min_x = raw.events.as_ref().map_or(40.0, |e| e.min_x);
    if !(events_min_x.is_finite() && events_min_x.abs() < 1000.0) {
        return Err(err(
            "events.min_x",
            format!("{events_min_x}: mm, within ±1000"),
        ));
    }
    let events_reach = match &raw.events {
        None => (150.0, 400.0),
        Some(e) => {
            let [lo, hi] = e.reach;
            if !(lo.is_finite() && hi.is_finite() && lo >= 50.0 && hi > lo + 50.0 && hi < 2000.0) {
                return Err(err(
                    "events.reach",
                    format!(
                        "{:?}: [near, far] mm from the base, near ≥ 50 and far at least 50 beyond it",
                        e.reach
                    ),
                ));
            }
            (lo, hi)
        }
    };
    Ok(Workcell {
        events_reach,
        events_min_x,
        board: Board {
            x: raw.board.x,
            y: raw.board.y,
            grid: raw.board.grid,
            line_width: raw.board.line_width,
            grid_origin: raw.board.grid_origin,
        },
        tag_family: raw.tags.family,
        tag_size: raw.tags.size,
        tags,
        cubes,
        intrinsics,
        depth_scale: c.depth_scale,
        camera,
        depth_sensor,
        noise,
        blocks,
        sag,
        density_kg_m3,
        vision,
    })
}

/// `[camera.depth]`, checked: a plausible image and a small offset from the colour camera.
fn parse_depth_sensor(d: &DepthTable) -> Result<DepthSensor, BadValue> {
    if d.width == 0 || d.height == 0 || d.width > MAX_IMAGE_SIDE || d.height > MAX_IMAGE_SIDE {
        return Err(BadValue(format!(
            "{}×{} px: width and height from 1 to {MAX_IMAGE_SIDE}",
            d.width, d.height
        )));
    }
    let fine = |v: f64| v.is_finite() && v > 0.0;
    if !(fine(d.fx) && fine(d.fy) && d.cx.is_finite() && d.cy.is_finite()) {
        return Err(BadValue(format!(
            "fx {} and fy {} must be positive, cx {} and cy {} numbers",
            d.fx, d.fy, d.cx, d.cy
        )));
    }
    // A depth sensor sits beside the colour lens: centimetres and a few degrees, not more.
    let within = |key: &str, v: &[f64; 3], limit: f64, unit: &str| {
        if v.iter().all(|a| a.is_finite() && a.abs() <= limit) {
            Ok(())
        } else {
            Err(BadValue(format!(
                "{key} {v:?}: each within ±{limit} {unit} of the colour camera's"
            )))
        }
    };
    within("rotation_rpy", &d.rotation_rpy, 0.2, "rad about the axes")?;
    within("translation", &d.translation, 100.0, "mm along the axes")?;
    let [roll, pitch, yaw] = d.rotation_rpy;
    Ok(DepthSensor {
        intrinsics: Intrinsics {
            width: d.width,
            height: d.height,
            fx: d.fx,
            fy: d.fy,
            cx: d.cx,
            cy: d.cy,
            dist: [0.0; 5],
        },
        depth_to_colour: crate::kin::pose::Frame::new(
            crate::kin::pose::matrix_from_rpy(roll, pitch, yaw),
            Vector3::from(d.translation),
        ),
    })
}

/// One number of `[noise]`: its key, the file's value, the model's field, its range and unit.
type NoiseKey<'a> = (&'a str, Option<f64>, &'a mut f64, f64, f64, &'a str);

/// The `[noise]` table: a preset and the keys that change it, each checked.
fn parse_noise(
    table: &Option<NoiseTable>,
    err: &dyn Fn(&str, String) -> ConfigError,
) -> Result<super::noise::NoiseModel, ConfigError> {
    use super::noise::NoiseModel;
    let Some(n) = table else {
        return NoiseModel::preset("default", 0).map_err(|e| err("noise.preset", e.0));
    };
    let mut m = NoiseModel::preset(n.preset.as_deref().unwrap_or("default"), 0)
        .map_err(|e| err("noise.preset", e.0))?;
    let check = |key: &str,
                 v: Option<f64>,
                 lo: f64,
                 hi: f64,
                 unit: &str|
     -> Result<Option<f64>, ConfigError> {
        match v {
            Some(x) if !(x.is_finite() && (lo..=hi).contains(&x)) => Err(err(
                &format!("noise.{key}"),
                format!("{x} must be from {lo} to {hi} {unit}"),
            )),
            other => Ok(other),
        }
    };
    // (key, the file's value, the model's field, range, unit): each given key is checked and
    // replaces the preset's value.
    let keys: [NoiseKey<'_>; 14] = [
        (
            "pixel_sigma",
            n.pixel_sigma,
            &mut m.pixel_sigma,
            0.0,
            64.0,
            "grey levels",
        ),
        (
            "depth_sigma_1m",
            n.depth_sigma_1m,
            &mut m.depth_sigma_1m,
            0.0,
            50.0,
            "mm",
        ),
        (
            "bias_near_mm",
            n.bias_near_mm,
            &mut m.bias_near_mm,
            -100.0,
            100.0,
            "mm",
        ),
        (
            "bias_far_mm",
            n.bias_far_mm,
            &mut m.bias_far_mm,
            -100.0,
            100.0,
            "mm",
        ),
        (
            "range_scale",
            n.range_scale,
            &mut m.range_scale,
            -0.05,
            0.05,
            "(a fraction of the range: 0.004 reads 4 mm far at 1 m)",
        ),
        (
            "hole_jump_mm",
            n.hole_jump_mm,
            &mut m.hole_jump_mm,
            0.0,
            1000.0,
            "mm (0 = off)",
        ),
        (
            "grazing_deg",
            n.grazing_deg,
            &mut m.grazing_deg,
            0.0,
            90.0,
            "degrees (0 = off)",
        ),
        (
            "mixed_fraction",
            n.mixed_fraction,
            &mut m.mixed_fraction,
            0.0,
            1.0,
            "(a fraction)",
        ),
        (
            "shadow_baseline_mm",
            n.shadow_baseline_mm,
            &mut m.shadow_baseline_mm,
            0.0,
            500.0,
            "mm (0 = off)",
        ),
        (
            "quant_mm",
            n.quant_mm,
            &mut m.quant_mm,
            0.0,
            10.0,
            "mm (0 = off)",
        ),
        (
            "exposure",
            n.exposure,
            &mut m.exposure,
            -0.9,
            2.0,
            "(−0.25 is a quarter darker)",
        ),
        (
            "gradient",
            n.gradient,
            &mut m.gradient,
            0.0,
            1.0,
            "(a fraction across the image)",
        ),
        (
            "shadow",
            n.shadow,
            &mut m.shadow,
            0.0,
            1.0,
            "(the fraction of light lost in the umbra; 0 = off)",
        ),
        (
            "specular",
            n.specular,
            &mut m.specular,
            0.0,
            1.0,
            "(highlight strength; 0 = matt)",
        ),
    ];
    for (key, given, field, lo, hi, unit) in keys {
        if let Some(v) = check(key, given, lo, hi, unit)? {
            *field = v;
        }
    }
    if let Some(wb) = n.white_balance {
        for (c, v) in wb.iter().enumerate() {
            check(
                &format!("white_balance[{c}]"),
                Some(*v),
                0.1,
                4.0,
                "(a gain)",
            )?;
        }
        m.white_balance = wb;
    }
    Ok(m)
}

/// The `[[blocks]]` of a workcell or scene file.
fn parse_blocks(
    file: &Path,
    raw: &[BlockTable],
    cubes: &Cubes,
) -> Result<Vec<BlockPlacement>, ConfigError> {
    let err = |key: &str, message: String| ConfigError::Invalid {
        file: file.to_path_buf(),
        key: key.into(),
        message,
    };
    let mut blocks: Vec<BlockPlacement> = Vec::new();
    for (i, b) in raw.iter().enumerate() {
        let key = format!("blocks[{i}]");
        let colour = Colour::parse(&b.colour).map_err(|e| err(&key, e.0))?;
        let size = CubeSize::parse(&b.size)
            .map(|c| cubes.side(c))
            .map_err(|e| err(&key, e.0))?;
        let shape = match &b.shape {
            None => super::pieces::Shape::Cube,
            Some(name) => super::pieces::Shape::parse(name).map_err(|e| err(&key, e.0))?,
        };
        let z = match b.on {
            None => 0.0,
            Some(j) if j < i => blocks[j].base[2] + blocks[j].size,
            Some(j) => {
                return Err(err(
                    &key,
                    format!(
                        "on = {j}: a block can stand only on one listed before it (index < {i})"
                    ),
                ));
            }
        };
        blocks.push(BlockPlacement {
            colour,
            size,
            base: [b.x, b.y, z],
            yaw: b.yaw,
            shape,
        });
    }
    Ok(blocks)
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    blocks: Vec<BlockTable>,
}

/// Largest image side a camera may have (px): frames are allocated from it.
pub const MAX_IMAGE_SIDE: u32 = 8192;

/// A scene: `config/scenes/NAME.toml` (or a path) holding `[[blocks]]` as in the workcell,
/// sized by the workcell's `cubes`.
pub fn load_scene(name_or_path: &str, cubes: &Cubes) -> Result<Vec<BlockPlacement>, ConfigError> {
    let file = if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
        std::path::PathBuf::from(name_or_path)
    } else {
        super::config_dir()
            .join("scenes")
            .join(format!("{name_or_path}.toml"))
    };
    let raw: SceneFile = read_toml(&file)?;
    parse_blocks(&file, &raw.blocks, cubes)
}

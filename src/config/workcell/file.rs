//! The workcell file's schema (every table with unknown keys refused) and `extends`: a
//! workcell stated as another with some keys changed.

use crate::config::ConfigError;
use serde::Deserialize;
use std::path::Path;

/// The file's schema.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct File {
    pub(super) board: BoardTable,
    pub(super) tags: TagsTable,
    pub(super) cubes: CubesTable,
    pub(super) camera: CameraTable,
    #[serde(default)]
    pub(super) noise: Option<NoiseTable>,
    #[serde(default)]
    pub(super) blocks: Vec<BlockTable>,
    #[serde(default)]
    pub(super) sim: Option<SimTable>,
    pub(super) vision: VisionTable,
    #[serde(default)]
    pub(super) events: Option<EventsTable>,
}

/// `[events]`: where the competition events' pieces start.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct EventsTable {
    /// Distance from the base (mm) pieces start within: a top-down grasp and its approach from
    /// the travel height must reach them.
    pub(super) reach: [f64; 2],
    /// The smallest x (mm) a piece starts at (40: in front of the base).
    #[serde(default = "default_min_x")]
    pub(super) min_x: f64,
}

fn default_min_x() -> f64 {
    40.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CubesTable {
    pub(super) large: f64,
    pub(super) small: f64,
    /// The blocks' density (kg/m³): the payload the arm carries.
    #[serde(default = "wood_density")]
    pub(super) density_kg_m3: f64,
}

/// Pine, about (kg/m³): the lab's wooden blocks.
fn wood_density() -> f64 {
    600.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct VisionTable {
    pub(super) min_height_mm: f64,
    pub(super) face_tolerance_mm: f64,
    /// Frames of a still scene fused into each frame the station reads (absent: 1).
    #[serde(default)]
    pub(super) frames: Option<i64>,
    pub(super) colours: std::collections::BTreeMap<String, ColourTable>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ColourTable {
    pub(super) hue: [f64; 2],
    pub(super) s_min: f64,
    pub(super) v_min: f64,
    #[serde(default)]
    pub(super) white_min: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SimTable {
    /// Whether the simulated arm gives way under gravity as its robot config's `[sag]` says.
    #[serde(default)]
    pub(super) arm_sag: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct NoiseTable {
    /// A named preset (sim/noise.rs PRESETS) the keys below change; "default" when absent.
    #[serde(default)]
    pub(super) preset: Option<String>,
    pub(super) pixel_sigma: Option<f64>,
    pub(super) depth_sigma_1m: Option<f64>,
    pub(super) bias_near_mm: Option<f64>,
    pub(super) bias_far_mm: Option<f64>,
    pub(super) range_scale: Option<f64>,
    pub(super) hole_jump_mm: Option<f64>,
    pub(super) grazing_deg: Option<f64>,
    pub(super) mixed_fraction: Option<f64>,
    pub(super) shadow_baseline_mm: Option<f64>,
    pub(super) quant_mm: Option<f64>,
    pub(super) exposure: Option<f64>,
    pub(super) white_balance: Option<[f64; 3]>,
    pub(super) gradient: Option<f64>,
    pub(super) shadow: Option<f64>,
    pub(super) specular: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BlockTable {
    pub(super) colour: String,
    pub(super) size: String,
    pub(super) x: f64,
    pub(super) y: f64,
    #[serde(default)]
    pub(super) yaw: f64,
    /// Index (0-based, in this list) of the block it stands on.
    pub(super) on: Option<usize>,
    /// cube (default), cylinder, semicircle, wedge, arch or post.
    pub(super) shape: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BoardTable {
    pub(super) x: [f64; 2],
    pub(super) y: [f64; 2],
    pub(super) grid: f64,
    pub(super) line_width: f64,
    #[serde(default)]
    pub(super) grid_origin: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct TagsTable {
    pub(super) family: String,
    pub(super) size: f64,
    pub(super) positions: Vec<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CameraTable {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) fx: f64,
    pub(super) fy: f64,
    pub(super) cx: f64,
    pub(super) cy: f64,
    #[serde(default)]
    pub(super) dist: [f64; 5],
    pub(super) depth_scale: f64,
    pub(super) position: [f64; 3],
    pub(super) look_at: [f64; 3],
    #[serde(default)]
    pub(super) depth: Option<DepthTable>,
}

/// `[camera.depth]`: the depth sensor's own image and where it sits.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct DepthTable {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) fx: f64,
    pub(super) fy: f64,
    pub(super) cx: f64,
    pub(super) cy: f64,
    pub(super) rotation_rpy: [f64; 3],
    pub(super) translation: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneFile {
    #[serde(default)]
    pub(super) blocks: Vec<BlockTable>,
}

/// Reads a workcell file; one that says `extends = "NAME"` is that workcell (`NAME.toml`
/// beside it) with this file's tables merged over it key by key (a table merges, any other
/// value, arrays included, replaces), so a second station states only what differs.
pub(super) fn read_extended<T: serde::de::DeserializeOwned>(
    file: &Path,
    depth: usize,
) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(file).map_err(|e| ConfigError::Read {
        file: file.to_path_buf(),
        reason: e.to_string(),
    })?;
    if !text.lines().any(|l| l.trim_start().starts_with("extends")) {
        return crate::config::parse_toml(file, &text);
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
    let mut own: toml::Table = crate::config::parse_toml(file, text)?;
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

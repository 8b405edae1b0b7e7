//! A workcell file checked table by table into a [`Workcell`]: each bad value is refused with
//! its key, the value, and what to write instead.

use super::file::{
    BlockTable, BoardTable, CameraTable, DepthTable, EventsTable, File, NoiseTable, SceneFile,
    TagsTable, VisionTable, read_extended,
};
use super::{
    BlockPlacement, BlockVision, Board, ColourRange, MAX_IMAGE_SIDE, TagPlacement, Workcell,
};
use crate::camera::model::{CameraPose, DepthSensor, Intrinsics};
use crate::config::pieces::{Colour, CubeSize, Cubes};
use crate::config::{BadValue, ConfigError, read_toml};
use nalgebra::Vector3;
use std::path::Path;

/// Loads and validates a workcell file.
pub fn load_workcell_file(file: &Path) -> Result<Workcell, ConfigError> {
    let raw: File = read_extended(file, 0)?;
    let err = |key: &str, message: String| ConfigError::Invalid {
        file: file.to_path_buf(),
        key: key.into(),
        message,
    };
    let board = parse_board(&raw.board, &err)?;
    let tags = parse_tags(&raw.tags, &err)?;
    let cubes = Cubes::new(raw.cubes.large, raw.cubes.small).map_err(|e| err("cubes", e.0))?;
    let density_kg_m3 = raw.cubes.density_kg_m3;
    if !(density_kg_m3.is_finite() && density_kg_m3 > 0.0 && density_kg_m3 < 20_000.0) {
        return Err(err(
            "cubes.density_kg_m3",
            format!("{density_kg_m3} kg/m³: above 0 and below 20000 (pine is about 600)"),
        ));
    }
    let (intrinsics, camera, depth_sensor) = parse_camera(&raw.camera, &err)?;
    let noise = parse_noise(&raw.noise, &err)?;
    let blocks = parse_blocks(file, &raw.blocks, &cubes)?;
    let vision = parse_vision(&raw.vision, cubes, &err)?;
    let (events_min_x, events_reach) = parse_events(&raw.events, &err)?;
    Ok(Workcell {
        events_reach,
        events_min_x,
        board,
        tag_family: raw.tags.family,
        tag_size: raw.tags.size,
        tags,
        cubes,
        intrinsics,
        depth_scale: raw.camera.depth_scale,
        camera,
        depth_sensor,
        noise,
        blocks,
        sag: raw.sim.as_ref().is_some_and(|s| s.arm_sag),
        density_kg_m3,
        vision,
    })
}

/// How a parser names a bad key: its dotted key and what is wrong, made into the file's error.
type Invalid<'a> = dyn Fn(&str, String) -> ConfigError + 'a;

/// `[board]`, checked: its extent, grid origin, grid and line width.
fn parse_board(b: &BoardTable, err: &Invalid) -> Result<Board, ConfigError> {
    for (key, r) in [("board.x", b.x), ("board.y", b.y)] {
        if r[0].partial_cmp(&r[1]) != Some(std::cmp::Ordering::Less) {
            return Err(err(
                key,
                format!("{r:?}: write [min, max] with min < max (mm)"),
            ));
        }
    }
    if b.grid_origin
        .iter()
        .any(|v| !v.is_finite() || v.abs() > 10_000.0)
    {
        return Err(err(
            "board.grid_origin",
            format!(
                "{:?}: a point [x, y] (mm) the grid lines pass through, within 10 m",
                b.grid_origin
            ),
        ));
    }
    if !(b.grid > 0.0 && b.line_width > 0.0 && b.line_width < b.grid) {
        return Err(err(
            "board.grid",
            format!(
                "grid {} and line width {} must be positive, the line thinner than the grid",
                b.grid, b.line_width
            ),
        ));
    }
    Ok(Board {
        x: b.x,
        y: b.y,
        grid: b.grid,
        line_width: b.line_width,
        grid_origin: b.grid_origin,
    })
}

/// `[tags]`, checked: the family the simulator renders, the size, and each placement.
fn parse_tags(t: &TagsTable, err: &Invalid) -> Result<Vec<TagPlacement>, ConfigError> {
    if t.family != "tagStandard41h12" {
        return Err(err(
            "tags.family",
            format!(
                "\"{}\": the simulator renders tagStandard41h12 (the lab's family)",
                t.family
            ),
        ));
    }
    if !(t.size.is_finite() && t.size > 0.0) {
        return Err(err(
            "tags.size",
            format!("{} must be positive (mm)", t.size),
        ));
    }
    let mut tags = Vec::new();
    for (i, p) in t.positions.iter().enumerate() {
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
            size: t.size,
        });
    }
    Ok(tags)
}

/// `[camera]`, checked: the colour camera's lens and true pose, and the depth sensor beside it.
fn parse_camera(
    c: &CameraTable,
    err: &Invalid,
) -> Result<(Intrinsics, CameraPose, DepthSensor), ConfigError> {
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
    Ok((intrinsics, camera, depth_sensor))
}

/// `[vision]`, checked against the cubes: the height and face thresholds and the colour
/// windows (tried in rainbow order, whatever order the file lists them in).
fn parse_vision(v: &VisionTable, cubes: Cubes, err: &Invalid) -> Result<BlockVision, ConfigError> {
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
    let frames = v.frames.unwrap_or(1);
    let most = super::MAX_FUSED_FRAMES as i64;
    if !(1..=most).contains(&frames) {
        return Err(err(
            "vision.frames",
            format!(
                "{frames}: frames fused into each frame are 1 (none fused) to {most} (a second at 30 fps)"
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
        if !(0.0..=2.0).contains(&c.white_min) {
            return Err(err(
                &format!("{key}.white_min"),
                format!(
                    "{}: the least value as a share of the board's white is 0–2 (0: none)",
                    c.white_min
                ),
            ));
        }
        colours.push(ColourRange {
            colour,
            hue: c.hue,
            s_min: c.s_min,
            v_min: c.v_min,
            white_min: c.white_min,
        });
    }
    colours.sort_by_key(|c| c.colour);
    Ok(BlockVision {
        min_height_mm: v.min_height_mm,
        face_tolerance_mm: v.face_tolerance_mm,
        frames: frames as usize,
        colours,
        cubes,
    })
}

/// `[events]`, checked: where the competition events' pieces start, as (min x, (near, far))
/// in mm; in front of the base (x ≥ 40) and 150–400 mm from it when the table is absent.
fn parse_events(e: &Option<EventsTable>, err: &Invalid) -> Result<(f64, (f64, f64)), ConfigError> {
    let min_x = e.as_ref().map_or(40.0, |e| e.min_x);
    if !(min_x.is_finite() && min_x.abs() < 1000.0) {
        return Err(err("events.min_x", format!("{min_x}: mm, within ±1000")));
    }
    let Some(e) = e else {
        return Ok((min_x, (150.0, 400.0)));
    };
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
    Ok((min_x, (lo, hi)))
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
) -> Result<crate::config::noise::NoiseModel, ConfigError> {
    use crate::config::noise::NoiseModel;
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
    #[rustfmt::skip]
    let keys: [NoiseKey<'_>; 14] = [
        ("pixel_sigma", n.pixel_sigma, &mut m.pixel_sigma, 0.0, 64.0, "grey levels"),
        ("depth_sigma_1m", n.depth_sigma_1m, &mut m.depth_sigma_1m, 0.0, 50.0, "mm"),
        ("bias_near_mm", n.bias_near_mm, &mut m.bias_near_mm, -100.0, 100.0, "mm"),
        ("bias_far_mm", n.bias_far_mm, &mut m.bias_far_mm, -100.0, 100.0, "mm"),
        ("range_scale", n.range_scale, &mut m.range_scale, -0.05, 0.05, "(a fraction of the range: 0.004 reads 4 mm far at 1 m)"),
        ("hole_jump_mm", n.hole_jump_mm, &mut m.hole_jump_mm, 0.0, 1000.0, "mm (0 = off)"),
        ("grazing_deg", n.grazing_deg, &mut m.grazing_deg, 0.0, 90.0, "degrees (0 = off)"),
        ("mixed_fraction", n.mixed_fraction, &mut m.mixed_fraction, 0.0, 1.0, "(a fraction)"),
        ("shadow_baseline_mm", n.shadow_baseline_mm, &mut m.shadow_baseline_mm, 0.0, 500.0, "mm (0 = off)"),
        ("quant_mm", n.quant_mm, &mut m.quant_mm, 0.0, 10.0, "mm (0 = off)"),
        ("exposure", n.exposure, &mut m.exposure, -0.9, 2.0, "(−0.25 is a quarter darker)"),
        ("gradient", n.gradient, &mut m.gradient, 0.0, 1.0, "(a fraction across the image)"),
        ("shadow", n.shadow, &mut m.shadow, 0.0, 1.0, "(the fraction of light lost in the umbra; 0 = off)"),
        ("specular", n.specular, &mut m.specular, 0.0, 1.0, "(highlight strength; 0 = matt)"),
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
            None => crate::config::pieces::Shape::Cube,
            Some(name) => crate::config::pieces::Shape::parse(name).map_err(|e| err(&key, e.0))?,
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

/// A scene: `config/scenes/NAME.toml` (or a path) holding `[[blocks]]` as in the workcell,
/// sized by the workcell's `cubes`.
pub fn load_scene(name_or_path: &str, cubes: &Cubes) -> Result<Vec<BlockPlacement>, ConfigError> {
    let file = if name_or_path.ends_with(".toml") || name_or_path.contains('/') {
        std::path::PathBuf::from(name_or_path)
    } else {
        crate::config::config_dir()
            .join("scenes")
            .join(format!("{name_or_path}.toml"))
    };
    let raw: SceneFile = read_toml(&file)?;
    parse_blocks(&file, &raw.blocks, cubes)
}

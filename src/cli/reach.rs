//! `armlab reach`: where a top-down grasp is possible over the board, on a grid, as numbers and
//! as a PNG map (green reachable, dark red not; the arm's base is the dark spot at the bottom).

use crate::kin::reach::reach_map;
use clap::Args;
use std::path::PathBuf;

/// `armlab reach`.
#[derive(Debug, Args)]
pub struct ReachArgs {
    /// Robot: a name under config/arm/ or a path to a TOML file.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// Height of the grasp point (mm); the default is a large block's centre on the board
    /// (half the workcell's large cube side).
    #[arg(long)]
    pub z: Option<f64>,
    /// Grid step (mm).
    #[arg(long, default_value_t = 10.0)]
    pub step: f64,
    /// Write the map here as a PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Workcell config (its board is mapped).
    #[arg(long, default_value = "workcell")]
    pub workcell: String,
}

/// Pixels per grid cell in the PNG.
const CELL_PX: usize = 4;

/// Runs the map.
pub fn run(a: ReachArgs) -> anyhow::Result<i32> {
    if !(a.step.is_finite() && a.step >= 1.0) {
        anyhow::bail!("--step {}: use 1 mm or more", a.step);
    }
    let model = crate::kin::load::load_robot(&a.robot)?;
    let w = crate::config::workcell::load_workcell(&a.workcell)?;
    let z = a.z.unwrap_or(w.cubes.large_mm / 2.0);
    if !z.is_finite() {
        anyhow::bail!("--z {z}: give a height in mm");
    }
    let map = reach_map(&model, w.board.x, w.board.y, z, a.step);
    let total: usize = map.iter().map(|r| r.len()).sum();
    let ok: usize = map.iter().flatten().filter(|b| **b).count();
    println!(
        "{}: top-down grasps at z = {:.1} mm reachable at {ok} of {total} points ({:.1} %) of the board x {:?}, y {:?} mm every {:.0} mm",
        model.name(),
        z,
        100.0 * ok as f64 / total.max(1) as f64,
        w.board.x,
        w.board.y,
        a.step
    );
    if let Some(path) = &a.png {
        // The image's rows run along x (far edge at the top), columns along y (+y on the left),
        // as the board looks from behind the arm.
        let (ny, nx) = (map.len(), map.first().map_or(0, |r| r.len()));
        let (width, height) = (ny * CELL_PX, nx * CELL_PX);
        let mut rgb = vec![0u8; width * height * 3];
        for (j, row) in map.iter().enumerate() {
            for (i, reach) in row.iter().enumerate() {
                let c = if *reach { [60, 170, 80] } else { [90, 20, 25] };
                for dy in 0..CELL_PX {
                    for dx in 0..CELL_PX {
                        let (px, py) = (j * CELL_PX + dx, (nx - 1 - i) * CELL_PX + dy);
                        rgb[3 * (py * width + px)..3 * (py * width + px) + 3].copy_from_slice(&c);
                    }
                }
            }
        }
        crate::camera::replay::save_rgb_png(path, &rgb, height)?;
        println!("wrote {} ({width}×{height} px)", path.display());
    }
    Ok(0)
}

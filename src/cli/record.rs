//! `armlab record`: write frames from a camera to a folder that `replay` plays back.

use crate::camera::Camera;
use crate::camera::sim::SimCamera;
use crate::config::workcell::load_workcell;
use crate::sim::noise::NoiseModel;
use crate::sim::render::Scene;
use clap::Args;
use std::path::PathBuf;

/// `armlab record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Folder to write (created if missing).
    pub dir: PathBuf,
    /// Number of frames.
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    /// Seed of the simulator's noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Render without noise.
    #[arg(long)]
    pub clean: bool,
    /// Whose station's workcell to render: lite6 (config/workcell.toml) or rx200 (its own).
    #[arg(long, default_value = "lite6")]
    pub robot: String,
}

/// Records from the simulated camera (the RealSense backend is not built yet).
pub fn run(a: RecordArgs) -> anyhow::Result<i32> {
    let w = load_workcell(crate::config::arm::load_robot(&a.robot)?.workcell_name())?;
    let scene = Scene::from_workcell(&w).map_err(anyhow::Error::msg)?;
    // The workcell's own noise ([noise]: the `default` preset unless the station says
    // otherwise), with the seed asked for.
    let noise = if a.clean {
        NoiseModel::OFF
    } else {
        NoiseModel {
            seed: a.seed,
            ..w.noise
        }
    };
    let mut cam = SimCamera::new(scene, w.intrinsics, w.camera, w.depth_scale, noise, 2);
    let n = crate::camera::replay::record(
        &mut cam as &mut dyn Camera,
        &a.dir,
        a.frames,
        0.0,
        1.0 / 30.0,
    )?;
    println!(
        "recorded {n} frames from {} into {}",
        cam.describe(),
        a.dir.display()
    );
    Ok(0)
}

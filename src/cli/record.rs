//! `armlab record`: write frames from a camera to a folder that `replay:DIR` plays back, or to
//! a librealsense recording (`.bag`) that `realsense:FILE.bag` plays back.

use crate::camera::Camera;
use crate::camera::sim::SimCamera;
use crate::config::workcell::load_workcell;
use crate::runtime::Pace;
use crate::sim::noise::NoiseModel;
use crate::sim::render::Scene;
use anyhow::bail;
use clap::Args;
use std::path::{Path, PathBuf};

/// `armlab record`.
#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Where to write: a folder (created if missing) of PNG frames and camera.json, or a
    /// FILE.bag (a librealsense recording; built with `--features realsense`).
    pub out: PathBuf,
    /// Number of frames.
    #[arg(long, default_value_t = 10)]
    pub frames: usize,
    /// The camera: `sim` (the simulated workcell), `realsense` (the connected camera),
    /// `realsense:FILE.bag` or `replay:DIR` (to a folder only: converts a recording).
    #[arg(long, default_value = "sim")]
    pub camera: String,
    /// Seed of the simulator's noise (and of a random scene).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The simulator's pieces: the workcell's `[[blocks]]` (default), a scene under
    /// config/scenes/ (or a path), or `random` (6–12 blocks from --seed), as `armlab run` takes.
    #[arg(long)]
    pub scene: Option<String>,
    /// Render without noise.
    #[arg(long)]
    pub clean: bool,
    /// Whose station's workcell to render: lite6 (config/workcell.toml) or rx200 (its own).
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// Write over an existing recording (otherwise refused: a take is not replaced by accident).
    #[arg(long)]
    pub overwrite: bool,
}

/// Whether `out` names a librealsense recording.
fn is_bag(out: &Path) -> bool {
    out.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("bag"))
}

/// Records `a.frames` frames.
pub fn run(a: RecordArgs) -> anyhow::Result<i32> {
    let w = load_workcell(crate::kin::load::load_robot(&a.robot)?.workcell_name())?;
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
    let existing = if is_bag(&a.out) {
        a.out.exists()
    } else {
        a.out.join("camera.json").exists()
    };
    if existing && !a.overwrite {
        bail!(
            "{} holds a recording already: give another name, or add --overwrite to replace it",
            a.out.display()
        );
    }
    if is_bag(&a.out) {
        return record_bag(&a, &w, noise);
    }
    let mut cam: Box<dyn Camera> = match a.camera.as_str() {
        "sim" => {
            let scene = Scene::from_workcell(&w).map_err(anyhow::Error::msg)?;
            let cam = SimCamera::new(scene, w.intrinsics, w.camera, w.depth_scale, noise, 2);
            Box::new(match sim_world(&a, &w)? {
                Some(world) => cam.with_world(world),
                None => cam,
            })
        }
        "realsense" => crate::runtime::builder::open_realsense(None, Pace::Real(1.0))?,
        other => match (
            other.strip_prefix("realsense:"),
            other.strip_prefix("replay:"),
        ) {
            (Some(file), _) => {
                crate::runtime::builder::open_realsense(Some(Path::new(file)), Pace::Max)?
            }
            (None, Some(dir)) => {
                Box::new(crate::camera::replay::ReplayCamera::open(Path::new(dir))?)
            }
            (None, None) => {
                bail!("--camera {other}: say sim, realsense, realsense:FILE.bag or replay:DIR")
            }
        },
    };
    let n = crate::camera::replay::record(cam.as_mut(), &a.out, a.frames, 0.0, 1.0 / 30.0)?;
    println!(
        "recorded {n} frames from {} into {}",
        cam.describe(),
        a.out.display()
    );
    Ok(0)
}

/// The pieces `--scene` asks for, shared with the simulated cameras (none: the workcell's
/// own, which the scene already holds).
fn sim_world(
    a: &RecordArgs,
    w: &crate::config::workcell::Workcell,
) -> anyhow::Result<Option<std::sync::Arc<std::sync::Mutex<crate::sim::world::World>>>> {
    Ok(match &a.scene {
        None => None,
        Some(s) => Some(std::sync::Arc::new(std::sync::Mutex::new(
            crate::runtime::builder::pieces_world(
                crate::runtime::builder::Pieces::from_flag(Some(s)),
                a.seed,
                w,
            )?,
        ))),
    })
}

/// A `.bag`: the simulated workcell through a software device, or the connected camera through
/// librealsense's recorder, both written by librealsense itself.
#[cfg(feature = "realsense")]
fn record_bag(
    a: &RecordArgs,
    w: &crate::config::workcell::Workcell,
    noise: NoiseModel,
) -> anyhow::Result<i32> {
    use crate::camera::realsense::{RealSenseCamera, Source, bag};
    let (n, from) = match a.camera.as_str() {
        "sim" => {
            let n = bag::write_sim(&a.out, w, noise, a.frames, sim_world(a, w)?)?;
            let d = &w.depth_sensor.intrinsics;
            (
                n,
                format!(
                    "the simulated workcell (colour {}×{}, depth {}×{} from its own sensor, {} mm a count)",
                    w.intrinsics.width, w.intrinsics.height, d.width, d.height, w.depth_scale
                ),
            )
        }
        "realsense" => {
            let mut cam = RealSenseCamera::open_source(&Source::Live {
                record_to: Some(a.out.clone()),
            })?;
            let t0 = std::time::Instant::now();
            for _ in 0..a.frames {
                cam.frame(t0.elapsed().as_secs_f64())?;
            }
            (a.frames, cam.describe())
        }
        other => bail!(
            "--camera {other}: a .bag is written from sim or realsense (to convert a recording, give a folder)"
        ),
    };
    println!("recorded {n} frames from {from} into {}", a.out.display());
    Ok(0)
}

#[cfg(not(feature = "realsense"))]
fn record_bag(
    a: &RecordArgs,
    _w: &crate::config::workcell::Workcell,
    _noise: NoiseModel,
) -> anyhow::Result<i32> {
    bail!(
        "{}: writing a .bag needs librealsense; this armlab was built without the realsense feature (run scripts/setup-realsense.sh, then cargo build --features realsense), or give a folder",
        a.out.display()
    )
}

//! Writing librealsense recordings (`.bag`): a *software device* (a camera the program feeds)
//! with a colour sensor and a depth sensor, each with its own image, intrinsics and units and
//! the depth → colour extrinsics between them, wrapped by librealsense's own recorder. What it
//! writes plays back through [`super::RealSenseCamera`] (and Intel's viewer, or any
//! librealsense program) exactly as a recording of a camera would.
//!
//! librealsense's pipeline never delivers a recording's first frameset (measured with 2.56:
//! frame 1 of every file is skipped, the rest come in order), so the first frame is written
//! twice: a recording of N frames plays N.

use super::rs2::{self, SensorId, SoftwareDevice, StreamSpec};
use crate::camera::model::{DepthSensor, Intrinsics};
use crate::camera::sim::SimCamera;
use crate::camera::{Camera, CameraError};
use crate::config::workcell::Workcell;
use crate::sim::noise::NoiseModel;
use crate::sim::render::Scene;
use realsense_sys as sys;
use std::path::{Path, PathBuf};

/// What a recording holds: the two streams and how they sit.
#[derive(Clone, Debug, PartialEq)]
pub struct BagLayout {
    /// The colour stream (RGB8; its distortion is recorded as Brown–Conrady).
    pub colour: Intrinsics,
    /// The depth stream (Z16) and where its sensor sits relative to the colour camera.
    pub depth: DepthSensor,
    /// mm a depth count.
    pub depth_scale: f64,
    /// Frames a second.
    pub fps: u32,
    /// The device's name, as `rs-enumerate-devices` would show it.
    pub name: String,
    /// Its serial number.
    pub serial: String,
}

/// A `.bag` being written.
pub struct BagWriter {
    dev: SoftwareDevice,
    colour: SensorId,
    depth: SensorId,
    layout: BagLayout,
    units_m: f32,
    written: usize,
    path: PathBuf,
}

fn failed(path: &Path, e: impl std::fmt::Display) -> CameraError {
    CameraError::Failed(format!("writing {}: {e}", path.display()))
}

/// librealsense's intrinsics of an image (Brown–Conrady when it has distortion).
fn rs2_intrinsics(k: &Intrinsics) -> sys::rs2_intrinsics {
    sys::rs2_intrinsics {
        width: k.width as i32,
        height: k.height as i32,
        ppx: k.cx as f32,
        ppy: k.cy as f32,
        fx: k.fx as f32,
        fy: k.fy as f32,
        model: if k.has_distortion() {
            sys::rs2_distortion_RS2_DISTORTION_BROWN_CONRADY
        } else {
            sys::rs2_distortion_RS2_DISTORTION_NONE
        },
        // The same order as OpenCV's and armlab's: k1, k2, p1, p2, k3.
        coeffs: k.dist.map(|c| c as f32),
    }
}

/// librealsense's extrinsics (rotation column-major, metres) of a transform in mm.
fn rs2_extrinsics(f: &crate::kin::Frame) -> sys::rs2_extrinsics {
    let mut rotation = [0f32; 9];
    for c in 0..3 {
        for r in 0..3 {
            rotation[c * 3 + r] = f.r[(r, c)] as f32;
        }
    }
    sys::rs2_extrinsics {
        rotation,
        translation: [f.p.x, f.p.y, f.p.z].map(|v| (v / 1000.0) as f32),
    }
}

impl BagWriter {
    /// Starts a recording at `path` (replaced if it exists).
    pub fn create(path: &Path, layout: &BagLayout) -> Result<BagWriter, CameraError> {
        if !(layout.depth_scale.is_finite() && layout.depth_scale > 0.0) || layout.fps == 0 {
            return Err(failed(
                path,
                format!(
                    "depth scale {} mm and {} fps: both must be positive",
                    layout.depth_scale, layout.fps
                ),
            ));
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| failed(path, e))?;
        }
        let units_m = (layout.depth_scale / 1000.0) as f32;
        let e = |e: rs2::Rs2Error| failed(path, e);
        let mut dev = SoftwareDevice::new(&layout.name, &layout.serial).map_err(e)?;
        let depth = dev
            .add_stream(
                "Depth",
                &StreamSpec {
                    kind: sys::rs2_stream_RS2_STREAM_DEPTH,
                    uid: 0,
                    fps: layout.fps as i32,
                    bpp: 2,
                    format: sys::rs2_format_RS2_FORMAT_Z16,
                    intrinsics: rs2_intrinsics(&layout.depth.intrinsics),
                },
                Some(units_m),
            )
            .map_err(e)?;
        let colour = dev
            .add_stream(
                "Color",
                &StreamSpec {
                    kind: sys::rs2_stream_RS2_STREAM_COLOR,
                    uid: 1,
                    fps: layout.fps as i32,
                    bpp: 3,
                    format: sys::rs2_format_RS2_FORMAT_RGB8,
                    intrinsics: rs2_intrinsics(&layout.colour),
                },
                None,
            )
            .map_err(e)?;
        let d2c = layout.depth.depth_to_colour;
        dev.set_extrinsics(depth, colour, rs2_extrinsics(&d2c))
            .and_then(|_| dev.set_extrinsics(colour, depth, rs2_extrinsics(&d2c.inverse())))
            .map_err(e)?;
        dev.record_to(path).map_err(e)?;
        Ok(BagWriter {
            dev,
            colour,
            depth,
            layout: layout.clone(),
            units_m,
            written: 0,
            path: path.to_path_buf(),
        })
    }

    /// Writes one frame: `rgb` at the colour stream's size, `depth` (counts) at the depth
    /// stream's.
    pub fn write(&mut self, rgb: &[u8], depth: &[u16]) -> Result<(), CameraError> {
        let (c, d) = (&self.layout.colour, &self.layout.depth.intrinsics);
        let (cn, dn) = (
            c.width as usize * c.height as usize,
            d.width as usize * d.height as usize,
        );
        if rgb.len() != cn * 3 || depth.len() != dn {
            return Err(failed(
                &self.path,
                format!(
                    "a frame of {} colour bytes and {} depth counts; the recording takes {}×{} RGB ({} bytes) and {}×{} depth",
                    rgb.len(),
                    depth.len(),
                    c.width,
                    c.height,
                    cn * 3,
                    d.width,
                    d.height
                ),
            ));
        }
        let z: Vec<u8> = depth.iter().flat_map(|v| v.to_le_bytes()).collect();
        // The lead-in: the first frame twice (see the module's note).
        let copies = if self.written == 0 { 2 } else { 1 };
        for _ in 0..copies {
            let n = self.written + 1;
            let t_ms = (n - 1) as f64 * 1000.0 / f64::from(self.layout.fps);
            let e = |e: rs2::Rs2Error| failed(&self.path, e);
            self.dev
                .send(self.depth, &z, t_ms, n as i32, self.units_m)
                .and_then(|_| self.dev.send(self.colour, rgb, t_ms, n as i32, 0.0))
                .map_err(e)?;
            self.written += 1;
        }
        Ok(())
    }

    /// Frames a pipeline will play (what was written, without the lead-in).
    pub fn frames(&self) -> usize {
        self.written.saturating_sub(1)
    }

    /// Finishes the file; the frames it will play.
    pub fn finish(self) -> Result<usize, CameraError> {
        let n = self.frames();
        let path = self.path.clone();
        self.dev.finish().map_err(|e| failed(&path, e))?;
        Ok(n)
    }
}

/// The L515-like layout of the simulated workcell's camera: colour as the workcell renders it,
/// depth from its `[camera.depth]` sensor, 30 fps.
pub fn sim_layout(w: &Workcell, seed: u64) -> BagLayout {
    BagLayout {
        colour: w.intrinsics,
        depth: w.depth_sensor,
        depth_scale: w.depth_scale,
        fps: 30,
        name: "armlab simulated L515 (software device)".into(),
        serial: format!("sim-{seed}"),
    }
}

/// Records `frames` frames of the simulated workcell into `path`: colour rendered through the
/// colour camera, depth rendered from the depth sensor's own place and lens (the recording's
/// depth is not aligned: whoever plays it maps it onto colour, as for a real L515's). The pieces are `world`'s when given (both cameras draw them), else the workcell's
/// `[[blocks]]`. The frames it will play.
pub fn write_sim(
    path: &Path,
    w: &Workcell,
    noise: NoiseModel,
    frames: usize,
    world: Option<std::sync::Arc<std::sync::Mutex<crate::sim::world::World>>>,
) -> Result<usize, CameraError> {
    let scene = Scene::from_workcell(w).map_err(|e| CameraError::Failed(e.to_string()))?;
    let layout = sim_layout(w, noise.seed);
    let mut colour = SimCamera::new(
        scene.clone(),
        w.intrinsics,
        w.camera,
        w.depth_scale,
        noise,
        2,
    );
    let depth_noise = NoiseModel {
        seed: noise.seed ^ 0x5eed_de97,
        ..noise
    };
    let mut depth = SimCamera::new(
        scene,
        w.depth_sensor.intrinsics,
        w.depth_sensor.pose(&w.camera),
        w.depth_scale,
        depth_noise,
        1,
    );
    if let Some(world) = world {
        colour = colour.with_world(world.clone());
        depth = depth.with_world(world);
    }
    let mut writer = BagWriter::create(path, &layout)?;
    for i in 0..frames {
        let t = i as f64 / f64::from(layout.fps);
        let c = colour.frame(t)?;
        let d = depth.frame(t)?;
        writer.write(&c.rgb, &d.depth)?;
    }
    writer.finish()
}

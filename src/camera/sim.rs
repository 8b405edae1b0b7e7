//! The simulator's camera: renders the workcell through the configured intrinsics and pose,
//! then applies the noise model.

use super::model::{CameraPose, Intrinsics};
use super::{Camera, CameraError, Frame};
use crate::sim::noise::NoiseModel;
use crate::sim::render::Scene;
use crate::sim::tiles::Renderer;
use crate::sim::world::World;

/// The simulated RealSense.
pub struct SimCamera {
    scene: Scene,
    intrinsics: Intrinsics,
    pose: CameraPose,
    depth_scale: f64,
    noise: NoiseModel,
    renderer: Renderer,
    seq: u64,
    world: Option<(std::sync::Arc<std::sync::Mutex<World>>, u64)>,
}

impl SimCamera {
    /// A camera looking at `scene`; `samples` RGB rays a side per pixel (2 is plenty with noise).
    pub fn new(
        scene: Scene,
        intrinsics: Intrinsics,
        pose: CameraPose,
        depth_scale: f64,
        noise: NoiseModel,
        samples: usize,
    ) -> SimCamera {
        SimCamera {
            renderer: Renderer::new(&intrinsics, &pose, depth_scale, samples),
            scene,
            intrinsics,
            pose,
            depth_scale,
            noise,
            seq: 0,
            world: None,
        }
    }

    /// Draws the pieces of `world` (shared with the station, which moves them) instead of the
    /// scene's own blocks.
    pub fn with_world(mut self, world: std::sync::Arc<std::sync::Mutex<World>>) -> SimCamera {
        self.world = Some((world, u64::MAX));
        self
    }

    /// From the next frame on, the noise model `noise`, as the first frame of a new camera
    /// (the frame count that seeds each frame's noise starts again); the render of a scene
    /// that has not changed is reused, since noise is applied after rendering.
    pub fn restart_noise(&mut self, noise: NoiseModel) {
        self.noise = noise;
        self.seq = 0;
    }

    /// The scene, to move blocks.
    pub fn scene_mut(&mut self) -> &mut Scene {
        &mut self.scene
    }

    /// Tiles the last frame drew (out of [`Renderer::tiles`]): 0 when nothing moved.
    pub fn tiles_drawn(&self) -> usize {
        self.renderer.tiles_drawn()
    }

    /// The true pose (for scoring a calibration).
    pub fn true_pose(&self) -> &CameraPose {
        &self.pose
    }
}

impl Camera for SimCamera {
    fn describe(&self) -> String {
        "sim".into()
    }

    fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    fn streams(&self) -> bool {
        true
    }

    fn frame(&mut self, now: f64) -> Result<Frame, CameraError> {
        self.take(now, true)
    }

    fn preview_frame(&mut self, now: f64) -> Result<Frame, CameraError> {
        self.take(now, false)
    }
}

impl SimCamera {
    /// A rendered frame of the world as it is; with `noisy` the noise model's every effect,
    /// else only its colour (for a thumbnail; the depth stays clean).
    fn take(&mut self, now: f64, noisy: bool) -> Result<Frame, CameraError> {
        if let Some((world, seen)) = &mut self.world {
            let w = world.lock().map_err(|_| {
                CameraError::Failed("the simulated world's lock is poisoned".into())
            })?;
            if w.version() != *seen {
                *seen = w.version();
                self.scene.blocks = w.bodies();
                self.scene.checkerboards = w.checkerboards();
                self.scene.tag_plates = w.tag_plates();
                self.scene.arm = w.arm_solids().to_vec();
            }
        }
        let img = self.renderer.render(&self.scene);
        let (mut rgb, mut depth) = (img.rgb, img.depth);
        if noisy {
            self.noise.apply(
                &mut rgb,
                &mut depth,
                (img.width, img.height),
                self.depth_scale,
                (self.intrinsics.fx + self.intrinsics.fy) / 2.0,
                self.seq,
            );
        } else {
            self.noise.apply_colour(&mut rgb, (img.width, img.height));
        }
        self.seq += 1;
        Ok(Frame {
            width: img.width,
            height: img.height,
            rgb,
            depth,
            depth_scale: self.depth_scale,
            intrinsics: self.intrinsics,
            timestamp: now,
            seq: self.seq,
        })
    }
}

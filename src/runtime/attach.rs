//! What the runtime is given after it is built: the simulator's world and the camera (with the
//! calibrations found in the data folder), and the saved intrinsics.

use super::*;
use crate::vision::error::VisionError;

impl Runtime {
    /// Gives the station the simulator's pieces: the gripper grasps and drops them, collisions
    /// are logged, and `world.*` in Lua reads and changes them.
    pub fn attach_world(&mut self, world: Arc<Mutex<crate::sim::world::World>>) {
        lock(&self.station).set_world(world);
    }

    /// The simulator's pieces, if the station has them.
    pub fn world(&self) -> Option<Arc<Mutex<crate::sim::world::World>>> {
        lock(&self.station).world().cloned()
    }

    /// Gives the station a camera looking at `workcell` (which becomes the station's: the
    /// simulated camera's may carry other noise settings); a saved calibration under the data
    /// directory is loaded.
    pub fn attach_camera(
        &mut self,
        camera: Box<dyn crate::camera::Camera>,
        workcell: crate::config::workcell::Workcell,
    ) -> Result<(), VisionError> {
        let tracker = crate::vision::tag_tracker::TagTracker::new(
            crate::vision::tags::TagDetector::new(
                crate::vision::tags::TagDetector::STATION_DECIMATION,
            )?,
            workcell.tags.clone(),
        );
        let path = perception::VisionState::calibration_path(&self.opts.data_dir);
        let calibration = crate::vision::extrinsics::Extrinsics::load(&path)?;
        let colours_path = perception::VisionState::colours_path(&self.opts.data_dir);
        let fitted = crate::vision::blocks::palette::load(&colours_path, &workcell.vision)?;
        let mut workcell = workcell;
        let mut s = lock(&self.station);
        if let Some(vision) = fitted {
            workcell.vision = vision;
            s.log(
                Level::Info,
                "runtime",
                format!(
                    "colour windows fitted on this station loaded from {}",
                    colours_path.display()
                ),
            );
        }
        if calibration.is_some() {
            s.log(
                Level::Info,
                "runtime",
                format!("camera calibration loaded from {}", path.display()),
            );
        }
        // The real clock streams (the dashboard's picture moves with the arm); the virtual one
        // takes a frame when a script asks, so runs stay deterministic.
        let stream = match self.opts.pace {
            Pace::Real(_) => Some(self.opts.camera_fps),
            Pace::Max => None,
        };
        let worker = vision_worker::VisionWorker::start(camera, tracker, stream)?;
        let workcell = Arc::new(workcell);
        let body = s.model().clone();
        s.attach_vision(
            workcell.clone(),
            perception::VisionState::new(worker, workcell, body, calibration),
        );
        let q = s.arm().state().joints;
        let now = s.now();
        if let Some(v) = s.vision() {
            v.worker().set_state(now, q);
        }
        Ok(())
    }

    /// Uses the intrinsics saved by `calib.intrinsics` (`DATA/intrinsics.json`) instead of the
    /// camera's own, for every frame from now on; returns what was loaded, for people.
    pub fn use_saved_intrinsics(&mut self) -> Result<String, VisionError> {
        let path = perception::VisionState::intrinsics_path(&self.opts.data_dir);
        let fit = crate::vision::intrinsics::IntrinsicsFit::load(&path)?.ok_or_else(|| {
            VisionError::File(format!(
                "no saved intrinsics at {}: run scripts/tasks/calibrate_intrinsics.lua first",
                path.display()
            ))
        })?;
        let mut s = lock(&self.station);
        let Some(v) = s.vision_mut() else {
            return Err(
                crate::camera::CameraError::NoDevice("this station has no camera".into()).into(),
            );
        };
        let own = v.worker().intrinsics();
        if (own.width, own.height) != (fit.intrinsics.width, fit.intrinsics.height) {
            return Err(VisionError::Input(format!(
                "{} is for {}×{} images, the camera gives {}×{}",
                path.display(),
                fit.intrinsics.width,
                fit.intrinsics.height,
                own.width,
                own.height
            )));
        }
        v.use_intrinsics(fit.intrinsics);
        let k = fit.intrinsics;
        let msg = format!(
            "using the saved intrinsics from {}: fx {:.2} fy {:.2} cx {:.2} cy {:.2} px, rms {:.3} px",
            path.display(),
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            fit.rms_px
        );
        s.log(Level::Info, "runtime", msg.clone());
        Ok(msg)
    }
}

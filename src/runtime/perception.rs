//! Perception, the camera side of the station: the camera's thread, the last frame and its
//! tags, the calibration and depth correction in use, the checkerboard views, the blocks last
//! found and the arm's mask; its state is its own (read and changed through its methods).

use crate::vision::error::VisionError;
use std::path::PathBuf;
use std::sync::Arc;

/// The camera side of the station.
pub struct VisionState {
    /// The camera, on its own thread with the tag tracker.
    worker: crate::runtime::vision_worker::VisionWorker,
    /// The board, tags and nominal camera (the station's workcell).
    workcell: Arc<crate::config::workcell::Workcell>,
    /// The last frame taken (shared with the jobs that look at it).
    frame: Option<Arc<crate::camera::Frame>>,
    /// Tags in the last frame.
    tags: Vec<crate::vision::tags::TagDetection>,
    /// The dashboard's thumbnail of the last frame, made once per frame (not per snapshot).
    preview: Option<crate::camera::preview::Preview>,
    /// The current calibration (loaded at start, replaced by `calib.from_tags`).
    calibration: Option<crate::vision::extrinsics::Extrinsics>,
    /// The depth-bias correction fitted on the board (`calib.fit_depth`).
    depth_correction: Option<crate::vision::geometry::DepthCorrection>,
    /// Checkerboard views captured for intrinsic calibration (corners, px).
    views: Vec<Vec<[f64; 2]>>,
    /// The pattern of those views.
    pattern: Option<crate::vision::intrinsics::Pattern>,
    /// Intrinsics to use instead of the camera's own (a saved calibration, when asked for).
    intrinsics_override: Option<crate::camera::model::Intrinsics>,
    /// Blocks found in the last `vision.blocks()` call.
    blocks: Vec<crate::vision::blocks::BlockDetection>,
    /// How many looks found `blocks` so far (the last one's number).
    looks: u64,
    /// Frame times (real s) of the last frames, for the frame rate.
    frame_times: std::collections::VecDeque<std::time::Instant>,
    /// The robot, whose body vision masks out of the frames.
    body: Arc<crate::kin::RobotModel>,
    /// The arm's joints (rad) when the current frame was taken.
    frame_joints: Option<crate::kin::Joints>,
    /// The arm's mask of the current frame as last made, and what it was made for (the frame
    /// and the camera pose): `vision.hidden` asks for it once per point, and it takes ~5 ms.
    arm_mask_cache: Option<MaskCache>,
    /// Frames fused into the current frame.
    fused: usize,
}

/// A made arm mask and the frame and camera pose it belongs to.
#[derive(Clone)]
pub struct MaskCache {
    frame: usize,
    pose: [[f64; 4]; 4],
    mask: Option<Arc<crate::vision::arm_mask::ArmMask>>,
}

impl VisionState {
    /// Perception through `worker`'s camera on `workcell`, masking `body` out of the frames,
    /// with `calibration` in use (a saved one, or none yet).
    pub fn new(
        worker: crate::runtime::vision_worker::VisionWorker,
        workcell: Arc<crate::config::workcell::Workcell>,
        body: Arc<crate::kin::RobotModel>,
        calibration: Option<crate::vision::extrinsics::Extrinsics>,
    ) -> VisionState {
        VisionState {
            worker,
            workcell,
            frame: None,
            tags: Vec::new(),
            preview: None,
            calibration,
            depth_correction: None,
            views: Vec::new(),
            pattern: None,
            intrinsics_override: None,
            blocks: Vec::new(),
            looks: 0,
            frame_times: std::collections::VecDeque::new(),
            body,
            frame_joints: None,
            arm_mask_cache: None,
            fused: 1,
        }
    }

    /// The camera's thread.
    pub fn worker(&self) -> &crate::runtime::vision_worker::VisionWorker {
        &self.worker
    }

    /// The camera's thread, to wait on.
    pub fn worker_mut(&mut self) -> &mut crate::runtime::vision_worker::VisionWorker {
        &mut self.worker
    }

    /// The board, tags and nominal camera (the station's workcell).
    pub fn workcell(&self) -> &Arc<crate::config::workcell::Workcell> {
        &self.workcell
    }

    /// The tags in the last frame.
    pub fn tags(&self) -> &[crate::vision::tags::TagDetection] {
        &self.tags
    }

    /// The last frame taken, if one was.
    pub fn frame(&self) -> Option<&Arc<crate::camera::Frame>> {
        self.frame.as_ref()
    }

    /// The newest frame there is: the camera thread's latest streamed one, or the last one a
    /// script took when that is newer (the streamed one on a tie).
    pub fn newest_frame(&self) -> Option<Arc<crate::camera::Frame>> {
        let streamed = self.worker().live().and_then(|l| l.latest.clone());
        match (streamed, self.frame()) {
            (Some(a), Some(b)) if b.timestamp > a.timestamp => Some(b.clone()),
            (Some(a), _) => Some(a),
            (None, b) => b.cloned(),
        }
    }

    /// The calibration in use, if there is one.
    pub fn calibration(&self) -> Option<&crate::vision::extrinsics::Extrinsics> {
        self.calibration.as_ref()
    }

    /// A new calibration in use; a depth correction fitted against the old pose goes with it.
    pub fn set_calibration(&mut self, cal: crate::vision::extrinsics::Extrinsics) {
        self.calibration = Some(cal);
        self.depth_correction = None;
        self.arm_mask_cache = None;
    }

    /// The camera's pose moved by a joint fit (the volume calibration), the depth correction
    /// rescaled to the range scale fitted with it (`depth_scale` mm per mm, through `k`).
    pub fn refit_camera(
        &mut self,
        camera: crate::camera::model::CameraPose,
        depth_scale: f64,
        k: &crate::camera::model::Intrinsics,
    ) {
        if let Some(cal) = self.calibration.as_mut() {
            cal.pose = camera;
        }
        self.depth_correction = self
            .depth_correction
            .map(|c| c.with_range_scale(depth_scale, k, &camera));
        self.arm_mask_cache = None;
    }

    /// The depth-bias correction fitted on the board, if there is one.
    pub fn depth_correction(&self) -> Option<&crate::vision::geometry::DepthCorrection> {
        self.depth_correction.as_ref()
    }

    /// A depth-bias correction fitted on the board (`calib.fit_depth`) in use.
    pub fn set_depth_correction(&mut self, c: crate::vision::geometry::DepthCorrection) {
        self.depth_correction = Some(c);
    }

    /// The checkerboard views captured for the intrinsic calibration (corners, px).
    pub fn views(&self) -> &[Vec<[f64; 2]>] {
        &self.views
    }

    /// The pattern of those views, once one was searched for.
    pub fn pattern(&self) -> Option<crate::vision::intrinsics::Pattern> {
        self.pattern
    }

    /// The checkerboard searched for from now on; views of another pattern are dropped.
    pub fn look_for(&mut self, pattern: crate::vision::intrinsics::Pattern) {
        if self.pattern.is_some_and(|p| p != pattern) {
            self.views.clear();
        }
        self.pattern = Some(pattern);
    }

    /// One more checkerboard view (its corners, px); how many there are now.
    pub fn add_view(&mut self, corners: Vec<[f64; 2]>) -> usize {
        self.views.push(corners);
        self.views.len()
    }

    /// The checkerboard views dropped.
    pub fn clear_views(&mut self) {
        self.views.clear();
    }

    /// Intrinsics `k` (a saved calibration) used instead of the camera's own from the next
    /// frame on: the current frame, taken through the other lens, is dropped.
    pub fn use_intrinsics(&mut self, k: crate::camera::model::Intrinsics) {
        self.intrinsics_override = Some(k);
        self.frame = None;
        self.arm_mask_cache = None;
    }

    /// The blocks last found (`vision.blocks()`, the dashboard's `b`).
    pub fn blocks(&self) -> &[crate::vision::blocks::BlockDetection] {
        &self.blocks
    }

    /// The number of the last look at the blocks (0 before any): a script tells with it what
    /// it did since (motion.place).
    pub fn looks(&self) -> u64 {
        self.looks
    }

    /// The blocks a detection found, kept for the dashboard.
    pub fn set_blocks(&mut self, blocks: Vec<crate::vision::blocks::BlockDetection>) {
        self.blocks = blocks;
        self.looks += 1;
    }

    /// Takes a new frame (fused from the workcell's `[vision] frames`) and finds the tags in
    /// it, waiting for the camera thread (for calls that cannot yield; the waiting Lua calls
    /// use `worker.request` and [`Self::install`]).
    pub fn grab(&mut self, now: f64) -> Result<(), VisionError> {
        let c = self
            .worker
            .capture_blocking(now, self.workcell.vision.frames)?;
        self.install(c);
        Ok(())
    }

    /// A fresh frame and the blocks in it (needs a calibration).
    pub fn detect_blocks(&mut self, now: f64) -> Result<(), VisionError> {
        self.grab(now)?;
        self.find_blocks()
    }

    /// The blocks in the current frame (needs a calibration), kept for the dashboard.
    pub fn find_blocks(&mut self) -> Result<(), VisionError> {
        let found = self.block_detection()?()?;
        self.set_blocks(found);
        Ok(())
    }

    /// Block detection on the current frame with the current calibration, to run here or on
    /// a job's thread (it owns what it needs); an error if there is no calibration or frame.
    pub fn block_detection(
        &self,
    ) -> Result<
        impl FnOnce() -> Result<Vec<crate::vision::blocks::BlockDetection>, VisionError>
        + Send
        + 'static,
        VisionError,
    > {
        let Some(cal) = self.calibration.as_ref() else {
            return Err(VisionError::NotCalibrated);
        };
        let Some(frame) = self.frame.clone() else {
            return Err(VisionError::unseen("the camera gave no frame"));
        };
        let (pose, correction, cfg) = (
            cal.pose,
            self.depth_correction,
            self.workcell.vision.clone(),
        );
        // The arm's mask is made on the job's thread with the detection (milliseconds of ray
        // casting that need not hold the station).
        let (body, joints) = (self.body.clone(), self.frame_joints);
        Ok(move || {
            let arm = match joints {
                Some(q) => arm_mask_of(&body, &q, &pose, &frame.intrinsics)?,
                None => None,
            };
            crate::vision::blocks::detect(&frame, &pose, correction.as_ref(), &cfg, arm.as_ref())
        })
    }

    /// The pixels of the current frame the arm may hide (from its joints when the frame was
    /// taken and the calibration); `None` without a frame, a calibration or a body to mask.
    /// Made once per frame and calibration (cached).
    pub fn arm_mask(
        &mut self,
    ) -> Result<Option<Arc<crate::vision::arm_mask::ArmMask>>, VisionError> {
        let (Some(cal), Some(frame), Some(q)) = (
            self.calibration.as_ref(),
            self.frame.as_ref(),
            self.frame_joints.as_ref(),
        ) else {
            return Ok(None);
        };
        let key = (
            Arc::as_ptr(frame) as usize,
            cal.pose.world_to_camera().to_rows(),
        );
        if let Some(c) = &self.arm_mask_cache
            && (c.frame, c.pose) == key
        {
            return Ok(c.mask.clone());
        }
        let mask = arm_mask_of(&self.body, q, &cal.pose, &frame.intrinsics)?.map(Arc::new);
        self.arm_mask_cache = Some(MaskCache {
            frame: key.0,
            pose: key.1,
            mask: mask.clone(),
        });
        Ok(mask)
    }

    /// The intrinsics in use: a saved calibration if one was asked for, else the camera's own.
    pub fn intrinsics(&self) -> crate::camera::model::Intrinsics {
        self.intrinsics_override
            .unwrap_or_else(|| self.worker.intrinsics())
    }

    /// Where a saved intrinsic calibration lives.
    pub fn intrinsics_path(data_dir: &std::path::Path) -> PathBuf {
        data_dir.join("intrinsics.json")
    }

    /// Asks the camera thread for a frame at station time `now` (s), its tags searched by
    /// `search`, fused from `frames` frames of a still scene; [`Self::install`] it when it comes.
    pub fn request(
        &mut self,
        now: f64,
        search: crate::runtime::vision_worker::TagSearch,
        frames: usize,
    ) -> Result<(), crate::camera::CameraError> {
        self.worker.request(now, search, frames)
    }

    /// How many frames of a still scene the current frame was fused from (1: not fused).
    pub fn fused_frames(&self) -> usize {
        self.fused
    }

    /// Makes a capture from the camera thread the current frame.
    pub fn install(&mut self, mut c: crate::runtime::vision_worker::Captured) {
        if let Some(k) = self.intrinsics_override {
            c.frame.intrinsics = k;
        }
        self.tags = c.tags;
        self.preview = Some(c.preview);
        self.frame_joints = c.joints;
        self.frame = Some(Arc::new(c.frame));
        self.fused = c.fused;
        self.arm_mask_cache = None;
        self.frame_times.push_back(std::time::Instant::now());
        while self.frame_times.len() > 30 {
            self.frame_times.pop_front();
        }
    }

    /// Frames per second the camera takes: the streaming thread's measured rate, or on
    /// request the rate of the frames scripts took.
    pub fn fps(&self) -> f64 {
        match self.worker.live() {
            Some(l) => l.fps(),
            None => crate::runtime::vision_worker::rate(&self.frame_times),
        }
    }

    /// The dashboard's thumbnail: the newest streamed frame's, else the last one taken.
    pub fn current_preview(&self) -> Option<crate::camera::preview::Preview> {
        match self.worker.live() {
            Some(l) if l.preview.is_some() => l.preview.clone(),
            _ => self.preview.clone(),
        }
    }

    /// Tag ids for the dashboard: the stream's newest search, else the last frame's.
    pub fn live_tags(&self) -> Vec<u32> {
        match self.worker.live() {
            Some(l) if l.frames > 0 => l.tags.iter().map(|t| t.id).collect(),
            _ => self.tags.iter().map(|t| t.id).collect(),
        }
    }

    /// Colour windows fitted on the station (`calib.colours()`) used from now on.
    pub fn use_colours(&mut self, vision: crate::config::workcell::BlockVision) {
        let mut w = (*self.workcell).clone();
        w.vision = vision;
        self.workcell = Arc::new(w);
    }

    /// Where the colour windows fitted on the station are kept.
    pub fn colours_path(data_dir: &std::path::Path) -> PathBuf {
        data_dir.join("colours.json")
    }

    /// Where `calibration.json` lives.
    pub fn calibration_path(data_dir: &std::path::Path) -> PathBuf {
        data_dir.join("calibration.json")
    }
}

/// The mask of `body` at joints `q` seen through `k` at `pose`, the jaws at their widest (the
/// mask must hold them however open they are), with the vision margin.
fn arm_mask_of(
    body: &crate::kin::RobotModel,
    q: &crate::kin::Joints,
    pose: &crate::camera::model::CameraPose,
    k: &crate::camera::model::Intrinsics,
) -> Result<Option<crate::vision::arm_mask::ArmMask>, VisionError> {
    let half = body.gripper().map_or(0.0, |g| g.stroke_mm / 2.0);
    crate::vision::arm_mask::ArmMask::new(
        body,
        q.as_slice(),
        half,
        pose,
        k,
        crate::vision::arm_mask::ARM_MARGIN_MM,
    )
}

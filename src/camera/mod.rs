//! Cameras: the pinhole model, frames, and the backends behind one trait (the simulator, a
//! replayed folder, and the RealSense, live or recorded).

pub mod depth_align;
pub mod fuse;
pub mod image_file;
pub mod image_size;
pub mod model;
pub mod preview;
#[cfg(feature = "realsense")]
pub mod realsense;
pub mod replay;
pub mod sim;

use model::Intrinsics;

/// One frame: RGB and depth aligned to it.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// RGB, row-major, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// Depth in counts of `depth_scale` (0: no depth at that pixel).
    pub depth: Vec<u16>,
    /// mm per depth count.
    pub depth_scale: f64,
    /// The colour camera's intrinsics (depth is aligned to it).
    pub intrinsics: Intrinsics,
    /// When it was taken (station time, s).
    pub timestamp: f64,
    /// Frame number.
    pub seq: u64,
}

impl Frame {
    /// Grey levels (ITU-R 601 luma), row-major.
    pub fn grey(&self) -> Vec<u8> {
        model::grey_of(&self.rgb)
    }

    /// Depth at (u, v) in mm; 0 where the camera has none.
    pub fn depth_mm(&self, u: usize, v: usize) -> f64 {
        self.depth[v * self.width + u] as f64 * self.depth_scale
    }
}

/// Why a camera gave no frame.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// No device (RealSense unplugged, replay folder empty).
    #[error("no camera: {0}")]
    NoDevice(String),
    /// The device or file failed.
    #[error("camera failure: {0}")]
    Failed(String),
    /// The station's camera thread has ended (shutting down, or it failed).
    #[error("the camera thread has stopped")]
    Stopped,
    /// No frame came within this many seconds.
    #[error("the camera gave no frame in {0} s")]
    Timeout(u64),
    /// Frames that cannot be fused into one (none, of different sizes, or the arm moved
    /// between them).
    #[error("cannot fuse the frames: {0}")]
    Unfusable(String),
}

/// A camera: the simulator's renderer, a replayed recording, or a RealSense.
pub trait Camera: Send {
    /// For people: "sim", "realsense 1234", "replay DIR".
    fn describe(&self) -> String;
    /// The colour intrinsics.
    fn intrinsics(&self) -> Intrinsics;
    /// The next frame at station time `now` (s).
    fn frame(&mut self, now: f64) -> Result<Frame, CameraError>;
    /// Whether it makes frames by itself at a rate, as a live camera does (a replay folder
    /// does not: each frame taken is the next file).
    fn streams(&self) -> bool {
        false
    }
    /// The next frame of a live stream that only the dashboard's thumbnail will see: the same
    /// as [`Camera::frame`] for a real camera; the simulator leaves out the per-pixel noise
    /// there (which a thumbnail averages away, and which is half of a simulated frame's cost),
    /// keeping the picture's colour (exposure, white balance, gradient).
    fn preview_frame(&mut self, now: f64) -> Result<Frame, CameraError> {
        self.frame(now)
    }
}

//! Why vision could not do what was asked, by kind, so that a caller can tell a scene that does
//! not show enough (too few tags, no depth at a pixel) from a library failing or a file that
//! would not load, and say so in its own terms (the Lua API turns each into an `err.kind`).

/// A vision failure: its kind and the words a person reads.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// An OpenCV call failed: a library failure, not the scene's fault.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// The input is not what the call takes (buffers that do not match their size, an image
    /// too small, a matrix that is not a rigid motion).
    #[error("{0}")]
    Input(String),
    /// The scene does not show enough to find or fit what was asked (too few tags or views, a
    /// board hidden, no pose).
    #[error("{0}")]
    Unseen(String),
    /// A fit was made but fails its own checks (the camera solved below the board, a
    /// reprojection error over what a good calibration reaches).
    #[error("{0}")]
    Fit(String),
    /// The AprilTag library failed (building the detector, an image buffer).
    #[error("AprilTag: {0}")]
    AprilTag(String),
    /// The call needs a camera calibration and there is none.
    #[error("the camera is not calibrated: run calib.from_tags() first")]
    NotCalibrated,
    /// A pixel or point outside what the camera sees or has depth for.
    #[error("{0}")]
    OutOfView(String),
    /// A station file (calibration.json, intrinsics.json) could not be read, parsed or written.
    #[error("{0}")]
    File(String),
    /// The camera gave no frame.
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
}

impl VisionError {
    /// An [`Unseen`](VisionError::Unseen) error.
    pub fn unseen(msg: impl Into<String>) -> VisionError {
        VisionError::Unseen(msg.into())
    }
}

/// The message, for the callers that still carry errors as text.
impl From<VisionError> for String {
    fn from(e: VisionError) -> String {
        e.to_string()
    }
}

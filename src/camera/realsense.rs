//! The Intel RealSense backend (an L515 in the lab), behind the `realsense` cargo feature:
//! colour 1280×720 BGR at 30 fps and depth aligned to colour, with the factory intrinsics of
//! the colour stream. With no device it says so at once (devices are queried before a pipeline
//! is started, which would otherwise wait 15 s).

use super::model::Intrinsics;
use super::{Camera, CameraError, Frame};
use realsense_rust::config::Config;
use realsense_rust::context::Context;
use realsense_rust::frame::{ColorFrame, DepthFrame, FrameEx, PixelKind};
use realsense_rust::kind::{Rs2CameraInfo, Rs2Format, Rs2StreamKind};
use realsense_rust::pipeline::{ActivePipeline, InactivePipeline};
use realsense_rust::processing_blocks::align::Align;
use std::collections::HashSet;
use std::time::Duration;

/// A connected RealSense.
pub struct RealSenseCamera {
    pipeline: ActivePipeline,
    align: Align,
    intrinsics: Intrinsics,
    depth_scale: f64,
    serial: String,
    seq: u64,
}

// SAFETY: the align block and its frame queue are owned by this value alone and used only through
// `&mut self`, never from two threads at once; librealsense's processing blocks and frame queues
// are not tied to the thread that made them (its C API is documented as thread-safe), so moving
// the camera to the runtime's thread is sound.
unsafe impl Send for RealSenseCamera {}

fn failed(what: &str, e: impl std::fmt::Debug) -> CameraError {
    CameraError::Failed(format!("RealSense {what}: {e:?}"))
}

impl RealSenseCamera {
    /// Opens the first RealSense, or `CameraError::NoDevice` when none is connected.
    pub fn open() -> Result<RealSenseCamera, CameraError> {
        let context = Context::new().map_err(|e| failed("context", e))?;
        let devices = context.query_devices(HashSet::new());
        let Some(dev) = devices.first() else {
            return Err(CameraError::NoDevice(
                "no RealSense is connected (librealsense sees no device; use a USB 3 port, or --camera sim)".into(),
            ));
        };
        let serial = dev
            .info(Rs2CameraInfo::SerialNumber)
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let pipeline = InactivePipeline::try_from(&context).map_err(|e| failed("pipeline", e))?;
        let mut config = Config::new();
        config
            .enable_stream(Rs2StreamKind::Color, None, 1280, 720, Rs2Format::Bgr8, 30)
            .map_err(|e| failed("colour stream", e))?
            .enable_stream(Rs2StreamKind::Depth, None, 0, 0, Rs2Format::Z16, 30)
            .map_err(|e| failed("depth stream", e))?;
        let mut pipeline = pipeline
            .start(Some(config))
            .map_err(|e| failed("start", e))?;
        let align = Align::new(Rs2StreamKind::Color, 10).map_err(|e| failed("align", e))?;
        let frames = pipeline
            .wait(Some(Duration::from_secs(3)))
            .map_err(|e| failed("first frames", e))?;
        let colour: Vec<ColorFrame> = frames.frames_of_type();
        let depth: Vec<DepthFrame> = frames.frames_of_type();
        let c = colour
            .first()
            .ok_or_else(|| CameraError::Failed("no colour frame from the RealSense".into()))?;
        let i = c
            .stream_profile()
            .intrinsics()
            .map_err(|e| failed("intrinsics", e))?;
        // The factory distortion, when it is the model OpenCV and we use (Brown–Conrady);
        // other models are reported as none (the L515's colour stream reports Brown–Conrady).
        let d = i.distortion();
        let dist = match d.model {
            realsense_rust::kind::Rs2DistortionModel::BrownConrady => d.coeffs.map(|c| c as f64),
            _ => [0.0; 5],
        };
        let intrinsics = Intrinsics {
            width: i.width() as u32,
            height: i.height() as u32,
            fx: i.fx() as f64,
            fy: i.fy() as f64,
            cx: i.ppx() as f64,
            cy: i.ppy() as f64,
            dist,
        };
        let units = depth
            .first()
            .map(|d| d.depth_units())
            .transpose()
            .map_err(|e| failed("depth units", e))?
            .unwrap_or(0.00025);
        Ok(RealSenseCamera {
            pipeline,
            align,
            intrinsics,
            depth_scale: units as f64 * 1000.0,
            serial,
            seq: 0,
        })
    }
}

impl Camera for RealSenseCamera {
    fn describe(&self) -> String {
        format!("realsense {}", self.serial)
    }

    fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    fn streams(&self) -> bool {
        true
    }

    fn frame(&mut self, now: f64) -> Result<Frame, CameraError> {
        let frames = self
            .pipeline
            .wait(Some(Duration::from_millis(1000)))
            .map_err(|e| failed("frames", e))?;
        self.align.queue(frames).map_err(|e| failed("align", e))?;
        let aligned = self
            .align
            .wait(Duration::from_millis(200))
            .map_err(|e| failed("align", e))?;
        let colour: Vec<ColorFrame> = aligned.frames_of_type();
        let depth: Vec<DepthFrame> = aligned.frames_of_type();
        let (Some(c), Some(d)) = (colour.first(), depth.first()) else {
            return Err(CameraError::Failed(
                "the RealSense sent no aligned colour and depth pair".into(),
            ));
        };
        let mut rgb = Vec::with_capacity(c.width() * c.height() * 3);
        for p in c.iter() {
            match p {
                PixelKind::Bgr8 { b, g, r } => rgb.extend_from_slice(&[*r, *g, *b]),
                PixelKind::Rgb8 { r, g, b } => rgb.extend_from_slice(&[*r, *g, *b]),
                _ => rgb.extend_from_slice(&[0, 0, 0]),
            }
        }
        let depth: Vec<u16> = d
            .iter()
            .map(|p| {
                if let PixelKind::Z16 { depth } = p {
                    *depth
                } else {
                    0
                }
            })
            .collect();
        self.seq += 1;
        Ok(Frame {
            width: c.width(),
            height: c.height(),
            rgb,
            depth,
            depth_scale: self.depth_scale,
            intrinsics: self.intrinsics,
            timestamp: now,
            seq: self.seq,
        })
    }
}

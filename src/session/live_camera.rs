//! The live view's camera feed, on a thread of its own so that the runtime loop never pays
//! for an encoder: the newest frame handed over (a frame that comes while the thread is busy
//! is dropped, not queued) becomes
//! - `/camera/color` (`foxglove.CompressedImage`, JPEG),
//! - `/camera/depth` (`foxglove.RawImage`, `16UC1` in mm, every second pixel each way),
//! - `/camera/points` (`foxglove.PointCloud`): every [`CLOUD_STEP`]th pixel with depth, in
//!   the `world` frame by the camera's calibrated pose and the depth correction that vision
//!   uses (in the `camera` frame, as read, before a calibration), x y z in metres and the
//!   pixel's colour,
//! - `/camera/info` (`foxglove.CameraCalibration`): the intrinsics, so the 3-D panel draws the
//!   camera's frustum and can lay the image on the scene.
//!
//! Each output is made only while a client subscribes to it.

use crate::camera::Frame;
use crate::camera::model::{CameraPose, Intrinsics, deproject};
use crate::vision::geometry::DepthCorrection;
use foxglove::messages::{
    CameraCalibration, CompressedImage, PackedElementField, PointCloud, RawImage, Timestamp,
    packed_element_field::NumericType,
};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

/// JPEG quality (0–100) of the colour frames.
const JPEG_QUALITY: u8 = 80;
/// Pixels between the points of the cloud, each way.
pub const CLOUD_STEP: usize = 8;
/// Pixels between the depth image's pixels, each way.
const DEPTH_STEP: usize = 2;

/// A frame to publish: the frame, its stamp, and where the camera is.
struct Job {
    frame: Arc<Frame>,
    stamp: Timestamp,
    placed: Option<Placed>,
}

/// Where the calibration puts the camera, and the depth correction fitted on the board: what
/// vision deprojects with, so that the cloud lies where vision sees.
#[derive(Clone, Copy, Debug)]
pub struct Placed {
    /// The camera's calibrated pose.
    pub pose: CameraPose,
    /// The depth correction (`calib.fit_depth`), when fitted.
    pub correction: Option<DepthCorrection>,
}

/// The camera channels (besides `/camera/color`, which the session's channels own).
struct Outputs {
    color: Arc<foxglove::Channel<CompressedImage>>,
    depth: foxglove::Channel<RawImage>,
    points: foxglove::Channel<PointCloud>,
    info: foxglove::Channel<CameraCalibration>,
}

/// The feed: hand it frames with [`CameraFeed::offer`].
pub struct CameraFeed {
    out: Arc<Outputs>,
    tx: Option<SyncSender<Job>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// Frames offered while the thread was busy.
    dropped: u64,
}

impl CameraFeed {
    /// Starts the feed's thread, publishing on `color` and new channels of `ctx`.
    pub fn start(
        ctx: &Arc<foxglove::Context>,
        color: Arc<foxglove::Channel<CompressedImage>>,
    ) -> std::io::Result<CameraFeed> {
        let out = Arc::new(Outputs {
            color,
            depth: ctx.channel_builder("/camera/depth").build(),
            points: ctx.channel_builder("/camera/points").build(),
            info: ctx.channel_builder("/camera/info").build(),
        });
        let (tx, rx) = std::sync::mpsc::sync_channel(1);
        let to = out.clone();
        let thread = std::thread::Builder::new()
            .name("armlab-live-camera".into())
            .spawn(move || feed_loop(&to, &rx))?;
        Ok(CameraFeed {
            out,
            tx: Some(tx),
            thread: Some(thread),
            dropped: 0,
        })
    }

    /// Hands `frame` over unless the thread is still busy with the last one.
    pub fn offer(&mut self, frame: Arc<Frame>, stamp: Timestamp, placed: Option<Placed>) {
        let Some(tx) = &self.tx else {
            return;
        };
        let job = Job {
            frame,
            stamp,
            placed,
        };
        if let Err(TrySendError::Full(_)) = tx.try_send(job) {
            self.dropped += 1;
        }
    }

    /// A client subscribes to one of the camera's channels (frames are worth making).
    pub fn wanted(&self) -> bool {
        let o = &self.out;
        o.color.has_sinks() || o.depth.has_sinks() || o.points.has_sinks() || o.info.has_sinks()
    }

    /// Frames dropped because the thread was busy.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }
}

impl Drop for CameraFeed {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn feed_loop(out: &Outputs, rx: &Receiver<Job>) {
    while let Ok(job) = rx.recv() {
        let f = &job.frame;
        if out.color.has_sinks()
            && let Some(jpeg) = jpeg(f)
        {
            out.color.log_with_time(
                &CompressedImage {
                    timestamp: Some(job.stamp),
                    frame_id: "camera".into(),
                    data: jpeg.into(),
                    format: "jpeg".into(),
                },
                job.stamp,
            );
        }
        if out.depth.has_sinks() {
            out.depth
                .log_with_time(&depth_image(f, job.stamp), job.stamp);
        }
        if out.points.has_sinks() {
            let cloud = point_cloud(f, job.placed.as_ref(), job.stamp);
            out.points.log_with_time(&cloud, job.stamp);
        }
        if out.info.has_sinks() {
            out.info
                .log_with_time(&calibration(&f.intrinsics, job.stamp), job.stamp);
        }
    }
}

/// The colour frame as JPEG (`None` for a frame whose size the encoder refuses).
fn jpeg(f: &Frame) -> Option<Vec<u8>> {
    let (w, h) = (u16::try_from(f.width).ok()?, u16::try_from(f.height).ok()?);
    if f.rgb.len() != f.width * f.height * 3 {
        return None;
    }
    let mut out = Vec::with_capacity(f.width * f.height / 4);
    let enc = jpeg_encoder::Encoder::new(&mut out, JPEG_QUALITY);
    enc.encode(&f.rgb, w, h, jpeg_encoder::ColorType::Rgb)
        .ok()?;
    Some(out)
}

/// Depth in mm (`16UC1`), every [`DEPTH_STEP`]th pixel each way.
fn depth_image(f: &Frame, stamp: Timestamp) -> RawImage {
    let (w, h) = (f.width / DEPTH_STEP, f.height / DEPTH_STEP);
    let mut data = Vec::with_capacity(w * h * 2);
    for v in 0..h {
        for u in 0..w {
            let i = v * DEPTH_STEP * f.width + u * DEPTH_STEP;
            let mm = f
                .depth
                .get(i)
                .map_or(0.0, |d| f64::from(*d) * f.depth_scale);
            data.extend_from_slice(&(mm.round().clamp(0.0, 65535.0) as u16).to_le_bytes());
        }
    }
    RawImage {
        timestamp: Some(stamp),
        frame_id: "camera".into(),
        width: w as u32,
        height: h as u32,
        encoding: "16UC1".into(),
        step: (w * 2) as u32,
        data: data.into(),
    }
}

/// Bytes a point takes: x, y, z (f32, metres) and r, g, b, a (u8).
const POINT_STRIDE: usize = 16;

/// The cloud of every [`CLOUD_STEP`]th pixel with depth, in `world` when the camera is placed
/// (its depth corrected as vision corrects it), else in `camera` as the sensor reads.
pub fn point_cloud(f: &Frame, placed: Option<&Placed>, stamp: Timestamp) -> PointCloud {
    let k = &f.intrinsics;
    let mut data = Vec::new();
    for v in (CLOUD_STEP / 2..f.height).step_by(CLOUD_STEP) {
        for u in (CLOUD_STEP / 2..f.width).step_by(CLOUD_STEP) {
            let i = v * f.width + u;
            let z = f
                .depth
                .get(i)
                .map_or(0.0, |d| f64::from(*d) * f.depth_scale);
            if z <= 0.0 {
                continue;
            }
            let (u_px, v_px) = (u as f64, v as f64);
            let p = match placed {
                Some(at) => {
                    let z = at.correction.map_or(z, |c| c.correct(u_px, v_px, z));
                    deproject(k, &at.pose, u_px, v_px, z)
                }
                None => k.ray(u_px, v_px) * z,
            };
            for c in [p.x, p.y, p.z] {
                data.extend_from_slice(&((c / 1000.0) as f32).to_le_bytes());
            }
            let rgb = f.rgb.get(3 * i..3 * i + 3).unwrap_or(&[0, 0, 0]);
            data.extend_from_slice(&[rgb[0], rgb[1], rgb[2], 255]);
        }
    }
    let field = |name: &str, offset: u32, t: NumericType| PackedElementField {
        name: name.into(),
        offset,
        r#type: t as i32,
    };
    PointCloud {
        timestamp: Some(stamp),
        frame_id: if placed.is_some() { "world" } else { "camera" }.into(),
        pose: None,
        point_stride: POINT_STRIDE as u32,
        fields: vec![
            field("x", 0, NumericType::Float32),
            field("y", 4, NumericType::Float32),
            field("z", 8, NumericType::Float32),
            field("red", 12, NumericType::Uint8),
            field("green", 13, NumericType::Uint8),
            field("blue", 14, NumericType::Uint8),
            field("alpha", 15, NumericType::Uint8),
        ],
        data: data.into(),
    }
}

/// The intrinsics as Foxglove's camera calibration (OpenCV's plumb-bob distortion).
fn calibration(k: &Intrinsics, stamp: Timestamp) -> CameraCalibration {
    CameraCalibration {
        timestamp: Some(stamp),
        frame_id: "camera".into(),
        width: k.width,
        height: k.height,
        distortion_model: "plumb_bob".into(),
        d: k.dist.to_vec(),
        k: vec![k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: vec![
            k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// A flat board 600 mm below a camera looking straight down: every point of the cloud lies
    /// on z = 0 of the world, within the depth's rounding.
    #[test]
    fn the_cloud_lies_where_the_pose_says() {
        let k = Intrinsics {
            width: 64,
            height: 48,
            fx: 50.0,
            fy: 50.0,
            cx: 32.0,
            cy: 24.0,
            dist: [0.0; 5],
        };
        let pose = CameraPose::look_at(
            Vector3::new(200.0, 0.0, 600.0),
            Vector3::new(200.0, 0.0, 0.0),
        )
        .unwrap();
        let f = Frame {
            width: 64,
            height: 48,
            rgb: vec![200; 64 * 48 * 3],
            depth: vec![600; 64 * 48],
            depth_scale: 1.0,
            intrinsics: k,
            timestamp: 0.0,
            seq: 1,
        };
        let placed = Placed {
            pose,
            correction: None,
        };
        let c = point_cloud(&f, Some(&placed), Timestamp::new(1, 0));
        assert_eq!(c.frame_id, "world");
        let n = c.data.len() / POINT_STRIDE;
        assert_eq!(n, (64 / CLOUD_STEP) * (48 / CLOUD_STEP));
        for p in c.data.chunks(POINT_STRIDE) {
            let z = f32::from_le_bytes([p[8], p[9], p[10], p[11]]);
            assert!(z.abs() < 1e-6, "{z}");
        }
        let d = depth_image(&f, Timestamp::new(1, 0));
        assert_eq!((d.width, d.height, d.data.len()), (32, 24, 32 * 24 * 2));
        assert_eq!(u16::from_le_bytes([d.data[0], d.data[1]]), 600);
        let j = jpeg(&f).unwrap();
        assert_eq!(&j[..2], &[0xFF, 0xD8]);
    }
}

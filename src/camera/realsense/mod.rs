//! The Intel RealSense backend (an L515 in the lab), behind the `realsense` cargo feature:
//! colour, and depth aligned to colour ([`crate::camera::depth_align`]: through the colour lens's distortion, which
//! librealsense's own align block leaves out), with the streams' own intrinsics, distortion and
//! extrinsics and the depth sensor's units. The same code plays a librealsense recording
//! (`.bag`, from Intel's viewer or [`bag::write_sim`]): only the device the pipeline starts on
//! differs. With no device it says so at once (devices are queried before a pipeline is
//! started, which would otherwise wait 15 s).

pub mod bag;
mod rs2;

pub use rs2::Rs2Error;

use super::depth_align::DepthToColour;
use super::model::Intrinsics;
use super::{Camera, CameraError, Frame};
use realsense_rust::frame::{ColorFrame, DepthFrame};
use realsense_rust::kind::{
    Rs2CameraInfo, Rs2DistortionModel, Rs2Format, Rs2Option, Rs2StreamKind,
};
use realsense_rust::pipeline::PipelineProfile;
use realsense_sys as sys;
use std::path::{Path, PathBuf};

/// Where the frames come from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// The first connected camera; with a path, librealsense's recorder also writes what it
    /// streams there.
    Live {
        /// A `.bag` to record into.
        record_to: Option<PathBuf>,
    },
    /// A librealsense recording.
    File {
        /// The `.bag`.
        path: PathBuf,
        /// How it plays.
        pace: FilePace,
    },
}

/// How a recording plays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FilePace {
    /// Frame by frame: each frame taken is the next one recorded, none dropped, however fast
    /// or slowly they are asked for (the virtual clock, `--speed max`): deterministic.
    AsAsked,
    /// At the recorded rate times this (1 = real time), as a live camera streams: frames the
    /// reader is too slow for are dropped.
    RealTime(f64),
}

/// The colour formats a frame is converted from.
const COLOUR_FORMATS: [Rs2Format; 4] = [
    Rs2Format::Rgb8,
    Rs2Format::Bgr8,
    Rs2Format::Rgba8,
    Rs2Format::Bgra8,
];

/// A RealSense, connected or recorded.
pub struct RealSenseCamera {
    // Fields drop in order: the pipeline (stopping it) before the playback handle. A playback
    // device finishes stopping on a thread of its own; holding a reference until the pipeline
    // is gone makes the last reference ours, so the device is destroyed (its threads joined)
    // here.
    pipeline: rs2::Pipeline,
    playback: Option<rs2::Playback>,
    intrinsics: Intrinsics,
    /// The depth stream's lens.
    depth_intrinsics: Intrinsics,
    /// Depth mapped onto colour.
    align: DepthToColour,
    colour_format: Rs2Format,
    depth_scale: f64,
    depth_to_colour: crate::kin::Frame,
    name: String,
    file: Option<PathBuf>,
    streams: bool,
    /// The last frame, repeated once a recording has ended.
    last: Option<Frame>,
    ended: bool,
    seq: u64,
}

// SAFETY: every librealsense handle here (pipeline, context, playback device) is owned by this value alone and used only through `&mut self`, never from
// two threads at once; librealsense's C API is documented as thread-safe and its objects are not
// tied to the thread that made them, so moving the camera to the runtime's thread is sound.
unsafe impl Send for RealSenseCamera {}

fn failed(what: &str, e: impl std::fmt::Display) -> CameraError {
    CameraError::Failed(format!("RealSense {what}: {e}"))
}

impl RealSenseCamera {
    /// Opens the first connected RealSense, or `CameraError::NoDevice` when none is.
    pub fn open() -> Result<RealSenseCamera, CameraError> {
        RealSenseCamera::open_source(&Source::Live { record_to: None })
    }

    /// Opens a recording (`.bag`) at `pace`.
    pub fn open_file(path: &Path, pace: FilePace) -> Result<RealSenseCamera, CameraError> {
        RealSenseCamera::open_source(&Source::File {
            path: path.to_path_buf(),
            pace,
        })
    }

    /// Opens `source`: one pipeline start, stream request, lens and extrinsics reading and
    /// depth mapping for a live camera and a recording alike.
    pub fn open_source(source: &Source) -> Result<RealSenseCamera, CameraError> {
        let context = rs2::Context::new().map_err(|e| failed("context", e))?;
        let file = match source {
            Source::Live { .. } => {
                if context.device_count().map_err(|e| failed("devices", e))? == 0 {
                    return Err(CameraError::NoDevice(
                        "no RealSense is connected (librealsense sees no device; use a USB 3 port, or --camera sim)".into(),
                    ));
                }
                None
            }
            Source::File { path, .. } => Some(check_file(path)?),
        };
        let mut pipeline = rs2::Pipeline::new(context).map_err(|e| failed("pipeline", e))?;
        let config = stream_request(source).map_err(|e| failed("streams", e))?;
        // A recording: its device is opened by resolving, so it can be told how to play before
        // the first frame is read (the pipeline starts on that same device).
        let mut playback = None;
        if let (Source::File { pace, .. }, Some(path)) = (source, &file) {
            let resolved = pipeline
                .resolve(&config)
                .map_err(|e| explain_recording(path, &e))?;
            let p = resolved
                .playback()
                .map_err(|e| failed("playback", e))?
                .ok_or_else(|| {
                    failed(
                        "playback",
                        format!("{} did not open as a recording", path.display()),
                    )
                })?;
            match pace {
                FilePace::AsAsked => p.set_real_time(false),
                FilePace::RealTime(speed) => p
                    .set_real_time(true)
                    .and_then(|_| p.set_speed(*speed as f32)),
            }
            .map_err(|e| failed("playback", e))?;
            playback = Some(p);
        }
        let profile = pipeline
            .start(&config)
            .and_then(|p| p.into_profile())
            .map_err(|e| match &file {
                Some(path) => explain_recording(path, &e),
                None => failed("start", e),
            })?;
        let (intrinsics, colour_format) = colour_of(&profile)?;
        let depth_intrinsics = depth_lens_of(&profile)?;
        let depth_to_colour = depth_to_colour_of(&profile)?;
        let depth_scale = depth_units_of(&profile).unwrap_or(FALLBACK_DEPTH_UNITS_M) * 1000.0;
        let info = |i| {
            profile
                .device()
                .info(i)
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        let name = match &file {
            Some(path) => format!(
                "realsense {} ({} {})",
                path.display(),
                info(Rs2CameraInfo::Name),
                info(Rs2CameraInfo::SerialNumber)
            ),
            None => format!("realsense {}", info(Rs2CameraInfo::SerialNumber)),
        };
        Ok(RealSenseCamera {
            align: DepthToColour::new(&depth_intrinsics, &intrinsics, depth_to_colour),
            depth_intrinsics,
            playback,
            pipeline,
            intrinsics,
            colour_format,
            depth_scale,
            depth_to_colour,
            name,
            streams: !matches!(
                source,
                Source::File {
                    pace: FilePace::AsAsked,
                    ..
                }
            ),
            file,
            last: None,
            ended: false,
            seq: 0,
        })
    }

    /// The depth sensor's units (mm a count) as the device or recording reports them.
    pub fn depth_scale(&self) -> f64 {
        self.depth_scale
    }

    /// Where the depth sensor sits: depth → colour (`p_colour = R·p_depth + t`, mm), as the
    /// device or recording reports it (what depth is mapped onto colour with).
    pub fn depth_to_colour(&self) -> crate::kin::Frame {
        self.depth_to_colour
    }

    /// Whether a recording has played its last frame (and now repeats it).
    pub fn ended(&self) -> bool {
        self.ended
    }

    /// The next frameset from the pipeline; `None` when a recording has ended.
    fn next_frames(
        &mut self,
    ) -> Result<Option<realsense_rust::frame::CompositeFrame>, CameraError> {
        let Some(playback) = &self.playback else {
            return match self.pipeline.wait(1000).map_err(|e| failed("frames", e))? {
                Some(f) => Ok(Some(f)),
                None => Err(failed(
                    "frames",
                    "none came within 1 s (is the camera still connected?)",
                )),
            };
        };
        // A recording: a frame already waiting, else wait while it plays. Its end is when the
        // playback has stopped and nothing more arrives (librealsense has no end-of-file frame).
        loop {
            if let Some(f) = self.pipeline.poll().map_err(|e| failed("frames", e))? {
                return Ok(Some(f));
            }
            let status = playback.status().map_err(|e| failed("playback", e))?;
            let wait = if status == rs2::PlaybackStatus::Stopped {
                100
            } else {
                1000
            };
            if let Some(f) = self.pipeline.wait(wait).map_err(|e| failed("frames", e))? {
                return Ok(Some(f));
            }
            if status == rs2::PlaybackStatus::Stopped
                || playback.status().map_err(|e| failed("playback", e))?
                    == rs2::PlaybackStatus::Stopped
            {
                return Ok(None);
            }
        }
    }

    /// The colour of a frameset, and its depth mapped onto colour, as a [`Frame`].
    fn convert(
        &mut self,
        frames: realsense_rust::frame::CompositeFrame,
        now: f64,
    ) -> Result<Frame, CameraError> {
        let colour: Vec<ColorFrame> = frames.frames_of_type();
        let depth: Vec<DepthFrame> = frames.frames_of_type();
        let (Some(c), Some(d)) = (colour.first(), depth.first()) else {
            return Err(CameraError::Failed(
                "the RealSense sent a frameset without both colour and depth".into(),
            ));
        };
        let (w, h) = (c.width(), c.height());
        let (dk, ck) = (&self.depth_intrinsics, &self.intrinsics);
        if (w, h) != (ck.width as usize, ck.height as usize)
            || (d.width(), d.height()) != (dk.width as usize, dk.height as usize)
        {
            return Err(CameraError::Failed(format!(
                "the RealSense sent colour {w}×{h} and depth {}×{} (its streams are {}×{} and {}×{})",
                d.width(),
                d.height(),
                ck.width,
                ck.height,
                dk.width,
                dk.height
            )));
        }
        let rgb = rgb_of(c, self.colour_format)?;
        let depth_scale = d
            .depth_units()
            .map(|u| f64::from(u) * 1000.0)
            .ok()
            .filter(|s| s.is_finite() && *s > 0.0)
            .unwrap_or(self.depth_scale);
        let depth = self.align.align(&z16_of(d)?, depth_scale);
        self.seq += 1;
        Ok(Frame {
            width: w,
            height: h,
            rgb,
            depth,
            depth_scale,
            intrinsics: self.intrinsics,
            timestamp: now,
            seq: self.seq,
        })
    }
}

/// Depth units (m a count) when a device reports none: the L515's (each frame's own units
/// take precedence anyway).
const FALLBACK_DEPTH_UNITS_M: f64 = 0.00025;

/// The recording exists and is a file, with its path as given.
fn check_file(path: &Path) -> Result<PathBuf, CameraError> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() => Ok(path.to_path_buf()),
        Ok(_) => Err(CameraError::NoDevice(format!(
            "{} is a folder, not a librealsense recording (.bag); a folder of PNG frames plays with --camera replay:DIR",
            path.display()
        ))),
        Err(e) => Err(CameraError::NoDevice(format!(
            "cannot read the recording {}: {e}",
            path.display()
        ))),
    }
}

/// The pipeline's request: colour and depth. A live camera is asked for the lab's 1280×720
/// BGR at 30 fps; a recording for its colour stream as recorded (any size, format and rate:
/// the library cannot convert a recording) — each frame is converted to RGB the same way.
fn stream_request(source: &Source) -> Result<rs2::Config, Rs2Error> {
    let mut c = rs2::Config::new()?;
    match source {
        Source::Live { record_to } => {
            c.enable_stream(
                sys::rs2_stream_RS2_STREAM_COLOR,
                1280,
                720,
                sys::rs2_format_RS2_FORMAT_BGR8,
                30,
            )?
            .enable_stream(
                sys::rs2_stream_RS2_STREAM_DEPTH,
                0,
                0,
                sys::rs2_format_RS2_FORMAT_Z16,
                30,
            )?;
            if let Some(p) = record_to {
                c.record_to_file(p)?;
            }
        }
        Source::File { path, .. } => {
            c.play_file(path)?
                .enable_stream(
                    sys::rs2_stream_RS2_STREAM_COLOR,
                    0,
                    0,
                    sys::rs2_format_RS2_FORMAT_ANY,
                    0,
                )?
                .enable_stream(
                    sys::rs2_stream_RS2_STREAM_DEPTH,
                    0,
                    0,
                    sys::rs2_format_RS2_FORMAT_Z16,
                    0,
                )?;
        }
    }
    Ok(c)
}

/// Why a recording does not play: not a recording at all, or what it lacks.
fn explain_recording(path: &Path, e: &Rs2Error) -> CameraError {
    let shown = path.display();
    // Open it again asking for nothing in particular, to say what it does hold.
    let held = (|| -> Result<Vec<String>, Rs2Error> {
        let pipeline = rs2::Pipeline::new(rs2::Context::new()?)?;
        let mut c = rs2::Config::new()?;
        c.play_file(path)?.enable_all_streams()?;
        let profile = pipeline.resolve(&c)?.into_profile()?;
        let name = profile
            .device()
            .info(Rs2CameraInfo::Name)
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "an unnamed camera".into());
        let mut held: Vec<String> = profile
            .streams()
            .iter()
            .map(|s| {
                let size = s
                    .intrinsics()
                    .map(|i| format!(" {}×{}", i.width(), i.height()))
                    .unwrap_or_default();
                format!("{:?} {:?}{size}", s.kind(), s.format())
            })
            .collect();
        held.insert(0, name);
        Ok(held)
    })();
    match held {
        Err(open) => CameraError::Failed(format!(
            "{shown} is not a librealsense recording armlab can read (a truncated or damaged .bag, or another kind of file): librealsense says: {open}"
        )),
        Ok(held) => {
            let streams = &held[1..];
            let has = |k: &str| streams.iter().any(|s| s.starts_with(k));
            let mut missing = Vec::new();
            if !has("Color") {
                missing.push("a colour stream (RGB8, BGR8, RGBA8 or BGRA8)");
            }
            if !streams.iter().any(|s| s.starts_with("Depth Z16")) {
                missing.push("a depth stream (Z16)");
            }
            let what = if missing.is_empty() {
                format!("librealsense cannot play its colour and depth together: {e}")
            } else {
                format!("it lacks {}", missing.join(" and "))
            };
            CameraError::Failed(format!(
                "{shown}: recorded from {} with {}: {what}; armlab needs colour and depth",
                held[0],
                if streams.is_empty() {
                    "no streams".to_string()
                } else {
                    streams.join(", ")
                }
            ))
        }
    }
}

/// A started stream of `kind`.
fn stream_of(
    profile: &PipelineProfile,
    kind: Rs2StreamKind,
) -> Result<&realsense_rust::stream_profile::StreamProfile, CameraError> {
    profile
        .streams()
        .iter()
        .find(|s| s.kind() == kind)
        .ok_or_else(|| {
            CameraError::Failed(format!("the RealSense started without a {kind:?} stream"))
        })
}

/// A stream's intrinsics, with its distortion when it is the Brown–Conrady model OpenCV and
/// armlab use (the L515's colour stream reports it; its depth stream reports none). Other
/// models (the D400's modified Brown–Conrady, Kannala–Brandt) are taken as none.
fn lens_of(s: &realsense_rust::stream_profile::StreamProfile) -> Result<Intrinsics, CameraError> {
    let i = s.intrinsics().map_err(|e| failed("intrinsics", e))?;
    // A recording is anyone's file: its sizes and lens decide allocations and divisions.
    let side = crate::config::workcell::MAX_IMAGE_SIDE as usize;
    let fine = |v: f32| v.is_finite() && v > 0.0;
    if i.width() == 0 || i.height() == 0 || i.width() > side || i.height() > side {
        return Err(CameraError::Failed(format!(
            "the {:?} stream is {}×{} px: armlab takes 1 to {side} px a side",
            s.kind(),
            i.width(),
            i.height()
        )));
    }
    if !(fine(i.fx()) && fine(i.fy()) && i.ppx().is_finite() && i.ppy().is_finite()) {
        return Err(CameraError::Failed(format!(
            "the {:?} stream's intrinsics are not a lens: fx {} fy {} ppx {} ppy {}",
            s.kind(),
            i.fx(),
            i.fy(),
            i.ppx(),
            i.ppy()
        )));
    }
    let d = i.distortion();
    let dist = match d.model {
        Rs2DistortionModel::BrownConrady => d.coeffs.map(f64::from),
        _ => [0.0; 5],
    };
    Ok(Intrinsics {
        width: i.width() as u32,
        height: i.height() as u32,
        fx: f64::from(i.fx()),
        fy: f64::from(i.fy()),
        cx: f64::from(i.ppx()),
        cy: f64::from(i.ppy()),
        dist,
    })
}

/// The colour stream's intrinsics and pixel format.
fn colour_of(profile: &PipelineProfile) -> Result<(Intrinsics, Rs2Format), CameraError> {
    let s = stream_of(profile, Rs2StreamKind::Color)?;
    if !COLOUR_FORMATS.contains(&s.format()) {
        return Err(CameraError::Failed(format!(
            "the colour stream is {:?}: armlab reads RGB8, BGR8, RGBA8 or BGRA8 colour (record colour as RGB8)",
            s.format()
        )));
    }
    Ok((lens_of(s)?, s.format()))
}

/// The depth stream's intrinsics.
fn depth_lens_of(profile: &PipelineProfile) -> Result<Intrinsics, CameraError> {
    lens_of(stream_of(profile, Rs2StreamKind::Depth)?)
}

/// The depth → colour extrinsics of the started streams (mm).
fn depth_to_colour_of(profile: &PipelineProfile) -> Result<crate::kin::Frame, CameraError> {
    let (d, c) = (
        stream_of(profile, Rs2StreamKind::Depth)?,
        stream_of(profile, Rs2StreamKind::Color)?,
    );
    let e = d.extrinsics(c).map_err(|e| failed("extrinsics", e))?;
    let (r, t) = (e.rotation(), e.translation());
    // librealsense's rotation is column-major, its translation in metres.
    let rot = nalgebra::Matrix3::from_column_slice(&r.map(f64::from));
    let t = nalgebra::Vector3::from(t.map(|v| f64::from(v) * 1000.0));
    // A recording is anyone's file: a rotation (to f32's precision) and the sensors within a
    // metre of each other.
    let off = (rot.transpose() * rot - nalgebra::Matrix3::identity())
        .abs()
        .max();
    if !(off < 1e-4
        && (rot.determinant() - 1.0).abs() < 1e-4
        && t.iter().all(|v| v.abs() <= 1000.0))
    {
        return Err(CameraError::Failed(format!(
            "the depth → colour extrinsics are not a rigid motion (rotation {r:?}, translation {:?} mm)",
            t.as_slice()
        )));
    }
    Ok(crate::kin::Frame::new(rot, t))
}

/// The depth units (m a count) the device's depth sensor reports.
fn depth_units_of(profile: &PipelineProfile) -> Option<f64> {
    profile
        .device()
        .sensors()
        .iter()
        .filter_map(|s| s.get_option(Rs2Option::DepthUnits))
        .map(f64::from)
        .find(|u| u.is_finite() && *u > 0.0)
}

/// The bytes of an image frame, row by row without the stride's padding.
fn rows<K>(
    f: &realsense_rust::frame::ImageFrame<K>,
    bytes_per_pixel: usize,
) -> Result<Vec<&[u8]>, CameraError> {
    let (w, h, stride) = (f.width(), f.height(), f.stride());
    let size = f.get_data_size();
    if stride < w * bytes_per_pixel || size < stride * h.saturating_sub(1) + w * bytes_per_pixel {
        return Err(CameraError::Failed(format!(
            "a {w}×{h} frame with {size} bytes at a stride of {stride} (expected {bytes_per_pixel} bytes a pixel)"
        )));
    }
    // SAFETY: librealsense's frame data is `size` bytes, alive as long as the frame (borrowed).
    let data = unsafe {
        std::slice::from_raw_parts((f.get_data() as *const std::ffi::c_void).cast::<u8>(), size)
    };
    Ok((0..h)
        .map(|r| &data[r * stride..r * stride + w * bytes_per_pixel])
        .collect())
}

/// RGB bytes of a colour frame in any of [`COLOUR_FORMATS`].
fn rgb_of(c: &ColorFrame, format: Rs2Format) -> Result<Vec<u8>, CameraError> {
    let (bpp, order): (usize, [usize; 3]) = match format {
        Rs2Format::Rgb8 => (3, [0, 1, 2]),
        Rs2Format::Bgr8 => (3, [2, 1, 0]),
        Rs2Format::Rgba8 => (4, [0, 1, 2]),
        Rs2Format::Bgra8 => (4, [2, 1, 0]),
        other => {
            return Err(CameraError::Failed(format!("colour format {other:?}")));
        }
    };
    let mut rgb = Vec::with_capacity(c.width() * c.height() * 3);
    for row in rows(c, bpp)? {
        for p in row.chunks_exact(bpp) {
            rgb.extend_from_slice(&[p[order[0]], p[order[1]], p[order[2]]]);
        }
    }
    Ok(rgb)
}

/// Depth counts of a Z16 frame.
fn z16_of(d: &DepthFrame) -> Result<Vec<u16>, CameraError> {
    let mut depth = Vec::with_capacity(d.width() * d.height());
    for row in rows(d, 2)? {
        depth.extend(
            row.chunks_exact(2)
                .map(|b| u16::from_le_bytes([b[0], b[1]])),
        );
    }
    Ok(depth)
}

impl Camera for RealSenseCamera {
    fn describe(&self) -> String {
        if self.ended {
            format!("{} (ended: its last frame repeats)", self.name)
        } else {
            self.name.clone()
        }
    }

    fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    fn streams(&self) -> bool {
        self.streams
    }

    fn frame(&mut self, now: f64) -> Result<Frame, CameraError> {
        if !self.ended {
            match self.next_frames()? {
                Some(frames) => {
                    let f = self.convert(frames, now)?;
                    self.last = Some(f.clone());
                    return Ok(f);
                }
                None => self.ended = true,
            }
        }
        // The end of a recording: its last frame again (the same `seq`, so a script can tell),
        // as a camera looking at a scene that no longer changes.
        match &self.last {
            Some(f) => Ok(Frame {
                timestamp: now,
                ..f.clone()
            }),
            None => Err(CameraError::NoDevice(format!(
                "the recording {} ended before its first colour and depth frame",
                self.file
                    .as_deref()
                    .map(|p| p.display().to_string())
                    .unwrap_or_default()
            ))),
        }
    }
}

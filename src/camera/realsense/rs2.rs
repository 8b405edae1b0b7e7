//! librealsense's C API where realsense-rust does not reach. realsense-rust 1.3 keeps its raw
//! handles private, so a pipeline started through it cannot be told to play a recording
//! frame by frame or asked whether the recording has ended; and realsense-sys's bindings leave
//! out `rs_internal.h`, which holds the software device (a camera fed by the program) that the
//! recorder writes `.bag` files from. This module owns those handles, checks every call's
//! `rs2_error`, and hands frames and profiles to realsense-rust's types for everything else.

use realsense_rust::frame::CompositeFrame;
use realsense_rust::pipeline::PipelineProfile;
use realsense_sys as sys;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::Path;
use std::ptr::NonNull;

/// An error librealsense reported: the function and its message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rs2Error {
    /// The C function that failed.
    pub function: String,
    /// librealsense's words.
    pub message: String,
}

impl std::fmt::Display for Rs2Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.message, self.function)
    }
}

impl Rs2Error {
    fn null(what: &str) -> Rs2Error {
        Rs2Error {
            function: what.into(),
            message: "librealsense returned no object".into(),
        }
    }
}

/// Runs `f` with an error slot and turns a reported error into `Err`.
///
/// # Safety
/// `f` must be a call into librealsense whose other arguments are valid.
unsafe fn call<T>(f: impl FnOnce(*mut *mut sys::rs2_error) -> T) -> Result<T, Rs2Error> {
    let mut e: *mut sys::rs2_error = std::ptr::null_mut();
    let r = f(&mut e);
    if e.is_null() {
        return Ok(r);
    }
    // SAFETY: a non-null error from librealsense carries NUL-terminated strings until freed.
    let text = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    let err = unsafe {
        Rs2Error {
            function: text(sys::rs2_get_failed_function(e)),
            message: text(sys::rs2_get_error_message(e)),
        }
    };
    unsafe { sys::rs2_free_error(e) };
    Err(err)
}

/// A path as librealsense takes it.
pub fn c_path(path: &Path) -> Result<CString, Rs2Error> {
    CString::new(path.as_os_str().as_encoded_bytes()).map_err(|_| Rs2Error {
        function: "path".into(),
        message: format!("{} has a NUL byte in it", path.display()),
    })
}

/// A librealsense context.
pub struct Context(NonNull<sys::rs2_context>);

impl Context {
    /// A new context (the library's version check included).
    pub fn new() -> Result<Context, Rs2Error> {
        // SAFETY: plain constructor; the version is the one the bindings were made for.
        let p = unsafe { call(|e| sys::rs2_create_context(sys::RS2_API_VERSION as c_int, e))? };
        NonNull::new(p)
            .map(Context)
            .ok_or_else(|| Rs2Error::null("rs2_create_context"))
    }

    /// How many cameras are connected.
    pub fn device_count(&self) -> Result<usize, Rs2Error> {
        // SAFETY: the list is deleted on every path after it is made.
        unsafe {
            let list = call(|e| sys::rs2_query_devices(self.0.as_ptr(), e))?;
            if list.is_null() {
                return Err(Rs2Error::null("rs2_query_devices"));
            }
            let n = call(|e| sys::rs2_get_device_count(list, e));
            sys::rs2_delete_device_list(list);
            Ok(n?.max(0) as usize)
        }
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        // SAFETY: owned, deleted once.
        unsafe { sys::rs2_delete_context(self.0.as_ptr()) }
    }
}

/// What the pipeline is asked for: streams, and a recording to play or write.
pub struct Config(NonNull<sys::rs2_config>);

impl Config {
    /// An empty request.
    pub fn new() -> Result<Config, Rs2Error> {
        // SAFETY: plain constructor.
        let p = unsafe { call(|e| sys::rs2_create_config(e))? };
        NonNull::new(p)
            .map(Config)
            .ok_or_else(|| Rs2Error::null("rs2_create_config"))
    }

    /// Asks for a stream (0 for width, height or fps: any; `RS2_FORMAT_ANY`: any format).
    pub fn enable_stream(
        &mut self,
        stream: sys::rs2_stream,
        width: i32,
        height: i32,
        format: sys::rs2_format,
        fps: i32,
    ) -> Result<&mut Config, Rs2Error> {
        // SAFETY: valid config; plain values.
        unsafe {
            call(|e| {
                sys::rs2_config_enable_stream(
                    self.0.as_ptr(),
                    stream,
                    -1,
                    width,
                    height,
                    format,
                    fps,
                    e,
                )
            })?
        };
        Ok(self)
    }

    /// Asks for every stream the device has.
    pub fn enable_all_streams(&mut self) -> Result<&mut Config, Rs2Error> {
        // SAFETY: valid config.
        unsafe { call(|e| sys::rs2_config_enable_all_stream(self.0.as_ptr(), e))? };
        Ok(self)
    }

    /// Plays the recording at `path` instead of a connected camera, once (no looping).
    pub fn play_file(&mut self, path: &Path) -> Result<&mut Config, Rs2Error> {
        let c = c_path(path)?;
        // SAFETY: valid config; the string outlives the call (librealsense copies it).
        unsafe {
            call(|e| {
                sys::rs2_config_enable_device_from_file_repeat_option(
                    self.0.as_ptr(),
                    c.as_ptr(),
                    0,
                    e,
                )
            })?
        };
        Ok(self)
    }

    /// Records what the pipeline streams to `path` (librealsense's own recorder).
    pub fn record_to_file(&mut self, path: &Path) -> Result<&mut Config, Rs2Error> {
        let c = c_path(path)?;
        // SAFETY: as in `play_file`.
        unsafe { call(|e| sys::rs2_config_enable_record_to_file(self.0.as_ptr(), c.as_ptr(), e))? };
        Ok(self)
    }
}

impl Drop for Config {
    fn drop(&mut self) {
        // SAFETY: owned, deleted once.
        unsafe { sys::rs2_delete_config(self.0.as_ptr()) }
    }
}

/// A pipeline profile as librealsense returned it, before realsense-rust takes it over.
pub struct RawProfile(NonNull<sys::rs2_pipeline_profile>);

impl RawProfile {
    /// The device it streams from, as a playback when it is a recording.
    pub fn playback(&self) -> Result<Option<Playback>, Rs2Error> {
        // SAFETY: valid profile; the device handle is owned by the returned value or deleted.
        unsafe {
            let dev = call(|e| sys::rs2_pipeline_profile_get_device(self.0.as_ptr(), e))?;
            let Some(dev) = NonNull::new(dev) else {
                return Err(Rs2Error::null("rs2_pipeline_profile_get_device"));
            };
            let is = call(|e| {
                sys::rs2_is_device_extendable_to(
                    dev.as_ptr(),
                    sys::rs2_extension_RS2_EXTENSION_PLAYBACK,
                    e,
                )
            });
            match is {
                Ok(x) if x != 0 => Ok(Some(Playback(dev))),
                other => {
                    sys::rs2_delete_device(dev.as_ptr());
                    other.map(|_| None)
                }
            }
        }
    }

    /// realsense-rust's view of it (streams, intrinsics, the device's info and sensors).
    pub fn into_profile(self) -> Result<PipelineProfile, Rs2Error> {
        let p = self.0;
        std::mem::forget(self);
        // realsense-rust's PipelineProfile owns and deletes the pointer from here on.
        PipelineProfile::try_from(p).map_err(|e| Rs2Error {
            function: "pipeline profile".into(),
            message: e.to_string(),
        })
    }
}

impl Drop for RawProfile {
    fn drop(&mut self) {
        // SAFETY: owned, deleted once.
        unsafe { sys::rs2_delete_pipeline_profile(self.0.as_ptr()) }
    }
}

/// A pipeline: a device's streams, synchronised into framesets.
pub struct Pipeline {
    pipe: NonNull<sys::rs2_pipeline>,
    started: bool,
    // The context outlives the pipeline made from it (fields drop in order).
    _context: Context,
}

impl Pipeline {
    /// A pipeline on its own context.
    pub fn new(context: Context) -> Result<Pipeline, Rs2Error> {
        // SAFETY: valid context, kept alive by the pipeline.
        let p = unsafe { call(|e| sys::rs2_create_pipeline(context.0.as_ptr(), e))? };
        let pipe = NonNull::new(p).ok_or_else(|| Rs2Error::null("rs2_create_pipeline"))?;
        Ok(Pipeline {
            pipe,
            started: false,
            _context: context,
        })
    }

    /// The profile `config` would start with, without starting (a file's device is opened).
    pub fn resolve(&self, config: &Config) -> Result<RawProfile, Rs2Error> {
        // SAFETY: valid handles.
        let p =
            unsafe { call(|e| sys::rs2_config_resolve(config.0.as_ptr(), self.pipe.as_ptr(), e))? };
        NonNull::new(p)
            .map(RawProfile)
            .ok_or_else(|| Rs2Error::null("rs2_config_resolve"))
    }

    /// Starts streaming what `config` asks for.
    pub fn start(&mut self, config: &Config) -> Result<RawProfile, Rs2Error> {
        // SAFETY: valid handles.
        let p = unsafe {
            call(|e| sys::rs2_pipeline_start_with_config(self.pipe.as_ptr(), config.0.as_ptr(), e))?
        };
        self.started = true;
        NonNull::new(p)
            .map(RawProfile)
            .ok_or_else(|| Rs2Error::null("rs2_pipeline_start_with_config"))
    }

    /// The next frameset, waiting at most `timeout_ms`; `None` when none came.
    pub fn wait(&mut self, timeout_ms: u32) -> Result<Option<CompositeFrame>, Rs2Error> {
        let mut f: *mut sys::rs2_frame = std::ptr::null_mut();
        // SAFETY: valid pipeline; a returned frame is owned by the CompositeFrame.
        let got = unsafe {
            call(|e| {
                sys::rs2_pipeline_try_wait_for_frames(self.pipe.as_ptr(), &mut f, timeout_ms, e)
            })?
        };
        Ok(if got != 0 {
            NonNull::new(f).map(CompositeFrame::from)
        } else {
            None
        })
    }

    /// The next frameset if one is waiting already.
    pub fn poll(&mut self) -> Result<Option<CompositeFrame>, Rs2Error> {
        let mut f: *mut sys::rs2_frame = std::ptr::null_mut();
        // SAFETY: as in `wait`.
        let got =
            unsafe { call(|e| sys::rs2_pipeline_poll_for_frames(self.pipe.as_ptr(), &mut f, e))? };
        Ok(if got != 0 {
            NonNull::new(f).map(CompositeFrame::from)
        } else {
            None
        })
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        // SAFETY: owned; a started pipeline is stopped first (which finishes a recording).
        unsafe {
            if self.started {
                let _ = call(|e| sys::rs2_pipeline_stop(self.pipe.as_ptr(), e));
            }
            sys::rs2_delete_pipeline(self.pipe.as_ptr());
        }
    }
}

/// Where a playback is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlaybackStatus {
    /// Frames are coming.
    Playing,
    /// Paused.
    Paused,
    /// At the end of the file (or not started).
    Stopped,
    /// librealsense does not know.
    Unknown,
}

/// A recording being played (a playback device).
pub struct Playback(NonNull<sys::rs2_device>);

impl Playback {
    /// Real time (frames at the recorded rate, dropped when the reader is slow) or frame by
    /// frame (each frame waits until the one before was taken: nothing is dropped).
    pub fn set_real_time(&self, real_time: bool) -> Result<(), Rs2Error> {
        // SAFETY: valid playback device.
        unsafe {
            call(|e| {
                sys::rs2_playback_device_set_real_time(self.0.as_ptr(), c_int::from(real_time), e)
            })
        }
    }

    /// Playing speed in real time (1 = as recorded).
    pub fn set_speed(&self, speed: f32) -> Result<(), Rs2Error> {
        // SAFETY: valid playback device.
        unsafe { call(|e| sys::rs2_playback_device_set_playback_speed(self.0.as_ptr(), speed, e)) }
    }

    /// Playing, paused or at the end.
    pub fn status(&self) -> Result<PlaybackStatus, Rs2Error> {
        // SAFETY: valid playback device.
        let s =
            unsafe { call(|e| sys::rs2_playback_device_get_current_status(self.0.as_ptr(), e))? };
        Ok(match s {
            sys::rs2_playback_status_RS2_PLAYBACK_STATUS_PLAYING => PlaybackStatus::Playing,
            sys::rs2_playback_status_RS2_PLAYBACK_STATUS_PAUSED => PlaybackStatus::Paused,
            sys::rs2_playback_status_RS2_PLAYBACK_STATUS_STOPPED => PlaybackStatus::Stopped,
            _ => PlaybackStatus::Unknown,
        })
    }
}

impl Drop for Playback {
    fn drop(&mut self) {
        // SAFETY: owned handle (the device itself lives on in the pipeline).
        unsafe { sys::rs2_delete_device(self.0.as_ptr()) }
    }
}

// ---- rs_internal.h (librealsense 2.56), which realsense-sys does not bind ----

/// `rs2_video_stream`: a stream a software sensor offers.
#[repr(C)]
#[derive(Clone, Copy)]
struct VideoStream {
    kind: sys::rs2_stream,
    index: c_int,
    uid: c_int,
    width: c_int,
    height: c_int,
    fps: c_int,
    bpp: c_int,
    format: sys::rs2_format,
    intrinsics: sys::rs2_intrinsics,
}

/// `rs2_software_video_frame`: one frame handed to a software sensor (2.56 layout, with
/// `depth_units`).
#[repr(C)]
struct SoftwareVideoFrame {
    pixels: *mut c_void,
    deleter: Option<unsafe extern "C" fn(*mut c_void)>,
    stride: c_int,
    bpp: c_int,
    timestamp: sys::rs2_time_t,
    domain: sys::rs2_timestamp_domain,
    frame_number: c_int,
    profile: *const sys::rs2_stream_profile,
    depth_units: f32,
}

unsafe extern "C" {
    fn rs2_create_software_device(error: *mut *mut sys::rs2_error) -> *mut sys::rs2_device;
    fn rs2_software_device_add_sensor(
        dev: *mut sys::rs2_device,
        name: *const c_char,
        error: *mut *mut sys::rs2_error,
    ) -> *mut sys::rs2_sensor;
    fn rs2_software_device_create_matcher(
        dev: *mut sys::rs2_device,
        matcher: sys::rs2_matchers,
        error: *mut *mut sys::rs2_error,
    );
    fn rs2_software_device_register_info(
        dev: *mut sys::rs2_device,
        info: sys::rs2_camera_info,
        value: *const c_char,
        error: *mut *mut sys::rs2_error,
    );
    fn rs2_software_sensor_add_video_stream_ex(
        sensor: *mut sys::rs2_sensor,
        stream: VideoStream,
        is_default: c_int,
        error: *mut *mut sys::rs2_error,
    ) -> *mut sys::rs2_stream_profile;
    fn rs2_software_sensor_add_read_only_option(
        sensor: *mut sys::rs2_sensor,
        option: sys::rs2_option,
        value: f32,
        error: *mut *mut sys::rs2_error,
    );
    fn rs2_software_sensor_on_video_frame(
        sensor: *mut sys::rs2_sensor,
        frame: SoftwareVideoFrame,
        error: *mut *mut sys::rs2_error,
    );
}

/// Frees pixels handed to librealsense (it calls this when the frame is done with).
unsafe extern "C" fn free_pixels(p: *mut c_void) {
    // SAFETY: `p` came from `libc::malloc` in `SoftwareSensor::send`.
    unsafe { libc::free(p) }
}

/// A frame a sensor streamed, released at once (the recorder has written it by then).
unsafe extern "C" fn release_frame(f: *mut sys::rs2_frame, _user: *mut c_void) {
    // SAFETY: librealsense hands the callback a frame it expects released.
    unsafe { sys::rs2_release_frame(f) }
}

/// A video stream for [`SoftwareDevice::add_stream`].
pub struct StreamSpec {
    /// `RS2_STREAM_COLOR` or `RS2_STREAM_DEPTH`.
    pub kind: sys::rs2_stream,
    /// Unique id among the device's streams.
    pub uid: i32,
    /// Frames a second.
    pub fps: i32,
    /// Bytes a pixel.
    pub bpp: i32,
    /// Pixel format.
    pub format: sys::rs2_format,
    /// Its intrinsics (px; librealsense's coefficient order k1, k2, p1, p2, k3).
    pub intrinsics: sys::rs2_intrinsics,
}

/// A camera made of software sensors the program feeds, wrapped by librealsense's recorder.
pub struct SoftwareDevice {
    // Drop order matters: sensors stop first, then the recorder finishes the file, then the
    // device goes (see Drop).
    sensors: Vec<SoftwareSensor>,
    recorder: Option<NonNull<sys::rs2_device>>,
    dev: NonNull<sys::rs2_device>,
}

/// One software sensor and the stream it offers.
pub struct SoftwareSensor {
    sensor: NonNull<sys::rs2_sensor>,
    profile: *const sys::rs2_stream_profile,
    spec_bpp: i32,
    width: i32,
    height: i32,
    streaming: bool,
}

/// Index of a sensor in its [`SoftwareDevice`].
#[derive(Clone, Copy, Debug)]
pub struct SensorId(usize);

impl SoftwareDevice {
    /// A software device named `name` with serial `serial`.
    pub fn new(name: &str, serial: &str) -> Result<SoftwareDevice, Rs2Error> {
        // SAFETY: plain constructor.
        let p = unsafe { call(|e| rs2_create_software_device(e))? };
        let dev = NonNull::new(p).ok_or_else(|| Rs2Error::null("rs2_create_software_device"))?;
        let d = SoftwareDevice {
            sensors: Vec::new(),
            recorder: None,
            dev,
        };
        for (info, v) in [
            (sys::rs2_camera_info_RS2_CAMERA_INFO_NAME, name),
            (sys::rs2_camera_info_RS2_CAMERA_INFO_SERIAL_NUMBER, serial),
        ] {
            let v = CString::new(v.replace('\0', " ")).map_err(|_| Rs2Error::null("info"))?;
            // SAFETY: valid device; the string outlives the call (copied).
            unsafe {
                call(|e| rs2_software_device_register_info(d.dev.as_ptr(), info, v.as_ptr(), e))?
            };
        }
        Ok(d)
    }

    /// Adds a sensor with one video stream; depth sensors get their depth units (m a count).
    pub fn add_stream(
        &mut self,
        name: &str,
        spec: &StreamSpec,
        depth_units: Option<f32>,
    ) -> Result<SensorId, Rs2Error> {
        let n = CString::new(name).map_err(|_| Rs2Error::null("sensor name"))?;
        // SAFETY: valid device; the sensor handle is owned by the SoftwareSensor below.
        unsafe {
            let s = call(|e| rs2_software_device_add_sensor(self.dev.as_ptr(), n.as_ptr(), e))?;
            let sensor =
                NonNull::new(s).ok_or_else(|| Rs2Error::null("rs2_software_device_add_sensor"))?;
            let stream = VideoStream {
                kind: spec.kind,
                index: 0,
                uid: spec.uid,
                width: spec.intrinsics.width,
                height: spec.intrinsics.height,
                fps: spec.fps,
                bpp: spec.bpp,
                format: spec.format,
                intrinsics: spec.intrinsics,
            };
            let mut sw = SoftwareSensor {
                sensor,
                profile: std::ptr::null(),
                spec_bpp: spec.bpp,
                width: spec.intrinsics.width,
                height: spec.intrinsics.height,
                streaming: false,
            };
            // The profile belongs to the sensor (librealsense keeps it; not deleted here).
            let p =
                call(|e| rs2_software_sensor_add_video_stream_ex(sensor.as_ptr(), stream, 1, e));
            match p {
                Ok(p) if !p.is_null() => sw.profile = p,
                Ok(_) => {
                    sys::rs2_delete_sensor(sensor.as_ptr());
                    return Err(Rs2Error::null("rs2_software_sensor_add_video_stream_ex"));
                }
                Err(e) => {
                    sys::rs2_delete_sensor(sensor.as_ptr());
                    return Err(e);
                }
            }
            self.sensors.push(sw);
            if let Some(u) = depth_units {
                call(|e| {
                    rs2_software_sensor_add_read_only_option(
                        sensor.as_ptr(),
                        sys::rs2_option_RS2_OPTION_DEPTH_UNITS,
                        u,
                        e,
                    )
                })?;
            }
        }
        Ok(SensorId(self.sensors.len() - 1))
    }

    /// Declares where stream `from` sits relative to `to` (rotation column-major, metres).
    pub fn set_extrinsics(
        &self,
        from: SensorId,
        to: SensorId,
        e: sys::rs2_extrinsics,
    ) -> Result<(), Rs2Error> {
        let (a, b) = (self.sensor(from)?.profile, self.sensor(to)?.profile);
        // SAFETY: both profiles belong to live sensors of this device.
        unsafe { call(|err| sys::rs2_register_extrinsics(a, b, e, err)) }
    }

    fn sensor(&self, id: SensorId) -> Result<&SoftwareSensor, Rs2Error> {
        self.sensors.get(id.0).ok_or_else(|| Rs2Error {
            function: "software sensor".into(),
            message: format!("no sensor {}", id.0),
        })
    }

    /// Pairs frames of equal timestamps into framesets, then wraps the device in librealsense's
    /// recorder writing `path`, and starts every sensor streaming.
    pub fn record_to(&mut self, path: &Path) -> Result<(), Rs2Error> {
        let c = c_path(path)?;
        // SAFETY: valid device and sensors; the recorder handle is owned and deleted in Drop.
        unsafe {
            call(|e| {
                rs2_software_device_create_matcher(
                    self.dev.as_ptr(),
                    sys::rs2_matchers_RS2_MATCHER_DEFAULT,
                    e,
                )
            })?;
            let r = call(|e| sys::rs2_create_record_device(self.dev.as_ptr(), c.as_ptr(), e))?;
            self.recorder =
                Some(NonNull::new(r).ok_or_else(|| Rs2Error::null("rs2_create_record_device"))?);
            for s in &mut self.sensors {
                call(|e| sys::rs2_open(s.sensor.as_ptr(), s.profile, e))?;
                call(|e| {
                    sys::rs2_start(
                        s.sensor.as_ptr(),
                        Some(release_frame),
                        std::ptr::null_mut(),
                        e,
                    )
                })?;
                s.streaming = true;
            }
        }
        Ok(())
    }

    /// Hands one frame to a sensor: `pixels` rows of `width × bpp` bytes, at `timestamp_ms`.
    pub fn send(
        &self,
        id: SensorId,
        pixels: &[u8],
        timestamp_ms: f64,
        frame_number: i32,
        depth_units: f32,
    ) -> Result<(), Rs2Error> {
        let s = self.sensor(id)?;
        let stride = s.width as usize * s.spec_bpp as usize;
        if pixels.len() != stride * s.height as usize {
            return Err(Rs2Error {
                function: "software frame".into(),
                message: format!(
                    "{} bytes for a {}×{} image of {} bytes a pixel",
                    pixels.len(),
                    s.width,
                    s.height,
                    s.spec_bpp
                ),
            });
        }
        // librealsense keeps the pixels until the frame is released and frees them through the
        // deleter: they are its own copy, from malloc.
        // SAFETY: a fresh allocation of the right size, filled before it is handed over.
        unsafe {
            let buf = libc::malloc(pixels.len().max(1));
            if buf.is_null() {
                return Err(Rs2Error::null("malloc"));
            }
            std::ptr::copy_nonoverlapping(pixels.as_ptr(), buf.cast::<u8>(), pixels.len());
            let frame = SoftwareVideoFrame {
                pixels: buf,
                deleter: Some(free_pixels),
                stride: stride as c_int,
                bpp: s.spec_bpp,
                timestamp: timestamp_ms,
                domain: sys::rs2_timestamp_domain_RS2_TIMESTAMP_DOMAIN_HARDWARE_CLOCK,
                frame_number,
                profile: s.profile,
                depth_units,
            };
            call(|e| rs2_software_sensor_on_video_frame(s.sensor.as_ptr(), frame, e))
        }
    }

    /// Stops the sensors and lets the recorder finish its file.
    pub fn finish(mut self) -> Result<(), Rs2Error> {
        self.stop()
    }

    fn stop(&mut self) -> Result<(), Rs2Error> {
        let mut first = Ok(());
        for s in &mut self.sensors {
            if s.streaming {
                s.streaming = false;
                // SAFETY: a started sensor of this device.
                let r = unsafe {
                    call(|e| sys::rs2_stop(s.sensor.as_ptr(), e))
                        .and_then(|_| call(|e| sys::rs2_close(s.sensor.as_ptr(), e)))
                };
                if first.is_ok() {
                    first = r;
                }
            }
        }
        if let Some(r) = self.recorder.take() {
            // SAFETY: owned; deleting the recorder writes the file's index and closes it.
            unsafe { sys::rs2_delete_device(r.as_ptr()) };
        }
        first
    }
}

impl Drop for SoftwareDevice {
    fn drop(&mut self) {
        let _ = self.stop();
        // SAFETY: owned handles, deleted once, sensors before their device.
        unsafe {
            for s in self.sensors.drain(..) {
                sys::rs2_delete_sensor(s.sensor.as_ptr());
            }
            sys::rs2_delete_device(self.dev.as_ptr());
        }
    }
}

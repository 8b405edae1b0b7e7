//! Recordings: a folder of frames and `camera.json`, written by `record` from any camera or by
//! another tool (the vendor's viewer, a student's Python), played back by [`ReplayCamera`],
//! which loops.
//!
//! `camera.json` (every key but `intrinsics` and `depth_scale` optional):
//! - `intrinsics`: `{width, height, fx, fy, cx, cy, dist: [k1, k2, p1, p2, k3]}` (px) of the
//!   colour stream the frames come from; any resolution.
//! - `depth_scale`: mm per depth count (librealsense's unit is metres: 0.00025 m is 0.25 here).
//! - `color_order`: `"rgb"` (the PNGs hold true colours, as a viewer shows them; the default)
//!   or `"bgr"` (red and blue swapped in the files, as `cv2.imwrite` of an RGB array leaves them).
//! - `files`: `[[colour, depth], …]` relative to the folder, in playing order; without it the
//!   frames are `frame_NNNNN_rgb.png` / `frame_NNNNN_depth.png` from 0, `frames` of them (or as
//!   many as are there).
//!
//! Colour: 8-bit, 3 or 4 channels (alpha dropped), PNG or JPEG. Depth: single-channel
//! 16-bit PNG of raw counts, aligned to colour (the same size). A file that breaks this is an
//! error that names it.

use super::image_file::{self, DecodeError, Decoded, PngData, Samples};
use super::model::Intrinsics;
use super::{Camera, CameraError, Frame};
use std::path::{Path, PathBuf};

/// How the colour files store red and blue.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ColorOrder {
    /// True colours.
    #[default]
    Rgb,
    /// Red and blue swapped.
    Bgr,
}

/// `camera.json`.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Meta {
    intrinsics: Intrinsics,
    /// mm per depth count.
    depth_scale: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frames: Option<usize>,
    #[serde(default)]
    color_order: ColorOrder,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    files: Option<Vec<[String; 2]>>,
}

/// The smallest frame a recording may hold (px): below it nothing the station does with a
/// frame (tags, blocks, the preview) has anything to work on.
pub const MIN_WIDTH: u32 = 64;
/// See [`MIN_WIDTH`].
pub const MIN_HEIGHT: u32 = 48;
/// The largest side (px) of a frame: 4K (3840 × 2160) fits, and no frame costs more than 50 MB
/// to decode.
pub const MAX_SIDE: u32 = 4096;
/// The most frames a recording's `camera.json` may say it holds.
pub const MAX_FRAMES: usize = 1_000_000;

fn names(dir: &Path, i: usize) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("frame_{i:05}_rgb.png")),
        dir.join(format!("frame_{i:05}_depth.png")),
    )
}

/// Writes an RGB image (row-major, `height` rows) as PNG (whole or not at all).
pub fn save_rgb_png(path: &Path, rgb: &[u8], height: usize) -> Result<(), CameraError> {
    let width = rgb.len() / 3 / height.max(1);
    image_file::write_png(path, (width, height), PngData::Rgb8(rgb), false)
}

/// Writes a z16 depth image as a 16-bit PNG (whole or not at all).
pub fn save_depth_png(path: &Path, depth: &[u16], height: usize) -> Result<(), CameraError> {
    let width = depth.len() / height.max(1);
    image_file::write_png(path, (width, height), PngData::Grey16(depth), false)
}

/// Writes `camera.json` for numbered frames into `dir` (made if missing): `frames` of them, or
/// (`None`, what a session's `frames/` holds) as many as there will be.
pub fn write_meta(
    dir: &Path,
    k: &Intrinsics,
    depth_scale: f64,
    frames: Option<usize>,
) -> Result<(), CameraError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| CameraError::Failed(format!("{}: {e}", dir.display())))?;
    let meta = Meta {
        intrinsics: *k,
        depth_scale,
        frames,
        color_order: ColorOrder::Rgb,
        files: None,
    };
    let text =
        serde_json::to_string_pretty(&meta).map_err(|e| CameraError::Failed(e.to_string()))?;
    crate::fsutil::write_atomic(&dir.join("camera.json"), text.as_bytes())
        .map_err(|e| CameraError::Failed(format!("cannot write camera.json: {e}")))
}

/// Writes a frame's colour and depth PNGs as `dir/rgb` and `dir/depth`, each under a temporary
/// name first and renamed when whole (a reader never sees half a frame).
pub fn save_frame_pngs(dir: &Path, rgb: &str, depth: &str, f: &Frame) -> Result<(), CameraError> {
    if f.rgb.len() != f.width * f.height * 3 || f.depth.len() != f.width * f.height {
        return Err(CameraError::Failed(format!(
            "a frame of {}×{} with {} colour bytes and {} depth values",
            f.width,
            f.height,
            f.rgb.len(),
            f.depth.len()
        )));
    }
    // The png crate's fast deflate (fdeflate) with the Up filter: 3–4× quicker than OpenCV's
    // encoder on a camera frame, and what a recording beside a running station needs. Any
    // PNG reader (OpenCV's included) reads the files.
    let size = (f.width, f.height);
    image_file::write_png(&dir.join(rgb), size, PngData::Rgb8(&f.rgb), true)?;
    image_file::write_png(&dir.join(depth), size, PngData::Grey16(&f.depth), true)
}

/// Writes one frame's two PNGs.
fn write_frame(dir: &Path, i: usize, f: &Frame) -> Result<(), CameraError> {
    let (rgb_path, depth_path) = names(dir, i);
    save_rgb_png(&rgb_path, &f.rgb, f.height)?;
    save_depth_png(&depth_path, &f.depth, f.height)
}

/// Records `n` frames from `camera` into `dir` (created if missing), one every `dt` s of
/// station time from `t0`.
pub fn record(
    camera: &mut dyn Camera,
    dir: &Path,
    n: usize,
    t0: f64,
    dt: f64,
) -> Result<usize, CameraError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| CameraError::Failed(format!("{}: {e}", dir.display())))?;
    let mut scale = 1.0;
    for i in 0..n {
        let f = camera.frame(t0 + i as f64 * dt)?;
        scale = f.depth_scale;
        write_frame(dir, i, &f)?;
    }
    write_meta(dir, &camera.intrinsics(), scale, Some(n))?;
    Ok(n)
}

/// Plays a recording back, frame after frame, looping.
pub struct ReplayCamera {
    dir: PathBuf,
    intrinsics: Intrinsics,
    depth_scale: f64,
    color_order: ColorOrder,
    /// (colour, depth) paths in playing order.
    files: Vec<(PathBuf, PathBuf)>,
    next: usize,
    seq: u64,
}

/// Checks the intrinsics and the depth scale of `camera.json` (named `meta_path`).
fn check_meta(meta: &Meta, meta_path: &Path) -> Result<(), CameraError> {
    let bad = |what: String| {
        Err(CameraError::Failed(format!(
            "{}: {what}",
            meta_path.display()
        )))
    };
    let k = &meta.intrinsics;
    if k.width < MIN_WIDTH || k.height < MIN_HEIGHT || k.width > MAX_SIDE || k.height > MAX_SIDE {
        return bad(format!(
            "intrinsics width × height {}×{} is not a camera's image size ({MIN_WIDTH}×{MIN_HEIGHT} to {MAX_SIDE}×{MAX_SIDE})",
            k.width, k.height
        ));
    }
    if let Some(n) = meta.frames.filter(|n| *n > MAX_FRAMES) {
        return bad(format!(
            "frames = {n}: a recording holds at most {MAX_FRAMES} frames"
        ));
    }
    for (name, v) in [("fx", k.fx), ("fy", k.fy)] {
        if !(v.is_finite() && v > 0.0) {
            return bad(format!(
                "intrinsics {name} {v} must be a positive focal length in px"
            ));
        }
    }
    for (name, v, size) in [("cx", k.cx, k.width), ("cy", k.cy, k.height)] {
        if !(v.is_finite() && v >= 0.0 && v <= f64::from(size)) {
            return bad(format!(
                "intrinsics {name} {v} px is outside the {}×{} image",
                k.width, k.height
            ));
        }
    }
    if k.dist.iter().any(|d| !d.is_finite()) {
        return bad(format!("intrinsics dist {:?} holds a non-number", k.dist));
    }
    let d = meta.depth_scale;
    if !(d.is_finite() && d > 0.0) {
        return bad(format!(
            "depth_scale {d} must be the mm per depth count (> 0)"
        ));
    }
    if d < 0.01 {
        return bad(format!(
            "depth_scale {d} is given in mm per count here; {d} looks like metres per count (librealsense's unit): write {} instead",
            d * 1000.0
        ));
    }
    if d > 100.0 {
        return bad(format!(
            "depth_scale {d} mm per count is implausible (a RealSense counts 0.25 or 1 mm)"
        ));
    }
    Ok(())
}

/// The size (px) the image file `path` declares in its header, before it is decoded, or which
/// file and why not.
fn declared(path: &Path) -> Result<(usize, usize), CameraError> {
    // Checked first: OpenCV would also print its own warning for a missing file.
    if !path.is_file() {
        return Err(CameraError::Failed(format!(
            "cannot read {}: no such file",
            path.display()
        )));
    }
    let (w, h) = super::image_size::declared_size(path).map_err(|e| {
        CameraError::Failed(format!(
            "cannot read {} (not an image armlab reads: {e})",
            path.display()
        ))
    })?;
    Ok((w as usize, h as usize))
}

/// An image file as it is stored (channels and bit depth kept, true colour order), decoded
/// only after its header said the size `size` (px) the caller accepted, and checked to be that
/// size.
fn read_image(path: &Path, size: (usize, usize)) -> Result<Decoded, CameraError> {
    // RGBA at 16 bits a sample is the most a frame of the largest side can hold.
    let max_bytes = size.0 * size.1 * 8;
    image_file::decode(path, size, max_bytes).map_err(|e| match e {
        DecodeError::Size { .. } => CameraError::Failed(format!("{}: {e}", path.display())),
        e => CameraError::Failed(format!(
            "cannot read {} (not an image armlab can decode: {e})",
            path.display()
        )),
    })
}

/// The RGB of an 8-bit colour image (3 or 4 channels; alpha dropped), red and blue swapped
/// when the file stores them so.
fn rgb_of(d: &Decoded, order: ColorOrder) -> Option<Vec<u8>> {
    let Samples::U8(px) = &d.samples else {
        return None;
    };
    if !(d.channels == 3 || d.channels == 4) {
        return None;
    }
    Some(match order {
        ColorOrder::Rgb => px
            .chunks_exact(d.channels)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        ColorOrder::Bgr => px
            .chunks_exact(d.channels)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect(),
    })
}

/// Reads an 8-bit colour PNG (true colours) as (width, height, RGB): a session's frame or a
/// figure read back.
pub fn read_rgb_png(path: &Path) -> Result<(usize, usize, Vec<u8>), CameraError> {
    let size = declared(path)?;
    if size.0 > MAX_SIDE as usize || size.1 > MAX_SIDE as usize {
        return Err(CameraError::Failed(format!(
            "{} says it is {}×{}: more than a camera's frame ({MAX_SIDE} px a side at most)",
            path.display(),
            size.0,
            size.1
        )));
    }
    let d = read_image(path, size)?;
    let rgb = rgb_of(&d, ColorOrder::Rgb).ok_or_else(|| {
        CameraError::Failed(format!("{} is not an 8-bit colour image", path.display()))
    })?;
    Ok((d.width, d.height, rgb))
}

/// Reads a colour file as RGB; the size is checked against the intrinsics.
fn read_colour(
    path: &Path,
    order: ColorOrder,
    k: &Intrinsics,
) -> Result<(usize, usize, Vec<u8>), CameraError> {
    let (w, h) = declared(path)?;
    if (w, h) != (k.width as usize, k.height as usize) {
        return Err(CameraError::Failed(format!(
            "{} is {w}×{h} but camera.json's intrinsics are for {}×{}: write the intrinsics of the stream the frames come from",
            path.display(),
            k.width,
            k.height
        )));
    }
    let d = read_image(path, (w, h))?;
    let rgb = rgb_of(&d, order).ok_or_else(|| {
        CameraError::Failed(format!(
            "{} has {} channel(s) of {} bits: a colour frame must be 8-bit RGB (3 channels) or RGBA",
            path.display(),
            d.channels,
            d.bits()
        ))
    })?;
    Ok((w, h, rgb))
}

/// Reads a depth file (16-bit counts) of the colour frame's size.
fn read_depth(path: &Path, colour: &Path, w: usize, h: usize) -> Result<Vec<u16>, CameraError> {
    let (dw, dh) = declared(path)?;
    if (dw, dh) != (w, h) {
        return Err(CameraError::Failed(format!(
            "{} is {dw}×{dh} but its colour frame {} is {w}×{h}: depth must be aligned to colour (librealsense's align block, or the viewer's depth-to-colour alignment)",
            path.display(),
            colour.display()
        )));
    }
    let d = read_image(path, (w, h))?;
    match d.samples {
        Samples::U16(v) if d.channels == 1 => Ok(v),
        _ => Err(CameraError::Failed(format!(
            "{} is not single-channel 16-bit ({} channel(s) of {} bits): depth must be raw z16 counts in a 16-bit PNG; an 8-bit or colourised depth image has lost the range",
            path.display(),
            d.channels,
            d.bits()
        ))),
    }
}

impl ReplayCamera {
    /// Opens a recording and reads its first frame; says what is missing or wrong if it is not
    /// one.
    pub fn open(dir: &Path) -> Result<ReplayCamera, CameraError> {
        let meta_path = dir.join("camera.json");
        let text = crate::fsutil::read_regular_string(&meta_path).map_err(|e| {
            CameraError::NoDevice(format!(
                "{} is not a recording ({}: {e}); make one with `armlab record`, or write camera.json as docs/src/hardware/realsense.md ('Replay folders') says",
                dir.display(),
                meta_path.display()
            ))
        })?;
        let meta: Meta = serde_json::from_str(&text).map_err(|e| {
            CameraError::Failed(format!(
                "{}: {e} (keys: intrinsics, depth_scale, and optionally frames, color_order \"rgb\"/\"bgr\", files)",
                meta_path.display()
            ))
        })?;
        check_meta(&meta, &meta_path)?;
        let files: Vec<(PathBuf, PathBuf)> = match (&meta.files, meta.frames) {
            (Some(list), frames) => {
                if let Some(n) = frames.filter(|n| *n != list.len()) {
                    return Err(CameraError::Failed(format!(
                        "{}: frames says {n} but files lists {}",
                        meta_path.display(),
                        list.len()
                    )));
                }
                if list.len() > MAX_FRAMES {
                    return Err(CameraError::Failed(format!(
                        "{}: files lists {} frames; a recording holds at most {MAX_FRAMES}",
                        meta_path.display(),
                        list.len()
                    )));
                }
                let inside = |f: &String| {
                    crate::fsutil::inside(dir, Path::new(f)).map_err(|e| {
                        CameraError::Failed(format!("{}: files: {e}", meta_path.display()))
                    })
                };
                list.iter()
                    .map(|[c, d]| Ok((inside(c)?, inside(d)?)))
                    .collect::<Result<_, CameraError>>()?
            }
            (None, Some(n)) => {
                // Said, then seen: the last frame must be there before n names are made.
                let last = names(dir, n.saturating_sub(1)).0;
                if n > 0 && !last.is_file() {
                    return Err(CameraError::Failed(format!(
                        "{}: frames says {n} but {} is not there",
                        meta_path.display(),
                        last.display()
                    )));
                }
                (0..n).map(|i| names(dir, i)).collect()
            }
            // As many numbered frames as there are.
            (None, None) => (0..MAX_FRAMES)
                .map(|i| names(dir, i))
                .take_while(|(c, _)| c.exists())
                .collect(),
        };
        if files.is_empty() {
            return Err(CameraError::NoDevice(format!(
                "{} holds no frames",
                dir.display()
            )));
        }
        let cam = ReplayCamera {
            dir: dir.to_path_buf(),
            intrinsics: meta.intrinsics,
            depth_scale: meta.depth_scale,
            color_order: meta.color_order,
            files,
            next: 0,
            seq: 0,
        };
        // The first frame now, so a wrong file shows when the camera is chosen, not later.
        cam.read(0)?;
        Ok(cam)
    }

    /// Frame `i` of the list, checked.
    fn read(&self, i: usize) -> Result<(usize, usize, Vec<u8>, Vec<u16>), CameraError> {
        let (c, d) = &self.files[i];
        let (w, h, rgb) = read_colour(c, self.color_order, &self.intrinsics)?;
        let depth = read_depth(d, c, w, h)?;
        Ok((w, h, rgb, depth))
    }
}

impl Camera for ReplayCamera {
    fn describe(&self) -> String {
        format!("replay {}", self.dir.display())
    }

    fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }

    fn frame(&mut self, now: f64) -> Result<Frame, CameraError> {
        let i = self.next;
        self.next = (self.next + 1) % self.files.len();
        let (width, height, rgb, depth) = self.read(i)?;
        self.seq += 1;
        Ok(Frame {
            width,
            height,
            rgb,
            depth,
            depth_scale: self.depth_scale,
            intrinsics: self.intrinsics,
            timestamp: now,
            seq: self.seq,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sessions_frames_play_back_exactly() {
        let dir = tempfile::tempdir().expect("tmp");
        let k = Intrinsics {
            width: 64,
            height: 48,
            fx: 60.0,
            fy: 60.0,
            cx: 32.0,
            cy: 24.0,
            dist: [0.0; 5],
        };
        let frames: Vec<Frame> = (0..2u16)
            .map(|n| Frame {
                width: 64,
                height: 48,
                rgb: (0..64 * 48 * 3)
                    .map(|i| ((i * 7 + n as usize * 13) % 251) as u8)
                    .collect(),
                depth: (0..64 * 48)
                    .map(|i| (i as u16).wrapping_mul(977).wrapping_add(n))
                    .collect(),
                depth_scale: 0.25,
                intrinsics: k,
                timestamp: 0.0,
                seq: 0,
            })
            .collect();
        write_meta(dir.path(), &k, 0.25, None).expect("meta");
        for (i, f) in frames.iter().enumerate() {
            let (c, d) = names(dir.path(), i);
            let name = |p: &Path| p.file_name().expect("name").to_string_lossy().to_string();
            save_frame_pngs(dir.path(), &name(&c), &name(&d), f).expect("write");
        }
        // No temporaries are left, and the replay camera gives the frames back bit for bit.
        assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 5);
        let mut cam = ReplayCamera::open(dir.path()).expect("open");
        for f in &frames {
            let g = cam.frame(1.0).expect("frame");
            assert!(g.rgb == f.rgb && g.depth == f.depth);
            assert_eq!(g.depth_scale, 0.25);
        }
        let short = Frame {
            rgb: vec![0; 5],
            ..frames[0].clone()
        };
        assert!(save_frame_pngs(dir.path(), "a.png", "b.png", &short).is_err());
    }
}

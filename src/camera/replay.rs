//! Recordings: a folder of frames (`frame_NNNNN_rgb.png`, 16-bit `frame_NNNNN_depth.png`) and
//! `camera.json` (intrinsics and depth scale), written by `record` from any camera and played
//! back by [`ReplayCamera`], which loops.

use super::model::Intrinsics;
use super::{Camera, CameraError, Frame};
use opencv::core::{Mat, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;
use std::path::{Path, PathBuf};

#[derive(serde::Serialize, serde::Deserialize)]
struct Meta {
    intrinsics: Intrinsics,
    depth_scale: f64,
    frames: usize,
}

fn cv(e: opencv::Error) -> CameraError {
    CameraError::Failed(format!("OpenCV: {e}"))
}

fn names(dir: &Path, i: usize) -> (PathBuf, PathBuf) {
    (
        dir.join(format!("frame_{i:05}_rgb.png")),
        dir.join(format!("frame_{i:05}_depth.png")),
    )
}

/// Writes an RGB image (row-major, `height` rows) as PNG.
pub fn save_rgb_png(path: &Path, rgb: &[u8], height: usize) -> Result<(), CameraError> {
    // OpenCV stores BGR.
    let bgr: Vec<u8> = rgb
        .chunks_exact(3)
        .flat_map(|p| [p[2], p[1], p[0]])
        .collect();
    let m = Mat::from_slice(&bgr).map_err(cv)?;
    let m = m.reshape(3, height as i32).map_err(cv)?;
    if !imgcodecs::imwrite(path, &m, &Vector::<i32>::new()).map_err(cv)? {
        return Err(CameraError::Failed(format!(
            "cannot write {}",
            path.display()
        )));
    }
    Ok(())
}

/// Writes a z16 depth image as a 16-bit PNG.
pub fn save_depth_png(path: &Path, depth: &[u16], height: usize) -> Result<(), CameraError> {
    let d = Mat::from_slice(depth).map_err(cv)?;
    let d = d.reshape(1, height as i32).map_err(cv)?;
    if !imgcodecs::imwrite(path, &d, &Vector::<i32>::new()).map_err(cv)? {
        return Err(CameraError::Failed(format!(
            "cannot write {}",
            path.display()
        )));
    }
    Ok(())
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
    let meta = Meta {
        intrinsics: camera.intrinsics(),
        depth_scale: scale,
        frames: n,
    };
    let text =
        serde_json::to_string_pretty(&meta).map_err(|e| CameraError::Failed(e.to_string()))?;
    crate::fsutil::write_atomic(&dir.join("camera.json"), text.as_bytes())
        .map_err(|e| CameraError::Failed(format!("cannot write camera.json: {e}")))?;
    Ok(n)
}

/// Plays a recording back, frame after frame, looping.
pub struct ReplayCamera {
    dir: PathBuf,
    meta: Meta,
    next: usize,
    seq: u64,
}

impl ReplayCamera {
    /// Opens a recording; says what is missing if it is not one.
    pub fn open(dir: &Path) -> Result<ReplayCamera, CameraError> {
        let meta_path = dir.join("camera.json");
        let text = std::fs::read_to_string(&meta_path).map_err(|e| {
            CameraError::NoDevice(format!(
                "{} is not a recording ({}: {e}); make one with `armlab record`",
                dir.display(),
                meta_path.display()
            ))
        })?;
        let meta: Meta = serde_json::from_str(&text)
            .map_err(|e| CameraError::Failed(format!("{}: {e}", meta_path.display())))?;
        if meta.frames == 0 {
            return Err(CameraError::NoDevice(format!(
                "{} holds no frames",
                dir.display()
            )));
        }
        Ok(ReplayCamera {
            dir: dir.to_path_buf(),
            meta,
            next: 0,
            seq: 0,
        })
    }
}

impl Camera for ReplayCamera {
    fn describe(&self) -> String {
        format!("replay {}", self.dir.display())
    }

    fn intrinsics(&self) -> Intrinsics {
        self.meta.intrinsics
    }

    fn frame(&mut self, now: f64) -> Result<Frame, CameraError> {
        let (rgb_path, depth_path) = names(&self.dir, self.next);
        self.next = (self.next + 1) % self.meta.frames;
        let m = imgcodecs::imread(&rgb_path, imgcodecs::IMREAD_COLOR).map_err(cv)?;
        let d = imgcodecs::imread(&depth_path, imgcodecs::IMREAD_UNCHANGED).map_err(cv)?;
        let (w, h) = (m.cols() as usize, m.rows() as usize);
        if w == 0 || d.cols() as usize != w || d.rows() as usize != h {
            return Err(CameraError::Failed(format!(
                "{} or {} is missing or the sizes differ",
                rgb_path.display(),
                depth_path.display()
            )));
        }
        let bgr = m.data_bytes().map_err(cv)?;
        let rgb: Vec<u8> = bgr
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect();
        let depth = d.data_typed::<u16>().map_err(cv)?.to_vec();
        self.seq += 1;
        Ok(Frame {
            width: w,
            height: h,
            rgb,
            depth,
            depth_scale: self.meta.depth_scale,
            intrinsics: self.meta.intrinsics,
            timestamp: now,
            seq: self.seq,
        })
    }
}

//! AprilTag detection (the AprilTag C library through the `apriltag` crate).
//!
//! Corners are reported in OpenCV's pixel convention (pixel centres at integers): the library
//! puts pixel centres at +0.5, so 0.5 is subtracted, which matters for `solvePnP` (reference §1.3).
//! Corner order, as the library reports it in the tag's own frame: bottom-left, bottom-right,
//! top-right, top-left (see `TagPlacement::corners`).

use super::error::VisionError;
use apriltag::{Detector, DetectorBuilder, Family, Image};

/// One detected tag.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TagDetection {
    /// Tag id.
    pub id: u32,
    /// Centre (px).
    pub centre: [f64; 2],
    /// Corners (px): bottom-left, bottom-right, top-right, top-left of the tag.
    pub corners: [[f64; 2]; 4],
    /// The library's decision margin (higher is surer).
    pub margin: f32,
    /// Bits corrected.
    pub hamming: u32,
    /// Bits not read because something stands over them (a tag partly hidden, found where the
    /// other tags put it: [`crate::vision::tag_edges`]); 0 for a tag the library read.
    #[serde(default)]
    pub hidden: u32,
}

/// `Ok` if `grey` holds `width × height` pixels.
pub(crate) fn check_size(grey: &[u8], width: usize, height: usize) -> Result<(), VisionError> {
    if grey.len() == width * height {
        Ok(())
    } else {
        Err(VisionError::Input(format!(
            "grey image of {} bytes is not {width}×{height}",
            grey.len()
        )))
    }
}

/// A tagStandard41h12 detector.
///
/// With a quad decimation above 1 the full-frame search runs on the decimated image (the
/// library's own 1.5× / 2× downsampling: 4–5× faster on a noisy 1280×720 frame, where image noise
/// makes many small candidate quads at full resolution), and every tag it finds is detected
/// again at full resolution in a window around it, so the corners are full-resolution corners.
/// A tag the decimated search found but the window does not keeps the decimated corners (the
/// library refines edges on the full-resolution image in both cases).
pub struct TagDetector {
    /// Full resolution: windows, and the exhaustive search.
    fine: Detector,
    /// The decimated full-frame search, when asked for.
    coarse: Option<Detector>,
}

// SAFETY: the detectors are C structs owned exclusively by this value (the crate keeps the only
// pointers) and are used only through `&mut self`, so they are never touched from two threads
// at once; the C library keeps no thread-local or thread-affine state, and with one thread it
// starts no worker pool. Moving them to the runtime's thread is sound.
unsafe impl Send for TagDetector {}

/// A detector on the calling thread only. The vendored library's worker pool (apriltag-sys
/// 0.3, `common/workerpool.c`) appends tasks to its queue without its lock while its workers
/// may be awake (a worker just started, or woken spuriously): the worker then reads a torn
/// task and jumps through it. Seen here as SIGSEGV at workerpool.c:97 in about one test run in
/// eight with 2 threads; with one thread the pool starts no workers at all. The decimated search
/// makes the second core unnecessary (12 ms a frame on one).
fn build(decimate: f32) -> Result<Detector, VisionError> {
    let mut detector = DetectorBuilder::new()
        .add_family_bits(Family::tag_standard_41h12(), 1)
        .build()
        .map_err(|e| VisionError::AprilTag(format!("cannot build the AprilTag detector: {e}")))?;
    detector.set_thread_number(1);
    detector.set_decimation(decimate.max(1.0));
    detector.set_refine_edges(true);
    Ok(detector)
}

/// The window `[x, y, w, h]` around a detection where it is searched again: three tag widths
/// around it (and 8 px), clipped to the image; `None` if that leaves too little.
fn window_around(t: &TagDetection, width: usize, height: usize) -> Option<[usize; 4]> {
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for c in &t.corners {
        x0 = x0.min(c[0]);
        y0 = y0.min(c[1]);
        x1 = x1.max(c[0]);
        y1 = y1.max(c[1]);
    }
    if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
        return None;
    }
    let pad = (x1 - x0).max(y1 - y0) * 1.5 + 8.0;
    let xa = (x0 - pad).max(0.0) as usize;
    let ya = (y0 - pad).max(0.0) as usize;
    let xb = ((x1 + pad).max(0.0) as usize).min(width);
    let yb = ((y1 + pad).max(0.0) as usize).min(height);
    (xb > xa + 8 && yb > ya + 8).then_some([xa, ya, xb - xa, yb - ya])
}

/// Runs `detector` inside the window `[x, y, w, h]` of a grey image `width` pixels wide;
/// coordinates stay the full image's.
fn detect_in(
    detector: &mut Detector,
    grey: &[u8],
    width: usize,
    win: [usize; 4],
) -> Result<Vec<TagDetection>, VisionError> {
    let [x0, y0, w, h] = win;
    let mut img =
        Image::zeros_with_alignment(w, h, 96).map_err(|e| VisionError::AprilTag(e.to_string()))?;
    let stride = img.stride();
    {
        let buf = img.as_slice_mut();
        for r in 0..h {
            let src = (y0 + r) * width + x0;
            buf[r * stride..r * stride + w].copy_from_slice(&grey[src..src + w]);
        }
    }
    let (ox, oy) = (x0 as f64, y0 as f64);
    let mut out: Vec<TagDetection> = detector
        .detect(&img)
        .into_iter()
        .map(|d| {
            let c = d.center();
            let k = d.corners();
            TagDetection {
                id: d.id() as u32,
                centre: [c[0] - 0.5 + ox, c[1] - 0.5 + oy],
                corners: k.map(|p| [p[0] - 0.5 + ox, p[1] - 0.5 + oy]),
                margin: d.decision_margin(),
                hamming: d.hamming() as u32,
                hidden: 0,
            }
        })
        .collect();
    out.sort_by_key(|d| d.id);
    Ok(out)
}

impl TagDetector {
    /// The station's full-frame quad decimation (the runtime's tracker and `eval-blocks`).
    pub const STATION_DECIMATION: f32 = 2.0;

    /// A detector whose full-frame search runs at quad decimation `decimate` (1 = exhaustive
    /// at full resolution; 2 = the station's: the 25 mm tags are ~23 px wide at 1 m, ~11 px
    /// decimated, which the library still finds). It runs on the calling thread (see `build`).
    pub fn new(decimate: f32) -> Result<TagDetector, VisionError> {
        let coarse = if decimate > 1.0 {
            Some(build(decimate)?)
        } else {
            None
        };
        Ok(TagDetector {
            fine: build(1.0)?,
            coarse,
        })
    }

    /// Detects tags in a grey image (row-major, `width × height`).
    pub fn detect(
        &mut self,
        grey: &[u8],
        width: usize,
        height: usize,
    ) -> Result<Vec<TagDetection>, VisionError> {
        check_size(grey, width, height)?;
        let Some(coarse) = self.coarse.as_mut() else {
            return detect_in(&mut self.fine, grey, width, [0, 0, width, height]);
        };
        let found = detect_in(coarse, grey, width, [0, 0, width, height])?;
        self.search_near(grey, width, height, &found, true)
    }

    /// Whether the full-frame search is decimated (and an exhaustive one can find more).
    pub(crate) fn decimates(&self) -> bool {
        self.coarse.is_some()
    }

    /// The exhaustive search at full resolution (what `detect` falls back to when the decimated
    /// search misses a tag that should be there).
    pub fn detect_full_resolution(
        &mut self,
        grey: &[u8],
        width: usize,
        height: usize,
    ) -> Result<Vec<TagDetection>, VisionError> {
        check_size(grey, width, height)?;
        detect_in(&mut self.fine, grey, width, [0, 0, width, height])
    }

    /// Each of `near` searched again at full resolution in a window around it; the ones found
    /// (sorted by id), and for a tag the window misses its detection in `near` when `keep`.
    pub(crate) fn search_near(
        &mut self,
        grey: &[u8],
        width: usize,
        height: usize,
        near: &[TagDetection],
        keep: bool,
    ) -> Result<Vec<TagDetection>, VisionError> {
        let mut found: Vec<TagDetection> = Vec::with_capacity(near.len());
        for t in near {
            if found.iter().any(|f| f.id == t.id) {
                continue;
            }
            let again = match window_around(t, width, height) {
                Some(win) => detect_in(&mut self.fine, grey, width, win)?
                    .into_iter()
                    .find(|d| d.id == t.id),
                None => None,
            };
            match again {
                Some(d) => found.push(d),
                None if keep => found.push(t.clone()),
                None => {}
            }
        }
        found.sort_by_key(|d| d.id);
        Ok(found)
    }
}

//! AprilTag detection (the AprilTag C library through the `apriltag` crate).
//!
//! Corners are reported in OpenCV's pixel convention (pixel centres at integers): the library
//! puts pixel centres at +0.5, so 0.5 is subtracted, which matters for `solvePnP` (reference §1.3).
//! Corner order, as the library reports it in the tag's own frame: bottom-left, bottom-right,
//! top-right, top-left (see `TagPlacement::corners`).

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
}

/// `Ok` if `grey` holds `width × height` pixels.
fn check_size(grey: &[u8], width: usize, height: usize) -> Result<(), String> {
    if grey.len() == width * height {
        Ok(())
    } else {
        Err(format!(
            "grey image of {} bytes is not {width}×{height}",
            grey.len()
        ))
    }
}

/// A tagStandard41h12 detector.
pub struct TagDetector {
    detector: Detector,
}

// SAFETY: the detector is a C struct owned exclusively by this value (the crate keeps the only
// pointer) and is used only through `&mut self`, so it is never touched from two threads at
// once; the C library keeps no thread-local or thread-affine state (its worker pool is its own
// and is joined inside each detect call). Moving it to the runtime's thread is therefore sound.
unsafe impl Send for TagDetector {}

impl TagDetector {
    /// A detector with `threads` worker threads and quad decimation `decimate` (1 = full
    /// resolution: the lab's 25 mm tags are only ~23 px wide at 1 m).
    pub fn new(threads: u8, decimate: f32) -> Result<TagDetector, String> {
        let mut detector = DetectorBuilder::new()
            .add_family_bits(Family::tag_standard_41h12(), 1)
            .build()
            .map_err(|e| format!("cannot build the AprilTag detector: {e}"))?;
        detector.set_thread_number(threads.max(1));
        detector.set_decimation(decimate.max(1.0));
        detector.set_refine_edges(true);
        Ok(TagDetector { detector })
    }

    /// Detects tags in a grey image (row-major, `width × height`).
    pub fn detect(
        &mut self,
        grey: &[u8],
        width: usize,
        height: usize,
    ) -> Result<Vec<TagDetection>, String> {
        check_size(grey, width, height)?;
        self.detect_window(grey, width, [0, 0, width, height])
    }

    /// Detects tags inside the window `[x, y, w, h]` of a grey image `width` pixels wide;
    /// coordinates stay the full image's.
    fn detect_window(
        &mut self,
        grey: &[u8],
        width: usize,
        win: [usize; 4],
    ) -> Result<Vec<TagDetection>, String> {
        let [x0, y0, w, h] = win;
        let mut img = Image::zeros_with_alignment(w, h, 96).map_err(|e| e.to_string())?;
        let stride = img.stride();
        {
            let buf = img.as_slice_mut();
            for r in 0..h {
                let src = (y0 + r) * width + x0;
                buf[r * stride..r * stride + w].copy_from_slice(&grey[src..src + w]);
            }
        }
        let (ox, oy) = (x0 as f64, y0 as f64);
        let mut out: Vec<TagDetection> = self
            .detector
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
                }
            })
            .collect();
        out.sort_by_key(|d| d.id);
        Ok(out)
    }
}

/// Detection on every frame at camera rate: after a full-frame detection it searches only
/// windows around the tags it last saw (three tag widths around each), and goes back to the
/// full frame whenever a tag it saw last time is missing (a tag that moved, like the fixture in
/// the gripper) and every [`TagTracker::FULL_EVERY`] frames (to find new ones).
pub struct TagTracker {
    detector: TagDetector,
    last: Vec<TagDetection>,
    expected: usize,
    frames: u64,
}

impl TagTracker {
    /// A full-frame detection at least this often (frames).
    pub const FULL_EVERY: u64 = 15;

    /// Tracks the tags once it has seen at least `expected` (the board's).
    pub fn new(detector: TagDetector, expected: usize) -> TagTracker {
        TagTracker {
            detector,
            last: Vec::new(),
            expected,
            frames: 0,
        }
    }

    /// Detects tags in this frame.
    pub fn detect(
        &mut self,
        grey: &[u8],
        width: usize,
        height: usize,
    ) -> Result<Vec<TagDetection>, String> {
        check_size(grey, width, height)?;
        self.frames += 1;
        let periodic = self.frames.is_multiple_of(Self::FULL_EVERY);
        if self.last.len() >= self.expected && self.expected > 0 && !periodic {
            let mut found = Vec::new();
            for t in &self.last {
                let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
                for c in &t.corners {
                    x0 = x0.min(c[0]);
                    y0 = y0.min(c[1]);
                    x1 = x1.max(c[0]);
                    y1 = y1.max(c[1]);
                }
                let pad = (x1 - x0).max(y1 - y0) * 1.5 + 8.0;
                let xa = (x0 - pad).max(0.0) as usize;
                let ya = (y0 - pad).max(0.0) as usize;
                let xb = ((x1 + pad) as usize).min(width);
                let yb = ((y1 + pad) as usize).min(height);
                if xb > xa + 8 && yb > ya + 8 {
                    for d in self
                        .detector
                        .detect_window(grey, width, [xa, ya, xb - xa, yb - ya])?
                    {
                        if d.id == t.id && !found.iter().any(|f: &TagDetection| f.id == d.id) {
                            found.push(d);
                        }
                    }
                }
            }
            if found.len() >= self.last.len() {
                found.sort_by_key(|d| d.id);
                self.last.clone_from(&found);
                return Ok(found);
            }
        }
        let all = self.detector.detect(grey, width, height)?;
        self.last.clone_from(&all);
        Ok(all)
    }
}

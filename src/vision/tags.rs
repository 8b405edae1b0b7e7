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

/// A tagStandard41h12 detector.
pub struct TagDetector {
    detector: Detector,
}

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
        if grey.len() != width * height {
            return Err(format!(
                "grey image of {} bytes is not {width}×{height}",
                grey.len()
            ));
        }
        let mut img = Image::zeros_with_alignment(width, height, 96).map_err(|e| e.to_string())?;
        let stride = img.stride();
        {
            let buf = img.as_slice_mut();
            for (r, row) in grey.chunks_exact(width).enumerate() {
                buf[r * stride..r * stride + width].copy_from_slice(row);
            }
        }
        let mut out: Vec<TagDetection> = self
            .detector
            .detect(&img)
            .into_iter()
            .map(|d| {
                let c = d.center();
                let k = d.corners();
                TagDetection {
                    id: d.id() as u32,
                    centre: [c[0] - 0.5, c[1] - 0.5],
                    corners: k.map(|p| [p[0] - 0.5, p[1] - 0.5]),
                    margin: d.decision_margin(),
                    hamming: d.hamming() as u32,
                }
            })
            .collect();
        out.sort_by_key(|d| d.id);
        Ok(out)
    }
}

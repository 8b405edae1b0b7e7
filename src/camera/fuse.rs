//! Several frames of a still scene fused into one before detection: the depth of each pixel is
//! the median of the frames that have one there (a depth sensor's noise is mostly independent
//! from frame to frame, so five frames take a block top's height noise down by about half, and
//! a median ignores the odd frame whose edge pixel read the board), the colour the mean.
//!
//! Only a still scene may be fused: the camera's thread checks that the arm did not move
//! between the frames (a block carried through them would be smeared into a wrong outline).

use super::{CameraError, Frame};

/// The most frames fused at once ([`crate::config::workcell::MAX_FUSED_FRAMES`]).
pub const MAX_FRAMES: usize = crate::config::workcell::MAX_FUSED_FRAMES;

/// `frames` fused into one: depth the per-pixel median of the frames with a depth there (none
/// where fewer than half of them have one: a hole that most frames agree on stays a hole), RGB
/// the per-channel mean; stamped as the last frame. An error if there are none, more than
/// [`MAX_FRAMES`], or they differ in size, scale or lens.
pub fn fuse(frames: &[Frame]) -> Result<Frame, CameraError> {
    let (Some(first), Some(last)) = (frames.first(), frames.last()) else {
        return Err(CameraError::Unfusable("no frames to fuse".into()));
    };
    if frames.len() > MAX_FRAMES {
        return Err(CameraError::Unfusable(format!(
            "{} frames: fuse at most {MAX_FRAMES}",
            frames.len()
        )));
    }
    if let Some(odd) = frames.iter().find(|f| {
        (f.width, f.height) != (first.width, first.height)
            || f.depth_scale != first.depth_scale
            || f.intrinsics != first.intrinsics
            || f.rgb.len() != first.rgb.len()
            || f.depth.len() != first.depth.len()
    }) {
        return Err(CameraError::Unfusable(format!(
            "frame {} is {}×{} px at {} mm a count, frame {} {}×{} px at {}: the camera changed its \
             mode between them",
            first.seq,
            first.width,
            first.height,
            first.depth_scale,
            odd.seq,
            odd.width,
            odd.height,
            odd.depth_scale
        )));
    }
    if frames.len() == 1 {
        return Ok(first.clone());
    }
    Ok(Frame {
        rgb: mean_colour(frames),
        depth: median_depth(frames),
        ..last.clone_header()
    })
}

impl Frame {
    /// The frame's size, lens and stamps with no pixels.
    fn clone_header(&self) -> Frame {
        Frame {
            width: self.width,
            height: self.height,
            rgb: Vec::new(),
            depth: Vec::new(),
            depth_scale: self.depth_scale,
            intrinsics: self.intrinsics,
            timestamp: self.timestamp,
            seq: self.seq,
        }
    }
}

/// Each byte the rounded mean of the frames' bytes there (the division looked up: a sum is at
/// most 255 × [`MAX_FRAMES`]), over the machine's cores.
fn mean_colour(frames: &[Frame]) -> Vec<u8> {
    let n = frames.len() as u32;
    let mean: Vec<u8> = (0..=255 * n).map(|s| ((s + n / 2) / n) as u8).collect();
    let len = frames[0].rgb.len();
    let mut out = vec![0u8; len];
    let per = len.div_ceil(workers()).max(1);
    std::thread::scope(|sc| {
        for (k, chunk) in out.chunks_mut(per).enumerate() {
            let mean = &mean;
            sc.spawn(move || {
                let at = k * per;
                let mut sum = vec![0u16; chunk.len()];
                for f in frames {
                    for (s, &v) in sum.iter_mut().zip(&f.rgb[at..at + chunk.len()]) {
                        *s += u16::from(v);
                    }
                }
                for (o, s) in chunk.iter_mut().zip(sum) {
                    *o = mean[usize::from(s)];
                }
            });
        }
    });
    out
}

/// Threads for a frame's pixels.
fn workers() -> usize {
    std::thread::available_parallelism()
        .map_or(1, |p| p.get())
        .clamp(1, 8)
}

/// Each pixel the median of the frames' non-zero depths there (the mean of the middle two for
/// an even count, rounded), 0 where fewer than half the frames have one.
fn median_depth(frames: &[Frame]) -> Vec<u16> {
    let n = frames.len();
    let len = frames[0].depth.len();
    let per = len.div_ceil(workers()).max(1);
    let mut out = vec![0u16; len];
    std::thread::scope(|sc| {
        for (k, chunk) in out.chunks_mut(per).enumerate() {
            sc.spawn(move || {
                let at = k * per;
                let depths: Vec<&[u16]> = frames
                    .iter()
                    .map(|f| &f.depth[at..at + chunk.len()])
                    .collect();
                let mut seen = [0u16; MAX_FRAMES];
                for (j, o) in chunk.iter_mut().enumerate() {
                    // The readings there, kept in order as they come (insertion: a handful).
                    let mut m = 0;
                    for d in &depths {
                        let v = d[j];
                        if v == 0 {
                            continue;
                        }
                        let mut p = m;
                        while p > 0 && seen[p - 1] > v {
                            seen[p] = seen[p - 1];
                            p -= 1;
                        }
                        seen[p] = v;
                        m += 1;
                    }
                    if m == 0 || 2 * m < n {
                        continue;
                    }
                    *o = if m % 2 == 1 {
                        seen[m / 2]
                    } else {
                        (u32::from(seen[m / 2 - 1]) + u32::from(seen[m / 2])).div_ceil(2) as u16
                    };
                }
            });
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::model::Intrinsics;

    fn frame(seq: u64, depth: Vec<u16>, rgb: Vec<u8>) -> Frame {
        let n = depth.len();
        Frame {
            width: n,
            height: 1,
            rgb,
            depth,
            depth_scale: 0.25,
            intrinsics: Intrinsics {
                width: n as u32,
                height: 1,
                fx: 900.0,
                fy: 900.0,
                cx: 1.0,
                cy: 0.5,
                dist: [0.0; 5],
            },
            timestamp: seq as f64 / 30.0,
            seq,
        }
    }

    #[test]
    fn depth_is_the_median_of_the_frames_that_have_one_and_colour_the_mean() {
        let frames = [
            frame(
                1,
                vec![4000, 0, 0, 10],
                vec![10, 20, 30, 0, 0, 0, 1, 1, 1, 255, 0, 0],
            ),
            frame(
                2,
                vec![4008, 4000, 0, 20],
                vec![20, 20, 30, 0, 0, 0, 1, 1, 2, 255, 0, 0],
            ),
            frame(
                3,
                vec![3000, 4004, 0, 0],
                vec![30, 20, 31, 0, 0, 0, 1, 2, 2, 255, 0, 0],
            ),
            frame(
                4,
                vec![4002, 0, 4000, 0],
                vec![40, 20, 31, 0, 0, 3, 1, 2, 2, 255, 0, 0],
            ),
        ];
        let f = fuse(&frames).expect("fused");
        // Pixel 0: 3000 4000 4002 4008 -> (4000 + 4002) / 2; the 3000 a stray reading.
        // Pixel 1: two of four frames have it (half): 4000, 4004 -> 4002.
        // Pixel 2: one of four: a hole. Pixel 3: two of four: 10, 20 -> 15.
        assert_eq!(f.depth, vec![4001, 4002, 0, 15]);
        assert_eq!(f.rgb, vec![25, 20, 31, 0, 0, 1, 1, 2, 2, 255, 0, 0]);
        assert_eq!((f.seq, f.timestamp), (4, 4.0 / 30.0));
    }

    #[test]
    fn one_frame_is_itself_and_frames_that_differ_are_refused() {
        let a = frame(1, vec![1, 2, 3], vec![0; 9]);
        assert_eq!(fuse(std::slice::from_ref(&a)).expect("one"), a);
        let b = frame(2, vec![1, 2], vec![0; 6]);
        let e = fuse(&[a.clone(), b]).expect_err("sizes differ").to_string();
        assert!(e.contains("3×1 px") && e.contains("2×1 px"), "{e}");
        assert!(fuse(&[]).is_err());
        let many = vec![a; MAX_FRAMES + 1];
        let e = fuse(&many).expect_err("too many").to_string();
        assert!(e.contains("at most 30"), "{e}");
    }

    #[test]
    fn fusing_five_noisy_frames_takes_the_noise_down() {
        // A flat surface at 4000 counts with a nearly normal noise (three uniforms summed) of
        // about 24 counts per frame.
        let mut seed = 12345u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 33) % 49) as i32 - 24
        };
        let mut next = || uniform() + uniform() + uniform();
        let frames: Vec<Frame> = (0..5)
            .map(|k| {
                frame(
                    k,
                    (0..4000).map(|_| (4000 + next()) as u16).collect(),
                    vec![0; 12000],
                )
            })
            .collect();
        let spread = |d: &[u16]| {
            let m = d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64;
            (d.iter().map(|&v| (v as f64 - m).powi(2)).sum::<f64>() / d.len() as f64).sqrt()
        };
        let one = spread(&frames[0].depth);
        let fused = spread(&fuse(&frames).expect("fused").depth);
        // The median of five normal readings spreads 0.54 times as much as one.
        assert!(fused < 0.6 * one, "one frame {one:.2}, fused {fused:.2}");
    }
}

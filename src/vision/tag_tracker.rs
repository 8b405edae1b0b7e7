//! Tags on every frame at camera rate: the AprilTag search kept to windows around the tags
//! last seen, the whole frame searched when one is missing, and the board's tags refined and
//! found partly hidden ([`super::tag_edges`]).

use super::error::VisionError;
use super::tag_edges;
use super::tags::{TagDetection, TagDetector, check_size};
use crate::camera::Frame;
use crate::config::workcell::TagPlacement;

/// Detection on every frame at camera rate: after a full-frame detection it searches only
/// windows around the tags it last saw (three tag widths around each), and goes back to the
/// full frame whenever a tag it saw last time is missing (a tag that moved, like the fixture in
/// the gripper) and every [`TagTracker::FULL_EVERY`] frames (to find new ones). A full-frame
/// search that finds fewer than the board's tags is repeated exhaustively at full resolution.
/// A caller that knows a tag has just come into view (the fixture the arm has carried there)
/// asks for the full frame at once with [`TagTracker::search_whole_next`].
pub struct TagTracker {
    detector: TagDetector,
    last: Vec<TagDetection>,
    /// The board's tags: how many to expect, and where the hidden ones are searched.
    board: Vec<TagPlacement>,
    /// Tags found partly hidden in the last frame ([`TagTracker::detect_frame`]).
    hidden_last: usize,
    frames: u64,
    whole_next: bool,
}

impl TagTracker {
    /// A full-frame detection at least this often (frames).
    pub const FULL_EVERY: u64 = 15;

    /// Tracks the tags once it has seen all of `board`'s (the workcell's tags).
    pub fn new(detector: TagDetector, board: Vec<TagPlacement>) -> TagTracker {
        TagTracker {
            detector,
            last: Vec::new(),
            board,
            hidden_last: 0,
            frames: 0,
            whole_next: false,
        }
    }

    /// Detects tags in `frame` as the station uses them: the board's with corners fitted to
    /// their edges, and its tags partly hidden where the ones read put them
    /// ([`tag_edges::refine`]); sorted by id.
    pub fn detect_frame(&mut self, frame: &Frame) -> Result<Vec<TagDetection>, VisionError> {
        let grey = frame.grey();
        let read = self.detect(&grey, frame.width, frame.height)?;
        let found = tag_edges::refine(&self.board, frame, &grey, &read);
        self.hidden_last = found.len() - read.len();
        Ok(found)
    }

    /// The next [`TagTracker::detect`] searches the whole frame, not only the windows around
    /// the tags last seen.
    pub fn search_whole_next(&mut self) {
        self.whole_next = true;
    }

    /// Detects tags in this frame.
    pub fn detect(
        &mut self,
        grey: &[u8],
        width: usize,
        height: usize,
    ) -> Result<Vec<TagDetection>, VisionError> {
        check_size(grey, width, height)?;
        self.frames += 1;
        let periodic = self.frames.is_multiple_of(Self::FULL_EVERY);
        let whole = std::mem::take(&mut self.whole_next);
        // Tags found partly hidden are found again where the others put them: they count as
        // seen, or every frame would search the whole image for them.
        let expected = self.board.len();
        let seen = self.last.len() + self.hidden_last;
        if seen >= expected && expected > 0 && !periodic && !whole {
            let found = self
                .detector
                .search_near(grey, width, height, &self.last, false)?;
            if found.len() >= self.last.len() {
                self.last.clone_from(&found);
                return Ok(found);
            }
        }
        let mut all = self.detector.detect(grey, width, height)?;
        // Fewer than the board's tags: look harder, at full resolution, before saying so.
        if all.len() < expected && self.detector.decimates() {
            all = self.detector.detect_full_resolution(grey, width, height)?;
        }
        self.last.clone_from(&all);
        Ok(all)
    }
}

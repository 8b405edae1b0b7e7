//! The joint moves a straight tool line is cut into (`arm.move_line`): each planned and checked
//! before anything moves, then started one after the other as the arm arrives.

use std::collections::VecDeque;

/// One queued joint move.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Target (rad).
    pub target: Vec<f64>,
    /// Peak joint speed (rad/s).
    pub speed: f64,
    /// Joint acceleration (rad/s²).
    pub accel: f64,
}

/// The moves still to start after the current one, in order.
#[derive(Clone, Debug, Default)]
pub struct SegmentQueue(VecDeque<Segment>);

impl SegmentQueue {
    /// The queue becomes `segments`, in order (what was queued before is dropped).
    pub fn replace(&mut self, segments: Vec<Segment>) {
        self.0 = segments.into();
    }

    /// The next move, taken off the queue.
    pub fn take_next(&mut self) -> Option<Segment> {
        self.0.pop_front()
    }

    /// Whether moves are queued.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Drops the queued moves (a stop, a new command, the task's end).
    pub fn clear(&mut self) {
        self.0.clear();
    }
}

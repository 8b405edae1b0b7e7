//! Competition events (the lab's competition, reference §1.7): starting layouts per level
//! ([`layout`]), and the score computed from the simulator's final world state by the published
//! rules ([`score`]). The event scripts (scripts/events/*.lua) see only vision; `armlab event`
//! runs and scores them.

pub mod layout;
pub mod observed;
pub mod score;

use crate::config::pieces::CubeSize;
use crate::config::workcell::Workcell;
use crate::sim::shapes::Shape;
use crate::sim::world::Piece;

/// Why an event cannot be set up.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum EventError {
    /// No event of that name.
    #[error("no event {name}: say one of {known}")]
    Unknown {
        /// The name given.
        name: String,
        /// The events' names.
        known: String,
    },
    /// The event has no such level.
    #[error("{event} has levels 1–3, not {level}")]
    NoLevel {
        /// The event's name.
        event: &'static str,
        /// The level asked for.
        level: u32,
    },
    /// The starting layout could not be placed.
    #[error(transparent)]
    Layout(#[from] crate::sim::world::WorldError),
}

/// The events armlab can run and score.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// "To the sky" (2024-10/2025 E3): one tower of large blocks, as tall as possible.
    ToTheSky,
    /// "Sort 'n stack" (2024-10/2025 E1): sizes sorted into the negative half plane, stacked in
    /// rainbow order from level 2.
    SortNStack,
    /// "Pick 'n stack" (2024-02 E2): every block into stacks 3 high on the AprilTags.
    PickNStack,
    /// "Line 'em up" (2024-10/2025 E2): a line per size in rainbow order.
    LineEmUp,
    /// "Stack 'em high" (2024-02 E4): a rainbow stack per size, arches between small blocks at
    /// level 3.
    StackEmHigh,
}

/// A score and where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Score {
    /// Points.
    pub total: i64,
    /// (what, points) lines.
    pub breakdown: Vec<(String, i64)>,
}

impl From<Vec<(String, i64)>> for Score {
    fn from(breakdown: Vec<(String, i64)>) -> Score {
        Score {
            total: breakdown.iter().map(|(_, p)| p).sum(),
            breakdown,
        }
    }
}

impl Event {
    /// Every event.
    pub const ALL: [Event; 5] = [
        Event::ToTheSky,
        Event::SortNStack,
        Event::PickNStack,
        Event::LineEmUp,
        Event::StackEmHigh,
    ];

    /// The event called `name` (the script's file name).
    pub fn parse(name: &str) -> Result<Event, EventError> {
        Event::ALL
            .into_iter()
            .find(|e| e.script() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Event::ALL.iter().map(|e| e.script()).collect();
                EventError::Unknown {
                    name: name.to_string(),
                    known: names.join(", "),
                }
            })
    }

    /// Its script's name under scripts/events/.
    pub fn script(self) -> &'static str {
        match self {
            Event::ToTheSky => "to_the_sky",
            Event::SortNStack => "sort_n_stack",
            Event::PickNStack => "pick_n_stack",
            Event::LineEmUp => "line_em_up",
            Event::StackEmHigh => "stack_em_high",
        }
    }

    /// Time limit (s).
    pub fn time_limit(self) -> f64 {
        match self {
            Event::ToTheSky | Event::LineEmUp | Event::StackEmHigh => 600.0,
            Event::SortNStack => 180.0,
            Event::PickNStack => 120.0,
        }
    }

    /// The starting layout for `level` from `seed` in `cell` (its cubes, its tags kept
    /// clear).
    pub fn layout(self, level: u32, seed: u64, cell: &Workcell) -> Result<Vec<Piece>, EventError> {
        layout::layout(self, level, seed, cell)
    }

    /// The score of the final pieces by the published rules, in `cell` (its tags and cubes);
    /// `elapsed` is the station time the run took (s). The "click" penalty never applies:
    /// scripts do not click.
    pub fn score(self, cell: &Workcell, level: u32, pieces: &[Piece], elapsed: f64) -> Score {
        match self {
            Event::ToTheSky => score::to_the_sky(cell, pieces),
            Event::SortNStack => score::sort_n_stack(cell, level, pieces, elapsed),
            Event::PickNStack => score::pick_n_stack(cell, level, pieces, elapsed),
            Event::LineEmUp => score::line_em_up(cell, level, pieces),
            Event::StackEmHigh => score::stack_em_high(cell, level, pieces),
        }
    }

    /// The most points a run can get at `level` from the starting `layout` in `cell`; for To
    /// the sky, a tower of `tallest_reachable` blocks (or all of them, if fewer).
    pub fn full_marks(
        self,
        cell: &Workcell,
        level: u32,
        layout: &[Piece],
        tallest_reachable: usize,
    ) -> i64 {
        let cubes = |size: Option<CubeSize>| {
            layout
                .iter()
                .filter(|p| {
                    p.shape == Shape::Cube && size.is_none_or(|s| cell.cubes.class(p.size) == s)
                })
                .count() as i64
        };
        let n = cubes(None);
        let l3 = level == 3;
        match self {
            Event::ToTheSky => {
                let n = (tallest_reachable as i64).min(cubes(Some(CubeSize::Large)));
                30 * n.min(8) + 50 * (n - 8).max(0)
            }
            Event::SortNStack => 30 * n + 10 * level as i64 + if l3 { 90 } else { 0 },
            Event::PickNStack => 40 * n + 20 * level as i64,
            Event::LineEmUp => {
                let lines = if level == 1 { 1 } else { 2 };
                30 * n + 20 * lines + if l3 { 100 } else { 0 }
            }
            Event::StackEmHigh => {
                let stack = |m: i64| if m > 0 { 10 * m * (m + 1) / 2 + 40 } else { 0 };
                stack(cubes(Some(CubeSize::Large)))
                    + if level == 1 {
                        0
                    } else {
                        stack(cubes(Some(CubeSize::Small)))
                    }
                    + if l3 { 100 } else { 0 }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_ones_list_the_events() {
        for e in Event::ALL {
            assert_eq!(Event::parse(e.script()), Ok(e));
        }
        let e = Event::parse("free_throw").unwrap_err();
        assert!(
            e.to_string().contains("line_em_up") && e.to_string().contains("stack_em_high"),
            "{e}"
        );
    }

    #[test]
    fn full_marks_are_the_published_maxima() {
        let cell = crate::config::workcell::load_workcell("workcell").unwrap();
        let fm = |e: Event, l: u32| {
            let p = e.layout(l, 1, &cell).unwrap();
            e.full_marks(&cell, l, &p, 11)
        };
        // The events' totals in the rules: Sort 'n stack 300, Line 'em up 500, Stack 'em high
        // 600, Pick 'n stack 300 (each at level 3).
        assert_eq!(fm(Event::SortNStack, 1), 100);
        assert_eq!(fm(Event::SortNStack, 3), 300);
        assert_eq!(fm(Event::LineEmUp, 1), 200);
        assert_eq!(fm(Event::LineEmUp, 3), 500);
        assert_eq!(fm(Event::StackEmHigh, 1), 250);
        assert_eq!(fm(Event::StackEmHigh, 3), 600);
        assert_eq!(fm(Event::PickNStack, 3), 300);
        assert_eq!(
            fm(Event::ToTheSky, 1),
            30 * 8 + 50 * 3,
            "a tower of 11 of the 14"
        );
    }
}

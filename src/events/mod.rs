//! Competition events (the lab's competition, reference §1.7): starting layouts per level, and
//! the score computed from the simulator's final world state by the published rules. The event
//! scripts (scripts/events/*.lua) see only vision; `armlab event` runs and scores them.

use crate::sim::scenes::{SceneSpec, generate};
use crate::sim::shapes::Shape;
use crate::sim::world::Piece;

/// The events armlab can run and score.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// "To the sky" (2024-10/2025 E3): one tower of large blocks, as tall as possible.
    ToTheSky,
    /// "Sort 'n stack" (2024-10/2025 E1), level 1: three large blocks into the negative half.
    SortNStack,
    /// "Pick 'n stack" (2024-02 E2): every block into stacks 3 high on the AprilTags.
    PickNStack,
}

/// A score and where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Score {
    /// Points.
    pub total: i64,
    /// (what, points) lines.
    pub breakdown: Vec<(String, i64)>,
}

impl Event {
    /// The event called `name` (the script's file name).
    pub fn parse(name: &str) -> Result<Event, String> {
        match name {
            "to_the_sky" => Ok(Event::ToTheSky),
            "sort_n_stack" => Ok(Event::SortNStack),
            "pick_n_stack" => Ok(Event::PickNStack),
            "line_em_up" | "stack_em_high" => Err(format!(
                "the event {name} is not scored yet (implemented: to_the_sky, sort_n_stack level 1, pick_n_stack)"
            )),
            other => Err(format!(
                "no event {other}: say to_the_sky, sort_n_stack or pick_n_stack (line_em_up and stack_em_high are to come)"
            )),
        }
    }

    /// Its script's name under scripts/events/.
    pub fn script(self) -> &'static str {
        match self {
            Event::ToTheSky => "to_the_sky",
            Event::SortNStack => "sort_n_stack",
            Event::PickNStack => "pick_n_stack",
        }
    }

    /// Time limit (s).
    pub fn time_limit(self) -> f64 {
        match self {
            Event::ToTheSky => 600.0,
            Event::SortNStack => 180.0,
            Event::PickNStack => 120.0,
        }
    }

    /// The starting layout for `level` from `seed` (tags kept clear).
    pub fn layout(
        self,
        level: u32,
        seed: u64,
        keep_out: Vec<[f64; 2]>,
    ) -> Result<Vec<Piece>, String> {
        let all = vec!["red", "orange", "yellow", "green", "blue", "purple"];
        if self == Event::PickNStack {
            // L1: 3 large R, G, B; L2: 3 large and 3 small of random colours; L3: the same,
            // possibly stacked 2 high.
            let (spec, sizes) = match level {
                1 => (vec!["red", "green", "blue"], vec![38.0; 3]),
                2 | 3 => (all.clone(), vec![38.0, 38.0, 38.0, 25.0, 25.0, 25.0]),
                l => return Err(format!("pick_n_stack has levels 1–3, not {l}")),
            };
            let mut rng = <rand::rngs::SmallRng as rand::SeedableRng>::seed_from_u64(seed);
            let base = generate(
                &SceneSpec {
                    blocks: (sizes.len(), sizes.len()),
                    max_stack: if level == 3 { 2 } else { 1 },
                    sizes: vec![38.0],
                    keep_out: keep_out.clone(),
                    ..SceneSpec::default()
                },
                seed,
            )?;
            // The generator placed the right number of cubes (stacked at level 3); give them
            // the level's sizes (larger ones lower) and colours.
            let mut pieces = base;
            pieces.sort_by(|a, b| a.base[2].total_cmp(&b.base[2]));
            for (i, p) in pieces.iter_mut().enumerate() {
                p.size = sizes[i];
                let c = if level == 1 {
                    spec[i].to_string()
                } else {
                    spec[rand::Rng::random_range(&mut rng, 0..spec.len())].to_string()
                };
                p.rgb = crate::sim::world::colour_rgb(&c);
                p.colour = c;
            }
            return Ok(pieces);
        }
        let (blocks, sizes, colours): (usize, Vec<f64>, Vec<&str>) = match (self, level) {
            (Event::ToTheSky, _) => (12, vec![38.0], all),
            // Laid out above.
            (Event::PickNStack, _) => return Err("pick_n_stack is laid out above".into()),
            (Event::SortNStack, 1) => (3, vec![38.0], vec!["red", "green", "blue"]),
            (Event::SortNStack, l) => {
                return Err(format!(
                    "sort_n_stack level {l} is not scored yet (level 1 is)"
                ));
            }
        };
        let spec = SceneSpec {
            blocks: (blocks, blocks),
            max_stack: 1,
            distractors: 0,
            colours: colours.iter().map(|c| c.to_string()).collect(),
            sizes,
            keep_out,
            // Blocks start in the positive half plane (y > 0) for the sorting events; the tower
            // builder gets the whole reachable board.
            ..SceneSpec::default()
        };
        let mut pieces = generate(&spec, seed)?;
        if self == Event::SortNStack {
            for p in &mut pieces {
                p.base[1] = p.base[1].abs().max(90.0);
            }
        }
        Ok(pieces)
    }

    /// The score of the final world by the published rules; `elapsed` is the station time the
    /// run took (s). The "click" penalty never applies: scripts do not click.
    pub fn score(self, level: u32, pieces: &[Piece], elapsed: f64) -> Score {
        let mut breakdown = Vec::new();
        match self {
            Event::ToTheSky => {
                // The tallest stack: pieces whose centres line up within half a block.
                let mut best = 0usize;
                for p in pieces {
                    let n = pieces
                        .iter()
                        .filter(|q| {
                            q.shape == Shape::Cube
                                && (q.base[0] - p.base[0]).abs() < 19.0
                                && (q.base[1] - p.base[1]).abs() < 19.0
                        })
                        .count();
                    best = best.max(n);
                }
                // 2025-02 scoring: 30 for each of the first 8 blocks, then 50 each.
                let points = 30 * best.min(8) as i64 + 50 * best.saturating_sub(8) as i64;
                breakdown.push((format!("tower of {best} large blocks"), points));
            }
            Event::PickNStack => {
                // +40 for every block in a stack on an AprilTag (its centre within half a block
                // of the tag's), at most 3 high; +20 × level if everything is stacked in time.
                let tags = [
                    [100.0, 300.0],
                    [100.0, -300.0],
                    [400.0, 300.0],
                    [400.0, -300.0],
                ];
                let on_tag = pieces
                    .iter()
                    .filter(|p| {
                        p.base[2] < 3.0 * 38.0
                            && tags.iter().any(|t| {
                                (p.base[0] - t[0]).abs() < 12.5 && (p.base[1] - t[1]).abs() < 12.5
                            })
                    })
                    .count();
                breakdown.push((
                    format!("{on_tag} blocks stacked on the tags (+40 each)"),
                    40 * on_tag as i64,
                ));
                if on_tag == pieces.len() && elapsed <= self.time_limit() {
                    breakdown.push((
                        format!(
                            "finished in {elapsed:.0} s of {:.0} (+20 × level)",
                            self.time_limit()
                        ),
                        20 * level as i64,
                    ));
                }
            }
            Event::SortNStack => {
                let placed = pieces
                    .iter()
                    .filter(|p| p.base[1] < 0.0 && p.base[2] == 0.0)
                    .count();
                breakdown.push((
                    format!("{placed} blocks in the negative half plane (+30 each)"),
                    30 * placed as i64,
                ));
                if placed == pieces.len() && elapsed <= self.time_limit() {
                    breakdown.push((
                        format!(
                            "finished in {elapsed:.0} s of {:.0} (+10 × level)",
                            self.time_limit()
                        ),
                        10 * level as i64,
                    ));
                }
            }
        }
        Score {
            total: breakdown.iter().map(|(_, p)| p).sum(),
            breakdown,
        }
    }

    /// The most points a run can get at `level` (for "full marks" checks).
    pub fn full_marks(self, level: u32, pieces: usize, tallest_reachable: usize) -> i64 {
        match self {
            Event::ToTheSky => {
                let n = tallest_reachable.min(pieces);
                30 * n.min(8) as i64 + 50 * n.saturating_sub(8) as i64
            }
            Event::SortNStack => 30 * pieces as i64 + 10 * level as i64,
            Event::PickNStack => 40 * pieces as i64 + 20 * level as i64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(x: f64, y: f64, z: f64) -> Piece {
        Piece {
            id: 0,
            colour: "red".into(),
            rgb: [200, 30, 35],
            shape: Shape::Cube,
            size: 38.0,
            base: [x, y, z],
            yaw: 0.0,
        }
    }

    #[test]
    fn to_the_sky_counts_the_tallest_tower_by_the_2025_table() {
        let mut pieces: Vec<Piece> = (0..10).map(|k| cube(250.0, 0.0, 38.0 * k as f64)).collect();
        pieces.push(cube(100.0, 200.0, 0.0));
        let s = Event::ToTheSky.score(1, &pieces, 300.0);
        assert_eq!(s.total, 30 * 8 + 50 * 2);
    }

    #[test]
    fn sort_n_stack_level_1_scores_blocks_and_time() {
        let pieces = vec![
            cube(200.0, -100.0, 0.0),
            cube(250.0, -200.0, 0.0),
            cube(300.0, 50.0, 0.0),
        ];
        assert_eq!(Event::SortNStack.score(1, &pieces, 100.0).total, 60);
        let done = vec![
            cube(200.0, -100.0, 0.0),
            cube(250.0, -200.0, 0.0),
            cube(300.0, -50.0, 0.0),
        ];
        assert_eq!(Event::SortNStack.score(1, &done, 100.0).total, 100);
        assert_eq!(
            Event::SortNStack.score(1, &done, 200.0).total,
            90,
            "late: no time bonus"
        );
        let e = Event::parse("stack_em_high").unwrap_err();
        assert!(e.contains("not scored yet"), "{e}");
    }
}

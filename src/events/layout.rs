//! Starting layouts of the competition events, per level (reference §1.7): how many blocks of
//! which sizes and colours, whether they start stacked, and the distractors.

use super::Event;
use super::EventError;
use crate::config::pieces::{Colour, CubeSize, Cubes};
use crate::config::workcell::Workcell;
use crate::sim::scenes::{SceneSpec, generate};
use crate::sim::shapes::Shape;
use crate::sim::world::Piece;
use rand::rngs::SmallRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

/// What one level starts with.
struct Level {
    /// Sizes of the blocks, one per block.
    sizes: Vec<CubeSize>,
    /// Colours per size class: `Fixed` lists one per block, `Distinct` draws each class's
    /// colours from the rainbow without repeats (so a rainbow order is defined), `Random`
    /// draws with repeats.
    colours: Colours,
    /// Tallest starting stack.
    max_stack: usize,
    /// Distractors and their shapes.
    distractors: usize,
    distractor_shapes: Vec<Shape>,
    /// Blocks start at y ≥ this (mm): the positive half plane for the events that build in
    /// the negative one.
    min_y: f64,
}

enum Colours {
    Fixed(Vec<Colour>),
    Distinct,
    Random,
}

fn repeat(n: usize, size: CubeSize) -> Vec<CubeSize> {
    vec![size; n]
}

fn large(n: usize) -> Vec<CubeSize> {
    repeat(n, CubeSize::Large)
}

fn both_sizes(n: usize) -> Vec<CubeSize> {
    let mut v = large(n);
    v.extend(repeat(n, CubeSize::Small));
    v
}

/// The level's contents, or why there is no such level.
fn level_spec(event: Event, level: u32) -> Result<Level, EventError> {
    if !(1..=3).contains(&level) {
        return Err(EventError::NoLevel {
            event: event.script(),
            level,
        });
    }
    let rgb = || Colours::Fixed(vec![Colour::Red, Colour::Green, Colour::Blue]);
    let none = Vec::new;
    // The sorting, lining and stacking events build in the negative half plane; their blocks
    // start beyond y = 40 mm so the first stack or line has room.
    let positive = 40.0;
    Ok(match (event, level) {
        // More large blocks than the arm can stack (13), so the arm is the limit.
        (Event::ToTheSky, _) => Level {
            sizes: large(14),
            colours: Colours::Random,
            max_stack: 1,
            distractors: 0,
            distractor_shapes: none(),
            min_y: f64::NEG_INFINITY,
        },
        // 2024-10/2025 E1: L1 3 large R, G, B; L2 3 + 3, not stacked; L3 the same 6, possibly
        // stacked 2 high, plus distractors.
        (Event::SortNStack, 1) => Level {
            sizes: large(3),
            colours: rgb(),
            max_stack: 1,
            distractors: 0,
            distractor_shapes: none(),
            min_y: positive,
        },
        (Event::SortNStack, l) => Level {
            sizes: both_sizes(3),
            colours: Colours::Distinct,
            max_stack: if l == 3 { 2 } else { 1 },
            distractors: if l == 3 { 2 } else { 0 },
            distractor_shapes: all_distractors(),
            min_y: positive,
        },
        // 2024-02 E2: L1 3 large R, G, B; L2 3 + 3 random colours; L3 the same, stacked ≤ 2.
        (Event::PickNStack, 1) => Level {
            sizes: large(3),
            colours: rgb(),
            max_stack: 1,
            distractors: 0,
            distractor_shapes: none(),
            min_y: f64::NEG_INFINITY,
        },
        (Event::PickNStack, l) => Level {
            sizes: both_sizes(3),
            colours: Colours::Random,
            max_stack: if l == 3 { 2 } else { 1 },
            distractors: 0,
            distractor_shapes: none(),
            min_y: f64::NEG_INFINITY,
        },
        // 2024-10/2025 E2: L1 6 large; L2 6 large + 6 small stacked ≤ 2; L3 ≤ 3 with
        // distractors.
        (Event::LineEmUp, 1) => Level {
            sizes: large(6),
            colours: Colours::Distinct,
            max_stack: 1,
            distractors: 0,
            distractor_shapes: none(),
            min_y: positive,
        },
        (Event::LineEmUp, l) => Level {
            sizes: both_sizes(6),
            colours: Colours::Distinct,
            max_stack: l as usize,
            distractors: if l == 3 { 2 } else { 0 },
            distractor_shapes: all_distractors(),
            min_y: positive,
        },
        // 2024-02 E4: L1 large only; L2 a large and a small stack; L3 the small stack with
        // arch pieces alternating (and the large stack). The rules say nothing of the start:
        // not stacked, on the positive half (the stacks go up in the negative one) — the 12
        // blocks of L2/L3 start up to 2 high to fit there.
        (Event::StackEmHigh, 1) => Level {
            sizes: large(6),
            colours: Colours::Distinct,
            max_stack: 1,
            distractors: 0,
            distractor_shapes: none(),
            min_y: positive,
        },
        (Event::StackEmHigh, l) => Level {
            sizes: both_sizes(6),
            colours: Colours::Distinct,
            max_stack: 2,
            distractors: if l == 3 { 2 } else { 0 },
            distractor_shapes: vec![Shape::Arch],
            min_y: positive,
        },
    })
}

fn all_distractors() -> Vec<Shape> {
    vec![
        Shape::Cylinder,
        Shape::Semicircle,
        Shape::Wedge,
        Shape::Arch,
    ]
}

/// The starting layout of `event` at `level` from `seed` in `cell`, with its tags kept clear;
/// ids are left for the world to give.
pub fn layout(
    event: Event,
    level: u32,
    seed: u64,
    cell: &Workcell,
) -> Result<Vec<Piece>, EventError> {
    let l = level_spec(event, level)?;
    let n = l.sizes.len();
    let cubes = &cell.cubes;
    let spec = SceneSpec {
        blocks: (n, n),
        max_stack: l.max_stack,
        distractors: l.distractors,
        distractor_shapes: l.distractor_shapes.clone(),
        sizes: vec![cubes.large_mm],
        keep_out: cell.tags.iter().map(|t| t.centre).collect(),
        min_y: l.min_y,
        // The station's reach for a top-down grasp from the travel height ([events] reach:
        // 150–400 mm on the Lite 6), and room for the open jaws between stacks: the twelve
        // blocks of the big levels fit in one half.
        reach: cell.events_reach,
        min_x: cell.events_min_x,
        spacing: 75.0,
        // An arch is 76 mm long: distractors keep further off (the camera cannot split two
        // pieces that touch).
        distractor_room: 15.0,
        ..SceneSpec::of(cubes)
    };
    let mut pieces = generate(&spec, seed)?;
    let mut rng = SmallRng::seed_from_u64(seed ^ 0x5eed_c0de);
    // The generator placed n cubes (in stacks) and the distractors; give the cubes the level's
    // sizes, larger ones lower in each stack, and its colours.
    let (blocks, others): (Vec<Piece>, Vec<Piece>) =
        pieces.drain(..).partition(|p| p.shape == Shape::Cube);
    let mut sizes = l.sizes.clone();
    sizes.shuffle(&mut rng);
    let (mut blocks, others): (Vec<Piece>, Vec<Piece>) = (blocks, others);
    for (p, s) in blocks.iter_mut().zip(&sizes) {
        p.size = cubes.side(*s);
    }
    restack(&mut blocks);
    let colours = colours_for(&l.colours, &blocks, cubes, &mut rng);
    for (p, c) in blocks.iter_mut().zip(colours) {
        p.colour = c;
    }
    blocks.extend(others);
    Ok(blocks)
}

/// In each stack (pieces at one spot), the larger blocks go lower, each on the one below.
fn restack(cubes: &mut [Piece]) {
    let mut spots: Vec<[f64; 2]> = Vec::new();
    for p in cubes.iter() {
        let at = [p.base[0], p.base[1]];
        if !spots.iter().any(|s| same_spot(s, &at)) {
            spots.push(at);
        }
    }
    for spot in spots {
        let mut idx: Vec<usize> = (0..cubes.len())
            .filter(|i| same_spot(&spot, &[cubes[*i].base[0], cubes[*i].base[1]]))
            .collect();
        idx.sort_by(|a, b| cubes[*a].base[2].total_cmp(&cubes[*b].base[2]));
        let mut sizes: Vec<f64> = idx.iter().map(|i| cubes[*i].size).collect();
        sizes.sort_by(|a, b| b.total_cmp(a));
        let mut z = 0.0;
        for (i, s) in idx.iter().zip(sizes) {
            cubes[*i].size = s;
            cubes[*i].base[2] = z;
            z += s;
        }
    }
}

fn same_spot(a: &[f64; 2], b: &[f64; 2]) -> bool {
    (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6
}

/// One colour per cube, by the level's rule.
fn colours_for(rule: &Colours, blocks: &[Piece], cubes: &Cubes, rng: &mut SmallRng) -> Vec<Colour> {
    match rule {
        Colours::Fixed(list) => list.clone(),
        Colours::Random => blocks
            .iter()
            .map(|_| Colour::ALL[rng.random_range(0..Colour::ALL.len())])
            .collect(),
        Colours::Distinct => {
            // Each size class draws its colours from the rainbow without repeats.
            let mut per_size: Vec<(CubeSize, Vec<Colour>)> = Vec::new();
            blocks
                .iter()
                .map(|p| {
                    let class = cubes.class(p.size);
                    let k = match per_size.iter().position(|(s, _)| *s == class) {
                        Some(k) => k,
                        None => {
                            let mut c = Colour::ALL.to_vec();
                            c.shuffle(rng);
                            per_size.push((class, c));
                            per_size.len() - 1
                        }
                    };
                    // Six colours per class and at most six cubes of a class in any level.
                    per_size[k].1.pop().unwrap_or(Colour::Red)
                })
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell() -> Workcell {
        crate::config::workcell::load_workcell("workcell").unwrap()
    }

    #[test]
    fn every_level_of_every_event_lays_out_on_ten_seeds() {
        for event in Event::ALL {
            for level in 1..=3 {
                for seed in 1..=10 {
                    let p = layout(event, level, seed, &cell())
                        .unwrap_or_else(|e| panic!("{event:?} L{level} seed {seed}: {e}"));
                    let spec = level_spec(event, level).unwrap();
                    let cubes: Vec<&Piece> = p.iter().filter(|p| p.shape == Shape::Cube).collect();
                    assert_eq!(cubes.len(), spec.sizes.len());
                    assert_eq!(p.len() - cubes.len(), spec.distractors);
                    for c in &cubes {
                        assert!(c.base[1] >= spec.min_y, "{event:?} {c:?}");
                        // Nothing larger on something smaller.
                        if c.base[2] > 0.0 {
                            let under = cubes
                                .iter()
                                .find(|u| {
                                    same_spot(&[u.base[0], u.base[1]], &[c.base[0], c.base[1]])
                                        && (u.base[2] + u.size - c.base[2]).abs() < 1e-9
                                })
                                .expect("a stacked block stands on one");
                            assert!(under.size >= c.size);
                        }
                    }
                    if matches!(spec.colours, Colours::Distinct) {
                        for size in CubeSize::ALL {
                            let side = cell().cubes.side(size);
                            let mut cs: Vec<Colour> = cubes
                                .iter()
                                .filter(|c| c.size == side)
                                .map(|c| c.colour)
                                .collect();
                            let n = cs.len();
                            cs.sort();
                            cs.dedup();
                            assert_eq!(cs.len(), n, "{event:?} L{level}: distinct colours");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn a_level_that_does_not_exist_is_named() {
        let e = layout(Event::LineEmUp, 4, 1, &cell()).unwrap_err();
        assert!(e.to_string().contains("levels 1–3, not 4"), "{e}");
    }
}

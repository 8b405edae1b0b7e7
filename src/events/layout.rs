//! Starting layouts of the competition events, per level (reference §1.7): how many blocks of
//! which sizes and colours, whether they start stacked, and the distractors.

use super::{Event, RAINBOW};
use crate::sim::scenes::{SceneSpec, generate};
use crate::sim::shapes::Shape;
use crate::sim::world::{Piece, colour_rgb};
use rand::rngs::SmallRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

/// What one level starts with.
struct Level {
    /// Sizes of the blocks (mm), one per block.
    sizes: Vec<f64>,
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
    Fixed(Vec<&'static str>),
    Distinct,
    Random,
}

fn repeat(n: usize, size: f64) -> Vec<f64> {
    vec![size; n]
}

fn both_sizes(n: usize) -> Vec<f64> {
    let mut v = repeat(n, 38.0);
    v.extend(repeat(n, 25.0));
    v
}

/// The level's contents, or why there is no such level.
fn level_spec(event: Event, level: u32) -> Result<Level, String> {
    if !(1..=3).contains(&level) {
        return Err(format!("{} has levels 1–3, not {level}", event.script()));
    }
    let rgb = || Colours::Fixed(vec!["red", "green", "blue"]);
    let none = Vec::new;
    // The sorting, lining and stacking events build in the negative half plane; their blocks
    // start beyond y = 40 mm so the first stack or line has room.
    let positive = 40.0;
    Ok(match (event, level) {
        // More large blocks than the arm can stack (13), so the arm is the limit.
        (Event::ToTheSky, _) => Level {
            sizes: repeat(14, 38.0),
            colours: Colours::Random,
            max_stack: 1,
            distractors: 0,
            distractor_shapes: none(),
            min_y: f64::NEG_INFINITY,
        },
        // 2024-10/2025 E1: L1 3 large R, G, B; L2 3 + 3, not stacked; L3 the same 6, possibly
        // stacked 2 high, plus distractors.
        (Event::SortNStack, 1) => Level {
            sizes: repeat(3, 38.0),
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
            sizes: repeat(3, 38.0),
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
            sizes: repeat(6, 38.0),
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
            sizes: repeat(6, 38.0),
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

/// The starting layout of `event` at `level` from `seed`, with the tags (`keep_out`) kept
/// clear; ids are left for the world to give.
pub fn layout(
    event: Event,
    level: u32,
    seed: u64,
    keep_out: Vec<[f64; 2]>,
) -> Result<Vec<Piece>, String> {
    let l = level_spec(event, level)?;
    let n = l.sizes.len();
    let spec = SceneSpec {
        blocks: (n, n),
        max_stack: l.max_stack,
        distractors: l.distractors,
        distractor_shapes: l.distractor_shapes.clone(),
        sizes: vec![38.0],
        keep_out,
        min_y: l.min_y,
        // The whole reach of a top-down grasp (150–400 mm from the base), and room for the
        // open jaws between stacks: the twelve blocks of the big levels fit in one half.
        reach: (150.0, 400.0),
        spacing: 75.0,
        // An arch is 76 mm long: distractors keep further off (the camera cannot split two
        // pieces that touch).
        distractor_room: 15.0,
        ..SceneSpec::default()
    };
    let mut pieces = generate(&spec, seed)?;
    let mut rng = SmallRng::seed_from_u64(seed ^ 0x5eed_c0de);
    // The generator placed n cubes (in stacks) and the distractors; give the cubes the level's
    // sizes, larger ones lower in each stack, and its colours.
    let (mut cubes, others): (Vec<Piece>, Vec<Piece>) =
        pieces.drain(..).partition(|p| p.shape == Shape::Cube);
    let mut sizes = l.sizes.clone();
    sizes.shuffle(&mut rng);
    for (p, s) in cubes.iter_mut().zip(&sizes) {
        p.size = *s;
    }
    restack(&mut cubes);
    let colours = colours_for(&l.colours, &cubes, &mut rng);
    for (p, c) in cubes.iter_mut().zip(colours) {
        p.rgb = colour_rgb(&c);
        p.colour = c;
    }
    cubes.extend(others);
    Ok(cubes)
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
fn colours_for(rule: &Colours, cubes: &[Piece], rng: &mut SmallRng) -> Vec<String> {
    match rule {
        Colours::Fixed(list) => list.iter().map(|c| c.to_string()).collect(),
        Colours::Random => cubes
            .iter()
            .map(|_| RAINBOW[rng.random_range(0..RAINBOW.len())].to_string())
            .collect(),
        Colours::Distinct => {
            // Each size class draws its colours from the rainbow without repeats.
            let mut per_size: Vec<(f64, Vec<&str>)> = Vec::new();
            cubes
                .iter()
                .map(|p| {
                    let k = match per_size.iter().position(|(s, _)| *s == p.size) {
                        Some(k) => k,
                        None => {
                            let mut c = RAINBOW.to_vec();
                            c.shuffle(rng);
                            per_size.push((p.size, c));
                            per_size.len() - 1
                        }
                    };
                    per_size[k].1.pop().unwrap_or("red").to_string()
                })
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tags() -> Vec<[f64; 2]> {
        vec![
            [100.0, 300.0],
            [100.0, -300.0],
            [400.0, 300.0],
            [400.0, -300.0],
        ]
    }

    #[test]
    fn every_level_of_every_event_lays_out_on_ten_seeds() {
        for event in Event::ALL {
            for level in 1..=3 {
                for seed in 1..=10 {
                    let p = layout(event, level, seed, tags())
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
                        for size in [25.0, 38.0] {
                            let mut cs: Vec<&str> = cubes
                                .iter()
                                .filter(|c| c.size == size)
                                .map(|c| c.colour.as_str())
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
        let e = layout(Event::LineEmUp, 4, 1, tags()).unwrap_err();
        assert!(e.contains("levels 1–3, not 4"), "{e}");
    }
}

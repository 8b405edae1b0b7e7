//! Random starting layouts: blocks of the six colours and two sizes, some stacked, some
//! distractor shapes, none overlapping, all where the arm can reach them with a top-down grasp
//! and the jaws have room, reproducible from a seed.

use super::shapes::Shape;
use super::world::Piece;
use crate::config::pieces::{Colour, Cubes};
use rand::{Rng, SeedableRng};

/// What a random scene holds.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSpec {
    /// Fewest and most blocks (cubes), stacked ones included.
    pub blocks: (usize, usize),
    /// Tallest stack (1 = nothing stacked).
    pub max_stack: usize,
    /// Distractor pieces (not cubes) besides the blocks.
    pub distractors: usize,
    /// Colours to draw from.
    pub colours: Vec<Colour>,
    /// Sizes to draw from (mm).
    pub sizes: Vec<f64>,
    /// The characteristic size of a distractor (mm; the shapes scale with it): the large cube's
    /// side, as the lab's distractor pieces match the large blocks.
    pub distractor_size: f64,
    /// Where pieces may stand: distance from the arm's base (mm) …
    pub reach: (f64, f64),
    /// … and the smallest x (mm), to stay in front of the base.
    pub min_x: f64,
    /// Smallest distance between two stacks' centres (mm): room for the open jaws.
    pub spacing: f64,
    /// Points pieces keep `spacing` away from (the tags).
    pub keep_out: Vec<[f64; 2]>,
    /// Smallest y of a stack's centre (mm): the events start their blocks in the positive half
    /// plane and build in the negative one.
    pub min_y: f64,
    /// The shapes distractors are drawn from.
    pub distractor_shapes: Vec<Shape>,
    /// Extra distance a distractor keeps from the other pieces (mm; some are longer than a
    /// block).
    pub distractor_room: f64,
}

impl SceneSpec {
    /// Six to twelve single blocks of every colour and both of the workcell's cube sizes.
    pub fn of(cubes: &Cubes) -> Self {
        SceneSpec {
            blocks: (6, 12),
            max_stack: 1,
            distractors: 0,
            colours: Colour::ALL.to_vec(),
            sizes: vec![cubes.large_mm, cubes.small_mm],
            distractor_size: cubes.large_mm,
            reach: (170.0, 360.0),
            min_x: 40.0,
            spacing: 80.0,
            keep_out: Vec::new(),
            min_y: f64::NEG_INFINITY,
            distractor_shapes: vec![
                Shape::Cylinder,
                Shape::Semicircle,
                Shape::Wedge,
                Shape::Arch,
            ],
            distractor_room: 0.0,
        }
    }
}

/// A random layout for `spec` from `seed`; ids are left for [`super::world::World::spawn`].
pub fn generate(spec: &SceneSpec, seed: u64) -> Result<Vec<Piece>, crate::sim::world::WorldError> {
    if spec.colours.is_empty() || spec.sizes.is_empty() {
        return Err(crate::sim::world::WorldError::Refused(
            "a random scene needs at least one colour and one size".into(),
        ));
    }
    if spec.blocks.0 > spec.blocks.1 {
        return Err(crate::sim::world::WorldError::Refused(format!(
            "blocks ({}, {}): the fewest must not exceed the most",
            spec.blocks.0, spec.blocks.1
        )));
    }
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    let n_blocks = rng.random_range(spec.blocks.0..=spec.blocks.1);
    // Split the blocks into stacks of 1..=max_stack.
    let mut stacks: Vec<usize> = Vec::new();
    let mut left = n_blocks;
    while left > 0 {
        let h = rng.random_range(1..=spec.max_stack.max(1)).min(left);
        stacks.push(h);
        left -= h;
    }
    let places = stacks.len() + spec.distractors;
    let mut spots: Vec<[f64; 2]> = Vec::new();
    let mut tries = 0;
    while spots.len() < places {
        tries += 1;
        // Random sequential placement can paint itself into a corner: start over now and then.
        if tries % 2_000 == 0 {
            spots.clear();
        }
        if tries > 100_000 {
            return Err(crate::sim::world::WorldError::Refused(format!(
                "cannot place {places} stacks {:.0} mm apart between {:.0} and {:.0} mm from the base: ask for fewer",
                spec.spacing, spec.reach.0, spec.reach.1
            )));
        }
        let r = rng.random_range(spec.reach.0..spec.reach.1);
        let a = rng.random_range(-std::f64::consts::FRAC_PI_2..std::f64::consts::FRAC_PI_2);
        let p = [r * a.cos(), r * a.sin()];
        // The spots after the stacks' are the distractors'.
        let need = if spots.len() >= stacks.len() {
            spec.spacing + spec.distractor_room
        } else {
            spec.spacing
        };
        let far = |q: &[f64; 2]| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() >= need;
        if p[0] >= spec.min_x
            && p[1] >= spec.min_y
            && spots.iter().all(far)
            && spec.keep_out.iter().all(far)
        {
            spots.push(p);
        }
    }
    let colour =
        |rng: &mut rand::rngs::SmallRng| spec.colours[rng.random_range(0..spec.colours.len())];
    let mut pieces = Vec::new();
    for (h, spot) in stacks.iter().zip(&spots) {
        let yaw = rng.random_range(0.0..std::f64::consts::FRAC_PI_2);
        let mut z = 0.0;
        let mut below = f64::INFINITY;
        for _ in 0..*h {
            // Nothing larger stands on something smaller.
            let fits: Vec<f64> = spec.sizes.iter().copied().filter(|s| *s <= below).collect();
            let size = fits[rng.random_range(0..fits.len())];
            let c = colour(&mut rng);
            pieces.push(Piece {
                id: 0,
                colour: c,
                shape: Shape::Cube,
                size,
                base: [spot[0], spot[1], z],
                yaw: yaw + rng.random_range(-0.03..0.03),
            });
            z += size;
            below = size;
        }
    }
    if spec.distractors > 0 && spec.distractor_shapes.is_empty() {
        return Err(crate::sim::world::WorldError::Refused(
            "distractors need at least one shape to be drawn from".into(),
        ));
    }
    let others = &spec.distractor_shapes;
    for spot in spots.iter().skip(stacks.len()) {
        let c = colour(&mut rng);
        pieces.push(Piece {
            id: 0,
            colour: c,
            shape: others[rng.random_range(0..others.len())],
            size: spec.distractor_size,
            base: [spot[0], spot[1], 0.0],
            yaw: rng.random_range(0.0..std::f64::consts::PI),
        });
    }
    Ok(pieces)
}

/// Rows of touching blocks, as Line 'em up builds them and students leave them: one row of
/// each length 2–6, `gap_mm` between neighbours, each row of one size, most of one colour (the
/// hard case: nothing but their shape tells them apart) and one of two alternating colours;
/// each row along a random direction, its blocks staggered up to 2 mm across it and, where
/// the gap leaves room, turned up to 0.8 × gap / side rad. Rows keep 10 mm apart and 60 mm
/// from `keep_out` (the tags), between 150 and 390 mm from the base.
pub fn touching_rows(
    cubes: &Cubes,
    gap_mm: f64,
    keep_out: &[[f64; 2]],
    seed: u64,
) -> Result<Vec<Piece>, crate::sim::world::WorldError> {
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    let mut pieces: Vec<Piece> = Vec::new();
    for (n, row) in (2..=6usize).enumerate() {
        let mut placed = false;
        for _ in 0..5_000 {
            let side = if rng.random_bool(0.5) {
                cubes.large_mm
            } else {
                cubes.small_mm
            };
            let dir = rng.random_range(0.0..std::f64::consts::PI);
            let (r, a) = (
                rng.random_range(150.0..390.0),
                rng.random_range(-1.2..1.2f64),
            );
            let centre = [r * a.cos(), r * a.sin()];
            let first = rng.random_range(0..Colour::ALL.len());
            let second = (first + 1 + rng.random_range(0..Colour::ALL.len() - 1)) % 6;
            let mixed = n == 4;
            let turn = 0.8 * gap_mm / side;
            let (u, v) = ([dir.cos(), dir.sin()], [-dir.sin(), dir.cos()]);
            let row_pieces: Vec<Piece> = (0..row)
                .map(|i| {
                    let along = (i as f64 - (row as f64 - 1.0) / 2.0) * (side + gap_mm);
                    let across = rng.random_range(-2.0..2.0);
                    let colour = Colour::ALL[if mixed && i % 2 == 1 { second } else { first }];
                    let yaw = dir
                        + if turn > 0.0 {
                            rng.random_range(-turn..turn)
                        } else {
                            0.0
                        };
                    Piece::cube(
                        colour,
                        side,
                        [
                            centre[0] + along * u[0] + across * v[0],
                            centre[1] + along * u[1] + across * v[1],
                            0.0,
                        ],
                        yaw,
                    )
                })
                .collect();
            let clear = row_pieces.iter().all(|p| {
                let reach = p.base[0].hypot(p.base[1]);
                let room = |q: &Piece| {
                    (p.base[0] - q.base[0]).hypot(p.base[1] - q.base[1])
                        > (p.size + q.size) * std::f64::consts::FRAC_1_SQRT_2 + 10.0
                };
                (150.0..390.0).contains(&reach)
                    && p.base[0] > 60.0
                    && keep_out
                        .iter()
                        .all(|t| (p.base[0] - t[0]).hypot(p.base[1] - t[1]) > 60.0)
                    && pieces.iter().all(room)
            });
            if clear {
                pieces.extend(row_pieces);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(crate::sim::world::WorldError::Refused(format!(
                "no room for a row of {row} touching blocks beside the others"
            )));
        }
    }
    Ok(pieces)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lab() -> SceneSpec {
        SceneSpec::of(&Cubes::new(38.0, 25.0).unwrap())
    }

    #[test]
    fn scenes_are_reproducible_apart_and_in_reach() {
        let spec = SceneSpec {
            max_stack: 3,
            distractors: 2,
            ..lab()
        };
        let a = generate(&spec, 7).unwrap();
        assert_eq!(a, generate(&spec, 7).unwrap());
        assert_ne!(a, generate(&spec, 8).unwrap());
        let cubes = a.iter().filter(|p| p.shape == Shape::Cube).count();
        assert!((6..=12).contains(&cubes));
        assert_eq!(a.len() - cubes, 2);
        for p in &a {
            let r = (p.base[0].powi(2) + p.base[1].powi(2)).sqrt();
            assert!((170.0..360.0).contains(&r) && p.base[0] >= 40.0, "{p:?}");
            for q in &a {
                let d = ((p.base[0] - q.base[0]).powi(2) + (p.base[1] - q.base[1]).powi(2)).sqrt();
                assert!(!(1e-9..80.0).contains(&d), "stacks apart: {d}");
                if d < 1e-9 && q.base[2] > p.base[2] {
                    assert!(q.size <= p.size, "nothing larger on smaller");
                }
            }
        }
    }

    #[test]
    fn an_impossible_scene_says_so() {
        let spec = SceneSpec {
            blocks: (40, 40),
            ..lab()
        };
        let e = generate(&spec, 1).unwrap_err();
        assert!(e.to_string().contains("ask for fewer"), "{e}");
    }
}

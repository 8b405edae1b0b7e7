//! Where stacks of the workcell's cubes end: how many cubes stand under a top, and whether a
//! top the size of a cube stands where any stack of them ends.

use crate::config::pieces::Cubes;

/// The stack of the workcell's cubes (how many large, how many small) whose height best
/// explains `h` (mm), the fewest cubes on a tie.
pub(super) fn nearest_stack(cubes: &Cubes, h: f64) -> (u32, u32) {
    let mut best = (f64::INFINITY, (0u32, 0u32));
    for large in 0..8u32 {
        for small in 0..8u32 {
            let err = (h - stack_height(cubes, (large, small))).abs();
            let n = large + small;
            if err < best.0 - 1e-9 || ((err - best.0).abs() < 1e-9 && n < best.1.0 + best.1.1) {
                best = (err, (large, small));
            }
        }
    }
    best.1
}

/// The height of `large` and `small` cubes stacked (mm).
pub(super) fn stack_height(cubes: &Cubes, (large, small): (u32, u32)) -> f64 {
    cubes.large_mm * large as f64 + cubes.small_mm * small as f64
}

/// The number of cubes whose stacked height best explains `h` (mm).
pub(super) fn blocks_under(cubes: &Cubes, h: f64) -> u32 {
    let (large, small) = nearest_stack(cubes, h);
    large + small
}

/// How far a block's top may be from the height of a stack of whole cubes (mm): a face's level
/// is a statistic over hundreds of depths, within 1 mm of the truth on every cell of the
/// perception sweep (σ to 4x, every edge and light model: `eval-blocks --sweep`, column "top"),
/// and real cubes are cut to about ±0.5 mm; a 25 mm bar standing 60 mm tall is 3 mm from the
/// nearest stack (a small cube on a large, 63 mm).
const STACK_TOLERANCE_MM: f64 = 2.0;

/// Why a face the size of a cube of `side` (mm) at `level` (mm above the board) is not a
/// block's top: no stack of the workcell's cubes ends there.
pub(super) fn off_stack(cubes: &Cubes, level: f64, side: f64) -> Option<String> {
    let under = stack_height(cubes, nearest_stack(cubes, level - side));
    let off = level - side - under;
    (off.abs() > STACK_TOLERANCE_MM).then(|| {
        format!(
            "its top is {level:.1} mm above the board, {:.1} mm from where a {side:.0} mm cube on a stack of {} and {} mm cubes ends (the nearest, {:.0} mm): not a block (a taller piece?)",
            off.abs(),
            cubes.small_mm,
            cubes.large_mm,
            side + under
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_top_off_every_stack_of_cubes_is_not_a_block() {
        let lab = Cubes::new(38.0, 25.0).unwrap();
        for (level, side) in [
            (25.0, 25.0),
            (24.0, 25.0),
            (38.3, 38.0),
            (50.0, 25.0),
            (63.5, 25.0),
            (63.0, 38.0),
            (76.0, 38.0),
            (88.0, 25.0),
            (114.0, 38.0),
        ] {
            assert_eq!(off_stack(&lab, level, side), None, "{side} mm at {level}");
        }
        let why = off_stack(&lab, 60.0, 25.0).unwrap();
        assert!(
            why.contains("60.0 mm above the board, 3.0 mm from") && why.contains("nearest, 63 mm"),
            "{why}"
        );
        assert!(off_stack(&lab, 44.0, 38.0).is_some());
        assert_eq!(nearest_stack(&lab, 63.0), (1, 1));
        assert_eq!(nearest_stack(&lab, 50.2), (0, 2));
    }
}

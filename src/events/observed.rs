//! The pieces a camera observed, as scoring takes them: a real station has no simulator to ask,
//! so `armlab event` also scores what block detection sees at the end, and the two scores are
//! printed side by side.
//!
//! From a detection: a cube of its size class (the workcell's side for it), its top face at the
//! measured height, so its base is a side lower. A block under another is seen from above only
//! by the strip of side face the camera catches, which is not evidence enough of its colour or
//! even of its being there (a covered "face" is as often a side wall): covered detections are
//! left out and counted, so a stack scores its top block only and the camera's score is never
//! more than the truth. A
//! distractor becomes a non-cube whose kind is read from its footprint: about twice as long as
//! wide is an arch (the only shape a rule asks for by name), anything else a cylinder (scoring
//! only asks that it is not a cube). Detections of unknown colour, and pieces partly hidden by
//! the arm, are left out and counted.
//! Measured heights carry the camera's noise, so a piece whose base comes within
//! [`SNAP_MM`] of the board or of the top of a piece under its centre is set on it: scoring
//! chains stacks by exact contact.

use crate::config::pieces::{Colour, CubeSize, Cubes};
use crate::sim::shapes::Shape;
use crate::sim::world::Piece;
use crate::vision::blocks::BlockDetection;

/// What came of turning detections into pieces.
#[derive(Clone, Debug, PartialEq)]
pub struct Observed {
    /// The pieces, ids 1, 2, … in detection order.
    pub pieces: Vec<Piece>,
    /// Detections left out, with why.
    pub skipped: Vec<String>,
}

/// An arch's footprint is `2 size × size`: a piece at least this much longer than wide is one.
const ARCH_ASPECT: f64 = 1.6;

/// How far a measured base may be from the board or from the top of the piece under it and
/// still stand on it (mm): the depth noise of a real camera at 1 m.
pub const SNAP_MM: f64 = 6.0;

/// The pieces `detections` describe, in a workcell with `cubes`.
pub fn pieces_from(detections: &[BlockDetection], cubes: &Cubes) -> Observed {
    let mut pieces = Vec::new();
    let mut skipped = Vec::new();
    for d in detections {
        if d.occluded {
            skipped.push(format!(
                "a piece at ({:.0}, {:.0}) partly hidden by the arm (not counted: park the arm with motion.clear_view() before the end)",
                d.centre[0], d.centre[1]
            ));
            continue;
        }
        if d.covered {
            skipped.push(format!(
                "a covered face at ({:.0}, {:.0}, {:.0}) (under another piece: not counted)",
                d.centre[0], d.centre[1], d.centre[2]
            ));
            continue;
        }
        let Ok(colour) = Colour::parse(&d.colour) else {
            skipped.push(format!(
                "a piece at ({:.0}, {:.0}) of no known colour ({})",
                d.centre[0], d.centre[1], d.colour
            ));
            continue;
        };
        let (shape, size) = match (&d.distractor, CubeSize::parse(&d.size)) {
            (None, Ok(class)) => (Shape::Cube, cubes.side(class)),
            (None, Err(_)) => {
                skipped.push(format!(
                    "the {colour} piece at ({:.0}, {:.0}): no size class",
                    d.centre[0], d.centre[1]
                ));
                continue;
            }
            (Some(_), _) => {
                let (long, short) = (d.sides[0].max(d.sides[1]), d.sides[0].min(d.sides[1]));
                if short > 0.0 && long / short >= ARCH_ASPECT {
                    (Shape::Arch, short)
                } else {
                    (Shape::Cylinder, long.max(short))
                }
            }
        };
        let height = shape.extents(size)[2];
        pieces.push(Piece {
            id: pieces.len() as u32 + 1,
            colour,
            shape,
            size,
            base: [d.centre[0], d.centre[1], (d.centre[2] - height).max(0.0)],
            yaw: if shape == Shape::Arch {
                d.long_yaw
            } else {
                d.yaw
            },
        });
    }
    settle(&mut pieces, cubes);
    Observed { pieces, skipped }
}

/// Sets each piece, lowest first, on the board or on the piece under its centre when its
/// measured base is within [`SNAP_MM`] of it.
fn settle(pieces: &mut [Piece], cubes: &Cubes) {
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by(|a, b| pieces[*a].base[2].total_cmp(&pieces[*b].base[2]));
    let near = cubes.small_mm / 2.0;
    for (k, &i) in order.iter().enumerate() {
        let p = &pieces[i];
        let support = order[..k]
            .iter()
            .map(|&j| &pieces[j])
            .filter(|q| (q.base[0] - p.base[0]).hypot(q.base[1] - p.base[1]) < near)
            .map(|q| q.top())
            .filter(|top| (top - p.base[2]).abs() <= SNAP_MM)
            .max_by(f64::total_cmp);
        let z = match support {
            Some(top) => top,
            None if p.base[2] <= SNAP_MM => 0.0,
            None => p.base[2],
        };
        pieces[i].base[2] = z;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(colour: &str, size: &str, x: f64, top: f64) -> BlockDetection {
        BlockDetection {
            colour: colour.into(),
            confidence: 0.9,
            size: size.into(),
            sides: [38.2, 37.9],
            centre: [x, -100.0, top],
            yaw: 0.1,
            long_yaw: 0.1,
            level: 0,
            grabbable: true,
            why: None,
            covered: false,
            distractor: None,
            outline_px: Vec::new(),
            occluded: false,
            hidden: 0.0,
        }
    }

    #[test]
    fn detections_become_cubes_of_the_workcell_sides_standing_under_their_tops() {
        let cubes = Cubes::new(38.0, 25.0).unwrap();
        let mut arch = seen("blue", "", 300.0, 38.0);
        arch.sides = [76.5, 38.1];
        arch.distractor = Some("not square".into());
        let o = pieces_from(
            &[
                seen("red", "large", 200.0, 38.4),
                seen("green", "small", 200.0, 63.0),
                arch,
                seen("unknown", "large", 100.0, 38.0),
                BlockDetection {
                    covered: true,
                    ..seen("blue", "large", 200.0, 20.0)
                },
            ],
            &cubes,
        );
        assert_eq!(o.pieces.len(), 3, "{o:?}");
        assert_eq!((o.pieces[0].size, o.pieces[0].shape), (38.0, Shape::Cube));
        assert_eq!(o.pieces[0].base[2], 0.0, "on the board");
        assert_eq!(
            o.pieces[1].base[2], 38.0,
            "the small one stands on the large"
        );
        assert_eq!(o.pieces[2].shape, Shape::Arch);
        assert_eq!(o.skipped.len(), 2);
        assert!(o.skipped[0].contains("unknown"), "{:?}", o.skipped);
        assert!(o.skipped[1].contains("covered"), "{:?}", o.skipped);
    }
}

//! Scores of the competition events from the final world, by the published rules (reference
//! §1.7), with a line of breakdown per rule. Where the rules leave a measure open, the choice is
//! named here: a stack is a column of pieces each resting on the one below with its centre
//! within half a small cube's side of it; a line is the most blocks of one size whose
//! centres lie within 30 mm of a straight line.

use super::{Event, Score};
use crate::config::pieces::{CubeSize, Cubes};
use crate::config::workcell::Workcell;
use crate::sim::shapes::Shape;
use crate::sim::world::Piece;

/// "Sort 'n stack": small blocks go on the arm's side of x = 250 mm (the middle of the board
/// between the tags; the rules' "left"), large ones beyond it ("right").
pub const SORT_SPLIT_X: f64 = 250.0;
/// A line's blocks have their centres within this of it (mm).
const LINE_MM: f64 = 30.0;
/// A line is shorter than this, end face to end face (mm).
const LINE_LENGTH_MM: f64 = 300.0;
/// The size class of a cube by the workcell's cube sides; None for other shapes.
fn class(cubes: &Cubes, p: &Piece) -> Option<CubeSize> {
    (p.shape == Shape::Cube).then(|| cubes.class(p.size))
}

/// How far a piece's centre may be off the one it stands on, or a stack's off a tag, and
/// still count (mm): half a small cube.
fn off_centre(cubes: &Cubes) -> f64 {
    cubes.small_mm / 2.0
}

/// The stacks: columns of pieces, each resting on the one below (bottom first).
fn columns<'a>(cubes: &Cubes, pieces: &'a [Piece]) -> Vec<Vec<&'a Piece>> {
    let near = off_centre(cubes);
    let mut order: Vec<&Piece> = pieces.iter().collect();
    order.sort_by(|a, b| a.base[2].total_cmp(&b.base[2]));
    let mut cols: Vec<Vec<&Piece>> = Vec::new();
    for p in order {
        let on = cols.iter_mut().find(|c| {
            c.last().is_some_and(|t| {
                (t.top() - p.base[2]).abs() < 1.0
                    && (t.base[0] - p.base[0]).hypot(t.base[1] - p.base[1]) < near
            })
        });
        match on {
            Some(c) => c.push(p),
            None => cols.push(vec![p]),
        }
    }
    cols
}

/// Points of the time bonus if `done` and within the limit.
fn time_bonus(
    breakdown: &mut Vec<(String, i64)>,
    event: Event,
    done: bool,
    elapsed: f64,
    points: i64,
) {
    if done && elapsed <= event.time_limit() {
        breakdown.push((
            format!("finished in {elapsed:.0} s of {:.0}", event.time_limit()),
            points,
        ));
    }
}

/// The distractors (pieces that are not cubes).
fn distractors(pieces: &[Piece]) -> Vec<&Piece> {
    pieces.iter().filter(|p| p.shape != Shape::Cube).collect()
}

pub(super) fn to_the_sky(cell: &Workcell, pieces: &[Piece]) -> Score {
    let cubes = &cell.cubes;
    // The tallest column of large blocks.
    let best = columns(cubes, pieces)
        .iter()
        .map(|c| {
            c.iter()
                .filter(|p| class(cubes, p) == Some(CubeSize::Large))
                .count()
        })
        .max()
        .unwrap_or(0);
    // 2025-02 scoring: 30 for each of the first 8 blocks, then 50 each.
    let points = 30 * best.min(8) as i64 + 50 * best.saturating_sub(8) as i64;
    Score::from(vec![(format!("tower of {best} large blocks"), points)])
}

pub(super) fn pick_n_stack(cell: &Workcell, level: u32, pieces: &[Piece], elapsed: f64) -> Score {
    // +40 for every block in a stack on an AprilTag of the workcell (the stack's bottom within
    // half a small block of the tag's centre), at most 3 high; +20 × level if everything is
    // stacked in time.
    let near = off_centre(&cell.cubes);
    let mut on_tag = 0;
    for c in columns(&cell.cubes, pieces) {
        if cell.tags.iter().any(|t| {
            (c[0].base[0] - t.centre[0]).abs() < near && (c[0].base[1] - t.centre[1]).abs() < near
        }) {
            on_tag += c.len().min(3);
        }
    }
    let mut b = vec![(
        format!("{on_tag} blocks stacked on the tags (+40 each)"),
        40 * on_tag as i64,
    )];
    time_bonus(
        &mut b,
        Event::PickNStack,
        on_tag == pieces.len(),
        elapsed,
        20 * level as i64,
    );
    Score::from(b)
}

pub(super) fn sort_n_stack(cell: &Workcell, level: u32, pieces: &[Piece], elapsed: f64) -> Score {
    let cubes = &cell.cubes;
    let blocks: Vec<&Piece> = pieces
        .iter()
        .filter(|p| class(cubes, p).is_some())
        .collect();
    let mut b = Vec::new();
    let placed = if level == 1 {
        // Level 1: every block on the board in the negative half plane.
        let n = blocks
            .iter()
            .filter(|p| p.base[1] < 0.0 && p.base[2] < 1.0)
            .count();
        b.push((
            format!("{n} blocks in the negative half plane (+30 each)"),
            30 * n as i64,
        ));
        n
    } else {
        // Levels 2–3: in the negative half plane, on its size's side, in a stack of its size
        // that holds, from the board up to it, that size's colours in rainbow order (the k-th
        // block from the bottom has the k-th colour).
        let order = |c: CubeSize| {
            let mut r: Vec<usize> = blocks
                .iter()
                .filter(|p| class(cubes, p) == Some(c))
                .map(|p| p.colour.rank())
                .collect();
            r.sort_unstable();
            r
        };
        let (small, large) = (order(CubeSize::Small), order(CubeSize::Large));
        let mut n = 0;
        for col in columns(cubes, pieces) {
            for (k, p) in col.iter().enumerate() {
                let Some(c) = class(cubes, p) else { break };
                let (side_ok, want) = if c == CubeSize::Small {
                    (p.base[0] < SORT_SPLIT_X, &small)
                } else {
                    (p.base[0] >= SORT_SPLIT_X, &large)
                };
                let below_ok = col[..=k].iter().enumerate().all(|(j, q)| {
                    class(cubes, q) == Some(c) && want.get(j) == Some(&q.colour.rank())
                });
                if p.base[1] < 0.0 && side_ok && below_ok {
                    n += 1;
                } else {
                    break;
                }
            }
        }
        b.push((
            format!(
                "{n} blocks sorted (small at x < {SORT_SPLIT_X:.0}, large beyond, y < 0) and stacked in rainbow order (+30 each)"
            ),
            30 * n as i64,
        ));
        n
    };
    if level == 3 {
        let strays = distractors(pieces)
            .iter()
            .filter(|d| d.base[1] < 0.0)
            .count();
        if strays == 0 {
            b.push(("no distractor sorted with the blocks".into(), 90));
        } else {
            b.push((
                format!("{strays} distractors moved into the negative half plane"),
                0,
            ));
        }
    }
    time_bonus(
        &mut b,
        Event::SortNStack,
        placed == blocks.len(),
        elapsed,
        10 * level as i64,
    );
    Score::from(b)
}

/// A straight line through 2-D points: a point on it and its unit direction.
#[derive(Clone, Copy, Debug)]
struct Line {
    origin: [f64; 2],
    dir: [f64; 2],
}

impl Line {
    fn distance(&self, p: [f64; 2]) -> f64 {
        let d = [p[0] - self.origin[0], p[1] - self.origin[1]];
        (d[0] * self.dir[1] - d[1] * self.dir[0]).abs()
    }

    fn along(&self, p: [f64; 2]) -> f64 {
        (p[0] - self.origin[0]) * self.dir[0] + (p[1] - self.origin[1]) * self.dir[1]
    }

    /// The least-squares line (principal axis) of `pts`.
    fn fit(pts: &[[f64; 2]]) -> Line {
        let n = pts.len().max(1) as f64;
        let mx = pts.iter().map(|p| p[0]).sum::<f64>() / n;
        let my = pts.iter().map(|p| p[1]).sum::<f64>() / n;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in pts {
            let (dx, dy) = (p[0] - mx, p[1] - my);
            sxx += dx * dx;
            sxy += dx * dy;
            syy += dy * dy;
        }
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        Line {
            origin: [mx, my],
            dir: [angle.cos(), angle.sin()],
        }
    }
}

/// The line through the most of `pts` (each within [`LINE_MM`]), refitted to those; the
/// indices of its members. One point is a line of one.
fn best_line(pts: &[[f64; 2]]) -> Option<(Line, Vec<usize>)> {
    let mut best: Option<(Line, Vec<usize>, f64)> = None;
    for i in 0..pts.len() {
        for j in (i + 1)..pts.len().max(i + 2) {
            let seed = if j < pts.len() {
                Line::fit(&[pts[i], pts[j]])
            } else {
                Line {
                    origin: pts[i],
                    dir: [1.0, 0.0],
                }
            };
            let members: Vec<usize> = (0..pts.len())
                .filter(|k| seed.distance(pts[*k]) <= LINE_MM)
                .collect();
            let line = Line::fit(&members.iter().map(|k| pts[*k]).collect::<Vec<_>>());
            let members: Vec<usize> = (0..pts.len())
                .filter(|k| line.distance(pts[*k]) <= LINE_MM)
                .collect();
            let sq: f64 = members.iter().map(|k| line.distance(pts[*k]).powi(2)).sum();
            let better = match &best {
                None => true,
                Some((_, m, s)) => members.len() > m.len() || (members.len() == m.len() && sq < *s),
            };
            if better {
                best = Some((line, members, sq));
            }
        }
    }
    best.map(|(l, m, _)| (l, m))
}

/// Line 'em up: per size, the best line of blocks on the board, scored for rainbow order, its
/// length and neatness; at level 3 distractors must be kept out of the lines.
pub(super) fn line_em_up(cell: &Workcell, level: u32, pieces: &[Piece]) -> Score {
    let mut b = Vec::new();
    let mut lines: Vec<Vec<[f64; 2]>> = Vec::new();
    let classes: &[CubeSize] = if level == 1 {
        &[CubeSize::Large]
    } else {
        &[CubeSize::Large, CubeSize::Small]
    };
    for &c in classes {
        if let Some(members) = score_line(&cell.cubes, c, pieces, &mut b) {
            lines.push(members);
        }
    }
    if level == 3 {
        let mixed = distractors(pieces)
            .iter()
            .filter(|d| {
                lines.iter().any(|pts| {
                    pts.iter()
                        .any(|q| (q[0] - d.base[0]).hypot(q[1] - d.base[1]) < 60.0)
                })
            })
            .count();
        if mixed == 0 {
            b.push(("no distractor in a line".into(), 100));
        } else {
            b.push((format!("{mixed} distractors in the lines"), 0));
        }
    }
    Score::from(b)
}

/// Scores the line of `c` blocks into `b`: +30 for each in rainbow order (a line shorter than
/// the rules' length), +10 for each out of order or off the line, +20 when it is neat. The
/// centres of the line's blocks, or None when no such block stands on the board.
fn score_line(
    cubes: &Cubes,
    c: CubeSize,
    pieces: &[Piece],
    b: &mut Vec<(String, i64)>,
) -> Option<Vec<[f64; 2]>> {
    let all: Vec<&Piece> = pieces
        .iter()
        .filter(|p| class(cubes, p) == Some(c))
        .collect();
    // Only blocks standing on the board line up.
    let on_board: Vec<&Piece> = all.iter().copied().filter(|p| p.base[2] < 1.0).collect();
    let pts: Vec<[f64; 2]> = on_board.iter().map(|p| [p.base[0], p.base[1]]).collect();
    let Some((line, members)) = best_line(&pts) else {
        b.push((format!("no {c} block on the board"), 0));
        return None;
    };
    let mut m: Vec<&Piece> = members.iter().map(|k| on_board[*k]).collect();
    m.sort_by(|p, q| {
        line.along([p.base[0], p.base[1]])
            .total_cmp(&line.along([q.base[0], q.base[1]]))
    });
    let t: Vec<f64> = m
        .iter()
        .map(|p| line.along([p.base[0], p.base[1]]))
        .collect();
    let length = t.last().unwrap_or(&0.0) - t.first().unwrap_or(&0.0) + cubes.side(c);
    let in_order = if length < LINE_LENGTH_MM {
        rainbow_run(&m)
    } else {
        0
    };
    // Off the line (within twice the distance) still counts as lined up.
    let near = on_board
        .iter()
        .enumerate()
        .filter(|(k, p)| {
            !members.contains(k) && line.distance([p.base[0], p.base[1]]) <= 2.0 * LINE_MM
        })
        .count();
    let loose = m.len() - in_order + near;
    b.push((
        format!(
            "{c} line: {} blocks, {length:.0} mm long, {in_order} in rainbow order (+30 each)",
            m.len()
        ),
        30 * in_order as i64,
    ));
    if loose > 0 {
        b.push((
            format!("{c}: {loose} blocks out of order or off the line (+10 each)"),
            10 * loose as i64,
        ));
    }
    if m.len() == all.len() && in_order == m.len() && neat(&line, &m, &t) {
        b.push((format!("{c} line is neat"), 20));
    }
    Some(m.iter().map(|p| [p.base[0], p.base[1]]).collect())
}

/// How many of the line's blocks `m` (in order along it) stand where rainbow order puts their
/// colour, read whichever way along the line gives more.
fn rainbow_run(m: &[&Piece]) -> usize {
    let mut want: Vec<usize> = m.iter().map(|p| p.colour.rank()).collect();
    want.sort_unstable();
    let forward = m
        .iter()
        .zip(&want)
        .filter(|(p, w)| p.colour.rank() == **w)
        .count();
    let backward = m
        .iter()
        .rev()
        .zip(&want)
        .filter(|(p, w)| p.colour.rank() == **w)
        .count();
    forward.max(backward)
}

/// Neat: straight to 5 mm, even gaps to 5 mm (`t`: the blocks' positions along the line, mm),
/// faces square to the line to 10°.
fn neat(line: &Line, m: &[&Piece], t: &[f64]) -> bool {
    let straight = m
        .iter()
        .all(|p| line.distance([p.base[0], p.base[1]]) <= 5.0);
    let gaps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let mean_gap = gaps.iter().sum::<f64>() / gaps.len().max(1) as f64;
    let even = gaps.iter().all(|g| (g - mean_gap).abs() <= 5.0);
    let dir = line.dir[1].atan2(line.dir[0]);
    let quarter = std::f64::consts::FRAC_PI_2;
    let square = m.iter().all(|p| {
        let d = (p.yaw - dir).rem_euclid(quarter);
        d.min(quarter - d) <= 10f64.to_radians()
    });
    straight && even && square
}

pub(super) fn stack_em_high(cell: &Workcell, level: u32, pieces: &[Piece]) -> Score {
    let cubes = &cell.cubes;
    let mut b = Vec::new();
    let cols = columns(cubes, pieces);
    let classes: &[CubeSize] = if level == 1 {
        &[CubeSize::Large]
    } else {
        &[CubeSize::Small, CubeSize::Large]
    };
    let mut small_col: Option<&Vec<&Piece>> = None;
    for &c in classes {
        let total = pieces.iter().filter(|p| class(cubes, p) == Some(c)).count();
        let Some(col) = cols
            .iter()
            .max_by_key(|col| col.iter().filter(|p| class(cubes, p) == Some(c)).count())
        else {
            continue;
        };
        let mine: Vec<&&Piece> = col.iter().filter(|p| class(cubes, p) == Some(c)).collect();
        let m = mine.len() as i64;
        // Block n of the stack is worth n × 10.
        b.push((
            format!("{c} stack of {m} (block n worth n × 10)"),
            10 * m * (m + 1) / 2,
        ));
        let ordered = mine
            .windows(2)
            .all(|w| w[0].colour.rank() < w[1].colour.rank());
        if mine.len() == total && total > 0 && ordered {
            b.push((format!("{c} stack in rainbow order, red lowest"), 40));
        }
        if c == CubeSize::Small {
            small_col = Some(col);
        }
    }
    if level == 3 {
        // The arches alternate with the small blocks: each has a small block under and over it.
        let arches: Vec<&Piece> = pieces.iter().filter(|p| p.shape == Shape::Arch).collect();
        let between = small_col.map_or(0, |col| {
            (1..col.len().saturating_sub(1))
                .filter(|k| {
                    col[*k].shape == Shape::Arch
                        && class(cubes, col[k - 1]) == Some(CubeSize::Small)
                        && class(cubes, col[k + 1]) == Some(CubeSize::Small)
                })
                .count()
        });
        if !arches.is_empty() && between == arches.len() {
            b.push((
                format!("{between} arches alternating with the small blocks"),
                100,
            ));
        } else {
            b.push((
                format!(
                    "{between} of {} arches between two small blocks",
                    arches.len()
                ),
                0,
            ));
        }
    }
    Score::from(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::pieces::Colour;

    fn cube(colour: &str, size: f64, x: f64, y: f64, z: f64) -> Piece {
        Piece::cube(Colour::parse(colour).unwrap(), size, [x, y, z], 0.0)
    }

    /// The stock workcell (tags at (100, ±300) and (400, ±300), cubes 38 and 25 mm).
    fn cell() -> Workcell {
        crate::config::workcell::load_workcell("workcell").unwrap()
    }

    fn arch(x: f64, y: f64, z: f64) -> Piece {
        Piece {
            shape: Shape::Arch,
            ..cube("blue", 38.0, x, y, z)
        }
    }

    const ROYGBV: [&str; 6] = ["red", "orange", "yellow", "green", "blue", "purple"];

    fn tower(size: f64, x: f64, y: f64, colours: &[&str]) -> Vec<Piece> {
        colours
            .iter()
            .enumerate()
            .map(|(k, c)| cube(c, size, x, y, size * k as f64))
            .collect()
    }

    #[test]
    fn to_the_sky_counts_the_tallest_tower_by_the_2025_table() {
        let mut pieces = tower(38.0, 250.0, 0.0, &["red"; 10]);
        pieces.push(cube("red", 38.0, 100.0, 200.0, 0.0));
        assert_eq!(to_the_sky(&cell(), &pieces).total, 30 * 8 + 50 * 2);
    }

    #[test]
    fn sort_n_stack_level_1_scores_blocks_and_time() {
        let mut pieces = vec![
            cube("red", 38.0, 200.0, -100.0, 0.0),
            cube("green", 38.0, 250.0, -200.0, 0.0),
            cube("blue", 38.0, 300.0, 50.0, 0.0),
        ];
        assert_eq!(sort_n_stack(&cell(), 1, &pieces, 100.0).total, 60);
        pieces[2].base[1] = -50.0;
        assert_eq!(sort_n_stack(&cell(), 1, &pieces, 100.0).total, 100);
        assert_eq!(sort_n_stack(&cell(), 1, &pieces, 200.0).total, 90, "late");
    }

    #[test]
    fn sort_n_stack_levels_2_3_want_sides_and_rainbow_stacks() {
        let mut pieces = tower(25.0, 180.0, -200.0, &["orange", "green", "purple"]);
        pieces.extend(tower(38.0, 320.0, -200.0, &["red", "yellow", "blue"]));
        assert_eq!(sort_n_stack(&cell(), 2, &pieces, 100.0).total, 6 * 30 + 20);
        // Out of order: green under orange loses both and the block above them.
        let mut swapped = pieces.clone();
        swapped[0].colour = Colour::parse("green").unwrap();
        swapped[1].colour = Colour::parse("orange").unwrap();
        assert_eq!(sort_n_stack(&cell(), 2, &swapped, 100.0).total, 3 * 30);
        // A large block on the small side.
        let mut wrong_side = pieces.clone();
        for p in wrong_side.iter_mut().skip(3) {
            p.base[0] = 200.0;
        }
        assert_eq!(sort_n_stack(&cell(), 2, &wrong_side, 100.0).total, 3 * 30);
        // Level 3: distractors left alone are worth 90.
        let mut l3 = pieces.clone();
        l3.push(arch(200.0, 150.0, 0.0));
        assert_eq!(sort_n_stack(&cell(), 3, &l3, 100.0).total, 6 * 30 + 90 + 30);
        l3.last_mut().unwrap().base[1] = -50.0;
        assert_eq!(sort_n_stack(&cell(), 3, &l3, 100.0).total, 6 * 30 + 30);
    }

    #[test]
    fn line_em_up_scores_order_length_neatness_and_distractors() {
        let line = |size: f64, y: f64, gap: f64, colours: &[&str]| -> Vec<Piece> {
            colours
                .iter()
                .enumerate()
                .map(|(k, c)| cube(c, size, 150.0 + gap * k as f64, y, 0.0))
                .collect()
        };
        let l1 = line(38.0, -150.0, 45.0, &ROYGBV);
        assert_eq!(line_em_up(&cell(), 1, &l1).total, 6 * 30 + 20);
        // Reversed order is rainbow order too.
        let mut rev = ROYGBV;
        rev.reverse();
        assert_eq!(
            line_em_up(&cell(), 1, &line(38.0, -150.0, 45.0, &rev)).total,
            200
        );
        // Two swapped: 4 × 30 + 2 × 10, not neat.
        let mut sw = l1.clone();
        sw[0].colour = Colour::parse("orange").unwrap();
        sw[1].colour = Colour::parse("red").unwrap();
        assert_eq!(line_em_up(&cell(), 1, &sw).total, 4 * 30 + 2 * 10);
        // Too long (60 mm apart: 338 mm): +10 each.
        assert_eq!(
            line_em_up(&cell(), 1, &line(38.0, -150.0, 60.0, &ROYGBV)).total,
            60
        );
        // Crooked by 10 mm: in order but not neat.
        let mut crooked = l1.clone();
        crooked[2].base[1] += 10.0;
        assert_eq!(line_em_up(&cell(), 1, &crooked).total, 180);
        // Level 3: both lines and a distractor kept away.
        let mut l3 = l1.clone();
        l3.extend(line(25.0, -240.0, 35.0, &ROYGBV));
        l3.push(arch(250.0, 200.0, 0.0));
        assert_eq!(line_em_up(&cell(), 3, &l3).total, 12 * 30 + 2 * 20 + 100);
        l3.last_mut().unwrap().base = [400.0, -150.0, 0.0];
        assert_eq!(line_em_up(&cell(), 3, &l3).total, 12 * 30 + 2 * 20);
    }

    #[test]
    fn stack_em_high_scores_heights_order_and_arches() {
        let large = tower(38.0, 200.0, -150.0, &ROYGBV);
        assert_eq!(stack_em_high(&cell(), 1, &large).total, 210 + 40);
        let mut shuffled = large.clone();
        shuffled[0].colour = Colour::parse("blue").unwrap();
        shuffled[4].colour = Colour::parse("red").unwrap();
        assert_eq!(stack_em_high(&cell(), 1, &shuffled).total, 210);
        let mut l2 = large.clone();
        l2.extend(tower(25.0, 300.0, -150.0, &ROYGBV));
        assert_eq!(stack_em_high(&cell(), 2, &l2).total, 500);
        // Level 3: arches between small blocks (25 mm cubes at 0, 25; arch 50–88; ...).
        let mut l3 = large.clone();
        let mut z = 0.0;
        for (k, c) in ROYGBV.iter().enumerate() {
            l3.push(cube(c, 25.0, 300.0, -150.0, z));
            z += 25.0;
            if k == 1 || k == 3 {
                l3.push(arch(300.0, -150.0, z));
                z += 38.0;
            }
        }
        assert_eq!(stack_em_high(&cell(), 3, &l3).total, 600);
        // An arch on top is not between two blocks.
        let mut top = l2.clone();
        top.push(arch(300.0, -150.0, 150.0));
        top.push(arch(100.0, 150.0, 0.0));
        assert_eq!(stack_em_high(&cell(), 3, &top).total, 500);
    }

    #[test]
    fn pick_n_stack_counts_stacks_on_tags() {
        let mut p = tower(38.0, 100.0, 300.0, &["red", "green", "blue"]);
        assert_eq!(pick_n_stack(&cell(), 1, &p, 100.0).total, 140);
        p[2].base = [250.0, 0.0, 0.0];
        assert_eq!(pick_n_stack(&cell(), 1, &p, 100.0).total, 80);
    }
}

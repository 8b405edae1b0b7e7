//! Touching blocks of one colour at one level make one face in the image: nothing between them
//! shows in the colour or the depth. Such a face is taken apart into squares of a cube's side:
//! how many, from its area over a cube's top; where each lies, from its outline (the squares'
//! outer sides) and from its pixels (each square's share of them, which is what places the
//! middle block of a row: its outline is only its two long sides).

use super::measure::FACE_FILL;
use super::shape::{Rect, best_four_fifths_rms};
use nalgebra::{Matrix3, Vector3};

/// The most blocks one face is taken apart into (a row of Line 'em up is six).
const MAX_SQUARES: usize = 8;

/// How many cube tops a face's area may be short of, or over, a whole number of them (in
/// tops): the face's mask loses the rim of each top (a rounded edge, darker, and pixel centres
/// half a pixel inside the edge: half a small top over a row of five; 0.61 with mixed pixels at
/// σ 2.5 mm), and a gap of up to 3 mm bridged by mixed pixels adds a tenth of a small top per
/// seam. A count too high leaves a square unfilled, which the fill test refuses.
const AREA_SHORT: f64 = 0.8;
const AREA_OVER: f64 = 0.3;

/// Rounds of "each square's share of the face, then each square fitted to its share".
const ROUNDS: usize = 16;

/// How strongly a square keeps to the middle of its share of the pixels, against its outline
/// (a weight in outline points): enough to place a square along a direction its outline does
/// not fix, little against the outline where it does.
const SHARE_WEIGHT: f64 = 2.0;

/// Outline points this close to a square's diagonal (mm) are left out of its fit: at a corner
/// the face's mask is chipped and the point belongs to two sides.
const CORNER_MM: f64 = 2.5;

/// How far two squares' centres may come closer than a side (mm): at σ 3 mm of depth noise a
/// row's middle blocks come out up to 2 mm off, toward each other; two squares that share more
/// leave a square unfilled (the fill test).
const OVERLAP_MM: f64 = 4.0;

/// How far off a square's boundary (mm) an outline point may lie and count in its fit.
const BOUNDARY_MM: f64 = 3.0;

/// A square of a known side on a face's plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Square {
    /// Centre (mm).
    pub(super) centre: [f64; 2],
    /// Yaw of one side (rad).
    pub(super) yaw: f64,
}

impl Square {
    /// `p` in the square's frame (mm).
    fn local(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (p[0] - self.centre[0], p[1] - self.centre[1]);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// How far `p` is outside the square of half side `half` (mm; negative inside), by the
    /// larger of its two coordinates: the distance to the nearer side where that side is the
    /// nearest part of the boundary.
    fn outside(&self, p: [f64; 2], half: f64) -> f64 {
        let q = self.local(p);
        q[0].abs().max(q[1].abs()) - half
    }
}

/// A face taken apart.
#[derive(Clone, Debug)]
pub(super) struct Split {
    pub(super) squares: Vec<Square>,
    /// How far the face's outline strays from the squares' sides (rms of the best four
    /// fifths, mm, as a single face's).
    pub(super) rms: f64,
    /// Each square's share of its area that the face's pixels fill.
    pub(super) fills: Vec<f64>,
}

/// What a face is on its plane.
pub(super) struct Plane<'a> {
    /// Every pixel of the face (mm).
    pub(super) pixels: &'a [[f64; 2]],
    /// Its outline's pixels (mm).
    pub(super) outline: &'a [[f64; 2]],
    /// One pixel's footprint (mm).
    pub(super) px_mm: f64,
    /// The rectangle fitted to the whole outline.
    pub(super) rect: &'a Rect,
}

/// The squares of a cube of `side` (mm) that make the face, if it is two or more of them
/// side by side: None when its area is no whole number of tops, or when no placement of that
/// many squares holds the face (squares overlap, pixels left outside them, a square not filled).
/// The outline fit is left to the caller to judge (`rms`, against the face's noise).
pub(super) fn split(face: &Plane, side: f64) -> Option<Split> {
    let tops = face.pixels.len() as f64 * face.px_mm.powi(2) / side.powi(2);
    let fewest = ((tops - AREA_OVER).ceil() as usize).max(2);
    let most = ((tops + AREA_SHORT).floor() as usize).min(MAX_SQUARES);
    (fewest..=most)
        .filter_map(|k| split_in(face, side, k))
        .min_by(|a, b| a.rms.total_cmp(&b.rms))
}

/// [`split`] into `k` squares.
fn split_in(face: &Plane, side: f64, k: usize) -> Option<Split> {
    let mut squares = start(face, side, k);
    // The outline's pixel centres lie half a pixel inside the true edge.
    let half = (side - face.px_mm) / 2.0;
    for _ in 0..ROUNDS {
        let shares = middles(face.pixels, &squares);
        let owner: Vec<Option<usize>> = face
            .outline
            .iter()
            .map(|&p| owner_of(&squares, p))
            .collect();
        for (i, sq) in squares.iter_mut().enumerate() {
            let own = face
                .outline
                .iter()
                .zip(&owner)
                .filter(|(_, o)| **o == Some(i))
                .map(|(p, _)| *p);
            if let Some(s) = shares[i] {
                *sq = fit_square(*sq, own, Some(s), half, face.px_mm);
            }
        }
    }
    check(face, squares, side)
}

/// Where the squares start: along the rectangle's long side at equal steps when the face is a
/// row (one cube wide), else at the farthest-apart pixels, moved to their clusters' middles.
fn start(face: &Plane, side: f64, k: usize) -> Vec<Square> {
    let r = face.rect;
    let (long_axis, long, short) = if r.sides[0] >= r.sides[1] {
        (r.yaw, r.sides[0], r.sides[1])
    } else {
        (r.yaw + std::f64::consts::FRAC_PI_2, r.sides[1], r.sides[0])
    };
    if short < 1.35 * side {
        let (s, c) = long_axis.sin_cos();
        let step = long / k as f64;
        return (0..k)
            .map(|i| {
                let t = (i as f64 - (k as f64 - 1.0) / 2.0) * step;
                Square {
                    centre: [r.centre[0] + c * t, r.centre[1] + s * t],
                    yaw: r.yaw,
                }
            })
            .collect();
    }
    let pts = face.pixels;
    let n = pts.len().max(1) as f64;
    let mean = [
        pts.iter().map(|p| p[0]).sum::<f64>() / n,
        pts.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let d2 = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let mut seeds: Vec<[f64; 2]> = Vec::with_capacity(k);
    while seeds.len() < k {
        let far = pts.iter().copied().max_by(|a, b| {
            let key = |p: [f64; 2]| {
                seeds.iter().map(|s| d2(p, *s)).fold(
                    if seeds.is_empty() {
                        d2(p, mean)
                    } else {
                        f64::INFINITY
                    },
                    f64::min,
                )
            };
            key(*a).total_cmp(&key(*b))
        });
        match far {
            Some(p) => seeds.push(p),
            None => break,
        }
    }
    let mut squares: Vec<Square> = seeds
        .into_iter()
        .map(|centre| Square { centre, yaw: r.yaw })
        .collect();
    for _ in 0..8 {
        let shares = middles(pts, &squares);
        for (sq, m) in squares.iter_mut().zip(shares) {
            if let Some(m) = m {
                sq.centre = m;
            }
        }
    }
    squares
}

/// The middle of each square's share of `pixels` (each pixel to the nearest centre); None
/// for a square with no share.
fn middles(pixels: &[[f64; 2]], squares: &[Square]) -> Vec<Option<[f64; 2]>> {
    let mut sum = vec![[0.0f64; 3]; squares.len()];
    for &p in pixels {
        let i = nearest_centre(squares, p);
        sum[i][0] += p[0];
        sum[i][1] += p[1];
        sum[i][2] += 1.0;
    }
    sum.iter()
        .map(|s| (s[2] > 0.0).then(|| [s[0] / s[2], s[1] / s[2]]))
        .collect()
}

/// The square an outline point `p` belongs to: the one whose centre is nearest, unless a
/// neighbour's is nearly as near (within [`SEAM_MM`]): near a seam a point may be either's
/// side, staggered, and is left out.
fn owner_of(squares: &[Square], p: [f64; 2]) -> Option<usize> {
    let mut d: Vec<(f64, usize)> = squares
        .iter()
        .enumerate()
        .map(|(i, s)| ((p[0] - s.centre[0]).hypot(p[1] - s.centre[1]), i))
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    match d.as_slice() {
        [(_, i)] => Some(*i),
        [(a, i), (b, _), ..] => (b - a > SEAM_MM).then_some(*i),
        [] => None,
    }
}

/// How much nearer an outline point must be to one square's centre than to any other's (mm)
/// to be taken for that square's side.
const SEAM_MM: f64 = 5.0;

/// The square whose centre is nearest `p`: an outline point near a seam goes to the square
/// whose half of the seam it lies in. (By the nearest boundary, a point of one square's side
/// could go to its neighbour, whose side it prolongs a stagger away, and turn it.)
fn nearest_centre(squares: &[Square], p: [f64; 2]) -> usize {
    (0..squares.len())
        .min_by(|&a, &b| {
            let d = |s: &Square| (p[0] - s.centre[0]).powi(2) + (p[1] - s.centre[1]).powi(2);
            d(&squares[a]).total_cmp(&d(&squares[b]))
        })
        .unwrap_or(0)
}

/// One Gauss-Newton step of square `sq` (half side `half`) toward its outline points `own`
/// (each against its nearer side, robustly: beyond 1.5 px a point counts less) and, if given,
/// the middle `share` of its pixels.
fn fit_square(
    sq: Square,
    own: impl Iterator<Item = [f64; 2]>,
    share: Option<[f64; 2]>,
    half: f64,
    px_mm: f64,
) -> Square {
    let (s, c) = sq.yaw.sin_cos();
    let huber = 1.5 * px_mm;
    let mut h = Matrix3::<f64>::zeros();
    let mut g = Vector3::<f64>::zeros();
    for p in own {
        let q = sq.local(p);
        if (q[0].abs() - q[1].abs()).abs() < CORNER_MM {
            continue;
        }
        // The residual (outside the side: positive) and its derivatives by (cx, cy, yaw).
        let (r, j) = if q[0].abs() >= q[1].abs() {
            let sign = q[0].signum();
            (sign * q[0] - half, Vector3::new(-c, -s, q[1]) * sign)
        } else {
            let sign = q[1].signum();
            (sign * q[1] - half, Vector3::new(s, -c, -q[0]) * sign)
        };
        // A point far off the square's boundary is no part of it: the rim of a hole in the
        // face's mask (a highlight, a shaded spot), or a neighbour's side.
        if r.abs() > BOUNDARY_MM.max(3.0 * px_mm) {
            continue;
        }
        let w = if r.abs() <= huber {
            1.0
        } else {
            huber / r.abs()
        };
        h += w * j * j.transpose();
        g += w * j * r;
    }
    for (axis, j) in [Vector3::x(), Vector3::y()].into_iter().enumerate() {
        let Some(share) = share else {
            break;
        };
        let r = sq.centre[axis] - share[axis];
        h += SHARE_WEIGHT * j * j.transpose();
        g += SHARE_WEIGHT * j * r;
    }
    // A yaw no outline point fixes stays where it is.
    h[(2, 2)] += 1e-3;
    match h.cholesky() {
        Some(ch) => {
            let d = ch.solve(&(-g));
            Square {
                centre: [sq.centre[0] + d[0], sq.centre[1] + d[1]],
                yaw: sq.yaw + d[2].clamp(-0.2, 0.2),
            }
        }
        None => sq,
    }
}

/// The split, if the squares hold the face: no two overlap by more than the noise may place
/// them (centres a side apart, less [`OVERLAP_MM`]),
/// at most 4 % of its pixels lie outside them, and each is filled to [`FACE_FILL`] (as a whole face must fill its rectangle).
fn check(face: &Plane, squares: Vec<Square>, side: f64) -> Option<Split> {
    for (i, a) in squares.iter().enumerate() {
        for b in &squares[i + 1..] {
            let d = (a.centre[0] - b.centre[0]).hypot(a.centre[1] - b.centre[1]);
            if d < side - OVERLAP_MM {
                return None;
            }
        }
    }
    // Each square's fill is counted inside its rim (a pixel in from each side): the rim of a
    // top is where its mask is chipped (a rounded edge, darker; the half pixel at the edge).
    let half = side / 2.0;
    let inner = half - face.px_mm;
    let mut inside = vec![0usize; squares.len()];
    let mut stray = 0usize;
    for &p in face.pixels {
        if let Some(i) = squares.iter().position(|s| s.outside(p, inner) <= 0.0) {
            inside[i] += 1;
        } else if squares.iter().all(|s| s.outside(p, half) > face.px_mm) {
            stray += 1;
        }
    }
    if stray as f64 > 0.04 * face.pixels.len() as f64 {
        return None;
    }
    let per_square = (2.0 * inner / face.px_mm).powi(2);
    let fills: Vec<f64> = inside.iter().map(|&n| n as f64 / per_square).collect();
    if fills.iter().any(|&f| f < FACE_FILL) {
        return None;
    }
    let edge = (side - face.px_mm) / 2.0;
    let d2: Vec<f64> = face
        .outline
        .iter()
        .map(|&p| {
            squares
                .iter()
                .map(|s| s.outside(p, edge).abs())
                .fold(f64::INFINITY, f64::min)
                .powi(2)
        })
        .collect();
    let rms = best_four_fifths_rms(d2);
    Some(Split {
        squares,
        rms,
        fills,
    })
}

/// A block whose top is partly hidden (a taller piece beside it on the camera's side): the
/// square of its side fitted to the visible part of its outline, and how much of the square
/// the face's pixels leave unfilled.
#[derive(Clone, Copy, Debug)]
pub(super) struct Hidden {
    pub(super) square: Square,
    /// How far the visible outline strays from the square's sides (rms of the best four
    /// fifths, mm).
    pub(super) rms: f64,
    /// The share of the square's top that no face pixel covers (0–1).
    pub(super) hidden: f64,
}

/// The most of a top that may be hidden for its visible sides still to place it.
const MOST_HIDDEN: f64 = 0.45;

/// The square of `side` (mm) that the face's visible outline `seen` (its outline without the
/// points along the edge something taller hides) is part of, starting from `face.rect`; None
/// when the visible outline is no part of such a square, pixels lie outside it, or too much of
/// it is hidden to be sure.
pub(super) fn partly_hidden(face: &Plane, seen: &[[f64; 2]], side: f64) -> Option<Hidden> {
    let half = (side - face.px_mm) / 2.0;
    let mut sq = Square {
        centre: face.rect.centre,
        yaw: face.rect.yaw,
    };
    for _ in 0..ROUNDS {
        sq = fit_square(sq, seen.iter().copied(), None, half, face.px_mm);
    }
    let outer = side / 2.0;
    let stray = face
        .pixels
        .iter()
        .filter(|&&p| sq.outside(p, outer) > face.px_mm)
        .count();
    if stray as f64 > 0.04 * face.pixels.len() as f64 {
        return None;
    }
    let inside = face
        .pixels
        .iter()
        .filter(|&&p| sq.outside(p, outer) <= 0.0)
        .count();
    let hidden = (1.0 - inside as f64 / (side / face.px_mm).powi(2)).max(0.0);
    if hidden > MOST_HIDDEN {
        return None;
    }
    // The sides that show are the outline points on the square's boundary; the rest run along
    // the taller piece (mixed pixels there did not stand high enough to be left out) and must
    // be the fewer.
    let band = BOUNDARY_MM.max(3.0 * face.px_mm);
    let d2: Vec<f64> = seen
        .iter()
        .map(|&p| sq.outside(p, half))
        .filter(|d| d.abs() <= band)
        .map(|d| d * d)
        .collect();
    if (d2.len() as f64) < 0.6 * seen.len() as f64 {
        return None;
    }
    let rms = best_four_fifths_rms(d2);
    Some(Hidden {
        square: sq,
        rms,
        hidden,
    })
}

/// How far apart two squares' yaws (folded to a quarter turn, rad) and their sides (mm) may
/// be for the two to be flush: side by side as one rectangle, as one piece twice a cube long
/// would be.
const FLUSH_YAW: f64 = 0.052;
const FLUSH_MM: f64 = 2.0;

/// The two squares, when a face was taken apart into two that lie flush side by side: one
/// rectangle exactly two cubes long, which an arch or a brick is too. What tells them apart is
/// the seam between the two.
pub(super) fn flush_pair(squares: &[Square], side: f64) -> Option<[Square; 2]> {
    let [a, b] = squares else {
        return None;
    };
    let turn = (a.yaw - b.yaw).rem_euclid(std::f64::consts::FRAC_PI_2);
    let turn = turn.min(std::f64::consts::FRAC_PI_2 - turn);
    let q = a.local(b.centre);
    let (along, across) = if q[0].abs() >= q[1].abs() {
        (q[0].abs(), q[1].abs())
    } else {
        (q[1].abs(), q[0].abs())
    };
    (turn < FLUSH_YAW && (along - side).abs() < FLUSH_MM && across < FLUSH_MM).then_some([*a, *b])
}

/// Across the seam between two squares side by side (side `side`, mm): groups of nine points
/// to 2 mm either side of the midline (the squares' fit can put it a millimetre or two off in
/// depth noise), every half millimetre along its middle 80 % (mm).
pub(super) fn seam_points(pair: &[Square; 2], side: f64) -> Vec<[[f64; 2]; 9]> {
    let [a, b] = pair;
    let mid = [
        (a.centre[0] + b.centre[0]) / 2.0,
        (a.centre[1] + b.centre[1]) / 2.0,
    ];
    let d = [b.centre[0] - a.centre[0], b.centre[1] - a.centre[1]];
    let len = d[0].hypot(d[1]).max(1e-9);
    let (n, t) = ([d[0] / len, d[1] / len], [-d[1] / len, d[0] / len]);
    let steps = (0.8 * side / 0.5) as i32;
    (-steps / 2..=steps / 2)
        .map(|i| {
            let along = 0.5 * i as f64;
            [-2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.0].map(|off| {
                [
                    mid[0] + t[0] * along + n[0] * off,
                    mid[1] + t[1] * along + n[1] * off,
                ]
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::blocks::shape::fit_rect;

    /// A face of `squares` (side `side`) sampled on a 1 mm grid: its pixels and outline.
    fn face_of(squares: &[Square], side: f64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let inside = |p: [f64; 2]| squares.iter().any(|s| s.outside(p, side / 2.0) <= 0.0);
        let mut pixels = Vec::new();
        let mut outline = Vec::new();
        for i in -200..200 {
            for j in -200..200 {
                let p = [i as f64 + 0.5, j as f64 + 0.5];
                if inside(p) {
                    pixels.push(p);
                    let n = [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]];
                    if n.iter().any(|d| !inside([p[0] + d[0], p[1] + d[1]])) {
                        outline.push(p);
                    }
                }
            }
        }
        (pixels, outline)
    }

    /// `pixels` and `outline` as a face on its plane (1 mm pixels), given to `f`.
    fn with_plane<T>(pixels: &[[f64; 2]], outline: &[[f64; 2]], f: impl FnOnce(&Plane) -> T) -> T {
        let rect = fit_rect(outline).unwrap();
        f(&Plane {
            pixels,
            outline,
            px_mm: 1.0,
            rect: &rect,
        })
    }

    fn taken_apart(truth: &[Square], side: f64) -> Option<Split> {
        let (pixels, outline) = face_of(truth, side);
        with_plane(&pixels, &outline, |face| split(face, side))
    }

    fn row(k: usize, side: f64, gap: f64, yaw: f64, stagger: f64) -> Vec<Square> {
        let (s, c) = yaw.sin_cos();
        (0..k)
            .map(|i| {
                let t = (i as f64 - (k as f64 - 1.0) / 2.0) * (side + gap);
                let across = if i % 2 == 0 { stagger } else { -stagger };
                Square {
                    centre: [3.0 + c * t - s * across, -7.0 + s * t + c * across],
                    yaw,
                }
            })
            .collect()
    }

    fn assert_found(truth: &[Square], got: &Split, tol_mm: f64) {
        assert_eq!(got.squares.len(), truth.len());
        for t in truth {
            let e = got
                .squares
                .iter()
                .map(|g| (g.centre[0] - t.centre[0]).hypot(g.centre[1] - t.centre[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(e < tol_mm, "{t:?} found {e:.2} mm off in {:?}", got.squares);
        }
    }

    #[test]
    fn rows_of_two_to_six_touching_squares_are_taken_apart_at_any_turn() {
        for side in [38.0, 25.0] {
            for k in 2..=6 {
                for (yaw, stagger) in [(0.0, 0.0), (0.4, 1.5), (1.2, 0.0), (0.78, 2.0)] {
                    let truth = row(k, side, 0.0, yaw, stagger);
                    let got = taken_apart(&truth, side)
                        .unwrap_or_else(|| panic!("{k} × {side} mm at yaw {yaw}: not split"));
                    assert_found(&truth, &got, 1.0);
                    assert!(got.rms < 1.0, "rms {}", got.rms);
                }
            }
        }
    }

    #[test]
    fn two_squares_touching_at_a_turn_are_taken_apart() {
        // Side by side, the second turned 20° and moved clear of the first.
        let truth = [
            Square {
                centre: [0.0, 0.0],
                yaw: 0.0,
            },
            Square {
                centre: [38.0 / 2.0 + 38.0 * 0.64, 8.0],
                yaw: 0.35,
            },
        ];
        let got = taken_apart(&truth, 38.0).expect("split");
        assert_found(&truth, &got, 1.5);
    }

    #[test]
    fn a_flush_pair_is_told_from_a_staggered_or_turned_one() {
        for (yaw, stagger) in [(0.0, 0.0), (0.9, 0.5)] {
            let pair = row(2, 38.0, 0.5, yaw, stagger);
            let flush = flush_pair(&pair, 38.0).expect("flush");
            let seam = seam_points(&flush, 38.0);
            assert_eq!(seam.len(), 61);
            // The seam's middle point lies half way between the two centres.
            let m = seam[30][4];
            let want = [
                (pair[0].centre[0] + pair[1].centre[0]) / 2.0,
                (pair[0].centre[1] + pair[1].centre[1]) / 2.0,
            ];
            assert!((m[0] - want[0]).hypot(m[1] - want[1]) < 1e-9);
        }
        assert!(
            flush_pair(&row(2, 38.0, 0.0, 0.3, 1.5), 38.0).is_none(),
            "staggered 3 mm"
        );
        assert!(
            flush_pair(&row(2, 38.0, 2.5, 0.3, 0.0), 38.0).is_none(),
            "2.5 mm apart"
        );
        let mut turned = row(2, 38.0, 1.0, 0.3, 0.0);
        turned[1].yaw += 0.07;
        assert!(flush_pair(&turned, 38.0).is_none(), "turned 4°");
        assert!(
            flush_pair(&row(3, 38.0, 0.0, 0.3, 0.0), 38.0).is_none(),
            "three"
        );
    }

    #[test]
    fn a_square_a_fifth_hidden_is_placed_by_its_visible_sides() {
        let truth = Square {
            centre: [10.0, -4.0],
            yaw: 0.3,
        };
        let (all, outline) = face_of(&[truth], 25.0);
        // What a taller piece on one side hides: the square's last 5 mm along its local x.
        let shown = |p: &[f64; 2]| truth.local(*p)[0] < 7.5;
        let pixels: Vec<[f64; 2]> = all.iter().copied().filter(shown).collect();
        let seen: Vec<[f64; 2]> = outline
            .iter()
            .copied()
            .filter(|p| truth.local(*p)[0] < 6.5)
            .collect();
        let visible_outline: Vec<[f64; 2]> = outline.iter().copied().filter(shown).collect();
        let got = with_plane(&pixels, &visible_outline, |face| {
            partly_hidden(face, &seen, 25.0)
        })
        .expect("placed");
        let e =
            (got.square.centre[0] - truth.centre[0]).hypot(got.square.centre[1] - truth.centre[1]);
        assert!(e < 0.8, "{:?} is {e:.2} mm off", got.square);
        assert!((got.hidden - 0.2).abs() < 0.05, "hidden {}", got.hidden);
        // A 50 × 25 face is no square partly hidden: half of it lies outside any 25 mm square.
        let long = [0.0, 25.0].map(|x| Square {
            centre: [x, 0.0],
            yaw: 0.0,
        });
        let (pixels, outline) = face_of(&long, 25.0);
        let got = with_plane(&pixels, &outline, |face| {
            partly_hidden(face, &outline, 25.0)
        });
        assert!(got.is_none());
    }

    #[test]
    fn a_face_that_is_no_whole_number_of_squares_is_not_split() {
        // One and a half squares (two overlapping by half), and a disc of two squares' area.
        let half_over = [0.0, 19.0].map(|x| Square {
            centre: [x, 0.0],
            yaw: 0.0,
        });
        let (pixels, outline) = face_of(&half_over, 38.0);
        assert!(with_plane(&pixels, &outline, |face| split(face, 38.0)).is_none());
        let r = (2.0 * 38.0f64.powi(2) / std::f64::consts::PI).sqrt();
        let mut disc = Vec::new();
        let mut rim = Vec::new();
        for i in -60..60 {
            for j in -60..60 {
                let p = [i as f64 + 0.5, j as f64 + 0.5];
                let d = p[0].hypot(p[1]);
                if d <= r {
                    disc.push(p);
                    if d > r - 1.0 {
                        rim.push(p);
                    }
                }
            }
        }
        assert!(
            with_plane(&disc, &rim, |face| split(face, 38.0)).is_none(),
            "a disc of two tops is no two cubes"
        );
    }
}

//! tagStandard41h12's codes as the AprilTag library defines them, and the judgement of a tag
//! read with some of its bits hidden: the bits that show must match its code with at most
//! [`MAX_ERRORS`] wrong, and no other code of the family, in any of its four turns, may match
//! them nearly as well (hidden bits are erasures, not errors: with 12 bits between any two
//! codes, a tag with a quarter of its bits hidden is still told from every other).

use std::sync::OnceLock;

/// Bits that must show, of the family's 41.
const MIN_VISIBLE_BITS: u32 = 20;

/// Bits that show may read wrong, at most.
pub const MAX_ERRORS: u32 = 2;

/// The nearest other code must differ on the bits that show by this many more than the tag's.
const MARGIN_BITS: u32 = 4;

/// tagStandard41h12 as the AprilTag library defines it: the codes and where each bit is.
pub(crate) struct Codebook {
    /// Bits per code.
    pub(crate) nbits: u32,
    /// Cells per side of the square the corners sit on.
    pub(crate) border: i32,
    /// The square's own ring is white and the ring around it black (tagStandard41h12's).
    pub(crate) reversed: bool,
    /// Each bit's cell (x, y) in the square's cells (0..border; outside it for the outer ring).
    pub(crate) cells: Vec<(i32, i32)>,
    /// Every code in each of its four turns: (id, turn, code).
    pub(crate) turned: Vec<(u32, u8, u64)>,
    /// The codes by id, unturned.
    pub(crate) codes: Vec<u64>,
}

/// The library's `rotate90` (apriltag.c): a code read a quarter turn round.
fn rotate90(w: u64, nbits: u32) -> u64 {
    let (p, l) = if nbits % 4 == 1 {
        (nbits - 1, 1)
    } else {
        (nbits, 0)
    };
    let w = ((w >> l) << (p / 4 + l)) | ((w >> (3 * p / 4 + l)) << l) | (w & l as u64);
    w & ((1u64 << nbits) - 1)
}

/// The family's data, read once from the library.
pub(crate) fn codebook() -> Option<&'static Codebook> {
    static BOOK: OnceLock<Option<Codebook>> = OnceLock::new();
    BOOK.get_or_init(|| {
        // SAFETY: the family is created and destroyed here and never escapes; its arrays are
        // read within the lengths it gives (`ncodes` codes, `nbits` bit positions).
        unsafe {
            let fam = apriltag_sys::tagStandard41h12_create();
            if fam.is_null() {
                return None;
            }
            let f = &*fam;
            let nbits = f.nbits;
            let codes = std::slice::from_raw_parts(f.codes, f.ncodes as usize).to_vec();
            let xs = std::slice::from_raw_parts(f.bit_x, nbits as usize);
            let ys = std::slice::from_raw_parts(f.bit_y, nbits as usize);
            let cells = xs
                .iter()
                .zip(ys)
                .map(|(&x, &y)| (x as i32, y as i32))
                .collect();
            let border = f.width_at_border;
            let reversed = f.reversed_border;
            apriltag_sys::tagStandard41h12_destroy(fam);
            if nbits == 0 || nbits > 63 {
                return None;
            }
            let mut turned = Vec::with_capacity(codes.len() * 4);
            for (id, &c) in codes.iter().enumerate() {
                let mut w = c;
                for turn in 0..4u8 {
                    turned.push((id as u32, turn, w));
                    w = rotate90(w, nbits);
                }
            }
            Some(Codebook {
                nbits,
                border,
                reversed,
                cells,
                turned,
                codes,
            })
        }
    })
    .as_ref()
}

/// What the bits that show say.
pub(crate) struct Reading {
    /// The bits read, the family's first bit highest.
    pub(crate) code: u64,
    /// 1 where the bit shows.
    pub(crate) shown: u64,
    /// Bits that show.
    pub(crate) visible: u32,
    /// The smaller of the white and the black bits' mean distance from the threshold.
    pub(crate) margin: f64,
}

/// Whether `r` reads as tag `id` (unturned): its wrong bits, if few enough and no other code in
/// any turn comes close on the bits that show.
pub(crate) fn judge(book: &Codebook, id: u32, r: &Reading) -> Option<u32> {
    let expected = *book.codes.get(id as usize)?;
    let errors = ((r.code ^ expected) & r.shown).count_ones();
    if r.visible < MIN_VISIBLE_BITS || errors > MAX_ERRORS {
        return None;
    }
    let nearest = book
        .turned
        .iter()
        .filter(|(i, turn, _)| !(*i == id && *turn == 0))
        .map(|(_, _, c)| ((r.code ^ c) & r.shown).count_ones())
        .min()
        .unwrap_or(u32::MAX);
    (nearest >= errors + MARGIN_BITS).then_some(errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_codebook_is_the_library_s_and_its_turns_are_distinct() {
        let book = codebook().unwrap();
        assert_eq!((book.nbits, book.border, book.codes.len()), (41, 5, 2115));
        assert_eq!(book.turned.len(), 4 * 2115);
        // Four quarter turns bring a code back.
        for &c in &book.codes[..50] {
            let mut w = c;
            for _ in 0..4 {
                w = rotate90(w, book.nbits);
            }
            assert_eq!(w, c);
        }
    }

    #[test]
    fn a_reading_with_hidden_bits_is_judged_on_the_bits_that_show() {
        let book = codebook().unwrap();
        let code = book.codes[2];
        let all = (1u64 << 41) - 1;
        // The outer ring's first 12 bits hidden, and read as the block's paint (all ones).
        let hidden = ((1u64 << 12) - 1) << 29;
        let r = Reading {
            code: (code & !hidden) | hidden,
            shown: all & !hidden,
            visible: 29,
            margin: 40.0,
        };
        assert_eq!(judge(book, 2, &r), Some(0));
        assert_eq!(
            judge(book, 3, &r),
            None,
            "another tag's code does not match"
        );
        // Three wrong bits among those that show: refused.
        let wrong = Reading {
            code: r.code ^ 0b111,
            ..r
        };
        assert_eq!(judge(book, 2, &wrong), None);
        // Too few bits show.
        let few = Reading {
            shown: (1u64 << 15) - 1,
            visible: 15,
            ..r
        };
        assert_eq!(judge(book, 2, &few), None);
    }
}

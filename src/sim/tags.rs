//! AprilTag images drawn from the AprilTag C library's own family data (`apriltag_to_image`),
//! not from copied code tables.

/// A tag's cell pattern: `size × size` cells, 0 black or 255 white, row 0 at the top.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TagPattern {
    /// Cells per side of the whole pattern (9 for tagStandard41h12).
    pub size: usize,
    /// Cells per side of the square the detector's corners sit on (5 for tagStandard41h12).
    pub border: usize,
    /// Row-major cell values.
    pub cells: Vec<u8>,
}

impl TagPattern {
    /// The cell at (column, row), or `None` outside.
    pub fn cell(&self, col: i64, row: i64) -> Option<u8> {
        let n = self.size as i64;
        if (0..n).contains(&col) && (0..n).contains(&row) {
            Some(self.cells[(row * n + col) as usize])
        } else {
            None
        }
    }
}

/// Why a tag's pattern cannot be drawn: an id past the family's codes, or the library failing.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct NoSuchTag(pub String);

/// The pattern of tagStandard41h12 tag `id`.
pub fn tag_standard_41h12(id: u32) -> Result<TagPattern, NoSuchTag> {
    // SAFETY: the family is created and destroyed here and never escapes; the index is checked
    // against `ncodes` before `apriltag_to_image` (which asserts it); the image is read within
    // its own width, height and stride and destroyed before returning.
    unsafe {
        let fam = apriltag_sys::tagStandard41h12_create();
        if fam.is_null() {
            return Err(NoSuchTag(
                "the AprilTag library could not create tagStandard41h12".into(),
            ));
        }
        let ncodes = (*fam).ncodes;
        let border = (*fam).width_at_border as usize;
        if id >= ncodes {
            apriltag_sys::tagStandard41h12_destroy(fam);
            return Err(NoSuchTag(format!(
                "tag id {id}: tagStandard41h12 has ids 0 to {}",
                ncodes - 1
            )));
        }
        let im = apriltag_sys::apriltag_to_image(fam, id as i32);
        if im.is_null() {
            apriltag_sys::tagStandard41h12_destroy(fam);
            return Err(NoSuchTag(format!(
                "the AprilTag library could not draw tag {id}"
            )));
        }
        let (w, h, stride) = (
            (*im).width as usize,
            (*im).height as usize,
            (*im).stride as usize,
        );
        let mut cells = Vec::with_capacity(w * h);
        for r in 0..h {
            let row = std::slice::from_raw_parts((*im).buf.add(r * stride), w);
            cells.extend_from_slice(row);
        }
        apriltag_sys::image_u8_destroy(im);
        apriltag_sys::tagStandard41h12_destroy(fam);
        if w != h {
            return Err(NoSuchTag(format!("tag image is {w}×{h}, expected square")));
        }
        Ok(TagPattern {
            size: w,
            border,
            cells,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_come_from_the_library() {
        let p = tag_standard_41h12(1).unwrap();
        assert_eq!((p.size, p.border), (9, 5));
        // tagStandard41h12 has a reversed border: the ring of the detected square (cells
        // 2..=6) is white, with data bits inside and outside it.
        for k in 2..=6 {
            assert_eq!(p.cell(k, 2), Some(255));
            assert_eq!(p.cell(2, k), Some(255));
        }
        assert_ne!(
            tag_standard_41h12(1).unwrap(),
            tag_standard_41h12(2).unwrap()
        );
        assert!(
            tag_standard_41h12(99_999)
                .unwrap_err()
                .to_string()
                .contains("ids 0 to")
        );
    }
}

//! The size an image file says it has, read from its header before anything is decoded: a
//! decoder allocates the whole image from those few bytes, so a 40-byte PNG that claims to be
//! 30000 × 30000 would cost 2.7 GB before it is found to hold nothing. PNG (`IHDR`) and JPEG
//! (the first start-of-frame segment) are the formats frames are stored in.

use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// How an image file's header failed to give a size.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum HeaderError {
    /// Neither PNG nor JPEG.
    #[error("not a PNG or JPEG file (frames are stored as PNG; colour may also be JPEG)")]
    Format,
    /// The file ends or breaks inside its header.
    #[error("its {0} header is truncated or damaged")]
    Damaged(&'static str),
    /// Reading failed.
    #[error("{0}")]
    Io(String),
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];

/// (width, height) in px that the PNG or JPEG file `path` declares.
pub fn declared_size(path: &Path) -> Result<(u32, u32), HeaderError> {
    let mut f = std::fs::File::open(path).map_err(|e| HeaderError::Io(e.to_string()))?;
    let mut head = [0u8; 24];
    let n = read_up_to(&mut f, &mut head)?;
    if n >= 8 && head[..8] == PNG_SIGNATURE {
        // The first chunk must be IHDR: length 13, type, then width and height (big-endian).
        if n < 24 || &head[12..16] != b"IHDR" {
            return Err(HeaderError::Damaged("PNG"));
        }
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        return Ok((be(&head[16..20]), be(&head[20..24])));
    }
    if n >= 2 && head[..2] == [0xFF, 0xD8] {
        f.seek(SeekFrom::Start(2))
            .map_err(|e| HeaderError::Io(e.to_string()))?;
        return jpeg_size(&mut f);
    }
    Err(HeaderError::Format)
}

/// Fills `buf` as far as the file goes; the count read.
fn read_up_to(f: &mut impl Read, buf: &mut [u8]) -> Result<usize, HeaderError> {
    let mut n = 0;
    while n < buf.len() {
        match f.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(HeaderError::Io(e.to_string())),
        }
    }
    Ok(n)
}

/// Walks a JPEG's segments (after SOI) to the first start-of-frame and reads its size.
fn jpeg_size(f: &mut (impl Read + Seek)) -> Result<(u32, u32), HeaderError> {
    let damaged = HeaderError::Damaged("JPEG");
    // A file has a few dozen segments before its frame header; a bound keeps a crafted one
    // of endless empty segments from being walked for long.
    for _ in 0..4096 {
        let mut b = [0u8; 1];
        // Fill bytes (0xFF) may pad before a marker.
        let marker = loop {
            if read_up_to(f, &mut b)? != 1 {
                return Err(damaged);
            }
            if b[0] != 0xFF {
                break b[0];
            }
        };
        match marker {
            // Markers without a length.
            0x01 | 0xD0..=0xD7 => continue,
            // End of image or start of scan before any frame header.
            0xD9 | 0xDA | 0x00 => return Err(damaged),
            _ => {}
        }
        let mut len = [0u8; 2];
        if read_up_to(f, &mut len)? != 2 {
            return Err(damaged);
        }
        let len = u16::from_be_bytes(len);
        if len < 2 {
            return Err(damaged);
        }
        let is_frame = matches!(marker, 0xC0..=0xCF) && !matches!(marker, 0xC4 | 0xC8 | 0xCC);
        if is_frame {
            // Precision (1 byte), height, width (2 bytes each).
            let mut sof = [0u8; 5];
            if len < 7 || read_up_to(f, &mut sof)? != 5 {
                return Err(damaged);
            }
            let h = u16::from_be_bytes([sof[1], sof[2]]);
            let w = u16::from_be_bytes([sof[3], sof[4]]);
            return Ok((u32::from(w), u32::from(h)));
        }
        f.seek(SeekFrom::Current(i64::from(len) - 2))
            .map_err(|e| HeaderError::Io(e.to_string()))?;
    }
    Err(damaged)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG (armlab's own writer: 8-bit RGB or 16-bit grey) or JPEG (jpeg-encoder, with its APP0
    /// segment before the frame header) of `w × h` px with `channels` samples of `bits` each.
    fn written(
        ext: &str,
        w: u16,
        h: u16,
        channels: usize,
        bits: u8,
    ) -> (tempfile::TempDir, std::path::PathBuf) {
        use crate::camera::image_file::{PngData, write_png};
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join(format!("f.{ext}"));
        let n = usize::from(w) * usize::from(h);
        let size = (usize::from(w), usize::from(h));
        match (ext, channels, bits) {
            ("png", 3, 8) => {
                write_png(&path, size, PngData::Rgb8(&vec![7u8; n * 3]), false).expect("png")
            }
            ("png", 1, 16) => {
                write_png(&path, size, PngData::Grey16(&vec![7u16; n]), false).expect("png")
            }
            ("jpg", _, 8) => {
                let colour = if channels == 3 {
                    jpeg_encoder::ColorType::Rgb
                } else {
                    jpeg_encoder::ColorType::Luma
                };
                let enc = jpeg_encoder::Encoder::new_file(&path, 90).expect("create");
                enc.encode(&vec![7u8; n * channels], w, h, colour)
                    .expect("encode");
            }
            other => panic!("no writer for {other:?}"),
        }
        (dir, path)
    }

    #[test]
    fn pngs_and_jpegs_as_encoders_write_them() {
        for (ext, w, h, channels, bits) in [
            ("png", 640, 480, 3, 8),
            ("png", 65, 1, 1, 16),
            ("jpg", 1280, 720, 3, 8),
            ("jpg", 3, 5, 1, 8),
        ] {
            let (_d, p) = written(ext, w, h, channels, bits);
            assert_eq!(
                declared_size(&p),
                Ok((u32::from(w), u32::from(h))),
                "{ext} {w}×{h}"
            );
        }
    }

    #[test]
    fn a_header_claiming_a_huge_image_is_read_without_decoding() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("bomb.png");
        let mut b = PNG_SIGNATURE.to_vec();
        b.extend_from_slice(&13u32.to_be_bytes());
        b.extend_from_slice(b"IHDR");
        b.extend_from_slice(&30000u32.to_be_bytes());
        b.extend_from_slice(&30000u32.to_be_bytes());
        b.extend_from_slice(&[8, 2, 0, 0, 0]);
        std::fs::write(&p, &b).expect("write");
        assert_eq!(declared_size(&p), Ok((30000, 30000)));
    }

    #[test]
    fn other_and_broken_files_are_named_so() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("x");
        for (bytes, want) in [
            (&b"hello, not an image"[..], HeaderError::Format),
            (&b""[..], HeaderError::Format),
            (&PNG_SIGNATURE[..], HeaderError::Damaged("PNG")),
            (
                &[0xFF, 0xD8, 0xFF, 0xE0, 0x00][..],
                HeaderError::Damaged("JPEG"),
            ),
            (&[0xFF, 0xD8, 0xFF, 0xD9][..], HeaderError::Damaged("JPEG")),
            (
                &[0xFF, 0xD8, 0xFF, 0xC0, 0x00, 0x01][..],
                HeaderError::Damaged("JPEG"),
            ),
        ] {
            std::fs::write(&p, bytes).expect("write");
            assert_eq!(declared_size(&p), Err(want), "{bytes:?}");
        }
    }
}

//! Frame and figure files, decoded and encoded in Rust: PNG (the `png` crate, every colour type
//! and bit depth) and JPEG (`jpeg-decoder`, baseline and progressive). Not OpenCV's imgcodecs:
//! on Debian that library links GDAL, GDCM and some 110 other shared libraries, whose loading
//! was most of the time every start of `armlab` took (0.25 s for a one-line script; half of
//! that with imgcodecs gone).
//!
//! Samples come out as the file stores them: true colour order (R, G, B, A), big-endian 16-bit
//! samples made native. The caller has read the size from the header first
//! ([`super::image_size`]) and says what it accepted; a file that decodes to another size is
//! damaged.

use std::path::Path;

/// A decoded image's samples.
#[derive(Clone, Debug, PartialEq)]
pub enum Samples {
    /// 8-bit samples.
    U8(Vec<u8>),
    /// 16-bit samples.
    U16(Vec<u16>),
}

/// A decoded image: `channels` interleaved samples a pixel (1 grey, 2 grey + alpha, 3 RGB,
/// 4 RGBA), row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Decoded {
    /// Width (px).
    pub width: usize,
    /// Height (px).
    pub height: usize,
    /// Samples a pixel.
    pub channels: usize,
    /// The samples.
    pub samples: Samples,
}

impl Decoded {
    /// Bits a sample: 8 or 16.
    pub fn bits(&self) -> u32 {
        match self.samples {
            Samples::U8(_) => 8,
            Samples::U16(_) => 16,
        }
    }
}

/// Why a file did not decode.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DecodeError {
    /// The file could not be read.
    #[error("{0}")]
    Io(String),
    /// Neither PNG nor JPEG.
    #[error("not a PNG or JPEG file")]
    Format,
    /// The decoder refused it (damaged, cut short, or a variant it does not read).
    #[error("{0}")]
    Damaged(String),
    /// Its samples would take more memory than its caller allows.
    #[error("its samples take {bytes} bytes, more than the {max} a frame may")]
    TooLarge { bytes: usize, max: usize },
    /// It decoded to a size other than the one its header gave.
    #[error(
        "it decodes to {got_w}×{got_h} but its header says {want_w}×{want_h}: the file is damaged"
    )]
    Size {
        got_w: usize,
        got_h: usize,
        want_w: usize,
        want_h: usize,
    },
}

/// Decodes `path`, whose header said `size` (px), at most `max_bytes` of samples.
pub fn decode(path: &Path, size: (usize, usize), max_bytes: usize) -> Result<Decoded, DecodeError> {
    let bytes = crate::fsutil::read_regular(path).map_err(|e| DecodeError::Io(e.to_string()))?;
    let d = if bytes.starts_with(&[0x89, b'P', b'N', b'G']) {
        decode_png(&bytes, max_bytes)?
    } else if bytes.starts_with(&[0xFF, 0xD8]) {
        decode_jpeg(&bytes)?
    } else {
        return Err(DecodeError::Format);
    };
    if (d.width, d.height) != size {
        return Err(DecodeError::Size {
            got_w: d.width,
            got_h: d.height,
            want_w: size.0,
            want_h: size.1,
        });
    }
    Ok(d)
}

fn decode_png(bytes: &[u8], max_bytes: usize) -> Result<Decoded, DecodeError> {
    let damaged = |e: png::DecodingError| DecodeError::Damaged(format!("PNG: {e}"));
    let mut dec = png::Decoder::new_with_limits(bytes, png::Limits { bytes: max_bytes });
    // Palette and low bit depths become 8-bit samples; tRNS becomes alpha; 16 bits stay.
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(damaged)?;
    let bytes = reader.output_buffer_size();
    if bytes > max_bytes {
        return Err(DecodeError::TooLarge {
            bytes,
            max: max_bytes,
        });
    }
    let mut buf = vec![0; bytes];
    let info = reader.next_frame(&mut buf).map_err(damaged)?;
    buf.truncate(info.buffer_size());
    let channels = info.color_type.samples();
    let (width, height) = (info.width as usize, info.height as usize);
    let line = width
        * channels
        * if info.bit_depth == png::BitDepth::Sixteen {
            2
        } else {
            1
        };
    if info.line_size != line {
        return Err(DecodeError::Damaged(format!(
            "PNG: rows of {} bytes, {line} expected",
            info.line_size
        )));
    }
    let samples = match info.bit_depth {
        png::BitDepth::Sixteen => Samples::U16(
            buf.chunks_exact(2)
                .map(|b| u16::from_be_bytes([b[0], b[1]]))
                .collect(),
        ),
        _ => Samples::U8(buf),
    };
    Ok(Decoded {
        width,
        height,
        channels,
        samples,
    })
}

fn decode_jpeg(bytes: &[u8]) -> Result<Decoded, DecodeError> {
    let mut dec = jpeg_decoder::Decoder::new(bytes);
    let pixels = dec
        .decode()
        .map_err(|e| DecodeError::Damaged(format!("JPEG: {e}")))?;
    let info = dec
        .info()
        .ok_or_else(|| DecodeError::Damaged("JPEG: no frame header".into()))?;
    let (width, height) = (info.width as usize, info.height as usize);
    let (channels, samples) = match info.pixel_format {
        jpeg_decoder::PixelFormat::L8 => (1, Samples::U8(pixels)),
        jpeg_decoder::PixelFormat::RGB24 => (3, Samples::U8(pixels)),
        jpeg_decoder::PixelFormat::L16 => (
            1,
            Samples::U16(
                pixels
                    .chunks_exact(2)
                    .map(|b| u16::from_be_bytes([b[0], b[1]]))
                    .collect(),
            ),
        ),
        jpeg_decoder::PixelFormat::CMYK32 => {
            return Err(DecodeError::Damaged(
                "JPEG: CMYK (a print file): save it as RGB".into(),
            ));
        }
    };
    if pixels_len(&samples) != width * height * channels {
        return Err(DecodeError::Damaged(format!(
            "JPEG: {} samples for {width}×{height}×{channels}",
            pixels_len(&samples)
        )));
    }
    Ok(Decoded {
        width,
        height,
        channels,
        samples,
    })
}

fn pixels_len(s: &Samples) -> usize {
    match s {
        Samples::U8(v) => v.len(),
        Samples::U16(v) => v.len(),
    }
}

/// What a PNG to write holds.
pub enum PngData<'a> {
    /// 8-bit RGB, row-major.
    Rgb8(&'a [u8]),
    /// 16-bit grey (depth counts), row-major.
    Grey16(&'a [u16]),
}

/// Writes a PNG of `w × h` px to `path`: under a temporary name beside it first, renamed when
/// whole, so a reader never sees half an image and a full disk leaves nothing behind. `fast`
/// picks the quick deflate (frames beside a running station) over the smaller one (figures).
pub fn write_png(
    path: &Path,
    size: (usize, usize),
    data: PngData<'_>,
    fast: bool,
) -> Result<(), crate::camera::CameraError> {
    let name = path.file_name().ok_or_else(|| {
        crate::camera::CameraError::Failed(format!("{}: not a file name", path.display()))
    })?;
    let tmp = path.with_file_name(format!(".{}.tmp", name.to_string_lossy()));
    let fail = |e: &dyn std::fmt::Display| {
        crate::camera::CameraError::Failed(format!("cannot write {}: {e}", path.display()))
    };
    let written = (|| {
        let file = std::fs::File::create(&tmp).map_err(|e| fail(&e))?;
        let mut buf = std::io::BufWriter::new(file);
        encode_png(&mut buf, size, data, fast, &path.display().to_string())?;
        // Flushed here, where a full disk is an error (a drop would swallow it).
        std::io::Write::flush(&mut buf).map_err(|e| fail(&e))?;
        drop(buf);
        std::fs::rename(&tmp, path).map_err(|e| fail(&e))
    })();
    if written.is_err() {
        // A temporary left behind would keep a full disk full.
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// A PNG of `w × h` px in memory (`fast` as for [`write_png`]): a frame for an MCAP file.
pub fn png_bytes(
    size: (usize, usize),
    data: PngData<'_>,
    fast: bool,
) -> Result<Vec<u8>, crate::camera::CameraError> {
    let mut out = Vec::new();
    encode_png(&mut out, size, data, fast, "an image")?;
    Ok(out)
}

/// Encodes a PNG of `w × h` px into `out`; `what` names it in an error.
fn encode_png(
    out: impl std::io::Write,
    (w, h): (usize, usize),
    data: PngData<'_>,
    fast: bool,
    what: &str,
) -> Result<(), crate::camera::CameraError> {
    let (colour, depth, bytes): (_, _, std::borrow::Cow<'_, [u8]>) = match data {
        PngData::Rgb8(rgb) => {
            if rgb.len() != w * h * 3 {
                return Err(crate::camera::CameraError::Failed(format!(
                    "{what}: {} bytes for {w}×{h} RGB pixels",
                    rgb.len()
                )));
            }
            (png::ColorType::Rgb, png::BitDepth::Eight, rgb.into())
        }
        PngData::Grey16(d) => {
            if d.len() != w * h {
                return Err(crate::camera::CameraError::Failed(format!(
                    "{what}: {} samples for {w}×{h} pixels",
                    d.len()
                )));
            }
            // 16-bit PNG samples are big-endian.
            let be: Vec<u8> = d.iter().flat_map(|v| v.to_be_bytes()).collect();
            (png::ColorType::Grayscale, png::BitDepth::Sixteen, be.into())
        }
    };
    let fail = |e: &dyn std::fmt::Display| {
        crate::camera::CameraError::Failed(format!("cannot write {what}: {e}"))
    };
    let mut enc = png::Encoder::new(out, w as u32, h as u32);
    enc.set_color(colour);
    enc.set_depth(depth);
    if fast {
        enc.set_compression(png::Compression::Fast);
        enc.set_filter(png::FilterType::Up);
    }
    let mut writer = enc.write_header().map_err(|e| fail(&e))?;
    writer.write_image_data(&bytes).map_err(|e| fail(&e))?;
    writer.finish().map_err(|e| fail(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAX: usize = 64 << 20;

    #[test]
    fn rgb_and_depth_round_trip_through_png() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (7, 5);
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 256) as u8).collect();
        let depth: Vec<u16> = (0..w * h).map(|i| (i * 4099 % 65536) as u16).collect();
        let (a, b) = (dir.path().join("c.png"), dir.path().join("d.png"));
        write_png(&a, (w, h), PngData::Rgb8(&rgb), false).unwrap();
        write_png(&b, (w, h), PngData::Grey16(&depth), true).unwrap();
        let c = decode(&a, (w, h), MAX).unwrap();
        assert_eq!((c.channels, c.bits()), (3, 8));
        assert_eq!(c.samples, Samples::U8(rgb));
        let d = decode(&b, (w, h), MAX).unwrap();
        assert_eq!((d.channels, d.bits()), (1, 16));
        assert_eq!(d.samples, Samples::U16(depth));
        // No temporaries left.
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().collect();
        assert_eq!(names.len(), 2);
    }

    #[test]
    fn palette_grey_and_alpha_pngs_expand_to_8_bit_samples() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("pal.png");
        {
            let f = std::fs::File::create(&p).unwrap();
            let mut enc = png::Encoder::new(f, 2, 1);
            enc.set_color(png::ColorType::Indexed);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_palette(vec![255, 0, 0, 0, 0, 255]);
            enc.write_header()
                .unwrap()
                .write_image_data(&[0, 1])
                .unwrap();
        }
        let d = decode(&p, (2, 1), MAX).unwrap();
        assert_eq!(d.channels, 3);
        assert_eq!(d.samples, Samples::U8(vec![255, 0, 0, 0, 0, 255]));
        let g = dir.path().join("ga.png");
        {
            let f = std::fs::File::create(&g).unwrap();
            let mut enc = png::Encoder::new(f, 1, 1);
            enc.set_color(png::ColorType::GrayscaleAlpha);
            enc.write_header()
                .unwrap()
                .write_image_data(&[9, 200])
                .unwrap();
        }
        let d = decode(&g, (1, 1), MAX).unwrap();
        assert_eq!(
            (d.channels, d.samples.clone()),
            (2, Samples::U8(vec![9, 200]))
        );
    }

    #[test]
    fn damaged_cut_and_foreign_files_are_errors_not_images() {
        let dir = tempfile::tempdir().unwrap();
        let good = dir.path().join("g.png");
        let rgb = vec![128u8; 16 * 16 * 3];
        write_png(&good, (16, 16), PngData::Rgb8(&rgb), false).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        let cut = dir.path().join("cut.png");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        assert!(matches!(
            decode(&cut, (16, 16), MAX),
            Err(DecodeError::Damaged(_))
        ));
        assert!(matches!(
            decode(&good, (16, 15), MAX),
            Err(DecodeError::Size { .. })
        ));
        let text = dir.path().join("t.png");
        std::fs::write(&text, "not an image").unwrap();
        assert_eq!(decode(&text, (1, 1), MAX), Err(DecodeError::Format));
        let jpeg = dir.path().join("j.jpg");
        std::fs::write(&jpeg, [0xFF, 0xD8, 0xFF, 0xC0, 0, 3]).unwrap();
        assert!(matches!(
            decode(&jpeg, (1, 1), MAX),
            Err(DecodeError::Damaged(_))
        ));
        // A limit below the image is a refusal, not an allocation.
        assert!(matches!(
            decode(&good, (16, 16), 100),
            Err(DecodeError::TooLarge { max: 100, .. })
        ));
    }

    #[test]
    fn a_baseline_jpeg_decodes_to_rgb() {
        // A 16×8 JPEG (jpeg-encoder, quality 95): left half red, right half blue.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rb.jpg");
        let rgb: Vec<u8> = (0..16 * 8)
            .flat_map(|i| if i % 16 < 8 { [255, 0, 0] } else { [0, 0, 255] })
            .collect();
        jpeg_encoder::Encoder::new_file(&p, 95)
            .unwrap()
            .encode(&rgb, 16, 8, jpeg_encoder::ColorType::Rgb)
            .unwrap();
        let d = decode(&p, (16, 8), MAX).unwrap();
        assert_eq!((d.channels, d.bits()), (3, 8));
        let Samples::U8(px) = d.samples else {
            panic!("8-bit")
        };
        let at = |x: usize, y: usize| &px[(y * 16 + x) * 3..(y * 16 + x) * 3 + 3];
        assert!(at(2, 4)[0] > 200 && at(2, 4)[2] < 60, "{:?}", at(2, 4));
        assert!(at(13, 4)[2] > 200 && at(13, 4)[0] < 60, "{:?}", at(13, 4));
    }
}

//! `--camera replay:DIR` on folders written by other tools (issue 16, item 5): colour stored
//! RGB or BGR as camera.json says, any resolution, depth in any scale, files named as the tool
//! names them; and every wrong file is an error that names it. The folders here are written
//! with OpenCV directly, not with armlab's recorder, so nothing of our writer is assumed.

use crate::common;
use armlab::camera::image_file::PngData;

use armlab::camera::Camera;
use armlab::camera::replay::ReplayCamera;
use armlab::camera::sim::SimCamera;
use armlab::config::workcell::{Workcell, load_workcell};
use armlab::sim::noise::NoiseModel;
use armlab::sim::render::Scene;
use std::path::Path;

/// The stock workcell as a 640×480 camera would see it (the L515's lens read out at half width,
/// the 4:3 crop), default noise.
fn vga_frame(w: &Workcell) -> armlab::camera::Frame {
    let k = w.intrinsics.resized(640, 480);
    let scene = Scene::from_workcell(w).unwrap();
    let mut cam = SimCamera::new(
        scene,
        k,
        w.camera,
        w.depth_scale,
        NoiseModel::default_with_seed(4),
        2,
    );
    cam.frame(0.0).unwrap()
}

/// Writes `bytes` (rows of `channels` bytes a pixel) as a PNG at `path` as `cv2.imwrite` would:
/// it takes 3- and 4-channel bytes as B, G, R (A), so the file holds them reversed.
fn write_u8(path: &Path, bytes: &[u8], channels: i32, height: usize) {
    let n = channels as usize;
    let width = bytes.len() / n / height;
    let f = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(f, width as u32, height as u32);
    enc.set_color(match n {
        1 => png::ColorType::Grayscale,
        2 => png::ColorType::GrayscaleAlpha,
        3 => png::ColorType::Rgb,
        _ => png::ColorType::Rgba,
    });
    let data: Vec<u8> = if n >= 3 {
        bytes
            .chunks_exact(n)
            .flat_map(|p| {
                let mut q = p.to_vec();
                q.swap(0, 2);
                q
            })
            .collect()
    } else {
        bytes.to_vec()
    };
    enc.write_header().unwrap().write_image_data(&data).unwrap();
}

/// Writes 16-bit counts as a single-channel 16-bit PNG.
fn write_u16(path: &Path, depth: &[u16], height: usize) {
    let size = (depth.len() / height, height);
    armlab::camera::image_file::write_png(path, size, PngData::Grey16(depth), false).unwrap();
}

/// A folder as a student's Python (cv2) would leave it: RGB bytes handed to imwrite (so red and
/// blue are swapped in the files), depth re-scaled to whole millimetres, Intel-viewer-like
/// names, an explicit file list, camera.json written by hand.
fn foreign_folder(dir: &Path, f: &armlab::camera::Frame) {
    std::fs::create_dir_all(dir).unwrap();
    // imwrite takes memory as B, G, R: handing it R, G, B swaps the two in the file.
    write_u8(&dir.join("take_Color_0001.png"), &f.rgb, 3, f.height);
    let mm: Vec<u16> = f
        .depth
        .iter()
        .map(|d| (f64::from(*d) * f.depth_scale).round() as u16)
        .collect();
    write_u16(&dir.join("take_Depth_0001.png"), &mm, f.height);
    let k = f.intrinsics;
    let json = format!(
        r#"{{
  "intrinsics": {{"width": {}, "height": {}, "fx": {}, "fy": {}, "cx": {}, "cy": {},
                  "dist": [{}, {}, {}, {}, {}]}},
  "depth_scale": 1.0,
  "color_order": "bgr",
  "files": [["take_Color_0001.png", "take_Depth_0001.png"]]
}}"#,
        k.width,
        k.height,
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        k.dist[0],
        k.dist[1],
        k.dist[2],
        k.dist[3],
        k.dist[4]
    );
    std::fs::write(dir.join("camera.json"), json).unwrap();
}

#[test]
fn a_bgr_folder_at_another_resolution_replays_true_colours_and_depth() {
    let w = load_workcell("workcell").unwrap();
    let f = vga_frame(&w);
    let dir = tempfile::tempdir().unwrap();
    foreign_folder(dir.path(), &f);
    let mut cam = ReplayCamera::open(dir.path()).unwrap();
    assert_eq!(cam.intrinsics(), f.intrinsics);
    let g = cam.frame(0.0).unwrap();
    assert_eq!((g.width, g.height), (640, 480));
    assert_eq!(g.rgb, f.rgb, "colours come back true, not swapped");
    assert_eq!(g.depth_scale, 1.0);
    let worst = f
        .depth
        .iter()
        .zip(&g.depth)
        .map(|(a, b)| (f64::from(*a) * f.depth_scale - f64::from(*b)).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 0.5, "depth within the mm rounding: {worst} mm");
}

/// The binary, from a folder outside the repo, on the foreign folder: the calibration and the
/// blocks as a student would get them.
#[test]
fn the_binary_calibrates_and_finds_the_blocks_on_a_foreign_vga_folder() {
    let w = load_workcell("workcell").unwrap();
    let f = vga_frame(&w);
    let tmp = tempfile::tempdir().unwrap();
    let frames = tmp.path().join("from_python");
    foreign_folder(&frames, &f);
    let script = r#"
local ok, msg = calib.from_tags()
print("CALIB " .. tostring(ok) .. " " .. msg)
-- As calibrate.lua does: the depth bias of the camera, fitted on the board.
print("DEPTH " .. select(2, calib.fit_depth()))
local blocks = assert(vision.blocks())
for _, b in ipairs(assert(vision.blocks{all=true})) do if b.why then print(string.format("WHY %s %.1f %.1f %s", b.colour, b.x or 0, b.y or 0, b.why)) end end
for _, b in ipairs(blocks) do
  print(string.format("BLOCK %s %.2f %.2f %.2f", b.colour, b.x, b.y, b.z))
end
"#;
    std::fs::write(tmp.path().join("probe.lua"), script).unwrap();
    let out = common::bin::armlab()
        .args([
            "run",
            "probe.lua",
            "--headless",
            "--speed",
            "max",
            "--camera",
        ])
        .arg(format!("replay:{}", frames.display()))
        .current_dir(tmp.path())
        .env("HOME", tmp.path())
        .env_remove("ARMLAB_ROOT")
        .output();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{text}");
    assert!(text.contains("CALIB true"), "{text}");
    let seen: Vec<(String, f64, f64, f64)> = text
        .lines()
        .filter_map(|l| l.split("BLOCK ").nth(1))
        .map(|l| {
            let p: Vec<&str> = l.split_whitespace().collect();
            (
                p[0].to_string(),
                p[1].parse().unwrap(),
                p[2].parse().unwrap(),
                p[3].parse().unwrap(),
            )
        })
        .collect();
    let mut worst = 0.0f64;
    let mut worst_top = 0.0f64;
    for b in &w.blocks {
        let top = b.base[2] + b.size;
        let covered = w.blocks.iter().any(|o| {
            (o.base[2] - top).abs() < 1.0
                && (o.base[0] - b.base[0]).hypot(o.base[1] - b.base[1]) < b.size / 2.0
        });
        if covered {
            continue;
        }
        let hit = seen
            .iter()
            .find(|s| (s.1 - b.base[0]).hypot(s.2 - b.base[1]) < 10.0)
            .unwrap_or_else(|| panic!("{b:?} not found at 640×480 in\n{text}"));
        assert_eq!(hit.0, b.colour.name(), "{b:?}: {text}");
        let e = (hit.1 - b.base[0]).hypot(hit.2 - b.base[1]);
        worst = worst.max(e);
        eprintln!(
            "{:?} {} at ({:.1}, {:.1}) top {top}: seen at ({:.1}, {:.1}) top {:.1}",
            b.colour, b.size, b.base[0], b.base[1], hit.1, hit.2, hit.3
        );
        worst_top = worst_top.max((hit.3 - top).abs());
    }
    eprintln!(
        "640×480 BGR folder: {} blocks seen, worst centre {worst:.2} mm",
        seen.len()
    );
    assert!(worst < 3.0, "worst centre {worst} mm");
    assert!(worst_top < 4.0, "worst top {worst_top} mm");
}

/// Opens `dir` after `edit` spoiled it; the error text.
fn spoiled(edit: impl FnOnce(&Path)) -> String {
    let w = load_workcell("workcell").unwrap();
    let f = vga_frame_cached(&w);
    let dir = tempfile::tempdir().unwrap();
    foreign_folder(dir.path(), f);
    edit(dir.path());
    match ReplayCamera::open(dir.path()) {
        Ok(_) => panic!("opened a spoiled folder"),
        Err(e) => e.to_string(),
    }
}

fn vga_frame_cached(w: &Workcell) -> &'static armlab::camera::Frame {
    static F: std::sync::OnceLock<armlab::camera::Frame> = std::sync::OnceLock::new();
    F.get_or_init(|| vga_frame(w))
}

fn edit_json(dir: &Path, from: &str, to: &str) {
    let p = dir.join("camera.json");
    let s = std::fs::read_to_string(&p).unwrap();
    assert!(s.contains(from), "{s}");
    std::fs::write(&p, s.replace(from, to)).unwrap();
}

#[test]
fn wrong_folders_are_errors_that_name_the_file_and_the_fix() {
    let e = spoiled(|d| edit_json(d, r#""width": 640"#, r#""width": 1280"#));
    assert!(
        e.contains("take_Color_0001.png is 640×480") && e.contains("for 1280×480"),
        "{e}"
    );
    let e = spoiled(|d| {
        let g = vec![0u8; 640 * 480];
        write_u8(&d.join("take_Depth_0001.png"), &g, 1, 480);
    });
    assert!(
        e.contains("take_Depth_0001.png is not single-channel 16-bit") && e.contains("8-bit"),
        "{e}"
    );
    let e = spoiled(|d| write_u16(&d.join("take_Depth_0001.png"), &vec![0u16; 320 * 240], 240));
    assert!(
        e.contains("is 320×240") && e.contains("aligned to colour"),
        "{e}"
    );
    let e =
        spoiled(|d| std::fs::write(d.join("take_Depth_0001.png"), b"not a png at all").unwrap());
    assert!(e.contains("take_Depth_0001.png (not an image"), "{e}");
    let e = spoiled(|d| std::fs::remove_file(d.join("take_Color_0001.png")).unwrap());
    assert!(
        e.contains("cannot read") && e.contains("take_Color_0001.png"),
        "{e}"
    );
    let e = spoiled(|d| write_u16(&d.join("take_Color_0001.png"), &vec![0u16; 640 * 480], 480));
    assert!(e.contains("take_Color_0001.png has 1 channel"), "{e}");
    let e = spoiled(|d| edit_json(d, r#""depth_scale": 1.0"#, r#""depth_scale": 0.00025"#));
    assert!(
        e.contains("looks like metres") && e.contains("write 0.25"),
        "{e}"
    );
    let e = spoiled(|d| edit_json(d, r#""color_order": "bgr""#, r#""colour_order": "bgr""#));
    assert!(
        e.contains("colour_order") && e.contains("color_order"),
        "{e}"
    );
    let e = spoiled(|d| edit_json(d, r#""color_order": "bgr""#, r#""color_order": "yuv""#));
    assert!(e.contains("yuv"), "{e}");
    let e = spoiled(|d| edit_json(d, r#""fx": "#, r#""fx": -"#));
    assert!(
        e.contains("fx") && e.contains("positive focal length"),
        "{e}"
    );
    let e = spoiled(|d| {
        edit_json(d, r#""files""#, r#""frames": 3, "files""#);
    });
    assert!(e.contains("frames says 3 but files lists 1"), "{e}");
    // Hostile headers: a count no folder holds, frames too small to be a camera's, files
    // outside the folder, a FIFO for camera.json.
    let e = spoiled(|d| {
        edit_json(
            d,
            r#""files": [["take_Color_0001.png", "take_Depth_0001.png"]]"#,
            r#""frames": 1000000000000"#,
        );
    });
    assert!(e.contains("at most 1000000 frames"), "{e}");
    let e = spoiled(|d| {
        edit_json(
            d,
            r#""files": [["take_Color_0001.png", "take_Depth_0001.png"]]"#,
            r#""frames": 5"#,
        );
    });
    assert!(
        e.contains("frames says 5 but") && e.contains("frame_00004_rgb.png"),
        "{e}"
    );
    let e = spoiled(|d| {
        edit_json(
            d,
            r#""width": 640, "height": 480"#,
            r#""width": 1, "height": 1"#,
        )
    });
    assert!(e.contains("1×1 is not a camera's image size"), "{e}");
    let e = spoiled(|d| edit_json(d, r#"["take_Color_0001.png""#, r#"["/etc/passwd""#));
    assert!(e.contains("outside"), "{e}");
    let e = spoiled(|d| {
        edit_json(
            d,
            r#"["take_Color_0001.png""#,
            r#"["../take_Color_0001.png""#,
        )
    });
    assert!(e.contains("outside"), "{e}");
    let e = spoiled(|d| {
        std::fs::remove_file(d.join("camera.json")).unwrap();
        let c = std::ffi::CString::new(d.join("camera.json").to_str().unwrap()).unwrap();
        // SAFETY: mkfifo on a path in our own temporary folder.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    });
    assert!(e.contains("not a regular file"), "{e}");
}

/// armlab's own recordings (no `files`, no `color_order`) still open, and a folder of numbered
/// frames without `frames` plays as many as are there.
#[test]
fn numbered_frames_without_a_count_play_as_many_as_there_are() {
    let w = load_workcell("workcell").unwrap();
    let f = vga_frame_cached(&w);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    for i in 0..3 {
        // True colours in the file: OpenCV's memory order is B, G, R.
        let bgr: Vec<u8> = f
            .rgb
            .chunks_exact(3)
            .flat_map(|c| [c[2], c[1], c[0]])
            .collect();
        write_u8(&p.join(format!("frame_{i:05}_rgb.png")), &bgr, 3, f.height);
        write_u16(
            &p.join(format!("frame_{i:05}_depth.png")),
            &f.depth,
            f.height,
        );
    }
    let k = serde_json::to_string(&f.intrinsics).unwrap();
    std::fs::write(
        p.join("camera.json"),
        format!(r#"{{"intrinsics": {k}, "depth_scale": {}}}"#, f.depth_scale),
    )
    .unwrap();
    let mut cam = ReplayCamera::open(p).unwrap();
    let seqs: Vec<u64> = (0..4)
        .map(|i| cam.frame(f64::from(i)).unwrap().seq)
        .collect();
    assert_eq!(seqs, vec![1, 2, 3, 4]);
    assert_eq!(cam.frame(0.0).unwrap().rgb, f.rgb);
}

/// A generated corpus of hostile recordings: camera.json with keys replaced by hostile values
/// (huge and negative counts, sizes of 0, 1 and 2^32, NaN-like strings, paths out of the
/// folder, wrong types) and frame files replaced by hostile images (1×1 and 2×2 frames, a
/// pixel short, wrong channels, empty, text, cut in half, and headers that claim 30000 ×
/// 30000 or the largest size camera.json allows while holding nothing). Each folder either
/// opens and plays frames of its declared size, or is refused with a message that names a
/// file of the folder; nothing crashes, and nothing is allocated from a size before it is
/// checked (a 30000 × 30000 header would cost 2.7 GB).
mod hostile_headers {
    use super::*;
    use proptest::prelude::*;
    use serde_json::{Value, json};

    const SIDE: (usize, usize) = (64, 48);

    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = !0u32;
        for b in bytes {
            c ^= u32::from(*b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    (c >> 1) ^ 0xEDB8_8320
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    /// A PNG of only a signature and an IHDR (valid CRC) that claims `w` × `h`.
    fn header_only_png(w: u32, h: u32, colour_type: u8, bits: u8) -> Vec<u8> {
        let mut b = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
        let mut chunk = b"IHDR".to_vec();
        chunk.extend_from_slice(&w.to_be_bytes());
        chunk.extend_from_slice(&h.to_be_bytes());
        chunk.extend_from_slice(&[bits, colour_type, 0, 0, 0]);
        b.extend_from_slice(&13u32.to_be_bytes());
        b.extend_from_slice(&chunk);
        b.extend_from_slice(&crc32(&chunk).to_be_bytes());
        b
    }

    fn colour(w: usize, h: usize) -> Vec<u8> {
        (0..w * h * 3).map(|i| (i * 31 % 251) as u8).collect()
    }

    fn base_folder(dir: &Path) -> Value {
        for i in 0..3 {
            write_u8(
                &dir.join(format!("frame_{i:05}_rgb.png")),
                &colour(SIDE.0, SIDE.1),
                3,
                SIDE.1,
            );
            let d: Vec<u16> = (0..SIDE.0 * SIDE.1).map(|p| (p * 7 + i) as u16).collect();
            write_u16(&dir.join(format!("frame_{i:05}_depth.png")), &d, SIDE.1);
        }
        json!({
            "intrinsics": {"width": 64, "height": 48, "fx": 60.0, "fy": 60.0, "cx": 32.0,
                           "cy": 24.0, "dist": [0.0, 0.0, 0.0, 0.0, 0.0]},
            "depth_scale": 0.25,
            "frames": 3
        })
    }

    const KEYS: &[&str] = &[
        "intrinsics.width",
        "intrinsics.height",
        "intrinsics.fx",
        "intrinsics.fy",
        "intrinsics.cx",
        "intrinsics.cy",
        "intrinsics.dist",
        "intrinsics",
        "depth_scale",
        "frames",
        "color_order",
        "files",
        "surprise",
    ];

    fn hostile_value() -> impl Strategy<Value = Option<Value>> {
        let fixed = [
            json!(null),
            json!(0),
            json!(1),
            json!(2),
            json!(-1),
            json!(63),
            json!(4096),
            json!(4097),
            json!(30000),
            json!(1_000_000),
            json!(1_000_001),
            json!(1_000_000_000_000u64),
            json!(u64::MAX),
            json!(i64::MIN),
            json!(4_294_967_296u64),
            json!(1e308),
            json!(-1e308),
            json!(1e-300),
            json!(0.5),
            json!(""),
            json!("NaN"),
            json!("bgr"),
            json!("yuv"),
            json!("../frame_00000_rgb.png"),
            json!("/etc/passwd"),
            json!([]),
            json!([0.0, 0.0]),
            json!([["frame_00000_rgb.png", "frame_00000_depth.png"]]),
            json!([["frame_00002_rgb.png", "frame_00000_depth.png"]]),
            json!([["/dev/zero", "frame_00000_depth.png"]]),
            json!([["frame_00000_rgb.png"]]),
            json!({}),
            json!({"width": 1, "height": 1, "fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0,
                   "dist": [0.0, 0.0, 0.0, 0.0, 0.0]}),
            json!({"width": 4096, "height": 4096, "fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0,
                   "dist": [0.0, 0.0, 0.0, 0.0, 0.0]}),
        ];
        prop_oneof![
            1 => Just(None),
            6 => proptest::sample::select(fixed.to_vec()).prop_map(Some),
            1 => any::<i64>().prop_map(|v| Some(json!(v))),
            1 => any::<f64>().prop_map(|v| Some(serde_json::Number::from_f64(v).map_or(json!(null), Value::Number))),
        ]
    }

    /// What may replace a frame file.
    #[derive(Clone, Debug)]
    enum Image {
        Tiny(usize, usize),
        Grey16(usize, usize),
        Empty,
        Text,
        CutInHalf,
        Claims(u32, u32),
        Jpeg,
    }

    fn hostile_image() -> impl Strategy<Value = Image> {
        prop_oneof![
            Just(Image::Tiny(1, 1)),
            Just(Image::Tiny(2, 2)),
            Just(Image::Tiny(63, 48)),
            Just(Image::Grey16(1, 1)),
            Just(Image::Grey16(64, 48)),
            Just(Image::Empty),
            Just(Image::Text),
            Just(Image::CutInHalf),
            Just(Image::Claims(30000, 30000)),
            Just(Image::Claims(4096, 4096)),
            Just(Image::Claims(64, 48)),
            Just(Image::Claims(0, 0)),
            Just(Image::Jpeg),
        ]
    }

    fn spoil(path: &Path, img: &Image) {
        match img {
            Image::Tiny(w, h) => write_u8(path, &colour(*w, *h), 3, *h),
            Image::Grey16(w, h) => write_u16(path, &vec![500u16; w * h], *h),
            Image::Empty => std::fs::write(path, b"").unwrap(),
            Image::Text => std::fs::write(path, b"depth 1 2 3\n").unwrap(),
            Image::CutInHalf => {
                let b = std::fs::read(path).unwrap();
                std::fs::write(path, &b[..b.len() / 2]).unwrap();
            }
            Image::Claims(w, h) => std::fs::write(path, header_only_png(*w, *h, 2, 8)).unwrap(),
            Image::Jpeg => {
                let pixels = colour(SIDE.0, SIDE.1);
                let enc = jpeg_encoder::Encoder::new_file(path, 90).unwrap();
                enc.encode(
                    &pixels,
                    SIDE.0 as u16,
                    SIDE.1 as u16,
                    jpeg_encoder::ColorType::Bgr,
                )
                .unwrap();
            }
        }
    }

    fn set(meta: &mut Value, key: &str, v: Option<Value>) {
        let (obj, last) = match key.split_once('.') {
            Some((a, b)) => (&mut meta[a], b),
            None => (&mut *meta, key),
        };
        if let Some(o) = obj.as_object_mut() {
            match v {
                Some(v) => {
                    o.insert(last.to_string(), v);
                }
                None => {
                    o.remove(last);
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]
        #[test]
        fn hostile_recordings_are_refused_by_name_or_play_their_declared_frames(
            edits in proptest::collection::vec((proptest::sample::select(KEYS), hostile_value()), 0..3),
            images in proptest::collection::vec((0usize..6, hostile_image()), 0..3),
        ) {
            let tmp = tempfile::tempdir().unwrap();
            let dir = tmp.path();
            let mut meta = base_folder(dir);
            for (key, v) in &edits {
                set(&mut meta, key, v.clone());
            }
            std::fs::write(dir.join("camera.json"), meta.to_string()).unwrap();
            for (k, img) in &images {
                let kind = if k % 2 == 0 { "rgb" } else { "depth" };
                spoil(&dir.join(format!("frame_{:05}_{kind}.png", k / 2)), img);
            }
            match ReplayCamera::open(dir) {
                Err(e) => {
                    let e = e.to_string();
                    prop_assert!(
                        e.contains(dir.to_str().unwrap()),
                        "the error does not name the folder or a file of it: {e}"
                    );
                }
                Ok(mut cam) => {
                    let k = cam.intrinsics();
                    for _ in 0..4 {
                        match cam.frame(0.0) {
                            Ok(f) => {
                                prop_assert_eq!((f.width, f.height), (k.width as usize, k.height as usize));
                                prop_assert_eq!(f.rgb.len(), f.width * f.height * 3);
                                prop_assert_eq!(f.depth.len(), f.width * f.height);
                                prop_assert!(f.width >= 64 && f.height >= 48);
                            }
                            Err(e) => {
                                let e = e.to_string();
                                prop_assert!(e.contains(dir.to_str().unwrap()), "{e}");
                            }
                        }
                    }
                }
            }
        }
    }
}

//! The camera model: pinhole intrinsics (px) with OpenCV's lens distortion (radial k1, k2, k3,
//! tangential p1, p2), the camera's pose (world → camera, with the inverse kept), projection
//! and deprojection. OpenCV's pixel convention: pixel centres at integers.
//!
//! `ray` takes an observed (distorted) pixel to its undistorted direction and `project` applies
//! the distortion, so every user of the model works on the camera's real images.

use crate::kin::pose::Frame;
use nalgebra::{Matrix3, Vector3};

/// A camera pose that cannot be made as asked (looking at its own position, or along world x).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct PoseError(pub String);

/// Intrinsics: pinhole and lens distortion.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Intrinsics {
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal length x (px).
    pub fx: f64,
    /// Focal length y (px).
    pub fy: f64,
    /// Principal point x (px).
    pub cx: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Lens distortion in OpenCV's order (k1, k2, p1, p2, k3); zeros for none.
    #[serde(default)]
    pub dist: [f64; 5],
}

impl Intrinsics {
    /// The 3×3 camera matrix K.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// True if the lens distorts.
    pub fn has_distortion(&self) -> bool {
        self.dist.iter().any(|d| *d != 0.0)
    }

    /// The same lens on a sensor read out at `width × height` (px): scaled by the width ratio
    /// (square pixels), the height cropped or padded about the middle, as a camera's lower
    /// resolution modes do (1280×720 → 640×480 keeps the width's field of view). Distortion
    /// is in normalised coordinates and stays.
    pub fn resized(&self, width: u32, height: u32) -> Intrinsics {
        let s = f64::from(width) / f64::from(self.width);
        Intrinsics {
            width,
            height,
            fx: self.fx * s,
            fy: self.fy * s,
            cx: (self.cx + 0.5) * s - 0.5,
            cy: (self.cy + 0.5) * s - 0.5 + (f64::from(height) - f64::from(self.height) * s) / 2.0,
            dist: self.dist,
        }
    }

    /// These intrinsics without the distortion (the ideal pinhole camera).
    pub fn pinhole(&self) -> Intrinsics {
        Intrinsics {
            dist: [0.0; 5],
            ..*self
        }
    }

    /// OpenCV's distortion of normalised image coordinates (x, y) = (X/Z, Y/Z).
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// The normalised coordinates whose distortion is (xd, yd): Newton's method on the
    /// distortion (a few steps reach 1e-12; the lab's lenses are far from folding over).
    pub fn undistort(&self, xd: f64, yd: f64) -> (f64, f64) {
        if !self.has_distortion() {
            return (xd, yd);
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..20 {
            let (fx, fy) = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex.abs() < 1e-14 && ey.abs() < 1e-14 {
                break;
            }
            // The distortion's Jacobian, by hand (the ray map undistorts a quarter of a
            // million points per camera, central differences cost four more distortions).
            let [k1, k2, p1, p2, k3] = self.dist;
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            // d(radial)/d(r2).
            let dr = k1 + r2 * (2.0 * k2 + 3.0 * r2 * k3);
            let j11 = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x;
            let j12 = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
            let j21 = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
            let j22 = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x;
            let det = j11 * j22 - j12 * j21;
            if det.abs() < 1e-12 {
                break;
            }
            x -= (j22 * ex - j12 * ey) / det;
            y -= (-j21 * ex + j11 * ey) / det;
        }
        (x, y)
    }

    /// The camera-frame direction (z = 1) of the light seen at pixel (u, v).
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let (x, y) = self.undistort((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        Vector3::new(x, y, 1.0)
    }

    /// The pixel where normalised coordinates (x, y) are seen.
    pub fn pixel(&self, x: f64, y: f64) -> (f64, f64) {
        let (xd, yd) = self.distort(x, y);
        (self.fx * xd + self.cx, self.fy * yd + self.cy)
    }

    /// A table of rays for fast per-pixel use (see [`RayMap`]), built once per set of
    /// intrinsics and shared (renders and block detection ask for it every frame).
    pub fn ray_map(&self) -> std::sync::Arc<RayMap> {
        static CACHE: std::sync::Mutex<Vec<std::sync::Arc<RayMap>>> =
            std::sync::Mutex::new(Vec::new());
        let mut cache = CACHE.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(m) = cache.iter().find(|m| m.k == *self) {
            return m.clone();
        }
        let m = std::sync::Arc::new(RayMap::new(self));
        // A few cameras at most; keep the newest.
        if cache.len() >= 4 {
            cache.remove(0);
        }
        cache.push(m.clone());
        m
    }
}

/// Undistorted rays on a grid every [`RayMap::STEP`] px, bilinearly interpolated: the
/// distortion is smooth, so the interpolation is within 0.005 px of the exact ray (tested) at a
/// small fraction of its cost. Without distortion it is exact.
#[derive(Clone, Debug)]
pub struct RayMap {
    k: Intrinsics,
    nx: usize,
    ny: usize,
    xy: Vec<[f64; 2]>,
}

impl RayMap {
    /// Grid spacing (px).
    pub const STEP: f64 = 2.0;

    fn new(k: &Intrinsics) -> RayMap {
        if !k.has_distortion() {
            return RayMap {
                k: *k,
                nx: 0,
                ny: 0,
                xy: Vec::new(),
            };
        }
        // Nodes from −STEP to past the far edge, so every pixel (and sub-pixel) is inside.
        let nx = (k.width as f64 / Self::STEP).ceil() as usize + 3;
        let ny = (k.height as f64 / Self::STEP).ceil() as usize + 3;
        let mut xy = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let u = (i as f64 - 1.0) * Self::STEP;
                let v = (j as f64 - 1.0) * Self::STEP;
                let r = k.ray(u, v);
                xy.push([r.x, r.y]);
            }
        }
        RayMap { k: *k, nx, ny, xy }
    }

    /// The camera-frame direction (z = 1) seen at pixel (u, v).
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        if self.xy.is_empty() {
            return Vector3::new(
                (u - self.k.cx) / self.k.fx,
                (v - self.k.cy) / self.k.fy,
                1.0,
            );
        }
        let ([p00, p10, p01, p11], fx, fy) = self.cell(u, v);
        let lerp = |c: usize| {
            let top = p00[c] + (p10[c] - p00[c]) * fx;
            let bottom = p01[c] + (p11[c] - p01[c]) * fx;
            top + (bottom - top) * fy
        };
        Vector3::new(lerp(0), lerp(1), 1.0)
    }

    /// The ray at pixel (u, v) (as [`RayMap::ray`]) and how its x and y (z stays 1) change
    /// per pixel along u and along v there: a renderer's samples inside one pixel are then a
    /// multiply-add each instead of a lookup (the map is smooth: over a pixel the rays stay
    /// within 0.01 px of the exact rays, tested). Exact without distortion.
    pub fn ray_with_steps(&self, u: f64, v: f64) -> (Vector3<f64>, [f64; 2], [f64; 2]) {
        if self.xy.is_empty() {
            return (
                self.ray(u, v),
                [1.0 / self.k.fx, 0.0],
                [0.0, 1.0 / self.k.fy],
            );
        }
        let ([p00, p10, p01, p11], fx, fy) = self.cell(u, v);
        let mut ray = [0.0; 2];
        let (mut du, mut dv) = ([0.0; 2], [0.0; 2]);
        for c in 0..2 {
            let top = p00[c] + (p10[c] - p00[c]) * fx;
            let bottom = p01[c] + (p11[c] - p01[c]) * fx;
            ray[c] = top + (bottom - top) * fy;
            // The bilinear patch's slopes at (fx, fy), per pixel.
            let left = p00[c] + (p01[c] - p00[c]) * fy;
            let right = p10[c] + (p11[c] - p10[c]) * fy;
            du[c] = (right - left) / Self::STEP;
            dv[c] = (bottom - top) / Self::STEP;
        }
        (Vector3::new(ray[0], ray[1], 1.0), du, dv)
    }

    /// The grid cell around pixel (u, v) of a distorted map: its four nodes' rays (x, y) —
    /// top-left, top-right, bottom-left, bottom-right — and where (u, v) lies in it (0–1 each).
    fn cell(&self, u: f64, v: f64) -> ([[f64; 2]; 4], f64, f64) {
        let gx = (u / Self::STEP + 1.0).clamp(0.0, (self.nx - 2) as f64);
        let gy = (v / Self::STEP + 1.0).clamp(0.0, (self.ny - 2) as f64);
        // Both are clamped to ≥ 0, so truncation is the floor (and no libm call: this runs
        // once or more a rendered pixel).
        let (i, j) = (gx as usize, gy as usize);
        let (i, j) = (i.min(self.nx - 2), j.min(self.ny - 2));
        let at = |a: usize, b: usize| self.xy[b * self.nx + a];
        (
            [at(i, j), at(i + 1, j), at(i, j + 1), at(i + 1, j + 1)],
            gx - i as f64,
            gy - j as f64,
        )
    }
}

/// A depth sensor beside the colour camera, as a RealSense has one: its own image and where it
/// sits (`[camera.depth]` in the workcell).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthSensor {
    /// Its image (px); no lens distortion.
    pub intrinsics: Intrinsics,
    /// Depth sensor → colour camera (`p_colour = R·p_depth + t`, mm).
    pub depth_to_colour: Frame,
}

impl DepthSensor {
    /// A sensor that sees through the colour camera itself (depth already aligned).
    pub fn aligned(colour: &Intrinsics) -> DepthSensor {
        DepthSensor {
            intrinsics: *colour,
            depth_to_colour: Frame::IDENTITY,
        }
    }

    /// Where it is, given the colour camera's pose.
    pub fn pose(&self, colour: &CameraPose) -> CameraPose {
        // world → depth = (depth → colour)⁻¹ ∘ (world → colour).
        CameraPose::from_world_to_camera(
            self.depth_to_colour.inverse().mul(colour.world_to_camera()),
        )
    }
}

/// Where the camera is: world → camera (`p_cam = R·p_world + t`) and its inverse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPose {
    world_to_camera: Frame,
    camera_to_world: Frame,
}

impl CameraPose {
    /// From the world → camera transform (the extrinsic matrix).
    pub fn from_world_to_camera(w2c: Frame) -> CameraPose {
        CameraPose {
            world_to_camera: w2c,
            camera_to_world: w2c.inverse(),
        }
    }

    /// A camera at `position` (mm) looking at `target`, with the image's "up" toward world −x
    /// (the arm's side of the board) as far as the view direction allows.
    pub fn look_at(position: Vector3<f64>, target: Vector3<f64>) -> Result<CameraPose, PoseError> {
        let z = target - position;
        if z.norm() < 1e-9 {
            return Err(PoseError(
                "the camera cannot look at its own position".into(),
            ));
        }
        let z = z.normalize();
        // Image y (down) toward world +x, x = y × z.
        let down = Vector3::x() - z * z.dot(&Vector3::x());
        if down.norm() < 1e-6 {
            return Err(PoseError("the camera must not look along world x".into()));
        }
        let y = down.normalize();
        let x = y.cross(&z);
        let r_cw = Matrix3::from_columns(&[x, y, z]);
        let c2w = Frame::new(r_cw, position);
        Ok(CameraPose {
            world_to_camera: c2w.inverse(),
            camera_to_world: c2w,
        })
    }

    /// World → camera.
    pub fn world_to_camera(&self) -> &Frame {
        &self.world_to_camera
    }

    /// Camera → world.
    pub fn camera_to_world(&self) -> &Frame {
        &self.camera_to_world
    }

    /// The camera's position in the world (mm).
    pub fn position(&self) -> Vector3<f64> {
        self.camera_to_world.p
    }

    /// The optical axis in the world.
    pub fn axis(&self) -> Vector3<f64> {
        self.camera_to_world.r.column(2).into_owned()
    }
}

/// Projects a world point (mm) to (u, v) pixels and its camera depth z (mm); `None` behind
/// the camera.
pub fn project(k: &Intrinsics, pose: &CameraPose, p: &Vector3<f64>) -> Option<(f64, f64, f64)> {
    let c = pose.world_to_camera().apply(p);
    if c.z <= 1e-9 {
        return None;
    }
    let (u, v) = k.pixel(c.x / c.z, c.y / c.z);
    Some((u, v, c.z))
}

/// Pixel (u, v) at camera depth z (mm) → world point (mm): X = x·Z, Y = y·Z with (x, y) the
/// undistorted normalised coordinates of the pixel (X = (u − cx)·Z/fx, Y = (v − cy)·Z/fy without
/// distortion).
pub fn deproject(k: &Intrinsics, pose: &CameraPose, u: f64, v: f64, z: f64) -> Vector3<f64> {
    pose.camera_to_world().apply(&(k.ray(u, v) * z))
}

/// Where pixel (u, v)'s ray meets the world plane z = `level` (mm): its (x, y), or `None` for a
/// ray parallel to the plane or one that meets it behind the camera.
pub fn on_plane(k: &Intrinsics, pose: &CameraPose, u: f64, v: f64, level: f64) -> Option<[f64; 2]> {
    let c2w = pose.camera_to_world();
    let d = c2w.r * k.ray(u, v);
    if d.z.abs() < 1e-9 {
        return None;
    }
    let t = (level - c2w.p.z) / d.z;
    (t > 0.0).then(|| {
        let p = c2w.p + d * t;
        [p.x, p.y]
    })
}

/// Grey levels (ITU-R 601 luma) of RGB pixels, row-major.
pub fn grey_of(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3)
        .map(|p| ((299 * p[0] as u32 + 587 * p[1] as u32 + 114 * p[2] as u32 + 500) / 1000) as u8)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resized_readout_sees_the_same_rays_at_scaled_pixels() {
        let k = Intrinsics {
            width: 1280,
            height: 720,
            fx: 938.6,
            fy: 938.5,
            cx: 662.6,
            cy: 364.9,
            dist: [0.13, -0.25, 0.005, 0.008, 0.0],
        };
        let pose = CameraPose::from_world_to_camera(Frame::translation(0.0, 0.0, 1000.0));
        for (w, h) in [(640, 480), (848, 480), (1920, 1080)] {
            let r = k.resized(w, h);
            let s = f64::from(w) / 1280.0;
            let pad = (f64::from(h) - 720.0 * s) / 2.0;
            for p in [
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(210.0, -120.0, 30.0),
            ] {
                let (u, v, _) = project(&k, &pose, &p).unwrap();
                let (u2, v2, _) = project(&r, &pose, &p).unwrap();
                // Pixel centres at integers: the image edge (−0.5) scales to the edge.
                assert!((u2 - ((u + 0.5) * s - 0.5)).abs() < 1e-9, "{w}×{h} u");
                assert!((v2 - ((v + 0.5) * s - 0.5 + pad)).abs() < 1e-9, "{w}×{h} v");
            }
        }
    }

    #[test]
    fn project_deproject_round_trip_and_direction() {
        let k = Intrinsics {
            width: 1280,
            height: 720,
            fx: 900.0,
            fy: 900.0,
            cx: 640.0,
            cy: 360.0,
            dist: [0.0; 5],
        };
        let pose = CameraPose::look_at(
            Vector3::new(500.0, 0.0, 1000.0),
            Vector3::new(200.0, 0.0, 0.0),
        )
        .unwrap();
        let target = Vector3::new(200.0, 0.0, 0.0);
        let (u, v, z) = project(&k, &pose, &target).unwrap();
        assert!(
            (u - 640.0).abs() < 1e-9 && (v - 360.0).abs() < 1e-9,
            "the look-at point is the centre"
        );
        let back = deproject(&k, &pose, u, v, z);
        assert!((back - target).norm() < 1e-9);
        // Down in the image is toward world +x.
        let (_, v2, _) = project(&k, &pose, &Vector3::new(300.0, 0.0, 0.0)).unwrap();
        assert!(v2 > v);
        // The camera is above the board, looking down.
        assert!(pose.axis().z < -0.9);
    }

    fn l515() -> Intrinsics {
        Intrinsics {
            width: 1280,
            height: 720,
            fx: 938.63443,
            fy: 938.46233,
            cx: 662.61742,
            cy: 364.87657,
            dist: [0.132089, -0.248230, 0.005286, 0.008272, 0.0],
        }
    }

    #[test]
    fn distortion_round_trips_and_the_ray_map_matches_the_exact_rays() {
        let k = l515();
        let pose = CameraPose::look_at(
            Vector3::new(500.0, 0.0, 1000.0),
            Vector3::new(200.0, 0.0, 0.0),
        )
        .unwrap();
        let map = k.ray_map();
        let mut worst_map = 0.0f64;
        for v in (0..720).step_by(37) {
            for u in (0..1280).step_by(41) {
                let (u, v) = (u as f64 + 0.3, v as f64 + 0.7);
                // Pixel → ray → point → pixel.
                let p = deproject(&k, &pose, u, v, 900.0);
                let (u2, v2, z) = project(&k, &pose, &p).unwrap();
                assert!((u2 - u).abs() < 1e-8 && (v2 - v).abs() < 1e-8 && (z - 900.0).abs() < 1e-9);
                // The table, in pixels.
                let (a, b) = (k.ray(u, v), map.ray(u, v));
                worst_map = worst_map.max(((a - b).norm()) * k.fx);
            }
        }
        assert!(worst_map < 5e-3, "ray map within {worst_map} px");
        // A pixel's samples from its centre ray and steps, against the exact rays (the
        // renderer's 8 × 8 samples reach ±0.44 px from the centre).
        let mut worst_step = 0.0f64;
        for v in (0..720).step_by(29) {
            for u in (0..1280).step_by(31) {
                let (u, v) = (u as f64, v as f64);
                let (c, du, dv) = map.ray_with_steps(u, v);
                assert_eq!(c, map.ray(u, v), "the centre is the map's ray");
                for (a, b) in [(-0.44, -0.44), (0.44, -0.19), (0.31, 0.44), (-0.06, 0.19)] {
                    let x = c.x + du[0] * a + dv[0] * b;
                    let y = c.y + du[1] * a + dv[1] * b;
                    let exact = k.ray(u + a, v + b);
                    worst_step = worst_step.max((exact.x - x).hypot(exact.y - y) * k.fx);
                }
            }
        }
        // Measured 0.0098 px at the image corners, where the lens bends most.
        assert!(worst_step < 0.015, "stepped samples within {worst_step} px");
        let flat = k.pinhole().ray_map();
        let (c, du, dv) = flat.ray_with_steps(100.0, 50.0);
        assert_eq!(
            (c, du, dv),
            (flat.ray(100.0, 50.0), [1.0 / k.fx, 0.0], [0.0, 1.0 / k.fy])
        );
        // The corners move by pixels: the distortion is real.
        let (u, _) = k.pixel(-0.68, -0.39);
        assert!((u - (k.fx * -0.68 + k.cx)).abs() > 3.0);
    }
}

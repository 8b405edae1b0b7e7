//! The pinhole camera: intrinsics (px), the camera's pose (world → camera, with the inverse
//! kept), projection and deprojection. OpenCV's pixel convention: pixel centres at integers.

use crate::kin::Frame;
use nalgebra::{Matrix3, Vector3};

/// Pinhole intrinsics (no distortion).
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
}

impl Intrinsics {
    /// The 3×3 camera matrix K.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// The camera-frame direction (z = 1) through pixel (u, v).
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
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
    pub fn look_at(position: Vector3<f64>, target: Vector3<f64>) -> Result<CameraPose, String> {
        let z = target - position;
        if z.norm() < 1e-9 {
            return Err("the camera cannot look at its own position".into());
        }
        let z = z.normalize();
        // Image y (down) toward world +x, x = y × z.
        let down = Vector3::x() - z * z.dot(&Vector3::x());
        if down.norm() < 1e-6 {
            return Err("the camera must not look along world x".into());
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
    Some((k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy, c.z))
}

/// Pixel (u, v) at camera depth z (mm) → world point (mm): X = (u − cx)·Z/fx, Y = (v − cy)·Z/fy.
pub fn deproject(k: &Intrinsics, pose: &CameraPose, u: f64, v: f64, z: f64) -> Vector3<f64> {
    pose.camera_to_world().apply(&(k.ray(u, v) * z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_deproject_round_trip_and_direction() {
        let k = Intrinsics {
            width: 1280,
            height: 720,
            fx: 900.0,
            fy: 900.0,
            cx: 640.0,
            cy: 360.0,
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
}

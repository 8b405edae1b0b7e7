//! The `[body]` table of a robot config: the links as capsules between DH frame origins and
//! their paint, as the camera sees the arm (`kin::body` turns them into solids).
use super::BadValue;

/// One link drawn as a capsule from the origin of DH frame `from` to that of frame `to`
/// (0 = the base frame, i = the frame after joint i).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkCapsule {
    /// The frame the capsule starts at.
    pub from: usize,
    /// The frame it ends at.
    pub to: usize,
    /// Its radius (mm).
    pub radius: f64,
}

/// The `[body]` table of a robot config: what the arm looks like to a camera.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyLinks {
    /// The links, base first.
    pub links: Vec<LinkCapsule>,
    /// The links' paint (RGB).
    pub colour: [u8; 3],
    /// The gripper's paint (RGB).
    pub gripper_colour: [u8; 3],
}

impl BodyLinks {
    /// Checks every link against a chain of `joints` joints: frames in range, radii in mm.
    pub fn check(&self, joints: usize) -> Result<(), BadValue> {
        for (i, l) in self.links.iter().enumerate() {
            if l.from > joints || l.to > joints || l.from == l.to {
                return Err(BadValue(format!(
                    "links[{i}] runs from frame {} to frame {}: both must be 0..={joints} and differ",
                    l.from, l.to
                )));
            }
            if !(l.radius.is_finite() && l.radius > 0.0 && l.radius < 500.0) {
                return Err(BadValue(format!(
                    "links[{i}].radius = {}: a radius in mm, above 0 and below 500",
                    l.radius
                )));
            }
        }
        Ok(())
    }
}

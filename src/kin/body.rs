//! The robot's body as solids a ray can hit, at a joint vector: each link a capsule between two
//! frame origins of the standard DH chain (robot config `[body]`), the gripper's palm and
//! fingers as boxes (`[gripper]`). Pure geometry in mm: the simulator draws these in the camera
//! image and vision masks them out of it.

use super::pose::Frame;
use nalgebra::{Matrix3, Vector3};

pub use crate::config::body::{BodyLinks, LinkCapsule};

/// A solid of the arm in the world (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Solid {
    /// The points within `radius` of the segment from `a` to `b`.
    Capsule {
        /// One end of the axis.
        a: Vector3<f64>,
        /// The other end.
        b: Vector3<f64>,
        /// Radius (mm).
        radius: f64,
    },
    /// A box: centre, unit axes as columns, half extents along them.
    Box {
        /// Centre (mm).
        centre: Vector3<f64>,
        /// Unit axes as columns.
        axes: Matrix3<f64>,
        /// Half extents (mm).
        half: Vector3<f64>,
    },
}

impl Solid {
    /// The nearest point ahead of `o` where the ray `o + t·d` (any non-zero `d`) enters the
    /// solid: `t` in units of `d`, and the outward unit normal there.
    pub fn hit(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let t = self.distance(o, d)?;
        Some((t, self.normal_at(&(o + d * t))))
    }

    /// Where the ray enters the solid (`t` in units of `d`), without the normal: what a
    /// renderer asks of every solid near a ray before shading the nearest.
    pub fn distance(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<f64> {
        match self {
            Solid::Capsule { a, b, radius } => capsule_distance(a, b, *radius, o, d),
            Solid::Box { centre, axes, half } => box_distance(centre, axes, half, o, d),
        }
    }

    /// The outward unit normal at a point `p` on the surface.
    pub fn normal_at(&self, p: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Solid::Capsule { a, b, radius } => {
                let ba = b - a;
                let s = ((p - a).dot(&ba) / ba.dot(&ba)).clamp(0.0, 1.0);
                (p - (a + ba * s)) / *radius
            }
            Solid::Box { centre, axes, half } => {
                // The face the point is nearest to.
                let local = axes.transpose() * (p - centre);
                let mut best = (f64::INFINITY, 0, 1.0);
                for i in 0..3 {
                    let gap = half[i] - local[i].abs();
                    if gap < best.0 {
                        best = (gap, i, local[i].signum());
                    }
                }
                axes.column(best.1) * best.2
            }
        }
    }

    /// The same solid grown by `mm` on every side (a mask's margin).
    pub fn inflated(&self, mm: f64) -> Solid {
        match *self {
            Solid::Capsule { a, b, radius } => Solid::Capsule {
                a,
                b,
                radius: radius + mm,
            },
            Solid::Box { centre, axes, half } => Solid::Box {
                centre,
                axes,
                half: half.add_scalar(mm),
            },
        }
    }

    /// Spheres (centre, radius; mm) that together hold the whole solid, none much larger than
    /// its thickness: what culling tests a solid by.
    pub fn bounding_spheres(&self, out: &mut Vec<(Vector3<f64>, f64)>) {
        match *self {
            Solid::Capsule { a, b, radius } => {
                let len = (b - a).norm();
                // Pieces no longer than the radius: each sphere is at most √1.25 of the radius.
                let n = ((len / radius).ceil() as usize).clamp(1, 64);
                let step = len / n as f64;
                let r = ((step / 2.0).powi(2) + radius * radius).sqrt();
                for i in 0..n {
                    out.push((a + (b - a) * ((i as f64 + 0.5) / n as f64), r));
                }
            }
            Solid::Box { centre, half, .. } => out.push((centre, half.norm())),
        }
    }
}

/// Ray against capsule: the body's cylinder, else the nearer end's sphere (`t` in units of
/// `d`).
fn capsule_distance(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    r: f64,
    o: &Vector3<f64>,
    d: &Vector3<f64>,
) -> Option<f64> {
    // The quadratics are written for a direction of any length, so no ray is normalised.
    let dd = d.dot(d);
    if dd == 0.0 {
        return None;
    }
    let ba = b - a;
    let oa = o - a;
    let baba = ba.dot(&ba);
    let bard = ba.dot(d);
    let baoa = ba.dot(&oa);
    let rdoa = d.dot(&oa);
    let oaoa = oa.dot(&oa);
    let qa = baba * dd - bard * bard;
    let qb = baba * rdoa - baoa * bard;
    let qc = baba * oaoa - baoa * baoa - r * r * baba;
    if qa > 1e-12 * baba * dd {
        let h = qb * qb - qa * qc;
        if h < 0.0 {
            // The ray misses the infinite cylinder, and so the end caps inside it: the common
            // case, decided without a square root.
            return None;
        }
        let t = (-qb - h.sqrt()) / qa;
        let y = baoa + t * bard;
        if y > 0.0 && y < baba && t > 0.0 {
            return Some(t);
        }
    }
    // The end caps: whichever sphere the ray meets first ahead of it.
    let mut best: Option<f64> = None;
    for c in [a, b] {
        let oc = o - c;
        let hb = d.dot(&oc);
        let hc = oc.dot(&oc) - r * r;
        let h = hb * hb - dd * hc;
        if h >= 0.0 {
            let t = (-hb - h.sqrt()) / dd;
            if t > 0.0 && best.is_none_or(|bt| t < bt) {
                best = Some(t);
            }
        }
    }
    best
}

/// Ray against box by slabs in the box's frame (`t` in units of `d`).
fn box_distance(
    centre: &Vector3<f64>,
    axes: &Matrix3<f64>,
    half: &Vector3<f64>,
    o: &Vector3<f64>,
    d: &Vector3<f64>,
) -> Option<f64> {
    let lo = axes.transpose() * (o - centre);
    let ld = axes.transpose() * d;
    let (mut t_in, mut t_out) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..3 {
        if ld[i].abs() < 1e-15 {
            if lo[i].abs() > half[i] {
                return None;
            }
            continue;
        }
        let t1 = (-half[i] - lo[i]) / ld[i];
        let t2 = (half[i] - lo[i]) / ld[i];
        t_in = t_in.max(t1.min(t2));
        t_out = t_out.min(t1.max(t2));
    }
    (t_in <= t_out && t_in > 0.0).then_some(t_in)
}

/// The gripper's boxes in the tool frame `tool` with the jaws `half_opening` mm from the
/// middle: two fingers and the palm, named for collision messages.
pub fn gripper_boxes(
    g: &crate::config::gripper::Gripper,
    tool: &Frame,
    half_opening: f64,
) -> [(&'static str, Solid); 3] {
    let r = tool.r;
    let at = |local: Vector3<f64>| tool.p + r * local;
    let z_mid = g.finger_tip_mm - g.finger_len_mm / 2.0;
    let finger = |side: f64| Solid::Box {
        centre: at(Vector3::new(
            0.0,
            side * (half_opening + g.finger_thick_mm / 2.0),
            z_mid,
        )),
        axes: r,
        half: Vector3::new(
            g.finger_wide_mm / 2.0,
            g.finger_thick_mm / 2.0,
            g.finger_len_mm / 2.0,
        ),
    };
    let palm = Solid::Box {
        centre: at(Vector3::new(
            0.0,
            0.0,
            g.finger_tip_mm - g.finger_len_mm - g.palm_len_mm / 2.0,
        )),
        axes: r,
        half: Vector3::new(
            g.palm_depth_mm / 2.0,
            g.palm_width_mm / 2.0,
            g.palm_len_mm / 2.0,
        ),
    };
    [
        ("finger", finger(1.0)),
        ("finger", finger(-1.0)),
        ("palm", palm),
    ]
}

/// A solid with its paint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaintedSolid {
    /// The solid (mm, world).
    pub solid: Solid,
    /// Its colour (RGB).
    pub colour: [u8; 3],
}

/// The arm's links at joints `q` (rad) as capsules, and the gripper at the tool frame with the
/// jaws `half_opening` mm apart from the middle. Empty when the config has no `[body]`.
pub fn arm_solids(
    model: &super::RobotModel,
    q: &[f64],
    half_opening: f64,
) -> Result<Vec<PaintedSolid>, super::JointsError> {
    let Some(body) = model.body() else {
        return Ok(Vec::new());
    };
    let dh = model.dh();
    if q.len() != dh.joints() {
        return Err(super::JointsError {
            expected: dh.joints(),
            got: q.len(),
        });
    }
    let mut origins = Vec::with_capacity(q.len() + 1);
    let mut f = Frame::translation(0.0, 0.0, 0.0);
    origins.push(f.p);
    for (i, qi) in q.iter().enumerate() {
        f = f.mul(&dh.link(i, *qi));
        origins.push(f.p);
    }
    let mut out: Vec<PaintedSolid> = body
        .links
        .iter()
        .map(|l| PaintedSolid {
            solid: Solid::Capsule {
                a: origins[l.from],
                b: origins[l.to],
                radius: l.radius,
            },
            colour: body.colour,
        })
        .collect();
    if let Some(g) = model.gripper() {
        let tool = model.at(f.mul(dh.end()), super::EndPoint::Tool);
        for (_, s) in gripper_boxes(g, &tool, half_opening) {
            out.push(PaintedSolid {
                solid: s,
                colour: body.gripper_colour,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_capsule_is_hit_on_its_side_and_on_its_caps() {
        let c = Solid::Capsule {
            a: Vector3::new(0.0, 0.0, 0.0),
            b: Vector3::new(100.0, 0.0, 0.0),
            radius: 10.0,
        };
        // From above onto the middle: the top of the cylinder, normal up.
        let (t, n) = c
            .hit(
                &Vector3::new(50.0, 0.0, 100.0),
                &Vector3::new(0.0, 0.0, -2.0),
            )
            .unwrap();
        assert!((t - 45.0).abs() < 1e-12, "{t}");
        assert!((n - Vector3::z()).norm() < 1e-12);
        // Along the axis: the end cap's pole.
        let (t, n) = c
            .hit(&Vector3::new(-50.0, 0.0, 0.0), &Vector3::new(1.0, 0.0, 0.0))
            .unwrap();
        assert!((t - 40.0).abs() < 1e-12, "{t}");
        assert!((n + Vector3::x()).norm() < 1e-12);
        // Past it, and behind it.
        assert!(
            c.hit(
                &Vector3::new(50.0, 11.0, 100.0),
                &Vector3::new(0.0, 0.0, -1.0)
            )
            .is_none()
        );
        assert!(
            c.hit(
                &Vector3::new(50.0, 0.0, 100.0),
                &Vector3::new(0.0, 0.0, 1.0)
            )
            .is_none()
        );
    }

    #[test]
    fn a_turned_box_is_hit_on_the_face_that_looks_at_the_ray() {
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.5).into_inner();
        let b = Solid::Box {
            centre: Vector3::new(10.0, 0.0, 5.0),
            axes: r,
            half: Vector3::new(4.0, 2.0, 5.0),
        };
        let (t, n) = b
            .hit(
                &Vector3::new(10.0, 0.0, 50.0),
                &Vector3::new(0.0, 0.0, -1.0),
            )
            .unwrap();
        assert!((t - 40.0).abs() < 1e-12);
        assert!((n - Vector3::z()).norm() < 1e-12);
        let side = r * Vector3::new(1.0, 0.0, 0.0);
        let (t, n) = b
            .hit(&(Vector3::new(10.0, 0.0, 5.0) + side * 30.0), &(-side))
            .unwrap();
        assert!((t - 26.0).abs() < 1e-9, "{t}");
        assert!((n - side).norm() < 1e-12);
    }

    #[test]
    fn bounding_spheres_hold_every_point_of_the_solid() {
        let c = Solid::Capsule {
            a: Vector3::new(0.0, 0.0, 0.0),
            b: Vector3::new(30.0, 200.0, 10.0),
            radius: 25.0,
        };
        let mut s = Vec::new();
        c.bounding_spheres(&mut s);
        assert!(s.len() >= 8);
        // Points on the surface along the length and around it.
        let ax = Vector3::new(30.0, 200.0, 10.0);
        let u = ax.cross(&Vector3::z()).normalize();
        let v = ax.cross(&u).normalize();
        for i in 0..=50 {
            for k in 0..12 {
                let phi = k as f64 * std::f64::consts::FRAC_PI_6;
                let p = ax * (i as f64 / 50.0) + (u * phi.cos() + v * phi.sin()) * 25.0;
                assert!(s.iter().any(|(c, r)| (p - c).norm() <= r + 1e-9));
            }
        }
    }

    #[test]
    fn the_lite6_body_follows_the_joints() {
        let m = crate::kin::load::load_robot("lite6").unwrap();
        let q = [0.3, 0.2, 0.9, 0.0, 0.6, 0.0];
        let solids = arm_solids(&m, &q, 20.0).unwrap();
        assert!(solids.len() >= 5 + 3);
        // The palm sits just under the flange, the fingers reach the grasp point.
        let tool = m
            .fk(crate::kin::FkMethod::Pox, &q, crate::kin::EndPoint::Tool)
            .unwrap();
        let Some(PaintedSolid {
            solid: Solid::Box { centre, .. },
            ..
        }) = solids.last()
        else {
            panic!("no palm")
        };
        assert!((centre - tool.p).norm() > 40.0 && (centre - tool.p).norm() < 90.0);
        assert!(arm_solids(&m, &q[..5], 20.0).is_err());
    }
}

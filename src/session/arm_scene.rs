//! The station drawn for Foxglove's 3-D panel: the blocks vision detected, as cubes of their
//! colour standing on their top face's centre; and the arm: the robot model's body (`[body]` links as capsules:
//! a cylinder and two spheres each) and the gripper's fingers and palm, at given joints, as one
//! `SceneEntity` in the `world` frame, sizes in metres. The fingers stand where the gripper's
//! state puts them: open at its stroke, closed meeting in the middle (a block held between them
//! is not known to a recording).

use crate::kin::RobotModel;
use crate::kin::body::{PaintedSolid, Solid, arm_solids};
use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, Pose, Quaternion, SceneEntity, SpherePrimitive,
    TextPrimitive, Timestamp, Vector3,
};
use nalgebra::{Matrix3, UnitQuaternion, Vector3 as V3};

/// mm to the message's metres.
pub(super) fn metres(v: &V3<f64>) -> Vector3 {
    Vector3 {
        x: v.x / 1000.0,
        y: v.y / 1000.0,
        z: v.z / 1000.0,
    }
}

/// A rotation as the message's quaternion.
pub(super) fn quaternion(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

fn colour(rgb: [u8; 3]) -> Color {
    Color {
        r: f64::from(rgb[0]) / 255.0,
        g: f64::from(rgb[1]) / 255.0,
        b: f64::from(rgb[2]) / 255.0,
        a: 1.0,
    }
}

/// The blocks vision detected (the dashboard's list), as one entity of cubes in `world`: each
/// its side, centred half a side below its top, turned by its yaw, in its colour (grey for one
/// vision could not name), a little see-through when it cannot be grabbed.
pub fn blocks_entity(
    blocks: &[crate::runtime::snapshot::BlockView],
    stamp: Timestamp,
) -> SceneEntity {
    let mut e = SceneEntity {
        timestamp: Some(stamp),
        frame_id: "world".into(),
        id: "seen_blocks".into(),
        ..SceneEntity::default()
    };
    for b in blocks {
        let rgb =
            crate::config::pieces::Colour::parse(&b.colour).map_or([128, 128, 128], |c| c.rgb());
        let mut c = colour(rgb);
        if !b.grabbable {
            c.a = 0.5;
        }
        let centre = V3::new(b.xyz[0], b.xyz[1], b.xyz[2] - b.side / 2.0);
        e.cubes.push(CubePrimitive {
            pose: Some(Pose {
                position: Some(metres(&centre)),
                orientation: Some(quaternion(&UnitQuaternion::from_axis_angle(
                    &V3::z_axis(),
                    b.yaw,
                ))),
            }),
            size: Some(metres(&V3::new(b.side, b.side, b.side))),
            color: Some(c),
        });
        if let Some(why) = &b.why {
            let above = V3::new(b.xyz[0], b.xyz[1], b.xyz[2] + b.side / 2.0);
            e.texts.push(label(&above, why));
        }
    }
    e
}

/// A text floating at `at` (mm), facing the viewer.
fn label(at: &V3<f64>, text: &str) -> TextPrimitive {
    TextPrimitive {
        pose: Some(Pose {
            position: Some(metres(at)),
            orientation: Some(quaternion(&UnitQuaternion::identity())),
        }),
        billboard: true,
        font_size: 12.0,
        scale_invariant: true,
        color: Some(colour([255, 255, 255])),
        text: text.into(),
    }
}

/// A box of `size` (mm) centred at `centre`, turned by `yaw` about z.
fn cube(centre: V3<f64>, size: V3<f64>, yaw: f64, color: Color) -> CubePrimitive {
    CubePrimitive {
        pose: Some(Pose {
            position: Some(metres(&centre)),
            orientation: Some(quaternion(&UnitQuaternion::from_axis_angle(
                &V3::z_axis(),
                yaw,
            ))),
        }),
        size: Some(metres(&size)),
        color: Some(color),
    }
}

/// The board (a sheet just under z = 0) and its tags (dark squares on it, each labelled with
/// its id), from the workcell.
pub fn workcell_entity(w: &crate::config::workcell::Workcell, stamp: Timestamp) -> SceneEntity {
    let mut e = SceneEntity {
        timestamp: Some(stamp),
        frame_id: "world".into(),
        id: "workcell".into(),
        ..SceneEntity::default()
    };
    let (x, y) = (w.board.x, w.board.y);
    let sheet = 2.0;
    e.cubes.push(cube(
        V3::new((x[0] + x[1]) / 2.0, (y[0] + y[1]) / 2.0, -sheet / 2.0),
        V3::new(x[1] - x[0], y[1] - y[0], sheet),
        0.0,
        colour([150, 120, 90]),
    ));
    for t in &w.tags {
        let centre = V3::new(t.centre[0], t.centre[1], 0.25);
        e.cubes.push(cube(
            centre,
            V3::new(t.size, t.size, 0.5),
            t.yaw,
            colour([20, 20, 20]),
        ));
        e.texts.push(label(
            &(centre + V3::new(0.0, 0.0, 5.0)),
            &format!("tag {}", t.id),
        ));
    }
    e
}

/// The simulator's pieces where they truly are (each its bounding box, in its colour), for
/// comparing with what vision saw.
pub fn pieces_entity(pieces: &[crate::sim::piece::Piece], stamp: Timestamp) -> SceneEntity {
    let mut e = SceneEntity {
        timestamp: Some(stamp),
        frame_id: "world".into(),
        id: "sim_pieces".into(),
        ..SceneEntity::default()
    };
    for p in pieces {
        let b = p.obb();
        let mut c = colour(p.colour.rgb());
        c.a = 0.35;
        let yaw = b.axes[(1, 0)].atan2(b.axes[(0, 0)]);
        e.cubes.push(cube(b.centre, 2.0 * b.half, yaw, c));
    }
    e
}

/// The arm of `model` at joints `q` with the gripper `gripper` ("open", "closed", …); `None`
/// when the joints do not fit the model.
pub fn arm_entity(
    model: &RobotModel,
    q: &[f64],
    gripper: &str,
    stamp: Timestamp,
) -> Option<SceneEntity> {
    let half_opening = match (model.gripper(), gripper) {
        (Some(g), "open") => g.stroke_mm / 2.0,
        _ => 0.0,
    };
    let solids = arm_solids(model, q, half_opening).ok()?;
    let mut e = SceneEntity {
        timestamp: Some(stamp),
        frame_id: "world".into(),
        id: "arm".into(),
        ..SceneEntity::default()
    };
    for PaintedSolid { solid, colour: rgb } in solids {
        add(&mut e, &solid, colour(rgb));
    }
    Some(e)
}

fn add(e: &mut SceneEntity, solid: &Solid, color: Color) {
    match *solid {
        Solid::Capsule { a, b, radius } => {
            let axis = b - a;
            let length = axis.norm();
            // The cylinder's own axis is z.
            let turn = UnitQuaternion::rotation_between(&V3::z(), &axis).unwrap_or_else(|| {
                UnitQuaternion::from_axis_angle(&V3::x_axis(), std::f64::consts::PI)
            });
            e.cylinders.push(CylinderPrimitive {
                pose: Some(Pose {
                    position: Some(metres(&((a + b) / 2.0))),
                    orientation: Some(quaternion(&turn)),
                }),
                size: Some(Vector3 {
                    x: 2.0 * radius / 1000.0,
                    y: 2.0 * radius / 1000.0,
                    z: length / 1000.0,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(color),
            });
            for end in [a, b] {
                e.spheres.push(SpherePrimitive {
                    pose: Some(Pose {
                        position: Some(metres(&end)),
                        orientation: Some(quaternion(&UnitQuaternion::identity())),
                    }),
                    size: Some(Vector3 {
                        x: 2.0 * radius / 1000.0,
                        y: 2.0 * radius / 1000.0,
                        z: 2.0 * radius / 1000.0,
                    }),
                    color: Some(color),
                });
            }
        }
        Solid::Box { centre, axes, half } => {
            let r: Matrix3<f64> = axes;
            e.cubes.push(CubePrimitive {
                pose: Some(Pose {
                    position: Some(metres(&centre)),
                    orientation: Some(quaternion(&crate::kin::pose::quaternion_of(&r))),
                }),
                size: Some(metres(&(2.0 * half))),
                color: Some(color),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lite6_is_drawn_link_by_link_with_its_gripper() {
        let m = crate::kin::load::load_robot("lite6").unwrap();
        let q = m.pose("home").unwrap();
        let e = arm_entity(&m, &q, "open", Timestamp::new(1, 0)).unwrap();
        let links = m.body().unwrap().links.len();
        assert_eq!(e.cylinders.len(), links);
        assert_eq!(e.spheres.len(), 2 * links);
        // Two fingers and the palm.
        assert_eq!(e.cubes.len(), 3);
        // The fingers' centres lie the open stroke apart (plus a finger), in metres.
        let at = |i: usize| {
            let p = e.cubes[i].pose.as_ref().unwrap().position.as_ref().unwrap();
            V3::new(p.x, p.y, p.z)
        };
        let g = m.gripper().unwrap();
        let apart = (at(0) - at(1)).norm() * 1000.0;
        assert!(
            (apart - (g.stroke_mm + g.finger_thick_mm)).abs() < 1e-9,
            "{apart}"
        );
        let closed = arm_entity(&m, &q, "closed", Timestamp::new(1, 0)).unwrap();
        let p = |c: &CubePrimitive| c.pose.as_ref().unwrap().position.unwrap();
        let (a, b) = (p(&closed.cubes[0]), p(&closed.cubes[1]));
        let d = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt() * 1000.0;
        assert!((d - g.finger_thick_mm).abs() < 1e-9, "{d}");
        assert!(arm_entity(&m, &[0.0; 3], "open", Timestamp::new(1, 0)).is_none());
    }

    #[test]
    fn a_seen_block_stands_on_its_top_face() {
        let b = crate::runtime::snapshot::BlockView {
            colour: "red".into(),
            size: "large".into(),
            xyz: [250.0, -100.0, 38.0],
            yaw: 0.3,
            side: 38.0,
            grabbable: false,
            why: Some("covered".into()),
        };
        let e = blocks_entity(&[b], Timestamp::new(1, 0));
        let cube = &e.cubes[0];
        let p = cube.pose.as_ref().unwrap().position.unwrap();
        assert!((p.x - 0.25).abs() < 1e-12 && (p.z - 0.019).abs() < 1e-12);
        let c = cube.color.unwrap();
        assert!(c.r > 0.5 && c.a == 0.5);
    }
}

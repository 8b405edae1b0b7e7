//! The incremental renderer: frame after frame of a moving arm, a piece carried and put down,
//! each frame byte for byte the full render of the same scene, and a still scene that draws
//! nothing; the arm is in the picture (RGB, depth, its shadow on the board).

use armlab::camera::model::project;
use armlab::config::workcell::load_workcell;
use armlab::kin::body::arm_solids;
use armlab::kin::load::load_robot;
use armlab::sim::render::{BlockBody, Scene};
use armlab::sim::tiles::render;
use armlab::sim::tiles::{BAKE_AFTER, Renderer};

fn setup() -> (
    armlab::config::workcell::Workcell,
    Scene,
    armlab::kin::RobotModel,
) {
    let w = load_workcell("workcell").unwrap();
    let scene = Scene::from_workcell(&w).unwrap();
    (w, scene, load_robot("lite6").unwrap())
}

#[test]
fn every_incremental_frame_is_the_full_render() {
    let (w, mut scene, model) = setup();
    let mut r = Renderer::new(&w.intrinsics, &w.camera, w.depth_scale, 2);
    let (cols, rows) = r.tiles();
    let home = model.pose("home").unwrap();
    let mut drawn = Vec::new();
    // The arm sweeps from home across the board while a piece rides in the gripper, then the
    // piece is put down and everything rests.
    for step in 0..24 {
        let mut q = home;
        let s = (step.min(12)) as f64 / 12.0;
        q.as_mut_slice()[0] = -0.6 + 1.2 * s;
        q.as_mut_slice()[1] += 0.3 * s;
        scene.arm = arm_solids(&model, q.as_slice(), 19.0).unwrap();
        let tool = model
            .fk(
                armlab::kin::FkMethod::Pox,
                q.as_slice(),
                armlab::kin::EndPoint::Tool,
            )
            .unwrap();
        let carried = BlockBody {
            colour: [200, 30, 30],
            size: 38.0,
            base: [tool.p.x, tool.p.y, tool.p.z - 19.0],
            yaw: 0.0,
            shape: armlab::sim::shapes::Shape::Cube,
        };
        scene.blocks.truncate(3);
        if step < 14 {
            scene.blocks.push(carried);
        } else {
            scene.blocks.push(BlockBody {
                base: [tool.p.x, tool.p.y, 0.0],
                ..carried
            });
        }
        let frame = r.render(&scene);
        drawn.push(r.tiles_drawn());
        // Every few frames (a full render is the slow part) compare with the full render.
        if step % 5 == 0 || step == 13 || step == 14 || step == 23 {
            let full = render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 2);
            assert!(frame.rgb == full.rgb, "RGB differs at step {step}");
            assert!(frame.depth == full.depth, "depth differs at step {step}");
        }
    }
    eprintln!("tiles drawn per frame (of {}): {drawn:?}", cols * rows);
    assert_eq!(drawn[0], cols * rows, "the first frame draws everything");
    // While the arm moves, a fraction of the picture is drawn again.
    assert!(
        drawn[1..13].iter().all(|&d| d > 0 && d < cols * rows / 2),
        "{drawn:?}"
    );
    // Once everything has rested for BAKE_AFTER frames it is baked and nothing is drawn.
    let mut still = 0;
    for _ in 0..BAKE_AFTER + 2 {
        r.render(&scene);
        still = r.tiles_drawn();
    }
    assert_eq!(still, 0);
}

#[test]
fn the_arm_is_in_rgb_and_depth_and_shades_the_board() {
    let (w, mut scene, model) = setup();
    scene.blocks.clear();
    let bare = render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 2);
    let q = model.pose("home").unwrap();
    scene.arm = arm_solids(&model, q.as_slice(), 25.0).unwrap();
    let with_arm = render(&scene, &w.intrinsics, &w.camera, w.depth_scale, 2);
    // The flange at home is at (200, 0, 200): the pixel there shows the arm at its depth.
    let flange = nalgebra::Vector3::new(200.0, 0.0, 200.0 + 30.0);
    let (u, v, z) = project(&w.intrinsics, &w.camera, &flange).unwrap();
    let (u, v) = (u.round() as usize, v.round() as usize);
    let arm_z = with_arm.depth_mm(u, v);
    let board_z = bare.depth_mm(u, v);
    assert!(
        board_z - arm_z > 150.0,
        "arm {arm_z} mm, board {board_z} mm"
    );
    // The wrist, or a link in front of it (the forearm rises toward the camera).
    assert!(arm_z < z + 40.0, "arm {arm_z} mm, flange {z} mm");
    // Its shadow: the lamp is up and toward +x +y, so the shadow of the wrist falls toward
    // −x −y of it on the board; some board pixels there are darker than without the arm.
    let grey_a = with_arm.grey();
    let grey_b = bare.grey();
    let mut darker = 0;
    for i in 0..grey_a.len() {
        let same_depth = (with_arm.depth[i] as i32 - bare.depth[i] as i32).abs() <= 1;
        if same_depth && (grey_a[i] as i32) < grey_b[i] as i32 - 20 {
            darker += 1;
        }
    }
    assert!(darker > 2000, "{darker} board pixels in the arm's shadow");
    let changed = (0..bare.depth.len())
        .filter(|&i| bare.depth[i] != with_arm.depth[i])
        .count();
    eprintln!("arm pixels {changed}, shadowed board pixels {darker}");
    assert!(changed > 10_000);
}

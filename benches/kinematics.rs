//! Kinematics benchmarks: our FK (DH, modified DH, PoX), closed-form IK (all branches) and
//! numeric IK on the Lite 6, against the `k` crate (openrr) on the same chain; the sag model
//! (where the sagging arm really is, and the joints that aim it) and the working volume's joint
//! fit over the views a calibration takes.

use armlab::kin::load::load_robot;
use armlab::kin::numeric::NumericOptions;
use armlab::kin::{EndPoint, FkMethod, Frame, RobotModel};
use criterion::{Criterion, criterion_group, criterion_main};
use k::InverseKinematicsSolver;
use k::nalgebra as kna;
use rand::{Rng, SeedableRng};
use std::f64::consts::{FRAC_PI_2, PI};
use std::hint::black_box;
use std::time::Duration;

/// The Lite 6 as a `k` chain: URDF-style joint origins filled with the nominal DH numbers
/// (mm), each followed by a rotation about the local z axis.
fn k_lite6() -> k::SerialChain<f64> {
    let origins: [([f64; 3], [f64; 3]); 6] = [
        ([0.0, 0.0, 243.3], [0.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [FRAC_PI_2, -FRAC_PI_2, PI]),
        ([200.0, 0.0, 0.0], [-PI, 0.0, FRAC_PI_2]),
        ([87.0, -227.6, 0.0], [FRAC_PI_2, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [FRAC_PI_2, 0.0, 0.0]),
        ([0.0, 61.5, 0.0], [-FRAC_PI_2, 0.0, 0.0]),
    ];
    let mut nodes: Vec<k::Node<f64>> = Vec::new();
    for (i, (t, rpy)) in origins.iter().enumerate() {
        let node: k::Node<f64> = k::NodeBuilder::new()
            .name(&format!("j{}", i + 1))
            .joint_type(k::JointType::Rotational {
                axis: kna::Vector3::z_axis(),
            })
            .translation(kna::Translation3::new(t[0], t[1], t[2]))
            .rotation(kna::UnitQuaternion::from_euler_angles(
                rpy[0], rpy[1], rpy[2],
            ))
            .finalize()
            .into();
        if let Some(parent) = nodes.last() {
            node.set_parent(parent);
        }
        nodes.push(node);
    }
    let tip = nodes.last().expect("six nodes").clone();
    k::SerialChain::from_end(&tip)
}

fn random_configs(model: &RobotModel, n: usize) -> Vec<Vec<f64>> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(42);
    (0..n)
        .map(|_| {
            model
                .limits()
                .iter()
                .map(|l| rng.random_range(l.min..=l.max))
                .collect()
        })
        .collect()
}

fn kinematics(c: &mut Criterion) {
    let model = load_robot("lite6").expect("config/arm/lite6.toml loads");
    let qs = random_configs(&model, 256);
    let targets: Vec<Frame> = qs
        .iter()
        .map(|q| {
            model
                .fk(FkMethod::Pox, q, EndPoint::Flange)
                .expect("6 joints")
        })
        .collect();
    let home = model.pose("home").expect("home pose");

    // The k chain must be the same arm, or the comparison means nothing.
    let chain = k_lite6();
    for q in &qs[..16] {
        chain.set_joint_positions_unchecked(q);
        let kt = chain.end_transform();
        let ours = model
            .fk(FkMethod::Dh, q, EndPoint::Flange)
            .expect("6 joints");
        let d = (kt.translation.vector - kna::Vector3::new(ours.p.x, ours.p.y, ours.p.z)).norm();
        assert!(d < 1e-6, "k chain differs from ours by {d} mm");
    }

    let mut g = c.benchmark_group("trig");
    let mut i = 0usize;
    g.bench_function("sin_cos_x6_ours", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            let q = black_box(&qs[i]);
            let mut acc = 0.0;
            for &x in q {
                let (s, c) = armlab::kin::trig::sin_cos(x);
                acc += s * c;
            }
            black_box(acc)
        })
    });
    g.bench_function("sin_cos_x6_libm", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            let q = black_box(&qs[i]);
            let mut acc = 0.0;
            for &x in q {
                let (s, c) = x.sin_cos();
                acc += s * c;
            }
            black_box(acc)
        })
    });
    g.finish();

    let mut g = c.benchmark_group("fk");
    let dh = model.dh().clone();
    let mdh = model.mdh().clone();
    let pox = model.pox().clone();
    g.bench_function("dh", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            black_box(dh.fk_unchecked(black_box(&qs[i])))
        })
    });
    g.bench_function("mdh", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            black_box(mdh.fk_unchecked(black_box(&qs[i])))
        })
    });
    g.bench_function("pox", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            black_box(pox.fk_unchecked(black_box(&qs[i])))
        })
    });
    g.bench_function("k_crate", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            chain.set_joint_positions_unchecked(black_box(&qs[i]));
            black_box(chain.end_transform())
        })
    });
    g.finish();

    let mut g = c.benchmark_group("ik");
    g.bench_function("closed_form_all_branches", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            black_box(model.ik(black_box(&targets[i]), EndPoint::Flange, &home))
        })
    });
    let opts = NumericOptions::default();
    g.bench_function("numeric_from_home", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            black_box(model.ik_numeric(black_box(&targets[i]), EndPoint::Flange, &home, &opts))
        })
    });
    // k's Jacobian IK from the same home seed, at its default tolerances (here 0.001 mm and
    // 0.005 rad, far looser than ours: 1e-6 mm and 1e-9 rad).
    let solver = k::JacobianIkSolver::default();
    let k_targets: Vec<kna::Isometry3<f64>> = qs
        .iter()
        .map(|q| {
            chain.set_joint_positions_unchecked(q);
            chain.end_transform()
        })
        .collect();
    g.bench_function("k_crate_jacobian_from_home", |b| {
        b.iter(|| {
            i = (i + 1) & 255;
            chain.set_joint_positions_unchecked(&home);
            black_box(solver.solve(&chain, black_box(&k_targets[i])).is_ok())
        })
    });
    g.finish();
}

/// Views of the fixture (60 mm along the tool's x) on the sagging Lite 6 as the stock camera
/// sees them: a 4 × 4 grid over the board at three heights, two wrist pitches (as
/// scripts/tasks/calibrate_volume.lua takes them), exact pixels and depths.
fn fixture_views(robot: &RobotModel) -> Vec<armlab::vision::volume::FixtureView> {
    use armlab::camera::model::project;
    let w = armlab::config::workcell::load_workcell("workcell").expect("workcell");
    let sag = robot.sag().expect("the Lite 6's [sag]");
    let home = robot.pose("home").expect("home");
    let mut out = Vec::new();
    for z in [60.0, 150.0, 250.0] {
        for x in [120.0, 200.0, 280.0, 360.0] {
            for y in [-240.0, -80.0, 80.0, 240.0] {
                for pitch in [0.0, 0.35] {
                    let target = armlab::kin::Pose {
                        x: x - 60.0,
                        y,
                        z,
                        roll: PI,
                        pitch,
                        yaw: 0.0,
                    }
                    .to_frame();
                    let Ok(sols) = robot.ik(&target, EndPoint::Tool, home.as_slice()) else {
                        continue;
                    };
                    let Some(q) = sols.best() else { continue };
                    let Ok(real) = sag.real_tool(robot, q.as_slice(), 0.0) else {
                        continue;
                    };
                    let p = real.apply(&nalgebra::Vector3::new(60.0, 0.0, 0.0));
                    if let Some((u, v, d)) = project(&w.intrinsics, &w.camera, &p) {
                        out.push(armlab::vision::volume::FixtureView {
                            q: q.to_vec(),
                            pixel: [u, v],
                            depth_mm: d,
                        });
                    }
                }
            }
        }
    }
    out
}

fn sag(c: &mut Criterion) {
    let robot = load_robot("lite6").expect("lite6");
    let model = robot.sag().expect("the Lite 6's [sag]").clone();
    let q = robot.pose("home").expect("home").to_vec();
    let mut g = c.benchmark_group("sag");
    g.bench_function("real_tool_lite6", |b| {
        b.iter(|| black_box(model.real_tool(&robot, black_box(&q), 0.2)))
    });
    g.bench_function("command_for_lite6", |b| {
        b.iter(|| black_box(model.command_for(&robot, black_box(&q), 0.2)))
    });
    g.finish();
    let w = armlab::config::workcell::load_workcell("workcell").expect("workcell");
    let corners: Vec<armlab::vision::extrinsics::BoardCorner> = w
        .tags
        .iter()
        .flat_map(|t| t.corners())
        .filter_map(|c| {
            armlab::camera::model::project(&w.intrinsics, &w.camera, &c)
                .map(|(u, v, _)| ([c.x, c.y, c.z], [u, v]))
        })
        .collect();
    let views = fixture_views(&robot);
    let mut g = c.benchmark_group("volume");
    g.sample_size(10);
    g.bench_function(
        format!("joint_fit_with_leave_out_{}_views", views.len()),
        |b| {
            b.iter(|| {
                black_box(armlab::vision::volume::fit(
                    &robot,
                    &w.intrinsics,
                    &w.camera,
                    &corners,
                    black_box(&views),
                    [60.0, 0.0, 0.0],
                ))
            })
        },
    );
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = kinematics, sag
}
criterion_main!(benches);

//! Kinematics benchmarks: our FK (DH, modified DH, PoX), closed-form IK (all branches) and
//! numeric IK on the Lite 6, against the `k` crate (openrr) on the same chain.

use armlab::config::arm::load_robot;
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

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = kinematics
}
criterion_main!(benches);

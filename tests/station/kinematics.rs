//! Acceptance tests of the kinematics (issue: foundation and kinematics).

use armlab::kin::ik::{IkError, planar5_pose};
use armlab::kin::load::load_robot;
use armlab::kin::numeric::NumericOptions;
use armlab::kin::pose::{Frame, rotation_angle_between, wrap_pi};
use armlab::kin::{EndPoint, FkMethod, Joints, RobotModel};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng, rngs::StdRng};
use std::f64::consts::PI;

fn random_q(model: &RobotModel, rng: &mut StdRng) -> Vec<f64> {
    model
        .limits()
        .iter()
        .map(|l| rng.random_range(l.min..=l.max))
        .collect()
}

fn same_config(model: &RobotModel, a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).zip(model.limits()).all(|((x, y), lim)| {
        let d = if lim.is_continuous() {
            wrap_pi(x - y)
        } else {
            x - y
        };
        d.abs() < tol
    })
}

fn max_diff(a: &Frame, b: &Frame) -> (f64, f64) {
    ((a.p - b.p).norm(), rotation_angle_between(&a.r, &b.r))
}

#[test]
fn lite6_zero_pose_flange_and_tool() {
    let m = load_robot("lite6").unwrap();
    for method in [FkMethod::Dh, FkMethod::Mdh, FkMethod::Pox] {
        let f = m.fk(method, &[0.0; 6], EndPoint::Flange).unwrap();
        assert!(
            (f.p - Vector3::new(87.0, 0.0, 154.2)).norm() < 1e-12,
            "{method:?}: {}",
            f.p
        );
        let p = f.pose();
        assert!(
            (p.roll.abs() - PI).abs() < 1e-12 && p.pitch.abs() < 1e-12 && p.yaw.abs() < 1e-12,
            "{p:?}"
        );
        let t = m.fk(method, &[0.0; 6], EndPoint::Tool).unwrap();
        assert!(
            (t.p - Vector3::new(87.0, 0.0, 69.2)).norm() < 1e-12,
            "{method:?}: {}",
            t.p
        );
    }
}

#[test]
fn lite6_home_pose_is_the_labs() {
    let m = load_robot("lite6").unwrap();
    let home = m.pose("home").unwrap();
    let f = m.fk(FkMethod::Dh, &home, EndPoint::Flange).unwrap();
    assert!(
        (f.p - Vector3::new(200.0, 0.0, 200.1)).norm() < 0.1,
        "{}",
        f.p
    );
    // Tool pointing straight down.
    assert!((f.r * Vector3::z() + Vector3::z()).norm() < 1e-9);
}

#[test]
fn formulations_agree_to_floating_point_noise() {
    for robot in ["lite6", "rx200"] {
        let m = load_robot(robot).unwrap();
        let firmware = m.firmware_chain(&m.firmware_dh_list()).unwrap();
        let urdf = m.urdf().cloned();
        let mut rng = StdRng::seed_from_u64(7);
        let mut worst = (0.0f64, 0.0f64);
        for _ in 0..10_000 {
            let q = random_q(&m, &mut rng);
            let a = m.fk(FkMethod::Dh, &q, EndPoint::Flange).unwrap();
            for other in [
                m.fk(FkMethod::Mdh, &q, EndPoint::Flange).unwrap(),
                m.fk(FkMethod::Pox, &q, EndPoint::Flange).unwrap(),
                firmware.fk(&q).unwrap(),
                urdf.as_ref().map(|u| u.fk(&q).unwrap()).unwrap_or(a),
            ] {
                let (dp, dr) = max_diff(&a, &other);
                worst = (worst.0.max(dp), worst.1.max(dr));
            }
        }
        assert!(worst.0 < 1e-9 && worst.1 < 1e-9, "{robot}: worst {worst:?}");
    }
}

#[test]
fn rx200_zero_pose_and_dh_agree_with_pox() {
    let m = load_robot("rx200").unwrap();
    let t = m.fk(FkMethod::Pox, &[0.0; 5], EndPoint::Flange).unwrap();
    assert!(
        (t.p - Vector3::new(408.575, 0.0, 304.57)).norm() < 1e-12,
        "{}",
        t.p
    );
    assert!((t.r - nalgebra::Matrix3::identity()).abs().max() < 1e-15);
    let d = m.fk(FkMethod::Dh, &[0.0; 5], EndPoint::Flange).unwrap();
    let (dp, dr) = max_diff(&t, &d);
    assert!(dp < 1e-12 && dr < 1e-12);
}

#[test]
fn lite6_closed_form_round_trip() {
    let m = load_robot("lite6").unwrap();
    let mut rng = StdRng::seed_from_u64(11);
    let mut total_solutions = 0;
    for at in [EndPoint::Flange, EndPoint::Tool] {
        for k in 0..5_000 {
            let q = random_q(&m, &mut rng);
            let target = m.fk(FkMethod::Pox, &q, at).unwrap();
            let seed = random_q(&m, &mut rng);
            let sols = m
                .ik(&target, at, &seed)
                .unwrap_or_else(|e| panic!("sample {k}: q = {q:?}: {e}"));
            assert!(
                sols.as_slice().iter().any(|s| same_config(&m, s, &q, 1e-6)),
                "sample {k}: q = {q:?} not among {:?}",
                sols.as_slice()
            );
            for s in sols.as_slice() {
                m.check_limits(s, 0.0).unwrap();
                let back = m.fk(FkMethod::Pox, s, at).unwrap();
                let (dp, dr) = max_diff(&back, &target);
                assert!(dp < 1e-6 && dr < 1e-9, "sample {k}: {dp} mm {dr} rad");
            }
            // Ordered by distance to the seed.
            let dist = |s: &Joints| {
                s.iter()
                    .zip(&seed)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
            };
            let d: Vec<f64> = sols.as_slice().iter().map(dist).collect();
            assert!(d.windows(2).all(|w| w[0] <= w[1]));
            total_solutions += sols.len();
        }
    }
    // Most poses have several branches in limits.
    assert!(
        total_solutions > 2 * 10_000,
        "only {total_solutions} solutions"
    );
}

#[test]
fn lite6_all_eight_branches_where_limits_allow() {
    let m = load_robot("lite6").unwrap();
    let q = [0.4, -0.3, 1.2, 0.5, -0.8, 1.1];
    let target = m.fk(FkMethod::Pox, &q, EndPoint::Flange).unwrap();
    let sols = m.ik(&target, EndPoint::Flange, &q).unwrap();
    assert_eq!(sols.len(), 8);
    assert!(same_config(&m, sols.best().unwrap(), &q, 1e-9));
}

/// The Lite 6 wrist centre (mm): 61.5 mm behind the flange along the tool axis.
fn wrist_centre(m: &RobotModel, q: &[f64]) -> Vector3<f64> {
    let f = m.fk(FkMethod::Pox, q, EndPoint::Flange).unwrap();
    f.p - f.r * Vector3::new(0.0, 0.0, 61.5)
}

#[test]
fn lite6_singularities_give_solutions_or_reasons_never_nan() {
    let m = load_robot("lite6").unwrap();
    let home = m.pose("home").unwrap();
    // Forearm in line with the upper arm: J3 = π − atan(87 / 227.6).
    let straight = PI - (87.0f64).atan2(227.6);
    // Wrist centre on the J1 axis: at J2 = 0.5 the elbow leans forward, so fold the forearm
    // back past straight and bisect J3 where the wrist's x changes sign.
    let x_at = |j3: f64| wrist_centre(&m, &[0.0, 0.5, j3, 0.0, 0.3, 0.0]).x;
    let steps: Vec<f64> = (0..=100)
        .map(|k| straight + (5.2 - straight) * k as f64 / 100.0)
        .collect();
    let k = steps
        .windows(2)
        .position(|w| x_at(w[0]).signum() != x_at(w[1]).signum())
        .expect("the wrist crosses the base axis");
    let (mut lo, mut hi) = (steps[k], steps[k + 1]);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if x_at(mid).signum() == x_at(lo).signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let on_axis = 0.5 * (lo + hi);
    assert!(
        wrist_centre(&m, &[0.0, 0.5, on_axis, 0.0, 0.3, 0.0])
            .xy()
            .norm()
            < 1e-9
    );
    let cases: Vec<(&str, Vec<f64>)> = vec![
        ("J5 = 0", vec![0.3, 0.2, 0.9, 0.4, 0.0, -0.2]),
        ("zero pose", vec![0.0; 6]),
        (
            "J5 within rounding of 0",
            vec![1.0, -0.5, 2.0, 0.0, 1e-12, 0.0],
        ),
        (
            "wrist on the J1 axis",
            vec![0.7, 0.5, on_axis, 0.3, 0.6, 0.1],
        ),
        ("full stretch", vec![0.2, 0.3, straight, 0.4, 0.5, 0.6]),
        (
            "full stretch, J5 = 0",
            vec![0.0, 0.0, straight, 0.0, 0.0, 0.0],
        ),
    ];
    for (what, q) in &cases {
        m.check_limits(q, 0.0).unwrap();
        let target = m.fk(FkMethod::Pox, q, EndPoint::Flange).unwrap();
        // Each case is an in-limit configuration, so a solution must come back, and every
        // solution must reproduce the pose (at J5 = 0 only J4 ± J6 is determined).
        let sols = m
            .ik(&target, EndPoint::Flange, &home)
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        for s in sols.as_slice() {
            assert!(s.iter().all(|v| v.is_finite()), "{what}: NaN in {s:?}");
            let back = m.fk(FkMethod::Pox, s, EndPoint::Flange).unwrap();
            let (dp, dr) = max_diff(&back, &target);
            assert!(dp < 1e-6 && dr < 1e-9, "{what}: {dp} mm {dr} rad");
        }
        // A free angle (the base, with the wrist on its axis) takes the seed's value, so
        // seeded with the original the original comes back (J5 = 0 couples J4 and J6).
        if q[4] != 0.0 {
            let again = m.ik(&target, EndPoint::Flange, q).unwrap();
            assert!(
                again.as_slice().iter().any(|s| same_config(&m, s, q, 1e-6)),
                "{what}: {q:?} not among {:?}",
                again.as_slice()
            );
        }
    }
}

#[test]
fn out_of_reach_and_bad_targets_say_why() {
    let m = load_robot("lite6").unwrap();
    let home = m.pose("home").unwrap();
    let far = Frame::translation(800.0, 0.0, 200.0);
    let e = m.ik(&far, EndPoint::Flange, &home).unwrap_err();
    assert!(matches!(e, IkError::OutOfReach { .. }), "{e}");
    assert!(e.to_string().contains("mm from the shoulder"), "{e}");
    let e = m
        .ik_numeric(&far, EndPoint::Flange, &home, &NumericOptions::default())
        .unwrap_err();
    assert!(matches!(e, IkError::OutOfReach { .. }), "{e}");
    let nan = Frame::translation(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        m.ik(&nan, EndPoint::Flange, &home),
        Err(IkError::BadTarget(_))
    ));
    assert!(matches!(
        m.ik(&far, EndPoint::Flange, &[0.0; 3]),
        Err(IkError::Seed(_))
    ));
}

#[test]
fn joint_limit_failures_name_the_joint() {
    let m = load_robot("lite6").unwrap();
    // Tool down with the wrist centre 50 mm in front of the shoulder: both elbow branches
    // fold the forearm to about −9° and −33°, below J3's −3.5° limit.
    let folded = armlab::kin::Pose::from_array([50.0, 0.0, 243.3 - 61.5, PI, 0.0, 0.0]).to_frame();
    match m.ik(&folded, EndPoint::Flange, &m.pose("home").unwrap()) {
        Err(IkError::JointLimits(v)) => {
            assert_eq!(v.joint, 3, "{v}");
            let text = IkError::JointLimits(v.clone()).to_string();
            assert!(
                text.contains("joint 3 (Elbow)") && text.contains("outside its limits"),
                "{text}"
            );
        }
        other => panic!("expected a joint-limit error, got {other:?}"),
    }
}

#[test]
fn numeric_ik_success_rate_from_home() {
    let m = load_robot("lite6").unwrap();
    let home = m.pose("home").unwrap();
    let mut rng = StdRng::seed_from_u64(3);
    let n = 10_000;
    let mut ok = 0;
    let opts = NumericOptions::default();
    for _ in 0..n {
        let q = random_q(&m, &mut rng);
        let target = m.fk(FkMethod::Pox, &q, EndPoint::Tool).unwrap();
        if let Ok(s) = m.ik_numeric(&target, EndPoint::Tool, &home, &opts) {
            m.check_limits(&s, 0.0).unwrap();
            let back = m.fk(FkMethod::Pox, &s, EndPoint::Tool).unwrap();
            let (dp, dr) = max_diff(&back, &target);
            assert!(dp < 1e-6 && dr < 1e-9, "{dp} {dr}");
            ok += 1;
        }
    }
    let rate = ok as f64 / n as f64;
    eprintln!("numeric IK: {ok}/{n} converged");
    assert!(rate >= 0.999, "numeric IK success {rate}");
}

#[test]
fn rx200_four_configurations_and_round_trip() {
    let m = load_robot("rx200").unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let zero = [0.0; 5];
    for k in 0..5_000 {
        let q = random_q(&m, &mut rng);
        let target = m.fk(FkMethod::Pox, &q, EndPoint::Flange).unwrap();
        let sols = m
            .ik(&target, EndPoint::Flange, &zero)
            .unwrap_or_else(|e| panic!("sample {k}: q = {q:?}: {e}"));
        assert!(sols.len() <= 4);
        assert!(
            sols.as_slice().iter().any(|s| same_config(&m, s, &q, 1e-6)),
            "sample {k}: {q:?} not in {:?}",
            sols.as_slice()
        );
        for s in sols.as_slice() {
            let back = m.fk(FkMethod::Pox, s, EndPoint::Flange).unwrap();
            let (dp, dr) = max_diff(&back, &target);
            assert!(dp < 1e-6 && dr < 1e-9);
        }
    }
    // Without joint limits the geometry has all four: elbow up/down × forward/reverse.
    let target = planar5_pose(200.0, 50.0, 150.0, 0.3, 0.2);
    let mut raw_count = 0;
    let m2 = unlimited(&m);
    if let Ok(s) = m2.ik(&target, EndPoint::Flange, &zero) {
        raw_count = s.len();
    }
    assert_eq!(raw_count, 4);
}

#[test]
fn rx200_rejects_orientations_a_5dof_arm_cannot_take() {
    let m = load_robot("rx200").unwrap();
    // Pointing sideways relative to the arm's plane.
    let t = armlab::kin::Pose::from_array([250.0, 0.0, 150.0, 0.0, 0.0, 1.0]).to_frame();
    let e = m.ik(&t, EndPoint::Flange, &[0.0; 5]).unwrap_err();
    assert!(matches!(e, IkError::Orientation(_)), "{e}");
}

/// The same robot with ±10π limits on every joint.
fn unlimited(m: &RobotModel) -> RobotModel {
    let limits = m
        .limits()
        .iter()
        .map(|l| armlab::kin::model::JointLimit {
            min: -10.0 * PI,
            max: 10.0 * PI,
            ..*l
        })
        .collect();
    RobotModel::new(
        m.name().into(),
        m.description().into(),
        m.joint_names().to_vec(),
        limits,
        m.dh().clone(),
        Some(m.mdh().clone()),
        m.pox().clone(),
        m.firmware_dh_convention(),
        *m.tool(),
        m.workspace().copied(),
        m.poses().clone(),
    )
    .unwrap()
}

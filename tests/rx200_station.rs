//! The simulated RX200 station: its gravity sag is the size seed 002 measured, its workcell is
//! the RX200 lab's, and the lab's stock scripts run on it.

use armlab::config::arm::load_robot;
use armlab::kin::{EndPoint, FkMethod};

/// Seed 002: up to ~45 mm of end-point error, growing with reach. The simulated RX200 drops
/// tens of mm at full stretch and a few mm close in.
#[test]
fn the_rx200_sags_tens_of_mm_at_full_stretch() {
    let m = load_robot("rx200").unwrap();
    let sag = m.sag().unwrap();
    let mut rows = Vec::new();
    for r in [150.0, 250.0, 350.0, 395.0] {
        let target = armlab::kin::Pose::from_array([r, 0.0, 19.0, std::f64::consts::PI, 0.0, 0.0])
            .to_frame();
        let q = m
            .ik(&target, EndPoint::Tool, &m.pose("home").unwrap())
            .unwrap()
            .best()
            .unwrap()
            .clone();
        let e = sag.tool_error_mm(&m, q.as_slice(), 0.05);
        rows.push((r, e));
    }
    // Horizontal, fully stretched (the zero pose): the worst case.
    let stretched = sag.tool_error_mm(&m, &[0.0; 5], 0.0);
    let tip = m.fk(FkMethod::Dh, &[0.0; 5], EndPoint::Tool).unwrap();
    eprintln!(
        "RX200 sag: {rows:?}; stretched at x {:.0} mm: {stretched:.1} mm",
        tip.p.x
    );
    // Seed 002, TABLE II: 29.2 mm at [0, 0, 0] (9.6 % of z).
    assert!((25.0..=40.0).contains(&stretched), "{stretched}");
    assert!(rows[0].1 < rows[3].1, "{rows:?}");
    assert!(rows[3].1 > 20.0, "{rows:?}");
    assert!(rows[0].1 < 15.0, "{rows:?}");
}

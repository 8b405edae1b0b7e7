use armlab::config::arm::load_robot;
use armlab::kin::{EndPoint, FkMethod};
use rand::{Rng, SeedableRng};
fn main() {
    let m = load_robot("lite6").unwrap();
    let home = m.pose("home").unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(42);
    let ts: Vec<_> = (0..256).map(|_| { let q: Vec<f64> = m.limits().iter().map(|l| rng.random_range(l.min..=l.max)).collect(); m.fk(FkMethod::Pox, &q, EndPoint::Flange).unwrap() }).collect();
    let mut n = 0;
    for k in 0..400_000 { if let Ok(s) = m.ik(&ts[k & 255], EndPoint::Flange, &home) { n += s.len(); } }
    println!("{n}");
}

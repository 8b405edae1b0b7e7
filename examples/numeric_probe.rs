use armlab::config::arm::load_robot;
use armlab::kin::numeric::NumericOptions;
use armlab::kin::{EndPoint, FkMethod};
use rand::{Rng, SeedableRng};
fn main() {
    let m = load_robot("lite6").unwrap();
    let home = m.pose("home").unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let mut opts = NumericOptions::default();
    let args: Vec<String> = std::env::args().collect();
    if args.len() > 2 {
        opts.max_iterations = args[1].parse().unwrap();
        opts.restarts = args[2].parse().unwrap();
    }
    let mut fails = 0;
    let t0 = std::time::Instant::now();
    for _ in 0..10000 {
        let q: Vec<f64> = m
            .limits()
            .iter()
            .map(|l| rng.random_range(l.min..=l.max))
            .collect();
        let t = m.fk(FkMethod::Pox, &q, EndPoint::Tool).unwrap();
        if let Err(e) = m.ik_numeric(&t, EndPoint::Tool, &home, &opts) {
            fails += 1;
            if fails < 8 {
                println!(
                    "{:?} -> {e}",
                    q.iter().map(|v| format!("{v:.2}")).collect::<Vec<_>>()
                );
            }
        }
    }
    println!("fails {fails} in {:?}", t0.elapsed());
}

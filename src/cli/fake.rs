//! `armlab fake-lite6`: a protocol-faithful fake Lite 6 controller on loopback.

use crate::arm::lite6::{FakeLite6, FakeOptions};
use crate::kin::load::load_robot;
use crate::kin::urdf::UrdfChain;
use anyhow::Context;
use clap::Args;
use rand::{Rng, SeedableRng};
use std::path::PathBuf;
use std::sync::Arc;

/// `armlab fake-lite6`.
#[derive(Debug, Args)]
pub struct FakeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// Command port.
    #[arg(long, default_value_t = 502)]
    pub port: u16,
    /// "Real" report port (100 Hz).
    #[arg(long, default_value_t = 30003)]
    pub report_port: u16,
    /// "Rich" report port (5 Hz; the Python SDK's default); 0 turns it off.
    #[arg(long, default_value_t = 30002)]
    pub rich_port: u16,
    /// A TOML file with `origins = [[x, y, z, roll, pitch, yaw], …]` (mm, rad): the arm's
    /// calibrated kinematics, served on register 8 and used for FK.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Perturb the nominal chain by up to this many mm (and mrad) instead, like a real arm's
    /// factory calibration (seeded by --seed).
    #[arg(long)]
    pub perturb: Option<f64>,
    /// Seed for --perturb.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robot config (its [urdf] origins are the nominal chain).
    #[arg(long, default_value = "lite6")]
    pub robot: String,
}

/// The nominal chain with every origin moved by up to `mm` millimetres and `mm` milliradians.
pub fn perturbed(nominal: &UrdfChain, mm: f64, seed: u64) -> UrdfChain {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let rows: Vec<[f64; 6]> = nominal
        .rows()
        .iter()
        .map(|r| {
            let mut o = *r;
            for (k, v) in o.iter_mut().enumerate() {
                let d = rng.random_range(-mm..=mm);
                *v += if k < 3 { d } else { d * 1e-3 };
            }
            o
        })
        .collect();
    UrdfChain::new(&rows).unwrap_or_else(|_| nominal.clone())
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct CalibrationFile {
    origins: Vec<[f64; 6]>,
}

/// Runs the fake until interrupted.
pub fn run(a: FakeArgs) -> anyhow::Result<i32> {
    let model = Arc::new(load_robot(&a.robot)?);
    let nominal = model
        .urdf()
        .cloned()
        .context("the robot config has no [urdf] origins")?;
    let calibration = match (&a.calibration, a.perturb) {
        (Some(p), _) => {
            let f: CalibrationFile = crate::config::read_toml(p)?;
            Some(UrdfChain::new(&f.origins).map_err(anyhow::Error::msg)?)
        }
        (None, Some(mm)) => Some(perturbed(&nominal, mm, a.seed)),
        (None, None) => None,
    };
    let fake = FakeLite6::start(FakeOptions {
        host: a.host.clone(),
        cmd_port: a.port,
        report_port: a.report_port,
        rich_port: (a.rich_port != 0).then_some(a.rich_port),
        model,
        calibration,
    })
    .with_context(|| {
        format!(
            "cannot listen on {}:{} (port 502 needs root; try --port 15002)",
            a.host, a.port
        )
    })?;
    println!(
        "fake Lite 6 listening: commands {}, reports {}{}; arm address {}",
        fake.cmd_addr(),
        fake.report_addr(),
        fake.rich_addr()
            .map(|r| format!(", rich reports {r}"))
            .unwrap_or_default(),
        fake.url()
    );
    loop {
        std::thread::sleep(std::time::Duration::from_secs(3600));
    }
}

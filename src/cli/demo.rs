//! `armlab demo`: the simulated workcell on the dashboard running the whole pipeline
//! (scripts/tasks/demo.lua: calibrate, detect, sort by size); `--kinematics` prints a short,
//! honest walkthrough of the kinematics instead.

use crate::kin::ik::planar5_pose;
use crate::kin::load::load_robot;
use crate::kin::numeric::NumericOptions;
use crate::kin::pose::rotation_angle_between;
use crate::kin::{EndPoint, FkMethod, Joints};
use clap::{Args, Parser};

/// `armlab demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Print log lines instead of the dashboard (exit code 0 when the blocks end up sorted).
    #[arg(long)]
    pub headless: bool,
    /// Station time per real second: a number or `max` (the demo runs about 160 s of station time:
    /// at 2, 80 s).
    #[arg(long, default_value = "2")]
    pub speed: String,
    /// The most frames a second the simulated camera takes (0: only when the script asks).
    #[arg(long, default_value = "30")]
    pub camera_fps: String,
    /// The kinematics walkthrough instead (FK, IK branches, the RX200).
    #[arg(long)]
    pub kinematics: bool,
    /// Where the demo keeps its files (calibration) (default: the station's data/demo/; see `armlab where`).
    #[arg(long)]
    pub data: Option<std::path::PathBuf>,
    /// The fitted sag model to aim the arm with (default: the data folder's sag.json, else the
    /// station's data/sag.json; with none yet, a volume calibration makes it first).
    #[arg(long)]
    pub sag: Option<std::path::PathBuf>,
    /// Record the demo as a session (default: DATA/demo/sessions/<time>-demo/).
    #[arg(long, value_name = "DIR", num_args = 0..=1, default_missing_value = super::session::NEW_SESSION)]
    pub record: Option<std::path::PathBuf>,
    /// Camera frames a second a recording keeps (0: none).
    #[arg(long, default_value = "2")]
    pub record_fps: String,
    #[command(flatten)]
    pub foxglove: super::session::FoxgloveArg,
    #[command(flatten)]
    pub record_format: super::session::RecordFormatArg,
}

fn fmt_q(q: &[f64]) -> String {
    q.iter()
        .map(|v| format!("{:7.2}°", v.to_degrees()))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Runs the demo.
pub fn run(a: DemoArgs) -> anyhow::Result<i32> {
    if a.kinematics {
        return kinematics();
    }
    let script = crate::config::root::root().scripts().join("tasks/demo.lua");
    let own = super::data_dir(&a.data, Some("demo"));
    let shown = if a.headless {
        super::aim::Shown::Printed
    } else {
        super::aim::Shown::Dashboard
    };
    let sag = super::aim::sag_for(&a.sag, &a.data, &own, "lite6", true, shown)?;
    let mut argv = vec![
        "run".to_string(),
        script.display().to_string(),
        "--sim".into(),
        "--scene".into(),
        "demo".into(),
        "--speed".into(),
        a.speed.clone(),
        "--data".into(),
        own.display().to_string(),
        "--sag".into(),
        sag.display().to_string(),
        "--timeout".into(),
        "900".into(),
        "--camera-fps".into(),
        a.camera_fps.clone(),
    ];
    if a.headless {
        argv.push("--headless".into());
    }
    if let Some(dir) = &a.record {
        argv.push("--record".into());
        argv.push(dir.display().to_string());
        argv.push("--record-fps".into());
        argv.push(a.record_fps.clone());
        argv.push("--record-format".into());
        argv.push(a.record_format.record_format.name().into());
    }
    if let Some(addr) = &a.foxglove.foxglove {
        argv.push(format!("--foxglove={addr}"));
    }
    let parsed = super::Cli::try_parse_from(std::iter::once("armlab".to_string()).chain(argv))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    super::run(parsed)
}

/// The kinematics walkthrough.
fn kinematics() -> anyhow::Result<i32> {
    let lite6 = load_robot("lite6")?;
    println!("== {} — {}", lite6.name(), lite6.description());
    let zero = Joints::zeros(6);
    for (label, q) in [
        ("zero", zero),
        ("home (Q_DEFAULT)", lite6.pose("home").unwrap_or(zero)),
    ] {
        let f = lite6.fk(FkMethod::Dh, &q, EndPoint::Flange)?.pose();
        let t = lite6.fk(FkMethod::Dh, &q, EndPoint::Tool)?.pose();
        println!(
            "{label:>17}: flange ({:.1}, {:.1}, {:.1}) mm rpy ({:.1}, {:.1}, {:.1})°; tool point ({:.1}, {:.1}, {:.1}) mm",
            f.x,
            f.y,
            f.z,
            f.roll.to_degrees(),
            f.pitch.to_degrees(),
            f.yaw.to_degrees(),
            t.x,
            t.y,
            t.z
        );
    }
    let q = [0.4, -0.3, 1.2, 0.5, -0.8, 1.1];
    let a = lite6.fk(FkMethod::Dh, &q, EndPoint::Flange)?;
    let b = lite6.fk(FkMethod::Pox, &q, EndPoint::Flange)?;
    let c = lite6.fk(FkMethod::Mdh, &q, EndPoint::Flange)?;
    println!(
        "DH vs PoX vs modified DH at q = [{}]: {:.1e} mm, {:.1e} mm apart",
        fmt_q(&q),
        (a.p - b.p).norm(),
        (a.p - c.p).norm()
    );
    let home = lite6.pose("home").unwrap_or(zero);
    let target = lite6.fk(FkMethod::Pox, &q, EndPoint::Tool)?;
    let sols = lite6.ik(&target, EndPoint::Tool, &home)?;
    println!(
        "closed-form IK of that tool pose: {} solutions (nearest home first)",
        sols.len()
    );
    for s in sols.as_slice() {
        let back = lite6.fk(FkMethod::Pox, s, EndPoint::Tool)?;
        println!(
            "   [{}]  error {:.1e} mm {:.1e} rad",
            fmt_q(s),
            (back.p - target.p).norm(),
            rotation_angle_between(&back.r, &target.r)
        );
    }
    let num = lite6.ik_numeric(&target, EndPoint::Tool, &home, &NumericOptions::default())?;
    println!("numeric IK from home: [{}]", fmt_q(&num));
    let far = crate::kin::Pose::from_array([600.0, 0.0, 200.0, std::f64::consts::PI, 0.0, 0.0])
        .to_frame();
    if let Err(e) = lite6.ik(&far, EndPoint::Tool, &home) {
        println!("IK of a tool point at (600, 0, 200): {e}");
    }

    let rx = load_robot("rx200")?;
    println!("\n== {} — {}", rx.name(), rx.description());
    let t = rx
        .fk(FkMethod::Pox, &Joints::zeros(5), EndPoint::Flange)?
        .pose();
    println!("zero: end effector ({:.3}, {:.3}, {:.3}) mm", t.x, t.y, t.z);
    let target = planar5_pose(250.0, 100.0, 80.0, std::f64::consts::FRAC_PI_2, 0.3);
    let seed = Joints::zeros(5);
    let sols = rx.ik(&target, EndPoint::Flange, &seed)?;
    println!(
        "IK of (250, 100, 80) mm pointing down, wrist 0.3 rad: {} configurations",
        sols.len()
    );
    for s in sols.as_slice() {
        println!("   [{}]", fmt_q(s));
    }
    println!(
        "\nTry: armlab fk --robot lite6 0 0 0 0 0 0 --json; armlab sweep --robot lite6 --n 500"
    );
    Ok(0)
}

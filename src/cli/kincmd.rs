//! `armlab fk`, `armlab ik` and `armlab sweep`.

use crate::kin::dh::DhChain;
use crate::kin::ik::{IkError, IkStructure, planar5_pose};
use crate::kin::load::load_robot;
use crate::kin::numeric::NumericOptions;
use crate::kin::pose::{Frame, Pose, rotation_angle_between};
use crate::kin::{EndPoint, FkMethod, Joints, RobotModel};
use crate::stats::Summary;
use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use rand::{Rng, SeedableRng};
use std::io::{BufRead, Write};
use std::path::PathBuf;

/// `armlab fk`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct FkArgs {
    /// Robot: a name under config/arm/ or a path to a TOML file.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// Joint angles (rad, or degrees with --deg), base first.
    pub q: Vec<f64>,
    /// Read joint angles in degrees.
    #[arg(long)]
    pub deg: bool,
    /// Formulation.
    #[arg(long, value_enum, default_value = "dh")]
    pub method: FkMethod,
    /// Report the tool point (the grasp point) instead of the flange.
    #[arg(long)]
    pub tool: bool,
    /// Print one JSON object: {"pose":[x,y,z,roll,pitch,yaw],"T":[[4 rows]]}.
    #[arg(long)]
    pub json: bool,
    /// Read one joint vector per line from standard input (whitespace-separated) and print
    /// one result per line.
    #[arg(long)]
    pub stdin: bool,
}

/// `armlab ik`.
#[derive(Debug, Args)]
#[command(allow_negative_numbers = true)]
pub struct IkArgs {
    /// Robot: a name under config/arm/ or a path to a TOML file.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// X Y Z ROLL PITCH YAW (mm, rad). For a 5-DOF arm also X Y Z PITCH [WRIST_ROTATE].
    pub pose: Vec<f64>,
    /// Seed configuration (rad, or deg with --deg); solutions are ordered by distance to it.
    /// Default: the robot's `home` pose.
    #[arg(long, num_args = 1..)]
    pub seed: Option<Vec<f64>>,
    /// Angles of the pose and the seed are in degrees (output stays in rad).
    #[arg(long)]
    pub deg: bool,
    /// The pose is of the tool point, not the flange.
    #[arg(long)]
    pub tool: bool,
    /// Use the numeric solver (one solution) instead of the closed form.
    #[arg(long)]
    pub numeric: bool,
    /// Print {"solutions":[[q...],...]}.
    #[arg(long)]
    pub json: bool,
}

/// What `sweep` compares against.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Against {
    /// Standard DH.
    Dh,
    /// Product of exponentials.
    Pox,
    /// Modified DH.
    Mdh,
    /// The firmware's flat DH list chained by our code (from --firmware-list or the model).
    Firmware,
}

/// `armlab sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Robot: a name under config/arm/ or a path to a TOML file.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
    /// Number of random configurations.
    #[arg(long, default_value_t = 500)]
    pub n: usize,
    /// Random seed (the same seed gives the same configurations).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Reference formulation.
    #[arg(long, value_enum, default_value = "dh")]
    pub method: FkMethod,
    /// Formulation compared with the reference.
    #[arg(long, value_enum, default_value = "pox")]
    pub against: Against,
    /// A file with the firmware's 28 DH floats (whitespace or comma separated) for
    /// `--against firmware`; default: the list this robot's firmware would report.
    #[arg(long)]
    pub firmware_list: Option<PathBuf>,
    /// Compare at the tool point instead of the flange.
    #[arg(long)]
    pub tool: bool,
    /// Write every sample (q, both positions, both errors) as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

fn end_point(tool: bool) -> EndPoint {
    if tool {
        EndPoint::Tool
    } else {
        EndPoint::Flange
    }
}

fn fk_json(t: &Frame) -> serde_json::Value {
    serde_json::json!({ "pose": t.pose().to_array(), "T": t.to_rows() })
}

/// `armlab fk`.
pub fn fk(a: FkArgs) -> anyhow::Result<i32> {
    let model = load_robot(&a.robot)?;
    let at = end_point(a.tool);
    let scale = if a.deg {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    if a.stdin {
        if !a.q.is_empty() {
            bail!("give joint angles either as arguments or with --stdin, not both");
        }
        return fk_stdin(&model, a.method, at, scale, a.json);
    }
    let q: Vec<f64> = a.q.iter().map(|v| v * scale).collect();
    if q.len() != model.joints() {
        bail!(
            "{} has {} joints ({}), got {} angles: {:?}",
            model.name(),
            model.joints(),
            model.joint_names().join(", "),
            q.len(),
            a.q
        );
    }
    let t = model.fk(a.method, &q, at)?;
    if a.json {
        println!("{}", fk_json(&t));
    } else {
        print_pose(&model, &q, a.method, at, &t);
    }
    Ok(0)
}

fn fk_stdin(
    model: &RobotModel,
    method: FkMethod,
    at: EndPoint,
    scale: f64,
    json: bool,
) -> anyhow::Result<i32> {
    let stdin = std::io::stdin();
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let mut failures = 0;
    for (i, line) in stdin.lock().lines().enumerate() {
        let line = line.context("reading standard input")?;
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let parsed: Result<Vec<f64>, _> = text.split_whitespace().map(str::parse::<f64>).collect();
        let result = match parsed {
            Err(e) => Err(format!("line {}: {e} in {text:?}", i + 1)),
            Ok(q) => {
                let q: Vec<f64> = q.iter().map(|v| v * scale).collect();
                model
                    .fk(method, &q, at)
                    .map_err(|e| format!("line {}: {e} in {text:?}", i + 1))
            }
        };
        match (result, json) {
            (Ok(t), true) => writeln!(out, "{}", fk_json(&t))?,
            (Ok(t), false) => {
                let p = t.pose();
                writeln!(
                    out,
                    "{:.6} {:.6} {:.6} {:.9} {:.9} {:.9}",
                    p.x, p.y, p.z, p.roll, p.pitch, p.yaw
                )?
            }
            (Err(e), true) => {
                failures += 1;
                writeln!(out, "{}", serde_json::json!({ "error": e }))?
            }
            (Err(e), false) => {
                failures += 1;
                eprintln!("armlab fk: {e}");
            }
        }
    }
    out.flush()?;
    Ok(if failures > 0 { 1 } else { 0 })
}

fn print_pose(model: &RobotModel, q: &[f64], method: FkMethod, at: EndPoint, t: &Frame) {
    let p = t.pose();
    let which = if at == EndPoint::Tool {
        "tool point"
    } else {
        "flange"
    };
    println!(
        "{} FK ({}, {which}) at q = [{}] rad",
        model.name(),
        format!("{method:?}").to_lowercase(),
        q.iter()
            .map(|v| format!("{v:.6}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    println!(
        "  position  x {:10.4}  y {:10.4}  z {:10.4}  mm",
        p.x, p.y, p.z
    );
    println!(
        "  rpy       roll {:9.4}°  pitch {:9.4}°  yaw {:9.4}°   ({:.6}, {:.6}, {:.6} rad)",
        p.roll.to_degrees(),
        p.pitch.to_degrees(),
        p.yaw.to_degrees(),
        p.roll,
        p.pitch,
        p.yaw
    );
    for row in t.to_rows() {
        println!(
            "  [{:10.6} {:10.6} {:10.6} {:12.6}]",
            row[0], row[1], row[2], row[3]
        );
    }
}

/// `armlab ik`.
pub fn ik(a: IkArgs) -> anyhow::Result<i32> {
    let model = load_robot(&a.robot)?;
    let at = end_point(a.tool);
    let ang = if a.deg {
        std::f64::consts::PI / 180.0
    } else {
        1.0
    };
    let planar = matches!(model.ik_structure(), IkStructure::Planar5 { .. });
    let target = match (a.pose.len(), planar) {
        (6, _) => Pose::from_array([
            a.pose[0],
            a.pose[1],
            a.pose[2],
            a.pose[3] * ang,
            a.pose[4] * ang,
            a.pose[5] * ang,
        ])
        .to_frame(),
        (4 | 5, true) => planar5_pose(
            a.pose[0],
            a.pose[1],
            a.pose[2],
            a.pose[3] * ang,
            a.pose.get(4).copied().unwrap_or(0.0) * ang,
        ),
        (k, _) => bail!(
            "give the pose as X Y Z ROLL PITCH YAW (mm, {}){}; got {k} values: {:?}",
            if a.deg { "deg" } else { "rad" },
            if planar {
                ", or X Y Z PITCH [WRIST_ROTATE] for this 5-DOF arm"
            } else {
                ""
            },
            a.pose
        ),
    };
    let seed: Joints = match &a.seed {
        Some(s) => {
            let s: Vec<f64> = s.iter().map(|v| v * ang).collect();
            Joints::from_slice(&s)
                .ok()
                .filter(|j| j.len() == model.joints())
                .with_context(|| {
                    format!(
                        "--seed needs {} angles for {}, got {:?}",
                        model.joints(),
                        model.name(),
                        s
                    )
                })?
        }
        None => model
            .pose("home")
            .unwrap_or_else(|| Joints::zeros(model.joints())),
    };
    let result = if a.numeric {
        model
            .ik_numeric(&target, at, &seed, &NumericOptions::default())
            .map(crate::kin::ik::IkSolutions::single)
    } else {
        model.ik_any(&target, at, &seed)
    };
    match result {
        Ok(sols) => {
            if a.json {
                let list: Vec<Vec<f64>> = sols.as_slice().iter().map(Joints::to_vec).collect();
                println!("{}", serde_json::json!({ "solutions": list }));
            } else {
                println!(
                    "{} IK: {} solution(s), nearest the seed first (rad)",
                    model.name(),
                    sols.len()
                );
                for (k, q) in sols.as_slice().iter().enumerate() {
                    println!(
                        "  {}: [{}]   deg [{}]",
                        k + 1,
                        q.iter()
                            .map(|v| format!("{v:9.6}"))
                            .collect::<Vec<_>>()
                            .join(", "),
                        q.iter()
                            .map(|v| format!("{:8.3}", v.to_degrees()))
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                }
            }
            Ok(0)
        }
        Err(e) => {
            report_ik_error(&e, a.json);
            Ok(2)
        }
    }
}

fn report_ik_error(e: &IkError, json: bool) {
    if json {
        println!(
            "{}",
            serde_json::json!({ "solutions": [], "error": e.to_string() })
        );
    }
    eprintln!("armlab ik: no solution: {e}");
}

/// One FK evaluator chosen by `--method` / `--against`.
enum Formulation<'a> {
    Model(&'a RobotModel, FkMethod),
    Firmware(&'a RobotModel, Box<DhChain>),
}

impl Formulation<'_> {
    fn fk(&self, q: &[f64], at: EndPoint) -> anyhow::Result<Frame> {
        Ok(match self {
            Formulation::Model(m, method) => m.fk(*method, q, at)?,
            Formulation::Firmware(m, chain) => m.at(chain.fk(q)?, at),
        })
    }
}

fn read_firmware_list(path: &PathBuf) -> anyhow::Result<Vec<f64>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let values: Result<Vec<f64>, _> = text
        .split(|c: char| c.is_whitespace() || c == ',' || c == '[' || c == ']')
        .filter(|s| !s.is_empty())
        .map(str::parse::<f64>)
        .collect();
    let values = values.with_context(|| format!("{}: expected numbers", path.display()))?;
    if values.len() != 28 {
        bail!(
            "{}: the firmware DH list has 28 floats (7 rows of offset, d, alpha, a), found {}",
            path.display(),
            values.len()
        );
    }
    Ok(values)
}

/// `armlab sweep`.
pub fn sweep(a: SweepArgs) -> anyhow::Result<i32> {
    let model = load_robot(&a.robot)?;
    if a.n == 0 {
        bail!("--n must be at least 1");
    }
    let reference = Formulation::Model(&model, a.method);
    let other = match a.against {
        Against::Dh => Formulation::Model(&model, FkMethod::Dh),
        Against::Pox => Formulation::Model(&model, FkMethod::Pox),
        Against::Mdh => Formulation::Model(&model, FkMethod::Mdh),
        Against::Firmware => {
            let list = match &a.firmware_list {
                Some(p) => read_firmware_list(p)?,
                None => model.firmware_dh_list().to_vec(),
            };
            let chain = model.firmware_chain(&list).map_err(anyhow::Error::msg)?;
            Formulation::Firmware(&model, Box::new(chain))
        }
    };
    let run = compare(&model, &reference, &other, &a)?;
    if let Some(path) = &a.csv {
        crate::fsutil::write_atomic(path, run.csv.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    print_sweep(&model, &a, &run);
    Ok(0)
}

/// What a sweep measured: the position (mm) and orientation (deg) differences of each
/// sample, the joints of the worst position difference, and the samples as CSV when asked.
struct SweepRun {
    pos: Vec<f64>,
    rot: Vec<f64>,
    worst: (f64, Vec<f64>),
    csv: String,
}

/// FK of `reference` against `other` at `a.n` random in-limit joint sets (seed `a.seed`).
fn compare(
    model: &RobotModel,
    reference: &Formulation,
    other: &Formulation,
    a: &SweepArgs,
) -> anyhow::Result<SweepRun> {
    let at = end_point(a.tool);
    let mut rng = rand::rngs::StdRng::seed_from_u64(a.seed);
    let mut run = SweepRun {
        pos: Vec::with_capacity(a.n),
        rot: Vec::with_capacity(a.n),
        worst: (0.0, Vec::new()),
        csv: String::new(),
    };
    if a.csv.is_some() {
        let qs: Vec<String> = (1..=model.joints()).map(|i| format!("q{i}")).collect();
        run.csv.push_str(&format!(
            "{},x_ref,y_ref,z_ref,x_other,y_other,z_other,position_error_mm,orientation_error_deg\n",
            qs.join(",")
        ));
    }
    for _ in 0..a.n {
        let q: Vec<f64> = model
            .limits()
            .iter()
            .map(|l| rng.random_range(l.min..=l.max))
            .collect();
        let ta = reference.fk(&q, at)?;
        let tb = other.fk(&q, at)?;
        let dp = (ta.p - tb.p).norm();
        let dr = rotation_angle_between(&ta.r, &tb.r).to_degrees();
        if a.csv.is_some() {
            let qs: Vec<String> = q.iter().map(|v| format!("{v:.12}")).collect();
            run.csv.push_str(&format!(
                "{},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.6e},{:.6e}\n",
                qs.join(","),
                ta.p.x,
                ta.p.y,
                ta.p.z,
                tb.p.x,
                tb.p.y,
                tb.p.z,
                dp,
                dr
            ));
        }
        if dp >= run.worst.0 {
            run.worst = (dp, q);
        }
        run.pos.push(dp);
        run.rot.push(dr);
    }
    Ok(run)
}

/// The sweep's summary: JSON with `--json`, else a table.
fn print_sweep(model: &RobotModel, a: &SweepArgs, run: &SweepRun) {
    let (sp, sr) = (Summary::of(&run.pos), Summary::of(&run.rot));
    let against = format!("{:?}", a.against).to_lowercase();
    let method = format!("{:?}", a.method).to_lowercase();
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "robot": model.name(), "n": a.n, "seed": a.seed, "method": method, "against": against,
                "position_mm": sp, "orientation_deg": sr, "worst_q": run.worst.1,
            })
        );
        return;
    }
    println!(
        "{}: {method} vs {against} over {} random in-limit configurations (seed {})",
        model.name(),
        a.n,
        a.seed
    );
    println!("                     mean        median      p95         max");
    println!(
        "  position (mm)      {:<11.3e} {:<11.3e} {:<11.3e} {:<11.3e}",
        sp.mean, sp.median, sp.p95, sp.max
    );
    println!(
        "  orientation (deg)  {:<11.3e} {:<11.3e} {:<11.3e} {:<11.3e}",
        sr.mean, sr.median, sr.p95, sr.max
    );
    println!(
        "  worst position error at q = [{}] rad",
        run.worst
            .1
            .iter()
            .map(|v| format!("{v:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(path) = &a.csv {
        println!("  samples written to {}", path.display());
    }
}

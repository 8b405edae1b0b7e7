//! Loading a robot: reads `config/arm/<name>.toml` (`config::arm::ArmFile`), validates every
//! table against the joint count, the limits and rigid-transform rules (errors name the file and
//! the key), and builds the [`RobotModel`].

use super::dh::{DhChain, DhConvention, DhRow};
use super::model::{JointLimit, RobotModel, Workspace};
use super::pose::Frame;
use super::pox::{PoxChain, Screw};
use crate::config::arm::{ArmFile, DhTable};
use crate::config::{ConfigError, locate, read_toml};
use nalgebra::{Matrix3, Matrix4, Vector3};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Loads a robot by name (`config/arm/<name>.toml`) or path.
pub fn load_robot(name_or_path: &str) -> Result<RobotModel, ConfigError> {
    let file = locate("arm", name_or_path)?;
    load_robot_file(&file)
}

/// Loads and validates a robot file.
pub fn load_robot_file(file: &Path) -> Result<RobotModel, ConfigError> {
    let raw: ArmFile = read_toml(file)?;
    build_model(file, raw)
}

/// Validates a parsed file and builds the model.
pub fn build_model(file: &Path, raw: ArmFile) -> Result<RobotModel, ConfigError> {
    let v = Validator { file };
    let n = raw.joints.len();
    if n == 0 || n > super::MAX_JOINTS {
        return Err(v.err(
            "joints",
            format!(
                "{n} joints named; a robot has 1 to {} joints",
                super::MAX_JOINTS
            ),
        ));
    }
    v.count("position_limits", raw.position_limits.len(), n)?;
    v.count("speed_limits", raw.speed_limits.len(), n)?;
    v.count("accel_limits", raw.accel_limits.len(), n)?;
    let limits = limits_of(&v, &raw)?;

    let dh = v.dh_chain("dh", DhConvention::Standard, &raw.dh, n)?;
    let mdh = match &raw.mdh {
        Some(t) => Some(v.dh_chain("mdh", DhConvention::Modified, t, n)?),
        None => None,
    };

    v.count("pox.screws", raw.pox.screws.len(), n)?;
    let mut screws = Vec::with_capacity(n);
    for (i, s) in raw.pox.screws.iter().enumerate() {
        screws.push(Screw::new(*s).map_err(|m| v.err(&format!("pox.screws[{i}]"), m.0))?);
    }
    let m = v.rigid("pox.m", &raw.pox.m)?;
    let pox = PoxChain::new(m, &screws).map_err(|e| v.err("pox.screws", e.0))?;

    let tool = tool_of(&v, &raw)?;

    raw.gripper.check().map_err(|e| v.err("gripper", e.0))?;
    if let Some(b) = &raw.body {
        b.check(n).map_err(|e| v.err("body", e.0))?;
    }
    if let Some(sv) = &raw.servos {
        let lims: Vec<(f64, f64)> = raw.position_limits.iter().map(|l| (l[0], l[1])).collect();
        sv.check(n, &lims).map_err(|e| v.err("servos", e.0))?;
    }
    if let Some(wc) = &raw.workcell
        && (wc.is_empty() || wc.contains(['/', '\\']) || wc.starts_with('.'))
    {
        return Err(v.err(
            "workcell",
            format!("{wc:?}: the name of a file in config/ without .toml, e.g. \"workcell_rx200\""),
        ));
    }
    if let Some(sg) = &raw.sag {
        sg.check(n).map_err(|e| v.err("sag", e.0))?;
    }

    let workspace = workspace_of(&v, &raw)?;
    let poses = poses_of(&v, &raw, &limits)?;

    let urdf = match &raw.urdf {
        None => None,
        Some(u) => {
            v.count("urdf.origins", u.origins.len(), n)?;
            Some(super::urdf::UrdfChain::new(&u.origins).map_err(|e| v.err("urdf.origins", e.0))?)
        }
    };
    let model = RobotModel::new(
        raw.name,
        raw.description,
        raw.joints,
        limits,
        dh,
        mdh,
        pox,
        raw.firmware.dh_convention,
        tool,
        workspace,
        poses,
    )
    .map_err(|e| v.err("pox", e.0))?
    .with_gripper(raw.gripper);
    let model = match raw.body {
        Some(b) => model.with_body(b),
        None => model,
    };
    let model = match raw.sag {
        Some(sg) => model.with_sag(sg),
        None => model,
    };
    let model = model.with_station(raw.servos, raw.workcell);
    match urdf {
        Some(u) => model.with_urdf(u).map_err(|e| v.err("urdf", e.0)),
        None => Ok(model),
    }
}

/// The joint limits: finite, ordered positions and positive speeds and accelerations.
fn limits_of(v: &Validator, raw: &ArmFile) -> Result<Vec<JointLimit>, ConfigError> {
    let n = raw.joints.len();
    let mut limits = Vec::with_capacity(n);
    for (i, (&[min, max], (&speed, &accel))) in raw
        .position_limits
        .iter()
        .zip(raw.speed_limits.iter().zip(raw.accel_limits.iter()))
        .enumerate()
    {
        let key = format!("position_limits[{i}]");
        if !min.is_finite() || !max.is_finite() {
            return Err(v.err(&key, format!("[{min}, {max}] must be finite numbers (rad)")));
        }
        if min > max {
            return Err(v.err(
                &key,
                format!(
                    "min {min} > max {max} for joint {} ({}): write [min, max] in rad",
                    i + 1,
                    raw.joints[i]
                ),
            ));
        }
        for (what, value, unit) in [
            ("speed_limits", speed, "rad/s"),
            ("accel_limits", accel, "rad/s²"),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(v.err(
                    &format!("{what}[{i}]"),
                    format!("{value} must be a positive number ({unit})"),
                ));
            }
        }
        limits.push(JointLimit {
            min,
            max,
            speed,
            accel,
        });
    }
    Ok(limits)
}

/// The tool frame: a finite offset (mm) and, if given, a rigid rotation.
fn tool_of(v: &Validator, raw: &ArmFile) -> Result<Frame, ConfigError> {
    if raw.tool.offset.iter().any(|x| !x.is_finite()) {
        return Err(v.err(
            "tool.offset",
            format!("{:?} must be finite (mm)", raw.tool.offset),
        ));
    }
    let o = raw.tool.offset;
    let tool = match raw.tool.rotation {
        None => Frame::translation(o[0], o[1], o[2]),
        Some(r) => v.rigid(
            "tool.rotation",
            &[
                [r[0][0], r[0][1], r[0][2], o[0]],
                [r[1][0], r[1][1], r[1][2], o[1]],
                [r[2][0], r[2][1], r[2][2], o[2]],
                [0.0, 0.0, 0.0, 1.0],
            ],
        )?,
    };
    Ok(tool)
}

/// The workspace box (mm): ordered corners, and a floor below the board only when allowed.
fn workspace_of(v: &Validator, raw: &ArmFile) -> Result<Option<Workspace>, ConfigError> {
    let workspace = match &raw.workspace {
        None => None,
        Some(w) => {
            for k in 0..3 {
                if w.min[k].partial_cmp(&w.max[k]) != Some(std::cmp::Ordering::Less) {
                    return Err(v.err(
                        "workspace",
                        format!(
                            "min {:?} must be below max {:?} on every axis (mm)",
                            w.min, w.max
                        ),
                    ));
                }
            }
            if w.min[2] < 0.0 && !w.allow_below_board {
                return Err(v.err(
                    "workspace",
                    format!(
                        "min z = {} mm is below the board (z = 0): the gripper would be let into it; write min z = 0, or add allow_below_board = true if nothing is there",
                        w.min[2]
                    ),
                ));
            }
            Some(Workspace {
                min: Vector3::from(w.min),
                max: Vector3::from(w.max),
                allow_below_board: w.allow_below_board,
            })
        }
    };
    Ok(workspace)
}

/// The named poses: one angle per joint, each within its limits.
fn poses_of(
    v: &Validator,
    raw: &ArmFile,
    limits: &[JointLimit],
) -> Result<BTreeMap<String, Vec<f64>>, ConfigError> {
    let n = raw.joints.len();
    let mut poses = BTreeMap::new();
    for (name, q) in &raw.poses {
        let key = format!("poses.{name}");
        v.count(&key, q.len(), n)?;
        for (i, (&qi, lim)) in q.iter().zip(limits).enumerate() {
            if !(qi >= lim.min && qi <= lim.max) {
                return Err(v.err(
                    &key,
                    format!(
                        "joint {} ({}) = {qi} rad is outside its limits [{}, {}]",
                        i + 1,
                        raw.joints[i],
                        lim.min,
                        lim.max
                    ),
                ));
            }
        }
        poses.insert(name.clone(), q.clone());
    }
    Ok(poses)
}

/// Helper that knows the file, for messages.
struct Validator<'a> {
    file: &'a Path,
}

impl Validator<'_> {
    fn err(&self, key: &str, message: String) -> ConfigError {
        ConfigError::Invalid {
            file: PathBuf::from(self.file),
            key: key.to_string(),
            message,
        }
    }

    fn count(&self, key: &str, got: usize, joints: usize) -> Result<(), ConfigError> {
        if got == joints {
            Ok(())
        } else {
            Err(self.err(
                key,
                format!("has {got} entries but `joints` names {joints} joints: give one per joint"),
            ))
        }
    }

    fn dh_chain(
        &self,
        key: &str,
        convention: DhConvention,
        t: &DhTable,
        n: usize,
    ) -> Result<DhChain, ConfigError> {
        self.count(&format!("{key}.rows"), t.rows.len(), n)?;
        for (i, r) in t.rows.iter().enumerate() {
            if r.iter().any(|x| !x.is_finite()) {
                return Err(self.err(&format!("{key}.rows[{i}]"), format!("{r:?} must be finite")));
            }
        }
        let end = match &t.end {
            Some(m) => self.rigid(&format!("{key}.end"), m)?,
            None => Frame::IDENTITY,
        };
        let rows: Vec<DhRow> = t.rows.iter().map(|r| DhRow::from_array(*r)).collect();
        DhChain::new(convention, &rows, end).map_err(|e| self.err(key, e.0))
    }

    /// A row-major 4×4 that must be a rigid transform.
    fn rigid(&self, key: &str, m: &[[f64; 4]; 4]) -> Result<Frame, ConfigError> {
        let mat = Matrix4::from_fn(|i, j| m[i][j]);
        if mat.iter().any(|x| !x.is_finite()) {
            return Err(self.err(key, "entries must be finite".into()));
        }
        let last = [m[3][0], m[3][1], m[3][2], m[3][3]];
        if last != [0.0, 0.0, 0.0, 1.0] {
            return Err(self.err(
                key,
                format!("last row is {last:?}, it must be [0, 0, 0, 1]"),
            ));
        }
        let r: Matrix3<f64> = mat.fixed_view::<3, 3>(0, 0).into_owned();
        let off = (r.transpose() * r - Matrix3::identity()).abs().max();
        if off > 1e-9 || r.determinant() < 0.0 {
            return Err(self.err(
                key,
                format!(
                    "the 3×3 rotation part is not a rotation (|RᵀR − I| = {off:.3e}, det = {:.6}): write an orthonormal, right-handed matrix",
                    r.determinant()
                ),
            ));
        }
        Ok(Frame::from_matrix4(&mat))
    }
}

//! Assembling a station from its parts — the robot, the arm (simulated, connected or given),
//! the simulator's pieces, the camera, the calibrations in the data folder and the script —
//! the one way every command and the tests build one. The CLI only turns its flags into the
//! choices here; a choice that does not fit the others is a [`BuildError`] naming the flag
//! that carries it.

use super::log_book::Level;
use super::{Pace, Runtime, RuntimeOptions, lock};
use crate::arm::Arm;
use crate::arm::sim::SimArm;
use crate::camera::Camera;
use crate::config::ConfigError;
use crate::config::workcell::Workcell;
use crate::kin::{Joints, RobotModel};
use crate::sim::noise::NoiseModel;
use crate::sim::world::{Piece, World};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Which arm the station drives.
pub enum ArmChoice {
    /// The simulator's, starting in a named pose of the robot.
    Sim,
    /// A real arm at a URL: `lite6://HOST` or `rx200:///dev/ttyUSB0`.
    Connect(String),
    /// An arm already made (a test's fake or a driver connected elsewhere).
    Given(Box<dyn Arm>),
}

impl ArmChoice {
    /// The arm `--sim` and `--arm URL` ask for: `--sim` wins, else the URL, else the simulator.
    pub fn from_flags(sim: bool, url: Option<&str>) -> ArmChoice {
        match url {
            Some(u) if !sim => ArmChoice::Connect(u.to_string()),
            _ => ArmChoice::Sim,
        }
    }
}

/// Which camera the station looks with.
pub enum CameraChoice {
    /// The simulator's with the simulated arm, none with a real one.
    Default,
    /// No camera.
    Off,
    /// The simulator's renderer of the workcell (and its pieces when there is a world).
    Sim,
    /// A folder from `armlab record`, a frame per request.
    Replay(PathBuf),
    /// A RealSense: the connected one (`None`) or a librealsense recording (`.bag`).
    RealSense(Option<PathBuf>),
    /// A camera already made (a test's).
    Given(Box<dyn Camera>),
}

impl std::str::FromStr for CameraChoice {
    type Err = BuildError;
    /// `--camera`'s words: `sim`, `none`, `replay:DIR`, `realsense`, `realsense:FILE.bag`.
    fn from_str(s: &str) -> Result<CameraChoice, BuildError> {
        Ok(match s {
            "sim" => CameraChoice::Sim,
            "none" => CameraChoice::Off,
            "realsense" => CameraChoice::RealSense(None),
            other => match (
                other.strip_prefix("replay:"),
                other.strip_prefix("realsense:"),
            ) {
                (Some(dir), _) => CameraChoice::Replay(dir.into()),
                (None, Some(file)) => CameraChoice::RealSense(Some(file.into())),
                (None, None) => {
                    return Err(BuildError::Choice(format!(
                        "--camera {other}: say sim, none, replay:DIR, realsense or realsense:FILE.bag"
                    )));
                }
            },
        })
    }
}

/// The simulator's pieces.
pub enum Pieces {
    /// The workcell's `[[blocks]]`.
    Workcell,
    /// A scene under `config/scenes/` (or a path).
    Scene(String),
    /// 6–12 blocks from the seed, clear of the tags.
    Random,
    /// These pieces.
    Given(Vec<Piece>),
}

impl Pieces {
    /// The pieces `--scene` names: none given, the workcell's; `random`; else a scene's name.
    pub fn from_flag(scene: Option<&str>) -> Pieces {
        match scene {
            None => Pieces::Workcell,
            Some("random") => Pieces::Random,
            Some(name) => Pieces::Scene(name.to_string()),
        }
    }
}

/// Why a station could not be assembled.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// A robot, workcell or scene file is wrong.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The robot has no such named pose.
    #[error("--start {pose}: {robot} has no such pose (it has: {known})")]
    NoSuchPose {
        /// The pose asked for.
        pose: String,
        /// The robot's name.
        robot: String,
        /// The poses it has, comma-separated.
        known: String,
    },
    /// Choices that do not fit together, or a choice this build or this robot cannot make.
    #[error("{0}")]
    Choice(String),
    /// The arm did not connect.
    #[error(transparent)]
    Arm(#[from] crate::arm::ArmError),
    /// The camera did not open.
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
    /// The simulator's pieces cannot be placed as asked.
    #[error("the simulator's pieces: {0}")]
    Pieces(#[from] crate::sim::world::WorldError),
    /// The camera's vision (tag detector, saved calibrations) could not be set up.
    #[error(transparent)]
    Vision(#[from] crate::vision::error::VisionError),
    /// The stop on signals could not be installed.
    #[error(transparent)]
    Signals(#[from] super::signals::SetupError),
    /// The script does not load (syntax, a missing module): the person fixes the file.
    #[error("{}: {}", script.display(), error.message)]
    Script {
        /// The script.
        script: PathBuf,
        /// What Lua said.
        error: crate::script::ScriptError,
    },
}

/// A station to be built; [`StationBuilder::build`] assembles it (nothing runs yet).
pub struct StationBuilder {
    /// The robot as asked for (name or path): stamped into results.
    robot_arg: String,
    model: Arc<RobotModel>,
    workcell: Option<Workcell>,
    opts: RuntimeOptions,
    arm: ArmChoice,
    start: String,
    camera: CameraChoice,
    pieces: Pieces,
    /// A world with the simulated arm only (`None`); `Some` says so for any arm.
    world: Option<bool>,
    noise: Option<NoiseModel>,
    /// Rays a pixel side the simulated camera renders with.
    samples: usize,
    saved_intrinsics: bool,
    stop_on_signals: bool,
    /// The competition event the station runs (the `world` ground truth is refused then).
    event: Option<String>,
}

impl StationBuilder {
    /// A station running `script` on `robot` (a name under `config/arm/` or a TOML path): by
    /// default the simulated arm at `home`, the workcell's pieces, the simulator's camera,
    /// `RuntimeOptions`' defaults.
    pub fn new(script: impl Into<PathBuf>, robot: &str) -> Result<StationBuilder, BuildError> {
        let model = Arc::new(crate::kin::load::load_robot(robot)?);
        Ok(StationBuilder::for_model(script, robot, model))
    }

    /// As [`StationBuilder::new`] with the robot model already loaded from `robot`.
    pub fn for_model(
        script: impl Into<PathBuf>,
        robot: &str,
        model: Arc<RobotModel>,
    ) -> StationBuilder {
        StationBuilder {
            robot_arg: robot.to_string(),
            model,
            workcell: None,
            opts: RuntimeOptions::new(script),
            arm: ArmChoice::Sim,
            start: "home".into(),
            camera: CameraChoice::Default,
            pieces: Pieces::Workcell,
            world: None,
            noise: None,
            samples: 2,
            saved_intrinsics: false,
            stop_on_signals: false,
            event: None,
        }
    }

    /// The robot model the station will drive.
    pub fn model(&self) -> &Arc<RobotModel> {
        &self.model
    }

    /// The workcell (default: the robot's station's, `config/<workcell>.toml`).
    pub fn workcell(mut self, w: Workcell) -> Self {
        self.workcell = Some(w);
        self
    }

    /// The arm.
    pub fn arm(mut self, arm: ArmChoice) -> Self {
        self.arm = arm;
        self
    }

    /// The named pose the simulated arm starts in.
    pub fn start(mut self, pose: &str) -> Self {
        self.start = pose.to_string();
        self
    }

    /// The camera.
    pub fn camera(mut self, camera: CameraChoice) -> Self {
        self.camera = camera;
        self
    }

    /// The simulator's pieces.
    pub fn pieces(mut self, pieces: Pieces) -> Self {
        self.pieces = pieces;
        self
    }

    /// Whether the station has a simulated world (default: with the simulated arm only).
    pub fn world(mut self, on: bool) -> Self {
        self.world = Some(on);
        self
    }

    /// The simulated camera's noise (default: the workcell's, with the run's seed).
    pub fn noise(mut self, noise: NoiseModel) -> Self {
        self.noise = Some(noise);
        self
    }

    /// Rays a pixel side the simulated camera renders with (default 2).
    pub fn render_samples(mut self, n: usize) -> Self {
        self.samples = n;
        self
    }

    /// How fast station time runs.
    pub fn pace(mut self, pace: Pace) -> Self {
        self.opts.pace = pace;
        self
    }

    /// Seed for the simulator (pieces, noise) and `ctx.seed`.
    pub fn seed(mut self, seed: u64) -> Self {
        self.opts.seed = seed;
        self
    }

    /// Where `data` reads and writes and the calibrations are found.
    pub fn data_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.opts.data_dir = dir.into();
        self
    }

    /// The fitted sag model (default: `DATA/sag.json`).
    pub fn sag_file(mut self, file: Option<PathBuf>) -> Self {
        self.opts.sag_file = file;
        self
    }

    /// Start a good reload by itself.
    pub fn auto_run(mut self, on: bool) -> Self {
        self.opts.auto_run = on;
        self
    }

    /// Watch the script's files for hot reload (default on).
    pub fn watch(mut self, on: bool) -> Self {
        self.opts.watch = on;
        self
    }

    /// On the real clock, the most frames a second a streaming camera takes (0: on request).
    pub fn camera_fps(mut self, fps: f64) -> Self {
        self.opts.camera_fps = fps;
        self
    }

    /// Longest the script may run without yielding.
    pub fn watchdog(mut self, budget: Duration) -> Self {
        self.opts.host.watchdog = budget;
        self
    }

    /// The folder `require` finds the shared Lua modules in.
    pub fn lib_dir(mut self, dir: impl Into<PathBuf>) -> Self {
        self.opts.host.lib_dir = dir.into();
        self
    }

    /// One `ctx.args` entry.
    pub fn arg(mut self, key: &str, value: &str) -> Self {
        self.opts.args.insert(key.to_string(), value.to_string());
        self
    }

    /// `ctx.args` entries written `key=value` (`--arg`'s form).
    pub fn args_written<S: AsRef<str>>(mut self, args: &[S]) -> Result<Self, BuildError> {
        for kv in args {
            let kv = kv.as_ref();
            let Some((k, v)) = kv.split_once('=') else {
                return Err(BuildError::Choice(format!("--arg {kv:?}: write key=value")));
            };
            self = self.arg(k, v);
        }
        Ok(self)
    }

    /// Use `DATA/intrinsics.json` instead of the camera's own intrinsics.
    pub fn saved_intrinsics(mut self, on: bool) -> Self {
        self.saved_intrinsics = on;
        self
    }

    /// The station runs competition event `name`: scripts see no `world` ground truth.
    pub fn event(mut self, name: &str) -> Self {
        self.event = Some(name.to_string());
        self
    }

    /// Once the arm is the station's, a signal (Ctrl-C, SIGTERM, a terminal gone) stops it
    /// before the process ends (the command line's stations; a test's own process keeps its
    /// signals).
    pub fn stop_on_signals(mut self) -> Self {
        self.stop_on_signals = true;
        self
    }

    /// Assembles the station: the arm in the safety layer, the script loaded, the world and
    /// the camera attached, the calibrations of the data folder read.
    pub fn build(mut self) -> Result<Runtime, BuildError> {
        let sim_arm = matches!(self.arm, ArmChoice::Sim);
        let (arm, connected) = self.make_arm()?;
        let w = match &self.workcell {
            Some(w) => w.clone(),
            None => crate::config::workcell::load_workcell(self.model.workcell_name())?,
        };
        let camera_words = self.camera_words(sim_arm);
        let mut opts = self.opts.clone();
        opts.workcell = Some(Arc::new(w.clone()));
        opts.provenance = Some(self.stamp(&camera_words, arm.describe()));
        let script = opts.host.script.clone();
        let mut rt = Runtime::new(opts, arm, self.model.clone())
            .map_err(|error| BuildError::Script { script, error })?;
        if self.stop_on_signals {
            super::signals::install(rt.estop_line())?;
        }
        if let Some(text) = connected {
            lock(rt.station()).log(Level::Info, "arm", text);
        }
        lock(rt.station()).set_event(self.event.take());
        let world = if self.world.unwrap_or(sim_arm) {
            let world = Arc::new(Mutex::new(self.make_world(&w)?));
            rt.attach_world(world.clone());
            self.warn_unaimed_sag(&rt, &w);
            Some(world)
        } else {
            None
        };
        let saved_intrinsics = self.saved_intrinsics;
        if matches!(self.camera, CameraChoice::Default) && !sim_arm {
            // Said at start, not when the task first looks.
            lock(rt.station()).log(
                Level::Warn,
                "runtime",
                "this station has no camera: a connected arm gets none unless asked (--camera realsense, or --camera replay:DIR); cam, calib and vision calls fail with kind no_camera",
            );
        }
        if let Some(cam) = self.make_camera(&w, world, sim_arm)? {
            rt.attach_camera(cam, w)?;
            if saved_intrinsics {
                rt.use_saved_intrinsics()?;
            }
        }
        Ok(rt)
    }

    /// The arm, and for a connected one the line that says what answered.
    fn make_arm(&mut self) -> Result<(Box<dyn Arm>, Option<String>), BuildError> {
        let choice = std::mem::replace(&mut self.arm, ArmChoice::Sim);
        match choice {
            ArmChoice::Sim => {
                let start = self
                    .model
                    .pose(&self.start)
                    .ok_or_else(|| BuildError::NoSuchPose {
                        pose: self.start.clone(),
                        robot: self.model.name().to_string(),
                        known: self
                            .model
                            .poses()
                            .keys()
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(", "),
                    })?;
                let q = Joints::from_slice(&start)
                    .map_err(|e| BuildError::Choice(format!("--start {}: {e}", self.start)))?;
                Ok((Box::new(SimArm::new(self.model.clone(), q)), None))
            }
            ArmChoice::Connect(url) => {
                if self.opts.pace != Pace::Real(1.0) {
                    return Err(BuildError::Choice(
                        "--speed applies to the simulator; a real arm runs in real time".into(),
                    ));
                }
                let (arm, what) = connect_arm(&url, &self.model)?;
                Ok((arm, Some(format!("connected to {url} ({what})"))))
            }
            ArmChoice::Given(arm) => Ok((arm, None)),
        }
    }

    /// The simulator's world: the pieces asked for, the robot's gripper.
    fn make_world(&mut self, w: &Workcell) -> Result<World, BuildError> {
        let gripper = *self.model.gripper().ok_or_else(|| {
            BuildError::Choice(format!(
                "the simulator needs the gripper's geometry: add a [gripper] table to config/arm/{}.toml (see lite6.toml)",
                self.model.name()
            ))
        })?;
        let pieces = std::mem::replace(&mut self.pieces, Pieces::Workcell);
        Ok(pieces_world(pieces, self.opts.seed, w)?.with_gripper(gripper))
    }

    /// On a simulated arm that sags with no fitted model to aim it: a student should hear why
    /// the tool lands low.
    fn warn_unaimed_sag(&self, rt: &Runtime, w: &Workcell) {
        let Some(sag) = self.model.sag().filter(|_| w.sag) else {
            return;
        };
        // The calibration that makes the model is not told to run itself.
        let calibrating = self
            .opts
            .host
            .script
            .file_name()
            .is_some_and(|n| n == "calibrate_volume.lua");
        let mut s = lock(rt.station());
        if calibrating {
            s.log(
                Level::Info,
                "runtime",
                "calibrating the working volume: the arm visits poses over the board with the tagged fixture; the fit is saved as sag.json",
            );
        } else if s.sag_model().is_none() {
            let text = format!(
                "the simulated {} sags ([sim] arm_sag in config/{}.toml) and this station has no sag.json: the tool lands up to {:.0} mm low on the board; run scripts/tasks/calibrate_volume.lua once (or pass --sag FILE)",
                self.model.name(),
                self.model.workcell_name(),
                sag.board_worst_mm(&self.model, w.cubes.large_mm / 2.0)
            );
            s.log(Level::Warn, "runtime", text);
        }
    }

    /// The camera, or none.
    fn make_camera(
        &mut self,
        w: &Workcell,
        world: Option<Arc<Mutex<World>>>,
        sim_arm: bool,
    ) -> Result<Option<Box<dyn Camera>>, BuildError> {
        let choice = std::mem::replace(&mut self.camera, CameraChoice::Off);
        Ok(match choice {
            CameraChoice::Default if !sim_arm => None,
            CameraChoice::Off => None,
            CameraChoice::Default | CameraChoice::Sim => {
                let scene = crate::sim::render::Scene::from_workcell(w)
                    .map_err(crate::sim::world::WorldError::from)?;
                let noise = self.noise.unwrap_or(NoiseModel {
                    seed: self.opts.seed,
                    ..w.noise
                });
                let cam = crate::camera::sim::SimCamera::new(
                    scene,
                    w.intrinsics,
                    w.camera,
                    w.depth_scale,
                    noise,
                    self.samples,
                );
                Some(Box::new(match world {
                    Some(world) => cam.with_world(world),
                    None => cam,
                }))
            }
            CameraChoice::Replay(dir) => {
                Some(Box::new(crate::camera::replay::ReplayCamera::open(&dir)?))
            }
            CameraChoice::RealSense(file) => Some(open_realsense(file.as_deref(), self.opts.pace)?),
            CameraChoice::Given(cam) => Some(cam),
        })
    }

    /// The camera in `--camera`'s words, as a result's stamp names it.
    fn camera_words(&self, sim_arm: bool) -> String {
        match &self.camera {
            CameraChoice::Default if sim_arm => "sim".into(),
            CameraChoice::Default | CameraChoice::Off => "none".into(),
            CameraChoice::Sim => "sim".into(),
            CameraChoice::Replay(d) => format!("replay:{}", d.display()),
            CameraChoice::RealSense(None) => "realsense".into(),
            CameraChoice::RealSense(Some(f)) => {
                // A recording is named by its contents too: two takes saved under one name differ.
                let mut words = format!("realsense:{}", f.display());
                if let Some(h) = crate::provenance::hash_files(std::slice::from_ref(f)) {
                    words = format!("{words} (sha256 {})", h.sha256);
                }
                words
            }
            CameraChoice::Given(c) => c.describe(),
        }
    }

    /// The stamp a run on these settings carries: the code, the robot's and workcell's configs,
    /// the calibration in the data folder (and the sag file), the seed, speed and backends.
    fn stamp(&self, camera: &str, arm: String) -> crate::provenance::Stamp {
        let o = &self.opts;
        crate::provenance::Stamp {
            calibration: crate::provenance::calibration_hashes(&o.data_dir, o.sag_file.as_deref()),
            seed: o.seed,
            speed: match o.pace {
                Pace::Max => "max".into(),
                Pace::Real(v) => format!("{v}"),
            },
            arm,
            camera: camera.to_string(),
            ..crate::provenance::Stamp::for_robot(
                &self.robot_arg,
                self.model.name(),
                self.model.workcell_name(),
            )
        }
    }
}

/// Connects to the real arm at `url` (`lite6://…` or `rx200://…`) for `model`; gives the arm
/// and what answered (firmware version, servos found).
pub fn connect_arm(
    url: &str,
    model: &Arc<RobotModel>,
) -> Result<(Box<dyn Arm>, String), BuildError> {
    if url.starts_with("rx200://") {
        if model.servos().is_none() {
            return Err(BuildError::Choice(format!(
                "--arm {url} drives a Dynamixel arm; {} has no [servos] table: add --robot rx200",
                model.name()
            )));
        }
        let addr: crate::arm::rx200::Rx200Address = url.parse().map_err(BuildError::Choice)?;
        let arm = crate::arm::rx200::Rx200Arm::connect(addr, model.clone())?;
        let what = arm.servos_found().to_string();
        return Ok((Box::new(arm), what));
    }
    if url.starts_with("lite6://") && model.servos().is_some() {
        return Err(BuildError::Choice(format!(
            "--arm {url} is a Lite 6; --robot {} is a Dynamixel arm: use --robot lite6",
            model.name()
        )));
    }
    let addr: crate::arm::lite6::Lite6Address = url.parse().map_err(|e: String| {
        BuildError::Choice(format!("{e}; or rx200:///dev/ttyUSB0 for an RX200"))
    })?;
    let arm = crate::arm::lite6::Lite6Arm::connect(addr, model.clone())?;
    let what = arm.version().to_string();
    Ok((Box::new(arm), what))
}

/// The simulator's world holding `pieces` (`seed` places the random ones), with the workcell's
/// block sizes and density.
pub fn pieces_world(pieces: Pieces, seed: u64, w: &Workcell) -> Result<World, BuildError> {
    let placed = |blocks: &[crate::config::workcell::BlockPlacement]| {
        World::from_placements(blocks, w.cubes)
    };
    let mut world = match pieces {
        Pieces::Workcell => placed(&w.blocks)?,
        Pieces::Scene(name) => placed(&crate::config::workcell::load_scene(&name, &w.cubes)?)?,
        Pieces::Random => {
            let spec = crate::sim::scenes::SceneSpec {
                keep_out: w.tags.iter().map(|t| t.centre).collect(),
                ..crate::sim::scenes::SceneSpec::of(&w.cubes)
            };
            let mut world = World::new(w.cubes);
            for p in crate::sim::scenes::generate(&spec, seed)? {
                world.spawn(p)?;
            }
            world
        }
        Pieces::Given(list) => {
            let mut world = World::new(w.cubes);
            for p in list {
                world.spawn(p)?;
            }
            world
        }
    };
    world.density_kg_m3 = w.density_kg_m3;
    Ok(world)
}

/// A RealSense: the connected one, or a librealsense recording (`.bag`) played frame by frame
/// on the virtual clock and in real time (times the speed) otherwise.
pub fn open_realsense(file: Option<&Path>, pace: Pace) -> Result<Box<dyn Camera>, BuildError> {
    // librealsense would wait on a FIFO and read a device for ever (a missing file or a
    // folder it says itself).
    if let Some(f) = file
        && let Ok(meta) = std::fs::metadata(f)
        && !meta.is_file()
        && !meta.is_dir()
    {
        return Err(BuildError::Choice(format!(
            "--camera realsense:{}: not a regular file (a FIFO or a device): give a .bag file",
            f.display()
        )));
    }
    #[cfg(feature = "realsense")]
    {
        use crate::camera::realsense::{FilePace, RealSenseCamera};
        Ok(Box::new(match file {
            None => RealSenseCamera::open()?,
            Some(f) => RealSenseCamera::open_file(
                f,
                match pace {
                    Pace::Max => FilePace::AsAsked,
                    Pace::Real(s) => FilePace::RealTime(s),
                },
            )?,
        }))
    }
    #[cfg(not(feature = "realsense"))]
    {
        let _ = pace;
        Err(BuildError::Choice(format!(
            "--camera {}: this armlab was built without the realsense feature (run scripts/setup-realsense.sh, then cargo build --features realsense)",
            match file {
                Some(f) => format!("realsense:{}", f.display()),
                None => "realsense".into(),
            }
        )))
    }
}

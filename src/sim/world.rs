//! The simulated workcell's pieces and what the gripper does to them ("physics-lite").
//!
//! - Closing the gripper grasps a piece when the tool point is near the piece's centre, the
//!   gripper points down, the pads are on the piece, the jaws are square to its faces and it
//!   fits the 50 mm stroke; otherwise the grasp misses (and says why).
//! - A held piece follows the tool. Opening the gripper drops it straight down onto whatever is
//!   under its centre of mass: the board or the top of a stack; a piece whose centre is not
//!   over a support falls beside it.
//! - Pieces rest on the highest support under their centre; taking one from a stack lets the
//!   ones above fall.
//! - The fingers, the palm and the held piece are boxes; entering any other piece (or the board)
//!   is reported once per contact as a collision and counted.
//! - The tool frame it is given is where the arm really is (the station applies the robot's sag
//!   model to the commanded joints when the workcell turns it on); [`World::held_mass_kg`] is the
//!   payload that sag model carries.
//!
//! Jaw convention: the jaws close along the tool frame's y axis; the tool's z axis points from
//! the flange through the grasp point (down for a top-down grasp).

use super::obb::Obb;
use super::shapes::Shape;
use crate::arm::GripperState;
use crate::config::gripper::Gripper;
use crate::config::pieces::Cubes;
use crate::kin::pose::Frame;
use nalgebra::{Matrix3, Vector3};

pub use super::piece::Piece;
use super::piece::yaw_matrix;

/// Why the world refused a change.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// A piece or fixture with a value out of range, or past the world's room; the words
    /// quote the value and the range.
    #[error("{0}")]
    Refused(String),
    /// The arm's joints do not fit the robot.
    #[error(transparent)]
    Arm(#[from] crate::kin::JointsError),
    /// A tag the AprilTag family does not have.
    #[error(transparent)]
    Tag(#[from] super::tags::NoSuchTag),
}

/// How forgiving a grasp is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspRules {
    /// Largest horizontal distance of the grasp point from the piece's centre (mm).
    pub centre_mm: f64,
    /// Largest angle between the jaws and the piece's faces (rad).
    pub yaw_rad: f64,
    /// Largest tilt of the tool from pointing down (rad).
    pub tilt_rad: f64,
}

impl Default for GraspRules {
    fn default() -> Self {
        GraspRules {
            centre_mm: 8.0,
            yaw_rad: 12f64.to_radians(),
            tilt_rad: 15f64.to_radians(),
        }
    }
}

/// Something the world reports.
#[derive(Clone, Debug, PartialEq)]
pub enum WorldEvent {
    /// A piece is now held.
    Grasped(String),
    /// A grasp took nothing, and why.
    Missed(String),
    /// A piece was put down.
    Placed(String),
    /// A collision began.
    Collision(String),
}

impl WorldEvent {
    /// For the log.
    pub fn text(&self) -> String {
        match self {
            WorldEvent::Grasped(s) => format!("grasped {s}"),
            WorldEvent::Missed(s) => format!("grasp missed: {s}"),
            WorldEvent::Placed(s) => format!("released {s}"),
            WorldEvent::Collision(s) => format!("collision: {s}"),
        }
    }
}

struct Held {
    index: usize,
    /// The piece's frame in the tool frame.
    rel: Frame,
    /// The tool's height when the jaws closed (mm): until the tool has lifted the piece off
    /// what it stood on, that surface bears its weight, not the arm.
    grasp_z: f64,
}

/// How far (mm) the tool lifts a grasped piece before the arm carries all of its weight (the
/// board or the stack under it bears the rest until then).
const LIFT_OFF_MM: f64 = 2.0;

/// How a piece that would cut into a neighbour is moved off: this many steps of
/// [`PUSH_STEP_MM`], then up to [`PUSH_JUMPS`] jumps clear of the one in the way.
const PUSH_STEPS: usize = 20;
/// See [`PUSH_STEPS`] (mm).
const PUSH_STEP_MM: f64 = 3.0;
/// See [`PUSH_STEPS`].
const PUSH_JUMPS: usize = 40;

/// Most pieces a world holds: more than a layer of 25 mm cubes over 600 × 600 mm (576); the
/// camera renders every one in every frame.
pub const MAX_PIECES: usize = 600;

/// The pieces and the gripper's effect on them.
pub struct World {
    pieces: Vec<Piece>,
    held: Option<Held>,
    last_gripper: GripperState,
    contacts: std::collections::BTreeSet<(String, u32)>,
    collisions: u32,
    /// Collisions since the world was made (a reset or clear does not forget them): what
    /// `armlab run` judges a run by.
    all_collisions: u32,
    next_id: u32,
    /// Grasp tolerances.
    pub rules: GraspRules,
    /// The pieces' density (kg/m³), for the payload the arm carries (workcell `[cubes]`).
    pub density_kg_m3: f64,
    /// Bumped on every change the camera can see.
    version: u64,
    /// The workcell's cube sizes (for names: "large", "small").
    cubes: Cubes,
    /// The gripper's geometry (robot config); `None` for a world only a camera looks at.
    gripper: Option<Gripper>,
    /// A printed checkerboard held by the gripper: the plate (pose updated each step) and its
    /// frame in the tool frame.
    plate: Option<(super::render::Checkerboard, Frame)>,
    /// The tagged fixture in the gripper, and where it sits in the tool frame.
    tag: Option<(super::render::TagPlate, Frame)>,
    /// The arm's body for the camera.
    arm: Vec<crate::kin::body::PaintedSolid>,
    /// Where the tool really was at the last step.
    tool: Frame,
}

impl World {
    /// An empty board in a workcell with `cubes`, with no gripper yet (a scene for the camera;
    /// [`Self::with_gripper`] gives it the arm's).
    pub fn new(cubes: Cubes) -> World {
        World {
            pieces: Vec::new(),
            held: None,
            last_gripper: GripperState::Open,
            contacts: Default::default(),
            collisions: 0,
            all_collisions: 0,
            next_id: 1,
            rules: GraspRules::default(),
            density_kg_m3: 600.0,
            version: 0,
            cubes,
            gripper: None,
            plate: None,
            tag: None,
            arm: Vec::new(),
            tool: Frame::translation(0.0, 0.0, 0.0),
        }
    }

    /// A world holding the placed blocks (a workcell's or a scene's).
    pub fn from_placements(
        blocks: &[crate::config::workcell::BlockPlacement],
        cubes: Cubes,
    ) -> Result<World, WorldError> {
        let mut w = World::new(cubes);
        for b in blocks {
            w.spawn(Piece::from_placement(b))?;
        }
        Ok(w)
    }

    /// The workcell's cube sizes this world names pieces by.
    pub fn cubes(&self) -> &Cubes {
        &self.cubes
    }

    /// The same world with the arm's gripper: closing it grasps, its boxes collide.
    pub fn with_gripper(mut self, gripper: Gripper) -> World {
        self.gripper = Some(gripper);
        self
    }

    /// The gripper's geometry, if the world has a gripper.
    pub fn gripper(&self) -> Option<&Gripper> {
        self.gripper.as_ref()
    }

    /// The pieces as the renderer draws them.
    pub fn bodies(&self) -> Vec<super::render::BlockBody> {
        self.pieces
            .iter()
            .map(|p| super::render::BlockBody {
                colour: p.colour.rgb(),
                size: p.size,
                base: p.base,
                yaw: p.yaw,
                shape: p.shape,
            })
            .collect()
    }

    /// Puts a printed checkerboard (`cols × rows` inner corners of `square` mm) in the gripper:
    /// the plate's centre 5 mm past the grasp point, its printed side facing back along the
    /// tool (up, toward the camera, when the tool points down).
    pub fn hold_checkerboard(
        &mut self,
        cols: usize,
        rows: usize,
        square: f64,
    ) -> Result<[f64; 3], WorldError> {
        if cols < 3 || rows < 3 || cols == rows {
            return Err(WorldError::Refused(format!(
                "a {cols}×{rows} checkerboard: give at least 3 × 3 inner corners, with different counts (e.g. 9 × 6) so its orientation is known"
            )));
        }
        if !(square.is_finite() && square > 5.0 && square < 100.0) {
            return Err(WorldError::Refused(format!(
                "square {square} mm: between 5 and 100 mm"
            )));
        }
        // Held by a tab at its edge, as a paddle: the plate's centre is out along the tool's x
        // by its half width and the palm's half depth, so the gripper (drawn in the camera's
        // picture) is beside the printed squares, not over them.
        let margin = square / 2.0;
        let half_x = (cols + 1) as f64 * square / 2.0 + margin;
        let palm = self.gripper.map_or(0.0, |g| g.palm_depth_mm / 2.0);
        let mount = Frame {
            r: Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0),
            p: Vector3::new(half_x + palm, 0.0, 5.0),
        };
        let board = super::render::Checkerboard {
            frame: mount,
            cols,
            rows,
            square,
            margin,
        };
        self.plate = Some((board, mount));
        self.version += 1;
        Ok([mount.p.x, mount.p.y, mount.p.z])
    }

    /// Puts the tagged fixture in the gripper: tagStandard41h12 tag `id`, `size` mm between its
    /// outer black corners, on a bracket that holds its centre at `offset` in the tool frame
    /// (mm; the tool's z points out of the gripper), its face looking back along the tool's
    /// axis (up, toward the camera, when the tool points down).
    pub fn hold_tag(&mut self, id: u32, size: f64, offset: [f64; 3]) -> Result<(), WorldError> {
        if !(size.is_finite() && size > 5.0 && size < 100.0) {
            return Err(WorldError::Refused(format!(
                "tag size {size} mm: between 5 and 100 mm"
            )));
        }
        if !offset.iter().all(|v| v.is_finite() && v.abs() < 200.0) {
            return Err(WorldError::Refused(format!(
                "the tag at {offset:?} mm from the grasp point: each within ±200 mm"
            )));
        }
        let pattern = super::tags::tag_standard_41h12(id)?;
        // The face looks back along the tool's −z; its x and y are the tool's x and −y (a
        // right-handed frame).
        let mount = Frame {
            r: Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0),
            p: Vector3::from(offset),
        };
        let plate = super::render::TagPlate {
            frame: mount,
            size,
            id,
            pattern,
            margin: size / 5.0,
        };
        self.tag = Some((plate, mount));
        self.version += 1;
        Ok(())
    }

    /// Takes the tagged fixture out of the gripper.
    pub fn drop_tag(&mut self) {
        self.tag = None;
        self.version += 1;
    }

    /// The tag plates in view (the held fixture, where the gripper has it).
    pub fn tag_plates(&self) -> Vec<super::render::TagPlate> {
        self.tag.iter().map(|(p, _)| p.clone()).collect()
    }

    /// Takes the checkerboard out of the gripper.
    pub fn drop_checkerboard(&mut self) {
        self.plate = None;
        self.version += 1;
    }

    /// The checkerboards in view (the held one, where the gripper has it).
    pub fn checkerboards(&self) -> Vec<super::render::Checkerboard> {
        self.plate.iter().map(|(b, _)| *b).collect()
    }

    /// The pieces (ground truth).
    pub fn pieces(&self) -> &[Piece] {
        &self.pieces
    }

    /// The id of the held piece.
    pub fn held(&self) -> Option<u32> {
        self.held.as_ref().map(|h| self.pieces[h.index].id)
    }

    /// Collisions since the last reset.
    pub fn collisions(&self) -> u32 {
        self.collisions
    }

    /// Collisions since the world was made, resets and clears included.
    pub fn all_collisions(&self) -> u32 {
        self.all_collisions
    }

    /// Changes with every visible change (for the camera's cache).
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Removes every piece.
    pub fn clear(&mut self) {
        self.pieces.clear();
        self.held = None;
        self.contacts.clear();
        self.collisions = 0;
        self.next_id = 1;
        self.version += 1;
    }

    /// Adds a piece; it falls onto whatever is under its centre (or is moved off what it
    /// would cut into). Returns its id; refused past [`MAX_PIECES`].
    pub fn spawn(&mut self, mut piece: Piece) -> Result<u32, WorldError> {
        if !(piece.size.is_finite() && piece.size > 0.0 && piece.size <= 100.0) {
            return Err(WorldError::Refused(format!(
                "size {} mm: a piece is between 0 and 100 mm",
                piece.size
            )));
        }
        if !piece.base.iter().chain([&piece.yaw]).all(|v| v.is_finite()) {
            return Err(WorldError::Refused(format!(
                "position {:?} must be finite numbers",
                piece.base
            )));
        }
        if self.pieces.len() >= MAX_PIECES {
            return Err(WorldError::Refused(format!(
                "the world holds {} pieces already, the most it takes ({MAX_PIECES}); clear it or remove some",
                self.pieces.len()
            )));
        }
        piece.id = self.next_id;
        self.next_id += 1;
        let id = piece.id;
        self.pieces.push(piece);
        // Everything else is at rest already: only the new piece falls (settling the whole
        // world again would make every spawn cost the square of the pieces).
        let others: Vec<usize> = (0..self.pieces.len() - 1)
            .filter(|i| self.held.as_ref().is_none_or(|h| h.index != *i))
            .collect();
        self.rest_on(self.pieces.len() - 1, &others);
        self.version += 1;
        Ok(id)
    }

    /// One step: the tool frame from FK (mm) and the gripper's state.
    pub fn step(&mut self, tool_fk: &Frame, gripper: GripperState) -> Vec<WorldEvent> {
        let tool = *tool_fk;
        self.tool = tool;
        let mut events = Vec::new();
        let was = std::mem::replace(&mut self.last_gripper, gripper);
        if gripper == GripperState::Closed && was != GripperState::Closed && self.held.is_none() {
            events.push(self.grasp(&tool));
        }
        if matches!(gripper, GripperState::Open | GripperState::Stopped) && self.held.is_some() {
            events.push(self.release());
        }
        if let Some(h) = &self.held {
            let f = tool.mul(&h.rel);
            let p = &mut self.pieces[h.index];
            let yaw = f.r[(1, 0)].atan2(f.r[(0, 0)]);
            if (p.base[0] - f.p.x).abs() + (p.base[1] - f.p.y).abs() + (p.base[2] - f.p.z).abs()
                > 1e-9
                || (p.yaw - yaw).abs() > 1e-12
            {
                p.base = [f.p.x, f.p.y, f.p.z];
                p.yaw = yaw;
                self.version += 1;
            }
        }
        if let Some((board, mount)) = &mut self.plate {
            let f = tool.mul(mount);
            if f != board.frame {
                board.frame = f;
                self.version += 1;
            }
        }
        if let Some((plate, mount)) = &mut self.tag {
            let f = tool.mul(mount);
            if f != plate.frame {
                plate.frame = f;
                self.version += 1;
            }
        }
        events.extend(self.check_collisions(&tool, gripper));
        events
    }

    /// Where the tool point really was at the last step (the sagged arm's, not FK's of the
    /// commanded joints).
    pub fn tool(&self) -> Frame {
        self.tool
    }

    /// The mass of the piece in the gripper (kg; 0 when empty): its volume (its bounding box,
    /// a cube's for the lab's blocks) at the workcell's density.
    pub fn held_mass_kg(&self) -> f64 {
        self.held.as_ref().map_or(0.0, |h| {
            let p = &self.pieces[h.index];
            let [hx, hy, hz] = p.shape.extents(p.size);
            self.density_kg_m3 * (2.0 * hx) * (2.0 * hy) * hz * 1e-9
        })
    }

    /// The weight (kg) the arm carries of the piece in its gripper: none while the piece still
    /// rests on what it stood on, all of it once the tool has lifted it [`LIFT_OFF_MM`] above
    /// where it closed, in between on the way (the support's share falling as it lifts off).
    pub fn carried_mass_kg(&self) -> f64 {
        self.held.as_ref().map_or(0.0, |h| {
            let lifted = ((self.tool.p.z - h.grasp_z) / LIFT_OFF_MM).clamp(0.0, 1.0);
            self.held_mass_kg() * lifted
        })
    }

    /// Half the opening between the jaws (mm).
    fn half_opening(&self, gripper: GripperState) -> f64 {
        match (&self.held, gripper) {
            (Some(h), _) => self.width_along_jaws(&self.pieces[h.index], 0.0) / 2.0,
            (None, GripperState::Closed) => 1.0,
            _ => self.gripper.map_or(0.0, |g| g.stroke_mm / 2.0),
        }
    }

    /// The piece's width across the jaws when they meet it at `angle` to its x axis (mm).
    fn width_along_jaws(&self, p: &Piece, angle: f64) -> f64 {
        let [hx, hy, _] = p.shape.extents(p.size);
        if p.shape == Shape::Cylinder {
            return 2.0 * hx;
        }
        let (s, c) = angle.sin_cos();
        2.0 * (hx * c.abs() + hy * s.abs())
    }

    /// The gripper's boxes (fingers, palm) in the world, with their names.
    fn gripper_boxes(&self, tool: &Frame, gripper: GripperState) -> Vec<(&'static str, Obb)> {
        let Some(k) = &self.gripper else {
            return Vec::new();
        };
        crate::kin::body::gripper_boxes(k, tool, self.half_opening(gripper))
            .into_iter()
            .filter_map(|(name, s)| match s {
                crate::kin::body::Solid::Box { centre, axes, half } => {
                    Some((name, Obb { centre, axes, half }))
                }
                crate::kin::body::Solid::Capsule { .. } => None,
            })
            .collect()
    }

    /// One step of the arm at commanded joints `q` (rad) with its gripper: where the arm really
    /// is (given way under gravity with what it carries, when `sag` turns the robot's sag model
    /// on), the pieces moved with the jaws, and the arm drawn there for the camera. What
    /// happened to the pieces; an error when the arm cannot be drawn (the pieces moved anyway).
    pub fn follow_arm(
        &mut self,
        model: &crate::kin::RobotModel,
        q: &crate::kin::Joints,
        gripper: GripperState,
        sag: bool,
    ) -> (Vec<WorldEvent>, Result<(), WorldError>) {
        let real = match (sag, model.sag()) {
            (true, Some(s)) => s.real_joints(model, q.as_slice(), self.carried_mass_kg()),
            _ => *q,
        };
        let Ok(tool) = model.fk(
            crate::kin::model::FkMethod::Pox,
            real.as_slice(),
            crate::kin::model::EndPoint::Tool,
        ) else {
            return (Vec::new(), Ok(()));
        };
        let events = self.step(&tool, gripper);
        (events, self.set_arm(model, real.as_slice(), gripper))
    }

    /// Puts the arm's body where the arm really is: links at joints `q` (rad), the gripper as
    /// open as `gripper` and the held piece leave it. What the camera draws.
    pub fn set_arm(
        &mut self,
        model: &crate::kin::RobotModel,
        q: &[f64],
        gripper: GripperState,
    ) -> Result<(), WorldError> {
        let solids = crate::kin::body::arm_solids(model, q, self.half_opening(gripper))?;
        if solids != self.arm {
            self.arm = solids;
            self.version += 1;
        }
        Ok(())
    }

    /// The arm's links and gripper as the camera draws them (empty until [`Self::set_arm`]).
    pub fn arm_solids(&self) -> &[crate::kin::body::PaintedSolid] {
        &self.arm
    }

    fn check_collisions(&mut self, tool: &Frame, gripper: GripperState) -> Vec<WorldEvent> {
        let held = self.held.as_ref().map(|h| h.index);
        let mut movers = self.gripper_boxes(tool, gripper);
        if let Some(i) = held {
            movers.push(("held piece", self.pieces[i].obb()));
        }
        let mut now = std::collections::BTreeSet::new();
        let mut events = Vec::new();
        for (name, b) in &movers {
            // Touching is not a collision: 1 mm of slack on every side.
            let b = b.shrunk(1.0);
            if b.bottom() < 0.0 {
                now.insert((name.to_string(), 0));
            }
            for (j, p) in self.pieces.iter().enumerate() {
                if Some(j) != held && b.overlaps(&p.obb().shrunk(1.0)) {
                    now.insert((name.to_string(), p.id));
                }
            }
        }
        for (name, id) in &now {
            if !self.contacts.contains(&(name.clone(), *id)) {
                self.collisions += 1;
                self.all_collisions += 1;
                let what = if *id == 0 {
                    "the board".to_string()
                } else {
                    self.pieces
                        .iter()
                        .find(|p| p.id == *id)
                        .map(|p| format!("the {}", p.describe(&self.cubes)))
                        .unwrap_or_default()
                };
                events.push(WorldEvent::Collision(format!(
                    "the {name} hit {what} with the tool point at ({:.1}, {:.1}, {:.1}) mm",
                    tool.p.x, tool.p.y, tool.p.z
                )));
            }
        }
        self.contacts = now;
        events
    }

    /// Closes the jaws at `tool`: the piece between them held, or why none is.
    fn grasp(&mut self, tool: &Frame) -> WorldEvent {
        if self.gripper.is_none() {
            return WorldEvent::Missed(
                "this world has no gripper: the robot config gives no [gripper] geometry".into(),
            );
        }
        let Some(i) = self.between_jaws(tool) else {
            return WorldEvent::Missed(format!(
                "nothing between the jaws at ({:.1}, {:.1}, {:.1}) mm",
                tool.p.x, tool.p.y, tool.p.z
            ));
        };
        let p = self.pieces[i].clone();
        if let Some(why) = self.why_not_grasped(&p, tool) {
            return WorldEvent::Missed(why);
        }
        let frame = Frame {
            r: yaw_matrix(p.yaw),
            p: Vector3::from(p.base),
        };
        self.held = Some(Held {
            index: i,
            rel: tool.inverse().mul(&frame),
            grasp_z: tool.p.z,
        });
        // What stood on it loses its support (the jaws hold only this piece).
        self.settle();
        self.version += 1;
        WorldEvent::Grasped(p.describe(&self.cubes))
    }

    /// The nearest piece whose box, grown by the centre tolerance, holds the grasp point.
    fn between_jaws(&self, tool: &Frame) -> Option<usize> {
        self.pieces
            .iter()
            .enumerate()
            .filter(|(_, p)| {
                let b = p.obb();
                let rel = b.axes.transpose() * (tool.p - b.centre);
                rel.x.abs() <= b.half.x + self.rules.centre_mm
                    && rel.y.abs() <= b.half.y + self.rules.centre_mm
                    && rel.z.abs() <= b.half.z + 5.0
            })
            .min_by(|a, b| {
                let da = (a.1.obb().centre - tool.p).norm();
                let db = (b.1.obb().centre - tool.p).norm();
                da.total_cmp(&db)
            })
            .map(|(i, _)| i)
    }

    /// Why jaws at `tool` cannot take piece `p`, in the student's words, or None when they
    /// can: pointing down, over its centre, at a height the pads can hold, square to its faces
    /// and wide enough.
    fn why_not_grasped(&self, p: &Piece, tool: &Frame) -> Option<String> {
        let down = -tool.r.column(2).z;
        let tilt = down.clamp(-1.0, 1.0).acos();
        if tilt > self.rules.tilt_rad {
            return Some(format!(
                "the gripper is tilted {:.0}° from pointing down over the {} (at most {:.0}°)",
                tilt.to_degrees(),
                p.describe(&self.cubes),
                self.rules.tilt_rad.to_degrees()
            ));
        }
        let centre = p.obb().centre;
        let off = ((tool.p.x - centre.x).powi(2) + (tool.p.y - centre.y).powi(2)).sqrt();
        if off > self.rules.centre_mm {
            return Some(format!(
                "the grasp point is {off:.1} mm from the centre of the {} (at most {:.0} mm)",
                p.describe(&self.cubes),
                self.rules.centre_mm
            ));
        }
        let h = p.height();
        let up = tool.p.z - p.base[2];
        if up < 0.2 * h || up > h - 3.0 {
            return Some(format!(
                "the grasp point is {up:.1} mm above the bottom of the {} (pads need {:.0}–{:.0} mm)",
                p.describe(&self.cubes),
                0.2 * h,
                h - 3.0
            ));
        }
        // The jaws' direction in the piece's frame, folded to ±45° (a cube is square).
        let jaw = tool.r.column(1);
        let jaw_yaw = jaw.y.atan2(jaw.x);
        let mut rel = jaw_yaw - p.yaw;
        let quarter = std::f64::consts::FRAC_PI_2;
        let fold = if p.shape == Shape::Cube {
            quarter
        } else {
            std::f64::consts::PI
        };
        rel = rel - fold * (rel / fold).round();
        let misalign = if p.shape == Shape::Cylinder {
            0.0
        } else if p.shape == Shape::Cube {
            rel.abs()
        } else {
            // Other shapes are taken across their width (y) or along their length (x).
            let to_y = (rel.abs() - quarter).abs();
            rel.abs().min(to_y)
        };
        if misalign > self.rules.yaw_rad {
            return Some(format!(
                "the jaws are {:.0}° off the faces of the {} (at most {:.0}°)",
                misalign.to_degrees(),
                p.describe(&self.cubes),
                self.rules.yaw_rad.to_degrees()
            ));
        }
        let width = self.width_along_jaws(p, rel);
        let stroke = self.gripper.map_or(0.0, |g| g.stroke_mm);
        if width > stroke {
            return Some(format!(
                "the {} is {width:.0} mm across the jaws, wider than the {stroke:.0} mm stroke",
                p.describe(&self.cubes),
            ));
        }
        None
    }

    fn release(&mut self) -> WorldEvent {
        let Some(h) = self.held.take() else {
            return WorldEvent::Placed("nothing".into());
        };
        let before = self.pieces[h.index].base;
        self.settle();
        let p = &self.pieces[h.index];
        let on = self
            .pieces
            .iter()
            .filter(|q| {
                q.id != p.id && (q.top() - p.base[2]).abs() < 0.5 && q.covers(p.base[0], p.base[1])
            })
            .map(|q| format!("the {}", q.describe(&self.cubes)))
            .next()
            .unwrap_or_else(|| "the board".into());
        self.version += 1;
        WorldEvent::Placed(format!(
            "the {} onto {on} at ({:.1}, {:.1}, {:.1}) mm after a {:.1} mm drop",
            p.describe(&self.cubes),
            p.base[0],
            p.base[1],
            p.base[2],
            before[2] - p.base[2]
        ))
    }

    /// Lets every piece not held come to rest: lowest first, each on the highest settled
    /// support under its centre of mass that is not above it, or on the board; a piece whose
    /// footprint would cut into a neighbour is moved off it sideways (it fell off).
    fn settle(&mut self) {
        let held = self.held.as_ref().map(|h| h.index);
        let mut order: Vec<usize> = (0..self.pieces.len())
            .filter(|i| Some(*i) != held)
            .collect();
        order.sort_by(|a, b| self.pieces[*a].base[2].total_cmp(&self.pieces[*b].base[2]));
        let mut settled: Vec<usize> = Vec::new();
        for i in order {
            self.rest_on(i, &settled);
            settled.push(i);
        }
    }

    /// Brings piece `i` to rest on the highest of `settled` under its centre of mass that is
    /// not above it (else the board), then moves it off sideways any of them its footprint
    /// would cut into.
    fn rest_on(&mut self, i: usize, settled: &[usize]) {
        let (x, y, z) = (
            self.pieces[i].base[0],
            self.pieces[i].base[1],
            self.pieces[i].base[2],
        );
        let mut rest = 0.0f64;
        for &j in settled {
            let q = &self.pieces[j];
            if q.top() <= z + 1.0 && q.covers(x, y) {
                rest = rest.max(q.top());
            }
        }
        self.pieces[i].base[2] = rest;
        // Off anything it would cut into at that height: in small steps first (it ends just
        // clear), then, crowded, by a jump past the one it cuts into (bounded either way).
        for step in 0..PUSH_STEPS + PUSH_JUMPS {
            let me = self.pieces[i].obb().shrunk(0.5);
            let Some(&j) = settled
                .iter()
                .find(|&&j| me.overlaps(&self.pieces[j].obb().shrunk(0.5)))
            else {
                break;
            };
            let (qx, qy) = (self.pieces[j].base[0], self.pieces[j].base[1]);
            let (mut dx, mut dy) = (self.pieces[i].base[0] - qx, self.pieces[i].base[1] - qy);
            let n = (dx * dx + dy * dy).sqrt();
            if n < 1e-6 {
                (dx, dy) = (1.0, 0.0);
            } else {
                (dx, dy) = (dx / n, dy / n);
            }
            let by = if step < PUSH_STEPS {
                PUSH_STEP_MM
            } else {
                // Past the other's bounding circle, whatever the two yaws.
                let radius = |p: &Piece| {
                    let [hx, hy, _] = p.shape.extents(p.size);
                    hx.hypot(hy)
                };
                let reach = radius(&self.pieces[i]) + radius(&self.pieces[j]);
                (reach - n.min(reach)) + PUSH_STEP_MM
            };
            self.pieces[i].base[0] += dx * by;
            self.pieces[i].base[1] += dy * by;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::pieces::Colour;

    fn cube(colour: &str, size: f64, x: f64, y: f64, z: f64, yaw: f64) -> Piece {
        Piece::cube(Colour::parse(colour).unwrap(), size, [x, y, z], yaw)
    }

    /// An empty world of the stock workcell and the Lite 6's gripper.
    fn empty() -> World {
        let w = crate::config::workcell::load_workcell("workcell").unwrap();
        let m = crate::kin::load::load_robot("lite6").unwrap();
        World::new(w.cubes).with_gripper(*m.gripper().unwrap())
    }

    /// A top-down tool frame at (x, y, z) with the jaws' axis at `yaw` (rad) from world x.
    fn tool(x: f64, y: f64, z: f64, yaw: f64) -> Frame {
        // z down, y along the jaws: columns x, y, z.
        let (s, c) = yaw.sin_cos();
        let jy = Vector3::new(c, s, 0.0);
        let tz = Vector3::new(0.0, 0.0, -1.0);
        let tx = jy.cross(&tz);
        Frame {
            r: Matrix3::from_columns(&[tx, jy, tz]),
            p: Vector3::new(x, y, z),
        }
    }

    fn pick(w: &mut World, t: &Frame) -> Vec<WorldEvent> {
        let mut ev = w.step(t, GripperState::Open);
        ev.extend(w.step(t, GripperState::Moving));
        ev.extend(w.step(t, GripperState::Closed));
        ev
    }

    #[test]
    fn grasp_carry_and_stack() {
        let mut w = empty();
        let a = w.spawn(cube("red", 38.0, 200.0, 0.0, 0.0, 0.3)).unwrap();
        let b = w.spawn(cube("blue", 38.0, 250.0, 100.0, 0.0, 0.0)).unwrap();
        let ev = pick(&mut w, &tool(201.0, 0.5, 19.0, 0.3 + 0.05));
        assert_eq!(w.held(), Some(a), "{ev:?}");
        // Up, over, and down onto the blue block, 1 mm above its top.
        for z in [60.0, 120.0] {
            assert!(
                w.step(&tool(201.0, 0.5, z, 0.35), GripperState::Closed)
                    .is_empty()
            );
        }
        let over = tool(250.0, 100.0, 38.0 + 19.0 + 1.0, 0.35);
        let ev = w.step(&over, GripperState::Closed);
        assert!(ev.is_empty(), "{ev:?}");
        let ev = w.step(&over, GripperState::Open);
        assert!(
            matches!(&ev[0], WorldEvent::Placed(s) if s.contains("blue")),
            "{ev:?}"
        );
        let red = w.pieces().iter().find(|p| p.id == a).unwrap();
        assert!((red.base[2] - 38.0).abs() < 1e-9);
        assert!(
            (red.base[0] - 249.0).abs() < 1e-6,
            "lands where the grasp point put it"
        );
        assert_eq!(w.collisions(), 0);
        let _ = b;
    }

    #[test]
    fn misses_say_why() {
        let mut w = empty();
        w.spawn(cube("red", 38.0, 200.0, 0.0, 0.0, 0.0)).unwrap();
        let cases = [
            (tool(212.0, 0.0, 19.0, 0.0), "from the centre"),
            (tool(200.0, 0.0, 19.0, 0.5), "off the faces"),
            (tool(200.0, 0.0, 36.5, 0.0), "above the bottom"),
            (tool(300.0, 0.0, 19.0, 0.0), "nothing between the jaws"),
        ];
        for (t, why) in cases {
            let ev = pick(&mut w, &t);
            let miss = ev.iter().find_map(|e| match e {
                WorldEvent::Missed(s) => Some(s.clone()),
                _ => None,
            });
            assert!(
                miss.as_deref().is_some_and(|m| m.contains(why)),
                "{why}: {ev:?}"
            );
            assert_eq!(w.held(), None);
            w.step(&t, GripperState::Open);
        }
    }

    #[test]
    fn a_release_off_the_support_falls_beside_it() {
        let mut w = empty();
        w.spawn(cube("blue", 38.0, 250.0, 0.0, 0.0, 0.0)).unwrap();
        let a = w.spawn(cube("red", 25.0, 100.0, 0.0, 0.0, 0.0)).unwrap();
        pick(&mut w, &tool(100.0, 0.0, 12.5, 0.0));
        assert_eq!(w.held(), Some(a));
        // Centre 22 mm beside the blue block's centre: over its edge but not over its top.
        let t = tool(272.0, 0.0, 38.0 + 12.5 + 2.0, 0.0);
        w.step(&tool(272.0, 0.0, 120.0, 0.0), GripperState::Closed);
        w.step(&t, GripperState::Closed);
        w.step(&t, GripperState::Open);
        let red = w.pieces().iter().find(|p| p.id == a).unwrap();
        assert_eq!(red.base[2], 0.0, "fell to the board");
        assert!(
            red.base[0] >= 250.0 + 19.0 + 12.5 - 0.6,
            "beside the blue block: {:?}",
            red.base
        );
    }

    #[test]
    fn taking_the_bottom_block_lets_the_top_one_fall() {
        let mut w = empty();
        let low = w.spawn(cube("green", 38.0, 200.0, 0.0, 0.0, 0.0)).unwrap();
        let top = w.spawn(cube("red", 25.0, 200.0, 0.0, 38.0, 0.0)).unwrap();
        assert_eq!(w.pieces()[1].base[2], 38.0, "spawned on the green block");
        // Grasp the lower block (the fingers go through the top one: reported).
        let ev = pick(&mut w, &tool(200.0, 0.0, 19.0, 0.0));
        assert_eq!(w.held(), Some(low));
        assert!(w.collisions() > 0, "{ev:?}");
        w.step(&tool(100.0, 200.0, 100.0, 0.0), GripperState::Closed);
        w.step(&tool(100.0, 200.0, 20.0, 0.0), GripperState::Open);
        let red = w.pieces().iter().find(|p| p.id == top).unwrap();
        assert_eq!(
            red.base[2], 0.0,
            "fell to the board once its support was gone"
        );
    }

    #[test]
    fn passing_through_a_block_is_a_collision() {
        let mut w = empty();
        w.spawn(cube("red", 38.0, 200.0, 0.0, 0.0, 0.0)).unwrap();
        let mut hits = 0;
        for i in 0..20 {
            let x = 120.0 + 8.0 * i as f64;
            hits += w
                .step(&tool(x, 0.0, 30.0, 0.0), GripperState::Closed)
                .iter()
                .filter(|e| matches!(e, WorldEvent::Collision(_)))
                .count();
        }
        assert!(hits >= 1 && w.collisions() >= 1);
        // Once per contact, not once per step.
        assert!(w.collisions() <= 3, "{}", w.collisions());
    }

    #[test]
    fn the_held_piece_weighs_its_volume_at_the_density() {
        let mut w = empty();
        w.spawn(cube("red", 38.0, 200.0, 0.0, 0.0, 0.0)).unwrap();
        assert_eq!(w.held_mass_kg(), 0.0);
        pick(&mut w, &tool(200.0, 0.0, 19.0, 0.0));
        assert!(w.held().is_some());
        // 38³ mm³ of wood at 600 kg/m³: 33 g.
        assert!(
            (w.held_mass_kg() - 0.0329).abs() < 1e-3,
            "{}",
            w.held_mass_kg()
        );
    }

    #[test]
    fn pieces_spawned_at_one_spot_land_apart_and_the_world_has_a_ceiling() {
        let mut w = empty();
        for _ in 0..MAX_PIECES {
            w.spawn(cube("red", 25.0, 300.0, 0.0, 0.0, 0.0)).unwrap();
        }
        let err = w
            .spawn(cube("red", 25.0, 300.0, 0.0, 0.0, 0.0))
            .unwrap_err();
        assert!(
            err.to_string().contains("600 pieces already") && err.to_string().contains("clear it"),
            "{err}"
        );
        // The first few are pushed off each other: none cuts into another.
        for (i, a) in w.pieces().iter().enumerate().take(12) {
            for b in &w.pieces()[..i] {
                assert!(
                    !a.obb().shrunk(0.5).overlaps(&b.obb().shrunk(0.5)),
                    "{:?} cuts into {:?}",
                    a.base,
                    b.base
                );
            }
        }
        w.clear();
        assert!(w.spawn(cube("red", 25.0, 300.0, 0.0, 0.0, 0.0)).is_ok());
    }

    #[test]
    fn a_piece_spawned_above_a_stack_lands_on_top() {
        let mut w = empty();
        w.spawn(cube("red", 38.0, 300.0, 0.0, 0.0, 0.0)).unwrap();
        w.spawn(cube("blue", 25.0, 300.0, 0.0, 100.0, 0.0)).unwrap();
        w.spawn(cube("green", 25.0, 301.0, 1.0, 200.0, 0.0))
            .unwrap();
        let z: Vec<f64> = w.pieces().iter().map(|p| p.base[2]).collect();
        assert_eq!(z, vec![0.0, 38.0, 63.0]);
    }
}

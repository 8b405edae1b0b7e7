//! What a person asks of the station from the dashboard or an attached client: e-stop,
//! restart, pause, the gripper, teach, jogs, block detection, pick-and-place.

use super::*;
use crate::arm::Needs;

impl Runtime {
    /// Starts the dashboard's pick-and-place as a task of its own (the script's task can be
    /// started again with `r` afterwards). Unreachable targets are refused by motion.lua before
    /// anything moves.
    pub(super) fn start_pick_place(&mut self, b: &snapshot::BlockView, to: [f64; 3]) {
        let cubes = lock(&self.station).workcell().cubes;
        let side = if b.side > 0.0 {
            b.side
        } else {
            match crate::config::pieces::CubeSize::parse(&b.size) {
                Ok(c) => cubes.side(c),
                Err(_) => cubes.large_mm,
            }
        };
        // Data, never code: the block and the target reach the fixed source as ctx.args (an
        // attached client chooses them).
        let numbers = [
            ("x", b.xyz[0]),
            ("y", b.xyz[1]),
            ("z", b.xyz[2]),
            ("yaw", b.yaw),
            ("side", side),
            ("to_x", to[0]),
            ("to_y", to[1]),
            ("to_z", to[2]),
        ];
        if let Some((k, v)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
            lock(&self.station).log(
                Level::Warn,
                "dashboard",
                format!("pick-and-place refused: {k} = {v} is not a position"),
            );
            return;
        }
        let mut args: BTreeMap<String, String> = numbers
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        args.insert("colour".into(), b.colour.clone());
        if self.task_running {
            self.end_task(TaskStatus::Stopped("pick-and-place".into()));
        }
        let robot = lock(&self.station).model().name().to_string();
        match self.start_on_thread(|t, generation| {
            t.start_source(
                "dashboard pick-and-place",
                PICK_PLACE_SOURCE,
                args,
                generation,
                &robot,
            )
        }) {
            Ok(()) => {
                self.task_running = true;
                self.status = TaskStatus::Running;
                let mut s = lock(&self.station);
                let now = s.now();
                s.set_wait(Some(Wait::Until(now)));
                s.log(
                    Level::Info,
                    "dashboard",
                    format!(
                        "pick the {} {} block at ({:.0}, {:.0}) and put it at ({:.0}, {:.0}, {:.0})",
                        b.colour, b.size, b.xyz[0], b.xyz[1], to[0], to[1], to[2]
                    ),
                );
            }
            Err(e) => self.fail(e),
        }
    }

    /// Carries out a person's action; refusals are logged (the dashboard shows the log).
    pub fn apply(&mut self, action: Action) {
        let idle = !matches!(self.status, TaskStatus::Running | TaskStatus::Paused);
        let refuse = |rt: &Runtime, what: &str| {
            lock(&rt.station).log(
                Level::Warn,
                "dashboard",
                format!("{what} works when no task runs (stop it with space first)"),
            );
        };
        match action {
            Action::Estop => self.estop("e-stop key"),
            Action::Restart => self.restart(),
            Action::PauseResume => match self.status {
                TaskStatus::Running => {
                    self.status = TaskStatus::Paused;
                    lock(&self.station).log(Level::Info, "dashboard", "task paused");
                }
                TaskStatus::Paused => {
                    self.status = TaskStatus::Running;
                    lock(&self.station).log(Level::Info, "dashboard", "task resumed");
                }
                _ => {}
            },
            // In teach mode (the arm limp, a person at it) the gripper keys work while a task
            // records: teach and repeat's g only notes the state to record.
            Action::OpenGripper | Action::CloseGripper
                if !idle && lock(&self.station).arm().state().mode != ArmMode::Teach =>
            {
                refuse(self, "the gripper key")
            }
            Action::OpenGripper | Action::CloseGripper => {
                let cmd = if action == Action::OpenGripper {
                    crate::arm::GripperCommand::Open
                } else {
                    crate::arm::GripperCommand::Close
                };
                let mut s = lock(&self.station);
                if let Err(e) = s.arm_mut().need_gripper().and_then(|g| g.grip(cmd)) {
                    s.log(Level::Warn, "dashboard", e.to_string());
                }
            }
            Action::DetectBlocks if !idle => refuse(self, "looking for blocks"),
            Action::DetectBlocks => self.detect_blocks_now(),
            Action::PickPlace { .. } if !idle => refuse(self, "pick-and-place"),
            Action::PickPlace { block, to } => self.start_pick_place(&block, to),
            Action::TeachToggle if !idle => refuse(self, "teach mode"),
            Action::TeachToggle => self.toggle_teach(),
            Action::Jog { joint, step } => {
                let mut s = lock(&self.station);
                let state = s.arm().state();
                if joint >= state.joints.len() {
                    return;
                }
                let mut q = state.joints.to_vec();
                q[joint] += step;
                let result = if state.mode == ArmMode::Teach {
                    s.arm_mut()
                        .need_hand_guide()
                        .and_then(|h| h.set_joints_free(&q))
                } else if idle {
                    let (speed, accel) = (s.motion().speed, s.motion().accel);
                    s.arm_mut().move_joints(&q, speed, accel)
                } else {
                    drop(s);
                    refuse(self, "jogging");
                    return;
                };
                if let Err(e) = result {
                    s.log(Level::Warn, "dashboard", e.to_string());
                }
            }
            Action::ScriptKey { key } => {
                // Keys run on the Lua thread between resumes, in order.
                if self.keys.len() < 64 {
                    self.keys.push_back(key);
                }
                self.run_queued_key();
            }
        }
    }

    /// The `b` key: looks for blocks in a fresh frame and says how many it sees.
    fn detect_blocks_now(&mut self) {
        let mut s = lock(&self.station);
        let now = s.now();
        let found = match s.vision_mut() {
            None => Err("this station has no camera".to_string()),
            Some(v) => v
                .detect_blocks(now)
                .map(|()| {
                    v.blocks()
                        .iter()
                        .filter(|b| b.distractor.is_none() && !b.covered)
                        .count()
                })
                .map_err(|e| e.to_string()),
        };
        match found {
            Ok(n) => s.log(Level::Info, "dashboard", format!("{n} blocks seen")),
            Err(e) => s.log(Level::Warn, "dashboard", format!("no blocks: {e}")),
        }
    }

    /// The `t` key: free-drive (teach) on or off.
    fn toggle_teach(&mut self) {
        let mut s = lock(&self.station);
        let on = s.arm().state().mode != ArmMode::Teach;
        match s.arm_mut().need_free_drive().and_then(|f| f.set_teach(on)) {
            Ok(()) => s.log(
                Level::Info,
                "dashboard",
                if on {
                    "teach mode on: move the arm by hand"
                } else {
                    "teach mode off"
                },
            ),
            Err(e) => s.log(Level::Warn, "dashboard", e.to_string()),
        }
    }
}

/// A second `r` within this long restarts a task although the gripper holds a piece.
const RESTART_CONFIRM: Duration = Duration::from_secs(5);

impl Runtime {
    /// `r`: starts the task again, unless the gripper holds a piece (a restarted task may open
    /// it first thing and drop the piece): then it asks, and a second `r` within
    /// [`RESTART_CONFIRM`] restarts anyway.
    fn restart(&mut self) {
        let asked = self
            .restart_asked
            .take()
            .is_some_and(|t| t.elapsed() < RESTART_CONFIRM);
        match self.holding() {
            Some(what) if !asked => {
                self.restart_asked = Some(Instant::now());
                lock(&self.station).log(
                    Level::Warn,
                    "dashboard",
                    format!(
                        "{what}: a restarted task may open the gripper and drop it. Put it down first (space stops the task; lower it with the arrow keys or in teach mode, t; o opens the gripper), or press r again within {} s to restart anyway",
                        RESTART_CONFIRM.as_secs()
                    ),
                );
            }
            _ => self.start(),
        }
    }

    /// What the gripper may be holding: the simulator's piece in it, or, on an arm whose pieces
    /// the station cannot see, a closed gripper.
    fn holding(&self) -> Option<String> {
        let s = lock(&self.station);
        if let Some(world) = s.world() {
            let w = world.lock().ok()?;
            let id = w.held()?;
            let p = w.pieces().iter().find(|p| p.id == id)?;
            return Some(format!(
                "the gripper holds {} at z = {:.0} mm",
                p.describe(w.cubes()),
                p.base[2]
            ));
        }
        (s.arm().state().gripper == GripperState::Closed)
            .then(|| "the gripper is closed and may hold a piece".to_string())
    }
}

//! The session journal: every command the station gives the arm and what became of it — let
//! through, refused by the safety layer (and why), or failed in the driver — kept while a
//! session records (its `commands.jsonl`). A wrapper of its own, outside the safety layer, so
//! that it sees the refusals too.

use super::{
    Arm, ArmError, ArmState, FreeDrive, GripperCommand, GripperDrive, HandGuide, Needs, StopHandle,
    StopOutcome, VendorInfo,
};

/// One command the station gave, and what became of it (a session's `commands.jsonl`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CommandRecord {
    /// `move_joints`, `stop`, `gripper`, `teach`, `jog`, `free_drive`.
    pub command: String,
    /// Its arguments: joints (rad), speed (rad/s), accel (rad/s²), the gripper command, …
    pub args: serde_json::Value,
    /// The safety layer let it through to the driver.
    pub passed: bool,
    /// Why the layer refused it, or the driver's error after it passed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// An arm whose commands are journaled while a session records.
pub struct Journaled<A> {
    inner: A,
    /// Every command since the last [`Journaled::take_commands`], while a session records.
    records: Option<Vec<CommandRecord>>,
}

impl<A: Arm> Journaled<A> {
    /// `inner`, journaling nothing until [`Journaled::keep_commands`].
    pub fn new(inner: A) -> Journaled<A> {
        Journaled {
            inner,
            records: None,
        }
    }

    /// The arm inside (for what only it has: the safety layer's checks and notes).
    pub fn inner(&self) -> &A {
        &self.inner
    }

    /// The arm inside, to change; what is commanded through it is not journaled.
    pub fn inner_mut(&mut self) -> &mut A {
        &mut self.inner
    }

    /// Starts (or ends) keeping every command for [`Self::take_commands`].
    pub fn keep_commands(&mut self, on: bool) {
        self.records = on.then(Vec::new);
    }

    /// The commands since the last call (none unless [`Self::keep_commands`] is on).
    pub fn take_commands(&mut self) -> Vec<CommandRecord> {
        self.records
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Notes `result` of `command` in the journal, if one is kept, and passes it on.
    fn note(
        &mut self,
        command: &str,
        args: impl FnOnce() -> serde_json::Value,
        result: Result<(), ArmError>,
    ) -> Result<(), ArmError> {
        if let Some(j) = self.records.as_mut() {
            let (passed, error) = match &result {
                Ok(()) => (true, None),
                Err(ArmError::Safety(why)) => (false, Some(why.clone())),
                Err(e) => (true, Some(e.to_string())),
            };
            j.push(CommandRecord {
                command: command.to_string(),
                args: args(),
                passed,
                error,
            });
        }
        result
    }
}

impl<A: Arm> Arm for Journaled<A> {
    fn describe(&self) -> String {
        self.inner.describe()
    }

    fn state(&self) -> ArmState {
        self.inner.state()
    }

    fn move_joints(&mut self, target: &[f64], speed: f64, accel: f64) -> Result<(), ArmError> {
        let r = self.inner.move_joints(target, speed, accel);
        self.note(
            "move_joints",
            || serde_json::json!({"joints": target, "speed": speed, "accel": accel}),
            r,
        )
    }

    fn stop(&mut self) {
        self.inner.stop();
        let _ = self.note("stop", || serde_json::Value::Null, Ok(()));
    }

    fn jog(&mut self, velocities: &[f64]) -> Result<(), ArmError> {
        let r = self.inner.jog(velocities);
        self.note("jog", || serde_json::json!(velocities), r)
    }

    fn acknowledge(&mut self) {
        self.inner.acknowledge();
    }

    fn stop_handle(&self) -> Option<StopHandle> {
        self.inner.stop_handle()
    }

    fn stop_outcome(&self) -> StopOutcome {
        self.inner.stop_outcome()
    }

    fn tick(&mut self, now: f64) {
        self.inner.tick(now);
    }

    fn gripper(&mut self) -> Option<&mut dyn GripperDrive> {
        self.inner.gripper()?;
        Some(self)
    }

    fn free_drive(&mut self) -> Option<&mut dyn FreeDrive> {
        self.inner.free_drive()?;
        Some(self)
    }

    fn hand_guide(&mut self) -> Option<&mut dyn HandGuide> {
        self.inner.hand_guide()?;
        Some(self)
    }

    fn vendor(&mut self) -> Option<&mut dyn VendorInfo> {
        self.inner.vendor()
    }
}

impl<A: Arm> GripperDrive for Journaled<A> {
    fn grip(&mut self, cmd: GripperCommand) -> Result<(), ArmError> {
        let r = self.inner.need_gripper().and_then(|g| g.grip(cmd));
        self.note(
            "gripper",
            || serde_json::json!(format!("{cmd:?}").to_lowercase()),
            r,
        )
    }
}

impl<A: Arm> FreeDrive for Journaled<A> {
    fn set_teach(&mut self, on: bool) -> Result<(), ArmError> {
        let r = self.inner.need_free_drive().and_then(|f| f.set_teach(on));
        self.note("teach", || serde_json::json!(on), r)
    }
}

impl<A: Arm> HandGuide for Journaled<A> {
    fn set_joints_free(&mut self, q: &[f64]) -> Result<(), ArmError> {
        let r = self
            .inner
            .need_hand_guide()
            .and_then(|h| h.set_joints_free(q));
        self.note("free_drive", || serde_json::json!(q), r)
    }
}

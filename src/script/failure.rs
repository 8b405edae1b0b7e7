//! Expected failures as a script sees them: a function that can fail for reasons of the world
//! (no camera, not calibrated, out of reach, a full disk) returns `nil, err`, where `err` is a
//! table `{kind = "...", message = "..."}`. Its metatable makes it read as its message where a
//! string was read before — `print(err)`, `log.warn(err)`, `"why: " .. err`, `#err`,
//! `err:find("tags")`, `string.format("%s", err)` — so only a script that compared it with a
//! string sees the change. Misuse (a wrong argument, a call outside the task) is not a failure
//! of this kind: it raises an error at the script's line.

use mlua::{Lua, Table, Value};

/// Why an expected failure happened, as `err.kind` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The station has no camera.
    NoCamera,
    /// The camera gave no usable frame (it failed, ended, or was too slow).
    Camera,
    /// A camera calibration is needed first.
    NotCalibrated,
    /// A calibration could not be made from what was seen (too few tags, no checkerboard, a
    /// fit that did not converge).
    Calibration,
    /// No joint solution reaches the pose, or the path leaves the arm's reach.
    Unreachable,
    /// The point or pixel is outside what the camera sees or has depth for.
    OutOfView,
    /// A file could not be read or written (missing, damaged, a full disk).
    File,
    /// The arm or its controller did not do it: stopped before the move ended, refused a
    /// segment, lacks the query, or did not answer.
    Controller,
    /// Vision could not look (the detection failed).
    Vision,
    /// The simulated world refused it (not a simulated station, no room on the board).
    World,
}

impl Kind {
    /// Every kind, in the order the stubs list them.
    pub const ALL: [Kind; 10] = [
        Kind::NoCamera,
        Kind::Camera,
        Kind::NotCalibrated,
        Kind::Calibration,
        Kind::Unreachable,
        Kind::OutOfView,
        Kind::File,
        Kind::Controller,
        Kind::Vision,
        Kind::World,
    ];

    /// The name a script compares `err.kind` with.
    pub fn name(self) -> &'static str {
        match self {
            Kind::NoCamera => "no_camera",
            Kind::Camera => "camera",
            Kind::NotCalibrated => "not_calibrated",
            Kind::Calibration => "calibration",
            Kind::Unreachable => "unreachable",
            Kind::OutOfView => "out_of_view",
            Kind::File => "file",
            Kind::Controller => "controller",
            Kind::Vision => "vision",
            Kind::World => "world",
        }
    }
}

/// An expected failure: its kind and the message a person reads.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct Failure {
    kind: Kind,
    message: String,
}

impl Failure {
    /// A failure of `kind` saying `message`.
    pub fn new(kind: Kind, message: impl std::fmt::Display) -> Failure {
        Failure {
            kind,
            message: message.to_string(),
        }
    }

    /// The station has no camera.
    pub fn no_camera() -> Failure {
        Failure::new(Kind::NoCamera, "this station has no camera")
    }

    /// The camera has no calibration yet.
    pub fn not_calibrated() -> Failure {
        Failure::new(
            Kind::NotCalibrated,
            "the camera is not calibrated: run calib.from_tags() first",
        )
    }

    /// A vision failure as a script sees it: out of view, file and not-calibrated keep their
    /// own kinds; the rest take `kind`, the call's (calibration for a fit, vision for a
    /// detection).
    pub fn of_vision(kind: Kind, e: crate::vision::error::VisionError) -> Failure {
        use crate::vision::error::VisionError as V;
        let kind = match &e {
            V::OutOfView(_) => Kind::OutOfView,
            V::File(_) => Kind::File,
            V::NotCalibrated => Kind::NotCalibrated,
            V::Camera(crate::camera::CameraError::NoDevice(_)) => Kind::NoCamera,
            V::Camera(_) => Kind::Camera,
            V::OpenCv(_) | V::AprilTag(_) | V::Input(_) | V::Unseen(_) | V::Fit(_) => kind,
        };
        Failure::new(kind, e.to_string())
    }

    /// Its kind.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// Its message.
    pub fn message(&self) -> &str {
        &self.message
    }

    /// The `err` table a script receives.
    pub fn to_lua(&self, lua: &Lua) -> mlua::Result<Table> {
        let t = lua.create_table_with_capacity(0, 2)?;
        t.raw_set("kind", self.kind.name())?;
        t.raw_set("message", self.message.as_str())?;
        t.set_metatable(Some(metatable(lua)?))?;
        Ok(t)
    }

    /// `nil, err`: what a failing API function returns.
    pub fn nil_err(&self, lua: &Lua) -> mlua::Result<(Value, Value)> {
        Ok((Value::Nil, Value::Table(self.to_lua(lua)?)))
    }
}

/// The message of `t` if it is an `err` a failing call returned.
pub fn message_of(lua: &Lua, t: &Table) -> Option<String> {
    let mt = t.metatable()?;
    let ours = lua
        .named_registry_value::<Option<Table>>(REGISTRY_KEY)
        .ok()??;
    if mt != ours {
        return None;
    }
    t.raw_get::<String>("message").ok()
}

/// Where a Lua state keeps the errors' shared metatable.
const REGISTRY_KEY: &str = "armlab.Error";

/// The metatable of every `err`: made once per Lua state (from the standard functions as they
/// are before any script runs), then shared.
fn metatable(lua: &Lua) -> mlua::Result<Table> {
    if let Some(mt) = lua.named_registry_value::<Option<Table>>(REGISTRY_KEY)? {
        return Ok(mt);
    }
    let mt: Table = lua
        .load(
            r#"
local rawget, tostring, string = rawget, tostring, string
local methods = {}
for name, f in pairs(string) do
  methods[name] = function(self, ...) return f(rawget(self, "message"), ...) end
end
return {
  __name = "armlab.Error",
  __metatable = "armlab.Error",
  __tostring = function(e) return rawget(e, "message") end,
  __concat = function(a, b) return tostring(a) .. tostring(b) end,
  __len = function(e) return #rawget(e, "message") end,
  __index = methods,
}
"#,
        )
        .set_name("=armlab error")
        .eval()?;
    lua.set_named_registry_value(REGISTRY_KEY, &mt)?;
    Ok(mt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_reads_as_its_message_and_names_its_kind() {
        let lua = Lua::new();
        let e = Failure::no_camera().to_lua(&lua).expect("err");
        lua.globals().set("err", e).expect("set");
        let got: (String, String, String, usize, bool, String, String) = lua
            .load(
                r#"return err.kind, tostring(err), "why: " .. err, #err, err:find("camera") ~= nil,
                   string.format("%s!", err), getmetatable(err)"#,
            )
            .eval()
            .expect("eval");
        assert_eq!(got.0, "no_camera");
        assert_eq!(got.1, "this station has no camera");
        assert_eq!(got.2, "why: this station has no camera");
        assert_eq!(got.3, "this station has no camera".len());
        assert!(got.4);
        assert_eq!(got.5, "this station has no camera!");
        assert_eq!(got.6, "armlab.Error");
        // One metatable for all, and a script cannot change it.
        let same: bool = lua
            .load("return getmetatable(err) == 'armlab.Error' and not pcall(setmetatable, err, {})")
            .eval()
            .expect("eval");
        assert!(same);
        assert!(Kind::ALL.iter().all(|k| !k.name().is_empty()));
    }
}

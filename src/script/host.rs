//! The Lua host: a sandboxed Lua 5.4 state per script version, `require` limited to the
//! script's folder and `scripts/lib`, a memory limit, and a watchdog that ends a script that
//! runs too long in the VM without yielding (its CPU time outside API calls). An aborted task
//! cannot catch its end: the hook raises again every few thousand instructions and the
//! sandbox's `pcall`, `xpcall` and `coroutine.resume` pass the abort on.

use super::api;
use super::control::{self, Link, TaskControl};
use crate::runtime::station::Station;
use crate::script::failure::Failure;
use mlua::thread::ThreadStatus;
use mlua::{Function, HookTriggers, Lua, LuaOptions, StdLib, Thread, Value, VmState};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Chunk name of the prelude, so that error locations can skip it.
pub const PRELUDE_NAME: &str = "=[armlab prelude]";

/// A script failure with its location.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ScriptError {
    /// The message, starting with `file:line:` where Lua knows it.
    pub message: String,
    /// The Lua traceback, when there is one.
    pub traceback: Option<String>,
}

impl ScriptError {
    /// An error with a message only.
    pub fn new(message: impl Into<String>) -> ScriptError {
        ScriptError {
            message: message.into(),
            traceback: None,
        }
    }

    /// From an mlua error: the innermost message, with the traceback kept apart.
    pub fn from_lua(e: &mlua::Error) -> ScriptError {
        match e {
            mlua::Error::CallbackError { traceback, cause } => {
                let mut inner = ScriptError::from_lua(cause);
                inner.traceback.get_or_insert_with(|| traceback.clone());
                inner
            }
            mlua::Error::SyntaxError { message, .. } => ScriptError::new(message.clone()),
            mlua::Error::RuntimeError(m) => {
                // Lua appends "stack traceback:" to runtime errors raised through resume.
                let (msg, tb) = match m.split_once("\nstack traceback:") {
                    Some((msg, tb)) => (msg, Some(format!("stack traceback:{tb}"))),
                    None => (m.as_str(), None),
                };
                ScriptError {
                    message: not_a_message(msg, tb.as_deref()).unwrap_or_else(|| msg.to_string()),
                    traceback: tb,
                }
            }
            mlua::Error::MemoryError(m) => {
                ScriptError::new(format!("out of memory: {m} (the script's memory limit)"))
            }
            mlua::Error::WithContext { context, cause } => {
                let inner = ScriptError::from_lua(cause);
                ScriptError::new(format!("{context}: {}", inner.message))
            }
            other => ScriptError::new(other.to_string()),
        }
    }
}

/// What to say when a script raised an error whose value is not a message — `error({...})`,
/// `error(nil)`, `error(true)` — which Lua renders as `table: 0x5581…` or `nil`: what it was, where
/// (the first script line of the traceback), and what to do instead.
fn not_a_message(msg: &str, traceback: Option<&str>) -> Option<String> {
    let kind = match msg {
        "nil" => "nil",
        "true" | "false" => "a boolean",
        _ => {
            let (kind, addr) = msg.split_once(": 0x")?;
            if !addr.chars().all(|c| c.is_ascii_hexdigit()) {
                return None;
            }
            match kind {
                "table" => "a table",
                "userdata" => "a userdata",
                "function" => "a function",
                "thread" => "a coroutine",
                _ => return None,
            }
        }
    };
    let place = traceback
        .into_iter()
        .flat_map(|t| t.lines())
        .map(str::trim)
        .find(|l| {
            !l.starts_with("[C]")
                && !l.contains("armlab prelude")
                && l.contains(':')
                && !l.starts_with("stack traceback")
        })
        .and_then(|l| l.split(": in ").next())
        .map(|l| format!("{l}: "))
        .unwrap_or_default();
    Some(format!(
        "{place}the script raised an error whose value is {kind} ({msg}), not a message: give error() a string that says what went wrong"
    ))
}

/// How to build a host.
#[derive(Clone, Debug)]
pub struct HostOptions {
    /// The task script.
    pub script: PathBuf,
    /// Shared Lua modules (`scripts/lib`).
    pub lib_dir: PathBuf,
    /// Longest a script may run without yielding.
    pub watchdog: Duration,
    /// Lua memory limit (bytes).
    pub memory_limit: usize,
}

impl HostOptions {
    /// Options for `script` with the defaults: the station's `scripts/lib`, a 100 ms watchdog
    /// and 64 MiB of memory.
    pub fn new(script: impl Into<PathBuf>) -> HostOptions {
        let script = script.into();
        HostOptions {
            lib_dir: default_lib_dir(),
            script,
            watchdog: Duration::from_millis(100),
            memory_limit: 64 << 20,
        }
    }
}

/// `scripts/lib` of the station folder (`require` looks in the script's own folder first).
pub fn default_lib_dir() -> PathBuf {
    crate::config::root::root().lib()
}

/// Instructions between two looks of the watchdog at the clock (a CPU-time read costs about
/// as much as a few hundred VM instructions).
const HOOK_EVERY: u32 = 4096;

/// One loaded (compiled, not yet run) version of a script.
pub struct ScriptHost {
    lua: Lua,
    main: Function,
    files: Vec<PathBuf>,
    control: Arc<TaskControl>,
}

/// A running task: a coroutine in a host.
pub struct Task {
    thread: Thread,
    started: bool,
    chunk: Option<(Function, mlua::Table)>,
}

/// What a resume ended with.
#[derive(Debug, PartialEq)]
pub enum Step {
    /// The script yielded to wait (see [`Station::wait`]).
    Yielded,
    /// The task finished.
    Finished,
}

impl ScriptHost {
    /// Creates a fresh sandboxed state, installs the API and compiles the script and the
    /// modules it visibly `require`s. Nothing of the script runs yet: saving a file never
    /// starts anything.
    pub fn load(
        opts: &HostOptions,
        station: Arc<Mutex<Station>>,
    ) -> Result<ScriptHost, ScriptError> {
        let lua = Lua::new_with(script_libs(), LuaOptions::default())
            .map_err(|e| ScriptError::from_lua(&e))?;
        lua.set_memory_limit(opts.memory_limit)
            .map_err(|e| ScriptError::from_lua(&e))?;
        // The script's own folder, absolute ("task.lua" has the empty folder "": the current one).
        let script_dir = match opts.script.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let script_dir = std::fs::canonicalize(&script_dir).unwrap_or(script_dir);
        let control = TaskControl::new();
        let link = Link::new(station, control.clone());
        let watchdog = control::Watchdog::new(control.clone(), opts.watchdog);
        sandbox(&lua, link.clone(), &watchdog, opts.memory_limit)
            .map_err(|e| ScriptError::from_lua(&e))?;
        api::install(&lua, link, &script_dir, &opts.lib_dir)
            .map_err(|e| ScriptError::from_lua(&e))?;
        lua.load(PRELUDE)
            .set_name(PRELUDE_NAME)
            .exec()
            .map_err(|e| ScriptError::from_lua(&e))?;

        let source = std::fs::read_to_string(&opts.script).map_err(|e| {
            ScriptError::new(format!("{}: cannot read: {e}", opts.script.display()))
        })?;
        // An empty file is a save still being written (or a mistake), never a new version.
        if source.trim().is_empty() {
            return Err(ScriptError::new(format!(
                "{} is empty: nothing to run (a save still being written?)",
                opts.script.display()
            )));
        }
        let main = compile(&lua, &opts.script, &source)?;
        let mut files = vec![opts.script.clone()];
        // Compile the modules it requires too, so a broken library is caught on save.
        for name in required_names(&source) {
            if let Some(path) = api::resolve_module(&name, &script_dir, &opts.lib_dir) {
                let text = std::fs::read_to_string(&path).map_err(|e| {
                    ScriptError::new(format!("{}: cannot read: {e}", path.display()))
                })?;
                compile(&lua, &path, &text)?;
                files.push(path);
            }
        }

        lua.set_global_hook(
            HookTriggers::new().every_nth_instruction(HOOK_EVERY),
            move |_lua, debug| {
                let at = || {
                    let src = debug.source();
                    let file = src.short_src.as_deref().unwrap_or("?");
                    format!("{file}:{}", debug.current_line().unwrap_or(0))
                };
                watchdog
                    .check(at)
                    .map(|()| VmState::Continue)
                    .map_err(mlua::Error::from)
            },
        )
        .map_err(|e| ScriptError::from_lua(&e))?;

        Ok(ScriptHost {
            lua,
            main,
            files,
            control,
        })
    }

    /// The control that ends this host's tasks from outside (the e-stop line holds it).
    pub fn control(&self) -> &Arc<TaskControl> {
        &self.control
    }

    /// The script and the modules found at load time (to watch).
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Starts a task: a coroutine that will run the chunk with `ctx`.
    pub fn start(
        &self,
        args: &BTreeMap<String, String>,
        generation: u64,
        robot: &str,
    ) -> Result<Task, ScriptError> {
        self.start_chunk(self.main.clone(), args, generation, robot)
    }

    /// Starts a task from fixed Lua source of the runtime's own (the dashboard's pick-and-place),
    /// in this script's state, with its API and `require`; what it acts on comes as `args`
    /// (data, never pasted into the source).
    pub fn start_source(
        &self,
        name: &str,
        source: &str,
        args: &BTreeMap<String, String>,
        generation: u64,
        robot: &str,
    ) -> Result<Task, ScriptError> {
        let chunk = self
            .lua
            .load(source)
            .set_name(format!("={name}"))
            .into_function()
            .map_err(|e| ScriptError::from_lua(&e))?;
        self.start_chunk(chunk, args, generation, robot)
    }

    fn start_chunk(
        &self,
        chunk: Function,
        args: &BTreeMap<String, String>,
        generation: u64,
        robot: &str,
    ) -> Result<Task, ScriptError> {
        let e = |e: mlua::Error| ScriptError::from_lua(&e);
        let driver: Function = self.lua.globals().get("__armlab_task").map_err(e)?;
        let thread = self.lua.create_thread(driver).map_err(e)?;
        let ctx = self.lua.create_table().map_err(e)?;
        let a = self.lua.create_table().map_err(e)?;
        for (k, v) in args {
            a.set(k.as_str(), v.as_str()).map_err(e)?;
        }
        ctx.set("args", a).map_err(e)?;
        ctx.set("generation", generation).map_err(e)?;
        ctx.set("robot", robot).map_err(e)?;
        Ok(Task {
            thread,
            started: false,
            chunk: Some((chunk, ctx)),
        })
    }

    /// Resumes `task` until it yields or ends. `result` is what the awaited call returns:
    /// `Ok(())` gives `true`, `Err(failure)` gives `nil, err`.
    pub fn resume(
        &self,
        task: &mut Task,
        result: Result<(), Failure>,
    ) -> Result<Step, ScriptError> {
        if let Some(why) = self.control.abort_reason() {
            return Err(ScriptError::new(why));
        }
        control::begin_resume();
        self.control.enter_task(task.thread.to_pointer());
        let out = if !task.started {
            task.started = true;
            match task.chunk.take() {
                Some((chunk, ctx)) => task.thread.resume::<mlua::MultiValue>((chunk, ctx)),
                None => Ok(mlua::MultiValue::new()),
            }
        } else {
            match result {
                Ok(()) => task.thread.resume::<mlua::MultiValue>(true),
                Err(f) => f
                    .to_lua(&self.lua)
                    .and_then(|err| task.thread.resume::<mlua::MultiValue>((Value::Nil, err))),
            }
        };
        self.control.leave_task();
        control::end_resume();
        // Aborted meanwhile: whatever the script did with the error (or if it reached a yield
        // first), the task is over.
        if let Some(why) = self.control.abort_reason() {
            return Err(ScriptError::new(why));
        }
        match out {
            Err(e) => Err(ScriptError::from_lua(&e)),
            Ok(_) => Ok(match task.thread.status() {
                ThreadStatus::Resumable => Step::Yielded,
                _ => Step::Finished,
            }),
        }
    }
}

impl ScriptHost {
    /// Calls the handler the script registered for dashboard key `key` (outside the task's
    /// coroutine, so it must not wait; the watchdog applies). `Ok(false)` if none is registered.
    pub fn call_key(&self, key: &str) -> Result<bool, ScriptError> {
        let e = |e: mlua::Error| ScriptError::from_lua(&e);
        let handlers: mlua::Table = self.lua.globals().get(api::dash::HANDLERS).map_err(e)?;
        let Some(f) = handlers.get::<Option<Function>>(key).map_err(e)? else {
            return Ok(false);
        };
        control::begin_resume();
        let out = f.call::<()>(key);
        control::end_resume();
        if let Some(why) = self.control.abort_reason() {
            return Err(ScriptError::new(why));
        }
        out.map(|()| true).map_err(e)
    }
}

/// Compiles a file's text as a Lua chunk named `@path` (so errors read `path:line:`); text
/// only, never binary chunks.
fn compile(lua: &Lua, path: &Path, source: &str) -> Result<Function, ScriptError> {
    lua.load(source)
        .set_name(format!("@{}", path.display()))
        .set_mode(mlua::chunk::ChunkMode::Text)
        .into_function()
        .map_err(|e| ScriptError::from_lua(&e))
}

/// Module names in `require "x"`, `require("x")` and `require 'x'` calls of a source text.
pub fn required_names(source: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = source;
    while let Some(i) = rest.find("require") {
        rest = &rest[i + "require".len()..];
        let t = rest.trim_start().trim_start_matches('(').trim_start();
        let quote = match t.chars().next() {
            Some(q @ ('"' | '\'')) => q,
            _ => continue,
        };
        if let Some(end) = t[1..].find(quote) {
            let name = &t[1..1 + end];
            if api::valid_module_name(name) && !out.iter().any(|n| n == name) {
                out.push(name.to_string());
            }
        }
    }
    out
}

/// Removes what a lab script must not have: files outside `data`, processes, binary chunks,
/// the debug library; `print` goes to the log.
/// The Lua libraries a script gets (no os, io, debug or package).
pub(crate) fn script_libs() -> StdLib {
    StdLib::COROUTINE | StdLib::TABLE | StdLib::STRING | StdLib::UTF8 | StdLib::MATH
}

/// The prelude: the waiting API calls over their `_` halves, and the guarded pcall.
pub(crate) const PRELUDE: &str = include_str!("prelude.lua");

/// The script's globals made safe: no files, no `os`, text-only `load`, `print` to the log, and
/// string patterns the watchdog can stop (`memory_limit`: the state's, in bytes).
pub(crate) fn sandbox(
    lua: &Lua,
    link: Link,
    watchdog: &control::Watchdog,
    memory_limit: usize,
) -> mlua::Result<()> {
    let g = lua.globals();
    for name in ["dofile", "loadfile", "os", "io", "debug", "package"] {
        g.set(name, Value::Nil)?;
    }
    let string: mlua::Table = g.get("string")?;
    string.set("dump", Value::Nil)?;
    // Patterns matched where the watchdog and the e-stop reach them (a backtracking pattern
    // would otherwise run inside one C call for ever).
    super::strings::install(lua, &string, watchdog, memory_limit)?;
    // `load` of text only (no binary chunks), in the sandbox's globals.
    let raw_load: Function = g.get("load")?;
    let safe_load = lua.create_function(move |_, (chunk, name): (Value, Option<String>)| {
        raw_load.call::<mlua::MultiValue>((chunk, name.unwrap_or_else(|| "=(load)".into()), "t"))
    })?;
    g.set("load", safe_load)?;
    let ctl = link.control().clone();
    let log = link.handle::<crate::runtime::link::Logging>();
    let print = lua.create_function(move |lua, args: mlua::Variadic<Value>| {
        let text = api::join_values(lua, &args)?;
        let at = api::caller_location(lua);
        log.lock()
            .map_err(api::poisoned)?
            .log(crate::runtime::log_book::Level::Info, at, text);
        Ok(())
    })?;
    g.set("print", print)?;
    // For the prelude's pcall/xpcall/coroutine.resume, which pass an abort on (the prelude
    // keeps it in a local and removes the global).
    g.set(
        "__armlab_aborted",
        lua.create_function(move |_, ()| Ok(ctl.abort_reason()))?,
    )?;
    // For the prelude's strict API tables: ": did you mean arm.move_to?" (or "") for a
    // misspelt `key` of the table `owner`, by the rule and in the words the linter uses.
    g.set(
        "__armlab_did_you_mean",
        lua.create_function(|_, (owner, key, names): (String, String, Vec<String>)| {
            let near = crate::suggest::nearest(&key, names.iter().map(String::as_str));
            Ok(crate::suggest::did_you_mean(&format!("{owner}."), &near))
        })?,
    )?;
    Ok(())
}

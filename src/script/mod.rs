//! Lua scripting, the only module that uses mlua: the sandboxed host, the API tables,
//! coroutine tasks and hot reload.

pub mod api;
pub mod api_doc;
pub mod control;
pub mod failure;
pub mod host;
pub mod lint;
pub mod lint_std;
pub mod pattern;
pub mod reload;
pub mod strings;
pub mod stubs;
pub mod worker;

pub use host::{HostOptions, ScriptError, ScriptHost, Step, Task};

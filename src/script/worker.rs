//! The Lua thread: one loaded script version and its task live on a thread of their own, so
//! nothing a script does (a loop that catches errors, a finalizer, a pattern that never ends)
//! can hold up the runtime, the dashboard or the e-stop. The runtime sends one command at a
//! time and polls for the reply; a thread that does not answer after its task was aborted is
//! abandoned (its task control stays aborted, so it can never command the arm again).

use super::control::TaskControl;
use super::host::{ScriptError, ScriptHost, Step, Task};
use crate::script::failure::Failure;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, channel};
use std::time::Duration;

/// What the runtime asks of the Lua thread.
enum Command {
    /// The script's task, or with `source` (name, text) one of the runtime's own.
    Start {
        source: Option<(String, String)>,
        args: BTreeMap<String, String>,
        generation: u64,
        robot: String,
    },
    Resume(Result<(), Failure>),
    Key(String),
    EndTask,
}

/// What the Lua thread answered.
#[derive(Debug)]
pub enum Reply {
    /// A task was started (or could not be).
    Started(Result<(), ScriptError>),
    /// A resume ended: the task yielded, finished or failed.
    Resumed(Result<Step, ScriptError>),
    /// A key handler ran: `Ok(false)` if none was registered.
    Key(String, Result<bool, ScriptError>),
}

/// A script version on its own thread.
pub struct ScriptThread {
    commands: Sender<Command>,
    replies: Receiver<Reply>,
    control: Arc<TaskControl>,
    files: Vec<PathBuf>,
    /// Commands sent and not answered yet.
    pending: usize,
}

impl ScriptThread {
    /// Moves a loaded host to a new thread.
    pub fn spawn(host: ScriptHost) -> Result<ScriptThread, ScriptError> {
        let (commands, inbox) = channel::<Command>();
        let (outbox, replies) = channel::<Reply>();
        let control = host.control().clone();
        let files = host.files().to_vec();
        std::thread::Builder::new()
            .name("lua".into())
            .spawn(move || {
                super::control::register_lua_thread(host.control());
                serve(host, inbox, outbox)
            })
            .map_err(|e| ScriptError::new(format!("cannot start the script's thread: {e}")))?;
        Ok(ScriptThread {
            commands,
            replies,
            control,
            files,
            pending: 0,
        })
    }

    /// The control that aborts this thread's task.
    pub fn control(&self) -> &Arc<TaskControl> {
        &self.control
    }

    /// The script and modules found at load time.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// True when no command is waiting for its reply.
    pub fn is_idle(&self) -> bool {
        self.pending == 0
    }

    fn send(&mut self, c: Command) -> bool {
        let ok = self.commands.send(c).is_ok();
        if ok {
            self.pending += 1;
        }
        ok
    }

    /// Starts the script's task (answered by [`Reply::Started`]).
    pub fn start(&mut self, args: BTreeMap<String, String>, generation: u64, robot: &str) -> bool {
        self.send(Command::Start {
            source: None,
            args,
            generation,
            robot: robot.to_string(),
        })
    }

    /// Starts a task from source the runtime wrote (answered by [`Reply::Started`]).
    pub fn start_source(
        &mut self,
        name: &str,
        source: &str,
        args: BTreeMap<String, String>,
        generation: u64,
        robot: &str,
    ) -> bool {
        self.send(Command::Start {
            source: Some((name.to_string(), source.to_string())),
            args,
            generation,
            robot: robot.to_string(),
        })
    }

    /// Resumes the task with what it waited for (answered by [`Reply::Resumed`]).
    pub fn resume(&mut self, result: Result<(), Failure>) -> bool {
        self.send(Command::Resume(result))
    }

    /// Runs a key handler (answered by [`Reply::Key`]).
    pub fn key(&mut self, key: &str) -> bool {
        self.send(Command::Key(key.to_string()))
    }

    /// Drops the task (no reply).
    pub fn end_task(&mut self) {
        let _ = self.commands.send(Command::EndTask);
    }

    /// The next reply, waiting up to `wait`. A thread that died (it cannot, short of a bug)
    /// answers with an error, so a waiting runtime never hangs on it.
    pub fn reply(&mut self, wait: Duration) -> Option<Reply> {
        if self.pending == 0 {
            return None;
        }
        match self.replies.recv_timeout(wait) {
            Ok(r) => {
                self.pending -= 1;
                Some(r)
            }
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => {
                self.pending -= 1;
                Some(Reply::Resumed(Err(ScriptError::new(
                    "internal error: the script's thread ended",
                ))))
            }
        }
    }
}

fn serve(host: ScriptHost, inbox: Receiver<Command>, outbox: Sender<Reply>) {
    let mut task: Option<Task> = None;
    // Every reply is sent even if the runtime has gone (then the send fails and we stop).
    while let Ok(c) = inbox.recv() {
        let reply = match c {
            Command::Start {
                source,
                args,
                generation,
                robot,
            } => {
                host.control().reset();
                let started = match source {
                    None => host.start(&args, generation, &robot),
                    Some((name, text)) => {
                        host.start_source(&name, &text, &args, generation, &robot)
                    }
                };
                Reply::Started(started.map(|t| task = Some(t)))
            }
            Command::Resume(result) => match task.as_mut() {
                None => Reply::Resumed(Err(ScriptError::new("no task is running"))),
                Some(t) => {
                    let out = host.resume(t, result);
                    if !matches!(out, Ok(Step::Yielded)) {
                        task = None;
                    }
                    Reply::Resumed(out)
                }
            },
            Command::Key(k) => {
                if task.is_none() {
                    host.control().reset();
                }
                let out = host.call_key(&k);
                Reply::Key(k, out)
            }
            Command::EndTask => {
                task = None;
                continue;
            }
        };
        if outbox.send(reply).is_err() {
            break;
        }
    }
}

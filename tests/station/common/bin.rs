//! The one way the tests run the built binary (`CARGO_BIN_EXE_armlab`): [`armlab`] makes the
//! command, [`Armlab::output`] runs it to its end and [`Armlab::spawn`] starts it for a test
//! that talks to it. However it ends, the test fails when the process
//! - ended by a signal the test did not send (a segfault at exit passes every output check),
//! - printed a Rust panic (`panicked at`), or
//! - left a process behind: each run is the leader of its own process group, and the group must
//!   be empty once it has ended (what is left is killed and named).
//!
//! A station folder for a run is [`station_folder`]: the stock `config/` and `scripts/` copied
//! into a temporary folder with an empty `data/`, as `armlab init` makes one; a test that wants
//! the build tree as its working directory says so with [`Armlab::current_dir`].
#![allow(dead_code)]

use std::ffi::OsStr;
use std::io::Read;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_armlab");

/// `armlab` as a test runs it: its own process group, the test's environment otherwise.
pub fn armlab() -> Armlab {
    super::timing::stamp();
    let mut cmd = Command::new(BIN);
    cmd.process_group(0);
    Armlab {
        cmd,
        set_out: false,
        set_err: false,
    }
}

/// A station folder of the stock files in a temporary folder: `config/`, `scripts/` and an
/// empty `data/`.
pub fn station_folder() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    copy_dir(&repo.join("config"), &dir.path().join("config"));
    copy_dir(&repo.join("scripts"), &dir.path().join("scripts"));
    std::fs::create_dir_all(dir.path().join("data")).expect("data/");
    dir
}

/// Copies the folder `from` to `to`, recursively.
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap_or_else(|e| panic!("{}: {e}", to.display()));
    for e in std::fs::read_dir(from).unwrap_or_else(|e| panic!("{}: {e}", from.display())) {
        let e = e.expect("a folder entry");
        let target = to.join(e.file_name());
        if e.file_type().expect("its type").is_dir() {
            copy_dir(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), &target)
                .unwrap_or_else(|err| panic!("{}: {err}", e.path().display()));
        }
    }
}

/// A command line of the binary, not yet run: `std::process::Command`'s builder, whose runs
/// end judged.
pub struct Armlab {
    cmd: Command,
    /// Whether the test set stdout / stderr itself (otherwise `output` captures them).
    set_out: bool,
    set_err: bool,
}

impl Armlab {
    /// One more argument.
    pub fn arg(&mut self, a: impl AsRef<OsStr>) -> &mut Self {
        self.cmd.arg(a);
        self
    }

    /// More arguments.
    pub fn args<I, S>(&mut self, a: I) -> &mut Self
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        self.cmd.args(a);
        self
    }

    /// The working directory.
    pub fn current_dir(&mut self, dir: impl AsRef<Path>) -> &mut Self {
        self.cmd.current_dir(dir);
        self
    }

    /// An environment variable.
    pub fn env(&mut self, key: impl AsRef<OsStr>, value: impl AsRef<OsStr>) -> &mut Self {
        self.cmd.env(key, value);
        self
    }

    /// Without an environment variable.
    pub fn env_remove(&mut self, key: impl AsRef<OsStr>) -> &mut Self {
        self.cmd.env_remove(key);
        self
    }

    /// Its stdin.
    pub fn stdin(&mut self, cfg: impl Into<Stdio>) -> &mut Self {
        self.cmd.stdin(cfg);
        self
    }

    /// Its stdout (`output` captures it unless set).
    pub fn stdout(&mut self, cfg: impl Into<Stdio>) -> &mut Self {
        self.set_out = true;
        self.cmd.stdout(cfg);
        self
    }

    /// Its stderr (`output` captures it unless set).
    pub fn stderr(&mut self, cfg: impl Into<Stdio>) -> &mut Self {
        self.set_err = true;
        self.cmd.stderr(cfg);
        self
    }

    /// Pipes stdout and stderr, where the test did not set them, for `output`.
    fn capture(&mut self) {
        if !self.set_out {
            self.cmd.stdout(Stdio::piped());
        }
        if !self.set_err {
            self.cmd.stderr(Stdio::piped());
        }
    }

    /// Runs it to its end, stdin empty and stdout and stderr captured unless set.
    pub fn output(&mut self) -> Ended {
        self.cmd.stdin(Stdio::null());
        self.capture();
        self.spawn().wait()
    }

    /// Runs it to its end with `input` on its stdin.
    pub fn output_with_stdin(&mut self, input: &[u8]) -> Ended {
        self.cmd.stdin(Stdio::piped());
        self.capture();
        let mut running = self.spawn();
        if let Some(mut stdin) = running.child.stdin.take() {
            // A binary that does not read its stdin closes it: not the test's failure.
            let _ = std::io::Write::write_all(&mut stdin, input);
        }
        running.wait()
    }

    /// Starts it, stdio as set (inherited by default); the test may take its pipes.
    pub fn spawn(&mut self) -> Running {
        let child = self
            .cmd
            .spawn()
            .unwrap_or_else(|e| panic!("{BIN} does not start: {e}"));
        Running {
            group: child.id() as i32,
            child,
            readers: None,
            sent: None,
            ended: false,
        }
    }
}

/// A started binary. Dropped before its end, its process group is killed.
pub struct Running {
    child: Child,
    /// Its process group (its own pid).
    group: i32,
    /// Once waiting begins: threads draining the stdout and stderr pipes the test did not take,
    /// so a chatty run cannot block on a full pipe while it is waited for.
    readers: Option<[Option<std::thread::JoinHandle<Vec<u8>>>; 2]>,
    /// The signal the test sent it on purpose, if any.
    sent: Option<i32>,
    ended: bool,
}

impl Running {
    /// Its pid.
    pub fn id(&self) -> u32 {
        self.child.id()
    }

    /// The child, for its pipes.
    pub fn child(&mut self) -> &mut Child {
        &mut self.child
    }

    /// Sends it `signal` (libc::SIGINT, …), which armlab must handle: its ending by that
    /// signal fails the test, but for SIGKILL, which no process can handle.
    pub fn signal(&mut self, signal: i32) {
        if signal == libc::SIGKILL {
            self.sent = Some(signal);
        }
        // SAFETY: kill(2) with the pid of our own child, which we have not reaped yet.
        unsafe {
            libc::kill(self.group, signal);
        }
    }

    /// Ends it with SIGKILL (a fake controller serving until killed) and judges the rest: no
    /// panic printed, no process left behind.
    pub fn kill(mut self) -> Ended {
        self.signal(libc::SIGKILL);
        self.finish()
    }

    /// Whether it has ended (reaped if so), without waiting.
    pub fn has_ended(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(Some(_)))
    }

    /// Waits for its end, at most `limit`; `None` if it is still running then.
    pub fn wait_at_most(&mut self, limit: Duration) -> Option<Ended> {
        self.drain_pipes();
        let t0 = Instant::now();
        loop {
            if let Ok(Some(_)) = self.child.try_wait() {
                return Some(self.finish());
            }
            if t0.elapsed() >= limit {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits for its end (reading what is left on the pipes the test did not take) and
    /// judges it.
    pub fn wait(mut self) -> Ended {
        self.finish()
    }

    /// Starts the threads that read what is left on its pipes (once).
    fn drain_pipes(&mut self) {
        if self.readers.is_some() {
            return;
        }
        fn read<R: Read + Send + 'static>(
            pipe: Option<R>,
        ) -> Option<std::thread::JoinHandle<Vec<u8>>> {
            pipe.map(|mut p| {
                std::thread::spawn(move || {
                    let mut v = Vec::new();
                    let _ = p.read_to_end(&mut v);
                    v
                })
            })
        }
        self.readers = Some([
            read(self.child.stdout.take()),
            read(self.child.stderr.take()),
        ]);
    }

    fn finish(&mut self) -> Ended {
        self.drain_pipes();
        let [out, err] = self.readers.take().unwrap_or_default();
        let status = self
            .child
            .wait()
            .unwrap_or_else(|e| panic!("waiting for {BIN}: {e}"));
        self.ended = true;
        let take = |r: Option<std::thread::JoinHandle<Vec<u8>>>| {
            r.map(|h| h.join().unwrap_or_default()).unwrap_or_default()
        };
        let ended = Ended {
            status,
            stdout: take(out),
            stderr: take(err),
        };
        judge(&ended, self.sent, self.group);
        ended
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if !self.ended {
            // SAFETY: kill(2) on our own child's process group.
            unsafe {
                libc::kill(-self.group, libc::SIGKILL);
            }
            let _ = self.child.wait();
        }
    }
}

/// How a run ended: `std::process::Output`'s fields.
pub struct Ended {
    /// Its exit status.
    pub status: ExitStatus,
    /// What it printed on stdout (empty if not captured).
    pub stdout: Vec<u8>,
    /// What it printed on stderr (empty if not captured).
    pub stderr: Vec<u8>,
}

impl Ended {
    /// Its exit code (-1 for a signal the test sent).
    pub fn code(&self) -> i32 {
        self.status.code().unwrap_or(-1)
    }

    /// stdout as text.
    pub fn out(&self) -> String {
        String::from_utf8_lossy(&self.stdout).into_owned()
    }

    /// stderr as text.
    pub fn err(&self) -> String {
        String::from_utf8_lossy(&self.stderr).into_owned()
    }

    /// stdout, then stderr.
    pub fn text(&self) -> String {
        format!("{}{}", self.out(), self.err())
    }
}

/// Fails the test on a signal it did not send, a panic, or a process left in `group`.
fn judge(e: &Ended, sent: Option<i32>, group: i32) {
    if let Some(sig) = e.status.signal()
        && Some(sig) != sent
    {
        panic!(
            "{BIN} ended by signal {sig}{}:\n{}",
            if e.status.core_dumped() {
                " (core dumped)"
            } else {
                ""
            },
            e.text()
        );
    }
    for (name, text) in [("stdout", e.out()), ("stderr", e.err())] {
        assert!(
            !text.contains("panicked at"),
            "{BIN} panicked (on its {name}):\n{}",
            e.text()
        );
    }
    // A process of the group may still be on its way out: give it a moment.
    let t0 = Instant::now();
    // SAFETY: kill(2) with signal 0 only asks whether the group has a member.
    while unsafe { libc::kill(-group, 0) } == 0 {
        if t0.elapsed() > Duration::from_secs(2) {
            // SAFETY: as above, ending what is left.
            unsafe {
                libc::kill(-group, libc::SIGKILL);
            }
            panic!(
                "{BIN} left a process behind (process group {group}):\n{}",
                e.text()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

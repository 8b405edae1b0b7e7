//! `armlab attach`: other terminals on the same machine watch (and with `--control` steer) a
//! running station through a Unix socket in its data directory (mode 0600).
//!
//! The protocol is JSON lines. A client first sends `{"control": true|false}`; then the server
//! sends a [`Snapshot`] line whenever the station changes (at most about 30 a second) and a
//! control client may send [`Action`] lines (`{"action": "estop"}`). Watchers' actions are
//! ignored. Sockets are non-blocking on the station side: a slow or dead client is dropped, it
//! never holds the station up.

use crate::runtime::estop::EstopLine;
use crate::runtime::snapshot::Snapshot;
use crate::runtime::{Action, Event};
use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The socket's file name inside the data directory.
pub const SOCKET_NAME: &str = "armlab.sock";

/// A client that has this much unsent output is too slow and is dropped (bytes).
const MAX_PENDING: usize = 4 << 20;
/// Most clients at once. At the cap a new connection takes the place of the oldest client that
/// is not a control client (idle connections first), so a flood of watchers or of idle
/// connections can never lock out a control client and its e-stop.
pub const MAX_CLIENTS: usize = 64;

/// The socket path for a data directory.
pub fn socket_path(data_dir: &Path) -> PathBuf {
    data_dir.join(SOCKET_NAME)
}

#[derive(Default)]
struct Latest {
    line: Option<Arc<Vec<u8>>>,
    version: u64,
}

struct Client {
    stream: UnixStream,
    inbox: Vec<u8>,
    hello: Option<bool>,
    pending: Vec<u8>,
    sent: u64,
}

/// The station side: accepts clients and forwards control actions to the runtime.
pub struct AttachServer {
    path: PathBuf,
    latest: Arc<Mutex<Latest>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    clients: Arc<Mutex<usize>>,
}

impl AttachServer {
    /// Listens on `<data_dir>/armlab.sock`. Fails if another station already answers there.
    pub fn start(data_dir: &Path, events: Sender<Event>) -> std::io::Result<AttachServer> {
        AttachServer::start_with_estop(data_dir, events, None)
    }

    /// As [`AttachServer::start`]; a control client's e-stop trips `estop` directly, from the
    /// server's thread (the arm stops whatever the runtime is doing).
    pub fn start_with_estop(
        data_dir: &Path,
        events: Sender<Event>,
        estop: Option<Arc<EstopLine>>,
    ) -> std::io::Result<AttachServer> {
        std::fs::create_dir_all(data_dir)?;
        let path = socket_path(data_dir);
        if path.exists() {
            if UnixStream::connect(&path).is_ok() {
                return Err(std::io::Error::new(
                    ErrorKind::AddrInUse,
                    format!(
                        "another armlab is running with this data directory ({} answers)",
                        path.display()
                    ),
                ));
            }
            std::fs::remove_file(&path)?;
        }
        let listener = UnixListener::bind(&path)?;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))?;
        listener.set_nonblocking(true)?;
        let latest = Arc::new(Mutex::new(Latest::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let clients = Arc::new(Mutex::new(0));
        let (l2, s2, c2) = (latest.clone(), stop.clone(), clients.clone());
        let thread = std::thread::Builder::new()
            .name("armlab-attach".into())
            .spawn(move || serve(listener, l2, s2, c2, events, estop))?;
        Ok(AttachServer {
            path,
            latest,
            stop,
            thread: Some(thread),
            clients,
        })
    }

    /// The socket path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Connected clients.
    pub fn clients(&self) -> usize {
        self.clients.lock().map(|c| *c).unwrap_or(0)
    }

    /// Makes `snap` the state sent to clients.
    pub fn publish(&self, snap: &Snapshot) {
        let Ok(mut line) = serde_json::to_vec(snap) else {
            return;
        };
        line.push(b'\n');
        if let Ok(mut l) = self.latest.lock() {
            l.line = Some(Arc::new(line));
            l.version += 1;
        }
    }
}

impl Drop for AttachServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

fn serve(
    listener: UnixListener,
    latest: Arc<Mutex<Latest>>,
    stop: Arc<AtomicBool>,
    count: Arc<Mutex<usize>>,
    events: Sender<Event>,
    estop: Option<Arc<EstopLine>>,
) {
    let mut clients: Vec<Client> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        while let Ok((stream, _)) = listener.accept() {
            if clients.len() >= MAX_CLIENTS {
                // Idle connections (no hello yet) go first, then the oldest watcher.
                let victim = clients
                    .iter()
                    .position(|c| c.hello.is_none())
                    .or_else(|| clients.iter().position(|c| c.hello == Some(false)));
                match victim {
                    Some(i) => {
                        clients.remove(i);
                    }
                    None => continue, // every slot is a control client: refuse this one
                }
            }
            if stream.set_nonblocking(true).is_ok() {
                clients.push(Client {
                    stream,
                    inbox: Vec::new(),
                    hello: None,
                    pending: Vec::new(),
                    sent: 0,
                });
            }
        }
        let (line, version) = match latest.lock() {
            Ok(l) => (l.line.clone(), l.version),
            Err(_) => (None, 0),
        };
        clients.retain_mut(|c| service(c, line.as_deref(), version, &events, estop.as_deref()));
        if let Ok(mut n) = count.lock() {
            *n = clients.len();
        }
        std::thread::sleep(Duration::from_millis(15));
    }
}

/// One client's turn; false drops it.
fn service(
    c: &mut Client,
    line: Option<&Vec<u8>>,
    version: u64,
    events: &Sender<Event>,
    estop: Option<&EstopLine>,
) -> bool {
    let mut buf = [0u8; 4096];
    loop {
        match c.stream.read(&mut buf) {
            Ok(0) => return false,
            Ok(n) => c.inbox.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => return false,
        }
        if c.inbox.len() > 1 << 20 {
            return false;
        }
    }
    while let Some(i) = c.inbox.iter().position(|&b| b == b'\n') {
        let msg: Vec<u8> = c.inbox.drain(..=i).collect();
        let text = String::from_utf8_lossy(&msg);
        match c.hello {
            None => {
                let control = serde_json::from_str::<serde_json::Value>(text.trim())
                    .ok()
                    .and_then(|v| v.get("control").and_then(|b| b.as_bool()))
                    .unwrap_or(false);
                c.hello = Some(control);
            }
            Some(true) => {
                if let Ok(a) = serde_json::from_str::<Action>(text.trim()) {
                    const WHY: &str = "e-stop from an attached client";
                    match (a, estop) {
                        (Action::Estop, Some(line)) => line.trip(WHY),
                        (Action::Estop, None) => {
                            let _ = events.send(Event::Estop(WHY.into()));
                        }
                        (a, _) => {
                            let _ = events.send(Event::Action(a));
                        }
                    }
                }
            }
            Some(false) => {} // watchers only watch
        }
    }
    if c.hello.is_some()
        && version > c.sent
        && let Some(l) = line
    {
        if c.pending.len() + l.len() > MAX_PENDING {
            return false;
        }
        c.pending.extend_from_slice(l);
        c.sent = version;
    }
    while !c.pending.is_empty() {
        match c.stream.write(&c.pending) {
            Ok(0) => return false,
            Ok(n) => {
                c.pending.drain(..n);
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(_) => return false,
        }
    }
    true
}

/// Why an attached terminal no longer hears the station.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The station ended the connection (it quit).
    #[error("the station closed the connection")]
    Closed,
    /// The socket failed.
    #[error("connection lost: {0}")]
    Lost(String),
    /// A line that is not a station state (another program on the socket, or a version
    /// mismatch).
    #[error("bad state line: {0}")]
    Garbled(String),
}

/// The client side.
pub struct AttachClient {
    stream: UnixStream,
    rx: Receiver<Result<Snapshot, LinkError>>,
    control: bool,
}

impl AttachClient {
    /// Connects to the station using `data_dir`.
    pub fn connect(data_dir: &Path, control: bool) -> std::io::Result<AttachClient> {
        let path = socket_path(data_dir);
        let mut stream = UnixStream::connect(&path).map_err(|e| {
            std::io::Error::new(
                e.kind(),
                format!(
                    "cannot attach to {}: {e} (is `armlab run` running with --data {}?)",
                    path.display(),
                    data_dir.display()
                ),
            )
        })?;
        stream.write_all(format!("{{\"control\": {control}}}\n").as_bytes())?;
        let reader = stream.try_clone()?;
        let (tx, rx) = channel();
        std::thread::Builder::new()
            .name("armlab-attach-client".into())
            .spawn(move || {
                for line in BufReader::new(reader).lines() {
                    let msg = match line {
                        Ok(l) => serde_json::from_str::<Snapshot>(&l)
                            .map_err(|e| LinkError::Garbled(e.to_string())),
                        Err(e) => Err(LinkError::Lost(e.to_string())),
                    };
                    let stop = msg.is_err();
                    if tx.send(msg).is_err() || stop {
                        return;
                    }
                }
                let _ = tx.send(Err(LinkError::Closed));
            })?;
        Ok(AttachClient {
            stream,
            rx,
            control,
        })
    }

    /// True for a `--control` client.
    pub fn control(&self) -> bool {
        self.control
    }

    /// The newest state received since the last call, or the error that ended the connection.
    pub fn latest(&self) -> Result<Option<Snapshot>, LinkError> {
        let mut newest = None;
        while let Ok(m) = self.rx.try_recv() {
            newest = Some(m?);
        }
        Ok(newest)
    }

    /// Waits up to `timeout` for a state.
    pub fn wait(&self, timeout: Duration) -> Result<Option<Snapshot>, LinkError> {
        match self.rx.recv_timeout(timeout) {
            Ok(m) => m.map(Some),
            Err(_) => Ok(None),
        }
    }

    /// Sends an action (the station ignores it unless this is a control client).
    pub fn send(&mut self, action: &Action) -> std::io::Result<()> {
        let mut line = serde_json::to_vec(action).map_err(std::io::Error::other)?;
        line.push(b'\n');
        self.stream.write_all(&line)
    }
}

//! The live Foxglove view (`--foxglove [ADDR]`): a read-only WebSocket server (the Foxglove
//! SDK's, protocol `foxglove.sdk.v1`) that serves the station as it runs, on the channels of
//! [`super::fox`] fed by the same records a session recording gets, and besides them:
//! - `/tf`: `world → camera` (the camera's calibrated pose, the optical frame: x right, y
//!   down, z forward) and `world → tool_expected` (where the sag model puts the tool of the
//!   reported joints, beside the nominal `tool`), when known;
//! - `/workcell` (`foxglove.SceneUpdate`): the board and its tags;
//! - `/sim/pieces` (`foxglove.SceneUpdate`): the simulator's pieces where they truly are (the
//!   simulator only);
//! - the camera ([`super::live_camera`]): JPEG, depth, a point cloud in the world, intrinsics.
//!
//! Rates, in wall time (a run at `--speed max` is not sent faster): the arm's state every
//! tick it changes, the arm drawn and the pieces at most [`DRAW_HZ`] a second, the camera at
//! most [`CAMERA_FPS`], and the slow things (board, task, blocks, camera pose) again once a
//! second for clients that connect late. Nothing is encoded for a channel no client
//! subscribes to, so with no client the loop pays only for the checks.
//!
//! Threat model: the view only sends; it offers no services, parameters or client publishing,
//! so a client cannot move the arm or change the station. It binds to loopback unless an
//! address is given; on another interface anyone who reaches the port sees the station
//! (camera images included), unencrypted — open it over an SSH tunnel instead.

use super::StatusRec;
use super::fox::{Channels, Clock, transform};
use super::live_camera::CameraFeed;
use super::observe::Record;
use crate::runtime::station::Station;
use foxglove::messages::SceneUpdate;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// The address the Foxglove app connects to by default.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// The most arm pictures and pieces a second (wall time).
pub const DRAW_HZ: f64 = 30.0;
/// The most camera frames a second (wall time).
pub const CAMERA_FPS: f64 = 10.0;
/// How often what changes rarely is sent again, for clients that connect late.
const AGAIN: Duration = Duration::from_secs(1);

/// Why the view could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address is not `HOST:PORT`.
    #[error(
        "--foxglove {given:?}: not an address; give HOST:PORT, e.g. {DEFAULT_ADDR} (the Foxglove app's default), or 0.0.0.0:8765 to serve other machines"
    )]
    Address {
        /// What was given.
        given: String,
    },
    /// The server could not start (the port is taken, say).
    #[error("--foxglove {addr}: the Foxglove server did not start: {why}")]
    Server {
        /// The address.
        addr: String,
        /// Why.
        why: String,
    },
}

/// Parses `--foxglove`'s `HOST:PORT` (port 0: any free port).
pub fn parse_addr(given: &str) -> Result<SocketAddr, LiveError> {
    given.parse().map_err(|_| LiveError::Address {
        given: given.to_string(),
    })
}

/// When each slow thing was last sent.
struct Sent {
    drawn: Option<Instant>,
    camera: Option<(Instant, u64)>,
    again: Option<Instant>,
}

/// The running view.
pub struct LiveView {
    ch: Channels,
    workcell: foxglove::Channel<SceneUpdate>,
    pieces: foxglove::Channel<SceneUpdate>,
    camera: CameraFeed,
    server: Option<foxglove::WebSocketServerHandle>,
    addr: SocketAddr,
    last_status: Option<StatusRec>,
    /// The last state, drawn when due even if no new state came.
    last_state: Option<super::StateRec>,
    sent: Sent,
    /// The whole-frame rate the camera kept before the view (a recording's), and whether the
    /// view raised it (only while a client watches the camera: frames nobody sees cost the
    /// simulator a full render each).
    kept_fps: f64,
    raised: bool,
}

impl LiveView {
    /// Serves `s`'s station on `addr`.
    pub fn start(addr: SocketAddr, s: &Station) -> Result<LiveView, LiveError> {
        let fail = |why: String| LiveError::Server {
            addr: addr.to_string(),
            why,
        };
        let ctx = foxglove::Context::new();
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let clock = Clock {
            start: now - s.now(),
        };
        let ch = Channels::new(&ctx, s.model().clone(), clock).map_err(|e| fail(e.to_string()))?;
        let camera =
            CameraFeed::start(&ctx, ch.color_channel()).map_err(|e| fail(e.to_string()))?;
        let server = foxglove::WebSocketServer::new()
            .name(format!("armlab {}", s.model().name()))
            .context(&ctx)
            .bind(addr.ip().to_string(), addr.port())
            .start_blocking()
            .map_err(|e| fail(e.to_string()))?;
        let addr = SocketAddr::new(addr.ip(), server.port());
        Ok(LiveView {
            workcell: ctx.channel_builder("/workcell").build(),
            pieces: ctx.channel_builder("/sim/pieces").build(),
            ch,
            camera,
            server: Some(server),
            addr,
            last_status: None,
            last_state: None,
            kept_fps: s.vision().map_or(0.0, |v| v.worker().kept_fps()),
            raised: false,
            sent: Sent {
                drawn: None,
                camera: None,
                again: None,
            },
        })
    }

    /// Where it serves (the port the system gave for port 0).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }

    /// Camera frames dropped because the encoder thread was busy.
    pub fn dropped_frames(&self) -> u64 {
        self.camera.dropped()
    }

    /// Sends what the station's observer saw this tick, and what else is due of `s`.
    pub fn tick(&mut self, records: &[Record], s: &Station) {
        let now = Instant::now();
        let draw_due = self
            .sent
            .drawn
            .is_none_or(|t| now - t >= Duration::from_secs_f64(1.0 / DRAW_HZ));
        let mut drew = false;
        for r in records {
            let draw = draw_due && !drew && matches!(r, Record::State(_));
            drew |= draw;
            self.ch.record(r, draw);
            match r {
                Record::State(st) => self.last_state = Some(st.clone()),
                Record::Status(st) => self.last_status = Some(st.clone()),
                _ => {}
            }
        }
        if draw_due {
            if !drew && let Some(st) = &self.last_state {
                // The arm stands still: the picture is sent again at the same rate, so a
                // client that connects now sees it.
                let st = st.clone();
                self.ch.state(&st, true);
            }
            self.draw_pieces(s);
            self.frames(s);
            self.sent.drawn = Some(now);
        }
        if self.sent.again.is_none_or(|t| now - t >= AGAIN) {
            self.again(s);
            self.sent.again = Some(now);
        }
    }

    /// The simulator's pieces, and the tool where the sag model expects it.
    fn draw_pieces(&mut self, s: &Station) {
        let stamp = self.ch.clock().stamp(s.now());
        if self.pieces.has_sinks()
            && let Some(w) = s.world()
            && let Ok(w) = w.lock()
        {
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![super::arm_scene::pieces_entity(w.pieces(), stamp)],
            };
            self.pieces.log_with_time(&update, stamp);
        }
        if let (Some(sag), Some(st)) = (s.sag_model(), &self.last_state)
            && let Ok(real) = sag.real_tool(s.model(), &st.q, 0.0)
        {
            self.ch.transforms(
                vec![transform(stamp, "world", "tool_expected", &real)],
                stamp,
            );
        }
    }

    /// A tick with no client: nothing is built or sent; the camera keeps the rate it had
    /// before the view, and the next client gets everything at once.
    pub fn idle(&mut self, s: &Station) {
        self.keep_camera(s, false);
        self.last_state = None;
        self.last_status = None;
        self.sent = Sent {
            drawn: None,
            camera: None,
            again: None,
        };
    }

    /// Whole frames at [`CAMERA_FPS`] while a client watches the camera, else the rate the
    /// camera kept before the view.
    fn keep_camera(&mut self, s: &Station, wanted: bool) {
        if wanted == self.raised {
            return;
        }
        self.raised = wanted;
        if let Some(v) = s.vision() {
            let fps = if wanted {
                CAMERA_FPS.max(self.kept_fps)
            } else {
                self.kept_fps
            };
            v.worker().keep_frames(fps);
        }
    }

    /// The newest camera frame to the feed, at most [`CAMERA_FPS`] a second.
    fn frames(&mut self, s: &Station) {
        let wanted = self.camera.wanted();
        self.keep_camera(s, wanted);
        let Some(v) = s.vision() else {
            return;
        };
        if !wanted {
            return;
        }
        let now = Instant::now();
        if self
            .sent
            .camera
            .is_some_and(|(t, _)| now - t < Duration::from_secs_f64(1.0 / CAMERA_FPS))
        {
            return;
        }
        let Some(f) = v.newest_frame() else {
            return;
        };
        if self.sent.camera.is_some_and(|(_, seq)| seq == f.seq) {
            return;
        }
        let placed = v.calibration().map(|c| super::live_camera::Placed {
            pose: c.pose,
            correction: v.depth_correction().copied(),
        });
        self.sent.camera = Some((now, f.seq));
        let stamp = self.ch.clock().stamp(f.timestamp);
        self.camera.offer(f, stamp, placed);
    }

    /// What changes rarely, again: the board, the task and blocks, the camera's pose.
    fn again(&mut self, s: &Station) {
        let stamp = self.ch.clock().stamp(s.now());
        if self.workcell.has_sinks() {
            let update = SceneUpdate {
                deletions: Vec::new(),
                entities: vec![super::arm_scene::workcell_entity(s.workcell(), stamp)],
            };
            self.workcell.log_with_time(&update, stamp);
        }
        if let Some(st) = &self.last_status {
            let mut st = st.clone();
            st.t = s.now();
            self.ch.status(&st);
        }
        if let Some(cal) = s.vision().and_then(|v| v.calibration()) {
            let c2w = *cal.pose.camera_to_world();
            self.ch
                .transforms(vec![transform(stamp, "world", "camera", &c2w)], stamp);
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        // A graceful close (clients are told), but never a hang at exit: at most a second.
        if let Some(s) = self.server.take() {
            let closing = s.stop();
            let (tx, rx) = std::sync::mpsc::channel();
            let waiter = std::thread::Builder::new()
                .name("armlab-live-stop".into())
                .spawn(move || {
                    closing.wait_blocking();
                    let _ = tx.send(());
                });
            if waiter.is_ok() {
                let _ = rx.recv_timeout(Duration::from_secs(1));
            }
        }
    }
}

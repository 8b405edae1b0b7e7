//! The real terminal: raw mode and the alternate screen (restored on every exit path and by
//! the panic hook ratatui installs), input read on a thread of its own (the space bar trips the
//! e-stop line there, before the runtime hears of it), and drawing at most ~30 times a second
//! and only when something changed.

use super::attach::{AttachClient, AttachServer};
use super::input::{Command, apply_local, map_key};
use super::{UiState, draw};
use crate::runtime::estop::EstopLine;
use crate::runtime::snapshot::Snapshot;
use crate::runtime::{Action, Runtime, TaskStatus};
use crossterm::event::{self, Event as TermEvent, KeyCode, KeyEventKind, KeyModifiers};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

/// Shortest time between two draws.
const FRAME: Duration = Duration::from_millis(33);

/// A screen: the terminal, the local UI state and what was drawn last.
struct Screen {
    terminal: ratatui::DefaultTerminal,
    ui: UiState,
    drawn: Option<(Snapshot, UiState)>,
    last_draw: Instant,
    input: Input,
}

/// The terminal's events, read on their own thread.
struct Input {
    events: Receiver<TermEvent>,
    stop: Arc<AtomicBool>,
    /// True when this thread trips the e-stop line itself on the space bar.
    trips: bool,
}

impl Input {
    fn start(estop: Option<Arc<EstopLine>>) -> std::io::Result<Input> {
        let (tx, events) = channel();
        let stop = Arc::new(AtomicBool::new(false));
        let trips = estop.is_some();
        let halt = stop.clone();
        std::thread::Builder::new()
            .name("armlab-keys".into())
            .spawn(move || {
                while !halt.load(Ordering::Relaxed) {
                    match event::poll(Duration::from_millis(25)) {
                        Ok(false) => continue,
                        Ok(true) => {}
                        Err(_) => break,
                    }
                    let Ok(ev) = event::read() else { break };
                    if let (Some(line), TermEvent::Key(k)) = (&estop, &ev)
                        && k.kind != KeyEventKind::Release
                    {
                        if k.code == KeyCode::Char(' ') {
                            line.trip("e-stop key");
                        } else if k.code == KeyCode::Char('c')
                            && k.modifiers.contains(KeyModifiers::CONTROL)
                        {
                            line.trip("Ctrl-C");
                        }
                    }
                    if tx.send(ev).is_err() {
                        break;
                    }
                }
            })?;
        Ok(Input {
            events,
            stop,
            trips,
        })
    }
}

impl Drop for Input {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// The snapshot without its clock, for "did anything change": the time alone does not redraw
/// (it is refreshed once a second).
fn without_time(s: &Snapshot) -> Snapshot {
    let mut c = s.clone();
    c.t = 0.0;
    c
}

impl Screen {
    fn new(watch_only: bool, estop: Option<Arc<EstopLine>>) -> std::io::Result<Screen> {
        let terminal = ratatui::try_init()?;
        let input = Input::start(estop)?;
        Ok(Screen {
            input,
            terminal,
            ui: UiState {
                watch_only,
                ..UiState::default()
            },
            drawn: None,
            last_draw: Instant::now() - Duration::from_secs(1),
        })
    }

    /// Draws if something changed and a frame's time has passed.
    fn show(&mut self, snap: &Snapshot) -> std::io::Result<()> {
        let since = self.last_draw.elapsed();
        if since < FRAME {
            return Ok(());
        }
        let key = (without_time(snap), self.ui.clone());
        let changed = self.drawn.as_ref() != Some(&key);
        if changed || since >= Duration::from_secs(1) {
            let ui = &self.ui;
            self.terminal.draw(|f| draw(f, snap, ui))?;
            self.drawn = Some(key);
            self.last_draw = Instant::now();
        }
        Ok(())
    }

    /// Reads the keys waiting (up to `wait` for the first) into commands for the station.
    fn keys(&mut self, snap: &Snapshot, wait: Duration) -> std::io::Result<Vec<Command>> {
        let mut out = Vec::new();
        let mut timeout = wait;
        loop {
            let ev = match self.input.events.recv_timeout(timeout) {
                Ok(ev) => ev,
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(std::io::Error::other("the terminal's input ended"));
                }
            };
            timeout = Duration::ZERO;
            if let TermEvent::Key(k) = ev
                && let Some(cmd) = map_key(k, snap, &self.ui)
                && let Some(cmd) = apply_local(cmd, snap, &mut self.ui)
            {
                // The input thread has tripped the e-stop line already.
                if self.input.trips && cmd == Command::Station(Action::Estop) {
                    continue;
                }
                out.push(cmd);
            }
        }
        Ok(out)
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

/// Runs the station with the dashboard until the user quits or a signal asks it to end; the
/// caller ends the run ([`Runtime::shut_down`]) on every path, errors included.
pub fn run_local(rt: &mut Runtime, server: Option<&AttachServer>) -> std::io::Result<TaskStatus> {
    run_dashboard(rt, server, false)
}

/// As [`run_local`] for a task that comes before the one asked for (the volume calibration a
/// new station needs): the dashboard closes by itself when the task has ended, or when `q` is
/// pressed (the status then says it was stopped).
pub fn run_local_until_done(rt: &mut Runtime) -> std::io::Result<TaskStatus> {
    run_dashboard(rt, None, true)
}

fn run_dashboard(
    rt: &mut Runtime,
    server: Option<&AttachServer>,
    until_done: bool,
) -> std::io::Result<TaskStatus> {
    let mut screen = Screen::new(false, Some(rt.estop_line()))?;
    let mut last_publish = Instant::now() - Duration::from_secs(1);
    loop {
        rt.step();
        if rt.quit_requested().is_some() {
            return Ok(rt.status().clone());
        }
        if until_done
            && matches!(
                rt.status(),
                TaskStatus::Finished | TaskStatus::Failed(_) | TaskStatus::Stopped(_)
            )
        {
            return Ok(rt.status().clone());
        }
        let busy = matches!(rt.status(), TaskStatus::Running);
        let snap = rt.snapshot();
        if let Some(s) = server
            && last_publish.elapsed() >= FRAME
        {
            s.publish(&snap);
            last_publish = Instant::now();
        }
        screen.show(&snap)?;
        // Idle: let the terminal wait do the sleeping (and keep the CPU quiet).
        let wait = if busy {
            Duration::ZERO
        } else {
            Duration::from_millis(10)
        };
        for cmd in screen.keys(&snap, wait)? {
            match cmd {
                Command::Station(a) => rt.apply(a),
                Command::Quit | Command::QuitNow => {
                    rt.estop("quit");
                    return Ok(rt.status().clone());
                }
                _ => {}
            }
        }
    }
}

/// Shows a remote station; keys go to it only with `--control`. Leaving never affects it.
pub fn run_attached(mut client: AttachClient) -> std::io::Result<()> {
    let control = client.control();
    let mut screen = Screen::new(!control, None)?;
    let mut snap = match client.wait(Duration::from_secs(3)) {
        Ok(Some(s)) => s,
        Ok(None) => {
            return Err(std::io::Error::new(
                std::io::ErrorKind::TimedOut,
                "the station sent no state within 3 s",
            ));
        }
        Err(e) => return Err(std::io::Error::other(e)),
    };
    loop {
        match client.latest() {
            Ok(Some(s)) => snap = s,
            Ok(None) => {}
            Err(e) => {
                screen.ui.notice = Some(format!("{e}; q to leave"));
            }
        }
        screen.show(&snap)?;
        for cmd in screen.keys(&snap, Duration::from_millis(15))? {
            match cmd {
                Command::Quit | Command::QuitNow => return Ok(()),
                Command::Station(a) if control && client.send(&a).is_err() => {
                    screen.ui.notice = Some("connection lost; q to leave".into());
                }
                Command::Station(_) => {
                    screen.ui.notice = Some("watch only: attach with --control to steer".into());
                }
                _ => {}
            }
        }
    }
}

/// Shows a recorded session as if live (`armlab replay`): `p`/space play and pause, ←/→ seek
/// 5 s, `n`/`N` the next/previous event, `+`/`-` the speed, Home/End, `q` quits. The other
/// view keys (Tab, `v`, PgUp/PgDn) work as on the live dashboard; nothing reaches an arm.
pub fn run_replay(timeline: &mut crate::session::timeline::Timeline) -> std::io::Result<()> {
    use crate::session::timeline::{Player, SEEK_S};
    let mut screen = Screen::new(true, None)?;
    screen.ui.replay = true;
    let mut player = Player::new(timeline.duration());
    let mut said: Option<(String, Instant)> = None;
    loop {
        player.advance();
        let snap = timeline.snapshot_at(player.t);
        let mut notice = player.line();
        if let Some((text, at)) = &said
            && at.elapsed() < Duration::from_secs(3)
        {
            notice = format!("{notice} · {text}");
        }
        screen.ui.notice = Some(notice);
        screen.show(&snap)?;
        let mut timeout = Duration::from_millis(15);
        loop {
            let ev = match screen.input.events.recv_timeout(timeout) {
                Ok(ev) => ev,
                Err(RecvTimeoutError::Timeout) => break,
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(std::io::Error::other("the terminal's input ended"));
                }
            };
            timeout = Duration::ZERO;
            let TermEvent::Key(k) = ev else { continue };
            if k.kind == KeyEventKind::Release {
                continue;
            }
            let ctrl_c = k
                .modifiers
                .contains(crossterm::event::KeyModifiers::CONTROL)
                && k.code == KeyCode::Char('c');
            match k.code {
                _ if ctrl_c => return Ok(()),
                KeyCode::Char('q') | KeyCode::Esc => return Ok(()),
                KeyCode::Char(' ') | KeyCode::Char('p') => player.toggle(),
                KeyCode::Left => player.seek_to(player.t - SEEK_S),
                KeyCode::Right => player.seek_to(player.t + SEEK_S),
                KeyCode::Home => player.seek_to(0.0),
                KeyCode::End => player.seek_to(player.end),
                KeyCode::Char('+') | KeyCode::Char('=') => player.faster(),
                KeyCode::Char('-') => player.slower(),
                KeyCode::Char('n') | KeyCode::Char('N') => {
                    let e = if k.code == KeyCode::Char('n') {
                        timeline.next_event(player.t)
                    } else {
                        timeline.previous_event(player.t)
                    };
                    said = Some((
                        match e {
                            Some(e) => {
                                player.seek_to(e.t);
                                format!("{} at {:.2} s: {}", e.kind, e.t, e.text)
                            }
                            None => "no further event".to_string(),
                        },
                        Instant::now(),
                    ));
                }
                _ => {
                    // The view keys; a station command has nothing to reach.
                    if let Some(cmd) = map_key(k, &snap, &screen.ui)
                        && let Some(Command::Station(_)) = apply_local(cmd, &snap, &mut screen.ui)
                    {
                        said = Some(("a replay moves no arm".into(), Instant::now()));
                    }
                }
            }
        }
    }
}

//! Keys to commands: a pure mapping, so it is tested without a terminal.

use super::UiState;
use crate::runtime::Action;
use crate::runtime::snapshot::Snapshot;
use crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};

/// One jog key press moves a joint this far (rad, 2°).
pub const JOG_STEP: f64 = 2.0 * std::f64::consts::PI / 180.0;

/// What a key asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Something for the station.
    Station(Action),
    /// Quit (asks first when the arm is busy).
    Quit,
    /// Quit confirmed.
    QuitNow,
    /// Quit cancelled.
    StayOpen,
    /// Select the previous (−1) or next (+1) joint.
    Select(i32),
    /// Scroll the log by this many lines (+ back, − forward).
    Scroll(i32),
    /// Camera preview on/off.
    TogglePreview,
}

/// Maps a key to a command, given what is on screen.
pub fn map_key(key: KeyEvent, snap: &Snapshot, ui: &UiState) -> Option<Command> {
    if key.kind == KeyEventKind::Release {
        return None;
    }
    if key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c') {
        return Some(Command::Quit);
    }
    if ui.confirm_quit {
        return match key.code {
            KeyCode::Char('y') | KeyCode::Char('Y') => Some(Command::QuitNow),
            // The e-stop works even here.
            KeyCode::Char(' ') => Some(Command::Station(Action::Estop)),
            _ => Some(Command::StayOpen),
        };
    }
    let joints = snap.joints.len().max(1);
    let cmd = match key.code {
        KeyCode::Char(' ') => Command::Station(Action::Estop),
        KeyCode::Char('q') => Command::Quit,
        KeyCode::Char('r') => Command::Station(Action::Restart),
        KeyCode::Char('p') => Command::Station(Action::PauseResume),
        KeyCode::Char('o') => Command::Station(Action::OpenGripper),
        KeyCode::Char('c') => Command::Station(Action::CloseGripper),
        KeyCode::Char('t') => Command::Station(Action::TeachToggle),
        KeyCode::Char('v') => Command::TogglePreview,
        KeyCode::Up => Command::Select(-1),
        KeyCode::Down => Command::Select(1),
        KeyCode::Left | KeyCode::Right => {
            let sign = if key.code == KeyCode::Left { -1.0 } else { 1.0 };
            Command::Station(Action::Jog {
                joint: ui.selected_joint.min(joints - 1),
                step: sign * JOG_STEP,
            })
        }
        KeyCode::PageUp => Command::Scroll(5),
        KeyCode::PageDown => Command::Scroll(-5),
        KeyCode::Char(c) => Command::Station(Action::ScriptKey { key: c.to_string() }),
        _ => return None,
    };
    Some(cmd)
}

/// Applies the commands that only change the local UI; returns the rest.
pub fn apply_local(cmd: Command, snap: &Snapshot, ui: &mut UiState) -> Option<Command> {
    match cmd {
        Command::Select(d) => {
            let n = snap.joints.len().max(1) as i32;
            ui.selected_joint = (ui.selected_joint as i32 + d).rem_euclid(n) as usize;
            None
        }
        Command::Scroll(d) => {
            let max = snap.log.len();
            ui.log_scroll = (ui.log_scroll as i32 + d).clamp(0, max as i32) as usize;
            None
        }
        Command::StayOpen => {
            ui.confirm_quit = false;
            None
        }
        Command::TogglePreview => {
            ui.preview = !ui.preview;
            None
        }
        Command::Quit if snap.busy() && !ui.watch_only => {
            ui.confirm_quit = true;
            None
        }
        other => Some(other),
    }
}

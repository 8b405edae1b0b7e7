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
    /// Ctrl-C: the e-stop, then the quit question (a second Ctrl-C quits).
    Interrupt,
    /// Quit cancelled.
    StayOpen,
    /// Select the previous (−1) or next (+1) joint.
    Select(i32),
    /// Scroll the log by this many lines (+ back, − forward).
    Scroll(i32),
    /// Camera preview on/off.
    TogglePreview,
    /// Start choosing a block to pick (`g`).
    PickStart,
    /// In pick mode: previous (−1) / next (+1) block, or move the destination cell (dx, dy cells).
    PickMove(i32, i32),
    /// In pick mode: stack onto the next block instead of a cell (Tab).
    PickOnto,
    /// In pick mode: this block / this destination (Enter).
    PickConfirm,
    /// Leave pick mode (Esc).
    PickCancel,
    /// Show the next view in the lower panel (Tab): log, script, blocks.
    NextView,
    /// Dismiss the error on screen (Enter).
    DismissError,
    /// The overlay of every key of this mode on or off (`?`; Esc closes it).
    ToggleKeys,
}

/// Maps a key to a command, given what is on screen.
pub fn map_key(key: KeyEvent, snap: &Snapshot, ui: &UiState) -> Option<Command> {
    if key.kind == KeyEventKind::Release {
        return None;
    }
    if key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c') {
        return Some(if ui.confirm_quit {
            Command::QuitNow
        } else {
            Command::Interrupt
        });
    }
    if ui.confirm_quit {
        return match key.code {
            // A second q confirms, as y does (people press the key they pressed first).
            KeyCode::Char('y') | KeyCode::Char('Y') | KeyCode::Char('q') => Some(Command::QuitNow),
            // The e-stop works even here.
            KeyCode::Char(' ') => Some(Command::Station(Action::Estop)),
            _ => Some(Command::StayOpen),
        };
    }
    // The key overlay: ? or Esc closes it; the e-stop works through it, as everywhere.
    if ui.keys_help {
        return match key.code {
            KeyCode::Char(' ') => Some(Command::Station(Action::Estop)),
            _ => Some(Command::ToggleKeys),
        };
    }
    if key.code == KeyCode::Char('?') {
        return Some(Command::ToggleKeys);
    }
    if let Some(p) = &ui.pick {
        let cmd = match key.code {
            // The e-stop works in every mode.
            KeyCode::Char(' ') => Command::Station(Action::Estop),
            KeyCode::Esc => Command::PickCancel,
            KeyCode::Enter => Command::PickConfirm,
            KeyCode::Tab if !p.choosing_block => Command::PickOnto,
            // Choosing a block: ↑↓ walk the table. Choosing a cell: as the board is seen from
            // behind the arm, ↑ is +x (away from the base) and ← is +y.
            KeyCode::Up if p.choosing_block => Command::PickMove(-1, 0),
            KeyCode::Down if p.choosing_block => Command::PickMove(1, 0),
            KeyCode::Up => Command::PickMove(1, 0),
            KeyCode::Down => Command::PickMove(-1, 0),
            KeyCode::Left => Command::PickMove(0, 1),
            KeyCode::Right => Command::PickMove(0, -1),
            _ => return None,
        };
        return Some(cmd);
    }
    // While a task runs, a key it registered is its own (teach_repeat's g records the gripper
    // state; the dashboard's g and b pick-and-place then wait until no task runs). The keys the
    // station must keep (space, q, ? and the others in dash::RESERVED) cannot be registered.
    if let KeyCode::Char(c) = key.code
        && snap.task_active()
        && snap.script_keys.iter().any(|(k, _)| k.chars().eq([c]))
    {
        return Some(Command::Station(Action::ScriptKey { key: c.to_string() }));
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
        KeyCode::Char('b') => Command::Station(Action::DetectBlocks),
        KeyCode::Char('g') => Command::PickStart,
        KeyCode::Tab => Command::NextView,
        KeyCode::Enter => Command::DismissError,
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
        Command::ToggleKeys => {
            ui.keys_help = !ui.keys_help;
            None
        }
        Command::NextView => {
            ui.view = ui.view.next();
            None
        }
        Command::DismissError => {
            ui.dismissed_error = snap.last_error.clone();
            None
        }
        Command::TogglePreview => {
            ui.preview = !ui.preview;
            None
        }
        Command::PickStart
        | Command::PickCancel
        | Command::PickMove(..)
        | Command::PickOnto
        | Command::PickConfirm => apply_pick(cmd, snap, ui),
        Command::Quit if snap.busy() && !ui.watch_only => {
            ui.confirm_quit = true;
            None
        }
        // Watching another station, Ctrl-C leaves it (and never stops its arm).
        Command::Interrupt if ui.watch_only => Some(Command::Quit),
        Command::Interrupt => {
            ui.confirm_quit = true;
            Some(Command::Station(Action::Estop))
        }
        other => Some(other),
    }
}

/// The pick-and-place chooser's commands (`g`, then the block and where it goes).
fn apply_pick(cmd: Command, snap: &Snapshot, ui: &mut UiState) -> Option<Command> {
    match cmd {
        Command::PickStart => {
            if snap.blocks.is_empty() {
                ui.notice = Some("no blocks to pick: press b to look for them".into());
            } else {
                ui.pick = Some(crate::tui::PickUi {
                    choosing_block: true,
                    block: 0,
                    cell: [0.0, 0.0],
                    onto: None,
                });
                ui.notice = None;
            }
            None
        }
        Command::PickCancel => {
            ui.pick = None;
            None
        }
        Command::PickMove(a, b) => {
            let n = snap.blocks.len().max(1) as i32;
            if let Some(p) = &mut ui.pick {
                if p.choosing_block {
                    p.block = (p.block as i32 + a).rem_euclid(n) as usize;
                } else {
                    p.onto = None;
                    p.cell[0] += a as f64 * snap.cell_mm();
                    p.cell[1] += b as f64 * snap.cell_mm();
                }
            }
            None
        }
        Command::PickOnto => {
            if let Some(p) = &mut ui.pick {
                // The next block after the current target, skipping the one being moved.
                let n = snap.blocks.len();
                let start = p.onto.map_or(0, |i| i + 1);
                p.onto = (start..n).find(|&i| i != p.block);
            }
            None
        }
        Command::PickConfirm => {
            let p = ui.pick.clone()?;
            let b = snap.blocks.get(p.block)?.clone();
            if p.choosing_block {
                // The destination starts at the cell the block is in.
                let cell = snap.cell_mm();
                let snap_to = |v: f64| ((v - cell / 2.0) / cell).round() * cell + cell / 2.0;
                ui.pick = Some(crate::tui::PickUi {
                    choosing_block: false,
                    cell: [snap_to(b.xyz[0]), snap_to(b.xyz[1])],
                    ..p
                });
                None
            } else {
                let (to, _) = p.destination(snap);
                ui.pick = None;
                Some(Command::Station(Action::PickPlace { block: b, to }))
            }
        }
        other => Some(other),
    }
}

//! The terminal dashboard: drawing is a pure function of a [`Snapshot`] and the local
//! [`UiState`]; keys map to actions; the terminal loop and `attach` live in their own files.

pub mod attach;
pub mod draw;
pub mod input;
pub mod terminal;

/// What one dashboard (local or attached) remembers for itself.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UiState {
    /// The joint the arrow keys jog (0-based).
    pub selected_joint: usize,
    /// Lines scrolled back from the newest log line.
    pub log_scroll: usize,
    /// The quit confirmation is showing.
    pub confirm_quit: bool,
    /// An attached client without `--control`: keys are not sent.
    pub watch_only: bool,
    /// A transient line shown above the help ("watch only", "connection lost").
    pub notice: Option<String>,
    /// Show the camera preview (`v`): in the camera panel on wide screens, instead of the log
    /// on small ones.
    pub preview: bool,
}

pub use draw::draw;

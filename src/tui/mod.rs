//! The terminal dashboard: drawing is a pure function of a [`Snapshot`] and the local
//! [`UiState`]; keys map to actions; the terminal loop and `attach` live in their own files.

pub mod attach;
pub mod draw;
pub mod input;
pub mod picture;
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
    /// A recorded session is shown (`armlab replay`): the help line says so.
    pub replay: bool,
    /// A transient line shown above the help ("watch only", "connection lost").
    pub notice: Option<String>,
    /// Show the camera preview (`v`): in the camera panel on wide screens, instead of the log
    /// on small ones.
    pub preview: bool,
    /// Choosing a block and where it goes (`g`), if under way.
    pub pick: Option<PickUi>,
    /// What the lower panel shows (Tab cycles): on 80×24 the script's keys and values and the
    /// blocks have no room of their own.
    pub view: View,
    /// The error the person dismissed (⏎); a new error shows again.
    pub dismissed_error: Option<String>,
    /// The overlay of every key of the current mode is showing (`?`).
    pub keys_help: bool,
}

/// The lower panel's view.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum View {
    /// The log.
    #[default]
    Log,
    /// The script: state, the whole last error, every value and key it registered.
    Script,
    /// The blocks table, with why a block cannot be taken.
    Blocks,
}

impl View {
    /// The next view (Tab).
    pub fn next(self) -> View {
        match self {
            View::Log => View::Script,
            View::Script => View::Blocks,
            View::Blocks => View::Log,
        }
    }

    /// Its name, for titles and the help line.
    pub fn name(self) -> &'static str {
        match self {
            View::Log => "log",
            View::Script => "script",
            View::Blocks => "blocks",
        }
    }
}

/// The dashboard's pick-and-place: first a block from the blocks table, then a destination
/// (a board cell moved by the arrows, or with Tab another block to stack on).
#[derive(Clone, Debug, PartialEq)]
pub struct PickUi {
    /// Choosing the block (true) or the destination (false).
    pub choosing_block: bool,
    /// Index of the chosen block in the snapshot's blocks.
    pub block: usize,
    /// The destination cell's centre (mm).
    pub cell: [f64; 2],
    /// Stack onto this block (index) instead of the cell.
    pub onto: Option<usize>,
}

impl PickUi {
    /// Where the chosen block goes: (x, y) and the surface height (mm), and how to say it.
    pub fn destination(&self, snap: &crate::runtime::snapshot::Snapshot) -> ([f64; 3], String) {
        match self.onto.and_then(|i| snap.blocks.get(i)) {
            Some(b) => (
                b.xyz,
                format!(
                    "onto the {} {} block at ({:.0}, {:.0})",
                    b.colour, b.size, b.xyz[0], b.xyz[1]
                ),
            ),
            None => (
                [self.cell[0], self.cell[1], 0.0],
                format!(
                    "the board cell at ({:.0}, {:.0})",
                    self.cell[0], self.cell[1]
                ),
            ),
        }
    }
}

pub use draw::draw;

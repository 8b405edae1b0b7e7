//! `armlab attach`: the dashboard of a station running on this machine.

use crate::tui::attach::AttachClient;
use clap::Args;
use std::path::PathBuf;

/// `armlab attach`.
#[derive(Debug, Args)]
pub struct AttachArgs {
    /// Send keys to the station (e-stop included); without it, only watch.
    #[arg(long)]
    pub control: bool,
    /// The station's data directory (where its socket is).
    #[arg(long, default_value = "data")]
    pub data: PathBuf,
}

/// Attaches until the user leaves.
pub fn run(a: AttachArgs) -> anyhow::Result<i32> {
    let client = AttachClient::connect(&a.data, a.control)?;
    crate::tui::terminal::run_attached(client)?;
    Ok(0)
}

//! `armlab lint-std`: the selene standard library of the API (see `script::lint_std`), printed
//! or written to a file (atomically), for `scripts/armlab.yml`.

use crate::arm::safety::SafeArm;
use crate::arm::sim::SimArm;
use crate::runtime::station::Station;
use clap::Args;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// `armlab lint-std`.
#[derive(Debug, Args)]
pub struct LintStdArgs {
    /// Write it here (e.g. scripts/armlab.yml) instead of printing it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The robot whose station the API is read from.
    #[arg(long, default_value = "lite6")]
    pub robot: String,
}

/// Prints or writes the standard library.
pub fn run(a: LintStdArgs) -> anyhow::Result<i32> {
    let model = Arc::new(crate::kin::load::load_robot(&a.robot)?);
    let workcell = Arc::new(crate::config::workcell::load_workcell("workcell")?);
    let home = model
        .pose("home")
        .or_else(|| model.pose("zero"))
        .ok_or_else(|| anyhow::anyhow!("{} has no home or zero pose", model.name()))?;
    let arm = SafeArm::new(Box::new(SimArm::new(model.clone(), home)), model);
    let station = Station::new(arm, std::env::temp_dir(), workcell);
    let stubs_path = crate::config::root::root()
        .scripts()
        .join("types/armlab.lua");
    let stubs = std::fs::read_to_string(&stubs_path)
        .map_err(|e| anyhow::anyhow!("{}: {e}", stubs_path.display()))?;
    let text = crate::script::lint_std::selene_std(Arc::new(Mutex::new(station)), &stubs)
        .map_err(anyhow::Error::msg)?;
    match &a.out {
        Some(path) => {
            crate::fsutil::write_atomic(path, text.as_bytes())
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            eprintln!("armlab: wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    Ok(0)
}

//! `armlab docs`: writes the book's generated parts into `docs/src/` (or `--out`): the Lua API
//! reference (`lua-api.md`, from the station's stubs `scripts/types/armlab.lua`) and the
//! dashboard's picture (`dashboard.png`: the demo on the simulator, part way through sorting,
//! drawn at 160 × 48 with the camera preview on). `--check` only says whether the committed
//! reference is the one the stubs give.

use crate::runtime::builder::{Pieces, StationBuilder};
use crate::runtime::{Pace, TaskStatus};
use crate::script::api_doc;
use crate::script::stubs::Stubs;
use crate::tui::UiState;
use clap::Args;
use std::path::{Path, PathBuf};

/// The dashboard picture's screen (cells).
const PICTURE_SIZE: (u16, u16) = (160, 48);
/// How far into the demo the picture is taken: station seconds after the first block starts
/// to move (the log then shows the calibration, the blocks and the first pick).
const PICTURE_AFTER_S: f64 = 6.0;
/// The random scene pictured.
const PICTURE_SEED: u64 = 4;
/// The longest the demo may take to start moving a block (station seconds).
const PICTURE_LIMIT_S: f64 = 600.0;

/// `armlab docs`.
#[derive(Debug, Args)]
pub struct DocsArgs {
    /// The book's source folder to write into.
    #[arg(long, default_value = "docs/src")]
    pub out: PathBuf,
    /// Only compare OUT/lua-api.md with what the stubs give (exit code 1 if it differs).
    #[arg(long)]
    pub check: bool,
    /// Leave the dashboard's picture as it is (it takes the demo's first minute to make).
    #[arg(long)]
    pub no_picture: bool,
}

/// Writes (or checks) the generated chapters.
pub fn run(a: DocsArgs) -> anyhow::Result<i32> {
    let root = crate::config::root::root();
    let stubs_path = root.scripts().join("types/armlab.lua");
    let text = std::fs::read_to_string(&stubs_path)
        .map_err(|e| anyhow::anyhow!("{}: {e}", stubs_path.display()))?;
    let reference = api_doc::reference(&Stubs::parse(&text)?)?;
    let chapter = a.out.join("lua-api.md");
    if a.check {
        let committed = std::fs::read_to_string(&chapter).unwrap_or_default();
        if committed == reference {
            println!("{} is up to date", chapter.display());
            return Ok(0);
        }
        eprintln!(
            "armlab: {} differs from what {} gives: run `armlab docs --no-picture`",
            chapter.display(),
            stubs_path.display()
        );
        return Ok(1);
    }
    crate::fsutil::write_atomic(&chapter, reference.as_bytes())
        .map_err(|e| anyhow::anyhow!("{}: {e}", chapter.display()))?;
    eprintln!("armlab: wrote {}", chapter.display());
    if !a.no_picture {
        let picture = a.out.join("dashboard.png");
        dashboard_picture(&root.scripts().join("tasks/demo.lua"), &picture)?;
        eprintln!("armlab: wrote {}", picture.display());
    }
    Ok(0)
}

/// Runs the demo on the simulator until it has moved a block for a few seconds, and draws
/// the dashboard then into `path`.
fn dashboard_picture(demo: &Path, path: &Path) -> anyhow::Result<()> {
    // A data folder of its own, so that the station's calibrations are neither used nor changed.
    let data = std::env::temp_dir().join(format!("armlab-docs-{}", std::process::id()));
    let made = picture_of_run(demo, &data, path);
    let _ = std::fs::remove_dir_all(&data);
    made
}

fn picture_of_run(demo: &Path, data: &Path, path: &Path) -> anyhow::Result<()> {
    let mut rt = StationBuilder::new(demo, "lite6")?
        .watch(false)
        .pace(Pace::Max)
        .data_dir(data)
        // A random scene of the stock workcell (seed fixed: the same picture each time).
        .pieces(Pieces::from_flag(Some("random")))
        .seed(PICTURE_SEED)
        .build()?;
    rt.start();
    let mut moving_since = None;
    while rt.status() == &TaskStatus::Running && rt.now() < PICTURE_LIMIT_S {
        rt.step();
        // The tick's new log lines only (a whole snapshot a tick would copy the log each time).
        let new = rt.take_new_lines();
        if moving_since.is_none() && new.iter().any(|l| l.text.starts_with("moving the")) {
            moving_since = Some(rt.now());
        }
        if moving_since.is_some_and(|t0| rt.now() - t0 >= PICTURE_AFTER_S) {
            let ui = UiState {
                preview: true,
                ..UiState::default()
            };
            crate::tui::picture::dashboard_png(&rt.snapshot(), &ui, PICTURE_SIZE, path)?;
            return Ok(());
        }
    }
    anyhow::bail!(
        "the demo did not start moving a block within {PICTURE_LIMIT_S} s of station time ({:?}): no picture",
        rt.status()
    )
}

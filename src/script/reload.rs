//! Hot reload: watch the folders of the script and its modules (editors save by writing a
//! temporary file and renaming it, so the files themselves cannot be watched) and report a
//! change once the saves have settled.

use notify::{RecursiveMode, Watcher as _};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Quiet time after the last event before a change is reported.
pub const DEBOUNCE: Duration = Duration::from_millis(150);

/// A debounced watcher of a set of files.
pub struct Watcher {
    watcher: notify::RecommendedWatcher,
    rx: mpsc::Receiver<notify::Result<notify::Event>>,
    files: Vec<PathBuf>,
    dirs: Vec<PathBuf>,
    last_event: Option<Instant>,
    debounce: Duration,
}

fn absolute(p: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(p) {
        return c;
    }
    // A file mid-rename may not exist: canonicalise its folder instead.
    match (p.parent(), p.file_name()) {
        (Some(d), Some(n)) => std::fs::canonicalize(d)
            .unwrap_or_else(|_| d.to_path_buf())
            .join(n),
        _ => p.to_path_buf(),
    }
}

impl Watcher {
    /// Watches `files` (their folders, non-recursively).
    pub fn new(files: &[PathBuf]) -> notify::Result<Watcher> {
        let (tx, rx) = mpsc::channel();
        let watcher = notify::recommended_watcher(move |ev| {
            let _ = tx.send(ev);
        })?;
        let mut w = Watcher {
            watcher,
            rx,
            files: Vec::new(),
            dirs: Vec::new(),
            last_event: None,
            debounce: DEBOUNCE,
        };
        w.set_files(files)?;
        Ok(w)
    }

    /// Replaces the set of watched files (after a reload found new modules).
    pub fn set_files(&mut self, files: &[PathBuf]) -> notify::Result<()> {
        self.files = files.iter().map(|f| absolute(f)).collect();
        for f in &self.files {
            if let Some(dir) = f.parent()
                && !self.dirs.iter().any(|d| d == dir)
            {
                self.watcher.watch(dir, RecursiveMode::NonRecursive)?;
                self.dirs.push(dir.to_path_buf());
            }
        }
        Ok(())
    }

    /// True once, when a watched file changed and no event came for the debounce time.
    pub fn poll(&mut self) -> bool {
        while let Ok(ev) = self.rx.try_recv() {
            let Ok(ev) = ev else { continue };
            if ev.kind.is_access() {
                continue;
            }
            if ev.paths.iter().any(|p| self.files.contains(&absolute(p))) {
                self.last_event = Some(Instant::now());
            }
        }
        match self.last_event {
            Some(t) if t.elapsed() >= self.debounce => {
                self.last_event = None;
                true
            }
            _ => false,
        }
    }
}

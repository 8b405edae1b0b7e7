//! Hot reload: a saved script is compiled in a fresh state; a save that loads is the next
//! version, one that does not keeps the last good version and shows the error. A save whose
//! content is the version already loaded (a broken save undone, the same bytes saved again) is
//! no new version. A running task is never stopped by a save: it goes on with its version, and
//! the newer one waits until the student restarts (`r`). Saving never moves the arm.

use super::*;
use std::hash::{Hash, Hasher};

/// The script's versions beside the one on the Lua thread.
#[derive(Default)]
pub(super) struct Versions {
    /// What the loaded version's files held when it was loaded ([`digest`]).
    loaded: Option<u64>,
    /// A newer version that loaded while a task ran, and its digest: it waits for a restart.
    waiting: Option<(ScriptHost, u64)>,
}

impl Versions {
    /// The versions of a runtime whose script was loaded from `files`.
    pub(super) fn loaded_from(files: &[PathBuf]) -> Versions {
        Versions {
            loaded: Some(digest(files)),
            waiting: None,
        }
    }
}

/// What `files` hold now: their names and bytes hashed, in name order (a file that cannot be
/// read counts as such, so its coming back is a change).
fn digest(files: &[PathBuf]) -> u64 {
    let mut files = files.to_vec();
    files.sort();
    files.dedup();
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for f in &files {
        f.hash(&mut h);
        std::fs::read(f).ok().hash(&mut h);
    }
    h.finish()
}

impl Runtime {
    /// Compiles the script again in a fresh state. A save that does not load keeps the last
    /// good version; one equal to the loaded version changes nothing (and clears an error a
    /// broken save showed); a newer one is loaded at once when no task runs, and waits for the
    /// restart while one does (the task goes on with its version).
    pub fn reload(&mut self) {
        let host = match ScriptHost::load(&self.opts.host, self.station.clone()) {
            Ok(host) => host,
            Err(e) => {
                lock(&self.station).log(
                    Level::Error,
                    "runtime",
                    format!(
                        "reload failed, keeping version {}: {}",
                        self.generation, e.message
                    ),
                );
                self.last_error = Some(e.message);
                return;
            }
        };
        // The modules tasks loaded at run time count too (a require the loader cannot see).
        let mut files = host.files().to_vec();
        files.extend(lock(&self.station).required().iter().cloned());
        let d = digest(&files);
        let fixed = self.last_error.take().is_some();
        if self.versions.loaded == Some(d) {
            let dropped = self.versions.waiting.take().is_some();
            self.changed_on_disk = false;
            if fixed || dropped {
                self.say(format!(
                    "the script is back to version {} as loaded: nothing new to run",
                    self.generation
                ));
            }
            return;
        }
        if self.versions.waiting.as_ref().is_some_and(|w| w.1 == d) {
            return;
        }
        if self.task_running {
            self.versions.waiting = Some((host, d));
            self.changed_on_disk = true;
            self.watch_versions();
            self.say(format!(
                "version {} loaded; the task goes on with version {}: press r to restart it with version {}",
                self.generation + 1,
                self.generation,
                self.generation + 1
            ));
            return;
        }
        if self.adopt(host, d) {
            self.say(format!(
                "reloaded (version {}); press r to run it",
                self.generation
            ));
            if self.opts.auto_run {
                self.start();
            }
        }
    }

    /// The version waiting for a restart made the loaded one (a task that ran is over); false
    /// if it could not be (the failure is the status).
    pub(super) fn adopt_waiting(&mut self) -> bool {
        match self.versions.waiting.take() {
            Some((host, d)) => self.adopt(host, d),
            None => true,
        }
    }

    /// Makes `host` (whose files' digest is `d`) the loaded version on a new Lua thread.
    fn adopt(&mut self, host: ScriptHost, d: u64) -> bool {
        lock(&self.station).panel_mut().clear();
        if !self.status.is_running() {
            self.status = TaskStatus::Loaded;
        }
        if let Err(e) = self.install_script(host) {
            self.fail(e);
            return false;
        }
        self.generation += 1;
        self.reloads += 1;
        self.versions.loaded = Some(d);
        self.changed_on_disk = true;
        self.watch_versions();
        let now = self.now();
        self.note_event(now, "reload", format!("version {}", self.generation));
        self.save_scripts();
        true
    }

    /// The watcher follows the loaded version's files and a waiting version's.
    fn watch_versions(&mut self) {
        let mut files = self.script_files();
        if let Some((host, _)) = &self.versions.waiting {
            files.extend(host.files().iter().cloned());
        }
        files.sort();
        files.dedup();
        if let Some(w) = &mut self.watcher {
            let _ = w.set_files(&files);
        }
    }

    /// Logs `text` from the runtime.
    fn say(&self, text: String) {
        lock(&self.station).log(Level::Info, "runtime", text);
    }
}

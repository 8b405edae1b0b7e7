//! Hot reload: a saved script is compiled in a fresh state and swapped in only if it loads;
//! otherwise the last good version stays and the error is shown. Saving never moves the arm.

use super::*;

impl Runtime {
    /// Compiles the script again in a fresh state; swaps only if it loads. A running task of
    /// the old version is stopped (nothing of it keeps running); the new one waits for a
    /// restart unless auto-run is on. A broken save keeps the last good version.
    pub fn reload(&mut self) {
        match ScriptHost::load(&self.opts.host, self.station.clone()) {
            Ok(host) => {
                {
                    let mut s = lock(&self.station);
                    s.panel_mut().clear();
                }
                if self.task_running {
                    self.end_task(TaskStatus::Stopped("the script changed on disk".into()));
                    self.status = TaskStatus::Loaded;
                } else if !self.status.is_running() {
                    self.status = TaskStatus::Loaded;
                }
                if let Err(e) = self.install_script(host) {
                    self.fail(e);
                    return;
                }
                self.generation += 1;
                self.reloads += 1;
                self.last_error = None;
                self.changed_on_disk = true;
                let files = self.script_files();
                if let Some(w) = &mut self.watcher {
                    let _ = w.set_files(&files);
                }
                if let Some(r) = self.recorder.as_mut() {
                    let now = lock(&self.station).now();
                    r.event(now, "reload", format!("version {}", self.generation));
                    r.scripts(now, self.generation, &files);
                }
                lock(&self.station).log(
                    Level::Info,
                    "runtime",
                    format!(
                        "reloaded (version {}); restart the task to run it",
                        self.generation
                    ),
                );
                if self.opts.auto_run {
                    self.start();
                }
            }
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
            }
        }
    }
}

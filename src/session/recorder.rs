//! The session recorder: the runtime hands it the station once per tick; it keeps what changed
//! and sends it to a writer thread (JSON lines and/or `session.mcap`, made durable every
//! second; an MCAP chunk ends at each of those, so a run cut by `kill -9` reads up to there)
//! and frames to an encoder thread (PNGs under temporary names, renamed when whole), so the
//! runtime loop pays only for noticing what changed — never for a disk write or an fsync.

use super::SessionError;
use super::fox::Clock;
use super::mcap::McapSink;
use super::observe::Record;
use super::{End, FrameRec, Manifest, RecordFormat, SESSION_MCAP, ScriptRec, utc_now};
use crate::camera::Frame;
use crate::runtime::station::Station;
use std::collections::HashSet;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError, Sender, SyncSender, TrySendError};
use std::time::{Duration, Instant};

/// How often the writer makes what it has written durable (fsync).
pub const SYNC_EVERY: Duration = Duration::from_secs(1);
/// Frames waiting for the encoder before new ones are dropped (encoding a 1280×720 frame
/// takes tens of ms; the runtime never waits for it).
const FRAME_QUEUE: usize = 2;

/// What goes to the writer thread.
enum Msg {
    Record(Record),
    Frame(FrameRec),
    /// A colour frame for the MCAP file: station time (s), PNG.
    Image(f64, Vec<u8>),
    Script(ScriptRec),
    /// The final manifest: written, then the thread ends.
    End(Box<Manifest>),
}

/// The streams' files.
struct Streams {
    state: BufWriter<File>,
    status: BufWriter<File>,
    commands: BufWriter<File>,
    log: BufWriter<File>,
    events: BufWriter<File>,
    frames: BufWriter<File>,
    scripts: BufWriter<File>,
}

impl Streams {
    fn open(dir: &Path) -> std::io::Result<Streams> {
        let f = |name: &str| -> std::io::Result<BufWriter<File>> {
            Ok(BufWriter::with_capacity(
                64 * 1024,
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(dir.join(name))?,
            ))
        };
        Ok(Streams {
            state: f("state.jsonl")?,
            status: f("status.jsonl")?,
            commands: f("commands.jsonl")?,
            log: f("log.jsonl")?,
            events: f("events.jsonl")?,
            frames: f("frames.jsonl")?,
            scripts: f("scripts.jsonl")?,
        })
    }

    fn all(&mut self) -> [&mut BufWriter<File>; 7] {
        [
            &mut self.state,
            &mut self.status,
            &mut self.commands,
            &mut self.log,
            &mut self.events,
            &mut self.frames,
            &mut self.scripts,
        ]
    }

    fn write(&mut self, m: &Msg) -> std::io::Result<()> {
        let (w, text) = match m {
            Msg::Record(Record::State(r)) => (&mut self.state, serde_json::to_string(r)),
            Msg::Record(Record::Status(r)) => (&mut self.status, serde_json::to_string(r)),
            Msg::Record(Record::Command(r)) => (&mut self.commands, serde_json::to_string(r)),
            Msg::Record(Record::Log(r)) => (&mut self.log, serde_json::to_string(r)),
            Msg::Record(Record::Event(r)) => (&mut self.events, serde_json::to_string(r)),
            Msg::Frame(r) => (&mut self.frames, serde_json::to_string(r)),
            Msg::Script(r) => (&mut self.scripts, serde_json::to_string(r)),
            Msg::Image(..) | Msg::End(_) => return Ok(()),
        };
        let mut text = text.map_err(std::io::Error::other)?;
        text.push('\n');
        w.write_all(text.as_bytes())
    }

    /// Flushes every stream and makes it durable.
    fn sync(&mut self) -> std::io::Result<()> {
        for w in self.all() {
            w.flush()?;
            w.get_ref().sync_data()?;
        }
        Ok(())
    }
}

/// What the writer thread writes to: the JSON lines, the MCAP file, or both.
struct Outputs {
    folder: Option<Streams>,
    mcap: Option<McapSink>,
}

impl Outputs {
    fn write(&mut self, m: &Msg) -> std::io::Result<()> {
        if let Some(f) = &mut self.folder {
            f.write(m)?;
        }
        if let Some(x) = &mut self.mcap {
            match m {
                Msg::Record(r) => x.write(r),
                Msg::Image(t, png) => x.color(*t, png.clone()),
                _ => {}
            }
        }
        Ok(())
    }

    /// Everything so far made durable (the MCAP's chunk under way ended).
    fn sync(&mut self) -> std::io::Result<()> {
        if let Some(f) = &mut self.folder {
            f.sync()?;
        }
        if let Some(x) = &self.mcap {
            x.flush()?;
        }
        Ok(())
    }

    /// The last sync, and the MCAP file's summary written.
    fn close(&mut self) -> std::io::Result<()> {
        self.sync()?;
        match &mut self.mcap {
            Some(x) => x.close(),
            None => Ok(()),
        }
    }
}

/// The writer thread: appends lines, syncs every [`SYNC_EVERY`], writes the final manifest.
fn write_loop(dir: PathBuf, mut streams: Outputs, rx: Receiver<Msg>, failed: Sender<String>) {
    let mut last_sync = Instant::now();
    let mut broken = false;
    loop {
        let wait = SYNC_EVERY.saturating_sub(last_sync.elapsed());
        let msg = match rx.recv_timeout(wait) {
            Ok(m) => Some(m),
            Err(RecvTimeoutError::Timeout) => None,
            // The recorder was dropped without an end: make what there is durable.
            Err(RecvTimeoutError::Disconnected) => {
                let _ = streams.close();
                return;
            }
        };
        if let Some(Msg::End(manifest)) = &msg {
            let r = streams.close().and_then(|()| {
                let text = serde_json::to_string_pretty(manifest).map_err(std::io::Error::other)?;
                crate::fsutil::write_atomic(&dir.join("manifest.json"), text.as_bytes())
            });
            if let Err(e) = r {
                let _ = failed.send(format!("session {}: {e}", dir.display()));
            }
            return;
        }
        if let Some(m) = &msg
            && !broken
            && let Err(e) = streams.write(m)
        {
            // A full disk: say it once, keep the run going (a recording never stops a task).
            broken = true;
            let _ = failed.send(format!(
                "session {}: writing failed ({e}); the rest of the run is not recorded",
                dir.display()
            ));
        }
        if last_sync.elapsed() >= SYNC_EVERY {
            if !broken && let Err(e) = streams.sync() {
                broken = true;
                let _ = failed.send(format!("session {}: {e}", dir.display()));
            }
            last_sync = Instant::now();
        }
    }
}

/// The frame encoder thread: PNGs under temporary names, renamed when whole, then the line;
/// the colour PNG to the MCAP file too when it is written.
fn frame_loop(
    dir: PathBuf,
    format: RecordFormat,
    rx: Receiver<(f64, usize, Arc<Frame>)>,
    lines: Sender<Msg>,
    failed: Sender<String>,
) {
    let frames = dir.join("frames");
    let mut wrote_meta = false;
    while let Ok((t, i, f)) = rx.recv() {
        if format.mcap() {
            use crate::camera::image_file::{PngData, png_bytes};
            match png_bytes((f.width, f.height), PngData::Rgb8(&f.rgb), true) {
                Ok(png) => {
                    let _ = lines.send(Msg::Image(t, png));
                }
                Err(e) => {
                    let _ = failed.send(format!("session frame {i}: {e}"));
                }
            }
        }
        if !format.folder() {
            continue;
        }
        let rgb = format!("frame_{i:05}_rgb.png");
        let depth = format!("frame_{i:05}_depth.png");
        let r = (|| -> Result<(), crate::camera::CameraError> {
            if !wrote_meta {
                crate::camera::replay::write_meta(&frames, &f.intrinsics, f.depth_scale, None)?;
                wrote_meta = true;
            }
            crate::camera::replay::save_frame_pngs(&frames, &rgb, &depth, &f)
        })();
        match r {
            Ok(()) => {
                let _ = lines.send(Msg::Frame(FrameRec {
                    t,
                    i,
                    rgb: format!("frames/{rgb}"),
                    depth: format!("frames/{depth}"),
                }));
            }
            Err(e) => {
                let _ = failed.send(format!("session frame {i}: {e}"));
            }
        }
    }
}

/// Records one run into a session folder.
pub struct Recorder {
    dir: PathBuf,
    manifest: Manifest,
    tx: Option<Sender<Msg>>,
    frames_tx: Option<SyncSender<(f64, usize, Arc<Frame>)>>,
    writer: Option<std::thread::JoinHandle<()>>,
    framer: Option<std::thread::JoinHandle<()>>,
    failures: Receiver<String>,
    /// The first failure the writer threads reported (the manifest's `end` says it).
    first_failure: Option<String>,
    /// Station time of the last state written (s).
    last_t: f64,
    /// Seconds between recorded frames (infinite: none).
    frame_period: f64,
    /// The station time and number of the last frame recorded.
    last_frame: Option<(f64, u64)>,
    frames: usize,
    /// Frames dropped because the encoder was behind.
    pub dropped_frames: u64,
    scripts: HashSet<(PathBuf, String)>,
    finished: bool,
}

/// Why a session folder cannot be used.
fn refuse(dir: &Path, why: impl std::fmt::Display) -> SessionError {
    SessionError::File {
        path: format!("--record {}", dir.display()),
        message: why.to_string(),
    }
}

impl Recorder {
    /// Starts a session in `dir` (made if missing; one that already holds a session is
    /// refused), copying the config files the run loaded (`configs`: path in the session,
    /// file) and writing the manifest; `model` is the arm drawn in `session.mcap`.
    pub fn create(
        dir: &Path,
        manifest: Manifest,
        configs: &[(String, PathBuf)],
        model: Arc<crate::kin::RobotModel>,
    ) -> Result<Recorder, SessionError> {
        if dir.join("manifest.json").exists() {
            return Err(refuse(
                dir,
                "already holds a session (manifest.json); give a new folder, or none for data/sessions/<time>",
            ));
        }
        if manifest.record_format.folder() {
            std::fs::create_dir_all(dir.join("frames")).map_err(|e| refuse(dir, e))?;
        }
        std::fs::create_dir_all(dir.join("scripts")).map_err(|e| refuse(dir, e))?;
        for (rel, file) in configs {
            let to = dir.join(rel);
            if let Some(p) = to.parent() {
                std::fs::create_dir_all(p).map_err(|e| refuse(dir, e))?;
            }
            std::fs::copy(file, &to)
                .map_err(|e| refuse(dir, format!("copying {}: {e}", file.display())))?;
        }
        let text = serde_json::to_string_pretty(&manifest).map_err(|e| refuse(dir, e))?;
        crate::fsutil::write_atomic(&dir.join("manifest.json"), text.as_bytes())
            .map_err(|e| refuse(dir, e))?;
        let format = manifest.record_format;
        let streams = Outputs {
            folder: match format.folder() {
                true => Some(Streams::open(dir).map_err(|e| refuse(dir, e))?),
                false => None,
            },
            mcap: match format.mcap() {
                true => {
                    let clock = Clock {
                        start: super::utc_seconds(&manifest.started).unwrap_or(0) as f64,
                    };
                    Some(McapSink::create(&dir.join(SESSION_MCAP), model, clock)?)
                }
                false => None,
            },
        };
        let (tx, rx) = std::sync::mpsc::channel();
        let (ftx, frx) = std::sync::mpsc::sync_channel(FRAME_QUEUE);
        let (fail_tx, failures) = std::sync::mpsc::channel();
        let writer = {
            let (to, fail) = (dir.to_path_buf(), fail_tx.clone());
            std::thread::Builder::new()
                .name("armlab-session".into())
                .spawn(move || write_loop(to, streams, rx, fail))
                .map_err(|e| refuse(dir, e))?
        };
        let framer = {
            let (to, lines) = (dir.to_path_buf(), tx.clone());
            std::thread::Builder::new()
                .name("armlab-frames".into())
                .spawn(move || frame_loop(to, format, frx, lines, fail_tx))
                .map_err(|e| refuse(dir, e))?
        };
        let fps = manifest.record_fps;
        Ok(Recorder {
            dir: dir.to_path_buf(),
            manifest,
            tx: Some(tx),
            frames_tx: Some(ftx),
            writer: Some(writer),
            framer: Some(framer),
            failures,
            first_failure: None,
            last_t: 0.0,
            frame_period: if fps > 0.0 { 1.0 / fps } else { f64::INFINITY },
            last_frame: None,
            frames: 0,
            dropped_frames: 0,
            scripts: HashSet::new(),
            finished: false,
        })
    }

    /// The session folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Frames a second it records (0: none).
    pub fn fps(&self) -> f64 {
        self.manifest.record_fps
    }

    fn send(&self, m: Msg) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(m);
        }
    }

    /// What went wrong on the writer threads since the last call, for the log.
    pub fn take_failures(&mut self) -> Vec<String> {
        let new: Vec<String> = self.failures.try_iter().collect();
        if self.first_failure.is_none() {
            self.first_failure = new.first().cloned();
        }
        new
    }

    /// The first write that failed, if one did.
    pub fn failure(&mut self) -> Option<String> {
        let _ = self.take_failures();
        self.first_failure.clone()
    }

    /// Saves the versions of `files` (script version `generation`) not saved yet.
    pub fn scripts(&mut self, t: f64, generation: u64, files: &[PathBuf]) {
        let root = crate::config::root::root().dir.clone();
        for f in files {
            let Ok(bytes) = std::fs::read(f) else {
                continue;
            };
            let sha = crate::provenance::sha256_hex(&bytes);
            if !self.scripts.insert((f.clone(), sha.clone())) {
                continue;
            }
            let rel = f
                .strip_prefix(&root)
                .map(Path::to_path_buf)
                .unwrap_or_else(|_| PathBuf::from(f.file_name().unwrap_or_default()));
            let saved = Path::new("scripts")
                .join(format!("v{generation}"))
                .join(&rel);
            let to = self.dir.join(&saved);
            let ok = to
                .parent()
                .is_none_or(|p| std::fs::create_dir_all(p).is_ok())
                && crate::fsutil::write_atomic(&to, &bytes).is_ok();
            if ok {
                self.send(Msg::Script(ScriptRec {
                    t,
                    generation,
                    file: f.display().to_string(),
                    sha256: sha,
                    saved: saved.display().to_string(),
                }));
            }
        }
    }

    /// Writes what the station's observer saw this tick (events the runtime notes itself
    /// included).
    pub fn write(&mut self, records: &[Record]) {
        for r in records {
            if let Record::State(st) = r {
                self.last_t = st.t;
            }
            self.send(Msg::Record(r.clone()));
        }
    }

    /// Hands the newest frame to the encoder when one is due (never waits for it).
    pub fn frame(&mut self, s: &Station) {
        let Some(v) = s.vision() else {
            return;
        };
        let Some(f) = v.newest_frame() else {
            return;
        };
        let due = match self.last_frame {
            None => true,
            Some((t, seq)) => seq != f.seq && f.timestamp >= t + self.frame_period * (1.0 - 1e-9),
        };
        if !due || !self.frame_period.is_finite() {
            return;
        }
        let Some(ftx) = &self.frames_tx else {
            return;
        };
        match ftx.try_send((f.timestamp, self.frames, f.clone())) {
            Ok(()) => self.frames += 1,
            Err(TrySendError::Full(_)) => self.dropped_frames += 1,
            Err(TrySendError::Disconnected(_)) => {}
        }
        // A dropped frame is not retried: the next one comes a period later.
        self.last_frame = Some((f.timestamp, f.seq));
    }

    /// Ends the session: the encoder finishes its frames, the streams are made durable and the
    /// manifest gets its `end`.
    pub fn finish(&mut self, t: f64, status: &str) {
        if self.finished {
            return;
        }
        self.finished = true;
        // The encoder first: its last lines go through the writer.
        self.frames_tx = None;
        if let Some(h) = self.framer.take() {
            let _ = h.join();
        }
        let mut m = self.manifest.clone();
        m.end = Some(End {
            t,
            status: status.to_string(),
            ended: utc_now(),
            frames: self.frames,
            dropped_frames: self.dropped_frames,
            error: self.failure(),
        });
        self.send(Msg::End(Box::new(m)));
        self.tx = None;
        if let Some(h) = self.writer.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        let t = self.last_t;
        self.finish(t, "ended without a status (armlab left)");
    }
}

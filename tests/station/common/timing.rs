//! Each test's wall time, for the list of the slowest that CI prints at its end: stable libtest
//! reports no times, but it runs every test on a thread of its own, named after the test. The
//! first helper of `common` a test calls stamps its thread; when the thread ends, the time since
//! the thread started (the kernel's start time of the thread, so the part before the first call
//! counts too) is appended to [`times_file`] as `seconds<TAB>test`. Tests that never call a
//! helper are not listed; the slow ones all do (they run the binary or assemble a station).

use std::io::Write;
use std::path::PathBuf;
use std::sync::OnceLock;

/// `target/tmp/test-times-BINARY.tsv` (`station`, `realsense`): this run's times, emptied when
/// the test binary stamps its first test.
pub fn times_file() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(concat!(
        "test-times-",
        env!("CARGO_CRATE_NAME"),
        ".tsv"
    ))
}

/// A test thread's stamp; written out when its thread ends.
struct Stamp {
    test: String,
    started_s: f64,
}

impl Drop for Stamp {
    fn drop(&mut self) {
        let Some(now) = uptime_s() else { return };
        let line = format!("{:.1}\t{}\n", now - self.started_s, self.test);
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(times_file())
        {
            // One short write with O_APPEND: lines of tests ending together do not mix.
            let _ = f.write_all(line.as_bytes());
        }
    }
}

thread_local! {
    static STAMP: Option<Stamp> = new_stamp();
}

fn new_stamp() -> Option<Stamp> {
    static EMPTIED: OnceLock<()> = OnceLock::new();
    EMPTIED.get_or_init(|| {
        let _ = std::fs::write(times_file(), "");
    });
    let name = std::thread::current().name()?.to_string();
    if name == "main" {
        return None;
    }
    Some(Stamp {
        test: name,
        started_s: thread_start_s()?,
    })
}

/// Stamps the calling test's thread (once; later calls cost a lookup).
pub fn stamp() {
    STAMP.with(|_| {});
}

/// Seconds since boot, from /proc/uptime (10 ms steps).
fn uptime_s() -> Option<f64> {
    std::fs::read_to_string("/proc/uptime")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// When the calling thread started, in seconds since boot: field 22 of /proc/thread-self/stat
/// in clock ticks (the fields after the parenthesised name, which may hold spaces).
fn thread_start_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    let after_name = &stat[stat.rfind(')')? + 1..];
    // Field 3 (state) is the first after the name: field 22 is the 20th from there.
    let ticks: f64 = after_name.split_whitespace().nth(19)?.parse().ok()?;
    // SAFETY: sysconf only reads a configuration value.
    let per_s = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    (per_s > 0).then(|| ticks / per_s as f64)
}

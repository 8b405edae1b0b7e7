//! The `armlab` binary: parses the command line and hands over to the library.

use clap::Parser;
use std::io::Write;

fn main() {
    let cli = armlab::cli::Cli::parse_from(armlab::cli::normalize_args(std::env::args_os()));
    let code = match armlab::cli::run(cli) {
        Ok(code) => code,
        Err(e) => match e.downcast_ref::<armlab::cli::EndedBy>() {
            Some(armlab::cli::EndedBy(code)) => *code,
            None => {
                eprintln!("armlab: {e:#}");
                1
            }
        },
    };
    end(code)
}

/// Ends the process once everything of ours is done (the arm stopped, files written and synced,
/// the camera closed): our output flushed, then `_exit`. Not `exit`: the C++ libraries' static
/// destructors would then race threads those libraries keep (librealsense's playback device
/// runs its end-of-file `stop_internal` on a thread of its own, which logs into a logger exit
/// had already destroyed: a SIGSEGV after "task finished" on 2 of 5 runs of a `.bag`).
fn end(code: i32) -> ! {
    let _ = std::io::stdout().flush();
    let _ = std::io::stderr().flush();
    // SAFETY: _exit ends the process; nothing after it runs.
    unsafe { libc::_exit(code) }
}

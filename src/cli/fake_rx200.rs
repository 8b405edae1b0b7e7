//! `armlab fake-rx200`: a fake RX200 servo bus behind a pseudo-terminal, driven by the driver
//! (`--arm rx200://PATH`) or ROBOTIS's own SDK, with faults injected by lines on stdin.

use crate::arm::dynamixel::table::hw;
use crate::arm::rx200::{FakeFault, FakeRx200};
use crate::kin::load::load_robot;
use anyhow::Context;
use clap::Args;
use std::io::BufRead;
use std::path::PathBuf;
use std::sync::Arc;

/// `armlab fake-rx200`.
#[derive(Debug, Args)]
pub struct FakeRx200Args {
    /// Where to link the pseudo-terminal's device (what `--arm rx200://PATH` opens); without
    /// it the /dev/pts name is printed.
    #[arg(long)]
    pub pty: Option<PathBuf>,
    /// Robot config (its [servos] say which servos answer).
    #[arg(long, default_value = "rx200")]
    pub robot: String,
    /// The named pose the servos stand in at power-on.
    #[arg(long, default_value = "sleep")]
    pub start: String,
}

/// What stdin may say, one per line.
pub const COMMANDS: &str = "overload ID | overheat ID | voltage ID | silent ID | answer ID | nonsense ID | cut | mend | slip TICKS | hand ID TICKS | garbage N";

/// Parses one control line.
pub fn parse_command(line: &str) -> anyhow::Result<FakeFault> {
    let w: Vec<&str> = line.split_whitespace().collect();
    let num = |i: usize| -> anyhow::Result<i64> {
        w.get(i)
            .ok_or_else(|| anyhow::anyhow!("{line:?}: a number is missing"))?
            .parse::<i64>()
            .map_err(|_| anyhow::anyhow!("{line:?}: {:?} is not a number", w[i]))
    };
    let id = |i: usize| -> anyhow::Result<u8> {
        let v = num(i)?;
        u8::try_from(v).map_err(|_| anyhow::anyhow!("{line:?}: ID {v} is not 0..=255"))
    };
    Ok(match w.first().copied() {
        Some("overload") => FakeFault::Hardware {
            id: id(1)?,
            bits: hw::OVERLOAD,
        },
        Some("overheat") => FakeFault::Hardware {
            id: id(1)?,
            bits: hw::OVERHEAT,
        },
        Some("voltage") => FakeFault::Hardware {
            id: id(1)?,
            bits: hw::VOLTAGE,
        },
        Some("silent") => FakeFault::Silent(id(1)?),
        Some("answer") => FakeFault::Answer(id(1)?),
        Some("nonsense") => FakeFault::Nonsense(id(1)?),
        Some("cut") => FakeFault::Cut(true),
        Some("mend") => FakeFault::Cut(false),
        Some("slip") => FakeFault::ShadowSlip(num(1)?.clamp(-4096, 4096) as i32),
        Some("hand") => FakeFault::Hand {
            id: id(1)?,
            ticks: num(2)?.clamp(0, 4095) as i32,
        },
        Some("garbage") => {
            let n = num(1)?.clamp(0, 65536) as usize;
            FakeFault::Garbage((0..n).map(|i| (i * 37 % 251) as u8 ^ 0xFF).collect())
        }
        _ => return Err(anyhow::anyhow!("{line:?}: say {COMMANDS}")),
    })
}

/// Runs the fake until stdin closes (or forever, when stdin is not a pipe).
pub fn run(a: FakeRx200Args) -> anyhow::Result<i32> {
    // Before any thread starts: they inherit the blocked signals.
    end_on_signals(a.pty.clone())?;
    let model = Arc::new(load_robot(&a.robot)?);
    let start = model
        .pose(&a.start)
        .with_context(|| format!("--start {}: {} has no such pose", a.start, model.name()))?;
    let fake = FakeRx200::start_pty(model, &start, a.pty.as_deref()).map_err(anyhow::Error::msg)?;
    println!(
        "fake RX200 servo bus on {}; arm address {}",
        fake.path().display(),
        fake.url()
    );
    println!(
        "faults on stdin: {COMMANDS}; a fault stays for every connection until this fake exits (start it again for a clean bus)"
    );
    let stdin = std::io::stdin();
    let mut any = false;
    for line in stdin.lock().lines() {
        let Ok(line) = line else { break };
        any = true;
        if line.trim().is_empty() {
            continue;
        }
        match parse_command(&line) {
            Ok(f) => {
                fake.inject(f);
                println!(
                    "ok {} (it stays for the next connections too, until this fake exits)",
                    line.trim()
                );
            }
            Err(e) => println!("error {e}"),
        }
    }
    if !any {
        // No stdin (a terminal closed, /dev/null): serve until killed.
        loop {
            std::thread::sleep(std::time::Duration::from_secs(3600));
        }
    }
    Ok(0)
}

/// SIGINT, SIGTERM and SIGHUP end the fake with its pty link removed (left behind, the next
/// run would open a dead link): the signals are blocked in every thread and one thread waits
/// for them, so nothing runs in signal context.
fn end_on_signals(link: Option<PathBuf>) -> anyhow::Result<()> {
    // SAFETY: the set is initialised by sigemptyset before use; blocking signals in this
    // thread (the only one yet) and waiting for them in another are what sigwait is for.
    let set = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, sig);
        }
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
            anyhow::bail!("cannot block the signals the fake ends on");
        }
        set
    };
    std::thread::Builder::new()
        .name("fake-rx200 signals".into())
        .spawn(move || {
            let mut sig: libc::c_int = 0;
            // SAFETY: `set` is a valid, initialised signal set; `sig` is a valid out pointer.
            if unsafe { libc::sigwait(&set, &mut sig) } != 0 {
                return;
            }
            if let Some(l) = &link
                && std::fs::symlink_metadata(l).is_ok_and(|m| m.file_type().is_symlink())
            {
                let _ = std::fs::remove_file(l);
            }
            std::process::exit(128 + sig);
        })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_parse_and_refuse() {
        assert_eq!(
            parse_command("overload 4").ok(),
            Some(FakeFault::Hardware {
                id: 4,
                bits: hw::OVERLOAD
            })
        );
        assert_eq!(
            parse_command("hand 1 99999").ok(),
            Some(FakeFault::Hand { id: 1, ticks: 4095 })
        );
        for bad in ["", "overload", "overload x", "silent 300", "fly 1"] {
            let e = parse_command(bad).unwrap_err().to_string();
            assert!(e.contains(&format!("{bad:?}")), "{e}");
        }
    }
}

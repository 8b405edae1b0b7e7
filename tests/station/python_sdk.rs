//! UFACTORY's own Python SDK drives `armlab fake-lite6` (CI installs `xarm-python-sdk`). The SDK
//! always uses the controller's fixed ports (502 and 30002/30003), so this needs root; without
//! Python, the SDK or root it says SKIPPED.

use crate::common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn have_sdk() -> bool {
    Command::new("python3")
        .args(["-c", "import xarm.wrapper"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

#[test]
fn python_sdk_drives_the_fake() {
    if !have_sdk() || !is_root() {
        eprintln!(
            "SKIPPED: needs python3 with xarm-python-sdk, and root for port 502 (CI has both)"
        );
        return;
    }
    let fake = common::bin::armlab()
        .args(["fake-lite6"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    // Wait until it listens.
    let t0 = Instant::now();
    while std::net::TcpStream::connect("127.0.0.1:502").is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the fake did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/sdk_drive.py");
    let out = Command::new("timeout")
        .args(["60", "python3", script])
        .output()
        .unwrap();
    fake.kill();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("SDK drive: all ok"), "{stdout}");
}

fn have_dynamixel_sdk() -> bool {
    Command::new("python3")
        .args(["-c", "import dynamixel_sdk"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// ROBOTIS's own Python SDK (dynamixel-sdk, CI installs it) drives `armlab fake-rx200` through
/// its pseudo-terminal: ping with model numbers, broadcast ping, torque, goals, a refused goal
/// beyond the limits, sync write, sync read, the shadow's Secondary ID, bulk read.
#[test]
fn dynamixel_sdk_drives_the_fake_rx200() {
    if !have_dynamixel_sdk() {
        eprintln!("SKIPPED: needs python3 with dynamixel-sdk (CI installs it)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("ttyRX200");
    let fake = common::bin::armlab()
        .args(["fake-rx200", "--pty"])
        .arg(&link)
        .current_dir(dir.path())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let t0 = Instant::now();
    while !link.exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the fake did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/dxl_sdk_drive.py"
    );
    let out = Command::new("timeout")
        .args(["60", "python3", script])
        .arg(&link)
        .output()
        .unwrap();
    fake.kill();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("DXL SDK drive: all ok"), "{stdout}");
}

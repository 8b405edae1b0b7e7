//! The RealSense backend with no camera connected (built with `--features realsense`).
#![cfg(feature = "realsense")]

use std::time::{Duration, Instant};

#[test]
fn no_device_is_reported_cleanly_and_quickly() {
    let t0 = Instant::now();
    let r = armlab::camera::realsense::RealSenseCamera::open();
    let took = t0.elapsed();
    match r {
        Err(armlab::camera::CameraError::NoDevice(msg)) => {
            assert!(msg.contains("no RealSense"), "{msg}")
        }
        Err(other) => panic!("expected 'no device', got {other}"),
        Ok(_) => eprintln!("a RealSense is connected: nothing to check here"),
    }
    assert!(took < Duration::from_secs(1), "took {took:?}");
}

//! Heavy work a script asks for — a rendered frame, a checkerboard corner search, block
//! detection — runs off the station's lock: while the task waits for it, another thread (the
//! dashboard, the attach server) can take the station and sees the task waiting. Before, the
//! work ran inside the API call with the station held, so no such moment existed.

use crate::common;

use armlab::runtime::TaskStatus;
use armlab::runtime::station::Wait;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

#[test]
fn the_station_is_free_while_frames_corner_searches_and_detections_run() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("heavy.lua");
    std::fs::write(
        &script,
        r#"
assert(calib.from_tags())
for _ = 1, 3 do assert(vision.blocks()) end
local mount = assert(world.hold_checkerboard({ cols = 9, rows = 6, square = 25 }))
-- The board's centre at (220, 0): the jaws hold its tab, `mount` mm out along the tool's x.
assert(arm.move_to({ x = 220 - mount[1], y = 0, z = 300 + mount[3], roll = math.pi, pitch = 0, yaw = 0 }))
for _ = 1, 3 do
  local ok, n = calib.checkerboard({ cols = 9, rows = 6, square = 25 })
  assert(ok, n)
end
log.info("views " .. calib.views())
"#,
    )
    .unwrap();
    let (mut rt, _world) = common::sim_station(
        &script,
        dir.path(),
        Vec::new(),
        armlab::sim::noise::NoiseModel::OFF,
        1,
        &[],
    );
    let probe = rt.probe();
    let done = Arc::new(AtomicBool::new(false));
    // What a second thread saw while holding the station: (waits on a running job, waits on a
    // frame still being made).
    let seen = Arc::new(Mutex::new((0u32, 0u32)));
    let watcher = {
        let (done, seen) = (done.clone(), seen.clone());
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                let (wait, job_done) = probe.waiting();
                let mut seen = seen.lock().unwrap();
                match wait {
                    Some(Wait::Job) if !job_done => seen.0 += 1,
                    Some(Wait::Camera) => seen.1 += 1,
                    _ => {}
                }
                drop(seen);
                std::thread::sleep(std::time::Duration::from_micros(200));
            }
        })
    };
    rt.start();
    let status = rt.run_until_done(600.0, |_| {});
    done.store(true, Ordering::Relaxed);
    watcher.join().unwrap();
    let log = common::log_of(&rt);
    assert_eq!(status, TaskStatus::Finished, "{log}");
    assert!(log.contains("views 3"), "{log}");
    let (jobs, frames) = *seen.lock().unwrap();
    eprintln!("the station was taken {jobs} times during a job, {frames} times during a frame");
    assert!(jobs > 0, "never free while a job ran");
    assert!(frames > 0, "never free while a frame was made");
}

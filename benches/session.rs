//! What recording a session (`--record`) costs the runtime loop: one second of station time
//! (100 ticks) of a task that moves the arm back and forth and takes a camera frame at 2 or 30
//! frames a second, without and with the recorder (state every tick, status, log, commands,
//! the frames at the same rate encoded on the recorder's own thread). The camera hands out a
//! prepared 1280×720 frame, so the numbers are the runtime's and the recorder's, not a
//! renderer's. Reported per tick. And what the live Foxglove view (`--foxglove`) costs the
//! same loop on the real clock: off, serving with no client, and with a client subscribed to
//! every channel (camera JPEG, depth and point cloud at 10 fps included), as CPU per tick of
//! the loop's thread and of the process, and the ticks' lateness against the 10 ms schedule.

use armlab::arm::sim::SimArm;
use armlab::camera::model::Intrinsics;
use armlab::camera::{Camera, CameraError, Frame};
use armlab::kin::load::load_robot;
use armlab::runtime::{Pace, Runtime, RuntimeOptions};
use armlab::session::recorder::Recorder;
use armlab::session::{FORMAT, JointInfo, Manifest};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A camera that hands out one prepared frame (a noisy gradient: PNG has real work).
struct Prepared {
    frame: Frame,
    seq: u64,
}

impl Prepared {
    fn new(k: Intrinsics) -> Prepared {
        let (w, h) = (k.width as usize, k.height as usize);
        let mut state = 12345u32;
        let mut noise = || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            (state >> 24) as u8 & 7
        };
        let mut rgb = Vec::with_capacity(w * h * 3);
        let mut depth = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                rgb.extend([
                    (x / 5) as u8 + noise(),
                    (y / 3) as u8 + noise(),
                    90 + noise(),
                ]);
                depth.push(3000 + (x + y) as u16 + noise() as u16);
            }
        }
        Prepared {
            frame: Frame {
                width: w,
                height: h,
                rgb,
                depth,
                depth_scale: 0.25,
                intrinsics: k,
                timestamp: 0.0,
                seq: 0,
            },
            seq: 0,
        }
    }
}

impl Camera for Prepared {
    fn describe(&self) -> String {
        "prepared frame".into()
    }
    fn intrinsics(&self) -> Intrinsics {
        self.frame.intrinsics
    }
    fn frame(&mut self, now: f64) -> Result<Frame, CameraError> {
        self.seq += 1;
        let mut f = self.frame.clone();
        f.timestamp = now;
        f.seq = self.seq;
        Ok(f)
    }
}

/// The task: the base swinging (a short move at a time), a frame every 1/fps s of station
/// time.
fn script(fps: f64) -> String {
    format!(
        r#"local every = {every}
local next_frame = {first}
while true do
  local t = time.now()
  -- A short move each time round: the arm is always moving and commanded.
  arm.move_j({{0.4 * math.sin(t), 0.1, 0.2, 0, 0.3, 0}}, {{speed = 1.0}})
  if t >= next_frame then
    cam.frame()
    next_frame = t + every
  end
end
"#,
        every = if fps > 0.0 { 1.0 / fps } else { 1e9 },
        first = if fps > 0.0 { 0.0 } else { 1e9 }
    )
}

fn station(dir: &std::path::Path, fps: f64, pace: Pace) -> Runtime {
    let path = dir.join("bench.lua");
    std::fs::write(&path, script(fps)).expect("write script");
    let model = Arc::new(load_robot("lite6").expect("lite6"));
    let home = model.pose("home").expect("home");
    let mut opts = RuntimeOptions::new(&path);
    opts.watch = false;
    opts.data_dir = dir.to_path_buf();
    opts.pace = pace;
    let mut rt =
        Runtime::new(opts, Box::new(SimArm::new(model.clone(), home)), model).expect("load");
    let w = armlab::config::workcell::load_workcell("workcell").expect("workcell");
    rt.attach_camera(Box::new(Prepared::new(w.intrinsics)), w)
        .expect("camera");
    rt
}

fn recorder(dir: &std::path::Path, fps: f64) -> Recorder {
    let model = load_robot("lite6").expect("lite6");
    let manifest = Manifest {
        format: FORMAT,
        started: armlab::session::utc_now(),
        provenance: armlab::provenance::Stamp::code(),
        command: vec!["bench".into()],
        script: "bench.lua".into(),
        joints: model
            .joint_names()
            .iter()
            .zip(model.limits())
            .map(|(n, l)| JointInfo {
                name: n.clone(),
                min: l.min,
                max: l.max,
                speed: l.speed,
            })
            .collect(),
        tick: 0.01,
        record_fps: fps,
        robot_file: "config/arm/lite6.toml".into(),
        end: None,
        record_format: Default::default(),
    };
    Recorder::create(dir, manifest, &[], Arc::new(model)).expect("session")
}

/// Time for `ticks` ticks of station time.
fn run_ticks(rt: &mut Runtime, ticks: u64) -> Duration {
    let end = rt.now() + ticks as f64 * 0.01 - 1e-9;
    let t0 = Instant::now();
    while rt.now() < end {
        rt.step();
    }
    t0.elapsed()
}

/// CPU time (user + system) of this thread (`RUSAGE_THREAD`) or the whole process.
fn cpu(thread: bool) -> Duration {
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    let who = if thread {
        libc::RUSAGE_THREAD
    } else {
        libc::RUSAGE_SELF
    };
    // SAFETY: getrusage writes into the struct it is given.
    unsafe { libc::getrusage(who, &mut u) };
    let t = |v: libc::timeval| Duration::new(v.tv_sec as u64, v.tv_usec as u32 * 1000);
    t(u.ru_utime) + t(u.ru_stime)
}

/// A group of real-clock cases of `ticks` ticks each: few samples (each takes real seconds).
fn real_time_group<'a>(
    c: &'a mut Criterion,
    name: &str,
    ticks: u64,
) -> criterion::BenchmarkGroup<'a, criterion::measurement::WallTime> {
    let mut g = c.benchmark_group(name);
    g.throughput(Throughput::Elements(ticks));
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(5));
    g
}

/// Benches `name` as the CPU time (this thread's, or the process's) of `ticks` ticks of `rt`.
fn cpu_per_ticks(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    rt: &mut Runtime,
    thread: bool,
    ticks: u64,
) {
    g.bench_function(name, |b| {
        b.iter_custom(|iters| {
            (0..iters)
                .map(|_| {
                    let c0 = cpu(thread);
                    run_ticks(rt, ticks);
                    cpu(thread) - c0
                })
                .sum()
        })
    });
}

/// The station's case: the real clock (`--speed 1`), where a tick is 10 ms of wall time. The
/// "time" reported is CPU time per tick: the runtime loop's own thread (what recording adds to
/// the loop), and the whole process (the encoder's thread included).
fn real_time(c: &mut Criterion) {
    const TICKS: u64 = 50;
    for (group, thread) in [
        ("session_real_time_loop_cpu", true),
        ("session_real_time_process_cpu", false),
    ] {
        let mut g = real_time_group(c, group, TICKS);
        for fps in [2.0, 30.0] {
            for record in [false, true] {
                let name = format!(
                    "{}_frames_{fps}fps",
                    if record { "recording" } else { "not_recording" }
                );
                let dir = tempfile::tempdir().expect("temp dir");
                let mut rt = station(dir.path(), fps, Pace::Real(1.0));
                if record {
                    rt.record(recorder(&dir.path().join("session"), fps));
                }
                rt.start();
                run_ticks(&mut rt, 20);
                cpu_per_ticks(&mut g, &name, &mut rt, thread, TICKS);
            }
        }
        g.finish();
    }
}

/// A Foxglove client on a thread of its own: subscribes to every channel the view advertises
/// and reads everything it is sent until the view closes; the bytes it got.
fn foxglove_client(addr: std::net::SocketAddr) -> Arc<std::sync::atomic::AtomicU64> {
    use std::sync::atomic::Ordering;
    use tungstenite::client::IntoClientRequest as _;
    let got = Arc::new(std::sync::atomic::AtomicU64::new(0));
    let bytes = got.clone();
    let mut req = format!("ws://{addr}")
        .into_client_request()
        .expect("request");
    req.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.sdk.v1".parse().expect("header"),
    );
    let (mut ws, _) = tungstenite::connect(req).expect("the view accepts a client");
    std::thread::spawn(move || {
        let mut next = 0u32;
        while let Ok(m) = ws.read() {
            bytes.fetch_add(m.len() as u64, Ordering::Relaxed);
            let tungstenite::Message::Text(text) = m else {
                continue;
            };
            let v: serde_json::Value = serde_json::from_str(text.as_str()).unwrap_or_default();
            if v["op"] != "advertise" {
                continue;
            }
            let subs: Vec<serde_json::Value> = v["channels"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|ch| {
                    next += 1;
                    serde_json::json!({"id": next, "channelId": ch["id"]})
                })
                .collect();
            let msg = serde_json::json!({"op": "subscribe", "subscriptions": subs});
            if ws
                .send(tungstenite::Message::text(msg.to_string()))
                .is_err()
            {
                break;
            }
        }
    });
    got
}

/// How late (ms) `ticks` ticks come against a 10 ms schedule: median, 99th percentile, worst.
/// The schedule's origin is the one that puts the earliest tick exactly on time (the runtime's
/// own origin is older than this measurement).
fn lateness(rt: &mut Runtime, ticks: usize) -> [f64; 3] {
    // Caught up first: after a measurement the runtime is behind its schedule and its next
    // ticks come at once, which would count as early ones and make the rest look late.
    for _ in 0..1000 {
        let t = Instant::now();
        rt.step();
        if t.elapsed() >= Duration::from_millis(5) {
            break;
        }
    }
    let t0 = Instant::now();
    let ahead: Vec<f64> = (0..ticks)
        .map(|i| {
            rt.step();
            (t0.elapsed().as_secs_f64() - 0.01 * i as f64) * 1e3
        })
        .collect();
    let origin = ahead.iter().copied().fold(f64::INFINITY, f64::min);
    let mut late: Vec<f64> = ahead.iter().map(|a| a - origin).collect();
    late.sort_by(f64::total_cmp);
    [late[ticks / 2], late[ticks * 99 / 100], late[ticks - 1]]
}

/// The live view on the real clock, with a camera task at 30 fps.
fn live_view(c: &mut Criterion) {
    const TICKS: u64 = 50;
    for (group, thread) in [
        ("live_view_loop_cpu", true),
        ("live_view_process_cpu", false),
    ] {
        let mut g = real_time_group(c, group, TICKS);
        // The first case takes no frames: the loop's baseline without a camera to serve.
        for case in [
            "off_no_frames",
            "off",
            "serving_no_client",
            "one_client_all_channels",
        ] {
            let dir = tempfile::tempdir().expect("temp dir");
            let fps = if case == "off_no_frames" { 0.0 } else { 30.0 };
            let mut rt = station(dir.path(), fps, Pace::Real(1.0));
            let mut received = None;
            if !case.starts_with("off") {
                let any_port = "127.0.0.1:0".parse().expect("address");
                let at = rt.serve_foxglove(any_port).expect("the view starts");
                if case == "one_client_all_channels" {
                    received = Some(foxglove_client(at));
                }
            }
            rt.start();
            run_ticks(&mut rt, 50);
            cpu_per_ticks(&mut g, case, &mut rt, thread, TICKS);
            if thread {
                let [p50, p99, max] = lateness(&mut rt, 500);
                let got = received.map_or(0, |b| b.load(std::sync::atomic::Ordering::Relaxed));
                println!(
                    "live_view {case}: tick lateness over 500 ticks p50 {p50:.2} ms, p99 {p99:.2} ms, worst {max:.2} ms; the client got {:.1} MB",
                    got as f64 / 1e6
                );
            }
        }
        g.finish();
    }
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("session");
    const TICKS: u64 = 100;
    g.throughput(Throughput::Elements(TICKS));
    // 0: no frames at all, the recorder's own per-tick cost.
    for fps in [0.0, 2.0, 30.0] {
        for record in [false, true] {
            let name = format!(
                "{}_frames_{fps}fps",
                if record { "recording" } else { "not_recording" }
            );
            let dir = tempfile::tempdir().expect("temp dir");
            let mut rt = station(dir.path(), fps, Pace::Max);
            if record {
                rt.record(recorder(&dir.path().join("session"), fps));
            }
            rt.start();
            // Past the task's start and the camera's first frame.
            run_ticks(&mut rt, 50);
            g.bench_function(&name, |b| {
                b.iter_custom(|iters| (0..iters).map(|_| run_ticks(&mut rt, TICKS)).sum())
            });
            drop(rt);
        }
    }
    g.finish();
    real_time(c);
    live_view(c);
    // What the encoder thread spends on one frame (the CPU it takes beside the loop).
    let dir = tempfile::tempdir().expect("temp dir");
    let w = armlab::config::workcell::load_workcell("workcell").expect("workcell");
    let mut cam = Prepared::new(w.intrinsics);
    let f = cam.frame(0.0).expect("frame");
    c.bench_function("session/encode_rgb_only", |b| {
        b.iter(|| {
            armlab::camera::replay::save_rgb_png(&dir.path().join("x.png"), &f.rgb, f.height)
                .expect("write")
        })
    });
    c.bench_function("session/encode_depth_only", |b| {
        b.iter(|| {
            armlab::camera::replay::save_depth_png(&dir.path().join("y.png"), &f.depth, f.height)
                .expect("write")
        })
    });
    c.bench_function("session/encode_one_frame_1280x720_png", |b| {
        b.iter(|| {
            armlab::camera::replay::save_frame_pngs(dir.path(), "c.png", "d.png", &f)
                .expect("write")
        })
    });
}

criterion_group! {
    name = session;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6))
        .sample_size(20);
    targets = benches
}
criterion_main!(session);

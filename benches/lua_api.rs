//! Cost of one Lua → Rust API call: `kin.fk` (builds a pose and a 4×4 table) and `time.now`
//! (the bare crossing), each called 1000 times from a Lua loop per iteration. Each iteration
//! also starts a task and resumes it on the Lua thread (two thread hand-offs):
//! `task_round_trip` measures that alone, to subtract.

use armlab::arm::sim::SimArm;
use armlab::kin::load::load_robot;
use armlab::runtime::{Runtime, RuntimeOptions, TaskStatus};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::sync::Arc;
use std::time::Duration;

/// Runs `body` (Lua, inside a task) `iters` times and returns how long the calls took, as the
/// script measured it with a real-time counter handed in through `ctx.args`.
fn lua_loop(c: &mut Criterion, name: &str, n: u64, body: &str) {
    let dir = tempfile::tempdir().expect("temp dir");
    let script = dir.path().join("bench.lua");
    // One task per criterion batch: the task runs the loop `n` times and returns.
    std::fs::write(
        &script,
        format!(
            "local n = tonumber(ctx and ctx.args.n or '1000')\nlocal q = {{0.1, 0.2, 0.3, 0.4, 0.5, 0.6}}\nfor i = 1, n do {body} end\n"
        ),
    )
    .expect("write script");
    // `ctx` is passed to the chunk as its first argument.
    let text = std::fs::read_to_string(&script).expect("read");
    std::fs::write(&script, format!("local ctx = ...\n{text}")).expect("write");
    let model = Arc::new(load_robot("lite6").expect("lite6"));
    let home = model.pose("home").expect("home");
    let mut opts = RuntimeOptions::new(&script);
    opts.watch = false;
    opts.host.watchdog = Duration::from_secs(60);
    opts.args.insert("n".into(), n.to_string());
    let mut rt =
        Runtime::new(opts, Box::new(SimArm::new(model.clone(), home)), model).expect("load");
    let mut g = c.benchmark_group("lua_api");
    g.throughput(Throughput::Elements(n.max(1)));
    g.bench_function(name, |b| {
        b.iter(|| {
            rt.start();
            // The first step starts the task; the loop has no waits, so it finishes there.
            rt.step();
            assert_eq!(rt.status(), &TaskStatus::Finished);
        })
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    lua_loop(c, "task_round_trip", 0, "local x = i");
    lua_loop(c, "kin_fk_x1000", 1000, "local p = kin.fk(q)");
    lua_loop(c, "time_now_x1000", 1000, "local t = time.now()");
    lua_loop(c, "empty_loop_x1000", 1000, "local x = i");
}

criterion_group! {
    name = lua;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = benches
}
criterion_main!(lua);

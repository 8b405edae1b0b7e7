//! One full-screen dashboard draw at 160×48 (ratatui's TestBackend: layout, widgets and the
//! buffer diff; a real terminal adds only the bytes written).

use armlab::arm::sim::SimArm;
use armlab::kin::load::load_robot;
use armlab::runtime::{Runtime, RuntimeOptions};
use armlab::tui::{UiState, draw};
use criterion::{Criterion, criterion_group, criterion_main};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use std::sync::Arc;
use std::time::Duration;

fn benches(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let script = dir.path().join("log.lua");
    std::fs::write(
        &script,
        "for i = 1, 300 do log.info('line', i, 'of a busy log') end\n",
    )
    .expect("write");
    let model = Arc::new(load_robot("lite6").expect("lite6"));
    let home = model.pose("home").expect("home");
    let mut opts = RuntimeOptions::new(&script);
    opts.watch = false;
    let mut rt =
        Runtime::new(opts, Box::new(SimArm::new(model.clone(), home)), model).expect("load");
    rt.start();
    rt.run_until_done(10.0, |_| {});
    let snap = rt.snapshot();
    let ui = UiState::default();
    let mut terminal = Terminal::new(TestBackend::new(160, 48)).expect("terminal");
    let mut g = c.benchmark_group("dashboard");
    g.bench_function("draw_160x48", |b| {
        b.iter(|| {
            // A fresh buffer each time, so every cell is drawn and diffed.
            terminal.clear().expect("clear");
            terminal.draw(|f| draw(f, &snap, &ui)).expect("draw");
        })
    });
    g.bench_function("snapshot", |b| {
        b.iter(|| std::hint::black_box(rt.snapshot()))
    });
    g.finish();
}

criterion_group! {
    name = dashboard;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = benches
}
criterion_main!(dashboard);

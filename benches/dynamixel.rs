//! The RX200's Dynamixel bus: decoding one cycle's seven status packets, a sync read of every
//! servo's state block (current, velocity, position, voltage, temperature: 21 bytes × 7) round
//! trip over the fake's pseudo-terminal, and one whole driver cycle's bus work (the sync write
//! of profile and goal for the five joints, then that sync read): what bounds the loop's rate
//! (the loop runs every 10 ms; the rest of the period it sleeps).

use armlab::arm::dynamixel::bus::Bus;
use armlab::arm::dynamixel::packet::{Decoder, encode_status};
use armlab::arm::dynamixel::table as t;
use armlab::arm::rx200::FakeRx200;
use armlab::kin::load::load_robot;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

fn benches(c: &mut Criterion) {
    let model = Arc::new(load_robot("rx200").expect("rx200"));
    let ids = model.servos().expect("servos").all_ids();
    let mut g = c.benchmark_group("dynamixel");

    // Seven status packets as they arrive in one sync read.
    let mut wire = Vec::new();
    for &id in &ids {
        let data: Vec<u8> = (0..21u8).map(|k| k.wrapping_mul(37) ^ id).collect();
        wire.extend(encode_status(id, 0, &data).expect("packet"));
    }
    g.bench_function("decode 7 state replies", |b| {
        b.iter(|| {
            let mut d = Decoder::new();
            d.push(black_box(&wire));
            let mut n = 0;
            while let Some(Ok(_)) = d.next_frame() {
                n += 1;
            }
            assert_eq!(n, 7);
        })
    });

    let sleep = model.pose("sleep").expect("sleep");
    let fake = FakeRx200::start_pty(model.clone(), &sleep, None).expect("fake");
    let port = serial2::SerialPort::open(fake.path(), 1_000_000).expect("pty");
    let mut bus = Bus::new(port, Duration::from_millis(50));
    g.bench_function("sync read of 7 servos over the pty", |b| {
        b.iter(|| {
            let r = bus
                .sync_read(t::STATE_BLOCK.0, t::STATE_BLOCK.1, &ids)
                .expect("read");
            assert!(r.iter().all(Option::is_some));
        })
    });
    let joints: Vec<u8> = model
        .servos()
        .expect("servos")
        .joints
        .iter()
        .map(|j| j.id)
        .collect();
    let items: Vec<(u8, Vec<u8>)> = joints
        .iter()
        .map(|&id| {
            let mut b = 300u32.to_le_bytes().to_vec();
            b.extend(1000u32.to_le_bytes());
            b.extend(2048i32.to_le_bytes());
            (id, b)
        })
        .collect();
    g.bench_function(
        "driver cycle: sync write goals + sync read over the pty",
        |b| {
            b.iter(|| {
                bus.sync_write(t::PROFILE_ACCELERATION.0, black_box(&items))
                    .expect("write");
                let r = bus
                    .sync_read(t::STATE_BLOCK.0, t::STATE_BLOCK.1, &ids)
                    .expect("read");
                assert!(r.iter().all(Option::is_some));
            })
        },
    );
    g.finish();
}

criterion_group! {
    name = group;
    config = Criterion::default().sample_size(50).measurement_time(Duration::from_secs(3));
    targets = benches
}
criterion_main!(group);

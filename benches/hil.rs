//! Benchmarks of the harness's two hot paths:
//!
//! * `tick/mock_n6`: one full executive tick (read, validate, evaluate,
//!   control, command, telemetry) for the spatial 6-joint case against the
//!   mock HAL ([`dsguard_sim::hil::rig::TickRig`]); only the tick is timed,
//!   not the plant;
//! * `shm/round_trip`: a `VehicleState` published by one iceoryx2 node and
//!   received by a second, which answers with a `JointRateCmd` received by
//!   the first (both nodes in this thread: the shared-memory path without a
//!   process switch; the two-process figure is the real-time test's latency).

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use dsguard_hal::executive::Mode;
use dsguard_hal::msg::{JointRateCmd, VehicleState};
use dsguard_hal::services::{self, ServiceNames};
use dsguard_sim::hil::proc::unique_prefix;
use dsguard_sim::hil::rig::TickRig;
use iceoryx2::prelude::*;

fn tick(c: &mut Criterion) {
    let mut g = c.benchmark_group("tick");
    g.bench_function("mock_n6", |b| {
        b.iter_custom(|iters| {
            let mut rig = TickRig::new(1000.0).expect("rig");
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                if matches!(rig.mode(), Mode::Done | Mode::Fault) {
                    rig = TickRig::new(1000.0).expect("rig");
                }
                rig.feed();
                let t0 = Instant::now();
                black_box(rig.tick());
                total += t0.elapsed();
                rig.advance();
            }
            total
        })
    });
    g.finish();
}

fn round_trip(c: &mut Criterion) {
    set_log_level(LogLevel::Error);
    let names = ServiceNames::new(&unique_prefix("b")).expect("names");
    let node = |n: &str| {
        NodeBuilder::new()
            .name(&NodeName::new(n).expect("name"))
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("node")
    };
    let (sim, flight) = (node("bench-sim"), node("bench-flight"));
    let state_pub = services::state(&sim, &names)
        .expect("state")
        .publisher_builder()
        .create()
        .expect("pub");
    let cmd_sub = services::cmd(&sim, &names)
        .expect("cmd")
        .subscriber_builder()
        .create()
        .expect("sub");
    let state_sub = services::state(&flight, &names)
        .expect("state")
        .subscriber_builder()
        .create()
        .expect("sub");
    let cmd_pub = services::cmd(&flight, &names)
        .expect("cmd")
        .publisher_builder()
        .create()
        .expect("pub");
    let mut seq = 0u64;
    let mut g = c.benchmark_group("shm");
    g.bench_function("round_trip", |b| {
        b.iter(|| {
            seq += 1;
            state_pub
                .send_copy(VehicleState {
                    seq,
                    n_joints: 6,
                    ..Default::default()
                })
                .expect("send state");
            let s = loop {
                if let Some(s) = state_sub.receive().expect("receive state") {
                    break *s;
                }
            };
            cmd_pub
                .send_copy(JointRateCmd {
                    seq: s.seq,
                    state_seq: s.seq,
                    n_joints: 6,
                    ..Default::default()
                })
                .expect("send cmd");
            loop {
                if let Some(c) = cmd_sub.receive().expect("receive cmd") {
                    break black_box(c.state_seq);
                }
            }
        })
    });
    g.finish();
}

criterion_group!(benches, tick, round_trip);
criterion_main!(benches);

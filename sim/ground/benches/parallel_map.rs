//! The spatial attitude map of 10^4 attitudes on all cores
//! ([`dsguard_ground::parallel::map_attitudes`]), on the scenario of the
//! core's serial benchmark (`benches/planner.rs`, group `spatial_map`):
//! the 6-joint example arm, a 100 s line from the seed's end-effector pose,
//! 20 refinement rounds. Wall clock (the point is to use every core).
//!
//! Run with `cargo bench -p dsguard-ground --bench parallel_map`.
#![allow(missing_docs)] // criterion_group! defines undocumented public functions

mod common;

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use dsguard::motion::NullSpace;
use dsguard::Task;
use dsguard_ground::parallel::map_attitudes;

fn spatial_parallel(c: &mut Criterion) {
    let example = common::Example::build();
    let problem = example.problem();
    let refine = common::REFINE;
    let mut g = c.benchmark_group("spatial_map_parallel");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(40));
    g.bench_function(
        format!("attitudes_1e4_{}threads", rayon::current_num_threads()),
        |b| {
            b.iter(|| {
                black_box(
                    map_attitudes::<6, 10>(
                        problem,
                        Task::FULL,
                        NullSpace::OFF,
                        10_000,
                        &refine,
                        |_, _| {},
                    )
                    .expect("map"),
                )
            })
        },
    );
    g.finish();
}

criterion_group!(benches, spatial_parallel);
criterion_main!(benches);

//! The spatial attitude map of 10^4 attitudes on all cores
//! ([`dsguard_ground::parallel::map_attitudes`]), on the scenario of the
//! core's serial benchmark (`benches/planner.rs`, group `spatial_map`):
//! the 6-joint example arm, a 100 s line from the seed's end-effector pose,
//! 20 refinement rounds. Wall clock (the point is to use every core).
//!
//! Run with `cargo bench -p dsguard-ground --bench parallel_map`.
#![allow(missing_docs)] // criterion_group! defines undocumented public functions

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::IkLimits;
use dsguard::motion::NullSpace;
use dsguard::path::SpatialLine;
use dsguard::planner::spatial::{Refine, SpatialProblem};
use dsguard::rotation::quat_from_rotation;
use dsguard::{robots, Evaluation, Task};
use dsguard_ground::parallel::map_attitudes;

fn spatial_parallel(c: &mut Criterion) {
    let m = robots::spatial6().expect("spatial6");
    let seed = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];
    let mut ev = Evaluation::<6>::new();
    ev.update(&m, &seed).expect("eval");
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    let qb = Attitude::from_axis_angle(&Vec3::z(), 0.4).mul(&qa);
    let path =
        SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, 100.0).expect("line");
    let problem = SpatialProblem {
        model: &m,
        path: &path,
        h: Vec3::new(0.5, 0.3, 0.1),
        s0: -1.0e6,
        tol: Tolerance::for_steps(100.0, 100),
        seed,
        branch: None,
        ik: IkLimits::default(),
    };
    let refine = Refine {
        rounds: 20,
        step: 0.0,
    };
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

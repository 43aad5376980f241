//! Criterion benchmarks of the per-tick core evaluation.
//!
//! * `spatial6/full`: `Evaluation::update` (kinematics, D, Dq, J11, J12, J*),
//!   then `measures` (S, det J*), then `resolved_rates` (LU solve for the
//!   joint rates, base rate) for the 6-joint example arm.
//! * `spatial6/update`, `spatial6/measures`, `spatial6/resolved_rates`: the
//!   parts.
//! * `spatial6/sigma_min`: the bounded Jacobi singular values of J*.
//! * `planar3/full`, `planar3/sigma_min`: the same for the planar arm.
//!
//! Run with `cargo bench -p dsguard --bench core`; medians are in
//! `target/criterion/<group>/<name>/new/estimates.json`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::motion::{planar_resolved_rates, resolved_rates};
use dsguard::{robots, Evaluation, PlanarEvaluation};

fn spatial(c: &mut Criterion) {
    let m = robots::spatial6().expect("example robot");
    let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
    let h = Vec3::new(0.5, 0.3, 0.1);
    let twist = Vec6::new(0.01, 0.02, -0.01, 0.0, 0.01, 0.0);
    let q = [0.3, -0.7, 1.1, 0.4, -0.9, 0.6];
    let mut e = Evaluation::<6>::new();
    e.update(&m, &q).expect("regular configuration");

    let mut g = c.benchmark_group("spatial6");
    g.bench_function("full", |b| {
        b.iter(|| {
            let mut ok = e.update(black_box(&m), black_box(&q)).is_ok();
            let s = e.measures();
            ok &= resolved_rates(&e, black_box(&att), black_box(&h), black_box(&twist)).is_ok();
            black_box((ok, s))
        })
    });
    g.bench_function("update", |b| {
        b.iter(|| black_box(e.update(black_box(&m), black_box(&q)).is_ok()))
    });
    g.bench_function("measures", |b| {
        b.iter(|| black_box(black_box(&e).measures()))
    });
    g.bench_function("resolved_rates", |b| {
        b.iter(|| black_box(resolved_rates(black_box(&e), &att, &h, black_box(&twist))))
    });
    g.bench_function("sigma_min", |b| {
        b.iter(|| black_box(black_box(&e).sigma_min()))
    });
    g.finish();
}

fn planar(c: &mut Criterion) {
    let p = robots::planar3().expect("example robot");
    let q = [0.4, 1.2, -0.8];
    let twist = [0.01, -0.02, 0.03];
    let mut e = PlanarEvaluation::new();
    e.update(&p, &q).expect("regular configuration");

    let mut g = c.benchmark_group("planar3");
    g.bench_function("full", |b| {
        b.iter(|| {
            let mut ok = e.update(black_box(&p), black_box(&q)).is_ok();
            let s = e.measures();
            ok &= planar_resolved_rates(&e, black_box(0.7), black_box(2.0), black_box(&twist))
                .is_ok();
            black_box((ok, s))
        })
    });
    g.bench_function("sigma_min", |b| {
        b.iter(|| black_box(black_box(&e).sigma_min()))
    });
    g.finish();
}

criterion_group!(benches, spatial, planar);
criterion_main!(benches);

//! Criterion benchmarks of the per-tick core evaluation.
//!
//! * `spatial6/full`: `Evaluation::update` (kinematics, D, Dq, J11, J12, J*
//!   and its LU factorisation), then `measures` (S, det J*), then
//!   `resolved_rates` (triangular solves for the joint rates, base rate) for
//!   the 6-joint example arm.
//! * `spatial6/full_inboard`, `spatial7/full_inboard`: the same body on
//!   the inboard route (`InboardEvaluation`: one outward pass, the LU or
//!   Householder factorisation of the inboard momenta; `dsguard::inboard`).
//! * `spatial6/update`, `spatial6/measures`, `spatial6/resolved_rates`: the
//!   parts.
//! * `spatial6/sigma_min`: the smallest singular value of J* from its LU
//!   (`linalg::sigma_min_certified`: certified power iteration, Lanczos
//!   where that has no certificate; the bounded Jacobi sweeps only where
//!   neither gives one).
//! * `planar3/full`, `planar3/sigma_min`: the same for the planar arm.
//! * `spatial7/full`, `spatial7/update`, `spatial7/redundant_rates`: a
//!   7-joint arm (the 6-joint example with a seventh, roll joint at the
//!   wrist; robots, inputs and the `full` body in `tests/core_fixture`,
//!   shared with the instruction count `tests/eval_count.rs`) with the full task, so redundant: update (J* and its Householder
//!   factorisation, the measure `det(D) sqrt(det(J* J*^T))`), measures and
//!   minimum-norm resolved rates; and the same resolved rates with the
//!   null-space climb (14 extra evaluations for the gradient of S).
//!
//! Every benchmark runs twice: with criterion's wall clock (groups
//! `spatial6`, `planar3`, `spatial7`) and with the calling thread's CPU
//! clock (`CLOCK_THREAD_CPUTIME_ID`, groups `spatial6-cpu`, `planar3-cpu`,
//! `spatial7-cpu`), which
//! does not count the time the thread spends descheduled when other jobs
//! load the machine.
//!
//! Run with `cargo bench -p dsguard --bench core`; medians are in
//! `target/criterion/<group>/<name>/new/estimates.json`.
#![allow(missing_docs)] // criterion_group! defines undocumented public functions

#[path = "../tests/core_fixture/mod.rs"]
mod core_fixture;

use std::hint::black_box;

use core_fixture::{full, full_inboard, inputs6, inputs7, spatial7_model};

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use dsguard::motion::{planar_resolved_rates, redundant_rates, resolved_rates, NullSpace};
use dsguard::{robots, Evaluation, InboardEvaluation, PlanarEvaluation};

/// CPU time of the calling thread (ns).
struct ThreadCpu;

fn thread_cpu_ns() -> u64 {
    let t = cpu_time::ThreadTime::try_now().expect("the thread CPU clock is readable");
    u64::try_from(t.as_duration().as_nanos()).unwrap_or(u64::MAX)
}

struct Nanos;

impl ValueFormatter for Nanos {
    fn scale_values(&self, _typical: f64, _values: &mut [f64]) -> &'static str {
        "ns"
    }
    fn scale_throughputs(
        &self,
        _typical: f64,
        _t: &Throughput,
        _values: &mut [f64],
    ) -> &'static str {
        "ns"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

impl Measurement for ThreadCpu {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, i: u64) -> u64 {
        thread_cpu_ns().saturating_sub(i)
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &Nanos
    }
}

fn spatial<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let m = robots::spatial6().expect("example robot");
    let x = inputs6();
    let (att, h, twist, q) = (x.att, x.h, x.twist, x.q);
    let mut e = Evaluation::<6>::new();
    e.update(&m, &q).expect("regular configuration");
    let mut fi = InboardEvaluation::<6>::new();

    let mut g = c.benchmark_group(group);
    g.bench_function("full", |b| {
        b.iter(|| black_box(full(&mut e, black_box(&m), black_box(&x))))
    });
    g.bench_function("full_inboard", |b| {
        b.iter(|| black_box(full_inboard(&mut fi, black_box(&m), black_box(&x))))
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

fn planar<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let p = robots::planar3().expect("example robot");
    let q = [0.4, 1.2, -0.8];
    let twist = [0.01, -0.02, 0.03];
    let mut e = PlanarEvaluation::new();
    e.update(&p, &q).expect("regular configuration");

    let mut g = c.benchmark_group(group);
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

fn wall(c: &mut Criterion) {
    spatial(c, "spatial6");
    planar(c, "planar3");
}

fn cpu(c: &mut Criterion<ThreadCpu>) {
    spatial(c, "spatial6-cpu");
    planar(c, "planar3-cpu");
}

criterion_group!(wall_clock, wall);
criterion_group! {
    name = cpu_clock;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = cpu
}
fn spatial7<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let m = spatial7_model();
    let x = inputs7();
    let (att, h, twist, q) = (x.att, x.h, x.twist, x.q);
    let mut e = Evaluation::<7>::new();
    e.update(&m, &q).expect("regular configuration");
    assert!(e.is_redundant() && e.measures().s > 0.0);
    let climb = NullSpace::climbing(1e-9);
    let mut fi = InboardEvaluation::<7>::new();

    let mut g = c.benchmark_group(group);
    g.bench_function("full", |b| {
        b.iter(|| black_box(full(&mut e, black_box(&m), black_box(&x))))
    });
    g.bench_function("full_inboard", |b| {
        b.iter(|| black_box(full_inboard(&mut fi, black_box(&m), black_box(&x))))
    });
    g.bench_function("update", |b| {
        b.iter(|| black_box(e.update(black_box(&m), black_box(&q)).is_ok()))
    });
    g.bench_function("redundant_rates", |b| {
        b.iter(|| {
            black_box(redundant_rates(
                black_box(&e),
                &m,
                &att,
                &h,
                black_box(&twist),
                &climb,
            ))
        })
    });
    g.finish();
}

fn wall7(c: &mut Criterion) {
    spatial7(c, "spatial7");
}

fn cpu7(c: &mut Criterion<ThreadCpu>) {
    spatial7(c, "spatial7-cpu");
}

criterion_group!(wall_clock7, wall7);
criterion_group! {
    name = cpu_clock7;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = cpu7
}
criterion_main!(wall_clock, cpu_clock, wall_clock7, cpu_clock7);

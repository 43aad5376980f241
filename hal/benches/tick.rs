//! The executive's tick on the host: the spatial 6-joint arm against the
//! mock HAL, on the thread CPU clock (`cpu-time`).
//!
//! The stand-in flight (`dsguard_hal::standin`) is run once to record the
//! vehicle state sensed before each tick. The benchmark replays those
//! states into a fresh flight, so its executive sees the same inputs at the
//! same clock and does the same work; its records are checked equal to the
//! recorded run's. Only the tracking phase is timed: the first
//! [`TRACK_TICKS`] ticks, all in `Track` (the stop comes at tick 5 421).
//!
//! * `exec_tick/n6_track`: a run of consecutive ticks timed as a whole
//!   (criterion's `iter_custom`), so the figure is the mean tick without
//!   the clock's own cost;
//! * printed once before it: p50, p99 and max of single ticks, each timed
//!   on its own, over [`DIST_RUNS`] replays, with the cost of one clock
//!   reading (an empty interval) beside them, which each single tick
//!   includes.
//!
//! ```text
//! cargo bench -p dsguard-hal --bench tick
//! ```
#![allow(missing_docs)] // criterion_group! defines undocumented public functions

use std::hint::black_box;
use std::time::Duration;

use cpu_time::ThreadTime;
use criterion::{criterion_group, criterion_main, Criterion};
use dsguard_hal::executive::Mode;
use dsguard_hal::standin::{Flight, TickRecord, PERIOD_NS};
use dsguard_hal::traits::StateSample;

/// Ticks of the tracking phase that are timed.
const TRACK_TICKS: usize = 5_000;
/// Replays of the tracking phase for the single-tick distribution.
const DIST_RUNS: usize = 5;

/// The recorded run: the state sensed before each tick, and its record.
fn record() -> (Vec<StateSample<6>>, Vec<TickRecord>) {
    let mut f = Flight::new().expect("flight");
    let (mut states, mut recs) = (Vec::new(), Vec::new());
    for _ in 0..TRACK_TICKS {
        f.sense();
        let s = *f.devices().state.queued().last().expect("a sensed state");
        states.push(s);
        let r = f.tick();
        assert_eq!(r.mode, Mode::Track, "tick {} tracks", r.tick);
        recs.push(r);
        f.actuate();
    }
    (states, recs)
}

/// A replay: one recorded state queued, the tick, the clock moved on.
struct Replay<'a> {
    flight: Flight,
    states: &'a [StateSample<6>],
    next: usize,
}

impl<'a> Replay<'a> {
    fn new(states: &'a [StateSample<6>]) -> Self {
        Replay {
            flight: Flight::new().expect("flight"),
            states,
            next: 0,
        }
    }

    fn done(&self) -> bool {
        self.next >= self.states.len()
    }

    fn tick(&mut self) -> TickRecord {
        let hal = self.flight.devices_mut();
        let _ = hal.state.push(self.states[self.next]);
        let r = self.flight.tick();
        self.flight.devices_mut().clock.advance_ns(PERIOD_NS);
        self.next += 1;
        r
    }
}

fn quantile(sorted: &[Duration], q: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Single ticks on the thread CPU clock, printed.
fn distribution(states: &[StateSample<6>], recs: &[TickRecord]) {
    let mut empty: Vec<Duration> = (0..10_000)
        .map(|_| {
            let t = ThreadTime::now();
            t.elapsed()
        })
        .collect();
    empty.sort();
    let mut ticks = Vec::with_capacity(DIST_RUNS * states.len());
    for run in 0..DIST_RUNS {
        let mut r = Replay::new(states);
        while !r.done() {
            let i = r.next;
            let t = ThreadTime::now();
            let rec = r.tick();
            ticks.push(t.elapsed());
            if run == 0 {
                assert_eq!(rec, recs[i], "the replay repeats the recorded tick {i}");
            }
        }
    }
    ticks.sort();
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    println!(
        "exec_tick/n6_track single ticks on the thread CPU clock ({} ticks): \
         p50 {:.3} us, p99 {:.3} us, max {:.3} us; one clock reading (empty interval) p50 {:.3} us",
        ticks.len(),
        us(quantile(&ticks, 0.5)),
        us(quantile(&ticks, 0.99)),
        us(quantile(&ticks, 1.0)),
        us(quantile(&empty, 0.5)),
    );
}

fn tick(c: &mut Criterion) {
    let (states, recs) = record();
    distribution(&states, &recs);
    let mut g = c.benchmark_group("exec_tick");
    g.bench_function("n6_track", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut left = iters;
            while left > 0 {
                let mut r = Replay::new(&states);
                let n = left.min(states.len() as u64);
                let t = ThreadTime::now();
                for _ in 0..n {
                    black_box(r.tick());
                }
                total += t.elapsed();
                left -= n;
            }
            total
        })
    });
    g.finish();
}

criterion_group!(benches, tick);
criterion_main!(benches);

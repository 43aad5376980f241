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
//!   includes;
//! * printed next: the whole flight (track, the stop for the predicted
//!   breach, the replan with its slices between ticks, the new path, the
//!   stop at the goal) replayed [`FLIGHT_RUNS`] times, its ticks grouped by
//!   their mode before and after, each group's count, p50 and worst (with
//!   the tick number). This VM's host charges its stalls to the running
//!   thread's CPU clock, so a tick over [`SLOW_NS`] is replayed
//!   [`REPLAYS`] times from a copy of the flight (kept every
//!   [`CHECKPOINT`] ticks, run untimed up to it, its record checked equal)
//!   and its least CPU time counts, as in `sim/tests/timing_tick.rs`.
//!
//! ```text
//! cargo bench -p dsguard-hal --bench tick
//! ```
//!
//! Each p50 is printed raw and net of the empty interval: the p50 of one
//! clock reading, measured on the same clock just before that run
//! (`net p50 = p50(ticks) - p50(empty)`, the median over the runs), so the
//! tick's own cost can be quoted; the raw figures stay beside it.
//!
//! With `DSGUARD_TICK_NO_FLIGHT` set (for a run under callgrind, where
//! every tick is slow) the whole-flight section is skipped. Every tick of
//! the replays goes through [`exec_tick`], never inlined, so that
//! `callgrind --toggle-collect='*exec_tick*'` counts the ticks alone:
//!
//! ```text
//! DSGUARD_TICK_NO_FLIGHT=1 valgrind --tool=callgrind --toggle-collect='*exec_tick*' \
//!     target/release/deps/tick-<hash> --bench no_such_bench
//! ```
//!
//! (a filter that matches no benchmark: the recorded run and the
//! single-tick replays only, six times the 5 000 ticks, all through
//! [`exec_tick`]: divide the counts by 30 000 for one tick).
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
/// Timed replays of the whole flight.
const FLIGHT_RUNS: usize = 3;
/// A whole-flight tick slower than this (ns of thread CPU time) is replayed.
const SLOW_NS: u64 = 20_000;
/// Timed replays of a slow tick (the least counts).
const REPLAYS: usize = 3;
/// Ticks between two copies of the flight kept for the replays.
const CHECKPOINT: usize = 1_000;
/// Empty intervals timed for one p50 of the clock's own cost.
const EMPTY_READINGS: usize = 10_000;

/// The recorded run: the state sensed before each tick, and its record.
fn record() -> (Vec<StateSample<6>>, Vec<TickRecord>) {
    let mut f = Flight::new().expect("flight");
    let (mut states, mut recs) = (Vec::new(), Vec::new());
    for _ in 0..TRACK_TICKS {
        f.sense();
        let s = *f.devices().state.queued().last().expect("a sensed state");
        states.push(s);
        // through `exec_tick` too, so that a callgrind run counts these
        // 5 000 ticks with the replays' (module doc)
        let r = exec_tick(&mut f);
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
        let r = exec_tick(&mut self.flight);
        self.flight.devices_mut().clock.advance_ns(PERIOD_NS);
        self.next += 1;
        r
    }
}

/// One tick of the flight's executive: never inlined, the function a
/// callgrind run toggles its collection on.
#[inline(never)]
fn exec_tick(f: &mut Flight) -> TickRecord {
    f.tick()
}

/// The p50 of `n` empty intervals (one clock reading each) on the thread
/// CPU clock: the cost every single-tick reading includes.
fn empty_p50(n: usize) -> Duration {
    let mut empty: Vec<Duration> = (0..n)
        .map(|_| {
            let t = ThreadTime::now();
            t.elapsed()
        })
        .collect();
    empty.sort();
    quantile(&empty, 0.5)
}

/// The median of the per-run net p50s (`p50 - empty p50`), in µs.
fn median_net_us(nets: &mut [f64]) -> f64 {
    nets.sort_by(f64::total_cmp);
    nets.get(nets.len() / 2).copied().unwrap_or(f64::NAN)
}

fn quantile(sorted: &[Duration], q: f64) -> Duration {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Single ticks on the thread CPU clock, printed raw and net of the empty
/// interval measured before each run.
fn distribution(states: &[StateSample<6>], recs: &[TickRecord]) {
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    let mut ticks = Vec::with_capacity(DIST_RUNS * states.len());
    let (mut empties, mut nets) = (Vec::new(), Vec::new());
    for run in 0..DIST_RUNS {
        let empty = empty_p50(EMPTY_READINGS);
        let mut run_ticks = Vec::with_capacity(states.len());
        let mut r = Replay::new(states);
        while !r.done() {
            let i = r.next;
            let t = ThreadTime::now();
            let rec = r.tick();
            run_ticks.push(t.elapsed());
            if run == 0 {
                assert_eq!(rec, recs[i], "the replay repeats the recorded tick {i}");
            }
        }
        run_ticks.sort();
        empties.push(us(empty));
        nets.push(us(quantile(&run_ticks, 0.5)) - us(empty));
        ticks.extend(run_ticks);
    }
    ticks.sort();
    println!(
        "exec_tick/n6_track single ticks on the thread CPU clock ({} ticks): \
         p50 {:.3} us, p99 {:.3} us, max {:.3} us; one clock reading (empty interval) p50 {:.3} us",
        ticks.len(),
        us(quantile(&ticks, 0.5)),
        us(quantile(&ticks, 0.99)),
        us(quantile(&ticks, 1.0)),
        median_net_us(&mut empties),
    );
    println!(
        "exec_tick/n6_track net p50 (p50 minus the empty interval's p50, per run; median of {DIST_RUNS} runs): \
         {:.3} us",
        median_net_us(&mut nets),
    );
}

/// The whole flight as run: per tick the sensed state, whether a replan
/// slice followed it, and the tick's record.
struct Script {
    states: Vec<StateSample<6>>,
    slices: Vec<bool>,
    recs: Vec<TickRecord>,
}

fn record_flight() -> Script {
    let mut f = Flight::new().expect("flight");
    let mut s = Script {
        states: Vec::new(),
        slices: Vec::new(),
        recs: Vec::new(),
    };
    while !f.over() {
        f.sense();
        s.states
            .push(*f.devices().state.queued().last().expect("a sensed state"));
        s.recs.push(f.tick());
        let slice = f.replanning();
        if slice {
            f.plan_slice();
        }
        s.slices.push(slice);
        f.actuate();
    }
    assert_eq!(
        f.executive().mode(),
        Mode::Done,
        "the flight reaches its goal"
    );
    s
}

/// One tick of a whole-flight replay, the tick alone timed: CPU ns, record.
fn flight_tick(f: &mut Flight, script: &Script, i: usize) -> (u64, TickRecord) {
    let _ = f.devices_mut().state.push(script.states[i]);
    let t = ThreadTime::now();
    let rec = exec_tick(f);
    let ns = u64::try_from(t.elapsed().as_nanos()).unwrap_or(u64::MAX);
    if script.slices[i] {
        f.plan_slice();
    }
    f.devices_mut().clock.advance_ns(PERIOD_NS);
    (ns, rec)
}

/// The group of a tick: its mode before and after (`Track` or
/// `Track->Stop`).
fn group(before: Mode, after: Mode) -> String {
    if before == after {
        format!("{before:?}")
    } else {
        format!("{before:?}->{after:?}")
    }
}

/// The whole flight, ticks grouped by mode change, slow ticks replayed.
fn whole_flight() {
    let script = record_flight();
    let n = script.recs.len();
    // (CPU ns after replays, first reading) per run and tick
    let mut least = vec![u64::MAX; n];
    let mut replayed: Vec<(usize, u64, u64)> = Vec::new();
    // the least empty interval's p50 over the runs, as each tick's least
    let mut empty_ns = u64::MAX;
    for _ in 0..FLIGHT_RUNS {
        let e = u64::try_from(empty_p50(EMPTY_READINGS).as_nanos()).unwrap_or(u64::MAX);
        empty_ns = empty_ns.min(e);
        let mut f = Flight::new().expect("flight");
        let mut checkpoints = Vec::new();
        for i in 0..n {
            if i % CHECKPOINT == 0 {
                checkpoints.push(f.clone());
            }
            let (mut ns, rec) = flight_tick(&mut f, &script, i);
            assert_eq!(
                rec, script.recs[i],
                "the replay repeats the flight's tick {i}"
            );
            if ns > SLOW_NS {
                let first = ns;
                for _ in 0..REPLAYS {
                    let mut g = checkpoints[i / CHECKPOINT].clone();
                    for k in (i / CHECKPOINT) * CHECKPOINT..i {
                        flight_tick(&mut g, &script, k);
                    }
                    let (again, rec2) = flight_tick(&mut g, &script, i);
                    assert_eq!(rec2, rec, "a replayed tick does the same work");
                    ns = ns.min(again);
                }
                replayed.push((i, first, ns));
            }
            least[i] = least[i].min(ns);
        }
    }
    let mut groups: Vec<(String, Vec<(u64, usize)>)> = Vec::new();
    let mut before = Mode::Standby;
    for (i, r) in script.recs.iter().enumerate() {
        let g = group(before, r.mode);
        before = r.mode;
        match groups.iter_mut().find(|(k, _)| *k == g) {
            Some((_, v)) => v.push((least[i], i)),
            None => groups.push((g, vec![(least[i], i)])),
        }
    }
    let us = |ns: u64| ns as f64 * 1e-3;
    let net = |ns: u64| (ns as f64 - empty_ns as f64) * 1e-3;
    println!(
        "exec_tick/flight: {n} ticks ({} with a replan slice after), least of {FLIGHT_RUNS} runs \
         per tick, thread CPU clock (each reading includes one clock reading: empty interval \
         p50 {:.3} us, the least over the runs; net p50 = p50 minus it):",
        script.slices.iter().filter(|s| **s).count(),
        us(empty_ns),
    );
    for (g, v) in groups.iter_mut() {
        v.sort();
        let (worst, at) = v[v.len() - 1];
        let p50 = v[v.len() / 2].0;
        println!(
            "  {g:<16} {:>6} ticks  p50 {:>8.3} us  net p50 {:>8.3} us  worst {:>8.3} us (tick {at})",
            v.len(),
            us(p50),
            net(p50),
            us(worst),
        );
    }
    let mut all = least.clone();
    all.sort();
    println!(
        "  all              {n:>6} ticks  p50 {:>8.3} us  p99 {:>8.3} us  max {:>8.3} us",
        us(all[n / 2]),
        us(all[(n - 1) * 99 / 100]),
        us(all[n - 1]),
    );
    replayed.sort_by_key(|r| std::cmp::Reverse(r.1));
    let top: Vec<_> = replayed
        .iter()
        .take(5)
        .map(|(i, a, b)| format!("tick {i}: {:.1} -> {:.1} us", us(*a), us(*b)))
        .collect();
    println!(
        "  {} tick readings over {} us replayed {REPLAYS} times each; the slowest of them after its replays {:.3} us; \
         largest first readings: {}",
        replayed.len(),
        us(SLOW_NS),
        us(replayed.iter().map(|r| r.2).max().unwrap_or(0)),
        top.join(", ")
    );
}

fn tick(c: &mut Criterion) {
    let (states, recs) = record();
    distribution(&states, &recs);
    // under callgrind every tick is slow and would be replayed: skip
    if std::env::var_os("DSGUARD_TICK_NO_FLIGHT").is_none() {
        whole_flight();
    }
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

//! Wall and CPU time of the spatial attitude map of 10^4 attitudes, serial
//! (the core's [`SpatialPlanner::map_attitudes`]) against all cores
//! ([`dsguard_ground::parallel::map_attitudes`]), on the scenario of
//! `benches/planner.rs` (group `spatial_map`) and `benches/parallel_map.rs`:
//! the 6-joint example arm, a 100 s line, 20 refinement rounds. One run of
//! each, the 1-minute load average printed next to every figure (the
//! machine is shared), and the throughput in attitudes (IK and path, or IK alone when
//! unreachable) per CPU-second. Both maps
//! must print the same.
//!
//! Run with `cargo bench -p dsguard-ground --bench map_wall` (Linux: CPU
//! time and load from `/proc`); `-- N` takes another grid size.
#![allow(missing_docs)]

mod common;

use std::time::Instant;

use dsguard::motion::NullSpace;
use dsguard::planner::spatial::{SpatialMap, SpatialPlanner};
use dsguard::Task;
use dsguard_ground::parallel::map_attitudes;

/// CPU time of this process, user and system (s), from `/proc/self/stat`.
fn cpu_seconds() -> (f64, f64) {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which may hold spaces) end with ')'.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest
        .split_whitespace()
        .map(|v| v.parse().unwrap_or(f64::NAN))
        .collect();
    // utime and stime are fields 14 and 15 of the line, 12 and 13 here, in
    // clock ticks (100 per second on Linux).
    let tick = |i: usize| f.get(i).copied().unwrap_or(f64::NAN) / 100.0;
    (tick(11), tick(12))
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_owned))
        .unwrap_or_else(|| "?".into())
}

/// Runs `f`, prints its wall and CPU time with the load before and after.
fn timed(name: &str, f: impl FnOnce() -> SpatialMap<6>) -> SpatialMap<6> {
    let load0 = load();
    let (u0, s0) = cpu_seconds();
    let t = Instant::now();
    let map = f();
    let wall = t.elapsed().as_secs_f64();
    let (u1, s1) = cpu_seconds();
    let cpu = (u1 - u0) + (s1 - s0);
    // Every evaluation is one IK solve and, when reachable, one path.
    let paths = map.evaluations;
    println!(
        "{name:>9}: wall {wall:6.2} s, user {:6.2} s, sys {:4.2} s, {:5.1} attitudes per CPU-second, {:5.1} per wall second (load {load0} -> {})",
        u1 - u0,
        s1 - s0,
        f64::from(paths) / cpu,
        f64::from(paths) / wall,
        load()
    );
    map
}

fn main() {
    let n: u32 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(10_000);
    let example = common::Example::build();
    let problem = example.problem();
    let refine = common::REFINE;
    println!(
        "spatial map of {n} attitudes, 20 refinement rounds, {} rayon threads",
        rayon::current_num_threads()
    );
    let ser = timed("serial", || {
        let mut sp = SpatialPlanner::try_new(problem).expect("planner");
        sp.map_attitudes(n, &refine, |_, _| {}).expect("map")
    });
    let par = timed("parallel", || {
        map_attitudes::<6, 10>(problem, Task::FULL, NullSpace::OFF, n, &refine, |_, _| {})
            .expect("map")
    });
    let same = format!("{ser:?}") == format!("{par:?}");
    println!(
        "{} reachable, {} feasible, {} evaluations; serial and parallel maps identical: {same}",
        ser.reachable, ser.feasible, ser.evaluations
    );
    assert!(same, "the parallel map differs from the serial one");
}

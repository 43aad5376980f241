//! The spatial attitude map on every core of the ground machine (rayon),
//! giving exactly the map of the serial core function
//! [`SpatialPlanner::map_attitudes`] run by a fresh planner built with
//! [`SpatialPlanner::try_with_task`] from the same problem, task and
//! null-space motion, for any joint count `N` (state size `D = N + 4`).
//! `dsguard plan` maps SO(3) through it.
//!
//! The grid `0..n` is cut into chunks of [`CHUNK`] attitudes; each chunk
//! has its own planner (its own IK seed memory and evaluation workspace)
//! and runs on a rayon worker. The only state the serial map carries from
//! one attitude to the next is the planner's memory of the last IK
//! solution found (its fifth seed, tried after the problem's seed and its
//! three turned variants, none of which depend on history). So a chunk
//! starting at grid index `i0` first rebuilds that memory as the serial
//! run would hold it at `i0`:
//!
//! ```text
//! j  = the largest index < i0 whose start pose a planner with no memory reaches
//!      (its solution is the serial one: the history-free seeds found it)
//! replay initial_q for j+1 .. i0-1 in order (where the serial run needed the memory)
//! ```
//!
//! and then evaluates its own attitudes in order. With no such `j` the
//! serial memory at `i0` is empty too. The warm-up costs one IK solve per
//! chunk when the attitude just before it is reachable from the seeds, up
//! to `i0` of them in a map with long unreachable stretches.
//!
//! The calling thread takes the chunks' candidates in grid order: the
//! counts and the best grid attitude are accumulated by the serial rule
//! (the first strictly better [`Candidate::score`] wins), `on_sample` sees every index
//! in order (progress, per-candidate output), and the first error in grid
//! order is returned, as the serial loop would. The refinement (the
//! pattern search of [`SpatialPlanner::refine_best`]) then polls each
//! round's six neighbours on all cores ([`SpatialPlanner::refine_with`]):
//! every neighbour is evaluated from its centre's configuration, by a copy
//! of the planner, so the round's candidates are the serial ones whatever
//! thread ran them. The core stays single-threaded; this module is
//! host-only.
//!
//! # Scan (a) of the planar planners
//!
//! [`scan_margin`] runs the core's walk of algorithm (a)
//! ([`dsguard::planner::planar::scan::scan_walk`]) from tables filled on
//! all cores, in three passes:
//!
//! ```text
//! 1. g(k 2 pi / scan) for k = 0..scan                 (parallel, one run each)
//! 2. a walk over those values that records the brackets (k, bracket)
//!    it would refine (their results do not steer the walk)
//! 3. each bracket refined by the core's refine_root    (parallel, Illinois)
//! 4. the walk again, answered from the tables; its dip searches (a feasible
//!    grid point not above its feasible neighbours) run serially here
//! ```
//!
//! The fourth pass asks for the same numbers in the same order as the
//! serial scan, so the solution, its run count and the first error are the
//! serial ones; work after an error is done ahead and discarded.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use dsguard::frames::Attitude;
use dsguard::motion::NullSpace;
use dsguard::planner::planar::scan::{
    refine_dip, refine_root, scan_step, scan_walk, DipFound, MarginSource,
};
use dsguard::planner::planar::PlanarSolution;
use dsguard::planner::spatial::{
    super_fibonacci, Candidate, Refine, SpatialMap, SpatialPlanner, SpatialProblem,
};
use dsguard::planner::PlanError;
use dsguard::roots::Bracket;
use dsguard::Task;
use rayon::prelude::*;

/// Grid attitudes per chunk (work item) of [`map_attitudes`].
pub const CHUNK: u32 = 64;

/// [`SpatialPlanner::map_attitudes`] for `problem`, `task` and `null` on
/// all cores, in chunks of [`CHUNK`]: the same map, candidates and errors
/// (module doc).
///
/// # Errors
/// As [`SpatialPlanner::try_with_task`] and [`SpatialPlanner::map_attitudes`].
pub fn map_attitudes<const N: usize, const D: usize>(
    problem: SpatialProblem<'_, N>,
    task: Task,
    null: NullSpace,
    n: u32,
    refine: &Refine,
    on_sample: impl FnMut(u32, &Candidate<N>),
) -> Result<SpatialMap<N>, PlanError> {
    map_attitudes_in_chunks::<N, D>(problem, task, null, n, refine, CHUNK, on_sample)
}

/// One chunk's results: its candidates in grid order, the first error (the
/// chunk stops there) and its planner afterwards.
struct Chunk<'a, const N: usize, const D: usize> {
    candidates: Vec<Candidate<N>>,
    error: Option<PlanError>,
    planner: Option<SpatialPlanner<'a, N, D>>,
}

/// [`map_attitudes`] with chunks of `chunk` attitudes (`0` is taken as 1).
///
/// # Errors
/// As [`map_attitudes`].
pub fn map_attitudes_in_chunks<const N: usize, const D: usize>(
    problem: SpatialProblem<'_, N>,
    task: Task,
    null: NullSpace,
    n: u32,
    refine: &Refine,
    chunk: u32,
    mut on_sample: impl FnMut(u32, &Candidate<N>),
) -> Result<SpatialMap<N>, PlanError> {
    let mut planner = SpatialPlanner::<N, D>::try_with_task(problem, task, null)?;
    let mut out = SpatialMap::<N>::empty(n)?;
    let chunk = chunk.max(1);
    let chunks = n.div_ceil(chunk);
    let s0 = problem.s0;
    let stop = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<(u32, Chunk<'_, N, D>)>();
    let mut first_error = None;
    std::thread::scope(|scope| {
        let stop = &stop;
        scope.spawn(move || {
            (0..chunks).into_par_iter().for_each_with(tx, |tx, k| {
                if stop.load(Ordering::Relaxed) {
                    return;
                }
                let lo = k * chunk;
                let hi = lo.saturating_add(chunk).min(n);
                // A closed receiver means the caller stopped at an error.
                let _ = tx.send((k, map_chunk(problem, task, null, n, lo, hi)));
            });
        });
        // Chunks arrive in any order; they are taken in grid order.
        let mut waiting = BTreeMap::new();
        let mut next = 0;
        for (k, c) in rx.iter() {
            waiting.insert(k, c);
            while let Some(c) = waiting.remove(&next) {
                let i0 = next * chunk;
                for (i, cand) in (i0..).zip(c.candidates.iter()) {
                    out.evaluations += 1;
                    out.reachable += u32::from(cand.q0.is_some());
                    out.feasible += u32::from(cand.feasible());
                    if cand.q0.is_some()
                        && out.best_grid.is_none_or(|b| cand.score(s0) > b.score(s0))
                    {
                        out.best_grid = Some(*cand);
                    }
                    on_sample(i, cand);
                }
                if let Some(e) = c.error {
                    first_error = Some(e);
                    stop.store(true, Ordering::Relaxed);
                    return;
                }
                if let Some(p) = c.planner.filter(|_| next + 1 == chunks) {
                    planner = p;
                }
                next += 1;
            }
        }
    });
    if let Some(e) = first_error {
        return Err(e);
    }
    let Some(best) = out.best_grid else {
        return Ok(out);
    };
    let (best, evaluations) = planner.refine_with(best, n, refine, poll_parallel)?;
    out.evaluations += evaluations;
    out.best = Some(best);
    Ok(out)
}

/// One refinement round's poll on all cores: each neighbour evaluated by a
/// copy of `planner` from the centre's configuration `hint` (as the serial
/// [`SpatialPlanner::refine_best`] does), the candidates in neighbour order
/// or the first error in that order.
fn poll_parallel<const N: usize, const D: usize>(
    planner: &mut SpatialPlanner<'_, N, D>,
    neighbours: &[Attitude; 6],
    hint: Option<[f64; N]>,
) -> Result<[Option<Candidate<N>>; 6], PlanError> {
    let base = *planner;
    let results: Vec<Result<Candidate<N>, PlanError>> = neighbours
        .par_iter()
        .map(|att| {
            let mut copy = base;
            copy.evaluate_near(att, hint)
        })
        .collect();
    let mut out = [None; 6];
    for (slot, r) in out.iter_mut().zip(results) {
        *slot = Some(r?);
    }
    Ok(out)
}

/// Evaluates grid indices `lo..hi` of `n` with a planner of its own, its IK
/// memory first brought to the serial run's state at `lo` (module doc).
fn map_chunk<'a, const N: usize, const D: usize>(
    problem: SpatialProblem<'a, N>,
    task: Task,
    null: NullSpace,
    n: u32,
    lo: u32,
    hi: u32,
) -> Chunk<'a, N, D> {
    let mut planner = match SpatialPlanner::<N, D>::try_with_task(problem, task, null) {
        Ok(p) => p,
        Err(e) => {
            return Chunk {
                candidates: Vec::new(),
                error: Some(e),
                planner: None,
            }
        }
    };
    // The newest earlier attitude reached without memory (a probe that
    // fails leaves the memory empty), then the replay up to `lo`.
    if let Some(j) = (0..lo)
        .rev()
        .find(|&j| planner.initial_q(&super_fibonacci(j, n)).is_some())
    {
        for i in j + 1..lo {
            let _ = planner.initial_q(&super_fibonacci(i, n));
        }
    }
    let mut candidates = Vec::with_capacity((hi - lo) as usize);
    let mut error = None;
    for i in lo..hi {
        match planner.evaluate(&super_fibonacci(i, n), &mut []) {
            Ok((c, _)) => candidates.push(c),
            Err(e) => {
                error = Some(e);
                break;
            }
        }
    }
    Chunk {
        candidates,
        error,
        planner: Some(planner),
    }
}

/// Algorithm (a) on the worst-margin function `g_of` (as
/// [`dsguard::planner::planar::scan::scan_margin`], e.g. `|th|
/// planner.worst_margin(th)`) on all cores: the serial solution, run count
/// and first error (module doc).
///
/// # Errors
/// As [`dsguard::planner::planar::scan::scan_margin`].
pub fn scan_margin<G>(g_of: G, scan: u32, tol: f64) -> Result<PlanarSolution, PlanError>
where
    G: Fn(f64) -> Result<(f64, f64), PlanError> + Sync,
{
    let step = scan_step(scan, tol)?;
    let grid: Vec<Result<f64, PlanError>> = (0..scan)
        .into_par_iter()
        .map(|k| g_of(f64::from(k) * step).map(|(g, _)| g))
        .collect();
    let mut dry = Brackets {
        g_of: &g_of,
        grid: &grid,
        found: Vec::new(),
    };
    // Its result is meaningless (placeholder roots); only `found` is used.
    let _ = scan_walk(&mut dry, scan, tol);
    let roots: BTreeMap<u32, RootResult> = dry
        .found
        .par_iter()
        .map(|&(k, b)| (k, refine_root(&mut |th| g_of(th), b, tol)))
        .collect();
    scan_walk(
        &mut Tables {
            g_of: &g_of,
            grid: &grid,
            roots,
        },
        scan,
        tol,
    )
}

/// A refined bracket: root (rad), path time (s), runs; or the error.
type RootResult = Result<(f64, f64, u32), PlanError>;

/// Pass 2 of [`scan_margin`]: the grid from the table, each bracket met
/// recorded and answered with its midpoint.
struct Brackets<'t, G> {
    g_of: &'t G,
    grid: &'t [Result<f64, PlanError>],
    found: Vec<(u32, Bracket)>,
}

impl<G: Fn(f64) -> Result<(f64, f64), PlanError>> MarginSource for Brackets<'_, G> {
    fn grid(&mut self, k: u32, theta: f64) -> Result<f64, PlanError> {
        table_value(self.g_of, self.grid, k, theta)
    }
    fn root(&mut self, k: u32, bracket: Bracket, _tol: f64) -> RootResult {
        self.found.push((k, bracket));
        Ok((0.5 * (bracket.lo().0 + bracket.hi().0), 0.0, 0))
    }
    fn dip(&mut self, _k: u32, _lo: (f64, f64), _hi: (f64, f64), _tol: f64) -> DipResult {
        // A placeholder: the dips are searched serially in pass 4.
        Ok(DipFound {
            roots: None,
            runs: 0,
        })
    }
}

/// The grid table's entry `k`, computed on the spot if the table lacks it
/// (the walk asks only for `k < scan`, the table's length).
fn table_value<G: Fn(f64) -> Result<(f64, f64), PlanError>>(
    g_of: &G,
    grid: &[Result<f64, PlanError>],
    k: u32,
    theta: f64,
) -> Result<f64, PlanError> {
    match grid.get(k as usize) {
        Some(v) => *v,
        None => g_of(theta).map(|(g, _)| g),
    }
}

/// Pass 4 of [`scan_margin`]: every answer from the tables (a bracket not
/// in the table, which pass 2 rules out, is refined on the spot).
struct Tables<'t, G> {
    g_of: &'t G,
    grid: &'t [Result<f64, PlanError>],
    roots: BTreeMap<u32, RootResult>,
}

impl<G: Fn(f64) -> Result<(f64, f64), PlanError>> MarginSource for Tables<'_, G> {
    fn grid(&mut self, k: u32, theta: f64) -> Result<f64, PlanError> {
        table_value(self.g_of, self.grid, k, theta)
    }
    fn root(&mut self, k: u32, bracket: Bracket, tol: f64) -> RootResult {
        match self.roots.remove(&k) {
            Some(r) => r,
            None => refine_root(&mut |th| (self.g_of)(th), bracket, tol),
        }
    }
    fn dip(&mut self, _k: u32, lo: (f64, f64), hi: (f64, f64), tol: f64) -> DipResult {
        refine_dip(&mut |th| (self.g_of)(th), lo, hi, tol)
    }
}

/// A dip search's answer, or the error.
type DipResult = Result<DipFound, PlanError>;

#[cfg(test)]
mod tests {
    use super::*;
    use dsguard::follow::Tolerance;
    use dsguard::frames::{Attitude, Vec3};
    use dsguard::ik::IkLimits;
    use dsguard::path::SpatialLine;
    use dsguard::planner::spatial::MAX_GRID;
    use dsguard::rotation::quat_from_rotation;
    use dsguard::{robots, Evaluation, RobotModel};

    const SEED: [f64; 6] = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];

    /// A short path from the seed's end-effector pose.
    fn line(m: &RobotModel<6>) -> SpatialLine {
        let mut ev = Evaluation::<6>::new();
        ev.update(m, &SEED).unwrap();
        let k = ev.kinematics();
        let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
        let qb = Attitude::from_axis_angle(&Vec3::z(), 0.4).mul(&qa);
        SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, 20.0).unwrap()
    }

    /// Few IK iterations: some attitudes are reached only from the memory
    /// of the last solution, some not at all, so the chunks' warm-up
    /// matters.
    fn problem<'a>(m: &'a RobotModel<6>, path: &'a SpatialLine, s0: f64) -> SpatialProblem<'a> {
        SpatialProblem {
            model: m,
            path,
            h: Vec3::new(0.5, 0.3, 0.1),
            s0,
            tol: Tolerance::for_steps(20.0, 20),
            seed: SEED,
            branch: None,
            ik: IkLimits {
                max_iterations: 8,
                ..IkLimits::default()
            },
        }
    }

    /// The serial map and every candidate, as text (f64 `Debug` prints the
    /// shortest representation that reads back to the same bits).
    fn serial(
        problem: SpatialProblem<'_>,
        task: Task,
        null: NullSpace,
        n: u32,
        refine: &Refine,
    ) -> (String, Vec<String>) {
        let mut all = Vec::new();
        let mut p = SpatialPlanner::<6, 10>::try_with_task(problem, task, null).unwrap();
        let map = p
            .map_attitudes(n, refine, |i, c| all.push(format!("{i} {c:?}")))
            .unwrap();
        (format!("{map:?}"), all)
    }

    /// Asserts the parallel map equals the serial one for each chunk size;
    /// returns the number of reachable grid attitudes.
    fn assert_identical(
        problem: SpatialProblem<'_>,
        task: Task,
        null: NullSpace,
        n: u32,
        refine: &Refine,
        chunks: &[u32],
    ) -> usize {
        let (map_s, all_s) = serial(problem, task, null, n, refine);
        for &chunk in chunks {
            let mut all_p = Vec::new();
            let map_p =
                map_attitudes_in_chunks::<6, 10>(problem, task, null, n, refine, chunk, |i, c| {
                    all_p.push(format!("{i} {c:?}"))
                })
                .unwrap();
            assert_eq!(format!("{map_p:?}"), map_s, "chunk {chunk}");
            assert_eq!(all_p, all_s, "chunk {chunk}");
        }
        all_s.iter().filter(|c| !c.contains("q0: None")).count()
    }

    #[test]
    fn parallel_map_is_byte_identical_to_the_serial_one() {
        let m = robots::spatial6().unwrap();
        let path = line(&m);
        let (n, refine) = (
            60,
            Refine {
                rounds: 3,
                step: 0.0,
            },
        );
        let problem = problem(&m, &path, -1.0e6);
        let (task, null) = (Task::FULL, NullSpace::OFF);
        let reachable = assert_identical(problem, task, null, n, &refine, &[1, 7, 64]);
        assert!(
            reachable > 0 && reachable < n as usize,
            "{reachable} of {n} reachable: the case does not exercise the warm-up"
        );
        // The same errors as the serial map.
        assert!(matches!(
            map_attitudes::<6, 10>(problem, task, null, 0, &refine, |_, _| {}),
            Err(PlanError::BadParameter { name: "n", .. })
        ));
        assert!(matches!(
            map_attitudes::<6, 10>(problem, task, null, MAX_GRID + 1, &refine, |_, _| {}),
            Err(PlanError::BadParameter { name: "n", .. })
        ));
        // The chunks' planners are built with the run's task: a margin the
        // redundant position task cannot guard is refused as serially.
        let climb = NullSpace::climbing(0.5);
        assert!(matches!(
            map_attitudes::<6, 10>(problem, Task::POSITION, climb, n, &refine, |_, _| {}),
            Err(PlanError::Task(_))
        ));
    }
}

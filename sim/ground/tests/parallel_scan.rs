//! Scan (a) on all cores ([`dsguard_ground::parallel::scan_margin`]) gives
//! the serial core scan's solution byte for byte (`Debug` prints each f64
//! so that it reads back to the same bits), run count included, and the
//! same first error: on the planar example (3-joint planner and the any-arm
//! planner) and on cheap synthetic margin functions that put errors on the
//! grid, inside a bracket refinement, and beyond the boundary capacity.

use core::f64::consts::PI;

use dsguard::follow::Tolerance;
use dsguard::ik::Elbow;
use dsguard::motion::NullSpace;
use dsguard::planner::planar::scan::scan_margin as serial_scan;
use dsguard::planner::planar::{
    PlanarPlanner, PlanarProblem, PlanarSolution, Start, TaskPlanner, TaskProblem,
};
use dsguard::planner::PlanError;
use dsguard::{robots, Task};
use dsguard_ground::parallel::scan_margin;

type Solved = Result<PlanarSolution, PlanError>;

/// Asserts both scans print the same; returns the serial result.
fn same<G>(g: G, scan: u32, tol: f64) -> Solved
where
    G: Fn(f64) -> Result<(f64, f64), PlanError> + Sync,
{
    let serial = serial_scan(&g, scan, tol);
    let parallel = scan_margin(&g, scan, tol);
    assert_eq!(
        format!("{parallel:?}"),
        format!("{serial:?}"),
        "scan {scan}"
    );
    serial
}

#[test]
fn the_planar_example_scans_identically() {
    let m = robots::planar3().unwrap();
    let path = robots::planar3_example_path().unwrap();
    let tol = Tolerance::for_steps(path.t_f(), 100);
    let s0 = robots::PLANAR3_EXAMPLE_S0;
    let h_z = robots::PLANAR3_EXAMPLE_H_Z;
    let planar = PlanarPlanner::try_new(PlanarProblem {
        model: &m,
        path: &path,
        h_z,
        s0,
        elbow: Elbow::Positive,
        tol,
    })
    .unwrap();
    let a = same(|th| planar.worst_margin(th), 72, 1e-9).unwrap();
    assert_eq!(
        format!("{a:?}"),
        format!("{:?}", planar.feasible_by_scan(72, 1e-9).unwrap())
    );
    // A proper set: its boundaries were refined (runs beyond the grid).
    assert!(a.candidates.len() >= 2 && !a.set.is_full(), "{a:?}");
    assert!(a.runs > 72 + 4, "{} runs", a.runs);
    let general = TaskPlanner::<3, 4>::try_new(TaskProblem {
        model: &m,
        path: &path,
        task: Task::PLANAR_POSE,
        h_z,
        s0,
        tol,
        start: Start::ClosedForm(Elbow::Positive),
        null: NullSpace::OFF,
    })
    .unwrap();
    let b = same(|th| general.worst_margin(th), 72, 1e-9).unwrap();
    assert_eq!(b.candidates.len(), a.candidates.len(), "{b:?}");
}

/// `cos(w theta) - 0.2`: `2 w` sign changes over a turn, no run needed.
fn wave(w: f64) -> impl Fn(f64) -> Result<(f64, f64), PlanError> + Sync {
    move |th| Ok((libm::cos(w * th) - 0.2, th))
}

fn failure(th: f64) -> PlanError {
    PlanError::BadParameter {
        name: "synthetic",
        value: th,
    }
}

#[test]
fn synthetic_scans_and_their_errors_are_the_serial_ones() {
    let step = 2.0 * PI / 60.0;
    let on_grid = |th: f64| (th / step - libm::round(th / step)).abs() < 1e-9;
    // Six boundaries, three arcs.
    let ok = same(wave(3.0), 60, 1e-12).unwrap();
    assert_eq!(ok.candidates.len(), 6, "{ok:?}");
    for c in ok.candidates.iter() {
        let g = libm::cos(3.0 * c.theta_in) - 0.2;
        assert!(g.abs() < 1e-9, "g = {g:e} at a root");
    }
    // A grid error after the first bracket, and a refinement error in it:
    // the refinement comes first in the serial order.
    let g = |th: f64| {
        if th > 3.0 || !on_grid(th) {
            Err(failure(th))
        } else {
            wave(3.0)(th)
        }
    };
    let e = same(g, 60, 1e-12).unwrap_err();
    assert!(
        matches!(e, PlanError::BadParameter { value, .. } if value < 3.0),
        "{e:?}"
    );
    // A grid error alone: the first grid point past 3 rad.
    let g = |th: f64| {
        if th > 3.0 {
            Err(failure(th))
        } else {
            wave(0.2)(th)
        }
    };
    let e = same(g, 60, 1e-12).unwrap_err();
    assert!(
        matches!(e, PlanError::BadParameter { value, .. } if value > 3.0 && value < 3.0 + step),
        "{e:?}"
    );
    // 80 boundaries for a capacity of 64.
    assert!(matches!(
        same(wave(40.0), 400, 1e-9),
        Err(PlanError::TooManyCandidates { .. })
    ));
    // Bad parameters.
    for (scan, tol) in [(2, 1e-9), (60, 0.0), (60, f64::NAN)] {
        assert!(matches!(
            same(wave(3.0), scan, tol),
            Err(PlanError::BadParameter { .. })
        ));
    }
}

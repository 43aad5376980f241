//! `SpatialMap::empty`: the one starting point of the serial and the
//! parallel spatial map (grid size checked, every count zero).

use dsguard::planner::spatial::{SpatialMap, MAX_GRID};
use dsguard::planner::PlanError;

#[test]
fn an_empty_map_counts_nothing_yet() {
    let m = SpatialMap::<7>::empty(250).unwrap();
    assert_eq!(m.samples, 250);
    assert_eq!((m.reachable, m.feasible, m.evaluations), (0, 0, 0));
    assert!(m.best_grid.is_none() && m.best.is_none());
    assert_eq!(m.feasible_fraction(), 0.0);
    assert_eq!(SpatialMap::<6>::empty(MAX_GRID).unwrap().samples, MAX_GRID);
}

#[test]
fn a_grid_size_outside_one_to_max_grid_is_refused_naming_n() {
    for n in [0, MAX_GRID + 1, u32::MAX] {
        match SpatialMap::<6>::empty(n) {
            Err(PlanError::BadParameter { name: "n", value }) => assert_eq!(value, f64::from(n)),
            other => panic!("n = {n}: {other:?}"),
        }
    }
}

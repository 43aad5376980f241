//! Two runs of the same motion by two routes that agree to round-off: the
//! core's follower (the inboard route for the full spatial task, the base
//! rate from the end-effector's angular-velocity rows) and a biased flow at
//! zero bias (the control's rates, the base rate from the momentum at the
//! true joints). The round-off differences reach the step-size control
//! (its error estimate is a difference of nearly equal numbers), so the
//! two runs may take different steps; they must still end the same way,
//! reach the same verdict and agree within the integration's accuracy.

use dsguard::follow::Run;

/// Relative tolerance of the final state and of the refined worst margin
/// (over `|S0|`): far above the routes' round-off, far below any change a
/// real difference between the flows would make (a bias of 1e-6 rad moves
/// the worst margin by ~1e-6 relative).
pub const REL: f64 = 1e-7;

/// Panics, naming the field, where the runs differ beyond the tolerances;
/// `s0` is the run's margin level.
pub fn assert_same_run<const D: usize>(a: &Run<D>, b: &Run<D>, s0: f64) {
    println!(
        "runs: {} / {} steps, worst margin {:e} / {:e}",
        a.steps_taken, b.steps_taken, a.worst_margin.0, b.worst_margin.0
    );
    assert_eq!(
        a.outcome.name(),
        b.outcome.name(),
        "outcomes differ: {a:?} {b:?}"
    );
    assert_eq!(a.feasible(), b.feasible());
    assert!(
        (a.worst_margin.0 - b.worst_margin.0).abs() <= REL * s0.abs(),
        "worst margin {:?} vs {:?}",
        a.worst_margin,
        b.worst_margin
    );
    // Where a run ends at a singularity the state there is ill-conditioned
    // (the rates grow without bound): only the event time is compared.
    let tol_t = 1e-6 * a.t_final.abs().max(1.0);
    assert!(
        (a.t_final - b.t_final).abs() <= tol_t,
        "{} vs {}",
        a.t_final,
        b.t_final
    );
    if a.outcome.name() != "completed" {
        return;
    }
    for (x, y) in a.final_state.iter().zip(b.final_state.iter()) {
        assert!(
            (x - y).abs() <= REL * x.abs().max(1.0),
            "final state {:?} vs {:?}",
            a.final_state,
            b.final_state
        );
    }
}

//! The planar `J*p` formed on demand (`PlanarEvaluation::jstar_base`,
//! `jstar_task`) and the inboard factor made once per update: `J*p`
//! against its definition `J12p - J11p Dq_z / D_zz` assembled here from
//! the stored `dp_E/dq`, `Dq_z` and `D_zz`; the same bits on every call
//! and from the route that forms it in the update (a task other than the
//! pose task); zeros before the first update and after an error; and the
//! errors of the rates and solves that now test their inputs only when
//! a solve fails.

mod planar_common;

use dsguard::motion::{planar_resolved_rates, MotionError};
use dsguard::{EvalError, PlanarEvaluation, Task};
use nalgebra::SMatrix;
use planar_common::{random_planar, Rng};

/// `J*p` from its definition: `xy` rows `dp_E/dq - perp(p_E) Dq_z / D_zz`,
/// `wz` row `s - Dq_z / D_zz`.
fn by_definition<const N: usize>(e: &PlanarEvaluation<N>) -> SMatrix<f64, 3, N> {
    let k = e.kinematics();
    let dpe = k.dpe_dq();
    let pe = e.p_e_base();
    SMatrix::from_fn(|i, j| {
        let w = e.dq_z()[j] / e.d_zz();
        match i {
            0 => dpe[j].x + pe.y * w,
            1 => dpe[j].y - pe.x * w,
            _ => e.axis_sign()[j] - w,
        }
    })
}

#[test]
fn jstar_on_demand_matches_its_definition_and_the_update_route() {
    let mut r = Rng(20261224);
    let mut worst = 0.0f64;
    for _ in 0..400 {
        let p = random_planar::<3>(&mut r);
        let q = [r.u() * 3.2, r.u() * 3.2, r.u() * 3.2];
        let mut e = PlanarEvaluation::new();
        e.update(&p, &q).unwrap();
        assert!(e.is_inboard());
        let j = e.jstar_base();
        assert!(j.iter().all(|v| v.is_finite()));
        // The same bits on every call, and jstar_task is the same matrix.
        assert_eq!(e.jstar_base(), j);
        assert_eq!(e.jstar_task(), j);
        let def = by_definition(&e);
        let scale = def.amax().max(1.0);
        let dev = (j - def).amax() / scale;
        worst = worst.max(dev);
        assert!(dev <= 1e-13, "{dev:e}\n{j}\n{def}");
        // The position task forms J*p in the update (not inboard): the
        // same function of the same numbers, so the same bits.
        let mut et = PlanarEvaluation::<3>::with_task(Task::PLANAR_POSITION).unwrap();
        et.update(&p, &q).unwrap();
        assert!(!et.is_inboard());
        assert_eq!(et.jstar_base(), j);
        let jt = et.jstar_task();
        assert_eq!(jt.row(0), j.row(0));
        assert_eq!(jt.row(1), j.row(1));
        assert_eq!(jt.row(2), SMatrix::<f64, 1, 3>::zeros());
        // The pose task on four joints (redundant, not inboard).
        let p4 = random_planar::<4>(&mut r);
        let q4 = [r.u() * 3.2, r.u() * 3.2, r.u() * 3.2, r.u() * 3.2];
        let mut e4 = PlanarEvaluation::<4>::empty();
        e4.update(&p4, &q4).unwrap();
        assert_eq!(e4.jstar_task(), e4.jstar_base());
        let def4 = by_definition(&e4);
        assert!((e4.jstar_base() - def4).amax() <= 1e-13 * def4.amax().max(1.0));
    }
    println!("largest deviation from the definition: {worst:.1e} of the largest entry");
}

#[test]
fn jstar_reads_zero_before_the_first_update_and_after_an_error() {
    let p = dsguard::robots::planar3().unwrap();
    let mut e = PlanarEvaluation::new();
    assert_eq!(e.jstar_base(), SMatrix::<f64, 3, 3>::zeros());
    assert_eq!(e.jstar_task(), SMatrix::<f64, 3, 3>::zeros());
    e.update(&p, &[0.4, 1.2, -0.8]).unwrap();
    assert!(e.jstar_base().amax() > 0.1);
    assert_eq!(
        e.update(&p, &[0.4, 1.2, f64::INFINITY]),
        Err(EvalError::NonFiniteJoint(2))
    );
    assert_eq!(e.jstar_base(), SMatrix::<f64, 3, 3>::zeros());
    assert_eq!(e.jstar_task(), SMatrix::<f64, 3, 3>::zeros());
    assert_eq!(e.sigma_min(), Ok(0.0));
    assert_eq!(e.jstar_inertial(0.3), SMatrix::<f64, 3, 3>::zeros());
}

#[test]
fn rates_and_solves_tell_bad_inputs_from_singular_and_overflowing_ones() {
    use MotionError::{NonFiniteInput, NonFiniteResult, SingularJacobian};
    let p = dsguard::robots::planar3().unwrap();
    let mut e = PlanarEvaluation::new();
    e.update(&p, &[0.4, 1.2, -0.8]).unwrap();
    let ok = planar_resolved_rates(&e, 0.7, 2.0, &[0.01, -0.02, 0.03]).unwrap();
    assert!(ok.qdot.iter().all(|v| v.is_finite()) && ok.omega0.is_finite());
    // Every non-finite input, in each position, on a regular configuration.
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(
            planar_resolved_rates(&e, bad, 2.0, &[0.01, -0.02, 0.03]),
            Err(NonFiniteInput)
        );
        assert_eq!(
            planar_resolved_rates(&e, 0.7, bad, &[0.01, -0.02, 0.03]),
            Err(NonFiniteInput)
        );
        for i in 0..3 {
            let mut tw = [0.01, -0.02, 0.03];
            tw[i] = bad;
            assert_eq!(
                planar_resolved_rates(&e, 0.7, 2.0, &tw),
                Err(NonFiniteInput),
                "{i}"
            );
            assert_eq!(e.solve_task(&tw), None, "{i}");
        }
    }
    // Finite but huge inputs overflow inside the solve: a non-finite
    // result, not a bad input.
    assert_eq!(
        planar_resolved_rates(&e, 0.7, 1e308, &[1e308, -1e308, 1e308]),
        Err(NonFiniteResult)
    );
    assert_eq!(e.solve_task(&[1e308, -1e308, 1e308]), None);
    // A singular factor (after an error): a bad input is still reported
    // as such, a good one as singular.
    assert!(e.update(&p, &[f64::NAN, 1.2, -0.8]).is_err());
    assert_eq!(
        planar_resolved_rates(&e, 0.7, 2.0, &[0.01, -0.02, 0.03]),
        Err(SingularJacobian)
    );
    assert_eq!(
        planar_resolved_rates(&e, f64::NAN, 2.0, &[0.01, -0.02, 0.03]),
        Err(NonFiniteInput)
    );
    assert_eq!(
        planar_resolved_rates(&e, 0.7, 2.0, &[0.01, f64::INFINITY, 0.03]),
        Err(NonFiniteInput)
    );
}

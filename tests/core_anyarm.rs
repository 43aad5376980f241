//! Arms of any joint count and any task: spatial N = 1..=7, planar N =
//! 2..=4, on random chains from the deterministic generators of
//! `core_common` (proptest supplies the numbers).
//!
//! Independent routes, as in `core_proptest`: the angular momentum summed
//! body by body from finite differences of the inertial poses, and `J*`
//! built from finite differences only (unit motions, base rate from the
//! finite-difference momentum). Central differences with step 1e-6 are good
//! to about 1e-9 relative; the tolerances below are 1e-8 (momentum, twist)
//! and 1e-7 (the measure, a product of up to six such columns), relative to
//! the natural scale of each quantity (norms for vectors, `det D` times the
//! product of the task-row norms for the measure, Hadamard's bound).

mod core_common;

use core_common::*;
use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::genjac::{measure_gradient, GRADIENT_STEP};
use dsguard::motion::{
    base_rate, ee_twist, planar_ee_twist, planar_resolved_rates, redundant_rates, resolved_rates,
    NullSpace,
};
use dsguard::{Evaluation, PlanarEvaluation, PlanarModel, RobotModel, Row, Task, TaskError};
use nalgebra::{DMatrix, SMatrix};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;

fn numbers() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(-1.0f64..1.0, 200)
}

/// The tasks an `N`-joint spatial arm can follow among full, position and
/// an explicit three-row list.
fn spatial_tasks(n: usize) -> Vec<Task> {
    let mixed = Task::try_new(&[Row::Wz, Row::Vx, Row::Wy]).unwrap();
    [Task::FULL, Task::POSITION, mixed]
        .into_iter()
        .filter(|t| t.dim() <= n)
        .collect()
}

/// `det D` times the product of the norms of the first `m` rows of `j`:
/// Hadamard's bound on `|S|`, the scale of its rounding error.
fn s_scale<const R: usize, const N: usize>(det_d: f64, j: &SMatrix<f64, R, N>, m: usize) -> f64 {
    det_d.abs() * (0..m).map(|r| j.row(r).norm()).product::<f64>()
}

/// The measure from its definition with nalgebra's determinant: `det D
/// det J_t` (square) or `det D sqrt(det(J_t J_t^T))` (redundant).
fn s_by_definition(det_d: f64, jt: &DMatrix<f64>) -> f64 {
    if jt.nrows() == jt.ncols() {
        det_d * jt.determinant()
    } else {
        det_d * (jt * jt.transpose()).determinant().max(0.0).sqrt()
    }
}

/// The rows of a 6 x N base-frame `J*` selected by `task`.
fn task_rows<const N: usize>(j: &SMatrix<f64, 6, N>, task: &Task) -> DMatrix<f64> {
    DMatrix::from_fn(task.dim(), N, |r, c| j[(task.rows()[r].index(), c)])
}

fn check_spatial<const N: usize>(d: &mut Draw) -> Result<(), TestCaseError> {
    let m = random_robot::<N>(d);
    let q: [f64; N] = d.angles();
    let qdot: [f64; N] = core::array::from_fn(|_| d.u() * 0.5);
    let w0 = d.vec3(0.1);
    let att = d.attitude();
    let h = d.vec3(50.0);

    // Momentum: the model's D and Dq against the body-by-body sum.
    let mut e = Evaluation::<N>::without_task();
    e.update(&m, &q).unwrap();
    let (h_fd, lin) = momentum_fd(&m, &att, &q, &qdot, &w0);
    let qd = SMatrix::<f64, N, 1>::from(qdot);
    let h_model = att.rotation() * (e.d() * w0 + e.dq() * qd);
    // Rounding of the pose differences: about eps / step (1e-10) relative
    // to positions, i.e. about 1e-10 tr(D) in momentum whatever the rates;
    // the floor allows ten times that.
    let floor = 1e-1 * e.d().trace();
    let scale = e.d().norm() * w0.norm() + e.dq().norm() * qd.norm() + floor;
    prop_assert!(
        (h_model - h_fd).norm() <= 1e-8 * scale,
        "N = {N}: h {h_model:?} vs body sum {h_fd:?}"
    );
    prop_assert!(lin.norm() <= 1e-8 * scale);

    // J* columns: the twist with the base rate that conserves h (h = 0 and
    // h != 0) against finite differences of the pose.
    for h in [Vec3::zeros(), h] {
        let h_base = att.rotation().transpose() * h;
        let w = base_rate(&e, &h_base, &qdot);
        let (h_w, _) = momentum_fd(&m, &att, &q, &qdot, &w);
        let scale_w = e.d().norm() * w.norm() + e.dq().norm() * qd.norm() + h.norm() + floor;
        prop_assert!(
            (h_w - h).norm() <= 1e-8 * scale_w,
            "N = {N}: momentum {h_w:?} vs {h:?} (scale {scale_w:e})"
        );
        let tw = ee_twist(&e, &att, &h, &qdot).unwrap();
        let fd = twist_fd(&m, &att, &q, &qdot, &w);
        prop_assert!(
            (tw - fd).norm() <= 1e-8 * (1.0 + fd.norm()),
            "N = {N}: twist {tw:?} vs FD {fd:?}"
        );
    }
    let (jstar_fd, det_d_fd) = jstar_fd(&m, &att, &q);
    let jn = e.jstar_base().norm();
    prop_assert!(
        (jstar_fd - e.jstar_base()).norm() <= 1e-8 * jn,
        "N = {N}: J* {:?} vs FD {jstar_fd:?}",
        e.jstar_base()
    );

    // The measure of every task the arm can follow: definition (nalgebra)
    // and finite differences (the whole J*_t and det D from poses only).
    for task in spatial_tasks(N) {
        let mut et = Evaluation::<N>::with_task(task).unwrap();
        et.update(&m, &q).unwrap();
        let meas = et.measures();
        let jt = task_rows(e.jstar_base(), &task);
        let scale = s_scale(meas.det_d, et.jstar_task(), task.dim());
        let def = s_by_definition(e.d().determinant(), &jt);
        let fd = s_by_definition(det_d_fd, &task_rows(&jstar_fd, &task));
        prop_assert!(
            (meas.s - def).abs() <= 1e-12 * scale,
            "N = {N} {task}: S {} vs definition {def} (scale {scale:e})",
            meas.s
        );
        prop_assert!(
            (meas.s - fd).abs() <= 1e-7 * scale,
            "N = {N} {task}: S {} vs FD {fd}",
            meas.s
        );
        prop_assert_eq!(et.is_redundant(), N > task.dim());
        if et.is_redundant() {
            prop_assert!(meas.s >= 0.0);
        }
        // The task twist is reproduced by the resolved rates (exact or
        // minimum-norm), whatever the other rows do.
        let target = Vec6::from_fn(|_, _| d.u() * 0.1);
        let r = resolved_rates(&et, &att, &h, &target).unwrap();
        let back = ee_twist(&et, &att, &h, &r.qdot).unwrap();
        let r0t = att.rotation().transpose();
        let (bb, tb) = (
            dsguard::motion::rotate_twist(&r0t, &back),
            dsguard::motion::rotate_twist(&r0t, &target),
        );
        let qn = r.qdot.iter().map(|x| x * x).sum::<f64>().sqrt();
        for row in task.rows() {
            let i = row.index();
            prop_assert!(
                (bb[i] - tb[i]).abs() <= 1e-11 * (jn * qn + target.norm() + h.norm()),
                "N = {N} {task} row {row}: {} vs {}",
                bb[i],
                tb[i]
            );
        }
    }
    Ok(())
}

fn check_planar<const N: usize>(d: &mut Draw) -> Result<(), TestCaseError> {
    let p: PlanarModel<N> = random_planar_n::<N>(d);
    let q: [f64; N] = d.angles();
    let theta0 = d.u() * 3.0;
    let att = Attitude::from_rot_z(theta0);
    let h_z = d.u() * 20.0;
    for task in [Task::PLANAR_POSE, Task::PLANAR_POSITION] {
        if task.dim() > N {
            prop_assert_eq!(
                PlanarEvaluation::<N>::with_task(task).err(),
                Some(TaskError::TooFewJoints { task, joints: N })
            );
            continue;
        }
        let mut ep = PlanarEvaluation::<N>::with_task(task).unwrap();
        ep.update(&p, &q).unwrap();
        // The planar J* is the [vx vy wz] rows of the spatial one, and
        // S_planar = D_zz / det D times the spatial measure of the same rows.
        let spatial_rows: Vec<Row> = task.rows().to_vec();
        let mut es = Evaluation::<N>::with_task(Task::try_new(&spatial_rows).unwrap()).unwrap();
        es.update(p.model(), &q).unwrap();
        let jn = es.jstar_base().norm();
        for (pr, sr) in [(0, 0), (1, 1), (2, 5)] {
            prop_assert!((ep.jstar_base().row(pr) - es.jstar_base().row(sr)).norm() <= 1e-12 * jn);
        }
        let (sp, ss) = (ep.measures().s, es.measures().s);
        let dzz = ep.d_zz();
        let scale = s_scale(dzz, &ep.jstar_task(), task.dim());
        prop_assert!(
            (sp - ss * dzz / es.measures().det_d).abs() <= 1e-11 * scale,
            "N = {N} {task}: planar {sp} vs spatial {ss}"
        );
        // Finite differences of the poses (h = 0 route).
        let (jfd, _) = jstar_fd(p.model(), &att, &q);
        let jt_fd = task_rows(&jfd, &Task::try_new(&spatial_rows).unwrap());
        let fd = s_by_definition(dzz, &jt_fd);
        prop_assert!(
            (sp - fd).abs() <= 1e-7 * scale,
            "N = {N} {task}: {sp} vs FD {fd}"
        );
        if N > task.dim() {
            prop_assert!(sp >= 0.0);
        }
        // Planar resolved rates reproduce the task rows.
        let target = [d.u() * 0.1, d.u() * 0.1, d.u() * 0.1];
        let r = planar_resolved_rates(&ep, theta0, h_z, &target).unwrap();
        let back = planar_ee_twist(&ep, theta0, h_z, &r.qdot);
        let qn = r.qdot.iter().map(|x| x * x).sum::<f64>().sqrt();
        for row in task.rows() {
            let i = row.planar_index().unwrap();
            prop_assert!((back[i] - target[i]).abs() <= 1e-11 * (jn * qn + 1.0 + h_z.abs()));
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 24,
        failure_persistence: None,
        // One fixed draw sequence: every run checks the same cases.
        rng_seed: RngSeed::Fixed(0x5eed_0014),
        ..ProptestConfig::default()
    })]

    #[test]
    fn spatial_1_to_4_momentum_twist_and_measure(v in numbers()) {
        let mut d = Draw::new(&v);
        check_spatial::<1>(&mut d)?;
        check_spatial::<2>(&mut d)?;
        check_spatial::<3>(&mut d)?;
        check_spatial::<4>(&mut d)?;
    }

    #[test]
    fn spatial_5_to_7_momentum_twist_and_measure(v in numbers()) {
        let mut d = Draw::new(&v);
        check_spatial::<5>(&mut d)?;
        check_spatial::<6>(&mut d)?;
        check_spatial::<7>(&mut d)?;
    }

    #[test]
    fn planar_2_to_4_measure_and_rates(v in numbers()) {
        let mut d = Draw::new(&v);
        check_planar::<2>(&mut d)?;
        check_planar::<3>(&mut d)?;
        check_planar::<4>(&mut d)?;
    }

    /// Near the stretched configuration `J*_t` loses rank: the redundant
    /// measure goes to zero continuously (linearly in the distance, one
    /// singular value vanishing) and is zero to round-off at it.
    #[test]
    fn redundant_measure_vanishes_continuously_at_a_rank_loss(v in numbers()) {
        let mut d = Draw::new(&v);
        check_rank_loss::<7>(&mut d, Task::FULL)?;
        check_rank_loss::<5>(&mut d, Task::POSITION)?;
        check_rank_loss::<4>(&mut d, Task::try_new(&[Row::Vx, Row::Wz]).unwrap())?;
    }
}

fn check_rank_loss<const N: usize>(d: &mut Draw, task: Task) -> Result<(), TestCaseError> {
    let m = stretched_robot::<N>(d);
    let dir: [f64; N] = core::array::from_fn(|_| 1.0 + 0.5 * d.u());
    let dn = dir.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut e = Evaluation::<N>::with_task(task).unwrap();
    let mut at = |eps: f64| {
        let q: [f64; N] = core::array::from_fn(|i| dir[i] / dn * eps);
        e.update(&m, &q).unwrap();
        (
            e.measures().s,
            s_scale(e.measures().det_d, e.jstar_task(), task.dim()),
        )
    };
    let (s0, scale0) = at(0.0);
    prop_assert!(
        s0.abs() <= 1e-13 * scale0,
        "{task}, N = {N}: S = {s0:e} at the rank loss (scale {scale0:e})"
    );
    let s: Vec<f64> = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7]
        .iter()
        .map(|&eps| at(eps).0)
        .collect();
    // S falls with every decade (S = a eps + b eps^2 + ...; at the larger
    // steps the higher-order terms can hold the ratio well above 0.1, so
    // only a fall by half is asked there), and at the smallest steps it is
    // linear (one singular value ~ eps): the last ratio is 0.1 to within
    // the second-order term.
    for w in s.windows(2) {
        prop_assert!(w[1] > 0.0 && w[1] / w[0] < 0.5, "{task}, N = {N}: S {s:?}");
    }
    let last = s[4] / s[3];
    prop_assert!((0.09..0.111).contains(&last), "{task}, N = {N}: S {s:?}");
    Ok(())
}

#[test]
fn too_few_joints_is_an_error_naming_the_task_and_the_count() {
    let e = Evaluation::<2>::with_task(Task::POSITION).err().unwrap();
    assert_eq!(
        e,
        TaskError::TooFewJoints {
            task: Task::POSITION,
            joints: 2
        }
    );
    let text = e.to_string();
    assert!(
        text.contains("[vx vy vz]") && text.contains("only 2 joints"),
        "{text}"
    );
    let e = Evaluation::<5>::with_task(Task::FULL).err().unwrap();
    assert!(e.to_string().contains("[vx vy vz wx wy wz]") && e.to_string().contains('5'));
    assert_eq!(
        PlanarEvaluation::<2>::with_task(Task::PLANAR_POSE).err(),
        Some(TaskError::TooFewJoints {
            task: Task::PLANAR_POSE,
            joints: 2
        })
    );
    assert_eq!(
        PlanarEvaluation::<3>::with_task(Task::FULL).err(),
        Some(TaskError::NotPlanar(Row::Vz))
    );
    // set_task refuses too and leaves the task as it was.
    let mut e6 = Evaluation::<6>::new();
    assert!(e6.set_task(Task::POSITION).is_ok());
    assert!(Evaluation::<1>::new().task().is_none());
    assert_eq!(Evaluation::<7>::new().task(), Some(Task::FULL));
    let mut e3 = Evaluation::<3>::with_task(Task::POSITION).unwrap();
    assert!(e3.set_task(Task::FULL).is_err());
    assert_eq!(e3.task(), Some(Task::POSITION));
    // A redundant arm's margin must be positive.
    assert!(Task::FULL.check_s0(6, -1e-3).is_ok());
    assert!(matches!(
        Task::FULL.check_s0(7, -1e-3),
        Err(TaskError::RedundantNeedsPositiveS0 { joints: 7, .. })
    ));
}

/// The full task on six joints is the measure as it always was, bit for
/// bit, and a 6-joint arm given the full task explicitly agrees with the
/// default workspace.
#[test]
fn six_joints_full_task_is_the_square_measure_bit_for_bit() {
    let v = fixed_numbers(7, 200);
    let mut d = Draw::new(&v);
    let m = random_robot::<6>(&mut d);
    let q: [f64; 6] = d.angles();
    let mut a = Evaluation::<6>::new();
    let mut b = Evaluation::<6>::with_task(Task::FULL).unwrap();
    a.update(&m, &q).unwrap();
    b.update(&m, &q).unwrap();
    assert_eq!(a.measures().s.to_bits(), b.measures().s.to_bits());
    let lu = dsguard::linalg::Lu::new(a.jstar_base());
    assert_eq!(a.measures().det_jstar.to_bits(), lu.det().to_bits());
    let s = a.d().determinant() * lu.det();
    assert_eq!(a.measures().s.to_bits(), s.to_bits());
}

/// The minimum-norm solution plus the null-space climb: the task twist is
/// unchanged to 1e-12 relative, and over a short motion at the same
/// end-effector motion the climbing arm ends with a larger S.
#[test]
fn null_space_motion_keeps_the_task_and_climbs_the_measure() {
    const N: usize = 7;
    let v = fixed_numbers(11, 200);
    let mut d = Draw::new(&v);
    let m = random_robot::<N>(&mut d);
    let q0: [f64; N] = d.angles();
    let att0 = d.attitude();
    let h = d.vec3(5.0);
    let task = Task::POSITION;
    let v_lin = Vec6::new(0.02, -0.01, 0.015, 0.0, 0.0, 0.0);

    let mut e = Evaluation::<N>::with_task(task).unwrap();
    e.update(&m, &q0).unwrap();
    let grad = measure_gradient(&e, &m, &q0, GRADIENT_STEP).unwrap();
    let climb_dir = e.jstar_lq().project_null(&grad);
    let gn = climb_dir.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(gn > 0.0);
    // A joint-rate scale of 0.3 rad/s for the climb.
    let null = NullSpace::climbing(0.3 / gn);

    // At one configuration: the task rows are the same with and without the
    // climb, the joint rates are not.
    let plain = resolved_rates(&e, &att0, &h, &v_lin).unwrap();
    let climb = redundant_rates(&e, &m, &att0, &h, &v_lin, &null).unwrap();
    let off = redundant_rates(&e, &m, &att0, &h, &v_lin, &NullSpace::OFF).unwrap();
    assert_eq!(off, plain);
    let tp = ee_twist(&e, &att0, &h, &plain.qdot).unwrap();
    let tc = ee_twist(&e, &att0, &h, &climb.qdot).unwrap();
    for i in 0..3 {
        assert!(
            (tp[i] - tc[i]).abs() <= 1e-12 * tp.fixed_rows::<3>(0).norm(),
            "row {i}: {} vs {}",
            tp[i],
            tc[i]
        );
        assert!((tp[i] - v_lin[i]).abs() <= 1e-12 * v_lin.norm());
    }
    let dq: f64 = plain
        .qdot
        .iter()
        .zip(climb.qdot.iter())
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    assert!(dq > 0.05, "null-space rates {dq}");
    // The climb is a null-space motion orthogonal to the minimum-norm rates.
    let dot: f64 = plain
        .qdot
        .iter()
        .zip(climb.qdot.iter())
        .map(|(a, b)| a * (b - a))
        .sum();
    assert!(
        dot.abs() <= 1e-12 * dq * 1.0_f64.max(plain.qdot.iter().map(|x| x * x).sum::<f64>().sqrt())
    );

    // Integrate both policies for 1 s (classical Runge-Kutta, 100 steps) on
    // joints and base attitude; the inertial end-effector position follows
    // the same constant velocity in both.
    let run = |null: &NullSpace| {
        let mut q = q0;
        let mut att = att0;
        let mut e = Evaluation::<N>::with_task(task).unwrap();
        let f = |q: &[f64; N], att: &Attitude, e: &mut Evaluation<N>| {
            e.update(&m, q).unwrap();
            let r = redundant_rates(e, &m, att, &h, &v_lin, null).unwrap();
            (r.qdot, att.derivative(&r.omega0_body))
        };
        let dt = 0.01;
        let add = |q: &[f64; N], att: &Attitude, k: &([f64; N], [f64; 4]), s: f64| {
            let qn: [f64; N] = core::array::from_fn(|i| q[i] + s * k.0[i]);
            let w = att.wxyz();
            let an = Attitude::normalize(core::array::from_fn(|i| w[i] + s * k.1[i]), 0.5).unwrap();
            (qn, an)
        };
        e.update(&m, &q).unwrap();
        let r_start = att.rotation() * e.p_e_base();
        for _ in 0..100 {
            let k1 = f(&q, &att, &mut e);
            let (q2, a2) = add(&q, &att, &k1, dt / 2.0);
            let k2 = f(&q2, &a2, &mut e);
            let (q3, a3) = add(&q, &att, &k2, dt / 2.0);
            let k3 = f(&q3, &a3, &mut e);
            let (q4, a4) = add(&q, &att, &k3, dt);
            let k4 = f(&q4, &a4, &mut e);
            let k = (
                core::array::from_fn(|i| (k1.0[i] + 2.0 * k2.0[i] + 2.0 * k3.0[i] + k4.0[i]) / 6.0),
                core::array::from_fn(|i| (k1.1[i] + 2.0 * k2.1[i] + 2.0 * k3.1[i] + k4.1[i]) / 6.0),
            );
            (q, att) = add(&q, &att, &k, dt);
        }
        e.update(&m, &q).unwrap();
        let r_end = att.rotation() * e.p_e_base();
        (e.measures().s, r_end - r_start)
    };
    let (s_plain, moved_plain) = run(&NullSpace::OFF);
    let (s_climb, moved_climb) = run(&null);
    let s_start = e.measures().s;
    println!("S start {s_start:e}, after 1 s: minimum norm {s_plain:e}, climbing {s_climb:e}");
    let expected = Vec3::new(v_lin[0], v_lin[1], v_lin[2]);
    assert!(
        (moved_plain - expected).norm() <= 1e-6 * expected.norm(),
        "{moved_plain:?}"
    );
    assert!(
        (moved_climb - expected).norm() <= 1e-6 * expected.norm(),
        "{moved_climb:?}"
    );
    assert!(
        s_climb > s_plain * 1.05 && s_climb > s_start,
        "S start {s_start:e}, minimum norm {s_plain:e}, climbing {s_climb:e}"
    );
}

/// A model built with every joint count compiles and evaluates (the sizes
/// the core is instantiated for).
#[test]
fn every_supported_size_evaluates() {
    fn one<const N: usize>(seed: u64) -> f64 {
        let v = fixed_numbers(seed, 200);
        let mut d = Draw::new(&v);
        let m: RobotModel<N> = random_robot::<N>(&mut d);
        let task = if N >= 6 { Task::FULL } else { Task::POSITION };
        let mut e = Evaluation::<N>::with_task(task).unwrap();
        e.update(&m, &d.angles()).unwrap();
        e.measures().s
    }
    let s = [
        one::<3>(1),
        one::<4>(2),
        one::<5>(3),
        one::<6>(4),
        one::<7>(5),
    ];
    assert!(s.iter().all(|x| x.is_finite() && *x != 0.0), "{s:?}");
}

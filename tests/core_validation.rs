//! Every model validation error (which part, which fault), and non-finite
//! or overflowing inputs: always an `Err`, never a panic or a NaN output.

mod core_common;

use core_common::scaled;
use dsguard::frames::{rot_rpy, Attitude, FrameError, Mat3, Vec3, Vec6};
use dsguard::genjac::EvalError;
use dsguard::model::{Body, EndEffector, Fault, Joint, ModelError, Part, PlanarModel};
use dsguard::motion::{
    ee_twist, planar_resolved_rates, resolved_rates, try_base_rate, try_planar_ee_twist,
    MotionError,
};
use dsguard::{robots, Evaluation, PlanarEvaluation, RobotModel};

const NAN: f64 = f64::NAN;
const INF: f64 = f64::INFINITY;

fn diag(a: f64, b: f64, c: f64) -> Mat3 {
    Mat3::from_diagonal(&Vec3::new(a, b, c))
}

type Raw2 = (
    (f64, Vec3, Mat3),
    [(Vec3, Mat3, Vec3); 2],
    [(f64, Vec3, Mat3); 2],
    (Vec3, Mat3),
);

fn good2() -> Raw2 {
    let j = (Vec3::new(1.0, 0.0, 0.0), Mat3::identity(), Vec3::z());
    let l = (10.0, Vec3::new(0.5, 0.1, 0.0), diag(0.1, 1.0, 1.0));
    (
        (100.0, Vec3::zeros(), diag(10.0, 12.0, 14.0)),
        [j, j],
        [l, l],
        (Vec3::new(1.0, 0.0, 0.0), Mat3::identity()),
    )
}

fn build(r: Raw2) -> Result<RobotModel<2>, ModelError> {
    RobotModel::try_from_parts(r.0, r.1, r.2, r.3)
}

fn err(part: Part, fault: Fault) -> Result<RobotModel<2>, ModelError> {
    Err(ModelError { part, fault })
}

#[test]
fn body_faults() {
    let i = diag(1.0, 1.0, 1.0);
    assert_eq!(Body::try_new(NAN, Vec3::zeros(), i), Err(Fault::NonFinite));
    assert_eq!(Body::try_new(INF, Vec3::zeros(), i), Err(Fault::NonFinite));
    assert_eq!(
        Body::try_new(1.0, Vec3::new(0.0, NAN, 0.0), i),
        Err(Fault::NonFinite)
    );
    assert_eq!(
        Body::try_new(1.0, Vec3::zeros(), diag(1.0, INF, 1.0)),
        Err(Fault::NonFinite)
    );
    assert_eq!(
        Body::try_new(0.0, Vec3::zeros(), i),
        Err(Fault::NonPositiveMass(0.0))
    );
    assert_eq!(
        Body::try_new(-2.0, Vec3::zeros(), i),
        Err(Fault::NonPositiveMass(-2.0))
    );
    let mut asym = diag(2.0, 2.0, 2.0);
    asym[(0, 1)] = 0.1;
    match Body::try_new(1.0, Vec3::zeros(), asym) {
        Err(Fault::InertiaNotSymmetric(e)) => assert!((e - 0.1).abs() < 1e-15),
        other => panic!("{other:?}"),
    }
    match Body::try_new(1.0, Vec3::zeros(), diag(1.0, -1.0, 1.0)) {
        Err(Fault::InertiaNotPositiveDefinite(e)) => assert!((e + 1.0).abs() < 1e-12),
        other => panic!("{other:?}"),
    }
    // Semi-definite is rejected too.
    assert!(matches!(
        Body::try_new(1.0, Vec3::zeros(), diag(1.0, 1.0, 0.0)),
        Err(Fault::InertiaNotPositiveDefinite(_))
    ));
    match Body::try_new(1.0, Vec3::zeros(), diag(1.0, 1.0, 3.0)) {
        Err(Fault::InertiaTriangle(e)) => assert!((e - 1.0).abs() < 1e-12),
        other => panic!("{other:?}"),
    }
    // The triangle limit itself (a flat plate, I_z = I_x + I_y) is accepted.
    assert!(Body::try_new(1.0, Vec3::zeros(), diag(1.0, 2.0, 3.0)).is_ok());
}

#[test]
fn joint_and_end_effector_faults() {
    let i = Mat3::identity();
    assert_eq!(
        Joint::try_new(Vec3::new(NAN, 0.0, 0.0), i, Vec3::z()),
        Err(Fault::NonFinite)
    );
    assert_eq!(
        Joint::try_new(Vec3::zeros(), i, Vec3::new(0.0, 0.0, INF)),
        Err(Fault::NonFinite)
    );
    assert_eq!(
        Joint::try_new(Vec3::zeros(), diag(1.0, NAN, 1.0), Vec3::z()),
        Err(Fault::NonFinite)
    );
    assert!(matches!(
        Joint::try_new(Vec3::zeros(), diag(1.0, 1.0, -1.0), Vec3::z()),
        Err(Fault::NotRotation(_))
    ));
    assert!(matches!(
        Joint::try_new(Vec3::zeros(), i * 1.01, Vec3::z()),
        Err(Fault::NotRotation(_))
    ));
    match Joint::try_at(Vec3::zeros(), Vec3::new(0.0, 0.0, 2.0)) {
        Err(Fault::AxisNotUnit(n)) => assert_eq!(n, 2.0),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        Joint::try_at(Vec3::zeros(), Vec3::zeros()),
        Err(Fault::AxisNotUnit(_))
    ));
    assert_eq!(
        EndEffector::try_new(Vec3::new(0.0, 0.0, NAN), i),
        Err(Fault::NonFinite)
    );
    assert!(matches!(
        EndEffector::try_new(Vec3::zeros(), diag(1.0, -1.0, 1.0)),
        Err(Fault::NotRotation(_))
    ));
    assert!(EndEffector::try_new(Vec3::zeros(), rot_rpy(0.1, 0.2, 0.3)).is_ok());
}

#[test]
fn model_errors_name_the_part() {
    assert!(build(good2()).is_ok());

    let mut r = good2();
    r.0 .0 = 0.0;
    assert_eq!(build(r), err(Part::Base, Fault::NonPositiveMass(0.0)));

    let mut r = good2();
    r.1[1].2 = Vec3::new(0.0, 1.0, 1.0);
    assert_eq!(
        build(r),
        err(Part::Joint(2), Fault::AxisNotUnit(2.0_f64.sqrt()))
    );

    let mut r = good2();
    r.1[0].0 = Vec3::new(NAN, 0.0, 0.0);
    assert_eq!(build(r), err(Part::Joint(1), Fault::NonFinite));

    let mut r = good2();
    r.2[1].0 = -1.0;
    assert_eq!(build(r), err(Part::Link(2), Fault::NonPositiveMass(-1.0)));

    let mut r = good2();
    r.2[0].2 = diag(1.0, 1.0, 3.0);
    assert!(matches!(
        build(r),
        Err(ModelError {
            part: Part::Link(1),
            fault: Fault::InertiaTriangle(_)
        })
    ));

    let mut r = good2();
    r.3 .0 = Vec3::new(INF, 0.0, 0.0);
    assert_eq!(build(r), err(Part::EndEffector, Fault::NonFinite));

    // Whole-model faults.
    let r = good2();
    let base = Body::try_new(r.0 .0, r.0 .1, r.0 .2).unwrap();
    let ee = EndEffector::try_new(Vec3::zeros(), Mat3::identity()).unwrap();
    assert_eq!(
        RobotModel::<0>::try_new(base, [], [], ee),
        Err(ModelError {
            part: Part::Model,
            fault: Fault::NoJoints
        })
    );
    // a mass that would overflow the total is out of range on its own
    assert_eq!(
        Body::try_new(f64::MAX, Vec3::zeros(), diag(1.0, 1.0, 1.0)),
        Err(Fault::MassOutOfRange(f64::MAX))
    );

    // with_last_inertia attributes its error to the last link.
    let m = build(good2()).unwrap();
    assert!(matches!(
        m.with_last_inertia(diag(1.0, 1.0, 5.0)),
        Err(ModelError {
            part: Part::Link(2),
            fault: Fault::InertiaTriangle(_)
        })
    ));
    // Display names part and fault.
    let e = ModelError {
        part: Part::Link(3),
        fault: Fault::NonPositiveMass(-1.0),
    };
    assert_eq!(e.to_string(), "link 3: mass must be > 0 kg (got -1)");
}

/// Raw parts of a planar 3-joint model: base, joints, links, end-effector.
type Raw3 = (
    (f64, Vec3, Mat3),
    [(Vec3, Mat3, Vec3); 3],
    [(f64, Vec3, Mat3); 3],
    (Vec3, Mat3),
);

fn planar_raw() -> Raw3 {
    let j = (Vec3::new(1.0, 0.0, 0.0), Mat3::identity(), Vec3::z());
    let l = (10.0, Vec3::new(0.5, 0.0, 0.0), diag(0.1, 1.0, 1.0));
    (
        (100.0, Vec3::zeros(), diag(10.0, 12.0, 14.0)),
        [j, j, j],
        [l, l, l],
        (Vec3::new(1.0, 0.0, 0.0), Mat3::identity()),
    )
}

fn planar(r: Raw3) -> Result<PlanarModel, ModelError> {
    PlanarModel::try_new(RobotModel::try_from_parts(r.0, r.1, r.2, r.3)?)
}

#[test]
fn planar_faults() {
    assert!(planar(planar_raw()).is_ok());
    // A joint axis along -z is still planar.
    let mut r = planar_raw();
    r.1[1].2 = -Vec3::z();
    assert!(planar(r).is_ok());

    let mut r = planar_raw();
    r.1[1].2 = Vec3::y();
    assert_eq!(
        planar(r).unwrap_err(),
        ModelError {
            part: Part::Joint(2),
            fault: Fault::AxisNotAlongZ
        }
    );
    // Tilted joint frame with the axis along z of that frame.
    let mut r = planar_raw();
    r.1[2].1 = rot_rpy(0.3, 0.0, 0.0);
    assert_eq!(planar(r).unwrap_err().part, Part::Joint(3));

    let mut r = planar_raw();
    r.2[0].1 = Vec3::new(0.5, 0.0, 0.2);
    assert_eq!(
        planar(r).unwrap_err(),
        ModelError {
            part: Part::Link(1),
            fault: Fault::OutOfPlane(0.2)
        }
    );
    let mut r = planar_raw();
    r.3 .0 = Vec3::new(1.0, 0.0, -0.1);
    assert_eq!(
        planar(r).unwrap_err(),
        ModelError {
            part: Part::EndEffector,
            fault: Fault::OutOfPlane(-0.1)
        }
    );
    let tilt = |i: Mat3| {
        let r = rot_rpy(0.2, 0.0, 0.0);
        r * i * r.transpose()
    };
    let mut r = planar_raw();
    r.0 .2 = tilt(diag(10.0, 12.0, 14.0));
    assert!(matches!(
        planar(r),
        Err(ModelError {
            part: Part::Base,
            fault: Fault::InertiaNotPlanar(_)
        })
    ));
    let mut r = planar_raw();
    // (a body symmetric about x would not show the tilt about x)
    r.2[2].2 = tilt(diag(0.1, 1.0, 1.05));
    assert!(matches!(
        planar(r),
        Err(ModelError {
            part: Part::Link(3),
            fault: Fault::InertiaNotPlanar(_)
        })
    ));
}

#[test]
fn attitude_faults() {
    assert_eq!(
        Attitude::try_new([NAN, 0.0, 0.0, 0.0]),
        Err(FrameError::NonFinite)
    );
    assert!(matches!(
        Attitude::try_new([1.1, 0.0, 0.0, 0.0]),
        Err(FrameError::NotUnit { .. })
    ));
    assert_eq!(
        Attitude::normalize([0.0; 4], 1e-3),
        Err(FrameError::ZeroNorm)
    );
    assert_eq!(
        Attitude::normalize([1.0, 0.0, 0.0, 0.0], NAN),
        Err(FrameError::ZeroNorm)
    );
    // Huge but finite components normalise instead of overflowing to zero.
    let a = Attitude::normalize([1e300, 1e300, 0.0, 0.0], 1e-3).unwrap();
    let [w, x, _, _] = a.wxyz();
    assert!((w - 0.5_f64.sqrt()).abs() < 1e-15 && (x - 0.5_f64.sqrt()).abs() < 1e-15);
}

fn finite6(v: &Vec6) -> bool {
    v.iter().all(|x| x.is_finite())
}

#[test]
fn non_finite_inputs_are_errors() {
    let m = robots::spatial6().unwrap();
    let mut e = Evaluation::<6>::new();
    for i in 0..6 {
        for bad in [NAN, INF, -INF] {
            let mut q = [0.1; 6];
            q[i] = bad;
            assert_eq!(e.update(&m, &q), Err(EvalError::NonFiniteJoint(i as u8)));
        }
    }
    e.update(&m, &[0.3, -0.7, 1.1, 0.4, -0.9, 0.6]).unwrap();
    let att = Attitude::IDENTITY;
    let h = Vec3::new(0.5, 0.3, 0.1);
    let tw = Vec6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
    let bad_att = Attitude::from_rot_z(NAN);
    assert!(!bad_att.is_finite());
    assert!(!Attitude::from_axis_angle(&Vec3::new(NAN, 0.0, 1.0), 0.3).is_finite());
    assert!(!Attitude::from_axis_angle(&Vec3::z(), INF).is_finite());
    assert_eq!(
        Attitude::from_axis_angle(&Vec3::zeros(), 0.3),
        Attitude::IDENTITY
    );
    assert_eq!(
        ee_twist(
            &e,
            &Attitude::from_axis_angle(&Vec3::new(0.0, INF, 0.0), 0.1),
            &h,
            &[0.0; 6]
        ),
        Err(MotionError::NonFiniteInput)
    );
    assert_eq!(
        resolved_rates(&e, &bad_att, &h, &tw),
        Err(MotionError::NonFiniteInput)
    );
    assert_eq!(
        resolved_rates(&e, &att, &Vec3::new(NAN, 0.0, 0.0), &tw),
        Err(MotionError::NonFiniteInput)
    );
    let mut bad_tw = tw;
    bad_tw[4] = INF;
    assert_eq!(
        resolved_rates(&e, &att, &h, &bad_tw),
        Err(MotionError::NonFiniteInput)
    );
    assert_eq!(
        ee_twist(&e, &att, &h, &[0.0, 0.0, NAN, 0.0, 0.0, 0.0]),
        Err(MotionError::NonFiniteInput)
    );
    assert_eq!(
        ee_twist(&e, &bad_att, &h, &[0.0; 6]),
        Err(MotionError::NonFiniteInput)
    );
    assert_eq!(
        try_base_rate(&e, &Vec3::new(0.0, INF, 0.0), &[0.0; 6]),
        Err(MotionError::NonFiniteInput)
    );
    assert!(finite6(&ee_twist(&e, &att, &h, &[0.1; 6]).unwrap()));

    // After a failed update the workspace reads as singular (conservative).
    let mut failed = Evaluation::<6>::new();
    failed
        .update(&m, &[0.3, -0.7, 1.1, 0.4, -0.9, 0.6])
        .unwrap();
    assert!(failed.measures().s != 0.0);
    assert!(failed.update(&m, &[NAN; 6]).is_err());
    assert_eq!(failed.measures().s, 0.0);
    assert_eq!(
        resolved_rates(&failed, &att, &h, &tw),
        Err(MotionError::SingularJacobian)
    );
    // A workspace that was never updated has J* = 0: singular, not a panic.
    let fresh = Evaluation::<6>::new();
    assert_eq!(
        resolved_rates(&fresh, &att, &h, &tw),
        Err(MotionError::SingularJacobian)
    );

    let p = robots::planar3().unwrap();
    let mut ep = PlanarEvaluation::new();
    assert_eq!(
        ep.update(&p, &[0.0, NAN, 0.0]),
        Err(EvalError::NonFiniteJoint(1))
    );
    assert_eq!(ep.measures().s, 0.0);
    ep.update(&p, &[0.4, 1.2, -0.8]).unwrap();
    for (theta, hz, tw) in [
        (NAN, 0.0, [0.0; 3]),
        (0.0, INF, [0.0; 3]),
        (0.0, 0.0, [0.0, NAN, 0.0]),
    ] {
        assert_eq!(
            planar_resolved_rates(&ep, theta, hz, &tw),
            Err(MotionError::NonFiniteInput)
        );
        assert_eq!(
            try_planar_ee_twist(&ep, theta, hz, &tw),
            Err(MotionError::NonFiniteInput)
        );
    }
    assert_eq!(
        planar_resolved_rates(&PlanarEvaluation::new(), 0.0, 0.0, &[0.0; 3]),
        Err(MotionError::SingularJacobian)
    );
}

#[test]
fn magnitudes_out_of_range_are_rejected_naming_the_part() {
    let m6 = robots::spatial6().unwrap();
    // lengths x1e50, masses x1e-40: S = det D det J* would be -inf; the
    // base's 500 kg become 5e-38 kg, below the smallest accepted mass
    let e = scaled(&m6, 1e50, 1e-40).unwrap_err();
    assert_eq!(e.part, Part::Base);
    assert!(
        matches!(e.fault, Fault::MassOutOfRange(m) if (m - 5e-38).abs() < 1e-50),
        "{e}"
    );
    let text = e.to_string();
    assert!(text.starts_with("base: mass 4.99"), "{text}");
    assert!(
        text.ends_with("e-38 kg outside 1e-30 ..= 1e30 kg"),
        "{text}"
    );
    // lengths alone: the first offset beyond 1e30 m (base CM at 0.02 m x1e50)
    let e = scaled(&m6, 1e50, 1.0).unwrap_err();
    assert_eq!(e.part, Part::Base);
    assert!(
        matches!(e.fault, Fault::LengthOutOfRange(x) if (x - 2e48).abs() < 1e36),
        "{e}"
    );
    // a joint origin, a link inertia, the end-effector point
    let mut r = good2();
    r.1[1].0 = Vec3::new(0.0, -2e30, 0.0);
    assert_eq!(
        build(r),
        err(Part::Joint(2), Fault::LengthOutOfRange(-2e30))
    );
    let mut r = good2();
    r.2[0].2 = diag(1e91, 1e91, 1e91);
    assert_eq!(build(r), err(Part::Link(1), Fault::InertiaOutOfRange(1e91)));
    let mut r = good2();
    r.3 .0 = Vec3::new(0.0, 0.0, 1.5e30);
    assert_eq!(
        build(r),
        err(Part::EndEffector, Fault::LengthOutOfRange(1.5e30))
    );
    let mut r = good2();
    r.2[1].0 = 1e-31;
    assert_eq!(build(r), err(Part::Link(2), Fault::MassOutOfRange(1e-31)));
    // the bounds themselves are accepted
    let mut r = good2();
    r.0 .0 = 1e30;
    r.2[0].0 = 1e-30;
    r.1[0].0 = Vec3::new(1e30, 0.0, 0.0);
    assert!(build(r).is_ok());
}

/// `S`, `det D` and `det J*` follow the units: lengths times `l` and masses
/// times `k` give `S k^3 l^9`, `det D k^3 l^6` and `det J* l^3`, on both
/// spatial routes, also where the rows of `J*` (m and rad) are so far apart
/// in size that the LU flags `J*` singular to its relative threshold (the
/// determinant must still be that of a true elimination, not of one with a
/// column skipped).
#[test]
fn measures_follow_the_units_of_the_model() {
    let m6 = robots::spatial6().unwrap();
    let q = [0.3, -0.7, 1.1, 0.4, -0.9, 0.6];
    let mut e = Evaluation::<6>::new();
    e.update(&m6, &q).unwrap();
    let ref_m = e.measures();
    let mut ib = dsguard::InboardEvaluation::<6>::new();
    for (l, k) in [
        (1e-8, 1.0),
        (1e3, 1e-3),
        (1e8, 1e5),
        (1e16, 1.0),
        (1e20, 1e25),
        (1e24, 1e25),
    ] {
        let m = scaled(&m6, l, k).unwrap();
        e.update(&m, &q).unwrap();
        ib.update(&m, &q).unwrap();
        let want_s = ref_m.s * k * k * k * l.powi(9);
        let want_dj = ref_m.det_jstar * l * l * l;
        for (route, ms) in [("J*", e.measures()), ("inboard", ib.measures())] {
            assert!(
                (ms.s - want_s).abs() < 1e-10 * want_s.abs(),
                "{route} l {l} k {k}: S {} vs {want_s}",
                ms.s
            );
            assert!(
                (ms.det_jstar - want_dj).abs() < 1e-10 * want_dj.abs(),
                "{route} l {l}: det J* {}",
                ms.det_jstar
            );
        }
    }
}

#[test]
fn overflowing_models_give_errors_not_nan() {
    let m6 = robots::spatial6().unwrap();
    // S scales as k^3 l^9 (det D ~ (k l^2)^3, det J* ~ l^3). Lengths x1e29,
    // masses x1e25: every part is in range and D, J* are finite, but S
    // (~1e7 x 1e75 x 1e261) overflows; before the output check update
    // returned Ok and measures() read S = -inf.
    let big = scaled(&m6, 1e29, 1e25).unwrap();
    let q = [0.3, -0.7, 1.1, 0.4, -0.9, 0.6];
    let mut e = Evaluation::<6>::new();
    e.update(&m6, &q).unwrap();
    assert_eq!(e.update(&big, &q), Err(EvalError::NonFiniteResult));
    // a caller that ignores the error reads the conservative zeros
    let ms = e.measures();
    assert_eq!((ms.s, ms.det_jstar, ms.det_d), (0.0, 0.0, 0.0));
    assert_eq!(e.sigma_min(), Ok(0.0));
    let att = Attitude::from_axis_angle(&Vec3::z(), 0.0);
    let twist = Vec6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
    assert_eq!(
        resolved_rates(&e, &att, &Vec3::zeros(), &twist),
        Err(MotionError::SingularJacobian)
    );
    // lengths x1e24: S ~ 1e7 x 1e75 x 1e216 fits: Ok, and every output finite
    let fits = scaled(&m6, 1e24, 1e25).unwrap();
    e.update(&fits, &q).unwrap();
    let ms = e.measures();
    assert!(ms.s.is_finite() && ms.s != 0.0, "{ms:?}");
    assert!(ms.det_jstar.is_finite() && ms.det_d.is_finite());
    // and right: S scales as k^3 l^9 (the J* rows in m and in rad are then
    // 1e24 apart, far past the LU's relative pivot threshold: the
    // factorisation is flagged singular, but its determinant is still that
    // of a true elimination)
    let mut e1 = Evaluation::<6>::new();
    e1.update(&m6, &q).unwrap();
    let s1 = e1.measures().s;
    let want = s1 * 1e75 * 1e216;
    assert!(
        (ms.s - want).abs() < 1e-10 * want.abs(),
        "{} vs {want}",
        ms.s
    );
    assert!(e
        .jstar_base()
        .iter()
        .chain(e.dq().iter())
        .all(|v| v.is_finite()));
    // Huge but finite joint angles are fine (angles are taken modulo 2 pi).
    let mut e6 = Evaluation::<6>::new();
    e6.update(&m6, &[1e12, -1e15, 3e9, 1e300, 2.0, -7e100])
        .unwrap();
    let s = e6.measures();
    assert!(s.s.is_finite() && s.det_jstar.is_finite());
    assert!(e6.sigma_min().unwrap().is_finite());
}

/// Range errors write the rejected value compactly (a huge or tiny value in
/// exponent form, not hundreds of digits), and a count of one in the
/// singular.
#[test]
fn range_errors_write_values_compactly() {
    use dsguard::integrate::FollowError;
    use dsguard::planner::PlanError;
    use dsguard::reorient::ReorientError;
    use dsguard::task::{Task, TaskError};
    let texts = [
        PlanError::BadParameter {
            name: "h_z",
            value: 1e300,
        }
        .to_string(),
        FollowError::BadTolerance {
            name: "rtol",
            value: -1e-300,
        }
        .to_string(),
        ReorientError::BadInput {
            name: "yaw",
            value: 1e300,
        }
        .to_string(),
    ];
    for (t, v) in texts.iter().zip(["(1e300)", "(-1e-300)", "(1e300)"]) {
        assert!(t.contains(v), "{t}");
        assert!(t.len() < 80, "{t}");
    }
    let one = TaskError::TooFewJoints {
        task: Task::FULL,
        joints: 1,
    }
    .to_string();
    assert!(one.contains("only 1 joint ("), "{one}");
    let two = TaskError::TooFewJoints {
        task: Task::FULL,
        joints: 2,
    }
    .to_string();
    assert!(two.contains("only 2 joints ("), "{two}");
    // A quaternion with a tiny norm: the norm in its shortest form.
    let tiny = dsguard::frames::Attitude::try_new([1e-300, 0.0, 0.0, 1e-300])
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(tiny.contains("(norm 1.41421356237309"), "{tiny}");
}

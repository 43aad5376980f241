//! The parts of the executive's tick that issue 20 made do their work
//! once: each is checked against the route it replaces, bit for bit.
//!
//! * `Arm::pose_and_momentum` of the spatial arm (one `R0` for both) against
//!   `Arm::ee_pose` and `Arm::momentum`, over configurations and attitudes;
//! * `input::Bounds::of` against the bounds worked out from the
//!   configuration as the reads did on every state;
//! * the validated quaternion against `Attitude::normalize` of the same
//!   components, and the verdicts on non-finite and overflowing components.
mod common;

use common::*;
use dsguard::frames::{Attitude, Vec3};
use dsguard_hal::executive::arm::Arm;
use dsguard_hal::executive::input::Bounds;
use dsguard_hal::executive::validate::{self, Reject};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn spatial_pose_and_momentum_equal_the_two_calls_bit_for_bit() {
    let mut arm = spatial_arm();
    let mut checked = 0;
    for k in 0..12 {
        let t = f64::from(k);
        let q = [
            0.3 + 0.1 * t,
            -0.8 + 0.05 * t,
            1.1 - 0.07 * t,
            0.2 * t - 1.0,
            0.4 - 0.03 * t,
            -0.6 + 0.11 * t,
        ];
        if arm.update(&q).is_err() {
            continue;
        }
        let base = Attitude::from_axis_angle(&Vec3::new(0.3, -0.2 + 0.1 * t, 1.0), 0.25 * t - 1.2);
        let qdot = [0.1, -0.05 * t, 0.02, 0.3, -0.2, 0.01 * t];
        let w = Vec3::new(0.01 * t, -0.02, 0.005);
        let (p, h) = arm.pose_and_momentum(&base, &qdot, &w);
        let p1 = arm.ee_pose(&base);
        let h1 = arm.momentum(&base, &qdot, &w);
        assert_eq!(bits(p.r.as_slice()), bits(p1.r.as_slice()), "r at {k}");
        assert_eq!(bits(&p.att.wxyz()), bits(&p1.att.wxyz()), "att at {k}");
        assert_eq!(bits(h.as_slice()), bits(h1.as_slice()), "h at {k}");
        // and the pose is the model's: a unit quaternion, h not zero
        assert!((p.att.wxyz().iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(h.norm() > 0.0);
        checked += 1;
    }
    assert!(checked >= 10, "{checked} configurations evaluated");
}

#[test]
fn input_bounds_are_the_configurations() {
    let mut lim = limits::<3>(0.5, 1.0, 1.0);
    lim.v_max = [0.3, 0.7, 1.1];
    let mut cfg = config(5.0, lim, Vec3::zeros());
    cfg.stale_periods = 4;
    cfg.att_stale_periods = 9;
    cfg.rate_plausible = 3.0;
    cfg.base_rate_max = 2.5;
    let b = Bounds::of(&cfg);
    assert_eq!(b.period_ns, cfg.period_ns);
    assert_eq!(b.joint_age_ns, 4 * cfg.period_ns);
    assert_eq!(b.att_age_ns, 9 * cfg.period_ns);
    let want: Vec<f64> = lim.v_max.iter().map(|v| v * 3.0).collect();
    assert_eq!(bits(&b.joint_rate), bits(&want));
    assert_eq!(b.base_rate, [2.5; 3]);
    assert_eq!(b.quat, (cfg.quat_renorm_tol, cfg.quat_min_norm));
    // a limit that overflows saturates, as the reads' did
    cfg.period_ns = u64::MAX / 2;
    assert_eq!(Bounds::of(&cfg).joint_age_ns, u64::MAX);
}

#[test]
fn quaternion_verdicts_with_the_norm_looked_at_first() {
    let (tol, min) = (1e-3, 0.5);
    // accepted: the normalised attitude, bit for bit
    let q = [0.9995, 0.01, -0.02, 0.03];
    let (att, renorm, flip) = validate::quaternion(q, None, tol, min).expect("valid");
    let want = Attitude::normalize(q, min).expect("normalises");
    assert_eq!(bits(&att.wxyz()), bits(&want.wxyz()));
    assert!(renorm && !flip);
    // a non-finite component is named, the first of them
    for (i, bad) in [(1, f64::NAN), (2, f64::INFINITY), (0, f64::NEG_INFINITY)] {
        let mut q = [1.0, 0.0, 0.0, 0.0];
        q[i] = bad;
        q[3] = f64::NAN;
        assert_eq!(
            validate::quaternion(q, None, tol, min).map(|_| ()),
            Err(Reject::NonFinite {
                field: 2,
                index: i as u8
            })
        );
    }
    // finite components whose squares overflow: a norm far from one
    assert_eq!(
        validate::quaternion([1e200, 0.0, 0.0, 0.0], None, tol, min).map(|_| ()),
        Err(Reject::QuatNorm {
            norm: f64::INFINITY
        })
    );
    assert!(matches!(
        validate::quaternion([0.1, 0.0, 0.0, 0.0], None, tol, min),
        Err(Reject::QuatNearZero { .. })
    ));
}

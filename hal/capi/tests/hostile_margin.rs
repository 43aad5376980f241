//! The C margin monitor (`dsguard_margin_*`) against a hostile caller:
//! parameters from junk, storage too small or misaligned, null pointers, a
//! joint count beyond six, and measures and time steps that are NaN,
//! infinite, negative or huge, in any order with resets between. Every call
//! returns a status; a refused call writes nothing; an accepted update
//! writes finite numbers (or the documented infinities of `t_reach` /
//! `margin_probe`), and a sample it cannot use is rejected with the arm
//! told to stop while it moves.

use core::ffi::c_void;
use core::mem::MaybeUninit;
use core::ptr::{null, null_mut};

use dsguard_capi::margin::*;
use dsguard_capi::{DsguardDetail, DsguardStatus};

#[repr(C, align(16))]
struct Storage([u8; 4096]);

fn params(s0: f64) -> DsguardMarginParams {
    let mut p = MaybeUninit::<DsguardMarginParams>::uninit();
    // SAFETY: valid out pointer.
    let st = unsafe { dsguard_margin_params_default(s0, 0.01, p.as_mut_ptr()) };
    assert_eq!(st, DsguardStatus::Ok);
    // SAFETY: written above.
    unsafe { p.assume_init() }
}

fn init(mem: &mut Storage, p: &DsguardMarginParams) -> Result<*mut DsguardMargin, DsguardStatus> {
    let mut h: *mut DsguardMargin = null_mut();
    let mut d = MaybeUninit::<DsguardDetail>::zeroed();
    // SAFETY: storage and pointers valid.
    let st = unsafe {
        dsguard_margin_init(
            mem.0.as_mut_ptr().cast::<c_void>(),
            mem.0.len(),
            p,
            &mut h,
            d.as_mut_ptr(),
        )
    };
    if st == DsguardStatus::Ok {
        assert!(!h.is_null());
        Ok(h)
    } else {
        assert!(h.is_null(), "a refused init wrote the handle");
        Err(st)
    }
}

fn update(
    m: *mut DsguardMargin,
    s: f64,
    dt: f64,
    qdot: &[f64],
    decel: &[f64],
) -> (DsguardStatus, DsguardAssessment) {
    // a sentinel the call must overwrite when it accepts the update
    let mut a = MaybeUninit::<DsguardAssessment>::new(DsguardAssessment {
        s: -7.0,
        s_rate: -7.0,
        s_acc: -7.0,
        margin: -7.0,
        t_reach: -7.0,
        t_stop: -7.0,
        ds_stop: -7.0,
        margin_after_stop: -7.0,
        margin_probe: -7.0,
        state: 99,
        stop_required: 99,
        rejected: 99,
    });
    let n = u32::try_from(qdot.len()).unwrap();
    // SAFETY: handle from init; `n` readable doubles in each slice.
    let st = unsafe {
        dsguard_margin_update(
            m,
            s,
            dt,
            qdot.as_ptr(),
            decel.as_ptr(),
            n,
            a.as_mut_ptr(),
            null_mut(),
        )
    };
    // SAFETY: initialised above.
    (st, unsafe { a.assume_init() })
}

#[test]
fn parameters_from_junk_are_refused() {
    let mut mem = Storage([0; 4096]);
    for s0 in [f64::NAN, 0.0, f64::INFINITY, -f64::INFINITY, 1e300, 1e-300] {
        assert_eq!(
            init(&mut mem, &params(s0)).err(),
            Some(DsguardStatus::InvalidMargin),
            "s0 {s0}"
        );
    }
    let good = params(10.0);
    for bad in [
        DsguardMarginParams {
            caution: f64::NAN,
            ..good
        },
        DsguardMarginParams {
            hysteresis: 0.9,
            caution: 0.5,
            ..good
        },
        DsguardMarginParams {
            rate_tau: -1.0,
            ..good
        },
        DsguardMarginParams {
            latency: f64::INFINITY,
            ..good
        },
        DsguardMarginParams {
            reserve: 1e300,
            ..good
        },
    ] {
        assert_eq!(
            init(&mut mem, &bad).err(),
            Some(DsguardStatus::InvalidMargin),
            "{bad:?}"
        );
    }
    // null parameters, null handle, storage too small or misaligned
    let mut h: *mut DsguardMargin = null_mut();
    let p = params(10.0);
    // SAFETY: every pointer null or valid.
    unsafe {
        let mem_p = mem.0.as_mut_ptr().cast::<c_void>();
        assert_eq!(
            dsguard_margin_init(mem_p, 4096, null(), &mut h, null_mut()),
            DsguardStatus::NullPointer
        );
        assert_ne!(
            dsguard_margin_init(mem_p, 4096, &p, null_mut(), null_mut()),
            DsguardStatus::Ok
        );
        assert_ne!(
            dsguard_margin_init(mem_p, dsguard_margin_size() - 1, &p, &mut h, null_mut()),
            DsguardStatus::Ok
        );
        assert_ne!(
            dsguard_margin_init(mem_p.add(1), 4000, &p, &mut h, null_mut()),
            DsguardStatus::Ok
        );
        assert_ne!(
            dsguard_margin_init(null_mut(), 4096, &p, &mut h, null_mut()),
            DsguardStatus::Ok
        );
        assert!(h.is_null());
        assert_eq!(
            dsguard_margin_params_default(10.0, 0.01, null_mut()),
            DsguardStatus::NullPointer
        );
        assert_eq!(dsguard_margin_reset(null_mut()), DsguardStatus::NullPointer);
    }
    assert!(dsguard_margin_align() >= 8 && dsguard_margin_size() <= 4096);
}

/// Finite, or +inf where the field documents it.
fn sane(a: &DsguardAssessment) -> bool {
    let finite = [
        a.s,
        a.s_rate,
        a.s_acc,
        a.margin,
        a.t_stop,
        a.ds_stop,
        a.margin_after_stop,
    ];
    finite.iter().all(|v| v.is_finite())
        && !a.t_reach.is_nan()
        && !a.margin_probe.is_nan()
        && a.state <= 2
        && a.stop_required <= 1
        && a.rejected <= 5
}

#[test]
fn hostile_samples_are_rejected_with_a_stop_and_never_poison_the_state() {
    let mut mem = Storage([0; 4096]);
    let m = init(&mut mem, &params(10.0)).unwrap();
    let moving = [0.3; 6];
    let decel = [1.0; 6];
    // a healthy history: S = 40 falling slowly
    for k in 0..20 {
        let (st, a) = update(m, 40.0 - 0.01 * f64::from(k), 0.01, &moving, &decel);
        assert_eq!(st, DsguardStatus::Ok);
        assert!(sane(&a) && a.rejected == 0, "{a:?}");
    }
    let (_, before) = update(m, 39.8, 0.01, &moving, &decel);
    let hostile_s = [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e300, -1e300];
    let hostile_dt = [f64::NAN, -0.01, 0.0, f64::INFINITY, 1e300];
    for s in hostile_s {
        let (st, a) = update(m, s, 0.01, &moving, &decel);
        assert_eq!(st, DsguardStatus::Ok, "s {s}");
        assert!(sane(&a), "s {s}: {a:?}");
        assert_ne!(a.rejected, 0, "s {s} accepted: {a:?}");
        assert_eq!(a.stop_required, 1, "s {s}: no stop while moving");
        // the last accepted S is kept
        assert_eq!(a.s, before.s, "s {s}");
    }
    // a jump S could not make in 10 ms at a plausible rate
    let (_, a) = update(m, 39.8 + 1e6, 0.01, &moving, &decel);
    assert!(sane(&a) && a.rejected != 0, "{a:?}");
    for dt in hostile_dt {
        let (st, a) = update(m, 39.79, dt, &moving, &decel);
        assert_eq!(st, DsguardStatus::Ok, "dt {dt}");
        assert!(sane(&a), "dt {dt}: {a:?}");
        assert_ne!(a.rejected, 0, "dt {dt} accepted: {a:?}");
        assert_eq!(a.stop_required, 1, "dt {dt}");
    }
    // after all that, a healthy sample is accepted and the filtered rate is
    // that of the healthy history (no NaN or huge value leaked into it)
    let (st, a) = update(m, 39.78, 0.01, &moving, &decel);
    assert_eq!(st, DsguardStatus::Ok);
    assert_eq!(a.rejected, 0, "{a:?}");
    assert!(sane(&a), "{a:?}");
    assert!(a.s_rate.abs() < 10.0, "rate poisoned: {a:?}");
    assert!((a.margin - (39.78 - 10.0)).abs() < 1e-12, "{a:?}");
}

#[test]
fn bad_joint_arguments_change_nothing() {
    let mut mem = Storage([0; 4096]);
    let m = init(&mut mem, &params(-5.0)).unwrap();
    let (st, first) = update(m, -40.0, 0.01, &[0.1; 6], &[1.0; 6]);
    assert_eq!(st, DsguardStatus::Ok);
    for (qdot, decel) in [
        ([f64::NAN; 6], [1.0; 6]),
        ([0.1; 6], [0.0; 6]),
        ([0.1; 6], [-1.0; 6]),
        ([0.1; 6], [f64::NAN; 6]),
        ([f64::INFINITY; 6], [1.0; 6]),
    ] {
        let (st, a) = update(m, -40.0, 0.01, &qdot, &decel);
        assert_ne!(st, DsguardStatus::Ok, "{qdot:?} {decel:?}");
        // nothing written on a refusal: the sentinel stays
        assert_eq!(a.state, 99, "{a:?}");
    }
    // seven joints
    let mut a = MaybeUninit::<DsguardAssessment>::uninit();
    let seven = [0.1; 7];
    // SAFETY: seven readable doubles; the call must refuse n = 7 first.
    let st = unsafe {
        dsguard_margin_update(
            m,
            -40.0,
            0.01,
            seven.as_ptr(),
            seven.as_ptr(),
            7,
            a.as_mut_ptr(),
            null_mut(),
        )
    };
    assert_eq!(st, DsguardStatus::InvalidArgument);
    // null pointers
    // SAFETY: null handle / null arrays are refused before any read.
    unsafe {
        assert_eq!(
            dsguard_margin_update(
                null_mut(),
                1.0,
                0.01,
                seven.as_ptr(),
                seven.as_ptr(),
                1,
                a.as_mut_ptr(),
                null_mut()
            ),
            DsguardStatus::NullPointer
        );
        assert_eq!(
            dsguard_margin_update(
                m,
                1.0,
                0.01,
                null(),
                seven.as_ptr(),
                1,
                a.as_mut_ptr(),
                null_mut()
            ),
            DsguardStatus::NullPointer
        );
        assert_eq!(
            dsguard_margin_update(
                m,
                1.0,
                0.01,
                seven.as_ptr(),
                seven.as_ptr(),
                1,
                null_mut(),
                null_mut()
            ),
            DsguardStatus::NullPointer
        );
    }
    // the refused calls left the history alone: the next step sees the
    // first sample as its predecessor (S unchanged: rate 0)
    let (st, a) = update(m, -40.0, 0.01, &[0.1; 6], &[1.0; 6]);
    assert_eq!(st, DsguardStatus::Ok);
    assert_eq!(a.s, first.s);
    assert!(a.s_rate.abs() < 1e-9, "{a:?}");
    // a reset forgets the history; no joints (n = 0) is a resting arm
    // SAFETY: handle from init.
    assert_eq!(unsafe { dsguard_margin_reset(m) }, DsguardStatus::Ok);
    let (st, a) = update(m, f64::NAN, 0.01, &[], &[]);
    assert_eq!(st, DsguardStatus::Ok);
    assert!(a.rejected != 0 && a.stop_required == 0, "{a:?}");
}

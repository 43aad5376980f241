//! Link-time proof that no exported function can panic.
//!
//! With the `no-panic` feature every `extern "C"` function of the crate
//! carries `#[no_panic]`: if the optimiser leaves any path to a panic in
//! one of them, this test binary fails to LINK. The proof needs unwinding
//! (the host's default; with `panic = "abort"` it would be vacuous) and an
//! optimised build with fat LTO, as CI runs it:
//!
//! ```text
//! cargo test -p dsguard-capi --release --features no-panic --test capi_no_panic \
//!     --target-dir target/no-panic \
//!     --config 'profile.release.lto="fat"' --config 'profile.release.codegen-units=1'
//! ```
//!
//! Every exported function is called below (so that it is linked); the
//! results are checked so that the test also fails if the calls misbehave.
#![cfg(feature = "no-panic")]

use core::ffi::c_void;
use core::ptr::{null, null_mut};
use std::hint::black_box;

use dsguard_capi::eval::*;
use dsguard_capi::exec::*;
use dsguard_capi::margin::*;
use dsguard_capi::model::*;
use dsguard_capi::{dsguard_abi_version, DsguardDetail, DsguardStatus};

mod common;
use common::spatial6_params;

/// 8-aligned storage of `n` bytes.
fn storage(n: usize) -> Vec<u64> {
    vec![0u64; n.div_ceil(8)]
}

#[test]
fn exported_functions_link_with_no_panic() {
    use DsguardStatus::Ok as OK;
    assert_eq!(
        dsguard_abi_version() >> 16,
        dsguard_capi::DSGUARD_ABI_VERSION_MAJOR
    );
    let mut detail = DsguardDetail::NONE;
    unsafe {
        // model
        let mut mm = storage(dsguard_model6_size());
        assert!(dsguard_model6_align() <= 8);
        let mut model = null_mut();
        let p = black_box(spatial6_params());
        let mem = mm.as_mut_ptr().cast::<c_void>();
        assert_eq!(
            dsguard_model6_init(mem, mm.len() * 8, &p, &mut model, &mut detail),
            OK
        );
        let mut mass = 0.0;
        assert_eq!(dsguard_model6_total_mass(model, &mut mass), OK);
        assert!((mass - 578.0).abs() < 1e-9, "{mass}");

        // evaluation and resolved rates
        let mut wm = storage(dsguard_workspace6_size());
        assert!(dsguard_workspace6_align() <= 8);
        let mut ws = null_mut();
        let wmem = wm.as_mut_ptr().cast::<c_void>();
        assert_eq!(dsguard_workspace6_init(wmem, wm.len() * 8, &mut ws), OK);
        let q = black_box([0.3, -0.7, 1.1, 0.4, -0.9, 0.6]);
        let mut e = std::mem::MaybeUninit::<DsguardEval6>::uninit();
        assert_eq!(
            dsguard_eval6(model, ws, q.as_ptr(), e.as_mut_ptr(), &mut detail),
            OK
        );
        let e = e.assume_init();
        assert!(e.s.is_finite() && e.s != 0.0 && e.sigma_min > 0.0);
        let quat = [1.0, 0.0, 0.0, 0.0];
        let h = [0.5, 0.3, 0.1];
        let twist = [0.01, 0.02, -0.01, 0.0, 0.01, 0.0];
        let (mut qdot, mut w, mut back) = ([0.0; 6], [0.0; 3], [0.0; 6]);
        let st = dsguard_resolved_rates6(
            ws,
            quat.as_ptr(),
            h.as_ptr(),
            twist.as_ptr(),
            qdot.as_mut_ptr(),
            w.as_mut_ptr(),
        );
        assert_eq!(st, OK);
        let st = dsguard_ee_twist6(
            ws,
            quat.as_ptr(),
            h.as_ptr(),
            qdot.as_ptr(),
            back.as_mut_ptr(),
        );
        assert_eq!(st, OK);
        assert!(back.iter().zip(twist).all(|(a, b)| (a - b).abs() < 1e-9));

        // margin monitor
        let mut mp = std::mem::MaybeUninit::<DsguardMarginParams>::uninit();
        assert_eq!(
            dsguard_margin_params_default(1.0, 0.01, mp.as_mut_ptr()),
            OK
        );
        let mp = mp.assume_init();
        let mut gm = storage(dsguard_margin_size());
        assert!(dsguard_margin_align() <= 8);
        let mut mon = null_mut();
        let gmem = gm.as_mut_ptr().cast::<c_void>();
        assert_eq!(
            dsguard_margin_init(gmem, gm.len() * 8, &mp, &mut mon, &mut detail),
            OK
        );
        let mut a = DsguardAssessment::default();
        let rates = black_box([0.1; 6]);
        let decel = [1.0; 6];
        let st = dsguard_margin_update(
            mon,
            3.0,
            0.01,
            rates.as_ptr(),
            decel.as_ptr(),
            6,
            &mut a,
            &mut detail,
        );
        assert_eq!(st, OK);
        assert!((a.margin - 2.0).abs() < 1e-12);
        assert_eq!(dsguard_margin_reset(mon), OK);

        // executive
        let lim = common::limits6();
        let mp = DsguardMarginParams {
            s0: 0.1 * e.s,
            ..mp
        };
        let mut cfg = std::mem::MaybeUninit::<DsguardExecConfig6>::uninit();
        let st = dsguard_exec6_config_default(10_000_000, &lim, &mp, cfg.as_mut_ptr(), &mut detail);
        assert_eq!(st, OK);
        let cfg = cfg.assume_init();
        let mut xm = storage(dsguard_exec6_size());
        assert!(dsguard_exec6_align() <= 8);
        let mut exec = null_mut();
        let xmem = xm.as_mut_ptr().cast::<c_void>();
        assert_eq!(
            dsguard_exec6_init(xmem, xm.len() * 8, model, &cfg, &mut exec, &mut detail),
            OK
        );
        let spec = DsguardPathSpec {
            delta_r: [0.05, 0.0, 0.0],
            bulge: [0.0, 0.0, 1.0],
            t_f: 1.0,
            ..Default::default()
        };
        assert_eq!(dsguard_exec6_request_start(exec, &spec, &mut detail), OK);
        let mut out = Box::<DsguardTickOutput>::default();
        let mut q = q;
        for seq in 0..20u64 {
            let t = 1_000_000_000 + seq * 10_000_000;
            let mut input = DsguardTickInput {
                now_ns: t,
                clock_valid: 1,
                n_states: 1,
                ..Default::default()
            };
            let s = &mut input.states[0];
            (s.seq, s.t_ns, s.t_att_ns, s.n_joints, s.flags) = (seq, t, t, 6, 1);
            // the wire carries up to 7 joints; the 6-joint executive reads 6
            s.q[..6].copy_from_slice(&black_box(q));
            s.qdot = out.cmd.qdot;
            s.quat_wxyz = [1.0, 0.0, 0.0, 0.0];
            assert_eq!(dsguard_exec6_tick(exec, &input, &mut *out), OK);
            assert_eq!(out.telemetry_valid, 1);
            assert_eq!(
                dsguard_exec6_tick_end(exec, black_box(t + 1000), &mut *out),
                OK
            );
            assert_eq!(out.telemetry.exec_ns, 1000);
            let mut job = 0;
            assert_eq!(dsguard_exec6_plan_slice(exec, black_box(16), &mut job), OK);
            q.iter_mut()
                .zip(out.cmd.qdot)
                .for_each(|(q, v)| *q += v * 0.01);
        }
        assert_eq!(out.mode, DsguardMode::Track as u32);
        assert_eq!(dsguard_exec6_request_rearm(exec), OK);
        assert_eq!(dsguard_exec6_request_abort(exec, 7), OK);

        // null pointers are codes, not crashes
        let nul = DsguardStatus::NullPointer;
        assert_eq!(
            dsguard_eval6(null(), ws, q.as_ptr(), null_mut(), null_mut()),
            nul
        );
        assert_eq!(dsguard_exec6_tick(exec, null(), &mut *out), nul);
    }
}

//! The C interface against a hostile caller: null pointers, storage too
//! small or misaligned, models built from junk, NaN and huge inputs, calls
//! out of order, a path the executive cannot fly as written. Every call
//! returns a status (never a panic or an abort), a refused call writes
//! nothing, and what an accepted call writes is finite.

use core::ffi::c_void;
use core::mem::MaybeUninit;
use core::ptr::{null, null_mut};

use dsguard_capi::eval::*;
use dsguard_capi::exec::*;
use dsguard_capi::margin::*;
use dsguard_capi::model::*;
use dsguard_capi::{DsguardDetail, DsguardStatus};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

const Q0: [f64; 6] = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];

/// A seeded, reproducible stream of bit patterns (ChaCha8).
struct Bits(ChaCha8Rng);

impl Bits {
    fn seeded(seed: u64) -> Bits {
        Bits(ChaCha8Rng::seed_from_u64(seed))
    }

    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// A hostile double: NaN, an infinity, a huge, tiny, negative or zero
    /// value, or any bit pattern.
    fn hostile(&mut self) -> f64 {
        match self.next() % 10 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 1e300,
            4 => -1e300,
            5 => 1e-320,
            6 => 0.0,
            7 => -1.0,
            _ => f64::from_bits(self.next()),
        }
    }
}

/// The model's doubles, in memory order (the struct is `repr(C)` doubles).
fn doubles(p: &mut DsguardModel6Params) -> &mut [f64] {
    let n = core::mem::size_of::<DsguardModel6Params>() / 8;
    // SAFETY: DsguardModel6Params is repr(C) and made of f64 only (checked
    // by the size assertion in the test), so it is n valid doubles.
    unsafe { core::slice::from_raw_parts_mut(core::ptr::from_mut(p).cast::<f64>(), n) }
}

/// Models from junk: the valid arm with 1 to 4 of its numbers replaced by
/// hostile ones, and models of nothing but random bits. Each is refused
/// (`INVALID_MODEL`, with a detail) or, when accepted, evaluates to finite
/// numbers or a status; nothing panics.
#[test]
fn models_from_junk_are_refused_or_evaluate_finitely() {
    let n = core::mem::size_of::<DsguardModel6Params>() / 8;
    assert_eq!(n * 8, core::mem::size_of::<DsguardModel6Params>());
    let mut bits = Bits::seeded(0x5eed_0008_b000_0001);
    let mut model_mem = vec![0u64; dsguard_model6_size().div_ceil(8)];
    let mut ws_mem = vec![0u64; dsguard_workspace6_size().div_ceil(8)];
    let (mut refused, mut accepted, mut evaluated) = (0, 0, 0);
    for k in 0..4000 {
        let mut p = common::spatial6_params();
        if k % 8 == 7 {
            doubles(&mut p).iter_mut().for_each(|x| *x = bits.hostile());
        } else {
            for _ in 0..=(bits.next() % 4) {
                let i = (bits.next() % n as u64) as usize;
                doubles(&mut p)[i] = bits.hostile();
            }
        }
        let mut detail = DsguardDetail::NONE;
        let mut model = null_mut();
        // SAFETY: storage of the queried size, valid pointers.
        let st = unsafe {
            dsguard_model6_init(
                model_mem.as_mut_ptr().cast::<c_void>(),
                model_mem.len() * 8,
                &p,
                &mut model,
                &mut detail,
            )
        };
        match st {
            DsguardStatus::InvalidModel => {
                refused += 1;
                assert_ne!(
                    detail,
                    DsguardDetail::NONE,
                    "model {k}: a refusal names its part"
                );
                continue;
            }
            DsguardStatus::Ok => accepted += 1,
            other => panic!("model {k}: status {other:?}"),
        }
        let mut mass = f64::NAN;
        // SAFETY: a handle from init.
        let st = unsafe { dsguard_model6_total_mass(model, &mut mass) };
        assert_eq!(st, DsguardStatus::Ok);
        assert!(mass.is_finite() && mass > 0.0, "model {k}: mass {mass}");
        let mut ws = null_mut();
        // SAFETY: storage of the queried size.
        let st = unsafe {
            dsguard_workspace6_init(
                ws_mem.as_mut_ptr().cast::<c_void>(),
                ws_mem.len() * 8,
                &mut ws,
            )
        };
        assert_eq!(st, DsguardStatus::Ok);
        let q: [f64; 6] = core::array::from_fn(|_| (bits.next() % 2000) as f64 * 0.003 - 3.0);
        let mut out = MaybeUninit::<DsguardEval6>::uninit();
        // SAFETY: handles from init, six joint angles, an output struct.
        let st = unsafe { dsguard_eval6(model, ws, q.as_ptr(), out.as_mut_ptr(), &mut detail) };
        match st {
            DsguardStatus::Ok | DsguardStatus::NotConverged => {
                evaluated += 1;
                // SAFETY: written on these statuses.
                let e = unsafe { out.assume_init() };
                let all = [e.s, e.det_jstar, e.det_d]
                    .into_iter()
                    .chain(e.jstar)
                    .chain(e.d)
                    .chain(e.dq)
                    .chain(e.p_e);
                for v in all {
                    assert!(
                        v.is_finite(),
                        "model {k}: a non-finite result with status {st:?}"
                    );
                }
            }
            DsguardStatus::SingularInertia | DsguardStatus::NonFiniteResult => {}
            other => panic!("model {k}: eval status {other:?}"),
        }
    }
    // the junk reaches both sides of the validation
    assert!(
        refused > 1000 && accepted > 100,
        "refused {refused}, accepted {accepted}"
    );
    assert!(evaluated > 100, "evaluated {evaluated}");
}

/// Every pointer argument null, storage too small by one byte or off its
/// alignment by one byte: the own status of each, nothing written.
#[test]
fn null_pointers_and_bad_storage_are_refused() {
    let p = common::spatial6_params();
    let mut model_mem = vec![0u64; dsguard_model6_size().div_ceil(8) + 1];
    let len = dsguard_model6_size();
    let mem = model_mem.as_mut_ptr().cast::<c_void>();
    let mut model = null_mut();
    let mut detail = DsguardDetail::NONE;
    // SAFETY: every pointer is null or valid for the length given.
    unsafe {
        use DsguardStatus::*;
        assert_eq!(
            dsguard_model6_init(null_mut(), len, &p, &mut model, &mut detail),
            NullPointer
        );
        assert_eq!(
            dsguard_model6_init(mem, len, null(), &mut model, &mut detail),
            NullPointer
        );
        assert_eq!(
            dsguard_model6_init(mem, len, &p, null_mut(), &mut detail),
            NullPointer
        );
        assert_eq!(
            dsguard_model6_init(mem, len - 1, &p, &mut model, &mut detail),
            StorageTooSmall
        );
        assert_eq!(
            dsguard_model6_init(mem, 0, &p, &mut model, &mut detail),
            StorageTooSmall
        );
        let off = mem.cast::<u8>().add(1).cast::<c_void>();
        assert_eq!(
            dsguard_model6_init(off, len, &p, &mut model, &mut detail),
            StorageMisaligned
        );
        assert!(model.is_null(), "nothing written on a refusal");
        assert_eq!(
            dsguard_model6_init(mem, len, &p, &mut model, null_mut()),
            Ok
        );
        let mut mass = 0.0;
        assert_eq!(dsguard_model6_total_mass(null(), &mut mass), NullPointer);
        assert_eq!(dsguard_model6_total_mass(model, null_mut()), NullPointer);

        let mut ws_mem = vec![0u64; dsguard_workspace6_size().div_ceil(8)];
        let wmem = ws_mem.as_mut_ptr().cast::<c_void>();
        let mut ws = null_mut();
        assert_eq!(dsguard_workspace6_init(wmem, 7, &mut ws), StorageTooSmall);
        assert_eq!(
            dsguard_workspace6_init(wmem, ws_mem.len() * 8, null_mut()),
            NullPointer
        );
        assert_eq!(dsguard_workspace6_init(wmem, ws_mem.len() * 8, &mut ws), Ok);
        let mut out = MaybeUninit::<DsguardEval6>::uninit();
        let q = Q0;
        assert_eq!(
            dsguard_eval6(null(), ws, q.as_ptr(), out.as_mut_ptr(), null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_eval6(model, null_mut(), q.as_ptr(), out.as_mut_ptr(), null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_eval6(model, ws, null(), out.as_mut_ptr(), null_mut()),
            NullPointer
        );
        // rates before any evaluation: refused, not computed from garbage
        let twist = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0];
        let (mut qd, mut w0) = ([f64::NAN; 6], [f64::NAN; 3]);
        let (quat, h) = ([1.0, 0.0, 0.0, 0.0], [0.0; 3]);
        let mut rates = || {
            dsguard_resolved_rates6(
                ws,
                quat.as_ptr(),
                h.as_ptr(),
                twist.as_ptr(),
                qd.as_mut_ptr(),
                w0.as_mut_ptr(),
            )
        };
        assert_eq!(rates(), NotEvaluated);

        // a null output is allowed (the workspace alone serves the rates)
        assert_eq!(
            dsguard_eval6(model, ws, q.as_ptr(), null_mut(), null_mut()),
            Ok
        );
        assert_eq!(rates(), Ok);
        assert!(qd.iter().chain(w0.iter()).all(|v| v.is_finite()));

        let mut mp = MaybeUninit::<DsguardMarginParams>::uninit();
        assert_eq!(
            dsguard_margin_params_default(1.0, 0.01, null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_margin_params_default(1.0, 0.01, mp.as_mut_ptr()),
            Ok
        );
        let mp = mp.assume_init();
        let lim = common::limits6();
        let mut cfg = MaybeUninit::<DsguardExecConfig6>::uninit();
        assert_eq!(
            dsguard_exec6_config_default(10_000_000, null(), &mp, cfg.as_mut_ptr(), null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_exec6_config_default(10_000_000, &lim, null(), cfg.as_mut_ptr(), null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_exec6_config_default(10_000_000, &lim, &mp, null_mut(), null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_exec6_config_default(10_000_000, &lim, &mp, cfg.as_mut_ptr(), null_mut()),
            Ok
        );
        let cfg = cfg.assume_init();
        let mut xm = vec![0u64; dsguard_exec6_size().div_ceil(8)];
        let xmem = xm.as_mut_ptr().cast::<c_void>();
        let mut exec = null_mut();
        let xlen = xm.len() * 8;
        assert_eq!(
            dsguard_exec6_init(null_mut(), xlen, model, &cfg, &mut exec, null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_exec6_init(xmem, xlen, null(), &cfg, &mut exec, null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_exec6_init(xmem, xlen, model, null(), &mut exec, null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_exec6_init(xmem, xlen, model, &cfg, null_mut(), null_mut()),
            NullPointer
        );
        assert_eq!(
            dsguard_exec6_init(xmem, 100, model, &cfg, &mut exec, null_mut()),
            StorageTooSmall
        );
        assert!(exec.is_null());
        let mut input = Box::<DsguardTickInput>::default();
        let mut output = Box::<DsguardTickOutput>::default();
        assert_eq!(
            dsguard_exec6_tick(null_mut(), &*input, &mut *output),
            NullPointer
        );
        assert_eq!(
            dsguard_exec6_init(xmem, xlen, model, &cfg, &mut exec, null_mut()),
            Ok
        );
        assert_eq!(dsguard_exec6_tick(exec, null(), &mut *output), NullPointer);
        assert_eq!(dsguard_exec6_tick(exec, &*input, null_mut()), NullPointer);
        assert_eq!(dsguard_exec6_tick_end(exec, 5, null_mut()), NullPointer);
        assert_eq!(
            dsguard_exec6_request_start(exec, null(), null_mut()),
            NullPointer
        );
        assert_eq!(dsguard_exec6_request_rearm(null_mut()), NullPointer);
        assert_eq!(dsguard_exec6_request_abort(null_mut(), 1), NullPointer);
        assert_eq!(
            dsguard_exec6_plan_slice(null_mut(), 16, null_mut()),
            NullPointer
        );
        // a count beyond the array: refused, the tick did not run
        input.n_states = u32::MAX;
        assert_eq!(
            dsguard_exec6_tick(exec, &*input, &mut *output),
            InvalidArgument
        );
        assert_eq!(*output, DsguardTickOutput::default(), "nothing written");
    }
}

/// Calls out of order and hostile values on a tracking executive: a tick
/// end without a tick, replanner slices and a re-arm with nothing to do, a
/// clock at `u64::MAX`, running backwards or failed, states full of NaN or
/// of another arm. Every status is defined, every command finite, and a
/// fault only ever ramps the command down.
#[test]
fn calls_out_of_order_and_hostile_states_keep_the_command_finite() {
    // SAFETY: the helper meets the interface's contract; `c` outlives every
    // use of its handle.
    unsafe {
        let c = common::exec6_tracking(&Q0);
        let e = c.exec;
        let mut out = Box::<DsguardTickOutput>::default();
        let mut status = u32::MAX;
        assert_eq!(
            dsguard_exec6_tick_end(e, 1, &mut *out),
            DsguardStatus::InvalidArgument
        );
        assert_eq!(
            dsguard_exec6_plan_slice(e, u32::MAX, &mut status),
            DsguardStatus::Ok
        );
        assert_eq!(status, DsguardJobStatus::Idle as u32);
        assert_eq!(dsguard_exec6_request_rearm(e), DsguardStatus::Ok);
        let mut bits = Bits::seeded(0xc0ff_ee00_0000_0008);
        let mut q = Q0;
        let mut t = 1_000_000_000u64;
        let mut faulted_at = None;
        let mut last_speed = f64::INFINITY;
        for k in 0..600u64 {
            t = t.saturating_add(10_000_000);
            let mut input = common::tick_input(k, t, &q, &out.cmd.qdot);
            match k % 50 {
                10 => input.now_ns = u64::MAX,
                11 => input.now_ns = 0,
                12 => input.clock_valid = 0,
                20 => input.states[0].q = [f64::NAN; 7],
                21 => input.states[0].quat_wxyz = [1e300, 0.0, 0.0, 0.0],
                22 => input.states[0].qdot = [1e300; 7],
                23 => input.n_states = 0,
                30 => input.states[0].seq = u64::MAX,
                31 => {
                    input.states[0].n_joints = 7;
                    let st = dsguard_exec6_tick(e, &*input, &mut *out);
                    assert_eq!(st, DsguardStatus::WrongJointCount);
                    continue;
                }
                40 => {
                    let junk = bits.hostile();
                    input.states[0].q[(k % 6) as usize] = junk;
                    input.states[0].t_ns = bits.next();
                }
                _ => {}
            }
            assert_eq!(
                dsguard_exec6_tick(e, &*input, &mut *out),
                DsguardStatus::Ok,
                "tick {k}"
            );
            if out.cmd_valid == 1 {
                let cmd = &out.cmd.qdot[..6];
                assert!(
                    cmd.iter().all(|v| v.is_finite()),
                    "tick {k}: command {cmd:?}"
                );
                let speed = cmd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if faulted_at.is_some() {
                    assert!(
                        speed <= last_speed + 1e-12,
                        "tick {k}: a fault only ramps down"
                    );
                }
                last_speed = speed;
                q.iter_mut().zip(cmd).for_each(|(q, v)| *q += v * 0.01);
            }
            if out.mode == DsguardMode::Fault as u32 && faulted_at.is_none() {
                faulted_at = Some(k);
            }
            for ev in &out.events[..out.n_events as usize] {
                assert!(
                    ev.values.iter().all(|v| !v.is_infinite()),
                    "tick {k}: event {ev:?}"
                );
            }
            assert_eq!(
                dsguard_exec6_plan_slice(e, 16, &mut status),
                DsguardStatus::Ok
            );
        }
    }
}

/// Path requests the executive cannot fly as written: a NaN or a zero
/// duration are refused, and so are an arc without a chord (it used to be
/// accepted and latch EXTERNAL at the next tick, a code that names a
/// ground abort) and a rotation of pi or more (accepted and flown the short
/// way round: 4 rad about z as 2.28 rad about -z).
#[test]
fn path_requests_that_cannot_be_flown_as_written_are_refused() {
    // SAFETY: the helper meets the interface's contract.
    unsafe {
        let c = common::exec6_tracking(&Q0);
        let e = c.exec;
        let line = DsguardPathSpec {
            delta_r: [0.05, 0.0, 0.0],
            bulge: [0.0, 0.0, 1.0],
            t_f: 2.0,
            ..Default::default()
        };
        let mut detail = DsguardDetail::NONE;
        assert_eq!(
            dsguard_exec6_request_start(e, &line, &mut detail),
            DsguardStatus::Ok
        );
        let refused = [
            (
                DsguardPathSpec { t_f: 0.0, ..line },
                DsguardStatus::InvalidArgument,
            ),
            (
                DsguardPathSpec {
                    t_f: f64::NAN,
                    ..line
                },
                DsguardStatus::NonFiniteInput,
            ),
            (
                DsguardPathSpec {
                    delta_r: [0.0; 3],
                    sagitta: 0.1,
                    ..line
                },
                DsguardStatus::InvalidArgument,
            ),
            (
                DsguardPathSpec {
                    delta_r: [0.0, 0.0, 0.1],
                    sagitta: 0.1,
                    ..line
                },
                DsguardStatus::InvalidArgument,
            ),
            (
                DsguardPathSpec {
                    delta_rot: [0.0, 0.0, 4.0],
                    ..line
                },
                DsguardStatus::InvalidArgument,
            ),
            (
                DsguardPathSpec {
                    delta_rot: [0.0, core::f64::consts::PI, 0.0],
                    ..line
                },
                DsguardStatus::InvalidArgument,
            ),
        ];
        for (spec, want) in refused {
            let st = dsguard_exec6_request_start(e, &spec, null_mut());
            assert_eq!(st, want, "{spec:?}");
        }
        // the accepted line is what flies: track to completion, no fault
        let mut out = Box::<DsguardTickOutput>::default();
        let mut q = Q0;
        for k in 0..900u64 {
            let input = common::tick_input(k, 1_000_000_000 + k * 10_000_000, &q, &out.cmd.qdot);
            assert_eq!(dsguard_exec6_tick(e, &*input, &mut *out), DsguardStatus::Ok);
            assert_ne!(
                out.mode,
                DsguardMode::Fault as u32,
                "tick {k}: fault {}",
                out.telemetry.fault_code
            );
            q.iter_mut()
                .zip(out.cmd.qdot)
                .for_each(|(q, v)| *q += v * 0.01);
            if out.mode == DsguardMode::Done as u32 {
                return;
            }
        }
        panic!("the line did not complete in 9 s");
    }
}

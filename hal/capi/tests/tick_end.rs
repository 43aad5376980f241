//! `dsguard_exec6_tick_end` gives the telemetry of a tick its execution
//! time by the caller's clock: `exec_ns` is the end reading less the tick's
//! `now_ns` and `exec_max_ns` the worst so far, and a call without a tick
//! to complete (none since the last call, an invalid clock, an end before
//! the start) is refused with nothing written.

use dsguard_capi::exec::*;
use dsguard_capi::DsguardStatus;

mod common;

const Q0: [f64; 6] = [0.2, 0.5, -1.0, 0.3, 0.8, 0.1];

#[test]
fn tick_end_fills_exec_ns_and_its_maximum() {
    // SAFETY: the helpers meet the interface's contract; `c` outlives every
    // use of its handle.
    unsafe {
        let c = common::exec6_tracking(&Q0);
        let e = c.exec;
        let mut out = Box::<DsguardTickOutput>::default();
        let mut q = Q0;
        // the framework's clock: tick start, and the end read after the call
        let durations = [120_000u64, 310_000, 95_000, 310_001, 7];
        let mut worst = 0;
        for (seq, d) in durations.iter().enumerate() {
            let t = 2_000_000_000 + seq as u64 * 10_000_000;
            let input = common::tick_input(seq as u64, t, &q, &out.cmd.qdot);
            assert_eq!(dsguard_exec6_tick(e, &*input, &mut *out), DsguardStatus::Ok);
            assert_eq!(out.telemetry_valid, 1);
            // without the end reading the tick reports no time
            assert_eq!((out.telemetry.exec_ns, out.telemetry.exec_max_ns), (0, 0));
            assert_eq!(
                dsguard_exec6_tick_end(e, t + d, &mut *out),
                DsguardStatus::Ok
            );
            worst = worst.max(*d);
            assert_eq!(out.telemetry.exec_ns, *d);
            assert_eq!(out.telemetry.exec_max_ns, worst);
            // once per tick: a second call finds nothing to complete
            let before = *out;
            let st = dsguard_exec6_tick_end(e, t + d + 1, &mut *out);
            assert_eq!(st, DsguardStatus::InvalidArgument);
            assert_eq!(*out, before, "nothing written");
            q.iter_mut()
                .zip(out.cmd.qdot)
                .for_each(|(q, v)| *q += v * 0.01);
        }
        assert_eq!(worst, 310_001);
        assert_eq!(out.mode, DsguardMode::Track as u32);

        // an end reading before the tick's start is refused
        let t = 3_000_000_000;
        let input = common::tick_input(10, t, &q, &out.cmd.qdot);
        assert_eq!(dsguard_exec6_tick(e, &*input, &mut *out), DsguardStatus::Ok);
        let before = *out;
        let st = dsguard_exec6_tick_end(e, t - 1, &mut *out);
        assert_eq!(st, DsguardStatus::InvalidArgument);
        assert_eq!(*out, before);

        // a tick whose clock failed has no start to measure from
        let mut input = common::tick_input(11, t + 10_000_000, &q, &out.cmd.qdot);
        input.clock_valid = 0;
        assert_eq!(dsguard_exec6_tick(e, &*input, &mut *out), DsguardStatus::Ok);
        let st = dsguard_exec6_tick_end(e, t + 20_000_000, &mut *out);
        assert_eq!(st, DsguardStatus::InvalidArgument);

        // a tick that did not run (too many states) leaves none either
        let mut input = common::tick_input(12, t + 20_000_000, &q, &out.cmd.qdot);
        input.n_states = u32::MAX;
        assert_eq!(
            dsguard_exec6_tick(e, &*input, &mut *out),
            DsguardStatus::InvalidArgument
        );
        let st = dsguard_exec6_tick_end(e, t + 30_000_000, &mut *out);
        assert_eq!(st, DsguardStatus::InvalidArgument);

        // null pointers are a status
        let nul = DsguardStatus::NullPointer;
        assert_eq!(
            dsguard_exec6_tick_end(core::ptr::null_mut(), 0, &mut *out),
            nul
        );
        assert_eq!(dsguard_exec6_tick_end(e, 0, core::ptr::null_mut()), nul);
    }
}

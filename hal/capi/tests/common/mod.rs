//! Shared by the C interface's Rust tests.

use dsguard_capi::exec::DsguardLimits6;
use dsguard_capi::model::{DsguardBody, DsguardJoint, DsguardModel6Params};

/// The built-in spatial arm (`dsguard::robots::spatial6`) as the C
/// interface's parameter struct (matrices row-major).
pub fn spatial6_params() -> DsguardModel6Params {
    let m = dsguard::robots::spatial6().expect("built-in arm");
    let row = |a: &dsguard::Mat3| {
        let mut o = [0.0; 9];
        o.iter_mut()
            .zip(a.transpose().iter())
            .for_each(|(d, s)| *d = *s);
        o
    };
    let v3 = |v: &dsguard::Vec3| [v.x, v.y, v.z];
    let body = |b: &dsguard::Body| DsguardBody {
        mass: b.mass(),
        com: v3(b.com()),
        inertia: row(b.inertia()),
    };
    let mut p = DsguardModel6Params {
        base: body(m.base()),
        ee_point: v3(m.ee().point()),
        ee_rot: row(m.ee().rot()),
        ..Default::default()
    };
    for (k, (j, l)) in m.joints().iter().zip(m.links().iter()).enumerate() {
        p.joints[k] = DsguardJoint {
            origin: v3(j.origin()),
            rot: row(j.rot()),
            axis: v3(j.axis()),
        };
        p.links[k] = body(l);
    }
    p
}

/// Joint limits for the tests: ±3 rad, 0.5 rad/s, 1 rad/s² (tracking and stop).
pub fn limits6() -> DsguardLimits6 {
    DsguardLimits6 {
        q_min: [-3.0; 6],
        q_max: [3.0; 6],
        v_max: [0.5; 6],
        a_max: [1.0; 6],
        decel: [1.0; 6],
    }
}

/// A C-interface executive for the built-in arm in storage of its own,
/// `S0` a tenth of `S` at `q0`, with a 5 cm start requested (see
/// [`exec6_tracking`]).
// not every test crate that shares this module uses it
#[allow(dead_code)]
pub struct CExec6 {
    /// The handle.
    pub exec: *mut dsguard_capi::exec::DsguardExec6,
    _model: Vec<u64>,
    _exec: Vec<u64>,
}

/// Builds a [`CExec6`] through the C interface.
///
/// # Safety
/// None beyond the interface's contract, which this meets; the handle is
/// valid while the returned value lives.
#[allow(dead_code)]
pub unsafe fn exec6_tracking(q0: &[f64; 6]) -> CExec6 {
    use core::ffi::c_void;
    use core::mem::MaybeUninit;
    use core::ptr::null_mut;
    use dsguard_capi::exec::*;
    use dsguard_capi::margin::*;
    use dsguard_capi::model::*;
    use dsguard_capi::{DsguardDetail, DsguardStatus};
    let ok = DsguardStatus::Ok;
    let mut detail = DsguardDetail::NONE;
    let mut mm = vec![0u64; dsguard_model6_size().div_ceil(8)];
    let mut model = null_mut();
    let params = spatial6_params();
    let mmem = mm.as_mut_ptr().cast::<c_void>();
    let st = dsguard_model6_init(mmem, mm.len() * 8, &params, &mut model, &mut detail);
    assert_eq!(st, ok);
    let mut mp = MaybeUninit::<DsguardMarginParams>::uninit();
    assert_eq!(
        dsguard_margin_params_default(1.0, 0.01, mp.as_mut_ptr()),
        ok
    );
    let mut ev = dsguard::Evaluation::<6>::new();
    ev.update(&dsguard::robots::spatial6().expect("spatial6"), q0)
        .expect("evaluation");
    let mp = DsguardMarginParams {
        s0: 0.1 * ev.measures().s,
        ..mp.assume_init()
    };
    let lim = limits6();
    let mut cfg = MaybeUninit::<DsguardExecConfig6>::uninit();
    let st = dsguard_exec6_config_default(10_000_000, &lim, &mp, cfg.as_mut_ptr(), &mut detail);
    assert_eq!(st, ok);
    let cfg = cfg.assume_init();
    let mut xm = vec![0u64; dsguard_exec6_size().div_ceil(8)];
    let mut exec = null_mut();
    let xmem = xm.as_mut_ptr().cast::<c_void>();
    let st = dsguard_exec6_init(xmem, xm.len() * 8, model, &cfg, &mut exec, &mut detail);
    assert_eq!(st, ok);
    let spec = DsguardPathSpec {
        delta_r: [0.05, 0.0, 0.0],
        bulge: [0.0, 0.0, 1.0],
        t_f: 1.0,
        ..Default::default()
    };
    assert_eq!(dsguard_exec6_request_start(exec, &spec, &mut detail), ok);
    CExec6 {
        exec,
        _model: mm,
        _exec: xm,
    }
}

/// The input of one tick at `t_ns` with one state (`seq`, joints `q`,
/// rates `qdot`, base attitude identity).
#[allow(dead_code)]
pub fn tick_input(
    seq: u64,
    t_ns: u64,
    q: &[f64; 6],
    qdot: &[f64; 7],
) -> Box<dsguard_capi::exec::DsguardTickInput> {
    let mut input = Box::new(dsguard_capi::exec::DsguardTickInput {
        now_ns: t_ns,
        clock_valid: 1,
        n_states: 1,
        ..Default::default()
    });
    let s = &mut input.states[0];
    (s.seq, s.t_ns, s.t_att_ns, s.n_joints, s.flags) = (seq, t_ns, t_ns, 6, 1);
    s.q[..6].copy_from_slice(q);
    s.qdot = *qdot;
    s.quat_wxyz = [1.0, 0.0, 0.0, 0.0];
    input
}

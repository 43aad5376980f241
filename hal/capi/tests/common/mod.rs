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

//! The robots, inputs and body of the `full` benchmark, in one home for the
//! criterion benchmark (`benches/core.rs`) and the instruction count
//! (`tests/eval_count.rs`): update, measures, resolved rates.
#![allow(dead_code)] // each includer uses part of it

use dsguard::frames::{Attitude, Mat3, Vec3, Vec6};
use dsguard::model::{Body, Joint};
use dsguard::motion::resolved_rates;
use dsguard::{robots, Evaluation, InboardEvaluation, Measures, RobotModel};

/// The inputs of one `full` call besides the model and the workspace.
pub struct Inputs<const N: usize> {
    /// Joint angles (rad).
    pub q: [f64; N],
    /// Base attitude.
    pub att: Attitude,
    /// Angular momentum, inertial (N m s).
    pub h: Vec3,
    /// Commanded end-effector twist, inertial.
    pub twist: Vec6,
}

fn inputs<const N: usize>(q: [f64; N]) -> Inputs<N> {
    Inputs {
        q,
        att: Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3),
        h: Vec3::new(0.5, 0.3, 0.1),
        twist: Vec6::new(0.01, 0.02, -0.01, 0.0, 0.01, 0.0),
    }
}

/// The 6-joint example arm's benchmark inputs.
pub fn inputs6() -> Inputs<6> {
    inputs([0.3, -0.7, 1.1, 0.4, -0.9, 0.6])
}

/// The 7-joint arm's benchmark inputs.
pub fn inputs7() -> Inputs<7> {
    inputs([0.3, -0.7, 1.1, 0.4, -0.9, 0.6, 0.5])
}

/// The 6-joint example arm with a seventh joint: a roll about the last
/// link's z axis 0.1 m out, carrying a 2 kg tool body; the end-effector
/// frame moves onto it unchanged.
pub fn spatial7_model() -> RobotModel<7> {
    let m6 = robots::spatial6().expect("example robot");
    let wrist = Joint::try_at(Vec3::new(0.0, 0.0, 0.1), Vec3::z()).expect("unit axis");
    let tool = Body::try_new(
        2.0,
        Vec3::new(0.0, 0.0, 0.05),
        Mat3::from_diagonal(&Vec3::new(0.004, 0.004, 0.002)),
    )
    .expect("valid body");
    let joints = core::array::from_fn(|k| m6.joints().get(k).copied().unwrap_or(wrist));
    let links = core::array::from_fn(|k| m6.links().get(k).copied().unwrap_or(tool));
    RobotModel::try_new(*m6.base(), joints, links, *m6.ee()).expect("valid model")
}

/// The body of the `full` benchmark: update, measures, resolved rates;
/// `true` when both succeed.
#[inline(always)]
pub fn full<const N: usize>(
    e: &mut Evaluation<N>,
    m: &RobotModel<N>,
    x: &Inputs<N>,
) -> (bool, Measures) {
    let mut ok = e.update(m, &x.q).is_ok();
    let s = e.measures();
    ok &= resolved_rates(e, &x.att, &x.h, &x.twist).is_ok();
    (ok, s)
}

/// The `full` body on the inboard route ([`InboardEvaluation`]): update,
/// measures, resolved rates of the full task; `true` when both succeed.
#[inline(always)]
pub fn full_inboard<const N: usize>(
    e: &mut InboardEvaluation<N>,
    m: &RobotModel<N>,
    x: &Inputs<N>,
) -> (bool, Measures) {
    let mut ok = e.update(m, &x.q).is_ok();
    let s = e.measures();
    ok &= e.resolved_rates(&x.att, &x.h, &x.twist).is_ok();
    (ok, s)
}

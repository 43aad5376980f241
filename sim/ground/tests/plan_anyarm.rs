//! `dsguard plan` on the 7-joint Kinova Gen3 (full-pose task, redundant:
//! `S = det(D) sqrt(det(J* J*^T)) >= 0`), and its verdicts re-checked by a
//! second route that shares only the kinematics (link frames) with the
//! planner:
//!
//! * the angular momentum is summed body by body, `h = Σ_k (I_k ω_k + m_k
//!   r_k × v_k)` about the system centre of mass, with each body's `ω_k`
//!   and `v_k` from central differences of its frame and position;
//! * the end-effector twist is a central difference of its pose;
//! * both are linear in `(ω0, q_dot)`: their columns give `h = A ω0 + B
//!   q_dot` and `v_E = C ω0 + E q_dot`, hence the generalised Jacobian
//!   `J = E - C A^-1 B` and the drift `C A^-1 h`; the joint rates are the
//!   minimum-norm ones `J^+ (v_path - drift)` by SVD, and `S = det(A)
//!   sqrt(det(J J^T))`;
//! * the motion is integrated by fixed-step RK4 (not the planner's adaptive
//!   Dormand–Prince), from the reported initial configuration and attitude.
//!
//! The feasible witness must keep `S > S0` over the path and reach its end
//! on the path; the infeasible one must drop below `S0`. Along the way the
//! second route's `S` matches the core's to 1e-5 relative, and its worst
//! margin the planner's to 1e-4 `S0`.

use std::path::{Path, PathBuf};

use dsguard::kinematics::Kinematics;
use dsguard::path::SpatialLine;
use dsguard::{Attitude, Evaluation, Mat3, RobotModel, Task, Vec3};
use dsguard_files::urdf::{load_file, LoadOptions, LoadedModel};
use nalgebra::{SMatrix, SVector};
use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const SCENARIO: &str = "sim/ground/tests/anyarm/gen3_short.toml";
const T_F: f64 = 10.0;
const H: [f64; 3] = [0.5, 0.3, 0.1];
const S0: f64 = 4.0e4;
const SEED: [f64; 7] = [0.0, 0.5, 0.0, 1.5, 0.0, 0.8, 0.0];
const DELTA: [f64; 3] = [0.05, 0.0, 0.03];
/// Finite-difference step (rad, and s for the rates).
const EPS: f64 = 1e-6;

fn gen3() -> RobotModel<7> {
    let r = load_file(
        &root().join("robots/gen3_7dof_spacecraft.urdf"),
        &LoadOptions::default(),
    )
    .unwrap();
    assert_eq!(r.task(), Task::FULL);
    match r.model {
        LoadedModel::Spatial7(m) => m,
        other => panic!("expected the 7-joint model, got {other}"),
    }
}

/// The scenario's path, built as `dsguard plan` documents it: from the
/// seed's end-effector point and frame (base at the identity), a line by
/// `DELTA`, orientation held.
fn path(m: &RobotModel<7>) -> SpatialLine {
    let mut k = Kinematics::<7>::default();
    k.update(m, &SEED);
    let a = k.p_e;
    let qa = dsguard::rotation::quat_from_rotation(&k.rot_e_base);
    SpatialLine::try_new(a, a + Vec3::from(DELTA), qa, qa, T_F).unwrap()
}

/// Every body's frame (inertial) and CM position from the system CM, and
/// the end-effector point and frame, at joint angles `q` and base
/// orientation `r0`.
struct Frames {
    rot: Vec<Mat3>,
    pos: Vec<Vec3>,
    ee_p: Vec3,
    ee_r: Mat3,
}

fn frames(m: &RobotModel<7>, q: &[f64; 7], r0: &Mat3) -> Frames {
    let mut k = Kinematics::<7>::default();
    k.update(m, q);
    let mut rot = vec![*r0];
    let mut pos = vec![r0 * (m.base().com() - k.c_base)];
    for i in 0..7 {
        rot.push(r0 * k.rot_link_base[i]);
        pos.push(r0 * (k.rho_link_base[i] - k.c_base));
    }
    Frames {
        rot,
        pos,
        ee_p: r0 * k.p_e,
        ee_r: r0 * k.rot_e_base,
    }
}

fn vee(w: &Mat3) -> Vec3 {
    Vec3::new(
        0.5 * (w.m32 - w.m23),
        0.5 * (w.m13 - w.m31),
        0.5 * (w.m21 - w.m12),
    )
}

fn rot_exp(w: &Vec3) -> Mat3 {
    Attitude::from_axis_angle(w, w.norm()).rotation()
}

/// Momentum (body by body) and end-effector twist produced by base rate
/// `w0` (inertial) and joint rates `qd`, by central differences in time.
fn momentum_and_twist(
    m: &RobotModel<7>,
    q: &[f64; 7],
    r0: &Mat3,
    w0: &Vec3,
    qd: &[f64; 7],
) -> (Vec3, SVector<f64, 6>) {
    let at = |sgn: f64| {
        let qq: [f64; 7] = core::array::from_fn(|i| q[i] + sgn * EPS * qd[i]);
        let rr = rot_exp(&(w0 * (sgn * EPS))) * r0;
        frames(m, &qq, &rr)
    };
    let (p, n) = (at(1.0), at(-1.0));
    let mid = frames(m, q, r0);
    let masses: Vec<f64> = std::iter::once(m.base().mass())
        .chain(m.links().iter().map(|l| l.mass()))
        .collect();
    let inertias: Vec<Mat3> = std::iter::once(*m.base().inertia())
        .chain(m.links().iter().map(|l| *l.inertia()))
        .collect();
    let mut h = Vec3::zeros();
    for b in 0..8 {
        let v = (p.pos[b] - n.pos[b]) / (2.0 * EPS);
        let w = vee(&((p.rot[b] - n.rot[b]) / (2.0 * EPS) * mid.rot[b].transpose()));
        let i_in = mid.rot[b] * inertias[b] * mid.rot[b].transpose();
        h += i_in * w + mid.pos[b].cross(&v) * masses[b];
    }
    let v_e = (p.ee_p - n.ee_p) / (2.0 * EPS);
    let w_e = vee(&((p.ee_r - n.ee_r) / (2.0 * EPS) * mid.ee_r.transpose()));
    (h, SVector::from([v_e.x, v_e.y, v_e.z, w_e.x, w_e.y, w_e.z]))
}

/// The second route at one state: joint rates, base rate (inertial) and `S`.
fn rates(
    m: &RobotModel<7>,
    q: &[f64; 7],
    r0: &Mat3,
    v_path: &SVector<f64, 6>,
) -> ([f64; 7], Vec3, f64) {
    let mut a = SMatrix::<f64, 3, 3>::zeros();
    let mut c = SMatrix::<f64, 6, 3>::zeros();
    for i in 0..3 {
        let (h, v) = momentum_and_twist(m, q, r0, &Vec3::ith(i, 1.0), &[0.0; 7]);
        a.set_column(i, &h);
        c.set_column(i, &v);
    }
    let mut b = SMatrix::<f64, 3, 7>::zeros();
    let mut e = SMatrix::<f64, 6, 7>::zeros();
    for j in 0..7 {
        let mut qd = [0.0; 7];
        qd[j] = 1.0;
        let (h, v) = momentum_and_twist(m, q, r0, &Vec3::zeros(), &qd);
        b.set_column(j, &h);
        e.set_column(j, &v);
    }
    let a_inv = a.try_inverse().unwrap();
    let j = e - c * a_inv * b;
    let drift = c * a_inv * Vec3::from(H);
    let s = a.determinant() * (j * j.transpose()).determinant().sqrt();
    let qd = j.pseudo_inverse(1e-12).unwrap() * (v_path - drift);
    let qd: [f64; 7] = core::array::from_fn(|i| qd[i]);
    let w0 = a_inv * (Vec3::from(H) - b * SVector::from(qd));
    (qd, w0, s)
}

/// The core's `S` at a state, for comparison.
fn core_s(m: &RobotModel<7>, q: &[f64; 7]) -> f64 {
    let mut ev = Evaluation::<7>::new();
    ev.update(m, q).unwrap();
    ev.measures().s
}

/// What the second route found for one initial state.
struct Check {
    worst_margin: f64,
    /// `(S_route, S_core)` at every node reached.
    s_pairs: Vec<(f64, f64)>,
    end_position_error: f64,
    completed: bool,
}

/// Fixed-step RK4 over the path from `(q0, att0)`; stops early when `S`
/// drops below `S0 / 10` (the run is then infeasible: the rates grow
/// without bound towards `S = 0`).
fn integrate(m: &RobotModel<7>, line: &SpatialLine, q0: [f64; 7], att0: Attitude) -> Check {
    let steps = 1000;
    let dt = T_F / f64::from(steps);
    type State = ([f64; 7], Mat3);
    let deriv =
        |x: &State, t: f64| -> ([f64; 7], Vec3, f64) { rates(m, &x.0, &x.1, &line.twist(t)) };
    let advance = |x: &State, d: &([f64; 7], Vec3, f64), h: f64| -> State {
        let q = core::array::from_fn(|i| x.0[i] + h * d.0[i]);
        (q, rot_exp(&(d.1 * h)) * x.1)
    };
    let mut x: State = (q0, att0.rotation());
    let mut worst = f64::INFINITY;
    let mut pairs = Vec::new();
    let mut completed = true;
    for k in 0..steps {
        let t = f64::from(k) * dt;
        let k1 = deriv(&x, t);
        pairs.push((k1.2, core_s(m, &x.0)));
        worst = worst.min(k1.2 - S0);
        if k1.2 < 0.1 * S0 {
            completed = false;
            break;
        }
        let k2 = deriv(&advance(&x, &k1, 0.5 * dt), t + 0.5 * dt);
        let k3 = deriv(&advance(&x, &k2, 0.5 * dt), t + 0.5 * dt);
        let k4 = deriv(&advance(&x, &k3, dt), t + dt);
        let q = core::array::from_fn(|i| {
            x.0[i] + dt / 6.0 * (k1.0[i] + 2.0 * k2.0[i] + 2.0 * k3.0[i] + k4.0[i])
        });
        let w = (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (dt / 6.0);
        x = (q, rot_exp(&w) * x.1);
    }
    let end = frames(m, &x.0, &x.1).ee_p;
    if completed {
        let (_, _, s_end) = deriv(&x, T_F);
        worst = worst.min(s_end - S0);
        pairs.push((s_end, core_s(m, &x.0)));
    }
    Check {
        worst_margin: worst,
        s_pairs: pairs,
        end_position_error: (end - line.pose(T_F).0).norm(),
        completed,
    }
}

fn witness(report: &Value, which: &str) -> (Attitude, [f64; 7], f64, String) {
    let w = report["witnesses"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["which"].as_str().unwrap().starts_with(which))
        .unwrap_or_else(|| panic!("no {which} witness in {report}"));
    let quat: Vec<f64> = serde_json::from_value(w["quat_wxyz"].clone()).unwrap();
    let q0: Vec<f64> = serde_json::from_value(w["q0_rad"].clone()).unwrap();
    (
        Attitude::try_new([quat[0], quat[1], quat[2], quat[3]]).unwrap(),
        q0.try_into().unwrap(),
        w["worst_margin"].as_f64().unwrap(),
        w["outcome"]["kind"].as_str().unwrap().to_owned(),
    )
}

#[test]
fn gen3_plan_verdicts_hold_under_a_second_route() {
    let out = std::env::temp_dir().join(format!("dsguard_plan_anyarm_{}", std::process::id()));
    let mut progress = |_: &str, _: u64, _: u64| {};
    let report = dsguard_ground::plan::run_with(
        &root().join(SCENARIO),
        &out,
        None,
        &mut |w| panic!("unexpected warning {w}"),
        &mut progress,
    )
    .unwrap();
    assert_eq!(report["kind"], "spatial7");
    assert_eq!(report["task"], "[vx vy vz wx wy wz]");
    assert_eq!(report["redundant"], true);
    let feasible = report["feasible"].as_u64().unwrap();
    let reachable = report["reachable"].as_u64().unwrap();
    assert!(feasible >= 1, "a feasible set is found: {report}");
    assert!(reachable > feasible, "and an infeasible attitude: {report}");

    let m = gen3();
    let line = path(&m);
    // The scenario's path starts where the seed's end-effector is: the
    // report's path is this one.
    let (att, q0, planner_margin, outcome) = witness(&report, "feasible");
    assert_eq!(outcome, "completed");
    assert!(planner_margin > 0.0);
    // The initial configuration puts the end-effector on the path start.
    let f0 = frames(&m, &q0, &att.rotation());
    assert!((f0.ee_p - line.pose(0.0).0).norm() < 1e-8);

    let ok = integrate(&m, &line, q0, att);
    let worst_rel = |c: &Check| {
        c.s_pairs
            .iter()
            .map(|(a, b)| ((a - b) / b).abs())
            .fold(0.0, f64::max)
    };
    println!(
        "feasible: planner margin {planner_margin:.6e}, second route {:.6e}, end error {:.2e} m, S route/core worst rel {:.2e} over {} nodes",
        ok.worst_margin,
        ok.end_position_error,
        worst_rel(&ok),
        ok.s_pairs.len()
    );
    assert!(ok.completed, "the feasible witness completes");
    assert!(
        ok.worst_margin > 0.0,
        "S stays above S0: worst margin {}",
        ok.worst_margin
    );
    assert!(
        (ok.worst_margin - planner_margin).abs() < 1e-4 * S0,
        "worst margin: second route {} vs planner {planner_margin}",
        ok.worst_margin
    );
    assert!(
        ok.end_position_error < 1e-6,
        "the second route ends on the path end ({} m)",
        ok.end_position_error
    );
    for (s_route, s_core) in &ok.s_pairs {
        assert!(
            (s_route - s_core).abs() <= 1e-5 * s_core.abs(),
            "S: route {s_route} vs core {s_core}"
        );
    }

    let (att, q0, planner_margin, _) = witness(&report, "infeasible");
    assert!(planner_margin < 0.0);
    let bad = integrate(&m, &line, q0, att);
    println!(
        "infeasible: planner margin {planner_margin:.6e}, second route {:.6e} (stopped early: {}), S route/core worst rel {:.2e} over {} nodes",
        bad.worst_margin,
        !bad.completed,
        worst_rel(&bad),
        bad.s_pairs.len()
    );
    assert!(
        bad.worst_margin < 0.0,
        "the infeasible witness drops below S0 by the second route too: {}",
        bad.worst_margin
    );
    for (s_route, s_core) in &bad.s_pairs {
        assert!(
            (s_route - s_core).abs() <= 1e-5 * s_core.abs().max(S0),
            "S: route {s_route} vs core {s_core}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

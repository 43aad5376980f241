//! The second route for the 7-joint Kinova Gen3 plans, shared by
//! `plan_anyarm.rs` (minimum-norm rates) and `plan_climb.rs` (plus the
//! null-space climb of `S`). It shares only the kinematics (link frames)
//! with the planner:
//!
//! * the angular momentum is summed body by body, `h = Σ_k (I_k ω_k + m_k
//!   r_k × v_k)` about the system centre of mass, with each body's `ω_k`
//!   and `v_k` from central differences of its frame and position;
//! * the end-effector twist is a central difference of its pose;
//! * both are linear in `(ω0, q_dot)`: their columns give `h = A ω0 + B
//!   q_dot` and `v_E = C ω0 + E q_dot`, hence the generalised Jacobian
//!   `J = E - C A^-1 B`, the drift `C A^-1 h` and `S = det(A) sqrt(det(J
//!   J^T))`;
//! * the joint rates are `J^+ (v_path - drift) + k (I - J^+ J) grad_q S`,
//!   the pseudo-inverse by SVD and `grad_q S` by central differences of
//!   this route's own `S` (step [`GRAD_STEP`]); `k = 0` gives the
//!   minimum-norm rates alone;
//! * the motion is integrated by fixed-step RK4 (not the planner's
//!   adaptive Dormand–Prince), from the reported initial configuration and
//!   attitude.
//!
//! The constants are those of the Gen3 scenario
//! `sim/ground/tests/anyarm/gen3_short.toml`.

use std::path::{Path, PathBuf};

use dsguard::kinematics::Kinematics;
use dsguard::path::SpatialLine;
use dsguard::{Attitude, Evaluation, Mat3, RobotModel, Task, Vec3};
use dsguard_files::urdf::{load_file, LoadOptions, LoadedModel};
use nalgebra::{SMatrix, SVector};
use serde_json::Value;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Path duration (s).
pub const T_F: f64 = 10.0;
/// Angular momentum (N m s, inertial).
pub const H: [f64; 3] = [0.5, 0.3, 0.1];
/// Margin (kg³ m⁹).
pub const S0: f64 = 4.0e4;
/// IK seed (rad).
pub const SEED: [f64; 7] = [0.0, 0.5, 0.0, 1.5, 0.0, 0.8, 0.0];
/// The line's displacement from the seed's end-effector point (m).
pub const DELTA: [f64; 3] = [0.05, 0.0, 0.03];
/// Finite-difference step in time (s) of the momentum and twist.
const EPS: f64 = 1e-6;
/// Central-difference step (rad) of this route's `grad_q S`: larger than
/// the core's 1e-6 because this route's `S` is itself a difference
/// quotient (relative noise ~1e-10); the truncation error at 1e-4 is of
/// order 1e-8 of `S`.
pub const GRAD_STEP: f64 = 1e-4;
/// RK4 steps over the path.
const RK4_STEPS: u32 = 1000;

/// The Gen3 model from the repository's URDF.
pub fn gen3() -> RobotModel<7> {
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
pub fn path(m: &RobotModel<7>) -> SpatialLine {
    let mut k = Kinematics::<7>::default();
    k.update(m, &SEED);
    let a = k.p_e;
    let qa = dsguard::rotation::quat_from_rotation(&k.rot_e_base);
    SpatialLine::try_new(a, a + Vec3::from(DELTA), qa, qa, T_F).unwrap()
}

/// Every body's frame (inertial) and CM position from the system CM, and
/// the end-effector point and frame, at joint angles `q` and base
/// orientation `r0`.
pub struct Frames {
    rot: Vec<Mat3>,
    pos: Vec<Vec3>,
    /// End-effector point (m, from the system CM, inertial).
    pub ee_p: Vec3,
    /// End-effector frame (inertial).
    pub ee_r: Mat3,
}

/// [`Frames`] at `(q, r0)`.
pub fn frames(m: &RobotModel<7>, q: &[f64; 7], r0: &Mat3) -> Frames {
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

/// The second route's matrices at one state: `A^-1`, `B`, the generalised
/// Jacobian `J`, the drift for [`H`] and `S`.
struct Jacobians {
    a_inv: SMatrix<f64, 3, 3>,
    b: SMatrix<f64, 3, 7>,
    j: SMatrix<f64, 6, 7>,
    drift: SVector<f64, 6>,
    s: f64,
}

fn jacobians(m: &RobotModel<7>, q: &[f64; 7], r0: &Mat3) -> Jacobians {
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
    Jacobians {
        a_inv,
        b,
        j,
        drift,
        s,
    }
}

/// `grad_q S` of this route's `S`, by central differences with
/// [`GRAD_STEP`].
fn route_gradient(m: &RobotModel<7>, q: &[f64; 7], r0: &Mat3) -> SVector<f64, 7> {
    SVector::from_fn(|i, _| {
        let at = |sgn: f64| {
            let mut qq = *q;
            qq[i] += sgn * GRAD_STEP;
            jacobians(m, &qq, r0).s
        };
        (at(1.0) - at(-1.0)) / (2.0 * GRAD_STEP)
    })
}

/// The second route at one state with null-space gain `gain`: joint
/// rates, base rate (inertial) and `S`.
fn rates(
    m: &RobotModel<7>,
    q: &[f64; 7],
    r0: &Mat3,
    v_path: &SVector<f64, 6>,
    gain: f64,
) -> ([f64; 7], Vec3, f64) {
    let jac = jacobians(m, q, r0);
    let pinv = jac.j.pseudo_inverse(1e-12).unwrap();
    let mut qd = pinv * (v_path - jac.drift);
    if gain != 0.0 {
        let grad = route_gradient(m, q, r0);
        let projector = SMatrix::<f64, 7, 7>::identity() - pinv * jac.j;
        qd += projector * grad * gain;
    }
    let qd: [f64; 7] = core::array::from_fn(|i| qd[i]);
    let w0 = jac.a_inv * (Vec3::from(H) - jac.b * SVector::from(qd));
    (qd, w0, jac.s)
}

/// The core's `S` at a state, for comparison.
pub fn core_s(m: &RobotModel<7>, q: &[f64; 7]) -> f64 {
    let mut ev = Evaluation::<7>::new();
    ev.update(m, q).unwrap();
    ev.measures().s
}

/// What the second route found for one initial state.
pub struct Check {
    /// `min (S - S0)` over the nodes reached.
    pub worst_margin: f64,
    /// `(S_route, S_core)` at every node reached.
    pub s_pairs: Vec<(f64, f64)>,
    /// End-effector distance from the path end at the last node (m).
    pub end_position_error: f64,
    /// Largest end-effector distance from the path point over the nodes
    /// (m), and largest angle between the end-effector frame and the
    /// path's (rad).
    pub path_error: (f64, f64),
    /// Final configuration.
    #[allow(dead_code, reason = "read by plan_climb only")]
    pub q_end: [f64; 7],
    /// Whether the run reached the path end.
    pub completed: bool,
}

impl Check {
    /// The worst `|S_route - S_core| / S_core` over the nodes.
    pub fn worst_relative_s(&self) -> f64 {
        self.s_pairs
            .iter()
            .map(|(a, b)| ((a - b) / b).abs())
            .fold(0.0, f64::max)
    }

    /// Asserts what a completed run of the second route must show: it
    /// reached the path end, stayed on the path at every node (1e-6 m and
    /// rad), its worst margin is the planner's `planner_margin` to 1e-4
    /// `S0`, and its `S` is the core's to 1e-5 relative at every node.
    pub fn assert_completed_like(&self, name: &str, planner_margin: f64) {
        assert!(self.completed, "{name}: the run completes");
        assert!(
            (self.worst_margin - planner_margin).abs() < 1e-4 * S0,
            "{name}: worst margin: second route {} vs planner {planner_margin}",
            self.worst_margin
        );
        assert!(
            self.end_position_error < 1e-6,
            "{name}: the run ends on the path end ({} m)",
            self.end_position_error
        );
        assert!(
            self.path_error.0 < 1e-6 && self.path_error.1 < 1e-6,
            "{name}: the end-effector stays on the path at every node ({:?} m, rad)",
            self.path_error
        );
        for (s_route, s_core) in &self.s_pairs {
            assert!(
                (s_route - s_core).abs() <= 1e-5 * s_core.abs(),
                "{name}: S: route {s_route} vs core {s_core}"
            );
        }
    }

    /// `S` (second route) at the last node.
    #[allow(dead_code, reason = "used by plan_climb only")]
    pub fn s_end(&self) -> f64 {
        self.s_pairs.last().map_or(f64::NAN, |p| p.0)
    }
}

/// Fixed-step RK4 over the path from `(q0, att0)` with null-space gain
/// `gain`; stops early when `S` drops below `S0 / 10` (the run is then
/// infeasible: the rates grow without bound towards `S = 0`).
pub fn integrate(
    m: &RobotModel<7>,
    line: &SpatialLine,
    q0: [f64; 7],
    att0: Attitude,
    gain: f64,
) -> Check {
    let dt = T_F / f64::from(RK4_STEPS);
    type State = ([f64; 7], Mat3);
    let deriv =
        |x: &State, t: f64| -> ([f64; 7], Vec3, f64) { rates(m, &x.0, &x.1, &line.twist(t), gain) };
    let advance = |x: &State, d: &([f64; 7], Vec3, f64), h: f64| -> State {
        let q = core::array::from_fn(|i| x.0[i] + h * d.0[i]);
        (q, rot_exp(&(d.1 * h)) * x.1)
    };
    let off_path = |x: &State, t: f64| {
        let f = frames(m, &x.0, &x.1);
        let (p, att) = line.pose(t);
        let r_path = att.rotation();
        let r_err = f.ee_r * r_path.transpose();
        let angle = ((r_err.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
        ((f.ee_p - p).norm(), angle)
    };
    let mut x: State = (q0, att0.rotation());
    let mut worst = f64::INFINITY;
    let mut pairs = Vec::new();
    let mut path_error: (f64, f64) = (0.0, 0.0);
    let mut completed = true;
    for k in 0..RK4_STEPS {
        let t = f64::from(k) * dt;
        let k1 = deriv(&x, t);
        pairs.push((k1.2, core_s(m, &x.0)));
        let e = off_path(&x, t);
        path_error = (path_error.0.max(e.0), path_error.1.max(e.1));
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
        let s_end = jacobians(m, &x.0, &x.1).s;
        worst = worst.min(s_end - S0);
        pairs.push((s_end, core_s(m, &x.0)));
        let e = off_path(&x, T_F);
        path_error = (path_error.0.max(e.0), path_error.1.max(e.1));
    }
    Check {
        worst_margin: worst,
        s_pairs: pairs,
        end_position_error: (end - line.pose(T_F).0).norm(),
        path_error,
        q_end: x.0,
        completed,
    }
}

/// One witness of a plan report.
pub struct Witness {
    /// Initial base attitude.
    pub attitude: Attitude,
    /// Initial configuration (rad).
    pub q0: [f64; 7],
    /// The planner's worst margin of the run.
    pub worst_margin: f64,
    /// The run's outcome kind.
    pub outcome: String,
}

/// The witness of `report` whose label starts with `which`.
pub fn witness(report: &Value, which: &str) -> Witness {
    let w = report["witnesses"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["which"].as_str().unwrap().starts_with(which))
        .unwrap_or_else(|| panic!("no {which} witness in {report}"));
    let quat: Vec<f64> = serde_json::from_value(w["quat_wxyz"].clone()).unwrap();
    let q0: Vec<f64> = serde_json::from_value(w["q0_rad"].clone()).unwrap();
    Witness {
        attitude: Attitude::try_new([quat[0], quat[1], quat[2], quat[3]]).unwrap(),
        q0: q0.try_into().unwrap(),
        worst_margin: w["worst_margin"].as_f64().unwrap(),
        outcome: w["outcome"]["kind"].as_str().unwrap().to_owned(),
    }
}

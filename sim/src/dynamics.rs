//! Floating-base multibody dynamics of the spacecraft-manipulator (6 + N DOF).
//!
//! Written from the robot description only (`RobotModel` accessors), in
//! Featherstone's spatial-vector notation, independently of the core's
//! momentum and Jacobian code, so that each checks the other.
//!
//! Spatial vectors are `[angular; linear]` in body coordinates. Body 0 is the
//! base (a 6-DOF floating joint), body `k` (1..N) is moved by revolute joint
//! `k`. With `Rj_k`, `t_k`, `a_k` as in `dsguard::model`:
//!
//! ```text
//! E_k     = (Rj_k Rot(a_k, q_k))^T                 parent → body-k coordinates
//! Xup_k   = [ E_k  0 ; -E_k [t_k]x  E_k ]          spatial transform parent → k
//! S_k     = [ a_k ; 0 ]                            motion subspace (body-k coordinates)
//! I_k     = [ Ic + m [c]x [c]x^T   m [c]x ; m [c]x^T   m 1 ]   spatial inertia at the frame origin
//! ```
//!
//! Generalized velocity `nu = [w0_B; v0_B; q_dot]`: the base angular velocity
//! and the velocity of the base-frame origin, both in base coordinates, then
//! the joint rates. Equations of motion with no external wrench:
//!
//! ```text
//! H(q) nu_dot + C(q, nu) = [0_6; tau]
//! ```
//!
//! `H` by the composite-rigid-body algorithm, `C` by recursive Newton-Euler
//! with `nu_dot = 0`. The first six rows of `H nu` are the system's spatial
//! momentum at the base origin in base coordinates, `[n_B; p_B]`; the
//! inertial angular momentum about the system centre of mass is
//! `h = R0 (n_B - c_B × p_B)` with `c_B` the system CM in base coordinates,
//! and the inertial linear momentum is `p = R0 p_B`.
//!
//! Base pose kinematics: `r0_dot = R0 v0_B`, `quat_dot = 0.5 quat ⊗ (0, w0_B)`.

use dsguard::frames::{rot_axis_angle, skew, Attitude, Mat3, Vec3};
use dsguard::RobotModel;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};

/// Spatial vector `[angular; linear]`.
pub type SpatialVec = SVector<f64, 6>;
/// Spatial 6 x 6 matrix.
pub type SpatialMat = SMatrix<f64, 6, 6>;

/// Errors of the dynamics.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum DynError {
    /// A vector has the wrong length (what, expected, got).
    Dimension {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// The mass matrix (or a block of it) is not positive definite.
    SingularMassMatrix,
    /// An input or the result is NaN or infinite.
    NonFinite(&'static str),
}

impl core::fmt::Display for DynError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DynError::Dimension {
                what,
                expected,
                got,
            } => write!(f, "{what}: expected {expected} values, got {got}"),
            DynError::SingularMassMatrix => write!(f, "mass matrix is not positive definite"),
            DynError::NonFinite(w) => write!(f, "non-finite value in {w}"),
        }
    }
}

impl std::error::Error for DynError {}

/// `crm(v)`: spatial cross product for motion vectors, `v ×`.
pub fn crm(v: &SpatialVec) -> SpatialMat {
    let w = skew(&Vec3::new(v[0], v[1], v[2]));
    let l = skew(&Vec3::new(v[3], v[4], v[5]));
    let mut m = SpatialMat::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&l);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    m
}

/// `crf(v) = -crm(v)^T`: spatial cross product for force vectors, `v ×*`.
pub fn crf(v: &SpatialVec) -> SpatialMat {
    -crm(v).transpose()
}

/// Spatial transform for a frame rotated by `e` (old → new coordinates) with
/// its origin at `r` (old coordinates).
pub fn xform(e: &Mat3, r: &Vec3) -> SpatialMat {
    let mut m = SpatialMat::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(e);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-e * skew(r)));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(e);
    m
}

/// Spatial inertia at the frame origin of a body of mass `m` (kg) with
/// centre of mass `c` (m) and inertia `ic` about it (kg m²), all in the frame.
pub fn spatial_inertia(m: f64, c: &Vec3, ic: &Mat3) -> SpatialMat {
    let cx = skew(c);
    let mut s = SpatialMat::zeros();
    s.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(ic + cx * cx.transpose() * m));
    s.fixed_view_mut::<3, 3>(0, 3).copy_from(&(cx * m));
    s.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(cx.transpose() * m));
    s.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(Mat3::identity() * m));
    s
}

#[derive(Clone, Debug)]
struct LinkDyn {
    origin: Vec3,
    rot: Mat3,
    axis: Vec3,
    mass: f64,
    com: Vec3,
    inertia: SpatialMat,
}

/// The floating-base multibody system, any number of joints.
#[derive(Clone, Debug)]
pub struct Multibody {
    base_mass: f64,
    base_com: Vec3,
    base_inertia: SpatialMat,
    links: Vec<LinkDyn>,
    total_mass: f64,
    ee_link_point: Vec3,
}

/// The complete mechanical state.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Position of the base-frame origin, inertial (m).
    pub r0_inertial: Vec3,
    /// Base attitude `[w, x, y, z]` (Hamilton, base → inertial).
    pub quat_wxyz: [f64; 4],
    /// Base angular velocity, base frame (rad/s).
    pub omega0_body: Vec3,
    /// Velocity of the base-frame origin, base frame (m/s).
    pub v0_body: Vec3,
    /// Joint angles (rad).
    pub q: Vec<f64>,
    /// Joint rates (rad/s).
    pub qdot: Vec<f64>,
    /// Work done by the joint torques since the start, `∫ tau·q_dot dt` (J).
    pub joint_work: f64,
}

impl State {
    /// The base rotation `R0` (base → inertial) of the normalised quaternion.
    pub fn r0(&self) -> Mat3 {
        rotation(&self.quat_wxyz)
    }

    /// Generalized velocity `[w0_B; v0_B; q_dot]`.
    pub fn nu(&self) -> DVector<f64> {
        let n = self.q.len();
        let mut v = DVector::zeros(6 + n);
        v.fixed_rows_mut::<3>(0).copy_from(&self.omega0_body);
        v.fixed_rows_mut::<3>(3).copy_from(&self.v0_body);
        for (k, qd) in self.qdot.iter().enumerate() {
            v[6 + k] = *qd;
        }
        v
    }
}

/// `R(quat)` of the normalised quaternion (RK4 stages are slightly off unit
/// norm); identity for a degenerate one, which `check_state` never lets through.
fn rotation(q: &[f64; 4]) -> Mat3 {
    Attitude::normalize(*q, 1e-6)
        .map(|a| a.rotation())
        .unwrap_or_else(|_| Mat3::identity())
}

/// Momentum and energy of a state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Momentum {
    /// Linear momentum, inertial (N s).
    pub p_inertial: Vec3,
    /// Angular momentum about the system centre of mass, inertial (N m s).
    pub h_inertial: Vec3,
    /// Kinetic energy (J).
    pub kinetic_energy: f64,
    /// System centre of mass, inertial (m).
    pub cm_inertial: Vec3,
}

/// How the base moves.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BaseMode {
    /// Free-floating: no external wrench (thrusters and attitude control off).
    Free,
    /// Attitude control on, thrusters off for translation: an ideal
    /// controller applies whatever torque holds the base angular velocity
    /// (base frame) constant; no external force.
    RateHeld,
}

/// What drives the joints during a step.
pub enum JointInput<'a> {
    /// Joint torques (N m), held over the step.
    Torque(&'a [f64]),
    /// Prescribed joint accelerations (rad/s²) as a function of the time
    /// from the start of the step (s): the joints follow them exactly.
    Accel(&'a dyn Fn(f64) -> Vec<f64>),
}

/// Kinematic tree at one configuration.
struct Tree {
    xup: Vec<SpatialMat>,
    /// Orientation of body k in base coordinates (k = 0 is the base).
    r_base: Vec<Mat3>,
    /// Origin of body k in base coordinates.
    o_base: Vec<Vec3>,
}

/// Accelerations and the generalized forces behind them.
#[derive(Clone, Debug, PartialEq)]
pub struct Accelerations {
    /// `nu_dot = [w0_B_dot; v0_B_dot; q_ddot]`.
    pub nu_dot: DVector<f64>,
    /// Joint torques (N m) that act (given or implied by prescribed motion).
    pub tau: DVector<f64>,
    /// External wrench on the base at its origin, base frame `[torque; force]`
    /// (zero when free-floating).
    pub base_wrench: SpatialVec,
}

impl Multibody {
    /// Builds the dynamics of `model`.
    pub fn from_model<const N: usize>(model: &RobotModel<N>) -> Self {
        let b = model.base();
        let links = model
            .joints()
            .iter()
            .zip(model.links().iter())
            .map(|(j, l)| LinkDyn {
                origin: *j.origin(),
                rot: *j.rot(),
                axis: *j.axis(),
                mass: l.mass(),
                com: *l.com(),
                inertia: spatial_inertia(l.mass(), l.com(), l.inertia()),
            })
            .collect::<Vec<_>>();
        let total_mass = b.mass() + links.iter().map(|l| l.mass).sum::<f64>();
        Multibody {
            base_mass: b.mass(),
            base_com: *b.com(),
            base_inertia: spatial_inertia(b.mass(), b.com(), b.inertia()),
            links,
            total_mass,
            ee_link_point: *model.ee().point(),
        }
    }

    /// Number of joints N.
    pub fn n_joints(&self) -> usize {
        self.links.len()
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }

    fn check_q(&self, q: &[f64]) -> Result<(), DynError> {
        if q.len() != self.links.len() {
            return Err(DynError::Dimension {
                what: "joint angles",
                expected: self.links.len(),
                got: q.len(),
            });
        }
        if q.iter().any(|v| !v.is_finite()) {
            return Err(DynError::NonFinite("joint angles"));
        }
        Ok(())
    }

    fn tree(&self, q: &[f64]) -> Tree {
        let n = self.links.len();
        let mut xup = Vec::with_capacity(n);
        let mut r_base = Vec::with_capacity(n + 1);
        let mut o_base = Vec::with_capacity(n + 1);
        let (mut r, mut o) = (Mat3::identity(), Vec3::zeros());
        r_base.push(r);
        o_base.push(o);
        for (l, qk) in self.links.iter().zip(q.iter()) {
            let rel = l.rot * rot_axis_angle(&l.axis, *qk); // k → parent
            xup.push(xform(&rel.transpose(), &l.origin));
            o += r * l.origin;
            r *= rel;
            r_base.push(r);
            o_base.push(o);
        }
        Tree {
            xup,
            r_base,
            o_base,
        }
    }

    fn subspace(&self, k: usize) -> SpatialVec {
        let a = self
            .links
            .get(k)
            .map(|l| l.axis)
            .unwrap_or_else(Vec3::zeros);
        SpatialVec::new(a.x, a.y, a.z, 0.0, 0.0, 0.0)
    }

    /// Mass matrix `H(q)` ((6 + N) x (6 + N)) by the composite-rigid-body algorithm.
    ///
    /// # Errors
    /// [`DynError::Dimension`], [`DynError::NonFinite`].
    pub fn mass_matrix(&self, q: &[f64]) -> Result<DMatrix<f64>, DynError> {
        self.check_q(q)?;
        Ok(self.crba(&self.tree(q)))
    }

    fn crba(&self, tree: &Tree) -> DMatrix<f64> {
        let n = self.links.len();
        let mut ic: Vec<SpatialMat> = std::iter::once(self.base_inertia)
            .chain(self.links.iter().map(|l| l.inertia))
            .collect();
        for k in (1..=n).rev() {
            let x = tree.xup[k - 1];
            let add = x.transpose() * ic[k] * x;
            ic[k - 1] += add;
        }
        let mut h = DMatrix::zeros(6 + n, 6 + n);
        h.view_mut((0, 0), (6, 6)).copy_from(&ic[0]);
        for i in 1..=n {
            let si = self.subspace(i - 1);
            let mut f = ic[i] * si;
            h[(5 + i, 5 + i)] = si.dot(&f);
            let mut j = i;
            while j > 1 {
                f = tree.xup[j - 1].transpose() * f;
                j -= 1;
                let v = f.dot(&self.subspace(j - 1));
                h[(5 + i, 5 + j)] = v;
                h[(5 + j, 5 + i)] = v;
            }
            f = tree.xup[0].transpose() * f;
            for r in 0..6 {
                h[(r, 5 + i)] = f[r];
                h[(5 + i, r)] = f[r];
            }
        }
        h
    }

    /// Inverse dynamics by recursive Newton-Euler: the generalized forces
    /// `[base wrench (6); joint torques (N)]` that give `nu_dot` at `nu`.
    fn rnea(&self, tree: &Tree, nu: &DVector<f64>, nu_dot: &DVector<f64>) -> DVector<f64> {
        let n = self.links.len();
        let v0 = SpatialVec::from_iterator(nu.rows(0, 6).iter().copied());
        let a0 = SpatialVec::from_iterator(nu_dot.rows(0, 6).iter().copied());
        let mut v = Vec::with_capacity(n + 1);
        let mut f = Vec::with_capacity(n + 1);
        v.push(v0);
        f.push(self.base_inertia * a0 + crf(&v0) * (self.base_inertia * v0));
        let mut a_prev = a0;
        for k in 1..=n {
            let s = self.subspace(k - 1);
            let vj = s * nu[5 + k];
            let vk = tree.xup[k - 1] * v[k - 1] + vj;
            let ak = tree.xup[k - 1] * a_prev + s * nu_dot[5 + k] + crm(&vk) * vj;
            let i = self.links[k - 1].inertia;
            f.push(i * ak + crf(&vk) * (i * vk));
            v.push(vk);
            a_prev = ak;
        }
        let mut out = DVector::zeros(6 + n);
        for k in (1..=n).rev() {
            out[5 + k] = self.subspace(k - 1).dot(&f[k]);
            let back = tree.xup[k - 1].transpose() * f[k];
            f[k - 1] += back;
        }
        out.rows_mut(0, 6).copy_from(&f[0]);
        out
    }

    /// Bias forces `C(q, nu)` (Coriolis and centrifugal; no gravity).
    ///
    /// # Errors
    /// [`DynError::Dimension`], [`DynError::NonFinite`].
    pub fn bias(&self, q: &[f64], nu: &DVector<f64>) -> Result<DVector<f64>, DynError> {
        self.check_q(q)?;
        let n = self.links.len();
        if nu.len() != 6 + n {
            return Err(DynError::Dimension {
                what: "generalized velocity",
                expected: 6 + n,
                got: nu.len(),
            });
        }
        Ok(self.rnea(&self.tree(q), nu, &DVector::zeros(6 + n)))
    }

    /// Inverse dynamics `[base wrench; tau] = H nu_dot + C`.
    ///
    /// # Errors
    /// [`DynError::Dimension`], [`DynError::NonFinite`].
    pub fn inverse_dynamics(
        &self,
        q: &[f64],
        nu: &DVector<f64>,
        nu_dot: &DVector<f64>,
    ) -> Result<DVector<f64>, DynError> {
        self.check_q(q)?;
        let n = self.links.len();
        if nu.len() != 6 + n || nu_dot.len() != 6 + n {
            return Err(DynError::Dimension {
                what: "generalized velocity/acceleration",
                expected: 6 + n,
                got: nu.len().min(nu_dot.len()),
            });
        }
        Ok(self.rnea(&self.tree(q), nu, nu_dot))
    }

    /// System centre of mass relative to the base-frame origin, base frame (m).
    ///
    /// # Errors
    /// [`DynError::Dimension`], [`DynError::NonFinite`].
    pub fn cm_base(&self, q: &[f64]) -> Result<Vec3, DynError> {
        self.check_q(q)?;
        Ok(self.cm_of_tree(&self.tree(q)))
    }

    fn cm_of_tree(&self, tree: &Tree) -> Vec3 {
        let mut s = self.base_com * self.base_mass;
        for (k, l) in self.links.iter().enumerate() {
            s += (tree.o_base[k + 1] + tree.r_base[k + 1] * l.com) * l.mass;
        }
        s / self.total_mass
    }

    /// End-effector point relative to the base-frame origin, base frame (m).
    ///
    /// # Errors
    /// [`DynError::Dimension`], [`DynError::NonFinite`].
    pub fn ee_base(&self, q: &[f64]) -> Result<Vec3, DynError> {
        self.check_q(q)?;
        let t = self.tree(q);
        let n = self.links.len();
        Ok(t.o_base[n] + t.r_base[n] * self.ee_link_point)
    }

    /// Momentum, kinetic energy and centre of mass of a state.
    ///
    /// # Errors
    /// As [`Multibody::check_state`].
    pub fn momentum(&self, s: &State) -> Result<Momentum, DynError> {
        self.check_state(s)?;
        let tree = self.tree(&s.q);
        let h = self.crba(&tree);
        let nu = s.nu();
        let hn = &h * &nu;
        let n_b = Vec3::new(hn[0], hn[1], hn[2]);
        let p_b = Vec3::new(hn[3], hn[4], hn[5]);
        let c_b = self.cm_of_tree(&tree);
        let r0 = s.r0();
        Ok(Momentum {
            p_inertial: r0 * p_b,
            h_inertial: r0 * (n_b - c_b.cross(&p_b)),
            kinetic_energy: 0.5 * nu.dot(&hn),
            cm_inertial: s.r0_inertial + r0 * c_b,
        })
    }

    /// Checks the lengths and finiteness of a state.
    ///
    /// # Errors
    /// [`DynError::Dimension`], [`DynError::NonFinite`].
    pub fn check_state(&self, s: &State) -> Result<(), DynError> {
        self.check_q(&s.q)?;
        if s.qdot.len() != self.links.len() {
            return Err(DynError::Dimension {
                what: "joint rates",
                expected: self.links.len(),
                got: s.qdot.len(),
            });
        }
        let fin = s.qdot.iter().all(|v| v.is_finite())
            && s.quat_wxyz.iter().all(|v| v.is_finite())
            && s.omega0_body.iter().all(|v| v.is_finite())
            && s.v0_body.iter().all(|v| v.is_finite())
            && s.r0_inertial.iter().all(|v| v.is_finite())
            && s.joint_work.is_finite();
        if !fin {
            return Err(DynError::NonFinite("state"));
        }
        Ok(())
    }

    /// A free-floating state at rest in the CM frame: joint angles `q`, joint
    /// rates `qdot`, attitude `quat`; the base velocity is solved so that the
    /// linear momentum is zero and the angular momentum about the system CM
    /// is `h_inertial`; the base is placed so that the system CM is at the
    /// inertial origin.
    ///
    /// # Errors
    /// [`DynError::Dimension`], [`DynError::NonFinite`],
    /// [`DynError::SingularMassMatrix`].
    pub fn state_with_momentum(
        &self,
        q: &[f64],
        qdot: &[f64],
        quat_wxyz: [f64; 4],
        h_inertial: &Vec3,
    ) -> Result<State, DynError> {
        let mut s = self.blank_state(q, qdot, quat_wxyz)?;
        if h_inertial.iter().any(|v| !v.is_finite()) {
            return Err(DynError::NonFinite("angular momentum"));
        }
        let tree = self.tree(q);
        let h = self.crba(&tree);
        let n = self.links.len();
        // [n_B; p_B] = H_bb nu_b + H_bq qdot, target p_B = 0, n_B = R0^T h.
        let hb = s.r0().transpose() * h_inertial;
        let qd = DVector::from_column_slice(qdot);
        let target = SpatialVec::new(hb.x, hb.y, hb.z, 0.0, 0.0, 0.0);
        let rhs = DVector::from_column_slice(target.as_slice()) - h.view((0, 6), (6, n)) * qd;
        let hbb = h.view((0, 0), (6, 6)).clone_owned();
        let chol = hbb.cholesky().ok_or(DynError::SingularMassMatrix)?;
        let nub = chol.solve(&rhs);
        s.omega0_body = Vec3::new(nub[0], nub[1], nub[2]);
        s.v0_body = Vec3::new(nub[3], nub[4], nub[5]);
        s.r0_inertial = -(s.r0() * self.cm_of_tree(&tree));
        self.check_state(&s)?;
        Ok(s)
    }

    /// A state with a prescribed base angular velocity (base frame) and zero
    /// linear momentum, CM at the inertial origin (the attitude-held start).
    ///
    /// # Errors
    /// As [`Multibody::state_with_momentum`].
    pub fn state_with_base_rate(
        &self,
        q: &[f64],
        qdot: &[f64],
        quat_wxyz: [f64; 4],
        omega0_body: &Vec3,
    ) -> Result<State, DynError> {
        let mut s = self.blank_state(q, qdot, quat_wxyz)?;
        if omega0_body.iter().any(|v| !v.is_finite()) {
            return Err(DynError::NonFinite("base rate"));
        }
        let tree = self.tree(q);
        let h = self.crba(&tree);
        let n = self.links.len();
        // p_B = H_vw w + H_vv v + H_vq qdot = 0.
        let qd = DVector::from_column_slice(qdot);
        let w = DVector::from_column_slice(omega0_body.as_slice());
        let rhs = -(h.view((3, 0), (3, 3)) * w + h.view((3, 6), (3, n)) * qd);
        let hvv = h.view((3, 3), (3, 3)).clone_owned();
        let chol = hvv.cholesky().ok_or(DynError::SingularMassMatrix)?;
        let v = chol.solve(&rhs);
        s.omega0_body = *omega0_body;
        s.v0_body = Vec3::new(v[0], v[1], v[2]);
        s.r0_inertial = -(s.r0() * self.cm_of_tree(&tree));
        self.check_state(&s)?;
        Ok(s)
    }

    fn blank_state(&self, q: &[f64], qdot: &[f64], quat: [f64; 4]) -> Result<State, DynError> {
        let att = Attitude::normalize(quat, 1e-6).map_err(|_| DynError::NonFinite("quaternion"))?;
        let s = State {
            r0_inertial: Vec3::zeros(),
            quat_wxyz: att.wxyz(),
            omega0_body: Vec3::zeros(),
            v0_body: Vec3::zeros(),
            q: q.to_vec(),
            qdot: qdot.to_vec(),
            joint_work: 0.0,
        };
        self.check_state(&s)?;
        Ok(s)
    }

    /// Forward dynamics: accelerations for a base mode and joint torques or
    /// prescribed joint accelerations.
    ///
    /// # Errors
    /// [`DynError::Dimension`], [`DynError::NonFinite`],
    /// [`DynError::SingularMassMatrix`].
    pub fn accelerations(
        &self,
        s: &State,
        base: BaseMode,
        joints: JointsNow<'_>,
    ) -> Result<Accelerations, DynError> {
        self.check_state(s)?;
        let n = self.links.len();
        let given = match joints {
            JointsNow::Torque(t) | JointsNow::Accel(t) => t,
        };
        if given.len() != n {
            return Err(DynError::Dimension {
                what: "joint input",
                expected: n,
                got: given.len(),
            });
        }
        if given.iter().any(|v| !v.is_finite()) {
            return Err(DynError::NonFinite("joint input"));
        }
        let tree = self.tree(&s.q);
        let h = self.crba(&tree);
        let nu = s.nu();
        let c = self.rnea(&tree, &nu, &DVector::zeros(6 + n));
        // Unknown accelerations: indices `free`; known ones: `known` with values.
        let mut known = vec![None; 6 + n];
        if base == BaseMode::RateHeld {
            for k in known.iter_mut().take(3) {
                *k = Some(0.0);
            }
        }
        if let JointsNow::Accel(qdd) = joints {
            for (k, a) in qdd.iter().enumerate() {
                known[6 + k] = Some(*a);
            }
        }
        // Generalized force on the unknown rows: zero on base rows (no
        // external wrench there), tau on joint rows.
        let free: Vec<usize> = (0..6 + n).filter(|i| known[*i].is_none()).collect();
        let mut nu_dot = DVector::zeros(6 + n);
        for (i, k) in known.iter().enumerate() {
            if let Some(v) = k {
                nu_dot[i] = *v;
            }
        }
        if !free.is_empty() {
            let m = free.len();
            let mut a = DMatrix::zeros(m, m);
            let mut b = DVector::zeros(m);
            for (r, &i) in free.iter().enumerate() {
                let force = if i >= 6 {
                    if let JointsNow::Torque(t) = joints {
                        t[i - 6]
                    } else {
                        0.0
                    }
                } else {
                    0.0
                };
                let mut rhs = force - c[i];
                for (j, kj) in known.iter().enumerate() {
                    if let Some(v) = kj {
                        rhs -= h[(i, j)] * v;
                    }
                }
                b[r] = rhs;
                for (col, &j) in free.iter().enumerate() {
                    a[(r, col)] = h[(i, j)];
                }
            }
            let chol = a.cholesky().ok_or(DynError::SingularMassMatrix)?;
            let x = chol.solve(&b);
            for (r, &i) in free.iter().enumerate() {
                nu_dot[i] = x[r];
            }
        }
        let gen = &h * &nu_dot + &c;
        let tau = gen.rows(6, n).clone_owned();
        let base_wrench = SpatialVec::from_iterator(gen.rows(0, 6).iter().copied());
        if nu_dot.iter().any(|v| !v.is_finite()) {
            return Err(DynError::NonFinite("accelerations"));
        }
        Ok(Accelerations {
            nu_dot,
            tau,
            base_wrench,
        })
    }

    /// Time derivative of the state (and the joint power `tau·q_dot`).
    fn derivative(
        &self,
        s: &State,
        base: BaseMode,
        joints: JointsNow<'_>,
    ) -> Result<Deriv, DynError> {
        let acc = self.accelerations(s, base, joints)?;
        let n = self.links.len();
        let r0 = s.r0();
        let dq = hamilton(
            s.quat_wxyz,
            [0.0, s.omega0_body.x, s.omega0_body.y, s.omega0_body.z],
        );
        let power: f64 = acc
            .tau
            .iter()
            .zip(s.qdot.iter())
            .map(|(t, qd)| t * qd)
            .sum();
        Ok(Deriv {
            r0: r0 * s.v0_body,
            quat: [0.5 * dq[0], 0.5 * dq[1], 0.5 * dq[2], 0.5 * dq[3]],
            w: Vec3::new(acc.nu_dot[0], acc.nu_dot[1], acc.nu_dot[2]),
            v: Vec3::new(acc.nu_dot[3], acc.nu_dot[4], acc.nu_dot[5]),
            q: s.qdot.clone(),
            qd: acc.nu_dot.rows(6, n).iter().copied().collect(),
            work: power,
        })
    }

    /// Advances `s` by one RK4 step of `dt` (s). Torques are held over the
    /// step; prescribed accelerations are sampled at the RK4 stage times. The
    /// quaternion is renormalised after the step.
    ///
    /// # Errors
    /// As [`Multibody::accelerations`]; `dt` must be finite and > 0.
    pub fn step_rk4(
        &self,
        s: &mut State,
        dt: f64,
        base: BaseMode,
        joints: &JointInput<'_>,
    ) -> Result<(), DynError> {
        if !dt.is_finite() || dt <= 0.0 {
            return Err(DynError::NonFinite("time step"));
        }
        let eval = |st: &State, tau_off: f64| -> Result<Deriv, DynError> {
            match joints {
                JointInput::Torque(t) => self.derivative(st, base, JointsNow::Torque(t)),
                JointInput::Accel(f) => {
                    let a = f(tau_off);
                    self.derivative(st, base, JointsNow::Accel(&a))
                }
            }
        };
        let k1 = eval(s, 0.0)?;
        let s2 = add(s, &k1, 0.5 * dt);
        let k2 = eval(&s2, 0.5 * dt)?;
        let s3 = add(s, &k2, 0.5 * dt);
        let k3 = eval(&s3, 0.5 * dt)?;
        let s4 = add(s, &k3, dt);
        let k4 = eval(&s4, dt)?;
        let mut out = s.clone();
        let w = [dt / 6.0, dt / 3.0, dt / 3.0, dt / 6.0];
        for (k, wk) in [&k1, &k2, &k3, &k4].iter().zip(w.iter()) {
            out = add(&out, k, *wk);
        }
        let att = Attitude::normalize(out.quat_wxyz, 0.5)
            .map_err(|_| DynError::NonFinite("quaternion"))?;
        out.quat_wxyz = att.wxyz();
        self.check_state(&out)?;
        *s = out;
        Ok(())
    }
}

/// Joint input at one instant (see [`JointInput`]).
#[derive(Clone, Copy, Debug)]
pub enum JointsNow<'a> {
    /// Joint torques (N m).
    Torque(&'a [f64]),
    /// Prescribed joint accelerations (rad/s²).
    Accel(&'a [f64]),
}

struct Deriv {
    r0: Vec3,
    quat: [f64; 4],
    w: Vec3,
    v: Vec3,
    q: Vec<f64>,
    qd: Vec<f64>,
    work: f64,
}

fn add(s: &State, d: &Deriv, h: f64) -> State {
    let mut quat = s.quat_wxyz;
    for (q, dq) in quat.iter_mut().zip(d.quat.iter()) {
        *q += h * dq;
    }
    State {
        r0_inertial: s.r0_inertial + d.r0 * h,
        quat_wxyz: quat,
        omega0_body: s.omega0_body + d.w * h,
        v0_body: s.v0_body + d.v * h,
        q: s.q.iter().zip(d.q.iter()).map(|(a, b)| a + h * b).collect(),
        qdot: s
            .qdot
            .iter()
            .zip(d.qd.iter())
            .map(|(a, b)| a + h * b)
            .collect(),
        joint_work: s.joint_work + h * d.work,
    }
}

fn hamilton(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    dsguard::frames::hamilton(a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn spatial() -> Multibody {
        Multibody::from_model(&dsguard::robots::spatial6().unwrap())
    }

    fn sample_state(mb: &Multibody) -> State {
        let q = [0.3, -0.7, 1.1, 0.4, -0.9, 0.2];
        let qd = [0.05, -0.1, 0.08, 0.2, -0.15, 0.1];
        mb.state_with_momentum(&q, &qd, [0.9, 0.1, -0.3, 0.2], &Vec3::new(1.0, -2.0, 0.5))
            .unwrap()
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite_and_gives_kinetic_energy() {
        let mb = spatial();
        let s = sample_state(&mb);
        let h = mb.mass_matrix(&s.q).unwrap();
        assert_relative_eq!(h.clone(), h.transpose(), epsilon = 1e-12);
        assert!(h.clone().cholesky().is_some());
        // Kinetic energy summed body by body from the tree velocities.
        let tree = mb.tree(&s.q);
        let nu = s.nu();
        let mut v = SpatialVec::from_iterator(nu.rows(0, 6).iter().copied());
        let mut ke = 0.5 * v.dot(&(mb.base_inertia * v));
        for k in 0..6 {
            v = tree.xup[k] * v + mb.subspace(k) * s.qdot[k];
            ke += 0.5 * v.dot(&(mb.links[k].inertia * v));
        }
        assert_relative_eq!(
            mb.momentum(&s).unwrap().kinetic_energy,
            ke,
            max_relative = 1e-12
        );
    }

    #[test]
    fn initial_state_has_requested_momentum() {
        let mb = spatial();
        let s = sample_state(&mb);
        let m = mb.momentum(&s).unwrap();
        assert!(m.p_inertial.norm() < 1e-12);
        assert_relative_eq!(m.h_inertial, Vec3::new(1.0, -2.0, 0.5), epsilon = 1e-12);
        assert!(m.cm_inertial.norm() < 1e-12);
    }

    #[test]
    fn inverse_and_forward_dynamics_agree() {
        let mb = spatial();
        let s = sample_state(&mb);
        let tau = [3.0, -2.0, 1.0, 0.2, -0.1, 0.05];
        let acc = mb
            .accelerations(&s, BaseMode::Free, JointsNow::Torque(&tau))
            .unwrap();
        let gen = mb.inverse_dynamics(&s.q, &s.nu(), &acc.nu_dot).unwrap();
        for i in 0..6 {
            assert!(gen[i].abs() < 1e-10, "base row {i}: {}", gen[i]);
            assert_relative_eq!(gen[6 + i], tau[i], epsilon = 1e-10);
        }
    }

    #[test]
    fn rejects_bad_input() {
        let mb = spatial();
        assert!(matches!(
            mb.mass_matrix(&[0.0; 3]),
            Err(DynError::Dimension {
                expected: 6,
                got: 3,
                ..
            })
        ));
        assert_eq!(
            mb.mass_matrix(&[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]),
            Err(DynError::NonFinite("joint angles"))
        );
        let mut s = sample_state(&mb);
        assert!(mb
            .step_rk4(&mut s, 0.0, BaseMode::Free, &JointInput::Torque(&[0.0; 6]))
            .is_err());
        assert!(mb
            .step_rk4(&mut s, 1e-3, BaseMode::Free, &JointInput::Torque(&[0.0; 5]))
            .is_err());
    }
}

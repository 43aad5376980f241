//! Shared helpers of the `core_*` tests: random valid robots, and the
//! independent routes (momentum summed body by body from finite-difference
//! velocities, end-effector twist from finite differences of the pose, the
//! stacked matrix `A` built from those, a direct determinant).
#![allow(dead_code)]

use dsguard::frames::{rot_rpy, Attitude, Mat3, Vec3, Vec6};
use dsguard::linalg::solve_det;
use dsguard::model::{Body, ModelError, PlanarModel};
use dsguard::{Evaluation, RobotModel};
use nalgebra::SMatrix;

/// Reads numbers in `[-1, 1]` from a proptest-generated vector, in order
/// (wrapping around if it runs out).
pub struct Draw<'a> {
    v: &'a [f64],
    i: usize,
}

impl<'a> Draw<'a> {
    pub fn new(v: &'a [f64]) -> Self {
        assert!(!v.is_empty());
        Draw { v, i: 0 }
    }
    /// Next raw number in `[-1, 1]`.
    pub fn u(&mut self) -> f64 {
        let x = self.v[self.i % self.v.len()];
        self.i += 1;
        x
    }
    /// Next number mapped to `[lo, hi]`.
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (self.u() + 1.0) * 0.5 * (hi - lo)
    }
    pub fn vec3(&mut self, half: f64) -> Vec3 {
        Vec3::new(self.u() * half, self.u() * half, self.u() * half)
    }
    /// A rotation from three angles spanning the whole group.
    pub fn rotation(&mut self) -> Mat3 {
        let pi = core::f64::consts::PI;
        rot_rpy(self.u() * pi, self.u() * pi * 0.5, self.u() * pi)
    }
    pub fn unit(&mut self) -> Vec3 {
        let pi = core::f64::consts::PI;
        let (th, ph) = (self.range(0.0, pi), self.u() * pi);
        Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos())
    }
    /// A non-axisymmetric inertia (kg m²) satisfying the triangle
    /// inequality: principal moments `(y+z, x+z, x+y)` from second moments
    /// `x, y, z > 0` of a mass distribution, in a random principal frame.
    pub fn inertia(&mut self, lo: f64, hi: f64) -> Mat3 {
        let (x, y, z) = (self.range(lo, hi), self.range(lo, hi), self.range(lo, hi));
        let r = self.rotation();
        r * Mat3::from_diagonal(&Vec3::new(y + z, x + z, x + y)) * r.transpose()
    }
    pub fn attitude(&mut self) -> Attitude {
        Attitude::normalize([self.u(), self.u(), self.u(), self.u() + 1.5], 1e-3).unwrap()
    }
    pub fn angles<const N: usize>(&mut self) -> [f64; N] {
        core::array::from_fn(|_| self.u() * core::f64::consts::PI)
    }
}

/// A random valid spatial robot: skew joint frames, random unit axes, centres
/// of mass off the joint axes, full (non-diagonal, non-axisymmetric) inertias.
pub fn random_robot<const N: usize>(d: &mut Draw) -> RobotModel<N> {
    let base_mass = d.range(80.0, 800.0);
    let base = (
        base_mass,
        d.vec3(0.2),
        d.inertia(0.02 * base_mass, 0.2 * base_mass),
    );
    // Random perturbations of a non-degenerate nominal arm (distinct joint
    // origins, alternating axes, CMs off the axes), so that shrinking the
    // random numbers towards zero keeps a valid, non-degenerate robot.
    let nominal_axes = [
        Vec3::z(),
        Vec3::y(),
        Vec3::y(),
        Vec3::x(),
        Vec3::y(),
        Vec3::x(),
    ];
    let joints: [(Vec3, Mat3, Vec3); N] = core::array::from_fn(|k| {
        let origin = Vec3::new(0.6, 0.1, 0.2) + d.vec3(0.5);
        let rot = d.rotation();
        let axis = (nominal_axes[k % 6] + d.vec3(0.8)).normalize();
        (origin, rot, axis)
    });
    let links: [(f64, Vec3, Mat3); N] = core::array::from_fn(|_| {
        let m = d.range(1.0, 40.0);
        let com = Vec3::new(0.3, 0.1, -0.05) + d.vec3(0.3);
        (m, com, d.inertia(0.002 * m, 0.08 * m))
    });
    let ee = (d.vec3(0.5), d.rotation());
    RobotModel::try_from_parts(base, joints, links, ee).unwrap()
}

/// A random valid planar robot (axes along base z, everything in the plane
/// z = z0, inertias with no xz/yz products, CMs off the link lines).
pub fn random_planar(d: &mut Draw) -> PlanarModel {
    random_planar_n::<3>(d)
}

/// [`random_planar`] with `N` joints.
pub fn random_planar_n<const N: usize>(d: &mut Draw) -> PlanarModel<N> {
    let z = Vec3::z();
    let z0 = d.u() * 0.3;
    let planar_inertia = |d: &mut Draw, lo: f64, hi: f64| {
        let (x, y, zz) = (d.range(lo, hi), d.range(lo, hi), d.range(lo, hi));
        let r = dsguard::frames::rot_z(d.u() * 3.0);
        r * Mat3::from_diagonal(&Vec3::new(y + zz, x + zz, x + y)) * r.transpose()
    };
    let base_mass = d.range(80.0, 800.0);
    let base = (
        base_mass,
        Vec3::new(d.u() * 0.2, d.u() * 0.2, z0),
        planar_inertia(d, 0.02 * base_mass, 0.2 * base_mass),
    );
    let mut joints = [(Vec3::zeros(), Mat3::identity(), z); N];
    let mut links = [(1.0, Vec3::zeros(), Mat3::identity()); N];
    for k in 0..N {
        // The first joint origin sits in the base frame, whose origin is at
        // z = 0: put it in the plane; the others are in link frames already
        // in the plane.
        let oz = if k == 0 { z0 } else { 0.0 };
        joints[k] = (
            Vec3::new(d.range(0.3, 1.3), d.u() * 0.4, oz),
            dsguard::frames::rot_z(d.u() * 3.0),
            z,
        );
        let m = d.range(1.0, 40.0);
        links[k] = (
            m,
            Vec3::new(d.range(0.1, 0.6), d.u() * 0.2, 0.0),
            planar_inertia(d, 0.002 * m, 0.08 * m),
        );
    }
    let ee = (
        Vec3::new(d.range(0.1, 0.6), d.u() * 0.2, 0.0),
        Mat3::identity(),
    );
    PlanarModel::try_new(RobotModel::try_from_parts(base, joints, links, ee).unwrap()).unwrap()
}

/// One body in the inertial frame: mass, CM position, orientation, inertia
/// about the CM in its own frame.
pub type InertialBody = (f64, Vec3, Mat3, Mat3);

/// Inertial pose of every body and of the end-effector (point, frame), using
/// only the kinematics' positions and orientations (no Jacobian, no D).
pub fn inertial_bodies<const N: usize>(
    m: &RobotModel<N>,
    att: &Attitude,
    q: &[f64; N],
) -> (Vec<InertialBody>, Vec3, Mat3) {
    let mut e = Evaluation::<N>::new();
    e.update(m, q).unwrap();
    let k = e.kinematics();
    let r0 = att.rotation();
    let mut out = vec![(m.base().mass(), r0 * k.p_base_cm, r0, *m.base().inertia())];
    for i in 0..N {
        let l = &m.links()[i];
        out.push((
            l.mass(),
            r0 * k.p_link[i],
            r0 * k.rot_link_base[i],
            *l.inertia(),
        ));
    }
    (out, r0 * k.p_e, r0 * k.rot_e_base)
}

/// `att ⊗ exp(w_body t)`: the attitude after turning at the body rate.
pub fn step_attitude(att: &Attitude, w_body: &Vec3, t: f64) -> Attitude {
    att.mul(&Attitude::from_axis_angle(w_body, w_body.norm() * t))
}

pub fn vee(w: &Mat3) -> Vec3 {
    Vec3::new(
        w[(2, 1)] - w[(1, 2)],
        w[(0, 2)] - w[(2, 0)],
        w[(1, 0)] - w[(0, 1)],
    ) * 0.5
}

pub const FD_STEP: f64 = 1e-6;

fn stepped<const N: usize>(q: &[f64; N], qdot: &[f64; N], t: f64) -> [f64; N] {
    core::array::from_fn(|i| q[i] + qdot[i] * t)
}

/// Angular momentum about the system CM (inertial) and linear momentum,
/// summed body by body, from central finite differences of the inertial
/// poses under joint rates `qdot` and base body rate `w0_body`.
pub fn momentum_fd<const N: usize>(
    m: &RobotModel<N>,
    att: &Attitude,
    q: &[f64; N],
    qdot: &[f64; N],
    w0_body: &Vec3,
) -> (Vec3, Vec3) {
    let dt = FD_STEP;
    let (b0, _, _) = inertial_bodies(m, att, q);
    let (bp, _, _) = inertial_bodies(m, &step_attitude(att, w0_body, dt), &stepped(q, qdot, dt));
    let (bm, _, _) = inertial_bodies(m, &step_attitude(att, w0_body, -dt), &stepped(q, qdot, -dt));
    let mut h = Vec3::zeros();
    let mut lin = Vec3::zeros();
    for i in 0..=N {
        let (mass, r, rot, inertia) = b0[i];
        let v = (bp[i].1 - bm[i].1) / (2.0 * dt);
        let w = vee(&((bp[i].2 - bm[i].2) / (2.0 * dt) * rot.transpose()));
        h += r.cross(&v) * mass + rot * inertia * rot.transpose() * w;
        lin += v * mass;
    }
    (h, lin)
}

/// Inertial end-effector twist `[r_E_dot; w_E]` from central finite
/// differences of the end-effector pose.
pub fn twist_fd<const N: usize>(
    m: &RobotModel<N>,
    att: &Attitude,
    q: &[f64; N],
    qdot: &[f64; N],
    w0_body: &Vec3,
) -> Vec6 {
    let dt = FD_STEP;
    let (_, _, r) = inertial_bodies(m, att, q);
    let (_, pp, rp) = inertial_bodies(m, &step_attitude(att, w0_body, dt), &stepped(q, qdot, dt));
    let (_, pm, rm) = inertial_bodies(m, &step_attitude(att, w0_body, -dt), &stepped(q, qdot, -dt));
    let v = (pp - pm) / (2.0 * dt);
    let w = vee(&((rp - rm) / (2.0 * dt) * r.transpose()));
    Vec6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// The stacked momentum/velocity matrix of a 6-joint system built from
/// finite differences only: column i is `[h; v_E]` (inertial) for the unit
/// motion i (base body rates e_1..e_3, then joint rates e_1..e_6). Equals
/// `blockdiag(R0, R0, R0) A`, so its determinant is S.
pub fn a9_fd(m: &RobotModel<6>, att: &Attitude, q: &[f64; 6]) -> SMatrix<f64, 9, 9> {
    let mut a = SMatrix::<f64, 9, 9>::zeros();
    for c in 0..9 {
        let mut w = Vec3::zeros();
        let mut qd = [0.0; 6];
        if c < 3 {
            w[c] = 1.0;
        } else {
            qd[c - 3] = 1.0;
        }
        let (h, _) = momentum_fd(m, att, q, &qd, &w);
        let t = twist_fd(m, att, q, &qd, &w);
        for r in 0..3 {
            a[(r, c)] = h[r];
        }
        for r in 0..6 {
            a[(3 + r, c)] = t[r];
        }
    }
    a
}

/// `A = [D Dq; J11 J12]` (base frame) from an evaluation.
pub fn a9(e: &Evaluation<6>) -> SMatrix<f64, 9, 9> {
    let mut a = SMatrix::<f64, 9, 9>::zeros();
    a.fixed_view_mut::<3, 3>(0, 0).copy_from(e.d());
    a.fixed_view_mut::<3, 6>(0, 3).copy_from(e.dq());
    a.fixed_view_mut::<6, 3>(3, 0).copy_from(e.j11());
    a.fixed_view_mut::<6, 6>(3, 3).copy_from(e.j12());
    a
}

/// Hadamard's bound: the product of the column norms, `>= |det|`. The
/// natural scale for the rounding error of a determinant.
pub fn hadamard<const M: usize>(a: &SMatrix<f64, M, M>) -> f64 {
    a.column_iter().map(|c| c.norm()).product()
}

/// Determinant by the crate's LU (a 9 x 9 or 4 x 4 directly, no Schur step).
pub fn det<const M: usize>(a: &SMatrix<f64, M, M>) -> f64 {
    solve_det(a, &SMatrix::<f64, M, 1>::zeros()).0
}

pub fn eval6(m: &RobotModel<6>, q: &[f64; 6]) -> Evaluation<6> {
    let mut e = Evaluation::<6>::new();
    e.update(m, q).unwrap();
    e
}

/// The momentum and twist blocks of an `N`-joint system from finite
/// differences of the poses only: `(Hw, Hq, Tw, Tq)` with the inertial
/// angular momentum `h = Hw w0_B + Hq q_dot` and the inertial twist
/// `v_E = Tw w0_B + Tq q_dot`, column by column from unit motions.
pub fn blocks_fd<const N: usize>(
    m: &RobotModel<N>,
    att: &Attitude,
    q: &[f64; N],
) -> (
    SMatrix<f64, 3, 3>,
    SMatrix<f64, 3, N>,
    SMatrix<f64, 6, 3>,
    SMatrix<f64, 6, N>,
) {
    let mut hw = SMatrix::<f64, 3, 3>::zeros();
    let mut tw = SMatrix::<f64, 6, 3>::zeros();
    for c in 0..3 {
        let mut w = Vec3::zeros();
        w[c] = 1.0;
        let (h, _) = momentum_fd(m, att, q, &[0.0; N], &w);
        hw.set_column(c, &h);
        tw.set_column(c, &twist_fd(m, att, q, &[0.0; N], &w));
    }
    let mut hq = SMatrix::<f64, 3, N>::zeros();
    let mut tq = SMatrix::<f64, 6, N>::zeros();
    for c in 0..N {
        let mut qd = [0.0; N];
        qd[c] = 1.0;
        let (h, _) = momentum_fd(m, att, q, &qd, &Vec3::zeros());
        hq.set_column(c, &h);
        tq.set_column(c, &twist_fd(m, att, q, &qd, &Vec3::zeros()));
    }
    (hw, hq, tw, tq)
}

/// `J*` in base coordinates and `det D` from [`blocks_fd`] alone: the twist
/// of each unit joint rate with the base rate that keeps the momentum zero,
/// `J* = R0^T (Tq - Tw Hw^-1 Hq)`, and `det D = det Hw`.
pub fn jstar_fd<const N: usize>(
    m: &RobotModel<N>,
    att: &Attitude,
    q: &[f64; N],
) -> (SMatrix<f64, 6, N>, f64) {
    let (hw, hq, tw, tq) = blocks_fd(m, att, q);
    let inertial = tq - tw * (hw.try_inverse().unwrap() * hq);
    let r0t = att.rotation().transpose();
    let mut base = inertial;
    for mut col in base.column_iter_mut() {
        let top: Vec3 = r0t * col.fixed_rows::<3>(0);
        let bottom: Vec3 = r0t * col.fixed_rows::<3>(3);
        col.fixed_rows_mut::<3>(0).copy_from(&top);
        col.fixed_rows_mut::<3>(3).copy_from(&bottom);
    }
    (base, hw.determinant())
}

/// Deterministic numbers in `[-1, 1]` (a fixed linear congruential
/// sequence), for tests that need a reproducible random robot.
pub fn fixed_numbers(seed: u64, n: usize) -> Vec<f64> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
        .collect()
}

/// An `N`-joint arm stretched along base x at `q = 0`: every joint origin,
/// centre of mass and the end-effector point on the x axis, every joint
/// axis normal to x (random in the yz plane), random masses and inertias.
/// At `q = 0` no motion moves the end-effector along x, so the `vx` row of
/// `J*` vanishes and every task containing `vx` loses rank there.
pub fn stretched_robot<const N: usize>(d: &mut Draw) -> RobotModel<N> {
    let base_mass = d.range(80.0, 800.0);
    let base = (
        base_mass,
        Vec3::new(d.u() * 0.2, 0.0, 0.0),
        d.inertia(0.02 * base_mass, 0.2 * base_mass),
    );
    let joints: [(Vec3, Mat3, Vec3); N] = core::array::from_fn(|_| {
        let a = d.u() * core::f64::consts::PI;
        (
            Vec3::new(d.range(0.3, 1.0), 0.0, 0.0),
            Mat3::identity(),
            Vec3::new(0.0, a.cos(), a.sin()),
        )
    });
    let links: [(f64, Vec3, Mat3); N] = core::array::from_fn(|_| {
        let m = d.range(1.0, 40.0);
        (
            m,
            Vec3::new(d.range(0.1, 0.5), 0.0, 0.0),
            d.inertia(0.002 * m, 0.08 * m),
        )
    });
    let ee = (Vec3::new(d.range(0.1, 0.5), 0.0, 0.0), Mat3::identity());
    RobotModel::try_from_parts(base, joints, links, ee).unwrap()
}

/// `m` with every length times `l`, every mass times `k` and every inertia
/// times `k l²`.
pub fn scaled<const N: usize>(
    m: &RobotModel<N>,
    l: f64,
    k: f64,
) -> Result<RobotModel<N>, ModelError> {
    let body = |b: &Body| (b.mass() * k, b.com() * l, b.inertia() * (k * l * l));
    let joints = core::array::from_fn(|i| {
        let j = &m.joints()[i];
        (j.origin() * l, *j.rot(), *j.axis())
    });
    let links = core::array::from_fn(|i| body(&m.links()[i]));
    RobotModel::try_from_parts(
        body(m.base()),
        joints,
        links,
        (m.ee().point() * l, *m.ee().rot()),
    )
}

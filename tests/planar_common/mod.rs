//! Random planar robots for the planar tests: N joints with fixed joint
//! rotations about z (a third of them composed with a half turn about x,
//! which flips the frame's z), joint axes along +z or -z, non-principal
//! in-plane inertias, deterministic from a seed (xorshift64); and the
//! spatial 4 x 4 matrix whose determinant is `S_planar`.

#![allow(dead_code)]

use dsguard::frames::{rot_z, Mat3, Vec3};
use dsguard::model::PlanarModel;
use dsguard::{Evaluation, PlanarEvaluation, RobotModel};
use nalgebra::Matrix4;

/// Deterministic numbers in `[-1, 1)` (xorshift64).
pub struct Rng(pub u64);

impl Rng {
    pub fn u(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (self.u() + 1.0) * 0.5 * (hi - lo)
    }
}

/// A half turn about x: maps z to -z.
fn flip() -> Mat3 {
    Mat3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
}

/// A turn about z, composed with a half turn about x one time in three.
fn planar_rotation(r: &mut Rng) -> Mat3 {
    let turn = rot_z(r.u() * 3.2);
    if r.u() < -1.0 / 3.0 {
        turn * flip()
    } else {
        turn
    }
}

/// A planar inertia (kg m²) in a frame whose z is the axis: principal
/// moments from positive second moments, turned about z.
fn planar_inertia(r: &mut Rng, lo: f64, hi: f64) -> Mat3 {
    let (x, y, z) = (r.range(lo, hi), r.range(lo, hi), r.range(lo, hi));
    let t = rot_z(r.u() * 3.2);
    t * Mat3::from_diagonal(&Vec3::new(y + z, x + z, x + y)) * t.transpose()
}

pub fn random_planar<const N: usize>(r: &mut Rng) -> PlanarModel<N> {
    let z0 = r.u() * 0.3;
    let base_mass = r.range(50.0, 800.0);
    let base = (
        base_mass,
        Vec3::new(r.u() * 0.3, r.u() * 0.3, z0),
        planar_inertia(r, 0.02 * base_mass, 0.2 * base_mass),
    );
    let joints: [(Vec3, Mat3, Vec3); N] = core::array::from_fn(|k| {
        let oz = if k == 0 { z0 } else { 0.0 };
        let axis = if r.u() < 0.0 { -Vec3::z() } else { Vec3::z() };
        (
            Vec3::new(r.range(0.2, 1.5), r.u() * 0.5, oz),
            planar_rotation(r),
            axis,
        )
    });
    let links: [(f64, Vec3, Mat3); N] = core::array::from_fn(|_| {
        let m = r.range(1.0, 60.0);
        (
            m,
            Vec3::new(r.range(0.05, 0.8), r.u() * 0.3, 0.0),
            planar_inertia(r, 0.002 * m, 0.1 * m),
        )
    });
    let ee = (
        Vec3::new(r.range(0.1, 0.7), r.u() * 0.3, 0.0),
        planar_rotation(r),
    );
    PlanarModel::try_new(RobotModel::try_from_parts(base, joints, links, ee).unwrap()).unwrap()
}

/// The spatial reference of one configuration: the 4 x 4 matrix `[D_zz,
/// Dq_z; J11p, J12p]` (rows momentum, vx, vy, wz; columns w0, q), whose
/// determinant is `S_planar`.
pub fn four_by_four(sp: &Evaluation<3>) -> Matrix4<f64> {
    let k = sp.kinematics();
    let mut a = Matrix4::zeros();
    a[(0, 0)] = sp.d()[(2, 2)];
    a[(1, 0)] = -k.p_e.y;
    a[(2, 0)] = k.p_e.x;
    a[(3, 0)] = 1.0;
    for j in 0..3 {
        a[(0, j + 1)] = sp.dq()[(2, j)];
        a[(1, j + 1)] = k.dpe_dq[(0, j)];
        a[(2, j + 1)] = k.dpe_dq[(1, j)];
        a[(3, j + 1)] = k.axis_base[j].z;
    }
    a
}

/// Hadamard's bound of a 4 x 4 determinant: the product of the row norms.
pub fn hadamard4(a: &Matrix4<f64>) -> f64 {
    (0..4).map(|r| a.row(r).norm()).product()
}

/// `D_zz` and `Dq_z` of the planar evaluation against the spatial one of
/// the same arm (`sp`), each relative to the spatial `D_zz`; asserts both
/// within `tol` and returns the largest deviations `(D_zz, Dq_z)`.
#[allow(dead_code)] // not every test binary that shares this module uses it
pub fn check_inertia_rows<const N: usize>(
    e: &PlanarEvaluation<N>,
    sp: &Evaluation<N>,
    tol: f64,
) -> (f64, f64) {
    let d_ref = sp.d()[(2, 2)];
    let dev_d = (e.d_zz() - d_ref).abs() / d_ref;
    assert!(dev_d <= tol, "D_zz {} vs {d_ref}", e.d_zz());
    let mut dev_q = 0.0f64;
    for j in 0..N {
        let dev = (e.dq_z()[j] - sp.dq()[(2, j)]).abs() / d_ref;
        assert!(
            dev <= tol,
            "Dq_z[{j}] {} vs {}",
            e.dq_z()[j],
            sp.dq()[(2, j)]
        );
        dev_q = dev_q.max(dev);
    }
    (dev_d, dev_q)
}

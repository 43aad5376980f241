//! Hand-computed vectors for a system small enough to do on paper.
//!
//! Base: m0 = 3 kg, CM at the base-frame origin, I0 = diag(2, 2, 2) kg m².
//! Joint 1: at (1, 0, 0) on the base, axis z, no fixed rotation.
//! Link 1: m1 = 1 kg, CM at (1, 0, 0) in its frame, I1 = diag(0.1, 0.1, 0.1).
//! End-effector: (2, 0, 0) on link 1.  M = 4 kg, reduced mass mu = 3/4 kg.
//!
//! At q1 = 0 (all on the x axis):
//!   rho_1 = (2,0,0), c = (1*2)/4 = (0.5,0,0), p_0 = (-0.5,0,0), p_1 = (1.5,0,0)
//!   rho_E = (3,0,0), p_E = (2.5,0,0)
//!   D  = I0 + I1 + 3 (0.25) diag(0,1,1) + 1 (2.25) diag(0,1,1) = diag(2.1, 5.1, 5.1)
//!   Dq = I1 z + m1 p_1 × (z × (rho_1 - o_1)) = (0,0,0.1) + (1.5,0,0)×(0,1,0)
//!      = (0, 0, 1.6)
//!      (first form: m0 p0 × Jp0 + m1 p1 × Jp1 + I1 z with Jp0 = (0,-0.25,0),
//!       Jp1 = (0,0.75,0): 0.375 + 1.125 + 0.1 = 1.6, the same)
//!   dp_E/dq = z × (rho_E - o_1) - dc/dq = (0,2,0) - (0,0.25,0) = (0, 1.75, 0)
//!   X = D^-1 Dq = (0, 0, 16/51)
//!   J* = [dp_E/dq + p_E × X ; z - X] = [(0, 7/4 - 40/51, 0) ; (0, 0, 35/51)]
//!      = [(0, 197/204, 0) ; (0, 0, 35/51)]
//!
//! At q1 = pi/2 (link along y):
//!   rho_1 = (1,1,0), c = (0.25,0.25,0), p_0 = (-0.25,-0.25,0), p_1 = (0.75,0.75,0)
//!   D_xx = D_yy = 2.1 + 3 (0.0625) + 0.5625 = 2.85,
//!   D_xy = -3 (0.0625) - 0.5625 = -0.75, D_zz = 2.1 + 3 (0.125) + 1.125 = 3.6
//!   (check: D_zz = I0z + I1z + mu |rho_1 - c_0|^2 = 2.1 + 0.75 (2 + 2 cos q1))
//!   Dq = (0, 0, 0.1 + 0.75 (1 + cos q1)) = (0, 0, 0.85)
//!   rho_E = (1,2,0), p_E = (0.75,1.75,0), dp_E/dq = (-2,0,0) - (-0.25,0,0) = (-1.75,0,0)
//!   X = (0, 0, 0.85/3.6 = 17/72)
//!   J* top = (-1.75 + 1.75 (17/72), -0.75 (17/72), 0) = (-385/288, -17/96, 0)
//!   J* bottom = (0, 0, 55/72)

use approx::assert_relative_eq;
use dsguard::frames::{Attitude, Mat3, Vec3, Vec6};
use dsguard::motion::{base_rate, ee_twist};
use dsguard::{Evaluation, RobotModel};

fn tiny() -> RobotModel<1> {
    RobotModel::try_from_parts(
        (3.0, Vec3::zeros(), Mat3::identity() * 2.0),
        [(Vec3::new(1.0, 0.0, 0.0), Mat3::identity(), Vec3::z())],
        [(1.0, Vec3::new(1.0, 0.0, 0.0), Mat3::identity() * 0.1)],
        (Vec3::new(2.0, 0.0, 0.0), Mat3::identity()),
    )
    .unwrap()
}

fn col6(v: [f64; 6]) -> nalgebra::SMatrix<f64, 6, 1> {
    nalgebra::SMatrix::<f64, 6, 1>::from(v)
}

#[test]
fn tiny_system_at_q0() {
    let m = tiny();
    let mut e = Evaluation::<1>::new();
    e.update(&m, &[0.0]).unwrap();
    let k = e.kinematics();
    assert_relative_eq!(k.c_base, Vec3::new(0.5, 0.0, 0.0), epsilon = 1e-15);
    assert_relative_eq!(k.p_base_cm, Vec3::new(-0.5, 0.0, 0.0), epsilon = 1e-15);
    assert_relative_eq!(k.p_link[0], Vec3::new(1.5, 0.0, 0.0), epsilon = 1e-15);
    assert_relative_eq!(*e.p_e_base(), Vec3::new(2.5, 0.0, 0.0), epsilon = 1e-15);
    assert_relative_eq!(
        *e.d(),
        Mat3::from_diagonal(&Vec3::new(2.1, 5.1, 5.1)),
        epsilon = 1e-14
    );
    assert_relative_eq!(
        e.dq().column(0).into_owned(),
        Vec3::new(0.0, 0.0, 1.6),
        epsilon = 1e-14
    );
    assert_relative_eq!(
        e.j12().column(0).into_owned(),
        col6([0.0, 1.75, 0.0, 0.0, 0.0, 1.0]),
        epsilon = 1e-14
    );
    assert_relative_eq!(
        e.jstar_base().column(0).into_owned(),
        col6([0.0, 197.0 / 204.0, 0.0, 0.0, 0.0, 35.0 / 51.0]),
        epsilon = 1e-14
    );
    // J11 = [-[p_E]x ; I]: -[p_E]x has (1,2) = +2.5, (2,1) = -2.5.
    let j11 = e.j11();
    assert_relative_eq!(j11[(1, 2)], 2.5, epsilon = 1e-15);
    assert_relative_eq!(j11[(2, 1)], -2.5, epsilon = 1e-15);
    assert_relative_eq!(j11[(3, 0)], 1.0, epsilon = 1e-15);
}

#[test]
fn tiny_system_at_right_angle() {
    let m = tiny();
    let mut e = Evaluation::<1>::new();
    e.update(&m, &[core::f64::consts::FRAC_PI_2]).unwrap();
    #[rustfmt::skip]
    let d = Mat3::new(
        2.85, -0.75, 0.0,
        -0.75, 2.85, 0.0,
        0.0, 0.0, 3.6,
    );
    assert_relative_eq!(*e.d(), d, epsilon = 1e-14);
    assert_relative_eq!(
        e.dq().column(0).into_owned(),
        Vec3::new(0.0, 0.0, 0.85),
        epsilon = 1e-14
    );
    assert_relative_eq!(*e.p_e_base(), Vec3::new(0.75, 1.75, 0.0), epsilon = 1e-14);
    assert_relative_eq!(
        e.jstar_base().column(0).into_owned(),
        col6([-385.0 / 288.0, -17.0 / 96.0, 0.0, 0.0, 0.0, 55.0 / 72.0]),
        epsilon = 1e-14
    );

    // With h = 0 and q1_dot = 1 rad/s: w0 = -(17/72) z rad/s (base counter-
    // rotates), and the end-effector twist in the inertial frame (identity
    // attitude) is J* q_dot.
    let w0 = base_rate(&e, &Vec3::zeros(), &[1.0]);
    assert_relative_eq!(w0, Vec3::new(0.0, 0.0, -17.0 / 72.0), epsilon = 1e-14);
    let v = ee_twist(&e, &Attitude::IDENTITY, &Vec3::zeros(), &[1.0]).unwrap();
    assert_relative_eq!(
        v,
        Vec6::new(-385.0 / 288.0, -17.0 / 96.0, 0.0, 0.0, 0.0, 55.0 / 72.0),
        epsilon = 1e-14
    );
    // With h = (0, 0, 3.6) N m s and no joint motion the whole system spins
    // at 1 rad/s about z: the EE point at p_E moves at z × p_E = (-1.75, 0.75, 0).
    let v = ee_twist(&e, &Attitude::IDENTITY, &Vec3::new(0.0, 0.0, 3.6), &[0.0]).unwrap();
    assert_relative_eq!(
        v,
        Vec6::new(-1.75, 0.75, 0.0, 0.0, 0.0, 1.0),
        epsilon = 1e-14
    );
}

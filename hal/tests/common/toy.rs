//! A toy planar "arm" with a designed S field, for testing the executive's
//! logic against known geometry: the joint coordinates are the end-effector
//! position and angle in base coordinates (J* = I), the base turns at the
//! constant rate `h_z / I0` (I0 = 1 kg m², no reaction to the arm), and
//! `S(q)` is 10 minus Gaussian dips placed by the test.
use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::genjac::EvalError;
use dsguard::motion::{MotionError, Rates};
use dsguard_hal::executive::arm::{Arm, Pose};

#[derive(Clone, Copy, Debug)]
pub enum Dip {
    /// Round dip at (x, y), width w, depth d.
    Blob { x: f64, y: f64, w: f64, d: f64 },
    /// Half ring (the side x >= cx) of radius r around (cx, cy), width w, depth d.
    Cup {
        cx: f64,
        cy: f64,
        r: f64,
        w: f64,
        d: f64,
    },
}

#[derive(Clone, Debug)]
pub struct Toy {
    pub dips: Vec<Dip>,
    q: [f64; 3],
}

impl Toy {
    pub fn new(dips: Vec<Dip>) -> Self {
        Toy { dips, q: [0.0; 3] }
    }
    pub fn s_at(&self, x: f64, y: f64) -> f64 {
        let mut s = 10.0;
        for d in &self.dips {
            s -= match *d {
                Dip::Blob { x: cx, y: cy, w, d } => {
                    d * (-((x - cx).powi(2) + (y - cy).powi(2)) / (w * w)).exp()
                }
                Dip::Cup { cx, cy, r, w, d } => {
                    let rho = ((x - cx).powi(2) + (y - cy).powi(2)).sqrt();
                    let gate = 1.0 / (1.0 + (-(x - cx) / 0.03).exp());
                    d * gate * (-(rho - r).powi(2) / (w * w)).exp()
                }
            };
        }
        s
    }
}

impl Arm<3> for Toy {
    type Reorient = dsguard_hal::executive::reorient::NoReorient;
    fn update(&mut self, q: &[f64; 3]) -> Result<(), EvalError> {
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(EvalError::NonFiniteJoint(i as u8));
        }
        self.q = *q;
        Ok(())
    }
    fn s(&self) -> f64 {
        self.s_at(self.q[0], self.q[1])
    }
    fn ee_pose(&self, base: &Attitude) -> Pose {
        let r0 = base.rotation();
        Pose {
            r: r0 * Vec3::new(self.q[0], self.q[1], 0.0),
            att: base.mul(&Attitude::from_rot_z(self.q[2])),
        }
    }
    fn rates(&self, base: &Attitude, h: &Vec3, t: &Vec6) -> Result<Rates<3>, MotionError> {
        let w = h.z;
        let r0 = base.rotation();
        let r = r0 * Vec3::new(self.q[0], self.q[1], 0.0);
        let v_in = Vec3::new(t[0], t[1], 0.0) - Vec3::z().cross(&r) * w;
        let vb = r0.transpose() * v_in;
        Ok(Rates {
            qdot: [vb.x, vb.y, t[5] - w],
            omega0_body: Vec3::new(0.0, 0.0, w),
        })
    }
    fn momentum(&self, _base: &Attitude, _qdot: &[f64; 3], w: &Vec3) -> Vec3 {
        Vec3::new(0.0, 0.0, w.z)
    }
    fn base_rate(&self, _base: &Attitude, h: &Vec3, _qdot: &[f64; 3]) -> Vec3 {
        Vec3::new(0.0, 0.0, h.z)
    }
    fn planar(&self) -> bool {
        true
    }
}

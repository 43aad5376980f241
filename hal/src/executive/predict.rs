//! Prediction of a candidate plan from a measured state: fixed-step RK4 of
//! the joint angles and the base attitude under resolved rates (model.md §4)
//! with the inertial momentum `h`, checking at every step that `S` keeps
//! the reserve beyond `S0` (or, when the start is already inside the
//! reserve, never falls below the starting margin), that `J*` stays regular and that joint angles and
//! rates stay inside their limits. Work is done in caller-bounded slices.

use dsguard::frames::{Attitude, Vec3};
use dsguard::margin::MarginConfig;

use super::arm::Arm;
use super::plan::{Plan, Reference};
use super::Limits;

/// Why a prediction ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// The whole plan keeps the margin and the limits.
    Clear,
    /// `S` came within the reserve of `S0` (time s, S).
    Margin {
        /// Time from the plan start (s).
        t: f64,
        /// S there.
        s: f64,
    },
    /// `J*` singular or the evaluation failed (time s).
    Singular {
        /// Time from the plan start (s).
        t: f64,
    },
    /// A joint left its angle range (time s, 0-based joint).
    JointLimit {
        /// Time from the plan start (s).
        t: f64,
        /// 0-based joint.
        joint: u8,
    },
    /// A joint rate exceeded its limit (time s, 0-based joint, rate rad/s).
    RateLimit {
        /// Time from the plan start (s).
        t: f64,
        /// 0-based joint.
        joint: u8,
        /// The rate (rad/s).
        qdot: f64,
    },
}

/// A finished prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// Outcome.
    pub outcome: Outcome,
    /// Smallest signed margin `σ (S - S0)` met.
    pub min_margin: f64,
    /// Integration steps done.
    pub steps: u32,
}

/// A running prediction.
#[derive(Clone, Debug)]
pub struct Predictor<const N: usize, A: Arm<N>> {
    arm: A,
    plan: Plan,
    q: [f64; N],
    att: Attitude,
    h: Vec3,
    t: f64,
    dt: f64,
    min_margin: f64,
    steps: u32,
    floor: Option<f64>,
    /// Joint angles at the end (valid once finished with `Clear`).
    pub q_end: [f64; N],
    /// Base attitude at the end.
    pub att_end: Attitude,
}

impl<const N: usize, A: Arm<N>> Predictor<N, A> {
    /// Starts predicting `plan` from `q`, `att`, momentum `h` (inertial), step `dt` (s).
    pub fn new(arm: A, plan: Plan, q: [f64; N], att: Attitude, h: Vec3, dt: f64) -> Self {
        Predictor {
            arm,
            plan,
            q,
            att,
            h,
            t: 0.0,
            dt: dt.max(1e-4),
            min_margin: f64::INFINITY,
            steps: 0,
            floor: None,
            q_end: q,
            att_end: att,
        }
    }

    /// The plan under test.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Derivative of (q, quat) at time t; also the joint rates.
    fn deriv(&mut self, t: f64, q: &[f64; N], att: &Attitude) -> Option<([f64; N], [f64; 4])> {
        self.arm.update(q).ok()?;
        let (_, twist) = self.plan.sample(t);
        let r = self.arm.rates(att, &self.h, &twist).ok()?;
        Some((r.qdot, att.derivative(&r.omega0_body)))
    }

    fn rk4(&mut self) -> Option<([f64; N], Attitude, [f64; N])> {
        let (t, h) = (self.t, self.dt);
        let q0 = self.q;
        let a0 = self.att.wxyz();
        let add = |q: &[f64; N], k: &[f64; N], f: f64| {
            let mut o = *q;
            o.iter_mut().zip(k.iter()).for_each(|(x, d)| *x += f * d);
            o
        };
        let add4 = |q: &[f64; 4], k: &[f64; 4], f: f64| {
            let mut o = *q;
            o.iter_mut().zip(k.iter()).for_each(|(x, d)| *x += f * d);
            o
        };
        let att_of = |w: [f64; 4]| Attitude::normalize(w, 1e-6).ok();
        let (k1, l1) = self.deriv(t, &q0, &self.att.clone())?;
        let (k2, l2) = self.deriv(
            t + 0.5 * h,
            &add(&q0, &k1, 0.5 * h),
            &att_of(add4(&a0, &l1, 0.5 * h))?,
        )?;
        let (k3, l3) = self.deriv(
            t + 0.5 * h,
            &add(&q0, &k2, 0.5 * h),
            &att_of(add4(&a0, &l2, 0.5 * h))?,
        )?;
        let (k4, l4) = self.deriv(t + h, &add(&q0, &k3, h), &att_of(add4(&a0, &l3, h))?)?;
        let mut q = q0;
        for (i, x) in q.iter_mut().enumerate() {
            let g = |k: &[f64; N]| k.get(i).copied().unwrap_or(0.0);
            *x += h / 6.0 * (g(&k1) + 2.0 * g(&k2) + 2.0 * g(&k3) + g(&k4));
        }
        let mut a = a0;
        for (i, x) in a.iter_mut().enumerate() {
            let g = |k: &[f64; 4]| k.get(i).copied().unwrap_or(0.0);
            *x += h / 6.0 * (g(&l1) + 2.0 * g(&l2) + 2.0 * g(&l3) + g(&l4));
        }
        Some((q, att_of(a)?, k1))
    }

    /// At most `max_steps` steps; `Some` when finished.
    pub fn run(
        &mut self,
        margin: &MarginConfig,
        limits: &Limits<N>,
        max_steps: u32,
    ) -> Option<Prediction> {
        let dur = self.plan.duration();
        // the reserve, or the starting margin when the start is already
        // inside it (a recovery must not make things worse)
        if self.floor.is_none() {
            let m0 = match self.arm.update(&self.q) {
                Ok(()) => margin.margin_of(self.arm.s()),
                Err(_) => f64::NEG_INFINITY,
            };
            self.floor = Some(margin.reserve_abs().min(m0 - 1e-9));
        }
        let reserve = self.floor.unwrap_or(margin.reserve_abs());
        for _ in 0..max_steps {
            let t = self.t;
            let done = |outcome, p: &Self| {
                Some(Prediction {
                    outcome,
                    min_margin: p.min_margin,
                    steps: p.steps,
                })
            };
            if t >= dur {
                self.q_end = self.q;
                self.att_end = self.att;
                return done(Outcome::Clear, self);
            }
            let Some((q, att, qdot)) = self.rk4() else {
                return done(Outcome::Singular { t }, self);
            };
            self.steps += 1;
            for (j, (v, vmax)) in qdot.iter().zip(limits.v_max.iter()).enumerate() {
                if v.abs() > *vmax {
                    let joint = u8::try_from(j).unwrap_or(u8::MAX);
                    return done(Outcome::RateLimit { t, joint, qdot: *v }, self);
                }
            }
            self.q = q;
            self.att = att;
            self.t = (t + self.dt).min(dur);
            if let Some(j) = limits.violated(&q) {
                let joint = u8::try_from(j).unwrap_or(u8::MAX);
                return done(Outcome::JointLimit { t: self.t, joint }, self);
            }
            if self.arm.update(&q).is_err() {
                return done(Outcome::Singular { t: self.t }, self);
            }
            let s = self.arm.s();
            let m = margin.margin_of(s);
            self.min_margin = self.min_margin.min(m);
            if m < reserve {
                return done(Outcome::Margin { t: self.t, s }, self);
            }
        }
        None
    }
}

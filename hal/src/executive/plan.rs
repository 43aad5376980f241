//! Reference end-effector motions for the executive: up to [`MAX_LEGS`]
//! legs, each a curve traversed with the quintic time law (docs/model.md §6)
//! `λ(τ) = 10τ³ − 15τ⁴ + 6τ⁵`, `τ = t / T`, over a sub-range
//! `[σ_from, σ_to]` of the curve's parameter (a sub-range is how the
//! remaining part of a path is retimed).
//!
//! Curves (inertial, from the system CM): a straight line, a circular arc
//! through both ends with signed sagitta `h` along a unit direction `u`
//! perpendicular to the chord, and a polyline of recorded poses (the
//! executed path, for the retreat). Orientation is interpolated by the
//! rotation vector between the end orientations (slerp).
//!
//! The planner's paths (`dsguard::path`) fly through the same machinery: a
//! [`dsguard::path::PlanarPath`] is a curve of its own ([`Curve::Planar`],
//! parameter = the path's `u`, orientation by its law) and a
//! [`dsguard::path::SpatialLine`] is a [`Curve::Line`] between its end poses
//! ([`Leg::from_spatial_line`]); a one-leg plan then follows the path's own
//! quintic time law over its `t_f`. [`Reference`] is the seam to the
//! executive.

use core::f64::consts::FRAC_PI_2;

use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::path::{OrientationLaw, PlanarCurve, PlanarPath, SpatialLine};

use super::arm::{rotate_by, rotation_vector, Pose};

/// Legs per plan.
pub const MAX_LEGS: usize = 3;
/// Points of a recorded polyline.
pub const POLY: usize = 48;

/// What the executive follows: pose and twist at time `t` (s) from the start.
pub trait Reference {
    /// Total duration (s).
    fn duration(&self) -> f64;
    /// Desired pose and feed-forward twist at `t`; after the end, the final
    /// pose with zero twist.
    fn sample(&self, t: f64) -> (Pose, Vec6);
}

/// Quintic time law: `(λ, dλ/dτ)` for `τ` clamped to `[0, 1]` (the core's
/// [`dsguard::path::quintic_unit`]).
pub use dsguard::path::quintic_unit as quintic;

/// A recorded polyline (fixed capacity).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Polyline {
    pts: [Pose; POLY],
    n: usize,
}

impl Polyline {
    /// From at most [`POLY`] poses (extra ones are ignored); needs two.
    pub fn from_poses(poses: &[Pose]) -> Option<Self> {
        let first = *poses.first()?;
        let mut pts = [first; POLY];
        let mut n = 0;
        for (d, s) in pts.iter_mut().zip(poses.iter()) {
            *d = *s;
            n += 1;
        }
        (n >= 2).then_some(Polyline { pts, n })
    }
    /// The points in use.
    pub fn points(&self) -> &[Pose] {
        self.pts.get(..self.n).unwrap_or(&[])
    }
}

/// Geometric curve of one leg, parameter `σ ∈ [0, 1]`.
// fixed-size by design (no allocation): the polyline is stored inline
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Curve {
    /// Straight segment from `a` to `b`.
    Line {
        /// Start pose.
        a: Pose,
        /// End pose.
        b: Pose,
    },
    /// Circular arc from `a` to `b`; mid-chord bulge `sagitta` (m, signed)
    /// along unit `u` (perpendicular to the chord). `|sagitta| < chord / 2`.
    Arc {
        /// Start pose.
        a: Pose,
        /// End pose.
        b: Pose,
        /// Unit bulge direction.
        u: Vec3,
        /// Signed sagitta (m).
        sagitta: f64,
    },
    /// Piecewise-straight through recorded poses, uniform in σ per segment.
    Poly(Polyline),
    /// A planner path (planar), σ = its curve parameter `u`.
    Planar(PlanarPath),
}

/// The parts of [`Curve::eval`] that depend on the curve alone, not on `σ`
/// (rotation vectors, chord, the arc's angle, radius and centre): a
/// [`Sampler`] works them out once per plan instead of every tick. The
/// evaluation with them is the same arithmetic in the same order as
/// without, so its results are equal bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CurveFixed {
    /// Of a [`Curve::Line`].
    Line(LineFixed),
    /// Of a [`Curve::Arc`].
    Arc(ArcFixed),
    /// Nothing kept (a polyline, a planner path, or not worked out).
    Other,
}

impl CurveFixed {
    /// The fixed parts of `curve`.
    pub fn of(curve: &Curve) -> Self {
        match curve {
            Curve::Line { a, b } => CurveFixed::Line(LineFixed::of(a, b)),
            Curve::Arc { a, b, u, sagitta } => CurveFixed::Arc(ArcFixed::of(a, b, u, *sagitta)),
            Curve::Poly(_) | Curve::Planar(_) => CurveFixed::Other,
        }
    }
}

/// Fixed parts of a line from `a` to `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFixed {
    /// Rotation vector from `a.att` to `b.att` (rad).
    rv: Vec3,
    /// `b.r - a.r` (m).
    d: Vec3,
}

impl LineFixed {
    fn of(a: &Pose, b: &Pose) -> Self {
        LineFixed {
            rv: rotation_vector(&a.att, &b.att),
            d: b.r - a.r,
        }
    }

    /// The line from `a` at `s` (clamped).
    fn at(&self, a: &Pose, s: f64) -> (Pose, Vec3, Vec3) {
        (
            Pose {
                r: a.r + self.d * s,
                att: rotate_by(&a.att, &(self.rv * s)),
            },
            self.d,
            self.rv,
        )
    }
}

/// Fixed parts of an arc from `a` to `b` bulging towards `u`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArcFixed {
    /// Rotation vector from `a.att` to `b.att` (rad).
    rv: Vec3,
    /// `b.r - a.r` (m).
    chord: Vec3,
    /// `None` when the arc is a straight segment (no chord or no sagitta).
    bend: Option<ArcBend>,
}

/// The circle of a bent arc.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ArcBend {
    /// Unit chord direction.
    c_hat: Vec3,
    /// Half the angle the arc subtends (rad).
    phi: f64,
    /// Radius (m).
    radius: f64,
    /// Centre (m).
    centre: Vec3,
}

impl ArcFixed {
    fn of(a: &Pose, b: &Pose, u: &Vec3, sagitta: f64) -> Self {
        let rv = rotation_vector(&a.att, &b.att);
        let chord = b.r - a.r;
        let l = 0.5 * chord.norm();
        if l.is_nan() || l <= 1e-12 || sagitta.abs() < 1e-12 {
            return ArcFixed {
                rv,
                chord,
                bend: None,
            };
        }
        let c_hat = chord / (2.0 * l);
        let phi = 2.0 * libm::atan(sagitta / l);
        let radius = l / libm::sin(phi);
        let mid = a.r + chord * 0.5;
        let centre = mid - u * (radius * libm::cos(phi));
        ArcFixed {
            rv,
            chord,
            bend: Some(ArcBend {
                c_hat,
                phi,
                radius,
                centre,
            }),
        }
    }

    /// The arc from `a` bulging towards `u` at `s` (clamped).
    fn at(&self, a: &Pose, u: &Vec3, s: f64) -> (Pose, Vec3, Vec3) {
        let att = rotate_by(&a.att, &(self.rv * s));
        let Some(b) = self.bend else {
            return (
                Pose {
                    r: a.r + self.chord * s,
                    att,
                },
                self.chord,
                self.rv,
            );
        };
        let alpha = b.phi * (2.0 * s - 1.0);
        // one argument reduction for both (equal bit for bit to `sin`, `cos`)
        let (sa, ca) = libm::sincos(alpha);
        let r = b.centre + (b.c_hat * sa + u * ca) * b.radius;
        let dr = (b.c_hat * ca - u * sa) * (b.radius * 2.0 * b.phi);
        (Pose { r, att }, dr, self.rv)
    }
}

/// [`Curve::eval`] of a planner path.
fn planar_eval(path: &PlanarPath, s: f64) -> (Pose, Vec3, Vec3) {
    let (p, dp, ddp) = path.curve().eval(s);
    let (th, dth) = match *path.law() {
        OrientationLaw::Constant(c) => (c, 0.0),
        OrientationLaw::Linear { from, to } => (from + s * (to - from), to - from),
        OrientationLaw::NormalToPath { offset } => {
            let n2 = dp[0] * dp[0] + dp[1] * dp[1];
            let curv = if n2 > 0.0 {
                (dp[0] * ddp[1] - dp[1] * ddp[0]) / n2
            } else {
                0.0
            };
            (libm::atan2(dp[1], dp[0]) + FRAC_PI_2 + offset, curv)
        }
    };
    (
        Pose {
            r: Vec3::new(p[0], p[1], 0.0),
            att: Attitude::from_rot_z(th),
        },
        Vec3::new(dp[0], dp[1], 0.0),
        Vec3::new(0.0, 0.0, dth),
    )
}

/// [`Curve::eval`] of a recorded polyline.
fn poly_eval(p: &Polyline, s: f64) -> (Pose, Vec3, Vec3) {
    let pts = p.points();
    let segs = pts.len().saturating_sub(1).max(1);
    let x = s * segs as f64;
    let i = (libm::floor(x) as usize).min(segs - 1);
    let f = x - i as f64;
    let (Some(pa), Some(pb)) = (pts.get(i), pts.get(i + 1)) else {
        let p0 = pts.first().copied().unwrap_or(Pose {
            r: Vec3::zeros(),
            att: dsguard::frames::Attitude::IDENTITY,
        });
        return (p0, Vec3::zeros(), Vec3::zeros());
    };
    let rv = rotation_vector(&pa.att, &pb.att);
    let d = pb.r - pa.r;
    let k = segs as f64;
    (
        Pose {
            r: pa.r + d * f,
            att: rotate_by(&pa.att, &(rv * f)),
        },
        d * k,
        rv * k,
    )
}

impl Curve {
    /// Pose, `dr/dσ` and `dθ/dσ` (rotation vector rate) at `σ`.
    pub fn eval(&self, sigma: f64) -> (Pose, Vec3, Vec3) {
        self.eval_fixed(&CurveFixed::Other, sigma)
    }

    /// [`Curve::eval`] with the curve's fixed parts `fixed` worked out
    /// before (by [`CurveFixed::of`] of this curve; [`CurveFixed::Other`],
    /// or parts of another kind of curve, are worked out here).
    pub fn eval_fixed(&self, fixed: &CurveFixed, sigma: f64) -> (Pose, Vec3, Vec3) {
        let s = sigma.clamp(0.0, 1.0);
        match (self, fixed) {
            (Curve::Line { a, .. }, CurveFixed::Line(f)) => f.at(a, s),
            (Curve::Line { a, b }, _) => LineFixed::of(a, b).at(a, s),
            (Curve::Arc { a, u, .. }, CurveFixed::Arc(f)) => f.at(a, u, s),
            (Curve::Arc { a, b, u, sagitta }, _) => ArcFixed::of(a, b, u, *sagitta).at(a, u, s),
            (Curve::Planar(path), _) => planar_eval(path, s),
            (Curve::Poly(p), _) => poly_eval(p, s),
        }
    }

    /// Length of the position path (m), by 32 chords.
    pub fn length(&self) -> f64 {
        let mut len = 0.0;
        let mut prev = self.eval(0.0).0.r;
        for k in 1..=32 {
            let p = self.eval(f64::from(k) / 32.0).0.r;
            len += (p - prev).norm();
            prev = p;
        }
        len
    }
}

fn rot_pose(p: &Pose, d: &Attitude) -> Pose {
    Pose {
        r: d.rotation() * p.r,
        att: d.mul(&p.att),
    }
}

fn rot2(v: [f64; 2], a: f64) -> [f64; 2] {
    let (s, c) = (libm::sin(a), libm::cos(a));
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

impl Curve {
    /// The curve turned rigidly by `d` about the system CM (inertial). A
    /// planner planar path turns by the z angle of `d` only.
    pub fn rotated(&self, d: &Attitude) -> Curve {
        let mut c = *self;
        c.rotate(d);
        c
    }

    /// [`Curve::rotated`] in place: the curve's own storage is turned, so
    /// that a polyline (2.7 KB) is not copied.
    pub fn rotate(&mut self, d: &Attitude) {
        match self {
            Curve::Line { a, b } => {
                *a = rot_pose(a, d);
                *b = rot_pose(b, d);
            }
            Curve::Arc { a, b, u, .. } => {
                *a = rot_pose(a, d);
                *b = rot_pose(b, d);
                *u = d.rotation() * *u;
            }
            Curve::Poly(p) => p.pts.iter_mut().for_each(|x| *x = rot_pose(x, d)),
            Curve::Planar(path) => {
                if let Some(turned) = rotated_planar(path, d) {
                    *path = turned;
                }
            }
        }
    }
}

/// A planner planar path turned by the z angle of `d`; `None` when the
/// turned path does not validate (the caller then keeps the path).
fn rotated_planar(path: &PlanarPath, d: &Attitude) -> Option<PlanarPath> {
    let a = d.yaw_z();
    let curve = match *path.curve() {
        PlanarCurve::Line { a: p, b: q } => PlanarCurve::Line {
            a: rot2(p, a),
            b: rot2(q, a),
        },
        PlanarCurve::Parabola { a: p, b: q, sag } => PlanarCurve::Parabola {
            a: rot2(p, a),
            b: rot2(q, a),
            sag,
        },
        PlanarCurve::Arc {
            center,
            radius,
            phi_a,
            phi_b,
        } => PlanarCurve::Arc {
            center: rot2(center, a),
            radius,
            phi_a: phi_a + a,
            phi_b: phi_b + a,
        },
    };
    let law = match *path.law() {
        OrientationLaw::Constant(c) => OrientationLaw::Constant(c + a),
        OrientationLaw::Linear { from, to } => OrientationLaw::Linear {
            from: from + a,
            to: to + a,
        },
        l @ OrientationLaw::NormalToPath { .. } => l,
    };
    PlanarPath::try_new(curve, law, path.t_f()).ok()
}

/// One leg: a curve, its traversed sub-range and duration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Leg {
    /// The curve.
    pub curve: Curve,
    /// Start of the traversed range of σ.
    pub s_from: f64,
    /// End of the traversed range of σ.
    pub s_to: f64,
    /// Duration (s), > 0.
    pub duration: f64,
}

impl Leg {
    /// A whole curve in `duration` seconds.
    pub fn whole(curve: Curve, duration: f64) -> Self {
        Leg {
            curve,
            s_from: 0.0,
            s_to: 1.0,
            duration,
        }
    }

    /// A planner path over its own duration.
    pub fn from_planar_path(path: PlanarPath) -> Self {
        Leg::whole(Curve::Planar(path), path.t_f())
    }

    /// A planner spatial line over its own duration (same geometry: straight
    /// point path, orientation slerped between the end poses).
    pub fn from_spatial_line(line: &SpatialLine) -> Self {
        let pose = |t: f64| {
            let (r, att) = line.pose(t);
            Pose { r, att }
        };
        Leg::whole(
            Curve::Line {
                a: pose(0.0),
                b: pose(line.t_f()),
            },
            line.t_f(),
        )
    }

    /// Pose and twist `t` seconds into the leg.
    fn sample(&self, t: f64) -> (Pose, Vec6) {
        self.sample_fixed(&CurveFixed::Other, t)
    }

    /// [`Leg::sample`] with its curve's fixed
    /// parts `fixed` ([`Curve::eval_fixed`]).
    fn sample_fixed(&self, fixed: &CurveFixed, t: f64) -> (Pose, Vec6) {
        let dur = self.duration.max(1e-9);
        let (lam, dlam) = quintic(t / dur);
        let span = self.s_to - self.s_from;
        let (pose, dr, dth) = self.curve.eval_fixed(fixed, self.s_from + span * lam);
        let sdot = span * dlam / dur;
        let v = dr * sdot;
        let w = dth * sdot;
        (pose, Vec6::new(v.x, v.y, v.z, w.x, w.y, w.z))
    }
}

/// A plan already holds [`MAX_LEGS`] legs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlanFull;

/// A sequence of legs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    legs: [Leg; MAX_LEGS],
    n: usize,
}

impl Plan {
    /// A plan of one leg.
    pub fn single(leg: Leg) -> Self {
        Plan {
            legs: [leg; MAX_LEGS],
            n: 1,
        }
    }
    /// A plan of no legs, as storage to be filled in place by
    /// [`Plan::set_single`] and [`Plan::push`] (a plan is 8 KB: candidates
    /// are written into a slot rather than returned). It lasts 0 s and
    /// samples its unused first leg, the origin at rest.
    pub(crate) fn empty() -> Self {
        let origin = Pose {
            r: Vec3::zeros(),
            att: Attitude::IDENTITY,
        };
        let mut p = Plan::single(Leg::whole(
            Curve::Line {
                a: origin,
                b: origin,
            },
            0.0,
        ));
        p.n = 0;
        p
    }
    /// Makes this plan, in place, the one-leg plan [`Plan::single`] of `leg`
    /// (equal to it, unused legs included).
    pub fn set_single(&mut self, leg: Leg) {
        self.legs.iter_mut().for_each(|l| *l = leg);
        self.n = 1;
    }
    /// Appends a leg.
    ///
    /// # Errors
    /// [`PlanFull`] when the plan already has [`MAX_LEGS`] legs.
    pub fn push(&mut self, leg: Leg) -> Result<(), PlanFull> {
        match self.legs.get_mut(self.n) {
            Some(slot) => {
                *slot = leg;
                self.n += 1;
                Ok(())
            }
            None => Err(PlanFull),
        }
    }
    /// The legs in use.
    pub fn legs(&self) -> &[Leg] {
        self.legs.get(..self.n).unwrap_or(&[])
    }
    /// The plan turned rigidly by `d` about the system CM (see
    /// [`Curve::rotated`]).
    pub fn rotated(&self, d: &Attitude) -> Plan {
        let mut p = *self;
        p.rotate(d);
        p
    }
    /// [`Plan::rotated`] in place.
    pub fn rotate(&mut self, d: &Attitude) {
        self.legs.iter_mut().for_each(|l| l.curve.rotate(d));
    }
    /// Final pose.
    pub fn goal(&self) -> Pose {
        self.sample(self.duration()).0
    }
    /// The leg at time `t`: where it starts in time (s), its index, the leg.
    fn locate(&self, t: f64) -> (f64, usize, &Leg) {
        let mut t0 = 0.0;
        let legs = self.legs();
        for (i, leg) in legs.iter().enumerate() {
            if t < t0 + leg.duration || i + 1 == legs.len() {
                return (t0, i, leg);
            }
            t0 += leg.duration;
        }
        (0.0, 0, &self.legs[0])
    }
}

impl Reference for Plan {
    fn duration(&self) -> f64 {
        self.legs().iter().map(|l| l.duration).sum()
    }
    fn sample(&self, t: f64) -> (Pose, Vec6) {
        let (t0, _, leg) = self.locate(t.max(0.0));
        leg.sample(t - t0)
    }
}

/// A plan's duration and its legs' fixed parts ([`CurveFixed`]), worked
/// out once when the plan starts, so that the tick's [`Sampler::sample`]
/// evaluates only what depends on time. It describes the plan it was made
/// from ([`Sampler::of`]) and must be made again whenever that plan
/// changes (the executive does so where a plan starts); its samples are
/// then equal bit for bit to the plan's own [`Reference::sample`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampler {
    fixed: [CurveFixed; MAX_LEGS],
    duration: f64,
}

impl Sampler {
    /// Of no plan (nothing kept, duration 0).
    pub const NONE: Sampler = Sampler {
        fixed: [CurveFixed::Other; MAX_LEGS],
        duration: 0.0,
    };

    /// The sampler of `plan`.
    pub fn of(plan: &Plan) -> Self {
        let mut fixed = [CurveFixed::Other; MAX_LEGS];
        for (f, leg) in fixed.iter_mut().zip(plan.legs().iter()) {
            *f = CurveFixed::of(&leg.curve);
        }
        Sampler {
            fixed,
            duration: plan.duration(),
        }
    }

    /// The plan's [`Reference::duration`] (s).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// `plan`'s [`Reference::sample`] at `t` (`plan` is the one this
    /// sampler was made of).
    pub fn sample(&self, plan: &Plan, t: f64) -> (Pose, Vec6) {
        let (t0, i, leg) = plan.locate(t.max(0.0));
        let fixed = self.fixed.get(i).unwrap_or(&CurveFixed::Other);
        leg.sample_fixed(fixed, t - t0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotated_plan_is_the_plan_turned() {
        let d = Attitude::from_rot_z(0.3);
        let path = PlanarPath::try_new(
            PlanarCurve::Arc {
                center: [0.2, 0.1],
                radius: 1.5,
                phi_a: 0.1,
                phi_b: 0.9,
            },
            OrientationLaw::NormalToPath { offset: 0.0 },
            10.0,
        )
        .unwrap();
        let a = Pose {
            r: Vec3::new(1.0, 0.5, 0.0),
            att: Attitude::from_rot_z(0.2),
        };
        let b = Pose {
            r: Vec3::new(1.5, -0.5, 0.0),
            att: Attitude::from_rot_z(-0.4),
        };
        let mut plan = Plan::single(Leg::from_planar_path(path));
        plan.push(Leg::whole(
            Curve::Arc {
                a,
                b,
                u: Vec3::y(),
                sagitta: 0.2,
            },
            5.0,
        ))
        .unwrap();
        let r = plan.rotated(&d);
        for t in [0.0, 2.5, 7.0, 11.0, 14.0] {
            let (p, v) = plan.sample(t);
            let (q, w) = r.sample(t);
            assert!((d.rotation() * p.r - q.r).norm() < 1e-12, "t {t}");
            assert!(d.mul(&p.att).angle_to(&q.att) < 1e-6);
            let vr = d.rotation() * Vec3::new(v[0], v[1], v[2]);
            assert!((vr - Vec3::new(w[0], w[1], w[2])).norm() < 1e-12);
            assert!((v[5] - w[5]).abs() < 1e-12);
        }
    }

    #[test]
    fn planner_planar_path_flies_its_own_time_law() {
        for law in [
            OrientationLaw::NormalToPath { offset: 0.1 },
            OrientationLaw::Linear {
                from: 0.2,
                to: -0.4,
            },
        ] {
            let path = PlanarPath::try_new(
                PlanarCurve::Parabola {
                    a: [1.0, 0.5],
                    b: [1.8, 1.2],
                    sag: 0.3,
                },
                law,
                20.0,
            )
            .unwrap();
            let plan = Plan::single(Leg::from_planar_path(path));
            assert_eq!(plan.duration(), 20.0);
            for t in [0.0, 3.0, 10.0, 17.5, 20.0] {
                let (pose, tw) = plan.sample(t);
                let p = path.pose(t);
                let v = path.twist(t);
                assert!((pose.r.x - p[0]).abs() < 1e-12 && (pose.r.y - p[1]).abs() < 1e-12);
                let dth = dsguard::path::wrap_pi(pose.att.yaw_z() - p[2]);
                assert!(dth.abs() < 1e-12, "orientation {dth} at t {t}");
                assert!((tw[0] - v[0]).abs() < 1e-12 && (tw[1] - v[1]).abs() < 1e-12);
                assert!((tw[5] - v[2]).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn planner_spatial_line_matches() {
        let a = Attitude::from_axis_angle(&Vec3::new(1.0, 2.0, 0.5), 0.4);
        let b = Attitude::from_axis_angle(&Vec3::new(-1.0, 0.3, 0.5), 1.1);
        let line = SpatialLine::try_new(
            Vec3::new(1.0, 0.0, 0.5),
            Vec3::new(1.5, 0.4, 0.2),
            a,
            b,
            8.0,
        )
        .unwrap();
        let plan = Plan::single(Leg::from_spatial_line(&line));
        for t in [0.0, 2.0, 4.0, 7.0, 8.0] {
            let (pose, tw) = plan.sample(t);
            let (r, att) = line.pose(t);
            assert!((pose.r - r).norm() < 1e-12);
            assert!(
                pose.att.angle_to(&att) < 1e-6,
                "t {t}: {}",
                pose.att.angle_to(&att)
            );
            assert!((tw - line.twist(t)).norm() < 1e-9, "twist at {t}");
        }
    }

    fn pose(x: f64, y: f64, yaw: f64) -> Pose {
        Pose {
            r: Vec3::new(x, y, 0.0),
            att: Attitude::from_rot_z(yaw),
        }
    }

    #[test]
    fn arc_passes_through_ends_and_sagitta() {
        let c = Curve::Arc {
            a: pose(0.0, 0.0, 0.0),
            b: pose(2.0, 0.0, 0.0),
            u: Vec3::y(),
            sagitta: 0.5,
        };
        assert!((c.eval(0.0).0.r - Vec3::new(0.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((c.eval(1.0).0.r - Vec3::new(2.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((c.eval(0.5).0.r - Vec3::new(1.0, 0.5, 0.0)).norm() < 1e-12);
        // derivative against a central difference
        let (_, dr, _) = c.eval(0.3);
        let fd = (c.eval(0.3 + 1e-6).0.r - c.eval(0.3 - 1e-6).0.r) / 2e-6;
        assert!((dr - fd).norm() < 1e-6);
    }

    #[test]
    fn leg_twist_is_derivative_of_pose() {
        let leg = Leg {
            curve: Curve::Line {
                a: pose(0.0, 0.0, 0.0),
                b: pose(1.0, 2.0, 1.0),
            },
            s_from: 0.2,
            s_to: 1.0,
            duration: 10.0,
        };
        let (p, v) = leg.sample(4.0);
        let (pa, _) = leg.sample(4.0 - 1e-5);
        let (pb, _) = leg.sample(4.0 + 1e-5);
        let fd = (pb.r - pa.r) / 2e-5;
        assert!((Vec3::new(v[0], v[1], v[2]) - fd).norm() < 1e-8);
        let wz = (pb.att.yaw_z() - pa.att.yaw_z()) / 2e-5;
        assert!((v[5] - wz).abs() < 1e-8);
        // at the ends: zero twist, range ends
        let (p0, v0) = leg.sample(0.0);
        assert!((p0.r.x - 0.2).abs() < 1e-12 && v0.norm() < 1e-12);
        assert!(p.r.x > 0.2);
    }

    #[test]
    fn sincos_is_sin_and_cos_bit_for_bit() {
        // the arc's angle `phi (2 s - 1)` lies within [-pi, pi]; wider
        // arguments and the edges of the reduction too
        let mut x = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut args = [0.0_f64; 20_000];
        for (k, a) in args.iter_mut().enumerate() {
            let u = next();
            *a = match k % 4 {
                0 => core::f64::consts::PI * (2.0 * u - 1.0),
                1 => 1e-8 * (2.0 * u - 1.0),
                2 => 1e3 * (2.0 * u - 1.0),
                _ => core::f64::consts::FRAC_PI_4 * (f64::from((k % 17) as u32) - 8.0) + 1e-12 * u,
            };
        }
        for a in args
            .iter()
            .chain([0.0, -0.0, core::f64::consts::PI, 1e300].iter())
        {
            let (s, c) = libm::sincos(*a);
            assert_eq!(s.to_bits(), libm::sin(*a).to_bits(), "sin {a}");
            assert_eq!(c.to_bits(), libm::cos(*a).to_bits(), "cos {a}");
        }
    }

    #[test]
    fn sampler_repeats_the_plan_bit_for_bit() {
        let turned = |x: f64, y: f64, z: f64, ax: Vec3, ang: f64| Pose {
            r: Vec3::new(x, y, z),
            att: Attitude::from_axis_angle(&ax, ang),
        };
        let a = turned(1.0, 0.2, -0.3, Vec3::new(0.3, -1.0, 0.4), 0.7);
        let b = turned(1.4, -0.1, 0.2, Vec3::new(1.0, 0.5, -0.2), -0.3);
        let c = turned(0.9, 0.6, 0.1, Vec3::new(0.0, 0.2, 1.0), 1.9);
        let arc = |sagitta: f64| Curve::Arc {
            a,
            b,
            u: Vec3::new(0.0, 0.0, 1.0),
            sagitta,
        };
        let poly = Polyline::from_poses(&[a, b, c]).unwrap();
        let parabola = PlanarPath::try_new(
            PlanarCurve::Parabola {
                a: [1.0, 0.5],
                b: [1.8, 1.2],
                sag: 0.3,
            },
            OrientationLaw::NormalToPath { offset: 0.1 },
            4.0,
        )
        .unwrap();
        let mut plans = [
            Plan::single(Leg::whole(arc(0.15), 3.0)),
            Plan::single(Leg::whole(arc(0.0), 3.0)),
            Plan::single(Leg::whole(Curve::Line { a, b: c }, 2.5)),
            Plan::single(Leg::whole(Curve::Poly(poly), 2.0)),
            Plan::single(Leg::from_planar_path(parabola)),
        ];
        // a retimed leg, then an arc and a line: three legs
        plans[4] = Plan::single(Leg {
            curve: arc(-0.1),
            s_from: 0.3,
            s_to: 0.9,
            duration: 1.5,
        });
        plans[4].push(Leg::whole(arc(0.2), 2.0)).unwrap();
        plans[4]
            .push(Leg::whole(Curve::Line { a: b, b: c }, 1.0))
            .unwrap();
        let bits = |(p, v): (Pose, Vec6)| -> [u64; 13] {
            let [w, x, y, z] = p.att.wxyz();
            [
                p.r.x, p.r.y, p.r.z, w, x, y, z, v[0], v[1], v[2], v[3], v[4], v[5],
            ]
            .map(f64::to_bits)
        };
        for plan in plans.iter() {
            let fast = Sampler::of(plan);
            assert_eq!(fast.duration().to_bits(), plan.duration().to_bits());
            for k in -2..=60 {
                let t = f64::from(k) * 0.0937;
                let want = bits(plan.sample(t));
                assert_eq!(bits(fast.sample(plan, t)), want, "t {t}");
                // a sampler of nothing works the fixed parts out itself
                assert_eq!(bits(Sampler::NONE.sample(plan, t)), want, "t {t}");
            }
        }
        // the fixed parts are those of the curve
        let CurveFixed::Arc(f) = CurveFixed::of(&arc(0.15)) else {
            panic!("an arc's parts")
        };
        assert!(f.bend.is_some());
        assert_eq!(f.rv, rotation_vector(&a.att, &b.att));
        let CurveFixed::Arc(f) = CurveFixed::of(&arc(0.0)) else {
            panic!("an arc's parts")
        };
        assert!(f.bend.is_none(), "no sagitta: straight");
        assert_eq!(CurveFixed::of(&Curve::Poly(poly)), CurveFixed::Other);
    }
}

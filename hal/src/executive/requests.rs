//! Requests from outside the tick (ground commands, the flight loop),
//! taken at the next tick: start a path, re-arm, abort.

use core::mem::MaybeUninit;
use core::ptr::addr_of_mut;

use dsguard::frames::Vec3;

use super::arm::{self, Pose};
use super::fault::Fault;
use super::plan::{Curve, Leg, Plan};

/// Requests waiting for the next tick.
#[derive(Clone, Copy, Debug, Default)]
pub struct Requests {
    /// A path relative to the pose measured at the start.
    pub start: Option<PathSpec>,
    /// An absolute plan (takes precedence over `start`).
    pub start_plan: Option<Plan>,
    /// Clear a latched fault.
    pub rearm: bool,
    /// Latch this fault.
    pub abort: Option<Fault>,
}

impl Requests {
    /// No requests, written into `slot` field by field (the plan's 8 KB
    /// never pass through the stack).
    pub fn init_in(slot: &mut MaybeUninit<Self>) -> &mut Self {
        let p = slot.as_mut_ptr();
        // SAFETY: `p` is valid and aligned (from `&mut MaybeUninit<Self>`);
        // every field is written once before `assume_init_mut`, and the
        // destructuring fails to compile when a field is not listed.
        unsafe {
            addr_of_mut!((*p).start).write(None);
            addr_of_mut!((*p).start_plan).write(None);
            addr_of_mut!((*p).rearm).write(false);
            addr_of_mut!((*p).abort).write(None);
            let r = slot.assume_init_mut();
            let Requests {
                start: _,
                start_plan: _,
                rearm: _,
                abort: _,
            } = r;
            r
        }
    }

    /// Whether a start of either kind waits.
    pub fn start_pending(&self) -> bool {
        self.start.is_some() || self.start_plan.is_some()
    }
}

/// How a new path is described relative to the end-effector pose measured
/// when it starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathSpec {
    /// Displacement of the end-effector point, inertial (m).
    pub delta_r: Vec3,
    /// Rotation of the end-effector frame, inertial rotation vector (rad).
    pub delta_rot: Vec3,
    /// Arc sagitta (m, signed; 0 = straight line).
    pub sagitta: f64,
    /// Direction the arc bulges towards (its part normal to the chord is used).
    pub bulge: Vec3,
    /// Duration `t_f` (s).
    pub t_f: f64,
}

/// Why a [`PathSpec`] cannot be flown ([`PathSpec::check`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PathSpecError {
    /// A number of the spec is not finite.
    NonFinite,
    /// The duration `t_f` (s) is not positive.
    Duration {
        /// The duration given.
        t_f: f64,
    },
    /// The rotation turns by `angle >= pi` rad: the goal attitude is
    /// reached the short way, so it would be flown as `2 pi - angle` about
    /// the opposite axis.
    Rotation {
        /// `|delta_rot|` (rad).
        angle: f64,
    },
    /// An arc (non-zero sagitta) without a chord, or bulging only along it:
    /// no plane to bend in.
    NoArcPlane,
}

impl PathSpec {
    /// Whether the spec can be flown as stated: every number finite, `t_f
    /// > 0`, a rotation of less than pi rad, and for an arc a chord and a
    /// bulge with a part normal to it. The one home of these rules: the
    /// flight process, the C interface and [`PathSpec::build`] use it.
    ///
    /// # Errors
    /// [`PathSpecError`].
    pub fn check(&self) -> Result<(), PathSpecError> {
        self.arc_plane().map(|_| ())
    }

    /// [`PathSpec::check`], giving the arc's bulge direction (unit, normal
    /// to the chord; `None` for a line).
    fn arc_plane(&self) -> Result<Option<Vec3>, PathSpecError> {
        let finite = self
            .delta_r
            .iter()
            .chain(self.delta_rot.iter())
            .chain(self.bulge.iter())
            .chain([self.sagitta, self.t_f].iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(PathSpecError::NonFinite);
        }
        if self.t_f <= 0.0 {
            return Err(PathSpecError::Duration { t_f: self.t_f });
        }
        let angle = self.delta_rot.norm();
        if angle >= core::f64::consts::PI {
            return Err(PathSpecError::Rotation { angle });
        }
        if self.sagitta == 0.0 {
            return Ok(None);
        }
        let c = self
            .delta_r
            .try_normalize(1e-12)
            .ok_or(PathSpecError::NoArcPlane)?;
        let u = (self.bulge - c * c.dot(&self.bulge))
            .try_normalize(1e-9)
            .ok_or(PathSpecError::NoArcPlane)?;
        Ok(Some(u))
    }

    /// The plan from `start`, or `None` when the spec cannot be flown
    /// ([`PathSpec::check`]).
    pub fn build(&self, start: &Pose) -> Option<Plan> {
        let plane = self.arc_plane().ok()?;
        let goal = Pose {
            r: start.r + self.delta_r,
            att: arm::rotate_by(&start.att, &self.delta_rot),
        };
        let curve = match plane {
            None => Curve::Line { a: *start, b: goal },
            Some(u) => Curve::Arc {
                a: *start,
                b: goal,
                u,
                sagitta: self.sagitta,
            },
        };
        Some(Plan::single(Leg::whole(curve, self.t_f)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::executive::plan::Reference;
    use dsguard::frames::Attitude;

    #[test]
    fn path_spec_builds_from_the_start_pose_or_refuses() {
        let start = Pose {
            r: Vec3::new(1.0, 2.0, 0.0),
            att: Attitude::IDENTITY,
        };
        let spec = PathSpec {
            delta_r: Vec3::new(0.5, 0.0, 0.0),
            delta_rot: Vec3::zeros(),
            sagitta: 0.0,
            bulge: Vec3::z(),
            t_f: 4.0,
        };
        let plan = spec.build(&start).unwrap();
        assert!((plan.duration() - 4.0).abs() < 1e-12);
        let end = plan.sample(4.0).0.r;
        assert!((end - Vec3::new(1.5, 2.0, 0.0)).norm() < 1e-12);
        let bad = |s: PathSpec| s.build(&start).is_none();
        assert!(bad(PathSpec { t_f: 0.0, ..spec }));
        assert!(bad(PathSpec {
            sagitta: f64::NAN,
            ..spec
        }));
        // a bulge along the chord gives no arc plane
        assert!(bad(PathSpec {
            sagitta: 0.1,
            bulge: Vec3::x(),
            ..spec
        }));
        // each rule with its error
        let err = |s: PathSpec| s.check().err();
        assert_eq!(spec.check(), Ok(()));
        assert_eq!(
            err(PathSpec {
                bulge: Vec3::new(0.0, f64::INFINITY, 0.0),
                ..spec
            }),
            Some(PathSpecError::NonFinite)
        );
        assert_eq!(
            err(PathSpec { t_f: -1.0, ..spec }),
            Some(PathSpecError::Duration { t_f: -1.0 })
        );
        let turn = |a: f64| PathSpec {
            delta_rot: Vec3::new(0.0, 0.0, a),
            ..spec
        };
        assert!(turn(3.1).check().is_ok() && turn(3.1).build(&start).is_some());
        for a in [core::f64::consts::PI, 4.0, -100.0] {
            assert_eq!(
                err(turn(a)),
                Some(PathSpecError::Rotation { angle: a.abs() })
            );
            assert!(bad(turn(a)), "{a}");
        }
        let chordless = PathSpec {
            delta_r: Vec3::zeros(),
            sagitta: 0.1,
            ..spec
        };
        assert_eq!(err(chordless), Some(PathSpecError::NoArcPlane));
        let mut r = Requests::default();
        assert!(!r.start_pending());
        r.start = Some(spec);
        assert!(r.start_pending());
    }
}

//! The task: which rows of the end-effector twist the arm is asked to
//! control.
//!
//! The twist rows are `[vx vy vz wx wy wz]` (linear velocity of the
//! end-effector point, then angular velocity). A [`Task`] is an ordered
//! selection of `m` distinct rows, `1 <= m <= 6`; `J*_t` is the matrix made
//! of those rows of `J*`, in the task's order. Rows are taken in base
//! coordinates, the frame in which `J*` is evaluated. The full task, the
//! position task `[vx vy vz]` and every planar task (a subset of
//! `[vx vy wz]` on an arm moving in the base xy plane) are closed under the
//! base rotation, so for them the same selection holds in inertial
//! coordinates; any other explicit list selects base-frame rows.
//!
//! With `N` joints and a task of dimension `m`, the measure is
//!
//! ```text
//! N == m:  S = det(D) · det(J*_t)                  signed (the paper's measure)
//! N >  m:  S = det(D) · sqrt(det(J*_t J*_t^T))     >= 0   (redundant arm)
//! N <  m:  no measure: the arm cannot follow the task (TaskError::TooFewJoints)
//! ```
//!
//! (planar arms use `D_zz` in place of `det D`). The redundant measure is the
//! product of the singular values of `J*_t` times `det D`: it vanishes
//! exactly where `J*_t` loses rank, is never negative and therefore has no
//! guarded side other than `S > S0 > 0`. [`Task::check_s0`] states that rule
//! as an error for a margin chosen for the arm.

/// One row of the twist `[vx vy vz wx wy wz]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Row {
    /// Linear velocity along x (m/s).
    Vx = 0,
    /// Linear velocity along y (m/s).
    Vy = 1,
    /// Linear velocity along z (m/s).
    Vz = 2,
    /// Angular velocity about x (rad/s).
    Wx = 3,
    /// Angular velocity about y (rad/s).
    Wy = 4,
    /// Angular velocity about z (rad/s).
    Wz = 5,
}

impl Row {
    /// Index of the row in the spatial twist `[vx vy vz wx wy wz]`.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Index of the row in the planar twist `[vx vy wz]`, `None` for the
    /// rows a planar arm cannot produce (`vz`, `wx`, `wy`).
    pub const fn planar_index(self) -> Option<usize> {
        match self {
            Row::Vx => Some(0),
            Row::Vy => Some(1),
            Row::Wz => Some(2),
            Row::Vz | Row::Wx | Row::Wy => None,
        }
    }

    /// The row's short name (`"vx"` ... `"wz"`).
    pub const fn name(self) -> &'static str {
        match self {
            Row::Vx => "vx",
            Row::Vy => "vy",
            Row::Vz => "vz",
            Row::Wx => "wx",
            Row::Wy => "wy",
            Row::Wz => "wz",
        }
    }
}

/// An ordered selection of distinct twist rows (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Task {
    rows: [Row; 6],
    dim: u8,
}

/// Task errors.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum TaskError {
    /// No rows were given.
    Empty,
    /// More than six rows were given (their number).
    TooManyRows(usize),
    /// A row appears twice.
    Duplicate(Row),
    /// A planar arm was given a row it cannot produce.
    NotPlanar(Row),
    /// The arm has fewer joints than the task has rows.
    TooFewJoints {
        /// The task.
        task: Task,
        /// The arm's joint count.
        joints: usize,
    },
    /// A redundant arm's measure is never negative: its margin must be
    /// positive (the S0 given).
    RedundantNeedsPositiveS0 {
        /// The task.
        task: Task,
        /// The arm's joint count.
        joints: usize,
        /// The margin given.
        s0: f64,
    },
}

impl core::fmt::Display for Row {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

impl core::fmt::Display for Task {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("[")?;
        for (i, r) in self.rows().iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{r}")?;
        }
        f.write_str("]")
    }
}

impl core::fmt::Display for TaskError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            TaskError::Empty => write!(f, "a task needs at least one twist row"),
            TaskError::TooManyRows(n) => {
                write!(f, "a task has at most 6 twist rows (got {n})")
            }
            TaskError::Duplicate(r) => write!(f, "twist row {r} appears twice in the task"),
            TaskError::NotPlanar(r) => write!(
                f,
                "a planar arm moves in the xy plane: twist row {r} is not one of [vx vy wz]"
            ),
            TaskError::TooFewJoints { task, joints } => write!(
                f,
                "task {task} has {} rows but the arm has only {joints} joint{} (needs at least {})",
                task.dim(),
                if *joints == 1 { "" } else { "s" },
                task.dim()
            ),
            TaskError::RedundantNeedsPositiveS0 { task, joints, s0 } => write!(
                f,
                "with {joints} joints and task {task} the arm is redundant and S >= 0: \
                 the margin S0 must be > 0 (got {s0})"
            ),
        }
    }
}

impl Task {
    /// The full 6-DOF task `[vx vy vz wx wy wz]`.
    pub const FULL: Task = Task {
        rows: [Row::Vx, Row::Vy, Row::Vz, Row::Wx, Row::Wy, Row::Wz],
        dim: 6,
    };
    /// The position task `[vx vy vz]`.
    pub const POSITION: Task = Task {
        rows: [Row::Vx, Row::Vy, Row::Vz, Row::Wx, Row::Wy, Row::Wz],
        dim: 3,
    };
    /// The planar pose task `[vx vy wz]`.
    pub const PLANAR_POSE: Task = Task {
        rows: [Row::Vx, Row::Vy, Row::Wz, Row::Vz, Row::Wx, Row::Wy],
        dim: 3,
    };
    /// The planar position task `[vx vy]`.
    pub const PLANAR_POSITION: Task = Task {
        rows: [Row::Vx, Row::Vy, Row::Vz, Row::Wx, Row::Wy, Row::Wz],
        dim: 2,
    };

    /// A task from an explicit list of rows, in the order given.
    ///
    /// # Errors
    /// [`TaskError::Empty`], [`TaskError::TooManyRows`],
    /// [`TaskError::Duplicate`].
    pub fn try_new(rows: &[Row]) -> Result<Task, TaskError> {
        if rows.is_empty() {
            return Err(TaskError::Empty);
        }
        if rows.len() > 6 {
            return Err(TaskError::TooManyRows(rows.len()));
        }
        let mut out = Task::FULL;
        let mut seen = [false; 6];
        for (slot, &r) in out.rows.iter_mut().zip(rows.iter()) {
            if let Some(s) = seen.get_mut(r.index()) {
                if *s {
                    return Err(TaskError::Duplicate(r));
                }
                *s = true;
            }
            *slot = r;
        }
        // The rows past `dim` are never read; fill them with the unused ones
        // so that equal tasks compare equal.
        let mut unused = Task::FULL.rows.iter().filter(|r| !rows.contains(r));
        for slot in out.rows.iter_mut().skip(rows.len()) {
            if let Some(&r) = unused.next() {
                *slot = r;
            }
        }
        out.dim = u8::try_from(rows.len()).unwrap_or(6);
        Ok(out)
    }

    /// A planar task: an explicit list of rows from `[vx vy wz]`.
    ///
    /// # Errors
    /// As [`Task::try_new`], and [`TaskError::NotPlanar`].
    pub fn try_planar(rows: &[Row]) -> Result<Task, TaskError> {
        let t = Task::try_new(rows)?;
        t.check_planar()?;
        Ok(t)
    }

    /// `Ok` when every row is one a planar arm produces (`vx`, `vy`, `wz`).
    ///
    /// # Errors
    /// [`TaskError::NotPlanar`] with the first other row.
    pub fn check_planar(&self) -> Result<(), TaskError> {
        match self.rows().iter().find(|r| r.planar_index().is_none()) {
            Some(&r) => Err(TaskError::NotPlanar(r)),
            None => Ok(()),
        }
    }

    /// The number of rows `m`.
    pub const fn dim(&self) -> usize {
        self.dim as usize
    }

    /// The rows, in order.
    pub fn rows(&self) -> &[Row] {
        self.rows.get(..self.dim()).unwrap_or(&[])
    }

    /// `Ok` when an arm of `joints` joints can follow the task (`joints >= m`).
    ///
    /// # Errors
    /// [`TaskError::TooFewJoints`] naming the task and the count.
    pub fn check_joints(&self, joints: usize) -> Result<(), TaskError> {
        if joints < self.dim() {
            return Err(TaskError::TooFewJoints {
                task: *self,
                joints,
            });
        }
        Ok(())
    }

    /// `true` when an arm of `joints` joints is redundant for the task
    /// (`joints > m`): its measure is `det(D) sqrt(det(J*_t J*_t^T)) >= 0`.
    pub const fn is_redundant(&self, joints: usize) -> bool {
        joints > self.dim()
    }

    /// Checks a margin `s0` for an arm of `joints` joints following this
    /// task: the arm must be able to follow it, and a redundant arm, whose
    /// measure is never negative, can only be guarded by `S0 > 0`. Meant for
    /// the entry points that take both a margin and an arm (monitor set-up,
    /// planner); the margin's own checks stay in its constructor.
    ///
    /// # Errors
    /// [`TaskError::TooFewJoints`], [`TaskError::RedundantNeedsPositiveS0`]
    /// (also for a NaN `s0`).
    pub fn check_s0(&self, joints: usize, s0: f64) -> Result<(), TaskError> {
        self.check_joints(joints)?;
        if self.is_redundant(joints) && (s0.is_nan() || s0 <= 0.0) {
            return Err(TaskError::RedundantNeedsPositiveS0 {
                task: *self,
                joints,
                s0,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builds_validates_and_names_tasks() {
        let t = Task::try_new(&[Row::Vx, Row::Vy, Row::Vz]).unwrap();
        assert_eq!(t, Task::POSITION);
        assert_eq!(Task::try_new(&[]), Err(TaskError::Empty));
        assert_eq!(
            Task::try_new(&[Row::Vx, Row::Wz, Row::Vx]),
            Err(TaskError::Duplicate(Row::Vx))
        );
        assert_eq!(Task::try_new(&[Row::Vx; 7]), Err(TaskError::TooManyRows(7)));
        assert_eq!(
            Task::try_planar(&[Row::Vx, Row::Wx]),
            Err(TaskError::NotPlanar(Row::Wx))
        );
        assert_eq!(
            Task::try_planar(&[Row::Vx, Row::Vy, Row::Wz]),
            Ok(Task::PLANAR_POSE)
        );
        // Every named task equals the same rows given explicitly (the
        // unused tail is filled the same way).
        assert_eq!(
            Task::try_planar(&[Row::Vx, Row::Vy]),
            Ok(Task::PLANAR_POSITION)
        );
        assert_eq!(
            Task::try_new(&[Row::Vx, Row::Vy, Row::Vz, Row::Wx, Row::Wy, Row::Wz]),
            Ok(Task::FULL)
        );
        assert_eq!(Task::FULL.rows().len(), 6);
        assert!(Task::FULL.check_joints(5).is_err());
        assert!(Task::FULL.check_joints(6).is_ok());
        assert!(Task::FULL.check_s0(6, -1.0).is_ok());
        assert!(Task::FULL.check_s0(7, -1.0).is_err());
        assert!(Task::FULL.check_s0(7, f64::NAN).is_err());
        assert!(Task::FULL.check_s0(7, 1e-3).is_ok());
    }
}

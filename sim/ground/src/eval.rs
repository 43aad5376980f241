//! `dsguard eval`: the measures of a list of configurations, as JSON.
//!
//! Input (`--configs FILE.json`):
//!
//! ```json
//! {"configs": [{"q": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], "quat_wxyz": [1, 0, 0, 0]}]}
//! ```
//!
//! `q` (rad) has one angle per joint in chain order, each within ±1e4 rad
//! ([`dsguard_files::keys::JOINT_ANGLE_MAX_RAD`]); `quat_wxyz` is the base
//! attitude (unit, Hamilton, scalar first, base → inertial; docs/model.md §2).
//!
//! Output, one [`Record`] per configuration:
//!
//! | key | spatial (N = 6) | planar (N = 3) |
//! | --- | --- | --- |
//! | `S` | `det(D) det(J*)` | `D_zz det(J*p)` |
//! | `det_jstar` | `det J*` | `det J*p` |
//! | `jstar` | 6 x 6, rows `[vx vy vz wx wy wz]`, inertial frame | 3 x 3, rows `[vx vy wz]`, inertial frame |
//! | `D` | 3 x 3 (kg m², base frame) | `D_zz` (kg m²) |
//! | `Dq` | 3 x 6 (kg m²/rad, base frame) | z row, 3 values |
//! | `sigma_min` | smallest singular value of `J*` | of `J*p` |
//!
//! The linear rows of `jstar` are the velocity of the end-effector point.
//! Planar robots take base attitudes about z only; `jstar` is then rotated
//! by the base angle `theta0 = 2 atan2(z, w)`.

use std::fmt;
use std::path::Path;

use dsguard::frames::FrameError;
use dsguard::task::TaskError;
use dsguard::{Attitude, EvalError, Evaluation, PlanarEvaluation, PlanarModel, RobotModel, Task};
use serde::{Deserialize, Serialize};

use dsguard_files::urdf::{LoadedRobot, ModelVisitor};

/// Largest `|x|`, `|y|` of a planar robot's base quaternion.
pub const PLANAR_QUAT_TOL: f64 = 1e-9;

/// One configuration: joint angles (rad) and base attitude.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Joint angles (rad), chain order.
    pub q: Vec<f64>,
    /// Base attitude `[w, x, y, z]`.
    pub quat_wxyz: [f64; 4],
}

/// The configurations file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigFile {
    /// The configurations, evaluated in order.
    pub configs: Vec<RobotConfig>,
}

/// A matrix in the output: a scalar, a row, or rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Matrix {
    /// 1 x 1.
    Scalar(f64),
    /// One row.
    Row(Vec<f64>),
    /// Rows.
    Rows(Vec<Vec<f64>>),
}

/// The output of one configuration (keys as in the module table).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Joint angles (rad), echoed.
    pub q: Vec<f64>,
    /// Base attitude, echoed as normalised.
    pub quat_wxyz: [f64; 4],
    /// The singularity measure.
    #[serde(rename = "S")]
    pub s: f64,
    /// `det J*`.
    pub det_jstar: f64,
    /// `J*`, inertial frame, row by row.
    pub jstar: Vec<Vec<f64>>,
    /// `D` (base frame).
    #[serde(rename = "D")]
    pub d: Matrix,
    /// `Dq` (base frame).
    #[serde(rename = "Dq")]
    pub dq: Matrix,
    /// Smallest singular value of `J*`.
    pub sigma_min: f64,
}

/// Errors of the configurations file and of the evaluation.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum ConfigFileError {
    /// The file could not be read.
    Io {
        /// Path as given.
        path: String,
        /// The operating system's message.
        msg: String,
    },
    /// Not valid JSON of the expected shape.
    Json(String),
    /// The file has no configuration.
    Empty,
    /// Wrong number of joint angles.
    JointCount {
        /// 1-based configuration index.
        index: usize,
        /// Angles given.
        got: usize,
        /// Joints of the robot.
        want: usize,
    },
    /// A joint angle that is not finite or beyond
    /// [`dsguard_files::keys::JOINT_ANGLE_MAX_RAD`].
    JointAngle {
        /// 1-based configuration index.
        index: usize,
        /// What is wrong, naming the joint.
        msg: String,
    },
    /// A bad quaternion.
    Quaternion {
        /// 1-based configuration index.
        index: usize,
        /// What is wrong.
        err: FrameError,
    },
    /// A planar robot got a base attitude that is not a rotation about z.
    NotAboutZ {
        /// 1-based configuration index.
        index: usize,
    },
    /// The core could not evaluate the configuration (the core returns an
    /// error rather than a non-finite S, J*, D or Dq).
    Eval {
        /// 1-based configuration index.
        index: usize,
        /// Its joint angles (rad), as given.
        q: Vec<f64>,
        /// Its base attitude, as given.
        quat_wxyz: [f64; 4],
        /// The core's reason.
        err: EvalError,
    },
    /// The task does not fit the arm.
    Task(TaskError),
}

impl fmt::Display for ConfigFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigFileError::Io { path, msg } => write!(f, "cannot read '{path}': {msg}"),
            ConfigFileError::Json(m) => write!(f, "configurations file: {m}"),
            ConfigFileError::Empty => write!(f, "configurations file: \"configs\" is empty"),
            ConfigFileError::JointCount { index, got, want } => write!(
                f,
                "configuration {index}: \"q\" has {got} angles, the robot has {want} joints"
            ),
            ConfigFileError::JointAngle { index, msg } => {
                write!(f, "configuration {index}: {msg}")
            }
            ConfigFileError::Quaternion { index, err } => {
                write!(f, "configuration {index}: \"quat_wxyz\": {err}")
            }
            ConfigFileError::NotAboutZ { index } => write!(
                f,
                "configuration {index}: a planar robot's \"quat_wxyz\" must be a rotation about z (x = y = 0)"
            ),
            ConfigFileError::Eval {
                index,
                q,
                quat_wxyz,
                err,
            } => write!(
                f,
                "configuration {index} (q = {q:?} rad, quat_wxyz = {quat_wxyz:?}): evaluation failed: {err}"
            ),
            ConfigFileError::Task(e) => write!(f, "task: {e}"),
        }
    }
}

impl std::error::Error for ConfigFileError {}

/// Parses a configurations file's text.
///
/// # Errors
/// [`ConfigFileError::Json`], [`ConfigFileError::Empty`].
pub fn parse_configs(text: &str) -> Result<Vec<RobotConfig>, ConfigFileError> {
    let file: ConfigFile = serde_json::from_str(text)
        .map_err(|e| ConfigFileError::Json(dsguard_files::text::escape_controls(&e.to_string())))?;
    if file.configs.is_empty() {
        return Err(ConfigFileError::Empty);
    }
    Ok(file.configs)
}

/// Reads a configurations file.
///
/// # Errors
/// [`ConfigFileError::Io`] and those of [`parse_configs`].
pub fn read_configs(path: &Path) -> Result<Vec<RobotConfig>, ConfigFileError> {
    let shown = path.display().to_string();
    // Bounded: an endless or huge file (a device, a mistake) is an error,
    // not a hang or an allocation failure.
    let text = dsguard_files::text::read_text_file(path, MAX_CONFIGS_BYTES).map_err(|m| {
        let msg = m
            .strip_prefix(&format!("{shown}: "))
            .unwrap_or(&m)
            .to_owned();
        ConfigFileError::Io {
            path: shown.clone(),
            msg,
        }
    })?;
    parse_configs(&text)
}

/// Largest configurations file read (bytes).
pub const MAX_CONFIGS_BYTES: usize = 16 << 20;

fn rows<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

fn record_finite(r: &Record) -> bool {
    let matrix = |m: &Matrix| match m {
        Matrix::Scalar(v) => v.is_finite(),
        Matrix::Row(r) => r.iter().all(|v| v.is_finite()),
        Matrix::Rows(rs) => rs.iter().flatten().all(|v| v.is_finite()),
    };
    r.s.is_finite()
        && r.det_jstar.is_finite()
        && r.sigma_min.is_finite()
        && r.jstar.iter().flatten().all(|v| v.is_finite())
        && matrix(&r.d)
        && matrix(&r.dq)
}

/// Evaluates every configuration; stops at the first bad one. Any
/// supported size, with the robot's task: `S`, `det_jstar` and
/// `sigma_min` are the task's (`J*_t`; the redundant measure when the arm
/// has more joints than the task has rows), `jstar` the whole `J*`.
///
/// # Errors
/// [`ConfigFileError::JointCount`], [`ConfigFileError::JointAngle`],
/// [`ConfigFileError::Quaternion`],
/// [`ConfigFileError::NotAboutZ`], [`ConfigFileError::Eval`] naming the
/// configuration (1-based).
pub fn evaluate(
    robot: &LoadedRobot,
    configs: &[RobotConfig],
) -> Result<Vec<Record>, ConfigFileError> {
    robot.visit(Evaluate { configs })
}

/// The body of [`evaluate`] for one size.
struct Evaluate<'a> {
    configs: &'a [RobotConfig],
}

/// One configuration, checked: 1-based index, joint angles, attitude.
struct Checked<const N: usize> {
    index: usize,
    q: [f64; N],
    att: Attitude,
}

fn check_config<const N: usize>(i: usize, c: &RobotConfig) -> Result<Checked<N>, ConfigFileError> {
    let index = i + 1;
    let q = <[f64; N]>::try_from(c.q.as_slice()).map_err(|_| ConfigFileError::JointCount {
        index,
        got: c.q.len(),
        want: N,
    })?;
    dsguard_files::keys::joint_angles("\"q\"", &q)
        .map_err(|msg| ConfigFileError::JointAngle { index, msg })?;
    let att =
        Attitude::try_new(c.quat_wxyz).map_err(|err| ConfigFileError::Quaternion { index, err })?;
    Ok(Checked { index, q, att })
}

fn eval_error(index: usize, c: &RobotConfig) -> impl Fn(EvalError) -> ConfigFileError + '_ {
    move |err| ConfigFileError::Eval {
        index,
        q: c.q.clone(),
        quat_wxyz: c.quat_wxyz,
        err,
    }
}

/// Keeps a record whose every number is finite: the core's `Ok` already
/// means finite S, J*, D, Dq; the inertial rotation and sigma_min must not
/// spoil it either (JSON would print null).
fn finite_record(
    record: Record,
    err: impl Fn(EvalError) -> ConfigFileError,
) -> Result<Record, ConfigFileError> {
    if record_finite(&record) {
        Ok(record)
    } else {
        Err(err(EvalError::NonFiniteResult))
    }
}

impl ModelVisitor for Evaluate<'_> {
    type Output = Result<Vec<Record>, ConfigFileError>;

    fn spatial<const N: usize>(self, m: &RobotModel<N>, task: Task) -> Self::Output {
        let mut ev = Evaluation::<N>::with_task(task).map_err(ConfigFileError::Task)?;
        let mut out = Vec::with_capacity(self.configs.len());
        for (i, c) in self.configs.iter().enumerate() {
            let Checked { index, q, att } = check_config::<N>(i, c)?;
            let eval_err = eval_error(index, c);
            ev.update(m, &q).map_err(&eval_err)?;
            let ms = ev.measures();
            let sigma_min = if task.is_redundant(N) {
                ev.task_sigma_min().map_err(&eval_err)?
            } else {
                let sv = dsguard::linalg::singular_values(ev.jstar_task())
                    .ok_or(EvalError::NotConverged)
                    .map_err(&eval_err)?;
                sv.last().copied().unwrap_or(0.0)
            };
            let record = Record {
                q: c.q.clone(),
                quat_wxyz: att.wxyz(),
                s: ms.s,
                det_jstar: ms.det_jstar,
                jstar: rows(&ev.jstar_inertial(&att.rotation())),
                d: Matrix::Rows(rows(ev.d())),
                dq: Matrix::Rows(rows(ev.dq())),
                sigma_min,
            };
            out.push(finite_record(record, &eval_err)?);
        }
        Ok(out)
    }

    fn planar<const N: usize>(self, m: &PlanarModel<N>, task: Task) -> Self::Output {
        let mut ev = PlanarEvaluation::<N>::with_task(task).map_err(ConfigFileError::Task)?;
        let mut out = Vec::with_capacity(self.configs.len());
        for (i, c) in self.configs.iter().enumerate() {
            let Checked { index, q, att } = check_config::<N>(i, c)?;
            let [w, x, y, z] = att.wxyz();
            if x.abs() > PLANAR_QUAT_TOL || y.abs() > PLANAR_QUAT_TOL {
                return Err(ConfigFileError::NotAboutZ { index });
            }
            let theta0 = 2.0 * z.atan2(w);
            let eval_err = eval_error(index, c);
            ev.update(m, &q).map_err(&eval_err)?;
            let ms = ev.measures();
            let record = Record {
                q: c.q.clone(),
                quat_wxyz: att.wxyz(),
                s: ms.s,
                det_jstar: ms.det_jstar,
                jstar: rows(&ev.jstar_inertial(theta0)),
                d: Matrix::Scalar(ev.d_zz()),
                dq: Matrix::Row(ev.dq_z().iter().copied().collect()),
                sigma_min: ev.sigma_min().map_err(&eval_err)?,
            };
            out.push(finite_record(record, &eval_err)?);
        }
        Ok(out)
    }
}

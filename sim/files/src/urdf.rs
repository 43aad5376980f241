//! URDF robot files → the core's models ([`dsguard::RobotModel`],
//! [`dsguard::PlanarModel`]).
//!
//! # What is accepted
//!
//! * The root link (the one link that is no joint's child) is the base,
//!   body 0; its frame is the base frame in which the attitude quaternion is
//!   defined.
//! * Moving joints are `revolute` or `continuous` and form one serial chain:
//!   joint k moves body k, and no body carries more than one moving joint.
//!   `prismatic` joints and joints with `<mimic>` must be locked
//!   ([`LoadOptions::locks`]); `floating`, `planar` and `spherical` joints
//!   are rejected.
//! * A locked joint (revolute, continuous or prismatic) is a fixed joint at
//!   its transform for the lock value.
//! * A revolute joint without `<limit>` bounds is unlimited
//!   ([`Warning::Unlimited`]).
//! * The drive limits of a moving revolute or continuous joint,
//!   `<limit effort velocity>` (N m, rad/s), are read into
//!   [`RobotMeta::joint_drive`] in chain order ([`DriveLimits`]): 0 (the
//!   usual placeholder) or a missing attribute is "not given" (`None`;
//!   the tool that needs it warns, [`Warning::DriveLimitMissing`]). A
//!   negative, non-finite or implausibly large value
//!   ([`MAX_JOINT_VELOCITY`], [`MAX_JOINT_EFFORT`]) is an error naming the
//!   joint and the attribute ([`LoadError::BadDriveLimit`]), and so is
//!   text that is not a number, on any joint. Locked and prismatic joints
//!   are not read. URDF requires `velocity` on every `<limit>`; a
//!   `<limit>` without it is read as `velocity="0"`.
//! * `fixed` joints merge their child link into the parent's body. Fixed
//!   side branches (a camera on the base, a tool frame) are allowed.
//! * The link moved by a joint needs an `<inertial>` with a mass > 0 and a
//!   positive-definite inertia obeying the triangle inequality. Links on
//!   fixed joints, and the root link, may have no `<inertial>` (massless)
//!   or a point mass (all inertia entries zero); the base body (root plus
//!   its fixed links) must have a mass and a positive-definite inertia.
//! * The end-effector is the origin and frame of a link on the last moving
//!   body, by default the one leaf link of that body (typically a massless
//!   tool frame on a fixed joint).
//! * Planar or spatial ([`PlanarMode`]): with [`PlanarMode::Detect`] a
//!   chain whose joint count is in [`PLANAR_COUNTS`] and which the core's
//!   [`dsguard::PlanarModel`] accepts (every joint axis along the root
//!   link's z axis, every centre of mass and the end-effector in the plane
//!   of the base centre of mass) is planar; any other chain with a count in
//!   [`SPATIAL_COUNTS`] is spatial. [`PlanarMode::Force`] makes a chain
//!   that is not planar an error naming the part at fault; a planar arm
//!   drawn with its axes along another root axis is such a chain (turn the
//!   root link's frame instead).
//! * The task ([`LoadOptions::task`], parsed by [`parse_task`]) must not
//!   have more rows than the arm has joints ([`dsguard::Task::check_joints`]);
//!   a redundant task (fewer rows than joints) is accepted.
//!
//! # Conventions
//!
//! The URDF chain convention is the core's (`dsguard::model`): a joint's
//! `<origin xyz rpy>` is the joint frame in the parent link frame
//! (`Rj = Rz(yaw) Ry(pitch) Rx(roll)`), `<axis>` is in the joint frame, and
//! the child link frame is the joint frame rotated by `q` about the axis. An
//! `<inertial><origin xyz rpy>` places the centre of mass at `xyz` and gives
//! the inertia in the frame `rpy`; it is rotated into the link frame,
//! `I_link = R I R^T`.
//!
//! Merging a part (mass `m_i`, centre of mass `c_i`, inertia `I_i` about
//! `c_i`, all in the body frame) into a body uses the parallel-axis theorem:
//!
//! ```text
//! m = Σ m_i      c = Σ m_i c_i / m      I = Σ ( I_i + m_i (|d_i|² E - d_i d_iᵀ) ),  d_i = c_i - c
//! ```
//!
//! Axes must be unit vectors to [`AXIS_UNIT_TOL`]; they are normalised
//! ([`Warning::AxisNormalised`] beyond [`AXIS_SILENT_TOL`]).
//!
//! # Order of the checks
//!
//! Structural errors first (XML, names, tree, origins, axes, limits, locks,
//! masses, inertias), then the moving joints (branching, the count,
//! [`check_count`], prismatic or mimic joints left moving), then the
//! end-effector. Warnings are returned with the model
//! ([`LoadedRobot::warnings`]), never printed here.
//!
//! # Supported sizes
//!
//! [`Chain`] holds any number of joints and converts to `RobotModel<N>` for
//! any `N` ([`Chain::to_model`]). [`load_str`] / [`load_file`] produce one
//! monomorphised size per [`LoadedModel`] variant: spatial `N` in
//! [`SPATIAL_COUNTS`], planar `N` in [`PLANAR_COUNTS`]. A tool writes its
//! body once, generic over `const N`, as a [`ModelVisitor`], and
//! [`LoadedRobot::visit`] calls it with the loaded size and task.
//!
//! # Tasks
//!
//! [`parse_task`] reads the `--task` option and the `task` scenario key:
//! `full` (also `pose`), `position`, or a comma list of twist rows
//! (`vx,vy,vz,wx,wy,wz`). On a planar arm the named tasks mean the rows a
//! planar arm produces: `full` / `pose` is `[vx vy wz]`, `position` is
//! `[vx vy]` ([`planar_task`]); an explicit list is taken as written and
//! must hold only `vx`, `vy`, `wz`. No task given: `full`.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use dsguard::frames::{rot_axis_angle, rot_rpy, Mat3, Vec3};
use dsguard::model::{check_inertia, Fault, ModelError, Part};
use dsguard::task::{Row, TaskError};
use dsguard::{PlanarModel, RobotModel, Task};

use crate::text::escape_controls;
use crate::urdf_check::{check_attributes, strip_geometry, AttrFault};

/// Accepted `| |axis| - 1 |` for a joint axis: within it the axis is
/// normalised (with a [`Warning::AxisNormalised`] beyond
/// [`AXIS_SILENT_TOL`]); beyond it the file is rejected.
pub const AXIS_UNIT_TOL: f64 = 1e-3;

/// `| |axis| - 1 |` up to which an axis is normalised silently (rounding
/// of a unit vector written with 16 or more digits).
pub const AXIS_SILENT_TOL: f64 = 1e-9;

/// Spatial joint counts [`load_str`] turns into a model (one
/// [`LoadedModel`] variant each). Widening it means adding variants.
pub const SPATIAL_COUNTS: core::ops::RangeInclusive<usize> = 1..=7;

/// Planar joint counts [`load_str`] turns into a model.
pub const PLANAR_COUNTS: core::ops::RangeInclusive<usize> = 2..=4;

/// The robot files every tool takes (a literal, for `concat!` in help
/// texts): the one statement of the supported joint counts in the tools'
/// help ([`SPATIAL_COUNTS`], [`PLANAR_COUNTS`]).
#[macro_export]
macro_rules! robots_help {
    () => {
        "URDF serial chains of 1 to 7 revolute joints (spatial) or 2 to 4 joints \
         moving in the base xy plane (planar, detected)"
    };
}

/// The tasks every tool takes (a literal, for `concat!` in help texts).
#[macro_export]
macro_rules! tasks_help {
    () => {
        "full (default: [vx vy vz wx wy wz], planar [vx vy wz]), position ([vx vy vz], \
         planar [vx vy]) or a comma list of twist rows (vx,vy,vz,wx,wy,wz); an arm with \
         more joints than task rows is redundant (S >= 0, S0 must be > 0)"
    };
}

/// What `--help` says about the sizes and tasks (one home for the text).
pub const SIZES_HELP: &str = concat!(
    "Robots: ",
    robots_help!(),
    ". Tasks (--task): ",
    tasks_help!(),
    "."
);

/// Largest URDF text accepted (bytes): 4 MiB.
pub const MAX_URDF_BYTES: usize = 4 << 20;

/// Deepest element nesting accepted (`<robot>` is depth 1). URDF itself
/// needs 4 (`robot/link/inertial/origin`); the rest is room for extensions.
pub const MAX_URDF_DEPTH: usize = 32;

/// Most elements accepted in one file.
pub const MAX_URDF_ELEMENTS: usize = 100_000;

/// Largest `<limit velocity>` accepted on a moving joint (rad/s): above it
/// a value is refused as implausible (about 95,000 rpm).
pub const MAX_JOINT_VELOCITY: f64 = 1e4;

/// Largest `<limit effort>` accepted on a moving joint (N m).
pub const MAX_JOINT_EFFORT: f64 = 1e8;

/// One of the drive attributes of a joint's `<limit>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveAttr {
    /// `velocity`: the joint-rate limit (rad/s).
    Velocity,
    /// `effort`: the joint-torque limit (N m).
    Effort,
}

impl DriveAttr {
    /// The attribute's name in the file.
    pub fn name(self) -> &'static str {
        match self {
            DriveAttr::Velocity => "velocity",
            DriveAttr::Effort => "effort",
        }
    }

    /// The largest value accepted ([`MAX_JOINT_VELOCITY`],
    /// [`MAX_JOINT_EFFORT`]).
    pub fn max(self) -> f64 {
        match self {
            DriveAttr::Velocity => MAX_JOINT_VELOCITY,
            DriveAttr::Effort => MAX_JOINT_EFFORT,
        }
    }

    /// The unit of its values.
    pub fn unit(self) -> &'static str {
        match self {
            DriveAttr::Velocity => "rad/s",
            DriveAttr::Effort => "N m",
        }
    }
}

/// The drive limits of a moving joint, from `<limit effort velocity>`:
/// `None` where the file gives none (no `<limit>`, no attribute, or 0, the
/// usual placeholder for "unspecified").
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DriveLimits {
    /// Joint-rate limit (rad/s), `> 0` when given.
    pub velocity: Option<f64>,
    /// Joint-torque limit (N m), `> 0` when given.
    pub effort: Option<f64>,
}

impl DriveLimits {
    /// The value of `attr`.
    pub fn get(&self, attr: DriveAttr) -> Option<f64> {
        match attr {
            DriveAttr::Velocity => self.velocity,
            DriveAttr::Effort => self.effort,
        }
    }
}

/// Where to take the planar model from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PlanarMode {
    /// Planar when the chain has a count in [`PLANAR_COUNTS`] and is
    /// planar, spatial otherwise.
    #[default]
    Detect,
    /// Planar or an error saying why the file is not planar.
    Force,
}

/// Loader options.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// End-effector link name; `None`: the leaf link of the last body.
    pub ee_link: Option<String>,
    /// Planar detection or forcing.
    pub planar: PlanarMode,
    /// Moving joints held fixed at a value (`--lock JOINT=VALUE`).
    pub locks: Vec<Lock>,
    /// The task ([`parse_task`]). `None`: [`Task::FULL`] (spatial) /
    /// [`Task::PLANAR_POSE`] (planar).
    pub task: Option<Task>,
}

/// Parses a task (`--task`, scenario key `task`): `full` or `pose` (the
/// whole twist), `position`, or a comma list of rows `vx,vy,vz,wx,wy,wz`
/// in the order wanted (spaces allowed). On a planar arm the loader maps
/// the named tasks to their planar rows ([`planar_task`]).
///
/// # Errors
/// One line naming the text: an unknown row name, an empty, duplicated or
/// too long list.
pub fn parse_task(text: &str) -> Result<Task, String> {
    let shown = escape_controls(text);
    match text.trim() {
        "full" | "pose" => return Ok(Task::FULL),
        "position" => return Ok(Task::POSITION),
        _ => {}
    }
    let mut rows = Vec::new();
    for name in text.split(',') {
        let row = match name.trim() {
            "vx" => Row::Vx,
            "vy" => Row::Vy,
            "vz" => Row::Vz,
            "wx" => Row::Wx,
            "wy" => Row::Wy,
            "wz" => Row::Wz,
            other => {
                return Err(format!(
                    "task '{shown}': '{}' is not full, pose, position or a twist row (vx vy vz wx wy wz)",
                    escape_controls(other)
                ))
            }
        };
        rows.push(row);
    }
    Task::try_new(&rows).map_err(|e| format!("task '{shown}': {e}"))
}

/// The task a planar arm follows for `task`: [`Task::FULL`] becomes
/// [`Task::PLANAR_POSE`] and [`Task::POSITION`] becomes
/// [`Task::PLANAR_POSITION`] (a planar arm's `vz`, `wx`, `wy` are
/// identically zero); any other task must hold planar rows only.
///
/// # Errors
/// [`TaskError::NotPlanar`] naming the first other row.
pub fn planar_task(task: Task) -> Result<Task, TaskError> {
    let t = if task == Task::FULL {
        Task::PLANAR_POSE
    } else if task == Task::POSITION {
        Task::PLANAR_POSITION
    } else {
        task
    };
    t.check_planar()?;
    Ok(t)
}

/// A moving joint held fixed at a value (`--lock JOINT=VALUE`): the child
/// link is fixed to the parent at the joint transform with that angle (rad,
/// revolute and continuous) or offset (m, prismatic), and merged into the
/// parent's body like a link on a `fixed` joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Lock {
    /// The joint's name in the file.
    pub joint: String,
    /// Angle (rad) or offset (m).
    pub value: f64,
}

impl Lock {
    /// Parses `JOINT=VALUE` (the command-line form).
    ///
    /// # Errors
    /// One line naming the text: no `=`, an empty name, a value that is not
    /// a finite number.
    pub fn parse(text: &str) -> Result<Lock, String> {
        let shown = escape_controls(text);
        let (name, value) = text
            .split_once('=')
            .ok_or_else(|| format!("'{shown}': expected JOINT=VALUE"))?;
        let value = value
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("'{shown}': the value is not a number"))?;
        Lock::new(name.trim(), value).map_err(|e| format!("'{shown}': {e}"))
    }

    fn new(joint: &str, value: f64) -> Result<Lock, String> {
        if joint.is_empty() {
            return Err("the joint name is empty".to_owned());
        }
        if !value.is_finite() {
            return Err(format!("the value must be finite (got {value})"));
        }
        Ok(Lock {
            joint: joint.to_owned(),
            value,
        })
    }
}

impl std::str::FromStr for Lock {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Lock::parse(s)
    }
}

/// Reads the `lock` key of a scenario: a table `{ JOINT = VALUE, ... }` or
/// a list `["JOINT=VALUE", ...]`.
///
/// # Errors
/// One line starting with `lock`: another type, a value that is not a
/// finite number, a malformed entry.
pub fn locks_from_toml(v: &toml::Value) -> Result<Vec<Lock>, String> {
    let err = |e: String| format!("lock: {e}");
    match v {
        toml::Value::Table(t) => t
            .iter()
            .map(|(k, v)| {
                let x = v
                    .as_float()
                    .or_else(|| v.as_integer().map(|i| i as f64))
                    .ok_or_else(|| {
                        err(format!(
                            "'{}': the value must be a number (rad or m)",
                            escape_controls(k)
                        ))
                    })?;
                Lock::new(k, x).map_err(|e| err(format!("'{}': {e}", escape_controls(k))))
            })
            .collect(),
        toml::Value::Array(a) => a
            .iter()
            .map(|e| match e.as_str() {
                Some(s) => Lock::parse(s).map_err(err),
                None => Err(err("list entries are strings \"JOINT=VALUE\"".to_owned())),
            })
            .collect(),
        _ => Err(err(
            "a table { JOINT = VALUE } or a list [\"JOINT=VALUE\"]".to_owned()
        )),
    }
}

/// Something the loader accepted but changed or assumed; the model is
/// usable, the user should know. One line each ([`fmt::Display`]).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Warning {
    /// An axis within [`AXIS_UNIT_TOL`] of unit length was normalised.
    AxisNormalised {
        /// The joint.
        joint: String,
        /// The norm written in the file.
        norm: f64,
    },
    /// A revolute joint without `<limit>` (or without `lower` and `upper`)
    /// is taken as unlimited, like a continuous joint.
    Unlimited {
        /// The joint.
        joint: String,
    },
    /// A tool wanted the file's `<limit {attribute}>` for every moving
    /// joint (`s0 = "auto"` without the scenario's key) but these joints
    /// give none (0 or no attribute): the file's values of that attribute
    /// are not used.
    DriveLimitMissing {
        /// The attribute.
        attribute: DriveAttr,
        /// The moving joints without it, in chain order.
        joints: Vec<String>,
    },
    /// The base body (root link and its fixed links) is lighter than the
    /// arm; it is still taken as the spacecraft.
    LightBase {
        /// The root link.
        link: String,
        /// Base mass (kg).
        base: f64,
        /// Mass of bodies 1..N (kg).
        arm: f64,
    },
    /// Some `<origin>`s lie farther than [`FAR_OFFSET_M`] from their
    /// frames: no spacecraft arm is that long, so the file is likely written
    /// in other units than metres (millimetres); it is taken as written.
    /// One warning per file, naming the farthest.
    FarOffset {
        /// How many joint origins and centres of mass are that far.
        count: usize,
        /// The farthest (`joint 'j' <origin>`, `link 'l' <inertial><origin>`).
        element: String,
        /// Its distance from its frame (m as written).
        length: f64,
    },
}

/// Offsets longer than this (m) draw a [`Warning::FarOffset`]: a manipulator
/// on a spacecraft is metres long (the station's largest arm 17 m).
pub const FAR_OFFSET_M: f64 = 100.0;

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = match self {
            Warning::AxisNormalised { joint, norm } => format!(
                "joint '{joint}' <axis> has norm {norm}; normalised to a unit vector"
            ),
            Warning::Unlimited { joint } => format!(
                "revolute joint '{joint}' has no <limit> lower/upper; taken as unlimited"
            ),
            Warning::DriveLimitMissing { attribute, joints } => format!(
                "<limit {}> is not given (0 or missing) for {}; the file's {} limits are not used",
                attribute.name(),
                joint_list(joints),
                attribute.name()
            ),
            Warning::LightBase { link, base, arm } => format!(
                "the base (root link '{link}' and its fixed links, {base:.3} kg) is lighter than the arm ({arm:.3} kg); it is taken as the spacecraft"
            ),
            Warning::FarOffset {
                count,
                element,
                length,
            } => format!(
                "{count} offset{} more than {FAR_OFFSET_M} m from {}, the farthest {element} at {length:.4e} m: URDF lengths are metres (is the file in millimetres?); taken as written",
                if *count == 1 { "" } else { "s" },
                if *count == 1 { "its frame" } else { "their frames" },
            ),
        };
        f.write_str(&escape_controls(&text))
    }
}

/// `joint 'a'`, `joints 'a' and 'b'`, `joints 'a', 'b' and 'c'`.
pub fn joint_list(names: &[String]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("'{n}'")).collect();
    match q.split_last() {
        None => "no joint".to_owned(),
        Some((last, [])) => format!("joint {last}"),
        Some((last, rest)) => format!("joints {} and {last}", rest.join(", ")),
    }
}

/// A moving joint as the file has it, before the count check.
#[derive(Clone, Debug, PartialEq)]
pub struct MovingJoint {
    /// Its name.
    pub name: String,
    /// `revolute`, `continuous` or `prismatic`.
    pub kind: &'static str,
    /// Whether it has `<mimic>`.
    pub mimic: bool,
    /// Its `(lower, upper)` limit, when it has one.
    pub limits: Option<(f64, f64)>,
}

impl MovingJoint {
    /// Whether the model cannot take it as a moving joint: it must be locked.
    pub fn must_lock(&self) -> bool {
        self.kind == "prismatic" || self.mimic
    }

    /// A value to suggest for `--lock`: 0 when the limits allow it, else the
    /// lower limit.
    fn lock_hint(&self) -> String {
        let v = match self.limits {
            Some((lo, hi)) if !(lo..=hi).contains(&0.0) => lo,
            _ => 0.0,
        };
        format!("--lock {}={v}", self.name)
    }
}

/// The joint-count check: `moving` (all moving joints left after the locks,
/// in chain order) must number one of `supported`; the error lists them and
/// says what to lock.
///
/// # Errors
/// [`LoadError::JointCount`].
pub fn check_count(moving: &[MovingJoint], supported: &[usize]) -> Result<(), LoadError> {
    if supported.contains(&moving.len()) {
        return Ok(());
    }
    Err(LoadError::JointCount {
        found: moving.len(),
        supported: supported.to_vec(),
        joints: moving.to_vec(),
    })
}

/// Every joint count [`load_str`] accepts (spatial or planar), ascending.
pub fn all_counts() -> Vec<usize> {
    let mut all: Vec<usize> = SPATIAL_COUNTS.chain(PLANAR_COUNTS).collect();
    all.sort_unstable();
    all.dedup();
    all
}

/// The supported counts as text: runs of consecutive counts as `a to b`,
/// labelled when they are exactly the spatial or the planar set.
fn count_text(supported: &[usize]) -> String {
    let spatial: Vec<usize> = SPATIAL_COUNTS.collect();
    let planar: Vec<usize> = PLANAR_COUNTS.collect();
    let all = all_counts();
    let runs = |set: &[usize]| -> String {
        let mut parts: Vec<String> = Vec::new();
        let mut i = 0;
        while let Some(&a) = set.get(i) {
            let mut j = i;
            while set.get(j + 1) == Some(&(set[j] + 1)) {
                j += 1;
            }
            parts.push(if j == i {
                a.to_string()
            } else {
                format!("{a} to {}", set[j])
            });
            i = j + 1;
        }
        parts.join(" or ")
    };
    if supported == all.as_slice() {
        format!("{} (spatial) or {} (planar)", runs(&spatial), runs(&planar))
    } else if supported == planar.as_slice() {
        format!("{} (planar)", runs(&planar))
    } else {
        runs(supported)
    }
}

fn joint_count_text(found: usize, supported: &[usize], joints: &[MovingJoint]) -> String {
    let mut t = format!("the chain has {found} moving joints");
    if !joints.is_empty() {
        let list: Vec<String> = joints
            .iter()
            .map(|j| {
                let mimic = if j.mimic { ", mimic" } else { "" };
                format!("{} ({}{mimic})", j.name, j.kind)
            })
            .collect();
        t += &format!(" ({})", list.join(", "));
    }
    t += &format!("; expected {}", count_text(supported));
    let must: Vec<String> = joints
        .iter()
        .filter(|j| j.must_lock())
        .map(MovingJoint::lock_hint)
        .collect();
    if !must.is_empty() {
        t += &format!(
            "; prismatic and mimic joints cannot move in the model: {}",
            must.join(" ")
        );
    }
    let left = found.saturating_sub(must.len());
    if let Some(&target) = supported.iter().filter(|&&n| n > 0 && n <= left).max() {
        let extra = left - target;
        if extra > 0 {
            let which = if must.is_empty() {
                format!("lock {extra} of them")
            } else {
                format!("then lock {extra} more")
            };
            t += &format!("; {which} with --lock JOINT=VALUE to leave {target}");
        }
    }
    t
}

/// A URDF loading error; each names the element at fault.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be read.
    Io {
        /// Path as given.
        path: String,
        /// The operating system's message.
        msg: String,
    },
    /// Not well-formed URDF (urdf-rs's message).
    Parse(String),
    /// The text is longer than [`MAX_URDF_BYTES`].
    TooLarge {
        /// Its length (bytes; for a file, at least this).
        bytes: u64,
    },
    /// Elements nested deeper than [`MAX_URDF_DEPTH`].
    TooDeep {
        /// Line (1-based) of the first element too deep.
        line: usize,
    },
    /// More elements than [`MAX_URDF_ELEMENTS`].
    TooManyElements,
    /// The text is not XML the pre-check can follow (unterminated tag,
    /// comment or CDATA, a DOCTYPE, no root element, a second root).
    Malformed {
        /// Line (1-based) where the problem is.
        line: usize,
        /// What is wrong.
        what: &'static str,
    },
    /// The root element is not `<robot>`.
    RootNotRobot(String),
    /// The file has no `<link>`.
    NoLinks,
    /// Two links with the same name.
    DuplicateLink(String),
    /// Two joints with the same name.
    DuplicateJoint(String),
    /// A joint names a link that does not exist.
    UnknownLink {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints.
    TwoParents {
        /// The link.
        link: String,
        /// The first joint naming it as child.
        first: String,
        /// The second.
        second: String,
    },
    /// No link is free of a parent (the joints form a loop).
    NoRoot,
    /// More than one link has no parent (the file holds several trees).
    SeveralRoots {
        /// One root.
        first: String,
        /// Another.
        second: String,
    },
    /// A link cannot be reached from the root (it lies on a loop).
    Unreachable(String),
    /// A body carries two moving joints: the tree branches.
    Branching {
        /// A link of the body carrying them.
        link: String,
        /// The first moving joint.
        first: String,
        /// The second.
        second: String,
    },
    /// A joint of a type other than revolute, continuous or fixed.
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: &'static str,
    },
    /// A moving joint with `<mimic>`: the joints would not be independent.
    Mimic(String),
    /// A number of an element is NaN or infinite.
    NonFinite {
        /// The element, e.g. `joint 'j1' <origin>`.
        element: String,
    },
    /// An angle (an `<origin rpy>` or a lock value, rad) beyond
    /// ±[`crate::keys::JOINT_ANGLE_MAX_RAD`]: an `f64` that large does not
    /// hold the angle meant.
    HugeAngle {
        /// The element, e.g. `joint 'j1' <origin>` or `--lock j1`.
        element: String,
        /// The angle (rad).
        value: f64,
    },
    /// A joint axis that is zero or not a unit vector.
    AxisNotUnit {
        /// The joint.
        joint: String,
        /// The axis norm.
        norm: f64,
    },
    /// A revolute joint whose lower limit exceeds the upper one.
    BadLimit {
        /// The joint.
        joint: String,
        /// Lower limit (rad).
        lower: f64,
        /// Upper limit (rad).
        upper: f64,
    },
    /// A `<limit effort>` or `<limit velocity>` that is not a number (any
    /// joint), or on a moving joint one that is negative, not finite or
    /// above [`DriveAttr::max`].
    BadDriveLimit {
        /// The joint.
        joint: String,
        /// The attribute.
        attribute: DriveAttr,
        /// Its text in the file (at most 40 characters).
        text: String,
    },
    /// A number of a joint or link that urdf-rs would refuse without a
    /// name, a required attribute missing, or an element given twice
    /// ([`crate::urdf_check`]).
    Attribute(AttrFault),
    /// A moving link without `<inertial>`.
    MissingInertial(String),
    /// Neither the root link nor any link fixed to it has a mass.
    BaseWithoutMass(String),
    /// A mass <= 0 on a moving link, or < 0 anywhere.
    BadMass {
        /// The link.
        link: String,
        /// The mass (kg).
        mass: f64,
    },
    /// An inertia that is not positive definite or violates the triangle
    /// inequality.
    BadInertia {
        /// The link.
        link: String,
        /// What is wrong.
        fault: Fault,
    },
    /// `--ee` names a link that does not exist.
    UnknownEeLink(String),
    /// The end-effector link does not move with the last joint.
    EeNotOnLastBody {
        /// The link.
        link: String,
        /// The last moving joint.
        last_joint: String,
    },
    /// The last body has several leaf links; the end-effector must be named.
    AmbiguousEe(Vec<String>),
    /// A number of moving joints the loader cannot turn into a model.
    JointCount {
        /// Moving joints found.
        found: usize,
        /// The counts accepted.
        supported: Vec<usize>,
        /// The moving joints, in chain order (empty when not known).
        joints: Vec<MovingJoint>,
    },
    /// `--lock` names a joint that is not in the file.
    UnknownLockJoint(String),
    /// `--lock` names a joint that does not move (fixed) or cannot be held
    /// at one value (floating, planar).
    LockNotMoving {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: &'static str,
    },
    /// The same joint locked twice.
    DuplicateLock(String),
    /// A lock value outside the joint's `<limit>`.
    LockOutOfLimits {
        /// The joint.
        joint: String,
        /// The value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A planar model was asked for ([`PlanarMode::Force`]) but the file
    /// is not planar.
    NotPlanar {
        /// The element at fault.
        element: String,
        /// The core's reason.
        reason: ModelError,
    },
    /// The core rejected the assembled model.
    Model {
        /// The element at fault.
        element: String,
        /// The core's reason.
        reason: ModelError,
    },
    /// The task does not fit the arm: more rows than joints
    /// ([`TaskError::TooFewJoints`], naming the task and the count) or a
    /// row a planar arm cannot produce ([`TaskError::NotPlanar`]).
    Task(TaskError),
    /// The task has more rows than the joints of an arm with a planar
    /// joint count that was detected as spatial: the error says which part
    /// keeps it out of the plane (a planar arm would take the task as its
    /// planar rows).
    SpatialTask {
        /// The task's error ([`TaskError::TooFewJoints`]).
        task: TaskError,
        /// The element that is not planar.
        element: String,
        /// The core's planar check.
        reason: ModelError,
    },
}

impl fmt::Display for LoadError {
    /// One line: names taken from the file are written with their control
    /// characters (line breaks among them) escaped.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut text = String::new();
        self.write_raw(&mut text)?;
        f.write_str(&escape_controls(&text))
    }
}

impl LoadError {
    fn write_raw(&self, f: &mut impl fmt::Write) -> fmt::Result {
        self.write_document_fault(f)
            .or_else(|| self.write_tree_fault(f))
            .or_else(|| self.write_element_fault(f))
            .or_else(|| self.write_chain_fault(f))
            .or_else(|| self.write_lock_model_fault(f))
            // every variant has its group above; the derived form is a
            // readable last resort, never an empty message
            .unwrap_or_else(|| write!(f, "{self:?}"))
    }

    /// The file itself: unreadable, too large or deep, not XML, not a `<robot>`.
    fn write_document_fault(&self, f: &mut impl fmt::Write) -> Option<fmt::Result> {
        Some(match self {
            LoadError::Io { path, msg } => write!(f, "cannot read '{path}': {msg}"),
            LoadError::Parse(m) => write!(f, "not a valid URDF file: {}", one_line(m)),
            LoadError::TooLarge { bytes } => write!(
                f,
                "the file has {bytes} bytes; at most {MAX_URDF_BYTES} are accepted"
            ),
            LoadError::TooDeep { line } => write!(
                f,
                "line {line}: elements nested deeper than {MAX_URDF_DEPTH} levels"
            ),
            LoadError::TooManyElements => {
                write!(f, "more than {MAX_URDF_ELEMENTS} elements")
            }
            LoadError::Malformed { line, what } => {
                write!(f, "not a valid URDF file: line {line}: {what}")
            }
            LoadError::RootNotRobot(name) => {
                write!(f, "the root element is <{name}>; a URDF file has <robot>")
            }
            _ => return None,
        })
    }

    /// The link tree: missing, duplicated or unknown names, loops, several trees, branches.
    fn write_tree_fault(&self, f: &mut impl fmt::Write) -> Option<fmt::Result> {
        Some(match self {
                LoadError::NoLinks => write!(f, "the robot has no <link>"),
                LoadError::DuplicateLink(l) => write!(f, "link '{l}' is defined twice"),
                LoadError::DuplicateJoint(j) => write!(f, "joint '{j}' is defined twice"),
                LoadError::UnknownLink { joint, link } => {
                    write!(f, "joint '{joint}' refers to link '{link}', which is not defined")
                }
                LoadError::TwoParents {
                    link,
                    first,
                    second,
                } => write!(
                    f,
                    "link '{link}' is the child of two joints ('{first}' and '{second}')"
                ),
                LoadError::NoRoot => write!(
                    f,
                    "no root link: every link is some joint's child (the joints form a loop)"
                ),
                LoadError::SeveralRoots { first, second } => write!(
                    f,
                    "links '{first}' and '{second}' both have no parent joint: the file holds several trees"
                ),
                LoadError::Unreachable(l) => write!(
                    f,
                    "link '{l}' cannot be reached from the root (the joints form a loop)"
                ),
                LoadError::Branching {
                    link,
                    first,
                    second,
                } => write!(
                    f,
                    "branching tree: the body of link '{link}' carries two moving joints ('{first}' and '{second}'); only serial chains are supported (fix the joints of one branch with --lock JOINT=VALUE)"
                ),
            _ => return None,
        })
    }

    /// One joint or link: unsupported types, non-finite values, axes, limits, masses, inertias.
    fn write_element_fault(&self, f: &mut impl fmt::Write) -> Option<fmt::Result> {
        Some(match self {
                LoadError::UnsupportedJoint { joint, kind } if *kind == "prismatic" => write!(
                    f,
                    "joint '{joint}' is prismatic; only revolute and continuous joints can move in the model: fix it with --lock {joint}=VALUE (m)"
                ),
                LoadError::UnsupportedJoint { joint, kind } => write!(
                    f,
                    "joint '{joint}' is {kind}; only revolute, continuous and fixed joints are supported"
                ),
                LoadError::Mimic(j) => write!(
                    f,
                    "joint '{j}' has <mimic>; mimic joints are not supported: fix it with --lock {j}=VALUE"
                ),
                LoadError::NonFinite { element } => write!(f, "{element} has a NaN or infinite value"),
                LoadError::Attribute(fault) => write!(f, "{fault}"),
                LoadError::HugeAngle { element, value } => write!(
                    f,
                    "{element}: angle {value:e} rad is outside ±{:e} rad (an f64 that large does not hold the angle to 1e-12 rad; give it modulo 2 pi)",
                    crate::keys::JOINT_ANGLE_MAX_RAD
                ),
                LoadError::AxisNotUnit { joint, norm } => write!(
                    f,
                    "joint '{joint}' <axis> is not a unit vector (norm {norm}; accepted within {AXIS_UNIT_TOL:e})"
                ),
                LoadError::BadLimit {
                    joint,
                    lower,
                    upper,
                } => write!(
                    f,
                    "joint '{joint}' <limit> has lower {lower} > upper {upper}"
                ),
                LoadError::BadDriveLimit {
                    joint,
                    attribute,
                    text,
                } => write!(
                    f,
                    "joint '{joint}' <limit {}=\"{text}\">: expected a number from 0 to {:e} {} (0: no limit given)",
                    attribute.name(),
                    attribute.max(),
                    attribute.unit()
                ),
                LoadError::MissingInertial(l) => {
                    write!(f, "link '{l}' is moved by a joint but has no <inertial>")
                }
                LoadError::BaseWithoutMass(l) => write!(
                    f,
                    "the base (root link '{l}' and the links fixed to it) has no mass: give it an <inertial>"
                ),
                LoadError::BadMass { link, mass } => write!(
                    f,
                    "link '{link}' <mass> must be > 0 kg on a moving link, >= 0 kg otherwise (got {mass})"
                ),
                LoadError::BadInertia { link, fault } => {
                    write!(f, "link '{link}' <inertia>: {}", fault_text(fault))
                }
            _ => return None,
        })
    }

    /// The chosen chain: its end-effector link and its number of moving joints.
    fn write_chain_fault(&self, f: &mut impl fmt::Write) -> Option<fmt::Result> {
        Some(match self {
            LoadError::UnknownEeLink(l) => {
                write!(f, "end-effector link '{l}' is not defined in the file")
            }
            LoadError::EeNotOnLastBody { link, last_joint } => write!(
                f,
                "end-effector link '{link}' does not move with the last joint '{last_joint}'"
            ),
            LoadError::AmbiguousEe(c) => write!(
                f,
                "the last body ends in several links ({}); choose the end-effector with --ee LINK",
                c.join(", ")
            ),
            LoadError::JointCount {
                found,
                supported,
                joints,
            } => f.write_str(&joint_count_text(*found, supported, joints)),
            _ => return None,
        })
    }

    /// Locks, the core's model checks and the task.
    fn write_lock_model_fault(&self, f: &mut impl fmt::Write) -> Option<fmt::Result> {
        Some(match self {
                LoadError::UnknownLockJoint(j) => {
                    write!(f, "--lock {j}: the file has no joint '{j}'")
                }
                LoadError::LockNotMoving { joint, kind } => write!(
                    f,
                    "--lock {joint}: joint '{joint}' is {kind}; only revolute, continuous and prismatic joints can be locked"
                ),
                LoadError::DuplicateLock(j) => write!(f, "--lock {j}: joint '{j}' is locked twice"),
                LoadError::LockOutOfLimits {
                    joint,
                    value,
                    lower,
                    upper,
                } => write!(
                    f,
                    "--lock {joint}={value}: outside the joint's <limit> [{lower}, {upper}]"
                ),
                LoadError::NotPlanar { element, reason } => write!(
                    f,
                    "not a planar robot (--planar): {element}: {}",
                    model_fault_text(reason)
                ),
                LoadError::Model { element, reason } => {
                    write!(f, "{element}: {}", model_fault_text(reason))
                }
                LoadError::Task(e @ TaskError::TooFewJoints { joints, .. }) => write!(
                    f,
                    "{e}: choose a smaller task with --task ({})",
                    match joints {
                        0 | 1 => "one row, such as vx",
                        2 => "at most two rows, such as vx,vy; position on a planar arm",
                        _ => "position, or a list of rows",
                    }
                ),
                LoadError::Task(e) => write!(f, "task: {e}"),
                LoadError::SpatialTask {
                    task,
                    element,
                    reason,
                } => write!(
                    f,
                    "{task}: the arm is spatial, not planar, because {element}: {}; choose a smaller task with --task (position, or a list of rows)",
                    model_fault_text(reason)
                ),
            _ => return None,
        })
    }
}

impl std::error::Error for LoadError {}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The core's text for a fault, without its part prefix.
fn fault_text(fault: &Fault) -> String {
    let e = ModelError {
        part: Part::Model,
        fault: *fault,
    }
    .to_string();
    e.strip_prefix("model: ").map(str::to_owned).unwrap_or(e)
}

fn model_fault_text(e: &ModelError) -> String {
    fault_text(&e.fault)
}

/// A rigid body in raw numbers: mass (kg), centre of mass (m) and inertia
/// about it (kg m²), in the body frame.
pub type RawBody = (f64, Vec3, Mat3);
/// A joint in raw numbers: origin in the parent body frame (m), rotation
/// parent body → joint frame, unit axis in the joint frame.
pub type RawJoint = (Vec3, Mat3, Vec3);

/// The serial chain read from a file, any number of joints, in the core's
/// raw-parts form.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    /// Body 0.
    pub base: RawBody,
    /// Joints 1..N.
    pub joints: Vec<RawJoint>,
    /// Bodies 1..N.
    pub links: Vec<RawBody>,
    /// End-effector point (m) and frame in body N.
    pub ee: (Vec3, Mat3),
    /// Names for the error messages and the output.
    pub meta: RobotMeta,
    /// What the loader changed or assumed.
    pub warnings: Vec<Warning>,
}

/// Names and limits read from the file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct RobotMeta {
    /// `<robot name>`.
    pub name: String,
    /// Moving joints, 1..N in chain order.
    pub joint_names: Vec<String>,
    /// `(lower, upper)` (rad) for revolute joints, `None` for continuous
    /// joints and revolute joints without limits ([`Warning::Unlimited`]).
    pub joint_limits: Vec<Option<(f64, f64)>>,
    /// `<limit velocity effort>` of the moving joints 1..N in chain order
    /// (revolute and continuous joints; `None` where not given).
    pub joint_drive: Vec<DriveLimits>,
    /// For body 0..N, the links merged into it (the body's own link first).
    pub body_links: Vec<Vec<String>>,
    /// The end-effector link.
    pub ee_link: String,
}

impl RobotMeta {
    /// The file's `attr` limit of every moving joint, in chain order, or
    /// the joints that give none ([`Warning::DriveLimitMissing`]).
    ///
    /// # Errors
    /// The names of the joints without the limit (never empty).
    pub fn drive_limits(&self, attr: DriveAttr) -> Result<Vec<f64>, Vec<String>> {
        let missing: Vec<String> = self
            .joint_names
            .iter()
            .zip(&self.joint_drive)
            .filter(|(_, d)| d.get(attr).is_none())
            .map(|(n, _)| n.clone())
            .collect();
        if !missing.is_empty() || self.joint_drive.len() != self.joint_names.len() {
            return Err(if missing.is_empty() {
                self.joint_names.clone()
            } else {
                missing
            });
        }
        Ok(self
            .joint_drive
            .iter()
            .filter_map(|d| d.get(attr))
            .collect())
    }
}

/// One variant per supported size ([`SPATIAL_COUNTS`], [`PLANAR_COUNTS`]);
/// tools reach the model through [`LoadedRobot::visit`].
// A robot is loaded once per run; boxing the larger variants buys nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LoadedModel {
    /// Planar 2-joint arm (axes along base z).
    Planar2(PlanarModel<2>),
    /// Planar 3-joint arm.
    Planar3(PlanarModel<3>),
    /// Planar 4-joint arm.
    Planar4(PlanarModel<4>),
    /// Spatial 1-joint arm.
    Spatial1(RobotModel<1>),
    /// Spatial 2-joint arm.
    Spatial2(RobotModel<2>),
    /// Spatial 3-joint arm (not planar).
    Spatial3(RobotModel<3>),
    /// Spatial 4-joint arm.
    Spatial4(RobotModel<4>),
    /// Spatial 5-joint arm.
    Spatial5(RobotModel<5>),
    /// Spatial 6-joint arm.
    Spatial6(RobotModel<6>),
    /// Spatial 7-joint arm.
    Spatial7(RobotModel<7>),
}

impl fmt::Display for LoadedModel {
    /// `N-joint spatial` or `N-joint planar`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let kind = if self.is_planar() {
            "planar"
        } else {
            "spatial"
        };
        write!(f, "{}-joint {kind}", self.joint_count())
    }
}

/// One body per tool, generic over the size: [`LoadedRobot::visit`] calls
/// the method of the loaded kind with the model and the run's task.
pub trait ModelVisitor {
    /// What the tool returns.
    type Output;
    /// A planar arm of `N` joints.
    fn planar<const N: usize>(self, model: &PlanarModel<N>, task: Task) -> Self::Output;
    /// A spatial arm of `N` joints.
    fn spatial<const N: usize>(self, model: &RobotModel<N>, task: Task) -> Self::Output;
}

/// [`ModelVisitor`] for tools that integrate the system's state: the
/// state size `D` comes with `N` (stable Rust cannot write `N + 4`), set
/// here once per size. Spatial: `D = N + 4` (joints and the base
/// quaternion); planar: `D = N + 1` (joints and the base angle).
pub trait StateVisitor {
    /// What the tool returns.
    type Output;
    /// A planar arm of `N` joints, state size `D = N + 1`.
    fn planar<const N: usize, const D: usize>(
        self,
        model: &PlanarModel<N>,
        task: Task,
    ) -> Self::Output;
    /// A spatial arm of `N` joints, state size `D = N + 4`.
    fn spatial<const N: usize, const D: usize>(
        self,
        model: &RobotModel<N>,
        task: Task,
    ) -> Self::Output;
}

impl LoadedModel {
    /// Calls the state visitor's method for this size with `task`.
    pub fn visit_state<V: StateVisitor>(&self, task: Task, v: V) -> V::Output {
        match self {
            LoadedModel::Planar2(m) => v.planar::<2, 3>(m, task),
            LoadedModel::Planar3(m) => v.planar::<3, 4>(m, task),
            LoadedModel::Planar4(m) => v.planar::<4, 5>(m, task),
            LoadedModel::Spatial1(m) => v.spatial::<1, 5>(m, task),
            LoadedModel::Spatial2(m) => v.spatial::<2, 6>(m, task),
            LoadedModel::Spatial3(m) => v.spatial::<3, 7>(m, task),
            LoadedModel::Spatial4(m) => v.spatial::<4, 8>(m, task),
            LoadedModel::Spatial5(m) => v.spatial::<5, 9>(m, task),
            LoadedModel::Spatial6(m) => v.spatial::<6, 10>(m, task),
            LoadedModel::Spatial7(m) => v.spatial::<7, 11>(m, task),
        }
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        match self {
            LoadedModel::Planar2(_) => 2,
            LoadedModel::Planar3(_) => 3,
            LoadedModel::Planar4(_) => 4,
            LoadedModel::Spatial1(_) => 1,
            LoadedModel::Spatial2(_) => 2,
            LoadedModel::Spatial3(_) => 3,
            LoadedModel::Spatial4(_) => 4,
            LoadedModel::Spatial5(_) => 5,
            LoadedModel::Spatial6(_) => 6,
            LoadedModel::Spatial7(_) => 7,
        }
    }

    /// Whether the model is planar.
    pub fn is_planar(&self) -> bool {
        matches!(
            self,
            LoadedModel::Planar2(_) | LoadedModel::Planar3(_) | LoadedModel::Planar4(_)
        )
    }

    /// Calls the visitor's method for this size with `task`.
    pub fn visit<V: ModelVisitor>(&self, task: Task, v: V) -> V::Output {
        match self {
            LoadedModel::Planar2(m) => v.planar(m, task),
            LoadedModel::Planar3(m) => v.planar(m, task),
            LoadedModel::Planar4(m) => v.planar(m, task),
            LoadedModel::Spatial1(m) => v.spatial(m, task),
            LoadedModel::Spatial2(m) => v.spatial(m, task),
            LoadedModel::Spatial3(m) => v.spatial(m, task),
            LoadedModel::Spatial4(m) => v.spatial(m, task),
            LoadedModel::Spatial5(m) => v.spatial(m, task),
            LoadedModel::Spatial6(m) => v.spatial(m, task),
            LoadedModel::Spatial7(m) => v.spatial(m, task),
        }
    }
}

/// A loaded robot: model, task and names.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedRobot {
    /// The model.
    pub model: LoadedModel,
    /// Names and limits.
    pub meta: RobotMeta,
    /// What the loader changed or assumed (print one line each).
    pub warnings: Vec<Warning>,
    /// The run's task, checked against the joint count at load.
    task: Task,
}

impl LoadedRobot {
    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.model.joint_count()
    }

    /// The run's task (planar rows for a planar arm), checked against the
    /// joint count at load: never more rows than joints.
    pub fn task(&self) -> Task {
        self.task
    }

    /// Calls the visitor's method for the loaded size with the run's task.
    pub fn visit<V: ModelVisitor>(&self, v: V) -> V::Output {
        self.model.visit(self.task, v)
    }

    /// Calls the state visitor's method for the loaded size with the run's
    /// task.
    pub fn visit_state<V: StateVisitor>(&self, v: V) -> V::Output {
        self.model.visit_state(self.task, v)
    }
}

/// Reads and converts a URDF file.
///
/// # Errors
/// [`LoadError::Io`] and every error of [`load_str`].
pub fn load_file(path: &Path, opts: &LoadOptions) -> Result<LoadedRobot, LoadError> {
    let text = read_text(path)?;
    load_str(&text, opts)
}

/// Reads at most [`MAX_URDF_BYTES`] (+1, to tell a longer file) of UTF-8
/// text: a huge file or an endless one (a pipe, `/dev/zero`) is refused
/// after that many bytes.
///
/// # Errors
/// [`LoadError::Io`], [`LoadError::TooLarge`].
pub fn read_text(path: &Path) -> Result<String, LoadError> {
    use std::io::Read;
    let io = |e: std::io::Error| LoadError::Io {
        path: path.display().to_string(),
        msg: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(MAX_URDF_BYTES as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() > MAX_URDF_BYTES {
        return Err(LoadError::TooLarge {
            bytes: bytes.len() as u64,
        });
    }
    String::from_utf8(bytes).map_err(|e| LoadError::Io {
        path: path.display().to_string(),
        msg: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
    })
}

/// The bounded pre-check run before the XML parsers: one linear pass over
/// the text that refuses more than [`MAX_URDF_BYTES`], nesting deeper than
/// [`MAX_URDF_DEPTH`], more than [`MAX_URDF_ELEMENTS`] elements, a DOCTYPE
/// (entities), unterminated markup, and a root element other than
/// `<robot>`. Everything else (well-formedness in full) is the parsers'.
///
/// # Errors
/// [`LoadError::TooLarge`], [`LoadError::TooDeep`],
/// [`LoadError::TooManyElements`], [`LoadError::Malformed`],
/// [`LoadError::RootNotRobot`].
pub fn precheck(text: &str) -> Result<(), LoadError> {
    if text.len() > MAX_URDF_BYTES {
        return Err(LoadError::TooLarge {
            bytes: text.len() as u64,
        });
    }
    let b = text.as_bytes();
    let line_at = |i: usize| {
        b.get(..i)
            .map_or(0, |s| s.iter().filter(|&&c| c == b'\n').count())
            + 1
    };
    let find = |from: usize, pat: &[u8]| -> Option<usize> {
        b.get(from..)?
            .windows(pat.len())
            .position(|w| w == pat)
            .map(|p| from + p)
    };
    let malformed = |i: usize, what: &'static str| LoadError::Malformed {
        line: line_at(i),
        what,
    };
    let mut depth = 0usize;
    let mut elements = 0usize;
    let mut root_done = false;
    let mut i = 0usize;
    while let Some(off) = b.get(i..).and_then(|r| r.iter().position(|&c| c == b'<')) {
        let start = i + off;
        let rest = b.get(start..).unwrap_or_default();
        if rest.starts_with(b"<!--") {
            let end =
                find(start + 4, b"-->").ok_or_else(|| malformed(start, "unterminated comment"))?;
            i = end + 3;
        } else if rest.starts_with(b"<![CDATA[") {
            let end = find(start + 9, b"]]>")
                .ok_or_else(|| malformed(start, "unterminated CDATA section"))?;
            i = end + 3;
        } else if rest.starts_with(b"<!") {
            return Err(malformed(
                start,
                "a DOCTYPE or other declaration is not accepted in URDF",
            ));
        } else if rest.starts_with(b"<?") {
            let end = find(start + 2, b"?>")
                .ok_or_else(|| malformed(start, "unterminated processing instruction"))?;
            i = end + 2;
        } else {
            // A tag: its end is the first '>' outside quotes.
            let mut quote: Option<u8> = None;
            let mut end = None;
            for (k, &c) in rest.iter().enumerate().skip(1) {
                match (quote, c) {
                    (Some(q), c) if c == q => quote = None,
                    (Some(_), _) => {}
                    (None, b'"' | b'\'') => quote = Some(c),
                    (None, b'>') => {
                        end = Some(start + k);
                        break;
                    }
                    (None, b'<') => return Err(malformed(start, "'<' inside a tag")),
                    _ => {}
                }
            }
            let end = end.ok_or_else(|| malformed(start, "unterminated tag"))?;
            let tag = b.get(start + 1..end).unwrap_or_default();
            if tag.starts_with(b"/") {
                depth = depth
                    .checked_sub(1)
                    .ok_or_else(|| malformed(start, "a closing tag without its opening tag"))?;
                if depth == 0 {
                    root_done = true;
                }
            } else {
                if depth == 0 {
                    if root_done {
                        return Err(malformed(start, "a second root element"));
                    }
                    let name_len = tag
                        .iter()
                        .position(|c| c.is_ascii_whitespace() || *c == b'/')
                        .unwrap_or(tag.len());
                    let name = String::from_utf8_lossy(tag.get(..name_len).unwrap_or_default());
                    if name != "robot" {
                        let shown: String = name.chars().take(40).collect();
                        return Err(LoadError::RootNotRobot(shown));
                    }
                }
                elements += 1;
                if elements > MAX_URDF_ELEMENTS {
                    return Err(LoadError::TooManyElements);
                }
                if tag.ends_with(b"/") {
                    if depth == 0 {
                        root_done = true;
                    }
                } else {
                    depth += 1;
                    if depth > MAX_URDF_DEPTH {
                        return Err(LoadError::TooDeep {
                            line: line_at(start),
                        });
                    }
                }
            }
            i = end + 1;
        }
    }
    if elements == 0 {
        return Err(malformed(text.len(), "no root element"));
    }
    Ok(())
}

/// Converts URDF text into a model of one of the supported sizes
/// ([`SPATIAL_COUNTS`], [`PLANAR_COUNTS`]) and checks the task against it.
///
/// # Errors
/// Every [`LoadError`] but `Io`; see the module docs for what is accepted.
pub fn load_str(text: &str, opts: &LoadOptions) -> Result<LoadedRobot, LoadError> {
    let supported: Vec<usize> = match opts.planar {
        PlanarMode::Detect => all_counts(),
        PlanarMode::Force => PLANAR_COUNTS.collect(),
    };
    let chain = read_chain(text, opts, Some(&supported))?;
    let model = chain.to_loaded(opts.planar)?;
    let wanted = opts.task.unwrap_or(Task::FULL);
    let task = if model.is_planar() {
        planar_task(wanted).map_err(LoadError::Task)?
    } else {
        wanted
    };
    task.check_joints(model.joint_count()).map_err(|e| {
        // A planar count detected as spatial: say what keeps it out of the plane.
        let planar_count = PLANAR_COUNTS.contains(&model.joint_count());
        match (model.is_planar() || !planar_count, opts.planar) {
            (false, PlanarMode::Detect) => match chain.to_loaded(PlanarMode::Force) {
                Err(LoadError::NotPlanar { element, reason }) => LoadError::SpatialTask {
                    task: e,
                    element,
                    reason,
                },
                _ => LoadError::Task(e),
            },
            _ => LoadError::Task(e),
        }
    })?;
    Ok(LoadedRobot {
        model,
        meta: chain.meta,
        warnings: chain.warnings,
        task,
    })
}

impl Chain {
    /// The model of the chain's size: planar when its count is in
    /// [`PLANAR_COUNTS`] and the core's planar checks pass (or an error
    /// with [`PlanarMode::Force`]), spatial otherwise.
    ///
    /// # Errors
    /// [`LoadError::JointCount`] for a count outside the supported sets,
    /// [`LoadError::NotPlanar`] (forced planar only), [`LoadError::Model`].
    pub fn to_loaded(&self, mode: PlanarMode) -> Result<LoadedModel, LoadError> {
        let n = self.joints.len();
        if PLANAR_COUNTS.contains(&n) {
            let planar = match n {
                2 => self.to_planar::<2>().map(|r| r.map(LoadedModel::Planar2)),
                3 => self.to_planar::<3>().map(|r| r.map(LoadedModel::Planar3)),
                _ => self.to_planar::<4>().map(|r| r.map(LoadedModel::Planar4)),
            }?;
            match (planar, mode) {
                (Ok(m), _) => return Ok(m),
                (Err(e), PlanarMode::Force) => return Err(e),
                (Err(_), PlanarMode::Detect) => {}
            }
        } else if mode == PlanarMode::Force {
            return Err(LoadError::JointCount {
                found: n,
                supported: PLANAR_COUNTS.collect(),
                joints: Vec::new(),
            });
        }
        Ok(match n {
            1 => LoadedModel::Spatial1(self.to_model()?),
            2 => LoadedModel::Spatial2(self.to_model()?),
            3 => LoadedModel::Spatial3(self.to_model()?),
            4 => LoadedModel::Spatial4(self.to_model()?),
            5 => LoadedModel::Spatial5(self.to_model()?),
            6 => LoadedModel::Spatial6(self.to_model()?),
            7 => LoadedModel::Spatial7(self.to_model()?),
            _ => {
                return Err(LoadError::JointCount {
                    found: n,
                    supported: all_counts(),
                    joints: Vec::new(),
                })
            }
        })
    }

    /// The planar model with `N` joints: the outer `Err` is a model the
    /// core rejects as a spatial one too, the inner one the planar checks.
    fn to_planar<const N: usize>(&self) -> Result<Result<PlanarModel<N>, LoadError>, LoadError> {
        let m = self.to_model::<N>()?;
        Ok(
            PlanarModel::try_new(m).map_err(|reason| LoadError::NotPlanar {
                element: self.element(reason.part),
                reason,
            }),
        )
    }

    /// Builds the core model with `N` joints.
    ///
    /// # Errors
    /// [`LoadError::JointCount`] when the chain does not have `N` joints,
    /// [`LoadError::Model`] when the core rejects a part (named by link or
    /// joint).
    pub fn to_model<const N: usize>(&self) -> Result<RobotModel<N>, LoadError> {
        let count = |found: usize| LoadError::JointCount {
            found,
            supported: vec![N],
            joints: Vec::new(),
        };
        let joints: [RawJoint; N] = self
            .joints
            .clone()
            .try_into()
            .map_err(|_| count(self.joints.len()))?;
        let links: [RawBody; N] = self
            .links
            .clone()
            .try_into()
            .map_err(|_| count(self.links.len()))?;
        RobotModel::try_from_parts(self.base, joints, links, self.ee).map_err(|reason| {
            LoadError::Model {
                element: self.element(reason.part),
                reason,
            }
        })
    }

    /// The file's name for a part of the core model.
    pub fn element(&self, part: Part) -> String {
        let body = |k: usize| {
            self.meta
                .body_links
                .get(k)
                .and_then(|v| v.first())
                .cloned()
                .unwrap_or_else(|| format!("#{k}"))
        };
        match part {
            Part::Base => format!("link '{}' (base)", body(0)),
            Part::Link(k) => {
                let k = usize::from(k);
                let merged = self.meta.body_links.get(k).map_or(0, |v| v.len());
                if merged > 1 {
                    format!("link '{}' (with its fixed links)", body(k))
                } else {
                    format!("link '{}'", body(k))
                }
            }
            Part::Joint(k) => {
                let name = usize::from(k)
                    .checked_sub(1)
                    .and_then(|i| self.meta.joint_names.get(i))
                    .cloned()
                    .unwrap_or_else(|| format!("#{k}"));
                format!("joint '{name}'")
            }
            Part::EndEffector => format!("end-effector link '{}'", self.meta.ee_link),
            Part::Model => "model".to_owned(),
        }
    }
}

/// A pose `(R, t)`: rotation and translation of a frame in its body frame.
#[derive(Clone, Copy, Debug)]
struct Pose {
    r: Mat3,
    t: Vec3,
}

impl Pose {
    const IDENTITY: Pose = Pose {
        r: Mat3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        t: Vec3::new(0.0, 0.0, 0.0),
    };
    fn then(&self, r: &Mat3, t: &Vec3) -> Pose {
        Pose {
            r: self.r * r,
            t: self.t + self.r * t,
        }
    }
}

fn finite3(v: &[f64; 3], element: impl FnOnce() -> String) -> Result<Vec3, LoadError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(Vec3::new(v[0], v[1], v[2]))
    } else {
        Err(LoadError::NonFinite { element: element() })
    }
}

fn origin_of(
    pose: &urdf_rs::Pose,
    element: &dyn Fn() -> String,
) -> Result<(Mat3, Vec3), LoadError> {
    let xyz = finite3(&pose.xyz.0, element)?;
    let rpy = finite3(&pose.rpy.0, element)?;
    if let Some(&value) = pose
        .rpy
        .0
        .iter()
        .find(|a| a.abs() > crate::keys::JOINT_ANGLE_MAX_RAD)
    {
        return Err(LoadError::HugeAngle {
            element: element(),
            value,
        });
    }
    Ok((rot_rpy(rpy.x, rpy.y, rpy.z), xyz))
}

/// What urdf-rs does not tell: which links have an `<inertial>` (it
/// defaults a missing one to zero mass), which joints give a `<limit>`
/// with `lower` or `upper` (it defaults both to 0), and the text of each
/// joint's `<limit effort velocity>` (absent when not written).
struct XmlFacts {
    with_inertial: Vec<String>,
    with_bounds: Vec<String>,
    drive_text: HashMap<String, DriveText>,
}

/// The `<limit>` drive attributes of one joint as written.
#[derive(Default)]
struct DriveText {
    velocity: Option<String>,
    effort: Option<String>,
}

impl DriveText {
    fn get(&self, attr: DriveAttr) -> Option<&str> {
        match attr {
            DriveAttr::Velocity => self.velocity.as_deref(),
            DriveAttr::Effort => self.effort.as_deref(),
        }
    }
}

/// The facts of the text, and the text urdf-rs is to read: `None` for the
/// text itself, or the text without its geometry ([`strip_geometry`]) and
/// with `velocity="0"` added to every `<limit>` without one (urdf-rs
/// requires the attribute; a missing one means "not given", like 0). The
/// numbers urdf-rs reads are checked first, by name ([`check_attributes`]). A drive attribute that is not a number is an error
/// naming the joint, whether the joint moves or not (urdf-rs would refuse
/// it without a name).
fn xml_facts(text: &str) -> Result<(XmlFacts, Option<String>), LoadError> {
    let mut root: xml::Element = text
        .parse()
        .map_err(|e: xml::BuilderError| LoadError::Parse(e.to_string()))?;
    let name = |e: &xml::Element| e.get_attribute("name", None).map(str::to_owned);
    let mut drive_text = HashMap::new();
    for j in root.get_children("joint", None) {
        let (Some(joint), Some(limit)) = (name(j), j.get_child("limit", None)) else {
            continue;
        };
        let attr = |a: DriveAttr| limit.get_attribute(a.name(), None).map(str::to_owned);
        let t = DriveText {
            velocity: attr(DriveAttr::Velocity),
            effort: attr(DriveAttr::Effort),
        };
        for a in [DriveAttr::Velocity, DriveAttr::Effort] {
            if let Some(v) = t.get(a) {
                if v.trim().parse::<f64>().is_err() {
                    return Err(bad_drive(&joint, a, v));
                }
            }
        }
        drive_text.entry(joint).or_insert(t);
    }
    check_attributes(&root).map_err(LoadError::Attribute)?;
    let facts = XmlFacts {
        with_inertial: root
            .get_children("link", None)
            .filter(|l| l.get_child("inertial", None).is_some())
            .filter_map(name)
            .collect(),
        with_bounds: root
            .get_children("joint", None)
            .filter(|j| {
                j.get_child("limit", None).is_some_and(|l| {
                    l.get_attribute("lower", None).is_some()
                        || l.get_attribute("upper", None).is_some()
                })
            })
            .filter_map(name)
            .collect(),
        drive_text,
    };
    let mut patched = strip_geometry(&mut root);
    for node in &mut root.children {
        let xml::Xml::ElementNode(j) = node else {
            continue;
        };
        if j.name != "joint" {
            continue;
        }
        // urdf-rs reads the first <limit> of a joint.
        let first_limit = j.children.iter_mut().find_map(|c| match c {
            xml::Xml::ElementNode(l) if l.name == "limit" => Some(l),
            _ => None,
        });
        if let Some(l) = first_limit {
            if l.get_attribute("velocity", None).is_none() {
                l.set_attribute("velocity".to_owned(), None, "0".to_owned());
                patched = true;
            }
        }
    }
    Ok((facts, patched.then(|| root.to_string())))
}

/// [`LoadError::BadDriveLimit`] with the text cut to 40 characters.
fn bad_drive(joint: &str, attribute: DriveAttr, text: &str) -> LoadError {
    LoadError::BadDriveLimit {
        joint: joint.to_owned(),
        attribute,
        text: text.chars().take(40).collect(),
    }
}

/// Which body a link belongs to and where its frame is in that body.
#[derive(Clone, Copy, Debug)]
struct Placement {
    body: usize,
    pose: Pose,
}

/// Reads the serial chain of a URDF text (any number of joints).
///
/// `ee_link`: the end-effector link, `None` for the leaf of the last body.
///
/// # Errors
/// Every [`LoadError`] but `Io`, `JointCount`, `NotPlanar`, `Model`, `SpatialTask`.
pub fn chain_from_str(text: &str, ee_link: Option<&str>) -> Result<Chain, LoadError> {
    let opts = LoadOptions {
        ee_link: ee_link.map(str::to_owned),
        ..LoadOptions::default()
    };
    read_chain(text, &opts, None)
}

/// Reads the serial chain of a URDF text with the locks and end-effector of
/// `opts` (any number of joints).
///
/// # Errors
/// Every [`LoadError`] but `Io`, `JointCount`, `NotPlanar`, `Model`, `SpatialTask`.
pub fn chain_with(text: &str, opts: &LoadOptions) -> Result<Chain, LoadError> {
    read_chain(text, opts, None)
}

/// The loader. Structural errors of the file come first (XML, names, tree
/// shape, joint origins and axes, limits, locks, masses and inertias), then
/// the moving joints (branching, the count against `supported` when given,
/// prismatic and mimic joints left unlocked), then the end-effector. Each
/// step is a function of its own, in this order.
fn read_chain(
    text: &str,
    opts: &LoadOptions,
    supported: Option<&[usize]>,
) -> Result<Chain, LoadError> {
    precheck(text)?;
    let (facts, urdf_text) = xml_facts(text)?;
    let robot = urdf_rs::read_from_string(urdf_text.as_deref().unwrap_or(text))
        .map_err(|e| LoadError::Parse(e.to_string()))?;
    if robot.links.is_empty() {
        return Err(LoadError::NoLinks);
    }
    let mut warnings = Vec::new();
    let tree = Tree::of(&robot)?;
    let lock_of = lock_values(&tree, &opts.locks)?;
    let walk = walk_tree(&tree, &facts, &lock_of, &mut warnings)?;
    let parts = mass_parts(&tree, &facts, &walk)?;
    let serial = serial_chain(&tree, &walk)?;
    if let Some(supported) = supported {
        check_count(&serial.moving, supported)?;
    }
    check_left_moving(&serial.moving)?;
    let bodies = chain_bodies(&tree, &walk, &serial, &parts, &mut warnings);
    far_offsets(&robot, &mut warnings);
    let (ee_index, ee_pose) = end_effector(&tree, opts, &walk, &serial)?;
    Ok(assemble(
        &tree, &walk, &serial, bodies, ee_index, ee_pose, warnings,
    ))
}

/// One [`Warning::FarOffset`] when joint origins or centres of mass lie
/// farther than [`FAR_OFFSET_M`] from their frames (the first farthest in
/// file order is named).
fn far_offsets(robot: &urdf_rs::Robot, warnings: &mut Vec<Warning>) {
    let length = |p: &urdf_rs::Pose| p.xyz.0.iter().map(|v| v * v).sum::<f64>().sqrt();
    let joints = robot
        .joints
        .iter()
        .map(|j| (length(&j.origin), format!("joint '{}' <origin>", j.name)));
    let links = robot.links.iter().map(|l| {
        let element = format!("link '{}' <inertial><origin>", l.name);
        (length(&l.inertial.origin), element)
    });
    let far: Vec<(f64, String)> = joints
        .chain(links)
        .filter(|(d, _)| *d > FAR_OFFSET_M)
        .collect();
    let farthest = far
        .iter()
        .fold(None::<&(f64, String)>, |best, x| match best {
            Some(b) if b.0 >= x.0 => Some(b),
            _ => Some(x),
        });
    if let Some((length, element)) = farthest {
        warnings.push(Warning::FarOffset {
            count: far.len(),
            element: element.clone(),
            length: *length,
        });
    }
}

/// The file's tree: links and joints by name, each link's child joints,
/// the root link.
struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    link_index: HashMap<&'a str, usize>,
    joint_index: HashMap<&'a str, usize>,
    children: Vec<Vec<usize>>,
    root: usize,
}

impl<'a> Tree<'a> {
    /// Names, uniqueness, parents, the one root.
    fn of(robot: &'a urdf_rs::Robot) -> Result<Tree<'a>, LoadError> {
        let mut link_index: HashMap<&str, usize> = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.as_str(), i).is_some() {
                return Err(LoadError::DuplicateLink(l.name.clone()));
            }
        }
        let mut joint_index: HashMap<&str, usize> = HashMap::new();
        let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            if joint_index.insert(j.name.as_str(), ji).is_some() {
                return Err(LoadError::DuplicateJoint(j.name.clone()));
            }
            let find = |name: &str| {
                link_index
                    .get(name)
                    .copied()
                    .ok_or_else(|| LoadError::UnknownLink {
                        joint: j.name.clone(),
                        link: name.to_owned(),
                    })
            };
            let p = find(&j.parent.link)?;
            let c = find(&j.child.link)?;
            if let Some(prev) = parent_joint[c] {
                return Err(LoadError::TwoParents {
                    link: j.child.link.clone(),
                    first: robot.joints[prev].name.clone(),
                    second: j.name.clone(),
                });
            }
            parent_joint[c] = Some(ji);
            children[p].push(ji);
        }
        let mut roots = (0..robot.links.len()).filter(|&i| parent_joint[i].is_none());
        let root = roots.next().ok_or(LoadError::NoRoot)?;
        if let Some(other) = roots.next() {
            return Err(LoadError::SeveralRoots {
                first: robot.links[root].name.clone(),
                second: robot.links[other].name.clone(),
            });
        }

        Ok(Tree {
            robot,
            link_index,
            joint_index,
            children,
            root,
        })
    }
}

/// The lock value of each joint (index into the file's joints): known,
/// movable joints, each once.
fn lock_values(tree: &Tree<'_>, locks: &[Lock]) -> Result<Vec<Option<f64>>, LoadError> {
    let (robot, joint_index) = (tree.robot, &tree.joint_index);
    let mut lock_of: Vec<Option<f64>> = vec![None; robot.joints.len()];
    for lock in locks {
        let ji = joint_index
            .get(lock.joint.as_str())
            .copied()
            .ok_or_else(|| LoadError::UnknownLockJoint(lock.joint.clone()))?;
        use urdf_rs::JointType as T;
        let kind = match robot.joints[ji].joint_type {
            T::Revolute | T::Continuous | T::Prismatic => None,
            T::Fixed => Some("fixed"),
            T::Floating => Some("floating"),
            T::Planar => Some("planar"),
            T::Spherical => Some("spherical"),
        };
        if let Some(kind) = kind {
            return Err(LoadError::LockNotMoving {
                joint: lock.joint.clone(),
                kind,
            });
        }
        if !lock.value.is_finite() {
            return Err(LoadError::NonFinite {
                element: format!("--lock {}", lock.joint),
            });
        }
        let turns = robot.joints[ji].joint_type != T::Prismatic;
        if turns && lock.value.abs() > crate::keys::JOINT_ANGLE_MAX_RAD {
            return Err(LoadError::HugeAngle {
                element: format!("--lock {}", lock.joint),
                value: lock.value,
            });
        }
        if lock_of[ji].replace(lock.value).is_some() {
            return Err(LoadError::DuplicateLock(lock.joint.clone()));
        }
    }

    Ok(lock_of)
}

/// Every link placed in its body, the moving joints collected.
struct Walk {
    placement: Vec<Option<Placement>>,
    /// For each body: the moving joints leaving it (indices into the joints).
    moving_from_body: Vec<Vec<usize>>,
    raw_joints: Vec<Option<RawJoint>>,
    body_links: Vec<Vec<String>>,
    limits: Vec<Option<(f64, f64)>>,
    /// For each joint: its drive limits (moving revolute and continuous
    /// joints; default elsewhere).
    drive: Vec<DriveLimits>,
}

/// Walks the tree from the root, with the joints' origins, axes, limits
/// and locks: every link placed in its body, the moving joints collected.
/// A body may carry several moving joints here (a branching tree, or a
/// gripper's fingers); that is reported once every structural check has
/// passed.
fn walk_tree(
    tree: &Tree<'_>,
    facts: &XmlFacts,
    lock_of: &[Option<f64>],
    warnings: &mut Vec<Warning>,
) -> Result<Walk, LoadError> {
    let mut walk = Walk::at_root(tree);
    let mut stack = vec![tree.root];
    while let Some(li) = stack.pop() {
        let Some(here) = walk.placement[li] else {
            continue;
        };
        for &ji in &tree.children[li] {
            let j = &tree.robot.joints[ji];
            let ci = child_link(tree, j)?;
            let el = || format!("joint '{}' <origin>", j.name);
            let (r, t) = origin_of(&j.origin, &el)?;
            let joint_pose = here.pose.then(&r, &t);
            let step = joint_step(j, joint_pose, facts, lock_of[ji], warnings)?;
            walk.limits[ji] = step.limits;
            walk.drive[ji] = step.drive;
            walk.place(here.body, ji, ci, &j.child.link, step.child);
            stack.push(ci);
        }
    }
    if let Some(i) = walk.placement.iter().position(Option::is_none) {
        return Err(LoadError::Unreachable(tree.robot.links[i].name.clone()));
    }
    Ok(walk)
}

impl Walk {
    /// The root link alone, at the origin of body 0.
    fn at_root(tree: &Tree<'_>) -> Self {
        let robot = tree.robot;
        let mut placement: Vec<Option<Placement>> = vec![None; robot.links.len()];
        placement[tree.root] = Some(Placement {
            body: 0,
            pose: Pose::IDENTITY,
        });
        Walk {
            placement,
            moving_from_body: vec![Vec::new()],
            raw_joints: vec![None],
            body_links: vec![vec![robot.links[tree.root].name.clone()]],
            limits: vec![None; robot.joints.len()],
            drive: vec![DriveLimits::default(); robot.joints.len()],
        }
    }

    /// Places link `ci` (named `link`), the child of joint `ji` on body
    /// `parent`: rigidly in `parent`, or at the origin of a new body that
    /// the joint moves.
    fn place(&mut self, parent: usize, ji: usize, ci: usize, link: &str, child: Child) {
        let place = match child {
            Child::Rigid(pose) => {
                self.body_links[parent].push(link.to_string());
                Placement { body: parent, pose }
            }
            Child::Moved { joint_pose, axis } => {
                self.moving_from_body[parent].push(ji);
                let body = self.moving_from_body.len();
                self.moving_from_body.push(Vec::new());
                self.raw_joints
                    .push(Some((joint_pose.t, joint_pose.r, axis)));
                self.body_links.push(vec![link.to_string()]);
                Placement {
                    body,
                    pose: Pose::IDENTITY,
                }
            }
        };
        self.placement[ci] = Some(place);
    }
}

/// Where a joint puts its child link, in the frame of the parent's body.
enum Child {
    /// Rigidly in the parent's body (a fixed or a locked joint), at this pose.
    Rigid(Pose),
    /// At the origin of a new body, moved by the joint at `joint_pose`
    /// about (or along) `axis`.
    Moved {
        /// The joint frame in the parent body's frame.
        joint_pose: Pose,
        /// Unit axis in the joint frame.
        axis: Vec3,
    },
}

/// What one joint does: where its child goes, and its limits (moving
/// joints).
struct JointStep {
    child: Child,
    limits: Option<(f64, f64)>,
    drive: DriveLimits,
}

/// The index of the child link of `j`.
fn child_link(tree: &Tree<'_>, j: &urdf_rs::Joint) -> Result<usize, LoadError> {
    tree.link_index
        .get(j.child.link.as_str())
        .copied()
        .ok_or_else(|| LoadError::UnknownLink {
            joint: j.name.clone(),
            link: j.child.link.clone(),
        })
}

/// Reads joint `j` at `joint_pose` (its frame in the parent body's frame):
/// a fixed joint keeps the child in the parent's body; a moving one reads
/// its axis and limits, and is either held at its `lock` value
/// ([`locked_pose`]) or moves a new body; the other kinds are refused.
fn joint_step(
    j: &urdf_rs::Joint,
    joint_pose: Pose,
    facts: &XmlFacts,
    lock: Option<f64>,
    warnings: &mut Vec<Warning>,
) -> Result<JointStep, LoadError> {
    use urdf_rs::JointType as T;
    match j.joint_type {
        T::Fixed => Ok(JointStep {
            child: Child::Rigid(joint_pose),
            limits: None,
            drive: DriveLimits::default(),
        }),
        T::Revolute | T::Continuous | T::Prismatic => {
            let axis = unit_axis(j, warnings)?;
            let limits = joint_limits(j, facts, warnings, lock.is_some())?;
            let turns = j.joint_type != T::Prismatic;
            let drive = match lock {
                None if turns => drive_limits(j, facts)?,
                _ => DriveLimits::default(),
            };
            let child = match lock {
                Some(v) => Child::Rigid(locked_pose(j, joint_pose, &axis, v, limits)?),
                None => Child::Moved { joint_pose, axis },
            };
            Ok(JointStep {
                child,
                limits,
                drive,
            })
        }
        T::Floating => Err(unsupported(j, "floating")),
        T::Planar => Err(unsupported(j, "planar")),
        T::Spherical => Err(unsupported(j, "spherical")),
    }
}

/// The pose of the child of moving joint `j` held at `v` (rad, or m for a
/// prismatic joint): `joint_pose` then the joint's motion by `v`.
///
/// # Errors
/// [`LoadError::LockOutOfLimits`] for a `v` outside the joint's `limits`.
fn locked_pose(
    j: &urdf_rs::Joint,
    joint_pose: Pose,
    axis: &Vec3,
    v: f64,
    limits: Option<(f64, f64)>,
) -> Result<Pose, LoadError> {
    if let Some((lo, hi)) = limits {
        if !(lo..=hi).contains(&v) {
            return Err(LoadError::LockOutOfLimits {
                joint: j.name.clone(),
                value: v,
                lower: lo,
                upper: hi,
            });
        }
    }
    Ok(if j.joint_type == urdf_rs::JointType::Prismatic {
        joint_pose.then(&Mat3::identity(), &(axis * v))
    } else {
        joint_pose.then(&rot_axis_angle(axis, v), &Vec3::zeros())
    })
}

/// Mass properties, link by link, in the frame of its body: `(body, part)`.
fn mass_parts(
    tree: &Tree<'_>,
    facts: &XmlFacts,
    walk: &Walk,
) -> Result<Vec<(usize, RawBody)>, LoadError> {
    let (robot, root) = (tree.robot, tree.root);
    let (placement, body_links) = (&walk.placement, &walk.body_links);
    let mut parts: Vec<(usize, (f64, Vec3, Mat3))> = Vec::new();
    for (li, link) in robot.links.iter().enumerate() {
        let Some(pl) = placement[li] else { continue };
        // The link moved by a joint must carry mass itself. The root may be
        // a massless frame whose fixed links carry the base's mass.
        let primary = pl.body != 0 && body_links[pl.body].first() == Some(&link.name);
        let has_inertial = facts.with_inertial.iter().any(|n| n == &link.name);
        if !has_inertial {
            if primary {
                return Err(LoadError::MissingInertial(link.name.clone()));
            }
            continue;
        }
        let inertial = &link.inertial;
        let el = || format!("link '{}' <inertial>", link.name);
        let (r_in, c_in) = origin_of(&inertial.origin, &el)?;
        let m = inertial.mass.value;
        let i = &inertial.inertia;
        let raw = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
        if !m.is_finite() || raw.iter().any(|v| !v.is_finite()) {
            return Err(LoadError::NonFinite { element: el() });
        }
        if m < 0.0 || (primary && m == 0.0) {
            return Err(LoadError::BadMass {
                link: link.name.clone(),
                mass: m,
            });
        }
        let inertia = Mat3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        let point_mass = !primary && raw.iter().all(|v| *v == 0.0);
        if !point_mass {
            check_inertia(&inertia).map_err(|fault| LoadError::BadInertia {
                link: link.name.clone(),
                fault,
            })?;
        }
        let r = pl.pose.r * r_in;
        parts.push((
            pl.body,
            (m, pl.pose.t + pl.pose.r * c_in, r * inertia * r.transpose()),
        ));
    }
    let base_parts: Vec<RawBody> = parts.iter().filter(|p| p.0 == 0).map(|p| p.1).collect();
    if combine(&base_parts).0 <= 0.0 {
        return Err(LoadError::BaseWithoutMass(robot.links[root].name.clone()));
    }

    Ok(parts)
}

/// The serial chain: bodies in chain order (`order[0]` the base), its
/// joints, and every moving joint (chain first) for the count check.
struct Serial {
    order: Vec<usize>,
    joint_order: Vec<usize>,
    moving: Vec<MovingJoint>,
}

/// The moving joints: one serial chain of joints the model can move.
fn serial_chain(tree: &Tree<'_>, walk: &Walk) -> Result<Serial, LoadError> {
    let (robot, link_index) = (tree.robot, &tree.link_index);
    let (placement, moving_from_body, body_links, limits) = (
        &walk.placement,
        &walk.moving_from_body,
        &walk.body_links,
        &walk.limits,
    );
    let mut order = vec![0usize];
    let mut joint_order: Vec<usize> = Vec::new();
    let mut moving: Vec<MovingJoint> = Vec::new();
    let describe = |ji: usize| {
        let j = &robot.joints[ji];
        MovingJoint {
            name: j.name.clone(),
            kind: match j.joint_type {
                urdf_rs::JointType::Prismatic => "prismatic",
                urdf_rs::JointType::Continuous => "continuous",
                _ => "revolute",
            },
            mimic: j.mimic.is_some(),
            limits: limits[ji],
        }
    };
    // Depth-first over the bodies, the chain's joints first: the listing
    // of the count error follows the chain, side branches after.
    let mut pending = vec![0usize];
    while let Some(b) = pending.pop() {
        let from = moving_from_body.get(b).map_or(&[][..], Vec::as_slice);
        let regular: Vec<usize> = from
            .iter()
            .copied()
            .filter(|&ji| !describe(ji).must_lock())
            .collect();
        if let [first, second, ..] = regular.as_slice() {
            return Err(LoadError::Branching {
                link: body_links[b].first().cloned().unwrap_or_default(),
                first: robot.joints[*first].name.clone(),
                second: robot.joints[*second].name.clone(),
            });
        }
        let body_of = |ji: usize| {
            link_index
                .get(robot.joints[ji].child.link.as_str())
                .and_then(|&ci| placement[ci])
                .map(|p| p.body)
        };
        // Side branches (joints to lock): listed after the chain, and
        // walked after it (pushed first).
        for &ji in from.iter().filter(|ji| !regular.contains(ji)) {
            moving.push(describe(ji));
            pending.extend(body_of(ji));
        }
        if let Some(&ji) = regular.first() {
            let next = body_of(ji)
                .ok_or_else(|| LoadError::Unreachable(robot.joints[ji].child.link.clone()))?;
            if order.last() == Some(&b) {
                joint_order.push(ji);
                order.push(next);
            }
            moving.push(describe(ji));
            pending.push(next);
        }
    }
    // Chain joints first in the listing, in chain order.
    moving.sort_by_key(|m| {
        joint_order
            .iter()
            .position(|&ji| robot.joints[ji].name == m.name)
            .unwrap_or(usize::MAX)
    });
    Ok(Serial {
        order,
        joint_order,
        moving,
    })
}

/// A prismatic or `<mimic>` joint left moving once the count is right.
fn check_left_moving(moving: &[MovingJoint]) -> Result<(), LoadError> {
    if let Some(j) = moving.iter().find(|j| j.must_lock()) {
        return Err(if j.kind == "prismatic" {
            LoadError::UnsupportedJoint {
                joint: j.name.clone(),
                kind: "prismatic",
            }
        } else {
            LoadError::Mimic(j.name.clone())
        });
    }
    Ok(())
}

/// The parts grouped into bodies 0..N in chain order and combined; a
/// [`Warning::LightBase`] when the base is lighter than the arm.
fn chain_bodies(
    tree: &Tree<'_>,
    walk: &Walk,
    serial: &Serial,
    parts: &[(usize, RawBody)],
    warnings: &mut Vec<Warning>,
) -> Vec<RawBody> {
    let order = &serial.order;
    let n = order.len() - 1;
    let mut body_rank = vec![0usize; walk.moving_from_body.len()];
    for (rank, &b) in order.iter().enumerate() {
        body_rank[b] = rank;
    }
    let mut grouped: Vec<Vec<RawBody>> = vec![Vec::new(); n + 1];
    for (b, p) in parts {
        if let Some(g) = body_rank.get(*b).and_then(|&r| grouped.get_mut(r)) {
            g.push(*p);
        }
    }
    let bodies: Vec<RawBody> = grouped.iter().map(|p| combine(p)).collect();
    let base_mass = bodies.first().map_or(0.0, |b| b.0);
    let arm_mass: f64 = bodies.iter().skip(1).map(|b| b.0).sum();
    if base_mass < arm_mass {
        warnings.push(Warning::LightBase {
            link: tree.robot.links[tree.root].name.clone(),
            base: base_mass,
            arm: arm_mass,
        });
    }
    bodies
}

/// The end-effector link (named, or the one leaf of the last body) and its
/// pose in the last body.
fn end_effector(
    tree: &Tree<'_>,
    opts: &LoadOptions,
    walk: &Walk,
    serial: &Serial,
) -> Result<(usize, Pose), LoadError> {
    let (robot, link_index, children) = (tree.robot, &tree.link_index, &tree.children);
    let (placement, order, joint_order) = (&walk.placement, &serial.order, &serial.joint_order);
    let n = order.len() - 1;
    let last_body = order[n];
    let ee_index = match opts.ee_link.as_deref() {
        Some(name) => {
            let i = link_index
                .get(name)
                .copied()
                .ok_or_else(|| LoadError::UnknownEeLink(name.to_owned()))?;
            if placement[i].map(|p| p.body) != Some(last_body) {
                return Err(LoadError::EeNotOnLastBody {
                    link: name.to_owned(),
                    last_joint: joint_order
                        .last()
                        .map(|&j| robot.joints[j].name.clone())
                        .unwrap_or_else(|| "(none)".to_owned()),
                });
            }
            i
        }
        None => {
            let leaves: Vec<usize> = (0..robot.links.len())
                .filter(|&i| placement[i].map(|p| p.body) == Some(last_body))
                .filter(|&i| children[i].is_empty())
                .collect();
            match leaves.as_slice() {
                [one] => *one,
                _ => {
                    return Err(LoadError::AmbiguousEe(
                        leaves
                            .iter()
                            .map(|&i| robot.links[i].name.clone())
                            .collect(),
                    ))
                }
            }
        }
    };
    let ee_pose = placement[ee_index].map_or(Pose::IDENTITY, |p| p.pose);

    Ok((ee_index, ee_pose))
}

/// The chain in the core's raw-parts form, with the names.
fn assemble(
    tree: &Tree<'_>,
    walk: &Walk,
    serial: &Serial,
    bodies: Vec<RawBody>,
    ee_index: usize,
    ee_pose: Pose,
    warnings: Vec<Warning>,
) -> Chain {
    let robot = tree.robot;
    let (raw_joints, limits, body_links) = (&walk.raw_joints, &walk.limits, &walk.body_links);
    let (order, joint_order) = (&serial.order, &serial.joint_order);
    let joints: Vec<RawJoint> = order[1..]
        .iter()
        .filter_map(|&b| raw_joints.get(b).copied().flatten())
        .collect();
    let meta = RobotMeta {
        name: robot.name.clone(),
        joint_names: joint_order
            .iter()
            .map(|&ji| robot.joints[ji].name.clone())
            .collect(),
        joint_limits: joint_order.iter().map(|&ji| limits[ji]).collect(),
        joint_drive: joint_order.iter().map(|&ji| walk.drive[ji]).collect(),
        body_links: order.iter().map(|&b| body_links[b].clone()).collect(),
        ee_link: robot.links[ee_index].name.clone(),
    };
    let mut bodies = bodies.into_iter();
    let base = bodies.next().unwrap_or((0.0, Vec3::zeros(), Mat3::zeros()));
    Chain {
        base,
        joints,
        links: bodies.collect(),
        ee: (ee_pose.t, ee_pose.r),
        meta,
        warnings,
    }
}

/// The unit axis of a moving joint: finite, normalised when within
/// [`AXIS_UNIT_TOL`] of unit length (with a warning beyond
/// [`AXIS_SILENT_TOL`]).
fn unit_axis(j: &urdf_rs::Joint, warnings: &mut Vec<Warning>) -> Result<Vec3, LoadError> {
    let axis = finite3(&j.axis.xyz.0, || format!("joint '{}' <axis>", j.name))?;
    let norm = axis.norm();
    let off = (norm - 1.0).abs();
    if off.is_nan() || off > AXIS_UNIT_TOL {
        return Err(LoadError::AxisNotUnit {
            joint: j.name.clone(),
            norm,
        });
    }
    if off > AXIS_SILENT_TOL {
        warnings.push(Warning::AxisNormalised {
            joint: j.name.clone(),
            norm,
        });
    }
    Ok(axis / norm)
}

/// The limits of a moving joint: `(lower, upper)` for revolute and
/// prismatic joints that give them, `None` for continuous joints and for a
/// revolute joint without bounds (unlimited; a warning unless it is locked).
fn joint_limits(
    j: &urdf_rs::Joint,
    facts: &XmlFacts,
    warnings: &mut Vec<Warning>,
    locked: bool,
) -> Result<Option<(f64, f64)>, LoadError> {
    use urdf_rs::JointType as T;
    if j.joint_type == T::Continuous {
        return Ok(None);
    }
    if !facts.with_bounds.iter().any(|n| n == &j.name) {
        if j.joint_type == T::Revolute && !locked {
            warnings.push(Warning::Unlimited {
                joint: j.name.clone(),
            });
        }
        return Ok(None);
    }
    let (lo, hi) = (j.limit.lower, j.limit.upper);
    if !(lo.is_finite() && hi.is_finite()) {
        return Err(LoadError::NonFinite {
            element: format!("joint '{}' <limit>", j.name),
        });
    }
    if lo > hi {
        return Err(LoadError::BadLimit {
            joint: j.name.clone(),
            lower: lo,
            upper: hi,
        });
    }
    Ok(Some((lo, hi)))
}

/// The drive limits of a moving revolute or continuous joint from its
/// `<limit effort velocity>` text: 0 or no attribute is "not given"; a
/// value that is negative, not finite (`NaN`, `inf`, or too large for an
/// `f64`) or above [`DriveAttr::max`] is an error naming the joint and the
/// attribute.
fn drive_limits(j: &urdf_rs::Joint, facts: &XmlFacts) -> Result<DriveLimits, LoadError> {
    let Some(t) = facts.drive_text.get(&j.name) else {
        return Ok(DriveLimits::default());
    };
    let read = |a: DriveAttr| -> Result<Option<f64>, LoadError> {
        let Some(text) = t.get(a) else {
            return Ok(None);
        };
        match text.trim().parse::<f64>() {
            Ok(0.0) => Ok(None),
            Ok(v) if v.is_finite() && v > 0.0 && v <= a.max() => Ok(Some(v)),
            _ => Err(bad_drive(&j.name, a, text)),
        }
    };
    Ok(DriveLimits {
        velocity: read(DriveAttr::Velocity)?,
        effort: read(DriveAttr::Effort)?,
    })
}

fn unsupported(j: &urdf_rs::Joint, kind: &'static str) -> LoadError {
    LoadError::UnsupportedJoint {
        joint: j.name.clone(),
        kind,
    }
}

/// Combines parts `(m_i, c_i, I_i)` given in one frame into one body (see
/// the module docs). An empty list gives a zero body, which the core
/// rejects with the body's name.
pub fn combine(parts: &[(f64, Vec3, Mat3)]) -> RawBody {
    if let [one] = parts {
        return *one;
    }
    let m: f64 = parts.iter().map(|p| p.0).sum();
    if !m.is_finite() || m <= 0.0 {
        return (m, Vec3::zeros(), Mat3::zeros());
    }
    let c = parts.iter().fold(Vec3::zeros(), |s, p| s + p.1 * p.0) / m;
    let inertia = parts.iter().fold(Mat3::zeros(), |s, p| {
        let d = p.1 - c;
        s + p.2 + (Mat3::identity() * d.norm_squared() - d * d.transpose()) * p.0
    });
    (m, c, inertia)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_task_reads_names_and_row_lists() {
        assert_eq!(parse_task("full"), Ok(Task::FULL));
        assert_eq!(parse_task(" pose "), Ok(Task::FULL));
        assert_eq!(parse_task("position"), Ok(Task::POSITION));
        assert_eq!(parse_task("vx,vy,vz,wx,wy,wz"), Ok(Task::FULL));
        assert_eq!(parse_task("vx, vy, vz"), Ok(Task::POSITION));
        let t = parse_task("wz,vx").unwrap();
        assert_eq!(t.rows(), &[Row::Wz, Row::Vx]);
        assert_eq!(t.dim(), 2);
        for (bad, needle) in [
            ("vq", "'vq' is not full, pose, position"),
            ("", "'' is not full"),
            ("vx,,vy", "'' is not full"),
            ("vx,vx", "vx appears twice"),
            ("Full", "'Full' is not"),
        ] {
            let e = parse_task(bad).unwrap_err();
            assert!(e.contains(needle), "{bad:?}: '{e}' should say '{needle}'");
            assert!(e.starts_with("task '"), "{e}");
        }
    }

    #[test]
    fn planar_task_maps_the_named_tasks_and_checks_rows() {
        assert_eq!(planar_task(Task::FULL), Ok(Task::PLANAR_POSE));
        assert_eq!(planar_task(Task::POSITION), Ok(Task::PLANAR_POSITION));
        let wz = Task::try_new(&[Row::Wz]).unwrap();
        assert_eq!(planar_task(wz), Ok(wz));
        let vxvz = Task::try_new(&[Row::Vx, Row::Vz]).unwrap();
        assert_eq!(planar_task(vxvz), Err(TaskError::NotPlanar(Row::Vz)));
    }

    #[test]
    fn count_text_names_the_sets() {
        assert_eq!(
            count_text(&all_counts()),
            "1 to 7 (spatial) or 2 to 4 (planar)"
        );
        let planar: Vec<usize> = PLANAR_COUNTS.collect();
        assert_eq!(count_text(&planar), "2 to 4 (planar)");
        assert_eq!(count_text(&[6]), "6");
        assert_eq!(count_text(&[1, 2, 5]), "1 to 2 or 5");
    }
}

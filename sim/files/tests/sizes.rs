//! Every supported size through the loader: planar 2..4 and spatial 1..7
//! joints each come out as their own `LoadedModel` variant equal to the
//! chain's `RobotModel<N>`, reach the visitor with their `N`, and the task is
//! checked against the count.

use dsguard::task::{Row, TaskError};
use dsguard::{PlanarModel, RobotModel, Task};
use dsguard_files::urdf::{
    chain_with, load_str, parse_task, LoadError, LoadOptions, LoadedModel, LoadedRobot,
    ModelVisitor, PlanarMode, PLANAR_COUNTS, SPATIAL_COUNTS,
};

const BASE: &str = r#"<link name="base"><inertial><mass value="200"/>
      <inertia ixx="30" ixy="0" ixz="0" iyy="30" iyz="0" izz="30"/></inertial></link>"#;

/// A chain `base - l1 - ... - ln` with joint k about `axes[k]`, links 1 m
/// apart along x, each with its centre of mass half-way.
fn chain(axes: &[&str]) -> String {
    let mut s = String::from(BASE);
    for (k, axis) in axes.iter().enumerate() {
        let parent = if k == 0 {
            "base".to_owned()
        } else {
            format!("l{k}")
        };
        let child = format!("l{}", k + 1);
        s += &format!(
            r#"<link name="{child}"><inertial><origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="10"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
<joint name="j{}" type="continuous"><parent link="{parent}"/><child link="{child}"/>
      <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="{axis}"/></joint>"#,
            k + 1
        );
    }
    format!("<?xml version=\"1.0\"?>\n<robot name=\"t\">\n{s}\n</robot>")
}

fn planar_axes(n: usize) -> Vec<&'static str> {
    vec!["0 0 1"; n]
}

/// Axes alternating z, y, x, ...: never planar (from 2 joints on).
fn spatial_axes(n: usize) -> Vec<&'static str> {
    ["0 0 1", "0 1 0", "1 0 0"]
        .iter()
        .copied()
        .cycle()
        .take(n)
        .collect()
}

fn opts_with(task: Option<Task>) -> LoadOptions {
    LoadOptions {
        task,
        ..LoadOptions::default()
    }
}

/// What the visitor saw: kind, `N`, task, and the model's total mass (read
/// through the generic model, to show it is the loaded one).
#[derive(Debug, PartialEq)]
struct Seen {
    planar: bool,
    n: usize,
    task: Task,
    mass: f64,
}

struct Probe;

impl ModelVisitor for Probe {
    type Output = Seen;
    fn planar<const N: usize>(self, model: &PlanarModel<N>, task: Task) -> Seen {
        Seen {
            planar: true,
            n: N,
            task,
            mass: model.model().total_mass(),
        }
    }
    fn spatial<const N: usize>(self, model: &RobotModel<N>, task: Task) -> Seen {
        Seen {
            planar: false,
            n: N,
            task,
            mass: model.total_mass(),
        }
    }
}

fn seen(r: &LoadedRobot) -> Seen {
    r.visit(Probe)
}

#[test]
fn every_planar_count_loads_as_its_planar_variant() {
    for n in PLANAR_COUNTS {
        let text = chain(&planar_axes(n));
        // A planar arm with fewer joints than the pose task's 3 rows needs
        // the position task.
        let task = (n < 3).then_some(Task::POSITION);
        let r = load_str(&text, &opts_with(task)).unwrap();
        assert_eq!(r.joint_count(), n);
        assert!(r.model.is_planar(), "{n}: {}", r.model);
        let want_task = if n < 3 {
            Task::PLANAR_POSITION
        } else {
            Task::PLANAR_POSE
        };
        assert_eq!(r.task(), want_task, "{n}");
        let s = seen(&r);
        assert_eq!(
            s,
            Seen {
                planar: true,
                n,
                task: want_task,
                mass: 200.0 + 10.0 * n as f64
            }
        );
        let c = chain_with(&text, &LoadOptions::default()).unwrap();
        let same = match r.model {
            LoadedModel::Planar2(m) => *m.model() == c.to_model::<2>().unwrap(),
            LoadedModel::Planar3(m) => *m.model() == c.to_model::<3>().unwrap(),
            LoadedModel::Planar4(m) => *m.model() == c.to_model::<4>().unwrap(),
            other => panic!("{n}: {other}"),
        };
        assert!(same, "{n}: the planar model is the chain's model");
        assert_eq!(r.model.to_string(), format!("{n}-joint planar"));
    }
}

#[test]
fn every_spatial_count_loads_as_its_spatial_variant() {
    for n in SPATIAL_COUNTS {
        let text = chain(&spatial_axes(n));
        // The full task needs 6 joints; fewer take the position task (3
        // rows) or, below 3, one row.
        let task = match n {
            1 | 2 => Some(Task::try_new(&[Row::Vx]).unwrap()),
            3..=5 => Some(Task::POSITION),
            _ => None,
        };
        let r = load_str(&text, &opts_with(task)).unwrap();
        assert_eq!(r.joint_count(), n);
        assert!(!r.model.is_planar(), "{n}: {}", r.model);
        let want_task = task.unwrap_or(Task::FULL);
        assert_eq!(r.task(), want_task);
        assert_eq!(r.task().is_redundant(n), n > want_task.dim(), "{n}");
        let s = seen(&r);
        assert_eq!(
            s,
            Seen {
                planar: false,
                n,
                task: want_task,
                mass: 200.0 + 10.0 * n as f64
            }
        );
        let c = chain_with(&text, &LoadOptions::default()).unwrap();
        let same = match r.model {
            LoadedModel::Spatial1(m) => m == c.to_model::<1>().unwrap(),
            LoadedModel::Spatial2(m) => m == c.to_model::<2>().unwrap(),
            LoadedModel::Spatial3(m) => m == c.to_model::<3>().unwrap(),
            LoadedModel::Spatial4(m) => m == c.to_model::<4>().unwrap(),
            LoadedModel::Spatial5(m) => m == c.to_model::<5>().unwrap(),
            LoadedModel::Spatial6(m) => m == c.to_model::<6>().unwrap(),
            LoadedModel::Spatial7(m) => m == c.to_model::<7>().unwrap(),
            other => panic!("{n}: {other}"),
        };
        assert!(same, "{n}: the spatial model is the chain's model");
        assert_eq!(r.model.to_string(), format!("{n}-joint spatial"));
    }
}

/// A 3-joint arm that is not planar is a spatial one (it was an error when
/// only 3 (planar) and 6 (spatial) joints were supported); forcing the
/// planar model still names the joint at fault.
#[test]
fn a_non_planar_three_joint_arm_is_spatial3() {
    let text = chain(&spatial_axes(3));
    let r = load_str(&text, &opts_with(Some(Task::POSITION))).unwrap();
    assert!(matches!(r.model, LoadedModel::Spatial3(_)), "{}", r.model);
    let forced = LoadOptions {
        planar: PlanarMode::Force,
        task: Some(Task::POSITION),
        ..LoadOptions::default()
    };
    let e = load_str(&text, &forced).unwrap_err();
    assert!(matches!(e, LoadError::NotPlanar { .. }), "{e:?}");
    assert!(e.to_string().contains("joint 'j2'"), "{e}");
    // The planar chain with the same count is planar.
    let r = load_str(&chain(&planar_axes(3)), &LoadOptions::default()).unwrap();
    assert!(matches!(r.model, LoadedModel::Planar3(_)), "{}", r.model);
}

#[test]
fn counts_outside_the_sets_are_refused() {
    let e = load_str(&chain(&spatial_axes(8)), &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, LoadError::JointCount { found: 8, .. }), "{e:?}");
    let text = e.to_string();
    assert!(
        text.contains("expected 1 to 7 (spatial) or 2 to 4 (planar)"),
        "{text}"
    );
    assert!(text.contains("lock 1 of them"), "{text}");
    // Forced planar: 5 planar joints are not a planar count.
    let forced = LoadOptions {
        planar: PlanarMode::Force,
        ..LoadOptions::default()
    };
    let e = load_str(&chain(&planar_axes(5)), &forced).unwrap_err();
    assert!(matches!(e, LoadError::JointCount { found: 5, .. }), "{e:?}");
    assert!(e.to_string().contains("expected 2 to 4 (planar)"), "{e}");
    // Without --planar the same 5 joints are a (spatial) 5-joint arm.
    let r = load_str(
        &chain(&planar_axes(5)),
        &opts_with(Some(Task::PLANAR_POSITION)),
    )
    .unwrap();
    assert!(matches!(r.model, LoadedModel::Spatial5(_)), "{}", r.model);
}

/// A task with more rows than joints is a load error naming the task and
/// the count; a redundant task is accepted.
#[test]
fn the_task_is_checked_against_the_count() {
    let three = chain(&spatial_axes(3));
    let e = load_str(&three, &LoadOptions::default()).unwrap_err();
    // A planar count detected as spatial: the error also says why.
    assert!(
        matches!(
            &e,
            LoadError::SpatialTask {
                task: TaskError::TooFewJoints {
                    task: Task::FULL,
                    joints: 3
                },
                ..
            }
        ),
        "{e:?}"
    );
    let text = e.to_string();
    for needle in [
        "[vx vy vz wx wy wz]",
        "6 rows",
        "only 3 joints",
        "--task",
        "not planar",
    ] {
        assert!(text.contains(needle), "'{text}' should say '{needle}'");
    }
    assert!(!text.contains('\n'));
    // A 4-row task on 3 joints, given as a list.
    let four = parse_task("vx,vy,vz,wz").unwrap();
    let e = load_str(&three, &opts_with(Some(four))).unwrap_err();
    assert!(e.to_string().contains("[vx vy vz wz] has 4 rows"), "{e}");
    // The 7-joint arm with the full task and the 4-joint planar arm with
    // the pose task are redundant, and accepted.
    let r = load_str(&chain(&spatial_axes(7)), &LoadOptions::default()).unwrap();
    assert!(r.task().is_redundant(7));
    let r = load_str(&chain(&planar_axes(4)), &LoadOptions::default()).unwrap();
    assert_eq!(r.task(), Task::PLANAR_POSE);
    assert!(r.task().is_redundant(4));
    // A planar arm takes planar rows only; the planar 2-joint arm with the
    // default (pose) task has too few joints.
    let vz = parse_task("vx,vz").unwrap();
    let e = load_str(&chain(&planar_axes(3)), &opts_with(Some(vz))).unwrap_err();
    assert_eq!(e, LoadError::Task(TaskError::NotPlanar(Row::Vz)));
    assert!(e.to_string().contains("vz"), "{e}");
    let e = load_str(&chain(&planar_axes(2)), &LoadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("[vx vy wz] has 3 rows"), "{e}");
}

/// The help texts' statement of the supported joint counts is the loader's.
#[test]
fn the_help_states_the_loaders_joint_counts() {
    use dsguard_files::urdf::{PLANAR_COUNTS, SIZES_HELP, SPATIAL_COUNTS};
    let spatial = format!(
        "{} to {} revolute joints (spatial)",
        SPATIAL_COUNTS.start(),
        SPATIAL_COUNTS.end()
    );
    let planar = format!(
        "{} to {} joints",
        PLANAR_COUNTS.start(),
        PLANAR_COUNTS.end()
    );
    for text in [SIZES_HELP, dsguard_files::robots_help!()] {
        assert!(text.contains(&spatial), "{text}");
        assert!(text.contains(&planar), "{text}");
    }
}

/// The hint after a task too big for the arm names a task the arm can
/// take: one row for one joint, `position` from three joints on.
#[test]
fn the_smaller_task_hint_fits_the_joint_count() {
    let one = load_str(&chain(&spatial_axes(1)), &LoadOptions::default()).unwrap_err();
    let text = one.to_string();
    assert!(text.contains("only 1 joint "), "{text}");
    assert!(text.contains("--task (one row, such as vx)"), "{text}");
    assert!(!text.contains("position"), "{text}");
    let five = load_str(&chain(&spatial_axes(5)), &LoadOptions::default()).unwrap_err();
    let text = five.to_string();
    assert!(
        text.contains("--task (position, or a list of rows)"),
        "{text}"
    );
}

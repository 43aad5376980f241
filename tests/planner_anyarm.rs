//! The spatial planner, IK and flow for any joint count and task, on the
//! built-in 6-joint arm made redundant by the position task (3 rows, 6
//! joints): the generic route with the full task repeats the 6-joint one
//! bit for bit; the position-task IK reaches the point with the
//! orientation free; a redundant plan's runs follow the path's position and
//! keep `S >= 0`; and the parameter rules (S0 > 0 when redundant, tasks a
//! spatial path can follow, branches for 6 joints only) are enforced.

use dsguard::follow::{
    follow, join_spatial, join_state, path_parts, split_state, FollowError, RunSpec, SpatialFlow,
    Tolerance,
};
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::{spatial_ik, task_ik, IkLimits, IkTarget};
use dsguard::motion::NullSpace;
use dsguard::path::SpatialLine;
use dsguard::planner::spatial::{Refine, SpatialPlanner, SpatialProblem};
use dsguard::planner::PlanError;
use dsguard::rotation::quat_from_rotation;
use dsguard::task::{Row, TaskError};
use dsguard::{robots, Evaluation, RobotModel, Task};

const SEED: [f64; 6] = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];
const H: [f64; 3] = [0.5, 0.3, 0.1];
const T_F: f64 = 20.0;

fn line(m: &RobotModel<6>) -> SpatialLine {
    let mut ev = Evaluation::<6>::new();
    ev.update(m, &SEED).unwrap();
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    SpatialLine::try_new(pa, pa + Vec3::new(0.1, -0.1, 0.05), qa, qa, T_F).unwrap()
}

fn problem<'a>(m: &'a RobotModel<6>, path: &'a SpatialLine, s0: f64) -> SpatialProblem<'a> {
    SpatialProblem {
        model: m,
        path,
        h: Vec3::from(H),
        s0,
        tol: Tolerance::for_steps(T_F, 20),
        seed: SEED,
        branch: None,
        ik: IkLimits::default(),
    }
}

#[test]
fn the_generic_route_with_the_full_task_is_the_six_joint_one() {
    let m = robots::spatial6().unwrap();
    let path = line(&m);
    let refine = Refine {
        rounds: 2,
        step: 0.0,
    };
    let mut a = SpatialPlanner::try_new(problem(&m, &path, -1.0e6)).unwrap();
    let mut b = SpatialPlanner::<6, 10>::try_with_task(
        problem(&m, &path, -1.0e6),
        Task::FULL,
        NullSpace::OFF,
    )
    .unwrap();
    let ma = a.map_attitudes(24, &refine, |_, _| {}).unwrap();
    let mb = b.map_attitudes(24, &refine, |_, _| {}).unwrap();
    assert_eq!(ma, mb);
    assert!(ma.reachable > 0, "{ma:?}");
    // The state helpers are the 6-joint ones.
    let att = Attitude::from_axis_angle(&Vec3::new(1.0, 2.0, -0.5), 0.7);
    let x = join_spatial(&SEED, &att);
    assert_eq!(x, join_state::<6, 10>(&SEED, &att));
    let (q, back) = split_state::<6, 10>(&x).unwrap();
    assert_eq!((q, back.wxyz()), (SEED, att.wxyz()));
}

#[test]
fn the_position_task_ik_reaches_the_point_and_leaves_the_orientation_free() {
    let m = robots::spatial6().unwrap();
    let mut ev = Evaluation::<6>::with_task(Task::POSITION).unwrap();
    ev.update(&m, &SEED).unwrap();
    let p_seed = ev.kinematics().p_e;
    let r_seed = ev.kinematics().rot_e_base;
    let att = Attitude::from_axis_angle(&Vec3::z(), 0.2);
    let target = IkTarget {
        r_e_inertial: att.rotation() * (p_seed + Vec3::new(0.05, 0.02, -0.03)),
        // A frame the arm cannot have with that point from this seed: free.
        att_e: Attitude::from_axis_angle(&Vec3::x(), 2.5),
        parts: path_parts(&Task::POSITION).unwrap(),
    };
    assert_eq!(target.parts, (true, false));
    let q = task_ik(&m, &mut ev, &att, &target, &SEED, &IkLimits::default()).unwrap();
    ev.update(&m, &q).unwrap();
    let k = ev.kinematics();
    let reached = att.rotation() * k.p_e;
    assert!((reached - target.r_e_inertial).norm() < 1e-9);
    // The orientation moved only as the minimum-norm steps took it: far
    // from the requested frame, near the seed's.
    let want = att.rotation().transpose() * target.att_e.rotation();
    let off_want = (k.rot_e_base - want).abs().max();
    let off_seed = (k.rot_e_base - r_seed).abs().max();
    assert!(off_want > 0.5, "{off_want}");
    assert!(off_seed < 0.2, "{off_seed}");
    // With the whole pose, task_ik is spatial_ik.
    let pose = IkTarget {
        r_e_inertial: target.r_e_inertial,
        att_e: Attitude::from_axis_angle(&Vec3::y(), 0.1)
            .mul(&quat_from_rotation(&(att.rotation() * r_seed))),
        parts: (true, true),
    };
    let mut e6 = Evaluation::<6>::new();
    let a = task_ik(&m, &mut e6, &att, &pose, &SEED, &IkLimits::default());
    let b = spatial_ik(
        &m,
        &mut e6,
        &att,
        &pose.r_e_inertial,
        &pose.att_e,
        &SEED,
        &IkLimits::default(),
    );
    assert_eq!(a, b);
    assert!(a.is_ok());
}

#[test]
fn a_redundant_plan_follows_the_position_and_keeps_s_positive() {
    let m = robots::spatial6().unwrap();
    let path = line(&m);
    let mut ev = Evaluation::<6>::with_task(Task::POSITION).unwrap();
    ev.update(&m, &SEED).unwrap();
    let s_seed = ev.measures().s;
    assert!(s_seed > 0.0, "redundant S is positive: {s_seed}");
    let s0 = 0.2 * s_seed;
    let mut p = SpatialPlanner::<6, 10>::try_with_task(
        problem(&m, &path, s0),
        Task::POSITION,
        NullSpace::OFF,
    )
    .unwrap();
    let map = p
        .map_attitudes(
            30,
            &Refine {
                rounds: 0,
                step: 0.0,
            },
            |_, _| {},
        )
        .unwrap();
    assert!(map.feasible > 0, "{map:?}");
    let best = map.best.unwrap();
    assert!(best.feasible());
    assert!(best.branch.is_some(), "6 joints: the branch is reported");
    // Re-run the best attitude and check the position along the path by
    // the core's kinematics at the end: on the path's end point.
    let mut flow = p.flow().unwrap();
    let q0 = best.q0.unwrap();
    let spec = RunSpec {
        duration: T_F,
        s0,
        stop_on_breach: false,
        tol: Tolerance::for_steps(T_F, 20),
    };
    let run = follow(&mut flow, &join_state(&q0, &best.attitude), &spec, &mut []).unwrap();
    assert!(run.feasible());
    assert!(run.s_min.0 > s0, "{:?}", run.s_min);
    let (q_end, att_end) = split_state::<6, 10>(&run.final_state).unwrap();
    ev.update(&m, &q_end).unwrap();
    let end = att_end.rotation() * ev.kinematics().p_e;
    assert!(
        (end - path.pose(T_F).0).norm() < 1e-6,
        "{}",
        (end - path.pose(T_F).0).norm()
    );
    // The orientation residual is not checked for the position task.
    assert_eq!(run.residual.orientation, 0.0);
}

#[test]
fn parameter_rules_are_enforced() {
    let m = robots::spatial6().unwrap();
    let path = line(&m);
    // Redundant: S0 must be > 0.
    let e = SpatialPlanner::<6, 10>::try_with_task(
        problem(&m, &path, -1.0),
        Task::POSITION,
        NullSpace::OFF,
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::Task(TaskError::RedundantNeedsPositiveS0 { joints: 6, .. })
        ),
        "{e:?}"
    );
    // Part of the linear rows: not a path a spatial arm follows.
    let vxvy = Task::try_new(&[Row::Vx, Row::Vy]).unwrap();
    let e = SpatialPlanner::<6, 10>::try_with_task(problem(&m, &path, 1.0), vxvy, NullSpace::OFF)
        .unwrap_err();
    assert!(
        matches!(e, PlanError::Follow(FollowError::PathTask(t)) if t == vxvy),
        "{e:?}"
    );
    assert!(e.to_string().contains("all of vx vy vz or none"), "{e}");
    // A non-finite null-space gain.
    let e = SpatialPlanner::<6, 10>::try_with_task(
        problem(&m, &path, 1.0),
        Task::POSITION,
        NullSpace::climbing(f64::NAN),
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            PlanError::BadParameter {
                name: "null_gain",
                ..
            }
        ),
        "{e:?}"
    );
    // The orientation alone is a task a spatial path can follow.
    let orientation = Task::try_new(&[Row::Wx, Row::Wy, Row::Wz]).unwrap();
    assert_eq!(path_parts(&orientation), Ok((false, true)));
    let f =
        SpatialFlow::<6, 10>::with_task(&m, &path, Vec3::from(H), 0.0, orientation, NullSpace::OFF);
    assert!(f.is_ok());
}

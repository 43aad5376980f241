//! The map scenario shared by the step-control tests (`map_evaluations`,
//! `stepcap_steps`, `stepcap_verdicts`): the example arm's seed, the 100 s
//! line from a seed's end-effector pose and the map problem of the benches.
#![allow(dead_code)]

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::IkLimits;
use dsguard::path::SpatialLine;
use dsguard::planner::spatial::SpatialProblem;
use dsguard::rotation::quat_from_rotation;
use dsguard::{Evaluation, RobotModel, Task};

/// IK seed of the example arm (rad).
pub const SEED: [f64; 6] = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];

/// A 100 s line from the seed's end-effector pose: (0.3, -0.3, 0.2) m on
/// and 0.4 rad about z (the shipped `scenarios/spatial6_line.toml`).
pub fn line<const N: usize>(m: &RobotModel<N>, seed: &[f64; N]) -> Option<SpatialLine> {
    let mut ev = Evaluation::<N>::with_task(Task::FULL).ok()?;
    ev.update(m, seed).ok()?;
    let k = ev.kinematics();
    let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
    let qb = Attitude::from_axis_angle(&Vec3::z(), 0.4).mul(&qa);
    SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, 100.0).ok()
}

/// The map problem: margin `s0`, momentum `h` (N m s), 100 steps' tolerance.
pub fn problem<'a, const N: usize>(
    m: &'a RobotModel<N>,
    path: &'a SpatialLine,
    seed: [f64; N],
    s0: f64,
    h: Vec3,
) -> SpatialProblem<'a, N> {
    SpatialProblem {
        model: m,
        path,
        h,
        s0,
        tol: Tolerance::for_steps(100.0, 100),
        seed,
        branch: None,
        ik: IkLimits::default(),
    }
}

//! The spatial map scenario of the ground benches, the one of the core's
//! `benches/planner.rs` (group `spatial_map`): the 6-joint example arm, a
//! 100 s line from the seed's end-effector pose (0.3, -0.3, 0.2) m on and
//! 0.4 rad about z, `h = (0.5, 0.3, 0.1)` N m s, `S0 = -1e6`, 100 steps'
//! tolerance, 20 refinement rounds.

use dsguard::follow::Tolerance;
use dsguard::frames::{Attitude, Vec3};
use dsguard::ik::IkLimits;
use dsguard::path::SpatialLine;
use dsguard::planner::spatial::{Refine, SpatialProblem};
use dsguard::rotation::quat_from_rotation;
use dsguard::{robots, Evaluation, RobotModel};

/// The IK seed (rad), also the start of the line.
const SEED: [f64; 6] = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5];

/// The arm and its path.
pub struct Example {
    model: RobotModel<6>,
    path: SpatialLine,
}

impl Example {
    pub fn build() -> Self {
        let model = robots::spatial6().expect("spatial6");
        let mut ev = Evaluation::<6>::new();
        ev.update(&model, &SEED).expect("eval");
        let k = ev.kinematics();
        let (pa, qa) = (k.p_e, quat_from_rotation(&k.rot_e_base));
        let qb = Attitude::from_axis_angle(&Vec3::z(), 0.4).mul(&qa);
        let path =
            SpatialLine::try_new(pa, pa + Vec3::new(0.3, -0.3, 0.2), qa, qb, 100.0).expect("line");
        Example { model, path }
    }

    pub fn problem(&self) -> SpatialProblem<'_> {
        SpatialProblem {
            model: &self.model,
            path: &self.path,
            h: Vec3::new(0.5, 0.3, 0.1),
            s0: -1.0e6,
            tol: Tolerance::for_steps(100.0, 100),
            seed: SEED,
            branch: None,
            ik: IkLimits::default(),
        }
    }
}

/// The refinement of the benches.
pub const REFINE: Refine = Refine {
    rounds: 20,
    step: 0.0,
};

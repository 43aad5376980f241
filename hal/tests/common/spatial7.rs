//! A 7-joint spatial arm built from the built-in `spatial6()`: its upper
//! arm (body 2, a 30 kg rod 1.4 m along x) split in the middle by a roll
//! joint about x into two 15 kg rods of 0.7 m; base, shoulder, forearm,
//! wrist and end effector are spatial6's own parts. The two halves have the
//! mass, CM and inertia of the whole rod, so at zero roll the arm is
//! spatial6 (`anyarm.rs` checks `D` and the end-effector pose); the extra
//! joint makes it redundant for the full task.

use dsguard::frames::Vec3;
use dsguard::model::{Body, Joint, RobotModel};
use dsguard::robots::{rod_inertia, spatial6};

/// Index of the upper arm among spatial6's links (body 2).
const UPPER_ARM: usize = 1;

/// Half the upper arm's length (m): the roll joint's offset, and the
/// second joint's origin (spatial6's is 1.4 m).
const HALF: f64 = 0.7;

/// The spatial6 arm with an upper-arm roll joint (module doc).
pub fn spatial7_roll() -> RobotModel<7> {
    let m6 = spatial6().expect("built-in spatial6");
    let (j6, l6) = (m6.joints(), m6.links());
    let upper = l6[UPPER_ARM];
    let half_mass = 0.5 * upper.mass();
    let half = Body::try_new(
        half_mass,
        Vec3::new(0.5 * HALF, 0.0, 0.0),
        rod_inertia(half_mass, HALF, 0),
    )
    .expect("half rod");
    let roll = Joint::try_at(Vec3::new(HALF, 0.0, 0.0), Vec3::x()).expect("roll joint");
    let elbow = Joint::try_new(Vec3::new(HALF, 0.0, 0.0), *j6[2].rot(), *j6[2].axis())
        .expect("elbow joint");
    // joints 1-2 and bodies 1 as spatial6; then the two halves; then
    // spatial6's joints 4-6 and bodies 3-6
    let joints = [j6[0], j6[1], roll, elbow, j6[3], j6[4], j6[5]];
    let links = [l6[0], half, half, l6[2], l6[3], l6[4], l6[5]];
    RobotModel::try_new(*m6.base(), joints, links, *m6.ee()).expect("7-joint model")
}

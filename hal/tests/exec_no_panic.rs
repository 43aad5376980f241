//! Link-time proof that the executive's tick and the replanner's slice
//! cannot panic.
//!
//! With the `no-panic` feature, `Executive::tick` and `Executive::plan_slice`
//! carry `#[no_panic]`: if the optimiser leaves any path to a panic in them
//! (for either shipped arm, against the mock devices), this test binary
//! fails to LINK. Only meaningful in an optimised build with LTO (as CI runs
//! it):
//!
//! ```text
//! cargo test -p dsguard-hal --release --features no-panic --test exec_no_panic \
//!     --target-dir target/no-panic \
//!     --config 'profile.release.lto="fat"' --config 'profile.release.codegen-units=1'
//! ```
//!
//! The runs below instantiate both entry points for `N = 3`, `N = 6` and a
//! redundant `N = 7` (full task, minimum-norm rates; the null-space climb,
//! `ClimbingArm`, is outside this proof); their results are checked so
//! that the test also fails if they misbehave.
#![cfg(feature = "no-panic")]

use dsguard::frames::{Attitude, Vec3};
use dsguard::margin::{MarginConfig, MarginParams};
use dsguard_hal::executive::arm::{Arm, PlanarArm, SpatialArm};
use dsguard_hal::executive::{Config, Executive, Limits, Mode, PathSpec};
use dsguard_hal::mock::MockHal;
use dsguard_hal::msg::state_flags;
use dsguard_hal::traits::{AttitudeSample, JointSample, StateSample};

const PERIOD_NS: u64 = 10_000_000;

fn run<const N: usize, A: Arm<N>>(arm: A, q: [f64; N], s0: f64) -> (Mode, u64) {
    let limits = Limits {
        q_min: [-3.0; N],
        q_max: [3.0; N],
        v_max: [0.5; N],
        a_max: [1.0; N],
        decel: [1.0; N],
    };
    let margin = MarginConfig::try_new(MarginParams::new(s0, 0.01)).unwrap();
    let mut exec = Executive::new(Config::new(PERIOD_NS, limits, margin), arm).unwrap();
    let mut hal = MockHal::<N>::at(1_000_000_000);
    exec.request_start(PathSpec {
        delta_r: Vec3::new(0.05, 0.0, 0.0),
        delta_rot: Vec3::zeros(),
        sagitta: 0.0,
        bulge: Vec3::z(),
        t_f: 1.0,
    });
    for seq in 0..20u64 {
        let t = hal.clock.peek();
        let qdot = hal.act.last.map_or([0.0; N], |c| c.qdot);
        let s = StateSample {
            joints: JointSample {
                seq,
                t_ns: t,
                flags: state_flags::FREE_FLOATING,
                q: std::hint::black_box(q),
                qdot,
            },
            attitude: AttitudeSample {
                seq,
                t_ns: t,
                quat_wxyz: Attitude::IDENTITY.wxyz(),
                omega0_body: [0.0; 3],
            },
        };
        hal.state.push(s).unwrap();
        exec.tick(&mut hal);
        exec.plan_slice(std::hint::black_box(16));
        hal.clock.advance_ns(PERIOD_NS);
    }
    (exec.mode(), hal.tm.count)
}

#[test]
fn tick_and_plan_slice_link_with_no_panic() {
    let planar = PlanarArm::new(dsguard::robots::planar3().unwrap());
    let (mode, tm) = run(planar, [0.4, 1.2, -0.8], 1e-3);
    assert_eq!((mode, tm), (Mode::Track, 20));
    let spatial = SpatialArm::new(dsguard::robots::spatial6().unwrap());
    let (mode, tm) = run(spatial, [0.3, -0.7, 1.1, 0.4, -0.9, 0.6], -1e-3);
    assert_eq!(tm, 20);
    assert!(
        matches!(mode, Mode::Track | Mode::Stop | Mode::Fault),
        "{mode:?}"
    );
    // spatial6 with a roll joint inserted after the elbow: 7 joints
    let m6 = dsguard::robots::spatial6().unwrap();
    let (j, l, b) = (m6.joints(), m6.links(), m6.base());
    let joint = |k: usize| (*j[k].origin(), *j[k].rot(), *j[k].axis());
    let link = |k: usize| (l[k].mass(), *l[k].com(), *l[k].inertia());
    let roll = (Vec3::zeros(), dsguard::frames::Mat3::identity(), Vec3::x());
    let small = (1.0, Vec3::zeros(), dsguard::frames::Mat3::identity() * 0.01);
    let m7 = dsguard::RobotModel::<7>::try_from_parts(
        (b.mass(), *b.com(), *b.inertia()),
        [
            joint(0),
            joint(1),
            joint(2),
            roll,
            joint(3),
            joint(4),
            joint(5),
        ],
        [link(0), link(1), link(2), small, link(3), link(4), link(5)],
        (*m6.ee().point(), *m6.ee().rot()),
    )
    .unwrap();
    let arm7 = SpatialArm::try_new(m7, dsguard::Task::FULL).unwrap();
    let q7 = [0.3, -0.7, 1.1, 0.2, 0.4, -0.9, 0.6];
    let mut probe = arm7.clone();
    probe.update(&q7).unwrap();
    let s7 = probe.s();
    assert!(s7 > 0.0);
    let (mode, tm) = run(arm7, q7, 0.1 * s7);
    assert_eq!(tm, 20);
    assert!(
        matches!(mode, Mode::Track | Mode::Stop | Mode::Fault),
        "{mode:?}"
    );
}

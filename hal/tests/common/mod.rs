//! Testbench: the executive against the mock HAL, a hand-advanced clock and
//! a kinematic truth vehicle (perfect rate servos; base attitude from the
//! momentum equation with the true `h`).
#![allow(dead_code)]

use dsguard::frames::{Attitude, Vec3};
use dsguard::margin::{MarginConfig, MarginParams};
use dsguard_hal::executive::arm::{Arm, PlanarArm, SpatialArm};
use dsguard_hal::executive::{Config, Executive, Limits, Mode, PathSpec, TickReport};
use dsguard_hal::mock::MockHal;
use dsguard_hal::msg::state_flags;
use dsguard_hal::traits::{AttitudeSample, JointSample, StateSample};

pub const PERIOD_NS: u64 = 10_000_000; // 100 Hz
pub const DT: f64 = 0.01;

#[derive(Clone)]
pub struct Bench<const N: usize, A: Arm<N>> {
    pub exec: Executive<N, A>,
    pub hal: MockHal<N>,
    pub truth: A,
    pub q: [f64; N],
    pub qdot: [f64; N],
    pub base: Attitude,
    pub h: Vec3,
    pub seq: u64,
    /// Commands sent, one per tick.
    pub cmds: Vec<[f64; N]>,
    /// True S after each tick's motion.
    pub s_true: Vec<f64>,
    pub reports: Vec<TickReport>,
    /// True joint angles after each tick's motion.
    pub q_hist: Vec<[f64; N]>,
    /// Whether `step` publishes a sample.
    pub publish: bool,
}

impl<const N: usize, A: Arm<N>> Bench<N, A> {
    pub fn new(cfg: Config<N>, arm: A, q: [f64; N], base: Attitude, h: Vec3) -> Self {
        Bench {
            exec: Executive::new(cfg, arm.clone()).expect("config"),
            hal: MockHal::at(1_000_000_000),
            truth: arm,
            q,
            qdot: [0.0; N],
            base,
            h,
            seq: 0,
            cmds: Vec::new(),
            s_true: Vec::new(),
            reports: Vec::new(),
            q_hist: Vec::new(),
            publish: true,
        }
    }

    /// The true state as a sample pair stamped now.
    pub fn samples(&mut self) -> (JointSample<N>, AttitudeSample) {
        self.truth.update(&self.q).expect("truth eval");
        let w = self.truth.base_rate(&self.base, &self.h, &self.qdot);
        let t = self.hal.clock.peek();
        let seq = self.seq;
        self.seq += 1;
        (
            JointSample {
                seq,
                t_ns: t,
                flags: state_flags::FREE_FLOATING,
                q: self.q,
                qdot: self.qdot,
            },
            AttitudeSample {
                seq,
                t_ns: t,
                quat_wxyz: self.base.wxyz(),
                omega0_body: [w.x, w.y, w.z],
            },
        )
    }

    pub fn push(&mut self, j: JointSample<N>, a: AttitudeSample) {
        let s = StateSample {
            joints: j,
            attitude: a,
        };
        self.hal.state.push(s).expect("queue");
    }

    pub fn tick(&mut self) -> TickReport {
        let r = self.exec.tick(&mut self.hal);
        self.reports.push(r);
        r
    }

    /// Moves the truth one period under the last command (10 Euler substeps).
    pub fn apply(&mut self) {
        let cmd = self.hal.act.last.map(|c| c.qdot).unwrap_or([0.0; N]);
        self.qdot = cmd;
        let h = DT / 10.0;
        for _ in 0..10 {
            self.truth.update(&self.q).expect("truth eval");
            let w = self.truth.base_rate(&self.base, &self.h, &self.qdot);
            for (q, v) in self.q.iter_mut().zip(self.qdot.iter()) {
                *q += h * v;
            }
            let d = self.base.derivative(&w);
            let mut b = self.base.wxyz();
            b.iter_mut().zip(d.iter()).for_each(|(x, y)| *x += h * y);
            self.base = Attitude::normalize(b, 0.5).expect("attitude");
        }
        self.truth.update(&self.q).expect("truth eval");
        self.s_true.push(self.truth.s());
        self.q_hist.push(self.q);
        self.cmds.push(cmd);
    }

    /// One period: publish the truth, tick, move, advance the clock.
    pub fn step(&mut self) -> TickReport {
        if self.publish {
            let (j, a) = self.samples();
            self.push(j, a);
        }
        let r = self.tick();
        self.apply();
        self.hal.clock.advance_ns(PERIOD_NS);
        r
    }

    /// Steps until `done(mode)` or `max` ticks; returns the ticks run.
    pub fn run_until(&mut self, max: usize, done: impl Fn(Mode) -> bool) -> usize {
        for i in 0..max {
            let r = self.step();
            if done(r.mode) {
                return i + 1;
            }
        }
        max
    }

    /// Largest per-tick change of any commanded joint rate divided by its
    /// limit times the period (<= 1 when the limit holds).
    pub fn worst_accel_ratio(&self, from: usize, limit: &[f64; N]) -> f64 {
        let mut worst = 0.0_f64;
        for w in self
            .cmds
            .get(from.saturating_sub(1)..)
            .unwrap_or(&[])
            .windows(2)
        {
            for ((a, b), l) in w[0].iter().zip(w[1].iter()).zip(limit.iter()) {
                worst = worst.max((b - a).abs() / (l * DT));
            }
        }
        worst
    }
}

pub fn limits<const N: usize>(v: f64, a: f64, d: f64) -> Limits<N> {
    Limits {
        q_min: [-3.0; N],
        q_max: [3.0; N],
        v_max: [v; N],
        a_max: [a; N],
        decel: [d; N],
    }
}

pub fn config<const N: usize>(s0: f64, limits: Limits<N>, h: Vec3) -> Config<N> {
    let margin = MarginConfig::try_new(MarginParams::new(s0, 0.01)).expect("margin");
    // the library's defaults at 100 Hz (5 periods for a joint sample), an
    // attitude stale after 10 periods
    Config {
        att_stale_periods: 10,
        h,
        ..Config::new(PERIOD_NS, limits, margin)
    }
}

pub fn planar_arm() -> PlanarArm {
    PlanarArm::new(dsguard::robots::planar3().expect("planar3"))
}

pub fn spatial_arm() -> SpatialArm {
    SpatialArm::new(dsguard::robots::spatial6().expect("spatial6"))
}

pub fn line(dx: f64, dy: f64, t_f: f64) -> PathSpec {
    PathSpec {
        delta_r: Vec3::new(dx, dy, 0.0),
        delta_rot: Vec3::zeros(),
        sagitta: 0.0,
        bulge: Vec3::z(),
        t_f,
    }
}
pub mod spatial7;
pub mod toy;

/// The planner's parabola from the planar arm's pose at `q0`: 0.3 m along
/// x, -0.2 m along y, sagitta 0.08 m, the end-effector turning 0.2 rad,
/// 12 s.
pub fn parabola_from(q0: &[f64; 3]) -> dsguard::path::PlanarPath {
    use dsguard::path::{OrientationLaw, PlanarCurve, PlanarPath};
    let mut arm = planar_arm();
    arm.update(q0).expect("start");
    let p0 = arm.ee_pose(&Attitude::IDENTITY);
    let th0 = p0.att.yaw_z();
    PlanarPath::try_new(
        PlanarCurve::Parabola {
            a: [p0.r.x, p0.r.y],
            b: [p0.r.x + 0.3, p0.r.y - 0.2],
            sag: 0.08,
        },
        OrientationLaw::Linear {
            from: th0,
            to: th0 + 0.2,
        },
        12.0,
    )
    .expect("path")
}

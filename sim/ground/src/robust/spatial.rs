//! Spatial robust campaigns: for each attitude of the super-Fibonacci grid
//! over SO(3) ([`super_fibonacci`], the grid of `dsguard plan`), the share
//! of sampled systems of an `N`-joint arm (1..=7 joints, [`ArmCampaign`];
//! [`SpatialCampaign`] the 6-joint one) for which the motion stays clear,
//! following the plan's task (full pose, position, a row list; a redundant
//! arm with its redundant measure and the plan's null-space gain).
//!
//! A sampled system is the nominal one with the draws of sample `k`
//! (ChaCha8 stream `k` of the key `seed`, as for planar campaigns), in this
//! order: per body (base first, `N + 1` bodies) mass, CM x, y, z, inertia;
//! then `h` x, y, z; then the attitude error x, y, z; then the `N` encoder
//! biases; then per body the six inertia shape draws (for 6 joints the
//! order of the earlier 6-joint campaigns, draw for draw):
//!
//! ```text
//! m_k'   = m_k + (m_k mass_rel + mass_abs_k) z
//! c_k'   = c_k + com_abs_k [z, z, z]            (body frame)
//! I_k'   = I_k (1 + inertia_rel_k z), then its shape error (inertia_abs_k, super::deform_inertia)
//! h'     = h + h_abs [z, z, z]                  (inertial)
//! q_in'  = q_in ⊗ exp(e / 2),  e = attitude_deg [z, z, z]   (base frame, rad)
//! beta_j = encoder_bias_j z
//! ```
//!
//! Per-body lists take one value per body only for 4 or 7 bodies (3 or 6
//! joints), per-joint lists 3 or 6 values; other arms take one value for
//! every body or joint.
//!
//! For every grid attitude `q_in`, in grid order, the sampled system's own
//! [`SpatialPlanner`] (its model and momentum; the nominal problem's path,
//! margin, tolerance, IK seed, branch, task and null-space motion) solves
//! the initial configuration from `q_in'` (the end-effector put on the path
//! start in closed loop, the base where it truly is) and follows the path;
//! the attitude is *clear* when that run completes with a positive worst
//! margin. With an encoder bias the start configuration is the encoder
//! reading and the run is the biased control of [`super::biased`] (no
//! null-space motion: a null-space gain with a bias is refused), clear when
//! it keeps the true margin, the monitored `S(q + beta)` and the path
//! deviation bounds at each of [`MONITOR_NODES`] recorded nodes. An
//! unreachable start pose is not clear. With every dispersion zero the
//! sampled planner is the nominal one evaluating the same grid in the same
//! order, so it gives the nominal map bit for bit (the serial map that
//! [`crate::parallel::map_attitudes`] reproduces).
//!
//! The samples run on all cores ([`super::count`]); each sample's grid
//! runs in order on one thread (its planner's IK seed memory is the
//! serial one), so its verdicts depend only on `(seed, k)`.

use std::path::{Path, PathBuf};

use dsguard::follow::{join_state, Sample, Tolerance};
use dsguard::frames::Attitude;
use dsguard::ik::{Branch, IkLimits};
use dsguard::motion::NullSpace;
use dsguard::path::SpatialLine;
use dsguard::planner::spatial::{super_fibonacci, SpatialPlanner, SpatialProblem};
use dsguard::rotation::rotation_vector;
use dsguard::{PlanarModel, RobotModel, Task, Vec3};
use std::any::Any;

use super::{
    biased::{fly, BiasedSpatialFlow},
    invalid, normal_stream, perturb_body, Attitudes, Dispersion, Loaded, Parts, Report,
    RobustError, Shard, Tally, Verdict, Verdicts, MONITOR_NODES, SPATIAL_JOINTS,
};
use crate::plan::{self, PlanCliError};
use crate::plot::{self, ProbabilityMap, ProbabilityPanel};
use dsguard_files::urdf::StateVisitor;

/// Grid attitudes of a spatial campaign when the scenario gives none.
pub const DEFAULT_GRID: u32 = 200;

/// Most grid attitudes of a spatial campaign.
pub const MAX_GRID: u32 = 100_000;

/// The draws of one sample of an `N`-joint spatial arm (module doc),
/// standard normal; `N + 1` bodies, base first.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmDraws<const N: usize> {
    /// Per body (base first): mass, CM x, y, z, inertia.
    pub body: Vec<[f64; 5]>,
    /// Momentum, inertial x, y, z.
    pub h: [f64; 3],
    /// Initial attitude error, base x, y, z.
    pub attitude: [f64; 3],
    /// Joint encoder bias.
    pub bias: [f64; N],
    /// Per body: the inertia shape draws of [`super::deform_inertia`]
    /// (drawn last).
    pub shape: Vec<[f64; 6]>,
}

/// The draws of a 6-joint sample.
pub type SpatialDraws = ArmDraws<SPATIAL_JOINTS>;

impl<const N: usize> ArmDraws<N> {
    /// The draws of sample `k` under `seed`.
    pub fn of(seed: u64, k: u64) -> ArmDraws<N> {
        let mut z = normal_stream(seed, k);
        let mut body = vec![[0.0; 5]; N + 1];
        for v in body.iter_mut().flatten() {
            *v = z();
        }
        let h = [z(), z(), z()];
        let attitude = [z(), z(), z()];
        let bias = core::array::from_fn(|_| z());
        let mut shape = vec![[0.0; 6]; N + 1];
        for v in shape.iter_mut().flatten() {
            *v = z();
        }
        ArmDraws {
            body,
            h,
            attitude,
            bias,
            shape,
        }
    }
}

/// A spatial campaign of an `N`-joint arm (state size `D = N + 4`): the
/// problem, its task, its grid and dispersions.
#[derive(Clone, Debug)]
pub struct ArmCampaign<const N: usize, const D: usize> {
    model: RobotModel<N>,
    path: SpatialLine,
    h: Vec3,
    s0: f64,
    seed_q: [f64; N],
    branch: Option<Branch>,
    tol: Tolerance,
    task: Task,
    null: NullSpace,
    /// Grid attitudes (super-Fibonacci, grid order).
    pub attitudes: Vec<Attitude>,
    /// Confidence of the robust set.
    pub confidence: f64,
    /// The dispersions.
    pub dispersion: Dispersion,
    /// The control of biased samples.
    pub control: super::biased::Control,
    /// The scenario as named on the command line.
    pub scenario: String,
}

/// A spatial campaign of the 6-joint arm.
pub type SpatialCampaign = ArmCampaign<SPATIAL_JOINTS, 10>;

/// Takes the `N`-joint spatial model out of a loaded one (`Err`: what was
/// loaded instead).
struct PickSpatial<const N: usize>;

impl<const N: usize> StateVisitor for PickSpatial<N> {
    type Output = Option<RobotModel<N>>;
    fn planar<const M: usize, const E: usize>(self, _: &PlanarModel<M>, _: Task) -> Self::Output {
        None
    }
    fn spatial<const M: usize, const E: usize>(self, m: &RobotModel<M>, _: Task) -> Self::Output {
        (m as &dyn Any).downcast_ref::<RobotModel<N>>().copied()
    }
}

impl<const N: usize, const D: usize> ArmCampaign<N, D> {
    /// Reads a robust scenario over a spatial plan scenario of an `N`-joint arm.
    ///
    /// # Errors
    /// [`RobustError`].
    pub fn read(file: &Path) -> Result<Self, RobustError> {
        Self::from_loaded(Loaded::read(file)?, file)
    }

    /// The spatial campaign of a loaded scenario (`file` as named), with
    /// the plan's task and null-space motion.
    ///
    /// # Errors
    /// [`RobustError`]: not an `N`-joint spatial robot, a task the planner
    /// refuses, a null-space gain with an encoder bias, bad keys.
    pub fn from_loaded(l: Loaded, file: &Path) -> Result<Self, RobustError> {
        let task = l.task;
        let Parts {
            robot: model,
            robust: rs,
            plan: sc,
            s0,
            confidence,
            scenario,
            control,
        } = l.into_parts(file, N + 1, N, |m| {
            m.visit_state(task, PickSpatial::<N>).ok_or_else(|| {
                invalid(format!(
                    "this campaign takes {N}-joint spatial robots (got a {m})"
                ))
            })
        })?;
        if rs.scan.is_some() {
            return Err(invalid(
                "scan is the planar scan's size; spatial campaigns take grid",
            ));
        }
        let grid = rs.grid.unwrap_or(DEFAULT_GRID);
        if !(1..=MAX_GRID).contains(&grid) {
            return Err(invalid(format!(
                "grid must be in 1..={MAX_GRID} (got {grid})"
            )));
        }
        let setup = plan::spatial_setup(&sc, &model).map_err(RobustError::Plan)?;
        if setup.null.gain != 0.0 && !rs.dispersion.encoder_bias.is_zero() {
            return Err(RobustError::Plan(PlanCliError::Invalid(
                "spatial.null_gain: the biased control is modelled without a null-space motion; \
                 set null_gain = 0 or encoder_bias = 0"
                    .into(),
            )));
        }
        let c = ArmCampaign {
            model,
            path: setup.path,
            h: setup.h,
            s0,
            seed_q: setup.seed,
            branch: setup.branch,
            tol: setup.tol,
            attitudes: (0..grid).map(|i| super_fibonacci(i, grid)).collect(),
            confidence,
            dispersion: rs.dispersion,
            control,
            scenario,
            task,
            null: setup.null,
        };
        // The planner's own checks of the task, margin and seed.
        c.planner(&c.model, c.h)
            .map_err(|e| invalid(format!("plan: {e}")))?;
        Ok(c)
    }

    fn planner<'a>(
        &'a self,
        model: &'a RobotModel<N>,
        h: Vec3,
    ) -> Result<SpatialPlanner<'a, N, D>, dsguard::planner::PlanError> {
        SpatialPlanner::try_with_task(self.problem_of(model, h), self.task, self.null)
    }

    /// The nominal robot.
    pub fn model(&self) -> &RobotModel<N> {
        &self.model
    }
    /// The task the campaign follows.
    pub fn task(&self) -> Task {
        self.task
    }
    /// The nominal planning problem (the one `dsguard plan` maps).
    pub fn problem(&self) -> SpatialProblem<'_, N> {
        self.problem_of(&self.model, self.h)
    }
    fn problem_of<'a>(&'a self, model: &'a RobotModel<N>, h: Vec3) -> SpatialProblem<'a, N> {
        SpatialProblem {
            model,
            path: &self.path,
            h,
            s0: self.s0,
            tol: self.tol,
            seed: self.seed_q,
            branch: self.branch,
            ik: IkLimits::default(),
        }
    }
    /// The margin `S0` (kg³ m⁹).
    pub fn s0(&self) -> f64 {
        self.s0
    }

    /// The campaign with its dispersions replaced.
    pub fn with_dispersion(&self, d: Dispersion) -> Self {
        ArmCampaign {
            dispersion: d,
            ..self.clone()
        }
    }

    /// The system of draws `z` (`None`: the draw makes the model invalid).
    pub fn sampled_model(&self, z: &ArmDraws<N>) -> Option<RobotModel<N>> {
        let d = &self.dispersion;
        let zb = |k: usize| {
            let [zm, zx, zy, zz, zi] = z.body.get(k).copied().unwrap_or_default();
            let zs = z.shape.get(k).copied().unwrap_or_default();
            (zm, Vec3::new(zx, zy, zz), zi, zs)
        };
        let base = perturb_body(self.model.base(), 0, zb(0), d)?;
        let mut links = *self.model.links();
        for (k, b) in links.iter_mut().enumerate() {
            *b = perturb_body(b, k + 1, zb(k + 1), d)?;
        }
        RobotModel::try_new(base, *self.model.joints(), links, *self.model.ee()).ok()
    }

    /// The verdicts of the system of draws `z` (`None`: the nominal system)
    /// at every grid attitude, in grid order.
    pub fn verdicts(&self, z: Option<&ArmDraws<N>>) -> Vec<Verdict> {
        self.runs(z).iter().map(|t| t.verdict).collect()
    }

    /// The runs of the system of draws `z` (`None`: the nominal system) at
    /// every grid attitude, in grid order: the planner's run, or with an
    /// encoder bias the biased control of [`super::biased::fly`] from the
    /// planner's start configuration taken as the encoder reading.
    pub fn runs(&self, z: Option<&ArmDraws<N>>) -> Vec<Tally> {
        let n = self.attitudes.len();
        let d = &self.dispersion;
        let (model, h, err, bias) = match z {
            None => (self.model, self.h, None, None),
            Some(z) => match self.sampled_model(z) {
                Some(m) => (
                    m,
                    self.h + Vec3::from(z.h) * d.h_abs,
                    (d.attitude_deg != 0.0)
                        .then(|| Vec3::from(z.attitude) * d.attitude_deg.to_radians()),
                    (!d.encoder_bias.is_zero()).then(|| {
                        let b: [f64; N] =
                            core::array::from_fn(|j| d.encoder_bias.of(j) * z.bias[j]);
                        b
                    }),
                ),
                None => return vec![Verdict::Failed.into(); n],
            },
        };
        let Ok(mut planner) = self.planner(&model, h) else {
            return vec![Verdict::Failed.into(); n];
        };
        let mut nodes =
            vec![Sample::<D>::default(); if bias.is_some() { MONITOR_NODES } else { 0 }];
        self.attitudes
            .iter()
            .map(|att| {
                let start = match err {
                    Some(e) => att.mul(&Attitude::from_axis_angle(&e, e.norm())),
                    None => *att,
                };
                match bias {
                    None => match planner.evaluate(&start, &mut nodes) {
                        Ok((c, _)) if c.feasible() => Verdict::Clear.into(),
                        Ok(_) => Verdict::NotClear.into(),
                        Err(_) => Verdict::Failed.into(),
                    },
                    Some(b) => self.biased(&mut planner, &model, h, &start, &b, &mut nodes),
                }
            })
            .collect()
    }

    /// The run of a biased sample from `start`: the planner's start
    /// configuration is the encoder reading (the executive puts the
    /// end-effector it perceives on the path start), the true start is
    /// that minus the bias.
    fn biased(
        &self,
        planner: &mut SpatialPlanner<'_, N, D>,
        model: &RobotModel<N>,
        h: Vec3,
        start: &Attitude,
        bias: &[f64; N],
        nodes: &mut [Sample<D>],
    ) -> Tally {
        let Some(read) = planner.initial_q(start) else {
            return Verdict::NotClear.into();
        };
        let q0: [f64; N] = core::array::from_fn(|j| read[j] - bias[j]);
        let Ok(mut flow) = BiasedSpatialFlow::<N, D>::try_new(
            model,
            &self.path,
            h,
            self.task,
            *bias,
            self.control.feedback(),
        ) else {
            return Verdict::Failed.into();
        };
        let r = fly(
            &mut flow,
            &join_state::<N, D>(&q0, start),
            self.s0,
            self.path.t_f(),
            self.tol,
            &self.control,
            nodes,
        );
        Tally {
            verdict: r.verdict,
            deviation: r.deviation,
        }
    }
}

impl<const N: usize, const D: usize> Verdicts for ArmCampaign<N, D> {
    fn attitude_count(&self) -> usize {
        self.attitudes.len()
    }
    fn identity(&self) -> (&str, Dispersion, f64) {
        (&self.scenario, self.dispersion, self.confidence)
    }
    fn labels(&self) -> Attitudes {
        Attitudes::Spatial(self.attitudes.iter().map(Attitude::wxyz).collect())
    }
    fn sample_verdicts(&self, sample: Option<(u64, u64)>) -> Vec<Tally> {
        self.runs(sample.map(|(seed, k)| ArmDraws::<N>::of(seed, k)).as_ref())
    }
    fn control(&self) -> super::biased::Control {
        self.control
    }
}

/// Runs `samples` samples (those of `shard`) of a spatial campaign on all
/// cores, calling `progress(done, total)` as samples finish.
///
/// # Errors
/// [`RobustError::Invalid`] for zero samples.
pub fn run<const N: usize, const D: usize>(
    c: &ArmCampaign<N, D>,
    samples: u64,
    seed: u64,
    shard: Option<Shard>,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<Report, RobustError> {
    super::report(c, samples, seed, shard, progress)
}

/// Plots the probability on the attitude map (each grid attitude at its
/// rotation vector, x-y and x-z projections), the nominal set ringed;
/// returns the file written.
///
/// # Errors
/// [`RobustError`].
pub fn plot_probability_map(r: &Report, out: &Path, stem: &str) -> Result<PathBuf, RobustError> {
    let p = r
        .probability
        .as_ref()
        .ok_or_else(|| invalid("plot: a shard report has no probability"))?;
    let rv: Vec<Vec3> = r
        .attitudes_wxyz
        .iter()
        .map(|q| {
            Attitude::try_new(*q)
                .map(|a| rotation_vector(&a) * (180.0 / core::f64::consts::PI))
                .map_err(|e| invalid(format!("plot: attitude {q:?}: {e}")))
        })
        .collect::<Result<_, _>>()?;
    let panel = |title: &str, k: usize, axis: &str| ProbabilityPanel {
        title: title.into(),
        x_label: "rotation vector x (deg)".into(),
        y_label: format!("rotation vector {axis} (deg)"),
        points: rv
            .iter()
            .zip(p)
            .zip(&r.nominal_clear)
            .map(|((v, &pi), &ok)| (v.x, v[k], pi, ok))
            .collect(),
    };
    let robust = r.robust_set_index.as_ref().map_or(0, Vec::len);
    let file = out.join(format!("{stem}_probability_map.svg"));
    plot::probability_map(
        &file,
        &ProbabilityMap {
            title: format!(
                "{stem}: P(clear) over {} sampled systems (seed {}) per initial base attitude; \
                 robust (P >= {}) {robust}, nominal {} of {}",
                r.samples,
                r.seed,
                r.confidence,
                r.nominal_clear.iter().filter(|&&ok| ok).count(),
                r.attitudes_wxyz.len()
            ),
            confidence: r.confidence,
            panels: vec![
                panel("x-y projection", 1, "y"),
                panel("x-z projection", 2, "z"),
            ],
        },
        (1400, 620),
    )
    .map_err(|e| RobustError::Io(e.to_string()))?;
    Ok(file)
}

/// Runs the spatial campaign of a loaded scenario for the arm's size
/// (`dsguard robust`); a planar arm other than the 3-joint one with the
/// planar pose is refused.
pub struct Dispatch<'a> {
    /// The loaded scenario.
    pub loaded: Loaded,
    /// The scenario as named.
    pub file: &'a Path,
    /// Samples of the campaign.
    pub samples: u64,
    /// The key of the sample streams.
    pub seed: u64,
    /// The shard to run (`None`: all).
    pub shard: Option<Shard>,
    /// Progress callback `(done, total)`.
    pub progress: &'a (dyn Fn(u64, u64) + Sync),
}

impl StateVisitor for Dispatch<'_> {
    type Output = Result<Report, RobustError>;
    fn planar<const N: usize, const D: usize>(
        self,
        _: &PlanarModel<N>,
        task: Task,
    ) -> Self::Output {
        Err(invalid(format!(
            "planar campaigns take 3-joint planar robots with the planar pose task \
             (got a {N}-joint planar robot, task {task})"
        )))
    }
    fn spatial<const N: usize, const D: usize>(self, _: &RobotModel<N>, _: Task) -> Self::Output {
        let c = ArmCampaign::<N, D>::from_loaded(self.loaded, self.file)?;
        run(&c, self.samples, self.seed, self.shard, self.progress)
    }
}

//! `dsguard-flight`: the flight process. Runs the executive at a fixed rate
//! (or in lockstep with the simulator) over iceoryx2. Modes, reason codes
//! and the command line: docs/flight.md; the scenario format:
//! docs/scenarios.md ("Flight scenarios").

use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use dsguard::frames::Vec3;
use dsguard::margin::{MarginConfig, MarginParams};
use dsguard::model::{PlanarModel, RobotModel};
use dsguard::task::Task;
use dsguard_files::keys::{flight_period_ns, PerJoint, PlanarPathKeys};
use dsguard_files::urdf::{self, LoadOptions, Lock, ModelVisitor};
use dsguard_hal::executive::arm::{Arm, ClimbingArm, PlanarArm, SpatialArm};
use dsguard_hal::executive::plan::{Leg, Plan};
use dsguard_hal::executive::TickReport;
use dsguard_hal::executive::{defaults, reason, Config, Executive, Limits, Mode, PathSpec};
use dsguard_hal::flight::{self, Exit, Hooks, LoopOptions, Pacing};
use dsguard_hal::iceoryx2::{cleanup_dead_nodes, Link};
use dsguard_hal::msg::{event_kind, Event};
use dsguard_hal::services::names_from_argument;
use iceoryx2::prelude::*;
use serde::Deserialize;

#[derive(Parser, Debug)]
#[command(
    name = "dsguard-flight",
    about = "dsguard flight process (executive over iceoryx2)",
    after_help = urdf::SIZES_HELP
)]
struct Cli {
    /// Robot: built-in planar3 or spatial6, or a URDF file of any supported
    /// size (default: the scenario's, else planar3).
    #[arg(long)]
    robot: Option<String>,
    /// URDF robot: the end-effector link (needed when the chain branches).
    /// Overrides the scenario's `ee_link`.
    #[arg(long, value_name = "LINK")]
    ee: Option<String>,
    /// URDF robot: hold a moving joint fixed at VALUE (rad, or m for a
    /// prismatic joint); repeatable; replaces the scenario's `lock`.
    #[arg(long, value_name = "JOINT=VALUE")]
    lock: Vec<Lock>,
    /// URDF robot: the task (full, position, or a comma list of twist rows
    /// vx,vy,vz,wx,wy,wz). Overrides the scenario's `task`.
    #[arg(long)]
    task: Option<String>,
    /// Scenario file (TOML); built-in defaults when absent.
    #[arg(long)]
    scenario: Option<std::path::PathBuf>,
    /// Control rate (Hz); overrides the scenario.
    #[arg(long)]
    rate: Option<f64>,
    /// Service-name prefix of the run (must match the simulator's).
    #[arg(long, default_value = "default")]
    prefix: String,
    /// Lockstep: tick once per vehicle state (the sim advances on each command).
    #[arg(long)]
    lockstep: bool,
    /// Real time on the flight's own clock (absolute deadlines) instead of
    /// ticking on each state's arrival.
    #[arg(long, conflicts_with = "lockstep")]
    fixed_rate: bool,
    /// Silence of the sim (ms) after which it is declared lost.
    #[arg(long, default_value_t = 500)]
    deadline_ms: u64,
    /// How long to wait for the first state (s) before giving up.
    #[arg(long, default_value_t = 30.0)]
    connect_timeout: f64,
    /// Exit this long (s) at rest after the path completed or a fault latched
    /// (negative: never; the process keeps holding, also once the simulator
    /// is lost, until SIGINT/SIGTERM or --max-time).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    exit_after: f64,
    /// Stop after this many seconds of running (0: no limit).
    #[arg(long, default_value_t = 0.0)]
    max_time: f64,
    /// Print a progress line every this many seconds (0: never).
    #[arg(long, default_value_t = 1.0)]
    progress: f64,
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields, default)]
struct PathToml {
    delta: [f64; 3],
    rotation: [f64; 3],
    sagitta: f64,
    bulge: [f64; 3],
}
impl Default for PathToml {
    fn default() -> Self {
        PathToml {
            delta: [0.3, -0.3, 0.0],
            rotation: [0.0; 3],
            sagitta: 0.0,
            bulge: [0.0, 0.0, 1.0],
        }
    }
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields, default)]
struct LimitsToml {
    q_min: PerJoint,
    q_max: PerJoint,
    v_max: PerJoint,
    a_max: PerJoint,
    decel: PerJoint,
}
impl Default for LimitsToml {
    fn default() -> Self {
        LimitsToml {
            q_min: PerJoint::One(-3.1),
            q_max: PerJoint::One(3.1),
            v_max: PerJoint::One(0.5),
            a_max: PerJoint::One(1.0),
            decel: PerJoint::One(1.0),
        }
    }
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields, default)]
struct MonitorToml {
    caution: f64,
    hysteresis: f64,
    reserve: f64,
    rate_tau: f64,
}
impl Default for MonitorToml {
    fn default() -> Self {
        MonitorToml {
            caution: MarginParams::CAUTION,
            hysteresis: MarginParams::HYSTERESIS,
            reserve: MarginParams::RESERVE,
            rate_tau: MarginParams::RATE_TAU,
        }
    }
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields, default)]
struct ControlToml {
    kp_pos: f64,
    kp_rot: f64,
    track_err_max: f64,
    done_tol: f64,
    settle_time: f64,
    /// Null-space climb of a redundant arm (`Config::null_gain`).
    null_gain: f64,
}
impl Default for ControlToml {
    fn default() -> Self {
        ControlToml {
            kp_pos: defaults::KP,
            kp_rot: defaults::KP,
            track_err_max: defaults::TRACK_ERR_MAX,
            done_tol: defaults::DONE_TOL,
            settle_time: defaults::SETTLE_TIME,
            null_gain: defaults::NULL_GAIN,
        }
    }
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields, default)]
struct ReplanToml {
    enabled: bool,
    max: u32,
    pred_dt: f64,
    piw_radius: f64,
}
impl Default for ReplanToml {
    fn default() -> Self {
        ReplanToml {
            enabled: true,
            max: defaults::MAX_REPLANS,
            pred_dt: defaults::PRED_DT,
            piw_radius: defaults::PIW_RADIUS,
        }
    }
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields, default)]
struct ValidationToml {
    stale_periods: u32,
    att_stale_periods: u32,
    quat_renorm_tol: f64,
    quat_min_norm: f64,
    actuator_failures: u32,
    rate_plausible: f64,
    base_rate_max: Option<f64>,
}
impl Default for ValidationToml {
    fn default() -> Self {
        ValidationToml {
            stale_periods: 5,
            att_stale_periods: 20,
            quat_renorm_tol: defaults::QUAT_RENORM_TOL,
            quat_min_norm: defaults::QUAT_MIN_NORM,
            actuator_failures: defaults::ACTUATOR_FAILURES,
            rate_plausible: defaults::RATE_PLAUSIBLE,
            base_rate_max: None,
        }
    }
}

#[derive(Deserialize, Debug, Clone)]
#[serde(deny_unknown_fields, default)]
struct Scenario {
    robot: Option<String>,
    /// URDF robot: the end-effector link.
    ee_link: Option<String>,
    /// URDF robot: joints held fixed (`{ joint = value }` or `["joint=value"]`).
    lock: Option<toml::Value>,
    /// URDF robot: the task (as `--task`).
    task: Option<String>,
    rate_hz: f64,
    t_f: f64,
    h: [f64; 3],
    s0: f64,
    path: PathToml,
    /// An absolute planar planner path, inertial, from the system CM (the
    /// plan scenario's `[path]` keys); it must start at the measured
    /// end-effector pose.
    planar_path: Option<PlanarPathKeys>,
    limits: LimitsToml,
    monitor: MonitorToml,
    control: ControlToml,
    replan: ReplanToml,
    validation: ValidationToml,
}
impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            robot: None,
            ee_link: None,
            lock: None,
            task: None,
            rate_hz: 100.0,
            t_f: 10.0,
            h: [0.0; 3],
            s0: 10.0,
            path: PathToml::default(),
            planar_path: None,
            limits: LimitsToml::default(),
            monitor: MonitorToml::default(),
            control: ControlToml::default(),
            replan: ReplanToml::default(),
            validation: ValidationToml::default(),
        }
    }
}

impl Scenario {
    fn config<const N: usize>(&self, rate: f64) -> Result<Config<N>, String> {
        let period_ns = flight_period_ns(rate)?;
        let m = &self.monitor;
        let margin = MarginConfig::try_new(MarginParams {
            s0: self.s0,
            caution: m.caution,
            hysteresis: m.hysteresis,
            reserve: m.reserve,
            rate_tau: m.rate_tau,
            latency: 1.0 / rate,
        })
        .map_err(|e| format!("monitor: {e}"))?;
        let l = &self.limits;
        let limits = Limits {
            q_min: l.q_min.array::<N>("limits.q_min")?,
            q_max: l.q_max.array::<N>("limits.q_max")?,
            v_max: l.v_max.array::<N>("limits.v_max")?,
            a_max: l.a_max.array::<N>("limits.a_max")?,
            decel: l.decel.array::<N>("limits.decel")?,
        };
        let (v, k, r) = (&self.validation, &self.control, &self.replan);
        // the library's defaults, overridden by every key the file sets
        let c = Config {
            stale_periods: v.stale_periods,
            att_stale_periods: v.att_stale_periods,
            quat_renorm_tol: v.quat_renorm_tol,
            quat_min_norm: v.quat_min_norm,
            kp_pos: k.kp_pos,
            kp_rot: k.kp_rot,
            track_err_max: k.track_err_max,
            done_tol: k.done_tol,
            settle_time: k.settle_time,
            null_gain: k.null_gain,
            h: Vec3::from(self.h),
            replan: r.enabled,
            max_replans: r.max,
            pred_dt: r.pred_dt,
            piw_radius: r.piw_radius,
            actuator_failures: v.actuator_failures,
            rate_plausible: v.rate_plausible,
            base_rate_max: v
                .base_rate_max
                .unwrap_or_else(|| limits.base_rate_bound(v.rate_plausible)),
            ..Config::new(period_ns, limits, margin)
        };
        c.validate().map_err(|e| format!("scenario: {e}"))?;
        Ok(c)
    }

    /// The relative path, checked ([`flight::scenario_path`]).
    fn spec(&self) -> Result<PathSpec, String> {
        let p = &self.path;
        flight::scenario_path(p.delta, p.rotation, p.sagitta, p.bulge, self.t_f)
            .map_err(|e| format!("scenario: {e}"))
    }
}

/// Re-arm on the ground's command, progress lines, the peer-lost message.
struct CliHooks<'a, F, const N: usize> {
    request_path: &'a F,
    every: f64,
    last: Instant,
    start: Instant,
}

impl<const N: usize, A: Arm<N>, F: Fn(&mut Executive<N, A>)> Hooks<N, A> for CliHooks<'_, F, N> {
    fn event(&mut self, exec: &mut Executive<N, A>, ev: &Event) {
        match ev.kind {
            event_kind::REARM_CMD => {
                eprintln!("[flight] re-arm command");
                exec.request_rearm();
                (self.request_path)(exec);
            }
            event_kind::ABORT_CMD => exec.request_abort(ev.code),
            _ => {}
        }
    }
    fn ticked(&mut self, exec: &Executive<N, A>, report: &TickReport, tick: u64, link: &Link<N>) {
        if self.every <= 0.0 || self.last.elapsed().as_secs_f64() < self.every {
            return;
        }
        self.last = Instant::now();
        let a = report.assessment;
        let c = exec.counters();
        eprintln!(
            "[flight] t {:7.2} s  tick {tick}  mode {:?}  S {:10.4}  dS/dt {:9.4}  margin {:?}  exec max {} us  slips {}  rejected {}  gaps {}",
            self.start.elapsed().as_secs_f64(),
            report.mode,
            a.map_or(f64::NAN, |a| a.s),
            a.map_or(f64::NAN, |a| a.s_rate),
            a.map(|a| a.state),
            link.exec_max_ns().max(exec.exec_max_ns()) / 1000,
            c.slips,
            c.rejected_total(),
            c.gaps,
        );
    }
    fn peer_lost(&mut self, dead: bool, silence: Duration) {
        eprintln!(
            "[flight] simulator {} for {} ms: safe state",
            if dead { "dead" } else { "silent" },
            silence.as_millis()
        );
    }
}

fn run<const N: usize, A: Arm<N>>(cli: &Cli, sc: &Scenario, arm: A) -> Result<ExitCode, String> {
    let rate = cli.rate.unwrap_or(sc.rate_hz);
    let cfg = sc.config::<N>(rate)?;
    let spec = sc.spec()?;
    // errors only (iceoryx2 warns, for one, that it runs without a config
    // file); RUST_LOG-style override through the environment
    set_log_level_from_env_or(LogLevel::Error);
    let node = NodeBuilder::new()
        .name(&NodeName::new("dsguard-flight").map_err(|e| format!("{e:?}"))?)
        .create::<ipc::Service>()
        .map_err(|e| format!("iceoryx2 node: {e:?}"))?;
    let (dead, removed) = cleanup_dead_nodes(&node);
    eprintln!("[flight] dead nodes at start: {dead}, cleaned: {removed}");
    let names = names_from_argument(&cli.prefix)?;
    let mut link = Link::<N>::open(&node, &names, !cli.lockstep).map_err(|e| e.to_string())?;
    let planner_plan = match &sc.planar_path {
        Some(pp) if arm.planar() => Some(Plan::single(Leg::from_planar_path(
            pp.build("planar_path", sc.t_f)?,
        ))),
        Some(_) => return Err("planar_path needs a planar robot".into()),
        None => None,
    };
    let request_path = |exec: &mut Executive<N, A>| match planner_plan {
        Some(p) => exec.request_start_plan(p),
        None => exec.request_start(spec),
    };
    let mut exec = Executive::new(cfg, arm).map_err(|e| format!("executive: {e}"))?;
    request_path(&mut exec);
    // the first wait installs the SIGINT/SIGTERM handler (iceoryx2 does it
    // lazily); from this line on a signal ends the process cleanly
    if node.wait(Duration::ZERO).is_err() {
        eprintln!("[flight] terminated while starting");
        return Ok(ExitCode::SUCCESS);
    }
    eprintln!(
        "[flight] waiting for the simulator (prefix '{}')",
        cli.prefix
    );
    match flight::wait_connected(
        &node,
        &mut link,
        Duration::from_secs_f64(cli.connect_timeout),
    ) {
        Ok(true) => {}
        Ok(false) => {
            eprintln!("[flight] terminated while waiting for the simulator");
            return Ok(ExitCode::SUCCESS);
        }
        Err(e) => return Err(format!("prefix '{}': {e}", cli.prefix)),
    }
    eprintln!(
        "[flight] simulator connected ({} Hz{})",
        rate,
        if cli.lockstep { ", lockstep" } else { "" }
    );
    let opt = loop_options(cli, rate);
    let mut hooks = CliHooks {
        request_path: &request_path,
        every: cli.progress,
        last: Instant::now(),
        start: Instant::now(),
    };
    let stats = flight::run(&node, &mut link, &mut exec, &opt, &mut hooks);
    let exit = match stats.exit {
        Exit::Ended | Exit::PeerLost if exec.mode() == Mode::Done => ExitCode::SUCCESS,
        Exit::Ended | Exit::PeerLost => ExitCode::from(2),
        Exit::WallLimit => ExitCode::from(3),
        Exit::Terminated => ExitCode::SUCCESS,
    };
    print_summary(&exec, &stats);
    Ok(exit)
}

/// The robot file's load options: the command line's `--ee`, `--lock`,
/// `--task` over the scenario's `ee_link`, `lock`, `task`.
fn load_options(cli: &Cli, sc: &Scenario) -> Result<LoadOptions, String> {
    let locks = if !cli.lock.is_empty() {
        cli.lock.clone()
    } else if let Some(v) = &sc.lock {
        urdf::locks_from_toml(v).map_err(|e| format!("scenario: lock: {e}"))?
    } else {
        Vec::new()
    };
    let task = match cli.task.as_ref().or(sc.task.as_ref()) {
        Some(t) => Some(urdf::parse_task(t)?),
        None => None,
    };
    Ok(LoadOptions {
        ee_link: cli.ee.clone().or_else(|| sc.ee_link.clone()),
        locks,
        task,
        ..LoadOptions::default()
    })
}

/// Flies a robot file: loaded by the simulator's loader (`dsguard-files`),
/// then the executive at the file's size and task.
fn fly_file(cli: &Cli, sc: &Scenario, file: &str) -> Result<ExitCode, String> {
    let path = std::path::Path::new(file);
    if !path.exists() {
        return Err(format!(
            "unknown robot '{file}': not a built-in robot (planar3, spatial6) and no such file"
        ));
    }
    let opts = load_options(cli, sc)?;
    let loaded = urdf::load_file(path, &opts).map_err(|e| format!("{}: {e}", path.display()))?;
    for w in &loaded.warnings {
        eprintln!("dsguard-flight: warning: {w}");
    }
    eprintln!(
        "[flight] {}: {} joints, task {}",
        path.display(),
        loaded.joint_count(),
        loaded.task()
    );
    loaded.visit(Fly { cli, sc })
}

/// The flight run as one body for every size of arm.
struct Fly<'a> {
    cli: &'a Cli,
    sc: &'a Scenario,
}

impl ModelVisitor for Fly<'_> {
    type Output = Result<ExitCode, String>;
    fn planar<const N: usize>(self, model: &PlanarModel<N>, task: Task) -> Self::Output {
        let arm = PlanarArm::try_new(*model, task).map_err(|e| format!("task: {e}"))?;
        run::<N, _>(self.cli, self.sc, arm)
    }
    fn spatial<const N: usize>(self, model: &RobotModel<N>, task: Task) -> Self::Output {
        let task_err = |e: dsguard::task::TaskError| format!("task: {e}");
        if self.sc.control.null_gain != 0.0 {
            // the null-space climb (outside the tick's no-panic proof)
            let arm = ClimbingArm::climbing(*model, task).map_err(task_err)?;
            return run::<N, _>(self.cli, self.sc, arm);
        }
        let arm = SpatialArm::try_new(*model, task).map_err(task_err)?;
        run::<N, _>(self.cli, self.sc, arm)
    }
}

/// The flight loop's settings from the command line.
fn loop_options(cli: &Cli, rate: f64) -> LoopOptions {
    let deadline = Duration::from_millis(cli.deadline_ms);
    LoopOptions {
        pacing: if cli.lockstep {
            Pacing::Lockstep {
                state_wait: deadline,
            }
        } else if cli.fixed_rate {
            Pacing::FixedRate
        } else {
            Pacing::StatePaced
        },
        peer_deadline: deadline,
        // exit_after seconds at rest, in ticks (negative: never)
        linger_ticks: if cli.exit_after < 0.0 {
            u64::MAX
        } else {
            (cli.exit_after * rate).ceil() as u64
        },
        // negative --exit-after: keep holding after the simulator is lost
        peer_lost_exit: cli.exit_after >= 0.0,
        max_wall: Duration::from_secs_f64(cli.max_time.max(0.0)),
    }
}

/// The one-line JSON summary on stdout.
fn print_summary<const N: usize, A: Arm<N>>(exec: &Executive<N, A>, stats: &flight::LoopStats) {
    let c = exec.counters();
    let f = exec.fault();
    println!(
        "{{\"outcome\":\"{:?}\",\"fault_code\":{},\"fault_tick\":{},\"fault_t\":{},\"s_at_fault\":{},\"strategy\":{},\"replans\":{},\"ticks\":{},\"exec_max_ns\":{},\"slips\":{},\"rejected\":{},\"gaps\":{},\"restarts\":{},\"missed\":{},\"hal_errors\":{},\"telemetry_lost\":{},\"events_lost\":{},\"t_plan\":{:.4}}}",
        exec.mode(),
        f.map_or(reason::NONE, |f| f.code()),
        f.map_or(-1, |f| f.tick as i64),
        // the fault's time (s) on the control clock: its tick times the period
        f.map_or("null".to_string(), |f| {
            format!("{}", f.tick as f64 * exec.config().period_ns as f64 * 1e-9)
        }),
        f.map_or("null".to_string(), |f| if f.s.is_finite() { format!("{}", f.s) } else { "null".into() }),
        exec.last_strategy(),
        c.replans,
        c.ticks,
        stats.exec_max_ns,
        c.slips,
        c.rejected_total(),
        c.gaps,
        c.restarts,
        c.missed,
        c.hal_errors,
        c.telemetry_lost,
        c.events_lost,
        exec.t_plan(),
    );
}

/// Longest accepted `--connect-timeout`, `--max-time`, `--progress` and
/// `|--exit-after|` (s): 1e7 s (115 days), as `dsguard-sim`'s durations.
const MAX_SECONDS: f64 = 1e7;

/// The seconds flags: finite, in `[0, MAX_SECONDS]` (`--exit-after` also
/// negative, down to `-MAX_SECONDS`: never).
fn check_seconds(cli: &Cli) -> Result<(), String> {
    for (flag, v, lo) in [
        ("--connect-timeout", cli.connect_timeout, 0.0),
        ("--max-time", cli.max_time, 0.0),
        ("--progress", cli.progress, 0.0),
        ("--exit-after", cli.exit_after, -MAX_SECONDS),
    ] {
        if !(v.is_finite() && (lo..=MAX_SECONDS).contains(&v)) {
            return Err(format!(
                "{flag} {v} s must be finite and within [{lo:e}, {MAX_SECONDS:e}] s"
            ));
        }
    }
    Ok(())
}

/// Reads and parses the scenario file, at most
/// [`dsguard_files::text::MAX_SCENARIO_BYTES`] of it.
fn read_scenario(p: &std::path::Path) -> Result<Scenario, String> {
    let text = dsguard_files::text::read_text_file(p, dsguard_files::text::MAX_SCENARIO_BYTES)?;
    toml::from_str::<Scenario>(&text).map_err(|e| format!("{}: {e}", p.display()))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // The prefix is part of six iceoryx2 service names: checked here, as
    // an argument, before a node exists or a peer is awaited.
    if let Err(e) = names_from_argument(&cli.prefix) {
        eprintln!("dsguard-flight: {e}");
        return ExitCode::from(1);
    }
    if let Err(e) = check_seconds(&cli) {
        eprintln!("dsguard-flight: {e}");
        return ExitCode::from(1);
    }
    let sc = match &cli.scenario {
        None => Scenario::default(),
        Some(p) => match read_scenario(p) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("dsguard-flight: scenario {e}");
                return ExitCode::from(64);
            }
        },
    };
    let robot = cli
        .robot
        .clone()
        .or_else(|| sc.robot.clone())
        .unwrap_or_else(|| "planar3".to_string());
    let builtin = matches!(robot.as_str(), "planar3" | "spatial6");
    let file_keys = cli.ee.is_some()
        || !cli.lock.is_empty()
        || cli.task.is_some()
        || sc.ee_link.is_some()
        || sc.lock.is_some()
        || sc.task.is_some();
    let res = match robot.as_str() {
        _ if builtin && file_keys => Err(format!(
            "{robot} is a built-in robot: --ee, --lock, --task (ee_link, lock, task) apply to robot files only"
        )),
        "planar3" => match dsguard::robots::planar3() {
            Ok(m) => run::<3, _>(&cli, &sc, PlanarArm::new(m)),
            Err(e) => Err(format!("planar3: {e}")),
        },
        "spatial6" => match dsguard::robots::spatial6() {
            Ok(m) => run::<6, _>(&cli, &sc, SpatialArm::new(m)),
            Err(e) => Err(format!("spatial6: {e}")),
        },
        file => fly_file(&cli, &sc, file),
    };
    match res {
        Ok(c) => c,
        Err(e) => {
            eprintln!("dsguard-flight: {e}");
            ExitCode::from(1)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seconds flags that are not finite or beyond any run are refused
    /// before anything starts; `--connect-timeout nan` and `--max-time
    /// 1e300` used to panic (exit 101) in `Duration::from_secs_f64`, and
    /// `--exit-after nan` / `--progress nan` were taken silently.
    #[test]
    fn seconds_flags_out_of_range_are_refused() {
        for (flag, value) in [
            ("--connect-timeout", "nan"),
            ("--connect-timeout", "inf"),
            ("--connect-timeout", "1e300"),
            ("--max-time", "nan"),
            ("--max-time", "1e300"),
            ("--exit-after", "nan"),
            ("--exit-after", "-1e300"),
            ("--progress", "nan"),
            ("--progress", "1e300"),
        ] {
            let cli = Cli::try_parse_from(["dsguard-flight", flag, value]).unwrap();
            let e = check_seconds(&cli).unwrap_err();
            assert!(e.contains(flag), "{flag} {value}: {e}");
        }
        for args in [
            &["dsguard-flight"][..],
            &["dsguard-flight", "--exit-after", "-1", "--max-time", "1e7"],
            &[
                "dsguard-flight",
                "--connect-timeout",
                "0",
                "--progress",
                "0",
            ],
        ] {
            let cli = Cli::try_parse_from(args).unwrap();
            assert_eq!(check_seconds(&cli), Ok(()), "{args:?}");
        }
    }

    /// An endless scenario file is refused after its first MiB instead of
    /// being read for ever (it used to hang and grow without bound).
    #[test]
    fn an_endless_scenario_is_refused() {
        let e = read_scenario(std::path::Path::new("/dev/zero")).unwrap_err();
        assert!(e.contains("longer than"), "{e}");
    }

    /// The scenario's path is checked when the file is read, before any
    /// connection: these used to fly and fault (EXTERNAL at tick 0 for the
    /// NaN and the chordless arc), or to turn the short way round.
    #[test]
    fn a_bad_path_is_a_scenario_error() {
        for (text, key) in [
            (
                "[path]\nrotation = [0.0, 0.0, 4.0]\n",
                "path.rotation turns by",
            ),
            (
                "[path]\ndelta = [nan, 0.0, 0.0]\n",
                "path.delta must be finite",
            ),
            (
                "[path]\ndelta = [0.0, 0.0, 0.0]\nsagitta = 0.1\n",
                "path: an arc",
            ),
            ("t_f = 1e300\n", "t_f must be finite"),
        ] {
            let sc: Scenario = toml::from_str(text).unwrap();
            let e = sc.spec().unwrap_err();
            assert!(e.starts_with(&format!("scenario: {key}")), "{text}: {e}");
        }
        let sc: Scenario = toml::from_str("").unwrap();
        assert_eq!(sc.spec().unwrap().t_f, 10.0);
    }
}

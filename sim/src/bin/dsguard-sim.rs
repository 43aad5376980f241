//! `dsguard-sim`: the thrusters-off vehicle simulator as a process.
//!
//! Publishes the vehicle state and events, and takes joint-rate commands, over
//! the iceoryx2 services `dsguard/<prefix>/{state,cmd,event}`; logs the true
//! trajectory as CSV. Options, services and the truth log: docs/simulator.md.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use clap::Parser;
use dsguard_files::cli;
use dsguard_files::urdf::{self, LoadOptions, Lock};
use dsguard_sim::dynamics::Multibody;
use dsguard_sim::faults::FaultInjector;
use dsguard_sim::robot;
use dsguard_sim::runner::{self, Clock, RunConfig};
use dsguard_sim::scenario::SimScenario;
use dsguard_sim::vehicle::Vehicle;
use iceoryx2::prelude::{set_log_level_from_env_or, LogLevel, SignalHandlingMode};

/// Thrusters-off vehicle simulator: a free-floating spacecraft with a robot
/// arm, served over iceoryx2 to a flight process.
#[derive(Parser, Debug)]
#[command(version, after_help = urdf::SIZES_HELP)]
struct Cli {
    /// Robot: a built-in name (planar3, spatial6) or a URDF file of any supported size.
    /// Overrides the scenario's `robot`.
    #[arg(long)]
    robot: Option<String>,
    /// URDF robot: the end-effector link (needed when the chain branches).
    /// Overrides the scenario's `ee_link`.
    #[arg(long, value_name = "LINK")]
    ee: Option<String>,
    /// URDF robot: the task (full, position, or a comma list of twist rows
    /// vx,vy,vz,wx,wy,wz); checked against the joint count at load.
    /// Overrides the scenario's `task`.
    #[arg(long)]
    task: Option<String>,
    /// URDF robot: hold a moving joint fixed at VALUE (rad, or m for a prismatic joint),
    /// e.g. --lock finger_joint1=0; repeatable; replaces the scenario's `lock`.
    #[arg(long, value_name = "JOINT=VALUE")]
    lock: Vec<Lock>,
    /// Scenario file (TOML; format in docs/scenarios.md). Without it: built-in defaults.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Control rate (Hz). Overrides the scenario's `rate`.
    #[arg(long, allow_negative_numbers = true)]
    rate: Option<f64>,
    /// Lockstep clock: advance one period per answered state (deterministic).
    #[arg(long)]
    lockstep: bool,
    /// Service prefix: services are dsguard/<prefix>/{state,cmd,event}.
    #[arg(long, default_value = "default")]
    prefix: String,
    /// Write the truth trajectory to this CSV file.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Override the scenario duration (s).
    #[arg(long, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Seconds to wait for a state subscriber before starting (0: start at once).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    wait_subscriber: f64,
    /// Lockstep: seconds of the flight's silence (since its last command) after
    /// which each period waits one period for a command, then holds the last one.
    #[arg(long, default_value_t = dsguard_sim::runner::CMD_TIMEOUT_S, allow_negative_numbers = true)]
    cmd_timeout: f64,
    /// Real time: yield-spin the last MICROSECONDS before each deadline instead of sleeping.
    #[arg(long, default_value_t = 200)]
    spin_us: u64,
}

/// Longest accepted `--duration`, `--wait-subscriber`, `--cmd-timeout` (s).
const MAX_SECONDS: f64 = 1e7;
/// Longest accepted `--spin-us` (µs).
const MAX_SPIN_US: u64 = 1_000_000;

/// Why the run failed: a bad argument value (exit 2) or anything else,
/// bad files first among them (exit 1).
enum Failure {
    Arg(String),
    Other(String),
}

impl From<String> for Failure {
    fn from(m: String) -> Self {
        Failure::Other(m)
    }
}

fn seconds(what: &str, v: f64) -> Result<Duration, Failure> {
    if !(v.is_finite() && (0.0..=MAX_SECONDS).contains(&v)) {
        return Err(Failure::Arg(format!(
            "--{what} must be a finite number in [0, {MAX_SECONDS:e}] s (got {v:?})"
        )));
    }
    Duration::try_from_secs_f64(v)
        .map_err(|_| Failure::Arg(format!("--{what} must be a finite number >= 0 (got {v})")))
}

/// The argument values, checked before any file is read.
fn check_args(cli: &Cli) -> Result<(), Failure> {
    if let Some(d) = cli.duration {
        if !(d.is_finite() && d > 0.0 && d <= MAX_SECONDS) {
            return Err(Failure::Arg(format!(
                "--duration must be finite and in (0, {MAX_SECONDS:e}] s (got {d:?})"
            )));
        }
    }
    if let Some(r) = cli.rate {
        SimScenario::period_ns(r).map_err(|e| Failure::Arg(format!("--{e}")))?;
    }
    seconds("wait-subscriber", cli.wait_subscriber)?;
    seconds("cmd-timeout", cli.cmd_timeout)?;
    // The prefix becomes part of six iceoryx2 service names: check it
    // here, as an argument, not after start-up as an iceoryx2 error.
    dsguard_hal::services::names_from_argument(&cli.prefix).map_err(Failure::Arg)?;
    if cli.spin_us > MAX_SPIN_US {
        return Err(Failure::Arg(format!(
            "--spin-us must be at most {MAX_SPIN_US} (got {})",
            cli.spin_us
        )));
    }
    Ok(())
}

/// A built-in robot, or a URDF file read with `opts` (its warnings on
/// stderr, one line each).
fn load_robot(spec: &str, opts: &LoadOptions) -> Result<Multibody, String> {
    let path = std::path::Path::new(spec);
    if robot::BUILTIN_NAMES.contains(&spec) || !path.exists() {
        if !opts.locks.is_empty() || opts.ee_link.is_some() || opts.task.is_some() {
            return Err(format!(
                "{spec:?} is not a URDF file; lock, ee_link and task apply to robot files only"
            ));
        }
        return robot::resolve(spec);
    }
    let loaded = urdf::load_file(path, opts).map_err(|e| format!("{}: {e}", path.display()))?;
    cli::say_warnings("dsguard-sim", &loaded.warnings);
    cli::say(
        "dsguard-sim",
        &format!(
            "{}: {} joints ({}), task {}",
            path.display(),
            loaded.joint_count(),
            if loaded.model.is_planar() {
                "planar"
            } else {
                "spatial"
            },
            loaded.task()
        ),
    );
    Ok(robot::multibody_of(&loaded))
}

fn run(cli: Cli) -> Result<(), Failure> {
    check_args(&cli)?;
    let mut scenario = match &cli.scenario {
        Some(p) => SimScenario::load(p)?,
        None => SimScenario::default(),
    };
    if let Some(d) = cli.duration {
        scenario.duration = d;
    }
    let robot_name = cli
        .robot
        .clone()
        .or_else(|| scenario.robot.clone())
        .unwrap_or_else(|| "planar3".to_string());
    let task = match &cli.task {
        Some(t) => Some(urdf::parse_task(t).map_err(Failure::Arg)?),
        None => scenario.task,
    };
    let opts = LoadOptions {
        locks: if cli.lock.is_empty() {
            scenario.lock.clone()
        } else {
            cli.lock.clone()
        },
        ee_link: cli.ee.clone().or_else(|| scenario.ee_link.clone()),
        task,
        ..LoadOptions::default()
    };
    let mb = load_robot(&robot_name, &opts)?;
    let rate = cli.rate.unwrap_or(scenario.rate);
    let period_ns = SimScenario::period_ns(rate)?;
    let n = mb.n_joints();
    let vcfg = scenario
        .vehicle_config(n, period_ns)
        .map_err(|e| match &cli.scenario {
            Some(p) => format!("{}: {e}", p.display()),
            None => e,
        })?;
    let mut vehicle = Vehicle::new(mb, vcfg).map_err(|e| e.to_string())?;
    let mut faults = FaultInjector::new(scenario.fault_script(period_ns))?;
    let cfg = RunConfig {
        prefix: cli.prefix.clone(),
        clock: if cli.lockstep {
            Clock::Lockstep {
                cmd_timeout: seconds("cmd-timeout", cli.cmd_timeout)?,
            }
        } else {
            Clock::RealTime
        },
        steps: scenario.steps(period_ns),
        wait_subscriber: seconds("wait-subscriber", cli.wait_subscriber)?,
        signals: SignalHandlingMode::HandleTerminationRequests,
        spin: Duration::from_micros(cli.spin_us),
    };
    let mut truth = match &cli.truth {
        Some(p) => Some(BufWriter::new(
            File::create(p).map_err(|e| format!("{}: {e}", p.display()))?,
        )),
        None => None,
    };
    cli::say(
        "dsguard-sim",
        &format!(
        "{robot_name}, {n} joints, {rate} Hz ({} RK4 steps/period), {} steps, {}, services dsguard/{}/...",
        vehicle.substeps(),
        cfg.steps,
        if cli.lockstep { "lockstep" } else { "real time" },
        cli.prefix
    ),
    );
    let stop = AtomicBool::new(false);
    let result = runner::run(
        &mut vehicle,
        &mut faults,
        &cfg,
        truth.as_mut().map(|w| w as &mut dyn Write),
        &stop,
    );
    let summary = result.map_err(|e| e.to_string())?;
    cli::say(
        "dsguard-sim",
        &format!(
        "{} steps{}, {} states published, {} commands ({} rejected, {} timeouts, {} servo watchdog trips), {} events, {} missed deadlines (worst overrun {:.3} ms, {} resyncs)",
        summary.steps,
        if summary.interrupted {
            " (interrupted)"
        } else if summary.flight_gone {
            " (flight gone)"
        } else {
            ""
        },
        summary.published,
        summary.commands,
        summary.rejected,
        summary.cmd_timeouts,
        summary.watchdog_trips,
        summary.events,
        summary.deadline_misses,
        summary.max_overrun_ns as f64 * 1e-6,
        summary.resyncs
    ),
    );
    Ok(())
}

fn main() -> ExitCode {
    dsguard_sim::link::install_signal_handlers();
    cli::install_panic_hook("dsguard-sim");
    set_log_level_from_env_or(LogLevel::Error);
    let cli: Cli = match cli::parse_args("dsguard-sim") {
        Ok(c) => c,
        Err(code) => return code,
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Arg(e)) => {
            cli::say(
                "dsguard-sim",
                &format!("error: {e} (see dsguard-sim --help)"),
            );
            ExitCode::from(2)
        }
        Err(Failure::Other(e)) => {
            cli::say("dsguard-sim", &format!("error: {e}"));
            ExitCode::FAILURE
        }
    }
}

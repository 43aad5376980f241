//! The hardware-in-the-loop harness: the simulator and the flight process as
//! two processes over iceoryx2, driven and watched by a ground process.
//!
//! * [`case`]: the built-in cases (planar feasible / infeasible, spatial,
//!   a short line for fault tests), planned in code.
//! * [`flight`]: the flight role (the executive over `dsguard_hal::iceoryx2`).
//! * [`simrole`]: the simulator role on [`crate::runner`]'s loop (real time:
//!   with an observer measuring state→command latency and missed deadlines).
//! * [`proc`]: child processes (re-executing the current binary in a role),
//!   unique prefixes, a kill-on-drop guard.
//! * [`ground`]: telemetry and events, live lines, CSV log, SVG plots.
//! * [`labels`]: names and units of fault values, event values, strategies.
//! * [`mcap`]: the telemetry and event log as MCAP (JSON-schema channels).
//! * [`rig`]: the executive against the mock HAL with a kinematic plant (timing).
//! * [`user`]: the user's case, a robot file and a scenario file.
//!
//! A binary that hosts the roles calls [`role_main`] first in `main`.

pub mod case;
pub mod flight;
pub mod ground;
pub mod labels;
pub mod mcap;
pub mod proc;
pub mod rig;
pub mod simrole;
pub mod user;

use std::io::IsTerminal;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::prelude::SignalHandlingMode;

use case::Case;
use flight::{FlightOptions, FlightSummary};
use ground::Ground;
use proc::{ChildGuard, RoleArgs};
use simrole::{SimOptions, SimReport};

/// Poll interval of the ground process reading telemetry (the real-time
/// roles never poll: they sleep on iceoryx2 wake-up events, see
/// `dsguard_hal::services`). On this kind of VM, processes waking at a high
/// rate make the host freeze the whole guest for tens to hundreds of ms.
const GROUND_POLL: Duration = Duration::from_millis(2);

/// `SCHED_FIFO` priority asked for by the real-time roles (the flight one
/// above the simulator's would not matter: they run on different CPUs or
/// hand over by sleeping).
pub const REALTIME_PRIORITY: i32 = 50;

/// Runs a role when the command line asks for one (`--role ...`): returns
/// its exit code, or `None` for a normal start. Call it first in `main`.
pub fn role_main() -> Option<ExitCode> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let r = match RoleArgs::parse(&args) {
        Ok(None) => return None,
        Ok(Some(r)) => r,
        Err(e) => {
            eprintln!("role: {e}");
            return Some(ExitCode::from(64));
        }
    };
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let case = match Case::build(&r.case) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{} role: {e}", r.role);
            return Some(ExitCode::from(64));
        }
    };
    if !r.lockstep && std::env::var_os("DSGUARD_HIL_NO_FIFO").is_none() {
        if let Err(e) = proc::try_realtime_priority(REALTIME_PRIORITY) {
            eprintln!("{} role: running at normal priority ({e})", r.role);
        }
    }
    let res = if r.role == "sim" {
        let opt = SimOptions {
            prefix: r.prefix.clone(),
            rate_hz: r.rate_hz,
            lockstep: r.lockstep,
            duration: r.duration,
            faults: r.faults.clone(),
            signals: SignalHandlingMode::HandleTerminationRequests,
        };
        simrole::run(&case, &opt, &AtomicBool::new(false)).map(|s| s.to_line())
    } else {
        let mut opt = FlightOptions::new(&r.prefix, r.rate_hz, r.lockstep);
        opt.signals = SignalHandlingMode::HandleTerminationRequests;
        opt.progress = Duration::from_secs_f64(r.progress);
        opt.linger_ticks = r.linger;
        flight::run(&case, &opt).map(|s| s.to_line())
    };
    Some(match res {
        Ok(line) => {
            println!("{line}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{} role: {e}", r.role);
            ExitCode::FAILURE
        }
    })
}

/// Settings of one two-process run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Lockstep (deterministic) or real time.
    pub lockstep: bool,
    /// Simulated duration (s; 0 = the case's default).
    pub duration: f64,
    /// Fault tables for the simulator (TOML).
    pub faults: String,
    /// Print progress every this often (zero: never): a progress bar when
    /// standard error is a terminal, else a plain line each time.
    pub progress: Duration,
    /// Print a line per mode change and per event as they arrive.
    pub live: bool,
    /// Give up after this much wall time.
    pub timeout: Duration,
    /// Discard the children's standard error.
    pub quiet: bool,
    /// Flight ticks after Done or Fault before it ends (a timing run keeps
    /// the flight answering until the simulator stops).
    pub linger_ticks: u64,
    /// End the case early, cleanly, on SIGINT or SIGTERM to this process
    /// ([`interrupted`]; the binary's setting, off in tests).
    pub stop_on_signal: bool,
    /// After the first telemetry record, this long without one while the
    /// flight process lives (stopped or hung) ends the run as broken.
    pub silence: Duration,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            rate_hz: 100.0,
            lockstep: true,
            duration: 0.0,
            faults: String::new(),
            progress: Duration::from_millis(500),
            live: false,
            timeout: Duration::from_secs(600),
            quiet: false,
            linger_ticks: 20,
            stop_on_signal: false,
            silence: Duration::from_secs(30),
        }
    }
}

/// Latched once SIGINT or SIGTERM has reached the ground process.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Whether SIGINT or SIGTERM has reached this process (latched). The first
/// call installs the handler (iceoryx2's), so a binary that wants to end a
/// run cleanly on Ctrl-C calls it first thing; from then on the signal no
/// longer kills the process.
pub fn interrupted() -> bool {
    if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
        INTERRUPTED.store(true, Ordering::Relaxed);
    }
    INTERRUPTED.load(Ordering::Relaxed)
}

/// The outcome of one two-process run.
pub struct CaseRun {
    /// The case.
    pub case: Case,
    /// The flight process's summary.
    pub flight: FlightSummary,
    /// The simulator's report.
    pub sim: SimReport,
    /// Telemetry and events as received by the ground.
    pub ground: Ground,
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// The ground was interrupted (SIGINT or SIGTERM) and ended the run
    /// early; the record holds what happened until then.
    pub interrupted: bool,
}

/// A run that ended without both roles' reports (a child killed or
/// crashed, a role that failed, the timeout): why, and what the ground had
/// received until then, so that the record can still be written.
pub struct CaseFailure {
    /// What went wrong, one line.
    pub message: String,
    /// The case.
    pub case: Case,
    /// Telemetry and events received before the failure (`None` when the
    /// ground could not subscribe).
    pub ground: Option<Ground>,
}

impl From<Box<CaseFailure>> for String {
    fn from(f: Box<CaseFailure>) -> String {
        f.message
    }
}

/// Runs `case` with the simulator and the flight as two child processes
/// (this executable re-executed in its roles), the ground in this process.
/// With [`RunOptions::stop_on_signal`], SIGINT or SIGTERM ends the flight
/// and then the simulator with SIGTERM (each ends cleanly and reports), and
/// the run returns with [`CaseRun::interrupted`] set.
///
/// # Errors
/// Setup errors, a child that fails or ends without its report, or the
/// timeout: a [`CaseFailure`] that keeps what the ground received.
pub fn run_case(case: Case, opt: &RunOptions) -> Result<CaseRun, Box<CaseFailure>> {
    let prefix = proc::unique_prefix("h");
    let fail = |case: Case, ground: Option<Ground>, message: String| {
        Box::new(CaseFailure {
            message,
            case,
            ground,
        })
    };
    let mut ground = match Ground::open_for(&prefix, case.s_unit()) {
        Ok(g) => g,
        Err(e) => return Err(fail(case, None, e)),
    };
    let role = |r: &str| RoleArgs {
        role: r.into(),
        case: case.role_name(),
        prefix: prefix.clone(),
        rate_hz: opt.rate_hz,
        lockstep: opt.lockstep,
        duration: opt.duration,
        faults: if r == "sim" {
            opt.faults.clone()
        } else {
            String::new()
        },
        progress: 0.0,
        linger: opt.linger_ticks,
    };
    let t0 = Instant::now();
    let spawned = ChildGuard::spawn_self("sim", &role("sim").to_args(), opt.quiet).and_then(|s| {
        ChildGuard::spawn_self("flight", &role("flight").to_args(), opt.quiet).map(|f| (s, f))
    });
    let (mut sim, mut fl) = match spawned {
        Ok(p) => p,
        Err(e) => return Err(fail(case, Some(ground), e)),
    };
    let mut last = Instant::now();
    let mut live = Live::new(&case, opt);
    let mut stopped = false;
    let mut last_record = Instant::now();
    let sim_first = loop {
        if ground.poll() == 0 {
            // the telemetry buffer holds 4096 ticks: a 2 ms poll loses none and
            // keeps the machine's wake-up rate low (see GROUND_POLL)
            std::thread::sleep(GROUND_POLL);
        } else {
            last_record = Instant::now();
        }
        live.notices(&mut ground);
        if !opt.progress.is_zero() && last.elapsed() >= opt.progress {
            last = Instant::now();
            live.progress(&ground);
        }
        if fl.exited() {
            break false;
        }
        if opt.stop_on_signal && !stopped && interrupted() {
            // the flight first, so that it reports and leaves the arm holding
            live.say(&format!(
                "[{}] interrupted: ending the flight and the simulator",
                case.name
            ));
            stopped = true;
            let _ = fl.signal("TERM");
        }
        if sim.exited() && !stopped {
            break true;
        }
        if !ground.telemetry.is_empty() && last_record.elapsed() > opt.silence {
            live.finish();
            let m = format!(
                "{}: no telemetry for {:?} while the flight process runs (stopped or hung); both processes ended",
                case.name, opt.silence
            );
            return Err(fail(case, Some(ground), m));
        }
        if t0.elapsed() > opt.timeout {
            live.finish();
            let m = format!("{}: no end within {:?}", case.name, opt.timeout);
            return Err(fail(case, Some(ground), m));
        }
    };
    // the flight detects a lost simulator and ends on its own; give it time
    let (out, ok) = fl.finish(Duration::from_secs(if sim_first { 20 } else { 5 }));
    // drain what is still in flight
    let t_drain = Instant::now();
    while t_drain.elapsed() < Duration::from_millis(100) {
        if ground.poll() == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    live.notices(&mut ground);
    live.finish();
    let (sout, _) = sim.finish(Duration::ZERO);
    let flight = FlightSummary::parse(&out).map_err(|e| {
        format!(
            "flight process {}: {e}",
            if ok { "ended" } else { "failed" }
        )
    });
    let sim = SimReport::parse(&sout).map_err(|e| format!("simulator: {e}"));
    match (flight, sim) {
        (Ok(flight), Ok(sim)) => Ok(CaseRun {
            case,
            flight,
            sim,
            ground,
            wall_s: t0.elapsed().as_secs_f64(),
            interrupted: stopped,
        }),
        (f, s) => {
            let why: Vec<String> = [f.err(), s.err()].into_iter().flatten().collect();
            let m = format!(
                "{}: {}{}",
                case.name,
                if sim_first {
                    "the simulator ended first; "
                } else {
                    ""
                },
                why.join("; ")
            );
            Err(fail(case, Some(ground), m))
        }
    }
}

/// What the operator sees while a case runs: a line per mode change and
/// event ([`Ground::take_notices`]) and the progress, as a bar over flight
/// time (0 to the path duration, longer after a replan) when standard error
/// is a terminal, else as a plain line each progress interval.
struct Live {
    name: &'static str,
    lines: bool,
    bar: Option<indicatif::ProgressBar>,
}

impl Live {
    fn new(case: &Case, opt: &RunOptions) -> Live {
        let bar = (!opt.progress.is_zero() && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new((case.t_f * 10.0).ceil() as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template("[{prefix}] {bar:30} t {msg}  ({elapsed})")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_prefix(case.name);
            b
        });
        Live {
            name: case.name,
            lines: opt.live,
            bar,
        }
    }

    fn say(&self, line: &str) {
        match &self.bar {
            Some(b) => b.println(line),
            None => eprintln!("{line}"),
        }
    }

    fn notices(&mut self, g: &mut Ground) {
        let lines = g.take_notices();
        if self.lines {
            for l in lines {
                self.say(&format!("[{}] {l}", self.name));
            }
        }
    }

    fn progress(&self, g: &Ground) {
        match (&self.bar, g.telemetry.last()) {
            (Some(b), Some(t)) => {
                let pos = (t.t_plan.max(0.0) * 10.0) as u64;
                if pos > b.length().unwrap_or(0) {
                    b.set_length(pos);
                }
                b.set_position(pos);
                b.set_message(format!(
                    "{:.1} s  t_plan {:.1} s  mode {}  S {:.4e}",
                    t.t_ns as f64 * 1e-9,
                    t.t_plan,
                    flight::mode_name(t.exec_mode),
                    t.s
                ));
            }
            (None, _) => {
                if let Some(l) = g.progress_line(self.name) {
                    eprintln!("{l}");
                }
            }
            _ => {}
        }
    }

    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

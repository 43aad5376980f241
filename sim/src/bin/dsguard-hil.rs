//! `dsguard-hil`: the main job. Starts the simulator and the flight process
//! as two processes over iceoryx2 (this binary re-executed in its roles, a
//! unique service prefix per run) and runs the built-in cases: the planar
//! example path from a feasible and from an infeasible initial attitude, and
//! a spatial 6-joint line. Prints mode changes, stops, replans and faults as
//! they happen (and a progress bar on a terminal), then a summary table with
//! each case's expected outcome and a pass/fail verdict; exits 2 when a case
//! differs from its expectation. Writes the telemetry log (CSV and MCAP) and
//! plots (SVG) per case into `--out`. With `--scenario FILE` (and
//! `--robot FILE`) it runs the user's own robot and path instead, as one
//! lockstep case named `user` (`dsguard_sim::hil::user`).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use dsguard_files::cli;
use dsguard_hal::msg::event_kind;
use dsguard_sim::hil::case::{Case, PLANAR_FEASIBLE, PLANAR_INFEASIBLE, PLANAR_NO_SET, SPATIAL};
use dsguard_sim::hil::flight::{mode_name, FlightSummary};
use dsguard_sim::hil::labels::{describe_fault, fault_name, strategy_name};
use dsguard_sim::hil::{self, ground, role_main, run_case, CaseRun, RunOptions};

/// The robots and tasks a user's case takes; unlike the other tools the
/// harness has no `--task`: the task is the scenario's `task` key.
const HIL_SIZES_HELP: &str = concat!(
    "Robots (--robot, or the scenario's `robot`): ",
    dsguard_files::robots_help!(),
    ". Task (the scenario's `task` key): ",
    dsguard_files::tasks_help!(),
    ". Exit status: 0 every case passed, 2 a case differs from its expectation or did not run \
     to its end, 1 a setup error (bad arguments or files) or a record that could not be \
     written, 130 ended by SIGINT or SIGTERM (the record up to then is written)."
);

/// Hardware-in-the-loop main job: runs the built-in cases with the simulator
/// and the flight as two processes over iceoryx2 and says pass or fail.
#[derive(Parser, Debug)]
#[command(version, after_help = HIL_SIZES_HELP)]
struct Cli {
    /// The user's case: a scenario file (TOML: path, momentum, S0, initial
    /// state; see docs/hil.md) flown instead of the built-in cases.
    #[arg(long, conflicts_with = "cases")]
    scenario: Option<PathBuf>,
    /// The user's case: the robot file (URDF, any supported size); overrides
    /// the scenario's `robot`.
    #[arg(long, requires = "scenario")]
    robot: Option<String>,
    /// Output directory (created; one sub-directory per case).
    #[arg(long, default_value = "out/hil")]
    out: PathBuf,
    /// Cases to run (default: planar-feasible, planar-infeasible, planar-no-set, spatial;
    /// also: line).
    #[arg(long, value_delimiter = ',')]
    cases: Vec<String>,
    /// Real-time clock (fixed rate, absolute deadlines) instead of lockstep.
    #[arg(long)]
    realtime: bool,
    /// Control rate (Hz).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    rate: f64,
    /// Progress interval (s; 0 = none).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    progress: f64,
    /// Hide the children's diagnostics.
    #[arg(long)]
    quiet: bool,
}

fn fmt_outcome(r: &CaseRun) -> String {
    let f = &r.flight;
    if f.fault_code == 0 {
        mode_name(f.mode).to_string()
    } else {
        format!("{} ({})", mode_name(f.mode), fault_name(f.fault_code))
    }
}

/// CPU time per tick as `p50 / p99 / max` in µs, or `-` without samples.
fn fmt_cpu(f: &FlightSummary) -> String {
    if f.cpu_samples == 0 {
        return "-".into();
    }
    let us = |ns: u64| ns as f64 * 1e-3;
    format!(
        "{:.0} / {:.0} / {:.0}",
        us(f.cpu_ns[0]),
        us(f.cpu_ns[1]),
        us(f.cpu_ns[3])
    )
}

/// How the sequence of cases ended.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Ended {
    /// Every case ran to its end.
    Ran,
    /// A case's run broke (a peer killed or crashed, the timeout).
    Broke,
    /// SIGINT or SIGTERM.
    Interrupted,
}

/// Exit status of an interrupted run (128 + SIGINT, as a shell reports it).
const EXIT_INTERRUPTED: u8 = 130;

/// Runs the cases and prints the table; returns the exit status.
fn run(cli: Cli) -> Result<u8, String> {
    if !dsguard_files::keys::is_flight_rate(cli.rate) {
        return Err(format!(
            "--rate must be in (0, 10000] Hz (got {})",
            cli.rate
        ));
    }
    if !(cli.progress.is_finite() && (0.0..=1e6).contains(&cli.progress)) {
        return Err(format!(
            "--progress must be in [0, 1e6] s (got {})",
            cli.progress
        ));
    }
    let names: Vec<String> = if cli.cases.is_empty() {
        [PLANAR_FEASIBLE, PLANAR_INFEASIBLE, PLANAR_NO_SET, SPATIAL]
            .iter()
            .map(|s| s.to_string())
            .collect()
    } else {
        cli.cases.clone()
    };
    std::fs::create_dir_all(&cli.out).map_err(|e| format!("{}: {e}", cli.out.display()))?;
    let opt = RunOptions {
        rate_hz: cli.rate,
        lockstep: !cli.realtime,
        progress: Duration::from_secs_f64(cli.progress),
        live: true,
        quiet: cli.quiet,
        stop_on_signal: true,
        ..Default::default()
    };
    let mut runs = Vec::new();
    let cases: Vec<Result<Case, String>> = match &cli.scenario {
        // the user's case: its executive is built here once, so that a
        // configuration the flight role would refuse is a setup error
        Some(sc) => vec![Case::user(sc, cli.robot.as_deref()).and_then(|c| {
            hil::flight::check_config(&c, cli.rate)
                .map(|()| c)
                .map_err(|e| format!("{}: {e}", sc.display()))
        })],
        None => names.iter().map(|n| Case::build(n)).collect(),
    };
    let mut ended = Ended::Ran;
    let mut record_ok = true;
    let mut broke = None;
    for case in cases {
        let case = case?;
        if hil::interrupted() {
            cli::say(
                "dsguard-hil",
                &format!("interrupted: {} and the cases after it not run", case.name),
            );
            ended = Ended::Interrupted;
            break;
        }
        cli::say(
            "dsguard-hil",
            &format!("== {}: {}", case.name, case.planner_note),
        );
        cli::say(
            "dsguard-hil",
            &format!("== {}: expected: {}", case.name, case.expect.text),
        );
        let r = match run_case(case, &opt) {
            Ok(r) => r,
            Err(f) => {
                // the run broke (a peer killed or crashed, the timeout): keep
                // what the ground received and say where it is
                let note = match &f.ground {
                    Some(g) => {
                        let dir = cli.out.join(f.case.name);
                        let ending = format!("FAILED: {}", f.message);
                        match ground::write_record(&dir, &f.case, &g.telemetry, &g.events, &ending)
                        {
                            Ok(()) => format!("what the ground received is in {}", dir.display()),
                            Err(e) => format!("the record is incomplete: {e}"),
                        }
                    }
                    None => "nothing was recorded".to_string(),
                };
                cli::say("dsguard-hil", &format!("error: {}; {note}", f.message));
                broke = Some(format!("- did not run to its end: {}; {note}\n", f.message));
                ended = Ended::Broke;
                break;
            }
        };
        let dir = cli.out.join(r.case.name);
        let ending = if r.interrupted {
            format!(
                "INTERRUPTED by a signal in mode {} at tick {}",
                mode_name(r.flight.mode),
                r.flight.ticks.saturating_sub(1)
            )
        } else {
            format!("ended: {}", fmt_outcome(&r))
        };
        let (tm, ev) = (&r.ground.telemetry, &r.ground.events);
        if let Err(e) = ground::write_record(&dir, &r.case, tm, ev, &ending) {
            cli::say(
                "dsguard-hil",
                &format!("error: the record is incomplete: {e}"),
            );
            record_ok = false;
        }
        cli::say(
            "dsguard-hil",
            &format!(
                "== {}: {}{}{} after {} ticks ({:.1} s wall); files in {}",
                r.case.name,
                if r.interrupted { "interrupted in " } else { "" },
                mode_name(r.flight.mode),
                if r.flight.fault_code != 0 {
                    format!(
                        " at tick {}: {}",
                        r.flight.fault_tick,
                        describe_fault(
                            r.flight.fault_code,
                            &r.flight.fault_values,
                            r.case.s_unit()
                        )
                    )
                } else {
                    String::new()
                },
                r.flight.ticks,
                r.wall_s,
                dir.display()
            ),
        );
        let stop = r.interrupted;
        runs.push(r);
        if stop {
            ended = Ended::Interrupted;
            break;
        }
    }
    let mut table = String::from("\n");
    table.push_str(
        "| case | verdict | expected | outcome | ticks | t_plan end (s) | min margin sign(S0)(S-S0) | S0 | unit of S | replans | strategy | stops | telemetry rx / lost | rejected | exec max wall (us) | exec CPU p50 / p99 / max (us) | sim misses | wall (s) |\n",
    );
    table.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut all_ok = true;
    let mut faults = String::new();
    for r in &runs {
        let f = &r.flight;
        let (distinct, missing, _) = r.ground.tick_accounting(f.ticks);
        let t_end = r
            .ground
            .telemetry
            .iter()
            .map(|t| t.t_plan)
            .fold(0.0, f64::max);
        let stops = r.ground.events_of(event_kind::REPLAN_STARTED).len();
        // the verdict: the expected ending (mode, fault, stops), S never
        // beyond S0, at rest at the end, and no telemetry lost
        let pass = !r.interrupted
            && r.case
                .expect
                .met(f.mode, f.fault_code, stops, f.min_margin, f.safe_tick)
            && missing == 0;
        all_ok &= pass;
        table.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.2} | {:.4e} | {:e} | {} | {} | {} | {} | {} / {} | {} | {:.1} | {} | {} | {:.1} |\n",
            r.case.name,
            if r.interrupted {
                "INTERRUPTED"
            } else if pass {
                "PASS"
            } else {
                "FAIL"
            },
            r.case.expect.text,
            fmt_outcome(r),
            f.ticks,
            t_end,
            f.min_margin,
            r.case.s0,
            r.case.s_unit(),
            f.replans,
            strategy_name(f.strategy),
            stops,
            distinct,
            missing,
            f.rejected,
            f.exec_max_ns as f64 * 1e-3,
            fmt_cpu(f),
            r.sim.misses,
            r.wall_s
        ));
        if f.fault_code != 0 {
            faults.push_str(&format!(
                "- {}: fault at tick {}: {}\n",
                r.case.name,
                f.fault_tick,
                describe_fault(f.fault_code, &f.fault_values, r.case.s_unit())
            ));
        }
    }
    if let Some(b) = &broke {
        faults.push_str(b);
    }
    if !faults.is_empty() {
        table.push('\n');
        table.push_str(&faults);
    }
    if !cli.realtime {
        table.push_str("\nexec CPU: thread CPU time per tick (the software's own cost); exec max wall: wall clock around each tick (includes any time the machine did not run the process)\n");
    }
    table.push_str(&format!("\noutput: {}\n", cli.out.display()));
    // A closed stdout (`| head`) loses the table, nothing else: the status
    // still tells the outcome.
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_all(table.as_bytes()).and_then(|()| out.flush()) {
        if !cli::closed_pipe(&e) {
            return Err(format!("cannot write the table: {e}"));
        }
    }
    Ok(match ended {
        Ended::Interrupted => EXIT_INTERRUPTED,
        _ if !record_ok => 1,
        Ended::Broke => 2,
        Ended::Ran if !all_ok => 2,
        Ended::Ran => 0,
    })
}

fn main() -> ExitCode {
    if let Some(code) = role_main() {
        return code;
    }
    cli::install_panic_hook("dsguard-hil");
    // from here on SIGINT / SIGTERM end the run cleanly, with its record
    let _ = hil::interrupted();
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    // Status 2 means "a case differs": a bad command line is a setup error (1).
    let cli: Cli = match cli::parse_args_or("dsguard-hil", 1) {
        Ok(c) => c,
        Err(code) => return code,
    };
    match run(cli) {
        Ok(0) => ExitCode::SUCCESS,
        Ok(2) => {
            cli::say(
                "dsguard-hil",
                "a case differs from its expected outcome or did not run to its end",
            );
            ExitCode::from(2)
        }
        Ok(code) => ExitCode::from(code),
        Err(e) => {
            cli::say("dsguard-hil", &format!("error: {e}"));
            ExitCode::FAILURE
        }
    }
}

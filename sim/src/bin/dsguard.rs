//! `dsguard`: ground tool for free-floating space manipulators.
//!
//! ```text
//! dsguard eval      --robot FILE.urdf --configs FILE.json     S, J*, D, Dq per configuration (JSON)
//! dsguard workspace --robot FILE.urdf [--s0 S0] [--out DIR]   PIW/PDW radii (JSON), planar maps
//! ```
//!
//! Every failure prints one line `dsguard: error: ...` on stderr and exits
//! with status 2 (bad arguments) or 1 (bad files, failed evaluation).
#![deny(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::fmt;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use dsguard_sim::eval::{self, ConfigError};
use dsguard_sim::urdf::{self, LoadError, LoadOptions, LoadedRobot, PlanarMode};

/// Ground tool for dsguard: evaluates robots described in URDF.
#[derive(Debug, Parser)]
#[command(name = "dsguard", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print S, det J*, J* (inertial), D, Dq (base frame) and sigma_min for
    /// each configuration of a JSON file, as JSON.
    Eval(EvalArgs),
}

/// How to read the robot; shared by every subcommand.
#[derive(Debug, Args)]
struct RobotArgs {
    /// URDF file of the robot (root link = spacecraft base).
    #[arg(long, value_name = "FILE")]
    robot: PathBuf,
    /// End-effector link (default: the leaf link of the last moving body).
    #[arg(long, value_name = "LINK")]
    ee: Option<String>,
    /// Use the planar model (error if the robot is not a planar 3-joint arm);
    /// without it, planar arms are detected.
    #[arg(long)]
    planar: bool,
}

impl RobotArgs {
    fn load(&self) -> Result<LoadedRobot, CliError> {
        let opts = LoadOptions {
            ee_link: self.ee.clone(),
            planar: if self.planar {
                PlanarMode::Force
            } else {
                PlanarMode::Detect
            },
        };
        urdf::load_file(&self.robot, &opts).map_err(|e| CliError::Robot {
            path: self.robot.display().to_string(),
            err: e,
        })
    }
}

#[derive(Debug, Args)]
struct EvalArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// Configurations: {"configs": [{"q": [rad...], "quat_wxyz": [w, x, y, z]}]}.
    #[arg(long, value_name = "FILE.json")]
    configs: PathBuf,
}

/// Everything that ends the program with an error.
#[derive(Debug)]
enum CliError {
    Robot { path: String, err: LoadError },
    Configs(ConfigError),
    Output(String),
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Robot {
                err: err @ LoadError::Io { .. },
                ..
            } => write!(f, "robot: {err}"),
            CliError::Robot { path, err } => write!(f, "robot '{path}': {err}"),
            CliError::Configs(e) => write!(f, "{e}"),
            CliError::Output(m) => write!(f, "cannot write output: {m}"),
        }
    }
}

/// Writes `text` and a newline to stdout.
fn print_text(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}")
        .and_then(|()| out.flush())
        .map_err(|e| CliError::Output(e.to_string()))
}

/// A JSON array with one compact element per line.
fn json_lines<T: serde::Serialize>(items: &[T]) -> Result<String, CliError> {
    let lines = items
        .iter()
        .map(|r| serde_json::to_string(r).map_err(|e| CliError::Output(e.to_string())))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(format!("[\n{}\n]", lines.join(",\n")))
}

fn run_eval(args: &EvalArgs) -> Result<(), CliError> {
    let robot = args.robot.load()?;
    let configs = eval::read_configs(&args.configs).map_err(CliError::Configs)?;
    let records = eval::evaluate(&robot, &configs).map_err(CliError::Configs)?;
    print_text(&json_lines(&records)?)
}

fn run(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Eval(a) => run_eval(a),
    }
}

fn main() -> ExitCode {
    // A panic would be a bug; still report it on one line, without a trace.
    std::panic::set_hook(Box::new(|info| {
        let msg = info.to_string().replace('\n', " ");
        eprintln!("dsguard: internal error: {msg}");
    }));
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            use clap::error::ErrorKind as K;
            if matches!(e.kind(), K::DisplayHelp | K::DisplayVersion) {
                let _ = e.print();
                return ExitCode::SUCCESS;
            }
            let text = e.to_string();
            let first = if e.kind() == K::DisplayHelpOnMissingArgumentOrSubcommand {
                "missing subcommand"
            } else {
                text.lines()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("invalid arguments")
                    .trim_start_matches("error: ")
            };
            eprintln!("dsguard: error: {first} (see dsguard --help)");
            return ExitCode::from(2);
        }
    };
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dsguard: error: {e}");
            ExitCode::from(1)
        }
    }
}

//! `dsguard`: ground tool for free-floating space manipulators.
//!
//! ```text
//! dsguard eval      --robot FILE.urdf --configs FILE.json     S, J*, D, Dq per configuration (JSON)
//! dsguard workspace --robot FILE.urdf [--s0 S0] [--out DIR]   PIW/PDW radii (JSON), planar maps
//! dsguard plan      --scenario FILE.toml [--out DIR] [--json FILE|-]
//!                                                             feasible initial attitudes: report
//!                                                             (JSON, DIR/<name>.json), plots; a
//!                                                             short summary on stdout
//! ```
//!
//! Every failure prints one line `dsguard: error: ...` on stderr and exits
//! with status 2 (bad arguments) or 1 (bad files, failed evaluation). A
//! closed stdout (`| head`) ends the program quietly with status 0.
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::fmt;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use dsguard::Task;
use dsguard_files::cli;
use dsguard_files::urdf::{self, LoadError, LoadOptions, LoadedRobot, Lock, PlanarMode};
use dsguard_ground::eval::{self, ConfigFileError};
use dsguard_ground::plan::PlanCliError;
use dsguard_ground::plot::{self, Contour, GridField, HeatMap};
use dsguard_ground::workspace::{self, PlanarMap, Workspace, WorkspaceError};
use serde::Serialize;

/// Ground tool for dsguard: evaluates robots described in URDF, maps their
/// workspace and plans feasible initial base attitudes.
#[derive(Debug, Parser)]
#[command(name = "dsguard", version, after_help = urdf::SIZES_HELP)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print S, det J*, J* (inertial), D, Dq (base frame) and sigma_min for
    /// each configuration of a JSON file, as JSON.
    #[command(after_help = EVAL_SIZES)]
    Eval(EvalArgs),
    /// Print the PIW/PDW radii (least and greatest end-effector distance
    /// from the system CM on S = 0 and on S = S0) as JSON; for planar robots
    /// also write the map of S over (q1, q2) as SVG and CSV.
    #[command(after_help = WORKSPACE_SIZES)]
    Workspace(WorkspaceArgs),
    /// Plan feasible initial base attitudes for a scenario (TOML): the
    /// feasible intervals (planar) or the SO(3) map (spatial) as JSON, and
    /// SVG plots of S_min and of S along the path.
    #[command(after_help = PLAN_SIZES)]
    Plan(PlanArgs),
    /// Feasible initial attitudes under uncertainty (the planar scan or the
    /// spatial SO(3) grid): the share of sampled systems for which the
    /// motion stays clear, per attitude.
    Robust(RobustArgs),
    /// Merge the shard reports of `dsguard robust --shard` into the report
    /// of the unsharded run.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
struct RobustArgs {
    /// Robust scenario (TOML: `plan`, `scan` or `grid`, `confidence`, `[dispersion]`).
    #[arg(long, value_name = "FILE.toml")]
    scenario: PathBuf,
    /// Sampled systems K.
    #[arg(long, default_value_t = 100)]
    samples: u64,
    /// Key of the per-sample random streams.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run only the samples k with k mod n = i.
    #[arg(long, value_name = "i/n")]
    shard: Option<dsguard_ground::robust::Shard>,
    /// Directory of the report and the plot.
    #[arg(long, value_name = "DIR", default_value = "out/robust")]
    out: PathBuf,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
}

#[derive(Debug, Args)]
struct MergeArgs {
    /// The merged report (JSON).
    #[arg(long, value_name = "FILE.json")]
    out: PathBuf,
    /// Shard reports.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
}

/// `dsguard eval --help`: the sizes and tasks it takes.
const EVAL_SIZES: &str = "Robots: spatial arms of 1 to 7 joints, planar arms of 2 to 4 joints. \
Task (--task): full (default; planar [vx vy wz]), position (planar [vx vy]) or a list of rows \
vx,vy,vz,wx,wy,wz. S, det_jstar and sigma_min are the task's: with more joints than task rows \
the arm is redundant and S = det(D) sqrt(det(J*_t J*_t^T)) >= 0.";

/// `dsguard workspace --help`: the sizes it takes.
const WORKSPACE_SIZES: &str = "Robots: spatial arms of 1 to 7 joints, planar arms of 2 to 4 \
joints, with the task of --task. Whether S depends on the last joint is checked on sampled \
configurations; if it does, the last joint is gridded too. The S map plot is drawn only for a \
planar arm gridded over two joints (its level sets are curves); other sizes give the radii.";

/// `dsguard plan --help`: the sizes and tasks it takes.
const PLAN_SIZES: &str = "Robots: spatial arms of 3 to 7 joints and planar arms of 2 to 4 joints \
(a spatial path is followed with all of vx vy vz or none and all of wx wy wz or none, so a 1- or \
2-joint spatial arm has no task to plan; dsguard eval and dsguard workspace take it). \
Task (--task, else the scenario key `task`): full (planar [vx vy wz]), position (planar [vx vy]) \
or a row list whose linear rows vx,vy,vz and angular rows wx,wy,wz are each all or none. A \
redundant arm (more joints than task rows) needs s0 > 0; each attitude's initial configuration \
is the IK solution reached from spatial.ik_seed (planar: planar.seed; default: spatial all \
joints 0, planar 0.5 rad) and the null space is not searched; spatial.null_gain \
(planar.null_gain) adds the null-space climb of S along the path. Planar 2 joints [vx vy] and \
3 joints [vx vy wz] start from the closed-form IK (planar.elbow). Planar arms: scan (a) for every \
size; construction (b) and the reorientation only for 3 joints [vx vy wz].";

#[derive(Debug, Args)]
struct PlanArgs {
    /// Scenario file (TOML; format in docs/scenarios.md).
    #[arg(long, value_name = "FILE.toml")]
    scenario: PathBuf,
    /// Directory for the report and the plots (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out/plan")]
    out: PathBuf,
    /// Hold a moving joint of the robot at VALUE (rad, or m for a prismatic
    /// joint), replacing the scenario's `lock` list; repeatable.
    #[arg(long, value_name = "JOINT=VALUE")]
    lock: Vec<Lock>,
    /// The task, replacing the scenario's `task`: full (default; planar
    /// [vx vy wz]), position (planar [vx vy]) or a comma list of twist rows.
    #[arg(long, value_name = "TASK", value_parser = urdf::parse_task)]
    task: Option<Task>,
    /// Where the full JSON report goes: a file (its folder is created if
    /// missing), or `-` for stdout (then no summary is printed). Default:
    /// DIR/<scenario name>.json.
    #[arg(long, value_name = "FILE|-")]
    json: Option<PathBuf>,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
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
    /// Use the planar model (error naming the part if the robot is not a
    /// planar arm of 2 to 4 joints); without it, planar arms are detected.
    #[arg(long)]
    planar: bool,
    /// Hold a moving joint (revolute, continuous or prismatic) fixed at
    /// VALUE (rad, or m for a prismatic joint), e.g. a gripper finger:
    /// --lock finger_joint1=0; repeatable.
    #[arg(long, value_name = "JOINT=VALUE")]
    lock: Vec<Lock>,
    /// The task: full (default; planar [vx vy wz]), position (planar
    /// [vx vy]) or a comma list of twist rows, e.g. vx,vy,vz,wz.
    #[arg(long, value_name = "TASK", value_parser = urdf::parse_task)]
    task: Option<Task>,
}

impl RobotArgs {
    /// Loads the robot; its warnings go to stderr, one line each.
    fn load(&self) -> Result<LoadedRobot, CliError> {
        let opts = LoadOptions {
            ee_link: self.ee.clone(),
            planar: if self.planar {
                PlanarMode::Force
            } else {
                PlanarMode::Detect
            },
            locks: self.lock.clone(),
            task: self.task,
        };
        let robot = urdf::load_file(&self.robot, &opts).map_err(|e| CliError::Robot {
            path: self.robot.display().to_string(),
            err: e,
        })?;
        cli::say_warnings("dsguard", &robot.warnings);
        Ok(robot)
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

#[derive(Debug, Args)]
struct WorkspaceArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// Margin S0 (non-zero; its sign is the side of S to keep). Default:
    /// 10 % of the greatest S (or of the least S when S is never positive).
    // allow_hyphen_values, not allow_negative_numbers: clap's number test
    // refuses a negative exponent (`--s0 -2.5e-2` was "unexpected argument
    // '-2'").
    #[arg(long, value_name = "S0", allow_hyphen_values = true)]
    s0: Option<f64>,
    /// Grid points per gridded joint over [-pi, pi) (default by the number d
    /// of gridded joints: d = 1: 3600, 2: 360, 3: 48, 4: 20, 5: 16, 6: 8,
    /// 7: 6; the grid has n^d points; largest: d = 1: 1048576, 2: 4096, 3:
    /// 400, 4: 100, 5: 40, 6: 20, 7: 14).
    #[arg(long, value_name = "N")]
    grid: Option<usize>,
    /// Directory for the planar map files (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out")]
    out: PathBuf,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
}

/// Everything that ends the program with an error.
#[derive(Debug)]
enum CliError {
    Robot {
        path: String,
        err: LoadError,
    },
    Configs {
        path: String,
        err: ConfigFileError,
    },
    Workspace(WorkspaceError),
    Plan {
        scenario: String,
        err: Box<PlanCliError>,
    },
    Output(String),
    /// `dsguard robust` or `dsguard merge` failed.
    Robust(dsguard_ground::robust::RobustError),
    /// A bad argument value (exit status 2).
    Arg(String),
    /// stdout was closed by its reader: end quietly.
    ClosedPipe,
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Robot {
                err: err @ LoadError::Io { .. },
                ..
            } => write!(f, "robot: {err}"),
            CliError::Robot { path, err } => write!(f, "robot '{path}': {err}"),
            CliError::Configs {
                err: err @ ConfigFileError::Io { .. },
                ..
            } => write!(f, "{err}"),
            CliError::Configs { path, err } => write!(f, "configs '{path}': {err}"),
            CliError::Workspace(e) => write!(f, "workspace: {e}"),
            // Io and Toml errors name the file already.
            CliError::Plan { scenario, err } => match err.as_ref() {
                err @ (PlanCliError::Io(_) | PlanCliError::Toml(_)) => write!(f, "plan: {err}"),
                PlanCliError::Invalid(m) => write!(f, "plan: scenario '{scenario}': {m}"),
                err => write!(f, "plan: '{scenario}': {err}"),
            },
            CliError::Output(m) => write!(f, "cannot write output: {m}"),
            CliError::Robust(e) => write!(f, "robust: {e}"),
            CliError::Arg(m) => write!(f, "{m} (see dsguard --help)"),
            CliError::ClosedPipe => write!(f, "stdout closed"),
        }
    }
}

/// Writes `text` and a newline to stdout.
fn print_text(text: &str) -> Result<(), CliError> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{text}")
        .and_then(|()| out.flush())
        .map_err(|e| {
            if cli::closed_pipe(&e) {
                CliError::ClosedPipe
            } else {
                CliError::Output(e.to_string())
            }
        })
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
    let configs_err = |err| CliError::Configs {
        path: args.configs.display().to_string(),
        err,
    };
    let configs = eval::read_configs(&args.configs).map_err(configs_err)?;
    let records = eval::evaluate(&robot, &configs).map_err(configs_err)?;
    print_text(&json_lines(&records)?)
}

/// What `dsguard workspace` prints.
#[derive(Serialize)]
struct WorkspaceOutput<'a> {
    robot: &'a str,
    kind: &'a str,
    joints: &'a [String],
    ee_link: &'a str,
    s0_source: String,
    map: String,
    joint_limits: &'static str,
    #[serde(flatten)]
    workspace: &'a Workspace,
    files: Vec<String>,
    /// What the numbers above do not say on their own (absent when empty).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    warnings: Vec<String>,
}

/// The warnings of a finished workspace analysis: a margin beyond every
/// `S` sampled leaves the margin set empty, which alone reads like "no
/// margin to worry about" when the opposite holds.
fn workspace_warnings(ws: &Workspace) -> Vec<String> {
    let mut w = Vec::new();
    if ws.s0.abs() > ws.s_abs_max {
        w.push(format!(
            "S0 = {:e} is beyond every S sampled (|S| <= {:.6e}): no configuration keeps the \
             margin, and the margin set S = S0 is empty",
            ws.s0, ws.s_abs_max
        ));
    }
    w
}

/// Progress of a long stage on stderr: a bar per stage on a terminal
/// (indicatif), else a plain line when a stage starts and when it ends,
/// and at least every [`cli::PROGRESS_EVERY_MS`] between (a 1e8-point
/// grid takes minutes).
fn progress_printer(quiet: bool, command: &'static str) -> impl FnMut(&str, u64, u64) {
    use std::io::IsTerminal;
    let tty = std::io::stderr().is_terminal();
    let every = std::time::Duration::from_millis(cli::PROGRESS_EVERY_MS);
    let mut last_line = std::time::Instant::now();
    let mut last: (String, u64) = (String::new(), u64::MAX);
    let mut bar: Option<indicatif::ProgressBar> = None;
    move |stage: &str, done: u64, total: u64| {
        if quiet {
            return;
        }
        let pct = (done * 100).checked_div(total).unwrap_or(100);
        let new_stage = last.0 != stage;
        if !new_stage && last.1 == pct {
            return;
        }
        if tty {
            if new_stage {
                if let Some(b) = bar.take() {
                    b.finish();
                }
                let b = indicatif::ProgressBar::new(total);
                b.set_style(
                    indicatif::ProgressStyle::with_template(
                        "dsguard: {prefix}: {bar:30} {pos}/{len} ({elapsed}, eta {eta})",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                b.set_prefix(format!("{command}: {stage}"));
                bar = Some(b);
            }
            if let Some(b) = &bar {
                b.set_position(done);
                if done >= total {
                    b.finish();
                }
            }
        } else if new_stage || done >= total || last_line.elapsed() >= every {
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "dsguard: {command}: {stage}: {done}/{total}");
            last_line = std::time::Instant::now();
        }
        last = (stage.to_owned(), pct);
    }
}

fn io_err(what: &std::path::Path, e: impl fmt::Display) -> CliError {
    CliError::Output(format!("{}: {e}", what.display()))
}

/// Writes the planar map files; returns their paths.
fn write_planar_map(
    dir: &std::path::Path,
    name: &str,
    ws: &Workspace,
    map: &PlanarMap,
) -> Result<Vec<String>, CliError> {
    std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))?;
    let n = map.q.len();
    // Close the periodic domain with the row and column at +pi.
    let mut axis = map.q.clone();
    axis.push(std::f64::consts::PI);
    let at = |i: usize, j: usize| {
        map.s
            .get((j % n) * n + (i % n))
            .copied()
            .unwrap_or(f64::NAN)
    };
    let full = GridField {
        x: axis.clone(),
        y: axis.clone(),
        z: (0..=n)
            .flat_map(|j| (0..=n).map(move |i| (i, j)))
            .map(|(i, j)| at(i, j))
            .collect(),
    };
    let stride = n.div_ceil(120).max(1);
    let mut idx: Vec<usize> = (0..=n).step_by(stride).collect();
    if idx.last() != Some(&n) {
        idx.push(n);
    }
    let cells = GridField {
        x: idx.iter().map(|&i| axis[i]).collect(),
        y: idx.iter().map(|&i| axis[i]).collect(),
        z: idx
            .iter()
            .flat_map(|&j| idx.iter().map(move |&i| (i, j)))
            .map(|(i, j)| at(i, j))
            .collect(),
    };
    let svg = dir.join(format!("{name}_S_map.svg"));
    let heat = HeatMap {
        title: format!("{name}: S(q1, q2), singular and margin curves"),
        x_label: "q1 (rad)".into(),
        y_label: "q2 (rad)".into(),
        z_label: format!("S ({})", plot::S_UNIT_PLANAR),
        cells,
        contour_field: full,
        contours: vec![
            Contour {
                level: 0.0,
                label: "S = 0 (singular)".into(),
                color: [0, 0, 0],
            },
            Contour {
                level: ws.s0,
                label: format!("S = S0 = {:.4e} (margin)", ws.s0),
                color: [44, 160, 44],
            },
        ],
    };
    plot::heat_map(&svg, &heat, (900, 760)).map_err(|e| io_err(&svg, e))?;

    let csv = dir.join(format!("{name}_S_map.csv"));
    let mut text = String::from("q1_rad,q2_rad,S\n");
    for j in 0..n {
        for i in 0..n {
            text.push_str(&format!("{},{},{}\n", map.q[i], map.q[j], at(i, j)));
        }
    }
    std::fs::write(&csv, text).map_err(|e| io_err(&csv, e))?;

    let levels = dir.join(format!("{name}_levels.csv"));
    let mut text = String::from("set,level,q1_rad,q2_rad,r_min_m,r_max_m\n");
    for (set, level, pts) in [
        ("singular", 0.0, &map.singular),
        ("margin", ws.s0, &map.margin),
    ] {
        for p in pts {
            let (q1, q2) = (
                p.x.first().copied().unwrap_or(f64::NAN),
                p.x.get(1).copied().unwrap_or(f64::NAN),
            );
            text.push_str(&format!(
                "{set},{level},{q1},{q2},{},{}\n",
                p.r_min, p.r_max
            ));
        }
    }
    std::fs::write(&levels, text).map_err(|e| io_err(&levels, e))?;
    Ok([svg, csv, levels]
        .iter()
        .map(|p| p.display().to_string())
        .collect())
}

fn run_workspace(args: &WorkspaceArgs) -> Result<(), CliError> {
    // Argument values first (exit 2), before any file is read.
    if let Some(v) = args.s0 {
        if !v.is_finite() || v == 0.0 {
            return Err(CliError::Arg(format!(
                "--s0 {v}: must be finite and non-zero (S = 0 is the singular set)"
            )));
        }
    }
    if let Some(n) = args.grid {
        if !(4..=workspace::MAX_GRID_ANY).contains(&n) {
            return Err(CliError::Arg(format!(
                "--grid {n}: need 4..={} (less for more gridded joints)",
                workspace::MAX_GRID_ANY
            )));
        }
    }
    let robot = args.robot.load()?;
    if let Some(v) = args.s0 {
        // A redundant measure is never negative: S0 <= 0 would guard nothing
        // (the plan refuses the same margin).
        robot
            .task()
            .check_s0(robot.joint_count(), v)
            .map_err(|e| CliError::Arg(format!("--s0 {v}: {e}")))?;
    }
    let kind = if robot.model.is_planar() {
        "planar".to_owned()
    } else {
        format!("spatial{}", robot.joint_count())
    };
    let limited = robot
        .meta
        .joint_limits
        .iter()
        .any(|l| matches!(l, Some((lo, hi)) if hi - lo < std::f64::consts::TAU));
    if limited && !args.quiet {
        cli::say(
            "dsguard",
            "workspace: note: joint limits are not applied; every joint turns fully",
        );
    }
    let mut progress = progress_printer(args.quiet, "workspace");
    let (ws, map) =
        workspace::analyse(&robot, args.grid, args.s0, &mut progress).map_err(|e| match e {
            // The grid bound is known once the robot and its task are.
            WorkspaceError::BadGrid(n, d) => CliError::Arg(format!(
                "--grid {n}: need 4..={} for this arm ({d} gridded joints)",
                workspace::max_grid(d)
            )),
            e => CliError::Workspace(e),
        })?;
    if !args.quiet {
        let lj = &ws.last_joint;
        let how = if lj.independent {
            "does not depend on it: radii over it in closed form"
        } else {
            "depends on it: it is gridded too"
        };
        cli::say(
            "dsguard",
            &format!(
                "workspace: S vs the last joint: max relative change {:.2e} over {} samples \
                 (tol {:.0e}), {how}",
                lj.max_rel_change, lj.samples, lj.tol
            ),
        );
    }
    let s0_source = match args.s0 {
        Some(_) => "given (--s0)".to_owned(),
        None => {
            let note = format!(
                "default: {} x the peak of S on the side kept ({:.6e})",
                workspace::DEFAULT_S0_FRACTION,
                ws.s_peak
            );
            if !args.quiet {
                cli::say(
                    "dsguard",
                    &format!(
                        "workspace: no --s0 given; using S0 = {:.6e} ({note})",
                        ws.s0
                    ),
                );
            }
            note
        }
    };
    let (files, map_note) = match &map {
        Some(m) => (
            write_planar_map(&args.out, &robot.meta.name, &ws, m)?,
            "S map and level curves over (q1, q2)".to_owned(),
        ),
        None => (
            Vec::new(),
            format!(
                "no map: the level sets are {}-dimensional in {} gridded joints, not curves \
                 in a plane (a map is drawn for a planar arm gridded over 2 joints)",
                ws.gridded_joints.saturating_sub(1),
                ws.gridded_joints
            ),
        ),
    };
    let warnings = workspace_warnings(&ws);
    for w in &warnings {
        cli::say("dsguard", &format!("warning: workspace: {w}"));
    }
    let out = WorkspaceOutput {
        robot: &robot.meta.name,
        kind: &kind,
        joints: &robot.meta.joint_names,
        ee_link: &robot.meta.ee_link,
        s0_source,
        map: map_note,
        joint_limits: "not applied (full turns)",
        workspace: &ws,
        files,
        warnings,
    };
    let text = serde_json::to_string_pretty(&out).map_err(|e| CliError::Output(e.to_string()))?;
    print_text(&text)
}

/// Where `dsguard plan` writes its report: `None` for stdout (`--json -`),
/// else `--json FILE` or `DIR/<scenario name>.json`.
fn plan_report_file(args: &PlanArgs) -> Option<PathBuf> {
    let stem = args
        .scenario
        .file_stem()
        .map_or_else(|| "plan".into(), |s| s.to_string_lossy().into_owned());
    match &args.json {
        Some(p) if p.as_os_str() == "-" => None,
        Some(p) => Some(p.clone()),
        None => Some(args.out.join(format!("{stem}.json"))),
    }
}

/// Checks, before the plan runs, that its report can be written there: a
/// directory in the way is a bad argument, a missing folder is created (as
/// `--out` is). A plan can take minutes; its report must not be lost to a
/// path that was wrong from the start.
fn prepare_report_file(file: &std::path::Path) -> Result<(), CliError> {
    if file.is_dir() {
        return Err(CliError::Arg(format!(
            "report file '{}' is a directory: give a file name (--json FILE.json)",
            file.display()
        )));
    }
    match file.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).map_err(|e| io_err(dir, e))
        }
        _ => Ok(()),
    }
}

fn run_plan(args: &PlanArgs) -> Result<(), CliError> {
    let file = plan_report_file(args);
    if let Some(f) = &file {
        prepare_report_file(f)?;
    }
    let mut progress = progress_printer(args.quiet, "plan");
    let locks = (!args.lock.is_empty()).then_some(args.lock.as_slice());
    let mut warn = |w: &urdf::Warning| cli::say_warnings("dsguard", std::slice::from_ref(w));
    let report = dsguard_ground::plan::run_with_task(
        &args.scenario,
        &args.out,
        locks,
        args.task,
        &mut warn,
        &mut progress,
    )
    .map_err(|err| CliError::Plan {
        scenario: args.scenario.display().to_string(),
        err: Box::new(err),
    })?;
    let text =
        serde_json::to_string_pretty(&report).map_err(|e| CliError::Output(e.to_string()))?;
    let Some(file) = file else {
        return print_text(&text);
    };
    std::fs::write(&file, format!("{text}\n"))
        .map_err(|e| CliError::Output(format!("{}: {e}", file.display())))?;
    print_text(&plan_summary(&report, &file))
}

/// A few lines for the terminal: what was planned, the answer, the files.
fn plan_summary(r: &serde_json::Value, file: &std::path::Path) -> String {
    let mut s = format!(
        "{} ({}): S0 = {}, t_f = {} s\n",
        r["scenario"].as_str().unwrap_or("?"),
        r["robot"].as_str().unwrap_or("?"),
        r["s0"],
        r["t_f_s"]
    );
    if let Some(line) = r["s0_limits"]["summary"].as_str() {
        s.push_str(&format!("S0 = \"auto\" {line}\n"));
    }
    let frac = r["feasible_fraction"].as_f64().unwrap_or(f64::NAN);
    if r["kind"] == "planar" {
        let iv: Vec<String> = r["feasible"]
            .as_array()
            .map(|v| {
                v.iter()
                    .map(|i| {
                        format!(
                            "[{:.2}, {:.2}] deg",
                            i["lo_deg"].as_f64().unwrap_or(f64::NAN),
                            i["hi_deg"].as_f64().unwrap_or(f64::NAN)
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        s.push_str(&format!(
            "feasible initial base angles: {} ({:.1} % of the circle)\n",
            if iv.is_empty() {
                "none".into()
            } else {
                iv.join(", ")
            },
            // + 0.0 turns the -0.0 of an empty set into 0.0
            100.0 * frac + 0.0
        ));
        // The set is the scan's; say so when the second algorithm did not
        // check it (the report has the same under construction_b.error).
        if let Some(e) = r["construction_b"]["error"].as_str() {
            s.push_str(&format!("not cross-checked by construction (b): {e}\n"));
        }
        let ro = &r["reorientation"];
        if !ro.is_null() {
            let d = |o: &serde_json::Value| match o["duration_s"].as_f64() {
                Some(t) => format!(
                    "{:.1} s ({}, hold {:.1} s, to {:.2} deg, joint travel {:.2} rad)",
                    t,
                    o["kind"].as_str().unwrap_or("?"),
                    o["wait_s"].as_f64().unwrap_or(f64::NAN),
                    o["theta0_end_deg"].as_f64().unwrap_or(f64::NAN),
                    o["joint_travel_rad"].as_f64().unwrap_or(f64::NAN)
                ),
                None => format!("none ({})", o["reason"].as_str().unwrap_or("?")),
            };
            s.push_str(&format!(
                "reorientation from {:.2} deg: arm {}, wait {}; chosen: {}\n",
                ro["theta0_deg"].as_f64().unwrap_or(f64::NAN),
                d(&ro["arm"]),
                d(&ro["wait"]),
                if ro["chosen"].is_null() {
                    "none".into()
                } else {
                    d(&ro["chosen"])
                }
            ));
        }
    } else {
        s.push_str(&format!(
            "feasible grid attitudes: {} of {} ({:.1} %), reachable {}\n",
            r["feasible"],
            r["grid"],
            100.0 * frac + 0.0,
            r["reachable"]
        ));
        if let Some(q) = r["best"]["quat_wxyz"].as_array() {
            let q: Vec<String> = q
                .iter()
                .map(|x| format!("{:.4}", x.as_f64().unwrap_or(f64::NAN)))
                .collect();
            let q = q.join(", ");
            // With no feasible attitude the report's best is the least bad
            // one: never print it as "best" without saying so.
            if r["best"]["feasible"].as_bool() == Some(true) {
                s.push_str(&format!("best attitude (w, x, y, z): [{q}]\n"));
            } else {
                let outcome = r["best"]["outcome"].as_str().unwrap_or("unreachable");
                s.push_str(&format!(
                    "no feasible attitude; least bad (w, x, y, z): [{q}] (not feasible: \
                     {outcome}, worst margin {})\n",
                    r["best"]["worst_margin"]
                ));
            }
        }
        if let Some(line) = r["reorientation"]["summary"].as_str() {
            s.push_str(&format!("{line}\n"));
        }
    }
    s.push_str(&format!("report: {}\n", file.display()));
    if let Some(files) = r["files"].as_array() {
        for f in files {
            s.push_str(&format!("plot: {}\n", f.as_str().unwrap_or("?")));
        }
    }
    s.trim_end().to_string()
}

fn run(cli: &Cli) -> Result<(), CliError> {
    match &cli.command {
        Command::Eval(a) => run_eval(a),
        Command::Workspace(a) => run_workspace(a),
        Command::Plan(a) => run_plan(a),
        Command::Robust(a) if !dsguard_ground::robust::SAMPLES_RANGE.contains(&a.samples) => {
            Err(CliError::Arg(format!(
                "--{}",
                dsguard_ground::robust::samples_text(a.samples)
            )))
        }
        Command::Robust(a) => dsguard_ground::robust::cli_robust(
            &a.scenario,
            a.samples,
            a.seed,
            a.shard,
            &a.out,
            a.quiet,
        )
        .map_err(CliError::Robust)
        .and_then(|s| print_text(&s)),
        Command::Merge(a) => dsguard_ground::robust::cli_merge(&a.shards, &a.out)
            .map_err(CliError::Robust)
            .and_then(|s| print_text(&s)),
    }
}

/// Parses the command line; an argument error names the help of the
/// subcommand it belongs to (`dsguard plan --help`).
fn parse_args() -> Result<Cli, ExitCode> {
    use clap::CommandFactory;
    Cli::try_parse().map_err(|e| match cli::clap_error_line(&e) {
        None => ExitCode::SUCCESS,
        Some(msg) => {
            let cmd = Cli::command();
            let sub = std::env::args().skip(1).find(|a| !a.starts_with('-'));
            let help = match sub {
                Some(s) if cmd.get_subcommands().any(|c| c.get_name() == s) => {
                    format!("dsguard {s} --help")
                }
                _ => "dsguard --help".to_string(),
            };
            cli::say("dsguard", &format!("error: {msg} (see {help})"));
            ExitCode::from(2)
        }
    })
}

fn main() -> ExitCode {
    // A panic would be a bug; still report it on one line, without a trace.
    cli::install_panic_hook("dsguard");
    let cli: Cli = match parse_args() {
        Ok(c) => c,
        Err(code) => return code,
    };
    match run(&cli) {
        Ok(()) | Err(CliError::ClosedPipe) => ExitCode::SUCCESS,
        Err(e @ CliError::Arg(_)) => {
            cli::say("dsguard", &format!("error: {e}"));
            ExitCode::from(2)
        }
        Err(e) => {
            cli::say("dsguard", &format!("error: {e}"));
            ExitCode::from(1)
        }
    }
}

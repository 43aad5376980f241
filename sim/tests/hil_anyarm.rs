//! The user's own arm flown end to end in the two-process harness
//! (`harness = false`: this binary runs its cases itself and hosts the
//! sim/flight roles it re-executes):
//!
//! * the 7-joint Kinova Gen3 on its bus (`robots/gen3_7dof_spacecraft.urdf`,
//!   full task, redundant) flies the scenario `tests/robots/gen3_7dof_hil.toml`
//!   in lockstep to Done, `S` (the redundant measure, >= 0) above `S0` in
//!   every tick, every tick's telemetry received, 7 joints on the wire, the
//!   end-effector moved by the path's displacement about the fixed system
//!   CM (inertial, within the completion tolerance);
//! * `dsguard-hil --robot tests/robots/user_arm.urdf --scenario
//!   tests/robots/user_arm_hil.toml` (a 4-joint arm, position task): exit
//!   0, a PASS row, the telemetry CSV and MCAP and the plots written; the
//!   same with an expectation the run does not meet: exit 2 and a FAIL row;
//! * the planar 3-joint arm (`robots/planar3.urdf`) without `attitude`, on
//!   a line and on an arc: the planar planner picks the base angle, the
//!   lockstep run ends Done with `S` beyond `S0`, its smallest margin
//!   within 2 % of the planner's prediction and the end point where the
//!   path ends; and the planner's path equals the executive's reference
//!   pose for pose (lines and arcs of either sagitta sign and bulge side).

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Duration;

use dsguard::frames::{Attitude, Vec3};
use dsguard::PlanarEvaluation;
use dsguard_hal::executive::arm::Pose;
use dsguard_hal::executive::plan::Reference;
use dsguard_hal::executive::{Mode, PathSpec};
use dsguard_hal::msg::Telemetry;
use dsguard_sim::hil::case::{Case, CasePath};
use dsguard_sim::hil::user::{planar_relative_path, BUILTIN_V_MAX};
use dsguard_sim::hil::{role_main, run_case, CaseRun, RunOptions};

type TestResult = Result<(), String>;
type TestCase = (&'static str, fn() -> TestResult);

macro_rules! check {
    ($cond:expr, $($fmt:tt)+) => {
        let ok: bool = $cond;
        if !ok {
            return Err(format!("{}: {}", stringify!($cond), format!($($fmt)+)));
        }
    };
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

fn gen3_case(scenario: &str) -> Result<Case, String> {
    let r = root();
    Case::user(
        &r.join(scenario),
        Some(
            &r.join("robots/gen3_7dof_spacecraft.urdf")
                .display()
                .to_string(),
        ),
    )
}

fn gen3_7dof_lockstep() -> TestResult {
    let case = gen3_case("tests/robots/gen3_7dof_hil.toml")?;
    check!(
        case.planner_note.contains("from the scenario"),
        "{}",
        case.planner_note
    );
    fly_gen3(case)
}

/// Without `attitude` the planner picks the start: feasible with a
/// positive predicted margin, and the lockstep run keeps `S` above `S0`.
fn gen3_7dof_planned_attitude() -> TestResult {
    let case = gen3_case("tests/robots/gen3_7dof_hil_planned.toml")?;
    check!(
        case.planner_note.contains("from the ground planner"),
        "{}",
        case.planner_note
    );
    check!(
        case.predicted_margin.is_finite() && case.predicted_margin > 0.0,
        "predicted margin {}",
        case.predicted_margin
    );
    let norm = case.quat0.iter().map(|v| v * v).sum::<f64>().sqrt();
    check!((norm - 1.0).abs() < 1e-9, "quat0 norm {norm}");
    // the children rebuild the same case from the resolved scenario
    let again = Case::build(&case.role_name())?;
    check!(
        again.quat0 == case.quat0 && again.q0 == case.q0 && again.s0 == case.s0,
        "child case differs: {:?} {:?} {} vs {:?} {:?} {}",
        again.quat0,
        again.q0,
        again.s0,
        case.quat0,
        case.q0,
        case.s0
    );
    eprintln!("gen3 planned: {}", case.planner_note);
    fly_gen3(case)
}

/// No feasible attitude (an `S0` beyond every start): a clear error
/// before any flight.
fn gen3_7dof_no_feasible_attitude() -> TestResult {
    let r = root();
    let text = std::fs::read_to_string(r.join("tests/robots/gen3_7dof_hil_planned.toml"))
        .map_err(|e| e.to_string())?
        .replace("s0_fraction = 0.1", "s0 = 1e30")
        .replace("grid = 24", "grid = 4");
    let urdf = r.join("robots/gen3_7dof_spacecraft.urdf");
    match Case::user_from_text(&text, Some(&urdf.display().to_string())) {
        Ok(c) => Err(format!("a case was built: {}", c.planner_note)),
        Err(e) => {
            check!(e.contains("no feasible initial attitude"), "{e}");
            Ok(())
        }
    }
}

/// The flight configuration takes the URDF's `<limit>` ranges; joints
/// without one keep the cable-wrap bound; a q0 outside them is refused.
fn urdf_limits_in_flight_config() -> TestResult {
    let case = gen3_case("tests/robots/gen3_7dof_hil.toml")?;
    let cfg = case.flight_config::<7>(100.0)?;
    let wrap = 4.0 * std::f64::consts::PI;
    // robots/gen3_7dof_spacecraft.urdf: joints 2, 4, 6 limited, the odd
    // ones continuous
    let expect = [wrap, 2.41, wrap, 2.66, wrap, 2.23, wrap];
    for (i, e) in expect.iter().enumerate() {
        check!(
            (cfg.limits.q_max[i] - e).abs() < 1e-12 && (cfg.limits.q_min[i] + e).abs() < 1e-12,
            "joint {}: [{}, {}], expected +-{e}",
            i + 1,
            cfg.limits.q_min[i],
            cfg.limits.q_max[i]
        );
    }
    let r = root();
    let text = std::fs::read_to_string(r.join("tests/robots/gen3_7dof_hil.toml"))
        .map_err(|e| e.to_string())?
        .replace("1.6, 0.0, 0.9", "2.7, 0.0, 0.9");
    let urdf = r.join("robots/gen3_7dof_spacecraft.urdf");
    match Case::user_from_text(&text, Some(&urdf.display().to_string())) {
        Ok(_) => Err("q0 outside the limits accepted".into()),
        Err(e) => {
            check!(
                e.contains("joint 4") && e.contains("outside its limits"),
                "{e}"
            );
            Ok(())
        }
    }
}

/// The flight configuration takes the URDF's `<limit velocity>` as the
/// joint-rate limits where every moving joint gives one, else the built-in
/// 0.5 rad/s (a 0 is "not given").
fn urdf_velocity_in_flight_config() -> TestResult {
    let r = root();
    let text = std::fs::read_to_string(r.join("tests/robots/user_arm_hil.toml"))
        .map_err(|e| e.to_string())?;
    let urdf =
        std::fs::read_to_string(r.join("tests/robots/user_arm.urdf")).map_err(|e| e.to_string())?;
    let dir = out_dir("velocity");
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let rates = ["0.7", "1.25", "0.3", "2"];
    let mut given = urdf.clone();
    for v in rates {
        given = given.replacen("velocity=\"0\"", &format!("velocity=\"{v}\""), 1);
    }
    // three of four: the built-in limit for all
    let partial = urdf.replacen("velocity=\"0\"", "velocity=\"0.7\"", 3);
    for (name, body, expect) in [
        ("given.urdf", &given, [0.7, 1.25, 0.3, 2.0]),
        ("partial.urdf", &partial, [BUILTIN_V_MAX; 4]),
        ("none.urdf", &urdf, [BUILTIN_V_MAX; 4]),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, body).map_err(|e| e.to_string())?;
        let case = Case::user_from_text(&text, Some(&path.display().to_string()))?;
        let cfg = case.flight_config::<4>(100.0)?;
        check!(
            cfg.limits.v_max == expect,
            "{name}: v_max {:?}, expected {expect:?}",
            cfg.limits.v_max
        );
    }
    Ok(())
}

/// Flies `case` in lockstep and checks it ended Done without a fault.
fn fly_to_done(case: Case) -> Result<CaseRun, String> {
    let opt = RunOptions {
        progress: Duration::ZERO,
        quiet: true,
        timeout: Duration::from_secs(300),
        ..Default::default()
    };
    let run = run_case(case, &opt)?;
    let f = &run.flight;
    check!(
        f.mode == Mode::Done as u32 && f.fault_code == 0,
        "mode {} fault {} at tick {}",
        f.mode,
        f.fault_code,
        f.fault_tick
    );
    Ok(run)
}

/// The smallest finite `S` of the telemetry.
fn s_min(tm: &[Telemetry]) -> f64 {
    tm.iter()
        .map(|t| t.s)
        .filter(|s| s.is_finite())
        .fold(f64::INFINITY, f64::min)
}

/// The end-effector point's displacement from the first to the last
/// telemetry with a pose (inertial, from the system CM).
fn moved(tm: &[Telemetry]) -> Result<[f64; 3], String> {
    let first = tm.iter().find(|t| t.r_e[0].is_finite()).ok_or("no pose")?;
    let last = tm
        .iter()
        .rev()
        .find(|t| t.r_e[0].is_finite())
        .ok_or("no pose")?;
    Ok(core::array::from_fn(|i| last.r_e[i] - first.r_e[i]))
}

fn fly_gen3(case: Case) -> TestResult {
    check!(case.n == 7, "{} joints", case.n);
    check!(case.s0 > 0.0, "redundant arm: S0 {} must be > 0", case.s0);
    let delta = match case.path {
        dsguard_sim::hil::case::CasePath::Relative(s) => s.delta_r,
        _ => return Err("relative path expected".into()),
    };
    let run = fly_to_done(case)?;
    let f = &run.flight;
    let (distinct, missing, dup) = run.ground.tick_accounting(f.ticks);
    check!(
        missing == 0 && dup == 0 && distinct == f.ticks,
        "telemetry {distinct} of {} ticks ({missing} missing, {dup} duplicated)",
        f.ticks
    );
    let tm = &run.ground.telemetry;
    check!(tm.iter().all(|t| t.n_joints == 7), "n_joints on the wire");
    let s0 = run.case.s0;
    let s_min = s_min(tm);
    check!(s_min > s0, "S min {s_min:e} <= S0 {s0:e}");
    check!(f.min_margin > 0.0, "min margin {}", f.min_margin);
    check!(f.safe_tick >= 0, "not at rest at the end");
    let expect_met = run
        .case
        .expect
        .met(f.mode, f.fault_code, 0, f.min_margin, f.safe_tick);
    check!(expect_met, "expectation not met");
    // the end-effector point from the (fixed) system CM moved by the path's
    // displacement: the executive's done tolerance (1 cm) plus the 2 cm
    // of one second of settling at most
    let moved = moved(tm)?;
    let err = ((moved[0] - delta.x).powi(2)
        + (moved[1] - delta.y).powi(2)
        + (moved[2] - delta.z).powi(2))
    .sqrt();
    check!(err < 0.011, "end point off the path's end by {err} m");
    // a planned start: the flown smallest margin agrees with the planner's
    // free-run prediction (the executive tracks the same path, same null
    // gain) within 5 %
    let predicted = run.case.predicted_margin;
    if predicted.is_finite() {
        check!(
            (f.min_margin - predicted).abs() <= 0.05 * predicted,
            "flown min margin {:e} vs predicted {predicted:e}",
            f.min_margin
        );
    }
    eprintln!(
        "gen3 7-joint: predicted margin {:.4e}, flown min margin {:.4e}; Done after {} ticks, S0 {s0:.4e}, S min {s_min:.4e}, end error {:.2e} m, {:.1} s wall",
        run.case.predicted_margin, f.min_margin, f.ticks, err, run.wall_s
    );
    Ok(())
}

fn planar3_case(scenario: &str) -> Result<Case, String> {
    let r = root();
    Case::user(
        &r.join(scenario),
        Some(&r.join("robots/planar3.urdf").display().to_string()),
    )
}

/// A planar start planned and flown: Done, `S` beyond `S0` in every tick,
/// the flown smallest margin near the prediction, the end point where the
/// path ends; the child processes rebuild the same case.
fn fly_planar3_planned(scenario: &str) -> TestResult {
    let case = planar3_case(scenario)?;
    check!(
        case.planner_note.contains("from the ground planner")
            && case.planner_note.contains("scan (a)"),
        "{}",
        case.planner_note
    );
    let predicted = case.predicted_margin;
    check!(
        predicted.is_finite() && predicted > 0.0,
        "predicted margin {predicted}"
    );
    // a rotation about z only
    check!(
        case.quat0[1] == 0.0 && case.quat0[2] == 0.0,
        "planar attitude {:?}",
        case.quat0
    );
    let again = Case::build(&case.role_name())?;
    check!(
        again.quat0 == case.quat0 && again.q0 == case.q0 && again.s0 == case.s0,
        "child case differs"
    );
    let delta = match case.path {
        CasePath::Relative(s) => s.delta_r,
        _ => return Err("relative path expected".into()),
    };
    let note = case.planner_note.clone();
    let run = fly_to_done(case)?;
    let f = &run.flight;
    let s0 = run.case.s0;
    let tm = &run.ground.telemetry;
    let s_min = s_min(tm);
    check!(
        (s_min - s0) * s0.signum() > 0.0,
        "S min {s_min:e} against S0 {s0:e}"
    );
    // the executive tracks the planner's path from the planner's state:
    // the margins agree to the tracking error
    check!(
        (f.min_margin - predicted).abs() <= 0.02 * predicted,
        "flown min margin {:e} vs predicted {predicted:e}",
        f.min_margin
    );
    let moved = moved(tm)?;
    let err = (moved[0] - delta.x).hypot(moved[1] - delta.y);
    check!(err < 0.011, "end point off the path's end by {err} m");
    eprintln!(
        "{scenario}: predicted margin {predicted:.6e}, flown {:.6e}; Done after {} ticks; end error {err:.2e} m; {note}",
        f.min_margin, f.ticks
    );
    Ok(())
}

fn planar3_planned_line() -> TestResult {
    fly_planar3_planned("tests/robots/planar3_hil_planned.toml")
}

fn planar3_planned_arc() -> TestResult {
    fly_planar3_planned("tests/robots/planar3_hil_planned_arc.toml")
}

/// The planner's planar path of a relative spec equals the executive's
/// reference from the same start pose at every sampled time: positions to
/// 1e-12 m, the end-link angle to 1e-12 rad.
fn planar_path_is_the_executive_path() -> TestResult {
    let model = dsguard::robots::planar3().map_err(|e| format!("{e:?}"))?;
    let seed = [0.4, 1.2, -0.8];
    let mut ev = PlanarEvaluation::new();
    ev.update(&model, &seed).map_err(|e| e.to_string())?;
    let [x, y, th] = ev.ee_pose_base();
    let start = Pose {
        r: Vec3::new(
            x,
            y,
            ev.spatial(&model).map_err(|e| e.to_string())?.p_e_base().z,
        ),
        att: Attitude::from_rot_z(th),
    };
    let cases = [
        (0.0, [0.0, 0.0, 1.0], 0.2),
        (0.08, [0.0, -1.0, 0.0], -0.3),
        (-0.05, [0.0, -1.0, 0.0], 0.4),
        (0.12, [1.0, 1.0, 0.0], 1.5),
        (-0.1, [-0.3, 0.8, 0.0], -2.0),
    ];
    let mut worst = (0.0_f64, 0.0_f64);
    for (sagitta, bulge, turn) in cases {
        let spec = PathSpec {
            delta_r: Vec3::new(0.3, -0.2, 0.0),
            delta_rot: Vec3::new(0.0, 0.0, turn),
            sagitta,
            bulge: Vec3::from(bulge),
            t_f: 20.0,
        };
        let planar = planar_relative_path(&model, &seed, &spec)?;
        let plan = spec.build(&start).ok_or("the executive refuses the spec")?;
        for k in 0..=40 {
            let t = 0.5 * f64::from(k);
            let p = planar.pose(t);
            let (pose, _) = plan.sample(t);
            let dr = (p[0] - pose.r.x).hypot(p[1] - pose.r.y);
            let yaw = pose.att.yaw_z();
            let da = dsguard::path::wrap_pi(p[2] - yaw).abs();
            worst = (worst.0.max(dr), worst.1.max(da));
            check!(
                dr <= 1e-12 && da <= 1e-12,
                "sagitta {sagitta}, bulge {bulge:?}, turn {turn}, t {t}: position {dr:e} m, angle {da:e} rad"
            );
        }
    }
    // specs that leave the plane are refused by name: a z displacement, a
    // tilt of the end link, an arc bulging out of the plane
    let flat = PathSpec {
        delta_r: Vec3::new(0.3, -0.2, 0.0),
        delta_rot: Vec3::zeros(),
        sagitta: 0.05,
        bulge: Vec3::new(0.0, -1.0, 0.0),
        t_f: 20.0,
    };
    let tilted = [
        PathSpec {
            delta_r: Vec3::new(0.3, -0.2, 0.01),
            ..flat
        },
        PathSpec {
            delta_rot: Vec3::new(0.1, 0.0, 0.0),
            ..flat
        },
        PathSpec {
            bulge: Vec3::new(0.0, -1.0, 0.5),
            ..flat
        },
    ];
    for spec in tilted {
        match planar_relative_path(&model, &seed, &spec) {
            Err(e) => {
                check!(e.contains("stays in the plane"), "{e}");
            }
            Ok(_) => return Err(format!("a path out of the plane was accepted: {spec:?}")),
        }
    }
    eprintln!(
        "planar path vs executive: largest position difference {:.2e} m, angle {:.2e} rad",
        worst.0, worst.1
    );
    Ok(())
}

fn out_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dsguard-hil-anyarm-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs `dsguard-hil` on the user arm with `scenario`; returns the exit
/// status, the table and the output directory.
fn hil_binary(scenario: &Path, tag: &str) -> Result<(Option<i32>, String, PathBuf), String> {
    let out = out_dir(tag);
    let r = root();
    let o = Command::new(env!("CARGO_BIN_EXE_dsguard-hil"))
        .args(["--robot"])
        .arg(r.join("tests/robots/user_arm.urdf"))
        .arg("--scenario")
        .arg(scenario)
        .arg("--out")
        .arg(&out)
        .args(["--progress", "0", "--quiet"])
        .output()
        .map_err(|e| format!("dsguard-hil: {e}"))?;
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    if o.status.code() != Some(0) {
        eprintln!("{}", String::from_utf8_lossy(&o.stderr));
    }
    Ok((o.status.code(), table, out))
}

fn hil_binary_user_arm() -> TestResult {
    let r = root();
    let (code, table, out) = hil_binary(&r.join("tests/robots/user_arm_hil.toml"), "pass")?;
    check!(code == Some(0), "exit {code:?}\n{table}");
    check!(table.contains("| user | PASS |"), "{table}");
    let dir = out.join("user");
    for f in ["telemetry.csv", "telemetry.mcap"] {
        let len = std::fs::metadata(dir.join(f))
            .map_err(|e| format!("{f}: {e}"))?
            .len();
        check!(len > 1000, "{f}: {len} bytes");
    }
    let svgs = std::fs::read_dir(&dir)
        .map_err(|e| e.to_string())?
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "svg"))
        .count();
    check!(svgs >= 1, "{svgs} plots");
    // the CSV has one column per joint of the 4-joint arm
    let csv = std::fs::read_to_string(dir.join("telemetry.csv")).map_err(|e| e.to_string())?;
    let header = csv.lines().next().unwrap_or("");
    check!(
        header.contains("qdot_cmd4") && !header.contains("qdot_cmd5"),
        "{header}"
    );
    let _ = std::fs::remove_dir_all(&out);

    // the same run with an expectation it cannot meet: exit 2, FAIL
    let text = std::fs::read_to_string(r.join("tests/robots/user_arm_hil.toml"))
        .map_err(|e| e.to_string())?;
    let wrong = out_dir("wrong-scenario");
    std::fs::create_dir_all(&wrong).map_err(|e| e.to_string())?;
    let sc = wrong.join("expect_abort.toml");
    std::fs::write(&sc, format!("expect = \"stop-replan-fails\"\n{text}"))
        .map_err(|e| e.to_string())?;
    let (code, table, out) = hil_binary(&sc, "fail")?;
    check!(code == Some(2), "exit {code:?}\n{table}");
    check!(table.contains("| user | FAIL |"), "{table}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&wrong);
    Ok(())
}

fn main() -> ExitCode {
    if let Some(code) = role_main() {
        return code;
    }
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let tests: [TestCase; 9] = [
        ("urdf_limits_in_flight_config", urdf_limits_in_flight_config),
        (
            "urdf_velocity_in_flight_config",
            urdf_velocity_in_flight_config,
        ),
        (
            "planar_path_is_the_executive_path",
            planar_path_is_the_executive_path,
        ),
        ("planar3_planned_line", planar3_planned_line),
        ("planar3_planned_arc", planar3_planned_arc),
        (
            "gen3_7dof_no_feasible_attitude",
            gen3_7dof_no_feasible_attitude,
        ),
        ("gen3_7dof_lockstep", gen3_7dof_lockstep),
        ("gen3_7dof_planned_attitude", gen3_7dof_planned_attitude),
        ("hil_binary_user_arm", hil_binary_user_arm),
    ];
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--list") {
        for (name, _) in &tests {
            println!("{name}: test");
        }
        return ExitCode::SUCCESS;
    }
    let filters: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let mut failed = 0;
    let mut ran = 0;
    for (name, f) in tests
        .iter()
        .filter(|(n, _)| filters.is_empty() || filters.iter().any(|p| n.contains(p.as_str())))
    {
        ran += 1;
        match f() {
            Ok(()) => println!("test {name} ... ok"),
            Err(e) => {
                failed += 1;
                println!("test {name} ... FAILED: {e}");
            }
        }
    }
    println!(
        "test result: {}. {} passed; {failed} failed",
        if failed == 0 { "ok" } else { "FAILED" },
        ran - failed
    );
    if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

//! A hostile user of the `dsguard` binary (audit 8): each test is the
//! regression test of one defect found by running the subcommands on odd
//! inputs, and asserts what the tool must do instead.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_dsguard"))
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A fresh, empty directory for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "dsguard_hostile_user_{name}_{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> Output {
    Command::new(bin()).args(args).output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// `dsguard plan --quiet --scenario SC --out OUT` with `extra` arguments.
fn plan(sc: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "plan",
        "--quiet",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run(&args)
}

/// `dsguard robust --quiet --samples K --scenario SC --out OUT`.
fn robust(sc: &Path, samples: &str, out: &Path) -> Output {
    run(&[
        "robust",
        "--quiet",
        "--samples",
        samples,
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

/// The text of an SVG file without its markup, words separated by single
/// spaces (legend entries wrap over several `<text>` elements).
fn svg_words(path: &Path) -> String {
    let svg = std::fs::read_to_string(path).unwrap();
    let mut plain = String::new();
    let mut in_tag = false;
    for c in svg.chars() {
        match c {
            '<' => {
                in_tag = true;
                plain.push(' ');
            }
            '>' => in_tag = false,
            c if !in_tag => plain.push(c),
            _ => {}
        }
    }
    plain.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The shipped 6-joint line on a small grid, with its margin changed.
fn spatial6_scenario(dir: &Path, s0: &str) -> PathBuf {
    let robot = root().join("robots/spatial6.urdf");
    let file = dir.join("line.toml");
    std::fs::write(
        &file,
        format!(
            "robot = {robot:?}\nt_f = 20.0\nh = [0.5, 0.3, 0.1]\ns0 = {s0}\nsteps = 20\n\
             [path]\nkind = \"line\"\ndelta = [0.1, -0.1, 0.05]\n\
             [spatial]\nseed = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5]\ngrid = 12\nrefine_rounds = 0\n"
        ),
    )
    .unwrap();
    file
}

/// Defect: with no feasible attitude, the spatial plan printed the least
/// bad one as `best attitude`, and its report and plots called it the
/// "feasible (best)" witness. A margin `S0 = -1e30` (keep `S` below it) is
/// crossed by every reachable attitude.
#[test]
fn an_infeasible_map_never_calls_its_best_attitude_feasible() {
    let dir = tmp("infeasible_best");
    let sc = spatial6_scenario(&dir, "-1e30");
    let out = dir.join("out");
    let o = plan(&sc, &out, &[]);
    let (stdout, stderr) = (text(&o.stdout), text(&o.stderr));
    assert!(o.status.success(), "{stderr}");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("line.json")).unwrap()).unwrap();
    assert_eq!(report["feasible"], 0, "{stdout}");
    assert!(report["reachable"].as_u64().unwrap() > 0, "{stdout}");
    assert_eq!(report["best"]["feasible"], false);
    assert!(
        stdout.contains("feasible grid attitudes: 0 of 12"),
        "{stdout}"
    );
    assert!(!stdout.contains("best attitude"), "{stdout}");
    assert!(
        stdout.contains("no feasible attitude; least bad (w, x, y, z): ["),
        "{stdout}"
    );
    assert!(stdout.contains("(not feasible: "), "{stdout}");
    for w in report["witnesses"].as_array().unwrap() {
        let which = w["which"].as_str().unwrap();
        assert!(!which.starts_with("feasible"), "witness '{which}'");
    }
    for svg in ["line_smin.svg", "line_s_along_path.svg"] {
        let s = svg_words(&out.join(svg));
        assert!(!s.contains("best attitude (feasible witness)"), "{svg}");
        assert!(!s.contains("feasible (best)"), "{svg}");
        assert!(
            s.contains("least bad"),
            "{svg} names the least bad attitude"
        );
    }

    // A feasible map keeps its words (the shipped margin side, S < -1e6).
    let sc = spatial6_scenario(&dir, "-1e6");
    let o = plan(&sc, &out, &[]);
    let stdout = text(&o.stdout);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("line.json")).unwrap()).unwrap();
    assert!(report["feasible"].as_u64().unwrap() > 0, "{stdout}");
    assert!(stdout.contains("best attitude (w, x, y, z): ["), "{stdout}");
    let svg = svg_words(&out.join("line_smin.svg"));
    assert!(svg.contains("best attitude (feasible witness)"), "{svg}");
}

/// Defect: `dsguard plan --json FILE` wrote the report only after the
/// whole run, so a folder that did not exist (or a directory given as the
/// file) lost a run of minutes at its very end. The folder is now created
/// before the run, and a directory is refused before any work (exit 2).
#[test]
fn the_plan_report_path_is_checked_before_the_run() {
    let dir = tmp("json_path");
    let sc = spatial6_scenario(&dir, "-1e6");
    let out = dir.join("plots");
    let report = dir.join("not/yet/there/report.json");
    let o = plan(&sc, &out, &["--json", report.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(v["grid"], 12);
    assert!(text(&o.stdout).contains(&format!("report: {}", report.display())));

    // A directory as the report file: refused at once, nothing planned.
    let out2 = dir.join("plots2");
    let o = plan(&sc, &out2, &["--json", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(err.contains("is a directory"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(!out2.exists(), "no plot is drawn for a refused run");
}

/// Defect: `dsguard robust --samples 0` (or above the 1e8 bound) was
/// reported as a failed run (exit 1) after the whole scenario and its plan
/// had been read, where every other bad argument value exits 2 at once.
#[test]
fn a_sample_count_out_of_range_is_a_bad_argument() {
    for samples in ["0", "100000001", "18446744073709551615"] {
        // The scenario does not exist: the count is refused before any file.
        let o = run(&[
            "robust",
            "--scenario",
            "/nonexistent/robust.toml",
            "--samples",
            samples,
        ]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "--samples {samples}: {err}");
        assert!(
            err.contains(&format!("--samples: {samples} is outside 1..=100000000")),
            "{err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}

/// Runs `dsguard args`, waits (up to `deadline`) for a stderr line that
/// `wanted` accepts, then kills the run; the line, if one came.
fn first_line_then_kill(
    args: &[&std::ffi::OsStr],
    wanted: impl Fn(&str) -> bool,
    deadline: std::time::Duration,
) -> Option<String> {
    use std::io::{BufRead, BufReader};
    let started = std::time::Instant::now();
    let mut child = Command::new(bin())
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    // The reader ends when the child is killed (its stderr closes).
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let line = loop {
        let left = deadline.saturating_sub(started.elapsed());
        match rx.recv_timeout(left) {
            Ok(l) if wanted(&l) => break Some(l),
            Ok(_) => continue,
            Err(_) => break None,
        }
    };
    child.kill().unwrap();
    child.wait().unwrap();
    line
}

/// Defect: progress came once per 5 % of the samples only, so the largest
/// campaign allowed (1e8 samples, days of work) printed nothing for hours
/// and looked hung. A line now comes at least every
/// `PROGRESS_EVERY_MS` with the time left; the run is then interrupted.
#[test]
fn a_huge_campaign_shows_progress_soon() {
    let dir = tmp("huge_campaign");
    let scenario = root().join("scenarios/robust/planar3_robust.toml");
    // 5 % of the campaign is about a day; the timed line is due after 10 s
    // of sampling. The deadline leaves room for a loaded machine.
    let line = first_line_then_kill(
        &[
            "robust".as_ref(),
            "--samples".as_ref(),
            "100000000".as_ref(),
            "--out".as_ref(),
            dir.as_os_str(),
            "--scenario".as_ref(),
            scenario.as_os_str(),
        ],
        |l| l.starts_with("robust: "),
        std::time::Duration::from_secs(300),
    )
    .expect("a progress line within the deadline");
    assert!(line.contains("/100000000 samples ("), "{line}");
    assert!(line.contains(" s left"), "{line}");
    assert!(!dir.join("planar3_robust.json").exists());
}

/// Defect (left open by the last audit, now decided): `dsguard eval`
/// evaluated any finite joint angle, 1e300 rad included, and a plan took
/// any finite IK seed; an f64 that large holds no angle to speak of (the
/// spacing of f64 near 1e300 is 1e284 rad), so the answer was that of an
/// angle nobody meant (a seed of 1e300 made every attitude "unreachable").
/// Angles beyond ±1e4 rad are now refused, naming the configuration and
/// joint or the key.
#[test]
fn joint_angles_beyond_1e4_rad_are_refused() {
    let dir = tmp("huge_angles");
    let robot = root().join("robots/planar3.urdf");
    let eval = |configs: &Path| {
        run(&[
            "eval",
            "--robot",
            robot.to_str().unwrap(),
            "--configs",
            configs.to_str().unwrap(),
        ])
    };
    let configs = dir.join("configs.json");
    std::fs::write(
        &configs,
        r#"{"configs": [{"q": [0.1, 0.2, 0.3], "quat_wxyz": [1, 0, 0, 0]},
                        {"q": [0.1, -1e300, 0.3], "quat_wxyz": [1, 0, 0, 0]}]}"#,
    )
    .unwrap();
    let o = eval(&configs);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(o.stdout.is_empty(), "nothing printed for a bad file");
    assert!(
        err.contains("configuration 2: \"q\": joint 2 = -1e300 rad is outside ±1e4 rad"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "{err}");

    // 1e4 rad itself is taken, and gives S at its remainder modulo 2 pi
    // (to the precision an f64 holds 1e4 rad with: 1.8e-12 rad).
    let q = 1e4_f64;
    let r = q.rem_euclid(std::f64::consts::TAU);
    std::fs::write(
        &configs,
        format!(
            r#"{{"configs": [{{"q": [{q}, 0.2, 0.3], "quat_wxyz": [1, 0, 0, 0]}},
                             {{"q": [{r}, 0.2, 0.3], "quat_wxyz": [1, 0, 0, 0]}}]}}"#
        ),
    )
    .unwrap();
    let o = eval(&configs);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: Value = serde_json::from_str(&text(&o.stdout)).unwrap();
    let (s_far, s_near) = (v[0]["S"].as_f64().unwrap(), v[1]["S"].as_f64().unwrap());
    assert!(
        (s_far - s_near).abs() <= 1e-9 * s_near.abs(),
        "{s_far} vs {s_near}"
    );

    // The plan's IK seed: the same bound, naming the key.
    let sc = spatial6_scenario(&dir, "-1e6");
    let body = std::fs::read_to_string(&sc).unwrap().replace(
        "seed = [0.3, -1.0, 2.2, 0.4, 0.9, -0.5]",
        "seed = [0.3, -1.0, 2.2, 1e300, 0.9, -0.5]",
    );
    std::fs::write(&sc, body).unwrap();
    let out = dir.join("plan");
    let o = plan(&sc, &out, &["--json", "-"]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("spatial.seed: joint 4 = 1e300 rad is outside ±1e4 rad"),
        "{err}"
    );
}

/// `dsguard workspace` on the planar example with a small grid and `args`;
/// the status, the JSON output and stderr.
fn planar_workspace(dir: &Path, args: &[&str]) -> (Option<i32>, Value, String) {
    let robot = root().join("robots/planar3.urdf");
    let mut all = vec![
        "workspace",
        "--robot",
        robot.to_str().unwrap(),
        "--grid",
        "60",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let o = Command::new(bin()).args(&all).output().unwrap();
    let v = serde_json::from_str(&text(&o.stdout)).unwrap_or(Value::Null);
    (o.status.code(), v, text(&o.stderr))
}

/// Defect: `dsguard workspace --s0 -5` on a redundant arm (S >= 0) was
/// taken and gave an empty margin set, where the plan refuses the same
/// margin ("S0 must be > 0"); it is now a bad argument (exit 2) before the
/// analysis.
#[test]
fn a_redundant_arm_refuses_a_margin_of_the_wrong_sign() {
    let robot = root().join("robots/gen3_7dof_spacecraft.urdf");
    let o = run(&[
        "workspace",
        "--robot",
        robot.to_str().unwrap(),
        "--s0",
        "-5",
        "--out",
        tmp("redundant_s0").to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--s0 -5: with 7 joints and task [vx vy vz wx wy wz] the arm is redundant"),
        "{err}"
    );
    assert!(err.contains("S0 must be > 0"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(o.stdout.is_empty());
}

/// Defect: `dsguard workspace --s0 -2.5e-2` was refused as "unexpected
/// argument '-2'": clap's negative-number test does not take a negative
/// exponent. Any value after `--s0` is now its value (a bad one still
/// fails as a bad value, exit 2).
#[test]
fn a_negative_margin_with_a_negative_exponent_is_a_value() {
    let dir = tmp("negative_exponent");
    let (code, v, err) = planar_workspace(&dir, &["--s0", "-2.5e-2"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["s0"].as_f64(), Some(-2.5e-2));
    assert_eq!(v["margin"]["level"].as_f64(), Some(-2.5e-2));
    for bad in ["-inf", "--quiet"] {
        let (code, _, err) = planar_workspace(&dir, &["--s0", bad]);
        assert_eq!(code, Some(2), "--s0 {bad}: {err}");
        assert!(err.contains("--s0"), "{err}");
    }
}

/// Defect: a margin beyond every `S` (`--s0 1e6` where `|S| <= 57` on the
/// planar example) gave an empty margin set and no word, which reads like
/// "no margin to worry about" when no configuration keeps it. A warning
/// now says so, on stderr and under `warnings`; a margin within the range
/// of `S` has no `warnings` key (the shipped outputs are unchanged).
#[test]
fn a_margin_beyond_every_s_is_named() {
    let dir = tmp("margin_beyond");
    let (code, v, err) = planar_workspace(&dir, &["--s0", "1e6"]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(v["margin"]["crossings"], 0);
    assert!(v["margin"]["r_min"].is_null());
    let s_abs_max = v["s_abs_max"].as_f64().unwrap();
    assert!(s_abs_max > 10.0 && s_abs_max < 1e6, "{s_abs_max}");
    let w = v["warnings"].as_array().expect("a warnings list");
    assert_eq!(w.len(), 1, "{w:?}");
    let w = w[0].as_str().unwrap();
    assert!(w.starts_with("S0 = 1e6 is beyond every S sampled"), "{w}");
    assert!(w.contains("no configuration keeps the margin"), "{w}");
    assert_eq!(err.trim_end(), format!("dsguard: warning: workspace: {w}"));

    // The same side, a level S reaches: no warning.
    let (code, v, err) = planar_workspace(&dir, &["--s0", "20"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(v["margin"]["crossings"].as_u64().unwrap() > 0);
    assert!(v.get("warnings").is_none(), "{v}");
    assert!(err.is_empty(), "{err}");
}

/// Defect: `dsguard workspace --help` listed eight largest grids for the
/// seven counts of gridded joints ("largest: 4096, 1048576, 4096, ..."),
/// so a reader took 4096 as the bound for one joint (it is 1048576). Both
/// lists now name their `d` and agree with the tool's bounds.
#[test]
fn the_grid_help_names_each_bound_by_its_joint_count() {
    use dsguard_ground::workspace::{default_grid, max_grid};
    let o = run(&["workspace", "--help"]);
    assert!(o.status.success());
    let help = text(&o.stdout)
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    let list = |f: fn(usize) -> usize| {
        (1..=7)
            .map(|d| format!("{d}: {}", f(d)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let defaults = format!("d = {}", list(default_grid));
    let largest = format!("largest: d = {}", list(max_grid));
    assert!(help.contains(&defaults), "{defaults} in {help}");
    assert!(help.contains(&largest), "{largest} in {help}");
}

/// Defect (left open by the last audit, now decided): per-body and
/// per-joint dispersions took lists for the planar 3-joint and the 6-joint
/// arm only, so the 7-joint arm `dsguard robust` ships for could take one
/// value for all joints and no more, and its error asked for "6 for a
/// 6-joint spatial arm". A list now has one value per body or joint of the
/// campaign's arm, whatever its size (checked against the arm).
#[test]
fn a_seven_joint_campaign_takes_per_joint_lists() {
    let dir = tmp("seven_joint_lists");
    let plan = root().join("scenarios/robust/gen3_plan.toml");
    let scenario = |bias: &str| {
        let file = dir.join("gen3.toml");
        std::fs::write(
            &file,
            format!(
                "plan = {plan:?}\ngrid = 6\nconfidence = 0.9\n[dispersion]\nmass_rel = 0.02\n\
                 mass_abs = [0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.2]\nencoder_bias = {bias}\n"
            ),
        )
        .unwrap();
        file
    };
    let seven = "[0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.002]";
    let out = dir.join("out");
    let o = robust(&scenario(seven), "2", &out);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let r: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("gen3.json")).unwrap()).unwrap();
    let list = |v: &Value| -> Vec<f64> { serde_json::from_value(v.clone()).unwrap() };
    assert_eq!(
        list(&r["dispersion"]["encoder_bias"]),
        [0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.002]
    );
    assert_eq!(
        list(&r["dispersion"]["mass_abs"]),
        [0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.2]
    );
    assert_eq!(r["covered"], 2);

    // A list of the 6-joint arm's length does not fit the 7-joint arm.
    let o = robust(
        &scenario("[0.001, 0.001, 0.001, 0.001, 0.001, 0.001]"),
        "2",
        &out,
    );
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("dispersion.encoder_bias: give one value or 7 (one per joint) for this arm"),
        "{err}"
    );
}

/// Defect: on a stderr that is not a terminal (a log, a pipe) a stage of
/// `dsguard workspace` printed a line when it started and when it ended
/// only, so the largest grid allowed (40^5 = 1e8 points for the 6-joint
/// arm, many minutes) showed "0/102400000" and then nothing. A line now
/// comes at least every `cli::PROGRESS_EVERY_MS`; the run is interrupted.
#[test]
fn a_huge_workspace_grid_shows_progress_on_a_pipe() {
    let dir = tmp("huge_grid");
    let robot = root().join("robots/spatial6.urdf");
    let total = 40_u64.pow(5);
    let prefix = "dsguard: workspace: sampling S on the grid: ";
    let line = first_line_then_kill(
        &[
            "workspace".as_ref(),
            "--grid".as_ref(),
            "40".as_ref(),
            "--robot".as_ref(),
            robot.as_os_str(),
            "--out".as_ref(),
            dir.as_os_str(),
        ],
        |l| {
            l.strip_prefix(prefix)
                .and_then(|r| r.split_once('/'))
                .and_then(|(done, _)| done.parse::<u64>().ok())
                .is_some_and(|done| done > 0 && done < total)
        },
        // The whole stage takes many minutes; the timed line comes after 10 s.
        std::time::Duration::from_secs(120),
    )
    .expect("a progress line inside the sampling stage within the deadline");
    assert!(line.ends_with(&format!("/{total}")), "{line}");
}

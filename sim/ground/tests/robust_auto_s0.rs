//! `s0 = "auto"` in a plan scenario (issue 19, item 1): resolved from
//! `[limits]` to the value of `dsguard::limits` for the loaded robot, the
//! path's twist peak and the momentum; malformed combinations are errors.

use std::path::Path;

use dsguard::limits::{planar_twist_peak, s0_for_rates_planar_grid, RateLimits};
use dsguard_files::urdf::{self, LoadOptions, LoadedModel, PlanarMode};
use dsguard_ground::plan::{self, PlanCliError};
use dsguard_ground::robust::auto_s0;

fn root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn example_with(s0_line: &str, limits: &str) -> String {
    let text = std::fs::read_to_string(root().join("scenarios/planar3_parabola.toml")).unwrap();
    let mut out: String = text
        .lines()
        .map(|l| {
            if l.starts_with("s0 ") || l.starts_with("s0=") {
                s0_line
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    out.push('\n');
    out.push_str(limits);
    out
}

#[test]
fn auto_s0_is_the_limits_rule() {
    let text = example_with(
        "s0 = \"auto\"",
        "[limits]\nv_max = [0.5, 0.5, 1.0]\nside = -1\n",
    );
    let sc = plan::parse_scenario(&text, "auto.toml").unwrap();
    assert!(sc.s0_auto);
    let robot = urdf::load_file(
        &root().join("scenarios").join(&sc.robot),
        &LoadOptions {
            ee_link: sc.ee_link.clone(),
            planar: PlanarMode::Detect,
            locks: Vec::new(),
            task: None,
        },
    )
    .unwrap();
    let s0 = auto_s0::resolve(&sc, &robot).unwrap();
    let LoadedModel::Planar3(m) = &robot.model else {
        panic!("planar example")
    };
    let path = plan::planar_path(&sc).unwrap();
    let h_z = match sc.h {
        plan::MomentumSpec::Scalar(h) => h,
        plan::MomentumSpec::Vector(v) => v[2],
    };
    let direct = s0_for_rates_planar_grid(
        m,
        planar_twist_peak(&path, auto_s0::TWIST_SAMPLES),
        h_z,
        &RateLimits::try_new([0.5, 0.5, 1.0]).unwrap(),
        auto_s0::GRID_CELLS,
    )
    .unwrap()
    .s0;
    assert!(direct > 0.0);
    assert_eq!(s0, -direct, "side = -1 keeps S below -|S0|");
    // One value for every joint: the smallest limit binds the same way.
    let one = example_with("s0 = \"auto\"", "[limits]\nv_max = [0.5]\n");
    let sc1 = plan::parse_scenario(&one, "auto.toml").unwrap();
    let s1 = auto_s0::resolve(&sc1, &robot).unwrap();
    assert!(s1 > 0.0 && s1 >= direct, "{s1} vs {direct}");
}

/// The example with `s0 = "auto"` (limits 0.5, 0.5, 1 rad/s): the tight
/// rule's margin leaves a non-empty feasible set, and it is within a few
/// percent of the rule's value on the core's test (about 25.9 kg m^4,
/// against the empirical 19).
#[test]
fn auto_s0_example_has_a_feasible_set() {
    let dir = std::env::temp_dir().join(format!("robust2_auto_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = example_with("s0 = \"auto\"", "[limits]\nv_max = [0.5, 0.5, 1.0]\n");
    // The scenario names its robot relative to its own folder: write it there.
    let file = dir.join("auto_example.toml");
    let robot = root().join("robots/planar3.urdf");
    let text = text.replace("../robots/planar3.urdf", robot.to_str().unwrap());
    std::fs::write(&file, text).unwrap();
    let report = plan::run(&file, &dir.join("out"), &mut |_, _, _| {}).unwrap();
    assert_eq!(report["s0_auto"], true);
    let s0 = report["s0"].as_f64().unwrap();
    assert!(s0 > 19.0 && s0 < 30.0, "S0 {s0}");
    let frac = report["feasible_fraction"].as_f64().unwrap();
    println!(
        "auto S0 {s0:.4} kg m^4: feasible fraction {frac:.4}, set {}",
        report["feasible"]
    );
    assert!(frac > 0.0 && frac < 1.0, "feasible fraction {frac}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn malformed_auto_scenarios_are_errors() {
    let invalid = |text: &str| match plan::parse_scenario(text, "auto.toml") {
        Err(PlanCliError::Invalid(m)) => m,
        other => panic!("expected an invalid scenario, got {other:?}"),
    };
    let m = invalid(&example_with("s0 = 20.0", "[limits]\nv_max = [0.5]\n"));
    assert!(m.contains("limits"), "{m}");
    // "auto" without [limits] parses (the robot file may give the limits);
    // planar3.urdf gives none, so resolving names both places.
    let bare = plan::parse_scenario(&example_with("s0 = \"auto\"", ""), "auto.toml").unwrap();
    // Bad limit values are found once the robot is loaded.
    let sc = plan::parse_scenario(
        &example_with("s0 = \"auto\"", "[limits]\nv_max = [0.5, -1.0, 0.5]\n"),
        "auto.toml",
    )
    .unwrap();
    let robot = urdf::load_file(
        &root().join("scenarios").join(&sc.robot),
        &LoadOptions::default(),
    )
    .unwrap();
    match auto_s0::resolve(&sc, &robot) {
        Err(PlanCliError::Invalid(m)) => assert!(m.contains("joint 2"), "{m}"),
        other => panic!("{other:?}"),
    }
    match auto_s0::resolve(&bare, &robot) {
        Err(PlanCliError::Invalid(m)) => {
            assert!(
                m.contains("[limits]") && m.contains("<limit velocity>"),
                "{m}"
            )
        }
        other => panic!("{other:?}"),
    }
    // A word other than "auto" is a TOML type error, as before.
    assert!(matches!(
        plan::parse_scenario(&example_with("s0 = \"big\"", ""), "auto.toml"),
        Err(PlanCliError::Toml(_))
    ));
}

/// Robots the limit rules do not cover (here the 7-joint Gen3, and the
/// 6-joint arm with the position task) are refused by name, not given a
/// margin of another measure.
#[test]
fn uncovered_robots_are_refused_by_name() {
    let dir = root().join("sim/ground/tests/anyarm");
    let text = std::fs::read_to_string(dir.join("gen3_short.toml"))
        .unwrap()
        .replace("s0 = 4.0e4", "s0 = \"auto\"");
    let text = format!("{text}\n[limits]\nv_max = [0.5]\n");
    let sc = plan::parse_scenario(&text, "gen3_auto.toml").unwrap();
    let robot = urdf::load_file(&dir.join(&sc.robot), &LoadOptions::default()).unwrap();
    match auto_s0::resolve(&sc, &robot) {
        Err(PlanCliError::Invalid(m)) => assert!(
            m.contains("7-joint spatial arm") && m.contains("give s0 as a number"),
            "{m}"
        ),
        other => panic!("{other:?}"),
    }
    let opts = LoadOptions {
        task: Some(dsguard::Task::POSITION),
        ..LoadOptions::default()
    };
    let six = urdf::load_file(&root().join("robots/spatial6.urdf"), &opts).unwrap();
    match auto_s0::resolve(&sc, &six) {
        Err(PlanCliError::Invalid(m)) => assert!(
            m.contains("6-joint spatial arm") && m.contains("task"),
            "{m}"
        ),
        other => panic!("{other:?}"),
    }
}

//! Inputs a user brings to the ground tool that are well formed but wrong
//! for the problem (a path out of reach, magnitudes no spacecraft has, a
//! list of the wrong length): each gives one error naming the key and the
//! cause, never a misleading one from a later stage.

use std::path::{Path, PathBuf};

use dsguard_ground::plan::{self, PlanCliError};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dsguard_user_inputs_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A planar plan scenario for `robots/planar3.urdf` with `path` as its
/// `[path]` table and `extra` top-level keys.
fn planar_scenario(dir: &Path, extra: &str, path: &str) -> PathBuf {
    let robot = root().join("robots/planar3.urdf");
    let text = format!(
        "robot = {:?}\nt_f = 20.0\ns0 = 20.0\nsteps = 20\n{extra}\n[path]\n{path}\n[planar]\nscan = 12\nplot_points = 12\ngrid_time = 20\ngrid_angles = 16\n",
        robot.display().to_string()
    );
    let f = dir.join("s.toml");
    std::fs::write(&f, text).unwrap();
    f
}

fn plan_error(name: &str, extra: &str, path: &str) -> String {
    let d = tmp(name);
    let f = planar_scenario(&d, extra, path);
    let r = plan::run(&f, &d.join("out"), &mut |_, _, _| {});
    let _ = std::fs::remove_dir_all(&d);
    match r {
        Ok(v) => panic!(
            "expected an error, got a report: feasible {}",
            v["feasible"]
        ),
        Err(e) => e.to_string(),
    }
}

/// A start 100 m from the CM is out of reach at every base angle: the error
/// says so and names `path.a`, instead of failing later on an empty plot.
#[test]
fn a_planar_start_out_of_reach_is_named() {
    let e = plan_error(
        "reach",
        "h = 0.5",
        "kind = \"line\"\na = [100.0, 0.5]\nb = [1.0, -1.5]",
    );
    assert!(e.contains("path.a") && e.contains("out of reach"), "{e}");
    assert!(!e.contains("plot"), "{e}");
}

/// The same path from inside the reach plans (the check above is about
/// reach, not about lines).
#[test]
fn a_planar_line_within_reach_plans() {
    let d = tmp("within");
    let f = planar_scenario(
        &d,
        "h = 0.5",
        "kind = \"line\"\na = [1.5, 0.5]\nb = [1.0, -1.5]",
    );
    let r = plan::run(&f, &d.join("out"), &mut |_, _, _| {});
    let _ = std::fs::remove_dir_all(&d);
    let v = r.unwrap_or_else(|e: PlanCliError| panic!("{e}"));
    let n = v["s_extreme_per_theta0"].as_array().map_or(0, |a| a.len());
    assert_eq!(n, 13, "12 plot points and the closing one");
}

/// A momentum of 1e300 N m s overflowed the base rates and every run was
/// reported as "singular" at S > S0 with exit 0: now it is a range error.
#[test]
fn a_momentum_beyond_any_spacecraft_is_refused() {
    let path = "kind = \"line\"\na = [1.5, 0.5]\nb = [1.0, -1.5]";
    let e = plan_error("h", "h = 1e300", path);
    assert!(
        e.contains("h: each component") && e.contains("1e300"),
        "{e}"
    );
    let e = plan_error("hvec", "h = [0.0, 0.0, -2e6]", path);
    assert!(e.contains("h: each component") && e.contains("-2e6"), "{e}");
}

/// The initial base angle to reorient from is named by its key, in degrees,
/// instead of the core's radians printed digit by digit.
#[test]
fn a_reorientation_angle_beyond_a_turn_is_refused() {
    let path = "kind = \"line\"\na = [1.5, 0.5]\nb = [1.0, -1.5]";
    let d = tmp("theta0");
    let f = planar_scenario(&d, "h = 0.5", path);
    let text = std::fs::read_to_string(&f).unwrap() + "theta0_deg = 1e300\n";
    let e = plan::parse_scenario(&text, "t.toml")
        .map(|_| ())
        .unwrap_err()
        .to_string();
    let _ = std::fs::remove_dir_all(&d);
    assert!(
        e.contains("planar.theta0_deg") && e.contains("1e300"),
        "{e}"
    );
    assert!(e.len() < 200, "one short line: {e}");
    let ok = plan::parse_scenario(&text.replace("1e300", "-359.5"), "t.toml");
    assert!(ok.is_ok(), "{:?}", ok.err().map(|e| e.to_string()));
}

/// A per-joint or per-body dispersion of the wrong length said only "data
/// did not match any variant of untagged enum PerJoint"; the error now
/// gives the lengths accepted and the length given (a list fitting no arm
/// here; the campaign checks a list against its own arm). The accepted
/// shapes still read as before.
#[test]
fn a_dispersion_list_of_the_wrong_length_says_what_fits() {
    use dsguard_ground::robust::{Dispersion, PerBody, PerJoint};
    let read = |t: &str| toml::from_str::<Dispersion>(t).map_err(|e| e.to_string());
    let e = read("encoder_bias = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]").unwrap_err();
    assert!(
        e.contains("one per joint: 1 to 7") && e.contains("got a list of 8"),
        "{e}"
    );
    let e = read("mass_abs = []").unwrap_err();
    assert!(
        e.contains("one per body") && e.contains("got a list of 0"),
        "{e}"
    );
    let e = read("com_abs = \"x\"").unwrap_err();
    assert!(e.contains("one number or a list of numbers"), "{e}");
    let d = read("encoder_bias = [0.1, 0.2, 0.3]\nmass_abs = 2\ncom_abs = [0, 0, 0, 0, 0, 0, 0.5]")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(d.encoder_bias, PerJoint::list(&[0.1, 0.2, 0.3]).unwrap());
    assert_eq!(d.mass_abs, PerBody::All(2.0));
    assert_eq!(
        d.com_abs,
        PerBody::list(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5]).unwrap()
    );
    // The report's JSON form reads back unchanged (shards and merge).
    let json = serde_json::to_string(&d).unwrap();
    let back: Dispersion = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}: {json}"));
    assert_eq!(back, d);
}

/// `dsguard plan --help` sent users to the README for the scenario format
/// (it is in docs/scenarios.md), and `--planar` spoke of 3-joint arms only
/// (2 to 4 are planar).
#[test]
fn help_texts_point_where_the_formats_are() {
    let help = |sub: &str| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_dsguard"))
            .args([sub, "--help"])
            .output()
            .unwrap();
        assert!(o.status.success());
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let plan_help = help("plan");
    assert!(!plan_help.contains("README"), "{plan_help}");
    assert!(plan_help.contains("docs/scenarios.md"), "{plan_help}");
    assert!(root().join("docs/scenarios.md").is_file());
    for sub in ["eval", "workspace"] {
        let h = help(sub);
        assert!(!h.contains("planar 3-joint arm"), "{sub}: {h}");
        assert!(h.contains("2 to 4 joints"), "{sub}: {h}");
    }
}

/// An end-link angle of 1e300 deg planned "37 % feasible" for an angle
/// nobody wrote (its fraction of a turn is lost to rounding); path angles
/// beyond ten turns are refused, naming the key. Ten turns still plan.
#[test]
fn path_angles_beyond_ten_turns_are_refused() {
    let line = "kind = \"line\"\na = [1.5, 0.5]\nb = [1.0, -1.5]\norientation = \"constant\"";
    let e = plan_error(
        "orient",
        "h = 0.5",
        &format!("{line}\norientation_deg = [1e300]"),
    );
    assert!(
        e.contains("path.orientation_deg") && e.contains("1e300"),
        "{e}"
    );
    let arc = "kind = \"arc\"\ncenter = [0.0, 0.0]\nradius = 1.5\nphi_deg = [0.0, 1e10]";
    let e = plan_error("phi", "h = 0.5", arc);
    assert!(e.contains("path.phi_deg") && e.contains("1e10"), "{e}");
    let d = tmp("tenturns");
    let f = planar_scenario(
        &d,
        "h = 0.5",
        &format!("{line}\norientation_deg = [-3600.0]"),
    );
    let text = std::fs::read_to_string(&f).unwrap();
    let _ = std::fs::remove_dir_all(&d);
    let ok = plan::parse_scenario(&text, "t.toml");
    assert!(ok.is_ok(), "{:?}", ok.err().map(|e| e.to_string()));
}

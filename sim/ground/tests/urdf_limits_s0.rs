//! `s0 = "auto"` from the robot file's `<limit velocity effort>` (issue 19):
//! the file's values give the same margin as the same numbers in the
//! scenario, to the bit; the scenario's keys override the file; the
//! sources are reported; missing limits are an error naming both places
//! (`v_max`) or a warning (`tau_max`).

use std::path::{Path, PathBuf};
use std::process::Command;

use dsguard_files::urdf::{self, DriveAttr, LoadOptions, LoadedRobot, Warning};
use dsguard_ground::plan::{self, PlanCliError};
use dsguard_ground::robust::auto_s0::{self, AutoS0, LimitSource};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `robots/<name>` with `limit(k)` (a `<limit .../>` or nothing) added to
/// its k-th continuous joint.
fn with_limits(name: &str, limit: impl Fn(usize) -> String) -> String {
    let text = std::fs::read_to_string(root().join("robots").join(name)).unwrap();
    let mut out = String::new();
    let mut k = 0;
    for part in text.split_inclusive("</joint>") {
        if part.contains("type=\"continuous\"") {
            let cut = part.len() - "</joint>".len();
            out.push_str(&part[..cut]);
            out.push_str(&limit(k));
            out.push_str("</joint>");
            k += 1;
        } else {
            out.push_str(part);
        }
    }
    out
}

fn lim(v: f64, e: f64) -> String {
    format!(r#"<limit effort="{e:?}" velocity="{v:?}"/>"#)
}

/// A shipped scenario with `s0 = "auto"` and `limits` (TOML, may be empty)
/// appended.
fn scenario(file: &str, limits: &str) -> plan::PlanScenario {
    let text = std::fs::read_to_string(root().join("scenarios").join(file)).unwrap();
    let mut body: String = text
        .lines()
        .map(|l| {
            if l.starts_with("s0 ") {
                "s0 = \"auto\""
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    body.push('\n');
    body.push_str(limits);
    plan::parse_scenario(&body, file).unwrap()
}

fn load(text: &str) -> LoadedRobot {
    urdf::load_str(text, &LoadOptions::default()).unwrap()
}

fn report(sc: &plan::PlanScenario, robot: &LoadedRobot) -> AutoS0 {
    auto_s0::resolve_report(sc, robot).unwrap()
}

const V: [f64; 3] = [0.5, 0.5, 1.0];
const TAU: [f64; 3] = [40.0, 20.0, 10.0];
const PLANAR: &str = "planar3_parabola.toml";

fn same_bits(a: &AutoS0, b: &AutoS0) {
    let r = (&a.resolved, &b.resolved);
    assert_eq!(
        r.0.s0.to_bits(),
        r.1.s0.to_bits(),
        "{} vs {}",
        r.0.s0,
        r.1.s0
    );
    assert_eq!(r.0.rate.to_bits(), r.1.rate.to_bits());
    assert_eq!(r.0.torque.map(f64::to_bits), r.1.torque.map(f64::to_bits));
    assert_eq!(r.0.driver, r.1.driver);
    assert_eq!(a.picked.limits, b.picked.limits);
}

#[test]
fn planar_file_limits_give_the_scenario_s0_bit_for_bit() {
    let from_file = load(&with_limits("planar3.urdf", |k| lim(V[k], TAU[k])));
    let bare = load(&with_limits("planar3.urdf", |_| String::new()));
    // Rates only: the file's efforts dropped to the placeholder 0.
    let rates_file = load(&with_limits("planar3.urdf", |k| lim(V[k], 0.0)));
    let a = report(&scenario(PLANAR, ""), &rates_file);
    let b = report(
        &scenario(PLANAR, "[limits]\nv_max = [0.5, 0.5, 1.0]\n"),
        &bare,
    );
    same_bits(&a, &b);
    assert_eq!(a.picked.v_max_from, LimitSource::Urdf);
    assert_eq!(b.picked.v_max_from, LimitSource::Scenario);
    assert_eq!((a.picked.tau_max_from, a.resolved.torque), (None, None));
    assert!(a.resolved.s0 > 0.0);
    // Rates and torques.
    let c = report(&scenario(PLANAR, ""), &from_file);
    let d = report(
        &scenario(
            PLANAR,
            "[limits]\nv_max = [0.5, 0.5, 1.0]\ntau_max = [40.0, 20.0, 10.0]\n",
        ),
        &bare,
    );
    same_bits(&c, &d);
    assert_eq!(c.picked.tau_max_from, Some(LimitSource::Urdf));
    assert!(c.resolved.torque.is_some());
    // side = -1 with the file's values: the same magnitude, negative.
    let e = report(&scenario(PLANAR, "[limits]\nside = -1\n"), &from_file);
    assert_eq!(e.resolved.s0.to_bits(), (-c.resolved.s0).to_bits());
    println!(
        "planar: S0 from the file {} (rates only {}), from the scenario {}",
        c.resolved.s0, a.resolved.s0, d.resolved.s0
    );
    // The report's words.
    let j = c.to_json();
    assert_eq!(j["v_max_from"], "urdf");
    assert_eq!(j["tau_max_from"], "urdf");
    assert_eq!(j["v_max"], serde_json::json!(V));
    assert_eq!(j["tau_max"], serde_json::json!(TAU));
    assert_eq!(j["s0"], serde_json::json!(c.resolved.s0));
    assert_eq!(
        j["summary"],
        "limits: v_max from the URDF, tau_max from the URDF"
    );
    assert_eq!(a.to_json()["tau_max_from"], serde_json::Value::Null);
}

#[test]
fn scenario_keys_override_the_file() {
    let from_file = load(&with_limits("planar3.urdf", |k| lim(V[k], TAU[k])));
    let bare = load(&with_limits("planar3.urdf", |_| String::new()));
    // v_max from the scenario, tau_max from the file.
    let a = report(&scenario(PLANAR, "[limits]\nv_max = [0.3]\n"), &from_file);
    let b = report(
        &scenario(
            PLANAR,
            "[limits]\nv_max = [0.3]\ntau_max = [40.0, 20.0, 10.0]\n",
        ),
        &bare,
    );
    same_bits(&a, &b);
    assert_eq!(a.picked.limits.v_max, [0.3]);
    assert_eq!(
        (a.picked.v_max_from, a.picked.tau_max_from),
        (LimitSource::Scenario, Some(LimitSource::Urdf))
    );
    assert_eq!(
        a.picked.summary(),
        "limits: v_max from the scenario, tau_max from the URDF"
    );
    // tau_max from the scenario, v_max from the file.
    let c = report(&scenario(PLANAR, "[limits]\ntau_max = [5.0]\n"), &from_file);
    let d = report(
        &scenario(
            PLANAR,
            "[limits]\nv_max = [0.5, 0.5, 1.0]\ntau_max = [5.0]\n",
        ),
        &bare,
    );
    same_bits(&c, &d);
    assert_eq!(
        (c.picked.v_max_from, c.picked.tau_max_from),
        (LimitSource::Urdf, Some(LimitSource::Scenario))
    );
    // Overriding changes the answer: the file's own limits give another S0.
    let own = report(&scenario(PLANAR, ""), &from_file);
    assert_ne!(own.resolved.s0, a.resolved.s0);
    assert_ne!(own.resolved.s0, c.resolved.s0);
    // A bad scenario value is still the scenario's error, file or not.
    let e = auto_s0::resolve_parts(
        &scenario(PLANAR, "[limits]\nv_max = [0.5, -1.0, 0.5]\n"),
        &from_file,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("limits.v_max") && e.contains("joint 2"), "{e}");
}

#[test]
fn missing_limits_error_and_warning_texts() {
    // No v_max anywhere: one message naming both places and the joints.
    let partial = load(&with_limits("planar3.urdf", |k| {
        if k == 1 {
            lim(0.0, TAU[k])
        } else {
            lim(V[k], 0.0)
        }
    }));
    let e = auto_s0::resolve(&scenario(PLANAR, ""), &partial).unwrap_err();
    let PlanCliError::Invalid(m) = e else {
        panic!("{e:?}")
    };
    assert_eq!(
        m,
        "s0 = \"auto\" needs joint-rate limits: give v_max (rad/s) in the scenario's [limits] table, or <limit velocity> for every moving joint in the robot file (not given for joint 'elbow')"
    );
    let bare = load(&with_limits("planar3.urdf", |_| String::new()));
    let m = auto_s0::resolve(&scenario(PLANAR, "[limits]\nside = 1\n"), &bare)
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("(not given for joints 'shoulder', 'elbow' and 'wrist')"),
        "{m}"
    );
    // Efforts for some joints only: the rate rule alone and a warning.
    let some_effort = load(&with_limits("planar3.urdf", |k| {
        lim(V[k], if k == 2 { 0.0 } else { TAU[k] })
    }));
    let a = report(&scenario(PLANAR, ""), &some_effort);
    assert_eq!(a.picked.tau_max_from, None);
    assert_eq!(
        a.picked.warnings,
        [Warning::DriveLimitMissing {
            attribute: DriveAttr::Effort,
            joints: vec!["wrist".into()]
        }]
    );
    let rates_only = load(&with_limits("planar3.urdf", |k| lim(V[k], 0.0)));
    let b = report(&scenario(PLANAR, ""), &rates_only);
    same_bits(&a, &b);
    // No effort at all, or the scenario's tau_max: nothing to warn about.
    assert!(b.picked.warnings.is_empty());
    let c = report(
        &scenario(PLANAR, "[limits]\ntau_max = [5.0]\n"),
        &some_effort,
    );
    assert!(c.picked.warnings.is_empty());
    // A file without velocity for one joint is fine when the scenario has
    // v_max; its one effort (elbow) is not used, with a warning.
    let d = report(&scenario(PLANAR, "[limits]\nv_max = [0.5]\n"), &partial);
    assert_eq!(d.picked.v_max_from, LimitSource::Scenario);
    assert_eq!(d.picked.tau_max_from, None);
    assert_eq!(
        d.picked.warnings,
        [Warning::DriveLimitMissing {
            attribute: DriveAttr::Effort,
            joints: vec!["shoulder".into(), "wrist".into()]
        }]
    );
    // A [limits] table still goes only with "auto".
    let text = std::fs::read_to_string(root().join("scenarios").join(PLANAR)).unwrap();
    let e = plan::parse_scenario(&format!("{text}\n[limits]\nv_max = [0.5]\n"), PLANAR)
        .unwrap_err()
        .to_string();
    assert!(e.contains("goes only with s0 = \"auto\""), "{e}");
}

const V6: [f64; 6] = [0.4, 0.4, 0.5, 1.0, 1.0, 1.5];

#[test]
fn spatial_file_limits_give_the_scenario_s0_and_efforts_reach_the_spatial_rule() {
    let file = "spatial6_line.toml";
    let rates = load(&with_limits("spatial6.urdf", |k| lim(V6[k], 0.0)));
    let bare = load(&with_limits("spatial6.urdf", |_| String::new()));
    let a = report(&scenario(file, "[limits]\nside = -1\n"), &rates);
    let b = report(
        &scenario(
            file,
            "[limits]\nv_max = [0.4, 0.4, 0.5, 1.0, 1.0, 1.5]\nside = -1\n",
        ),
        &bare,
    );
    same_bits(&a, &b);
    assert!(a.resolved.s0 < 0.0);
    assert_eq!(a.picked.v_max_from, LimitSource::Urdf);
    println!("spatial: S0 from the file {}", a.resolved.s0);
    // The file's efforts go where the scenario's tau_max goes: the
    // spatial torque rule gives the same parts to the bit either way.
    let both = load(&with_limits("spatial6.urdf", |k| {
        lim(V6[k], 10.0 + k as f64)
    }));
    let from_file = report(&scenario(file, "[limits]\nside = -1\n"), &both);
    let from_scenario = report(
        &scenario(
            file,
            "[limits]\ntau_max = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0]\nside = -1\n",
        ),
        &rates,
    );
    same_bits(&from_file, &from_scenario);
    assert_eq!(from_file.picked.tau_max_from, Some(LimitSource::Urdf));
    assert_eq!(
        from_scenario.picked.tau_max_from,
        Some(LimitSource::Scenario)
    );
    let torque = from_file.resolved.torque.unwrap_or(f64::NAN);
    assert!(torque.is_finite() && torque > 0.0, "S0_torque {torque}");
    let picked = auto_s0::pick_limits(&auto_s0::LimitsTable::default(), &both.meta).unwrap();
    assert_eq!(
        picked.limits.tau_max,
        Some(vec![10.0, 11.0, 12.0, 13.0, 14.0, 15.0])
    );
    assert_eq!(picked.tau_max_from, Some(LimitSource::Urdf));
}

/// `dsguard plan` end to end: the summary and the report say where the
/// limits came from, the warning reaches stderr and the report.
#[test]
fn dsguard_plan_reports_the_sources() {
    let dir = std::env::temp_dir().join(format!("dsguard_urdf_limits_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let robot = with_limits("planar3.urdf", |k| {
        lim(V[k], if k == 0 { 0.0 } else { TAU[k] })
    });
    std::fs::write(dir.join("arm.urdf"), robot).unwrap();
    let text = std::fs::read_to_string(root().join("scenarios").join(PLANAR)).unwrap();
    let text: String = text
        .lines()
        .map(|l| {
            if l.starts_with("s0 ") {
                "s0 = \"auto\""
            } else if l.starts_with("robot ") {
                "robot = \"arm.urdf\""
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let sc = dir.join("auto.toml");
    std::fs::write(&sc, text).unwrap();
    let out = dir.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_dsguard"))
        .args(["plan", "--quiet", "--scenario"])
        .arg(&sc)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("S0 = \"auto\" limits: v_max from the URDF, tau_max none"),
        "{stdout}"
    );
    let warning = "<limit effort> is not given (0 or missing) for joint 'shoulder'; the file's effort limits are not used";
    assert!(
        stderr.contains(&format!("dsguard: warning: {warning}")),
        "{stderr}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("auto.json")).unwrap()).unwrap();
    assert_eq!(r["s0_auto"], true);
    assert_eq!(r["s0_limits"]["v_max_from"], "urdf");
    assert_eq!(r["s0_limits"]["tau_max_from"], serde_json::Value::Null);
    assert_eq!(r["s0_limits"]["v_max"], serde_json::json!(V));
    assert_eq!(r["warnings"], serde_json::json!([warning]));
    // The margin is that of the same limits in the scenario.
    let direct = report(
        &scenario(PLANAR, "[limits]\nv_max = [0.5, 0.5, 1.0]\n"),
        &load(&with_limits("planar3.urdf", |_| String::new())),
    );
    // (serde_json's float_roundtrip: the JSON text keeps the bits)
    assert_eq!(
        r["s0"].as_f64().map(f64::to_bits),
        Some(direct.resolved.s0.to_bits())
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

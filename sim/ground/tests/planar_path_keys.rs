//! One planar path definition for both formats: the same table under the
//! plan scenario's `[path]` and under the flight scenario's
//! `[planar_path]` (`dsguard_files::keys::PlanarPathKeys`, the type
//! `dsguard-flight` reads) gives the same `PlanarPath`, and that path is the
//! one written out by hand in radians.

use std::f64::consts::PI;

use dsguard::path::{OrientationLaw, PlanarCurve, PlanarPath};
use dsguard_files::keys::PlanarPathKeys;
use dsguard_ground::plan;
use serde::Deserialize;

const T_F: f64 = 7.0;

/// The flight scenario's table, as `dsguard-flight` nests it.
#[derive(Deserialize)]
struct Flight {
    planar_path: PlanarPathKeys,
}

fn through_plan(table: &str) -> PlanarPath {
    let text = format!("robot = \"r.urdf\"\nt_f = {T_F}\nh = 0.5\ns0 = 1.0\n[path]\n{table}");
    let sc = plan::parse_scenario(&text, "test").unwrap();
    plan::planar_path(&sc).unwrap()
}

fn through_flight(table: &str) -> PlanarPath {
    let f: Flight = toml::from_str(&format!("[planar_path]\n{table}")).unwrap();
    f.planar_path.build("planar_path", T_F).unwrap()
}

fn assert_same(table: &str, expected: &PlanarPath) {
    let (p, f) = (through_plan(table), through_flight(table));
    for k in 0..=20 {
        let t = T_F * f64::from(k) / 20.0;
        let (pp, pf, pe) = (p.pose(t), f.pose(t), expected.pose(t));
        assert_eq!(pp, pf, "{table} t = {t}");
        for i in 0..3 {
            assert!(
                (pp[i] - pe[i]).abs() < 1e-12,
                "{table} t = {t}: {pp:?} {pe:?}"
            );
        }
    }
}

#[test]
fn the_same_table_gives_the_same_path_in_both_formats() {
    let line = "kind = \"line\"\na = [1.0, 0.5]\nb = [0.5, -0.5]\norientation = \"constant\"\norientation_deg = [30.0]\n";
    let c = PlanarCurve::Line {
        a: [1.0, 0.5],
        b: [0.5, -0.5],
    };
    assert_same(
        line,
        &PlanarPath::try_new(c, OrientationLaw::Constant(PI / 6.0), T_F).unwrap(),
    );

    let parabola = "kind = \"parabola\"\na = [1.5, 0.5]\nb = [1.0, -1.5]\nsag = 0.3\norientation = \"linear\"\norientation_deg = [-45.0, 90.0]\n";
    let c = PlanarCurve::Parabola {
        a: [1.5, 0.5],
        b: [1.0, -1.5],
        sag: 0.3,
    };
    let law = OrientationLaw::Linear {
        from: -PI / 4.0,
        to: PI / 2.0,
    };
    assert_same(parabola, &PlanarPath::try_new(c, law, T_F).unwrap());

    let arc = "kind = \"arc\"\ncenter = [0.2, -0.1]\nradius = 0.8\nphi_deg = [10.0, 100.0]\norientation_deg = [15.0]\n";
    let c = PlanarCurve::Arc {
        center: [0.2, -0.1],
        radius: 0.8,
        phi_a: 10f64.to_radians(),
        phi_b: 100f64.to_radians(),
    };
    let law = OrientationLaw::NormalToPath { offset: PI / 12.0 };
    assert_same(arc, &PlanarPath::try_new(c, law, T_F).unwrap());
}

#[test]
fn a_former_flight_key_is_refused_naming_its_replacement() {
    for (old, new) in [
        ("curve = \"line\"", "write kind ="),
        ("phi_a = 0.1", "write phi_deg ="),
        ("theta = 0.1", "write orientation_deg = [angle]"),
        ("offset = 0.1", "write orientation_deg = [offset]"),
    ] {
        let text =
            format!("[planar_path]\nkind = \"line\"\na = [0.0, 0.0]\nb = [1.0, 0.0]\n{old}\n");
        let e = toml::from_str::<Flight>(&text).err().unwrap().to_string();
        assert!(e.contains(new), "{old}: {e}");
        assert!(e.contains("line 5"), "{old}: {e}");
    }
}

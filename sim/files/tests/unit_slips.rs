//! A robot file written in millimetres loads as a kilometre-long arm: the
//! loader cannot know, but it says so (`Warning::FarOffset`) for every
//! offset beyond `FAR_OFFSET_M`, and never for the shipped robots.

use std::path::Path;

use dsguard_files::urdf::{load_file, load_str, LoadOptions, Warning, FAR_OFFSET_M};

fn planar3_text() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/planar3.urdf");
    std::fs::read_to_string(p).unwrap()
}

fn far(w: &[Warning]) -> Vec<(usize, String, f64)> {
    w.iter()
        .filter_map(|w| match w {
            Warning::FarOffset {
                count,
                element,
                length,
            } => Some((*count, element.clone(), *length)),
            _ => None,
        })
        .collect()
}

#[test]
fn offsets_in_millimetres_are_named() {
    let mm = planar3_text()
        .replace("<origin xyz=\"1.2 0 0\"", "<origin xyz=\"1200 0 0\"")
        .replace(
            "<origin xyz=\"0.6 0 0\" rpy=\"0 0 0\"/>\n      <mass value=\"40\"/>",
            "<origin xyz=\"0 600 0\" rpy=\"0 0 0\"/>\n      <mass value=\"40\"/>",
        );
    let r = load_str(&mm, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let f = far(&r.warnings);
    // One warning for the file: how many, and the farthest.
    assert_eq!(f, vec![(2, "joint 'elbow' <origin>".to_owned(), 1200.0)]);
    let text = r
        .warnings
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>();
    let line = text.iter().find(|t| t.contains("elbow")).unwrap();
    assert!(
        line.starts_with("2 offsets more than 100 m from their frames")
            && line.contains("at 1.2000e3 m")
            && line.contains("millimetres"),
        "{line}"
    );
    // Just inside the bound: no warning.
    let near = planar3_text().replace(
        "<origin xyz=\"1.2 0 0\"",
        &format!("<origin xyz=\"{} 0 0\"", FAR_OFFSET_M * 0.999),
    );
    let r = load_str(&near, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    assert!(far(&r.warnings).is_empty(), "{:?}", r.warnings);
}

#[test]
fn the_shipped_robots_draw_no_unit_warning() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for f in [
        "planar3",
        "spatial6",
        "ur20_spacecraft",
        "gen3_7dof_spacecraft",
    ] {
        let r = load_file(
            &root.join(format!("robots/{f}.urdf")),
            &LoadOptions::default(),
        )
        .unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(far(&r.warnings).is_empty(), "{f}: {:?}", r.warnings);
    }
}

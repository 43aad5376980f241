//! Every unsupported or malformed robot file gives one specific error that
//! names the element at fault.

use dsguard_files::urdf::{
    load_str, LoadError, LoadOptions, PlanarMode, MAX_URDF_BYTES, MAX_URDF_DEPTH, MAX_URDF_ELEMENTS,
};

const INERTIAL: &str = r#"<inertial><origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="10"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#;
const BASE: &str = r#"<link name="base"><inertial><mass value="200"/>
      <inertia ixx="30" ixy="0" ixz="0" iyy="30" iyz="0" izz="30"/></inertial></link>"#;

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{INERTIAL}</link>"#)
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, axis: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
      <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="{axis}"/></joint>"#
    )
}

/// A planar 3-joint arm `base - l1 - l2 - l3` with joints `j1..j3` about z.
fn arm3() -> String {
    let mut s = String::from(BASE);
    let names = ["base", "l1", "l2", "l3"];
    for k in 1..4 {
        s += &link(names[k]);
        s += &joint(
            &format!("j{k}"),
            "revolute",
            names[k - 1],
            names[k],
            "0 0 1",
        );
    }
    s.replace(
        "<axis xyz=\"0 0 1\"/>",
        "<axis xyz=\"0 0 1\"/><limit lower=\"-3\" upper=\"3\" effort=\"1\" velocity=\"1\"/>",
    )
}

fn robot(body: &str) -> String {
    format!("<?xml version=\"1.0\"?>\n<robot name=\"t\">\n{body}\n</robot>")
}

fn load(body: &str) -> Result<(), LoadError> {
    load_str(&robot(body), &LoadOptions::default()).map(|_| ())
}

fn load_with(body: &str, opts: LoadOptions) -> Result<(), LoadError> {
    load_str(&robot(body), &opts).map(|_| ())
}

/// The error and its text, which must name `needle` and be one line.
fn expect(err: Result<(), LoadError>, needle: &str) -> LoadError {
    let e = err.expect_err("the file must be rejected");
    let text = e.to_string();
    assert!(text.contains(needle), "'{text}' should name '{needle}'");
    assert!(!text.contains('\n'), "'{text}' should be one line");
    e
}

#[test]
fn the_good_arm_loads() {
    load(&arm3()).unwrap();
}

#[test]
fn not_xml_or_not_urdf() {
    let e = load_str(
        "<robot name=\"x\"><link name=\"a\">",
        &LoadOptions::default(),
    );
    assert!(matches!(e, Err(LoadError::Parse(_))), "{e:?}");
    let e = load_str("this is not xml", &LoadOptions::default());
    assert!(
        matches!(e, Err(LoadError::Malformed { line: 1, .. })),
        "{e:?}"
    );
    let e = load("");
    assert!(matches!(e, Err(LoadError::NoLinks)), "{e:?}");
}

#[test]
fn duplicate_and_dangling_names() {
    let e = expect(load(&(arm3() + &link("l2"))), "l2");
    assert_eq!(e, LoadError::DuplicateLink("l2".into()));
    let e = expect(
        load(&(arm3() + &link("l4") + &joint("j2", "fixed", "l3", "l4", "1 0 0"))),
        "j2",
    );
    assert_eq!(e, LoadError::DuplicateJoint("j2".into()));
    let e = expect(
        load(&(arm3() + &joint("jx", "fixed", "l3", "ghost", "1 0 0"))),
        "ghost",
    );
    assert!(matches!(e, LoadError::UnknownLink { .. }));
}

#[test]
fn tree_shape_errors() {
    // A second tree.
    let e = expect(load(&(arm3() + &link("loose"))), "loose");
    assert!(matches!(e, LoadError::SeveralRoots { .. }));
    // A link with two parents.
    let e = expect(
        load(&(arm3() + &joint("j_extra", "fixed", "l1", "l3", "1 0 0"))),
        "l3",
    );
    assert!(matches!(e, LoadError::TwoParents { .. }));
    // Branching: two moving joints on l1.
    let e = expect(
        load(&(arm3() + &link("side") + &joint("j_side", "revolute", "l1", "side", "0 0 1"))),
        "j_side",
    );
    assert!(matches!(e, LoadError::Branching { .. }));
    // Branching through a fixed link is still branching.
    let body = arm3()
        + &link("mount")
        + &joint("j_mount", "fixed", "l1", "mount", "1 0 0")
        + &link("side")
        + &joint("j_side", "continuous", "mount", "side", "0 0 1");
    let e = expect(load(&body), "j_side");
    assert!(matches!(e, LoadError::Branching { .. }));
}

#[test]
fn loops_are_rejected() {
    // base is the child of j_loop: no root at all.
    let e = load(&(arm3() + &joint("j_loop", "fixed", "l3", "base", "1 0 0")));
    assert!(matches!(e, Err(LoadError::NoRoot)), "{e:?}");
    // A detached loop next to a valid tree.
    let body = arm3()
        + &link("a")
        + &link("b")
        + &joint("ja", "fixed", "a", "b", "1 0 0")
        + &joint("jb", "fixed", "b", "a", "1 0 0");
    let e = load(&body);
    assert!(matches!(e, Err(LoadError::Unreachable(_))), "{e:?}");
}

#[test]
fn unsupported_joint_types() {
    for kind in ["prismatic", "floating", "planar"] {
        let body = arm3().replacen("type=\"revolute\"", &format!("type=\"{kind}\""), 1);
        let e = expect(load(&body), "j1");
        assert!(
            matches!(e, LoadError::UnsupportedJoint { kind: k, .. } if k == kind),
            "{kind}: {e:?}"
        );
    }
    let body = arm3().replacen(
        "<axis xyz=\"0 0 1\"/>",
        "<axis xyz=\"0 0 1\"/><mimic joint=\"j2\"/>",
        1,
    );
    let e = expect(load(&body), "j1");
    assert_eq!(e, LoadError::Mimic("j1".into()));
}

#[test]
fn mass_and_inertia_errors() {
    // A moving link without <inertial>.
    let body = arm3().replacen(&link("l2"), "<link name=\"l2\"/>", 1);
    let e = expect(load(&body), "l2");
    assert_eq!(e, LoadError::MissingInertial("l2".into()));
    // The base without any mass.
    let body = arm3().replacen(BASE, "<link name=\"base\"/>", 1);
    let e = expect(load(&body), "base");
    assert_eq!(e, LoadError::BaseWithoutMass("base".into()));
    // A massless root frame whose fixed link carries the base mass is fine.
    let body = arm3().replacen(
        BASE,
        &(String::from("<link name=\"base\"/>")
            + &BASE.replace("name=\"base\"", "name=\"bus\"")
            + &joint("bus_mount", "fixed", "base", "bus", "1 0 0")),
        1,
    );
    load(&body).unwrap();
    // Zero and negative mass on a moving link.
    for m in ["0", "-2"] {
        let body = arm3().replacen(
            &link("l3"),
            &link("l3").replace("<mass value=\"10\"/>", &format!("<mass value=\"{m}\"/>")),
            1,
        );
        let e = expect(load(&body), "l3");
        assert!(matches!(e, LoadError::BadMass { .. }), "{e:?}");
    }
    // Negative mass on a fixed link.
    let body = arm3()
        + r#"<link name="lump"><inertial><mass value="-1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>"#
        + &joint("j_lump", "fixed", "l3", "lump", "1 0 0");
    let e = expect(load(&body), "lump");
    assert!(matches!(e, LoadError::BadMass { .. }), "{e:?}");
    // Not positive definite, and the triangle inequality.
    for (inertia, what) in [
        (
            "ixx=\"0.1\" ixy=\"0\" ixz=\"0\" iyy=\"-1\" iyz=\"0\" izz=\"1\"",
            "positive definite",
        ),
        (
            "ixx=\"0.1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"3\"",
            "triangle",
        ),
        (
            "ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"",
            "positive definite",
        ),
    ] {
        let body = arm3().replacen(
            &link("l1"),
            &link("l1").replace(
                "ixx=\"0.1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"",
                inertia,
            ),
            1,
        );
        let e = expect(load(&body), "l1");
        assert!(matches!(e, LoadError::BadInertia { .. }), "{e:?}");
        assert!(e.to_string().contains(what), "{e}");
    }
    // NaN in an inertial.
    let body = arm3().replacen("<mass value=\"10\"/>", "<mass value=\"NaN\"/>", 1);
    let e = expect(load(&body), "l1");
    assert!(matches!(e, LoadError::NonFinite { .. }), "{e:?}");
}

#[test]
fn axis_origin_and_limit_errors() {
    let body = arm3().replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 2\"/>", 1);
    let e = expect(load(&body), "j1");
    assert!(
        matches!(e, LoadError::AxisNotUnit { norm, .. } if norm == 2.0),
        "{e:?}"
    );
    let body = arm3().replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 0\"/>", 1);
    let e = expect(load(&body), "j1");
    assert!(matches!(e, LoadError::AxisNotUnit { .. }), "{e:?}");
    let body = arm3().replacen("<origin xyz=\"1 0 0\"", "<origin xyz=\"1 inf 0\"", 1);
    let e = expect(load(&body), "j1");
    assert!(matches!(e, LoadError::NonFinite { .. }), "{e:?}");
    let body = arm3().replacen("lower=\"-3\" upper=\"3\"", "lower=\"1\" upper=\"-1\"", 1);
    let e = expect(load(&body), "j1");
    assert!(matches!(e, LoadError::BadLimit { .. }), "{e:?}");
}

#[test]
fn end_effector_errors() {
    let opts = |ee: &str| LoadOptions {
        ee_link: Some(ee.into()),
        planar: PlanarMode::Detect,
        locks: Vec::new(),
        task: None,
    };
    let e = expect(load_with(&arm3(), opts("nowhere")), "nowhere");
    assert_eq!(e, LoadError::UnknownEeLink("nowhere".into()));
    let e = expect(load_with(&arm3(), opts("l2")), "l2");
    assert!(matches!(e, LoadError::EeNotOnLastBody { .. }), "{e:?}");
    // Two leaves on the last body without --ee.
    let body = arm3()
        + "<link name=\"tip_a\"/><link name=\"tip_b\"/>"
        + &joint("ja", "fixed", "l3", "tip_a", "1 0 0")
        + &joint("jb", "fixed", "l3", "tip_b", "1 0 0");
    let e = expect(load(&body), "tip_a");
    assert!(matches!(e, LoadError::AmbiguousEe(_)), "{e:?}");
    load_with(&body, opts("tip_b")).unwrap();
}

#[test]
fn joint_count_and_planarity_errors() {
    // 8 moving joints: above every supported count.
    let mut eight = arm3();
    let names = ["l3", "l4", "l5", "l6", "l7", "l8"];
    for k in 1..6 {
        eight += &link(names[k]);
        eight += &joint(
            &format!("j{}", k + 3),
            "continuous",
            names[k - 1],
            names[k],
            "1 0 0",
        );
    }
    let e = expect(load(&eight), "8 moving joints");
    assert!(matches!(e, LoadError::JointCount { found: 8, .. }), "{e:?}");
    expect(load(&eight), "expected 1 to 7 (spatial) or 2 to 4 (planar)");
    // No moving joint.
    let e = expect(load(BASE), "0 moving joints");
    assert!(matches!(e, LoadError::JointCount { found: 0, .. }), "{e:?}");
    let force = LoadOptions {
        planar: PlanarMode::Force,
        ..LoadOptions::default()
    };
    // 3 joints, one axis not along z: detected as spatial (the full task
    // needs 6 joints: the position task), and with --planar not planar,
    // named.
    let position = LoadOptions {
        task: Some(dsguard::Task::POSITION),
        ..LoadOptions::default()
    };
    let body = arm3().replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 1 0\"/>", 2);
    let e = expect(load(&body), "only 3 joints");
    assert!(matches!(e, LoadError::SpatialTask { .. }), "{e:?}");
    // ... and names the joint whose axis keeps the arm out of the plane.
    let text = e.to_string();
    assert!(
        text.contains("not planar, because joint 'j1'") && text.contains("axis"),
        "{text}"
    );
    load_with(&body, position.clone()).unwrap();
    let e = expect(load_with(&body, force.clone()), "j1");
    assert!(matches!(e, LoadError::NotPlanar { .. }), "{e:?}");
    // A centre of mass out of the plane.
    let body = arm3().replacen(
        &link("l2"),
        &link("l2").replace("xyz=\"0.5 0 0\"", "xyz=\"0.5 0 0.1\""),
        1,
    );
    load_with(&body, position).unwrap();
    let e = expect(load_with(&body, force.clone()), "l2");
    assert!(matches!(e, LoadError::NotPlanar { .. }), "{e:?}");
    // --planar on a 6-joint chain: not a planar count.
    let mut six = arm3();
    let names = ["l3", "l4", "l5", "l6"];
    for k in 1..4 {
        six += &link(names[k]);
        six += &joint(
            &format!("j{}", k + 3),
            "continuous",
            names[k - 1],
            names[k],
            "1 0 0",
        );
    }
    load(&six).unwrap();
    let e = expect(load_with(&six, force), "2 to 4 (planar)");
    assert!(matches!(e, LoadError::JointCount { found: 6, .. }), "{e:?}");
}

/// Elements nested `depth` deep inside `<robot>` (which is depth 1).
fn nested(depth: usize) -> String {
    let inner = depth - 1;
    format!(
        "<robot name=\"t\">{BASE}{}{}</robot>",
        "<gazebo>".repeat(inner),
        "</gazebo>".repeat(inner)
    )
}

#[test]
fn a_nesting_bomb_is_refused_before_parsing() {
    // 21,000 levels overflowed the stack (SIGABRT) inside the XML parsers;
    // the pre-check refuses them in one pass, naming the line (BASE ends on
    // line 2).
    let t = std::time::Instant::now();
    let e = load_str(&nested(21_000), &LoadOptions::default()).map(|_| ());
    let e = expect(e, "nested deeper than 32");
    assert_eq!(e, LoadError::TooDeep { line: 2 });
    // Linear: 21,000 levels take well under a second even on a loaded machine.
    assert!(t.elapsed().as_secs_f64() < 1.0, "{:?}", t.elapsed());
    // The limit itself: depth MAX passes the pre-check (and then fails for
    // other reasons: the base is alone), MAX + 1 does not.
    let ok = load_str(&nested(MAX_URDF_DEPTH), &LoadOptions::default()).map(|_| ());
    assert!(!matches!(ok, Err(LoadError::TooDeep { .. })), "{ok:?}");
    let deep = load_str(&nested(MAX_URDF_DEPTH + 1), &LoadOptions::default());
    assert!(matches!(deep, Err(LoadError::TooDeep { .. })), "{deep:?}");
}

#[test]
fn the_root_element_must_be_robot() {
    let text = robot(&arm3());
    load_str(&text, &LoadOptions::default()).unwrap();
    let bad = text
        .replace("<robot", "<robt")
        .replace("</robot>", "</robt>");
    let e = load_str(&bad, &LoadOptions::default()).map(|_| ());
    assert_eq!(expect(e, "<robt>"), LoadError::RootNotRobot("robt".into()));
    let two = format!("{text}<robot name=\"u\"></robot>");
    let e = load_str(&two, &LoadOptions::default()).map(|_| ());
    expect(e, "a second root element");
}

#[test]
fn size_element_count_and_declarations_are_bounded() {
    let pad = format!("<!--{}-->", "x".repeat(MAX_URDF_BYTES));
    let e = load_str(&robot(&(arm3() + &pad)), &LoadOptions::default()).map(|_| ());
    assert!(matches!(expect(e, "bytes"), LoadError::TooLarge { .. }));
    let many = "<gazebo/>".repeat(MAX_URDF_ELEMENTS);
    let e = load_str(&robot(&(arm3() + &many)), &LoadOptions::default()).map(|_| ());
    assert_eq!(expect(e, "elements"), LoadError::TooManyElements);
    let doctype = format!("<!DOCTYPE r [<!ENTITY a \"aaaa\">]>{}", robot(&arm3()));
    let e = load_str(&doctype, &LoadOptions::default()).map(|_| ());
    expect(e, "DOCTYPE");
    for (text, what) in [
        ("<robot name=\"t\"><!-- no end", "unterminated comment"),
        ("<robot name=\"t\"><link name=\"a", "unterminated tag"),
        ("<robot name=\"t\"></link></robot></robot>", "closing tag"),
    ] {
        expect(load_str(text, &LoadOptions::default()).map(|_| ()), what);
    }
}

#[test]
fn names_with_line_breaks_stay_on_one_line() {
    let body = arm3().replace("name=\"l2\"", "name=\"l&#10;2\"");
    let e = load(&(body + &link("l2")));
    let text = expect(e, "\\n").to_string();
    assert!(!text.contains('\r'), "{text}");
}

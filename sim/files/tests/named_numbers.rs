//! Audit 9: a number urdf-rs cannot read is named by its joint or link,
//! element and attribute; geometry (visuals, collisions, materials) never
//! refuses an arm. Before, urdf-rs's own text came through: "not a valid
//! URDF file: custom: invalid float literal" (no place at all) or "Wrong
//! vector element count, expected 3 found 2 for [0.3abc 0 0]" (three
//! words, no joint).

use dsguard_files::urdf::{load_str, LoadError, LoadOptions, LoadedRobot};

const BASE: &str = r#"<link name="base"><inertial><mass value="300"/>
  <inertia ixx="50" ixy="0" ixz="0" iyy="60" iyz="0" izz="70"/></inertial></link>"#;

fn inertial() -> &'static str {
    r#"<inertial><origin xyz="0.25 0 0" rpy="0 0 0"/><mass value="5"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#
}

/// A 7-joint spatial arm; `link2` replaces the body of link `l2` (after
/// its name), `joint1` the body of joint `j1` (after its type), `extra`
/// is appended.
fn arm(joint1: Option<&str>, link2: Option<&str>, extra: &str) -> String {
    let axes = [
        "0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0", "0 0 1",
    ];
    let mut s = format!("<?xml version=\"1.0\"?>\n<robot name=\"a\">{BASE}");
    let mut parent = "base".to_owned();
    for (k, axis) in axes.iter().enumerate() {
        let n = k + 1;
        let body = match (n, link2) {
            (2, Some(b)) => b.to_owned(),
            _ => inertial().to_owned(),
        };
        s += &format!("<link name=\"l{n}\">{body}</link>\n");
        let jbody = match (n, joint1) {
            (1, Some(b)) => b.to_owned(),
            _ => format!(
                r#"<parent link="{parent}"/><child link="l{n}"/>
                <origin xyz="0.3 0.1 0.2" rpy="0.1 0.2 0.3"/><axis xyz="{axis}"/>
                <limit lower="-3" upper="3" effort="0" velocity="0"/>"#
            ),
        };
        s += &format!("<joint name=\"j{n}\" type=\"revolute\">{jbody}</joint>\n");
        parent = format!("l{n}");
    }
    s += r#"<link name="tool"/><joint name="tj" type="fixed"><parent link="l7"/>
      <child link="tool"/><origin xyz="0.5 0 0"/></joint>"#;
    s += extra;
    s + "</robot>"
}

/// Joint 1's body with `origin`, `axis` and `more` written in.
fn j1(origin: &str, axis: &str, more: &str) -> String {
    format!(
        r#"<parent link="base"/><child link="l1"/><origin {origin}/><axis xyz="{axis}"/>
        <limit lower="-3" upper="3" effort="0" velocity="0"/>{more}"#
    )
}

fn load(text: &str) -> Result<LoadedRobot, LoadError> {
    load_str(text, &LoadOptions::default())
}

/// The one-line error of `text`, which must be an [`LoadError::Attribute`].
fn fault(text: &str) -> String {
    let e = load(text).expect_err("the file must be refused");
    assert!(matches!(e, LoadError::Attribute(_)), "{e:?}");
    let line = e.to_string();
    assert!(!line.contains('\n'), "{line}");
    line
}

#[test]
fn bad_joint_numbers_name_the_joint_element_and_attribute() {
    let three = "expected three numbers separated by spaces";
    let cases = [
        (
            j1(r#"xyz="0.3abc 0 0""#, "0 0 1", ""),
            format!("joint 'j1' <origin> xyz=\"0.3abc 0 0\": {three}"),
        ),
        (
            j1(r#"xyz="0 0 0" rpy="0 0""#, "0 0 1", ""),
            format!("joint 'j1' <origin> rpy=\"0 0\": {three}"),
        ),
        (
            j1(r#"xyz="0 0 0""#, "0 1", ""),
            format!("joint 'j1' <axis> xyz=\"0 1\": {three}"),
        ),
        (
            j1(r#"xyz="0 0 0""#, "x y z", ""),
            format!("joint 'j1' <axis> xyz=\"x y z\": {three}"),
        ),
        (
            j1(r#"xyz="0x10 0 0""#, "0 0 1", ""),
            format!("joint 'j1' <origin> xyz=\"0x10 0 0\": {three}"),
        ),
        (
            j1(
                r#"xyz="0 0 0""#,
                "0 0 1",
                r#"<dynamics damping="0.1" friction="x"/>"#,
            ),
            "joint 'j1' <dynamics> friction=\"x\": expected a number".to_owned(),
        ),
        (
            j1(
                r#"xyz="0 0 0""#,
                "0 0 1",
                r#"<safety_controller k_velocity="fast"/>"#,
            ),
            "joint 'j1' <safety_controller> k_velocity=\"fast\": expected a number".to_owned(),
        ),
        (
            j1(r#"xyz="0 0 0""#, "0 0 1", r#"<axis xyz="1 0 0"/>"#),
            "joint 'j1' has more than one <axis>".to_owned(),
        ),
        (
            r#"<child link="l1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>"#.to_owned(),
            "joint 'j1': <parent link=\"...\"> is missing".to_owned(),
        ),
    ];
    for (body, want) in cases {
        let line = fault(&arm(Some(&body), None, ""));
        assert!(line.contains(&want), "'{line}' should say '{want}'");
    }
    // A limit bound that is no number: named, where urdf-rs said
    // "invalid float literal".
    let bad_lower = j1(r#"xyz="0 0 0""#, "0 0 1", "").replace(r#"lower="-3""#, r#"lower="-three""#);
    let line = fault(&arm(Some(&bad_lower), None, ""));
    assert!(
        line.contains("joint 'j1' <limit> lower=\"-three\": expected a number"),
        "{line}"
    );
    // Unnamed or untyped joints.
    for (extra, want) in [
        (
            r#"<link name="x"/><joint type="fixed"><parent link="tool"/><child link="x"/></joint>"#,
            "the 9th <joint>: attribute name is missing",
        ),
        (
            r#"<link name="x"/><joint name="zj"><parent link="tool"/><child link="x"/></joint>"#,
            "joint 'zj': attribute type is missing",
        ),
    ] {
        let line = fault(&arm(None, None, extra));
        assert!(line.contains(want), "'{line}' should say '{want}'");
    }
}

#[test]
fn bad_link_numbers_name_the_link_element_and_attribute() {
    let inertia = r#"<inertia ixx="0.05" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>"#;
    let cases = [
        (
            format!(r#"<inertial><mass value="five"/>{inertia}</inertial>"#),
            "link 'l2' <mass> value=\"five\": expected a number",
        ),
        (
            r#"<inertial><mass value="5"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" izz="1"/></inertial>"#
                .to_owned(),
            "link 'l2' <inertia>: attribute iyz is missing",
        ),
        (
            r#"<inertial><mass value="5"/><inertia ixx="abc" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#
                .to_owned(),
            "link 'l2' <inertia> ixx=\"abc\": expected a number",
        ),
        (
            format!(r#"<inertial><origin xyz="0 0"/><mass value="5"/>{inertia}</inertial>"#),
            "link 'l2' <origin> xyz=\"0 0\": expected three numbers separated by spaces",
        ),
        (
            format!(r#"<inertial>{inertia}</inertial>"#),
            "link 'l2' <inertial>: <mass> is missing",
        ),
        (
            format!(r#"<inertial><mass value="5"/><mass value="6"/>{inertia}</inertial>"#),
            "link 'l2' has more than one <mass>",
        ),
        (
            format!("{}{}", inertial(), inertial()),
            "link 'l2' has more than one <inertial>",
        ),
    ];
    for (body, want) in cases {
        let line = fault(&arm(None, Some(&body), ""));
        assert!(line.contains(want), "'{line}' should say '{want}'");
    }
    let line = fault(&arm(None, None, "<link/>"));
    assert!(
        line.contains("the 10th <link>: attribute name is missing"),
        "{line}"
    );
}

/// Visuals, collisions and materials do not enter the model: broken ones
/// (a box of two numbers, a cylinder without radius, a shape urdf-rs does
/// not know, a colour of three numbers) load the same model as none.
#[test]
fn geometry_never_refuses_an_arm() {
    let plain = load(&arm(None, None, "")).unwrap();
    let geometries = [
        r#"<visual><geometry><box size="1 2"/></geometry></visual>"#,
        r#"<collision><geometry><cylinder length="1"/></geometry></collision>"#,
        r#"<visual><geometry><capsule radius="1" length="2"/></geometry></visual>"#,
        r#"<visual><origin xyz="0 0"/></visual>"#,
        r#"<visual><geometry><sphere radius="1"/></geometry>
           <material name="m"><color rgba="1 0 0"/></material></visual>"#,
        r#"<visual><geometry><mesh filename="package://arm/l2.stl" scale="0.001 0.001 0.001"/>
           </geometry></visual><collision><geometry><mesh filename="l2.stl"/></geometry></collision>"#,
    ];
    for g in geometries {
        let body = format!("{}{g}", inertial());
        let robot = load(&arm(None, Some(&body), "")).unwrap_or_else(|e| panic!("{g}: {e}"));
        assert_eq!(robot, plain, "{g}");
    }
    let robot = load(&arm(
        None,
        None,
        r#"<material name="grey"><color rgba="0.5 0.5"/></material>"#,
    ))
    .unwrap();
    assert_eq!(robot, plain);
}

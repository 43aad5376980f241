//! The real arms shipped in `robots/` (a UR20 and a Kinova Gen3 7-DOF, each
//! on a spacecraft bus), `--lock`, and the loader's warnings.

mod common;

use common::{read, robot_file};

use dsguard::kinematics::Kinematics;
use dsguard::{Mat3, RobotModel, Vec3};
use dsguard_files::urdf::{
    chain_with, load_file, load_str, locks_from_toml, LoadError, LoadOptions, LoadedModel, Lock,
    Warning,
};

/// Whether the loader turns 7-joint chains into models (it does since the
/// any-size loader); `gen3_loads_as_a_seven_joint_model` asserts the load
/// and its model, and the count error for an 8-joint chain made from it.
const SEVEN_JOINTS_SUPPORTED: bool = true;
const _: () = assert!(SEVEN_JOINTS_SUPPORTED, "the loader takes 7-joint arms");

/// Published link masses (kg), UR20 (Universal Robots' DH table).
const UR20_LINKS: [f64; 6] = [16.343, 29.632, 7.879, 3.054, 3.126, 0.846];
/// Published link masses (kg), Kinova Gen3 7-DOF without vision module.
const GEN3_LINKS: [f64; 7] = [1.3773, 1.1636, 1.1636, 0.9302, 0.6781, 0.6781, 0.364];
/// Kinova Gen3 fixed base (kg), merged into the bus.
const GEN3_BASE: f64 = 1.697;

fn locks(pairs: &[(&str, f64)]) -> LoadOptions {
    LoadOptions {
        locks: pairs
            .iter()
            .map(|(j, v)| Lock {
                joint: (*j).to_owned(),
                value: *v,
            })
            .collect(),
        ..LoadOptions::default()
    }
}

fn spatial(r: &dsguard_files::urdf::LoadedRobot) -> RobotModel<6> {
    match r.model {
        LoadedModel::Spatial6(m) => m,
        other => panic!("expected a spatial 6-joint model, got {other}"),
    }
}

fn near(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tol {tol:e})");
}

fn near3(a: &Vec3, b: &Vec3, tol: f64, what: &str) {
    assert!((a - b).abs().max() <= tol, "{what}: {a:?} vs {b:?}");
}

fn near33(a: &Mat3, b: &Mat3, tol: f64, what: &str) {
    assert!((a - b).abs().max() <= tol, "{what}: {a:?} vs {b:?}");
}

#[test]
fn ur20_loads_with_the_published_masses_and_inertias() {
    let r = load_file(&robot_file("ur20_spacecraft.urdf"), &LoadOptions::default()).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!(r.meta.joint_names.len(), 6);
    assert_eq!(r.meta.ee_link, "flange");
    let m = spatial(&r);
    near(m.base().mass(), 1500.0, 1e-12, "bus mass");
    let arm: f64 = m.links().iter().map(|l| l.mass()).sum();
    near(arm, 60.88, 1e-12, "arm mass");
    near(arm + m.base().mass(), 1560.88, 1e-9, "total mass");
    for (k, (l, want)) in m.links().iter().zip(UR20_LINKS).enumerate() {
        near(l.mass(), want, 1e-12, &format!("link {} mass", k + 1));
    }
    // The inertia turned into the URDF link frame keeps its trace; links
    // 2 and 3 are not turned at all.
    let traces = [0.2492, 9.4474, 1.537, 0.015, 0.016, 0.003];
    for (k, (l, t)) in m.links().iter().zip(traces).enumerate() {
        near(
            l.inertia().trace(),
            t,
            1e-12,
            &format!("link {} trace", k + 1),
        );
    }
    near(
        m.links()[1].inertia()[(1, 1)],
        4.6659,
        1e-15,
        "upper arm Iyy",
    );
    near(
        m.links()[1].inertia()[(0, 2)],
        -0.0516,
        1e-15,
        "upper arm Ixz",
    );
    // Shoulder centre of mass: DH [0, -0.0610, 0.0062] turned by alpha1.
    near3(
        m.links()[0].com(),
        &Vec3::new(0.0, -0.0062, 0.1753),
        1e-15,
        "shoulder CM",
    );
    // At q = 0 the flange is at (a2 + a3, -(d4 + d6), d1 - d5) from the
    // arm base, which is at (0.6, 0, 0.8) on the bus.
    let mut k = Kinematics::<6>::default();
    k.update(&m, &[0.0; 6]);
    let want = Vec3::new(
        0.6 - 0.862 - 0.7287,
        -(0.2010 + 0.1543),
        0.8 + 0.2363 - 0.1593,
    );
    near3(&k.rho_e, &want, 1e-12, "flange at q = 0");
}

#[test]
fn gen3_chain_has_the_published_masses() {
    let c = chain_with(&read("gen3_7dof_spacecraft.urdf"), &LoadOptions::default()).unwrap();
    assert!(c.warnings.is_empty(), "{:?}", c.warnings);
    assert_eq!(c.joints.len(), 7);
    let names: Vec<String> = (1..=7).map(|k| format!("joint_{k}")).collect();
    assert_eq!(c.meta.joint_names, names);
    assert_eq!(c.meta.body_links[0], vec!["bus", "arm_base"]);
    assert_eq!(c.meta.ee_link, "tool");
    near(c.base.0, 500.0 + GEN3_BASE, 1e-12, "bus + arm base");
    for (k, (l, want)) in c.links.iter().zip(GEN3_LINKS).enumerate() {
        near(l.0, want, 1e-15, &format!("link {} mass", k + 1));
    }
    let arm: f64 = c.links.iter().map(|l| l.0).sum();
    near(arm, 6.3549, 1e-12, "moving links");
    near(arm + c.base.0, 508.0519, 1e-9, "total mass");
    // The arm base (1.697 kg at 0.084487 m above the mount) moves the base
    // body's centre of mass up from the bus centre.
    let z = 1.697 * (0.6 + 0.084487) / 501.697;
    near(c.base.1.z, z, 1e-12, "base body CM z");
    assert_eq!(
        c.meta.joint_limits,
        vec![
            None,
            Some((-2.41, 2.41)),
            None,
            Some((-2.66, 2.66)),
            None,
            Some((-2.23, 2.23)),
            None
        ]
    );
    // The core itself takes the 7-joint model.
    c.to_model::<7>().unwrap();
}

#[test]
fn gen3_loads_as_a_seven_joint_model() {
    let text = read("gen3_7dof_spacecraft.urdf");
    let r = load_str(&text, &LoadOptions::default()).unwrap();
    assert_eq!(r.joint_count(), 7);
    // The default task is the full one: 7 joints make the arm redundant.
    assert_eq!(r.task(), dsguard::Task::FULL);
    assert!(r.task().is_redundant(7));
    let LoadedModel::Spatial7(m) = r.model else {
        panic!("expected the 7-joint spatial model, got {}", r.model);
    };
    // The loaded model is the chain's own 7-joint model, part for part.
    let chain = chain_with(&text, &LoadOptions::default())
        .unwrap()
        .to_model::<7>()
        .unwrap();
    assert_eq!(m, chain);
    for (k, (l, want)) in m.links().iter().zip(GEN3_LINKS).enumerate() {
        near(l.mass(), want, 1e-12, &format!("link {} mass", k + 1));
    }
    assert_eq!(
        r.meta.joint_names,
        (1..=7).map(|k| format!("joint_{k}")).collect::<Vec<_>>()
    );

    // The same arm with one joint more (a small wrist link on the tool
    // frame) exceeds every supported count: the error lists the joints and
    // says how many to lock to get back to 7.
    let eight = text.replacen(
        "</robot>",
        r#"<link name="wrist8"><inertial><mass value="0.2"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="joint_8" type="continuous"><parent link="tool"/><child link="wrist8"/>
      <origin xyz="0 0 0.01" rpy="0 0 0"/><axis xyz="0 0 1"/></joint>
</robot>"#,
        1,
    );
    assert_ne!(eight, text, "the file changed");
    let e = load_str(&eight, &LoadOptions::default()).unwrap_err();
    let LoadError::JointCount { found, joints, .. } = &e else {
        panic!("expected the count error, got {e:?}");
    };
    assert_eq!(*found, 8);
    let listed: Vec<(&str, &str)> = joints.iter().map(|j| (j.name.as_str(), j.kind)).collect();
    assert_eq!(listed[0], ("joint_1", "continuous"));
    assert_eq!(listed[6], ("joint_7", "continuous"));
    let text = e.to_string();
    for needle in [
        "8 moving joints",
        "joint_1 (continuous)",
        "joint_7 (continuous)",
        "expected 1 to 7 (spatial) or 2 to 4 (planar)",
        "lock 1 of them with --lock JOINT=VALUE to leave 7",
    ] {
        assert!(text.contains(needle), "'{text}' should say '{needle}'");
    }
    assert!(!text.contains('\n'), "{text}");
}

/// Total inertia about the system centre of mass, base frame, from the
/// link frames of a configuration.
fn system_inertia<const N: usize>(m: &RobotModel<N>, k: &Kinematics<N>) -> Mat3 {
    let mut bodies = vec![(*m.base().inertia(), m.base().mass(), *m.base().com())];
    for (i, l) in m.links().iter().enumerate() {
        let r = k.rot_link_base[i];
        bodies.push((
            r * l.inertia() * r.transpose(),
            l.mass(),
            k.rho_link_base[i],
        ));
    }
    bodies.iter().fold(Mat3::zeros(), |s, (i, mass, rho)| {
        let d = rho - k.c_base;
        s + i + (Mat3::identity() * d.norm_squared() - d * d.transpose()) * *mass
    })
}

/// Locking joint k of the 7-joint Gen3 at v gives a 6-joint model whose
/// kinematics and mass distribution are those of the 7-joint chain with
/// q_k = v: every later link frame, the end-effector frame, the system
/// centre of mass and inertia.
#[test]
fn a_locked_joint_is_fixed_at_its_transform() {
    let text = read("gen3_7dof_spacecraft.urdf");
    let full = chain_with(&text, &LoadOptions::default())
        .unwrap()
        .to_model::<7>()
        .unwrap();
    let configs: [[f64; 6]; 3] = [
        [0.0; 6],
        [0.3, -0.7, 1.1, 0.4, 0.9, -1.3],
        [-2.1, 0.5, -0.4, 2.2, -1.2, 0.6],
    ];
    for (k, v) in [(6usize, 0.7), (3, -1.1), (0, 0.4), (1, 2.0)] {
        let name = format!("joint_{}", k + 1);
        let r = load_str(&text, &locks(&[(&name, v)])).unwrap();
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        assert_eq!(r.joint_count(), 6);
        assert!(!r.meta.joint_names.contains(&name), "{name} still moves");
        let m = spatial(&r);
        // The locked joint's child link is merged into the body before it.
        let merged = &r.meta.body_links[k];
        let want_child = [
            "shoulder",
            "half_arm_1",
            "half_arm_2",
            "forearm",
            "wrist_1",
            "wrist_2",
            "bracelet",
        ][k];
        assert!(
            merged.iter().any(|l| l == want_child),
            "lock {name}: {merged:?}"
        );
        for q6 in configs {
            let mut q7 = [0.0; 7];
            let mut it = q6.iter();
            for (i, q) in q7.iter_mut().enumerate() {
                *q = if i == k { v } else { *it.next().unwrap() };
            }
            let (mut a, mut b) = (Kinematics::<6>::default(), Kinematics::<7>::default());
            a.update(&m, &q6);
            b.update(&full, &q7);
            let tag = format!("lock {name}={v} q={q6:?}");
            near3(&a.rho_e, &b.rho_e, 1e-12, &format!("{tag} EE point"));
            near33(
                &a.rot_e_base,
                &b.rot_e_base,
                1e-12,
                &format!("{tag} EE frame"),
            );
            for i in k..6 {
                near33(
                    &a.rot_link_base[i],
                    &b.rot_link_base[i + 1],
                    1e-12,
                    &format!("{tag} link frame {}", i + 2),
                );
                near3(
                    &a.o_joint_base[i],
                    &b.o_joint_base[i + 1],
                    1e-12,
                    &format!("{tag} joint origin {}", i + 2),
                );
            }
            near3(&a.c_base, &b.c_base, 1e-12, &format!("{tag} system CM"));
            near33(
                &system_inertia(&m, &a),
                &system_inertia(&full, &b),
                1e-10,
                &format!("{tag} system inertia"),
            );
        }
    }
}

// Small hand-written files.

const BASE: &str = r#"<link name="base"><inertial><mass value="200"/>
      <inertia ixx="30" ixy="0" ixz="0" iyy="30" iyz="0" izz="30"/></inertial></link>"#;

fn link(name: &str) -> String {
    format!(
        r#"<link name="{name}"><inertial><origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="10"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#
    )
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, axis: &str, extra: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
      <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="{axis}"/>{extra}</joint>"#
    )
}

const LIMIT: &str = r#"<limit lower="-3" upper="3" effort="1" velocity="1"/>"#;

/// A serial chain `base - l1 - ... - ln`, joints `j1..jn` revolute about
/// `axes[k]` with limits.
fn arm(axes: &[&str]) -> String {
    let mut s = String::from(BASE);
    for (k, axis) in axes.iter().enumerate() {
        let parent = if k == 0 {
            "base".to_owned()
        } else {
            format!("l{k}")
        };
        s += &link(&format!("l{}", k + 1));
        s += &joint(
            &format!("j{}", k + 1),
            "revolute",
            &parent,
            &format!("l{}", k + 1),
            axis,
            LIMIT,
        );
    }
    s
}

fn robot(body: &str) -> String {
    format!("<?xml version=\"1.0\"?>\n<robot name=\"t\">\n{body}\n</robot>")
}

const PLANAR: [&str; 3] = ["0 0 1"; 3];
const SEVEN: [&str; 7] = [
    "0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1", "0 1 0", "0 0 1",
];

/// Two fingers on l7 like a gripper: prismatic, the second one mimics the
/// first.
fn with_fingers(body: String) -> String {
    let finger = |n: &str| {
        format!(
            r#"<link name="{n}"><inertial><mass value="0.1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>"#
        )
    };
    let lim = r#"<limit lower="0" upper="0.04" effort="1" velocity="1"/>"#;
    body + &finger("finger_l")
        + &finger("finger_r")
        + &joint("finger_joint1", "prismatic", "l7", "finger_l", "0 1 0", lim)
        + &joint(
            "finger_joint2",
            "prismatic",
            "l7",
            "finger_r",
            "0 -1 0",
            &format!("{lim}<mimic joint=\"finger_joint1\"/>"),
        )
}

#[test]
fn a_gripper_arm_lists_its_joints_and_what_to_lock() {
    let text = robot(&with_fingers(arm(&SEVEN)));
    let e = load_str(&text, &LoadOptions::default()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, LoadError::JointCount { found: 9, .. }), "{e:?}");
    for needle in [
        "9 moving joints",
        "j1 (revolute)",
        "j7 (revolute), finger_joint1 (prismatic), finger_joint2 (prismatic, mimic)",
        "--lock finger_joint1=0 --lock finger_joint2=0",
        "expected 1 to 7 (spatial) or 2 to 4 (planar)",
    ] {
        assert!(msg.contains(needle), "'{msg}' should say '{needle}'");
    }
    // Locking the fingers leaves 7: nothing more to lock.
    assert!(!msg.contains("more with --lock"), "{msg}");
    assert!(!msg.contains('\n'));
    // Fingers locked: the 7 arm joints remain and load, once the
    // end-effector is named (the fingers are two leaves of the last body).
    let fingers = [("finger_joint1", 0.0), ("finger_joint2", 0.0)];
    let e = load_str(&text, &locks(&fingers)).unwrap_err();
    assert!(matches!(e, LoadError::AmbiguousEe(_)), "{e:?}");
    let seven = LoadOptions {
        ee_link: Some("l7".into()),
        ..locks(&fingers)
    };
    let r = load_str(&text, &seven).unwrap();
    assert_eq!(r.joint_count(), 7);
    assert!(matches!(r.model, LoadedModel::Spatial7(_)), "{}", r.model);
    // And one arm joint more: a 6-joint model.
    // The fingers are two leaves of the last body: the end-effector is named.
    let opts = LoadOptions {
        ee_link: Some("l7".into()),
        ..locks(&[("finger_joint1", 0.0), ("finger_joint2", 0.0), ("j7", 0.0)])
    };
    let r = load_str(&text, &opts).unwrap();
    assert_eq!(r.joint_count(), 6);
    assert_eq!(
        r.meta.body_links[6],
        vec!["l6", "l7", "finger_l", "finger_r"]
    );
    // With the right count, an unlocked finger is named with the fix.
    let e = load_str(
        &text,
        &locks(&[("finger_joint2", 0.0), ("j7", 0.0), ("j6", 0.0)]),
    )
    .unwrap_err();
    assert!(
        matches!(&e, LoadError::UnsupportedJoint { joint, kind: "prismatic" } if joint == "finger_joint1"),
        "{e:?}"
    );
    assert!(e.to_string().contains("--lock finger_joint1="), "{e}");
}

/// A structural error elsewhere in the file comes before the count.
#[test]
fn structural_errors_come_before_the_count() {
    let text = robot(&with_fingers(arm(&SEVEN))).replacen(
        "<mass value=\"10\"/>",
        "<mass value=\"-1\"/>",
        1,
    );
    let e = load_str(&text, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, LoadError::BadMass { .. }), "{e:?}");
    let text = robot(&(arm(&SEVEN) + &joint("jx", "fixed", "l7", "ghost", "1 0 0", "")));
    let e = load_str(&text, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, LoadError::UnknownLink { .. }), "{e:?}");
    let text =
        robot(&arm(&SEVEN)).replacen("lower=\"-3\" upper=\"3\"", "lower=\"1\" upper=\"-1\"", 1);
    let e = load_str(&text, &LoadOptions::default()).unwrap_err();
    assert!(matches!(e, LoadError::BadLimit { .. }), "{e:?}");
}

/// A prismatic joint locked at s puts its child at the joint origin plus
/// s along the axis; the child's mass joins the parent's body.
#[test]
fn a_locked_prismatic_joint_is_offset_along_its_axis() {
    let slide = link("tip").replace("xyz=\"0.5 0 0\"", "xyz=\"0 0 0\"");
    let body = arm(&PLANAR)
        + &slide
        + &joint(
            "slide",
            "prismatic",
            "l3",
            "tip",
            "1 0 0",
            r#"<limit lower="0" upper="0.5" effort="1" velocity="1"/>"#,
        );
    let r = load_str(&robot(&body), &locks(&[("slide", 0.25)])).unwrap();
    let LoadedModel::Planar3(p) = r.model else {
        panic!("expected the planar model");
    };
    assert_eq!(r.meta.ee_link, "tip");
    assert_eq!(r.meta.body_links[3], vec!["l3", "tip"]);
    let l3 = p.model().links()[2];
    near(p.model().ee().point().x, 1.25, 1e-15, "tip at 1 + 0.25 m");
    near(l3.mass(), 20.0, 1e-15, "l3 with the tip");
    // 10 kg at 0.5 and 10 kg at 1.25: 20 kg at 0.875.
    near(l3.com().x, 0.875, 1e-15, "merged CM");
    // Out of the limits: refused with the limits.
    let e = load_str(&robot(&body), &locks(&[("slide", 0.6)])).unwrap_err();
    assert!(matches!(e, LoadError::LockOutOfLimits { .. }), "{e:?}");
    assert!(e.to_string().contains("[0, 0.5]"), "{e}");
}

#[test]
fn bad_locks_are_named() {
    let text = robot(
        &(arm(&PLANAR)
            + "<link name=\"tool\"/>"
            + &joint("tool_mount", "fixed", "l3", "tool", "1 0 0", "")),
    );
    let cases: [(&[(&str, f64)], &str); 3] = [
        (&[("nope", 0.0)], "no joint 'nope'"),
        (&[("tool_mount", 0.0)], "is fixed"),
        (&[("j1", 0.0), ("j1", 1.0)], "locked twice"),
    ];
    for (l, needle) in cases {
        let e = load_str(&text, &locks(l)).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(needle), "'{msg}' should say '{needle}'");
        assert!(!msg.contains('\n'));
    }
    // A name with a line break stays on one line.
    let e = load_str(&text, &locks(&[("a\nb", 0.0)])).unwrap_err();
    assert!(!e.to_string().contains('\n'), "{e}");
}

#[test]
fn lock_syntax_on_the_command_line_and_in_scenarios() {
    assert_eq!(
        Lock::parse("finger_joint1=0.02").unwrap(),
        Lock {
            joint: "finger_joint1".into(),
            value: 0.02
        }
    );
    assert_eq!(Lock::parse(" j = -1.5 ").unwrap().value, -1.5);
    for bad in ["j1", "=1", "j1=x", "j1=inf", "j1=NaN", "j1="] {
        let e = Lock::parse(bad).unwrap_err();
        assert!(!e.contains('\n') && e.contains('\''), "{bad}: {e}");
    }
    let table: toml::Value = toml::from_str("lock = { finger_joint1 = 0.0, j7 = 1 }").unwrap();
    let got = locks_from_toml(&table["lock"]).unwrap();
    assert_eq!(got.len(), 2);
    assert_eq!(got[0].joint, "finger_joint1");
    assert_eq!(got[1].value, 1.0);
    let list: toml::Value = toml::from_str("lock = [\"j7=0.5\", \"j6=-1\"]").unwrap();
    let got = locks_from_toml(&list["lock"]).unwrap();
    assert_eq!((got[0].joint.as_str(), got[1].value), ("j7", -1.0));
    for bad in [
        "lock = 3",
        "lock = { j = \"x\" }",
        "lock = [1]",
        "lock = [\"j\"]",
    ] {
        let v: toml::Value = toml::from_str(bad).unwrap();
        let e = locks_from_toml(&v["lock"]).unwrap_err();
        assert!(e.starts_with("lock: "), "{bad}: {e}");
    }
}

fn warnings_of(body: &str) -> Vec<Warning> {
    load_str(&robot(body), &LoadOptions::default())
        .unwrap()
        .warnings
}

fn one_line_naming(w: &Warning, needle: &str) {
    let t = w.to_string();
    assert!(t.contains(needle), "'{t}' should name '{needle}'");
    assert!(!t.contains('\n'), "{t}");
}

#[test]
fn nearly_unit_axes_are_normalised_with_a_warning() {
    assert!(warnings_of(&arm(&PLANAR)).is_empty());
    // 0.7071 (1, 1): norm 1 - 9.6e-6, as written by hand.
    let mut six = arm(&[
        "0 0 1",
        "0 0.7071 0.7071",
        "0 0 1",
        "1 0 0",
        "0 1 0",
        "1 0 0",
    ]);
    let w = warnings_of(&six);
    assert_eq!(w.len(), 1, "{w:?}");
    assert!(
        matches!(&w[0], Warning::AxisNormalised { joint, norm } if joint == "j2" && (norm - 0.999_990_4).abs() < 1e-7),
        "{w:?}"
    );
    one_line_naming(&w[0], "j2");
    // The normalised axis is the exact unit vector.
    let exact = arm(&[
        "0 0 1",
        "0 0.7071067811865476 0.7071067811865476",
        "0 0 1",
        "1 0 0",
        "0 1 0",
        "1 0 0",
    ]);
    assert!(warnings_of(&exact).is_empty());
    let a = spatial(&load_str(&robot(&six), &LoadOptions::default()).unwrap());
    let b = spatial(&load_str(&robot(&exact), &LoadOptions::default()).unwrap());
    near3(
        a.joints()[1].axis(),
        b.joints()[1].axis(),
        1e-16,
        "normalised axis",
    );
    // Just inside and just outside the tolerance.
    six = arm(&PLANAR).replacen("0 0 1", "0 0 1.0009", 1);
    assert_eq!(warnings_of(&six).len(), 1);
    let e = load_str(
        &robot(&arm(&PLANAR).replacen("0 0 1", "0 0 1.0011", 1)),
        &LoadOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, LoadError::AxisNotUnit { .. }), "{e:?}");
}

#[test]
fn a_revolute_joint_without_limit_is_unlimited_with_a_warning() {
    let body = arm(&PLANAR).replacen(LIMIT, "", 2);
    let r = load_str(&robot(&body), &LoadOptions::default()).unwrap();
    assert_eq!(r.meta.joint_limits, vec![None, None, Some((-3.0, 3.0))]);
    assert_eq!(r.warnings.len(), 2, "{:?}", r.warnings);
    for (w, j) in r.warnings.iter().zip(["j1", "j2"]) {
        assert_eq!(w, &Warning::Unlimited { joint: j.into() });
        one_line_naming(w, j);
    }
    // A <limit> with effort and velocity only has no bounds either.
    let body = arm(&PLANAR).replacen(LIMIT, r#"<limit effort="1" velocity="1"/>"#, 1);
    let w = warnings_of(&body);
    assert_eq!(w, vec![Warning::Unlimited { joint: "j1".into() }]);
    // A locked joint without limits moves nothing: no warning.
    let body = arm(&["0 0 1", "0 0 1", "0 0 1", "0 0 1"]).replacen(LIMIT, "", 1);
    let r = load_str(&robot(&body), &locks(&[("j1", 0.3)])).unwrap();
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn a_base_lighter_than_the_arm_is_reported() {
    // A 4 kg pedestal as root under 30 kg of arm.
    let body = arm(&PLANAR).replacen("<mass value=\"200\"/>", "<mass value=\"4\"/>", 1);
    let w = warnings_of(&body);
    assert_eq!(
        w,
        vec![Warning::LightBase {
            link: "base".into(),
            base: 4.0,
            arm: 30.0
        }]
    );
    one_line_naming(&w[0], "'base'");
    assert!(w[0].to_string().contains("spacecraft"), "{}", w[0]);
    // Locked links count with the body they are fixed to: locking j1 puts
    // l1 (10 kg) on the base, still lighter than the 20 kg left.
    let four = arm(&["0 0 1"; 4]).replacen("<mass value=\"200\"/>", "<mass value=\"4\"/>", 1);
    let r = load_str(&robot(&four), &locks(&[("j1", 0.0)])).unwrap();
    assert_eq!(
        r.warnings,
        vec![Warning::LightBase {
            link: "base".into(),
            base: 14.0,
            arm: 30.0
        }]
    );
}

/// Truncated and corrupted copies of a shipped file fail with one-line
/// errors and never panic.
#[test]
fn mutated_robot_files_still_give_one_line_errors() {
    let text = read("gen3_7dof_spacecraft.urdf");
    let opts = locks(&[("joint_7", 0.0)]);
    load_str(&text, &opts).unwrap();
    let mut cuts = 0;
    for end in (1..text.len()).step_by(97) {
        let Some(part) = text.get(..end) else {
            continue;
        };
        if let Err(e) = load_str(part, &opts) {
            let msg = e.to_string();
            assert!(
                !msg.is_empty() && !msg.contains('\n'),
                "cut at {end}: {msg}"
            );
            cuts += 1;
        }
    }
    assert!(cuts > 50, "{cuts} truncations rejected");
    let mutations = [
        ("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"0 0 NaN\"/>", "<axis>"),
        (
            "<mass value=\"1.1636\"/>",
            "<mass value=\"0\"/>",
            "half_arm_1",
        ),
        ("name=\"joint_3\"", "name=\"joint_2\"", "defined twice"),
        ("iyy=\"0.001072\"", "iyy=\"-0.001072\"", "half_arm_1"),
        (
            "<parent link=\"wrist_1\"/>",
            "<parent link=\"wrist_9\"/>",
            "wrist_9",
        ),
        (
            "rpy=\"1.5707963267948966 0 0\"",
            "rpy=\"inf 0 0\"",
            "joint_2",
        ),
        ("name=\"forearm\"", "name=\"fore_arm\"", "'forearm'"),
        (
            "<link name=\"tool\"/>",
            "<link name=\"tool\"/><link name=\"a&#10;b\"/>",
            "'a\\nb'",
        ),
    ];
    for (from, to, needle) in mutations {
        assert!(text.contains(from), "{from}");
        let bad = text.replacen(from, to, 1);
        let e = load_str(&bad, &opts).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains(needle),
            "{from} -> {to}: '{msg}' should name '{needle}'"
        );
        assert!(!msg.contains('\n'), "{msg}");
    }
    // Locks on a shipped file: out of range, not a joint.
    let e = load_str(&text, &locks(&[("joint_2", 3.0)])).unwrap_err();
    assert!(e.to_string().contains("[-2.41, 2.41]"), "{e}");
    let e = load_str(&text, &locks(&[("end_effector", 0.0)])).unwrap_err();
    assert!(
        matches!(e, LoadError::LockNotMoving { kind: "fixed", .. }),
        "{e:?}"
    );
}

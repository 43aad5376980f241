//! The shipped URDF files, and variants of them that exercise inertial
//! rotations, fixed-joint merging and rotated joint frames, load into the
//! same systems as `dsguard::robots` built by hand: same `S`, `det J*`,
//! `J*`, `D` and `Dq` at several configurations, to 1e-12 relative.

mod common;

use common::{read, robot_file};

use dsguard::{Evaluation, PlanarEvaluation, PlanarModel, RobotModel};
use dsguard_files::urdf::{load_file, load_str, LoadOptions, LoadedModel, PlanarMode};

const REL: f64 = 1e-12;

/// `|a - b| <= REL * scale` entry by entry, `scale` the largest entry of `b`.
fn close(a: &[f64], b: &[f64], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: sizes");
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-300);
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= REL * scale,
            "{what}[{i}]: {x} vs {y} (scale {scale})"
        );
    }
}

fn spatial_configs() -> Vec<[f64; 6]> {
    vec![
        [0.0; 6],
        [0.3, -0.7, 1.1, 0.4, 0.9, -1.3],
        [-2.1, 0.5, -0.4, 2.8, -1.2, 0.6],
        [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        [0.05, 2.9, -2.5, -0.3, 0.02, 3.0],
    ]
}

fn planar_configs() -> Vec<[f64; 3]> {
    vec![
        [0.0; 3],
        [0.4, 1.2, -0.8],
        [-1.7, -0.3, 2.2],
        [3.0, 2.5, 0.1],
        [0.9, 0.0, -3.1],
    ]
}

fn compare_spatial(got: &RobotModel<6>, want: &RobotModel<6>, label: &str) {
    let (mut a, mut b) = (Evaluation::<6>::new(), Evaluation::<6>::new());
    for q in spatial_configs() {
        a.update(got, &q).unwrap();
        b.update(want, &q).unwrap();
        let (ma, mb) = (a.measures(), b.measures());
        let tag = format!("{label} q={q:?}");
        close(&[ma.s], &[mb.s], &format!("{tag} S"));
        close(&[ma.det_jstar], &[mb.det_jstar], &format!("{tag} det J*"));
        close(
            a.jstar_base().as_slice(),
            b.jstar_base().as_slice(),
            &format!("{tag} J*"),
        );
        close(a.d().as_slice(), b.d().as_slice(), &format!("{tag} D"));
        close(a.dq().as_slice(), b.dq().as_slice(), &format!("{tag} Dq"));
        close(
            a.p_e_base().as_slice(),
            b.p_e_base().as_slice(),
            &format!("{tag} p_E"),
        );
    }
}

fn compare_planar(got: &PlanarModel, want: &PlanarModel, label: &str) {
    let (mut a, mut b) = (PlanarEvaluation::new(), PlanarEvaluation::new());
    for q in planar_configs() {
        a.update(got, &q).unwrap();
        b.update(want, &q).unwrap();
        let (ma, mb) = (a.measures(), b.measures());
        let tag = format!("{label} q={q:?}");
        close(&[ma.s], &[mb.s], &format!("{tag} S"));
        close(&[ma.det_jstar], &[mb.det_jstar], &format!("{tag} det J*"));
        close(
            a.jstar_base().as_slice(),
            b.jstar_base().as_slice(),
            &format!("{tag} J*"),
        );
        close(&[a.d_zz()], &[b.d_zz()], &format!("{tag} D_zz"));
        close(
            a.dq_z().as_slice(),
            b.dq_z().as_slice(),
            &format!("{tag} Dq_z"),
        );
        close(
            &a.ee_pose_base()[..2],
            &b.ee_pose_base()[..2],
            &format!("{tag} p_E"),
        );
    }
}

fn spatial(text: &str) -> RobotModel<6> {
    match load_str(text, &LoadOptions::default()).unwrap().model {
        LoadedModel::Spatial6(m) => m,
        other => panic!("expected spatial, got {other:?}"),
    }
}

fn planar(text: &str) -> PlanarModel {
    match load_str(text, &LoadOptions::default()).unwrap().model {
        LoadedModel::Planar3(m) => m,
        other => panic!("expected planar, got {other:?}"),
    }
}

#[test]
fn shipped_spatial6_is_robots_spatial6() {
    let loaded = load_file(&robot_file("spatial6.urdf"), &LoadOptions::default()).unwrap();
    let LoadedModel::Spatial6(m) = loaded.model else {
        panic!("spatial6.urdf did not load as a spatial model");
    };
    compare_spatial(&m, &dsguard::robots::spatial6().unwrap(), "spatial6.urdf");
    assert_eq!(loaded.meta.name, "spatial6");
    assert_eq!(loaded.meta.ee_link, "tool");
    assert_eq!(loaded.meta.joint_names[0], "j1_yaw");
    assert_eq!(loaded.meta.joint_names[5], "j6_roll");
    assert_eq!(loaded.meta.body_links[6], vec!["flange", "tool"]);
}

#[test]
fn shipped_planar3_is_robots_planar3_and_detected_planar() {
    let loaded = load_file(&robot_file("planar3.urdf"), &LoadOptions::default()).unwrap();
    let LoadedModel::Planar3(m) = loaded.model else {
        panic!("planar3.urdf did not load as a planar model");
    };
    compare_planar(&m, &dsguard::robots::planar3().unwrap(), "planar3.urdf");
    // Forcing the planar model gives the same model.
    let forced = load_file(
        &robot_file("planar3.urdf"),
        &LoadOptions {
            ee_link: None,
            planar: PlanarMode::Force,
            locks: Vec::new(),
            task: None,
        },
    )
    .unwrap();
    assert_eq!(forced.model, loaded.model);
    assert_eq!(loaded.meta.joint_limits, vec![None, None, None]);
}

/// Link `forearm` (22 kg rod) split into two 11 kg halves, the second on a
/// fixed child link with a rotated frame; the upper-arm inertia given as a
/// z-rod turned onto x by the inertial `rpy`; joint 4's frame rotated by
/// yaw 90 degrees with the axis expressed in it and link 4 described in the
/// rotated frame. Same physical system as `robots::spatial6`.
#[test]
fn rotated_and_merged_variant_is_the_same_system() {
    let half = std::f64::consts::FRAC_PI_2;
    let mut t = read("spatial6.urdf");
    // Upper arm: inertia of a rod along z, rotated by pitch 90 deg onto x.
    t = t.replace(
        r#"<origin xyz="0.7 0 0" rpy="0 0 0"/>
      <mass value="30"/>
      <inertia ixx="0.0375" ixy="0" ixz="0" iyy="4.918749999999999" iyz="0" izz="4.918749999999999"/>"#,
        &format!(
            r#"<origin xyz="0.7 0 0" rpy="0 {half} 0"/>
      <mass value="30"/>
      <inertia ixx="4.918749999999999" ixy="0" ixz="0" iyy="4.918749999999999" iyz="0" izz="0.0375"/>"#
        ),
    );
    // Forearm: two halves. Each half has I = (rod - 2 * 11 * 0.3^2 on yy, zz) / 2.
    t = t.replace(
        r#"<origin xyz="0.6 0 0.02" rpy="0 0 0"/>
      <mass value="22"/>
      <inertia ixx="0.0275" ixy="0" ixz="0" iyy="2.65375" iyz="0" izz="2.65375"/>
    </inertial>
  </link>"#,
        &format!(
            r#"<origin xyz="0.3 0 0.02" rpy="0 0 0"/>
      <mass value="11"/>
      <inertia ixx="0.01375" ixy="0" ixz="0" iyy="0.336875" iyz="0" izz="0.336875"/>
    </inertial>
  </link>
  <joint name="forearm_split" type="fixed">
    <parent link="forearm"/>
    <child link="forearm_outer"/>
    <origin xyz="0.6 0 0" rpy="0 0 {half}"/>
  </joint>
  <link name="forearm_outer">
    <inertial>
      <origin xyz="0 -0.3 0.02" rpy="0 0 0"/>
      <mass value="11"/>
      <inertia ixx="0.336875" ixy="0" ixz="0" iyy="0.01375" iyz="0" izz="0.336875"/>
    </inertial>
  </link>"#
        ),
    );
    // Joint 4: frame turned by yaw 90 deg; the roll axis (parent x) is the
    // joint frame's -y; link 4's CM and inertia in the turned frame.
    t = t.replace(
        r#"<origin xyz="1.2 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>"#,
        &format!(
            r#"<origin xyz="1.2 0 0" rpy="0 0 {half}"/>
    <axis xyz="0 -1 0"/>"#
        ),
    );
    t = t.replace(
        r#"<origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"/>"#,
        &format!(
            r#"<origin xyz="0 -0.05 0" rpy="0 0 -{half}"/>
      <mass value="4"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.015"/>"#
        ),
    );
    // Joint 5's origin and axis are in link 4's (turned) frame.
    t = t.replace(
        r#"<parent link="wrist_roll"/>
    <child link="wrist_pitch"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>"#,
        &format!(
            r#"<parent link="wrist_roll"/>
    <child link="wrist_pitch"/>
    <origin xyz="0 0 0" rpy="0 0 -{half}"/>"#
        ),
    );
    assert_eq!(t.matches("forearm_outer").count(), 2, "edit 2 applied");
    assert_eq!(t.matches(&format!("rpy=\"0 0 -{half}\"")).count(), 2);
    assert_eq!(t.matches(&format!("rpy=\"0 {half} 0\"")).count(), 1);
    let m = spatial(&t);
    compare_spatial(&m, &dsguard::robots::spatial6().unwrap(), "variant");
}

/// The end-effector chosen by name: the last link itself instead of the
/// tool frame moves the point by 0.25 m, which changes `J*` but not `S`
/// (docs/model.md §5, fact 6).
#[test]
fn ee_by_name() {
    let t = read("spatial6.urdf");
    let opts = LoadOptions {
        ee_link: Some("flange".into()),
        planar: PlanarMode::Detect,
        locks: Vec::new(),
        task: None,
    };
    let loaded = load_str(&t, &opts).unwrap();
    assert_eq!(loaded.meta.ee_link, "flange");
    let LoadedModel::Spatial6(m) = loaded.model else {
        panic!("not spatial");
    };
    assert_eq!(m.ee().point(), &dsguard::Vec3::zeros());
    let want = dsguard::robots::spatial6().unwrap();
    let (mut a, mut b) = (Evaluation::<6>::new(), Evaluation::<6>::new());
    let q = [0.3, -0.7, 1.1, 0.4, 0.9, -1.3];
    a.update(&m, &q).unwrap();
    b.update(&want, &q).unwrap();
    close(&[a.measures().s], &[b.measures().s], "S with ee at flange");
    let diff = (a.jstar_base() - b.jstar_base()).abs().max();
    assert!(diff > 1e-3, "J* should change with the EE point ({diff})");
}

/// A planar arm whose last link has a massless tool frame and a point-mass
/// payload on fixed joints: the payload is merged into link 3.
#[test]
fn point_mass_payload_is_merged() {
    let t = read("planar3.urdf").replace(
        r#"<link name="tool"/>"#,
        r#"<link name="tool"/>
  <joint name="payload_mount" type="fixed">
    <parent link="link3"/>
    <child link="payload"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="payload">
    <inertial>
      <mass value="5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>"#,
    );
    // Two leaves on the last body: the EE must be named.
    let err = load_str(&t, &LoadOptions::default()).unwrap_err();
    assert!(err.to_string().contains("--ee"), "{err}");
    let named = load_str(
        &t,
        &LoadOptions {
            ee_link: Some("tool".into()),
            planar: PlanarMode::Detect,
            locks: Vec::new(),
            task: None,
        },
    )
    .unwrap();
    let LoadedModel::Planar3(p) = named.model else {
        panic!("not planar");
    };
    assert_eq!(p.model().ee().point().x, 0.5);
    // Removing the tool frame leaves one leaf, the payload, found by default.
    let without_tool = planar(&t.replace(r#"<link name="tool"/>"#, "").replace(
        r#"<joint name="tool_mount" type="fixed">
    <parent link="link3"/>
    <child link="tool"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>"#,
        "",
    ));
    assert_eq!(without_tool, p);
    let l3 = p.model().links()[2];
    // 20 kg at 0.25 m plus 5 kg at 0.5 m: 25 kg at 0.3 m; Izz gains
    // 20 * 0.05^2 + 5 * 0.2^2.
    assert!((l3.mass() - 25.0).abs() < 1e-12);
    assert!((l3.com().x - 0.3).abs() < 1e-12);
    let izz = 0.429_166_666_666_666_7 + 20.0 * 0.05 * 0.05 + 5.0 * 0.2 * 0.2;
    assert!((l3.inertia()[(2, 2)] - izz).abs() < 1e-12);
    assert!((l3.inertia()[(0, 0)] - 0.025).abs() < 1e-12);
}

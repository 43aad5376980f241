//! `<limit effort velocity>` of the moving joints (issue 19): read in chain
//! order into `RobotMeta::joint_drive`, 0 or a missing attribute "not
//! given", bad values errors naming the joint and the attribute.

use dsguard_files::urdf::{
    load_str, DriveAttr, DriveLimits, LoadError, LoadOptions, LoadedModel, Lock, Warning,
    MAX_JOINT_EFFORT, MAX_JOINT_VELOCITY,
};

const BASE: &str = r#"<link name="base"><inertial><mass value="200"/>
  <inertia ixx="30" ixy="0" ixz="0" iyy="30" iyz="0" izz="30"/></inertial></link>"#;

fn link(name: &str) -> String {
    format!(
        r#"<link name="{name}"><inertial><origin xyz="0.5 0 0" rpy="0 0 0"/><mass value="10"/>
  <inertia ixx="0.1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#
    )
}

/// A chain `base - l1 - ... - ln`, joint `jk` of type `kinds[k]` about
/// `axes[k]` with the extra text `limits[k]` (a `<limit>` or nothing). The
/// joints are written last to first, so file order is not chain order.
fn chain(kinds: &[&str], axes: &[&str], limits: &[&str]) -> String {
    let mut links = String::from(BASE);
    let mut joints = Vec::new();
    for (k, (kind, axis)) in kinds.iter().zip(axes).enumerate() {
        let parent = if k == 0 {
            "base".to_owned()
        } else {
            format!("l{k}")
        };
        links += &link(&format!("l{}", k + 1));
        joints.push(format!(
            r#"<joint name="j{n}" type="{kind}"><parent link="{parent}"/><child link="l{n}"/>
  <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="{axis}"/>{lim}</joint>"#,
            n = k + 1,
            lim = limits[k]
        ));
    }
    joints.reverse();
    format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"t\">\n{links}\n{}\n</robot>",
        joints.join("\n")
    )
}

const Z3: [&str; 3] = ["0 0 1"; 3];
const REV3: [&str; 3] = ["revolute"; 3];
const SPATIAL6: [&str; 6] = ["0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0"];

fn planar(limits: [&str; 3]) -> Result<dsguard_files::urdf::LoadedRobot, LoadError> {
    load_str(&chain(&REV3, &Z3, &limits), &LoadOptions::default())
}

fn drive(velocity: Option<f64>, effort: Option<f64>) -> DriveLimits {
    DriveLimits { velocity, effort }
}

#[test]
fn planar_limits_are_read_in_chain_order() {
    let r = planar([
        r#"<limit lower="-3" upper="3" effort="40" velocity="0.5"/>"#,
        r#"<limit lower="-2" upper="2" effort="20.5" velocity=" 0.25 "/>"#,
        r#"<limit lower="-1" upper="1" effort="1e1" velocity="1.0"/>"#,
    ])
    .unwrap();
    assert!(matches!(r.model, LoadedModel::Planar3(_)));
    assert_eq!(r.meta.joint_names, ["j1", "j2", "j3"]);
    assert_eq!(
        r.meta.joint_drive,
        [
            drive(Some(0.5), Some(40.0)),
            drive(Some(0.25), Some(20.5)),
            drive(Some(1.0), Some(10.0))
        ]
    );
    assert_eq!(
        r.meta.joint_limits,
        [Some((-3.0, 3.0)), Some((-2.0, 2.0)), Some((-1.0, 1.0))]
    );
    assert_eq!(
        r.meta.drive_limits(DriveAttr::Velocity),
        Ok(vec![0.5, 0.25, 1.0])
    );
    assert_eq!(
        r.meta.drive_limits(DriveAttr::Effort),
        Ok(vec![40.0, 20.5, 10.0])
    );
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn spatial_six_joint_limits_and_continuous_joints() {
    let kinds = [
        "revolute",
        "continuous",
        "revolute",
        "continuous",
        "revolute",
        "revolute",
    ];
    let lim =
        |v: &str, e: &str| format!(r#"<limit lower="-3" upper="3" effort="{e}" velocity="{v}"/>"#);
    let limits = [
        lim("1.5", "150"),
        // a continuous joint gives effort and velocity only
        r#"<limit effort="120" velocity="1.25"/>"#.to_owned(),
        lim("2", "0"),
        r#"<limit effort="30" velocity="2.5"/>"#.to_owned(),
        lim("3", "12"),
        lim("3.5", "6"),
    ];
    let refs: Vec<&str> = limits.iter().map(String::as_str).collect();
    let r = load_str(&chain(&kinds, &SPATIAL6, &refs), &LoadOptions::default()).unwrap();
    assert!(matches!(r.model, LoadedModel::Spatial6(_)));
    let v: Vec<Option<f64>> = r.meta.joint_drive.iter().map(|d| d.velocity).collect();
    let e: Vec<Option<f64>> = r.meta.joint_drive.iter().map(|d| d.effort).collect();
    assert_eq!(
        v,
        [
            Some(1.5),
            Some(1.25),
            Some(2.0),
            Some(2.5),
            Some(3.0),
            Some(3.5)
        ]
    );
    assert_eq!(
        e,
        [
            Some(150.0),
            Some(120.0),
            None,
            Some(30.0),
            Some(12.0),
            Some(6.0)
        ]
    );
    assert_eq!(r.meta.joint_limits[1], None, "continuous: no range");
    assert_eq!(
        r.meta.drive_limits(DriveAttr::Effort),
        Err(vec!["j3".to_owned()])
    );
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn zero_or_missing_means_not_given() {
    // velocity missing (urdf-rs requires it: the loader supplies "0"),
    // effort 0, no <limit> at all.
    let r = planar([
        r#"<limit lower="-3" upper="3" effort="5"/>"#,
        r#"<limit lower="-2" upper="2" effort="0" velocity="0.0"/>"#,
        "",
    ])
    .unwrap();
    assert_eq!(
        r.meta.joint_drive,
        [drive(None, Some(5.0)), drive(None, None), drive(None, None)]
    );
    // The bounds of the limit without velocity are still read.
    assert_eq!(
        r.meta.joint_limits[..2],
        [Some((-3.0, 3.0)), Some((-2.0, 2.0))]
    );
    assert_eq!(
        r.meta.drive_limits(DriveAttr::Velocity),
        Err(vec!["j1".to_owned(), "j2".to_owned(), "j3".to_owned()])
    );
    assert_eq!(
        r.meta.drive_limits(DriveAttr::Effort),
        Err(vec!["j2".to_owned(), "j3".to_owned()])
    );
    // Only the joint without <limit> warns at load (its range).
    assert_eq!(r.warnings, [Warning::Unlimited { joint: "j3".into() }]);
}

#[test]
fn bad_values_name_the_joint_and_the_attribute() {
    let ok = r#"<limit lower="-3" upper="3" effort="1" velocity="1"/>"#;
    for (bad, attr, shown) in [
        (
            r#"<limit lower="-3" upper="3" effort="1" velocity="-0.5"/>"#,
            DriveAttr::Velocity,
            "-0.5",
        ),
        (
            r#"<limit lower="-3" upper="3" effort="-2" velocity="1"/>"#,
            DriveAttr::Effort,
            "-2",
        ),
        (
            r#"<limit lower="-3" upper="3" effort="1" velocity="NaN"/>"#,
            DriveAttr::Velocity,
            "NaN",
        ),
        (
            r#"<limit lower="-3" upper="3" effort="inf" velocity="1"/>"#,
            DriveAttr::Effort,
            "inf",
        ),
        (
            r#"<limit lower="-3" upper="3" effort="1" velocity="1e999"/>"#,
            DriveAttr::Velocity,
            "1e999",
        ),
        (
            r#"<limit lower="-3" upper="3" effort="1" velocity="abc"/>"#,
            DriveAttr::Velocity,
            "abc",
        ),
        (
            r#"<limit lower="-3" upper="3" effort="" velocity="1"/>"#,
            DriveAttr::Effort,
            "",
        ),
        (
            r#"<limit lower="-3" upper="3" effort="1" velocity="2e4"/>"#,
            DriveAttr::Velocity,
            "2e4",
        ),
        (
            r#"<limit lower="-3" upper="3" effort="1e9" velocity="1"/>"#,
            DriveAttr::Effort,
            "1e9",
        ),
    ] {
        let e = planar([ok, bad, ok]).unwrap_err();
        assert_eq!(
            e,
            LoadError::BadDriveLimit {
                joint: "j2".into(),
                attribute: attr,
                text: shown.into()
            },
            "{bad}"
        );
        let (max, unit) = match attr {
            DriveAttr::Velocity => ("1e4 rad/s", "velocity"),
            DriveAttr::Effort => ("1e8 N m", "effort"),
        };
        assert_eq!(
            e.to_string(),
            format!(
                "joint 'j2' <limit {unit}=\"{shown}\">: expected a number from 0 to {max} (0: no limit given)"
            )
        );
    }
    assert_eq!(MAX_JOINT_VELOCITY, 1e4);
    assert_eq!(MAX_JOINT_EFFORT, 1e8);
    // The largest values accepted load.
    let top = r#"<limit lower="-3" upper="3" effort="1e8" velocity="1e4"/>"#;
    let r = planar([ok, top, ok]).unwrap();
    assert_eq!(r.meta.joint_drive[1], drive(Some(1e4), Some(1e8)));
    // A long text is cut to 40 characters in the message.
    let long = format!(
        r#"<limit lower="-3" upper="3" effort="1" velocity="{}"/>"#,
        "x".repeat(100)
    );
    match planar([ok, ok, &long]).unwrap_err() {
        LoadError::BadDriveLimit { joint, text, .. } => {
            assert_eq!((joint.as_str(), text.len()), ("j3", 40));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn locked_joints_are_not_read_but_text_must_be_a_number() {
    let ok = r#"<limit lower="-3" upper="3" effort="1" velocity="1"/>"#;
    let negative = r#"<limit lower="-3" upper="3" effort="1" velocity="-1"/>"#;
    let four = chain(&["revolute"; 4], &["0 0 1"; 4], &[ok, ok, ok, negative]);
    let lock = LoadOptions {
        locks: vec![Lock {
            joint: "j4".into(),
            value: 0.0,
        }],
        ..LoadOptions::default()
    };
    // Moving, the negative rate of j4 is an error.
    assert!(matches!(
        load_str(&four, &LoadOptions::default()),
        Err(LoadError::BadDriveLimit { ref joint, .. }) if joint == "j4"
    ));
    // Locked, it is no part of the chain: the three others are read.
    let r = load_str(&four, &lock).unwrap();
    assert_eq!(r.meta.joint_drive, [drive(Some(1.0), Some(1.0)); 3]);
    // Text that is not a number is refused on any joint (the parser would
    // refuse it without naming the joint).
    let text = chain(
        &["revolute"; 4],
        &["0 0 1"; 4],
        &[
            ok,
            ok,
            ok,
            r#"<limit lower="-3" upper="3" effort="many" velocity="1"/>"#,
        ],
    );
    assert_eq!(
        load_str(&text, &lock).unwrap_err().to_string(),
        "joint 'j4' <limit effort=\"many\">: expected a number from 0 to 1e8 N m (0: no limit given)"
    );
}

#[test]
fn the_missing_limit_warning_text() {
    let w = Warning::DriveLimitMissing {
        attribute: DriveAttr::Effort,
        joints: vec!["elbow".into(), "wrist".into()],
    };
    assert_eq!(
        w.to_string(),
        "<limit effort> is not given (0 or missing) for joints 'elbow' and 'wrist'; the file's effort limits are not used"
    );
    let one = Warning::DriveLimitMissing {
        attribute: DriveAttr::Velocity,
        joints: vec!["j1".into()],
    };
    assert_eq!(
        one.to_string(),
        "<limit velocity> is not given (0 or missing) for joint 'j1'; the file's velocity limits are not used"
    );
}

/// The shipped robots give no drive limits: every `<limit>` has
/// `effort="0" velocity="0"` or the joints are continuous without one.
#[test]
fn shipped_robots_give_no_drive_limits() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for file in [
        "robots/planar3.urdf",
        "robots/spatial6.urdf",
        "robots/ur20_spacecraft.urdf",
        "robots/gen3_7dof_spacecraft.urdf",
        "tests/robots/user_arm.urdf",
    ] {
        let text = std::fs::read_to_string(root.join(file)).unwrap();
        let c = dsguard_files::urdf::chain_from_str(&text, None).unwrap();
        let given = c
            .meta
            .joint_drive
            .iter()
            .filter(|d| **d != DriveLimits::default());
        assert_eq!(given.count(), 0, "{file}: {:?}", c.meta.joint_drive);
        assert_eq!(c.meta.joint_drive.len(), c.joints.len(), "{file}");
    }
}

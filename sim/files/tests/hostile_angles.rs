//! Angles in a robot file or a lock that an `f64` cannot hold as meant
//! (audit 8): an `<origin rpy>` of 1e300 rad was taken as the rotation of
//! whatever angle the float happens to be, without a word, and so was
//! `--lock wrist=1e300`. Beyond ±1e4 rad (`keys::JOINT_ANGLE_MAX_RAD`)
//! both are now errors naming the element; up to it the angle is taken.

mod common;

use dsguard::PlanarEvaluation;
use dsguard_files::keys::JOINT_ANGLE_MAX_RAD;
use dsguard_files::urdf::{load_str, LoadError, LoadOptions, LoadedModel, Lock};

/// The shipped planar example with `old` replaced by `new` once.
fn planar3_with(old: &str, new: &str) -> String {
    let text = common::read("planar3.urdf");
    assert!(text.contains(old), "{old}");
    text.replacen(old, new, 1)
}

/// The elbow joint's origin in the shipped file.
const ELBOW_ORIGIN: &str = r#"<origin xyz="1.2 0 0" rpy="0 0 0"/>"#;
/// The first link's inertial origin in the shipped file.
const LINK1_INERTIAL: &str = r#"<origin xyz="0.6 0 0" rpy="0 0 0"/>"#;

fn error_of(text: &str, opts: &LoadOptions) -> LoadError {
    match load_str(text, opts) {
        Ok(_) => panic!("accepted"),
        Err(e) => e,
    }
}

#[test]
fn an_origin_rpy_beyond_1e4_rad_is_refused_naming_the_element() {
    let text = planar3_with(ELBOW_ORIGIN, r#"<origin xyz="1.2 0 0" rpy="0 0 1e300"/>"#);
    let e = error_of(&text, &LoadOptions::default());
    assert_eq!(
        e,
        LoadError::HugeAngle {
            element: "joint 'elbow' <origin>".into(),
            value: 1e300
        }
    );
    assert_eq!(
        e.to_string(),
        "joint 'elbow' <origin>: angle 1e300 rad is outside ±1e4 rad (an f64 that large does \
         not hold the angle to 1e-12 rad; give it modulo 2 pi)"
    );
    let text = planar3_with(LINK1_INERTIAL, r#"<origin xyz="0.6 0 0" rpy="-2e4 0 0"/>"#);
    assert_eq!(
        error_of(&text, &LoadOptions::default()),
        LoadError::HugeAngle {
            element: "link 'link1' <inertial>".into(),
            value: -2e4
        }
    );
}

/// S of the planar example at `q` (the file's model).
fn s_at(text: &str, opts: &LoadOptions, q: [f64; 3]) -> f64 {
    let r = load_str(text, opts).unwrap();
    let LoadedModel::Planar3(m) = r.model else {
        panic!("planar 3 expected, got {}", r.model)
    };
    let mut ev = PlanarEvaluation::<3>::with_task(r.task()).unwrap();
    ev.update(&m, &q).unwrap();
    ev.measures().s
}

#[test]
fn an_origin_rpy_up_to_1e4_rad_is_its_angle() {
    // A yaw of 1e4 rad on the elbow's origin turns link 2 like the yaw
    // 1e4 mod 2 pi; S then depends on q2 + yaw only.
    let yaw = JOINT_ANGLE_MAX_RAD;
    let reduced = yaw.rem_euclid(std::f64::consts::TAU);
    let far = planar3_with(
        ELBOW_ORIGIN,
        &format!(r#"<origin xyz="1.2 0 0" rpy="0 0 {yaw}"/>"#),
    );
    let near = planar3_with(
        ELBOW_ORIGIN,
        &format!(r#"<origin xyz="1.2 0 0" rpy="0 0 {reduced}"/>"#),
    );
    let plain = common::read("planar3.urdf");
    let opts = LoadOptions::default();
    let q = [0.3, 0.7, -0.4];
    let (s_far, s_near) = (s_at(&far, &opts, q), s_at(&near, &opts, q));
    let s_plain = s_at(&plain, &opts, [q[0], q[1] + reduced, q[2]]);
    assert!(
        (s_far - s_near).abs() <= 1e-9 * s_near.abs(),
        "{s_far} {s_near}"
    );
    assert!(
        (s_near - s_plain).abs() <= 1e-9 * s_plain.abs(),
        "{s_near} {s_plain}"
    );
}

#[test]
fn a_lock_beyond_1e4_rad_is_refused_naming_the_option() {
    let plain = common::read("planar3.urdf");
    let lock = |v: f64| LoadOptions {
        locks: vec![Lock {
            joint: "wrist".into(),
            value: v,
        }],
        ..LoadOptions::default()
    };
    let e = error_of(&plain, &lock(1e300));
    assert_eq!(
        e,
        LoadError::HugeAngle {
            element: "--lock wrist".into(),
            value: 1e300
        }
    );
    assert!(e
        .to_string()
        .starts_with("--lock wrist: angle 1e300 rad is outside ±1e4 rad"));
    // Up to the bound the lock is taken (two joints left: the position task).
    let opts = LoadOptions {
        task: Some(dsguard::Task::POSITION),
        ..lock(-JOINT_ANGLE_MAX_RAD)
    };
    let r = load_str(&plain, &opts).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.joint_count(), 2);
}

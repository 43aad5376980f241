//! The shared scenario keys: per-joint values from TOML, the rate to period
//! conversions and the bounds checks, with their one-line messages.

use dsguard_files::keys::{
    finite, flight_period_ns, in_range, is_flight_rate, nonzero, positive, sim_period_ns, PerJoint,
};
use serde::Deserialize;

#[derive(Deserialize)]
struct T {
    v: PerJoint,
}

fn per_joint(text: &str) -> PerJoint {
    toml::from_str::<T>(text).unwrap().v
}

#[test]
fn per_joint_is_one_value_or_one_per_joint() {
    assert_eq!(per_joint("v = 0.5"), PerJoint::One(0.5));
    assert_eq!(per_joint("v = [1.0, 2.0]"), PerJoint::Each(vec![1.0, 2.0]));
    assert!(toml::from_str::<T>("v = \"x\"").is_err());
    assert_eq!(PerJoint::One(0.5).expand(3, "k").unwrap(), vec![0.5; 3]);
    assert_eq!(PerJoint::One(0.5).array::<2>("k").unwrap(), [0.5, 0.5]);
    let each = PerJoint::Each(vec![1.0, 2.0]);
    assert_eq!(each.values(), vec![1.0, 2.0]);
    assert_eq!(each.array::<2>("k").unwrap(), [1.0, 2.0]);
    assert_eq!(
        each.expand(3, "servo.rate_limit").unwrap_err(),
        "servo.rate_limit: the robot has 3 joints, got 2 values"
    );
    assert_eq!(
        each.array::<6>("limits.v_max").unwrap_err(),
        "limits.v_max: the robot has 6 joints, got 2 values"
    );
}

#[test]
fn checks_name_the_key_on_one_line() {
    assert!(finite("h", &[1.0, -2.0]).is_ok());
    assert_eq!(
        finite("h", &[1.0, f64::NAN]).unwrap_err(),
        "h must be finite (got [1.0, NaN])"
    );
    assert_eq!(positive("rate", 2.5), Ok(2.5));
    assert_eq!(
        positive("rate", 0.0).unwrap_err(),
        "rate must be finite and > 0 (got 0)"
    );
    assert!(positive("rate", f64::INFINITY).is_err());
    assert_eq!(nonzero("s0", -3.0), Ok(-3.0));
    assert_eq!(
        nonzero("s0", 0.0).unwrap_err(),
        "s0 must be finite and non-zero (got 0.0)"
    );
    assert!(in_range("q", &[-1.0, 1.0], -1.0, 1.0).is_ok());
    assert_eq!(
        in_range("q", &[0.0, 1.5], -1.0, 1.0).unwrap_err(),
        "q must be finite and within [-1e0, 1e0] (got 1.5)"
    );
    assert!(in_range("q", &[f64::NAN], -1.0, 1.0).is_err());
}

#[test]
fn rates_give_periods_within_each_process_bounds() {
    assert_eq!(sim_period_ns(100.0), Ok(10_000_000));
    assert_eq!(sim_period_ns(3.0), Ok(333_333_333));
    assert_eq!(sim_period_ns(1e6), Ok(1_000));
    assert_eq!(
        sim_period_ns(2e6).unwrap_err(),
        "rate 2000000 Hz is above 1 MHz"
    );
    assert!(sim_period_ns(-1.0).is_err());
    assert_eq!(flight_period_ns(1000.0), Ok(1_000_000));
    assert_eq!(flight_period_ns(10_000.0), Ok(100_000));
    assert_eq!(
        flight_period_ns(10_001.0).unwrap_err(),
        "rate 10001 Hz must be in (0, 10000]"
    );
    assert!(!is_flight_rate(0.0) && !is_flight_rate(f64::NAN) && is_flight_rate(1.0));
}

/// Audit 9: numbers in messages. `1e300` in a dispersion, a turn angle or
/// a control gain was printed with 301 digits; [`keys::shown`] keeps the
/// usual plain form for everyday magnitudes and the exponent form beyond.
#[test]
fn shown_numbers_stay_short() {
    use dsguard_files::keys::shown;
    assert_eq!(shown(1e300), "1e300");
    assert_eq!(shown(-1e300), "-1e300");
    assert_eq!(shown(2.5e-7), "2.5e-7");
    assert_eq!(shown(0.02), "0.02");
    assert_eq!(shown(-3.0), "-3");
    assert_eq!(shown(123456.5), "123456.5");
    assert_eq!(shown(1e6), "1e6");
    assert_eq!(shown(0.0), "0");
    assert_eq!(shown(f64::NAN), "NaN");
    assert_eq!(shown(f64::INFINITY), "inf");
    assert!(shown(f64::MAX).len() < 30);
}

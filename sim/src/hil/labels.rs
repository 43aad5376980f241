//! Names and units of the numbers the flight reports: the four values of
//! each fault reason, of each event kind, and the replan strategies. One
//! table keyed by reason code ([`FAULT_FIELDS`]), so that the summary, the
//! live lines and the plots label a fault the same way.
//!
//! The meanings are those documented with the reason codes
//! (`dsguard_hal::executive::reason`) and event kinds
//! (`dsguard_hal::msg::event_kind`). `"S"` as a unit stands for the unit of
//! the measure `S` of the case (see [`dsguard_ground::plot::S_UNIT_PLANAR`]).

use dsguard_hal::executive::reason;
use dsguard_hal::msg::{event_kind, Event};

/// One reported number: its name and unit (`""` for a count or a code).
pub type Field = (&'static str, &'static str);

/// An unused slot.
const NONE: Field = ("", "");

/// Each fault reason code: its name and its four values.
pub const FAULT_FIELDS: [(u32, &str, [Field; 4]); 16] = [
    (
        reason::PREDICTED_BREACH,
        "PREDICTED_BREACH",
        [
            ("t_reach", "s"),
            ("t_stop", "s"),
            ("margin after stop", "S"),
            ("dS/dt", "S/s"),
        ],
    ),
    (
        reason::BREACH,
        "BREACH",
        [("margin", "S"), ("dS/dt", "S/s"), ("t_stop", "s"), NONE],
    ),
    (
        reason::SINGULAR,
        "SINGULAR",
        [
            ("q1", "rad"),
            ("q2", "rad"),
            ("q3", "rad"),
            ("error (1 eval, 2 rates)", ""),
        ],
    ),
    (
        reason::STALE_STATE,
        "STALE_STATE",
        [
            ("age", "ms"),
            ("K", "periods"),
            ("last seq", ""),
            ("rejected", ""),
        ],
    ),
    (
        reason::STALE_ATTITUDE,
        "STALE_ATTITUDE",
        [
            ("age", "ms"),
            ("K", "periods"),
            ("last seq", ""),
            ("rejected", ""),
        ],
    ),
    (
        reason::JOINT_LIMIT,
        "JOINT_LIMIT",
        [
            ("joint", ""),
            ("q", "rad"),
            ("q_min", "rad"),
            ("q_max", "rad"),
        ],
    ),
    (
        reason::REPLAN_FAILED,
        "REPLAN_FAILED",
        [
            ("candidates tried", ""),
            ("best smallest margin", "S"),
            (
                "last failure (1 margin, 2 singular, 3 joint limit, 4 rate limit)",
                "",
            ),
            ("its time into the candidate", "s"),
        ],
    ),
    (
        reason::SIM_RESTART,
        "SIM_RESTART",
        [("old seq", ""), ("new seq", ""), NONE, NONE],
    ),
    (
        reason::ACTUATOR,
        "ACTUATOR",
        [("failures", ""), ("K", ""), NONE, NONE],
    ),
    (
        reason::TRACKING,
        "TRACKING",
        [("error", "m"), ("bound", "m"), ("t_plan", "s"), NONE],
    ),
    (
        reason::JOINT_TRACKING,
        "JOINT_TRACKING",
        [
            ("joint-angle error", "rad"),
            ("bound", "rad"),
            ("t_maneuver", "s"),
            ("joint", ""),
        ],
    ),
    (
        reason::EXTERNAL,
        "EXTERNAL",
        [("caller's code", ""), NONE, NONE, NONE],
    ),
    (
        reason::REPLAN_LIMIT,
        "REPLAN_LIMIT",
        [("replans", ""), ("limit", ""), NONE, NONE],
    ),
    (
        reason::PEER_LOST,
        "PEER_LOST",
        [
            ("how (1 dead node, 2 silent)", ""),
            ("silence", "ms"),
            ("deadline", "ms"),
            NONE,
        ],
    ),
    (
        reason::CLOCK,
        "CLOCK",
        [("ticks", ""), ("K", ""), ("clock", "ms"), NONE],
    ),
    (
        reason::REORIENT_MISSED,
        "REORIENT_MISSED",
        [
            ("yaw", "rad"),
            ("predicted yaw", "rad"),
            ("distance from the set", "rad"),
            ("tolerance", "rad"),
        ],
    ),
];

/// The fields of fault reason `code` (all unused for an unknown code).
pub fn fault_fields(code: u32) -> [Field; 4] {
    FAULT_FIELDS
        .iter()
        .find(|(c, _, _)| *c == code)
        .map_or([NONE; 4], |(_, _, f)| *f)
}

/// The name of fault reason `code` (`none` for 0, `?` for an unknown code).
pub fn fault_name(code: u32) -> &'static str {
    if code == reason::NONE {
        return "none";
    }
    FAULT_FIELDS
        .iter()
        .find(|(c, _, _)| *c == code)
        .map_or("?", |(_, n, _)| n)
}

/// `name = value unit` for each used field, joined by commas; `s_unit`
/// replaces the unit `"S"`.
pub fn labelled(fields: &[Field; 4], values: &[f64; 4], s_unit: &str) -> String {
    fields
        .iter()
        .zip(values)
        .filter(|((name, _), _)| !name.is_empty())
        .map(|((name, unit), v)| {
            let unit = match *unit {
                "S" => s_unit.to_string(),
                "S/s" => format!("{s_unit}/s"),
                u => u.to_string(),
            };
            let v = if v.fract() == 0.0 && v.abs() < 1e9 {
                format!("{v:.0}")
            } else {
                format!("{v:.4}")
            };
            if unit.is_empty() {
                format!("{name} = {v}")
            } else {
                format!("{name} = {v} {unit}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A fault: `REASON (name = value unit, ...)`.
pub fn describe_fault(code: u32, values: &[f64; 4], s_unit: &str) -> String {
    let l = labelled(&fault_fields(code), values, s_unit);
    if l.is_empty() {
        fault_name(code).to_string()
    } else {
        format!("{} ({l})", fault_name(code))
    }
}

/// Name of a replan strategy code.
pub fn strategy_name(s: u32) -> &'static str {
    match s {
        0 => "-",
        1 => "retime",
        2 => "new path",
        3 => "retreat",
        4 => "reorient",
        _ => "?",
    }
}

/// One line describing an event (flight or simulator) with its values
/// labelled.
pub fn describe_event(e: &Event, s_unit: &str) -> String {
    let v = &e.values;
    match e.kind {
        event_kind::ABORT => format!("FAULT latched: {}", describe_fault(e.code, v, s_unit)),
        event_kind::REPLAN_STARTED => format!(
            "stop for a predicted breach, replan started: {}",
            labelled(&fault_fields(reason::PREDICTED_BREACH), v, s_unit)
        ),
        event_kind::REPLAN_DONE => format!(
            "replan succeeded: strategy {}, {}",
            strategy_name(e.code),
            labelled(
                &[
                    ("candidate", ""),
                    ("parameter", ""),
                    ("its smallest margin", "S"),
                    ("new plan duration", "s"),
                ],
                v,
                s_unit
            )
        ),
        event_kind::REARMED => "re-armed".into(),
        event_kind::COMPLETED => "path completed".into(),
        event_kind::SEQUENCE => format!(
            "sequence anomaly on the {} stream: {}",
            if e.code == 2 { "attitude" } else { "joint" },
            labelled(
                &[
                    ("received", ""),
                    ("last accepted", ""),
                    ("action (1 rejected, 2 resynchronised)", ""),
                    ("resyncs", ""),
                ],
                v,
                s_unit
            )
        ),
        event_kind::SIM_RESTART => "simulator restarted".into(),
        event_kind::THRUSTERS_OFF => "simulator: thrusters off".into(),
        event_kind::FAULT_INJECTED => format!("simulator injected fault {}", e.code),
        event_kind::SERVO_WATCHDOG => format!(
            "simulator: joint servos to Hold ({})",
            labelled(&[("K", "periods"), ("period", "s"), NONE, NONE], v, s_unit)
        ),
        event_kind::REARM_CMD => "ground: re-arm command".into(),
        event_kind::ABORT_CMD => format!("ground: abort command (code {})", e.code),
        k => format!("event kind {k} code {}", e.code),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_two_tracking_faults_read_in_their_own_units() {
        // every wire code from 1 to the last has a name (none left to `?`)
        for c in 1..=reason::JOINT_TRACKING {
            assert_ne!(fault_name(c), "?", "code {c}");
        }
        assert_eq!(super::super::flight::reason_name(16), "JOINT_TRACKING");
        let cart = describe_fault(reason::TRACKING, &[0.25, 0.05, 1.5, 0.0], "kg m⁴");
        assert_eq!(
            cart,
            "TRACKING (error = 0.2500 m, bound = 0.0500 m, t_plan = 1.5000 s)"
        );
        let joint = describe_fault(reason::JOINT_TRACKING, &[0.0505, 0.05, 1.75, 1.0], "kg m⁴");
        assert_eq!(
            joint,
            "JOINT_TRACKING (joint-angle error = 0.0505 rad, bound = 0.0500 rad, \
             t_maneuver = 1.7500 s, joint = 1)"
        );
    }

    #[test]
    fn every_reason_has_one_row_and_replan_failed_reads_as_documented() {
        for (i, (c, name, _)) in FAULT_FIELDS.iter().enumerate() {
            assert!(FAULT_FIELDS[i + 1..].iter().all(|(d, _, _)| d != c), "{c}");
            assert_eq!(fault_name(*c), *name);
        }
        assert_eq!(fault_name(99), "?");
        let s = describe_fault(reason::REPLAN_FAILED, &[25.0, 0.9972, 1.0, 0.1], "kg m⁴");
        assert_eq!(
            s,
            "REPLAN_FAILED (candidates tried = 25, best smallest margin = 0.9972 kg m⁴, \
             last failure (1 margin, 2 singular, 3 joint limit, 4 rate limit) = 1, \
             its time into the candidate = 0.1000 s)"
        );
        assert_eq!(describe_fault(reason::NONE, &[0.0; 4], "kg m⁴"), "none");
    }
}

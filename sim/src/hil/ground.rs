//! The ground side of a run: telemetry and events over iceoryx2, live
//! progress (a line per mode change and per event, as they arrive), the
//! telemetry log (CSV, and MCAP in [`super::mcap`]) and the plots (SVG).

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::Path;

use dsguard_hal::executive::plan::Reference;
use dsguard_hal::msg::{Event, Telemetry};
use dsguard_hal::services::{self, ServiceNames};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::case::Case;
use super::flight::mode_name;
use super::labels::{describe_event, describe_fault, fault_name, strategy_name};
use dsguard_ground::plot::{
    line_plot, line_plots, HLine, LinePlot, Marker, Series, Side, VLine, PALETTE,
};

/// Telemetry and event subscribers of one run.
pub struct Ground {
    tm: Subscriber<ipc::Service, Telemetry, ()>,
    ev: Subscriber<ipc::Service, Event, ()>,
    /// Every telemetry record received, in arrival order.
    pub telemetry: Vec<Telemetry>,
    /// Every event received (both directions).
    pub events: Vec<Event>,
    /// Unit of `S` in the live lines.
    s_unit: &'static str,
    /// Mode of the newest telemetry record seen by [`Ground::poll`].
    last_mode: Option<u32>,
    /// Live lines not yet taken ([`Ground::take_notices`]).
    notices: Vec<String>,
    // dropped last: the ports belong to it
    _node: Node<ipc::Service>,
}

impl Ground {
    /// Subscribes to the telemetry and events of run `prefix`. Create it
    /// before the flight side starts, so that no record is published before
    /// the subscriber exists.
    ///
    /// # Errors
    /// iceoryx2 setup errors.
    pub fn open(prefix: &str) -> Result<Self, String> {
        Self::open_for(prefix, dsguard_ground::plot::S_UNIT_PLANAR)
    }

    /// [`Ground::open`] for a case whose `S` has the unit `s_unit` (live
    /// lines).
    ///
    /// # Errors
    /// iceoryx2 setup errors.
    pub fn open_for(prefix: &str, s_unit: &'static str) -> Result<Self, String> {
        let node = NodeBuilder::new()
            .name(&NodeName::new("dsguard-ground").map_err(|e| format!("{e:?}"))?)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| format!("ground node: {e:?}"))?;
        let names = ServiceNames::new(prefix).map_err(|e| e.to_string())?;
        let tm = services::telemetry(&node, &names)
            .map_err(|e| e.to_string())?
            .subscriber_builder()
            .buffer_size(4096)
            .create()
            .map_err(|e| format!("telemetry subscriber: {e:?}"))?;
        let ev = services::event(&node, &names)
            .map_err(|e| e.to_string())?
            .subscriber_builder()
            .buffer_size(64)
            .create()
            .map_err(|e| format!("event subscriber: {e:?}"))?;
        let mut g = Ground {
            tm,
            ev,
            telemetry: Vec::new(),
            events: Vec::new(),
            s_unit,
            last_mode: None,
            notices: Vec::new(),
            _node: node,
        };
        g.poll();
        Ok(g)
    }

    /// Drains both subscribers; returns the number of telemetry records
    /// read. Each mode change in the telemetry and each event becomes a live
    /// line ([`Ground::take_notices`]).
    pub fn poll(&mut self) -> usize {
        let mut n = 0;
        while let Ok(Some(s)) = self.tm.receive() {
            let t = *s;
            if self.last_mode != Some(t.exec_mode) {
                if let Some(line) = mode_change_line(self.last_mode, &t, self.s_unit) {
                    self.notices.push(line);
                }
                self.last_mode = Some(t.exec_mode);
            }
            self.telemetry.push(t);
            n += 1;
        }
        while let Ok(Some(s)) = self.ev.receive() {
            let e = *s;
            self.notices.push(format!(
                "t {:7.2} s  tick {:6}  {}",
                e.t_ns as f64 * 1e-9,
                e.tick,
                describe_event(&e, self.s_unit)
            ));
            self.events.push(e);
        }
        n
    }

    /// The live lines gathered since the last call, oldest first.
    pub fn take_notices(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notices)
    }

    /// Telemetry check against the flight's tick count: (distinct ticks
    /// received, ticks missing from `0..ticks`, duplicates).
    pub fn tick_accounting(&self, ticks: u64) -> (u64, u64, u64) {
        let set: BTreeSet<u64> = self.telemetry.iter().map(|t| t.tick).collect();
        let distinct = set.len() as u64;
        let missing = (0..ticks).filter(|k| !set.contains(k)).count() as u64;
        (distinct, missing, self.telemetry.len() as u64 - distinct)
    }

    /// Events of `kind`.
    pub fn events_of(&self, kind: u32) -> Vec<Event> {
        self.events
            .iter()
            .filter(|e| e.kind == kind)
            .copied()
            .collect()
    }

    /// A one-line progress report from the newest record.
    pub fn progress_line(&self, case: &str) -> Option<String> {
        let t = self.telemetry.last()?;
        Some(format!(
            "[{case}] t {:7.2} s  tick {:6}  t_plan {:7.2} s  S {:12.5e} (S0 {:9.3e})  margin {:7}  mode {:7}  fault {}",
            flight_time(t),
            t.tick,
            t.t_plan,
            t.s,
            t.s0,
            ["Nominal", "Caution", "Breach"]
                .get(t.margin_state as usize)
                .copied()
                .unwrap_or("?"),
            mode_name(t.exec_mode),
            fault_name(t.fault_code)
        ))
    }
}

/// The live line of a change to the mode of `t` (from `from`; `None` at the
/// first record, reported only when it is not Standby).
fn mode_change_line(from: Option<u32>, t: &Telemetry, s_unit: &str) -> Option<String> {
    let what = match (from, t.exec_mode) {
        (None, 0) => return None,
        (_, 2) => " (stopping the arm)".to_string(),
        (_, 3) => " (stopping, then replanning)".to_string(),
        (Some(3), 1) => format!(" (replan result: strategy {})", strategy_name(t.strategy)),
        (_, 4) => format!(" (fault {})", fault_name(t.fault_code)),
        (_, 5) => " (path done)".to_string(),
        _ => String::new(),
    };
    Some(format!(
        "t {:7.2} s  tick {:6}  mode {} -> {}{what}  S {:.4e} {s_unit} (S0 {:.3e})",
        flight_time(t),
        t.tick,
        from.map_or("-", mode_name),
        mode_name(t.exec_mode),
        t.s,
        t.s0
    ))
}

/// Writes the telemetry log: one row per record, in tick order.
///
/// # Errors
/// I/O errors, with the path.
pub fn write_csv(path: &Path, tm: &[Telemetry], n: usize) -> Result<(), String> {
    let mut rows: Vec<&Telemetry> = tm.iter().collect();
    rows.sort_by_key(|t| t.tick);
    let mut s = String::with_capacity(rows.len() * 400);
    s.push_str("tick,t_s,state_seq,s,s_rate,s0,margin_state,exec_mode,fault_code");
    for i in 0..n {
        let _ = write!(s, ",qdot_cmd{}", i + 1);
    }
    s.push_str(",r_e_x,r_e_y,r_e_z,quat_w,quat_x,quat_y,quat_z,t_reach,t_stop,margin_after_stop,t_plan,exec_ns,exec_max_ns,slips,rejected,gaps,missed,restarts,hal_errors,replans,strategy,h_x,h_y,h_z\n");
    for t in rows {
        let _ = write!(
            s,
            "{},{:.9},{},{:e},{:e},{:e},{},{},{}",
            t.tick,
            flight_time(t),
            t.state_seq,
            t.s,
            t.s_rate,
            t.s0,
            t.margin_state,
            t.exec_mode,
            t.fault_code
        );
        for v in t.qdot_cmd.iter().take(n) {
            let _ = write!(s, ",{v:e}");
        }
        for v in t.r_e.iter().chain(t.quat_wxyz.iter()) {
            let _ = write!(s, ",{v:e}");
        }
        let _ = writeln!(
            s,
            ",{:e},{:e},{:e},{:.6},{},{},{},{},{},{},{},{},{},{},{:e},{:e},{:e}",
            t.t_reach,
            t.t_stop,
            t.margin_after_stop,
            t.t_plan,
            t.exec_ns,
            t.exec_max_ns,
            t.slips,
            t.rejected,
            t.gaps,
            t.missed,
            t.restarts,
            t.hal_errors,
            t.replans,
            t.strategy,
            t.h_est[0],
            t.h_est[1],
            t.h_est[2]
        );
    }
    std::fs::write(path, s).map_err(|e| format!("{}: {e}", path.display()))
}

/// Series colours beyond [`PALETTE`] (a 7-joint arm's seventh rate and
/// more), apart from the palette and from the black and grey marks.
const MORE_COLOURS: [[u8; 3]; 2] = [[140, 86, 75], [227, 119, 194]];

fn series(label: &str, k: usize, pts: Vec<(f64, f64)>) -> Series {
    let n = PALETTE.len() + MORE_COLOURS.len();
    let color = PALETTE
        .get(k % n)
        .or_else(|| MORE_COLOURS.get(k % n - PALETTE.len()))
        .copied()
        .unwrap_or(PALETTE[0]);
    Series {
        label: label.into(),
        points: pts
            .into_iter()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect(),
        color,
    }
}

/// Intervals of flight time (s) in the Stop or Replan modes.
fn stop_intervals(tm: &[&Telemetry]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    for t in tm {
        let x = flight_time(t);
        let stopping = t.exec_mode == 2 || t.exec_mode == 3;
        match (stopping, start) {
            (true, None) => start = Some(x),
            (false, Some(s)) => {
                out.push((s, x));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(t)) = (start, tm.last()) {
        out.push((s, flight_time(t)));
    }
    out
}

/// The instants worth marking on a time plot: every mode change after the
/// start (into Stop, Replan, back to Track after a replan, Fault, Done),
/// with a label saying what happened (fault reasons and values from the
/// ABORT event when there is one).
fn instants(case: &Case, tm: &[&Telemetry], events: &[Event]) -> Vec<VLine> {
    let mut out = Vec::new();
    let mut last: Option<u32> = None;
    for t in tm {
        let m = t.exec_mode;
        if last.is_some_and(|l| l != m) {
            let x = flight_time(t);
            let (what, color) = match m {
                2 => ("Stop begins".to_string(), PALETTE[4]),
                3 => (
                    "stop for a predicted breach, Replan begins".to_string(),
                    PALETTE[4],
                ),
                1 => (
                    format!("Track again (replan: {})", strategy_name(t.strategy)),
                    PALETTE[2],
                ),
                4 => {
                    let abort = events
                        .iter()
                        .find(|e| e.kind == dsguard_hal::msg::event_kind::ABORT);
                    let why = abort.map_or_else(
                        || fault_name(t.fault_code).to_string(),
                        |e| describe_fault(e.code, &e.values, case.s_unit()),
                    );
                    (format!("fault latched: {why}"), [0, 0, 0])
                }
                5 => ("Done: path completed".to_string(), [110, 110, 110]),
                _ => (format!("mode {}", mode_name(m)), PALETTE[3]),
            };
            out.push(VLine {
                x,
                label: format!("t = {x:.2} s: {what}"),
                color,
            });
        }
        last = Some(m);
    }
    out
}

/// Yaw (deg) of a quaternion `[w, x, y, z]` about z.
fn yaw_deg(q: &[f64; 4]) -> f64 {
    (2.0 * (q[0] * q[3] + q[1] * q[2]))
        .atan2(1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]))
        .to_degrees()
}

/// Flight time (s) of a record.
fn flight_time(r: &Telemetry) -> f64 {
    r.t_ns as f64 * 1e-9
}

/// Size (px) of each time plot.
const TIME_PLOT_SIZE: (u32, u32) = (1160, 540);

/// Writes into `dir`: `s.svg` ([`s_plot`]), `attitude.svg`
/// ([`attitude_plot`]), `rates.svg` ([`rates_plot`]) and `ee_path.svg`
/// ([`write_ee_path`]), the records taken in tick order and the mode
/// changes ([`instants`]) marked on every time plot.
///
/// # Errors
/// Plot or file errors.
pub fn write_plots(
    dir: &Path,
    case: &Case,
    tm: &[Telemetry],
    events: &[Event],
) -> Result<(), String> {
    let mut rows: Vec<&Telemetry> = tm.iter().collect();
    rows.sort_by_key(|t| t.tick);
    let mut marks = instants(case, &rows, events);
    marks.extend(maneuver_intervals(events).into_iter().map(|(_, x)| VLine {
        x,
        label: format!("t = {x:.2} s: reorientation maneuver ends, the path again"),
        color: PALETTE[2],
    }));
    for (file, plot) in [
        ("s.svg", s_plot(case, &rows, marks.clone())),
        (
            "attitude.svg",
            attitude_plot(case, &rows, events, marks.clone()),
        ),
        ("rates.svg", rates_plot(case, &rows, marks)),
    ] {
        line_plot(&dir.join(file), &plot, TIME_PLOT_SIZE).map_err(|e| format!("{file}: {e}"))?;
    }
    write_ee_path(&dir.join("ee_path.svg"), case, &rows, events)
}

/// The files of a case's record, in the order [`write_record`] writes them.
pub const RECORD_FILES: [&str; 7] = [
    "ending.txt",
    "telemetry.csv",
    "telemetry.mcap",
    "s.svg",
    "attitude.svg",
    "rates.svg",
    "ee_path.svg",
];

/// Writes a case's whole record into `dir` (created): `ending.txt` (one
/// line: `ending`, how the run ended, then the ticks and events the record
/// holds; written first, and followed by a `NOT COMPLETE: ...` line naming
/// every file that then failed), the telemetry CSV and MCAP and the plots. Files of an earlier run
/// in `dir` are removed first, so that none is taken for this run's. Every
/// file is attempted even when one fails (a full disk).
///
/// # Errors
/// Each file that could not be written, with its reason, on one line.
pub fn write_record(
    dir: &Path,
    case: &Case,
    tm: &[Telemetry],
    events: &[Event],
    ending: &str,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut errors = Vec::new();
    for f in RECORD_FILES {
        match std::fs::remove_file(dir.join(f)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                errors.push(format!("{f}: {e}"));
            }
            _ => {}
        }
    }
    let ticks: BTreeSet<u64> = tm.iter().map(|t| t.tick).collect();
    let held = match (ticks.first(), ticks.last()) {
        (Some(a), Some(b)) => format!(
            "telemetry of {} ticks ({a} to {b}), {} events",
            ticks.len(),
            events.len()
        ),
        _ => format!("no telemetry, {} events", events.len()),
    };
    let line = format!("{ending}; the record holds {held}\n");
    if let Err(e) = std::fs::write(dir.join(RECORD_FILES[0]), line) {
        errors.push(format!("{}: {e}", RECORD_FILES[0]));
    }
    let results = [
        write_csv(&dir.join(RECORD_FILES[1]), tm, case.n),
        super::mcap::write_mcap(&dir.join(RECORD_FILES[2]), tm, events, case.n),
        if tm.is_empty() {
            Ok(())
        } else {
            write_plots(dir, case, tm, events)
        },
    ];
    errors.extend(results.into_iter().filter_map(Result::err));
    if !errors.is_empty() {
        // the line above said what the record should hold: say what is
        // missing (appended, so the first line survives if this fails too)
        let note = format!("NOT COMPLETE: {}\n", errors.join("; "));
        let appended = std::fs::OpenOptions::new()
            .append(true)
            .open(dir.join(RECORD_FILES[0]))
            .and_then(|mut f| std::io::Write::write_all(&mut f, note.as_bytes()));
        if let Err(e) = appended {
            errors.push(format!("{}: {e}", RECORD_FILES[0]));
        }
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(format!("{}: {}", dir.display(), errors.join("; ")))
    }
}

/// `S(t)` with the `S0` line and its safe side shaded, the Stop and Replan
/// stretches shaded and the mode changes `marks` drawn.
fn s_plot(case: &Case, rows: &[&Telemetry], marks: Vec<VLine>) -> LinePlot {
    let unit = case.s_unit();
    LinePlot {
        title: format!("{}: singularity measure S", case.name),
        x_label: "flight time (s)".into(),
        y_label: format!("S ({unit})"),
        series: vec![series(
            "S",
            0,
            rows.iter().map(|r| (flight_time(r), r.s)).collect(),
        )],
        hline: Some(HLine {
            y: case.s0,
            label: format!("S0 = {:e} {unit}", case.s0),
        }),
        safe: Side::of_margin(case.s0),
        safe_label: format!("safe side: S {} S0", if case.s0 > 0.0 { ">" } else { "<" }),
        shaded: stop_intervals(rows),
        shaded_label: "in Stop or Replan mode".into(),
        shaded_color: Some([255, 170, 80]),
        vlines: marks,
        ..Default::default()
    }
}

/// The base attitude: planar cases the yaw ([`unwrapped_yaw_deg`]), spatial
/// ones the quaternion components.
fn attitude_plot(
    case: &Case,
    rows: &[&Telemetry],
    events: &[Event],
    marks: Vec<VLine>,
) -> LinePlot {
    if case.is_planar() {
        let yaw = unwrapped_yaw_deg(rows);
        let mut all = vec![series("theta0", 0, yaw.clone())];
        all.extend(feasible_edges(case, &yaw));
        LinePlot {
            title: format!("{}: base attitude (yaw about z)", case.name),
            x_label: "flight time (s)".into(),
            y_label: "base yaw theta0 (deg)".into(),
            series: all,
            vlines: marks,
            shaded: maneuver_intervals(events),
            shaded_label: "reorientation maneuver (retreat, then arm loop or wait)".into(),
            shaded_color: Some([150, 200, 150]),
            ..Default::default()
        }
    } else {
        let names = ["w", "x", "y", "z"];
        LinePlot {
            title: format!("{}: base attitude quaternion", case.name),
            x_label: "flight time (s)".into(),
            y_label: "quaternion component (1)".into(),
            series: (0..4)
                .map(|k| {
                    series(
                        &format!("q_{}", names[k]),
                        k,
                        rows.iter()
                            .map(|r| (flight_time(r), r.quat_wxyz[k]))
                            .collect(),
                    )
                })
                .collect(),
            vlines: marks,
            ..Default::default()
        }
    }
}

/// The edges of the case's feasible set of yaws ([`Case::feasible_deg`])
/// as horizontal lines over the flight, each lifted by whole turns into
/// the range the unwrapped `yaw` covers (arc starts in one colour, ends in
/// another).
fn feasible_edges(case: &Case, yaw: &[(f64, f64)]) -> Vec<Series> {
    let (Some(t0), Some(t1)) = (yaw.first().map(|p| p.0), yaw.last().map(|p| p.0)) else {
        return Vec::new();
    };
    let lo = yaw.iter().map(|p| p.1).fold(f64::INFINITY, f64::min) - 30.0;
    let hi = yaw.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max) + 30.0;
    let mut out = Vec::new();
    for (k, (label, pick)) in [
        ("feasible set: arc start", 0usize),
        ("feasible set: arc end", 1),
    ]
    .into_iter()
    .enumerate()
    {
        for (i, arc) in case.feasible_deg.iter().enumerate() {
            let edge = if pick == 0 { arc.0 } else { arc.1 };
            let mut y = edge - 360.0 * ((edge - lo) / 360.0).floor();
            let mut first = i == 0;
            while y <= hi {
                let name = if first { label } else { "" };
                out.push(series(name, 1 + k, vec![(t0, y), (t1, y)]));
                first = false;
                y += 360.0;
            }
        }
    }
    out
}

/// Intervals of flight time (s) of the reorientation maneuvers: from each
/// `REPLAN_DONE` event of strategy 4 over its duration (its second value).
fn maneuver_intervals(events: &[Event]) -> Vec<(f64, f64)> {
    events
        .iter()
        .filter(|e| {
            e.kind == dsguard_hal::msg::event_kind::REPLAN_DONE
                && e.code == dsguard_hal::executive::replan::Strategy::Reorient as u32
        })
        .map(|e| {
            let t = e.t_ns as f64 * 1e-9;
            (t, t + e.values[1])
        })
        .collect()
}

/// Base yaw (deg) over flight time, unwrapped: a jump of more than 180 deg
/// between records is taken as a turn through ±180 deg, so that such a turn
/// reads as one curve.
fn unwrapped_yaw_deg(rows: &[&Telemetry]) -> Vec<(f64, f64)> {
    let mut prev: Option<f64> = None;
    let mut off = 0.0;
    rows.iter()
        .map(|r| {
            let y = yaw_deg(&r.quat_wxyz);
            if let Some(p) = prev {
                if y - p > 180.0 {
                    off -= 360.0;
                } else if p - y > 180.0 {
                    off += 360.0;
                }
            }
            prev = Some(y);
            (flight_time(r), y + off)
        })
        .collect()
}

/// The commanded joint rates, one series per joint.
fn rates_plot(case: &Case, rows: &[&Telemetry], marks: Vec<VLine>) -> LinePlot {
    LinePlot {
        title: format!("{}: commanded joint rates", case.name),
        x_label: "flight time (s)".into(),
        y_label: "joint rate (rad/s)".into(),
        series: (0..case.n)
            .map(|k| {
                series(
                    &format!("qdot{}", k + 1),
                    k,
                    rows.iter()
                        .map(|r| (flight_time(r), r.qdot_cmd[k]))
                        .collect(),
                )
            })
            .collect(),
        vlines: marks,
        ..Default::default()
    }
}

/// Writes the end-effector path to `path`: planar cases the x-y plane,
/// spatial ones the x-y and x-z projections ([`ee_panel`]); the stretches
/// flown during a reorientation maneuver ([`maneuver_intervals`]) drawn
/// over the rest in their own colour.
///
/// # Errors
/// Plot or file errors.
fn write_ee_path(
    path: &Path,
    case: &Case,
    rows: &[&Telemetry],
    events: &[Event],
) -> Result<(), String> {
    let planned = planned_ee_path(case);
    let flown: Vec<[f64; 3]> = rows.iter().map(|r| r.r_e).collect();
    let maneuvers: Vec<Vec<[f64; 3]>> = maneuver_intervals(events)
        .into_iter()
        .map(|(t0, t1)| {
            rows.iter()
                .filter(|r| (t0..=t1).contains(&flight_time(r)))
                .map(|r| r.r_e)
                .collect()
        })
        .collect();
    let end = end_note(rows);
    let flights = Flights {
        planned: &planned,
        flown: &flown,
        maneuvers: &maneuvers,
        end_note: &end,
    };
    let panel = |a: usize, b: usize, names: (&str, &str)| ee_panel(&flights, (a, b), names);
    let title = format!(
        "{}: end-effector path (inertial, from the system CM)",
        case.name
    );
    let (panels, size) = if case.is_planar() {
        (vec![panel(0, 1, ("x", "y"))], (900, 640))
    } else {
        (
            vec![panel(0, 1, ("x", "y")), panel(0, 2, ("x", "z"))],
            (1360, 620),
        )
    };
    line_plots(path, &title, &panels, size).map_err(|e| format!("ee_path.svg: {e}"))
}

/// The case's plan as started, sampled at 401 instants from 0 to its
/// duration (m, inertial); empty when the case has no plan of its own.
fn planned_ee_path(case: &Case) -> Vec<[f64; 3]> {
    match case.plan() {
        (Some(plan), _) => {
            let d = plan.duration();
            (0..=400)
                .map(|i| {
                    let p = plan.sample(d * f64::from(i) / 400.0).0;
                    [p.r.x, p.r.y, p.r.z]
                })
                .collect()
        }
        _ => Vec::new(),
    }
}

/// The label of the point where the flight ended: time, mode and fault.
fn end_note(rows: &[&Telemetry]) -> String {
    rows.last().map_or(String::new(), |r| {
        format!(
            "flight ended here: t = {:.2} s, mode {}{}",
            flight_time(r),
            mode_name(r.exec_mode),
            if r.fault_code != 0 {
                format!(" ({})", fault_name(r.fault_code))
            } else {
                String::new()
            }
        )
    })
}

/// The end-effector positions (m, inertial) one `ee_path.svg` draws.
struct Flights<'a> {
    /// The plan as started ([`planned_ee_path`]).
    planned: &'a [[f64; 3]],
    /// The whole flight, in tick order.
    flown: &'a [[f64; 3]],
    /// The stretches flown during each reorientation maneuver.
    maneuvers: &'a [Vec<[f64; 3]>],
    /// The label of the end point ([`end_note`]).
    end_note: &'a str,
}

/// One projection `(a, b)` (axis indices) of the end-effector path: the
/// planned path first, the flown one on top (so that where a run stopped
/// short of the plan is visible), the maneuvers over it, its start and end
/// marked.
fn ee_panel(f: &Flights<'_>, (a, b): (usize, usize), names: (&str, &str)) -> LinePlot {
    let (flown, end_note) = (f.flown, f.end_note);
    let pick = |v: &[[f64; 3]]| v.iter().map(|p| (p[a], p[b])).collect::<Vec<_>>();
    let mut series_v = Vec::new();
    if !f.planned.is_empty() {
        series_v.push(series("planned (the plan as started)", 1, pick(f.planned)));
    }
    series_v.push(series("flown (telemetry)", 0, pick(flown)));
    for (i, m) in f.maneuvers.iter().enumerate() {
        let label = if i == 0 {
            "flown during the reorientation maneuver"
        } else {
            ""
        };
        series_v.push(series(label, 3, pick(m)));
    }
    let mut markers = Vec::new();
    if let (Some(s), Some(e)) = (flown.first(), flown.last()) {
        markers.push(Marker {
            at: (s[a], s[b]),
            label: "start".into(),
            color: PALETTE[2],
        });
        markers.push(Marker {
            at: (e[a], e[b]),
            label: end_note.into(),
            color: [110, 110, 110],
        });
    }
    LinePlot {
        title: format!("{}-{} projection", names.0, names.1),
        x_label: format!("{} (m)", names.0),
        y_label: format!("{} (m)", names.1),
        series: series_v,
        markers,
        equal_axes: true,
        ..Default::default()
    }
}

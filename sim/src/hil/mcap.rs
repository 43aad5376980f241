//! The telemetry log as MCAP, next to the CSV: one JSON-schema channel per
//! message type (`/dsguard/telemetry`, `/dsguard/event`), each message a
//! JSON object, log time the sender's time in ns. Foxglove and the `mcap`
//! tools open it without conversion.
//!
//! Non-finite numbers (an `S` not evaluated) are written as `null`.

use std::collections::BTreeMap;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use dsguard_hal::msg::{Event, Telemetry};
use serde_json::{json, Map, Value};

/// Topic of the telemetry channel.
pub const TELEMETRY_TOPIC: &str = "/dsguard/telemetry";
/// Topic of the event channel.
pub const EVENT_TOPIC: &str = "/dsguard/event";

/// The fields of a telemetry message: name, JSON type, description (unit).
const TELEMETRY_FIELDS: [(&str, &str, &str); 31] = [
    ("tick", "integer", "flight tick number"),
    ("t_s", "number", "flight time (s)"),
    ("state_seq", "integer", "sequence number of the state used"),
    (
        "s",
        "number",
        "singularity measure S = det(D) det(J*) (SI unit of S)",
    ),
    ("s_rate", "number", "dS/dt (unit of S per s)"),
    ("s0", "number", "margin S0 (unit of S)"),
    ("margin_state", "integer", "0 Nominal, 1 Caution, 2 Breach"),
    (
        "exec_mode",
        "integer",
        "0 Standby, 1 Track, 2 Stop, 3 Replan, 4 Fault, 5 Done",
    ),
    ("fault_code", "integer", "latched fault reason (0 none)"),
    ("qdot_cmd", "array", "commanded joint rates (rad/s)"),
    (
        "r_e",
        "array",
        "end-effector position from the system CM, inertial (m)",
    ),
    (
        "quat_wxyz",
        "array",
        "base attitude quaternion [w, x, y, z]",
    ),
    ("t_reach", "number", "predicted time to reach S0 (s)"),
    ("t_stop", "number", "time to stop the arm (s)"),
    (
        "margin_after_stop",
        "number",
        "margin a stop started now keeps: least of the prediction at rest and the stop path's probed least or certified lower bound (unit of S)",
    ),
    ("t_plan", "number", "time along the plan (s)"),
    ("exec_ns", "integer", "tick execution time (ns)"),
    (
        "exec_max_ns",
        "integer",
        "worst tick execution time so far (ns)",
    ),
    ("slips", "integer", "cycle slips"),
    ("rejected", "integer", "rejected samples"),
    ("gaps", "integer", "sequence gaps"),
    ("missed", "integer", "ticks without a fresh joint sample"),
    ("restarts", "integer", "simulator restarts seen"),
    ("hal_errors", "integer", "HAL errors"),
    ("events_lost", "integer", "events that could not be sent"),
    ("replans", "integer", "replans since the last start"),
    (
        "strategy",
        "integer",
        "last replan strategy (0 none, 1 retime, 2 new path, 3 retreat)",
    ),
    (
        "h_est",
        "array",
        "estimated angular momentum, inertial (N m s)",
    ),
    ("resyncs", "integer", "sequence resynchronisations"),
    ("n_joints", "integer", "joints"),
    ("t_ns", "integer", "flight time (ns)"),
];

fn num(v: f64) -> Value {
    // serde_json writes a non-finite f64 as null
    json!(v)
}

/// A telemetry record as a JSON object (the first `n` commanded rates).
pub fn telemetry_json(t: &Telemetry, n: usize) -> Value {
    json!({
        "tick": t.tick,
        "t_ns": t.t_ns,
        "t_s": t.t_ns as f64 * 1e-9,
        "state_seq": t.state_seq,
        "s": num(t.s),
        "s_rate": num(t.s_rate),
        "s0": num(t.s0),
        "margin_state": t.margin_state,
        "exec_mode": t.exec_mode,
        "fault_code": t.fault_code,
        "n_joints": t.n_joints,
        "qdot_cmd": t.qdot_cmd.iter().take(n).map(|v| num(*v)).collect::<Vec<_>>(),
        "r_e": t.r_e.iter().map(|v| num(*v)).collect::<Vec<_>>(),
        "quat_wxyz": t.quat_wxyz.iter().map(|v| num(*v)).collect::<Vec<_>>(),
        "t_reach": num(t.t_reach),
        "t_stop": num(t.t_stop),
        "margin_after_stop": num(t.margin_after_stop),
        "t_plan": num(t.t_plan),
        "exec_ns": t.exec_ns,
        "exec_max_ns": t.exec_max_ns,
        "slips": t.slips,
        "rejected": t.rejected,
        "gaps": t.gaps,
        "missed": t.missed,
        "restarts": t.restarts,
        "hal_errors": t.hal_errors,
        "events_lost": t.events_lost,
        "replans": t.replans,
        "strategy": t.strategy,
        "h_est": t.h_est.iter().map(|v| num(*v)).collect::<Vec<_>>(),
        "resyncs": t.resyncs,
    })
}

/// An event as a JSON object.
pub fn event_json(e: &Event) -> Value {
    json!({
        "seq": e.seq,
        "t_ns": e.t_ns,
        "t_s": e.t_ns as f64 * 1e-9,
        "tick": e.tick,
        "kind": e.kind,
        "code": e.code,
        "s": num(e.s),
        "s0": num(e.s0),
        "values": e.values.iter().map(|v| num(*v)).collect::<Vec<_>>(),
    })
}

/// JSON schema of a message type: every property with its type and
/// description, numbers nullable.
fn schema(title: &str, fields: &[(&str, &str, &str)]) -> Vec<u8> {
    let mut props = Map::new();
    for (name, ty, desc) in fields {
        let p = match *ty {
            "number" => json!({"type": ["number", "null"], "description": desc}),
            "array" => {
                json!({"type": "array", "items": {"type": ["number", "null"]}, "description": desc})
            }
            t => json!({"type": t, "description": desc}),
        };
        props.insert((*name).to_string(), p);
    }
    serde_json::to_vec(&json!({"title": title, "type": "object", "properties": props}))
        .unwrap_or_default()
}

const EVENT_FIELDS: [(&str, &str, &str); 9] = [
    ("seq", "integer", "sender's event sequence number"),
    ("t_ns", "integer", "sender time (ns)"),
    ("t_s", "number", "sender time (s)"),
    (
        "tick",
        "integer",
        "sender's tick (flight) or step (simulator)",
    ),
    (
        "kind",
        "integer",
        "event kind (1 abort, 2 replan started, 3 replan done, 5 completed, ...)",
    ),
    ("code", "integer", "reason or strategy code, per kind"),
    ("s", "number", "S at the event (unit of S)"),
    ("s0", "number", "margin S0 (unit of S)"),
    ("values", "array", "four numbers, meaning per kind and code"),
];

/// Writes telemetry (in tick order) and events to an MCAP file at `path`.
///
/// # Errors
/// I/O or MCAP errors, with the path.
pub fn write_mcap(path: &Path, tm: &[Telemetry], events: &[Event], n: usize) -> Result<(), String> {
    let e = |x: &dyn std::fmt::Display| format!("{}: {x}", path.display());
    let f = std::fs::File::create(path).map_err(|x| e(&x))?;
    write_latched(BufWriter::new(f), tm, events, n).map_err(|x| e(&x))
}

/// [`write_to`] through a [`Latch`]: the first I/O error of `w` (a full
/// disk) is kept and returned after the MCAP writer has finished on the
/// latch. The `mcap` crate's writer panics when it is dropped after one of
/// its writes failed inside a chunk ("self.writer should never be None",
/// mcap 0.24), so it must never see an I/O error.
fn write_latched<W: Write + Seek>(
    w: W,
    tm: &[Telemetry],
    events: &[Event],
    n: usize,
) -> Result<(), String> {
    let mut latch = Latch::new(w);
    let r = write_to(&mut latch, tm, events, n);
    let flushed = latch.inner.flush();
    match (latch.err, r, flushed) {
        (Some(e), _, _) => Err(e.to_string()),
        (None, Err(e), _) => Err(e.to_string()),
        (None, Ok(()), Err(e)) => Err(e.to_string()),
        (None, Ok(()), Ok(())) => Ok(()),
    }
}

/// A writer that turns its first I/O error into success for the caller and
/// keeps it (`err`); from then on it writes nothing and answers seeks from
/// its own count of the position.
struct Latch<W> {
    inner: W,
    err: Option<std::io::Error>,
    /// The position the caller believes in, and the furthest one written.
    pos: u64,
    end: u64,
}

impl<W> Latch<W> {
    fn new(inner: W) -> Self {
        Latch {
            inner,
            err: None,
            pos: 0,
            end: 0,
        }
    }

    fn advance(&mut self, to: u64) {
        self.pos = to;
        self.end = self.end.max(to);
    }
}

impl<W: Write> Write for Latch<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.err.is_none() {
            if let Err(e) = self.inner.write_all(buf) {
                self.err = Some(e);
            }
        }
        self.advance(self.pos.saturating_add(buf.len() as u64));
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.err.is_none() {
            if let Err(e) = self.inner.flush() {
                self.err = Some(e);
            }
        }
        Ok(())
    }
}

impl<W: Seek> Seek for Latch<W> {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        use std::io::SeekFrom;
        if self.err.is_none() {
            match self.inner.seek(to) {
                Ok(p) => {
                    self.advance(p);
                    return Ok(p);
                }
                Err(e) => self.err = Some(e),
            }
        }
        let p = match to {
            SeekFrom::Start(p) => p,
            SeekFrom::Current(d) => self.pos.saturating_add_signed(d),
            SeekFrom::End(d) => self.end.saturating_add_signed(d),
        };
        self.pos = p;
        Ok(p)
    }
}

fn write_to<W: Write + Seek>(
    w: W,
    tm: &[Telemetry],
    events: &[Event],
    n: usize,
) -> Result<(), mcap::McapError> {
    let mut out = mcap::WriteOptions::new()
        .compression(None)
        .profile("")
        .library("dsguard-hil")
        .create(w)?;
    let meta = BTreeMap::new();
    let ts = out.add_schema(
        "dsguard.Telemetry",
        "jsonschema",
        &schema("dsguard.Telemetry", &TELEMETRY_FIELDS),
    )?;
    let tc = out.add_channel(ts, TELEMETRY_TOPIC, "json", &meta)?;
    let es = out.add_schema(
        "dsguard.Event",
        "jsonschema",
        &schema("dsguard.Event", &EVENT_FIELDS),
    )?;
    let ec = out.add_channel(es, EVENT_TOPIC, "json", &meta)?;
    let mut rows: Vec<&Telemetry> = tm.iter().collect();
    rows.sort_by_key(|t| t.tick);
    for (k, t) in rows.iter().enumerate() {
        let data = serde_json::to_vec(&telemetry_json(t, n)).unwrap_or_default();
        out.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: tc,
                sequence: k as u32,
                log_time: t.t_ns,
                publish_time: t.t_ns,
            },
            &data,
        )?;
    }
    for (k, ev) in events.iter().enumerate() {
        let data = serde_json::to_vec(&event_json(ev)).unwrap_or_default();
        out.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ec,
                sequence: k as u32,
                log_time: ev.t_ns,
                publish_time: ev.t_ns,
            },
            &data,
        )?;
    }
    out.finish()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file system with room for `room` bytes: then every write fails.
    struct Full {
        data: std::io::Cursor<Vec<u8>>,
        room: u64,
    }

    impl Write for Full {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let left = self.room.saturating_sub(self.data.position());
            if left == 0 {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::StorageFull,
                    "no space left on device",
                ));
            }
            let n = buf.len().min(usize::try_from(left).unwrap_or(usize::MAX));
            self.data.write(&buf[..n])
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Seek for Full {
        fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
            self.data.seek(to)
        }
    }

    fn ticks(n: u64) -> Vec<Telemetry> {
        (0..n)
            .map(|k| Telemetry {
                tick: k,
                t_ns: k * 10_000_000,
                ..Default::default()
            })
            .collect()
    }

    /// A disk that fills up anywhere in the file (the header, inside the
    /// chunk of messages, the summary) gives an error naming the cause; it
    /// used to panic in the `mcap` writer's drop (exit 101 of dsguard-hil).
    #[test]
    fn a_full_disk_is_an_error_not_a_panic() {
        let tm = ticks(2000);
        let mut whole = Vec::new();
        write_latched(std::io::Cursor::new(&mut whole), &tm, &[], 3).unwrap();
        assert!(whole.len() > 100_000, "{} bytes", whole.len());
        for room in [
            0,
            10,
            1000,
            50_000,
            whole.len() as u64 / 2,
            whole.len() as u64 - 1,
        ] {
            let w = Full {
                data: std::io::Cursor::new(Vec::new()),
                room,
            };
            let e = write_latched(BufWriter::new(w), &tm, &[], 3).unwrap_err();
            assert!(e.contains("no space left"), "room {room}: {e}");
        }
        let w = Full {
            data: std::io::Cursor::new(Vec::new()),
            room: whole.len() as u64,
        };
        write_latched(w, &tm, &[], 3).unwrap();
    }
}

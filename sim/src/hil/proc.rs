//! Child processes of the harness: unique run prefixes, the role command
//! line, and a guard that ends a child on every exit path.
//!
//! A role is started by re-executing the current executable (the
//! `dsguard-hil` binary or a test binary with its own `main`) with
//! `--role sim|flight` and the options of [`RoleArgs`]; that executable
//! calls [`super::role_main`] first thing, so `cargo run --bin dsguard-hil`
//! builds everything it spawns.

use std::collections::HashMap;
use std::io::Read;
use std::process::{Child, Command, Stdio};
use std::str::FromStr;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// A run prefix unique per process, call and start time (short: it is part of
/// file names under the iceoryx2 root).
pub fn unique_prefix(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_micros())
        .unwrap_or(0);
    format!(
        "{tag}{}x{}x{t}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// `key=value` pairs of a summary line.
pub fn key_values(line: &str) -> HashMap<String, String> {
    line.split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// One field of [`key_values`].
///
/// # Errors
/// Missing or malformed.
pub fn field<T: FromStr>(kv: &HashMap<String, String>, k: &str) -> Result<T, String> {
    let v = kv.get(k).ok_or(format!("summary field {k} missing"))?;
    v.parse()
        .map_err(|_| format!("summary field {k}: bad value {v:?}"))
}

/// The command line of a role.
#[derive(Clone, Debug, PartialEq)]
pub struct RoleArgs {
    /// `sim` or `flight`.
    pub role: String,
    /// Case name.
    pub case: String,
    /// Service prefix.
    pub prefix: String,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Lockstep clock.
    pub lockstep: bool,
    /// Sim: simulated duration (s; 0 = the case's default).
    pub duration: f64,
    /// Sim: `[[fault]]` tables (TOML) appended to the scenario.
    pub faults: String,
    /// Flight: print progress every this many seconds (0 = never).
    pub progress: f64,
    /// Flight: ticks to keep running after Done or Fault.
    pub linger: u64,
}

impl RoleArgs {
    /// Arguments for the child's command line.
    pub fn to_args(&self) -> Vec<String> {
        let mut v = vec![
            "--role".into(),
            self.role.clone(),
            "--case".into(),
            self.case.clone(),
            "--prefix".into(),
            self.prefix.clone(),
            "--rate".into(),
            format!("{}", self.rate_hz),
            "--duration".into(),
            format!("{}", self.duration),
            "--progress".into(),
            format!("{}", self.progress),
            "--linger".into(),
            format!("{}", self.linger),
        ];
        if self.lockstep {
            v.push("--lockstep".into());
        }
        if !self.faults.is_empty() {
            v.push("--faults".into());
            v.push(self.faults.clone());
        }
        v
    }

    /// Parses a role command line (`args` without the program name);
    /// `Ok(None)` when there is no `--role`.
    ///
    /// # Errors
    /// Unknown options, missing or malformed values.
    pub fn parse(args: &[String]) -> Result<Option<RoleArgs>, String> {
        if !args.iter().any(|a| a == "--role") {
            return Ok(None);
        }
        let mut r = RoleArgs {
            role: String::new(),
            case: String::new(),
            prefix: String::new(),
            rate_hz: 100.0,
            lockstep: false,
            duration: 0.0,
            faults: String::new(),
            progress: 0.0,
            linger: 20,
        };
        let mut it = args.iter();
        while let Some(a) = it.next() {
            let mut val = || it.next().cloned().ok_or(format!("{a} needs a value"));
            let num = |s: String| -> Result<f64, String> {
                s.parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite() && *v >= 0.0)
                    .ok_or(format!("{a}: {s:?} is not a finite number >= 0"))
            };
            match a.as_str() {
                "--role" => r.role = val()?,
                "--case" => r.case = val()?,
                "--prefix" => r.prefix = val()?,
                "--rate" => r.rate_hz = num(val()?)?,
                "--duration" => r.duration = num(val()?)?,
                "--progress" => r.progress = num(val()?)?,
                "--faults" => r.faults = val()?,
                "--linger" => {
                    let v = val()?;
                    r.linger = v
                        .parse()
                        .map_err(|_| format!("--linger: {v:?} is not a tick count"))?;
                }
                "--lockstep" => r.lockstep = true,
                other => return Err(format!("unknown role option {other:?}")),
            }
        }
        if !matches!(r.role.as_str(), "sim" | "flight") {
            return Err(format!("--role must be sim or flight (got {:?})", r.role));
        }
        if r.case.is_empty() || r.prefix.is_empty() {
            return Err("--case and --prefix are required".into());
        }
        Ok(Some(r))
    }
}

/// A child process that is ended when the guard drops: SIGTERM, a grace
/// period, then SIGKILL; always reaped.
#[derive(Debug)]
pub struct ChildGuard {
    child: Option<Child>,
    /// Role name, for messages.
    pub name: String,
}

impl ChildGuard {
    /// Starts the current executable with `args`, stdout piped, stderr
    /// inherited (or discarded with `quiet`).
    ///
    /// # Errors
    /// The executable cannot be found or started.
    pub fn spawn_self(name: &str, args: &[String], quiet: bool) -> Result<Self, String> {
        let exe = std::env::current_exe().map_err(|e| format!("current executable: {e}"))?;
        let child = Command::new(&exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(if quiet {
                Stdio::null()
            } else {
                Stdio::inherit()
            })
            .spawn()
            .map_err(|e| format!("start {name} ({}): {e}", exe.display()))?;
        Ok(ChildGuard {
            child: Some(child),
            name: name.to_string(),
        })
    }

    /// Process id (0 once reaped).
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Sends `signal` (e.g. `libc`-style 9 KILL, 19 STOP, 18 CONT, 15 TERM)
    /// through `kill(1)`.
    ///
    /// # Errors
    /// The child is gone or `kill` failed.
    pub fn signal(&self, signal: &str) -> Result<(), String> {
        let pid = self.pid();
        if pid == 0 {
            return Err(format!("{} already ended", self.name));
        }
        let st = Command::new("kill")
            .args([format!("-{signal}"), pid.to_string()])
            .status()
            .map_err(|e| format!("kill: {e}"))?;
        if st.success() {
            Ok(())
        } else {
            Err(format!("kill -{signal} {pid} failed"))
        }
    }

    /// Whether the child has exited (reaps it when it has).
    pub fn exited(&mut self) -> bool {
        match self.child.as_mut().map(Child::try_wait) {
            Some(Ok(Some(_))) | None => true,
            Some(Ok(None)) => false,
            Some(Err(_)) => true,
        }
    }

    /// Waits up to `timeout` for the child to exit, then ends it; returns its
    /// standard output and whether it exited successfully on its own.
    pub fn finish(&mut self, timeout: Duration) -> (String, bool) {
        let Some(mut child) = self.child.take() else {
            return (String::new(), false);
        };
        let t0 = Instant::now();
        let mut ok = false;
        let mut exited = false;
        loop {
            if let Ok(Some(st)) = child.try_wait() {
                ok = st.success();
                exited = true;
                break;
            }
            if t0.elapsed() >= timeout {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        if !exited {
            end(&mut child);
        }
        let mut out = String::new();
        if let Some(mut so) = child.stdout.take() {
            let _ = so.read_to_string(&mut out);
        }
        (out, ok)
    }

    /// Ends the child now (SIGTERM, 2 s grace, SIGKILL) and returns its output.
    pub fn stop(&mut self) -> String {
        self.finish(Duration::ZERO).0
    }
}

fn end(child: &mut Child) {
    if let Ok(Some(_)) = child.try_wait() {
        return;
    }
    let pid = child.id().to_string();
    let _ = Command::new("kill").args(["-TERM", &pid]).status();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(2) {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill();
    let _ = child.wait();
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            if !matches!(c.try_wait(), Ok(Some(_))) {
                end(&mut c);
            }
        }
    }
}

/// Asks for `SCHED_FIFO` at `priority` for this process (real-time roles).
/// Both real-time roles wait by sleeping, never by spinning, so they cannot
/// starve the machine (and the kernel's RT throttling stays a backstop).
///
/// # Errors
/// Not permitted (no `CAP_SYS_NICE`) or an invalid priority; the caller
/// carries on at normal priority.
pub fn try_realtime_priority(priority: i32) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // Safety: `param` is a valid sched_param that lives across the call; pid
    // 0 is this process.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "SCHED_FIFO {priority}: {}",
            std::io::Error::last_os_error()
        ))
    }
}

//! The firmware image (`hal/firmware`) on an emulated Cortex-M7 computes the
//! same flight as the host: every tick's S, mode and joint-rate command
//! compared bit for bit with a native run of `dsguard_hal::standin`, for f64
//! in software and with the double-precision FPU (`-C target-cpu=cortex-m7`,
//! FPv5-D16). The target's instruction counts, stack high-water marks and
//! image sizes are printed and held to budgets.
//!
//! Needs `qemu-system-arm` (Debian's package). Without it the test says so
//! and returns, unless `DSGUARD_REQUIRE_QEMU=1` (set by `.ci/run`), when the
//! absence is a failure.

use std::path::{Path, PathBuf};
use std::process::Command;

use dsguard_hal::executive::Mode;
use dsguard_hal::standin::{Flight, Fnv, TickRecord};

/// QEMU's run of one image may take this long on a loaded machine (s).
const QEMU_TIMEOUT_S: u32 = 3600;

/// One build of the image.
struct Variant {
    name: &'static str,
    /// Extra `RUSTFLAGS`.
    rustflags: &'static str,
    /// Target directory below the repository's `target/`.
    dir: &'static str,
    budget: Budget,
}

/// Limits asserted on the target's figures.
struct Budget {
    /// Largest instructions of one tick.
    tick_insns: f64,
    /// Stack of one tick (bytes).
    tick_stack: u32,
    /// Stack of one replanner slice (bytes).
    slice_stack: u32,
    /// text + data + bss (bytes).
    image: u64,
}

/// Today's figures (docs/target.md) plus a margin: 25 % on the tick's
/// instructions, 4 KiB on the stacks of the tick and of the replanner's
/// slice (each measured inside a frame of its own, so the slice's figure
/// includes `ReplanJob::step`'s frame, 15 KB since candidates are built in
/// place; it was 49 KB), 32 KiB on the image (the software-float image's
/// base is that of 2026-12-24 15:35, 354 928 B: issue 20's unrolled
/// factorisations, inlined `sincos`, fused passes, the stop path's floor
/// and the first joint taken off the outward loop added 68 KB to it in
/// four rebases, docs/target.md; the FPU image's base is that of
/// 2026-12-24 12:30, 238 876 B, when the certified floor of the stop path
/// halved the tick's instructions for 7.4 KB of text and 1.4 KB of
/// statics; the image's memory is 4 MiB). The RAM as a whole is held
/// to the linked size (128 KiB) separately (`RAM_MARGIN`).
const VARIANTS: [Variant; 2] = [
    Variant {
        name: "soft-f64",
        rustflags: "",
        dir: "firmware",
        budget: Budget {
            tick_insns: 1.25 * 1_148_400.0,
            tick_stack: 15_908 + 4_096,
            slice_stack: 19_956 + 4_096,
            image: 354_928 + 32_768,
        },
    },
    Variant {
        name: "fp64",
        rustflags: "-C target-cpu=cortex-m7",
        dir: "firmware-fp64",
        budget: Budget {
            tick_insns: 1.25 * 57_280.0,
            tick_stack: 15_420 + 4_096,
            slice_stack: 18_976 + 4_096,
            image: 238_876 + 32_768,
        },
    },
];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn qemu_present() -> bool {
    Command::new("qemu-system-arm")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Builds the image of `v`; returns the ELF's path.
fn build(v: &Variant) -> PathBuf {
    let dir = repo().join("target").join(v.dir);
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(repo().join("hal/firmware"))
        .args(["build", "--release", "--target-dir"])
        .arg(&dir)
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .env_remove("CARGO_BUILD_TARGET")
        .env_remove("CARGO_TARGET_DIR")
        .env("RUSTFLAGS", v.rustflags)
        .status()
        .expect("cargo runs");
    assert!(status.success(), "firmware build ({}) failed", v.name);
    dir.join("thumbv7em-none-eabihf/release/dsguard-firmware")
}

/// Runs the image under QEMU (one instruction per virtual ns); its stdout.
fn run(v: &Variant, elf: &Path) -> String {
    let out = Command::new("timeout")
        .args(["--kill-after=10", &QEMU_TIMEOUT_S.to_string()])
        .args([
            "qemu-system-arm",
            "-machine",
            "mps2-an500",
            "-cpu",
            "cortex-m7",
        ])
        .args([
            "-nographic",
            "-semihosting-config",
            "enable=on,target=native",
        ])
        .args(["-icount", "shift=0", "-kernel"])
        .arg(elf)
        .output()
        .expect("timeout and qemu run");
    let text = String::from_utf8(out.stdout).expect("utf-8 trace");
    let trace = elf.with_file_name("trace.txt");
    std::fs::write(&trace, &text).expect("trace written");
    assert!(
        out.status.success(),
        "{}: QEMU run failed ({:?}; 124 = timeout after {QEMU_TIMEOUT_S} s); stderr: {}; trace in {}",
        v.name,
        out.status.code(),
        String::from_utf8_lossy(&out.stderr),
        trace.display()
    );
    text
}

/// The native flight: each tick's record, and the ticks after which the
/// replanner was stepped.
fn native() -> (Vec<TickRecord>, Vec<u32>, u64, Mode) {
    let mut f = Flight::new().expect("flight");
    let (mut recs, mut slices, mut hash) = (Vec::new(), Vec::new(), Fnv::default());
    while !f.over() {
        f.sense();
        let r = f.tick();
        hash.add(&r.words());
        recs.push(r);
        if f.replanning() {
            f.plan_slice();
            slices.push(r.tick);
        }
        f.actuate();
    }
    (recs, slices, hash.0, f.executive().mode())
}

/// The firmware's trace, parsed.
#[derive(Default)]
struct Trace {
    /// Calibration: loop iterations (2 instructions each), SysTick counts.
    cal: (f64, f64),
    /// Per tick: mode, S bits, rate bits, counts, stack.
    ticks: Vec<(u32, u32, u64, [u64; 6], u32, u32)>,
    /// Per slice: after tick, counts, stack.
    slices: Vec<(u32, u32, u32)>,
    /// END: ticks, mode, hash.
    end: Option<(u32, u32, u64)>,
    /// SETUP: counts and stack of building the flight, stack held by `main`.
    setup: (u32, u32, u32),
    /// PEAK: the stack's high-water mark over the whole run (bytes).
    peak: Option<u32>,
}

fn hex(s: &str) -> u64 {
    u64::from_str_radix(s, 16).unwrap_or_else(|e| panic!("hex {s:?}: {e}"))
}

fn dec<T: std::str::FromStr>(s: &str) -> T {
    s.parse()
        .unwrap_or_else(|_| panic!("not a decimal number: {s:?}"))
}

fn parse(text: &str) -> Trace {
    let mut t = Trace::default();
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.as_slice() {
            ["CAL", n, c] => t.cal = (dec(n), dec(c)),
            ["SETUP", c, k, m] => t.setup = (dec(c), dec(k), dec(m)),
            ["T", tick, mode, s, q @ .., c, k] if q.len() == 6 => {
                let mut rates = [0u64; 6];
                rates.iter_mut().zip(q).for_each(|(d, s)| *d = hex(s));
                t.ticks
                    .push((dec(tick), dec(mode), hex(s), rates, dec(c), dec(k)));
            }
            ["P", tick, c, k] => t.slices.push((dec(tick), dec(c), dec(k))),
            ["PEAK", k] => t.peak = Some(dec(k)),
            ["END", n, mode, h] => t.end = Some((dec(n), dec(mode), hex(h))),
            _ => panic!("unexpected trace line {line:?}"),
        }
    }
    t
}

/// Largest relative difference between the target's and the host's values
/// of one tick (0 when bit-identical).
fn rel_diff(a: u64, b: f64) -> f64 {
    let a = f64::from_bits(a);
    if a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()) {
        return 0.0;
    }
    (a - b).abs() / a.abs().max(b.abs()).max(f64::MIN_POSITIVE)
}

/// Compares every tick; returns the largest relative difference.
fn compare(name: &str, t: &Trace, host: &[TickRecord], host_slices: &[u32]) -> f64 {
    assert_eq!(t.ticks.len(), host.len(), "{name}: ticks run");
    let mut worst = (0.0_f64, 0u32);
    for ((tick, mode, s, q, _, _), h) in t.ticks.iter().zip(host) {
        assert_eq!(*tick, h.tick, "{name}: tick numbering");
        assert_eq!(*mode, h.mode as u32, "{name}: mode at tick {tick}");
        let d = q
            .iter()
            .zip(h.qdot.iter())
            .map(|(a, b)| rel_diff(*a, *b))
            .fold(rel_diff(*s, h.s), f64::max);
        if d > worst.0 {
            worst = (d, *tick);
        }
    }
    let target_slices: Vec<u32> = t.slices.iter().map(|s| s.0).collect();
    assert_eq!(target_slices, host_slices, "{name}: replanner slices");
    assert!(
        worst.0 <= 1e-12,
        "{name}: largest relative difference {:e} at tick {}",
        worst.0,
        worst.1
    );
    worst.0
}

/// Headroom required between the RAM the image needs (statics plus the
/// stack's measured high-water mark over the whole run) and the RAM it is
/// linked with (bytes).
const RAM_MARGIN: u64 = 4096;

/// The RAM the image is linked with: `LENGTH` of the `RAM` region in
/// `hal/firmware/memory.x` (bytes).
fn linked_ram() -> u64 {
    let text = std::fs::read_to_string(repo().join("hal/firmware/memory.x")).expect("memory.x");
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("RAM"))
        .expect("a RAM region in memory.x");
    let len = line
        .split("LENGTH")
        .nth(1)
        .and_then(|r| r.split('=').nth(1))
        .map(str::trim)
        .expect("RAM LENGTH = ...");
    let (digits, unit) = len.split_at(len.find(|c: char| !c.is_ascii_digit()).unwrap_or(len.len()));
    let scale = match unit {
        "" => 1,
        "K" => 1024,
        "M" => 1024 * 1024,
        other => panic!("RAM LENGTH unit {other:?}"),
    };
    dec::<u64>(digits) * scale
}

/// text, data, bss of an ELF32 image (as binutils' `size` counts them).
fn image_sizes(elf: &Path) -> (u64, u64, u64) {
    let b = std::fs::read(elf).expect("image");
    let u16_at = |o: usize| u64::from(u16::from_le_bytes([b[o], b[o + 1]]));
    let u32_at = |o: usize| u64::from(u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]));
    assert_eq!(&b[..5], b"\x7fELF\x01", "a 32-bit ELF");
    let (shoff, shentsize, shnum) = (u32_at(0x20), u16_at(0x2e), u16_at(0x30));
    let (mut text, mut data, mut bss) = (0, 0, 0);
    for i in 0..shnum {
        let h = (shoff + i * shentsize) as usize;
        let (ty, flags, size) = (u32_at(h + 4), u32_at(h + 8), u32_at(h + 20));
        const WRITE: u64 = 1;
        const ALLOC: u64 = 2;
        const NOBITS: u64 = 8;
        if flags & ALLOC == 0 {
            continue;
        }
        if ty == NOBITS {
            bss += size;
        } else if flags & WRITE != 0 {
            data += size;
        } else {
            text += size;
        }
    }
    (text, data, bss)
}

/// A line on the test's stderr that the harness does not capture: shown
/// whether the test passes or not.
fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn firmware_on_qemu_matches_the_host_and_keeps_its_budgets() {
    if !qemu_present() {
        let required = std::env::var("DSGUARD_REQUIRE_QEMU").is_ok_and(|v| v == "1");
        assert!(
            !required,
            "qemu-system-arm not found and DSGUARD_REQUIRE_QEMU=1: the firmware cannot be checked"
        );
        say(
            "SKIPPED firmware_on_qemu_matches_the_host: qemu-system-arm is not installed \
             (Debian package qemu-system-arm; .ci/run installs it and makes this a failure)",
        );
        return;
    }
    let (host, host_slices, host_hash, host_mode) = native();
    assert_eq!(host_mode, Mode::Done, "the native flight completes");
    assert!(host.len() >= 10_000, "ticks: {}", host.len());
    assert!(!host_slices.is_empty(), "the native flight replanned");
    let results: Vec<_> = std::thread::scope(|s| {
        let runs: Vec<_> = VARIANTS
            .iter()
            .map(|v| {
                s.spawn(move || {
                    let elf = build(v);
                    (image_sizes(&elf), parse(&run(v, &elf)))
                })
            })
            .collect();
        runs.into_iter()
            .map(|h| h.join().expect("variant run"))
            .collect()
    });
    for (v, ((text, data, bss), t)) in VARIANTS.iter().zip(results) {
        let worst = compare(v.name, &t, &host, &host_slices);
        let (n, mode, hash) = t.end.unwrap_or_else(|| panic!("{}: no END line", v.name));
        assert_eq!(
            (n as usize, mode, hash),
            (host.len(), host_mode as u32, host_hash),
            "{}: END line",
            v.name
        );
        // SysTick counts to instructions: the calibration loop runs two
        // instructions an iteration
        assert!(t.cal.1 > 0.0, "{}: calibration counted nothing", v.name);
        let per_count = 2.0 * t.cal.0 / t.cal.1;
        let insns = |c: u32| f64::from(c) * per_count;
        let tick_i: Vec<f64> = t.ticks.iter().map(|x| insns(x.4)).collect();
        let slice_i: Vec<f64> = t.slices.iter().map(|x| insns(x.1)).collect();
        let tick_max = tick_i.iter().copied().fold(0.0, f64::max);
        let slice_max = slice_i.iter().copied().fold(0.0, f64::max);
        let tick_stack = t.ticks.iter().map(|x| x.5).max().unwrap_or(0);
        let slice_stack = t.slices.iter().map(|x| x.2).max().unwrap_or(0);
        say(&format!(
            "{}: {} ticks, {} slices, largest relative difference to the host {worst:e}; \
             {per_count} instructions per SysTick count; tick instructions median {:.0} max {tick_max:.0}; \
             plan_slice median {:.0} max {slice_max:.0}; stack tick {tick_stack} B, slice {slice_stack} B; \
             set-up {:.0} instructions, {} B of stack below main, main holds {} B; \
             image text {text} data {data} bss {bss} B",
            v.name,
            t.ticks.len(),
            t.slices.len(),
            median(tick_i.clone()),
            median(slice_i.clone()),
            insns(t.setup.0),
            t.setup.1,
            t.setup.2,
        ));
        let peak = t.peak.unwrap_or_else(|| panic!("{}: no PEAK line", v.name));
        let ram = linked_ram();
        let need = data + bss + u64::from(peak);
        say(&format!(
            "{}: RAM needed {need} B (data {data} + bss {bss} + stack high-water {peak}) \
             of {ram} B linked, {} B left",
            v.name,
            ram.saturating_sub(need)
        ));
        assert!(
            need + RAM_MARGIN <= ram,
            "{}: RAM needed {need} B + margin {RAM_MARGIN} B > {ram} B linked (memory.x)",
            v.name
        );
        let b = &v.budget;
        assert!(
            tick_max <= b.tick_insns,
            "{}: tick max {tick_max:.0} instructions > budget {}",
            v.name,
            b.tick_insns
        );
        assert!(
            tick_stack <= b.tick_stack,
            "{}: tick stack {tick_stack} B > budget {}",
            v.name,
            b.tick_stack
        );
        assert!(
            slice_stack <= b.slice_stack,
            "{}: slice stack {slice_stack} B > budget {}",
            v.name,
            b.slice_stack
        );
        assert!(
            text + data + bss <= b.image,
            "{}: image {} B > budget {}",
            v.name,
            text + data + bss,
            b.image
        );
    }
}

/// The first `n` tick records of `f`.
fn run_ticks(f: &mut Flight, n: usize) -> Vec<TickRecord> {
    (0..n)
        .map(|_| {
            f.sense();
            let r = f.tick();
            f.actuate();
            r
        })
        .collect()
}

/// `Flight::init_in` (the firmware's set-up) builds the same flight as
/// `Flight::new`, and building it again in the same storage after it has
/// flown resets it completely: the runs agree bit for bit.
#[test]
fn flight_built_in_place_equals_the_one_returned_by_value() {
    const N: usize = 300;
    let by_value = run_ticks(&mut Flight::new().expect("flight"), N);
    let mut slot = Box::new(std::mem::MaybeUninit::<Flight>::uninit());
    let first = run_ticks(Flight::init_in(&mut slot).expect("flight"), N);
    let again = Flight::init_in(&mut slot).expect("flight");
    assert_eq!(
        (again.ticks(), again.executive().mode()),
        (0, Mode::Standby)
    );
    let second = run_ticks(again, N);
    assert_eq!(first, by_value);
    assert_eq!(second, by_value);
    assert!(
        by_value.iter().any(|r| r.mode == Mode::Track),
        "the flight started"
    );
}

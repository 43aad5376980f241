//! The flight executive on a bare-metal Cortex-M7 (QEMU `mps2-an500`):
//! the scripted flight of `dsguard_hal::standin` (spatial 6-joint arm, a
//! predicted-breach stop, one replan stepped between ticks), with a trace
//! line per tick and per replanner slice on the semihosting console, then
//! the exit status through semihosting.
//!
//! Trace (one record a line):
//!
//! * `CAL <iterations> <counts>`: SysTick counts of a loop of two
//!   instructions per iteration, to turn counts into instructions;
//! * `SETUP <counts> <stack> <main>`: building the flight in its static
//!   (`Flight::init_in`), and the stack `main` itself holds;
//! * `T <tick> <mode> <S> <q̇1..q̇6> <counts> <stack>`: f64 values as hex
//!   bit patterns, then the tick's SysTick counts and its stack high-water
//!   mark (bytes);
//! * `P <tick> <counts> <stack>`: one `plan_slice` after tick `<tick>`;
//! * `PEAK <stack>`: the stack's high-water mark over the whole run (bytes
//!   below the initial stack pointer, `main` and the meter included);
//! * `END <ticks> <mode> <hash>`: FNV-1a over every tick's record.
//!
//! Run with `cargo run --release` in this directory (the runner is QEMU
//! under `-icount shift=0`: one instruction per virtual nanosecond).
#![no_std]
#![no_main]

mod meter;

use core::fmt::Write;
use core::mem::MaybeUninit;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hio};
use dsguard_hal::executive::Mode;
use dsguard_hal::standin::{Flight, Fnv};

/// Semihosting console (a closed console drops the text: the exit status
/// still tells).
struct Console(Option<hio::HostStream>);

impl Write for Console {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        match self.0.as_mut() {
            Some(h) => h.write_all(s.as_bytes()).map_err(|_| core::fmt::Error),
            None => Ok(()),
        }
    }
}

/// The flight lives in .bss, not on the stack (the executive alone is
/// about 76 KB).
static mut FLIGHT: MaybeUninit<Flight> = MaybeUninit::uninit();

#[entry]
fn main() -> ! {
    let mut out = Console(hio::hstdout().ok());
    let mut meter = meter::Meter::start();
    let (iters, counts) = meter.calibrate();
    let _ = writeln!(out, "CAL {iters} {counts}");

    // SAFETY: the only reference to FLIGHT, taken once, before any interrupt.
    let slot = unsafe { &mut *core::ptr::addr_of_mut!(FLIGHT) };
    let (made, c, stack) = meter.measure(|| Flight::init_in(slot));
    let _ = writeln!(out, "SETUP {c} {stack} {}", meter::depth());
    let Ok(flight) = made else {
        let _ = writeln!(out, "ERR setup");
        exit(false);
    };
    let mut hash = Fnv::default();
    while !flight.over() {
        flight.sense();
        let (rec, c, stack) = meter.measure(|| flight.tick());
        hash.add(&rec.words());
        let _ = rec.write_line(&mut LineEnd(&mut out, c, stack));
        if flight.replanning() {
            // the status (8 KB with a found plan) stays inside the measured call
            let (_, c, stack) = meter.measure(|| {
                flight.plan_slice();
            });
            let _ = writeln!(out, "P {} {c} {stack}", rec.tick);
        }
        flight.actuate();
    }
    let mode = flight.executive().mode();
    let _ = writeln!(out, "PEAK {}", meter.peak());
    let _ = writeln!(
        out,
        "END {} {} {:016x}",
        flight.ticks(),
        mode as u32,
        hash.0
    );
    exit(mode == Mode::Done);
}

/// A writer that appends the measured counts and stack before the record's
/// newline.
struct LineEnd<'a>(&'a mut Console, u32, u32);

impl Write for LineEnd<'_> {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        match s.strip_suffix('\n') {
            Some(body) => {
                let LineEnd(out, c, stack) = self;
                writeln!(out, "{body} {c} {stack}")
            }
            None => self.0.write_str(s),
        }
    }
}

/// Ends the QEMU run with success or failure.
fn exit(ok: bool) -> ! {
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    #[allow(clippy::empty_loop)]
    loop {}
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    if let Ok(mut h) = hio::hstderr() {
        let _ = writeln!(h, "PANIC {info}");
    }
    exit(false)
}

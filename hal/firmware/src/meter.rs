//! Cost of one call: SysTick counts (under QEMU's `-icount`, proportional
//! to instructions; [`Meter::calibrate`] gives the factor) and the stack's
//! high-water mark (the stack below the caller painted with a pattern, the
//! lowest overwritten word found after the call); and the stack's
//! high-water mark over the whole run ([`Meter::peak`]), which with the
//! statics is the RAM the image needs.

use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::SYST;

/// SysTick's counter width.
const RELOAD: u32 = 0x00ff_ffff;
/// The paint.
const PAINT: u32 = 0xa5c3_5a3c;
/// Stack depth watched below the caller for the set-up, a tick or a replanner slice
/// (bytes), at most down to the end of the statics; a call reaching the
/// bottom reports this depth.
pub const WATCH: usize = 48 * 1024;
/// Left untouched just below the caller's stack pointer (bytes): the
/// painting code's own frame.
const GAP: usize = 256;
/// Iterations of the calibration loop.
const CAL_ITERS: u32 = 1_000_000;

/// SysTick, the stack window, and the lowest stack address seen in use.
pub struct Meter {
    _syst: SYST,
    /// Lowest address found overwritten since the whole free RAM was
    /// painted at start ([`Meter::peak`]).
    low: usize,
}

impl Meter {
    /// SysTick free-running from the processor clock; the free RAM between
    /// the statics and the caller's frame painted, for [`Meter::peak`].
    pub fn start() -> Self {
        // SAFETY: the firmware is single-threaded and this is the only user
        // of SysTick.
        let mut syst = unsafe { cortex_m::Peripherals::steal() }.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_counter();
        let top = cortex_m::register::msp::read() as usize - GAP;
        paint(statics_end(), top);
        Meter {
            _syst: syst,
            low: top,
        }
    }

    /// The stack's high-water mark over the whole run so far (bytes below
    /// the initial stack pointer): everything counted, `main`'s frame, the
    /// meter's own, the calls measured and the output between them. Exact
    /// because every word of the free RAM was paint at start and a window
    /// is scanned before it is painted again.
    pub fn peak(&mut self) -> u32 {
        let top = cortex_m::register::msp::read() as usize - GAP;
        self.low = self.low.min(lowest_used(statics_end(), top));
        let start = core::ptr::addr_of!(_stack_start) as usize;
        start.saturating_sub(self.low) as u32
    }

    /// Counts elapsed since `from` (the counter runs down and wraps at 2^24).
    fn since(&self, from: u32) -> u32 {
        from.wrapping_sub(SYST::get_current()) & RELOAD
    }

    /// Counts of a `subs`/`bne` loop of [`CAL_ITERS`] iterations: two
    /// instructions an iteration.
    pub fn calibrate(&self) -> (u32, u32) {
        let t0 = SYST::get_current();
        // SAFETY: register-only loop.
        unsafe {
            core::arch::asm!(
                "2:",
                "subs {n}, {n}, #1",
                "bne 2b",
                n = inout(reg) CAL_ITERS => _,
                options(nomem, nostack),
            );
        }
        (CAL_ITERS, self.since(t0))
    }

    /// Runs `f`; returns its result, its SysTick counts and the stack it
    /// used below the caller (bytes), watching [`WATCH`] bytes.
    pub fn measure<R>(&mut self, f: impl FnOnce() -> R) -> (R, u32, u32) {
        self.measure_within(WATCH, f)
    }

    /// [`Meter::measure`] watching `watch` bytes. `f` runs behind a call
    /// that is never inlined, so its frame lies below the painted top and
    /// is counted.
    #[inline(never)]
    pub fn measure_within<R>(&mut self, watch: usize, f: impl FnOnce() -> R) -> (R, u32, u32) {
        let top = cortex_m::register::msp::read() as usize - GAP;
        let bottom = top.saturating_sub(watch).max(statics_end());
        // what ran since the window was last painted, before painting it over
        self.low = self.low.min(lowest_used(bottom, top));
        paint(bottom, top);
        let t0 = SYST::get_current();
        let r = call(f);
        let c = self.since(t0);
        let low = lowest_used(bottom, top);
        self.low = self.low.min(low);
        (r, c, (top + GAP - low) as u32)
    }
}

/// Calls `f` in a frame of its own.
#[inline(never)]
fn call<R>(f: impl FnOnce() -> R) -> R {
    f()
}

extern "C" {
    /// End of .bss and .uninit (cortex-m-rt's linker script).
    static __sheap: u32;
    /// The initial stack pointer (cortex-m-rt's linker script).
    static _stack_start: u32;
}

/// Stack in use by the caller and its callers (bytes).
pub fn depth() -> u32 {
    let start = core::ptr::addr_of!(_stack_start) as usize;
    start.saturating_sub(cortex_m::register::msp::read() as usize) as u32
}

/// The first address above the statics, word aligned.
fn statics_end() -> usize {
    // only the symbol's address is taken, never its value
    let end = core::ptr::addr_of!(__sheap) as usize;
    (end + 3) & !3
}

/// Paints the words in `[bottom, top)`.
#[inline(never)]
fn paint(bottom: usize, top: usize) {
    let mut p = bottom;
    while p < top {
        // SAFETY: free stack below the caller's frame (and below GAP), word
        // aligned; nothing lives there.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// The lowest word in `[bottom, top)` that is no longer paint (`top` when
/// none is).
#[inline(never)]
fn lowest_used(bottom: usize, top: usize) -> usize {
    let mut p = bottom;
    while p < top {
        // SAFETY: as in `paint`.
        if unsafe { core::ptr::read_volatile(p as *const u32) } != PAINT {
            return p;
        }
        p += 4;
    }
    top
}

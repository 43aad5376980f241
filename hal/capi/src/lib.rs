//! # dsguard-capi
//!
//! The guard's per-tick surface as a C ABI, for flight frameworks written in
//! C or C++ (cFS applications, F Prime components, vendor GNC loops):
//!
//! * [`model`]: the 6-joint spatial model from plain arrays, validation
//!   errors naming the part at fault;
//! * [`eval`]: one configuration evaluated into a caller-owned workspace
//!   (S, det J*, det D, J*, D, Dq, sigma_min) and the resolved rates both
//!   ways;
//! * [`margin`]: the margin monitor (S against S0 every tick);
//! * [`exec`]: the flight executive's tick, its inputs and outputs as plain
//!   structs laid out like the wire messages ([`wire`]).
//!
//! Rules of the boundary (the header repeats them):
//!
//! * every function returns a [`DsguardStatus`] (`DSGUARD_STATUS_OK` = 0);
//!   on any other status nothing was written except the optional
//!   [`DsguardDetail`];
//! * the caller owns all memory: objects live in storage the caller provides,
//!   sized and aligned by the `dsguard_*_size()` / `dsguard_*_align()`
//!   queries (or the `DSGUARD_*_STORAGE_BYTES` bounds for static buffers);
//!   nothing is allocated, nothing is global;
//! * null pointers, storage that is too small or misaligned, and non-finite
//!   numbers are rejected with their own status codes;
//! * no panic crosses the boundary: every exported function is proven
//!   panic-free at link time with the `no-panic` feature (see
//!   `tests/capi_no_panic.rs`).
//!
//! The library is `no_std` and allocation-free. A bare-metal build
//! (`target_os = "none"`) brings its own panic handler, which the proof
//! makes unreachable; a hosted build links the platform's runtime for it.
#![no_std]
#![deny(missing_docs, unsafe_op_in_unsafe_fn)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

#[cfg(not(target_os = "none"))]
extern crate std;

pub mod eval;
pub mod exec;
pub mod margin;
pub mod model;
pub mod status;
pub mod wire;

pub use status::{DsguardDetail, DsguardFault, DsguardPart, DsguardStatus};

/// Major version of the ABI: changes when a signature, a struct layout or
/// the meaning of a code changes incompatibly.
pub const DSGUARD_ABI_VERSION_MAJOR: u32 = 1;
/// Minor version of the ABI: changes when functions or codes are added.
pub const DSGUARD_ABI_VERSION_MINOR: u32 = 1;
/// `(major << 16) | minor`, as [`dsguard_abi_version`] returns it.
pub const DSGUARD_ABI_VERSION: u32 = (DSGUARD_ABI_VERSION_MAJOR << 16) | DSGUARD_ABI_VERSION_MINOR;

/// Joints of the spatial arm this interface is built for.
pub const DSGUARD_JOINTS: usize = 6;

/// Alignment (bytes) that suffices for every object's storage.
pub const DSGUARD_STORAGE_ALIGN: usize = 8;

/// The ABI version of the linked library, `(major << 16) | minor`. A caller
/// compiled against header version `DSGUARD_ABI_VERSION` should check that
/// the major halves agree and the library's minor is at least the header's.
#[no_mangle]
#[cfg_attr(feature = "no-panic", no_panic::no_panic)]
pub extern "C" fn dsguard_abi_version() -> u32 {
    DSGUARD_ABI_VERSION
}

/// Caller storage `mem` of `len` bytes as an uninitialised `T`, checked for
/// null, size and alignment.
///
/// # Safety
/// `mem`, when not null, must be valid for writes of `len` bytes, and not
/// otherwise in use for the returned lifetime.
pub(crate) unsafe fn slot<'a, T>(
    mem: *mut core::ffi::c_void,
    len: usize,
) -> Result<&'a mut core::mem::MaybeUninit<T>, DsguardStatus> {
    if mem.is_null() {
        return Err(DsguardStatus::NullPointer);
    }
    if len < core::mem::size_of::<T>() {
        return Err(DsguardStatus::StorageTooSmall);
    }
    let p = mem.cast::<core::mem::MaybeUninit<T>>();
    if !p.is_aligned() {
        return Err(DsguardStatus::StorageMisaligned);
    }
    // SAFETY: not null, large enough and aligned (checked above); the
    // caller guarantees the bytes are writable and unused; `MaybeUninit`
    // makes no claim on their contents.
    Ok(unsafe { &mut *p })
}

/// Places `value` in caller storage `mem` of `len` bytes and returns the
/// typed pointer.
///
/// # Safety
/// `mem`, when not null, must be valid for writes of `len` bytes.
pub(crate) unsafe fn place<T>(
    mem: *mut core::ffi::c_void,
    len: usize,
    value: T,
) -> Result<*mut T, DsguardStatus> {
    // SAFETY: the caller's storage.
    let s = unsafe { slot::<T>(mem, len) }?;
    Ok(core::ptr::from_mut(s.write(value)))
}

/// The common end of every `*_init`: places `value` in `mem`, writes its
/// handle to `out` and clears `detail`.
///
/// # Safety
/// As [`place`]; `out` must be valid for a write (checked for null here),
/// `detail` null or valid.
pub(crate) unsafe fn init_into<T>(
    mem: *mut core::ffi::c_void,
    len: usize,
    value: T,
    out: *mut *mut T,
    detail: *mut DsguardDetail,
) -> DsguardStatus {
    if out.is_null() {
        return DsguardStatus::NullPointer;
    }
    // SAFETY: the caller's storage and pointers.
    match unsafe { place(mem, len, value) } {
        Ok(handle) => {
            // SAFETY: `out` is not null and valid; `detail` null or valid.
            unsafe {
                out.write(handle);
                put(detail, DsguardDetail::NONE);
            }
            DsguardStatus::Ok
        }
        Err(s) => s,
    }
}

/// Writes `value` through `out` when it is not null.
///
/// # Safety
/// `out`, when not null, must be valid for writes of one `T`.
pub(crate) unsafe fn put<T>(out: *mut T, value: T) {
    if !out.is_null() {
        // SAFETY: not null; the caller guarantees validity.
        unsafe { out.write(value) };
    }
}

/// Reads `N` doubles from `p` (no alignment needed).
///
/// # Safety
/// `p`, when not null, must be valid for reads of `N` doubles.
pub(crate) unsafe fn read_array<const N: usize>(p: *const f64) -> Result<[f64; N], DsguardStatus> {
    if p.is_null() {
        return Err(DsguardStatus::NullPointer);
    }
    // SAFETY: not null; the caller guarantees N readable doubles.
    Ok(unsafe { p.cast::<[f64; N]>().read_unaligned() })
}

/// Writes `N` doubles to `p` (no alignment needed).
///
/// # Safety
/// `p` must be non-null and valid for writes of `N` doubles.
pub(crate) unsafe fn write_array<const N: usize>(p: *mut f64, v: [f64; N]) {
    // SAFETY: the caller guarantees N writable doubles.
    unsafe { p.cast::<[f64; N]>().write_unaligned(v) };
}

/// Whether every number is finite.
pub(crate) fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

#[cfg(all(target_os = "none", not(test)))]
#[panic_handler]
fn on_panic(_: &core::panic::PanicInfo) -> ! {
    // Unreachable: every exported function is proven panic-free (feature
    // `no-panic`). Should it be reached anyway, hold here for the
    // platform's watchdog.
    loop {
        core::hint::spin_loop();
    }
}

//! `dsguard_exec6_init` builds the executive in the caller's storage: it
//! runs on a thread whose whole stack (64 KiB) is smaller than the
//! executive (about 80 KB), which a by-value construction overflows.

use core::ffi::c_void;
use core::mem::MaybeUninit;
use core::ptr::null_mut;

use dsguard_capi::exec::*;
use dsguard_capi::margin::*;
use dsguard_capi::model::*;
use dsguard_capi::DsguardStatus;

mod common;

/// The stack of the set-up thread (bytes).
const STACK: usize = 64 * 1024;

#[test]
fn exec_init_fits_a_stack_smaller_than_the_executive() {
    assert!(
        dsguard_exec6_size() > STACK,
        "the test needs an executive larger than its stack"
    );
    let mut mem = vec![0u64; dsguard_exec6_size().div_ceil(8)];
    let addr = mem.as_mut_ptr() as usize;
    let len = mem.len() * 8;
    let status = std::thread::Builder::new()
        .stack_size(STACK)
        .spawn(move || {
            // the model, built in storage of its own on the heap
            let mut model_mem = vec![0u64; dsguard_model6_size().div_ceil(8)];
            let mut model = null_mut();
            let params = Box::new(common::spatial6_params());
            // SAFETY: valid pointers and storage of the stated sizes
            unsafe {
                let st = dsguard_model6_init(
                    model_mem.as_mut_ptr().cast::<c_void>(),
                    model_mem.len() * 8,
                    &*params,
                    &mut model,
                    null_mut(),
                );
                assert_eq!(st, DsguardStatus::Ok);
                let lim = common::limits6();
                let mut mp = MaybeUninit::<DsguardMarginParams>::uninit();
                let st = dsguard_margin_params_default(1.0, 0.01, mp.as_mut_ptr());
                assert_eq!(st, DsguardStatus::Ok);
                let mut cfg = MaybeUninit::<DsguardExecConfig6>::uninit();
                let mp = mp.assume_init();
                let st = dsguard_exec6_config_default(
                    10_000_000,
                    &lim,
                    &mp,
                    cfg.as_mut_ptr(),
                    null_mut(),
                );
                assert_eq!(st, DsguardStatus::Ok);
                let cfg = cfg.assume_init();
                let mut exec = null_mut();
                dsguard_exec6_init(addr as *mut c_void, len, model, &cfg, &mut exec, null_mut())
            }
        })
        .expect("thread")
        .join()
        .expect("set-up thread");
    assert_eq!(status, DsguardStatus::Ok);
    drop(mem);
}

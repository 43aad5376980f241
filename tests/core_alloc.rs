//! Zero heap allocations in the per-tick path.
//!
//! A counting `#[global_allocator]` wraps the system allocator; the test
//! runs 10^4 spatial and 10^4 planar evaluations (update + measures +
//! sigma_min + resolved rates + forward twist) and asserts that the counter
//! did not move. The counter is checked to work (a `Vec` allocation moves it)
//! so the test cannot pass vacuously. Only allocations made by the thread
//! running the loop are counted (a thread-local switch), so the test
//! harness's own threads cannot disturb the count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use dsguard::frames::{Attitude, Vec3, Vec6};
use dsguard::motion::{ee_twist, planar_ee_twist, planar_resolved_rates, resolved_rates};
use dsguard::{robots, Evaluation, PlanarEvaluation};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // `const` initialisation: reading it never allocates.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.with(Cell::get) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

// Safety: every call is forwarded unchanged to `System`, which upholds the
// `GlobalAlloc` contract; the counter has no effect on the memory returned.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // Safety: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // Safety: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // Safety: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // Safety: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn ten_thousand_evaluations_allocate_nothing() {
    // Build everything that may allocate (models, workspaces) before counting.
    let m6 = robots::spatial6().unwrap();
    let p3 = robots::planar3().unwrap();
    let mut e6 = Evaluation::<6>::new();
    let mut ep = PlanarEvaluation::new();
    let att = Attitude::from_axis_angle(&Vec3::new(0.3, -0.5, 0.8), 1.3);
    let h = Vec3::new(0.5, 0.3, 0.1);
    let twist = Vec6::new(0.01, 0.02, -0.01, 0.0, 0.01, 0.0);

    COUNTING.with(|c| c.set(true));
    // The counter works: a heap allocation is seen.
    let before = ALLOCS.load(Ordering::SeqCst);
    let v = std::hint::black_box(vec![1u8; 64]);
    assert!(ALLOCS.load(Ordering::SeqCst) > before);
    drop(v);

    let start = ALLOCS.load(Ordering::SeqCst);
    let mut acc = 0.0;
    let mut ok = 0usize;
    for i in 0..10_000 {
        let t = f64::from(i) * 1e-3;
        let q = [0.3 + t, -0.7, 1.1 - t, 0.4, -0.9 + 0.5 * t, 0.6];
        if e6.update(&m6, &q).is_ok() {
            acc += e6.measures().s;
            acc += e6.sigma_min().unwrap_or(0.0);
            if let Ok(r) = resolved_rates(&e6, &att, &h, &twist) {
                acc += r.qdot[0];
                ok += 1;
            }
            acc += ee_twist(&e6, &att, &h, &[0.1; 6]).map_or(0.0, |v| v[0]);
        }
        let qp = [0.4 + t, 1.2 - t, -0.8];
        if ep.update(&p3, &qp).is_ok() {
            acc += ep.measures().s + ep.sigma_min().unwrap_or(0.0);
            if let Ok(r) = planar_resolved_rates(&ep, 0.7 + t, 2.0, &[0.01, -0.02, 0.03]) {
                acc += r.omega0;
                ok += 1;
            }
            acc += planar_ee_twist(&ep, 0.7, 2.0, &[0.1, 0.2, 0.3])[0];
        }
    }
    let end = ALLOCS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(false));
    std::hint::black_box(acc);
    assert_eq!(end - start, 0, "allocations in the per-tick path");
    // Most ticks must have done the full work (the sweep stays off DS).
    assert!(
        ok > 19_000,
        "only {ok} of 20000 resolved-rate solves succeeded"
    );
}

//! The control step allocates nothing on the heap: a counting global allocator watches
//! every controller's `update` over a realistic sequence of measurements.
//!
//! The counter is per thread (a const-initialized thread-local `Cell`, which itself never
//! allocates): the test harness allocates on its own threads (output capture, other
//! tests), and a global counter counted those too (a flaky failure, 1 run in 2).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use rpfc_core::control::{IolEso, IolEsoParams, Pfc, PfcParams, Sdre, SdreParams};
use rpfc_core::observer::NdoParams;
use rpfc_core::{Airframe, Controller, Measurement};

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: during thread teardown the slot may be gone; such allocations are not ours
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

fn allocations_so_far() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(mut c: impl Controller) -> usize {
    let reference = |t: f64| if t < 2.0 { 15.0 } else { -10.0 };
    let before = allocations_so_far();
    let mut u = 0.0;
    for k in 0..500 {
        let t = k as f64 * 0.01;
        let m = Measurement { alpha: 10.0 * (t * 3.0).sin(), q: 5.0 * (t * 2.0).cos(), delta: u * 0.5 };
        u = c.update(t, &m, &reference);
    }
    std::hint::black_box(u);
    allocations_so_far() - before
}

#[test]
fn the_counter_sees_this_threads_allocations() {
    // the counter is not blind: one boxed value on this thread is counted
    let before = allocations_so_far();
    let b = std::hint::black_box(Box::new([1u8; 64]));
    assert!(allocations_so_far() > before);
    drop(b);
}

#[test]
fn control_steps_do_not_allocate() {
    let af = Airframe::default();
    let pfc = Pfc::new(af, PfcParams::default(), None).unwrap();
    let pfc_ndo = Pfc::new(af, PfcParams::default(), Some(NdoParams::default())).unwrap();
    assert_eq!(allocations_during(pfc), 0, "pfc allocated");
    assert_eq!(allocations_during(pfc_ndo), 0, "pfc-ndo allocated");
    let sdre = Sdre::new(af, SdreParams::default()).unwrap();
    assert_eq!(allocations_during(sdre), 0, "sdre allocated");
    let cold = Sdre::new(af, SdreParams { warm_start: false, ..SdreParams::default() }).unwrap();
    assert_eq!(allocations_during(cold), 0, "sdre (cold Riccati) allocated");
    let iol = IolEso::new(af, IolEsoParams::default()).unwrap();
    assert_eq!(allocations_during(iol), 0, "iol-eso allocated");
}

//! Allocation tests: the hot path allocates nothing once its buffers are
//! sized. One binary with a counting global allocator (per thread, since
//! the harness runs tests in parallel).

#[path = "../common/mod.rs"]
mod common;

mod control_laws_do_not_allocate;
mod kernels_do_not_allocate;
mod step_does_not_allocate;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
    static RAPIER_ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // try_with: the thread-local may be gone while a thread exits.
        // Rapier's own step allocates its solver buffers; counted apart.
        let counter = if coteleop::plant::in_rapier() {
            &RAPIER_ALLOCATIONS
        } else {
            &ALLOCATIONS
        };
        let _ = counter.try_with(|a| a.set(a.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by this thread so far, outside rapier's step.
pub fn allocations_on_this_thread() -> usize {
    ALLOCATIONS.with(Cell::get)
}

/// Allocations this thread made inside rapier's step so far.
pub fn rapier_allocations_on_this_thread() -> usize {
    RAPIER_ALLOCATIONS.with(Cell::get)
}

/// Allocations of ten calls of `f` after a first one that sizes its buffers.
pub fn allocations_in(mut f: impl FnMut()) -> usize {
    f();
    let before = allocations_on_this_thread();
    for _ in 0..10 {
        f();
    }
    allocations_on_this_thread() - before
}

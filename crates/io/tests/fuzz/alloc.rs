//! A counting global allocator: the peak number of bytes a thread holds while a reader runs.
//!
//! Counters are per thread, so tests running in parallel in the same binary do not see each
//! other's allocations; the readers are single-threaded, so a thread's count is the reader's.
//! The same file is included by tetfem-cli's scene fuzz tests (with `#[path]`), which is why
//! it depends on nothing but `std`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Wraps [`System`] and counts the bytes of the threads that asked to be measured.
pub struct Counting;

#[global_allocator]
static GLOBAL: Counting = Counting;

// `const` thread locals of `Copy` types need no lazy initialisation and no destructor, so
// touching them from inside the allocator cannot allocate or recurse.
thread_local! {
    static MEASURING: Cell<bool> = const { Cell::new(false) };
    static HELD: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

/// Adds `delta` bytes to the calling thread's count if it is being measured. Growth is
/// counted before the allocation is attempted, so a request the system refuses still shows.
fn note(delta: isize) {
    // `try_with` so that allocations during thread teardown are simply not counted.
    let _ = MEASURING.try_with(|on| {
        if on.get() {
            // Freeing memory from before the measurement does not make room below zero, so
            // the peak errs high rather than low.
            let held = (HELD.get() + delta).max(0);
            HELD.set(held);
            if held > PEAK.get() {
                PEAK.set(held);
            }
        }
    });
}

// SAFETY: every method forwards to `System` with the caller's arguments unchanged; the
// counting only touches thread-local integers.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size() as isize);
        System.alloc(layout)
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(layout.size() as isize);
        System.alloc_zeroed(layout)
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note(-(layout.size() as isize));
        System.dealloc(ptr, layout)
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // The old and the new block coexist while the data moves.
        note(new_size as isize);
        let p = System.realloc(ptr, layout, new_size);
        note(-(if p.is_null() { new_size } else { layout.size() } as isize));
        p
    }
}

/// Runs `f` and returns its result with the most bytes the calling thread held at once
/// during the call, counting from zero at its start: memory allocated before is not counted,
/// and freeing it does not lower the count. Calls do not nest.
pub fn peak_bytes<T>(f: impl FnOnce() -> T) -> (T, usize) {
    struct Stop;
    impl Drop for Stop {
        fn drop(&mut self) {
            MEASURING.with(|m| m.set(false));
        }
    }
    HELD.with(|h| h.set(0));
    PEAK.with(|p| p.set(0));
    MEASURING.with(|m| m.set(true));
    let stop = Stop;
    let value = f();
    drop(stop);
    (value, PEAK.with(Cell::get) as usize)
}

//! A global allocator that counts each thread's heap allocations, so the daemon can report
//! how many its control thread made per cycle. The `suspd` binary installs it; in a process
//! that does not, [`thread_allocations`] reads `None`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

thread_local! {
    // Const-initialised and without a destructor: safe to touch from inside the allocator.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

static INSTALLED: AtomicBool = AtomicBool::new(false);

/// The system allocator, counting allocations and reallocations per thread.
#[derive(Debug)]
pub struct CountingAllocator;

impl CountingAllocator {
    fn count() {
        INSTALLED.store(true, Ordering::Relaxed);
        // try_with: a thread being torn down has no counter left; it is not counted.
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
    }
}

// SAFETY: forwards every call to the system allocator unchanged; counting touches only a
// thread-local Cell, which never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::count();
        // SAFETY: the caller's layout contract is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::count();
        // SAFETY: as alloc.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr came from this allocator, that is from System, with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::count();
        // SAFETY: as dealloc, and the caller's new_size contract is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Heap allocations the calling thread has made so far, or `None` when the counting
/// allocator is not this process's global allocator.
pub fn thread_allocations() -> Option<u64> {
    // Any allocation through the counter marks it installed, and every process has made
    // some before it asks; reading does not allocate, so two reads bracket a stretch exactly.
    INSTALLED
        .load(Ordering::Relaxed)
        .then(|| ALLOCATIONS.with(Cell::get))
}

//! What every fuzz target shares: an allocator that makes "more than 512 MiB" a finding.
//!
//! The targets are built without a sanitizer (`cargo fuzz build -s none`: no `-Z` flag, so the
//! stable toolchain builds them), and without one libFuzzer's `-malloc_limit_mb` has no hook
//! into the allocator: a huge `Vec::with_capacity` that is never touched costs no resident
//! memory, and `-rss_limit_mb` would not see it. This allocator aborts, and libFuzzer keeps the
//! input as a crash, when one request or the live total of Rust allocations passes
//! [`LIMIT_BYTES`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};

/// 512 MiB: the `-rss_limit_mb=512` of the runs, for allocations.
pub const LIMIT_BYTES: usize = 512 << 20;

/// The system allocator, counting.
pub struct Limited;

static LIVE: AtomicUsize = AtomicUsize::new(0);

#[global_allocator]
static GLOBAL: Limited = Limited;

fn over(size: usize) -> ! {
    // No formatting: it would allocate. The digits are written by hand.
    let mut digits = [0u8; 20];
    let mut n = size;
    let mut i = digits.len();
    loop {
        i -= 1;
        digits[i] = b'0' + (n % 10) as u8;
        n /= 10;
        if n == 0 {
            break;
        }
    }
    let mut err = std::io::stderr();
    let _ = err.write_all(b"==ggflow-fuzz== allocation over the 512 MiB limit: ");
    let _ = err.write_all(&digits[i..]);
    let _ = err.write_all(b" bytes requested\n");
    std::process::abort();
}

fn account(size: usize) {
    let live = LIVE.fetch_add(size, Ordering::Relaxed).saturating_add(size);
    if size > LIMIT_BYTES || live > LIMIT_BYTES {
        over(size);
    }
}

unsafe impl GlobalAlloc for Limited {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        account(layout.size());
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        account(layout.size());
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if new_size > layout.size() {
            account(new_size - layout.size());
        } else {
            LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
        }
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Input bytes as text, the way the file readers take them (`read_to_string`: UTF-8 or an
/// error before the parser runs).
pub fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

/// Formats an error as the user would see it (the `Display` code runs too).
pub fn shown(e: impl std::fmt::Display) -> usize {
    e.to_string().len()
}

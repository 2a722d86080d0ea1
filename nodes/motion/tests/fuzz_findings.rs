//! Inputs found with the fuzz targets (`bash fuzz/run.sh bvh`; docs/reliability.md,
//! "Fuzzing"), each minimised, with what the reader must do with it now.
//!
//! This test binary counts its allocations (its own global allocator), so "no unbounded
//! allocation" is checked, not only "no panic".

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use ggflow_motion::Bvh;

/// The largest single allocation since the last [`largest_since`] call.
static LARGEST: AtomicUsize = AtomicUsize::new(0);

struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Runs `f` and returns its result with the largest allocation it made. (The tests of this
/// file run one at a time: see `serial`.)
fn largest_during<T>(f: impl FnOnce() -> T) -> (T, usize) {
    LARGEST.store(0, Ordering::Relaxed);
    let out = f();
    (out, LARGEST.load(Ordering::Relaxed))
}

static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

#[test]
fn a_bvh_declaring_a_hundred_million_frames_reserves_no_memory_for_them() {
    let _one = serial();
    // Found by the `bvh` target: 86 bytes made the reader reserve 2 GiB (the frames × channels
    // it declares, capped at 2^28 values) before it found the frames missing.
    let text = "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n}\n\
                MOTION\nFrames: 100000000\nFrame Time: 0.04\n1 2 3\n";
    let (result, largest) = largest_during(|| Bvh::parse(text, "huge.bvh"));
    let e = result.expect_err("the frames are missing").to_string();
    assert!(e.contains("huge.bvh") && e.contains("100000000"), "{e}");
    assert!(largest < 64 << 10, "largest allocation {largest} bytes for {} bytes of text", text.len());
}

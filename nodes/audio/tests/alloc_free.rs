//! The steady-state hot paths (`read_mono`, `Resampler::process` into a reserved `Vec`)
//! must not allocate. Counted with a per-thread counting global allocator.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::*;
use ggflow_audio::{PcmFormat, PcmReader, Resampler, WavReader};

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        System.realloc(p, l, n)
    }
}

#[global_allocator]
static A: Counting = Counting;

fn allocs() -> usize {
    ALLOCS.with(|c| c.get())
}

#[test]
fn hot_loops_do_not_allocate() {
    let d = tempfile::tempdir().unwrap();
    let v: Vec<i32> = (0..200_000).map(|i| (i * 7919) % 1_000_000 - 500_000).collect();
    let f = riff(&[(b"fmt ", fmt16(1, 2, 44100, 24)), (b"data", i24s(&v))]);
    let p = write(&d, "s24.wav", &f);
    let mut r = WavReader::open(&p).unwrap();
    let mut rs = Resampler::new(44100, 16000).unwrap();
    let mut block = vec![0.0f32; 3000];
    let mut out = Vec::with_capacity(100_000);
    let before = allocs();
    let mut total = 0;
    loop {
        let n = r.read_mono(&mut block).unwrap();
        if n == 0 {
            break;
        }
        total += n;
        rs.process(&block[..n], &mut out).unwrap();
    }
    rs.flush(&mut out).unwrap();
    assert_eq!(allocs() - before, 0, "allocations in the decode/resample loop");
    assert_eq!(total, 100_000);
    assert_eq!(out.len(), 36281); // round(100000 * 16000 / 44100)

    let bytes: Vec<u8> = (0..10_000u32).flat_map(|i| (i as f32 / 10_000.0).to_le_bytes()).collect();
    let mut pr = PcmReader::new(&bytes[..], PcmFormat::F32Le, 16000, 1).unwrap();
    let before = allocs();
    while pr.read_mono(&mut block).unwrap() > 0 {}
    assert_eq!(allocs() - before, 0, "allocations in the PCM loop");

    // The counter does see allocations.
    let before = allocs();
    let v = std::hint::black_box(vec![1u8; 10]);
    assert!(allocs() > before && v.len() == 10);
}

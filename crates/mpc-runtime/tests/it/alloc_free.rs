//! Proves that parsing and evaluating allocate nothing: a counting global allocator records
//! allocations made by this test's thread while the runtime runs.
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCS.with(|c| c.get())
}

#[test]
fn parse_and_evaluate_do_not_allocate() {
    let with_tree = crate::common::encode(&crate::common::sample_controller(true));
    let without = crate::common::encode(&crate::common::sample_controller(false));
    let v2_tree = crate::common::encode2(&crate::common::sample_v2(2, true));
    let v2_plain = crate::common::encode2(&crate::common::sample_v2(1, false));
    let points: Vec<[f64; 2]> = (0..200)
        .map(|i| {
            let s = i as f64 * 0.37;
            [3.0 * s.sin(), 3.0 * (1.3 * s).cos()]
        })
        .collect();
    // Sanity check of the counter itself.
    let before = allocations();
    let v = vec![1u8; 3];
    assert!(allocations() > before);
    drop(v);

    let before = allocations();
    let mut inside = 0;
    let mut outside = 0;
    for bytes in [&with_tree, &without] {
        let t = mpc_runtime::Table::parse(bytes).unwrap();
        let mut u = [0.0; 2];
        for (i, z) in points.iter().enumerate() {
            let w = [(i % 3) as f64, 1.0, 0.5];
            let s = w[0] + w[1] + w[2];
            let theta = [w[0] / s, w[1] / s, w[2] / s];
            match t.evaluate(z, &theta, &mut u) {
                Ok(_) => inside += 1,
                Err(_) => outside += 1,
            }
            let _ = t.evaluate_with_fallback(z, &theta, &mut u);
            let _ = t.locate(z);
            let _ = t.locate_sequential(z);
        }
        let _ = Table::parse(&bytes[..bytes.len() - 1]);
    }
    // Version 2: piece location, every partition, the tail sections.
    for bytes in [&v2_tree, &v2_plain] {
        let t = mpc_runtime::Table::parse(bytes).unwrap();
        let mut u = [0.0; 2];
        for (i, z) in points.iter().enumerate() {
            let w = [(i % 3) as f64, 1.0 + (i % 5) as f64 * 0.1, 0.5];
            let s = w[0] + w[1] + w[2];
            let theta = [w[0] / s, w[1] / s, w[2] / s];
            match t.evaluate(z, &theta, &mut u) {
                Ok(_) => inside += 1,
                Err(_) => outside += 1,
            }
            let _ = t.evaluate_with_fallback(z, &theta, &mut u);
            let _ = t.locate_piece(&theta);
            let p = t.partition(i % t.piece_count()).unwrap();
            let _ = p.locate(z);
            let _ = p.locate_sequential(z);
        }
        let _ = (t.signature(), t.approximation(1));
        let _ = Table::parse(&bytes[..bytes.len() - 1]);
    }
    let after = allocations();
    assert_eq!(after - before, 0, "runtime allocated");
    assert!(inside > 0 && outside > 0, "{inside} {outside}");
}

use mpc_runtime::Table;

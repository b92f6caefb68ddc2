//! The writer-produced table checked in for the firmware example (regenerated and compared by
//! mpc-compile's `golden_firmware_table_is_reproduced` test, which also checks it against the
//! direct formula). Here: it parses, has a tree that agrees with the sequential search, and
//! every truncation and single-bit flip of it is rejected.

use mpc_runtime::Table;

static TABLE: &[u8] = include_bytes!("../../examples/firmware/src/table.bin");

#[test]
fn golden_table_parses_and_evaluates() {
    let t = Table::parse(TABLE).unwrap();
    let d = t.dims();
    assert_eq!((d.nz, d.nu, d.ntheta, d.degree, d.regions), (2, 1, 2, 1, 8));
    assert!(t.has_values());
    let s = t.tree_stats().unwrap();
    assert!(s.nodes > 1 && s.depth >= 1);
    let mut u = [0.0];
    let e = t.evaluate(&[0.25, -0.5], &[0.3, 0.7], &mut u).unwrap();
    // Value printed by the writer-side golden test (direct formula, agreement 1e-12).
    assert_eq!(e.region, 7);
    assert!((u[0] - (-0.3468382410272124)).abs() < 1e-12, "{}", u[0]);
}

#[test]
fn golden_tree_agrees_with_sequential_on_a_grid() {
    let t = Table::parse(TABLE).unwrap();
    let n = 301;
    let (mut inside, mut outside) = (0, 0);
    for i in 0..n {
        for j in 0..n {
            let z = [
                -1.2 + 2.4 * i as f64 / (n - 1) as f64,
                -1.2 + 2.4 * j as f64 / (n - 1) as f64,
            ];
            let a = t.locate(&z);
            assert_eq!(a, t.locate_sequential(&z), "{z:?}");
            if a.is_ok() {
                inside += 1;
            } else {
                outside += 1;
            }
        }
    }
    assert!(inside > 0 && outside > 0);
}

#[test]
fn golden_table_corruptions_are_rejected() {
    for len in 0..TABLE.len() {
        assert!(Table::parse(&TABLE[..len]).is_err());
    }
    let mut b = TABLE.to_vec();
    for byte in 0..b.len() {
        for bit in 0..8 {
            b[byte] ^= 1 << bit;
            assert!(Table::parse(&b).is_err(), "byte {byte} bit {bit}");
            b[byte] ^= 1 << bit;
        }
    }
}

//! The stage bounds of a version-3 table (flag bit 4, after the certificate words): read back
//! as written; every truncation, single-bit flip and, with the checksum re-fixed, every bad
//! count, length, NaN, negative bound and inconsistent total refused with its own error; and
//! random corruption of the section and the header never panics.
use crate::common::{encode2, fix_checksum, sample_v2, section_range, Ctl2};
use mpc_runtime::format::{self, off2, sec2};
use mpc_runtime::{Table, TableError};
use proptest::prelude::*;

/// Five pieces, three stages; stage 2's largest bound is piece 3's, stage 1's piece 0's.
fn bounds() -> Vec<Vec<f64>> {
    vec![
        vec![0.25, 0.01, 0.0],
        vec![0.125, 0.02, 0.5],
        vec![0.0, 0.0, 0.0],
        vec![0.2, 0.75, 1e-9],
        vec![0.1, 0.3, 0.4],
    ]
}

fn ctl(stage_bounds: Vec<Vec<f64>>) -> Ctl2 {
    Ctl2 {
        stage_bounds: Some(stage_bounds),
        ..sample_v2(2, true)
    }
}

fn valid() -> Vec<u8> {
    encode2(&ctl(bounds()))
}

/// Byte offset of the stage bounds (after 5 pieces × 8 certificate words).
fn block(b: &[u8]) -> usize {
    section_range(b, sec2::approximation(5).unwrap()).start + 5 * 8 * 8
}

fn patched(at: usize, v: &[u8]) -> Vec<u8> {
    let mut b = valid();
    b[at..at + v.len()].copy_from_slice(v);
    fix_checksum(&mut b);
    b
}

fn err(b: &[u8]) -> TableError {
    Table::parse(b).unwrap_err()
}

fn f64b(v: f64) -> [u8; 8] {
    v.to_le_bytes()
}

#[test]
fn the_bounds_and_their_total_are_read_back() {
    let b = valid();
    let t = Table::parse(&b).unwrap();
    assert_eq!(t.format_version(), format::FORMAT_VERSION_3);
    assert_eq!(t.stage_count(), 3);
    for (p, want) in bounds().iter().enumerate() {
        let s = t.stage_bounds(p).unwrap();
        assert_eq!(s.stages(), 3);
        assert_eq!(s.iter().collect::<Vec<f64>>(), *want, "piece {p}");
        for (j, &e) in want.iter().enumerate() {
            assert_eq!(s.bound(j + 1), Some(e));
        }
        assert_eq!((s.bound(0), s.bound(4)), (None, None));
        // Σ_j max_P e_{j,P}: 0.25 + 0.75 + 0.5.
        assert_eq!(s.total(), 1.5);
    }
    assert!(t.stage_bounds(5).is_none() && t.stage_bounds(usize::MAX).is_none());
    // The approximation words before them are unchanged.
    let a = t.approximation(4).unwrap();
    assert_eq!((a.tolerance_abs, a.bound_abs), (1e-3, 4e-4));
    // A table without the flag has none, with a zero stage count.
    let plain = encode2(&sample_v2(2, true));
    let t = Table::parse(&plain).unwrap();
    assert_eq!(t.stage_count(), 0);
    assert!(t.stage_bounds(0).is_none());
    // A table with stage bounds and no approximation words: the section is the bounds alone.
    let alone = encode2(&Ctl2 {
        approximation: None,
        ..ctl(bounds())
    });
    let t = Table::parse(&alone).unwrap();
    assert!(t.approximation(0).is_none());
    assert_eq!(t.stage_bounds(1).unwrap().bound(3), Some(0.5));
    assert_eq!(
        section_range(&alone, sec2::approximation(5).unwrap()).len(),
        format::stage_bounds_len(5, 3).unwrap()
    );
}

#[test]
fn every_truncation_and_bit_flip_is_rejected() {
    let mut b = valid();
    for len in 0..b.len() {
        assert!(Table::parse(&b[..len]).is_err(), "truncated to {len}");
    }
    // Every flip in the header and in the certificate section (the rest is the sample table's,
    // flipped in corruption_v2).
    let certificate = section_range(&b, sec2::approximation(5).unwrap());
    for byte in (0..off2::DIRECTORY).chain(certificate) {
        for bit in 0..8 {
            b[byte] ^= 1 << bit;
            assert!(Table::parse(&b).is_err(), "flip at byte {byte} bit {bit}");
            b[byte] ^= 1 << bit;
        }
    }
}

#[test]
fn bad_stage_bounds_are_named() {
    let b = valid();
    let at = block(&b);
    // A bound (piece 1, stage 2) NaN, infinite, negative.
    let e = |p: usize, j: usize| at + 8 * (3 * p + j - 1);
    assert_eq!(
        err(&patched(e(1, 2), &f64b(f64::NAN))),
        TableError::NonFinite {
            section: sec2::STAGE_BOUNDS_NAME,
            index: 4
        }
    );
    assert_eq!(
        err(&patched(e(1, 2), &f64b(f64::INFINITY))),
        TableError::NonFinite {
            section: sec2::STAGE_BOUNDS_NAME,
            index: 4
        }
    );
    assert_eq!(
        err(&patched(e(1, 2), &f64b(-1e-12))),
        TableError::BadStageBound { piece: 1, stage: 2 }
    );
    assert_eq!(
        err(&patched(e(4, 3), &f64b(-0.5))),
        TableError::BadStageBound { piece: 4, stage: 3 }
    );
    // A smaller bound than the stage's largest changes nothing of the total …
    assert!(Table::parse(&patched(e(1, 2), &f64b(0.0))).is_ok());
    // … the largest lowered (or raised) makes the stored total wrong.
    assert_eq!(
        err(&patched(e(3, 2), &f64b(0.5))),
        TableError::BadStageTotal {
            stored: 1.5,
            sum: 1.25
        }
    );
    assert_eq!(
        err(&patched(e(2, 1), &f64b(1.0))),
        TableError::BadStageTotal {
            stored: 1.5,
            sum: 2.25
        }
    );
    // The total itself: NaN, negative, off by more than the round-off, within it.
    let total = e(4, 3) + 8;
    assert_eq!(
        err(&patched(total, &f64b(f64::NAN))),
        TableError::NonFinite {
            section: sec2::STAGE_BOUNDS_NAME,
            index: 15
        }
    );
    assert_eq!(
        err(&patched(total, &f64b(-1.5))),
        TableError::BadStageTotal {
            stored: -1.5,
            sum: 1.5
        }
    );
    assert_eq!(
        err(&patched(total, &f64b(1.5 + 1e-12))),
        TableError::BadStageTotal {
            stored: 1.5 + 1e-12,
            sum: 1.5
        }
    );
    let next = f64::from_bits(1.5f64.to_bits() + 1);
    assert!(Table::parse(&patched(total, &f64b(next))).is_ok());

    // The stage count: zero or too many with the flag, non-zero without it, or one that does
    // not match the section's length.
    let count = |v: u32| patched(off2::STAGES, &v.to_le_bytes());
    assert_eq!(err(&count(0)), TableError::BadStageCount { found: 0 });
    let over = format::MAX_STAGES as u32 + 1;
    assert_eq!(err(&count(over)), TableError::BadStageCount { found: over });
    assert_eq!(
        err(&count(u32::MAX)),
        TableError::BadStageCount { found: u32::MAX }
    );
    let wrong_length = TableError::BadSection {
        section: sec2::APPROXIMATION_NAME,
    };
    assert_eq!(err(&count(2)), wrong_length);
    assert_eq!(err(&count(4)), wrong_length);
    let mut no_flag = valid();
    let flags = u32::from_le_bytes(no_flag[off2::FLAGS..off2::FLAGS + 4].try_into().unwrap());
    let cleared = flags & !format::FLAG_STAGE_BOUNDS;
    no_flag[off2::FLAGS..off2::FLAGS + 4].copy_from_slice(&cleared.to_le_bytes());
    fix_checksum(&mut no_flag);
    assert_eq!(err(&no_flag), TableError::BadStageCount { found: 3 });
    no_flag[off2::STAGES..off2::STAGES + 4].copy_from_slice(&0u32.to_le_bytes());
    fix_checksum(&mut no_flag);
    assert_eq!(err(&no_flag), wrong_length);
    // A version-2 table has no stage bounds: the flag is unknown there, the word must be 0.
    let mut v2 = valid();
    v2[off2::VERSION..off2::VERSION + 4].copy_from_slice(&format::FORMAT_VERSION_2.to_le_bytes());
    fix_checksum(&mut v2);
    assert!(matches!(err(&v2), TableError::BadFlags { .. }));
    let mut v2 = encode2(&sample_v2(2, true));
    v2[off2::STAGES] = 1;
    fix_checksum(&mut v2);
    assert_eq!(err(&v2), TableError::BadStageCount { found: 1 });
    // The reserved bytes after the stage count are still checked.
    assert_eq!(
        err(&patched(off2::RESERVED, &[1])),
        TableError::NonZeroReserved {
            offset: off2::RESERVED
        }
    );
}

#[test]
fn the_errors_say_what_is_wrong() {
    let text = |e: TableError| e.to_string();
    assert_eq!(
        text(TableError::BadStageBound { piece: 2, stage: 1 }),
        "piece 2: negative bound of stage 1"
    );
    assert!(text(TableError::BadStageCount { found: 0 }).contains("1 ..= 64"));
    let t = text(TableError::BadStageTotal {
        stored: 1.0,
        sum: 2.0,
    });
    assert!(t.contains("1e0") && t.contains("2e0"), "{t}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Random stage bounds written and read back exactly, with their total.
    #[test]
    fn random_bounds_round_trip(
        stages in 1usize..=8,
        raw in prop::collection::vec(0.0f64..1e3, 40),
    ) {
        let b: Vec<Vec<f64>> = (0..5).map(|p| raw[p * 8..p * 8 + stages].to_vec()).collect();
        let bytes = encode2(&ctl(b.clone()));
        let t = Table::parse(&bytes).unwrap();
        let total: f64 = (0..stages)
            .map(|j| b.iter().map(|p| p[j]).fold(0.0f64, f64::max))
            .sum();
        for (p, want) in b.iter().enumerate() {
            let s = t.stage_bounds(p).unwrap();
            prop_assert_eq!(&s.iter().collect::<Vec<f64>>(), want);
            prop_assert_eq!(s.total(), total);
        }
    }

    /// Re-checksummed corruption of the stage bounds or of the header: never a panic; an
    /// accepted table reads back bounds that are finite and ≥ 0 with a consistent total.
    #[test]
    fn refixed_corruption_never_panics(
        header in any::<bool>(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
    ) {
        let mut b = valid();
        let at = block(&b);
        let range = if header {
            off2::PIECES..off2::DIRECTORY
        } else {
            at..at + format::stage_bounds_len(5, 3).unwrap()
        };
        for (i, v) in &edits {
            b[range.start + i.index(range.len())] = *v;
        }
        fix_checksum(&mut b);
        if let Ok(t) = Table::parse(&b) {
            for p in 0..t.piece_count() + 1 {
                if let Some(s) = t.stage_bounds(p) {
                    prop_assert!(s.iter().all(|e| e.is_finite() && e >= 0.0));
                    prop_assert!(s.total().is_finite() && s.total() >= 0.0);
                    prop_assert_eq!(s.stages(), t.stage_count());
                    let _ = s.bound(usize::MAX);
                }
            }
        }
    }
}

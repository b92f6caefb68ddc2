//! Hostile version-2 input: every truncation and single-bit flip is rejected; with the
//! checksum re-fixed, corruption of the piece records, geometry, per-piece sections and tail
//! sections reaches the structural checks, which return `Err` or a table that evaluates safely.
use crate::common::{encode2, fix_checksum, sample_v2, section_range};
use mpc_runtime::format::{off2, sec2};
use mpc_runtime::{EvalError, Table, TableError};
use proptest::prelude::*;

fn valid() -> Vec<u8> {
    encode2(&sample_v2(2, true))
}

/// Every entry point on every piece; results must be consistent with the table.
fn exercise(t: &Table<'_>) {
    let d = t.dims();
    let z = vec![0.1; d.nz];
    let mut u = vec![0.0; d.nu];
    for w in [
        [1.0, 1.0, 1.0],
        [1.0, 0.0, 0.0],
        [0.6, 0.1, 0.3],
        [0.45, 0.1, 0.45],
    ] {
        let theta: Vec<f64> = (0..d.ntheta)
            .map(|i| w.get(i).copied().unwrap_or(0.0))
            .collect();
        let s: f64 = theta.iter().sum();
        let theta: Vec<f64> = theta.iter().map(|x| x / s).collect();
        for fallback in [false, true] {
            let r = if fallback {
                t.evaluate_with_fallback(&z, &theta, &mut u)
            } else {
                t.evaluate(&z, &theta, &mut u)
            };
            if let Ok(e) = r {
                let p = t.partition(e.piece).expect("piece in range");
                assert!(e.region < p.region_count() && e.law < p.law_count());
                assert!(u.iter().all(|v| v.is_finite()));
            }
        }
        if let Ok(loc) = t.locate_piece(&theta) {
            assert!(loc.piece < t.piece_count());
        }
    }
    for p in 0..t.piece_count() {
        let p = t.partition(p).expect("every piece");
        for k in 0..p.vertex_count() {
            assert!(p.vertex(k).is_some() && p.left_inverse_row(k).is_some());
        }
        for m in 0..p.monomial_count() {
            assert!(p.monomial(m).is_some());
        }
        let _ = p.locate(&z);
        let _ = p.locate_sequential(&z);
        let _ = p.least_violated(&z);
        for r in 0..p.region_count() {
            let _ = p.region(r).expect("region").value_at(&z);
        }
        for l in 0..p.law_count() {
            assert!(p.law(l).is_some());
        }
        for n in 0..p.tree_stats().map_or(0, |s| s.nodes) {
            assert!(p.tree_node(n).is_some());
        }
        let _ = t.approximation(p.index());
    }
    let _ = t.signature();
}

#[test]
fn every_truncation_is_rejected() {
    let b = valid();
    for len in 0..b.len() {
        assert!(Table::parse(&b[..len]).is_err(), "truncated to {len}");
    }
    let mut longer = b.clone();
    longer.push(0);
    assert!(Table::parse(&longer).is_err());
    exercise(&Table::parse(&b).unwrap());
}

#[test]
fn every_single_bit_flip_is_rejected() {
    let mut b = valid();
    for byte in 0..b.len() {
        for bit in 0..8 {
            b[byte] ^= 1 << bit;
            assert!(Table::parse(&b).is_err(), "flip at byte {byte} bit {bit}");
            b[byte] ^= 1 << bit;
        }
    }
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

#[test]
fn structural_errors_are_named() {
    let b = valid();
    let u32b = |v: u32| v.to_le_bytes();
    let f64b = |v: f64| v.to_le_bytes();
    assert!(matches!(
        err(&patched(off2::PIECES, &u32b(0))),
        TableError::BadDimension {
            field: "pieces",
            ..
        }
    ));
    assert!(matches!(
        err(&patched(off2::PIECES, &u32b(4097))),
        TableError::TooLarge {
            field: "pieces",
            ..
        }
    ));
    assert!(matches!(
        err(&patched(off2::PIECES, &u32b(4))),
        TableError::BadHeaderLength { .. }
    ));
    assert!(matches!(
        err(&patched(off2::SECTION_COUNT, &u32b(60))),
        TableError::BadSectionCount { found: 60 }
    ));
    assert_eq!(
        err(&patched(off2::SCHEDULING_TOLERANCE, &f64b(2e-3))),
        TableError::BadSchedulingTolerance
    );
    assert_eq!(
        err(&patched(off2::SCHEDULING_TOLERANCE, &f64b(-1e-9))),
        TableError::BadSchedulingTolerance
    );
    // 0 refuses points of the pieces themselves (the round-off of λ = L θ).
    assert_eq!(
        err(&patched(off2::SCHEDULING_TOLERANCE, &f64b(0.0))),
        TableError::BadSchedulingTolerance
    );
    assert_eq!(
        err(&patched(off2::REGION_TOLERANCE, &f64b(f64::NAN))),
        TableError::BadTolerance
    );
    assert_eq!(
        err(&patched(off2::FLAGS, &u32b(8 | 7))),
        TableError::BadFlags { found: 15 }
    );
    assert_eq!(
        err(&patched(off2::RESERVED + 5, &[1])),
        TableError::NonZeroReserved { offset: 117 }
    );
    // Dropping the signature flag changes the expected signature length.
    assert_eq!(
        err(&patched(off2::FLAGS, &u32b(3))),
        TableError::BadSection {
            section: "signature"
        }
    );
    assert!(matches!(
        err(&patched(off2::NTHETA, &u32b(33))),
        TableError::TooLarge {
            field: "ntheta",
            ..
        }
    ));

    // Piece records (section 2): piece 1 at 40 bytes.
    let rec = section_range(&b, sec2::PIECE_RECORDS).start;
    let rec1 = rec + 40;
    assert_eq!(
        err(&patched(rec1, &u32b(4))),
        TableError::BadPiece {
            piece: 1,
            field: "vertices"
        }
    );
    assert_eq!(
        err(&patched(rec1, &u32b(0))),
        TableError::BadPiece {
            piece: 1,
            field: "vertices"
        }
    );
    assert_eq!(
        err(&patched(rec1 + 4, &u32b(5))),
        TableError::BadPiece {
            piece: 1,
            field: "monomials"
        }
    );
    assert!(matches!(
        err(&patched(rec1 + 4, &u32b(2000))),
        TableError::TooLarge {
            field: "monomials",
            ..
        }
    ));
    assert_eq!(
        err(&patched(rec1 + 8, &u32b(0))),
        TableError::BadPiece {
            piece: 1,
            field: "regions"
        }
    );
    assert_eq!(
        err(&patched(rec1 + 12, &u32b(0))),
        TableError::BadPiece {
            piece: 1,
            field: "laws"
        }
    );
    assert!(matches!(
        err(&patched(rec1 + 32, &u32b(65))),
        TableError::TooLarge {
            field: "tree_depth",
            ..
        }
    ));
    assert_eq!(
        err(&patched(rec1 + 36, &u32b(1))),
        TableError::BadPiece {
            piece: 1,
            field: "reserved"
        }
    );
    // A region count that does not match the sections.
    assert!(matches!(
        err(&patched(rec1 + 8, &u32b(4))),
        TableError::BadSection {
            section: "row offsets"
        }
    ));

    // Geometry (section 3): rows of 6 f64; piece 0 has rows 0..3, piece 1 rows 3..6.
    let g = section_range(&b, sec2::PIECE_GEOMETRY).start;
    let row = 6 * 8;
    assert_eq!(
        err(&patched(g + 3 * row, &f64b(-1e-6))),
        TableError::BadVertex {
            piece: 1,
            vertex: 0
        }
    );
    assert_eq!(
        err(&patched(g + 4 * row + 8, &f64b(1.0 + 1e-6))),
        TableError::BadVertex {
            piece: 1,
            vertex: 1
        }
    );
    assert_eq!(
        err(&patched(g + 3 * row + 3 * 8, &f64b(0.5))),
        TableError::NotLeftInverse { piece: 1 }
    );
    assert_eq!(
        err(&patched(g + row + 8, &f64b(f64::INFINITY))),
        TableError::NonFinite {
            section: "piece geometry",
            index: 7
        }
    );

    // Per-piece sections (piece 2: an edge, 2 vertices, 3 monomials of degree 2).
    let mono2 = section_range(&b, sec2::piece_section(2, sec2::MONOMIALS).unwrap()).start;
    assert_eq!(
        err(&patched(mono2 + 8, &[2, 0, 0, 0, 0, 0, 0, 0])),
        TableError::DuplicateMonomial { index: 1 }
    );
    assert_eq!(
        err(&patched(mono2 + 8, &u32b(3))),
        TableError::BadMonomial { index: 1 }
    );
    let law2 = section_range(&b, sec2::piece_section(2, sec2::REGION_LAW).unwrap()).start;
    assert_eq!(
        err(&patched(law2 + 4, &u32b(3))),
        TableError::BadLawIndex { region: 1 }
    );
    let h3 = section_range(&b, sec2::piece_section(3, sec2::H).unwrap()).start;
    assert_eq!(
        err(&patched(h3 + 16, &f64b(f64::NAN))),
        TableError::NonFinite {
            section: "H",
            index: 2
        }
    );
    let nodes4 = section_range(&b, sec2::piece_section(4, sec2::TREE_NODES).unwrap()).start;
    assert_eq!(
        err(&patched(nodes4 + 12, &u32b(0))),
        TableError::BadTreeNode { node: 0 }
    );
    let leaves4 = section_range(&b, sec2::piece_section(4, sec2::TREE_LEAVES).unwrap());
    assert!(matches!(
        err(&patched(leaves4.start, &u32b(9))),
        TableError::BadTreeLeaf { .. }
    ));

    // Tail sections.
    let ap = section_range(&b, sec2::approximation(5).unwrap()).start;
    assert_eq!(
        err(&patched(ap + 4 * 32 + 16, &f64b(-1e-3))),
        TableError::BadApproximation { piece: 4 }
    );
    assert_eq!(
        err(&patched(ap + 8, &f64b(f64::NAN))),
        TableError::NonFinite {
            section: "approximation",
            index: 1
        }
    );
    let sig = section_range(&b, sec2::signature(5).unwrap()).start;
    assert_eq!(err(&patched(sig, &u32b(2))), TableError::BadSignature);
    assert_eq!(err(&patched(sig + 4, &u32b(1))), TableError::BadSignature);
    // The key and signature bytes themselves are not checked (verification is for tools).
    assert!(Table::parse(&patched(sig + 50, &[0])).is_ok());

    // Directory: an offset moved, and non-zero padding (piece 0 region law: 5 u32).
    let mut moved = b.clone();
    let i = sec2::piece_section(1, sec2::K).unwrap();
    let d = off2::DIRECTORY + 16 * i;
    let o = section_range(&b, i).start as u64 + 8;
    moved[d..d + 8].copy_from_slice(&o.to_le_bytes());
    fix_checksum(&mut moved);
    assert_eq!(err(&moved), TableError::BadSection { section: "k" });
    let law0 = section_range(&b, sec2::piece_section(0, sec2::REGION_LAW).unwrap()).end;
    assert!(matches!(
        err(&patched(law0, &[1])),
        TableError::NonZeroPadding { .. }
    ));
    // Trailing bytes with a consistent declared length.
    let mut long = b.clone();
    long.extend_from_slice(&[0; 8]);
    let l = long.len() as u64;
    long[off2::FILE_LEN..off2::FILE_LEN + 8].copy_from_slice(&l.to_le_bytes());
    fix_checksum(&mut long);
    assert_eq!(err(&long), TableError::TrailingBytes { expected: b.len() });
}

#[test]
fn theta_is_renormalised_before_the_piece_rule() {
    // θ slightly off the simplex (within THETA_TOL) is clamped first, so it is in piece 0 …
    let b = valid();
    let theta = [0.5 + 5e-8, 0.5 + 5e-8, -1e-7];
    let t = Table::parse(&b).unwrap();
    let mut u = [0.0; 2];
    assert!(
        matches!(
            t.evaluate(&[0.1, 0.1], &theta, &mut u),
            Ok(e) if e.piece == 0
        ),
        "θ is renormalised onto the simplex first"
    );
    // … while a point off every piece by about 0.05 is refused with its distance.
    let off = [0.45, 0.1, 0.45];
    let e = t.evaluate(&[0.1, 0.1], &off, &mut u).unwrap_err();
    let EvalError::ThetaOffSchedulingSet { distance } = e else {
        panic!("{e:?}")
    };
    assert!(distance > 1e-3);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Re-checksummed corruption of one section (any of the directory: records, geometry,
    /// per-piece sections, approximation, signature, header): never a panic; an accepted
    /// table evaluates consistently.
    #[test]
    fn refixed_section_corruption_never_panics(
        section in 0usize..sec2::section_count(5).unwrap() + 1,
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        float_edit in any::<bool>(),
    ) {
        let mut b = valid();
        let range = if section == sec2::section_count(5).unwrap() {
            off2::PIECES..off2::DIRECTORY
        } else {
            section_range(&b, section)
        };
        prop_assume!(!range.is_empty());
        for (i, v) in &edits {
            let at = range.start + i.index(range.len());
            if float_edit && range.len() >= 8 {
                // Small numeric perturbations keep floats plausible, reaching the geometry
                // and left-inverse checks rather than only the finiteness check.
                let at = range.start + (i.index(range.len()) / 8) * 8;
                let x = f64::from_le_bytes(b[at..at + 8].try_into().unwrap());
                let y = x + (f64::from(*v) - 128.0) * 1e-10;
                b[at..at + 8].copy_from_slice(&y.to_le_bytes());
            } else {
                b[at] = *v;
            }
        }
        fix_checksum(&mut b);
        if let Ok(t) = Table::parse(&b) {
            exercise(&t);
        }
    }

    #[test]
    fn random_multi_bit_flips_are_rejected(
        flips in prop::collection::vec((any::<prop::sample::Index>(), 0u8..8), 1..16)
    ) {
        let orig = valid();
        let mut b = orig.clone();
        for (i, bit) in &flips {
            b[i.index(orig.len())] ^= 1 << bit;
        }
        if b != orig {
            prop_assert!(Table::parse(&b).is_err());
        }
    }

    #[test]
    fn random_body_never_panics(cut in 0usize..8000, body in prop::collection::vec(any::<u8>(), 0..3000)) {
        let mut b = valid();
        let cut = cut.min(b.len());
        b.truncate(cut);
        b.extend_from_slice(&body);
        if let Ok(t) = Table::parse(&b) {
            exercise(&t);
        }
    }
}

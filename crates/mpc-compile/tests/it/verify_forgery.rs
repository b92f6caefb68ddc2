//! `verify` takes its truth from the spec: tables that lie about themselves (a forged
//! approximation section, permuted piece vertices, permuted monomials, reordered pieces)
//! are refused, however valid their layout.

use crate::common::bytes;
use mpc_runtime::format::sec2;

use mpc_compile::dp::{compile, CompileOptions, Silent};
use mpc_compile::spec::Problem;
use mpc_compile::table::{
    read_back_scheduled, write_scheduled_table_tail, ApproximationRecord, ScheduledController,
    TailSections, WriteOptions,
};
use mpc_compile::verify::verify;

fn spec(name: &str) -> Problem {
    Problem::from_toml_str(&crate::common::spec_text(name), name).unwrap()
}

fn stored(name: &str) -> ScheduledController {
    let bytes = std::fs::read(crate::common::table_path(name)).unwrap();
    read_back_scheduled(&bytes).unwrap()
}

fn write(c: &ScheduledController, approximation: Option<&[ApproximationRecord]>) -> Vec<u8> {
    let tail = TailSections {
        approximation,
        ..TailSections::default()
    };
    write_scheduled_table_tail(c, &WriteOptions::default(), &tail).unwrap()
}

/// Every law of every piece replaced by the constant input `u`.
fn constant_laws(c: &mut ScheduledController, u: f64) {
    for piece in &mut c.pieces {
        for law in &mut piece.controller.laws {
            law.f.iter_mut().for_each(|x| *x = 0.0);
            // Σ_α λ^α = 1 for d = 1 (the λ sum to 1): every g_α = u gives u.
            law.g.iter_mut().for_each(|x| *x = u);
        }
    }
}

fn forged_bound(
    pieces: usize,
    tolerance_abs: f64,
    tolerance_rel: f64,
    bound: f64,
) -> Vec<ApproximationRecord> {
    (0..pieces)
        .map(|_| ApproximationRecord {
            tolerance_abs,
            tolerance_rel,
            bound_abs: bound,
            bound_rel: bound,
        })
        .collect()
}

#[test]
fn the_stored_tables_pass() {
    for name in ["besselmann_lpv", "ur5_aux16_fast_case2"] {
        let problem = spec(&format!("{name}.toml"));
        let bytes = std::fs::read(crate::common::table_path(&format!("{name}.bin"))).unwrap();
        let rep = verify(&problem, &bytes, 50, 1).unwrap();
        assert!(rep.passed && rep.structure.is_empty(), "{name}: {rep:?}");
    }
}

#[test]
fn an_approximation_section_on_an_exact_spec_is_refused() {
    let problem = spec("besselmann_lpv.toml");
    let mut c = stored("besselmann_lpv.bin");
    constant_laws(&mut c, 0.15);
    // Without the section, the wrong laws fail on their cost.
    let plain = verify(&problem, &write(&c, None), 200, 3).unwrap();
    assert!(!plain.passed && plain.structure.is_empty(), "{plain:?}");
    // With a section claiming 1e308, the table must not be excused.
    let forged = write(&c, Some(&forged_bound(1, 1e308, 1e308, 1e308)));
    let rep = verify(&problem, &forged, 200, 3).unwrap();
    assert!(!rep.passed, "{rep:?}");
    assert!(
        rep.structure
            .iter()
            .any(|l| l.contains("no [approximation]")),
        "{:?}",
        rep.structure
    );
}

#[test]
fn an_approximate_table_is_held_to_the_spec_tolerance() {
    let text = format!(
        "{}\n[approximation]\ntolerance_abs = 0.05\ntolerance_rel = 0.01\n",
        crate::common::spec_text("besselmann_lpv.toml")
    );
    let problem = Problem::from_toml_str(&text, "approx.toml").unwrap();
    let compiled = compile(&problem, &CompileOptions::default(), &Silent).unwrap();
    let honest = write(&compiled.controller, Some(&compiled.approximation));
    let rep = verify(&problem, &honest, 200, 5).unwrap();
    assert!(rep.passed, "{rep:?}");

    // A bound beyond the spec's tolerance: refused before any sample.
    let loose = forged_bound(1, 0.05, 0.01, 1e308);
    let rep = verify(&problem, &write(&compiled.controller, Some(&loose)), 200, 5).unwrap();
    assert!(
        !rep.passed && rep.structure.iter().any(|l| l.contains("exceeds")),
        "{rep:?}"
    );

    // Tolerances that are not the spec's.
    let other = forged_bound(1, 1.0, 0.01, 0.05);
    let rep = verify(&problem, &write(&compiled.controller, Some(&other)), 200, 5).unwrap();
    assert!(
        !rep.passed
            && rep
                .structure
                .iter()
                .any(|l| l.contains("records tolerances")),
        "{rep:?}"
    );

    // Honest section, wrong laws: the spec's tolerance does not cover them.
    let mut c = compiled.controller.clone();
    constant_laws(&mut c, 0.15);
    let rep = verify(&problem, &write(&c, Some(&compiled.approximation)), 200, 5).unwrap();
    assert!(!rep.passed && rep.structure.is_empty(), "{rep:?}");
    assert!(rep.max_value_gap > 1e-3, "{rep:?}");
}

/// The stored table with piece `p`'s geometry rows `i` and `j` ([v_k, L_k], 2·nθ f64 each)
/// swapped, CRC re-fixed: the layout stays valid, λ is permuted.
fn with_vertices_swapped(name: &str, p: usize, i: usize, j: usize) -> Vec<u8> {
    let mut bytes = std::fs::read(crate::common::table_path(name)).unwrap();
    let t = mpc_runtime::Table::parse(&bytes).unwrap();
    let row = 2 * t.dims().ntheta * 8;
    let before: usize = (0..p).map(|q| t.partition(q).unwrap().vertex_count()).sum();
    let (geometry, _) = bytes::section(&bytes, sec2::PIECE_GEOMETRY);
    let at = geometry + before * row;
    bytes::swap_blocks(&mut bytes, at + i * row, at + j * row, row);
    bytes::fix_crc(&mut bytes);
    bytes
}

#[test]
fn swapped_piece_vertices_are_refused() {
    let problem = spec("ur5_aux16_fast_case2.toml");
    let forged = with_vertices_swapped("ur5_aux16_fast_case2.bin", 1, 0, 1);
    let t = mpc_runtime::Table::parse(&forged).expect("the forgery parses");
    // The runtime applies a different input at most θ of the piece.
    let original = std::fs::read(crate::common::table_path("ur5_aux16_fast_case2.bin")).unwrap();
    let o = mpc_runtime::Table::parse(&original).unwrap();
    let theta = [0.0, 0.8, 0.2, 0.0, 0.0, 0.0];
    let (mut u1, mut u2) = ([0.0], [0.0]);
    let z = [0.01, 0.0];
    o.evaluate(&z, &theta, &mut u1).unwrap();
    t.evaluate(&z, &theta, &mut u2).unwrap();
    assert_ne!(
        u1, u2,
        "the forgery must change the law for the test to mean anything"
    );
    let rep = verify(&problem, &forged, 100, 2).unwrap();
    assert!(!rep.passed, "{rep:?}");
    assert!(
        rep.structure
            .iter()
            .any(|l| l.contains("piece 1: vertex 0")),
        "{:?}",
        rep.structure
    );
}

#[test]
fn swapped_monomials_are_refused() {
    let problem = spec("ur5_aux16_fast_case2.toml");
    let mut bytes = std::fs::read(crate::common::table_path("ur5_aux16_fast_case2.bin")).unwrap();
    // Piece 2 is an edge (n_P = 2), d = 1: monomials [1,0] and [0,1], 8 bytes each.
    let (m, len) = bytes::section(&bytes, sec2::piece_section(2, sec2::MONOMIALS).unwrap());
    assert_eq!(len, 16);
    bytes::swap_blocks(&mut bytes, m, m + 8, 8);
    bytes::fix_crc(&mut bytes);
    mpc_runtime::Table::parse(&bytes).expect("the forgery parses");
    let rep = verify(&problem, &bytes, 100, 2).unwrap();
    assert!(!rep.passed, "{rep:?}");
    assert!(
        rep.structure
            .iter()
            .any(|l| l.contains("piece 2: monomial 0")),
        "{:?}",
        rep.structure
    );
}

#[test]
fn reordered_pieces_are_refused() {
    let problem = spec("ur5_aux16_fast_case2.toml");
    let mut bytes = std::fs::read(crate::common::table_path("ur5_aux16_fast_case2.bin")).unwrap();
    // The geometry of pieces 0 and 4 (two vertices each) exchanged, partitions in place.
    let row = 2 * 6 * 8;
    let (geometry, _) = bytes::section(&bytes, sec2::PIECE_GEOMETRY);
    bytes::swap_blocks(&mut bytes, geometry, geometry + 8 * row, 2 * row);
    bytes::fix_crc(&mut bytes);
    mpc_runtime::Table::parse(&bytes).expect("the forgery parses");
    let rep = verify(&problem, &bytes, 100, 2).unwrap();
    assert!(!rep.passed && !rep.structure.is_empty(), "{rep:?}");
}

/// The largest ball in a region `h ẑ <= k` (nz = 2), by the radius each row allows at the
/// region's vertex average: only to order regions by size.
fn region_size(r: &mpc_compile::table::Region) -> f64 {
    let rows = r.k.len();
    let norms: Vec<f64> = (0..rows)
        .map(|i| (r.h[2 * i].powi(2) + r.h[2 * i + 1].powi(2)).sqrt())
        .collect();
    let g = mpc_compile::geometry::HPolytope::new(
        (0..rows)
            .map(|i| vec![r.h[2 * i] / norms[i], r.h[2 * i + 1] / norms[i]])
            .collect(),
        (0..rows).map(|i| r.k[i] / norms[i]).collect(),
    );
    g.chebyshev_ball().map_or(0.0, |(_, radius)| radius)
}

#[test]
fn a_law_changed_in_a_region_no_sample_reaches_is_found() {
    let problem = spec("besselmann_lpv.toml");
    let mut c = stored("besselmann_lpv.bin");
    // The smallest region gets the law of the largest one (a valid layout, values kept).
    let regions = &c.pieces[0].controller.regions;
    let by_size =
        |a: &usize, b: &usize| region_size(&regions[*a]).total_cmp(&region_size(&regions[*b]));
    let small = (0..regions.len()).min_by(by_size).unwrap();
    let large = (0..regions.len()).max_by(by_size).unwrap();
    let law = regions[large].law;
    assert_ne!(regions[small].law, law);
    c.pieces[0].controller.regions[small].law = law;
    let forged = write(&c, None);
    // One sample: the region check alone must find it.
    let rep = verify(&problem, &forged, 1, 1).unwrap();
    assert!(!rep.passed, "{rep:?}");
    assert_eq!(rep.region_failure_count, 1, "{rep:?}");
    assert!(
        rep.region_failures[0].contains(&format!("piece 0 region {small} ")),
        "{rep:?}"
    );
    // The original passes the same check.
    let original = std::fs::read(crate::common::table_path("besselmann_lpv.bin")).unwrap();
    let rep = verify(&problem, &original, 1, 1).unwrap();
    assert!(rep.passed && rep.regions_checked == 55, "{rep:?}");
}

#[test]
fn rebuild_accepts_only_the_compiled_table() {
    use mpc_compile::verify::rebuild_mismatches;
    let text = format!(
        "{}\n[approximation]\ntolerance_abs = 0.05\ntolerance_rel = 0.01\n",
        crate::common::spec_text("besselmann_lpv.toml")
    );
    let problem = Problem::from_toml_str(&text, "approx.toml").unwrap();
    let compiled = compile(&problem, &CompileOptions::default(), &Silent).unwrap();
    let honest = write(&compiled.controller, Some(&compiled.approximation));
    assert_eq!(
        rebuild_mismatches(&problem, &honest).unwrap(),
        Vec::<String>::new()
    );
    // Another law in one region: a table that may still meet the tolerance, not the
    // compiled one.
    let mut c = compiled.controller.clone();
    let laws = c.pieces[0].controller.laws.len();
    let region = &mut c.pieces[0].controller.regions[6];
    region.law = (region.law + 1) % laws;
    let other = rebuild_mismatches(&problem, &write(&c, Some(&compiled.approximation))).unwrap();
    assert_eq!(
        other,
        vec!["piece 0 region 6: rows, law or value differ".to_string()]
    );
    // A bound other than the compiled one.
    let mut records = compiled.approximation.clone();
    records[0].bound_abs = 0.04;
    let bound = rebuild_mismatches(&problem, &write(&compiled.controller, Some(&records))).unwrap();
    assert!(
        bound.len() == 1 && bound[0].contains("approximation section"),
        "{bound:?}"
    );
    // The stored exact tables are what their specs compile to.
    for name in ["besselmann_lpv", "ur5_aux16_fast_case2"] {
        let problem = spec(&format!("{name}.toml"));
        let bytes = std::fs::read(crate::common::table_path(&format!("{name}.bin"))).unwrap();
        assert_eq!(
            rebuild_mismatches(&problem, &bytes).unwrap(),
            Vec::<String>::new(),
            "{name}"
        );
    }
}

#[test]
fn rebuild_holds_an_f32_table_to_the_rounding_certificate_of_its_build() {
    use mpc_compile::verify::rebuild_mismatches;
    // verify alone cannot know the law before rounding, so its own certificate is looser than
    // the build's and the spec's limit is held against the table's claim; a rebuild computes
    // the build's certificate, and a claim other than that one is a difference.
    let name = "besselmann_lpv_f32";
    let problem = spec(&format!("{name}.toml"));
    let genuine = std::fs::read(crate::common::table_path(&format!("{name}.bin"))).unwrap();
    assert_eq!(
        rebuild_mismatches(&problem, &genuine).unwrap(),
        Vec::<String>::new()
    );
    let table = mpc_runtime::Table::parse(&genuine).unwrap();
    let claims: Vec<mpc_compile::table::RoundingRecord> = (0..table.piece_count())
        .map(|p| {
            let mut r = mpc_compile::table::RoundingRecord::from(table.rounding(p).unwrap());
            r.violation *= 0.5;
            r
        })
        .collect();
    let tail = TailSections {
        precision: mpc_runtime::Precision::F32,
        rounding: Some(&claims),
        ..TailSections::default()
    };
    let bytes = write_scheduled_table_tail(
        &stored(&format!("{name}.bin")),
        &WriteOptions::default(),
        &tail,
    )
    .unwrap();
    let found = rebuild_mismatches(&problem, &bytes).unwrap();
    assert!(
        !found.is_empty() && found.iter().all(|m| m.contains("rounding section")),
        "{found:?}"
    );
}

/// An `f32` table is held to the rounding bounds `verify` recomputes from the spec and the
/// stored numbers, not to the table's own rounding section: a law moved by far more than
/// its rounding, in a table whose section claims bounds of 1e9, is refused.
#[test]
fn an_f32_table_is_held_to_the_recomputed_rounding_certificate() {
    let name = "besselmann_lpv_f32";
    let problem = spec(&format!("{name}.toml"));
    let genuine = std::fs::read(crate::common::table_path(&format!("{name}.bin"))).unwrap();
    let rep = verify(&problem, &genuine, 200, 3).unwrap();
    assert!(rep.passed, "{rep:?}");
    let r = rep
        .rounding
        .as_ref()
        .expect("an f32 table has a rounding check");
    assert!(
        r.certified.violation > 0.0 && r.certified.violation <= r.limit,
        "{r:?}"
    );

    let mut forged = stored(&format!("{name}.bin"));
    for piece in &mut forged.pieces {
        for law in &mut piece.controller.laws {
            // 50 times the certified input bound (1.8e-4), as an f32 number.
            law.g
                .iter_mut()
                .for_each(|x| *x = f64::from((*x + 1e-2) as f32));
        }
    }
    let claims = vec![
        mpc_compile::table::RoundingRecord {
            input: 1e9,
            violation: 1e-3,
            cost_excess: 1e9,
            zhat: 1e9,
        };
        forged.pieces.len()
    ];
    let tail = TailSections {
        precision: mpc_runtime::Precision::F32,
        rounding: Some(&claims),
        ..TailSections::default()
    };
    let bytes = write_scheduled_table_tail(&forged, &WriteOptions::default(), &tail).unwrap();
    let rep = verify(&problem, &bytes, 200, 3).unwrap();
    assert!(!rep.passed, "the moved law passed: {rep:?}");
    let r = rep.rounding.as_ref().unwrap();
    assert_eq!(r.claimed.input, 1e9);
    assert!(r.certified.input < 1e-3, "{r:?}");
    // The saturated regions' moved inputs leave U: measured at the region centres too.
    assert!(r.measured_violation > r.certified.violation, "{r:?}");
}

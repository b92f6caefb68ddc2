//! Scheduling pieces end to end: spec → per-piece dynamic program → format version 3 →
//! runtime, checked against the per-piece implicit first-stage LP.

use mpc_compile::dp::{compile, CompileOptions, Silent};
use mpc_compile::spec::Problem;
use mpc_compile::table::write_scheduled_table;
use mpc_compile::verify::verify;
use mpc_runtime::{EvalError, Table};

use crate::common::{expected_tree_locate, spec_text, table_path};

/// `text` with a `[scheduling]` table appended.
fn with_scheduling(text: &str, table: &str) -> String {
    format!("{text}\n[scheduling]\n{table}\n")
}

/// The lpv6 spec cut down to the vertices `keep` (edited as TOML, independently of the
/// compiler's own restriction), horizon `n`.
fn lpv6_vertices(keep: &[usize], n: usize) -> String {
    let mut v: toml::Table = spec_text("lpv6_np0.toml").parse().expect("toml");
    let system = v["system"].as_table_mut().unwrap();
    for key in ["A", "B"] {
        let all = system[key].as_array().unwrap().clone();
        system[key] = toml::Value::Array(keep.iter().map(|&j| all[j].clone()).collect());
    }
    v["problem"].as_table_mut().unwrap()["horizon"] = toml::Value::Integer(n as i64);
    toml::to_string(&v).unwrap()
}

fn build(text: &str) -> (Problem, Vec<u8>, mpc_compile::dp::Compiled) {
    let problem = Problem::from_toml_str(text, "test.toml").unwrap_or_else(|e| panic!("{e}"));
    let compiled = compile(&problem, &CompileOptions::default(), &Silent).expect("compile");
    let bytes = write_scheduled_table(&compiled.controller).expect("write");
    (problem, bytes, compiled)
}

#[test]
fn the_whole_simplex_declared_is_the_table_without_scheduling() {
    let text = spec_text("besselmann_lpv.toml");
    let (plain, plain_bytes, _) = build(&text);
    let (declared, declared_bytes, _) = build(&with_scheduling(&text, "pieces = [[1, 0]]"));
    assert_eq!(plain.canonical_hash(), declared.canonical_hash());
    assert_eq!(plain_bytes, declared_bytes);
    assert_eq!(Table::parse(&plain_bytes).unwrap().format_version(), 3);
    // The stored table is that table too.
    let stored = std::fs::read(table_path("besselmann_lpv.bin")).unwrap();
    assert_eq!(stored, plain_bytes);
}

/// `split` without `pieces` subdivides the whole simplex: the same problem, hash and bytes
/// as `pieces` naming every vertex, and not the problem without `[scheduling]`.
#[test]
fn split_without_pieces_subdivides_the_whole_simplex() {
    let text = spec_text("besselmann_lpv.toml");
    let (implicit, implicit_bytes, _) = build(&with_scheduling(&text, "split = 2"));
    let (listed, listed_bytes, _) = build(&with_scheduling(&text, "pieces = [[0, 1]]\nsplit = 2"));
    assert_eq!(implicit.scheduling, listed.scheduling);
    assert_eq!(implicit.scheduling.faces, vec![vec![0, 1]]);
    assert_eq!(implicit.scheduling.pieces.len(), 2);
    assert_eq!(implicit.canonical_hash(), listed.canonical_hash());
    assert_eq!(implicit_bytes, listed_bytes);
    let (plain, _, _) = build(&text);
    assert_ne!(implicit.canonical_hash(), plain.canonical_hash());
    // An empty [scheduling] table is the whole simplex with split 1: no scheduling at all.
    let (empty, empty_bytes, _) = build(&with_scheduling(&text, ""));
    assert_eq!(empty.canonical_hash(), plain.canonical_hash());
    assert_eq!(
        empty_bytes,
        std::fs::read(table_path("besselmann_lpv.bin")).unwrap()
    );
    // Three vertices, split 3: 9 pieces of the triangle.
    let base = lpv6_vertices(&[0, 2, 5], 1);
    let p = Problem::from_toml_str(&with_scheduling(&base, "split = 3"), "t.toml").unwrap();
    assert_eq!(p.scheduling.faces, vec![vec![0, 1, 2]]);
    assert_eq!(p.scheduling.pieces.len(), 9);
}

#[test]
fn one_edge_of_six_vertices_is_the_two_vertex_problem() {
    // Vertices 1 and 3 of the 6-vertex system, N = 2: once as the only piece of the
    // 6-vertex spec, once as a 2-vertex spec written out.
    let six = with_scheduling(&lpv6_vertices(&[0, 1, 2, 3, 4, 5], 2), "pieces = [[3, 1]]");
    let two = lpv6_vertices(&[1, 3], 2);
    let (_, six_bytes, six_c) = build(&six);
    let (_, _, two_c) = build(&two);
    assert_eq!(Table::parse(&six_bytes).unwrap().format_version(), 3);
    let piece = &six_c.controller.pieces[0];
    assert_eq!(six_c.controller.pieces.len(), 1);
    let mut expected = two_c.controller.pieces[0].controller.clone();
    expected.spec_hash = piece.controller.spec_hash;
    assert_eq!(piece.controller, expected, "the partitions differ");
}

/// The table against the per-piece implicit first-stage LP at random (z, θ ∈ S), and
/// θ on the boundary between pieces.
fn check_pieced(text: &str, pieces: usize, samples: usize) -> Vec<u8> {
    let (problem, bytes, compiled) = build(text);
    assert_eq!(compiled.controller.pieces.len(), pieces);
    let report = verify(&problem, &bytes, samples, 5).expect("verify");
    assert!(report.feasible > samples / 10, "{report:?}");
    assert!(report.passed, "{report:?}");
    bytes
}

#[test]
fn split_besselmann_matches_the_implicit_lp() {
    let text = spec_text("besselmann_lpv.toml");
    for (k, pieces) in [(2, 2), (4, 4)] {
        check_pieced(
            &with_scheduling(&text, &format!("pieces = [[0, 1]]\nsplit = {k}")),
            pieces,
            1000,
        );
    }
}

#[test]
fn edges_and_a_vertex_of_a_triangle_match_the_implicit_lp() {
    let base = lpv6_vertices(&[0, 2, 5], 2);
    check_pieced(
        &with_scheduling(&base, "pieces = [[0, 1], [1, 2]]"),
        2,
        1000,
    );
    let bytes = check_pieced(&with_scheduling(&base, "pieces = [[0, 1], [2]]"), 2, 1000);
    let table = Table::parse(&bytes).unwrap();
    // θ on the missing edge is outside S: an error, u unchanged.
    let mut u = [7.0];
    let err = table
        .evaluate(&[0.5, -0.5], &[0.0, 0.5, 0.5], &mut u)
        .unwrap_err();
    assert!(
        matches!(err, EvalError::ThetaOffSchedulingSet { .. }),
        "{err:?}"
    );
    assert_eq!(u, [7.0]);
    // The vertex piece: λ = (1), any θ = e_2.
    let loc = table.locate_piece(&[0.0, 0.0, 1.0]).unwrap();
    assert_eq!(loc.piece, 1);
}

#[test]
fn a_shared_vertex_goes_to_the_first_piece_and_its_law_is_optimal_there() {
    let base = lpv6_vertices(&[0, 2, 5], 2);
    let text = with_scheduling(&base, "pieces = [[0, 1], [1, 2]]");
    let (problem, bytes, compiled) = build(&text);
    let table = Table::parse(&bytes).unwrap();
    // θ = e_1 is in both pieces: the first piece wins, with λ = (0, 1).
    let theta = [0.0, 1.0, 0.0];
    let loc = table.locate_piece(&theta).unwrap();
    assert_eq!(loc.piece, 0);
    assert_eq!(&loc.lambda[..2], &[0.0, 1.0]);
    // Both pieces' first-stage LPs at e_1 are the same LP up to the vertex penalty of
    // the other vertex: evaluate both partitions at ẑ and compare with the piece's LP.
    let mut checked = 0;
    for z in [[0.5, -0.5], [1.0, 2.0], [-2.0, 1.0], [3.0, -3.0]] {
        let mut u = [0.0];
        let Ok(ev) = table.evaluate(&z, &theta, &mut u) else {
            continue;
        };
        assert_eq!(ev.piece, 0);
        checked += 1;
        let mut zhat = [0.0; 2];
        table.compute_zhat(&z, &theta, &mut zhat).unwrap();
        for (p, piece) in compiled.pieces.iter().enumerate() {
            let lp = &piece.first_stage.mplp;
            let rhs: Vec<f64> =
                lp.w.iter()
                    .zip(&lp.s)
                    .map(|(w, s)| w + s.iter().zip(&zhat).map(|(a, b)| a * b).sum::<f64>())
                    .collect();
            let implicit = mpc_compile::lp::reference::solve_lp(&lp.c, &lp.g, &rhs, &[], &[]);
            let partition = table.partition(p).unwrap();
            let region = partition.locate(&zhat).expect("ẑ in the piece's partition");
            let stored = partition.region(region).unwrap().value_at(&zhat).unwrap();
            match implicit {
                mpc_compile::lp::reference::LpOutcome::Optimal { value, .. } => {
                    assert!(
                        (stored - value).abs() <= 1e-7 * (1.0 + value.abs()),
                        "piece {p}: {stored} vs {value}"
                    );
                }
                other => panic!("piece {p}: the LP at a point of the table is {other:?}"),
            }
        }
    }
    assert!(checked >= 2, "too few feasible states");
    let _ = problem;
}

#[test]
fn the_tree_and_the_sequential_search_agree_on_every_piece() {
    let base = lpv6_vertices(&[0, 2, 5], 2);
    let (_, bytes, _) = build(&with_scheduling(&base, "pieces = [[0, 1, 2]]\nsplit = 2"));
    let table = Table::parse(&bytes).unwrap();
    assert_eq!(table.piece_count(), 4);
    let mut found = 0;
    for p in 0..table.piece_count() {
        let part = table.partition(p).unwrap();
        assert!(part.tree_stats().is_some());
        for i in 0..400 {
            let zhat = [
                -6.0 + 12.0 * ((i * 37 % 400) as f64 / 400.0),
                -6.0 + 12.0 * ((i * 91 % 400) as f64 / 400.0),
            ];
            // The same region; outside, the least violation over the tree leaf's candidates.
            let a = part.locate(&zhat);
            assert_eq!(
                a,
                expected_tree_locate(&part, &zhat),
                "piece {p} at {zhat:?}"
            );
            found += usize::from(a.is_ok());
        }
    }
    assert!(found > 100);
}

#[test]
fn builds_do_not_depend_on_the_thread_count() {
    let base = lpv6_vertices(&[0, 2, 5], 2);
    let text = with_scheduling(&base, "pieces = [[0, 1], [1, 2], [0, 2]]");
    let (_, bytes, _) = build(&text);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (_, again, _) = one.install(|| build(&text));
    assert_eq!(bytes, again);
}

#[test]
fn bad_scheduling_tables_name_line_field_and_reason() {
    use mpc_compile::spec::SpecErrorKind;
    let base = lpv6_vertices(&[0, 2, 5], 2);
    let cases: &[(&str, SpecErrorKind, &str, &str)] = &[
        (
            "pieces = [[0, 3]]",
            SpecErrorKind::Value,
            "scheduling.pieces[0][1]",
            "vertex index 3 out of range",
        ),
        (
            "pieces = [[1, 1]]",
            SpecErrorKind::Value,
            "scheduling.pieces[0][1]",
            "repeated",
        ),
        (
            "pieces = [[0, 1], []]",
            SpecErrorKind::Dimension,
            "scheduling.pieces[1]",
            "at least one index",
        ),
        (
            "pieces = []",
            SpecErrorKind::Dimension,
            "scheduling.pieces",
            "at least one list",
        ),
        (
            "pieces = [[0, 1, 2], [1, 2]]",
            SpecErrorKind::Value,
            "scheduling.pieces[1]",
            "contained in",
        ),
        (
            "pieces = [[0, 1], [1, 0]]",
            SpecErrorKind::Value,
            "scheduling.pieces[1]",
            "contained in",
        ),
        (
            "pieces = [[0, 1]]\nsplit = 0",
            SpecErrorKind::Value,
            "scheduling.split",
            ">= 1",
        ),
        (
            "pieces = [[0, 1, 2]]\nsplit = 65",
            SpecErrorKind::Value,
            "scheduling.split",
            "more than 4096 pieces",
        ),
        (
            "pieces = [[-1]]",
            SpecErrorKind::Value,
            "scheduling.pieces[0][0]",
            "non-negative integer",
        ),
        (
            "pieces = [[0.5]]",
            SpecErrorKind::Schema,
            "scheduling.pieces[0][0]",
            "an integer",
        ),
        (
            "pieces = [[0]]\nsplits = 2",
            SpecErrorKind::Schema,
            "scheduling.splits",
            "unknown key",
        ),
    ];
    let scheduling_line = base.lines().count() + 2;
    for (table, kind, path, fragment) in cases {
        let text = with_scheduling(&base, table);
        let err = Problem::from_toml_str(&text, "bad.toml").expect_err(table);
        assert_eq!(
            (err.kind, err.path.as_str()),
            (*kind, *path),
            "{table}: {err}"
        );
        assert!(err.to_string().contains(fragment), "{table}: {err}");
        let line = err.line().expect("a line");
        assert!(
            line >= scheduling_line,
            "{table}: line {line} before [scheduling]: {err}"
        );
        assert!(err.to_string().starts_with("bad.toml:"), "{err}");
    }
}

//! An approximate first stage is never larger than the exact one: per scheduling piece the
//! build explores the exact first-stage mpLP with the approximation's region count as its
//! budget and keeps it when it has no more regions (bound 0, the report says "exact"), the
//! approximation otherwise. The Hénon spec of benches/specs (14 exact regions, 19
//! approximate) and Besselmann's example (55 exact, 40 approximate at (1 %, 0.01)) are the
//! two cases.

use std::path::{Path, PathBuf};

use mpc_compile::dp::{
    backward_pass, compile, CompileOptions, Compiled, FirstStageKind, PieceApproximation, Silent,
};
use mpc_compile::mplp::{solve, MplpOptions};
use mpc_compile::spec::Problem;
use mpc_compile::table::check::{check_table, CheckOptions};
use mpc_compile::table::{write_scheduled_table_tail, TailSections, WriteOptions};
use mpc_compile::tolerances::CERTIFY_ACCEPT;
use mpc_compile::verify::verify;
use mpc_runtime::Table;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{run, scratch, spec_text};

/// `crates/mpc-compile/benches/specs/NAME`.
fn bench_spec_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("benches/specs")
        .join(name)
}

fn bench_spec(name: &str) -> String {
    std::fs::read_to_string(bench_spec_path(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn parse(text: &str) -> Problem {
    Problem::from_toml_str(text, "spec.toml").unwrap_or_else(|e| panic!("{e}"))
}

fn certified(problem: &Problem) -> Compiled {
    let options = CompileOptions {
        certify: true,
        ..CompileOptions::default()
    };
    let compiled = compile(problem, &options, &Silent).unwrap_or_else(|e| panic!("{e}"));
    let cert = compiled.report.first_stage_certificate.as_ref().unwrap();
    assert!(cert.passed(CERTIFY_ACCEPT), "{cert:?}");
    compiled
}

fn bytes_of(compiled: &Compiled) -> Vec<u8> {
    let tail = TailSections {
        approximation: (!compiled.approximation.is_empty()).then_some(&compiled.approximation[..]),
        ..TailSections::default()
    };
    write_scheduled_table_tail(&compiled.controller, &WriteOptions::default(), &tail).unwrap()
}

/// Regions of the exact first-stage mpLP of every piece, solved here on its own (one part,
/// as the build explores it for the comparison).
fn exact_first_stage_regions(problem: &Problem) -> Vec<usize> {
    let pass = backward_pass(problem, &CompileOptions::default(), &Silent).unwrap();
    let options = MplpOptions {
        parallel_min_rows: usize::MAX,
        ..MplpOptions::default()
    };
    pass.pieces
        .iter()
        .map(|first| solve(&first.mplp, &options).unwrap().regions.len())
        .collect()
}

/// The rule, piece by piece: exact kept exactly when its count is at most the
/// approximation's (a tie keeps the exact one), and the report, the table's regions and its
/// approximation section say which.
fn check_choice(compiled: &Compiled, exact: &[usize]) {
    assert_eq!(compiled.report.approximation.len(), exact.len());
    for (p, (a, &n)) in compiled.report.approximation.iter().zip(exact).enumerate() {
        let PieceApproximation { choice, report } = a;
        let regions = compiled.controller.pieces[p].controller.regions.len();
        let record = &compiled.approximation[p];
        if n <= choice.approximate_regions {
            assert_eq!(
                choice.first_stage,
                FirstStageKind::Exact,
                "piece {p}: {a:?}"
            );
            assert_eq!(choice.exact_regions, Some(n), "piece {p}");
            assert_eq!((report.regions, regions), (n, n), "piece {p}");
            assert_eq!(
                (record.bound_abs, record.bound_rel),
                (0.0, 0.0),
                "piece {p}"
            );
            assert_eq!(
                (report.bound_abs, report.bound_rel),
                (0.0, 0.0),
                "piece {p}"
            );
        } else {
            assert_eq!(
                choice.first_stage,
                FirstStageKind::Approximate,
                "piece {p}: {a:?}"
            );
            assert_eq!(choice.exact_regions, None, "piece {p}");
            assert_eq!(report.regions, choice.approximate_regions, "piece {p}");
            assert_eq!(regions, choice.approximate_regions, "piece {p}");
            assert!(
                record.bound_abs > 0.0 || record.bound_rel > 0.0,
                "piece {p}"
            );
        }
        assert!(choice.exact_error.is_none(), "piece {p}: {a:?}");
        // The spec's tolerances stay the section's words either way.
        assert_eq!(
            (record.tolerance_abs, record.tolerance_rel),
            (0.01, 0.01),
            "piece {p}"
        );
    }
}

/// The stored value at (z, θ) and the input applied there, None outside every region.
fn evaluate(t: &Table<'_>, z: &[f64], theta: &[f64]) -> Option<(f64, Vec<f64>)> {
    let mut u = vec![0.0; t.dims().nu];
    let e = t.evaluate(z, theta, &mut u).ok()?;
    let mut zhat = vec![0.0; t.dims().nz];
    t.compute_zhat(z, theta, &mut zhat).ok()?;
    let value = t.partition(e.piece)?.region(e.region)?.value_at(&zhat)?;
    Some((value, u))
}

#[test]
fn the_henon_build_keeps_the_exact_first_stage_where_it_is_smaller() {
    let exact_problem = parse(&bench_spec("henon_lpv.toml"));
    let problem = parse(&bench_spec("henon_lpv_approx.toml"));
    let exact = certified(&exact_problem);
    let approx = certified(&problem);
    let n = exact.controller.region_count();
    assert_eq!(exact_first_stage_regions(&problem), vec![n]);
    check_choice(&approx, &[n]);
    let choice = &approx.report.approximation[0].choice;
    assert_eq!(choice.first_stage, FirstStageKind::Exact);
    // The approximation was the larger (the case this spec documents: 14 against 19).
    assert!(choice.approximate_regions > n, "{choice:?}");

    // The exact table's partition, laws and values (only the spec hash differs).
    let mut kept = approx.controller.pieces[0].controller.clone();
    kept.spec_hash = exact.controller.pieces[0].controller.spec_hash;
    assert_eq!(kept, exact.controller.pieces[0].controller);

    let (exact_bytes, approx_bytes) = (bytes_of(&exact), bytes_of(&approx));
    let (te, ta) = (
        Table::parse(&exact_bytes).unwrap(),
        Table::parse(&approx_bytes).unwrap(),
    );
    let section = ta.approximation(0).expect("an approximation section");
    assert_eq!((section.bound_abs, section.bound_rel), (0.0, 0.0));
    assert_eq!((section.tolerance_abs, section.tolerance_rel), (0.01, 0.01));
    // The exact table's law and value at random states, bit for bit.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut held = 0;
    for _ in 0..2000 {
        let z = [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
        let l: f64 = rng.random_range(0.0..1.0);
        let theta = [l, 1.0 - l];
        let (e, a) = (evaluate(&te, &z, &theta), evaluate(&ta, &z, &theta));
        assert_eq!(e, a, "z {z:?} θ {theta:?}");
        held += usize::from(e.is_some());
    }
    assert!(held > 1000, "only {held} states held");
    // verify holds the piece to its zero bound: the cost of the applied law is the optimum.
    let report = verify(&problem, &approx_bytes, 2000, 7).unwrap();
    assert!(report.passed, "{report:?}");
    assert!(report.feasible > 1000, "{report:?}");
    assert!(report.max_suboptimality < 1e-8, "{report:?}");
    // `check` tests an exact piece's values for convexity again.
    let checked = check_table(&ta, &CheckOptions::default());
    assert!(checked.failures.is_empty(), "{:?}", checked.failures);
}

#[test]
fn where_the_approximation_is_smaller_it_is_kept() {
    let text = format!(
        "{}\n[approximation]\ntolerance_rel = 0.01\ntolerance_abs = 0.01\n",
        spec_text("besselmann_lpv.toml")
    );
    let problem = parse(&text);
    let approx = certified(&problem);
    let exact = exact_first_stage_regions(&problem);
    check_choice(&approx, &exact);
    let choice = &approx.report.approximation[0].choice;
    assert_eq!(choice.first_stage, FirstStageKind::Approximate);
    assert!(choice.approximate_regions < exact[0], "{choice:?}");
    // Within its certified bound, and above the optimum somewhere (it is an approximation).
    let bytes = bytes_of(&approx);
    let section = Table::parse(&bytes).unwrap().approximation(0).unwrap();
    assert_eq!((section.bound_abs, section.bound_rel), (0.01, 0.01));
    let report = verify(&problem, &bytes, 1000, 3).unwrap();
    assert!(report.passed, "{report:?}");
    assert!(report.max_suboptimality > 1e-6, "{report:?}");
}

/// The rule over problems of both outcomes, a piece at a time: Hénon variants (horizon,
/// input bound, scheduling pieces) and Besselmann's example cut into pieces.
#[test]
fn the_choice_follows_the_region_counts_piece_by_piece() {
    let henon = bench_spec("henon_lpv_approx.toml");
    let besselmann = format!(
        "{}\n[scheduling]\npieces = [[0, 1]]\nsplit = 3\n\n[approximation]\ntolerance_rel = 0.01\ntolerance_abs = 0.01\n",
        spec_text("besselmann_lpv.toml")
    );
    let variants = [
        henon.replace("horizon = 2", "horizon = 1"),
        henon.replace("horizon = 2", "horizon = 3"),
        henon.replace(
            "lower = [-0.5]\nupper = [0.5]",
            "lower = [-0.3]\nupper = [0.3]",
        ),
        format!("{henon}\n[scheduling]\npieces = [[0, 1]]\nsplit = 2\n"),
        besselmann,
    ];
    let mut kinds = Vec::new();
    for text in &variants {
        let problem = parse(text);
        let compiled = certified(&problem);
        check_choice(&compiled, &exact_first_stage_regions(&problem));
        let bytes = bytes_of(&compiled);
        let report = verify(&problem, &bytes, 500, 11).unwrap();
        assert!(report.passed, "{}: {report:?}", problem.name);
        kinds.extend(
            compiled
                .report
                .approximation
                .iter()
                .map(|a| a.choice.first_stage),
        );
    }
    // Both outcomes occur among them.
    assert!(kinds.contains(&FirstStageKind::Exact), "{kinds:?}");
    assert!(kinds.contains(&FirstStageKind::Approximate), "{kinds:?}");
}

#[test]
fn the_choice_does_not_depend_on_the_thread_count() {
    let henon = parse(&bench_spec("henon_lpv_approx.toml"));
    let besselmann = parse(&format!(
        "{}\n[scheduling]\npieces = [[0, 1]]\nsplit = 2\n\n[approximation]\ntolerance_rel = 0.01\ntolerance_abs = 0.01\n",
        spec_text("besselmann_lpv.toml")
    ));
    for problem in [henon, besselmann] {
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                bytes_of(&compile(&problem, &CompileOptions::default(), &Silent).unwrap())
            })
        };
        let one = on(1);
        assert_eq!(one, on(2), "{}", problem.name);
        assert_eq!(one, on(3), "{}", problem.name);
    }
}

/// A table whose approximate piece claims bound 0 is held to it by `verify`: the claim of an
/// exact piece is checked as one.
#[test]
fn verify_holds_a_piece_claiming_bound_zero_to_the_optimum() {
    let text = format!(
        "{}\n[approximation]\ntolerance_rel = 0.01\ntolerance_abs = 0.01\n",
        spec_text("besselmann_lpv.toml")
    );
    let problem = parse(&text);
    let mut compiled = compile(&problem, &CompileOptions::default(), &Silent).unwrap();
    assert_eq!(
        compiled.report.approximation[0].choice.first_stage,
        FirstStageKind::Approximate
    );
    let honest = verify(&problem, &bytes_of(&compiled), 1000, 3).unwrap();
    assert!(honest.passed, "{honest:?}");
    compiled.approximation[0].bound_abs = 0.0;
    compiled.approximation[0].bound_rel = 0.0;
    let claimed_exact = verify(&problem, &bytes_of(&compiled), 1000, 3).unwrap();
    assert!(claimed_exact.structure.is_empty(), "{claimed_exact:?}");
    assert!(!claimed_exact.passed, "{claimed_exact:?}");
    assert!(
        claimed_exact.max_value_gap > 1e-6 || claimed_exact.region_failure_count > 0,
        "{claimed_exact:?}"
    );
}

/// `build --work-dir` then `--resume`: the piece's unit comes back from its checkpoint with
/// the choice (the table and the printed line are the same).
#[test]
fn the_choice_is_resumed_from_its_checkpoint() {
    let dir = scratch("first_stage_choice/resume");
    let spec = bench_spec_path("henon_lpv_approx.toml");
    let (work, first, second) = (dir.join("work"), dir.join("a.bin"), dir.join("b.bin"));
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let build = |out: &Path, resume: bool| {
        let mut args = vec![
            "build".to_string(),
            s(&spec),
            "-o".into(),
            s(out),
            "--work-dir".into(),
            s(&work),
        ];
        if resume {
            args.push("--resume".into());
        }
        let o = run(&args);
        let log = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{log}");
        log
    };
    let log = build(&first, false);
    assert!(
        log.contains("first stage: exact kept, 14 regions, no more than the approximation's 19"),
        "{log}"
    );
    let resumed = build(&second, true);
    assert!(
        resumed.contains("stage 0 piece 0: from checkpoint"),
        "{resumed}"
    );
    assert!(
        resumed.contains("first stage: exact kept, 14 regions"),
        "{resumed}"
    );
    assert_eq!(
        std::fs::read(&first).unwrap(),
        std::fs::read(&second).unwrap()
    );
}

/// Collects the build's warnings.
#[derive(Default)]
struct Warnings(std::sync::Mutex<Vec<String>>);

impl mpc_compile::dp::BuildObserver for Warnings {
    fn warning(&self, message: &str) {
        self.0.lock().unwrap().push(message.to_string());
    }
}

/// An exact exploration that fails (here: a piece limit of 1) keeps the approximation, says
/// why in the report and warns; the table is the approximate one, within its bound.
#[test]
fn a_failed_exact_exploration_keeps_the_approximation_and_says_why() {
    // N = 1: no intermediate stage, so the piece limit reaches only the first stage's
    // exploration (the approximation's LPs do not explore).
    let text = bench_spec("henon_lpv_approx.toml").replace("horizon = 2", "horizon = 1");
    let problem = parse(&text);
    let mut options = CompileOptions::default();
    options.mplp.max_pieces = 1;
    let warnings = Warnings::default();
    let compiled = compile(&problem, &options, &warnings).unwrap_or_else(|e| panic!("{e}"));
    let a = &compiled.report.approximation[0];
    assert_eq!(a.choice.first_stage, FirstStageKind::Approximate, "{a:?}");
    assert_eq!(a.choice.exact_regions, None);
    let error = a.choice.exact_error.as_deref().expect("the error");
    assert!(error.contains("exceeded 1 pieces"), "{error}");
    let warnings = warnings.0.into_inner().unwrap();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("piece 0") && w.contains("the approximation is kept")),
        "{warnings:?}"
    );
    assert_eq!(
        compiled.controller.region_count(),
        a.choice.approximate_regions
    );
    let record = &compiled.approximation[0];
    assert_eq!((record.bound_abs, record.bound_rel), (0.01, 0.01));
    let report = verify(&problem, &bytes_of(&compiled), 500, 5).unwrap();
    assert!(report.passed, "{report:?}");
}

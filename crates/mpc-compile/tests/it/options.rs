//! The library's build entry point and its options: `dp::build_table` gives the bytes
//! `build --certify` stores and refuses a table whose certificate fails; every options
//! struct's `validate()` is called where the options enter the library, and the error names
//! the struct, the field and the value; `verbose` prints and changes nothing.

use mpc_compile::dp::{
    build_table, compile, encode_certified, BuildError, CompileError, CompileOptions, Silent,
};
use mpc_compile::mplp::{self, ApproximationError, ApproximationOptions, MplpError, MplpOptions};
use mpc_compile::spec::Problem;
use mpc_compile::table::{write_table_with, TableWriteError, TreeOptions, WriteOptions};

use crate::common::{run, scratch, spec_path, spec_text, table_path};

fn lpv() -> Problem {
    Problem::from_toml_str(&spec_text("besselmann_lpv.toml"), "besselmann_lpv.toml").unwrap()
}

fn certifying() -> CompileOptions {
    CompileOptions {
        certify: true,
        ..CompileOptions::default()
    }
}

#[test]
fn build_table_gives_the_stored_bytes_and_refuses_a_failed_certificate() {
    let problem = lpv();
    let built = build_table(&problem, &certifying(), &WriteOptions::default(), &Silent).unwrap();
    // `make tables` stores `build --certify`: the library's bytes are those.
    assert_eq!(
        built.bytes,
        std::fs::read(table_path("besselmann_lpv.bin")).unwrap()
    );
    let cert = built
        .compiled
        .report
        .first_stage_certificate
        .clone()
        .unwrap();
    assert!(cert.passed(mpc_compile::tolerances::CERTIFY_ACCEPT));

    // The same compile result with a failing certificate: no bytes, the result kept.
    let mut compiled = built.compiled;
    let bad = compiled.report.first_stage_certificate.as_mut().unwrap();
    bad.max_primal_violation = 1e-3;
    bad.worst_primal_region = Some(7);
    let Err(BuildError::Certificate { failure, compiled }) =
        encode_certified(compiled, &WriteOptions::default())
    else {
        panic!("a failed certificate gave a table");
    };
    assert_eq!(failure.worst_region, Some(7));
    assert_eq!(failure.tolerance, mpc_compile::tolerances::CERTIFY_ACCEPT);
    let text = failure.to_string();
    assert!(
        text.starts_with("the first-stage regions fail their certificate (tolerance 1e-7")
            && text.contains("worst region Some(7)")
            && text.ends_with("the table is not written"),
        "{text}"
    );
    assert!(!text.contains("uncovered"), "{text}");
    assert!(compiled.report.first_stage_certificate.is_some());

    // A dual failure alone fails it too, and a coverage gap is named.
    let mut compiled = *compiled;
    let bad = compiled.report.first_stage_certificate.as_mut().unwrap();
    *bad = cert.clone();
    bad.dual_failures = vec![3];
    bad.dual_failure_count = 1;
    if let Some(cov) = bad.coverage.as_mut() {
        cov.max_gap = f64::INFINITY;
        cov.gap_point = Some(vec![0.5, -0.25]);
    }
    let Err(BuildError::Certificate { failure, compiled }) =
        encode_certified(compiled, &WriteOptions::default())
    else {
        panic!("a failed certificate gave a table");
    };
    assert_eq!(failure.dual_failures, vec![3]);
    if cert.coverage.is_some() {
        assert_eq!(failure.uncovered, Some(vec![0.5, -0.25]));
        assert!(failure.to_string().contains("uncovered ẑ [0.5, -0.25]"));
    }

    // Without a certificate (no `certify`) nothing is refused.
    let mut compiled = *compiled;
    compiled.report.first_stage_certificate = None;
    let again = encode_certified(compiled, &WriteOptions::default()).unwrap();
    assert_eq!(
        again.bytes,
        std::fs::read(table_path("besselmann_lpv.bin")).unwrap()
    );
}

#[test]
fn invalid_options_are_refused_where_they_enter_naming_the_field() {
    let problem = lpv();
    let compile_err = |options: CompileOptions| match compile(&problem, &options, &Silent) {
        Err(CompileError::Options(e)) => e,
        Err(e) => panic!("other error: {e}"),
        Ok(_) => panic!("compiled with invalid options"),
    };
    let e = compile_err(CompileOptions {
        max_work: f64::NAN,
        ..CompileOptions::default()
    });
    assert_eq!(
        e.to_string(),
        "CompileOptions.max_work = NaN: a finite number > 0"
    );
    let e = compile_err(CompileOptions {
        max_memory: 0,
        ..CompileOptions::default()
    });
    assert_eq!(
        (e.options, e.field.as_str()),
        ("CompileOptions", "max_memory")
    );
    let mut options = CompileOptions::default();
    options.mplp.simplex.pivot_tol = -1.0;
    let e = compile_err(options);
    assert_eq!(
        e.to_string(),
        "CompileOptions.mplp.simplex.pivot_tol = -1.0: a finite number > 0"
    );
    let mut options = CompileOptions::default();
    options.mplp.max_pieces = 0;
    assert_eq!(compile_err(options).field, "mplp.max_pieces");
    // build_table passes it on.
    let options = CompileOptions {
        max_stage_rows: 0,
        ..CompileOptions::default()
    };
    match build_table(&problem, &options, &WriteOptions::default(), &Silent) {
        Err(BuildError::Compile(CompileError::Options(e))) => {
            assert_eq!(e.field, "max_stage_rows")
        }
        other => panic!("{:?}", other.err()),
    }
    // The defaults are valid.
    CompileOptions::default().validate().unwrap();
    MplpOptions::default().validate().unwrap();
    TreeOptions::default().validate().unwrap();
    WriteOptions::default().validate().unwrap();

    // The mpLP solver and the approximation check theirs.
    let compiled = compile(
        &problem,
        &CompileOptions {
            keep_stage_mplps: true,
            ..CompileOptions::default()
        },
        &Silent,
    )
    .unwrap();
    let stage0 = &compiled
        .stage_mplps
        .iter()
        .find(|s| s.stage == 0)
        .unwrap()
        .mplp;
    let bad = MplpOptions {
        big: 0.0,
        ..MplpOptions::default()
    };
    match mplp::solve(stage0, &bad) {
        Err(MplpError::Options(e)) => {
            assert_eq!(e.to_string(), "MplpOptions.big = 0.0: a finite number > 0")
        }
        other => panic!("{:?}", other.err()),
    }
    let approx = |o: ApproximationOptions| match mplp::approximate(stage0, &o) {
        Err(ApproximationError::Options(e)) => e,
        other => panic!("{:?}", other.err()),
    };
    let good = ApproximationOptions {
        tolerance_abs: 1e-3,
        tolerance_rel: 0.0,
        max_regions: 100,
        initial_points: Vec::new(),
    };
    good.validate().unwrap();
    let e = approx(ApproximationOptions {
        max_regions: 1,
        ..good.clone()
    });
    assert_eq!(
        e.to_string(),
        "ApproximationOptions.max_regions = 1: at least 2"
    );
    let e = approx(ApproximationOptions {
        tolerance_abs: 0.0,
        ..good.clone()
    });
    assert_eq!(e.field, "tolerance_abs");
    let e = approx(ApproximationOptions {
        tolerance_rel: -0.1,
        ..good.clone()
    });
    assert_eq!(e.field, "tolerance_rel");
    let e = approx(ApproximationOptions {
        initial_points: vec![[0.0, 0.0], [f64::INFINITY, 0.0]],
        ..good
    });
    assert_eq!(e.field, "initial_points[1]");

    // The table writer checks its tree options.
    let c = &compiled.controller.pieces[0].controller;
    for (tree, field) in [
        (
            TreeOptions {
                max_depth: 1000,
                ..TreeOptions::default()
            },
            "tree.max_depth",
        ),
        (
            TreeOptions {
                margin: 0.0,
                ..TreeOptions::default()
            },
            "tree.margin",
        ),
        (
            TreeOptions {
                tries: 0,
                ..TreeOptions::default()
            },
            "tree.tries",
        ),
    ] {
        match write_table_with(c, &WriteOptions { tree: Some(tree) }) {
            Err(TableWriteError::Options(e)) => {
                assert_eq!((e.options, e.field.as_str()), ("WriteOptions", field))
            }
            other => panic!("{field}: {:?}", other.err()),
        }
    }
}

/// `build --verbose` prints the mpLP diagnostics (the value-function check of every
/// intermediate stage) and writes the same table; without it nothing of the kind is printed.
#[test]
fn verbose_prints_diagnostics_and_changes_nothing() {
    let dir = scratch("options/verbose");
    let spec = spec_path("besselmann_lpv.toml");
    let (quiet, loud) = (dir.join("quiet.bin"), dir.join("loud.bin"));
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let o = run(&["build", &s(&spec), "-o", &s(&quiet)]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("[value]"), "{err}");
    let o = run(&["build", &s(&spec), "-o", &s(&loud), "--verbose"]);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    // Stages 2 and 1 explore value functions.
    assert_eq!(err.matches("[value]").count(), 2, "{err}");
    assert!(err.contains("vertices below J: 0"), "{err}");
    assert_eq!(
        std::fs::read(&quiet).unwrap(),
        std::fs::read(&loud).unwrap()
    );
}

/// The options of the tools and of the smaller steps: each `validate()` is called by its
/// entry point, which refuses before any work, naming the struct and the field.
#[test]
fn tool_options_are_validated_by_their_entry_points() {
    use mpc_compile::closed_loop::{run_study, ClosedLoopError, StudyOptions};
    use mpc_compile::plot::{scene, Colouring, PlotError, PlotOptions, Slice, Space};
    use mpc_compile::polya::{reduce_rows_with, AffineForm, PolyaError, ReduceOptions};
    use mpc_compile::simulation::{
        simulate, Disturbance, SimulationError, SimulationOptions, ThetaSource,
    };
    use mpc_compile::table::check::{check_table, CheckOptions};
    use mpc_compile::terminal::control_invariant::{
        control_invariant_set, ControlInvariantError, ControlInvariantOptions,
    };

    let problem = lpv();
    let bytes = std::fs::read(table_path("besselmann_lpv.bin")).unwrap();
    let table = mpc_runtime::Table::parse(&bytes).unwrap();

    // Study.
    let study = |o: StudyOptions| match run_study(&problem, &[], &o) {
        Err(ClosedLoopError::Options(m)) => m,
        other => panic!("{:?}", other.err()),
    };
    StudyOptions::default().validate().unwrap();
    assert_eq!(
        study(StudyOptions {
            sequences: 0,
            ..StudyOptions::default()
        }),
        "StudyOptions.sequences = 0: at least 1"
    );
    assert_eq!(
        study(StudyOptions {
            steps: 0,
            ..StudyOptions::default()
        }),
        format!(
            "StudyOptions.steps = 0: in 1..={}",
            mpc_compile::closed_loop::MAX_STEPS
        )
    );

    // One simulated run.
    let good = SimulationOptions {
        z0: vec![0.5, -0.5],
        steps: 5,
        theta: ThetaSource::Constant(vec![0.5, 0.5]),
        disturbance: Disturbance::None,
        seed: 1,
        fallback: false,
    };
    good.validate().unwrap();
    assert!(simulate(&problem, &table, &good).is_ok());
    let sim = |o: SimulationOptions| match simulate(&problem, &table, &o) {
        Err(SimulationError::Options(m)) => m,
        other => panic!("{:?}", other.err()),
    };
    assert_eq!(
        sim(SimulationOptions {
            z0: vec![0.5, f64::NAN],
            ..good.clone()
        }),
        "SimulationOptions.z0[1] = NaN: finite"
    );
    assert!(sim(SimulationOptions {
        theta: ThetaSource::Constant(vec![f64::INFINITY, 0.0]),
        ..good.clone()
    })
    .starts_with("SimulationOptions.theta[0] = inf"));
    assert!(sim(SimulationOptions {
        steps: 0,
        ..good.clone()
    })
    .starts_with("SimulationOptions.steps = 0: in 1..="));

    // The control-invariant iteration (its pre-set operator is never called).
    let state = mpc_compile::geometry::HPolytope::from_box(&[-1.0, -1.0], &[1.0, 1.0]);
    let mut never = |_: &mpc_compile::geometry::HPolytope| -> Result<_, String> {
        panic!("the iteration ran with invalid options")
    };
    for (o, field) in [
        (
            ControlInvariantOptions {
                contraction: Some(1.0),
                ..ControlInvariantOptions::default()
            },
            "ControlInvariantOptions.contraction = 1.0: in (0, 1)",
        ),
        (
            ControlInvariantOptions {
                max_rows: 0,
                ..ControlInvariantOptions::default()
            },
            "ControlInvariantOptions.max_rows = 0: at least 1",
        ),
    ] {
        let e = control_invariant_set(&state, &[0.0, 0.0], &mut never, &o).unwrap_err();
        assert!(matches!(e, ControlInvariantError::Options(_)), "{e:?}");
        assert_eq!(e.to_string(), field);
    }
    ControlInvariantOptions::default().validate().unwrap();

    // `check`: invalid thresholds are the one failure.
    let report = check_table(
        &table,
        &CheckOptions {
            max_input: -1.0,
            ..CheckOptions::default()
        },
    );
    assert_eq!(
        report.failures,
        vec!["options: CheckOptions.max_input = -1.0: a finite number > 0".to_string()]
    );
    assert!(check_table(&table, &CheckOptions::default())
        .failures
        .is_empty());

    // Pólya row reduction.
    let rows = vec![AffineForm {
        lin: vec![1.0, 0.0],
        constant: 1.0,
    }];
    assert!(reduce_rows_with(rows.clone(), &ReduceOptions::default()).is_ok());
    match reduce_rows_with(
        rows,
        &ReduceOptions {
            hash_grid: 0.0,
            ..ReduceOptions::default()
        },
    ) {
        Err(PolyaError::Options(e)) => assert_eq!(e.field, "hash_grid"),
        other => panic!("{:?}", other.err()),
    }

    // A plot.
    let c = mpc_compile::table::read_back_scheduled(&bytes)
        .unwrap()
        .pieces
        .remove(0)
        .controller;
    let plot = |grid: usize, trajectory: Option<Vec<Vec<f64>>>| PlotOptions {
        name: "t".into(),
        slice: Slice::default_for(2).unwrap(),
        colouring: Colouring::Law,
        grid,
        trajectory,
        piece: None,
        space: Space::Zhat,
    };
    assert!(scene(&c, &plot(50, None)).is_ok());
    for (o, field) in [
        (plot(0, None), "grid"),
        (
            plot(50, Some(vec![vec![0.0, 0.0], vec![f64::NAN, 0.0]])),
            "trajectory[1][0]",
        ),
    ] {
        match scene(&c, &o) {
            Err(PlotError::Options(e)) => assert_eq!(e.field, field),
            other => panic!("{field}: {:?}", other.err()),
        }
    }
}

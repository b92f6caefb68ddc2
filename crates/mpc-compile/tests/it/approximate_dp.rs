//! The approximate dynamic program past two states (`[approximation]` with nz = 3): every
//! stage approximated, the table against the exact DP's at random states, `verify` and
//! `--certify`, the stage bounds in the table (read back, and `verify` refusing a table that
//! lowers or drops them), budgets and spec rules.

use mpc_compile::dp::{compile, CompileError, CompileOptions, FirstStageKind, Silent};
use mpc_compile::spec::Problem;
use mpc_compile::table::{
    read_back_scheduled, read_tail, write_scheduled_table_tail, StageBoundsRecord, TailSections,
    WriteOptions,
};
use mpc_compile::tolerances::CERTIFY_ACCEPT;
use mpc_compile::verify::verify;
use mpc_runtime::Table;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::THREE_STATES;

fn problem(approximation: &str) -> Problem {
    let text = format!("{THREE_STATES}\n{approximation}\n");
    Problem::from_toml_str(&text, "three.toml").unwrap_or_else(|e| panic!("{e}"))
}

/// The table `build` writes (certificate section with the stage bounds).
fn bytes_of(compiled: &mpc_compile::dp::Compiled) -> Vec<u8> {
    write_scheduled_table_tail(
        &compiled.controller,
        &WriteOptions::default(),
        &compiled.tail(),
    )
    .unwrap()
}

/// The table's stored first-stage value at (z, θ), None outside every region.
fn value(t: &Table<'_>, z: &[f64], theta: &[f64]) -> Option<f64> {
    let mut u = vec![0.0; t.dims().nu];
    let e = t.evaluate(z, theta, &mut u).ok()?;
    let mut zhat = vec![0.0; t.dims().nz];
    t.compute_zhat(z, theta, &mut zhat).ok()?;
    t.partition(e.piece)?.region(e.region)?.value_at(&zhat)
}

const APPROXIMATION: &str = "[approximation]\ntolerance_abs = 0.01\ntolerance_rel = 0.01";

#[test]
fn the_approximate_table_is_above_the_exact_value_and_within_the_summed_bound() {
    check_against_exact(APPROXIMATION);
}

/// With `merge = "fit"` the first stage's regions take fitted laws: fewer regions than the
/// exact first stage of the same LP (from J̃_1), so the approximation is kept, fewer than the
/// plain merge's, and every check of the test above holds for its laws (above the exact DP's
/// value at random states and within the bound, `verify`, `--certify`).
#[test]
fn fitted_laws_merge_the_first_stage_below_the_exact_count_within_the_bound() {
    let (_, approx) = check_against_exact(&format!("{APPROXIMATION}\nmerge = \"fit\""));
    let choice = &approx.report.approximation[0].choice;
    assert_eq!(
        choice.first_stage,
        FirstStageKind::Approximate,
        "{choice:?}"
    );
    // The plain merge has more regions than the fitted one.
    let plain = compile(&problem(APPROXIMATION), &CompileOptions::default(), &Silent).unwrap();
    let plain_regions = plain.report.approximation[0].choice.approximate_regions;
    assert!(
        choice.approximate_regions < plain_regions,
        "fitted {} against plain {plain_regions}",
        choice.approximate_regions
    );
}

/// The exact DP's and the approximation's tables compared at random states, the stage-1
/// certificate, the stored bounds and `verify`: (the exact table's regions, the approximation).
fn check_against_exact(approximation: &str) -> (usize, mpc_compile::dp::Compiled) {
    let exact_problem = problem("");
    let exact = compile(&exact_problem, &CompileOptions::default(), &Silent).unwrap();
    let approx_problem = problem(approximation);
    let options = CompileOptions {
        certify: true,
        ..CompileOptions::default()
    };
    let approx = compile(&approx_problem, &options, &Silent).unwrap_or_else(|e| panic!("{e}"));
    // Stage 1 is approximated, its inner set is the feasible set, its certificate passes.
    let stage = approx
        .report
        .stages
        .iter()
        .find(|s| s.stage == 1)
        .expect("stage 1");
    let envelope = stage.approximation.as_ref().expect("stage 1 approximated");
    assert!(
        envelope.set_exact && envelope.within_tolerance,
        "{envelope:?}"
    );
    let cert = envelope.certificate.as_ref().expect("--certify ran");
    assert!(
        cert.passed() && cert.simplices == envelope.simplices,
        "{cert:?}"
    );
    let first = approx.report.first_stage_certificate.as_ref().unwrap();
    assert!(first.passed(CERTIFY_ACCEPT), "{first:?}");
    eprintln!(
        "regions: exact {}, approximate {}",
        exact.controller.region_count(),
        approx.controller.region_count()
    );

    let exact_bytes = bytes_of(&exact);
    let approx_bytes = bytes_of(&approx);
    let (te, ta) = (
        Table::parse(&exact_bytes).unwrap(),
        Table::parse(&approx_bytes).unwrap(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let (mut held, mut worst) = (0, 0.0f64);
    for _ in 0..2000 {
        let z: Vec<f64> = (0..3).map(|_| rng.random_range(-5.0..5.0)).collect();
        let l: f64 = rng.random_range(0.0..1.0);
        let theta = [l, 1.0 - l];
        let (ve, va) = (value(&te, &z, &theta), value(&ta, &z, &theta));
        // X̃ is exact: the approximate table holds every state the exact one holds (and
        // nothing more, up to the tables' region tolerance at the boundary).
        let (Some(ve), Some(va)) = (ve, va) else {
            assert!(
                va.is_none() || ve.is_some(),
                "only the approximate table holds {z:?}"
            );
            continue;
        };
        held += 1;
        let gap = va - ve;
        // Above the exact DP's value (J̃ is an upper bound and the laws cost at most J̃) …
        assert!(gap >= -1e-7, "approximate {va} below exact {ve} at {z:?}");
        // … and within the first stage's tolerance plus stage 1's certified bound (the
        // total the table stores).
        let allowed = 0.01f64.max(0.01 * ve) + ta.stage_bounds(0).unwrap().total() + 1e-7;
        assert!(gap <= allowed, "gap {gap} above {allowed} at {z:?}");
        worst = worst.max(gap);
    }
    assert!(held > 500, "only {held} states held");
    assert!(
        worst > 1e-6,
        "an approximation somewhere above the optimum ({worst})"
    );
    // The table carries stage 1's bound, the build report's, and it covers the certified
    // excess.
    assert_eq!(ta.stage_count(), 1);
    let stored = ta.stage_bounds(0).expect("stage bounds");
    assert_eq!(stored.bound(1), Some(envelope.bound_abs));
    assert_eq!((stored.bound(0), stored.bound(2)), (None, None));
    assert_eq!(stored.total(), envelope.bound_abs);
    assert!(cert.bound_holds(envelope.bound_abs), "{cert:?}");
    assert!(
        cert.certified_bound > 0.0 && cert.certified_bound <= envelope.bound_abs + cert.bound_slack,
        "{cert:?}"
    );
    // `verify` against the first-stage LP built from J̃_1 and X̃_1, and stage 1's bound
    // against its excess certified again.
    let report = verify(&approx_problem, &approx_bytes, 500, 5).unwrap();
    assert!(report.passed, "{report:?}");
    let checked = report.stage_bounds.as_ref().expect("stage bounds checked");
    assert_eq!(checked.stages.len(), 1);
    let s = &checked.stages[0];
    assert_eq!((s.stage, s.piece, s.stored), (1, 0, envelope.bound_abs));
    // The rebuilt stage is the built one (the compiler is deterministic).
    assert_eq!(s.rebuilt, envelope.bound_abs);
    assert_eq!(s.certified, cert.certified_bound);
    (exact.controller.region_count(), approx)
}

/// Horizon 3: stages 2 and 1 approximated, their bounds and total read back through the
/// runtime equal to the build report, through the compiler's decoder and `sign` too.
#[test]
fn the_stage_bounds_of_every_stage_are_read_back_as_built() {
    let text = format!("{THREE_STATES}\n{APPROXIMATION}\n").replace("horizon = 2", "horizon = 3");
    let p = Problem::from_toml_str(&text, "three.toml").unwrap();
    let compiled = compile(&p, &CompileOptions::default(), &Silent).unwrap();
    let report_bound = |j: usize| {
        compiled
            .report
            .stages
            .iter()
            .find(|s| s.stage == j)
            .and_then(|s| s.approximation.as_ref())
            .map(|a| a.bound_abs)
            .expect("stage approximated")
    };
    let (e1, e2) = (report_bound(1), report_bound(2));
    assert!(e1 > 0.0 && e2 > 0.0 && e1 != e2, "{e1} {e2}");
    let bytes = bytes_of(&compiled);
    let t = Table::parse(&bytes).unwrap();
    assert_eq!(t.stage_count(), 2);
    let b = t.stage_bounds(0).unwrap();
    assert_eq!(b.iter().collect::<Vec<f64>>(), vec![e1, e2]);
    assert_eq!(b.total(), e1 + e2);
    assert!(t.stage_bounds(1).is_none());
    let record = StageBoundsRecord {
        bounds: vec![vec![e1, e2]],
    };
    assert_eq!(compiled.stage_bounds.as_ref(), Some(&record));
    assert_eq!(
        read_tail(&bytes).unwrap().stage_bounds,
        Some(record.clone())
    );
    let signer = mpc_compile::table::sign::Ed25519Signer::from_seed(&[7; 32]);
    let signed = mpc_compile::table::sign::sign_table(&bytes, &signer).unwrap();
    assert_eq!(read_tail(&signed).unwrap().stage_bounds, Some(record));
    // Two states keep no stage bounds (their stages are exact).
    let two = crate::common::table_path("besselmann_lpv.bin");
    let two = std::fs::read(two).unwrap();
    assert_eq!(Table::parse(&two).unwrap().stage_count(), 0);
}

/// The bytes of `honest` with the stage bounds replaced (the writer recomputes the total and
/// the checksum, as a forger would).
fn with_stage_bounds(honest: &[u8], bounds: Option<&StageBoundsRecord>) -> Vec<u8> {
    let controller = read_back_scheduled(honest).unwrap();
    let tail = read_tail(honest).unwrap();
    let sections = TailSections {
        approximation: tail.approximation.as_deref(),
        stage_bounds: bounds,
        ..TailSections::default()
    };
    write_scheduled_table_tail(&controller, &WriteOptions::default(), &sections).unwrap()
}

#[test]
fn verify_refuses_a_table_whose_stage_bound_is_lowered_or_missing() {
    let p = problem(APPROXIMATION);
    let compiled = compile(&p, &CompileOptions::default(), &Silent).unwrap();
    let honest = bytes_of(&compiled);
    let stored = compiled.stage_bounds.clone().expect("stage bounds");
    assert_eq!(with_stage_bounds(&honest, Some(&stored)), honest);
    let report = verify(&p, &honest, 50, 3).unwrap();
    assert!(report.passed, "{report:?}");
    let certified = report.stage_bounds.as_ref().unwrap().stages[0].certified;
    let e1 = stored.bounds[0][0];
    assert!(certified < e1, "{certified} {e1}");

    // A smaller bound that still covers the certified excess is a true statement.
    let mut between = stored.clone();
    between.bounds[0][0] = 0.5 * (certified + e1);
    let report = verify(&p, &with_stage_bounds(&honest, Some(&between)), 50, 3).unwrap();
    assert!(report.passed, "{report:?}");

    // Below it: refused, naming the stage, with the stored and certified numbers; the laws
    // are the honest table's, so every other check passes.
    let mut lowered = stored.clone();
    lowered.bounds[0][0] = 0.5 * certified;
    let lying = with_stage_bounds(&honest, Some(&lowered));
    let report = verify(&p, &lying, 50, 3).unwrap();
    assert!(!report.passed);
    assert!(report.structure.is_empty() && report.region_failure_count == 0);
    let checked = report.stage_bounds.as_ref().unwrap();
    assert_eq!(checked.stages[0].stored, 0.5 * certified);
    let text = checked.failures.join("\n");
    assert!(
        text.contains("stage 1, piece 0") && text.contains("e_1"),
        "{text}"
    );
    assert!(text.contains("total"), "{text}");
    // `verify --rebuild` finds it too.
    let differences = mpc_compile::verify::rebuild_mismatches(&p, &lying).unwrap();
    assert!(
        differences.iter().any(|d| d.contains("stage bounds")),
        "{differences:?}"
    );

    // e_1 lowered in place with the total left as it was: the runtime refuses the table.
    let (o, _) = crate::common::bytes::section(
        &honest,
        mpc_runtime::format::sec2::approximation(1).unwrap(),
    );
    let at = o + 8 * mpc_runtime::format::CERTIFICATE_WORDS_V3;
    let mut patched = honest.clone();
    patched[at..at + 8].copy_from_slice(&(0.5 * certified).to_le_bytes());
    crate::common::bytes::fix_crc(&mut patched);
    assert!(matches!(
        Table::parse(&patched),
        Err(mpc_runtime::TableError::BadStageTotal { .. })
    ));
    assert!(verify(&p, &patched, 50, 3).is_err());

    // The section stripped: the table no longer bounds its cost beyond the exact DP's.
    let stripped = with_stage_bounds(&honest, None);
    assert_eq!(Table::parse(&stripped).unwrap().stage_count(), 0);
    let report = verify(&p, &stripped, 50, 3).unwrap();
    assert!(!report.passed && report.samples == 0);
    let text = report.structure.join("\n");
    assert!(text.contains("no stage bounds"), "{text}");
    // And an exact spec's table given stage bounds is refused as well.
    let exact = problem("");
    let exact_compiled = compile(&exact, &CompileOptions::default(), &Silent).unwrap();
    assert!(exact_compiled.stage_bounds.is_none());
    let exact_bytes = bytes_of(&exact_compiled);
    let forged = write_scheduled_table_tail(
        &exact_compiled.controller,
        &WriteOptions::default(),
        &TailSections {
            stage_bounds: Some(&stored),
            ..TailSections::default()
        },
    )
    .unwrap();
    assert_ne!(forged, exact_bytes);
    let report = verify(&exact, &forged, 20, 3).unwrap();
    assert!(!report.passed);
    let text = report.structure.join("\n");
    assert!(text.contains("approximates none"), "{text}");
}

#[test]
fn the_approximate_build_is_deterministic() {
    let p = problem(APPROXIMATION);
    let a = bytes_of(&compile(&p, &CompileOptions::default(), &Silent).unwrap());
    let b = bytes_of(&compile(&p, &CompileOptions::default(), &Silent).unwrap());
    assert_eq!(a, b);
}

#[test]
fn a_stage_budget_reached_is_an_error_with_the_bound_or_a_table_under_accept_bound() {
    let p = problem(
        "[approximation]\ntolerance_abs = 1e-6\nmax_stage_pieces = 8\nmax_regions = 100000",
    );
    match compile(&p, &CompileOptions::default(), &Silent) {
        Err(e @ CompileError::StageApproximationBudget { stage: 1, .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("max_stage_pieces = 8"), "{msg}");
            assert!(msg.contains("--accept-bound"), "{msg}");
        }
        Err(e) => panic!("unexpected error: {e}"),
        Ok(_) => panic!("the budget was not enforced"),
    }
    let options = CompileOptions {
        accept_bound: true,
        ..CompileOptions::default()
    };
    let compiled = compile(&p, &options, &Silent).unwrap_or_else(|e| panic!("{e}"));
    let stage = compiled
        .report
        .stages
        .iter()
        .find(|s| s.stage == 1)
        .unwrap();
    let envelope = stage.approximation.as_ref().unwrap();
    assert!(
        !envelope.within_tolerance && envelope.bound_abs > 1e-6,
        "{envelope:?}"
    );
}

#[test]
fn stage_budgets_are_refused_for_two_states_and_below_four() {
    let two = mpc_compile::spec::Problem::from_toml_str(
        &format!(
            "{}\n[approximation]\ntolerance_abs = 0.01\nmax_stage_pieces = 100\n",
            crate::common::spec_text("besselmann_lpv.toml")
        ),
        "two.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(two.contains("apply to nz >= 3"), "{two}");
    let small = Problem::from_toml_str(
        &format!("{THREE_STATES}\n[approximation]\ntolerance_abs = 0.01\nmax_set_facets = 3\n"),
        "three.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        small.contains("max_set_facets") && small.contains(">= 4"),
        "{small}"
    );
}

#[test]
fn merge_is_extend_or_fit_past_two_states_only_and_fit_changes_the_hash() {
    let two = Problem::from_toml_str(
        &format!(
            "{}\n[approximation]\ntolerance_abs = 0.01\nmerge = \"fit\"\n",
            crate::common::spec_text("besselmann_lpv.toml")
        ),
        "two.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(two.contains("merge applies to nz >= 3"), "{two}");
    let bad = Problem::from_toml_str(
        &format!("{THREE_STATES}\n[approximation]\ntolerance_abs = 0.01\nmerge = \"all\"\n"),
        "three.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        bad.contains("merge") && bad.contains("expected \"extend\" or \"fit\""),
        "{bad}"
    );
    let hash = |extra: &str| problem(&format!("{APPROXIMATION}\n{extra}")).canonical_hash();
    assert_eq!(hash(""), hash("merge = \"extend\""));
    assert_ne!(hash(""), hash("merge = \"fit\""));
}

#[test]
fn f32_tables_past_two_states_are_certified_and_verified() {
    use crate::common::{run, scratch};
    // Extend: the exact first stage is kept (1 308 regions against the approximation's
    // 2 044); its slivers need caps on their ridges and far-reaching vertices, and the
    // rounding certificate's bound on |ẑ| (without them the certificate found "a region is
    // unbounded", then a violation of 16.9). Fit: the approximation is kept; its slivers
    // narrower than half the f32 membership tolerance with no neighbour's law get no region
    // (without that, laws of gain 5.7e3 on them certified a violation of 0.21).
    let dir = scratch("approximate_dp/f32");
    for (merge, kept) in [
        ("extend", FirstStageKind::Exact),
        ("fit", FirstStageKind::Approximate),
    ] {
        let spec = dir.join(format!("three32_{merge}.toml"));
        std::fs::write(
            &spec,
            format!(
                "{THREE_STATES}\n[approximation]\ntolerance_abs = 0.01\ntolerance_rel = 0.01\n\
                 merge = \"{merge}\"\n[table]\nprecision = \"f32\"\n"
            ),
        )
        .unwrap();
        let out = dir.join(format!("three32_{merge}.bin"));
        let report = dir.join(format!("three32_{merge}.json"));
        let paths = [
            spec.to_str().unwrap(),
            out.to_str().unwrap(),
            report.to_str().unwrap(),
        ];
        let o = run(&["build", paths[0], "-o", paths[1], "--report", paths[2]]);
        assert!(
            o.status.success(),
            "{merge}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let built: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
        let first_stage = serde_json::to_value(kept).unwrap();
        assert_eq!(
            built["approximation"][0]["first_stage"], first_stage,
            "{merge}"
        );
        let bytes = std::fs::read(&out).unwrap();
        let t = Table::parse(&bytes).unwrap();
        assert_eq!(t.precision(), mpc_runtime::Precision::F32);
        assert_eq!(t.dims().nz, 3);
        let o = run(&["verify", paths[0], paths[1], "--samples", "300", "--json"]);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{merge}: {stdout}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let checked: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(checked["passed"], true, "{merge}: {checked}");
        let rounding = &checked["rounding"];
        assert!(
            rounding["claimed"]["violation"].as_f64().unwrap() <= 1e-2,
            "{checked}"
        );
        let certified = &rounding["certified"];
        if kept == FirstStageKind::Exact {
            // verify certifies the rounding again from the spec and the stored numbers.
            // Without the caps on far-reaching vertices its cost bound was 5.5.
            assert!(
                certified["violation"].as_f64().unwrap() <= 1e-2,
                "{checked}"
            );
            assert!(
                certified["cost_excess"].as_f64().unwrap() <= 0.05,
                "{checked}"
            );
        }
        // Where verify's own bound (it cannot know the law before rounding) is above the
        // limit (the fitted table here: 0.12), it says so; a rebuild confirms the claim.
        let above = certified["violation"].as_f64().unwrap() > 1e-2;
        let o = run(&["verify", paths[0], paths[1], "--samples", "20"]);
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(o.status.success(), "{text}");
        assert_eq!(text.contains("verify --rebuild` confirms"), above, "{text}");
        if above {
            let o = run(&["verify", paths[0], paths[1], "--samples", "20", "--rebuild"]);
            let text = String::from_utf8_lossy(&o.stdout);
            assert!(
                o.status.success() && text.contains("rebuilt from the spec: the same"),
                "{text}{}",
                String::from_utf8_lossy(&o.stderr)
            );
        }
    }
}

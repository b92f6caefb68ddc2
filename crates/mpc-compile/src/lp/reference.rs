//! Reference dense LP solver built on clarabel's interior-point method.
//!
//! This is the independent check for the exact simplex and the workhorse of spec
//! validation (emptiness, boundedness, vertex enumeration). It is not exact: results
//! carry interior-point accuracy (about 1e-9 relative on well-scaled problems).
//!
//! Problem: minimise `c'x` subject to `a_ub x <= b_ub` and `a_eq x = b_eq`.
//! Clarabel's form is `A x + s = b`, `s ∈ K`; equality rows go into a zero cone
//! first, inequality rows into a nonnegative cone after them. Its KKT condition
//! `q + A'z = 0` with `z_ub >= 0` is exactly `c + a_ub'·dual_ub + a_eq'·y = 0`.

use crate::tolerances::REFERENCE_LP_TOL;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Result of [`solve_lp`].
#[derive(Debug, Clone, PartialEq)]
pub enum LpOutcome {
    /// An optimal point was found.
    Optimal {
        /// Optimal primal point, length `c.len()`.
        x: Vec<f64>,
        /// Objective value `c'x` evaluated at `x`.
        value: f64,
        /// Multipliers (>= 0) of the inequality rows, in input order, such that
        /// `c + a_ub'·dual_ub + a_eq'·y = 0` for some equality multipliers `y`.
        /// Rows with `b_ub = +inf` are never active and get multiplier 0.
        dual_ub: Vec<f64>,
    },
    /// The constraints admit no point.
    Infeasible,
    /// The objective is unbounded below on a non-empty feasible set.
    Unbounded,
    /// Bad input (dimensions, NaN) or the solver did not reach a verdict.
    Failed(String),
}

/// Tight tolerances used first: gap and feasibility at 1e-10.
fn tight_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        // Presolve would drop rows with |b| >= 1e20 as "infinite"; +inf rows are
        // removed here explicitly, every other row must stay.
        .presolve_enable(false)
        .max_iter(500)
        .tol_gap_abs(REFERENCE_LP_TOL)
        .tol_gap_rel(REFERENCE_LP_TOL)
        .tol_feas(REFERENCE_LP_TOL)
        .build()
        .expect("clarabel settings are valid")
}

/// Clarabel's default 1e-8 tolerances, the fallback when the tight run stalls.
fn default_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_iter(500)
        .build()
        .expect("clarabel settings are valid")
}

/// Checks shapes and finiteness; `b_ub` may hold `+inf` (row ignored).
fn check_input(
    c: &[f64],
    a_ub: &[Vec<f64>],
    b_ub: &[f64],
    a_eq: &[Vec<f64>],
    b_eq: &[f64],
) -> Result<(), String> {
    let n = c.len();
    if a_ub.len() != b_ub.len() {
        return Err(format!(
            "a_ub has {} rows but b_ub has {} entries",
            a_ub.len(),
            b_ub.len()
        ));
    }
    if a_eq.len() != b_eq.len() {
        return Err(format!(
            "a_eq has {} rows but b_eq has {} entries",
            a_eq.len(),
            b_eq.len()
        ));
    }
    if c.iter().any(|v| !v.is_finite()) {
        return Err("c has a non-finite entry".into());
    }
    for (name, rows) in [("a_ub", a_ub), ("a_eq", a_eq)] {
        for (i, row) in rows.iter().enumerate() {
            if row.len() != n {
                return Err(format!(
                    "{name} row {i} has length {}, expected {n}",
                    row.len()
                ));
            }
            if row.iter().any(|v| !v.is_finite()) {
                return Err(format!("{name} row {i} has a non-finite entry"));
            }
        }
    }
    if b_ub.iter().any(|v| v.is_nan() || *v == f64::NEG_INFINITY) {
        return Err("b_ub has a NaN or -inf entry".into());
    }
    if b_eq.iter().any(|v| !v.is_finite()) {
        return Err("b_eq has a non-finite entry".into());
    }
    Ok(())
}

/// Column-compressed `[a_eq; a_ub]` (rows in that order), zeros dropped.
fn stacked_csc(n: usize, rows: &[&[f64]]) -> CscMatrix<f64> {
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for (i, row) in rows.iter().enumerate() {
            if row[j] != 0.0 {
                rowval.push(i);
                nzval.push(row[j]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows.len(), n, colptr, rowval, nzval)
}

/// Solves the LP with no variables: feasible iff every constant row holds.
fn solve_empty(b_ub: &[f64], b_eq: &[f64]) -> LpOutcome {
    if b_ub.iter().all(|&b| b >= 0.0) && b_eq.iter().all(|&b| b == 0.0) {
        LpOutcome::Optimal {
            x: Vec::new(),
            value: 0.0,
            dual_ub: vec![0.0; b_ub.len()],
        }
    } else {
        LpOutcome::Infeasible
    }
}

/// Minimise `c'x` s.t. `a_ub x <= b_ub`, `a_eq x = b_eq` (dense rows of length `c.len()`).
///
/// Runs clarabel with tight tolerances (1e-10) and, if that run stalls without a
/// verdict, once more with clarabel's defaults (1e-8). Status mapping:
/// Solved/AlmostSolved → [`LpOutcome::Optimal`]; (Almost)PrimalInfeasible →
/// [`LpOutcome::Infeasible`]; (Almost)DualInfeasible → [`LpOutcome::Unbounded`];
/// anything else → [`LpOutcome::Failed`] with the status name. Never panics.
pub fn solve_lp(
    c: &[f64],
    a_ub: &[Vec<f64>],
    b_ub: &[f64],
    a_eq: &[Vec<f64>],
    b_eq: &[f64],
) -> LpOutcome {
    if let Err(msg) = check_input(c, a_ub, b_ub, a_eq, b_eq) {
        return LpOutcome::Failed(msg);
    }
    let n = c.len();
    if n == 0 {
        return solve_empty(b_ub, b_eq);
    }
    // Rows with b = +inf constrain nothing; keep the indices of the others.
    let kept: Vec<usize> = (0..a_ub.len()).filter(|&i| b_ub[i].is_finite()).collect();
    let m_eq = a_eq.len();
    if m_eq + kept.len() == 0 {
        return if c.iter().all(|&v| v == 0.0) {
            LpOutcome::Optimal {
                x: vec![0.0; n],
                value: 0.0,
                dual_ub: vec![0.0; a_ub.len()],
            }
        } else {
            LpOutcome::Unbounded
        };
    }

    let mut rows: Vec<&[f64]> = a_eq.iter().map(|r| r.as_slice()).collect();
    rows.extend(kept.iter().map(|&i| a_ub[i].as_slice()));
    let mut b: Vec<f64> = b_eq.to_vec();
    b.extend(kept.iter().map(|&i| b_ub[i]));
    let a = stacked_csc(n, &rows);
    let p = CscMatrix::<f64>::zeros((n, n));
    let mut cones = Vec::new();
    if m_eq > 0 {
        cones.push(SupportedConeT::ZeroConeT(m_eq));
    }
    if !kept.is_empty() {
        cones.push(SupportedConeT::NonnegativeConeT(kept.len()));
    }

    type Run = Result<(SolverStatus, Vec<f64>, Vec<f64>), String>;
    let run = |settings: DefaultSettings<f64>| -> Run {
        // A panic inside the third-party solver must not escape as a panic of ours.
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> Run {
            let mut solver = DefaultSolver::new(&p, c, &a, &b, &cones, settings)
                .map_err(|e| format!("clarabel setup failed: {e:?}"))?;
            solver.solve();
            let sol = &solver.solution;
            Ok((sol.status, sol.x.clone(), sol.z.clone()))
        }))
        .unwrap_or_else(|_| Err("clarabel panicked".into()))
    };

    let first = match run(tight_settings()) {
        Ok(r) => r,
        Err(msg) => return LpOutcome::Failed(msg),
    };
    let verdict = |s: SolverStatus| {
        matches!(
            s,
            SolverStatus::Solved | SolverStatus::PrimalInfeasible | SolverStatus::DualInfeasible
        )
    };
    let (status, x, z) = if verdict(first.0) {
        first
    } else {
        match run(default_settings()) {
            Ok(second) if verdict(second.0) => second,
            // Neither run certified anything: keep the tight run's (possibly "almost") status.
            Ok(_) | Err(_) => first,
        }
    };

    match status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            if x.iter().any(|v| !v.is_finite()) {
                return LpOutcome::Failed("clarabel returned a non-finite point".into());
            }
            let mut dual_ub = vec![0.0; a_ub.len()];
            for (k, &i) in kept.iter().enumerate() {
                // Interior-point duals are >= 0 up to round-off; clamp the sign.
                dual_ub[i] = z[m_eq + k].max(0.0);
            }
            let value = c.iter().zip(&x).map(|(ci, xi)| ci * xi).sum();
            LpOutcome::Optimal { x, value, dual_ub }
        }
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            LpOutcome::Infeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => LpOutcome::Unbounded,
        other => LpOutcome::Failed(format!("clarabel status {other}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn optimal(out: LpOutcome) -> (Vec<f64>, f64, Vec<f64>) {
        match out {
            LpOutcome::Optimal { x, value, dual_ub } => (x, value, dual_ub),
            other => panic!("expected optimal, got {other:?}"),
        }
    }

    /// Textbook LP: max 3x + 5y s.t. x <= 4, 2y <= 12, 3x + 2y <= 18, x,y >= 0.
    /// Optimum (2, 6), value 36; duals (0, 3/2, 1) on the three structural rows.
    #[test]
    fn known_optimum_and_duals() {
        let c = [-3.0, -5.0];
        let a_ub = vec![
            vec![1.0, 0.0],
            vec![0.0, 2.0],
            vec![3.0, 2.0],
            vec![-1.0, 0.0],
            vec![0.0, -1.0],
        ];
        let b_ub = [4.0, 12.0, 18.0, 0.0, 0.0];
        let (x, value, dual) = optimal(solve_lp(&c, &a_ub, &b_ub, &[], &[]));
        assert!(
            (x[0] - 2.0).abs() < 1e-7 && (x[1] - 6.0).abs() < 1e-7,
            "{x:?}"
        );
        assert!((value + 36.0).abs() < 1e-7, "{value}");
        let expect = [0.0, 1.5, 1.0, 0.0, 0.0];
        for (d, e) in dual.iter().zip(expect) {
            assert!((d - e).abs() < 1e-6, "{dual:?}");
        }
    }

    /// KKT with equalities: stationarity c + a_ub'λ + a_eq'y = 0 must be solvable in y,
    /// plus complementary slackness and λ >= 0.
    #[test]
    fn kkt_with_equality() {
        // min x0 + 2 x1 + 3 x2  s.t. x0 + x1 + x2 = 1, x >= 0, x0 <= 0.25
        let c = [1.0, 2.0, 3.0];
        let a_ub = vec![
            vec![-1.0, 0.0, 0.0],
            vec![0.0, -1.0, 0.0],
            vec![0.0, 0.0, -1.0],
            vec![1.0, 0.0, 0.0],
        ];
        let b_ub = [0.0, 0.0, 0.0, 0.25];
        let a_eq = vec![vec![1.0, 1.0, 1.0]];
        let b_eq = [1.0];
        let (x, value, lam) = optimal(solve_lp(&c, &a_ub, &b_ub, &a_eq, &b_eq));
        assert!((x[0] - 0.25).abs() < 1e-7 && (x[1] - 0.75).abs() < 1e-7 && x[2].abs() < 1e-7);
        assert!((value - 1.75).abs() < 1e-7);
        assert!(lam.iter().all(|&l| l >= 0.0));
        // y from the column of x1 (x1 > 0 so its bound multiplier is 0): 2 + y = 0.
        let y = -(c[1] + lam[1] * a_ub[1][1]);
        for j in 0..3 {
            let mut g = c[j] + y * a_eq[0][j];
            for (row, l) in a_ub.iter().zip(&lam) {
                g += row[j] * l;
            }
            assert!(g.abs() < 1e-6, "stationarity {j}: {g}");
        }
        for ((row, b), l) in a_ub.iter().zip(&b_ub).zip(&lam) {
            let slack = b - row.iter().zip(&x).map(|(a, x)| a * x).sum::<f64>();
            assert!((slack * l).abs() < 1e-6, "complementarity {slack} {l}");
        }
    }

    #[test]
    fn infeasible() {
        // x <= 1 and x >= 2
        let out = solve_lp(&[1.0], &[vec![1.0], vec![-1.0]], &[1.0, -2.0], &[], &[]);
        assert_eq!(out, LpOutcome::Infeasible);
        // contradictory equalities
        let out = solve_lp(
            &[0.0, 0.0],
            &[],
            &[],
            &[vec![1.0, 1.0], vec![1.0, 1.0]],
            &[1.0, 2.0],
        );
        assert_eq!(out, LpOutcome::Infeasible);
    }

    #[test]
    fn unbounded() {
        // min -x s.t. x >= 0, y in [0,1]
        let a_ub = vec![vec![-1.0, 0.0], vec![0.0, 1.0], vec![0.0, -1.0]];
        let out = solve_lp(&[-1.0, 0.0], &a_ub, &[0.0, 1.0, 0.0], &[], &[]);
        assert_eq!(out, LpOutcome::Unbounded);
        // no constraints at all
        assert_eq!(solve_lp(&[1.0], &[], &[], &[], &[]), LpOutcome::Unbounded);
    }

    #[test]
    fn infinite_rhs_rows_are_ignored() {
        let a_ub = vec![vec![1.0], vec![-1.0], vec![1.0]];
        let (x, _, dual) = optimal(solve_lp(
            &[-1.0],
            &a_ub,
            &[f64::INFINITY, 0.0, 3.0],
            &[],
            &[],
        ));
        assert!((x[0] - 3.0).abs() < 1e-7);
        assert_eq!(dual[0], 0.0);
        assert!((dual[2] - 1.0).abs() < 1e-6);
    }

    /// Rows with a huge finite right-hand side are constraints, not "infinite" rows
    /// (clarabel's presolve would drop |b| >= 1e20 and report this LP unbounded).
    #[test]
    fn huge_rhs_rows_are_kept() {
        let a_ub = vec![vec![1e20], vec![-1.0]];
        let out = solve_lp(&[-1.0], &a_ub, &[1e20, 0.0], &[], &[]);
        assert_ne!(out, LpOutcome::Unbounded);
    }

    #[test]
    fn bad_input_fails_without_panic() {
        assert!(matches!(
            solve_lp(&[1.0, 2.0], &[vec![1.0]], &[1.0], &[], &[]),
            LpOutcome::Failed(_)
        ));
        assert!(matches!(
            solve_lp(&[f64::NAN], &[vec![1.0]], &[1.0], &[], &[]),
            LpOutcome::Failed(_)
        ));
        assert!(matches!(
            solve_lp(&[1.0], &[vec![1.0]], &[1.0, 2.0], &[], &[]),
            LpOutcome::Failed(_)
        ));
    }

    #[test]
    fn zero_variables() {
        assert!(matches!(
            solve_lp(&[], &[vec![]], &[1.0], &[], &[]),
            LpOutcome::Optimal { .. }
        ));
        assert_eq!(
            solve_lp(&[], &[vec![]], &[-1.0], &[], &[]),
            LpOutcome::Infeasible
        );
    }
}

//! What a table must hold because its spec says so, compared exactly: the dimensions, the
//! vertex systems (A_j, f_j), the tolerances the compiler writes, each scheduling piece's
//! vertices, left inverse and monomials (in table order), the approximation section, and the
//! presence and stage count of the stage bounds (their numbers: [`super::stages`]).
//!
//! These are all determined by the spec alone (the writer copies them or computes them
//! deterministically), so none is taken from the table on trust: a table whose pieces,
//! vertices or monomials were permuted evaluates a different law while keeping a valid
//! layout, and a table that claims a loose approximation bound would excuse any law.

use mpc_runtime::{Precision, Table};

use crate::dp::BackwardPass;
use crate::spec::Problem;
use crate::table::{left_inverse, SCHEDULING_TOLERANCE};
use crate::tolerances::{
    TABLE_REGION_MEMBERSHIP, TABLE_REGION_MEMBERSHIP_F32, TABLE_SCHEDULING_F32,
};

/// Every difference between the table and what `problem` (and its backward pass `pass`)
/// defines, one line each; empty when they agree.
pub(crate) fn structure_mismatches(
    problem: &Problem,
    pass: &BackwardPass,
    table: &Table<'_>,
) -> Vec<String> {
    let mut out = Vec::new();
    let d = table.dims();
    let dims = [
        ("nz", d.nz, problem.nz),
        ("nu", d.nu, problem.nu),
        ("ntheta", d.ntheta, problem.ntheta),
        ("input degree", d.degree, problem.input_degree),
        ("scheduling pieces", d.pieces, pass.pieces.len()),
    ];
    for (what, found, want) in dims {
        if found != want {
            out.push(format!("{what}: {found} in the table, {want} in the spec"));
        }
    }
    if table.precision() != problem.precision {
        out.push(format!(
            "precision {:?} in the table, {:?} in the spec",
            table.precision(),
            problem.precision
        ));
    }
    if !out.is_empty() {
        return out;
    }
    // An f32 table stores the spec's numbers rounded to the nearest f32, with the f32
    // tolerances.
    let f32_table = problem.precision == Precision::F32;
    let stored = |v: &[f64]| -> Vec<f64> {
        if f32_table {
            v.iter().map(|&x| f64::from(x as f32)).collect()
        } else {
            v.to_vec()
        }
    };
    for j in 0..problem.ntheta {
        let a: Vec<f64> = problem.a[j].iter().flatten().copied().collect();
        if !same(table.a_vertex(j).map(|v| v.iter().collect()), &stored(&a)) {
            out.push(format!("A_{j} differs from the spec's"));
        }
        if !same(
            table.f_vertex(j).map(|v| v.iter().collect()),
            &stored(&problem.f[j]),
        ) {
            out.push(format!("f_{j} differs from the spec's"));
        }
    }
    let (region_tolerance, scheduling_tolerance) = if f32_table {
        (
            TABLE_REGION_MEMBERSHIP.max(TABLE_REGION_MEMBERSHIP_F32),
            SCHEDULING_TOLERANCE.max(TABLE_SCHEDULING_F32),
        )
    } else {
        (TABLE_REGION_MEMBERSHIP, SCHEDULING_TOLERANCE)
    };
    if table.region_tolerance() != region_tolerance {
        out.push(format!(
            "region tolerance {:e}, the compiler writes {region_tolerance:e}",
            table.region_tolerance()
        ));
    }
    if table.scheduling_tolerance() != scheduling_tolerance {
        out.push(format!(
            "scheduling tolerance {:e}, the compiler writes {scheduling_tolerance:e}",
            table.scheduling_tolerance()
        ));
    }
    for (p, piece) in pass.pieces.iter().enumerate() {
        let Some(part) = table.partition(p) else {
            out.push(format!("piece {p}: missing"));
            continue;
        };
        let n = piece.vertices.len();
        if part.vertex_count() != n {
            out.push(format!(
                "piece {p}: {} vertices, the spec's piece has {n}",
                part.vertex_count()
            ));
            continue;
        }
        let vertices: Vec<Vec<f64>> = piece.vertices.iter().map(|v| stored(v)).collect();
        for (k, v) in vertices.iter().enumerate() {
            if !same(part.vertex(k).map(|r| r.iter().collect()), v) {
                out.push(format!(
                    "piece {p}: vertex {k} differs from the spec's {v:?} (pieces and vertices must be in the spec's order)"
                ));
            }
        }
        match left_inverse(&vertices) {
            Ok(l) => {
                for (k, row) in l.iter().enumerate() {
                    if !same(
                        part.left_inverse_row(k).map(|r| r.iter().collect()),
                        &stored(row),
                    ) {
                        out.push(format!(
                            "piece {p}: row {k} of the left inverse differs from the one of the spec's vertices"
                        ));
                    }
                }
            }
            Err(e) => out.push(format!("piece {p}: the spec's vertices: {e}")),
        }
        let monomials = &piece.layout.monomials;
        if part.monomial_count() != monomials.len() {
            out.push(format!(
                "piece {p}: {} monomials, the spec's laws have {}",
                part.monomial_count(),
                monomials.len()
            ));
        } else {
            for (m, alpha) in monomials.iter().enumerate() {
                let found: Option<Vec<u32>> = part.monomial(m).map(|e| e.iter().collect());
                if found.as_deref() != Some(alpha.as_slice()) {
                    out.push(format!(
                        "piece {p}: monomial {m} is {found:?}, the spec's law order has {alpha:?}"
                    ));
                }
            }
        }
        let section = table.approximation(p);
        match (&problem.approximation, section) {
            (None, None) => {}
            (None, Some(b)) => out.push(format!(
                "piece {p}: the table claims an approximation bound (abs {:e}, rel {:e}) but the spec has no [approximation]: the table must be exact",
                b.bound_abs, b.bound_rel
            )),
            (Some(_), None) => out.push(format!(
                "piece {p}: the spec has [approximation] but the table carries no certified bound for the piece"
            )),
            (Some(a), Some(b)) => {
                if b.tolerance_abs != a.tolerance_abs || b.tolerance_rel != a.tolerance_rel {
                    out.push(format!(
                        "piece {p}: the table records tolerances (abs {:e}, rel {:e}), the spec asks (abs {:e}, rel {:e})",
                        b.tolerance_abs, b.tolerance_rel, a.tolerance_abs, a.tolerance_rel
                    ));
                }
                // `!(x <= y)` is also true for NaN.
                let within = |x: f64, y: f64| x >= 0.0 && x <= y;
                if !within(b.bound_abs, a.tolerance_abs) || !within(b.bound_rel, a.tolerance_rel) {
                    out.push(format!(
                        "piece {p}: the table's bound (abs {:e}, rel {:e}) exceeds the spec's tolerance (abs {:e}, rel {:e}); a table built with --accept-bound does not meet its spec",
                        b.bound_abs, b.bound_rel, a.tolerance_abs, a.tolerance_rel
                    ));
                }
            }
        }
    }
    let stages = problem.horizon.saturating_sub(1);
    match (
        super::stages::approximates_stages(pass, problem.horizon),
        table.stage_count(),
    ) {
        (true, 0) => out.push(format!(
            "the spec's dynamic program approximates stages 1 … {stages} (nz >= 3 with \
             [approximation]) but the table carries no stage bounds: its cost beyond the exact \
             dynamic program's is not bounded"
        )),
        (false, found) if found != 0 => out.push(format!(
            "the table carries bounds of {found} approximated stages but the spec's dynamic \
             program approximates none"
        )),
        (true, found) if found != stages => out.push(format!(
            "the table carries bounds of {found} stages, the spec's dynamic program has {stages} \
             intermediate stages"
        )),
        _ => {}
    }
    out
}

/// Exact equality of a stored row with the spec's (the writer copies the spec's numbers).
fn same(found: Option<Vec<f64>>, want: &[f64]) -> bool {
    found.is_some_and(|f| f.len() == want.len() && f.iter().zip(want).all(|(a, b)| a == b))
}

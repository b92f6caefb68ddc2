//! Checks that a stored table is the one a controller role expects, before it is used.
//!
//! A table parsed by `mpc-runtime` is internally consistent and has the right checksum, but
//! nothing in that says it is the *slow* table of this arm or the *fast* table of this spring
//! case (both are nz = 2, nu = 1, nθ = 6), nor that its point-location tree agrees with its
//! regions (a tree corrupted under a re-fixed checksum parses). What a table does record is
//! checked here against what the controller derives from the robot model:
//! * shape: nz, nu, nθ and the number of scheduling pieces;
//! * the model: the vertex matrices A_j (and offsets f_j = 0) the table was compiled with,
//!   against [`LpvModel`](crate::control::lpv::LpvModel)'s vertices of the role (the spec
//!   hash cannot be recomputed here: that is the compiler's canonical encoding, and ur5-sim
//!   depends on the runtime only, as firmware does; `mpc-compile verify TABLE SPEC` checks it
//!   offline);
//! * the tree: [`Partition::locate`] (the tree) and [`Partition::locate_sequential`] must
//!   return the same region on a grid over each piece's state box (the runtime's contract).

use mpc_runtime::{EvalError, Partition, Table};

use crate::control::lpv::{Vertex2, N_VERTICES};

/// What a role expects of its table.
pub struct Expected<'a> {
    /// `"slow"` or `"fast"` (the first word of every message).
    pub role: &'static str,
    /// The vertex systems of the role's model.
    pub vertices: &'a [Vertex2],
    /// The other role's vertices (to say which table was given instead).
    pub other_role: (&'static str, &'a [Vertex2]),
    /// Scheduling pieces of the role's spec.
    pub pieces: usize,
    /// Half-widths of the spec's state box (the tree is checked on a grid over 1.25 times it).
    pub state_bound: [f64; 2],
}

/// Points per axis of the tree check grid.
pub const TREE_GRID_POINTS: usize = 11;

/// Relative tolerance of the A_j comparison (the specs print every digit, so a table compiled
/// from them stores the model's numbers exactly; the margin only absorbs a re-derivation on
/// another platform).
const MODEL_TOLERANCE: f64 = 1e-9;

/// Shape, model and tree of `table` against `expected`; `Err` is one line starting with the
/// role.
pub fn check_table(table: &Table<'_>, expected: &Expected<'_>) -> Result<(), String> {
    let role = expected.role;
    let d = table.dims();
    if d.nz != 2 || d.nu != 1 || d.ntheta != N_VERTICES {
        return Err(format!(
            "{role} table must have nz = 2, nu = 1, nθ = {N_VERTICES}; found nz = {}, nu = {}, nθ = {}",
            d.nz, d.nu, d.ntheta
        ));
    }
    check_model(table, expected)?;
    if d.pieces != expected.pieces {
        return Err(format!(
            "{role} table has {} scheduling pieces, the {role} spec declares {}",
            d.pieces, expected.pieces
        ));
    }
    check_tree(table, expected)
}

fn a_of(table: &Table<'_>, j: usize) -> Option<[[f64; 2]; 2]> {
    let a = table.a_vertex(j)?;
    Some([[a.get(0)?, a.get(1)?], [a.get(2)?, a.get(3)?]])
}

fn matches(a: &[[f64; 2]; 2], e: &[[f64; 2]; 2]) -> bool {
    a.iter()
        .flatten()
        .zip(e.iter().flatten())
        .all(|(x, y)| (x - y).abs() <= MODEL_TOLERANCE * y.abs().max(1.0))
}

fn show(a: &[[f64; 2]; 2]) -> String {
    format!(
        "[[{:.6e}, {:.6e}], [{:.6e}, {:.6e}]]",
        a[0][0], a[0][1], a[1][0], a[1][1]
    )
}

fn check_model(table: &Table<'_>, expected: &Expected<'_>) -> Result<(), String> {
    let role = expected.role;
    for (j, v) in expected.vertices.iter().enumerate() {
        let a = a_of(table, j).ok_or_else(|| format!("{role} table has no vertex matrix A_{j}"))?;
        if matches(&a, &v.a) {
            continue;
        }
        let (other, other_vertices) = expected.other_role;
        let instead = if other_vertices.get(j).is_some_and(|o| matches(&a, &o.a)) {
            format!("it is a {other} table")
        } else {
            "it was compiled for another model or spring case".to_string()
        };
        return Err(format!(
            "{role} table was not compiled from this controller's {role} model: its vertex A_{j} = {} but the {role} model has A_{j} = {} ({instead})",
            show(&a),
            show(&v.a)
        ));
    }
    for j in 0..N_VERTICES {
        let f = table.f_vertex(j);
        if f.is_none_or(|f| f.iter().any(|x| x != 0.0)) {
            return Err(format!(
                "{role} table has a non-zero offset f_{j}; the {role} model has none"
            ));
        }
    }
    Ok(())
}

/// Tree and sequential search agree at every grid point of every piece.
fn check_tree(table: &Table<'_>, expected: &Expected<'_>) -> Result<(), String> {
    let role = expected.role;
    let m = TREE_GRID_POINTS - 1;
    let axis = |k: usize, bound: f64| 1.25 * bound * (2.0 * k as f64 / m as f64 - 1.0);
    for p in 0..table.piece_count() {
        let part: Partition<'_> = table
            .partition(p)
            .ok_or_else(|| format!("{role} table: piece {p} cannot be read"))?;
        if part.tree_stats().is_none() {
            continue;
        }
        for i in 0..=m {
            for k in 0..=m {
                let zhat = [
                    axis(i, expected.state_bound[0]),
                    axis(k, expected.state_bound[1]),
                ];
                let by_tree = region_or_outside(part.locate(&zhat));
                let by_scan = region_or_outside(part.locate_sequential(&zhat));
                if by_tree != by_scan {
                    return Err(format!(
                        "{role} table is corrupt: in piece {p} at ẑ = ({:.4}, {:.4}) its point-location tree gives {} but its regions give {}",
                        zhat[0],
                        zhat[1],
                        describe(by_tree),
                        describe(by_scan)
                    ));
                }
            }
        }
    }
    Ok(())
}

/// `Ok(Some(region))`, `Ok(None)` for outside every region, `Err` for anything else.
fn region_or_outside(r: Result<usize, EvalError>) -> Result<Option<usize>, String> {
    match r {
        Ok(r) => Ok(Some(r)),
        Err(EvalError::Outside { .. }) => Ok(None),
        Err(e) => Err(e.to_string()),
    }
}

fn describe(r: Result<Option<usize>, String>) -> String {
    match r {
        Ok(Some(r)) => format!("region {r}"),
        Ok(None) => "no region".to_string(),
        Err(e) => format!("an error ({e})"),
    }
}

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
//! * the scheduling pieces: each piece's vertices (and rows of its left inverse) are the
//!   unit vectors of the role's pieces, in order, and its monomials the degree-d exponents
//!   in the compiler's order (a table whose pieces were swapped or permuted evaluates another
//!   law while its layout stays valid);
//! * the spec hash, when the role knows it ([`Expected::spec_hash`]: the stored specs'
//!   hashes are pinned in [`crate::control::spec_hashes`]), so that a table of another
//!   variant renamed to this one's file name is refused;
//! * the tree: [`Partition::locate`] (the tree) and [`Partition::locate_sequential`] must
//!   return the same region on a grid over each piece's state box (the runtime's contract),
//!   and at points inside every region (its vertex centroid and a point near each vertex):
//!   a split plane moved by less than a grid step misroutes the regions beside it, which the
//!   grid alone would miss.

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
    /// Scheduling pieces of the role's spec, as vertex indices of Θ (`&[]`: the whole
    /// simplex, one piece with every vertex).
    pub pieces: &'a [[usize; 2]],
    /// Degree d of the laws in λ.
    pub degree: u32,
    /// Hash of the spec the table must have been compiled from, when known.
    pub spec_hash: Option<[u8; 32]>,
    /// Half-widths of the spec's state box (the tree is checked on a grid over 1.25 times it).
    pub state_bound: [f64; 2],
}

/// Points per axis of the tree check grid.
pub const TREE_GRID_POINTS: usize = 11;

/// Relative tolerance of the A_j comparison (the specs print every digit, so a table compiled
/// from them stores the model's numbers exactly; the margin only absorbs a re-derivation on
/// another platform).
const MODEL_TOLERANCE: f64 = 1e-9;

/// The same for an `f32` table, which stores each number rounded to the nearest `f32`
/// (relative error at most 2⁻²⁴ = 6e-8).
const MODEL_TOLERANCE_F32: f64 = 1.2e-7;

/// Why a table is not the one a role expects ([`check_table`]); every message is one line
/// starting with the role.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TableCheckError {
    /// Not nz = 2, nu = 1, nθ = [`N_VERTICES`].
    #[error(
        "{role} table must have nz = 2, nu = 1, nθ = {N_VERTICES}; found nz = {nz}, nu = {nu}, nθ = {ntheta}"
    )]
    Shape {
        /// The role.
        role: &'static str,
        /// The table's nz.
        nz: usize,
        /// The table's nu.
        nu: usize,
        /// The table's nθ.
        ntheta: usize,
    },
    /// Another number of scheduling pieces than the role's spec.
    #[error("{role} table has {found} scheduling pieces, the {role} spec declares {declared}")]
    PieceCount {
        /// The role.
        role: &'static str,
        /// Pieces of the table.
        found: usize,
        /// Pieces of the spec.
        declared: usize,
    },
    /// Another spec hash than the role's spec.
    #[error(
        "{role} table was compiled from another spec (spec hash {} in the table, {} for this controller's {role} spec): rebuild it with `make tables`, or give the tables of this controller",
        hex(.found),
        hex(.expected)
    )]
    SpecHash {
        /// The role.
        role: &'static str,
        /// The table's hash.
        found: [u8; 32],
        /// The role's spec hash.
        expected: [u8; 32],
    },
    /// A piece's partition cannot be read.
    #[error("{role} table: piece {piece} cannot be read")]
    UnreadablePiece {
        /// The role.
        role: &'static str,
        /// The piece.
        piece: usize,
    },
    /// A piece's vertices or left-inverse rows are not the unit vectors of the role's piece.
    #[error(
        "{role} table is not the {role} spec's: its piece {piece} has other {what} than the vertices {vertices:?} of Θ (pieces swapped or permuted)"
    )]
    PieceVertices {
        /// The role.
        role: &'static str,
        /// The piece.
        piece: usize,
        /// "vertices" or "left-inverse rows".
        what: &'static str,
        /// The role's vertices of Θ for the piece.
        vertices: Vec<usize>,
    },
    /// A piece's monomials are not the degree-d exponents in law order.
    #[error(
        "{role} table: the monomials of piece {piece} are not the degree-{degree} exponents in law order"
    )]
    Monomials {
        /// The role.
        role: &'static str,
        /// The piece.
        piece: usize,
        /// The role's degree.
        degree: u32,
    },
    /// A vertex matrix A_j is missing.
    #[error("{role} table has no vertex matrix A_{vertex}")]
    MissingVertexMatrix {
        /// The role.
        role: &'static str,
        /// j.
        vertex: usize,
    },
    /// A vertex matrix A_j is not the role's model's.
    #[error(
        "{role} table was not compiled from this controller's {role} model: its vertex A_{vertex} = {} but the {role} model has A_{vertex} = {} ({})",
        show(.found),
        show(.expected),
        match .other_role { Some(other) => format!("it is a {other} table"), None => "it was compiled for another model or spring case".to_string() }
    )]
    Model {
        /// The role.
        role: &'static str,
        /// j.
        vertex: usize,
        /// The table's A_j.
        found: [[f64; 2]; 2],
        /// The model's A_j.
        expected: [[f64; 2]; 2],
        /// The other role, when A_j is the other role's.
        other_role: Option<&'static str>,
    },
    /// An offset f_j is not zero (or missing).
    #[error("{role} table has a non-zero offset f_{vertex}; the {role} model has none")]
    Offset {
        /// The role.
        role: &'static str,
        /// j.
        vertex: usize,
    },
    /// Not the four-state table's shape: nz = 4, nu = 1, nθ = [`N_VERTICES`].
    #[error(
        "{role} table must have nz = 4, nu = 1, nθ = {N_VERTICES} (the four-state joint-1 model); found nz = {nz}, nu = {nu}, nθ = {ntheta}"
    )]
    ShapeFour {
        /// The role.
        role: &'static str,
        /// The table's nz.
        nz: usize,
        /// The table's nu.
        nu: usize,
        /// The table's nθ.
        ntheta: usize,
    },
    /// A four-state vertex matrix A_j is not the model's.
    #[error(
        "{role} table was not compiled from this controller's four-state model: its vertex A_{vertex} differs from the model's by {difference:e} in entry ({row}, {col}) (it was compiled for another motor, model or spring case)"
    )]
    ModelFour {
        /// The role.
        role: &'static str,
        /// j.
        vertex: usize,
        /// Row of the largest difference.
        row: usize,
        /// Column of the largest difference.
        col: usize,
        /// The difference.
        difference: f64,
    },
    /// The four-state table's point-location tree and sequential search disagree.
    #[error(
        "{role} table is corrupt: in piece {piece} at ẑ = {zhat:?} its point-location tree gives {} but its regions give {}",
        describe(.by_tree),
        describe(.by_scan)
    )]
    TreeFour {
        /// The role.
        role: &'static str,
        /// The piece.
        piece: usize,
        /// The point (boxed: it keeps the error small).
        zhat: Box<[f64; 4]>,
        /// What the tree gives.
        by_tree: Result<Option<usize>, EvalError>,
        /// What the sequential search gives.
        by_scan: Result<Option<usize>, EvalError>,
    },
    /// The point-location tree and the sequential search disagree.
    #[error(
        "{role} table is corrupt: in piece {piece} at ẑ = ({:.4}, {:.4}) its point-location tree gives {} but its regions give {}",
        .zhat[0],
        .zhat[1],
        describe(.by_tree),
        describe(.by_scan)
    )]
    Tree {
        /// The role.
        role: &'static str,
        /// The piece.
        piece: usize,
        /// The point.
        zhat: [f64; 2],
        /// What the tree gives.
        by_tree: Result<Option<usize>, EvalError>,
        /// What the sequential search gives.
        by_scan: Result<Option<usize>, EvalError>,
    },
}

/// Shape, model and tree of `table` against `expected`.
pub fn check_table(table: &Table<'_>, expected: &Expected<'_>) -> Result<(), TableCheckError> {
    let role = expected.role;
    check_shape(table, role, 2)?;
    check_model(table, expected)?;
    check_scheduling_pieces(table, role, expected.pieces, expected.degree)?;
    check_spec_hash(table, role, expected.spec_hash)?;
    check_tree(table, expected)
}

/// nz = `nz`, nu = 1 and nθ = [`N_VERTICES`], else [`TableCheckError::Shape`] (or
/// [`TableCheckError::ShapeFour`] when the role has four states) with what the table has.
fn check_shape(table: &Table<'_>, role: &'static str, nz: usize) -> Result<(), TableCheckError> {
    let d = table.dims();
    if d.nz == nz && d.nu == 1 && d.ntheta == N_VERTICES {
        return Ok(());
    }
    let (found, nu, ntheta) = (d.nz, d.nu, d.ntheta);
    Err(if nz == 4 {
        TableCheckError::ShapeFour {
            role,
            nz: found,
            nu,
            ntheta,
        }
    } else {
        TableCheckError::Shape {
            role,
            nz: found,
            nu,
            ntheta,
        }
    })
}

/// The table was compiled from the spec of hash `want`, when the role knows it.
fn check_spec_hash(
    table: &Table<'_>,
    role: &'static str,
    want: Option<[u8; 32]>,
) -> Result<(), TableCheckError> {
    match want {
        Some(want) if table.spec_hash() != want => Err(TableCheckError::SpecHash {
            role,
            found: table.spec_hash(),
            expected: want,
        }),
        _ => Ok(()),
    }
}

/// Every offset f_j of the table is present and zero (the UR5 models have none).
fn check_zero_offsets(table: &Table<'_>, role: &'static str) -> Result<(), TableCheckError> {
    for j in 0..N_VERTICES {
        let f = table.f_vertex(j);
        if f.is_none_or(|f| f.iter().any(|x| x != 0.0)) {
            return Err(TableCheckError::Offset { role, vertex: j });
        }
    }
    Ok(())
}

/// Relative tolerance of the A_j comparison for a table stored in `precision`.
fn model_tolerance(precision: mpc_runtime::Precision) -> f64 {
    match precision {
        mpc_runtime::Precision::F32 => MODEL_TOLERANCE_F32,
        _ => MODEL_TOLERANCE,
    }
}

fn hex(h: &[u8; 32]) -> String {
    h.iter().map(|b| format!("{b:02x}")).collect()
}

/// Exponent vectors of degree `d` in `n` variables in the compiler's law order
/// (lexicographically descending: `[d, 0, …]` first).
fn monomials(n: usize, d: u32) -> Vec<Vec<u32>> {
    if n == 1 {
        return vec![vec![d]];
    }
    let mut out = Vec::new();
    for first in (0..=d).rev() {
        for mut rest in monomials(n - 1, d - first) {
            rest.insert(0, first);
            out.push(rest);
        }
    }
    out
}

/// The table has the role's number of scheduling pieces (`role_pieces`, `&[]` for one piece
/// with every vertex), and each piece's vertices, left-inverse rows and monomials (of degree
/// `degree`) are the role's (compared exactly: the compiler writes unit vectors and integer
/// exponents).
fn check_scheduling_pieces(
    table: &Table<'_>,
    role: &'static str,
    role_pieces: &[[usize; 2]],
    degree: u32,
) -> Result<(), TableCheckError> {
    let declared = role_pieces.len().max(1);
    let found = table.dims().pieces;
    if found != declared {
        return Err(TableCheckError::PieceCount {
            role,
            found,
            declared,
        });
    }
    let whole: Vec<usize> = (0..N_VERTICES).collect();
    let pieces: Vec<&[usize]> = if role_pieces.is_empty() {
        vec![&whole]
    } else {
        role_pieces.iter().map(|p| p.as_slice()).collect()
    };
    for (p, want) in pieces.iter().enumerate() {
        let part = table
            .partition(p)
            .ok_or(TableCheckError::UnreadablePiece { role, piece: p })?;
        let unit = |j: usize| -> Vec<f64> {
            (0..N_VERTICES)
                .map(|i| f64::from(u8::from(i == j)))
                .collect()
        };
        let mismatch = |what: &'static str| TableCheckError::PieceVertices {
            role,
            piece: p,
            what,
            vertices: want.to_vec(),
        };
        if part.vertex_count() != want.len() {
            return Err(mismatch("vertices"));
        }
        for (k, &j) in want.iter().enumerate() {
            let v: Option<Vec<f64>> = part.vertex(k).map(|r| r.iter().collect());
            let l: Option<Vec<f64>> = part.left_inverse_row(k).map(|r| r.iter().collect());
            if v.as_deref() != Some(unit(j).as_slice()) {
                return Err(mismatch("vertices"));
            }
            if l.as_deref() != Some(unit(j).as_slice()) {
                return Err(mismatch("left-inverse rows"));
            }
        }
        let alphas = monomials(want.len(), degree);
        let found: Vec<Option<Vec<u32>>> = (0..part.monomial_count())
            .map(|m| part.monomial(m).map(|e| e.iter().collect()))
            .collect();
        if found.len() != alphas.len()
            || found
                .iter()
                .zip(&alphas)
                .any(|(f, a)| f.as_ref() != Some(a))
        {
            return Err(TableCheckError::Monomials {
                role,
                piece: p,
                degree,
            });
        }
    }
    Ok(())
}

fn a_of(table: &Table<'_>, j: usize) -> Option<[[f64; 2]; 2]> {
    let a = table.a_vertex(j)?;
    Some([[a.get(0)?, a.get(1)?], [a.get(2)?, a.get(3)?]])
}

fn matches(a: &[[f64; 2]; 2], e: &[[f64; 2]; 2], precision: mpc_runtime::Precision) -> bool {
    let tolerance = model_tolerance(precision);
    a.iter()
        .flatten()
        .zip(e.iter().flatten())
        .all(|(x, y)| (x - y).abs() <= tolerance * y.abs().max(1.0))
}

fn show(a: &[[f64; 2]; 2]) -> String {
    format!(
        "[[{:.6e}, {:.6e}], [{:.6e}, {:.6e}]]",
        a[0][0], a[0][1], a[1][0], a[1][1]
    )
}

fn check_model(table: &Table<'_>, expected: &Expected<'_>) -> Result<(), TableCheckError> {
    let role = expected.role;
    for (j, v) in expected.vertices.iter().enumerate() {
        let a = a_of(table, j).ok_or(TableCheckError::MissingVertexMatrix { role, vertex: j })?;
        if matches(&a, &v.a, table.precision()) {
            continue;
        }
        let (other, other_vertices) = expected.other_role;
        let other_role = other_vertices
            .get(j)
            .is_some_and(|o| matches(&a, &o.a, table.precision()))
            .then_some(other);
        return Err(TableCheckError::Model {
            role,
            vertex: j,
            found: a,
            expected: v.a,
            other_role,
        });
    }
    check_zero_offsets(table, role)
}

/// Where a probe near a vertex sits on the segment from the region's vertex centroid to the
/// vertex (0: the centroid, 1: the vertex).
const VERTEX_PROBE: f64 = 0.9;

/// Vertices of the 2-D region `H ẑ <= k` (rows `[h0, h1]`): the intersections of pairs of
/// rows that satisfy every row (to a margin relative to the data), without duplicates. Written
/// here because ur5-sim uses the runtime only (no geometry library): regions have at most a
/// few tens of rows, so the O(rows³) scan is cheap.
fn region_vertices(h: &[[f64; 2]], k: &[f64]) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    for i in 0..h.len() {
        for j in i + 1..h.len() {
            let det = h[i][0] * h[j][1] - h[i][1] * h[j][0];
            let scale = (h[i][0].abs() + h[i][1].abs()) * (h[j][0].abs() + h[j][1].abs());
            // (Parallel rows, or NaN, meet nowhere.)
            let meet = det.abs() > 1e-12 * scale;
            if !meet {
                continue;
            }
            let x = [
                (k[i] * h[j][1] - h[i][1] * k[j]) / det,
                (h[i][0] * k[j] - k[i] * h[j][0]) / det,
            ];
            let inside = h.iter().zip(k).all(|(r, &b)| {
                r[0] * x[0] + r[1] * x[1] - b <= 1e-9 * (1.0 + b.abs() + x[0].abs() + x[1].abs())
            });
            let seen = out
                .iter()
                .any(|v| (v[0] - x[0]).abs() + (v[1] - x[1]).abs() <= 1e-12 * (1.0 + x[0].abs()));
            if inside && !seen && x.iter().all(|c| c.is_finite()) {
                out.push(x);
            }
        }
    }
    out
}

/// Points strictly inside region `r` of `part`: its vertex centroid and, towards each vertex,
/// the point [`VERTEX_PROBE`] of the way from the centroid (none for a region without area).
fn interior_probes(part: &Partition<'_>, r: usize) -> Vec<[f64; 2]> {
    let Some(region) = part.region(r) else {
        return Vec::new();
    };
    let h: Vec<f64> = region.h().iter().collect();
    let rows: Vec<[f64; 2]> = h.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let k: Vec<f64> = region.k().iter().collect();
    let vertices = region_vertices(&rows, &k);
    if vertices.len() < 3 {
        return Vec::new();
    }
    let n = vertices.len() as f64;
    let c = [
        vertices.iter().map(|v| v[0]).sum::<f64>() / n,
        vertices.iter().map(|v| v[1]).sum::<f64>() / n,
    ];
    let mut probes = vec![c];
    probes.extend(vertices.iter().map(|v| {
        [
            c[0] + VERTEX_PROBE * (v[0] - c[0]),
            c[1] + VERTEX_PROBE * (v[1] - c[1]),
        ]
    }));
    probes
}

/// Tree and sequential search agree at every grid point of every piece and at the interior
/// probes of every region ([`interior_probes`]).
fn check_tree(table: &Table<'_>, expected: &Expected<'_>) -> Result<(), TableCheckError> {
    let role = expected.role;
    for p in 0..table.piece_count() {
        let Some(part) = partition_with_tree(table, role, p)? else {
            continue;
        };
        for i in 0..TREE_GRID_POINTS {
            for k in 0..TREE_GRID_POINTS {
                let zhat = [
                    grid_coordinate(i, TREE_GRID_POINTS, expected.state_bound[0]),
                    grid_coordinate(k, TREE_GRID_POINTS, expected.state_bound[1]),
                ];
                if let Some((by_tree, by_scan)) = tree_disagreement(&part, &zhat) {
                    return Err(disagreement(role, p, &zhat, by_tree, by_scan));
                }
            }
        }
        for r in 0..part.region_count() {
            for zhat in interior_probes(&part, r) {
                if let Some((by_tree, by_scan)) = tree_disagreement(&part, &zhat) {
                    return Err(disagreement(role, p, &zhat, by_tree, by_scan));
                }
            }
        }
    }
    Ok(())
}

/// Piece `p`'s partition, `None` when it has no point-location tree (nothing to check).
fn partition_with_tree<'t>(
    table: &Table<'t>,
    role: &'static str,
    p: usize,
) -> Result<Option<Partition<'t>>, TableCheckError> {
    let part = table
        .partition(p)
        .ok_or(TableCheckError::UnreadablePiece { role, piece: p })?;
    Ok(part.tree_stats().is_some().then_some(part))
}

/// Coordinate `k` of `points` evenly spaced from −1.25 `bound` to 1.25 `bound` (the tree
/// check grid's axis: the state box and a margin around it).
fn grid_coordinate(k: usize, points: usize, bound: f64) -> f64 {
    let m = points - 1;
    1.25 * bound * (2.0 * k as f64 / m as f64 - 1.0)
}

/// Where a point is: a region, outside every region (`None`), or an evaluation error.
type Location = Result<Option<usize>, EvalError>;

/// What the tree and the sequential search give at `zhat`, when they differ.
fn tree_disagreement(part: &Partition<'_>, zhat: &[f64]) -> Option<(Location, Location)> {
    let by_tree = region_or_outside(part.locate(zhat));
    let by_scan = region_or_outside(part.locate_sequential(zhat));
    (by_tree != by_scan).then_some((by_tree, by_scan))
}

fn disagreement(
    role: &'static str,
    piece: usize,
    zhat: &[f64; 2],
    by_tree: Location,
    by_scan: Location,
) -> TableCheckError {
    TableCheckError::Tree {
        role,
        piece,
        zhat: *zhat,
        by_tree,
        by_scan,
    }
}

/// `Ok(Some(region))`, `Ok(None)` for outside every region, `Err` for anything else.
fn region_or_outside(r: Result<usize, EvalError>) -> Location {
    match r {
        Ok(r) => Ok(Some(r)),
        Err(EvalError::Outside { .. }) => Ok(None),
        Err(e) => Err(e),
    }
}

fn describe(r: &Location) -> String {
    match r {
        Ok(Some(r)) => format!("region {r}"),
        Ok(None) => "no region".to_string(),
        Err(e) => format!("an error ({e})"),
    }
}

/// What the four-state fast role expects of its table ([`check_table4`]).
pub struct ExpectedFour<'a> {
    /// The role's name (the first word of every message).
    pub role: &'static str,
    /// The vertex matrices A_j of the four-state model.
    pub vertices: &'a [[[f64; 4]; 4]],
    /// Scheduling pieces of the spec.
    pub pieces: &'a [[usize; 2]],
    /// Degree d of the laws in λ.
    pub degree: u32,
    /// Hash of the spec the table must have been compiled from, when known.
    pub spec_hash: Option<[u8; 32]>,
    /// Half-widths of the spec's state box.
    pub state_bound: [f64; 4],
}

/// Points per axis of the four-state tree check grid (7⁴ = 2 401 points per piece).
pub const TREE_GRID_POINTS_FOUR: usize = 7;

/// [`check_table`] for the four-state table: shape, vertex matrices A_j (4×4) and zero
/// offsets, pieces and monomials, spec hash, and the tree against the sequential search on a
/// grid over 1.25 times the state box (no interior probes: they need the regions' vertices,
/// which in four dimensions ur5-sim, using the runtime only, does not compute).
pub fn check_table4(table: &Table<'_>, expected: &ExpectedFour<'_>) -> Result<(), TableCheckError> {
    let role = expected.role;
    check_shape(table, role, 4)?;
    let tolerance = model_tolerance(table.precision());
    for (j, want) in expected.vertices.iter().enumerate() {
        let a = table
            .a_vertex(j)
            .ok_or(TableCheckError::MissingVertexMatrix { role, vertex: j })?;
        for (r, row) in want.iter().enumerate() {
            for (c, y) in row.iter().enumerate() {
                let x = a.get(4 * r + c).unwrap_or(f64::NAN);
                let difference = (x - y).abs();
                if difference.is_nan() || difference > tolerance * y.abs().max(1.0) {
                    return Err(TableCheckError::ModelFour {
                        role,
                        vertex: j,
                        row: r,
                        col: c,
                        difference,
                    });
                }
            }
        }
    }
    check_zero_offsets(table, role)?;
    check_scheduling_pieces(table, role, expected.pieces, expected.degree)?;
    check_spec_hash(table, role, expected.spec_hash)?;
    for p in 0..table.piece_count() {
        let Some(part) = partition_with_tree(table, role, p)? else {
            continue;
        };
        for index in 0..TREE_GRID_POINTS_FOUR.pow(4) {
            let mut rest = index;
            let zhat: [f64; 4] = std::array::from_fn(|i| {
                let k = rest % TREE_GRID_POINTS_FOUR;
                rest /= TREE_GRID_POINTS_FOUR;
                grid_coordinate(k, TREE_GRID_POINTS_FOUR, expected.state_bound[i])
            });
            if let Some((by_tree, by_scan)) = tree_disagreement(&part, &zhat) {
                return Err(TableCheckError::TreeFour {
                    role,
                    piece: p,
                    zhat: Box::new(zhat),
                    by_tree,
                    by_scan,
                });
            }
        }
    }
    Ok(())
}

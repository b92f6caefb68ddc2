//! The polytopes of the problem spec. The type and the geometric tests validation needs
//! (emptiness and boundedness through the reference LP solver, brute-force vertex
//! enumeration for small dimensions) live in [`crate::geometry`]; they are re-exported
//! here under the paths `spec::…` that callers use.
//!
//! In a validated [`Problem`](super::Problem) every set has at least one row, all rows have
//! the same length (the dimension), and rows have unit Euclidean norm: box sets give rows
//! `+e_i` and `-e_i`; H-form input rows `(a_i, b_i)` are divided by `|a_i|₂`. Rows are kept
//! in input order and are not checked for redundancy.

pub(crate) use crate::geometry::{
    box_vertices, GeometryError, HPolytope, MAX_BOX_VERTEX_DIM, MAX_VERTEX_DIM,
};
